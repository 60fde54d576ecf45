//! The loop a vehicle at sea has (docs/model.md#14-the-loop-at-sea): actuator limits, rate limits
//! and lags ([`actuator`]), a sampled controller with zero-order hold and a computation delay, the
//! sensors the controller reads instead of the true state ([`sensor`]) and an earth-fixed water
//! current ([`current`]). Every part is optional; with none of them the loop is the paper's ideal
//! one and the results are exactly those of the ideal loop.
//!
//! What may differ per sample (and so be drawn in `[uncertainty]`) is one flat list of parameters,
//! [`SeaParams`], declared once by [`sea_fields!`]; what fixes the loop's schedule (the control
//! rate, the delay, the sensors' update rates) is the same for every sample of a study:
//! [`Schedule`].

pub mod actuator;
pub mod current;
pub mod sensor;

use crate::{Num, Real};

/// The per-sample parameters of the loop at sea, the one list:
/// `field: "study.key", "unit", default, low, high, open_low, "meaning";` in field order. The
/// study key is also the quantity's name in `[uncertainty]`; `low ..= high` is the key's range
/// (`open_low`: the low end itself excluded). Every CPU-side spelling of the fields is generated
/// from it: [`SeaParams`], [`SEA_FIELDS`], [`SeaParams::to_array`] / [`SeaParams::from_array`] and
/// the quantities of the study catalogue; `sea_fields!(my_macro)` calls
/// `my_macro! { field: "key", "unit", default, low, high, open_low, "..."; ... }` for a generator
/// (the GPU layout) that needs the fields as tokens.
#[macro_export]
macro_rules! sea_fields {
    ($callback:ident) => {
        $callback! {
            u_min: "actuators.tau_u.min", "N", f64::NEG_INFINITY, f64::NEG_INFINITY, 0.0, false, "lowest surge force delivered (astern; at most 0, so that 0 can be delivered)";
            u_max: "actuators.tau_u.max", "N", f64::INFINITY, 0.0, f64::INFINITY, false, "highest surge force delivered (ahead; at least 0)";
            u_rate: "actuators.tau_u.rate_per_s", "N/s", f64::INFINITY, 0.0, f64::INFINITY, true, "largest change of the surge force per second (inf: none)";
            u_lag_s: "actuators.tau_u.lag_s", "s", 0.0, 0.0, f64::INFINITY, false, "time constant of the surge actuator's first-order lag (0: none)";
            u_fin_speed_mps: "actuators.tau_u.fin_speed_mps", "m/s", 0.0, 0.0, f64::INFINITY, false, "surge speed at and above which the full limits hold; below, they scale with (u/fin_speed)^2 (0: constant limits)";
            u_fin_floor: "actuators.tau_u.fin_floor", "1", 0.0, 0.0, 1.0, false, "fraction of the limits left at rest when fin_speed_mps > 0";
            q_min: "actuators.tau_q.min", "N m", f64::NEG_INFINITY, f64::NEG_INFINITY, 0.0, false, "lowest pitch moment delivered (at most 0)";
            q_max: "actuators.tau_q.max", "N m", f64::INFINITY, 0.0, f64::INFINITY, false, "highest pitch moment delivered (at least 0)";
            q_rate: "actuators.tau_q.rate_per_s", "N m/s", f64::INFINITY, 0.0, f64::INFINITY, true, "largest change of the pitch moment per second (inf: none)";
            q_lag_s: "actuators.tau_q.lag_s", "s", 0.0, 0.0, f64::INFINITY, false, "time constant of the pitch actuator's first-order lag (0: none)";
            q_fin_speed_mps: "actuators.tau_q.fin_speed_mps", "m/s", 0.0, 0.0, f64::INFINITY, false, "surge speed at and above which the full pitch limits hold (0: constant limits)";
            q_fin_floor: "actuators.tau_q.fin_floor", "1", 0.0, 0.0, 1.0, false, "fraction of the pitch limits left at rest when fin_speed_mps > 0";
            r_min: "actuators.tau_r.min", "N m", f64::NEG_INFINITY, f64::NEG_INFINITY, 0.0, false, "lowest yaw moment delivered (at most 0)";
            r_max: "actuators.tau_r.max", "N m", f64::INFINITY, 0.0, f64::INFINITY, false, "highest yaw moment delivered (at least 0)";
            r_rate: "actuators.tau_r.rate_per_s", "N m/s", f64::INFINITY, 0.0, f64::INFINITY, true, "largest change of the yaw moment per second (inf: none)";
            r_lag_s: "actuators.tau_r.lag_s", "s", 0.0, 0.0, f64::INFINITY, false, "time constant of the yaw actuator's first-order lag (0: none)";
            r_fin_speed_mps: "actuators.tau_r.fin_speed_mps", "m/s", 0.0, 0.0, f64::INFINITY, false, "surge speed at and above which the full yaw limits hold (0: constant limits)";
            r_fin_floor: "actuators.tau_r.fin_floor", "1", 0.0, 0.0, 1.0, false, "fraction of the yaw limits left at rest when fin_speed_mps > 0";
            pos_sigma: "sensors.position.sigma_m", "m", 0.0, 0.0, f64::INFINITY, false, "white noise of the horizontal position fix (x, y)";
            pos_bias_sigma: "sensors.position.bias_sigma_m", "m", 0.0, 0.0, f64::INFINITY, false, "stationary sigma of the Gauss-Markov position error";
            pos_bias_tau_s: "sensors.position.bias_tau_s", "s", 100.0, 0.0, f64::INFINITY, true, "correlation time of the Gauss-Markov position error";
            depth_sigma: "sensors.depth.sigma_m", "m", 0.0, 0.0, f64::INFINITY, false, "white noise of the depth (z)";
            depth_bias_sigma: "sensors.depth.bias_sigma_m", "m", 0.0, 0.0, f64::INFINITY, false, "stationary sigma of the Gauss-Markov depth error";
            depth_bias_tau_s: "sensors.depth.bias_tau_s", "s", 100.0, 0.0, f64::INFINITY, true, "correlation time of the Gauss-Markov depth error";
            pitch_sigma: "sensors.pitch.sigma_rad", "rad", 0.0, 0.0, f64::INFINITY, false, "white noise of the pitch angle";
            pitch_bias_sigma: "sensors.pitch.bias_sigma_rad", "rad", 0.0, 0.0, f64::INFINITY, false, "stationary sigma of the Gauss-Markov pitch error";
            pitch_bias_tau_s: "sensors.pitch.bias_tau_s", "s", 100.0, 0.0, f64::INFINITY, true, "correlation time of the Gauss-Markov pitch error";
            heading_sigma: "sensors.heading.sigma_rad", "rad", 0.0, 0.0, f64::INFINITY, false, "white noise of the heading";
            heading_bias_sigma: "sensors.heading.bias_sigma_rad", "rad", 0.0, 0.0, f64::INFINITY, false, "stationary sigma of the Gauss-Markov heading bias";
            heading_bias_tau_s: "sensors.heading.bias_tau_s", "s", 100.0, 0.0, f64::INFINITY, true, "correlation time of the Gauss-Markov heading bias";
            vel_sigma: "sensors.velocity.sigma_mps", "m/s", 0.0, 0.0, f64::INFINITY, false, "white noise of each body velocity (u, v, w; DVL-like)";
            vel_bias_sigma: "sensors.velocity.bias_sigma_mps", "m/s", 0.0, 0.0, f64::INFINITY, false, "stationary sigma of the Gauss-Markov velocity bias";
            vel_bias_tau_s: "sensors.velocity.bias_tau_s", "s", 100.0, 0.0, f64::INFINITY, true, "correlation time of the Gauss-Markov velocity bias";
            vel_scale_sigma: "sensors.velocity.scale_sigma", "1", 0.0, 0.0, 0.5, false, "sigma of the per-run scale-factor error of the velocities (one factor for u, v, w)";
            rates_sigma: "sensors.rates.sigma_radps", "rad/s", 0.0, 0.0, f64::INFINITY, false, "white noise of each angular rate (q, r; gyro-like)";
            rates_bias_sigma: "sensors.rates.bias_sigma_radps", "rad/s", 0.0, 0.0, f64::INFINITY, false, "stationary sigma of the Gauss-Markov gyro bias";
            rates_bias_tau_s: "sensors.rates.bias_tau_s", "s", 100.0, 0.0, f64::INFINITY, true, "correlation time of the Gauss-Markov gyro bias";
            current_speed_mps: "current.speed_mps", "m/s", 0.0, 0.0, f64::INFINITY, false, "mean horizontal speed of the water current";
            current_direction_rad: "current.direction_rad", "rad", 0.0, f64::NEG_INFINITY, f64::INFINITY, false, "mean direction the water flows towards, from the x axis towards the y axis";
            current_vertical_mps: "current.vertical_mps", "m/s", 0.0, f64::NEG_INFINITY, f64::INFINITY, false, "vertical velocity of the water along +z";
            current_speed_sigma_mps: "current.speed_gm_sigma_mps", "m/s", 0.0, 0.0, f64::INFINITY, false, "stationary sigma of the Gauss-Markov variation of the speed";
            current_speed_tau_s: "current.speed_gm_tau_s", "s", 60.0, 0.0, f64::INFINITY, true, "correlation time of the speed variation";
            current_direction_sigma_rad: "current.direction_gm_sigma_rad", "rad", 0.0, 0.0, f64::INFINITY, false, "stationary sigma of the Gauss-Markov variation of the direction";
            current_direction_tau_s: "current.direction_gm_tau_s", "s", 60.0, 0.0, f64::INFINITY, true, "correlation time of the direction variation";
        }
    };
}

/// One parameter of the loop at sea.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeaField {
    /// The study key and quantity name (`actuators.tau_u.max`).
    pub key: &'static str,
    pub unit: &'static str,
    /// The value when the study does not say (the ideal loop's).
    pub default: f64,
    /// The range `low ..= high` (`open_low`: `low` itself excluded).
    pub low: f64,
    pub high: f64,
    pub open_low: bool,
    pub doc: &'static str,
}

macro_rules! define_sea {
    ($($f:ident : $key:literal, $unit:literal, $default:expr, $low:expr, $high:expr, $open:literal, $doc:literal;)*) => {
        /// The per-sample parameters of the loop at sea (fields, keys, units and ranges: see
        /// [`SEA_FIELDS`]).
        #[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct SeaParams<T = f64> {
            $(#[doc = concat!("`", $key, "` [", $unit, "]: ", $doc)] pub $f: T,)*
        }

        /// The parameters in field order (the order of [`SeaParams::to_array`]).
        pub const SEA_FIELDS: [SeaField; SEA_N] = [
            $(SeaField { key: $key, unit: $unit, default: $default, low: $low, high: $high, open_low: $open, doc: $doc },)*
        ];

        impl<T: Copy> SeaParams<T> {
            pub fn to_array(&self) -> [T; SEA_N] {
                [$(self.$f),*]
            }

            pub fn from_array(a: [T; SEA_N]) -> Self {
                let [$($f),*] = a;
                SeaParams { $($f),* }
            }
        }
    };
}

/// Number of per-sample parameters of the loop at sea.
pub const SEA_N: usize = 44;

sea_fields!(define_sea);

impl Default for SeaParams<f64> {
    /// The ideal loop: no limits, no lags, perfect sensors, still water.
    fn default() -> Self {
        SeaParams::from_array(SEA_FIELDS.map(|f| f.default))
    }
}

impl<T: Real> SeaParams<T> {
    pub fn cast<U: Real>(&self) -> SeaParams<U> {
        SeaParams::from_array(self.to_array().map(|x| U::c(x.to_f64())))
    }

    pub fn splat<L: Num<Scalar = T>>(&self) -> SeaParams<L> {
        SeaParams::from_array(self.to_array().map(L::splat))
    }
}

/// The index of the parameter with study key `key` in [`SEA_FIELDS`].
pub fn sea_field(key: &str) -> Option<usize> {
    SEA_FIELDS.iter().position(|f| f.key == key)
}

/// Sensor groups, each with its own update rate: which measured-state components each covers.
pub const SENSOR_GROUPS: [&str; 6] = ["position", "depth", "pitch", "heading", "velocity", "rates"];
/// Number of sensor groups.
pub const N_SENSOR_GROUPS: usize = 6;
/// The group of each measured-state component `(x, y, z, theta, psi, u, v, w, q, r)`.
pub const SENSOR_GROUP_OF: [usize; 10] = [0, 0, 1, 2, 3, 4, 4, 4, 5, 5];
/// The most samples of computation delay.
pub const MAX_DELAY_SAMPLES: u32 = 4;

/// What fixes the loop's schedule, the same for every sample of a study. All in plant steps `dt`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct Schedule {
    /// Plant steps per control sample; 0: the controller is continuous (evaluated at every RK4
    /// stage, the paper's).
    pub sample_steps: u32,
    /// Computation delay [control samples]: the command computed at sample `s` acts from sample
    /// `s + delay`.
    pub delay_samples: u32,
    /// Plant steps between updates of each sensor group ([`SENSOR_GROUPS`]); 0: the controller
    /// reads the true value.
    pub sensor_steps: [u32; N_SENSOR_GROUPS],
    /// Whether the study has `[actuators]` (the command goes through limits, rate limits, lags).
    pub actuators: bool,
    /// Whether the study has `[current]`.
    pub current: bool,
}

impl Schedule {
    /// Whether the controller is sampled.
    pub fn sampled(&self) -> bool {
        self.sample_steps > 0
    }

    /// Whether any sensor stands between the plant and the controller.
    pub fn sensors(&self) -> bool {
        self.sensor_steps.iter().any(|&n| n > 0)
    }
}
