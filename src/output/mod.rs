//! The run directory, its one owner: creation (never over an earlier run), atomic writes, the
//! name of every file, the saved batches, the trace table, `run.json`, and reading it all back.
//!
//! - [`run_dir`]: the layout (file names), the batches, gathering them, writing the tables;
//! - [`meta`]: `run.json` as a typed struct ([`RunMeta`]);
//! - [`traces`]: the trace table, written and read by name from one column list;
//! - [`read`]: a whole run directory read back ([`RunData`]), for the report, the markdown
//!   summary and `auvmc replay`.
//!
//! The driver (`crate::run`) writes through this module; nothing here knows the driver.

pub mod meta;
pub mod read;
pub mod run_dir;
pub mod search;
pub mod shard;
pub mod sweep;
pub mod traces;
pub mod tune;

/// The Sobol' indices of a run directory (or of `auvmc sobol --out DIR`).
pub const SOBOL_FILE: &str = "sobol.parquet";

pub use meta::{RunMeta, RunStatus};
pub use read::{col_f64, col_str, load, load_run_study, load_with_cap, summary_value, RunData};
pub use run_dir::gather;

use anyhow::{Context, Result};
use polars::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically: a temporary file beside it, flushed and synced, then
/// renamed over `path`. A reader never sees a half-written file under the final name.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .context("atomic_write needs a file name")?
        .to_string_lossy();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write()
        .with_context(|| format!("writing {}", path.display()))
        .inspect_err(|_| {
            let _ = std::fs::remove_file(&tmp);
        })
}

/// A DataFrame as Parquet bytes.
pub fn parquet_bytes(df: &DataFrame) -> Result<Vec<u8>> {
    let mut buf = Vec::new();
    anyhow::Context::context(
        ParquetWriter::new(&mut buf).finish(&mut df.clone()),
        "encoding Parquet",
    )?;
    Ok(buf)
}

/// A DataFrame as CSV bytes (with header).
pub fn csv_bytes(df: &DataFrame) -> Result<Vec<u8>> {
    let mut buf = Vec::new();
    anyhow::Context::context(
        CsvWriter::new(&mut buf)
            .include_header(true)
            .finish(&mut df.clone()),
        "encoding CSV",
    )?;
    Ok(buf)
}

/// Writes `df` as Parquet at `path`, atomically.
pub fn write_parquet(path: &Path, df: &DataFrame) -> Result<()> {
    atomic_write(path, &parquet_bytes(df)?)
}

/// Writes `df` as CSV at `path`, atomically.
pub fn write_csv(path: &Path, df: &DataFrame) -> Result<()> {
    atomic_write(path, &csv_bytes(df)?)
}

/// Reads a Parquet file.
pub fn read_parquet(path: &Path) -> Result<DataFrame> {
    let f = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    anyhow::Context::with_context(ParquetReader::new(f).finish(), || {
        format!("reading {}", path.display())
    })
}

/// The values of a string column (nulls as empty strings).
pub fn str_column(df: &DataFrame, name: &str) -> Result<Vec<String>> {
    let c = df.column(name)?;
    Ok(c.str()?
        .iter()
        .map(|v| v.unwrap_or_default().to_string())
        .collect())
}

/// The current UTC time as `YYYYmmdd-HHMMSS` (no time-zone database needed).
pub fn utc_stamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Creates the run directory. With `explicit`, that directory itself (refused when it exists and
/// is not empty, with a [`shard::Refused`]: exit 2); otherwise a fresh `parent/<name>-<UTC stamp>` (suffixed `-2`, `-3`, ... if taken).
pub fn create_run_dir(explicit: Option<&Path>, parent: &Path, name: &str) -> Result<PathBuf> {
    if let Some(dir) = explicit {
        if dir.exists() {
            let mut entries =
                std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
            if entries.next().is_some() {
                // A usage error (exit 2): the flag names a folder that is taken.
                shard::refuse!(
                    "{} exists and is not empty: refusing to overwrite an earlier run (choose another --out)",
                    dir.display()
                );
            }
        } else {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        return Ok(dir.to_path_buf());
    }
    std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    let safe: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let base = format!("{safe}-{}", utc_stamp());
    for n in 1.. {
        let dir = if n == 1 {
            parent.join(&base)
        } else {
            parent.join(format!("{base}-{n}"))
        };
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e).with_context(|| format!("creating {}", dir.display())),
        }
    }
    unreachable!()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamp_has_the_expected_shape() {
        let s = utc_stamp();
        assert_eq!(s.len(), 15);
        assert!(s.starts_with("20") && s.as_bytes()[8] == b'-');
    }
}
