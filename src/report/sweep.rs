//! The report of a sweep directory (`report.html` next to `sweep.parquet`), made from
//! [`crate::output::sweep::SweepData`] alone: the sweep at a glance with where each requirement holds;
//! for a 1-D sweep the failure probabilities against the swept value with their Clopper-Pearson
//! bands (one curve per controller, the requirement's limit as a dashed line), the settling
//! quantiles and margins; for a 2-D sweep a heat map per controller and probability; and the
//! points, each linked to its own report.

use super::page::{self, badge, figure, grid, kv_table, swatch, table, Cell, Page, Section};
use super::svg::{color, escape, fmt_sig, Layer, Plot, Stroke};
use crate::output::read::{col_f64, col_str};
use crate::output::sweep::{thresholds, Holds, SweepData, POINTS_DIR};
use anyhow::Result;
use std::fmt::Write;
use std::path::PathBuf;

/// The probabilities plotted: (column, label, the requirement limit's id).
const PROBS: [(&str, &str, &str); 2] = [
    (
        "p_breach_or_diverge",
        "P(breach or diverge)",
        "max_p_breach_or_diverge",
    ),
    ("p_leave_funnel", "P(leave funnel)", "max_p_leave_funnel"),
];

/// Renders `report.html` of a sweep directory and returns its path.
pub fn render(d: &SweepData) -> Result<PathBuf> {
    let html = page::html(&build(d));
    let path = d.dir.join(super::REPORT_FILE);
    crate::output::atomic_write(&path, html.as_bytes())?;
    Ok(path)
}

/// The rows of `controller` (in point order).
fn rows(d: &SweepData, controller: &str) -> Vec<usize> {
    col_str(&d.table, "controller")
        .iter()
        .enumerate()
        .filter(|(_, c)| c.as_deref() == Some(controller))
        .map(|(i, _)| i)
        .collect()
}

fn col(d: &SweepData, name: &str, rows: &[usize]) -> Vec<f64> {
    let c = col_f64(&d.table, name);
    rows.iter().map(|&i| c[i].unwrap_or(f64::NAN)).collect()
}

fn limit(d: &SweepData, id: &str) -> Option<f64> {
    let r = &d.study.requirements;
    match id {
        "max_p_leave_funnel" => r.max_p_leave_funnel,
        "max_p_breach_or_diverge" => r.max_p_breach_or_diverge,
        _ => None,
    }
}

/// The sweep page.
pub fn build(d: &SweepData) -> Page {
    let mut sections = vec![Section {
        id: "sweep".into(),
        heading: "Sweep".into(),
        body: overview(d),
    }];
    let plots = if d.spec.axes.len() == 1 {
        curves(d)
    } else {
        heat_maps(d)
    };
    sections.push(Section {
        id: "sweep-plots".into(),
        heading: if d.spec.axes.len() == 1 {
            "Failure probability against the swept value".into()
        } else {
            "Failure probability over the grid".into()
        },
        body: plots,
    });
    sections.push(Section {
        id: "sweep-points".into(),
        heading: "Points".into(),
        body: points_table(d),
    });
    let keys: Vec<String> = d.spec.axes.iter().map(|a| a.key.clone()).collect();
    Page {
        title: format!("auvmc sweep: {}", d.study.name),
        subtitle: format!(
            "{} over {} points, {} samples each (the same draws at every point)",
            escape(&keys.join(" x ")),
            d.spec.n_points(),
            d.study.samples
        ),
        sections,
        footer: format!(
            "Made by auvmc {} from {} alone (sweep.parquet and the points' run directories).",
            env!("CARGO_PKG_VERSION"),
            escape(&d.dir.display().to_string())
        ),
    }
}

fn overview(d: &SweepData) -> String {
    let (p, one, all) = crate::study::sweep::cost(&d.study);
    let mut kv: Vec<(&str, String)> = Vec::new();
    let axes: Vec<String> = d
        .spec
        .axes
        .iter()
        .map(|a| {
            format!(
                "<code>{}</code>: {} values{}: {}",
                escape(&a.key),
                a.values.len(),
                if a.log { " (log scale)" } else { "" },
                escape(
                    &a.values
                        .iter()
                        .map(|v| fmt_sig(*v, 4))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            )
        })
        .collect();
    kv.push(("swept", axes.join("<br>")));
    kv.push((
        "cost",
        format!(
            "{p} points x {one} runs ({} samples x {} controllers) = {all} runs",
            d.study.samples,
            d.study.controllers.len()
        ),
    ));
    kv.push((
        "common random numbers",
        "every point runs the same samples (seed, count and uncertain quantities), so a difference between points is the swept key's, not sampling noise".into(),
    ));
    let verdict = crate::stats::Verdict::of(&d.checks.concat());
    kv.push(("requirements at every point", badge(verdict.passed())));
    let mut s = kv_table(&kv);
    let th = thresholds(d);
    if !th.is_empty() {
        s.push_str("<h3>Where each requirement holds</h3>");
        let headers: Vec<String> = ["controller", "requirement", "answer"]
            .iter()
            .map(|x| x.to_string())
            .collect();
        let key = &d.spec.axes[0].key;
        let body: Vec<Vec<Cell>> = th
            .iter()
            .map(|(c, id, h)| {
                let text = h.describe(key);
                vec![
                    Cell::Text(c.clone()),
                    Cell::Text(id.clone()),
                    if matches!(h, Holds::NotMonotone { .. }) {
                        Cell::Html(format!("<strong>not monotone:</strong> {}", escape(&text)))
                    } else {
                        Cell::Text(text)
                    },
                ]
            })
            .collect();
        s.push_str(&table("", &headers, &body));
        s.push_str("<p class=\"muted\">Judged at the swept values only: between two of them the answer is not measured.</p>");
    } else if d.requirement_ids.is_empty() {
        s.push_str("<p>The study states no requirement; the curves below are the answer.</p>");
    }
    s
}

fn curves(d: &SweepData) -> String {
    let axis = &d.spec.axes[0];
    let conf = 100.0 * d.study.requirements.confidence;
    let mut figs = Vec::new();
    for (colname, label, id) in PROBS {
        let mut plot = Plot::new(
            format!("sweep-{colname}"),
            format!("{label} against {}", axis.key),
            axis.key.clone(),
            label,
        )
        .size(520.0, 320.0)
        .y_domain((0.0, 1.0));
        plot.x_log = axis.log;
        for (ci, c) in d.study.controllers.iter().enumerate() {
            let r = rows(d, &c.name);
            let x = col(d, &axis.key, &r);
            let mut order: Vec<usize> = (0..x.len()).collect();
            order.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
            let pick = |v: Vec<f64>| order.iter().map(|&i| v[i]).collect::<Vec<f64>>();
            let xs = pick(x.clone());
            plot = plot
                .layer(Layer::Band {
                    x: xs.clone(),
                    lo: pick(col(d, &format!("{colname}_lo"), &r)),
                    hi: pick(col(d, &format!("{colname}_hi"), &r)),
                    color: color(ci).into(),
                    opacity: 0.15,
                    label: None,
                })
                .layer(Layer::line(
                    xs.clone(),
                    pick(col(d, colname, &r)),
                    color(ci),
                    Some(c.name.clone()),
                ))
                .layer(Layer::Scatter {
                    x: xs,
                    y: pick(col(d, colname, &r)),
                    color: color(ci).into(),
                    radius: 3.0,
                    label: None,
                    tips: Vec::new(),
                });
        }
        if let Some(l) = limit(d, id) {
            plot = plot.layer(Layer::HLine {
                y: l,
                stroke: Stroke::dashed("#cf222e", 1.2),
                label: Some(format!("limit {l}")),
            });
        }
        figs.push(figure(
            &plot.render(),
            &format!("Line: the estimate at each swept value; band: its two-sided Clopper-Pearson interval at {conf:.0} %. The requirement (dashed) is judged on the one-sided upper limit."),
        ));
    }
    for (name, label) in [
        (
            "settle_rho_p95",
            "settling time of rho_e, 95th percentile [s]",
        ),
        ("margin_p50", "run margin, median"),
    ] {
        let mut plot = Plot::new(
            format!("sweep-{name}"),
            format!("{label} against {}", axis.key),
            axis.key.clone(),
            label,
        )
        .size(520.0, 320.0)
        .empty_message("no run settled");
        plot.x_log = axis.log;
        for (ci, c) in d.study.controllers.iter().enumerate() {
            let r = rows(d, &c.name);
            let x = col(d, &axis.key, &r);
            let y = col(d, name, &r);
            let mut order: Vec<usize> = (0..x.len()).collect();
            order.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
            plot = plot.layer(Layer::line(
                order.iter().map(|&i| x[i]).collect(),
                order.iter().map(|&i| y[i]).collect(),
                color(ci),
                Some(c.name.clone()),
            ));
        }
        figs.push(figure(&plot.render(), ""));
    }
    grid("two", &figs)
}

/// A colour from white (0) to red (1).
fn heat(p: f64) -> String {
    if !p.is_finite() {
        return "#eeeeee".into();
    }
    let t = p.clamp(0.0, 1.0);
    let g = (255.0 * (1.0 - 0.85 * t)).round() as u8;
    let b = (255.0 * (1.0 - 0.9 * t)).round() as u8;
    format!("#ff{g:02x}{b:02x}")
}

/// A heat map as a plain SVG grid: one cell per point, its probability written in it, a
/// requirement that fails there marked with a cross.
fn heat_svg(d: &SweepData, controller: &str, colname: &str, title: &str, id: &str) -> String {
    let (ax, ay) = (&d.spec.axes[0], &d.spec.axes[1]);
    let r = rows(d, controller);
    let p = col(d, colname, &r);
    let pass = col_f64(&d.table, &format!("{id}:pass"));
    let (nx, ny) = (ax.values.len(), ay.values.len());
    let (cw, ch, left, top) = (64.0, 30.0, 110.0, 40.0);
    let (w, h) = (left + cw * nx as f64 + 20.0, top + ch * ny as f64 + 50.0);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" data-plot=\"{}\" viewBox=\"0 0 {w} {h}\" width=\"{w}\" height=\"{h}\" role=\"img\"><title>{}</title>",
        escape(&format!("sweep-heat-{}-{colname}", crate::report::svg::slug(controller))),
        escape(title)
    );
    let _ = write!(
        s,
        "<text x=\"{}\" y=\"18\" font-size=\"13\" text-anchor=\"middle\">{}</text>",
        w / 2.0,
        escape(title)
    );
    for (k, &row) in r.iter().enumerate() {
        let ix = d.spec.index(k);
        let (x, y) = (left + cw * ix[0] as f64, top + ch * (ny - 1 - ix[1]) as f64);
        let fails = pass[row] == Some(0.0);
        let _ = write!(
            s,
            "<rect x=\"{x}\" y=\"{y}\" width=\"{cw}\" height=\"{ch}\" fill=\"{}\" stroke=\"#ffffff\"><title>{} = {}, {} = {}: {}</title></rect><text x=\"{}\" y=\"{}\" font-size=\"11\" text-anchor=\"middle\">{}{}</text>",
            heat(p[k]),
            escape(&ax.key),
            fmt_sig(ax.values[ix[0]], 4),
            escape(&ay.key),
            fmt_sig(ay.values[ix[1]], 4),
            fmt_sig(p[k], 3),
            x + cw / 2.0,
            y + ch / 2.0 + 4.0,
            fmt_sig(p[k], 2),
            if fails { " ✗" } else { "" }
        );
    }
    for (i, v) in ax.values.iter().enumerate() {
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{}\" font-size=\"11\" text-anchor=\"middle\">{}</text>",
            left + cw * (i as f64 + 0.5),
            top + ch * ny as f64 + 15.0,
            fmt_sig(*v, 3)
        );
    }
    let _ = write!(
        s,
        "<text x=\"{}\" y=\"{}\" font-size=\"12\" text-anchor=\"middle\">{}</text>",
        left + cw * nx as f64 / 2.0,
        top + ch * ny as f64 + 35.0,
        escape(&ax.key)
    );
    for (j, v) in ay.values.iter().enumerate() {
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{}\" font-size=\"11\" text-anchor=\"end\">{}</text>",
            left - 6.0,
            top + ch * (ny - 1 - j) as f64 + ch / 2.0 + 4.0,
            fmt_sig(*v, 3)
        );
    }
    let _ = write!(
        s,
        "<text x=\"12\" y=\"{}\" font-size=\"12\" transform=\"rotate(-90 12 {})\" text-anchor=\"middle\">{}</text></svg>",
        top + ch * ny as f64 / 2.0,
        top + ch * ny as f64 / 2.0,
        escape(&ay.key)
    );
    s
}

fn heat_maps(d: &SweepData) -> String {
    let mut s = String::new();
    for (ci, c) in d.study.controllers.iter().enumerate() {
        let _ = write!(
            s,
            "<div class=\"controller-block\"><h3>{}{}</h3>",
            swatch(color(ci)),
            escape(&c.name)
        );
        let figs: Vec<String> = PROBS
            .iter()
            .map(|(colname, label, id)| {
                figure(
                    &heat_svg(d, &c.name, colname, label, id),
                    &format!("{label} at each point (white 0, red 1); ✗: the requirement {id} fails there."),
                )
            })
            .collect();
        s.push_str(&grid("two", &figs));
        s.push_str("</div>");
    }
    s
}

fn points_table(d: &SweepData) -> String {
    let mut headers = vec!["point".to_string()];
    headers.extend(d.spec.axes.iter().map(|a| a.key.clone()));
    headers.extend(
        [
            "controller",
            "P(breach or diverge) [interval]",
            "P(leave funnel) [interval]",
            "settle rho p95 [s]",
            "margin p05",
            "requirements",
            "report",
        ]
        .iter()
        .map(|x| x.to_string()),
    );
    let t = &d.table;
    let point = col_f64(t, "point");
    let ctrl = col_str(t, "controller");
    let vals: Vec<Vec<Option<f64>>> = d.spec.axes.iter().map(|a| col_f64(t, &a.key)).collect();
    let g = |n: &str| col_f64(t, n);
    let (pb, pbl, pbh) = (
        g("p_breach_or_diverge"),
        g("p_breach_or_diverge_lo"),
        g("p_breach_or_diverge_hi"),
    );
    let (pl, pll, plh) = (
        g("p_leave_funnel"),
        g("p_leave_funnel_lo"),
        g("p_leave_funnel_hi"),
    );
    let (st, m05, pass) = (g("settle_rho_p95"), g("margin_p05"), g("requirements_pass"));
    let f = |v: Option<f64>| v.map_or("–".to_string(), |x| fmt_sig(x, 3));
    let body: Vec<Vec<Cell>> = (0..t.height())
        .map(|i| {
            let k = point[i].unwrap_or(0.0) as usize;
            let mut row = vec![Cell::Num(k.to_string())];
            row.extend(vals.iter().map(|v| Cell::Num(f(v[i]))));
            row.push(Cell::Text(ctrl[i].clone().unwrap_or_default()));
            row.push(Cell::Num(format!(
                "{} [{}, {}]",
                f(pb[i]),
                f(pbl[i]),
                f(pbh[i])
            )));
            row.push(Cell::Num(format!(
                "{} [{}, {}]",
                f(pl[i]),
                f(pll[i]),
                f(plh[i])
            )));
            row.push(Cell::Num(f(st[i])));
            row.push(Cell::Num(f(m05[i])));
            row.push(Cell::Html(badge(pass[i].map(|x| x != 0.0))));
            row.push(Cell::Html(format!(
                "<a href=\"{POINTS_DIR}/{k:04}/report.html\">point {k}</a>"
            )));
            row
        })
        .collect();
    table("numeric", &headers, &body)
}
