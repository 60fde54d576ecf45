//! The `auvmc` command line: a thin layer over the library. Exit codes: 0 done (and every
//! requirement holds), 1 a requirement or a verification failed, 2 bad input (study file, flags),
//! 3 a run-time failure, 130 interrupted (completed batches are kept; `--resume` finishes).

use anyhow::{Context, Result};
use auvmc::backend::{self, Backend, BackendChoice};
use auvmc::run::{resume_study, run_study, ResumeMismatch, RunOptions};
use auvmc::study::{load_study, Study, StudyError};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[derive(Parser, Debug)]
#[command(
    name = "auvmc",
    version,
    about = "Monte Carlo robustness analysis of AUV trajectory-tracking controllers"
)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a study (the default command: `auvmc STUDY` is `auvmc run STUDY`).
    Run(RunArgs),
    /// Check a study file without running it.
    Validate {
        /// The study file.
        study: PathBuf,
    },
    /// Regenerate report.html of a run directory from its saved data (no re-simulation); of the
    /// --out directory of `rare` / `falsify`, their sections (from rare.json / falsify.json).
    Report {
        /// The run directory (or a `rare` / `falsify` output directory).
        run_dir: PathBuf,
    },
    /// Replay one sample of a run alone on the CPU reference path, with a full trace.
    Replay {
        run_dir: PathBuf,
        #[arg(long)]
        sample: u32,
        #[arg(long)]
        controller: String,
        /// Write the trace (every step) as CSV here.
        #[arg(long)]
        trace_csv: Option<PathBuf>,
    },
    /// Measure throughput (sample-steps per second) of every backend.
    Bench(auvmc::bench::BenchOptions),
    /// Estimate a rare failure probability by subset simulation (writes rare.json).
    Rare(RareArgs),
    /// Search the uncertain quantities for a failing run (CMA-ES; writes falsify.parquet).
    Falsify(FalsifyArgs),
    /// Run the same samples on the GPU and CPU paths and compare them.
    Verify {
        study: PathBuf,
        /// Samples to compare (default: min(study samples, 256)).
        #[arg(long)]
        samples: Option<u32>,
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Merge the shard directories of a study (`run --shard K/M`) into one complete run directory.
    Merge {
        /// The merged run directory (must not exist or be empty).
        out_dir: PathBuf,
        /// Every shard directory of the study (K = 0 .. M-1, in any order).
        #[arg(required = true)]
        shard_dirs: Vec<PathBuf>,
    },
    /// Write (and with --submit, submit) the Slurm jobs of a study: an array job of shards, then the merge.
    Slurm(SlurmArgs),
    /// Print the Kubernetes Indexed Job that runs a study's shards (with --merge: the merge Job).
    K8s(K8sArgs),
    /// Sobol' indices of the study's uncertain quantities from a Saltelli design (n_base (d + 2) runs per controller); writes DIR/sobol.parquet.
    Sobol(SobolArgs),
}

#[derive(Args, Debug, Clone)]
struct SobolArgs {
    /// The study file.
    study: PathBuf,
    /// Rows of the Saltelli design, a power of two (default: the study's [sensitivity] n_base).
    #[arg(long, value_name = "N")]
    n_base: Option<u64>,
    /// The output directory (created; sobol.parquet and study.resolved.toml land in it).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Override the seed (it scrambles the Sobol sequence).
    #[arg(long)]
    seed: Option<u64>,
    /// Where to integrate.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
    /// CPU threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(Args, Debug, Clone)]
struct SlurmArgs {
    /// The study file.
    study: PathBuf,
    /// Number of shards M (array tasks).
    #[arg(long, value_name = "M")]
    shards: u32,
    /// The job directory (on a file system the compute nodes share); the merged run lands in DIR/merged.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Slurm partition of both jobs.
    #[arg(long, value_name = "P")]
    partition: Option<String>,
    /// Wall-time limit of each task and of the merge (HH:MM:SS).
    #[arg(long, value_name = "HH:MM:SS")]
    time: Option<String>,
    /// GPUs per array task.
    #[arg(long, value_name = "G")]
    gpus_per_task: Option<u32>,
    /// CPUs per array task (each shard then runs that many threads).
    #[arg(long, value_name = "C")]
    cpus_per_task: Option<u32>,
    /// Where the shards integrate.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
    /// Override the number of samples.
    #[arg(long)]
    samples: Option<u32>,
    /// Override the seed.
    #[arg(long)]
    seed: Option<u64>,
    /// The auvmc binary the jobs run (default: this one; it must be reachable from the compute nodes).
    #[arg(long, value_name = "PATH")]
    auvmc: Option<PathBuf>,
    /// Submit both jobs with sbatch (the merge afterok on the array) and print their ids.
    #[arg(long)]
    submit: bool,
}

#[derive(Args, Debug, Clone)]
struct K8sArgs {
    /// The study file.
    study: PathBuf,
    /// Number of shards M (completions of the Indexed Job).
    #[arg(long, value_name = "M")]
    shards: u32,
    /// The container image (auvmc on its PATH, and /bin/sh).
    #[arg(long)]
    image: String,
    /// Pods running at once (default: M).
    #[arg(long)]
    parallelism: Option<u32>,
    /// The PersistentVolumeClaim (ReadWriteMany) mounted at /data in every pod.
    #[arg(long, default_value = "auvmc-data")]
    pvc: String,
    /// Name of the Kubernetes objects (default: auvmc-<study name>); the run lives in /data/<name>.
    #[arg(long)]
    name: Option<String>,
    /// GPUs per pod (nvidia.com/gpu).
    #[arg(long, value_name = "G")]
    gpus_per_pod: Option<u32>,
    /// CPUs per pod (request and limit; each shard then runs that many threads).
    #[arg(long, value_name = "C")]
    cpus_per_pod: Option<u32>,
    /// Where the shards integrate.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
    /// Override the number of samples.
    #[arg(long)]
    samples: Option<u32>,
    /// Override the seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Print the merge Job (the second step, once the shards' Job is complete).
    #[arg(long)]
    merge: bool,
}

#[derive(Args, Debug, Clone)]
struct RunArgs {
    /// The study file (studies/*.toml).
    #[arg(required = true)]
    study: Option<PathBuf>,
    /// Override the number of samples.
    #[arg(long)]
    samples: Option<u32>,
    /// Override the seed.
    #[arg(long)]
    seed: Option<u64>,
    /// The run directory itself (must not exist or be empty).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Continue an interrupted run in RUN_DIR.
    #[arg(long, value_name = "RUN_DIR", conflicts_with = "out")]
    resume: Option<PathBuf>,
    /// Where to integrate.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
    /// Samples per saved batch.
    #[arg(long, default_value_t = 4096)]
    batch_size: u32,
    /// CPU threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Run only shard K of M (K = 0 .. M-1) into a shard directory (`auvmc merge` joins them); `auto`: K and M from a Slurm array task or a Kubernetes Indexed Job.
    #[arg(long, value_name = "K/M|auto")]
    shard: Option<String>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

/// What `rare` and `falsify` share.
#[derive(Args, Debug, Clone)]
struct SearchArgs {
    /// The study file.
    study: PathBuf,
    /// The controller (default: the first the requirements name, else the first).
    #[arg(long)]
    controller: Option<String>,
    /// Which runs count as failures.
    #[arg(long, value_enum, default_value_t = auvmc::rare::Event::LeaveFunnel)]
    event: auvmc::rare::Event,
    /// Seed of the search's random numbers (default: the study's seed).
    #[arg(long)]
    seed: Option<u64>,
    /// The output directory (new or empty).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Where to integrate.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
    /// CPU threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(Args, Debug, Clone)]
struct RareArgs {
    #[command(flatten)]
    common: SearchArgs,
    /// Conditional probability of each level, in (0, 0.5].
    #[arg(long, default_value_t = 0.1)]
    p0: f64,
    /// Simulations per level.
    #[arg(long, default_value_t = 1000)]
    per_level: usize,
    /// Most levels after the first.
    #[arg(long, default_value_t = 20)]
    max_levels: usize,
    /// Failing points listed in rare.json, each with a pinned study that reproduces it.
    #[arg(long, default_value_t = 10)]
    report: usize,
    /// Independent subset simulations (seeds S, S+1, ...); the estimate is their mean and, with
    /// 2 or more, rare.json has the cov measured from their scatter.
    #[arg(long, default_value_t = 1)]
    replicas: usize,
}

#[derive(Args, Debug, Clone)]
struct FalsifyArgs {
    #[command(flatten)]
    common: SearchArgs,
    /// Most simulations of the search (and of the random-search baseline).
    #[arg(long, default_value_t = 2000)]
    budget: usize,
    /// Points per CMA-ES generation (one batch).
    #[arg(long, default_value_t = 64)]
    population: usize,
    /// Half-width of the search box, in standard deviations of each quantity's distribution.
    #[arg(long, default_value_t = 5.0)]
    z_box: f64,
    /// Initial CMA-ES step size, in standard deviations.
    #[arg(long, default_value_t = 1.5)]
    sigma0: f64,
    /// Do not run the random-search baseline.
    #[arg(long)]
    no_baseline: bool,
    /// Go on to the budget after the first failure.
    #[arg(long)]
    full_budget: bool,
}

/// An error with the exit code it maps to.
struct Failure {
    code: u8,
    error: anyhow::Error,
}

impl From<anyhow::Error> for Failure {
    fn from(error: anyhow::Error) -> Self {
        let bad_input = error.downcast_ref::<StudyError>().is_some()
            || error.downcast_ref::<ResumeMismatch>().is_some()
            || error.downcast_ref::<auvmc::cluster::Refused>().is_some()
            || error
                .downcast_ref::<auvmc::rare::RareInputError>()
                .is_some();
        let code = if bad_input {
            2
        } else if error
            .downcast_ref::<auvmc::rare::drive::Interrupted>()
            .is_some()
        {
            130
        } else {
            3
        };
        Failure { code, error }
    }
}

impl From<StudyError> for Failure {
    fn from(e: StudyError) -> Self {
        Failure {
            code: 2,
            error: e.into(),
        }
    }
}

fn main() -> ExitCode {
    // Mesa's Vulkan device-select layer connects to a display server only to rank GPUs for
    // presentation, and prints "XDG_RUNTIME_DIR is invalid" on headless machines; compute does not
    // need it. Set before any thread starts, and only if the user has not chosen.
    if std::env::var_os("NODEVICE_SELECT").is_none() {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
    let missing = auvmc::cpu::missing_target_features();
    if !missing.is_empty() {
        eprintln!("error: {}", auvmc::cpu::advice(&missing));
        return ExitCode::from(3);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Run(args)) => cmd_run(args),
        Some(Command::Validate { study }) => cmd_validate(study),
        Some(Command::Verify {
            study,
            samples,
            seed,
        }) => cmd_verify(study, samples, seed),
        Some(Command::Bench(args)) => cmd_bench(args),
        Some(Command::Rare(args)) => cmd_rare(args),
        Some(Command::Falsify(args)) => cmd_falsify(args),
        Some(Command::Report { run_dir }) => cmd_report(run_dir),
        Some(Command::Replay {
            run_dir,
            sample,
            controller,
            trace_csv,
        }) => cmd_replay(run_dir, sample, controller, trace_csv),
        Some(Command::Merge {
            out_dir,
            shard_dirs,
        }) => cmd_merge(out_dir, shard_dirs),
        Some(Command::Slurm(args)) => cmd_slurm(args),
        Some(Command::K8s(args)) => cmd_k8s(args),
        Some(Command::Sobol(args)) => cmd_sobol(args),
        None => cmd_run(cli.run),
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(f) => {
            eprintln!("error: {:#}", f.error);
            ExitCode::from(f.code)
        }
    }
}

fn load(path: &std::path::Path, samples: Option<u32>, seed: Option<u64>) -> Result<Study> {
    let mut study = load_study(path)?;
    if let Some(n) = samples {
        study.samples = n;
    }
    if let Some(s) = seed {
        study.seed = s;
    }
    study.validate()?;
    for w in study.warnings() {
        eprintln!("warning: {w}");
    }
    Ok(study)
}

/// Commands other than `run` take a sweep study at its written values: say so.
fn warn_sweep(study: &Study, command: &str) {
    if study.sweep.is_some() {
        eprintln!("warning: auvmc {command} ignores [sweep]: it uses the study's own values of the swept keys (auvmc run runs the sweep)");
    }
}

fn cmd_run(args: RunArgs) -> Result<u8, Failure> {
    let resume = args.resume.clone();
    let study_path = args.study.clone().context("a study file is required")?;
    let shard = match &args.shard {
        None => None,
        Some(spec) => {
            let (s, line) = auvmc::cluster::shard::ShardSpec::parse(spec)?
                .resolve(|k| std::env::var(k).ok())?;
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
    // Only `--backend gpu` can fail (auto falls back on the CPU).
    let (backend, line) = backend::select(args.backend, args.threads).context("--backend gpu")?;
    if let Some(line) = line {
        eprintln!("{line}");
    }
    let interrupt = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupt.clone();
        let _ = ctrlc::set_handler(move || {
            if flag.swap(true, Ordering::SeqCst) {
                eprintln!("\nsecond interrupt: exiting now (completed batches are on disk)");
                std::process::exit(130);
            }
            eprintln!("\ninterrupt: finishing the batch in flight, then stopping (Ctrl-C again to exit at once)");
        });
    }
    let opts = RunOptions {
        out: args.out.clone(),
        resume,
        quiet: args.quiet,
        batch_size: args.batch_size,
        interrupt,
        command_line: std::env::args().collect(),
        shard,
    };
    let sobol = study.sensitivity.method == auvmc::study::SensitivityMethod::Sobol;
    if study.sweep.is_some() {
        if sobol {
            eprintln!("warning: [sensitivity] method = \"sobol\" is not evaluated at the points of a sweep (each point gets its Spearman table); run auvmc sobol on a point's study for its indices");
        }
        return cmd_sweep(&study, &study_path, backend.as_ref(), &opts);
    }
    if sobol && shard.is_none() {
        eprintln!(
            "sensitivity: method = \"sobol\": after the {} samples, a Saltelli design of n_base = {} rows: {} more runs (n_base (d + 2) per controller, d = {} quantities)",
            study.samples,
            study.sensitivity.n_base,
            auvmc::sobol::cost(&study, study.sensitivity.n_base),
            study.quantities.len()
        );
    }
    let res = run_study(&study, backend.as_ref(), &opts)?;
    if res.interrupted {
        eprintln!(
            "interrupted after {} of {} samples; resume with: auvmc run {} --resume {}",
            res.samples_done,
            res.shard.map_or(study.samples, |s| {
                let (a, b) = s.range(study.samples);
                b - a
            }),
            study_path.display(),
            res.dir.display()
        );
        return Ok(130);
    }
    if let Some(s) = res.shard {
        if sobol {
            eprintln!("sensitivity: method = \"sobol\": a shard computes no indices; after the merge: auvmc sobol {} --out MERGED_DIR", study_path.display());
        }
        let (a, b) = s.range(study.samples);
        println!(
            "shard {s}: samples {a}..{b} of {} done; merge every shard with: auvmc merge OUT_DIR SHARD_DIR...",
            study.samples
        );
        println!("shard: {}", res.dir.display());
        return Ok(0);
    }
    if sobol {
        let s = auvmc::sobol::add_to_run(&study, backend.as_ref(), &res.dir, args.quiet)
            .context("the Sobol' indices of [sensitivity] method = \"sobol\"")?;
        eprintln!(
            "sensitivity: Sobol' indices from {} runs: {}",
            s.runs,
            res.dir.join(auvmc::sobol::SOBOL_FILE).display()
        );
    }
    println!("{}", res.summary_md);
    println!("results: {}", res.dir.display());
    Ok(match res.verdict().passed() {
        Some(false) => 1,
        _ => 0,
    })
}

/// `auvmc run` of a study with `[sweep]`: one run directory per point, then sweep.parquet and the
/// sweep's report. Exit 0 when every requirement holds at every point (or none is stated), 1 when
/// one fails at some point.
fn cmd_sweep(
    study: &Study,
    study_path: &std::path::Path,
    backend: &dyn Backend,
    opts: &RunOptions,
) -> Result<u8, Failure> {
    let (points, one, all) = auvmc::sweep::cost(study);
    if !opts.quiet || opts.resume.is_none() {
        eprintln!(
            "sweep: {points} points x {one} runs ({} samples x {} controllers, the same draws at every point) = {all} runs",
            study.samples,
            study.controllers.len()
        );
    }
    let res = auvmc::sweep::run_sweep(study, backend, opts)?;
    if res.interrupted {
        eprintln!(
            "interrupted after {} of {points} points; resume with: auvmc run {} --resume {}",
            res.points_done,
            study_path.display(),
            res.dir.display()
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
    Ok(match res.verdict().passed() {
        Some(false) => 1,
        _ => 0,
    })
}

/// The interrupt flag of a search (Ctrl-C: stop after the batch in flight).
fn search_interrupt() -> Arc<AtomicBool> {
    let interrupt = Arc::new(AtomicBool::new(false));
    let flag = interrupt.clone();
    let _ = ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!(
            "\ninterrupt: stopping after the batch in flight (every evaluated point is on disk)"
        );
    });
    interrupt
}

/// The study, the seed and the backend of a search; hints of bad input on stderr.
fn search_setup(a: &SearchArgs) -> Result<(Study, u64, Box<dyn Backend>), Failure> {
    let study = load(&a.study, None, None)?;
    warn_sweep(&study, "rare/falsify");
    let seed = a.seed.unwrap_or(study.seed);
    let (backend, line) = backend::select(a.backend, a.threads).context("--backend gpu")?;
    if let Some(line) = line {
        eprintln!("{line}");
    }
    Ok((study, seed, backend))
}

fn rare_failure(e: anyhow::Error) -> Failure {
    if let Some(r) = e.downcast_ref::<auvmc::rare::RareInputError>() {
        if let Some(h) = &r.hint {
            eprintln!("hint: {h}");
        }
    }
    Failure::from(e)
}

fn cmd_rare(args: RareArgs) -> Result<u8, Failure> {
    let (study, seed, backend) = search_setup(&args.common)?;
    let opts = auvmc::rare::drive::RareOptions {
        controller: args.common.controller.clone(),
        event: args.common.event,
        subset: auvmc::rare::subset::SubsetOptions {
            p0: args.p0,
            per_level: args.per_level,
            max_levels: args.max_levels,
            seed,
            ..Default::default()
        },
        out: args.common.out.clone(),
        max_reported: args.report,
        replicas: args.replicas,
        interrupt: search_interrupt(),
    };
    auvmc::rare::drive::check_rare(&study, &opts).map_err(|e| rare_failure(e.into()))?;
    let r = auvmc::rare::drive::rare(&study, backend.as_ref(), &opts).map_err(rare_failure)?;
    println!(
        "P({}) of {} = {:.3e} (cov {:.2}; Au-Beck {:.2}, up to {:.2} with correlated levels) from {} runs in {}{}",
        r.event.name(),
        r.controller,
        r.p,
        r.cov,
        r.cov_au_beck,
        r.cov_upper,
        r.runs,
        match r.replicas.len() {
            1 => format!("{} levels", r.levels.len()),
            k => format!("{k} replicas"),
        },
        if r.converged {
            ""
        } else {
            " (stopped at --max-levels before the failure domain)"
        }
    );
    for w in &r.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(c) = r.cov_between_replicas {
        println!(
            "{} replicas: cov of the mean {c:.2} measured from their scatter",
            r.replicas.len()
        );
    }
    println!(
        "plain Monte Carlo with {} runs: cov {:.2}, {:.2} failures expected, P(no failure) = {:.3}",
        r.plain_mc.runs, r.plain_mc.cov, r.plain_mc.expected_failures, r.plain_mc.p_no_failure
    );
    if let Some(f) = r.failures.first() {
        if let Some(cmd) = &f.replay {
            println!(
                "most severe failure ({}, score {:.3}): {cmd}",
                f.status, f.score
            );
        }
    }
    println!("results: {}", args.common.out.join("rare.json").display());
    Ok(0)
}

fn cmd_falsify(args: FalsifyArgs) -> Result<u8, Failure> {
    let (study, seed, backend) = search_setup(&args.common)?;
    let opts = auvmc::rare::drive::FalsifyOptions {
        controller: args.common.controller.clone(),
        event: args.common.event,
        search: auvmc::rare::cmaes::SearchOptions {
            population: args.population,
            budget: args.budget,
            z_box: args.z_box,
            sigma0: args.sigma0,
            stop_at_failure: !args.full_budget,
            seed,
        },
        out: args.common.out.clone(),
        baseline: !args.no_baseline,
        interrupt: search_interrupt(),
    };
    auvmc::rare::drive::check_falsify(&study, &opts).map_err(|e| rare_failure(e.into()))?;
    let r = auvmc::rare::drive::falsify(&study, backend.as_ref(), &opts).map_err(rare_failure)?;
    let line = |s: &auvmc::rare::drive::SearchSummary| match s.first_failure {
        Some(n) => format!(
            "{}: first failure after {n} simulations (best score {:.3}, {})",
            s.method, s.best.score, s.best.status
        ),
        None => format!(
            "{}: no failure in {} simulations (best score {:.3})",
            s.method, s.evaluations, s.best.score
        ),
    };
    println!("{}", line(&r.cmaes));
    if let Some(rs) = &r.random_search {
        println!("{}", line(rs));
    }
    if let Some(cmd) = &r.cmaes.best.replay {
        println!("best point: {cmd}");
    }
    println!(
        "results: {}",
        args.common.out.join("falsify.json").display()
    );
    Ok(if r.cmaes.first_failure.is_some() {
        1
    } else {
        0
    })
}

fn cmd_validate(path: PathBuf) -> Result<u8, Failure> {
    let study = load(&path, None, None)?;
    println!(
        "{}: ok ({} samples, {} controllers, {} uncertain quantities, horizon {} s, dt {} s)",
        path.display(),
        study.samples,
        study.controllers.len(),
        study.quantities.len(),
        study.horizon_s,
        study.dt_s
    );
    if study.sweep.is_some() {
        let (points, one, all) = auvmc::sweep::cost(&study);
        println!("sweep: {points} points x {one} runs = {all} runs");
    }
    Ok(0)
}

fn cmd_verify(path: PathBuf, samples: Option<u32>, seed: Option<u64>) -> Result<u8, Failure> {
    let mut study = load(&path, None, seed)?;
    warn_sweep(&study, "verify");
    study.samples = samples.unwrap_or(study.samples.min(256));
    study.validate()?;
    let gpu = auvmc::backend::gpu::GpuBackend::new()
        .context("verify needs a GPU adapter (none found)")?;
    eprintln!(
        "verify: {} samples on {} against the CPU path (f32 and f64)",
        study.samples,
        gpu.device()
    );
    let sampler = study.sampler();
    let instances: Vec<_> = (0..study.samples)
        .map(|i| sampler.draw(&study, i).instance)
        .collect();
    let setups: Vec<_> = study
        .controllers
        .iter()
        .enumerate()
        .map(|(c, nc)| (nc.name.clone(), study.setup(c)))
        .collect();
    let report = auvmc::verify::verify(&setups, &instances, &gpu).context("verify")?;
    println!("{report}");
    Ok(if report.passed() { 0 } else { 1 })
}

fn cmd_sobol(args: SobolArgs) -> Result<u8, Failure> {
    let study = load(&args.study, None, args.seed)?;
    warn_sweep(&study, "sobol");
    let n_base = args.n_base.unwrap_or(study.sensitivity.n_base);
    if let Err(e) = auvmc::stats::sobol::check_n_base(n_base) {
        let hi = n_base.clamp(2, 1 << 16).next_power_of_two().min(1 << 16);
        return Err(Failure {
            code: 2,
            error: anyhow::anyhow!(
                "--n-base {n_base}: {e}\n  hint: use {} or {hi} (a Sobol sequence's nets have 2^k points)",
                (hi / 2).max(2)
            ),
        });
    }
    if study.quantities.is_empty() {
        return Err(Failure {
            code: 2,
            error: anyhow::anyhow!(
                "{}: no uncertain quantity, so there is nothing to attribute variance to\n  hint: list the quantities in [uncertainty]",
                args.study.display()
            ),
        });
    }
    let (backend, line) = backend::select(args.backend, args.threads).context("--backend gpu")?;
    if let Some(line) = line {
        eprintln!("{line}");
    }
    eprintln!(
        "sobol: n_base = {n_base}, {} quantities, {} controllers: {} runs (n_base (d + 2) per controller)",
        study.quantities.len(),
        study.controllers.len(),
        auvmc::sobol::cost(&study, n_base)
    );
    let res = auvmc::sobol::run_sobol(&study, backend.as_ref(), n_base, &args.out, false)?;
    println!(
        "sobol: {} runs; indices: {}",
        res.runs,
        res.dir.join(auvmc::sobol::SOBOL_FILE).display()
    );
    Ok(0)
}

fn cmd_bench(opts: auvmc::bench::BenchOptions) -> Result<u8, Failure> {
    let study = load(&opts.study, None, None)?;
    warn_sweep(&study, "bench");
    let report = auvmc::bench::run(&study, &opts, |line| println!("{line}"))?;
    let path = auvmc::bench::write_json(&report, opts.json.as_deref())?;
    println!("bench results: {}", path.display());
    Ok(0)
}

fn cmd_report(run_dir: PathBuf) -> Result<u8, Failure> {
    if auvmc::sweep::is_sweep_dir(&run_dir) {
        let d = auvmc::sweep::load(&run_dir)
            .with_context(|| format!("reading the sweep directory {}", run_dir.display()))?;
        let path = auvmc::report::sweep::render(&d)?;
        println!("report: {}", path.display());
        return Ok(0);
    }
    let path = auvmc::report::render(&run_dir)
        .with_context(|| format!("rendering the report of {}", run_dir.display()))?;
    println!("report: {}", path.display());
    Ok(0)
}

fn cmd_replay(
    run_dir: PathBuf,
    sample: u32,
    controller: String,
    trace_csv: Option<PathBuf>,
) -> Result<u8, Failure> {
    let (outcome, rows) =
        auvmc::replay::replay(&run_dir, sample, &controller).with_context(|| {
            format!(
                "replaying sample {sample} of {controller} from {}",
                run_dir.display()
            )
        })?;
    println!(
        "sample {sample}, controller {controller}: {}",
        serde_json::to_string_pretty(&outcome).context("outcome")?
    );
    if let Some(path) = trace_csv {
        auvmc::replay::write_trace_csv(&path, sample, &controller, rows)?;
        println!("trace: {}", path.display());
    }
    Ok(0)
}

fn cmd_merge(out_dir: PathBuf, shard_dirs: Vec<PathBuf>) -> Result<u8, Failure> {
    if shard_dirs
        .first()
        .is_some_and(|d| auvmc::sweep::is_sweep_dir(d))
    {
        let res = auvmc::sweep::merge_sweep(&out_dir, &shard_dirs, std::env::args().collect())?;
        println!("{}", res.summary_md);
        println!(
            "merged {} shards of a sweep: {}",
            shard_dirs.len(),
            res.dir.display()
        );
        return Ok(match res.verdict().passed() {
            Some(false) => 1,
            _ => 0,
        });
    }
    let res = auvmc::cluster::merge::merge(&out_dir, &shard_dirs, std::env::args().collect())?;
    println!("{}", res.summary_md);
    println!("merged {} shards: {}", res.shards, res.dir.display());
    Ok(match res.verdict().passed() {
        Some(false) => 1,
        _ => 0,
    })
}

fn backend_word(b: BackendChoice) -> String {
    use clap::ValueEnum;
    b.to_possible_value()
        .map_or("auto".to_string(), |v| v.get_name().to_string())
}

fn cmd_slurm(args: SlurmArgs) -> Result<u8, Failure> {
    use auvmc::cluster::slurm;
    let study = load(&args.study, args.samples, args.seed)?;
    let auvmc = match args.auvmc {
        Some(p) => p,
        None => {
            std::env::current_exe().context("locating this auvmc binary (pass --auvmc PATH)")?
        }
    };
    let opts = slurm::SlurmOptions {
        shards: args.shards,
        out: args.out,
        partition: args.partition,
        time: args.time,
        gpus_per_task: args.gpus_per_task,
        cpus_per_task: args.cpus_per_task,
        backend: backend_word(args.backend),
        auvmc,
    };
    let jobs = slurm::write_jobs(&study, &opts)?;
    println!("wrote {}", jobs.shards_sbatch.display());
    println!("wrote {}", jobs.merge_sbatch.display());
    if !args.submit {
        println!(
            "submit with: auvmc slurm ... --submit, or: sbatch {} and sbatch --dependency=afterok:ARRAY_JOB_ID {}",
            jobs.shards_sbatch.display(),
            jobs.merge_sbatch.display()
        );
        return Ok(0);
    }
    let ids = slurm::submit(&jobs).context("submitting the jobs")?;
    println!(
        "submitted: shards array job {} ({} tasks), merge job {} (afterok:{})",
        ids.shards_job, jobs.shards, ids.merge_job, ids.shards_job
    );
    println!("shards job id: {}", ids.shards_job);
    println!("merge job id: {}", ids.merge_job);
    println!(
        "watch with: squeue -j {},{}; the merged run lands in {}",
        ids.shards_job,
        ids.merge_job,
        jobs.merged.display()
    );
    Ok(0)
}

fn cmd_k8s(args: K8sArgs) -> Result<u8, Failure> {
    use auvmc::cluster::k8s;
    let study = load(&args.study, args.samples, args.seed)?;
    let opts = k8s::K8sOptions {
        shards: args.shards,
        image: args.image,
        parallelism: args.parallelism,
        pvc: args.pvc,
        name: args.name,
        gpus_per_pod: args.gpus_per_pod,
        cpus_per_pod: args.cpus_per_pod,
        backend: backend_word(args.backend),
        merge: args.merge,
    };
    print!("{}", k8s::yaml(&k8s::manifests(&study, &opts)?)?);
    Ok(0)
}
