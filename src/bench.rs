//! `auvmc bench`: throughput of the backends in sample-steps per second (instances times RK4
//! steps actually taken, per second of wall time), for the paper study's proposed controller.
//!
//! [`run`] does the whole bench (every CPU configuration, every GPU adapter, horizon scaling, a
//! whole small study, the NumPy yardstick) and gives a typed [`BenchReport`]; the ratios between
//! CPU configurations are found from each row's [`CpuConfig`], not from its device string.

use crate::backend::cpu::{CpuBackend, Precision};
use crate::backend::Backend;
use crate::sim::{Instance, Setup};
use crate::study::Study;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// Instance counts to try, in increasing order.
    pub counts: Vec<u32>,
    /// RK4 steps per instance (the horizon is cut to this many steps).
    pub steps: u32,
    /// Skip a measurement whose predicted wall time exceeds this [s].
    pub budget_s: f64,
    /// Index of the controller in the study.
    pub controller: usize,
}

impl Default for BenchConfig {
    fn default() -> Self {
        BenchConfig {
            counts: vec![100, 1_000, 10_000, 100_000, 1_000_000],
            steps: 200,
            budget_s: 20.0,
            controller: 0,
        }
    }
}

/// How a CPU backend was configured (the device string in words, as data).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CpuConfig {
    pub precision: Precision,
    pub threads: usize,
    /// Lanes per pack (1: the scalar one-instance-at-a-time driver).
    pub lanes: usize,
}

impl CpuConfig {
    pub fn of(b: &CpuBackend) -> CpuConfig {
        CpuConfig {
            precision: b.precision,
            threads: b.threads(),
            lanes: b.lanes(),
        }
    }

    /// In SIMD packs (not the scalar driver).
    pub fn packs(&self) -> bool {
        self.lanes > 1
    }
}

/// One measurement.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchRow {
    pub backend: String,
    pub device: String,
    /// The CPU configuration (`None` for a GPU); not in the JSON, whose `device` says it.
    #[serde(skip)]
    pub cpu: Option<CpuConfig>,
    pub instances: u32,
    pub steps_per_instance: u32,
    /// RK4 steps actually taken (runs that diverge stop early).
    pub sample_steps: u64,
    pub wall_s: f64,
    pub sample_steps_per_s: f64,
}

/// The instances of a bench: the study's own draws (sample 0 nominal), `n` of them.
pub fn instances(study: &Study, n: u32) -> Vec<Instance<f64>> {
    let mut s = study.clone();
    s.samples = n.max(1);
    let sampler = s.sampler();
    (0..n).map(|i| sampler.draw(&s, i).instance).collect()
}

/// The setup of the bench: the chosen controller with the horizon cut to `steps` steps.
pub fn setup(study: &Study, cfg: &BenchConfig) -> Setup<f64> {
    let mut setup = study.setup(cfg.controller);
    setup.steps = cfg.steps;
    setup
}

/// Measures one backend over the configured instance counts (largest first skipped when over
/// budget, predicted from the last rate). `report` is called after each measurement.
pub fn measure(
    backend: &dyn Backend,
    study: &Study,
    cfg: &BenchConfig,
    mut report: impl FnMut(&BenchRow),
) -> Vec<BenchRow> {
    let setup = setup(study, cfg);
    let mut rows: Vec<BenchRow> = Vec::new();
    // Warm-up (pipelines, thread pool, caches) on a small batch, not recorded.
    let warm = instances(study, 64);
    let _ = backend.run(&setup, &warm, &[]);
    for &n in &cfg.counts {
        if let Some(last) = rows.last() {
            let predicted = n as f64 * cfg.steps as f64 / last.sample_steps_per_s;
            if predicted > cfg.budget_s {
                break;
            }
        }
        let inst = instances(study, n);
        let t0 = Instant::now();
        let res = match backend.run(&setup, &inst, &[]) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("bench: {} at {n} instances failed: {e}", backend.name());
                break;
            }
        };
        let wall = t0.elapsed().as_secs_f64();
        let sample_steps: u64 = res.outcomes.iter().map(|o| o.steps as u64).sum();
        let row = BenchRow {
            backend: backend.name().into(),
            device: backend.device(),
            cpu: None,
            instances: n,
            steps_per_instance: cfg.steps,
            sample_steps,
            wall_s: wall,
            sample_steps_per_s: sample_steps as f64 / wall,
        };
        report(&row);
        rows.push(row);
    }
    rows
}

/// The CPU backends a bench measures: f64 and f32, each on one thread and on all threads, in SIMD
/// packs (the CPU path as it runs studies), plus the scalar one-instance-at-a-time driver on one
/// thread as the baseline the packs are measured against.
pub fn cpu_backends() -> Vec<CpuBackend> {
    let all = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let mut v = Vec::new();
    for p in [Precision::F64, Precision::F32] {
        v.push(CpuBackend::with_threads(p, 1).scalar());
        v.push(CpuBackend::with_threads(p, 1));
        if all > 1 {
            v.push(CpuBackend::with_threads(p, all));
        }
    }
    v
}

/// Bytes held per instance while a batch runs, without traces: the CPU path keeps the drawn
/// instance and its outcome; per thread, not per instance, it holds one pack's state and one
/// chunk's copy of its instances (at most 64 packs).
pub fn cpu_bytes_per_instance() -> usize {
    std::mem::size_of::<Instance<f64>>() + std::mem::size_of::<crate::sim::Outcome>()
}

/// [`measure`] of a CPU backend, its rows carrying its [`CpuConfig`].
pub fn measure_cpu(
    backend: &CpuBackend,
    study: &Study,
    cfg: &BenchConfig,
    mut report: impl FnMut(&BenchRow),
) -> Vec<BenchRow> {
    let config = Some(CpuConfig::of(backend));
    let with_config = |r: &BenchRow| BenchRow {
        cpu: config,
        ..r.clone()
    };
    measure(backend, study, cfg, |r| report(&with_config(r)))
        .iter()
        .map(with_config)
        .collect()
}

/// Device bytes per instance on the GPU path without traces: its parameters, its state, its
/// outcome and the staging copy of the outcome read back.
pub fn gpu_bytes_per_instance() -> usize {
    use crate::backend::gpu::layout::{InstanceGpu, OutcomeGpu, StateGpu};
    std::mem::size_of::<InstanceGpu>()
        + std::mem::size_of::<StateGpu>()
        + 2 * std::mem::size_of::<OutcomeGpu>()
}

/// A throughput ratio between two configurations at the same instance count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ratio {
    pub value: f64,
    pub instances: u32,
}

impl std::fmt::Display for Ratio {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.2} (at {} instances)", self.value, self.instances)
    }
}

/// The rate of `a` over the rate of `b` at the largest instance count (of `counts`) both
/// measured, so that the ratio compares the same work.
pub fn ratio(
    rows: &[BenchRow],
    counts: &[u32],
    a: impl Fn(&CpuConfig) -> bool,
    b: impl Fn(&CpuConfig) -> bool,
) -> Option<Ratio> {
    let rate = |pred: &dyn Fn(&CpuConfig) -> bool, n: u32| {
        rows.iter()
            .find(|r| r.instances == n && r.cpu.as_ref().is_some_and(pred))
            .map(|r| r.sample_steps_per_s)
    };
    counts.iter().rev().find_map(|&n| {
        Some(Ratio {
            value: rate(&a, n)? / rate(&b, n)?,
            instances: n,
        })
    })
}

/// The CPU ratios of one precision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CpuRatios {
    pub precision: Precision,
    /// SIMD packs over the scalar driver, both on one thread.
    pub packs_over_scalar: Option<Ratio>,
    /// Packs on every thread over packs on one.
    pub all_threads_over_one: Option<Ratio>,
}

/// [`CpuRatios`] of each precision, on a machine of `all_threads` threads.
pub fn cpu_ratios(rows: &[BenchRow], counts: &[u32], all_threads: usize) -> Vec<CpuRatios> {
    [Precision::F64, Precision::F32]
        .into_iter()
        .map(|p| {
            let one = |c: &CpuConfig| c.precision == p && c.packs() && c.threads == 1;
            let all = |c: &CpuConfig| c.precision == p && c.packs() && c.threads == all_threads;
            let scalar = |c: &CpuConfig| c.precision == p && !c.packs();
            CpuRatios {
                precision: p,
                packs_over_scalar: ratio(rows, counts, one, scalar),
                all_threads_over_one: ratio(rows, counts, all, one),
            }
        })
        .collect()
}

/// The fastest CPU configuration of `precision` at `instances` (NaN when none was measured).
pub fn best_cpu_rate(rows: &[BenchRow], precision: Precision, instances: u32) -> f64 {
    rows.iter()
        .filter(|r| r.instances == instances && r.cpu.is_some_and(|c| c.precision == precision))
        .map(|r| r.sample_steps_per_s)
        .fold(f64::NAN, f64::max)
}

/// What `auvmc bench` measures (its command-line arguments).
#[derive(Debug, Clone, clap::Args)]
pub struct BenchOptions {
    /// The study whose first controller and draws are measured.
    /// (Default: studies/paper.toml, or its copy built into auvmc where that file is absent.)
    #[arg(long, default_value = DEFAULT_STUDY)]
    pub study: PathBuf,
    /// RK4 steps per instance.
    #[arg(long, default_value_t = 200)]
    pub steps: u32,
    /// Largest instance count (counts go 10^2, 10^3, ... up to this).
    #[arg(long, default_value_t = 1_000_000)]
    pub max_instances: u32,
    /// Skip a measurement predicted to take longer than this [s].
    #[arg(long, default_value_t = 20.0)]
    pub budget_s: f64,
    /// Skip the GPU adapters.
    #[arg(long)]
    pub no_gpu: bool,
    /// Also time the NumPy yardstick (bench/numpy/auv_numpy.py) with python3.
    #[arg(long)]
    pub numpy: bool,
    /// Where to write the JSON (default: reports/bench-<UTC stamp>.json).
    #[arg(long)]
    pub json: Option<PathBuf>,
}

impl BenchOptions {
    /// The instance counts: 10^2, 10^3, ... up to `max_instances`.
    pub fn counts(&self) -> Vec<u32> {
        let mut counts = Vec::new();
        let mut n = 100u32;
        while n <= self.max_instances {
            counts.push(n);
            n = n.saturating_mul(10);
        }
        counts
    }
}

/// Memory per instance without traces [B].
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct BytesPerInstance {
    pub cpu: usize,
    /// `None` when no GPU adapter was measured.
    pub gpu: Option<usize>,
}

/// Everything `auvmc bench` measured (fields in the order of the JSON it writes).
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchReport {
    pub bytes_per_instance: BytesPerInstance,
    /// The fastest CPU configuration (f32, all threads) at 1000 instances over 100..800 steps.
    pub horizon_scaling: Vec<BenchRow>,
    /// The NumPy yardstick's own JSON (`None`: not asked for, or it did not run).
    pub numpy: Option<serde_json::Value>,
    /// `studies/quick.toml` on the CPU path, start-up included [s].
    pub quick_study_wall_s: f64,
    pub rows: Vec<BenchRow>,
    pub steps_per_instance: u32,
    pub study: PathBuf,
    /// Not in the JSON: the instance counts tried.
    #[serde(skip)]
    pub counts: Vec<u32>,
    /// Not in the JSON: the machine's thread count.
    #[serde(skip)]
    pub all_threads: usize,
}

impl BenchReport {
    /// The packs/scalar and thread-scaling ratios of each precision.
    pub fn cpu_ratios(&self) -> Vec<CpuRatios> {
        cpu_ratios(&self.rows, &self.counts, self.all_threads)
    }

    /// The NumPy yardstick's `(instances, sample-steps/s)`.
    pub fn numpy_rate(&self) -> Option<(u32, f64)> {
        let np = self.numpy.as_ref()?;
        Some((
            np["instances"].as_u64().unwrap_or(0) as u32,
            np["sample_steps_per_s"].as_f64().unwrap_or(f64::NAN),
        ))
    }
}

fn all_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Runs the whole bench on `study` (read from `opts.study`). `say` gets each line to show as it
/// is measured.
pub fn run(study: &Study, opts: &BenchOptions, mut say: impl FnMut(String)) -> Result<BenchReport> {
    let cfg = BenchConfig {
        counts: opts.counts(),
        steps: opts.steps,
        budget_s: opts.budget_s,
        controller: 0,
    };
    say(format!(
        "bench: controller {} of {}, {} steps of {} s per instance",
        study.controllers[0].name,
        opts.study.display(),
        cfg.steps,
        study.dt_s
    ));
    say(format!(
        "{:<8} {:<48} {:>10} {:>14} {:>9} {:>16}",
        "backend", "device", "instances", "sample-steps", "wall [s]", "sample-steps/s"
    ));
    let line = |r: &BenchRow| {
        format!(
            "{:<8} {:<48} {:>10} {:>14} {:>9.3} {:>16.0}",
            r.backend, r.device, r.instances, r.sample_steps, r.wall_s, r.sample_steps_per_s
        )
    };
    let mut rows = Vec::new();
    for b in cpu_backends() {
        rows.extend(measure_cpu(&b, study, &cfg, |r| say(line(r))));
    }
    let mut gpu_bytes = None;
    if !opts.no_gpu {
        use crate::backend::gpu::{device, DispatchConfig, GpuBackend};
        for name in device::list_adapters() {
            let adapter = name.split(" (").next().unwrap_or(&name).to_string();
            let req = device::AdapterRequest {
                name: Some(adapter.clone()),
                allow_software: true,
            };
            match GpuBackend::with_request(&req, DispatchConfig::from_env()) {
                Ok(g) => {
                    gpu_bytes = Some(gpu_bytes_per_instance());
                    rows.extend(measure(&g, study, &cfg, |r| say(line(r))));
                }
                Err(e) => eprintln!("bench: adapter {adapter}: {e}"),
            }
        }
    }
    // Time grows linearly with the horizon: the fastest CPU backend at 1000 instances.
    let fastest = CpuBackend::with_threads(Precision::F32, all_threads());
    let mut horizon = Vec::new();
    for steps in [100u32, 200, 400, 800] {
        let c = BenchConfig {
            counts: vec![1000],
            steps,
            budget_s: f64::INFINITY,
            controller: 0,
        };
        for r in measure_cpu(&fastest, study, &c, |_| {}) {
            say(format!(
                "horizon scaling: {} steps x 1000 instances: {:.3} s ({:.0} sample-steps/s)",
                steps, r.wall_s, r.sample_steps_per_s
            ));
            horizon.push(r);
        }
    }
    let quick_study_wall_s = time_quick_study(&mut say)?;
    let numpy = if opts.numpy {
        run_numpy(opts.steps)
    } else {
        None
    };
    let report = BenchReport {
        bytes_per_instance: BytesPerInstance {
            cpu: cpu_bytes_per_instance(),
            gpu: gpu_bytes,
        },
        horizon_scaling: horizon,
        numpy,
        quick_study_wall_s,
        rows,
        steps_per_instance: opts.steps,
        study: opts.study.clone(),
        counts: cfg.counts.clone(),
        all_threads: all_threads(),
    };
    let na = |r: Option<Ratio>| r.map_or("n/a".to_string(), |r| r.to_string());
    for r in report.cpu_ratios() {
        say(format!(
            "CPU {}: SIMD packs / scalar driver on 1 thread = {}; all threads / 1 thread = {}",
            r.precision.name(),
            na(r.packs_over_scalar),
            na(r.all_threads_over_one)
        ));
    }
    if let Some((np_n, np_rate)) = report.numpy_rate() {
        // The fastest configuration of each precision at the yardstick's instance count.
        say(format!(
            "NumPy yardstick (f64, {np_n} instances): {np_rate:.0} sample-steps/s; CPU path at {np_n} instances: f64 / NumPy = {:.2}, f32 / NumPy = {:.2}",
            best_cpu_rate(&report.rows, Precision::F64, np_n) / np_rate,
            best_cpu_rate(&report.rows, Precision::F32, np_n) / np_rate
        ));
    }
    let b = report.bytes_per_instance;
    say(format!(
        "memory per instance without traces: CPU path {} B{}",
        b.cpu,
        b.gpu
            .map(|g| format!(", GPU path {g} B on the device"))
            .unwrap_or_default()
    ));
    Ok(report)
}

/// `studies/quick.toml` as built into the binary: the whole-study timing runs it from any
/// directory.
pub const QUICK_STUDY: &str = include_str!("../studies/quick.toml");
/// `studies/paper.toml` as built into the binary: the default study of `auvmc bench` where the
/// file is not at hand (outside the source tree).
pub const PAPER_STUDY: &str = include_str!("../studies/paper.toml");
/// The default `--study` of `auvmc bench`.
pub const DEFAULT_STUDY: &str = "studies/paper.toml";

/// A whole small study (`studies/quick.toml`, the copy built into the binary, on the CPU path),
/// start-up included: runs this very binary as a child process. The wall time [s].
fn time_quick_study(say: &mut impl FnMut(String)) -> Result<f64> {
    let exe = std::env::current_exe().context("locating the auvmc binary")?;
    let tmp = std::env::temp_dir().join(format!("auvmc-bench-{}", std::process::id()));
    let study = std::env::temp_dir().join(format!("auvmc-bench-{}-quick", std::process::id()));
    std::fs::create_dir_all(&study).with_context(|| format!("creating {}", study.display()))?;
    let study_file = study.join("quick.toml");
    std::fs::write(&study_file, QUICK_STUDY)
        .with_context(|| format!("writing {}", study_file.display()))?;
    let t0 = Instant::now();
    let st = std::process::Command::new(&exe)
        .args(["run"])
        .arg(&study_file)
        .args(["--backend", "cpu", "--quiet", "--out"])
        .arg(&tmp)
        .stdout(std::process::Stdio::null())
        .status();
    let wall = t0.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&tmp);
    let _ = std::fs::remove_dir_all(&study);
    match st {
        Ok(s) if matches!(s.code(), Some(0) | Some(1)) => say(format!(
            "whole study studies/quick.toml on the CPU path, start-up included: {wall:.2} s"
        )),
        other => eprintln!("bench: studies/quick.toml did not run: {other:?}"),
    }
    Ok(wall)
}

/// Runs the NumPy yardstick on 10^4 instances; `None` (with a line) when python3 or numpy is missing.
fn run_numpy(steps: u32) -> Option<serde_json::Value> {
    if !Path::new("bench/numpy/auv_numpy.py").exists() {
        eprintln!("bench: --numpy skipped: bench/numpy/auv_numpy.py is not here (run auvmc bench --numpy from the source tree)");
        return None;
    }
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

/// Writes the report as JSON at `path` (default: `reports/bench-<UTC stamp>.json`) and returns
/// the path.
pub fn write_json(report: &BenchReport, path: Option<&Path>) -> Result<PathBuf> {
    let path = path.map(Path::to_path_buf).unwrap_or_else(|| {
        PathBuf::from("reports").join(format!("bench-{}.json", crate::output::utc_stamp()))
    });
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    crate::output::atomic_write(
        &path,
        // Through a JSON map: keys sorted at every level, as the file has always had them.
        serde_json::to_string_pretty(&serde_json::to_value(report).context("bench JSON")?)
            .context("bench JSON")?
            .as_bytes(),
    )?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(cfg: Option<CpuConfig>, instances: u32, rate: f64) -> BenchRow {
        BenchRow {
            backend: if cfg.is_some() { "cpu" } else { "gpu" }.into(),
            // Deliberately uninformative: ratios must not read it.
            device: "some device".into(),
            cpu: cfg,
            instances,
            steps_per_instance: 10,
            sample_steps: 10 * instances as u64,
            wall_s: 1.0,
            sample_steps_per_s: rate,
        }
    }

    fn cpu(precision: Precision, threads: usize, lanes: usize) -> Option<CpuConfig> {
        Some(CpuConfig {
            precision,
            threads,
            lanes,
        })
    }

    /// Ratios compare configurations at the largest instance count both reached.
    #[test]
    fn ratios_come_from_the_configuration() {
        use Precision::{F32, F64};
        let rows = vec![
            row(cpu(F64, 1, 1), 100, 10.0),
            row(cpu(F64, 1, 8), 100, 40.0),
            row(cpu(F64, 1, 8), 1000, 50.0),
            row(cpu(F64, 4, 8), 100, 120.0),
            row(cpu(F64, 4, 8), 1000, 150.0),
            row(cpu(F32, 1, 16), 1000, 90.0),
            row(None, 1000, 1e6),
        ];
        let r = cpu_ratios(&rows, &[100, 1000], 4);
        assert_eq!(r[0].precision, F64);
        assert_eq!(
            r[0].packs_over_scalar,
            Some(Ratio {
                value: 4.0,
                instances: 100
            })
        );
        assert_eq!(
            r[0].all_threads_over_one,
            Some(Ratio {
                value: 3.0,
                instances: 1000
            })
        );
        assert_eq!(r[1].precision, F32);
        assert_eq!(r[1].packs_over_scalar, None);
        assert_eq!(r[1].all_threads_over_one, None);
        assert_eq!(best_cpu_rate(&rows, F64, 1000), 150.0);
        assert!(best_cpu_rate(&rows, F32, 100).is_nan());
        assert_eq!(
            r[0].packs_over_scalar.unwrap().to_string(),
            "4.00 (at 100 instances)"
        );
    }

    #[test]
    fn counts_are_powers_of_ten() {
        let o = BenchOptions {
            study: "s.toml".into(),
            steps: 1,
            max_instances: 20_000,
            budget_s: 1.0,
            no_gpu: true,
            numpy: false,
            json: None,
        };
        assert_eq!(o.counts(), vec![100, 1000, 10_000]);
    }

    #[test]
    fn cpu_instance_memory_is_below_one_and_a_half_kib() {
        // 44 f64 of loop-at-sea parameters (352 bytes) joined the instance in the at-sea work.
        assert!(
            super::cpu_bytes_per_instance() < 1536,
            "{}",
            super::cpu_bytes_per_instance()
        );
    }
}
