//! `auvmc verify STUDY`: the same samples on the GPU path and on the CPU path (f32 and f64),
//! compared sample by sample. Exit 0 when they agree, 1 when not, 2 bad input, 3 no GPU adapter.

use super::{load, warn_sweep, Failure};
use anyhow::Context;
use auvmc::backend::Backend;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct VerifyArgs {
    /// The study file.
    pub study: PathBuf,
    /// Samples to compare (default: min(study samples, 256)).
    #[arg(long)]
    pub samples: Option<u32>,
    #[arg(long)]
    pub seed: Option<u64>,
}

pub fn run(args: VerifyArgs) -> Result<u8, Failure> {
    let mut study = load(&args.study, None, args.seed)?;
    warn_sweep(&study, "verify");
    study.samples = args.samples.unwrap_or(study.samples.min(256));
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
