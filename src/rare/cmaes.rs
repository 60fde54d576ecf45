//! Falsification search: a batched CMA-ES (Hansen, "The CMA Evolution Strategy: A Tutorial",
//! arXiv:1604.00772, the (mu/mu_w, lambda) algorithm with its default constants) minimising a
//! score over the box `[-z_box, z_box]^dim` of standard-normal space, one generation per batch,
//! restarted from a random mean when it stalls; and the baseline it is compared with, random
//! search drawing every point from the study's own distributions (plain Monte Carlo) inside the
//! same box.
//!
//! Written here rather than taken from the `cmaes` crate: that crate asks for one objective call
//! per point (or a rayon-parallel map of them), while the backends integrate a whole batch at
//! once, and it would add `rand` for numbers that must come from the counter-based generator.
//! The linear algebra is nalgebra's (the eigen decomposition of the covariance).
//!
//! Points outside the box are evaluated at their projection onto it and ranked by
//! `score + |x - proj(x)|^2` (a quadratic penalty pulls the mean back inside).
//!
//! Random numbers ([`Draws`], purpose `Cmaes`): sample `k` of generation `g` coordinate `j` is
//! `normal(g, k dim + j)`; restart `r` draws its mean from `uniform(r, j)` with counter
//! `a = 2^27 + r`.

use super::space::{Draws, Purpose};
use crate::study::dist::normal_quantile;
use nalgebra::{DMatrix, DVector, SymmetricEigen};

/// The settings of a search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchOptions {
    /// Points per generation (one batch), `>= 2`.
    pub population: usize,
    /// Most evaluations in all.
    pub budget: usize,
    /// Half-width of the search box in standard-normal units.
    pub z_box: f64,
    /// Initial step size in standard-normal units.
    pub sigma0: f64,
    /// Stop at the first point with a score below 0.
    pub stop_at_failure: bool,
    pub seed: u64,
}

impl Default for SearchOptions {
    fn default() -> Self {
        SearchOptions {
            population: 32,
            budget: 10_000,
            z_box: 5.0,
            sigma0: 1.5,
            stop_at_failure: true,
            seed: 1,
        }
    }
}

/// One evaluated point.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluated {
    /// 0-based index among all evaluations of the search.
    pub index: usize,
    pub generation: usize,
    pub restart: usize,
    /// The point evaluated (inside the box).
    pub z: Vec<f64>,
    pub score: f64,
}

/// The result of a search.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchResult {
    pub evaluations: usize,
    pub generations: usize,
    pub restarts: usize,
    /// Evaluations up to and including the first failing one (`None`: none failed).
    pub first_failure: Option<usize>,
    pub best: Evaluated,
    /// The best score of every generation, in order.
    pub best_per_generation: Vec<f64>,
}

fn project(x: &[f64], b: f64) -> Vec<f64> {
    x.iter().map(|v| v.clamp(-b, b)).collect()
}

/// What both searches keep of their evaluations: how many, the generation, the first failure,
/// the best point and every generation's best score.
struct Tally {
    evaluations: usize,
    generation: usize,
    first_failure: Option<usize>,
    best: Option<Evaluated>,
    best_per_generation: Vec<f64>,
}

impl Tally {
    fn new() -> Self {
        Tally {
            evaluations: 0,
            generation: 0,
            first_failure: None,
            best: None,
            best_per_generation: Vec::new(),
        }
    }

    /// One generation: the points `pts` with their `scores`, recorded (`record`) and counted;
    /// returns the generation's best score.
    fn generation<E>(
        &mut self,
        pts: &[Vec<f64>],
        scores: &[f64],
        restart: usize,
        record: &mut impl FnMut(&[Evaluated]) -> Result<(), E>,
    ) -> Result<f64, E> {
        let evaluated: Vec<Evaluated> = pts
            .iter()
            .zip(scores)
            .enumerate()
            .map(|(k, (z, &s))| Evaluated {
                index: self.evaluations + k,
                generation: self.generation,
                restart,
                z: z.clone(),
                score: s,
            })
            .collect();
        record(&evaluated)?;
        for e in &evaluated {
            if e.score < 0.0 && self.first_failure.is_none() {
                self.first_failure = Some(e.index + 1);
            }
            if self.best.as_ref().is_none_or(|b| e.score < b.score) {
                self.best = Some(e.clone());
            }
        }
        self.evaluations += pts.len();
        let gen_best = scores.iter().copied().fold(f64::INFINITY, f64::min);
        self.best_per_generation.push(gen_best);
        self.generation += 1;
        Ok(gen_best)
    }

    fn result(self, restarts: usize) -> SearchResult {
        SearchResult {
            evaluations: self.evaluations,
            generations: self.generation,
            restarts,
            first_failure: self.first_failure,
            best: self.best.expect("a budget of at least one evaluation"),
            best_per_generation: self.best_per_generation,
        }
    }
}

/// Minimises `f` by CMA-ES. `f` gets one generation of points and returns their scores;
/// `record` sees every evaluated point as soon as its generation is scored (to write it out);
/// an error of either stops the search.
pub fn cmaes<E>(
    dim: usize,
    opts: &SearchOptions,
    mut f: impl FnMut(&[Vec<f64>]) -> Result<Vec<f64>, E>,
    mut record: impl FnMut(&[Evaluated]) -> Result<(), E>,
) -> Result<SearchResult, E> {
    assert!(dim >= 1 && opts.population >= 2 && opts.budget >= 1);
    let n = dim as f64;
    let lambda = opts.population;
    let mu = lambda / 2;
    let raw: Vec<f64> = (0..mu)
        .map(|i| (mu as f64 + 0.5).ln() - ((i + 1) as f64).ln())
        .collect();
    let wsum: f64 = raw.iter().sum();
    let w: Vec<f64> = raw.iter().map(|x| x / wsum).collect();
    let mueff = 1.0 / w.iter().map(|x| x * x).sum::<f64>();
    let cs = (mueff + 2.0) / (n + mueff + 5.0);
    let ds = 1.0 + 2.0 * (((mueff - 1.0) / (n + 1.0)).sqrt() - 1.0).max(0.0) + cs;
    let cc = (4.0 + mueff / n) / (n + 4.0 + 2.0 * mueff / n);
    let c1 = 2.0 / ((n + 1.3).powi(2) + mueff);
    let cmu = (1.0 - c1).min(2.0 * (mueff - 2.0 + 1.0 / mueff) / ((n + 2.0).powi(2) + mueff));
    let chi_n = n.sqrt() * (1.0 - 1.0 / (4.0 * n) + 1.0 / (21.0 * n * n));
    let stall_generations = 10 + (30.0 * n / lambda as f64).ceil() as usize;
    let draws = Draws::new(opts.seed, Purpose::Cmaes);

    let mut mean = DVector::<f64>::zeros(dim);
    let mut sigma = opts.sigma0;
    let mut c = DMatrix::<f64>::identity(dim, dim);
    let (mut ps, mut pc) = (DVector::zeros(dim), DVector::zeros(dim));
    let (mut bmat, mut dvec) = (
        DMatrix::<f64>::identity(dim, dim),
        DVector::from_element(dim, 1.0),
    );
    let mut gen_in_run = 0usize;
    let (mut run_best, mut run_best_gen) = (f64::INFINITY, 0usize);

    let mut tally = Tally::new();
    let mut restart = 0usize;
    while tally.evaluations < opts.budget {
        let count = lambda.min(opts.budget - tally.evaluations);
        let generation = tally.generation;
        // y_k = B D z_k, x_k = m + sigma y_k.
        let ys: Vec<DVector<f64>> = (0..count)
            .map(|k| {
                let zk = DVector::from_iterator(
                    dim,
                    (0..dim).map(|j| draws.normal(generation as u32, (k * dim + j) as u32)),
                );
                &bmat * dvec.component_mul(&zk)
            })
            .collect();
        let xs: Vec<Vec<f64>> = ys
            .iter()
            .map(|y| (&mean + sigma * y).iter().copied().collect())
            .collect();
        let inside: Vec<Vec<f64>> = xs.iter().map(|x| project(x, opts.z_box)).collect();
        let scores = f(&inside)?;
        let gen_best = tally.generation(&inside, &scores, restart, &mut record)?;
        if (tally.first_failure.is_some() && opts.stop_at_failure) || count < lambda {
            break;
        }
        // Rank by the penalised score.
        let fit: Vec<f64> = xs
            .iter()
            .zip(&inside)
            .zip(&scores)
            .map(|((x, p), s)| {
                let pen: f64 = x.iter().zip(p).map(|(a, b)| (a - b) * (a - b)).sum();
                let s = if s.is_nan() { f64::INFINITY } else { *s };
                s + pen
            })
            .collect();
        let mut order: Vec<usize> = (0..lambda).collect();
        order.sort_by(|&a, &b| fit[a].total_cmp(&fit[b]));
        let mut yw = DVector::zeros(dim);
        for (i, &k) in order[..mu].iter().enumerate() {
            yw += w[i] * &ys[k];
        }
        mean += sigma * &yw;
        // C^{-1/2} y_w = B D^-1 B^T y_w.
        let inv_sqrt = &bmat * DMatrix::from_diagonal(&dvec.map(|d| 1.0 / d)) * bmat.transpose();
        ps = (1.0 - cs) * &ps + (cs * (2.0 - cs) * mueff).sqrt() * (&inv_sqrt * &yw);
        gen_in_run += 1;
        let hs = ps.norm() / (1.0 - (1.0 - cs).powi(2 * gen_in_run as i32)).sqrt()
            < (1.4 + 2.0 / (n + 1.0)) * chi_n;
        let hsf = if hs { 1.0 } else { 0.0 };
        pc = (1.0 - cc) * &pc + hsf * (cc * (2.0 - cc) * mueff).sqrt() * &yw;
        let mut rank_mu = DMatrix::zeros(dim, dim);
        for (i, &k) in order[..mu].iter().enumerate() {
            rank_mu += w[i] * &ys[k] * ys[k].transpose();
        }
        c = (1.0 - c1 - cmu) * &c
            + c1 * (&pc * pc.transpose() + (1.0 - hsf) * cc * (2.0 - cc) * &c)
            + cmu * rank_mu;
        sigma *= ((cs / ds) * (ps.norm() / chi_n - 1.0)).exp();
        c = (&c + c.transpose()) * 0.5;
        let eig = SymmetricEigen::new(c.clone());
        bmat = eig.eigenvectors;
        dvec = eig.eigenvalues.map(|l| l.max(1e-20).sqrt());
        // Stall: no better score for a while, or a step size that no longer moves.
        if gen_best < run_best - 1e-9 * run_best.abs().max(1e-12) {
            run_best = gen_best;
            run_best_gen = gen_in_run;
        }
        let tiny = sigma * dvec.max() < 1e-8 * opts.z_box;
        if gen_in_run - run_best_gen > stall_generations || tiny || !sigma.is_finite() {
            restart += 1;
            let a = (1 << 27) + restart as u32;
            mean = DVector::from_iterator(
                dim,
                (0..dim).map(|j| {
                    let u = draws.uniform(a, j as u32);
                    (2.0 * u - 1.0) * opts.z_box
                }),
            );
            sigma = opts.sigma0;
            c = DMatrix::identity(dim, dim);
            bmat = DMatrix::identity(dim, dim);
            dvec = DVector::from_element(dim, 1.0);
            ps = DVector::zeros(dim);
            pc = DVector::zeros(dim);
            gen_in_run = 0;
            run_best = f64::INFINITY;
            run_best_gen = 0;
        }
    }
    Ok(tally.result(restart))
}

/// Random search: batches of `population` points drawn from `N(0, I)` restricted to the box
/// (each coordinate's probability uniform on `[Phi(-z_box), Phi(z_box)]`, i.e. plain Monte Carlo
/// of the study's distributions inside the box), with the same budget, stopping rule and
/// recording as [`cmaes`]. Purpose `RandomSearch`: point `i` coordinate `j` is `uniform(i, j)`.
pub fn random_search<E>(
    dim: usize,
    opts: &SearchOptions,
    mut f: impl FnMut(&[Vec<f64>]) -> Result<Vec<f64>, E>,
    mut record: impl FnMut(&[Evaluated]) -> Result<(), E>,
) -> Result<SearchResult, E> {
    assert!(dim >= 1 && opts.population >= 1 && opts.budget >= 1);
    let draws = Draws::new(opts.seed, Purpose::RandomSearch);
    let lo = crate::study::normal_cdf(-opts.z_box);
    let mut tally = Tally::new();
    while tally.evaluations < opts.budget {
        let evaluations = tally.evaluations;
        let count = opts.population.min(opts.budget - evaluations);
        let pts: Vec<Vec<f64>> = (0..count)
            .map(|k| {
                (0..dim)
                    .map(|j| {
                        let u = draws.uniform((evaluations + k) as u32, j as u32);
                        normal_quantile(lo + (1.0 - 2.0 * lo) * u)
                    })
                    .collect()
            })
            .collect();
        let scores = f(&pts)?;
        tally.generation(&pts, &scores, 0, &mut record)?;
        if tally.first_failure.is_some() && opts.stop_at_failure {
            break;
        }
    }
    Ok(tally.result(0))
}

#[cfg(test)]
mod tests {
    use super::*;

    type Score = fn(&[f64]) -> f64;

    /// Evaluations to the first failure of both searches over `seeds` seeds: (found by CMA-ES,
    /// its median evaluations, found by random search, its median evaluations).
    fn compare(dim: usize, g: Score, budget: usize, seeds: u64) -> (usize, f64, usize, f64) {
        let mut ce = Vec::new();
        let mut re = Vec::new();
        for s in 0..seeds {
            let o = SearchOptions {
                budget,
                population: 16,
                seed: 100 + s,
                ..Default::default()
            };
            let batch = |pts: &[Vec<f64>]| Ok::<_, ()>(pts.iter().map(|z| g(z)).collect());
            let c = cmaes(dim, &o, batch, |_| Ok(())).unwrap();
            let r = random_search(dim, &o, batch, |_| Ok(())).unwrap();
            ce.push(c.first_failure.unwrap_or(usize::MAX));
            re.push(r.first_failure.unwrap_or(usize::MAX));
        }
        let med = |v: &mut Vec<usize>| {
            v.sort();
            v[v.len() / 2] as f64
        };
        let found = |v: &[usize]| v.iter().filter(|&&e| e != usize::MAX).count();
        (found(&ce), med(&mut ce), found(&re), med(&mut re))
    }

    /// A ball of radius 0.5 around (3, -2.5, 2, 1) in 4-D, graded by the distance to it.
    /// Under N(0, I) it has probability about 1e-6: random search does not find it in 5000.
    #[test]
    fn finds_a_small_ball() {
        fn ball(z: &[f64]) -> f64 {
            let c = [3.0, -2.5, 2.0, 1.0];
            z.iter()
                .zip(c)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt()
                - 0.5
        }
        let (cf, cm, rf, rm) = compare(4, ball, 5000, 20);
        eprintln!(
            "ball: CMA-ES found {cf}/20 (median {cm} evaluations), random {rf}/20 (median {rm})"
        );
        assert!(cf >= 18 && cm < 1000.0, "{cf} {cm}");
        assert!(rf <= 2);
    }

    /// A linear limit state at beta = 4.5 in 6-D (probability 3.4e-6) inside the box.
    #[test]
    fn finds_a_far_half_space() {
        fn half(z: &[f64]) -> f64 {
            4.5 - z.iter().sum::<f64>() / 6f64.sqrt()
        }
        let (cf, cm, rf, _) = compare(6, half, 5000, 20);
        eprintln!("half space: CMA-ES found {cf}/20 (median {cm} evaluations), random {rf}/20");
        assert!(cf >= 18 && cm < 1000.0, "{cf} {cm}");
        assert!(rf <= 2);
    }

    /// Restarts when stalled: a narrow well away from a broad local minimum at the origin.
    #[test]
    fn restarts_leave_a_local_minimum() {
        fn two(z: &[f64]) -> f64 {
            let far = ((z[0] - 4.0).powi(2) + (z[1] + 4.0).powi(2)).sqrt() - 0.3;
            let near = 0.5 + 0.01 * (z[0] * z[0] + z[1] * z[1]);
            far.min(near)
        }
        let o = SearchOptions {
            budget: 20_000,
            population: 16,
            sigma0: 0.3,
            ..Default::default()
        };
        let batch = |pts: &[Vec<f64>]| Ok::<_, ()>(pts.iter().map(|z| two(z)).collect());
        let mut seen = 0usize;
        let r = cmaes(2, &o, batch, |e: &[Evaluated]| {
            seen += e.len();
            Ok(())
        })
        .unwrap();
        assert_eq!(seen, r.evaluations);
        assert!(r.first_failure.is_some(), "{:?}", r.best);
        assert!(r.restarts >= 1);
        assert!(r.best.z.iter().all(|v| v.abs() <= 5.0));
    }
}
