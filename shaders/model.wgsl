// The plant and what it and the controller see: the twin of src/model (reference.rs, funnel.rs,
// errors.rs, vehicle.rs, disturbance.rs). Each function transcribes the Rust function of the same
// name, in the same order of operations.

// `Signal::eval`: value and time derivative at `t`. Terms with zero amplitude cost nothing.
fn signal_eval(s: SignalGpu, t: f32) -> vec2<f32> {
    var x = s.offset + s.slope * t;
    var dx = s.slope;
    for (var i = 0u; i < MAX_SINES; i = i + 1u) {
        let sn = s.sines[i];
        if (sn.amp != 0.0) {
            let arg = sn.freq * t + sn.phase;
            x = x + sn.amp * sin_(arg);
            dx = dx + sn.amp * sn.freq * cos_(arg);
        }
    }
    return vec2<f32>(x, dx);
}

struct RefEval {
    pd: array<f32, 3>,
    pd_dot: array<f32, 3>,
}

// `Reference::eval`: position [m] and velocity [m/s] of the target at `t`.
fn reference_eval(t: f32) -> RefEval {
    var out: RefEval;
    for (var a = 0u; a < 3u; a = a + 1u) {
        let v = signal_eval(setups[si].reference[a], t);
        out.pd[a] = v.x;
        out.pd_dot[a] = v.y;
    }
    return out;
}

// `Funnel::eval`: `(beta(t), beta_dot(t))`.
fn funnel_eval(f: FunnelGpu, t: f32) -> vec2<f32> {
    let e = exp_(-f.rate * t);
    let span = f.beta_0 - f.beta_inf;
    return vec2<f32>(span * e + f.beta_inf, -f.rate * span * e);
}

struct TrackingErrors {
    body: array<f32, 3>,
    rho_e: f32,
    theta_e: f32,
    psi_e: f32,
    sin_theta_e: f32,
    cos_theta_e: f32,
    sin_psi_e: f32,
    cos_psi_e: f32,
}

// `Attitude`: sin and cos of the pitch and yaw angles, computed once per evaluation and shared by
// the kinematics, the errors and the plant.
struct Attitude {
    sth: f32,
    cth: f32,
    sps: f32,
    cps: f32,
}

// `Attitude::of`.
fn attitude_of(theta: f32, psi: f32) -> Attitude {
    return Attitude(sin_(theta), cos_(theta), sin_(psi), cos_(psi));
}

// `tracking_errors`: the errors of pose `eta` against target position `pd` (eq. 3); `s` is the
// convention's sign.
fn tracking_errors(eta: array<f32, 5>, pd: array<f32, 3>, s: f32) -> TrackingErrors {
    return tracking_errors_at(eta, attitude_of(eta[3], eta[4]), pd, s);
}

// `tracking_errors_at`: `tracking_errors` with the attitude's sines and cosines known.
fn tracking_errors_at(eta: array<f32, 5>, att: Attitude, pd: array<f32, 3>, s: f32) -> TrackingErrors {
    let d0 = (eta[0] - pd[0]) * s;
    let d1 = (eta[1] - pd[1]) * s;
    let d2 = (eta[2] - pd[2]) * s;
    let sth = att.sth;
    let cth = att.cth;
    let sps = att.sps;
    let cps = att.cps;
    // Earth-to-body rotation (roll = 0), rows times d as nalgebra's gemv sums them.
    let xe = cth * cps * d0 + cth * sps * d1 + (-sth) * d2;
    let ye = (-sps) * d0 + cps * d1 + 0.0 * d2;
    let ze = sth * cps * d0 + sth * sps * d1 + cth * d2;
    let horiz = sqrt(xe * xe + ye * ye);
    var out: TrackingErrors;
    out.body = array<f32, 3>(xe, ye, ze);
    let rho = sqrt(xe * xe + ye * ye + ze * ze);
    out.rho_e = rho;
    out.theta_e = atan2_(ze, horiz);
    out.psi_e = atan2_(ye, xe);
    // atan2(0, 0) = 0: sine 0 and cosine 1 where the ratios are undefined.
    out.sin_theta_e = 0.0;
    out.cos_theta_e = 1.0;
    if (rho > 0.0) {
        out.sin_theta_e = ze / rho;
        out.cos_theta_e = horiz / rho;
    }
    out.sin_psi_e = 0.0;
    out.cos_psi_e = 1.0;
    if (horiz > 0.0) {
        out.sin_psi_e = ye / horiz;
        out.cos_psi_e = xe / horiz;
    }
    return out;
}

// `TrackingErrors::channels`.
fn error_channels(e: TrackingErrors) -> array<f32, 3> {
    return array<f32, 3>(e.rho_e, e.theta_e, e.psi_e);
}

struct ErrorKinematics {
    g: array<f32, 3>,
    r: array<f32, 3>,
}

// `error_kinematics`: `(g, R)` of `zdot_j = g_j c_j + R_j` (docs/model.md#4-error-kinematics).
fn error_kinematics(eta: array<f32, 5>, nu: array<f32, 5>, pd_dot: array<f32, 3>, err: TrackingErrors, s: f32) -> ErrorKinematics {
    return error_kinematics_at(attitude_of(eta[3], eta[4]), nu, pd_dot, err, s);
}

// `error_kinematics_at`: `error_kinematics` with the attitude's sines and cosines known.
fn error_kinematics_at(att: Attitude, nu: array<f32, 5>, pd_dot: array<f32, 3>, err: TrackingErrors, s: f32) -> ErrorKinematics {
    let u = s * nu[0];
    let v = s * nu[1];
    let w = s * nu[2];
    let q = nu[3];
    let r = nu[4];
    let xdd = s * pd_dot[0];
    let ydd = s * pd_dot[1];
    let zdd = s * pd_dot[2];
    let sth = att.sth;
    let cth = att.cth;
    let sps = att.sps;
    let cps = att.cps;
    let tth = sth / cth;
    let tx = -xdd * cth * cps - ydd * cth * sps + zdd * sth;
    let ty = xdd * sps - ydd * cps;
    let tz = -xdd * sth * cps - ydd * sth * sps - zdd * cth;
    let s_te = err.sin_theta_e;
    let c_te = err.cos_theta_e;
    let s_pe = err.sin_psi_e;
    let c_pe = err.cos_psi_e;
    let rho = err.rho_e;

    let g_rho = s * c_te * c_pe;
    let r_rho = v * c_te * s_pe + w * s_te + c_te * c_pe * tx + c_te * s_pe * ty + s_te * tz;

    let g_th = c_pe;
    let r_th = r * tth * s_pe + (c_te * (w + tz) - s_te * c_pe * (u + tx) - s_te * s_pe * (v + ty)) / rho;

    let t_te = s_te / c_te;
    let g_ps = -(1.0 + tth * t_te * c_pe);
    let r_ps = q * t_te * s_pe + ((v + ty) * c_pe - (u + tx) * s_pe) / (rho * c_te);

    var out: ErrorKinematics;
    out.g = array<f32, 3>(g_rho, g_th, g_ps);
    out.r = array<f32, 3>(r_rho, r_th, r_ps);
    return out;
}

// `Vehicle::drift_actuated`: `(f_u, f_q, f_r)`.
fn drift_actuated(m: VehicleGpu, theta: f32, nu: array<f32, 5>) -> array<f32, 3> {
    return drift_actuated_at(m, sin_(theta), nu);
}

// `Vehicle::drift_actuated_at`: `drift_actuated` with `sin_(theta)` known.
fn drift_actuated_at(m: VehicleGpu, sin_theta: f32, nu: array<f32, 5>) -> array<f32, 3> {
    let u = nu[0];
    let v = nu[1];
    let w = nu[2];
    let q = nu[3];
    let r = nu[4];
    let f_u = m.m22 / m.m11 * v * r - m.m33 / m.m11 * w * q - m.d11 / m.m11 * u;
    let f_q = (m.m33 - m.m11) / m.m55 * u * w - m.d55 / m.m55 * q - m.rho_g_gml / m.m55 * sin_theta;
    let f_r = (m.m11 - m.m22) / m.m66 * u * v - m.d66 / m.m66 * r;
    return array<f32, 3>(f_u, f_q, f_r);
}

// `Vehicle::inertia_actuated`.
fn inertia_actuated(m: VehicleGpu) -> array<f32, 3> {
    return array<f32, 3>(m.m11, m.m55, m.m66);
}

struct Derivatives {
    eta_dot: array<f32, 5>,
    nu_dot: array<f32, 5>,
}

// `Vehicle::derivatives`: the plant (eqs. 1-2).
fn derivatives(m: VehicleGpu, eta: array<f32, 5>, nu: array<f32, 5>, tau: array<f32, 3>, d: array<f32, 5>) -> Derivatives {
    return derivatives_at(m, attitude_of(eta[3], eta[4]), nu, tau, d);
}

// `Vehicle::derivatives_at`: `derivatives` with the attitude's sines and cosines known.
fn derivatives_at(m: VehicleGpu, att: Attitude, nu: array<f32, 5>, tau: array<f32, 3>, d: array<f32, 5>) -> Derivatives {
    let u = nu[0];
    let v = nu[1];
    let w = nu[2];
    let q = nu[3];
    let r = nu[4];
    let sth = att.sth;
    let cth = att.cth;
    let sps = att.sps;
    let cps = att.cps;
    var out: Derivatives;
    out.eta_dot = array<f32, 5>(
        u * cps * cth - v * sps + w * sth * cps,
        u * sps * cth + v * cps + w * sth * sps,
        -u * sth + w * cth,
        q,
        r / cth,
    );
    if (LIFT_BUILD) {
        // The plant's drift: the nominal drift's form with the lift terms (absent from the
        // controllers' drift, docs/model.md#1-plant) folded into its coefficients, as
        // `Vehicle::derivatives_at`. Only in the modules built for them (`LIFT_BUILD`,
        // `shader::source_for`): the four registers they need stay out of the other kernels.
        let f_u = m.m22 / m.m11 * v * r - m.m33 / m.m11 * w * q - m.d11 / m.m11 * u;
        let f_q = (m.m33 - m.m11 + m.m_uw) / m.m55 * u * w - (m.d55 - m.m_uq * u) / m.m55 * q - m.rho_g_gml / m.m55 * sth;
        let f_r = (m.m11 - m.m22 + m.n_uv) / m.m66 * u * v - (m.d66 - m.n_ur * u) / m.m66 * r;
        out.nu_dot = array<f32, 5>(
            f_u + (tau[0] - m.d11q * abs(u) * u) / m.m11 + d[0],
            -(m.m11 - m.y_ur) / m.m22 * u * r - (m.d22 + m.d22q * abs(v) - m.y_uv * u) / m.m22 * v + d[1],
            (m.m11 + m.z_uq) / m.m33 * u * q - (m.d33 + m.d33q * abs(w) - m.z_uw * u) / m.m33 * w + d[2],
            f_q + (tau[1] - m.d55q * abs(q) * q) / m.m55 + d[3],
            f_r + (tau[2] - m.d66q * abs(r) * r) / m.m66 + d[4],
        );
    } else {
        let f = drift_actuated_at(m, sth, nu);
        // The quadratic damping (absent from the nominal drift, docs/model.md#1-plant) joins the
        // input or the linear damping under its division: no division more.
        out.nu_dot = array<f32, 5>(
            f[0] + (tau[0] - m.d11q * abs(u) * u) / m.m11 + d[0],
            -m.m11 / m.m22 * u * r - (m.d22 + m.d22q * abs(v)) / m.m22 * v + d[1],
            m.m11 / m.m33 * u * q - (m.d33 + m.d33q * abs(w)) / m.m33 * w + d[2],
            f[1] + (tau[1] - m.d55q * abs(q) * q) / m.m55 + d[3],
            f[2] + (tau[2] - m.d66q * abs(r) * r) / m.m66 + d[4],
        );
    }
    return out;
}

// `Disturbance::deterministic`: bias and sinusoids of every channel of instance `inst` at `t`.
fn disturbance_deterministic(inst: u32, t: f32) -> array<f32, DIST_CHANNELS> {
    var d: array<f32, DIST_CHANNELS>;
    for (var k = 0u; k < DIST_CHANNELS; k = k + 1u) {
        let c = instances[inst].disturbance[k];
        var x = c.bias;
        for (var i = 0u; i < MAX_SINES; i = i + 1u) {
            let sn = c.sines[i];
            if (sn.amp != 0.0) {
                x = x + sn.amp * sin_(sn.freq * t + sn.phase);
            }
        }
        d[k] = x;
    }
    return d;
}

// `current_counter`: the RNG counter of channel `ch` at step `step` (wrapping).
fn current_counter(step: u32, ch: u32) -> u32 {
    return step * DIST_CHANNELS + ch;
}

// `GaussMarkov::noise`.
fn gm_noise(sample: u32, step: u32, ch: u32) -> f32 {
    return rng_normal(rng_words(setups[si].seed_lo, setups[si].seed_hi, STREAM_CURRENT, sample, current_counter(step, ch)));
}
