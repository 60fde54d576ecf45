//! Sweeps (`[sweep]`): one run directory per point, each an ordinary run of the study with the
//! swept keys set ([`crate::study::sweep::point_study`]), made by [`super::run::run_study`]; then
//! `sweep.parquet` and the sweep's report, aggregated from the points' directories alone (the
//! directory's layout and its reader: [`crate::output::sweep`]).
//!
//! Every point runs the same samples (the same seed, count and uncertain quantities: common
//! random numbers), so a difference between points is the swept key's, not sampling noise. A
//! sweep of P points costs P times the runs of one point. Requirements are judged at every point.
//! An interrupted sweep resumes point by point: complete points are kept, the interrupted one
//! resumes its batches, the rest run.

use super::run::{run_study, RunOptions};
use crate::backend::Backend;
use crate::output;
use crate::output::meta::{RunMeta, RunStatus};
use crate::output::run_dir::{STUDY_RESOLVED, SUMMARY_MD};
use crate::output::shard::Shard;
pub use crate::output::sweep::{
    is_sweep_dir, load, point_dir, SweepMeta, POINTS_DIR, SWEEP_FILE, SWEEP_JSON,
};
use crate::stats::{RequirementCheck, Verdict};
use crate::study::sweep::{cost, point_study};
use crate::study::Study;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What a sweep produced.
#[derive(Debug, Clone)]
pub struct SweepResult {
    pub dir: PathBuf,
    pub interrupted: bool,
    pub points_done: usize,
    /// Every point's requirement checks (in point order).
    pub requirements: Vec<Vec<RequirementCheck>>,
    pub summary_md: String,
    /// The shard this sweep ran at every point (no aggregated tables; `auvmc merge` makes them).
    pub shard: Option<Shard>,
}

impl SweepResult {
    /// Every check of every point: the sweep passes when each requirement holds at every point.
    pub fn verdict(&self) -> Verdict {
        Verdict::of(&self.requirements.concat())
    }
}

/// Runs (or, with `opts.resume`, resumes) the sweep of `study`.
pub fn run_sweep(study: &Study, backend: &dyn Backend, opts: &RunOptions) -> Result<SweepResult> {
    let t0 = Instant::now();
    let spec = study
        .sweep
        .as_ref()
        .context("run_sweep needs a study with [sweep]")?;
    let dir = match &opts.resume {
        Some(d) => d.clone(),
        None => output::create_run_dir(opts.out.as_deref(), &study.output.dir, &study.name)?,
    };
    if opts.resume.is_none() {
        output::atomic_write(&dir.join(STUDY_RESOLVED), study.resolved_toml().as_bytes())?;
    }
    std::fs::create_dir_all(dir.join(POINTS_DIR))
        .with_context(|| format!("creating {}", dir.join(POINTS_DIR).display()))?;
    let (points, _, runs) = cost(study);
    let mut meta = SweepMeta {
        status: RunStatus::Running,
        points,
        points_done: 0,
        samples_per_point: study.samples,
        controllers: study.controllers.iter().map(|c| c.name.clone()).collect(),
        runs,
        command_line: opts.command_line.clone(),
        total_s: None,
        requirements_pass: None,
        shard: opts.shard,
    };
    // On a resume, the directory's own shard (a --shard given must be the same).
    let shard = match &opts.resume {
        None => opts.shard,
        Some(d) => {
            let saved = SweepMeta::read(d).and_then(|m| m.shard);
            match (opts.shard, saved) {
                (Some(a), b) if Some(a) != b => {
                    return Err(crate::output::shard::Refused(format!(
                        "{} is not shard {a} of this sweep (it ran {}): resume it without --shard or with its own",
                        d.display(),
                        b.map_or("no shard".to_string(), |x| x.to_string())
                    ))
                    .into())
                }
                _ => saved,
            }
        }
    };
    meta.shard = shard;
    meta.write(&dir)?;
    let done = |meta: &mut SweepMeta| -> Result<usize> {
        let n = (0..points)
            .filter(|&k| {
                RunMeta::read(&point_dir(&dir, k)).is_some_and(|m| m.status == RunStatus::Complete)
            })
            .count();
        meta.points_done = n;
        Ok(n)
    };
    for k in 0..points {
        let pd = point_dir(&dir, k);
        if RunMeta::read(&pd).is_some_and(|m| m.status == RunStatus::Complete) {
            continue;
        }
        if opts.interrupt.load(std::sync::atomic::Ordering::SeqCst) {
            let n = done(&mut meta)?;
            return interrupted(&dir, &mut meta, n, t0);
        }
        let values = spec.point(k);
        let ps = point_study(study, &values)?;
        let started = pd.join(STUDY_RESOLVED).exists();
        if !opts.quiet {
            let label: Vec<String> = spec
                .axes
                .iter()
                .zip(&values)
                .map(|(a, v)| format!("{} = {v}", a.key))
                .collect();
            eprintln!(
                "sweep point {}/{points}: {}{}",
                k + 1,
                label.join(", "),
                if started { " (resumed)" } else { "" }
            );
        }
        let popts = RunOptions {
            out: (!started).then(|| pd.clone()),
            resume: started.then(|| pd.clone()),
            shard,
            ..opts.clone()
        };
        let res = run_study(&ps, backend, &popts)
            .with_context(|| format!("sweep point {k} ({})", pd.display()))?;
        if res.interrupted {
            let n = done(&mut meta)?;
            return interrupted(&dir, &mut meta, n, t0);
        }
    }
    done(&mut meta)?;
    if let Some(s) = shard {
        // Every point's shard is done: `auvmc merge` joins the shards' sweeps.
        meta.status = RunStatus::Complete;
        meta.total_s = Some(t0.elapsed().as_secs_f64());
        meta.write(&dir)?;
        return Ok(SweepResult {
            dir,
            interrupted: false,
            points_done: points,
            requirements: Vec::new(),
            summary_md: String::new(),
            shard: Some(s),
        });
    }
    let (requirements, summary_md) = aggregate_sweep(&dir)?;
    meta.status = RunStatus::Complete;
    meta.total_s = Some(t0.elapsed().as_secs_f64());
    meta.requirements_pass = Verdict::of(&requirements.concat()).passed();
    meta.write(&dir)?;
    Ok(SweepResult {
        dir,
        interrupted: false,
        points_done: points,
        requirements,
        summary_md,
        shard: None,
    })
}

fn interrupted(dir: &Path, meta: &mut SweepMeta, n: usize, t0: Instant) -> Result<SweepResult> {
    meta.status = RunStatus::Interrupted;
    meta.total_s = Some(t0.elapsed().as_secs_f64());
    meta.write(dir)?;
    Ok(SweepResult {
        dir: dir.to_path_buf(),
        interrupted: true,
        points_done: n,
        requirements: Vec::new(),
        summary_md: String::new(),
        shard: meta.shard,
    })
}

/// `auvmc merge OUT SHARD_DIR...` of sweeps run with `--shard K/M`: every point merged by
/// [`crate::analysis::merge::merge`] from the shards' point directories (which refuses a missing,
/// repeated, unfinished or mismatched shard), then the sweep aggregated as an unsharded one.
pub fn merge_sweep(
    out: &Path,
    shard_dirs: &[PathBuf],
    command_line: Vec<String>,
    backend: &dyn Backend,
) -> Result<SweepResult> {
    use crate::output::shard::Refused;
    let t0 = Instant::now();
    let first = shard_dirs.first().context("no shard directory")?;
    let body = |d: &Path| -> Result<String> {
        let text = std::fs::read_to_string(d.join(STUDY_RESOLVED))
            .with_context(|| format!("{} is not a sweep directory", d.display()))?;
        Ok(text
            .lines()
            .filter(|l| !l.starts_with('#'))
            .collect::<Vec<_>>()
            .join("\n"))
    };
    let want = body(first)?;
    for d in shard_dirs {
        let meta = SweepMeta::read(d).ok_or_else(|| {
            Refused(format!(
                "{} is not a sweep directory (no {SWEEP_JSON})",
                d.display()
            ))
        })?;
        if meta.shard.is_none() {
            return Err(Refused(format!(
                "{} is a whole sweep, not a shard of one",
                d.display()
            ))
            .into());
        }
        if meta.status != RunStatus::Complete {
            return Err(Refused(format!(
                "{} is not finished ({} of {} points): resume it with auvmc run STUDY --shard {} --resume {}",
                d.display(),
                meta.points_done,
                meta.points,
                meta.shard.map_or(String::new(), |s| s.to_string()),
                d.display()
            ))
            .into());
        }
        if body(d)? != want {
            return Err(Refused(format!(
                "{} is a shard of another sweep than {}",
                d.display(),
                first.display()
            ))
            .into());
        }
    }
    let study = output::read::load_run_study(first)?;
    let spec = study
        .sweep
        .clone()
        .context("the shards' study has no [sweep]")?;
    let out = output::create_run_dir(Some(out), &study.output.dir, &study.name)?;
    std::fs::copy(first.join(STUDY_RESOLVED), out.join(STUDY_RESOLVED))
        .with_context(|| format!("writing {}", out.join(STUDY_RESOLVED).display()))?;
    std::fs::create_dir_all(out.join(POINTS_DIR))?;
    let merged = (0..spec.n_points()).try_for_each(|k| {
        let shards: Vec<PathBuf> = shard_dirs.iter().map(|d| point_dir(d, k)).collect();
        super::merge::merge(&point_dir(&out, k), &shards, command_line.clone(), backend)
            .map(|_| ())
            .with_context(|| format!("merging point {k}"))
    });
    if let Err(e) = merged {
        // A refused merge writes nothing: the directory was new (or empty) before.
        let _ = std::fs::remove_dir_all(&out);
        return Err(e);
    }
    let (requirements, summary_md) = aggregate_sweep(&out)?;
    let (points, _, runs) = cost(&study);
    SweepMeta {
        status: RunStatus::Complete,
        points,
        points_done: points,
        samples_per_point: study.samples,
        controllers: study.controllers.iter().map(|c| c.name.clone()).collect(),
        runs,
        command_line,
        total_s: Some(t0.elapsed().as_secs_f64()),
        requirements_pass: Verdict::of(&requirements.concat()).passed(),
        shard: None,
    }
    .write(&out)?;
    Ok(SweepResult {
        dir: out,
        interrupted: false,
        points_done: points,
        requirements,
        summary_md,
        shard: None,
    })
}

/// Writes `sweep.parquet`, `summary.md` and `report.html` of a sweep directory whose points are
/// complete, from the directory alone. Returns every point's requirement checks and the summary.
pub fn aggregate_sweep(dir: &Path) -> Result<(Vec<Vec<RequirementCheck>>, String)> {
    let d = load(dir)?;
    output::write_parquet(&dir.join(SWEEP_FILE), &d.table)?;
    let summary_md = crate::markdown::sweep_summary(&d);
    output::atomic_write(&dir.join(SUMMARY_MD), summary_md.as_bytes())?;
    if let Err(e) = crate::report::sweep::render(&d) {
        eprintln!(
            "warning: report.html not written: {e:#} (retry with: auvmc report {})",
            dir.display()
        );
    }
    Ok((d.checks.clone(), summary_md))
}
