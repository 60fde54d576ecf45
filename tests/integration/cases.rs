//! Runs that end in every status and every divergence cause, each made so on purpose, shared by
//! the scalar, SIMD-pack and GPU classification tests.

use auvmc::control::{presets, Law};
use auvmc::model::{Disturbance, Vehicle, VEHICLE_PARAMS};
use auvmc::scenario::{paper_instance, paper_setup};
use auvmc::sim::{DivergeCause, Instance, Setup, Status};

/// One run made to end in `status` (and `cause`).
#[derive(Debug, Clone, Copy)]
pub struct Case {
    pub name: &'static str,
    pub setup: Setup<f64>,
    pub inst: Instance<f64>,
    pub status: Status,
    pub cause: Option<DivergeCause>,
}

/// `s` with its horizon cut to `horizon_s`.
pub fn with_horizon(mut s: Setup<f64>, horizon_s: f64) -> Setup<f64> {
    s.steps = Setup::<f64>::steps_for(horizon_s, s.dt);
    s
}

/// Constant inputs `tau` on the paper's vehicle at rest at `(10, 0, -10)` heading 0.3 rad, no
/// disturbance (the start is inside the paper's funnels).
pub fn open_loop(tau: [f64; 3], horizon_s: f64) -> (Setup<f64>, Instance<f64>) {
    let mut setup = with_horizon(paper_setup("open_loop"), horizon_s);
    setup.controller.law = Law::OpenLoop { tau };
    let mut inst = paper_instance();
    inst.disturbance = Disturbance::none();
    inst.eta0 = [10.0, 0.0, -10.0, 0.0, 0.3];
    (setup, inst)
}

/// Rate [1/s] of a psi funnel that collapses within the first half step (see [`all`]).
pub const COLLAPSE_RATE: f64 = 200.0;

/// `setup` with a psi funnel that falls from pi/2 to 0.58 rad in half a step (dt = 0.01 s), below
/// the paper start's `|psi_e(0)| = 0.83 rad`: every barrier controller breaches it at the second
/// RK4 stage of the first step, whatever it does.
pub fn collapsing_psi_funnel(setup: Setup<f64>) -> Setup<f64> {
    collapsing_funnel(setup, 2, COLLAPSE_RATE)
}

/// `setup` with channel `j`'s funnel falling from its `beta_0` towards 0.005 at `rate` [1/s]. The
/// rho and theta funnels of [`all`] (15 m and pi/6 rad at t = 0) fall to 5.5 m at rate 200 and to
/// 0.075 rad at rate 400 in half a step, below the paper start's `rho_e(0) = 12.25` m and
/// `|theta_e(0)| = 0.217` rad: breached at the second RK4 stage of the first step, in channel `j`
/// alone.
pub fn collapsing_funnel(mut setup: Setup<f64>, j: usize, rate: f64) -> Setup<f64> {
    setup.funnels.channels[j].beta_inf = 0.005;
    setup.funnels.channels[j].rate = rate;
    setup
}

/// The cases of [`all`] breached at the second stage of the first step: name, preset, the
/// channel whose funnel collapses, and its rate [1/s].
pub const STEP_0_BREACHES: [(&str, &str, usize, f64); 4] = [
    ("tan breach in step 0", "tblf", 2, COLLAPSE_RATE),
    ("log breach in step 0", "log_blf", 2, COLLAPSE_RATE),
    ("tan breach of rho in step 0", "tblf", 0, COLLAPSE_RATE),
    (
        "log breach of theta in step 0",
        "log_blf",
        1,
        2.0 * COLLAPSE_RATE,
    ),
];

/// Speed past which [`all`]'s surge case diverges, and the input that drives it there.
pub const SURGE_TAU_N: f64 = 12.0;
pub const SURGE_LIMIT_MPS: f64 = 0.3;
/// Yaw rate limit and input of the rate case.
pub const YAW_TAU_NM: f64 = 3.0;
pub const RATE_LIMIT_RADPS: f64 = 0.1;
/// Position limit of the position case (the start is at x = 10 m, z = -10 m).
pub const POSITION_LIMIT_M: f64 = 12.0;

pub fn all() -> Vec<Case> {
    let case = |name, setup, inst, status, cause| Case {
        name,
        setup,
        inst,
        status,
        cause,
    };
    let mut out = Vec::new();
    out.push(case(
        "ok",
        with_horizon(paper_setup("tblf"), 5.0),
        paper_instance(),
        Status::Ok,
        None,
    ));
    // Backstepping overshoots the rho funnel near t = 1.3 s and reaches the horizon.
    let mut biased = paper_instance();
    biased.disturbance.channels[0].bias = 5.0;
    out.push(case(
        "bound violated",
        with_horizon(paper_setup("backstepping"), 10.0),
        biased,
        Status::BoundViolated,
        None,
    ));
    // A psi funnel that closes faster than the vehicle can turn.
    let mut tan = with_horizon(paper_setup("tblf"), 10.0);
    tan.funnels.channels[2].beta_inf = 0.005;
    tan.funnels.channels[2].rate = 5.0;
    out.push(case(
        "tan breach",
        tan,
        paper_instance(),
        Status::BarrierBreached,
        None,
    ));
    // The same, closing a little slower: the breach falls on a step point (t = 1.6 s) rather than
    // on an inner RK4 stage (found by a scan over the rate).
    let mut tan_point = with_horizon(paper_setup("tblf"), 10.0);
    tan_point.funnels.channels[2].beta_inf = 0.005;
    tan_point.funnels.channels[2].rate = 3.5;
    out.push(case(
        "tan breach at a step point",
        tan_point,
        paper_instance(),
        Status::BarrierBreached,
        None,
    ));
    // Funnels that collapse within half a step, in the psi channel for both barriers and in the
    // rho and the theta channel alone (a pack's stage check looks at every channel).
    for (name, preset, j, rate) in STEP_0_BREACHES {
        out.push(case(
            name,
            collapsing_funnel(with_horizon(paper_setup(preset), 2.0), j, rate),
            paper_instance(),
            Status::BarrierBreached,
            None,
        ));
    }
    // A funnel that collapses is no breach for a controller without a barrier: it is violated.
    out.push(case(
        "quadratic past a collapsing funnel",
        collapsing_psi_funnel(with_horizon(paper_setup("ft_quadratic"), 2.0)),
        paper_instance(),
        Status::BoundViolated,
        None,
    ));
    let mut speed = with_horizon(paper_setup("tblf"), 10.0);
    speed.limits.max_speed_mps = 0.05;
    out.push(case(
        "speed (closed loop)",
        speed,
        paper_instance(),
        Status::Diverged,
        Some(DivergeCause::Speed),
    ));
    let (mut surge, inst) = open_loop([SURGE_TAU_N, 0.0, 0.0], 10.0);
    surge.limits.max_speed_mps = SURGE_LIMIT_MPS;
    out.push(case(
        "speed (open loop)",
        surge,
        inst,
        Status::Diverged,
        Some(DivergeCause::Speed),
    ));
    let (pitch, inst) = open_loop([0.0, 60.0, 0.0], 10.0);
    out.push(case(
        "pitch",
        pitch,
        inst,
        Status::Diverged,
        Some(DivergeCause::Pitch),
    ));
    let (mut rate, inst) = open_loop([0.0, 0.0, YAW_TAU_NM], 10.0);
    rate.limits.max_rate_radps = RATE_LIMIT_RADPS;
    out.push(case(
        "rate",
        rate,
        inst,
        Status::Diverged,
        Some(DivergeCause::Rate),
    ));
    // The 6-DOF plant (the CPU path only): a surge force spins the propeller, whose torque heels
    // the vehicle by about 1 degree, past a roll limit of 0.01 rad.
    let (mut roll, inst) = open_loop([40.0, 0.0, 0.0], 20.0);
    roll.plant = auvmc::sim::Plant::SixDof(auvmc::model::six_dof::SixDofParams::remus100_fossen());
    roll.limits.max_abs_roll_rad = 0.01;
    out.push(case(
        "roll",
        roll,
        inst,
        Status::Diverged,
        Some(DivergeCause::Roll),
    ));
    // A law file whose surge force turns NaN after t = 1.005 s: the RK4 stages of the step from
    // 1.00 s see it, and the point 1.01 s ends the run with the law's own cause.
    let (mut nan, inst) = open_loop([0.0; 3], 5.0);
    let law = auvmc::law::intern(
        "nan.law",
        "out tau_u = select(t > 1.005, sqrt(-1), 0)\nout tau_q = 0\nout tau_r = 0\n",
    )
    .expect("the law checks");
    nan.controller.law = Law::File(auvmc::law::LawRef::new(law));
    out.push(case(
        "law non-finite",
        nan,
        inst,
        Status::Diverged,
        Some(DivergeCause::LawNonFinite),
    ));
    let (mut position, inst) = open_loop([SURGE_TAU_N, 0.0, 0.0], 10.0);
    position.limits.max_abs_position_m = POSITION_LIMIT_M;
    out.push(case(
        "position",
        position,
        inst,
        Status::Diverged,
        Some(DivergeCause::Position),
    ));
    // A massless surge (m11 = 0): the first step's derivative is inf * 0 = NaN.
    let (zero_mass, mut inst) = open_loop([0.0; 3], 10.0);
    inst.vehicle = Vehicle {
        m11: 0.0,
        ..Vehicle::PAPER
    };
    out.push(case(
        "non-finite after one step",
        zero_mass,
        inst,
        Status::Diverged,
        Some(DivergeCause::NonFinite),
    ));
    // A NaN start velocity (the position, hence the funnel check, is fine).
    let mut nan = paper_instance();
    nan.nu0[2] = f64::NAN;
    out.push(case(
        "non-finite start",
        with_horizon(paper_setup("tblf"), 2.0),
        nan,
        Status::Diverged,
        Some(DivergeCause::NonFinite),
    ));
    // The controller's own nominal model massless: its inputs are NaN at t = 0.
    let mut bad_nominal = with_horizon(paper_setup("log_blf"), 2.0);
    bad_nominal.controller = presets::preset(
        "log_blf",
        Vehicle {
            m11: 0.0,
            ..Vehicle::PAPER
        },
    )
    .unwrap();
    out.push(case(
        "non-finite inputs",
        bad_nominal,
        paper_instance(),
        Status::Diverged,
        Some(DivergeCause::NonFinite),
    ));
    let mut far = paper_instance();
    far.eta0[0] = 40.0;
    out.push(case(
        "infeasible",
        with_horizon(paper_setup("tblf"), 10.0),
        far,
        Status::InfeasibleAtT0,
        None,
    ));
    out
}

/// A start facing the other way, for the mirrored convention (error = target minus vehicle):
/// pitch negated and heading turned by pi. Its mirrored errors are the paper-convention errors of
/// `inst`'s start with `theta_e` negated (so it is inside the same symmetric funnels).
pub fn mirrored_start(mut inst: Instance<f64>) -> Instance<f64> {
    inst.eta0[3] = -inst.eta0[3];
    inst.eta0[4] += std::f64::consts::PI;
    inst
}

/// The coasts of [`quadratic_coast`] the tests run, `(channel, x0)` [m/s or rad/s]: every channel,
/// each `x0` large enough that the velocity halves within 10 s (`dq x0 t / m > 1`), pitch's small
/// enough that `theta` stays below 0.6 rad.
pub const QUADRATIC_COASTS: [(usize, f64); 5] = [(0, 1.5), (1, 0.5), (2, 0.4), (3, 0.1), (4, 0.3)];

/// A coasting vehicle with only quadratic damping in one channel (`0` surge, `1` sway, `2` heave,
/// `3` pitch, `4` yaw): the open-loop preset with zero inputs, no linear damping, no restoring
/// moment, no disturbance, started with velocity `x0` in that channel alone (the others stay 0:
/// with one velocity non-zero every coupling term is a product with a zero). The
/// closed form of `m x' = -dq |x| x` is `x(t) = x0 / (1 + dq x0 t / m)` (`x0 > 0`); returns the
/// setup, the instance and `(m, dq)`.
pub fn quadratic_coast(
    channel: usize,
    x0: f64,
    horizon_s: f64,
) -> (Setup<f64>, Instance<f64>, f64, f64) {
    let (mut setup, mut inst) = open_loop([0.0; 3], horizon_s);
    setup.limits.max_abs_position_m = 1e6;
    setup.limits.max_speed_mps = 100.0;
    setup.limits.max_rate_radps = 100.0;
    assert!(channel < 5, "a velocity channel, 0 to 4: {channel}");
    inst.nu0 = [0.0; 5];
    inst.nu0[channel] = x0;
    let undamped = Vehicle {
        d11: 0.0,
        d22: 0.0,
        d33: 0.0,
        d55: 0.0,
        d66: 0.0,
        rho_g_gml: 0.0,
        ..Vehicle::PAPER
    };
    // The quadratic coefficient of each channel [kg/m or kg m²]; the fields `d11q` .. `d66q` are
    // consecutive, in channel order, as the masses `m11` .. `m66` are.
    const DQ: [f64; 5] = [16.0, 12.0, 20.0, 40.0, 9.4];
    let at = |name: &str| VEHICLE_PARAMS.iter().position(|&n| n == name).unwrap();
    let mut a = undamped.to_array();
    a[at("d11q") + channel] = DQ[channel];
    inst.vehicle = Vehicle::from_array(a);
    (setup, inst, a[at("m11") + channel], DQ[channel])
}

/// Surge speed [m/s] of [`lift_glide`].
pub const GLIDE_U_MPS: f64 = 1.5;

/// A vehicle gliding at a constant surge speed `U` ([`GLIDE_U_MPS`], held by the open-loop
/// thrust `d11 U`) with one transverse velocity or rate `x0` in `channel` (1: sway v, 2: heave w,
/// 3: pitch q, 4: yaw r), no disturbance, no restoring moment, and the lift terms of that channel
/// (docs/model.md#1-plant):
///
/// - sway: `Y_uv = -28.6`, and `N_uv = m22 - m11`, which cancels the Munk yaw moment
///   `(m11 - m22) u v` exactly, so `r` stays 0;
/// - heave: `Z_uw = -28.6`, and `M_uw = m11 - m33` (the pitch Munk moment cancelled: `q` stays 0);
/// - pitch: `M_uq = -3.92`, and `Z_uq = -m11` (the heave coupling `m11 u q` cancelled: `w` stays 0);
/// - yaw: `N_ur = -3.92`, and `Y_ur = m11` (the sway coupling `-m11 u r` cancelled: `v` stays 0).
///
/// The channel then obeys `m x' = -(d - c U) x` (`m`, `d` its inertia and linear damping, `c` its
/// lift coefficient), whose closed form is `x(t) = x0 exp(-(d - c U) t / m)`. Returns the setup,
/// the instance, the decay rate `(d - c U) / m` and the rate without the lift `d / m` [1/s].
pub fn lift_glide(
    channel: usize,
    x0: f64,
    horizon_s: f64,
) -> (Setup<f64>, Instance<f64>, f64, f64) {
    let u = GLIDE_U_MPS;
    let v = Vehicle {
        rho_g_gml: 0.0,
        ..Vehicle::PAPER
    };
    let (mut setup, mut inst) = open_loop([v.d11 * u, 0.0, 0.0], horizon_s);
    setup.limits.max_abs_position_m = 1e6;
    setup.limits.max_speed_mps = 100.0;
    setup.limits.max_rate_radps = 100.0;
    inst.nu0 = [u, 0.0, 0.0, 0.0, 0.0];
    inst.nu0[channel] = x0;
    // (lift coefficient, its value, the coefficient that cancels the coupling, its value, the
    // channel's linear damping and inertia)
    let (lift, c, cancel, by, d, m) = match channel {
        1 => ("y_uv", -28.6, "n_uv", v.m22 - v.m11, v.d22, v.m22),
        2 => ("z_uw", -28.6, "m_uw", v.m11 - v.m33, v.d33, v.m33),
        3 => ("m_uq", -3.92, "z_uq", -v.m11, v.d55, v.m55),
        4 => ("n_ur", -3.92, "y_ur", v.m11, v.d66, v.m66),
        _ => unreachable!("sway (1), heave (2), pitch (3) or yaw (4)"),
    };
    let mut a = v.to_array();
    let at = |name: &str| VEHICLE_PARAMS.iter().position(|&p| p == name).unwrap();
    a[at(lift)] = c;
    a[at(cancel)] = by;
    let vehicle = Vehicle::from_array(a);
    let (rate, linear) = ((d - c * u) / m, d / m);
    inst.vehicle = vehicle;
    (setup, inst, rate, linear)
}
