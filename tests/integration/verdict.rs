//! The requirement verdict against hand-computed cases at its boundaries: the one-sided upper
//! Clopper-Pearson limit (found here by bisection of the binomial distribution), which statuses
//! count, the 95th percentile with unsettled runs as infinitely slow, and which controllers the
//! requirements apply to. Every case is judged on both paths, the rows in memory and the samples
//! table read a column at a time (how a run judges its `samples.parquet`), which must agree.

use auvmc::sim::{ChannelOutcome, InputOutcome, Outcome, Status};
use auvmc::stats::SampleRow;
use auvmc::stats::{requirements, samples_frame, RequirementCheck, SampleTable};
use auvmc::study::{parse_study, Study};

fn study() -> Study {
    parse_study(
        r#"
[study]
samples = 24

[[controller]]
preset = "tblf"

[[controller]]
preset = "log_blf"

[requirements]
max_p_leave_funnel = 0.5
"#,
        "verdict.toml",
    )
    .unwrap()
}

fn outcome(status: Status, rho_settle: Option<f64>) -> Outcome {
    let completed = matches!(status, Status::Ok | Status::BoundViolated);
    Outcome {
        status,
        event_time_s: (!completed).then_some(1.0),
        t_end_s: if completed { 60.0 } else { 1.0 },
        steps: if completed { 6000 } else { 100 },
        channels: std::array::from_fn(|j| ChannelOutcome {
            settling_time_s: if j == 0 { rho_settle } else { Some(1.0) },
            peak_ratio: 0.5,
            first_violation_s: None,
            time_outside_s: 0.0,
            iae: 1.0,
        }),
        inputs: [InputOutcome {
            peak_abs: 1.0,
            rms: 0.5,
            peak_cmd: 0.0,
            sat_frac: 0.0,
        }; 3],
        min_rho_e_m: 0.1,
        diverge_cause: None,
        breach_source: None,
        limit_ratio: [0.0; 4],
        peak_roll_rad: None,
    }
}

fn rows(controller: &str, outcomes: &[Outcome]) -> Vec<SampleRow> {
    outcomes
        .iter()
        .enumerate()
        .map(|(i, o)| SampleRow {
            sample: i as u32,
            controller: controller.to_string(),
            values: Vec::new(),
            outcome: *o,
        })
        .collect()
}

/// P(X <= k) for X ~ Binomial(n, p).
fn binom_cdf(k: u64, n: u64, p: f64) -> f64 {
    let mut term = (1.0 - p).powi(n as i32); // P(X = 0)
    let mut sum = term;
    for i in 0..k {
        term *= (n - i) as f64 / (i + 1) as f64 * p / (1.0 - p);
        sum += term;
    }
    sum
}

/// The one-sided upper Clopper-Pearson limit at confidence `c`: the `p` with
/// `P(X <= k | n, p) = 1 - c` (1 for `k = n`).
fn upper_by_hand(k: u64, n: u64, c: f64) -> f64 {
    if k == n {
        return 1.0;
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if binom_cdf(k, n, mid) > 1.0 - c {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The checks of these rows, from the rows and from their samples table column by column, which
/// must be the same (compared as printed, where a controller without rows gives NaN on both, and
/// `{:?}` prints every other float exactly).
fn check_requirements(study: &Study, rows: &[SampleRow]) -> Vec<RequirementCheck> {
    let by_rows = auvmc::stats::check_requirements(study, rows);
    let table = SampleTable::frame(samples_frame(&[], rows).unwrap());
    let by_columns = requirements::check_requirements_table(study, &table).unwrap();
    assert_eq!(
        format!("{by_columns:?}"),
        format!("{by_rows:?}"),
        "the table's checks against the rows'"
    );
    by_rows
}

fn find<'a>(checks: &'a [RequirementCheck], ctrl: &str, prefix: &str) -> &'a RequirementCheck {
    checks
        .iter()
        .find(|c| c.controller == ctrl && c.requirement.starts_with(prefix))
        .unwrap_or_else(|| panic!("no check {prefix} for {ctrl} in {checks:#?}"))
}

#[test]
fn zero_failures_in_24_give_the_closed_form_limit_and_its_boundary() {
    let mut s = study();
    let r = rows("log_blf", &[outcome(Status::Ok, Some(1.0)); 24]);
    // 1 - 0.05^(1/24) = 0.117346 (two-sided 95 % would give 1 - 0.025^(1/24) = 0.1426).
    let want = 1.0 - 0.05f64.powf(1.0 / 24.0);
    assert!((want - 0.117346).abs() < 1e-6);
    for (limit, pass) in [
        (0.12, true),
        (want + 1e-9, true),
        (want - 1e-9, false),
        (0.117, false),
    ] {
        s.requirements.max_p_leave_funnel = Some(limit);
        s.requirements.max_p_breach_or_diverge = Some(limit);
        let checks = check_requirements(&s, &r);
        for prefix in ["P(leave funnel)", "P(breach or diverge)"] {
            let c = find(&checks, "log_blf", prefix);
            assert!(
                (c.value - want).abs() < 1e-9,
                "{prefix}: {} vs {want}",
                c.value
            );
            assert_eq!(c.pass, pass, "{prefix} at limit {limit}: {c:?}");
            assert_eq!(c.limit, limit);
        }
    }
    // Exactly at the limit: the requirement is strict (P < limit), so an upper limit equal to it
    // fails.
    let at = find(&check_requirements(&s, &r), "log_blf", "P(leave funnel)").value;
    s.requirements.max_p_leave_funnel = Some(at);
    s.requirements.max_p_breach_or_diverge = Some(at);
    let checks = check_requirements(&s, &r);
    for prefix in ["P(leave funnel)", "P(breach or diverge)"] {
        let c = find(&checks, "log_blf", prefix);
        assert_eq!(
            (c.value, c.pass),
            (at, false),
            "{prefix} exactly at its limit"
        );
    }
    // With no failure the value is an upper limit, never a measured rate of 0.117.
    for c in &checks {
        assert_eq!(c.value_name(), "upper limit", "{c:?}");
    }
    // At 90 % confidence: 1 - 0.1^(1/24) = 0.0915.
    s.requirements.confidence = 0.9;
    let c = find(&check_requirements(&s, &r), "log_blf", "P(leave funnel)").clone();
    assert!(
        (c.value - (1.0 - 0.1f64.powf(1.0 / 24.0))).abs() < 1e-9,
        "{c:?}"
    );
}

#[test]
fn which_statuses_count_for_which_probability() {
    let mut s = study();
    s.requirements.max_p_breach_or_diverge = Some(0.5);
    let mut o = vec![outcome(Status::Ok, Some(1.0)); 15];
    o.extend([
        outcome(Status::BoundViolated, Some(2.0)),
        outcome(Status::BoundViolated, Some(2.0)),
        outcome(Status::BarrierBreached, None),
        outcome(Status::Diverged, None),
        outcome(Status::InfeasibleAtT0, None),
    ]);
    let checks = check_requirements(&s, &rows("tblf", &o));
    // Every status but ok leaves the funnel: 5 of 20; breach or divergence: 2 of 20.
    let leave = find(&checks, "tblf", "P(leave funnel)");
    let fail = find(&checks, "tblf", "P(breach or diverge)");
    let (want_leave, want_fail) = (upper_by_hand(5, 20, 0.95), upper_by_hand(2, 20, 0.95));
    eprintln!("upper limits by hand: 5 of 20 {want_leave:.6}, 2 of 20 {want_fail:.6}");
    assert!(
        (leave.value - want_leave).abs() < 1e-9,
        "{leave:?} vs {want_leave}"
    );
    assert!(
        (fail.value - want_fail).abs() < 1e-9,
        "{fail:?} vs {want_fail}"
    );
    assert!(leave.requirement.contains("5 of 20") && fail.requirement.contains("2 of 20"));
    // Table values of the two-sided 90 % interval's upper end.
    assert!((want_leave - 0.4556).abs() < 5e-4 && (want_fail - 0.2826).abs() < 5e-4);
    assert!(leave.pass && fail.pass);
    s.requirements.max_p_leave_funnel = Some(want_leave - 1e-6);
    s.requirements.max_p_breach_or_diverge = Some(want_fail - 1e-6);
    let checks = check_requirements(&s, &rows("tblf", &o));
    assert!(!find(&checks, "tblf", "P(leave funnel)").pass);
    assert!(!find(&checks, "tblf", "P(breach or diverge)").pass);
    // Every run failing: the limit is 1.
    let all_bad = rows("tblf", &[outcome(Status::Diverged, None); 7]);
    let checks = check_requirements(&s, &all_bad);
    assert_eq!(find(&checks, "tblf", "P(breach or diverge)").value, 1.0);
}

#[test]
fn settling_p95_counts_unsettled_runs_as_infinitely_slow() {
    let mut s = study();
    s.requirements.max_p_leave_funnel = None;
    s.requirements.max_settling_p95_s = [Some(20.0), None, None];
    // 20 runs settled at 1..20 s and one never: the 95th percentile of 21 values sits at rank
    // 0.95 * 20 = 19 exactly, the 20th value, 20 s: at the limit, which passes (<=).
    let mut o: Vec<Outcome> = (1..=20)
        .map(|t| outcome(Status::Ok, Some(t as f64)))
        .collect();
    o.push(outcome(Status::Ok, None));
    let c = find(
        &check_requirements(&s, &rows("tblf", &o)),
        "tblf",
        "settling time of rho_e",
    )
    .clone();
    assert_eq!((c.value, c.pass), (20.0, true), "{c:?}");
    assert_eq!(c.value_name(), "95th percentile");
    s.requirements.max_settling_p95_s[0] = Some(19.999);
    assert!(
        !find(
            &check_requirements(&s, &rows("tblf", &o)),
            "tblf",
            "settling time of rho_e"
        )
        .pass
    );
    // One run fewer: rank 18.05, between 19 s and the unsettled run: infinite, fails any limit.
    o.remove(19);
    s.requirements.max_settling_p95_s[0] = Some(1e300);
    let c = find(
        &check_requirements(&s, &rows("tblf", &o)),
        "tblf",
        "settling time of rho_e",
    )
    .clone();
    assert_eq!((c.value, c.pass), (f64::INFINITY, false), "{c:?}");
    // Linear interpolation: 11 runs at 1..11 s, rank 9.5: 10.5 s.
    let o: Vec<Outcome> = (1..=11)
        .map(|t| outcome(Status::Ok, Some(t as f64)))
        .collect();
    let c = find(
        &check_requirements(&s, &rows("tblf", &o)),
        "tblf",
        "settling time of rho_e",
    )
    .clone();
    assert_eq!(c.value, 10.5);
    // A stopped run has no settling time: it counts as unsettled (infinite), like the rest.
    let mut o: Vec<Outcome> = (1..=20)
        .map(|t| outcome(Status::Ok, Some(t as f64)))
        .collect();
    o.push(outcome(Status::Diverged, None));
    o.push(outcome(Status::BarrierBreached, None));
    let c = find(
        &check_requirements(&s, &rows("tblf", &o)),
        "tblf",
        "settling time of rho_e",
    )
    .clone();
    assert_eq!(c.value, f64::INFINITY);
    // The percentile between two unsettled runs (17 settled, 5 not: rank 19.95 of 22) is
    // infinite, not the NaN an interpolation between two infinities would give.
    let mut o: Vec<Outcome> = (1..=17)
        .map(|t| outcome(Status::Ok, Some(t as f64)))
        .collect();
    o.extend((0..5).map(|_| outcome(Status::Ok, None)));
    let c = find(
        &check_requirements(&s, &rows("tblf", &o)),
        "tblf",
        "settling time of rho_e",
    )
    .clone();
    assert_eq!((c.value, c.pass), (f64::INFINITY, false), "{c:?}");
}

#[test]
fn requirements_apply_only_to_the_named_controllers() {
    let mut s = study();
    s.requirements.max_p_leave_funnel = Some(0.2);
    s.requirements.controllers = vec!["log_blf".into()];
    let mut r = rows("tblf", &[outcome(Status::Diverged, None); 24]);
    r.extend(rows("log_blf", &[outcome(Status::Ok, Some(1.0)); 24]));
    let checks = check_requirements(&s, &r);
    assert_eq!(checks.len(), 1, "{checks:#?}");
    assert_eq!(checks[0].controller, "log_blf");
    assert!(checks[0].pass);
    // All controllers by default: tblf's failures fail it.
    s.requirements.controllers.clear();
    let checks = check_requirements(&s, &r);
    assert_eq!(checks.len(), 2);
    let t = find(&checks, "tblf", "P(leave funnel)");
    assert_eq!((t.value, t.pass), (1.0, false));
    // Each controller is judged on its own rows only.
    let l = find(&checks, "log_blf", "P(leave funnel)");
    assert!((l.value - (1.0 - 0.05f64.powf(1.0 / 24.0))).abs() < 1e-9);
}

/// The IAE and peak-input requirements: the 95th percentile's order-statistic upper bound at the
/// study's confidence against the limit. 100 runs with IAE 1, 2, ..., 100: the bound is the 99th
/// value (P(Bin(100, 0.95) <= 98) = 0.963 >= 0.95, <= 97 gives 0.882), so a limit of 99.5
/// passes and 98.5 fails; with 50 runs no order statistic shows it (1 - 0.95^50 = 0.92).
#[test]
fn iae_and_peak_input_quantiles_are_judged_by_an_order_statistic() {
    let mut s = study();
    s.requirements.max_p_leave_funnel = None;
    s.requirements.max_p_breach_or_diverge = None;
    let runs = |n: usize| -> Vec<Outcome> {
        (1..=n)
            .map(|i| {
                let mut o = outcome(Status::Ok, Some(1.0));
                o.channels[1].iae = i as f64;
                o.inputs[0].peak_abs = 10.0 * i as f64;
                o
            })
            .collect()
    };
    for (limit, pass) in [(99.5, true), (98.5, false)] {
        s.requirements.max_iae_p95 = [None, Some(limit), None];
        s.requirements.max_peak_input_p95 = [Some(10.0 * limit), None, None];
        let checks = check_requirements(&s, &rows("tblf", &runs(100)));
        let c = find(&checks, "tblf", "IAE of theta_e");
        assert_eq!((c.value, c.pass), (99.0, pass), "{c:?}");
        assert!(c.requirement.contains("order statistic 99 of 100"), "{c:?}");
        assert_eq!(c.value_name(), "upper bound of the 95th percentile");
        let c = find(&checks, "tblf", "peak |tau_u|");
        assert_eq!((c.value, c.pass), (990.0, pass), "{c:?}");
    }
    let checks = check_requirements(&s, &rows("tblf", &runs(50)));
    let c = find(&checks, "tblf", "IAE of theta_e");
    assert!(
        c.value.is_infinite() && !c.pass && c.requirement.contains("more are needed"),
        "{c:?}"
    );
}

#[test]
fn a_settling_time_requirement_with_a_confidence_statement_is_an_order_statistic() {
    // `max_settling_p95_bound_s`: the smallest order statistic X_(k) with P(Bin(n, 0.95) <= k - 1)
    // >= 95 % bounds the 95th percentile from above; an unsettled run counts as infinitely slow.
    let mut s = study();
    s.requirements.max_p_leave_funnel = None;
    s.requirements.max_p_breach_or_diverge = None;
    let settled = |n: usize| -> Vec<Outcome> {
        (1..=n)
            .map(|t| outcome(Status::Ok, Some(t as f64)))
            .collect()
    };
    let check = |s: &Study, o: &[Outcome]| {
        find(
            &check_requirements(s, &rows("tblf", o)),
            "tblf",
            "settling time of rho_e (unsettled = inf), 95th percentile <",
        )
        .clone()
    };
    // 59 runs settled at 1..59 s: 1 - 0.95^59 = 0.952, so the bound is the largest, 59 s.
    s.requirements.max_settling_p95_bound_s = [Some(59.5), None, None];
    let c = check(&s, &settled(59));
    assert_eq!((c.value, c.pass), (59.0, true), "{c:?}");
    assert_eq!(c.value_name(), "upper bound of the 95th percentile");
    assert!(c.requirement.contains("order statistic 59 of 59"), "{c:?}");
    s.requirements.max_settling_p95_bound_s = [Some(59.0), None, None];
    assert!(
        !check(&s, &settled(59)).pass,
        "the bound must be below the limit"
    );
    // 58 runs cannot show it (1 - 0.95^58 = 0.949): infinite, fails any limit.
    s.requirements.max_settling_p95_bound_s = [Some(1e300), None, None];
    let c = check(&s, &settled(58));
    assert_eq!((c.value, c.pass), (f64::INFINITY, false), "{c:?}");
    // 100 runs: the bound is order statistic 99 (P(Bin(100, 0.95) <= 98) = 0.963 >= 0.95,
    // P(<= 97) = 0.882); the same runs with the 99th unsettled give an infinite bound, while
    // the plain percentile (max_settling_p95_s) stays finite.
    let c = check(&s, &settled(100));
    assert_eq!(c.value, 99.0, "{c:?}");
    let mut o = settled(100);
    o[98] = outcome(Status::Ok, None);
    o[99] = outcome(Status::Ok, None);
    let c = check(&s, &o);
    assert_eq!(c.value, f64::INFINITY, "{c:?}");
    s.requirements.max_settling_p95_s = [Some(1e300), None, None];
    let plain = find(
        &check_requirements(&s, &rows("tblf", &o)),
        "tblf",
        "settling time of rho_e, 95th percentile",
    )
    .clone();
    assert!(plain.value.is_finite() && plain.pass, "{plain:?}");
}
