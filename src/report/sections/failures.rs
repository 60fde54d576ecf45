//! "Why runs fail": the one-sentence answer per controller (its most frequent cause, how many
//! runs and when, from the failures table), the table of causes, the ECDF of the time to failure
//! over all runs, a histogram of failure times stacked by cause, and the quantities that shift
//! most between the failing and the passing runs of each cause (Cliff's delta,
//! [`crate::stats::failures`]).

use super::super::data::{col_f64, col_str, RunData};
use super::super::page::{figure, grid, swatch, table, Cell};
use super::super::svg::{self, color, escape, fmt_sig, Layer, Plot};
use super::common::{opt, pct, rows_of};
use crate::stats::columns;
use crate::stats::failures::{self, cause_of, Cause, CauseRow, TIME_QUANTILES};
use anyhow::Result;
use std::fmt::Write;

/// Histogram bins over the horizon.
const BINS: usize = 40;
/// Quantities listed per cause.
const TOP_QUANTITIES: usize = 5;
/// Causes with a shift table per controller.
const TOP_CAUSES: usize = 3;

/// Colours of the causes in the stacked histogram (by position in the controller's table).
const CAUSE_COLORS: [&str; 6] = [
    "#D55E00", "#0072B2", "#CC79A7", "#E69F00", "#56B4E9", "#7f7f7f",
];

/// The headline sentences, one per controller in study order (the first is the section's first
/// line).
pub fn headlines(d: &RunData) -> Result<Vec<String>> {
    let rows = failures::cause_rows_from_frame(&d.failures)?;
    Ok(d.controllers
        .iter()
        .map(|c| failures::headline(&rows, c))
        .collect())
}

/// The section body.
pub fn body(d: &RunData) -> Result<String> {
    let rows = failures::cause_rows_from_frame(&d.failures)?;
    let heads = headlines(d)?;
    let mut s = String::new();
    if let Some(first) = heads.first() {
        let _ = write!(
            s,
            "<p class=\"headline\"><strong>{}</strong></p>",
            escape(first)
        );
    }
    if heads.len() > 1 {
        s.push_str("<ul>");
        for h in &heads[1..] {
            let _ = write!(s, "<li>{}</li>", escape(h));
        }
        s.push_str("</ul>");
    }
    s.push_str("<p>Each run that left its funnel has one cause, how it ended: a divergence limit (<code>diverged_*</code>), a barrier breach in the channel that left its funnel first (<code>barrier_*</code>), a run that reached the horizon outside a funnel (<code>funnel_*</code>, the channel left first) or a start outside a funnel. Its time is the event time of a run that stopped, else the first violation. <code>failures.parquet</code> and <code>failure_shifts.parquet</code> in the run directory hold these tables.</p>");
    s.push_str(&cause_table(d, &rows));
    s.push_str(&grid("two", &[ecdf_plot(d)]));
    for (ci, c) in d.controllers.iter().enumerate() {
        let mine: Vec<&CauseRow> = rows
            .iter()
            .filter(|r| &r.controller == c && r.cause_kind.is_some())
            .collect();
        if mine.is_empty() {
            continue;
        }
        let _ = write!(
            s,
            "<div class=\"controller-block\"><h3>{}{}</h3>",
            swatch(color(ci)),
            escape(c)
        );
        s.push_str(&grid(
            "two",
            &[histogram(d, c, &mine), shift_table(d, c, &mine)],
        ));
        s.push_str("</div>");
    }
    Ok(s)
}

/// Failure times of controller `c` by cause.
fn times_of(d: &RunData, c: &str) -> (Vec<(Cause, f64)>, usize) {
    let idx = rows_of(d, c);
    let n = idx.len();
    (
        idx.into_iter()
            .filter_map(|i| cause_of(&d.rows[i].outcome))
            .collect(),
        n,
    )
}

/// P(failed by t) per controller over all its runs (it ends at the share of failed runs).
fn ecdf_plot(d: &RunData) -> String {
    let horizon = d.study.horizon_s;
    let mut p = Plot::new(
        "failures-ecdf",
        "Time to failure",
        "t [s]",
        "share of runs failed by t [-]",
    )
    .size(520.0, 320.0)
    .x_domain((0.0, horizon))
    .y_domain((0.0, 1.0))
    .empty_message("no run failed");
    for (ci, c) in d.controllers.iter().enumerate() {
        let (times, n) = times_of(d, c);
        if times.is_empty() || n == 0 {
            continue;
        }
        let mut t: Vec<f64> = times.iter().map(|x| x.1).collect();
        t.sort_by(f64::total_cmp);
        let mut xs = vec![0.0];
        let mut ys = vec![0.0];
        for (k, v) in t.iter().enumerate() {
            xs.push(*v);
            ys.push((k + 1) as f64 / n as f64);
        }
        xs.push(horizon);
        ys.push(t.len() as f64 / n as f64);
        p.layers.push(Layer::Line {
            x: xs,
            y: ys,
            stroke: svg::Stroke::solid(color(ci), 1.8),
            label: Some(c.clone()),
            step: true,
        });
    }
    figure(
        &p.render(),
        "Empirical distribution of the failure time over all runs of each controller: the curve ends at the share of runs that failed.",
    )
}

/// Every cause of every controller.
fn cause_table(d: &RunData, rows: &[CauseRow]) -> String {
    let mut headers: Vec<String> = [
        "controller",
        "cause",
        "runs",
        "share of runs",
        "share of failures",
        "measured / true",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    headers.extend(["t p05 [s]", "t p50 [s]", "t p95 [s]"].map(String::from));
    let body: Vec<Vec<Cell>> = rows
        .iter()
        .filter(|r| d.controllers.contains(&r.controller))
        .map(|r| {
            vec![
                Cell::Text(r.controller.clone()),
                Cell::Html(format!("<code>{}</code>", escape(&r.cause))),
                Cell::Num(format!("{} / {}", r.n, r.runs)),
                Cell::Num(pct(Some(r.share_of_runs))),
                Cell::Num(pct(r.share_of_failures)),
                Cell::Num(if r.cause_kind.is_some() {
                    format!("{} / {}", r.n_measured, r.n_true)
                } else {
                    "–".into()
                }),
                Cell::Num(opt(r.time_q_s[0], 4)),
                Cell::Num(opt(r.time_q_s[2], 4)),
                Cell::Num(opt(r.time_q_s[4], 4)),
            ]
        })
        .collect();
    debug_assert_eq!(TIME_QUANTILES[0].1, 0.05);
    format!(
        "<figure>{}<figcaption>Runs by cause (measured / true: where the funnel breach was seen at sea, by the barrier on the measured errors or only in the true errors). Times: 5th, 50th, 95th percentile.</figcaption></figure>",
        table("numeric", &headers, &body)
    )
}

/// Failure times of one controller, stacked by cause.
fn histogram(d: &RunData, c: &str, causes: &[&CauseRow]) -> String {
    let horizon = d.study.horizon_s.max(1e-9);
    let (times, _) = times_of(d, c);
    let edges: Vec<f64> = (0..=BINS)
        .map(|k| horizon * k as f64 / BINS as f64)
        .collect();
    let bin = |t: f64| ((t / horizon * BINS as f64).floor().max(0.0) as usize).min(BINS - 1);
    let kinds: Vec<Cause> = causes.iter().filter_map(|r| r.cause_kind).collect();
    let shown = kinds.len().min(CAUSE_COLORS.len());
    // counts[k][b]: runs of cause k (the last shown cause gathers the rest) in bin b.
    let mut counts = vec![vec![0.0; BINS]; shown.max(1)];
    for (k, t) in &times {
        let pos = kinds
            .iter()
            .position(|x| x == k)
            .unwrap_or(0)
            .min(shown.saturating_sub(1));
        counts[pos][bin(*t)] += 1.0;
    }
    let mut p = Plot::new(
        format!("failures-hist-{}", svg::slug(c)),
        format!("{c}: when runs fail"),
        "failure time t [s]",
        "runs [-]",
    )
    .size(520.0, 320.0)
    .x_domain((0.0, horizon));
    // Stacked: draw the cumulative counts from the top down.
    for k in 0..shown {
        let cum: Vec<f64> = (0..BINS)
            .map(|b| counts[k..].iter().map(|c| c[b]).sum())
            .collect();
        let label = if k + 1 == shown && kinds.len() > shown {
            "other causes".to_string()
        } else {
            kinds[k].name()
        };
        p.layers.push(Layer::Histogram {
            edges: edges.clone(),
            counts: cum,
            color: CAUSE_COLORS[k].into(),
            label: Some(label),
        });
    }
    figure(
        &p.render(),
        &format!(
            "Failure times of {} ({} runs), in {BINS} bins over the horizon, stacked by cause.",
            escape(c),
            times.len()
        ),
    )
}

/// The quantities that shift most for the controller's top causes.
fn shift_table(d: &RunData, c: &str, causes: &[&CauseRow]) -> String {
    let df = &d.failure_shifts;
    let ctrl = col_str(df, columns::CONTROLLER);
    let cause = col_str(df, "cause");
    let q = col_str(df, "quantity");
    let mf = col_f64(df, "median_fail");
    let mp = col_f64(df, "median_pass");
    let delta = col_f64(df, "cliffs_delta");
    let rank = col_f64(df, "rank");
    let headers: Vec<String> = [
        "cause",
        "quantity",
        "Cliff's δ",
        "median failing",
        "median passing",
    ]
    .map(String::from)
    .to_vec();
    let mut body = Vec::new();
    for r in causes.iter().take(TOP_CAUSES) {
        for i in 0..df.height() {
            if ctrl[i].as_deref() != Some(c)
                || cause[i].as_deref() != Some(r.cause.as_str())
                || rank[i].unwrap_or(f64::INFINITY) > TOP_QUANTITIES as f64
                || delta[i].is_none()
            {
                continue;
            }
            body.push(vec![
                Cell::Html(format!("<code>{}</code>", escape(&r.cause))),
                Cell::Html(format!(
                    "<code>{}</code>",
                    escape(q[i].as_deref().unwrap_or(""))
                )),
                Cell::Num(format!("{:+.2}", delta[i].unwrap_or(f64::NAN))),
                Cell::Num(opt(mf[i], 4)),
                Cell::Num(opt(mp[i], 4)),
            ]);
        }
    }
    if body.is_empty() {
        return format!(
            "<p>{}</p>",
            if d.quantities.is_empty() {
                "No uncertain quantity in this study: nothing can shift."
            } else {
                "No passing run to compare the failing runs with (or no failing run)."
            }
        );
    }
    format!(
        "<figure>{}<figcaption>Per cause (up to {TOP_CAUSES}), the {TOP_QUANTITIES} quantities whose values differ most between its failing runs and the passing runs, by Cliff's δ = P(failing value &gt; passing value) − P(&lt;): +1 every failing run has the larger value, 0 no difference in rank (with few runs, |δ| below about {} is noise).</figcaption></figure>",
        table("numeric", &headers, &body),
        fmt_sig(2.0 / (d.study.samples.max(1) as f64).sqrt(), 2)
    )
}
