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
        Ok(Tally {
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
        Ok(Tally {
            n,
            left,
            failed,
            settle,
        })
    })
}

fn settle_wanted(study: &Study) -> [bool; 3] {
    std::array::from_fn(|j| study.requirements.max_settling_p95_s[j].is_some())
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
