//! The one integration-test binary (ripgrep style: one binary, many modules, so polars and wgpu
//! are linked once).

mod architecture;
mod bounded;
mod cases;
mod cli;
mod cluster;
mod common;
mod core_barrier;
mod core_disturbance;
mod core_kinematics;
mod core_lyapunov;
mod core_metrics;
mod core_options;
mod core_physics;
mod core_plant;
mod core_sim;
mod core_status;
mod correlation;
mod errata;
mod failures;
mod golden;
mod gpu;
mod law;
mod rare;
mod report;
mod report_numbers;
mod resume;
mod run;
mod sea;
mod sobol;
mod stats;
mod study;
mod study_fuzz;
mod sweep;
mod tune;
mod verdict;
