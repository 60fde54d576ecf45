// The simulator: the twin of src/sim (mod.rs, outcome.rs; the sampled loop of sampled.rs is
// shaders/sampled.wgsl). One invocation integrates one
// (sample, controller) instance; the state stays in `states` between dispatches, the outcome
// accumulates in `outcomes`, and an instance that ends stops itself.

@group(0) @binding(0) var<storage, read> setups: array<SetupGpu>;
@group(0) @binding(1) var<storage, read> instances: array<InstanceGpu>;
@group(0) @binding(2) var<storage, read_write> states: array<StateGpu>;
@group(0) @binding(3) var<storage, read_write> outcomes: array<OutcomeGpu>;
@group(0) @binding(4) var<storage, read_write> traces: array<f32>;
@group(0) @binding(5) var<storage, read_write> control: ControlGpu;

// The setup of this invocation. A batch holds one setup or several (the candidates of a tune
// generation), each on whole workgroups of its own: setup `si` owns the workgroups
// `si * groups_per_setup ..` and its instances `first_instance ..` (`n_instances` of them), so
// `si` is the same across a workgroup and every setup read is uniform.
var<private> si: u32;

// Sets `si` for workgroup `wid` and gives the instance of local invocation `lid`, or NONE_U32
// past its setup's instances.
fn instance_of(wid: u32, lid: u32) -> u32 {
    let gps = setups[0].groups_per_setup;
    si = wid / gps;
    let local = (wid - si * gps) * WORKGROUP_SIZE + lid;
    if (local >= setups[si].n_instances) {
        return NONE_U32;
    }
    return setups[si].first_instance + local;
}

// `Eval`: one evaluation of the closed loop at `(t, x)`.
struct Eval {
    dx: array<f32, STATE_N>,
    // `errors.channels()`: (rho_e, theta_e, psi_e).
    z: array<f32, 3>,
    pd: array<f32, 3>,
    beta: array<f32, 3>,
    // The inputs the plant receives (the command through the actuators' limits when the study
    // has them).
    tau: array<f32, 3>,
    // The inputs the controller asked for.
    tau_cmd: array<f32, 3>,
    // Bit j: a barrier controller found |z_j| >= beta_j.
    breached: u32,
    // The 6-DOF plant: bit j, the allocation clamped input j's command (`Eval::saturated`);
    // NONE_U32 for the 5-DOF plant (saturation judged from the limits, `acc_observe_command`).
    sat: u32,
}

// `Allocation` of src/model/six_dof.rs (shaders/six_dof_loop.wgsl): the actuators' commands
// (delta_r_c, delta_s_c, n_c) and the bits of the inputs whose command was clamped.
struct SixAllocation {
    cmd: array<f32, 3>,
    sat: u32,
}

fn state_eta(x: array<f32, STATE_N>) -> array<f32, 5> {
    return array<f32, 5>(x[STATE_ETA], x[STATE_ETA + 1u], x[STATE_ETA + 2u], x[STATE_ETA + 3u], x[STATE_ETA + 4u]);
}

fn state_nu(x: array<f32, STATE_N>) -> array<f32, 5> {
    return array<f32, 5>(x[STATE_NU], x[STATE_NU + 1u], x[STATE_NU + 2u], x[STATE_NU + 3u], x[STATE_NU + 4u]);
}

// `TimeTerms`: everything of the closed loop that depends on time alone: the target, the funnels
// and the deterministic disturbance. RK4's two middle stages share one; a step's last stage is
// the next step's first.
struct TimeTerms {
    t: f32,
    pd: array<f32, 3>,
    pd_dot: array<f32, 3>,
    beta: array<f32, 3>,
    beta_dot: array<f32, 3>,
    // Bias and sinusoids of the disturbance (the Gauss-Markov part is added per step).
    d_det: array<f32, DIST_CHANNELS>,
}

// `TimeTerms::at` for instance `inst`.
fn time_terms_at(inst: u32, t: f32) -> TimeTerms {
    var tt: TimeTerms;
    tt.t = t;
    let re = reference_eval(t);
    tt.pd = re.pd;
    tt.pd_dot = re.pd_dot;
    for (var j = 0u; j < 3u; j = j + 1u) {
        let fb = funnel_eval(setups[si].funnels[j], t);
        tt.beta[j] = fb.x;
        tt.beta_dot[j] = fb.y;
    }
    tt.d_det = disturbance_deterministic(inst, t);
    return tt;
}

// `dynamics`: the closed-loop right-hand side at time `t` with the Gauss-Markov currents `gm` held.
fn dynamics(inst: u32, gm: array<f32, DIST_CHANNELS>, t: f32, x: array<f32, STATE_N>) -> Eval {
    return dynamics_at(inst, time_terms_at(inst, t), gm, x);
}

// One channel `j` of `dynamics_at`: its `ChannelInput` and `channel_law`.
fn channel_at(j: u32, z: array<f32, 3>, tt: TimeTerms, kin: ErrorKinematics, c: array<f32, 3>, f: array<f32, 3>, m: array<f32, 3>, x: array<f32, STATE_N>) -> ChannelOutput {
    var input: ChannelInput;
    input.z = z[j];
    input.beta = tt.beta[j];
    input.beta_dot = tt.beta_dot[j];
    input.g = kin.g[j];
    input.r = kin.r[j];
    input.c = c[j];
    input.alpha_c = x[STATE_ALPHA_C + j];
    input.lambda_hat = x[STATE_LAMBDA + j];
    input.h_hat = x[STATE_H_HAT + j];
    input.f = f[j];
    input.m = m[j];
    return channel_law(setups[si].gains[j], input);
}

// `LawEval`: what the controller computes at one evaluation.
struct LawEval {
    // `(rho_e - rho_d, theta_e, psi_e)`.
    z: array<f32, 3>,
    tau: array<f32, 3>,
    // Bit j: a barrier controller found |z_j| >= beta_j.
    breached: u32,
    // Derivatives of alpha_c, lambda_hat, h_hat (state order from STATE_ALPHA_C).
    dctrl: array<f32, 9>,
    // Each channel's filter input `alpha_m` (the sampled loop's exact filter step).
    alpha_m: array<f32, 3>,
    // A law file's states after this sample (on a sampled loop).
    next: array<f32, 9>,
}

// `law_at`: the controller of instance `inst` at the time terms `tt`, reading the pose `eta`, the
// velocities `nu` (true or measured) and its own states from `x`. `LAW_BUILD` (a constant of the
// module, `shader::source_for`) keeps the LOS + PID law and the pattern out of each other's
// kernels: the compiler drops the branch the constant rules out.
fn law_at(inst: u32, tt: TimeTerms, att: Attitude, eta: array<f32, 5>, nu: array<f32, 5>, x: array<f32, STATE_N>) -> LawEval {
    let errors = tracking_errors_at(eta, att, tt.pd, setups[si].sign);
    var z = error_channels(errors);
    var law: LawEval;
    if (LAW_BUILD == LAW_FILE) {
        law = law_file_at(inst, tt, att, eta, nu, errors, x);
    } else if (LAW_BUILD == LAW_LOS_PID) {
        law = los_pid_law(inst, tt, eta, nu, x);
    } else if (setups[si].law == LAW_OPEN_LOOP) {
        law.tau = setups[si].open_loop_tau;
    } else {
        if (setups[si].rho_standoff_m != 0.0) {
            z[0] = z[0] - setups[si].rho_standoff_m;
        }
        let kin = error_kinematics_at(att, nu, tt.pd_dot, errors, setups[si].sign);
        let f = drift_actuated_at(setups[si].nominal, att.sth, nu);
        let m = inertia_actuated(setups[si].nominal);
        let c = array<f32, 3>(nu[0], nu[3], nu[4]);
        // The three channels written out: compilers do not unroll a loop with a body this large,
        // and the arrays such a loop fills by a dynamic index then stay live in registers whole.
        let o0 = channel_at(0u, z, tt, kin, c, f, m, x);
        let o1 = channel_at(1u, z, tt, kin, c, f, m, x);
        let o2 = channel_at(2u, z, tt, kin, c, f, m, x);
        law.breached = select(0u, 1u, o0.breached) | (select(0u, 1u, o1.breached) << 1u) | (select(0u, 1u, o2.breached) << 2u);
        law.tau = array<f32, 3>(o0.tau, o1.tau, o2.tau);
        law.dctrl = array<f32, 9>(o0.alpha_c_dot, o1.alpha_c_dot, o2.alpha_c_dot, o0.lambda_dot, o1.lambda_dot, o2.lambda_dot, o0.h_dot, o1.h_dot, o2.h_dot);
        law.alpha_m = array<f32, 3>(o0.alpha_m, o1.alpha_m, o2.alpha_m);
        if (setups[si].has_barrier == 0u) {
            law.breached = 0u;
        }
    }
    law.z = z;
    return law;
}

// `plant_at`: the plant's `(eta_dot, nu_dot)` with the inputs `tau` and the disturbance
// accelerations `d`; the current (`states[inst].vc`, read here) moves the position.
//
// The vehicle is read at every evaluation from an index the compiler cannot prove the same at
// every RK4 stage: `inst`, or 0 where the stage's surge speed is NaN (there every vehicle term
// of the derivatives is NaN whatever the vehicle, so the results are the same). Read from `inst`
// itself, its loads are hoisted out of the stage loop and its coefficients stay live across the
// stages: 136 VGPRs for `sim_lift`'s `step_chunk` on navi21 (6 waves per SIMD), 120 with this
// (docs/gpu.md).
fn plant_at(inst: u32, att: Attitude, nu: array<f32, 5>, tau: array<f32, 3>, d: array<f32, DIST_CHANNELS>) -> Derivatives {
    var der = derivatives_at(instances[inst * u32(nu[0] == nu[0])].vehicle, att, nu, tau, d);
    if (setups[si].current != 0u) {
        for (var k = 0u; k < 3u; k = k + 1u) {
            der.eta_dot[k] = der.eta_dot[k] + states[inst].vc[k];
        }
    }
    return der;
}

// `dynamics_at`: `dynamics` with the time-dependent terms already evaluated: the continuous
// controller on the true state, its command through the actuators' limits (when the study has
// them), the plant.
fn dynamics_at(inst: u32, tt: TimeTerms, gm: array<f32, DIST_CHANNELS>, x: array<f32, STATE_N>) -> Eval {
    let eta = state_eta(x);
    let nu = state_nu(x);
    let att = attitude_of(eta[3], eta[4]);
    let law = law_at(inst, tt, att, eta, nu, x);
    var ev: Eval;
    for (var i = 0u; i < 3u; i = i + 1u) {
        ev.dx[STATE_ALPHA_C + i] = law.dctrl[i];
        ev.dx[STATE_LAMBDA + i] = law.dctrl[3u + i];
        ev.dx[STATE_H_HAT + i] = law.dctrl[6u + i];
    }
    var tau = law.tau;
    ev.sat = NONE_U32;
    if (SIX_DOF_BUILD) {
        // The demand through the allocation at the surge speed; the plant integrates the
        // commands, and `tau` is what its propeller and fins deliver (src/sim/six_dof.rs).
        var d = tt.d_det;
        for (var k = 0u; k < DIST_CHANNELS; k = k + 1u) {
            d[k] = d[k] + gm[k];
        }
        let a = six_allocate(law.tau, nu[0]);
        var dx = ev.dx;
        tau = six_plant_into(inst, x, a.cmd, d, &dx);
        ev.dx = dx;
        ev.sat = a.sat;
    } else {
        if (setups[si].actuators != 0u) {
            tau = actuator_saturate(inst, law.tau, nu[0]);
        }
        var d = tt.d_det;
        for (var k = 0u; k < DIST_CHANNELS; k = k + 1u) {
            d[k] = d[k] + gm[k];
        }
        let der = plant_at(inst, att, nu, tau, d);
        for (var k = 0u; k < 5u; k = k + 1u) {
            ev.dx[STATE_ETA + k] = der.eta_dot[k];
            ev.dx[STATE_NU + k] = der.nu_dot[k];
        }
    }
    ev.z = law.z;
    ev.pd = tt.pd;
    ev.beta = tt.beta;
    ev.tau = tau;
    ev.tau_cmd = law.tau;
    ev.breached = law.breached;
    return ev;
}

// `init_controller`: the controller's states in `x` started from the pose `eta` and velocities
// `nu` it reads at t = 0 (true or measured): alpha_c(0) = alpha_m(0), the estimates at their
// initial values.
fn init_controller(inst: u32, eta: array<f32, 5>, nu: array<f32, 5>, x: ptr<function, array<f32, STATE_N>>) {
    if (LAW_BUILD == LAW_FILE) {
        law_file_init(inst, eta, nu, x);
    }
    if (setups[si].law == LAW_PATTERN) {
        let re = reference_eval(0.0);
        let errors = tracking_errors(eta, re.pd, setups[si].sign);
        let kin = error_kinematics(eta, nu, re.pd_dot, errors, setups[si].sign);
        var z = error_channels(errors);
        z[0] = z[0] - setups[si].rho_standoff_m;
        for (var j = 0u; j < 3u; j = j + 1u) {
            let gains = setups[si].gains[j];
            let fb = funnel_eval(setups[si].funnels[j], 0.0);
            let vl = virtual_law(setups[si].barrier, gains, z[j], fb.x, fb.y, kin.g[j], kin.r[j]);
            (*x)[STATE_ALPHA_C + j] = vl.alpha - gains.kappa * vl.gamma;
            (*x)[STATE_LAMBDA + j] = gains.lambda0;
            (*x)[STATE_H_HAT + j] = gains.h0;
        }
    }
}

// `initial_state`: the plant's start and `init_controller` from it.
fn initial_state(inst: u32) -> array<f32, STATE_N> {
    var x: array<f32, STATE_N>;
    let eta0 = instances[inst].eta0;
    let nu0 = instances[inst].nu0;
    for (var k = 0u; k < 5u; k = k + 1u) {
        x[STATE_ETA + k] = eta0[k];
        x[STATE_NU + k] = nu0[k];
    }
    init_controller(inst, eta0, nu0, &x);
    return x;
}

// `divergence`: why the state counts as diverged, or NONE_U32.
fn divergence(x: array<f32, STATE_N>) -> u32 {
    for (var i = 0u; i < STATE_N; i = i + 1u) {
        if (!is_finite(x[i])) {
            return DIVERGE_NON_FINITE;
        }
    }
    let p = setups[si].limits.max_abs_position_m;
    let s = setups[si].limits.max_speed_mps;
    let w = setups[si].limits.max_rate_radps;
    if (abs(x[0]) > p || abs(x[1]) > p || abs(x[2]) > p) {
        return DIVERGE_POSITION;
    } else if (abs(x[3]) > setups[si].limits.max_abs_pitch_rad) {
        return DIVERGE_PITCH;
    } else if (SIX_DOF_BUILD && six_roll_beyond(x)) {
        return DIVERGE_ROLL;
    } else if (abs(x[5]) > s || abs(x[6]) > s || abs(x[7]) > s) {
        return DIVERGE_SPEED;
    } else if (abs(x[8]) > w || abs(x[9]) > w || (SIX_DOF_BUILD && six_p_beyond(x, w))) {
        return DIVERGE_RATE;
    }
    return NONE_U32;
}

// `GaussMarkov::new`: the process at step 0, drawn from its stationary law.
fn gm_new(inst: u32) {
    let sample = instances[inst].sample;
    for (var k = 0u; k < DIST_CHANNELS; k = k + 1u) {
        let c = instances[inst].disturbance[k];
        states[inst].gm[k] = 0.0;
        states[inst].gm_a[k] = 0.0;
        states[inst].gm_b[k] = 0.0;
        if (c.gm_sigma != 0.0) {
            let a = exp_(-setups[si].dt / c.gm_tau);
            states[inst].gm_a[k] = a;
            states[inst].gm_b[k] = c.gm_sigma * sqrt(1.0 - a * a);
            states[inst].gm[k] = c.gm_sigma * gm_noise(sample, 0u, k);
        }
    }
}

// `GaussMarkov::advance`: from step `step` to `step + 1`. The coefficients `a`, `b` stay in
// `states` (constant through a run) and are read where used.
fn gm_advance(inst: u32, gm: ptr<function, array<f32, DIST_CHANNELS>>, step: u32) {
    let sample = instances[inst].sample;
    for (var k = 0u; k < DIST_CHANNELS; k = k + 1u) {
        let b = states[inst].gm_b[k];
        if (b != 0.0) {
            (*gm)[k] = states[inst].gm_a[k] * (*gm)[k] + b * gm_noise(sample, step + 1u, k);
        }
    }
}

// `Accumulator::observe`: records step point `k` in `outcomes[inst]` (the accumulator stays in
// the storage buffer: kept in registers through the step, it costs more registers than a GPU has).
// The step's integrands wait in `pend_*` until the step is complete (`acc_commit`).
fn acc_observe(inst: u32, k: u32, z: array<f32, 3>, beta: array<f32, 3>, tau: array<f32, 3>, dt: f32, integrate: bool) {
    var bits = 0u;
    for (var j = 0u; j < 3u; j = j + 1u) {
        let a = abs(z[j]);
        let ratio = a / beta[j];
        if (ratio > outcomes[inst].peak_ratio[j]) {
            outcomes[inst].peak_ratio[j] = ratio;
        }
        if (ratio >= 1.0) {
            if (outcomes[inst].first_violation[j] == NONE_U32) {
                outcomes[inst].first_violation[j] = k;
            }
            if (integrate) {
                bits = bits | (1u << j);
            }
        }
        if (a > setups[si].funnels[j].settle_band) {
            outcomes[inst].last_outside_band[j] = k;
        }
        let ta = abs(tau[j]);
        if (ta > outcomes[inst].tau_peak[j]) {
            outcomes[inst].tau_peak[j] = ta;
        }
        var pend = vec2<f32>(0.0, 0.0);
        if (integrate) {
            pend = vec2<f32>(a * dt, tau[j] * tau[j] * dt);
        }
        outcomes[inst].pend_iae[j] = pend.x;
        outcomes[inst].pend_tau_sq[j] = pend.y;
    }
    outcomes[inst].pend_bits = bits;
    // `z[0]` is `rho_e - rho_d` (`rho_d`: the Pattern law's stand-off); the metric is of `rho_e`
    // itself (`Accumulator::rho_d`; the host's unpacker leaves it 0).
    var rho_d = 0.0;
    if (setups[si].law == LAW_PATTERN) {
        rho_d = setups[si].rho_standoff_m;
    }
    var rho_e = z[0];
    if (rho_d != 0.0) {
        rho_e = z[0] + rho_d;
    }
    if (rho_e < outcomes[inst].min_rho) {
        outcomes[inst].min_rho = rho_e;
    }
}

// `Accumulator::observe_limits`: how close the state `x` is to the divergence limits
// (`outcome::limit_ratios`, the same comparisons; a NaN ratio never compares greater). Written
// without loops (llvmpipe's loop budget).
fn acc_observe_limits(inst: u32, x: array<f32, STATE_N>) {
    var p = abs(x[0]);
    if (abs(x[1]) > p) { p = abs(x[1]); }
    if (abs(x[2]) > p) { p = abs(x[2]); }
    var s = abs(x[5]);
    if (abs(x[6]) > s) { s = abs(x[6]); }
    if (abs(x[7]) > s) { s = abs(x[7]); }
    var w = abs(x[8]);
    if (abs(x[9]) > w) { w = abs(x[9]); }
    var pitch = abs(x[3]) / setups[si].limits.max_abs_pitch_rad;
    if (SIX_DOF_BUILD) {
        // Pitch or roll, the larger (`limit_ratios`), and the roll's peak.
        let roll = six_observe_roll(inst, x);
        if (roll > pitch) { pitch = roll; }
    }
    let r = array<f32, 4>(
        p / setups[si].limits.max_abs_position_m,
        pitch,
        s / setups[si].limits.max_speed_mps,
        w / setups[si].limits.max_rate_radps,
    );
    if (r[0] > outcomes[inst].limit_peak[0]) { outcomes[inst].limit_peak[0] = r[0]; }
    if (r[1] > outcomes[inst].limit_peak[1]) { outcomes[inst].limit_peak[1] = r[1]; }
    if (r[2] > outcomes[inst].limit_peak[2]) { outcomes[inst].limit_peak[2] = r[2]; }
    if (r[3] > outcomes[inst].limit_peak[3]) { outcomes[inst].limit_peak[3] = r[3]; }
}

// `Simulation::done`: the run ended at step `k` with `status` (the host turns this into the
// `Outcome` by `Accumulator::finish`).
fn sim_done(inst: u32, status: u32, detail: u32, event_k: u32, event_frac: f32, k: u32) {
    outcomes[inst].status = status;
    outcomes[inst].detail = detail;
    outcomes[inst].event_k = event_k;
    outcomes[inst].event_frac = event_frac;
    outcomes[inst].k_end = k;
}

// `Accumulator::observe_command`: the controller's command `cmd` at a step point, and whether
// each actuator saturates over the step from it (with actuators in the study): bit `j` of `sat`
// (the sampled loop's `sat_bits`), or with `sat` NONE_U32 `cmd` beyond its limits at surge speed
// `u` (the continuous loop; `PointView::saturated`).
fn acc_observe_command(inst: u32, cmd: array<f32, 3>, u: f32, sat: u32, integrate: bool) {
    for (var j = 0u; j < 3u; j = j + 1u) {
        let a = abs(cmd[j]);
        if (a > outcomes[inst].cmd_peak[j]) {
            outcomes[inst].cmd_peak[j] = a;
        }
        if (integrate && (setups[si].actuators != 0u || SIX_DOF_BUILD)) {
            var beyond = ((sat >> j) & 1u) != 0u;
            if (sat == NONE_U32) {
                let lim = actuator_limits(inst, j, u);
                beyond = cmd[j] < lim.x || cmd[j] > lim.y;
            }
            if (beyond) {
                outcomes[inst].pend_bits = outcomes[inst].pend_bits | (8u << j);
            }
        }
    }
}

// `Accumulator::commit`: the step begun at the last recorded point is complete; its terms join
// the integrals.
fn acc_commit(inst: u32) {
    let bits = outcomes[inst].pend_bits;
    for (var j = 0u; j < 3u; j = j + 1u) {
        outcomes[inst].iae[j] = outcomes[inst].iae[j] + outcomes[inst].pend_iae[j];
        outcomes[inst].tau_sq[j] = outcomes[inst].tau_sq[j] + outcomes[inst].pend_tau_sq[j];
        outcomes[inst].outside_steps[j] = outcomes[inst].outside_steps[j] + ((bits >> j) & 1u);
        outcomes[inst].sat_steps[j] = outcomes[inst].sat_steps[j] + ((bits >> (3u + j)) & 1u);
        outcomes[inst].pend_iae[j] = 0.0;
        outcomes[inst].pend_tau_sq[j] = 0.0;
    }
    outcomes[inst].pend_bits = 0u;
}

// `Track::at_point`: observes step point `k` with the true state `x`, the true errors `z`, the
// funnels `beta`, the inputs the plant receives `tau`, the command `tau_cmd`, the actuators'
// saturation bits `sat` (NONE_U32: from `tau_cmd`, `acc_observe_command`) and the barrier's
// breach bits. Returns true when the run ends there.
fn at_point(inst: u32, k: u32, x: array<f32, STATE_N>, z: array<f32, 3>, beta: array<f32, 3>, tau: array<f32, 3>, tau_cmd: array<f32, 3>, sat: u32, breached: u32) -> bool {
    let dt = setups[si].dt;
    acc_observe_limits(inst, x);
    if (k == 0u && (!(abs(z[0]) < beta[0]) || !(abs(z[1]) < beta[1]) || !(abs(z[2]) < beta[2]))) {
        // Not integrated: record only the errors (the inputs there are meaningless).
        acc_observe(inst, k, z, beta, array<f32, 3>(0.0, 0.0, 0.0), dt, false);
        sim_done(inst, STATUS_INFEASIBLE_AT_T0, 0u, 0u, 0.0, k);
        return true;
    }
    var cause = divergence(x);
    // With a law file every non-finite value is the law's (`Track::at_point`).
    if (LAW_BUILD == LAW_FILE && cause == DIVERGE_NON_FINITE) {
        cause = DIVERGE_LAW_NONFINITE;
    }
    if (cause != NONE_U32) {
        sim_done(inst, STATUS_DIVERGED, cause, k, 0.0, k);
        return true;
    }
    // A breach before the inputs are looked at (past its barrier the law is undefined); only the
    // errors are recorded.
    if (breached != 0u) {
        acc_observe(inst, k, z, beta, array<f32, 3>(0.0, 0.0, 0.0), dt, false);
        sim_done(inst, STATUS_BARRIER_BREACHED, breached, k, 0.0, k);
        return true;
    }
    if (!(is_finite(tau[0]) && is_finite(tau[1]) && is_finite(tau[2]) && is_finite(tau_cmd[0]) && is_finite(tau_cmd[1]) && is_finite(tau_cmd[2]))) {
        sim_done(inst, STATUS_DIVERGED, select(DIVERGE_NON_FINITE, DIVERGE_LAW_NONFINITE, LAW_BUILD == LAW_FILE), k, 0.0, k);
        return true;
    }
    let last = k == setups[si].steps;
    acc_observe(inst, k, z, beta, tau, dt, !last);
    acc_observe_command(inst, tau_cmd, x[STATE_NU], sat, !last);
    if (last) {
        let fv = outcomes[inst].first_violation;
        let violated = fv[0] != NONE_U32 || fv[1] != NONE_U32 || fv[2] != NONE_U32;
        sim_done(inst, select(STATUS_OK, STATUS_BOUND_VIOLATED, violated), 0u, NONE_U32, 0.0, k);
        return true;
    }
    return false;
}

// `Track::advance`: the step's integrals complete, the Gauss-Markov currents `gm` and the water
// current stepped from step `k`.
fn track_advance(inst: u32, gm: ptr<function, array<f32, DIST_CHANNELS>>, k: u32) {
    acc_commit(inst);
    gm_advance(inst, gm, k);
    water_advance(inst, k);
}

// `Simulation::step`: observes step point `*k` (closed loop `ev`) and, unless the run ends there,
// advances one RK4 step of `x` (and of the Gauss-Markov currents `gm`). Returns true when the run
// is over. The next step point's time terms are evaluated afresh by the caller: that is what the
// CPU's `Simulation::now` holds (`end` when `t_next == end.t`, the same function of the same time).
fn sim_step(inst: u32, x: ptr<function, array<f32, STATE_N>>, gm: ptr<function, array<f32, DIST_CHANNELS>>, kp: ptr<function, u32>, ev: Eval) -> bool {
    let k = *kp;
    let dt = setups[si].dt;
    if (at_point(inst, k, *x, ev.z, ev.beta, ev.tau, ev.tau_cmd, ev.sat, ev.breached)) {
        return true;
    }
    // `rk4_step`; a barrier breach at an inner stage stops the run at that stage's time. Stages
    // 2-4 are one loop: one copy of the closed loop in the kernel, and each stage evaluates its
    // time terms afresh (stage 3 repeats stage 2's), so nothing of a stage but the running sum
    // stays live into the next (docs/gpu.md#fit-on-real-gpus-registers-spills-occupancy).
    // The slopes are summed as they come (`k1 + 2 k2`, then `+ 2 k3`, then `+ k4`), so that one
    // running sum, not three slopes, stays live through the later stages: the last bits differ
    // from the CPU's `x + (k1 + (k2 + k3) 2 + k4) dt/6`, within `auvmc verify`'s tolerances.
    let t = f32(k) * dt;
    if (SIX_DOF_BUILD) {
        // The 6-DOF plant: the step's start and its running sum wait in memory (`states`) through
        // the stages, not in registers (the same values: 192 -> 128 VGPRs for the pattern laws'
        // kernel on navi21, docs/gpu.md).
        store_state(inst, *x);
        for (var i = 0u; i < STATE_N; i = i + 1u) {
            states[inst].rk4[i] = ev.dx[i];
        }
        var slope6 = ev.dx;
        for (var s = 1u; s < 4u; s = s + 1u) {
            let last = s == 3u;
            let h = select(dt / 2.0, dt, last);
            var xs = load_state(inst);
            for (var i = 0u; i < STATE_N; i = i + 1u) {
                xs[i] = xs[i] + slope6[i] * h;
            }
            let e = dynamics_at(inst, time_terms_at(inst, t + h), *gm, xs);
            if (e.breached != 0u) {
                sim_done(inst, STATUS_BARRIER_BREACHED, e.breached, k, select(0.5, 1.0, last), k);
                return true;
            }
            let w = select(2.0, 1.0, last);
            for (var i = 0u; i < STATE_N; i = i + 1u) {
                states[inst].rk4[i] = states[inst].rk4[i] + e.dx[i] * w;
            }
            slope6 = e.dx;
        }
        let x0 = load_state(inst);
        let w6 = dt / 6.0;
        for (var i = 0u; i < STATE_N; i = i + 1u) {
            (*x)[i] = x0[i] + states[inst].rk4[i] * w6;
        }
        track_advance(inst, gm, k);
        *kp = k + 1u;
        return false;
    }
    var acc = ev.dx;
    var slope = ev.dx;
    for (var s = 1u; s < 4u; s = s + 1u) {
        // Stage 4 sits at t + dt, the next step point at (k + 1) dt: equal but for rounding, and
        // both are kept as they are (as on the CPU).
        let last = s == 3u;
        let h = select(dt / 2.0, dt, last);
        var xs: array<f32, STATE_N>;
        for (var i = 0u; i < STATE_N; i = i + 1u) {
            xs[i] = (*x)[i] + slope[i] * h;
        }
        let e = dynamics_at(inst, time_terms_at(inst, t + h), *gm, xs);
        if (e.breached != 0u) {
            sim_done(inst, STATUS_BARRIER_BREACHED, e.breached, k, select(0.5, 1.0, last), k);
            return true;
        }
        // Weight 2 for stages 2 and 3, 1 for stage 4 (exact: the sum is the one written out).
        let w = select(2.0, 1.0, last);
        for (var i = 0u; i < STATE_N; i = i + 1u) {
            acc[i] = acc[i] + e.dx[i] * w;
        }
        slope = e.dx;
    }
    let w6 = dt / 6.0;
    for (var i = 0u; i < STATE_N; i = i + 1u) {
        (*x)[i] = (*x)[i] + acc[i] * w6;
    }
    track_advance(inst, gm, k);
    *kp = k + 1u;
    return false;
}

// `trace_row`: one row of TRACE_ROW floats at step point `k`, written in the slot after the
// instance's last row (`keep_trace_row` keeps it): t, state[STATE_N], tau[3], errors[3], beta[3],
// reference[3], disturbance[5] (`d_det + gm`), tau_cmd[3], errors_measured[3], current[3].
fn write_trace_row(inst: u32, k: u32, x: array<f32, STATE_N>, tau: array<f32, 3>, tau_cmd: array<f32, 3>, z: array<f32, 3>, z_meas: array<f32, 3>, beta: array<f32, 3>, pd: array<f32, 3>, d_det: array<f32, DIST_CHANNELS>, gm: array<f32, DIST_CHANNELS>) {
    let row = outcomes[inst].trace_len;
    if (row >= setups[si].trace_cap) {
        return;
    }
    let t = f32(k) * setups[si].dt;
    var p = (instances[inst].trace_slot * setups[si].trace_cap + row) * TRACE_ROW;
    traces[p] = t;
    p = p + 1u;
    for (var i = 0u; i < STATE_N_PAPER; i = i + 1u) {
        traces[p + i] = x[i];
    }
    p = p + STATE_N_PAPER;
    for (var j = 0u; j < 3u; j = j + 1u) {
        traces[p + j] = tau[j];
        traces[p + 3u + j] = z[j];
        traces[p + 6u + j] = beta[j];
        traces[p + 9u + j] = pd[j];
    }
    p = p + 12u;
    for (var c = 0u; c < DIST_CHANNELS; c = c + 1u) {
        traces[p + c] = d_det[c] + gm[c];
    }
    p = p + DIST_CHANNELS;
    for (var j = 0u; j < 3u; j = j + 1u) {
        traces[p + j] = tau_cmd[j];
        traces[p + 3u + j] = z_meas[j];
        traces[p + 6u + j] = states[inst].vc[j];
    }
    if (SIX_DOF_BUILD) {
        six_trace_tail((instances[inst].trace_slot * setups[si].trace_cap + row) * TRACE_ROW + TRACE_ROW_PAPER, x);
    }
}

// Keeps the row `write_trace_row` wrote last.
fn keep_trace_row(inst: u32) {
    let row = outcomes[inst].trace_len;
    if (row < setups[si].trace_cap) {
        outcomes[inst].trace_len = row + 1u;
    }
}

// `Simulation::new` for every instance of the batch.
@compute @workgroup_size(WORKGROUP_SIZE)
fn init(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let i = instance_of(wid.x, lid);
    if (i == NONE_U32) {
        return;
    }
    // The state written in place, field by field (a local `StateGpu` is too large for registers
    // and would live in scratch memory).
    store_state(i, initial_state(i));
    states[i].k = 0u;
    gm_new(i);
    var o: OutcomeGpu;
    o.status = NONE_U32;
    o.detail = 0u;
    o.event_k = NONE_U32;
    o.event_frac = 0.0;
    o.k_end = 0u;
    o.trace_len = 0u;
    for (var j = 0u; j < 3u; j = j + 1u) {
        o.peak_ratio[j] = 0.0;
        o.first_violation[j] = NONE_U32;
        o.outside_steps[j] = 0u;
        o.last_outside_band[j] = NONE_U32;
        o.iae[j] = 0.0;
        o.tau_peak[j] = 0.0;
        o.tau_sq[j] = 0.0;
        o.cmd_peak[j] = 0.0;
        o.sat_steps[j] = 0u;
        o.pend_iae[j] = 0.0;
        o.pend_tau_sq[j] = 0.0;
    }
    o.pend_bits = 0u;
    o.min_rho = f32_inf();
    o.limit_peak = array<f32, 4>(0.0, 0.0, 0.0, 0.0);
    o.roll_peak = 0.0;
    water_new(i);
    sensors_new(i);
    actuators_new(i);
    outcomes[i] = o;
}

// The loop of `simulate` for `setups[si].chunk_steps` steps of every running instance; counts the
// instances still running in `control.running`.
//
// Some drivers cut loops that run long: llvmpipe (lavapipe) gives each invocation a budget of
// 65535 loop iterations, all loops together, and once it is spent every loop runs its body once
// and exits, silently, leaving half-computed steps. Two checks catch that: the step loop can only
// reach its top again after a complete iteration with budget left (`completed`), and a loop of
// `setups[si].loop_check` (= 2) iterations after it runs only once when the budget is spent (this one
// also covers a budget spent in the last step, which the compiler's loop rotation can hide from
// the first check). A cut invocation reports itself in `control.truncated`; the host then reruns
// the chunk, shorter, from its copy of the state.
// The end of a chunk of either entry point (`step_chunk`, `step_chunk_sampled`): the second
// loop-cut check (the loop of `setups[si].loop_check` iterations), the state written back, and the
// invocation counted as cut (`completed` false or the check cut), running or done (`over`).
fn end_chunk(i: u32, x: array<f32, STATE_N>, gm: array<f32, DIST_CHANNELS>, k: u32, completed: bool, over: bool) {
    var turns = 0u;
    loop {
        turns = turns + 1u;
        if (turns >= setups[si].loop_check) {
            break;
        }
    }
    store_state(i, x);
    states[i].gm = gm;
    states[i].k = k;
    if (!completed || turns != setups[si].loop_check) {
        atomicAdd(&control.truncated, 1u);
    } else if (!over) {
        atomicAdd(&control.running, 1u);
    }
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn step_chunk(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let i = instance_of(wid.x, lid);
    if (i == NONE_U32) {
        return;
    }
    if (outcomes[i].status != NONE_U32) {
        return;
    }
    // What the step needs in registers: the state, the Gauss-Markov currents and the step index.
    var x = load_state(i);
    var gm = states[i].gm;
    var k = states[i].k;
    let traced = instances[i].trace_slot != NONE_U32;
    let every = max(instances[i].trace_every, 1u);
    var over = false;
    var completed = false;
    for (var c = 0u; ; c = c + 1u) {
        if (over || c == setups[si].chunk_steps) {
            completed = true;
            break;
        }
        // The time terms of the current step point (what the CPU's `Simulation::now` holds).
        let now = time_terms_at(i, f32(k) * setups[si].dt);
        let ev = dynamics_at(i, now, gm, x);
        // A traced instance writes the row of this step point before stepping, in the slot after
        // its last row; the row is kept (`trace_len` moves on) on a periodic step point, or when
        // the run ends here (its stop point is always in the trace), and is overwritten
        // otherwise. So nothing of `ev` but its slopes stays live through the RK4 stages.
        let periodic = traced && (k % every == 0u || k == setups[si].steps);
        if (traced) {
            // The continuous controller measures the true errors.
            write_trace_row(i, k, x, ev.tau, ev.tau_cmd, ev.z, ev.z, ev.beta, ev.pd, now.d_det, gm);
        }
        over = sim_step(i, &x, &gm, &k, ev);
        if (traced && (periodic || over)) {
            keep_trace_row(i);
        }
    }
    end_chunk(i, x, gm, k, completed, over);
}
