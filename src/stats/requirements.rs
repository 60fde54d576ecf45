//! The study's requirements judged against the outcomes, and the verdict of a run: one
//! [`Verdict::of`] used by the driver (exit code, run.json), the markdown summary and the report.

use super::frame::{columns, SampleRow};
use super::intervals::clopper_pearson;
use super::table::SampleTable;
use crate::channels::ErrorChannel;
use crate::sim::Status;
use crate::study::Study;
use polars::prelude::*;

/// One requirement evaluated for one controller.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RequirementCheck {
    pub controller: String,
    pub requirement: String,
    /// The measured value (an upper confidence limit or a quantile). JSON has no NaN: a
    /// non-finite value is saved as null and read back as NaN.
    #[serde(deserialize_with = "f64_or_nan")]
    pub value: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub limit: f64,
    pub pass: bool,
}

impl RequirementCheck {
    /// What [`RequirementCheck::value`] is, for a reader: a probability requirement's value is
    /// the upper confidence limit of the probability (with 0 failures it is still positive: it is
    /// no measured rate), a settling requirement's the 95th percentile of the settling times.
    pub fn value_name(&self) -> &'static str {
        if self.requirement.starts_with("P(") {
            "upper limit"
        } else if self.requirement.contains("one-sided upper bound") {
            "upper bound of the 95th percentile"
        } else {
            "95th percentile"
        }
    }
}

fn f64_or_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v: Option<f64> = serde::Deserialize::deserialize(d)?;
    Ok(v.unwrap_or(f64::NAN))
}

/// What a run's requirement checks add up to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The study states no requirement.
    NoneStated,
    /// Every check passes.
    Pass,
    /// This many checks fail (at least one).
    Fail { failed: usize, of: usize },
}

impl Verdict {
    /// The verdict of these checks (the one place a run is judged).
    pub fn of(checks: &[RequirementCheck]) -> Verdict {
        let failed = checks.iter().filter(|c| !c.pass).count();
        match (checks.is_empty(), failed) {
            (true, _) => Verdict::NoneStated,
            (false, 0) => Verdict::Pass,
            (false, failed) => Verdict::Fail {
                failed,
                of: checks.len(),
            },
        }
    }

    /// `None` when nothing is required, else whether everything holds.
    pub fn passed(self) -> Option<bool> {
        match self {
            Verdict::NoneStated => None,
            Verdict::Pass => Some(true),
            Verdict::Fail { .. } => Some(false),
        }
    }
}

/// What the requirements need of one controller's runs.
struct Tally {
    /// Runs.
    n: u64,
    /// Runs that left a funnel (any status but `ok`).
    left: u64,
    /// Runs that breached a barrier or diverged.
    failed: u64,
    /// Per channel with a settling requirement: every run's settling time [s], unsettled runs
    /// as infinity, sorted.
    settle: [Option<Vec<f64>>; 3],
    /// Per channel with an IAE requirement: every run's IAE, sorted (NaN as infinity).
    iae: [Option<Vec<f64>>; 3],
    /// Per input with a peak requirement: every run's peak |tau|, sorted (NaN as infinity).
    peak: [Option<Vec<f64>>; 3],
}

/// NaN as infinity: a run whose metric is not finite is the worst case.
fn nan_inf(v: f64) -> f64 {
    if v.is_nan() {
        f64::INFINITY
    } else {
        v
    }
}

/// A distribution-free upper confidence bound of the `p`-quantile from `sorted` (ascending):
/// the order statistic `X_(k)` with the smallest `k` such that `P(Binomial(n, p) <= k - 1) >=
/// confidence`, for then `P(X_(k) >= q_p) >= confidence`; with its rank `k` (1-based). `None`
/// when even `X_(n)` does not reach that confidence (too few runs).
pub fn quantile_upper_bound(sorted: &[f64], p: f64, confidence: f64) -> Option<(f64, usize)> {
    let n = sorted.len();
    if n == 0 || !(p > 0.0 && p < 1.0) {
        return None;
    }
    // ln P(Bin = j), recursively; the running ln of the CDF by log-sum-exp.
    let (lp, lq) = (p.ln(), (1.0 - p).ln());
    let mut ln_pmf = n as f64 * lq;
    let mut ln_cdf = ln_pmf;
    let target = confidence.ln();
    for k in 1..=n {
        // ln_cdf is ln P(Bin <= k - 1).
        if ln_cdf >= target {
            return Some((sorted[k - 1], k));
        }
        let j = k - 1;
        ln_pmf += ((n - j) as f64 / (j + 1) as f64).ln() + lp - lq;
        let (a, b) = if ln_cdf > ln_pmf {
            (ln_cdf, ln_pmf)
        } else {
            (ln_pmf, ln_cdf)
        };
        ln_cdf = a + (b - a).exp().ln_1p();
    }
    None
}

/// Every run's values of a metric, NaN as infinity, sorted.
fn sorted_metric(v: impl Iterator<Item = f64>) -> Vec<f64> {
    sorted(v.map(nan_inf).collect())
}

/// The study's requirements against the outcomes. Probabilities are judged by their one-sided
/// upper Clopper-Pearson limit at the study's confidence (the two-sided interval at `2c - 1`);
/// settling quantiles count unsettled runs as infinitely slow.
pub fn check_requirements(study: &Study, rows: &[SampleRow]) -> Vec<RequirementCheck> {
    let wanted = settle_wanted(study);
    judge(study, |ctrl| {
        let mine: Vec<&SampleRow> = rows.iter().filter(|r| r.controller == ctrl).collect();
        let settle = std::array::from_fn(|j| {
            wanted[j].then(|| {
                sorted(
                    mine.iter()
                        .map(|r| {
                            r.outcome.channels[j]
                                .settling_time_s
                                .unwrap_or(f64::INFINITY)
                        })
                        .collect(),
                )
            })
        });
        let (wi, wp) = (iae_wanted(study), peak_wanted(study));
        let iae = std::array::from_fn(|j| {
            wi[j].then(|| sorted_metric(mine.iter().map(|r| r.outcome.channels[j].iae)))
        });
        let peak = std::array::from_fn(|j| {
            wp[j].then(|| sorted_metric(mine.iter().map(|r| r.outcome.inputs[j].peak_abs)))
        });
        Ok(Tally {
            iae,
            peak,
            n: mine.len() as u64,
            left: mine
                .iter()
                .filter(|r| r.outcome.status.left_funnel())
                .count() as u64,
            failed: mine
                .iter()
                .filter(|r| matches!(r.outcome.status, Status::BarrierBreached | Status::Diverged))
                .count() as u64,
            settle,
        })
    })
    .expect("counting rows cannot fail")
}

/// [`check_requirements`] from a samples table, read a column at a time (the status column,
/// and the settling column of each channel with a settling requirement): the same checks as
/// from the table's rows.
pub fn check_requirements_table(
    study: &Study,
    table: &SampleTable,
) -> PolarsResult<Vec<RequirementCheck>> {
    let wanted = settle_wanted(study);
    judge(study, |ctrl| {
        let st = table.select_of(ctrl, &[columns::STATUS])?;
        let st = st.column(columns::STATUS)?.strict_cast(&DataType::String)?;
        let (mut n, mut left, mut failed) = (0u64, 0u64, 0u64);
        for v in st.str()?.iter() {
            let s = v
                .and_then(Status::from_name)
                .ok_or_else(|| polars_err!(ComputeError: "status {:?} is not a status", v))?;
            n += 1;
            left += s.left_funnel() as u64;
            failed += matches!(s, Status::BarrierBreached | Status::Diverged) as u64;
        }
        let mut settle: [Option<Vec<f64>>; 3] = [None, None, None];
        for ch in ErrorChannel::ALL {
            if wanted[ch.index()] {
                let t = table.f64_of(ctrl, &columns::settle(ch))?;
                settle[ch.index()] = Some(sorted(
                    t.into_iter().map(|v| v.unwrap_or(f64::INFINITY)).collect(),
                ));
            }
        }
        let mut iae: [Option<Vec<f64>>; 3] = Default::default();
        let mut peak: [Option<Vec<f64>>; 3] = Default::default();
        for ch in ErrorChannel::ALL {
            if iae_wanted(study)[ch.index()] {
                let v = table.f64_of(ctrl, &columns::iae(ch))?;
                iae[ch.index()] = Some(sorted_metric(
                    v.into_iter().map(|v| v.unwrap_or(f64::INFINITY)),
                ));
            }
        }
        for (j, slot) in peak.iter_mut().enumerate() {
            if peak_wanted(study)[j] {
                let v = table.f64_of(ctrl, &columns::peak(j))?;
                *slot = Some(sorted_metric(
                    v.into_iter().map(|v| v.unwrap_or(f64::INFINITY)),
                ));
            }
        }
        Ok(Tally {
            n,
            left,
            failed,
            settle,
            iae,
            peak,
        })
    })
}

fn settle_wanted(study: &Study) -> [bool; 3] {
    let r = &study.requirements;
    std::array::from_fn(|j| {
        r.max_settling_p95_s[j].is_some() || r.max_settling_p95_bound_s[j].is_some()
    })
}

fn iae_wanted(study: &Study) -> [bool; 3] {
    std::array::from_fn(|j| study.requirements.max_iae_p95[j].is_some())
}

fn peak_wanted(study: &Study) -> [bool; 3] {
    std::array::from_fn(|j| study.requirements.max_peak_input_p95[j].is_some())
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

/// The checks of every controller the requirements apply to, from its [`Tally`].
fn judge(
    study: &Study,
    mut tally_of: impl FnMut(&str) -> PolarsResult<Tally>,
) -> PolarsResult<Vec<RequirementCheck>> {
    let req = &study.requirements;
    let applies: Vec<&str> = if req.controllers.is_empty() {
        study.controllers.iter().map(|c| c.name.as_str()).collect()
    } else {
        req.controllers.iter().map(String::as_str).collect()
    };
    let conf = req.confidence;
    let upper = |k: u64, n: u64| clopper_pearson(k, n, 2.0 * conf - 1.0).1;
    let pct = (conf * 100.0).round();
    let mut out = Vec::new();
    for ctrl in study
        .controllers
        .iter()
        .map(|c| c.name.as_str())
        .filter(|c| applies.contains(c))
    {
        let Tally {
            n,
            left,
            failed,
            settle,
            iae,
            peak,
        } = tally_of(ctrl)?;
        if let Some(limit) = req.max_p_leave_funnel {
            let v = upper(left, n);
            out.push(RequirementCheck { controller: ctrl.into(), requirement: format!("P(leave funnel) < {limit} at {pct}% confidence ({left} of {n} left; one-sided upper limit)"), value: v, limit, pass: v < limit });
        }
        if let Some(limit) = req.max_p_breach_or_diverge {
            let v = upper(failed, n);
            out.push(RequirementCheck { controller: ctrl.into(), requirement: format!("P(breach or diverge) < {limit} at {pct}% confidence ({failed} of {n}; one-sided upper limit)"), value: v, limit, pass: v < limit });
        }
        for ch in ErrorChannel::ALL {
            if let (Some(limit), Some(t)) =
                (req.max_settling_p95_s[ch.index()], &settle[ch.index()])
            {
                let v = quantile_linear(t, 0.95);
                out.push(RequirementCheck {
                    controller: ctrl.into(),
                    requirement: format!(
                        "settling time of {}_e, 95th percentile (unsettled = inf) <= {limit} s",
                        ch.name()
                    ),
                    value: v,
                    limit,
                    pass: v <= limit,
                });
            }
        }
        // Quantile requirements with a confidence statement: the order-statistic upper bound of
        // the 95th percentile at `conf` must be below the limit.
        let bounded = |what: String, unit: &str, limit: f64, v: &[f64]| {
            let (value, how) = match quantile_upper_bound(v, 0.95, conf) {
                Some((x, k)) => (x, format!("order statistic {k} of {}", v.len())),
                None => (
                    f64::INFINITY,
                    format!("{} runs cannot show it: more are needed", v.len()),
                ),
            };
            RequirementCheck {
                controller: ctrl.into(),
                requirement: format!(
                    "{what}, 95th percentile < {limit}{unit} at {pct}% confidence ({how}; one-sided upper bound)"
                ),
                value,
                limit,
                pass: value < limit,
            }
        };
        for ch in ErrorChannel::ALL {
            if let (Some(limit), Some(v)) = (
                req.max_settling_p95_bound_s[ch.index()],
                &settle[ch.index()],
            ) {
                out.push(bounded(
                    format!("settling time of {}_e (unsettled = inf)", ch.name()),
                    " s",
                    limit,
                    v,
                ));
            }
        }
        for ch in ErrorChannel::ALL {
            if let (Some(limit), Some(v)) = (req.max_iae_p95[ch.index()], &iae[ch.index()]) {
                let unit = if ch.index() == 0 { " m s" } else { " rad s" };
                out.push(bounded(format!("IAE of {}_e", ch.name()), unit, limit, v));
            }
        }
        for (j, input) in ["tau_u", "tau_q", "tau_r"].iter().enumerate() {
            if let (Some(limit), Some(v)) = (req.max_peak_input_p95[j], &peak[j]) {
                let unit = if j == 0 { " N" } else { " N m" };
                out.push(bounded(format!("peak |{input}|"), unit, limit, v));
            }
        }
    }
    Ok(out)
}

/// Linear-interpolation quantile of sorted data (NaN for no data; infinities propagate): the
/// convention of [`super::QUANTILE_METHOD`].
pub fn quantile_linear(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = p * (sorted.len() - 1) as f64;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    if lo == hi || sorted[lo] == sorted[hi] {
        sorted[lo]
    } else {
        sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 95/95 order statistic against the binomial by hand: with n runs the largest value
    /// bounds the 95th percentile at 95 % when 1 - 0.95^n >= 0.95, from n = 59 (the classic
    /// count; 58 cannot); the second largest when 1 - 0.95^n - n 0.05 0.95^(n-1) >= 0.95, from n
    /// = 93 (92 cannot).
    #[test]
    fn order_statistic_bounds_of_the_95th_percentile() {
        let v = |n: usize| (1..=n).map(|i| i as f64).collect::<Vec<_>>();
        assert!(1.0 - 0.95f64.powi(59) >= 0.95 && 1.0 - 0.95f64.powi(58) < 0.95);
        assert_eq!(quantile_upper_bound(&v(58), 0.95, 0.95), None);
        assert_eq!(quantile_upper_bound(&v(59), 0.95, 0.95), Some((59.0, 59)));
        let two = |n: i32| 1.0 - 0.95f64.powi(n) - n as f64 * 0.05 * 0.95f64.powi(n - 1);
        assert!(two(92) < 0.95 && two(93) >= 0.95);
        assert_eq!(quantile_upper_bound(&v(92), 0.95, 0.95), Some((92.0, 92)));
        assert_eq!(quantile_upper_bound(&v(93), 0.95, 0.95), Some((92.0, 92)));
        // Large n: the bound's rank sits above 0.95 n by about 1.645 sqrt(n 0.05 0.95).
        let n = 100_000;
        let (_, k) = quantile_upper_bound(&v(n), 0.95, 0.95).unwrap();
        let want = 0.95 * n as f64 + 1.645 * (n as f64 * 0.05 * 0.95).sqrt();
        assert!((k as f64 - want).abs() < 3.0, "{k} vs {want}");
    }

    #[test]
    fn linear_quantiles() {
        let v = [1.0, 2.0, 3.0, 4.0, 10.0];
        assert_eq!(quantile_linear(&v, 0.5), 3.0);
        assert!((quantile_linear(&v, 0.9) - 7.6).abs() < 1e-12);
        assert_eq!(quantile_linear(&[1.0, f64::INFINITY], 0.95), f64::INFINITY);
        assert!(quantile_linear(&[], 0.5).is_nan());
    }

    fn check(pass: bool) -> RequirementCheck {
        RequirementCheck {
            controller: "a".into(),
            requirement: "r".into(),
            value: 0.1,
            limit: 0.2,
            pass,
        }
    }

    #[test]
    fn verdicts() {
        assert_eq!(Verdict::of(&[]), Verdict::NoneStated);
        assert_eq!(Verdict::of(&[]).passed(), None);
        assert_eq!(Verdict::of(&[check(true), check(true)]), Verdict::Pass);
        assert_eq!(Verdict::of(&[check(true)]).passed(), Some(true));
        let v = Verdict::of(&[check(true), check(false), check(false)]);
        assert_eq!(v, Verdict::Fail { failed: 2, of: 3 });
        assert_eq!(v.passed(), Some(false));
    }

    /// A check survives run.json, a non-finite value included (saved as null).
    #[test]
    fn checks_round_trip_through_json() {
        let mut c = check(false);
        let back: RequirementCheck =
            serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
        c.value = f64::NAN;
        let back: RequirementCheck =
            serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
        assert!(back.value.is_nan());
    }
}
