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

/// A position [m]: x and y in [-20, 20], z in [-20, 0].
fn position(pts: &mut Points) -> [f64; 3] {
    [
        pts.uniform(-20.0, 20.0),
        pts.uniform(-20.0, 20.0),
        pts.uniform(-20.0, 0.0),
    ]
}

/// A pose: a [`position`], pitch in `[-pitch_max, pitch_max]` and yaw in `[-yaw_max, yaw_max]` [rad].
fn pose(pts: &mut Points, pitch_max: f64, yaw_max: f64) -> [f64; 5] {
    let [x, y, z] = position(pts);
    [
        x,
        y,
        z,
        pts.uniform(-pitch_max, pitch_max),
        pts.uniform(-yaw_max, yaw_max),
    ]
}

#[test]
fn g_and_r_match_finite_differences_of_the_error_definitions() {
    let mut pts = Points(1);
    let mut checked = 0;
    for conv in [Convention::Paper, Convention::Mirrored] {
        for _ in 0..500 {
            let eta = pose(&mut pts, 1.2, 3.0);
            let nu = [
                pts.uniform(-2.0, 2.0),
                pts.uniform(-1.0, 1.0),
                pts.uniform(-1.0, 1.0),
                pts.uniform(-1.0, 1.0),
                pts.uniform(-1.0, 1.0),
            ];
            let pd = position(&mut pts);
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

/// The tracking errors of docs/model.md section 3 against an independent construction: the
/// earth-frame error rotated into the body frame by nalgebra's `Rotation3` (yaw-pitch-roll,
/// roll = 0; body-to-earth `Rz(psi) Ry(theta)`, so earth-to-body is its transpose), the distance
/// and the two angles by `hypot` and `atan2`, and the sines and cosines of the angles by libm.
/// Both conventions, and the flip between them (rho kept, theta negated, psi shifted by pi).
#[test]
fn tracking_errors_match_a_rotation_matrix_and_the_angle_definitions() {
    use nalgebra::{Rotation3, Vector3};
    use std::f64::consts::PI;
    let mut pts = Points(7);
    for _ in 0..300 {
        let eta = pose(&mut pts, 1.4, PI);
        let pd = position(&mut pts);
        let to_body = Rotation3::from_euler_angles(0.0, eta[3], eta[4]).inverse();
        let mut angles = Vec::new();
        for (conv, s) in [(Convention::Paper, 1.0), (Convention::Mirrored, -1.0)] {
            let delta = Vector3::new(eta[0] - pd[0], eta[1] - pd[1], eta[2] - pd[2]) * s;
            let b = to_body * delta;
            let e = tracking_errors(&eta, &pd, conv);
            for i in 0..3 {
                assert!(
                    (e.body[i] - b[i]).abs() < 1e-12,
                    "{conv:?} body[{i}]: {e:?} vs {b}"
                );
            }
            let (rho, theta, psi) = (b.norm(), b[2].atan2(b[0].hypot(b[1])), b[1].atan2(b[0]));
            assert!(
                (e.rho_e - rho).abs() < 1e-12,
                "{conv:?}: rho {} vs {rho}",
                e.rho_e
            );
            assert!(
                (e.theta_e - theta).abs() < 1e-12,
                "{conv:?}: theta {}",
                e.theta_e
            );
            assert!((e.psi_e - psi).abs() < 1e-12, "{conv:?}: psi {}", e.psi_e);
            assert_eq!(e.channels(), [e.rho_e, e.theta_e, e.psi_e]);
            let trig = [
                (e.sin_theta_e, theta.sin()),
                (e.cos_theta_e, theta.cos()),
                (e.sin_psi_e, psi.sin()),
                (e.cos_psi_e, psi.cos()),
            ];
            for (k, (got, want)) in trig.into_iter().enumerate() {
                assert!(
                    (got - want).abs() < 1e-12,
                    "{conv:?}: trig {k}: {got} vs {want}"
                );
            }
            // Eq. 6: the body error from the distance and the two angles.
            let (ct, st, cp, sp) = (e.cos_theta_e, e.sin_theta_e, e.cos_psi_e, e.sin_psi_e);
            let eq6 = [rho * ct * cp, rho * ct * sp, rho * st];
            for (got, want) in e.body.into_iter().zip(eq6) {
                assert!(
                    (got - want).abs() < 1e-12 * (1.0 + rho),
                    "eq. 6: {got} vs {want}"
                );
            }
            angles.push((e.rho_e, e.theta_e, e.psi_e));
        }
        let ((rp, tp, pp), (rm, tm, pm)) = (angles[0], angles[1]);
        assert!((rp - rm).abs() < 1e-12 && (tp + tm).abs() < 1e-12);
        let shift = (pp - pm).rem_euclid(2.0 * PI);
        assert!((shift - PI).abs() < 1e-12, "psi shifted by {shift}, not pi");
    }
}

/// Where the ratios of section 3 are undefined they take atan2's values: at the target all four
/// are `(sin, cos) = (0, 1)`; with the target straight above or below in the body frame,
/// `theta_e = +-pi/2` (sin +-1, cos 0) and psi's pair is `(0, 1)`.
#[test]
fn tracking_errors_at_their_poles_take_atan2s_values() {
    use std::f64::consts::FRAC_PI_2;
    let eta = [3.0, -2.0, -5.0, 0.0, 0.7];
    let at_target = tracking_errors(&eta, &[3.0, -2.0, -5.0], Convention::Paper);
    assert_eq!(at_target.rho_e, 0.0);
    assert_eq!((at_target.theta_e, at_target.psi_e), (0.0, 0.0));
    let trig = |e: &auvmc::model::TrackingErrors<f64>| {
        [e.sin_theta_e, e.cos_theta_e, e.sin_psi_e, e.cos_psi_e]
    };
    assert_eq!(trig(&at_target), [0.0, 1.0, 0.0, 1.0]);
    // Level vehicle (theta = 0): the body z axis is the earth's, so a target 4 m above the vehicle
    // (z_d = z - 4, z down) gives z_e = +4 in the paper's convention, -4 in the mirrored one.
    for (conv, sign) in [(Convention::Paper, 1.0), (Convention::Mirrored, -1.0)] {
        let e = tracking_errors(&eta, &[3.0, -2.0, -9.0], conv);
        assert_eq!(e.body, [0.0, 0.0, 4.0 * sign]);
        assert_eq!(e.rho_e, 4.0);
        assert_eq!((e.theta_e, e.psi_e), (FRAC_PI_2 * sign, 0.0));
        assert_eq!(trig(&e), [sign, 0.0, 0.0, 1.0]);
    }
}
