//! The `auvmc` command line: parses the arguments and hands them to the subcommand's module
//! (`cli::<command>`), which runs it over the library and returns its exit code. Exit codes: 0
//! done (and every requirement holds), 1 a requirement or a verification failed, 2 bad input
//! (study file, flags), 3 a run-time failure, 130 interrupted (completed batches are kept;
//! `--resume` finishes).

mod cli;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "auvmc",
    version,
    about = "Monte Carlo robustness analysis of AUV trajectory-tracking controllers"
)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: cli::run::RunArgs,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a study (the default command: `auvmc STUDY` is `auvmc run STUDY`).
    Run(cli::run::RunArgs),
    /// Check a study file without running it.
    Validate(cli::validate::ValidateArgs),
    /// Regenerate report.html of a run directory from its saved data (no re-simulation); of the
    /// --out directory of `rare` / `falsify`, their sections (from rare.json / falsify.json).
    Report(cli::report::ReportArgs),
    /// Replay one sample of a run alone on the CPU reference path, with a full trace.
    Replay(cli::replay::ReplayArgs),
    /// Measure throughput (sample-steps per second) of every backend.
    Bench(cli::bench::BenchArgs),
    /// Estimate a rare failure probability by subset simulation (writes rare.json).
    Rare(cli::rare::RareArgs),
    /// Search the uncertain quantities for a failing run (CMA-ES; writes falsify.parquet).
    Falsify(cli::falsify::FalsifyArgs),
    /// Run the same samples on the GPU and CPU paths and compare them.
    Verify(cli::verify::VerifyArgs),
    /// Merge the shard directories of a study (`run --shard K/M`) into one complete run directory.
    Merge(cli::merge::MergeArgs),
    /// Write (and with --submit, submit) the Slurm jobs of a study: an array job of shards, then the merge.
    Slurm(cli::slurm::SlurmArgs),
    /// Print the Kubernetes Indexed Job that runs a study's shards (with --merge: the merge Job).
    K8s(cli::k8s::K8sArgs),
    /// Sobol' indices of the study's uncertain quantities from a Saltelli design (n_base (d + 2) runs per controller); writes DIR/sobol.parquet.
    Sobol(cli::sobol::SobolArgs),
    /// Tune the gains of [tune] for the requirement under uncertainty (CMA-ES on common random numbers), then validate them on fresh samples.
    Tune(cli::tune::TuneArgs),
}

fn main() -> ExitCode {
    // Mesa's Vulkan device-select layer connects to a display server only to rank GPUs for
    // presentation, and prints "XDG_RUNTIME_DIR is invalid" on headless machines; compute does not
    // need it. Set before any thread starts, and only if the user has not chosen.
    if std::env::var_os("NODEVICE_SELECT").is_none() {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
    let missing = auvmc::cpu::missing_target_features();
    if !missing.is_empty() {
        eprintln!("error: {}", auvmc::cpu::advice(&missing));
        return ExitCode::from(3);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Run(args)) => cli::run::run(args),
        Some(Command::Validate(args)) => cli::validate::run(args),
        Some(Command::Verify(args)) => cli::verify::run(args),
        Some(Command::Bench(args)) => cli::bench::run(args),
        Some(Command::Rare(args)) => cli::rare::run(args),
        Some(Command::Falsify(args)) => cli::falsify::run(args),
        Some(Command::Report(args)) => cli::report::run(args),
        Some(Command::Replay(args)) => cli::replay::run(args),
        Some(Command::Merge(args)) => cli::merge::run(args),
        Some(Command::Slurm(args)) => cli::slurm::run(args),
        Some(Command::K8s(args)) => cli::k8s::run(args),
        Some(Command::Sobol(args)) => cli::sobol::run(args),
        Some(Command::Tune(args)) => cli::tune::run(args),
        None => cli::run::run(cli.run),
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(f) => {
            eprintln!("error: {:#}", f.error);
            ExitCode::from(f.code)
        }
    }
}
