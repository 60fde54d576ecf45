//! The report of `auvmc tune` (`report.html` in its output directory), made from the files the
//! tune wrote alone (`tune.json`, `tune.parquet`, `validation/`): the objective of every candidate
//! and the best so far against evaluations, each tuned value against evaluations, the training and
//! validation estimates side by side with their intervals (and the study's own values on the same
//! validation samples), then the validation run's own sections.

use super::page::{self, badge, figure, grid, kv_table, table, Cell, Page, Section};
use super::svg::{color, escape, fmt_sig, Layer, Plot, Stroke};
use crate::output::tune::{read_report, read_rows, Estimate, TuneReport, TuneRow, TUNE_PARQUET};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

fn g(v: f64) -> String {
    if v.is_finite() {
        fmt_sig(v, 4)
    } else if v.is_nan() {
        "-".into()
    } else {
        "inf".into()
    }
}

fn interval(e: &Estimate) -> String {
    match (e.lo, e.hi) {
        (Some(a), Some(b)) => format!("[{}, {}]", g(a), g(b)),
        _ => "-".into(),
    }
}

/// The search: its settings, the objective and each tuned value against evaluations.
fn search_body(r: &TuneReport, rows: &[TuneRow]) -> String {
    let mut b = String::new();
    b.push_str(&kv_table(&[
        ("controller", format!("<code>{}</code>", escape(&r.controller))),
        ("objective", format!("<code>{}</code>", escape(&r.objective))),
        (
            "training samples",
            format!("{} per candidate (seed {}), the same for every candidate", r.samples, r.seed),
        ),
        (
            "search",
            format!(
                "CMA-ES, population {}, step {} of the unit box, {} candidates in {} generations ({} restarts); {}",
                r.population, r.sigma0, r.candidates, r.generations, r.restarts, escape(&r.stopped)
            ),
        ),
        (
            "runs",
            format!("{} ({} on {}), {} s", r.runs, escape(&r.backend), escape(&r.device), g(r.wall_s)),
        ),
    ]));
    let x: Vec<f64> = (1..=rows.len()).map(|i| i as f64).collect();
    let obj: Vec<f64> = rows.iter().map(|r| r.objective).collect();
    let mut best = f64::INFINITY;
    let best_so_far: Vec<f64> = obj
        .iter()
        .map(|&v| {
            if v < best {
                best = v;
            }
            best
        })
        .collect();
    let finite: Vec<(f64, f64)> = x
        .iter()
        .zip(&obj)
        .filter(|(_, v)| v.is_finite())
        .map(|(a, b)| (*a, *b))
        .collect();
    let plot = Plot::new(
        "tune-objective",
        "Objective of every candidate, and the best so far",
        "candidates evaluated",
        r.objective.clone(),
    )
    .layer(Layer::Scatter {
        x: finite.iter().map(|p| p.0).collect(),
        y: finite.iter().map(|p| p.1).collect(),
        color: color(1).into(),
        radius: 2.0,
        label: Some("candidate".into()),
        tips: finite.iter().map(|p| g(p.1)).collect(),
    })
    .layer(Layer::line(
        x.clone(),
        best_so_far
            .iter()
            .map(|v| if v.is_finite() { *v } else { f64::NAN })
            .collect(),
        color(0),
        Some("best so far".to_string()),
    ));
    let mut figs = vec![figure(
        &plot.render(),
        "Each dot is a candidate judged on the training samples; the line is the best objective so far (ties are broken by the graded score, docs/tune.md).",
    )];
    let best_k = rows
        .iter()
        .position(|row| *row == r.best)
        .map(|i| (i + 1) as f64);
    for (j, p) in r.params.iter().enumerate() {
        let v: Vec<f64> = rows.iter().map(|row| row.values[j]).collect();
        let mut plot = Plot::new(
            format!("tune-param-{j}"),
            p.key.clone(),
            "candidates evaluated",
            p.key.clone(),
        )
        .layer(Layer::Scatter {
            x: x.clone(),
            y: v.clone(),
            color: color(2).into(),
            radius: 2.0,
            label: None,
            tips: v.iter().map(|a| g(*a)).collect(),
        })
        .layer(Layer::HLine {
            y: r.best.values[j],
            stroke: Stroke::dashed(color(0), 1.0),
            label: Some(format!("best {}", g(r.best.values[j]))),
        });
        if let Some(k) = best_k {
            plot = plot.layer(Layer::Scatter {
                x: vec![k],
                y: vec![r.best.values[j]],
                color: color(0).into(),
                radius: 4.0,
                label: Some("best".into()),
                tips: vec![g(r.best.values[j])],
            });
        }
        figs.push(figure(
            &plot.render(),
            &format!(
                "{} from {} to {} ({} scale).",
                escape(&p.key),
                g(p.from),
                g(p.to),
                if p.log { "log" } else { "linear" }
            ),
        ));
    }
    b.push_str(&grid("two", &figs));
    b
}

/// Training against validation, with the study's own values on the same samples.
fn validation_body(r: &TuneReport) -> String {
    let mut b = String::new();
    b.push_str(&format!(
        "<p class=\"verdict {}\">Validation on {} fresh samples (seed {}): {}</p>",
        match r.validation.requirements_pass {
            Some(true) => "pass",
            Some(false) => "fail",
            None => "none",
        },
        r.validate,
        r.validation_seed,
        escape(&r.verdict)
    ));
    let headers: Vec<String> = [
        "run",
        "values",
        "objective",
        "interval",
        "events",
        "runs",
        "requirements",
    ]
    .map(String::from)
    .to_vec();
    let values = |m: &std::collections::BTreeMap<String, f64>| {
        m.iter()
            .map(|(k, v)| format!("{} = {}", escape(k), g(*v)))
            .collect::<Vec<_>>()
            .join("<br>")
    };
    let mut rows = vec![vec![
        Cell::Text("best candidate, training samples".into()),
        Cell::Html(values(&r.best_values)),
        Cell::Num(g(r.training.value)),
        Cell::Num(interval(&r.training)),
        Cell::Num(r.training.n_fail.to_string()),
        Cell::Num(r.training.n.to_string()),
        Cell::Text("-".into()),
    ]];
    let mut push = |label: &str, v: &crate::output::tune::ValidationRun| {
        rows.push(vec![
            Cell::Html(format!(
                "{label} (<a href=\"{d}/report.html\"><code>{d}/</code></a>)",
                d = escape(&v.dir)
            )),
            Cell::Html(values(&v.values)),
            Cell::Num(g(v.estimate.value)),
            Cell::Num(interval(&v.estimate)),
            Cell::Num(v.estimate.n_fail.to_string()),
            Cell::Num(v.estimate.n.to_string()),
            Cell::Html(badge(v.requirements_pass)),
        ]);
    };
    push("tuned, validation samples", &r.validation);
    if let Some(base) = &r.baseline {
        push("the study's own values, validation samples", base);
    }
    b.push_str(&table("", &headers, &rows));
    b.push_str(&page::p(&format!(
        "Training minus validation objective: {} (the training set is the one the search saw; a large positive difference means it was overfitted to its draws). Intervals: two-sided Clopper-Pearson at the study's confidence.",
        g(r.train_minus_validation)
    )));
    for c in &r.validation.requirements {
        b.push_str(&format!(
            "<p>{} {}: measured {}, limit {}</p>",
            badge(Some(c.pass)),
            escape(&c.requirement),
            g(c.value),
            g(c.limit)
        ));
    }
    b
}

/// The tune's page: its two sections, then the validation run's own.
pub fn page_of(dir: &Path) -> Result<Page> {
    let r = read_report(dir)?;
    let keys: Vec<String> = r.params.iter().map(|p| p.key.clone()).collect();
    let rows = read_rows(&dir.join(TUNE_PARQUET), &keys)?;
    let mut sections = vec![
        Section {
            id: "tune".into(),
            heading: "Tuning search".into(),
            body: search_body(&r, &rows),
        },
        Section {
            id: "tune-validation".into(),
            heading: "Training and validation".into(),
            body: validation_body(&r),
        },
    ];
    let vdir = dir.join(&r.validation.dir);
    match super::data::load(&vdir) {
        Ok(d) => sections.extend(super::run_page(&d).sections),
        Err(e) => sections.push(Section {
            id: "validation-run".into(),
            heading: "The validation run".into(),
            body: page::error_box("the validation run", &e),
        }),
    }
    Ok(Page {
        title: format!("auvmc tune: {}", r.study),
        subtitle: format!(
            "{} of <code>{}</code> · validation {} · directory <code>{}</code>",
            escape(&r.objective),
            escape(&r.controller),
            escape(&r.verdict),
            escape(&dir.display().to_string())
        ),
        sections,
        footer: format!(
            "Generated by auvmc {} at {} UTC from the saved results of the tune. Regenerate with <code>auvmc report {}</code>.",
            env!("CARGO_PKG_VERSION"),
            crate::output::utc_stamp(),
            escape(&super::shell_quote(&dir.display().to_string()))
        ),
    })
}

/// Writes `report.html` of a tune directory and returns its path.
pub fn render(dir: &Path) -> Result<PathBuf> {
    let page =
        page_of(dir).with_context(|| format!("reading the tune directory {}", dir.display()))?;
    let path = dir.join(super::REPORT_FILE);
    crate::output::atomic_write(&path, page::html(&page).as_bytes())?;
    Ok(path)
}
