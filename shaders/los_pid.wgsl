// The LOS + PID baseline: the twin of src/control/los_pid.rs (docs/model.md#15-the-los-pid-baseline).
// Only the module built for it (`LAW_BUILD == LAW_LOS_PID`, `shader::source_for`) calls it.

// `los_pid::guidance`: `(u_d, theta_d, psi_d)` at position `p` for the target at `pd` moving with
// `pd_dot`.
fn los_guidance(g: LosPidGpu, p: array<f32, 3>, pd: array<f32, 3>, pd_dot: array<f32, 3>) -> array<f32, 3> {
    let d0 = pd[0] - p[0];
    let d1 = pd[1] - p[1];
    let d2 = pd[2] - p[2];
    let h2 = d0 * d0 + d1 * d1;
    let rho2 = h2 + d2 * d2;
    let rho = sqrt(rho2);
    let delta = g.lookahead_m;
    let closing = pd_dot[0] * d0 + pd_dot[1] * d1 + pd_dot[2] * d2;
    let along = select(0.0, closing / rho, rho > 0.0);
    let u_d = along + g.approach_speed_mps * rho / sqrt(rho2 + delta * delta);
    let lim = g.max_pitch_rad;
    let theta = atan2_(-d2, sqrt(h2));
    let theta_d = select(select(theta, -lim, theta < -lim), lim, theta > lim);
    return array<f32, 3>(u_d, theta_d, atan2_(d1, d0));
}

// `los_pid::wrap_angle`.
fn wrap_angle(x: f32) -> f32 {
    return atan2_(sin_(x), cos_(x));
}

// `law_at` for `Law::LosPid`: the command and the integrals' derivatives (`dctrl[3 + j]`, the
// `lambda` slots), with the back-calculation against the actuators' limits of instance `inst`.
fn los_pid_law(inst: u32, tt: TimeTerms, eta: array<f32, 5>, nu: array<f32, 5>, x: array<f32, STATE_N>) -> LawEval {
    let g = setups[si].los_pid;
    let sp = los_guidance(g, array<f32, 3>(eta[0], eta[1], eta[2]), tt.pd, tt.pd_dot);
    let e = array<f32, 3>(sp[0] - nu[0], sp[1] - eta[3], wrap_angle(sp[2] - eta[4]));
    let rate = array<f32, 3>(0.0, nu[3], nu[4]);
    var law: LawEval;
    for (var j = 0u; j < 3u; j = j + 1u) {
        let l = g.loops[j];
        law.tau[j] = l.kp * e[j] + x[STATE_LAMBDA + j] - l.kd * rate[j];
    }
    var sat = law.tau;
    if (setups[si].actuators != 0u) {
        sat = actuator_saturate(inst, law.tau, nu[0]);
    }
    for (var j = 0u; j < 3u; j = j + 1u) {
        let l = g.loops[j];
        law.dctrl[3u + j] = l.ki * e[j] + (sat[j] - law.tau[j]) / l.tt_s;
    }
    return law;
}
