//! `auvmc bench`: throughput of the backends in sample-steps per second (instances times RK4
//! steps actually taken, per second of wall time), for the paper study's proposed controller.

use crate::backend::cpu::{CpuBackend, Precision};
use crate::backend::Backend;
use crate::sim::{Instance, Setup};
use crate::study::Study;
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

/// One measurement.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchRow {
    pub backend: String,
    pub device: String,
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

#[cfg(test)]
mod tests {
    #[test]
    fn cpu_instance_memory_is_below_one_kib() {
        assert!(
            super::cpu_bytes_per_instance() < 1024,
            "{}",
            super::cpu_bytes_per_instance()
        );
    }
}
