//! Every status and every divergence cause, produced on purpose, on the scalar driver and in SIMD
//! packs (f64 and f32), with the event times that closed forms give where there is one.

use crate::cases::{self, Case};
use auvmc::backend::cpu::{CpuBackend, Precision};
use auvmc::backend::Backend;
use auvmc::model::tracking_errors;
use auvmc::scenario::paper_instance;
use auvmc::sim::{simulate, DivergeCause, Instance, Outcome, Status};

/// Outcomes compared bit for bit, NaN included.
fn bits(o: &Outcome) -> String {
    format!("{o:?}")
}

/// The case's instance in lanes 0 and 3 of a batch with other instances that end otherwise (so
/// lanes refill around it).
fn batch(c: &Case) -> Vec<Instance<f64>> {
    let mut other = paper_instance();
    other.sample = 1;
    let mut far = paper_instance();
    far.eta0[0] = 40.0;
    far.sample = 2;
    let mut again = c.inst;
    again.sample = 3;
    vec![c.inst, other, far, again, other]
}

fn case(name: &str) -> Case {
    cases::all()
        .into_iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no case {name}"))
}

#[test]
fn every_status_and_cause_on_the_scalar_driver_and_in_packs() {
    let all = cases::all();
    for s in Status::ALL {
        assert!(all.iter().any(|c| c.status == s), "no case ends {s:?}");
    }
    for d in DivergeCause::ALL {
        assert!(all.iter().any(|c| c.cause == Some(d)), "no case of {d:?}");
    }
    let f64_packs = CpuBackend::new(Precision::F64);
    let f32_packs = CpuBackend::new(Precision::F32);
    for c in &all {
        let (scalar, _) = simulate(&c.setup, &c.inst, None);
        assert_eq!(scalar.status, c.status, "{}: {scalar:?}", c.name);
        assert_eq!(scalar.diverge_cause, c.cause, "{}", c.name);
        let completed = matches!(c.status, Status::Ok | Status::BoundViolated);
        assert_eq!(scalar.event_time_s.is_none(), completed, "{}", c.name);
        assert_eq!(scalar.steps < c.setup.steps, !completed, "{}", c.name);
        let b = batch(c);
        let packed = f64_packs.run(&c.setup, &b, &[]).unwrap().outcomes;
        for (i, inst) in b.iter().enumerate() {
            assert_eq!(
                bits(&packed[i]),
                bits(&simulate(&c.setup, inst, None).0),
                "{}: lane {i} of the f64 pack",
                c.name
            );
        }
        let s32 = c.setup.cast::<f32>();
        let packed = f32_packs.run(&c.setup, &b, &[]).unwrap().outcomes;
        for (i, inst) in b.iter().enumerate() {
            assert_eq!(
                bits(&packed[i]),
                bits(&simulate(&s32, &inst.cast::<f32>(), None).0),
                "{}: lane {i} of the f32 pack",
                c.name
            );
        }
        assert_eq!(packed[0].status, c.status, "{} in f32", c.name);
        assert_eq!(packed[0].diverge_cause, c.cause, "{} in f32", c.name);
    }
}

/// The funnel falls below `|z_j(0)|` between t = 0 and the second RK4 stage at dt/2: the breach
/// is at t = dt/2 exactly, in channel `j` alone, for both barriers and in each channel.
#[test]
fn a_collapsing_funnel_is_breached_at_the_second_stage_of_the_first_step() {
    for (name, _, j, _) in cases::STEP_0_BREACHES {
        let c = case(name);
        let e = tracking_errors(
            &c.inst.eta0,
            &c.setup.reference.eval(0.0).0,
            c.setup.convention,
        );
        let z0 = [e.rho_e - c.setup.controller.rho_d(), e.theta_e, e.psi_e][j].abs();
        let f = c.setup.funnels.channels[j];
        let beta = |t: f64| (f.beta_0 - f.beta_inf) * (-f.rate * t).exp() + f.beta_inf;
        // Hand check of the premise: inside at t = 0, outside by a wide margin at dt/2.
        assert!(
            z0 < beta(0.0) && beta(c.setup.dt / 2.0) < 0.75 * z0,
            "{name}"
        );
        for out in [
            simulate(&c.setup, &c.inst, None).0,
            CpuBackend::new(Precision::F64)
                .run(&c.setup, &[c.inst], &[])
                .unwrap()
                .outcomes[0],
        ] {
            assert_eq!(out.status, Status::BarrierBreached, "{name}");
            assert_eq!(out.event_time_s, Some(0.5 * c.setup.dt), "{name}");
            assert_eq!((out.steps, out.t_end_s), (0, 0.0), "{name}");
            for (i, ch) in out.channels.iter().enumerate() {
                let want = (i == j).then_some(0.5 * c.setup.dt);
                assert_eq!(ch.first_violation_s, want, "{name}: channel {i}");
            }
        }
    }
    // Without a barrier the same funnel is left, not breached: first violation at the first step
    // point past the collapse (t = dt), and the run goes on to the horizon.
    let c = case("quadratic past a collapsing funnel");
    let out = simulate(&c.setup, &c.inst, None).0;
    assert_eq!(out.channels[2].first_violation_s, Some(c.setup.dt));
    assert_eq!(out.steps, c.setup.steps);
}

/// First step point `k` (time `k dt`) where `f(k dt)` holds.
fn first_step_where(dt: f64, steps: u32, f: impl Fn(f64) -> bool) -> f64 {
    (0..=steps)
        .map(|k| k as f64 * dt)
        .find(|&t| f(t))
        .expect("the closed form crosses the limit within the horizon")
}

/// The open-loop divergences happen at the first step point where the closed-form trajectory is
/// past its limit (RK4's error, ~1e-10 here, is far from every crossing).
#[test]
fn open_loop_divergences_happen_where_the_closed_forms_cross_their_limits() {
    let v = auvmc::model::Vehicle::PAPER;
    // Surge: u(t) = u_inf (1 - exp(-t/T)), u_inf = tau/d11, T = m11/d11.
    let (u_inf, tu) = (cases::SURGE_TAU_N / v.d11, v.m11 / v.d11);
    let u = |t: f64| u_inf * (1.0 - (-t / tu).exp());
    let s = |t: f64| u_inf * (t - tu * (1.0 - (-t / tu).exp()));
    let c = case("speed (open loop)");
    let want = first_step_where(c.setup.dt, c.setup.steps, |t| u(t) > cases::SURGE_LIMIT_MPS);
    let out = simulate(&c.setup, &c.inst, None).0;
    assert_eq!(out.event_time_s, Some(want), "speed: {out:?}");
    assert!((want - (-tu * (1.0 - cases::SURGE_LIMIT_MPS / u_inf).ln())).abs() <= c.setup.dt);

    let c = case("position");
    let psi0 = c.inst.eta0[4];
    let want = first_step_where(c.setup.dt, c.setup.steps, |t| {
        10.0 + s(t) * psi0.cos() > cases::POSITION_LIMIT_M
    });
    let out = simulate(&c.setup, &c.inst, None).0;
    assert_eq!(out.event_time_s, Some(want), "position: {out:?}");

    // Yaw: r(t) = r_inf (1 - exp(-t/T)), r_inf = tau/d66, T = m66/d66; the crossing is at
    // T ln 3 for a limit of 2/3 r_inf.
    let (r_inf, tr) = (cases::YAW_TAU_NM / v.d66, v.m66 / v.d66);
    let c = case("rate");
    let want = first_step_where(c.setup.dt, c.setup.steps, |t| {
        r_inf * (1.0 - (-t / tr).exp()) > cases::RATE_LIMIT_RADPS
    });
    let out = simulate(&c.setup, &c.inst, None).0;
    assert_eq!(out.event_time_s, Some(want), "rate: {out:?}");
    assert!((want - tr * 3f64.ln()).abs() <= c.setup.dt);

    // NaN after the first step, at t = 0 for a NaN start or NaN inputs.
    let c = case("non-finite after one step");
    let out = simulate(&c.setup, &c.inst, None).0;
    assert_eq!((out.event_time_s, out.steps), (Some(c.setup.dt), 1));
    for name in ["non-finite start", "non-finite inputs"] {
        let c = case(name);
        let out = simulate(&c.setup, &c.inst, None).0;
        assert_eq!((out.event_time_s, out.steps), (Some(0.0), 0), "{name}");
    }
}

/// The mirrored convention (error = target minus vehicle) on the scalar driver and in packs,
/// from starts that face the target.
#[test]
fn the_mirrored_convention_runs_alike_on_the_scalar_driver_and_in_packs() {
    use auvmc::model::Convention;
    let base = paper_instance();
    let m = cases::mirrored_start(base);
    let mut setup = cases::with_horizon(auvmc::scenario::paper_setup("tblf"), 3.0);
    let pd = setup.reference.eval(0.0).0;
    let p = tracking_errors(&base.eta0, &pd, Convention::Paper);
    setup.convention = Convention::Mirrored;
    let q = tracking_errors(&m.eta0, &pd, Convention::Mirrored);
    assert!((p.rho_e - q.rho_e).abs() < 1e-12);
    assert!((p.theta_e + q.theta_e).abs() < 1e-12);
    assert!((p.psi_e - q.psi_e).abs() < 1e-12);
    // The paper's own start is infeasible under the mirrored convention (docs/errata.md item 6).
    assert_eq!(
        simulate(&setup, &base, None).0.status,
        Status::InfeasibleAtT0
    );
    let mut insts = Vec::new();
    for i in 0..7u32 {
        let mut x = m;
        x.sample = i;
        x.eta0[0] += 0.3 * i as f64;
        x.eta0[4] += 0.05 * i as f64;
        x.nu0[0] = 0.1 * i as f64;
        insts.push(x);
    }
    for name in ["tblf", "log_blf", "backstepping"] {
        let mut s = cases::with_horizon(auvmc::scenario::paper_setup(name), 3.0);
        s.convention = Convention::Mirrored;
        let scalar: Vec<Outcome> = insts.iter().map(|i| simulate(&s, i, None).0).collect();
        assert!(
            scalar.iter().all(|o| o.status != Status::InfeasibleAtT0),
            "{name}"
        );
        let packed = CpuBackend::new(Precision::F64)
            .run(&s, &insts, &[])
            .unwrap()
            .outcomes;
        assert_eq!(
            packed.iter().map(bits).collect::<Vec<_>>(),
            scalar.iter().map(bits).collect::<Vec<_>>(),
            "{name} f64"
        );
        let s32 = s.cast::<f32>();
        let scalar32: Vec<String> = insts
            .iter()
            .map(|i| bits(&simulate(&s32, &i.cast::<f32>(), None).0))
            .collect();
        let packed32 = CpuBackend::new(Precision::F32)
            .run(&s, &insts, &[])
            .unwrap()
            .outcomes;
        assert_eq!(
            packed32.iter().map(bits).collect::<Vec<_>>(),
            scalar32,
            "{name} f32"
        );
        // And it is not the paper's convention under another name.
        let mut paper = s;
        paper.convention = Convention::Paper;
        assert_ne!(bits(&simulate(&paper, &insts[0], None).0), bits(&scalar[0]));
    }
}

/// `divergence` against docs/model.md section 10.2: a non-finite component of the state first,
/// then `|x|`, `|y|` or `|z|` past the position limit, `|theta|` past the pitch limit, `|u|`, `|v|`
/// or `|w|` past the speed limit, `|q|` or `|r|` past the rate limit, in that order. The
/// comparisons are strict (a component exactly at its limit is inside), on either sign; `psi` and
/// the controller's states have no limit.
#[test]
fn divergence_follows_the_documented_limits_and_order() {
    use auvmc::sim::{divergence, state, Limits, State};
    use DivergeCause::*;
    let limits = Limits {
        max_abs_position_m: 100.0,
        max_speed_mps: 2.0,
        max_rate_radps: 0.5,
        max_abs_pitch_rad: 1.25,
        max_abs_roll_rad: 0.75,
    };
    // Each component's limit and cause, from the documentation (state order x y z theta psi u v w
    // q r, then the 6-DOF plant's phi and p).
    let limit_of = |i: usize| match i {
        0..=2 => Some((100.0, Position)),
        3 => Some((1.25, Pitch)),
        5..=7 => Some((2.0, Speed)),
        8 | 9 => Some((0.5, Rate)),
        state::PHI => Some((0.75, Roll)),
        state::P => Some((0.5, Rate)),
        _ => None,
    };
    let order = [Position, Pitch, Roll, Speed, Rate];
    let rank = |c: DivergeCause| order.iter().position(|&o| o == c).unwrap();
    let zero = State::<f64>::from_element(0.0);
    assert_eq!(divergence(&zero, &limits), None);
    for i in 0..state::N {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut x = zero;
            x[i] = bad;
            assert_eq!(
                divergence(&x, &limits),
                Some(NonFinite),
                "{} = {bad}",
                state::NAMES[i]
            );
        }
        for sign in [1.0, -1.0] {
            let mut x = zero;
            match limit_of(i) {
                Some((lim, cause)) => {
                    x[i] = sign * lim;
                    assert_eq!(
                        divergence(&x, &limits),
                        None,
                        "{} at its limit",
                        state::NAMES[i]
                    );
                    x[i] = sign * lim.next_up();
                    assert_eq!(
                        divergence(&x, &limits),
                        Some(cause),
                        "{} past",
                        state::NAMES[i]
                    );
                    x[i] = sign * 1e300;
                    assert_eq!(
                        divergence(&x, &limits),
                        Some(cause),
                        "{} far",
                        state::NAMES[i]
                    );
                }
                None => {
                    x[i] = sign * 1e300;
                    assert_eq!(
                        divergence(&x, &limits),
                        None,
                        "{} has no limit",
                        state::NAMES[i]
                    );
                }
            }
        }
    }
    // Two components past their limits: the cause earlier in the documented order; a non-finite
    // component before any.
    for i in 0..10 {
        for j in 0..10 {
            let (Some((li, ci)), Some((lj, cj))) = (limit_of(i), limit_of(j)) else {
                continue;
            };
            let mut x = zero;
            x[i] = 2.0 * li;
            x[j] = -2.0 * lj;
            let want = if rank(ci) <= rank(cj) { ci } else { cj };
            assert_eq!(
                divergence(&x, &limits),
                Some(want),
                "{} and {}",
                state::NAMES[i],
                state::NAMES[j]
            );
            x[state::ALPHA_C + j % 9] = f64::NAN;
            assert_eq!(divergence(&x, &limits), Some(NonFinite));
        }
    }
}

/// `infeasible_at_t0` is `|z_j(0)| >= beta_j(0)` (docs/model.md section 10.2): a start exactly on
/// the funnel's edge is infeasible; one a float inside is integrated. A controller without a
/// barrier, so that nothing else ends the run at t = 0; on the scalar driver and in packs.
#[test]
fn a_start_exactly_on_the_funnel_is_infeasible() {
    use auvmc::model::Attitude;
    use auvmc::sim::funnel_errors;
    let base = cases::with_horizon(auvmc::scenario::paper_setup("ft_quadratic"), 1.0);
    let inst = paper_instance();
    let e = inst.eta0;
    let z0 = funnel_errors(
        &base,
        &e,
        &Attitude::of(e[3], e[4]),
        &base.reference.eval(0.0).0,
    );
    let packs = CpuBackend::new(Precision::F64);
    for (j, z0j) in z0.iter().enumerate() {
        let edge = z0j.abs();
        assert!(
            edge > 0.0 && edge < base.funnels.channels[j].beta_0,
            "channel {j}"
        );
        for (beta_0, infeasible) in [(edge, true), (edge.next_up(), false)] {
            let mut setup = base;
            // beta_inf = beta_0: a constant funnel, beta(0) = beta_0 exactly.
            setup.funnels.channels[j].beta_0 = beta_0;
            setup.funnels.channels[j].beta_inf = beta_0;
            let (out, _) = simulate(&setup, &inst, None);
            let packed = packs.run(&setup, &[inst], &[]).unwrap().outcomes[0];
            assert_eq!(bits(&packed), bits(&out), "channel {j}");
            if infeasible {
                assert_eq!(out.status, Status::InfeasibleAtT0, "channel {j}: {out:?}");
                assert_eq!((out.event_time_s, out.steps), (Some(0.0), 0), "channel {j}");
            } else {
                assert_ne!(out.status, Status::InfeasibleAtT0, "channel {j}: {out:?}");
                assert!(out.steps > 0, "channel {j}: {out:?}");
            }
        }
    }
}
