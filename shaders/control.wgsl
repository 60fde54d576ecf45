// The controller family: the twin of src/control (barrier.rs, channel.rs, mod.rs). Each function
// transcribes the Rust function of the same name, in the same order of operations, with the same
// closed-form ratios (from z/b) and the same series thresholds.

struct BarrierEval {
    v: f32,
    vz: f32,
    vb: f32,
    v_over_vz: f32,
    v34_over_vz: f32,
    vb_over_vz: f32,
    breached: bool,
}

// `sinc2_tanc`: sin(2a)/(2a) and tan(a)/a from sin(a), cos(a), by their series near 0.
fn sinc2_tanc(a: f32, sa: f32, ca: f32) -> vec2<f32> {
    let a2 = a * a;
    if (a2 < 2.5e-5) {
        let x2 = 4.0 * a2;
        return vec2<f32>(1.0 - x2 / 6.0 + x2 * x2 / 120.0, 1.0 + a2 / 3.0 + (2.0 / 15.0) * a2 * a2);
    }
    return vec2<f32>(sa * ca / a, sa / (ca * a));
}

// `pow34`: x^(3/4) as sqrt(x) sqrt(sqrt(x)).
fn pow34(x: f32) -> f32 {
    let r = sqrt(x);
    return r * sqrt(r);
}

// `neg_log1m_over`: -ln(1 - s)/s, by its series near 0.
fn neg_log1m_over(s: f32) -> f32 {
    if (s < 1e-3) {
        return 1.0 + s / 2.0 + s * s / 3.0 + s * s * s / 4.0;
    }
    return -ln_1p(-s) / s;
}

// `Barrier::eval` at error `z` and bound `b > 0`.
fn barrier_eval(barrier: u32, z: f32, b: f32) -> BarrierEval {
    var o: BarrierEval;
    if (barrier == BARRIER_TAN) {
        let ratio = z / b;
        let a = FRAC_PI_2 * ratio * ratio;
        o.breached = !(abs(ratio) < 1.0);
        let sa = sin_(a);
        let ca = cos_(a);
        let ta = sa / ca;
        let sec2 = 1.0 / (ca * ca);
        let st = sinc2_tanc(a, sa, ca);
        let s2 = st.x;
        o.v = b * b / PI * ta;
        o.vz = z * sec2;
        o.vb = 2.0 * b / PI * ta - z * ratio * sec2;
        o.v_over_vz = z / 2.0 * s2;
        o.v34_over_vz = TWO_M34 * sig_sqrt(z) * pow34(st.y) * ca * ca;
        o.vb_over_vz = ratio * (s2 - 1.0);
    } else if (barrier == BARRIER_LOG) {
        let ratio = z / b;
        let s = ratio * ratio;
        o.breached = !(s < 1.0);
        let one_m_s = 1.0 - s;
        let l = neg_log1m_over(s);
        o.v = s * l / 2.0;
        o.vz = z / (b * b * one_m_s);
        o.vb = -s / (b * one_m_s);
        o.v_over_vz = z / 2.0 * one_m_s * l;
        o.v34_over_vz = TWO_M34 * sig_sqrt(z) * sqrt(b) * one_m_s * pow34(l);
        o.vb_over_vz = -ratio;
    } else {
        o.v = z * z / 2.0;
        o.vz = z;
        o.vb = 0.0;
        o.v_over_vz = z / 2.0;
        o.v34_over_vz = TWO_M34 * sig_sqrt(z);
        o.vb_over_vz = 0.0;
        o.breached = false;
    }
    return o;
}

// `Rbf::axis_sum`: sum_i exp(k (x - a_i)^2) over equally spaced levels, by the recurrence from
// the end nearer to x.
fn rbf_axis_sum(rbf: RbfGpu, n: u32, h: f32, g2: f32, k: f32, x: f32) -> f32 {
    let lo = rbf.levels[0];
    let hi = rbf.levels[n - 1u];
    var start = lo;
    var hs = h;
    if (x > (lo + hi) / 2.0) {
        start = hi;
        hs = -h;
    }
    let d = x - start;
    var t = exp_(k * d * d);
    var r = exp_(k * hs * (hs - 2.0 * d));
    var sum = t;
    for (var i = 1u; i < n; i = i + 1u) {
        t = t * r;
        r = r * g2;
        sum = sum + t;
    }
    return sum;
}

// `Rbf::phi_norm2`: |phi(c, cd)|^2 by the separable sum; the recurrence when the levels are equally
// spaced (`Rbf::spacing`), the direct sum otherwise.
fn phi_norm2(rbf: RbfGpu, c: f32, cd: f32) -> f32 {
    let k = -2.0 / (rbf.width * rbf.width);
    let n = min(rbf.n_levels, MAX_RBF_LEVELS);
    var uniform = n >= 2u;
    var h = 0.0;
    if (uniform) {
        h = rbf.levels[1] - rbf.levels[0];
        uniform = h > 0.0;
        for (var i = 1u; i + 1u < n; i = i + 1u) {
            if (rbf.levels[i + 1u] - rbf.levels[i] != h) {
                uniform = false;
            }
        }
    }
    if (uniform) {
        let g2 = exp_(2.0 * k * h * h);
        return rbf_axis_sum(rbf, n, h, g2, k, c) * rbf_axis_sum(rbf, n, h, g2, k, cd);
    }
    var sc = 0.0;
    var sd = 0.0;
    for (var i = 0u; i < n; i = i + 1u) {
        let a = rbf.levels[i];
        sc = sc + exp_(k * (c - a) * (c - a));
        sd = sd + exp_(k * (cd - a) * (cd - a));
    }
    return sc * sd;
}

struct VirtualLaw {
    alpha: f32,
    gamma: f32,
    barrier: BarrierEval,
}

// `virtual_law`: `(alpha, Gamma, barrier)`.
fn virtual_law(barrier: u32, gains: GainsGpu, z: f32, beta: f32, beta_dot: f32, g: f32, r: f32) -> VirtualLaw {
    let b = barrier_eval(barrier, z, beta);
    var o: VirtualLaw;
    o.alpha = (-gains.k * b.v_over_vz - gains.k1 * b.v34_over_vz - b.vb_over_vz * beta_dot - r) / g;
    o.gamma = b.vz * g;
    o.barrier = b;
    return o;
}

struct ChannelInput {
    z: f32,
    beta: f32,
    beta_dot: f32,
    g: f32,
    r: f32,
    c: f32,
    alpha_c: f32,
    lambda_hat: f32,
    h_hat: f32,
    f: f32,
    m: f32,
}

struct ChannelOutput {
    breached: bool,
    alpha: f32,
    alpha_m: f32,
    alpha_c_dot: f32,
    gamma: f32,
    e: f32,
    e1: f32,
    d_mlp: f32,
    tau: f32,
    lambda_dot: f32,
    h_dot: f32,
}

// `channel_law`: virtual law, DSC filter, actual law and adaptive laws of one channel. The flags
// (`LawFlags`) are those of `setup`.
fn channel_law(gains: GainsGpu, x: ChannelInput) -> ChannelOutput {
    let vl = virtual_law(setups[si].barrier, gains, x.z, x.beta, x.beta_dot, x.g, x.r);
    let alpha = vl.alpha;
    let gamma = vl.gamma;
    let alpha_m = alpha - gains.kappa * gamma;
    let alpha_c_dot = (alpha_m - x.alpha_c) / gains.kappa;
    let e = x.c - x.alpha_c;
    let e1 = x.alpha_c - alpha;

    let e1_32 = abs(e1) * sqrt(abs(e1));
    var inject: f32;
    if (setups[si].exact_e1 != 0u) {
        inject = e1_32 / e;
    } else {
        inject = e1_32 * e / (e * e + gains.eps * gains.eps);
    }
    var u = -gains.kc * e - gains.kc1 * sig_sqrt(e) - gains.kappa1 * inject + alpha_c_dot - gamma;
    if (setups[si].nominal_compensation != 0u) {
        u = u - x.f;
    }
    var d_mlp = 0.0;
    var lambda_dot = 0.0;
    var h_dot = 0.0;
    if (setups[si].mlp != 0u) {
        d_mlp = phi_norm2(setups[si].rbf, x.c, alpha_c_dot) / (2.0 * gains.mlp_b);
        let th = tanh_(e / gains.l);
        u = u - (x.lambda_hat * d_mlp * e + th * x.h_hat);
        lambda_dot = d_mlp * e * e - gains.k_lambda * x.lambda_hat - gains.k_lambda1 * sig_sqrt(x.lambda_hat);
        h_dot = e * th - gains.k_h * x.h_hat - gains.k_h1 * sig_sqrt(x.h_hat);
    }
    var o: ChannelOutput;
    o.breached = vl.barrier.breached;
    o.alpha = alpha;
    o.alpha_m = alpha_m;
    o.alpha_c_dot = alpha_c_dot;
    o.gamma = gamma;
    o.e = e;
    o.e1 = e1;
    o.d_mlp = d_mlp;
    o.tau = x.m * u;
    o.lambda_dot = lambda_dot;
    o.h_dot = h_dot;
    return o;
}
