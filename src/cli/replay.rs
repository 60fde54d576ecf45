//! `auvmc replay RUN_DIR --sample N --controller NAME`: one sample of a run alone on the CPU
//! reference path, its outcome as JSON and (with `--trace-csv`) its full trace. Exit 0, 3 when
//! the sample or controller is not in the run.

use super::Failure;
use anyhow::Context;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct ReplayArgs {
    pub run_dir: PathBuf,
    #[arg(long)]
    pub sample: u32,
    #[arg(long)]
    pub controller: String,
    /// Write the trace (every step) as CSV here.
    #[arg(long)]
    pub trace_csv: Option<PathBuf>,
}

pub fn run(args: ReplayArgs) -> Result<u8, Failure> {
    let ReplayArgs {
        run_dir,
        sample,
        controller,
        trace_csv,
    } = args;
    let (outcome, rows) =
        auvmc::replay::replay(&run_dir, sample, &controller).with_context(|| {
            format!(
                "replaying sample {sample} of {controller} from {}",
                run_dir.display()
            )
        })?;
    println!(
        "sample {sample}, controller {controller}: {}",
        serde_json::to_string_pretty(&outcome).context("outcome")?
    );
    if let Some(path) = trace_csv {
        let six_dof = auvmc::output::load_run_study(&run_dir)?
            .plant
            .six_dof()
            .is_some();
        auvmc::replay::write_trace_csv(&path, sample, &controller, rows, six_dof)?;
        println!("trace: {}", path.display());
    }
    Ok(0)
}
