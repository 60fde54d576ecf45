//! auvmc: Monte Carlo robustness analysis of prescribed-performance AUV controllers.
//!
//! The numerics (`model`, `control`, `sim`, `rng`) are pure: no files, no GPU, no CLI.

pub mod backend;
pub mod control;
pub mod model;
pub mod real;
pub mod rng;
pub mod sim;
pub mod scenario;
pub mod stats;
pub mod study;

pub use real::Real;
