//! The paper's nominal scenario (docs/model.md#12-default-scenario) as ready-made values, for
//! tests, examples and as the defaults of a study.

use crate::control::presets;
use crate::model::{Convention, Disturbance, Funnels, Reference, Vehicle};
use crate::sim::{Instance, Limits, Setup};

/// Step [s] and horizon [s] of the paper's simulation.
pub const PAPER_DT_S: f64 = 0.01;
pub const PAPER_HORIZON_S: f64 = 60.0;

/// Initial pose of the paper: x=15, y=10, z=-5 [m], theta=-pi/10, psi=-pi/7 [rad].
pub fn paper_eta0() -> [f64; 5] {
    use std::f64::consts::PI;
    [15.0, 10.0, -5.0, -PI / 10.0, -PI / 7.0]
}

/// The paper's setup for the named preset controller.
pub fn paper_setup(controller: &str) -> Setup<f64> {
    Setup {
        reference: Reference::paper(),
        funnels: Funnels::paper(),
        controller: presets::preset(controller, Vehicle::PAPER).expect("known preset"),
        convention: Convention::Paper,
        dt: PAPER_DT_S,
        steps: Setup::<f64>::steps_for(PAPER_HORIZON_S, PAPER_DT_S),
        limits: Limits::default(),
        seed: 0,
        sea: Default::default(),
        plant: Default::default(),
    }
}

/// The paper's nominal instance: nominal vehicle, start at rest, the paper's disturbance.
pub fn paper_instance() -> Instance<f64> {
    Instance {
        sample: 0,
        vehicle: Vehicle::PAPER,
        eta0: paper_eta0(),
        nu0: [0.0; 5],
        disturbance: Disturbance::paper(),
        sea: Default::default(),
        law_draw: [0.0; crate::law::MAX_LAW_DRAWS],
    }
}
