//! Exact binomial intervals and sample-size statements.
//!
//! Everything here is self-contained numerics: the log-gamma function (Lanczos, g = 7, 9 terms),
//! the regularized incomplete beta function `I_x(a, b)` (continued fraction evaluated with the
//! modified Lentz method) and its inverse in `x` (bisection down to adjacent doubles).

/// `ln Γ(x)` for `x > 0` (Lanczos approximation, g = 7, 9 coefficients; relative error ~1e-15).
/// Uses the reflection formula below 0.5. Returns `+inf` at the poles `x = 0, -1, -2, ...`.
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    #[allow(clippy::excessive_precision)]
    const C: [f64; 9] = [
        0.999_999_999_999_809_93,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_13,
        -176.615_029_162_140_59,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_571_6e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let s = (std::f64::consts::PI * x).sin();
        if s == 0.0 {
            return f64::INFINITY;
        }
        return (std::f64::consts::PI / s.abs()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    let t = x + G + 0.5;
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Stirling-series remainder `ln Γ(x) - ((x - 1/2) ln x - x + ln(2π)/2)` for `x >= 10`
/// (terms through `x^-13`; the first omitted term is below 3e-17 at `x = 10`).
fn stirling_correction(x: f64) -> f64 {
    // B_2k / (2k (2k - 1)), k = 1..7.
    const C: [f64; 7] = [
        1.0 / 12.0,
        -1.0 / 360.0,
        1.0 / 1260.0,
        -1.0 / 1680.0,
        1.0 / 1188.0,
        -691.0 / 360_360.0,
        1.0 / 156.0,
    ];
    let r = 1.0 / (x * x);
    let mut sum = 0.0;
    for c in C.iter().rev() {
        sum = sum * r + c;
    }
    sum / x
}

/// `ln B(a, b) = ln Γ(a) + ln Γ(b) - ln Γ(a + b)` for `a, b > 0`, evaluated without the
/// cancellation of large log-gammas (the arrangement of R's `lbeta`): with `p = min`, `q = max`,
/// Stirling's series is expanded analytically when `q >= 10`.
pub fn ln_beta(a: f64, b: f64) -> f64 {
    let (p, q) = if a < b { (a, b) } else { (b, a) };
    if p >= 10.0 {
        let corr = stirling_correction(p) + stirling_correction(q) - stirling_correction(p + q);
        let half_ln_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
        -0.5 * q.ln()
            + half_ln_2pi
            + corr
            + (p - 0.5) * (p / (p + q)).ln()
            + q * (-p / (p + q)).ln_1p()
    } else if q >= 10.0 {
        let corr = stirling_correction(q) - stirling_correction(p + q);
        ln_gamma(p) + corr + p - p * (p + q).ln() + (q - 0.5) * (-p / (p + q)).ln_1p()
    } else {
        ln_gamma(p) + ln_gamma(q) - ln_gamma(p + q)
    }
}

/// Continued fraction for the incomplete beta function (modified Lentz), converging fast for
/// `x < (a + 1) / (a + b + 2)`.
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    const EPS: f64 = 1e-16;
    // Convergence takes O(sqrt(max(a, b))) terms.
    let max_iter = 1000 + 10 * (a.max(b).sqrt() as usize);
    let qab = a + b;
    let qap = a + 1.0;
    let qam = a - 1.0;
    let clamp = |v: f64| if v.abs() < TINY { TINY } else { v };
    let mut c = 1.0;
    let mut d = 1.0 / clamp(1.0 - qab * x / qap);
    let mut h = d;
    for m in 1..=max_iter {
        let m = m as f64;
        let m2 = 2.0 * m;
        // Even step.
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 / clamp(1.0 + aa * d);
        c = clamp(1.0 + aa / c);
        h *= d * c;
        // Odd step.
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 / clamp(1.0 + aa * d);
        c = clamp(1.0 + aa / c);
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < EPS {
            break;
        }
    }
    h
}

/// The regularized incomplete beta function `I_x(a, b)` for `a, b > 0`, `x` clamped to `[0, 1]`.
///
/// # Panics
/// When `a <= 0` or `b <= 0` (or either is NaN).
pub fn reg_inc_beta(a: f64, b: f64, x: f64) -> f64 {
    assert!(
        a > 0.0 && b > 0.0,
        "reg_inc_beta needs a, b > 0 (got a = {a}, b = {b})"
    );
    if x.is_nan() {
        return f64::NAN;
    }
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = a * x.ln() + b * (-x).ln_1p() - ln_beta(a, b);
    let front = ln_front.exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_cf(a, b, x) / a
    } else {
        1.0 - front * beta_cf(b, a, 1.0 - x) / b
    }
}

/// The `x` in `[0, 1]` with `I_x(a, b) = p` (bisection on the monotone `I_x`, run until the
/// bracket is two adjacent doubles, so to full precision of the forward function).
///
/// # Panics
/// When `a <= 0` or `b <= 0`.
pub fn inv_reg_inc_beta(a: f64, b: f64, p: f64) -> f64 {
    assert!(
        a > 0.0 && b > 0.0,
        "inv_reg_inc_beta needs a, b > 0 (got a = {a}, b = {b})"
    );
    if p.is_nan() {
        return f64::NAN;
    }
    if p <= 0.0 {
        return 0.0;
    }
    if p >= 1.0 {
        return 1.0;
    }
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    // 1100 halvings reach the smallest subnormal; in practice ~60 to ~120 are used.
    for _ in 0..1100 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if reg_inc_beta(a, b, mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Exact (Clopper-Pearson) two-sided interval for a binomial proportion with `k` successes in
/// `n` trials at `confidence` (e.g. 0.95): the lower bound is the `alpha/2` quantile of
/// `Beta(k, n - k + 1)`, the upper the `1 - alpha/2` quantile of `Beta(k + 1, n - k)`, with
/// `alpha = 1 - confidence`. Conventions: `k = 0` gives lower 0, `k = n` gives upper 1, `n = 0`
/// gives `(0, 1)`.
///
/// # Panics
/// When `k > n` or `confidence` is not in `(0, 1)`.
pub fn clopper_pearson(k: u64, n: u64, confidence: f64) -> (f64, f64) {
    assert!(k <= n, "clopper_pearson: k = {k} > n = {n}");
    assert!(
        confidence > 0.0 && confidence < 1.0,
        "clopper_pearson: confidence {confidence} not in (0, 1)"
    );
    if n == 0 {
        return (0.0, 1.0);
    }
    let alpha = 1.0 - confidence;
    let (kf, nf) = (k as f64, n as f64);
    let lo = if k == 0 {
        0.0
    } else {
        inv_reg_inc_beta(kf, nf - kf + 1.0, alpha / 2.0)
    };
    let hi = if k == n {
        1.0
    } else {
        inv_reg_inc_beta(kf + 1.0, nf - kf, 1.0 - alpha / 2.0)
    };
    (lo, hi)
}

/// Samples needed to estimate a probability to within `+-eps` with probability `confidence`,
/// from the two-sided Chernoff-Hoeffding bound: `n >= ln(2 / (1 - confidence)) / (2 eps^2)`
/// (rounded up).
///
/// # Panics
/// When `eps` is not positive or `confidence` is not in `(0, 1)`.
pub fn samples_to_estimate(eps: f64, confidence: f64) -> u64 {
    assert!(eps > 0.0, "samples_to_estimate: eps {eps} must be > 0");
    assert!(
        confidence > 0.0 && confidence < 1.0,
        "samples_to_estimate: confidence {confidence} not in (0, 1)"
    );
    ((2.0 / (1.0 - confidence)).ln() / (2.0 * eps * eps)).ceil() as u64
}

/// Failure-free samples needed to demonstrate `p <= p_max` at `confidence` (the zero-failure
/// binomial bound): the smallest `n` with `(1 - p_max)^n <= 1 - confidence`. `p_max >= 1` gives 1.
///
/// # Panics
/// When `p_max` is not positive or `confidence` is not in `(0, 1)`.
pub fn samples_to_demonstrate(p_max: f64, confidence: f64) -> u64 {
    assert!(
        p_max > 0.0,
        "samples_to_demonstrate: p_max {p_max} must be > 0"
    );
    assert!(
        confidence > 0.0 && confidence < 1.0,
        "samples_to_demonstrate: confidence {confidence} not in (0, 1)"
    );
    if p_max >= 1.0 {
        return 1;
    }
    let ln_q = (-p_max).ln_1p();
    let target = (1.0 - confidence).ln();
    let ok = |n: u64| n as f64 * ln_q <= target;
    let mut n = (target / ln_q).ceil().max(1.0) as u64;
    // Guard the rounding of the closed form.
    while !ok(n) {
        n += 1;
    }
    while n > 1 && ok(n - 1) {
        n -= 1;
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn ln_gamma_factorials_and_half() {
        let mut fact = 1.0_f64;
        for n in 1..=25u32 {
            // Γ(n) = (n-1)!
            let want = fact.ln();
            let got = ln_gamma(n as f64);
            assert!(
                close(got, want, 1e-13 * want.abs().max(1.0)),
                "n = {n}: {got} vs {want}"
            );
            fact *= n as f64;
        }
        let half = ln_gamma(0.5);
        assert!(
            close(half, std::f64::consts::PI.sqrt().ln(), 1e-14),
            "{half}"
        );
        // Γ(1.5) = sqrt(pi)/2; Γ(0.25) via reflection with Γ(0.75): Γ(.25)Γ(.75) = pi*sqrt(2)
        assert!(close(
            ln_gamma(1.5),
            (std::f64::consts::PI.sqrt() / 2.0).ln(),
            1e-14
        ));
        let refl = ln_gamma(0.25) + ln_gamma(0.75);
        assert!(close(
            refl,
            (std::f64::consts::PI * 2f64.sqrt()).ln(),
            1e-13
        ));
    }

    #[test]
    fn ln_beta_against_factorials() {
        // B(a, b) = (a-1)! (b-1)! / (a+b-1)! for integers; compare with exact log-factorial sums.
        let ln_fact = |n: u32| (1..=n).map(|k| (k as f64).ln()).sum::<f64>();
        for &(a, b) in &[
            (1u32, 1u32),
            (3, 4),
            (9, 12),
            (10, 10),
            (15, 40),
            (2, 300),
            (150, 170),
        ] {
            let want = ln_fact(a - 1) + ln_fact(b - 1) - ln_fact(a + b - 1);
            let got = ln_beta(a as f64, b as f64);
            assert!(
                close(got, want, 1e-12 * want.abs().max(1.0)),
                "B({a},{b}): {got} vs {want}"
            );
        }
        // B(a, 1) = 1/a exactly in closed form, for any a; B(0.5, 0.5) = pi.
        for &a in &[0.5, 3.0, 12.5, 101.0, 1e6] {
            assert!(
                close(ln_beta(a, 1.0), -a.ln(), 1e-14 * a.ln().abs().max(1.0)),
                "a = {a}"
            );
        }
        assert!(close(ln_beta(0.5, 0.5), std::f64::consts::PI.ln(), 1e-15));
        // Large equal arguments: ln B(n, n) ~ ln(2 sqrt(pi)) + (1/2 - 2n) ln 2 - ln(n)/2 ... checked by
        // the recurrence B(a, b + 1) = B(a, b) b / (a + b).
        for &(a, b) in &[(1e5, 3e5), (20.0, 5e6), (3.0, 1e7)] {
            let lhs = ln_beta(a, b + 1.0);
            let rhs = ln_beta(a, b) + (b / (a + b)).ln();
            assert!(close(lhs, rhs, 1e-10), "({a}, {b}): {lhs} vs {rhs}");
        }
    }

    #[test]
    fn incomplete_beta_closed_forms() {
        for &x in &[1e-9, 0.001, 0.1, 0.3, 0.5, 0.77, 0.99, 0.999_999] {
            for &b in &[1.0, 2.0, 3.5, 10.0, 101.0] {
                let want = 1.0 - (1.0_f64 - x).powf(b);
                let got = reg_inc_beta(1.0, b, x);
                assert!(close(got, want, 1e-13), "I_{x}(1,{b}) = {got} vs {want}");
            }
            for &a in &[1.0, 2.0, 3.5, 10.0, 101.0] {
                let want = x.powf(a);
                let got = reg_inc_beta(a, 1.0, x);
                assert!(
                    close(got, want, 1e-13 * want.max(1e-300) + 1e-300),
                    "I_{x}({a},1) = {got} vs {want}"
                );
            }
        }
        // Symmetry I_x(a,b) = 1 - I_{1-x}(b,a) and I_0.5(a,a) = 0.5.
        for &(a, b, x) in &[(2.5, 7.0, 0.2), (30.0, 4.0, 0.9), (100.0, 900.0, 0.1)] {
            assert!(close(
                reg_inc_beta(a, b, x),
                1.0 - reg_inc_beta(b, a, 1.0 - x),
                1e-13
            ));
        }
        for &a in &[0.5, 1.0, 7.0, 50.0, 1000.0] {
            assert!(close(reg_inc_beta(a, a, 0.5), 0.5, 1e-12), "a = {a}");
        }
        // Binomial tail: I_p(k, n-k+1) = P(X >= k), X ~ Bin(n, p). n = 5, p = 0.3, k = 2:
        // 1 - 0.7^5 - 5*0.3*0.7^4 = 0.47178
        assert!(close(reg_inc_beta(2.0, 4.0, 0.3), 0.47178, 1e-14));
        assert_eq!(reg_inc_beta(3.0, 4.0, 0.0), 0.0);
        assert_eq!(reg_inc_beta(3.0, 4.0, 1.0), 1.0);
    }

    /// `I_x(a, b)` for a small `a` and a large `b`, just above the mean `a / (a + b)`, on the
    /// direct continued fraction's side of the switch at `x = (a + 1) / (a + b + 2)`, against
    /// mpmath (`betainc(a, b, 0, x, regularized=True)` at 40 digits, rounded to f64). There the
    /// mirrored fraction `1 - I_{1-x}(b, a)` does not converge within its iteration budget (off by
    /// up to 1e-6 at these points), so the place of the switch is checked. The closed forms above
    /// have `a, b >= 1`, where both fractions converge near the mean: they passed with the switch
    /// moved to `a / (a + b + 2)`.
    #[test]
    fn incomplete_beta_small_a_just_above_the_mean() {
        for (a, b, x, want) in [
            (1e-3, 100.0, 2e-5, 0.9943707093081077),
            (1e-3, 1e3, 2e-6, 0.9943751698362214),
            (1e-3, 1e4, 2e-7, 0.994375615154057),
            (1e-2, 1e4, 2e-6, 0.9669316716021293),
        ] {
            let got = reg_inc_beta(a, b, x);
            assert!(
                close(got, want, 1e-13),
                "I_{x}({a}, {b}) = {got}, want {want}"
            );
        }
    }

    #[test]
    fn inverse_incomplete_beta_round_trips() {
        for &(a, b) in &[
            (1.0, 1.0),
            (1.0, 100.0),
            (2.0, 99.0),
            (5.0, 6.0),
            (300.0, 20.0),
        ] {
            for &p in &[1e-6, 0.025, 0.5, 0.975, 0.999] {
                let x = inv_reg_inc_beta(a, b, p);
                assert!(
                    close(reg_inc_beta(a, b, x), p, 1e-12),
                    "a={a} b={b} p={p} x={x}"
                );
            }
        }
        // I_x(1,b) = p  <=>  x = 1 - (1-p)^(1/b)
        let x = inv_reg_inc_beta(1.0, 10.0, 0.975);
        assert!(close(x, 1.0 - 0.025_f64.powf(0.1), 1e-14));
    }

    #[test]
    fn clopper_pearson_known_values() {
        let (lo, hi) = clopper_pearson(0, 10, 0.95);
        assert_eq!(lo, 0.0);
        assert!(close(hi, 1.0 - 0.025_f64.powf(0.1), 1e-12), "{hi}");
        assert!(close(hi, 0.308_497_1, 1e-7));
        // k = n mirrors k = 0.
        let (lo, hi) = clopper_pearson(10, 10, 0.95);
        assert!(close(lo, 0.025_f64.powf(0.1), 1e-12));
        assert_eq!(hi, 1.0);
        // Reference values: mpmath (40 digits), bisection on betainc.
        let (lo, hi) = clopper_pearson(5, 10, 0.95);
        assert!(
            close(lo, 0.187_086, 5e-7) && close(hi, 0.812_914, 5e-7),
            "({lo}, {hi})"
        );
        assert!(close(lo, 0.18708602844739852, 1e-12) && close(hi, 0.8129139715526015, 1e-12));
        let (lo, hi) = clopper_pearson(1, 100, 0.95);
        // k = 1: I_x(1, n) = alpha/2 has the closed form x = 1 - (1 - alpha/2)^(1/n).
        assert!(close(lo, 1.0 - 0.975_f64.powf(0.01), 1e-12), "{lo}");
        assert!(
            close(lo, 0.000_253, 5e-7) && close(hi, 0.054_459, 5e-7),
            "({lo}, {hi})"
        );
        assert!(close(lo, 0.00025314603297742064, 1e-15) && close(hi, 0.05445938539208066, 1e-12));
        let (lo, hi) = clopper_pearson(2, 7, 0.95);
        assert!(close(lo, 0.036692566176085545, 1e-12) && close(hi, 0.7095791362626573, 1e-12));
        let (lo, hi) = clopper_pearson(1, 7, 0.95);
        assert!(close(lo, 0.0036102968619005833, 1e-14) && close(hi, 0.5787231970431952, 1e-12));
        assert_eq!(clopper_pearson(0, 0, 0.95), (0.0, 1.0));
        // 99%: k = 0, n = 50: upper = 1 - 0.005^(1/50)
        let (_, hi) = clopper_pearson(0, 50, 0.99);
        assert!(close(hi, 1.0 - 0.005_f64.powf(1.0 / 50.0), 1e-12));
    }

    #[test]
    fn clopper_pearson_large_n() {
        let (lo, hi) = clopper_pearson(5_000, 1_000_000, 0.95);
        // The defining equations: P(X >= k | lo) = I_lo(k, n-k+1) = 0.025 and
        // P(X <= k | hi) = 1 - I_hi(k+1, n-k) = 0.025.
        assert!(close(reg_inc_beta(5_000.0, 995_001.0, lo), 0.025, 1e-12));
        assert!(close(reg_inc_beta(5_001.0, 995_000.0, hi), 0.975, 1e-12));
        // mpmath (30 digits) bisection on the binomial CDF summed term by term.
        assert!(close(lo, 0.004862691820452956, 1e-14), "{lo}");
        assert!(close(hi, 0.005140187265579256, 1e-14), "{hi}");
        // Normal approximation: 0.005 +- 1.96 sqrt(0.005 * 0.995 / 1e6) = 0.005 +- 1.383e-4
        assert!(lo < 0.005 && hi > 0.005);
        assert!(
            close(lo, 0.005 - 1.383e-4, 3e-6) && close(hi, 0.005 + 1.383e-4, 3e-6),
            "({lo}, {hi})"
        );
    }

    #[test]
    fn sample_sizes() {
        // ln(40) / (2 * 1e-4) = 18444.397
        assert_eq!(samples_to_estimate(0.01, 0.95), 18_445);
        // ln(200) / (2 * 1e-4) = 26491.59
        assert_eq!(samples_to_estimate(0.01, 0.99), 26_492);
        assert_eq!(samples_to_demonstrate(0.01, 0.95), 299);
        assert!(0.99_f64.powi(299) <= 0.05 && 0.99_f64.powi(298) > 0.05);
        // ln(0.01)/ln(0.99) = 458.2
        assert_eq!(samples_to_demonstrate(0.01, 0.99), 459);
        // (1 - 0.5)^n <= 0.05 -> n = 5 (0.03125), n = 4 gives 0.0625
        assert_eq!(samples_to_demonstrate(0.5, 0.95), 5);
        assert_eq!(samples_to_demonstrate(1.0, 0.95), 1);
    }

    /// The smallest `n` by a search from 1 (the definition, in the comparison's own float form)
    /// at confidences put exactly where `n` runs just suffice, `c = 1 - (1 - p)^n`. There the
    /// closed form `ceil(ln(1 - c) / ln(1 - p))` often rounds one too high, and the function
    /// must step it down.
    #[test]
    fn samples_to_demonstrate_is_the_smallest_sufficient_count() {
        let mut overshoots = 0;
        for k in [40u32, 137, 1000, 2515, 2740, 3168] {
            let p = 1.0 / f64::from(k);
            let ln_q = (-p).ln_1p();
            for n in (1..=3000u32).step_by(7) {
                let c = 1.0 - (f64::from(n) * ln_q).exp();
                if !(c > 0.0 && c < 1.0) {
                    continue;
                }
                let target = (1.0 - c).ln();
                let want = (1u64..).find(|&m| m as f64 * ln_q <= target).unwrap();
                assert_eq!(samples_to_demonstrate(p, c), want, "p = 1/{k}, c = {c}");
                overshoots += usize::from((target / ln_q).ceil() as u64 > want);
            }
        }
        // The cases include ones where the closed form alone would be wrong.
        assert!(overshoots > 0);
    }
}
