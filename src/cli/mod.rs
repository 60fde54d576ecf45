//! The subcommands, one module each: its arguments (clap) and what it does with them, ending in
//! its exit code. What the commands share lives here: the error type with its exit code
//! ([`Failure`]), loading a study with the flags' overrides, choosing the backend, and the
//! interrupt handlers.
//!
//! Exit codes: 0 done (and every requirement holds), 1 a requirement or a verification failed, 2
//! bad input (study file, flags), 3 a run-time failure, 130 interrupted (completed batches are
//! kept; `--resume` finishes).

pub mod bench;
pub mod falsify;
pub mod k8s;
pub mod merge;
pub mod rare;
pub mod replay;
pub mod report;
pub mod run;
pub mod search;
pub mod slurm;
pub mod sobol;
pub mod tune;
pub mod validate;
pub mod verify;

use anyhow::{Context, Result};
use auvmc::analysis::run::ResumeMismatch;
use auvmc::backend::{self, Backend, BackendChoice};
use auvmc::study::{load_study, Study, StudyError};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// An error with the exit code it maps to.
pub struct Failure {
    pub code: u8,
    pub error: anyhow::Error,
}

impl Failure {
    /// Bad input (exit 2) with this message.
    pub fn bad_input(error: anyhow::Error) -> Self {
        Failure { code: 2, error }
    }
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
            .downcast_ref::<auvmc::analysis::search::Interrupted>()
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
        Failure::bad_input(e.into())
    }
}

/// The exit code of a verdict: 1 when a requirement fails, else 0.
pub fn verdict_code(v: auvmc::stats::Verdict) -> u8 {
    match v.passed() {
        Some(false) => 1,
        _ => 0,
    }
}

/// The study at `path` with the flags' overrides, validated; its warnings on stderr.
pub fn load(path: &Path, samples: Option<u32>, seed: Option<u64>) -> Result<Study> {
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
pub fn warn_sweep(study: &Study, command: &str) {
    if study.sweep.is_some() {
        eprintln!("warning: auvmc {command} ignores [sweep]: it uses the study's own values of the swept keys (auvmc run runs the sweep)");
    }
}

/// The backend of `--backend` (only `gpu` can fail: `auto` falls back on the CPU); the line
/// saying which adapter `auto` took goes to stderr.
pub fn select_backend(
    choice: BackendChoice,
    threads: Option<usize>,
) -> Result<Box<dyn Backend>, Failure> {
    let (backend, line) = backend::select(choice, threads).context("--backend gpu")?;
    if let Some(line) = line {
        eprintln!("{line}");
    }
    Ok(backend)
}

/// The interrupt flag of a run (Ctrl-C: finish the batch in flight; again: exit at once).
pub fn run_interrupt() -> Arc<AtomicBool> {
    let interrupt = Arc::new(AtomicBool::new(false));
    let flag = interrupt.clone();
    let _ = ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            eprintln!("\nsecond interrupt: exiting now (completed batches are on disk)");
            std::process::exit(130);
        }
        eprintln!("\ninterrupt: finishing the batch in flight, then stopping (Ctrl-C again to exit at once)");
    });
    interrupt
}

/// The interrupt flag of a search (Ctrl-C: stop after the batch in flight).
pub fn search_interrupt() -> Arc<AtomicBool> {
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
