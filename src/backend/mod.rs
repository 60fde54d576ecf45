//! Backends integrate a batch of instances of one (study, controller) pair: the CPU reference path
//! (rayon) and the GPU path (wgpu compute shaders), behind one interface.

pub mod cpu;
pub mod gpu;

use crate::sim::{Instance, Outcome, Setup, TraceRow};

/// A trace to record: instance `index` of the batch, a row every `every_steps` steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TraceRequest {
    pub index: usize,
    pub every_steps: u32,
}

/// What a batch gives back: one outcome per instance (in order) and the requested traces.
#[derive(Debug, Clone, Default)]
pub struct BatchResult {
    pub outcomes: Vec<Outcome>,
    pub traces: Vec<(usize, Vec<TraceRow>)>,
}

/// Why a batch could not be run.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    #[error("no GPU adapter found{0}")]
    NoAdapter(String),
    #[error("GPU device lost: {0}")]
    DeviceLost(String),
    #[error("GPU out of memory: {0}")]
    OutOfMemory(String),
    #[error("GPU error: {0}")]
    Gpu(String),
    #[error("interrupted")]
    Interrupted,
}

/// Anything that integrates batches.
pub trait Backend: Sync {
    /// Short name: "cpu" or "gpu".
    fn name(&self) -> &'static str;
    /// What it runs on, in words (CPU model and threads, or the GPU adapter).
    fn device(&self) -> String;
    /// Integrates `instances` under `setup`.
    fn run(
        &self,
        setup: &Setup<f64>,
        instances: &[Instance<f64>],
        traces: &[TraceRequest],
    ) -> Result<BatchResult, BackendError>;
}
