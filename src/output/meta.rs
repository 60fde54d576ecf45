//! `run.json`: what ran, where, how long, and how it ended. Written by the driver at the start
//! (status `running`), on an interrupt and at the end; read by the report.
//!
//! The file is written through a JSON map, so its keys come out sorted at every level (as they
//! did when run.json was built as a map); fields are declared in that order too.

use crate::stats::RequirementCheck;
use anyhow::Result;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The file name in the run directory.
pub const RUN_JSON: &str = "run.json";

/// Where a run stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    /// Started and not finished (or killed without a chance to say so).
    #[default]
    Running,
    /// Stopped by an interrupt; the completed batches are on disk.
    Interrupted,
    /// Every sample done and every table written.
    Complete,
    /// A status this version does not know.
    #[serde(other)]
    Unknown,
}

impl RunStatus {
    pub fn name(self) -> &'static str {
        match self {
            RunStatus::Running => "running",
            RunStatus::Interrupted => "interrupted",
            RunStatus::Complete => "complete",
            RunStatus::Unknown => "unknown",
        }
    }
}

/// Wall-time spent [s], per phase (absent while running).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Timings {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub aggregate_and_write: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub draw: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub integrate: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub save_batches: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub total: Option<f64>,
}

/// What the end of a run adds.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Extra {
    /// Backend recoveries, in words (split batches, a fall-back to the CPU).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub backend_events: Option<Vec<String>>,
    /// The requirement checks of a complete run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub requirements: Option<Vec<RequirementCheck>>,
    /// `Some(None)` (JSON null): no requirement stated; `Some(Some(pass))`: the verdict. Derived
    /// from `requirements` by [`crate::stats::Verdict`]; saved for readers of the JSON.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub requirements_pass: Option<Option<bool>>,
    /// The command that resumes an interrupted run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resume: Option<String>,
    /// Samples on disk when the run was interrupted.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub samples_done: Option<u32>,
    /// A merged run (`auvmc merge`): every shard, where it ran and how long it took.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shards: Option<Vec<ShardRecord>>,
}

/// One shard of a merged run, as its directory recorded it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct ShardRecord {
    /// Backend name (`cpu`, `gpu`).
    pub backend: String,
    /// The CPU its binary was built for.
    pub build_cpu_target: String,
    /// What the backend ran on, in words.
    pub device: String,
    /// The shard directory, as given to `auvmc merge`.
    pub dir: String,
    /// Its sample ranges `[start, end)`.
    pub ranges: Vec<(u32, u32)>,
    /// K (of M shards).
    pub shard: u32,
    /// Its wall time [s] (of its last start, when it was resumed).
    pub time_s: Option<f64>,
}

/// The contents of `run.json`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct RunMeta {
    pub auvmc_version: String,
    /// Backend name: `cpu` or `gpu`.
    pub backend: String,
    pub command_line: Vec<String>,
    pub controllers: Vec<String>,
    /// What the backend ran on, in words.
    pub device: String,
    pub extra: Extra,
    /// Controller name -> SHA-256 (hex) of its law file's text, as it ran (the text itself is in
    /// `study.resolved.toml`); absent when no controller is a law file.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub law_sha256: std::collections::BTreeMap<String, String>,
    pub samples: u32,
    pub seed: u64,
    /// Where the study was read from.
    pub source: String,
    pub status: RunStatus,
    /// The study's name.
    pub study: String,
    pub timings_s: Timings,
}

impl RunMeta {
    /// Writes `dir/run.json` atomically.
    pub fn write(&self, dir: &Path) -> Result<()> {
        super::atomic_write(
            &dir.join(RUN_JSON),
            serde_json::to_string_pretty(&serde_json::to_value(self)?)?.as_bytes(),
        )
    }

    /// Reads `dir/run.json`; `None` when it is missing or unreadable.
    pub fn read(dir: &Path) -> Option<RunMeta> {
        let text = std::fs::read_to_string(dir.join(RUN_JSON)).ok()?;
        serde_json::from_str(&text).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The keys come out in the order (alphabetical) and shape of the earlier JSON-map writer.
    #[test]
    fn layout_of_a_running_and_a_complete_run() {
        let mut m = RunMeta {
            auvmc_version: "0.1.0".into(),
            backend: "cpu".into(),
            command_line: vec!["auvmc".into()],
            controllers: vec!["a".into()],
            device: "CPU".into(),
            samples: 4,
            seed: 7,
            source: "s.toml".into(),
            study: "s".into(),
            law_sha256: Default::default(),
            ..RunMeta::default()
        };
        let v: serde_json::Value = serde_json::to_value(&m).unwrap();
        let expected = serde_json::json!({
            "auvmc_version": "0.1.0", "backend": "cpu", "command_line": ["auvmc"],
            "controllers": ["a"], "device": "CPU", "extra": {}, "samples": 4, "seed": 7,
            "source": "s.toml", "status": "running", "study": "s", "timings_s": {},
        });
        assert_eq!(v, expected);
        assert_eq!(
            serde_json::to_string_pretty(&m).unwrap(),
            serde_json::to_string_pretty(&expected).unwrap()
        );
        m.status = RunStatus::Complete;
        m.extra.requirements = Some(vec![]);
        m.extra.requirements_pass = Some(None);
        m.extra.backend_events = Some(vec![]);
        m.timings_s.total = Some(1.5);
        let v: serde_json::Value = serde_json::to_value(&m).unwrap();
        assert_eq!(
            v["extra"],
            serde_json::json!({ "backend_events": [], "requirements": [], "requirements_pass": null })
        );
        assert_eq!(v["timings_s"], serde_json::json!({ "total": 1.5 }));
        let back: RunMeta = serde_json::from_value(v).unwrap();
        assert_eq!(back.status, RunStatus::Complete);
        assert_eq!(back.timings_s.total, Some(1.5));
    }

    #[test]
    fn partial_or_unknown_json_reads() {
        let m: RunMeta = serde_json::from_str(r#"{"status": "exploded", "samples": 3}"#).unwrap();
        assert_eq!(m.status, RunStatus::Unknown);
        assert_eq!(m.samples, 3);
        assert!(m.extra.requirements.is_none());
    }
}
