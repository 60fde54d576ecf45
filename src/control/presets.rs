//! Named controllers: the four of the paper's comparison, the LOS + PID baseline practitioners fly
//! and an open-loop one.
//!
//! All four closed-loop presets are the same pattern with the gains of
//! docs/model.md#8-controllers-and-presets (the paper's, plus the stated defaults for what it
//! leaves out); they differ only in the barrier and in whether the finite-time terms are on. The
//! MLP compensation and the nominal-model compensation are on in all four so that the comparison
//! isolates the barrier and the finite-time terms.

use super::los_pid::DESIGN_OMEGA_RADPS;
use super::{Barrier, ChannelGains, Controller, Law, LosPid, Rbf};
use crate::model::Vehicle;

/// A preset's name and one line about it.
pub const PRESETS: [(&str, &str); 6] = [
    (
        "tblf",
        "the proposed controller: tan-type barrier, finite-time terms, MLP compensation",
    ),
    (
        "log_blf",
        "log-type barrier (the paper's ref. [22]), finite-time terms, MLP compensation",
    ),
    (
        "ft_quadratic",
        "finite-time backstepping without a barrier (quadratic V)",
    ),
    (
        "backstepping",
        "traditional backstepping: quadratic V, no finite-time terms",
    ),
    (
        "los_pid",
        "LOS guidance towards the moving target with PID autopilots of speed, pitch and heading (pole-placement gains)",
    ),
    (
        "open_loop",
        "constant inputs (tau_u, tau_q, tau_r), zero by default: for plant checks",
    ),
];

/// The paper's gains for (rho, theta, psi).
pub fn paper_gains() -> [ChannelGains<f64>; 3] {
    let base = ChannelGains {
        k: 0.0,
        k1: 0.01,
        kc: 0.0,
        kc1: 0.1,
        kappa: 0.01,
        kappa1: 0.01,
        k_lambda: 0.01,
        k_lambda1: 0.01,
        k_h: 0.01,
        k_h1: 0.01,
        l: 0.1,
        mlp_b: 1.0,
        eps: 1e-3,
        lambda0: 0.0,
        h0: 0.0,
    };
    [
        ChannelGains {
            k: 0.1,
            kc: 2.0,
            ..base
        },
        ChannelGains {
            k: 8.6,
            kc: 5.0,
            ..base
        },
        ChannelGains {
            k: 2.8,
            kc: 8.0,
            ..base
        },
    ]
}

/// The preset of `name` with nominal model `nominal`, or `None` for an unknown name.
pub fn preset(name: &str, nominal: Vehicle<f64>) -> Option<Controller<f64>> {
    let base = Controller {
        law: Law::Pattern,
        barrier: Barrier::Tan,
        finite_time: true,
        mlp: true,
        nominal_compensation: true,
        exact_e1: false,
        channels: paper_gains(),
        rbf: Rbf::paper(),
        nominal,
        rho_standoff_m: 0.0,
    };
    Some(match name {
        "tblf" => base,
        "log_blf" => Controller {
            barrier: Barrier::Log,
            ..base
        },
        "ft_quadratic" => Controller {
            barrier: Barrier::Quadratic,
            ..base
        },
        "backstepping" => Controller {
            barrier: Barrier::Quadratic,
            finite_time: false,
            ..base
        },
        "los_pid" => Controller {
            law: Law::LosPid(LosPid::design(&nominal, DESIGN_OMEGA_RADPS)),
            ..base
        },
        "open_loop" => Controller {
            law: Law::OpenLoop { tau: [0.0; 3] },
            ..base
        },
        _ => return None,
    })
}
