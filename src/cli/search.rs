//! What `auvmc rare` and `auvmc falsify` share: their common arguments, the study, seed and
//! backend they set up, and the mapping of their errors (bad input with its hint: exit 2).

use super::{load, select_backend, warn_sweep, Failure};
use auvmc::backend::{Backend, BackendChoice};
use auvmc::study::Study;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct SearchArgs {
    /// The study file.
    pub study: PathBuf,
    /// The controller (default: the first the requirements name, else the first).
    #[arg(long)]
    pub controller: Option<String>,
    /// Which runs count as failures.
    #[arg(long, value_enum, default_value_t = auvmc::rare::Event::LeaveFunnel)]
    pub event: auvmc::rare::Event,
    /// Seed of the search's random numbers (default: the study's seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// The output directory (new or empty).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Where to integrate.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// CPU threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// The study, the seed and the backend of a search; hints of bad input on stderr.
pub fn setup(a: &SearchArgs) -> Result<(Study, u64, Box<dyn Backend>), Failure> {
    let study = load(&a.study, None, None)?;
    warn_sweep(&study, "rare/falsify");
    let seed = a.seed.unwrap_or(study.seed);
    let backend = select_backend(a.backend, a.threads)?;
    Ok((study, seed, backend))
}

/// A search's error with its exit code; bad input's hint follows its message (one `error:`
/// line, then `hint:`).
pub fn failure(e: anyhow::Error) -> Failure {
    let hint = e
        .downcast_ref::<auvmc::rare::RareInputError>()
        .and_then(|r| r.hint.clone());
    let mut f = Failure::from(e);
    if let Some(h) = hint {
        f.error = anyhow::anyhow!("{:#}\nhint: {h}", f.error);
    }
    f
}
