//! The nominal scenario's figures that docs/errata.md states ("What the nominal scenario does"),
//! pinned to the digits printed there. They are our own measurement (the CPU f64 path), not the
//! paper's; the trajectory is cross-checked against the independent NumPy yardstick
//! (`python3 bench/numpy/auv_numpy.py --check`). A change here is a change of the documented
//! behaviour: update docs/errata.md with it.

use auvmc::scenario::{paper_instance, paper_setup};
use auvmc::sim::{simulate, state, DivergeCause, Outcome, Status, TraceRow};

/// `|x - printed| <= half a unit of its last printed digit` (`unit`).
#[track_caller]
fn printed(what: &str, x: f64, value: f64, unit: f64) {
    assert!(
        (x - value).abs() <= unit / 2.0 + 1e-12,
        "{what}: {x} is not {value} (to {unit})"
    );
}

fn nominal(name: &str) -> (Outcome, Vec<TraceRow>) {
    let (o, t) = simulate(&paper_setup(name), &paper_instance(), Some(1));
    (o, t.unwrap())
}

#[test]
fn the_nominal_tblf_run_is_as_documented() {
    let (out, rows) = nominal("tblf");
    assert_eq!(out.status, Status::Diverged);
    assert_eq!(out.diverge_cause, Some(DivergeCause::Pitch));
    printed("divergence time", out.event_time_s.unwrap(), 21.67, 0.01);
    for (j, p) in [0.82, 0.52, 0.94].into_iter().enumerate() {
        printed("peak |z|/beta", out.channels[j].peak_ratio, p, 0.01);
    }
    for (j, p) in [1563.0, 165.0, 1180.0].into_iter().enumerate() {
        printed("peak input", out.inputs[j].peak_abs, p, 1.0);
    }
    // When the input peaks are reached (docs/errata.md).
    for (j, t_peak) in [1.37, 0.0, 1.05].into_iter().enumerate() {
        let at = rows
            .iter()
            .find(|r| r.tau[j].abs() == out.inputs[j].peak_abs)
            .unwrap();
        printed("time of the peak input", at.t, t_peak, 0.01);
    }
    let at = |t: f64| rows.iter().find(|r| (r.t - t).abs() < 1e-9).unwrap();
    printed("rho_e(0)", at(0.0).errors[0], 12.25, 0.01);
    printed("rho_e(13 s)", at(13.0).errors[0], 1.0, 0.1);
    // The last row is the stop point at 21.67 s (docs/errata.md: 0.525 m).
    printed(
        "rho_e at the stop",
        rows.last().unwrap().errors[0],
        0.525,
        0.001,
    );
    let late = rows.iter().filter(|r| r.t >= 2.0);
    let (th, ps) = late.fold((0.0f64, 0.0f64), |(a, b), r| {
        (a.max(r.errors[1].abs()), b.max(r.errors[2].abs()))
    });
    assert!(
        th <= 0.0265 && ps <= 0.0585,
        "|theta_e| {th}, |psi_e| {ps} from t = 2 s"
    );
    // Backing onto the path: the surge speed, sampled every 0.1 s.
    let sampled: Vec<f64> = rows
        .iter()
        .step_by(10)
        .map(|r| r.state[state::NU])
        .collect();
    printed(
        "mean u",
        sampled.iter().sum::<f64>() / sampled.len() as f64,
        -1.47,
        0.01,
    );
    let min_u = rows
        .iter()
        .filter(|r| r.t <= 1.0)
        .map(|r| r.state[state::NU])
        .fold(f64::INFINITY, f64::min);
    printed("min u in the first second", min_u, -11.6, 0.1);
    // The pitch: -0.9 rad at t = 10 s, -1.2 rad at t = 21 s.
    printed("pitch at 10 s", at(10.0).state[3], -0.9, 0.1);
    printed("pitch at 21 s", at(21.0).state[3], -1.2, 0.1);
}

#[test]
fn the_nominal_run_does_not_depend_on_the_step_and_the_other_controllers_meet_the_pole() {
    for dt in [0.005, 0.0025] {
        let mut s = paper_setup("tblf");
        s.dt = dt;
        s.steps = auvmc::sim::Setup::<f64>::steps_for(60.0, dt);
        let out = simulate(&s, &paper_instance(), None).0;
        assert_eq!(out.diverge_cause, Some(DivergeCause::Pitch), "dt {dt}");
        printed("divergence time", out.event_time_s.unwrap(), 21.67, 0.01);
        // "the same peaks": to the three digits of 1.56e3 N (1563.9 N at dt = 0.005 s).
        printed("peak tau_u", out.inputs[0].peak_abs, 1560.0, 10.0);
        for (j, p) in [0.82, 0.52, 0.94].into_iter().enumerate() {
            printed("peak |z|/beta", out.channels[j].peak_ratio, p, 0.01);
        }
    }
    // With the pitch limit at 1.57 rad the tan barrier is breached at 27.0 s instead.
    let mut s = paper_setup("tblf");
    s.limits.max_abs_pitch_rad = 1.57;
    let out = simulate(&s, &paper_instance(), None).0;
    assert_eq!(out.status, Status::BarrierBreached);
    printed("breach time", out.event_time_s.unwrap(), 27.0, 0.1);
    let out = nominal("log_blf").0;
    assert_eq!(out.diverge_cause, Some(DivergeCause::Pitch));
    printed(
        "log_blf divergence time",
        out.event_time_s.unwrap(),
        26.7,
        0.1,
    );
    for name in ["ft_quadratic", "backstepping"] {
        let out = nominal(name).0;
        assert_eq!(out.diverge_cause, Some(DivergeCause::Pitch), "{name}");
        // "near 42.5 s"
        assert!(
            (out.event_time_s.unwrap() - 42.5).abs() < 0.5,
            "{name}: {:?}",
            out.event_time_s
        );
        printed(
            "rho funnel left",
            out.channels[0].first_violation_s.unwrap(),
            1.5,
            0.1,
        );
    }
}
