//! The underactuated 5-DOF AUV of the paper (eqs. 1-2; docs/model.md#1-plant).

use crate::{Num, Real};

/// The vehicle's parameters, the one list: `name: "unit", Sign, "meaning";` in field
/// order. Every CPU-side spelling of the fields is generated from it: the [`Vehicle`] struct,
/// [`VEHICLE_PARAMS`], [`VEHICLE_FIELDS`], [`Vehicle::to_array`] / [`Vehicle::from_array`], the
/// study file's `[vehicle]` table (`study::schema::VehicleSection`) and the units of the
/// `vehicle.*` quantities and their domains. `vehicle_fields!(my_macro)` calls
/// `my_macro! { m11: "kg", Positive, "..."; ... }` (the sign rule a [`Sign`] variant), for a generator (such as the GPU layout) that
/// needs the fields as tokens.
#[macro_export]
macro_rules! vehicle_fields {
    ($callback:ident) => {
        $callback! {
            m11: "kg", Positive, "mass plus added mass in surge";
            m22: "kg", Positive, "mass plus added mass in sway";
            m33: "kg", Positive, "mass plus added mass in heave";
            m55: "kg m²", Positive, "pitch inertia plus added inertia";
            m66: "kg m²", Positive, "yaw inertia plus added inertia";
            d11: "kg/s", Positive, "linear damping in surge";
            d22: "kg/s", Positive, "linear damping in sway";
            d33: "kg/s", Positive, "linear damping in heave";
            d55: "kg m²/s", Positive, "linear damping in pitch";
            d66: "kg m²/s", Positive, "linear damping in yaw";
            rho_g_gml: "N m", Any, "metacentric restoring moment coefficient rho g nabla GM_L (may be negative)";
            d11q: "kg/m", NonNegative, "quadratic damping in surge, on |u| u (0: none; the controllers do not know it)";
            d22q: "kg/m", NonNegative, "quadratic damping in sway, on |v| v (0: none)";
            d33q: "kg/m", NonNegative, "quadratic damping in heave, on |w| w (0: none)";
            d55q: "kg m²", NonNegative, "quadratic damping in pitch, on |q| q (0: none; the controllers do not know it)";
            d66q: "kg m²", NonNegative, "quadratic damping in yaw, on |r| r (0: none; the controllers do not know it)";
            y_uv: "kg/m", Any, "sway force on u v beyond the added-mass terms: body and fin lift, Y_uv (0: none; the controllers do not know it)";
            y_ur: "kg", Any, "sway force on u r beyond the added-mass terms: fin lift, Y_ur (0: none)";
            z_uw: "kg/m", Any, "heave force on u w beyond the added-mass terms: body and fin lift, Z_uw (0: none)";
            z_uq: "kg", Any, "heave force on u q beyond the added-mass terms: fin lift, Z_uq (0: none)";
            m_uw: "kg", Any, "pitch moment on u w beyond the Munk moment: body and fin lift, M_uw (0: none; the controllers do not know it)";
            m_uq: "kg m", Any, "pitch moment on u q beyond the added-mass terms: fin lift, M_uq (0: none)";
            n_uv: "kg", Any, "yaw moment on u v beyond the Munk moment: body and fin lift, N_uv (0: none; the controllers do not know it)";
            n_ur: "kg m", Any, "yaw moment on u r beyond the added-mass terms: fin lift, N_ur (0: none)";
        }
    };
}

/// One vehicle parameter: its field name, unit and meaning.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VehicleField {
    pub name: &'static str,
    pub unit: &'static str,
    /// The values the parameter may take (besides being finite).
    pub sign: Sign,
    pub doc: &'static str,
}

/// The sign rule of a vehicle parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sign {
    /// `> 0`: masses, inertias, linear damping.
    Positive,
    /// `>= 0`: the quadratic damping terms (0: the term is absent).
    NonNegative,
    /// Any finite value: the metacentric coefficient (an unstable metacentre is a physical
    /// possibility) and the lift coefficients (their signs are the body's and the fins').
    Any,
}

macro_rules! define_vehicle {
    ($($f:ident : $unit:literal, $sign:ident, $doc:literal;)*) => {
        /// Rigid-body and hydrodynamic parameters of the vehicle (fields and units: see
        /// [`VEHICLE_FIELDS`]).
        #[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct Vehicle<T = f64> {
            $(#[doc = concat!($doc, " [", $unit, "]")] pub $f: T,)*
        }

        /// The vehicle parameters in field order (the order of [`Vehicle::to_array`]).
        pub const VEHICLE_FIELDS: [VehicleField; VEHICLE_N] = [
            $(VehicleField { name: stringify!($f), unit: $unit, sign: Sign::$sign, doc: $doc },)*
        ];

        /// Names of the vehicle parameters in field order (the order of [`Vehicle::to_array`]).
        pub const VEHICLE_PARAMS: [&str; VEHICLE_N] = [$(stringify!($f)),*];

        impl<T: Copy> Vehicle<T> {
            /// The parameters in the order of [`VEHICLE_PARAMS`].
            pub fn to_array(&self) -> [T; VEHICLE_N] {
                [$(self.$f),*]
            }

            /// The inverse of [`Vehicle::to_array`].
            pub fn from_array(a: [T; VEHICLE_N]) -> Self {
                let [$($f),*] = a;
                Vehicle { $($f),* }
            }
        }
    };
}

/// Number of vehicle parameters.
pub const VEHICLE_N: usize = 24;

vehicle_fields!(define_vehicle);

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
        d11q: 0.0,
        d22q: 0.0,
        d33q: 0.0,
        d55q: 0.0,
        d66q: 0.0,
        y_uv: 0.0,
        y_ur: 0.0,
        z_uw: 0.0,
        z_uq: 0.0,
        m_uw: 0.0,
        m_uq: 0.0,
        n_uv: 0.0,
        n_ur: 0.0,
    };
}

impl Default for Vehicle<f64> {
    fn default() -> Self {
        Self::PAPER
    }
}

impl<T: Real> Vehicle<T> {
    /// Every parameter splatted to the lanes of `L`.
    pub fn splat<L: Num<Scalar = T>>(&self) -> Vehicle<L> {
        Vehicle::from_array(self.to_array().map(L::splat))
    }

    /// Whether a lift coefficient (`y_uv` .. `n_ur`) is not 0.
    pub fn has_lift(&self) -> bool {
        [
            self.y_uv, self.y_ur, self.z_uw, self.z_uq, self.m_uw, self.m_uq, self.n_uv, self.n_ur,
        ]
        .iter()
        .any(|&c| c.to_f64() != 0.0)
    }

    /// The same parameters in another float type.
    pub fn cast<U: Real>(&self) -> Vehicle<U> {
        Vehicle::from_array(self.to_array().map(|x| U::c(x.to_f64())))
    }
}

impl<T: Num> Vehicle<T> {
    /// Nominal drift of the three actuated velocity equations `(f_u, f_q, f_r)`: everything in
    /// `udot, qdot, rdot` but the input and the disturbance (docs/model.md#1-plant). Units m/s^2
    /// and rad/s^2.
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
        // The plant's drift: the nominal drift's form with the lift terms (absent from the
        // controllers' drift, docs/model.md#1-plant) folded into its coefficients, and the
        // quadratic damping joining the input or the linear damping under its division (as the
        // shader, where a division more costs registers). With the coefficients 0 every
        // operation's result is the linear plant's, bit for bit (`x + 0 = x`, `d - 0 u = d`).
        let f_u =
            self.m22 / self.m11 * v * r - self.m33 / self.m11 * w * q - self.d11 / self.m11 * u;
        let f_q = (self.m33 - self.m11 + self.m_uw) / self.m55 * u * w
            - (self.d55 - self.m_uq * u) / self.m55 * q
            - self.rho_g_gml / self.m55 * sth;
        let f_r = (self.m11 - self.m22 + self.n_uv) / self.m66 * u * v
            - (self.d66 - self.n_ur * u) / self.m66 * r;
        let nu_dot = [
            f_u + (tau[0] - self.d11q * u.abs() * u) / self.m11 + d[0],
            -(self.m11 - self.y_ur) / self.m22 * u * r
                - (self.d22 + self.d22q * v.abs() - self.y_uv * u) / self.m22 * v
                + d[1],
            (self.m11 + self.z_uq) / self.m33 * u * q
                - (self.d33 + self.d33q * w.abs() - self.z_uw * u) / self.m33 * w
                + d[2],
            f_q + (tau[1] - self.d55q * q.abs() * q) / self.m55 + d[3],
            f_r + (tau[2] - self.d66q * r.abs() * r) / self.m66 + d[4],
        ];
        (eta_dot, nu_dot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generated lists agree with the struct: the serialised field names are
    /// `VEHICLE_PARAMS` in order, each holding its `to_array` entry, and `from_array` inverts it.
    #[test]
    fn field_list_matches_the_struct() {
        let a: [f64; VEHICLE_N] = std::array::from_fn(|i| 1.0 + i as f64);
        let v = Vehicle::from_array(a);
        assert_eq!(v.to_array(), a);
        let json = serde_json::to_value(v).unwrap();
        let obj = json.as_object().unwrap();
        assert_eq!(obj.len(), VEHICLE_N);
        for (i, f) in VEHICLE_FIELDS.iter().enumerate() {
            assert_eq!(VEHICLE_PARAMS[i], f.name);
            assert_eq!(obj[f.name].as_f64(), Some(a[i]), "{}", f.name);
            assert!(!f.unit.is_empty() && !f.doc.is_empty());
            // Only the metacentric and lift coefficients may be negative; the quadratic terms may be zero.
            let want = match f.name {
                "rho_g_gml" => Sign::Any,
                n if n.contains('_') => Sign::Any,
                n if n.ends_with('q') => Sign::NonNegative,
                _ => Sign::Positive,
            };
            assert_eq!(f.sign, want, "{}", f.name);
        }
        assert_eq!(v.m11, 1.0);
        assert_eq!(v.rho_g_gml, 11.0);
    }
}
