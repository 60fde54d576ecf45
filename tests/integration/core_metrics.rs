//! The run metrics (IAE, settling time, time outside, first violation, peak and RMS inputs, the
//! smallest rho_e and the in-step event time) recomputed from a trace of every step point by code
//! of its own, from the definitions in `sim::outcome`:
//!
//! - peaks and first violations over the observed step points; `|z| >= beta` is a violation;
//! - integrals as left Riemann sums over the step intervals of `[0, t_end]` (a step the run did
//!   not complete, stopped at an inner RK4 stage, counts for none);
//! - the settling time is the end of the last step interval that starts outside the band, 0 when
//!   the run never is, none when it is outside at the horizon or stopped early;
//! - the RMS of an input is `sqrt(integral of tau^2 / t_end)`.

use crate::cases;
use auvmc::scenario::{paper_instance, paper_setup};
use auvmc::sim::{dynamics, simulate, state, Instance, Outcome, Setup, State, Status, TraceRow};

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

/// What the outcome should say, from the rows of a trace with every step point.
#[derive(Debug)]
struct Expected {
    peak: [f64; 3],
    first_violation: [Option<f64>; 3],
    outside: [f64; 3],
    iae: [f64; 3],
    settling: [Option<f64>; 3],
    tau_peak: [f64; 3],
    rms: [f64; 3],
    min_rho: f64,
}

/// `observed` rows have their errors looked at, the first `inputs` of them their inputs, and the
/// first `integrated` of them start a step interval that counts for the integrals.
fn recompute(
    setup: &Setup<f64>,
    rows: &[TraceRow],
    observed: usize,
    inputs: usize,
    integrated: usize,
    completed: bool,
) -> Expected {
    let dt = setup.dt;
    let rows = &rows[..observed];
    let ratio = |r: &TraceRow, j: usize| r.errors[j].abs() / r.beta[j];
    let ch = |f: &dyn Fn(usize) -> f64| -> [f64; 3] { [f(0), f(1), f(2)] };
    Expected {
        peak: ch(&|j| rows.iter().map(|r| ratio(r, j)).fold(0.0, f64::max)),
        first_violation: [0, 1, 2].map(|j| rows.iter().find(|r| ratio(r, j) >= 1.0).map(|r| r.t)),
        outside: ch(&|j| {
            rows[..integrated]
                .iter()
                .filter(|r| ratio(r, j) >= 1.0)
                .count() as f64
                * dt
        }),
        iae: ch(&|j| {
            rows[..integrated]
                .iter()
                .map(|r| r.errors[j].abs() * dt)
                .sum()
        }),
        settling: [0, 1, 2].map(|j| {
            let band = setup.funnels.channels[j].settle_band;
            if !completed {
                return None;
            }
            match rows.iter().rposition(|r| r.errors[j].abs() > band) {
                None => Some(0.0),
                Some(k) if k < setup.steps as usize => Some((k + 1) as f64 * dt),
                Some(_) => None,
            }
        }),
        tau_peak: ch(&|j| {
            rows[..inputs]
                .iter()
                .map(|r| r.tau[j].abs())
                .fold(0.0, f64::max)
        }),
        rms: ch(&|j| {
            let sq: f64 = rows[..integrated]
                .iter()
                .map(|r| r.tau[j] * r.tau[j] * dt)
                .sum();
            // Over the integrated window; with none, the one input seen.
            if integrated == 0 {
                rows[..inputs]
                    .iter()
                    .map(|r| r.tau[j].abs())
                    .fold(0.0, f64::max)
            } else {
                (sq / (integrated as f64 * dt)).sqrt()
            }
        }),
        min_rho: rows
            .iter()
            .map(|r| r.errors[0])
            .fold(f64::INFINITY, f64::min),
    }
}

fn assert_matches(what: &str, out: &Outcome, want: &Expected) {
    for j in 0..3 {
        let c = &out.channels[j];
        assert!(
            close(c.peak_ratio, want.peak[j]),
            "{what} peak ratio {j}: {} vs {}",
            c.peak_ratio,
            want.peak[j]
        );
        assert_eq!(
            c.first_violation_s, want.first_violation[j],
            "{what} first violation {j}"
        );
        assert!(
            close(c.time_outside_s, want.outside[j]),
            "{what} time outside {j}: {} vs {}",
            c.time_outside_s,
            want.outside[j]
        );
        assert!(
            close(c.iae, want.iae[j]),
            "{what} IAE {j}: {} vs {}",
            c.iae,
            want.iae[j]
        );
        assert_eq!(
            c.settling_time_s, want.settling[j],
            "{what} settling time {j}"
        );
        let i = &out.inputs[j];
        assert!(
            close(i.peak_abs, want.tau_peak[j]),
            "{what} peak input {j}: {} vs {}",
            i.peak_abs,
            want.tau_peak[j]
        );
        assert!(
            close(i.rms, want.rms[j]),
            "{what} RMS input {j}: {} vs {}",
            i.rms,
            want.rms[j]
        );
    }
    assert!(close(out.min_rho_e_m, want.min_rho), "{what} min rho");
}

fn every_step(setup: &Setup<f64>, inst: &Instance<f64>) -> (Outcome, Vec<TraceRow>) {
    let (out, rows) = simulate(setup, inst, Some(1));
    let rows = rows.unwrap();
    assert_eq!(rows.len() as u32, out.steps + 1, "one row per step point");
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.t, k as f64 * setup.dt);
    }
    (out, rows)
}

fn completed_run(what: &str, setup: &Setup<f64>, inst: &Instance<f64>, status: Status) -> Outcome {
    let (out, rows) = every_step(setup, inst);
    assert_eq!(out.status, status, "{what}: {out:?}");
    let n = setup.steps as usize;
    let want = recompute(setup, &rows, n + 1, n + 1, n, true);
    assert_matches(what, &out, &want);
    out
}

#[test]
fn metrics_of_completed_runs_agree_with_the_trace() {
    // The nominal run over 15 s: inside every funnel; rho_e enters its 1.25 m band near t = 12 s.
    let setup = cases::with_horizon(paper_setup("tblf"), 15.0);
    let out = completed_run("nominal 15 s", &setup, &paper_instance(), Status::Ok);
    let rho_settle = out.channels[0].settling_time_s.unwrap();
    assert!(rho_settle > 5.0 && rho_settle < 15.0, "{rho_settle}");
    assert!(out.channels.iter().all(|c| c.time_outside_s == 0.0));
    // A band it never enters: not settled (outside at the horizon).
    let mut tight = setup;
    tight.funnels.channels[0].settle_band = 0.01;
    let out = completed_run("tight band", &tight, &paper_instance(), Status::Ok);
    assert_eq!(out.channels[0].settling_time_s, None);
    // A band it starts inside of: settled at 0.
    let mut loose = setup;
    loose.funnels.channels[1].settle_band = 10.0;
    let out = completed_run("loose band", &loose, &paper_instance(), Status::Ok);
    assert_eq!(out.channels[1].settling_time_s, Some(0.0));
    // Backstepping with a surge bias leaves the rho funnel for a while and comes back.
    let c = cases::all()
        .into_iter()
        .find(|c| c.name == "bound violated")
        .unwrap();
    let out = completed_run("bound violated", &c.setup, &c.inst, Status::BoundViolated);
    assert!(out.channels[0].time_outside_s >= 10.0 * c.setup.dt);
    // Gauss-Markov currents on every channel (the trace's disturbance column is what was applied).
    let mut noisy = paper_instance();
    for ch in &mut noisy.disturbance.channels {
        ch.gm_sigma = 0.1;
        ch.gm_tau = 2.0;
    }
    completed_run("currents", &setup, &noisy, Status::Ok);
}

/// `frac` of the event time `(k + frac) dt` of a run that stopped at step point `k` of the trace's last row: `frac` is 0
/// when the point itself is breached, else that of the first RK4 stage of the step from it that
/// is (0.5 for the two midpoint stages, 1 for the end point), found here by doing the stages by
/// hand. The instance has no Gauss-Markov current.
fn breach_stage_by_hand(setup: &Setup<f64>, inst: &Instance<f64>, row: &TraceRow) -> f64 {
    let (t, dt) = (row.t, setup.dt);
    let x = State::<f64>::from_column_slice(&row.state);
    let f =
        |t: f64, x: &State<f64>| dynamics(setup, &inst.vehicle, &inst.disturbance, &[0.0; 5], t, x);
    let e1 = f(t, &x);
    if e1.any_breach() {
        return 0.0;
    }
    let e2 = f(t + dt / 2.0, &(x + e1.dx * (dt / 2.0)));
    if e2.any_breach() {
        return 0.5;
    }
    let e3 = f(t + dt / 2.0, &(x + e2.dx * (dt / 2.0)));
    if e3.any_breach() {
        return 0.5;
    }
    let e4 = f(t + dt, &(x + e3.dx * dt));
    assert!(e4.any_breach(), "no stage of the last step is breached");
    1.0
}

#[test]
fn metrics_and_event_times_of_runs_that_stop_agree_with_the_trace() {
    let step_0 = cases::STEP_0_BREACHES.map(|(name, ..)| (name, false));
    for (name, point) in [("tan breach", false), ("tan breach at a step point", true)]
        .into_iter()
        .chain(step_0)
    {
        let c = cases::all().into_iter().find(|c| c.name == name).unwrap();
        let (out, rows) = every_step(&c.setup, &c.inst);
        assert_eq!(out.status, Status::BarrierBreached, "{name}");
        let last = rows.last().unwrap();
        let frac = breach_stage_by_hand(&c.setup, &c.inst, last);
        let k = out.steps as usize;
        let event = out.event_time_s.expect("a breach time");
        assert!(
            close(event, (k as f64 + frac) * c.setup.dt),
            "{name}: {event} vs stage {frac} of step {k}"
        );
        assert_eq!(out.t_end_s, last.t, "{name}");
        let at_stage = frac > 0.0;
        assert_eq!(!at_stage, point, "{name}: breach at a step point");
        // A breach at a stage: point k was observed in full, but its interval (the step the run
        // did not complete) is not integrated: every integral is over [0, t_end]. A breach at
        // point k: only its errors are looked at.
        let (inputs, integrated) = if at_stage { (k + 1, k) } else { (k, k) };
        let mut want = recompute(&c.setup, &rows, k + 1, inputs, integrated, false);
        for j in 0..3 {
            if want.first_violation[j].is_none() && out.channels[j].first_violation_s.is_some() {
                // The breached channel at an inner stage: its first violation is the breach.
                want.first_violation[j] = out.event_time_s;
            }
        }
        assert!(want.first_violation.iter().any(|v| v.is_some()), "{name}");
        assert_matches(name, &out, &want);
    }
    // Divergence at point k: that point is not observed at all; the event is at it.
    for name in [
        "speed (closed loop)",
        "speed (open loop)",
        "rate",
        "position",
        "pitch",
    ] {
        let c = cases::all().into_iter().find(|c| c.name == name).unwrap();
        let (out, rows) = every_step(&c.setup, &c.inst);
        assert_eq!(out.status, Status::Diverged, "{name}");
        let k = out.steps as usize;
        assert_eq!(out.event_time_s, Some(rows[k].t), "{name}");
        let limit = c.setup.limits;
        let past = |r: &TraceRow| {
            let s = &r.state;
            s[..3].iter().any(|x| x.abs() > limit.max_abs_position_m)
                || s[3].abs() > limit.max_abs_pitch_rad
                || s[state::NU..state::NU + 3]
                    .iter()
                    .any(|x| x.abs() > limit.max_speed_mps)
                || s[state::NU + 3..state::NU + 5]
                    .iter()
                    .any(|x| x.abs() > limit.max_rate_radps)
        };
        assert_eq!(
            rows.iter().position(past),
            Some(k),
            "{name}: the first row past a limit"
        );
        let want = recompute(&c.setup, &rows, k, k, k, false);
        assert_matches(name, &out, &want);
    }
}

/// Runs that end at t = 0 integrate nothing: no integral, the RMS of an input is its peak (0,
/// the inputs there being unused), and the fraction of the time beyond the limits is 0 (of no
/// step interval), never 0/0.
#[test]
fn runs_that_end_at_t0_integrate_nothing() {
    for name in ["infeasible", "non-finite start", "non-finite inputs"] {
        let c = cases::all().into_iter().find(|c| c.name == name).unwrap();
        let (out, rows) = every_step(&c.setup, &c.inst);
        assert_eq!((out.steps, out.t_end_s), (0, 0.0), "{name}");
        // The errors of the start count for the infeasible run only (the others stop before).
        let observed = usize::from(c.status == Status::InfeasibleAtT0);
        let want = recompute(&c.setup, &rows, observed, 0, 0, false);
        assert_matches(name, &out, &want);
        for i in &out.inputs {
            assert_eq!((i.peak_abs, i.rms, i.sat_frac), (0.0, 0.0, 0.0), "{name}");
        }
    }
}

/// The robustness margin is `1 - peak |z|/beta` per channel, and the run's the smallest of the
/// three.
#[test]
fn margins_are_one_minus_the_peak_ratios() {
    let c = cases::all()
        .into_iter()
        .find(|c| c.name == "bound violated")
        .unwrap();
    let (out, _) = simulate(&c.setup, &c.inst, None);
    let m: Vec<f64> = out.channels.iter().map(|c| 1.0 - c.peak_ratio).collect();
    for (c, m) in out.channels.iter().zip(&m) {
        assert_eq!(c.margin(), *m);
    }
    assert!(m[0] < 0.0 && m[0] < m[1] && m[0] < m[2], "{m:?}");
    assert_eq!(out.margin(), m[0]);
    let (ok, _) = simulate(
        &cases::with_horizon(paper_setup("tblf"), 5.0),
        &paper_instance(),
        None,
    );
    let smallest = ok
        .channels
        .iter()
        .map(|c| 1.0 - c.peak_ratio)
        .fold(f64::INFINITY, f64::min);
    assert!(smallest > 0.0 && smallest < 1.0);
    assert_eq!(ok.margin(), smallest);
}

/// The settling band is closed: `|z| = band` is inside. With the band set to the run's own
/// `|rho_e|` at the horizon (rho_e still falling there), the last step point outside is the one
/// before the horizon, so the run settles at the horizon itself rather than not at all.
#[test]
fn an_error_exactly_on_the_settling_band_is_inside_it() {
    let mut setup = cases::with_horizon(paper_setup("tblf"), 15.0);
    let (_, rows) = every_step(&setup, &paper_instance());
    let n = setup.steps as usize;
    let (before, last) = (rows[n - 1].errors[0].abs(), rows[n].errors[0].abs());
    assert!(before > last, "rho_e is not falling at the horizon");
    setup.funnels.channels[0].settle_band = last;
    let out = completed_run(
        "band at the last error",
        &setup,
        &paper_instance(),
        Status::Ok,
    );
    assert_eq!(out.channels[0].settling_time_s, Some(n as f64 * setup.dt));
}
