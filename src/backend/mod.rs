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

/// One setup's instances in a batch of several ([`Backend::run_groups`]).
#[derive(Debug, Clone, Copy)]
pub struct Group<'a> {
    pub setup: &'a Setup<f64>,
    pub instances: &'a [Instance<f64>],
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

    /// Integrates the instances of several setups (the candidates of a tune generation), each
    /// group's outcomes as [`Backend::run`] gives them. The GPU runs groups that share a module
    /// as one batch (one dispatch sequence); the default runs one group after the other.
    fn run_groups(&self, groups: &[Group<'_>]) -> Result<Vec<BatchResult>, BackendError> {
        groups
            .iter()
            .map(|g| self.run(g.setup, g.instances, &[]))
            .collect()
    }
}

/// Where to integrate (`--backend`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendChoice {
    /// A hardware GPU adapter when there is one, else the CPU.
    Auto,
    /// The GPU path on any adapter (software included), or an error.
    Gpu,
    /// The CPU reference path.
    Cpu,
}

/// The CPU reference path in f64 on `threads` threads (default: all cores).
pub fn cpu_backend(threads: Option<usize>) -> cpu::CpuBackend {
    match threads {
        Some(n) => cpu::CpuBackend::with_threads(cpu::Precision::F64, n),
        None => cpu::CpuBackend::new(cpu::Precision::F64),
    }
}

/// The backend a run integrates on, and a line for the user saying which and why when the
/// choice was the machine's (`auto`; see [`gpu::auto`]).
pub fn select(
    choice: BackendChoice,
    threads: Option<usize>,
) -> Result<(Box<dyn Backend>, Option<String>), BackendError> {
    Ok(match choice {
        BackendChoice::Cpu => (Box::new(cpu_backend(threads)), None),
        BackendChoice::Gpu => (gpu::gpu()?.0, None),
        BackendChoice::Auto => {
            let (b, line) = gpu::auto_or(cpu_backend(threads));
            (b, Some(line))
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_choice_is_the_cpu_path_with_its_threads() {
        let (b, line) = select(BackendChoice::Cpu, Some(2)).unwrap();
        assert_eq!(b.name(), "cpu");
        assert!(
            b.device().starts_with("CPU, 2 threads, f64"),
            "{}",
            b.device()
        );
        assert!(line.is_none());
    }

    /// Auto says what it took; on the CPU it keeps the thread count asked for. (Without a
    /// hardware adapter, as on CI, it must be the CPU; with one, the GPU.)
    #[test]
    fn auto_says_what_it_took() {
        let (b, line) = select(BackendChoice::Auto, Some(3)).unwrap();
        let line = line.unwrap();
        assert!(
            line.starts_with(&format!("backend: {}", b.name())),
            "{line}"
        );
        if b.name() == "cpu" {
            assert!(
                b.device().starts_with("CPU, 3 threads, f64"),
                "{}",
                b.device()
            );
        }
    }
}
