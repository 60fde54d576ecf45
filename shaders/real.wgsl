// Scalar helpers: the twin of src/real.rs (`sig`, `sig_sqrt`) and the functions of Rust's f32 that
// the numerics call, written here from basic operations (Cephes' single-precision reductions and
// polynomials, a few ulp from Rust's libm) instead of WGSL's builtins:
// - the drivers' builtins differ from libm and from one another, by far more than an ulp (llvmpipe
//   measured: exp 1.8e-6, log 5e-6, atan2 2e-5, tanh 2e-3 relative), and a GPU's native sin may
//   reduce its argument coarsely, so that with builtins the GPU path would follow each driver;
// - WGSL leaves log(x <= 0) and pow(x < 0, y) undefined and a WGSL const-expression may not be NaN
//   or infinite, while Rust returns NaN / -inf there and the simulator classifies runs by these
//   values (non-finite inputs mean "diverged"), so the helpers produce them explicitly.
// What remains driver-dependent is sqrt, division and the fusion of multiply-adds.

// A NaN and +infinity made at run time (a load of a `var` is no const-expression).
fn f32_nan() -> f32 {
    var bits = 0x7fc00000u;
    return bitcast<f32>(bits);
}

fn f32_inf() -> f32 {
    var bits = 0x7f800000u;
    return bitcast<f32>(bits);
}

// `x.is_finite()`, from the exponent bits (immune to any fast-math folding of comparisons).
fn is_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

fn is_nan(x: f32) -> bool {
    let b = bitcast<u32>(x);
    return (b & 0x7f800000u) == 0x7f800000u && (b & 0x007fffffu) != 0u;
}

// `x.sin()` and `x.cos()`: the Cephes sinf/cosf reduction by pi/4 in three parts (exact products
// for |x| < 8192) and their polynomials, from basic operations only, so that every driver gives
// the CPU's values to about an ulp (a GPU's native sin may reduce |x| coarsely: its error then
// grows with |x|).
fn sincos_reduce(a: f32) -> vec2<f32> {
    var j = u32(a * 1.27323954473516);
    var y = f32(j);
    if ((j & 1u) == 1u) {
        j = j + 1u;
        y = y + 1.0;
    }
    let r = ((a - y * 0.78515625) - y * 2.4187564849853515625e-4) - y * 3.77489497744594108e-8;
    return vec2<f32>(r, f32(j & 7u));
}

fn sin_poly(r: f32) -> f32 {
    let z = r * r;
    return ((-1.9515295891e-4 * z + 8.3321608736e-3) * z - 1.6666654611e-1) * z * r + r;
}

fn cos_poly(r: f32) -> f32 {
    let z = r * r;
    return (((2.443315711809948e-5 * z - 1.388731625493765e-3) * z + 4.166664568298827e-2) * z * z - 0.5 * z) + 1.0;
}

fn sin_(x: f32) -> f32 {
    if (!is_finite(x)) {
        return f32_nan();
    }
    let red = sincos_reduce(abs(x));
    var j = u32(red.y);
    var neg = x < 0.0;
    if (j > 3u) {
        neg = !neg;
        j = j - 4u;
    }
    var v: f32;
    if (j == 1u || j == 2u) {
        v = cos_poly(red.x);
    } else {
        v = sin_poly(red.x);
    }
    return select(v, -v, neg);
}

fn cos_(x: f32) -> f32 {
    if (!is_finite(x)) {
        return f32_nan();
    }
    let red = sincos_reduce(abs(x));
    var j = u32(red.y);
    var neg = false;
    if (j > 3u) {
        neg = !neg;
        j = j - 4u;
    }
    if (j > 1u) {
        neg = !neg;
    }
    var v: f32;
    if (j == 1u || j == 2u) {
        v = sin_poly(red.x);
    } else {
        v = cos_poly(red.x);
    }
    return select(v, -v, neg);
}

// `x.tan()` as sin/cos (within 2 ulp where cos is not tiny).
fn tan_(x: f32) -> f32 {
    return sin_(x) / cos_(x);
}

// `x.exp()`: Cody-Waite reduction x = k ln2 + r, |r| <= ln2/2, and the Cephes expf polynomial,
// from basic operations only (the drivers' exp differ by up to 2e-6 relative: llvmpipe measured).
fn exp_(x: f32) -> f32 {
    if (is_nan(x)) {
        return x;
    }
    if (x > 88.72284) {
        return f32_inf();
    }
    if (x < -103.972084) {
        return 0.0;
    }
    let k = round(x * 1.44269504088896341);
    let r = (x - k * 0.693359375) - k * -2.12194440e-4;
    let z = r * r;
    let p = ((((((1.9875691500e-4 * r + 1.3981999507e-3) * r + 8.3334519073e-3) * r + 4.1665795894e-2) * r + 1.6666665459e-1) * r + 5.0000001201e-1) * z + r) + 1.0;
    let e = i32(k);
    let h = e / 2;
    return ldexp(ldexp(p, e - h), h);
}

// `x.ln()`: NaN below 0, -inf at 0, +inf at +inf; else the Cephes logf reduction to
// m in [sqrt(1/2), sqrt(2)) and its polynomial, from basic operations only (llvmpipe's log is off
// by 8e-7 absolute near 1, where ln is small).
fn ln_(x: f32) -> f32 {
    if (is_nan(x) || x < 0.0) {
        return f32_nan();
    }
    if (x == 0.0) {
        return -f32_inf();
    }
    if (!is_finite(x)) {
        return x;
    }
    let fe = frexp(x);
    var m = fe.fract;
    var e = f32(fe.exp);
    if (m < 0.707106781186547524) {
        e = e - 1.0;
        m = m + m - 1.0;
    } else {
        m = m - 1.0;
    }
    let z = m * m;
    var y = ((((((((7.0376836292e-2 * m - 1.1514610310e-1) * m + 1.1676998740e-1) * m - 1.2420140846e-1) * m + 1.4249322787e-1) * m - 1.6668057665e-1) * m + 2.0000714765e-1) * m - 2.4999993993e-1) * m + 3.3333331174e-1) * m * z;
    y = y + -2.12194440e-4 * e;
    y = y + -0.5 * z;
    return (m + y) + 0.693359375 * e;
}

// atan(x) by the Cephes atanf reduction (|x| to [0, tan(pi/8)]) and polynomial.
fn atan_(x: f32) -> f32 {
    let a = abs(x);
    var y0 = 0.0;
    var t = a;
    if (a > 2.414213562373095) {
        y0 = FRAC_PI_2;
        t = -1.0 / a;
    } else if (a > 0.4142135623730950) {
        y0 = 0.5 * FRAC_PI_2;
        t = (a - 1.0) / (a + 1.0);
    }
    let z = t * t;
    let r = y0 + ((((8.05374449538e-2 * z - 1.38776856032e-1) * z + 1.99777106478e-1) * z - 3.33329491539e-1) * z * t + t);
    if (x < 0.0) {
        return -r;
    }
    return r;
}

// `y.atan2(x)`, with the signed zeros and the quadrants of Rust's (libm's) atan2; from basic
// operations only (llvmpipe's atan2 is off by up to 3e-6 rad).
fn atan2_(y: f32, x: f32) -> f32 {
    if (is_nan(x) || is_nan(y)) {
        return f32_nan();
    }
    let y_neg = (bitcast<u32>(y) >> 31u) == 1u;
    let x_neg = (bitcast<u32>(x) >> 31u) == 1u;
    if (y == 0.0) {
        if (x_neg) {
            return select(PI, -PI, y_neg);
        }
        return y;
    }
    if (x == 0.0) {
        return select(FRAC_PI_2, -FRAC_PI_2, y_neg);
    }
    let q = atan_(y / x);
    if (!x_neg) {
        return q;
    }
    return select(q + PI, q - PI, y_neg);
}

// `x.ln_1p()`: by the series of 2 atanh(x / (2 + x)) for |x| < 1/4 (where log(1 + x) would lose
// the low bits of x), by log(1 + x) elsewhere (1 + x is then exact or nearly so).
fn ln_1p(x: f32) -> f32 {
    if (abs(x) < 0.25) {
        let w = x / (2.0 + x);
        let w2 = w * w;
        let p = 1.0 + w2 * (1.0 / 3.0 + w2 * (1.0 / 5.0 + w2 * (1.0 / 7.0 + w2 * (1.0 / 9.0 + w2 * (1.0 / 11.0)))));
        return 2.0 * w * p;
    }
    return ln_(1.0 + x);
}

// `x.powf(p)` for the exponents the numerics use: square roots for p = 1/2 and 3/4 (Rust's powf is
// within an ulp there; the GPU's pow = exp2(p log2 x) is not), exp(p ln x) otherwise.
fn powf_(x: f32, p: f32) -> f32 {
    if (is_nan(x) || x < 0.0) {
        return f32_nan();
    }
    if (x == 0.0) {
        if (p > 0.0) {
            return 0.0;
        }
        return f32_inf();
    }
    if (p == 0.5) {
        return sqrt(x);
    }
    if (p == 0.75) {
        let r = sqrt(x);
        return r * sqrt(r);
    }
    return exp_(p * ln_(x));
}

// `x.tanh()`: odd series for |x| < 1/4 (the driver's (e^2x - 1)/(e^2x + 1) cancels there),
// 1 - 2/(e^2|x| + 1) elsewhere.
fn tanh_(x: f32) -> f32 {
    let a = abs(x);
    var r: f32;
    if (a < 0.25) {
        let y = a * a;
        r = a * (1.0 + y * (-1.0 / 3.0 + y * (2.0 / 15.0 + y * (-17.0 / 315.0 + y * (62.0 / 2835.0 + y * (-1382.0 / 155925.0))))));
    } else {
        let e = exp_(2.0 * min(a, 20.0));
        r = 1.0 - 2.0 / (e + 1.0);
    }
    if (is_nan(x)) {
        return x;
    }
    if (x < 0.0) {
        return -r;
    }
    return r;
}

// `sig(x)^p = sign(x) |x|^p` (src/real.rs `sig`).
fn sig(x: f32, p: f32) -> f32 {
    if (x == 0.0) {
        return 0.0;
    }
    return sign(x) * powf_(abs(x), p);
}

// `sign(x) sqrt(|x|)` (src/real.rs `sig_sqrt`).
fn sig_sqrt(x: f32) -> f32 {
    if (x == 0.0) {
        return 0.0;
    }
    return sign(x) * sqrt(abs(x));
}
