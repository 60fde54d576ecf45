//! The loop at sea (issue 11): actuators, the sampled controller, sensors and the current, each
//! against an outside truth (a closed form, a physical invariance, the ideal loop) rather than
//! against itself.

use auvmc::backend::cpu::{CpuBackend, Precision};
use auvmc::backend::{Backend, TraceRequest};
use auvmc::control::Law;
use auvmc::model::{Attitude, Disturbance, Sine};
use auvmc::scenario::{paper_instance, paper_setup};
use auvmc::sea::Schedule;
use auvmc::sim::{
    law_at, simulate, state, BreachSource, Instance, Outcome, Setup, Status, TimeTerms, TraceRow,
};
use auvmc::study::{parse_study, ErrorKind, Study};

fn parse(text: &str) -> Study {
    parse_study(text, "t.toml").unwrap_or_else(|e| panic!("should parse:\n{e}\n---\n{text}"))
}

fn quick_text() -> String {
    std::fs::read_to_string("studies/quick.toml").unwrap()
}

/// The outcomes of every (sample, controller) of `study` on the CPU f64 path, packs included.
fn outcomes(study: &Study) -> Vec<Vec<Outcome>> {
    let sampler = study.sampler();
    let instances: Vec<Instance<f64>> = (0..study.samples)
        .map(|i| sampler.draw(study, i).instance)
        .collect();
    let cpu = CpuBackend::new(Precision::F64);
    (0..study.controllers.len())
        .map(|c| cpu.run(&study.setup(c), &instances, &[]).unwrap().outcomes)
        .collect()
}

fn trace(setup: &Setup<f64>, inst: &Instance<f64>) -> (Outcome, Vec<TraceRow>) {
    let (o, rows) = simulate(setup, inst, Some(1));
    (o, rows.unwrap())
}

/// Limits at +-1e12 and zero lags on the continuous controller, with no sensors and no current,
/// change nothing: every outcome of every sample is bit for bit the ideal loop's.
#[test]
fn huge_limits_and_zero_lags_give_the_ideal_loop_exactly() {
    let ideal = parse(&quick_text());
    let mut text = quick_text();
    for input in ["tau_u", "tau_q", "tau_r"] {
        text.push_str(&format!(
            "\n[actuators.{input}]\nmin = -1e12\nmax = 1e12\nlag_s = 0.0\n"
        ));
    }
    let sea = parse(&text);
    assert!(sea.setup(0).sea.actuators && !sea.setup(0).sea.sampled());
    let (a, b) = (outcomes(&ideal), outcomes(&sea));
    let mut statuses = std::collections::BTreeSet::new();
    for (c, (oa, ob)) in a.iter().zip(&b).enumerate() {
        for (i, (x, y)) in oa.iter().zip(ob).enumerate() {
            assert_eq!(
                format!("{x:?}"),
                format!("{y:?}"),
                "controller {c}, sample {i}"
            );
            statuses.insert(x.status.name());
        }
    }
    assert!(
        statuses.len() >= 3,
        "the comparison covers several ends: {statuses:?}"
    );
}

/// A study with a sampled loop: the paper's scenario over `horizon` s with the given extra text.
fn sea_study(extra: &str, horizon: f64) -> Study {
    let text = quick_text().replace("horizon_s = 20.0", &format!("horizon_s = {horizon}"));
    assert!(text.contains(&format!("horizon_s = {horizon}")));
    parse(&format!("{text}\n{extra}"))
}

/// The delivered input stays inside its limits at every step point and moves by at most its
/// rate limit per sample (a first-order lag after a rate limiter cannot be faster than it), while
/// the controller asks for far more.
#[test]
fn delivered_inputs_respect_limits_and_rate_limits() {
    let study = sea_study(
        "[control]\nrate_hz = 20.0\ndelay_samples = 1\n\
         [actuators.tau_u]\nmin = -50.0\nmax = 100.0\nrate_per_s = 400.0\nlag_s = 0.5\n\
         [actuators.tau_q]\nmin = -20.0\nmax = 15.0\nlag_s = 0.1\n\
         [actuators.tau_r]\nmin = -20.0\nmax = 20.0\nrate_per_s = 100.0\n",
        8.0,
    );
    let sampler = study.sampler();
    let lim = [(-50.0, 100.0), (-20.0, 15.0), (-20.0, 20.0)];
    let rate = [400.0, f64::INFINITY, 100.0];
    let ts = 0.05;
    let mut beyond = [false; 3];
    for c in 0..study.controllers.len() {
        let setup = study.setup(c);
        for s in 0..4 {
            let inst = sampler.draw(&study, s).instance;
            let (o, mut rows) = trace(&setup, &inst);
            assert!(rows.len() > 10, "controller {c} sample {s}: {:?}", o.status);
            // The stop row of a breach at a step point has no input (`sim::finish_trace`).
            if o.status == Status::BarrierBreached && o.event_time_s == Some(o.t_end_s) {
                assert!(rows.pop().unwrap().tau.iter().all(|t| t.is_nan()));
            }
            for r in &rows {
                for j in 0..3 {
                    assert!(
                        r.tau[j] >= lim[j].0 && r.tau[j] <= lim[j].1,
                        "t {}: tau[{j}] = {} outside {:?}",
                        r.t,
                        r.tau[j],
                        lim[j]
                    );
                    beyond[j] |= r.tau_cmd[j] < lim[j].0 || r.tau_cmd[j] > lim[j].1;
                }
            }
            // Rows every step: compare the delivered input one sample (5 steps) apart.
            for w in rows.windows(6) {
                for j in [0, 2] {
                    let d = (w[5].tau[j] - w[0].tau[j]).abs();
                    assert!(
                        d <= rate[j] * ts * (1.0 + 1e-9) + 1e-9,
                        "t {}: tau[{j}] moved {d}",
                        w[0].t
                    );
                }
            }
            for (input, (lo, hi)) in o.inputs.iter().zip(lim) {
                assert!(input.peak_abs <= lo.abs().max(hi));
                assert!(input.peak_cmd >= input.peak_abs - 1e-9 || input.sat_frac == 0.0);
                assert!((0.0..=1.0).contains(&input.sat_frac));
            }
        }
    }
    assert_eq!(
        beyond, [true; 3],
        "the commands must exceed every limit for this test to mean anything"
    );
}

/// The open-loop command through the lag: the delivered input is the closed form
/// `tau (1 - exp(-(t - d Ts)/T))` from the delay `d Ts` on (0 before), at any plant step; an
/// input without a lag is its clipped command from the delay on.
#[test]
fn lag_step_response_in_the_loop_is_the_closed_form() {
    for (dt, delay) in [(0.01, 0u32), (0.01, 2), (0.002, 1)] {
        let text = quick_text()
            .replace("horizon_s = 20.0", "horizon_s = 3.0")
            .replace("dt_s = 0.01", &format!("dt_s = {dt}"));
        let study = parse(&format!(
            "{text}\n[control]\nrate_hz = 20.0\ndelay_samples = {delay}\n\
             [actuators.tau_u]\nmin = -50.0\nmax = 100.0\nlag_s = 0.5\n\
             [actuators.tau_q]\nmin = -0.5\nmax = 0.5\n\
             [actuators.tau_r]\nmin = -5.0\nmax = 5.0\nlag_s = 0.25\n"
        ));
        let mut setup = study.setup(0);
        setup.controller.law = Law::OpenLoop {
            tau: [80.0, 2.0, -9.0],
        };
        let mut inst = study.nominal_instance();
        inst.eta0[3] = 0.0; // level, so the open-loop run stays far from every limit
        let (_, rows) = trace(&setup, &inst);
        let t0 = delay as f64 * 0.05;
        assert!(rows.len() as f64 >= 3.0 / dt);
        for r in &rows {
            // tau_q has no lag: the clipped command from the delay on, at once.
            let (u, q, rr) = if r.t + 1e-9 < t0 {
                (0.0, 0.0, 0.0)
            } else {
                (
                    80.0 * (1.0 - (-(r.t - t0) / 0.5).exp()),
                    0.5,
                    -5.0 * (1.0 - (-(r.t - t0) / 0.25).exp()),
                )
            };
            assert_eq!(r.tau[1], q, "dt {dt} delay {delay} t {}", r.t);
            assert!(
                (r.tau[0] - u).abs() < 1e-9,
                "dt {dt} delay {delay} t {}: {} vs {u}",
                r.t,
                r.tau[0]
            );
            assert!(
                (r.tau[2] - rr).abs() < 1e-9,
                "dt {dt} delay {delay} t {}: {} vs {rr}",
                r.t,
                r.tau[2]
            );
            assert_eq!(r.tau_cmd, [80.0, 2.0, -9.0]);
        }
    }
}

/// With the velocities relative to the water, a current adds `v_c t` to the position and changes
/// nothing else: the run in a constant current is the still-water run shifted by the drift, for
/// a vehicle that moves on its own (open-loop inputs, a start velocity, damping and restoring).
#[test]
fn a_constant_current_carries_the_vehicle_with_the_water() {
    let text = quick_text().replace("horizon_s = 20.0", "horizon_s = 5.0");
    let still = parse(&text);
    let (vx, vy, vz) = (0.3 * 0.5f64.cos(), 0.3 * 0.5f64.sin(), 0.05);
    let moving = parse(&format!(
        "{text}\n[current]\nspeed_mps = 0.3\ndirection_rad = 0.5\nvertical_mps = 0.05\n"
    ));
    for study in [&still, &moving] {
        assert_eq!(study.setup(0).sea.current, std::ptr::eq(study, &moving));
    }
    let mut inst = still.nominal_instance();
    inst.nu0 = [0.4, 0.1, -0.05, 0.02, 0.1];
    let run = |s: &Study| {
        let mut setup = s.setup(0);
        setup.controller.law = Law::OpenLoop {
            tau: [20.0, 1.0, -2.0],
        };
        let mut i = inst;
        i.sea = s.nominal_instance().sea;
        trace(&setup, &i).1
    };
    let (a, b) = (run(&still), run(&moving));
    assert_eq!(a.len(), b.len());
    for (ra, rb) in a.iter().zip(&b) {
        let drift = [vx * ra.t, vy * ra.t, vz * ra.t];
        for (k, drift_k) in drift.iter().enumerate() {
            assert!(
                (rb.state[k] - ra.state[k] - drift_k).abs() < 1e-9,
                "t {} axis {k}",
                ra.t
            );
        }
        for k in 3..10 {
            assert!(
                (rb.state[k] - ra.state[k]).abs() < 1e-12,
                "t {} state {k}",
                ra.t
            );
        }
        assert!((rb.current[0] - vx).abs() < 1e-15 && rb.current[2] == vz);
    }
    // And a vehicle at rest relative to the water drifts with it exactly.
    let mut setup = moving.setup(0);
    setup.controller.law = Law::OpenLoop { tau: [0.0; 3] };
    let mut i = moving.nominal_instance();
    (i.nu0, i.eta0[3], i.disturbance) = ([0.0; 5], 0.0, Disturbance::none());
    let (_, rows) = trace(&setup, &i);
    let last = rows.last().unwrap();
    assert!((last.state[0] - (i.eta0[0] + vx * last.t)).abs() < 1e-9);
    assert!((last.state[2] - (i.eta0[2] + vz * last.t)).abs() < 1e-9);
}

/// A sample of a study with noisy sensors and a varying current reproduces alone: its outcome
/// and trace do not depend on which other samples ran beside it.
#[test]
fn a_sample_with_noise_reproduces_alone() {
    let study = sea_study(
        "[control]\nrate_hz = 20.0\n\
         [sensors.heading]\nrate_hz = 50.0\nsigma_rad = 0.01\nbias_sigma_rad = 0.02\nbias_tau_s = 30.0\n\
         [sensors.velocity]\nrate_hz = 5.0\nsigma_mps = 0.01\nscale_sigma = 0.003\n\
         [current]\nspeed_mps = 0.2\nspeed_gm_sigma_mps = 0.05\ndirection_gm_sigma_rad = 0.2\n\
         [uncertainty.current]\ndirection_rad = { dist = \"uniform\", low = -3.0, high = 3.0 }\n",
        4.0,
    );
    let sampler = study.sampler();
    let instances: Vec<_> = (0..study.samples)
        .map(|i| sampler.draw(&study, i).instance)
        .collect();
    let cpu = CpuBackend::new(Precision::F64);
    let setup = study.setup(1);
    let all = cpu
        .run(
            &setup,
            &instances,
            &[TraceRequest {
                index: 5,
                every_steps: 10,
            }],
        )
        .unwrap();
    let alone = cpu
        .run(
            &setup,
            &instances[5..6],
            &[TraceRequest {
                index: 0,
                every_steps: 10,
            }],
        )
        .unwrap();
    assert_eq!(
        format!("{:?}", all.outcomes[5]),
        format!("{:?}", alone.outcomes[0])
    );
    // Debug text compares NaN fields too (a run that diverges has NaN inputs at its stop).
    assert_eq!(
        format!("{:?}", all.traces[0].1),
        format!("{:?}", alone.traces[0].1)
    );
    // The noise is there: measured and true errors differ, and two samples differ.
    let rows = &alone.traces[0].1;
    assert!(rows.iter().any(|r| r.errors_measured[2] != r.errors[2]));
    assert_ne!(
        format!("{:?}", all.outcomes[5]),
        format!("{:?}", all.outcomes[6])
    );
}

/// A 100 Hz controller (one sample per plant step) with ideal actuators and sensors is the
/// continuous controller to within the sampling: the nominal runs end the same way at nearly the
/// same time (docs/errata.md: every controller meets the pitch pole on the 60 s nominal run).
#[test]
fn a_fast_sampled_controller_approaches_the_continuous_one() {
    let cont = sea_study("", 30.0);
    let fast = sea_study("[control]\nrate_hz = 100.0\n", 30.0);
    for c in 0..cont.controllers.len() {
        let (a, _) = simulate(&cont.setup(c), &cont.nominal_instance(), None);
        let (b, _) = simulate(&fast.setup(c), &fast.nominal_instance(), None);
        assert_eq!(a.status, b.status, "{}", cont.controllers[c].name);
        assert!(
            (a.t_end_s - b.t_end_s).abs() < 0.5,
            "{}: {} vs {}",
            cont.controllers[c].name,
            a.t_end_s,
            b.t_end_s
        );
        for j in 0..3 {
            let (x, y) = (a.channels[j].peak_ratio, b.channels[j].peak_ratio);
            assert!(
                (x - y).abs() < 0.1 * x.max(y),
                "{} channel {j}: {x} vs {y}",
                cont.controllers[c].name
            );
        }
    }
}

/// Where a funnel is left: a controller whose measured heading is far off breaches its barrier
/// on what it measures (the run stops, `measured`); one without a barrier leaves the funnel in
/// the true errors (`true`).
#[test]
fn breach_source_says_who_saw_the_funnel_left() {
    let study = sea_study(
        "[control]\nrate_hz = 20.0\n[sensors.heading]\nrate_hz = 20.0\nsigma_rad = 0.3\n",
        5.0,
    );
    let sampler = study.sampler();
    let mut seen = std::collections::BTreeMap::new();
    for c in 0..study.controllers.len() {
        let setup = study.setup(c);
        let barrier = setup.controller.has_barrier();
        for s in 0..study.samples {
            let (o, _) = simulate(&setup, &sampler.draw(&study, s).instance, None);
            let source = o.breach_source;
            match o.status {
                Status::BarrierBreached => assert_eq!(source, Some(BreachSource::Measured)),
                Status::BoundViolated => assert_eq!(source, Some(BreachSource::True)),
                Status::Ok => assert_eq!(source, None),
                _ => {}
            }
            if !barrier {
                assert_ne!(o.status, Status::BarrierBreached);
            }
            *seen
                .entry((o.status.name(), source.map(|b| b.name())))
                .or_insert(0) += 1;
        }
    }
    assert!(
        seen.contains_key(&("barrier_breached", Some("measured"))),
        "{seen:?}"
    );
    assert!(
        seen.contains_key(&("bound_violated", Some("true"))),
        "{seen:?}"
    );
}

/// The stand-off: the funnel bounds `rho_e - rho_d`, which the trace shows next to the geometry.
#[test]
fn the_stand_off_shifts_the_rho_error() {
    let text = quick_text().replace("horizon_s = 20.0", "horizon_s = 2.0");
    let text = text.replacen(
        "preset = \"tblf\"",
        "preset = \"tblf\"\nrho_standoff_m = 2.0",
        1,
    );
    let study = parse(&text);
    assert_eq!(study.controllers[0].controller.rho_standoff_m, 2.0);
    let (o, rows) = trace(&study.setup(0), &study.nominal_instance());
    // The smallest rho_e is of the geometry, not of the shifted error.
    let dist = |r: &TraceRow| -> f64 {
        (0..3)
            .map(|k| (r.state[k] - r.reference[k]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let min_d = rows.iter().map(dist).fold(f64::INFINITY, f64::min);
    assert!(
        (o.min_rho_e_m - min_d).abs() < 1e-9,
        "{} vs {min_d}",
        o.min_rho_e_m
    );
    for r in &rows {
        let d: f64 = (0..3)
            .map(|k| (r.state[k] - r.reference[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(
            (r.errors[0] - (d - 2.0)).abs() < 1e-9,
            "t {}: {} vs {}",
            r.t,
            r.errors[0],
            d - 2.0
        );
    }
}

#[track_caller]
fn assert_bad(extra: &str, kind: ErrorKind, needle: &str) {
    // An `[uncertainty]` part goes into the study's own table; the rest is appended.
    let (tail, entry) = match extra.split_once("[uncertainty]\n") {
        Some((before, entry)) => (before, Some(entry)),
        None => (extra, None),
    };
    let mut text = quick_text();
    if let Some(entry) = entry {
        text = text.replacen("[uncertainty]\n", &format!("[uncertainty]\n{entry}"), 1);
    }
    let text = format!("{text}\n{tail}");
    let line = if entry.is_some() {
        text.lines().position(|l| l == "[uncertainty]").unwrap() + 1
    } else {
        text.lines().count() - tail.lines().count() + 1
    };
    match parse_study(&text, "bad.toml") {
        Ok(_) => panic!("should be rejected:\n{extra}"),
        Err(e) => {
            let shown = e.to_string();
            assert_eq!(e.kind(), kind, "{shown}");
            let l = e.line().expect("a line");
            assert!(l >= line, "line {l} before the table at {line}: {shown}");
            assert!(shown.starts_with(&format!("bad.toml:{l}:")), "{shown}");
            assert!(shown.contains(needle), "`{needle}` not in\n{shown}");
        }
    }
}

#[test]
fn bad_loop_at_sea_input_is_located_and_explained() {
    use ErrorKind::*;
    assert_bad(
        "[control]\nrate_hz = 20.0\n[actuators.tau_u]\nlag_s = -0.1\n",
        Invalid,
        "lag_s` = -0.1 is outside [0, inf]",
    );
    assert_bad(
        "[actuators.tau_q]\nmin = 5.0\n",
        Invalid,
        "actuators.tau_q.min` = 5 is outside [-inf, 0]",
    );
    assert_bad(
        "[actuators.tau_r]\nmax = -1.0\n",
        Invalid,
        "outside [0, inf]",
    );
    assert_bad(
        "[control]\nrate_hz = 30.0\n",
        Invalid,
        "not a whole number of plant steps",
    );
    assert_bad(
        "[actuators.tau_u]\nlag_s = 0.5\n",
        Invalid,
        "needs a sampled controller",
    );
    assert_bad(
        "[control]\ndelay_samples = 1\n",
        Invalid,
        "needs a sampled controller",
    );
    assert_bad(
        "[control]\nrate_hz = 20.0\ndelay_samples = 9\n",
        Invalid,
        "outside 0 ..= 4",
    );
    assert_bad(
        "[sensors.depth]\nrate_hz = 10.0\n",
        Invalid,
        "needs a sampled controller",
    );
    assert_bad(
        "[control]\nrate_hz = 20.0\n[sensors.depth]\nsigma_m = 0.1\n",
        Invalid,
        "no rate_hz",
    );
    assert_bad(
        "[control]\nrate_hz = 20.0\n[sensors.pitch]\nrate_hz = 300.0\n",
        Invalid,
        "whole number of plant steps",
    );
    assert_bad(
        "[actuators.tau_u]\nmaxx = 3.0\n",
        UnknownKey,
        "did you mean `actuators.tau_u.max`",
    );
    assert_bad(
        "[sensors.heading]\nsigma_deg = 3.0\n",
        UnknownKey,
        "sensors.heading.sigma_rad",
    );
    assert_bad(
        "[current]\nspeed_mps = \"fast\"\n",
        WrongType,
        "must be a number",
    );
    assert_bad(
        "[actuators.tau_q]\nmin = -5.0\nfin_speed_mps = 1.0\n",
        Invalid,
        "not both set",
    );
    assert_bad(
        "[uncertainty]\n\"control.rate_hz\" = { dist = \"uniform\", low = 10, high = 20 }\n",
        UnknownName,
        "cannot be uncertain",
    );
    assert_bad(
        "[uncertainty]\n\"current.speed_mps\" = { dist = \"uniform\", low = 0, high = 1 }\n",
        Invalid,
        "no [current]",
    );
    assert_bad("[actuators.tau_u]\nmax = 100.0\n[uncertainty]\n\"actuators.tau_u.max\" = { dist = \"uniform\", low = -10, high = 100 }\n", Invalid, "outside [0, inf]");
    assert_bad(
        "[[controller]]\npreset = \"tblf\"\nname = \"so\"\nrho_standoff_m = -1.0\n",
        Invalid,
        "rho_standoff_m",
    );
}

/// The shipped study parses, its resolved form parses back to the same study, and its schedule
/// is what its comments say.
#[test]
fn sea_study_resolves_and_round_trips() {
    let s = auvmc::study::load_study(std::path::Path::new("studies/sea.toml")).unwrap();
    let sched = s.setup(0).sea;
    assert_eq!(sched.sample_steps, 5);
    assert_eq!(sched.delay_samples, 1);
    assert_eq!(sched.sensor_steps, [10, 10, 2, 2, 20, 2]);
    assert!(sched.actuators && sched.current);
    let back = parse_study(&s.resolved_toml(), "sea.resolved.toml").unwrap();
    assert_eq!(back.sea, s.sea);
    assert_eq!(back.quantities, s.quantities);
}

/// studies/README.md documents every per-sample key of the loop at sea with the default and range
/// of the one field list (`sea_fields!`), so the reference cannot drift from the code.
#[test]
fn every_sea_key_is_documented_with_its_default_and_range() {
    let readme = std::fs::read_to_string("studies/README.md").unwrap();
    let num = |x: f64| match x {
        f64::INFINITY => "inf".to_string(),
        f64::NEG_INFINITY => "-inf".to_string(),
        x if x == x.trunc() => format!("{x:.1}"),
        x => format!("{x}"),
    };
    for f in auvmc::sea::SEA_FIELDS {
        if let Some(other) = f
            .key
            .strip_prefix("actuators.tau_q.")
            .or_else(|| f.key.strip_prefix("actuators.tau_r."))
        {
            // The moments share tau_u's rows (their units are N m); same default and range.
            let u = auvmc::sea::SEA_FIELDS
                [auvmc::sea::sea_field(&format!("actuators.tau_u.{other}")).unwrap()];
            assert_eq!(
                (u.default, u.low, u.high, u.open_low),
                (f.default, f.low, f.high, f.open_low),
                "{}",
                f.key
            );
            continue;
        }
        let short = if let Some(r) = f.key.strip_prefix("actuators.") {
            r.split_once('.').unwrap().1.to_string()
        } else {
            f.key.split_once('.').unwrap().1.to_string()
        };
        let open = if f.open_low { "(" } else { "[" };
        let row = format!(
            "| `{short}` | `{}` | {} | {open}{}, {}] |",
            num(f.default),
            f.unit,
            num(f.low),
            num(f.high)
        );
        assert!(
            readme.contains(&row),
            "studies/README.md lacks the row\n{row}"
        );
    }
}

/// The report of an at-sea run says what the loop is, and its saturation table holds the means
/// of the saved `sat_frac_*` columns; the ideal loop's report says that its verdicts are about
/// the ideal loop.
#[test]
fn the_report_shows_the_loop_at_sea_from_the_saved_data() {
    let study = sea_study(
        "[control]\nrate_hz = 20.0\ndelay_samples = 1\n\
         [actuators.tau_u]\nmin = -50.0\nmax = 100.0\nlag_s = 0.5\n\
         [actuators.tau_q]\nmin = -20.0\nmax = 20.0\n\
         [actuators.tau_r]\nmin = -20.0\nmax = 20.0\n\
         [sensors.heading]\nrate_hz = 50.0\nsigma_rad = 0.01\n",
        3.0,
    );
    let dir = super::run::temp_dir("sea-report");
    super::common::run_cpu_f64(&study, &dir);
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(
        html.contains("This study runs the loop at sea: a 20 Hz controller with 1 sample of delay")
    );
    let data = auvmc::output::read::load(&dir).unwrap();
    for c in &data.controllers {
        let runs: Vec<_> = data.rows.iter().filter(|r| &r.controller == c).collect();
        let m = runs
            .iter()
            .map(|r| r.outcome.inputs[0].sat_frac)
            .sum::<f64>()
            / runs.len() as f64;
        let cell = format!("<td>{}</td><td class=\"num\">{:.1} %</td>", c, 100.0 * m);
        assert!(
            html.contains(&cell),
            "{c}: no `{cell}` in the saturation table"
        );
        assert!(m > 0.0, "{c}: the test study must saturate");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The time beyond the limits is a fraction of `[0, t_end_s]`, the window the run integrated, so
/// at most 1 even for a run that breaches at an inner RK4 stage of its last step (the continuous
/// controller with saturation).
#[test]
fn time_beyond_the_limits_is_a_fraction_of_the_integrated_window() {
    let mut text = quick_text();
    for input in ["tau_u", "tau_q", "tau_r"] {
        text.push_str(&format!("\n[actuators.{input}]\nmin = -30.0\nmax = 30.0\n"));
    }
    let study = parse(&text);
    let dt = study.dt_s;
    let mut inner = 0;
    for outs in outcomes(&study) {
        for o in outs {
            for i in &o.inputs {
                assert!((0.0..=1.0).contains(&i.sat_frac), "{o:?}");
            }
            if let Some(t) = o.event_time_s {
                if ((t / dt) - (t / dt).round()).abs() > 1e-6 {
                    inner += 1;
                }
            }
        }
    }
    assert!(
        inner > 0,
        "some breach must happen at an inner RK4 stage for this test to mean anything"
    );
}

/// A controller that measures its start outside a funnel (a position fix metres off) breaches its
/// barrier at its first sample, as measured; it never ends as a non-finite state.
#[test]
fn a_measured_start_outside_the_funnel_is_a_measured_breach() {
    let study = sea_study(
        "[control]\nrate_hz = 20.0\n[sensors.position]\nrate_hz = 10.0\nsigma_m = 4.0\n",
        1.0,
    );
    let sampler = study.sampler();
    let mut at_start = 0;
    for c in 0..study.controllers.len() {
        let setup = study.setup(c);
        for s in 0..study.samples {
            let (o, _) = simulate(&setup, &sampler.draw(&study, s).instance, None);
            if o.event_time_s == Some(0.0) && setup.controller.has_barrier() {
                assert_eq!(o.status, Status::BarrierBreached, "sample {s}: {o:?}");
                assert_eq!(o.breach_source, Some(BreachSource::Measured));
                at_start += 1;
            }
            assert_ne!(
                o.diverge_cause,
                Some(auvmc::sim::DivergeCause::NonFinite),
                "sample {s}"
            );
        }
    }
    assert!(
        at_start > 0,
        "some measured start must be outside the funnel"
    );
}

/// The discrete controller of docs/model.md section 14, recomputed at every control sample of a
/// traced run (ideal sensors, no actuators, every plant step traced): at sample `s` the law is
/// evaluated on the state the trace holds there; its command reaches the plant at sample
/// `s + delay` and is held for the whole sample period (0 before the first arrives); the DSC
/// filter then advances exactly for its held input, `alpha_c <- alpha_m + (alpha_c - alpha_m)
/// exp(-Ts/kappa)`, and the adaptive estimates (the PID integrals for LOS + PID) by forward
/// Euler, `x <- x + Ts x_dot`, and stay constant until the next sample. Delays 0 and 1 or 2, for
/// a barrier pattern controller, one without a barrier and LOS + PID.
#[test]
fn the_sampled_controller_steps_its_states_and_delays_its_commands_as_documented() {
    let ns = 5u32;
    for name in ["tblf", "backstepping", "los_pid"] {
        // With a delay of two samples the tan barrier is breached within 1.2 s.
        let delays: &[u32] = if name == "tblf" { &[0, 1] } else { &[0, 2] };
        for &delay in delays {
            // A 100 Hz controller on a 500 Hz plant over 2 s (at 20 Hz the paper's gains make
            // the sampled loop diverge within a second).
            let mut setup = paper_setup(name);
            setup.dt = 0.002;
            setup.steps = 1000;
            setup.sea = Schedule {
                sample_steps: ns,
                delay_samples: delay,
                ..Schedule::default()
            };
            let inst = paper_instance();
            let (o, rows) = trace(&setup, &inst);
            let what = format!("{name}, delay {delay}");
            assert!(
                matches!(o.status, Status::Ok | Status::BoundViolated),
                "{what}: the whole horizon is checked, {:?}",
                o.status
            );
            assert_eq!(rows.len(), 1001, "{what}");
            let ts = f64::from(ns) * setup.dt;
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()));
            let mut commands: Vec<[f64; 3]> = Vec::new();
            for (k, r) in rows.iter().enumerate() {
                // The controller's states change only from a sample's step point to the next
                // (they are updated after it), the held input only at a sample.
                if k > 0 && k % ns as usize != 1 {
                    let prev = &rows[k - 1];
                    assert_eq!(r.state[state::ALPHA_C..], prev.state[state::ALPHA_C..]);
                }
                if k % ns as usize != 0 {
                    let prev = &rows[k - 1];
                    assert_eq!((r.tau, r.tau_cmd), (prev.tau, prev.tau_cmd), "{what}");
                    continue;
                }
                let x = auvmc::sim::State::<f64>::from_row_slice(&r.state);
                let (eta, nu) = (state::eta(&x), state::nu(&x));
                let tt = TimeTerms::at(&setup, &inst.disturbance, r.t);
                let law = law_at(
                    &setup,
                    &inst.sea,
                    &inst.law_draw,
                    &tt,
                    &Attitude::of(x[3], x[4]),
                    &eta,
                    &nu,
                    &x,
                );
                assert_eq!(r.tau_cmd, law.tau, "{what}: the command at t = {}", r.t);
                commands.push(law.tau);
                let s = commands.len() - 1;
                let due = if s >= delay as usize {
                    commands[s - delay as usize]
                } else {
                    [0.0; 3]
                };
                assert_eq!(r.tau, due, "{what}: the input delivered at t = {}", r.t);
                let Some(next) = rows.get(k + 1) else {
                    continue;
                };
                for j in 0..3 {
                    let (c, l, h) = (state::ALPHA_C + j, state::LAMBDA + j, state::H_HAT + j);
                    let alpha_c = match law.channels {
                        Some(ch) => {
                            let a = ch[j].alpha_m;
                            let decay = (-ts / setup.controller.effective_gains(j).kappa).exp();
                            a + (x[c] - a) * decay
                        }
                        None => x[c],
                    };
                    let lambda = x[l] + ts * law.dctrl[3 + j];
                    let h_hat = x[h] + ts * law.dctrl[6 + j];
                    for (i, want) in [(c, alpha_c), (l, lambda), (h, h_hat)] {
                        assert!(
                            close(next.state[i], want),
                            "{what}: {} after t = {}: {} vs {want}",
                            state::NAMES[i],
                            r.t,
                            next.state[i]
                        );
                    }
                }
            }
            // The states moved (the check is not of constants).
            let (first, last) = (&rows[0].state, &rows[1000].state);
            assert!(
                (state::LAMBDA..state::N).any(|i| first[i] != last[i]),
                "{what}: the estimates never moved"
            );
            if name != "los_pid" {
                assert!((0..3).all(|j| first[state::ALPHA_C + j] != last[state::ALPHA_C + j]));
            }
        }
    }
}

/// The inputs between the RK4 stages: an open-loop surge command `A` through a lag `T` starting
/// at the delay `d Ts`, with a surge disturbance `c sin(w t + phi)`, drives
/// `u' = -a u + b (1 - exp(-s/T)) + c sin(w t + phi)` (s = t - d Ts, `a = d11/m11`, `b = A/m11`;
/// the paper's vehicle, level, no other disturbance), whose solution from rest is the sum of
/// `(b/a) (1 - e^{-a s}) - b/(a - 1/T) (e^{-s/T} - e^{-a s})` and
/// `c/(a^2 + w^2) (a sin(w t + phi) - w cos(w t + phi) - (a sin phi - w cos phi) e^{-a t})`.
/// RK4 meets it to 1e-9 only if the plant sees the lag's and the disturbance's exact values at
/// the half and full stages of every step, not the step point's.
#[test]
fn a_lagged_surge_command_drives_the_closed_form_surge_speed() {
    let (amp, lag) = (80.0, 0.5);
    let (c_d, w, phi) = (0.5, 2.0, 0.3);
    for (dt, delay) in [(0.01, 0u32), (0.01, 2), (0.005, 1)] {
        let mut setup = paper_setup("open_loop");
        setup.controller.law = Law::OpenLoop {
            tau: [amp, 0.0, 0.0],
        };
        setup.dt = dt;
        setup.steps = (3.0 / dt).round() as u32;
        let ns = (0.05 / dt).round() as u32;
        setup.sea = Schedule {
            sample_steps: ns,
            delay_samples: delay,
            actuators: true,
            ..Schedule::default()
        };
        let mut inst = paper_instance();
        inst.disturbance = Disturbance::none();
        inst.disturbance.channels[0].sines[0] = Sine {
            amp: c_d,
            freq: w,
            phase: phi,
        };
        inst.eta0 = [10.0, 0.0, -10.0, 0.0, 0.3];
        inst.sea.u_lag_s = lag;
        let (_, rows) = trace(&setup, &inst);
        assert_eq!(rows.len() as u32, setup.steps + 1);
        let v = &inst.vehicle;
        let (a, b) = (v.d11 / v.m11, amp / v.m11);
        let t0 = f64::from(delay) * 0.05;
        let mut far = 0.0f64;
        for r in &rows {
            let s = (r.t - t0).max(0.0);
            let t = r.t;
            let u = b / a * (1.0 - (-a * s).exp())
                - b / (a - 1.0 / lag) * ((-s / lag).exp() - (-a * s).exp())
                + c_d / (a * a + w * w)
                    * (a * (w * t + phi).sin()
                        - w * (w * t + phi).cos()
                        - (a * phi.sin() - w * phi.cos()) * (-a * t).exp());
            assert!(
                (r.state[state::NU] - u).abs() < 1e-9,
                "dt {dt} delay {delay} t {}: u {} vs {u}",
                r.t,
                r.state[state::NU]
            );
            far = far.max(u);
            for i in (state::NU + 1)..(state::NU + 5) {
                assert!(r.state[i].abs() < 1e-12, "velocity {i} at t = {}", r.t);
            }
        }
        assert!(far > 0.5, "the surge speed grew: {far}");
    }
}

/// An open-loop controller has nothing to sample: the sampled loop (with a delay of zero and
/// actuators that neither clip nor lag) integrates the same plant as the continuous one, with the
/// sinusoidal and Gauss-Markov disturbances and a current that wanders, so the two runs agree at
/// every step point to rounding, and their disturbance and current columns bit for bit.
#[test]
fn an_open_loop_run_is_the_same_sampled_or_continuous() {
    let mut cont = paper_setup("open_loop");
    cont.controller.law = Law::OpenLoop {
        tau: [30.0, 0.4, -2.0],
    };
    cont.steps = 400;
    cont.seed = 9;
    cont.sea = Schedule {
        current: true,
        ..Schedule::default()
    };
    let mut inst = paper_instance();
    for (c, ch) in inst.disturbance.channels.iter_mut().enumerate() {
        ch.gm_sigma = 0.05 * (c + 1) as f64;
        ch.gm_tau = 3.0;
        ch.bias = 0.01 * c as f64;
    }
    inst.sea.current_speed_mps = 0.3;
    inst.sea.current_direction_rad = 1.0;
    inst.sea.current_speed_sigma_mps = 0.05;
    inst.sea.current_direction_sigma_rad = 0.2;
    let mut sampled = cont;
    sampled.sea.sample_steps = 5;
    sampled.sea.actuators = true; // the instance's limits are infinite and its lags zero
    let (oa, a) = trace(&cont, &inst);
    let (ob, b) = trace(&sampled, &inst);
    assert_eq!(a.len(), 401, "{oa:?}");
    assert_eq!(b.len(), a.len(), "{ob:?}");
    let mut moved = 0.0f64;
    for (ra, rb) in a.iter().zip(&b) {
        assert_eq!(ra.t, rb.t);
        assert_eq!((ra.disturbance, ra.current), (rb.disturbance, rb.current));
        assert_eq!((ra.tau, rb.tau), ([30.0, 0.4, -2.0], [30.0, 0.4, -2.0]));
        for i in 0..10 {
            let (x, y) = (ra.state[i], rb.state[i]);
            assert!(
                (x - y).abs() <= 1e-11 * (1.0 + x.abs()),
                "component {i} at t = {}: {x} vs {y}",
                ra.t
            );
            moved = moved.max((x - a[0].state[i]).abs());
        }
    }
    assert!(moved > 1.0, "the vehicle moved: {moved}");
    let gm_seen = a.iter().any(|r| r.disturbance[4] != a[0].disturbance[4]);
    assert!(gm_seen && a[0].current != a[400].current);
}

/// The paper's vehicle with saturation only (`tau_u` -50..100 N, `tau_q` +-20, `tau_r` -15..20
/// N m) under tblf, continuous controller: its barrier stops the run inside an RK4 step.
fn saturated_paper_run() -> (Setup<f64>, Instance<f64>) {
    let mut setup = paper_setup("tblf");
    setup.sea.actuators = true;
    setup.steps = 400;
    let mut inst = paper_instance();
    let s = &mut inst.sea;
    (s.u_min, s.u_max, s.q_min, s.q_max, s.r_min, s.r_max) =
        (-50.0, 100.0, -20.0, 20.0, -15.0, 20.0);
    (setup, inst)
}

/// A run that stops inside a step integrates over `[0, t_end_s]` (docs/model.md section 10.3):
/// its IAE, time outside, RMS and `sat_frac`, recomputed by hand from its trace (the step points
/// before `t_end_s`; the stop point's inputs enter only the peaks), are the reported ones.
#[test]
fn a_run_stopped_inside_a_step_integrates_over_its_own_time() {
    let (setup, inst) = saturated_paper_run();
    let (o, rows) = trace(&setup, &inst);
    assert_eq!(o.status, Status::BarrierBreached, "{o:?}");
    let n = o.steps as usize;
    let dt = setup.dt;
    assert_eq!(o.t_end_s, n as f64 * dt);
    assert!(
        o.event_time_s.unwrap() > o.t_end_s,
        "the breach must be inside the step from t_end for this test to mean anything: {o:?}"
    );
    assert_eq!(
        rows.len(),
        n + 1,
        "every step point, the stop point included"
    );
    let lim = [(-50.0, 100.0), (-20.0, 20.0), (-15.0, 20.0)];
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-300);
    let before = &rows[..n];
    let mut saturated = 0;
    for (j, &(lo, hi)) in lim.iter().enumerate() {
        let iae: f64 = before.iter().map(|r| r.errors[j].abs() * dt).sum();
        let outside = before
            .iter()
            .filter(|r| r.errors[j].abs() / r.beta[j] >= 1.0)
            .count();
        let c = &o.channels[j];
        assert!(close(c.iae, iae), "iae[{j}] {} vs {iae}", c.iae);
        assert_eq!(c.time_outside_s, outside as f64 * dt);
        let sq: f64 = before.iter().map(|r| r.tau[j] * r.tau[j] * dt).sum();
        let rms = (sq / o.t_end_s).sqrt();
        let beyond = before
            .iter()
            .filter(|r| r.tau_cmd[j] < lo || r.tau_cmd[j] > hi)
            .count();
        let peak = rows.iter().map(|r| r.tau[j].abs()).fold(0.0, f64::max);
        let i = &o.inputs[j];
        assert!(close(i.rms, rms), "rms[{j}] {} vs {rms}", i.rms);
        assert_eq!(i.sat_frac, beyond as f64 / n as f64, "sat_frac[{j}]");
        assert_eq!(i.peak_abs, peak, "peak[{j}]");
        saturated += beyond;
    }
    assert!(
        saturated > 0,
        "the limits must bind for sat_frac to be checked"
    );
}

/// `sat_frac_tau_*` of a sampled loop with a delay is the actuators' saturation: over each
/// sample period, the command the actuator received (the one computed `d` samples earlier; none
/// before the first arrives) against the limits it applied (at the surge speed of the sample it
/// arrived at). Recomputed from a trace of every step, tblf at 20 Hz with `d = 2` and fin-like
/// yaw limits; the controller's newest command against the limits of each step would give
/// another fraction.
#[test]
fn sat_frac_with_a_delay_is_the_command_received_against_the_limits_applied() {
    let study = sea_study(
        "[control]\nrate_hz = 20.0\ndelay_samples = 2\n\
         [actuators.tau_u]\nmin = -50.0\nmax = 100.0\n\
         [actuators.tau_q]\nmin = -20.0\nmax = 20.0\n\
         [actuators.tau_r]\nmin = -15.0\nmax = 20.0\nfin_speed_mps = 1.0\nfin_floor = 0.2\n",
        6.0,
    );
    let setup = study.setup(0);
    assert_eq!(study.controllers[0].name, "tblf");
    let (ns, d) = (
        setup.sea.sample_steps as usize,
        setup.sea.delay_samples as usize,
    );
    assert_eq!((ns, d), (5, 2));
    let sampler = study.sampler();
    let mut differ = 0;
    for s in 0..4 {
        let inst = sampler.draw(&study, s).instance;
        let (o, rows) = trace(&setup, &inst);
        let n = o.steps as usize;
        assert!(n > 2 * d * ns, "sample {s}: {o:?}");
        for j in 0..3 {
            let beyond = |cmd: f64, u: f64| {
                let (lo, hi) = auvmc::sea::actuator::limits(&inst.sea, j, u);
                cmd < lo || cmd > hi
            };
            let received = (0..n)
                .filter(|&k| {
                    let at = k / ns;
                    at >= d && beyond(rows[(at - d) * ns].tau_cmd[j], rows[at * ns].state[5])
                })
                .count();
            let newest = (0..n)
                .filter(|&k| beyond(rows[k].tau_cmd[j], rows[k].state[5]))
                .count();
            assert_eq!(
                o.inputs[j].sat_frac,
                received as f64 / n as f64,
                "sample {s} input {j}"
            );
            differ += usize::from(received != newest);
        }
    }
    assert!(
        differ > 0,
        "the delay must change the fraction for this test to mean anything"
    );
}

/// The stop row of a run its barrier stops at a step point holds no command and no input
/// (`sim::finish_trace`): past its barrier the law is undefined. In `traces.parquet` those six
/// columns are null there, and no column holds a NaN beside its numbers. A sampled controller
/// that measures its start outside the funnel (a position fix metres off), and the continuous one
/// at a collapsing funnel (`cases`: "tan breach at a step point").
#[test]
fn the_trace_at_a_measured_breach_holds_no_command() {
    use auvmc::output::traces::{traces_frame, SampleTrace};
    let study = sea_study(
        "[control]\nrate_hz = 20.0\n[sensors.position]\nrate_hz = 10.0\nsigma_m = 4.0\n",
        1.0,
    );
    let sampler = study.sampler();
    let setup = study.setup(0);
    let mut runs: Vec<(Setup<f64>, Instance<f64>)> = (0..study.samples)
        .map(|s| (setup, sampler.draw(&study, s).instance))
        .collect();
    let c = crate::cases::all()
        .into_iter()
        .find(|c| c.name == "tan breach at a step point")
        .unwrap();
    runs.push((c.setup, c.inst));
    let (mut sampled, mut continuous) = (0, 0);
    for (setup, inst) in &runs {
        let (o, rows) = trace(setup, inst);
        if o.status != Status::BarrierBreached || o.event_time_s != Some(o.t_end_s) {
            continue;
        }
        let (last, before) = rows.split_last().unwrap();
        assert_eq!(last.t, o.t_end_s);
        assert!(last.tau.iter().chain(&last.tau_cmd).all(|v| v.is_nan()));
        for r in before {
            assert!(r.tau.iter().chain(&r.tau_cmd).all(|v| v.is_finite()));
        }
        let df = traces_frame(&[SampleTrace {
            sample: inst.sample,
            controller: "c".into(),
            rows: rows.clone(),
            six_dof: false,
        }])
        .unwrap();
        for name in [
            "tau_u",
            "tau_q",
            "tau_r",
            "tau_u_cmd",
            "tau_q_cmd",
            "tau_r_cmd",
        ] {
            let col = df.column(name).unwrap().f64().unwrap().clone();
            assert_eq!(col.null_count(), 1, "{name}");
            assert!(col.get(rows.len() - 1).is_none(), "{name}: the stop row");
        }
        for col in df.columns() {
            if let Ok(v) = col.f64() {
                assert!(v.iter().flatten().all(|x| !x.is_nan()), "{}", col.name());
            }
        }
        if setup.sea.sampled() {
            sampled += 1;
        } else {
            continuous += 1;
        }
    }
    assert!(
        sampled > 0 && continuous == 1,
        "{sampled} sampled, {continuous} continuous"
    );
}

/// A fin delivers no more than its authority at the speed it moves at: the deflection is
/// rate-limited and lagged, the moment is the authority times it. A 50 Hz loop with yaw limits
/// +-20 N m, `rate_per_s = 10`, `fin_speed_mps = 1.5`, `fin_floor = 0.1`, under backstepping,
/// whose vehicle slows to astern: at every step point the delivered `tau_r` lies within the
/// limits at that point's surge speed, while those limits fall faster than a rate-limited moment
/// could follow (the case a rate limit on the moment itself fails).
#[test]
fn a_fin_delivers_no_more_than_its_authority_as_the_vehicle_slows() {
    let mut setup = paper_setup("backstepping");
    setup.sea.actuators = true;
    setup.sea.sample_steps = 2;
    setup.steps = 1000;
    let mut inst = paper_instance();
    let s = &mut inst.sea;
    (s.r_min, s.r_max, s.r_rate, s.r_fin_speed_mps, s.r_fin_floor) = (-20.0, 20.0, 10.0, 1.5, 0.1);
    let (o, rows) = trace(&setup, &inst);
    let ts = 2.0 * setup.dt;
    let mut fell = 0;
    let mut low = 0;
    // A rate limit on the moment itself: the command saturated at each sample's limits, then
    // moved at most 10 N m/s; where it leaves the limits in force, the old model would have too.
    let mut chain = 0.0f64;
    for (k, r) in rows.iter().enumerate() {
        let u = r.state[state::NU];
        let (lo, hi) = auvmc::sea::actuator::limits(&inst.sea, 2, u);
        if k % 2 == 0 {
            chain += (r.tau_cmd[2].clamp(lo, hi) - chain).clamp(-10.0 * ts, 10.0 * ts);
        }
        fell += usize::from(!(lo..=hi).contains(&chain));
        assert!(
            lo - 1e-12 <= r.tau[2] && r.tau[2] <= hi + 1e-12,
            "t {}: tau_r {} outside [{lo}, {hi}] at u = {u}",
            r.t,
            r.tau[2]
        );
        low += usize::from(hi < 5.0 && r.tau[2].abs() > 0.5 * hi);
    }
    eprintln!(
        "{:?} after {} steps; {fell} rows where a rate-limited moment would be outside the limits, {low} at low authority",
        o.status, o.steps
    );
    assert!(o.steps > 500, "{o:?}");
    assert!(
        fell > 0 && low > 0,
        "the limits must shrink fast under a working fin: {fell}, {low}"
    );
}
