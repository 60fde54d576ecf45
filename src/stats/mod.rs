//! Statistics over Monte Carlo outcomes (polars). Reads tables, knows nothing of the driver.
//!
//! - [`frame`]: the per-sample table (one row per sample and controller) and its inverse.
//! - [`intervals`]: Clopper-Pearson intervals and sample-size statements.
//! - [`summary`]: per-controller summary (counts, failure probabilities, quantiles) and the
//!   names of its columns ([`summary::col`]).
//! - [`sensitivity`]: Spearman rank correlations of the sampled quantities with key metrics.
//! - [`failures`]: why runs fail (cause, time, the quantities that shift) per controller.
//! - [`sobol`]: Saltelli design and Jansen estimators of Sobol' indices.
//! - [`requirements`]: the study's requirements against the outcomes, and the run's [`Verdict`].

pub mod failures;
pub mod frame;
pub mod gate;
pub mod intervals;
pub mod requirements;
pub mod sensitivity;
pub mod sequential;
pub mod sobol;
pub mod summary;
pub mod table;

pub use frame::{
    columns, outcomes_from_frame, quantities_of, samples_frame, samples_schema, SampleRow,
};
pub use intervals::{
    clopper_pearson, inv_reg_inc_beta, ln_beta, ln_gamma, reg_inc_beta, samples_to_demonstrate,
    samples_to_estimate,
};
pub use requirements::{check_requirements, quantile_linear, RequirementCheck, Verdict};
pub use sensitivity::{average_ranks, sensitivity, spearman, MIN_PAIRS, SENSITIVITY_METRICS};
pub use summary::{status_count_column, summarize, summary_columns, QUANTILE_METHOD};
pub use table::SampleTable;
