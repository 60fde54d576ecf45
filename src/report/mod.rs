//! The report of a run: `report.html` in the run directory, one self-contained page (inline CSS
//! and SVG, nothing fetched) that a control engineer reads: the study at a glance with the
//! requirements, the controllers side by side, the prescribed-performance funnels, the nominal
//! trajectories, inputs and adaptive parameters, the worst cases (replayed on the CPU f64
//! reference path) and the sensitivity to the uncertain quantities.
//!
//! [`render`] rebuilds it from the saved data alone (no re-simulation except the worst-case
//! replays, which are a handful of single runs, through [`crate::replay`]). It reads the run
//! directory through [`crate::output::read`] and knows nothing of the driver: a finished run and
//! `auvmc report` call the same [`render_data`].
//!
//! - [`svg`]: the plotting helpers;
//! - [`page`]: the HTML document and its pieces;
//! - [`data`]: the run directory as read back;
//! - [`sections`]: what each section shows.

pub mod data;
pub mod page;
pub mod search_page;
pub mod sections;
pub mod svg;
pub mod sweep;
pub mod tune;

pub use crate::replay::{replay, replay_with, reproduce_command, shell_quote};

use crate::sim::{Outcome, Status, TraceRow};
use crate::study::Sampler;
use anyhow::{Context, Result};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// The report's file name in the run directory.
pub const REPORT_FILE: &str = "report.html";
/// Most breaches and divergences detailed per controller beyond the `k` worst margins.
pub const MAX_FAILURE_CASES: usize = 5;
/// Most rows of a worst-case replay kept for plotting (the replay's step is chosen to fit).
pub const MAX_REPLAY_ROWS: u32 = 4000;

/// A sample the report details: the `k` smallest margins of each controller, and its breaches
/// and divergences (up to [`MAX_FAILURE_CASES`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    pub controller: String,
    pub sample: u32,
    /// Index into [`data::RunData::rows`].
    pub row: usize,
    /// 1-based rank by margin among the controller's runs.
    pub rank: usize,
    /// Among the `k` worst margins (otherwise listed as a breach or divergence).
    pub worst: bool,
}

/// A case replayed on the CPU reference path.
#[derive(Debug, Clone)]
pub struct Replay {
    pub outcome: Outcome,
    pub trace: Vec<TraceRow>,
}

/// The margin used to rank runs: the smallest channel margin, a NaN channel (a non-finite peak)
/// ranking as the worst (`Outcome::margin` skips NaN, as `f64::min` does).
pub fn rank_margin(o: &Outcome) -> f64 {
    o.channels
        .iter()
        .map(|c| c.margin())
        .fold(f64::INFINITY, |a, m| {
            if m.is_nan() {
                f64::NEG_INFINITY
            } else {
                a.min(m)
            }
        })
}

/// The cases of every controller: the `k` smallest margins, then the remaining breaches and
/// divergences by margin (up to `max_failures`). Returns them grouped by controller (in the order
/// of `controllers`) with, per controller, how many breaches/divergences were left out.
pub fn select_cases(
    rows: &[crate::stats::SampleRow],
    controllers: &[String],
    k: usize,
    max_failures: usize,
) -> (Vec<Case>, Vec<usize>) {
    let mut out = Vec::new();
    let mut left_out = Vec::new();
    for c in controllers {
        let mut idx: Vec<usize> = (0..rows.len())
            .filter(|&i| &rows[i].controller == c)
            .collect();
        idx.sort_by(|&a, &b| {
            rank_margin(&rows[a].outcome)
                .total_cmp(&rank_margin(&rows[b].outcome))
                .then(rows[a].sample.cmp(&rows[b].sample))
        });
        let mut failures = 0usize;
        let mut skipped = 0usize;
        for (pos, &i) in idx.iter().enumerate() {
            let worst = pos < k;
            let failure = matches!(
                rows[i].outcome.status,
                Status::BarrierBreached | Status::Diverged
            );
            if worst {
                out.push(Case {
                    controller: c.clone(),
                    sample: rows[i].sample,
                    row: i,
                    rank: pos + 1,
                    worst: true,
                });
            } else if failure {
                if failures < max_failures {
                    failures += 1;
                    out.push(Case {
                        controller: c.clone(),
                        sample: rows[i].sample,
                        row: i,
                        rank: pos + 1,
                        worst: false,
                    });
                } else {
                    skipped += 1;
                }
            }
        }
        left_out.push(skipped);
    }
    (out, left_out)
}

/// The nominal run (sample 0) of every controller: the saved trace when there is one, otherwise
/// a replay.
fn nominal_traces(d: &data::RunData, sampler: &Sampler) -> Vec<Result<(Vec<TraceRow>, bool)>> {
    d.controllers
        .par_iter()
        .map(|c| match d.traces.get(&(c.clone(), 0)) {
            Some(t) if !t.is_empty() => Ok((t.clone(), false)),
            _ => {
                replay_with(&d.study, sampler, 0, c, d.study.trace_every()).map(|(_, t)| (t, true))
            }
        })
        .collect()
}

/// Renders `report.html` in `run_dir` from the saved data (replaying only the worst cases), writes
/// it atomically and returns its path. A directory with the results of `auvmc rare` / `auvmc
/// falsify` (rare.json, falsify.json) and no run gets their sections alone
/// ([`sections::search`]); a run directory that also holds them gets them after its own.
pub fn render(run_dir: &Path) -> Result<PathBuf> {
    if !run_dir
        .join(crate::output::run_dir::STUDY_RESOLVED)
        .is_file()
        && sections::search::present(run_dir)
    {
        // The output directory of `auvmc rare` / `auvmc falsify`: their sections alone.
        let html = page::html(&sections::search_page(run_dir));
        let path = run_dir.join(REPORT_FILE);
        crate::output::atomic_write(&path, html.as_bytes())?;
        return Ok(path);
    }
    if !run_dir.join(crate::output::run_dir::SAMPLES).exists()
        && !run_dir.join(crate::output::meta::RUN_JSON).exists()
        && run_dir.join(crate::output::SOBOL_FILE).is_file()
    {
        // The output directory of `auvmc sobol --out DIR`: the Sobol' section alone.
        let html = page::html(&sections::sobol::sobol_page(run_dir)?);
        let path = run_dir.join(REPORT_FILE);
        crate::output::atomic_write(&path, html.as_bytes())?;
        return Ok(path);
    }
    let d = data::load(run_dir)
        .with_context(|| format!("reading the run directory {}", run_dir.display()))?;
    render_data(&d)
}

/// Renders `report.html` of a run directory already read (see [`render`]).
pub fn render_data(d: &data::RunData) -> Result<PathBuf> {
    let html = page::html(&run_page(d));
    let path = d.dir.join(REPORT_FILE);
    crate::output::atomic_write(&path, html.as_bytes())?;
    Ok(path)
}

/// The page of a run directory already read (its worst cases replayed).
pub fn run_page(d: &data::RunData) -> page::Page {
    let sampler = d.study.sampler();
    let k = d.study.output.worst_cases as usize;
    let (cases, left_out) = select_cases(&d.rows, &d.controllers, k, MAX_FAILURE_CASES);
    let every = d.study.steps().div_ceil(MAX_REPLAY_ROWS).max(1);
    let replays: Vec<Result<Replay>> = cases
        .par_iter()
        .map(|c| {
            replay_with(&d.study, &sampler, c.sample, &c.controller, every)
                .map(|(outcome, trace)| Replay { outcome, trace })
        })
        .collect();
    let nominal = nominal_traces(d, &sampler);
    sections::build(
        d,
        &sections::Extras {
            cases: &cases,
            left_out: &left_out,
            replays: &replays,
            nominal: &nominal,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{ChannelOutcome, InputOutcome};
    use crate::stats::SampleRow;

    fn row(sample: u32, controller: &str, status: Status, peak: f64) -> SampleRow {
        SampleRow {
            sample,
            controller: controller.into(),
            values: vec![],
            outcome: Outcome {
                status,
                event_time_s: None,
                t_end_s: 1.0,
                steps: 10,
                channels: [ChannelOutcome {
                    settling_time_s: None,
                    peak_ratio: peak,
                    first_violation_s: None,
                    time_outside_s: 0.0,
                    iae: 0.0,
                }; 3],
                inputs: [InputOutcome {
                    peak_abs: 1.0,
                    rms: 1.0,
                    peak_cmd: 0.0,
                    sat_frac: 0.0,
                }; 3],
                min_rho_e_m: 0.1,
                diverge_cause: None,
                breach_source: None,
                limit_ratio: [0.0; 4],
                peak_roll_rad: None,
            },
        }
    }

    #[test]
    fn cases_are_worst_margins_then_failures() {
        let rows = vec![
            row(0, "a", Status::Ok, 0.5),
            row(1, "a", Status::Diverged, 0.2),
            row(2, "a", Status::Ok, 0.9),
            row(3, "a", Status::BarrierBreached, 1.0),
            row(4, "a", Status::Diverged, f64::NAN),
            row(0, "b", Status::Ok, 0.1),
            row(5, "a", Status::Diverged, 0.3),
        ];
        let (cases, left) = select_cases(&rows, &["a".to_string(), "b".to_string()], 2, 1);
        let a: Vec<(u32, bool)> = cases
            .iter()
            .filter(|c| c.controller == "a")
            .map(|c| (c.sample, c.worst))
            .collect();
        // Worst: NaN first, then peak 1.0; then one of the remaining failures (peak 0.3 before 0.2).
        assert_eq!(a, vec![(4, true), (3, true), (5, false)]);
        assert_eq!(left, vec![1, 0]);
        let b: Vec<u32> = cases
            .iter()
            .filter(|c| c.controller == "b")
            .map(|c| c.sample)
            .collect();
        assert_eq!(b, vec![0]);
        let (none, _) = select_cases(&[], &["a".to_string()], 5, 10);
        assert!(none.is_empty());
    }
}
