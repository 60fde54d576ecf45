// The 6-DOF plant core: the twin of src/model/six_dof.rs (`SixDof::forces`, `derivatives`),
// each function in the same order of operations, with the project's scalar functions
// (`shaders/real.wgsl`). The simulator kernels of a 6-DOF module call it through
// shaders/six_dof_loop.wgsl; the probe kernel `probe_six_dof` (src/backend/gpu/shader.rs) checks
// it against the CPU.
//
// `SIX_P` stands for the plant's parameters (`SixDofGpu`) where they are stored, written in by
// the assembly (`shader::six_dof_part`): `setups[si].six_dof` in the simulator, the probe's
// input there. Every parameter is read where it is used, so that none stays live in registers
// longer than its use (a `SixDofGpu` passed by value is 200 words).
//
// `SIX_GUARD(v);` between the phases of an evaluation makes the next phase's parameter reads wait
// for `v` (`six_at` from it in the simulator, nothing in the probe): the compilers otherwise issue
// every parameter load of the evaluation at its top and keep them all live (docs/gpu.md).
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

// `u x v`.
fn six_cross(u: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(u.y * v.z - u.z * v.y, u.z * v.x - u.x * v.z, u.x * v.y - u.y * v.x);
}

// `coriolis_cross`: `C_RB(nu) nu` of `M_RB` by cross products, `(nu2 x a1, nu1 x a1 + nu2 x a2)`
// with `(a1, a2) = M_RB nu`.
fn six_coriolis_rb(nu: array<f32, 6>) -> array<f32, 6> {
    var a: array<f32, 6>;
    for (var i = 0u; i < 6u; i = i + 1u) {
        var s = 0.0;
        for (var j = 0u; j < 6u; j = j + 1u) {
            s = s + SIX_P.m_rb[i * 6u + j] * nu[j];
        }
        a[i] = s;
    }
    let a1 = vec3<f32>(a[0], a[1], a[2]);
    let a2 = vec3<f32>(a[3], a[4], a[5]);
    let n1 = vec3<f32>(nu[0], nu[1], nu[2]);
    let n2 = vec3<f32>(nu[3], nu[4], nu[5]);
    let top = six_cross(n2, a1);
    let bot = six_cross(n1, a1) + six_cross(n2, a2);
    return array<f32, 6>(top.x, top.y, top.z, bot.x, bot.y, bot.z);
}

// `coriolis_times` for `M_A` with the entry gains `coriolis_added`: `C = [[0, -S(a1)],
// [-S(a1), -S(a2)]]` with `(a1, a2) = M_A nu`, entry by entry, `sum_j g_ij C_ij nu_j`.
fn six_coriolis_a(nu: array<f32, 6>) -> array<f32, 6> {
    var a: array<f32, 6>;
    for (var i = 0u; i < 6u; i = i + 1u) {
        var s = 0.0;
        for (var j = 0u; j < 6u; j = j + 1u) {
            s = s + SIX_P.m_a[i * 6u + j] * nu[j];
        }
        a[i] = s;
    }

    // -S(a1) and -S(a2), row-major.
    let s1 = array<f32, 9>(0.0, a[2], -a[1], -a[2], 0.0, a[0], a[1], -a[0], 0.0);
    let s2 = array<f32, 9>(0.0, a[5], -a[4], -a[5], 0.0, a[3], a[4], -a[3], 0.0);
    var out: array<f32, 6>;
    for (var i = 0u; i < 6u; i = i + 1u) {
        var s = 0.0;
        for (var j = 0u; j < 6u; j = j + 1u) {
            var c = 0.0;
            if (i < 3u && j >= 3u) {
                c = s1[i * 3u + j - 3u];
            } else if (i >= 3u && j < 3u) {
                c = s1[(i - 3u) * 3u + j];
            } else if (i >= 3u) {
                c = s2[(i - 3u) * 3u + j - 3u];
            }
            s = s + SIX_P.coriolis_added[i * 6u + j] * c * nu[j];
        }
        out[i] = s;
    }
    return out;
}

// `actuator_rate`.
fn six_actuator_rate(limit: f32, rate: f32, time_constant: f32, cmd: f32, x: f32) -> f32 {
    let c = six_clamp(cmd, -limit, limit);
    let xs = six_clamp(x, -limit, limit);
    return six_clamp((c - xs) / time_constant, -rate, rate);
}

// `fin`: a fin's (transverse force, drag) at its deflection state `delta` (clamped to `limit`)
// and transverse flow, with its own inflow `inflow` (0: the deflection alone).
fn six_fin(limit: f32, area: f32, cl_delta: f32, cd_delta2: f32, inflow: f32, delta: f32, transverse: f32, ur: f32, ur2: f32, half_rho: f32) -> vec2<f32> {
    let d = six_clamp(delta, -limit, limit);
    let t = transverse;
    var d_e = d;
    if (inflow != 0.0) {
        d_e = d + inflow * atan2_(t, abs(ur));
    }
    let q = half_rho * (ur2 + t * t) * area;
    return vec2<f32>(-q * cl_delta * d_e, -q * cd_delta2 * d_e * d_e);
}

// `sin` and `cos` of `atan2(y, u)`: `y / |(u, y)|`, `u / |(u, y)|` (0 and 1 at rest).
fn six_unit(y: f32, u: f32) -> vec2<f32> {
    let r2 = y * y + u * u;
    let inv = 1.0 / sqrt(r2);
    return select(vec2<f32>(0.0, 1.0), vec2<f32>(y * inv, u * inv), r2 > 0.0);
}

// The propeller's and fins' part of `SixDof::forces`: `act` their (X, M, N) (`Forces::actuation`),
// `side` the rudder's sway and the stern planes' heave force, `roll` the propeller's roll moment.
struct SixActuators {
    act: array<f32, 3>,
    side: vec2<f32>,
    roll: f32,
}

fn six_actuators(x: array<f32, 15>, nu_r: array<f32, 6>, nu_c: array<f32, 3>) -> SixActuators {
    let half_rho = 0.5 * SIX_P.rho;
    let ur = nu_r[0];
    let vr = nu_r[1];
    let wr = nu_r[2];
    let qr = nu_r[4];
    let rr = nu_r[5];
    let ur2 = ur * ur;
    let xr = SIX_P.rudder.x;
    let xs = SIX_P.stern_plane.x;
    let rud = six_fin(SIX_P.rudder.actuator.limit, SIX_P.rudder.area, SIX_P.rudder.cl_delta, SIX_P.rudder.cd_delta2, SIX_P.rudder.inflow,
        x[SIX_DELTA_R], vr + SIX_P.rudder.inflow * xr * rr, ur, ur2, half_rho);
    let stern = six_fin(SIX_P.stern_plane.actuator.limit, SIX_P.stern_plane.area, SIX_P.stern_plane.cl_delta, SIX_P.stern_plane.cd_delta2, SIX_P.stern_plane.inflow,
        x[SIX_DELTA_S], wr - SIX_P.stern_plane.inflow * xs * qr, ur, ur2, half_rho);
    let lim_n = SIX_P.propeller.actuator.limit;
    let n = six_clamp(x[SIX_N_RPM], -lim_n, lim_n) * (1.0 / 60.0);
    let k = SIX_P.propeller.inflow_relative;
    let ua = x[SIX_NU] - k * nu_c[0];
    let va = x[SIX_NU + 1u] - k * nu_c[1];
    let wa = x[SIX_NU + 2u] - k * nu_c[2];
    let dia = SIX_P.propeller.diameter;
    let v_adv = SIX_P.propeller.wake_factor * sqrt(ua * ua + va * va + wa * wa);
    let nn = abs(n) * n;
    let j_term = select(0.0, v_adv / dia * abs(n), n > 0.0);
    let d2 = dia * dia;
    let d4 = d2 * d2;
    let thrust = SIX_P.rho * d4 * (SIX_P.propeller.kt0 * nn + SIX_P.propeller.kt_j * j_term);
    let torque = SIX_P.rho * d4 * dia * (SIX_P.propeller.kq0 * nn + SIX_P.propeller.kq_j * j_term);
    let prop_x = (1.0 - SIX_P.propeller.thrust_deduction) * thrust;
    var out: SixActuators;
    out.act = array<f32, 3>(prop_x + (rud.y + stern.y), -xs * stern.x, xr * rud.x);
    out.side = vec2<f32>(rud.x, stern.x);
    out.roll = SIX_P.propeller.torque_scale * torque;
    return out;
}

// `current_body`: the current in the body frame (`nu_c`) for the attitude's sines and cosines
// (`current_tilt` 1: the attitude's angles; 0: the yaw alone; else `k` times roll and pitch).
fn six_current(x: array<f32, 15>, v_c: array<f32, 3>, sf: f32, cf: f32, st: f32, ct: f32, sp: f32, cp: f32) -> array<f32, 3> {
    let kt = SIX_P.current_tilt;
    var r_c: array<f32, 9>;
    if (kt == 1.0) {
        r_c = six_rzyx(sf, cf, st, ct, sp, cp);
    } else if (kt == 0.0) {
        r_c = array<f32, 9>(cp, -sp, 0.0, sp, cp, 0.0, 0.0, 0.0, 1.0);
    } else {
        r_c = six_rzyx(sin_(kt * x[3]), cos_(kt * x[3]), sin_(kt * x[4]), cos_(kt * x[4]), sp, cp);
    }
    var nu_c: array<f32, 3>;
    for (var i = 0u; i < 3u; i = i + 1u) {
        nu_c[i] = r_c[i] * v_c[0] + r_c[3u + i] * v_c[1] + r_c[6u + i] * v_c[2];
    }
    return nu_c;
}

// What the propeller and fins deliver at the state `x` in the current `v_c` (`Forces::actuation`
// alone: the sampled loop's input at a step point).
fn six_delivered(x: array<f32, 15>, v_c: array<f32, 3>) -> array<f32, 3> {
    let nu_c = six_current(x, v_c, sin_(x[3]), cos_(x[3]), sin_(x[4]), cos_(x[4]), sin_(x[5]), cos_(x[5]));
    var nu_r: array<f32, 6>;
    for (var i = 0u; i < 6u; i = i + 1u) {
        nu_r[i] = x[SIX_NU + i];
        if (i < 3u) {
            nu_r[i] = nu_r[i] - nu_c[i];
        }
    }
    return six_actuators(x, nu_r, nu_c).act;
}

// `SixDof::forces` summed: the right-hand side `tau` of `M nu_r_dot = tau`, and
// `Forces::actuation` (what the propeller and fins deliver as `(tau_u, tau_q, tau_r)`). `sf`,
// `cf`, `st`, `ct`: the roll's and pitch's sines and cosines (`Trig`).
struct SixForces {
    tau: array<f32, 6>,
    act: array<f32, 3>,
}

fn six_forces(x: array<f32, 15>, nu_r: array<f32, 6>, nu_c: array<f32, 3>, sf: f32, cf_: f32, st: f32, ct: f32) -> SixForces {
    // The terms are added to `tau` as each is computed, so that no term's six values outlive
    // it (the CPU sums them in another order: the last bits differ, within `verify`'s
    // tolerances).
    var tau: array<f32, 6>;
    let ur = nu_r[0];
    let vr = nu_r[1];
    let wr = nu_r[2];
    let qr = nu_r[4];
    let rr = nu_r[5];

    // Restoring forces.
    {
        let w = SIX_P.mass * SIX_P.gravity;
        let b = SIX_P.buoyancy;
        let wb = w - b;
        let g0 = SIX_P.r_g[0] * w - SIX_P.r_b[0] * b;
        let g1 = SIX_P.r_g[1] * w - SIX_P.r_b[1] * b;
        let g2 = SIX_P.r_g[2] * w - SIX_P.r_b[2] * b;
        tau = array<f32, 6>(
            -(wb * st),
            wb * ct * sf,
            wb * ct * cf_,
            g1 * ct * cf_ - g2 * ct * sf,
            -(g2 * st + g0 * ct * cf_),
            g0 * ct * sf + g1 * st,
        );
    }

    // Coriolis and centripetal forces.
    SIX_GUARD(tau[0]);
    {
        let crb = six_coriolis_rb(nu_r);
        for (var i = 0u; i < 6u; i = i + 1u) {
            tau[i] = tau[i] - SIX_P.rb_gain * crb[i];
        }
    }
    SIX_GUARD(tau[1]);
    {
        let ca_ = six_coriolis_a(nu_r);
        for (var i = 0u; i < 6u; i = i + 1u) {
            tau[i] = tau[i] - ca_[i];
        }
    }

    let half_rho = 0.5 * SIX_P.rho;
    let ur2 = ur * ur;
    let speed_r2 = ur2 + vr * vr + wr * wr;

    // Damping: faded linear plus quadratic (an exp only where the fade is not 0, `Skip::fade`).
    SIX_GUARD(tau[2]);
    {
        let speed_r = sqrt(speed_r2);
        var fade0 = 1.0;
        if (SIX_P.damping_fade[0] != 0.0) {
            fade0 = exp_(-SIX_P.damping_fade[0] * speed_r);
        }
        for (var i = 0u; i < 6u; i = i + 1u) {
            let f = SIX_P.damping_fade[i];
            var fade = 1.0;
            if (f != 0.0) {
                if (i == 0u || (i == 1u && f == SIX_P.damping_fade[0])) {
                    fade = fade0;
                } else {
                    fade = exp_(-f * speed_r);
                }
            }
            let lin = SIX_P.damping_linear[i] * fade;
            tau[i] = tau[i] - (lin + SIX_P.damping_quadratic[i] * abs(nu_r[i])) * nu_r[i];
        }
    }

    // Cross-flow drag by strips.
    SIX_GUARD(tau[3]);
    {
        let kc = half_rho * SIX_P.cf_width * SIX_P.cf_cd * SIX_P.cf_dx;
        if (SIX_P.cf_dofs[0] != 0.0 || SIX_P.cf_dofs[3] != 0.0) {
            var yh = 0.0;
            var nh = 0.0;
            for (var i = 0u; i < SIX_P.cf_strips; i = i + 1u) {
                let xi = SIX_P.cf_x0 + f32(i) * SIX_P.cf_dx;
                let sv = vr + xi * rr;
                let fy = abs(sv) * sv;
                yh = yh + fy;
                nh = nh + xi * fy;
            }
            tau[1] = tau[1] - kc * SIX_P.cf_dofs[0] * yh;
            tau[5] = tau[5] - kc * SIX_P.cf_dofs[3] * nh;
        }
        if (SIX_P.cf_dofs[1] != 0.0 || SIX_P.cf_dofs[2] != 0.0) {
            var zh = 0.0;
            var mh = 0.0;
            for (var i = 0u; i < SIX_P.cf_strips; i = i + 1u) {
                let xi = SIX_P.cf_x0 + f32(i) * SIX_P.cf_dx;
                let sw = wr - xi * qr;
                let fz = abs(sw) * sw;
                zh = zh + fz;
                mh = mh + xi * fz;
            }
            tau[2] = tau[2] - kc * SIX_P.cf_dofs[1] * zh;
            tau[4] = tau[4] + kc * SIX_P.cf_dofs[2] * mh;
        }
    }

    // Hull lift and drag.
    SIX_GUARD(tau[4]);
    {
        let alpha = atan2_(wr, ur);
        let sca = six_unit(wr, ur);
        var beta = 0.0;
        var scb = vec2<f32>(0.0, 1.0);
        if (SIX_P.hull_sway != 0.0) {
            beta = atan2_(vr, ur);
            scb = six_unit(vr, ur);
        }
        let q_h = half_rho * speed_r2 * SIX_P.hull_area;
        let cl = SIX_P.hull_cl_alpha * alpha;
        let cl_h = SIX_P.hull_sway * SIX_P.hull_cl_alpha * beta;
        let cd = SIX_P.hull_cd0 + (cl * cl + cl_h * cl_h) / (PI * SIX_P.hull_oswald * SIX_P.hull_aspect);
        let z_lift = -q_h * cl * sca.y;
        let y_lift = -q_h * cl_h * scb.y;
        tau[0] = tau[0] + q_h * (-cd * sca.y + cl * sca.x + cl_h * scb.x);
        tau[1] = tau[1] + y_lift;
        tau[2] = tau[2] + (-q_h * cd * sca.x + z_lift);
        tau[4] = tau[4] - SIX_P.hull_arm * z_lift;
        tau[5] = tau[5] + SIX_P.hull_arm * y_lift;
    }

    // Fins, and the propeller: the actuation.
    SIX_GUARD(tau[5]);
    let a = six_actuators(x, nu_r, nu_c);
    tau[0] = tau[0] + a.act[0];
    tau[1] = tau[1] + a.side.x;
    tau[2] = tau[2] + a.side.y;
    tau[3] = tau[3] + a.roll;
    tau[4] = tau[4] + a.act[1];
    tau[5] = tau[5] + a.act[2];
    let act = a.act;
    var out: SixForces;
    out.tau = tau;
    out.act = act;
    return out;
}

// `SixDof::derivatives_actuation`: the derivative (`d`) and the actuation (`act`).
struct SixDerivatives {
    d: array<f32, 15>,
    act: array<f32, 3>,
}

fn six_derivatives(x: array<f32, 15>, cmd: array<f32, 3>, v_c: array<f32, 3>) -> SixDerivatives {
    let sf = sin_(x[3]);
    let cf = cos_(x[3]);
    let st = sin_(x[4]);
    let ct = cos_(x[4]);
    let sp = sin_(x[5]);
    let cp = cos_(x[5]);
    let nu_c = six_current(x, v_c, sf, cf, st, ct, sp, cp);
    let kt = SIX_P.current_tilt;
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
    let f = six_forces(x, nu_r, nu_c, sf, cf, st, ct);
    SIX_GUARD(f.tau[0]);
    var out: array<f32, 15>;
    for (var i = 0u; i < 6u; i = i + 1u) {
        var s = 0.0;
        for (var j = 0u; j < 6u; j = j + 1u) {
            s = s + SIX_P.m_inv[i * 6u + j] * f.tau[j];
        }
        out[SIX_NU + i] = s;
        if (i < 3u) {
            out[SIX_NU + i] = nu_c_dot[i] + s;
        }
    }
    let r = six_rzyx(sf, cf, st, ct, sp, cp);
    for (var i = 0u; i < 3u; i = i + 1u) {
        out[i] = r[i * 3u] * nu[0] + r[i * 3u + 1u] * nu[1] + r[i * 3u + 2u] * nu[2];
    }
    let tt = st / ct;
    out[3] = nu[3] + sf * tt * nu[4] + cf * tt * nu[5];
    out[4] = cf * nu[4] - sf * nu[5];
    out[5] = (sf * nu[4] + cf * nu[5]) / ct;

    let pa = SIX_P.propeller.actuator;
    let ra = SIX_P.rudder.actuator;
    let sa = SIX_P.stern_plane.actuator;
    out[SIX_N_RPM] = six_actuator_rate(pa.limit, pa.rate, pa.time_constant, cmd[2], x[SIX_N_RPM]);
    out[SIX_DELTA_R] = six_actuator_rate(ra.limit, ra.rate, ra.time_constant, cmd[0], x[SIX_DELTA_R]);
    out[SIX_DELTA_S] = six_actuator_rate(sa.limit, sa.rate, sa.time_constant, cmd[1], x[SIX_DELTA_S]);
    var r6: SixDerivatives;
    r6.d = out;
    r6.act = f.act;
    return r6;
}
