// The sampled loop: the twin of src/sim/sampled.rs (`simulate_sampled`). The controller runs
// every `setups[si].sample_steps` plant steps on what its sensors give; its command is delayed, held,
// and becomes the actuators' deflection, limited, rate-limited and lagged (`Actuators` of
// shaders/sea.wgsl); the plant integrates the input the deflection delivers at each RK4 stage's
// speed (`actuators_moment`) on its own step. A separate entry point from
// `step_chunk`, so that each kernel's registers are allocated for itself.

// The true state's measured components `(x, y, z, theta, psi, u, v, w, q, r)`.
fn sampled_truth(x: array<f32, STATE_N>) -> array<f32, MEASURED_N> {
    var m: array<f32, MEASURED_N>;
    for (var i = 0u; i < MEASURED_N; i = i + 1u) {
        m[i] = x[STATE_ETA + i];
    }
    return m;
}

// The plant's slope at `xs` with the inputs the deflections `defl` deliver at its surge speed and
// the disturbance accelerations `d` (the controller's states are constant between samples: their
// slope is 0).
fn sampled_plant(inst: u32, defl: array<f32, 3>, d: array<f32, DIST_CHANNELS>, xs: array<f32, STATE_N>) -> array<f32, STATE_N> {
    let eta = state_eta(xs);
    let nu = state_nu(xs);
    let att = attitude_of(eta[3], eta[4]);
    var dx: array<f32, STATE_N>;
    if (SIX_DOF_BUILD) {
        // The 6-DOF plant integrates the held commands (the deflections' slots).
        _ = six_plant_into(inst, xs, defl, d, &dx);
        return dx;
    }
    let der = plant_at(inst, att, nu, actuators_moment(inst, defl, nu[0]), d);
    for (var c = 0u; c < 5u; c = c + 1u) {
        dx[STATE_ETA + c] = der.eta_dot[c];
        dx[STATE_NU + c] = der.nu_dot[c];
    }
    return dx;
}

// `d_det(t) + gm`.
fn sampled_disturbance(inst: u32, t: f32, gm: array<f32, DIST_CHANNELS>) -> array<f32, DIST_CHANNELS> {
    var d = disturbance_deterministic(inst, t);
    for (var c = 0u; c < DIST_CHANNELS; c = c + 1u) {
        d[c] = d[c] + gm[c];
    }
    return d;
}

// One pass of `simulate_sampled`'s loop at step point `*kp`: sensors, the controller at a sample,
// the trace row, `Track::at_point`, the controller's discrete state update, the plant's RK4 step
// and the advance. Returns true when the run is over.
fn sampled_step(inst: u32, x: ptr<function, array<f32, STATE_N>>, gm: ptr<function, array<f32, DIST_CHANNELS>>, kp: ptr<function, u32>, traced: bool, every: u32) -> bool {
    let k = *kp;
    let dt = setups[si].dt;
    let ns = setups[si].sample_steps;
    let ts = f32(ns) * dt;
    let half = dt / 2.0;
    let t = f32(k) * dt;
    let now = time_terms_at(inst, t);
    var z_true: array<f32, 3>;
    var u_true: f32;
    {
        let eta = state_eta(*x);
        let att = attitude_of(eta[3], eta[4]);
        z_true = error_channels(tracking_errors_at(eta, att, now.pd, setups[si].sign));
        if (setups[si].law == LAW_PATTERN && setups[si].rho_standoff_m != 0.0) {
            z_true[0] = z_true[0] - setups[si].rho_standoff_m;
        }
        u_true = (*x)[STATE_NU];
    }
    var breached = 0u;
    let sample = k % ns == 0u;
    var dctrl: array<f32, 9>;
    var alpha_m: array<f32, 3>;
    var next: array<f32, 9>;
    if (setups[si].sensors != 0u) {
        sensors_update(inst, dt, k, sampled_truth(*x));
    }
    if (sample) {
        let m = sensors_read(inst, sampled_truth(*x));
        let eta_m = array<f32, 5>(m[0], m[1], m[2], m[3], m[4]);
        let nu_m = array<f32, 5>(m[5], m[6], m[7], m[8], m[9]);
        if (k == 0u) {
            // `run_sampled`: the start from the measured state, channel by channel where it is
            // finite (a measured start outside a funnel keeps the true state's and breaches).
            var xm = *x;
            init_controller(inst, eta_m, nu_m, &xm);
            for (var c = STATE_ALPHA_C; c < STATE_N; c = c + 1u) {
                if (is_finite(xm[c])) {
                    (*x)[c] = xm[c];
                }
            }
        }
        let att_m = attitude_of(eta_m[3], eta_m[4]);
        let law = law_at(inst, now, att_m, eta_m, nu_m, *x);
        breached = law.breached;
        states[inst].cmd = law.tau;
        states[inst].z_meas = law.z;
        if (SIX_DOF_BUILD) {
            // The controller's computer allocates its demand at the surge speed it measures;
            // the commands go out through the delay line.
            let a = six_allocate(law.tau, nu_m[0]);
            states[inst].sat_bits = a.sat;
            actuators_sample(inst, a.cmd, u_true, ts);
        } else {
            actuators_sample(inst, law.tau, u_true, ts);
        }
        dctrl = law.dctrl;
        alpha_m = law.alpha_m;
        next = law.next;
    }
    let defl = states[inst].deflection;
    // The 6-DOF plant: what its propeller and fins deliver at the step point is its input.
    var delivered: array<f32, 3>;
    if (SIX_DOF_BUILD) {
        delivered = six_delivered_at(inst, *x);
    } else {
        delivered = actuators_moment(inst, defl, u_true);
    }
    let cmd = states[inst].cmd;
    let periodic = traced && (k % every == 0u || k == setups[si].steps);
    if (traced) {
        write_trace_row(inst, k, *x, delivered, cmd, z_true, states[inst].z_meas, now.beta, now.pd, now.d_det, *gm);
    }
    let over = at_point(inst, k, *x, z_true, now.beta, delivered, cmd, states[inst].sat_bits, breached);
    if (traced && (periodic || over)) {
        keep_trace_row(inst);
    }
    if (over) {
        return true;
    }
    // The controller's states advance once per sample: the DSC filter exactly for its held input,
    // the adaptive estimates by forward Euler.
    if (sample && LAW_BUILD == LAW_FILE) {
        // A law file's states: its `on_sample` updates (or forward Euler of its `der`).
        for (var i = 0u; i < 9u; i = i + 1u) {
            (*x)[STATE_ALPHA_C + i] = next[i];
        }
    } else if (sample) {
        if (setups[si].law == LAW_PATTERN) {
            for (var j = 0u; j < 3u; j = j + 1u) {
                let decay = exp_(-ts / setups[si].gains[j].kappa);
                let a = alpha_m[j];
                (*x)[STATE_ALPHA_C + j] = a + ((*x)[STATE_ALPHA_C + j] - a) * decay;
            }
        }
        for (var i = 3u; i < 9u; i = i + 1u) {
            (*x)[STATE_ALPHA_C + i] = (*x)[STATE_ALPHA_C + i] + ts * dctrl[i];
        }
    }
    // The plant with the delivered inputs; the controller's states are constant in between.
    var d = now.d_det;
    for (var c = 0u; c < DIST_CHANNELS; c = c + 1u) {
        d[c] = d[c] + (*gm)[c];
    }
    if (SIX_DOF_BUILD) {
        // The 6-DOF plant's stages as a loop (one copy of the plant in the kernel), the slopes
        // summed as they come, as `sim_step` does (the last bits differ from the CPU's order).
        // Each stage's disturbance and commands are evaluated where it uses them (nothing of
        // them stays live through the other stages).
        var slope = sampled_plant(inst, defl, d, *x);
        var acc = slope;
        for (var s = 1u; s < 4u; s = s + 1u) {
            let last = s == 3u;
            let h = select(half, dt, last);
            var xs: array<f32, STATE_N>;
            for (var i = 0u; i < STATE_N; i = i + 1u) {
                xs[i] = (*x)[i] + slope[i] * h;
            }
            slope = sampled_plant(inst, actuators_at_stage(inst, !last), sampled_disturbance(inst, t + h, *gm), xs);
            let w = select(2.0, 1.0, last);
            for (var i = 0u; i < STATE_N; i = i + 1u) {
                acc[i] = acc[i] + slope[i] * w;
            }
        }
        let w6 = dt / 6.0;
        for (var i = 0u; i < STATE_N; i = i + 1u) {
            (*x)[i] = (*x)[i] + acc[i] * w6;
        }
        states[inst].deflection = actuators_at_stage(inst, false);
        track_advance(inst, gm, k);
        *kp = k + 1u;
        return false;
    }
    let k1 = sampled_plant(inst, defl, d, *x);
    let d_mid = sampled_disturbance(inst, t + half, *gm);
    let tau_mid = actuators_at_stage(inst, true);
    var xs: array<f32, STATE_N>;
    for (var i = 0u; i < STATE_N; i = i + 1u) {
        xs[i] = (*x)[i] + k1[i] * half;
    }
    let k2 = sampled_plant(inst, tau_mid, d_mid, xs);
    for (var i = 0u; i < STATE_N; i = i + 1u) {
        xs[i] = (*x)[i] + k2[i] * half;
    }
    let k3 = sampled_plant(inst, tau_mid, d_mid, xs);
    for (var i = 0u; i < STATE_N; i = i + 1u) {
        xs[i] = (*x)[i] + k3[i] * dt;
    }
    let tau_end = actuators_at_stage(inst, false);
    let k4 = sampled_plant(inst, tau_end, sampled_disturbance(inst, t + dt, *gm), xs);
    // `rk4_step`'s order: `x + (k1 + (k2 + k3) 2 + k4) dt/6`.
    let w6 = dt / 6.0;
    for (var i = 0u; i < STATE_N; i = i + 1u) {
        (*x)[i] = (*x)[i] + (k1[i] + (k2[i] + k3[i]) * 2.0 + k4[i]) * w6;
    }
    // `Actuators::advance`: the lag's output one plant step on.
    states[inst].deflection = tau_end;
    track_advance(inst, gm, k);
    *kp = k + 1u;
    return false;
}

// The loop of `simulate_sampled` for `setups[si].chunk_steps` steps of every running instance: as
// `step_chunk` (the same loop-cut checks and counters), with the sampled loop's step.
@compute @workgroup_size(WORKGROUP_SIZE)
fn step_chunk_sampled(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let i = instance_of(wid.x, lid);
    if (i == NONE_U32) {
        return;
    }
    if (outcomes[i].status != NONE_U32) {
        return;
    }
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
        over = sampled_step(i, &x, &gm, &k, traced, every);
    }
    end_chunk(i, x, gm, k, completed, over);
}
