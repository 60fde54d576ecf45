//! The underactuated 5-DOF AUV of the paper (eqs. 1-2; MODEL.md section 1).

use crate::{Num, Real};

/// Rigid-body and hydrodynamic parameters of the vehicle.
///
/// Units: `m11, m22, m33` in kg (mass plus added mass in surge, sway, heave); `m55, m66` in kg m^2
/// (pitch and yaw inertia plus added inertia); `d11, d22, d33` in kg/s (linear damping); `d55, d66`
/// in kg m^2/s; `rho_g_gml` in N m (the metacentric restoring moment coefficient rho g nabla GM_L).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Vehicle<T = f64> {
    pub m11: T,
    pub m22: T,
    pub m33: T,
    pub m55: T,
    pub m66: T,
    pub d11: T,
    pub d22: T,
    pub d33: T,
    pub d55: T,
    pub d66: T,
    pub rho_g_gml: T,
}

/// Names of the vehicle parameters in field order (the order of [`Vehicle::to_array`]).
pub const VEHICLE_PARAMS: [&str; 11] = [
    "m11",
    "m22",
    "m33",
    "m55",
    "m66",
    "d11",
    "d22",
    "d33",
    "d55",
    "d66",
    "rho_g_gml",
];

impl Vehicle<f64> {
    /// The paper's vehicle (section III).
    pub const PAPER: Vehicle<f64> = Vehicle {
        m11: 25.0,
        m22: 17.5,
        m33: 30.0,
        m55: 22.5,
        m66: 15.0,
        d11: 30.0,
        d22: 30.0,
        d33: 30.0,
        d55: 20.0,
        d66: 20.0,
        rho_g_gml: 5.0,
    };
}

impl Default for Vehicle<f64> {
    fn default() -> Self {
        Self::PAPER
    }
}

impl<T: Copy> Vehicle<T> {
    /// The parameters in the order of [`VEHICLE_PARAMS`].
    pub fn to_array(&self) -> [T; 11] {
        [
            self.m11,
            self.m22,
            self.m33,
            self.m55,
            self.m66,
            self.d11,
            self.d22,
            self.d33,
            self.d55,
            self.d66,
            self.rho_g_gml,
        ]
    }

    /// The inverse of [`Vehicle::to_array`].
    pub fn from_array(a: [T; 11]) -> Self {
        Vehicle {
            m11: a[0],
            m22: a[1],
            m33: a[2],
            m55: a[3],
            m66: a[4],
            d11: a[5],
            d22: a[6],
            d33: a[7],
            d55: a[8],
            d66: a[9],
            rho_g_gml: a[10],
        }
    }
}

impl<T: Real> Vehicle<T> {
    /// Every parameter splatted to the lanes of `L`.
    pub fn splat<L: Num<Scalar = T>>(&self) -> Vehicle<L> {
        Vehicle::from_array(self.to_array().map(L::splat))
    }

    /// The same parameters in another float type.
    pub fn cast<U: Real>(&self) -> Vehicle<U> {
        Vehicle::from_array(self.to_array().map(|x| U::c(x.to_f64())))
    }
}

impl<T: Num> Vehicle<T> {
    /// Nominal drift of the three actuated velocity equations `(f_u, f_q, f_r)`: everything in
    /// `udot, qdot, rdot` but the input and the disturbance (MODEL.md section 4). Units m/s^2 and
    /// rad/s^2.
    pub fn drift_actuated(&self, theta: T, nu: &[T; 5]) -> [T; 3] {
        self.drift_actuated_at(theta.sin(), nu)
    }

    /// [`Vehicle::drift_actuated`] with `sin(theta)` already known.
    #[inline]
    pub fn drift_actuated_at(&self, sin_theta: T, nu: &[T; 5]) -> [T; 3] {
        let [u, v, w, q, r] = *nu;
        let f_u =
            self.m22 / self.m11 * v * r - self.m33 / self.m11 * w * q - self.d11 / self.m11 * u;
        let f_q = (self.m33 - self.m11) / self.m55 * u * w
            - self.d55 / self.m55 * q
            - self.rho_g_gml / self.m55 * sin_theta;
        let f_r = (self.m11 - self.m22) / self.m66 * u * v - self.d66 / self.m66 * r;
        [f_u, f_q, f_r]
    }

    /// Inertia of the actuated channels `(m11, m55, m66)`.
    pub fn inertia_actuated(&self) -> [T; 3] {
        [self.m11, self.m55, self.m66]
    }

    /// The plant: `(eta_dot, nu_dot)` for pose `eta = (x, y, z, theta, psi)` [m, m, m, rad, rad],
    /// body velocities `nu = (u, v, w, q, r)` [m/s, m/s, m/s, rad/s, rad/s], inputs
    /// `tau = (tau_u [N], tau_q [N m], tau_r [N m])` and disturbance accelerations
    /// `d = (d_u, d_v, d_w, d_q, d_r)` [m/s^2, rad/s^2].
    pub fn derivatives(
        &self,
        eta: &[T; 5],
        nu: &[T; 5],
        tau: &[T; 3],
        d: &[T; 5],
    ) -> ([T; 5], [T; 5]) {
        self.derivatives_at(&super::Attitude::of(eta[3], eta[4]), nu, tau, d)
    }

    /// [`Vehicle::derivatives`] with the attitude's sines and cosines already known.
    #[inline]
    pub fn derivatives_at(
        &self,
        att: &super::Attitude<T>,
        nu: &[T; 5],
        tau: &[T; 3],
        d: &[T; 5],
    ) -> ([T; 5], [T; 5]) {
        let [u, v, w, q, r] = *nu;
        let super::Attitude { sth, cth, sps, cps } = *att;
        let eta_dot = [
            u * cps * cth - v * sps + w * sth * cps,
            u * sps * cth + v * cps + w * sth * sps,
            -u * sth + w * cth,
            q,
            r / cth,
        ];
        let [f_u, f_q, f_r] = self.drift_actuated_at(sth, nu);
        let nu_dot = [
            f_u + tau[0] / self.m11 + d[0],
            -self.m11 / self.m22 * u * r - self.d22 / self.m22 * v + d[1],
            self.m11 / self.m33 * u * q - self.d33 / self.m33 * w + d[2],
            f_q + tau[1] / self.m55 + d[3],
            f_r + tau[2] / self.m66 + d[4],
        ];
        (eta_dot, nu_dot)
    }
}
