//! `[requirements] sequential = true`: the run driver feeds every saved batch to [`Sequential`]
//! and stops sampling once every probability requirement (`max_p_leave_funnel`,
//! `max_p_breach_or_diverge`) of every controller it applies to is decided by its [`Gate`]; the
//! gate's decisions then replace the fixed-n Clopper-Pearson verdicts of those requirements. A
//! requirement still undecided at the last sample is not demonstrated: it fails. Settling-time
//! requirements are judged as without the gate, on the samples run.

use super::gate::{Decision, Gate};
use crate::sim::Status;
use crate::stats::{RequirementCheck, SampleRow};
use crate::study::Study;

/// One (controller, probability requirement) under its gate.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Tracked {
    pub controller: String,
    /// `leave_funnel` or `breach_or_diverge`.
    pub event: String,
    pub p_max: f64,
    pub failures: u64,
    pub runs: u64,
    pub decision: Decision,
    /// Runs at the decision (`None`: undecided).
    pub decided_at: Option<u64>,
    /// The anytime-valid interval at the end.
    pub interval: (f64, f64),
}

/// The gates of a study's probability requirements, fed batch by batch.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Sequential {
    pub confidence: f64,
    /// The study's sample count (the fixed-n plan).
    pub planned_samples: u32,
    pub tracked: Vec<Tracked>,
    /// The gate of each tracked requirement.
    #[serde(skip)]
    gates: Vec<Gate>,
}

/// The file the driver writes in the run directory.
pub const GATE_JSON: &str = "gate.json";

/// Applies the decisions saved in `dir/gate.json` (when there is one) to `checks`: what the
/// readers of a run directory call after judging its rows, so that they show the run's verdict.
pub fn apply_saved(dir: &std::path::Path, checks: &mut [RequirementCheck]) {
    let saved = std::fs::read_to_string(dir.join(GATE_JSON))
        .ok()
        .and_then(|t| serde_json::from_str::<Sequential>(&t).ok());
    if let Some(g) = saved {
        g.apply(checks);
    }
}

impl Sequential {
    /// `None` unless the study asks for it and states a probability requirement.
    pub fn new(study: &Study) -> Option<Self> {
        let r = &study.requirements;
        if !r.sequential {
            return None;
        }
        let mut tracked = Vec::new();
        let mut gates = Vec::new();
        for c in &study.controllers {
            if !r.controllers.is_empty() && !r.controllers.contains(&c.name) {
                continue;
            }
            for (event, limit) in [
                ("leave_funnel", r.max_p_leave_funnel),
                ("breach_or_diverge", r.max_p_breach_or_diverge),
            ] {
                if let Some(p_max) = limit {
                    gates.push(Gate::new(p_max, r.confidence));
                    tracked.push(Tracked {
                        controller: c.name.clone(),
                        event: event.to_string(),
                        p_max,
                        failures: 0,
                        runs: 0,
                        decision: Decision::Undecided,
                        decided_at: None,
                        interval: (0.0, 1.0),
                    });
                }
            }
        }
        (!tracked.is_empty()).then_some(Sequential {
            confidence: r.confidence,
            planned_samples: study.samples,
            tracked,
            gates,
        })
    }

    /// Counts a batch of rows (every controller's) in sample order; a decided requirement keeps
    /// its decision.
    pub fn observe(&mut self, rows: &[SampleRow]) {
        for (t, gate) in self.tracked.iter_mut().zip(&self.gates) {
            for r in rows.iter().filter(|r| r.controller == t.controller) {
                let fails = match t.event.as_str() {
                    "leave_funnel" => r.outcome.status.left_funnel(),
                    _ => matches!(r.outcome.status, Status::BarrierBreached | Status::Diverged),
                };
                t.runs += 1;
                t.failures += fails as u64;
            }
            if t.decision == Decision::Undecided {
                t.decision = gate.decide(t.failures, t.runs);
                if t.decision != Decision::Undecided {
                    t.decided_at = Some(t.runs);
                }
            }
            t.interval = gate.interval(t.failures, t.runs);
        }
    }

    /// Whether every tracked requirement is decided (sampling may stop).
    pub fn decided(&self) -> bool {
        self.tracked
            .iter()
            .all(|t| t.decision != Decision::Undecided)
    }

    /// Replaces the verdicts of the tracked requirements in `checks` (as made by
    /// `stats::check_requirements`) by the gate's.
    pub fn apply(&self, checks: &mut [RequirementCheck]) {
        let pct = (self.confidence * 100.0).round();
        for t in &self.tracked {
            let key = match t.event.as_str() {
                "leave_funnel" => "P(leave funnel)",
                _ => "P(breach or diverge)",
            };
            for c in checks
                .iter_mut()
                .filter(|c| c.controller == t.controller && c.requirement.starts_with(key))
            {
                c.pass = t.decision == Decision::Pass;
                c.value = t.interval.1;
                c.requirement = format!(
                    "{key} < {} at {pct}% confidence, sequential gate: {} ({} of {} runs; anytime-valid interval [{:.3e}, {:.3e}])",
                    t.p_max,
                    match (t.decision, t.decided_at) {
                        (Decision::Pass, Some(n)) => format!("passed after {n} runs"),
                        (Decision::Fail, Some(n)) => format!("failed after {n} runs"),
                        _ => "undecided at the last sample (not demonstrated)".to_string(),
                    },
                    t.failures,
                    t.runs,
                    t.interval.0,
                    t.interval.1
                );
            }
        }
    }

    /// One line for the user: the runs used against the plan.
    pub fn summary(&self) -> String {
        let used = self.tracked.iter().map(|t| t.runs).max().unwrap_or(0);
        format!(
            "sequential gate: {} after {used} of {} samples ({} saved)",
            if self.decided() {
                "decided"
            } else {
                "undecided"
            },
            self.planned_samples,
            (self.planned_samples as u64).saturating_sub(used)
        )
    }
}
