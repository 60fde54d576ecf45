//! Disturbance accelerations `d_k`, k = u, v, w, q, r (eq. 2): per channel a bias, a sum of
//! sinusoids and a first-order Gauss-Markov current.
//!
//! The Gauss-Markov part `dx = -x/T dt + sigma sqrt(2/T) dW` is discretised exactly:
//! `x_{k+1} = a x_k + sigma sqrt(1 - a^2) n_k` with `a = exp(-dt/T)` and `n_k ~ N(0,1)`, started from
//! its stationary law `x_0 ~ N(0, sigma^2)`. Its mean, variance `sigma^2` and autocorrelation
//! `exp(-|tau|/T)` at the step times therefore do not depend on `dt`. Within a step it is held
//! constant (zero-order hold over the RK4 stages). `n_k` comes from the counter-based RNG keyed on
//! `(seed, sample, step, channel)`, so the current of any sample is reproducible alone, and the GPU
//! computes the same words.

use crate::model::reference::{Sine, MAX_SINES};
use crate::real::Mask as _;
use crate::rng::{self, Stream};
use crate::{Num, Real};

/// Number of disturbance channels `(u, v, w, q, r)`.
pub const DISTURBANCE_CHANNELS: usize = 5;
/// Channel names.
pub const CHANNEL_NAMES: [&str; DISTURBANCE_CHANNELS] = ["u", "v", "w", "q", "r"];

/// One channel: `bias` [m/s^2 or rad/s^2], sinusoids (amplitude in the same unit, frequency rad/s,
/// phase rad), Gauss-Markov stationary standard deviation `gm_sigma` (same unit) and correlation time
/// `gm_tau` [s] (`gm_sigma = 0` switches it off).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DisturbanceChannel<T = f64> {
    pub bias: T,
    pub sines: [Sine<T>; MAX_SINES],
    pub gm_sigma: T,
    pub gm_tau: T,
}

impl Default for DisturbanceChannel<f64> {
    fn default() -> Self {
        DisturbanceChannel {
            bias: 0.0,
            sines: [Sine::default(); MAX_SINES],
            gm_sigma: 0.0,
            gm_tau: 10.0,
        }
    }
}

/// The disturbance of one instance.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Disturbance<T = f64> {
    pub channels: [DisturbanceChannel<T>; DISTURBANCE_CHANNELS],
}

impl Disturbance<f64> {
    /// The paper's disturbance, read as `d_k = 0.5 sin(t) + 0.5 sin(t/10)` for every channel (the
    /// OCR prints "0.5 sign(k) + 0.5 sin(t/10)"; see docs/errata.md).
    pub fn paper() -> Self {
        let mut c = DisturbanceChannel::default();
        c.sines[0] = Sine {
            amp: 0.5,
            freq: 1.0,
            phase: 0.0,
        };
        c.sines[1] = Sine {
            amp: 0.5,
            freq: 0.1,
            phase: 0.0,
        };
        Disturbance {
            channels: [c; DISTURBANCE_CHANNELS],
        }
    }

    /// No disturbance at all.
    pub fn none() -> Self {
        Disturbance {
            channels: [DisturbanceChannel::default(); DISTURBANCE_CHANNELS],
        }
    }
}

impl<T: Real> Disturbance<T> {
    pub fn cast<U: Real>(&self) -> Disturbance<U> {
        Disturbance {
            channels: self.channels.map(|c| DisturbanceChannel {
                bias: U::c(c.bias.to_f64()),
                sines: c.sines.map(|s| s.cast()),
                gm_sigma: U::c(c.gm_sigma.to_f64()),
                gm_tau: U::c(c.gm_tau.to_f64()),
            }),
        }
    }

    /// The disturbances of `L::LANES` instances, lane `i` from `lane(i)`.
    pub fn gather<'a, L: Num<Scalar = T>>(
        lane: impl Fn(usize) -> &'a Disturbance<T>,
    ) -> Disturbance<L> {
        let field =
            |f: &dyn Fn(&Disturbance<T>) -> T| crate::real::lanes::from_fn::<L>(|i| f(lane(i)));
        Disturbance {
            channels: std::array::from_fn(|c| DisturbanceChannel {
                bias: field(&|d| d.channels[c].bias),
                sines: std::array::from_fn(|k| Sine {
                    amp: field(&|d| d.channels[c].sines[k].amp),
                    freq: field(&|d| d.channels[c].sines[k].freq),
                    phase: field(&|d| d.channels[c].sines[k].phase),
                }),
                gm_sigma: field(&|d| d.channels[c].gm_sigma),
                gm_tau: field(&|d| d.channels[c].gm_tau),
            }),
        }
    }
}

impl<T: Num> Disturbance<T> {
    /// The deterministic part (bias and sinusoids) of every channel at `t` [s]. A sinusoid whose
    /// amplitude is zero in every lane costs nothing; in a lane where it is zero it adds nothing.
    /// A sinusoid with the frequency and phase of one already evaluated (in every lane; the paper's
    /// five channels share two) reuses its sine.
    #[inline]
    pub fn deterministic(&self, t: T) -> [T; DISTURBANCE_CHANNELS] {
        let mut d = [T::zero(); DISTURBANCE_CHANNELS];
        let mut seen: [(T, T, T); DISTURBANCE_CHANNELS * MAX_SINES] =
            [(T::zero(), T::zero(), T::zero()); DISTURBANCE_CHANNELS * MAX_SINES];
        let mut n_seen = 0;
        for (dk, c) in d.iter_mut().zip(&self.channels) {
            let mut x = c.bias;
            for s in &c.sines {
                let off = s.amp.eq_mask(T::zero());
                if !(!off).any() {
                    continue;
                }
                let known = seen[..n_seen]
                    .iter()
                    .find(|(f, p, _)| (f.eq_mask(s.freq) & p.eq_mask(s.phase)).all());
                let sn = match known {
                    Some(&(_, _, sn)) => sn,
                    None => {
                        let sn = (s.freq * t + s.phase).sin();
                        seen[n_seen] = (s.freq, s.phase, sn);
                        n_seen += 1;
                        sn
                    }
                };
                x = T::select(off, x, x + s.amp * sn);
            }
            *dk = x;
        }
        d
    }
}

/// The Gauss-Markov currents of one instance, stepped exactly.
#[derive(Debug, Clone, Copy)]
pub struct GaussMarkov<T> {
    /// Current values of the five channels.
    pub x: [T; DISTURBANCE_CHANNELS],
    /// `a = exp(-dt/T)` per channel.
    a: [T; DISTURBANCE_CHANNELS],
    /// `sigma sqrt(1 - a^2)` per channel.
    b: [T; DISTURBANCE_CHANNELS],
    seed: u64,
    sample: u32,
}

/// The RNG counter of channel `ch` at step `step`: `step * DISTURBANCE_CHANNELS + ch` (wrapping; a study is
/// limited to fewer than 2^32 / 5 steps).
#[inline]
pub fn current_counter(step: u32, ch: usize) -> u32 {
    step.wrapping_mul(DISTURBANCE_CHANNELS as u32)
        .wrapping_add(ch as u32)
}

impl<T: Real> GaussMarkov<T> {
    /// The process at step 0, drawn from its stationary law.
    pub fn new(dist: &Disturbance<T>, dt: T, seed: u64, sample: u32) -> Self {
        let mut gm = GaussMarkov {
            x: [T::zero(); DISTURBANCE_CHANNELS],
            a: [T::zero(); DISTURBANCE_CHANNELS],
            b: [T::zero(); DISTURBANCE_CHANNELS],
            seed,
            sample,
        };
        for (k, c) in dist.channels.iter().enumerate() {
            if c.gm_sigma != T::zero() {
                let a = (-dt / c.gm_tau).exp();
                gm.a[k] = a;
                gm.b[k] = c.gm_sigma * (T::one() - a * a).sqrt();
                gm.x[k] = c.gm_sigma * gm.noise(0, k);
            }
        }
        gm
    }

    #[inline]
    fn noise(&self, step: u32, ch: usize) -> T {
        rng::normal(rng::words(
            self.seed,
            Stream::Current,
            self.sample,
            current_counter(step, ch),
        ))
    }

    /// Advances from step `step` to `step + 1`.
    #[inline]
    pub fn advance(&mut self, step: u32) {
        for k in 0..DISTURBANCE_CHANNELS {
            if self.b[k] != T::zero() {
                self.x[k] = self.a[k] * self.x[k] + self.b[k] * self.noise(step + 1, k);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact discretisation keeps the stationary variance and the autocorrelation at a fixed
    /// lag whatever the step: checked at two steps a factor 10 apart, over many samples.
    #[test]
    fn gauss_markov_statistics_do_not_depend_on_dt() {
        let mut dist = Disturbance::none();
        dist.channels[2].gm_sigma = 0.3;
        dist.channels[2].gm_tau = 2.0;
        let lag_s = 1.0;
        let n = 4000;
        for &dt in &[0.1f64, 0.01] {
            let steps = (lag_s / dt).round() as u32;
            let (mut s00, mut s01, mut s11) = (0.0, 0.0, 0.0);
            for sample in 0..n {
                let mut gm = GaussMarkov::<f64>::new(&dist, dt, 11, sample);
                let x0 = gm.x[2];
                for k in 0..steps {
                    gm.advance(k);
                }
                let x1 = gm.x[2];
                s00 += x0 * x0;
                s01 += x0 * x1;
                s11 += x1 * x1;
                assert_eq!(gm.x[0], 0.0);
            }
            let var0 = s00 / n as f64;
            let var1 = s11 / n as f64;
            let rho = s01 / (s00 * s11).sqrt();
            let se_var = 0.09 * (2.0 / n as f64).sqrt();
            assert!((var0 - 0.09).abs() < 5.0 * se_var, "dt {dt}: var0 {var0}");
            assert!((var1 - 0.09).abs() < 5.0 * se_var, "dt {dt}: var1 {var1}");
            let expect = (-lag_s / 2.0f64).exp();
            assert!(
                (rho - expect).abs() < 5.0 * (1.0 - expect * expect) / (n as f64).sqrt(),
                "dt {dt}: rho {rho} vs {expect}"
            );
        }
    }

    #[test]
    fn paper_disturbance_reading() {
        let d = Disturbance::paper().deterministic(2.0);
        let expect = 0.5 * 2.0f64.sin() + 0.5 * 0.2f64.sin();
        for x in d {
            assert!((x - expect).abs() < 1e-15);
        }
    }

    #[test]
    fn one_sample_reproduces_alone() {
        let mut dist = Disturbance::none();
        dist.channels[0].gm_sigma = 1.0;
        let mut a = GaussMarkov::<f64>::new(&dist, 0.01, 5, 9);
        let mut b = GaussMarkov::<f64>::new(&dist, 0.01, 5, 9);
        let mut other = GaussMarkov::<f64>::new(&dist, 0.01, 5, 10);
        for k in 0..100 {
            a.advance(k);
            other.advance(k);
            b.advance(k);
        }
        assert_eq!(a.x, b.x);
        assert_ne!(a.x, other.x);
    }
}
