//! The earth-fixed water current (docs/model.md#14-the-loop-at-sea): a mean horizontal speed and
//! direction, a vertical component, and first-order Gauss-Markov variations of the speed and the
//! direction, discretised exactly on the plant step like the disturbance's
//! ([`crate::model::GaussMarkov`]) and held over each step.
//!
//! It enters the plant in Fossen's relative-velocity form: the velocity states are the velocities
//! relative to the water, every hydrodynamic term acts on them, and the position moves with the
//! water, `d(x, y, z)/dt = R(theta, psi) nu_r + v_c`. For a constant, irrotational current this is
//! exact; for a slowly varying one it neglects the current's own acceleration (Fossen 2011,
//! section 10.3).

use super::SeaParams;
use crate::rng::{self, Stream};
use crate::Real;

/// The variation of the current of one run.
#[derive(Debug, Clone, Copy)]
pub struct Water<T> {
    /// Speed [m/s] and direction [rad] variations at the current step.
    pub dev: [T; 2],
    a: [T; 2],
    b: [T; 2],
    seed: u64,
    sample: u32,
}

impl<T: Real> Water<T> {
    /// The variations at step 0, drawn from their stationary laws (zero where sigma is 0).
    pub fn new(p: &SeaParams<T>, dt: T, seed: u64, sample: u32) -> Self {
        let mut w = Water {
            dev: [T::zero(); 2],
            a: [T::zero(); 2],
            b: [T::zero(); 2],
            seed,
            sample,
        };
        let sig = [p.current_speed_sigma_mps, p.current_direction_sigma_rad];
        let tau = [p.current_speed_tau_s, p.current_direction_tau_s];
        for c in 0..2 {
            if sig[c] != T::zero() {
                let a = (-dt / tau[c]).exp();
                w.a[c] = a;
                w.b[c] = sig[c] * (T::one() - a * a).sqrt();
                w.dev[c] = sig[c] * w.noise(0, c);
            }
        }
        w
    }

    fn noise(&self, step: u32, c: usize) -> T {
        rng::normal(rng::words(
            self.seed,
            Stream::Water,
            self.sample,
            step.wrapping_mul(2).wrapping_add(c as u32),
        ))
    }

    /// From step `step` to `step + 1`.
    pub fn advance(&mut self, step: u32) {
        for c in 0..2 {
            if self.b[c] != T::zero() {
                self.dev[c] = self.a[c] * self.dev[c] + self.b[c] * self.noise(step + 1, c);
            }
        }
    }

    /// The current's earth-fixed velocity `(v_x, v_y, v_z)` [m/s] now.
    pub fn velocity(&self, p: &SeaParams<T>) -> [T; 3] {
        let speed = p.current_speed_mps + self.dev[0];
        let (s, c) = (p.current_direction_rad + self.dev[1]).sin_cos();
        [speed * c, speed * s, p.current_vertical_mps]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn still_water_and_a_constant_current() {
        let mut p = SeaParams::default();
        let w = Water::<f64>::new(&p, 0.01, 1, 2);
        assert_eq!(w.velocity(&p), [0.0, 0.0, 0.0]);
        p.current_speed_mps = 0.5;
        p.current_direction_rad = std::f64::consts::FRAC_PI_2;
        p.current_vertical_mps = 0.1;
        let mut w = Water::<f64>::new(&p, 0.01, 1, 2);
        w.advance(0);
        let v = w.velocity(&p);
        assert!(v[0].abs() < 1e-15 && (v[1] - 0.5).abs() < 1e-15 && v[2] == 0.1);
    }

    /// The variations and the velocity recomputed from their definitions (docs/model.md, section
    /// 14.1, "Current"): `dV` and `dbeta` start from their stationary laws and step as
    /// `x_{k+1} = a x_k + sigma sqrt(1 - a^2) n_{k+1}`, `a = exp(-dt/tau)`, each normal Threefry of
    /// `(seed, stream Water, sample, 2 k + c)` (`c` = 0 speed, 1 direction), and the water moves
    /// at `((V + dV) cos(beta + dbeta), (V + dV) sin(beta + dbeta), w_c)`. The statistics test
    /// below cannot see the sign of an innovation or of a variation (both are symmetric); this
    /// can.
    #[test]
    fn variations_and_velocity_are_their_recursion_from_the_rng() {
        let p = SeaParams {
            current_speed_mps: 0.4,
            current_direction_rad: 0.7,
            current_vertical_mps: -0.05,
            current_speed_sigma_mps: 0.1,
            current_speed_tau_s: 5.0,
            current_direction_sigma_rad: 0.3,
            current_direction_tau_s: 2.0,
            ..SeaParams::default()
        };
        let (dt, seed, sample) = (0.05f64, 11u64, 4u32);
        let normal = |k: u32, c: u32| -> f64 {
            rng::normal(rng::words(seed, Stream::Water, sample, 2 * k + c))
        };
        let sig = [p.current_speed_sigma_mps, p.current_direction_sigma_rad];
        let a = [
            (-dt / p.current_speed_tau_s).exp(),
            (-dt / p.current_direction_tau_s).exp(),
        ];
        let mut x = [sig[0] * normal(0, 0), sig[1] * normal(0, 1)];
        let mut w = Water::<f64>::new(&p, dt, seed, sample);
        for k in 0..40u32 {
            let v = w.velocity(&p);
            let speed = p.current_speed_mps + x[0];
            let dir = p.current_direction_rad + x[1];
            let want = [speed * dir.cos(), speed * dir.sin(), p.current_vertical_mps];
            for c in 0..3 {
                assert!(
                    (v[c] - want[c]).abs() < 1e-14,
                    "step {k}: {v:?} vs {want:?}"
                );
            }
            for c in 0..2 {
                let innovation = sig[c] * (1.0 - a[c] * a[c]).sqrt() * normal(k + 1, c as u32);
                x[c] = a[c] * x[c] + innovation;
            }
            w.advance(k);
        }
        assert!(x[0] != 0.0 && x[1] != 0.0);
    }

    /// The speed variation keeps its stationary variance and its autocorrelation at a fixed lag
    /// whatever the step.
    #[test]
    fn variation_statistics_do_not_depend_on_dt() {
        let p = SeaParams {
            current_speed_sigma_mps: 0.1,
            current_speed_tau_s: 5.0,
            ..SeaParams::default()
        };
        let n = 4000;
        for &dt in &[0.1f64, 0.01] {
            let steps = (2.0 / dt).round() as u32;
            let (mut s00, mut s01, mut s11) = (0.0, 0.0, 0.0);
            for sample in 0..n {
                let mut w = Water::<f64>::new(&p, dt, 3, sample);
                let x0 = w.dev[0];
                for k in 0..steps {
                    w.advance(k);
                }
                let x1 = w.dev[0];
                (s00, s01, s11) = (s00 + x0 * x0, s01 + x0 * x1, s11 + x1 * x1);
                assert_eq!(w.dev[1], 0.0);
            }
            let var = s11 / n as f64;
            assert!(
                (var - 0.01).abs() < 5.0 * 0.01 * (2.0 / n as f64).sqrt(),
                "dt {dt}: {var}"
            );
            let rho = s01 / (s00 * s11).sqrt();
            let expect = (-2.0 / 5.0f64).exp();
            assert!(
                (rho - expect).abs() < 5.0 * (1.0 - expect * expect) / (n as f64).sqrt(),
                "dt {dt}: {rho}"
            );
        }
    }
}
