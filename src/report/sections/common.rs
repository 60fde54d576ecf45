//! What the sections share: the names, symbols and units of the error channels and inputs, the
//! status colours and words, number formatting for tables, units and labels of quantities and
//! metrics, and the rows of one controller.

use super::super::data::RunData;
use super::super::svg::fmt_sig;
use crate::channels::{ErrorChannel, Input};
use crate::sim::Status;
use crate::stats::columns;

/// Error channels as the sections spell them: (plain name, symbol, unit, funnel symbol), from
/// [`ErrorChannel`].
pub const ERROR_CHANNELS: [(&str, &str, &str, &str); 3] = {
    const fn of(c: ErrorChannel) -> (&'static str, &'static str, &'static str, &'static str) {
        (c.name(), c.symbol(), c.unit(), c.funnel_symbol())
    }
    [
        of(ErrorChannel::Rho),
        of(ErrorChannel::Theta),
        of(ErrorChannel::Psi),
    ]
};
/// Inputs: (plain name, symbol, unit), from [`Input`].
pub const INPUTS: [(&str, &str, &str); 3] = {
    const fn of(i: Input) -> (&'static str, &'static str, &'static str) {
        (i.name(), i.symbol(), i.unit())
    }
    [of(Input::TauU), of(Input::TauQ), of(Input::TauR)]
};
/// Most points of a plotted line.
pub const PLOT_POINTS: usize = 400;
/// Most points of a plotted line in a worst case.
pub const CASE_POINTS: usize = 200;
/// The colour of funnel boundaries.
pub const FUNNEL_COLOR: &str = "#222";
/// The colour of the reference path.
pub const REF_COLOR: &str = "#222";

pub fn status_color(s: Status) -> &'static str {
    match s {
        Status::Ok => "#009E73",
        Status::BoundViolated => "#E69F00",
        Status::BarrierBreached => "#D55E00",
        Status::Diverged => "#CC79A7",
        Status::InfeasibleAtT0 => "#7f7f7f",
    }
}

pub fn status_label(s: Status) -> &'static str {
    match s {
        Status::Ok => "ok",
        Status::BoundViolated => "bound violated",
        Status::BarrierBreached => "barrier breached",
        Status::Diverged => "diverged",
        Status::InfeasibleAtT0 => "infeasible at t0",
    }
}

/// A number with `sig` significant digits, or a dash.
pub fn opt(v: Option<f64>, sig: usize) -> String {
    match v {
        Some(x) => fmt_sig(x, sig),
        None => "–".into(),
    }
}

/// A fraction as a percentage, or a dash.
pub fn pct(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => {
            let p = 100.0 * x;
            if p != 0.0 && p.abs() < 0.1 {
                format!("{} %", fmt_sig(p, 2))
            } else {
                format!("{p:.1} %")
            }
        }
        _ => "–".into(),
    }
}

/// The quantity's unit, from the catalogue (empty for a name not in it).
pub fn quantity_unit(name: &str) -> &'static str {
    crate::study::quantity::quantity_unit(name)
}

/// An axis label with its unit in brackets (`[-]` when it has none).
pub fn with_unit(label: &str, unit: &str) -> String {
    if unit.is_empty() {
        format!("{label} [-]")
    } else {
        format!("{label} [{unit}]")
    }
}

/// A metric of the samples table in words, with its unit.
pub fn metric_label(m: &str) -> String {
    if m == columns::MARGIN {
        return "robustness margin 1 − max |z|/β [-]".into();
    }
    for (j, (name, sym, unit, beta)) in ERROR_CHANNELS.iter().enumerate() {
        if m == columns::peak_ratio(j) {
            return format!("peak |{sym}|/{beta} [-]");
        }
        if m == columns::settle(j) {
            return format!("settling time of {sym} [s]");
        }
        if m == columns::iae(j) {
            return format!("IAE of {sym} [{unit} s]");
        }
        if m == columns::margin(j) {
            return format!("margin of {name} [-]");
        }
    }
    for (i, (_, sym, unit)) in INPUTS.iter().enumerate() {
        if m == columns::peak(i) {
            return format!("peak |{sym}| [{unit}]");
        }
        if m == columns::rms(i) {
            return format!("RMS {sym} [{unit}]");
        }
    }
    m.to_string()
}

/// The rows of the samples table that belong to controller `c`.
pub fn rows_of(d: &RunData, c: &str) -> Vec<usize> {
    (0..d.rows.len())
        .filter(|&i| d.rows[i].controller == c)
        .collect()
}

/// How the nominal run (sample 0) of controller `c` ended, as HTML.
pub fn nominal_caption(d: &RunData, c: &str) -> String {
    use std::fmt::Write;
    match d.rows.iter().find(|r| r.controller == c && r.sample == 0) {
        Some(r) => {
            let o = &r.outcome;
            let mut s = format!("nominal run: <strong>{}</strong>", status_label(o.status));
            if let Some(t) = o.event_time_s {
                let _ = write!(s, " at t = {} s", fmt_sig(t, 4));
            }
            if let Some(cause) = o.diverge_cause {
                let _ = write!(s, " ({})", cause.name());
            }
            let _ = write!(s, ", margin {}", fmt_sig(o.margin(), 3));
            s
        }
        None => "nominal run not in the samples table".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::SENSITIVITY_METRICS;

    #[test]
    fn units_and_labels() {
        assert_eq!(quantity_unit("vehicle.m11"), "kg");
        assert_eq!(quantity_unit("initial.psi"), "rad");
        assert_eq!(quantity_unit("disturbance.q.sines.1.amp"), "rad/s²");
        assert_eq!(quantity_unit("disturbance.u.gm_tau_s"), "s");
        assert_eq!(quantity_unit("nope"), "");
        assert_eq!(metric_label("settle_rho_s"), "settling time of ρ_e [s]");
        assert_eq!(metric_label("peak_tau_q"), "peak |τ_q| [N m]");
        assert!(metric_label("margin").contains("margin"));
        for m in SENSITIVITY_METRICS {
            assert!(metric_label(m).contains('['), "{m}");
        }
        assert_eq!(with_unit("x", ""), "x [-]");
        assert_eq!(pct(Some(0.5)), "50.0 %");
        assert_eq!(pct(Some(0.0004)), "0.04 %");
        assert_eq!(pct(None), "–");
    }
}
