// The 6-DOF plant in the simulator kernels: the twin of src/sim/six_dof.rs and of
// `SixDof::allocate`. Only a module built for the 6-DOF plant (`SIX_DOF_BUILD`,
// `shader::source_for`'s `six_dof`) holds this part; the others hold stubs of the same
// functions (`shader::six_dof_stubs`) that the constant keeps from being called. The augmented
// state has STATE_N = 24 entries here: the 5-DOF plant's and the controller's (`StateGpu::x`),
// then phi, p, n_rpm, delta_r, delta_s (`StateGpu::x6`).

// The setup whose plant parameters an evaluation reads (`SIX_P` is `setups[six_at].six_dof`):
// `si`, from an index the compiler cannot prove the same at every evaluation: `si`, or 0 where
// the surge speed is NaN (the run is then non-finite whatever it reads, and ends at its next
// step point). Read from `si` itself, the plant's 200 parameter words are hoisted out of the
// step and stage loops and stay live in scalar registers, which spill (docs/gpu.md).
var<private> six_at: u32;

// `StateGpu::x` and `x6` as one augmented state.
fn load_state(i: u32) -> array<f32, STATE_N> {
    var x: array<f32, STATE_N>;
    for (var c = 0u; c < STATE_N_PAPER; c = c + 1u) {
        x[c] = states[i].x[c];
    }
    for (var c = 0u; c < STATE_N - STATE_N_PAPER; c = c + 1u) {
        x[STATE_N_PAPER + c] = states[i].x6[c];
    }
    return x;
}

fn store_state(i: u32, x: array<f32, STATE_N>) {
    for (var c = 0u; c < STATE_N_PAPER; c = c + 1u) {
        states[i].x[c] = x[c];
    }
    for (var c = 0u; c < STATE_N - STATE_N_PAPER; c = c + 1u) {
        states[i].x6[c] = x[STATE_N_PAPER + c];
    }
}

// `six_dof::plant_state`: the model's state (`SLOTS`) out of the augmented state.
fn six_plant_state(x: array<f32, STATE_N>) -> array<f32, 15> {
    return array<f32, 15>(
        x[STATE_ETA], x[STATE_ETA + 1u], x[STATE_ETA + 2u], x[STATE_PHI], x[STATE_ETA + 3u], x[STATE_ETA + 4u],
        x[STATE_NU], x[STATE_NU + 1u], x[STATE_NU + 2u], x[STATE_P], x[STATE_NU + 3u], x[STATE_NU + 4u],
        x[STATE_RPM], x[STATE_DELTA_R], x[STATE_DELTA_S],
    );
}

// `six_dof::plant_at`: the plant part of the derivative written into `dx` (the commands `cmd`,
// the disturbance accelerations `d` on u, v, w, q, r, the water current of this step), and what
// the propeller and fins deliver.
fn six_plant_into(inst: u32, x: array<f32, STATE_N>, cmd: array<f32, 3>, d: array<f32, DIST_CHANNELS>, dx: ptr<function, array<f32, STATE_N>>) -> array<f32, 3> {
    SIX_GUARD(x[STATE_NU]);
    let r = six_derivatives(six_plant_state(x), cmd, states[inst].vc);
    (*dx)[STATE_ETA] = r.d[0];
    (*dx)[STATE_ETA + 1u] = r.d[1];
    (*dx)[STATE_ETA + 2u] = r.d[2];
    (*dx)[STATE_PHI] = r.d[3];
    (*dx)[STATE_ETA + 3u] = r.d[4];
    (*dx)[STATE_ETA + 4u] = r.d[5];
    (*dx)[STATE_NU] = r.d[6] + d[0];
    (*dx)[STATE_NU + 1u] = r.d[7] + d[1];
    (*dx)[STATE_NU + 2u] = r.d[8] + d[2];
    (*dx)[STATE_P] = r.d[9];
    (*dx)[STATE_NU + 3u] = r.d[10] + d[3];
    (*dx)[STATE_NU + 4u] = r.d[11] + d[4];
    (*dx)[STATE_RPM] = r.d[12];
    (*dx)[STATE_DELTA_R] = r.d[13];
    (*dx)[STATE_DELTA_S] = r.d[14];
    return r.act;
}

// `SixDof::allocate`'s fin: the deflection for the moment `m = gain delta`, clamped, and
// whether the clamp (or the lack of flow) bound.
fn six_fin_command(lim: f32, gain: f32, m: f32) -> vec2<f32> {
    let ok = abs(gain) > 0.0;
    let free = m / select(1.0, gain, ok);
    let side = select(select(0.0, -lim, m < 0.0), lim, m > 0.0);
    let stalled = select(side, -side, gain < 0.0);
    let want = select(stalled, free, ok);
    let beyond = abs(want) > lim || (!ok && m != 0.0);
    return vec2<f32>(six_clamp(want, -lim, lim), select(0.0, 1.0, beyond));
}

// `SixDof::allocate`: the commands (delta_r_c, delta_s_c, n_c) for the demand (tau_u, tau_q,
// tau_r) at surge speed `u`; `sat` bit j: input j's command was clamped (u: the rpm, q: the stern
// planes, r: the rudder).
fn six_allocate(demand: array<f32, 3>, u: f32) -> SixAllocation {
    SIX_GUARD(u);
    let q_dyn = 0.5 * SIX_P.rho * u * u;
    let g_r = -SIX_P.rudder.x * SIX_P.rudder.cl_delta * q_dyn * SIX_P.rudder.area;
    let g_s = SIX_P.stern_plane.x * SIX_P.stern_plane.cl_delta * q_dyn * SIX_P.stern_plane.area;
    let fr = six_fin_command(SIX_P.rudder.actuator.limit, g_r, demand[2]);
    let fs = six_fin_command(SIX_P.stern_plane.actuator.limit, g_s, demand[1]);

    let x_fins = -q_dyn * SIX_P.rudder.area * SIX_P.rudder.cd_delta2 * fr.x * fr.x - q_dyn * SIX_P.stern_plane.area * SIX_P.stern_plane.cd_delta2 * fs.x * fs.x;
    let dia = SIX_P.propeller.diameter;
    let d2 = dia * dia;
    let k = SIX_P.rho * d2 * d2;
    let thrust = (demand[0] - x_fins) / (1.0 - SIX_P.propeller.thrust_deduction);
    let b = SIX_P.propeller.kt_j * SIX_P.propeller.wake_factor * abs(u) / dia;
    let a = SIX_P.propeller.kt0;
    let c = thrust / k;
    let ahead = (-b + sqrt(b * b + 4.0 * a * c)) / (2.0 * a);
    let astern = -sqrt(-c / a);
    let n = select(ahead, astern, thrust < 0.0);
    let rpm_free = 60.0 * n;
    let lim = SIX_P.propeller.actuator.limit;
    var out: SixAllocation;
    out.cmd = array<f32, 3>(fr.x, fs.x, six_clamp(rpm_free, -lim, lim));
    out.sat = select(0u, 1u, abs(rpm_free) > lim) | (select(0u, 2u, fs.y != 0.0)) | (select(0u, 4u, fr.y != 0.0));
    return out;
}

// `divergence`'s roll test (`max_abs_roll_rad`) and the roll rate's (`max_rate_radps`).
fn six_roll_beyond(x: array<f32, STATE_N>) -> bool {
    return abs(x[STATE_PHI]) > setups[si].max_abs_roll_rad;
}

fn six_p_beyond(x: array<f32, STATE_N>, w: f32) -> bool {
    return abs(x[STATE_P]) > w;
}

// `limit_ratios`' roll ratio, and `Accumulator::roll_peak`.
fn six_observe_roll(inst: u32, x: array<f32, STATE_N>) -> f32 {
    let roll = abs(x[STATE_PHI]);
    if (roll > outcomes[inst].roll_peak) {
        outcomes[inst].roll_peak = roll;
    }
    return roll / setups[si].max_abs_roll_rad;
}

// `six_delivered` at the augmented state `x` with this step's water current.
fn six_delivered_at(inst: u32, x: array<f32, STATE_N>) -> array<f32, 3> {
    SIX_GUARD(x[STATE_NU]);
    return six_delivered(six_plant_state(x), states[inst].vc);
}

// The 6-DOF states at the end of a trace row (`TRACE_ROW_PAPER ..`).
fn six_trace_tail(p: u32, x: array<f32, STATE_N>) {
    for (var c = 0u; c < STATE_N - STATE_N_PAPER; c = c + 1u) {
        traces[p + c] = x[STATE_N_PAPER + c];
    }
}
