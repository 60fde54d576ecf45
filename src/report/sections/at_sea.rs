//! "The loop at sea": what the study's loop is (ideal, or which of actuators, sampled control,
//! sensors and current it has), one line per controller on what that loop did to it, the
//! saturation table, and the commanded against the delivered inputs of the nominal run and of
//! the worst case (docs/model.md#14-the-loop-at-sea).

use super::super::data::RunData;
use super::super::page::{self, figure, grid, swatch, table, Cell};
use super::super::svg::{color, escape, fmt_sig, Layer, Plot, Stroke};
use super::common::{INPUTS, PLOT_POINTS};
use super::trajectories::series;
use super::Extras;
use crate::sea::SENSOR_GROUPS;
use crate::sim::{BreachSource, Status, TraceRow};
use anyhow::Result;
use std::fmt::Write;

/// The section body.
pub fn body(d: &RunData, x: &Extras) -> Result<String> {
    let sea = &d.study.sea;
    // The 6-DOF plant always has its actuators (propeller and fins), whatever the loop.
    if !sea.any() && d.study.plant.six_dof().is_none() {
        return Ok(page::p("This study runs the paper's ideal loop: a continuous controller on the true state whose inputs reach the plant at once and without limit, in still water. Its verdicts are about that loop; add [actuators], [control], [sensors] or [current] (studies/sea.toml is an example) for the loop a vehicle has at sea."));
    }
    let mut s = page::p(&loop_description(d));
    s.push_str("<h3>What the loop did, per controller</h3><ul>");
    for (ci, c) in d.controllers.iter().enumerate() {
        let _ = write!(
            s,
            "<li>{}<b>{}</b>: {}</li>",
            swatch(color(ci)),
            escape(c),
            escape(&controller_line(d, c))
        );
    }
    s.push_str("</ul>");
    s.push_str("<h3>Saturation</h3>");
    s.push_str(&saturation_table(d));
    s.push_str(&page::p("Time beyond the limits: the mean over the runs of the fraction of each run's time the controller's (held) command was outside the limits in force. Peaks are 95th percentiles over the runs: what the controller asked for against what the plant received."));
    s.push_str("<h3>Commanded and delivered inputs</h3>");
    for (ci, c) in d.controllers.iter().enumerate() {
        let mut figs = Vec::new();
        if let Ok((tr, _)) = &x.nominal[ci] {
            figs.extend(input_plots(
                d,
                ci,
                &format!("{c}, nominal run"),
                tr,
                "nominal",
            ));
        }
        if let Some((n, case)) = x.cases.iter().enumerate().find(|(_, k)| k.controller == *c) {
            if let Ok(r) = &x.replays[n] {
                let title = format!("{c}, worst case (sample {})", case.sample);
                figs.extend(input_plots(d, ci, &title, &r.trace, "worst"));
            }
        }
        if !figs.is_empty() {
            s.push_str(&grid("three", &figs));
        }
    }
    s.push_str(&page::p(if d.study.plant.six_dof().is_some() {
        "Solid: what the propeller and fins delivered (after the allocation, their limits, rates and time constants, at the flow they met); dashed: what the controller asked for."
    } else {
        "Solid: what the plant received (after delay, saturation, rate limit and lag); dashed: what the controller asked for."
    }));
    Ok(s)
}

/// The loop in one paragraph.
fn loop_description(d: &RunData) -> String {
    let sea = &d.study.sea;
    let mut parts = Vec::new();
    match sea.control_rate_hz {
        Some(r) => parts.push(format!(
            "a {} Hz controller with {} sample{} of delay",
            fmt_sig(r, 3),
            sea.delay_samples,
            if sea.delay_samples == 1 { "" } else { "s" }
        )),
        None => parts.push("the continuous controller".to_string()),
    }
    if let Some(p) = d.study.plant.six_dof() {
        let deg = |x: f64| fmt_sig(x.to_degrees(), 3);
        parts.push(format!(
            "the 6-DOF plant's propeller (at most {} rpm, time constant {} s) and fins (rudder and stern planes at most {} and {} deg, {} and {} s), the controller's demand allocated to them at the surge speed it has (docs/model.md, section 16)",
            fmt_sig(p.propeller.actuator.limit, 4),
            fmt_sig(p.propeller.actuator.time_constant, 2),
            deg(p.rudder.actuator.limit),
            deg(p.stern_plane.actuator.limit),
            fmt_sig(p.rudder.actuator.time_constant, 2),
            fmt_sig(p.stern_plane.actuator.time_constant, 2),
        ));
    }
    if sea.actuators {
        let lim: Vec<String> = INPUTS
            .iter()
            .enumerate()
            .map(|(j, (_, sym, unit))| {
                let [lo, hi, _, lag, ..] = crate::sea::actuator::input(&sea.params, j);
                format!(
                    "{sym} in [{}, {}] {unit}{}",
                    fmt_sig(lo, 3),
                    fmt_sig(hi, 3),
                    if lag > 0.0 {
                        format!(" (lag {} s)", fmt_sig(lag, 2))
                    } else {
                        String::new()
                    }
                )
            })
            .collect();
        parts.push(format!("actuators {}", lim.join(", ")));
    }
    let sensed: Vec<String> = SENSOR_GROUPS
        .iter()
        .zip(sea.sensor_rate_hz)
        .filter_map(|(g, r)| r.map(|r| format!("{g} {} Hz", fmt_sig(r, 3))))
        .collect();
    if !sensed.is_empty() {
        parts.push(format!("sensors: {}", sensed.join(", ")));
    }
    if sea.current {
        parts.push(format!(
            "a water current of {} m/s (nominal)",
            fmt_sig(sea.params.current_speed_mps, 3)
        ));
    }
    format!(
        "This study runs the loop at sea: {}. The funnels are judged on the true errors; the controller's barrier on what it measures (docs/model.md, section 14).",
        parts.join("; ")
    )
}

/// One line on what the loop did to controller `c`'s runs.
fn controller_line(d: &RunData, c: &str) -> String {
    let rows: Vec<_> = d.rows.iter().filter(|r| r.controller == c).collect();
    let mut bits = Vec::new();
    if d.study.sea.actuators || d.study.plant.six_dof().is_some() {
        let sat: Vec<String> = (0..3)
            .map(|j| format!("{:.0} %", 100.0 * mean_sat_frac(&rows, j)))
            .collect();
        let worst_ratio = rows
            .iter()
            .map(|r| {
                (0..3)
                    .map(|j| {
                        let i = &r.outcome.inputs[j];
                        if i.peak_abs > 0.0 {
                            i.peak_cmd / i.peak_abs
                        } else {
                            1.0
                        }
                    })
                    .fold(1.0, f64::max)
            })
            .fold(1.0, f64::max);
        bits.push(format!(
            "commands beyond the limits {} of the time (tau_u/tau_q/tau_r, mean over runs), up to {}x what was delivered",
            sat.join("/"),
            fmt_sig(worst_ratio, 3)
        ));
    }
    let measured = rows
        .iter()
        .filter(|r| r.outcome.breach_source == Some(BreachSource::Measured))
        .count();
    let unseen = rows
        .iter()
        .filter(|r| {
            r.outcome.breach_source == Some(BreachSource::True)
                && r.outcome.status != Status::InfeasibleAtT0
        })
        .count();
    let diverged = rows
        .iter()
        .filter(|r| r.outcome.status == Status::Diverged)
        .count();
    bits.push(format!(
        "{measured} of {} runs stopped on a barrier breach it measured, {unseen} left a funnel in the true errors only, {diverged} diverged",
        rows.len()
    ));
    let rolls: Vec<f64> = rows
        .iter()
        .filter_map(|r| r.outcome.peak_roll_rad)
        .collect();
    if !rolls.is_empty() {
        let worst = rolls.iter().copied().fold(0.0, f64::max);
        let rolled_out = rows
            .iter()
            .filter(|r| r.outcome.diverge_cause == Some(crate::sim::DivergeCause::Roll))
            .count();
        bits.push(format!(
            "peak |roll| up to {} deg, {rolled_out} ended at the roll limit",
            fmt_sig(worst.to_degrees(), 3)
        ));
    }
    bits.join("; ")
}

/// The mean over `runs` of input `j`'s fraction of time beyond its limits (0 without runs).
fn mean_sat_frac(runs: &[&crate::stats::SampleRow], j: usize) -> f64 {
    let sum: f64 = runs.iter().map(|r| r.outcome.inputs[j].sat_frac).sum();
    sum / runs.len().max(1) as f64
}

fn saturation_table(d: &RunData) -> String {
    let mut headers = vec!["controller".to_string()];
    for (_, sym, _) in INPUTS {
        headers.push(format!("{sym} time beyond limits"));
    }
    for (_, sym, unit) in INPUTS {
        headers.push(format!("{sym} peak asked / received [{unit}]"));
    }
    let p95 = |mut v: Vec<f64>| -> f64 {
        v.retain(|x| !x.is_nan());
        if v.is_empty() {
            return f64::NAN;
        }
        v.sort_by(f64::total_cmp);
        crate::stats::requirements::quantile_linear(&v, 0.95)
    };
    let rows: Vec<Vec<Cell>> = d
        .controllers
        .iter()
        .map(|c| {
            let runs: Vec<_> = d.rows.iter().filter(|r| &r.controller == c).collect();
            let mut cells = vec![Cell::Text(c.clone())];
            for j in 0..3 {
                cells.push(Cell::Num(format!(
                    "{:.1} %",
                    100.0 * mean_sat_frac(&runs, j)
                )));
            }
            for j in 0..3 {
                let asked = p95(runs.iter().map(|r| r.outcome.inputs[j].peak_cmd).collect());
                let got = p95(runs.iter().map(|r| r.outcome.inputs[j].peak_abs).collect());
                cells.push(Cell::Num(format!(
                    "{} / {}",
                    fmt_sig(asked, 4),
                    fmt_sig(got, 4)
                )));
            }
            cells
        })
        .collect();
    table("numbers", &headers, &rows)
}

/// The three inputs of one trace, commanded (dashed) against delivered (solid).
fn input_plots(d: &RunData, ci: usize, title: &str, tr: &[TraceRow], tag: &str) -> Vec<String> {
    INPUTS
        .iter()
        .enumerate()
        .map(|(j, (name, sym, unit))| {
            let mut p = Plot::new(
                format!("at-sea-{tag}-{ci}-{name}"),
                format!("{title}: {sym}"),
                "t [s]",
                format!("{sym} [{unit}]"),
            )
            .x_domain((0.0, d.study.horizon_s))
            .empty_message("no trace");
            let (t, y) = series(tr, |r| r.tau[j], PLOT_POINTS);
            p.layers.push(Layer::Line {
                x: t,
                y,
                stroke: Stroke::solid(color(ci), 1.5),
                label: Some("delivered".into()),
                step: false,
            });
            let (t, y) = series(tr, |r| r.tau_cmd[j], PLOT_POINTS);
            p.layers.push(Layer::Line {
                x: t,
                y,
                stroke: Stroke::dashed(color(ci), 1.0),
                label: Some("commanded".into()),
                step: false,
            });
            figure(&p.render(), "")
        })
        .collect()
}
