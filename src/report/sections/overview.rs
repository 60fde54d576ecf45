//! "Study at a glance": what was run (study, samples, simulation, controllers, backend, run time,
//! command), what was varied and how, and the requirements with their verdict and what the
//! confidence level means.

use super::super::data::{col_f64, summary_value, RunData};
use super::super::page::{self, badge, kv_table, swatch, table, Cell};
use super::super::svg::{self, color, escape, fmt_sig};
use super::common::{opt, pct, quantity_unit};
use crate::stats::columns;
use crate::stats::{RequirementCheck, Verdict};
use crate::study::Distribution;
use anyhow::Result;
use std::fmt::Write;

/// The section body.
pub fn body(d: &RunData) -> Result<String> {
    let mut s = study_table(d);
    for n in &d.notes {
        let _ = write!(s, "<div class=\"note\">{}</div>", escape(n));
    }
    s.push_str("<h3>What was varied</h3>");
    s.push_str(&varied(d));
    s.push_str("<h3>Requirements</h3>");
    s.push_str(&requirements(d));
    s.push_str(&confidence_note(d));
    Ok(s)
}

/// The requirement checks, recomputed from the saved rows by the one verdict code (`stats`).
pub fn requirement_checks(d: &RunData) -> Vec<RequirementCheck> {
    d.requirements.clone()
}

/// The verdict of the checks in words.
pub fn verdict_text(checks: &[RequirementCheck]) -> String {
    if checks.is_empty() {
        "no requirements stated".into()
    } else if checks.len() == 1 {
        format!(
            "the requirement check {}",
            if checks[0].pass { "passes" } else { "fails" }
        )
    } else if Verdict::of(checks) == Verdict::Pass {
        format!("all {} requirement checks pass", checks.len())
    } else {
        format!(
            "{} of {} requirement checks fail",
            checks.iter().filter(|c| !c.pass).count(),
            checks.len()
        )
    }
}

/// A distribution in words.
fn dist_text(d: &Distribution) -> String {
    match *d {
        Distribution::Fixed { value } => format!("fixed at {}", fmt_sig(value, 4)),
        Distribution::Uniform { low, high } => {
            format!("uniform on [{}, {}]", fmt_sig(low, 4), fmt_sig(high, 4))
        }
        Distribution::UniformPct { pct } => format!("uniform, nominal ± {} %", fmt_sig(pct, 3)),
        Distribution::Normal { mean, std } => {
            format!("normal, mean {}, std {}", fmt_sig(mean, 4), fmt_sig(std, 3))
        }
        Distribution::TruncatedNormal {
            mean,
            std,
            low,
            high,
        } => {
            format!(
                "normal (mean {}, std {}) truncated to [{}, {}]",
                fmt_sig(mean, 4),
                fmt_sig(std, 3),
                fmt_sig(low, 4),
                fmt_sig(high, 4)
            )
        }
        Distribution::LogNormal { mu, sigma } => format!(
            "log-normal, ln x ~ N({}, {}²)",
            fmt_sig(mu, 4),
            fmt_sig(sigma, 3)
        ),
    }
}

/// What a controller is, by its law: the barrier pattern's switches, or the other laws' own
/// description (a los_pid controller has no barrier, finite-time terms or MLP to list).
pub fn describe_controller(k: &crate::control::Controller<f64>) -> String {
    let on = |b: bool| if b { "on" } else { "off" };
    match &k.law {
        crate::control::Law::Pattern => format!(
            "{:?} barrier, finite-time terms {}, MLP {}",
            k.barrier,
            on(k.finite_time),
            on(k.mlp)
        ),
        crate::control::Law::LosPid(g) => format!(
            "LOS guidance with PID autopilots of speed, pitch and heading, look-ahead {} m, approach {} m/s; no barrier, no MLP",
            fmt_sig(g.lookahead_m, 3),
            fmt_sig(g.approach_speed_mps, 3)
        ),
        crate::control::Law::OpenLoop { tau } => format!(
            "open loop: constant tau_u = {} N, tau_q = {} N m, tau_r = {} N m",
            fmt_sig(tau[0], 4),
            fmt_sig(tau[1], 4),
            fmt_sig(tau[2], 4)
        ),
        crate::control::Law::File(l) => format!(
            "the law file {} (its parameters and source: Controllers side by side)",
            l.compiled.file
        ),
    }
}

/// The controllers of the study, one per line with its colour.
fn controller_lines(d: &RunData) -> String {
    let lines: Vec<String> = d
        .study
        .controllers
        .iter()
        .enumerate()
        .map(|(i, c)| {
            format!(
                "{}<strong>{}</strong> ({})",
                swatch(color(i)),
                escape(&c.name),
                escape(&describe_controller(&c.controller))
            )
        })
        .collect();
    lines.join("<br>")
}

/// The run time from run.json.
fn runtime(d: &RunData) -> String {
    let m = d.meta.as_ref();
    let timings = m.map(|m| m.timings_s).unwrap_or_default();
    match timings.total {
        Some(total) => format!(
            "{} s in total ({} s integrating, {} s aggregating); run status: {}",
            fmt_sig(total, 3),
            opt(timings.integrate, 3),
            opt(timings.aggregate_and_write, 3),
            escape(m.map_or("unknown", |m| m.status.name()))
        ),
        None => "not recorded".into(),
    }
}

/// The command line of the run from run.json, quoted for a shell.
fn command_line(d: &RunData) -> Option<String> {
    d.meta
        .as_ref()
        .map(|m| {
            m.command_line
                .iter()
                .map(|x| super::super::shell_quote(x))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .filter(|c| !c.is_empty())
}

/// What was run.
fn study_table(d: &RunData) -> String {
    let st = &d.study;
    let (backend, device) = d.backend();
    kv_table(&[
        ("Study", format!("<strong>{}</strong> (from <code>{}</code>)", escape(&st.name), escape(&st.source_name))),
        (
            "Samples",
            format!(
                "{} samples × {} controllers = {} runs ({} in the saved table); design {}, seed {}; sample 0 is the nominal instance",
                st.samples,
                st.controllers.len(),
                st.samples as u64 * st.controllers.len() as u64,
                d.table_rows,
                st.design.name(),
                st.seed
            ),
        ),
        ("Simulation", format!("horizon {} s, step {} s ({} RK4 steps), {:?} error convention", fmt_sig(st.horizon_s, 4), fmt_sig(st.dt_s, 3), st.steps(), st.convention)),
        ("Controllers", controller_lines(d)),
        ("Backend", format!("{} on {}", escape(backend), escape(device))),
        ("Run time", runtime(d)),
        ("Command", command_line(d).map(|c| format!("<code>{}</code>", escape(&c))).unwrap_or_else(|| "not recorded".into())),
    ])
}

/// The uncertain quantities: unit, nominal, distribution and the range drawn; then the
/// correlation blocks, if any.
fn varied(d: &RunData) -> String {
    let st = &d.study;
    if st.quantities.is_empty() {
        return page::p("Nothing was varied: every sample is the nominal instance (the spread comes from the Gauss-Markov currents alone, if any).");
    }
    let rows: Vec<Vec<Cell>> = st
        .quantities
        .iter()
        .map(|q| {
            let vals: Vec<f64> = col_f64(&d.samples, &columns::quantity(&q.name))
                .into_iter()
                .flatten()
                .collect();
            let ext = svg::finite_extent(vals.iter().copied());
            vec![
                Cell::Html(format!("<code>{}</code>", escape(&q.name))),
                Cell::Text(quantity_unit(&q.name).to_string()),
                Cell::Num(fmt_sig(q.nominal, 4)),
                Cell::Text(dist_text(&q.dist)),
                Cell::Num(
                    ext.map(|(a, b)| format!("{} … {}", fmt_sig(a, 4), fmt_sig(b, 4)))
                        .unwrap_or_else(|| "–".into()),
                ),
            ]
        })
        .collect();
    let mut s = table(
        "",
        &[
            "quantity".into(),
            "unit".into(),
            "nominal".into(),
            "distribution".into(),
            "drawn range".into(),
        ],
        &rows,
    );
    s.push_str(&correlations(d));
    s
}

/// The `[[correlation]]` blocks: every pair with the correlation asked for, the normal-score
/// correlation the Gaussian copula uses, the Spearman correlation that gives, and the Spearman
/// correlation of the draws (samples `>= 1` of the first controller's rows).
fn correlations(d: &RunData) -> String {
    let st = &d.study;
    if st.correlations.is_empty() {
        return String::new();
    }
    let first = d.controllers.first();
    let keep: Vec<bool> = d
        .rows
        .iter()
        .map(|r| r.sample > 0 && Some(&r.controller) == first)
        .collect();
    let column = |name: &str| -> Vec<Option<f64>> {
        col_f64(&d.samples, &columns::quantity(name))
            .into_iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(v, _)| v)
            .collect()
    };
    let mut rows = Vec::new();
    for (b, c) in st.correlations.iter().enumerate() {
        let r = c.normal_scores();
        for (i, qi) in c.quantities.iter().enumerate() {
            for (j, qj) in c.quantities.iter().enumerate().skip(i + 1) {
                let (x, y) = (column(qi), column(qj));
                let drawn = if x.len() == y.len() {
                    crate::stats::sensitivity::spearman(&x, &y).0
                } else {
                    None
                };
                rows.push(vec![
                    Cell::Num(b.to_string()),
                    Cell::Html(format!(
                        "<code>{}</code> – <code>{}</code>",
                        escape(qi),
                        escape(qj)
                    )),
                    Cell::Text(c.kind.name().to_string()),
                    Cell::Num(fmt_sig(c.matrix[i][j], 4)),
                    Cell::Num(fmt_sig(r[i][j], 4)),
                    Cell::Num(fmt_sig(
                        crate::study::correlation::normal_to_spearman(r[i][j]),
                        3,
                    )),
                    Cell::Num(drawn.map_or_else(|| "–".into(), |v| fmt_sig(v, 3))),
                ]);
            }
        }
    }
    let mut s = String::from("<p>Correlated quantities (<code>[[correlation]]</code>, a Gaussian copula: each quantity keeps its distribution above; a pair's normal-score correlation r gives the Spearman correlation (6/π) asin(r/2)); the drawn Spearman is that of the samples run:</p>");
    s.push_str(&table(
        "",
        &[
            "block".into(),
            "pair".into(),
            "kind".into(),
            "requested".into(),
            "normal-score r".into(),
            "Spearman".into(),
            "drawn Spearman".into(),
        ],
        &rows,
    ));
    s
}

/// The verdict and the table of requirement checks.
fn requirements(d: &RunData) -> String {
    let checks = requirement_checks(d);
    if checks.is_empty() {
        return "<div class=\"verdict none\">The study states no requirements (a <code>[requirements]</code> table in the study file adds them).</div>".into();
    }
    let pass = Verdict::of(&checks) == Verdict::Pass;
    let mut s = format!(
        "<div class=\"verdict {}\">{} {}</div>",
        if pass { "pass" } else { "fail" },
        badge(Some(pass)),
        escape(&verdict_text(&checks))
    );
    let rows: Vec<Vec<Cell>> = checks
        .iter()
        .map(|c| {
            vec![
                Cell::Text(c.controller.clone()),
                Cell::Text(c.requirement.clone()),
                Cell::Text(format!("{} {}", c.value_name(), fmt_sig(c.value, 4))),
                Cell::Num(fmt_sig(c.limit, 4)),
                Cell::Html(badge(Some(c.pass))),
            ]
        })
        .collect();
    s.push_str(&table(
        "",
        &[
            "controller".into(),
            "requirement".into(),
            "value".into(),
            "limit".into(),
            "verdict".into(),
        ],
        &rows,
    ));
    s
}

/// What the confidence level means for the probabilities and the requirements.
fn confidence_note(d: &RunData) -> String {
    let st = &d.study;
    let conf = st.requirements.confidence;
    let n_per = st.samples as u64;
    let zero_hi = if n_per > 0 && conf > 0.0 && conf < 1.0 {
        // One-sided upper limit at `conf` = upper end of the two-sided interval at 2 conf - 1.
        crate::stats::clopper_pearson(0, n_per, (2.0 * conf - 1.0).max(1e-9)).1
    } else {
        f64::NAN
    };
    let demo = d.controllers.first().and_then(|c| {
        summary_value(
            &d.summary,
            c,
            crate::stats::summary::col::N_TO_DEMONSTRATE_1PCT,
        )
    });
    let c = fmt_sig(conf * 100.0, 3);
    let c2 = fmt_sig((2.0 * conf - 1.0) * 100.0, 3);
    format!(
        "<p><strong>Confidence.</strong> Each probability is estimated from the {n_per} runs of a controller; the tables and plots give its exact two-sided Clopper–Pearson interval at {c} % confidence. A probability requirement is judged on the one-sided upper {c} % Clopper–Pearson limit (the upper end of the two-sided interval at {c2} %), so it passes only when the data demonstrate it: with zero failures in {n_per} runs that limit is {}{}. Settling-time requirements use the 95th percentile over all runs, an unsettled run counting as infinitely slow.</p>",
        pct(Some(zero_hi)),
        demo.map(|n| format!("; demonstrating a probability below 1 % at this confidence needs at least {} failure-free runs", fmt_sig(n, 6))).unwrap_or_default()
    )
}
