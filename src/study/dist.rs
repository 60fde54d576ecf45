//! Distributions of uncertain quantities, sampled by inversion: `value = quantile(nominal, u)` with
//! `u` in (0, 1) from the counter-based RNG (plain Monte Carlo) or from a Latin-hypercube stratum.
//!
//! The standard normal CDF and its inverse are implemented here to about 1e-15 (relative) without
//! extra crates: `erfc` from its power series (|x| < 1.5) and its continued fraction (|x| >= 1.5), and
//! the inverse from Acklam's rational approximation polished by Halley steps on that CDF.

use std::f64::consts::{FRAC_1_SQRT_2, PI};

/// The distribution of one uncertain quantity. In the study file: `{ dist = "<kind>", ... }`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "dist", rename_all = "snake_case", deny_unknown_fields)]
pub enum Distribution {
    /// Always `value` (which must equal the nominal value: a fixed quantity is not uncertain).
    Fixed { value: f64 },
    /// Uniform on `[low, high]`.
    Uniform { low: f64, high: f64 },
    /// Uniform on `nominal -+ |nominal| pct/100`, `pct` in (0, 100).
    UniformPct { pct: f64 },
    /// Normal with mean `mean` and standard deviation `std`.
    Normal { mean: f64, std: f64 },
    /// The normal `(mean, std)` conditioned on `[low, high]`.
    TruncatedNormal {
        mean: f64,
        std: f64,
        low: f64,
        high: f64,
    },
    /// `exp(N(mu, sigma^2))`: `mu` and `sigma` are those of `ln x` (the median is `exp(mu)`).
    LogNormal { mu: f64, sigma: f64 },
}

impl Distribution {
    /// The name used in study files (`dist = "..."`).
    pub fn kind_name(&self) -> &'static str {
        match self {
            Distribution::Fixed { .. } => "fixed",
            Distribution::Uniform { .. } => "uniform",
            Distribution::UniformPct { .. } => "uniform_pct",
            Distribution::Normal { .. } => "normal",
            Distribution::TruncatedNormal { .. } => "truncated_normal",
            Distribution::LogNormal { .. } => "log_normal",
        }
    }

    /// The value at probability `u` in (0, 1) (the inverse CDF); `nominal` is the quantity's
    /// nominal value (used by `uniform_pct`).
    pub fn quantile(&self, nominal: f64, u: f64) -> f64 {
        match *self {
            Distribution::Fixed { value } => value,
            Distribution::Uniform { low, high } => low + (high - low) * u,
            Distribution::UniformPct { pct } => {
                nominal + nominal.abs() * (pct / 100.0) * (2.0 * u - 1.0)
            }
            Distribution::Normal { mean, std } => mean + std * normal_quantile(u),
            Distribution::TruncatedNormal {
                mean,
                std,
                low,
                high,
            } => {
                let z = truncated_standard_quantile((low - mean) / std, (high - mean) / std, u);
                (mean + std * z).clamp(low, high)
            }
            Distribution::LogNormal { mu, sigma } => (mu + sigma * normal_quantile(u)).exp(),
        }
    }

    /// Checks the parameters: `Err(message, hint)`.
    pub fn check(&self) -> Result<(), (String, Option<String>)> {
        let finite = |name: &str, x: f64| {
            if x.is_finite() {
                Ok(())
            } else {
                Err((format!("{name} = {x} is not finite"), None))
            }
        };
        match *self {
            Distribution::Fixed { value } => finite("value", value),
            Distribution::Uniform { low, high } => {
                finite("low", low)?;
                finite("high", high)?;
                if low >= high {
                    return Err((
                        format!("uniform bounds need low < high, got low = {low}, high = {high}"),
                        None,
                    ));
                }
                Ok(())
            }
            Distribution::UniformPct { pct } => {
                if !(pct > 0.0 && pct < 100.0) {
                    return Err((
                        format!("pct = {pct} must lie in (0, 100)"),
                        Some("pct is the half-width in percent of the nominal value, e.g. pct = 20 for +-20 %".into()),
                    ));
                }
                Ok(())
            }
            Distribution::Normal { mean, std } => {
                finite("mean", mean)?;
                if !(std > 0.0 && std.is_finite()) {
                    return Err((format!("std = {std} must be positive"), None));
                }
                Ok(())
            }
            Distribution::TruncatedNormal {
                mean,
                std,
                low,
                high,
            } => {
                finite("mean", mean)?;
                finite("low", low)?;
                finite("high", high)?;
                if !(std > 0.0 && std.is_finite()) {
                    return Err((format!("std = {std} must be positive"), None));
                }
                if low >= high {
                    return Err((
                        format!(
                            "truncation bounds need low < high, got low = {low}, high = {high}"
                        ),
                        None,
                    ));
                }
                let (a, b) = ((low - mean) / std, (high - mean) / std);
                let mass = if a > 0.0 {
                    normal_cdf(-a) - normal_cdf(-b)
                } else {
                    normal_cdf(b) - normal_cdf(a)
                };
                if mass.is_nan() || mass <= 1e-300 {
                    return Err((
                        format!("[{low}, {high}] lies so far in the tail of N({mean}, {std}^2) that it has no probability"),
                        Some("move mean inside [low, high] or widen std".into()),
                    ));
                }
                Ok(())
            }
            Distribution::LogNormal { mu, sigma } => {
                finite("mu", mu)?;
                if !(sigma > 0.0 && sigma.is_finite()) {
                    return Err((format!("sigma = {sigma} must be positive"), None));
                }
                Ok(())
            }
        }
    }
}

/// `erfc(x)` to about 1e-15 relative over the whole real line.
pub fn erfc(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    if x < 1.5 {
        // 1 - erf loses at most a factor 1/erfc(1.5) = 30 of relative precision here.
        return 1.0 - erf_series(x);
    }
    if x > 27.3 {
        return 0.0;
    }
    // Continued fraction erfc(x) = exp(-x^2)/sqrt(pi) / (x + (1/2)/(x + 1/(x + (3/2)/(x + ...)))),
    // by the modified Lentz algorithm. Its guards against a zero denominator are left out because
    // they cannot fire here: with x >= 1.5 and every a > 0, `c = x + a/c` starts at x and stays
    // >= x, and `d` starts at 0 and stays > 0, so `x + a d >= x` as well.
    let mut f = x;
    let mut c = x;
    let mut d = 0.0;
    for n in 1..500 {
        let a = n as f64 / 2.0;
        d = 1.0 / (x + a * d);
        c = x + a / c;
        let delta = c * d;
        f *= delta;
        if (delta - 1.0).abs() < 1e-16 {
            break;
        }
    }
    (-x * x).exp() / (PI.sqrt() * f)
}

/// `erf(x)` for `0 <= x < ~3` from `erf(x) = 2/sqrt(pi) exp(-x^2) sum_n (2x^2)^n x / (2n+1)!!`
/// (all terms positive: no cancellation).
fn erf_series(x: f64) -> f64 {
    let x2 = x * x;
    let mut term = x;
    let mut sum = x;
    for n in 1..200 {
        term *= 2.0 * x2 / (2 * n + 1) as f64;
        sum += term;
        if term < 1e-17 * sum {
            break;
        }
    }
    2.0 / PI.sqrt() * (-x2).exp() * sum
}

/// The standard normal CDF `Phi(z)`, accurate in relative terms in the lower tail.
pub fn normal_cdf(z: f64) -> f64 {
    0.5 * erfc(-z * FRAC_1_SQRT_2)
}

/// The standard normal density.
pub fn normal_pdf(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * PI).sqrt()
}

/// Acklam's rational approximation of the inverse normal CDF (relative error < 1.15e-9), for
/// `0 < p <= 0.5`. The coefficients are Acklam's, as published.
#[allow(clippy::excessive_precision)]
fn acklam_lower(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e+01,
        2.209460984245205e+02,
        -2.759285104469687e+02,
        1.383577518672690e+02,
        -3.066479806614716e+01,
        2.506628277459239e+00,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e+01,
        1.615858368580409e+02,
        -1.556989798598866e+02,
        6.680131188771972e+01,
        -1.328068155288572e+01,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-03,
        -3.223964580411365e-01,
        -2.400758277161838e+00,
        -2.549732539343734e+00,
        4.374664141464968e+00,
        2.938163982698783e+00,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-03,
        3.224671290700398e-01,
        2.445134137142996e+00,
        3.754408661907416e+00,
    ];
    if p < 0.02425 {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// The inverse standard normal CDF `Phi^-1(p)` for `p` in (0, 1), to about 1e-15; `-inf`/`+inf`
/// at 0 and 1, NaN outside.
pub fn normal_quantile(p: f64) -> f64 {
    if !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    if p > 0.5 {
        // 1 - p is exact for p in [0.5, 1).
        return -normal_quantile(1.0 - p);
    }
    let mut x = acklam_lower(p);
    // One step of Halley's method on Phi(x) - p: cubic convergence takes Acklam's 1e-9 to the
    // accuracy of the CDF.
    let e = normal_cdf(x) - p;
    let u = e * (2.0 * PI).sqrt() * (0.5 * x * x).exp();
    if u.is_finite() {
        x -= u / (1.0 + 0.5 * x * u);
    }
    x
}

/// The quantile at `u` of the standard normal conditioned on `[a, b]`.
pub fn truncated_standard_quantile(a: f64, b: f64, u: f64) -> f64 {
    if a > 0.0 {
        // Both bounds in the upper tail: mirror into the lower tail, where Phi is accurate.
        return -truncated_standard_quantile(-b, -a, 1.0 - u);
    }
    let pa = normal_cdf(a);
    let pb = normal_cdf(b);
    normal_quantile(pa + u * (pb - pa)).clamp(a, b)
}

#[cfg(test)]
#[allow(clippy::excessive_precision)]
mod tests {
    use super::*;

    #[test]
    fn erfc_known_values() {
        // Reference values from mpmath at 30 digits.
        let cases = [
            (0.0, 1.0),
            (0.5, 0.4795001221869534623),
            (1.0, 0.1572992070502851307),
            (1.9999, 0.004679802092970608),
            (2.0, 0.004677734981047265838),
            (3.0, 2.209049699858544137e-5),
            (5.0, 1.537459794428034850e-12),
            (10.0, 2.088487583762544757e-45),
            (-1.0, 1.842700792949714869),
        ];
        for (x, want) in cases {
            let got = erfc(x);
            assert!(
                ((got - want) / want).abs() < 1e-14,
                "erfc({x}) = {got:e}, want {want:e}"
            );
        }
    }

    /// Acklam's approximation on its own, before the Halley step, within its published relative
    /// error of 1.15e-9 on both branches, from `p = 1e-300` to 0.5 and on both sides of the break
    /// at `p = 0.02425`. The reference is found by bisection on `normal_cdf` (checked against
    /// mpmath in `erfc_known_values`), not by `normal_quantile`, which starts from this function.
    /// The Halley step's accuracy, and the argument that its second-order term is negligible
    /// (docs/testing.md, "Surviving mutants"), rest on this bound.
    #[test]
    fn acklam_lower_is_within_its_published_error() {
        fn by_bisection(p: f64) -> f64 {
            let (mut lo, mut hi) = (-40.0f64, 0.0f64);
            loop {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    return if p - normal_cdf(lo) < normal_cdf(hi) - p {
                        lo
                    } else {
                        hi
                    };
                }
                if normal_cdf(mid) < p {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
        }
        let mut ps: Vec<f64> = (1..=300).map(|k| 10f64.powf(-(k as f64))).collect();
        ps.extend((1..=50).map(|k| 0.5 - 0.49 * k as f64 / 50.0));
        ps.extend([0.499, 0.4999, 0.49999]);
        ps.extend((-20..=20).map(|k| 0.02425 * (1.0 + k as f64 * 1e-3)));
        let (mut worst, mut at) = (0.0f64, 0.0);
        for &p in &ps {
            let want = by_bisection(p);
            let rel = ((acklam_lower(p) - want) / want).abs();
            if rel > worst {
                (worst, at) = (rel, p);
            }
        }
        println!("worst relative error {worst:e} at p = {at:e}");
        assert!(
            worst < 1.15e-9,
            "worst relative error {worst:e} at p = {at:e}"
        );
        // The grid reaches the error's peak (1.13e-9, at the break): a grid that missed it would
        // test a looser approximation than the one Acklam published.
        assert!(worst > 1e-9, "{worst:e}");
    }

    #[test]
    fn quantile_inverts_cdf() {
        for &p in &[
            1e-17,
            1e-10,
            1e-4,
            0.0242,
            0.0243,
            0.2,
            0.5,
            0.7,
            0.975,
            1.0 - 1e-9,
        ] {
            let x = normal_quantile(p);
            let back = if p > 0.5 {
                1.0 - normal_cdf(-x)
            } else {
                normal_cdf(x)
            };
            assert!(
                ((back - p) / p.min(1.0 - p)).abs() < 1e-13,
                "p {p}: x {x}, back {back}"
            );
        }
    }
}
