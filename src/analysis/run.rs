//! The study driver: draws instances batch by batch, integrates them on a backend, saves every
//! completed batch at once (so an interrupted or failed run loses nothing computed), then
//! aggregates with polars and writes the run directory through [`crate::output`]. The summary.md
//! and report.html of a finished run are made from the directory as read back, by the same code
//! as `auvmc report`; nothing that reads a run depends on this module.

use crate::backend::{Backend, TraceRequest};
use crate::engine::Engine;
use crate::output::meta::{Extra, RunMeta, RunStatus, Timings};
use crate::output::run_dir::{self, saved_ranges, BATCH_DIR, STUDY_RESOLVED, SUMMARY_MD};
use crate::output::shard::{self, Shard, ShardManifest};
use crate::output::{self, traces::SampleTrace};
use crate::stats::{self, RequirementCheck, SampleRow, Verdict};
use crate::study::Study;
use anyhow::{Context, Result};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

/// How to run a study (everything the study file does not say).
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The run directory itself (refused when it exists and is not empty); `None`: a fresh folder
    /// under the study's `[output] dir`.
    pub out: Option<PathBuf>,
    /// Continue the interrupted run in this directory instead of starting a new one.
    pub resume: Option<PathBuf>,
    /// No progress bar.
    pub quiet: bool,
    /// Samples per batch (every controller runs each batch; a batch is the unit saved to disk).
    pub batch_size: u32,
    /// Set (e.g. by Ctrl-C) to stop after the batch in flight.
    pub interrupt: Arc<AtomicBool>,
    /// The command line, for run.json.
    pub command_line: Vec<String>,
    /// Run only this shard of the samples and write a shard directory (`auvmc merge` makes the
    /// run of it); on a resume, the directory's own shard is taken (and this must match it).
    pub shard: Option<Shard>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            out: None,
            resume: None,
            quiet: true,
            batch_size: 4096,
            interrupt: Arc::new(AtomicBool::new(false)),
            command_line: Vec::new(),
            shard: None,
        }
    }
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub dir: PathBuf,
    /// Stopped before every sample was done (the completed batches are on disk; `--resume` them).
    pub interrupted: bool,
    pub samples_done: u32,
    pub requirements: Vec<RequirementCheck>,
    /// The human summary (also saved as summary.md; empty for a shard).
    pub summary_md: String,
    /// The shard this run ran (its directory is a shard directory, with no aggregated tables).
    pub shard: Option<Shard>,
    /// Runs of the Saltelli design whose Sobol' indices the run added (`[sensitivity] method =
    /// "sobol"`; `None` otherwise, and for a shard).
    pub sobol_runs: Option<usize>,
}

impl RunResult {
    /// What the requirement checks add up to.
    pub fn verdict(&self) -> Verdict {
        Verdict::of(&self.requirements)
    }
}

/// A run directory cannot be resumed with the study given: it was started with another one
/// (bad input, exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{given} (with these flags) is not the study that {dir} was started with; pass the same --samples/--seed, or start a new run")]
pub struct ResumeMismatch {
    /// The study file given.
    pub given: String,
    /// The run directory.
    pub dir: String,
}

/// The study to resume the run in `dir` with: the one saved there (`study.resolved.toml`),
/// provided `study` (the file at `given`, with its flag overrides) resolves to the same study.
/// Comment lines of the resolved files (which say where and when they were written) are not
/// compared.
pub fn resume_study(dir: &Path, study: &Study, given: &Path) -> Result<Study> {
    let saved_path = dir.join(STUDY_RESOLVED);
    let saved = std::fs::read_to_string(&saved_path).with_context(|| {
        format!(
            "{} is not a run directory (no {STUDY_RESOLVED})",
            dir.display()
        )
    })?;
    let saved_study = crate::study::parse_study(&saved, &saved_path.display().to_string())?;
    let body = |s: &str| {
        s.lines()
            .filter(|l| !l.starts_with('#'))
            .collect::<Vec<_>>()
            .join("\n")
    };
    if body(&saved_study.resolved_toml()) != body(&study.resolved_toml()) {
        return Err(ResumeMismatch {
            given: given.display().to_string(),
            dir: dir.display().to_string(),
        }
        .into());
    }
    Ok(saved_study)
}

/// The sample ranges still to run, in batches of at most `batch` samples.
#[cfg(test)]
fn pending_ranges(samples: u32, batch: u32, done: &[(u32, u32)]) -> Vec<(u32, u32)> {
    pending_in((0, samples), batch, done)
}

/// The sample ranges of `[lo, samples)` still to run, in batches of at most `batch` samples.
fn pending_in((lo, samples): (u32, u32), batch: u32, done: &[(u32, u32)]) -> Vec<(u32, u32)> {
    let mut covered = vec![false; (samples - lo) as usize];
    for &(a, b) in done {
        for i in a.max(lo)..b.min(samples) {
            covered[(i - lo) as usize] = true;
        }
    }
    let mut out = Vec::new();
    let mut i = lo;
    while i < samples {
        if covered[(i - lo) as usize] {
            i += 1;
            continue;
        }
        let start = i;
        while i < samples && !covered[(i - lo) as usize] && i - start < batch {
            i += 1;
        }
        out.push((start, i));
    }
    out
}

/// Runs (or resumes) `study` on `backend`.
pub fn run_study(study: &Study, backend: &dyn Backend, opts: &RunOptions) -> Result<RunResult> {
    let t_start = Instant::now();
    if let Some(s) = opts.shard {
        s.check_fits(study.samples)?;
    }
    let dir = match &opts.resume {
        Some(d) => d.clone(),
        None => output::create_run_dir(opts.out.as_deref(), &study.output.dir, &study.name)?,
    };
    std::fs::create_dir_all(dir.join(BATCH_DIR))
        .with_context(|| format!("creating {}", dir.join(BATCH_DIR).display()))?;
    if opts.resume.is_none() {
        output::atomic_write(&dir.join(STUDY_RESOLVED), study.resolved_toml().as_bytes())?;
    }
    let shard = shard::for_run(&dir, opts.shard, opts.resume.is_some())?;
    if let (Some(s), None) = (shard, &opts.resume) {
        ShardManifest::new(study, s).write(&dir)?;
    }
    // The samples this run computes: all, or its shard's.
    let range = shard.map_or((0, study.samples), |s| s.range(study.samples));
    let controllers: Vec<String> = study.controllers.iter().map(|c| c.name.clone()).collect();
    let quantities: Vec<String> = study.quantities.iter().map(|q| q.name.clone()).collect();
    let setups: Vec<_> = (0..controllers.len()).map(|c| study.setup(c)).collect();
    let every_steps = ((study.output.trace_interval_s / study.dt_s).round() as u32).max(1);

    let done = saved_ranges(&dir)?;
    let pending = pending_in(range, opts.batch_size.max(1), &done);
    let total_runs = (range.1 - range.0) as u64 * controllers.len() as u64;
    let already: u64 = done
        .iter()
        .map(|&(a, b)| b.min(range.1).saturating_sub(a.max(range.0)) as u64)
        .sum::<u64>()
        * controllers.len() as u64;
    let mut meta = RunMeta {
        auvmc_version: env!("CARGO_PKG_VERSION").to_string(),
        backend: backend.name().to_string(),
        command_line: opts.command_line.clone(),
        controllers: controllers.clone(),
        device: backend.device(),
        law_sha256: study.law_hashes(),
        extra: Extra::default(),
        samples: study.samples,
        seed: study.seed,
        source: study.source_name.clone(),
        status: RunStatus::Running,
        study: study.name.clone(),
        timings_s: Timings::default(),
    };
    meta.write(&dir)?;

    let mut engine = Engine::new(backend, opts.quiet)
        .with_interrupt(opts.interrupt.clone())
        .with_progress(total_runs, already);
    // `[requirements] sequential = true`: stop once every probability requirement is decided.
    // (Not in a shard: `auvmc merge` needs every sample, and judges at the full count.)
    let mut gate = match shard {
        None => crate::stats::sequential::Sequential::new(study),
        Some(_) => None,
    };
    if let (Some(g), false) = (gate.as_mut(), done.is_empty()) {
        g.observe(&stats::outcomes_from_frame(&output::gather(&dir)?.0)?);
    }
    let sampler = study.sampler();
    let (mut t_draw, mut t_integrate, mut t_save) = (0.0f64, 0.0f64, 0.0f64);
    let mut interrupted = false;
    for &(start, end) in &pending {
        if engine.interrupted() {
            interrupted = true;
            break;
        }
        if gate.as_ref().is_some_and(|g| g.decided()) {
            break;
        }
        let t0 = Instant::now();
        let draws: Vec<_> = (start..end)
            .into_par_iter()
            .map(|i| sampler.draw(study, i))
            .collect();
        let instances: Vec<_> = draws.iter().map(|d| d.instance).collect();
        let trace_reqs: Vec<TraceRequest> = study
            .output
            .trace_samples
            .iter()
            .filter(|&&s| s >= start && s < end)
            .map(|&s| TraceRequest {
                index: (s - start) as usize,
                every_steps,
            })
            .collect();
        t_draw += t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let mut rows = Vec::with_capacity(instances.len() * controllers.len());
        let mut traces = Vec::new();
        let mut per_ctrl = Vec::with_capacity(controllers.len());
        for (c, setup) in setups.iter().enumerate() {
            let res = engine
                .evaluate(setup, &instances, &trace_reqs)
                .with_context(|| {
                    format!(
                        "integrating samples {start}..{end} of controller {}",
                        controllers[c]
                    )
                })?;
            per_ctrl.push(res);
        }
        for (i, d) in draws.iter().enumerate() {
            for (c, res) in per_ctrl.iter().enumerate() {
                rows.push(SampleRow {
                    sample: start + i as u32,
                    controller: controllers[c].clone(),
                    values: d.values.clone(),
                    outcome: res.outcomes[i],
                });
            }
        }
        for (c, res) in per_ctrl.into_iter().enumerate() {
            for (i, trace_rows) in res.traces {
                traces.push(SampleTrace {
                    sample: start + i as u32,
                    controller: controllers[c].clone(),
                    rows: trace_rows,
                    six_dof: study.plant.six_dof().is_some(),
                });
            }
        }
        t_integrate += t1.elapsed().as_secs_f64();
        let t2 = Instant::now();
        run_dir::write_batch(
            &dir,
            (start, end),
            &stats::samples_frame(&quantities, &rows)?,
            &traces,
        )?;
        if let Some(g) = gate.as_mut() {
            g.observe(&rows);
        }
        t_save += t2.elapsed().as_secs_f64();
    }
    engine.finish();
    let timings = |t_agg: f64| Timings {
        aggregate_and_write: Some(t_agg),
        draw: Some(t_draw),
        integrate: Some(t_integrate),
        save_batches: Some(t_save),
        total: Some(t_start.elapsed().as_secs_f64()),
    };
    if interrupted {
        let done_now = saved_ranges(&dir)?.iter().map(|&(a, b)| b - a).sum();
        meta.status = RunStatus::Interrupted;
        meta.timings_s = timings(0.0);
        meta.extra = Extra {
            samples_done: Some(done_now),
            resume: Some(format!("auvmc run STUDY --resume {}", dir.display())),
            backend_events: Some(engine.events.clone()),
            ..Extra::default()
        };
        meta.write(&dir)?;
        return Ok(RunResult {
            dir,
            interrupted: true,
            samples_done: done_now,
            requirements: Vec::new(),
            summary_md: String::new(),
            shard,
            sobol_runs: None,
        });
    }
    if let Some(s) = shard {
        // A shard ends here: its batches are its result; `auvmc merge` aggregates the shards.
        meta.status = RunStatus::Complete;
        meta.timings_s = Timings {
            aggregate_and_write: None,
            ..timings(0.0)
        };
        meta.extra = Extra {
            backend_events: Some(engine.events.clone()),
            ..Extra::default()
        };
        meta.write(&dir)?;
        let mut manifest = ShardManifest::new(study, s);
        manifest.complete = true;
        manifest.write(&dir)?;
        return Ok(RunResult {
            dir,
            interrupted: false,
            samples_done: range.1 - range.0,
            requirements: Vec::new(),
            summary_md: String::new(),
            shard,
            sobol_runs: None,
        });
    }
    meta.timings_s = timings(0.0);
    meta.extra = Extra {
        backend_events: Some(engine.events.clone()),
        ..Extra::default()
    };
    // A sequential gate's decisions, which `aggregate_run` applies to the requirement checks.
    if let Some(g) = &gate {
        output::atomic_write(
            &dir.join(crate::stats::sequential::GATE_JSON),
            serde_json::to_string_pretty(g)?.as_bytes(),
        )?;
        if !opts.quiet {
            eprintln!("{}", g.summary());
        }
    }
    let (requirements, summary_md) = aggregate_run(&dir, study, &mut meta, t_start)?;
    let sobol_runs = sobol_if_asked(study, backend, &dir, opts.quiet)?;
    let samples_done = match &gate {
        Some(_) => saved_ranges(&dir)?.iter().map(|&(a, b)| b - a).sum(),
        None => study.samples,
    };
    Ok(RunResult {
        dir,
        interrupted: false,
        samples_done,
        requirements,
        summary_md,
        shard: None,
        sobol_runs,
    })
}

/// `[sensitivity] method = "sobol"`: the Saltelli design of `study` (its `n_base`) evaluated into
/// the finished run directory `dir` ([`super::sobol::add_to_run`]); the runs it took. `None` when
/// the study does not ask for the indices. (A run and a merge end with it, so every finished run
/// directory of such a study has its `sobol.parquet`; a shard has none.)
pub fn sobol_if_asked(
    study: &Study,
    backend: &dyn Backend,
    dir: &Path,
    quiet: bool,
) -> Result<Option<usize>> {
    if study.sensitivity.method != crate::study::SensitivityMethod::Sobol {
        return Ok(None);
    }
    let s = super::sobol::add_to_run(study, backend, dir, quiet)
        .context("the Sobol' indices of [sensitivity] method = \"sobol\"")?;
    Ok(Some(s.runs))
}

/// Makes a run directory whose saved batches cover every sample of `study` into a finished
/// run: gathers the batches, writes the aggregated tables, then `run.json` (`meta`, marked
/// complete, with the requirement checks added to its `extra` and the aggregation's time and the
/// total since `t_start` to its timings), then summary.md and report.html from the directory as
/// read back. Returns the requirement checks and the summary. (`run_study` ends with it, and
/// `auvmc merge` is it over the shards' batches.)
pub fn aggregate_run(
    dir: &Path,
    study: &Study,
    meta: &mut RunMeta,
    t_start: Instant,
) -> Result<(Vec<RequirementCheck>, String)> {
    let dir = dir.to_path_buf();
    let controllers: Vec<String> = study.controllers.iter().map(|c| c.name.clone()).collect();
    let t3 = Instant::now();
    // Bounded memory: samples.parquet is streamed from the batches, and every statistic reads it
    // a column at a time (or the batches one at a time), never the whole table.
    let mut requirements: Vec<RequirementCheck> = {
        run_dir::write_samples_from_batches(&dir)?;
        let table = stats::SampleTable::parquet(&dir.join(run_dir::SAMPLES))?;
        let summary =
            stats::summary::summarize_table(&table, &controllers, study.requirements.confidence)?;
        let sensitivity = stats::sensitivity::sensitivity_table(&table, &controllers)?;
        run_dir::write_aggregates(
            &dir,
            &run_dir::Aggregates {
                summary: &summary,
                sensitivity: &sensitivity,
                traces: &run_dir::gather_traces(&dir)?,
            },
        )?;
        let mut classes = vec![Vec::new(); controllers.len()];
        run_dir::for_each_batch(&dir, |df| {
            let rows = stats::outcomes_from_frame(&df)?;
            for (c, v) in stats::failures::classify(&rows, &controllers)
                .into_iter()
                .enumerate()
            {
                classes[c].extend(v);
            }
            Ok(())
        })?;
        let (failures, shifts) = stats::failures::failure_tables_of(
            &classes,
            &table,
            &controllers,
            &table.quantities()?,
        )?;
        run_dir::write_failures(&dir, &failures, &shifts)?;
        stats::requirements::check_requirements_table(study, &table)?
    };
    // A sequential run's probability requirements were decided by its gate (gate.json).
    crate::stats::sequential::apply_saved(&dir, &mut requirements);
    // The readers' view of the run: everything below is made from the directory alone.
    meta.status = RunStatus::Complete;
    meta.timings_s.aggregate_and_write = Some(t3.elapsed().as_secs_f64());
    meta.timings_s.total = Some(t_start.elapsed().as_secs_f64());
    meta.extra.requirements_pass = Some(Verdict::of(&requirements).passed());
    meta.extra.requirements = Some(requirements.clone());
    meta.write(&dir)?;
    let data = output::load(&dir)
        .with_context(|| format!("reading back the run directory {}", dir.display()))?;
    let summary_md = crate::markdown::summary_markdown(&data)?;
    output::atomic_write(&dir.join(SUMMARY_MD), summary_md.as_bytes())?;
    // The report is derived from the saved data: a failure to render loses nothing computed.
    if let Err(e) = crate::report::render_data(&data) {
        eprintln!(
            "warning: report.html not written: {e:#} (retry with: auvmc report {})",
            dir.display()
        );
    }
    Ok((requirements, summary_md))
}

#[cfg(test)]
mod tests {
    use super::*;

    const QUICK: &str = include_str!("../../studies/quick.toml");

    /// A run directory holding `study`'s resolved file, as a run leaves it.
    fn run_dir_with(study: &Study, tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("auvmc-resume-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        output::atomic_write(&dir.join(STUDY_RESOLVED), study.resolved_toml().as_bytes()).unwrap();
        dir
    }

    #[test]
    fn resume_takes_the_saved_study_when_it_is_the_same() {
        let study = crate::study::parse_study(QUICK, "studies/quick.toml").unwrap();
        let dir = run_dir_with(&study, "same");
        // The same file read from elsewhere (another source name in the header comment).
        let again = crate::study::parse_study(QUICK, "/elsewhere/quick.toml").unwrap();
        let got = resume_study(&dir, &again, Path::new("quick.toml")).unwrap();
        // It is the saved study (read from the run directory), equal to the one given.
        assert_eq!(
            got.source_name,
            dir.join(STUDY_RESOLVED).display().to_string()
        );
        let body = |s: &Study| {
            s.resolved_toml()
                .lines()
                .filter(|l| !l.starts_with('#'))
                .map(str::to_string)
                .collect::<Vec<_>>()
        };
        assert_eq!(body(&got), body(&study));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn resume_refuses_another_study() {
        let study = crate::study::parse_study(QUICK, "studies/quick.toml").unwrap();
        let dir = run_dir_with(&study, "other");
        for change in [
            |s: &mut Study| s.samples += 1,
            |s: &mut Study| s.seed ^= 1,
            |s: &mut Study| s.horizon_s *= 2.0,
        ] {
            let mut other = study.clone();
            change(&mut other);
            let err = resume_study(&dir, &other, Path::new("quick.toml")).unwrap_err();
            assert!(err.downcast_ref::<ResumeMismatch>().is_some(), "{err:#}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn resume_needs_a_run_directory() {
        let study = crate::study::parse_study(QUICK, "studies/quick.toml").unwrap();
        let dir = std::env::temp_dir().join(format!("auvmc-resume-none-{}", std::process::id()));
        let err = resume_study(&dir, &study, Path::new("quick.toml")).unwrap_err();
        assert!(
            format!("{err:#}").contains("is not a run directory"),
            "{err:#}"
        );
        assert!(err.downcast_ref::<ResumeMismatch>().is_none());
    }

    #[test]
    fn pending_ranges_cover_exactly_what_is_missing() {
        assert_eq!(pending_ranges(10, 4, &[]), vec![(0, 4), (4, 8), (8, 10)]);
        assert_eq!(pending_ranges(10, 4, &[(0, 4), (8, 10)]), vec![(4, 8)]);
        assert_eq!(
            pending_ranges(10, 3, &[(2, 5)]),
            vec![(0, 2), (5, 8), (8, 10)]
        );
        assert!(pending_ranges(5, 8, &[(0, 5)]).is_empty());
    }
}
