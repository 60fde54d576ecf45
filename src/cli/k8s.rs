//! `auvmc k8s STUDY --shards M --image IMAGE`: the Kubernetes Indexed Job that runs a study's
//! shards (with `--merge`: the merge Job), printed as YAML. Exit 0, 2 bad input.

use super::{load, Failure};
use auvmc::backend::BackendChoice;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct K8sArgs {
    /// The study file.
    pub study: PathBuf,
    /// Number of shards M (completions of the Indexed Job).
    #[arg(long, value_name = "M")]
    pub shards: u32,
    /// The container image (auvmc on its PATH, and /bin/sh).
    #[arg(long)]
    pub image: String,
    /// Pods running at once (default: M).
    #[arg(long)]
    pub parallelism: Option<u32>,
    /// The PersistentVolumeClaim (ReadWriteMany) mounted at /data in every pod.
    #[arg(long, default_value = "auvmc-data")]
    pub pvc: String,
    /// Name of the Kubernetes objects (default: auvmc-<study name>); the run lives in /data/<name>.
    #[arg(long)]
    pub name: Option<String>,
    /// GPUs per pod (nvidia.com/gpu).
    #[arg(long, value_name = "G")]
    pub gpus_per_pod: Option<u32>,
    /// CPUs per pod (request and limit; each shard then runs that many threads).
    #[arg(long, value_name = "C")]
    pub cpus_per_pod: Option<u32>,
    /// Where the shards integrate.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Override the number of samples.
    #[arg(long)]
    pub samples: Option<u32>,
    /// Override the seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Print the merge Job (the second step, once the shards' Job is complete).
    #[arg(long)]
    pub merge: bool,
}

pub fn run(args: K8sArgs) -> Result<u8, Failure> {
    use auvmc::cluster::k8s;
    let study = load(&args.study, args.samples, args.seed)?;
    let opts = k8s::K8sOptions {
        shards: args.shards,
        image: args.image,
        parallelism: args.parallelism,
        pvc: args.pvc,
        name: args.name,
        gpus_per_pod: args.gpus_per_pod,
        cpus_per_pod: args.cpus_per_pod,
        backend: super::slurm::backend_word(args.backend),
        merge: args.merge,
    };
    print!("{}", k8s::yaml(&k8s::manifests(&study, &opts)?)?);
    Ok(0)
}
