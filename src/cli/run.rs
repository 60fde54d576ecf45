//! `auvmc run STUDY` (also `auvmc STUDY`): a study's samples into a run directory, a sweep
//! (`[sweep]`) into a sweep directory, or one shard of either. Exit 0 when every requirement
//! holds (or none is stated; always for a shard), 1 when one fails, 2 bad input, 3 a run-time
//! failure, 130 interrupted.

use super::{load, run_interrupt, select_backend, verdict_code, Failure};
use anyhow::Context;
use auvmc::analysis::run::{resume_study, run_study, RunOptions};
use auvmc::backend::{Backend, BackendChoice};
use auvmc::output::shard::ShardSpec;
use auvmc::study::{SensitivityMethod, Study};
use clap::Args;
use std::path::{Path, PathBuf};

/// `--batch-size` when not given.
const DEFAULT_BATCH_SIZE: u32 = 4096;

#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// The study file (studies/*.toml).
    #[arg(required = true)]
    pub study: Option<PathBuf>,
    /// Override the number of samples.
    #[arg(long)]
    pub samples: Option<u32>,
    /// Override the seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// The run directory itself (must not exist or be empty).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Continue an interrupted run in RUN_DIR.
    #[arg(long, value_name = "RUN_DIR", conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    /// Where to integrate.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Samples per saved batch.
    #[arg(long, default_value_t = DEFAULT_BATCH_SIZE)]
    pub batch_size: u32,
    /// CPU threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run only shard K of M (K = 0 .. M-1) into a shard directory (`auvmc merge` joins them); `auto`: K and M from a Slurm array task or a Kubernetes Indexed Job.
    #[arg(long, value_name = "K/M|auto")]
    pub shard: Option<String>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(args: RunArgs) -> Result<u8, Failure> {
    let resume = args.resume.clone();
    let study_path = args.study.clone().context("a study file is required")?;
    let shard = match &args.shard {
        None => None,
        Some(spec) => {
            let (s, line) = ShardSpec::parse(spec)?.resolve(|k| std::env::var(k).ok())?;
            if let Some(line) = line {
                eprintln!("{line}");
            }
            Some(s)
        }
    };
    let mut study = load(&study_path, args.samples, args.seed)?;
    if let Some(dir) = &resume {
        // Resume the study the run started with; refuse if the file (with the flags) changed since.
        study = resume_study(dir, &study, &study_path)?;
    }
    let backend = select_backend(args.backend, args.threads)?;
    let opts = RunOptions {
        out: args.out.clone(),
        resume,
        quiet: args.quiet,
        batch_size: args.batch_size,
        interrupt: run_interrupt(),
        command_line: std::env::args().collect(),
        shard,
    };
    let sobol = study.sensitivity.method == SensitivityMethod::Sobol;
    if study.sweep.is_some() {
        return sweep(&study, &study_path, &args, backend.as_ref(), &opts);
    }
    if sobol && shard.is_none() {
        eprintln!(
            "sensitivity: method = \"sobol\": after the {} samples, a Saltelli design of n_base = {} rows: {} more runs (n_base (d + 2) per controller, d = {} quantities)",
            study.samples,
            study.sensitivity.n_base,
            auvmc::analysis::sobol::cost(&study, study.sensitivity.n_base),
            study.quantities.len()
        );
    }
    let res = run_study(&study, backend.as_ref(), &opts)?;
    if res.interrupted {
        eprintln!(
            "interrupted after {} of {} samples; resume with: {}",
            res.samples_done,
            res.shard.map_or(study.samples, |s| {
                let (a, b) = s.range(study.samples);
                b - a
            }),
            resume_command(&study_path, &args, &res.dir)
        );
        return Ok(130);
    }
    if let Some(s) = res.shard {
        if sobol {
            eprintln!("sensitivity: method = \"sobol\": a shard computes no indices; auvmc merge computes them over the merged samples' study");
        }
        let (a, b) = s.range(study.samples);
        println!(
            "shard {s}: samples {a}..{b} of {} done; merge every shard with: auvmc merge OUT_DIR SHARD_DIR...",
            study.samples
        );
        println!("shard: {}", res.dir.display());
        return Ok(0);
    }
    if let Some(runs) = res.sobol_runs {
        eprintln!(
            "sensitivity: Sobol' indices from {runs} runs: {}",
            res.dir.join(auvmc::output::SOBOL_FILE).display()
        );
    }
    println!("{}", res.summary_md);
    println!("results: {}", res.dir.display());
    Ok(verdict_code(res.verdict()))
}

/// `auvmc run` of a study with `[sweep]`: one run directory per point, then sweep.parquet and the
/// sweep's report. Exit 0 when every requirement holds at every point (or none is stated), 1 when
/// one fails at some point.
fn sweep(
    study: &Study,
    study_path: &Path,
    args: &RunArgs,
    backend: &dyn Backend,
    opts: &RunOptions,
) -> Result<u8, Failure> {
    let (points, one, all) = auvmc::study::sweep::cost(study);
    if !opts.quiet || opts.resume.is_none() {
        eprintln!(
            "sweep: {points} points x {one} runs ({} samples x {} controllers, the same draws at every point) = {all} runs",
            study.samples,
            study.controllers.len()
        );
        if study.sensitivity.method == SensitivityMethod::Sobol && opts.shard.is_none() {
            eprintln!(
                "sensitivity: method = \"sobol\": every point adds a Saltelli design of n_base = {}: {} more runs a point",
                study.sensitivity.n_base,
                auvmc::analysis::sobol::cost(study, study.sensitivity.n_base)
            );
        }
    }
    let res = auvmc::analysis::sweep::run_sweep(study, backend, opts)?;
    if res.interrupted {
        eprintln!(
            "interrupted after {} of {points} points; resume with: {}",
            res.points_done,
            resume_command(study_path, args, &res.dir)
        );
        return Ok(130);
    }
    if let Some(s) = res.shard {
        println!(
            "shard {s} of every point of the sweep done; merge every shard with: auvmc merge OUT_DIR SHARD_DIR..."
        );
        println!("shard: {}", res.dir.display());
        return Ok(0);
    }
    println!("{}", res.summary_md);
    println!("results: {}", res.dir.display());
    Ok(verdict_code(res.verdict()))
}

/// The command that resumes an interrupted run in `dir`: the study file and every flag that
/// shapes the study or the run (`--samples`, `--seed`, `--shard`, `--batch-size`, `--backend`,
/// `--threads`, `--quiet`), so that it is the study the run started with.
fn resume_command(study_path: &Path, args: &RunArgs, dir: &Path) -> String {
    let q = |s: &str| auvmc::cluster::shell_quote(s);
    let mut c = format!("auvmc run {}", q(&study_path.display().to_string()));
    if let Some(n) = args.samples {
        c += &format!(" --samples {n}");
    }
    if let Some(s) = args.seed {
        c += &format!(" --seed {s}");
    }
    if let Some(s) = &args.shard {
        c += &format!(" --shard {}", q(s));
    }
    if args.batch_size != DEFAULT_BATCH_SIZE {
        c += &format!(" --batch-size {}", args.batch_size);
    }
    if args.backend != BackendChoice::Auto {
        c += &format!(" --backend {}", super::slurm::backend_word(args.backend));
    }
    if let Some(t) = args.threads {
        c += &format!(" --threads {t}");
    }
    if args.quiet {
        c += " --quiet";
    }
    c + &format!(" --resume {}", q(&dir.display().to_string()))
}
