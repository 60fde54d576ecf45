//! What the report reads from a run directory: the study, run.json, the samples, summary and
//! sensitivity tables and the traces. A run directory without the aggregated tables (an
//! interrupted run) is read from its saved batches, and the summary and sensitivity are
//! recomputed from the samples.

use crate::output::{self, traces::TRACE_COLUMNS};
use crate::sim::{state, TraceRow};
use crate::stats::{self, columns, SampleRow};
use crate::study::Study;
use anyhow::{Context, Result};
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Everything the report shows, as saved.
pub struct RunData {
    pub dir: PathBuf,
    pub study: Study,
    /// run.json (`Null` when missing).
    pub meta: serde_json::Value,
    /// The samples table, one row per (sample, controller).
    pub samples: DataFrame,
    /// The rows of `samples`, in table order.
    pub rows: Vec<SampleRow>,
    /// `diverge_cause` per row (when the table has the column).
    pub diverge_causes: Vec<Option<String>>,
    pub summary: DataFrame,
    pub sensitivity: DataFrame,
    /// Saved traces by (controller, sample).
    pub traces: BTreeMap<(String, u32), Vec<TraceRow>>,
    pub controllers: Vec<String>,
    pub quantities: Vec<String>,
    /// Notes about what was missing and recomputed.
    pub notes: Vec<String>,
}

/// The study of a run directory (its `study.resolved.toml`).
pub fn load_run_study(dir: &Path) -> Result<Study> {
    let path = dir.join("study.resolved.toml");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "reading {} (is {} a run directory?)",
            path.display(),
            dir.display()
        )
    })?;
    let meta = read_meta(dir);
    let name = meta
        .get("source")
        .and_then(|s| s.as_str())
        .map(str::to_string)
        .unwrap_or_else(|| path.display().to_string());
    let study = crate::study::parse_study(&text, &name)
        .with_context(|| format!("parsing {}", path.display()))?;
    Ok(study)
}

/// run.json, or `Null`.
pub fn read_meta(dir: &Path) -> serde_json::Value {
    std::fs::read_to_string(dir.join("run.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null)
}

/// The column `name` as nullable f64 (`None` entries for a missing column).
pub fn col_f64(df: &DataFrame, name: &str) -> Vec<Option<f64>> {
    match df.column(name).and_then(|c| c.cast(&DataType::Float64)) {
        Ok(c) => match c.f64() {
            Ok(ca) => ca.iter().collect(),
            Err(_) => vec![None; df.height()],
        },
        Err(_) => vec![None; df.height()],
    }
}

/// The column `name` as nullable strings (`None` entries for a missing column).
pub fn col_str(df: &DataFrame, name: &str) -> Vec<Option<String>> {
    match df.column(name).and_then(|c| c.cast(&DataType::String)) {
        Ok(c) => match c.str() {
            Ok(ca) => ca.iter().map(|v| v.map(str::to_string)).collect(),
            Err(_) => vec![None; df.height()],
        },
        Err(_) => vec![None; df.height()],
    }
}

/// A value of the summary table: row of `controller`, column `name`.
pub fn summary_value(summary: &DataFrame, controller: &str, name: &str) -> Option<f64> {
    let ctrl = col_str(summary, columns::CONTROLLER);
    let row = ctrl.iter().position(|c| c.as_deref() == Some(controller))?;
    col_f64(summary, name).get(row).copied().flatten()
}

/// The trace table as rows per (controller, sample), each sorted by time.
pub fn traces_from_frame(df: &DataFrame) -> Result<BTreeMap<(String, u32), Vec<TraceRow>>> {
    let mut out: BTreeMap<(String, u32), Vec<TraceRow>> = BTreeMap::new();
    if df.height() == 0 {
        return Ok(out);
    }
    let sample = df.column(columns::SAMPLE)?.cast(&DataType::UInt32)?;
    let sample: Vec<Option<u32>> = sample.u32()?.iter().collect();
    let ctrl = col_str(df, columns::CONTROLLER);
    let t = col_f64(df, "t");
    let names: Vec<&str> = TRACE_COLUMNS.to_vec();
    let cols: Vec<Vec<Option<f64>>> = names.iter().map(|n| col_f64(df, n)).collect();
    for r in 0..df.height() {
        let (Some(s), Some(c), Some(t)) = (sample[r], ctrl[r].clone(), t[r]) else {
            continue;
        };
        let v = |i: usize| cols[i][r].unwrap_or(f64::NAN);
        let mut st = [0.0; state::N];
        for (k, x) in st.iter_mut().enumerate().take(10) {
            *x = v(k);
        }
        for k in 0..9 {
            st[state::ALPHA_C + k] = v(22 + k);
        }
        let row = TraceRow {
            t,
            state: st,
            tau: [v(10), v(11), v(12)],
            errors: [v(13), v(14), v(15)],
            beta: [v(16), v(17), v(18)],
            reference: [v(19), v(20), v(21)],
            disturbance: [v(31), v(32), v(33), v(34), v(35)],
        };
        out.entry((c, s)).or_default().push(row);
    }
    for rows in out.values_mut() {
        rows.sort_by(|a, b| a.t.total_cmp(&b.t));
    }
    Ok(out)
}

/// Reads the run directory.
pub fn load(dir: &Path) -> Result<RunData> {
    let study = load_run_study(dir)?;
    let meta = read_meta(dir);
    let controllers: Vec<String> = study.controllers.iter().map(|c| c.name.clone()).collect();
    let mut notes = Vec::new();
    let samples_path = dir.join("samples.parquet");
    let (samples, traces_df) = if samples_path.exists() {
        let s = output::read_parquet(&samples_path)?;
        let tp = dir.join("traces.parquet");
        let t = if tp.exists() {
            Some(output::read_parquet(&tp)?)
        } else {
            None
        };
        (s, t)
    } else {
        let (s, t) = crate::run::gather(dir).with_context(|| {
            format!(
                "{} has neither samples.parquet nor a completed batch",
                dir.display()
            )
        })?;
        notes.push(format!(
            "samples.parquet is missing (interrupted run?): read {} rows from the saved batches",
            s.height()
        ));
        (s, Some(t))
    };
    let rows = stats::outcomes_from_frame(&samples)
        .map_err(anyhow::Error::from)
        .context("reading the samples table")?;
    let diverge_causes = col_str(&samples, "diverge_cause");
    let quantities = stats::quantities_of(&samples);
    let summary = match dir.join("summary.parquet") {
        p if p.exists() && samples_path.exists() => output::read_parquet(&p)?,
        _ => {
            notes.push("summary recomputed from the samples".into());
            stats::summarize(&samples, &controllers, study.requirements.confidence)?
        }
    };
    let sensitivity = match dir.join("sensitivity.parquet") {
        p if p.exists() && samples_path.exists() => output::read_parquet(&p)?,
        _ => {
            notes.push("sensitivity recomputed from the samples".into());
            stats::sensitivity(&samples, &controllers)?
        }
    };
    let traces = match traces_df {
        Some(t) => traces_from_frame(&t)?,
        None => BTreeMap::new(),
    };
    Ok(RunData {
        dir: dir.to_path_buf(),
        study,
        meta,
        samples,
        rows,
        diverge_causes,
        summary,
        sensitivity,
        traces,
        controllers,
        quantities,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::traces::{traces_frame, SampleTrace};

    #[test]
    fn traces_round_trip() {
        let row = |t: f64| {
            let mut r = TraceRow {
                t,
                state: [0.0; state::N],
                tau: [1.0, 2.0, 3.0],
                errors: [4.0, 5.0, 6.0],
                beta: [7.0, 8.0, 9.0],
                reference: [10.0, 11.0, 12.0],
                disturbance: [13.0, 14.0, 15.0, 16.0, 17.0],
            };
            for (k, x) in r.state.iter_mut().enumerate() {
                *x = 100.0 + k as f64 + t;
            }
            r
        };
        let traces = vec![
            SampleTrace {
                sample: 3,
                controller: "b".into(),
                rows: vec![row(0.0), row(0.1)],
            },
            SampleTrace {
                sample: 0,
                controller: "a".into(),
                rows: vec![row(0.0)],
            },
        ];
        let df = traces_frame(&traces).unwrap();
        let back = traces_from_frame(&df).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[&("b".to_string(), 3)], traces[0].rows);
        assert_eq!(back[&("a".to_string(), 0)], traces[1].rows);
        assert!(traces_from_frame(&traces_frame(&[]).unwrap())
            .unwrap()
            .is_empty());
    }
}
