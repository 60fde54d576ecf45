//! The plant and everything the plant and the controller see: vehicle parameters, reference
//! trajectories, disturbances, funnels and the error kinematics.

pub mod disturbance;
pub mod errors;
pub mod funnel;
pub mod reference;
pub mod six_dof;
pub mod vehicle;

pub use disturbance::{Disturbance, DisturbanceChannel, GaussMarkov};
pub use errors::{error_kinematics, tracking_errors, Convention, ErrorKinematics, TrackingErrors};
pub use funnel::{Funnel, Funnels};
pub use reference::{Reference, Signal, Sine, MAX_SINES};
pub use vehicle::{Sign, Vehicle, VehicleField, VEHICLE_FIELDS, VEHICLE_N, VEHICLE_PARAMS};

/// `sin` and `cos` of the pitch and yaw angles, computed once per evaluation and shared by the
/// kinematics, the errors and the plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude<T> {
    pub sth: T,
    pub cth: T,
    pub sps: T,
    pub cps: T,
}

impl<T: crate::Num> Attitude<T> {
    #[inline]
    pub fn of(theta: T, psi: T) -> Self {
        let (sth, cth) = theta.sin_cos();
        let (sps, cps) = psi.sin_cos();
        Attitude { sth, cth, sps, cps }
    }
}
