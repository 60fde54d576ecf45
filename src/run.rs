//! The study driver: draws instances batch by batch, integrates them on a backend, saves every
//! completed batch at once (so an interrupted or failed run loses nothing computed), then
//! aggregates with polars and writes the run directory.

use crate::backend::{Backend, TraceRequest};
use crate::output::{self, traces::SampleTrace};
use crate::stats::{self, SampleRow};
use crate::study::Study;
use anyhow::{Context, Result};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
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
        }
    }
}

/// One requirement evaluated for one controller.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RequirementCheck {
    pub controller: String,
    pub requirement: String,
    /// The measured value (an upper confidence limit or a quantile).
    pub value: f64,
    pub limit: f64,
    pub pass: bool,
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub dir: PathBuf,
    /// Stopped before every sample was done (the completed batches are on disk; `--resume` them).
    pub interrupted: bool,
    pub samples_done: u32,
    pub requirements: Vec<RequirementCheck>,
    /// The human summary (also saved as summary.md).
    pub summary_md: String,
}

impl RunResult {
    /// `None` when the study states no requirement.
    pub fn requirements_pass(&self) -> Option<bool> {
        (!self.requirements.is_empty()).then(|| self.requirements.iter().all(|r| r.pass))
    }
}

const BATCH_DIR: &str = "batches";

fn batch_name(start: u32, end: u32) -> String {
    format!("samples-{start:09}-{end:09}.parquet")
}

fn traces_name(start: u32, end: u32) -> String {
    format!("traces-{start:09}-{end:09}.parquet")
}

/// Sample ranges `[start, end)` already saved in `dir/batches`.
fn saved_ranges(dir: &Path) -> Result<Vec<(u32, u32)>> {
    let mut out = Vec::new();
    let bd = dir.join(BATCH_DIR);
    if !bd.exists() {
        return Ok(out);
    }
    for e in std::fs::read_dir(&bd).with_context(|| format!("reading {}", bd.display()))? {
        let name = e?.file_name().to_string_lossy().into_owned();
        if let Some(rest) = name
            .strip_prefix("samples-")
            .and_then(|r| r.strip_suffix(".parquet"))
        {
            if let Some((a, b)) = rest.split_once('-') {
                if let (Ok(a), Ok(b)) = (a.parse(), b.parse()) {
                    out.push((a, b));
                }
            }
        }
    }
    out.sort();
    Ok(out)
}

/// The sample ranges still to run, in batches of at most `batch` samples.
fn pending_ranges(samples: u32, batch: u32, done: &[(u32, u32)]) -> Vec<(u32, u32)> {
    let mut covered = vec![false; samples as usize];
    for &(a, b) in done {
        for i in a..b.min(samples) {
            covered[i as usize] = true;
        }
    }
    let mut out = Vec::new();
    let mut i = 0u32;
    while i < samples {
        if covered[i as usize] {
            i += 1;
            continue;
        }
        let start = i;
        while i < samples && !covered[i as usize] && i - start < batch {
            i += 1;
        }
        out.push((start, i));
    }
    out
}

fn progress_bar(total: u64, quiet: bool) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(total);
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs  {per_sec}  ETA {eta}  {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    pb
}

/// Runs (or resumes) `study` on `backend`.
pub fn run_study(study: &Study, backend: &dyn Backend, opts: &RunOptions) -> Result<RunResult> {
    let t_start = Instant::now();
    let dir = match &opts.resume {
        Some(d) => d.clone(),
        None => output::create_run_dir(opts.out.as_deref(), &study.output.dir, &study.name)?,
    };
    std::fs::create_dir_all(dir.join(BATCH_DIR))
        .with_context(|| format!("creating {}", dir.join(BATCH_DIR).display()))?;
    if opts.resume.is_none() {
        output::atomic_write(
            &dir.join("study.resolved.toml"),
            study.resolved_toml().as_bytes(),
        )?;
    }
    let controllers: Vec<String> = study.controllers.iter().map(|c| c.name.clone()).collect();
    let quantities: Vec<String> = study.quantities.iter().map(|q| q.name.clone()).collect();
    let setups: Vec<_> = (0..controllers.len()).map(|c| study.setup(c)).collect();
    let every_steps = ((study.output.trace_interval_s / study.dt_s).round() as u32).max(1);

    let done = saved_ranges(&dir)?;
    let pending = pending_ranges(study.samples, opts.batch_size.max(1), &done);
    let total_runs = study.samples as u64 * controllers.len() as u64;
    let already: u64 = done
        .iter()
        .map(|&(a, b)| (b.min(study.samples) - a.min(study.samples)) as u64)
        .sum::<u64>()
        * controllers.len() as u64;
    let pb = progress_bar(total_runs, opts.quiet);
    pb.set_position(already);
    pb.set_message(format!("{} on {}", backend.name(), backend.device()));
    let run_meta =
        |status: &str, timings: serde_json::Value, extra: serde_json::Value| -> Result<()> {
            let meta = serde_json::json!({
                "auvmc_version": env!("CARGO_PKG_VERSION"),
                "study": study.name,
                "source": study.source_name,
                "status": status,
                "backend": backend.name(),
                "device": backend.device(),
                "samples": study.samples,
                "controllers": controllers,
                "seed": study.seed,
                "command_line": opts.command_line,
                "timings_s": timings,
                "extra": extra,
            });
            output::atomic_write(
                &dir.join("run.json"),
                serde_json::to_string_pretty(&meta)?.as_bytes(),
            )
        };
    run_meta("running", serde_json::json!({}), serde_json::json!({}))?;

    let mut resilient = Resilient::new(backend, opts.quiet);
    let sampler = study.sampler();
    let (mut t_draw, mut t_integrate, mut t_save) = (0.0f64, 0.0f64, 0.0f64);
    let mut interrupted = false;
    for &(start, end) in &pending {
        if opts.interrupt.load(Ordering::SeqCst) {
            interrupted = true;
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
            let res = resilient
                .run(setup, &instances, &trace_reqs)
                .with_context(|| {
                    format!(
                        "integrating samples {start}..{end} of controller {}",
                        controllers[c]
                    )
                })?;
            pb.inc(instances.len() as u64);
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
                });
            }
        }
        t_integrate += t1.elapsed().as_secs_f64();
        let t2 = Instant::now();
        let bd = dir.join(BATCH_DIR);
        if !traces.is_empty() {
            output::write_parquet(
                &bd.join(traces_name(start, end)),
                &output::traces::traces_frame(&traces)?,
            )?;
        }
        // The samples file last: its presence marks the batch complete.
        output::write_parquet(
            &bd.join(batch_name(start, end)),
            &stats::samples_frame(&quantities, &rows)?,
        )?;
        t_save += t2.elapsed().as_secs_f64();
    }
    pb.finish_and_clear();
    let timings = |t_agg: f64| serde_json::json!({ "draw": t_draw, "integrate": t_integrate, "save_batches": t_save, "aggregate_and_write": t_agg, "total": t_start.elapsed().as_secs_f64() });
    if interrupted {
        let done_now = saved_ranges(&dir)?.iter().map(|&(a, b)| b - a).sum();
        run_meta(
            "interrupted",
            timings(0.0),
            serde_json::json!({ "samples_done": done_now, "resume": format!("auvmc run STUDY --resume {}", dir.display()), "backend_events": resilient.events }),
        )?;
        return Ok(RunResult {
            dir,
            interrupted: true,
            samples_done: done_now,
            requirements: Vec::new(),
            summary_md: String::new(),
        });
    }

    let t3 = Instant::now();
    let (samples_df, traces_df) = gather(&dir)?;
    let summary = stats::summarize(&samples_df, &controllers, study.requirements.confidence)?;
    let sensitivity = stats::sensitivity(&samples_df, &controllers)?;
    output::write_parquet(&dir.join("samples.parquet"), &samples_df)?;
    output::write_parquet(&dir.join("summary.parquet"), &summary)?;
    output::write_csv(&dir.join("summary.csv"), &summary)?;
    output::write_parquet(&dir.join("sensitivity.parquet"), &sensitivity)?;
    output::write_parquet(&dir.join("traces.parquet"), &traces_df)?;
    let all_rows = stats::outcomes_from_frame(&samples_df)?;
    let requirements = check_requirements(study, &all_rows);
    let summary_md = crate::summary::summary_markdown(study, backend, &summary, &requirements)?;
    output::atomic_write(&dir.join("summary.md"), summary_md.as_bytes())?;
    let t_agg = t3.elapsed().as_secs_f64();
    let pass = (!requirements.is_empty()).then(|| requirements.iter().all(|r| r.pass));
    run_meta(
        "complete",
        timings(t_agg),
        serde_json::json!({ "requirements_pass": pass, "requirements": requirements, "backend_events": resilient.events }),
    )?;
    // The report is derived from the saved data: a failure to render loses nothing computed.
    if let Err(e) = crate::report::render(&dir) {
        eprintln!(
            "warning: report.html not written: {e:#} (retry with: auvmc report {})",
            dir.display()
        );
    }
    Ok(RunResult {
        dir,
        interrupted: false,
        samples_done: study.samples,
        requirements,
        summary_md,
    })
}

/// A backend with the recovery rules of a long study: a batch that does not fit the device is
/// split in halves and retried; any other device failure moves this batch and every later one to
/// the CPU reference path. Every such event is said once on stderr and kept for run.json.
pub struct Resilient<'a> {
    primary: &'a dyn Backend,
    cpu: crate::backend::cpu::CpuBackend,
    on_cpu: bool,
    quiet: bool,
    /// What happened, in words.
    pub events: Vec<String>,
}

impl<'a> Resilient<'a> {
    pub fn new(primary: &'a dyn Backend, quiet: bool) -> Self {
        Resilient {
            primary,
            cpu: crate::backend::cpu::CpuBackend::new(crate::backend::cpu::Precision::F64),
            on_cpu: primary.name() == "cpu",
            quiet,
            events: Vec::new(),
        }
    }

    fn say(&mut self, msg: String) {
        if !self.quiet {
            eprintln!("{msg}");
        }
        self.events.push(msg);
    }

    /// Runs one batch, recovering as described above.
    pub fn run(
        &mut self,
        setup: &crate::sim::Setup<f64>,
        instances: &[crate::sim::Instance<f64>],
        traces: &[TraceRequest],
    ) -> Result<crate::backend::BatchResult> {
        use crate::backend::BackendError;
        if self.on_cpu {
            return Ok(self.cpu.run(setup, instances, traces)?);
        }
        match self.primary.run(setup, instances, traces) {
            Ok(r) => Ok(r),
            Err(BackendError::OutOfMemory(m)) if instances.len() > 1 => {
                let half = instances.len() / 2;
                self.say(format!(
                    "{}: a batch of {} instances does not fit ({m}); retrying as two of {} and {}",
                    self.primary.name(),
                    instances.len(),
                    half,
                    instances.len() - half
                ));
                let (ta, tb): (Vec<TraceRequest>, Vec<TraceRequest>) =
                    traces.iter().partition(|t| t.index < half);
                let tb: Vec<_> = tb
                    .into_iter()
                    .map(|t: TraceRequest| TraceRequest {
                        index: t.index - half,
                        ..t
                    })
                    .collect();
                let mut a = self.run(setup, &instances[..half], &ta)?;
                let b = self.run(setup, &instances[half..], &tb)?;
                a.outcomes.extend(b.outcomes);
                a.traces
                    .extend(b.traces.into_iter().map(|(i, r)| (i + half, r)));
                Ok(a)
            }
            Err(BackendError::Interrupted) => Err(BackendError::Interrupted.into()),
            Err(e) => {
                self.say(format!(
                    "{} failed ({e}); this batch and the rest run on the CPU reference path",
                    self.primary.name()
                ));
                self.on_cpu = true;
                Ok(self.cpu.run(setup, instances, traces)?)
            }
        }
    }
}

/// Concatenates the saved batches of a run directory into the samples and traces tables,
/// ordered by sample then controller (batch order does not matter).
pub fn gather(dir: &Path) -> Result<(polars::prelude::DataFrame, polars::prelude::DataFrame)> {
    use polars::prelude::*;
    let bd = dir.join(BATCH_DIR);
    let ranges = saved_ranges(dir)?;
    let mut samples = Vec::new();
    let mut traces = Vec::new();
    for &(a, b) in &ranges {
        samples.push(output::read_parquet(&bd.join(batch_name(a, b)))?);
        let tp = bd.join(traces_name(a, b));
        if tp.exists() {
            traces.push(output::read_parquet(&tp)?);
        }
    }
    let concat = |dfs: Vec<DataFrame>| -> Result<Option<DataFrame>> {
        let mut it = dfs.into_iter();
        let Some(mut first) = it.next() else {
            return Ok(None);
        };
        for df in it {
            first.vstack_mut(&df)?;
        }
        // One chunk per column, so the written file does not depend on how the run was batched.
        first.rechunk_mut();
        Ok(Some(first))
    };
    let samples = concat(samples)?.context("no completed batch in the run directory")?;
    let traces = match concat(traces)? {
        Some(t) => t,
        None => output::traces::traces_frame(&[])?,
    };
    Ok((samples, traces))
}

/// The study's requirements against the outcomes. Probabilities are judged by their one-sided
/// upper Clopper-Pearson limit at the study's confidence (the two-sided interval at `2c - 1`);
/// settling quantiles count unsettled runs as infinitely slow.
pub fn check_requirements(study: &Study, rows: &[SampleRow]) -> Vec<RequirementCheck> {
    use crate::sim::Status;
    let req = &study.requirements;
    let applies: Vec<&str> = if req.controllers.is_empty() {
        study.controllers.iter().map(|c| c.name.as_str()).collect()
    } else {
        req.controllers.iter().map(String::as_str).collect()
    };
    let conf = req.confidence;
    let upper = |k: u64, n: u64| stats::clopper_pearson(k, n, 2.0 * conf - 1.0).1;
    let pct = (conf * 100.0).round();
    let mut out = Vec::new();
    for ctrl in study
        .controllers
        .iter()
        .map(|c| c.name.as_str())
        .filter(|c| applies.contains(c))
    {
        let mine: Vec<&SampleRow> = rows.iter().filter(|r| r.controller == ctrl).collect();
        let n = mine.len() as u64;
        let left = mine
            .iter()
            .filter(|r| r.outcome.status.left_funnel())
            .count() as u64;
        let failed = mine
            .iter()
            .filter(|r| matches!(r.outcome.status, Status::BarrierBreached | Status::Diverged))
            .count() as u64;
        if let Some(limit) = req.max_p_leave_funnel {
            let v = upper(left, n);
            out.push(RequirementCheck { controller: ctrl.into(), requirement: format!("P(leave funnel) < {limit} at {pct}% confidence ({left} of {n} left; one-sided upper limit)"), value: v, limit, pass: v < limit });
        }
        if let Some(limit) = req.max_p_breach_or_diverge {
            let v = upper(failed, n);
            out.push(RequirementCheck { controller: ctrl.into(), requirement: format!("P(breach or diverge) < {limit} at {pct}% confidence ({failed} of {n}; one-sided upper limit)"), value: v, limit, pass: v < limit });
        }
        for (j, ch) in ["rho", "theta", "psi"].iter().enumerate() {
            if let Some(limit) = req.max_settling_p95_s[j] {
                let mut t: Vec<f64> = mine
                    .iter()
                    .map(|r| {
                        r.outcome.channels[j]
                            .settling_time_s
                            .unwrap_or(f64::INFINITY)
                    })
                    .collect();
                t.sort_by(f64::total_cmp);
                let v = quantile_linear(&t, 0.95);
                out.push(RequirementCheck {
                    controller: ctrl.into(),
                    requirement: format!(
                        "settling time of {ch}_e, 95th percentile (unsettled = inf) <= {limit} s"
                    ),
                    value: v,
                    limit,
                    pass: v <= limit,
                });
            }
        }
    }
    out
}

/// Linear-interpolation quantile of sorted data (NaN for no data; infinities propagate).
pub fn quantile_linear(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = p * (sorted.len() - 1) as f64;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    if lo == hi || sorted[lo] == sorted[hi] {
        sorted[lo]
    } else {
        sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn linear_quantiles() {
        let v = [1.0, 2.0, 3.0, 4.0, 10.0];
        assert_eq!(quantile_linear(&v, 0.5), 3.0);
        assert!((quantile_linear(&v, 0.9) - 7.6).abs() < 1e-12);
        assert_eq!(quantile_linear(&[1.0, f64::INFINITY], 0.95), f64::INFINITY);
    }
}
