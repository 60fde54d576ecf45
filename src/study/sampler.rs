//! The deterministic sampler: the draw of sample `i` is a pure function of `(seed, i)` (and, for a
//! Latin hypercube, of `samples`), so any sample can be reproduced alone, in any order, on any
//! thread or backend, and every controller sees the same draws.
//!
//! Sample 0 is the nominal instance. For `i >= 1` quantity `q` (catalogue id `id_q`, see
//! [`super::quantity`]) gets
//! - Monte Carlo: `u = unit_open(words(seed, Stream::Sampler, i, id_q)[0])`;
//! - Latin hypercube: `u = (perm_q(i - 1) + unit_open(words(seed, Stream::Sampler, i, id_q)[0])) / (samples - 1)`
//!   where `perm_q` is a pseudo-random permutation of `0..samples-1` keyed by `(seed, id_q)` on
//!   `Stream::Lhs` (counter `(id_q, round << 16 | half-word)`): an 8-round Feistel network on the
//!   smallest even number of bits that covers `samples - 1`, cycle-walked back into range. It is
//!   a bijection computed in O(1) memory; a lookup takes fewer than 4 network passes on average;
//!
//! and then `value = dist.quantile(nominal, u)`.
//!
//! **Correlated quantities** (`[[correlation]]`, [`super::correlation`]): a block whose matrix is
//! not the identity couples its members `q_1 .. q_k` (in study order) through the lower Cholesky
//! factor `L` of its normal-score matrix `R` (`R = L L^T`); every quantity in no block, and every
//! block with the identity matrix, draws exactly as above.
//! - Monte Carlo: with `z_m = Phi^-1(u_m)` of the independent draws above,
//!   `u_j = Phi(sum_{m <= j} L[j][m] z_m)`, clamped to [`unit_bounds`]. Row `j` of `L` has unit
//!   length, so `sum L[j][m] z_m` is standard normal and the marginal is exact; a member whose row
//!   is `e_j` (the first, or one uncorrelated with those before it) keeps its draw bit for bit.
//! - Latin hypercube (Iman-Conover): the members' strata are re-paired, not redrawn. With the
//!   independent strata `s_m(p)` of the positions `p = 0 .. samples-2` and their scores
//!   `z_m(p) = Phi^-1((s_m(p) + 1/2) / (samples - 1))`, the target scores are `y = L E^-1 z`, `E` the
//!   lower Cholesky factor of the scores' sample correlation matrix (so the scores' sample
//!   correlation is exactly `R`; `E = I` when that matrix is singular); member `j`'s stratum at
//!   position `p` is the rank of `y_j(p)` among all positions (ties by position). Each member
//!   keeps one draw per stratum, with the jitter of its independent draw:
//!   `u = (stratum + unit_open(words(seed, Stream::Sampler, i, id_q)[0])) / (samples - 1)`. The
//!   whole re-pairing is computed once from `(seed, samples)` when the sampler is made, so sample
//!   `i` alone is still sample `i` of the full design; a member whose row of `L E^-1` is
//!   diagonal (the first) keeps its strata.

use std::sync::Arc;

use super::correlation::CopulaBlock;
use super::{Design, Study};
use crate::rng::{self, Stream};
use crate::sim::Instance;
use crate::study::dist::{normal_cdf, normal_quantile};

/// Rounds of the Feistel permutation.
const FEISTEL_ROUNDS: u32 = 8;

/// Precomputed per-study sampling state (catalogue ids and the LHS permutation width).
#[derive(Debug, Clone, PartialEq)]
pub struct Sampler {
    seed: u64,
    samples: u32,
    design: Design,
    /// Catalogue id of every study quantity, in study order.
    ids: Vec<u32>,
    /// Half-width in bits of the Feistel domain (LHS only; the domain is `4^half_bits`).
    half_bits: u32,
    /// The `[[correlation]]` blocks that are not the identity, prepared.
    blocks: Vec<CopulaBlock>,
    /// Per study quantity: its (block, member) when it is in one of `blocks`.
    member: Vec<Option<(usize, usize)>>,
    /// Latin hypercube: the re-paired strata of every block member, `strata[b][j][pos]`.
    strata: Vec<Vec<Arc<[u32]>>>,
}

/// One sample: the value of every uncertain quantity (in `study.quantities` order) and the
/// instance they make.
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    pub values: Vec<f64>,
    pub instance: Instance<f64>,
}

/// The smallest and largest `u` the sampler can produce for `samples` and `design` (symmetric).
pub fn unit_bounds(samples: u32, design: Design) -> (f64, f64) {
    let u0: f64 = rng::unit_open(0);
    let lo = match design {
        Design::MonteCarlo => u0,
        Design::LatinHypercube => u0 / samples.saturating_sub(1).max(1) as f64,
    };
    (lo, 1.0 - lo)
}

impl Sampler {
    pub fn new(study: &Study) -> Self {
        let ids = study
            .quantities
            .iter()
            .map(|q| {
                q.id()
                    .expect("a validated study names catalogue quantities")
            })
            .collect();
        let m = study.samples.saturating_sub(1);
        // Smallest h >= 1 with 4^h >= m.
        let mut half_bits = 1;
        while half_bits < 16 && (1u64 << (2 * half_bits)) < m as u64 {
            half_bits += 1;
        }
        let names: Vec<&str> = study.quantities.iter().map(|q| q.name.as_str()).collect();
        let blocks: Vec<CopulaBlock> = study
            .correlations
            .iter()
            .filter(|c| !c.is_identity())
            .map(|c| {
                CopulaBlock::new(c, &names)
                    .expect("a validated study's correlation blocks name its quantities and are positive definite")
            })
            .collect();
        let mut member = vec![None; study.quantities.len()];
        for (b, block) in blocks.iter().enumerate() {
            for (j, &q) in block.members.iter().enumerate() {
                member[q] = Some((b, j));
            }
        }
        let mut sampler = Sampler {
            seed: study.seed,
            samples: study.samples,
            design: study.design,
            ids,
            half_bits,
            blocks,
            member,
            strata: Vec::new(),
        };
        if sampler.design == Design::LatinHypercube {
            sampler.strata = (0..sampler.blocks.len())
                .map(|b| sampler.repaired_strata(b))
                .collect();
        }
        sampler
    }

    /// The independent (Feistel) stratum of position `pos` for quantity `q`.
    fn feistel_stratum(&self, q: usize, pos: u32) -> u32 {
        let m = self.samples - 1;
        let id = self.ids[q];
        let mut x = self.feistel(id, pos);
        while x >= m {
            x = self.feistel(id, x);
        }
        x
    }

    /// The Iman-Conover re-pairing of block `b`'s strata (module documentation).
    fn repaired_strata(&self, b: usize) -> Vec<Arc<[u32]>> {
        let block = &self.blocks[b];
        let k = block.len();
        let m = self.samples.saturating_sub(1);
        let original: Vec<Vec<u32>> = block
            .members
            .iter()
            .map(|&q| (0..m).map(|p| self.feistel_stratum(q, p)).collect())
            .collect();
        if m < 2 {
            return original.into_iter().map(Arc::from).collect();
        }
        let mf = m as f64;
        let z: Vec<Vec<f64>> = original
            .iter()
            .map(|s| {
                s.iter()
                    .map(|&x| normal_quantile((x as f64 + 0.5) / mf))
                    .collect()
            })
            .collect();
        // The scores' sample correlation matrix and its lower Cholesky factor E.
        let mean: Vec<f64> = z.iter().map(|c| c.iter().sum::<f64>() / mf).collect();
        let cov = |a: usize, c: usize| -> f64 {
            z[a].iter()
                .zip(&z[c])
                .map(|(x, y)| (x - mean[a]) * (y - mean[c]))
                .sum::<f64>()
                / mf
        };
        let var: Vec<f64> = (0..k).map(|a| cov(a, a)).collect();
        let corr: Vec<Vec<f64>> = (0..k)
            .map(|a| {
                (0..k)
                    .map(|c| {
                        if a == c {
                            1.0
                        } else {
                            cov(a, c) / (var[a] * var[c]).sqrt()
                        }
                    })
                    .collect()
            })
            .collect();
        // T = L E^-1 (lower triangular); E = I when the sample correlation is singular.
        let l = nalgebra::DMatrix::from_fn(k, k, |i, j| block.at(i, j));
        let t = super::correlation::cholesky(&corr)
            .map(|e| nalgebra::DMatrix::from_row_slice(k, k, &e))
            .and_then(|e| e.solve_lower_triangular(&nalgebra::DMatrix::identity(k, k)))
            .map(|e_inv| &l * e_inv)
            .unwrap_or(l);
        (0..k)
            .map(|j| {
                if (0..j).all(|c| t[(j, c)] == 0.0) {
                    // A positive multiple of its own scores: the same ranks.
                    return Arc::from(original[j].clone());
                }
                let y: Vec<f64> = (0..m as usize)
                    .map(|p| (0..=j).map(|c| t[(j, c)] * z[c][p]).sum())
                    .collect();
                let mut order: Vec<u32> = (0..m).collect();
                order.sort_by(|&a, &c| y[a as usize].total_cmp(&y[c as usize]).then(a.cmp(&c)));
                let mut strata = vec![0u32; m as usize];
                for (rank, &p) in order.iter().enumerate() {
                    strata[p as usize] = rank as u32;
                }
                Arc::from(strata)
            })
            .collect()
    }

    /// The independent probability of quantity `q` in sample `sample` (Monte Carlo).
    fn raw_unit(&self, sample: u32, q: usize) -> f64 {
        rng::unit_open(rng::words(self.seed, Stream::Sampler, sample, self.ids[q])[0])
    }

    /// The Monte Carlo copula: member `j` of block `b` from the normal scores `z` of members
    /// `0 ..= j` (`z(c)`).
    fn copula_unit(&self, b: usize, j: usize, z: impl Fn(usize) -> f64) -> f64 {
        let block = &self.blocks[b];
        let y: f64 = (0..=j).map(|c| block.at(j, c) * z(c)).sum();
        let (lo, hi) = unit_bounds(self.samples, Design::MonteCarlo);
        normal_cdf(y).clamp(lo, hi)
    }

    /// Whether study quantity `q` is a member of a non-identity block, as (block, member).
    pub fn correlated(&self, q: usize) -> Option<(usize, usize)> {
        self.member[q]
    }

    /// The Feistel permutation of `[0, 4^half_bits)` for quantity id `id`.
    fn feistel(&self, id: u32, x: u32) -> u32 {
        let h = self.half_bits;
        let mask = (1u32 << h) - 1;
        let (mut l, mut r) = (x >> h, x & mask);
        for round in 0..FEISTEL_ROUNDS {
            let f = rng::words(self.seed, Stream::Lhs, id, (round << 16) | r)[0] & mask;
            (l, r) = (r, l ^ f);
        }
        (l << h) | r
    }

    /// The LHS stratum of position `pos` (in `0..samples-1`) for quantity `q` (study order):
    /// a permutation of `0..samples-1`.
    pub fn stratum(&self, q: usize, pos: u32) -> u32 {
        let m = self.samples - 1;
        assert!(pos < m, "LHS position {pos} out of range 0..{m}");
        match (self.member[q], self.strata.is_empty()) {
            (Some((b, j)), false) => self.strata[b][j][pos as usize],
            _ => self.feistel_stratum(q, pos),
        }
    }

    /// The probability `u` in (0, 1) of quantity `q` (index into `study.quantities`) in sample
    /// `sample >= 1`. Panics for sample 0 (nominal) and, in a Latin hypercube, for
    /// `sample >= samples`.
    pub fn unit(&self, sample: u32, q: usize) -> f64 {
        assert!(
            sample >= 1,
            "sample 0 is the nominal instance and draws nothing"
        );
        let jitter = self.raw_unit(sample, q);
        match self.design {
            Design::MonteCarlo => match self.member[q] {
                Some((b, j)) if !self.blocks[b].row_is_unit(j) => {
                    let members = &self.blocks[b].members;
                    self.copula_unit(b, j, |c| normal_quantile(self.raw_unit(sample, members[c])))
                }
                _ => jitter,
            },
            Design::LatinHypercube => {
                assert!(
                    sample < self.samples,
                    "sample {sample} is outside the Latin hypercube of {} samples",
                    self.samples
                );
                (self.stratum(q, sample - 1) as f64 + jitter) / (self.samples - 1) as f64
            }
        }
    }

    /// [`Sampler::unit`] of every quantity of `sample >= 1` (the copula's normal scores computed
    /// once per block).
    pub fn units(&self, sample: u32) -> Vec<f64> {
        if self.design == Design::LatinHypercube || self.blocks.is_empty() {
            return (0..self.ids.len()).map(|q| self.unit(sample, q)).collect();
        }
        assert!(
            sample >= 1,
            "sample 0 is the nominal instance and draws nothing"
        );
        let mut u: Vec<f64> = (0..self.ids.len())
            .map(|q| self.raw_unit(sample, q))
            .collect();
        for (b, block) in self.blocks.iter().enumerate() {
            let z: Vec<f64> = block
                .members
                .iter()
                .map(|&q| normal_quantile(u[q]))
                .collect();
            for (j, &q) in block.members.iter().enumerate() {
                if !block.row_is_unit(j) {
                    u[q] = self.copula_unit(b, j, |c| z[c]);
                }
            }
        }
        u
    }

    /// The draw of `sample`: sample 0 is the nominal instance; for `i >= 1` every quantity is
    /// drawn as described in the module documentation. `study` must be the study this sampler
    /// was made from. Panics for `sample >= samples` in a Latin hypercube (there is no stratum
    /// left); a Monte Carlo study can draw past `samples`.
    pub fn draw(&self, study: &Study, sample: u32) -> Draw {
        let mut instance = study.nominal_instance();
        instance.sample = sample;
        let units = (sample > 0).then(|| self.units(sample));
        let mut values = Vec::with_capacity(study.quantities.len());
        for (k, q) in study.quantities.iter().enumerate() {
            let v = match &units {
                None => q.nominal,
                Some(u) => q.dist.quantile(q.nominal, u[k]),
            };
            if let Some(r) = q.quantity_ref() {
                r.set(&mut instance, v);
            }
            values.push(v);
        }
        Draw { values, instance }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn study(design: &str, samples: u32) -> Study {
        let text = format!(
            "[study]\nseed = 3\nsamples = {samples}\ndesign = \"{design}\"\n\
             [uncertainty]\n\"vehicle.m11\" = {{ dist = \"uniform_pct\", pct = 10 }}\n\
             \"vehicle.m22\" = {{ dist = \"uniform_pct\", pct = 10 }}\n\
             \"vehicle.m33\" = {{ dist = \"uniform_pct\", pct = 10 }}\n\
             [[correlation]]\nkind = \"normal_scores\"\n\
             quantities = [\"vehicle.m22\", \"vehicle.m11\"]\nmatrix = [[1.0, 0.6], [0.6, 1.0]]\n"
        );
        super::super::parse_study(&text, "t.toml").unwrap()
    }

    /// Monte Carlo: the second member (study order) is `Phi(0.6 z_1 + 0.8 z_2)` of the independent
    /// scores (the Cholesky factor of [[1, 0.6], [0.6, 1]] is [[1, 0], [0.6, 0.8]]); the first and
    /// the unblocked quantity keep their independent draws bit for bit; `unit` and `units` agree.
    #[test]
    fn monte_carlo_copula_is_the_cholesky_map_of_the_scores() {
        let s = study("monte_carlo", 50);
        let sampler = s.sampler();
        let (m11, m22, m33) = (0, 1, 2);
        assert_eq!(sampler.correlated(m33), None);
        for i in 1..50 {
            let raw = |q: usize| sampler.raw_unit(i, q);
            let z1 = normal_quantile(raw(m11));
            let z2 = normal_quantile(raw(m22));
            let want = normal_cdf(0.6 * z1 + 0.8 * z2);
            let u = sampler.units(i);
            assert!((u[m22] - want).abs() < 1e-13, "{i}: {} vs {want}", u[m22]);
            assert_eq!(u[m11].to_bits(), raw(m11).to_bits());
            assert_eq!(u[m33].to_bits(), raw(m33).to_bits());
            for (q, &uq) in u.iter().enumerate() {
                assert_eq!(sampler.unit(i, q).to_bits(), uq.to_bits());
            }
        }
    }

    /// `Study::correlate_scores` is the Monte Carlo copula on the normal scores: mapping the
    /// independent scores and applying `Phi` gives the sampler's probabilities.
    #[test]
    fn correlate_scores_is_the_monte_carlo_copula() {
        let s = study("monte_carlo", 20);
        let sampler = s.sampler();
        for i in 1..20 {
            let mut z: Vec<f64> = (0..3)
                .map(|q| normal_quantile(sampler.raw_unit(i, q)))
                .collect();
            let before = z.clone();
            s.correlate_scores(&mut z);
            assert_eq!(z[0].to_bits(), before[0].to_bits());
            assert_eq!(z[2].to_bits(), before[2].to_bits());
            let u = sampler.units(i);
            for q in 0..3 {
                assert!((normal_cdf(z[q]) - u[q]).abs() < 1e-15, "{i} {q}");
            }
        }
    }

    /// Latin hypercube: the re-paired strata of every member are a permutation of the strata,
    /// the first member's are its Feistel strata, and the second's are not.
    #[test]
    fn latin_hypercube_repairing_permutes_the_strata() {
        for n in [2u32, 3, 4, 10, 101] {
            let s = study("latin_hypercube", n);
            let sampler = s.sampler();
            let m = n - 1;
            for q in 0..3 {
                let mut got: Vec<u32> = (0..m).map(|p| sampler.stratum(q, p)).collect();
                got.sort_unstable();
                assert_eq!(got, (0..m).collect::<Vec<_>>(), "n {n} q {q}");
            }
            let feistel =
                |q: usize| -> Vec<u32> { (0..m).map(|p| sampler.feistel_stratum(q, p)).collect() };
            let strata = |q: usize| -> Vec<u32> { (0..m).map(|p| sampler.stratum(q, p)).collect() };
            assert_eq!(strata(0), feistel(0));
            assert_eq!(strata(2), feistel(2));
            if n > 10 {
                assert_ne!(strata(1), feistel(1));
            }
        }
    }
}
