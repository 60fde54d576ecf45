//! Plots on numeric axes (lines, step lines, bands, scatter points with hover titles,
//! histograms, reference lines, texts), drawn with plotters: its 2D cartesian chart gives the
//! coordinate mapping (linear or log10 per axis), the mesh (ticks, grid, tick labels) and the
//! axis labels; the layers are plotters elements.

use super::canvas::k;
use super::canvas::Shared;
use super::numbers::{finite_extent, fmt_sig, fmt_tick, nice_domain, nice_step, slug, truncate};
use super::style::{
    anchored, draw_frame, draw_legend, fill, font, render_svg, stroked, titled, Drawn, LegendItem,
    LegendKind, Root, Stroke,
};
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

/// Something drawn on numeric axes.
#[derive(Debug, Clone, PartialEq)]
pub enum Layer {
    /// A polyline (NaN breaks it); `step` draws it step-after (for ECDFs).
    Line {
        x: Vec<f64>,
        y: Vec<f64>,
        stroke: Stroke,
        label: Option<String>,
        step: bool,
    },
    /// The region between `lo` and `hi`.
    Band {
        x: Vec<f64>,
        lo: Vec<f64>,
        hi: Vec<f64>,
        color: String,
        opacity: f64,
        label: Option<String>,
    },
    /// Points; `tips` (one per point) become hover titles.
    Scatter {
        x: Vec<f64>,
        y: Vec<f64>,
        color: String,
        radius: f64,
        label: Option<String>,
        tips: Vec<String>,
    },
    /// Bars over `edges` (`counts.len() + 1` edges).
    Histogram {
        edges: Vec<f64>,
        counts: Vec<f64>,
        color: String,
        label: Option<String>,
    },
    /// A horizontal reference line across the plot.
    HLine {
        y: f64,
        stroke: Stroke,
        label: Option<String>,
    },
    /// A vertical reference line across the plot.
    VLine {
        x: f64,
        stroke: Stroke,
        label: Option<String>,
    },
}

impl Layer {
    pub fn line(x: Vec<f64>, y: Vec<f64>, color: &str, label: impl Into<Option<String>>) -> Layer {
        Layer::Line {
            x,
            y,
            stroke: Stroke::solid(color, 1.6),
            label: label.into(),
            step: false,
        }
    }

    /// Whether the layer holds a finite data point (reference lines do not count).
    fn has_data(&self) -> bool {
        let pairs =
            |x: &[f64], y: &[f64]| x.iter().zip(y).any(|(a, b)| a.is_finite() && b.is_finite());
        match self {
            Layer::Line { x, y, .. } | Layer::Scatter { x, y, .. } => pairs(x, y),
            Layer::Band { x, lo, hi, .. } => pairs(x, lo) || pairs(x, hi),
            Layer::Histogram { counts, .. } => !counts.is_empty(),
            Layer::HLine { .. } | Layer::VLine { .. } => false,
        }
    }

    fn x_values(&self) -> Vec<f64> {
        match self {
            Layer::Line { x, .. } | Layer::Band { x, .. } | Layer::Scatter { x, .. } => x.clone(),
            Layer::Histogram { edges, .. } => edges.clone(),
            Layer::VLine { x, .. } => vec![*x],
            Layer::HLine { .. } => Vec::new(),
        }
    }

    fn y_values(&self) -> Vec<f64> {
        match self {
            Layer::Line { y, .. } | Layer::Scatter { y, .. } => y.clone(),
            Layer::Band { lo, hi, .. } => lo.iter().chain(hi).copied().collect(),
            Layer::Histogram { counts, .. } => {
                let mut v = counts.clone();
                v.push(0.0);
                v
            }
            Layer::HLine { y, .. } => vec![*y],
            Layer::VLine { .. } => Vec::new(),
        }
    }

    fn legend(&self) -> Option<LegendItem> {
        let item = |label: &String, color: &String, kind| LegendItem {
            label: label.clone(),
            color: color.clone(),
            kind,
        };
        match self {
            Layer::Line {
                stroke,
                label: Some(l),
                ..
            }
            | Layer::HLine {
                stroke,
                label: Some(l),
                ..
            }
            | Layer::VLine {
                stroke,
                label: Some(l),
                ..
            } => Some(item(l, &stroke.color, LegendKind::Line(stroke.clone()))),
            Layer::Band {
                color,
                label: Some(l),
                ..
            }
            | Layer::Histogram {
                color,
                label: Some(l),
                ..
            } => Some(item(l, color, LegendKind::Patch)),
            Layer::Scatter {
                color,
                label: Some(l),
                ..
            } => Some(item(l, color, LegendKind::Dot)),
            _ => None,
        }
    }
}

/// A plot on numeric axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Plot {
    /// The `data-plot` name (unique in a page).
    pub name: String,
    pub title: String,
    /// Axis labels, with units, e.g. `"t [s]"`.
    pub x_label: String,
    pub y_label: String,
    pub width: f64,
    pub height: f64,
    pub x_log: bool,
    pub y_log: bool,
    /// Fixed domains (default: the data's extent, widened to nice ticks).
    pub x_domain: Option<(f64, f64)>,
    pub y_domain: Option<(f64, f64)>,
    /// Same data units per pixel on both axes (trajectories).
    pub equal_aspect: bool,
    pub layers: Vec<Layer>,
    /// Shown under "no data" when there is nothing to draw.
    pub empty_message: String,
}

/// About how many intervals the x and y axes are divided into.
const X_TICKS: usize = 6;
const Y_TICKS: usize = 5;

/// The most tick marks to ask plotters for on a linear axis over `d`: one per [`nice_step`]
/// (about `target` intervals), so that plotters' 1-2-5 steps match the steps the domain was
/// widened to and its ends are labelled. A log axis gets its decades.
pub fn tick_hint(d: (f64, f64), target: usize, log: bool) -> usize {
    if log {
        return 10;
    }
    let span = d.1 - d.0;
    let step = nice_step(span, target);
    ((span / step).round().max(1.0) as usize + 1).min(12)
}

/// The frame of the plotting area [backend pixels].
#[derive(Debug, Clone, Copy)]
struct Frame {
    x0: i32,
    x1: i32,
    y0: i32,
    y1: i32,
}

impl Plot {
    pub fn new(
        name: impl Into<String>,
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Plot {
        Plot {
            name: name.into(),
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            width: 420.0,
            height: 290.0,
            x_log: false,
            y_log: false,
            x_domain: None,
            y_domain: None,
            equal_aspect: false,
            layers: Vec::new(),
            empty_message: String::new(),
        }
    }

    pub fn size(mut self, w: f64, h: f64) -> Plot {
        self.width = w;
        self.height = h;
        self
    }

    pub fn layer(mut self, l: Layer) -> Plot {
        self.layers.push(l);
        self
    }

    pub fn layers(mut self, l: impl IntoIterator<Item = Layer>) -> Plot {
        self.layers.extend(l);
        self
    }

    pub fn x_domain(mut self, d: (f64, f64)) -> Plot {
        self.x_domain = Some(d);
        self
    }

    pub fn y_domain(mut self, d: (f64, f64)) -> Plot {
        self.y_domain = Some(d);
        self
    }

    pub fn empty_message(mut self, m: impl Into<String>) -> Plot {
        self.empty_message = m.into();
        self
    }

    /// Whether any layer holds data (otherwise [`Plot::render`] draws the "no data" panel).
    pub fn has_data(&self) -> bool {
        self.layers.iter().any(|l| l.has_data())
    }

    /// The domain of an axis: the fixed one when it is valid, else the data's extent widened to
    /// nice steps (decades on a log axis).
    fn domain(
        &self,
        values: Vec<f64>,
        fixed: Option<(f64, f64)>,
        log: bool,
        target: usize,
    ) -> (f64, f64) {
        if let Some(d) = fixed {
            if d.0.is_finite() && d.1.is_finite() && d.1 > d.0 && (!log || d.0 > 0.0) {
                return d;
            }
        }
        if log {
            let Some((a, b)) = finite_extent(values.into_iter().filter(|v| *v > 0.0)) else {
                return (1.0, 10.0);
            };
            let (a, b) = (10f64.powf(a.log10().floor()), 10f64.powf(b.log10().ceil()));
            return if b > a { (a, b) } else { (a, a * 10.0) };
        }
        // Markers are not cut in half at the frame.
        let scatter = self
            .layers
            .iter()
            .any(|l| matches!(l, Layer::Scatter { .. }));
        let (a, b) = finite_extent(values).unwrap_or((0.0, 1.0));
        let pad = if scatter { 0.03 * (b - a) } else { 0.0 };
        nice_domain(a - pad, b + pad, target)
    }

    /// Both domains, the shorter one widened for equal scales when asked.
    fn domains(&self, fr: Frame) -> ((f64, f64), (f64, f64)) {
        let mut xd = self.domain(
            self.layers.iter().flat_map(Layer::x_values).collect(),
            self.x_domain,
            self.x_log,
            X_TICKS,
        );
        let mut yd = self.domain(
            self.layers.iter().flat_map(Layer::y_values).collect(),
            self.y_domain,
            self.y_log,
            Y_TICKS,
        );
        if self.equal_aspect && !self.x_log && !self.y_log {
            let ux = (xd.1 - xd.0) / f64::from(fr.x1 - fr.x0);
            let uy = (yd.1 - yd.0) / f64::from(fr.y1 - fr.y0);
            if ux > uy {
                let (c, half) = (0.5 * (yd.0 + yd.1), 0.5 * ux * f64::from(fr.y1 - fr.y0));
                yd = (c - half, c + half);
            } else {
                let (c, half) = (0.5 * (xd.0 + xd.1), 0.5 * uy * f64::from(fr.x1 - fr.x0));
                xd = (c - half, c + half);
            }
        }
        (xd, yd)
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
        let legend: Vec<LegendItem> = self.layers.iter().filter_map(Layer::legend).collect();
        let (left, right, bottom) = (60, 16, 42);
        let leg_h = draw_legend(root, canvas, &legend, left, 26, w as i32 - left - right)?;
        let top = 28 + if leg_h > 0 { leg_h + 4 } else { 0 };
        let px = |v: i32| k(f64::from(v));
        let fr = Frame {
            x0: px(left),
            x1: px(w as i32 - right),
            y0: px(top),
            y1: px(h as i32 - bottom),
        };
        let (xd, yd) = self.domains(fr);
        let xr = RangedCoordf64::from(xd.0..xd.1);
        let yr = RangedCoordf64::from(yd.0..yd.1);
        match (self.x_log, self.y_log) {
            (false, false) => self.chart(root, canvas, fr, xr, yr),
            (true, false) => self.chart(
                root,
                canvas,
                fr,
                LogCoord::from((xd.0..xd.1).log_scale()),
                yr,
            ),
            (false, true) => self.chart(
                root,
                canvas,
                fr,
                xr,
                LogCoord::from((yd.0..yd.1).log_scale()),
            ),
            (true, true) => self.chart(
                root,
                canvas,
                fr,
                LogCoord::from((xd.0..xd.1).log_scale()),
                LogCoord::from((yd.0..yd.1).log_scale()),
            ),
        }
    }

    /// The chart on axes `x` and `y`: mesh, layers clipped to the plotting area, frame.
    fn chart<X, Y>(&self, root: &Root, canvas: &Shared, fr: Frame, x: X, y: Y) -> Drawn
    where
        X: Ranged<ValueType = f64> + ValueFormatter<f64>,
        Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let (w, h) = root.dim_in_pixel();
        let (xd, yd) = (x.range(), y.range());
        let nx = tick_hint((xd.start, xd.end), X_TICKS, self.x_log);
        let ny = tick_hint((yd.start, yd.end), Y_TICKS, self.y_log);
        let x_fmt = tick_format(&x, nx, self.x_log);
        let y_fmt = tick_format(&y, ny, self.y_log);
        let mut chart = ChartBuilder::on(root)
            .margin_top(fr.y0 as u32)
            .margin_right(w - fr.x1 as u32)
            .margin_left(k(8.0) as u32)
            .margin_bottom(k(4.0) as u32)
            .x_label_area_size(h - fr.y1 as u32 - k(4.0) as u32)
            .y_label_area_size((fr.x0 - k(8.0)) as u32)
            .build_cartesian_2d(x, y)?;
        chart
            .configure_mesh()
            .x_labels(nx)
            .y_labels(ny)
            .x_label_formatter(&|v| x_fmt(*v))
            .y_label_formatter(&|v| truncate(&y_fmt(*v), 8))
            .label_style(font(10.5, "#444"))
            .axis_desc_style(font(11.5, "#222"))
            .x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .bold_line_style(Stroke::solid("#e6e6e6", 1.0).style())
            .light_line_style(TRANSPARENT)
            // The frame is drawn after the data; no axis lines or tick marks under it.
            .axis_style(TRANSPARENT)
            .set_all_tick_mark_size(k(3.0))
            .draw()?;
        if !self.y_log && yd.start < 0.0 && yd.end > 0.0 {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(xd.start, 0.0), (xd.end, 0.0)],
                Stroke::solid("#bbb", 1.0).style(),
            )))?;
        }
        let clip = format!("clip-{}", slug(&self.name));
        canvas
            .borrow_mut()
            .begin_clip(&clip, fr.x0, fr.y0, fr.x1 - fr.x0, fr.y1 - fr.y0);
        let fit = Fit {
            x: (xd.start, xd.end, self.x_log),
            y: (yd.start, yd.end, self.y_log),
        };
        for l in &self.layers {
            draw_layer(&mut chart, canvas, l, &fit)?;
        }
        canvas.borrow_mut().end_clip();
        root.draw(&Rectangle::new(
            [(fr.x0, fr.y0), (fr.x1, fr.y1)],
            Stroke::solid("#888", 1.0).style(),
        ))
    }
}

/// The tick label format of an axis: on a linear axis, as many decimals as the step between
/// plotters' ticks needs; on a log axis, two significant digits.
fn tick_format<R: Ranged<ValueType = f64>>(
    axis: &R,
    n: usize,
    log: bool,
) -> impl Fn(f64) -> String {
    let ticks = axis.key_points(n);
    let step = match ticks.as_slice() {
        [a, b, ..] => b - a,
        _ => {
            let r = axis.range();
            super::numbers::nice_step(r.end - r.start, n)
        }
    };
    move |v: f64| if log { fmt_log(v) } else { fmt_tick(v, step) }
}

/// A tick label of a log axis: `1e4` beyond four digits, else the number.
fn fmt_log(v: f64) -> String {
    let e = v.log10().round();
    if (v.log10() - e).abs() < 1e-9 && !(-2.0..4.0).contains(&e) {
        format!("1e{e}")
    } else {
        fmt_sig(v, 2)
    }
}

/// The domains of a chart, to keep what is drawn finite and near the plotting area.
struct Fit {
    x: (f64, f64, bool),
    y: (f64, f64, bool),
}

impl Fit {
    /// A value of an axis, NaN when it cannot be drawn (non-finite, or not positive on a log
    /// axis), clamped to 50 spans around the domain (the clip hides what is outside).
    fn one((lo, hi, log): (f64, f64, bool), v: f64) -> f64 {
        if !v.is_finite() || (log && v <= 0.0) {
            return f64::NAN;
        }
        if log {
            let (a, b) = (lo.log10(), hi.log10());
            let s = 50.0 * (b - a).max(1e-12);
            10f64.powf(v.log10().clamp(a - s, b + s))
        } else {
            let s = 50.0 * (hi - lo).abs().max(1e-300);
            v.clamp(lo - s, hi + s)
        }
    }

    fn point(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let (a, b) = (Fit::one(self.x, x), Fit::one(self.y, y));
        (a.is_finite() && b.is_finite()).then_some((a, b))
    }

    /// The runs of drawable points of a series (a point that cannot be drawn breaks it).
    fn runs(&self, x: &[f64], y: &[f64]) -> Vec<Vec<(f64, f64)>> {
        let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for (a, b) in x.iter().zip(y) {
            match self.point(*a, *b) {
                Some(p) => {
                    if let Some(r) = out.last_mut() {
                        r.push(p)
                    }
                }
                None => out.push(Vec::new()),
            }
        }
        out.retain(|r| !r.is_empty());
        out
    }
}

/// A polyline drawn step-after: horizontal to the next x, then vertical.
fn step_after(run: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(2 * run.len());
    for (i, p) in run.iter().enumerate() {
        if i > 0 {
            out.push((p.0, run[i - 1].1));
        }
        out.push(*p);
    }
    out
}

type Chart<'a, X, Y> = ChartContext<'a, super::canvas::TaggedSvg, Cartesian2d<X, Y>>;

fn draw_layer<X, Y>(chart: &mut Chart<X, Y>, canvas: &Shared, l: &Layer, fit: &Fit) -> Drawn
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    match l {
        Layer::Line {
            x, y, stroke, step, ..
        } => {
            let runs = fit.runs(x, y);
            stroked(canvas, stroke, || {
                chart
                    .draw_series(runs.iter().map(|r| {
                        let pts = if *step { step_after(r) } else { r.clone() };
                        PathElement::new(pts, stroke.style())
                    }))
                    .map(|_| ())
            })
        }
        Layer::Band {
            x,
            lo,
            hi,
            color,
            opacity,
            ..
        } => {
            // One polygon per run of points where both edges can be drawn.
            let mut polys: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
            let mut lower: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
            for ((a, l), h) in x.iter().zip(lo).zip(hi) {
                match (fit.point(*a, *h), fit.point(*a, *l)) {
                    (Some(top), Some(bot)) => {
                        if let (Some(p), Some(b)) = (polys.last_mut(), lower.last_mut()) {
                            p.push(top);
                            b.push(bot);
                        }
                    }
                    _ => {
                        polys.push(Vec::new());
                        lower.push(Vec::new());
                    }
                }
            }
            let style = fill(color, *opacity);
            chart
                .draw_series(
                    polys
                        .into_iter()
                        .zip(lower)
                        .filter(|(p, _)| !p.is_empty())
                        .map(|(mut p, b)| {
                            p.extend(b.into_iter().rev());
                            Polygon::new(p, style)
                        }),
                )
                .map(|_| ())
        }
        Layer::Scatter {
            x,
            y,
            color,
            radius,
            tips,
            ..
        } => {
            let pts: Vec<(usize, (f64, f64))> = x
                .iter()
                .zip(y)
                .enumerate()
                .filter_map(|(i, (a, b))| fit.point(*a, *b).map(|p| (i, p)))
                .collect();
            let titles: Vec<String> = if tips.is_empty() {
                Vec::new()
            } else {
                pts.iter()
                    .map(|(i, _)| tips.get(*i).cloned().unwrap_or_default())
                    .collect()
            };
            let r = k(*radius).max(1) as u32;
            let style = fill(color, 0.75);
            titled(canvas, titles, || {
                chart
                    .draw_series(pts.iter().map(|(_, p)| Circle::new(*p, r, style)))
                    .map(|_| ())
            })
        }
        Layer::Histogram {
            edges,
            counts,
            color,
            ..
        } => {
            let base = if fit.y.2 { fit.y.0 } else { fit.y.0.max(0.0) };
            let bins: Vec<((f64, f64), (f64, f64))> = counts
                .iter()
                .enumerate()
                .filter(|(_, c)| **c > 0.0)
                .filter_map(|(i, c)| {
                    Some((
                        fit.point(*edges.get(i)?, base)?,
                        fit.point(*edges.get(i + 1)?, *c)?,
                    ))
                })
                .collect();
            chart.draw_series(
                bins.iter()
                    .map(|(a, b)| Rectangle::new([*a, *b], fill(color, 0.25))),
            )?;
            let outline = Stroke::solid(color, 1.4);
            stroked(canvas, &outline, || {
                chart
                    .draw_series(bins.iter().map(|(a, b)| {
                        PathElement::new(vec![*a, (a.0, b.1), *b, (b.0, a.1)], outline.style())
                    }))
                    .map(|_| ())
            })
        }
        Layer::HLine { y, stroke, .. } => {
            let pts: Vec<(f64, f64)> = [fit.x.0, fit.x.1]
                .iter()
                .filter_map(|a| fit.point(*a, *y))
                .collect();
            stroked(canvas, stroke, || {
                chart
                    .draw_series(
                        (pts.len() == 2).then(|| PathElement::new(pts.clone(), stroke.style())),
                    )
                    .map(|_| ())
            })
        }
        Layer::VLine { x, stroke, .. } => {
            let pts: Vec<(f64, f64)> = [fit.y.0, fit.y.1]
                .iter()
                .filter_map(|b| fit.point(*x, *b))
                .collect();
            stroked(canvas, stroke, || {
                chart
                    .draw_series(
                        (pts.len() == 2).then(|| PathElement::new(pts.clone(), stroke.style())),
                    )
                    .map(|_| ())
            })
        }
    }
}

/// A text at pixel position `at`, anchored `h` and centred vertically.
pub fn label(root: &Root, text: &str, at: (i32, i32), h: HPos, px: f64, c: &str) -> Drawn {
    root.draw(&Text::new(
        text.to_string(),
        at,
        anchored(px, c, h, VPos::Center),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plots_have_titles_labels_legends_and_hooks() {
        let p = Plot::new("demo", "Demo plot", "t [s]", "rho_e [m]")
            .layer(Layer::line(
                vec![0.0, 1.0, 2.0],
                vec![1.0, f64::NAN, 3.0],
                "#123456",
                Some("nominal".to_string()),
            ))
            .layer(Layer::Band {
                x: vec![0.0, 1.0],
                lo: vec![0.0, 0.0],
                hi: vec![1.0, 2.0],
                color: "#abc".into(),
                opacity: 0.3,
                label: Some("5-95 %".into()),
            })
            .layer(Layer::Scatter {
                x: vec![1.0, 1.5],
                y: vec![1.0, f64::NAN],
                color: "#f00".into(),
                radius: 2.0,
                label: None,
                tips: vec!["s1".into(), "s2".into()],
            });
        let svg = p.render();
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"));
        assert!(svg.contains("data-plot=\"demo\"") && svg.contains("class=\"plot\""));
        assert!(svg.contains("<title>Demo plot</title>"));
        assert!(svg.contains("t [s]") && svg.contains("rho_e [m]"));
        assert!(svg.contains("nominal") && svg.contains("5-95 %"));
        assert!(svg.contains("clip-path=\"url(#clip-demo)\""));
        assert!(!svg.contains("NaN"));
        // The NaN breaks the line into two polylines (plus the legend glyph).
        assert_eq!(svg.matches("stroke=\"#123456\"").count(), 3, "{svg}");
        // One scatter point drawn (the other is NaN), with its hover title.
        assert_eq!(svg.matches("<circle").count(), 1);
        assert!(svg.contains("<title>s1</title></circle>") && !svg.contains("s2"));
        assert!(!svg.contains("data-empty"));
        // Escaping of every text.
        let svg = Plot::new("p<1>", "a < b", "t [s]", "z & w")
            .layer(Layer::line(
                vec![0.0, 1.0],
                vec![0.0, 1.0],
                "#000",
                Some("x<y".to_string()),
            ))
            .render();
        assert!(svg.contains("data-plot=\"p&lt;1&gt;\""));
        assert!(svg.contains("<title>a &lt; b</title>"));
        assert!(svg.contains("z &amp; w") && svg.contains("x&lt;y"));
        assert!(!svg.contains("a < b"));
    }

    #[test]
    fn empty_plots_are_no_data_panels() {
        let p = Plot::new("empty", "Nothing", "t [s]", "y [m]").empty_message("no traced run");
        let svg = p.render();
        assert!(
            svg.contains("data-empty=\"true\"")
                && svg.contains("no data")
                && svg.contains("no traced run")
        );
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"));
        // Only reference lines: still empty.
        let p = Plot::new("e2", "Ref only", "t", "y").layer(Layer::HLine {
            y: 1.0,
            stroke: Stroke::solid("#000", 1.0),
            label: None,
        });
        assert!(p.render().contains("data-empty"));
        // NaN only: empty.
        let p = Plot::new("e3", "NaN", "t", "y").layer(Layer::line(
            vec![f64::NAN],
            vec![1.0],
            "#000",
            None,
        ));
        assert!(p.render().contains("data-empty"));
    }

    #[test]
    fn ticks_steps_dashes_and_log_axes() {
        let p = Plot::new("t", "Ticks", "x", "y")
            .layer(Layer::Line {
                x: vec![0.0, 1.0, 2.0],
                y: vec![0.0, 0.5, 1.0],
                stroke: Stroke::dashed("#000", 1.5),
                label: None,
                step: true,
            })
            .x_domain((0.0, 10.0));
        let svg = p.render();
        // Tick labels from plotters' key points, formatted to the step.
        for t in [">\n0\n<", ">\n2\n<", ">\n10\n<"] {
            assert!(svg.contains(t), "no tick {t:?}");
        }
        // Drawn at K times the size: a 1.5 px dashed line is 6 backend pixels wide.
        assert!(svg.contains("stroke-dasharray=\"20 12\"") && svg.contains("stroke-width=\"6\""));
        let p = Plot {
            x_log: true,
            ..Plot::new("lg", "Log", "peak [N]", "fraction")
        }
        .layer(Layer::line(
            vec![1.0, 10.0, 1e4, 0.0],
            vec![0.0, 0.5, 1.0, 1.0],
            "#000",
            None,
        ));
        let svg = p.render();
        assert!(svg.contains(">\n1e4\n<"), "{svg}");
        assert_eq!(
            (fmt_log(1e5), fmt_log(100.0), fmt_log(0.001)),
            ("1e5".into(), "100".into(), "1e-3".into())
        );
        assert!(svg.contains(">\n100\n<"));
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
    }

    #[test]
    fn tick_hints_follow_the_domain_steps() {
        // [0, 25] in steps of 5: six ticks, and plotters' steps under that bound are 5.
        assert_eq!(tick_hint((0.0, 25.0), 5, false), 6);
        let r = RangedCoordf64::from(0.0..25.0);
        assert_eq!(r.key_points(6), vec![0.0, 5.0, 10.0, 15.0, 20.0, 25.0]);
        let r = RangedCoordf64::from(-2000.0..500.0);
        let n = tick_hint((-2000.0, 500.0), 5, false);
        assert_eq!(r.key_points(n).first(), Some(&-2000.0));
        assert_eq!(r.key_points(n).last(), Some(&500.0));
        assert_eq!(tick_hint((1.0, 1e4), 5, true), 10);
    }

    #[test]
    fn equal_aspect_widens_the_short_axis() {
        let p = Plot {
            equal_aspect: true,
            ..Plot::new("eq", "XY", "x [m]", "y [m]")
        }
        .layer(Layer::line(vec![0.0, 100.0], vec![0.0, 1.0], "#000", None));
        let fr = Frame {
            x0: 60,
            x1: 406,
            y0: 28,
            y1: 248,
        };
        let (xd, yd) = p.domains(fr);
        let ux = (xd.1 - xd.0) / 346.0;
        let uy = (yd.1 - yd.0) / 220.0;
        assert!((ux - uy).abs() < 1e-9 * ux, "{xd:?} {yd:?}");
        assert!(yd.0 < 0.0 && yd.1 > 1.0);
    }
}
