//! Reference trajectories: per axis `offset + slope t + sum_i a_i sin(w_i t + phi_i)`, with the
//! analytic first derivative. The paper's helix is one instance of this form.

use crate::{Num, Real};

/// The most sinusoids a reference axis or a disturbance channel may carry (fixed so that the GPU
/// layout is fixed).
pub const MAX_SINES: usize = 3;

/// One sinusoid `amp sin(freq t + phase)`: `amp` in the unit of the signal, `freq` in rad/s, `phase`
/// in rad.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Sine<T = f64> {
    pub amp: T,
    pub freq: T,
    pub phase: T,
}

impl<T: Real> Sine<T> {
    pub fn cast<U: Real>(&self) -> Sine<U> {
        Sine {
            amp: U::c(self.amp.to_f64()),
            freq: U::c(self.freq.to_f64()),
            phase: U::c(self.phase.to_f64()),
        }
    }
}

/// A sum of up to [`MAX_SINES`] sinusoids plus `offset + slope t`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Signal<T = f64> {
    pub offset: T,
    pub slope: T,
    pub sines: [Sine<T>; MAX_SINES],
}

impl<T: Real> Signal<T> {
    /// Value and time derivative at `t` [s]. Terms with zero amplitude cost nothing.
    #[inline]
    pub fn eval<L: Num<Scalar = T>>(&self, t: L) -> (L, L) {
        let mut x = L::splat(self.offset) + L::splat(self.slope) * t;
        let mut dx = L::splat(self.slope);
        for s in &self.sines {
            if s.amp != T::zero() {
                let (sn, cs) = (L::splat(s.freq) * t + L::splat(s.phase)).sin_cos();
                x += L::splat(s.amp) * sn;
                dx += L::splat(s.amp * s.freq) * cs;
            }
        }
        (x, dx)
    }

    /// Second time derivative at `t` [s] (the slope's is 0).
    #[inline]
    pub fn accel<L: Num<Scalar = T>>(&self, t: L) -> L {
        let mut a = L::zero();
        for s in &self.sines {
            if s.amp != T::zero() {
                let sn = (L::splat(s.freq) * t + L::splat(s.phase)).sin();
                a -= L::splat(s.amp * s.freq * s.freq) * sn;
            }
        }
        a
    }

    pub fn cast<U: Real>(&self) -> Signal<U> {
        Signal {
            offset: U::c(self.offset.to_f64()),
            slope: U::c(self.slope.to_f64()),
            sines: self.sines.map(|s| s.cast()),
        }
    }
}

/// A target trajectory `(xd(t), yd(t), zd(t))` in the earth frame, metres.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Reference<T = f64> {
    pub axes: [Signal<T>; 3],
}

impl Reference<f64> {
    /// The paper's helix: `xd = 5 sin(0.2t) + 5 cos(0.1t)`, `yd = 5 sin(0.1t) + 5 cos(0.2t)`,
    /// `zd = -10 - 0.1t` (cosines as sines with phase pi/2).
    pub fn paper() -> Self {
        let h = std::f64::consts::FRAC_PI_2;
        let s = |amp, freq, phase| Sine { amp, freq, phase };
        let z = Sine::default();
        Reference {
            axes: [
                Signal {
                    offset: 0.0,
                    slope: 0.0,
                    sines: [s(5.0, 0.2, 0.0), s(5.0, 0.1, h), z],
                },
                Signal {
                    offset: 0.0,
                    slope: 0.0,
                    sines: [s(5.0, 0.1, 0.0), s(5.0, 0.2, h), z],
                },
                Signal {
                    offset: -10.0,
                    slope: -0.1,
                    sines: [z; MAX_SINES],
                },
            ],
        }
    }
}

impl<T: Real> Reference<T> {
    /// Position [m] and velocity [m/s] of the target at `t` [s].
    #[inline]
    pub fn eval<L: Num<Scalar = T>>(&self, t: L) -> ([L; 3], [L; 3]) {
        let (x, dx) = self.axes[0].eval(t);
        let (y, dy) = self.axes[1].eval(t);
        let (z, dz) = self.axes[2].eval(t);
        ([x, y, z], [dx, dy, dz])
    }

    /// Acceleration [m/s^2] of the target at `t` [s].
    #[inline]
    pub fn accel<L: Num<Scalar = T>>(&self, t: L) -> [L; 3] {
        self.axes.map(|a| a.accel(t))
    }

    pub fn cast<U: Real>(&self) -> Reference<U> {
        Reference {
            axes: self.axes.map(|a| a.cast()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_helix_matches_closed_form_and_derivative() {
        let r = Reference::paper();
        for &t in &[0.0, 1.3, 17.0, 59.9] {
            let (p, v) = r.eval(t);
            let f: f64 = t;
            assert!((p[0] - (5.0 * (0.2 * f).sin() + 5.0 * (0.1 * f).cos())).abs() < 1e-12);
            assert!((p[1] - (5.0 * (0.1 * f).sin() + 5.0 * (0.2 * f).cos())).abs() < 1e-12);
            assert!((p[2] - (-10.0 - 0.1 * f)).abs() < 1e-12);
            let h = 1e-5;
            let (pp, _) = r.eval(t + h);
            let (pm, _) = r.eval(t - h);
            for i in 0..3 {
                assert!(((pp[i] - pm[i]) / (2.0 * h) - v[i]).abs() < 1e-8);
            }
        }
    }
}
