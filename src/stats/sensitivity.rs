//! Sensitivity of key metrics to the sampled quantities: Spearman rank correlations per
//! controller.
//!
//! Spearman's rho is the Pearson correlation of the average ranks (ties share the mean of the
//! ranks they span). It is computed here directly (not with polars' `pearson_corr`) so that a
//! monotone transform gives exactly 1 and a reversed one exactly -1: the ranks and their mean are
//! exact in floating point, and `r = s_xy / sqrt(s_xx s_yy)`.

use std::collections::HashMap;

use polars::prelude::*;

use super::frame::columns;
use super::table::SampleTable;

/// The memory [B] the metric columns of one controller and their ranks may take to be kept
/// across the quantities by [`sensitivity_table`] (256 MiB: tables up to about 7.6e5 rows per
/// controller).
const KEEP_METRICS_BYTES: usize = 256 << 20;

/// The metrics correlated against every `q:` column, in output order.
pub const SENSITIVITY_METRICS: [&str; 11] = [
    "margin",
    "peak_ratio_rho",
    "peak_ratio_theta",
    "peak_ratio_psi",
    "settle_rho_s",
    "settle_theta_s",
    "settle_psi_s",
    "peak_tau_u",
    "peak_tau_q",
    "peak_tau_r",
    "iae_rho",
];

/// Fewest pairs for which a correlation is reported.
pub const MIN_PAIRS: usize = 3;

/// Average ranks (1-based) of `x`: tied values get the mean of the ranks they span. NaN sorts
/// last (callers drop NaN first).
pub fn average_ranks(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    // (value, index) pairs sorted in place: contiguous, and unstable is enough (tied values get
    // the same rank whatever their order), several times faster than sorting indices at 10^7.
    let mut p: Vec<(f64, u32)> = x.iter().enumerate().map(|(i, &v)| (v, i as u32)).collect();
    p.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let mut ranks = vec![0.0; n];
    let mut i = 0;
    while i < n {
        let mut j = i + 1;
        while j < n && p[j].0 == p[i].0 {
            j += 1;
        }
        // Positions i..j hold ranks i+1 ..= j.
        let r = (i + 1 + j) as f64 / 2.0;
        for &(_, k) in &p[i..j] {
            ranks[k as usize] = r;
        }
        i = j;
    }
    ranks
}

/// Whether each value is present (not null and not NaN).
fn present(v: &[Option<f64>]) -> Vec<bool> {
    v.iter()
        .map(|x| matches!(x, Some(a) if !a.is_nan()))
        .collect()
}

/// Average ranks of the values of `v` at the rows where `mask` holds (all present there).
fn ranks_at(v: &[Option<f64>], mask: &[bool]) -> Vec<f64> {
    let xs: Vec<f64> = v
        .iter()
        .zip(mask)
        .filter(|(_, &m)| m)
        .map(|(x, _)| x.expect("masked rows are present"))
        .collect();
    average_ranks(&xs)
}

/// Pearson correlation of two vectors of average ranks of the same `n` items; `None` when either
/// is constant.
fn rank_correlation(rx: &[f64], ry: &[f64]) -> Option<f64> {
    debug_assert_eq!(rx.len(), ry.len());
    // The ranks sum to n (n + 1) / 2 exactly, so the mean is exact.
    let mean = (rx.len() as f64 + 1.0) / 2.0;
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(ry) {
        let (dx, dy) = (a - mean, b - mean);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    if sxx == 0.0 || syy == 0.0 {
        return None;
    }
    Some((sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0))
}

/// Spearman's rho of the pairs where both values are present (not null and not NaN), and the
/// number of such pairs. `None` with fewer than [`MIN_PAIRS`] pairs or when either side is
/// constant over them.
pub fn spearman(x: &[Option<f64>], y: &[Option<f64>]) -> (Option<f64>, u64) {
    assert_eq!(x.len(), y.len(), "spearman: lengths differ");
    let mask: Vec<bool> = present(x)
        .into_iter()
        .zip(present(y))
        .map(|(a, b)| a && b)
        .collect();
    let n = mask.iter().filter(|&&m| m).count();
    if n < MIN_PAIRS {
        return (None, n as u64);
    }
    (
        rank_correlation(&ranks_at(x, &mask), &ranks_at(y, &mask)),
        n as u64,
    )
}

/// Spearman rank correlation of every `q:` column of `samples` with every metric of
/// [`SENSITIVITY_METRICS`], per controller (in the order of `controllers`), in long format:
/// `controller` (str), `quantity` (str, without `q:`), `metric` (str), `spearman` (f64, null with
/// fewer than [`MIN_PAIRS`] pairs or a constant side), `n` (u64, the pairs used: rows where either
/// value is null or NaN are dropped). Rows are ordered by controller, quantity (column order),
/// metric.
pub fn sensitivity(samples: &DataFrame, controllers: &[String]) -> PolarsResult<DataFrame> {
    sensitivity_table(&SampleTable::frame(samples.clone()), controllers)
}

/// [`sensitivity`] of a table in memory or in a Parquet file, holding two source columns and
/// their ranks at a time (one quantity, one metric), never the table; the same table as
/// [`sensitivity`].
pub fn sensitivity_table(samples: &SampleTable, controllers: &[String]) -> PolarsResult<DataFrame> {
    sensitivity_within(samples, controllers, KEEP_METRICS_BYTES)
}

/// [`sensitivity_table`], keeping a controller's metric columns and their ranks across the
/// quantities only where they take at most `keep_bytes` [B]; the table does not depend on it.
fn sensitivity_within(
    samples: &SampleTable,
    controllers: &[String],
    keep_bytes: usize,
) -> PolarsResult<DataFrame> {
    let quantities = samples.quantities()?;
    let mut out_c: Vec<&str> = Vec::new();
    let mut out_q: Vec<&str> = Vec::new();
    let mut out_m: Vec<&str> = Vec::new();
    let mut out_r: Vec<Option<f64>> = Vec::new();
    let mut out_n: Vec<u64> = Vec::new();
    // Below this size the metric columns of a controller and their ranks are kept across the
    // quantities (one read and one ranking each); above it, each is read and ranked per quantity.
    let keep_metrics = samples.height() * SENSITIVITY_METRICS.len() * 2 * 16 <= keep_bytes;
    for c in controllers {
        let mut kept: Vec<Option<Vec<Option<f64>>>> = vec![None; SENSITIVITY_METRICS.len()];
        let mut kept_ranks: Vec<HashMap<Vec<bool>, Vec<f64>>> =
            vec![HashMap::new(); SENSITIVITY_METRICS.len()];
        for q in &quantities {
            let x = samples.f64_of(c, &columns::quantity(q))?;
            let x_present = present(&x);
            // The quantity's ranks are cached by the set of rows used, so that it is ranked once
            // per distinct null pattern of the metrics (typically: all rows, or the settled ones).
            let mut x_ranks: HashMap<Vec<bool>, Vec<f64>> = HashMap::new();
            for (j, m) in SENSITIVITY_METRICS.iter().enumerate() {
                let read;
                let y = match &kept[j] {
                    Some(y) => y,
                    None => {
                        read = samples.f64_of(c, m)?;
                        if keep_metrics {
                            kept[j] = Some(read.clone());
                        }
                        &read
                    }
                };
                let mask: Vec<bool> = x_present
                    .iter()
                    .zip(present(y))
                    .map(|(a, b)| *a && b)
                    .collect();
                let n = mask.iter().filter(|&&v| v).count();
                let r = if n < MIN_PAIRS {
                    None
                } else {
                    let rx = x_ranks
                        .entry(mask.clone())
                        .or_insert_with(|| ranks_at(&x, &mask));
                    if keep_metrics {
                        let ry = kept_ranks[j]
                            .entry(mask.clone())
                            .or_insert_with(|| ranks_at(y, &mask));
                        rank_correlation(rx, ry)
                    } else {
                        rank_correlation(rx, &ranks_at(y, &mask))
                    }
                };
                out_c.push(c.as_str());
                out_q.push(q.as_str());
                out_m.push(m);
                out_r.push(r);
                out_n.push(n as u64);
            }
        }
    }
    DataFrame::new(
        out_c.len(),
        vec![
            Column::new(columns::CONTROLLER.into(), out_c),
            Column::new("quantity".into(), out_q),
            Column::new("metric".into(), out_m),
            Column::new("spearman".into(), out_r),
            Column::new("n".into(), out_n),
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn some(v: &[f64]) -> Vec<Option<f64>> {
        v.iter().copied().map(Some).collect()
    }

    #[test]
    fn metric_names_are_sample_columns() {
        let all = columns::all(&[]);
        for m in SENSITIVITY_METRICS {
            assert!(all.iter().any(|c| c == m), "{m}");
        }
    }

    /// Both ways of reading the metrics (kept across the quantities, or read again for each) give
    /// the same table, bit for bit, and the same values as [`spearman`] of the columns. Runs
    /// bigger than the budget take the second way; no test table is that big, so the budget is
    /// set to 0 here.
    #[test]
    fn reading_metrics_once_or_per_quantity_gives_the_same_table() {
        let rows = 23;
        let controller: Vec<&str> = (0..rows).map(|i| ["a", "b"][i % 2]).collect();
        let value = |k: usize, i: usize| ((k * 7 + 3) as f64 * (i as f64 + 0.5)).sin();
        let mut cols = vec![
            Column::new(columns::CONTROLLER.into(), controller),
            Column::new(
                columns::quantity("mass").into(),
                (0..rows).map(|i| value(1, i)).collect::<Vec<f64>>(),
            ),
            Column::new(
                columns::quantity("current").into(),
                (0..rows)
                    .map(|i| (i % 5 != 2).then(|| value(2, i)))
                    .collect::<Vec<Option<f64>>>(),
            ),
        ];
        for (k, m) in SENSITIVITY_METRICS.iter().enumerate() {
            // Nulls on a pattern of each metric's own, NaN in some rows, ties in others.
            let v: Vec<Option<f64>> = (0..rows)
                .map(|i| match (i + k) % 6 {
                    0 => None,
                    1 if k % 2 == 0 => Some(f64::NAN),
                    2 => Some((value(k + 3, i) * 2.0).round()),
                    _ => Some(value(k + 3, i)),
                })
                .collect();
            cols.push(Column::new((*m).into(), v));
        }
        let df = DataFrame::new(rows, cols).unwrap();
        let table = SampleTable::frame(df);
        let ctrl = vec!["a".to_string(), "b".to_string()];
        let kept = sensitivity_within(&table, &ctrl, usize::MAX).unwrap();
        let each = sensitivity_within(&table, &ctrl, 0).unwrap();
        assert_eq!(kept.shape(), (2 * 2 * SENSITIVITY_METRICS.len(), 5));
        for (x, y) in kept.columns().iter().zip(each.columns()) {
            assert!(
                x.as_materialized_series()
                    .equals_missing(y.as_materialized_series()),
                "{}: {x:?} vs {y:?}",
                x.name()
            );
        }
        let r = kept.column("spearman").unwrap().f64().unwrap();
        let n = kept.column("n").unwrap().u64().unwrap();
        let mut row = 0;
        for c in &ctrl {
            for q in ["mass", "current"] {
                let x = table.f64_of(c, &columns::quantity(q)).unwrap();
                for m in SENSITIVITY_METRICS {
                    let y = table.f64_of(c, m).unwrap();
                    let (want, pairs) = spearman(&x, &y);
                    assert_eq!(
                        (r.get(row).map(f64::to_bits), n.get(row)),
                        (want.map(f64::to_bits), Some(pairs)),
                        "{c} {q} {m}"
                    );
                    row += 1;
                }
            }
        }
        assert!(
            r.iter().flatten().count() > 30,
            "most correlations are defined"
        );
    }

    #[test]
    fn ranks_with_ties() {
        assert_eq!(
            average_ranks(&[10.0, 30.0, 20.0, 20.0, 5.0]),
            [2.0, 5.0, 3.5, 3.5, 1.0]
        );
        assert_eq!(average_ranks(&[1.0, 1.0, 1.0]), [2.0, 2.0, 2.0]);
        // NaN sorts last, and is equal to nothing, itself included.
        assert_eq!(average_ranks(&[f64::NAN, 2.0, 1.0]), [3.0, 2.0, 1.0]);
        assert!(average_ranks(&[]).is_empty());
    }

    #[test]
    fn spearman_exact_cases() {
        let x = [0.3, -1.2, 5.0, 2.2, 0.0, 7.5, 1e-9];
        let up: Vec<f64> = x.iter().map(|v: &f64| v.exp() * 3.0 + 1.0).collect();
        let down: Vec<f64> = x.iter().map(|v: &f64| -v.powi(3)).collect();
        assert_eq!(spearman(&some(&x), &some(&up)), (Some(1.0), 7));
        assert_eq!(spearman(&some(&x), &some(&down)), (Some(-1.0), 7));
        // Ties: ranks x = [1, 2.5, 2.5, 4, 5], y = [1, 3, 2, 5, 4]:
        // s_xy = 8.5, s_xx = 9.5, s_yy = 10 -> 8.5 / sqrt(95)
        let (r, n) = spearman(
            &some(&[1.0, 2.0, 2.0, 3.0, 4.0]),
            &some(&[1.0, 3.0, 2.0, 5.0, 4.0]),
        );
        assert_eq!(n, 5);
        assert!((r.unwrap() - 8.5 / 95f64.sqrt()).abs() < 1e-15);
        assert!((r.unwrap() - 0.872_081_599_3).abs() < 1e-9);
        // Constant side, too few pairs, nulls and NaN dropped.
        assert_eq!(
            spearman(&some(&[2.0; 5]), &some(&[1.0, 2.0, 3.0, 4.0, 5.0])),
            (None, 5)
        );
        assert_eq!(spearman(&some(&[1.0, 2.0]), &some(&[1.0, 2.0])), (None, 2));
        let x = [
            Some(1.0),
            None,
            Some(2.0),
            Some(3.0),
            Some(f64::NAN),
            Some(4.0),
        ];
        let y = [Some(1.0), Some(9.0), None, Some(3.0), Some(0.0), Some(2.0)];
        // Pairs (1,1), (3,3), (4,2): ranks x = [1,2,3], y = [1,3,2]; deviations [-1,0,1] and
        // [-1,1,0]: s_xy = 1, s_xx = s_yy = 2 -> 0.5
        let (r, n) = spearman(&x, &y);
        assert_eq!(n, 3);
        assert!((r.unwrap() - 0.5).abs() < 1e-15);
    }
}
