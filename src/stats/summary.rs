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
use super::table::SampleTable;
use crate::channels::{ErrorChannel, Input};
use crate::sim::Status;

/// The quantile convention of the summary (linear interpolation between order statistics).
pub const QUANTILE_METHOD: QuantileMethod = QuantileMethod::Linear;

/// Settling-time quantiles reported, with their p.
const SETTLE_QUANTILES: [(Stat, f64); 4] = [
    (Stat::P50, 0.5),
    (Stat::P90, 0.9),
    (Stat::P95, 0.95),
    (Stat::P99, 0.99),
];
/// Peak quantiles reported, with their p.
const PEAK_QUANTILES: [(Stat, f64); 2] = [(Stat::P50, 0.5), (Stat::P95, 0.95)];

/// A statistic of the summary table, the suffix of its column name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stat {
    /// How many runs the statistic covers (`settle_<ch>_n`: the runs that settled).
    N,
    /// `settle_<ch>_unsettled`: runs that never settled.
    Unsettled,
    Mean,
    /// Sample standard deviation (ddof 1).
    Std,
    P50,
    P90,
    P95,
    P99,
    Max,
    Min,
}

impl Stat {
    pub fn suffix(self) -> &'static str {
        match self {
            Stat::N => "n",
            Stat::Unsettled => "unsettled",
            Stat::Mean => "mean",
            Stat::Std => "std",
            Stat::P50 => "p50",
            Stat::P90 => "p90",
            Stat::P95 => "p95",
            Stat::P99 => "p99",
            Stat::Max => "max",
            Stat::Min => "min",
        }
    }
}

/// The two failure probabilities of the summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failure {
    /// Any status but ok: `p_leave_funnel`.
    LeaveFunnel,
    /// A barrier breach or a divergence: `p_breach_or_diverge`.
    BreachOrDiverge,
}

impl Failure {
    pub const ALL: [Failure; 2] = [Failure::LeaveFunnel, Failure::BreachOrDiverge];
}

/// The names of the summary table's columns: the one place they are spelled, for the producer
/// ([`summarize`]) and every reader (the markdown summary, the report).
pub mod col {
    use super::{Failure, Stat};
    use crate::channels::{ErrorChannel, Input};
    use crate::sim::Status;
    use crate::stats::frame::columns;

    pub const CONTROLLER: &str = columns::CONTROLLER;
    /// Runs of the controller.
    pub const N: &str = "n";
    /// `margin_min`: the smallest margin over every channel and run.
    pub const MARGIN_MIN: &str = "margin_min";
    /// `min_rho_e_m_min`.
    pub const MIN_RHO_E_M_MIN: &str = "min_rho_e_m_min";
    /// Samples needed to estimate a probability to +-1 % (Chernoff-Hoeffding).
    pub const N_TO_ESTIMATE_1PCT: &str = "n_to_estimate_1pct";
    /// Failure-free samples needed to show a probability below 1 %.
    pub const N_TO_DEMONSTRATE_1PCT: &str = "n_to_demonstrate_1pct";

    /// `<base>_<stat>`.
    pub fn stat(base: &str, s: Stat) -> String {
        format!("{base}_{}", s.suffix())
    }

    /// `n_<status>` (e.g. `n_barrier_breached`).
    pub fn count(s: Status) -> String {
        format!("n_{}", s.name())
    }

    /// The point estimate of a failure probability.
    pub fn p(f: Failure) -> &'static str {
        match f {
            Failure::LeaveFunnel => "p_leave_funnel",
            Failure::BreachOrDiverge => "p_breach_or_diverge",
        }
    }

    /// The lower end of its Clopper-Pearson interval.
    pub fn p_lo(f: Failure) -> String {
        format!("{}_lo", p(f))
    }

    /// The upper end of its Clopper-Pearson interval.
    pub fn p_hi(f: Failure) -> String {
        format!("{}_hi", p(f))
    }

    /// `settle_<ch>_<stat>` (over the runs that settled; `N` and `Unsettled` count runs).
    pub fn settle(ch: impl Into<ErrorChannel>, s: Stat) -> String {
        stat(&format!("settle_{}", ch.into().name()), s)
    }

    /// `peak_ratio_<ch>_<stat>`.
    pub fn peak_ratio(ch: impl Into<ErrorChannel>, s: Stat) -> String {
        stat(&columns::peak_ratio(ch), s)
    }

    /// `margin_<ch>_min`.
    pub fn margin_min(ch: impl Into<ErrorChannel>) -> String {
        stat(&columns::margin(ch), Stat::Min)
    }

    /// `peak_<input>_<stat>`.
    pub fn peak(i: impl Into<Input>, s: Stat) -> String {
        stat(&columns::peak(i), s)
    }

    /// `rms_<input>_mean`.
    pub fn rms_mean(i: impl Into<Input>) -> String {
        stat(&columns::rms(i), Stat::Mean)
    }
}

/// `n_<status>` (e.g. `n_barrier_breached`): [`col::count`].
pub fn status_count_column(s: Status) -> String {
    col::count(s)
}

/// The columns of the summary table, in order.
pub fn summary_columns() -> Vec<String> {
    let mut v = vec![col::CONTROLLER.to_string(), col::N.to_string()];
    v.extend(Status::ALL.iter().map(|&s| col::count(s)));
    for f in Failure::ALL {
        v.extend([col::p(f).to_string(), col::p_lo(f), col::p_hi(f)]);
    }
    for ch in ErrorChannel::ALL {
        v.extend(
            [Stat::N, Stat::Unsettled, Stat::Mean, Stat::Std]
                .into_iter()
                .chain(SETTLE_QUANTILES.iter().map(|&(q, _)| q))
                .chain([Stat::Max])
                .map(|s| col::settle(ch, s)),
        );
        v.extend(
            PEAK_QUANTILES
                .iter()
                .map(|&(q, _)| q)
                .chain([Stat::Max])
                .map(|s| col::peak_ratio(ch, s)),
        );
        v.push(col::margin_min(ch));
    }
    for i in Input::ALL {
        v.extend(
            PEAK_QUANTILES
                .iter()
                .map(|&(q, _)| q)
                .chain([Stat::Max])
                .map(|s| col::peak(i, s)),
        );
        v.push(col::rms_mean(i));
    }
    v.extend([
        col::MARGIN_MIN.to_string(),
        col::MIN_RHO_E_M_MIN.to_string(),
        col::N_TO_ESTIMATE_1PCT.to_string(),
        col::N_TO_DEMONSTRATE_1PCT.to_string(),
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
    summarize_table(
        &SampleTable::frame(samples.clone()),
        controllers,
        confidence,
    )
}

/// [`summarize`] of a table in memory or in a Parquet file, one source column at a time (each
/// query reads the controller column and one other, so a table of 10^7 rows is never whole in
/// memory); the same table as [`summarize`].
pub fn summarize_table(
    samples: &SampleTable,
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

    // (source column, its cast, the aggregations of it): one query each.
    let mut groups: Vec<(String, DataType, Vec<Expr>)> = Vec::new();
    let mut count_cols = vec![self::col::N.to_string()];
    let mut aggs = vec![len().cast(DataType::UInt64).alias(self::col::N)];
    for s in Status::ALL {
        let name = self::col::count(s);
        aggs.push(
            col(columns::STATUS)
                .eq(lit(s.name()))
                .sum()
                .cast(DataType::UInt64)
                .alias(name.as_str()),
        );
        count_cols.push(name);
    }
    groups.push((columns::STATUS.to_string(), DataType::String, aggs));
    let mut unsettled = Vec::new();
    for ch in ErrorChannel::ALL {
        let s = columns::settle(ch);
        let name = |st: Stat| self::col::settle(ch, st);
        let n_name = name(Stat::N);
        let mut aggs = vec![
            col(s.as_str())
                .count()
                .cast(DataType::UInt64)
                .alias(n_name.as_str()),
            col(s.as_str()).mean().alias(name(Stat::Mean)),
            col(s.as_str()).std(1).alias(name(Stat::Std)),
        ];
        for (q, p) in SETTLE_QUANTILES {
            aggs.push(quantile(&s, p).alias(name(q)));
        }
        aggs.push(col(s.as_str()).max().alias(name(Stat::Max)));
        groups.push((s.clone(), DataType::Float64, aggs));
        unsettled.push((col(self::col::N) - col(n_name.as_str())).alias(name(Stat::Unsettled)));
        count_cols.push(n_name);

        let pr = columns::peak_ratio(ch);
        let mut aggs = Vec::new();
        for (q, p) in PEAK_QUANTILES {
            aggs.push(quantile(&pr, p).alias(self::col::peak_ratio(ch, q)));
        }
        aggs.push(
            col(pr.as_str())
                .max()
                .alias(self::col::peak_ratio(ch, Stat::Max)),
        );
        groups.push((pr, DataType::Float64, aggs));
        let m = columns::margin(ch);
        let aggs = vec![col(m.as_str()).min().alias(self::col::margin_min(ch))];
        groups.push((m, DataType::Float64, aggs));
    }
    for i in Input::ALL {
        let p = columns::peak(i);
        let mut aggs = Vec::new();
        for (q, pq) in PEAK_QUANTILES {
            aggs.push(quantile(&p, pq).alias(self::col::peak(i, q)));
        }
        aggs.push(col(p.as_str()).max().alias(self::col::peak(i, Stat::Max)));
        groups.push((p, DataType::Float64, aggs));
        let r = columns::rms(i);
        let aggs = vec![col(r.as_str()).mean().alias(self::col::rms_mean(i))];
        groups.push((r, DataType::Float64, aggs));
    }
    groups.push((
        columns::MARGIN.to_string(),
        DataType::Float64,
        vec![col(columns::MARGIN).min().alias(self::col::MARGIN_MIN)],
    ));
    groups.push((
        columns::MIN_RHO_E_M.to_string(),
        DataType::Float64,
        vec![col(columns::MIN_RHO_E_M)
            .min()
            .alias(self::col::MIN_RHO_E_M_MIN)],
    ));

    let fills: Vec<Expr> = count_cols
        .iter()
        .map(|c| col(c.as_str()).fill_null(lit(0u64)))
        .collect();
    // Memory: polars evaluates the aggregations of one query in parallel, each quantile on its
    // own copy of the column, and a group-by holds more (measured at 10^7 rows, one controller:
    // a quantile 725 MB and a standard deviation 728 MB in a group-by, 275 MB each over the
    // controller's rows alone). So each source column is read once per controller (its rows
    // only), in one chunk (sums and means then do not depend on how the file was cut into
    // chunks or on the thread count), and its statistics are evaluated one at a time.
    let mut out: Option<DataFrame> = None;
    for c in controllers {
        let mut parts = vec![Column::new(columns::CONTROLLER.into(), [c.as_str()])];
        for (source, dtype, aggs) in &groups {
            let mut values = samples.select_of(c, &[source.as_str()])?;
            values.rechunk_mut();
            let values = values
                .lazy()
                .select([col(source.as_str()).strict_cast(dtype.clone())])
                .collect()?;
            // The status counts are cheap (one pass each): evaluated together.
            let per_query: Vec<Vec<Expr>> = if *dtype == DataType::Float64 {
                aggs.iter().map(|a| vec![a.clone()]).collect()
            } else {
                vec![aggs.clone()]
            };
            for aggs in per_query {
                let one = values.clone().lazy().select(aggs).collect()?;
                parts.extend(one.columns().iter().cloned());
            }
        }
        let row = DataFrame::new(1, parts)?;
        match out.as_mut() {
            Some(o) => {
                o.vstack_mut(&row)?;
            }
            None => out = Some(row),
        }
    }
    let mut out = match out {
        Some(o) => o
            .lazy()
            .with_columns(fills)
            .with_columns(unsettled)
            .collect()?,
        None => polars_bail!(NoData: "no controller to summarize"),
    };

    // Probabilities and exact intervals (not polars expressions).
    let n = u64s(&out, self::col::N)?;
    let n_ok = u64s(&out, &self::col::count(Status::Ok))?;
    let n_breach = u64s(&out, &self::col::count(Status::BarrierBreached))?;
    let n_div = u64s(&out, &self::col::count(Status::Diverged))?;
    let mut extra = Vec::new();
    let failures: [(Failure, Vec<u64>); 2] = [
        (
            Failure::LeaveFunnel,
            n.iter().zip(&n_ok).map(|(n, k)| n - k).collect(),
        ),
        (
            Failure::BreachOrDiverge,
            n_breach.iter().zip(&n_div).map(|(a, b)| a + b).collect(),
        ),
    ];
    for (f, k) in failures {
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
        extra.push(Column::new(self::col::p(f).into(), p));
        extra.push(Column::new(
            self::col::p_lo(f).into(),
            ci.iter().map(|c| c.0).collect::<Vec<f64>>(),
        ));
        extra.push(Column::new(
            self::col::p_hi(f).into(),
            ci.iter().map(|c| c.1).collect::<Vec<f64>>(),
        ));
    }
    let height = out.height();
    extra.push(Column::new(
        self::col::N_TO_ESTIMATE_1PCT.into(),
        vec![samples_to_estimate(0.01, confidence); height],
    ));
    extra.push(Column::new(
        self::col::N_TO_DEMONSTRATE_1PCT.into(),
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
