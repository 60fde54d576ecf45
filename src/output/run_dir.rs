//! The layout of a run directory: the name of every file, the saved batches (written as they
//! complete, gathered at the end or by a reader of an interrupted run).

use super::traces::{traces_frame, SampleTrace};
use super::{read_parquet, write_parquet};
use anyhow::{Context, Result};
use polars::prelude::*;
use std::path::Path;

/// The study with every default filled in (the run's own study, re-read by `--resume`, the
/// report and `auvmc replay`).
pub const STUDY_RESOLVED: &str = "study.resolved.toml";
/// One row per (sample, controller).
pub const SAMPLES: &str = "samples.parquet";
/// One row per controller ([`crate::stats::summarize`]).
pub const SUMMARY: &str = "summary.parquet";
/// The same table as CSV.
pub const SUMMARY_CSV: &str = "summary.csv";
/// Spearman rank correlations ([`crate::stats::sensitivity`]).
pub const SENSITIVITY: &str = "sensitivity.parquet";
/// Why runs fail: one row per (controller, cause) ([`crate::stats::failures`]).
pub const FAILURES: &str = "failures.parquet";
/// The quantities that shift between failing and passing runs, per (controller, cause).
pub const FAILURE_SHIFTS: &str = "failure_shifts.parquet";
/// The saved traces ([`super::traces`]).
pub const TRACES: &str = "traces.parquet";
/// The human summary ([`crate::markdown`]).
pub const SUMMARY_MD: &str = "summary.md";
/// The folder of completed batches.
pub const BATCH_DIR: &str = "batches";
/// The manifest of a shard directory ([`crate::output::shard::ShardManifest`]).
pub const SHARD_MANIFEST: &str = "shard.json";

/// The samples file of batch `[start, end)` (its presence marks the batch complete).
pub fn batch_name(start: u32, end: u32) -> String {
    format!("samples-{start:09}-{end:09}.parquet")
}

/// The traces file of batch `[start, end)` (only when it traced a sample).
pub fn traces_name(start: u32, end: u32) -> String {
    format!("traces-{start:09}-{end:09}.parquet")
}

/// Sample ranges `[start, end)` already saved in `dir/batches`, sorted.
pub fn saved_ranges(dir: &Path) -> Result<Vec<(u32, u32)>> {
    let mut out = Vec::new();
    let bd = dir.join(BATCH_DIR);
    if !bd.exists() {
        return Ok(out);
    }
    for e in std::fs::read_dir(&bd).with_context(|| format!("reading {}", bd.display()))? {
        let name = e?.file_name().to_string_lossy().into_owned();
        if let Some(rest) = name
            .strip_prefix("samples-")
            .and_then(|r| r.strip_suffix(".parquet"))
        {
            if let Some((a, b)) = rest.split_once('-') {
                if let (Ok(a), Ok(b)) = (a.parse(), b.parse()) {
                    out.push((a, b));
                }
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Saves one completed batch: its traces (if any), then its samples table, whose presence marks
/// the batch complete.
pub fn write_batch(
    dir: &Path,
    (start, end): (u32, u32),
    samples: &DataFrame,
    traces: &[SampleTrace],
) -> Result<()> {
    let bd = dir.join(BATCH_DIR);
    if !traces.is_empty() {
        write_parquet(&bd.join(traces_name(start, end)), &traces_frame(traces)?)?;
    }
    write_parquet(&bd.join(batch_name(start, end)), samples)
}

/// Concatenates the saved batches of a run directory into the samples and traces tables,
/// ordered by sample then controller (batch order does not matter).
pub fn gather(dir: &Path) -> Result<(DataFrame, DataFrame)> {
    let bd = dir.join(BATCH_DIR);
    let ranges = saved_ranges(dir)?;
    let mut samples = Vec::new();
    let mut traces = Vec::new();
    for &(a, b) in &ranges {
        samples.push(read_parquet(&bd.join(batch_name(a, b)))?);
        let tp = bd.join(traces_name(a, b));
        if tp.exists() {
            traces.push(read_parquet(&tp)?);
        }
    }
    let concat = |dfs: Vec<DataFrame>| -> Result<Option<DataFrame>> {
        let mut it = dfs.into_iter();
        let Some(mut first) = it.next() else {
            return Ok(None);
        };
        for df in it {
            first.vstack_mut(&df)?;
        }
        // One chunk per column, so the written file does not depend on how the run was batched.
        first.rechunk_mut();
        Ok(Some(first))
    };
    let samples = concat(samples)?.context("no completed batch in the run directory")?;
    let traces = match concat(traces)? {
        Some(t) => t,
        None => traces_frame(&[])?,
    };
    Ok((samples, traces))
}

/// Rows per row group of a streamed samples.parquet (polars' default row-group size, so a table
/// small enough for one group is the same file as one written whole).
pub const ROW_GROUP_ROWS: usize = 512 * 512;

/// Writes samples.parquet from the saved batches, in sample order (batch order on disk does not
/// matter), holding at most one row group of [`ROW_GROUP_ROWS`] rows in memory: the file's
/// bytes depend only on the rows, not on how the run was batched or sharded. Written beside its
/// final name and renamed, as every file of a run. Returns the rows written.
pub fn write_samples_from_batches(dir: &Path) -> Result<u64> {
    write_samples_in_groups(dir, ROW_GROUP_ROWS)
}

/// [`write_samples_from_batches`] with row groups of `group_rows` rows.
pub fn write_samples_in_groups(dir: &Path, group_rows: usize) -> Result<u64> {
    let group_rows = group_rows.max(1);
    let bd = dir.join(BATCH_DIR);
    let ranges = saved_ranges(dir)?;
    if ranges.is_empty() {
        anyhow::bail!("no completed batch in the run directory {}", dir.display());
    }
    let path = dir.join(SAMPLES);
    let tmp = dir.join(format!(".{SAMPLES}.tmp"));
    let write = || -> Result<u64> {
        let mut out = GroupWriter {
            file: std::fs::File::create(&tmp)?,
            writer: None,
            rows: 0,
        };
        let mut pending: Option<DataFrame> = None;
        for &(a, b) in &ranges {
            let df = read_parquet(&bd.join(batch_name(a, b)))?;
            let mut acc = match pending.take() {
                Some(mut p) => {
                    p.vstack_mut(&df)?;
                    p
                }
                None => df,
            };
            while acc.height() >= group_rows {
                out.write(acc.slice(0, group_rows))?;
                acc = acc.slice(group_rows as i64, acc.height() - group_rows);
            }
            pending = Some(acc);
        }
        if let Some(rest) = pending.filter(|p| p.height() > 0) {
            out.write(rest)?;
        }
        let rows = out.rows;
        let file = out.finish()?;
        file.sync_all()?;
        std::fs::rename(&tmp, &path)?;
        Ok(rows)
    };
    write()
        .with_context(|| format!("writing {}", path.display()))
        .inspect_err(|_| {
            let _ = std::fs::remove_file(&tmp);
        })
}

/// Calls `f` with each saved batch's samples table, in sample order (one batch in memory at a
/// time).
pub fn for_each_batch(dir: &Path, mut f: impl FnMut(DataFrame) -> Result<()>) -> Result<()> {
    let bd = dir.join(BATCH_DIR);
    for (a, b) in saved_ranges(dir)? {
        f(read_parquet(&bd.join(batch_name(a, b)))?)?;
    }
    Ok(())
}

/// A Parquet file written one row group at a time.
struct GroupWriter {
    file: std::fs::File,
    writer: Option<polars::io::parquet::write::BatchedWriter<std::fs::File>>,
    rows: u64,
}

impl GroupWriter {
    /// Writes `group` as one row group.
    fn write(&mut self, mut group: DataFrame) -> Result<()> {
        group.rechunk_mut();
        if self.writer.is_none() {
            let schema = group.schema().clone();
            self.writer = Some(ParquetWriter::new(self.file.try_clone()?).batched(&schema)?);
        }
        self.rows += group.height() as u64;
        self.writer
            .as_mut()
            .expect("set above")
            .write_batch(&group)?;
        Ok(())
    }

    /// Writes the footer; returns the file.
    fn finish(self) -> Result<std::fs::File> {
        if let Some(w) = self.writer {
            w.finish()?;
        }
        Ok(self.file)
    }
}

/// The saved traces of a run directory in one table, ordered by sample then controller (empty
/// when no batch has traces).
pub fn gather_traces(dir: &Path) -> Result<DataFrame> {
    let bd = dir.join(BATCH_DIR);
    let mut traces: Option<DataFrame> = None;
    for (a, b) in saved_ranges(dir)? {
        let tp = bd.join(traces_name(a, b));
        if tp.exists() {
            let df = read_parquet(&tp)?;
            match traces.as_mut() {
                Some(t) => {
                    t.vstack_mut(&df)?;
                }
                None => traces = Some(df),
            }
        }
    }
    Ok(match traces {
        Some(mut t) => {
            t.rechunk_mut();
            t
        }
        None => traces_frame(&[])?,
    })
}

/// The aggregated tables of a finished run (samples.parquet is written apart, streamed from the
/// batches by [`write_samples_from_batches`]).
pub struct Aggregates<'a> {
    pub summary: &'a DataFrame,
    pub sensitivity: &'a DataFrame,
    pub traces: &'a DataFrame,
}

/// Writes the aggregated tables (summary as Parquet and CSV, sensitivity, traces).
pub fn write_aggregates(dir: &Path, a: &Aggregates) -> Result<()> {
    write_parquet(&dir.join(SUMMARY), a.summary)?;
    super::write_csv(&dir.join(SUMMARY_CSV), a.summary)?;
    write_parquet(&dir.join(SENSITIVITY), a.sensitivity)?;
    write_parquet(&dir.join(TRACES), a.traces)
}

/// Writes the failure tables ([`crate::stats::failures`]).
pub fn write_failures(dir: &Path, failures: &DataFrame, shifts: &DataFrame) -> Result<()> {
    write_parquet(&dir.join(FAILURES), failures)?;
    write_parquet(&dir.join(FAILURE_SHIFTS), shifts)
}
