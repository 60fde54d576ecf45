//! The CPU reference path: rayon over chunks of instances, in `f64` (the reference) or `f32` (the
//! mirror of the GPU's arithmetic), each chunk integrated a SIMD pack at a time
//! ([`crate::sim::pack`]: 8 `f64` or 16 `f32` lanes with AVX-512, 4 or 8 with AVX2).
//!
//! Traced instances run alone through the scalar driver, which gives the same bits as a pack lane;
//! so does the scalar mode ([`CpuBackend::scalar`]), kept as the benchmark's baseline.

use super::{Backend, BackendError, BatchResult, Group, TraceRequest};
use crate::real::lanes::{PackF32, PackF64};
use crate::sim::pack::simulate_pack;
use crate::sim::sampled::run_sampled;
use crate::sim::{simulate, Instance, Outcome, Setup};
use crate::Num;
use rayon::prelude::*;

/// Floating-point precision of the CPU path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Precision {
    F64,
    F32,
}

impl Precision {
    /// `f64` or `f32`.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        }
    }
}

/// The CPU backend. Results do not depend on the thread count: each instance is integrated alone
/// and results are collected in input order.
#[derive(Debug, Clone)]
pub struct CpuBackend {
    pub precision: Precision,
    /// Integrate untraced instances in SIMD packs (true by default) or one at a time.
    pub packs: bool,
    /// The rayon pool to run on (`None`: the global pool).
    pool: Option<std::sync::Arc<rayon::ThreadPool>>,
}

impl CpuBackend {
    pub fn new(precision: Precision) -> Self {
        CpuBackend {
            precision,
            packs: true,
            pool: None,
        }
    }

    /// The same backend integrating every instance alone (the scalar baseline of the benchmark;
    /// same results).
    pub fn scalar(mut self) -> Self {
        self.packs = false;
        self
    }

    /// A backend with its own pool of `threads` threads.
    pub fn with_threads(precision: Precision, threads: usize) -> Self {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        CpuBackend {
            precision,
            packs: true,
            pool: Some(std::sync::Arc::new(pool)),
        }
    }

    /// Threads it runs on.
    pub fn threads(&self) -> usize {
        self.pool
            .as_ref()
            .map_or_else(rayon::current_num_threads, |p| p.current_num_threads())
    }

    /// Lanes per pack in the current precision (1 in scalar mode).
    pub fn lanes(&self) -> usize {
        match (self.packs, self.precision) {
            (false, _) => 1,
            (true, Precision::F64) => PackF64::LANES,
            (true, Precision::F32) => PackF32::LANES,
        }
    }

    fn run_typed<L: Num>(
        &self,
        setup: &Setup<f64>,
        instances: &[Instance<f64>],
        traces: &[TraceRequest],
    ) -> BatchResult {
        let setup_t = setup.cast::<L::Scalar>();
        let every = |i: usize| traces.iter().find(|t| t.index == i).map(|t| t.every_steps);
        let mut outcomes: Vec<Option<Outcome>> = vec![None; instances.len()];
        let mut out = BatchResult::default();
        // Traced instances, and all of them in scalar mode, one at a time.
        let alone: Vec<usize> = (0..instances.len())
            .filter(|&i| !self.packs || every(i).is_some())
            .collect();
        let results: Vec<_> = alone
            .par_iter()
            .map(|&i| simulate(&setup_t, &instances[i].cast(), every(i)))
            .collect();
        for (&i, (outcome, trace)) in alone.iter().zip(results) {
            outcomes[i] = Some(outcome);
            if let Some(rows) = trace {
                out.traces.push((i, rows));
            }
        }
        // The rest in packs, over chunks of the list large enough that refilled lanes stay busy;
        // each chunk writes its own slots (no copy of the outcomes beyond one chunk's).
        let chunk = instances
            .len()
            .div_ceil(4 * self.threads())
            .clamp(L::LANES, 64 * L::LANES);
        outcomes
            .par_chunks_mut(chunk)
            .enumerate()
            .for_each(|(c, slots)| {
                let base = c * chunk;
                let todo: Vec<usize> = (0..slots.len()).filter(|&i| slots[i].is_none()).collect();
                let list: Vec<Instance<L::Scalar>> =
                    todo.iter().map(|&i| instances[base + i].cast()).collect();
                let done: Vec<Outcome> = if setup_t.sea.sampled() {
                    run_sampled::<L>(&setup_t, &list, None)
                        .into_iter()
                        .map(|(o, _)| o)
                        .collect()
                } else {
                    simulate_pack::<L>(&setup_t, &list)
                };
                for (&i, o) in todo.iter().zip(done) {
                    slots[i] = Some(o);
                }
            });
        out.outcomes = outcomes
            .into_iter()
            .map(|o| o.expect("every instance integrated"))
            .collect();
        out
    }
}

impl Backend for CpuBackend {
    fn name(&self) -> &'static str {
        "cpu"
    }

    fn device(&self) -> String {
        let p = self.precision.name();
        match self.lanes() {
            1 => format!("CPU, {} threads, {p}, scalar", self.threads()),
            n => format!("CPU, {} threads, {p}, {n}-lane SIMD packs", self.threads()),
        }
    }

    fn run(
        &self,
        setup: &Setup<f64>,
        instances: &[Instance<f64>],
        traces: &[TraceRequest],
    ) -> Result<BatchResult, BackendError> {
        let go = || match self.precision {
            Precision::F64 => self.run_typed::<PackF64>(setup, instances, traces),
            Precision::F32 => self.run_typed::<PackF32>(setup, instances, traces),
        };
        Ok(match &self.pool {
            Some(pool) => pool.install(go),
            None => go(),
        })
    }

    /// The groups side by side on the pool (each as [`Backend::run`] integrates it), so that
    /// small groups keep every thread busy.
    fn run_groups(&self, groups: &[Group<'_>]) -> Result<Vec<BatchResult>, BackendError> {
        let go = || {
            groups
                .par_iter()
                .map(|g| self.run(g.setup, g.instances, &[]))
                .collect()
        };
        match &self.pool {
            Some(pool) => pool.install(go),
            None => go(),
        }
    }
}
