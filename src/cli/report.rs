//! `auvmc report DIR`: report.html made again from a directory's saved data (a run, a sweep, or
//! the --out directory of `rare` / `falsify`), with no re-simulation but the handful of replayed
//! worst cases. Exit 0 written, 3 the directory cannot be read.

use super::Failure;
use anyhow::Context;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct ReportArgs {
    /// The run directory (or a sweep directory, or a `rare` / `falsify` output directory).
    pub run_dir: PathBuf,
}

pub fn run(args: ReportArgs) -> Result<u8, Failure> {
    let run_dir = args.run_dir;
    if auvmc::output::tune::is_tune_dir(&run_dir) {
        let path = auvmc::report::tune::render(&run_dir)?;
        println!("report: {}", path.display());
        return Ok(0);
    }
    if auvmc::output::sweep::is_sweep_dir(&run_dir) {
        let d = auvmc::output::sweep::load(&run_dir)
            .with_context(|| format!("reading the sweep directory {}", run_dir.display()))?;
        let path = auvmc::report::sweep::render(&d)?;
        println!("report: {}", path.display());
        return Ok(0);
    }
    let path = auvmc::report::render(&run_dir)
        .with_context(|| format!("rendering the report of {}", run_dir.display()))?;
    println!("report: {}", path.display());
    Ok(0)
}
