//! The catalogue of quantities that may be uncertain: every plant parameter, every initial-state
//! component and every disturbance parameter, each with a fixed name and a fixed catalogue id.
//!
//! The id keys the random numbers of the quantity (`rng::words(seed, Stream::Sampler, sample, id)`
//! and its Latin-hypercube permutation), so a quantity's draws do not change when other quantities
//! are made uncertain or certain.

use crate::model::disturbance::{CHANNEL_NAMES, DISTURBANCE_CHANNELS};
use crate::model::{Disturbance, Sign, Vehicle, MAX_SINES, VEHICLE_FIELDS, VEHICLE_PARAMS};
use crate::sea::{SeaParams, SEA_FIELDS, SEA_N};
use crate::sim::{Instance, Limits};

/// Names of the initial-state components: pose `(x, y, z, theta, psi)`, then velocities
/// `(u, v, w, q, r)`.
pub const INITIAL_NAMES: [&str; 10] = ["x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r"];
/// Units of the initial-state components, in the order of [`INITIAL_NAMES`].
pub const INITIAL_UNITS: [&str; 10] = [
    "m", "m", "m", "rad", "rad", "m/s", "m/s", "m/s", "rad/s", "rad/s",
];

/// The unit of the quantity named `name` (`""` for a name not in the catalogue).
pub fn quantity_unit(name: &str) -> &'static str {
    QuantityRef::parse(name).map_or("", |q| q.unit())
}

const SINE_FIELDS: [&str; 3] = ["amp", "freq", "phase"];

/// First id of the initial state and of the disturbance; disturbance channel `c` starts at
/// `DIST_BASE + c * DIST_STRIDE`.
const INITIAL_BASE: u32 = 16;
const DIST_BASE: u32 = 32;
const DIST_STRIDE: u32 = 64;
/// First id of the loop-at-sea parameters (after the five disturbance channels).
const SEA_BASE: u32 = 512;
/// The vehicle parameters past the first [`VEHICLE_IDS_LOW`] (the lift coefficients, added after
/// the ids of the others were fixed) have ids from here: an id keys a quantity's random numbers,
/// so the ids of the existing quantities, and every study's draws, stay as they were.
const VEHICLE_EXTRA_BASE: u32 = 1024;
/// Vehicle parameters with ids `0..VEHICLE_IDS_LOW` (below `INITIAL_BASE`).
const VEHICLE_IDS_LOW: usize = INITIAL_BASE as usize;

/// Which field of a disturbance channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DistField {
    Bias,
    GmSigma,
    GmTau,
    /// `(sine index, 0 = amp | 1 = freq | 2 = phase)`.
    Sine(usize, usize),
}

/// A quantity of the catalogue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QuantityRef {
    /// Index into [`VEHICLE_PARAMS`].
    Vehicle(usize),
    /// Index into [`INITIAL_NAMES`] (0..5 pose, 5..10 velocity).
    Initial(usize),
    /// Disturbance channel (index into `CHANNEL_NAMES`) and field.
    Disturbance(usize, DistField),
    /// Index into [`SEA_FIELDS`] (`actuators.tau_u.max`, `sensors.heading.sigma_rad`, ...).
    Sea(usize),
    /// A law-file controller's parameter drawn per instance (`controller.<name>.<param>`): not in
    /// the catalogue, since it exists only in a study that has that controller. `slot` indexes
    /// `Instance::law_draw`; `id` ([`law_param_id`]) keys its random numbers.
    Law { slot: u8, id: u32 },
}

/// First id of the law parameters drawn per instance: the ids of the catalogue are all below.
const LAW_ID_BASE: u32 = 1 << 20;

/// The id that keys the random numbers of the drawn law parameter `key`
/// (`controller.<name>.<param>`): an FNV-1a hash of the key above [`LAW_ID_BASE`], so that a
/// parameter's draws depend on its name alone, not on the other quantities of the study.
pub fn law_param_id(key: &str) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    for b in key.bytes() {
        h ^= b as u32;
        h = h.wrapping_mul(0x0100_0193);
    }
    LAW_ID_BASE + h % (u32::MAX - LAW_ID_BASE)
}

impl QuantityRef {
    /// Parses a quantity name such as `vehicle.m11`, `initial.psi`, `disturbance.u.sines.0.amp`.
    pub fn parse(name: &str) -> Option<QuantityRef> {
        if let Some(i) = crate::sea::sea_field(name) {
            return Some(QuantityRef::Sea(i));
        }
        let parts: Vec<&str> = name.split('.').collect();
        match parts.as_slice() {
            ["vehicle", p] => VEHICLE_PARAMS
                .iter()
                .position(|n| n == p)
                .map(QuantityRef::Vehicle),
            ["initial", p] => INITIAL_NAMES
                .iter()
                .position(|n| n == p)
                .map(QuantityRef::Initial),
            ["disturbance", ch, rest @ ..] => {
                let c = CHANNEL_NAMES.iter().position(|n| n == ch)?;
                let field = match rest {
                    ["bias"] => DistField::Bias,
                    ["gm_sigma"] => DistField::GmSigma,
                    ["gm_tau_s"] => DistField::GmTau,
                    ["sines", idx, f] => {
                        let s: usize = idx
                            .parse()
                            .ok()
                            .filter(|&s: &usize| s < MAX_SINES && s.to_string() == *idx)?;
                        DistField::Sine(s, SINE_FIELDS.iter().position(|n| n == f)?)
                    }
                    _ => return None,
                };
                Some(QuantityRef::Disturbance(c, field))
            }
            _ => None,
        }
    }

    pub fn name(&self) -> String {
        match *self {
            QuantityRef::Vehicle(i) => format!("vehicle.{}", VEHICLE_PARAMS[i]),
            QuantityRef::Initial(i) => format!("initial.{}", INITIAL_NAMES[i]),
            QuantityRef::Disturbance(c, f) => {
                let ch = CHANNEL_NAMES[c];
                match f {
                    DistField::Bias => format!("disturbance.{ch}.bias"),
                    DistField::GmSigma => format!("disturbance.{ch}.gm_sigma"),
                    DistField::GmTau => format!("disturbance.{ch}.gm_tau_s"),
                    DistField::Sine(s, k) => {
                        format!("disturbance.{ch}.sines.{s}.{}", SINE_FIELDS[k])
                    }
                }
            }
            QuantityRef::Sea(i) => SEA_FIELDS[i].key.to_string(),
            QuantityRef::Law { slot, .. } => format!("law parameter (draw slot {slot})"),
        }
    }

    /// The quantity's unit (SI, radians; `""` for none): the vehicle's from its field list, the
    /// initial state's by component, a disturbance's by channel (linear or angular acceleration)
    /// and field.
    pub fn unit(&self) -> &'static str {
        match *self {
            QuantityRef::Vehicle(i) => VEHICLE_FIELDS[i].unit,
            QuantityRef::Initial(i) => INITIAL_UNITS[i],
            QuantityRef::Disturbance(c, f) => {
                // Surge, sway and heave are linear; pitch and yaw angular.
                let accel = if matches!(CHANNEL_NAMES[c], "u" | "v" | "w") {
                    "m/s²"
                } else {
                    "rad/s²"
                };
                match f {
                    DistField::Bias | DistField::GmSigma | DistField::Sine(_, 0) => accel,
                    DistField::GmTau => "s",
                    DistField::Sine(_, 1) => "rad/s",
                    DistField::Sine(_, _) => "rad",
                }
            }
            QuantityRef::Sea(i) => SEA_FIELDS[i].unit,
            QuantityRef::Law { .. } => "",
        }
    }

    /// The catalogue id (stable across studies; keys the quantity's random numbers).
    pub fn id(&self) -> u32 {
        match *self {
            QuantityRef::Vehicle(i) if i < VEHICLE_IDS_LOW => i as u32,
            QuantityRef::Vehicle(i) => VEHICLE_EXTRA_BASE + (i - VEHICLE_IDS_LOW) as u32,
            QuantityRef::Initial(i) => INITIAL_BASE + i as u32,
            QuantityRef::Disturbance(c, f) => {
                let off = match f {
                    DistField::Bias => 0,
                    DistField::GmSigma => 1,
                    DistField::GmTau => 2,
                    DistField::Sine(s, k) => 3 + 3 * s as u32 + k as u32,
                };
                DIST_BASE + c as u32 * DIST_STRIDE + off
            }
            QuantityRef::Sea(i) => SEA_BASE + i as u32,
            QuantityRef::Law { id, .. } => id,
        }
    }

    /// The value in an instance.
    pub fn get(&self, inst: &Instance<f64>) -> f64 {
        match *self {
            QuantityRef::Vehicle(i) => inst.vehicle.to_array()[i],
            QuantityRef::Initial(i) if i < 5 => inst.eta0[i],
            QuantityRef::Initial(i) => inst.nu0[i - 5],
            QuantityRef::Disturbance(c, f) => {
                let ch = &inst.disturbance.channels[c];
                match f {
                    DistField::Bias => ch.bias,
                    DistField::GmSigma => ch.gm_sigma,
                    DistField::GmTau => ch.gm_tau,
                    DistField::Sine(s, 0) => ch.sines[s].amp,
                    DistField::Sine(s, 1) => ch.sines[s].freq,
                    DistField::Sine(s, _) => ch.sines[s].phase,
                }
            }
            QuantityRef::Sea(i) => inst.sea.to_array()[i],
            QuantityRef::Law { slot, .. } => inst.law_draw[slot as usize],
        }
    }

    /// Sets the value in an instance.
    pub fn set(&self, inst: &mut Instance<f64>, value: f64) {
        match *self {
            QuantityRef::Vehicle(i) => {
                let mut a = inst.vehicle.to_array();
                a[i] = value;
                inst.vehicle = Vehicle::from_array(a);
            }
            QuantityRef::Initial(i) if i < 5 => inst.eta0[i] = value,
            QuantityRef::Initial(i) => inst.nu0[i - 5] = value,
            QuantityRef::Disturbance(c, f) => {
                let ch = &mut inst.disturbance.channels[c];
                match f {
                    DistField::Bias => ch.bias = value,
                    DistField::GmSigma => ch.gm_sigma = value,
                    DistField::GmTau => ch.gm_tau = value,
                    DistField::Sine(s, 0) => ch.sines[s].amp = value,
                    DistField::Sine(s, 1) => ch.sines[s].freq = value,
                    DistField::Sine(s, _) => ch.sines[s].phase = value,
                }
            }
            QuantityRef::Sea(i) => {
                let mut a = inst.sea.to_array();
                a[i] = value;
                inst.sea = SeaParams::from_array(a);
            }
            QuantityRef::Law { slot, .. } => inst.law_draw[slot as usize] = value,
        }
    }

    /// The values the quantity may take: `(lowest, highest, open_low)`; `open_low` excludes the
    /// lower bound itself. Masses, inertias, damping and correlation times are positive, the
    /// Gauss-Markov sigma is non-negative, and an initial state must lie inside the study limits.
    pub fn domain(&self, limits: &Limits<f64>) -> (f64, f64, bool) {
        let sym = |x: f64| (-x, x, false);
        match *self {
            QuantityRef::Vehicle(i) => match VEHICLE_FIELDS[i].sign {
                Sign::Any => (f64::NEG_INFINITY, f64::INFINITY, false),
                Sign::NonNegative => (0.0, f64::INFINITY, false),
                Sign::Positive => (0.0, f64::INFINITY, true),
            },
            QuantityRef::Initial(0..=2) => sym(limits.max_abs_position_m),
            QuantityRef::Initial(3) => sym(limits.max_abs_pitch_rad),
            QuantityRef::Initial(5..=7) => sym(limits.max_speed_mps),
            QuantityRef::Initial(8..=9) => sym(limits.max_rate_radps),
            QuantityRef::Disturbance(_, DistField::GmSigma) => (0.0, f64::INFINITY, false),
            QuantityRef::Disturbance(_, DistField::GmTau) => (0.0, f64::INFINITY, true),
            QuantityRef::Sea(i) => (
                SEA_FIELDS[i].low,
                SEA_FIELDS[i].high,
                SEA_FIELDS[i].open_low,
            ),
            _ => (f64::NEG_INFINITY, f64::INFINITY, false),
        }
    }

    /// What the domain means, for messages.
    pub fn domain_reason(&self) -> &'static str {
        match *self {
            QuantityRef::Vehicle(i) if VEHICLE_FIELDS[i].sign == Sign::NonNegative => {
                "a quadratic damping coefficient cannot be negative"
            }
            QuantityRef::Vehicle(_) => {
                "masses, inertias and linear damping coefficients must be positive"
            }
            QuantityRef::Initial(_) => "an initial state outside [limits] diverges at t = 0",
            QuantityRef::Disturbance(_, DistField::GmSigma) => {
                "a standard deviation cannot be negative"
            }
            QuantityRef::Disturbance(_, DistField::GmTau) => "a correlation time must be positive",
            QuantityRef::Sea(i) => SEA_FIELDS[i].doc,
            _ => "",
        }
    }
}

/// Every quantity of the catalogue, in id order.
pub fn catalogue() -> Vec<QuantityRef> {
    let mut all: Vec<QuantityRef> = (0..VEHICLE_PARAMS.len())
        .map(QuantityRef::Vehicle)
        .collect();
    all.extend((0..INITIAL_NAMES.len()).map(QuantityRef::Initial));
    for c in 0..DISTURBANCE_CHANNELS {
        all.push(QuantityRef::Disturbance(c, DistField::Bias));
        all.push(QuantityRef::Disturbance(c, DistField::GmSigma));
        all.push(QuantityRef::Disturbance(c, DistField::GmTau));
        for s in 0..MAX_SINES {
            for k in 0..3 {
                all.push(QuantityRef::Disturbance(c, DistField::Sine(s, k)));
            }
        }
    }
    all.extend((0..SEA_N).map(QuantityRef::Sea));
    all
}

/// Every quantity name of the catalogue (for "did you mean" and the reference page).
pub fn catalogue_names() -> Vec<String> {
    catalogue().iter().map(|q| q.name()).collect()
}

/// The catalogue id of a quantity name, `None` for a name not in the catalogue.
pub fn quantity_id(name: &str) -> Option<u32> {
    QuantityRef::parse(name).map(|q| q.id())
}

/// The nominal instance of a study's nominal values (sample 0).
pub fn nominal_instance(
    vehicle: Vehicle<f64>,
    eta0: [f64; 5],
    nu0: [f64; 5],
    disturbance: Disturbance<f64>,
    sea: SeaParams<f64>,
) -> Instance<f64> {
    Instance {
        sample: 0,
        vehicle,
        eta0,
        nu0,
        disturbance,
        sea,
        law_draw: [0.0; crate::law::MAX_LAW_DRAWS],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_ids_are_unique() {
        let all = catalogue();
        let mut ids: Vec<u32> = all.iter().map(|q| q.id()).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), all.len(), "ids are unique");
        // Ids key the random numbers: those fixed before the lift coefficients came stay.
        for (name, id) in [
            ("vehicle.m11", 0),
            ("vehicle.d66q", 15),
            ("initial.x", 16),
            ("disturbance.u.bias", 32),
            ("vehicle.y_uv", 1024),
            ("vehicle.n_ur", 1031),
        ] {
            assert_eq!(quantity_id(name), Some(id), "{name}");
        }
        assert_eq!(quantity_id(SEA_FIELDS[0].key), Some(SEA_BASE));
        assert!(SEA_BASE as usize + SEA_N <= VEHICLE_EXTRA_BASE as usize);
        for q in &all {
            assert_eq!(QuantityRef::parse(&q.name()), Some(*q), "{}", q.name());
        }
        assert_eq!(QuantityRef::parse("disturbance.u.sines.01.amp"), None);
        assert_eq!(QuantityRef::parse("disturbance.u.sines.4.amp"), None);
        assert_eq!(QuantityRef::parse("vehicle.m12"), None);
    }

    #[test]
    fn get_and_set_agree() {
        let mut inst = crate::scenario::paper_instance();
        for (n, q) in catalogue().iter().enumerate() {
            q.set(&mut inst, 1000.0 + n as f64);
        }
        for (n, q) in catalogue().iter().enumerate() {
            assert_eq!(q.get(&inst), 1000.0 + n as f64, "{}", q.name());
        }
    }

    /// Units come from the catalogue: every quantity has one, and they are the units the model
    /// documents (the vehicle's from its field list).
    #[test]
    fn units() {
        for q in catalogue() {
            assert!(!q.unit().is_empty(), "{}", q.name());
            assert_eq!(quantity_unit(&q.name()), q.unit());
        }
        assert_eq!(quantity_unit("vehicle.m11"), "kg");
        assert_eq!(quantity_unit("vehicle.m55"), "kg m²");
        assert_eq!(quantity_unit("vehicle.d66"), "kg m²/s");
        assert_eq!(quantity_unit("vehicle.rho_g_gml"), "N m");
        assert_eq!(quantity_unit("initial.psi"), "rad");
        assert_eq!(quantity_unit("initial.v"), "m/s");
        assert_eq!(quantity_unit("initial.r"), "rad/s");
        assert_eq!(quantity_unit("disturbance.q.sines.1.amp"), "rad/s²");
        assert_eq!(quantity_unit("disturbance.w.bias"), "m/s²");
        assert_eq!(quantity_unit("disturbance.u.gm_tau_s"), "s");
        assert_eq!(quantity_unit("disturbance.r.sines.0.freq"), "rad/s");
        assert_eq!(quantity_unit("disturbance.r.sines.2.phase"), "rad");
        assert_eq!(quantity_unit("nope"), "");
    }
}
