//! The augmented state integrated by RK4: plant, DSC filters and adaptive estimates.
//! This layout is the one source of truth; the shaders receive the same indices as constants.

/// `x, y, z, theta, psi` [m, m, m, rad, rad].
pub const ETA: usize = 0;
/// `u, v, w, q, r` [m/s, m/s, m/s, rad/s, rad/s].
pub const NU: usize = 5;
/// Filtered virtual controls `alpha_c` of (rho, theta, psi) [m/s, rad/s, rad/s].
pub const ALPHA_C: usize = 10;
/// MLP weight-norm estimates `lambda_hat` of the three channels.
pub const LAMBDA: usize = 13;
/// Robust-term estimates `h_hat` of the three channels.
pub const H_HAT: usize = 16;
/// Roll `phi` [rad] (the 6-DOF plant; 0 in the paper's 5-DOF plant).
pub const PHI: usize = 19;
/// Roll rate `p` [rad/s] (the 6-DOF plant; 0 in the 5-DOF plant).
pub const P: usize = 20;
/// The 6-DOF plant's actuator states: propeller speed `n` [rpm], rudder `delta_r` and stern-plane
/// `delta_s` deflections [rad] (0 in the 5-DOF plant).
pub const RPM: usize = 21;
pub const DELTA_R: usize = 22;
pub const DELTA_S: usize = 23;
/// Length of the augmented state.
pub const N: usize = 24;
/// Length of the 5-DOF plant's and the controller's part (`0..N_PAPER`): what a study of the
/// paper's plant writes.
pub const N_PAPER: usize = 19;

/// Names of the state components, in order.
pub const NAMES: [&str; N] = [
    "x",
    "y",
    "z",
    "theta",
    "psi",
    "u",
    "v",
    "w",
    "q",
    "r",
    "alpha_c_rho",
    "alpha_c_theta",
    "alpha_c_psi",
    "lambda_rho",
    "lambda_theta",
    "lambda_psi",
    "h_rho",
    "h_theta",
    "h_psi",
    "phi",
    "p",
    "n_rpm",
    "delta_r",
    "delta_s",
];

/// The augmented state vector.
pub type State<T> = nalgebra::SVector<T, N>;

/// `eta` of a state.
#[inline(always)]
pub fn eta<T: crate::Num>(x: &State<T>) -> [T; 5] {
    [x[ETA], x[ETA + 1], x[ETA + 2], x[ETA + 3], x[ETA + 4]]
}

/// `nu` of a state.
#[inline(always)]
pub fn nu<T: crate::Num>(x: &State<T>) -> [T; 5] {
    [x[NU], x[NU + 1], x[NU + 2], x[NU + 3], x[NU + 4]]
}
