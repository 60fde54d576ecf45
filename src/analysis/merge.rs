//! `auvmc merge OUT_DIR SHARD_DIR...`: the shards of a study, checked against each other, made
//! into one complete run directory. The merged directory holds every shard's saved batches and is
//! aggregated by the same code as a single-machine run ([`crate::analysis::run::aggregate_run`]), so its
//! `samples.parquet` and `summary.parquet` are byte-identical to that run's.

use crate::output::meta::{Extra, RunMeta, RunStatus, ShardRecord, Timings};
use crate::output::run_dir::{saved_ranges, BATCH_DIR, SHARD_MANIFEST, STUDY_RESOLVED};
use crate::output::shard::refuse;
use crate::output::shard::{study_hash, ShardManifest};
use crate::stats::{RequirementCheck, Verdict};
use anyhow::{Context, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What a merge produced.
#[derive(Debug, Clone)]
pub struct MergeResult {
    pub dir: PathBuf,
    pub requirements: Vec<RequirementCheck>,
    /// The human summary (also saved as summary.md).
    pub summary_md: String,
    /// Shards merged (M).
    pub shards: u32,
}

impl MergeResult {
    pub fn verdict(&self) -> Verdict {
        Verdict::of(&self.requirements)
    }
}

/// A shard directory given to the merge, read and checked.
struct Given {
    dir: PathBuf,
    manifest: ShardManifest,
}

/// Samples of `[lo, hi)` covered by the saved batches `done`.
fn covered((lo, hi): (u32, u32), done: &[(u32, u32)]) -> u64 {
    let mut clipped: Vec<(u32, u32)> = done
        .iter()
        .map(|&(a, b)| (a.max(lo), b.min(hi)))
        .filter(|&(a, b)| a < b)
        .collect();
    clipped.sort();
    let (mut n, mut at) = (0u64, lo);
    for (a, b) in clipped {
        let a = a.max(at);
        if b > a {
            n += (b - a) as u64;
            at = b;
        }
    }
    n
}

/// Reads and checks the shard directories: each is a shard of one study (same study hash,
/// seed, samples, shard count, and this auvmc's version), with the ranges of its index, given
/// once, finished; and together they are every shard. The first problem is refused
/// ([`crate::output::shard::Refused`], exit 2), naming the shard directory.
fn check(shard_dirs: &[PathBuf]) -> Result<Vec<Given>> {
    if shard_dirs.is_empty() {
        refuse!("no shard directory given: auvmc merge OUT_DIR SHARD_DIR...");
    }
    let version = env!("CARGO_PKG_VERSION");
    let mut by_index: BTreeMap<u32, Given> = BTreeMap::new();
    let mut first: Option<(PathBuf, ShardManifest)> = None;
    for dir in shard_dirs {
        let name = dir.display();
        if !dir.is_dir() {
            refuse!("{name}: no such shard directory");
        }
        let Some(m) = ShardManifest::read(dir)? else {
            refuse!("{name} is not a shard directory (no {SHARD_MANIFEST}; shards are made by auvmc run STUDY --shard K/M --out DIR)");
        };
        let shard = m.shard();
        if m.auvmc_version != version {
            refuse!("{name} (shard {shard}) was run by auvmc {}, and this is auvmc {version}: merge with the auvmc that ran the shards (or rerun the shard)", m.auvmc_version);
        }
        if let Some((fd, f)) = &first {
            let differ = |what: &str, a: String, b: String| -> Result<()> {
                if a != b {
                    refuse!(
                        "{name} (shard {shard}) is not a shard of the same study as {}: its {what} is {a}, not {b}",
                        fd.display()
                    );
                }
                Ok(())
            };
            differ("seed", m.seed.to_string(), f.seed.to_string())?;
            differ(
                "sample count N",
                m.samples.to_string(),
                f.samples.to_string(),
            )?;
            differ("shard count M", m.shards.to_string(), f.shards.to_string())?;
            differ("study hash", m.study_hash.clone(), f.study_hash.clone())?;
        } else {
            first = Some((dir.clone(), m.clone()));
        }
        let expected = vec![shard.range(m.samples)];
        if m.ranges != expected {
            refuse!(
                "{name}: its ranges {:?} are not those of shard {shard} of {} samples ({:?})",
                m.ranges,
                m.samples,
                expected
            );
        }
        let study = crate::output::load_run_study(dir)
            .map_err(|e| crate::output::shard::Refused(format!("{name} (shard {shard}): {e:#}")))?;
        if study_hash(&study) != m.study_hash {
            refuse!("{name} (shard {shard}): its {STUDY_RESOLVED} is not the study its {SHARD_MANIFEST} was written for (changed since the shard ran?)");
        }
        if let Some(other) = by_index.get(&shard.index) {
            refuse!(
                "shard {shard} is given twice: {} and {name}",
                other.dir.display()
            );
        }
        let saved = covered(expected[0], &saved_ranges(dir)?);
        if !m.complete || saved < m.sample_count() {
            refuse!(
                "{name} (shard {shard}) is unfinished: {saved} of its {} samples saved; finish it with: auvmc run STUDY --resume {name}",
                m.sample_count()
            );
        }
        by_index.insert(
            shard.index,
            Given {
                dir: dir.clone(),
                manifest: m,
            },
        );
    }
    let count = first.as_ref().map_or(0, |(_, f)| f.shards);
    let missing: Vec<String> = (0..count)
        .filter(|k| !by_index.contains_key(k))
        .map(|k| k.to_string())
        .collect();
    if !missing.is_empty() {
        refuse!(
            "shard{} {} of {count} missing (given: {}); run it with auvmc run STUDY --shard K/{count} --out DIR",
            if missing.len() > 1 { "s" } else { "" },
            missing.join(", "),
            by_index
                .values()
                .map(|g| format!("{} = {}", g.manifest.shard(), g.dir.display()))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(by_index.into_values().collect())
}

/// Hard-links `from` to `to`, or copies it where a link cannot be made (another file system).
fn link_or_copy(from: &Path, to: &Path) -> Result<()> {
    if std::fs::hard_link(from, to).is_ok() {
        return Ok(());
    }
    std::fs::copy(from, to)
        .map(|_| ())
        .with_context(|| format!("copying {} to {}", from.display(), to.display()))
}

/// Merges the shard directories into the new run directory `out` (which must not exist or be
/// empty). `command_line` goes to run.json.
pub fn merge(
    out: &Path,
    shard_dirs: &[PathBuf],
    command_line: Vec<String>,
    backend: &dyn crate::backend::Backend,
) -> Result<MergeResult> {
    let t_start = Instant::now();
    let given = check(shard_dirs)?;
    if out.exists()
        && std::fs::read_dir(out)
            .with_context(|| format!("reading {}", out.display()))?
            .next()
            .is_some()
    {
        refuse!(
            "{} exists and is not empty: refusing to overwrite an earlier run (choose another OUT_DIR)",
            out.display()
        );
    }
    let first = &given[0];
    let study = crate::output::load_run_study(&first.dir)?;
    let out = crate::output::create_run_dir(Some(out), &study.output.dir, &study.name)?;
    std::fs::copy(first.dir.join(STUDY_RESOLVED), out.join(STUDY_RESOLVED))
        .with_context(|| format!("writing {}", out.join(STUDY_RESOLVED).display()))?;
    let batches = out.join(BATCH_DIR);
    std::fs::create_dir_all(&batches).with_context(|| format!("creating {}", batches.display()))?;
    let mut records = Vec::new();
    let mut events = Vec::new();
    for g in &given {
        let src = g.dir.join(BATCH_DIR);
        let (lo, hi) = g.manifest.ranges[0];
        let mut names: Vec<String> = match std::fs::read_dir(&src) {
            Ok(rd) => rd
                .filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect(),
            Err(_) => Vec::new(),
        };
        names.sort();
        for name in names {
            // samples-AAAAAAAAA-BBBBBBBBB.parquet and traces-... of the shard's own range.
            let range = name
                .strip_prefix("samples-")
                .or_else(|| name.strip_prefix("traces-"))
                .and_then(|r| r.strip_suffix(".parquet"))
                .and_then(|r| r.split_once('-'))
                .and_then(|(a, b)| Some((a.parse::<u32>().ok()?, b.parse::<u32>().ok()?)));
            let Some((a, b)) = range else { continue };
            if a < lo || b > hi {
                refuse!(
                    "{}: batch {name} lies outside the shard's samples {lo}..{hi}",
                    g.dir.display()
                );
            }
            link_or_copy(&src.join(&name), &batches.join(&name))?;
        }
        let meta = RunMeta::read(&g.dir).unwrap_or_default();
        for e in meta.extra.backend_events.iter().flatten() {
            events.push(format!("shard {}: {e}", g.manifest.shard()));
        }
        records.push(ShardRecord {
            backend: meta.backend,
            build_cpu_target: g.manifest.build_cpu_target.clone(),
            device: meta.device,
            dir: g.dir.display().to_string(),
            ranges: g.manifest.ranges.clone(),
            shard: g.manifest.shard,
            time_s: meta.timings_s.total,
        });
    }
    let distinct = |f: &dyn Fn(&ShardRecord) -> &str| -> String {
        let mut v: Vec<&str> = Vec::new();
        for r in &records {
            if !v.contains(&f(r)) {
                v.push(f(r));
            }
        }
        v.join("; ")
    };
    let source = RunMeta::read(&first.dir)
        .map(|m| m.source)
        .unwrap_or_default();
    let mut meta = RunMeta {
        auvmc_version: env!("CARGO_PKG_VERSION").to_string(),
        backend: distinct(&|r| r.backend.as_str()),
        command_line,
        controllers: study.controllers.iter().map(|c| c.name.clone()).collect(),
        device: distinct(&|r| r.device.as_str()),
        law_sha256: study.law_hashes(),
        extra: Extra {
            backend_events: Some(events),
            shards: Some(records),
            ..Extra::default()
        },
        samples: study.samples,
        seed: study.seed,
        source,
        status: RunStatus::Running,
        study: study.name.clone(),
        timings_s: Timings::default(),
    };
    meta.write(&out)?;
    let (requirements, summary_md) = super::run::aggregate_run(&out, &study, &mut meta, t_start)?;
    super::run::sobol_if_asked(&study, backend, &out, true)?;
    Ok(MergeResult {
        dir: out,
        requirements,
        summary_md,
        shards: given.len() as u32,
    })
}

#[cfg(test)]
mod tests {
    use super::covered;

    #[test]
    fn coverage_counts_each_sample_once() {
        assert_eq!(covered((0, 10), &[]), 0);
        assert_eq!(covered((0, 10), &[(0, 4), (4, 10)]), 10);
        assert_eq!(covered((5, 10), &[(0, 6), (8, 20)]), 3);
        assert_eq!(covered((0, 10), &[(0, 6), (2, 8)]), 8);
    }
}
