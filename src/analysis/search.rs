//! What the two searches of the quantity space share (`auvmc rare`, [`super::rare`], and `auvmc
//! falsify`, [`super::falsify`]): the batch function that maps standard-normal points to
//! instances of the study, integrates them through the evaluation engine
//! ([`crate::engine::Engine`]: the same backends and recovery rules as `auvmc run`) and scores
//! them ([`crate::rare::score`]); the CSV log and the reported points with their pinned studies.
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

use crate::engine::Engine;
pub use crate::output::search::{PointReport, POINT_SAMPLE};
use crate::rare::{score, space, Event, RareInputError};
use crate::shell::shell_quote;
use crate::sim::{Instance, Outcome, Setup};
use crate::study::{Design, Distribution, QuantityRef, Study};
use anyhow::{Context, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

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
        // The point's scores as the study's copula correlates them (`[[correlation]]`; the
        // identity without one), then each quantity's own quantile.
        let mut full = vec![0.0; self.study.quantities.len()];
        for (c, &zj) in self.coords.iter().zip(z) {
            full[c.index] = zj;
        }
        self.study.correlate_scores(&mut full);
        self.coords
            .iter()
            .map(|c| space::value_at_z(&c.dist, c.nominal, full[c.index]))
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
        engine: &mut Engine,
        zs: &[Vec<f64>],
    ) -> Result<Vec<(Vec<f64>, Outcome)>> {
        let values: Vec<Vec<f64>> = zs.iter().map(|z| self.values(z)).collect();
        let instances: Vec<_> = values.iter().map(|v| self.instance(v)).collect();
        let res = engine
            .evaluate(&self.setup, &instances, &[])
            .context("integrating a batch of search points")?;
        Ok(values.into_iter().zip(res.outcomes).collect())
    }

    pub fn score(&self, o: &Outcome) -> f64 {
        score(o, self.event, &crate::rare::score::Scale::of(self.study))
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
        s.requirements.max_iae_p95 = [None; 3];
        s.requirements.max_peak_input_p95 = [None; 3];
        s.requirements.controllers = Vec::new();
        // The pins are exact values: no copula between them.
        s.correlations.clear();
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
pub(crate) struct CsvLog {
    file: std::io::BufWriter<std::fs::File>,
    path: PathBuf,
}

impl CsvLog {
    pub(crate) fn create(path: &Path, header: &[String]) -> Result<Self> {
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

    pub(crate) fn rows(&mut self, rows: &[Vec<String>]) -> Result<()> {
        for r in rows {
            writeln!(self.file, "{}", r.join(","))?;
        }
        self.file
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

pub(crate) fn fresh_dir(out: &Path) -> Result<()> {
    if out.exists() && std::fs::read_dir(out)?.next().is_some() {
        return Err(RareInputError::new(
            format!("{} exists and is not empty", out.display()),
            Some("--out names a new or empty directory"),
        )
        .into());
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))
}

pub(crate) fn num(x: f64) -> String {
    format!("{x:e}")
}

impl Problem<'_> {
    pub(crate) fn report_point(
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
