//! Barrier Lyapunov functions `V(z, b)` of one error channel and the ratios the control law needs
//! (docs/model.md#6-barrier-functions).
//!
//! The law divides by `Vz`, which vanishes at `z = 0`. Instead of dividing, each barrier returns the
//! ratios `V/Vz`, `V^(3/4)/Vz` and `Vb/Vz` in closed forms that are smooth (or, for the `3/4` power,
//! continuous) at `z = 0`, computed from the ratio `z/b` so that `f32` keeps its precision near the
//! barrier.

use crate::real::sig_sqrt;
use crate::Num;

/// The barrier of a controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Barrier {
    /// The paper's tan-type BLF: `V = (b^2/pi) tan(pi z^2 / (2 b^2))`.
    Tan,
    /// The log-type BLF of the paper's ref. [22]: `V = 0.5 ln(b^2 / (b^2 - z^2))`.
    Log,
    /// No constraint: `V = z^2 / 2` (the `b -> infinity` limit of `Tan`).
    Quadratic,
}

impl Barrier {
    /// Whether the controller is undefined past `|z| = b`.
    pub fn constrains(self) -> bool {
        !matches!(self, Barrier::Quadratic)
    }

    /// Numeric code shared with the shaders.
    pub fn code(self) -> u32 {
        match self {
            Barrier::Tan => 0,
            Barrier::Log => 1,
            Barrier::Quadratic => 2,
        }
    }
}

/// `V`, its partial derivatives and the three ratios at one `(z, b)`.
#[derive(Debug, Clone, Copy)]
pub struct BarrierEval<T: Num> {
    pub v: T,
    pub vz: T,
    pub vb: T,
    /// `V / Vz`.
    pub v_over_vz: T,
    /// `V^(3/4) / Vz`.
    pub v34_over_vz: T,
    /// `Vb / Vz`.
    pub vb_over_vz: T,
    /// `|z| >= b` (or not comparable) for a constraining barrier, per lane: every other field is
    /// then meaningless.
    pub breached: T::Mask,
}

/// `sin(2a)/(2a)` and `tan(a)/a` from `sin(a)`, `cos(a)` (no further transcendental), by their
/// series near 0.
#[inline]
fn sinc2_tanc<T: Num>(a: T, sa: T, ca: T) -> (T, T) {
    let a2 = a * a;
    let near = a2.lt(T::c(2.5e-5));
    // sinc(2a) = 1 - (2a)^2/6 + (2a)^4/120; tan(a)/a = 1 + a^2/3 + 2 a^4/15.
    let x2 = T::c(4.0) * a2;
    let series = (
        T::one() - x2 / T::c(6.0) + x2 * x2 / T::c(120.0),
        T::one() + a2 / T::c(3.0) + T::c(2.0 / 15.0) * a2 * a2,
    );
    (
        T::select(near, series.0, sa * ca / a),
        T::select(near, series.1, sa / (ca * a)),
    )
}

/// `x^(3/4)` for `x >= 0` as `sqrt(x) sqrt(sqrt(x))` (two square roots instead of a `powf`).
#[inline]
pub fn pow34<T: Num>(x: T) -> T {
    let r = x.sqrt();
    r * r.sqrt()
}

/// `-ln(1 - s)/s`, by its series near 0.
#[inline]
fn neg_log1m_over<T: Num>(s: T) -> T {
    let series = T::one() + s / T::c(2.0) + s * s / T::c(3.0) + s * s * s / T::c(4.0);
    T::select(s.lt(T::c(1e-3)), series, -(-s).ln_1p() / s)
}

impl Barrier {
    /// Evaluates the barrier at error `z` and bound `b > 0`.
    #[inline]
    pub fn eval<T: Num>(self, z: T, b: T) -> BarrierEval<T> {
        let two_m34 = T::c(0.5f64.powf(0.75));
        match self {
            Barrier::Quadratic => BarrierEval {
                v: z * z / T::c(2.0),
                vz: z,
                vb: T::zero(),
                v_over_vz: z / T::c(2.0),
                v34_over_vz: two_m34 * sig_sqrt(z),
                vb_over_vz: T::zero(),
                breached: T::mask_none(),
            },
            Barrier::Tan => {
                let ratio = z / b;
                let a = T::frac_pi_2() * ratio * ratio;
                let breached = !ratio.abs().lt(T::one());
                let (sa, ca) = a.sin_cos();
                let ta = sa / ca;
                let sec2 = T::one() / (ca * ca);
                let (s2, tc) = sinc2_tanc(a, sa, ca);
                BarrierEval {
                    v: b * b / T::pi() * ta,
                    vz: z * sec2,
                    vb: T::c(2.0) * b / T::pi() * ta - z * ratio * sec2,
                    v_over_vz: z / T::c(2.0) * s2,
                    v34_over_vz: two_m34 * sig_sqrt(z) * pow34(tc) * ca * ca,
                    vb_over_vz: ratio * (s2 - T::one()),
                    breached,
                }
            }
            Barrier::Log => {
                let ratio = z / b;
                let s = ratio * ratio;
                let breached = !s.lt(T::one());
                let one_m_s = T::one() - s;
                let l = neg_log1m_over(s);
                BarrierEval {
                    v: s * l / T::c(2.0),
                    vz: z / (b * b * one_m_s),
                    vb: -s / (b * one_m_s),
                    v_over_vz: z / T::c(2.0) * one_m_s * l,
                    v34_over_vz: two_m34 * sig_sqrt(z) * b.sqrt() * one_m_s * pow34(l),
                    vb_over_vz: -ratio,
                    breached,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [Barrier; 3] = [Barrier::Tan, Barrier::Log, Barrier::Quadratic];

    /// V's partial derivatives against central finite differences, and the ratios against the
    /// plain quotients away from z = 0.
    #[test]
    fn partials_and_ratios_match_definitions() {
        for barrier in ALL {
            for &(z, b) in &[
                (0.3f64, 1.0f64),
                (-0.7, 1.2),
                (2.0, 15.0),
                (-0.04, 0.05),
                (0.9, 1.0),
            ] {
                let e = barrier.eval(z, b);
                let h = 1e-6 * b;
                let vz_fd = (barrier.eval(z + h, b).v - barrier.eval(z - h, b).v) / (2.0 * h);
                let vb_fd = (barrier.eval(z, b + h).v - barrier.eval(z, b - h).v) / (2.0 * h);
                let tol = 1e-6 * (1.0 + e.vz.abs() + e.vb.abs());
                assert!(
                    (vz_fd - e.vz).abs() < tol,
                    "{barrier:?} Vz at {z},{b}: {vz_fd} vs {}",
                    e.vz
                );
                assert!(
                    (vb_fd - e.vb).abs() < tol,
                    "{barrier:?} Vb at {z},{b}: {vb_fd} vs {}",
                    e.vb
                );
                let rel = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()));
                assert!(rel(e.v_over_vz, e.v / e.vz), "{barrier:?} V/Vz");
                assert!(
                    rel(e.v34_over_vz, e.v.powf(0.75) / e.vz),
                    "{barrier:?} V^3/4/Vz"
                );
                assert!(rel(e.vb_over_vz, e.vb / e.vz), "{barrier:?} Vb/Vz");
                assert!(!e.breached);
            }
        }
    }

    #[test]
    fn no_nan_at_zero_and_breach_detected() {
        for barrier in ALL {
            let e = barrier.eval(0.0f64, 1.0);
            for x in [e.v, e.vz, e.vb, e.v_over_vz, e.v34_over_vz, e.vb_over_vz] {
                assert_eq!(x, 0.0, "{barrier:?}");
            }
            let e32 = barrier.eval(0.0f32, 1.0);
            assert!(e32.v34_over_vz == 0.0 && e32.v_over_vz == 0.0);
            assert_eq!(barrier.eval(1.0f64, 1.0).breached, barrier.constrains());
            assert_eq!(barrier.eval(-1.5f64, 1.0).breached, barrier.constrains());
        }
    }

    /// The shaders dispatch on these codes (constants generated from them in
    /// `backend::gpu::shader`), so they must tell the three barriers apart.
    #[test]
    fn codes_tell_the_barriers_apart() {
        for (i, a) in ALL.iter().enumerate() {
            for b in &ALL[..i] {
                assert_ne!(a.code(), b.code(), "{a:?} and {b:?}");
            }
        }
    }

    /// The tan barrier tends to the quadratic one as b grows.
    #[test]
    fn tan_tends_to_quadratic() {
        let t = Barrier::Tan.eval(0.5f64, 1e4);
        let q = Barrier::Quadratic.eval(0.5f64, 1e4);
        assert!((t.v - q.v).abs() < 1e-9 && (t.vz - q.vz).abs() < 1e-9);
    }
}
