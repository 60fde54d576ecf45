//! `auvmc slurm`: the two batch scripts that run a study on a Slurm cluster, an array job with
//! one task per shard (`shards.sbatch`, each task `auvmc run --shard auto`) and the merge
//! (`merge.sbatch`), and their submission with `sbatch` (the merge `afterok` on the array).
//!
//! Layout of the job directory DIR: `study.toml` (the study, every default filled in),
//! `shards.sbatch`, `merge.sbatch`, `shards/shard-K/` (the shard directories), `logs/`, and
//! `merged/` (the merged run directory, once the merge job has run).

use super::{refuse, shell_quote, Refused};
use crate::study::Study;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// The study file in the job directory.
pub const STUDY_FILE: &str = "study.toml";
/// The array job script.
pub const SHARDS_SBATCH: &str = "shards.sbatch";
/// The merge job script.
pub const MERGE_SBATCH: &str = "merge.sbatch";
/// The folder of shard directories (`shard-K`).
pub const SHARDS_DIR: &str = "shards";
/// The merged run directory.
pub const MERGED_DIR: &str = "merged";
/// The jobs' standard output and error.
pub const LOGS_DIR: &str = "logs";

/// How to run the study on Slurm (the flags of `auvmc slurm`).
#[derive(Debug, Clone)]
pub struct SlurmOptions {
    /// M.
    pub shards: u32,
    /// The job directory (on a file system the compute nodes share).
    pub out: PathBuf,
    pub partition: Option<String>,
    /// Wall-time limit of each job (Slurm's `--time`: `HH:MM:SS`, `MM`, `D-HH:MM:SS`, ...).
    pub time: Option<String>,
    pub gpus_per_task: Option<u32>,
    pub cpus_per_task: Option<u32>,
    /// Slurm's `--account` of both jobs (most clusters require one).
    pub account: Option<String>,
    /// Slurm's `--qos` of both jobs.
    pub qos: Option<String>,
    /// Slurm's `--mem` (memory per node, e.g. `16G`) of both jobs.
    pub mem: Option<String>,
    /// Further `#SBATCH` lines of both jobs, each one option as sbatch takes it (e.g.
    /// `--constraint=a100`), written after the others.
    pub extra: Vec<String>,
    /// `--backend` of the shard runs (`auto`, `gpu`, `cpu`).
    pub backend: String,
    /// The auvmc binary the jobs run (must be reachable from the compute nodes).
    pub auvmc: PathBuf,
}

/// What `write_jobs` wrote.
#[derive(Debug, Clone)]
pub struct SlurmJobs {
    /// The job directory (absolute).
    pub dir: PathBuf,
    pub shards_sbatch: PathBuf,
    pub merge_sbatch: PathBuf,
    pub merged: PathBuf,
    pub shards: u32,
}

/// The job ids `sbatch` gave.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Submitted {
    pub shards_job: String,
    pub merge_job: String,
}

/// A value for an `#SBATCH` line: one word, nothing a shell or Slurm would read as more.
fn sbatch_word(flag: &str, v: &str) -> Result<()> {
    if v.is_empty()
        || !v
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_.,:+".contains(&b))
    {
        refuse!("{flag} {v:?}: expected one word of letters, digits and - _ . , : +");
    }
    Ok(())
}

/// Slurm's time formats: `M`, `M:S`, `H:M:S`, `D-H`, `D-H:M`, `D-H:M:S` (digits only).
fn check_time(t: &str) -> Result<()> {
    let (days, rest) = match t.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, t),
    };
    let parts: Vec<&str> = rest.split(':').collect();
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    let ok = days.is_none_or(digits)
        && parts.iter().all(|p| digits(p))
        && parts.len() <= 3
        && (days.is_none() || !parts.is_empty());
    if !ok {
        return Err(Refused(format!(
            "--time {t:?}: expected HH:MM:SS (or MM, MM:SS, D-HH, D-HH:MM, D-HH:MM:SS)"
        ))
        .into());
    }
    Ok(())
}

/// The job name: `auvmc-` and the study name, in letters, digits, `-` and `_`.
fn job_name(study: &Study) -> String {
    let safe: String = study
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("auvmc-{safe}")
}

/// The directory of shard `k` in the job directory `dir`.
pub fn shard_dir(dir: &Path, k: u32) -> PathBuf {
    dir.join(SHARDS_DIR).join(format!("shard-{k}"))
}

/// The `#SBATCH` lines both jobs share: account, QOS, memory, then the extra lines.
fn common_lines(o: &SlurmOptions) -> String {
    let mut s = String::new();
    if let Some(a) = &o.account {
        s += &format!("#SBATCH --account={a}\n");
    }
    if let Some(q) = &o.qos {
        s += &format!("#SBATCH --qos={q}\n");
    }
    if let Some(m) = &o.mem {
        s += &format!("#SBATCH --mem={m}\n");
    }
    for e in &o.extra {
        s += &format!("#SBATCH {e}\n");
    }
    s
}

/// An extra `#SBATCH` line: one sbatch option (`--name` or `--name=value`, or a short `-x`
/// form), on one line, with no shell or comment characters that could end it early.
fn check_extra(e: &str) -> Result<()> {
    let ok = e.starts_with('-')
        && e.len() > 1
        && e.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_.,:+=/%@ ".contains(&b))
        && !e.contains("  ");
    if !ok {
        refuse!(
            "--sbatch {e:?}: expected one sbatch option such as --constraint=a100 (letters, digits, - _ . , : + = / % @ and single spaces)"
        );
    }
    Ok(())
}

/// The text of `shards.sbatch`.
fn shards_script(study: &Study, o: &SlurmOptions, dir: &Path) -> String {
    let q = |p: &Path| shell_quote(&p.display().to_string());
    let mut s = String::from("#!/bin/bash\n");
    s += &format!(
        "# Written by auvmc slurm: study {:?} ({} samples, seed {}) in {} shards, one per array\n\
         # task; each task runs its shard (auvmc run --shard auto) into shards/shard-K and\n\
         # resumes it when the task is started again (requeue, preemption).\n",
        study.name, study.samples, study.seed, o.shards
    );
    s += &format!("#SBATCH --job-name={}\n", job_name(study));
    s += &format!("#SBATCH --array=0-{}\n", o.shards - 1);
    s += &format!(
        "#SBATCH --output={}\n",
        dir.join(LOGS_DIR).join("shard-%a.log").display()
    );
    s += "#SBATCH --open-mode=append\n#SBATCH --ntasks=1\n";
    if let Some(p) = &o.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    if let Some(t) = &o.time {
        s += &format!("#SBATCH --time={t}\n");
    }
    if let Some(c) = o.cpus_per_task {
        s += &format!("#SBATCH --cpus-per-task={c}\n");
    }
    if let Some(g) = o.gpus_per_task {
        s += &format!("#SBATCH --gpus-per-task={g}\n");
    }
    s += &common_lines(o);
    s += "set -euo pipefail\n";
    s += &format!("AUVMC={}\n", q(&o.auvmc));
    s += &format!("STUDY={}\n", q(&dir.join(STUDY_FILE)));
    s += &format!(
        "SHARD={}/shard-\"$SLURM_ARRAY_TASK_ID\"\n",
        q(&dir.join(SHARDS_DIR))
    );
    s += "# As many threads as CPUs given to the task (all of the node's otherwise).\n";
    s += "THREADS=${SLURM_CPUS_PER_TASK:+--threads $SLURM_CPUS_PER_TASK}\n";
    // A sweep shard directory has sweep.json (its points hold the shard.json files).
    s += "if [ -e \"$SHARD/shard.json\" ] || [ -e \"$SHARD/sweep.json\" ]; then\n";
    s += &format!(
        "  exec \"$AUVMC\" run \"$STUDY\" --shard auto --resume \"$SHARD\" --backend {} --quiet $THREADS\n",
        o.backend
    );
    s += "else\n";
    s += &format!(
        "  exec \"$AUVMC\" run \"$STUDY\" --shard auto --out \"$SHARD\" --backend {} --quiet $THREADS\n",
        o.backend
    );
    s += "fi\n";
    s
}

/// The text of `merge.sbatch`.
fn merge_script(study: &Study, o: &SlurmOptions, dir: &Path) -> String {
    let q = |p: &Path| shell_quote(&p.display().to_string());
    let mut s = String::from("#!/bin/bash\n");
    s += &format!(
        "# Written by auvmc slurm: merges the {} shards of study {:?} into merged/ (submitted\n\
         # with --dependency=afterok on the array job). Exit 1: a requirement of the study fails.\n",
        o.shards, study.name
    );
    s += &format!("#SBATCH --job-name={}-merge\n", job_name(study));
    s += &format!(
        "#SBATCH --output={}\n",
        dir.join(LOGS_DIR).join("merge.log").display()
    );
    s += "#SBATCH --ntasks=1\n";
    if let Some(p) = &o.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    if let Some(t) = &o.time {
        s += &format!("#SBATCH --time={t}\n");
    }
    s += &common_lines(o);
    s += "set -euo pipefail\n";
    s += &format!("exec {} merge {}", q(&o.auvmc), q(&dir.join(MERGED_DIR)));
    for k in 0..o.shards {
        s += &format!(" \\\n  {}", q(&shard_dir(dir, k)));
    }
    s += "\n";
    s
}

/// Writes the job directory: `study.toml`, `shards.sbatch`, `merge.sbatch`, `logs/`. Refuses
/// (exit 2) bad flags and a directory that already holds a shard or a merged run; one whose
/// scripts were written and never ran is written over.
pub fn write_jobs(study: &Study, o: &SlurmOptions) -> Result<SlurmJobs> {
    super::shard::Shard::new(0, o.shards)?.check_fits(study.samples)?;
    if let Some(p) = &o.partition {
        sbatch_word("--partition", p)?;
    }
    if let Some(t) = &o.time {
        check_time(t)?;
    }
    if o.cpus_per_task == Some(0) {
        refuse!("--cpus-per-task 0: a task needs at least one CPU");
    }
    if o.gpus_per_task == Some(0) {
        refuse!("--gpus-per-task 0: leave the flag out for CPU-only tasks");
    }
    sbatch_word("--backend", &o.backend)?;
    for (flag, v) in [
        ("--account", &o.account),
        ("--qos", &o.qos),
        ("--mem", &o.mem),
    ] {
        if let Some(v) = v {
            sbatch_word(flag, v)?;
        }
    }
    for e in &o.extra {
        check_extra(e)?;
    }
    // A job directory whose scripts were written but never ran (an empty shards/, no merged/)
    // is written again; one where a shard or the merge has started holds an earlier run.
    let merged = o.out.join(MERGED_DIR);
    if merged.exists() {
        refuse!(
            "{} exists: {} holds an earlier run (choose another --out)",
            merged.display(),
            o.out.display()
        );
    }
    let shards = o.out.join(SHARDS_DIR);
    if shards.exists()
        && std::fs::read_dir(&shards)
            .with_context(|| format!("reading {}", shards.display()))?
            .next()
            .is_some()
    {
        refuse!(
            "{} is not empty: {} holds an earlier run whose shards have started (choose another --out)",
            shards.display(),
            o.out.display()
        );
    }
    std::fs::create_dir_all(o.out.join(LOGS_DIR))
        .with_context(|| format!("creating {}", o.out.join(LOGS_DIR).display()))?;
    std::fs::create_dir_all(o.out.join(SHARDS_DIR))
        .with_context(|| format!("creating {}", o.out.join(SHARDS_DIR).display()))?;
    let dir =
        std::fs::canonicalize(&o.out).with_context(|| format!("resolving {}", o.out.display()))?;
    crate::output::atomic_write(&dir.join(STUDY_FILE), study.resolved_toml().as_bytes())?;
    let shards_sbatch = dir.join(SHARDS_SBATCH);
    let merge_sbatch = dir.join(MERGE_SBATCH);
    crate::output::atomic_write(&shards_sbatch, shards_script(study, o, &dir).as_bytes())?;
    crate::output::atomic_write(&merge_sbatch, merge_script(study, o, &dir).as_bytes())?;
    Ok(SlurmJobs {
        merged: dir.join(MERGED_DIR),
        dir,
        shards_sbatch,
        merge_sbatch,
        shards: o.shards,
    })
}

/// Runs `sbatch --parsable ARGS SCRIPT` and returns the job id it prints (`ID` or `ID;CLUSTER`).
fn sbatch(args: &[&str], script: &Path) -> Result<String> {
    let out = std::process::Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .arg(script)
        .output()
        .context("running sbatch (is this a Slurm login node? sbatch is not on PATH)")?;
    if !out.status.success() {
        anyhow::bail!(
            "sbatch {} failed ({}): {}",
            script.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let id = text
        .trim()
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_string();
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
        anyhow::bail!("sbatch {} printed no job id: {text:?}", script.display());
    }
    Ok(id)
}

/// Submits the array job, then the merge with `--dependency=afterok:ARRAY` (a run-time failure,
/// exit 3, when Slurm cannot be reached).
pub fn submit(jobs: &SlurmJobs) -> Result<Submitted> {
    let shards_job = sbatch(&[], &jobs.shards_sbatch)?;
    let dep = format!("--dependency=afterok:{shards_job}");
    let merge_job = sbatch(&[&dep, "--kill-on-invalid-dep=yes"], &jobs.merge_sbatch)?;
    Ok(Submitted {
        shards_job,
        merge_job,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_in_slurm_formats() {
        for ok in ["30", "30:00", "01:30:00", "2-00", "2-12:00", "1-00:00:00"] {
            check_time(ok).unwrap();
        }
        for bad in ["", "1h", "01:30:00:00", "-1", "1-", "a:b", "1:30 --x"] {
            assert!(check_time(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn sbatch_words_are_single_words() {
        sbatch_word("--partition", "gpu-a100").unwrap();
        for bad in ["", "a b", "a\n#SBATCH --x", "$(x)"] {
            assert!(sbatch_word("--partition", bad).is_err(), "{bad:?}");
        }
    }
}
