//! Small, dependency-free SVG plotting for the report: scales (linear and log10), nice ticks,
//! line / step / band / scatter / histogram / text layers on numeric axes, categorical bar charts
//! (grouped or stacked, with interval whiskers), legends, titles, axis labels with units, and a
//! "no data" panel when there is nothing to draw. Every text is escaped.
//!
//! A plot is an `<svg>` with a `viewBox` (it scales to its container), a `<title>` (its tooltip
//! and accessible name) and a `data-plot` attribute naming it; an empty plot also carries
//! `data-empty="true"`.

use std::fmt::Write;

/// Colour-blind-safe palette (Okabe-Ito, yellow left out: it is unreadable on white).
pub const PALETTE: [&str; 7] = [
    "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#4D4D4D",
];

/// The palette colour of series `i`.
pub fn color(i: usize) -> &'static str {
    PALETTE[i % PALETTE.len()]
}

/// Escapes text for SVG/HTML content and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c if (c as u32) < 0x20 && c != '\n' && c != '\t' => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// A name usable in an `id` (lower-case ASCII letters, digits and `-`).
pub fn slug(s: &str) -> String {
    let mut out = String::new();
    for c in s.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('-') {
            out.push('-');
        }
    }
    let t = out.trim_matches('-').to_string();
    if t.is_empty() {
        "x".into()
    } else {
        t
    }
}

/// The smallest and largest finite values, `None` when there is none.
pub fn finite_extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    let mut ext: Option<(f64, f64)> = None;
    for v in values {
        if v.is_finite() {
            ext = Some(match ext {
                None => (v, v),
                Some((a, b)) => (a.min(v), b.max(v)),
            });
        }
    }
    ext
}

/// A "nice" step (1, 2 or 5 times a power of ten) giving about `target` intervals over `span`.
pub fn nice_step(span: f64, target: usize) -> f64 {
    let target = target.max(1) as f64;
    if !(span.is_finite() && span > 0.0) {
        return 1.0;
    }
    let raw = span / target;
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let nice = if norm < 1.5 {
        1.0
    } else if norm < 3.0 {
        2.0
    } else if norm < 7.0 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

/// Multiples of [`nice_step`] inside `[lo, hi]` (a single tick for `lo == hi`, none for a bad
/// interval). Ticks are snapped to the step so that `0.1 + 0.2` prints as `0.3`.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi < lo {
        return Vec::new();
    }
    if hi == lo {
        return vec![lo];
    }
    let step = nice_step(hi - lo, target);
    let eps = step * 1e-9;
    let first = (lo / step - 1e-9).ceil() as i64;
    let mut out = Vec::new();
    let mut k = first;
    loop {
        let v = k as f64 * step;
        if v > hi + eps || out.len() > 1000 {
            break;
        }
        // Snap (and turn -0 into 0).
        let v = if v.abs() < eps { 0.0 } else { v };
        out.push(v);
        k += 1;
    }
    out
}

/// `[lo, hi]` widened to multiples of the nice step (degenerate intervals get a margin, bad ones
/// become `[0, 1]`).
pub fn nice_domain(lo: f64, hi: f64, target: usize) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let (lo, hi) = if hi < lo { (hi, lo) } else { (lo, hi) };
    let (lo, hi) = if hi == lo {
        let pad = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        (lo - pad, hi + pad)
    } else {
        (lo, hi)
    };
    let step = nice_step(hi - lo, target);
    let a = (lo / step + 1e-9).floor() * step;
    let b = (hi / step - 1e-9).ceil() * step;
    (a, b)
}

/// Ticks of a log10 axis over `[lo, hi]` (both > 0): the decades (thinned when there are many),
/// with 2 and 5 added when the range spans less than two decades.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi >= lo && hi.is_finite()) {
        return Vec::new();
    }
    let (a, b) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let decades = (b - a).max(1);
    let stride = (decades as f64 / 6.0).ceil().max(1.0) as i32;
    let mults: &[f64] = if decades < 2 {
        &[1.0, 2.0, 5.0]
    } else {
        &[1.0]
    };
    let mut out = Vec::new();
    let mut e = a;
    while e <= b {
        for m in mults {
            let v = m * 10f64.powi(e);
            if v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9) {
                out.push(v);
            }
        }
        e += stride;
    }
    out
}

/// Formats a number compactly with about `sig` significant digits (scientific for very large or
/// very small magnitudes).
pub fn fmt_sig(v: f64, sig: usize) -> String {
    if v.is_nan() {
        return "NaN".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e6).contains(&a) {
        let s = format!("{:.*e}", sig.saturating_sub(1), v);
        // 1.50e3 -> 1.5e3
        if let Some((m, e)) = s.split_once('e') {
            let m = if m.contains('.') {
                m.trim_end_matches('0').trim_end_matches('.')
            } else {
                m
            };
            return format!("{m}e{e}");
        }
        return s;
    }
    let digits = a.log10().floor() as i32;
    let decimals = (sig as i32 - 1 - digits).clamp(0, 12) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Formats a tick value of a linear axis whose ticks are `step` apart.
pub fn fmt_tick(v: f64, step: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e6).contains(&a) {
        return fmt_sig(v, 3);
    }
    let decimals = if step > 0.0 && step.is_finite() {
        (-(step.log10().floor()) as i32).clamp(0, 8) as usize
    } else {
        2
    };
    let s = format!("{v:.decimals$}");
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// A map from data values to pixels, linear or log10.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scale {
    pub lo: f64,
    pub hi: f64,
    pub px0: f64,
    pub px1: f64,
    pub log: bool,
}

impl Scale {
    /// Linear map of `[lo, hi]` onto `[px0, px1]` (a degenerate domain maps to the middle).
    pub fn linear(domain: (f64, f64), range: (f64, f64)) -> Scale {
        Scale {
            lo: domain.0,
            hi: domain.1,
            px0: range.0,
            px1: range.1,
            log: false,
        }
    }

    /// Log10 map of `[lo, hi]` (both > 0) onto `[px0, px1]`.
    pub fn log10(domain: (f64, f64), range: (f64, f64)) -> Scale {
        Scale {
            lo: domain.0,
            hi: domain.1,
            px0: range.0,
            px1: range.1,
            log: true,
        }
    }

    fn t(&self, v: f64) -> f64 {
        if self.log {
            v.log10()
        } else {
            v
        }
    }

    /// The pixel of `v` (`NaN` for NaN, or for `v <= 0` on a log scale). Far-out values are
    /// clamped so that the SVG stays well-formed (the plot area clips them).
    pub fn map(&self, v: f64) -> f64 {
        if v.is_nan() || (self.log && v <= 0.0) {
            return f64::NAN;
        }
        let (a, b) = (self.t(self.lo), self.t(self.hi));
        let mid = 0.5 * (self.px0 + self.px1);
        if !(b - a).is_finite() || b == a {
            return mid;
        }
        let p = self.px0 + (self.t(v) - a) / (b - a) * (self.px1 - self.px0);
        let span = (self.px1 - self.px0).abs().max(1.0);
        p.clamp(mid - 50.0 * span, mid + 50.0 * span)
    }

    /// About `target` tick values inside the domain.
    pub fn ticks(&self, target: usize) -> Vec<f64> {
        if self.log {
            log_ticks(self.lo, self.hi)
        } else {
            nice_ticks(self.lo, self.hi, target)
        }
    }

    /// Tick labels for [`Scale::ticks`].
    pub fn tick_labels(&self, ticks: &[f64]) -> Vec<String> {
        if self.log {
            return ticks.iter().map(|&v| fmt_sig(v, 2)).collect();
        }
        let step = if ticks.len() >= 2 {
            ticks[1] - ticks[0]
        } else {
            nice_step(self.hi - self.lo, 5)
        };
        ticks.iter().map(|&v| fmt_tick(v, step)).collect()
    }
}

/// The empirical CDF of the finite values with `total` as the denominator (so that, e.g., runs
/// that never settled keep the curve below 1): points `(v_i, (i+1)/total)` of the sorted values,
/// preceded by `(v_0, 0)`, to be drawn as a step-after line.
pub fn ecdf(values: &[f64], total: usize) -> (Vec<f64>, Vec<f64>) {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let n = total.max(v.len()).max(1) as f64;
    let mut xs = Vec::with_capacity(v.len() + 1);
    let mut ys = Vec::with_capacity(v.len() + 1);
    if let Some(&first) = v.first() {
        xs.push(first);
        ys.push(0.0);
    }
    for (i, x) in v.iter().enumerate() {
        xs.push(*x);
        ys.push((i + 1) as f64 / n);
    }
    (xs, ys)
}

/// A histogram of the finite values: `bins` equal bins over `range` (default: the data's extent,
/// widened when degenerate). Returns the `bins + 1` edges and the counts; values at the upper
/// edge fall in the last bin, values outside `range` are left out. No finite value: no bins.
pub fn histogram(values: &[f64], bins: usize, range: Option<(f64, f64)>) -> (Vec<f64>, Vec<f64>) {
    let finite: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let Some((mut lo, mut hi)) = range.or_else(|| finite_extent(finite.iter().copied())) else {
        return (Vec::new(), Vec::new());
    };
    if finite.is_empty() {
        return (Vec::new(), Vec::new());
    }
    if hi <= lo {
        let pad = if lo == 0.0 { 0.5 } else { lo.abs() * 0.05 };
        lo -= pad;
        hi += pad;
    }
    let bins = bins.max(1);
    let w = (hi - lo) / bins as f64;
    let edges: Vec<f64> = (0..=bins).map(|i| lo + i as f64 * w).collect();
    let mut counts = vec![0.0; bins];
    for x in finite {
        if x < lo || x > hi {
            continue;
        }
        let i = (((x - lo) / w) as usize).min(bins - 1);
        counts[i] += 1.0;
    }
    (edges, counts)
}

/// Fewer points for plotting: at most about `max_points`, keeping the first and last points and
/// the minimum and maximum of every bucket (so spikes survive). NaN in `y` is kept as a gap.
pub fn decimate(x: &[f64], y: &[f64], max_points: usize) -> (Vec<f64>, Vec<f64>) {
    let n = x.len().min(y.len());
    if n <= max_points.max(4) {
        return (x[..n].to_vec(), y[..n].to_vec());
    }
    let buckets = (max_points.max(4) - 2) / 2;
    let mut ox = vec![x[0]];
    let mut oy = vec![y[0]];
    let inner = n - 2;
    for b in 0..buckets {
        let s = 1 + b * inner / buckets;
        let e = 1 + (b + 1) * inner / buckets;
        if s >= e {
            continue;
        }
        let (mut imin, mut imax) = (usize::MAX, usize::MAX);
        let mut gap = None;
        for i in s..e {
            if y[i].is_nan() {
                gap.get_or_insert(i);
                continue;
            }
            if imin == usize::MAX || y[i] < y[imin] {
                imin = i;
            }
            if imax == usize::MAX || y[i] > y[imax] {
                imax = i;
            }
        }
        let mut idx: Vec<usize> = [imin, imax, gap.unwrap_or(usize::MAX)]
            .into_iter()
            .filter(|&i| i != usize::MAX)
            .collect();
        idx.sort_unstable();
        idx.dedup();
        for i in idx {
            ox.push(x[i]);
            oy.push(y[i]);
        }
    }
    ox.push(x[n - 1]);
    oy.push(y[n - 1]);
    (ox, oy)
}

/// How a line is drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct Stroke {
    pub color: String,
    pub width: f64,
    /// SVG dash pattern, e.g. `"5 3"`.
    pub dash: Option<String>,
}

impl Stroke {
    pub fn solid(color: &str, width: f64) -> Stroke {
        Stroke {
            color: color.into(),
            width,
            dash: None,
        }
    }

    pub fn dashed(color: &str, width: f64) -> Stroke {
        Stroke {
            color: color.into(),
            width,
            dash: Some("5 3".into()),
        }
    }
}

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
    /// A text at data coordinates (anchor: "start", "middle" or "end").
    Text {
        x: f64,
        y: f64,
        text: String,
        anchor: &'static str,
        color: String,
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

    /// Whether the layer holds a finite data point (reference lines and texts do not count).
    fn has_data(&self) -> bool {
        let pairs =
            |x: &[f64], y: &[f64]| x.iter().zip(y).any(|(a, b)| a.is_finite() && b.is_finite());
        match self {
            Layer::Line { x, y, .. } | Layer::Scatter { x, y, .. } => pairs(x, y),
            Layer::Band { x, lo, hi, .. } => pairs(x, lo) || pairs(x, hi),
            Layer::Histogram { counts, .. } => !counts.is_empty(),
            Layer::HLine { .. } | Layer::VLine { .. } | Layer::Text { .. } => false,
        }
    }

    fn x_values(&self) -> Vec<f64> {
        match self {
            Layer::Line { x, .. } | Layer::Band { x, .. } | Layer::Scatter { x, .. } => x.clone(),
            Layer::Histogram { edges, .. } => edges.clone(),
            Layer::VLine { x, .. } => vec![*x],
            Layer::Text { x, .. } => vec![*x],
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
            Layer::Text { y, .. } => vec![*y],
            Layer::VLine { .. } => Vec::new(),
        }
    }

    fn legend(&self) -> Option<LegendItem> {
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
            } => Some(LegendItem {
                label: l.clone(),
                color: stroke.color.clone(),
                kind: LegendKind::Line(stroke.dash.clone()),
            }),
            Layer::Band {
                color,
                label: Some(l),
                ..
            }
            | Layer::Histogram {
                color,
                label: Some(l),
                ..
            } => Some(LegendItem {
                label: l.clone(),
                color: color.clone(),
                kind: LegendKind::Patch,
            }),
            Layer::Scatter {
                color,
                label: Some(l),
                ..
            } => Some(LegendItem {
                label: l.clone(),
                color: color.clone(),
                kind: LegendKind::Dot,
            }),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum LegendKind {
    Line(Option<String>),
    Patch,
    Dot,
}

#[derive(Debug, Clone, PartialEq)]
struct LegendItem {
    label: String,
    color: String,
    kind: LegendKind,
}

const FONT: &str =
    "font-family=\"system-ui, -apple-system, 'Segoe UI', 'DejaVu Sans', sans-serif\"";
/// Approximate width of a character of the 11 px legend / tick font.
const CHAR_W: f64 = 6.2;

fn f(v: f64) -> String {
    // One decimal is plenty at these sizes and keeps the file small.
    let r = (v * 10.0).round() / 10.0;
    if r == r.trunc() {
        format!("{}", r as i64)
    } else {
        format!("{r:.1}")
    }
}

/// Lays the legend items out in rows of width `width` starting at `x0`; returns the SVG and the
/// height used.
fn legend_svg(items: &[LegendItem], x0: f64, y0: f64, width: f64) -> (String, f64) {
    if items.is_empty() {
        return (String::new(), 0.0);
    }
    let mut s = String::from("<g class=\"legend\">");
    let (mut x, mut y) = (x0, y0);
    let row_h = 15.0;
    for it in items {
        let label: String = truncate(&it.label, 40);
        let w = 22.0 + label.chars().count() as f64 * CHAR_W + 12.0;
        if x > x0 && x + w > x0 + width {
            x = x0;
            y += row_h;
        }
        let cy = y + 5.0;
        match &it.kind {
            LegendKind::Line(dash) => {
                let d = dash
                    .as_ref()
                    .map(|d| format!(" stroke-dasharray=\"{d}\""))
                    .unwrap_or_default();
                let _ = write!(s, "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{}\" stroke-width=\"2\"{d}/>", f(x), f(cy), f(x + 18.0), f(cy), escape(&it.color));
            }
            LegendKind::Patch => {
                let _ = write!(s, "<rect x=\"{}\" y=\"{}\" width=\"18\" height=\"9\" fill=\"{}\" fill-opacity=\"0.45\" stroke=\"{}\"/>", f(x), f(cy - 4.5), escape(&it.color), escape(&it.color));
            }
            LegendKind::Dot => {
                let _ = write!(
                    s,
                    "<circle cx=\"{}\" cy=\"{}\" r=\"3.5\" fill=\"{}\"/>",
                    f(x + 9.0),
                    f(cy),
                    escape(&it.color)
                );
            }
        }
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{}\" font-size=\"11\" fill=\"#222\">{}</text>",
            f(x + 22.0),
            f(cy + 4.0),
            escape(&label)
        );
        x += w;
    }
    s.push_str("</g>");
    (s, y - y0 + row_h)
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        let mut t: String = s.chars().take(n.saturating_sub(1)).collect();
        t.push('…');
        t
    }
}

fn svg_open(name: &str, title: &str, w: f64, h: f64, empty: bool) -> String {
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"plot\" viewBox=\"0 0 {} {}\" width=\"{}\" height=\"{}\" role=\"img\" aria-label=\"{}\" data-plot=\"{}\"{} {FONT}><title>{}</title><rect x=\"0\" y=\"0\" width=\"{}\" height=\"{}\" fill=\"#fff\"/><text x=\"{}\" y=\"17\" text-anchor=\"middle\" font-size=\"13\" font-weight=\"600\" fill=\"#111\">{}</text>",
        f(w),
        f(h),
        f(w),
        f(h),
        escape(title),
        escape(name),
        if empty { " data-empty=\"true\"" } else { "" },
        escape(title),
        f(w),
        f(h),
        f(w / 2.0),
        escape(&truncate(title, (w / 7.0) as usize))
    )
}

/// The "no data" panel: the frame, the title and a message.
fn empty_panel(name: &str, title: &str, message: &str, w: f64, h: f64) -> String {
    let mut s = svg_open(name, title, w, h, true);
    let _ = write!(
        s,
        "<rect x=\"10\" y=\"28\" width=\"{}\" height=\"{}\" fill=\"#fafafa\" stroke=\"#ccc\" stroke-dasharray=\"4 3\"/><text x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"13\" fill=\"#777\">no data</text><text x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"11\" fill=\"#888\">{}</text></svg>",
        f(w - 20.0),
        f(h - 38.0),
        f(w / 2.0),
        f(h / 2.0 + 4.0),
        f(w / 2.0),
        f(h / 2.0 + 22.0),
        escape(&truncate(message, (w / 6.0) as usize))
    );
    s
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
    /// No axes, ticks or grid (e.g. a projected 3D view that draws its own box).
    pub hide_axes: bool,
    pub layers: Vec<Layer>,
    /// Shown under "no data" when there is nothing to draw.
    pub empty_message: String,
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
            hide_axes: false,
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
        if self.hide_axes && !log {
            // No ticks to align with: the data's extent with a small margin.
            let (a, b) = finite_extent(values).unwrap_or((0.0, 1.0));
            let pad = if b > a { 0.04 * (b - a) } else { 1.0 };
            return (a - pad, b + pad);
        }
        // Markers are not cut in half at the frame.
        let pad_frac = if self
            .layers
            .iter()
            .any(|l| matches!(l, Layer::Scatter { .. }))
        {
            0.03
        } else {
            0.0
        };
        if log {
            let Some((a, b)) = finite_extent(values.into_iter().filter(|v| *v > 0.0)) else {
                return (1.0, 10.0);
            };
            let (a, b) = (10f64.powf(a.log10().floor()), 10f64.powf(b.log10().ceil()));
            if b > a {
                (a, b)
            } else {
                (a, a * 10.0)
            }
        } else {
            let (a, b) = finite_extent(values).unwrap_or((0.0, 1.0));
            let pad = pad_frac * (b - a);
            nice_domain(a - pad, b + pad, target)
        }
    }

    /// The SVG.
    pub fn render(&self) -> String {
        let (w, h) = (self.width, self.height);
        if !self.has_data() {
            let msg = if self.empty_message.is_empty() {
                "nothing to plot"
            } else {
                &self.empty_message
            };
            return empty_panel(&self.name, &self.title, msg, w, h);
        }
        let legend: Vec<LegendItem> = self.layers.iter().filter_map(Layer::legend).collect();
        let left = if self.hide_axes { 12.0 } else { 60.0 };
        let right = 14.0;
        let (leg, leg_h) = legend_svg(&legend, left, 26.0, w - left - right);
        let top = 28.0 + if leg_h > 0.0 { leg_h + 4.0 } else { 0.0 };
        let bottom = if self.hide_axes { 10.0 } else { 42.0 };
        let (x0, x1, y0, y1) = (left, w - right, top, h - bottom);
        let mut xd = self.domain(
            self.layers.iter().flat_map(Layer::x_values).collect(),
            self.x_domain,
            self.x_log,
            6,
        );
        let mut yd = self.domain(
            self.layers.iter().flat_map(Layer::y_values).collect(),
            self.y_domain,
            self.y_log,
            5,
        );
        if self.equal_aspect && !self.x_log && !self.y_log {
            let ux = (xd.1 - xd.0) / (x1 - x0);
            let uy = (yd.1 - yd.0) / (y1 - y0);
            if ux > uy {
                let c = 0.5 * (yd.0 + yd.1);
                let half = 0.5 * ux * (y1 - y0);
                yd = (c - half, c + half);
            } else {
                let c = 0.5 * (xd.0 + xd.1);
                let half = 0.5 * uy * (x1 - x0);
                xd = (c - half, c + half);
            }
        }
        let xs = if self.x_log {
            Scale::log10(xd, (x0, x1))
        } else {
            Scale::linear(xd, (x0, x1))
        };
        let ys = if self.y_log {
            Scale::log10(yd, (y1, y0))
        } else {
            Scale::linear(yd, (y1, y0))
        };
        let clip = format!("clip-{}", slug(&self.name));
        let mut s = svg_open(&self.name, &self.title, w, h, false);
        s.push_str(&leg);
        let _ = write!(s, "<defs><clipPath id=\"{clip}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath></defs>", f(x0), f(y0), f(x1 - x0), f(y1 - y0));
        if !self.hide_axes {
            s.push_str(&axes_svg(
                &xs,
                &ys,
                (x0, x1, y0, y1),
                &self.x_label,
                &self.y_label,
                h,
            ));
        }
        let _ = write!(s, "<g clip-path=\"url(#{clip})\">");
        for l in self
            .layers
            .iter()
            .filter(|l| !matches!(l, Layer::Text { .. }))
        {
            s.push_str(&layer_svg(l, &xs, &ys, (x0, x1, y0, y1)));
        }
        s.push_str("</g>");
        // Annotations are not clipped.
        for l in self
            .layers
            .iter()
            .filter(|l| matches!(l, Layer::Text { .. }))
        {
            s.push_str(&layer_svg(l, &xs, &ys, (x0, x1, y0, y1)));
        }
        if !self.hide_axes {
            let _ = write!(s, "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#888\"/>", f(x0), f(y0), f(x1 - x0), f(y1 - y0));
        }
        s.push_str("</svg>");
        s
    }
}

fn axes_svg(
    xs: &Scale,
    ys: &Scale,
    area: (f64, f64, f64, f64),
    x_label: &str,
    y_label: &str,
    h: f64,
) -> String {
    let (x0, x1, y0, y1) = area;
    let mut s = String::from("<g class=\"axes\">");
    let xt = xs.ticks(6);
    let xl = xs.tick_labels(&xt);
    // Thin the labels when they would overlap.
    let max_chars = xl.iter().map(|l| l.chars().count()).max().unwrap_or(1) as f64;
    let room = (x1 - x0) / (xt.len().max(1) as f64);
    let every = ((max_chars * CHAR_W + 6.0) / room).ceil().max(1.0) as usize;
    for (i, (v, l)) in xt.iter().zip(&xl).enumerate() {
        let p = xs.map(*v);
        if !p.is_finite() {
            continue;
        }
        let _ = write!(
            s,
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#e6e6e6\"/>",
            f(p),
            f(y0),
            f(p),
            f(y1)
        );
        if i % every == 0 {
            let _ = write!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"10.5\" fill=\"#444\">{}</text>", f(p), f(y1 + 14.0), escape(l));
        }
    }
    let yt = ys.ticks(5);
    let yl = ys.tick_labels(&yt);
    for (v, l) in yt.iter().zip(&yl) {
        let p = ys.map(*v);
        if !p.is_finite() {
            continue;
        }
        let _ = write!(
            s,
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#e6e6e6\"/>",
            f(x0),
            f(p),
            f(x1),
            f(p)
        );
        let _ = write!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"end\" font-size=\"10.5\" fill=\"#444\">{}</text>", f(x0 - 4.0), f(p + 3.5), escape(&truncate(l, 8)));
    }
    // Zero line when zero is inside the domain.
    if !ys.log && ys.lo < 0.0 && ys.hi > 0.0 {
        let p = ys.map(0.0);
        let _ = write!(
            s,
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#bbb\"/>",
            f(x0),
            f(p),
            f(x1),
            f(p)
        );
    }
    let _ = write!(
        s,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"11.5\" fill=\"#222\">{}</text>",
        f(0.5 * (x0 + x1)),
        f(h - 8.0),
        escape(x_label)
    );
    let cy = 0.5 * (y0 + y1);
    let _ = write!(s, "<text x=\"13\" y=\"{}\" text-anchor=\"middle\" font-size=\"11.5\" fill=\"#222\" transform=\"rotate(-90 13 {})\">{}</text>", f(cy), f(cy), escape(y_label));
    s.push_str("</g>");
    s
}

fn path_data(x: &[f64], y: &[f64], xs: &Scale, ys: &Scale, step: bool) -> String {
    let mut d = String::new();
    let mut pen = false;
    for (a, b) in x.iter().zip(y) {
        let (px, py) = (xs.map(*a), ys.map(*b));
        if !(px.is_finite() && py.is_finite()) {
            pen = false;
            continue;
        }
        if !pen {
            let _ = write!(d, "M{} {}", f(px), f(py));
            pen = true;
        } else if step {
            let _ = write!(d, "H{}V{}", f(px), f(py));
        } else {
            let _ = write!(d, "L{} {}", f(px), f(py));
        }
    }
    d
}

fn stroke_attrs(st: &Stroke) -> String {
    let dash = st
        .dash
        .as_ref()
        .map(|d| format!(" stroke-dasharray=\"{}\"", escape(d)))
        .unwrap_or_default();
    format!(
        "fill=\"none\" stroke=\"{}\" stroke-width=\"{}\" stroke-linejoin=\"round\"{dash}",
        escape(&st.color),
        st.width
    )
}

fn layer_svg(l: &Layer, xs: &Scale, ys: &Scale, area: (f64, f64, f64, f64)) -> String {
    let (x0, x1, y0, y1) = area;
    let mut s = String::new();
    match l {
        Layer::Line {
            x, y, stroke, step, ..
        } => {
            let d = path_data(x, y, xs, ys, *step);
            if !d.is_empty() {
                let _ = write!(s, "<path d=\"{d}\" {}/>", stroke_attrs(stroke));
            }
        }
        Layer::Band {
            x,
            lo,
            hi,
            color,
            opacity,
            ..
        } => {
            // One polygon per run of finite points.
            let n = x.len().min(lo.len()).min(hi.len());
            let mut i = 0;
            while i < n {
                let ok = |k: usize| {
                    xs.map(x[k]).is_finite()
                        && ys.map(lo[k]).is_finite()
                        && ys.map(hi[k]).is_finite()
                };
                if !ok(i) {
                    i += 1;
                    continue;
                }
                let start = i;
                while i < n && ok(i) {
                    i += 1;
                }
                let mut d = String::new();
                for k in start..i {
                    let _ = write!(
                        d,
                        "{}{} {}",
                        if k == start { "M" } else { "L" },
                        f(xs.map(x[k])),
                        f(ys.map(hi[k]))
                    );
                }
                for k in (start..i).rev() {
                    let _ = write!(d, "L{} {}", f(xs.map(x[k])), f(ys.map(lo[k])));
                }
                d.push('Z');
                let _ = write!(
                    s,
                    "<path d=\"{d}\" fill=\"{}\" fill-opacity=\"{opacity}\" stroke=\"none\"/>",
                    escape(color)
                );
            }
        }
        Layer::Scatter {
            x,
            y,
            color,
            radius,
            tips,
            ..
        } => {
            let _ = write!(s, "<g fill=\"{}\" fill-opacity=\"0.75\">", escape(color));
            for (i, (a, b)) in x.iter().zip(y).enumerate() {
                let (px, py) = (xs.map(*a), ys.map(*b));
                if px.is_finite() && py.is_finite() {
                    match tips.get(i) {
                        Some(t) => {
                            let _ = write!(s, "<circle cx=\"{}\" cy=\"{}\" r=\"{radius}\"><title>{}</title></circle>", f(px), f(py), escape(t));
                        }
                        None => {
                            let _ = write!(
                                s,
                                "<circle cx=\"{}\" cy=\"{}\" r=\"{radius}\"/>",
                                f(px),
                                f(py)
                            );
                        }
                    }
                }
            }
            s.push_str("</g>");
        }
        Layer::Histogram {
            edges,
            counts,
            color,
            ..
        } => {
            let base = if ys.log {
                ys.px0
            } else {
                ys.map(0.0_f64.max(ys.lo))
            };
            let mut d = String::new();
            for (i, c) in counts.iter().enumerate() {
                let (a, b) = (xs.map(edges[i]), xs.map(edges[i + 1]));
                let top = ys.map(*c);
                if !(a.is_finite() && b.is_finite() && top.is_finite()) || *c <= 0.0 {
                    continue;
                }
                let _ = write!(s, "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{}\" fill-opacity=\"0.25\"/>", f(a), f(top), f((b - a).max(0.5)), f((base - top).max(0.0)), escape(color));
                let _ = write!(d, "M{} {}V{}H{}V{}", f(a), f(base), f(top), f(b), f(base));
            }
            if !d.is_empty() {
                let _ = write!(
                    s,
                    "<path d=\"{d}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.4\"/>",
                    escape(color)
                );
            }
        }
        Layer::HLine { y, stroke, .. } => {
            let p = ys.map(*y);
            if p.is_finite() {
                let _ = write!(
                    s,
                    "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" {}/>",
                    f(x0),
                    f(p),
                    f(x1),
                    f(p),
                    stroke_attrs(stroke)
                );
            }
        }
        Layer::VLine { x, stroke, .. } => {
            let p = xs.map(*x);
            if p.is_finite() {
                let _ = write!(
                    s,
                    "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" {}/>",
                    f(p),
                    f(y0),
                    f(p),
                    f(y1),
                    stroke_attrs(stroke)
                );
            }
        }
        Layer::Text {
            x,
            y,
            text,
            anchor,
            color,
        } => {
            let (px, py) = (xs.map(*x), ys.map(*y));
            if px.is_finite() && py.is_finite() {
                let _ = write!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"{anchor}\" font-size=\"11\" fill=\"{}\">{}</text>", f(px), f(py), escape(color), escape(text));
            }
        }
    }
    s
}

/// One series of a bar chart: a value per category (NaN: no bar), optional intervals drawn as
/// whiskers, and optional per-bar colours (default: `color`).
#[derive(Debug, Clone, PartialEq)]
pub struct BarSeries {
    pub label: String,
    pub color: String,
    pub values: Vec<f64>,
    pub intervals: Option<Vec<(f64, f64)>>,
    pub bar_colors: Option<Vec<String>>,
}

/// A horizontal bar chart over categories (one row per category), series grouped or stacked.
#[derive(Debug, Clone, PartialEq)]
pub struct BarChart {
    pub name: String,
    pub title: String,
    pub categories: Vec<String>,
    pub series: Vec<BarSeries>,
    /// The value axis label, with units.
    pub value_label: String,
    pub stacked: bool,
    /// Fixed value domain (default: from the data, always including 0).
    pub domain: Option<(f64, f64)>,
    pub width: f64,
    /// Height of one category row [px].
    pub row_height: f64,
    /// Print each bar's value at its end.
    pub show_values: bool,
    pub legend: bool,
    pub empty_message: String,
}

impl BarChart {
    pub fn new(
        name: impl Into<String>,
        title: impl Into<String>,
        value_label: impl Into<String>,
    ) -> BarChart {
        BarChart {
            name: name.into(),
            title: title.into(),
            categories: Vec::new(),
            series: Vec::new(),
            value_label: value_label.into(),
            stacked: false,
            domain: None,
            width: 420.0,
            row_height: 28.0,
            show_values: false,
            legend: true,
            empty_message: String::new(),
        }
    }

    fn has_data(&self) -> bool {
        !self.categories.is_empty()
            && self
                .series
                .iter()
                .any(|s| s.values.iter().any(|v| v.is_finite()))
    }

    /// The SVG.
    pub fn render(&self) -> String {
        let w = self.width;
        let n = self.categories.len();
        if !self.has_data() {
            let msg = if self.empty_message.is_empty() {
                "nothing to plot"
            } else {
                &self.empty_message
            };
            return empty_panel(&self.name, &self.title, msg, w, 200.0);
        }
        let label_chars = self
            .categories
            .iter()
            .map(|c| c.chars().count())
            .max()
            .unwrap_or(4)
            .min(30);
        let left = 16.0 + label_chars as f64 * CHAR_W;
        let right = if self.show_values { 52.0 } else { 16.0 };
        let items: Vec<LegendItem> = if self.legend && (self.series.len() > 1 || self.stacked) {
            self.series
                .iter()
                .map(|s| LegendItem {
                    label: s.label.clone(),
                    color: s.color.clone(),
                    kind: LegendKind::Patch,
                })
                .collect()
        } else {
            Vec::new()
        };
        let (leg, leg_h) = legend_svg(&items, 12.0, 26.0, w - 24.0);
        let top = 30.0 + if leg_h > 0.0 { leg_h + 4.0 } else { 0.0 };
        let plot_h = self.row_height * n as f64;
        let h = top + plot_h + 42.0;
        let (x0, x1, y0, y1) = (left, w - right, top, top + plot_h);

        let mut vals: Vec<f64> = vec![0.0];
        if self.stacked {
            for c in 0..n {
                let (mut pos, mut neg) = (0.0, 0.0);
                for s in &self.series {
                    let v = s.values.get(c).copied().unwrap_or(f64::NAN);
                    if v.is_finite() {
                        if v >= 0.0 {
                            pos += v
                        } else {
                            neg += v
                        }
                    }
                }
                vals.extend([pos, neg]);
            }
        } else {
            for s in &self.series {
                vals.extend(s.values.iter().copied());
                if let Some(iv) = &s.intervals {
                    vals.extend(iv.iter().flat_map(|&(a, b)| [a, b]));
                }
            }
        }
        let dom = match self.domain {
            Some(d) if d.1 > d.0 => d,
            _ => {
                let (a, b) = finite_extent(vals).unwrap_or((0.0, 1.0));
                nice_domain(a, b, 5)
            }
        };
        let xs = Scale::linear(dom, (x0, x1));
        let mut s = svg_open(&self.name, &self.title, w, h, false);
        s.push_str(&leg);
        // Grid and value ticks.
        let ticks = xs.ticks(5);
        let labels = xs.tick_labels(&ticks);
        for (v, l) in ticks.iter().zip(&labels) {
            let p = xs.map(*v);
            let _ = write!(
                s,
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#e6e6e6\"/>",
                f(p),
                f(y0),
                f(p),
                f(y1)
            );
            let _ = write!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"10.5\" fill=\"#444\">{}</text>", f(p), f(y1 + 14.0), escape(l));
        }
        let zero = xs.map(0.0_f64.clamp(dom.0, dom.1));
        let _ = write!(
            s,
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#999\"/>",
            f(zero),
            f(y0),
            f(zero),
            f(y1)
        );
        let groups = if self.stacked {
            1
        } else {
            self.series.len().max(1)
        };
        let band = self.row_height * 0.78;
        let bar_h = band / groups as f64;
        for (c, cat) in self.categories.iter().enumerate() {
            let row_top = y0 + c as f64 * self.row_height + (self.row_height - band) / 2.0;
            let _ = write!(
                s,
                "<text x=\"{}\" y=\"{}\" text-anchor=\"end\" font-size=\"11\" fill=\"#222\"><title>{}</title>{}</text>",
                f(x0 - 6.0),
                f(row_top + band / 2.0 + 4.0),
                escape(cat),
                escape(&truncate(cat, 30))
            );
            let (mut pos, mut neg) = (0.0, 0.0);
            for (k, ser) in self.series.iter().enumerate() {
                let v = ser.values.get(c).copied().unwrap_or(f64::NAN);
                if !v.is_finite() {
                    continue;
                }
                let color = ser
                    .bar_colors
                    .as_ref()
                    .and_then(|b| b.get(c))
                    .unwrap_or(&ser.color);
                let (a, b, top) = if self.stacked {
                    let (a, b) = if v >= 0.0 {
                        pos += v;
                        (pos - v, pos)
                    } else {
                        neg += v;
                        (neg, neg - v)
                    };
                    (a, b, row_top)
                } else {
                    (v.min(0.0), v.max(0.0), row_top + k as f64 * bar_h)
                };
                let (pa, pb) = (xs.map(a), xs.map(b));
                let tip = format!("{} / {}: {}", cat, ser.label, fmt_sig(v, 4));
                let _ = write!(
                    s,
                    "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{}\" fill-opacity=\"0.85\"><title>{}</title></rect>",
                    f(pa.min(pb)),
                    f(top + 0.5),
                    f((pb - pa).abs().max(if v != 0.0 { 1.0 } else { 0.0 })),
                    f(if self.stacked { band } else { bar_h } - 1.0),
                    escape(color),
                    escape(&tip)
                );
                let cy = top + (if self.stacked { band } else { bar_h }) / 2.0;
                if let Some((lo, hi)) = ser.intervals.as_ref().and_then(|iv| iv.get(c)).copied() {
                    if lo.is_finite() && hi.is_finite() && !self.stacked {
                        let (pl, ph) = (xs.map(lo), xs.map(hi));
                        let _ = write!(
                            s,
                            "<path d=\"M{} {}H{}M{} {}V{}M{} {}V{}\" stroke=\"#111\" stroke-width=\"1.3\" fill=\"none\"/>",
                            f(pl),
                            f(cy),
                            f(ph),
                            f(pl),
                            f(cy - 4.0),
                            f(cy + 4.0),
                            f(ph),
                            f(cy - 4.0),
                            f(cy + 4.0)
                        );
                    }
                }
                if self.show_values && !self.stacked {
                    let end = ser
                        .intervals
                        .as_ref()
                        .and_then(|iv| iv.get(c))
                        .map(|&(_, hi)| xs.map(hi))
                        .filter(|p| p.is_finite())
                        .unwrap_or(pb)
                        .max(pb);
                    let label = fmt_sig(v, 3);
                    let need = label.chars().count() as f64 * 5.8 + 6.0;
                    // Outside the bar's end when there is room, else inside it in white.
                    let (tx, anchor, fill) = if v < 0.0 {
                        if pa - x0 >= need {
                            (pa - 3.0, "end", "#333")
                        } else {
                            (pa + 3.0, "start", "#fff")
                        }
                    } else if x1 + right - end >= need {
                        (end + 3.0, "start", "#333")
                    } else {
                        (pb - 3.0, "end", "#fff")
                    };
                    let _ = write!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"{anchor}\" font-size=\"10\" fill=\"{fill}\">{}</text>", f(tx), f(cy + 3.5), escape(&label));
                }
            }
        }
        let _ = write!(
            s,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#888\"/>",
            f(x0),
            f(y0),
            f(x1 - x0),
            f(y1 - y0)
        );
        let _ = write!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"11.5\" fill=\"#222\">{}</text>", f(0.5 * (x0 + x1)), f(h - 8.0), escape(&self.value_label));
        s.push_str("</svg>");
        s
    }
}

/// An oblique (axonometric) projection of 3D points onto the plane: azimuth `az` and elevation
/// `el` [rad]; the vertical screen axis is `z` (up in the picture when `z_up`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    pub az: f64,
    pub el: f64,
    pub z_up: bool,
    /// Per-axis centre and scale (normalising the bounding box to a unit cube).
    pub centre: [f64; 3],
    pub scale: [f64; 3],
}

impl Projection {
    /// A projection of the box `[lo, hi]` normalised to the unit cube.
    pub fn fit(lo: [f64; 3], hi: [f64; 3], az: f64, el: f64, z_up: bool) -> Projection {
        let mut centre = [0.0; 3];
        let mut scale = [1.0; 3];
        for k in 0..3 {
            centre[k] = 0.5 * (lo[k] + hi[k]);
            let span = hi[k] - lo[k];
            scale[k] = if span.is_finite() && span > 0.0 {
                1.0 / span
            } else {
                1.0
            };
        }
        Projection {
            az,
            el,
            z_up,
            centre,
            scale,
        }
    }

    /// Screen coordinates (x to the right, y up) of a point.
    pub fn project(&self, p: [f64; 3]) -> (f64, f64) {
        let n: Vec<f64> = (0..3)
            .map(|k| (p[k] - self.centre[k]) * self.scale[k])
            .collect();
        let (ca, sa) = (self.az.cos(), self.az.sin());
        let (ce, se) = (self.el.cos(), self.el.sin());
        let sx = -n[0] * sa + n[1] * ca;
        let depth = n[0] * ca + n[1] * sa;
        let z = if self.z_up { n[2] } else { -n[2] };
        let sy = z * ce - depth * se;
        (sx, sy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_steps_and_ticks() {
        assert_eq!(nice_step(10.0, 5), 2.0);
        assert_eq!(nice_step(1.0, 5), 0.2);
        assert_eq!(nice_step(100.0, 4), 20.0);
        assert_eq!(nice_step(7.0, 1), 10.0);
        assert_eq!(nice_step(0.0, 5), 1.0);
        assert_eq!(
            nice_ticks(0.0, 10.0, 5),
            vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]
        );
        assert_eq!(nice_ticks(-1.0, 1.0, 4), vec![-1.0, -0.5, 0.0, 0.5, 1.0]);
        let t = nice_ticks(0.1, 0.35, 5);
        assert_eq!(t.len(), 6);
        assert_eq!(fmt_tick(t[4], t[1] - t[0]), "0.30");
        assert_eq!(nice_ticks(3.0, 3.0, 5), vec![3.0]);
        assert!(nice_ticks(2.0, 1.0, 5).is_empty());
        assert!(nice_ticks(f64::NAN, 1.0, 5).is_empty());
        // No -0 and ticks within range.
        for v in nice_ticks(-0.3, 0.3, 6) {
            assert!((-0.3 - 1e-12..=0.3 + 1e-12).contains(&v));
            assert!(!(v == 0.0 && v.is_sign_negative()));
        }
    }

    #[test]
    fn nice_domains() {
        assert_eq!(nice_domain(0.3, 9.7, 5), (0.0, 10.0));
        assert_eq!(nice_domain(-12.0, 3.0, 5), (-15.0, 5.0));
        let (a, b) = nice_domain(5.0, 5.0, 5);
        assert!(a < 5.0 && b > 5.0);
        assert_eq!(nice_domain(0.0, 0.0, 5), (-1.0, 1.0));
        assert_eq!(nice_domain(f64::NAN, 1.0, 5), (0.0, 1.0));
        assert_eq!(nice_domain(4.0, 2.0, 5), (2.0, 4.0));
    }

    #[test]
    fn scales_map_and_clamp() {
        let s = Scale::linear((0.0, 10.0), (50.0, 150.0));
        assert_eq!(s.map(0.0), 50.0);
        assert_eq!(s.map(5.0), 100.0);
        assert_eq!(s.map(10.0), 150.0);
        assert!(s.map(f64::NAN).is_nan());
        assert!(s.map(1e300).is_finite());
        // Inverted range (y axes).
        let y = Scale::linear((0.0, 1.0), (200.0, 0.0));
        assert_eq!(y.map(1.0), 0.0);
        assert_eq!(y.map(0.25), 150.0);
        // Degenerate domain maps to the middle.
        assert_eq!(Scale::linear((2.0, 2.0), (0.0, 100.0)).map(2.0), 50.0);
        let l = Scale::log10((1.0, 1000.0), (0.0, 300.0));
        assert!((l.map(10.0) - 100.0).abs() < 1e-9);
        assert!(l.map(0.0).is_nan() && l.map(-1.0).is_nan());
        assert_eq!(log_ticks(1.0, 1000.0), vec![1.0, 10.0, 100.0, 1000.0]);
        assert_eq!(log_ticks(1.0, 10.0), vec![1.0, 2.0, 5.0, 10.0]);
        assert!(log_ticks(0.0, 10.0).is_empty());
        assert!(log_ticks(1e-10, 1e10).len() <= 8);
    }

    #[test]
    fn number_formatting() {
        assert_eq!(fmt_sig(0.0, 3), "0");
        assert_eq!(fmt_sig(1563.2, 3), "1563");
        assert_eq!(fmt_sig(0.01234, 3), "0.0123");
        assert_eq!(fmt_sig(2.5e-5, 3), "2.5e-5");
        assert_eq!(fmt_sig(1.5e7, 3), "1.5e7");
        assert_eq!(fmt_sig(f64::INFINITY, 3), "inf");
        assert_eq!(fmt_tick(-0.0, 0.5), "0");
        assert_eq!(fmt_tick(2.0, 0.5), "2.0");
        assert_eq!(fmt_tick(40.0, 20.0), "40");
        assert_eq!(fmt_tick(2e6, 1e6), "2e6");
    }

    #[test]
    fn escaping_and_slugs() {
        assert_eq!(
            escape("a<b & \"c\" 'd'>"),
            "a&lt;b &amp; &quot;c&quot; &#39;d&#39;&gt;"
        );
        assert_eq!(slug("Log BLF (v2)"), "log-blf-v2");
        assert_eq!(slug("***"), "x");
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
    fn ecdf_and_histogram() {
        let (x, y) = ecdf(&[3.0, 1.0, f64::NAN, 2.0], 4);
        assert_eq!(x, vec![1.0, 1.0, 2.0, 3.0]);
        assert_eq!(y, vec![0.0, 0.25, 0.5, 0.75]);
        let (x, y) = ecdf(&[], 10);
        assert!(x.is_empty() && y.is_empty());
        let (e, c) = histogram(&[0.0, 0.5, 1.0, 1.0, 2.0], 2, None);
        assert_eq!(e, vec![0.0, 1.0, 2.0]);
        assert_eq!(c, vec![2.0, 3.0]);
        let (e, c) = histogram(&[5.0, 5.0], 4, None);
        assert_eq!(e.len(), 5);
        assert_eq!(c.iter().sum::<f64>(), 2.0);
        let (e, c) = histogram(&[f64::NAN], 4, None);
        assert!(e.is_empty() && c.is_empty());
        let (_, c) = histogram(&[-1.0, 0.25, 3.0], 2, Some((0.0, 1.0)));
        assert_eq!(c, vec![1.0, 0.0]);
    }

    #[test]
    fn decimation_keeps_ends_and_spikes() {
        let x: Vec<f64> = (0..10_000).map(|i| i as f64).collect();
        let mut y: Vec<f64> = x.iter().map(|v| (v / 100.0).sin()).collect();
        y[4321] = 50.0;
        let (dx, dy) = decimate(&x, &y, 400);
        assert!(dx.len() <= 402, "{}", dx.len());
        assert_eq!(dx[0], 0.0);
        assert_eq!(*dx.last().unwrap(), 9999.0);
        assert!(dy.contains(&50.0));
        assert!(dx.windows(2).all(|w| w[0] <= w[1]));
        let (sx, _) = decimate(&x[..10], &y[..10], 400);
        assert_eq!(sx.len(), 10);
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
        let b = BarChart::new("b", "Bars", "count");
        assert!(b.render().contains("data-empty"));
    }

    #[test]
    fn plots_have_titles_labels_and_legends() {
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
                x: vec![1.0],
                y: vec![1.0],
                color: "#f00".into(),
                radius: 2.0,
                label: None,
                tips: vec!["s1".into()],
            });
        let svg = p.render();
        assert!(svg.contains("<title>Demo plot</title>"));
        assert!(svg.contains(">t [s]<") && svg.contains(">rho_e [m]<"));
        assert!(svg.contains(">nominal<") && svg.contains(">5-95 %<"));
        assert!(svg.contains("clip-path=\"url(#clip-demo)\""));
        assert!(!svg.contains("NaN"));
        // The NaN breaks the path into two moves.
        assert!(svg.matches("d=\"M").count() >= 2);
        let mut b = BarChart::new("bars", "Status", "runs");
        b.categories = vec!["a".into(), "b".into()];
        b.stacked = true;
        b.series = vec![
            BarSeries {
                label: "ok".into(),
                color: "#0a0".into(),
                values: vec![3.0, 1.0],
                intervals: None,
                bar_colors: None,
            },
            BarSeries {
                label: "bad".into(),
                color: "#a00".into(),
                values: vec![1.0, f64::NAN],
                intervals: None,
                bar_colors: None,
            },
        ];
        let svg = b.render();
        assert!(svg.contains(">ok<") && svg.contains(">bad<") && svg.contains(">runs<"));
        // Background, two legend patches, three bars, the frame.
        assert_eq!(svg.matches("<rect").count(), 1 + 2 + 3 + 1);
    }

    #[test]
    fn equal_aspect_and_log_axes() {
        let p = Plot {
            equal_aspect: true,
            ..Plot::new("eq", "XY", "x [m]", "y [m]")
        }
        .layer(Layer::line(vec![0.0, 100.0], vec![0.0, 1.0], "#000", None));
        assert!(p.render().contains("<path"));
        let p = Plot {
            x_log: true,
            ..Plot::new("lg", "Log", "peak [N]", "fraction")
        }
        .layer(Layer::line(
            vec![1.0, 10.0, 1e4],
            vec![0.0, 0.5, 1.0],
            "#000",
            None,
        ));
        let svg = p.render();
        assert!(svg.contains(">1e4<") || svg.contains(">10000<"));
    }

    #[test]
    fn projection_is_centred() {
        let pr = Projection::fit([0.0, 0.0, 0.0], [2.0, 4.0, 6.0], 0.8, 0.5, true);
        let (x, y) = pr.project([1.0, 2.0, 3.0]);
        assert!(x.abs() < 1e-12 && y.abs() < 1e-12);
        let (_, up) = pr.project([1.0, 2.0, 6.0]);
        assert!(up > 0.0);
    }
}
