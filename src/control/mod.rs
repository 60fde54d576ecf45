//! The controller family of docs/model.md#8-controllers-and-presets: one implementation of the
//! backstepping/DSC/MLP pattern (docs/model.md#7-the-channel-law), parameterised by the barrier
//! and by which terms are switched on, plus an open-loop controller for plant checks.

pub mod barrier;
pub mod channel;
pub mod los_pid;
pub mod presets;

pub use barrier::{Barrier, BarrierEval};
pub use channel::{channel_law, virtual_law, ChannelInput, ChannelOutput, LawFlags};
pub use los_pid::{LosPid, Pid};

use crate::model::Vehicle;
use crate::{Num, Real};

/// The most RBF levels per axis (the grid has `levels^2` centres).
pub const MAX_RBF_LEVELS: usize = 7;

/// Gains of one channel (rho, theta or psi). Symbols as in docs/model.md#7-the-channel-law; all
/// are dimensionless rates in 1/s unless said.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ChannelGains<T = f64> {
    /// `k`: linear gain of the virtual law (k_rho, k_theta, k_psi).
    pub k: T,
    /// `k1`: finite-time gain of the virtual law.
    pub k1: T,
    /// `k_c`: linear gain of the actual law (k_u, k_q, k_r).
    pub kc: T,
    /// `k_c1`: finite-time gain of the actual law.
    pub kc1: T,
    /// `kappa` [s]: DSC filter time constant.
    pub kappa: T,
    /// `kappa_1`: gain of the injected `|e1|^(3/2)` term.
    pub kappa1: T,
    /// `k_lambda`, `k_lambda1`: leakage of the MLP weight-norm estimate.
    pub k_lambda: T,
    pub k_lambda1: T,
    /// `k_h`, `k_h1`: leakage of the robust-term estimate.
    pub k_h: T,
    pub k_h1: T,
    /// `l`: width of `tanh(e/l)` (unit of the channel's velocity).
    pub l: T,
    /// `b`: the MLP normalisation in `D = |phi|^2 / (2 b)`.
    pub mlp_b: T,
    /// `eps`: regularisation of `|e1|^(3/2)/e` as `|e1|^(3/2) e/(e^2 + eps^2)`.
    pub eps: T,
    /// Initial `lambda_hat(0)` and `h_hat(0)`.
    pub lambda0: T,
    pub h0: T,
}

impl<T: Real> ChannelGains<T> {
    /// Every gain splatted to the lanes of `L`.
    #[inline]
    pub fn splat<L: Num<Scalar = T>>(&self) -> ChannelGains<L> {
        let s = L::splat;
        ChannelGains {
            k: s(self.k),
            k1: s(self.k1),
            kc: s(self.kc),
            kc1: s(self.kc1),
            kappa: s(self.kappa),
            kappa1: s(self.kappa1),
            k_lambda: s(self.k_lambda),
            k_lambda1: s(self.k_lambda1),
            k_h: s(self.k_h),
            k_h1: s(self.k_h1),
            l: s(self.l),
            mlp_b: s(self.mlp_b),
            eps: s(self.eps),
            lambda0: s(self.lambda0),
            h0: s(self.h0),
        }
    }

    pub fn cast<U: Real>(&self) -> ChannelGains<U> {
        let c = |x: T| U::c(x.to_f64());
        ChannelGains {
            k: c(self.k),
            k1: c(self.k1),
            kc: c(self.kc),
            kc1: c(self.kc1),
            kappa: c(self.kappa),
            kappa1: c(self.kappa1),
            k_lambda: c(self.k_lambda),
            k_lambda1: c(self.k_lambda1),
            k_h: c(self.k_h),
            k_h1: c(self.k_h1),
            l: c(self.l),
            mlp_b: c(self.mlp_b),
            eps: c(self.eps),
            lambda0: c(self.lambda0),
            h0: c(self.h0),
        }
    }
}

/// The RBF network of the MLP term: centres on the grid `levels x levels` of `(c, alpha_c_dot)`,
/// one common width `width` (`phi_i(x) = exp(-|x - mu_i|^2 / width^2)`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Rbf<T = f64> {
    /// Number of used entries of `levels`.
    pub n_levels: u32,
    pub levels: [T; MAX_RBF_LEVELS],
    pub width: T,
}

impl Rbf<f64> {
    /// The default grid `{-2,-1,0,1,2}^2`, width 2.
    pub fn paper() -> Self {
        let mut levels = [0.0; MAX_RBF_LEVELS];
        levels[..5].copy_from_slice(&[-2.0, -1.0, 0.0, 1.0, 2.0]);
        Rbf {
            n_levels: 5,
            levels,
            width: 2.0,
        }
    }
}

impl<T: Real> Rbf<T> {
    pub fn cast<U: Real>(&self) -> Rbf<U> {
        Rbf {
            n_levels: self.n_levels,
            levels: self.levels.map(|x| U::c(x.to_f64())),
            width: U::c(self.width.to_f64()),
        }
    }

    /// `|phi(x)|^2` for `x = (c, cd)` (lane-wise for a pack). The grid is separable, so
    /// `sum_ij exp(-2((c-a_i)^2 + (cd-a_j)^2)/s^2) = (sum_i exp(-2(c-a_i)^2/s^2)) (sum_j exp(-2(cd-a_j)^2/s^2))`,
    /// and each 1-D sum over equally spaced levels follows a recurrence (see [`Rbf::axis_sum`]).
    #[inline]
    pub fn phi_norm2<L: Num<Scalar = T>>(&self, c: L, cd: L) -> L {
        let k = T::c(-2.0) / (self.width * self.width);
        let levels = &self.levels[..self.n_levels as usize];
        match self.spacing() {
            Some(h) => {
                // exp(2 k h^2): the ratio of consecutive term ratios, shared by both axes.
                let g2 = L::splat(T::c(2.0) * k * h * h).exp();
                Self::axis_sum(levels, h, g2, k, c) * Self::axis_sum(levels, h, g2, k, cd)
            }
            None => {
                let k = L::splat(k);
                let direct = |x: L| {
                    levels.iter().fold(L::zero(), |s, &a| {
                        let d = x - L::splat(a);
                        s + (k * d * d).exp()
                    })
                };
                direct(c) * direct(cd)
            }
        }
    }

    /// The common spacing `h` of the levels when they are equally spaced and increasing.
    #[inline]
    pub fn spacing(&self) -> Option<T> {
        let l = &self.levels[..self.n_levels as usize];
        if l.len() < 2 {
            return None;
        }
        let h = l[1] - l[0];
        (h > T::zero() && l.windows(2).all(|w| w[1] - w[0] == h)).then_some(h)
    }

    /// `sum_i exp(k (x - a_i)^2)` over equally spaced levels `a_i = a_0 + i h` with two
    /// exponentials: the term `t_0 = exp(k d^2)` at the end nearer to `x` (`d = x - a_end`), the
    /// first ratio `r_0 = exp(k h_s (h_s - 2 d))` (`h_s = +-h`, towards the other end), and
    /// `t_{i+1} = t_i r_i`, `r_{i+1} = r_i exp(2 k h^2)` (`g2`). Starting at the nearer end keeps
    /// every factor bounded (no 0 * inf far outside the grid).
    #[inline(always)]
    pub fn axis_sum<L: Num<Scalar = T>>(levels: &[T], h: T, g2: L, k: T, x: L) -> L {
        let n = levels.len();
        let mid = (levels[0] + levels[n - 1]) / T::c(2.0);
        let upper = x.gt(L::splat(mid));
        let start = L::select(upper, L::splat(levels[n - 1]), L::splat(levels[0]));
        let hs = L::select(upper, L::splat(-h), L::splat(h));
        let k = L::splat(k);
        let d = x - start;
        let mut t = (k * d * d).exp();
        let mut r = (k * hs * (hs - L::c(2.0) * d)).exp();
        let mut sum = t;
        for _ in 1..n {
            t *= r;
            r *= g2;
            sum += t;
        }
        sum
    }
}

/// What a controller is.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Law<T = f64> {
    /// The pattern of docs/model.md#7-the-channel-law.
    Pattern,
    /// Constant inputs `(tau_u [N], tau_q [N m], tau_r [N m])`, for plant checks.
    OpenLoop { tau: [T; 3] },
    /// LOS guidance with PID autopilots (docs/model.md#15-the-los-pid-baseline): no barrier, no
    /// funnel in the law; the funnel outcomes are measured on its errors all the same.
    LosPid(LosPid<T>),
    /// A law file (docs/laws.md): its checked form and its parameters' values. Its states live
    /// in the controller's slots of the augmented state (`sim::state::ALPHA_C ..`), in the
    /// law's order.
    File(crate::law::LawRef),
}

/// A fully resolved controller: the law, its switches, its gains and the nominal model it uses.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Controller<T = f64> {
    pub law: Law<T>,
    pub barrier: Barrier,
    /// The finite-time terms (`k1, k_c1, kappa_1, k_lambda1, k_h1`); off zeroes them.
    pub finite_time: bool,
    /// The MLP adaptive compensation (`lambda_hat D e` and `tanh(e/l) h_hat`).
    pub mlp: bool,
    /// The nominal-model compensation `-f` in the actual law.
    pub nominal_compensation: bool,
    /// Use the exact, singular `|e1|^(3/2)/e` instead of the regularised form.
    pub exact_e1: bool,
    /// Gains of (rho, theta, psi).
    pub channels: [ChannelGains<T>; 3],
    pub rbf: Rbf<T>,
    /// The model the controller believes in (never the sampled truth).
    pub nominal: Vehicle<T>,
    /// Stand-off `rho_d` [m] of the rho channel (ours, not the paper's): the controller steers
    /// `rho_e` to `rho_d` instead of 0, its barrier and the funnel bound `rho_e - rho_d`. 0: the
    /// paper's law.
    pub rho_standoff_m: T,
}

impl<T: Real> Controller<T> {
    pub fn cast<U: Real>(&self) -> Controller<U> {
        Controller {
            law: match self.law {
                Law::Pattern => Law::Pattern,
                Law::OpenLoop { tau } => Law::OpenLoop {
                    tau: tau.map(|x| U::c(x.to_f64())),
                },
                Law::LosPid(g) => Law::LosPid(g.cast()),
                Law::File(l) => Law::File(l),
            },
            barrier: self.barrier,
            finite_time: self.finite_time,
            mlp: self.mlp,
            nominal_compensation: self.nominal_compensation,
            exact_e1: self.exact_e1,
            channels: self.channels.map(|g| g.cast()),
            rbf: self.rbf.cast(),
            nominal: self.nominal.cast(),
            rho_standoff_m: U::c(self.rho_standoff_m.to_f64()),
        }
    }

    /// The gains actually applied: the finite-time gains zeroed when `finite_time` is off.
    pub fn effective_gains(&self, ch: usize) -> ChannelGains<T> {
        let mut g = self.channels[ch];
        if !self.finite_time {
            g.k1 = T::zero();
            g.kc1 = T::zero();
            g.kappa1 = T::zero();
            g.k_lambda1 = T::zero();
            g.k_h1 = T::zero();
        }
        g
    }

    /// The stand-off `rho_d` [m] its rho channel steers to: `rho_standoff_m` for the pattern law,
    /// 0 for an open-loop or LOS + PID controller (which have no rho channel).
    pub fn rho_d(&self) -> T {
        match self.law {
            Law::Pattern => self.rho_standoff_m,
            Law::OpenLoop { .. } | Law::LosPid(_) | Law::File(_) => T::zero(),
        }
    }

    /// Whether `|z| >= beta` stops the run (the controller is undefined there); for a law file,
    /// whether it has a `breach` condition.
    pub fn has_barrier(&self) -> bool {
        match self.law {
            Law::Pattern => self.barrier.constrains(),
            Law::File(l) => l.law().has_barrier(),
            Law::OpenLoop { .. } | Law::LosPid(_) => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separable_rbf_equals_direct_sum() {
        let rbf = Rbf::paper();
        for &(c, cd) in &[
            (0.3, -1.7),
            (4.0, 0.0),
            (-2.5, 2.5),
            (0.0, 0.0),
            (2.0, -2.0),
            (-0.5, 0.5),
            (30.0, -1.0),
            (-400.0, 1e6),
        ] {
            let mut direct = 0.0f64;
            for &a in &rbf.levels[..5] {
                for &bb in &rbf.levels[..5] {
                    let phi: f64 = (-((c - a) * (c - a) + (cd - bb) * (cd - bb)) / 4.0).exp();
                    direct += phi * phi;
                }
            }
            let got = rbf.phi_norm2(c, cd);
            assert!(got.is_finite(), "({c}, {cd})");
            assert!(
                (direct - got).abs() <= 1e-13 * direct + 1e-300,
                "({c}, {cd}): {direct} vs {got}"
            );
            let got32 = rbf.cast::<f32>().phi_norm2(c as f32, cd as f32) as f64;
            assert!(
                (direct - got32).abs() <= 2e-6 * direct + 1e-37,
                "f32 ({c}, {cd}): {direct} vs {got32}"
            );
        }
        // Unequal levels take the direct sum.
        let mut odd = rbf;
        odd.levels[4] = 2.5;
        assert!(odd.spacing().is_none());
        for &(c, cd) in &[(0.3, -1.7), (2.2, 1.0)] {
            let direct: f64 = odd.levels[..5]
                .iter()
                .map(|&a| (-0.5 * (c - a) * (c - a)).exp())
                .sum::<f64>()
                * odd.levels[..5]
                    .iter()
                    .map(|&a| (-0.5 * (cd - a) * (cd - a)).exp())
                    .sum::<f64>();
            assert!((direct - odd.phi_norm2(c, cd)).abs() < 1e-14 * direct);
        }
    }

    /// `|phi|^2` on grids other than the paper's (whose unit spacing hides a `* h` against a
    /// `/ h`): a spacing of 0.75 off centre, a decreasing grid (the study may list the levels in
    /// any order), a single level and two grids far from the origin, against the direct double
    /// sum over the centres.
    #[test]
    fn rbf_on_other_grids_equals_direct_sum() {
        let grid = |lv: &[f64], width: f64| {
            let mut levels = [0.0; MAX_RBF_LEVELS];
            levels[..lv.len()].copy_from_slice(lv);
            Rbf {
                n_levels: lv.len() as u32,
                levels,
                width,
            }
        };
        for rbf in [
            grid(&[-1.0, -0.25, 0.5, 1.25], 1.5),
            grid(&[3.0, 1.5, 0.0, -1.5, -3.0], 2.0),
            grid(&[0.7], 1.0),
            // Far from the origin: which end is nearer to `x` is decided by the grid's own
            // middle (11.5), not by the origin's side, and from the far end the first term
            // underflows (`x = +-30`: the sum is ~1e-251, not 0) or meets an infinite ratio
            // (`x = +-200`: 0 * inf).
            grid(&[10.0, 11.0, 12.0, 13.0], 1.0),
            grid(&[-13.0, -12.0, -11.0, -10.0], 1.0),
        ] {
            let lv = &rbf.levels[..rbf.n_levels as usize];
            let w2 = rbf.width * rbf.width;
            for &(c, cd) in &[
                (0.3, -1.7),
                (4.0, 0.0),
                (-2.5, 2.5),
                (0.0, 0.0),
                (1.25, -1.0),
                (30.0, -1.0),
                (-400.0, 1e6),
                (30.0, 11.5),
                (-30.0, -11.5),
                (200.0, 11.5),
                (-200.0, -11.5),
            ] {
                let mut direct = 0.0f64;
                for &a in lv {
                    for &b in lv {
                        direct += (-2.0 * ((c - a) * (c - a) + (cd - b) * (cd - b)) / w2).exp();
                    }
                }
                let got = rbf.phi_norm2(c, cd);
                assert!(got.is_finite(), "{lv:?} ({c}, {cd})");
                assert!(
                    (direct - got).abs() <= 1e-13 * direct + 1e-300,
                    "{lv:?} ({c}, {cd}): {direct} vs {got}"
                );
            }
        }
    }
}
