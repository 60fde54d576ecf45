//! Physics identities of the plant through the full simulator: energy conservation without
//! damping (to RK4 accuracy, with its order of convergence), and the heave and pitch channels
//! against their closed forms.

use crate::cases::open_loop;
use auvmc::model::Vehicle;
use auvmc::sim::{simulate, state, Setup, Status, TraceRow};

/// Kinetic plus restoring energy [J]: `T = (m11 u^2 + m22 v^2 + m33 w^2 + m55 q^2 + m66 r^2)/2`,
/// `U = rho_g_gml (1 - cos theta)` (the pitch moment `-rho_g_gml sin theta` is `-dU/dtheta`).
fn energy(v: &Vehicle, row: &TraceRow) -> (f64, f64) {
    let n = &row.state[state::NU..state::NU + 5];
    let m = [v.m11, v.m22, v.m33, v.m55, v.m66];
    let kinetic = 0.5 * (0..5).map(|i| m[i] * n[i] * n[i]).sum::<f64>();
    (kinetic, v.rho_g_gml * (1.0 - row.state[3].cos()))
}

/// Largest energy error over 20 s at step `dt`, and the largest swing of the kinetic part.
fn energy_drift(dt: f64) -> (f64, f64) {
    let (mut setup, mut inst) = open_loop([0.0; 3], 20.0);
    setup.dt = dt;
    setup.steps = Setup::<f64>::steps_for(20.0, dt);
    inst.vehicle = Vehicle {
        d11: 0.0,
        d22: 0.0,
        d33: 0.0,
        d55: 0.0,
        d66: 0.0,
        ..Vehicle::PAPER
    };
    inst.eta0[3] = 0.1;
    inst.nu0 = [0.3, 0.1, -0.05, 0.05, 0.1];
    let (out, rows) = simulate(&setup, &inst, Some(1));
    assert!(
        matches!(out.status, Status::Ok | Status::BoundViolated),
        "{out:?}"
    );
    let rows = rows.unwrap();
    let e = |r: &TraceRow| {
        let (t, u) = energy(&inst.vehicle, r);
        t + u
    };
    let e0 = e(&rows[0]);
    let t0 = energy(&inst.vehicle, &rows[0]).0;
    let drift = rows.iter().map(|r| (e(r) - e0).abs()).fold(0.0, f64::max) / e0;
    let swing = rows
        .iter()
        .map(|r| (energy(&inst.vehicle, r).0 - t0).abs())
        .fold(0.0, f64::max)
        / e0;
    (drift, swing)
}

/// Without damping, input or disturbance, the 5-DOF Coriolis terms cancel in dT/dt and the
/// restoring moment is conservative: `T + U` is constant. RK4 conserves it to O(dt^4).
#[test]
fn energy_is_conserved_without_damping_to_fourth_order_in_dt() {
    let (coarse, swing) = energy_drift(0.1);
    let (mid, _) = energy_drift(0.05);
    let (fine, _) = energy_drift(0.025);
    eprintln!("relative energy drift over 20 s: dt 0.1: {coarse:.3e}, 0.05: {mid:.3e}, 0.025: {fine:.3e}; kinetic swing {swing:.3e}");
    // Energy moves between its parts (the identity is not trivially met).
    assert!(swing > 1e-2, "kinetic energy swing {swing}");
    for (a, b) in [(coarse, mid), (mid, fine)] {
        let order = (a / b).log2();
        assert!(
            (3.5..4.5).contains(&order),
            "order {order} ({a:e} -> {b:e})"
        );
    }
    let (paper_dt, _) = energy_drift(0.01);
    assert!(paper_dt < 1e-9, "drift at dt = 0.01: {paper_dt:e}");
}

/// Heave: with a constant heave disturbance `d_w` and nothing else, `w` is a first-order lag to
/// `d_w m33/d33` with time constant `m33/d33`, and `z` its integral (theta = 0).
#[test]
fn pure_heave_settles_at_d_times_m33_over_d33() {
    let (setup, mut inst) = open_loop([0.0; 3], 10.0);
    let d_w = 0.3;
    inst.disturbance.channels[2].bias = d_w;
    let (_, rows) = simulate(&setup, &inst, Some(20));
    let v = &inst.vehicle;
    let (w_inf, tc) = (d_w * v.m33 / v.d33, v.m33 / v.d33);
    let rows = rows.unwrap();
    assert!(rows.len() > 40);
    for row in rows {
        let t = row.t;
        let w = w_inf * (1.0 - (-t / tc).exp());
        let z = -10.0 + w_inf * (t - tc * (1.0 - (-t / tc).exp()));
        assert!((row.state[state::NU + 2] - w).abs() < 1e-9, "w at t={t}");
        assert!((row.state[2] - z).abs() < 1e-8, "z at t={t}");
        for i in [0, 1, 3, 4] {
            let expect = [10.0, 0.0, -10.0, 0.0, 0.3][i];
            assert!((row.state[i] - expect).abs() < 1e-12, "pose {i} at t={t}");
        }
        for i in [0, 1, 3, 4] {
            assert!(
                row.state[state::NU + i].abs() < 1e-12,
                "velocity {i} at t={t}"
            );
        }
    }
}

/// Pitch without restoring moment: `q` is a first-order lag to `tau_q/d55` with time constant
/// `m55/d55`, and theta its integral; the position and heading do not move.
#[test]
fn pure_pitch_without_restoring_spins_up_to_tau_over_d55() {
    let tau_q = 1.0;
    let (setup, mut inst) = open_loop([0.0, tau_q, 0.0], 10.0);
    inst.vehicle.rho_g_gml = 0.0;
    let (_, rows) = simulate(&setup, &inst, Some(20));
    let v = &inst.vehicle;
    let (q_inf, tc) = (tau_q / v.d55, v.m55 / v.d55);
    let rows = rows.unwrap();
    assert!(rows.len() > 40);
    for row in rows {
        let t = row.t;
        let q = q_inf * (1.0 - (-t / tc).exp());
        let theta = q_inf * (t - tc * (1.0 - (-t / tc).exp()));
        assert!((row.state[state::NU + 3] - q).abs() < 1e-9, "q at t={t}");
        assert!((row.state[3] - theta).abs() < 1e-8, "theta at t={t}");
        for i in [0, 1, 2, 4] {
            let expect = [10.0, 0.0, -10.0, 0.0, 0.3][i];
            assert!((row.state[i] - expect).abs() < 1e-12, "pose {i} at t={t}");
        }
    }
}

/// Pitch with the restoring moment: the damped pendulum settles where it balances the input,
/// `sin theta = tau_q / rho_g_gml` (damping ratio ~1 here: settled to 1e-9 in 60 s).
#[test]
fn constant_pitch_torque_settles_where_the_restoring_moment_balances_it() {
    let tau_q = 2.0;
    let (setup, inst) = open_loop([0.0, tau_q, 0.0], 60.0);
    let (out, rows) = simulate(&setup, &inst, Some(100));
    assert_eq!(out.steps, setup.steps);
    let last = rows.unwrap().pop().unwrap();
    let want = (tau_q / inst.vehicle.rho_g_gml).asin();
    assert!(
        (last.state[3] - want).abs() < 1e-9,
        "{} vs {want}",
        last.state[3]
    );
    assert!(last.state[state::NU + 3].abs() < 1e-9);
}

/// Quadratic damping against the closed form of a coasting vehicle, `x(t) = x0 / (1 + dq x0 t /
/// m)`, in each of the five channels alone (`d11q` .. `d66q`, `cases::QUADRATIC_COASTS`), on the
/// f64 CPU path (RK4 at dt = 0.01 s: the error is O(dt^4), far below 1e-9).
#[test]
fn quadratic_damping_coasts_like_its_closed_form() {
    for (channel, x0) in crate::cases::QUADRATIC_COASTS {
        let (setup, inst, m, dq) = crate::cases::quadratic_coast(channel, x0, 10.0);
        let (out, rows) = simulate(&setup, &inst, Some(1));
        assert!(
            matches!(out.status, Status::Ok | Status::BoundViolated),
            "{out:?}"
        );
        let rows = rows.unwrap();
        assert!(rows.len() > 900, "{} rows", rows.len());
        let mut worst = 0.0f64;
        for r in &rows {
            let want = x0 / (1.0 + dq * x0 * r.t / m);
            worst = worst.max((r.state[state::NU + channel] - want).abs());
            for k in (0..5).filter(|&k| k != channel) {
                assert_eq!(r.state[state::NU + k], 0.0, "channel {k} at t = {}", r.t);
            }
        }
        let last = rows.last().unwrap();
        let end = last.state[state::NU + channel];
        assert!(
            end < 0.5 * x0,
            "channel {channel}: {end} at t = {} has barely slowed",
            last.t
        );
        assert!(worst < 1e-9, "channel {channel}: largest error {worst:e}");
    }
}

/// The lift terms against the closed form of a glide (`cases::lift_glide`): at constant surge
/// speed each transverse channel decays as `x0 exp(-(d - c U) t / m)` with its lift coefficient
/// `c`, while the coupled channel, whose Munk or Coriolis coupling the case cancels with the other
/// lift coefficient, stays exactly 0 (so each coefficient's sign and place in the equations is
/// checked, on the f64 CPU path; RK4 at dt = 0.01 s).
#[test]
fn lift_terms_decay_like_the_closed_form_of_a_glide() {
    for (channel, x0, coupled) in [(1usize, 0.2, 4usize), (2, 0.2, 3), (3, 0.1, 2), (4, 0.1, 1)] {
        let (setup, inst, rate, linear) = crate::cases::lift_glide(channel, x0, 5.0);
        let (out, rows) = simulate(&setup, &inst, Some(1));
        assert!(
            matches!(out.status, Status::Ok | Status::BoundViolated),
            "{out:?}"
        );
        let rows = rows.unwrap();
        assert!(rows.len() > 450, "{} rows", rows.len());
        let (mut worst, mut lift_effect) = (0.0f64, 0.0f64);
        for r in &rows {
            let x = r.state[state::NU + channel];
            worst = worst.max((x - x0 * (-rate * r.t).exp()).abs());
            // Without the lift the channel would be `x0 exp(-d t / m)`.
            lift_effect = lift_effect.max((x - x0 * (-linear * r.t).exp()).abs());
            assert_eq!(
                r.state[state::NU + coupled],
                0.0,
                "channel {coupled} at t = {}",
                r.t
            );
            let du = r.state[state::NU] - crate::cases::GLIDE_U_MPS;
            assert!(du.abs() < 1e-12, "surge drifted by {du:e} at t = {}", r.t);
        }
        assert!(
            lift_effect > 0.05 * x0,
            "channel {channel}: the lift did nothing ({lift_effect:e})"
        );
        // RK4's error for `x' = -a x` is `x0 t a (a dt)^4 / 120` to leading order: at most
        // 5 s * 4.2/s * 0.042^4 / 120 = 5e-7 relative here (sway, the fastest), about 1e-8 seen.
        assert!(
            worst < 1e-7 * x0,
            "channel {channel}: largest error {worst:e}"
        );
    }
}
