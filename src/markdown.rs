//! `summary.md`: the short human summary of a run, a table per controller, printed at the end
//! of a run. Built from the run directory as read back ([`RunData`]), like the report; the
//! statistics it shows are the summary table's ([`crate::stats::summary`]).

use crate::channels::{ErrorChannel, Input};
use crate::output::RunData;
use crate::sim::Status;
use crate::stats::summary::{col, Failure, Stat};
use crate::stats::Verdict;
use anyhow::Result;
use polars::prelude::*;
use std::fmt::Write;

fn num(df: &DataFrame, name: &str, row: usize) -> Option<f64> {
    let c = df.column(name).ok()?;
    let c = c.cast(&DataType::Float64).ok()?;
    c.f64().ok()?.get(row)
}

fn fmt_opt(v: Option<f64>, prec: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.prec$}"),
        Some(x) if x.is_infinite() => "inf".into(),
        _ => "-".into(),
    }
}

/// The summary of a run directory as Markdown.
pub fn summary_markdown(d: &RunData) -> Result<String> {
    let study = &d.study;
    let summary = &d.summary;
    let (backend, device) = d.backend();
    let mut s = String::new();
    let conf = study.requirements.confidence * 100.0;
    writeln!(
        s,
        "# {}: {} samples x {} controllers",
        study.name,
        study.samples,
        study.controllers.len()
    )?;
    writeln!(s)?;
    writeln!(
        s,
        "Backend: {backend} ({device}). Horizon {} s, dt {} s, seed {}, design {:?}.",
        study.horizon_s, study.dt_s, study.seed, study.design
    )?;
    writeln!(
        s,
        "Sample 0 is the nominal instance. Intervals are exact (Clopper-Pearson) at {conf:.0} %."
    )?;
    writeln!(s)?;
    let ctrls = crate::output::str_column(summary, col::CONTROLLER)?;
    writeln!(s, "| controller | runs | ok | bound violated | barrier breached | diverged | infeasible at t0 | P(leave funnel) [{conf:.0} % CI] | P(breach or diverge) [{conf:.0} % CI] |")?;
    writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---|---|")?;
    for (row, c) in ctrls.iter().enumerate() {
        let n = |k: &str| fmt_opt(num(summary, k, row), 0);
        let p = |f: Failure| {
            format!(
                "{} [{}, {}]",
                fmt_opt(num(summary, col::p(f), row), 4),
                fmt_opt(num(summary, &col::p_lo(f), row), 4),
                fmt_opt(num(summary, &col::p_hi(f), row), 4)
            )
        };
        let counts: Vec<String> = Status::ALL.iter().map(|&st| n(&col::count(st))).collect();
        writeln!(
            s,
            "| {c} | {} | {} | {} | {} |",
            n(col::N),
            counts.join(" | "),
            p(Failure::LeaveFunnel),
            p(Failure::BreachOrDiverge)
        )?;
    }
    writeln!(s)?;
    writeln!(s, "Settling time [s] over the runs that settled (settled/unsettled), p50 / p95 / max; peak |z|/beta max:")?;
    writeln!(s)?;
    let head: Vec<String> = ErrorChannel::ALL
        .iter()
        .map(|ch| format!("{}_e", ch.name()))
        .chain(
            ErrorChannel::ALL
                .iter()
                .map(|ch| format!("peak {}", ch.name())),
        )
        .chain(
            Input::ALL
                .iter()
                .map(|i| format!("peak {} [{}] p95", i.name(), i.unit())),
        )
        .collect();
    writeln!(s, "| controller | {} |", head.join(" | "))?;
    writeln!(s, "|---|---|---|---|---:|---:|---:|---:|---:|---:|")?;
    for (row, c) in ctrls.iter().enumerate() {
        let settle = |ch: ErrorChannel| {
            let v = |st: Stat, prec: usize| fmt_opt(num(summary, &col::settle(ch, st), row), prec);
            format!(
                "{}/{}: {} / {} / {}",
                v(Stat::N, 0),
                v(Stat::Unsettled, 0),
                v(Stat::P50, 2),
                v(Stat::P95, 2),
                v(Stat::Max, 2)
            )
        };
        let cells: Vec<String> = ErrorChannel::ALL
            .iter()
            .map(|&ch| settle(ch))
            .chain(
                ErrorChannel::ALL
                    .iter()
                    .map(|&ch| fmt_opt(num(summary, &col::peak_ratio(ch, Stat::Max), row), 3)),
            )
            .chain(
                Input::ALL
                    .iter()
                    .map(|&i| fmt_opt(num(summary, &col::peak(i, Stat::P95), row), 1)),
            )
            .collect();
        writeln!(s, "| {c} | {} |", cells.join(" | "))?;
    }
    writeln!(s)?;
    if let Some(n) = num(summary, col::N_TO_DEMONSTRATE_1PCT, 0) {
        writeln!(
            s,
            "Sample size: showing P(leave funnel) < 1 % at {conf:.0} % confidence needs at least {n:.0} samples with no failure; estimating a probability to +-1 % needs {} (Chernoff-Hoeffding).",
            fmt_opt(num(summary, col::N_TO_ESTIMATE_1PCT, 0), 0)
        )?;
        writeln!(s)?;
    }
    let requirements = &d.requirements;
    match Verdict::of(requirements) {
        Verdict::NoneStated => writeln!(s, "Requirements: none stated.")?,
        v => {
            let word = if v == Verdict::Pass { "PASS" } else { "FAIL" };
            writeln!(s, "Requirements: {word}")?;
            writeln!(s)?;
            for r in requirements {
                writeln!(
                    s,
                    "- [{}] {}: {} ({} {})",
                    if r.pass { "pass" } else { "FAIL" },
                    r.controller,
                    r.requirement,
                    r.value_name(),
                    fmt_opt(Some(r.value), 4)
                )?;
            }
        }
    }
    Ok(s)
}
/// The summary.md of a sweep directory, from the directory as read back.
pub fn sweep_summary(d: &crate::output::sweep::SweepData) -> String {
    use crate::output::sweep::{thresholds, POINTS_DIR, SWEEP_FILE};
    use crate::stats::Verdict;
    use std::fmt::Write;
    let mut s = String::new();
    let (p, one, all) = crate::study::sweep::cost(&d.study);
    let _ = writeln!(s, "# Sweep `{}`\n", d.study.name);
    for a in &d.spec.axes {
        let _ = writeln!(
            s,
            "- `{}`: {} values{} ({})",
            a.key,
            a.values.len(),
            if a.log { ", log scale" } else { "" },
            a.values
                .iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let _ = writeln!(
        s,
        "- {p} points x {one} runs ({} samples x {} controllers, the same draws at every point) = {all} runs",
        d.study.samples,
        d.study.controllers.len()
    );
    let verdict = Verdict::of(&d.checks.concat());
    let _ = writeln!(
        s,
        "- requirements: {}",
        match verdict {
            Verdict::NoneStated => "none stated".to_string(),
            Verdict::Pass => "every requirement holds at every point".to_string(),
            Verdict::Fail { failed, of } =>
                format!("{failed} of {of} checks fail (over all points): FAIL"),
        }
    );
    let th = thresholds(d);
    if !th.is_empty() {
        let _ = writeln!(s, "\n## Where each requirement holds\n");
        for (c, id, h) in th {
            let _ = writeln!(s, "- {c}, {id}: {}", h.describe(&d.spec.axes[0].key));
        }
    }
    let _ = writeln!(
        s,
        "\nTable: {SWEEP_FILE}; report: report.html; points: {POINTS_DIR}/<k>/."
    );
    s
}
