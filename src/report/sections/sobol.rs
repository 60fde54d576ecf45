//! "Sobol' indices": when the run directory holds `sobol.parquet` (`auvmc sobol STUDY --out
//! DIR`), per controller the first-order and total indices of the failure indicator and the
//! margin as bars with their bootstrap intervals, and every index with its first-half value (the
//! convergence check) in a folded table.

use super::super::data::{col_f64, col_str, RunData};
use super::super::page::{figure, grid, swatch, table, Cell};
use super::super::svg::{self, color, escape, BarChart, BarSeries};
use super::common::opt;
use anyhow::Result;
use polars::prelude::DataFrame;
use std::fmt::Write;

/// Most quantities in a bar chart.
const MAX_BARS: usize = 12;

/// One row: (controller, quantity, metric, [S1, lo, hi, ST, lo, hi, S1_half, ST_half]).
type Row = (String, String, String, [Option<f64>; 8]);

fn rows(df: &DataFrame) -> Vec<Row> {
    let c = col_str(df, "controller");
    let q = col_str(df, "quantity");
    let m = col_str(df, "metric");
    let v: Vec<Vec<Option<f64>>> = [
        "S1", "S1_lo", "S1_hi", "ST", "ST_lo", "ST_hi", "S1_half", "ST_half",
    ]
    .iter()
    .map(|n| col_f64(df, n))
    .collect();
    (0..df.height())
        .map(|i| {
            (
                c[i].clone().unwrap_or_default(),
                q[i].clone().unwrap_or_default(),
                m[i].clone().unwrap_or_default(),
                std::array::from_fn(|k| v[k][i]),
            )
        })
        .collect()
}

/// The section body.
pub fn body(d: &RunData) -> Result<String> {
    let Some(df) = &d.sobol else {
        return Ok(format!(
            "<p>No Sobol' indices in this run directory. <code>auvmc sobol {} --n-base N --out {}</code> evaluates a Saltelli design (n_base (d + 2) runs per controller) and writes <code>sobol.parquet</code> here; <code>auvmc report</code> then shows it. (A study with <code>[sensitivity] method = \"sobol\"</code> gets them from <code>auvmc run</code>.)</p>",
            escape(&d.study.source_name),
            escape(&d.dir.display().to_string())
        ));
    };
    let all = rows(df);
    let n_base = col_f64(df, "n_base")
        .first()
        .copied()
        .flatten()
        .unwrap_or(0.0);
    let mut s = format!(
        "<p>Variance-based indices from a Saltelli design of n_base = {n_base} rows (Jansen estimators): S1, the share of the metric's variance a quantity explains alone; ST, its share counting every interaction. Whiskers: bootstrap intervals at {:.0} %. A failed run is an outcome: the failure indicator is 1, the margin is as measured, an unsettled run settles at the horizon.</p>",
        100.0 * d.study.requirements.confidence
    );
    for (ci, c) in d.controllers.iter().enumerate() {
        let mine: Vec<&Row> = all.iter().filter(|r| &r.0 == c).collect();
        if mine.is_empty() {
            continue;
        }
        let _ = write!(
            s,
            "<div class=\"controller-block\"><h3>{}{}</h3>",
            swatch(color(ci)),
            escape(c)
        );
        let charts: Vec<String> = ["failed", "margin"]
            .iter()
            .map(|m| bars(c, m, &mine))
            .collect();
        s.push_str(&grid("two", &charts));
        let headers: Vec<String> = [
            "quantity",
            "metric",
            "S1",
            "S1 interval",
            "S1 (half)",
            "ST",
            "ST interval",
            "ST (half)",
        ]
        .map(String::from)
        .to_vec();
        let body: Vec<Vec<Cell>> = mine
            .iter()
            .map(|r| {
                let v = r.3;
                vec![
                    Cell::Html(format!("<code>{}</code>", escape(&r.1))),
                    Cell::Text(r.2.clone()),
                    Cell::Num(opt(v[0], 3)),
                    Cell::Num(format!("[{}, {}]", opt(v[1], 3), opt(v[2], 3))),
                    Cell::Num(opt(v[6], 3)),
                    Cell::Num(opt(v[3], 3)),
                    Cell::Num(format!("[{}, {}]", opt(v[4], 3), opt(v[5], 3))),
                    Cell::Num(opt(v[7], 3)),
                ]
            })
            .collect();
        let _ = write!(
            s,
            "<details><summary>Every index of {} (with the first half of the design: far from the full value, the design is too small)</summary>{}</details></div>",
            escape(c),
            table("numeric", &headers, &body)
        );
    }
    Ok(s)
}

/// S1 and ST of one metric as bars with intervals, quantities by ST.
fn bars(c: &str, metric: &str, rows: &[&Row]) -> String {
    let mut m: Vec<&&Row> = rows
        .iter()
        .filter(|r| r.2 == metric && r.3[3].is_some())
        .collect();
    m.sort_by(|a, b| b.3[3].unwrap_or(0.0).total_cmp(&a.3[3].unwrap_or(0.0)));
    m.truncate(MAX_BARS);
    let mut b = BarChart::new(
        format!("sobol-{}-{}", svg::slug(c), metric),
        format!("{c}: {metric}"),
        "Sobol' index [-]",
    );
    b.categories = m.iter().map(|r| r.1.clone()).collect();
    let series = |label: &str, k: usize, col: &str| BarSeries {
        label: label.into(),
        color: col.into(),
        values: m.iter().map(|r| r.3[k].unwrap_or(f64::NAN)).collect(),
        intervals: Some(
            m.iter()
                .map(|r| {
                    (
                        r.3[k + 1].unwrap_or(f64::NAN),
                        r.3[k + 2].unwrap_or(f64::NAN),
                    )
                })
                .collect(),
        ),
        bar_colors: None,
    };
    b.series = vec![series("S1", 0, "#0072B2"), series("ST", 3, "#D55E00")];
    b.width = 520.0;
    b.empty_message = format!("{metric} is constant over the design: no indices");
    figure(
        &b.render(),
        &format!(
            "First-order (S1) and total (ST) indices of <code>{}</code>, up to {MAX_BARS} quantities by ST.",
            escape(metric)
        ),
    )
}
