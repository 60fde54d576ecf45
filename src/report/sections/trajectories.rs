//! "Nominal trajectories, inputs and adaptive parameters": the nominal instance (sample 0) under
//! every controller: its path in 3D and in the XY and XZ planes against the reference, its
//! control inputs and its adaptive parameters over time. The path helpers here are shared with
//! the worst cases.

use super::super::data::RunData;
use super::super::page::{self, figure, grid, swatch};
use super::super::svg::{color, decimate, escape, Layer, Path3, Plot, Plot3d, Stroke};
use super::common::{nominal_caption, ERROR_CHANNELS, INPUTS, PLOT_POINTS, REF_COLOR};
use super::Extras;
use crate::control::Law;
use crate::sim::{state, TraceRow};
use anyhow::Result;
use std::fmt::Write;

/// A path to draw: its legend label, its colour and its trace.
pub type Path<'a> = (String, &'a str, &'a [TraceRow]);

/// The section body.
pub fn body(d: &RunData, x: &Extras) -> Result<String> {
    let noms: Vec<Path> = d
        .controllers
        .iter()
        .enumerate()
        .filter_map(|(i, c)| match &x.nominal[i] {
            Ok((t, _)) => Some((c.clone(), color(i), t.as_slice())),
            Err(_) => None,
        })
        .collect();
    let mut s = intro(d, x);
    s.push_str("<h3>Trajectories</h3>");
    s.push_str(&paths(d, &noms));
    s.push_str("<h3>Control inputs</h3>");
    s.push_str(&grid("three", &inputs(d, &noms)));
    s.push_str(&page::p("The inputs of the nominal run (figure 10 of the paper); the start is usually the largest demand."));
    // Only the barrier pattern has the MLP estimates λ̂; another law's states in those slots
    // (los_pid's PID integrators) are no λ̂ and are not drawn under its label.
    let (with_mlp, without): (Vec<Path>, Vec<Path>) =
        noms.iter().cloned().partition(|(c, _, _)| {
            d.study
                .controller_index(c)
                .is_some_and(|i| matches!(d.study.controllers[i].controller.law, Law::Pattern))
        });
    s.push_str("<h3>Adaptive parameters</h3>");
    if !with_mlp.is_empty() {
        s.push_str(&grid("three", &adaptive(d, &with_mlp)));
    }
    let others = if without.is_empty() {
        String::new()
    } else {
        let names: Vec<&str> = without.iter().map(|(c, _, _)| c.as_str()).collect();
        format!(
            " Not shown: {}, whose law has no MLP estimate.",
            escape(&names.join(", "))
        )
    };
    s.push_str(&page::p(&format!("The MLP weight-norm estimates λ̂ (figure 11 of the paper); a controller without the MLP compensation keeps them at zero.{others}")));
    Ok(s)
}

/// What is shown, where the traces come from and how each nominal run ended.
fn intro(d: &RunData, x: &Extras) -> String {
    let replayed: Vec<&str> = d
        .controllers
        .iter()
        .enumerate()
        .filter(|(i, _)| matches!(&x.nominal[*i], Ok((_, true))))
        .map(|(_, c)| c.as_str())
        .collect();
    let mut s = format!(
        "<p>The nominal instance (sample 0) under every controller, as in the paper's figures 3–5, 10 and 11. Dashed: the reference over the whole horizon. {}</p>",
        if replayed.is_empty() { "The traces are the saved ones.".to_string() } else { format!("Not traced in the run, replayed on the CPU f64 path: {}.", escape(&replayed.join(", "))) }
    );
    let caps: Vec<String> = d
        .controllers
        .iter()
        .enumerate()
        .map(|(i, c)| {
            format!(
                "{}{}: {}",
                swatch(color(i)),
                escape(c),
                nominal_caption(d, c)
            )
        })
        .collect();
    let _ = write!(s, "<p class=\"muted\">{}</p>", caps.join(" · "));
    for (i, c) in d.controllers.iter().enumerate() {
        if let Err(e) = &x.nominal[i] {
            s.push_str(&page::error_box(&format!("the nominal run of {c}"), e));
        }
    }
    s
}

/// The 3D view and the XY and XZ projections.
fn paths(d: &RunData, noms: &[Path]) -> String {
    let reference = reference_path(d, 400);
    let figs = vec![
        figure(
            &view_3d(
                "trajectory-3d",
                "Trajectory tracking (3D view)",
                &reference,
                noms,
                PLOT_POINTS,
            )
            .render(),
            "The paths in their bounding box (each axis scaled to the box); z is drawn upwards as stored.",
        ),
        figure(
            &projection_plot(
                "trajectory-xy",
                "XY plot",
                (0, 1),
                &reference,
                noms,
                PLOT_POINTS,
            )
            .render(),
            "Projection on the horizontal plane (equal scales).",
        ),
        figure(
            &projection_plot(
                "trajectory-xz",
                "XZ plot",
                (0, 2),
                &reference,
                noms,
                PLOT_POINTS,
            )
            .render(),
            "Projection on the vertical x–z plane (equal scales).",
        ),
    ];
    grid("three", &figs)
}

/// One plot over time per item: (name suffix, title, y label, index passed to `f`).
fn time_plots(
    d: &RunData,
    noms: &[Path],
    prefix: &str,
    items: &[(String, String, String, usize)],
    f: &dyn Fn(&TraceRow, usize) -> f64,
) -> Vec<String> {
    items
        .iter()
        .map(|(name, title, ylab, k)| {
            let mut p = Plot::new(
                format!("{prefix}-{name}"),
                title.clone(),
                "t [s]",
                ylab.clone(),
            )
            .x_domain((0.0, d.study.horizon_s))
            .empty_message("no trace");
            for (label, col, tr) in noms {
                let (t, y) = series(tr, |r| f(r, *k), PLOT_POINTS);
                p.layers.push(Layer::Line {
                    x: t,
                    y,
                    stroke: Stroke::solid(col, 1.5),
                    label: Some(label.clone()),
                    step: false,
                });
            }
            figure(&p.render(), "")
        })
        .collect()
}

/// The control inputs over time.
fn inputs(d: &RunData, noms: &[Path]) -> Vec<String> {
    let what = ["Surge force", "Pitch moment", "Yaw moment"];
    let items: Vec<(String, String, String, usize)> = INPUTS
        .iter()
        .enumerate()
        .map(|(i, (n, sym, u))| {
            (
                n.to_string(),
                format!("{} {sym}", what[i]),
                format!("{sym} [{u}]"),
                i,
            )
        })
        .collect();
    time_plots(d, noms, "inputs", &items, &|r, k| r.tau[k])
}

/// The adaptive parameters λ̂ over time.
fn adaptive(d: &RunData, noms: &[Path]) -> Vec<String> {
    let items: Vec<(String, String, String, usize)> = ERROR_CHANNELS
        .iter()
        .enumerate()
        .map(|(j, (n, sym, _, _))| {
            (
                format!("lambda_{n}"),
                format!("Adaptive parameter λ̂ ({sym} channel)"),
                "λ̂ [-]".to_string(),
                j,
            )
        })
        .collect();
    time_plots(d, noms, "adaptive", &items, &|r, k| {
        r.state[state::LAMBDA + k]
    })
}

/// A decimated series of a trace.
pub fn series(tr: &[TraceRow], f: impl Fn(&TraceRow) -> f64, max: usize) -> (Vec<f64>, Vec<f64>) {
    let t: Vec<f64> = tr.iter().map(|r| r.t).collect();
    let y: Vec<f64> = tr.iter().map(f).collect();
    decimate(&t, &y, max)
}

/// Decimates a path in the plane by index (keeping its ends).
fn path_points(a: Vec<f64>, b: Vec<f64>, max: usize) -> (Vec<f64>, Vec<f64>) {
    let n = a.len().min(b.len());
    if n <= max {
        return (a, b);
    }
    let stride = n.div_ceil(max);
    let idx: Vec<usize> = (0..n)
        .step_by(stride)
        .chain(std::iter::once(n - 1))
        .collect();
    (
        idx.iter().map(|&i| a[i]).collect(),
        idx.iter().map(|&i| b[i]).collect(),
    )
}

/// The reference path over the horizon.
pub fn reference_path(d: &RunData, points: usize) -> Vec<[f64; 3]> {
    let n = points.max(2);
    (0..=n)
        .map(|i| {
            d.study
                .reference
                .eval(d.study.horizon_s * i as f64 / n as f64)
                .0
        })
        .collect()
}

/// A projection plot (XY: axes 0, 1; XZ: axes 0, 2) of the reference and the given paths.
pub fn projection_plot(
    name: &str,
    title: &str,
    axes: (usize, usize),
    reference: &[[f64; 3]],
    paths: &[Path],
    max: usize,
) -> Plot {
    let lab = ["x [m]", "y [m]", "z [m]"];
    let mut p = Plot {
        equal_aspect: true,
        ..Plot::new(name, title, lab[axes.0], lab[axes.1])
    }
    .size(420.0, 340.0)
    .empty_message("no trace");
    let coord = |r: &TraceRow, k: usize| r.state[state::ETA + k];
    for (label, col, tr) in paths {
        let (a, b) = path_points(
            tr.iter().map(|r| coord(r, axes.0)).collect(),
            tr.iter().map(|r| coord(r, axes.1)).collect(),
            max,
        );
        p.layers.push(Layer::Line {
            x: a,
            y: b,
            stroke: Stroke::solid(col, 1.7),
            label: Some(label.clone()),
            step: false,
        });
    }
    if p.has_data() {
        p.layers.insert(
            0,
            Layer::Line {
                x: reference.iter().map(|r| r[axes.0]).collect(),
                y: reference.iter().map(|r| r[axes.1]).collect(),
                stroke: Stroke::dashed(REF_COLOR, 1.4),
                label: Some("reference".into()),
                step: false,
            },
        );
        let starts: Vec<&TraceRow> = paths.iter().filter_map(|(_, _, tr)| tr.first()).collect();
        p.layers.push(Layer::Scatter {
            x: starts.iter().map(|r| coord(r, axes.0)).collect(),
            y: starts.iter().map(|r| coord(r, axes.1)).collect(),
            color: "#111".into(),
            radius: 3.5,
            label: Some("start".into()),
            tips: vec![],
        });
    }
    p
}

/// The 3D view (figure 3 of the paper): the paths and the reference in their bounding box, the
/// vertical axis z as stored, the starts marked.
fn view_3d(name: &str, title: &str, reference: &[[f64; 3]], paths: &[Path], max: usize) -> Plot3d {
    let mut p = Plot3d::new(name, title, ["x [m]", "y [m]", "z [m] (up)"]);
    p.empty_message = "no trace".into();
    if paths.iter().all(|(_, _, tr)| tr.is_empty()) {
        return p;
    }
    let pos = |r: &TraceRow| [r.state[0], r.state[1], r.state[2]];
    p.paths.push(Path3 {
        points: reference.to_vec(),
        stroke: Stroke::dashed(REF_COLOR, 1.4),
        label: Some("reference".into()),
    });
    for (label, col, tr) in paths {
        let stride = tr.len().div_ceil(max.max(1)).max(1);
        let mut points: Vec<[f64; 3]> = tr.iter().step_by(stride).map(pos).collect();
        if let Some(last) = tr.last().filter(|_| (tr.len() - 1) % stride != 0) {
            points.push(pos(last));
        }
        p.paths.push(Path3 {
            points,
            stroke: Stroke::solid(col, 1.7),
            label: Some(label.clone()),
        });
    }
    p.markers = (
        paths
            .iter()
            .filter_map(|(_, _, tr)| tr.first().map(pos))
            .collect(),
        Some("start".into()),
    );
    p
}
