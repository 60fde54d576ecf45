//! Why runs fail: per controller, every run that left its funnel gets one cause (how it ended),
//! the time of that event, and for each cause the sampled quantities whose values shift most
//! between the failing runs of that cause and the passing (`ok`) runs.
//!
//! **Cause** of a run (status other than `ok`), from how it ended:
//! - `infeasible_at_t0`: the start is outside a funnel (time 0);
//! - `diverged_<cause>`: a divergence limit ([`DivergeCause::name`]: `non_finite`, `position`,
//!   `pitch`, `speed`, `rate`), at `event_time_s`;
//! - `barrier_<ch>`: a barrier breach in channel `<ch>` (`rho`, `theta`, `psi`): the channel with
//!   the earliest `first_violation_<ch>_s` (ties: channel order), at `event_time_s`;
//! - `funnel_<ch>`: the run reached the horizon but left a funnel (`bound_violated`): the channel
//!   left first (earliest `first_violation_<ch>_s`), at that first violation.
//!
//! **Time** of a failure [s]: `event_time_s` when the run stopped, else the earliest first
//! violation. Its quantiles use [`super::quantile_linear`] (linear, as the summary).
//!
//! **Shift** of a quantity for a cause: Cliff's delta `δ = P(X_f > X_p) - P(X_f < X_p)` of the
//! quantity's value `X_f` in a failing run of the cause against `X_p` in a passing run, computed
//! exactly from the average ranks of the pooled values (Mann-Whitney U: `δ = 2U/(n_f n_p) - 1`).
//! It lies in [-1, 1]: +1 when every failing run has a larger value than every passing run, 0
//! when the two groups do not differ in rank; it is unchanged by any increasing transform of the
//! quantity, so quantities with different units compare. Undefined (null) without a failing or a
//! passing run.

use polars::prelude::*;

use super::frame::{columns, SampleRow};
use super::requirements::quantile_linear;
use crate::sim::{BreachSource, DivergeCause, Outcome, Status};

/// The channel names, in channel order.
const CHANNELS: [&str; 3] = ["rho", "theta", "psi"];

/// The failure-time quantiles of the table: (column, probability).
pub const TIME_QUANTILES: [(&str, f64); 5] = [
    ("time_p05_s", 0.05),
    ("time_p25_s", 0.25),
    ("time_p50_s", 0.50),
    ("time_p75_s", 0.75),
    ("time_p95_s", 0.95),
];

/// The cause of the passing runs in the table (`ok`).
pub const OK: &str = "ok";
/// The pseudo-cause of every failing run together in the shift table.
pub const ANY: &str = "any";

/// Why a run failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Cause {
    Infeasible,
    Diverged(DivergeCause),
    Barrier(usize),
    Funnel(usize),
}

impl Cause {
    /// Every cause, in the table's tie-break order.
    pub fn all() -> Vec<Cause> {
        let mut v = vec![Cause::Infeasible];
        v.extend(DivergeCause::ALL.into_iter().map(Cause::Diverged));
        v.extend((0..3).map(Cause::Barrier));
        v.extend((0..3).map(Cause::Funnel));
        v
    }

    /// The position of this cause in [`Cause::all`] (without building the list: it is taken once
    /// per run of a table).
    pub fn index(self) -> usize {
        let nd = DivergeCause::ALL.len();
        match self {
            Cause::Infeasible => 0,
            Cause::Diverged(d) => {
                1 + DivergeCause::ALL
                    .iter()
                    .position(|x| *x == d)
                    .expect("every divergence cause is in DivergeCause::ALL")
            }
            Cause::Barrier(ch) => 1 + nd + ch,
            Cause::Funnel(ch) => 1 + nd + 3 + ch,
        }
    }

    /// The name in the table: `infeasible_at_t0`, `diverged_pitch`, `barrier_theta`, `funnel_rho`.
    pub fn name(self) -> String {
        match self {
            Cause::Infeasible => "infeasible_at_t0".into(),
            Cause::Diverged(c) => format!("diverged_{}", c.name()),
            Cause::Barrier(ch) => format!("barrier_{}", CHANNELS[ch]),
            Cause::Funnel(ch) => format!("funnel_{}", CHANNELS[ch]),
        }
    }

    pub fn from_name(s: &str) -> Option<Cause> {
        Cause::all().into_iter().find(|c| c.name() == s)
    }

    /// The status of the runs with this cause.
    pub fn status(self) -> Status {
        match self {
            Cause::Infeasible => Status::InfeasibleAtT0,
            Cause::Diverged(_) => Status::Diverged,
            Cause::Barrier(_) => Status::BarrierBreached,
            Cause::Funnel(_) => Status::BoundViolated,
        }
    }

    /// The channel (funnel and barrier causes).
    pub fn channel(self) -> Option<&'static str> {
        match self {
            Cause::Barrier(ch) | Cause::Funnel(ch) => Some(CHANNELS[ch]),
            _ => None,
        }
    }

    /// What the runs with this cause do, as a verb phrase ("end at the pitch limit").
    pub fn phrase(self) -> String {
        match self {
            Cause::Infeasible => "start outside a funnel".into(),
            Cause::Diverged(DivergeCause::NonFinite) => "end in non-finite values".into(),
            Cause::Diverged(DivergeCause::Position) => "end at the position limit".into(),
            Cause::Diverged(DivergeCause::Pitch) => "end at the pitch limit".into(),
            Cause::Diverged(DivergeCause::Speed) => "end at the speed limit".into(),
            Cause::Diverged(DivergeCause::Rate) => "end at the angular-rate limit".into(),
            Cause::Diverged(DivergeCause::Roll) => "end at the roll limit".into(),
            Cause::Diverged(DivergeCause::LawNonFinite) => {
                "end in non-finite values of the law file".into()
            }
            Cause::Barrier(ch) => format!("end at the {} barrier", CHANNELS[ch]),
            Cause::Funnel(ch) => format!("leave the {} funnel first", CHANNELS[ch]),
        }
    }
}

/// The channel left first (earliest first violation; ties: channel order).
pub fn first_channel(o: &Outcome) -> Option<usize> {
    (0..3)
        .filter_map(|ch| o.channels[ch].first_violation_s.map(|t| (ch, t)))
        .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
        .map(|(ch, _)| ch)
}

/// The cause and time [s] of a failing run; `None` for an `ok` run.
pub fn cause_of(o: &Outcome) -> Option<(Cause, f64)> {
    let first = first_channel(o);
    let first_t = first.and_then(|ch| o.channels[ch].first_violation_s);
    let event = o.event_time_s;
    let cause = match o.status {
        Status::Ok => return None,
        Status::InfeasibleAtT0 => Cause::Infeasible,
        Status::Diverged => Cause::Diverged(o.diverge_cause.unwrap_or(DivergeCause::NonFinite)),
        Status::BarrierBreached => Cause::Barrier(first.unwrap_or_else(|| worst_channel(o))),
        Status::BoundViolated => Cause::Funnel(first.unwrap_or_else(|| worst_channel(o))),
    };
    let t = event.or(first_t).unwrap_or(o.t_end_s);
    Some((cause, t))
}

/// The channel with the largest peak ratio (fallback when no first violation was recorded).
fn worst_channel(o: &Outcome) -> usize {
    (0..3)
        .max_by(|&a, &b| {
            o.channels[a]
                .peak_ratio
                .total_cmp(&o.channels[b].peak_ratio)
                .then(b.cmp(&a))
        })
        .unwrap_or(0)
}

/// One row of the failures table.
#[derive(Debug, Clone, PartialEq)]
pub struct CauseRow {
    pub controller: String,
    /// [`Cause::name`], or [`OK`] for the passing runs.
    pub cause: String,
    pub cause_kind: Option<Cause>,
    /// Runs with this cause.
    pub n: u32,
    /// All runs of the controller.
    pub runs: u32,
    /// `n / runs`.
    pub share_of_runs: f64,
    /// `n / failing runs` (null for `ok` or without failures).
    pub share_of_failures: Option<f64>,
    /// Runs whose funnel breach was seen by the barrier (`breach_source = measured`) / only in
    /// the true errors (`true`).
    pub n_measured: u32,
    pub n_true: u32,
    /// Runs of this cause whose first funnel left was rho, theta, psi.
    pub n_first: [u32; 3],
    /// Failure-time min, quantiles ([`TIME_QUANTILES`]), max [s] (null for `ok`).
    pub time_min_s: Option<f64>,
    pub time_q_s: [Option<f64>; 5],
    pub time_max_s: Option<f64>,
}

/// One row of the shift table.
#[derive(Debug, Clone, PartialEq)]
pub struct ShiftRow {
    pub controller: String,
    /// [`Cause::name`] or [`ANY`].
    pub cause: String,
    pub quantity: String,
    pub n_fail: u32,
    pub n_pass: u32,
    pub median_fail: Option<f64>,
    pub median_pass: Option<f64>,
    /// Cliff's delta (module docs).
    pub delta: Option<f64>,
    /// 1 = largest |delta| of this (controller, cause).
    pub rank: u32,
}

/// Cliff's delta of `a` against `b` (module docs); `None` when either is empty.
pub fn cliffs_delta(a: &[f64], b: &[f64]) -> Option<f64> {
    let mut b = b.to_vec();
    b.sort_by(f64::total_cmp);
    cliffs_delta_sorted(a, &b)
}

/// [`cliffs_delta`] against `b` sorted ascending (no NaN): `2U = sum over a of 2 #(b < x) +
/// #(b = x)`, counted by binary search, which is the Mann-Whitney U of the pooled average ranks
/// exactly (both are sums of half-integers), without ranking the pooled values.
pub fn cliffs_delta_sorted(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let two_u: u64 = a
        .iter()
        .map(|&x| {
            let lt = b.partition_point(|&y| y < x);
            let le = b.partition_point(|&y| y <= x);
            (2 * lt + (le - lt)) as u64
        })
        .sum();
    let (na, nb) = (a.len() as f64, b.len() as f64);
    Some((two_u as f64 / (na * nb) - 1.0).clamp(-1.0, 1.0))
}

/// The median of `v` sorted ascending.
fn median_sorted(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| quantile_linear(v, 0.5))
}

fn median(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    Some(quantile_linear(&s, 0.5))
}

/// What the failure table needs of one run, in 16 bytes (10^7 runs: 160 MB): its cause and time
/// ([`cause_of`]), where its funnel breach was seen, and the channel it left first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunClass {
    /// The failure time [s] (0 for an `ok` run).
    time_s: f64,
    /// 0: `ok`; k + 1: `Cause::all()[k]`.
    cause: u8,
    /// 0: never; 1: measured; 2: true only.
    source: u8,
    /// 0: no funnel left; ch + 1: channel `ch` first.
    first: u8,
}

impl RunClass {
    pub fn of(o: &Outcome) -> RunClass {
        let (cause, time_s) = match cause_of(o) {
            Some((k, t)) => (k.index() as u8 + 1, t),
            None => (0, 0.0),
        };
        RunClass {
            time_s,
            cause,
            source: match o.breach_source {
                None => 0,
                Some(BreachSource::Measured) => 1,
                Some(BreachSource::True) => 2,
            },
            first: first_channel(o).map_or(0, |ch| ch as u8 + 1),
        }
    }

    /// The cause and time [s] ([`cause_of`]); `None` for an `ok` run.
    pub fn cause(&self) -> Option<(Cause, f64)> {
        (self.cause > 0).then(|| (Cause::all()[self.cause as usize - 1], self.time_s))
    }

    /// Whether the run failed (any cause).
    pub fn failed(&self) -> bool {
        self.cause > 0
    }

    /// Where the funnel breach was seen.
    pub fn breach_source(&self) -> Option<BreachSource> {
        match self.source {
            1 => Some(BreachSource::Measured),
            2 => Some(BreachSource::True),
            _ => None,
        }
    }

    /// The channel left first ([`first_channel`]).
    pub fn first(&self) -> Option<usize> {
        (self.first > 0).then(|| self.first as usize - 1)
    }
}

/// The classes of `rows` per controller (in the order of `controllers`; rows of other
/// controllers are ignored), each in row order.
pub fn classify(rows: &[SampleRow], controllers: &[String]) -> Vec<Vec<RunClass>> {
    let mut out = vec![Vec::new(); controllers.len()];
    for r in rows {
        if let Some(c) = controllers.iter().position(|c| *c == r.controller) {
            out[c].push(RunClass::of(&r.outcome));
        }
    }
    out
}

/// The failures and the shifts of `rows`, per controller (in the order of `controllers`), with
/// the quantity values of `rows` in the order of `quantities`. Causes of a controller are ordered
/// by count (descending; ties: [`Cause::all`] order), then [`OK`]; only causes with a run appear,
/// and `ok` always. Shifts: per controller, for each cause with a run, then [`ANY`] (when any run
/// failed), every quantity, by |delta| descending (nulls last; ties: quantity order).
pub fn failures(
    rows: &[SampleRow],
    controllers: &[String],
    quantities: &[String],
) -> (Vec<CauseRow>, Vec<ShiftRow>) {
    let classes = classify(rows, controllers);
    failures_of(&classes, controllers, quantities, |c, j| {
        Ok(rows
            .iter()
            .filter(|r| r.controller == controllers[c])
            .map(|r| r.values[j])
            .collect())
    })
    .expect("reading rows cannot fail")
}

/// [`failures`] from the classes of each controller's runs ([`classify`]) and a reader of the
/// values of quantity `j` over controller `c`'s runs, in the same order as its classes (NaN for a
/// missing value): one quantity column in memory at a time.
pub fn failures_of(
    classes: &[Vec<RunClass>],
    controllers: &[String],
    quantities: &[String],
    mut values: impl FnMut(usize, usize) -> PolarsResult<Vec<f64>>,
) -> PolarsResult<(Vec<CauseRow>, Vec<ShiftRow>)> {
    let mut out = Vec::new();
    let mut shifts = Vec::new();
    for (ci, c) in controllers.iter().enumerate() {
        let classified = &classes[ci];
        let runs = classified.len() as u32;
        let n_fail = classified.iter().filter(|x| x.failed()).count() as u32;
        let mut count = vec![0u32; Cause::all().len() + 1];
        for x in classified {
            count[x.cause as usize] += 1;
        }
        // (cause, its code, runs)
        let mut causes: Vec<(Cause, u8, u32)> = Cause::all()
            .into_iter()
            .enumerate()
            .map(|(k, c)| (c, k as u8 + 1, count[k + 1]))
            .filter(|x| x.2 > 0)
            .collect();
        // Stable: ties keep the order of Cause::all.
        causes.sort_by_key(|x| std::cmp::Reverse(x.2));
        // The groups whose quantities are compared with the passing runs: each cause, then all
        // failures together.
        let mut groups: Vec<(String, Vec<u32>)> = Vec::new();
        for &(k, code, n) in &causes {
            let idx: Vec<u32> = (0..classified.len() as u32)
                .filter(|&i| classified[i as usize].cause == code)
                .collect();
            let mut times: Vec<f64> = idx.iter().map(|&i| classified[i as usize].time_s).collect();
            times.sort_by(f64::total_cmp);
            let src = |s: BreachSource| {
                idx.iter()
                    .filter(|&&i| classified[i as usize].breach_source() == Some(s))
                    .count() as u32
            };
            out.push(CauseRow {
                controller: c.clone(),
                cause: k.name(),
                cause_kind: Some(k),
                n,
                runs,
                share_of_runs: n as f64 / runs as f64,
                share_of_failures: Some(n as f64 / n_fail as f64),
                n_measured: src(BreachSource::Measured),
                n_true: src(BreachSource::True),
                n_first: std::array::from_fn(|ch| {
                    idx.iter()
                        .filter(|&&i| classified[i as usize].first() == Some(ch))
                        .count() as u32
                }),
                time_min_s: times.first().copied(),
                time_q_s: TIME_QUANTILES.map(|(_, p)| Some(quantile_linear(&times, p))),
                time_max_s: times.last().copied(),
            });
            groups.push((k.name(), idx));
        }
        if n_fail > 0 {
            let idx: Vec<u32> = (0..classified.len() as u32)
                .filter(|&i| classified[i as usize].failed())
                .collect();
            groups.push((ANY.to_string(), idx));
        }
        let pass: Vec<u32> = (0..classified.len() as u32)
            .filter(|&i| !classified[i as usize].failed())
            .collect();
        // One quantity column at a time, for every group of this controller.
        let mut per_group: Vec<Vec<ShiftRow>> = vec![Vec::new(); groups.len()];
        if !groups.is_empty() {
            for (j, q) in quantities.iter().enumerate() {
                let v = values(ci, j)?;
                if v.len() != classified.len() {
                    polars_bail!(ShapeMismatch: "{} values of {} for {} runs of {}", v.len(), q, classified.len(), c);
                }
                let mut b: Vec<f64> = pass
                    .iter()
                    .map(|&i| v[i as usize])
                    .filter(|x| !x.is_nan())
                    .collect();
                b.sort_by(f64::total_cmp);
                let median_pass = median_sorted(&b);
                for (g, (cause, idx)) in groups.iter().enumerate() {
                    let a: Vec<f64> = idx
                        .iter()
                        .map(|&i| v[i as usize])
                        .filter(|x| !x.is_nan())
                        .collect();
                    per_group[g].push(ShiftRow {
                        controller: c.to_string(),
                        cause: cause.clone(),
                        quantity: q.clone(),
                        n_fail: a.len() as u32,
                        n_pass: b.len() as u32,
                        median_fail: median(&a),
                        median_pass,
                        delta: cliffs_delta_sorted(&a, &b),
                        rank: 0,
                    });
                }
            }
        }
        for v in per_group {
            shifts.extend(ranked(v));
        }
        let n_ok = runs - n_fail;
        out.push(CauseRow {
            controller: c.clone(),
            cause: OK.into(),
            cause_kind: None,
            n: n_ok,
            runs,
            share_of_runs: if runs == 0 {
                f64::NAN
            } else {
                n_ok as f64 / runs as f64
            },
            share_of_failures: None,
            n_measured: 0,
            n_true: 0,
            n_first: [0; 3],
            time_min_s: None,
            time_q_s: [None; 5],
            time_max_s: None,
        });
    }
    Ok((out, shifts))
}

/// The shift rows of one (controller, cause) by |delta| descending, ranked.
fn ranked(mut v: Vec<ShiftRow>) -> Vec<ShiftRow> {
    // Stable: ties keep the quantity order; nulls last.
    v.sort_by(|a, b| match (a.delta, b.delta) {
        (Some(x), Some(y)) => y.abs().total_cmp(&x.abs()),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => std::cmp::Ordering::Equal,
    });
    for (i, r) in v.iter_mut().enumerate() {
        r.rank = i as u32 + 1;
    }
    v
}

/// Column names of the failures table.
pub mod col {
    pub const CAUSE: &str = "cause";
    pub const STATUS: &str = "status";
    pub const CHANNEL: &str = "channel";
    pub const N: &str = "n";
    pub const RUNS: &str = "runs";
    pub const SHARE_OF_RUNS: &str = "share_of_runs";
    pub const SHARE_OF_FAILURES: &str = "share_of_failures";
    pub const N_MEASURED: &str = "n_measured";
    pub const N_TRUE: &str = "n_true";
    pub const TIME_MIN_S: &str = "time_min_s";
    pub const TIME_MAX_S: &str = "time_max_s";
    /// `n_first_<ch>`.
    pub fn n_first(ch: &str) -> String {
        format!("n_first_{ch}")
    }
}

/// The failures table (`failures.parquet`): one row per [`CauseRow`], columns `controller`,
/// `cause`, `status`, `channel` (nullable), `n`, `runs`, `share_of_runs`, `share_of_failures`
/// (nullable), `n_measured`, `n_true`, `n_first_rho`, `n_first_theta`, `n_first_psi`,
/// `time_min_s`, `time_p05_s` ... `time_p95_s`, `time_max_s` (nullable for `ok`).
pub fn failures_frame(rows: &[CauseRow]) -> PolarsResult<DataFrame> {
    let u = |name: &str, f: &dyn Fn(&CauseRow) -> u32| {
        Column::new(name.into(), rows.iter().map(f).collect::<Vec<u32>>())
    };
    let fo = |name: &str, f: &dyn Fn(&CauseRow) -> Option<f64>| {
        Column::new(
            name.into(),
            rows.iter().map(f).collect::<Vec<Option<f64>>>(),
        )
    };
    let mut cols = vec![
        Column::new(
            columns::CONTROLLER.into(),
            rows.iter()
                .map(|r| r.controller.as_str())
                .collect::<Vec<_>>(),
        ),
        Column::new(
            col::CAUSE.into(),
            rows.iter().map(|r| r.cause.as_str()).collect::<Vec<_>>(),
        ),
        Column::new(
            col::STATUS.into(),
            rows.iter()
                .map(|r| r.cause_kind.map_or(Status::Ok, Cause::status).name())
                .collect::<Vec<_>>(),
        ),
        Column::new(
            col::CHANNEL.into(),
            rows.iter()
                .map(|r| r.cause_kind.and_then(Cause::channel))
                .collect::<Vec<Option<&str>>>(),
        ),
        u(col::N, &|r| r.n),
        u(col::RUNS, &|r| r.runs),
        fo(col::SHARE_OF_RUNS, &|r| Some(r.share_of_runs)),
        fo(col::SHARE_OF_FAILURES, &|r| r.share_of_failures),
        u(col::N_MEASURED, &|r| r.n_measured),
        u(col::N_TRUE, &|r| r.n_true),
    ];
    for (ch, name) in CHANNELS.iter().enumerate() {
        cols.push(u(&col::n_first(name), &|r| r.n_first[ch]));
    }
    cols.push(fo(col::TIME_MIN_S, &|r| r.time_min_s));
    for (k, (name, _)) in TIME_QUANTILES.iter().enumerate() {
        cols.push(fo(name, &|r| r.time_q_s[k]));
    }
    cols.push(fo(col::TIME_MAX_S, &|r| r.time_max_s));
    DataFrame::new(rows.len(), cols)
}

/// The shift table (`failure_shifts.parquet`): one row per [`ShiftRow`], columns `controller`,
/// `cause`, `quantity`, `n_fail`, `n_pass`, `median_fail`, `median_pass`, `cliffs_delta`
/// (nullable), `rank`.
pub fn shifts_frame(rows: &[ShiftRow]) -> PolarsResult<DataFrame> {
    let s = |name: &str, f: &dyn Fn(&ShiftRow) -> &str| {
        Column::new(name.into(), rows.iter().map(f).collect::<Vec<&str>>())
    };
    let u = |name: &str, f: &dyn Fn(&ShiftRow) -> u32| {
        Column::new(name.into(), rows.iter().map(f).collect::<Vec<u32>>())
    };
    let fo = |name: &str, f: &dyn Fn(&ShiftRow) -> Option<f64>| {
        Column::new(
            name.into(),
            rows.iter().map(f).collect::<Vec<Option<f64>>>(),
        )
    };
    DataFrame::new(
        rows.len(),
        vec![
            s(columns::CONTROLLER, &|r| &r.controller),
            s(col::CAUSE, &|r| &r.cause),
            s("quantity", &|r| &r.quantity),
            u("n_fail", &|r| r.n_fail),
            u("n_pass", &|r| r.n_pass),
            fo("median_fail", &|r| r.median_fail),
            fo("median_pass", &|r| r.median_pass),
            fo("cliffs_delta", &|r| r.delta),
            u("rank", &|r| r.rank),
        ],
    )
}

/// Both tables from the classes of each controller's runs ([`classify`] of the table's rows,
/// e.g. batch by batch) and the table itself for the quantity columns (read one at a time, in
/// table order, which must be the order of the classes).
pub fn failure_tables_of(
    classes: &[Vec<RunClass>],
    table: &super::table::SampleTable,
    controllers: &[String],
    quantities: &[String],
) -> PolarsResult<(DataFrame, DataFrame)> {
    let (c, s) = failures_of(classes, controllers, quantities, |c, j| {
        Ok(table
            .f64_of(&controllers[c], &columns::quantity(&quantities[j]))?
            .into_iter()
            .map(|v| v.unwrap_or(f64::NAN))
            .collect())
    })?;
    Ok((failures_frame(&c)?, shifts_frame(&s)?))
}

/// Both tables of `rows` (the samples table's rows), per controller.
pub fn failure_tables(
    rows: &[SampleRow],
    controllers: &[String],
    quantities: &[String],
) -> PolarsResult<(DataFrame, DataFrame)> {
    let (c, s) = failures(rows, controllers, quantities);
    Ok((failures_frame(&c)?, shifts_frame(&s)?))
}

/// The one-sentence answer for controller `c` from its rows of the failures table (`n`, `runs`,
/// `cause`, time quantiles): "38 % of tblf's runs (9 of 24) end at the pitch limit, between
/// t = 4.1 and t = 9.8 s (5th to 95th percentile)". The top cause is the first failure row of the
/// controller (the table orders them by count). Where the 5th and 95th percentiles print the same
/// (always so for a single run), one time is given: "..., at t = 3 s".
pub fn headline(rows: &[CauseRow], c: &str) -> String {
    let mine: Vec<&CauseRow> = rows.iter().filter(|r| r.controller == c).collect();
    let runs = mine.first().map_or(0, |r| r.runs);
    let Some(top) = mine.iter().find(|r| r.cause_kind.is_some()) else {
        return format!("None of {c}'s {runs} runs left its funnel.");
    };
    let kind = top.cause_kind.expect("a failure row");
    let pct = fmt_pct(top.share_of_runs);
    let (a, b) = (top.time_q_s[0], top.time_q_s[4]);
    let when = match (a, b) {
        (Some(a), Some(b)) if fmt_t(a) != fmt_t(b) => format!(
            ", between t = {} and t = {} s (5th to 95th percentile)",
            fmt_t(a),
            fmt_t(b)
        ),
        (Some(a), _) => format!(", at t = {} s", fmt_t(a)),
        _ => String::new(),
    };
    let mut s = format!(
        "{pct} of {c}'s runs ({} of {runs}) {}{when}.",
        top.n,
        kind.phrase()
    );
    let others: Vec<String> = mine
        .iter()
        .filter(|r| r.cause_kind.is_some() && r.cause != top.cause)
        .filter_map(|r| Some(format!("{} {}", r.n, r.cause_kind?.phrase())))
        .collect();
    if !others.is_empty() {
        s.push_str(&format!(" Other failures: {}.", others.join(", ")));
    }
    s
}

/// A share as a percentage in the headline (no decimals from 10 %, one below).
pub fn fmt_pct(share: f64) -> String {
    let p = 100.0 * share;
    if p >= 10.0 || p == 0.0 {
        format!("{p:.0} %")
    } else {
        format!("{p:.1} %")
    }
}

/// A time in the headline [s], to 0.01 s.
pub fn fmt_t(t: f64) -> String {
    let s = format!("{t:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The rows of a failures table read back (the inverse of [`failures_frame`], for readers).
pub fn cause_rows_from_frame(df: &DataFrame) -> PolarsResult<Vec<CauseRow>> {
    let s = |name: &str| -> PolarsResult<Vec<Option<String>>> {
        let c = df.column(name)?.strict_cast(&DataType::String)?;
        Ok(c.str()?.iter().map(|v| v.map(str::to_string)).collect())
    };
    let u = |name: &str| -> PolarsResult<Vec<u32>> {
        let c = df.column(name)?.strict_cast(&DataType::UInt32)?;
        Ok(c.u32()?.iter().map(|v| v.unwrap_or(0)).collect())
    };
    let f = |name: &str| -> PolarsResult<Vec<Option<f64>>> {
        let c = df.column(name)?.strict_cast(&DataType::Float64)?;
        Ok(c.f64()?.iter().collect())
    };
    let ctrl = s(columns::CONTROLLER)?;
    let cause = s(col::CAUSE)?;
    let n = u(col::N)?;
    let runs = u(col::RUNS)?;
    let sr = f(col::SHARE_OF_RUNS)?;
    let sf = f(col::SHARE_OF_FAILURES)?;
    let nm = u(col::N_MEASURED)?;
    let nt = u(col::N_TRUE)?;
    let nf: Vec<Vec<u32>> = CHANNELS
        .iter()
        .map(|ch| u(&col::n_first(ch)))
        .collect::<PolarsResult<_>>()?;
    let tmin = f(col::TIME_MIN_S)?;
    let tq: Vec<Vec<Option<f64>>> = TIME_QUANTILES
        .iter()
        .map(|(name, _)| f(name))
        .collect::<PolarsResult<_>>()?;
    let tmax = f(col::TIME_MAX_S)?;
    Ok((0..df.height())
        .map(|i| {
            let cause = cause[i].clone().unwrap_or_default();
            CauseRow {
                controller: ctrl[i].clone().unwrap_or_default(),
                cause_kind: Cause::from_name(&cause),
                cause,
                n: n[i],
                runs: runs[i],
                share_of_runs: sr[i].unwrap_or(f64::NAN),
                share_of_failures: sf[i],
                n_measured: nm[i],
                n_true: nt[i],
                n_first: std::array::from_fn(|ch| nf[ch][i]),
                time_min_s: tmin[i],
                time_q_s: std::array::from_fn(|k| tq[k][i]),
                time_max_s: tmax[i],
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cliffs_delta_exact() {
        assert_eq!(cliffs_delta(&[3.0, 4.0], &[1.0, 2.0]), Some(1.0));
        assert_eq!(cliffs_delta(&[1.0, 2.0], &[3.0, 4.0]), Some(-1.0));
        // Pairs: (2,1) >, (2,3) <, (4,1) >, (4,3) > -> (3 - 1) / 4
        assert_eq!(cliffs_delta(&[2.0, 4.0], &[1.0, 3.0]), Some(0.5));
        // A tie counts half: (1,1) =, (1,0) > -> 1/2
        assert_eq!(cliffs_delta(&[1.0], &[1.0, 0.0]), Some(0.5));
        assert_eq!(cliffs_delta(&[], &[1.0]), None);
    }

    #[test]
    fn cause_index_is_the_position_in_all() {
        for (i, c) in Cause::all().into_iter().enumerate() {
            assert_eq!(c.index(), i, "{c:?}");
        }
    }

    #[test]
    fn cause_names_round_trip() {
        for c in Cause::all() {
            assert_eq!(Cause::from_name(&c.name()), Some(c));
        }
        assert_eq!(
            Cause::Diverged(DivergeCause::Pitch).name(),
            "diverged_pitch"
        );
        assert_eq!(fmt_t(4.10), "4.1");
        assert_eq!(fmt_t(12.0), "12");
        assert_eq!(fmt_pct(0.4), "40 %");
        assert_eq!(fmt_pct(0.05), "5.0 %");
    }
}
