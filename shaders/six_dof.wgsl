// The 6-DOF plant core: the twin of src/model/six_dof.rs (`SixDof::forces`, `derivatives`),
// each function in the same order of operations, with the project's scalar functions
// (`shaders/real.wgsl`). Not yet part of the simulator kernels (docs/model.md section 16): the
// probe kernel `probe_six_dof` (src/backend/gpu/shader.rs) checks it against the CPU.
//
// State `x` (15): eta (x, y, z, phi, theta, psi), nu (u, v, w, p, q, r), then n [rpm], delta_r,
// delta_s [rad]; commands `cmd` = (delta_r_c, delta_s_c, n_c); `v_c` the earth-frame current.

const SIX_NU: u32 = 6u;
const SIX_N_RPM: u32 = 12u;
const SIX_DELTA_R: u32 = 13u;
const SIX_DELTA_S: u32 = 14u;

fn six_clamp(x: f32, lo: f32, hi: f32) -> f32 {
    return select(select(x, hi, x > hi), lo, x < lo);
}

// `rzyx`: the body-to-NED rotation from the sines and cosines, row-major.
fn six_rzyx(sf: f32, cf: f32, st: f32, ct: f32, sp: f32, cp: f32) -> array<f32, 9> {
    return array<f32, 9>(
        cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st,
        sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf,
        -st, ct * sf, ct * cf,
    );
}

// `coriolis_times`: `C(nu) nu` of the symmetric `m` with entry-wise gains (`gain_of(i, j)`:
// the matrix `gain`, or every entry `rb_gain` where `scalar`).
fn six_coriolis(m: array<f32, 36>, gain: array<f32, 36>, scalar: bool, g: f32, nu: array<f32, 6>) -> array<f32, 6> {
    var a: array<f32, 6>;
    for (var i = 0u; i < 6u; i = i + 1u) {
        var s = 0.0;
        for (var j = 0u; j < 6u; j = j + 1u) {
            s = s + m[i * 6u + j] * nu[j];
        }
        a[i] = s;
    }
    // -S(a1) and -S(a2) as the blocks [[0, -S(a1)], [-S(a1), -S(a2)]].
    let s1 = array<f32, 9>(0.0, a[2], -a[1], -a[2], 0.0, a[0], a[1], -a[0], 0.0);
    let s2 = array<f32, 9>(0.0, a[5], -a[4], -a[5], 0.0, a[3], a[4], -a[3], 0.0);
    var c: array<f32, 36>;
    for (var i = 0u; i < 3u; i = i + 1u) {
        for (var j = 0u; j < 3u; j = j + 1u) {
            c[i * 6u + 3u + j] = s1[i * 3u + j];
            c[(3u + i) * 6u + j] = s1[i * 3u + j];
            c[(3u + i) * 6u + 3u + j] = s2[i * 3u + j];
        }
    }
    var out: array<f32, 6>;
    for (var i = 0u; i < 6u; i = i + 1u) {
        var s = 0.0;
        for (var j = 0u; j < 6u; j = j + 1u) {
            let k = select(gain[i * 6u + j], g, scalar);
            s = s + k * c[i * 6u + j] * nu[j];
        }
        out[i] = s;
    }
    return out;
}

// `actuator_rate`.
fn six_actuator_rate(a: ActuatorGpu, cmd: f32, x: f32) -> f32 {
    let c = six_clamp(cmd, -a.limit, a.limit);
    let xs = six_clamp(x, -a.limit, a.limit);
    return six_clamp((c - xs) / a.time_constant, -a.rate, a.rate);
}

// `fin`: a fin's (transverse force, drag) at its deflection state and transverse flow.
fn six_fin(f: FinGpu, delta: f32, transverse: f32, ur: f32, ur2: f32, half_rho: f32) -> vec2<f32> {
    let d = six_clamp(delta, -f.actuator.limit, f.actuator.limit);
    let t = transverse;
    let d_e = d + f.inflow * atan2_(t, abs(ur));
    let q = half_rho * (ur2 + t * t) * f.area;
    return vec2<f32>(-q * f.cl_delta * d_e, -q * f.cd_delta2 * d_e * d_e);
}

// `SixDof::forces` summed: the right-hand side `tau` of `M nu_r_dot = tau`.
fn six_forces(p: SixDofGpu, x: array<f32, 15>, nu_r: array<f32, 6>, nu_c: array<f32, 3>) -> array<f32, 6> {
    let half_rho = 0.5 * p.rho;
    let ur = nu_r[0];
    let vr = nu_r[1];
    let wr = nu_r[2];
    let qr = nu_r[4];
    let rr = nu_r[5];
    let ur2 = ur * ur;
    let speed_r2 = ur2 + vr * vr + wr * wr;
    let speed_r = sqrt(speed_r2);

    // Propeller.
    let pp = p.propeller;
    let n = six_clamp(x[SIX_N_RPM], -pp.actuator.limit, pp.actuator.limit) * (1.0 / 60.0);
    let k = pp.inflow_relative;
    let ua = x[SIX_NU] - k * nu_c[0];
    let va = x[SIX_NU + 1u] - k * nu_c[1];
    let wa = x[SIX_NU + 2u] - k * nu_c[2];
    let v_adv = pp.wake_factor * sqrt(ua * ua + va * va + wa * wa);
    let nn = abs(n) * n;
    let j_term = select(0.0, v_adv / pp.diameter * abs(n), n > 0.0);
    let d2 = pp.diameter * pp.diameter;
    let d4 = d2 * d2;
    let thrust = p.rho * d4 * (pp.kt0 * nn + pp.kt_j * j_term);
    let torque = p.rho * d4 * pp.diameter * (pp.kq0 * nn + pp.kq_j * j_term);

    // Fins.
    let rud = six_fin(p.rudder, x[SIX_DELTA_R], vr + p.rudder.inflow * p.rudder.x * rr, ur, ur2, half_rho);
    let stern = six_fin(p.stern_plane, x[SIX_DELTA_S], wr - p.stern_plane.inflow * p.stern_plane.x * qr, ur, ur2, half_rho);

    // Hull lift and drag.
    let alpha = atan2_(wr, ur);
    let beta = atan2_(vr, ur);
    let sa = sin_(alpha);
    let ca = cos_(alpha);
    let sb = sin_(beta);
    let cb = cos_(beta);
    let q_h = half_rho * speed_r2 * p.hull_area;
    let cl = p.hull_cl_alpha * alpha;
    let cl_h = p.hull_sway * p.hull_cl_alpha * beta;
    let cd = p.hull_cd0 + (cl * cl + cl_h * cl_h) / (PI * p.hull_oswald * p.hull_aspect);
    let z_lift = -q_h * cl * ca;
    let y_lift = -q_h * cl_h * cb;

    // Cross-flow drag by strips.
    let kc = half_rho * p.cf_width * p.cf_cd * p.cf_dx;
    var yh = 0.0;
    var nh = 0.0;
    var zh = 0.0;
    var mh = 0.0;
    for (var i = 0u; i < p.cf_strips; i = i + 1u) {
        let xi = p.cf_x0 + f32(i) * p.cf_dx;
        let sv = vr + xi * rr;
        let sw = wr - xi * qr;
        let fy = abs(sv) * sv;
        let fz = abs(sw) * sw;
        yh = yh + fy;
        nh = nh + xi * fy;
        zh = zh + fz;
        mh = mh + xi * fz;
    }

    let crb = six_coriolis(p.m_rb, p.coriolis_added, true, p.rb_gain, nu_r);
    let ca_ = six_coriolis(p.m_a, p.coriolis_added, false, 0.0, nu_r);

    // Restoring forces.
    let sf = sin_(x[3]);
    let cf_ = cos_(x[3]);
    let st = sin_(x[4]);
    let ct = cos_(x[4]);
    let w = p.mass * p.gravity;
    let b = p.buoyancy;
    let wb = w - b;
    let g0 = p.r_g[0] * w - p.r_b[0] * b;
    let g1 = p.r_g[1] * w - p.r_b[1] * b;
    let g2 = p.r_g[2] * w - p.r_b[2] * b;

    let propeller = array<f32, 6>((1.0 - pp.thrust_deduction) * thrust, 0.0, 0.0, pp.torque_scale * torque, 0.0, 0.0);
    let fins = array<f32, 6>(rud.y + stern.y, rud.x, stern.x, 0.0, -p.stern_plane.x * stern.x, p.rudder.x * rud.x);
    let hull = array<f32, 6>(
        q_h * (-cd * ca + cl * sa + cl_h * sb),
        y_lift,
        -q_h * cd * sa + z_lift,
        0.0,
        -p.hull_arm * z_lift,
        p.hull_arm * y_lift,
    );
    let crossflow = array<f32, 6>(0.0, -kc * p.cf_dofs[0] * yh, -kc * p.cf_dofs[1] * zh, 0.0, kc * p.cf_dofs[2] * mh, -kc * p.cf_dofs[3] * nh);
    let restoring = array<f32, 6>(
        -(wb * st),
        wb * ct * sf,
        wb * ct * cf_,
        g1 * ct * cf_ - g2 * ct * sf,
        -(g2 * st + g0 * ct * cf_),
        g0 * ct * sf + g1 * st,
    );
    var tau: array<f32, 6>;
    for (var i = 0u; i < 6u; i = i + 1u) {
        let coriolis = -(crb[i] + ca_[i]);
        let lin = p.damping_linear[i] * exp_(-p.damping_fade[i] * speed_r);
        let damping = -(lin + p.damping_quadratic[i] * abs(nu_r[i])) * nu_r[i];
        tau[i] = propeller[i] + fins[i] + hull[i] + crossflow[i] + coriolis + damping + restoring[i];
    }
    return tau;
}

// `SixDof::derivatives`.
fn six_derivatives(p: SixDofGpu, x: array<f32, 15>, cmd: array<f32, 3>, v_c: array<f32, 3>) -> array<f32, 15> {
    // `current_body`.
    let kt = p.current_tilt;
    let r_c = six_rzyx(sin_(kt * x[3]), cos_(kt * x[3]), sin_(kt * x[4]), cos_(kt * x[4]), sin_(x[5]), cos_(x[5]));
    var nu_c: array<f32, 3>;
    for (var i = 0u; i < 3u; i = i + 1u) {
        nu_c[i] = r_c[i] * v_c[0] + r_c[3u + i] * v_c[1] + r_c[6u + i] * v_c[2];
    }
    let w0 = kt * x[SIX_NU + 3u];
    let w1 = kt * x[SIX_NU + 4u];
    let w2 = x[SIX_NU + 5u];
    let nu_c_dot = array<f32, 3>(w2 * nu_c[1] - w1 * nu_c[2], w0 * nu_c[2] - w2 * nu_c[0], w1 * nu_c[0] - w0 * nu_c[1]);
    var nu: array<f32, 6>;
    var nu_r: array<f32, 6>;
    for (var i = 0u; i < 6u; i = i + 1u) {
        nu[i] = x[SIX_NU + i];
        nu_r[i] = nu[i];
        if (i < 3u) {
            nu_r[i] = nu[i] - nu_c[i];
        }
    }
    let tau = six_forces(p, x, nu_r, nu_c);
    var out: array<f32, 15>;
    for (var i = 0u; i < 6u; i = i + 1u) {
        var s = 0.0;
        for (var j = 0u; j < 6u; j = j + 1u) {
            s = s + p.m_inv[i * 6u + j] * tau[j];
        }
        out[SIX_NU + i] = s;
        if (i < 3u) {
            out[SIX_NU + i] = nu_c_dot[i] + s;
        }
    }
    let sf = sin_(x[3]);
    let cf = cos_(x[3]);
    let st = sin_(x[4]);
    let ct = cos_(x[4]);
    let sp = sin_(x[5]);
    let cp = cos_(x[5]);
    let r = six_rzyx(sf, cf, st, ct, sp, cp);
    for (var i = 0u; i < 3u; i = i + 1u) {
        out[i] = r[i * 3u] * nu[0] + r[i * 3u + 1u] * nu[1] + r[i * 3u + 2u] * nu[2];
    }
    let tt = st / ct;
    out[3] = nu[3] + sf * tt * nu[4] + cf * tt * nu[5];
    out[4] = cf * nu[4] - sf * nu[5];
    out[5] = (sf * nu[4] + cf * nu[5]) / ct;
    out[SIX_N_RPM] = six_actuator_rate(p.propeller.actuator, cmd[2], x[SIX_N_RPM]);
    out[SIX_DELTA_R] = six_actuator_rate(p.rudder.actuator, cmd[0], x[SIX_DELTA_R]);
    out[SIX_DELTA_S] = six_actuator_rate(p.stern_plane.actuator, cmd[1], x[SIX_DELTA_S]);
    return out;
}
