//! The per-run outcome, accumulated online while integrating (no stored trajectory).

use crate::Real;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Ran to the horizon inside every funnel.
    Ok,
    /// Ran to the horizon but left a funnel at some time: a controller without a barrier, or a
    /// barrier controller whose measured errors stayed inside while the true ones did not.
    BoundViolated,
    /// A barrier controller reached `|z| >= beta`, where it is undefined; stopped there.
    BarrierBreached,
    /// NaN/Inf, or a state past a study limit; stopped there.
    Diverged,
    /// The start is already outside a funnel; not integrated.
    InfeasibleAtT0,
}

impl Status {
    pub const ALL: [Status; 5] = [
        Status::Ok,
        Status::BoundViolated,
        Status::BarrierBreached,
        Status::Diverged,
        Status::InfeasibleAtT0,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::BoundViolated => "bound_violated",
            Status::BarrierBreached => "barrier_breached",
            Status::Diverged => "diverged",
            Status::InfeasibleAtT0 => "infeasible_at_t0",
        }
    }

    pub fn from_name(s: &str) -> Option<Status> {
        Status::ALL.into_iter().find(|x| x.name() == s)
    }

    /// Numeric code shared with the shaders (the index in [`Status::ALL`]).
    pub fn code(self) -> u32 {
        Status::ALL.iter().position(|&x| x == self).unwrap() as u32
    }

    pub fn from_code(c: u32) -> Option<Status> {
        Status::ALL.get(c as usize).copied()
    }

    /// Whether the run left a funnel (every status but `Ok`).
    pub fn left_funnel(self) -> bool {
        self != Status::Ok
    }
}

/// Why a run counts as diverged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DivergeCause {
    /// NaN or Inf in the state or the inputs.
    NonFinite,
    /// `|x|`, `|y|` or `|z|` past `max_abs_position_m`.
    Position,
    /// `|theta|` past `max_abs_pitch_rad` (the model's pole at pi/2).
    Pitch,
    /// A linear speed past `max_speed_mps`.
    Speed,
    /// An angular rate past `max_rate_radps`.
    Rate,
    /// NaN or Inf in a law-file controller's outputs or states (or in the state it drove).
    LawNonFinite,
    /// `|phi|` past `max_abs_roll_rad` (the 6-DOF plant).
    Roll,
}

impl DivergeCause {
    pub const ALL: [DivergeCause; 7] = [
        DivergeCause::NonFinite,
        DivergeCause::Position,
        DivergeCause::Pitch,
        DivergeCause::Speed,
        DivergeCause::Rate,
        DivergeCause::LawNonFinite,
        DivergeCause::Roll,
    ];

    pub fn name(self) -> &'static str {
        match self {
            DivergeCause::NonFinite => "non_finite",
            DivergeCause::Position => "position",
            DivergeCause::Pitch => "pitch",
            DivergeCause::Speed => "speed",
            DivergeCause::Rate => "rate",
            DivergeCause::LawNonFinite => "law_nonfinite",
            DivergeCause::Roll => "roll",
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|x| x.name() == s)
    }

    /// Numeric code shared with the shaders (index in [`DivergeCause::ALL`]).
    pub fn code(self) -> u32 {
        Self::ALL.iter().position(|&x| x == self).unwrap() as u32
    }

    pub fn from_code(c: u32) -> Option<Self> {
        Self::ALL.get(c as usize).copied()
    }
}

/// Where a funnel was seen to be left.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BreachSource {
    /// The controller's barrier saw it on its (measured) errors: the run stopped there.
    Measured,
    /// Only the true errors left a funnel (the controller did not see it, or has no barrier).
    True,
}

impl BreachSource {
    pub fn name(self) -> &'static str {
        match self {
            BreachSource::Measured => "measured",
            BreachSource::True => "true",
        }
    }
}

/// How the integration loop ended, before it becomes a [`Status`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    Ok,
    BoundViolated,
    /// Barrier breach in the channels of the bit mask.
    Breach(u32),
    Diverged(DivergeCause),
    Infeasible,
}

/// Outcome of one error channel (rho_e [m], theta_e [rad], psi_e [rad]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ChannelOutcome {
    /// First time [s] after which `|z|` stays inside the settling band to the horizon; `None` when
    /// it is outside at the horizon or the run stopped early.
    pub settling_time_s: Option<f64>,
    /// `max_t |z|/beta` (the robustness margin is `1 - peak_ratio`).
    pub peak_ratio: f64,
    /// First time [s] with `|z| >= beta`.
    pub first_violation_s: Option<f64>,
    /// Time [s] spent with `|z| >= beta`.
    pub time_outside_s: f64,
    /// Integral of `|z|` [unit s].
    pub iae: f64,
}

impl ChannelOutcome {
    pub fn margin(&self) -> f64 {
        1.0 - self.peak_ratio
    }
}

/// Outcome of one input (tau_u [N], tau_q [N m], tau_r [N m]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct InputOutcome {
    /// Largest `|tau|` the plant received.
    pub peak_abs: f64,
    /// Root mean square of what the plant received over `[0, t_end_s]` (`peak_abs` when
    /// `t_end_s` is 0).
    pub rms: f64,
    /// Largest `|tau|` the controller asked for.
    pub peak_cmd: f64,
    /// Fraction of `[0, t_end_s]` (the window of `rms`) the actuator saturated: the command it
    /// received was beyond the limits it applied, in [0, 1] (0 when `t_end_s` is 0).
    pub sat_frac: f64,
}

/// Outcome of one run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Outcome {
    pub status: Status,
    /// Time [s] of the breach, divergence or infeasibility; `None` for runs that reached the horizon.
    pub event_time_s: Option<f64>,
    /// Time [s] the run reached.
    pub t_end_s: f64,
    /// RK4 steps taken.
    pub steps: u32,
    pub channels: [ChannelOutcome; 3],
    pub inputs: [InputOutcome; 3],
    /// Smallest `rho_e` [m] seen (the theta and psi channels divide by it).
    pub min_rho_e_m: f64,
    /// Why the run diverged (only for `Status::Diverged`).
    pub diverge_cause: Option<DivergeCause>,
    /// Whether a funnel was left as the controller's barrier saw it, or only in the true errors
    /// (`None`: it never was).
    pub breach_source: Option<BreachSource>,
    /// How close the run came to each divergence limit: the peak over its step points of
    /// `max(|x|, |y|, |z|) / max_abs_position_m`, `|theta| / max_abs_pitch_rad`,
    /// `max(|u|, |v|, |w|) / max_speed_mps` and `max(|q|, |r|) / max_rate_radps` ([`LIMIT_NAMES`]);
    /// below 1 for a run that did not diverge, above 1 in the quantity that diverged (0 for a
    /// state never finite). Not a column of samples.parquet (a row read back from it has 0); the
    /// rare-event score grades with it.
    #[serde(default)]
    pub limit_ratio: [f64; 4],
    /// Largest `|phi|` [rad] over the run's step points: the 6-DOF plant's roll (`None` for the
    /// 5-DOF plant, which does not roll; the column `peak_roll_rad` of a 6-DOF study's
    /// samples.parquet).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_roll_rad: Option<f64>,
}

/// The divergence limits of [`Outcome::limit_ratio`], in order ("pitch": pitch or roll,
/// whichever is nearer its limit).
pub const LIMIT_NAMES: [&str; 4] = ["position", "pitch", "speed", "rate"];

/// The four ratios of [`Outcome::limit_ratio`] at the state `x` (in `T`, the same operations on
/// the CPU and in the shader's `acc_observe_limits`).
#[inline]
pub fn limit_ratios<T: Real>(x: &crate::sim::State<T>, l: &crate::sim::Limits<T>) -> [T; 4] {
    // The largest `|v|` by comparisons (a NaN first stays NaN), as the shader writes it.
    let largest = |v: &[T]| {
        let mut m = v[0].abs();
        for &y in &v[1..] {
            if y.abs() > m {
                m = y.abs();
            }
        }
        m
    };
    let x = x.as_slice();
    [
        largest(&x[0..3]) / l.max_abs_position_m,
        {
            // Pitch or, for the 6-DOF plant, roll: the larger (0 roll: pitch alone).
            let pitch = x[3].abs() / l.max_abs_pitch_rad;
            let roll = x[crate::sim::state::PHI].abs() / l.max_abs_roll_rad;
            if roll > pitch {
                roll
            } else {
                pitch
            }
        },
        largest(&x[5..8]) / l.max_speed_mps,
        largest(&x[8..10]) / l.max_rate_radps,
    ]
}

impl Outcome {
    /// Smallest robustness margin over the three channels.
    pub fn margin(&self) -> f64 {
        self.channels
            .iter()
            .map(|c| c.margin())
            .fold(f64::INFINITY, f64::min)
    }
}

/// Online accumulator in the integration's float type, mirrored by the shader.
#[derive(Debug, Clone, Copy)]
pub struct Accumulator<T> {
    pub peak_ratio: [T; 3],
    pub first_violation: [Option<u32>; 3],
    pub outside_steps: [u32; 3],
    pub last_outside_band: [Option<u32>; 3],
    pub iae: [T; 3],
    pub tau_peak: [T; 3],
    pub tau_sq: [T; 3],
    pub min_rho: T,
    /// Largest `|command|` per input.
    pub cmd_peak: [T; 3],
    /// Step intervals with the actuator saturated.
    pub sat_steps: [u32; 3],
    /// The controller's stand-off `rho_d` [m] (0 but for `rho_standoff_m`): `z[0] + rho_d` is
    /// `rho_e`.
    pub rho_d: T,
    /// Peak of each ratio of [`limit_ratios`] over the step points observed.
    pub limit_peak: [T; 4],
    /// Peak `|phi|` [rad] over the step points observed (0 for the 5-DOF plant).
    pub roll_peak: T,
    /// The integrands of the step begun at the last recorded point, added by
    /// [`Accumulator::commit`] once that step is complete: a run that stops inside the step
    /// integrates over `[0, t_end]` alone.
    pub pending: Pending<T>,
}

/// What one step interval adds to the integrals of an [`Accumulator`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pending<T> {
    /// `|z_j| dt` and `tau_j^2 dt`.
    pub iae: [T; 3],
    pub tau_sq: [T; 3],
    /// Whether the interval counts as outside funnel `j` / with input `j` saturated.
    pub outside: [bool; 3],
    pub sat: [bool; 3],
}

impl<T: Real> Pending<T> {
    /// An interval that adds nothing.
    pub fn none() -> Self {
        Pending {
            iae: [T::zero(); 3],
            tau_sq: [T::zero(); 3],
            outside: [false; 3],
            sat: [false; 3],
        }
    }
}

impl<T: Real> Accumulator<T> {
    pub fn new() -> Self {
        Accumulator {
            peak_ratio: [T::zero(); 3],
            first_violation: [None; 3],
            outside_steps: [0; 3],
            last_outside_band: [None; 3],
            iae: [T::zero(); 3],
            tau_peak: [T::zero(); 3],
            tau_sq: [T::zero(); 3],
            min_rho: T::c(f64::INFINITY),
            cmd_peak: [T::zero(); 3],
            sat_steps: [0; 3],
            rho_d: T::zero(),
            pending: Pending::none(),
            limit_peak: [T::zero(); 4],
            roll_peak: T::zero(),
        }
    }

    /// Records how close the state `x` at a step point is to the divergence limits (a NaN
    /// ratio is skipped: it never compares greater).
    #[inline]
    pub fn observe_limits(&mut self, x: &crate::sim::State<T>, limits: &crate::sim::Limits<T>) {
        let r = limit_ratios(x, limits);
        let roll = x[crate::sim::state::PHI].abs();
        if roll > self.roll_peak {
            self.roll_peak = roll;
        }
        for (p, v) in self.limit_peak.iter_mut().zip(r) {
            if v > *p {
                *p = v;
            }
        }
    }

    /// Records step point `k` with errors `z`, bounds `beta`, settling bands `band` and inputs `tau`.
    /// `integrate` says whether the interval `[t_k, t_k + dt]` counts for the integrals (left
    /// Riemann sums: every step point but the last); its terms wait in [`Accumulator::pending`]
    /// until the step is complete ([`Accumulator::commit`]).
    #[inline]
    #[allow(clippy::too_many_arguments)] // the shader's twin takes the same scalars; a struct would only rename them
    pub fn observe(
        &mut self,
        k: u32,
        z: [T; 3],
        beta: [T; 3],
        band: [T; 3],
        tau: [T; 3],
        dt: T,
        integrate: bool,
    ) {
        for j in 0..3 {
            let a = z[j].abs();
            let ratio = a / beta[j];
            if ratio > self.peak_ratio[j] {
                self.peak_ratio[j] = ratio;
            }
            if ratio >= T::one() {
                self.first_violation[j].get_or_insert(k);
            }
            self.pending.outside[j] = integrate && ratio >= T::one();
            if a > band[j] {
                self.last_outside_band[j] = Some(k);
            }
            let ta = tau[j].abs();
            if ta > self.tau_peak[j] {
                self.tau_peak[j] = ta;
            }
            (self.pending.iae[j], self.pending.tau_sq[j]) = if integrate {
                (a * dt, tau[j] * tau[j] * dt)
            } else {
                (T::zero(), T::zero())
            };
        }
        // `z[0]` is `rho_e - rho_d`; the metric is of `rho_e` itself.
        let rho_e = if self.rho_d != T::zero() {
            z[0] + self.rho_d
        } else {
            z[0]
        };
        if rho_e < self.min_rho {
            self.min_rho = rho_e;
        }
    }

    /// Records the controller's command `cmd` at a step point and whether each actuator is
    /// saturated over the interval from it (`integrate`: as for [`Accumulator::observe`]).
    #[inline]
    pub fn observe_command(&mut self, cmd: [T; 3], beyond: [bool; 3], integrate: bool) {
        for j in 0..3 {
            let a = cmd[j].abs();
            if a > self.cmd_peak[j] {
                self.cmd_peak[j] = a;
            }
            self.pending.sat[j] = integrate && beyond[j];
        }
    }

    /// The step begun at the last recorded point is complete: its terms join the integrals.
    #[inline]
    pub fn commit(&mut self) {
        let p = std::mem::replace(&mut self.pending, Pending::none());
        for j in 0..3 {
            self.iae[j] += p.iae[j];
            self.tau_sq[j] += p.tau_sq[j];
            self.outside_steps[j] += u32::from(p.outside[j]);
            self.sat_steps[j] += u32::from(p.sat[j]);
        }
    }

    /// The outcome of a run that reached step `k_end` at time `t_end` with `status`.
    /// A breach marks the first violation of the breached channels at the breach time, even when
    /// it happened at an inner RK4 stage between step points.
    pub fn finish(
        &self,
        end: End,
        event_time_s: Option<f64>,
        k_end: u32,
        steps_total: u32,
        dt: f64,
    ) -> Outcome {
        let (status, diverge_cause, breach_mask) = match end {
            End::Ok => (Status::Ok, None, 0),
            End::BoundViolated => (Status::BoundViolated, None, 0),
            End::Breach(mask) => (Status::BarrierBreached, None, mask),
            End::Diverged(c) => (Status::Diverged, Some(c), 0),
            End::Infeasible => (Status::InfeasibleAtT0, None, 0),
        };
        let completed = matches!(status, Status::Ok | Status::BoundViolated);
        // The integrals cover `[0, t_end]`: the `k_end` complete steps (a breach at an inner
        // stage of the step from `k_end` leaves that step's terms pending, uncounted).
        let t_end = k_end as f64 * dt;
        let channels = std::array::from_fn(|j| ChannelOutcome {
            settling_time_s: if !completed {
                None
            } else {
                match self.last_outside_band[j] {
                    None => Some(0.0),
                    Some(k) if k < steps_total => Some((k + 1) as f64 * dt),
                    Some(_) => None,
                }
            },
            peak_ratio: self.peak_ratio[j].to_f64(),
            first_violation_s: match (self.first_violation[j], breach_mask >> j & 1 == 1) {
                (Some(k), _) => Some(k as f64 * dt),
                (None, true) => event_time_s,
                (None, false) => None,
            },
            time_outside_s: self.outside_steps[j] as f64 * dt,
            iae: self.iae[j].to_f64(),
        });
        let inputs = std::array::from_fn(|j| InputOutcome {
            peak_abs: self.tau_peak[j].to_f64(),
            rms: if t_end > 0.0 {
                (self.tau_sq[j].to_f64() / t_end).sqrt()
            } else {
                self.tau_peak[j].to_f64()
            },
            peak_cmd: self.cmd_peak[j].to_f64(),
            sat_frac: if k_end > 0 {
                self.sat_steps[j] as f64 / k_end as f64
            } else {
                0.0
            },
        });
        let breach_source = if breach_mask != 0 {
            Some(BreachSource::Measured)
        } else if self.first_violation.iter().any(|v| v.is_some()) {
            Some(BreachSource::True)
        } else {
            None
        };
        Outcome {
            status,
            event_time_s,
            t_end_s: t_end,
            steps: k_end,
            channels,
            inputs,
            min_rho_e_m: self.min_rho.to_f64(),
            diverge_cause,
            breach_source,
            limit_ratio: self.limit_peak.map(|v| v.to_f64()),
            peak_roll_rad: None,
        }
    }
}

impl<T: Real> Default for Accumulator<T> {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod limit_tests {
    use super::*;
    use crate::sim::{Limits, State};

    /// Each ratio is its largest component over its limit; the accumulator keeps the peak of
    /// each separately, and a NaN state changes nothing.
    #[test]
    fn limit_ratios_and_their_peaks() {
        let l = Limits::<f64>::default();
        let mut x = State::<f64>::from_element(0.0);
        x[0] = 10.0;
        x[2] = -2000.0;
        x[3] = -0.725;
        x[6] = 25.0;
        x[9] = -5.0;
        let r = limit_ratios(&x, &l);
        assert_eq!(r, [0.2, 0.5, 0.5, 0.1]);
        let mut acc = Accumulator::<f64>::new();
        acc.observe_limits(&x, &l);
        x[3] = 0.145;
        x[8] = 40.0;
        acc.observe_limits(&x, &l);
        assert_eq!(acc.limit_peak, [0.2, 0.5, 0.5, 0.8]);
        x[0] = f64::NAN;
        acc.observe_limits(&x, &l);
        assert_eq!(acc.limit_peak[0], 0.2);
    }
}
