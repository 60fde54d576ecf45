//! Statistics tests: the samples table round trip, the summary against hand-computed values,
//! the exact intervals and the rank sensitivities.

use auvmc::sim::{ChannelOutcome, DivergeCause, InputOutcome, Outcome, Status};
use auvmc::stats::*;
use polars::prelude::{Column, DataFrame, DataType};

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// An outcome with the given status, per-channel settling times and peak ratios, and peak inputs.
fn outcome(
    status: Status,
    settle: [Option<f64>; 3],
    peak_ratio: [f64; 3],
    peak_tau: [f64; 3],
) -> Outcome {
    let completed = matches!(status, Status::Ok | Status::BoundViolated);
    Outcome {
        status,
        event_time_s: if completed { None } else { Some(2.5) },
        t_end_s: if completed { 30.0 } else { 2.5 },
        steps: if completed { 3000 } else { 250 },
        channels: std::array::from_fn(|ch| ChannelOutcome {
            settling_time_s: settle[ch],
            peak_ratio: peak_ratio[ch],
            first_violation_s: (peak_ratio[ch] >= 1.0).then_some(1.25),
            time_outside_s: if peak_ratio[ch] >= 1.0 { 0.5 } else { 0.0 },
            iae: 0.25 * (ch as f64 + 1.0),
        }),
        inputs: std::array::from_fn(|i| InputOutcome {
            peak_abs: peak_tau[i],
            rms: peak_tau[i] / 2.0,
            peak_cmd: 0.0,
            sat_frac: 0.0,
        }),
        min_rho_e_m: 1.0 + peak_ratio[0],
        diverge_cause: (status == Status::Diverged).then_some(DivergeCause::Pitch),
        breach_source: None,
        limit_ratio: [0.0; 4],
        peak_roll_rad: None,
    }
}

fn f64s(df: &DataFrame, name: &str) -> Vec<Option<f64>> {
    df.column(name).unwrap().f64().unwrap().iter().collect()
}

fn u64s(df: &DataFrame, name: &str) -> Vec<u64> {
    df.column(name)
        .unwrap()
        .u64()
        .unwrap()
        .into_no_null_iter()
        .collect()
}

fn strs(df: &DataFrame, name: &str) -> Vec<String> {
    df.column(name)
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(Option::unwrap)
        .map(str::to_string)
        .collect()
}

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// Controller "a": 7 runs, 5 Ok with rho settling times 4, 1, 10, 2, 3 (unsorted), one diverged
/// and one bound-violated, neither settled; theta never settles; psi settles once (5.5).
/// Controller "b": 3 runs, all infeasible at t0. Controller "zzz" is not asked for.
fn summary_rows() -> Vec<SampleRow> {
    let ok = Status::Ok;
    let a: [(Status, Option<f64>); 7] = [
        (ok, Some(4.0)),
        (ok, Some(1.0)),
        (Status::Diverged, None),
        (ok, Some(10.0)),
        (Status::BoundViolated, None),
        (ok, Some(2.0)),
        (ok, Some(3.0)),
    ];
    let mut rows = Vec::new();
    for (s, (status, settle_rho)) in a.into_iter().enumerate() {
        let k = s as f64 + 1.0; // 1..=7
        let psi = (s == 3).then_some(5.5);
        let pr = [
            0.1 * k,
            0.05 * k,
            if status == Status::BoundViolated {
                1.25
            } else {
                0.01 * k
            },
        ];
        rows.push(SampleRow {
            sample: s as u32,
            controller: "a".into(),
            values: vec![k],
            outcome: outcome(status, [settle_rho, None, psi], pr, [10.0 * k, 1.0, 2.0]),
        });
    }
    for s in 0..3u32 {
        rows.push(SampleRow {
            sample: s,
            controller: "b".into(),
            values: vec![s as f64],
            outcome: outcome(Status::InfeasibleAtT0, [None; 3], [1.5, 0.5, 0.5], [0.0; 3]),
        });
        rows.push(SampleRow {
            sample: s,
            controller: "zzz".into(),
            values: vec![s as f64],
            outcome: outcome(Status::Ok, [Some(99.0); 3], [0.9; 3], [1e6; 3]),
        });
    }
    rows
}

#[test]
fn samples_frame_round_trip_is_exact() {
    let quantities = names(&["vehicle.m11", "current.speed", "start.psi"]);
    let mut rows = Vec::new();
    let mut p = 0x5eed_u64;
    let mut next = || {
        p = p
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (p >> 11) as f64 / (1u64 << 53) as f64
    };
    for s in (0..25u32).rev() {
        for ctrl in ["ppc-blf", "ppc"] {
            let status = Status::ALL[(s as usize * 7 + ctrl.len()) % 5];
            let settle = std::array::from_fn(|_| {
                if next() < 0.7 {
                    Some(next() * 20.0)
                } else {
                    None
                }
            });
            let pr = [next() * 1.2, next(), next() * 0.3];
            let tau = [next() * 500.0, next() * 50.0, next() * 1e-3];
            let o = outcome(status, settle, pr, tau);
            rows.push(SampleRow {
                sample: s,
                controller: ctrl.into(),
                values: vec![next() * 1e3, -next(), next() * 1e-12],
                outcome: o,
            });
        }
    }
    let df = samples_frame(&quantities, &rows).unwrap();
    assert_eq!(df.height(), 50);
    let cols: Vec<String> = df
        .get_column_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(cols, columns::all(&quantities));
    assert_eq!(quantities_of(&df), quantities);
    // Sorted by sample, then controller in first-appearance order ("ppc-blf" first).
    let back = outcomes_from_frame(&df).unwrap();
    for (i, r) in back.iter().enumerate() {
        assert_eq!(r.sample, i as u32 / 2);
        assert_eq!(r.controller, if i % 2 == 0 { "ppc-blf" } else { "ppc" });
    }
    let mut expected = rows.clone();
    expected.sort_by_key(|r| (r.sample, r.controller != "ppc-blf"));
    assert_eq!(back, expected);
    // Bit-exact floats.
    for (a, b) in back.iter().zip(&expected) {
        for (x, y) in a.values.iter().zip(&b.values) {
            assert_eq!(x.to_bits(), y.to_bits());
        }
    }
}

#[test]
fn outcomes_from_frame_accepts_reader_types() {
    // A reader may give i64 for integer columns and an all-null column as String.
    let rows = summary_rows();
    let df = samples_frame(&names(&["k"]), &rows).unwrap();
    let mut df2 = df.clone();
    let sample = df.column("sample").unwrap().cast(&DataType::Int64).unwrap();
    df2.with_column(sample).unwrap();
    let nulls: Vec<Option<&str>> = vec![None; df.height()];
    df2.with_column(Column::new("first_violation_theta_s".into(), nulls))
        .unwrap();
    let back = outcomes_from_frame(&df2).unwrap();
    assert_eq!(back, outcomes_from_frame(&df).unwrap());
    assert_eq!(
        samples_schema(&names(&["k"])).get("first_violation_theta_s"),
        Some(&DataType::Float64)
    );
    // The declared schema is the one the table has: every column's name and type, in order.
    // (Polars compares schemas in column order.)
    assert_eq!(&samples_schema(&names(&["k"])), df.schema().as_ref());
}

#[test]
fn summary_matches_hand_computed_values() {
    let df = samples_frame(&names(&["k"]), &summary_rows()).unwrap();
    let ctrls = names(&["b", "a", "c"]);
    let s = summarize(&df, &ctrls, 0.95).unwrap();
    let cols: Vec<String> = s.get_column_names().iter().map(|s| s.to_string()).collect();
    assert_eq!(cols, summary_columns());
    assert_eq!(strs(&s, "controller"), ctrls);

    // Counts (b, a, c).
    assert_eq!(u64s(&s, "n"), [3, 7, 0]);
    assert_eq!(u64s(&s, "n_ok"), [0, 5, 0]);
    assert_eq!(u64s(&s, "n_bound_violated"), [0, 1, 0]);
    assert_eq!(u64s(&s, "n_barrier_breached"), [0, 0, 0]);
    assert_eq!(u64s(&s, "n_diverged"), [0, 1, 0]);
    assert_eq!(u64s(&s, "n_infeasible_at_t0"), [3, 0, 0]);

    // p_leave_funnel: b 3/3, a 2/7, c undefined; CP at 95% (mpmath references, and the closed
    // form (alpha/2)^(1/n) for k = n).
    let p = f64s(&s, "p_leave_funnel");
    assert_eq!(p[0], Some(1.0));
    assert!(close(p[1].unwrap(), 2.0 / 7.0, 1e-15));
    assert_eq!(p[2], None);
    let lo = f64s(&s, "p_leave_funnel_lo");
    let hi = f64s(&s, "p_leave_funnel_hi");
    assert!(close(lo[0].unwrap(), 0.025_f64.powf(1.0 / 3.0), 1e-12));
    assert_eq!(hi[0], Some(1.0));
    assert!(close(lo[1].unwrap(), 0.036692566176085545, 1e-12));
    assert!(close(hi[1].unwrap(), 0.7095791362626573, 1e-12));
    assert_eq!((lo[2], hi[2]), (Some(0.0), Some(1.0)));
    // p_breach_or_diverge: b 0/3, a 1/7.
    let p = f64s(&s, "p_breach_or_diverge");
    assert_eq!(p[0], Some(0.0));
    assert!(close(p[1].unwrap(), 1.0 / 7.0, 1e-15));
    let lo = f64s(&s, "p_breach_or_diverge_lo");
    let hi = f64s(&s, "p_breach_or_diverge_hi");
    assert_eq!(lo[0], Some(0.0));
    assert!(close(
        hi[0].unwrap(),
        1.0 - 0.025_f64.powf(1.0 / 3.0),
        1e-12
    ));
    assert!(close(
        lo[1].unwrap(),
        1.0 - 0.975_f64.powf(1.0 / 7.0),
        1e-12
    ));
    assert!(close(hi[1].unwrap(), 0.5787231970431952, 1e-12));

    // Settling of rho in a: [4, 1, 10, 2, 3] settled, 2 unsettled (null, not averaged).
    // mean 4; deviations [0, -3, 6, -2, -1]: sample var (ddof 1) = (0 + 9 + 36 + 4 + 1) / 4 = 12.5;
    // sorted [1, 2, 3, 4, 10]; linear: h = p (m - 1): p50 -> 3; p90 h = 3.6 -> 4 + 0.6 * 6 = 7.6;
    // p95 h = 3.8 -> 8.8; p99 h = 3.96 -> 9.76.
    assert_eq!(u64s(&s, "settle_rho_n"), [0, 5, 0]);
    assert_eq!(u64s(&s, "settle_rho_unsettled"), [3, 2, 0]);
    assert_eq!(f64s(&s, "settle_rho_mean"), [None, Some(4.0), None]);
    let std = f64s(&s, "settle_rho_std");
    assert!(close(std[1].unwrap(), 12.5_f64.sqrt(), 1e-14), "{std:?}");
    assert_eq!((std[0], std[2]), (None, None));
    assert_eq!(f64s(&s, "settle_rho_p50"), [None, Some(3.0), None]);
    for (col, want) in [
        ("settle_rho_p90", 7.6),
        ("settle_rho_p95", 8.8),
        ("settle_rho_p99", 9.76),
    ] {
        let v = f64s(&s, col);
        assert!(close(v[1].unwrap(), want, 1e-12), "{col}: {v:?}");
        assert_eq!((v[0], v[2]), (None, None), "{col}");
    }
    assert_eq!(f64s(&s, "settle_rho_max"), [None, Some(10.0), None]);
    // theta never settles: counts only, every statistic null (never NaN).
    assert_eq!(u64s(&s, "settle_theta_n"), [0, 0, 0]);
    assert_eq!(u64s(&s, "settle_theta_unsettled"), [3, 7, 0]);
    for stat in ["mean", "std", "p50", "p90", "p95", "p99", "max"] {
        assert_eq!(
            f64s(&s, &format!("settle_theta_{stat}")),
            [None, None, None],
            "{stat}"
        );
    }
    // psi settles once in a: std of one value is undefined.
    assert_eq!(u64s(&s, "settle_psi_n"), [0, 1, 0]);
    assert_eq!(f64s(&s, "settle_psi_mean")[1], Some(5.5));
    assert_eq!(f64s(&s, "settle_psi_std")[1], None);
    assert_eq!(f64s(&s, "settle_psi_p99")[1], Some(5.5));

    // Peak ratios of rho in a: 0.1 k, k = 1..7; p50 = 0.4, p95: h = 5.7 -> 0.6 + 0.7 * 0.1.
    assert!(close(
        f64s(&s, "peak_ratio_rho_p50")[1].unwrap(),
        0.4,
        1e-15
    ));
    assert!(close(
        f64s(&s, "peak_ratio_rho_p95")[1].unwrap(),
        0.67,
        1e-12
    ));
    assert!(close(
        f64s(&s, "peak_ratio_rho_max")[1].unwrap(),
        0.7,
        1e-15
    ));
    assert_eq!(f64s(&s, "peak_ratio_rho_max")[0], Some(1.5));
    assert!(close(f64s(&s, "margin_rho_min")[1].unwrap(), 0.3, 1e-15));
    assert!(close(f64s(&s, "margin_rho_min")[0].unwrap(), -0.5, 1e-15));
    // psi: the bound-violated run (k = 5) peaks at 1.25.
    assert_eq!(f64s(&s, "peak_ratio_psi_max")[1], Some(1.25));
    // margin = min over channels: a's smallest is 1 - 1.25; b's 1 - 1.5.
    assert!(close(f64s(&s, "margin_min")[1].unwrap(), -0.25, 1e-15));
    assert!(close(f64s(&s, "margin_min")[0].unwrap(), -0.5, 1e-15));
    assert!(close(f64s(&s, "min_rho_e_m_min")[1].unwrap(), 1.1, 1e-15));
    assert_eq!(f64s(&s, "margin_min")[2], None);

    // Inputs: peak tau_u in a = 10 k: p50 = 40, p95 = 67, max 70; rms = peak / 2 -> mean 20.
    assert!(close(f64s(&s, "peak_tau_u_p50")[1].unwrap(), 40.0, 1e-12));
    assert!(close(f64s(&s, "peak_tau_u_p95")[1].unwrap(), 67.0, 1e-12));
    assert_eq!(f64s(&s, "peak_tau_u_max")[1], Some(70.0));
    assert!(close(f64s(&s, "rms_tau_u_mean")[1].unwrap(), 20.0, 1e-12));
    assert_eq!(f64s(&s, "peak_tau_q_p95")[1], Some(1.0));
    assert_eq!(f64s(&s, "rms_tau_r_mean"), [Some(0.0), Some(1.0), None]);

    // Sample-size statements at 95%.
    assert_eq!(u64s(&s, "n_to_estimate_1pct"), [18_445; 3]);
    assert_eq!(u64s(&s, "n_to_demonstrate_1pct"), [299; 3]);

    // No NaN anywhere.
    for c in s.columns() {
        if c.dtype() == &DataType::Float64 {
            assert!(
                c.f64().unwrap().iter().flatten().all(|v| !v.is_nan()),
                "{}",
                c.name()
            );
        }
    }
}

#[test]
fn summary_at_99_percent_and_bad_confidence() {
    let df = samples_frame(&names(&["k"]), &summary_rows()).unwrap();
    let s = summarize(&df, &names(&["a"]), 0.99).unwrap();
    assert_eq!(u64s(&s, "n_to_estimate_1pct"), [26_492]);
    assert_eq!(u64s(&s, "n_to_demonstrate_1pct"), [459]);
    assert!(summarize(&df, &names(&["a"]), 1.0).is_err());
    // The confidence is in the open interval (0, 1): both ends and NaN are refused.
    assert!(summarize(&df, &names(&["a"]), 0.0).is_err());
    assert!(summarize(&df, &names(&["a"]), f64::NAN).is_err());
    assert!(summarize(&df, &names(&["a", "a"]), 0.95).is_err());
}

#[test]
fn clopper_pearson_reference_values() {
    let (lo, hi) = clopper_pearson(0, 10, 0.95);
    assert_eq!(lo, 0.0);
    assert!(close(hi, 0.308_497_1, 1e-7));
    assert!(close(hi, 1.0 - 0.025_f64.powf(0.1), 1e-12));
    let (lo, hi) = clopper_pearson(5, 10, 0.95);
    assert!(close(lo, 0.187_086, 1e-6) && close(hi, 0.812_914, 1e-6));
    let (lo, hi) = clopper_pearson(1, 100, 0.95);
    assert!(close(lo, 0.000_253, 1e-6) && close(hi, 0.054_459, 1e-6));
    assert_eq!(clopper_pearson(0, 0, 0.9), (0.0, 1.0));
    // I_x(1, b) = 1 - (1 - x)^b and I_x(a, 1) = x^a.
    assert!(close(
        reg_inc_beta(1.0, 7.0, 0.2),
        1.0 - 0.8_f64.powi(7),
        1e-15
    ));
    assert!(close(reg_inc_beta(7.0, 1.0, 0.2), 0.2_f64.powi(7), 1e-18));
    assert_eq!(samples_to_demonstrate(0.01, 0.95), 299);
    assert_eq!(samples_to_estimate(0.01, 0.95), 18_445);
}

/// Controller "a": quantity `k` = 1..=8, `flat` constant, `tied` with ties.
fn sensitivity_rows() -> Vec<SampleRow> {
    let mut rows = Vec::new();
    let tied = [1.0, 2.0, 2.0, 3.0, 4.0, 4.0, 4.0, 5.0];
    let iae = [2.0, 1.0, 3.0, 3.0, 6.0, 5.0, 8.0, 7.0];
    for s in 0..8u32 {
        let k = s as f64 + 1.0;
        // peak ratios increase with k (psi the largest, so margin = 1 - 0.1 k - 0.02 decreases);
        // rho settles only for k >= 3.
        let settle = [(k >= 3.0).then_some(k.ln()), Some(5.0), None];
        let pr = [0.1 * k, 0.1 * k + 0.01, 0.1 * k + 0.02];
        let mut o = outcome(Status::Ok, settle, pr, [k * k, 10.0 - k, 3.0]);
        o.channels[0].iae = iae[s as usize];
        rows.push(SampleRow {
            sample: s,
            controller: "a".into(),
            values: vec![k, 0.5, tied[s as usize]],
            outcome: o,
        });
        // Controller "b": only 2 runs.
        if s < 2 {
            rows.push(SampleRow {
                sample: s,
                controller: "b".into(),
                values: vec![k, 0.5, k],
                outcome: outcome(Status::Ok, [None; 3], pr, [k, k, k]),
            });
        }
    }
    rows
}

#[test]
fn sensitivity_spearman_values() {
    let q = names(&["k", "flat", "tied"]);
    let mut rows = sensitivity_rows();
    // Controller "c": exactly MIN_PAIRS (3) runs, the fewest for which a correlation is reported.
    assert_eq!(MIN_PAIRS, 3);
    for s in 0..3u32 {
        let k = s as f64 + 1.0;
        let pr = [0.1 * k, 0.1 * k + 0.01, 0.1 * k + 0.02];
        rows.push(SampleRow {
            sample: s,
            controller: "c".into(),
            values: vec![k, 0.5, k],
            outcome: outcome(Status::Ok, [None; 3], pr, [k, k, k]),
        });
    }
    let df = samples_frame(&q, &rows).unwrap();
    let sens = sensitivity(&df, &names(&["a", "b", "c"])).unwrap();
    let cols: Vec<String> = sens
        .get_column_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(
        cols,
        names(&["controller", "quantity", "metric", "spearman", "n"])
    );
    assert_eq!(sens.height(), 3 * 3 * SENSITIVITY_METRICS.len());
    let ctrl = strs(&sens, "controller");
    let quantity = strs(&sens, "quantity");
    let metric = strs(&sens, "metric");
    let rho = f64s(&sens, "spearman");
    let n = u64s(&sens, "n");
    let get = |c: &str, q: &str, m: &str| -> (Option<f64>, u64) {
        let i = (0..sens.height())
            .find(|&i| ctrl[i] == c && quantity[i] == q && metric[i] == m)
            .unwrap();
        (rho[i], n[i])
    };
    assert_eq!(
        &metric[..SENSITIVITY_METRICS.len()],
        SENSITIVITY_METRICS.map(String::from)
    );
    assert_eq!(quantity[0], "k");

    // Monotone transforms: exactly +-1.
    assert_eq!(get("a", "k", "peak_ratio_rho"), (Some(1.0), 8));
    assert_eq!(get("a", "k", "peak_ratio_psi"), (Some(1.0), 8));
    assert_eq!(get("a", "k", "margin"), (Some(-1.0), 8));
    assert_eq!(get("a", "k", "peak_tau_u"), (Some(1.0), 8));
    assert_eq!(get("a", "k", "peak_tau_q"), (Some(-1.0), 8));
    // Nulls dropped: rho settles for k = 3..8 only, monotone in k.
    assert_eq!(get("a", "k", "settle_rho_s"), (Some(1.0), 6));
    // Constant metric, no pairs, constant quantity: null, not NaN.
    assert_eq!(get("a", "k", "settle_theta_s"), (None, 8));
    assert_eq!(get("a", "k", "settle_psi_s"), (None, 0));
    assert_eq!(get("a", "k", "peak_tau_r"), (None, 8));
    for m in SENSITIVITY_METRICS {
        assert_eq!(get("a", "flat", m).0, None, "{m}");
    }
    // Ties against iae: ranks x = [1, 2.5, 2.5, 4, 6, 6, 6, 8],
    // iae = [2, 1, 3, 3, 6, 5, 8, 7] -> ranks y = [2, 1, 3.5, 3.5, 6, 5, 8, 7]; mean 4.5.
    // dx = [-3.5, -2, -2, -0.5, 1.5, 1.5, 1.5, 3.5], dy = [-2.5, -3.5, -1, -1, 1.5, 0.5, 3.5, 2.5]
    // s_xy = 8.75 + 7 + 2 + 0.5 + 2.25 + 0.75 + 5.25 + 8.75 = 35.25
    // s_xx = 12.25 + 4 + 4 + 0.25 + 2.25 * 3 + 12.25 = 39.5, s_yy = 6.25 + 12.25 + 1 + 1 + 2.25
    //        + 0.25 + 12.25 + 6.25 = 41.5
    let (r, n) = get("a", "tied", "iae_rho");
    assert_eq!(n, 8);
    assert!(
        close(r.unwrap(), 35.25 / (39.5_f64 * 41.5).sqrt(), 1e-15),
        "{r:?}"
    );
    assert!(close(r.unwrap(), 0.870_635_808_1, 1e-9), "{r:?}");
    // k against iae: ranks y as above vs 1..8: dx = [-3.5, -2.5, ..., 3.5]
    // s_xy = 8.75 + 8.75 + 1.5 + 0.5 + 0.75 + 0.75 + 8.75 + 8.75 = 38.5, s_xx = 42
    let (r, _) = get("a", "k", "iae_rho");
    assert!(
        close(r.unwrap(), 38.5 / (42.0_f64 * 41.5).sqrt(), 1e-15),
        "{r:?}"
    );
    assert!(close(r.unwrap(), 0.922_172_221_7, 1e-9), "{r:?}");
    // b has 2 runs: too few pairs; c has 3: enough.
    assert_eq!(get("b", "k", "margin"), (None, 2));
    assert_eq!(get("c", "k", "margin"), (Some(-1.0), 3));
    assert_eq!(get("c", "k", "peak_tau_u"), (Some(1.0), 3));
    // No NaN anywhere.
    assert!(rho.iter().flatten().all(|v| !v.is_nan()));
}

#[test]
fn sensitivity_matches_pairwise_spearman_with_missing_values() {
    // A quantity with a NaN (treated as missing) next to complete ones; the cached ranks of
    // `sensitivity` must agree with `spearman` on the raw columns.
    let mut rows = sensitivity_rows();
    rows.retain(|r| r.controller == "a");
    rows[4].values[2] = f64::NAN;
    let q = names(&["k", "flat", "tied"]);
    let df = samples_frame(&q, &rows).unwrap();
    let sens = sensitivity(&df, &names(&["a"])).unwrap();
    let rho = f64s(&sens, "spearman");
    let n = u64s(&sens, "n");
    let mut i = 0;
    for name in &q {
        let x = f64s(&df, &columns::quantity(name));
        for m in SENSITIVITY_METRICS {
            let y = f64s(&df, m);
            assert_eq!((rho[i], n[i]), spearman(&x, &y), "{name} / {m}");
            i += 1;
        }
    }
    // tied without row 4 (value 4, iae 6): 7 pairs.
    let j = 2 * SENSITIVITY_METRICS.len()
        + SENSITIVITY_METRICS
            .iter()
            .position(|&m| m == "iae_rho")
            .unwrap();
    assert_eq!(n[j], 7);
    // ranks x = [1, 2.5, 2.5, 4, 5.5, 5.5, 7], iae [2, 1, 3, 3, 5, 8, 7] -> y = [2, 1, 3.5, 3.5, 5, 7, 6];
    // mean 4: dx = [-3, -1.5, -1.5, 0, 1.5, 1.5, 3], dy = [-2, -3, -0.5, -0.5, 1, 3, 2]
    // s_xy = 6 + 4.5 + 0.75 + 0 + 1.5 + 4.5 + 6 = 23.25, s_xx = 9 + 2.25 * 4 + 9 = 27,
    // s_yy = 4 + 9 + 0.25 + 0.25 + 1 + 9 + 4 = 27.5
    assert!(
        close(rho[j].unwrap(), 23.25 / (27.0_f64 * 27.5).sqrt(), 1e-15),
        "{:?}",
        rho[j]
    );
}

#[test]
fn empty_tables() {
    let df = samples_frame(&[], &[]).unwrap();
    assert_eq!(df.height(), 0);
    assert_eq!(df.width(), columns::all(&[]).len());
    assert!(outcomes_from_frame(&df).unwrap().is_empty());
    let s = summarize(&df, &names(&["a"]), 0.95).unwrap();
    assert_eq!(u64s(&s, "n"), [0]);
    assert_eq!(f64s(&s, "p_leave_funnel"), [None]);
    assert_eq!(
        (f64s(&s, "p_leave_funnel_lo"), f64s(&s, "p_leave_funnel_hi")),
        (vec![Some(0.0)], vec![Some(1.0)])
    );
    assert_eq!(f64s(&s, "settle_rho_mean"), [None]);
    let sens = sensitivity(&df, &names(&["a"])).unwrap();
    assert_eq!(sens.height(), 0);
}

/// `P(X >= k)` and `P(X <= k)` of `X ~ Binomial(n, p)`, summed term by term in log space (the
/// binomial coefficients built up as `ln C(n, j+1) = ln C(n, j) + ln(n - j) - ln(j + 1)`): code of
/// its own, sharing nothing with the incomplete beta function the intervals invert.
fn binomial_tails(k: u64, n: u64, p: f64) -> (f64, f64) {
    let (lp, lq) = (p.ln(), (-p).ln_1p());
    let mut ln_c = 0.0;
    let (mut upper, mut lower) = (0.0, 0.0);
    for j in 0..=n {
        let pmf = (ln_c + j as f64 * lp + (n - j) as f64 * lq).exp();
        if j >= k {
            upper += pmf;
        }
        if j <= k {
            lower += pmf;
        }
        ln_c += ((n - j) as f64).ln() - ((j + 1) as f64).ln();
    }
    (upper, lower)
}

/// Clopper-Pearson limits where the incomplete beta function's parameters are near 10^4 (where
/// its continued fraction needs the most terms of its iteration budget), against their defining
/// equations evaluated by direct binomial summation: `P(X >= k | lo) = P(X <= k | hi) = 0.025`.
#[test]
fn clopper_pearson_near_ten_thousand_runs_solves_its_binomial_equations() {
    for (k, n) in [
        (9850u64, 9900u64),
        (50, 9900),
        (4950, 9900),
        (10_000, 10_100),
        (100, 10_100),
    ] {
        let (lo, hi) = clopper_pearson(k, n, 0.95);
        assert!(0.0 < lo && lo < k as f64 / n as f64 && hi > k as f64 / n as f64 && hi < 1.0);
        let (sf_lo, _) = binomial_tails(k, n, lo);
        let (_, cdf_hi) = binomial_tails(k, n, hi);
        assert!(
            close(sf_lo, 0.025, 1e-12),
            "k = {k}, n = {n}: P(X >= k | {lo}) = {sf_lo}"
        );
        assert!(
            close(cdf_hi, 0.025, 1e-12),
            "k = {k}, n = {n}: P(X <= k | {hi}) = {cdf_hi}"
        );
    }
}
