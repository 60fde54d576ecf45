//! The 6-DOF plant in the closed loop (docs/model.md, "Six degrees of freedom"): where its
//! states sit in the augmented state, and the plant step of both loops.
//!
//! The augmented state keeps the 5-DOF plant's entries where they are (`x, y, z, theta, psi` and
//! `u, v, w, q, r`: the controller reads them unchanged) and adds roll, roll rate and the
//! actuators' states at [`state::PHI`] .. [`state::DELTA_S`]. The controller's force and moment
//! demand reaches the plant through [`SixDof::allocate`] at the measured surge speed; the plant
//! integrates the commands through its own actuator dynamics, and what the fins and propeller
//! deliver ([`crate::model::six_dof::Forces::actuation`]) is the run's input (`tau`) against the
//! demand (`tau_cmd`).

use super::state::{self, State};
use crate::model::six_dof::{SixDof, SixDofParams, STATE_N};
use crate::Num;

/// The plant a setup integrates (`[vehicle] model`).
#[allow(clippy::large_enum_variant)] // `Setup` is `Copy` and passed by reference; a box would end `Copy`
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub enum Plant {
    /// The paper's 5-DOF moment-input plant (eqs. 1-2), [`crate::model::Vehicle`].
    #[default]
    Paper5Dof,
    /// The 6-DOF plant with its propeller and fins, the same for every sample.
    SixDof(SixDofParams<f64>),
}

impl Plant {
    /// The 6-DOF parameters, if this is the 6-DOF plant.
    pub fn six_dof(&self) -> Option<&SixDofParams<f64>> {
        match self {
            Plant::Paper5Dof => None,
            Plant::SixDof(p) => Some(p),
        }
    }

    /// The study-file name (`[vehicle] model`).
    pub fn name(&self) -> &'static str {
        match self {
            Plant::Paper5Dof => PAPER_5DOF,
            Plant::SixDof(_) => SIX_DOF,
        }
    }

    /// The 6-DOF plant prepared for lane type `L` (`None` for the 5-DOF plant).
    pub fn prepare<L: Num>(&self) -> Option<SixDof<L>> {
        self.six_dof().map(SixDof::new)
    }
}

/// `[vehicle] model` of the paper's plant (the default).
pub const PAPER_5DOF: &str = "paper_5dof";
/// `[vehicle] model` of the 6-DOF plant.
pub const SIX_DOF: &str = "six_dof";

/// Where each entry of the 6-DOF model's state (`eta`, `nu`, `n`, `delta_r`, `delta_s`, in the
/// order of [`crate::model::six_dof`]) sits in the augmented state.
pub const SLOTS: [usize; STATE_N] = [
    state::ETA,
    state::ETA + 1,
    state::ETA + 2,
    state::PHI,
    state::ETA + 3,
    state::ETA + 4,
    state::NU,
    state::NU + 1,
    state::NU + 2,
    state::P,
    state::NU + 3,
    state::NU + 4,
    state::RPM,
    state::DELTA_R,
    state::DELTA_S,
];

/// The 6-DOF model's state out of the augmented state.
#[inline(always)]
pub fn plant_state<T: Num>(x: &State<T>) -> [T; STATE_N] {
    SLOTS.map(|c| x[c])
}

/// The plant part of the augmented state's derivative, and what the actuators deliver: the
/// 6-DOF model at `x` for the actuator commands `cmd = (delta_r_c [rad], delta_s_c [rad],
/// n_c [rpm])`, the disturbance accelerations `d = (d_u, d_v, d_w, d_q, d_r)` [m/s^2, rad/s^2]
/// added to the body accelerations and the earth-fixed current `vc` [m/s] (held over the step).
#[inline(always)]
pub fn plant_at<T: Num>(
    p: &SixDof<T>,
    x: &State<T>,
    cmd: &[T; 3],
    d: &[T; 5],
    vc: &[T; 3],
    dx: &mut State<T>,
) -> [T; 3] {
    let (der, delivered) = p.derivatives_actuation(&plant_state(x), cmd, vc);
    for (k, &c) in SLOTS.iter().enumerate() {
        dx[c] = der[k];
    }
    for k in 0..5 {
        dx[state::NU + k] += d[k];
    }
    delivered
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_slot_is_its_own_and_the_5dof_entries_stay() {
        let mut seen = [false; state::N];
        for &c in &SLOTS {
            assert!(!seen[c], "slot {c} twice");
            seen[c] = true;
        }
        // The controller's states are not the plant's.
        assert!((state::ALPHA_C..state::N_PAPER).all(|c| !seen[c]));
        // The 5-DOF pose and velocities are where the 5-DOF plant keeps them.
        let names: Vec<&str> = SLOTS.iter().map(|&c| state::NAMES[c]).collect();
        assert_eq!(
            names,
            [
                "x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r", "n_rpm",
                "delta_r", "delta_s"
            ]
        );
    }

    /// The plant step is the 6-DOF model's derivative, entry for entry, with the disturbance
    /// added to the body accelerations it acts on.
    #[test]
    fn the_plant_step_is_the_models_derivative() {
        let p = SixDof::<f64>::new(&SixDofParams::remus100_fossen());
        let mut x = State::<f64>::from_element(0.0);
        for (k, &c) in SLOTS.iter().enumerate() {
            x[c] = 0.1 * (k as f64 + 1.0).sin();
        }
        x[state::NU] = 1.4;
        x[state::RPM] = 900.0;
        let cmd = [0.1, -0.05, 1200.0];
        let vc = [0.2, -0.1, 0.0];
        let d = [0.01, 0.02, 0.03, 0.04, 0.05];
        let mut dx = State::<f64>::from_element(0.0);
        let delivered = plant_at(&p, &x, &cmd, &d, &vc, &mut dx);
        let (want, f) = p.derivatives_forces(&plant_state(&x), &cmd, &vc);
        let body = [6, 7, 8, 10, 11]; // u, v, w, q, r of the model's state
        for (k, &c) in SLOTS.iter().enumerate() {
            let extra = body.iter().position(|&b| b == k).map_or(0.0, |i| d[i]);
            assert_eq!(dx[c], want[k] + extra, "{}", state::NAMES[c]);
        }
        assert!((state::ALPHA_C..state::N_PAPER).all(|c| dx[c] == 0.0));
        assert_eq!(
            delivered,
            [f.propeller[0] + f.fins[0], f.fins[4], f.fins[5]]
        );
    }
}
