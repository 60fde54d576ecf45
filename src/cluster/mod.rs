//! Beyond one machine: a study cut into shards that run anywhere (`auvmc run --shard K/M`), their
//! merge into one run directory (`auvmc merge`), and the job files of the schedulers that run
//! the shards (`auvmc slurm`, `auvmc k8s`). auvmc has no scheduler of its own.
//!
//! - [`shard`]: which samples shard K of M runs (a function of N, M, K only), `--shard auto`
//!   from the scheduler's environment, the shard manifest (`shard.json`);
//! - [`merge`]: checks the manifests and writes a complete run directory whose `samples.parquet`
//!   and `summary.parquet` are byte-identical to a single-machine run;
//! - [`slurm`]: `shards.sbatch` (an array job) and `merge.sbatch`, and their submission;
//! - [`k8s`]: an Indexed Job manifest and the merge Job.

pub mod k8s;
pub mod merge;
pub mod shard;
pub mod slurm;

/// Bad input to a cluster command (a shard spec, a shard directory, a merge that cannot be
/// made): exit code 2, the message names what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Refused(pub String);

/// Returns a [`Refused`] error (as `anyhow`) with the formatted message.
macro_rules! refuse {
    ($($arg:tt)*) => {
        return Err(anyhow::Error::from($crate::cluster::Refused(format!($($arg)*))))
    };
}
pub(crate) use refuse;

/// `s` quoted for a POSIX shell (single quotes; a single quote inside becomes `'\''`).
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty()
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_./=:,+@%".contains(&b))
    {
        return s.to_string();
    }
    format!("'{}'", s.replace('\'', r"'\''"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_quoting() {
        assert_eq!(shell_quote("/a/b-c.toml"), "/a/b-c.toml");
        assert_eq!(shell_quote("a b"), "'a b'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(shell_quote(""), "''");
    }
}
