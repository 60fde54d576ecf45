//! The `auvmc` command line: a thin layer over the library. Exit codes: 0 done (and every
//! requirement holds), 1 a requirement or a verification failed, 2 bad input (study file, flags),
//! 3 a run-time failure, 130 interrupted (completed batches are kept; `--resume` finishes).

use anyhow::{Context, Result};
use auvmc::backend::cpu::{CpuBackend, Precision};
use auvmc::backend::Backend;
use auvmc::run::{run_study, RunOptions};
use auvmc::study::{load_study, Study, StudyError};
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[derive(Parser, Debug)]
#[command(name = "auvmc", version, about = "Monte Carlo robustness analysis of AUV trajectory-tracking controllers")]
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
    /// Run the same samples on the GPU and CPU paths and compare them.
    Verify {
        study: PathBuf,
        /// Samples to compare (default: min(study samples, 256)).
        #[arg(long)]
        samples: Option<u32>,
        #[arg(long)]
        seed: Option<u64>,
    },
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
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
enum BackendChoice {
    /// A GPU adapter when there is one, else the CPU.
    Auto,
    Gpu,
    Cpu,
}

/// An error with the exit code it maps to.
struct Failure {
    code: u8,
    error: anyhow::Error,
}

impl From<anyhow::Error> for Failure {
    fn from(error: anyhow::Error) -> Self {
        let code = if error.downcast_ref::<StudyError>().is_some() { 2 } else { 3 };
        Failure { code, error }
    }
}

impl From<StudyError> for Failure {
    fn from(e: StudyError) -> Self {
        Failure { code: 2, error: e.into() }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Run(args)) => cmd_run(args),
        Some(Command::Validate { study }) => cmd_validate(study),
        Some(Command::Verify { study, samples, seed }) => cmd_verify(study, samples, seed),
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

fn load(path: &PathBuf, samples: Option<u32>, seed: Option<u64>) -> Result<Study> {
    let mut study = load_study(path)?;
    if let Some(n) = samples {
        study.samples = n;
    }
    if let Some(s) = seed {
        study.seed = s;
    }
    study.validate()?;
    Ok(study)
}

fn cpu_backend(threads: Option<usize>) -> CpuBackend {
    match threads {
        Some(n) => CpuBackend::with_threads(Precision::F64, n),
        None => CpuBackend::new(Precision::F64),
    }
}

fn select_backend(choice: BackendChoice, threads: Option<usize>) -> Result<Box<dyn Backend>> {
    match choice {
        BackendChoice::Cpu => Ok(Box::new(cpu_backend(threads))),
        BackendChoice::Gpu => Ok(Box::new(auvmc::backend::gpu::GpuBackend::new().context("--backend gpu")?)),
        BackendChoice::Auto => match auvmc::backend::gpu::GpuBackend::new() {
            Ok(g) => {
                eprintln!("backend: GPU, {}", g.device());
                Ok(Box::new(g))
            }
            Err(e) => {
                eprintln!("backend: no usable GPU adapter ({e}); running on the CPU path");
                Ok(Box::new(cpu_backend(threads)))
            }
        },
    }
}

fn cmd_run(args: RunArgs) -> Result<u8, Failure> {
    let resume = args.resume.clone();
    let study_path = args.study.clone().context("a study file is required")?;
    let mut study = load(&study_path, args.samples, args.seed)?;
    if let Some(dir) = &resume {
        // Resume the study the run started with; refuse if the file (with the flags) changed since.
        let saved_path = dir.join("study.resolved.toml");
        let saved = std::fs::read_to_string(&saved_path).with_context(|| format!("{} is not a run directory (no study.resolved.toml)", dir.display()))?;
        let saved_study = auvmc::study::parse_study(&saved, &saved_path.display().to_string())?;
        let body = |s: &str| s.lines().filter(|l| !l.starts_with('#')).collect::<Vec<_>>().join("\n");
        if body(&saved_study.resolved_toml()) != body(&study.resolved_toml()) {
            return Err(Failure {
                code: 2,
                error: anyhow::anyhow!("{} (with these flags) is not the study that {} was started with; pass the same --samples/--seed, or start a new run", study_path.display(), dir.display()),
            });
        }
        study = saved_study;
    }
    let backend = select_backend(args.backend, args.threads)?;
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
    };
    let res = run_study(&study, backend.as_ref(), &opts)?;
    if res.interrupted {
        eprintln!("interrupted after {} of {} samples; resume with: auvmc run {} --resume {}", res.samples_done, study.samples, study_path.display(), res.dir.display());
        return Ok(130);
    }
    println!("{}", res.summary_md);
    println!("results: {}", res.dir.display());
    Ok(match res.requirements_pass() {
        Some(false) => 1,
        _ => 0,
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
    Ok(0)
}

fn cmd_verify(path: PathBuf, samples: Option<u32>, seed: Option<u64>) -> Result<u8, Failure> {
    let mut study = load(&path, None, seed)?;
    study.samples = samples.unwrap_or(study.samples.min(256));
    study.validate()?;
    let gpu = auvmc::backend::gpu::GpuBackend::new().context("verify needs a GPU adapter (none found)")?;
    eprintln!("verify: {} samples on {} against the CPU path (f32 and f64)", study.samples, gpu.device());
    let sampler = study.sampler();
    let instances: Vec<_> = (0..study.samples).map(|i| sampler.draw(&study, i).instance).collect();
    let setups: Vec<_> = study.controllers.iter().enumerate().map(|(c, nc)| (nc.name.clone(), study.setup(c))).collect();
    let report = auvmc::verify::verify(&setups, &instances, &gpu).context("verify")?;
    println!("{report}");
    Ok(if report.passed() { 0 } else { 1 })
}
