//! The score of a simulation run for a failure event: one number, below 0 exactly when the run
//! has the event, that ranks every failing run below every passing one and is graded within
//! each, so that a search can climb towards a failure and an estimator can set thresholds
//! between passing runs.
//!
//! With `r_j = max_t |z_j|/beta_j(t)` the peak ratio of error channel `j` (rho, theta, psi;
//! `+inf` when NaN), `r = max_j r_j`, `m(r) = max(1 - r, 2e-6/(1 + r))` (the channel margin
//! `1 - r` while it is positive, then a small positive value decreasing in `r`), `T` the
//! horizon [s], `t` the time [s] a run stopped, and the input effort
//! `e = max(peak|tau_u|/(d11 v_max), peak|tau_q|/(d55 w_max), peak|tau_r|/(d66 w_max))` (the peak
//! commanded inputs over the force and torques that would hold the nominal vehicle at the speed and rate
//! limits against its linear damping; dimensionless):
//!
//! | run                                             | score                                   | range      |
//! |-------------------------------------------------|-----------------------------------------|------------|
//! | passes the event                                | `(m(r_rho) m(r_theta) m(r_psi) g / (1 + e))^(1/4)` | (0, 1] |
//! | has the event and reached the horizon (`bound_violated`, `leave_funnel` only) | `-(1 - 1/r)/2 - 1e-12` | (-1/2, 0) |
//! | has the event and stopped at `t` (`barrier_breached`, `diverged`, `infeasible_at_t0`) | `-1/2 - (1 - t/T)/2` | [-1, -1/2] |
//!
//! with `g = m(d)` for `breach_or_diverge` and `g = 1` for `leave_funnel`, where `d = max_i
//! limit_ratio_i` is how close the run came to the divergence limits (peak `max(|x|,|y|,|z|)`,
//! `|theta|`, speed and rate over `max_abs_position_m`, `max_abs_pitch_rad`, `max_speed_mps`,
//! `max_rate_radps`; [`Outcome::limit_ratio`]), so that a controller without a barrier, which
//! fails `breach_or_diverge` only by diverging, is graded by how close it came.
//!
//! So every failing run ranks below every passing one; a passing run is graded by how close it
//! came to its funnels and how hard the controller had to push, a failing run that ran to the
//! horizon by how far it left its funnels, and a run that stopped by how early it stopped (a run
//! that diverges at 1.2 s scores -0.99 at T = 60 s, whatever its funnel margin).
//! `breach_or_diverge` also passes runs with `r_j >= 1` (a controller without barrier may leave
//! its funnel and go on), which `m` ranks below every run inside its funnels.
//!
//! Why not today's margin `min_j (1 - r_j)` alone: with the default funnels the rho channel
//! starts at `r = 0.82` (docs/errata.md) and keeps that peak in almost every run, so the smallest
//! margin is the same 0.18 over most of the uncertainty space; and a run on its way to the speed
//! limit keeps every funnel margin until the step it diverges (studies/rare.toml: the three peak
//! ratios stay at 0.824, 0.419 and 0.536 from m11 = 24.9 kg to 25.157 kg, the last value before
//! the divergence, while peak |tau_u| grows from 1258 N to 4498 N). The input effort and, for
//! `breach_or_diverge`, the divergence margin `g` grade such runs.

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

/// What the score needs of the study besides the outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scale {
    /// Horizon [s].
    pub horizon_s: f64,
    /// `d11 v_max` [N], `d55 w_max` [N m], `d66 w_max` [N m] of the nominal vehicle and the
    /// study limits: the input scales of the effort term.
    pub input_scale: [f64; 3],
}

impl Scale {
    pub fn of(study: &crate::study::Study) -> Self {
        let v = &study.nominal_vehicle;
        let l = &study.limits;
        Scale {
            horizon_s: study.horizon_s,
            input_scale: [
                v.d11 * l.max_speed_mps,
                v.d55 * l.max_rate_radps,
                v.d66 * l.max_rate_radps,
            ],
        }
    }
}

/// The input effort `e` of the module documentation.
pub fn effort(o: &Outcome, scale: &Scale) -> f64 {
    o.inputs
        .iter()
        .zip(scale.input_scale)
        .map(|(i, s)| {
            // What the controller asked for (the plant gets less when an actuator saturates).
            let e = i.peak_abs.max(i.peak_cmd) / s;
            if e.is_nan() {
                f64::INFINITY
            } else {
                e
            }
        })
        .fold(0.0, f64::max)
}

/// The divergence margin `m(d)` of a run, `d = max_i limit_ratio_i` ([`Outcome::limit_ratio`]:
/// how close it came to each divergence limit; NaN counts as at the limit), with the channel
/// margin's `m`: `1 - d` while positive, then a small positive value decreasing in `d`.
pub fn divergence_margin(o: &Outcome) -> f64 {
    let d = o
        .limit_ratio
        .iter()
        .map(|&r| if r.is_nan() { 1.0 } else { r })
        .fold(0.0, f64::max);
    (1.0 - d).max(2e-6 / (1.0 + d))
}

/// The score of outcome `o` for `event` (see the module documentation): `< 0` exactly when
/// `event.fails(o.status)`.
pub fn score(o: &Outcome, event: Event, scale: &Scale) -> f64 {
    let horizon_s = scale.horizon_s;
    let r = peak_ratio(o);
    if !event.fails(o.status) {
        let m = |c: &crate::sim::ChannelOutcome| {
            let r = if c.peak_ratio.is_nan() {
                f64::INFINITY
            } else {
                c.peak_ratio
            };
            (1.0 - r).max(2e-6 / (1.0 + r))
        };
        let funnels = o.channels.iter().map(m).product::<f64>();
        let limits = match event {
            Event::BreachOrDiverge => divergence_margin(o),
            Event::LeaveFunnel => 1.0,
        };
        let s = (funnels * limits / (1.0 + effort(o, scale))).powf(0.25);
        return if s > 0.0 { s } else { f64::MIN_POSITIVE };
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
            peak_cmd: 0.0,
            sat_frac: 0.0,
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
            breach_source: None,
            limit_ratio: [0.0; 4],
            peak_roll_rad: None,
        }
    }

    const SCALE: Scale = Scale {
        horizon_s: 60.0,
        input_scale: [1500.0, 1000.0, 1000.0],
    };

    /// A run that leaves its funnels and goes on (a controller without a barrier) passes
    /// `breach_or_diverge`; its score falls as it comes closer to any divergence limit, and
    /// stays above every failing run's; `leave_funnel` does not look at the limits.
    #[test]
    fn breach_or_diverge_grades_by_the_divergence_limits() {
        let ev = Event::BreachOrDiverge;
        let at = |k: usize, d: f64| {
            let mut o = outcome(Status::BoundViolated, 3.0, None);
            o.limit_ratio[k] = d;
            o
        };
        for k in 0..4 {
            let s: Vec<f64> = [0.1, 0.5, 0.9, 0.999]
                .iter()
                .map(|&d| score(&at(k, d), ev, &SCALE))
                .collect();
            assert!(
                s.windows(2).all(|w| w[0] > w[1] && w[1] > 0.0),
                "{k}: {s:?}"
            );
            let lf: Vec<f64> = [0.1, 0.9]
                .iter()
                .map(|&d| score(&at(k, d), Event::LeaveFunnel, &SCALE))
                .collect();
            assert_eq!(lf[0], lf[1]);
        }
        // The largest ratio is the one that counts: pitch at 0.9 with speed at 0.5 scores as
        // pitch at 0.9 alone.
        let mut two = at(1, 0.9);
        two.limit_ratio[2] = 0.5;
        assert_eq!(score(&two, ev, &SCALE), score(&at(1, 0.9), ev, &SCALE));
        // (1 - 0.5)^(1/4): the factor the margin takes out of the score.
        let ratio = score(&at(0, 0.5), ev, &SCALE) / score(&at(0, 0.0), ev, &SCALE);
        assert!((ratio - 0.5f64.powf(0.25)).abs() < 1e-12, "{ratio}");
        let diverged = score(&outcome(Status::Diverged, 3.0, Some(59.9)), ev, &SCALE);
        assert!(diverged < 0.0 && score(&at(1, 0.999999), ev, &SCALE) > 0.0);
    }

    #[test]
    fn synthetic_ordering() {
        let ev = Event::LeaveFunnel;
        let s = |o: Outcome| score(&o, ev, &SCALE);
        let ok_far = s(outcome(Status::Ok, 0.2, None));
        let ok_near = s(outcome(Status::Ok, 0.99, None));
        let bv_near = s(outcome(Status::BoundViolated, 1.0, None));
        let bv_far = s(outcome(Status::BoundViolated, 5.0, None));
        let late = s(outcome(Status::Diverged, f64::NAN, Some(50.0)));
        let early = s(outcome(Status::BarrierBreached, 0.5, Some(1.2)));
        let t0 = s(outcome(Status::InfeasibleAtT0, 1.3, Some(0.0)));
        let order = [ok_far, ok_near, bv_near, bv_far, late, early, t0];
        // One channel closer to its funnel lowers the score even when another has the peak.
        let mut a = outcome(Status::Ok, 0.5, None);
        a.channels[0].peak_ratio = 0.82;
        let mut b = a;
        b.channels[2].peak_ratio = 0.7;
        assert!(s(a) > s(b) && s(b) > 0.0);
        // Harder pushing lowers it too.
        let mut c = a;
        c.inputs[0].peak_abs = 3000.0;
        assert!(s(a) > s(c) && s(c) > 0.0);
        assert!(order.windows(2).all(|w| w[0] > w[1]), "{order:?}");
        assert!(ok_near > 0.0 && bv_near < 0.0);
        assert_eq!(t0, -1.0);
        // breach_or_diverge passes bound_violated and infeasible runs, graded by r.
        let b = |o: Outcome| score(&o, Event::BreachOrDiverge, &SCALE);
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

    /// The ordering on real outcomes: the quick study's 24 samples of its three controllers on
    /// the CPU path (tblf breaches or diverges in about half, backstepping leaves its funnel).
    #[test]
    fn ordering_on_real_outcomes() {
        use crate::backend::Backend;
        let study =
            crate::study::parse_study(include_str!("../../studies/quick.toml"), "quick.toml")
                .unwrap();
        let sampler = study.sampler();
        let instances: Vec<_> = (0..study.samples)
            .map(|i| sampler.draw(&study, i).instance)
            .collect();
        let cpu = crate::backend::cpu_backend(Some(1));
        let scale = Scale::of(&study);
        let mut outcomes = Vec::new();
        for c in 0..study.controllers.len() {
            outcomes.extend(cpu.run(&study.setup(c), &instances, &[]).unwrap().outcomes);
        }
        let statuses: std::collections::HashSet<_> = outcomes.iter().map(|o| o.status).collect();
        assert!(statuses.len() >= 3, "{statuses:?}");
        for ev in [Event::LeaveFunnel, Event::BreachOrDiverge] {
            let scored: Vec<(f64, &Outcome)> =
                outcomes.iter().map(|o| (score(o, ev, &scale), o)).collect();
            let fails = scored.iter().filter(|(_, o)| ev.fails(o.status)).count();
            assert!(fails > 0 && fails < scored.len(), "{ev:?}: {fails}");
            for &(s1, o1) in &scored {
                assert_eq!(s1 < 0.0, ev.fails(o1.status), "{ev:?} {:?} {s1}", o1.status);
                assert!(s1.is_finite() && (-1.0..=1.0).contains(&s1));
                for &(s2, o2) in &scored {
                    let stopped = |o: &Outcome| ev.fails(o.status) && o.event_time_s.is_some();
                    // Of two runs that stopped, the earlier scores lower.
                    if stopped(o1) && stopped(o2) && o1.event_time_s < o2.event_time_s {
                        assert!(
                            s1 < s2,
                            "{ev:?}: stopped at {:?} {s1} vs {:?} {s2}",
                            o1.event_time_s,
                            o2.event_time_s
                        );
                    }
                    // Of two passing runs, one closer to every funnel, pushing harder and (for
                    // breach_or_diverge) closer to the divergence limits scores lower.
                    let worse = o1
                        .channels
                        .iter()
                        .zip(&o2.channels)
                        .all(|(a, b)| a.peak_ratio >= b.peak_ratio)
                        && effort(o1, &scale) >= effort(o2, &scale)
                        && (ev == Event::LeaveFunnel
                            || divergence_margin(o1) <= divergence_margin(o2));
                    if !ev.fails(o1.status) && !ev.fails(o2.status) && worse {
                        assert!(s1 <= s2, "{ev:?}: {s1} vs {s2}");
                    }
                }
            }
        }
    }
}
