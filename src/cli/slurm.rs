//! `auvmc slurm STUDY --shards M --out DIR`: the Slurm jobs of a study (an array job of shards,
//! then the merge afterok on it); with `--submit`, submitted. Exit 0 written (and submitted), 2 bad
//! input, 3 `sbatch` failed.

use super::{load, Failure};
use anyhow::Context;
use auvmc::backend::BackendChoice;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct SlurmArgs {
    /// The study file.
    pub study: PathBuf,
    /// Number of shards M (array tasks).
    #[arg(long, value_name = "M")]
    pub shards: u32,
    /// The job directory (on a file system the compute nodes share); the merged run lands in DIR/merged.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Slurm partition of both jobs.
    #[arg(long, value_name = "P")]
    pub partition: Option<String>,
    /// Wall-time limit of each task and of the merge (HH:MM:SS).
    #[arg(long, value_name = "HH:MM:SS")]
    pub time: Option<String>,
    /// GPUs per array task.
    #[arg(long, value_name = "G")]
    pub gpus_per_task: Option<u32>,
    /// CPUs per array task (each shard then runs that many threads).
    #[arg(long, value_name = "C")]
    pub cpus_per_task: Option<u32>,
    /// Slurm account of both jobs (`#SBATCH --account`).
    #[arg(long, value_name = "A")]
    pub account: Option<String>,
    /// Slurm QOS of both jobs (`#SBATCH --qos`).
    #[arg(long, value_name = "Q")]
    pub qos: Option<String>,
    /// Memory per node of both jobs (`#SBATCH --mem`, e.g. 16G).
    #[arg(long, value_name = "MEM")]
    pub mem: Option<String>,
    /// A further `#SBATCH` line of both jobs, one sbatch option (e.g. --sbatch=--constraint=a100); repeatable.
    #[arg(long = "sbatch", value_name = "OPTION", allow_hyphen_values = true)]
    pub sbatch: Vec<String>,
    /// Where the shards integrate.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Override the number of samples.
    #[arg(long)]
    pub samples: Option<u32>,
    /// Override the seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// The auvmc binary the jobs run (default: this one; it must be reachable from the compute nodes).
    #[arg(long, value_name = "PATH")]
    pub auvmc: Option<PathBuf>,
    /// Submit both jobs with sbatch (the merge afterok on the array) and print their ids.
    #[arg(long)]
    pub submit: bool,
}

pub fn run(args: SlurmArgs) -> Result<u8, Failure> {
    use auvmc::cluster::slurm;
    let study = load(&args.study, args.samples, args.seed)?;
    let auvmc = match args.auvmc {
        Some(p) => p,
        None => {
            std::env::current_exe().context("locating this auvmc binary (pass --auvmc PATH)")?
        }
    };
    let opts = slurm::SlurmOptions {
        shards: args.shards,
        out: args.out,
        partition: args.partition,
        time: args.time,
        gpus_per_task: args.gpus_per_task,
        cpus_per_task: args.cpus_per_task,
        account: args.account,
        qos: args.qos,
        mem: args.mem,
        extra: args.sbatch,
        backend: backend_word(args.backend),
        auvmc,
    };
    let jobs = slurm::write_jobs(&study, &opts)?;
    println!("wrote {}", jobs.shards_sbatch.display());
    println!("wrote {}", jobs.merge_sbatch.display());
    if !args.submit {
        println!(
            "submit with: auvmc slurm ... --submit, or: sbatch {} and sbatch --dependency=afterok:ARRAY_JOB_ID {}",
            jobs.shards_sbatch.display(),
            jobs.merge_sbatch.display()
        );
        return Ok(0);
    }
    let ids = slurm::submit(&jobs).context("submitting the jobs")?;
    println!(
        "submitted: shards array job {} ({} tasks), merge job {} (afterok:{})",
        ids.shards_job, jobs.shards, ids.merge_job, ids.shards_job
    );
    println!("shards job id: {}", ids.shards_job);
    println!("merge job id: {}", ids.merge_job);
    println!(
        "watch with: squeue -j {},{}; the merged run lands in {}",
        ids.shards_job,
        ids.merge_job,
        jobs.merged.display()
    );
    Ok(0)
}

/// The `--backend` value as it is spelled on the command line.
pub(crate) fn backend_word(b: BackendChoice) -> String {
    use clap::ValueEnum;
    b.to_possible_value()
        .map_or("auto".to_string(), |v| v.get_name().to_string())
}
