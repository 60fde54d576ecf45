//! What the controller is given instead of the true state (docs/model.md#14-the-loop-at-sea).
//!
//! The measured state has the components `(x, y, z, theta, psi, u, v, w, q, r)`, in six groups
//! ([`super::SENSOR_GROUPS`]): position `(x, y)`, depth `z`, pitch `theta`, heading `psi`,
//! velocity `(u, v, w)` and rates `(q, r)`. A group updates every `sensor_steps[g]` plant steps
//! and is held between updates; at update `j` component `i` reads
//! `scale * truth + bias_j + sigma n_j`: white noise `sigma n_j`, a first-order Gauss-Markov bias
//! stepped exactly on the group's own update period (`bias_{j+1} = a bias_j + sigma_b sqrt(1 - a^2)
//! n'`, `a = exp(-period / tau)`, started from its stationary law), and for the velocities a
//! per-run scale factor `1 + scale_sigma n''` (one for the three axes). The statistics of the
//! measurement errors at the update times therefore depend on the update period and the
//! parameters alone, never on the plant step. A group without a rate reads the truth.
//!
//! Every normal number is a pure function of `(seed, sample, update index, component)` through
//! the counter-based RNG ([`crate::rng`], stream `Sensor`), so a sample is reproducible alone and
//! the GPU draws the same numbers.

use super::{Schedule, SeaParams, SENSOR_GROUP_OF};
use crate::rng::{self, Stream};
use crate::Real;

/// Components of the measured state.
pub const MEASURED_N: usize = 10;
/// The RNG counter slot of the velocity scale factor (no component uses it; the shader header's
/// `SENSOR_SCALE_SLOT`).
pub const SCALE_SLOT: u32 = 15;

/// `(sigma, bias_sigma, bias_tau_s)` of group `g`.
#[inline]
pub fn group<T: Copy>(p: &SeaParams<T>, g: usize) -> [T; 3] {
    match g {
        0 => [p.pos_sigma, p.pos_bias_sigma, p.pos_bias_tau_s],
        1 => [p.depth_sigma, p.depth_bias_sigma, p.depth_bias_tau_s],
        2 => [p.pitch_sigma, p.pitch_bias_sigma, p.pitch_bias_tau_s],
        3 => [p.heading_sigma, p.heading_bias_sigma, p.heading_bias_tau_s],
        4 => [p.vel_sigma, p.vel_bias_sigma, p.vel_bias_tau_s],
        _ => [p.rates_sigma, p.rates_bias_sigma, p.rates_bias_tau_s],
    }
}

/// The RNG counter of component `i` at update `j`: `32 j + 2 i + kind` (kind 0: white noise,
/// 1: bias), wrapping (a study has fewer than 2^27 updates per group).
#[inline]
pub fn sensor_counter(j: u32, i: u32, kind: u32) -> u32 {
    j.wrapping_mul(32).wrapping_add(2 * i + kind)
}

/// The sensors of one run: the held measurements and the biases.
#[derive(Debug, Clone, Copy)]
pub struct Sensors<T> {
    /// The measured state as last updated.
    pub meas: [T; MEASURED_N],
    /// The Gauss-Markov bias of each component.
    pub bias: [T; MEASURED_N],
    /// The velocity scale factor `1 + scale_sigma n`.
    pub scale: T,
    seed: u64,
    sample: u32,
}

impl<T: Real> Sensors<T> {
    pub fn new(p: &SeaParams<T>, seed: u64, sample: u32) -> Self {
        let mut s = Sensors {
            meas: [T::zero(); MEASURED_N],
            bias: [T::zero(); MEASURED_N],
            scale: T::one(),
            seed,
            sample,
        };
        if p.vel_scale_sigma != T::zero() {
            s.scale = T::one() + p.vel_scale_sigma * s.noise(sensor_counter(0, SCALE_SLOT, 0));
        }
        s
    }

    #[inline]
    fn noise(&self, counter: u32) -> T {
        rng::normal(rng::words(self.seed, Stream::Sensor, self.sample, counter))
    }

    /// Updates every group due at plant step `k` from the true state `truth`.
    pub fn update(
        &mut self,
        p: &SeaParams<T>,
        sched: &Schedule,
        dt: T,
        k: u32,
        truth: &[T; MEASURED_N],
    ) {
        for i in 0..MEASURED_N {
            let g = SENSOR_GROUP_OF[i];
            let n = sched.sensor_steps[g];
            if n == 0 || !k.is_multiple_of(n) {
                continue;
            }
            let j = k / n;
            let [sigma, bias_sigma, bias_tau] = group(p, g);
            if bias_sigma != T::zero() {
                let nb = self.noise(sensor_counter(j, i as u32, 1));
                self.bias[i] = if j == 0 {
                    bias_sigma * nb
                } else {
                    let a = (-(T::of_u32(n) * dt) / bias_tau).exp();
                    a * self.bias[i] + bias_sigma * (T::one() - a * a).sqrt() * nb
                };
            }
            let scale = if g == 4 { self.scale } else { T::one() };
            let mut m = scale * truth[i] + self.bias[i];
            if sigma != T::zero() {
                m += sigma * self.noise(sensor_counter(j, i as u32, 0));
            }
            self.meas[i] = m;
        }
    }

    /// What the controller reads now: the held measurement of every group with a rate, the truth
    /// of the others.
    pub fn read(&self, sched: &Schedule, truth: &[T; MEASURED_N]) -> [T; MEASURED_N] {
        std::array::from_fn(|i| {
            if sched.sensor_steps[SENSOR_GROUP_OF[i]] > 0 {
                self.meas[i]
            } else {
                truth[i]
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sched(n: u32) -> Schedule {
        Schedule {
            sample_steps: n,
            sensor_steps: [n; crate::sea::N_SENSOR_GROUPS],
            ..Schedule::default()
        }
    }

    /// Heading error statistics at the update times: variance `sigma^2 + sigma_b^2` and the
    /// lag-`L` autocovariance `sigma_b^2 exp(-L/tau)`, the same for two plant steps whose update
    /// periods are equal in seconds.
    #[test]
    fn heading_error_statistics_match_their_parameters_whatever_dt() {
        let p = SeaParams {
            heading_sigma: 0.01,
            heading_bias_sigma: 0.02,
            heading_bias_tau_s: 3.0,
            ..SeaParams::default()
        };
        let (period_s, lag_updates, n_runs) = (0.2, 5u32, 3000u32);
        for &dt in &[0.01f64, 0.05] {
            let n = (period_s / dt).round() as u32;
            let s = sched(n);
            let (mut var, mut cov) = (0.0, 0.0);
            for sample in 0..n_runs {
                let mut sen = Sensors::<f64>::new(&p, 9, sample);
                let truth = [0.5; MEASURED_N];
                let mut first = 0.0;
                for k in 0..=(lag_updates * n) {
                    sen.update(&p, &s, dt, k, &truth);
                    if k == 0 {
                        first = sen.meas[4] - 0.5;
                    }
                }
                let last = sen.meas[4] - 0.5;
                var += first * first;
                cov += first * last;
                assert_eq!(sen.meas[0], 0.5, "position has no noise");
            }
            let var = var / n_runs as f64;
            let cov = cov / n_runs as f64;
            let v_expect = 0.01f64.powi(2) + 0.02f64.powi(2);
            assert!(
                (var - v_expect).abs() < 5.0 * v_expect * (2.0 / n_runs as f64).sqrt(),
                "dt {dt}: var {var}"
            );
            let c_expect = 0.02f64.powi(2) * (-(lag_updates as f64 * period_s) / 3.0).exp();
            assert!(
                (cov - c_expect).abs() < 5.0 * v_expect / (n_runs as f64).sqrt(),
                "dt {dt}: cov {cov} vs {c_expect}"
            );
        }
    }

    /// Each group's keys reach its own components and no other: with only group `g`'s noise,
    /// bias and bias time constant set (distinct for every group), and the velocity scale factor,
    /// the error of component `i` at updates 0 and 1 is `(s_i - 1) x_i + b_{i,j} + sigma w_{i,j}`
    /// recomputed from docs/model.md (section 14.1, "Sensors": the groups position (x, y), depth
    /// (z), pitch, heading, velocity (u, v, w) and rates (q, r); the bias started from
    /// `N(0, sigma_b^2)` and stepped with `a = exp(-P/tau_b)`; `s = 1 + scale_sigma w''` for the
    /// velocities only, 1 elsewhere; the normals Threefry of `(seed, stream Sensor, sample,
    /// 32 j + 2 i + kind)`, `w''` at `i = SCALE_SLOT`), with `b + sigma w = 0` outside group `g`.
    #[test]
    fn each_group_reads_its_own_keys() {
        const GROUP_OF: [usize; MEASURED_N] = [0, 0, 1, 2, 3, 4, 4, 4, 5, 5];
        let (dt, seed, sample) = (0.02f64, 5u64, 3u32);
        let normal = |j: u32, i: usize, kind: u32| -> f64 {
            let counter = 32 * j + 2 * i as u32 + kind;
            rng::normal(rng::words(seed, Stream::Sensor, sample, counter))
        };
        for g in 0..6 {
            let (sigma, bias_sigma, tau) = (
                0.01 * (g + 1) as f64,
                0.003 * (g + 2) as f64,
                g as f64 + 1.5,
            );
            let mut p = SeaParams::<f64> {
                vel_scale_sigma: 0.02,
                ..SeaParams::default()
            };
            let [k_sigma, k_bias, k_tau] = match g {
                0 => [
                    &mut p.pos_sigma,
                    &mut p.pos_bias_sigma,
                    &mut p.pos_bias_tau_s,
                ],
                1 => [
                    &mut p.depth_sigma,
                    &mut p.depth_bias_sigma,
                    &mut p.depth_bias_tau_s,
                ],
                2 => [
                    &mut p.pitch_sigma,
                    &mut p.pitch_bias_sigma,
                    &mut p.pitch_bias_tau_s,
                ],
                3 => [
                    &mut p.heading_sigma,
                    &mut p.heading_bias_sigma,
                    &mut p.heading_bias_tau_s,
                ],
                4 => [
                    &mut p.vel_sigma,
                    &mut p.vel_bias_sigma,
                    &mut p.vel_bias_tau_s,
                ],
                _ => [
                    &mut p.rates_sigma,
                    &mut p.rates_bias_sigma,
                    &mut p.rates_bias_tau_s,
                ],
            };
            (*k_sigma, *k_bias, *k_tau) = (sigma, bias_sigma, tau);
            let s = sched(1);
            let truth: [f64; MEASURED_N] = std::array::from_fn(|i| 0.1 * i as f64);
            let mut sen = Sensors::<f64>::new(&p, seed, sample);
            let a = (-dt / tau).exp();
            let scale = 1.0 + p.vel_scale_sigma * normal(0, SCALE_SLOT as usize, 0);
            let mut bias = [0.0; MEASURED_N];
            for j in 0..2u32 {
                sen.update(&p, &s, dt, j, &truth);
                let read = sen.read(&s, &truth);
                for i in 0..MEASURED_N {
                    let scaled = if GROUP_OF[i] == 4 {
                        (scale - 1.0) * truth[i]
                    } else {
                        0.0
                    };
                    let noise = if GROUP_OF[i] == g {
                        let nb = normal(j, i, 1);
                        bias[i] = if j == 0 {
                            bias_sigma * nb
                        } else {
                            a * bias[i] + bias_sigma * (1.0 - a * a).sqrt() * nb
                        };
                        bias[i] + sigma * normal(j, i, 0)
                    } else {
                        0.0
                    };
                    let want = scaled + noise;
                    let got = read[i] - truth[i];
                    assert!(
                        (got - want).abs() < 1e-15,
                        "group {g}, component {i}, update {j}: error {got:e}, want {want:e}"
                    );
                }
            }
        }
    }

    #[test]
    fn held_between_updates_and_truth_without_a_rate() {
        let p = SeaParams {
            vel_sigma: 0.1,
            vel_scale_sigma: 0.01,
            ..SeaParams::default()
        };
        let mut s = Schedule {
            sample_steps: 1,
            ..Schedule::default()
        };
        s.sensor_steps[4] = 3;
        let mut sen = Sensors::<f64>::new(&p, 1, 7);
        assert!(sen.scale != 1.0 && (sen.scale - 1.0).abs() < 0.06);
        let mut held = [0.0; 3];
        for k in 0..7u32 {
            let truth: [f64; MEASURED_N] = std::array::from_fn(|i| i as f64 + k as f64);
            sen.update(&p, &s, 0.01, k, &truth);
            let r = sen.read(&s, &truth);
            if k % 3 == 0 {
                held = [r[5], r[6], r[7]];
                assert!((r[5] - sen.scale * truth[5]).abs() < 0.6);
            }
            assert_eq!([r[5], r[6], r[7]], held, "k {k}");
            assert_eq!(r[4], truth[4]);
        }
        // The same sample alone draws the same numbers.
        let again = Sensors::<f64>::new(&p, 1, 7);
        assert_eq!(again.scale, sen.scale);
    }
}
