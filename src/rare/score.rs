//! The score of a simulation run for a failure event: one number, below 0 exactly when the run
//! has the event, that ranks every failing run below every passing one and is graded within
//! each, so that a search can climb towards a failure and an estimator can set thresholds
//! between passing runs.
//!
//! With `r = max_j peak_ratio_j` (the largest `max_t |z_j|/beta_j(t)` of the three error channels,
//! `+inf` when it is NaN), `T` the horizon [s] and `t` the time [s] a run stopped:
//!
//! | run                                             | score                        | range         |
//! |-------------------------------------------------|------------------------------|---------------|
//! | passes `leave_funnel` (status `ok`)             | `1 - r` (today's margin)     | (0, 1]        |
//! | passes `breach_or_diverge`                      | `1 / (1 + r)`                | (0, 1]        |
//! | has the event and reached the horizon (`bound_violated`, `leave_funnel` only) | `-(1 - 1/r)/2 - 1e-12` | (-1/2, 0) |
//! | has the event and stopped at `t` (`barrier_breached`, `diverged`, `infeasible_at_t0`) | `-1/2 - (1 - t/T)/2` | [-1, -1/2] |
//!
//! So a passing run is graded by how close it came to its funnels, a failing run that ran to the
//! horizon by how far it left them, and a run that stopped by how early it stopped (a run that
//! diverges at 1.2 s scores -0.98 at T = 60 s, whatever its funnel margin). `breach_or_diverge`
//! passes runs with `r >= 1` (a controller without barrier may leave its funnel and go on),
//! hence its `1/(1+r)`, a decreasing map of `r` into (0, 1] for every `r >= 0`.
//!
//! The outcome does not record how close a passing run came to the divergence limits (peak
//! speeds and rates are not part of [`Outcome`]), so passing runs are graded on the funnels only.

use crate::sim::{Outcome, Status};

/// Which runs count as failures.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
#[clap(rename_all = "snake_case")]
pub enum Event {
    /// Every status but `ok` (the requirement `max_p_leave_funnel`).
    LeaveFunnel,
    /// `barrier_breached` or `diverged` (the requirement `max_p_breach_or_diverge`).
    BreachOrDiverge,
}

impl Event {
    pub fn name(self) -> &'static str {
        match self {
            Event::LeaveFunnel => "leave_funnel",
            Event::BreachOrDiverge => "breach_or_diverge",
        }
    }

    /// Whether a run of `status` has the event.
    pub fn fails(self, status: Status) -> bool {
        match self {
            Event::LeaveFunnel => status.left_funnel(),
            Event::BreachOrDiverge => {
                matches!(status, Status::BarrierBreached | Status::Diverged)
            }
        }
    }
}

/// The largest peak ratio `max_t |z|/beta` of the three channels (`+inf` for NaN).
pub fn peak_ratio(o: &Outcome) -> f64 {
    o.channels
        .iter()
        .map(|c| {
            if c.peak_ratio.is_nan() {
                f64::INFINITY
            } else {
                c.peak_ratio
            }
        })
        .fold(0.0, f64::max)
}

/// The score of outcome `o` for `event` over a horizon of `horizon_s` seconds (see the module
/// documentation): `< 0` exactly when `event.fails(o.status)`.
pub fn score(o: &Outcome, event: Event, horizon_s: f64) -> f64 {
    let r = peak_ratio(o);
    if !event.fails(o.status) {
        let s = match event {
            Event::LeaveFunnel => 1.0 - r,
            Event::BreachOrDiverge => 1.0 / (1.0 + r),
        };
        return s.max(f64::MIN_POSITIVE);
    }
    match o.status {
        Status::BoundViolated => {
            let r = r.max(1.0);
            -0.5 * (1.0 - 1.0 / r) - 1e-12
        }
        _ => {
            let t = o.event_time_s.unwrap_or(o.t_end_s);
            let early = if horizon_s > 0.0 {
                (1.0 - t / horizon_s).clamp(0.0, 1.0)
            } else {
                0.0
            };
            -0.5 - 0.5 * early
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{ChannelOutcome, InputOutcome};

    fn outcome(status: Status, r: f64, t: Option<f64>) -> Outcome {
        let ch = ChannelOutcome {
            settling_time_s: None,
            peak_ratio: r,
            first_violation_s: None,
            time_outside_s: 0.0,
            iae: 0.0,
        };
        let inp = InputOutcome {
            peak_abs: 0.0,
            rms: 0.0,
        };
        Outcome {
            status,
            event_time_s: t,
            t_end_s: t.unwrap_or(60.0),
            steps: 0,
            channels: [ch; 3],
            inputs: [inp; 3],
            min_rho_e_m: 1.0,
            diverge_cause: None,
        }
    }

    #[test]
    fn synthetic_ordering() {
        let ev = Event::LeaveFunnel;
        let s = |o: Outcome| score(&o, ev, 60.0);
        let ok_far = s(outcome(Status::Ok, 0.2, None));
        let ok_near = s(outcome(Status::Ok, 0.99, None));
        let bv_near = s(outcome(Status::BoundViolated, 1.0, None));
        let bv_far = s(outcome(Status::BoundViolated, 5.0, None));
        let late = s(outcome(Status::Diverged, f64::NAN, Some(50.0)));
        let early = s(outcome(Status::BarrierBreached, 0.5, Some(1.2)));
        let t0 = s(outcome(Status::InfeasibleAtT0, 1.3, Some(0.0)));
        let order = [ok_far, ok_near, bv_near, bv_far, late, early, t0];
        assert!(order.windows(2).all(|w| w[0] > w[1]), "{order:?}");
        assert!(ok_near > 0.0 && bv_near < 0.0);
        assert_eq!(t0, -1.0);
        // breach_or_diverge passes bound_violated and infeasible runs, graded by r.
        let b = |o: Outcome| score(&o, Event::BreachOrDiverge, 60.0);
        let pass = [
            b(outcome(Status::Ok, 0.1, None)),
            b(outcome(Status::Ok, 0.9, None)),
            b(outcome(Status::BoundViolated, 3.0, None)),
            b(outcome(Status::InfeasibleAtT0, 30.0, Some(0.0))),
        ];
        assert!(
            pass.windows(2).all(|w| w[0] > w[1]) && pass[3] > 0.0,
            "{pass:?}"
        );
        assert!(b(outcome(Status::Diverged, 0.1, Some(59.9))) < 0.0);
    }
}
