//! The plant and everything the plant and the controller see: vehicle parameters, reference
//! trajectories, disturbances, funnels and the error kinematics.

pub mod disturbance;
pub mod errors;
pub mod funnel;
pub mod reference;
pub mod vehicle;

pub use disturbance::{Disturbance, DisturbanceChannel, GaussMarkov};
pub use errors::{error_kinematics, tracking_errors, Convention, ErrorKinematics, TrackingErrors};
pub use funnel::{Funnel, Funnels};
pub use reference::{Reference, Signal, Sine, MAX_SINES};
pub use vehicle::{Vehicle, VEHICLE_PARAMS};
