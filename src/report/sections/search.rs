//! The sections of `auvmc rare` and `auvmc falsify` results, read from the files they write in
//! their output directory (`rare.json`, `falsify.json` and the best point's pinned study
//! `best/study.resolved.toml`), never from the driver: subset simulation's estimate against
//! plain Monte Carlo at equal cost with its levels and thresholds, and the search's best score
//! per generation with the counterexample replayed on the CPU reference path (its errors in
//! their funnels and its inputs). `auvmc report DIR` on such a directory writes `report.html`
//! with these sections; a run directory that holds the files gets them after its own.

use super::{page::Section, section};
use crate::output::search::POINT_SAMPLE;
pub use crate::output::search::{
    present, read_falsify, read_rare, BEST_DIR, FALSIFY_JSON, RARE_JSON,
};
use crate::report::search_page::{falsify_body, rare_body};
use crate::sim::TraceRow;
use anyhow::Result;
use std::path::Path;

/// The ids of these sections, in page order.
pub const SEARCH_SECTION_IDS: [&str; 2] = ["rare", "falsify"];

/// The best point of a falsification replayed from its pinned study `pinned` (sample
/// [`POINT_SAMPLE`] is the point) on the CPU f64 reference path.
pub fn replay_pinned(pinned: &Path, controller: &str) -> Result<Vec<TraceRow>> {
    let s = crate::output::load_run_study(pinned)?;
    let (_, rows) =
        crate::replay::replay_with(&s, &s.sampler(), POINT_SAMPLE, controller, s.trace_every())?;
    Ok(rows)
}

fn rare_section(dir: &Path) -> Result<String> {
    Ok(rare_body(&read_rare(dir)?))
}

fn falsify_section(dir: &Path) -> Result<String> {
    let r = read_falsify(dir)?;
    // The pinned study lies in `dir/best` (the path in the JSON is where it was written, which
    // need not be where the directory is now).
    let pinned = dir.join(BEST_DIR);
    let trace = if pinned.is_dir() {
        Some(replay_pinned(&pinned, &r.controller)?)
    } else {
        None
    };
    let mut body = falsify_body(&r, trace.as_deref());
    if trace.is_none() {
        body.push_str(&super::page::p(
            "The best point has no pinned study (best/study.resolved.toml) to replay.",
        ));
    }
    Ok(body)
}

/// The sections of the results present in `dir` (none, one or both).
pub fn sections(dir: &Path) -> Vec<Section> {
    let mut out = Vec::new();
    if dir.join(RARE_JSON).is_file() {
        out.push(section(
            SEARCH_SECTION_IDS[0],
            "Rare failures: subset simulation",
            rare_section(dir),
        ));
    }
    if dir.join(FALSIFY_JSON).is_file() {
        out.push(section(
            SEARCH_SECTION_IDS[1],
            "Falsification search",
            falsify_section(dir),
        ));
    }
    out
}
