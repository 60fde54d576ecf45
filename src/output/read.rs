//! Reading a run directory back: the study, run.json, the samples, summary and sensitivity
//! tables, the traces and the requirement checks. Everything that reads a run (the report, the
//! markdown summary, `auvmc replay`, a finished run itself) goes through [`load`].
//!
//! A run directory without the aggregated tables (an interrupted run) is read from its saved
//! batches, and the summary and sensitivity are recomputed from the samples.

use super::meta::RunMeta;
use super::run_dir::{
    gather, FAILURES, FAILURE_SHIFTS, SAMPLES, SENSITIVITY, STUDY_RESOLVED, SUMMARY, TRACES,
};
use super::{read_parquet, traces::traces_from_frame};
use crate::sim::TraceRow;
use crate::stats::{self, RequirementCheck, SampleRow, SampleTable};
use crate::study::Study;
use anyhow::{Context, Result};
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Everything a run directory holds, as saved.
pub struct RunData {
    pub dir: PathBuf,
    pub study: Study,
    /// run.json (`None` when missing or unreadable).
    pub meta: Option<RunMeta>,
    /// The samples table, one row per (sample, controller); of a table of more than
    /// [`ROWS_IN_MEMORY`] rows, its first samples only (`table_rows` says how many there are, and
    /// `notes` says so).
    pub samples: DataFrame,
    /// The rows of `samples`, in table order.
    pub rows: Vec<SampleRow>,
    /// Rows of the whole samples table (more than `rows` when it was subsampled).
    pub table_rows: u64,
    /// `diverge_cause` per row (when the table has the column).
    pub diverge_causes: Vec<Option<String>>,
    pub summary: DataFrame,
    pub sensitivity: DataFrame,
    /// Why runs fail ([`stats::failures::failures_frame`]; recomputed from `rows` when the run
    /// directory has no `failures.parquet`, e.g. one written before it existed).
    pub failures: DataFrame,
    /// The quantity shifts per cause ([`stats::failures::shifts_frame`]).
    pub failure_shifts: DataFrame,
    /// Sobol' indices (`sobol.parquet`, written by `auvmc sobol STUDY --out DIR`), when present.
    pub sobol: Option<DataFrame>,
    /// Saved traces by (controller, sample).
    pub traces: BTreeMap<(String, u32), Vec<TraceRow>>,
    pub controllers: Vec<String>,
    pub quantities: Vec<String>,
    /// The requirement checks, judged from the whole samples table.
    pub requirements: Vec<RequirementCheck>,
    /// Notes about what was missing and recomputed.
    pub notes: Vec<String>,
}

impl RunData {
    /// What the run's requirement checks add up to.
    pub fn verdict(&self) -> stats::Verdict {
        stats::Verdict::of(&self.requirements)
    }

    /// Backend name and device from run.json (`unknown` when not recorded).
    pub fn backend(&self) -> (&str, &str) {
        match &self.meta {
            Some(m) => (m.backend.as_str(), m.device.as_str()),
            None => ("unknown", "unknown"),
        }
    }
}

/// The study of a run directory (its `study.resolved.toml`).
pub fn load_run_study(dir: &Path) -> Result<Study> {
    let path = dir.join(STUDY_RESOLVED);
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "reading {} (is {} a run directory?)",
            path.display(),
            dir.display()
        )
    })?;
    let name = RunMeta::read(dir)
        .map(|m| m.source)
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| path.display().to_string());
    let study = crate::study::parse_study(&text, &name)
        .with_context(|| format!("parsing {}", path.display()))?;
    Ok(study)
}

/// The column `name` as nullable f64 (`None` entries for a missing column).
pub fn col_f64(df: &DataFrame, name: &str) -> Vec<Option<f64>> {
    match df.column(name).and_then(|c| c.cast(&DataType::Float64)) {
        Ok(c) => match c.f64() {
            Ok(ca) => ca.iter().collect(),
            Err(_) => vec![None; df.height()],
        },
        Err(_) => vec![None; df.height()],
    }
}

/// The column `name` as nullable strings (`None` entries for a missing column).
pub fn col_str(df: &DataFrame, name: &str) -> Vec<Option<String>> {
    match df.column(name).and_then(|c| c.cast(&DataType::String)) {
        Ok(c) => match c.str() {
            Ok(ca) => ca.iter().map(|v| v.map(str::to_string)).collect(),
            Err(_) => vec![None; df.height()],
        },
        Err(_) => vec![None; df.height()],
    }
}

/// A value of the summary table: row of `controller`, column `name` (see
/// [`crate::stats::summary::col`] for the names).
pub fn summary_value(summary: &DataFrame, controller: &str, name: &str) -> Option<f64> {
    let ctrl = col_str(summary, stats::summary::col::CONTROLLER);
    let row = ctrl.iter().position(|c| c.as_deref() == Some(controller))?;
    col_f64(summary, name).get(row).copied().flatten()
}

/// The most rows of the samples table a reader holds in memory (about 2 KB each as a table and
/// its rows): a larger table is read a column at a time for its statistics, and its first
/// samples for the per-run plots.
pub const ROWS_IN_MEMORY: usize = 200_000;

/// Reads the run directory.
pub fn load(dir: &Path) -> Result<RunData> {
    load_with_cap(dir, ROWS_IN_MEMORY)
}

/// [`load`], holding at most `cap` rows of the samples table in memory (whole samples: rounded
/// down to a multiple of the controller count).
pub fn load_with_cap(dir: &Path, cap: usize) -> Result<RunData> {
    let study = load_run_study(dir)?;
    let meta = RunMeta::read(dir);
    let controllers: Vec<String> = study.controllers.iter().map(|c| c.name.clone()).collect();
    let mut notes = Vec::new();
    let samples_path = dir.join(SAMPLES);
    let mut table_rows = None;
    let (samples, traces_df) = if samples_path.exists() {
        let table = SampleTable::parquet(&samples_path)?;
        let per_sample = controllers.len().max(1);
        let cap = (cap / per_sample).max(1) * per_sample;
        let s = if table.height() > cap {
            // Whole samples (every controller's row of each), the first ones: the same draws
            // for every controller, a uniform subsample of the design's draws.
            notes.push(format!(
                "{} rows: the per-run plots, the worst cases and the at-sea table are drawn from the first {} samples (every controller's run of each); every count, probability, quantile, sensitivity and requirement is computed from all {} samples",
                table.height(),
                cap / per_sample,
                table.height() / per_sample,
            ));
            table.lazy()?.slice(0, cap as IdxSize).collect()?
        } else {
            read_parquet(&samples_path)?
        };
        table_rows = Some((table.height() as u64, table));
        let tp = dir.join(TRACES);
        let t = if tp.exists() {
            Some(read_parquet(&tp)?)
        } else {
            None
        };
        (s, t)
    } else {
        let (s, t) = gather(dir).with_context(|| {
            format!(
                "{} has neither {SAMPLES} nor a completed batch",
                dir.display()
            )
        })?;
        notes.push(format!(
            "{SAMPLES} is missing (interrupted run?): read {} rows from the saved batches",
            s.height()
        ));
        (s, Some(t))
    };
    let samples_len = samples.height() as u64;
    let rows = stats::outcomes_from_frame(&samples)
        .map_err(anyhow::Error::from)
        .context("reading the samples table")?;
    let diverge_causes = col_str(&samples, stats::columns::DIVERGE_CAUSE);
    let quantities = stats::quantities_of(&samples);
    // What the statistics are recomputed from when a table is missing: the whole samples table
    // (a column at a time), or the gathered batches of an interrupted run.
    let whole = match &table_rows {
        Some((_, t)) => t.clone(),
        None => SampleTable::frame(samples.clone()),
    };
    let summary = match dir.join(SUMMARY) {
        p if p.exists() && samples_path.exists() => read_parquet(&p)?,
        _ => {
            notes.push("summary recomputed from the samples".into());
            stats::summary::summarize_table(&whole, &controllers, study.requirements.confidence)?
        }
    };
    let sensitivity = match dir.join(SENSITIVITY) {
        p if p.exists() && samples_path.exists() => read_parquet(&p)?,
        _ => {
            notes.push("sensitivity recomputed from the samples".into());
            stats::sensitivity::sensitivity_table(&whole, &controllers)?
        }
    };
    let (failures, failure_shifts) = match (dir.join(FAILURES), dir.join(FAILURE_SHIFTS)) {
        (f, s) if f.exists() && s.exists() && samples_path.exists() => {
            (read_parquet(&f)?, read_parquet(&s)?)
        }
        _ if samples_len < whole.height() as u64 => {
            anyhow::bail!(
                "{} has no {FAILURES}: recomputing it from a table of {} rows needs its batches (run `auvmc merge` or finish the run)",
                dir.display(),
                whole.height()
            )
        }
        _ => {
            notes.push("failure tables recomputed from the samples".into());
            stats::failures::failure_tables(&rows, &controllers, &quantities)?
        }
    };
    let sobol = match dir.join(super::SOBOL_FILE) {
        p if p.exists() => Some(read_parquet(&p)?),
        _ => None,
    };
    let traces = match traces_df {
        Some(t) => traces_from_frame(&t)?,
        None => BTreeMap::new(),
    };
    // Judged from the saved rows, which is what the run judged (run.json's copy loses
    // infinities: JSON has none).
    let mut requirements = match (study.requirements.any(), &table_rows) {
        (false, _) => Vec::new(),
        (true, Some((_, table))) => stats::requirements::check_requirements_table(&study, table)?,
        (true, None) => stats::check_requirements(&study, &rows),
    };
    // A sequential run's probability requirements were decided by its gate (gate.json).
    crate::stats::sequential::apply_saved(dir, &mut requirements);
    Ok(RunData {
        dir: dir.to_path_buf(),
        study,
        meta,
        samples,
        rows,
        diverge_causes,
        summary,
        sensitivity,
        failures,
        failure_shifts,
        sobol,
        traces,
        controllers,
        quantities,
        requirements,
        table_rows: table_rows.map_or(samples_len, |t| t.0),
        notes,
    })
}
