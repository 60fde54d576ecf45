//! The numerics of rare failures: subset simulation (the probability of a failure too rare for
//! plain Monte Carlo) and falsification (a search for one failing run).
//!
//! The estimators know nothing of the vehicle: [`subset`] and [`cmaes`] work on a batch function
//! `points in standard-normal space -> scores` (below 0 a failure) and are tested on functions
//! with known answers. [`space`] maps a point to the study's quantities through their quantile
//! functions and [`score`] turns a simulation outcome into a score. The analyses
//! `crate::analysis::{rare, falsify}` connect them to a study and the evaluation engine and write
//! the results (`auvmc rare`, `auvmc falsify`); the sequential requirement gate is
//! `crate::stats::sequential`. docs/rare.md says how to use them.

pub mod cmaes;
pub mod score;
pub mod space;
pub mod subset;

pub use score::{score, Event};

/// Reads a number that JSON wrote as `null` (serde_json writes NaN and infinities so) back as NaN.
pub(crate) fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    use serde::Deserialize;
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Bad input to `auvmc rare` / `auvmc falsify` (exit code 2), with a hint.
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct RareInputError {
    pub message: String,
    pub hint: Option<String>,
}

impl RareInputError {
    pub fn new(message: impl Into<String>, hint: Option<&str>) -> Self {
        RareInputError {
            message: message.into(),
            hint: hint.map(str::to_string),
        }
    }
}
