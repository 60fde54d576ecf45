//! The CPU reference path: rayon over instances, in `f64` (the reference) or `f32` (the mirror of
//! the GPU's arithmetic).

use super::{Backend, BackendError, BatchResult, TraceRequest};
use crate::sim::{simulate, Instance, Setup};
use crate::Real;
use rayon::prelude::*;

/// Floating-point precision of the CPU path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Precision {
    F64,
    F32,
}

/// The CPU backend. Results do not depend on the thread count: each instance is integrated alone
/// and results are collected in input order.
#[derive(Debug, Clone)]
pub struct CpuBackend {
    pub precision: Precision,
    /// The rayon pool to run on (`None`: the global pool).
    pool: Option<std::sync::Arc<rayon::ThreadPool>>,
}

impl CpuBackend {
    pub fn new(precision: Precision) -> Self {
        CpuBackend {
            precision,
            pool: None,
        }
    }

    /// A backend with its own pool of `threads` threads.
    pub fn with_threads(precision: Precision, threads: usize) -> Self {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        CpuBackend {
            precision,
            pool: Some(std::sync::Arc::new(pool)),
        }
    }

    fn threads(&self) -> usize {
        self.pool
            .as_ref()
            .map_or_else(rayon::current_num_threads, |p| p.current_num_threads())
    }

    fn run_typed<T: Real>(
        setup: &Setup<f64>,
        instances: &[Instance<f64>],
        traces: &[TraceRequest],
    ) -> BatchResult {
        let setup_t = setup.cast::<T>();
        let results: Vec<_> = instances
            .par_iter()
            .enumerate()
            .map(|(i, inst)| {
                let every = traces.iter().find(|t| t.index == i).map(|t| t.every_steps);
                simulate(&setup_t, &inst.cast::<T>(), every)
            })
            .collect();
        let mut out = BatchResult::default();
        for (i, (outcome, trace)) in results.into_iter().enumerate() {
            out.outcomes.push(outcome);
            if let Some(rows) = trace {
                out.traces.push((i, rows));
            }
        }
        out
    }
}

impl Backend for CpuBackend {
    fn name(&self) -> &'static str {
        "cpu"
    }

    fn device(&self) -> String {
        let p = match self.precision {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        };
        format!("CPU, {} threads, {p}", self.threads())
    }

    fn run(
        &self,
        setup: &Setup<f64>,
        instances: &[Instance<f64>],
        traces: &[TraceRequest],
    ) -> Result<BatchResult, BackendError> {
        let go = || match self.precision {
            Precision::F64 => Self::run_typed::<f64>(setup, instances, traces),
            Precision::F32 => Self::run_typed::<f32>(setup, instances, traces),
        };
        Ok(match &self.pool {
            Some(pool) => pool.install(go),
            None => go(),
        })
    }
}
