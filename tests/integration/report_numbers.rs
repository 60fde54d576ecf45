//! The report's numbers read back from report.html and compared with summary.parquet: the
//! side-by-side table of the controllers (runs, status counts, probabilities with their
//! intervals, settling quantiles, peak ratios), each to the digits it is printed with.

use auvmc::channels::ErrorChannel;
use auvmc::output::read_parquet;
use auvmc::sim::Status;
use auvmc::stats::status_count_column;
use auvmc::study::load_study;
use polars::prelude::{DataFrame, DataType};
use std::path::Path;

/// The numbers of a cell in order (`–`, printed for a missing value, as `None`).
fn numbers(cell: &str) -> Vec<Option<f64>> {
    let mut out = Vec::new();
    let mut tok = String::new();
    let flush = |tok: &mut String, out: &mut Vec<Option<f64>>| {
        if let Ok(v) = tok.parse::<f64>() {
            out.push(Some(v));
        }
        tok.clear();
    };
    for ch in cell.chars() {
        if ch.is_ascii_digit() || ".-+e".contains(ch) {
            tok.push(ch);
        } else {
            flush(&mut tok, &mut out);
            if ch == '–' {
                out.push(None);
            }
        }
    }
    flush(&mut tok, &mut out);
    out
}

/// The body rows (label, cells) of the first `numeric` table whose header is the controllers.
fn controller_table(html: &str, controllers: &[String]) -> Vec<(String, Vec<String>)> {
    let mut head = String::from("<thead><tr><th></th>");
    for c in controllers {
        head.push_str(&format!("<th class=\"num\">{c}</th>"));
    }
    head.push_str("</tr></thead>");
    let at = html.find(&head).expect("the controllers' table");
    let body = &html[at + head.len()..];
    let body = &body[..body.find("</tbody>").unwrap()];
    body.split("<tr>")
        .filter(|r| !r.trim().is_empty() && !r.starts_with("<tbody>"))
        .map(|r| {
            let cells: Vec<String> = r
                .split("<td")
                .skip(1)
                .map(|c| {
                    let c = &c[c.find('>').unwrap() + 1..];
                    c[..c.find("</td>").unwrap()].to_string()
                })
                .collect();
            (cells[0].clone(), cells[1..].to_vec())
        })
        .collect()
}

fn value(summary: &DataFrame, controller: &str, name: &str) -> Option<f64> {
    let ctrl = summary.column("controller").unwrap().str().unwrap().clone();
    let row = ctrl.iter().position(|c| c == Some(controller)).unwrap();
    let col = summary
        .column(name)
        .unwrap_or_else(|_| panic!("no column {name}"));
    col.cast(&DataType::Float64)
        .unwrap()
        .f64()
        .unwrap()
        .get(row)
}

/// `printed` is `want` to `sig` significant digits (or `decimals` decimals when given).
#[track_caller]
fn same(what: &str, printed: Option<f64>, want: Option<f64>, sig: i32) {
    match (printed, want) {
        (None, None) => {}
        (Some(p), Some(w)) => {
            let unit = if w == 0.0 {
                0.0
            } else {
                10f64.powi(w.abs().max(p.abs()).log10().floor() as i32 - sig + 1)
            };
            assert!(
                (p - w).abs() <= 0.5 * unit * (1.0 + 1e-9) + 1e-12,
                "{what}: printed {p}, summary {w}"
            );
        }
        _ => panic!("{what}: printed {printed:?}, summary {want:?}"),
    }
}

/// A percentage printed with one decimal (`x.y %`) of a probability `want`.
#[track_caller]
fn same_pct(what: &str, printed: Option<f64>, want: Option<f64>) {
    let (p, w) = (printed.unwrap(), 100.0 * want.unwrap());
    let tol = if w != 0.0 && w.abs() < 0.1 {
        0.5 * 10f64.powi(w.abs().log10().floor() as i32 - 1)
    } else {
        0.05
    };
    assert!(
        (p - w).abs() <= tol * (1.0 + 1e-9),
        "{what}: printed {p} %, summary {w} %"
    );
}

#[test]
fn the_reports_table_shows_the_summary() {
    let mut study = load_study(Path::new("studies/quick.toml")).unwrap();
    study.samples = 12;
    study.horizon_s = 4.0;
    study.validate().unwrap();
    let dir = std::env::temp_dir().join(format!(
        "auvmc-test-report-numbers-{}-{}",
        std::process::id(),
        auvmc::output::utc_stamp()
    ));
    let res = super::common::run_cpu_f64(&study, &dir);
    let html = std::fs::read_to_string(auvmc::report::render(&res.dir).unwrap()).unwrap();
    let summary = read_parquet(&dir.join("summary.parquet")).unwrap();
    let controllers: Vec<String> = study.controllers.iter().map(|c| c.name.clone()).collect();
    let rows = controller_table(&html, &controllers);
    let row = |prefix: &str, nth: usize| -> &Vec<String> {
        &rows
            .iter()
            .filter(|(l, _)| l.starts_with(prefix))
            .nth(nth)
            .unwrap_or_else(|| panic!("no row {prefix} #{nth}: {rows:?}"))
            .1
    };
    let mut seen_bad = false;
    for (i, c) in controllers.iter().enumerate() {
        let n = value(&summary, c, "n").unwrap();
        assert_eq!(n, 12.0);
        assert_eq!(numbers(&row("runs", 0)[i]), vec![Some(n)]);
        // The status rows follow "runs", in the order of Status::ALL.
        let at = rows.iter().position(|(l, _)| l == "runs").unwrap();
        for (k, st) in Status::ALL.into_iter().enumerate() {
            let cell = numbers(&rows[at + 1 + k].1[i]);
            let want = value(&summary, c, &status_count_column(st)).unwrap();
            assert_eq!(cell[0], Some(want), "{c}: {st:?} count");
            same_pct(&format!("{c}: {st:?} share"), cell[1], Some(want / n));
            seen_bad |= st != Status::Ok && want > 0.0;
        }
        for (label, key) in [
            ("P(leave funnel)", "p_leave_funnel"),
            ("P(breach or diverge)", "p_breach_or_diverge"),
        ] {
            let cell = numbers(&row(label, 0)[i]);
            assert_eq!(cell.len(), 3, "{label}: {cell:?}");
            for (x, suffix) in cell.into_iter().zip(["", "_lo", "_hi"]) {
                same_pct(
                    &format!("{c}: {key}{suffix}"),
                    x,
                    value(&summary, c, &format!("{key}{suffix}")),
                );
            }
        }
        for (j, ch) in ErrorChannel::ALL.iter().map(|c| c.name()).enumerate() {
            let cell = numbers(&row("settling", j)[i]);
            assert_eq!(cell.len(), 4, "settling {ch}: {cell:?}");
            same(
                &format!("{c}: settle {ch} p50"),
                cell[0],
                value(&summary, c, &format!("settle_{ch}_p50")),
                3,
            );
            same(
                &format!("{c}: settle {ch} p95"),
                cell[1],
                value(&summary, c, &format!("settle_{ch}_p95")),
                3,
            );
            assert_eq!(
                cell[2],
                value(&summary, c, &format!("settle_{ch}_n")),
                "{c}: settled runs of {ch}"
            );
            assert_eq!(cell[3], Some(n));
            let cell = numbers(&row("peak |", j)[i]);
            same(
                &format!("{c}: peak ratio {ch} p95"),
                cell[0],
                value(&summary, c, &format!("peak_ratio_{ch}_p95")),
                3,
            );
            same(
                &format!("{c}: peak ratio {ch} max"),
                cell[1],
                value(&summary, c, &format!("peak_ratio_{ch}_max")),
                3,
            );
        }
    }
    // The study is one where something goes wrong (so the counts are not all trivially zero).
    assert!(seen_bad, "no controller had a run that was not ok");
    let _ = std::fs::remove_dir_all(dir);
}
