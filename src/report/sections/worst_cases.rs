//! "Worst cases": per controller, the runs with the smallest robustness margin and the breaches
//! and divergences beyond them: a table, then per case the command that replays it, its drawn
//! parameters and the plots of its CPU f64 replay (errors over funnels, inputs, XY path).

use super::super::data::RunData;
use super::super::page::{self, figure, grid, swatch, table, Cell};
use super::super::svg::{self, color, escape, fmt_sig, Layer, Plot, Stroke};
use super::super::{reproduce_command, Case, Replay, MAX_FAILURE_CASES};
use super::common::{
    quantity_unit, status_color, status_label, CASE_POINTS, ERROR_CHANNELS, FUNNEL_COLOR, INPUTS,
};
use super::trajectories::{projection_plot, reference_path, series};
use super::Extras;
use crate::sim::Outcome;
use anyhow::Result;
use std::fmt::Write;

/// The section body.
pub fn body(d: &RunData, x: &Extras) -> Result<String> {
    let mut s = format!(
        "<p>Per controller: the {} runs with the smallest robustness margin (1 − max |z|/β), then every barrier breach and divergence not among them (up to {MAX_FAILURE_CASES}). Each is replayed alone on the CPU f64 reference path from its drawn parameters; the command under it does the same from the command line.</p>",
        d.study.output.worst_cases
    );
    let reference = reference_path(d, 160);
    for (ci, c) in d.controllers.iter().enumerate() {
        s.push_str(&controller_block(d, x, ci, c, &reference));
    }
    Ok(s)
}

/// One controller: its cases in a table, then each case in detail.
fn controller_block(d: &RunData, x: &Extras, ci: usize, c: &str, reference: &[[f64; 3]]) -> String {
    let cases: Vec<(usize, &Case)> = x
        .cases
        .iter()
        .enumerate()
        .filter(|(_, k)| k.controller == c)
        .collect();
    let mut s = format!(
        "<div class=\"controller-block\"><h3>{}{}</h3>",
        swatch(color(ci)),
        escape(c)
    );
    if cases.is_empty() {
        s.push_str(&page::p("No run of this controller in the samples table."));
        s.push_str("</div>");
        return s;
    }
    let more = x.left_out.get(ci).copied().unwrap_or(0);
    if more > 0 {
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
    s.push_str(&cases_table(d, x, c, &cases));
    if cases.iter().any(|(_, c)| !c.worst) {
        s.push_str("<p class=\"muted\">* a breach or divergence outside the worst margins (rank by margin among the controller's runs).</p>");
    }
    for (pos, (n, case)) in cases.iter().enumerate() {
        s.push_str(&case_details(
            d,
            ci,
            c,
            case,
            &x.replays[*n],
            pos == 0,
            reference,
        ));
    }
    s.push_str("</div>");
    s
}

/// The channel with the smallest margin.
fn worst_channel(o: &Outcome) -> usize {
    (0..3)
        .min_by(|&a, &b| o.channels[a].margin().total_cmp(&o.channels[b].margin()))
        .unwrap_or(0)
}

/// The id of a case's details.
fn case_id(c: &str, sample: u32) -> String {
    format!("case-{}-{sample}", svg::slug(c))
}

/// One row per case: rank, sample (a link to its details), status, margin, worst channel, event
/// time, cause and how the replay ended.
fn cases_table(d: &RunData, x: &Extras, c: &str, cases: &[(usize, &Case)]) -> String {
    let rows: Vec<Vec<Cell>> = cases
        .iter()
        .map(|(n, case)| {
            let o = &d.rows[case.row].outcome;
            let replay = match &x.replays[*n] {
                Ok(rep) => format!(
                    "{}{}",
                    status_label(rep.outcome.status),
                    if rep.outcome.status == o.status {
                        ""
                    } else {
                        " (differs)"
                    }
                ),
                Err(_) => "failed".into(),
            };
            vec![
                Cell::Num(format!(
                    "{}{}",
                    case.rank,
                    if case.worst { "" } else { "*" }
                )),
                Cell::Html(format!(
                    "<a href=\"#{}\">{}</a>",
                    case_id(c, case.sample),
                    case.sample
                )),
                Cell::Html(format!(
                    "<span style=\"color:{}\">■</span> {}",
                    status_color(o.status),
                    status_label(o.status)
                )),
                Cell::Num(fmt_sig(o.margin(), 3)),
                Cell::Text(ERROR_CHANNELS[worst_channel(o)].1.to_string()),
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
            ]
        })
        .collect();
    table(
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
    )
}

/// One case, folded (the first one open): the replay command, the drawn parameters and the
/// replay.
fn case_details(
    d: &RunData,
    ci: usize,
    c: &str,
    case: &Case,
    replay: &Result<Replay>,
    open: bool,
    reference: &[[f64; 3]],
) -> String {
    let o = &d.rows[case.row].outcome;
    let mut s = format!(
        "<details class=\"case\" id=\"{}\"{}><summary>Sample {} — {}, margin {}{}</summary>",
        case_id(c, case.sample),
        if open { " open" } else { "" },
        case.sample,
        status_label(o.status),
        fmt_sig(o.margin(), 3),
        o.event_time_s
            .map(|t| format!(", stopped at t = {} s", fmt_sig(t, 4)))
            .unwrap_or_default()
    );
    let _ = write!(
        s,
        "<p>Reproduce alone: <code>{}</code></p>",
        escape(&reproduce_command(&d.dir, case.sample, c))
    );
    s.push_str(&drawn_parameters(d, case));
    match replay {
        Err(e) => s.push_str(&page::error_box(
            &format!("the replay of sample {} ({c})", case.sample),
            e,
        )),
        Ok(rep) => {
            s.push_str(&replay_note(d, o, &rep.outcome));
            s.push_str(&case_plots(d, ci, case, rep, reference));
        }
    }
    s.push_str("</details>");
    s
}

/// The drawn parameters of a case, largest relative deviation from the nominal first.
fn drawn_parameters(d: &RunData, case: &Case) -> String {
    if d.quantities.is_empty() {
        return page::p("No uncertain quantity: the nominal instance.");
    }
    let r = &d.rows[case.row];
    let nominal_of = |q: &str| {
        d.study
            .quantities
            .iter()
            .find(|x| x.name == q)
            .map(|x| x.nominal)
    };
    let mut prm: Vec<(String, f64, Option<f64>)> = d
        .quantities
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
    let dev = |v: f64, nom: Option<f64>| nom.filter(|n| *n != 0.0).map(|n| (v - n) / n.abs());
    let key = |v: f64, nom: Option<f64>| dev(v, nom).map(f64::abs).unwrap_or(-1.0);
    prm.sort_by(|a, b| key(b.1, b.2).total_cmp(&key(a.1, a.2)));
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
    let mut s = String::from("<h4>Drawn parameters</h4>");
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
    s
}

/// Whether the CPU f64 replay ended as the saved run did.
fn replay_note(d: &RunData, saved: &Outcome, replayed: &Outcome) -> String {
    let same = replayed.status == saved.status
        && (replayed.margin() - saved.margin()).abs() <= 1e-6 * (1.0 + saved.margin().abs());
    let backend = d.backend().0;
    if same {
        format!("<p class=\"muted\">Replayed on the CPU f64 path: {}, margin {} — the same as the saved run ({} backend).</p>", status_label(replayed.status), fmt_sig(replayed.margin(), 4), escape(backend))
    } else {
        format!(
            "<div class=\"note\">The CPU f64 replay ({}, margin {}) differs from the saved run ({}, margin {}, {} backend); the plots show the replay.</div>",
            status_label(replayed.status),
            fmt_sig(replayed.margin(), 4),
            status_label(saved.status),
            fmt_sig(saved.margin(), 4),
            escape(backend)
        )
    }
}

/// The replay's errors over their funnels, its inputs and its XY path.
fn case_plots(d: &RunData, ci: usize, case: &Case, rep: &Replay, reference: &[[f64; 3]]) -> String {
    let st = &d.study;
    let slug = format!("worst-{}-{}", svg::slug(&case.controller), case.sample);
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
    for (j, (_, sym, _, beta)) in ERROR_CHANNELS.iter().enumerate() {
        let (t, y) = series(tr, |r| r.errors[j] / r.beta[j], CASE_POINTS);
        pe.layers.push(Layer::Line {
            x: t,
            y,
            stroke: Stroke::solid(color(j), 1.5),
            label: Some(format!("{sym}/{beta}")),
            step: false,
        });
    }
    for (y, label) in [(1.0, Some("funnel ±1".to_string())), (-1.0, None)] {
        pe.layers.push(Layer::HLine {
            y,
            stroke: Stroke::dashed(FUNNEL_COLOR, 1.2),
            label,
        });
    }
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
        reference,
        &paths,
        CASE_POINTS,
    );
    grid(
        "three",
        &[
            figure(
                &pe.render(),
                "Each error over its funnel: past ±1, outside.",
            ),
            figure(&pi.render(), ""),
            figure(&pxy.render(), ""),
        ],
    )
}
