//! Colours, strokes, fonts and the legend shared by the plots.

use super::canvas::{font_px, k, text_width, Shared, TaggedSvg, FONT_FAMILY, K};
use super::numbers::truncate;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// The root drawing area of a plot.
pub type Root = DrawingArea<TaggedSvg, Shift>;
/// The result of drawing.
pub type Drawn<T = ()> = Result<T, DrawingAreaErrorKind<std::io::Error>>;

/// Colour-blind-safe palette (Okabe-Ito, yellow left out: it is unreadable on white).
pub const PALETTE: [&str; 7] = [
    "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#4D4D4D",
];

/// The palette colour of series `i`.
pub fn color(i: usize) -> &'static str {
    PALETTE[i % PALETTE.len()]
}

/// A CSS hex colour (`#rgb` or `#rrggbb`) as a plotters colour (black when it is not one).
pub fn rgb(s: &str) -> RGBColor {
    let h = s.trim_start_matches('#');
    let digit = |i: usize, n: usize| u8::from_str_radix(h.get(i..i + n)?, 16).ok();
    let parsed = match h.len() {
        3 => (|| {
            Some(RGBColor(
                digit(0, 1)? * 17,
                digit(1, 1)? * 17,
                digit(2, 1)? * 17,
            ))
        })(),
        6 => (|| Some(RGBColor(digit(0, 2)?, digit(2, 2)?, digit(4, 2)?)))(),
        _ => None,
    };
    parsed.unwrap_or(BLACK)
}

/// A filled style of `c` at opacity `alpha`.
pub fn fill(c: &str, alpha: f64) -> ShapeStyle {
    ShapeStyle {
        color: rgb(c).mix(alpha),
        filled: true,
        stroke_width: 1,
    }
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

    /// The plotters style (whole backend pixels; the exact width and the dash are set on the
    /// canvas by [`stroked`]).
    pub fn style(&self) -> ShapeStyle {
        ShapeStyle {
            color: rgb(&self.color).to_rgba(),
            filled: false,
            stroke_width: k(self.width).max(1) as u32,
        }
    }

    /// The dash pattern in backend pixels.
    fn backend_dash(&self) -> Option<String> {
        self.dash.as_ref().map(|d| {
            d.split_whitespace()
                .map(|v| {
                    v.parse::<f64>()
                        .map(|x| super::numbers::f1(x * K))
                        .unwrap_or_default()
                })
                .collect::<Vec<_>>()
                .join(" ")
        })
    }
}

/// Runs `draw` with the canvas drawing lines as `stroke` (exact width, dash pattern).
pub fn stroked<T>(canvas: &Shared, stroke: &Stroke, draw: impl FnOnce() -> Drawn<T>) -> Drawn<T> {
    canvas.borrow_mut().stroke = Some((stroke.width * K, stroke.backend_dash()));
    let r = draw();
    canvas.borrow_mut().stroke = None;
    r
}

/// Runs `draw` with the canvas giving `titles` as hover texts to the circles, rectangles and
/// texts it draws, in order; titles left over are dropped.
pub fn titled<T>(
    canvas: &Shared,
    titles: Vec<String>,
    draw: impl FnOnce() -> Drawn<T>,
) -> Drawn<T> {
    canvas.borrow_mut().titles = titles.into();
    let r = draw();
    canvas.borrow_mut().titles.clear();
    r
}

/// A text style of `px` pixels in the page's fonts.
pub fn font(px: f64, c: &str) -> TextStyle<'static> {
    (FontFamily::Name(FONT_FAMILY), font_px(px))
        .into_font()
        .color(&rgb(c))
}

/// A text style anchored at (`h`, `v`).
pub fn anchored(px: f64, c: &str, h: HPos, v: VPos) -> TextStyle<'static> {
    font(px, c).pos(Pos::new(h, v))
}

/// The title line at the top of a plot.
pub fn draw_title(root: &Root, title: &str, w: u32) -> Drawn {
    let style = (
        FontFamily::Name(FONT_FAMILY),
        font_px(13.0),
        FontStyle::Bold,
    )
        .into_font()
        .color(&rgb("#111"))
        .pos(Pos::new(HPos::Center, VPos::Center));
    root.draw(&Text::new(
        truncate(title, (w as f64 / 7.0) as usize),
        (k(f64::from(w) / 2.0), k(13.0)),
        style,
    ))
}

/// One picture: a canvas of `w` x `h`, `draw` on its root, then the finished `<svg>` with the
/// page's hooks (`name`, `title`, whether it is the "no data" panel). Drawing on a string does not
/// fail; a failure would leave a partial picture, not an error.
pub fn render_svg(
    name: &str,
    title: &str,
    (w, h): (u32, u32),
    empty: bool,
    draw: impl FnOnce(&Root, &Shared) -> Drawn,
) -> String {
    let (canvas, backend) = super::canvas::Canvas::new((w, h));
    let root = backend.into_drawing_area();
    let _ = draw(&root, &canvas);
    drop(root);
    let svg = canvas.borrow_mut().finish(name, title, empty);
    svg
}

/// What every picture starts with: a white ground and its title; without data, the "no data"
/// panel with `empty_message` (or "nothing to plot"), and `Some` of that drawing: the picture is
/// then complete.
pub fn draw_frame(
    root: &Root,
    canvas: &Shared,
    title: &str,
    empty_message: &str,
    (w, h): (u32, u32),
    empty: bool,
) -> Option<Drawn> {
    if let Err(e) = root.fill(&WHITE).and_then(|_| draw_title(root, title, w)) {
        return Some(Err(e));
    }
    empty.then(|| {
        let msg = if empty_message.is_empty() {
            "nothing to plot"
        } else {
            empty_message
        };
        draw_empty(root, canvas, msg, w, h)
    })
}

/// The "no data" panel: a dashed frame under the title and a message.
pub fn draw_empty(root: &Root, canvas: &Shared, message: &str, w: u32, h: u32) -> Drawn {
    let (w, h) = (f64::from(w), f64::from(h));
    let (x0, y0, x1, y1) = (k(10.0), k(28.0), k(w - 10.0), k(h - 10.0));
    root.draw(&Rectangle::new([(x0, y0), (x1, y1)], fill("#fafafa", 1.0)))?;
    let border = Stroke::dashed("#ccc", 1.0);
    stroked(canvas, &border, || {
        root.draw(&PathElement::new(
            vec![(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)],
            border.style(),
        ))
    })?;
    let mid = |c: &str, px: f64| anchored(px, c, HPos::Center, VPos::Center);
    root.draw(&Text::new(
        "no data",
        (k(w / 2.0), k(h / 2.0)),
        mid("#777", 13.0),
    ))?;
    root.draw(&Text::new(
        truncate(message, (w / 6.0) as usize),
        (k(w / 2.0), k(h / 2.0 + 18.0)),
        mid("#888", 11.0),
    ))
}

/// What a legend entry shows.
#[derive(Debug, Clone, PartialEq)]
pub enum LegendKind {
    /// A line with the layer's stroke.
    Line(Stroke),
    /// A filled patch (bands, histograms, bars).
    Patch,
    /// A dot (scatter points).
    Dot,
}

/// A legend entry.
#[derive(Debug, Clone, PartialEq)]
pub struct LegendItem {
    pub label: String,
    pub color: String,
    pub kind: LegendKind,
}

/// Legend font size [px].
const LEGEND_PX: f64 = 11.0;
/// Height of a legend row [px].
const LEGEND_ROW: i32 = 15;

/// Draws the legend in rows of at most `width` pixels from (`x0`, `y0`) and returns its height
/// (all in pixels of the picture).
///
/// plotters' own legend (`configure_series_labels`) is one column in a box inside the plotting
/// area; on these small panels with up to five entries it covers the curves, so the entries are
/// laid out here, in rows above the plotting area, and drawn with plotters elements.
pub fn draw_legend(
    root: &Root,
    canvas: &Shared,
    items: &[LegendItem],
    x0: i32,
    y0: i32,
    width: i32,
) -> Drawn<i32> {
    if items.is_empty() {
        return Ok(0);
    }
    let (mut x, mut y) = (x0, y0);
    for it in items {
        let label = truncate(&it.label, 40);
        let w = 22 + text_width(&label, LEGEND_PX).ceil() as i32 + 12;
        if x > x0 && x + w > x0 + width {
            x = x0;
            y += LEGEND_ROW;
        }
        let cy = y + 5;
        let p = |dx: i32, dy: i32| (k(f64::from(x + dx)), k(f64::from(cy + dy)));
        match &it.kind {
            LegendKind::Line(st) => {
                let st = Stroke {
                    width: 2.0,
                    ..st.clone()
                };
                stroked(canvas, &st, || {
                    root.draw(&PathElement::new(vec![p(0, 0), p(18, 0)], st.style()))
                })?;
            }
            LegendKind::Patch => {
                root.draw(&Rectangle::new([p(0, -4), p(18, 5)], fill(&it.color, 0.45)))?;
                root.draw(&Rectangle::new(
                    [p(0, -4), p(18, 5)],
                    Stroke::solid(&it.color, 1.0).style(),
                ))?;
            }
            LegendKind::Dot => {
                root.draw(&Circle::new(p(9, 0), k(3.5) as u32, fill(&it.color, 1.0)))?;
            }
        }
        root.draw(&Text::new(
            label,
            p(22, 0),
            anchored(LEGEND_PX, "#222", HPos::Left, VPos::Center),
        ))?;
        x += w;
    }
    Ok(y - y0 + LEGEND_ROW)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_colours() {
        assert_eq!(rgb("#0072B2"), RGBColor(0, 0x72, 0xb2));
        assert_eq!(rgb("#abc"), RGBColor(0xaa, 0xbb, 0xcc));
        assert_eq!(rgb("nope"), BLACK);
        assert_eq!(color(7), color(0));
    }
}
