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
    /// When a replica did not reach the failure domain: what its runs support about P(event)
    /// (`p` is then null where no failing point was found: 0 would be no estimate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bound: Option<RareBound>,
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

/// What a subset simulation that stopped before the failure domain supports about P(event).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RareBound {
    /// Confidence level of `mc_upper`.
    pub confidence: f64,
    /// The plain Monte Carlo draws of level 0 (every replica's: independent) ...
    pub mc_runs: usize,
    /// ... and how many of them failed.
    pub mc_failures: usize,
    /// The one-sided upper Clopper-Pearson limit of P(event) at `confidence` from them.
    pub mc_upper: f64,
    /// The deepest intermediate level of the first replica: its threshold (score units) ...
    pub reached_threshold: Option<f64>,
    /// ... and the estimate of P(score <= that threshold), the product of the conditional
    /// probabilities of the levels up to it. The event (score < 0) lies inside that set, so
    /// P(event) is below it (an estimate, with the cov of those levels, not a confidence limit).
    pub reached: Option<f64>,
}

impl RareBound {
    /// The bound of subset simulations `results` (their levels) at `confidence`.
    pub fn of(levels_of: &[&[subset::Level]], confidence: f64) -> RareBound {
        let level0: Vec<&subset::Level> = levels_of.iter().filter_map(|l| l.first()).collect();
        let mc_runs: usize = level0.iter().map(|l| l.points).sum();
        let mc_failures: usize = level0.iter().map(|l| l.failing).sum();
        let mc_upper = crate::stats::clopper_pearson(
            mc_failures as u64,
            mc_runs as u64,
            2.0 * confidence - 1.0,
        )
        .1;
        let first = levels_of.first().copied().unwrap_or(&[]);
        // The intermediate levels: all but the last, which tests score < 0.
        let inter = &first[..first.len().saturating_sub(1)];
        let (reached_threshold, reached) = match inter.last() {
            Some(l) => (
                Some(l.threshold),
                Some(inter.iter().map(|l| l.p_conditional).product()),
            ),
            None => (None, None),
        };
        RareBound {
            confidence,
            mc_runs,
            mc_failures,
            mc_upper,
            reached_threshold,
            reached,
        }
    }

    /// One sentence: the bound, for stderr and the page.
    pub fn sentence(&self, event: &str) -> String {
        let mut s = format!(
            "P({event}) < {:.3e} at {:.0} % confidence (one-sided Clopper-Pearson upper limit from the {} plain Monte Carlo runs of level 0, {} of them failing)",
            self.mc_upper,
            100.0 * self.confidence,
            self.mc_runs,
            self.mc_failures
        );
        if let (Some(p), Some(t)) = (self.reached, self.reached_threshold) {
            s += &format!(
                "; the deepest level reached has P(score <= {t:.3e}) = {p:.3e}, a set that contains the event (an estimate, no confidence limit)"
            );
        }
        s
    }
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
    /// The quantities at which the best point lies on the edge of the search box
    /// (`|z| = z_box`): the search stopped at the box there, and what lies beyond was not tried.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub on_edge: Vec<String>,
}

impl SearchSummary {
    /// One sentence on the best point's coordinates at the edge of the box (`None`: none is).
    pub fn edge_sentence(&self, z_box: f64) -> Option<String> {
        if self.on_edge.is_empty() {
            return None;
        }
        let at: Vec<String> = self
            .on_edge
            .iter()
            .map(|q| match self.best.values.get(q) {
                Some(v) => format!("{q} = {v}"),
                None => q.clone(),
            })
            .collect();
        Some(format!(
            "the best point of {} lies on the edge of the search box (|z| = {z_box} standard deviations) at {}: the search was stopped there, and beyond it was not tried (a wider --z-box, or a wider distribution of the quantity, looks further)",
            self.method,
            at.join(", ")
        ))
    }
}

/// The names of the coordinates of `z` on the edge of the box `[-z_box, z_box]`.
pub fn on_edge(names: &[String], z: &[f64], z_box: f64) -> Vec<String> {
    names
        .iter()
        .zip(z)
        .filter(|(_, z)| z.abs() >= z_box * (1.0 - 1e-9))
        .map(|(n, _)| n.clone())
        .collect()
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
