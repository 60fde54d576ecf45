// The structs shared with the host: twins of the #[repr(C)] types of src/backend/gpu/layout.rs.
// Only f32 and u32 scalars and fixed arrays of them (alignment 4, no vec3 padding); a test reflects
// these with naga and checks every size and offset against Rust. Booleans are u32 (0 or 1);
// `NONE_U32` stands for Rust's `None`.

// `Sine` of src/model/reference.rs.
struct SineGpu {
    amp: f32,
    freq: f32,
    phase: f32,
}

// `Signal` of src/model/reference.rs.
struct SignalGpu {
    offset: f32,
    slope: f32,
    sines: array<SineGpu, MAX_SINES>,
}

// `Funnel` of src/model/funnel.rs.
struct FunnelGpu {
    beta_0: f32,
    beta_inf: f32,
    rate: f32,
    settle_band: f32,
}

// `ChannelGains` of src/control/mod.rs, as `Controller::effective_gains` returns them.
struct GainsGpu {
    k: f32,
    k1: f32,
    kc: f32,
    kc1: f32,
    kappa: f32,
    kappa1: f32,
    k_lambda: f32,
    k_lambda1: f32,
    k_h: f32,
    k_h1: f32,
    l: f32,
    mlp_b: f32,
    eps: f32,
    lambda0: f32,
    h0: f32,
}

// `Rbf` of src/control/mod.rs.
struct RbfGpu {
    n_levels: u32,
    levels: array<f32, MAX_RBF_LEVELS>,
    width: f32,
}

// `Vehicle` of src/model/vehicle.rs.
struct VehicleGpu {
    m11: f32,
    m22: f32,
    m33: f32,
    m55: f32,
    m66: f32,
    d11: f32,
    d22: f32,
    d33: f32,
    d55: f32,
    d66: f32,
    rho_g_gml: f32,
}

// `Limits` of src/sim/mod.rs.
struct LimitsGpu {
    max_abs_position_m: f32,
    max_speed_mps: f32,
    max_rate_radps: f32,
    max_abs_pitch_rad: f32,
}

// `DisturbanceChannel` of src/model/disturbance.rs.
struct DisturbanceChannelGpu {
    bias: f32,
    sines: array<SineGpu, MAX_SINES>,
    gm_sigma: f32,
    gm_tau: f32,
}

// What every instance of a batch shares: `Setup<f32>` plus the batch's dispatch parameters.
struct SetupGpu {
    reference: array<SignalGpu, 3>,
    funnels: array<FunnelGpu, 3>,
    gains: array<GainsGpu, 3>,
    rbf: RbfGpu,
    nominal: VehicleGpu,
    limits: LimitsGpu,
    open_loop_tau: array<f32, 3>,
    dt: f32,
    steps: u32,
    seed_lo: u32,
    seed_hi: u32,
    // `Convention::sign`: +1 (paper) or -1 (mirrored).
    sign: f32,
    // LAW_PATTERN or LAW_OPEN_LOOP.
    law: u32,
    // BARRIER_TAN, BARRIER_LOG or BARRIER_QUADRATIC.
    barrier: u32,
    finite_time: u32,
    mlp: u32,
    nominal_compensation: u32,
    exact_e1: u32,
    // `Controller::has_barrier`.
    has_barrier: u32,
    // Instances in this batch.
    n_instances: u32,
    // Rows per trace slot.
    trace_cap: u32,
    // Steps of the next `step_chunk` dispatch (rewritten by the host before each).
    chunk_steps: u32,
    // Iterations of the loop-budget check of `step_chunk` (2).
    loop_check: u32,
}

// What varies per instance: `Instance<f32>` plus where its trace goes.
struct InstanceGpu {
    sample: u32,
    // Trace slot, or NONE_U32 for an untraced instance.
    trace_slot: u32,
    // A trace row every `trace_every` steps (and at the last and the stop step point).
    trace_every: u32,
    vehicle: VehicleGpu,
    eta0: array<f32, 5>,
    nu0: array<f32, 5>,
    disturbance: array<DisturbanceChannelGpu, DIST_CHANNELS>,
}

// The integration state of one instance between dispatches (never read back).
struct StateGpu {
    x: array<f32, STATE_N>,
    // `GaussMarkov`: current values, `a = exp(-dt/T)`, `b = sigma sqrt(1 - a^2)`.
    gm: array<f32, DIST_CHANNELS>,
    gm_a: array<f32, DIST_CHANNELS>,
    gm_b: array<f32, DIST_CHANNELS>,
    // Current step index.
    k: u32,
}

// The outcome of one instance (read back): how it ended and the `Accumulator<f32>`.
struct OutcomeGpu {
    // `Status::code`, or NONE_U32 while the run goes on.
    status: u32,
    // The breach mask (BarrierBreached) or `DivergeCause::code` (Diverged); 0 otherwise.
    detail: u32,
    // Step and fraction of dt of the event, or NONE_U32 (no event: the run reached the horizon).
    event_k: u32,
    event_frac: f32,
    // Step reached.
    k_end: u32,
    // Trace rows written.
    trace_len: u32,
    peak_ratio: array<f32, 3>,
    first_violation: array<u32, 3>,
    outside_steps: array<u32, 3>,
    last_outside_band: array<u32, 3>,
    iae: array<f32, 3>,
    tau_peak: array<f32, 3>,
    tau_sq: array<f32, 3>,
    min_rho: f32,
}

// The batch's control words, cleared before each `step_chunk`.
struct ControlGpu {
    // Instances still running after the dispatch.
    running: atomic<u32>,
    // Invocations whose loops the driver cut short (see `step_chunk`).
    truncated: atomic<u32>,
}
