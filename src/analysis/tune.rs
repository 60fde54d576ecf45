//! `auvmc tune`: gains (any keys of `[tune] params`) for which the study's requirement holds
//! under its uncertainty, found by a batched CMA-ES on common random numbers and then validated
//! on fresh samples.
//!
//! **The search.** Each tuned key's range is the interval `[-1, 1]` of one coordinate `z`
//! (`t = (z + 1)/2` of the range, in the logarithm on a log scale), and the CMA-ES of
//! [`crate::rare::cmaes`] (population `[tune] population`, initial step [`SIGMA0`], started at the
//! middle of every range, restarted when it stalls) minimises a candidate's *fitness* over that
//! box, one generation per batch of the evaluation engine, until `budget` candidates are judged.
//! Every candidate is judged on the same training samples (samples `0 .. samples` of the study's
//! seed): the objective is a deterministic function of the values, and two candidates are
//! compared without sampling noise.
//!
//! **Fitness** ([`judge`]). For a probability objective, `n_fail + g`: the training runs with the
//! event, then the graded score `g = mean_i (1 - s_i)/2` in `[0, 1)` of the runs' scores `s_i`
//! ([`crate::rare::score`]: below 0 exactly for a run with the event, graded by how early a run
//! stopped or how far it left its funnels, and for a passing run by its funnel margins and input
//! effort). Since `g < 1` whenever one run passes, the count decides first and `g` breaks ties; where
//! every run fails the count is flat at `n` and `g` alone gives the search a slope (a candidate
//! whose runs diverge later, or leave their funnels by less, ranks better). For `settle_p95.<ch>`
//! the fitness is the 95th percentile of the channel's settling time with a run that did not
//! settle (or stopped) counted at twice the horizon, so that it stays finite and graded.
//!
//! **Validation.** The best candidate (lowest fitness, the first on a tie) is run as an ordinary
//! study on `validate` fresh samples (seed `seed + 1`), the tuned controller alone, into
//! `validation/`; the study's own values of the keys run on the same samples into `baseline/`.
//! The validation run's requirement verdict, not the training set's, is the result (exit 0 when
//! it holds, 1 when not).
//!
//! **Resume.** `tune.parquet` is rewritten after every generation. A resumed tune replays the
//! search from its seed: the generations on disk are not integrated again but read back (their
//! values checked bit for bit against the search's), so the search continues exactly where an
//! uninterrupted one would be, and the result is the same.

use super::run::{run_study, RunOptions};
use crate::backend::{Backend, Group};
use crate::engine::Engine;
use crate::output::tune::{
    read_rows, write_rows, Estimate, TuneReport, TuneRow, ValidationRun, BASELINE_DIR, TUNED_TOML,
    TUNE_JSON, TUNE_PARQUET, VALIDATION_DIR,
};
use crate::output::{self, run_dir::STUDY_RESOLVED};
use crate::rare::cmaes::{self, Evaluated, SearchOptions};
use crate::rare::score::Scale;
use crate::sim::Outcome;
use crate::stats::Verdict;
use crate::study::tune::{fixed_study, Event as TunedEvent, Objective, TuneSpec};
use crate::study::Study;
use anyhow::{Context, Result};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

/// Initial CMA-ES step, in the unit box of the ranges (a range spans 2).
pub const SIGMA0: f64 = 0.3;

/// Interrupted (Ctrl-C) between two generations; the complete generations are in tune.parquet.
#[derive(Debug, thiserror::Error)]
#[error("interrupted (the complete generations are in {0})")]
pub struct Interrupted(pub String);

/// How to run a tune (everything the study file does not say).
#[derive(Debug, Clone)]
pub struct TuneOptions {
    /// The output directory (new or empty).
    pub out: PathBuf,
    /// Continue the tune in `out` from its last complete generation.
    pub resume: bool,
    pub quiet: bool,
    /// Set (e.g. by Ctrl-C) to stop after the generation in flight.
    pub interrupt: Arc<AtomicBool>,
    pub command_line: Vec<String>,
}

/// What a tune produced.
#[derive(Debug, Clone)]
pub struct TuneResult {
    pub dir: PathBuf,
    /// Stopped before the budget (resume with `--resume`).
    pub interrupted: bool,
    /// Candidates judged so far.
    pub candidates: usize,
    /// The result, when the tune finished.
    pub report: Option<TuneReport>,
}

impl TuneResult {
    /// The validation run's verdict.
    pub fn verdict(&self) -> Verdict {
        match self
            .report
            .as_ref()
            .and_then(|r| r.validation.requirements_pass)
        {
            None => Verdict::NoneStated,
            Some(true) => Verdict::Pass,
            Some(false) => Verdict::Fail { failed: 1, of: 1 },
        }
    }
}

/// A candidate as judged on its training runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Judged {
    /// The objective: the fraction of runs with the event, or the settling p95 [s] (`inf` when
    /// more than 5 % of the runs did not settle).
    pub objective: f64,
    /// The graded score (see the module documentation).
    pub score: f64,
    /// Runs with the event (or that did not settle), and runs.
    pub n_fail: u32,
    pub n: u32,
}

impl Judged {
    /// What the search minimises: `n_fail + score` for a probability, the score for a settling
    /// time (the module documentation says why).
    pub fn fitness(&self, objective: Objective) -> f64 {
        match objective {
            Objective::Probability(_) => self.n_fail as f64 + self.score,
            Objective::SettleP95(_) => self.score,
        }
    }

    fn of_row(r: &TuneRow) -> Judged {
        Judged {
            objective: r.objective,
            score: r.score,
            n_fail: r.n_fail,
            n: r.n,
        }
    }
}

/// Judges a candidate from the outcomes of its training runs.
pub fn judge(outcomes: &[Outcome], objective: Objective, scale: &Scale) -> Judged {
    let n = outcomes.len() as u32;
    match objective {
        Objective::Probability(e) => {
            let event = match e {
                TunedEvent::LeaveFunnel => crate::rare::Event::LeaveFunnel,
                TunedEvent::BreachOrDiverge => crate::rare::Event::BreachOrDiverge,
            };
            let n_fail = outcomes.iter().filter(|o| event.fails(o.status)).count() as u32;
            let g = outcomes
                .iter()
                .map(|o| (1.0 - crate::rare::score(o, event, scale)) / 2.0)
                .sum::<f64>()
                / n.max(1) as f64;
            Judged {
                objective: n_fail as f64 / n.max(1) as f64,
                score: g,
                n_fail,
                n,
            }
        }
        Objective::SettleP95(ch) => {
            use crate::sim::Status;
            let settle = |o: &Outcome| match o.status {
                Status::BarrierBreached | Status::Diverged | Status::InfeasibleAtT0 => None,
                _ => o.channels[ch.index()].settling_time_s,
            };
            let times: Vec<Option<f64>> = outcomes.iter().map(settle).collect();
            let mut real: Vec<f64> = times.iter().map(|t| t.unwrap_or(f64::INFINITY)).collect();
            let mut capped: Vec<f64> = times
                .iter()
                .map(|t| t.unwrap_or(2.0 * scale.horizon_s))
                .collect();
            real.sort_by(f64::total_cmp);
            capped.sort_by(f64::total_cmp);
            Judged {
                objective: crate::stats::quantile_linear(&real, 0.95),
                score: crate::stats::quantile_linear(&capped, 0.95),
                n_fail: times.iter().filter(|t| t.is_none()).count() as u32,
                n,
            }
        }
    }
}

/// The values of the tuned keys at the point `z` of the box `[-1, 1]^d`.
pub fn values_at(spec: &TuneSpec, z: &[f64]) -> Vec<f64> {
    spec.params
        .iter()
        .zip(z)
        .map(|(p, &x)| p.at((x + 1.0) / 2.0))
        .collect()
}

/// What the search did.
#[derive(Debug, Clone, PartialEq)]
pub struct Searched {
    /// Every judged candidate, in order.
    pub rows: Vec<TuneRow>,
    /// Index of the best row.
    pub best: usize,
    pub generations: usize,
    pub restarts: usize,
}

/// The search alone (the numerics; [`tune`] is its driver): CMA-ES over the box of `spec`'s
/// ranges from `seed`, `budget` candidates in generations of `population`. `evaluate` judges one
/// generation's values (one per candidate); `record` sees every generation's rows as soon as they
/// are judged. Deterministic: the same `evaluate` gives the same rows.
pub fn search(
    spec: &TuneSpec,
    seed: u64,
    budget: usize,
    mut evaluate: impl FnMut(&[Vec<f64>]) -> Result<Vec<Judged>>,
    mut record: impl FnMut(&[TuneRow]) -> Result<()>,
) -> Result<Searched> {
    let opts = SearchOptions {
        population: spec.population,
        budget,
        z_box: 1.0,
        sigma0: SIGMA0,
        stop_at_failure: false,
        seed,
    };
    let mut rows: Vec<TuneRow> = Vec::new();
    // The values and judgements of the generation in flight, from `evaluate` to `record`.
    let judged: std::cell::RefCell<Vec<(Vec<f64>, Judged)>> = std::cell::RefCell::new(Vec::new());
    let objective = spec.objective;
    let result = cmaes::cmaes(
        spec.params.len(),
        &opts,
        |zs| {
            let values: Vec<Vec<f64>> = zs.iter().map(|z| values_at(spec, z)).collect();
            let j = evaluate(&values)?;
            anyhow::ensure!(j.len() == values.len(), "one judgement per candidate");
            let f = j.iter().map(|x| x.fitness(objective)).collect();
            *judged.borrow_mut() = values.into_iter().zip(j).collect();
            Ok(f)
        },
        |evaluated: &[Evaluated]| {
            let new: Vec<TuneRow> = evaluated
                .iter()
                .zip(judged.borrow().iter())
                .enumerate()
                .map(|(k, (e, (values, j)))| TuneRow {
                    generation: e.generation as u32,
                    candidate: k as u32,
                    values: values.clone(),
                    objective: j.objective,
                    score: j.score,
                    n_fail: j.n_fail,
                    n: j.n,
                })
                .collect();
            record(&new)?;
            rows.extend(new);
            Ok(())
        },
    )?;
    Ok(Searched {
        best: result.best.index,
        rows,
        generations: result.generations,
        restarts: result.restarts,
    })
}

/// The runs of a tune before it starts: (training runs, validation runs): `budget x samples`, and
/// `2 x validate` (the tuned and the study's own values on the validation samples).
pub fn cost(spec: &TuneSpec, budget: usize) -> (u64, u64) {
    (
        budget as u64 * spec.samples as u64,
        2 * spec.validate as u64,
    )
}

/// The study of the training runs: `study` at `[tune] samples` (the same seed).
fn training_study(study: &Study, spec: &TuneSpec) -> Study {
    let mut s = study.clone();
    s.samples = spec.samples;
    s
}

/// Judges one generation of candidates on the training samples through `engine`.
pub fn judge_generation(
    study: &Study,
    spec: &TuneSpec,
    values: &[Vec<f64>],
    engine: &mut Engine,
) -> Result<Vec<Judged>> {
    let training = training_study(study, spec);
    let keys: Vec<String> = spec.params.iter().map(|p| p.key.clone()).collect();
    let c = study
        .controllers
        .iter()
        .position(|nc| nc.name == spec.controller)
        .context("the tuned controller is not in the study")?;
    let scale = Scale::of(&training);
    // Each candidate's study, setup and instances (a candidate that moves no drawn quantity's
    // nominal value draws the same instances as the others: common random numbers).
    let mut setups = Vec::with_capacity(values.len());
    let mut instances = Vec::with_capacity(values.len());
    for v in values {
        let cand = crate::study::sweep::set_keys(&training, &keys, v, "[tune]")
            .with_context(|| format!("the candidate {v:?}"))?;
        let sampler = cand.sampler();
        instances.push(
            (0..cand.samples)
                .into_par_iter()
                .map(|i| sampler.draw(&cand, i).instance)
                .collect::<Vec<_>>(),
        );
        setups.push(cand.setup(c));
    }
    // The whole generation as one batch (one dispatch sequence on the GPU).
    let groups: Vec<Group<'_>> = setups
        .iter()
        .zip(&instances)
        .map(|(setup, inst)| Group {
            setup,
            instances: inst,
        })
        .collect();
    let res = engine
        .evaluate_groups(&groups)
        .context("integrating a generation of candidates")?;
    Ok(res
        .iter()
        .map(|r| judge(&r.outcomes, spec.objective, &scale))
        .collect())
}

/// Runs (or, with `opts.resume`, resumes) the tune of `study` (which has `[tune]`).
pub fn tune(study: &Study, backend: &dyn Backend, opts: &TuneOptions) -> Result<TuneResult> {
    let t0 = Instant::now();
    let spec = study
        .tune
        .clone()
        .context("auvmc tune needs a study with [tune]")?;
    let keys: Vec<String> = spec.params.iter().map(|p| p.key.clone()).collect();
    let dir = opts.out.clone();
    let parquet = dir.join(TUNE_PARQUET);
    let saved: Vec<TuneRow> = if opts.resume {
        if parquet.is_file() {
            read_rows(&parquet, &keys)?
        } else {
            Vec::new()
        }
    } else {
        output::create_run_dir(Some(&dir), &study.output.dir, &study.name)?;
        output::atomic_write(&dir.join(STUDY_RESOLVED), study.resolved_toml().as_bytes())?;
        Vec::new()
    };
    let (train_runs, _) = cost(&spec, spec.budget);
    // Shared by the search's two callbacks (one judges, the other reports).
    let engine = std::cell::RefCell::new(
        Engine::new(backend, opts.quiet)
            .with_interrupt(opts.interrupt.clone())
            .with_progress(train_runs, (saved.len() * spec.samples as usize) as u64),
    );
    let mut generation = 0u32;
    let mut all: Vec<TuneRow> = Vec::new();
    // The best row so far (the first of equal fitness), for the line of every generation.
    let mut best: Option<TuneRow> = None;
    let searched = search(
        &spec,
        study.seed,
        spec.budget,
        |values| {
            let g = generation;
            generation += 1;
            let on_disk: Vec<&TuneRow> = saved.iter().filter(|r| r.generation == g).collect();
            if !on_disk.is_empty() {
                let same = on_disk.len() == values.len()
                    && on_disk.iter().zip(values).all(|(r, v)| {
                        r.values
                            .iter()
                            .zip(v)
                            .all(|(a, b)| a.to_bits() == b.to_bits())
                    });
                anyhow::ensure!(
                    same,
                    "{} does not hold this search's generation {g} (another study, seed or budget?): start a new tune",
                    parquet.display()
                );
                return Ok(on_disk.iter().map(|r| Judged::of_row(r)).collect());
            }
            if engine.borrow().interrupted() {
                return Err(Interrupted(parquet.display().to_string()).into());
            }
            judge_generation(study, &spec, values, &mut engine.borrow_mut())
        },
        |rows| {
            all.extend_from_slice(rows);
            write_rows(&parquet, &keys, &all)?;
            let fitness = |r: &TuneRow| Judged::of_row(r).fitness(spec.objective);
            for r in rows {
                if best.as_ref().is_none_or(|b| fitness(r) < fitness(b)) {
                    best = Some(r.clone());
                }
            }
            let best = best.as_ref().expect("a generation has candidates");
            let line = format!(
                "tune: generation {} ({} candidates): best {} = {} (score {:.4})",
                rows[0].generation,
                all.len(),
                spec.objective.name(),
                best.objective,
                best.score
            );
            engine.borrow().message(&line);
            if !opts.quiet {
                engine.borrow().println(&line);
            }
            Ok(())
        },
    );
    // What an interrupted tune gives, after `candidates` judged candidates.
    let interrupted = |candidates: usize| TuneResult {
        dir: dir.clone(),
        interrupted: true,
        candidates,
        report: None,
    };
    let searched = match searched {
        Ok(s) => s,
        Err(e) if e.downcast_ref::<Interrupted>().is_some() => {
            engine.borrow().finish();
            return Ok(interrupted(all.len()));
        }
        Err(e) => return Err(e),
    };
    let engine = engine.into_inner();
    engine.finish();
    let best = searched.rows[searched.best].clone();
    // The tuned study, written in.
    let tuned = crate::study::sweep::set_keys(study, &keys, &best.values, "[tune]")?;
    output::atomic_write(&dir.join(TUNED_TOML), tuned.resolved_toml().as_bytes())?;
    // Validation: the tuned values and the study's own, on the same fresh samples.
    let vseed = study.seed.wrapping_add(1);
    let own: Vec<f64> = own_values(study, &keys)?;
    let run = |values: &[f64], sub: &str| {
        validate(study, &spec, values, vseed, &dir.join(sub), backend, opts)
    };
    let Some(validation) = run(&best.values, VALIDATION_DIR)? else {
        return Ok(interrupted(searched.rows.len()));
    };
    let Some(baseline) = run(&own, BASELINE_DIR)? else {
        return Ok(interrupted(searched.rows.len()));
    };
    let conf = study.requirements.confidence;
    let training = estimate(
        spec.objective,
        best.objective,
        best.n_fail as u64,
        best.n as u64,
        conf,
    );
    let named = |v: &[f64]| -> BTreeMap<String, f64> {
        keys.iter().cloned().zip(v.iter().copied()).collect()
    };
    let verdict = match validation.requirements_pass {
        None => "none stated",
        Some(true) => "pass",
        Some(false) => "fail",
    };
    let report = TuneReport {
        study: study.name.clone(),
        source: study.source_name.clone(),
        controller: spec.controller.clone(),
        objective: spec.objective.name(),
        params: spec.params.clone(),
        samples: spec.samples,
        seed: study.seed,
        validate: spec.validate,
        validation_seed: vseed,
        budget: spec.budget,
        population: spec.population,
        sigma0: SIGMA0,
        generations: searched.generations,
        restarts: searched.restarts,
        candidates: searched.rows.len(),
        stopped: format!("the budget of {} candidates was judged", spec.budget),
        best_values: named(&best.values),
        train_minus_validation: training.value - validation.estimate.value,
        best,
        training,
        validation,
        baseline: Some(baseline),
        verdict: verdict.to_string(),
        runs: searched.rows.iter().map(|r| r.n as u64).sum::<u64>() + 2 * spec.validate as u64,
        backend: backend.name().to_string(),
        device: backend.device(),
        backend_events: engine.events.clone(),
        wall_s: t0.elapsed().as_secs_f64(),
    };
    output::atomic_write(
        &dir.join(TUNE_JSON),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    if let Err(e) = crate::report::tune::render(&dir) {
        eprintln!(
            "warning: report.html not written: {e:#} (retry with: auvmc report {})",
            dir.display()
        );
    }
    Ok(TuneResult {
        dir,
        interrupted: false,
        candidates: report.candidates,
        report: Some(report),
    })
}

/// The study's own values of `keys` (what the baseline runs).
fn own_values(study: &Study, keys: &[String]) -> Result<Vec<f64>> {
    let table = crate::study::sweep::base_table(study);
    keys.iter()
        .map(|k| {
            crate::study::sweep::value_of(&table, k)
                .with_context(|| format!("the study's value of {k}"))
        })
        .collect()
}

fn estimate(objective: Objective, value: f64, n_fail: u64, n: u64, conf: f64) -> Estimate {
    let (lo, hi) = match objective {
        Objective::Probability(_) if n > 0 => {
            let (a, b) = crate::stats::clopper_pearson(n_fail, n, conf);
            (Some(a), Some(b))
        }
        _ => (None, None),
    };
    Estimate {
        value,
        lo,
        hi,
        n_fail,
        n,
    }
}

/// Runs `values` of the tuned keys on the validation samples into `dir` (resuming a run left
/// there), and its estimate and verdict; `None` when interrupted.
fn validate(
    study: &Study,
    spec: &TuneSpec,
    values: &[f64],
    seed: u64,
    dir: &Path,
    backend: &dyn Backend,
    opts: &TuneOptions,
) -> Result<Option<ValidationRun>> {
    let s = fixed_study(study, spec, values, spec.validate, seed)?;
    let done = crate::output::meta::RunMeta::read(dir)
        .filter(|m| m.status == crate::output::meta::RunStatus::Complete);
    let requirements = if let Some(m) = done {
        m.extra.requirements.unwrap_or_default()
    } else {
        let started = dir.join(STUDY_RESOLVED).is_file();
        let res = run_study(
            &s,
            backend,
            &RunOptions {
                out: (!started).then(|| dir.to_path_buf()),
                resume: started.then(|| dir.to_path_buf()),
                quiet: true,
                interrupt: opts.interrupt.clone(),
                command_line: opts.command_line.clone(),
                ..RunOptions::default()
            },
        )
        .with_context(|| format!("the validation run {}", dir.display()))?;
        if res.interrupted {
            return Ok(None);
        }
        res.requirements
    };
    // The estimate by the training runs' own rule ([`judge`]), over the validation samples.
    let df = crate::output::read_parquet(&dir.join(crate::output::run_dir::SAMPLES))?;
    let outcomes: Vec<Outcome> = crate::stats::outcomes_from_frame(&df)?
        .into_iter()
        .filter(|r| r.controller == spec.controller)
        .map(|r| r.outcome)
        .collect();
    let j = judge(&outcomes, spec.objective, &Scale::of(&s));
    let e = estimate(
        spec.objective,
        j.objective,
        j.n_fail as u64,
        j.n as u64,
        study.requirements.confidence,
    );
    Ok(Some(ValidationRun {
        values: spec
            .params
            .iter()
            .map(|p| p.key.clone())
            .zip(values.iter().copied())
            .collect(),
        estimate: e,
        dir: dir
            .file_name()
            .map(|f| f.to_string_lossy().to_string())
            .unwrap_or_default(),
        requirements_pass: Verdict::of(&requirements).passed(),
        requirements,
    }))
}
