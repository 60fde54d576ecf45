//! What the report reads: the run directory as [`crate::output::read`] gives it back. The report
//! reads data, never the driver.

pub use crate::output::read::{col_f64, col_str, load, load_run_study, summary_value, RunData};
