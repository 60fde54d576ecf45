//! A sequential gate for a probability requirement `p < p_max`: an anytime-valid confidence
//! sequence for a Bernoulli rate, so that sampling can stop as soon as the requirement is decided,
//! with an error rate that holds however often one looks.
//!
//! After `n` runs with `k` failures the beta-binomial mixture martingale of a rate `p` is
//!
//! `M_n(p) = B(a + k, b + n - k) / B(a, b) / (p^k (1 - p)^(n - k))`
//!
//! (the likelihood ratio of a Beta(a, b) mixture of rates against `p`). For the true rate it is a
//! non-negative martingale with mean 1, so by Ville's inequality `P(exists n: M_n(p) >= 1/alpha)
//! <= alpha`, and `{p : M_n(p) < 1/alpha}` covers the true rate at every `n` at once with
//! probability `1 - alpha`. `ln M_n` is convex in `p` with its minimum at `k/n`, so the set is an
//! interval, and the requirement is decided as soon as `M_n(p_max) >= 1/alpha`: passed when
//! `k/n < p_max` (every rate `>= p_max` is excluded), failed otherwise. A fixed-n Clopper-Pearson
//! interval re-checked after every batch has no such guarantee.
//!
//! The mixture is `Beta(1, (1 - p_max)/p_max)` (mean `p_max`), chosen before any data; `alpha`
//! is `1 - confidence`.

use crate::stats::intervals::ln_beta;

/// What the gate says after `n` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Decision {
    /// Every rate `>= p_max` is excluded: the requirement holds.
    Pass,
    /// Every rate `< p_max` is excluded: the requirement fails.
    Fail,
    /// Not yet decided: sample on.
    Undecided,
}

/// The gate of one requirement `p < p_max` at `confidence`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gate {
    pub p_max: f64,
    pub alpha: f64,
    a: f64,
    b: f64,
}

impl Gate {
    /// `p_max` in (0, 1), `confidence` in (0, 1).
    pub fn new(p_max: f64, confidence: f64) -> Self {
        let p = p_max.clamp(1e-300, 1.0 - 1e-16);
        Gate {
            p_max,
            alpha: 1.0 - confidence,
            a: 1.0,
            b: (1.0 - p) / p,
        }
    }

    /// `ln M_n(p)` after `k` failures in `n` runs.
    pub fn ln_martingale(&self, k: u64, n: u64, p: f64) -> f64 {
        let (kf, mf) = (k as f64, (n - k) as f64);
        let lp = if k == 0 { 0.0 } else { kf * p.ln() };
        let lq = if n == k { 0.0 } else { mf * (-p).ln_1p() };
        ln_beta(self.a + kf, self.b + mf) - ln_beta(self.a, self.b) - lp - lq
    }

    /// The decision after `k` failures in `n` runs.
    pub fn decide(&self, k: u64, n: u64) -> Decision {
        if n == 0 || self.ln_martingale(k, n, self.p_max) < (1.0 / self.alpha).ln() {
            return Decision::Undecided;
        }
        if (k as f64) < self.p_max * n as f64 {
            Decision::Pass
        } else {
            Decision::Fail
        }
    }

    /// The confidence interval `{p : M_n(p) < 1/alpha}` after `k` failures in `n` runs.
    pub fn interval(&self, k: u64, n: u64) -> (f64, f64) {
        let c = (1.0 / self.alpha).ln();
        let mle = if n == 0 { 0.5 } else { k as f64 / n as f64 };
        let inside = |p: f64| self.ln_martingale(k, n, p) < c;
        // Bisection between the MLE (inside: M <= 1 there for n >= 1) and each end.
        let edge = |mut inn: f64, mut out: f64| {
            if inside(out) {
                return out;
            }
            for _ in 0..100 {
                let mid = 0.5 * (inn + out);
                if inside(mid) {
                    inn = mid;
                } else {
                    out = mid;
                }
            }
            inn
        };
        (edge(mle, 0.0), edge(mle, 1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rare::space::{Draws, Purpose};

    /// Runs `streams` synthetic Bernoulli(p) streams of at most `n_max` runs through the gate
    /// (looking after every run): the fractions that passed, failed, and stayed undecided, and
    /// the mean runs to a decision.
    fn simulate(p: f64, p_max: f64, streams: u32, n_max: u32) -> (f64, f64, f64, f64) {
        let gate = Gate::new(p_max, 0.95);
        let d = Draws::new(17, Purpose::Test);
        let (mut pass, mut fail, mut runs) = (0u32, 0u32, 0u64);
        for s in 0..streams {
            let mut k = 0u64;
            for n in 1..=n_max {
                if d.uniform(s, n) < p {
                    k += 1;
                }
                match gate.decide(k, n as u64) {
                    Decision::Pass => pass += 1,
                    Decision::Fail => fail += 1,
                    Decision::Undecided => {
                        if n < n_max {
                            continue;
                        }
                    }
                }
                runs += n as u64;
                break;
            }
        }
        let f = streams as f64;
        (
            pass as f64 / f,
            fail as f64 / f,
            1.0 - (pass + fail) as f64 / f,
            runs as f64 / f,
        )
    }

    /// At the threshold the requirement does not hold (it is strict): a pass is wrong, and the
    /// gate must pass at most alpha of the time however long it looks. Also any decision at the
    /// threshold means the interval excluded the true rate, which happens at most alpha.
    #[test]
    fn level_holds_at_the_threshold() {
        let (pass, fail, _, _) = simulate(0.05, 0.05, 2000, 2000);
        eprintln!("at the threshold: pass {pass}, fail {fail}");
        assert!(pass <= 0.05, "wrong passes {pass}");
        assert!(pass + fail <= 0.05 + 3.0 * (0.05f64 * 0.95 / 2000.0).sqrt());
    }

    /// Away from the threshold it decides, the right way, early.
    #[test]
    fn decides_away_from_the_threshold() {
        let (pass, fail, _, runs) = simulate(0.005, 0.05, 500, 3000);
        eprintln!("p = p_max/10: pass {pass}, fail {fail}, mean runs {runs}");
        assert!(pass > 0.95 && fail == 0.0);
        let (pass, fail, _, runs) = simulate(0.15, 0.05, 500, 3000);
        eprintln!("p = 3 p_max: pass {pass}, fail {fail}, mean runs {runs}");
        assert!(fail > 0.95 && pass == 0.0);
    }

    #[test]
    fn zero_failures_and_interval() {
        let g = Gate::new(0.01, 0.95);
        // No failures: undecided at the fixed-n count 299, decided a little later.
        assert_eq!(g.decide(0, 299), Decision::Undecided);
        let n = (300..5000)
            .find(|&n| g.decide(0, n) == Decision::Pass)
            .unwrap();
        assert!(n < 600, "{n}");
        let (lo, hi) = g.interval(0, n);
        assert!(lo == 0.0 && hi < 0.01 && hi > 0.005, "{lo} {hi}");
        let (lo, hi) = g.interval(30, 1000);
        assert!(lo < 0.03 && hi > 0.03 && lo > 0.01, "{lo} {hi}");
        assert_eq!(g.decide(30, 1000), Decision::Fail);
    }
}
