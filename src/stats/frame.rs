//! The per-sample table: one row per (sample, controller) with the sampled quantities and the
//! run's [`Outcome`], and its inverse (so saved tables can be reloaded).

use std::collections::{HashMap, HashSet};

use polars::prelude::*;

use crate::sim::{BreachSource, ChannelOutcome, DivergeCause, InputOutcome, Outcome, Status};

/// Column names of the samples table (and helpers shared by the summary and sensitivity tables).
///
/// The per-channel and per-input names take an [`ErrorChannel`] or an [`Input`] (or their index in
/// the outcome arrays).
pub mod columns {
    use crate::channels::{ErrorChannel, Input};

    pub const SAMPLE: &str = "sample";
    pub const CONTROLLER: &str = "controller";
    pub const STATUS: &str = "status";
    /// Prefix of the sampled-quantity columns (`q:vehicle.m11`).
    pub const QUANTITY_PREFIX: &str = "q:";
    pub const EVENT_TIME_S: &str = "event_time_s";
    pub const T_END_S: &str = "t_end_s";
    pub const STEPS: &str = "steps";
    pub const MIN_RHO_E_M: &str = "min_rho_e_m";
    /// Smallest of the three channel margins.
    pub const MARGIN: &str = "margin";
    /// Why a diverged run diverged ([`crate::sim::DivergeCause::name`]; null otherwise).
    pub const DIVERGE_CAUSE: &str = "diverge_cause";
    /// Where a funnel was left: `measured` (the controller's barrier saw it), `true` (only the true
    /// errors), null (never).
    pub const BREACH_SOURCE: &str = "breach_source";
    /// `peak_roll_rad`: largest |roll| [rad] of a 6-DOF run (a column of a 6-DOF study's table
    /// only: [`Outcome::peak_roll_rad`]).
    pub const PEAK_ROLL_RAD: &str = "peak_roll_rad";

    /// `q:<name>`.
    pub fn quantity(name: &str) -> String {
        format!("{QUANTITY_PREFIX}{name}")
    }

    /// The quantity name of a `q:` column, `None` for other columns.
    pub fn quantity_name(column: &str) -> Option<&str> {
        column.strip_prefix(QUANTITY_PREFIX)
    }

    /// `settle_<ch>_s` (nullable: unsettled runs).
    pub fn settle(ch: impl Into<ErrorChannel>) -> String {
        format!("settle_{}_s", ch.into().name())
    }

    /// `peak_ratio_<ch>`.
    pub fn peak_ratio(ch: impl Into<ErrorChannel>) -> String {
        format!("peak_ratio_{}", ch.into().name())
    }

    /// `margin_<ch>` (= 1 - peak_ratio).
    pub fn margin(ch: impl Into<ErrorChannel>) -> String {
        format!("margin_{}", ch.into().name())
    }

    /// `first_violation_<ch>_s` (nullable).
    pub fn first_violation(ch: impl Into<ErrorChannel>) -> String {
        format!("first_violation_{}_s", ch.into().name())
    }

    /// `time_outside_<ch>_s`.
    pub fn time_outside(ch: impl Into<ErrorChannel>) -> String {
        format!("time_outside_{}_s", ch.into().name())
    }

    /// `iae_<ch>`.
    pub fn iae(ch: impl Into<ErrorChannel>) -> String {
        format!("iae_{}", ch.into().name())
    }

    /// `peak_<input>` (peak |tau|).
    pub fn peak(input: impl Into<Input>) -> String {
        format!("peak_{}", input.into().name())
    }

    /// `rms_<input>`.
    pub fn rms(input: impl Into<Input>) -> String {
        format!("rms_{}", input.into().name())
    }

    /// `peak_cmd_<input>` (peak |command|).
    pub fn peak_cmd(input: impl Into<Input>) -> String {
        format!("peak_cmd_{}", input.into().name())
    }

    /// `sat_frac_<input>` (fraction of the time the command was beyond a limit).
    pub fn sat_frac(input: impl Into<Input>) -> String {
        format!("sat_frac_{}", input.into().name())
    }

    /// The outcome columns, in table order (after the `q:` columns).
    pub fn outcome() -> Vec<String> {
        let mut v = vec![
            EVENT_TIME_S.to_string(),
            T_END_S.to_string(),
            STEPS.to_string(),
        ];
        for ch in 0..3 {
            v.extend([
                settle(ch),
                peak_ratio(ch),
                margin(ch),
                first_violation(ch),
                time_outside(ch),
                iae(ch),
            ]);
        }
        for i in 0..3 {
            v.extend([peak(i), rms(i), peak_cmd(i), sat_frac(i)]);
        }
        v.extend([
            MIN_RHO_E_M.to_string(),
            MARGIN.to_string(),
            DIVERGE_CAUSE.to_string(),
            BREACH_SOURCE.to_string(),
        ]);
        v
    }

    /// Every column of the samples table, in order, for these quantities.
    pub fn all(quantities: &[String]) -> Vec<String> {
        let mut v = vec![
            SAMPLE.to_string(),
            CONTROLLER.to_string(),
            STATUS.to_string(),
        ];
        v.extend(quantities.iter().map(|q| quantity(q)));
        v.extend(outcome());
        v
    }
}

/// One run: a sample index, the controller that ran it, the sampled quantities (in the order of
/// the `quantities` passed to [`samples_frame`]) and the outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleRow {
    pub sample: u32,
    pub controller: String,
    pub values: Vec<f64>,
    pub outcome: Outcome,
}

/// The schema of the samples table (for readers of saved tables, e.g. CSV, where an all-null
/// column would otherwise not be inferred as f64).
pub fn samples_schema(quantities: &[String]) -> Schema {
    columns::all(quantities)
        .into_iter()
        .map(|name| {
            let dtype = match name.as_str() {
                columns::SAMPLE | columns::STEPS => DataType::UInt32,
                columns::CONTROLLER
                | columns::STATUS
                | columns::DIVERGE_CAUSE
                | columns::BREACH_SOURCE => DataType::String,
                _ => DataType::Float64,
            };
            Field::new(name.into(), dtype)
        })
        .collect()
}

/// The samples table: one row per (sample, controller), sorted by sample and then by controller
/// in the order the controllers first appear in `rows`. Columns as in [`columns::all`]: `sample`
/// (u32), `controller` (str), `status` (str, [`Status::name`]), `q:<name>` (f64) per quantity,
/// then the outcome (f64 unless noted): `event_time_s` (nullable), `t_end_s`, `steps` (u32), per
/// channel `settle_<ch>_s` (nullable), `peak_ratio_<ch>`, `margin_<ch>`, `first_violation_<ch>_s`
/// (nullable), `time_outside_<ch>_s`, `iae_<ch>`, per input `peak_<i>`, `rms_<i>`, then
/// `min_rho_e_m`, `margin` and `diverge_cause` (nullable str, [`DivergeCause::name`]).
///
/// Errors when a row's `values` do not match `quantities` or a (sample, controller) pair repeats.
pub fn samples_frame(quantities: &[String], rows: &[SampleRow]) -> PolarsResult<DataFrame> {
    let mut seen_q = HashSet::new();
    for q in quantities {
        if !seen_q.insert(q.as_str()) {
            polars_bail!(Duplicate: "quantity {} listed twice", q);
        }
    }
    let mut controller_rank: HashMap<&str, usize> = HashMap::new();
    let mut pairs = HashSet::new();
    for r in rows {
        if r.values.len() != quantities.len() {
            polars_bail!(ShapeMismatch: "sample {} / {}: {} values for {} quantities", r.sample, r.controller, r.values.len(), quantities.len());
        }
        let next = controller_rank.len();
        controller_rank.entry(r.controller.as_str()).or_insert(next);
        if !pairs.insert((r.sample, r.controller.as_str())) {
            polars_bail!(Duplicate: "sample {} / controller {} appears twice", r.sample, r.controller);
        }
    }
    let mut order: Vec<&SampleRow> = rows.iter().collect();
    order.sort_by_key(|r| (r.sample, controller_rank[r.controller.as_str()]));

    let height = order.len();
    let f = |name: String, get: &dyn Fn(&SampleRow) -> f64| -> Column {
        Column::new(
            name.into(),
            order.iter().map(|r| get(r)).collect::<Vec<f64>>(),
        )
    };
    let fo = |name: String, get: &dyn Fn(&SampleRow) -> Option<f64>| -> Column {
        Column::new(
            name.into(),
            order.iter().map(|r| get(r)).collect::<Vec<Option<f64>>>(),
        )
    };

    let mut cols = vec![
        Column::new(
            columns::SAMPLE.into(),
            order.iter().map(|r| r.sample).collect::<Vec<u32>>(),
        ),
        Column::new(
            columns::CONTROLLER.into(),
            order
                .iter()
                .map(|r| r.controller.as_str())
                .collect::<Vec<&str>>(),
        ),
        Column::new(
            columns::STATUS.into(),
            order
                .iter()
                .map(|r| r.outcome.status.name())
                .collect::<Vec<&str>>(),
        ),
    ];
    for (j, q) in quantities.iter().enumerate() {
        cols.push(f(columns::quantity(q), &|r| r.values[j]));
    }
    cols.push(fo(columns::EVENT_TIME_S.into(), &|r| {
        r.outcome.event_time_s
    }));
    cols.push(f(columns::T_END_S.into(), &|r| r.outcome.t_end_s));
    cols.push(Column::new(
        columns::STEPS.into(),
        order.iter().map(|r| r.outcome.steps).collect::<Vec<u32>>(),
    ));
    for ch in 0..3 {
        cols.push(fo(columns::settle(ch), &|r| {
            r.outcome.channels[ch].settling_time_s
        }));
        cols.push(f(columns::peak_ratio(ch), &|r| {
            r.outcome.channels[ch].peak_ratio
        }));
        cols.push(f(columns::margin(ch), &|r| r.outcome.channels[ch].margin()));
        cols.push(fo(columns::first_violation(ch), &|r| {
            r.outcome.channels[ch].first_violation_s
        }));
        cols.push(f(columns::time_outside(ch), &|r| {
            r.outcome.channels[ch].time_outside_s
        }));
        cols.push(f(columns::iae(ch), &|r| r.outcome.channels[ch].iae));
    }
    for i in 0..3 {
        cols.push(f(columns::peak(i), &|r| r.outcome.inputs[i].peak_abs));
        cols.push(f(columns::rms(i), &|r| r.outcome.inputs[i].rms));
        cols.push(f(columns::peak_cmd(i), &|r| r.outcome.inputs[i].peak_cmd));
        cols.push(f(columns::sat_frac(i), &|r| r.outcome.inputs[i].sat_frac));
    }
    cols.push(f(columns::MIN_RHO_E_M.into(), &|r| r.outcome.min_rho_e_m));
    cols.push(f(columns::MARGIN.into(), &|r| r.outcome.margin()));
    cols.push(Column::new(
        columns::DIVERGE_CAUSE.into(),
        order
            .iter()
            .map(|r| r.outcome.diverge_cause.map(DivergeCause::name))
            .collect::<Vec<Option<&str>>>(),
    ));
    cols.push(Column::new(
        columns::BREACH_SOURCE.into(),
        order
            .iter()
            .map(|r| r.outcome.breach_source.map(BreachSource::name))
            .collect::<Vec<Option<&str>>>(),
    ));
    if order.iter().any(|r| r.outcome.peak_roll_rad.is_some()) {
        cols.push(fo(columns::PEAK_ROLL_RAD.into(), &|r| {
            r.outcome.peak_roll_rad
        }));
    }
    DataFrame::new(height, cols)
}

/// The column `name` as nullable f64 (cast strictly from whatever a reader produced).
fn opt_f64(df: &DataFrame, name: &str) -> PolarsResult<Vec<Option<f64>>> {
    let c = df.column(name)?.strict_cast(&DataType::Float64)?;
    Ok(c.f64()?.iter().collect())
}

/// The column `name` as f64, erroring on nulls.
fn req_f64(df: &DataFrame, name: &str) -> PolarsResult<Vec<f64>> {
    opt_f64(df, name)?
        .into_iter()
        .enumerate()
        .map(|(i, v)| {
            v.ok_or_else(|| polars_err!(ComputeError: "column {} has a null at row {}", name, i))
        })
        .collect()
}

fn req_u32(df: &DataFrame, name: &str) -> PolarsResult<Vec<u32>> {
    let c = df.column(name)?.strict_cast(&DataType::UInt32)?;
    c.u32()?
        .iter()
        .enumerate()
        .map(|(i, v)| {
            v.ok_or_else(|| polars_err!(ComputeError: "column {} has a null at row {}", name, i))
        })
        .collect()
}

fn opt_str(df: &DataFrame, name: &str) -> PolarsResult<Vec<Option<String>>> {
    let c = df.column(name)?.strict_cast(&DataType::String)?;
    Ok(c.str()?.iter().map(|v| v.map(str::to_string)).collect())
}

fn req_str(df: &DataFrame, name: &str) -> PolarsResult<Vec<String>> {
    opt_str(df, name)?
        .into_iter()
        .enumerate()
        .map(|(i, v)| {
            v.ok_or_else(|| polars_err!(ComputeError: "column {} has a null at row {}", name, i))
        })
        .collect()
}

/// The quantity names of a samples table (its `q:` columns, in column order).
pub fn quantities_of(df: &DataFrame) -> Vec<String> {
    df.get_column_names()
        .into_iter()
        .filter_map(|c| columns::quantity_name(c.as_str()).map(str::to_string))
        .collect()
}

/// The inverse of [`samples_frame`]: the rows of a samples table, in table order, with the
/// quantity values in the order of [`quantities_of`]. The `margin*` columns are derived and not
/// read. Columns are cast strictly to their types (so integer or all-null columns from a CSV
/// reader are accepted).
pub fn outcomes_from_frame(df: &DataFrame) -> PolarsResult<Vec<SampleRow>> {
    let quantities = quantities_of(df);
    let sample = req_u32(df, columns::SAMPLE)?;
    let controller = req_str(df, columns::CONTROLLER)?;
    let status = req_str(df, columns::STATUS)?;
    let q: Vec<Vec<f64>> = quantities
        .iter()
        .map(|n| req_f64(df, &columns::quantity(n)))
        .collect::<PolarsResult<_>>()?;
    let event = opt_f64(df, columns::EVENT_TIME_S)?;
    let t_end = req_f64(df, columns::T_END_S)?;
    let steps = req_u32(df, columns::STEPS)?;
    let mut settle = Vec::new();
    let mut peak_ratio = Vec::new();
    let mut first_violation = Vec::new();
    let mut time_outside = Vec::new();
    let mut iae = Vec::new();
    for ch in 0..3 {
        settle.push(opt_f64(df, &columns::settle(ch))?);
        peak_ratio.push(req_f64(df, &columns::peak_ratio(ch))?);
        first_violation.push(opt_f64(df, &columns::first_violation(ch))?);
        time_outside.push(req_f64(df, &columns::time_outside(ch))?);
        iae.push(req_f64(df, &columns::iae(ch))?);
    }
    let mut peak = Vec::new();
    let mut rms = Vec::new();
    let mut peak_cmd = Vec::new();
    let mut sat_frac = Vec::new();
    for i in 0..3 {
        peak.push(req_f64(df, &columns::peak(i))?);
        rms.push(req_f64(df, &columns::rms(i))?);
        peak_cmd.push(req_f64(df, &columns::peak_cmd(i))?);
        sat_frac.push(req_f64(df, &columns::sat_frac(i))?);
    }
    let min_rho = req_f64(df, columns::MIN_RHO_E_M)?;
    let cause = opt_str(df, columns::DIVERGE_CAUSE)?;
    let source = opt_str(df, columns::BREACH_SOURCE)?;
    let roll = match df.column(columns::PEAK_ROLL_RAD) {
        Ok(_) => Some(opt_f64(df, columns::PEAK_ROLL_RAD)?),
        Err(_) => None,
    };

    (0..df.height())
        .map(|r| {
            let status = Status::from_name(&status[r]).ok_or_else(
                || polars_err!(ComputeError: "row {}: unknown status {:?}", r, status[r]),
            )?;
            let diverge_cause = match &cause[r] {
                None => None,
                Some(c) => Some(DivergeCause::from_name(c).ok_or_else(
                    || polars_err!(ComputeError: "row {}: unknown diverge cause {:?}", r, c),
                )?),
            };
            Ok(SampleRow {
                sample: sample[r],
                controller: controller[r].clone(),
                values: q.iter().map(|c| c[r]).collect(),
                outcome: Outcome {
                    status,
                    event_time_s: event[r],
                    t_end_s: t_end[r],
                    steps: steps[r],
                    channels: std::array::from_fn(|ch| ChannelOutcome {
                        settling_time_s: settle[ch][r],
                        peak_ratio: peak_ratio[ch][r],
                        first_violation_s: first_violation[ch][r],
                        time_outside_s: time_outside[ch][r],
                        iae: iae[ch][r],
                    }),
                    inputs: std::array::from_fn(|i| InputOutcome {
                        peak_abs: peak[i][r],
                        rms: rms[i][r],
                        peak_cmd: peak_cmd[i][r],
                        sat_frac: sat_frac[i][r],
                    }),
                    min_rho_e_m: min_rho[r],
                    diverge_cause,
                    breach_source: match source[r].as_deref() {
                        None => None,
                        Some("measured") => Some(BreachSource::Measured),
                        Some("true") => Some(BreachSource::True),
                        Some(o) => {
                            return Err(polars_err!(ComputeError: "row {}: unknown breach source {:?}", r, o))
                        }
                    },
                    // Not a column of the table (Outcome::limit_ratio): 0 when read back.
                    limit_ratio: [0.0; 4],
                    peak_roll_rad: roll.as_ref().and_then(|c| c[r]),
                },
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(seed: f64, status: Status) -> Outcome {
        let completed = matches!(status, Status::Ok | Status::BoundViolated);
        Outcome {
            status,
            event_time_s: if completed { None } else { Some(3.25 + seed) },
            t_end_s: if completed { 60.0 } else { 3.25 + seed },
            steps: (1000.0 + seed * 10.0) as u32,
            channels: std::array::from_fn(|ch| ChannelOutcome {
                settling_time_s: if completed && ch != 1 {
                    Some(seed + 0.1 * ch as f64)
                } else {
                    None
                },
                peak_ratio: 0.1 * (ch as f64 + 1.0) + seed * 0.01,
                first_violation_s: if status == Status::BoundViolated && ch == 2 {
                    Some(7.5)
                } else {
                    None
                },
                time_outside_s: if status == Status::BoundViolated && ch == 2 {
                    0.75
                } else {
                    0.0
                },
                iae: 1.0 / 3.0 + seed + ch as f64,
            }),
            inputs: std::array::from_fn(|i| InputOutcome {
                peak_abs: 10.0 * (i as f64 + 1.0) + seed,
                rms: 0.1 + 0.2 + seed,
                peak_cmd: 20.0 * (i as f64 + 1.0) + seed,
                sat_frac: 0.125 * i as f64,
            }),
            min_rho_e_m: 0.5 - seed * 1e-3,
            diverge_cause: (status == Status::Diverged)
                .then_some(DivergeCause::ALL[(seed * 10.0) as usize % 5]),
            breach_source: match status {
                Status::BarrierBreached => Some(BreachSource::Measured),
                Status::BoundViolated => Some(BreachSource::True),
                _ => None,
            },
            limit_ratio: [0.0; 4],
            peak_roll_rad: None,
        }
    }

    #[test]
    fn column_names() {
        let q = vec!["vehicle.m11".to_string(), "start.x".to_string()];
        let all = columns::all(&q);
        assert_eq!(
            &all[..6],
            [
                "sample",
                "controller",
                "status",
                "q:vehicle.m11",
                "q:start.x",
                "event_time_s"
            ]
        );
        assert_eq!(&all[6..8], ["t_end_s", "steps"]);
        assert_eq!(
            &all[8..14],
            [
                "settle_rho_s",
                "peak_ratio_rho",
                "margin_rho",
                "first_violation_rho_s",
                "time_outside_rho_s",
                "iae_rho"
            ]
        );
        assert_eq!(all[14], "settle_theta_s");
        assert_eq!(all[20], "settle_psi_s");
        assert_eq!(
            &all[26..38],
            [
                "peak_tau_u",
                "rms_tau_u",
                "peak_cmd_tau_u",
                "sat_frac_tau_u",
                "peak_tau_q",
                "rms_tau_q",
                "peak_cmd_tau_q",
                "sat_frac_tau_q",
                "peak_tau_r",
                "rms_tau_r",
                "peak_cmd_tau_r",
                "sat_frac_tau_r"
            ]
        );
        assert_eq!(
            &all[38..],
            ["min_rho_e_m", "margin", "diverge_cause", "breach_source"]
        );
        assert_eq!(samples_schema(&q).len(), all.len());
    }

    #[test]
    fn frame_layout_and_sort() {
        let q = vec!["a".to_string()];
        let rows = vec![
            SampleRow {
                sample: 1,
                controller: "ppc".into(),
                values: vec![1.5],
                outcome: outcome(1.0, Status::Ok),
            },
            SampleRow {
                sample: 0,
                controller: "ppc".into(),
                values: vec![0.5],
                outcome: outcome(0.0, Status::Diverged),
            },
            SampleRow {
                sample: 0,
                controller: "blf".into(),
                values: vec![0.5],
                outcome: outcome(2.0, Status::BoundViolated),
            },
            SampleRow {
                sample: 1,
                controller: "blf".into(),
                values: vec![1.5],
                outcome: outcome(3.0, Status::BarrierBreached),
            },
        ];
        let df = samples_frame(&q, &rows).unwrap();
        let names: Vec<String> = df
            .get_column_names()
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(names, columns::all(&q));
        assert_eq!(
            df.column("sample")
                .unwrap()
                .u32()
                .unwrap()
                .into_no_null_iter()
                .collect::<Vec<_>>(),
            [0, 0, 1, 1]
        );
        let ctrl: Vec<&str> = df
            .column("controller")
            .unwrap()
            .str()
            .unwrap()
            .iter()
            .map(Option::unwrap)
            .collect();
        assert_eq!(ctrl, ["ppc", "blf", "ppc", "blf"]);
        let status: Vec<&str> = df
            .column("status")
            .unwrap()
            .str()
            .unwrap()
            .iter()
            .map(Option::unwrap)
            .collect();
        assert_eq!(
            status,
            ["diverged", "bound_violated", "ok", "barrier_breached"]
        );
        let m: Vec<f64> = df
            .column("margin_rho")
            .unwrap()
            .f64()
            .unwrap()
            .into_no_null_iter()
            .collect();
        assert_eq!(
            m,
            [
                1.0 - 0.1,
                1.0 - (0.1 + 0.02),
                1.0 - (0.1 + 0.01),
                1.0 - (0.1 + 0.03)
            ]
        );
        // margin = min over channels = 1 - peak of psi (0.3 + ...)
        let m: Vec<f64> = df
            .column("margin")
            .unwrap()
            .f64()
            .unwrap()
            .into_no_null_iter()
            .collect();
        assert_eq!(m[0], 1.0 - 0.30000000000000004);
        let s: Vec<Option<f64>> = df
            .column("settle_rho_s")
            .unwrap()
            .f64()
            .unwrap()
            .iter()
            .collect();
        assert_eq!(s, [None, Some(2.0), Some(1.0), None]);
        assert_eq!(df.column("steps").unwrap().dtype(), &DataType::UInt32);
        let c: Vec<Option<&str>> = df
            .column("diverge_cause")
            .unwrap()
            .str()
            .unwrap()
            .iter()
            .collect();
        assert_eq!(c, [Some("non_finite"), None, None, None]);
    }

    #[test]
    fn round_trip_is_exact() {
        let q = vec!["vehicle.m11".to_string(), "sea.current".to_string()];
        let statuses = Status::ALL;
        let mut rows = Vec::new();
        for s in 0..7u32 {
            for (c, name) in ["ppc", "blf-ppc"].iter().enumerate() {
                let seed = s as f64 * 0.37 + c as f64 * 1e-9;
                rows.push(SampleRow {
                    sample: s,
                    controller: name.to_string(),
                    values: vec![seed.sin() * 1e-7, -(seed + 0.1).exp()],
                    outcome: outcome(seed, statuses[(s as usize + c) % 5]),
                });
            }
        }
        let df = samples_frame(&q, &rows).unwrap();
        assert_eq!(quantities_of(&df), q);
        let back = outcomes_from_frame(&df).unwrap();
        assert_eq!(back, rows);
    }

    #[test]
    fn errors() {
        let q = vec!["a".to_string()];
        let row = SampleRow {
            sample: 0,
            controller: "x".into(),
            values: vec![],
            outcome: outcome(0.0, Status::Ok),
        };
        assert!(samples_frame(&q, std::slice::from_ref(&row)).is_err());
        let row = SampleRow {
            values: vec![1.0],
            ..row
        };
        assert!(samples_frame(&q, &[row.clone(), row.clone()]).is_err());
        let mut df = samples_frame(&q, &[row]).unwrap();
        df.with_column(Column::new("status".into(), ["nope"]))
            .unwrap();
        assert!(outcomes_from_frame(&df).is_err());
    }
}
