//! The standard-normal space both rare-failure methods search, and its map to the study's
//! quantities: coordinate `z_q` of a point becomes quantity `q`'s value through the exact quantile
//! function of its distribution, `value = F_q^-1(Phi(z_q))`, computed without the round trip
//! through `Phi` where a closed form exists (normal, log-normal) and in the tail where it is
//! accurate (the upper tail by symmetry), so that `|z|` up to 37 maps to distinct values.
//!
//! Also here: the random numbers of the searches, all from the counter-based generator
//! ([`crate::rng`], stream [`Stream::Rare`]): a draw is a pure function of
//! `(seed, purpose, a, b)`, so a search is reproducible from its seed alone.

use crate::rng::{self, Stream};
use crate::study::dist::{normal_cdf, normal_quantile, truncated_standard_quantile};
use crate::study::Distribution;

/// Largest `|z|` used: `Phi(-37.5)` is still a normal f64, beyond it the tail is 0.
pub const Z_MAX: f64 = 37.5;

/// `F^-1(Phi(z))` of `dist` (nominal value `nominal`, as [`Distribution::quantile`] takes it):
/// the value a standard-normal coordinate `z` stands for. Monotone non-decreasing in `z`; the
/// values of bounded distributions stay inside their bounds for every `z`.
pub fn value_at_z(dist: &Distribution, nominal: f64, z: f64) -> f64 {
    let z = if z.is_nan() {
        0.0
    } else {
        z.clamp(-Z_MAX, Z_MAX)
    };
    // The tail probability of z, Phi(-|z|): accurate on both sides (u = Phi(z) for z <= 0 and
    // 1 - u for z > 0).
    let lower_u = normal_cdf(-z.abs());
    match *dist {
        Distribution::Fixed { value } => value,
        Distribution::Normal { mean, std } => mean + std * z,
        Distribution::LogNormal { mu, sigma } => (mu + sigma * z).exp(),
        Distribution::Uniform { low, high } => {
            if z <= 0.0 {
                low + (high - low) * lower_u
            } else {
                high - (high - low) * lower_u
            }
        }
        Distribution::UniformPct { pct } => {
            let half = nominal.abs() * pct / 100.0;
            if z <= 0.0 {
                (nominal - half) + 2.0 * half * lower_u
            } else {
                (nominal + half) - 2.0 * half * lower_u
            }
        }
        Distribution::TruncatedNormal {
            mean,
            std,
            low,
            high,
        } => {
            let (a, b) = ((low - mean) / std, (high - mean) / std);
            // The upper half by the mirror image, where `truncated_standard_quantile` works in its
            // accurate lower tail.
            let t = if z <= 0.0 {
                truncated_standard_quantile(a, b, lower_u)
            } else {
                -truncated_standard_quantile(-b, -a, lower_u)
            };
            (mean + std * t).clamp(low, high)
        }
    }
}

/// The standard-normal coordinate of value `x` of `dist` (the inverse of [`value_at_z`] where it
/// is strictly monotone): `Phi^-1(F(x))`. For a fixed quantity, 0.
pub fn z_of_value(dist: &Distribution, nominal: f64, x: f64) -> f64 {
    let from_u = |u: f64| normal_quantile(u.clamp(0.0, 1.0)).clamp(-Z_MAX, Z_MAX);
    match *dist {
        Distribution::Fixed { .. } => 0.0,
        Distribution::Normal { mean, std } => (x - mean) / std,
        Distribution::LogNormal { mu, sigma } => (x.ln() - mu) / sigma,
        Distribution::Uniform { low, high } => from_u((x - low) / (high - low)),
        Distribution::UniformPct { pct } => {
            let half = nominal.abs() * pct / 100.0;
            from_u((x - (nominal - half)) / (2.0 * half))
        }
        Distribution::TruncatedNormal {
            mean,
            std,
            low,
            high,
        } => {
            let (a, b) = ((low - mean) / std, (high - mean) / std);
            let t = ((x - mean) / std).clamp(a, b);
            let (pa, pb, pt) = (normal_cdf(a), normal_cdf(b), normal_cdf(t));
            from_u((pt - pa) / (pb - pa))
        }
    }
}

/// What a draw of [`Draws`] is for; keeps the searches' numbers apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Purpose {
    /// Subset simulation, level 0 (plain Monte Carlo).
    SubsetLevel0 = 1,
    /// Subset simulation, the Metropolis proposals of the later levels.
    SubsetChain = 2,
    /// CMA-ES samples.
    Cmaes = 3,
    /// Uniform random search (the falsification baseline).
    RandomSearch = 4,
    /// Synthetic streams of the tests.
    Test = 15,
}

/// Counter-based random numbers of a search: `(seed, purpose)` and two counters. `a` carries the
/// purpose in its top 4 bits and must be below `2^28`.
#[derive(Debug, Clone, Copy)]
pub struct Draws {
    pub seed: u64,
    pub purpose: Purpose,
}

impl Draws {
    pub fn new(seed: u64, purpose: Purpose) -> Self {
        Draws { seed, purpose }
    }

    fn words(&self, a: u32, b: u32) -> [u32; 2] {
        debug_assert!(a < 1 << 28, "counter {a} too large");
        rng::words(self.seed, Stream::Rare, (self.purpose as u32) << 28 | a, b)
    }

    /// A uniform in (0, 1) with 53 random bits, `(k + 1/2) / 2^53`.
    pub fn uniform(&self, a: u32, b: u32) -> f64 {
        let [w0, w1] = self.words(a, b);
        let k = ((w0 as u64) << 21) | ((w1 as u64) >> 11);
        (k as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// A standard normal by inversion of [`Draws::uniform`].
    pub fn normal(&self, a: u32, b: u32) -> f64 {
        normal_quantile(self.uniform(a, b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_forms() {
        let n = Distribution::Normal {
            mean: 2.0,
            std: 0.5,
        };
        assert_eq!(value_at_z(&n, 2.0, 1.5), 2.75);
        let l = Distribution::LogNormal {
            mu: 1.0,
            sigma: 0.2,
        };
        assert!((value_at_z(&l, 0.0, -2.0) - (0.6f64).exp()).abs() < 1e-15);
        let u = Distribution::Uniform {
            low: 10.0,
            high: 14.0,
        };
        // Phi(0) = 1/2, Phi(1.959963984540054) = 0.975.
        assert_eq!(value_at_z(&u, 0.0, 0.0), 12.0);
        assert!((value_at_z(&u, 0.0, 1.959963984540054) - 13.9).abs() < 1e-12);
        assert!((value_at_z(&u, 0.0, -1.959963984540054) - 10.1).abs() < 1e-12);
        let p = Distribution::UniformPct { pct: 2.0 };
        assert!((value_at_z(&p, 25.0, 1.959963984540054) - (25.5 - 0.025 * 1.0)).abs() < 1e-12);
        // Deep tails stay inside the support and distinct from its ends.
        let hi = value_at_z(&u, 0.0, 8.0);
        assert!(hi < 14.0 && hi > 14.0 - 1e-14, "{hi}");
        assert_eq!(value_at_z(&u, 0.0, 1e9), 14.0);
        // Truncated normal on [0, inf) of N(0, 1): the half-normal, F(x) = 2 Phi(x) - 1.
        let t = Distribution::TruncatedNormal {
            mean: 0.0,
            std: 1.0,
            low: 0.0,
            high: 1e300,
        };
        for z in [-3.0, -0.5, 0.0, 0.7, 2.5] {
            let x = value_at_z(&t, 0.0, z);
            let f = 2.0 * normal_cdf(x) - 1.0;
            assert!((f - normal_cdf(z)).abs() < 1e-13, "z {z}: x {x}, F {f}");
        }
        // The upper tail of a truncated normal whose bounds are both far above the mean.
        let far = Distribution::TruncatedNormal {
            mean: 0.0,
            std: 1.0,
            low: 6.0,
            high: 7.0,
        };
        let (x1, x2) = (value_at_z(&far, 0.0, 5.0), value_at_z(&far, 0.0, 6.0));
        assert!(x1 < x2 && x2 < 7.0 && x1 > 6.0, "{x1} {x2}");
    }

    #[test]
    fn round_trips_and_monotone() {
        let dists = [
            (
                Distribution::Normal {
                    mean: 1.0,
                    std: 3.0,
                },
                1.0,
            ),
            (
                Distribution::LogNormal {
                    mu: 0.5,
                    sigma: 0.1,
                },
                1.0,
            ),
            (
                Distribution::Uniform {
                    low: -1.0,
                    high: 2.0,
                },
                0.0,
            ),
            (Distribution::UniformPct { pct: 5.0 }, 25.0),
            (
                Distribution::TruncatedNormal {
                    mean: 25.0,
                    std: 1.0,
                    low: 24.0,
                    high: 27.0,
                },
                25.0,
            ),
        ];
        for (d, nom) in dists {
            let mut last = f64::NEG_INFINITY;
            for i in -60..=60 {
                let z = i as f64 / 10.0;
                let x = value_at_z(&d, nom, z);
                assert!(x >= last, "{d:?} not monotone at z {z}");
                last = x;
                let back = z_of_value(&d, nom, x);
                assert!((back - z).abs() < 1e-6, "{d:?}: z {z} -> x {x} -> {back}");
            }
        }
    }

    #[test]
    fn draws_are_reproducible_and_standard() {
        let d = Draws::new(3, Purpose::Test);
        assert_eq!(d.normal(1, 2), d.normal(1, 2));
        assert_ne!(d.normal(1, 2), d.normal(1, 3));
        assert_ne!(d.uniform(1, 2), Draws::new(3, Purpose::Cmaes).uniform(1, 2));
        let n = 100_000u32;
        let (mut s1, mut s2) = (0.0, 0.0);
        for i in 0..n {
            let z = d.normal(7, i);
            s1 += z;
            s2 += z * z;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 5.0 / (n as f64).sqrt(), "{mean}");
        assert!((var - 1.0).abs() < 5.0 * (2.0 / n as f64).sqrt(), "{var}");
    }
}
