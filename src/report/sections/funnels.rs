//! "Prescribed-performance funnels": per controller and channel, the error of the nominal run,
//! the 5–95 % band and the extremes of the traced runs, against the funnel ±β(t).

use super::super::data::RunData;
use super::super::page::{self, figure, grid, swatch};
use super::super::svg::{self, color, decimate, escape, Layer, Plot, Stroke};
use super::common::{nominal_caption, ERROR_CHANNELS, FUNNEL_COLOR, PLOT_POINTS};
use super::Extras;
use crate::sim::TraceRow;
use crate::stats::quantile_linear;
use anyhow::Result;
use std::collections::BTreeMap;
use std::fmt::Write;

/// Most time points of a funnel envelope.
const ENVELOPE_POINTS: usize = 300;
/// Points of the funnel boundary over the horizon.
const FUNNEL_POINTS: usize = 300;

/// The section body.
pub fn body(d: &RunData, x: &Extras) -> Result<String> {
    let mut s = intro(d);
    for (ci, c) in d.controllers.iter().enumerate() {
        s.push_str(&controller_block(d, x, ci, c));
    }
    Ok(s)
}

/// The explanation, with the number of traced runs.
fn intro(d: &RunData) -> String {
    let traced_total: usize = d
        .controllers
        .iter()
        .map(|c| d.traces.keys().filter(|(cc, _)| cc == c).count())
        .max()
        .unwrap_or(0);
    format!(
        "<p>Each error against its prescribed funnel ±β(t) = ±((β₀ − β∞) e^(−ωt) + β∞). Solid: the nominal run (sample 0). Shaded: 5–95 % of the traced runs at each time, dashed: their minimum and maximum ({} traced run{} per controller; trace more with <code>[output] trace_samples</code>). A barrier controller stops where it meets the funnel; a trace that ends early is a run that stopped.</p>",
        traced_total,
        if traced_total == 1 { "" } else { "s" }
    )
}

/// One controller: a heading, how its nominal run ended and a plot per channel.
fn controller_block(d: &RunData, x: &Extras, ci: usize, c: &str) -> String {
    let traces: Vec<&Vec<TraceRow>> = d
        .traces
        .iter()
        .filter(|((cc, _), _)| cc == c)
        .map(|(_, v)| v)
        .collect();
    let nominal = x.nominal[ci].as_ref().ok().map(|(t, _)| t.as_slice());
    let mut s = String::new();
    let _ = write!(
        s,
        "<div class=\"controller-block\"><h3>{}{}</h3><p class=\"muted\">{} · {} traced run{}</p>",
        swatch(color(ci)),
        escape(c),
        nominal_caption(d, c),
        traces.len(),
        if traces.len() == 1 { "" } else { "s" }
    );
    if let Err(e) = &x.nominal[ci] {
        s.push_str(&page::error_box(&format!("the nominal run of {c}"), e));
    }
    let figs: Vec<String> = (0..3)
        .map(|j| figure(&funnel_plot(d, ci, c, j, &traces, nominal).render(), ""))
        .collect();
    s.push_str(&grid("three", &figs));
    s.push_str("</div>");
    s
}

/// Channel `j` of controller `c` in its funnel.
fn funnel_plot(
    d: &RunData,
    ci: usize,
    c: &str,
    j: usize,
    traces: &[&Vec<TraceRow>],
    nominal: Option<&[TraceRow]>,
) -> Plot {
    let st = &d.study;
    let (name, sym, unit, _) = ERROR_CHANNELS[j];
    let mut p = Plot::new(
        format!("funnel-{}-{name}", svg::slug(c)),
        format!("{c}: {sym} in its funnel"),
        "t [s]",
        format!("{sym} [{unit}]"),
    )
    .x_domain((0.0, st.horizon_s))
    .empty_message("no trace");
    if traces.len() >= 2 {
        let interval = st.trace_every() as f64 * st.dt_s;
        p.layers
            .extend(envelope_layers(&envelope(traces, j, interval), color(ci)));
    }
    if let Some(nom) = nominal {
        let t: Vec<f64> = nom.iter().map(|r| r.t).collect();
        let z: Vec<f64> = nom.iter().map(|r| r.errors[j]).collect();
        let (t, z) = decimate(&t, &z, PLOT_POINTS);
        p.layers.push(Layer::Line {
            x: t,
            y: z,
            stroke: Stroke::solid(color(ci), 1.8),
            label: Some("nominal".into()),
            step: false,
        });
    }
    if p.has_data() {
        add_funnel(&mut p, d, j, nominal);
    }
    p
}

/// The band (5–95 %) and the dashed extremes of an envelope.
fn envelope_layers(env: &[(f64, f64, f64, f64, f64)], col: &str) -> Vec<Layer> {
    let t: Vec<f64> = env.iter().map(|e| e.0).collect();
    vec![
        Layer::Band {
            x: t.clone(),
            lo: env.iter().map(|e| e.1).collect(),
            hi: env.iter().map(|e| e.2).collect(),
            color: col.into(),
            opacity: 0.28,
            label: Some("5–95 % of traced runs".into()),
        },
        Layer::Line {
            x: t.clone(),
            y: env.iter().map(|e| e.4).collect(),
            stroke: Stroke::dashed(col, 1.0),
            label: Some("min / max".into()),
            step: false,
        },
        Layer::Line {
            x: t,
            y: env.iter().map(|e| e.3).collect(),
            stroke: Stroke::dashed(col, 1.0),
            label: None,
            step: false,
        },
    ]
}

/// The funnel boundary of channel `j`: +β for ρ (a distance, never negative, with the y range
/// fitted to the funnel), ±β for the angles.
fn add_funnel(p: &mut Plot, d: &RunData, j: usize, nominal: Option<&[TraceRow]>) {
    let st = &d.study;
    let beta_sym = ERROR_CHANNELS[j].3;
    let f = st.funnels.channels[j];
    let tgrid: Vec<f64> = (0..=FUNNEL_POINTS)
        .map(|i| st.horizon_s * i as f64 / FUNNEL_POINTS as f64)
        .collect();
    let b: Vec<f64> = tgrid.iter().map(|&t| f.eval(t).0).collect();
    p.layers.push(Layer::Line {
        x: tgrid.clone(),
        y: b.clone(),
        stroke: Stroke::solid(FUNNEL_COLOR, 1.4),
        label: Some(format!("±{beta_sym}(t)")),
        step: false,
    });
    if j == 0 {
        let top = b.iter().copied().fold(0.0, f64::max);
        let data_top = nominal
            .map(|n| {
                n.iter()
                    .map(|r| r.errors[0])
                    .filter(|v| v.is_finite())
                    .fold(0.0, f64::max)
            })
            .unwrap_or(0.0);
        p.y_domain = Some(svg::nice_domain(
            0.0,
            top.max(data_top.min(top * 3.0)) * 1.02,
            5,
        ));
    } else {
        p.layers.push(Layer::Line {
            x: tgrid,
            y: b.iter().map(|v| -v).collect(),
            stroke: Stroke::solid(FUNNEL_COLOR, 1.4),
            label: None,
            step: false,
        });
    }
}

/// The quantile `p` of unsorted values.
fn quantile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    quantile_linear(v, p)
}

/// Per time point of the trace grid: (t, 5 %, 95 %, min, max) of channel `j` over the traces.
fn envelope(traces: &[&Vec<TraceRow>], j: usize, interval: f64) -> Vec<(f64, f64, f64, f64, f64)> {
    let mut by_t: BTreeMap<i64, Vec<f64>> = BTreeMap::new();
    for tr in traces {
        for r in tr.iter() {
            let k = (r.t / interval).round() as i64;
            if ((r.t / interval) - k as f64).abs() > 1e-6 || !r.errors[j].is_finite() {
                continue;
            }
            by_t.entry(k).or_default().push(r.errors[j]);
        }
    }
    let stride = by_t.len().div_ceil(ENVELOPE_POINTS).max(1);
    by_t.into_iter()
        .enumerate()
        .filter(|(i, _)| i % stride == 0)
        .map(|(_, (k, mut v))| {
            let t = k as f64 * interval;
            let lo = quantile(&mut v, 0.05);
            let hi = quantile(&mut v, 0.95);
            (t, lo, hi, v[0], v[v.len() - 1])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::state;

    #[test]
    fn envelope_quantiles() {
        let mk = |off: f64| -> Vec<TraceRow> {
            (0..3)
                .map(|k| TraceRow {
                    t: k as f64 * 0.1,
                    state: [0.0; state::N],
                    tau: [0.0; 3],
                    errors: [off + k as f64, 0.0, 0.0],
                    beta: [1.0; 3],
                    reference: [0.0; 3],
                    disturbance: [0.0; 5],
                    tau_cmd: [0.0; 3],
                    errors_measured: [0.0; 3],
                    current: [0.0; 3],
                })
                .collect()
        };
        let a = mk(0.0);
        let b = mk(10.0);
        let env = envelope(&[&a, &b], 0, 0.1);
        assert_eq!(env.len(), 3);
        assert_eq!(env[1].0, 0.1);
        assert_eq!((env[1].3, env[1].4), (1.0, 11.0));
        assert!((env[1].1 - 1.5).abs() < 1e-12 && (env[1].2 - 10.5).abs() < 1e-12);
    }
}
