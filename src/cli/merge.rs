//! `auvmc merge OUT_DIR SHARD_DIR...`: the shard directories of a study (or of a sweep) into one
//! complete run (or sweep) directory, aggregated as one machine's run, with the Sobol' indices
//! when the study asks for them. Exit as a run: 0 every requirement holds, 1 one fails, 2 a
//! missing, duplicated, unfinished or mismatched shard (named), 3 a run-time failure.

use super::{select_backend, verdict_code, Failure};
use auvmc::backend::BackendChoice;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct MergeArgs {
    /// The merged run directory (must not exist or be empty).
    pub out_dir: PathBuf,
    /// Every shard directory of the study (K = 0 .. M-1, in any order).
    #[arg(required = true)]
    pub shard_dirs: Vec<PathBuf>,
    /// Where the Sobol' design of `[sensitivity] method = "sobol"` integrates (the merge itself
    /// integrates nothing).
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// CPU threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

pub fn run(args: MergeArgs) -> Result<u8, Failure> {
    let MergeArgs {
        out_dir,
        shard_dirs,
        backend,
        threads,
    } = args;
    let sobol = shard_dirs
        .first()
        .and_then(|d| auvmc::output::load_run_study(d).ok())
        .is_some_and(|s| s.sensitivity.method == auvmc::study::SensitivityMethod::Sobol);
    // The backend is only chosen (and said) when there is something to integrate.
    let backend: Box<dyn auvmc::backend::Backend> = if sobol {
        select_backend(backend, threads)?
    } else {
        Box::new(auvmc::backend::cpu_backend(threads))
    };
    let command_line: Vec<String> = std::env::args().collect();
    let b = backend.as_ref();
    let (summary_md, dir, verdict, what) = if shard_dirs
        .first()
        .is_some_and(|d| auvmc::output::sweep::is_sweep_dir(d))
    {
        let r = auvmc::analysis::sweep::merge_sweep(&out_dir, &shard_dirs, command_line, b)?;
        (
            r.summary_md.clone(),
            r.dir.clone(),
            r.verdict(),
            "shards of a sweep",
        )
    } else {
        let r = auvmc::analysis::merge::merge(&out_dir, &shard_dirs, command_line, b)?;
        (r.summary_md.clone(), r.dir.clone(), r.verdict(), "shards")
    };
    println!("{summary_md}");
    println!("merged {} {what}: {}", shard_dirs.len(), dir.display());
    Ok(verdict_code(verdict))
}
