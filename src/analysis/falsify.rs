//! `auvmc falsify`: a search of the study's uncertain quantities for one failing run (CMA-ES,
//! [`crate::rare::cmaes`], against random search on the same budget), each generation one batch
//! of the evaluation engine. Writes `falsify.csv` (as it goes), `falsify.parquet`, `falsify.json`
//! (read by the report), the pinned study of the best point (`best/`) and `falsify.html`
//! (rendered from falsify.json by [`crate::report`]).

use super::search::{fresh_dir, num, CsvLog, Interrupted, Problem};
use crate::backend::Backend;
use crate::engine::Engine;
pub use crate::output::search::{FalsifyReport, SearchSummary, BEST_DIR};
use crate::rare::cmaes::{self, Evaluated, SearchOptions, SearchResult};
use crate::rare::{space, Event, RareInputError};
use crate::sim::Outcome;
use crate::study::Study;
use anyhow::{Context, Result};
use polars::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Options of `auvmc falsify`.
#[derive(Debug, Clone)]
pub struct FalsifyOptions {
    pub controller: Option<String>,
    pub event: Event,
    pub search: SearchOptions,
    pub out: PathBuf,
    /// Also run random search on the same budget and seed.
    pub baseline: bool,
    pub interrupt: Arc<AtomicBool>,
}

pub fn check_falsify(study: &Study, opts: &FalsifyOptions) -> Result<(), RareInputError> {
    Problem::new(study, opts.controller.as_deref(), opts.event)?;
    if opts.search.budget == 0 {
        return Err(RareInputError::new(
            "--budget 0 leaves nothing to evaluate",
            Some("e.g. --budget 2000 (simulations)"),
        ));
    }
    if opts.search.population < 2 {
        return Err(RareInputError::new(
            format!(
                "--population {} is too small for CMA-ES",
                opts.search.population
            ),
            Some("at least 2; a GPU batch is typically 256 or more"),
        ));
    }
    if !(opts.search.z_box > 0.0 && opts.search.z_box <= space::Z_MAX) {
        return Err(RareInputError::new(
            format!(
                "--z-box {} must lie in (0, {}]",
                opts.search.z_box,
                space::Z_MAX
            ),
            Some("the box half-width in standard deviations, e.g. 5"),
        ));
    }
    Ok(())
}

/// Runs the falsification search (and the random-search baseline) and writes `falsify.csv` (as it
/// goes), `falsify.parquet`, `falsify.json` and the pinned study of the best point (`best/`).
pub fn falsify(
    study: &Study,
    backend: &dyn Backend,
    opts: &FalsifyOptions,
) -> Result<FalsifyReport> {
    let t0 = std::time::Instant::now();
    check_falsify(study, opts)?;
    let problem = Problem::new(study, opts.controller.as_deref(), opts.event)?;
    fresh_dir(&opts.out)?;
    let names = problem.names();
    let mut header = ["method", "evaluation", "generation", "restart"]
        .map(String::from)
        .to_vec();
    header.extend(names.iter().map(|n| format!("z:{n}")));
    header.extend(names.iter().cloned());
    header.extend(["status", "score", "margin", "event_time_s"].map(String::from));
    let csv_path = opts.out.join("falsify.csv");
    let mut log = CsvLog::create(&csv_path, &header)?;
    let mut engine = Engine::new(backend, false).with_interrupt(opts.interrupt.clone());
    let mut table: Vec<(String, Evaluated, Vec<f64>, Outcome)> = Vec::new();

    let mut run_one = |method: &str,
                       table: &mut Vec<(String, Evaluated, Vec<f64>, Outcome)>|
     -> Result<SearchResult> {
        // The batch just integrated, handed from `f` to `rec` (which the search calls next).
        let pending = std::cell::RefCell::new(Vec::<(Vec<f64>, Outcome)>::new());
        let f = |zs: &[Vec<f64>]| -> Result<Vec<f64>> {
            if engine.interrupted() {
                return Err(anyhow::Error::new(Interrupted(
                    csv_path.display().to_string(),
                )));
            }
            let ev = problem.evaluate(&mut engine, zs)?;
            let scores = ev.iter().map(|(_, o)| problem.score(o)).collect();
            *pending.borrow_mut() = ev;
            Ok(scores)
        };
        let rec = |evs: &[Evaluated]| -> Result<()> {
            let batch = pending.take();
            let mut rows = Vec::with_capacity(evs.len());
            for (e, (values, o)) in evs.iter().zip(batch) {
                let mut row = vec![
                    method.to_string(),
                    (e.index + 1).to_string(),
                    e.generation.to_string(),
                    e.restart.to_string(),
                ];
                row.extend(e.z.iter().map(|&x| num(x)));
                row.extend(values.iter().map(|&x| num(x)));
                row.push(o.status.name().to_string());
                row.push(num(e.score));
                row.push(num(o.margin()));
                row.push(o.event_time_s.map(num).unwrap_or_default());
                rows.push(row);
                table.push((method.to_string(), e.clone(), values, o));
            }
            log.rows(&rows)
        };
        if method == "cmaes" {
            cmaes::cmaes(problem.dim(), &opts.search, f, rec)
        } else {
            cmaes::random_search(problem.dim(), &opts.search, f, rec)
        }
    };
    let c = run_one("cmaes", &mut table)?;
    let r = if opts.baseline {
        Some(run_one("random", &mut table)?)
    } else {
        None
    };
    let summary = |method: &str, res: &SearchResult, pin: Option<&str>| -> Result<SearchSummary> {
        let (_, e, values, o) = table
            .iter()
            .find(|(m, e, _, _)| m == method && e.index == res.best.index)
            .context("the best point is in the table")?;
        Ok(SearchSummary {
            method: method.to_string(),
            evaluations: res.evaluations,
            generations: res.generations,
            restarts: res.restarts,
            first_failure: res.first_failure,
            best: problem.report_point(&e.z, values, o, pin.map(|n| (opts.out.as_path(), n)))?,
            best_score_per_generation: res.best_per_generation.clone(),
            on_edge: crate::output::search::on_edge(&names, &e.z, opts.search.z_box),
        })
    };
    let cm = summary("cmaes", &c, Some("best"))?;
    let rs = match &r {
        Some(r) => Some(summary("random", r, None)?),
        None => None,
    };
    write_falsify_parquet(&opts.out.join("falsify.parquet"), &names, &table)?;
    let report = FalsifyReport {
        study: study.name.clone(),
        source: study.source_name.clone(),
        controller: problem.controller_name().to_string(),
        event: opts.event,
        seed: opts.search.seed,
        budget: opts.search.budget,
        population: opts.search.population,
        z_box: opts.search.z_box,
        quantities: names,
        cmaes: cm,
        random_search: rs,
        backend: backend.name().to_string(),
        device: backend.device(),
        backend_events: engine.events.clone(),
        wall_s: t0.elapsed().as_secs_f64(),
    };
    let json = serde_json::to_string_pretty(&report).context("falsify.json")?;
    crate::output::atomic_write(&opts.out.join("falsify.json"), json.as_bytes())?;
    crate::report::search_page::write_falsify_page(&opts.out)?;
    Ok(report)
}

fn write_falsify_parquet(
    path: &Path,
    names: &[String],
    table: &[(String, Evaluated, Vec<f64>, Outcome)],
) -> Result<()> {
    let mut cols = vec![
        Column::new(
            "method".into(),
            table.iter().map(|t| t.0.as_str()).collect::<Vec<_>>(),
        ),
        Column::new(
            "evaluation".into(),
            table
                .iter()
                .map(|t| t.1.index as u32 + 1)
                .collect::<Vec<u32>>(),
        ),
        Column::new(
            "generation".into(),
            table
                .iter()
                .map(|t| t.1.generation as u32)
                .collect::<Vec<u32>>(),
        ),
        Column::new(
            "restart".into(),
            table
                .iter()
                .map(|t| t.1.restart as u32)
                .collect::<Vec<u32>>(),
        ),
    ];
    for (j, n) in names.iter().enumerate() {
        cols.push(Column::new(
            format!("z:{n}").into(),
            table.iter().map(|t| t.1.z[j]).collect::<Vec<f64>>(),
        ));
    }
    for (j, n) in names.iter().enumerate() {
        cols.push(Column::new(
            n.as_str().into(),
            table.iter().map(|t| t.2[j]).collect::<Vec<f64>>(),
        ));
    }
    cols.push(Column::new(
        "status".into(),
        table.iter().map(|t| t.3.status.name()).collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "score".into(),
        table.iter().map(|t| t.1.score).collect::<Vec<f64>>(),
    ));
    cols.push(Column::new(
        "margin".into(),
        table.iter().map(|t| t.3.margin()).collect::<Vec<f64>>(),
    ));
    cols.push(Column::new(
        "event_time_s".into(),
        table
            .iter()
            .map(|t| t.3.event_time_s)
            .collect::<Vec<Option<f64>>>(),
    ));
    let df = anyhow::Context::context(DataFrame::new(table.len(), cols), "falsify table")?;
    crate::output::write_parquet(path, &df)
}
