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
    /// Regenerate report.html of a run directory from its saved data (no re-simulation).
    Report {
        /// The run directory.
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
    Bench(BenchArgs),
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
struct BenchArgs {
    /// The study whose first controller and draws are measured.
    #[arg(long, default_value = "studies/paper.toml")]
    study: PathBuf,
    /// RK4 steps per instance.
    #[arg(long, default_value_t = 200)]
    steps: u32,
    /// Largest instance count (counts go 10^2, 10^3, ... up to this).
    #[arg(long, default_value_t = 1_000_000)]
    max_instances: u32,
    /// Skip a measurement predicted to take longer than this [s].
    #[arg(long, default_value_t = 20.0)]
    budget_s: f64,
    /// Skip the GPU adapters.
    #[arg(long)]
    no_gpu: bool,
    /// Also time the NumPy yardstick (bench/numpy/auv_numpy.py) with python3.
    #[arg(long)]
    numpy: bool,
    /// Where to write the JSON (default: reports/bench-<UTC stamp>.json).
    #[arg(long)]
    json: Option<PathBuf>,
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
        let code = if error.downcast_ref::<StudyError>().is_some() {
            2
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
        Some(Command::Report { run_dir }) => cmd_report(run_dir),
        Some(Command::Replay {
            run_dir,
            sample,
            controller,
            trace_csv,
        }) => cmd_replay(run_dir, sample, controller, trace_csv),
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

fn cpu_backend(threads: Option<usize>) -> CpuBackend {
    match threads {
        Some(n) => CpuBackend::with_threads(Precision::F64, n),
        None => CpuBackend::new(Precision::F64),
    }
}

fn select_backend(choice: BackendChoice, threads: Option<usize>) -> Result<Box<dyn Backend>> {
    match choice {
        BackendChoice::Cpu => Ok(Box::new(cpu_backend(threads))),
        BackendChoice::Gpu => Ok(Box::new(
            auvmc::backend::gpu::GpuBackend::new().context("--backend gpu")?,
        )),
        // A software adapter (lavapipe) is slower than the CPU path: auto takes hardware only,
        // unless AUVMC_ADAPTER names one.
        BackendChoice::Auto => match auvmc::backend::gpu::GpuBackend::with_request(
            &auvmc::backend::gpu::device::AdapterRequest::hardware_from_env(),
            auvmc::backend::gpu::DispatchConfig::from_env(),
        ) {
            Ok(g) => {
                eprintln!("backend: GPU, {}", g.device());
                Ok(Box::new(g))
            }
            Err(e) => {
                eprintln!("backend: CPU path ({e})");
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
        let saved = std::fs::read_to_string(&saved_path).with_context(|| {
            format!(
                "{} is not a run directory (no study.resolved.toml)",
                dir.display()
            )
        })?;
        let saved_study = auvmc::study::parse_study(&saved, &saved_path.display().to_string())?;
        let body = |s: &str| {
            s.lines()
                .filter(|l| !l.starts_with('#'))
                .collect::<Vec<_>>()
                .join("\n")
        };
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
        eprintln!(
            "interrupted after {} of {} samples; resume with: auvmc run {} --resume {}",
            res.samples_done,
            study.samples,
            study_path.display(),
            res.dir.display()
        );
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

fn cmd_bench(args: BenchArgs) -> Result<u8, Failure> {
    use auvmc::bench::{self, BenchConfig, BenchRow};
    let study = load(&args.study, None, None)?;
    let mut counts = Vec::new();
    let mut n = 100u32;
    while n <= args.max_instances {
        counts.push(n);
        n = n.saturating_mul(10);
    }
    let cfg = BenchConfig {
        counts,
        steps: args.steps,
        budget_s: args.budget_s,
        controller: 0,
    };
    println!(
        "bench: controller {} of {}, {} steps of {} s per instance",
        study.controllers[0].name,
        args.study.display(),
        cfg.steps,
        study.dt_s
    );
    println!(
        "{:<8} {:<48} {:>10} {:>14} {:>9} {:>16}",
        "backend", "device", "instances", "sample-steps", "wall [s]", "sample-steps/s"
    );
    let print = |r: &BenchRow| {
        println!(
            "{:<8} {:<48} {:>10} {:>14} {:>9.3} {:>16.0}",
            r.backend, r.device, r.instances, r.sample_steps, r.wall_s, r.sample_steps_per_s
        )
    };
    let mut rows = Vec::new();
    for b in bench::cpu_backends() {
        rows.extend(bench::measure(&b, &study, &cfg, print));
    }
    let mut gpu_bytes = None;
    if !args.no_gpu {
        for name in auvmc::backend::gpu::device::list_adapters() {
            let adapter = name.split(" (").next().unwrap_or(&name).to_string();
            let req = auvmc::backend::gpu::device::AdapterRequest {
                name: Some(adapter.clone()),
                allow_software: true,
            };
            match auvmc::backend::gpu::GpuBackend::with_request(
                &req,
                auvmc::backend::gpu::DispatchConfig::from_env(),
            ) {
                Ok(g) => {
                    gpu_bytes = Some(gpu_bytes_per_instance());
                    rows.extend(bench::measure(&g, &study, &cfg, print));
                }
                Err(e) => eprintln!("bench: adapter {adapter}: {e}"),
            }
        }
    }
    // Time grows linearly with the horizon: the fastest CPU backend at 1000 instances.
    let all = CpuBackend::with_threads(
        Precision::F32,
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
    );
    let mut horizon = Vec::new();
    for steps in [100u32, 200, 400, 800] {
        let c = BenchConfig {
            counts: vec![1000],
            steps,
            budget_s: f64::INFINITY,
            controller: 0,
        };
        for r in bench::measure(&all, &study, &c, |_| {}) {
            println!(
                "horizon scaling: {} steps x 1000 instances: {:.3} s ({:.0} sample-steps/s)",
                steps, r.wall_s, r.sample_steps_per_s
            );
            horizon.push(r);
        }
    }
    // A whole small study, start-up included.
    let exe = std::env::current_exe().context("locating the auvmc binary")?;
    let tmp = std::env::temp_dir().join(format!("auvmc-bench-{}", std::process::id()));
    let t0 = std::time::Instant::now();
    let st = std::process::Command::new(&exe)
        .args([
            "run",
            "studies/quick.toml",
            "--backend",
            "cpu",
            "--quiet",
            "--out",
        ])
        .arg(&tmp)
        .stdout(std::process::Stdio::null())
        .status();
    let quick_wall = t0.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&tmp);
    match st {
        Ok(s) if matches!(s.code(), Some(0) | Some(1)) => println!(
            "whole study studies/quick.toml on the CPU path, start-up included: {quick_wall:.2} s"
        ),
        other => eprintln!("bench: studies/quick.toml did not run: {other:?}"),
    }
    let numpy = if args.numpy {
        run_numpy(args.steps)
    } else {
        None
    };
    // Ratios between CPU configurations (device strings) at the largest instance count both
    // measured, so that each compares the same work.
    let rate = |pred: &dyn Fn(&str) -> bool, n: u32| {
        rows.iter()
            .find(|r| r.backend == "cpu" && r.instances == n && pred(&r.device))
            .map(|r| r.sample_steps_per_s)
    };
    let ratio = |a: &dyn Fn(&str) -> bool, b: &dyn Fn(&str) -> bool| {
        cfg.counts
            .iter()
            .rev()
            .find_map(|&n| Some((rate(a, n)? / rate(b, n)?, n)))
            .map_or("n/a".to_string(), |(r, n)| {
                format!("{r:.2} (at {n} instances)")
            })
    };
    let all_threads = format!(
        "CPU, {} threads,",
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    for p in ["f64", "f32"] {
        let packs = |d: &str| d.contains(p) && d.contains("SIMD");
        let one = |d: &str| packs(d) && d.starts_with("CPU, 1 threads,");
        let all = |d: &str| packs(d) && d.starts_with(&all_threads);
        let scalar = |d: &str| d.contains(p) && d.ends_with("scalar");
        println!(
            "CPU {p}: SIMD packs / scalar driver on 1 thread = {}; all threads / 1 thread = {}",
            ratio(&one, &scalar),
            ratio(&all, &one)
        );
    }
    if let Some(np) = &numpy {
        let np_rate = np["sample_steps_per_s"].as_f64().unwrap_or(f64::NAN);
        let np_n = np["instances"].as_u64().unwrap_or(0) as u32;
        // The fastest configuration of each precision at the yardstick's instance count.
        let best = |p: &str| {
            rows.iter()
                .filter(|r| r.backend == "cpu" && r.instances == np_n && r.device.contains(p))
                .map(|r| r.sample_steps_per_s)
                .fold(f64::NAN, f64::max)
        };
        println!(
            "NumPy yardstick (f64, {np_n} instances): {np_rate:.0} sample-steps/s; CPU path at {np_n} instances: f64 / NumPy = {:.2}, f32 / NumPy = {:.2}",
            best("f64") / np_rate,
            best("f32") / np_rate
        );
    }
    let cpu_bytes = bench::cpu_bytes_per_instance();
    println!(
        "memory per instance without traces: CPU path {cpu_bytes} B{}",
        gpu_bytes
            .map(|b| format!(", GPU path {b} B on the device"))
            .unwrap_or_default()
    );
    let json = serde_json::json!({
        "study": args.study, "steps_per_instance": args.steps, "rows": rows, "horizon_scaling": horizon,
        "quick_study_wall_s": quick_wall, "numpy": numpy, "bytes_per_instance": { "cpu": cpu_bytes, "gpu": gpu_bytes },
    });
    let path = args.json.unwrap_or_else(|| {
        PathBuf::from("reports").join(format!("bench-{}.json", auvmc::output::utc_stamp()))
    });
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    auvmc::output::atomic_write(
        &path,
        serde_json::to_string_pretty(&json)
            .context("bench JSON")?
            .as_bytes(),
    )?;
    println!("bench results: {}", path.display());
    Ok(0)
}

/// Runs the NumPy yardstick on 10^4 instances; `None` (with a line) when python3 or numpy is missing.
fn run_numpy(steps: u32) -> Option<serde_json::Value> {
    let out = std::process::Command::new("python3")
        .args([
            "bench/numpy/auv_numpy.py",
            "--instances",
            "10000",
            "--steps",
        ])
        .arg(steps.to_string())
        .output();
    match out {
        Ok(o) if o.status.success() => serde_json::from_slice(&o.stdout).ok(),
        Ok(o) => {
            eprintln!(
                "bench: NumPy yardstick failed: {}",
                String::from_utf8_lossy(&o.stderr)
                    .lines()
                    .last()
                    .unwrap_or("")
            );
            None
        }
        Err(e) => {
            eprintln!("bench: python3 not found ({e})");
            None
        }
    }
}

/// Device bytes per instance on the GPU path without traces: its parameters, its state, its
/// outcome and the staging copy of the outcome read back.
fn gpu_bytes_per_instance() -> usize {
    use auvmc::backend::gpu::layout::{InstanceGpu, OutcomeGpu, StateGpu};
    std::mem::size_of::<InstanceGpu>()
        + std::mem::size_of::<StateGpu>()
        + 2 * std::mem::size_of::<OutcomeGpu>()
}

fn cmd_report(run_dir: PathBuf) -> Result<u8, Failure> {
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
        auvmc::report::replay(&run_dir, sample, &controller).with_context(|| {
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
        let trace = auvmc::output::traces::SampleTrace {
            sample,
            controller,
            rows,
        };
        let df = auvmc::output::traces::traces_frame(std::slice::from_ref(&trace))
            .context("trace table")?;
        auvmc::output::write_csv(&path, &df)?;
        println!("trace: {}", path.display());
    }
    Ok(0)
}
