//! The error-kinematics identities of docs/model.md#4-error-kinematics against finite differences
//! of the error definitions along the plant kinematics, for both conventions.

use crate::common::Points;
use auvmc::model::{error_kinematics, tracking_errors, Convention, Disturbance, Vehicle};

/// Pose derivative of the plant (only the kinematics matter here; inputs and disturbance are 0).
fn eta_dot(eta: &[f64; 5], nu: &[f64; 5]) -> [f64; 5] {
    Vehicle::PAPER
        .derivatives(eta, nu, &[0.0; 3], &Disturbance::none().deterministic(0.0))
        .0
}

#[test]
fn g_and_r_match_finite_differences_of_the_error_definitions() {
    let mut pts = Points(1);
    let mut checked = 0;
    for conv in [Convention::Paper, Convention::Mirrored] {
        for _ in 0..500 {
            let eta = [
                pts.uniform(-20.0, 20.0),
                pts.uniform(-20.0, 20.0),
                pts.uniform(-20.0, 0.0),
                pts.uniform(-1.2, 1.2),
                pts.uniform(-3.0, 3.0),
            ];
            let nu = [
                pts.uniform(-2.0, 2.0),
                pts.uniform(-1.0, 1.0),
                pts.uniform(-1.0, 1.0),
                pts.uniform(-1.0, 1.0),
                pts.uniform(-1.0, 1.0),
            ];
            let pd = [
                pts.uniform(-20.0, 20.0),
                pts.uniform(-20.0, 20.0),
                pts.uniform(-20.0, 0.0),
            ];
            let pd_dot = [
                pts.uniform(-1.0, 1.0),
                pts.uniform(-1.0, 1.0),
                pts.uniform(-1.0, 1.0),
            ];
            let e = tracking_errors(&eta, &pd, conv);
            // Stay away from the poles of the identities (they hold there only as limits).
            if e.rho_e < 0.5 || e.theta_e.abs() > 1.3 || e.psi_e.abs() > 3.0 {
                continue;
            }
            let kin = error_kinematics(&eta, &nu, &pd_dot, &e, conv);
            let ed = eta_dot(&eta, &nu);
            let h = 1e-6;
            let at = |s: f64| {
                let eta_s: [f64; 5] = std::array::from_fn(|i| eta[i] + s * ed[i]);
                let pd_s: [f64; 3] = std::array::from_fn(|i| pd[i] + s * pd_dot[i]);
                tracking_errors(&eta_s, &pd_s, conv).channels()
            };
            let (zp, zm) = (at(h), at(-h));
            let c = [nu[0], nu[3], nu[4]];
            for j in 0..3 {
                let fd = (zp[j] - zm[j]) / (2.0 * h);
                let model = kin.g[j] * c[j] + kin.r[j];
                assert!(
                    (fd - model).abs() < 1e-6 * (1.0 + fd.abs()),
                    "{conv:?} channel {j}: finite difference {fd} vs g c + R {model}"
                );
            }
            checked += 1;
        }
    }
    assert!(checked > 600, "only {checked} points checked");
}

/// In the paper's convention psi_e = theta_e = 0 means the target is dead astern; in the mirrored
/// one, dead ahead.
#[test]
fn conventions_put_the_target_astern_or_ahead() {
    let eta = [1.0, 0.0, 0.0, 0.0, 0.0];
    let e = tracking_errors(&eta, &[0.0, 0.0, 0.0], Convention::Paper);
    assert_eq!((e.theta_e, e.psi_e), (0.0, 0.0));
    let m = tracking_errors(&[0.0; 5], &[1.0, 0.0, 0.0], Convention::Mirrored);
    assert_eq!((m.theta_e, m.psi_e), (0.0, 0.0));
}
