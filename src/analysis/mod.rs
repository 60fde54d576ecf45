//! The analyses, as peers: each plans its instances, has them integrated by the evaluation engine
//! ([`crate::engine::Engine`]), and writes its data through [`crate::output`]; the readers
//! ([`crate::report`], [`crate::markdown`]) render it from the files alone.
//!
//! - [`run`]: a study's samples, batch by batch, into a run directory (with the Sobol' indices
//!   when the study asks for them), and its aggregation;
//! - [`merge`]: the shard directories of a study into one run directory (aggregated as a run);
//! - [`sweep`]: one run per point of `[sweep]`, then `sweep.parquet`;
//! - [`sobol`]: Sobol' indices from a Saltelli design;
//! - [`rare`]: a rare failure probability by subset simulation;
//! - [`falsify`]: a search for one failing run;
//! - [`tune`]: gains that hold the requirement under uncertainty (CMA-ES on common random
//!   numbers, then a validation run on fresh samples);
//! - [`search`]: what `rare` and `falsify` share (the quantity space as a batch function).

pub mod falsify;
pub mod merge;
pub mod rare;
pub mod run;
pub mod search;
pub mod sobol;
pub mod sweep;
pub mod tune;
