//! Subset simulation (Au and Beck, "Estimation of small failure probabilities in high dimensions
//! by subset simulation", Prob. Eng. Mech. 16, 2001) in standard-normal space, on a batch
//! function `points -> scores` (a failure is a score below 0).
//!
//! Level 0 draws `N` points from `N(0, I)`. At each level the `Nc = N p0` lowest scores are the
//! seeds and the `Nc`-th lowest score is the next threshold `b` (so that the conditional
//! probability of `{score <= b}` is `p0`), unless `Nc` or more points already fail: then the last
//! conditional probability is the failing fraction and the estimate is
//! `p = p0^(levels - 1) * N_fail / N`. Otherwise each seed starts a Markov chain of `Ns = N / Nc`
//! states (the seed the first) by the component-wise modified Metropolis algorithm: each
//! coordinate proposes `x_j + s eps` (`eps ~ N(0, 1)`, `s` the proposal spread) and keeps it with
//! probability `min(1, phi(x'_j)/phi(x_j))`; the candidate is simulated and accepted when its
//! score is at most `b`. All chains move together, so one step is one batch of `Nc` points
//! (a candidate that moved no coordinate is not simulated).
//!
//! **The coefficient of variation** (`cov`) is the genealogical one of sequential Monte Carlo
//! (Chan and Lai, Ann. Statist. 41, 2013; Lee and Whiteley, Biometrika 105, 2018; subset
//! simulation is a fixed-proportion multilevel splitting, Cerou et al., Stat. Comput. 22, 2012):
//! every point of every level descends from one level-0 point, its *ancestor* (a seed passes its
//! ancestor to every state of its chain). To first order
//! `p_hat/p - 1 = sum_i (p_i_hat - p_i)/p_i = sum_e u_e` with, for each level-0 point `e`,
//! `u_e = sum_i sum_{j at level i, ancestor e} (1{score_j <= b_{i+1}} - p_i)/(N p_i)`, and the
//! `u_e` of different ancestors are nearly independent (they meet only through the shared
//! thresholds), so `cov^2 = sum_e u_e^2`. Where Au and Beck's formula sees only the correlation
//! along each chain, this also sees the chains of one level that started from seeds of the same
//! earlier chain, and the correlation between levels (a lineage that reached deep at one level
//! seeds more, and more alike, chains at the next). It is estimated from the lineages that reach
//! the last level; when few do ([`SubsetResult::lineages`]) it is itself uncertain, and the result
//! carries a warning.
//!
//! Au and Beck's own formula is kept as `cov_au_beck`: `delta^2 = sum_i delta_i^2` with
//! `delta_0^2 = (1 - p_0)/(p_0 N)` at level 0 and, at the chain levels,
//! `delta_i^2 = (1 - p_i)/(p_i N) (1 + gamma_i)`, `gamma_i = 2 sum_{k=1}^{Ns-1} (1 - k/Ns) rho_i(k)`,
//! `rho_i(k)` the correlation at lag `k` of the indicator `{score <= b_{i+1}}` along the chains,
//! estimated from the level's own chains; it takes the levels as uncorrelated and is measured
//! below the real scatter (tests below, docs/rare.md); `cov_upper = sum_i delta_i` takes them as
//! fully correlated.
//!
//! The random numbers come from [`Draws`]: level 0 point `i` coordinate `j` is
//! `normal(i, j)`; at level `l` chain `c` step `k` coordinate `j` the proposal is
//! `normal(l << 20 | c, 2 (k dim + j))` and its acceptance uniform `uniform(l << 20 | c, 2 (k dim + j) + 1)`.

use super::space::{Draws, Purpose};
use crate::study::dist::normal_pdf;

/// The settings of a subset simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubsetOptions {
    /// Conditional probability of every intermediate level, in (0, 0.5].
    pub p0: f64,
    /// Points per level `N` (`N p0` chains of `1/p0` states; rounded down to a multiple of the
    /// chain count).
    pub per_level: usize,
    /// Most levels (after level 0); the estimate stops there with the failures it has.
    pub max_levels: usize,
    /// Spread of the Metropolis proposal in standard-normal units.
    pub proposal_std: f64,
    pub seed: u64,
}

impl Default for SubsetOptions {
    fn default() -> Self {
        SubsetOptions {
            p0: 0.1,
            per_level: 1000,
            max_levels: 20,
            proposal_std: 1.0,
            seed: 1,
        }
    }
}

/// Why the options are unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SubsetInputError {
    #[error("p0 = {0} must lie in (0, 0.5]")]
    P0(f64),
    #[error("{per_level} points per level at p0 = {p0} leave no chain (need per_level * p0 >= 1)")]
    PerLevel { per_level: usize, p0: f64 },
    #[error("the search space has no dimension (no uncertain quantity)")]
    NoDimension,
    #[error("{0} points per level is more than the 2^20 chains a level can count")]
    TooMany(usize),
}

/// One level of the estimate.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Level {
    /// 0 for the Monte Carlo level.
    pub level: usize,
    /// The threshold this level's points are tested against: the next intermediate threshold,
    /// or 0 (failure) at the last level.
    #[serde(deserialize_with = "super::nan_if_null")]
    pub threshold: f64,
    /// Conditional probability `P(score <= threshold | previous level)` (the failing fraction at
    /// the last level).
    #[serde(deserialize_with = "super::nan_if_null")]
    pub p_conditional: f64,
    /// Its coefficient of variation `delta_i`.
    #[serde(deserialize_with = "super::nan_if_null")]
    pub cov: f64,
    /// The chain-correlation factor `gamma_i` (0 at level 0).
    #[serde(deserialize_with = "super::nan_if_null")]
    pub gamma: f64,
    /// Points of the level (seeds included).
    pub points: usize,
    /// Simulations this level cost.
    pub runs: usize,
    /// Fraction of Metropolis candidates accepted (NaN at level 0).
    #[serde(deserialize_with = "super::nan_if_null")]
    pub acceptance: f64,
    /// Distinct points sharing the threshold's score, less one (0 without a plateau of the
    /// score; with one, `p_conditional` exceeds `p0`). A chain that stayed repeats its state:
    /// those copies are not counted.
    pub tied: usize,
    /// Distinct level-0 ancestors of the level's points.
    pub lineages: usize,
    /// Points of the level whose score is below 0 (that fail); at level 0 they are plain Monte
    /// Carlo draws.
    #[serde(default)]
    pub failing: usize,
}

/// Below this Metropolis acceptance a level's chains hardly move and its cov is unreliable.
pub const LOW_ACCEPTANCE: f64 = 0.05;
/// Below this many lineages reaching the last level the cov is estimated from too few clusters
/// (a variance from `L` clusters has a relative spread of about `sqrt(2/L)`, 30 % at 20, and it is
/// biased low when the estimates are heavy-tailed).
pub const FEW_LINEAGES: usize = 20;

/// A failing point: its coordinates and score.
#[derive(Debug, Clone, PartialEq)]
pub struct Found {
    pub z: Vec<f64>,
    pub score: f64,
}

/// The result of a subset simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct SubsetResult {
    /// The estimate of `P(score < 0)`.
    pub p: f64,
    /// Its coefficient of variation, from the lineages (module docs).
    pub cov: f64,
    /// Au and Beck's, the levels' estimates taken as uncorrelated, `sqrt(sum delta_i^2)`
    /// (measured below the real scatter).
    pub cov_au_beck: f64,
    /// The same with the levels taken as fully correlated, `sum delta_i` (Au and Beck's upper
    /// bound).
    pub cov_upper: f64,
    /// Distinct level-0 ancestors of the last level's points: the clusters `cov` is estimated
    /// from.
    pub lineages: usize,
    /// What makes the estimate or its cov doubtful (low acceptance, tied thresholds, few
    /// lineages, no convergence), one sentence each.
    pub warnings: Vec<String>,
    /// Simulations used.
    pub runs: usize,
    pub levels: Vec<Level>,
    /// Whether the last level reached the failure domain (`Nc` or more failing points); `false`
    /// when it stopped at `max_levels`.
    pub converged: bool,
    /// The distinct failing points of the last level.
    pub failures: Vec<Found>,
}

/// Checks the options for a space of `dim` coordinates.
pub fn check(opts: &SubsetOptions, dim: usize) -> Result<(), SubsetInputError> {
    if !(opts.p0 > 0.0 && opts.p0 <= 0.5) {
        return Err(SubsetInputError::P0(opts.p0));
    }
    if dim == 0 {
        return Err(SubsetInputError::NoDimension);
    }
    if ((opts.per_level as f64) * opts.p0).floor() < 1.0 {
        return Err(SubsetInputError::PerLevel {
            per_level: opts.per_level,
            p0: opts.p0,
        });
    }
    if opts.per_level >= 1 << 20 {
        return Err(SubsetInputError::TooMany(opts.per_level));
    }
    Ok(())
}

/// Au and Beck's `gamma` of a level from its indicators `ind[c][k]` (chain `c`, state `k`) with
/// mean `p`.
pub fn chain_gamma(ind: &[Vec<bool>], p: f64) -> f64 {
    let nc = ind.len();
    let ns = ind.first().map_or(0, |c| c.len());
    let n = nc * ns;
    let r0 = p * (1.0 - p);
    if r0 <= 0.0 || ns < 2 {
        return 0.0;
    }
    let mut gamma = 0.0;
    for k in 1..ns {
        let mut sum = 0usize;
        for chain in ind {
            for l in 0..ns - k {
                if chain[l] && chain[l + k] {
                    sum += 1;
                }
            }
        }
        let rk = sum as f64 / (n - k * nc) as f64 - p * p;
        gamma += 2.0 * (1.0 - k as f64 / ns as f64) * (rk / r0);
    }
    gamma
}

/// Runs subset simulation on `f` over `dim` standard-normal coordinates. `f` gets a batch of
/// points and returns their scores in order; its error stops the run.
pub fn subset_simulation<E>(
    dim: usize,
    opts: &SubsetOptions,
    mut f: impl FnMut(&[Vec<f64>]) -> Result<Vec<f64>, E>,
) -> Result<SubsetResult, E> {
    check(opts, dim).expect("subset options checked by the caller (rare::subset::check)");
    let nc = ((opts.per_level as f64) * opts.p0).floor() as usize;
    let ns = opts.per_level / nc;
    let n = nc * ns;
    let level0 = Draws::new(opts.seed, Purpose::SubsetLevel0);
    let chain_draws = Draws::new(opts.seed, Purpose::SubsetChain);

    // Level 0: plain Monte Carlo.
    let mut points: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..dim)
                .map(|j| level0.normal(i as u32, j as u32))
                .collect()
        })
        .collect();
    let mut scores = f(&points)?;
    let mut runs = n;
    let mut levels = Vec::new();
    // The level's indicator layout: chains x states (level 0: one state per "chain").
    let mut layout: Vec<Vec<usize>> = (0..n).map(|i| vec![i]).collect();
    let mut level_runs = n;
    let mut acceptance = f64::NAN;
    let mut p = 1.0;
    let mut cov2 = 0.0;
    let mut cov_sum = 0.0;
    let mut level = 0usize;
    // The level-0 ancestor of every point of the level, and each ancestor's `u_e`.
    let mut ancestor: Vec<usize> = (0..n).collect();
    let mut u = vec![0.0; n];
    let mut warnings = Vec::new();
    loop {
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| scores[a].total_cmp(&scores[b]));
        let failing = scores.iter().filter(|&&s| s < 0.0).count();
        let last = failing >= nc || level == opts.max_levels;
        let threshold = if last { 0.0 } else { scores[order[nc - 1]] };
        let hit = |s: f64| if last { s < 0.0 } else { s <= threshold };
        let k = scores.iter().filter(|&&s| hit(s)).count();
        let p_i = k as f64 / n as f64;
        let ind: Vec<Vec<bool>> = layout
            .iter()
            .map(|chain| chain.iter().map(|&i| hit(scores[i])).collect())
            .collect();
        let gamma = if level == 0 {
            0.0
        } else {
            chain_gamma(&ind, p_i)
        };
        let d2 = if p_i > 0.0 {
            (1.0 - p_i) / (p_i * n as f64) * (1.0 + gamma)
        } else {
            f64::INFINITY
        };
        p *= p_i;
        cov2 += d2;
        cov_sum += d2.sqrt();
        if p_i > 0.0 {
            for (j, &e) in ancestor.iter().enumerate() {
                u[e] += (f64::from(u8::from(hit(scores[j]))) - p_i) / (p_i * n as f64);
            }
        }
        let mut distinct = ancestor.clone();
        distinct.sort_unstable();
        distinct.dedup();
        let lineages = distinct.len();
        // Distinct points (a chain that stayed repeats its state) sharing the threshold's score.
        let tied = if last {
            0
        } else {
            let mut at: Vec<&Vec<f64>> = (0..n)
                .filter(|&i| scores[i] == threshold)
                .map(|i| &points[i])
                .collect();
            at.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
            at.dedup();
            at.len().saturating_sub(1)
        };
        if tied > 0 {
            warnings.push(format!(
                "level {level}: {} distinct points share the threshold score {threshold:e} (a \
                 plateau of the score), so its conditional probability is {p_i:.3} where p0 was \
                 wanted",
                tied + 1
            ));
        }
        if level > 0 && acceptance < LOW_ACCEPTANCE {
            warnings.push(format!(
                "level {level}: the chains accepted {:.1} % of their moves (below {:.0} %): they \
                 hardly move, and the cov is unreliable",
                100.0 * acceptance,
                100.0 * LOW_ACCEPTANCE
            ));
        }
        levels.push(Level {
            level,
            threshold,
            p_conditional: p_i,
            cov: d2.sqrt(),
            gamma,
            points: n,
            runs: level_runs,
            acceptance,
            tied,
            lineages,
            failing,
        });
        if last {
            if lineages < FEW_LINEAGES {
                warnings.push(format!(
                    "the last level descends from only {lineages} of the {n} level-0 points (fewer \
                     than {FEW_LINEAGES}): the cov is estimated from {lineages} clusters and is \
                     itself uncertain; more --per-level or --replicas measure it better"
                ));
            }
            if failing < nc {
                warnings.push(format!(
                    "stopped at {} levels with {failing} failing points (fewer than {nc}): the \
                     estimate is not converged",
                    opts.max_levels
                ));
            }
            let mut failures: Vec<Found> = Vec::new();
            for &i in order.iter().take_while(|&&i| scores[i] < 0.0) {
                if !failures.iter().any(|f| f.z == points[i]) {
                    failures.push(Found {
                        z: points[i].clone(),
                        score: scores[i],
                    });
                }
            }
            return Ok(SubsetResult {
                p,
                cov: if p > 0.0 {
                    u.iter().map(|x| x * x).sum::<f64>().sqrt()
                } else {
                    f64::INFINITY
                },
                cov_au_beck: if p > 0.0 { cov2.sqrt() } else { f64::INFINITY },
                cov_upper: if p > 0.0 { cov_sum } else { f64::INFINITY },
                lineages,
                warnings,
                runs,
                levels,
                converged: failing >= nc,
                failures,
            });
        }
        level += 1;
        // Seeds: the nc lowest (all at or below the threshold).
        let mut state: Vec<Vec<f64>> = order[..nc].iter().map(|&i| points[i].clone()).collect();
        let mut state_score: Vec<f64> = order[..nc].iter().map(|&i| scores[i]).collect();
        let mut new_points = state.clone();
        let mut new_scores = state_score.clone();
        let mut new_layout: Vec<Vec<usize>> = (0..nc).map(|c| vec![c]).collect();
        let seed_ancestor: Vec<usize> = order[..nc].iter().map(|&i| ancestor[i]).collect();
        let mut new_ancestor = seed_ancestor.clone();
        level_runs = 0;
        let (mut proposed, mut accepted) = (0usize, 0usize);
        for step in 1..ns {
            let mut candidates = Vec::with_capacity(nc);
            let mut moved = Vec::with_capacity(nc);
            for (c, x) in state.iter().enumerate() {
                let a = (level as u32) << 20 | c as u32;
                let mut cand = x.clone();
                let mut any = false;
                for (j, xj) in x.iter().enumerate() {
                    let b = 2 * (step as u32 * dim as u32 + j as u32);
                    let xi = xj + opts.proposal_std * chain_draws.normal(a, b);
                    let ratio = normal_pdf(xi) / normal_pdf(*xj);
                    if chain_draws.uniform(a, b + 1) < ratio {
                        cand[j] = xi;
                        any = true;
                    }
                }
                if any {
                    moved.push(c);
                    candidates.push(cand);
                }
            }
            let cand_scores = if candidates.is_empty() {
                Vec::new()
            } else {
                f(&candidates)?
            };
            runs += candidates.len();
            level_runs += candidates.len();
            proposed += nc;
            for ((&c, cand), s) in moved.iter().zip(candidates).zip(cand_scores) {
                if s <= threshold {
                    state[c] = cand;
                    state_score[c] = s;
                    accepted += 1;
                }
            }
            for c in 0..nc {
                new_layout[c].push(new_points.len());
                new_points.push(state[c].clone());
                new_scores.push(state_score[c]);
                new_ancestor.push(seed_ancestor[c]);
            }
        }
        acceptance = accepted as f64 / proposed.max(1) as f64;
        points = new_points;
        scores = new_scores;
        layout = new_layout;
        ancestor = new_ancestor;
    }
}

/// Plain Monte Carlo at the same cost: for `runs` simulations and a probability `p`, the
/// coefficient of variation of the failing fraction, the expected failures and the probability
/// of seeing none.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlainMc {
    pub runs: usize,
    /// `sqrt((1 - p)/(runs p))`.
    #[serde(deserialize_with = "super::nan_if_null")]
    pub cov: f64,
    #[serde(deserialize_with = "super::nan_if_null")]
    pub expected_failures: f64,
    /// `(1 - p)^runs`.
    #[serde(deserialize_with = "super::nan_if_null")]
    pub p_no_failure: f64,
    /// Runs plain Monte Carlo needs for the subset estimate's cov: `(1 - p)/(p cov^2)`.
    #[serde(deserialize_with = "super::nan_if_null")]
    pub runs_for_same_cov: f64,
}

impl PlainMc {
    pub fn at(runs: usize, p: f64, subset_cov: f64) -> Self {
        PlainMc {
            runs,
            cov: ((1.0 - p) / (runs as f64 * p)).sqrt(),
            expected_failures: runs as f64 * p,
            p_no_failure: (runs as f64 * (-p).ln_1p()).exp(),
            runs_for_same_cov: (1.0 - p) / (p * subset_cov * subset_cov),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::dist::normal_cdf;

    fn linear(beta: f64, dim: usize) -> impl FnMut(&[Vec<f64>]) -> Result<Vec<f64>, ()> {
        let w = 1.0 / (dim as f64).sqrt();
        move |pts: &[Vec<f64>]| {
            Ok(pts
                .iter()
                .map(|z| beta - w * z.iter().sum::<f64>())
                .collect())
        }
    }

    #[test]
    fn bad_options_are_refused() {
        let o = SubsetOptions::default();
        assert!(check(&SubsetOptions { p0: 0.0, ..o }, 2).is_err());
        assert!(check(&SubsetOptions { p0: 0.6, ..o }, 2).is_err());
        assert!(check(&SubsetOptions { per_level: 5, ..o }, 2).is_err());
        assert!(check(&o, 0).is_err());
        assert!(check(&o, 2).is_ok());
    }

    #[test]
    fn easy_probability_is_plain_monte_carlo() {
        // p = 0.3 >= p0: level 0 decides.
        let o = SubsetOptions {
            per_level: 1000,
            ..Default::default()
        };
        let r = subset_simulation(3, &o, linear(0.5244, 3)).unwrap();
        assert_eq!(r.levels.len(), 1);
        assert_eq!(r.runs, 1000);
        assert!((r.p - 0.3).abs() < 0.05, "{}", r.p);
    }

    /// Over 50 seeds: the mean estimate, the scatter (cov of the estimates), the mean reported
    /// cov, Au and Beck's and the upper bound, and the most runs one estimate took.
    struct OverSeeds {
        mean: f64,
        scatter: f64,
        cov: f64,
        au_beck: f64,
        upper: f64,
        runs: usize,
    }

    fn over_seeds(dim: usize, g: impl Fn(&[f64]) -> f64 + Copy) -> OverSeeds {
        let (mut ps, mut covs, mut abs, mut ups, mut runs) = (Vec::new(), 0.0, 0.0, 0.0, 0);
        for s in 0..50 {
            let o = SubsetOptions {
                per_level: 1800,
                seed: 1000 + s,
                ..Default::default()
            };
            let r = subset_simulation(dim, &o, |pts: &[Vec<f64>]| {
                Ok::<_, ()>(pts.iter().map(|z| g(z)).collect())
            })
            .unwrap();
            assert!(r.converged && r.failures.iter().all(|f| f.score < 0.0));
            ps.push(r.p);
            covs += r.cov / 50.0;
            abs += r.cov_au_beck / 50.0;
            ups += r.cov_upper / 50.0;
            runs = runs.max(r.runs);
        }
        let mean = ps.iter().sum::<f64>() / 50.0;
        let sd = (ps.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / 49.0).sqrt();
        let o = OverSeeds {
            mean,
            scatter: sd / mean,
            cov: covs,
            au_beck: abs,
            upper: ups,
            runs,
        };
        eprintln!(
            "mean {:e} scatter {:.3} cov {:.3} (ratio {:.2}) au-beck {:.3} (ratio {:.2}) upper {:.3} runs {}",
            o.mean,
            o.scatter,
            o.cov,
            o.scatter / o.cov,
            o.au_beck,
            o.scatter / o.au_beck,
            o.upper,
            o.runs
        );
        o
    }

    /// The reported cov agrees with the scatter over the 50 seeds within a factor 1.5 (either
    /// way), the estimate is within 25 % of the truth, and the upper bound is above the scatter.
    fn check_over_seeds(o: &OverSeeds, truth: f64) {
        assert!(o.runs <= 12_000, "{} runs", o.runs);
        assert!(
            (o.mean / truth - 1.0).abs() < 0.25,
            "mean {:e} vs {truth:e}",
            o.mean
        );
        let ratio = o.scatter / o.cov;
        assert!(
            (1.0 / 1.5..1.5).contains(&ratio),
            "scatter {} vs cov {}",
            o.scatter,
            o.cov
        );
        assert!(o.scatter < o.upper, "{} {}", o.scatter, o.upper);
    }

    /// Linear limit state at beta = 4.753 in 10 dimensions, p = Phi(-beta) = 1.002e-6.
    /// Measured: mean 1.047e-6, scatter 0.357, reported 0.351 (ratio 1.02; Au and Beck's 0.299,
    /// ratio 1.19), upper bound 0.732, at most 11520 runs.
    #[test]
    fn linear_one_in_a_million_over_50_seeds() {
        let beta = 4.753;
        let w = 1.0 / 10f64.sqrt();
        let o = over_seeds(10, |z| beta - w * z.iter().sum::<f64>());
        check_over_seeds(&o, normal_cdf(-beta));
    }

    /// Outside the sphere |z|^2 = 40 in 10 dimensions: P(chi2_10 > 40) =
    /// e^-20 (1 + 20 + 20^2/2 + 20^3/6 + 20^4/24) = 1.694e-5. Measured: mean 1.833e-5, scatter
    /// 0.378, reported 0.324 (ratio 1.17; Au and Beck's 0.248, ratio 1.53), upper bound 0.545, at
    /// most 9900 runs.
    #[test]
    fn sphere_in_ten_dimensions_over_50_seeds() {
        let h: f64 = 20.0;
        let truth = (-h).exp() * (1.0 + h + h * h / 2.0 + h.powi(3) / 6.0 + h.powi(4) / 24.0);
        let r = 40f64.sqrt();
        let o = over_seeds(10, |z| r - z.iter().map(|v| v * v).sum::<f64>().sqrt());
        check_over_seeds(&o, truth);
    }

    /// With one level the lineage cov is the binomial one, `sqrt((1 - p)/(p N))`, exactly.
    #[test]
    fn one_level_cov_is_binomial() {
        let o = SubsetOptions {
            per_level: 1000,
            ..Default::default()
        };
        let r = subset_simulation(3, &o, linear(0.5244, 3)).unwrap();
        let want = ((1.0 - r.p) / (r.p * 1000.0)).sqrt();
        assert!((r.cov - want).abs() < 1e-12 * want, "{} {want}", r.cov);
        assert!((r.cov_au_beck - want).abs() < 1e-12 * want);
        assert_eq!(r.lineages, 1000);
        assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    }

    /// A score with a plateau: every point of level 0 whose first coordinate is above 1 scores
    /// the same, so the first threshold ties and the result says so.
    #[test]
    fn tied_threshold_is_reported() {
        let o = SubsetOptions {
            per_level: 1000,
            ..Default::default()
        };
        let r = subset_simulation(2, &o, |pts: &[Vec<f64>]| {
            Ok::<_, ()>(
                pts.iter()
                    .map(|z| if z[0] > 1.0 { 0.5 } else { 1.0 + z[1].abs() })
                    .collect(),
            )
        })
        .unwrap();
        // P(z0 > 1) = 0.159: about 159 distinct points tie where 100 are wanted.
        assert!(r.levels[0].tied > 20, "{:?}", r.levels[0]);
        assert!(r.levels[0].p_conditional > 0.12);
        assert!(r.warnings[0].starts_with("level 0: 16"), "{:?}", r.warnings);
        assert!(r.warnings[0].contains("plateau"));
        // Beyond level 0 the plateau holds every chain: no level makes progress.
        assert!(!r.converged && r.levels.len() == 21);
    }

    #[test]
    fn gamma_of_independent_and_stuck_chains() {
        // Chains that never move: every lag is fully correlated, gamma = 2 sum (1 - k/Ns) = Ns - 1.
        let stuck: Vec<Vec<bool>> = (0..100).map(|c| vec![c % 10 == 0; 10]).collect();
        assert!((chain_gamma(&stuck, 0.1) - 9.0).abs() < 1e-9);
    }
}
