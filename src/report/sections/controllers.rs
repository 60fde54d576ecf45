//! "Controllers side by side": one table of the summary statistics (one column per controller),
//! then the status of the runs, the failure probabilities with their intervals, and per channel
//! and input the distributions of settling times, peak normalised errors and peak inputs.

use super::super::data::{summary_value, RunData};
use super::super::page::{self, figure, grid, table, Cell};
use super::super::svg::{
    self, color, decimate, ecdf, fmt_sig, histogram, BarChart, BarSeries, Layer, Plot, Stroke,
};
use super::common::{
    opt, pct, rows_of, status_color, status_label, ERROR_CHANNELS, FUNNEL_COLOR, INPUTS,
    PLOT_POINTS,
};
use crate::sim::Status;
use crate::stats::summary::{col, Failure, Stat};
use anyhow::Result;

/// The section body.
pub fn body(d: &RunData) -> Result<String> {
    let mut s = comparison_table(d);
    s.push_str(&page::p("Intervals are exact (Clopper–Pearson) at the study's confidence. Settling statistics are over the runs that settled; the count settled is in brackets. The margin is 1 − max |z|/β over the run and the three channels: below 0, the run left a funnel."));
    let mut figs = vec![status_breakdown(d), failure_probabilities(d)];
    figs.extend((0..3).map(|j| settling_ecdf(d, j)));
    figs.extend((0..3).map(|j| peak_ratio_histogram(d, j)));
    figs.extend((0..3).map(|i| peak_input_ecdf(d, i)));
    s.push_str(&grid("three", &figs));
    s.push_str(&law_files(d));
    Ok(s)
}

/// Each law-file controller's parameter values and source text (the text that ran, from the
/// run's study.resolved.toml); empty when the study has none.
fn law_files(d: &RunData) -> String {
    let mut s = String::new();
    for nc in &d.study.controllers {
        let crate::control::Law::File(l) = &nc.controller.law else {
            continue;
        };
        let esc = super::super::svg::escape;
        s.push_str(&format!(
            "<h3>Law file of {}: {}</h3>",
            esc(&nc.name),
            esc(&l.compiled.file)
        ));
        // A parameter drawn per sample: the distribution of its quantity in [uncertainty].
        let drawn = |k: usize| {
            let slot = l.drawn[k];
            d.study
                .quantities
                .iter()
                .find(|q| q.law.is_some_and(|w| w.slot == slot))
                .filter(|_| slot != crate::law::NO_DRAW)
        };
        let rows: Vec<Vec<Cell>> = l
            .law()
            .params
            .iter()
            .zip(l.params.iter().copied())
            .enumerate()
            .map(|(k, (p, v))| {
                vec![
                    Cell::Text(p.name.clone()),
                    Cell::Num(fmt_sig(v, 6)),
                    Cell::Text(match drawn(k) {
                        Some(q) => format!("drawn per sample: {} ({})", q.dist.kind_name(), q.name),
                        None => "fixed".to_string(),
                    }),
                    Cell::Num(fmt_sig(p.default, 6)),
                    Cell::Text(format!("[{}, {}]", p.lo, p.hi)),
                ]
            })
            .collect();
        if !rows.is_empty() {
            let h = [
                "parameter",
                "value (nominal)",
                "per sample",
                "default",
                "range",
            ]
            .map(String::from);
            s.push_str(&table("law-params", &h, &rows));
        }
        s.push_str(&format!(
            "<details><summary>source ({} lines, SHA-256 {})</summary><pre>{}</pre></details>",
            l.compiled.source.lines().count(),
            &l.compiled.sha256,
            esc(&l.compiled.source)
        ));
    }
    s
}

/// A value of the summary table.
fn sv(d: &RunData, c: &str, k: &str) -> Option<f64> {
    summary_value(&d.summary, c, k)
}

/// The side-by-side table: one row per statistic, one column per controller.
fn comparison_table(d: &RunData) -> String {
    let mut headers = vec![String::new()];
    headers.extend(d.controllers.iter().cloned());
    let mut rows: Vec<Vec<Cell>> = Vec::new();
    let mut add = |label: &str, f: &dyn Fn(&str) -> String| {
        let mut r = vec![Cell::Text(label.to_string())];
        r.extend(d.controllers.iter().map(|c| Cell::Num(f(c))));
        rows.push(r);
    };
    let sv = |c: &str, k: &str| sv(d, c, k);
    add("runs", &|c| opt(sv(c, col::N), 8));
    for st in Status::ALL {
        add(status_label(st), &|c| {
            let n = sv(c, &col::count(st));
            let tot = sv(c, col::N).unwrap_or(0.0);
            match n {
                Some(k) if tot > 0.0 => format!("{} ({})", fmt_sig(k, 8), pct(Some(k / tot))),
                _ => opt(n, 8),
            }
        });
    }
    let prob = |c: &str, f: Failure| {
        format!(
            "{} [{}, {}]",
            pct(sv(c, col::p(f))),
            pct(sv(c, &col::p_lo(f))),
            pct(sv(c, &col::p_hi(f)))
        )
    };
    add("P(leave funnel) [CI]", &|c| prob(c, Failure::LeaveFunnel));
    add("P(breach or diverge) [CI]", &|c| {
        prob(c, Failure::BreachOrDiverge)
    });
    for (j, (_, sym, _, _)) in ERROR_CHANNELS.iter().enumerate() {
        let label = format!("settling {sym} p50 / p95 [s] (settled)");
        add(&label, &|c| {
            format!(
                "{} / {} ({} of {})",
                opt(sv(c, &col::settle(j, Stat::P50)), 3),
                opt(sv(c, &col::settle(j, Stat::P95)), 3),
                opt(sv(c, &col::settle(j, Stat::N)), 8),
                opt(sv(c, col::N), 8)
            )
        });
    }
    for (j, (_, sym, _, beta)) in ERROR_CHANNELS.iter().enumerate() {
        let label = format!("peak |{sym}|/{beta} p95 / max");
        add(&label, &|c| {
            format!(
                "{} / {}",
                opt(sv(c, &col::peak_ratio(j, Stat::P95)), 3),
                opt(sv(c, &col::peak_ratio(j, Stat::Max)), 3)
            )
        });
    }
    add("smallest margin", &|c| opt(sv(c, col::MARGIN_MIN), 3));
    for (i, (_, sym, unit)) in INPUTS.iter().enumerate() {
        let label = format!("peak |{sym}| p95 [{unit}]");
        add(&label, &|c| opt(sv(c, &col::peak(i, Stat::P95)), 4));
    }
    table("numeric", &headers, &rows)
}

/// Stacked counts of how each controller's runs ended.
fn status_breakdown(d: &RunData) -> String {
    let count = |c: &str, st: Status| sv(d, c, &col::count(st));
    let present: Vec<Status> = Status::ALL
        .into_iter()
        .filter(|&st| {
            d.controllers
                .iter()
                .any(|c| count(c, st).unwrap_or(0.0) > 0.0)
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
                .map(|c| count(c, st).unwrap_or(f64::NAN))
                .collect(),
            intervals: None,
            bar_colors: None,
        })
        .collect();
    b.empty_message = "no runs".into();
    figure(
        &b.render(),
        "How each controller's runs ended (stacked counts).",
    )
}

/// P(leave funnel) and P(breach or diverge) per controller with their intervals.
fn failure_probabilities(d: &RunData) -> String {
    let mut b = BarChart::new(
        "p-leave-funnel",
        "Failure probabilities with intervals",
        "probability [-]",
    );
    b.categories = d.controllers.clone();
    b.show_values = true;
    let top = d
        .controllers
        .iter()
        .flat_map(|c| {
            [
                sv(d, c, &col::p_hi(Failure::LeaveFunnel)),
                sv(d, c, &col::p_hi(Failure::BreachOrDiverge)),
            ]
        })
        .flatten()
        .fold(0.0, f64::max);
    b.domain = Some((
        0.0,
        svg::nice_domain(0.0, (top * 1.15).clamp(0.01, 1.0), 5)
            .1
            .clamp(0.01, 1.0),
    ));
    for (f, label, color) in [
        (Failure::LeaveFunnel, "P(leave funnel)", "#0072B2"),
        (Failure::BreachOrDiverge, "P(breach or diverge)", "#D55E00"),
    ] {
        let value = |c: &String, k: &str| sv(d, c, k).unwrap_or(f64::NAN);
        b.series.push(BarSeries {
            label: label.into(),
            color: color.into(),
            values: d.controllers.iter().map(|c| value(c, col::p(f))).collect(),
            intervals: Some(
                d.controllers
                    .iter()
                    .map(|c| (value(c, &col::p_lo(f)), value(c, &col::p_hi(f))))
                    .collect(),
            ),
            bar_colors: None,
        });
    }
    figure(
        &b.render(),
        &format!(
            "Estimated probabilities; whiskers: the {} % Clopper–Pearson interval.",
            fmt_sig(d.study.requirements.confidence * 100.0, 3)
        ),
    )
}

/// The settling times of channel `j` of controller `c` (runs that settled) and its run count.
fn settling_times(d: &RunData, c: &str, j: usize) -> (Vec<f64>, usize) {
    let idx = rows_of(d, c);
    (
        idx.iter()
            .filter_map(|&i| d.rows[i].outcome.channels[j].settling_time_s)
            .collect(),
        idx.len(),
    )
}

/// The empirical CDF of the settling time of channel `j`, per controller, with the requirement.
fn settling_ecdf(d: &RunData, j: usize) -> String {
    let (name, sym, _, _) = ERROR_CHANNELS[j];
    let all: Vec<f64> = d
        .controllers
        .iter()
        .flat_map(|c| settling_times(d, c, j).0)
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
        let (v, n) = settling_times(d, c, j);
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
    figure(&p.render(), &format!("Empirical CDF of the settling time of {sym} (into its settling band, to the horizon); a curve ending below 1 means some runs never settled."))
}

/// Histograms of the peak normalised error of channel `j`, per controller.
fn peak_ratio_histogram(d: &RunData, j: usize) -> String {
    let (name, sym, _, beta) = ERROR_CHANNELS[j];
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
    figure(
        &p.render(),
        &format!("Largest |{sym}|/{beta} over each run: past 1, the run left the funnel.{cap}"),
    )
}

/// The empirical CDF of the peak of input `i`, per controller (log scale over a wide range).
fn peak_input_ecdf(d: &RunData, i: usize) -> String {
    let (name, sym, unit) = INPUTS[i];
    let ext = svg::finite_extent(d.rows.iter().map(|r| r.outcome.inputs[i].peak_abs));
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
    figure(
        &p.render(),
        &format!("Empirical CDF of the largest |{sym}| each run asked for."),
    )
}
