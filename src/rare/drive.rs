//! `auvmc rare` and `auvmc falsify` on a study: the batch function that maps standard-normal
//! points to instances of the study, integrates them on a backend (the same backends and
//! recovery rules as `auvmc run`, [`crate::run::Resilient`]) and scores them ([`super::score`]);
//! and the files the commands write.
//!
//! Every evaluated point is appended to `evaluations.csv` (rare) or `falsify.csv` (falsify) as
//! soon as its batch is integrated, so an interrupted search loses nothing evaluated.
//!
//! **Reproducing a point.** A point of the search is in general not a sample of the study, so
//! each reported point gets a *pinned study* `DIR/<name>/study.resolved.toml`: the study with
//! `samples = 2`, Monte Carlo design, and every uncertain quantity replaced by a uniform
//! distribution `[low, low + D]` (`D` = 2^24 ulp of the value, a relative width of about 4e-9)
//! placed so that sample 1 draws exactly the point's value (`low + D u = value` in floating
//! point, `u` being sample 1's own probability under the study seed); a quantity at its nominal
//! value becomes `fixed`. The controllers keep the study's nominal model. Sample 1 is the point,
//! bit for bit: `auvmc replay DIR/<name> --sample 1 --controller C` replays it (the folder reads as
//! a run directory), and `auvmc run DIR/<name>/study.resolved.toml` runs it (sample 0 is the
//! nominal instance). The searches integrate every point as sample 1, so the Gauss-Markov current
//! (keyed by the sample index) is sample 1's in every evaluation and in the replay.

use super::cmaes::{self, Evaluated, SearchOptions, SearchResult};
use super::subset::{self, PlainMc, SubsetOptions, SubsetResult};
use super::{score, space, Event, RareInputError};
use crate::backend::Backend;
use crate::replay::shell_quote;
use crate::run::Resilient;
use crate::sim::{Instance, Outcome, Setup};
use crate::study::{Design, Distribution, QuantityRef, Study};
use anyhow::{Context, Result};
use polars::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The sample index every searched point is integrated as (and replayed as).
pub const POINT_SAMPLE: u32 = 1;

/// Interrupted (Ctrl-C) between two batches; what was evaluated is on disk.
#[derive(Debug, thiserror::Error)]
#[error("interrupted (every evaluated point is in {0})")]
pub struct Interrupted(pub String);

/// One uncertain quantity of the search space.
#[derive(Debug, Clone)]
struct Coord {
    name: String,
    nominal: f64,
    dist: Distribution,
    quantity: QuantityRef,
    /// Index in `study.quantities`.
    index: usize,
}

/// A study, a controller and an event as a batch function of standard-normal points.
pub struct Problem<'s> {
    pub study: &'s Study,
    pub controller: usize,
    pub event: Event,
    setup: Setup<f64>,
    coords: Vec<Coord>,
}

impl<'s> Problem<'s> {
    /// `controller`: a name of the study (default: the first the requirements name, else the
    /// first controller).
    pub fn new(
        study: &'s Study,
        controller: Option<&str>,
        event: Event,
    ) -> Result<Self, RareInputError> {
        let names: Vec<&str> = study.controllers.iter().map(|c| c.name.as_str()).collect();
        let name = controller
            .map(str::to_string)
            .or_else(|| study.requirements.controllers.first().cloned())
            .unwrap_or_else(|| names[0].to_string());
        let Some(c) = study.controller_index(&name) else {
            return Err(RareInputError::new(
                format!("no controller {name:?} in the study"),
                Some(&format!("--controller is one of: {}", names.join(", "))),
            ));
        };
        let coords: Vec<Coord> = study
            .quantities
            .iter()
            .enumerate()
            .filter(|(_, q)| !matches!(q.dist, Distribution::Fixed { .. }))
            .filter_map(|(i, q)| {
                Some(Coord {
                    name: q.name.clone(),
                    nominal: q.nominal,
                    dist: q.dist,
                    quantity: q.quantity_ref()?,
                    index: i,
                })
            })
            .collect();
        if coords.is_empty() {
            return Err(RareInputError::new(
                format!("{} has no uncertain quantity to search over", study.source_name),
                Some("add an [uncertainty] entry, e.g. \"vehicle.m11\" = { dist = \"uniform_pct\", pct = 2 }"),
            ));
        }
        Ok(Problem {
            study,
            controller: c,
            event,
            setup: study.setup(c),
            coords,
        })
    }

    pub fn controller_name(&self) -> &str {
        &self.study.controllers[self.controller].name
    }

    /// Dimension of the search space (the uncertain quantities).
    pub fn dim(&self) -> usize {
        self.coords.len()
    }

    pub fn names(&self) -> Vec<String> {
        self.coords.iter().map(|c| c.name.clone()).collect()
    }

    /// The quantities' values at point `z`.
    pub fn values(&self, z: &[f64]) -> Vec<f64> {
        self.coords
            .iter()
            .zip(z)
            .map(|(c, &zj)| space::value_at_z(&c.dist, c.nominal, zj))
            .collect()
    }

    /// The instance with these values (sample [`POINT_SAMPLE`]).
    pub fn instance(&self, values: &[f64]) -> Instance<f64> {
        let mut inst = self.study.nominal_instance();
        inst.sample = POINT_SAMPLE;
        for (c, &v) in self.coords.iter().zip(values) {
            c.quantity.set(&mut inst, v);
        }
        inst
    }

    /// Integrates a batch of points: their values and outcomes.
    pub fn evaluate(
        &self,
        backend: &mut Resilient,
        zs: &[Vec<f64>],
    ) -> Result<Vec<(Vec<f64>, Outcome)>> {
        let values: Vec<Vec<f64>> = zs.iter().map(|z| self.values(z)).collect();
        let instances: Vec<_> = values.iter().map(|v| self.instance(v)).collect();
        let res = backend
            .run(&self.setup, &instances, &[])
            .context("integrating a batch of search points")?;
        Ok(values.into_iter().zip(res.outcomes).collect())
    }

    pub fn score(&self, o: &Outcome) -> f64 {
        score(o, self.event, &super::score::Scale::of(self.study))
    }

    /// The pinned study whose sample 1 is the point with these values (module documentation).
    /// Checked: the study validates, and its sample 1, read back from the TOML, has exactly
    /// these values.
    pub fn pinned_study(&self, values: &[f64], name: &str) -> Result<Study> {
        let mut s = self.study.clone();
        s.name = name.to_string();
        s.samples = 2;
        s.design = Design::MonteCarlo;
        s.output.trace_samples = vec![0, POINT_SAMPLE];
        // No pass/fail criteria: a two-sample run demonstrates nothing.
        s.requirements.max_p_leave_funnel = None;
        s.requirements.max_p_breach_or_diverge = None;
        s.requirements.max_settling_p95_s = [None; 3];
        s.requirements.controllers = Vec::new();
        let sampler = s.sampler();
        for (c, &v) in self.coords.iter().zip(values) {
            let q = &mut s.quantities[c.index];
            q.dist = if v == q.nominal {
                Distribution::Fixed { value: v }
            } else {
                pin(v, sampler.unit(POINT_SAMPLE, c.index))
            };
        }
        let text = s.resolved_toml();
        let back = crate::study::parse_study(&text, &format!("{name}/study.resolved.toml"))
            .context("the pinned study does not validate")?;
        let got = back.sampler().draw(&back, POINT_SAMPLE).values;
        for (c, &v) in self.coords.iter().zip(values) {
            let g = got[c.index];
            if g != v {
                anyhow::bail!("the pinned study draws {} = {g:e}, not {v:e}", c.name);
            }
        }
        Ok(back)
    }
}

/// `Uniform { low, high }` whose quantile at `u` is exactly `v` (`low + (high - low) u == v`).
fn pin(v: f64, u: f64) -> Distribution {
    let ulp = if v == 0.0 {
        f64::MIN_POSITIVE
    } else {
        let b = v.abs();
        f64::from_bits(b.to_bits() + 1) - b
    };
    // D = 2^24 ulp: D u is exact (u has 24 significant bits) and a multiple of ulp(v).
    let d = if v == 0.0 {
        2f64.powi(-30)
    } else {
        ulp * 16_777_216.0
    };
    let mut low = v - d * u;
    for _ in 0..64 {
        let high = low + d;
        let got = low + (high - low) * u;
        if got == v {
            return Distribution::Uniform { low, high };
        }
        // Nudge low by one ulp towards the target.
        low = if got < v {
            f64::from_bits(
                low.to_bits()
                    .wrapping_add(if low >= 0.0 { 1 } else { u64::MAX }),
            )
        } else {
            f64::from_bits(
                low.to_bits()
                    .wrapping_add(if low >= 0.0 { u64::MAX } else { 1 }),
            )
        };
    }
    Distribution::Uniform { low, high: low + d }
}

/// Appends rows to a CSV file, flushed after every batch.
struct CsvLog {
    file: std::io::BufWriter<std::fs::File>,
    path: PathBuf,
}

impl CsvLog {
    fn create(path: &Path, header: &[String]) -> Result<Self> {
        let f =
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut log = CsvLog {
            file: std::io::BufWriter::new(f),
            path: path.to_path_buf(),
        };
        writeln!(log.file, "{}", header.join(","))?;
        log.file.flush()?;
        Ok(log)
    }

    fn rows(&mut self, rows: &[Vec<String>]) -> Result<()> {
        for r in rows {
            writeln!(self.file, "{}", r.join(","))?;
        }
        self.file
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

fn fresh_dir(out: &Path) -> Result<()> {
    if out.exists() && std::fs::read_dir(out)?.next().is_some() {
        return Err(RareInputError::new(
            format!("{} exists and is not empty", out.display()),
            Some("--out names a new or empty directory"),
        )
        .into());
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))
}

fn num(x: f64) -> String {
    format!("{x:e}")
}

/// A failing (or best) point as reported.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct PointReport {
    /// Quantity name -> value.
    pub values: std::collections::BTreeMap<String, f64>,
    /// The standard-normal coordinates.
    pub z: Vec<f64>,
    #[serde(deserialize_with = "super::nan_if_null")]
    pub score: f64,
    pub status: String,
    /// Time [s] the run stopped early, if it did.
    pub event_time_s: Option<f64>,
    /// The pinned study folder (when written), and the commands that reproduce the point.
    pub pinned: Option<String>,
    pub replay: Option<String>,
    pub run: Option<String>,
}

impl Problem<'_> {
    fn report_point(
        &self,
        z: &[f64],
        values: &[f64],
        o: &Outcome,
        pinned_dir: Option<(&Path, &str)>,
    ) -> Result<PointReport> {
        let mut rep = PointReport {
            values: self
                .names()
                .into_iter()
                .zip(values.iter().copied())
                .collect(),
            z: z.to_vec(),
            score: self.score(o),
            status: o.status.name().to_string(),
            event_time_s: o.event_time_s,
            pinned: None,
            replay: None,
            run: None,
        };
        if let Some((parent, name)) = pinned_dir {
            let dir = parent.join(name);
            match self.pinned_study(values, name) {
                Ok(s) => {
                    std::fs::create_dir_all(&dir)?;
                    crate::output::atomic_write(
                        &dir.join(crate::output::run_dir::STUDY_RESOLVED),
                        s.resolved_toml().as_bytes(),
                    )?;
                    let d = shell_quote(&dir.display().to_string());
                    let c = shell_quote(self.controller_name());
                    rep.pinned = Some(dir.display().to_string());
                    rep.replay = Some(format!(
                        "auvmc replay {d} --sample {POINT_SAMPLE} --controller {c}"
                    ));
                    rep.run = Some(format!(
                        "auvmc run {d}/{} --out {d}/run",
                        crate::output::run_dir::STUDY_RESOLVED
                    ));
                }
                Err(e) => eprintln!("warning: no pinned study for {name}: {e:#}"),
            }
        }
        Ok(rep)
    }
}

/// What `auvmc rare` writes in rare.json.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct RareReport {
    pub study: String,
    pub source: String,
    pub controller: String,
    pub event: Event,
    pub seed: u64,
    pub p0: f64,
    pub per_level: usize,
    pub quantities: Vec<String>,
    /// The estimate of P(event).
    #[serde(deserialize_with = "super::nan_if_null")]
    pub p: f64,
    /// Its coefficient of variation, from the lineages of the levels (`rare::subset`: it sees
    /// the correlation along the chains, between chains of common descent and between levels).
    #[serde(deserialize_with = "super::nan_if_null")]
    pub cov: f64,
    /// Au and Beck's cov (levels uncorrelated), measured below the real scatter.
    #[serde(deserialize_with = "super::nan_if_null")]
    pub cov_au_beck: f64,
    /// Au and Beck's with fully correlated levels (an upper bound).
    #[serde(deserialize_with = "super::nan_if_null")]
    pub cov_upper: f64,
    /// Distinct level-0 ancestors of the first replica's last level (the clusters `cov` is
    /// estimated from).
    pub lineages: usize,
    /// What makes the estimate or its cov doubtful (every replica's, prefixed by its seed when
    /// there are several): low Metropolis acceptance, thresholds tied by a plateau of the score,
    /// few lineages, no convergence. Empty when nothing is.
    pub warnings: Vec<String>,
    /// With `--replicas 2` or more: the cov of the mean measured from the replicas' scatter
    /// (`sd / sqrt(replicas) / mean`), which sees what the Au-Beck formula does not.
    pub cov_between_replicas: Option<f64>,
    /// Simulations used (all replicas).
    pub runs: usize,
    /// Whether the last level of every replica reached the failure domain.
    pub converged: bool,
    /// Every replica; `p`, `cov` and `cov_upper` above are those of their mean.
    pub replicas: Vec<Replica>,
    /// The levels and thresholds of the first replica.
    pub levels: Vec<subset::Level>,
    /// The thresholds of the intermediate levels, in order (score units).
    pub thresholds: Vec<f64>,
    /// Plain Monte Carlo at the same number of runs and this p.
    pub plain_mc: PlainMc,
    /// Distinct failing points of the last level.
    pub failures_found: usize,
    /// The most severe failing points (lowest score first); the first `pinned` have a pinned
    /// study that reproduces them.
    pub failures: Vec<PointReport>,
    pub backend: String,
    pub device: String,
    /// What the backend's recovery did (a batch split to fit the device, the move to the CPU
    /// reference path after a device failure), in order, also said on stderr; empty when every
    /// batch ran on `backend` as asked.
    #[serde(default)]
    pub backend_events: Vec<String>,
    pub wall_s: f64,
}

/// One independent subset simulation of `auvmc rare --replicas K`.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Replica {
    pub seed: u64,
    #[serde(deserialize_with = "super::nan_if_null")]
    pub p: f64,
    #[serde(deserialize_with = "super::nan_if_null")]
    pub cov: f64,
    #[serde(deserialize_with = "super::nan_if_null")]
    pub cov_au_beck: f64,
    #[serde(deserialize_with = "super::nan_if_null")]
    pub cov_upper: f64,
    pub runs: usize,
    pub levels: usize,
    pub lineages: usize,
    pub converged: bool,
}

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
    let mut resilient = Resilient::new(backend, false);
    let mut batch = 0usize;
    let mut failing: Vec<(Vec<f64>, Vec<f64>, Outcome)> = Vec::new();
    let mut results: Vec<SubsetResult> = Vec::new();
    for replica in 0..opts.replicas.max(1) {
        let sub = SubsetOptions {
            seed: opts.subset.seed.wrapping_add(replica as u64),
            ..opts.subset
        };
        let result: SubsetResult = subset::subset_simulation(problem.dim(), &sub, |zs| {
            if opts.interrupt.load(Ordering::SeqCst) {
                return Err(anyhow::Error::new(Interrupted(
                    csv_path.display().to_string(),
                )));
            }
            let evaluated = problem.evaluate(&mut resilient, zs)?;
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
        thresholds,
        plain_mc: PlainMc::at(runs_total, p_mean, cov),
        replicas,
        failures_found: result.failures.len(),
        failures: reported,
        levels: result.levels,
        backend: backend.name().to_string(),
        device: backend.device(),
        backend_events: resilient.events.clone(),
        wall_s: t0.elapsed().as_secs_f64(),
    };
    let json = serde_json::to_string_pretty(&report).context("rare.json")?;
    crate::output::atomic_write(&opts.out.join("rare.json"), json.as_bytes())?;
    crate::output::atomic_write(
        &opts.out.join("rare.html"),
        super::html::rare_page(&report).as_bytes(),
    )?;
    Ok(report)
}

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

/// One search's summary in falsify.json.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct SearchSummary {
    pub method: String,
    pub evaluations: usize,
    pub generations: usize,
    pub restarts: usize,
    /// Simulations up to and including the first failing one.
    pub first_failure: Option<usize>,
    pub best: PointReport,
    pub best_score_per_generation: Vec<f64>,
}

/// What `auvmc falsify` writes in falsify.json.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct FalsifyReport {
    pub study: String,
    pub source: String,
    pub controller: String,
    pub event: Event,
    pub seed: u64,
    pub budget: usize,
    pub population: usize,
    pub z_box: f64,
    pub quantities: Vec<String>,
    pub cmaes: SearchSummary,
    pub random_search: Option<SearchSummary>,
    pub backend: String,
    pub device: String,
    /// What the backend's recovery did (a batch split to fit the device, the move to the CPU
    /// reference path after a device failure), in order, also said on stderr; empty when every
    /// batch ran on `backend` as asked.
    #[serde(default)]
    pub backend_events: Vec<String>,
    pub wall_s: f64,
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
    let mut resilient = Resilient::new(backend, false);
    let mut table: Vec<(String, Evaluated, Vec<f64>, Outcome)> = Vec::new();

    let mut run_one = |method: &str,
                       table: &mut Vec<(String, Evaluated, Vec<f64>, Outcome)>|
     -> Result<SearchResult> {
        // The batch just integrated, handed from `f` to `rec` (which the search calls next).
        let pending = std::cell::RefCell::new(Vec::<(Vec<f64>, Outcome)>::new());
        let f = |zs: &[Vec<f64>]| -> Result<Vec<f64>> {
            if opts.interrupt.load(Ordering::SeqCst) {
                return Err(anyhow::Error::new(Interrupted(
                    csv_path.display().to_string(),
                )));
            }
            let ev = problem.evaluate(&mut resilient, zs)?;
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
        backend_events: resilient.events.clone(),
        wall_s: t0.elapsed().as_secs_f64(),
    };
    let json = serde_json::to_string_pretty(&report).context("falsify.json")?;
    crate::output::atomic_write(&opts.out.join("falsify.json"), json.as_bytes())?;
    // The counterexample replayed from its pinned study, for the page.
    let trace = report.cmaes.best.pinned.as_ref().and_then(|d| {
        crate::report::sections::search::replay_pinned(Path::new(d), &report.controller).ok()
    });
    crate::output::atomic_write(
        &opts.out.join("falsify.html"),
        super::html::falsify_page(&report, trace.as_deref()).as_bytes(),
    )?;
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
