//! The one integration-test binary (ripgrep style: one binary, many modules, so polars and wgpu
//! are linked once).

mod common;
mod core_kinematics;
mod core_lyapunov;
mod core_plant;
mod core_sim;
mod golden;
mod gpu;
mod report;
mod run;
mod stats;
mod study;
mod study_fuzz;
