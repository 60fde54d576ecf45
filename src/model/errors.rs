//! Tracking errors (eqs. 3-6) and their kinematics `zdot = g c + R`
//! (docs/model.md#3-tracking-errors-and-sign-convention, docs/model.md#4-error-kinematics).

use crate::Num;

/// Which way the error vector points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Convention {
    /// The paper's: error = vehicle minus target. `psi_e = theta_e = 0` puts the target dead
    /// astern, so the controller drives the vehicle backwards (u < 0) onto the path.
    #[default]
    Paper,
    /// Error = target minus vehicle: `psi_e = theta_e = 0` puts the target dead ahead. Its
    /// kinematics are the paper's with the translational velocities `(u, v, w)` and the target
    /// velocity negated (the rotational terms are linear in the error vector and keep their form).
    Mirrored,
}

impl Convention {
    /// `+1` for the paper's convention, `-1` for the mirrored one.
    #[inline]
    pub fn sign<T: Num>(self) -> T {
        match self {
            Convention::Paper => T::one(),
            Convention::Mirrored => -T::one(),
        }
    }
}

/// The tracking errors of one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingErrors<T> {
    /// Body-frame error vector `(xe, ye, ze)` [m].
    pub body: [T; 3],
    /// Distance `rho_e` [m].
    pub rho_e: T,
    /// Elevation `theta_e` [rad].
    pub theta_e: T,
    /// Azimuth `psi_e` [rad].
    pub psi_e: T,
    /// `sin` and `cos` of `theta_e` and `psi_e`, from the error vector itself (ratios of its
    /// components: no further transcendental).
    pub sin_theta_e: T,
    pub cos_theta_e: T,
    pub sin_psi_e: T,
    pub cos_psi_e: T,
}

impl<T: Num> TrackingErrors<T> {
    /// The errors `(rho_e, theta_e, psi_e)` as the three controlled channels.
    pub fn channels(&self) -> [T; 3] {
        [self.rho_e, self.theta_e, self.psi_e]
    }
}

/// The errors of pose `eta = (x, y, z, theta, psi)` against target position `pd` (eq. 3).
#[inline]
pub fn tracking_errors<T: Num>(eta: &[T; 5], pd: &[T; 3], conv: Convention) -> TrackingErrors<T> {
    tracking_errors_at(eta, &super::Attitude::of(eta[3], eta[4]), pd, conv)
}

/// [`tracking_errors`] with the attitude's sines and cosines already known.
#[inline]
pub fn tracking_errors_at<T: Num>(
    eta: &[T; 5],
    att: &super::Attitude<T>,
    pd: &[T; 3],
    conv: Convention,
) -> TrackingErrors<T> {
    let s: T = conv.sign();
    let [x, y, z, _, _] = *eta;
    let (dx, dy, dz) = ((x - pd[0]) * s, (y - pd[1]) * s, (z - pd[2]) * s);
    let super::Attitude { sth, cth, sps, cps } = *att;
    // Earth-to-body rotation of the 5-DOF vehicle (roll = 0):
    // [cth cps, cth sps, -sth; -sps, cps, 0; sth cps, sth sps, cth] (dx, dy, dz).
    let xe = cth * cps * dx + cth * sps * dy - sth * dz;
    let ye = -sps * dx + cps * dy;
    let ze = sth * cps * dx + sth * sps * dy + cth * dz;
    let horiz = (xe * xe + ye * ye).sqrt();
    let rho = (xe * xe + ye * ye + ze * ze).sqrt();
    // atan2(0, 0) = 0: the same angles' sine 0 and cosine 1 where the ratios are undefined.
    let (zero, one) = (T::zero(), T::one());
    let rho_pos = rho.gt(zero);
    let horiz_pos = horiz.gt(zero);
    let sin_theta_e = T::select(rho_pos, ze / rho, zero);
    let cos_theta_e = T::select(rho_pos, horiz / rho, one);
    let sin_psi_e = T::select(horiz_pos, ye / horiz, zero);
    let cos_psi_e = T::select(horiz_pos, xe / horiz, one);
    TrackingErrors {
        body: [xe, ye, ze],
        rho_e: rho,
        theta_e: ze.atan2(horiz),
        psi_e: ye.atan2(xe),
        sin_theta_e,
        cos_theta_e,
        sin_psi_e,
        cos_psi_e,
    }
}

/// `(g, R)` of the three channels: `zdot_j = g_j c_j + R_j` with `c = (u, q, r)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorKinematics<T> {
    pub g: [T; 3],
    pub r: [T; 3],
}

/// The error kinematics of docs/model.md#4-error-kinematics at pose `eta`, velocities `nu`,
/// target velocity `pd_dot` [m/s] and current errors `err`.
#[inline]
pub fn error_kinematics<T: Num>(
    eta: &[T; 5],
    nu: &[T; 5],
    pd_dot: &[T; 3],
    err: &TrackingErrors<T>,
    conv: Convention,
) -> ErrorKinematics<T> {
    error_kinematics_at(&super::Attitude::of(eta[3], eta[4]), nu, pd_dot, err, conv)
}

/// [`error_kinematics`] with the attitude's sines and cosines already known.
#[inline]
pub fn error_kinematics_at<T: Num>(
    att: &super::Attitude<T>,
    nu: &[T; 5],
    pd_dot: &[T; 3],
    err: &TrackingErrors<T>,
    conv: Convention,
) -> ErrorKinematics<T> {
    let s: T = conv.sign();
    let (u, v, w, q, r) = (s * nu[0], s * nu[1], s * nu[2], nu[3], nu[4]);
    let (xdd, ydd, zdd) = (s * pd_dot[0], s * pd_dot[1], s * pd_dot[2]);
    let super::Attitude { sth, cth, sps, cps } = *att;
    let tth = sth / cth;
    // Target velocity in the body frame, with the paper's sign grouping.
    let tx = -xdd * cth * cps - ydd * cth * sps + zdd * sth;
    let ty = xdd * sps - ydd * cps;
    let tz = -xdd * sth * cps - ydd * sth * sps - zdd * cth;
    let (s_te, c_te) = (err.sin_theta_e, err.cos_theta_e);
    let (s_pe, c_pe) = (err.sin_psi_e, err.cos_psi_e);
    let rho = err.rho_e;

    let g_rho = s * c_te * c_pe;
    let r_rho = v * c_te * s_pe + w * s_te + c_te * c_pe * tx + c_te * s_pe * ty + s_te * tz;

    let g_th = c_pe;
    let r_th =
        r * tth * s_pe + (c_te * (w + tz) - s_te * c_pe * (u + tx) - s_te * s_pe * (v + ty)) / rho;

    let t_te = s_te / c_te;
    let g_ps = -(T::one() + tth * t_te * c_pe);
    let r_ps = q * t_te * s_pe + ((v + ty) * c_pe - (u + tx) * s_pe) / (rho * c_te);

    ErrorKinematics {
        g: [g_rho, g_th, g_ps],
        r: [r_rho, r_th, r_ps],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_initial_errors() {
        use std::f64::consts::PI;
        let eta = [15.0, 10.0, -5.0, -PI / 10.0, -PI / 7.0];
        let pd = [5.0, 5.0, -10.0];
        let e = tracking_errors(&eta, &pd, Convention::Paper);
        assert!((e.rho_e - 12.247).abs() < 1e-3, "{}", e.rho_e);
        assert!((e.theta_e - 0.218).abs() < 1e-3, "{}", e.theta_e);
        assert!((e.psi_e - 0.832).abs() < 1e-3, "{}", e.psi_e);
        let m = tracking_errors(&eta, &pd, Convention::Mirrored);
        assert!((m.rho_e - e.rho_e).abs() < 1e-12);
        assert!((m.theta_e + e.theta_e).abs() < 1e-12);
    }
}
