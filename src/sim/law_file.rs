//! The closed loop's side of a law-file controller (docs/laws.md): the inputs of
//! [`crate::law_inputs!`] assembled from what the controller reads, the law's tape evaluated by the
//! CPU back end, and its outputs handed back as the built-in laws hand theirs.

use super::{state, Setup, State, TimeTerms};
use crate::law::inputs::{slot, N_INPUTS};
use crate::law::{eval, LawRef, MAX_LAW_DRAWS, MAX_STATES};
use crate::model::errors::{error_kinematics_at, TrackingErrors};
use crate::model::{Attitude, Vehicle};
use crate::sea::{actuator, SeaParams};
use crate::Num;

/// What a law file gives at one evaluation.
#[derive(Debug, Clone, Copy)]
pub struct FileEval<T: Num> {
    pub tau: [T; 3],
    /// Per channel: the lanes where the law's `breach` condition holds.
    pub breached: [T::Mask; 3],
    /// `der` of each state slot (0 for a state without one, and past the law's states).
    pub der: [T; MAX_STATES],
    /// On a sampled loop: each state slot's value after this sample (`on_sample`, or forward
    /// Euler `x + T_s der` for a state with only `der`; unused slots keep their value).
    pub next: Option<[T; MAX_STATES]>,
}

/// The control period [s] the law's `dt` input reads: the sample period on a sampled loop, the
/// plant step otherwise.
pub fn control_period<T: crate::Real>(setup: &Setup<T>) -> T {
    match setup.sea.sample_steps {
        0 => setup.dt,
        n => T::of_u32(n) * setup.dt,
    }
}

/// The inputs of the law at time terms `tt`, pose `eta` and velocities `nu` (what the
/// controller reads), with tracking errors `errors`, written into `v` (`N_INPUTS` long) in place.
/// Only what the law reads is written: the groups it does not read (the reference's
/// acceleration, the error kinematics, the nominal drift, the actuators' limits) and the nominal
/// model's values it does not read are left as they were.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn inputs_into<T: Num>(
    v: &mut [T],
    law: &LawRef,
    setup: &Setup<T::Scalar>,
    sea: &SeaParams<T>,
    tt: &TimeTerms<T>,
    att: &Attitude<T>,
    eta: &[T; 5],
    nu: &[T; 5],
    errors: &TrackingErrors<T>,
    nominal: &Vehicle<T::Scalar>,
    roll: &[T; 2],
) {
    let l = law.law();
    let any = |from: usize, n: usize| (from..from + n).any(|i| l.reads(i));
    v[slot::x..slot::x + 5].copy_from_slice(eta);
    v[slot::u..slot::u + 5].copy_from_slice(nu);
    if any(slot::x_d_ddot, 3) {
        let acc = setup.reference.accel(tt.t);
        v[slot::x_d_ddot..slot::x_d_ddot + 3].copy_from_slice(&acc);
    }
    v[slot::x_d..slot::x_d + 3].copy_from_slice(&tt.pd);
    v[slot::x_d_dot..slot::x_d_dot + 3].copy_from_slice(&tt.pd_dot);
    v[slot::x_e..slot::x_e + 3].copy_from_slice(&errors.body);
    v[slot::beta_u..slot::beta_u + 3].copy_from_slice(&tt.beta);
    v[slot::beta_u_dot..slot::beta_u_dot + 3].copy_from_slice(&tt.beta_dot);
    v[slot::rho_e] = errors.rho_e;
    v[slot::theta_e] = errors.theta_e;
    v[slot::psi_e] = errors.psi_e;
    if any(slot::g_rho, 6) {
        let kin = error_kinematics_at(att, nu, &tt.pd_dot, errors, setup.convention);
        v[slot::g_rho..slot::g_rho + 3].copy_from_slice(&kin.g);
        v[slot::r_rho..slot::r_rho + 3].copy_from_slice(&kin.r);
    }
    let n = nominal;
    for (s, x) in [
        (slot::m11, n.m11),
        (slot::m22, n.m22),
        (slot::m33, n.m33),
        (slot::m55, n.m55),
        (slot::m66, n.m66),
        (slot::d11, n.d11),
        (slot::d22, n.d22),
        (slot::d33, n.d33),
        (slot::d55, n.d55),
        (slot::d66, n.d66),
        (slot::rho_g_gml, n.rho_g_gml),
    ] {
        if l.reads(s) {
            v[s] = T::splat(x);
        }
    }
    if any(slot::f_u, 3) {
        let f = n.splat::<T>().drift_actuated_at(att.sth, nu);
        v[slot::f_u..slot::f_u + 3].copy_from_slice(&f);
    }
    for j in (0..3).filter(|&j| any(slot::tau_u_min + 2 * j, 2)) {
        let (lo, hi) = if setup.sea.actuators {
            actuator::limits(sea, j, nu[0])
        } else {
            (T::c(f64::NEG_INFINITY), T::c(f64::INFINITY))
        };
        v[slot::tau_u_min + 2 * j] = lo;
        v[slot::tau_u_min + 2 * j + 1] = hi;
    }
    v[slot::t] = tt.t;
    v[slot::dt] = T::splat(control_period(setup));
    v[slot::phi] = roll[0];
    v[slot::p] = roll[1];
}

/// The law's outputs, derivatives and (on a sampled loop) next states at the time terms `tt`,
/// pose `eta` and velocities `nu` it reads (with tracking errors `errors`), its states read from
/// `x` and its drawn parameters from `draws` (the instances' `law_draw`). The inputs, parameters
/// and states are written straight into the evaluator's operand file ([`eval::run_placed`]).
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn evaluate<T: Num>(
    setup: &Setup<T::Scalar>,
    law: &LawRef,
    sea: &SeaParams<T>,
    tt: &TimeTerms<T>,
    att: &Attitude<T>,
    eta: &[T; 5],
    nu: &[T; 5],
    errors: &TrackingErrors<T>,
    draws: &[T; MAX_LAW_DRAWS],
    x: &State<T>,
) -> FileEval<T> {
    let l = law.law();
    let prog = &l.main;
    let lay = prog.layout;
    let states: [T; MAX_STATES] = std::array::from_fn(|i| x[state::ALPHA_C + i]);
    eval::with_scratch(|regs: &mut Vec<T>| {
        eval::prepare(prog, regs);
        let (i, p, st) = (
            lay.inputs as usize,
            lay.params as usize,
            lay.states as usize,
        );
        inputs_into(
            &mut regs[i..i + N_INPUTS],
            law,
            setup,
            sea,
            tt,
            att,
            eta,
            nu,
            errors,
            &setup.controller.nominal,
            &[x[state::PHI], x[state::P]],
        );
        for k in 0..l.params.len() {
            regs[p + k] = law.value(k, draws);
        }
        regs[st..st + l.states.len()].copy_from_slice(&states[..l.states.len()]);
        eval::run_placed(prog, regs);
        outputs(setup, l, regs, &states)
    })
}

/// What the law gives from its evaluated registers `regs` and its states before the evaluation.
#[inline]
fn outputs<T: Num>(
    setup: &Setup<T::Scalar>,
    l: &crate::law::Law,
    regs: &[T],
    states: &[T; MAX_STATES],
) -> FileEval<T> {
    let r = |k: usize| eval::root(&l.main, regs, k);
    let tau = [r(0), r(1), r(2)];
    let mut der = [T::zero(); MAX_STATES];
    for (i, s) in l.states.iter().enumerate() {
        if let Some(k) = s.der {
            der[i] = r(k);
        }
    }
    let next = (setup.sea.sample_steps > 0).then(|| {
        let ts = T::splat(control_period(setup));
        std::array::from_fn(|i| match l.states.get(i) {
            Some(s) => match s.on_sample {
                Some(k) => r(k),
                None => states[i] + ts * der[i],
            },
            None => states[i],
        })
    });
    let breached = std::array::from_fn(|j| match l.breach[j] {
        Some(k) => !r(k).eq_mask(T::zero()),
        None => T::mask_none(),
    });
    FileEval {
        tau,
        breached,
        der,
        next,
    }
}

/// The states' initial values from the inputs at t = 0 (in the law's order).
pub fn initial<T: Num>(law: &LawRef, inputs: &[T; N_INPUTS], draws: &[T; MAX_LAW_DRAWS]) -> Vec<T> {
    let l = law.law();
    let params = law.values(draws);
    let mut regs = Vec::new();
    eval::run(&l.init, inputs, &params, &[], &mut regs);
    (0..l.states.len())
        .map(|k| eval::root(&l.init, &regs, k))
        .collect()
}
