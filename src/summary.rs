//! The short human summary of a run: a table per controller, printed at the end and saved as
//! summary.md.

use crate::backend::Backend;
use crate::run::RequirementCheck;
use crate::study::Study;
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

/// The summary as Markdown.
pub fn summary_markdown(
    study: &Study,
    backend: &dyn Backend,
    summary: &DataFrame,
    requirements: &[RequirementCheck],
) -> Result<String> {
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
        "Backend: {} ({}). Horizon {} s, dt {} s, seed {}, design {:?}.",
        backend.name(),
        backend.device(),
        study.horizon_s,
        study.dt_s,
        study.seed,
        study.design
    )?;
    writeln!(
        s,
        "Sample 0 is the nominal instance. Intervals are exact (Clopper-Pearson) at {conf:.0} %."
    )?;
    writeln!(s)?;
    let ctrls = crate::output::str_column(summary, "controller")?;
    writeln!(s, "| controller | runs | ok | bound violated | barrier breached | diverged | infeasible at t0 | P(leave funnel) [{conf:.0} % CI] | P(breach or diverge) [{conf:.0} % CI] |")?;
    writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---|---|")?;
    for (row, c) in ctrls.into_iter().enumerate() {
        let n = |k: &str| fmt_opt(num(summary, k, row), 0);
        let p = |k: &str| {
            format!(
                "{} [{}, {}]",
                fmt_opt(num(summary, k, row), 4),
                fmt_opt(num(summary, &format!("{k}_lo"), row), 4),
                fmt_opt(num(summary, &format!("{k}_hi"), row), 4)
            )
        };
        writeln!(
            s,
            "| {c} | {} | {} | {} | {} | {} | {} | {} | {} |",
            n("n"),
            n("n_ok"),
            n("n_bound_violated"),
            n("n_barrier_breached"),
            n("n_diverged"),
            n("n_infeasible_at_t0"),
            p("p_leave_funnel"),
            p("p_breach_or_diverge")
        )?;
    }
    writeln!(s)?;
    writeln!(s, "Settling time [s] over the runs that settled (settled/unsettled), p50 / p95 / max; peak |z|/beta max:")?;
    writeln!(s)?;
    writeln!(s, "| controller | rho_e | theta_e | psi_e | peak rho | peak theta | peak psi | peak tau_u [N] p95 | peak tau_q [N m] p95 | peak tau_r [N m] p95 |")?;
    writeln!(s, "|---|---|---|---|---:|---:|---:|---:|---:|---:|")?;
    let ctrls = crate::output::str_column(summary, "controller")?;
    for (row, c) in ctrls.into_iter().enumerate() {
        let settle = |ch: &str| {
            format!(
                "{}/{}: {} / {} / {}",
                fmt_opt(num(summary, &format!("settle_{ch}_n"), row), 0),
                fmt_opt(num(summary, &format!("settle_{ch}_unsettled"), row), 0),
                fmt_opt(num(summary, &format!("settle_{ch}_p50"), row), 2),
                fmt_opt(num(summary, &format!("settle_{ch}_p95"), row), 2),
                fmt_opt(num(summary, &format!("settle_{ch}_max"), row), 2)
            )
        };
        let f = |k: &str, p: usize| fmt_opt(num(summary, k, row), p);
        writeln!(
            s,
            "| {c} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            settle("rho"),
            settle("theta"),
            settle("psi"),
            f("peak_ratio_rho_max", 3),
            f("peak_ratio_theta_max", 3),
            f("peak_ratio_psi_max", 3),
            f("peak_tau_u_p95", 1),
            f("peak_tau_q_p95", 1),
            f("peak_tau_r_p95", 1)
        )?;
    }
    writeln!(s)?;
    if let Some(n) = num(summary, "n_to_demonstrate_1pct", 0) {
        writeln!(
            s,
            "Sample size: showing P(leave funnel) < 1 % at {conf:.0} % confidence needs at least {n:.0} samples with no failure; estimating a probability to +-1 % needs {} (Chernoff-Hoeffding).",
            fmt_opt(num(summary, "n_to_estimate_1pct", 0), 0)
        )?;
        writeln!(s)?;
    }
    if requirements.is_empty() {
        writeln!(s, "Requirements: none stated.")?;
    } else {
        let pass = requirements.iter().all(|r| r.pass);
        writeln!(s, "Requirements: {}", if pass { "PASS" } else { "FAIL" })?;
        writeln!(s)?;
        for r in requirements {
            writeln!(
                s,
                "- [{}] {}: {} (measured {})",
                if r.pass { "pass" } else { "FAIL" },
                r.controller,
                r.requirement,
                fmt_opt(Some(r.value), 4)
            )?;
        }
    }
    Ok(s)
}
