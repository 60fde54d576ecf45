//! Shards: the K-th of M disjoint parts of a study's samples, and the manifest (`shard.json`) a
//! shard directory carries so that `auvmc merge` can check what it is given.
//!
//! Shard K of M runs the samples `[floor(K*N/M), floor((K+1)*N/M))`: which samples a shard runs
//! depends only on (N, M, K), and a sample's result only on (study, seed, sample), so M shards
//! run anywhere give, merged, the run of one machine.

use crate::output::{self, run_dir::SHARD_MANIFEST};
use crate::study::Study;
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Bad input to a cluster command (a shard spec, a shard directory, a merge that cannot be
/// made): exit code 2, the message names what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Refused(pub String);

/// Returns a [`Refused`] error (as `anyhow`) with the formatted message.
macro_rules! refuse {
    ($($arg:tt)*) => {
        return Err(anyhow::Error::from($crate::output::shard::Refused(format!($($arg)*))))
    };
}
pub(crate) use refuse;

/// Shard `index` of `count` (0-based: `index` in `0..count`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// A shard, checked: `count >= 1` and `index < count`.
    pub fn new(index: u32, count: u32) -> Result<Shard> {
        if count == 0 {
            refuse!("a study cannot be cut into 0 shards (M must be at least 1)");
        }
        if index >= count {
            refuse!(
                "shard {index}/{count} does not exist: K goes from 0 to M-1 = {}",
                count - 1
            );
        }
        Ok(Shard { index, count })
    }

    /// Parses `K/M` (as `--shard` takes it).
    pub fn parse(spec: &str) -> Result<Shard> {
        let Some((k, m)) = spec.split_once('/') else {
            refuse!("--shard {spec:?}: expected K/M (e.g. 0/4, the first of four shards) or auto");
        };
        let num = |s: &str, what: &str| -> Result<u32> {
            s.trim().parse::<u32>().map_err(|_| {
                Refused(format!(
                    "--shard {spec:?}: {what} {s:?} is not a whole number (expected K/M, e.g. 0/4)"
                ))
                .into()
            })
        };
        Shard::new(num(k, "K")?, num(m, "M")?)
    }

    /// The samples `[start, end)` of this shard of `samples` (empty for no sample).
    pub fn range(&self, samples: u32) -> (u32, u32) {
        let at = |k: u32| (k as u64 * samples as u64 / self.count as u64) as u32;
        (at(self.index), at(self.index + 1))
    }

    /// Refuses a cut with more shards than samples (some shard would run nothing).
    pub fn check_fits(&self, samples: u32) -> Result<()> {
        if self.count > samples {
            refuse!(
                "{} shards for {samples} samples: some shard would run no sample (use at most {samples})",
                self.count
            );
        }
        Ok(())
    }
}

/// `--shard`: a fixed shard, or the scheduler's environment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ShardSpec {
    Fixed(Shard),
    Auto,
}

impl ShardSpec {
    /// Parses `K/M` or `auto`.
    pub fn parse(spec: &str) -> Result<ShardSpec> {
        if spec.trim() == "auto" {
            Ok(ShardSpec::Auto)
        } else {
            Ok(ShardSpec::Fixed(Shard::parse(spec)?))
        }
    }

    /// The shard, and for `auto` a line saying where it was read.
    pub fn resolve(&self, env: impl Fn(&str) -> Option<String>) -> Result<(Shard, Option<String>)> {
        match self {
            ShardSpec::Fixed(s) => Ok((*s, None)),
            ShardSpec::Auto => {
                let (s, line) = from_env(env)?;
                Ok((s, Some(line)))
            }
        }
    }
}

/// `--shard auto`: K and M from a Slurm array task (`SLURM_ARRAY_TASK_ID` minus
/// `SLURM_ARRAY_TASK_MIN`, and `SLURM_ARRAY_TASK_COUNT`), or from a Kubernetes Indexed Job
/// (`JOB_COMPLETION_INDEX`, with M from `AUVMC_SHARDS`); Slurm's when both are set. Returns the
/// shard and a line saying which variables gave it.
pub fn from_env(env: impl Fn(&str) -> Option<String>) -> Result<(Shard, String)> {
    let num = |name: &str| -> Result<Option<u32>> {
        match env(name) {
            None => Ok(None),
            Some(v) if v.trim().is_empty() => Ok(None),
            Some(v) => match v.trim().parse::<u32>() {
                Ok(n) => Ok(Some(n)),
                Err(_) => refuse!("--shard auto: {name}={v:?} is not a whole number"),
            },
        }
    };
    if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
        let Some(count) = num("SLURM_ARRAY_TASK_COUNT")? else {
            refuse!("--shard auto: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not (a Slurm older than 17.11?); pass --shard K/M");
        };
        let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
        if id < min {
            refuse!("--shard auto: SLURM_ARRAY_TASK_ID={id} is below SLURM_ARRAY_TASK_MIN={min}");
        }
        if let Some(max) = num("SLURM_ARRAY_TASK_MAX")? {
            if max.checked_sub(min).map(|d| d + 1) != Some(count) {
                refuse!("--shard auto: the array {min}-{max} has {count} tasks, not one per index (an array with a step or gaps?); use --array={}-{} or pass --shard K/M", min, min + count.saturating_sub(1));
            }
        }
        let shard = Shard::new(id - min, count)?;
        return Ok((
            shard,
            format!(
                "shard {shard} from Slurm (SLURM_ARRAY_TASK_ID={id}, SLURM_ARRAY_TASK_MIN={min}, SLURM_ARRAY_TASK_COUNT={count})"
            ),
        ));
    }
    if let Some(index) = num("JOB_COMPLETION_INDEX")? {
        let Some(count) = num("AUVMC_SHARDS")? else {
            refuse!("--shard auto: JOB_COMPLETION_INDEX is set (a Kubernetes Indexed Job) but AUVMC_SHARDS, the number of shards, is not");
        };
        let shard = Shard::new(index, count)?;
        return Ok((
            shard,
            format!(
                "shard {shard} from a Kubernetes Indexed Job (JOB_COMPLETION_INDEX={index}, AUVMC_SHARDS={count})"
            ),
        ));
    }
    refuse!("--shard auto: neither a Slurm array task (SLURM_ARRAY_TASK_ID) nor a Kubernetes Indexed Job (JOB_COMPLETION_INDEX with AUVMC_SHARDS) in the environment; pass --shard K/M")
}

/// The study as compared between shards and runs: its resolved TOML without the comment lines
/// (which say where and when it was written).
pub fn study_body(study: &Study) -> String {
    study
        .resolved_toml()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .collect::<Vec<_>>()
        .join("\n")
}

/// SHA-256 (hex) of [`study_body`]: equal for equal studies, whatever file they came from.
pub fn study_hash(study: &Study) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(study_body(study).as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// What identifies a shard: `shard.json` in the shard directory, written when the shard starts
/// (`complete: false`) and again when its last batch is saved (`complete: true`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardManifest {
    /// Always `"auvmc-shard"`.
    pub format: String,
    pub auvmc_version: String,
    /// The CPU the binary was built for ([`crate::cpu::build_target`]).
    pub build_cpu_target: String,
    /// The study's name (for people; `study_hash` is what is compared).
    pub study: String,
    /// [`study_hash`] of the shard's study.
    pub study_hash: String,
    pub seed: u64,
    /// Samples of the whole study (N).
    pub samples: u32,
    /// Shards of the whole study (M).
    pub shards: u32,
    /// This shard's index (K).
    pub shard: u32,
    /// The sample ranges `[start, end)` this shard runs.
    pub ranges: Vec<(u32, u32)>,
    /// Every sample of `ranges` is saved.
    pub complete: bool,
}

/// The manifest's `format`.
pub const FORMAT: &str = "auvmc-shard";

impl ShardManifest {
    /// The manifest of `shard` of `study`, not yet complete.
    pub fn new(study: &Study, shard: Shard) -> ShardManifest {
        ShardManifest {
            format: FORMAT.into(),
            auvmc_version: env!("CARGO_PKG_VERSION").into(),
            build_cpu_target: crate::cpu::build_target(),
            study: study.name.clone(),
            study_hash: study_hash(study),
            seed: study.seed,
            samples: study.samples,
            shards: shard.count,
            shard: shard.index,
            ranges: vec![shard.range(study.samples)],
            complete: false,
        }
    }

    /// This manifest's shard.
    pub fn shard(&self) -> Shard {
        Shard {
            index: self.shard,
            count: self.shards,
        }
    }

    /// Samples in `ranges`.
    pub fn sample_count(&self) -> u64 {
        self.ranges
            .iter()
            .map(|&(a, b)| b.saturating_sub(a) as u64)
            .sum()
    }

    /// Writes `dir/shard.json` atomically.
    pub fn write(&self, dir: &Path) -> Result<()> {
        output::atomic_write(
            &dir.join(SHARD_MANIFEST),
            serde_json::to_string_pretty(self)?.as_bytes(),
        )
    }

    /// Reads `dir/shard.json`: `Ok(None)` when there is none (not a shard directory), an error
    /// ([`Refused`]) when it cannot be read as a manifest.
    pub fn read(dir: &Path) -> Result<Option<ShardManifest>> {
        let path = dir.join(SHARD_MANIFEST);
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        match serde_json::from_str::<ShardManifest>(&text) {
            Ok(m) if m.format == FORMAT => Ok(Some(m)),
            Ok(m) => refuse!("{}: format {:?}, not {FORMAT:?}", path.display(), m.format),
            Err(e) => refuse!("{} is not a shard manifest: {e}", path.display()),
        }
    }
}

/// The shard a run in `dir` runs: `given` (from `--shard`) for a new run; for a resume, the one
/// of the directory's manifest (`given`, if any, must be the same), or none for a run that is not
/// a shard (then `--shard` is refused).
pub fn for_run(dir: &Path, given: Option<Shard>, resume: bool) -> Result<Option<Shard>> {
    if !resume {
        return Ok(given);
    }
    match (ShardManifest::read(dir)?, given) {
        (Some(m), None) => Ok(Some(m.shard())),
        (Some(m), Some(g)) if m.shard() == g => Ok(Some(g)),
        (Some(m), Some(g)) => refuse!(
            "{} is shard {} but --shard says {g}: resume a shard as the shard it is",
            dir.display(),
            m.shard()
        ),
        (None, Some(g)) => refuse!(
            "{} is not a shard directory (no {SHARD_MANIFEST}): it cannot be resumed as shard {g}",
            dir.display()
        ),
        (None, None) => Ok(None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    #[test]
    fn shards_cut_the_samples_into_disjoint_ranges_covering_all() {
        for n in [1u32, 2, 5, 20, 23, 1000, u32::MAX] {
            for m in [1u32, 2, 3, 7, 16] {
                if m > n {
                    continue;
                }
                let mut next = 0u32;
                for k in 0..m {
                    let (a, b) = Shard::new(k, m).unwrap().range(n);
                    assert_eq!(a, next, "n={n} m={m} k={k}");
                    assert!(b > a, "shard {k}/{m} of {n} is empty");
                    next = b;
                }
                assert_eq!(next, n);
            }
        }
        assert_eq!(Shard::new(1, 3).unwrap().range(20), (6, 13));
    }

    #[test]
    fn shard_specs_parse_and_refuse() {
        assert_eq!(Shard::parse("2/7").unwrap(), Shard { index: 2, count: 7 });
        assert_eq!(ShardSpec::parse("auto").unwrap(), ShardSpec::Auto);
        for bad in ["7/7", "0/0", "1", "a/3", "1/-2", ""] {
            let e = ShardSpec::parse(bad).unwrap_err();
            assert!(e.downcast_ref::<Refused>().is_some(), "{bad}: {e:#}");
        }
        assert!(Shard::new(0, 30).unwrap().check_fits(20).is_err());
        assert!(Shard::new(0, 20).unwrap().check_fits(20).is_ok());
    }

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: HashMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k| m.get(k).cloned()
    }

    #[test]
    fn auto_reads_slurm_then_kubernetes() {
        let (s, line) = from_env(env(&[
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_MIN", "3"),
            ("SLURM_ARRAY_TASK_MAX", "6"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("JOB_COMPLETION_INDEX", "0"),
            ("AUVMC_SHARDS", "9"),
        ]))
        .unwrap();
        assert_eq!(s, Shard { index: 2, count: 4 });
        assert!(
            line.contains("Slurm") && line.contains("SLURM_ARRAY_TASK_ID=5"),
            "{line}"
        );
        let (s, line) =
            from_env(env(&[("JOB_COMPLETION_INDEX", "3"), ("AUVMC_SHARDS", "4")])).unwrap();
        assert_eq!(s, Shard { index: 3, count: 4 });
        assert!(line.contains("Kubernetes"), "{line}");
        for bad in [
            env(&[]),
            env(&[("JOB_COMPLETION_INDEX", "3")]),
            env(&[("JOB_COMPLETION_INDEX", "4"), ("AUVMC_SHARDS", "4")]),
            env(&[("SLURM_ARRAY_TASK_ID", "2")]),
            env(&[
                ("SLURM_ARRAY_TASK_ID", "x"),
                ("SLURM_ARRAY_TASK_COUNT", "3"),
            ]),
            env(&[
                ("SLURM_ARRAY_TASK_ID", "4"),
                ("SLURM_ARRAY_TASK_MIN", "0"),
                ("SLURM_ARRAY_TASK_MAX", "6"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ]),
        ] {
            let e = from_env(bad).unwrap_err();
            assert!(e.downcast_ref::<Refused>().is_some(), "{e:#}");
        }
    }
}
