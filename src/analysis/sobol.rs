//! `auvmc sobol`: Sobol' indices of a study's uncertain quantities, by evaluating a Saltelli
//! design ([`crate::stats::sobol`]) through a backend, per controller.
//!
//! Design point `r` (unit coordinates `u`) becomes an instance as the sampler makes one:
//! `value_q = quantile_q(nominal_q, u_q)` for every uncertain quantity, in study order. Every point
//! has the same instance index ([`SOBOL_SAMPLE`]), so the per-sample noise streams (Gauss-Markov
//! disturbances, sensor noise) are the same in every run: the output is a function of the
//! quantities alone, as the estimators assume.
//!
//! Metrics ([`SOBOL_METRICS`]), each defined for every run (a run that fails is an outcome):
//! `failed` (1 when the status is not `ok`, else 0), `margin` (as measured; a non-finite margin
//! counts as the smallest finite margin of the design), `settle_<ch>_s` (a run that did not settle
//! or stopped counts as settling at the horizon).

use crate::backend::Backend;
use crate::engine::Engine;
use crate::output::{atomic_write, write_parquet};
use crate::sim::{Instance, Outcome, Status};
use crate::stats::sobol::{estimate, Saltelli};
use crate::study::Study;
use anyhow::{Context, Result};
use polars::prelude::*;
use std::path::{Path, PathBuf};

/// The instance index of every design point.
pub const SOBOL_SAMPLE: u32 = 1;
/// The metrics whose indices are estimated.
pub const SOBOL_METRICS: [&str; 5] = [
    "failed",
    "margin",
    "settle_rho_s",
    "settle_theta_s",
    "settle_psi_s",
];
/// Bootstrap resamples of the intervals.
pub const N_BOOT: usize = 200;
pub use crate::output::SOBOL_FILE;
/// Instances per backend call.
const BATCH: usize = 4096;

/// What `auvmc sobol` did.
#[derive(Debug)]
pub struct SobolRun {
    pub dir: PathBuf,
    /// Runs integrated (`n_base (d + 2)` per controller).
    pub runs: usize,
    pub table: DataFrame,
}

/// Runs of the design of `study` with `n_base` rows: `n_base (d + 2)` per controller.
pub fn cost(study: &Study, n_base: u64) -> u64 {
    n_base * (study.quantities.len() as u64 + 2) * study.controllers.len() as u64
}

/// The instance of unit point `u` (one coordinate per uncertain quantity, in study order).
pub fn instance_at(study: &Study, u: &[f64]) -> Instance<f64> {
    let mut inst = study.nominal_instance();
    inst.sample = SOBOL_SAMPLE;
    for (q, &x) in study.quantities.iter().zip(u) {
        let v = q.dist.quantile(q.nominal, x);
        if let Some(r) = q.quantity_ref() {
            r.set(&mut inst, v);
        }
    }
    inst
}

/// The metric values of the design's outcomes, one vector per [`SOBOL_METRICS`] entry.
pub fn metric_values(outcomes: &[Outcome], horizon_s: f64) -> Vec<Vec<f64>> {
    let failed = outcomes
        .iter()
        .map(|o| f64::from(u8::from(o.status != Status::Ok)))
        .collect();
    let floor = outcomes
        .iter()
        .map(Outcome::margin)
        .filter(|m| m.is_finite())
        .fold(f64::INFINITY, f64::min);
    let margin = outcomes
        .iter()
        .map(|o| {
            let m = o.margin();
            if m.is_finite() {
                m
            } else if floor.is_finite() {
                floor
            } else {
                0.0
            }
        })
        .collect();
    let mut v = vec![failed, margin];
    for ch in 0..3 {
        v.push(
            outcomes
                .iter()
                .map(|o| o.channels[ch].settling_time_s.unwrap_or(horizon_s))
                .collect(),
        );
    }
    v
}

/// Evaluates the Saltelli design of `study` with `n_base` rows on `backend` for every
/// controller, estimates the indices and writes `out/sobol.parquet` (and
/// `out/study.resolved.toml` when `out` has none). Columns: `controller`, `quantity`, `metric`,
/// `S1`, `S1_lo`, `S1_hi`, `ST`, `ST_lo`, `ST_hi` (null when the metric is constant over the
/// design), `S1_half`, `ST_half` (from the first half of the design: the convergence check),
/// `n_base`.
pub fn run_sobol(
    study: &Study,
    backend: &dyn Backend,
    n_base: u64,
    out: &Path,
    quiet: bool,
) -> Result<SobolRun> {
    // A run directory of the same study may take the indices (its report then shows them).
    let resolved = out.join(crate::output::run_dir::STUDY_RESOLVED);
    if resolved.exists() {
        crate::analysis::run::resume_study(out, study, Path::new(&study.source_name))?;
    }
    let d = study.quantities.len();
    let design = Saltelli::new(n_base, d, study.seed)
        .with_context(|| format!("a Saltelli design of {d} quantities"))?;
    let instances: Vec<Instance<f64>> = (0..design.runs())
        .map(|r| instance_at(study, &design.point(r)))
        .collect();
    let mut engine = Engine::new(backend, quiet);
    let (mut c_col, mut q_col, mut m_col) = (Vec::new(), Vec::new(), Vec::new());
    let mut vals: [Vec<Option<f64>>; 8] = Default::default();
    let mut runs = 0;
    for (c, nc) in study.controllers.iter().enumerate() {
        let setup = study.setup(c);
        let mut outcomes = Vec::with_capacity(instances.len());
        for chunk in instances.chunks(BATCH) {
            let res = engine
                .evaluate(&setup, chunk, &[])
                .with_context(|| format!("integrating the Sobol design of {}", nc.name))?;
            outcomes.extend(res.outcomes);
        }
        runs += outcomes.len();
        let metrics = metric_values(&outcomes, study.horizon_s);
        for (m, y) in SOBOL_METRICS.iter().zip(&metrics) {
            let est = estimate(
                y,
                n_base as usize,
                d,
                N_BOOT,
                study.requirements.confidence,
                study.seed,
            );
            for (k, q) in study.quantities.iter().enumerate() {
                c_col.push(nc.name.clone());
                q_col.push(q.name.clone());
                m_col.push(m.to_string());
                let e = est.as_ref().map(|v| &v[k]);
                let row = [
                    e.map(|e| e.s1),
                    e.map(|e| e.s1_lo),
                    e.map(|e| e.s1_hi),
                    e.map(|e| e.st),
                    e.map(|e| e.st_lo),
                    e.map(|e| e.st_hi),
                    e.and_then(|e| e.s1_half),
                    e.and_then(|e| e.st_half),
                ];
                for (col, v) in vals.iter_mut().zip(row) {
                    col.push(v);
                }
            }
        }
    }
    let names = [
        "S1", "S1_lo", "S1_hi", "ST", "ST_lo", "ST_hi", "S1_half", "ST_half",
    ];
    let h = c_col.len();
    let mut cols = vec![
        Column::new("controller".into(), c_col),
        Column::new("quantity".into(), q_col),
        Column::new("metric".into(), m_col),
    ];
    for (name, v) in names.iter().zip(vals) {
        cols.push(Column::new((*name).into(), v));
    }
    cols.push(Column::new("n_base".into(), vec![n_base; h]));
    let table = DataFrame::new(h, cols)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    write_parquet(&out.join(SOBOL_FILE), &table)?;
    if !resolved.exists() {
        atomic_write(&resolved, study.resolved_toml().as_bytes())?;
    }
    Ok(SobolRun {
        dir: out.to_path_buf(),
        runs,
        table,
    })
}

/// `[sensitivity] method = "sobol"` in `auvmc run`: the Saltelli design of `study` (its
/// `n_base`) evaluated into the finished run directory `dir` (`sobol.parquet`), then the run's
/// `report.html` made again from the directory, which then shows the indices.
pub fn add_to_run(
    study: &Study,
    backend: &dyn Backend,
    dir: &Path,
    quiet: bool,
) -> Result<SobolRun> {
    let res = run_sobol(study, backend, study.sensitivity.n_base, dir, quiet)?;
    if let Err(e) = crate::report::render(dir) {
        eprintln!(
            "warning: report.html not written: {e:#} (retry with: auvmc report {})",
            dir.display()
        );
    }
    Ok(res)
}
