//! Per-controller summary of a samples table: status counts, the probability of leaving a funnel
//! with exact (Clopper-Pearson) intervals, settling-time statistics over the runs that settled,
//! peak/margin/input quantiles and the sample-size statements.
//!
//! Quantiles use [`QUANTILE_METHOD`] (`QuantileMethod::Linear`): for `m` sorted values
//! `x_0 <= ... <= x_{m-1}` the `p` quantile is `x_i + (h - i) (x_{i+1} - x_i)` with `h = p (m - 1)`
//! and `i = floor(h)` (NumPy's default "linear", R type 7). Standard deviations are sample
//! standard deviations (ddof = 1). Undefined statistics (no settled run, a std of one value) are
//! null, never NaN.

use std::collections::HashSet;

use polars::prelude::*;

use super::frame::columns;
use super::intervals::{clopper_pearson, samples_to_demonstrate, samples_to_estimate};
use crate::sim::Status;

/// The quantile convention of the summary (linear interpolation between order statistics).
pub const QUANTILE_METHOD: QuantileMethod = QuantileMethod::Linear;

const ORDER: &str = "__controller_order";

/// Settling-time quantiles reported: (suffix, p).
const SETTLE_QUANTILES: [(&str, f64); 4] =
    [("p50", 0.5), ("p90", 0.9), ("p95", 0.95), ("p99", 0.99)];
/// Peak quantiles reported: (suffix, p).
const PEAK_QUANTILES: [(&str, f64); 2] = [("p50", 0.5), ("p95", 0.95)];

/// `n_<status>` (e.g. `n_barrier_breached`).
pub fn status_count_column(s: Status) -> String {
    format!("n_{}", s.name())
}

/// The columns of the summary table, in order.
pub fn summary_columns() -> Vec<String> {
    let mut v = vec![columns::CONTROLLER.to_string(), "n".to_string()];
    v.extend(Status::ALL.iter().map(|&s| status_count_column(s)));
    for p in ["p_leave_funnel", "p_breach_or_diverge"] {
        v.extend([p.to_string(), format!("{p}_lo"), format!("{p}_hi")]);
    }
    for ch in 0..3 {
        let s = format!("settle_{}", super::frame::CHANNELS[ch]);
        v.extend([
            format!("{s}_n"),
            format!("{s}_unsettled"),
            format!("{s}_mean"),
            format!("{s}_std"),
        ]);
        v.extend(SETTLE_QUANTILES.iter().map(|(q, _)| format!("{s}_{q}")));
        v.push(format!("{s}_max"));
        let pr = columns::peak_ratio(ch);
        v.extend(PEAK_QUANTILES.iter().map(|(q, _)| format!("{pr}_{q}")));
        v.push(format!("{pr}_max"));
        v.push(format!("{}_min", columns::margin(ch)));
    }
    for i in 0..3 {
        let p = columns::peak(i);
        v.extend(PEAK_QUANTILES.iter().map(|(q, _)| format!("{p}_{q}")));
        v.push(format!("{p}_max"));
        v.push(format!("{}_mean", columns::rms(i)));
    }
    v.extend([
        format!("{}_min", columns::MARGIN),
        format!("{}_min", columns::MIN_RHO_E_M),
        "n_to_estimate_1pct".to_string(),
        "n_to_demonstrate_1pct".to_string(),
    ]);
    v
}

fn quantile(name: &str, p: f64) -> Expr {
    col(name).quantile(lit(p), QUANTILE_METHOD)
}

/// Replaces NaN by null in a Float64 column (other columns unchanged).
fn nan_to_null(c: &Column) -> PolarsResult<Column> {
    if c.dtype() != &DataType::Float64 {
        return Ok(c.clone());
    }
    let v: Vec<Option<f64>> = c.f64()?.iter().map(|x| x.filter(|x| !x.is_nan())).collect();
    Ok(Column::new(c.name().clone(), v))
}

fn u64s(df: &DataFrame, name: &str) -> PolarsResult<Vec<u64>> {
    Ok(df
        .column(name)?
        .u64()?
        .iter()
        .map(|v| v.unwrap_or(0))
        .collect())
}

/// One row per controller in `controllers` (in that order; a controller without rows gets
/// `n = 0`, zero counts and null statistics; rows of other controllers are ignored), columns as in
/// [`summary_columns`]:
///
/// - `controller`, `n`, `n_ok`, `n_bound_violated`, `n_barrier_breached`, `n_diverged`,
///   `n_infeasible_at_t0` (u64);
/// - `p_leave_funnel = (n - n_ok) / n` and `p_breach_or_diverge = (n_barrier_breached +
///   n_diverged) / n` (null when `n = 0`), each with `_lo`/`_hi`, the Clopper-Pearson interval at
///   `confidence`;
/// - per channel: `settle_<ch>_n` (runs that settled), `settle_<ch>_unsettled` (u64), and over the
///   runs that settled `settle_<ch>_mean`, `_std` (ddof 1), `_p50`, `_p90`, `_p95`, `_p99`,
///   `_max`; `peak_ratio_<ch>_p50`, `_p95`, `_max`; `margin_<ch>_min`;
/// - per input: `peak_<i>_p50`, `_p95`, `_max`, `rms_<i>_mean`;
/// - `margin_min`, `min_rho_e_m_min`;
/// - `n_to_estimate_1pct` = [`samples_to_estimate`]`(0.01, confidence)` and
///   `n_to_demonstrate_1pct` = [`samples_to_demonstrate`]`(0.01, confidence)` (u64).
///
/// Quantiles follow [`QUANTILE_METHOD`]; undefined statistics are null.
pub fn summarize(
    samples: &DataFrame,
    controllers: &[String],
    confidence: f64,
) -> PolarsResult<DataFrame> {
    if !(confidence > 0.0 && confidence < 1.0) {
        polars_bail!(InvalidOperation: "confidence {} is not in (0, 1)", confidence);
    }
    let mut seen = HashSet::new();
    for c in controllers {
        if !seen.insert(c.as_str()) {
            polars_bail!(Duplicate: "controller {} listed twice", c);
        }
    }

    let mut float_cols = Vec::new();
    for ch in 0..3 {
        float_cols.extend([
            columns::settle(ch),
            columns::peak_ratio(ch),
            columns::margin(ch),
        ]);
    }
    for i in 0..3 {
        float_cols.extend([columns::peak(i), columns::rms(i)]);
    }
    float_cols.extend([
        columns::MARGIN.to_string(),
        columns::MIN_RHO_E_M.to_string(),
    ]);
    let mut casts: Vec<Expr> = float_cols
        .iter()
        .map(|c| col(c.as_str()).strict_cast(DataType::Float64))
        .collect();
    casts.push(col(columns::CONTROLLER).strict_cast(DataType::String));
    casts.push(col(columns::STATUS).strict_cast(DataType::String));

    let mut count_cols = vec!["n".to_string()];
    let mut aggs = vec![len().cast(DataType::UInt64).alias("n")];
    for s in Status::ALL {
        let name = status_count_column(s);
        aggs.push(
            col(columns::STATUS)
                .eq(lit(s.name()))
                .sum()
                .cast(DataType::UInt64)
                .alias(name.as_str()),
        );
        count_cols.push(name);
    }
    let mut unsettled = Vec::new();
    for ch in 0..3 {
        let s = columns::settle(ch);
        let stem = format!("settle_{}", super::frame::CHANNELS[ch]);
        let n_name = format!("{stem}_n");
        aggs.push(
            col(s.as_str())
                .count()
                .cast(DataType::UInt64)
                .alias(n_name.as_str()),
        );
        aggs.push(col(s.as_str()).mean().alias(format!("{stem}_mean")));
        aggs.push(col(s.as_str()).std(1).alias(format!("{stem}_std")));
        for (q, p) in SETTLE_QUANTILES {
            aggs.push(quantile(&s, p).alias(format!("{stem}_{q}")));
        }
        aggs.push(col(s.as_str()).max().alias(format!("{stem}_max")));
        unsettled.push((col("n") - col(n_name.as_str())).alias(format!("{stem}_unsettled")));
        count_cols.push(n_name);

        let pr = columns::peak_ratio(ch);
        for (q, p) in PEAK_QUANTILES {
            aggs.push(quantile(&pr, p).alias(format!("{pr}_{q}")));
        }
        aggs.push(col(pr.as_str()).max().alias(format!("{pr}_max")));
        let m = columns::margin(ch);
        aggs.push(col(m.as_str()).min().alias(format!("{m}_min")));
    }
    for i in 0..3 {
        let p = columns::peak(i);
        for (q, pq) in PEAK_QUANTILES {
            aggs.push(quantile(&p, pq).alias(format!("{p}_{q}")));
        }
        aggs.push(col(p.as_str()).max().alias(format!("{p}_max")));
        let r = columns::rms(i);
        aggs.push(col(r.as_str()).mean().alias(format!("{r}_mean")));
    }
    aggs.push(
        col(columns::MARGIN)
            .min()
            .alias(format!("{}_min", columns::MARGIN)),
    );
    aggs.push(
        col(columns::MIN_RHO_E_M)
            .min()
            .alias(format!("{}_min", columns::MIN_RHO_E_M)),
    );

    let grouped = samples
        .clone()
        .lazy()
        .with_columns(casts)
        .group_by([col(columns::CONTROLLER)])
        .agg(aggs);
    let order = DataFrame::new(
        controllers.len(),
        vec![
            Column::new(
                columns::CONTROLLER.into(),
                controllers
                    .iter()
                    .map(String::as_str)
                    .collect::<Vec<&str>>(),
            ),
            Column::new(
                ORDER.into(),
                (0..controllers.len() as u32).collect::<Vec<u32>>(),
            ),
        ],
    )?;
    let fills: Vec<Expr> = count_cols
        .iter()
        .map(|c| col(c.as_str()).fill_null(lit(0u64)))
        .collect();
    let mut out = order
        .lazy()
        .left_join(grouped, col(columns::CONTROLLER), col(columns::CONTROLLER))
        .sort([ORDER], SortMultipleOptions::default())
        .with_columns(fills)
        .with_columns(unsettled)
        .collect()?;

    // Probabilities and exact intervals (not polars expressions).
    let n = u64s(&out, "n")?;
    let n_ok = u64s(&out, &status_count_column(Status::Ok))?;
    let n_breach = u64s(&out, &status_count_column(Status::BarrierBreached))?;
    let n_div = u64s(&out, &status_count_column(Status::Diverged))?;
    let mut extra = Vec::new();
    let failures: [(&str, Vec<u64>); 2] = [
        (
            "p_leave_funnel",
            n.iter().zip(&n_ok).map(|(n, k)| n - k).collect(),
        ),
        (
            "p_breach_or_diverge",
            n_breach.iter().zip(&n_div).map(|(a, b)| a + b).collect(),
        ),
    ];
    for (name, k) in failures {
        let ci: Vec<(f64, f64)> = k
            .iter()
            .zip(&n)
            .map(|(&k, &n)| clopper_pearson(k, n, confidence))
            .collect();
        let p: Vec<Option<f64>> = k
            .iter()
            .zip(&n)
            .map(|(&k, &n)| (n > 0).then(|| k as f64 / n as f64))
            .collect();
        extra.push(Column::new(name.into(), p));
        extra.push(Column::new(
            format!("{name}_lo").into(),
            ci.iter().map(|c| c.0).collect::<Vec<f64>>(),
        ));
        extra.push(Column::new(
            format!("{name}_hi").into(),
            ci.iter().map(|c| c.1).collect::<Vec<f64>>(),
        ));
    }
    let height = out.height();
    extra.push(Column::new(
        "n_to_estimate_1pct".into(),
        vec![samples_to_estimate(0.01, confidence); height],
    ));
    extra.push(Column::new(
        "n_to_demonstrate_1pct".into(),
        vec![samples_to_demonstrate(0.01, confidence); height],
    ));
    out.hstack_mut(&extra)?;

    let cols = summary_columns()
        .iter()
        .map(|name| nan_to_null(out.column(name)?))
        .collect::<PolarsResult<Vec<Column>>>()?;
    DataFrame::new(height, cols)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_list() {
        let c = summary_columns();
        assert_eq!(
            &c[..13],
            [
                "controller",
                "n",
                "n_ok",
                "n_bound_violated",
                "n_barrier_breached",
                "n_diverged",
                "n_infeasible_at_t0",
                "p_leave_funnel",
                "p_leave_funnel_lo",
                "p_leave_funnel_hi",
                "p_breach_or_diverge",
                "p_breach_or_diverge_lo",
                "p_breach_or_diverge_hi"
            ]
        );
        assert_eq!(
            &c[13..26],
            [
                "settle_rho_n",
                "settle_rho_unsettled",
                "settle_rho_mean",
                "settle_rho_std",
                "settle_rho_p50",
                "settle_rho_p90",
                "settle_rho_p95",
                "settle_rho_p99",
                "settle_rho_max",
                "peak_ratio_rho_p50",
                "peak_ratio_rho_p95",
                "peak_ratio_rho_max",
                "margin_rho_min"
            ]
        );
        assert_eq!(
            &c[52..56],
            [
                "peak_tau_u_p50",
                "peak_tau_u_p95",
                "peak_tau_u_max",
                "rms_tau_u_mean"
            ]
        );
        assert_eq!(
            &c[c.len() - 4..],
            [
                "margin_min",
                "min_rho_e_m_min",
                "n_to_estimate_1pct",
                "n_to_demonstrate_1pct"
            ]
        );
        assert_eq!(c.len(), 13 + 3 * 13 + 3 * 4 + 4);
        assert_eq!(c.iter().collect::<HashSet<_>>().len(), c.len());
    }
}
