//! `auvmc verify`: the same instances on the CPU `f64` path (the reference), the CPU `f32` path
//! (the mirror of the GPU's arithmetic) and a third backend (the GPU), compared metric by metric.
//!
//! Why not bit-identical: the shader computes `sin`, `cos`, `tan`, `exp`, `ln`, `atan2`, `tanh`,
//! `ln_1p` and `powf` itself, to a few ulp of the CPU path's (`wide`'s, see `crate::real`), and the device rounds
//! `sqrt` and division its own way and may fuse multiply-adds, so GPU `f32` and CPU `f32` differ
//! in the last bits from the first step. In a well-behaved closed loop these differences stay at the `f32` noise level. Near
//! a barrier, or where the loop blows up, they are amplified without bound: a run that grazes the
//! barrier can breach on one path and not on the other, and the input peaks of a run that
//! diverges are whatever the last steps before the blow-up gave. So the pass rule has three parts:
//!
//! 1. the run *statuses* agree for nearly every sample;
//! 2. for the samples that agree in status, every metric agrees within a tolerance for nearly
//!    every sample;
//! 3. except that for runs that stopped early (breach, divergence) the metrics measured *at* the
//!    stop, peak ratios and input peaks and RMS, are reported but not judged (see
//!    [`judged_when_stopped`]).
//!
//! 4. except that a sample beyond the `f32` tolerance on a metric counts as `f32` rounding, not as a
//!    miss, where CPU `f32` and CPU `f64` differ on the same sample and metric by as much, within
//!    [`ROUNDING_FACTOR`] (`f32` rounding alone moves CPU `f32` that far from the reference there:
//!    a sample that sensitive cannot tell the backend's rounding from CPU `f32`'s;
//!    [`MetricDiff::rounding`], listed with a note). A transcription defect moves the samples
//!    whose rounding is small too, by far more than their rounding, so it still fails (test
//!    `gpu::gpu_verify_fails_on_a_shader_broken_on_purpose`). This is what keeps a few sensitive
//!    samples from failing a small run: with 40 samples the `f32` rule allows no miss at all.
//!
//! A controller whose CPU `f32` path itself fails the `f64` tolerance is chaotic under `f32`
//! rounding (measured: the saturated loop of `studies/sea.toml` without a barrier over 60 s, where
//! CPU `f32` and `f64` disagree in 14-18 of 256 statuses and most metrics): there the samples say
//! nothing about the backend, and its status *distribution* is judged instead
//! ([`ControllerReport::distribution_failures`]).
//!
//! Measured on lavapipe (llvmpipe 15, Mesa 22.3) with `studies/paper.toml` (60 s, four
//! controllers; nearly every run of that study breaches or diverges), 1000 samples:
//! - statuses: GPU against CPU `f32` agree for 3996/4000 runs, GPU against CPU `f64` for
//!   3994/4000, CPU `f32` against CPU `f64` for 3992/4000. Almost every disagreement is one run
//!   that breached on one path and "diverged (non-finite)" on the other within a step (a breach
//!   found at a step point yields NaN inputs, and `Simulation::step` checks divergence first);
//! - among status-agreeing runs, GPU against CPU `f32`: event times within 4 steps (CPU `f32`
//!   against `f64`: the same), IAE within 3e-3 relative (1 sample in 1000 beyond 1e-3), min rho_e
//!   within 1e-3 relative, first-violation times present on one path only for at most 4 of 1000
//!   samples (a run breaching in another channel first);
//! - the peak ratios and input peaks of runs that stopped differ by up to 50-90 % relative, between
//!   GPU and CPU `f32` as much as between CPU `f32` and CPU `f64`.
//!
//! The report prints CPU `f32` against CPU `f64` beside the two judged comparisons, for scale.

use crate::backend::cpu::{CpuBackend, Precision};
use crate::backend::{Backend, BackendError};
use crate::sim::{Instance, Outcome, Setup, Status};
use std::fmt;

/// How close two paths must be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Least fraction of samples whose status agrees.
    pub status_agreement: f64,
    /// Least fraction of the status-agreeing samples on which each metric agrees.
    pub metric_agreement: f64,
    /// A metric agrees when `|a - b| <= abs + rel * max(|a|, |b|)` (`abs_time_s` for times).
    pub rel: f64,
    pub abs: f64,
    pub abs_time_s: f64,
}

/// GPU `f32` against CPU `f32`: the same arithmetic up to a few ulp in the transcendental
/// functions, the device's `sqrt` and division, and multiply-add fusion.
///
/// Measured (lavapipe): on the short-horizon tests (5 s, 32 perturbed instances, four
/// controllers) every status agrees, and the metrics agree to 1e-7 - 5e-5 relative (peak ratios
/// 1e-7 - 8e-6, IAE 1e-6 - 3e-6, input peaks and RMS 3e-5 - 5e-5, event times exactly); on the
/// paper study see the module documentation. Settling and first-violation times are
/// step-quantised and discontinuous, and a run that grazes its barrier may stop on one path only,
/// hence agreement fractions rather than all-samples rules: 1 % of the samples may miss, in status
/// and per metric.
pub const TOL_VS_F32: Tolerance = Tolerance {
    status_agreement: 0.99,
    metric_agreement: 0.99,
    rel: 1e-3,
    abs: 1e-4,
    abs_time_s: 0.05,
};

/// GPU `f32` against CPU `f64`: `f32` rounding against `f64` over thousands of steps. CPU `f32`
/// differs from CPU `f64` by as much (measured on the paper study: statuses 3992/4000, event times
/// up to 0.8 s on a 41 s run, IAE 2e-2 relative), so these bound the precision of `f32` itself, not
/// the GPU.
pub const TOL_VS_F64: Tolerance = Tolerance {
    status_agreement: 0.97,
    metric_agreement: 0.97,
    rel: 2e-2,
    abs: 1e-3,
    abs_time_s: 0.5,
};

/// A sample's miss against CPU `f32` on a metric counts as `f32` rounding when CPU `f32` itself
/// differs from CPU `f64` there by at least `1 / ROUNDING_FACTOR` of it. Two `f32` roundings of
/// the same sensitive run (the GPU's and CPU `f32`'s) land at distances from the reference that
/// differ by a random factor: measured on the sampled loop at sea of `gpu::gpu_sea_sampled_*`
/// (100 samples, lavapipe), the misses were 0.8 to 3.7 times CPU `f32`'s own difference; the
/// shader defects of `gpu::gpu_verify_fails_on_a_shader_broken_on_purpose` miss by 100 times or
/// more on most samples.
pub const ROUNDING_FACTOR: f64 = 10.0;

/// Whether metric `name` is judged for a run that stopped early (breach, divergence,
/// infeasibility). Peak ratios, input peaks and RMS, command peaks and the time beyond the actuator
/// limits of such a run, and its divergence-limit ratios (`limit_ratio.*`, peaks that include the
/// point where it stopped), are taken at the stop (a run heading into its barrier asks for ever
/// larger commands and saturates to the end), where
/// the barrier or the blow-up amplifies last-bit differences without bound (measured: CPU `f32`
/// against CPU `f64` differ by up to 90 % there; at sea, the sampled loop's command peaks 4 % and
/// its saturated time 5 steps), so they are reported but not judged; event time,
/// first violations, time outside, IAE and min rho_e are judged.
pub fn judged_when_stopped(name: &str) -> bool {
    !(name.ends_with(".peak_ratio")
        || name.ends_with(".peak_abs")
        || name.ends_with(".rms")
        || name.ends_with(".peak_cmd")
        || name.ends_with(".sat_time_s")
        || name.starts_with("limit_ratio."))
}

/// Whether metric `name` is judged at all. The command peaks (`.peak_cmd`) are reported, never
/// judged: a barrier law's command grows without bound as the errors near the barrier, so a run
/// that grazes it, and then completes, has its command peak at the graze, where the last-bit
/// differences are amplified (measured on a sampled loop at sea: CPU `f32` against CPU `f64` 4 %,
/// GPU against CPU `f32` up to 18 % on 2 of 54 completed runs). What the plant received
/// (`.peak_abs`) is judged as before.
pub fn judged(name: &str, completed: bool) -> bool {
    !name.ends_with(".peak_cmd") && (completed || judged_when_stopped(name))
}

/// Whether a metric is a time (step-quantised; `abs_time_s` applies).
fn is_time(name: &str) -> bool {
    name.ends_with("_s")
}

/// Every metric of an outcome, in a fixed order, `None` where the outcome has none.
pub fn metrics(o: &Outcome) -> Vec<(String, Option<f64>)> {
    let mut m = vec![
        ("event_time_s".to_string(), o.event_time_s),
        ("t_end_s".to_string(), Some(o.t_end_s)),
    ];
    for (name, c) in ["rho_e", "theta_e", "psi_e"].iter().zip(&o.channels) {
        m.push((format!("{name}.settling_time_s"), c.settling_time_s));
        m.push((format!("{name}.peak_ratio"), Some(c.peak_ratio)));
        m.push((format!("{name}.first_violation_s"), c.first_violation_s));
        m.push((format!("{name}.time_outside_s"), Some(c.time_outside_s)));
        m.push((format!("{name}.iae"), Some(c.iae)));
    }
    for (name, i) in ["tau_u", "tau_q", "tau_r"].iter().zip(&o.inputs) {
        m.push((format!("{name}.peak_abs"), Some(i.peak_abs)));
        m.push((format!("{name}.rms"), Some(i.rms)));
        // The loop at sea: the command's peak, and the time it spent beyond the actuator's limits
        // (`sat_frac` of the run's time, compared as the step-quantised time it is).
        m.push((format!("{name}.peak_cmd"), Some(i.peak_cmd)));
        m.push((format!("{name}.sat_time_s"), Some(i.sat_frac * o.t_end_s)));
    }
    m.push(("min_rho_e_m".to_string(), Some(o.min_rho_e_m)));
    for (name, r) in crate::sim::outcome::LIMIT_NAMES.iter().zip(o.limit_ratio) {
        m.push((format!("limit_ratio.{name}"), Some(r)));
    }
    m
}

/// The largest disagreement of one metric over the status-agreeing samples.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MetricDiff {
    pub name: String,
    /// Samples where both have a value.
    pub compared: usize,
    /// Samples where one has a value and the other none.
    pub presence_mismatch: usize,
    /// Samples on which the metric is judged (see [`judged_when_stopped`]).
    pub judged: usize,
    /// Judged samples outside the tolerance (presence mismatches included), but for those counted
    /// in `rounding`.
    pub beyond: usize,
    /// Judged samples outside the tolerance where CPU `f32` and CPU `f64` differ on the same metric
    /// by as much, within [`ROUNDING_FACTOR`] (`f32` rounding, not the backend: not in `beyond`;
    /// only with a rounding reference, see [`Comparison::new`]), with the sample, the difference
    /// and CPU `f32`'s own difference from CPU `f64`.
    pub rounding: Vec<(u32, f64, f64)>,
    /// The samples counted in `beyond` with a value on both paths: the sample, the difference
    /// and, where known, CPU `f32`'s own difference from CPU `f64` there.
    pub misses: Vec<(u32, f64, Option<f64>)>,
    pub max_abs: f64,
    pub max_rel: f64,
    /// Sample index of `max_abs`.
    pub worst_sample: Option<u32>,
}

/// A sample whose status differs between the two paths.
#[derive(Debug, Clone, PartialEq)]
pub struct StatusDisagreement {
    /// Position in the instance list and the instance's sample index.
    pub index: usize,
    pub sample: u32,
    pub gpu: Status,
    pub reference: Status,
    pub gpu_event_s: Option<f64>,
    pub reference_event_s: Option<f64>,
    pub gpu_cause: Option<crate::sim::DivergeCause>,
    pub reference_cause: Option<crate::sim::DivergeCause>,
}

/// The backend against one reference path.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    pub reference: String,
    pub tolerance: Tolerance,
    pub samples: usize,
    pub status_agree: usize,
    /// `counts[gpu status code][reference status code]`.
    pub counts: [[usize; 5]; 5],
    pub disagreements: Vec<StatusDisagreement>,
    pub metrics: Vec<MetricDiff>,
}

impl Comparison {
    /// The backend's outcomes `gpu` against `reference_out`. With `rounding = Some(f64_out)`
    /// (`reference_out` being CPU `f32`'s), a judged sample beyond the tolerance on a metric whose
    /// CPU `f32` value differs from CPU `f64`'s by as much (within [`ROUNDING_FACTOR`]) counts as
    /// rounding, not as a miss ([`MetricDiff::rounding`]).
    fn new(
        reference: &str,
        tolerance: Tolerance,
        gpu: &[Outcome],
        reference_out: &[Outcome],
        rounding: Option<&[Outcome]>,
        instances: &[Instance<f64>],
    ) -> Self {
        let mut c = Comparison {
            reference: reference.to_string(),
            tolerance,
            samples: gpu.len(),
            status_agree: 0,
            counts: [[0; 5]; 5],
            disagreements: Vec::new(),
            metrics: metrics(&gpu[0])
                .into_iter()
                .map(|(name, _)| MetricDiff {
                    name,
                    ..Default::default()
                })
                .collect(),
        };
        for (i, (g, r)) in gpu.iter().zip(reference_out).enumerate() {
            c.counts[g.status.code() as usize][r.status.code() as usize] += 1;
            if g.status != r.status {
                c.disagreements.push(StatusDisagreement {
                    index: i,
                    sample: instances[i].sample,
                    gpu: g.status,
                    reference: r.status,
                    gpu_event_s: g.event_time_s,
                    reference_event_s: r.event_time_s,
                    gpu_cause: g.diverge_cause,
                    reference_cause: r.diverge_cause,
                });
                continue;
            }
            c.status_agree += 1;
            let completed = matches!(g.status, Status::Ok | Status::BoundViolated);
            // CPU f32's own distance from CPU f64 on this sample, per metric (where they agree in
            // status and both have the metric).
            let own: Vec<Option<f64>> = match rounding {
                Some(f64_out) if f64_out[i].status == r.status => metrics(r)
                    .into_iter()
                    .zip(metrics(&f64_out[i]))
                    .map(|((_, a), (_, b))| Some((a? - b?).abs()))
                    .collect(),
                _ => Vec::new(),
            };
            for (k, (m, ((name, a), (_, b)))) in c
                .metrics
                .iter_mut()
                .zip(metrics(g).into_iter().zip(metrics(r)))
                .enumerate()
            {
                let judged = judged(&name, completed);
                m.judged += judged as usize;
                match (a, b) {
                    (None, None) => {}
                    (Some(_), None) | (None, Some(_)) => {
                        m.presence_mismatch += 1;
                        m.beyond += judged as usize;
                    }
                    (Some(a), Some(b)) => {
                        m.compared += 1;
                        let (d, scale) = if a == b {
                            (0.0, a.abs())
                        } else {
                            ((a - b).abs(), a.abs().max(b.abs()))
                        };
                        let d = if d.is_nan() { f64::INFINITY } else { d };
                        let rel = if d == 0.0 { 0.0 } else { d / scale };
                        let abs_tol = if is_time(&name) {
                            tolerance.abs_time_s
                        } else {
                            tolerance.abs
                        };
                        if judged && !(d <= abs_tol + tolerance.rel * scale) {
                            match own.get(k).copied().flatten() {
                                Some(o) if o * ROUNDING_FACTOR >= d => {
                                    m.rounding.push((instances[i].sample, d, o));
                                }
                                o => {
                                    m.beyond += 1;
                                    m.misses.push((instances[i].sample, d, o));
                                }
                            }
                        }
                        if d > m.max_abs || m.worst_sample.is_none() {
                            if d > m.max_abs {
                                m.max_abs = d;
                            }
                            m.worst_sample = Some(instances[i].sample);
                        }
                        m.max_rel = m.max_rel.max(rel);
                    }
                }
            }
        }
        c
    }

    /// Status agreement as a fraction.
    pub fn status_fraction(&self) -> f64 {
        if self.samples == 0 {
            1.0
        } else {
            self.status_agree as f64 / self.samples as f64
        }
    }

    /// Most samples allowed to miss for a fraction `f` of `n`: `(1 - f) n` rounded to the
    /// nearest (0 of 32 and 3 of 256 at 99 %, 1 of 32 and 8 of 256 at 97 %).
    pub fn allowance(f: f64, n: usize) -> usize {
        ((1.0 - f).max(0.0) * n as f64 + 1e-9).round() as usize
    }

    /// What fails the tolerance, in words (empty: it passes).
    pub fn failures(&self) -> Vec<String> {
        let mut f = Vec::new();
        let miss = self.samples - self.status_agree;
        if miss > Self::allowance(self.tolerance.status_agreement, self.samples) {
            f.push(format!(
                "status agrees with {} for {}/{} samples, under {:.1} %",
                self.reference,
                self.status_agree,
                self.samples,
                100.0 * self.tolerance.status_agreement
            ));
        }
        for m in &self.metrics {
            // A fraction of the status-agreeing samples (an unjudged sample makes no claim).
            if m.beyond > Self::allowance(self.tolerance.metric_agreement, self.status_agree) {
                f.push(format!(
                    "{} differs from {} beyond tolerance on {} of {} samples (max abs {:.3e}, max rel {:.3e})",
                    m.name, self.reference, m.beyond, self.status_agree, m.max_abs, m.max_rel
                ));
            }
        }
        f
    }
}

/// One controller's comparisons.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerReport {
    pub controller: String,
    pub vs_f32: Comparison,
    pub vs_f64: Comparison,
    /// CPU `f32` against CPU `f64`, for scale (what `f32` rounding alone does; not judged).
    pub f32_vs_f64: Comparison,
    /// Status counts of the backend, CPU f32 and CPU f64 (by `Status::code`).
    pub status_counts: [[usize; 5]; 3],
}

impl ControllerReport {
    /// Whether `f32` rounding alone decides this controller's runs: CPU `f32` itself fails
    /// [`TOL_VS_F64`] against CPU `f64` (a chaotic loop, e.g. a saturated loop without a barrier
    /// over a long horizon). Sample-by-sample agreement then measures the chaos, not the backend.
    pub fn chaotic(&self) -> bool {
        !self.f32_vs_f64.failures().is_empty()
    }

    /// The rule for a [chaotic](Self::chaotic) controller: the backend's status distribution
    /// agrees with CPU `f32`'s and with CPU `f64`'s within sampling error. For each status with
    /// counts `a` (backend) and `b` (reference) of `n`, `|a - b| <= 3 sqrt(2 n p (1 - p)) + 1` with
    /// `p = (a + b) / 2n`: two independent binomial counts three standard deviations apart (the
    /// study's answers are these proportions). Empty: it passes.
    pub fn distribution_failures(&self) -> Vec<String> {
        let mut f = Vec::new();
        let total: usize = self.status_counts[0].iter().sum();
        let n = total as f64;
        for (k, reference) in [(1usize, "cpu f32"), (2, "cpu f64")] {
            for s in Status::ALL {
                let i = s.code() as usize;
                let (a, b) = (self.status_counts[0][i], self.status_counts[k][i]);
                let p = (a + b) as f64 / (2.0 * n.max(1.0));
                let bound = 3.0 * (2.0 * n * p * (1.0 - p)).sqrt() + 1.0;
                if (a as f64 - b as f64).abs() > bound {
                    f.push(format!(
                        "{} runs: {a} against {b} on {reference}, beyond the sampling bound {bound:.1} (f32 rounding decides these runs, so their status distributions are compared)",
                        s.name()
                    ));
                }
            }
        }
        f
    }

    /// What fails for this controller: the per-sample rules, or the distribution rule for a
    /// chaotic controller.
    pub fn failures(&self) -> Vec<String> {
        if self.chaotic() {
            self.distribution_failures()
        } else {
            self.vs_f32
                .failures()
                .into_iter()
                .chain(self.vs_f64.failures())
                .collect()
        }
    }
}

/// The whole verification.
#[derive(Debug, Clone, PartialEq)]
pub struct VerifyReport {
    pub backend: String,
    pub samples: usize,
    pub controllers: Vec<ControllerReport>,
}

impl VerifyReport {
    /// Every failed rule, in words.
    pub fn failures(&self) -> Vec<String> {
        self.controllers
            .iter()
            .flat_map(|c| {
                c.failures()
                    .into_iter()
                    .map(move |f| format!("{}: {f}", c.controller))
            })
            .collect()
    }

    /// Whether every controller passes [`TOL_VS_F32`] and [`TOL_VS_F64`].
    pub fn passed(&self) -> bool {
        self.failures().is_empty()
    }
}

/// Runs `instances` under every setup on CPU `f64`, CPU `f32` and `backend`, and compares.
pub fn verify(
    setups: &[(String, Setup<f64>)],
    instances: &[Instance<f64>],
    backend: &dyn Backend,
) -> Result<VerifyReport, BackendError> {
    let f64_path = CpuBackend::new(Precision::F64);
    let f32_path = CpuBackend::new(Precision::F32);
    let mut report = VerifyReport {
        backend: format!("{} ({})", backend.name(), backend.device()),
        samples: instances.len(),
        controllers: Vec::new(),
    };
    if instances.is_empty() {
        return Ok(report);
    }
    for (name, setup) in setups {
        let g = backend.run(setup, instances, &[])?.outcomes;
        let c32 = f32_path.run(setup, instances, &[])?.outcomes;
        let c64 = f64_path.run(setup, instances, &[])?.outcomes;
        let mut status_counts = [[0usize; 5]; 3];
        for (k, outs) in [&g, &c32, &c64].iter().enumerate() {
            for o in outs.iter() {
                status_counts[k][o.status.code() as usize] += 1;
            }
        }
        report.controllers.push(ControllerReport {
            controller: name.clone(),
            vs_f32: Comparison::new("cpu f32", TOL_VS_F32, &g, &c32, Some(&c64), instances),
            vs_f64: Comparison::new("cpu f64", TOL_VS_F64, &g, &c64, None, instances),
            f32_vs_f64: Comparison::new("cpu f64", TOL_VS_F64, &c32, &c64, None, instances),
            status_counts,
        });
    }
    Ok(report)
}

fn opt_s(x: Option<f64>) -> String {
    x.map_or("-".to_string(), |v| format!("{v:.3} s"))
}

fn status_text(s: Status, c: Option<crate::sim::DivergeCause>) -> String {
    match c {
        Some(c) => format!("{} ({})", s.name(), c.name()),
        None => s.name().to_string(),
    }
}

impl fmt::Display for VerifyReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "verify: {} samples on {} against cpu f32 and cpu f64",
            self.samples, self.backend
        )?;
        let t = |t: &Tolerance| {
            format!(
                "status >= {:.1} %, metrics within {:.0e} rel + {:.0e} abs ({} s for times) on >= {:.1} %",
                100.0 * t.status_agreement,
                t.rel,
                t.abs,
                t.abs_time_s,
                100.0 * t.metric_agreement
            )
        };
        writeln!(f, "tolerance vs cpu f32: {}", t(&TOL_VS_F32))?;
        writeln!(f, "tolerance vs cpu f64: {}", t(&TOL_VS_F64))?;
        for c in &self.controllers {
            writeln!(f)?;
            writeln!(f, "controller {}", c.controller)?;
            for (label, counts) in ["gpu", "cpu f32", "cpu f64"].iter().zip(&c.status_counts) {
                let parts: Vec<String> = Status::ALL
                    .iter()
                    .zip(counts)
                    .filter(|(_, &n)| n > 0)
                    .map(|(s, n)| format!("{} {n}", s.name()))
                    .collect();
                writeln!(f, "  {label:8} {}", parts.join(", "))?;
            }
            for cmp in [&c.vs_f32, &c.vs_f64] {
                writeln!(
                    f,
                    "  status agreement with {}: {}/{} ({:.2} %)",
                    cmp.reference,
                    cmp.status_agree,
                    cmp.samples,
                    100.0 * cmp.status_fraction()
                )?;
                for d in &cmp.disagreements {
                    writeln!(
                        f,
                        "    sample {} (#{}): gpu {} at {}, {} {} at {}",
                        d.sample,
                        d.index,
                        status_text(d.gpu, d.gpu_cause),
                        opt_s(d.gpu_event_s),
                        cmp.reference,
                        status_text(d.reference, d.reference_cause),
                        opt_s(d.reference_event_s)
                    )?;
                }
            }
            writeln!(
                f,
                "  (cpu f32 itself agrees in status with cpu f64 for {}/{})",
                c.f32_vs_f64.status_agree, c.f32_vs_f64.samples
            )?;
            writeln!(
                f,
                "  {:<26} | {:^30} | {:^30} | {:^21}",
                "", "gpu vs cpu f32", "gpu vs cpu f64", "cpu f32 vs cpu f64"
            )?;
            writeln!(
                f,
                "  {:<26} | {:>9} {:>9} {:>10} | {:>9} {:>9} {:>10} | {:>9} {:>11}",
                "metric",
                "max abs",
                "max rel",
                "beyond",
                "max abs",
                "max rel",
                "beyond",
                "max abs",
                "max rel"
            )?;
            let ms = c
                .vs_f32
                .metrics
                .iter()
                .zip(&c.vs_f64.metrics)
                .zip(&c.f32_vs_f64.metrics);
            for ((a, b), r) in ms {
                writeln!(
                    f,
                    "  {:<26} | {:>9.2e} {:>9.2e} {:>10} | {:>9.2e} {:>9.2e} {:>10} | {:>9.2e} {:>11.2e}",
                    a.name,
                    a.max_abs,
                    a.max_rel,
                    format!("{}/{}", a.beyond, a.judged),
                    b.max_abs,
                    b.max_rel,
                    format!("{}/{}", b.beyond, b.judged),
                    r.max_abs,
                    r.max_rel
                )?;
            }
            writeln!(
                f,
                "  (max abs/rel over every status-agreeing sample; beyond/judged: the peak ratios and input peaks and RMS of runs that stopped early are not judged)"
            )?;
            // Per sample only where the samples are judged (not for a chaotic controller).
            let judged_samples = if c.chaotic() {
                &[][..]
            } else {
                &c.vs_f32.metrics[..]
            };
            for m in judged_samples {
                for (sample, d, own) in &m.misses {
                    let own = own.map_or("unknown".to_string(), |o| format!("{o:.3e}"));
                    writeln!(
                        f,
                        "  miss: {} of sample {sample} differs from cpu f32 by {d:.3e}, beyond the tolerance (cpu f32 vs cpu f64 there: {own})",
                        m.name
                    )?;
                }
                for (sample, d, own) in &m.rounding {
                    writeln!(
                        f,
                        "  note: {} of sample {sample} differs from cpu f32 by {d:.3e}, beyond the tolerance, but cpu f32 differs from cpu f64 there by {own:.3e} (as much, within a factor {ROUNDING_FACTOR}): f32 rounding, not counted",
                        m.name
                    )?;
                }
            }
        }
        let failures = self.failures();
        writeln!(f)?;
        if failures.is_empty() {
            writeln!(f, "result: PASS")?;
        } else {
            writeln!(f, "result: FAIL")?;
            for x in failures {
                writeln!(f, "  {x}")?;
            }
        }
        // Where CPU f32 itself fails against CPU f64, f32 rounding decides the runs (a chaotic
        // loop: a saturated loop without a barrier over a long horizon, say): the backend's
        // sample-by-sample differences there say nothing about its transcription, so its status
        // distribution is judged instead (`ControllerReport::distribution_failures`).
        for c in &self.controllers {
            let own = c.f32_vs_f64.failures();
            if let Some(first) = own.first() {
                writeln!(
                    f,
                    "  note: {}: cpu f32 itself fails against cpu f64 ({} rules, e.g. {first}): f32 rounding decides these runs, so the status distributions are judged (each status within 3 binomial standard deviations of cpu f32's and cpu f64's), not the samples",
                    c.controller,
                    own.len()
                )?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::{BatchResult, TraceRequest};
    use crate::scenario::{paper_instance, paper_setup};

    /// The CPU f32 path with the status of one instance changed.
    struct Flip(usize);

    impl Backend for Flip {
        fn name(&self) -> &'static str {
            "flip"
        }
        fn device(&self) -> String {
            "test".into()
        }
        fn run(
            &self,
            setup: &Setup<f64>,
            instances: &[Instance<f64>],
            traces: &[TraceRequest],
        ) -> Result<BatchResult, BackendError> {
            let mut r = CpuBackend::new(Precision::F32).run(setup, instances, traces)?;
            let o = &mut r.outcomes[self.0];
            o.status = if o.status == Status::Diverged {
                Status::Ok
            } else {
                Status::Diverged
            };
            Ok(r)
        }
    }

    fn instances(n: u32) -> Vec<Instance<f64>> {
        (0..n)
            .map(|i| {
                let mut inst = paper_instance();
                inst.sample = i;
                inst.eta0[0] += 0.01 * i as f64;
                inst
            })
            .collect()
    }

    /// A miss against CPU f32 on one sample's metric is f32 rounding where CPU f32 differs from
    /// CPU f64 there by as much (within `ROUNDING_FACTOR`), and a miss otherwise; rounding is
    /// noted and not counted, a miss fails a run of 40 (whose f32 rule allows none).
    #[test]
    fn a_miss_as_large_as_the_samples_own_f32_rounding_is_rounding() {
        let mut short = paper_setup("tblf");
        short.steps = 100;
        let insts = instances(40);
        let base = CpuBackend::new(Precision::F64)
            .run(&short, &insts, &[])
            .unwrap()
            .outcomes;
        let iae = |o: &[Outcome], k: usize, x: f64| {
            let mut o = o.to_vec();
            o[k].channels[1].iae = x;
            o
        };
        let v = base[7].channels[1].iae;
        // CPU f32 is off CPU f64 by 2e-2 relative on sample 7; the backend is off CPU f32 by
        // 1e-1 (5 times, rounding) or by 0.5 (25 times, a miss).
        let (c64, c32) = (base.clone(), iae(&base, 7, v * 1.02));
        for (gpu_rel, rounding) in [(0.1, true), (0.5, false)] {
            let gpu = iae(&c32, 7, v * 1.02 + v * gpu_rel);
            let c = Comparison::new("cpu f32", TOL_VS_F32, &gpu, &c32, Some(&c64), &insts);
            let m = c.metrics.iter().find(|m| m.name == "theta_e.iae").unwrap();
            assert_eq!(m.rounding.len(), usize::from(rounding), "{gpu_rel}");
            assert_eq!(m.beyond, usize::from(!rounding), "{gpu_rel}");
            assert_eq!(c.failures().is_empty(), rounding, "{:?}", c.failures());
            if let Some(&(sample, d, own)) = m.rounding.first() {
                assert_eq!(sample, 7);
                assert!((d - v * gpu_rel).abs() < 1e-12 * v && (own - v * 0.02).abs() < 1e-12 * v);
            }
            // Without the rounding reference the same difference is a miss.
            let plain = Comparison::new("cpu f32", TOL_VS_F32, &gpu, &c32, None, &insts);
            assert!(!plain.failures().is_empty());
        }
    }

    /// A chaotic controller (CPU f32 itself off CPU f64) is judged on its status distribution:
    /// counts within three binomial standard deviations pass, counts beyond fail, whatever the
    /// samples say.
    #[test]
    fn a_chaotic_controller_is_judged_on_its_status_distribution() {
        let empty = |tol| Comparison {
            reference: "cpu f64".into(),
            tolerance: tol,
            samples: 256,
            status_agree: 256,
            counts: [[0; 5]; 5],
            disagreements: Vec::new(),
            metrics: Vec::new(),
        };
        let (bv, dv) = (
            Status::BoundViolated.code() as usize,
            Status::Diverged.code() as usize,
        );
        let mut counts = [[0usize; 5]; 3];
        for (k, (a, b)) in [(138, 118), (148, 108), (146, 110)].into_iter().enumerate() {
            (counts[k][bv], counts[k][dv]) = (a, b);
        }
        let mut c = ControllerReport {
            controller: "ft_quadratic".into(),
            vs_f32: Comparison {
                reference: "cpu f32".into(),
                status_agree: 234,
                ..empty(TOL_VS_F32)
            },
            vs_f64: Comparison {
                status_agree: 236,
                ..empty(TOL_VS_F64)
            },
            f32_vs_f64: Comparison {
                status_agree: 242,
                ..empty(TOL_VS_F64)
            },
            status_counts: counts,
        };
        assert!(c.chaotic());
        // 138 against 148 of 256 (p = 0.56): the bound is 3 sqrt(2 256 0.56 0.44) + 1 = 34.7.
        assert!(c.failures().is_empty(), "{:?}", c.failures());
        c.status_counts[0][bv] = 100;
        c.status_counts[0][dv] = 156;
        let f = c.failures();
        assert!(
            f.iter()
                .any(|x| x.starts_with("bound_violated runs: 100 against 148")),
            "{f:?}"
        );
        // Not chaotic: the per-sample rules apply (234 of 256 is under 99 %).
        c.f32_vs_f64.status_agree = 256;
        assert!(!c.chaotic());
        assert!(c
            .failures()
            .iter()
            .any(|x| x.contains("status agrees with cpu f32 for 234/256")));
    }

    #[test]
    fn verify_the_f32_path_against_itself_passes_and_lists_nothing() {
        let mut setup = paper_setup("tblf");
        setup.steps = 100;
        let r = verify(
            &[("tblf".into(), setup)],
            &instances(4),
            &CpuBackend::new(Precision::F32),
        )
        .unwrap();
        assert!(r.passed(), "{r}");
        let c = &r.controllers[0];
        assert_eq!(c.vs_f32.status_agree, 4);
        assert!(c
            .vs_f32
            .metrics
            .iter()
            .all(|m| m.max_abs == 0.0 && m.beyond == 0));
        // 24 of the ideal loop, per input the command peak and the time beyond the limits, and
        // the four divergence-limit ratios.
        assert_eq!(c.vs_f32.metrics.len(), 34);
        assert!(format!("{r}").contains("result: PASS"));
    }

    #[test]
    fn limit_ratios_are_judged_on_completed_runs_only() {
        for name in crate::sim::outcome::LIMIT_NAMES {
            let m = format!("limit_ratio.{name}");
            assert!(judged(&m, true) && !judged(&m, false), "{m}");
        }
    }

    #[test]
    fn command_peaks_are_never_judged_and_saturated_time_only_on_completed_runs() {
        assert!(!judged("tau_q.peak_cmd", true) && !judged("tau_q.peak_cmd", false));
        assert!(judged("tau_q.sat_time_s", true) && !judged("tau_q.sat_time_s", false));
        assert!(judged("tau_q.peak_abs", true) && !judged("tau_q.peak_abs", false));
        assert!(judged("rho_e.iae", false));
    }

    #[test]
    fn verify_lists_a_sample_that_fails_on_one_path_only_and_fails() {
        let mut setup = paper_setup("tblf");
        setup.steps = 100;
        let r = verify(&[("tblf".into(), setup)], &instances(5), &Flip(3)).unwrap();
        let c = &r.controllers[0];
        assert_eq!(c.vs_f32.disagreements.len(), 1);
        assert_eq!(
            (
                c.vs_f32.disagreements[0].index,
                c.vs_f32.disagreements[0].sample
            ),
            (3, 3)
        );
        assert_eq!(c.vs_f64.disagreements.len(), 1);
        assert!(!r.passed());
        let text = format!("{r}");
        assert!(
            text.contains("sample 3 (#3)") && text.contains("result: FAIL"),
            "{text}"
        );
    }

    #[test]
    fn allowance_rounds_the_fraction() {
        assert_eq!(Comparison::allowance(0.99, 1), 0);
        assert_eq!(Comparison::allowance(0.99, 32), 0);
        assert_eq!(Comparison::allowance(0.99, 256), 3);
        assert_eq!(Comparison::allowance(0.97, 32), 1);
        assert_eq!(Comparison::allowance(1.0, 1000), 0);
    }
}
