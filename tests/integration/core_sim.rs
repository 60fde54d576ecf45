//! The simulator as a whole: DSC filter and adaptive laws against closed forms, classification of
//! runs that leave their funnel, determinism, and the f32 mirror.

use auvmc::control::channel::{channel_law, ChannelInput, LawFlags};
use auvmc::control::Barrier;
use auvmc::scenario::{paper_instance, paper_setup};
use auvmc::sim::{rk4_step, simulate, Status};
use nalgebra::SVector;

/// With `z = 0` (so `Gamma = 0` and `alpha_m = -R/g` is constant) the DSC filter is the linear
/// lag `kappa alpha_c' = alpha_m - alpha_c`, and with `e` frozen the leakage-only adaptive laws are
/// linear too: all three have closed forms.
#[test]
fn dsc_filter_and_adaptive_laws_integrate_as_written() {
    let setup = paper_setup("tblf");
    let mut gains = setup.controller.effective_gains(2);
    gains.kappa = 0.5;
    gains.k_lambda1 = 0.0;
    gains.k_h1 = 0.0;
    gains.k_lambda = 0.3;
    gains.k_h = 0.2;
    let rbf = setup.controller.rbf;
    let flags = LawFlags {
        barrier: Barrier::Tan,
        mlp: true,
        nominal_compensation: true,
        exact_e1: false,
    };
    let (g, r) = (-1.1, 0.33);
    let alpha_m = -r / g;
    let input = |alpha_c: f64, lambda_hat: f64, h_hat: f64, c: f64| ChannelInput {
        z: 0.0,
        beta: 1.0,
        beta_dot: 0.0,
        g,
        r,
        c,
        alpha_c,
        lambda_hat,
        h_hat,
        f: 0.0,
        m: 15.0,
    };

    // Filter: alpha_c(t) = alpha_m + (alpha_c0 - alpha_m) exp(-t/kappa).
    let field = |_t: f64, x: &SVector<f64, 1>| {
        Ok::<_, ()>(SVector::<f64, 1>::new(
            channel_law(flags, &gains, &rbf, &input(x[0], 0.0, 0.0, 0.0)).alpha_c_dot,
        ))
    };
    let (dt, mut x, a0) = (0.01, SVector::<f64, 1>::new(2.0), 2.0);
    for k in 0..300 {
        let t = k as f64 * dt;
        let k1 = field(t, &x).unwrap();
        x = rk4_step(field, t, &x, k1, dt).unwrap();
        let t1 = t + dt;
        let exact = alpha_m + (a0 - alpha_m) * (-t1 / gains.kappa).exp();
        assert!(
            (x[0] - exact).abs() < 1e-9,
            "alpha_c at t={t1}: {} vs {exact}",
            x[0]
        );
    }

    // Adaptive laws with alpha_c = alpha_m (so the filter rests and e = c - alpha_m is constant):
    // lambda' = D e^2 - k_lambda lambda, h' = e tanh(e/l) - k_h h.
    let c = 0.9;
    let e = c - alpha_m;
    let probe = channel_law(flags, &gains, &rbf, &input(alpha_m, 0.0, 0.0, c));
    assert_eq!(probe.alpha_c_dot, 0.0);
    let d = probe.d_mlp;
    assert!(d > 0.0);
    let field2 = |_t: f64, x: &SVector<f64, 2>| {
        let o = channel_law(flags, &gains, &rbf, &input(alpha_m, x[0], x[1], c));
        Ok::<_, ()>(SVector::<f64, 2>::new(o.lambda_dot, o.h_dot))
    };
    let mut y = SVector::<f64, 2>::new(0.0, 0.5);
    for k in 0..500 {
        let t = k as f64 * dt;
        let k1 = field2(t, &y).unwrap();
        y = rk4_step(field2, t, &y, k1, dt).unwrap();
        let t1 = t + dt;
        let lam = d * e * e / gains.k_lambda * (1.0 - (-gains.k_lambda * t1).exp());
        let a = e * (e / gains.l).tanh() / gains.k_h;
        let h = a + (0.5 - a) * (-gains.k_h * t1).exp();
        assert!(
            (y[0] - lam).abs() < 1e-10 && (y[1] - h).abs() < 1e-10,
            "t={t1}: {y:?} vs ({lam}, {h})"
        );
    }
}

/// `rk4_step` against two closed forms of the classical RK4 step: on a field of time alone,
/// `x' = f(t)`, the step is Simpson's rule, `dt/6 (f(t) + 4 f(t + dt/2) + f(t + dt))`, exact for
/// a cubic (so the stages' times are checked: the simulator's own fields only tell the end stage
/// from the middle ones); on `x' = a x` it is the Taylor polynomial of `exp(a dt)` to fourth order.
/// An undefined field stops the step at the fraction of `dt` of the stage that met it.
#[test]
fn rk4_steps_a_cubic_in_time_exactly_and_x_dot_ax_to_fourth_order() {
    let cubic = |t: f64| 2.0 * t * t * t - 3.0 * t * t + 0.5 * t - 4.0;
    let integral = |t: f64| 0.5 * t.powi(4) - t.powi(3) + 0.25 * t * t - 4.0 * t;
    for (t, dt) in [(1.3, 0.5), (-2.0, 0.25), (7.0, 0.125)] {
        let x = SVector::<f64, 1>::new(0.7);
        let f = |ts: f64, _: &SVector<f64, 1>| Ok::<_, ()>(SVector::<f64, 1>::new(cubic(ts)));
        let k1 = f(t, &x).unwrap();
        let stepped = rk4_step(f, t, &x, k1, dt).unwrap()[0];
        let exact = 0.7 + integral(t + dt) - integral(t);
        assert!(
            (stepped - exact).abs() < 1e-12 * (1.0 + exact.abs()),
            "t = {t}, dt = {dt}: {stepped} vs {exact}"
        );
    }
    for (a, dt) in [(-0.8, 0.3), (1.7, 0.05)] {
        let x = SVector::<f64, 2>::new(1.5, -0.25);
        let f = |_: f64, xs: &SVector<f64, 2>| Ok::<_, ()>(xs * a);
        let y = rk4_step(f, 0.0, &x, x * a, dt).unwrap();
        let h = a * dt;
        let taylor = 1.0 + h + h * h / 2.0 + h * h * h / 6.0 + h.powi(4) / 24.0;
        for i in 0..2 {
            assert!((y[i] - x[i] * taylor).abs() < 1e-14, "{a} {dt}: {y:?}");
        }
    }
    // The stages sit at t + dt/2, t + dt/2, t + dt: a field undefined from a time on stops the
    // step at the first stage past it, with that stage's fraction of dt.
    let x = SVector::<f64, 1>::new(0.0);
    for (from, frac) in [(10.2, 0.5), (10.6, 1.0)] {
        let f = |ts: f64, _: &SVector<f64, 1>| {
            if ts >= from {
                Err(ts)
            } else {
                Ok(SVector::<f64, 1>::new(1.0))
            }
        };
        assert_eq!(rk4_step(f, 10.0, &x, x, 1.0), Err((frac, 10.0 + frac)));
    }
}

#[test]
fn a_run_that_breaches_its_barrier_is_stopped_and_classified() {
    // A psi funnel that closes faster than the vehicle can turn.
    let mut setup = paper_setup("tblf");
    setup.funnels.channels[2].beta_inf = 0.005;
    setup.funnels.channels[2].rate = 5.0;
    let (out, trace) = simulate(&setup, &paper_instance(), Some(1));
    assert_eq!(out.status, Status::BarrierBreached, "{out:?}");
    let t_event = out.event_time_s.expect("breach time");
    assert!(t_event < 60.0 && (t_event - out.t_end_s).abs() <= setup.dt);
    assert_eq!(
        out.channels[2].first_violation_s,
        Some(t_event),
        "the breached channel records the breach"
    );
    assert_eq!(out.channels[0].first_violation_s, None);
    assert!(out.steps < setup.steps);
    let trace = trace.unwrap();
    assert!(
        (trace.last().unwrap().t - out.t_end_s).abs() < 1e-12,
        "trace ends where the run stopped"
    );
    for row in &trace {
        assert!(row.state.iter().all(|x| x.is_finite()));
    }
    assert_outcome_finite(&out);
    assert!(
        out.channels.iter().all(|c| c.settling_time_s.is_none()),
        "a stopped run has not settled"
    );
}

#[test]
fn a_run_without_barrier_that_leaves_its_funnel_is_classified_not_stopped_or_diverges() {
    // Backstepping overshoots the rho funnel early (|rho_e| > beta_u near t = 1.3 s) and, with a
    // surge bias that happens to keep its pitch away from the pole, still reaches the horizon.
    let setup = paper_setup("backstepping");
    let mut inst = paper_instance();
    inst.disturbance.channels[0].bias = 5.0;
    let (out, _) = simulate(&setup, &inst, None);
    assert_eq!(out.status, Status::BoundViolated, "{out:?}");
    assert_eq!(out.t_end_s, 60.0);
    let fv = out.channels[0].first_violation_s.expect("rho funnel left");
    assert!(fv > 0.0 && out.channels[0].time_outside_s > 0.0 && out.channels[0].peak_ratio > 1.0);
    assert_outcome_finite(&out);
}

#[test]
fn a_state_past_a_limit_is_diverged_at_that_time() {
    let mut setup = paper_setup("tblf");
    setup.limits.max_speed_mps = 0.05;
    let (out, _) = simulate(&setup, &paper_instance(), None);
    assert_eq!(out.status, Status::Diverged);
    assert_eq!(out.diverge_cause, Some(auvmc::sim::DivergeCause::Speed));
    let t = out.event_time_s.unwrap();
    assert!(t > 0.0 && t < 60.0);
    assert_outcome_finite(&out);
}

#[test]
fn a_start_outside_the_funnel_is_infeasible_and_not_integrated() {
    let setup = paper_setup("tblf");
    let mut inst = paper_instance();
    inst.eta0[0] = 40.0;
    let (out, _) = simulate(&setup, &inst, None);
    assert_eq!(out.status, Status::InfeasibleAtT0);
    assert_eq!((out.steps, out.event_time_s), (0, Some(0.0)));
    assert!(out.channels[0].peak_ratio >= 1.0);
}

#[test]
fn reruns_are_bit_identical_in_f64_and_f32() {
    let setup = paper_setup("tblf");
    let mut inst = paper_instance();
    for c in &mut inst.disturbance.channels {
        c.gm_sigma = 0.05;
        c.gm_tau = 5.0;
    }
    let a = simulate(&setup, &inst, Some(10));
    let b = simulate(&setup, &inst, Some(10));
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    let s32 = setup.cast::<f32>();
    let i32_ = inst.cast::<f32>();
    let c = simulate(&s32, &i32_, Some(10));
    let d = simulate(&s32, &i32_, Some(10));
    assert_eq!(c.0, d.0);
    assert_eq!(c.1, d.1);
    // The two precisions: the same run, told apart only by rounding (so f32 is really f32).
    let (r64, r32) = (a.1.unwrap(), c.1.unwrap());
    assert_eq!(a.0.status, c.0.status);
    assert_eq!(r64.len(), r32.len());
    let mut worst = 0.0f64;
    for (x, y) in r64.iter().zip(&r32) {
        for (p, q) in x.state.iter().zip(&y.state) {
            worst = worst.max((p - q).abs() / (1.0 + p.abs()));
        }
    }
    assert!(worst > 0.0, "the f32 run is bit-identical to the f64 one");
    assert!(worst < 1e-3, "f32 and f64 states differ by {worst}");
    for j in 0..3 {
        let (p, q) = (a.0.channels[j].peak_ratio, c.0.channels[j].peak_ratio);
        assert!((p - q).abs() < 1e-4, "peak ratio {j}: {p} vs {q}");
    }
}

fn assert_outcome_finite(out: &auvmc::sim::Outcome) {
    for c in &out.channels {
        assert!(c.peak_ratio.is_finite() && c.iae.is_finite() && c.time_outside_s.is_finite());
    }
    for i in &out.inputs {
        assert!(i.peak_abs.is_finite() && i.rms.is_finite());
    }
    assert!(out.min_rho_e_m.is_finite());
}

/// A trace with `trace_every = n` holds the step points `k = 0, n, 2n, ...`, the last step point
/// and the point where an early end stops the run, each once, in order, at `t = k dt` (the rule
/// of `sim::simulate`'s documentation), on the continuous and on the sampled loop: completed runs
/// whose horizon is not a multiple of `n`, and early ends on and off the grid.
#[test]
fn traces_hold_every_nth_point_the_last_and_the_stop_point() {
    use crate::cases;
    let by_name = |name: &str| {
        cases::all()
            .into_iter()
            .find(|c| c.name == name)
            .unwrap_or_else(|| panic!("no case {name}"))
    };
    let mut checked_off_grid_end = false;
    let mut checked_on_grid_end = false;
    for name in ["ok", "position", "tan breach", "infeasible"] {
        let c = by_name(name);
        for sample_steps in [0, 5] {
            let mut setup = c.setup;
            setup.sea.sample_steps = sample_steps;
            let (out, _) = simulate(&setup, &c.inst, None);
            let stop = out.steps;
            let completed = matches!(out.status, Status::Ok | Status::BoundViolated);
            assert_eq!(stop == setup.steps, completed, "{name}: {out:?}");
            // Grids the stop point is off (7, 11) and, for an early end, one it is on.
            let mut grids = vec![7u32, 11];
            if !completed && stop > 0 {
                let on = (2..=stop)
                    .find(|n| stop % n == 0 && stop / n >= 2)
                    .unwrap_or(stop);
                grids.push(on);
            }
            for n in grids {
                let (again, rows) = simulate(&setup, &c.inst, Some(n));
                assert_eq!(
                    format!("{again:?}"),
                    format!("{out:?}"),
                    "{name}: tracing changes the run"
                );
                let mut want: Vec<u32> = (0..=stop).filter(|k| k % n == 0).collect();
                if stop % n != 0 {
                    want.push(stop);
                }
                if !completed && stop > 0 {
                    if stop % n == 0 {
                        checked_on_grid_end = true;
                    } else {
                        checked_off_grid_end = true;
                    }
                }
                let got: Vec<f64> = rows.unwrap().iter().map(|r| r.t).collect();
                let want: Vec<f64> = want.iter().map(|&k| k as f64 * setup.dt).collect();
                assert_eq!(got, want, "{name}, sample_steps {sample_steps}, every {n}");
            }
        }
    }
    assert!(checked_off_grid_end && checked_on_grid_end);
    // A horizon that is not a multiple of the grid, so the last point is extra.
    let c = by_name("ok");
    assert!(c.setup.steps % 7 != 0 && c.setup.steps % 11 != 0);
}
