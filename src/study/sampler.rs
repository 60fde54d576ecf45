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

use super::{Design, Study};
use crate::rng::{self, Stream};
use crate::sim::Instance;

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
        Sampler {
            seed: study.seed,
            samples: study.samples,
            design: study.design,
            ids,
            half_bits,
        }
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
        let id = self.ids[q];
        let mut x = self.feistel(id, pos);
        while x >= m {
            x = self.feistel(id, x);
        }
        x
    }

    /// The probability `u` in (0, 1) of quantity `q` (index into `study.quantities`) in sample
    /// `sample >= 1`. Panics for sample 0 (nominal) and, in a Latin hypercube, for
    /// `sample >= samples`.
    pub fn unit(&self, sample: u32, q: usize) -> f64 {
        assert!(
            sample >= 1,
            "sample 0 is the nominal instance and draws nothing"
        );
        let jitter: f64 =
            rng::unit_open(rng::words(self.seed, Stream::Sampler, sample, self.ids[q])[0]);
        match self.design {
            Design::MonteCarlo => jitter,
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

    /// The draw of `sample`: sample 0 is the nominal instance; for `i >= 1` every quantity is
    /// drawn as described in the module documentation. `study` must be the study this sampler
    /// was made from. Panics for `sample >= samples` in a Latin hypercube (there is no stratum
    /// left); a Monte Carlo study can draw past `samples`.
    pub fn draw(&self, study: &Study, sample: u32) -> Draw {
        let mut instance = study.nominal_instance();
        instance.sample = sample;
        let mut values = Vec::with_capacity(study.quantities.len());
        for (k, q) in study.quantities.iter().enumerate() {
            let v = if sample == 0 {
                q.nominal
            } else {
                q.dist.quantile(q.nominal, self.unit(sample, k))
            };
            if let Some(r) = q.quantity_ref() {
                r.set(&mut instance, v);
            }
            values.push(v);
        }
        Draw { values, instance }
    }
}
