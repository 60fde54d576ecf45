//! `auvmc replay`: one sample of a run alone, on the CPU f64 reference path, with a trace. The
//! draw is the run's own: the study is re-read from `study.resolved.toml`, and a sample's draw
//! depends only on the study and its index. The report replays its worst cases with
//! [`replay_with`].

use crate::output::traces::{traces_frame, SampleTrace};
use crate::sim::{simulate, Outcome, TraceRow};
use crate::study::{Sampler, Study};
use anyhow::{bail, Context, Result};
use std::path::Path;

/// Replays `sample` of `controller` of `study` on the CPU f64 reference path with a trace row
/// every `every` steps (and at the end).
pub fn replay_with(
    study: &Study,
    sampler: &Sampler,
    sample: u32,
    controller: &str,
    every: u32,
) -> Result<(Outcome, Vec<TraceRow>)> {
    if sample >= study.samples {
        bail!(
            "sample {sample} is not in the study (it has samples 0..{})",
            study.samples
        );
    }
    let Some(c) = study.controller_index(controller) else {
        let names: Vec<&str> = study.controllers.iter().map(|c| c.name.as_str()).collect();
        bail!(
            "no controller {controller:?} in the study (controllers: {})",
            names.join(", ")
        );
    };
    let inst = sampler.draw(study, sample).instance;
    let (outcome, trace) = simulate(&study.setup(c), &inst, Some(every.max(1)));
    Ok((outcome, trace.unwrap_or_default()))
}

/// Replays one sample of a run alone with a trace row at every step: its outcome and full trace.
pub fn replay(run_dir: &Path, sample: u32, controller: &str) -> Result<(Outcome, Vec<TraceRow>)> {
    let study = crate::output::load_run_study(run_dir)?;
    replay_with(&study, &study.sampler(), sample, controller, 1)
}

/// Writes one replayed trace as CSV, in the columns of the run's trace table.
pub fn write_trace_csv(
    path: &Path,
    sample: u32,
    controller: &str,
    rows: Vec<TraceRow>,
    six_dof: bool,
) -> Result<()> {
    let trace = SampleTrace {
        sample,
        controller: controller.to_string(),
        rows,
        six_dof,
    };
    let df = traces_frame(std::slice::from_ref(&trace)).context("trace table")?;
    crate::output::write_csv(path, &df)
}

/// The command that replays one sample alone.
pub fn reproduce_command(run_dir: &Path, sample: u32, controller: &str) -> String {
    format!(
        "auvmc replay {} --sample {sample} --controller {}",
        shell_quote(&run_dir.display().to_string()),
        shell_quote(controller)
    )
}

/// Quotes a word for a POSIX shell when it needs it.
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./:=+,@%".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_are_quoted() {
        assert_eq!(
            reproduce_command(Path::new("reports/q-1"), 7, "tblf"),
            "auvmc replay reports/q-1 --sample 7 --controller tblf"
        );
        assert_eq!(shell_quote("a b'c"), "'a b'\\''c'");
        assert_eq!(shell_quote(""), "''");
    }
}
