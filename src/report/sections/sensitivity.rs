//! "Sensitivity": per controller, the Spearman rank correlations between the uncertain
//! quantities and the metrics: the quantities that drive the margin as ranked bars, the
//! strongest pair as a scatter plot, and the full table as a heat map.

use super::super::data::{col_f64, col_str, RunData};
use super::super::page::{figure, grid, swatch, table, Cell};
use super::super::svg::{self, color, escape, fmt_sig, BarChart, BarSeries, Layer, Plot};
use super::common::{metric_label, quantity_unit, rows_of, with_unit};
use crate::sim::Status;
use crate::stats::{columns, SENSITIVITY_METRICS};
use anyhow::Result;
use std::fmt::Write;

/// Most points of a scatter plot (every k-th run beyond).
const MAX_SCATTER: usize = 1500;
/// Most quantities in the ranked bars.
const MAX_BARS: usize = 12;

/// One sensitivity row: (quantity, metric, Spearman ρs when defined, number of pairs).
type SensRow = (String, String, Option<f64>, f64);

/// The section body.
pub fn body(d: &RunData) -> Result<String> {
    let n = d.study.samples.max(1) as f64;
    let mut s = format!(
        "<p>Spearman rank correlation ρ<sub>s</sub> between each uncertain quantity and each metric, per controller, over the runs where the metric is defined (a run that never settled has no settling time). |ρ<sub>s</sub>| near 1: the metric moves monotonically with the quantity; with {} runs, |ρ<sub>s</sub>| below about {} is indistinguishable from noise (2/√n).</p>",
        d.study.samples,
        fmt_sig(2.0 / n.sqrt(), 2)
    );
    for (ci, c) in d.controllers.iter().enumerate() {
        let rows = sens_rows(d, c);
        let _ = write!(
            s,
            "<div class=\"controller-block\"><h3>{}{}</h3>",
            swatch(color(ci)),
            escape(c)
        );
        s.push_str(&grid(
            "two",
            &[margin_bars(d, c, &rows), strongest_scatter(d, c, &rows)],
        ));
        s.push_str(&heat_table(c, &rows));
        s.push_str("</div>");
    }
    Ok(s)
}

/// Sensitivity rows of one controller.
fn sens_rows(d: &RunData, c: &str) -> Vec<SensRow> {
    let df = &d.sensitivity;
    let ctrl = col_str(df, columns::CONTROLLER);
    let q = col_str(df, "quantity");
    let m = col_str(df, "metric");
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

/// The background of a correlation cell: red for positive, blue for negative, white at 0.
fn heat_color(r: f64) -> String {
    let a = r.abs().clamp(0.0, 1.0);
    let (cr, cg, cb) = if r >= 0.0 {
        (214.0, 39.0, 40.0)
    } else {
        (31.0, 119.0, 180.0)
    };
    let mix = |c: f64| (255.0 + (c - 255.0) * a * 0.75).round() as u8;
    format!("#{:02x}{:02x}{:02x}", mix(cr), mix(cg), mix(cb))
}

/// The quantities that drive the margin, ranked by |ρs|.
fn margin_bars(d: &RunData, c: &str, rows: &[SensRow]) -> String {
    let mut m: Vec<(String, f64)> = rows
        .iter()
        .filter(|r| r.1 == columns::MARGIN)
        .filter_map(|r| r.2.map(|v| (r.0.clone(), v)))
        .collect();
    m.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
    m.truncate(MAX_BARS);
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
    let sign_color = |v: f64| if v >= 0.0 { "#D55E00" } else { "#0072B2" };
    b.series = vec![BarSeries {
        label: "ρs".into(),
        color: "#0072B2".into(),
        values: m.iter().map(|x| x.1).collect(),
        intervals: None,
        bar_colors: Some(m.iter().map(|x| sign_color(x.1).to_string()).collect()),
    }];
    b.empty_message = if d.quantities.is_empty() {
        "no uncertain quantity in this study".into()
    } else {
        "no defined correlation (too few runs or a constant metric)".into()
    };
    figure(&b.render(), "Ranked by |ρs| (up to 12 quantities). Orange: a larger value raises the margin; blue: it lowers it.")
}

/// The pair (quantity, metric) with the largest |ρs| as a scatter plot of the runs, ok and not.
fn strongest_scatter(d: &RunData, c: &str, rows: &[SensRow]) -> String {
    let name = format!("sensitivity-scatter-{}", svg::slug(c));
    let best = rows.iter().filter(|r| r.2.is_some()).max_by(|a, b| {
        a.2.unwrap_or(0.0)
            .abs()
            .total_cmp(&b.2.unwrap_or(0.0).abs())
    });
    let Some((q, metric, Some(rho), npairs)) = best else {
        let p = Plot::new(name, format!("{c}: strongest effect"), "quantity", "metric")
            .empty_message("no defined correlation");
        return figure(&p.render(), "");
    };
    let qv = col_f64(&d.samples, &columns::quantity(q));
    let mv = col_f64(&d.samples, metric);
    let mut p = Plot::new(
        name,
        format!("{c}: strongest effect (ρs = {})", fmt_sig(*rho, 2)),
        with_unit(q, quantity_unit(q)),
        metric_label(metric),
    )
    .size(520.0, 340.0);
    let idx = rows_of(d, c);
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
            color: if ok { "#009E73" } else { "#D55E00" }.into(),
            radius: 2.6,
            label: Some(if ok { "ok" } else { "left the funnel" }.into()),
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
            if stride > 1 {
                format!("; every {stride}th of {all_runs} runs drawn")
            } else {
                String::new()
            }
        ),
    )
}

/// All rank correlations of one controller, quantities by strength, folded.
fn heat_table(c: &str, rows: &[SensRow]) -> String {
    if rows.is_empty() {
        return String::new();
    }
    let mut qs: Vec<String> = Vec::new();
    for r in rows {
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
    format!(
        "<details><summary>All rank correlations of {} ({} quantities × {} metrics)</summary>{}</details>",
        escape(c),
        qs.len(),
        metrics.len(),
        table("numeric heat", &headers, &body)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heat_colors() {
        assert_eq!(heat_color(0.0), "#ffffff");
        assert_ne!(heat_color(1.0), heat_color(-1.0));
        assert_eq!(heat_color(2.0), heat_color(1.0));
    }
}
