//! One channel of the pattern: virtual law, DSC filter, actual law and adaptive laws
//! (docs/model.md#7-the-channel-law, eqs. 15-56).

use super::{Barrier, BarrierEval, ChannelGains, Rbf};
use crate::real::sig_sqrt;
use crate::Num;

/// What one channel's law reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelInput<T> {
    /// Error `z` and its bound `beta`, `beta_dot`.
    pub z: T,
    pub beta: T,
    pub beta_dot: T,
    /// Kinematics `zdot = g c + R`.
    pub g: T,
    pub r: T,
    /// The steering velocity `c` (u, q or r).
    pub c: T,
    /// Filter and adaptive states.
    pub alpha_c: T,
    pub lambda_hat: T,
    pub h_hat: T,
    /// Nominal drift `f` and nominal inertia `M` of the channel's velocity equation.
    pub f: T,
    pub m: T,
}

/// What one channel's law gives.
#[derive(Debug, Clone, Copy)]
pub struct ChannelOutput<T: Num> {
    pub barrier: BarrierEval<T>,
    /// Virtual control `alpha`, its filter input `alpha_m` and the filter's derivative.
    pub alpha: T,
    pub alpha_m: T,
    pub alpha_c_dot: T,
    /// Cross term `Gamma = Vz g`.
    pub gamma: T,
    /// `e = c - alpha_c`, `e1 = alpha_c - alpha`.
    pub e: T,
    pub e1: T,
    /// `D = |phi|^2/(2b)`.
    pub d_mlp: T,
    pub tau: T,
    pub lambda_dot: T,
    pub h_dot: T,
}

/// Flags of the law that do not vary per channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LawFlags {
    pub barrier: Barrier,
    pub mlp: bool,
    pub nominal_compensation: bool,
    pub exact_e1: bool,
}

/// The virtual law alone: `(alpha, Gamma, barrier)`. Used at t = 0 to start the filter at
/// `alpha_c(0) = alpha_m(0)`.
#[inline]
pub fn virtual_law<T: Num>(
    barrier: Barrier,
    gains: &ChannelGains<T>,
    z: T,
    beta: T,
    beta_dot: T,
    g: T,
    r: T,
) -> (T, T, BarrierEval<T>) {
    let b = barrier.eval(z, beta);
    // alpha = ((-k V - k1 V^(3/4) - Vb beta_dot)/Vz - R)/g, through the closed-form ratios.
    let alpha =
        (-gains.k * b.v_over_vz - gains.k1 * b.v34_over_vz - b.vb_over_vz * beta_dot - r) / g;
    let gamma = b.vz * g;
    (alpha, gamma, b)
}

/// The full channel law.
#[inline]
pub fn channel_law<T: Num>(
    flags: LawFlags,
    gains: &ChannelGains<T>,
    rbf: &Rbf<T::Scalar>,
    x: &ChannelInput<T>,
) -> ChannelOutput<T> {
    let (alpha, gamma, barrier) =
        virtual_law(flags.barrier, gains, x.z, x.beta, x.beta_dot, x.g, x.r);
    let alpha_m = alpha - gains.kappa * gamma;
    let alpha_c_dot = (alpha_m - x.alpha_c) / gains.kappa;
    let e = x.c - x.alpha_c;
    let e1 = x.alpha_c - alpha;

    let e1_32 = e1.abs() * e1.abs().sqrt();
    let inject = if flags.exact_e1 {
        e1_32 / e
    } else {
        e1_32 * e / (e * e + gains.eps * gains.eps)
    };
    let mut u =
        -gains.kc * e - gains.kc1 * sig_sqrt(e) - gains.kappa1 * inject + alpha_c_dot - gamma;
    if flags.nominal_compensation {
        u -= x.f;
    }
    let (mut d_mlp, mut lambda_dot, mut h_dot) = (T::zero(), T::zero(), T::zero());
    if flags.mlp {
        d_mlp = rbf.phi_norm2(x.c, alpha_c_dot) / (T::c(2.0) * gains.mlp_b);
        let th = (e / gains.l).tanh();
        u -= x.lambda_hat * d_mlp * e + th * x.h_hat;
        lambda_dot = d_mlp * e * e
            - gains.k_lambda * x.lambda_hat
            - gains.k_lambda1 * sig_sqrt(x.lambda_hat);
        h_dot = e * th - gains.k_h * x.h_hat - gains.k_h1 * sig_sqrt(x.h_hat);
    }
    ChannelOutput {
        barrier,
        alpha,
        alpha_m,
        alpha_c_dot,
        gamma,
        e,
        e1,
        d_mlp,
        tau: x.m * u,
        lambda_dot,
        h_dot,
    }
}
