//! auvmc: Monte Carlo robustness analysis of prescribed-performance AUV controllers.
//!
//! The numerics (`model`, `control`, `sim`, `rng`) are pure: no files, no GPU, no CLI.

// `!(a < b)` is deliberate throughout: it is true for NaN, which must count as a breach or a
// violation, never as inside.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod backend;
pub mod bench;
pub mod control;
pub mod lanes;
pub mod model;
pub mod output;
pub mod real;
pub mod report;
pub mod rng;
pub mod run;
pub mod scenario;
pub mod sim;
pub mod stats;
pub mod study;
pub mod summary;
pub mod verify;

pub use real::{Num, Real};
