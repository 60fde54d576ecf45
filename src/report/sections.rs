//! What each section of the report shows, built from the run data.

use super::data::{col_f64, summary_value, RunData};
use super::page::{self, badge, figure, grid, kv_table, swatch, table, Cell, Page, Section};
use super::svg::{
    self, color, decimate, ecdf, escape, fmt_sig, histogram, BarChart, BarSeries, Layer, Plot,
    Projection, Stroke,
};
use super::{reproduce_command, Case, Replay};
use crate::sim::{state, Status, TraceRow};
use crate::stats::{columns, summary::status_count_column, SENSITIVITY_METRICS};
use crate::stats::{quantile_linear, RequirementCheck, Verdict};
use crate::study::Distribution;
use anyhow::Result;
use std::collections::BTreeMap;
use std::fmt::Write;

/// What the report computed beyond the saved data.
pub struct Extras<'a> {
    pub cases: &'a [Case],
    /// Per controller: breaches/divergences not detailed.
    pub left_out: &'a [usize],
    /// One per case.
    pub replays: &'a [Result<Replay>],
    /// Per controller: the nominal trace and whether it was replayed (not saved).
    pub nominal: &'a [Result<(Vec<TraceRow>, bool)>],
}

/// Error channels: (plain name, symbol, unit, funnel symbol).
const CHANNELS: [(&str, &str, &str, &str); 3] = [
    ("rho", "ρ_e", "m", "β_u"),
    ("theta", "θ_e", "rad", "β_q"),
    ("psi", "ψ_e", "rad", "β_r"),
];
/// Inputs: (plain name, symbol, unit).
const INPUTS: [(&str, &str, &str); 3] = [
    ("tau_u", "τ_u", "N"),
    ("tau_q", "τ_q", "N m"),
    ("tau_r", "τ_r", "N m"),
];
/// Most points of a plotted line.
const PLOT_POINTS: usize = 400;
/// Most points of a plotted line in a worst case.
const CASE_POINTS: usize = 200;
/// Most time points of a funnel envelope.
const ENVELOPE_POINTS: usize = 300;
/// Most points of a scatter plot (every k-th run beyond).
const MAX_SCATTER: usize = 1500;
const FUNNEL_COLOR: &str = "#222";
const REF_COLOR: &str = "#222";

fn status_color(s: Status) -> &'static str {
    match s {
        Status::Ok => "#009E73",
        Status::BoundViolated => "#E69F00",
        Status::BarrierBreached => "#D55E00",
        Status::Diverged => "#CC79A7",
        Status::InfeasibleAtT0 => "#7f7f7f",
    }
}

fn status_label(s: Status) -> &'static str {
    match s {
        Status::Ok => "ok",
        Status::BoundViolated => "bound violated",
        Status::BarrierBreached => "barrier breached",
        Status::Diverged => "diverged",
        Status::InfeasibleAtT0 => "infeasible at t0",
    }
}

fn opt(v: Option<f64>, sig: usize) -> String {
    match v {
        Some(x) => fmt_sig(x, sig),
        None => "–".into(),
    }
}

fn pct(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => {
            let p = 100.0 * x;
            if p != 0.0 && p.abs() < 0.1 {
                format!("{} %", fmt_sig(p, 2))
            } else {
                format!("{p:.1} %")
            }
        }
        _ => "–".into(),
    }
}

/// The quantity's unit, from the catalogue (empty for a name not in it).
pub fn quantity_unit(name: &str) -> &'static str {
    crate::study::quantity::quantity_unit(name)
}

fn with_unit(label: &str, unit: &str) -> String {
    if unit.is_empty() {
        format!("{label} [-]")
    } else {
        format!("{label} [{unit}]")
    }
}

/// A metric of the samples table in words, with its unit.
pub fn metric_label(m: &str) -> String {
    if m == columns::MARGIN {
        return "robustness margin 1 − max |z|/β [-]".into();
    }
    for (j, (name, sym, unit, beta)) in CHANNELS.iter().enumerate() {
        if m == columns::peak_ratio(j) {
            return format!("peak |{sym}|/{beta} [-]");
        }
        if m == columns::settle(j) {
            return format!("settling time of {sym} [s]");
        }
        if m == columns::iae(j) {
            return format!("IAE of {sym} [{unit} s]");
        }
        if m == columns::margin(j) {
            return format!("margin of {name} [-]");
        }
    }
    for (i, (_, sym, unit)) in INPUTS.iter().enumerate() {
        if m == columns::peak(i) {
            return format!("peak |{sym}| [{unit}]");
        }
        if m == columns::rms(i) {
            return format!("RMS {sym} [{unit}]");
        }
    }
    m.to_string()
}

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

/// Wraps a section body builder: an error becomes a visible error box.
fn section(id: &str, heading: &str, body: Result<String>) -> Section {
    let body = body.unwrap_or_else(|e| page::error_box(&format!("the {heading} section"), &e));
    Section {
        id: id.into(),
        heading: heading.into(),
        body,
    }
}

/// The whole page.
pub fn build(d: &RunData, x: &Extras) -> Page {
    let sections = vec![
        section("overview", "Study at a glance", overview(d)),
        section("controllers", "Controllers side by side", controllers(d)),
        section("funnels", "Prescribed-performance funnels", funnels(d, x)),
        section(
            "trajectories",
            "Nominal trajectories, inputs and adaptive parameters",
            trajectories(d, x),
        ),
        section("worst-cases", "Worst cases", worst_cases(d, x)),
        section("sensitivity", "Sensitivity", sensitivity(d)),
    ];
    let st = &d.study;
    let subtitle = format!(
        "{} samples × {} controller{} · {} · run directory <code>{}</code>",
        st.samples,
        st.controllers.len(),
        if st.controllers.len() == 1 { "" } else { "s" },
        escape(&verdict_text(&requirement_checks(d))),
        escape(&d.dir.display().to_string())
    );
    Page {
        title: format!("auvmc report: {}", st.name),
        subtitle,
        sections,
        footer: format!(
            "Generated by auvmc {} at {} UTC from the saved data of the run (worst cases replayed on the CPU f64 reference path). Regenerate with <code>auvmc report {}</code>.",
            env!("CARGO_PKG_VERSION"),
            crate::output::utc_stamp(),
            escape(&super::shell_quote(&d.dir.display().to_string()))
        ),
    }
}

/// The requirement checks: the ones run.json saved, else recomputed.
fn requirement_checks(d: &RunData) -> Vec<RequirementCheck> {
    d.requirements.clone()
}

fn verdict_text(checks: &[RequirementCheck]) -> String {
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

fn overview(d: &RunData) -> Result<String> {
    let st = &d.study;
    let m = d.meta.as_ref();
    let mut s = String::new();
    let ctrls: Vec<String> = st
        .controllers
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let k = &c.controller;
            format!(
                "{}<strong>{}</strong> ({:?} barrier, finite-time terms {}, MLP {})",
                swatch(color(i)),
                escape(&c.name),
                k.barrier,
                if k.finite_time { "on" } else { "off" },
                if k.mlp { "on" } else { "off" }
            )
        })
        .collect();
    let timings = m.map(|m| m.timings_s).unwrap_or_default();
    let runtime = match timings.total {
        Some(total) => format!(
            "{} s in total ({} s integrating, {} s aggregating); run status: {}",
            fmt_sig(total, 3),
            opt(timings.integrate, 3),
            opt(timings.aggregate_and_write, 3),
            escape(m.map_or("unknown", |m| m.status.name()))
        ),
        None => "not recorded".into(),
    };
    let cmd = m
        .map(|m| {
            m.command_line
                .iter()
                .map(|x| super::shell_quote(x))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .filter(|c| !c.is_empty());
    let (backend, device) = d.backend();
    let n_runs = d.rows.len();
    s.push_str(&kv_table(&[
        ("Study", format!("<strong>{}</strong> (from <code>{}</code>)", escape(&st.name), escape(&st.source_name))),
        (
            "Samples",
            format!(
                "{} samples × {} controllers = {} runs ({} in the saved table); design {}, seed {}; sample 0 is the nominal instance",
                st.samples,
                st.controllers.len(),
                st.samples as u64 * st.controllers.len() as u64,
                n_runs,
                st.design.name(),
                st.seed
            ),
        ),
        ("Simulation", format!("horizon {} s, step {} s ({} RK4 steps), {:?} error convention", fmt_sig(st.horizon_s, 4), fmt_sig(st.dt_s, 3), st.steps(), st.convention)),
        ("Controllers", ctrls.join("<br>")),
        ("Backend", format!("{} on {}", escape(backend), escape(device))),
        ("Run time", runtime),
        ("Command", cmd.map(|c| format!("<code>{}</code>", escape(&c))).unwrap_or_else(|| "not recorded".into())),
    ]));
    for n in &d.notes {
        let _ = write!(s, "<div class=\"note\">{}</div>", escape(n));
    }

    // What was varied.
    s.push_str("<h3>What was varied</h3>");
    if st.quantities.is_empty() {
        s.push_str(&page::p("Nothing was varied: every sample is the nominal instance (the spread comes from the Gauss-Markov currents alone, if any)."));
    } else {
        let mut rows = Vec::new();
        for q in &st.quantities {
            let vals: Vec<f64> = col_f64(&d.samples, &columns::quantity(&q.name))
                .into_iter()
                .flatten()
                .collect();
            let ext = svg::finite_extent(vals.iter().copied());
            rows.push(vec![
                Cell::Html(format!("<code>{}</code>", escape(&q.name))),
                Cell::Text(quantity_unit(&q.name).to_string()),
                Cell::Num(fmt_sig(q.nominal, 4)),
                Cell::Text(dist_text(&q.dist)),
                Cell::Num(
                    ext.map(|(a, b)| format!("{} … {}", fmt_sig(a, 4), fmt_sig(b, 4)))
                        .unwrap_or_else(|| "–".into()),
                ),
            ]);
        }
        s.push_str(&table(
            "",
            &[
                "quantity".into(),
                "unit".into(),
                "nominal".into(),
                "distribution".into(),
                "drawn range".into(),
            ],
            &rows,
        ));
    }

    // Requirements.
    s.push_str("<h3>Requirements</h3>");
    let checks = requirement_checks(d);
    let conf = st.requirements.confidence;
    if checks.is_empty() {
        s.push_str("<div class=\"verdict none\">The study states no requirements (a <code>[requirements]</code> table in the study file adds them).</div>");
    } else {
        let pass = Verdict::of(&checks) == Verdict::Pass;
        let _ = write!(
            s,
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
                    Cell::Num(fmt_sig(c.value, 4)),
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
                "measured".into(),
                "limit".into(),
                "verdict".into(),
            ],
            &rows,
        ));
    }
    let n_per = st.samples as u64;
    let zero_hi = if n_per > 0 && conf > 0.0 && conf < 1.0 {
        // One-sided upper limit at `conf` = upper end of the two-sided interval at 2 conf - 1.
        crate::stats::clopper_pearson(0, n_per, (2.0 * conf - 1.0).max(1e-9)).1
    } else {
        f64::NAN
    };
    let demo = d
        .controllers
        .first()
        .and_then(|c| summary_value(&d.summary, c, "n_to_demonstrate_1pct"));
    let c = fmt_sig(conf * 100.0, 3);
    let c2 = fmt_sig((2.0 * conf - 1.0) * 100.0, 3);
    let _ = write!(
        s,
        "<p><strong>Confidence.</strong> Each probability is estimated from the {n_per} runs of a controller; the tables and plots give its exact two-sided Clopper–Pearson interval at {c} % confidence. A probability requirement is judged on the one-sided upper {c} % Clopper–Pearson limit (the upper end of the two-sided interval at {c2} %), so it passes only when the data demonstrate it: with zero failures in {n_per} runs that limit is {}{}. Settling-time requirements use the 95th percentile over all runs, an unsettled run counting as infinitely slow.</p>",
        pct(Some(zero_hi)),
        demo.map(|n| format!("; demonstrating a probability below 1 % at this confidence needs at least {} failure-free runs", fmt_sig(n, 6))).unwrap_or_default()
    );
    Ok(s)
}

/// Per controller: the rows of the samples table that belong to it.
fn rows_of(d: &RunData, c: &str) -> Vec<usize> {
    (0..d.rows.len())
        .filter(|&i| d.rows[i].controller == c)
        .collect()
}

fn controllers(d: &RunData) -> Result<String> {
    let mut s = String::new();
    let sv = |c: &str, k: &str| summary_value(&d.summary, c, k);
    // The side-by-side table.
    let mut headers = vec![String::new()];
    headers.extend(d.controllers.iter().cloned());
    let mut rows: Vec<Vec<Cell>> = Vec::new();
    let mut add = |label: &str, f: &dyn Fn(&str) -> String| {
        let mut r = vec![Cell::Text(label.to_string())];
        r.extend(d.controllers.iter().map(|c| Cell::Num(f(c))));
        rows.push(r);
    };
    add("runs", &|c| opt(sv(c, "n"), 8));
    for st in Status::ALL {
        add(status_label(st), &|c| {
            let n = sv(c, &status_count_column(st));
            let tot = sv(c, "n").unwrap_or(0.0);
            match n {
                Some(k) if tot > 0.0 => format!("{} ({})", fmt_sig(k, 8), pct(Some(k / tot))),
                _ => opt(n, 8),
            }
        });
    }
    let prob = |c: &str, k: &str| {
        format!(
            "{} [{}, {}]",
            pct(sv(c, k)),
            pct(sv(c, &format!("{k}_lo"))),
            pct(sv(c, &format!("{k}_hi")))
        )
    };
    add("P(leave funnel) [CI]", &|c| prob(c, "p_leave_funnel"));
    add("P(breach or diverge) [CI]", &|c| {
        prob(c, "p_breach_or_diverge")
    });
    for (name, sym, _, _) in CHANNELS {
        let label = format!("settling {sym} p50 / p95 [s] (settled)");
        add(&label, &|c| {
            format!(
                "{} / {} ({} of {})",
                opt(sv(c, &format!("settle_{name}_p50")), 3),
                opt(sv(c, &format!("settle_{name}_p95")), 3),
                opt(sv(c, &format!("settle_{name}_n")), 8),
                opt(sv(c, "n"), 8)
            )
        });
    }
    for (j, (_, sym, _, beta)) in CHANNELS.iter().enumerate() {
        let label = format!("peak |{sym}|/{beta} p95 / max");
        let pr = columns::peak_ratio(j);
        add(&label, &|c| {
            format!(
                "{} / {}",
                opt(sv(c, &format!("{pr}_p95")), 3),
                opt(sv(c, &format!("{pr}_max")), 3)
            )
        });
    }
    add("smallest margin", &|c| {
        opt(sv(c, &format!("{}_min", columns::MARGIN)), 3)
    });
    for (i, (_, sym, unit)) in INPUTS.iter().enumerate() {
        let label = format!("peak |{sym}| p95 [{unit}]");
        let p = columns::peak(i);
        add(&label, &|c| opt(sv(c, &format!("{p}_p95")), 4));
    }
    s.push_str(&table("numeric", &headers, &rows));
    s.push_str(&page::p("Intervals are exact (Clopper–Pearson) at the study's confidence. Settling statistics are over the runs that settled; the count settled is in brackets. The margin is 1 − max |z|/β over the run and the three channels: below 0, the run left a funnel."));

    // Plots.
    let mut figs = Vec::new();
    let present: Vec<Status> = Status::ALL
        .into_iter()
        .filter(|&st| {
            d.controllers
                .iter()
                .any(|c| sv(c, &status_count_column(st)).unwrap_or(0.0) > 0.0)
        })
        .collect();
    let mut b = BarChart::new("status-breakdown", "Status of the runs", "runs");
    b.categories = d.controllers.clone();
    b.stacked = true;
    b.series = present
        .iter()
        .map(|&st| BarSeries {
            label: status_label(st).into(),
            color: status_color(st).into(),
            values: d
                .controllers
                .iter()
                .map(|c| sv(c, &status_count_column(st)).unwrap_or(f64::NAN))
                .collect(),
            intervals: None,
            bar_colors: None,
        })
        .collect();
    b.empty_message = "no runs".into();
    figs.push(figure(
        &b.render(),
        "How each controller's runs ended (stacked counts).",
    ));

    let mut b = BarChart::new(
        "p-leave-funnel",
        "Failure probabilities with intervals",
        "probability [-]",
    );
    b.categories = d.controllers.clone();
    b.show_values = true;
    let his: Vec<f64> = d
        .controllers
        .iter()
        .flat_map(|c| [sv(c, "p_leave_funnel_hi"), sv(c, "p_breach_or_diverge_hi")])
        .flatten()
        .collect();
    let top = his.iter().copied().fold(0.0, f64::max);
    b.domain = Some((
        0.0,
        svg::nice_domain(0.0, (top * 1.15).clamp(0.01, 1.0), 5)
            .1
            .clamp(0.01, 1.0),
    ));
    for (key, label, col) in [
        ("p_leave_funnel", "P(leave funnel)", "#0072B2"),
        ("p_breach_or_diverge", "P(breach or diverge)", "#D55E00"),
    ] {
        b.series.push(BarSeries {
            label: label.into(),
            color: col.into(),
            values: d
                .controllers
                .iter()
                .map(|c| sv(c, key).unwrap_or(f64::NAN))
                .collect(),
            intervals: Some(
                d.controllers
                    .iter()
                    .map(|c| {
                        (
                            sv(c, &format!("{key}_lo")).unwrap_or(f64::NAN),
                            sv(c, &format!("{key}_hi")).unwrap_or(f64::NAN),
                        )
                    })
                    .collect(),
            ),
            bar_colors: None,
        });
    }
    figs.push(figure(
        &b.render(),
        &format!(
            "Estimated probabilities; whiskers: the {} % Clopper–Pearson interval.",
            fmt_sig(d.study.requirements.confidence * 100.0, 3)
        ),
    ));

    let settle_vals = |c: &str, j: usize| -> (Vec<f64>, usize) {
        let idx = rows_of(d, c);
        (
            idx.iter()
                .filter_map(|&i| d.rows[i].outcome.channels[j].settling_time_s)
                .collect(),
            idx.len(),
        )
    };
    for (j, (name, sym, _, _)) in CHANNELS.iter().enumerate() {
        let all: Vec<f64> = d
            .controllers
            .iter()
            .flat_map(|c| settle_vals(c, j).0)
            .collect();
        let top = svg::finite_extent(all.iter().copied())
            .map(|e| e.1)
            .unwrap_or(d.study.horizon_s);
        let x_hi = svg::nice_domain(0.0, top.max(1e-3), 6)
            .1
            .min(d.study.horizon_s.max(1e-3));
        let mut p = Plot::new(
            format!("settling-ecdf-{name}"),
            format!("Settling time of {sym}"),
            "settling time [s]",
            "fraction of runs [-]",
        )
        .x_domain((0.0, x_hi))
        .y_domain((0.0, 1.0))
        .empty_message("no run settled");
        for (i, c) in d.controllers.iter().enumerate() {
            let (v, n) = settle_vals(c, j);
            let (mut x, mut y) = ecdf(&v, n);
            // Held to the right edge: the plateau is the fraction that settled.
            if let Some(&last) = y.last() {
                x.push(x_hi);
                y.push(last);
            }
            let (x, y) = decimate(&x, &y, PLOT_POINTS);
            p.layers.push(Layer::Line {
                x,
                y,
                stroke: Stroke::solid(color(i), 1.8),
                label: Some(format!("{c} ({} of {n} settled)", v.len())),
                step: true,
            });
        }
        if let Some(lim) = d.study.requirements.max_settling_p95_s[j] {
            p.layers.push(Layer::VLine {
                x: lim,
                stroke: Stroke::dashed("#cf222e", 1.2),
                label: Some(format!("requirement: p95 ≤ {} s", fmt_sig(lim, 3))),
            });
            p.layers.push(Layer::HLine {
                y: 0.95,
                stroke: Stroke::dashed("#999", 1.0),
                label: None,
            });
        }
        figs.push(figure(&p.render(), &format!("Empirical CDF of the settling time of {sym} (into its settling band, to the horizon); a curve ending below 1 means some runs never settled.")));
    }

    for (j, (name, sym, _, beta)) in CHANNELS.iter().enumerate() {
        let all: Vec<f64> = d
            .rows
            .iter()
            .map(|r| r.outcome.channels[j].peak_ratio)
            .filter(|v| v.is_finite())
            .collect();
        let max = all.iter().copied().fold(0.0, f64::max);
        let hi = max.clamp(1.05, 3.0);
        let hidden = all.iter().filter(|&&v| v > hi).count();
        let mut p = Plot::new(
            format!("peak-ratio-hist-{name}"),
            format!("Peak normalised error |{sym}|/{beta}"),
            format!("peak |{sym}|/{beta} [-]"),
            "runs",
        )
        .empty_message("no run");
        for (i, c) in d.controllers.iter().enumerate() {
            let v: Vec<f64> = rows_of(d, c)
                .iter()
                .map(|&k| d.rows[k].outcome.channels[j].peak_ratio)
                .collect();
            let (edges, counts) = histogram(&v, 30, Some((0.0, hi)));
            p.layers.push(Layer::Histogram {
                edges,
                counts,
                color: color(i).into(),
                label: Some(c.clone()),
            });
        }
        p.layers.push(Layer::VLine {
            x: 1.0,
            stroke: Stroke::dashed(FUNNEL_COLOR, 1.3),
            label: Some("funnel boundary".into()),
        });
        let cap = if hidden > 0 {
            format!(" {hidden} runs above {} are not shown.", fmt_sig(hi, 3))
        } else {
            String::new()
        };
        figs.push(figure(
            &p.render(),
            &format!("Largest |{sym}|/{beta} over each run: past 1, the run left the funnel.{cap}"),
        ));
    }

    for (i, (name, sym, unit)) in INPUTS.iter().enumerate() {
        let all: Vec<f64> = d
            .rows
            .iter()
            .map(|r| r.outcome.inputs[i].peak_abs)
            .filter(|v| v.is_finite())
            .collect();
        let ext = svg::finite_extent(all.iter().copied());
        let log = matches!(ext, Some((a, b)) if a > 0.0 && b / a > 50.0);
        let mut p = Plot {
            x_log: log,
            ..Plot::new(
                format!("peak-input-ecdf-{name}"),
                format!("Peak input |{sym}|"),
                format!(
                    "peak |{sym}| [{unit}]{}",
                    if log { " (log scale)" } else { "" }
                ),
                "fraction of runs [-]",
            )
        }
        .y_domain((0.0, 1.0))
        .empty_message("no run");
        for (k, c) in d.controllers.iter().enumerate() {
            let idx = rows_of(d, c);
            let v: Vec<f64> = idx
                .iter()
                .map(|&r| d.rows[r].outcome.inputs[i].peak_abs)
                .collect();
            let (x, y) = ecdf(&v, idx.len());
            let (x, y) = decimate(&x, &y, PLOT_POINTS);
            p.layers.push(Layer::Line {
                x,
                y,
                stroke: Stroke::solid(color(k), 1.8),
                label: Some(c.clone()),
                step: true,
            });
        }
        figs.push(figure(
            &p.render(),
            &format!("Empirical CDF of the largest |{sym}| each run asked for."),
        ));
    }
    s.push_str(&grid("three", &figs));
    Ok(s)
}

/// The quantile `p` of unsorted values.
fn quantile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    quantile_linear(v, p)
}

/// Per time point of the trace grid: (t, 5 %, 95 %, min, max) of channel `j` over the traces.
fn envelope(traces: &[&Vec<TraceRow>], j: usize, interval: f64) -> Vec<(f64, f64, f64, f64, f64)> {
    let mut by_t: BTreeMap<i64, Vec<f64>> = BTreeMap::new();
    for tr in traces {
        for r in tr.iter() {
            let k = (r.t / interval).round() as i64;
            if ((r.t / interval) - k as f64).abs() > 1e-6 || !r.errors[j].is_finite() {
                continue;
            }
            by_t.entry(k).or_default().push(r.errors[j]);
        }
    }
    let stride = by_t.len().div_ceil(ENVELOPE_POINTS).max(1);
    by_t.into_iter()
        .enumerate()
        .filter(|(i, _)| i % stride == 0)
        .map(|(_, (k, mut v))| {
            let t = k as f64 * interval;
            let lo = quantile(&mut v, 0.05);
            let hi = quantile(&mut v, 0.95);
            (t, lo, hi, v[0], v[v.len() - 1])
        })
        .collect()
}

fn nominal_caption(d: &RunData, c: &str) -> String {
    match d.rows.iter().find(|r| r.controller == c && r.sample == 0) {
        Some(r) => {
            let o = &r.outcome;
            let mut s = format!("nominal run: <strong>{}</strong>", status_label(o.status));
            if let Some(t) = o.event_time_s {
                let _ = write!(s, " at t = {} s", fmt_sig(t, 4));
            }
            if let Some(cause) = o.diverge_cause {
                let _ = write!(s, " ({})", cause.name());
            }
            let _ = write!(s, ", margin {}", fmt_sig(o.margin(), 3));
            s
        }
        None => "nominal run not in the samples table".into(),
    }
}

fn funnels(d: &RunData, x: &Extras) -> Result<String> {
    let st = &d.study;
    let interval = st.trace_every() as f64 * st.dt_s;
    let mut s = String::new();
    let traced_total: usize = d
        .controllers
        .iter()
        .map(|c| d.traces.keys().filter(|(cc, _)| cc == c).count())
        .max()
        .unwrap_or(0);
    let _ = write!(
        s,
        "<p>Each error against its prescribed funnel ±β(t) = ±((β₀ − β∞) e^(−ωt) + β∞). Solid: the nominal run (sample 0). Shaded: 5–95 % of the traced runs at each time, dashed: their minimum and maximum ({} traced run{} per controller; trace more with <code>[output] trace_samples</code>). A barrier controller stops where it meets the funnel; a trace that ends early is a run that stopped.</p>",
        traced_total,
        if traced_total == 1 { "" } else { "s" }
    );
    let tgrid: Vec<f64> = (0..=300).map(|i| st.horizon_s * i as f64 / 300.0).collect();
    for (ci, c) in d.controllers.iter().enumerate() {
        let traces: Vec<&Vec<TraceRow>> = d
            .traces
            .iter()
            .filter(|((cc, _), _)| cc == c)
            .map(|(_, v)| v)
            .collect();
        let nominal = match &x.nominal[ci] {
            Ok((t, _)) => Some(t),
            Err(_) => None,
        };
        let _ = write!(s, "<div class=\"controller-block\"><h3>{}{}</h3><p class=\"muted\">{} · {} traced run{}</p>", swatch(color(ci)), escape(c), nominal_caption(d, c), traces.len(), if traces.len() == 1 { "" } else { "s" });
        if let Err(e) = &x.nominal[ci] {
            s.push_str(&page::error_box(&format!("the nominal run of {c}"), e));
        }
        let mut figs = Vec::new();
        for (j, (name, sym, unit, beta)) in CHANNELS.iter().enumerate() {
            let f = st.funnels.channels[j];
            let b: Vec<f64> = tgrid.iter().map(|&t| f.eval(t).0).collect();
            let mut p = Plot::new(
                format!("funnel-{}-{name}", svg::slug(c)),
                format!("{c}: {sym} in its funnel"),
                "t [s]",
                format!("{sym} [{unit}]"),
            )
            .x_domain((0.0, st.horizon_s))
            .empty_message("no trace");
            if traces.len() >= 2 {
                let env = envelope(&traces, j, interval);
                let t: Vec<f64> = env.iter().map(|e| e.0).collect();
                p.layers.push(Layer::Band {
                    x: t.clone(),
                    lo: env.iter().map(|e| e.1).collect(),
                    hi: env.iter().map(|e| e.2).collect(),
                    color: color(ci).into(),
                    opacity: 0.28,
                    label: Some("5–95 % of traced runs".into()),
                });
                p.layers.push(Layer::Line {
                    x: t.clone(),
                    y: env.iter().map(|e| e.4).collect(),
                    stroke: Stroke::dashed(color(ci), 1.0),
                    label: Some("min / max".into()),
                    step: false,
                });
                p.layers.push(Layer::Line {
                    x: t,
                    y: env.iter().map(|e| e.3).collect(),
                    stroke: Stroke::dashed(color(ci), 1.0),
                    label: None,
                    step: false,
                });
            }
            if let Some(nom) = nominal {
                let t: Vec<f64> = nom.iter().map(|r| r.t).collect();
                let z: Vec<f64> = nom.iter().map(|r| r.errors[j]).collect();
                let (t, z) = decimate(&t, &z, PLOT_POINTS);
                p.layers.push(Layer::Line {
                    x: t,
                    y: z,
                    stroke: Stroke::solid(color(ci), 1.8),
                    label: Some("nominal".into()),
                    step: false,
                });
            }
            if p.has_data() {
                p.layers.push(Layer::Line {
                    x: tgrid.clone(),
                    y: b.clone(),
                    stroke: Stroke::solid(FUNNEL_COLOR, 1.4),
                    label: Some(format!("±{beta}(t)")),
                    step: false,
                });
                if j == 0 {
                    let top = b.iter().copied().fold(0.0, f64::max);
                    let data_top = nominal
                        .map(|n| {
                            n.iter()
                                .map(|r| r.errors[0])
                                .filter(|v| v.is_finite())
                                .fold(0.0, f64::max)
                        })
                        .unwrap_or(0.0);
                    p.y_domain = Some(svg::nice_domain(
                        0.0,
                        top.max(data_top.min(top * 3.0)) * 1.02,
                        5,
                    ));
                } else {
                    p.layers.push(Layer::Line {
                        x: tgrid.clone(),
                        y: b.iter().map(|v| -v).collect(),
                        stroke: Stroke::solid(FUNNEL_COLOR, 1.4),
                        label: None,
                        step: false,
                    });
                }
            }
            figs.push(figure(&p.render(), ""));
        }
        s.push_str(&grid("three", &figs));
        s.push_str("</div>");
    }
    Ok(s)
}

/// A decimated series of a trace.
fn series(tr: &[TraceRow], f: impl Fn(&TraceRow) -> f64, max: usize) -> (Vec<f64>, Vec<f64>) {
    let t: Vec<f64> = tr.iter().map(|r| r.t).collect();
    let y: Vec<f64> = tr.iter().map(f).collect();
    decimate(&t, &y, max)
}

/// Decimates a path in the plane by index (keeping its ends).
fn path_points(a: Vec<f64>, b: Vec<f64>, max: usize) -> (Vec<f64>, Vec<f64>) {
    let n = a.len().min(b.len());
    if n <= max {
        return (a, b);
    }
    let stride = n.div_ceil(max);
    let idx: Vec<usize> = (0..n)
        .step_by(stride)
        .chain(std::iter::once(n - 1))
        .collect();
    (
        idx.iter().map(|&i| a[i]).collect(),
        idx.iter().map(|&i| b[i]).collect(),
    )
}

/// The reference path over the horizon.
fn reference_path(d: &RunData, points: usize) -> Vec<[f64; 3]> {
    let n = points.max(2);
    (0..=n)
        .map(|i| {
            d.study
                .reference
                .eval(d.study.horizon_s * i as f64 / n as f64)
                .0
        })
        .collect()
}

/// A projection plot (XY: axes 0, 1; XZ: axes 0, 2) of the reference and the given paths.
fn projection_plot(
    name: &str,
    title: &str,
    axes: (usize, usize),
    reference: &[[f64; 3]],
    paths: &[(String, &str, &[TraceRow])],
    max: usize,
) -> Plot {
    let lab = ["x [m]", "y [m]", "z [m]"];
    let mut p = Plot {
        equal_aspect: true,
        ..Plot::new(name, title, lab[axes.0], lab[axes.1])
    }
    .size(420.0, 340.0)
    .empty_message("no trace");
    for (label, col, tr) in paths {
        let (a, b) = path_points(
            tr.iter().map(|r| r.state[state::ETA + axes.0]).collect(),
            tr.iter().map(|r| r.state[state::ETA + axes.1]).collect(),
            max,
        );
        p.layers.push(Layer::Line {
            x: a,
            y: b,
            stroke: Stroke::solid(col, 1.7),
            label: Some(label.clone()),
            step: false,
        });
    }
    if p.has_data() {
        p.layers.insert(
            0,
            Layer::Line {
                x: reference.iter().map(|r| r[axes.0]).collect(),
                y: reference.iter().map(|r| r[axes.1]).collect(),
                stroke: Stroke::dashed(REF_COLOR, 1.4),
                label: Some("reference".into()),
                step: false,
            },
        );
        let starts: Vec<&TraceRow> = paths.iter().filter_map(|(_, _, tr)| tr.first()).collect();
        p.layers.push(Layer::Scatter {
            x: starts
                .iter()
                .map(|r| r.state[state::ETA + axes.0])
                .collect(),
            y: starts
                .iter()
                .map(|r| r.state[state::ETA + axes.1])
                .collect(),
            color: "#111".into(),
            radius: 3.5,
            label: Some("start".into()),
            tips: vec![],
        });
    }
    p
}

/// The 3D view (figure 3 of the paper) as an oblique projection of the bounding box.
fn view_3d(
    name: &str,
    title: &str,
    reference: &[[f64; 3]],
    paths: &[(String, &str, &[TraceRow])],
    max: usize,
) -> Plot {
    let mut p = Plot {
        equal_aspect: true,
        hide_axes: true,
        ..Plot::new(name, title, "", "")
    }
    .size(420.0, 340.0)
    .empty_message("no trace");
    let mut pts: Vec<[f64; 3]> = reference.to_vec();
    for (_, _, tr) in paths {
        pts.extend(
            tr.iter()
                .map(|r| [r.state[0], r.state[1], r.state[2]])
                .filter(|q| q.iter().all(|v| v.is_finite())),
        );
    }
    if paths.iter().all(|(_, _, tr)| tr.is_empty()) {
        return p;
    }
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for q in &pts {
        for k in 0..3 {
            lo[k] = lo[k].min(q[k]);
            hi[k] = hi[k].max(q[k]);
        }
    }
    for k in 0..3 {
        let (a, b) = svg::nice_domain(lo[k], hi[k], 4);
        lo[k] = a;
        hi[k] = b;
    }
    let pr = Projection::fit(lo, hi, -0.6, 0.5, true);
    let proj = |q: [f64; 3]| pr.project(q);
    // The box: bottom and top rectangles and the verticals.
    let corners = |z: f64| {
        [
            [lo[0], lo[1], z],
            [hi[0], lo[1], z],
            [hi[0], hi[1], z],
            [lo[0], hi[1], z],
            [lo[0], lo[1], z],
        ]
    };
    for z in [lo[2], hi[2]] {
        let (a, b): (Vec<f64>, Vec<f64>) = corners(z).iter().map(|q| proj(*q)).unzip();
        p.layers.push(Layer::Line {
            x: a,
            y: b,
            stroke: Stroke::solid("#c8c8c8", 1.0),
            label: None,
            step: false,
        });
    }
    for (x0, y0) in [
        (lo[0], lo[1]),
        (hi[0], lo[1]),
        (hi[0], hi[1]),
        (lo[0], hi[1]),
    ] {
        let (a, b): (Vec<f64>, Vec<f64>) = [[x0, y0, lo[2]], [x0, y0, hi[2]]]
            .iter()
            .map(|q| proj(*q))
            .unzip();
        p.layers.push(Layer::Line {
            x: a,
            y: b,
            stroke: Stroke::solid("#c8c8c8", 1.0),
            label: None,
            step: false,
        });
    }
    let (rx, ry): (Vec<f64>, Vec<f64>) = reference.iter().map(|q| proj(*q)).unzip();
    p.layers.push(Layer::Line {
        x: rx,
        y: ry,
        stroke: Stroke::dashed(REF_COLOR, 1.4),
        label: Some("reference".into()),
        step: false,
    });
    for (label, col, tr) in paths {
        let (a, b): (Vec<f64>, Vec<f64>) = tr
            .iter()
            .map(|r| proj([r.state[0], r.state[1], r.state[2]]))
            .unzip();
        let (a, b) = path_points(a, b, max);
        p.layers.push(Layer::Line {
            x: a,
            y: b,
            stroke: Stroke::solid(col, 1.7),
            label: Some(label.clone()),
            step: false,
        });
    }
    // Axis annotations: under the front x and y edges of the floor, above the left vertical edge.
    let txt = |(a, b): (f64, f64), s: String, anchor: &'static str| Layer::Text {
        x: a,
        y: b,
        text: s,
        anchor,
        color: "#444".into(),
    };
    let mid = |k: usize| 0.5 * (lo[k] + hi[k]);
    let lowest = |cands: [[f64; 3]; 2]| {
        let (p0, p1) = (proj(cands[0]), proj(cands[1]));
        if p0.1 <= p1.1 {
            p0
        } else {
            p1
        }
    };
    let below = |(a, b): (f64, f64)| (a, b - 0.09);
    let (xa, xb) = below(lowest([[mid(0), lo[1], lo[2]], [mid(0), hi[1], lo[2]]]));
    p.layers.push(txt(
        (xa, xb),
        format!("x [m]: {} … {}", fmt_sig(lo[0], 3), fmt_sig(hi[0], 3)),
        "middle",
    ));
    let (ya, yb) = below(lowest([[lo[0], mid(1), lo[2]], [hi[0], mid(1), lo[2]]]));
    p.layers.push(txt(
        (ya, yb),
        format!("y [m]: {} … {}", fmt_sig(lo[1], 3), fmt_sig(hi[1], 3)),
        "middle",
    ));
    let left = [
        [lo[0], lo[1]],
        [hi[0], lo[1]],
        [hi[0], hi[1]],
        [lo[0], hi[1]],
    ]
    .into_iter()
    .map(|[a, b]| proj([a, b, hi[2]]))
    .fold(
        (f64::INFINITY, 0.0),
        |acc, q| if q.0 < acc.0 { q } else { acc },
    );
    p.layers.push(txt(
        (left.0, left.1 + 0.05),
        format!("z [m] (up): {} … {}", fmt_sig(lo[2], 3), fmt_sig(hi[2], 3)),
        "start",
    ));
    p
}

fn trajectories(d: &RunData, x: &Extras) -> Result<String> {
    let mut s = String::new();
    let reference = reference_path(d, 400);
    let noms: Vec<(String, &str, &[TraceRow])> = d
        .controllers
        .iter()
        .enumerate()
        .filter_map(|(i, c)| match &x.nominal[i] {
            Ok((t, _)) => Some((c.clone(), color(i), t.as_slice())),
            Err(_) => None,
        })
        .collect();
    let replayed: Vec<&str> = d
        .controllers
        .iter()
        .enumerate()
        .filter(|(i, _)| matches!(&x.nominal[*i], Ok((_, true))))
        .map(|(_, c)| c.as_str())
        .collect();
    let _ = write!(
        s,
        "<p>The nominal instance (sample 0) under every controller, as in the paper's figures 3–5, 10 and 11. Dashed: the reference over the whole horizon. {}</p>",
        if replayed.is_empty() { "The traces are the saved ones.".to_string() } else { format!("Not traced in the run, replayed on the CPU f64 path: {}.", escape(&replayed.join(", "))) }
    );
    let caps: Vec<String> = d
        .controllers
        .iter()
        .enumerate()
        .map(|(i, c)| {
            format!(
                "{}{}: {}",
                swatch(color(i)),
                escape(c),
                nominal_caption(d, c)
            )
        })
        .collect();
    let _ = write!(s, "<p class=\"muted\">{}</p>", caps.join(" · "));
    for (i, c) in d.controllers.iter().enumerate() {
        if let Err(e) = &x.nominal[i] {
            s.push_str(&page::error_box(&format!("the nominal run of {c}"), e));
        }
    }
    s.push_str("<h3>Trajectories</h3>");
    let figs = vec![
        figure(
            &view_3d(
                "trajectory-3d",
                "Trajectory tracking (3D view)",
                &reference,
                &noms,
                PLOT_POINTS,
            )
            .render(),
            "Oblique view of the bounding box; z is drawn upwards as stored.",
        ),
        figure(
            &projection_plot(
                "trajectory-xy",
                "XY plot",
                (0, 1),
                &reference,
                &noms,
                PLOT_POINTS,
            )
            .render(),
            "Projection on the horizontal plane (equal scales).",
        ),
        figure(
            &projection_plot(
                "trajectory-xz",
                "XZ plot",
                (0, 2),
                &reference,
                &noms,
                PLOT_POINTS,
            )
            .render(),
            "Projection on the vertical x–z plane (equal scales).",
        ),
    ];
    s.push_str(&grid("three", &figs));

    s.push_str("<h3>Control inputs</h3>");
    let time_plots = |prefix: &str,
                      items: &[(String, String, String, usize)],
                      f: &dyn Fn(&TraceRow, usize) -> f64|
     -> Vec<String> {
        items
            .iter()
            .map(|(name, title, ylab, k)| {
                let mut p = Plot::new(
                    format!("{prefix}-{name}"),
                    title.clone(),
                    "t [s]",
                    ylab.clone(),
                )
                .x_domain((0.0, d.study.horizon_s))
                .empty_message("no trace");
                for (label, col, tr) in &noms {
                    let (t, y) = series(tr, |r| f(r, *k), PLOT_POINTS);
                    p.layers.push(Layer::Line {
                        x: t,
                        y,
                        stroke: Stroke::solid(col, 1.5),
                        label: Some(label.clone()),
                        step: false,
                    });
                }
                figure(&p.render(), "")
            })
            .collect()
    };
    let what = ["Surge force", "Pitch moment", "Yaw moment"];
    let inputs: Vec<(String, String, String, usize)> = INPUTS
        .iter()
        .enumerate()
        .map(|(i, (n, sym, u))| {
            (
                n.to_string(),
                format!("{} {sym}", what[i]),
                format!("{sym} [{u}]"),
                i,
            )
        })
        .collect();
    s.push_str(&grid(
        "three",
        &time_plots("inputs", &inputs, &|r, k| r.tau[k]),
    ));
    s.push_str(&page::p("The inputs of the nominal run (figure 10 of the paper); the start is usually the largest demand."));
    s.push_str("<h3>Adaptive parameters</h3>");
    let lambdas: Vec<(String, String, String, usize)> = CHANNELS
        .iter()
        .enumerate()
        .map(|(j, (n, sym, _, _))| {
            (
                format!("lambda_{n}"),
                format!("Adaptive parameter λ̂ ({sym} channel)"),
                "λ̂ [-]".to_string(),
                j,
            )
        })
        .collect();
    s.push_str(&grid(
        "three",
        &time_plots("adaptive", &lambdas, &|r, k| r.state[state::LAMBDA + k]),
    ));
    s.push_str(&page::p("The MLP weight-norm estimates λ̂ (figure 11 of the paper); a controller without the MLP compensation keeps them at zero."));
    Ok(s)
}

fn worst_cases(d: &RunData, x: &Extras) -> Result<String> {
    let st = &d.study;
    let k = st.output.worst_cases;
    let mut s = String::new();
    let _ = write!(
        s,
        "<p>Per controller: the {k} runs with the smallest robustness margin (1 − max |z|/β), then every barrier breach and divergence not among them (up to {}). Each is replayed alone on the CPU f64 reference path from its drawn parameters; the command under it does the same from the command line.</p>",
        super::MAX_FAILURE_CASES
    );
    let quantities = &d.quantities;
    let nominal_of = |q: &str| {
        st.quantities
            .iter()
            .find(|x| x.name == q)
            .map(|x| x.nominal)
    };
    let reference = reference_path(d, 160);
    for (ci, c) in d.controllers.iter().enumerate() {
        let cases: Vec<(usize, &Case)> = x
            .cases
            .iter()
            .enumerate()
            .filter(|(_, k)| &k.controller == c)
            .collect();
        let _ = write!(
            s,
            "<div class=\"controller-block\"><h3>{}{}</h3>",
            swatch(color(ci)),
            escape(c)
        );
        if cases.is_empty() {
            s.push_str(&page::p("No run of this controller in the samples table."));
            s.push_str("</div>");
            continue;
        }
        if x.left_out.get(ci).copied().unwrap_or(0) > 0 {
            let more = x.left_out[ci];
            let what = if more == 1 {
                "breach or divergence is"
            } else {
                "breaches or divergences are"
            };
            let _ = write!(
                s,
                "<div class=\"note\">{more} more {what} not detailed (see samples.parquet).</div>"
            );
        }
        let mut rows = Vec::new();
        for (n, case) in &cases {
            let r = &d.rows[case.row];
            let o = &r.outcome;
            let worst_ch = (0..3)
                .min_by(|&a, &b| o.channels[a].margin().total_cmp(&o.channels[b].margin()))
                .unwrap_or(0);
            let replay = match &x.replays[*n] {
                Ok(rep) => {
                    let same = rep.outcome.status == o.status;
                    format!(
                        "{}{}",
                        status_label(rep.outcome.status),
                        if same { "" } else { " (differs)" }
                    )
                }
                Err(_) => "failed".into(),
            };
            rows.push(vec![
                Cell::Num(format!(
                    "{}{}",
                    case.rank,
                    if case.worst { "" } else { "*" }
                )),
                Cell::Html(format!(
                    "<a href=\"#case-{}-{}\">{}</a>",
                    svg::slug(c),
                    case.sample,
                    case.sample
                )),
                Cell::Html(format!(
                    "<span style=\"color:{}\">■</span> {}",
                    status_color(o.status),
                    status_label(o.status)
                )),
                Cell::Num(fmt_sig(o.margin(), 3)),
                Cell::Text(CHANNELS[worst_ch].1.to_string()),
                Cell::Num(
                    o.event_time_s
                        .map(|t| fmt_sig(t, 4))
                        .unwrap_or_else(|| "–".into()),
                ),
                Cell::Text(
                    o.diverge_cause
                        .map(|c| c.name().to_string())
                        .or_else(|| d.diverge_causes.get(case.row).cloned().flatten())
                        .unwrap_or_else(|| "–".into()),
                ),
                Cell::Text(replay),
            ]);
        }
        s.push_str(&table(
            "",
            &[
                "rank".into(),
                "sample".into(),
                "status".into(),
                "margin".into(),
                "worst channel".into(),
                "event t [s]".into(),
                "cause".into(),
                "replay (CPU f64)".into(),
            ],
            &rows,
        ));
        if cases.iter().any(|(_, c)| !c.worst) {
            s.push_str("<p class=\"muted\">* a breach or divergence outside the worst margins (rank by margin among the controller's runs).</p>");
        }
        for (pos, (n, case)) in cases.iter().enumerate() {
            let r = &d.rows[case.row];
            let o = &r.outcome;
            let id = format!("case-{}-{}", svg::slug(c), case.sample);
            let _ = write!(
                s,
                "<details class=\"case\" id=\"{id}\"{}><summary>Sample {} — {}, margin {}{}</summary>",
                if pos == 0 { " open" } else { "" },
                case.sample,
                status_label(o.status),
                fmt_sig(o.margin(), 3),
                o.event_time_s.map(|t| format!(", stopped at t = {} s", fmt_sig(t, 4))).unwrap_or_default()
            );
            let _ = write!(
                s,
                "<p>Reproduce alone: <code>{}</code></p>",
                escape(&reproduce_command(&d.dir, case.sample, c))
            );
            // Drawn parameters, largest relative deviation first.
            if quantities.is_empty() {
                s.push_str(&page::p("No uncertain quantity: the nominal instance."));
            } else {
                let mut prm: Vec<(String, f64, Option<f64>)> = quantities
                    .iter()
                    .enumerate()
                    .map(|(i, q)| {
                        (
                            q.clone(),
                            r.values.get(i).copied().unwrap_or(f64::NAN),
                            nominal_of(q),
                        )
                    })
                    .collect();
                let dev =
                    |v: f64, nom: Option<f64>| nom.filter(|n| *n != 0.0).map(|n| (v - n) / n.abs());
                prm.sort_by(|a, b| {
                    dev(b.1, b.2)
                        .map(f64::abs)
                        .unwrap_or(-1.0)
                        .total_cmp(&dev(a.1, a.2).map(f64::abs).unwrap_or(-1.0))
                });
                let rows: Vec<Vec<Cell>> = prm
                    .iter()
                    .map(|(q, v, nom)| {
                        vec![
                            Cell::Html(format!("<code>{}</code>", escape(q))),
                            Cell::Num(format!("{} {}", fmt_sig(*v, 5), quantity_unit(q))),
                            Cell::Num(nom.map(|n| fmt_sig(n, 5)).unwrap_or_else(|| "–".into())),
                            Cell::Num(match (dev(*v, *nom), nom) {
                                (Some(x), _) => format!("{:+.1} %", 100.0 * x),
                                (None, Some(n)) => format!(
                                    "{}{} {}",
                                    if v - n >= 0.0 { "+" } else { "" },
                                    fmt_sig(v - n, 3),
                                    quantity_unit(q)
                                ),
                                _ => "–".into(),
                            }),
                        ]
                    })
                    .collect();
                let _ = write!(s, "<h4>Drawn parameters</h4>");
                s.push_str(&table(
                    "",
                    &[
                        "quantity".into(),
                        "drawn".into(),
                        "nominal".into(),
                        "deviation".into(),
                    ],
                    &rows,
                ));
            }
            match &x.replays[*n] {
                Err(e) => s.push_str(&page::error_box(
                    &format!("the replay of sample {} ({c})", case.sample),
                    e,
                )),
                Ok(rep) => {
                    let ro = &rep.outcome;
                    let same = ro.status == o.status
                        && (ro.margin() - o.margin()).abs() <= 1e-6 * (1.0 + o.margin().abs());
                    let backend = d.backend().0;
                    if same {
                        let _ = write!(s, "<p class=\"muted\">Replayed on the CPU f64 path: {}, margin {} — the same as the saved run ({} backend).</p>", status_label(ro.status), fmt_sig(ro.margin(), 4), escape(backend));
                    } else {
                        let _ = write!(
                            s,
                            "<div class=\"note\">The CPU f64 replay ({}, margin {}) differs from the saved run ({}, margin {}, {} backend); the plots show the replay.</div>",
                            status_label(ro.status),
                            fmt_sig(ro.margin(), 4),
                            status_label(o.status),
                            fmt_sig(o.margin(), 4),
                            escape(backend)
                        );
                    }
                    let slug = format!("worst-{}-{}", svg::slug(c), case.sample);
                    let tr = &rep.trace;
                    let t_end = tr
                        .last()
                        .map(|r| r.t)
                        .filter(|t| *t > 0.0)
                        .unwrap_or(st.horizon_s);
                    let span = (
                        0.0,
                        svg::nice_domain(0.0, t_end, 6)
                            .1
                            .min(st.horizon_s.max(t_end)),
                    );
                    let mut pe = Plot::new(
                        format!("{slug}-errors"),
                        format!("Sample {}: errors over funnels", case.sample),
                        "t [s]",
                        "z/β [-]",
                    )
                    .x_domain(span)
                    .empty_message("empty trace");
                    for (j, (_, sym, _, beta)) in CHANNELS.iter().enumerate() {
                        let (t, y) = series(tr, |r| r.errors[j] / r.beta[j], CASE_POINTS);
                        pe.layers.push(Layer::Line {
                            x: t,
                            y,
                            stroke: Stroke::solid(color(j), 1.5),
                            label: Some(format!("{sym}/{beta}")),
                            step: false,
                        });
                    }
                    pe.layers.push(Layer::HLine {
                        y: 1.0,
                        stroke: Stroke::dashed(FUNNEL_COLOR, 1.2),
                        label: Some("funnel ±1".into()),
                    });
                    pe.layers.push(Layer::HLine {
                        y: -1.0,
                        stroke: Stroke::dashed(FUNNEL_COLOR, 1.2),
                        label: None,
                    });
                    let mut pi = Plot::new(
                        format!("{slug}-inputs"),
                        format!("Sample {}: inputs", case.sample),
                        "t [s]",
                        "τ_u [N]; τ_q, τ_r [N m]",
                    )
                    .x_domain(span)
                    .empty_message("empty trace");
                    for (i, (_, sym, _)) in INPUTS.iter().enumerate() {
                        let (t, y) = series(tr, |r| r.tau[i], CASE_POINTS);
                        pi.layers.push(Layer::Line {
                            x: t,
                            y,
                            stroke: Stroke::solid(color(i + 3), 1.4),
                            label: Some(sym.to_string()),
                            step: false,
                        });
                    }
                    let paths = [(format!("sample {}", case.sample), color(ci), tr.as_slice())];
                    let pxy = projection_plot(
                        &format!("{slug}-xy"),
                        &format!("Sample {}: XY path", case.sample),
                        (0, 1),
                        &reference,
                        &paths,
                        CASE_POINTS,
                    );
                    s.push_str(&grid(
                        "three",
                        &[
                            figure(
                                &pe.render(),
                                "Each error over its funnel: past ±1, outside.",
                            ),
                            figure(&pi.render(), ""),
                            figure(&pxy.render(), ""),
                        ],
                    ));
                }
            }
            s.push_str("</details>");
        }
        s.push_str("</div>");
    }
    Ok(s)
}

/// Sensitivity rows of one controller: (quantity, metric, spearman, n).
fn sens_rows(d: &RunData, c: &str) -> Vec<(String, String, Option<f64>, f64)> {
    let df = &d.sensitivity;
    let ctrl = super::data::col_str(df, columns::CONTROLLER);
    let q = super::data::col_str(df, "quantity");
    let m = super::data::col_str(df, "metric");
    let r = col_f64(df, "spearman");
    let n = col_f64(df, "n");
    (0..df.height())
        .filter(|&i| ctrl[i].as_deref() == Some(c))
        .filter_map(|i| {
            Some((
                q[i].clone()?,
                m[i].clone()?,
                r[i].filter(|v| v.is_finite()),
                n[i].unwrap_or(0.0),
            ))
        })
        .collect()
}

fn heat_color(r: f64) -> String {
    // Red for positive, blue for negative, white at 0.
    let a = r.abs().clamp(0.0, 1.0);
    let (cr, cg, cb) = if r >= 0.0 {
        (214.0, 39.0, 40.0)
    } else {
        (31.0, 119.0, 180.0)
    };
    let mix = |c: f64| (255.0 + (c - 255.0) * a * 0.75).round() as u8;
    format!("#{:02x}{:02x}{:02x}", mix(cr), mix(cg), mix(cb))
}

fn sensitivity(d: &RunData) -> Result<String> {
    let mut s = String::new();
    let n = d.study.samples.max(1) as f64;
    let _ = write!(
        s,
        "<p>Spearman rank correlation ρ<sub>s</sub> between each uncertain quantity and each metric, per controller, over the runs where the metric is defined (a run that never settled has no settling time). |ρ<sub>s</sub>| near 1: the metric moves monotonically with the quantity; with {} runs, |ρ<sub>s</sub>| below about {} is indistinguishable from noise (2/√n).</p>",
        d.study.samples,
        fmt_sig(2.0 / n.sqrt(), 2)
    );
    let key = columns::MARGIN;
    for (ci, c) in d.controllers.iter().enumerate() {
        let rows = sens_rows(d, c);
        let _ = write!(
            s,
            "<div class=\"controller-block\"><h3>{}{}</h3>",
            swatch(color(ci)),
            escape(c)
        );
        // Ranked bars for the margin.
        let mut m: Vec<(String, f64)> = rows
            .iter()
            .filter(|r| r.1 == key)
            .filter_map(|r| r.2.map(|v| (r.0.clone(), v)))
            .collect();
        m.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
        m.truncate(12);
        let mut b = BarChart::new(
            format!("sensitivity-bars-{}", svg::slug(c)),
            format!("{c}: what drives the margin"),
            "Spearman ρs with the robustness margin [-]",
        );
        b.categories = m.iter().map(|x| x.0.clone()).collect();
        b.domain = Some((-1.0, 1.0));
        b.show_values = true;
        b.legend = false;
        b.width = 520.0;
        b.series = vec![BarSeries {
            label: "ρs".into(),
            color: "#0072B2".into(),
            values: m.iter().map(|x| x.1).collect(),
            intervals: None,
            bar_colors: Some(
                m.iter()
                    .map(|x| {
                        if x.1 >= 0.0 {
                            "#D55E00".to_string()
                        } else {
                            "#0072B2".to_string()
                        }
                    })
                    .collect(),
            ),
        }];
        b.empty_message = if d.quantities.is_empty() {
            "no uncertain quantity in this study".into()
        } else {
            "no defined correlation (too few runs or a constant metric)".into()
        };
        let bars = figure(&b.render(), "Ranked by |ρs| (up to 12 quantities). Orange: a larger value raises the margin; blue: it lowers it.");

        // Scatter of the strongest pair.
        let best = rows.iter().filter(|r| r.2.is_some()).max_by(|a, b| {
            a.2.unwrap_or(0.0)
                .abs()
                .total_cmp(&b.2.unwrap_or(0.0).abs())
        });
        let scatter = match best {
            Some((q, metric, Some(rho), npairs)) => {
                let idx = rows_of(d, c);
                let qv = col_f64(&d.samples, &columns::quantity(q));
                let mv = col_f64(&d.samples, metric);
                let mut p = Plot::new(
                    format!("sensitivity-scatter-{}", svg::slug(c)),
                    format!("{c}: strongest effect (ρs = {})", fmt_sig(*rho, 2)),
                    with_unit(q, quantity_unit(q)),
                    metric_label(metric),
                )
                .size(520.0, 340.0);
                let all_runs = idx.len();
                let stride = all_runs.div_ceil(MAX_SCATTER).max(1);
                let idx: Vec<usize> = idx.into_iter().step_by(stride).collect();
                for ok in [true, false] {
                    let pick: Vec<usize> = idx
                        .iter()
                        .copied()
                        .filter(|&i| (d.rows[i].outcome.status == Status::Ok) == ok)
                        .filter(|&i| qv[i].is_some() && mv[i].is_some())
                        .collect();
                    p.layers.push(Layer::Scatter {
                        x: pick.iter().map(|&i| qv[i].unwrap_or(f64::NAN)).collect(),
                        y: pick.iter().map(|&i| mv[i].unwrap_or(f64::NAN)).collect(),
                        color: if ok {
                            "#009E73".into()
                        } else {
                            "#D55E00".into()
                        },
                        radius: 2.6,
                        label: Some(if ok {
                            "ok".into()
                        } else {
                            "left the funnel".into()
                        }),
                        tips: pick
                            .iter()
                            .map(|&i| format!("sample {}", d.rows[i].sample))
                            .collect(),
                    });
                }
                figure(
                    &p.render(),
                    &format!(
                        "The pair with the largest |ρs| over all metrics: {} against {} ({} pairs{}).",
                        escape(q),
                        escape(&metric_label(metric)),
                        fmt_sig(*npairs, 6),
                        if stride > 1 { format!("; every {stride}th of {all_runs} runs drawn") } else { String::new() }
                    ),
                )
            }
            _ => figure(
                &Plot::new(
                    format!("sensitivity-scatter-{}", svg::slug(c)),
                    format!("{c}: strongest effect"),
                    "quantity",
                    "metric",
                )
                .empty_message("no defined correlation")
                .render(),
                "",
            ),
        };
        s.push_str(&grid("two", &[bars, scatter]));

        // The full table.
        if !rows.is_empty() {
            let mut qs: Vec<String> = Vec::new();
            for r in &rows {
                if !qs.contains(&r.0) {
                    qs.push(r.0.clone());
                }
            }
            let strength = |q: &str| {
                rows.iter()
                    .filter(|r| r.0 == q)
                    .filter_map(|r| r.2)
                    .map(f64::abs)
                    .fold(0.0, f64::max)
            };
            qs.sort_by(|a, b| strength(b).total_cmp(&strength(a)));
            let metrics: Vec<&str> = SENSITIVITY_METRICS
                .iter()
                .copied()
                .filter(|m| rows.iter().any(|r| r.1 == *m))
                .collect();
            let mut headers = vec!["quantity".to_string()];
            headers.extend(metrics.iter().map(|m| m.to_string()));
            let body: Vec<Vec<Cell>> = qs
                .iter()
                .map(|q| {
                    let mut r = vec![Cell::Html(format!("<code>{}</code>", escape(q)))];
                    for m in &metrics {
                        match rows
                            .iter()
                            .find(|x| &x.0 == q && x.1 == *m)
                            .and_then(|x| x.2)
                        {
                            Some(v) => r.push(Cell::Shaded(format!("{v:+.2}"), heat_color(v))),
                            None => r.push(Cell::Num("–".into())),
                        }
                    }
                    r
                })
                .collect();
            let _ = write!(s, "<details><summary>All rank correlations of {} ({} quantities × {} metrics)</summary>", escape(c), qs.len(), metrics.len());
            s.push_str(&table("numeric heat", &headers, &body));
            s.push_str("</details>");
        }
        s.push_str("</div>");
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_and_labels() {
        assert_eq!(quantity_unit("vehicle.m11"), "kg");
        assert_eq!(quantity_unit("initial.psi"), "rad");
        assert_eq!(quantity_unit("disturbance.q.sines.1.amp"), "rad/s²");
        assert_eq!(quantity_unit("disturbance.u.gm_tau_s"), "s");
        assert_eq!(quantity_unit("nope"), "");
        assert_eq!(metric_label("settle_rho_s"), "settling time of ρ_e [s]");
        assert_eq!(metric_label("peak_tau_q"), "peak |τ_q| [N m]");
        assert!(metric_label("margin").contains("margin"));
        for m in SENSITIVITY_METRICS {
            assert!(metric_label(m).contains('['), "{m}");
        }
        assert_eq!(heat_color(0.0), "#ffffff");
        assert_ne!(heat_color(1.0), heat_color(-1.0));
    }

    #[test]
    fn envelope_quantiles() {
        let mk = |off: f64| -> Vec<TraceRow> {
            (0..3)
                .map(|k| TraceRow {
                    t: k as f64 * 0.1,
                    state: [0.0; state::N],
                    tau: [0.0; 3],
                    errors: [off + k as f64, 0.0, 0.0],
                    beta: [1.0; 3],
                    reference: [0.0; 3],
                    disturbance: [0.0; 5],
                })
                .collect()
        };
        let a = mk(0.0);
        let b = mk(10.0);
        let env = envelope(&[&a, &b], 0, 0.1);
        assert_eq!(env.len(), 3);
        assert_eq!(env[1].0, 0.1);
        assert_eq!((env[1].3, env[1].4), (1.0, 11.0));
        assert!((env[1].1 - 1.5).abs() < 1e-12 && (env[1].2 - 10.5).abs() < 1e-12);
    }
}
