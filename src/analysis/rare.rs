//! `auvmc rare`: the probability of a failure too rare for plain Monte Carlo, by subset
//! simulation ([`crate::rare::subset`]) over the study's uncertain quantities, each batch of points
//! integrated by the evaluation engine. Writes `rare.json` (read by the report), `evaluations.csv`
//! (every point, as it is evaluated), the pinned studies of the most severe failing points
//! (`failures/NNN/`) and `rare.html` (rendered from rare.json by [`crate::report`]).

use super::search::{fresh_dir, num, CsvLog, Interrupted, Problem};
use crate::backend::Backend;
use crate::engine::Engine;
pub use crate::output::search::{RareReport, Replica};
use crate::rare::subset::{self, PlainMc, SubsetOptions, SubsetResult};
use crate::rare::{Event, RareInputError};
use crate::sim::Outcome;
use crate::study::Study;
use anyhow::{Context, Result};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Options of `auvmc rare`.
#[derive(Debug, Clone)]
pub struct RareOptions {
    pub controller: Option<String>,
    pub event: Event,
    pub subset: SubsetOptions,
    pub out: PathBuf,
    /// Failing points listed in rare.json, each with its pinned study.
    pub max_reported: usize,
    /// Independent subset simulations (seeds `seed, seed + 1, ...`) whose mean is the estimate;
    /// with 2 or more, rare.json also has the cov measured from their scatter.
    pub replicas: usize,
    pub interrupt: Arc<AtomicBool>,
}

/// Checks the options of `auvmc rare` against the study (bad input -> [`RareInputError`]).
pub fn check_rare(study: &Study, opts: &RareOptions) -> Result<(), RareInputError> {
    let p = Problem::new(study, opts.controller.as_deref(), opts.event)?;
    if opts.replicas == 0 {
        return Err(RareInputError::new(
            "--replicas 0 leaves nothing to run",
            Some("1 (the default) or more independent subset simulations"),
        ));
    }
    subset::check(&opts.subset, p.dim()).map_err(|e| {
        RareInputError::new(
            e.to_string(),
            Some("typical: --p0 0.1 --per-level 1000 (per_level * p0 chains of 1/p0 states)"),
        )
    })
}

/// Runs subset simulation on the study and writes `rare.json`, `evaluations.csv` and the pinned
/// studies of the failing points under `opts.out`.
pub fn rare(study: &Study, backend: &dyn Backend, opts: &RareOptions) -> Result<RareReport> {
    let t0 = std::time::Instant::now();
    check_rare(study, opts)?;
    let problem = Problem::new(study, opts.controller.as_deref(), opts.event)?;
    fresh_dir(&opts.out)?;
    let names = problem.names();
    let mut header = vec!["replica".to_string(), "batch".to_string()];
    header.extend(names.iter().map(|n| format!("z:{n}")));
    header.extend(names.iter().cloned());
    header.extend(["status", "score", "margin", "event_time_s"].map(String::from));
    let csv_path = opts.out.join("evaluations.csv");
    let mut log = CsvLog::create(&csv_path, &header)?;
    let mut engine = Engine::new(backend, false).with_interrupt(opts.interrupt.clone());
    let mut batch = 0usize;
    let mut failing: Vec<(Vec<f64>, Vec<f64>, Outcome)> = Vec::new();
    let mut results: Vec<SubsetResult> = Vec::new();
    for replica in 0..opts.replicas.max(1) {
        let sub = SubsetOptions {
            seed: opts.subset.seed.wrapping_add(replica as u64),
            ..opts.subset
        };
        let result: SubsetResult = subset::subset_simulation(problem.dim(), &sub, |zs| {
            if engine.interrupted() {
                return Err(anyhow::Error::new(Interrupted(
                    csv_path.display().to_string(),
                )));
            }
            let evaluated = problem.evaluate(&mut engine, zs)?;
            let mut rows = Vec::with_capacity(zs.len());
            let mut scores = Vec::with_capacity(zs.len());
            for (z, (values, o)) in zs.iter().zip(evaluated) {
                let s = problem.score(&o);
                let mut row = vec![replica.to_string(), batch.to_string()];
                row.extend(z.iter().map(|&x| num(x)));
                row.extend(values.iter().map(|&x| num(x)));
                row.push(o.status.name().to_string());
                row.push(num(s));
                row.push(num(o.margin()));
                row.push(o.event_time_s.map(num).unwrap_or_default());
                rows.push(row);
                scores.push(s);
                if s < 0.0 {
                    failing.push((z.clone(), values, o));
                }
            }
            log.rows(&rows)?;
            batch += 1;
            Ok(scores)
        })?;
        results.push(result);
    }
    let k = results.len() as f64;
    let p_mean = results.iter().map(|r| r.p).sum::<f64>() / k;
    let sd_of = |f: &dyn Fn(&SubsetResult) -> f64| {
        results
            .iter()
            .map(|r| (r.p * f(r)).powi(2))
            .sum::<f64>()
            .sqrt()
            / (k * p_mean)
    };
    let cov = sd_of(&|r| r.cov);
    let cov_au_beck = sd_of(&|r| r.cov_au_beck);
    let cov_upper = sd_of(&|r| r.cov_upper);
    let several = results.len() > 1;
    let warnings: Vec<String> = results
        .iter()
        .enumerate()
        .flat_map(|(i, r)| {
            let seed = opts.subset.seed.wrapping_add(i as u64);
            r.warnings.iter().map(move |w| {
                if several {
                    format!("seed {seed}: {w}")
                } else {
                    w.clone()
                }
            })
        })
        .collect();
    let cov_between = (results.len() >= 2).then(|| {
        let var = results.iter().map(|r| (r.p - p_mean).powi(2)).sum::<f64>() / (k - 1.0);
        (var / k).sqrt() / p_mean
    });
    let replicas: Vec<Replica> = results
        .iter()
        .enumerate()
        .map(|(i, r)| Replica {
            seed: opts.subset.seed.wrapping_add(i as u64),
            p: r.p,
            cov: r.cov,
            cov_au_beck: r.cov_au_beck,
            cov_upper: r.cov_upper,
            runs: r.runs,
            levels: r.levels.len(),
            lineages: r.lineages,
            converged: r.converged,
        })
        .collect();
    let mut all_failures: Vec<subset::Found> = Vec::new();
    for f in results.iter().flat_map(|r| r.failures.iter()) {
        if !all_failures.iter().any(|g| g.z == f.z) {
            all_failures.push(f.clone());
        }
    }
    all_failures.sort_by(|a, b| a.score.total_cmp(&b.score));
    let bound = (!results.iter().all(|r| r.converged)).then(|| {
        let levels: Vec<&[subset::Level]> = results.iter().map(|r| r.levels.as_slice()).collect();
        crate::output::search::RareBound::of(&levels, study.requirements.confidence)
    });
    // No failing point reached: 0 is no estimate (the bound says what the runs support).
    let p_mean = if bound.is_some() && p_mean == 0.0 {
        f64::NAN
    } else {
        p_mean
    };
    let mut result = results.swap_remove(0);
    let runs_total = replicas.iter().map(|r| r.runs).sum::<usize>();
    let converged = replicas.iter().all(|r| r.converged);
    result.failures = all_failures;
    // The reported failures: the last levels', most severe first.
    let mut reported = Vec::new();
    for (k, f) in result.failures.iter().take(opts.max_reported).enumerate() {
        if let Some((z, values, o)) = failing.iter().find(|(z, _, _)| *z == f.z) {
            let name = format!("failures/{:03}", k + 1);
            reported.push(problem.report_point(z, values, o, Some((&opts.out, &name)))?);
        }
    }
    let thresholds = result
        .levels
        .iter()
        .filter(|l| l.threshold != 0.0 || !result.converged)
        .map(|l| l.threshold)
        .collect::<Vec<_>>();
    let report = RareReport {
        study: study.name.clone(),
        source: study.source_name.clone(),
        controller: problem.controller_name().to_string(),
        event: opts.event,
        seed: opts.subset.seed,
        p0: opts.subset.p0,
        per_level: opts.subset.per_level,
        quantities: names,
        p: p_mean,
        cov,
        cov_au_beck,
        cov_upper,
        lineages: result.lineages,
        warnings,
        cov_between_replicas: cov_between,
        runs: runs_total,
        converged,
        bound,
        thresholds,
        plain_mc: PlainMc::at(runs_total, p_mean, cov),
        replicas,
        failures_found: result.failures.len(),
        failures: reported,
        levels: result.levels,
        backend: backend.name().to_string(),
        device: backend.device(),
        backend_events: engine.events.clone(),
        wall_s: t0.elapsed().as_secs_f64(),
    };
    let json = serde_json::to_string_pretty(&report).context("rare.json")?;
    crate::output::atomic_write(&opts.out.join("rare.json"), json.as_bytes())?;
    crate::report::search_page::write_rare_page(&opts.out)?;
    Ok(report)
}
