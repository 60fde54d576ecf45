//! The files of `auvmc rare` and `auvmc falsify` (their output directory): `rare.json`,
//! `falsify.json` and the best point's pinned study `best/study.resolved.toml`, as written by the
//! analyses (`crate::analysis::{rare, falsify}`) and read by the report.

use crate::rare::subset::{self, PlainMc};
use crate::rare::{nan_if_null, Event};
use anyhow::{Context, Result};
use std::path::Path;

/// What `auvmc rare` writes.
pub const RARE_JSON: &str = "rare.json";
/// What `auvmc falsify` writes.
pub const FALSIFY_JSON: &str = "falsify.json";
/// The folder of the falsification's best point (its pinned study).
pub const BEST_DIR: &str = "best";
/// The sample index every searched point is integrated as (and replayed as: sample 1 of its
/// pinned study).
pub const POINT_SAMPLE: u32 = 1;

/// Whether `dir` holds the results of `auvmc rare` or `auvmc falsify`.
pub fn present(dir: &Path) -> bool {
    dir.join(RARE_JSON).is_file() || dir.join(FALSIFY_JSON).is_file()
}

/// `rare.json` of `dir`.
pub fn read_rare(dir: &Path) -> Result<RareReport> {
    read_json(&dir.join(RARE_JSON))
}

/// `falsify.json` of `dir`.
pub fn read_falsify(dir: &Path) -> Result<FalsifyReport> {
    read_json(&dir.join(FALSIFY_JSON))
}

/// A JSON file of the output directory, parsed.
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// A failing (or best) point as reported.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct PointReport {
    /// Quantity name -> value.
    pub values: std::collections::BTreeMap<String, f64>,
    /// The standard-normal coordinates.
    pub z: Vec<f64>,
    #[serde(deserialize_with = "nan_if_null")]
    pub score: f64,
    pub status: String,
    /// Time [s] the run stopped early, if it did.
    pub event_time_s: Option<f64>,
    /// The pinned study folder (when written), and the commands that reproduce the point.
    pub pinned: Option<String>,
    pub replay: Option<String>,
    pub run: Option<String>,
}

/// What `auvmc rare` writes in rare.json.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct RareReport {
    pub study: String,
    pub source: String,
    pub controller: String,
    pub event: Event,
    pub seed: u64,
    pub p0: f64,
    pub per_level: usize,
    pub quantities: Vec<String>,
    /// The estimate of P(event).
    #[serde(deserialize_with = "nan_if_null")]
    pub p: f64,
    /// Its coefficient of variation, from the lineages of the levels (`rare::subset`: it sees
    /// the correlation along the chains, between chains of common descent and between levels).
    #[serde(deserialize_with = "nan_if_null")]
    pub cov: f64,
    /// Au and Beck's cov (levels uncorrelated), measured below the real scatter.
    #[serde(deserialize_with = "nan_if_null")]
    pub cov_au_beck: f64,
    /// Au and Beck's with fully correlated levels (an upper bound).
    #[serde(deserialize_with = "nan_if_null")]
    pub cov_upper: f64,
    /// Distinct level-0 ancestors of the first replica's last level (the clusters `cov` is
    /// estimated from).
    pub lineages: usize,
    /// What makes the estimate or its cov doubtful (every replica's, prefixed by its seed when
    /// there are several): low Metropolis acceptance, thresholds tied by a plateau of the score,
    /// few lineages, no convergence. Empty when nothing is.
    pub warnings: Vec<String>,
    /// With `--replicas 2` or more: the cov of the mean measured from the replicas' scatter
    /// (`sd / sqrt(replicas) / mean`), which sees what the Au-Beck formula does not.
    pub cov_between_replicas: Option<f64>,
    /// Simulations used (all replicas).
    pub runs: usize,
    /// Whether the last level of every replica reached the failure domain.
    pub converged: bool,
    /// Every replica; `p`, `cov` and `cov_upper` above are those of their mean.
    pub replicas: Vec<Replica>,
    /// The levels and thresholds of the first replica.
    pub levels: Vec<subset::Level>,
    /// The thresholds of the intermediate levels, in order (score units).
    pub thresholds: Vec<f64>,
    /// Plain Monte Carlo at the same number of runs and this p.
    pub plain_mc: PlainMc,
    /// Distinct failing points of the last level.
    pub failures_found: usize,
    /// The most severe failing points (lowest score first); the first `pinned` have a pinned
    /// study that reproduces them.
    pub failures: Vec<PointReport>,
    pub backend: String,
    pub device: String,
    /// What the backend's recovery did (a batch split to fit the device, the move to the CPU
    /// reference path after a device failure), in order, also said on stderr; empty when every
    /// batch ran on `backend` as asked.
    #[serde(default)]
    pub backend_events: Vec<String>,
    pub wall_s: f64,
}

/// One independent subset simulation of `auvmc rare --replicas K`.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Replica {
    pub seed: u64,
    #[serde(deserialize_with = "nan_if_null")]
    pub p: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub cov: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub cov_au_beck: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub cov_upper: f64,
    pub runs: usize,
    pub levels: usize,
    pub lineages: usize,
    pub converged: bool,
}

/// One search's summary in falsify.json.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct SearchSummary {
    pub method: String,
    pub evaluations: usize,
    pub generations: usize,
    pub restarts: usize,
    /// Simulations up to and including the first failing one.
    pub first_failure: Option<usize>,
    pub best: PointReport,
    pub best_score_per_generation: Vec<f64>,
}

/// What `auvmc falsify` writes in falsify.json.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct FalsifyReport {
    pub study: String,
    pub source: String,
    pub controller: String,
    pub event: Event,
    pub seed: u64,
    pub budget: usize,
    pub population: usize,
    pub z_box: f64,
    pub quantities: Vec<String>,
    pub cmaes: SearchSummary,
    pub random_search: Option<SearchSummary>,
    pub backend: String,
    pub device: String,
    /// What the backend's recovery did (a batch split to fit the device, the move to the CPU
    /// reference path after a device failure), in order, also said on stderr; empty when every
    /// batch ran on `backend` as asked.
    #[serde(default)]
    pub backend_events: Vec<String>,
    pub wall_s: f64,
}
