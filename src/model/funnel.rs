//! Prescribed-performance funnels (eqs. 7-8): `beta(t) = (beta_0 - beta_inf) exp(-w t) + beta_inf`.

use crate::{Num, Real};

/// One channel's funnel: `beta_0` and `beta_inf` in the unit of the error (m for rho_e, rad for the
/// angles), `rate` in 1/s. `settle_band` is the band (same unit) that defines the settling time.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Funnel<T = f64> {
    pub beta_0: T,
    pub beta_inf: T,
    pub rate: T,
    pub settle_band: T,
}

impl<T: Real> Funnel<T> {
    /// `(beta(t), beta_dot(t))`.
    #[inline]
    pub fn eval<L: Num<Scalar = T>>(&self, t: L) -> (L, L) {
        let rate = L::splat(self.rate);
        let e = (-rate * t).exp();
        let span = L::splat(self.beta_0 - self.beta_inf);
        (span * e + L::splat(self.beta_inf), -rate * span * e)
    }

    pub fn cast<U: Real>(&self) -> Funnel<U> {
        Funnel {
            beta_0: U::c(self.beta_0.to_f64()),
            beta_inf: U::c(self.beta_inf.to_f64()),
            rate: U::c(self.rate.to_f64()),
            settle_band: U::c(self.settle_band.to_f64()),
        }
    }
}

/// The three funnels of `(rho_e, theta_e, psi_e)`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Funnels<T = f64> {
    pub channels: [Funnel<T>; 3],
}

impl Funnels<f64> {
    /// The paper's funnels (docs/model.md#12-default-scenario) with `beta_u0 = 15` m (the OCR's
    /// value puts the paper's own start outside its funnel) and settling bands equal to
    /// `beta_inf`.
    pub fn paper() -> Self {
        use std::f64::consts::PI;
        Funnels {
            channels: [
                Funnel {
                    beta_0: 15.0,
                    beta_inf: 1.25,
                    rate: 0.3,
                    settle_band: 1.25,
                },
                Funnel {
                    beta_0: PI / 6.0,
                    beta_inf: 0.05,
                    rate: 0.5,
                    settle_band: 0.05,
                },
                Funnel {
                    beta_0: PI / 2.0,
                    beta_inf: 0.05,
                    rate: 0.5,
                    settle_band: 0.05,
                },
            ],
        }
    }
}

impl<T: Real> Funnels<T> {
    pub fn cast<U: Real>(&self) -> Funnels<U> {
        Funnels {
            channels: self.channels.map(|f| f.cast()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beta_and_its_derivative() {
        let f = Funnels::paper().channels[0];
        assert_eq!(f.eval(0.0).0, 15.0);
        assert!((f.eval(1e3).0 - 1.25).abs() < 1e-12);
        let (t, h) = (2.0, 1e-6);
        let fd = (f.eval(t + h).0 - f.eval(t - h).0) / (2.0 * h);
        assert!((fd - f.eval(t).1).abs() < 1e-8);
    }
}
