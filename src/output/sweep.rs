//! A sweep directory's files (`auvmc run` of a study with `[sweep]`, `crate::analysis::sweep`),
//! as the analysis writes them and the readers read them.
//!
//! Layout of a sweep directory:
//! - `study.resolved.toml`: the study with its `[sweep]` (what `--resume` compares);
//! - `sweep.json`: status (running, interrupted, complete), points done, command line, timings;
//! - `points/<k>/`: point `k` (0-based, 4 digits; the first key varies slowest), a complete run
//!   directory (samples, summary, report.html, run.json with its requirement checks);
//! - `sweep.parquet`: one row per (point, controller) ([`sweep_table`]);
//! - `summary.md`, `report.html`.

use crate::output::meta::{RunMeta, RunStatus};
use crate::output::run_dir::{SAMPLES, SUMMARY};
use crate::output::{self, shard::Shard};
use crate::stats::{quantile_linear, RequirementCheck};
use crate::study::sweep::SweepSpec;
use crate::study::Study;
use anyhow::{Context, Result};
use polars::prelude::*;
use std::path::{Path, PathBuf};

/// The folder of the points' run directories.
pub const POINTS_DIR: &str = "points";
/// The aggregated table.
pub const SWEEP_FILE: &str = "sweep.parquet";
/// The sweep's status.
pub const SWEEP_JSON: &str = "sweep.json";

/// The run directory of point `k`.
pub fn point_dir(dir: &Path, k: usize) -> PathBuf {
    dir.join(POINTS_DIR).join(format!("{k:04}"))
}

/// `sweep.json`.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct SweepMeta {
    pub status: RunStatus,
    pub points: usize,
    pub points_done: usize,
    pub samples_per_point: u32,
    pub controllers: Vec<String>,
    /// Runs of the whole sweep: points x samples x controllers.
    pub runs: u64,
    pub command_line: Vec<String>,
    /// Wall time of this invocation [s] (a resumed sweep: of the resume).
    pub total_s: Option<f64>,
    /// Every requirement holds at every point (`None`: no requirement stated, or a shard).
    pub requirements_pass: Option<bool>,
    /// The shard of every point this directory ran (`auvmc merge` joins the shards' sweeps).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
}

impl SweepMeta {
    /// Writes `sweep.json` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        output::atomic_write(
            &dir.join(SWEEP_JSON),
            serde_json::to_string_pretty(self)?.as_bytes(),
        )
    }

    pub fn read(dir: &Path) -> Option<SweepMeta> {
        serde_json::from_str(&std::fs::read_to_string(dir.join(SWEEP_JSON)).ok()?).ok()
    }
}

/// Whether `dir` is a sweep directory (its resolved study has a `[sweep]`).
pub fn is_sweep_dir(dir: &Path) -> bool {
    dir.join(SWEEP_JSON).exists()
}

/// A sweep directory as read back.
#[derive(Debug, Clone)]
pub struct SweepData {
    pub dir: PathBuf,
    /// The sweep's study (with its `[sweep]`).
    pub study: Study,
    pub spec: SweepSpec,
    /// [`sweep_table`] of the points.
    pub table: DataFrame,
    /// Every point's requirement checks (from its run.json).
    pub checks: Vec<Vec<RequirementCheck>>,
    /// The requirement ids of [`requirement_ids`].
    pub requirement_ids: Vec<String>,
}

/// Reads a sweep directory whose points are complete (their `run.json`, `summary.parquet` and
/// `samples.parquet`).
pub fn load(dir: &Path) -> Result<SweepData> {
    let study = output::read::load_run_study(dir)?;
    let spec = study
        .sweep
        .clone()
        .with_context(|| format!("{} is not a sweep directory (no [sweep])", dir.display()))?;
    let mut checks = Vec::new();
    let mut points = Vec::new();
    for k in 0..spec.n_points() {
        let pd = point_dir(dir, k);
        let meta = RunMeta::read(&pd)
            .filter(|m| m.status == RunStatus::Complete)
            .with_context(|| {
                format!(
                    "sweep point {k} ({}) is not complete: resume with auvmc run STUDY --resume {}",
                    pd.display(),
                    dir.display()
                )
            })?;
        let summary = output::read_parquet(&pd.join(SUMMARY))?;
        // One column of one controller at a time: a point's samples are never all in memory.
        let samples = crate::stats::SampleTable::parquet(&pd.join(SAMPLES))?;
        let mut margin_q = Vec::new();
        for c in &study.controllers {
            let mut m: Vec<f64> = samples
                .f64_of(&c.name, "margin")?
                .into_iter()
                .flatten()
                .filter(|m| !m.is_nan())
                .collect();
            m.sort_by(f64::total_cmp);
            let q = |x: f64| (!m.is_empty()).then(|| quantile_linear(&m, x));
            margin_q.push((q(0.05), q(0.5)));
        }
        checks.push(meta.extra.requirements.clone().unwrap_or_default());
        points.push(PointData { summary, margin_q });
    }
    let ids = requirement_ids(&study);
    let table = sweep_table(&study, &spec, &points, &checks, &ids)?;
    Ok(SweepData {
        dir: dir.to_path_buf(),
        study,
        spec,
        table,
        checks,
        requirement_ids: ids,
    })
}

/// One point as read: its summary table and, per controller (in study order), the 5 % and 50 %
/// quantiles of the run margin.
pub struct PointData {
    pub summary: DataFrame,
    pub margin_q: Vec<(Option<f64>, Option<f64>)>,
}

/// Stable names of the study's requirements, in the order a controller's checks come in
/// ([`crate::stats::check_requirements`]): `max_p_leave_funnel`, `max_p_breach_or_diverge`,
/// `max_settling_p95_s.<ch>`.
pub fn requirement_ids(study: &Study) -> Vec<String> {
    let r = &study.requirements;
    let mut ids = Vec::new();
    if r.max_p_leave_funnel.is_some() {
        ids.push("max_p_leave_funnel".to_string());
    }
    if r.max_p_breach_or_diverge.is_some() {
        ids.push("max_p_breach_or_diverge".to_string());
    }
    for ch in crate::channels::ErrorChannel::ALL {
        if r.max_settling_p95_s[ch.index()].is_some() {
            ids.push(format!("max_settling_p95_s.{}", ch.name()));
        }
    }
    for ch in crate::channels::ErrorChannel::ALL {
        if r.max_settling_p95_bound_s[ch.index()].is_some() {
            ids.push(format!("max_settling_p95_bound_s.{}", ch.name()));
        }
    }
    for ch in crate::channels::ErrorChannel::ALL {
        if r.max_iae_p95[ch.index()].is_some() {
            ids.push(format!("max_iae_p95.{}", ch.name()));
        }
    }
    for (j, input) in ["tau_u", "tau_q", "tau_r"].iter().enumerate() {
        if r.max_peak_input_p95[j].is_some() {
            ids.push(format!("max_peak_input_p95.{input}"));
        }
    }
    ids
}

/// The checks of `controller` by requirement id (`None` where the requirement does not apply).
pub fn checks_by_id<'a>(
    checks: &'a [RequirementCheck],
    controller: &str,
    ids: &[String],
) -> Vec<Option<&'a RequirementCheck>> {
    let mine: Vec<&RequirementCheck> = checks
        .iter()
        .filter(|c| c.controller == controller)
        .collect();
    if mine.len() == ids.len() {
        mine.into_iter().map(Some).collect()
    } else {
        vec![None; ids.len()]
    }
}

/// The summary columns copied into `sweep.parquet` (see [`crate::stats::summary`]): the run and
/// status counts, both failure probabilities with their intervals, each channel's settling p50,
/// p95 and unsettled count, and the smallest margin; named by [`crate::stats::summary::col`].
pub fn copied_columns() -> Vec<String> {
    use crate::stats::summary::{col, Failure, Stat};
    let mut v = vec![col::N.to_string()];
    v.extend(crate::sim::Status::ALL.iter().map(|&s| col::count(s)));
    for f in [Failure::LeaveFunnel, Failure::BreachOrDiverge] {
        v.extend([col::p(f).to_string(), col::p_lo(f), col::p_hi(f)]);
    }
    for ch in crate::channels::ErrorChannel::ALL {
        v.extend([Stat::P50, Stat::P95, Stat::Unsettled].map(|s| col::settle(ch, s)));
    }
    v.push(col::MARGIN_MIN.to_string());
    v
}

/// `sweep.parquet`: one row per (point, controller): `point`, one column per swept key (named by
/// the key, its value at the point), `controller`, the [`copied_columns`] of the summary (counts,
/// probabilities with their Clopper-Pearson intervals at the study's confidence, settling
/// quantiles [s] and unsettled counts), `margin_p05` / `margin_p50` (quantiles of the run margin),
/// `requirements_pass` (every requirement of the controller holds at this point; null when none
/// applies), and per requirement id `<id>:value` and `<id>:pass`.
pub fn sweep_table(
    study: &Study,
    spec: &SweepSpec,
    points: &[PointData],
    checks: &[Vec<RequirementCheck>],
    ids: &[String],
) -> Result<DataFrame> {
    let controllers: Vec<String> = study.controllers.iter().map(|c| c.name.clone()).collect();
    let mut point = Vec::new();
    let mut axis: Vec<Vec<f64>> = vec![Vec::new(); spec.axes.len()];
    let mut ctrl = Vec::new();
    let names = copied_columns();
    let mut copied: Vec<Vec<Option<f64>>> = vec![Vec::new(); names.len()];
    let (mut m05, mut m50) = (Vec::new(), Vec::new());
    let mut all_pass: Vec<Option<bool>> = Vec::new();
    let mut req_v: Vec<Vec<Option<f64>>> = vec![Vec::new(); ids.len()];
    let mut req_p: Vec<Vec<Option<bool>>> = vec![Vec::new(); ids.len()];
    for (k, p) in points.iter().enumerate() {
        let values = spec.point(k);
        for (ci, c) in controllers.iter().enumerate() {
            point.push(k as u32);
            for (a, v) in axis.iter_mut().zip(&values) {
                a.push(*v);
            }
            ctrl.push(c.clone());
            for (col, name) in copied.iter_mut().zip(&names) {
                col.push(output::read::summary_value(&p.summary, c, name));
            }
            m05.push(p.margin_q[ci].0);
            m50.push(p.margin_q[ci].1);
            let mine = checks_by_id(&checks[k], c, ids);
            let applies: Vec<bool> = mine.iter().flatten().map(|c| c.pass).collect();
            all_pass.push((!applies.is_empty()).then(|| applies.iter().all(|&x| x)));
            for (i, ch) in mine.iter().enumerate() {
                req_v[i].push(ch.map(|c| c.value).filter(|v| v.is_finite()));
                req_p[i].push(ch.map(|c| c.pass));
            }
        }
    }
    let mut cols = vec![Column::new("point".into(), point)];
    for (a, v) in spec.axes.iter().zip(axis) {
        cols.push(Column::new(a.key.as_str().into(), v));
    }
    cols.push(Column::new("controller".into(), ctrl));
    for (name, v) in names.iter().zip(copied) {
        if name.starts_with("n") || name.ends_with("_unsettled") {
            let counts: Vec<Option<u32>> = v.iter().map(|x| x.map(|c| c as u32)).collect();
            cols.push(Column::new(name.as_str().into(), counts));
        } else {
            cols.push(Column::new(name.as_str().into(), v));
        }
    }
    cols.push(Column::new("margin_p05".into(), m05));
    cols.push(Column::new("margin_p50".into(), m50));
    cols.push(Column::new("requirements_pass".into(), all_pass));
    for (i, id) in ids.iter().enumerate() {
        cols.push(Column::new(format!("{id}:value").into(), req_v[i].clone()));
        cols.push(Column::new(format!("{id}:pass").into(), req_p[i].clone()));
    }
    let height = cols.first().map_or(0, Column::len);
    Ok(DataFrame::new(height, cols)?)
}

/// Where along one axis a requirement holds.
#[derive(Debug, Clone, PartialEq)]
pub enum Holds {
    /// At every swept value.
    Everywhere,
    /// At no swept value.
    Nowhere,
    /// From this value up (it fails below): the smallest value at which it holds.
    From(f64),
    /// Up to this value (it fails above): the largest value at which it holds.
    UpTo(f64),
    /// Holds and fails alternately along the axis (not monotone): the smallest and largest values
    /// at which it holds.
    NotMonotone { smallest: f64, largest: f64 },
}

/// Where a requirement holds along an axis, from its pass/fail at each value (any order).
pub fn where_holds(values: &[f64], pass: &[bool]) -> Holds {
    let mut v: Vec<(f64, bool)> = values.iter().copied().zip(pass.iter().copied()).collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let holding: Vec<f64> = v.iter().filter(|x| x.1).map(|x| x.0).collect();
    if holding.is_empty() {
        return Holds::Nowhere;
    }
    if holding.len() == v.len() {
        return Holds::Everywhere;
    }
    // The number of pass/fail changes along the sorted axis.
    let changes = v.windows(2).filter(|w| w[0].1 != w[1].1).count();
    let (smallest, largest) = (holding[0], holding[holding.len() - 1]);
    match (changes, v[0].1) {
        (1, false) => Holds::From(smallest),
        (1, true) => Holds::UpTo(largest),
        _ => Holds::NotMonotone { smallest, largest },
    }
}

impl Holds {
    /// In words, for `key`.
    pub fn describe(&self, key: &str) -> String {
        match self {
            Holds::Everywhere => "holds at every swept value".into(),
            Holds::Nowhere => "holds at no swept value".into(),
            Holds::From(v) => format!("holds for {key} >= {v} (the smallest swept value at which it holds; it fails below)"),
            Holds::UpTo(v) => format!("holds for {key} <= {v} (the largest swept value at which it holds; it fails above)"),
            Holds::NotMonotone { smallest, largest } => format!("holds between {smallest} and {largest} but not at every value in between: the curve is not monotone, so no single threshold answers (see the points table)"),
        }
    }
}

/// Per (controller, requirement id): where it holds along the one axis of a 1-D sweep (empty for a
/// 2-D sweep).
pub fn thresholds(d: &SweepData) -> Vec<(String, String, Holds)> {
    if d.spec.axes.len() != 1 {
        return Vec::new();
    }
    let values = &d.spec.axes[0].values;
    let mut out = Vec::new();
    for c in d.study.controllers.iter().map(|c| &c.name) {
        for (i, id) in d.requirement_ids.iter().enumerate() {
            let pass: Vec<Option<bool>> = d
                .checks
                .iter()
                .map(|ch| checks_by_id(ch, c, &d.requirement_ids)[i].map(|x| x.pass))
                .collect();
            if pass.iter().any(Option::is_none) {
                continue;
            }
            let pass: Vec<bool> = pass.into_iter().flatten().collect();
            out.push((c.clone(), id.clone(), where_holds(values, &pass)));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn where_holds_finds_thresholds_and_flags_non_monotone_curves() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(where_holds(&v, &[true; 4]), Holds::Everywhere);
        assert_eq!(where_holds(&v, &[false; 4]), Holds::Nowhere);
        assert_eq!(
            where_holds(&v, &[false, false, true, true]),
            Holds::From(3.0)
        );
        assert_eq!(
            where_holds(&v, &[true, false, false, false]),
            Holds::UpTo(1.0)
        );
        assert_eq!(
            where_holds(&v, &[false, true, false, true]),
            Holds::NotMonotone {
                smallest: 2.0,
                largest: 4.0
            }
        );
        // Values in any order: judged along the sorted axis.
        assert_eq!(
            where_holds(&[4.0, 1.0, 3.0, 2.0], &[true, false, true, false]),
            Holds::From(3.0)
        );
    }
}
