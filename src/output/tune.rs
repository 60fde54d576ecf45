//! The files of `auvmc tune` (its output directory), as the analysis (`crate::analysis::tune`)
//! writes them and the report reads them:
//! - `study.resolved.toml`: the study with its `[tune]` (what `--resume` compares);
//! - `tune.parquet`: one row per evaluated candidate ([`write_rows`]), rewritten after every
//!   generation (what `--resume` replays);
//! - `tune.json`: the best candidate, its training and validation estimates, the verdict, the
//!   search's settings and why it stopped ([`TuneReport`]);
//! - `tuned.toml`: the study with the best values written in (no `[tune]`);
//! - `validation/` and `baseline/`: ordinary run directories of the tuned and of the untuned
//!   controller on the same fresh samples;
//! - `report.html`.

use crate::output::{read_parquet, write_parquet};
use anyhow::Result;
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

pub const TUNE_JSON: &str = "tune.json";
pub const TUNE_PARQUET: &str = "tune.parquet";
pub const TUNED_TOML: &str = "tuned.toml";
pub const VALIDATION_DIR: &str = "validation";
pub const BASELINE_DIR: &str = "baseline";

/// Whether `dir` is the output directory of `auvmc tune`.
pub fn is_tune_dir(dir: &Path) -> bool {
    dir.join(TUNE_JSON).is_file()
}

/// One evaluated candidate (a row of `tune.parquet`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TuneRow {
    /// 0-based generation of the search.
    pub generation: u32,
    /// 0-based index within its generation.
    pub candidate: u32,
    /// The value of every tuned key, in `[tune] params` order.
    pub values: Vec<f64>,
    /// The objective on the training samples: the fraction of runs with the event, or the
    /// settling p95 [s] (`inf` when more than 5 % did not settle).
    pub objective: f64,
    /// The graded score (smaller is better) that ranks candidates of equal objective
    /// (docs/tune.md).
    pub score: f64,
    /// Training runs with the event (probability objectives) or unsettled (settling).
    pub n_fail: u32,
    /// Training runs.
    pub n: u32,
}

/// Writes `tune.parquet`: `generation`, `candidate`, one column per tuned key (named by the key),
/// `objective`, `score`, `n_fail`, `n`.
pub fn write_rows(path: &Path, keys: &[String], rows: &[TuneRow]) -> Result<()> {
    let mut cols = vec![
        Column::new(
            "generation".into(),
            rows.iter().map(|r| r.generation).collect::<Vec<u32>>(),
        ),
        Column::new(
            "candidate".into(),
            rows.iter().map(|r| r.candidate).collect::<Vec<u32>>(),
        ),
    ];
    for (j, k) in keys.iter().enumerate() {
        cols.push(Column::new(
            k.as_str().into(),
            rows.iter().map(|r| r.values[j]).collect::<Vec<f64>>(),
        ));
    }
    cols.push(Column::new(
        "objective".into(),
        rows.iter().map(|r| r.objective).collect::<Vec<f64>>(),
    ));
    cols.push(Column::new(
        "score".into(),
        rows.iter().map(|r| r.score).collect::<Vec<f64>>(),
    ));
    cols.push(Column::new(
        "n_fail".into(),
        rows.iter().map(|r| r.n_fail).collect::<Vec<u32>>(),
    ));
    cols.push(Column::new(
        "n".into(),
        rows.iter().map(|r| r.n).collect::<Vec<u32>>(),
    ));
    let df = anyhow::Context::context(DataFrame::new(rows.len(), cols), "the tune table")?;
    write_parquet(path, &df)
}

/// Reads `tune.parquet` back (the inverse of [`write_rows`]).
pub fn read_rows(path: &Path, keys: &[String]) -> Result<Vec<TuneRow>> {
    let df = read_parquet(path)?;
    let col = |name: &str| -> Result<&Column> {
        df.column(name)
            .map_err(|e| anyhow::anyhow!("{}: no column {name} ({e})", path.display()))
    };
    let u = |name: &str| -> Result<Vec<u32>> {
        Ok(col(name)?.u32()?.iter().map(|v| v.unwrap_or(0)).collect())
    };
    let f = |name: &str| -> Result<Vec<f64>> {
        Ok(col(name)?
            .f64()?
            .iter()
            .map(|v| v.unwrap_or(f64::NAN))
            .collect())
    };
    let (g, c, o, s, k, n) = (
        u("generation")?,
        u("candidate")?,
        f("objective")?,
        f("score")?,
        u("n_fail")?,
        u("n")?,
    );
    let vals: Vec<Vec<f64>> = keys.iter().map(|key| f(key)).collect::<Result<_>>()?;
    Ok((0..df.height())
        .map(|i| TuneRow {
            generation: g[i],
            candidate: c[i],
            values: vals.iter().map(|v| v[i]).collect(),
            objective: o[i],
            score: s[i],
            n_fail: k[i],
            n: n[i],
        })
        .collect())
}

/// An estimate over a set of runs: the objective and, for a probability, its two-sided
/// Clopper-Pearson interval at the study's confidence.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Estimate {
    pub value: f64,
    pub lo: Option<f64>,
    pub hi: Option<f64>,
    /// Runs with the event (or unsettled), and runs.
    pub n_fail: u64,
    pub n: u64,
}

/// A run of fixed values on the validation samples (the tuned or the study's own).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ValidationRun {
    /// Key -> value.
    pub values: BTreeMap<String, f64>,
    pub estimate: Estimate,
    /// The run directory (relative to the tune directory).
    pub dir: String,
    /// Every requirement holds on this run (`None`: none stated).
    pub requirements_pass: Option<bool>,
    pub requirements: Vec<crate::stats::RequirementCheck>,
}

/// `tune.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TuneReport {
    pub study: String,
    pub source: String,
    pub controller: String,
    pub objective: String,
    /// The tuned keys with their ranges.
    pub params: Vec<crate::study::tune::TuneParam>,
    /// Training samples per candidate, and their seed (the study's).
    pub samples: u32,
    pub seed: u64,
    /// Validation samples, and their seed (`seed + 1`, wrapping).
    pub validate: u32,
    pub validation_seed: u64,
    pub budget: usize,
    pub population: usize,
    /// CMA-ES settings in the unit box of the ranges (`z` in [-1, 1] per key).
    pub sigma0: f64,
    pub generations: usize,
    pub restarts: usize,
    pub candidates: usize,
    /// Why the search stopped.
    pub stopped: String,
    /// The best candidate (lowest objective, then lowest score; the first on a tie).
    pub best: TuneRow,
    pub best_values: BTreeMap<String, f64>,
    /// The best candidate's objective on its training samples.
    pub training: Estimate,
    /// The tuned controller on the validation samples: this decides the verdict.
    pub validation: ValidationRun,
    /// The study's own values of the keys on the same validation samples.
    pub baseline: Option<ValidationRun>,
    /// Training minus validation objective (positive: validation is worse than training said).
    pub train_minus_validation: f64,
    /// `pass`, `fail` or `none stated`: the validation run's requirements.
    pub verdict: String,
    /// Runs integrated in all (training, validation and baseline).
    pub runs: u64,
    pub backend: String,
    pub device: String,
    #[serde(default)]
    pub backend_events: Vec<String>,
    pub wall_s: f64,
}

/// `tune.json` of `dir`.
pub fn read_report(dir: &Path) -> Result<TuneReport> {
    super::search::read_json(&dir.join(TUNE_JSON))
}
