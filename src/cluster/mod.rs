//! Beyond one machine: the job files of the schedulers that run a study's shards (`auvmc slurm`,
//! `auvmc k8s`). auvmc has no scheduler of its own. Which samples shard K of M runs and the shard
//! manifest are a shard directory's file format (`crate::output::shard`); the merge of the shards
//! into one run directory is an analysis (`crate::analysis::merge`).
//!
//! - [`slurm`]: `shards.sbatch` (an array job) and `merge.sbatch`, and their submission;
//! - [`k8s`]: an Indexed Job manifest and the merge Job.

pub mod k8s;
pub mod slurm;

pub(crate) use crate::output::shard::refuse;
pub use crate::output::shard::{self, Refused};
pub use crate::shell::shell_quote;
