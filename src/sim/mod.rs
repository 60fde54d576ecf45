//! Fixed-step RK4 over the augmented state, the controller evaluated at every stage, with the
//! outcome accumulated online and an optional decimated trace.
//!
//! The numerics only step ([`Simulation::step`]); [`simulate`] is the driver that owns the loop.
//! Everything is generic over [`Real`] so that the CPU can run in `f64` (the reference) or mirror
//! the GPU's `f32`.

pub mod law_file;
pub mod outcome;
pub mod pack;
pub mod sampled;
pub mod six_dof;
pub mod state;

pub use outcome::{
    Accumulator, BreachSource, ChannelOutcome, DivergeCause, End, InputOutcome, Outcome, Pending,
    Status,
};
pub use six_dof::Plant;
pub use state::State;

use crate::control::channel::{channel_law, virtual_law, ChannelInput, ChannelOutput, LawFlags};
use crate::control::{los_pid, Controller, Law};
use crate::law::MAX_LAW_DRAWS;
use crate::model::errors::{error_kinematics_at, tracking_errors_at};
use crate::model::six_dof::SixDof;
use crate::model::{
    error_kinematics, tracking_errors, Attitude, Convention, Disturbance, Funnels, GaussMarkov,
    Reference, TrackingErrors, Vehicle,
};
use crate::real::Mask as _;
use crate::sea::{actuator, current::Water, Schedule, SeaParams};
use crate::{Num, Real};

/// Limits past which a run counts as diverged.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Limits<T = f64> {
    /// Largest `|x|`, `|y|`, `|z|` [m].
    pub max_abs_position_m: T,
    /// Largest `|u|`, `|v|`, `|w|` [m/s].
    pub max_speed_mps: T,
    /// Largest `|q|`, `|r|` [rad/s].
    pub max_rate_radps: T,
    /// Largest `|theta|` [rad]: the 5-DOF model is singular at pi/2.
    pub max_abs_pitch_rad: T,
    /// Largest `|phi|` [rad] (the 6-DOF plant; the 5-DOF plant does not roll).
    #[serde(
        default = "default_roll_limit",
        bound(deserialize = "T: Real + serde::Deserialize<'de>")
    )]
    pub max_abs_roll_rad: T,
}

/// [`Limits::max_abs_roll_rad`]'s default: 60 degrees [rad].
pub const MAX_ABS_ROLL_RAD: f64 = std::f64::consts::FRAC_PI_3;

fn default_roll_limit<T: Real>() -> T {
    T::c(MAX_ABS_ROLL_RAD)
}

impl Default for Limits<f64> {
    fn default() -> Self {
        Limits {
            max_abs_position_m: 1e4,
            max_speed_mps: 50.0,
            max_rate_radps: 50.0,
            max_abs_pitch_rad: 1.45,
            max_abs_roll_rad: MAX_ABS_ROLL_RAD,
        }
    }
}

impl<T: Real> Limits<T> {
    pub fn cast<U: Real>(&self) -> Limits<U> {
        Limits {
            max_abs_position_m: U::c(self.max_abs_position_m.to_f64()),
            max_speed_mps: U::c(self.max_speed_mps.to_f64()),
            max_rate_radps: U::c(self.max_rate_radps.to_f64()),
            max_abs_pitch_rad: U::c(self.max_abs_pitch_rad.to_f64()),
            max_abs_roll_rad: U::c(self.max_abs_roll_rad.to_f64()),
        }
    }
}

/// What every instance of a (study, controller) pair shares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setup<T> {
    pub reference: Reference<T>,
    pub funnels: Funnels<T>,
    pub controller: Controller<T>,
    pub convention: Convention,
    /// Step [s].
    pub dt: T,
    /// Number of RK4 steps (horizon = steps * dt).
    pub steps: u32,
    pub limits: Limits<T>,
    /// Study seed (keys the Gauss-Markov noise).
    pub seed: u64,
    /// The loop's schedule at sea (default: the ideal, continuous loop).
    pub sea: Schedule,
    /// The plant (default: the paper's 5-DOF plant).
    pub plant: Plant,
}

impl<T: Real> Setup<T> {
    pub fn cast<U: Real>(&self) -> Setup<U> {
        Setup {
            reference: self.reference.cast(),
            funnels: self.funnels.cast(),
            controller: self.controller.cast(),
            convention: self.convention,
            dt: U::c(self.dt.to_f64()),
            steps: self.steps,
            limits: self.limits.cast(),
            seed: self.seed,
            sea: self.sea,
            plant: self.plant,
        }
    }

    /// `steps` for a horizon [s] and step [s] (the horizon rounded to a whole number of steps).
    pub fn steps_for(horizon_s: f64, dt_s: f64) -> u32 {
        (horizon_s / dt_s).round().max(1.0) as u32
    }
}

/// What varies per sample: the true vehicle, the start and the sea.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Instance<T = f64> {
    /// Sample index (keys the Gauss-Markov noise).
    pub sample: u32,
    /// The true (sampled) vehicle that the plant integrates.
    pub vehicle: Vehicle<T>,
    /// Initial pose `(x, y, z, theta, psi)` [m, m, m, rad, rad].
    pub eta0: [T; 5],
    /// Initial body velocities `(u, v, w, q, r)` [m/s, rad/s].
    pub nu0: [T; 5],
    pub disturbance: Disturbance<T>,
    /// The loop at sea: actuator limits and lags, sensor errors, the current.
    pub sea: SeaParams<T>,
    /// The law-file parameters this instance draws (`[uncertainty]` of a
    /// `controller.<name>.<param>`), by the study's draw slot; a controller reads slot `s` where
    /// its `LawRef::drawn` says so. 0 in the slots no quantity uses.
    #[serde(
        default = "no_draws",
        bound(deserialize = "T: serde::Deserialize<'de> + Default + Copy")
    )]
    pub law_draw: [T; MAX_LAW_DRAWS],
}

fn no_draws<T: Default + Copy>() -> [T; MAX_LAW_DRAWS] {
    [T::default(); MAX_LAW_DRAWS]
}

impl<T: Real> Instance<T> {
    pub fn cast<U: Real>(&self) -> Instance<U> {
        Instance {
            sample: self.sample,
            vehicle: self.vehicle.cast(),
            eta0: self.eta0.map(|x| U::c(x.to_f64())),
            nu0: self.nu0.map(|x| U::c(x.to_f64())),
            disturbance: self.disturbance.cast(),
            sea: self.sea.cast(),
            law_draw: self.law_draw.map(|x| U::c(x.to_f64())),
        }
    }
}

/// One evaluation of the closed loop at `(t, x)`, for one instance or a pack of them.
#[derive(Debug, Clone, Copy)]
pub struct Eval<T: Num> {
    pub dx: State<T>,
    pub errors: TrackingErrors<T>,
    /// The channel errors `(rho_e - rho_d, theta_e, psi_e)` the funnels bound (`rho_d`: the
    /// controller's stand-off, 0 unless set).
    pub z: [T; 3],
    pub pd: [T; 3],
    pub beta: [T; 3],
    /// The inputs the plant receives.
    pub tau: [T; 3],
    /// The inputs the controller asked for (`tau` unless actuators limit them).
    pub tau_cmd: [T; 3],
    /// Per channel `j`: the lanes where a barrier controller found `|z_j| >= beta_j`.
    pub breached: [T::Mask; 3],
    /// The three channel laws (closed-loop controllers only).
    pub channels: Option<[ChannelOutput<T>; 3]>,
    /// The 6-DOF plant: per input, the lanes where the allocation clamped the command that
    /// delivers the demand (`None` for the 5-DOF plant, whose actuators' saturation
    /// [`Track::at_point`] judges from the limits).
    pub saturated: Option<[T::Mask; 3]>,
}

impl<T: Num> Eval<T> {
    /// Lane `lane`'s breach bits: bit `j` set where channel `j` is breached (0: no breach).
    #[inline]
    pub fn breach_bits(&self, lane: usize) -> u32 {
        breach_bits::<T>(&self.breached, lane)
    }

    /// Whether any lane of any channel is breached.
    #[inline]
    pub fn any_breach(&self) -> bool {
        (self.breached[0] | self.breached[1] | self.breached[2]).any()
    }
}

/// Lane `lane`'s breach bits of the per-channel masks `breached`: bit `j` set where channel `j`
/// is breached (0: no breach).
#[inline]
pub fn breach_bits<T: Num>(breached: &[T::Mask; 3], lane: usize) -> u32 {
    (0..3).fold(0, |b, j| b | (((T::bits(breached[j]) >> lane) & 1) << j))
}

fn law_flags<T: Real>(c: &Controller<T>) -> LawFlags {
    LawFlags {
        barrier: c.barrier,
        mlp: c.mlp,
        nominal_compensation: c.nominal_compensation,
        exact_e1: c.exact_e1,
    }
}

/// Everything of the closed loop that depends on time alone: the target, the funnels and the
/// deterministic disturbance. RK4's two middle stages share one; a step's last stage is the next
/// step's first.
#[derive(Debug, Clone, Copy)]
pub struct TimeTerms<T> {
    pub t: T,
    pub pd: [T; 3],
    pub pd_dot: [T; 3],
    pub beta: [T; 3],
    pub beta_dot: [T; 3],
    /// Bias and sinusoids of the disturbance (the Gauss-Markov part is added per step).
    pub d_det: [T; 5],
}

impl<T: Num> TimeTerms<T> {
    /// The terms at time `t` [s] (per lane for a pack; `dist` holds each lane's disturbance).
    #[inline]
    pub fn at(setup: &Setup<T::Scalar>, dist: &Disturbance<T>, t: T) -> Self {
        let (pd, pd_dot) = setup.reference.eval(t);
        let mut beta = [T::zero(); 3];
        let mut beta_dot = [T::zero(); 3];
        for j in 0..3 {
            (beta[j], beta_dot[j]) = setup.funnels.channels[j].eval(t);
        }
        TimeTerms {
            t,
            pd,
            pd_dot,
            beta,
            beta_dot,
            d_det: dist.deterministic(t),
        }
    }
}

/// The closed-loop right-hand side at time `t` [s] with the Gauss-Markov currents `gm` held.
pub fn dynamics<T: Real>(
    setup: &Setup<T>,
    vehicle: &Vehicle<T>,
    dist: &Disturbance<T>,
    gm: &[T; 5],
    t: T,
    x: &State<T>,
) -> Eval<T> {
    let sea = SeaParams::default().cast();
    dynamics_at(
        setup,
        vehicle,
        None,
        &sea,
        &[T::zero(); MAX_LAW_DRAWS],
        &TimeTerms::at(setup, dist, t),
        gm,
        &[T::zero(); 3],
        x,
    )
}

/// What the controller computes at one evaluation: its errors, its command, its internal states'
/// derivatives and its barrier's verdict.
#[derive(Debug, Clone, Copy)]
pub struct LawEval<T: Num> {
    pub errors: TrackingErrors<T>,
    /// `(rho_e - rho_d, theta_e, psi_e)`.
    pub z: [T; 3],
    /// The command `(tau_u, tau_q, tau_r)`.
    pub tau: [T; 3],
    /// Per channel: the lanes where a barrier controller found `|z_j| >= beta_j`.
    pub breached: [T::Mask; 3],
    /// Derivatives of `alpha_c`, `lambda_hat`, `h_hat` (state order from `state::ALPHA_C`).
    pub dctrl: [T; 9],
    pub channels: Option<[ChannelOutput<T>; 3]>,
    /// A law file on a sampled loop: its states' values after this sample.
    pub next: Option<[T; 9]>,
}

/// The controller at the time terms `tt`, reading the pose `eta`, the velocities `nu` (true or
/// measured) and its own states from `x` (`state::ALPHA_C ..`); `sea` holds the actuators' limits
/// the LOS + PID law's anti-windup knows (when the study has actuators).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn law_at<T: Num>(
    setup: &Setup<T::Scalar>,
    sea: &SeaParams<T>,
    draws: &[T; MAX_LAW_DRAWS],
    tt: &TimeTerms<T>,
    att: &Attitude<T>,
    eta: &[T; 5],
    nu: &[T; 5],
    x: &State<T>,
) -> LawEval<T> {
    let errors = tracking_errors_at(eta, att, &tt.pd, setup.convention);
    let z = standoff_errors(&setup.controller, &errors);
    let mut tau = [T::zero(); 3];
    let mut breached = [T::mask_none(); 3];
    let mut dctrl = [T::zero(); 9];
    let mut channels = None;
    let mut next = None;
    let ctrl = &setup.controller;
    match ctrl.law {
        Law::File(l) => {
            let out = law_file::evaluate(setup, &l, sea, tt, att, eta, nu, &errors, draws, x);
            tau = out.tau;
            breached = out.breached;
            dctrl = out.der;
            next = out.next;
        }
        Law::OpenLoop { tau: tau_ol } => tau = tau_ol.map(T::splat),
        Law::LosPid(g) => {
            let sp = los_pid::guidance(&g, &[eta[0], eta[1], eta[2]], &tt.pd, &tt.pd_dot);
            let e = los_pid::loop_errors(&sp, eta, nu);
            let rate = los_pid::loop_rates(nu);
            for j in 0..3 {
                tau[j] = los_pid::pid_command(&g.loops[j], e[j], rate[j], x[state::LAMBDA + j]);
            }
            let sat = if setup.sea.actuators {
                actuator::saturate(sea, &tau, nu[0])
            } else {
                tau
            };
            for j in 0..3 {
                dctrl[3 + j] = los_pid::pid_integral_rate(&g.loops[j], e[j], tau[j], sat[j]);
            }
        }
        Law::Pattern => {
            let kin = error_kinematics_at(att, nu, &tt.pd_dot, &errors, setup.convention);
            let nominal = ctrl.nominal.splat::<T>();
            let f = nominal.drift_actuated_at(att.sth, nu);
            let m = nominal.inertia_actuated();
            let c = [nu[0], nu[3], nu[4]];
            let flags = law_flags(ctrl);
            let mut outs = [None; 3];
            for j in 0..3 {
                let gains = ctrl.effective_gains(j).splat::<T>();
                let input = ChannelInput {
                    z: z[j],
                    beta: tt.beta[j],
                    beta_dot: tt.beta_dot[j],
                    g: kin.g[j],
                    r: kin.r[j],
                    c: c[j],
                    alpha_c: x[state::ALPHA_C + j],
                    lambda_hat: x[state::LAMBDA + j],
                    h_hat: x[state::H_HAT + j],
                    f: f[j],
                    m: m[j],
                };
                let out = channel_law(flags, &gains, &ctrl.rbf, &input);
                breached[j] = out.barrier.breached;
                tau[j] = out.tau;
                dctrl[j] = out.alpha_c_dot;
                dctrl[3 + j] = out.lambda_dot;
                dctrl[6 + j] = out.h_dot;
                outs[j] = Some(out);
            }
            if !ctrl.has_barrier() {
                breached = [T::mask_none(); 3];
            }
            channels = Some(outs.map(|o| o.expect("all three channels evaluated")));
        }
    }
    LawEval {
        errors,
        z,
        tau,
        breached,
        dctrl,
        channels,
        next,
    }
}

/// The errors the funnels bound at pose `eta` for target `pd`: `(rho_e - rho_d, theta_e, psi_e)`
/// (`rho_d`: the stand-off of a pattern controller, else 0), as [`law_at`] computes them.
pub fn funnel_errors<T: Num>(
    setup: &Setup<T::Scalar>,
    eta: &[T; 5],
    att: &Attitude<T>,
    pd: &[T; 3],
) -> [T; 3] {
    standoff_errors(
        &setup.controller,
        &tracking_errors_at(eta, att, pd, setup.convention),
    )
}

/// The channel errors `(rho_e - rho_d, theta_e, psi_e)` of `errors` for controller `ctrl`
/// (`rho_d` = [`Controller::rho_d`]; nothing is subtracted where it is 0).
#[inline(always)]
pub fn standoff_errors<T: Num>(ctrl: &Controller<T::Scalar>, errors: &TrackingErrors<T>) -> [T; 3] {
    let mut z = errors.channels();
    let rho_d = ctrl.rho_d();
    if rho_d != T::Scalar::zero() {
        z[0] -= T::splat(rho_d);
    }
    z
}

/// The plant's `(eta_dot, nu_dot)` with the inputs `tau`, the disturbance accelerations `d` and
/// the current `vc` (earth-fixed [m/s]; the velocities are relative to the water, so the position
/// moves with it).
#[inline(always)]
pub fn plant_at<T: Num>(
    setup: &Setup<T::Scalar>,
    vehicle: &Vehicle<T>,
    att: &Attitude<T>,
    nu: &[T; 5],
    tau: &[T; 3],
    d: &[T; 5],
    vc: &[T; 3],
) -> ([T; 5], [T; 5]) {
    let (mut eta_dot, nu_dot) = vehicle.derivatives_at(att, nu, tau, d);
    if setup.sea.current {
        for k in 0..3 {
            eta_dot[k] += vc[k];
        }
    }
    (eta_dot, nu_dot)
}

/// [`dynamics`] with the time-dependent terms already evaluated, for one instance or, lane by lane,
/// a pack of instances (`vehicle`, `sea`, `tt`, `gm`, `vc` and `x` hold each lane's own): the
/// continuous controller on the true state, its command through the actuators' limits (when the
/// study has them), the plant. `six_dof`: the 6-DOF plant ([`Plant::prepare`]), which then
/// replaces the 5-DOF `vehicle`; the command goes through its allocation at the surge speed.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn dynamics_at<T: Num>(
    setup: &Setup<T::Scalar>,
    vehicle: &Vehicle<T>,
    six_dof: Option<&SixDof<T>>,
    sea: &SeaParams<T>,
    draws: &[T; MAX_LAW_DRAWS],
    tt: &TimeTerms<T>,
    gm: &[T; 5],
    vc: &[T; 3],
    x: &State<T>,
) -> Eval<T> {
    let eta = state::eta(x);
    let nu = state::nu(x);
    let att = Attitude::of(eta[3], eta[4]);
    let law = law_at(setup, sea, draws, tt, &att, &eta, &nu, x);
    let mut dx = State::<T>::from_element(T::zero());
    for i in 0..9 {
        dx[state::ALPHA_C + i] = law.dctrl[i];
    }
    let mut d = tt.d_det;
    for k in 0..5 {
        d[k] += gm[k];
    }
    let (tau, saturated) = match six_dof {
        Some(p) => {
            let alloc = p.allocate(&law.tau, nu[0]);
            let tau = six_dof::plant_at(p, x, &alloc.cmd, &d, vc, &mut dx);
            (tau, Some(alloc.saturated))
        }
        None => {
            let tau = if setup.sea.actuators {
                actuator::saturate(sea, &law.tau, nu[0])
            } else {
                law.tau
            };
            let (eta_dot, nu_dot) = plant_at(setup, vehicle, &att, &nu, &tau, &d, vc);
            for k in 0..5 {
                dx[state::ETA + k] = eta_dot[k];
                dx[state::NU + k] = nu_dot[k];
            }
            (tau, None)
        }
    };
    Eval {
        dx,
        errors: law.errors,
        z: law.z,
        pd: tt.pd,
        beta: tt.beta,
        tau,
        tau_cmd: law.tau,
        breached: law.breached,
        channels: law.channels,
        saturated,
    }
}

/// The augmented state at t = 0: the plant's start, `alpha_c(0) = alpha_m(0)`, and the adaptive
/// estimates at their initial values.
pub fn initial_state<T: Real>(setup: &Setup<T>, inst: &Instance<T>) -> State<T> {
    let mut x = State::<T>::from_element(T::zero());
    for k in 0..5 {
        x[state::ETA + k] = inst.eta0[k];
        x[state::NU + k] = inst.nu0[k];
    }
    init_controller(setup, &inst.eta0, &inst.nu0, &inst.law_draw, &mut x);
    x
}

/// Starts the controller's states in `x` from the pose `eta` and velocities `nu` it reads at
/// t = 0 (true or measured): `alpha_c(0) = alpha_m(0)`, the estimates at their initial values.
pub fn init_controller<T: Real>(
    setup: &Setup<T>,
    eta: &[T; 5],
    nu: &[T; 5],
    draws: &[T; MAX_LAW_DRAWS],
    x: &mut State<T>,
) {
    let ctrl = &setup.controller;
    if let Law::File(l) = ctrl.law {
        let (pd, pd_dot) = setup.reference.eval(T::zero());
        let mut beta = [T::zero(); 3];
        let mut beta_dot = [T::zero(); 3];
        for j in 0..3 {
            (beta[j], beta_dot[j]) = setup.funnels.channels[j].eval(T::zero());
        }
        let tt = TimeTerms {
            t: T::zero(),
            pd,
            pd_dot,
            beta,
            beta_dot,
            d_det: [T::zero(); 5],
        };
        let att = Attitude::of(eta[3], eta[4]);
        let errors = tracking_errors_at(eta, &att, &pd, setup.convention);
        // The actuators' limits at t = 0 are the instance's; the initial values see none.
        let sea = SeaParams::default().cast::<T>();
        let mut inputs = [T::zero(); crate::law::N_INPUTS];
        law_file::inputs_into(
            &mut inputs,
            &l,
            setup,
            &sea,
            &tt,
            &att,
            eta,
            nu,
            &errors,
            &ctrl.nominal,
            &[x[state::PHI], x[state::P]],
        );
        for (i, v) in law_file::initial(&l, &inputs, draws)
            .into_iter()
            .enumerate()
        {
            x[state::ALPHA_C + i] = v;
        }
    }
    if let Law::Pattern = ctrl.law {
        let (pd, pd_dot) = setup.reference.eval(T::zero());
        let errors = tracking_errors(eta, &pd, setup.convention);
        let kin = error_kinematics(eta, nu, &pd_dot, &errors, setup.convention);
        let z = standoff_errors(ctrl, &errors);
        for j in 0..3 {
            let gains = ctrl.effective_gains(j);
            let (beta, beta_dot) = setup.funnels.channels[j].eval(T::zero());
            let (alpha, gamma, _) = virtual_law(
                ctrl.barrier,
                &gains,
                z[j],
                beta,
                beta_dot,
                kin.g[j],
                kin.r[j],
            );
            x[state::ALPHA_C + j] = alpha - gains.kappa * gamma;
            x[state::LAMBDA + j] = gains.lambda0;
            x[state::H_HAT + j] = gains.h0;
        }
    }
}

/// Why the state `x` counts as diverged, or `None` when it is finite and inside `limits`.
pub fn divergence<T: Real>(x: &State<T>, limits: &Limits<T>) -> Option<DivergeCause> {
    if !x.iter().all(|v| v.is_finite()) {
        return Some(DivergeCause::NonFinite);
    }
    let p = limits.max_abs_position_m;
    let s = limits.max_speed_mps;
    let w = limits.max_rate_radps;
    if x[0].abs() > p || x[1].abs() > p || x[2].abs() > p {
        Some(DivergeCause::Position)
    } else if x[3].abs() > limits.max_abs_pitch_rad {
        Some(DivergeCause::Pitch)
    } else if x[state::PHI].abs() > limits.max_abs_roll_rad {
        Some(DivergeCause::Roll)
    } else if x[5].abs() > s || x[6].abs() > s || x[7].abs() > s {
        Some(DivergeCause::Speed)
    } else if x[8].abs() > w || x[9].abs() > w || x[state::P].abs() > w {
        Some(DivergeCause::Rate)
    } else {
        None
    }
}

/// One classical RK4 step of `f` from `(t, x)` with `k1 = f(t, x)` already known. `f` returns
/// `Err` where the vector field is undefined; the step then stops and returns the fraction of `dt`
/// at which that stage sits, with the error.
pub fn rk4_step<T: Num, const M: usize, E>(
    mut f: impl FnMut(T, &nalgebra::SVector<T, M>) -> Result<nalgebra::SVector<T, M>, E>,
    t: T,
    x: &nalgebra::SVector<T, M>,
    k1: nalgebra::SVector<T, M>,
    dt: T,
) -> Result<nalgebra::SVector<T, M>, (T, E)> {
    let half = dt / T::c(2.0);
    let k2 = f(t + half, &(x + k1 * half)).map_err(|e| (T::c(0.5), e))?;
    let k3 = f(t + half, &(x + k2 * half)).map_err(|e| (T::c(0.5), e))?;
    let k4 = f(t + dt, &(x + k3 * dt)).map_err(|e| (T::one(), e))?;
    Ok(x + (k1 + (k2 + k3) * T::c(2.0) + k4) * (dt / T::c(6.0)))
}

/// One row of a trace, at a step point (SI units, radians).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TraceRow {
    pub t: f64,
    /// The augmented state, in the order of [`state::NAMES`].
    pub state: [f64; state::N],
    /// `(tau_u, tau_q, tau_r)` the plant receives (NaN: none, see [`finish_trace`]).
    pub tau: [f64; 3],
    /// `(tau_u, tau_q, tau_r)` the controller asked for (held between control samples; NaN:
    /// none, see [`finish_trace`]).
    pub tau_cmd: [f64; 3],
    /// `(rho_e - rho_d, theta_e, psi_e)` of the true state.
    pub errors: [f64; 3],
    /// The same errors as the controller measured them at its last sample.
    pub errors_measured: [f64; 3],
    /// `(beta_u, beta_q, beta_r)`.
    pub beta: [f64; 3],
    /// Target position `(xd, yd, zd)`.
    pub reference: [f64; 3],
    /// Disturbance accelerations `(d_u, d_v, d_w, d_q, d_r)`.
    pub disturbance: [f64; 5],
    /// The water current `(v_x, v_y, v_z)` [m/s], earth-fixed.
    pub current: [f64; 3],
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)] // returned once per step by value; boxing would allocate at the end of every run
pub enum Flow {
    /// Continue with the next step.
    Continue,
    /// The run is over.
    Done(Outcome),
}

/// What a step point shows the bookkeeping: the true errors `z` and funnels `beta`, the inputs
/// the plant receives `tau`, the controller's command `tau_cmd`, the actuators' saturation and
/// the breach bits of the controller's barrier (bit `j`: channel `j`).
#[derive(Debug, Clone, Copy)]
pub struct PointView<T> {
    pub z: [T; 3],
    pub beta: [T; 3],
    pub tau: [T; 3],
    pub tau_cmd: [T; 3],
    /// Whether each actuator saturates over the step from this point: the command it received
    /// against the limits it applied (the sampled loop's actuators say, held from their last
    /// sample); `None`: `tau_cmd` against the limits at this point's surge speed (the continuous
    /// loop, whose actuators receive the command at once).
    pub saturated: Option<[bool; 3]>,
    pub breached: u32,
}

/// The bookkeeping of one run, apart from its state and time terms: step index, Gauss-Markov
/// currents, the water current and outcome accumulator. The scalar [`Simulation`] and each lane
/// of a [`pack`] driver keep one, so both end a run by the same rules.
#[derive(Debug, Clone)]
pub struct Track<T: Real> {
    /// Current step index.
    pub k: u32,
    pub gm: GaussMarkov<T>,
    pub water: Water<T>,
    /// The water current's earth-fixed velocity over the current step [m/s] (held over the step;
    /// zero without `[current]`).
    vc: [T; 3],
    /// Whether the study has `[current]`.
    current_on: bool,
    /// The instance's loop-at-sea parameters (for the saturation bookkeeping).
    pub sea: SeaParams<T>,
    acc: Accumulator<T>,
    band: [T; 3],
}

impl<T: Real> Track<T> {
    pub fn new(setup: &Setup<T>, inst: &Instance<T>) -> Self {
        let mut track = Track {
            k: 0,
            gm: GaussMarkov::new(&inst.disturbance, setup.dt, setup.seed, inst.sample),
            water: Water::new(&inst.sea, setup.dt, setup.seed, inst.sample),
            vc: [T::zero(); 3],
            current_on: setup.sea.current,
            sea: inst.sea,
            acc: Accumulator {
                rho_d: setup.controller.rho_d(),
                ..Accumulator::new()
            },
            band: std::array::from_fn(|j| setup.funnels.channels[j].settle_band),
        };
        track.update_current();
        track
    }

    /// The current's velocity for the step now begun (once per step: it is held over the step).
    fn update_current(&mut self) {
        if self.current_on {
            self.vc = self.water.velocity(&self.sea);
        }
    }

    /// The water current now (zero without `[current]`).
    #[inline]
    pub fn current(&self) -> [T; 3] {
        self.vc
    }

    fn done(&self, setup: &Setup<T>, end: End, event_k: Option<(u32, f64)>) -> Outcome {
        let dt = setup.dt.to_f64();
        let event = event_k.map(|(k, frac)| (k as f64 + frac) * dt);
        let mut o = self.acc.finish(end, event, self.k, setup.steps, dt);
        if setup.plant.six_dof().is_some() {
            o.peak_roll_rad = Some(self.acc.roll_peak.to_f64());
        }
        o
    }

    /// Observes step point `k` with the true state `x` and what `p` shows: the outcome when the
    /// run ends at this point, `None` when it goes on with an RK4 step.
    pub fn at_point(
        &mut self,
        setup: &Setup<T>,
        x: &State<T>,
        p: &PointView<T>,
    ) -> Option<Outcome> {
        let k = self.k;
        let (z, beta) = (p.z, p.beta);
        self.acc.observe_limits(x, &setup.limits);
        if k == 0 && (0..3).any(|j| !(z[j].abs() < beta[j])) {
            // Not integrated: record only the errors (the inputs there are meaningless).
            self.acc
                .observe(k, z, beta, self.band, [T::zero(); 3], setup.dt, false);
            return Some(self.done(setup, End::Infeasible, Some((0, 0.0))));
        }
        let file_law = matches!(setup.controller.law, Law::File(_));
        if let Some(cause) = divergence(x, &setup.limits) {
            // With a law file every non-finite value is the law's (the plant's state goes
            // non-finite only through its inputs within the limits).
            let cause = match cause {
                DivergeCause::NonFinite if file_law => DivergeCause::LawNonFinite,
                c => c,
            };
            return Some(self.done(setup, End::Diverged(cause), Some((k, 0.0))));
        }
        // A breach before the inputs are looked at: past its barrier the law is undefined (NaN
        // inputs there are the breach, not a divergence). Only the errors are recorded.
        if p.breached != 0 {
            self.acc
                .observe(k, z, beta, self.band, [T::zero(); 3], setup.dt, false);
            return Some(self.done(setup, End::Breach(p.breached), Some((k, 0.0))));
        }
        if !p.tau.iter().chain(&p.tau_cmd).all(|t| t.is_finite()) {
            let cause = if file_law {
                DivergeCause::LawNonFinite
            } else {
                DivergeCause::NonFinite
            };
            return Some(self.done(setup, End::Diverged(cause), Some((k, 0.0))));
        }
        let last = k == setup.steps;
        self.acc
            .observe(k, z, beta, self.band, p.tau, setup.dt, !last);
        let sat = match p.saturated {
            Some(sat) => sat,
            None if !setup.sea.actuators => [false; 3],
            None => {
                let u = x[state::NU];
                std::array::from_fn(|j| {
                    let (lo, hi) = actuator::limits(&self.sea, j, u);
                    actuator::beyond(p.tau_cmd[j], lo, hi)
                })
            }
        };
        self.acc.observe_command(p.tau_cmd, sat, !last);
        if last {
            let violated = self.acc.first_violation.iter().any(|v| v.is_some());
            let end = if violated {
                End::BoundViolated
            } else {
                End::Ok
            };
            return Some(self.done(setup, end, None));
        }
        None
    }

    /// The outcome of a barrier breach (bits `mask`) at the RK4 stage `frac` of the step from
    /// point `k`.
    pub fn stage_breach(&self, setup: &Setup<T>, mask: u32, frac: T) -> Outcome {
        self.done(setup, End::Breach(mask), Some((self.k, frac.to_f64())))
    }

    /// Moves on to the next step point: the step's integrals are complete, the currents are
    /// stepped.
    pub fn advance(&mut self) {
        self.acc.commit();
        self.gm.advance(self.k);
        self.water.advance(self.k);
        self.update_current();
        self.k += 1;
    }
}

/// The state of one run between steps.
pub struct Simulation<'a, T: Real> {
    setup: &'a Setup<T>,
    inst: &'a Instance<T>,
    /// Augmented state at step point [`Simulation::k`].
    pub x: State<T>,
    track: Track<T>,
    /// Time terms at the current step point.
    now: TimeTerms<T>,
    /// The 6-DOF plant, prepared once (`None`: the 5-DOF plant).
    six_dof: Option<SixDof<T>>,
}

impl<'a, T: Real> Simulation<'a, T> {
    pub fn new(setup: &'a Setup<T>, inst: &'a Instance<T>) -> Self {
        Simulation {
            setup,
            inst,
            x: initial_state(setup, inst),
            track: Track::new(setup, inst),
            now: TimeTerms::at(setup, &inst.disturbance, T::zero()),
            six_dof: setup.plant.prepare(),
        }
    }

    /// Current step index.
    #[inline]
    pub fn k(&self) -> u32 {
        self.track.k
    }

    /// Time of step point `k` [s], computed from `k` (no accumulated rounding).
    #[inline]
    pub fn time(&self, k: u32) -> T {
        T::of_u32(k) * self.setup.dt
    }

    #[inline]
    fn eval(&self, tt: &TimeTerms<T>, x: &State<T>) -> Eval<T> {
        let vc = self.track.current();
        dynamics_at(
            self.setup,
            &self.inst.vehicle,
            self.six_dof.as_ref(),
            &self.inst.sea,
            &self.inst.law_draw,
            tt,
            &self.track.gm.x,
            &vc,
            x,
        )
    }

    /// The closed loop at the current step point.
    pub fn observe(&self) -> Eval<T> {
        self.eval(&self.now, &self.x)
    }

    /// A trace row for the current step point.
    pub fn trace_row(&self, ev: &Eval<T>) -> TraceRow {
        let t = self.time(self.k());
        let mut d = self.now.d_det;
        for (dk, g) in d.iter_mut().zip(self.track.gm.x) {
            *dk += g;
        }
        trace_row(
            t,
            &self.x,
            &ev.tau,
            &ev.tau_cmd,
            &ev.z,
            &ev.z,
            &ev.beta,
            &ev.pd,
            &d,
            &self.track.current(),
        )
    }

    /// Observes the current step point and, unless the run ends there, advances one RK4 step.
    /// `ev` is the closed loop at the current step point (from [`Simulation::observe`]).
    pub fn step(&mut self, ev: &Eval<T>) -> Flow {
        let setup = self.setup;
        let view = PointView {
            z: ev.z,
            beta: ev.beta,
            tau: ev.tau,
            tau_cmd: ev.tau_cmd,
            saturated: ev.saturated,
            breached: ev.breach_bits(0),
        };
        if let Some(outcome) = self.track.at_point(setup, &self.x, &view) {
            return Flow::Done(outcome);
        }
        // RK4; a barrier breach at an inner stage stops the run at that stage's time.
        let t = self.time(self.k());
        let mid = TimeTerms::at(setup, &self.inst.disturbance, t + setup.dt / T::c(2.0));
        // Stage 4 sits at t + dt, the next step point at (k + 1) dt: equal but for rounding, and
        // both are kept as they are so that results do not depend on this caching.
        let end = TimeTerms::at(setup, &self.inst.disturbance, t + setup.dt);
        let stepped = rk4_step(
            |ts, xs| {
                let tt = if ts == end.t { &end } else { &mid };
                let e = self.eval(tt, xs);
                match e.breach_bits(0) {
                    0 => Ok(e.dx),
                    bits => Err(bits),
                }
            },
            t,
            &self.x,
            ev.dx,
            setup.dt,
        );
        match stepped {
            Ok(x) => self.x = x,
            Err((frac, mask)) => return Flow::Done(self.track.stage_breach(setup, mask, frac)),
        }
        self.track.advance();
        let t_next = self.time(self.k());
        self.now = if t_next == end.t {
            end
        } else {
            TimeTerms::at(setup, &self.inst.disturbance, t_next)
        };
        Flow::Continue
    }
}

/// The trace of a run as it is kept, from the rows its driver wrote: where the run stopped at a
/// step point for a barrier breach or an infeasible start, the law there is undefined (evaluated
/// past its barrier, or never to be integrated), so that stop row (always the last) holds no
/// command and no input: `tau` and `tau_cmd` NaN, null in `traces.parquet`. Both backends apply
/// it, the CPU in [`simulate`], the GPU when it reads its traces back.
pub fn finish_trace(outcome: &Outcome, rows: &mut [TraceRow]) {
    let undefined = match outcome.status {
        Status::BarrierBreached => outcome.event_time_s == Some(outcome.t_end_s),
        Status::InfeasibleAtT0 => true,
        _ => false,
    };
    if let (true, Some(last)) = (undefined, rows.last_mut()) {
        last.tau = [f64::NAN; 3];
        last.tau_cmd = [f64::NAN; 3];
    }
}

/// A trace row from its parts (every array in the order of [`TraceRow`]'s fields).
#[allow(clippy::too_many_arguments)] // one argument per column group of the row
pub fn trace_row<T: Real>(
    t: T,
    x: &State<T>,
    tau: &[T; 3],
    tau_cmd: &[T; 3],
    errors: &[T; 3],
    errors_measured: &[T; 3],
    beta: &[T; 3],
    reference: &[T; 3],
    disturbance: &[T; 5],
    current: &[T; 3],
) -> TraceRow {
    let f3 = |a: &[T; 3]| a.map(|v| v.to_f64());
    TraceRow {
        t: t.to_f64(),
        state: std::array::from_fn(|i| x[i].to_f64()),
        tau: f3(tau),
        tau_cmd: f3(tau_cmd),
        errors: f3(errors),
        errors_measured: f3(errors_measured),
        beta: f3(beta),
        reference: f3(reference),
        disturbance: disturbance.map(|v| v.to_f64()),
        current: f3(current),
    }
}

/// Runs one instance to its end. With `trace_every = Some(n)`, records a trace row every `n` steps
/// and at the last step point ([`finish_trace`] applied). A study with a sampled controller runs
/// through [`sampled::simulate_sampled`].
pub fn simulate<T: Real>(
    setup: &Setup<T>,
    inst: &Instance<T>,
    trace_every: Option<u32>,
) -> (Outcome, Option<Vec<TraceRow>>) {
    if setup.sea.sampled() {
        let (outcome, mut trace) = sampled::simulate_sampled(setup, inst, trace_every);
        if let Some(rows) = trace.as_mut() {
            finish_trace(&outcome, rows);
        }
        return (outcome, trace);
    }
    let mut sim = Simulation::new(setup, inst);
    let mut trace = trace_every.map(|_| Vec::new());
    loop {
        let ev = sim.observe();
        if let (Some(rows), Some(n)) = (trace.as_mut(), trace_every) {
            if sim.k().is_multiple_of(n.max(1)) || sim.k() == setup.steps {
                rows.push(sim.trace_row(&ev));
            }
        }
        let before = sim.k();
        match sim.step(&ev) {
            Flow::Continue => {}
            Flow::Done(outcome) => {
                if let (Some(rows), Some(n)) = (trace.as_mut(), trace_every) {
                    // The stop point of an early end is always in the trace.
                    if !before.is_multiple_of(n.max(1)) && before != setup.steps {
                        rows.push(sim.trace_row(&ev));
                    }
                    finish_trace(&outcome, rows);
                }
                return (outcome, trace);
            }
        }
    }
}
