//! Why runs fail (`auvmc::stats::failures`, `failures.parquet`, the report's "Why runs fail"
//! section): exact counts, shares and time quantiles on rows of a known composition, and on a
//! real tiny run the section's headline against the saved table.

use auvmc::sim::{BreachSource, ChannelOutcome, DivergeCause, InputOutcome, Outcome, Status};
use auvmc::stats::failures::{self, cause_rows_from_frame, failure_tables, Cause};
use auvmc::stats::SampleRow;
use std::path::Path;

/// An outcome with status `s`, event time `event`, and first violations `fv` per channel.
fn outcome(s: Status, event: Option<f64>, fv: [Option<f64>; 3]) -> Outcome {
    Outcome {
        status: s,
        event_time_s: event,
        t_end_s: event.unwrap_or(30.0),
        steps: 100,
        channels: std::array::from_fn(|ch| ChannelOutcome {
            settling_time_s: None,
            peak_ratio: if fv[ch].is_some() { 1.2 } else { 0.5 },
            first_violation_s: fv[ch],
            time_outside_s: 0.0,
            iae: 0.0,
        }),
        inputs: std::array::from_fn(|_| InputOutcome {
            peak_abs: 0.0,
            rms: 0.0,
            peak_cmd: 0.0,
            sat_frac: 0.0,
        }),
        min_rho_e_m: 1.0,
        diverge_cause: (s == Status::Diverged).then_some(DivergeCause::Pitch),
        breach_source: None,
        limit_ratio: [0.0; 4],
        peak_roll_rad: None,
    }
}

fn row(sample: u32, c: &str, x: f64, o: Outcome) -> SampleRow {
    SampleRow {
        sample,
        controller: c.into(),
        values: vec![x, sample as f64 * 0.5],
        outcome: o,
    }
}

/// Controller `a`: 10 runs: 4 diverge at the pitch limit at t = 1, 2, 3, 4 s (theta left first
/// in two of them), 2 breach the theta barrier at 5 and 6 s (measured), 1 runs on outside the psi
/// funnel from 7 s (rho from 8 s; true), 3 are ok. Quantity `x` is 1 in the pitch runs and 0
/// elsewhere. Controller `b`: 2 runs, both ok.
fn known_rows() -> Vec<SampleRow> {
    let mut rows = Vec::new();
    let mut s = 0;
    let mut push = |c: &str, x: f64, o: Outcome| {
        rows.push(row(s, c, x, o));
        s += 1;
    };
    for t in [3.0, 1.0, 4.0, 2.0] {
        let fv = if t < 2.5 {
            [None, Some(t - 0.5), None]
        } else {
            [None; 3]
        };
        push("a", 1.0, outcome(Status::Diverged, Some(t), fv));
    }
    for t in [6.0, 5.0] {
        let mut o = outcome(Status::BarrierBreached, Some(t), [None, Some(t), None]);
        o.breach_source = Some(BreachSource::Measured);
        push("a", 0.0, o);
    }
    let mut o = outcome(Status::BoundViolated, None, [Some(8.0), None, Some(7.0)]);
    o.breach_source = Some(BreachSource::True);
    push("a", 0.0, o);
    for _ in 0..3 {
        push("a", 0.0, outcome(Status::Ok, None, [None; 3]));
    }
    for _ in 0..2 {
        push("b", 0.0, outcome(Status::Ok, None, [None; 3]));
    }
    rows
}

#[test]
fn failures_of_a_known_composition_are_exact() {
    let rows = known_rows();
    let ctrl = vec!["a".to_string(), "b".to_string()];
    let q = vec!["x".to_string(), "y".to_string()];
    let (causes, shifts) = failures::failures(&rows, &ctrl, &q);
    let a: Vec<_> = causes.iter().filter(|r| r.controller == "a").collect();
    let names: Vec<&str> = a.iter().map(|r| r.cause.as_str()).collect();
    assert_eq!(
        names,
        ["diverged_pitch", "barrier_theta", "funnel_psi", "ok"]
    );
    let n: Vec<u32> = a.iter().map(|r| r.n).collect();
    assert_eq!(n, [4, 2, 1, 3]);
    assert!(a.iter().all(|r| r.runs == 10));
    let share: Vec<f64> = a.iter().map(|r| r.share_of_runs).collect();
    assert_eq!(share, [0.4, 0.2, 0.1, 0.3]);
    let sf: Vec<Option<f64>> = a.iter().map(|r| r.share_of_failures).collect();
    assert_eq!(
        sf,
        [Some(4.0 / 7.0), Some(2.0 / 7.0), Some(1.0 / 7.0), None]
    );
    // Pitch times 1, 2, 3, 4: linear quantiles at h = p * 3.
    let p = &a[0];
    assert_eq!(p.time_min_s, Some(1.0));
    assert_eq!(p.time_max_s, Some(4.0));
    let want = [1.15, 1.75, 2.5, 3.25, 3.85];
    for (got, w) in p.time_q_s.iter().zip(want) {
        assert!((got.unwrap() - w).abs() < 1e-12, "{got:?} vs {w}");
    }
    assert_eq!(p.n_first, [0, 2, 0]);
    assert_eq!(p.cause_kind, Some(Cause::Diverged(DivergeCause::Pitch)));
    // Barrier theta at 5 and 6: measured; funnel psi at 7 (psi before rho): true.
    assert_eq!(a[1].n_measured, 2);
    assert_eq!(a[1].time_q_s[2], Some(5.5));
    assert_eq!(a[1].n_first, [0, 2, 0]);
    assert_eq!((a[2].n_true, a[2].time_min_s), (1, Some(7.0)));
    assert_eq!(a[2].n_first, [0, 0, 1]);
    assert_eq!(a[3].time_q_s, [None; 5]);
    // b: one ok row.
    let b: Vec<_> = causes.iter().filter(|r| r.controller == "b").collect();
    assert_eq!(b.len(), 1);
    assert_eq!(
        (b[0].cause.as_str(), b[0].n, b[0].share_of_runs),
        ("ok", 2, 1.0)
    );
    // x separates the pitch runs from the passing runs completely: delta = +1, rank 1.
    let s = shifts
        .iter()
        .find(|r| r.controller == "a" && r.cause == "diverged_pitch" && r.quantity == "x")
        .unwrap();
    assert_eq!((s.delta, s.rank, s.n_fail, s.n_pass), (Some(1.0), 1, 4, 3));
    assert_eq!((s.median_fail, s.median_pass), (Some(1.0), Some(0.0)));
    // y = sample / 2: pitch runs are samples 0-3 (0..1.5), ok runs 7-9 (3.5..4.5): delta = -1.
    let y = shifts
        .iter()
        .find(|r| r.controller == "a" && r.cause == "diverged_pitch" && r.quantity == "y")
        .unwrap();
    assert_eq!(y.delta, Some(-1.0));
    // Medians of an even and an odd group: y over samples 0-3 is 0, 0.5, 1, 1.5 (0.75); over the
    // ok runs 7-9 it is 3.5, 4, 4.5 (4).
    assert_eq!((y.median_fail, y.median_pass), (Some(0.75), Some(4.0)));
    assert!(shifts.iter().any(|r| r.cause == failures::ANY));
    assert!(!shifts.iter().any(|r| r.controller == "b"));
    // The headline, and the table read back.
    assert_eq!(
        failures::headline(&causes, "a"),
        "40 % of a's runs (4 of 10) end at the pitch limit, between t = 1.15 and t = 3.85 s (5th to 95th percentile). Other failures: 2 end at the theta barrier, 1 leave the psi funnel first."
    );
    assert_eq!(
        failures::headline(&causes, "b"),
        "None of b's 2 runs left its funnel."
    );
    let (df, _) = failure_tables(&rows, &ctrl, &q).unwrap();
    assert_eq!(cause_rows_from_frame(&df).unwrap(), causes);
    // The status and channel columns follow each row's cause.
    let text = |name: &str| -> Vec<Option<String>> {
        let c = df.column(name).unwrap().str().unwrap().clone();
        c.iter().map(|v| v.map(str::to_string)).collect()
    };
    let some =
        |v: &[&str]| -> Vec<Option<String>> { v.iter().map(|s| Some(s.to_string())).collect() };
    assert_eq!(
        text("status"),
        some(&["diverged", "barrier_breached", "bound_violated", "ok", "ok"])
    );
    assert_eq!(
        text("channel"),
        [
            None,
            Some("theta".to_string()),
            Some("psi".to_string()),
            None,
            None
        ]
    );
}

/// An outcome of status `s` with no event time, no first violation, and peak ratios `peak`.
fn unrecorded(s: Status, peak: [f64; 3]) -> Outcome {
    let mut o = outcome(s, None, [None; 3]);
    for (ch, p) in peak.into_iter().enumerate() {
        o.channels[ch].peak_ratio = p;
    }
    o.diverge_cause = None;
    o
}

#[test]
fn causes_fall_back_to_the_largest_peak_and_the_compact_class_keeps_them() {
    // Without a recorded first violation, a breach or funnel cause is the channel of the largest
    // peak ratio (ties: the first channel), at the end of the run; a divergence without a cause
    // is a non-finite one.
    let t_end = 30.0;
    let cases = [
        (
            unrecorded(Status::BarrierBreached, [0.5, 0.9, 0.7]),
            Cause::Barrier(1),
        ),
        (
            unrecorded(Status::BarrierBreached, [0.9, 0.5, 0.9]),
            Cause::Barrier(0),
        ),
        (
            unrecorded(Status::BoundViolated, [0.1, 0.2, 0.3]),
            Cause::Funnel(2),
        ),
        (
            unrecorded(Status::BoundViolated, [0.1, 0.3, 0.3]),
            Cause::Funnel(1),
        ),
        (
            unrecorded(Status::Diverged, [0.0; 3]),
            Cause::Diverged(DivergeCause::NonFinite),
        ),
        (
            unrecorded(Status::InfeasibleAtT0, [2.0, 0.0, 0.0]),
            Cause::Infeasible,
        ),
    ];
    for (o, want) in &cases {
        assert_eq!(failures::cause_of(o), Some((*want, t_end)), "{o:?}");
    }
    assert_eq!(failures::cause_of(&unrecorded(Status::Ok, [0.1; 3])), None);
    // The 16-byte class of a run gives back its cause, time, breach source and first channel,
    // for every cause.
    let mut runs: Vec<Outcome> = cases.iter().map(|(o, _)| *o).collect();
    for (k, cause) in Cause::all().into_iter().enumerate() {
        let t = 1.0 + k as f64 * 0.25;
        let (status, ch) = match cause {
            Cause::Infeasible => (Status::InfeasibleAtT0, None),
            Cause::Diverged(_) => (Status::Diverged, None),
            Cause::Barrier(ch) => (Status::BarrierBreached, Some(ch)),
            Cause::Funnel(ch) => (Status::BoundViolated, Some(ch)),
        };
        let fv = std::array::from_fn(|c| (Some(c) == ch).then_some(t));
        let mut o = outcome(status, Some(t), fv);
        o.diverge_cause = match cause {
            Cause::Diverged(d) => Some(d),
            _ => None,
        };
        o.breach_source = [None, Some(BreachSource::Measured), Some(BreachSource::True)][k % 3];
        assert_eq!(failures::cause_of(&o), Some((cause, t)), "{cause:?}");
        runs.push(o);
    }
    runs.push(unrecorded(Status::Ok, [0.1; 3]));
    for o in &runs {
        let class = failures::RunClass::of(o);
        assert_eq!(class.cause(), failures::cause_of(o), "{o:?}");
        assert_eq!(class.failed(), o.status != Status::Ok);
        assert_eq!(class.breach_source(), o.breach_source);
        assert_eq!(class.first(), failures::first_channel(o));
    }
}

#[test]
fn failures_section_of_a_real_run_matches_its_table() {
    let study_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/quick.toml");
    let study = auvmc::study::load_study(&study_path).unwrap();
    let dir = std::env::temp_dir().join(format!("auvmc-failures-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    super::common::run_cpu_f64(&study, &dir);
    let df = auvmc::output::read_parquet(&dir.join("failures.parquet")).unwrap();
    assert!(dir.join("failure_shifts.parquet").exists());
    let rows = cause_rows_from_frame(&df).unwrap();
    // Counts per controller add up to its runs and match the samples table's statuses.
    let data = auvmc::output::load(&dir).unwrap();
    for c in &data.controllers {
        let mine: Vec<_> = rows.iter().filter(|r| &r.controller == c).collect();
        let total: u32 = mine.iter().map(|r| r.n).sum();
        assert_eq!(total, study.samples, "{c}");
        let ok = data
            .rows
            .iter()
            .filter(|r| &r.controller == c && r.outcome.status == Status::Ok)
            .count() as u32;
        assert_eq!(mine.iter().find(|r| r.cause == "ok").unwrap().n, ok, "{c}");
    }
    // The section's first line is the first controller's headline, with the table's numbers.
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let sec = html
        .split("<section id=\"failures\"")
        .nth(1)
        .expect("a failures section");
    let first = sec
        .split("<p class=\"headline\"><strong>")
        .nth(1)
        .and_then(|s| s.split("</strong>").next())
        .expect("a headline");
    let c0 = &data.controllers[0];
    let top = rows
        .iter()
        .find(|r| &r.controller == c0 && r.cause != "ok")
        .expect("quick.toml's tblf fails in some runs");
    let plain = first.replace("&#39;", "'").replace("&apos;", "'");
    assert!(
        plain.starts_with(&format!(
            "{} of {c0}'s runs ({} of {})",
            failures::fmt_pct(top.share_of_runs),
            top.n,
            top.runs
        )),
        "{plain}"
    );
    assert!(
        plain.contains(&format!(
            "t = {} and t = {} s",
            failures::fmt_t(top.time_q_s[0].unwrap()),
            failures::fmt_t(top.time_q_s[4].unwrap())
        )),
        "{plain}"
    );
    assert!(plain.contains(&top.cause_kind.unwrap().phrase()), "{plain}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_headline_gives_one_time_when_the_failures_share_it() {
    // c: 1 of 10 runs diverges at the pitch limit at 2.5 s; d: 2 of 40 breach the rho barrier,
    // both at 3 s, and 1 diverges at the speed limit.
    let mut rows = Vec::new();
    rows.push(row(
        0,
        "c",
        0.0,
        outcome(Status::Diverged, Some(2.5), [None; 3]),
    ));
    for s in 1..10 {
        rows.push(row(s, "c", 0.0, outcome(Status::Ok, None, [None; 3])));
    }
    for s in 0..2 {
        let o = outcome(Status::BarrierBreached, Some(3.0), [Some(3.0), None, None]);
        rows.push(row(s, "d", 0.0, o));
    }
    let mut o = outcome(Status::Diverged, Some(4.0), [None; 3]);
    o.diverge_cause = Some(DivergeCause::Speed);
    rows.push(row(2, "d", 0.0, o));
    for s in 3..40 {
        rows.push(row(s, "d", 0.0, outcome(Status::Ok, None, [None; 3])));
    }
    let ctrl = vec!["c".to_string(), "d".to_string()];
    let (causes, _) = failures::failures(&rows, &ctrl, &["x".to_string()]);
    assert_eq!(
        failures::headline(&causes, "c"),
        "10 % of c's runs (1 of 10) end at the pitch limit, at t = 2.5 s."
    );
    assert_eq!(
        failures::headline(&causes, "d"),
        "5.0 % of d's runs (2 of 40) end at the rho barrier, at t = 3 s. Other failures: 1 end at the speed limit."
    );
}
