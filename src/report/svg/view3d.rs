//! Paths in 3D (the trajectory view), drawn with plotters' 3D cartesian chart: its projection
//! (yaw and pitch), the three axis panels with their grid and tick labels, and the paths as
//! plotters path elements in 3D coordinates. The vertical axis of the picture is the third
//! coordinate (plotters' own vertical axis is its second, so coordinates are passed as
//! (x, z, y)).

use super::canvas::{k, Shared};
use super::numbers::{fmt_sig, nice_domain};
use super::style::{
    draw_frame, draw_legend, fill, font, render_svg, rgb, stroked, Drawn, LegendItem, LegendKind,
    Root, Stroke,
};
use plotters::coord::cartesian::Cartesian3d;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

/// A path in 3D.
#[derive(Debug, Clone, PartialEq)]
pub struct Path3 {
    pub points: Vec<[f64; 3]>,
    pub stroke: Stroke,
    pub label: Option<String>,
}

/// A 3D view of paths inside their bounding box.
#[derive(Debug, Clone, PartialEq)]
pub struct Plot3d {
    /// The `data-plot` name (unique in a page).
    pub name: String,
    pub title: String,
    /// The names of the axes, with units.
    pub axis_labels: [String; 3],
    pub width: f64,
    pub height: f64,
    pub paths: Vec<Path3>,
    /// Points marked with a dot (e.g. the starts), with their legend label.
    pub markers: (Vec<[f64; 3]>, Option<String>),
    /// The view: yaw and pitch [rad].
    pub yaw: f64,
    pub pitch: f64,
    pub empty_message: String,
}

impl Plot3d {
    pub fn new(
        name: impl Into<String>,
        title: impl Into<String>,
        axis_labels: [&str; 3],
    ) -> Plot3d {
        Plot3d {
            name: name.into(),
            title: title.into(),
            axis_labels: axis_labels.map(String::from),
            width: 420.0,
            height: 340.0,
            paths: Vec::new(),
            markers: (Vec::new(), None),
            yaw: 0.6,
            pitch: 0.35,
            empty_message: String::new(),
        }
    }

    fn finite(&self) -> impl Iterator<Item = [f64; 3]> + '_ {
        self.paths
            .iter()
            .flat_map(|p| p.points.iter().copied())
            .chain(self.markers.0.iter().copied())
            .filter(|q| q.iter().all(|v| v.is_finite()))
    }

    /// Whether a path has a finite point.
    pub fn has_data(&self) -> bool {
        self.paths
            .iter()
            .any(|p| p.points.iter().any(|q| q.iter().all(|v| v.is_finite())))
    }

    /// The bounding box of the finite points, widened to nice steps per axis.
    pub fn bounding_box(&self) -> [(f64, f64); 3] {
        let mut b = [(f64::INFINITY, f64::NEG_INFINITY); 3];
        for q in self.finite() {
            for k in 0..3 {
                b[k] = (b[k].0.min(q[k]), b[k].1.max(q[k]));
            }
        }
        b.map(|(lo, hi)| nice_domain(lo, hi, 4))
    }

    fn legend(&self) -> Vec<LegendItem> {
        let mut items: Vec<LegendItem> = self
            .paths
            .iter()
            .filter_map(|p| {
                Some(LegendItem {
                    label: p.label.clone()?,
                    color: p.stroke.color.clone(),
                    kind: LegendKind::Line(p.stroke.clone()),
                })
            })
            .collect();
        if let (m, Some(l)) = &self.markers {
            if !m.is_empty() {
                items.push(LegendItem {
                    label: l.clone(),
                    color: "#111".into(),
                    kind: LegendKind::Dot,
                });
            }
        }
        items
    }

    /// The SVG.
    pub fn render(&self) -> String {
        let (w, h) = (self.width.round() as u32, self.height.round() as u32);
        let empty = !self.has_data();
        render_svg(&self.name, &self.title, (w, h), empty, |root, canvas| {
            self.draw(root, canvas, w, h, empty)
        })
    }

    fn draw(&self, root: &Root, canvas: &Shared, w: u32, h: u32, empty: bool) -> Drawn {
        if let Some(done) = draw_frame(
            root,
            canvas,
            &self.title,
            &self.empty_message,
            (w, h),
            empty,
        ) {
            return done;
        }
        let leg_h = draw_legend(root, canvas, &self.legend(), 12, 26, w as i32 - 24)?;
        let top = 28 + if leg_h > 0 { leg_h + 4 } else { 0 };
        let [bx, by, bz] = self.bounding_box();
        let mut chart = ChartBuilder::on(root)
            .margin_top(k(f64::from(top)) as u32)
            .margin_left(k(34.0) as u32)
            .margin_right(k(8.0) as u32)
            .margin_bottom(k(26.0) as u32)
            .build_cartesian_3d(bx.0..bx.1, bz.0..bz.1, by.0..by.1)?;
        let (yaw, pitch) = (self.yaw, self.pitch);
        chart.with_projection(|mut p| {
            p.yaw = yaw;
            p.pitch = pitch;
            p.scale = SCALE;
            p.into_matrix()
        });
        let tick = |v: &f64| fmt_sig(*v, 3);
        // plotters' 3D axis lines have a fixed style of one backend pixel: drawn one pixel of
        // the picture wide instead.
        stroked(canvas, &Stroke::solid("#000", 1.0), || {
            chart
                .configure_axes()
                .x_labels(4)
                .y_labels(4)
                .z_labels(4)
                .x_formatter(&tick)
                .y_formatter(&tick)
                .z_formatter(&tick)
                .label_style(font(10.0, "#444"))
                .axis_panel_style(rgb("#f4f6f8").mix(1.0))
                .bold_grid_style(Stroke::solid("#dde1e6", 1.0).style())
                .light_grid_style(TRANSPARENT)
                .max_light_lines(0)
                .tick_size(k(TICK))
                .draw()
        })?;
        let at = |q: &[f64; 3]| (q[0], q[2], q[1]);
        for p in &self.paths {
            let runs = runs3(&p.points);
            stroked(canvas, &p.stroke, || {
                chart
                    .draw_series(runs.iter().map(|r| {
                        PathElement::new(r.iter().map(at).collect::<Vec<_>>(), p.stroke.style())
                    }))
                    .map(|_| ())
            })?;
        }
        chart.draw_series(
            self.markers
                .0
                .iter()
                .filter(|q| q.iter().all(|v| v.is_finite()))
                .map(|q| Circle::new(at(q), k(3.5) as u32, fill("#111", 1.0))),
        )?;
        // The axis names, beyond the tick labels of each axis (plotters' 3D axes have none).
        let boxed = [bx, bz, by];
        let names = [
            &self.axis_labels[0],
            &self.axis_labels[2],
            &self.axis_labels[1],
        ];
        for (idx, name) in names.iter().enumerate() {
            let (pos, steep) = axis_name_place(&chart, boxed, idx);
            let style = super::style::anchored(11.0, "#222", HPos::Center, VPos::Center);
            let style = if steep {
                style.transform(FontTransform::Rotate270)
            } else {
                style
            };
            root.draw(&Text::new(name.to_string(), pos, style))?;
        }
        Ok(())
    }
}

/// The scale of plotters' 3D projection (the box's share of the plotting area).
const SCALE: f64 = 0.85;
/// The tick length of the 3D axes [px].
const TICK: f64 = 4.0;

type Chart3<'a> = ChartContext<
    'a,
    super::canvas::TaggedSvg,
    Cartesian3d<RangedCoordf64, RangedCoordf64, RangedCoordf64>,
>;

/// Where plotters draws axis `idx` (in its own axis order) and on which side it puts its tick
/// labels, by plotters' own rules (`Axes3dStyle::draw`): the axis runs along the front edge of
/// the two back panels that meet it, and the labels go outwards, horizontally or vertically,
/// whichever is more across the axis. Returns the point past the labels at the middle of the
/// axis for a centred text, and whether the labels go sideways (the name is then set upright).
fn axis_name_place(chart: &Chart3, b: [(f64, f64); 3], idx: usize) -> ((i32, i32), bool) {
    let coord = chart.as_coord_spec();
    let depth = |c: [f64; 3]| coord.projected_depth(&c[0], &c[1], &c[2]);
    let px = |c: [f64; 3]| coord.translate(&(c[0], c[1], c[2]));
    let lo = [b[0].0, b[1].0, b[2].0];
    // The back panel of each axis lies at its start or its end.
    let plane = |i: usize| {
        let mut c = lo;
        c[i] = b[i].1;
        if depth(lo) >= depth(c) {
            b[i].0
        } else {
            b[i].1
        }
    };
    // (depth and height key, start, end) of the best edge so far.
    type Edge = ((i32, i32), [f64; 3], [f64; 3]);
    let mut best: Option<Edge> = None;
    for i in (0..3).filter(|&i| i != idx) {
        let j = 3 - i - idx;
        for v in [b[j].0, b[j].1] {
            let mut s = lo;
            s[i] = plane(i);
            s[j] = v;
            s[idx] = b[idx].0;
            let mut e = s;
            e[idx] = b[idx].1;
            let key = (depth(s) + depth(e), px(s).1 + px(e).1);
            if best.is_none_or(|(k0, _, _)| key < k0) {
                best = Some((key, s, e));
            }
        }
    }
    let Some((_, s, e)) = best else {
        return ((0, 0), false);
    };
    let (begin, end) = (px(s), px(e));
    let (xr, yr) = chart.plotting_area().get_pixel_range();
    let (x_mid, y_mid) = ((xr.start + xr.end) / 2, (yr.start + yr.end) / 2);
    let x_dir = if begin.0 < x_mid { -1 } else { 1 };
    let y_dir = if begin.1 < y_mid { -1 } else { 1 };
    let axis = (end.0 - begin.0, end.1 - begin.1);
    let mid = ((begin.0 + end.0) / 2, (begin.1 + end.1) / 2);
    if axis.0.abs() < axis.1.abs() {
        // Labels beside a steep axis: the name further out, upright.
        ((mid.0 + k(2.0 * TICK + 26.0) * x_dir, mid.1), true)
    } else {
        ((mid.0, mid.1 + k(2.0 * TICK + 18.0) * y_dir), false)
    }
}

/// The runs of finite points of a path (a non-finite point breaks it).
fn runs3(points: &[[f64; 3]]) -> Vec<Vec<[f64; 3]>> {
    let mut out: Vec<Vec<[f64; 3]>> = vec![Vec::new()];
    for q in points {
        if q.iter().all(|v| v.is_finite()) {
            if let Some(r) = out.last_mut() {
                r.push(*q)
            }
        } else {
            out.push(Vec::new());
        }
    }
    out.retain(|r| r.len() > 1);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_in_a_box_with_axes_and_legend() {
        let mut p = Plot3d::new("v", "View", ["x [m]", "y [m]", "z [m]"]);
        p.paths.push(Path3 {
            points: vec![
                [0.0, 0.0, 0.0],
                [1.0, 2.0, 3.0],
                [f64::NAN, 0.0, 0.0],
                [2.0, 2.0, 2.0],
                [2.5, 2.0, 2.0],
            ],
            stroke: Stroke::solid("#0072B2", 1.7),
            label: Some("path".into()),
        });
        p.markers = (vec![[0.0, 0.0, 0.0]], Some("start".into()));
        assert_eq!(p.bounding_box()[2], (0.0, 3.0));
        let svg = p.render();
        assert!(svg.contains("data-plot=\"v\"") && !svg.contains("data-empty"));
        for s in ["x [m]", "y [m]", "z [m]", "path", "start"] {
            assert!(svg.contains(s), "no {s}");
        }
        // The NaN splits the path in two polylines (plus the legend glyph).
        assert_eq!(svg.matches("stroke=\"#0072B2\"").count(), 3);
        assert_eq!(runs3(&p.paths[0].points).len(), 2);
        let e = Plot3d::new("e", "Empty", ["x", "y", "z"]).render();
        assert!(e.contains("data-empty=\"true\""));
    }
}
