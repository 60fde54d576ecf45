//! auvmc: Monte Carlo robustness analysis of prescribed-performance AUV controllers.
//!
//! The numerics (`model`, `control`, `sim`, `rng`) are pure: no files, no GPU, no CLI. Around
//! them: `backend` integrates batches, `run` (the driver) hands results to `output` (the run
//! directory's one owner, writer and reader), and the readers (`report`, `markdown`, `replay`)
//! read a run directory through `output` and never the driver; `stats` computes over tables.

// `!(a < b)` is deliberate throughout: it is true for NaN, which must count as a breach or a
// violation, never as inside.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod analysis;
pub mod backend;
pub mod bench;
pub mod channels;
pub mod cluster;
pub mod control;
pub mod cpu;
pub mod engine;
pub mod law;
pub mod markdown;
pub mod model;
pub mod names;
pub mod output;
pub mod rare;
pub mod real;
pub mod replay;
pub mod report;
pub mod rng;
pub mod scenario;
pub mod sea;
pub mod shell;
pub mod sim;
pub mod stats;
pub mod study;
pub mod verify;

pub use real::{Num, Real};
