//! The trace table: one row per (sample, controller, time).

use crate::sim::{state, TraceRow};
use polars::prelude::*;

/// A trace of one (sample, controller).
#[derive(Debug, Clone)]
pub struct SampleTrace {
    pub sample: u32,
    pub controller: String,
    pub rows: Vec<TraceRow>,
}

/// Column names after `sample`, `controller`, `t`: the plant state, inputs, errors, bounds, target,
/// the controller states and the disturbance (SI units, radians).
pub const TRACE_COLUMNS: [&str; 36] = [
    "x",
    "y",
    "z",
    "theta",
    "psi",
    "u",
    "v",
    "w",
    "q",
    "r",
    "tau_u",
    "tau_q",
    "tau_r",
    "rho_e",
    "theta_e",
    "psi_e",
    "beta_u",
    "beta_q",
    "beta_r",
    "xd",
    "yd",
    "zd",
    "alpha_c_rho",
    "alpha_c_theta",
    "alpha_c_psi",
    "lambda_rho",
    "lambda_theta",
    "lambda_psi",
    "h_rho",
    "h_theta",
    "h_psi",
    "d_u",
    "d_v",
    "d_w",
    "d_q",
    "d_r",
];

fn row_values(r: &TraceRow) -> [f64; 36] {
    let mut v = [0.0; 36];
    v[..10].copy_from_slice(&r.state[..10]);
    v[10..13].copy_from_slice(&r.tau);
    v[13..16].copy_from_slice(&r.errors);
    v[16..19].copy_from_slice(&r.beta);
    v[19..22].copy_from_slice(&r.reference);
    v[22..31].copy_from_slice(&r.state[state::ALPHA_C..state::N]);
    v[31..36].copy_from_slice(&r.disturbance);
    v
}

/// All traces as one long table.
pub fn traces_frame(traces: &[SampleTrace]) -> PolarsResult<DataFrame> {
    let n: usize = traces.iter().map(|t| t.rows.len()).sum();
    let mut sample = Vec::with_capacity(n);
    let mut controller = Vec::with_capacity(n);
    let mut t = Vec::with_capacity(n);
    let mut cols: Vec<Vec<f64>> = (0..36).map(|_| Vec::with_capacity(n)).collect();
    for tr in traces {
        for r in &tr.rows {
            sample.push(tr.sample);
            controller.push(tr.controller.as_str());
            t.push(r.t);
            for (c, v) in cols.iter_mut().zip(row_values(r)) {
                c.push(v);
            }
        }
    }
    let mut columns = vec![
        Column::new("sample".into(), sample),
        Column::new("controller".into(), controller),
        Column::new("t".into(), t),
    ];
    let names = TRACE_COLUMNS.iter().copied();
    for (name, c) in names.zip(cols) {
        columns.push(Column::new(name.into(), c));
    }
    DataFrame::new(n, columns)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The state columns of a trace are the state layout's names (one source of truth).
    #[test]
    fn trace_columns_follow_the_state_layout() {
        assert_eq!(TRACE_COLUMNS[..10], state::NAMES[..10]);
        assert_eq!(
            TRACE_COLUMNS[22..31],
            state::NAMES[state::ALPHA_C..state::N]
        );
        assert_eq!(
            TRACE_COLUMNS.len(),
            row_values(&TraceRow {
                t: 0.0,
                state: [0.0; state::N],
                tau: [0.0; 3],
                errors: [0.0; 3],
                beta: [0.0; 3],
                reference: [0.0; 3],
                disturbance: [0.0; 5],
            })
            .len()
        );
    }
}
