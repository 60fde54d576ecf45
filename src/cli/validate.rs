//! `auvmc validate STUDY`: check a study file without running it. Exit 0 when it is valid, 2
//! (with file:line:column and a hint) when not.

use super::{load, Failure};
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct ValidateArgs {
    /// The study file.
    pub study: PathBuf,
}

pub fn run(args: ValidateArgs) -> Result<u8, Failure> {
    let path = args.study;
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
    if study.sweep.is_some() {
        let (points, one, all) = auvmc::study::sweep::cost(&study);
        println!("sweep: {points} points x {one} runs = {all} runs");
    }
    Ok(0)
}
