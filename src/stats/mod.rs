//! Statistics over Monte Carlo outcomes (polars).
//!
//! - [`frame`]: the per-sample table (one row per sample and controller) and its inverse.
//! - [`intervals`]: Clopper-Pearson intervals and sample-size statements.
//! - [`summary`]: per-controller summary (counts, failure probabilities, quantiles).
//! - [`sensitivity`]: Spearman rank correlations of the sampled quantities with key metrics.

pub mod frame;
pub mod intervals;
pub mod sensitivity;
pub mod summary;

pub use frame::{
    columns, outcomes_from_frame, quantities_of, samples_frame, samples_schema, SampleRow,
    CHANNELS, INPUTS,
};
pub use intervals::{
    clopper_pearson, inv_reg_inc_beta, ln_beta, ln_gamma, reg_inc_beta, samples_to_demonstrate,
    samples_to_estimate,
};
pub use sensitivity::{average_ranks, sensitivity, spearman, MIN_PAIRS, SENSITIVITY_METRICS};
pub use summary::{status_count_column, summarize, summary_columns, QUANTILE_METHOD};
