//! The trace table: one row per (sample, controller, time).

use crate::channels::Input;
use crate::sim::{state, TraceRow};
use polars::prelude::*;
use std::collections::BTreeMap;

/// The key columns of the trace table, before the values.
pub const SAMPLE: &str = "sample";
pub const CONTROLLER: &str = "controller";
/// Time [s].
pub const T: &str = "t";

/// A trace of one (sample, controller).
#[derive(Debug, Clone)]
pub struct SampleTrace {
    pub sample: u32,
    pub controller: String,
    pub rows: Vec<TraceRow>,
    /// Whether the run's plant is the 6-DOF one: its roll and actuator states
    /// ([`ROLL_COLUMNS`]) are then columns of the table.
    pub six_dof: bool,
}

/// The groups of value columns, in table order, each naming one field (or part) of a
/// [`TraceRow`]: the plant state, inputs, errors, funnel bounds, target, the controller states
/// and the disturbance (SI units, radians). The state's names are the state layout's; `slots`
/// walks the same fields in the same order.
const GROUPS: [&[&str]; 10] = [
    state::NAMES.as_slice().split_at(state::ALPHA_C).0,
    &[Input::TauU.name(), Input::TauQ.name(), Input::TauR.name()],
    &["rho_e", "theta_e", "psi_e"],
    &["beta_u", "beta_q", "beta_r"],
    &["xd", "yd", "zd"],
    state::NAMES
        .as_slice()
        .split_at(state::N_PAPER)
        .0
        .split_at(state::ALPHA_C)
        .1,
    &["d_u", "d_v", "d_w", "d_q", "d_r"],
    &["tau_u_cmd", "tau_q_cmd", "tau_r_cmd"],
    &["rho_e_meas", "theta_e_meas", "psi_e_meas"],
    &["current_x", "current_y", "current_z"],
];

/// The 6-DOF plant's roll and actuator states `phi, p, n_rpm, delta_r, delta_s` [rad, rad/s,
/// rpm, rad, rad]: value columns after [`TRACE_COLUMNS`] in a table that holds a 6-DOF trace
/// (read as 0 where a table has none: the 5-DOF plant neither rolls nor has these actuators).
pub const ROLL_COLUMNS: &[&str] = state::NAMES.as_slice().split_at(state::N_PAPER).1;

/// Number of value columns (after `sample`, `controller`, `t`).
pub const N_TRACE_VALUES: usize = {
    let mut n = 0;
    let mut g = 0;
    while g < GROUPS.len() {
        n += GROUPS[g].len();
        g += 1;
    }
    n
};

/// Column names after `sample`, `controller`, `t` (the groups above, in order).
pub const TRACE_COLUMNS: [&str; N_TRACE_VALUES] = {
    let mut out = [""; N_TRACE_VALUES];
    let (mut k, mut g) = (0, 0);
    while g < GROUPS.len() {
        let mut i = 0;
        while i < GROUPS[g].len() {
            out[k] = GROUPS[g][i];
            k += 1;
            i += 1;
        }
        g += 1;
    }
    out
};

/// The value slots of a trace row in the order of [`TRACE_COLUMNS`]: the one definition of where
/// each column comes from, used by the writer ([`traces_frame`]) and the reader
/// ([`traces_from_frame`]) alike.
fn slots(r: &mut TraceRow) -> impl Iterator<Item = &mut f64> {
    let (plant, controller) = r.state.split_at_mut(state::ALPHA_C);
    plant[..10]
        .iter_mut()
        .chain(r.tau.iter_mut())
        .chain(r.errors.iter_mut())
        .chain(r.beta.iter_mut())
        .chain(r.reference.iter_mut())
        .chain(controller[..state::N_PAPER - state::ALPHA_C].iter_mut())
        .chain(r.disturbance.iter_mut())
        .chain(r.tau_cmd.iter_mut())
        .chain(r.errors_measured.iter_mut())
        .chain(r.current.iter_mut())
}

fn row_values(r: &TraceRow) -> [f64; N_TRACE_VALUES] {
    let mut copy = *r;
    let mut v = [0.0; N_TRACE_VALUES];
    for (x, s) in v.iter_mut().zip(slots(&mut copy)) {
        *x = *s;
    }
    v
}

fn row_from_values(t: f64, values: impl IntoIterator<Item = f64>) -> TraceRow {
    let mut r = TraceRow {
        t,
        state: [0.0; state::N],
        tau: [0.0; 3],
        errors: [0.0; 3],
        beta: [0.0; 3],
        reference: [0.0; 3],
        disturbance: [0.0; 5],
        tau_cmd: [0.0; 3],
        errors_measured: [0.0; 3],
        current: [0.0; 3],
    };
    for (s, x) in slots(&mut r).zip(values) {
        *s = x;
    }
    r
}

/// The trace table (as written by [`traces_frame`]) as rows per (controller, sample), each
/// sorted by time. Columns are read by name; a missing value column reads as NaN.
pub fn traces_from_frame(df: &DataFrame) -> PolarsResult<BTreeMap<(String, u32), Vec<TraceRow>>> {
    let mut out: BTreeMap<(String, u32), Vec<TraceRow>> = BTreeMap::new();
    if df.height() == 0 {
        return Ok(out);
    }
    let sample = df.column(SAMPLE)?.cast(&DataType::UInt32)?;
    let sample: Vec<Option<u32>> = sample.u32()?.iter().collect();
    let ctrl = super::col_str(df, CONTROLLER);
    let t = super::col_f64(df, T);
    let cols: Vec<Vec<Option<f64>>> = TRACE_COLUMNS
        .iter()
        .map(|n| super::col_f64(df, n))
        .collect();
    let names = df.get_column_names();
    let roll: Vec<Vec<Option<f64>>> = ROLL_COLUMNS
        .iter()
        .filter(|n| names.iter().any(|c| c.as_str() == **n))
        .map(|n| super::col_f64(df, n))
        .collect();
    for r in 0..df.height() {
        let (Some(s), Some(c), Some(t)) = (sample[r], ctrl[r].clone(), t[r]) else {
            continue;
        };
        let mut row = row_from_values(t, cols.iter().map(|c| c[r].unwrap_or(f64::NAN)));
        if roll.len() == ROLL_COLUMNS.len() {
            for (k, c) in roll.iter().enumerate() {
                row.state[state::N_PAPER + k] = c[r].unwrap_or(f64::NAN);
            }
        }
        out.entry((c, s)).or_default().push(row);
    }
    for rows in out.values_mut() {
        rows.sort_by(|a, b| a.t.total_cmp(&b.t));
    }
    Ok(out)
}

/// All traces as one long table. A value that is not a number (the inputs of a run's stop point
/// where the law is undefined, `sim::finish_trace`; a state gone non-finite) is written as null,
/// so no column mixes NaN with numbers; [`traces_from_frame`] reads a null back as NaN.
pub fn traces_frame(traces: &[SampleTrace]) -> PolarsResult<DataFrame> {
    let n: usize = traces.iter().map(|t| t.rows.len()).sum();
    let mut sample = Vec::with_capacity(n);
    let mut controller = Vec::with_capacity(n);
    let mut t = Vec::with_capacity(n);
    let mut cols: Vec<Vec<Option<f64>>> =
        (0..N_TRACE_VALUES).map(|_| Vec::with_capacity(n)).collect();
    for tr in traces {
        for r in &tr.rows {
            sample.push(tr.sample);
            controller.push(tr.controller.as_str());
            t.push(r.t);
            for (c, v) in cols.iter_mut().zip(row_values(r)) {
                c.push((!v.is_nan()).then_some(v));
            }
        }
    }
    let mut columns = vec![
        Column::new(SAMPLE.into(), sample),
        Column::new(CONTROLLER.into(), controller),
        Column::new(T.into(), t),
    ];
    let names = TRACE_COLUMNS.iter().copied();
    for (name, c) in names.zip(cols) {
        columns.push(Column::new(name.into(), c));
    }
    if traces.iter().any(|t| t.six_dof) {
        for (k, name) in ROLL_COLUMNS.iter().enumerate() {
            let c: Vec<Option<f64>> = traces
                .iter()
                .flat_map(|tr| tr.rows.iter())
                .map(|r| r.state[state::N_PAPER + k])
                .map(|v| (!v.is_nan()).then_some(v))
                .collect();
            columns.push(Column::new((*name).into(), c));
        }
    }
    DataFrame::new(n, columns)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The columns are the ones the table has always had, and one slot stands behind each.
    #[test]
    fn columns_and_slots() {
        assert_eq!(N_TRACE_VALUES, 45);
        assert_eq!(TRACE_COLUMNS[..4], ["x", "y", "z", "theta"]);
        assert_eq!(TRACE_COLUMNS[10..14], ["tau_u", "tau_q", "tau_r", "rho_e"]);
        assert_eq!(TRACE_COLUMNS[22], "alpha_c_rho");
        assert_eq!(TRACE_COLUMNS[35], "d_r");
        assert_eq!(
            TRACE_COLUMNS[36..],
            [
                "tau_u_cmd",
                "tau_q_cmd",
                "tau_r_cmd",
                "rho_e_meas",
                "theta_e_meas",
                "psi_e_meas",
                "current_x",
                "current_y",
                "current_z"
            ]
        );
        let mut r = row_from_values(0.0, []);
        assert_eq!(slots(&mut r).count(), N_TRACE_VALUES);
    }

    /// Every value column lands in its own field and comes back from it.
    #[test]
    fn values_round_trip_through_the_slots() {
        let v: Vec<f64> = (0..N_TRACE_VALUES).map(|i| 1.0 + i as f64).collect();
        let r = row_from_values(0.5, v.iter().copied());
        assert_eq!(row_values(&r).to_vec(), v);
        assert_eq!(r.tau, [11.0, 12.0, 13.0]);
        assert_eq!(r.errors, [14.0, 15.0, 16.0]);
        assert_eq!(r.state[state::ALPHA_C], 23.0);
        assert_eq!(r.disturbance[4], 36.0);
    }

    #[test]
    fn traces_round_trip() {
        let row = |t: f64| {
            let mut r = TraceRow {
                t,
                state: [0.0; state::N],
                tau: [1.0, 2.0, 3.0],
                errors: [4.0, 5.0, 6.0],
                beta: [7.0, 8.0, 9.0],
                reference: [10.0, 11.0, 12.0],
                disturbance: [13.0, 14.0, 15.0, 16.0, 17.0],
                tau_cmd: [18.0, 19.0, 20.0],
                errors_measured: [21.0, 22.0, 23.0],
                current: [24.0, 25.0, 26.0],
            };
            for (k, x) in r.state.iter_mut().take(state::N_PAPER).enumerate() {
                *x = 100.0 + k as f64 + t;
            }
            r
        };
        let traces = vec![
            SampleTrace {
                sample: 3,
                controller: "b".into(),
                rows: vec![row(0.1), row(0.0)],
                six_dof: false,
            },
            SampleTrace {
                sample: 0,
                controller: "a".into(),
                rows: vec![row(0.0)],
                six_dof: false,
            },
        ];
        let df = traces_frame(&traces).unwrap();
        let back = traces_from_frame(&df).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[&("b".to_string(), 3)], vec![row(0.0), row(0.1)]);
        assert_eq!(back[&("a".to_string(), 0)], traces[1].rows);
        assert!(traces_from_frame(&traces_frame(&[]).unwrap())
            .unwrap()
            .is_empty());
    }

    /// A 6-DOF trace carries its roll and actuator states as columns of their own, and they come
    /// back; a 5-DOF table has none of them, and its rows read them as 0.
    #[test]
    fn six_dof_traces_carry_roll() {
        let mut r = row_from_values(0.0, (0..N_TRACE_VALUES).map(|i| i as f64));
        for (k, x) in r.state[state::N_PAPER..].iter_mut().enumerate() {
            *x = -1.5 - k as f64;
        }
        let tr = |six_dof| SampleTrace {
            sample: 0,
            controller: "a".into(),
            rows: vec![r],
            six_dof,
        };
        let df = traces_frame(&[tr(true)]).unwrap();
        assert_eq!(df.width(), 3 + N_TRACE_VALUES + ROLL_COLUMNS.len());
        assert_eq!(ROLL_COLUMNS, ["phi", "p", "n_rpm", "delta_r", "delta_s"]);
        assert_eq!(traces_from_frame(&df).unwrap()[&("a".into(), 0)], vec![r]);
        let df = traces_frame(&[tr(false)]).unwrap();
        assert_eq!(df.width(), 3 + N_TRACE_VALUES);
        let back = &traces_from_frame(&df).unwrap()[&("a".into(), 0)][0];
        assert_eq!(back.state[..state::N_PAPER], r.state[..state::N_PAPER]);
        assert!(back.state[state::N_PAPER..].iter().all(|&v| v == 0.0));
    }
}
