//! The drawing backend of the report's plots: plotters' own [`SVGBackend`] serialises every
//! element; this wrapper adds what the page needs and plotters' SVG output cannot carry:
//!
//! - a `<title>` (hover text) on chosen elements: [`Canvas::titles`] queues one title per element
//!   to come (a scatter point, a bar, a category label);
//! - fractional stroke widths and dash patterns (plotters' styles hold whole pixels and no dash
//!   attribute): [`Canvas::stroke`];
//! - clipping of the data to the plotting area (plotters does not clip): [`Canvas::begin_clip`];
//! - the `<svg>` element itself, with the `data-plot` / `data-empty` hooks, `class="plot"`, the
//!   accessible name and the plot's `<title>`: [`Canvas::finish`].
//!
//! Each primitive is drawn by a fresh `SVGBackend` on a scratch string, then cut out of that
//! one-element document and appended here, so the element markup is plotters' (and escaped by
//! it); the only edits are the attributes above. Text is drawn as SVG `<text>` in the page's
//! system fonts (plotters' `ttf` feature is off: nothing is embedded or fetched).

use plotters::backend::SVGBackend;
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
};
use std::cell::RefCell;
use std::collections::VecDeque;
use std::fmt::Write;
use std::rc::Rc;

use super::numbers::{escape, f1};

/// The font family of every text of a plot (the page's own system fonts).
pub const FONT_FAMILY: &str = "system-ui, -apple-system, Segoe UI, DejaVu Sans, sans-serif";

/// Backend pixels per pixel of the picture. plotters places everything on whole backend pixels;
/// drawing at four times the size (the `viewBox` scales it back) keeps curves smooth.
pub const K: f64 = 4.0;

/// `v` pixels of the picture in backend pixels.
pub fn k(v: f64) -> i32 {
    (v * K).round() as i32
}

/// The font size to ask plotters for text `px` pixels high in the picture (plotters writes
/// `font-size` as the requested size / 1.24).
pub fn font_px(px: f64) -> f64 {
    px * K * 1.24
}

/// The SVG being built, shared between the backend and the code that drives plotters.
#[derive(Debug, Default)]
pub struct Canvas {
    body: String,
    /// Hover titles for the next circles, rectangles and texts drawn, in order.
    pub titles: VecDeque<String>,
    /// The stroke of the next lines and paths: (width, SVG dash pattern), in backend pixels.
    pub stroke: Option<(f64, Option<String>)>,
    clips: usize,
    /// The size of the picture [px].
    size: (u32, u32),
}

/// A canvas shared with its backend.
pub type Shared = Rc<RefCell<Canvas>>;

impl Canvas {
    /// A new shared canvas for a picture of `size` pixels, and the plotters backend drawing on
    /// it (at [`K`] times that size).
    pub fn new(size: (u32, u32)) -> (Shared, TaggedSvg) {
        let c = Rc::new(RefCell::new(Canvas {
            size,
            ..Canvas::default()
        }));
        let backend = (k(f64::from(size.0)) as u32, k(f64::from(size.1)) as u32);
        (
            c.clone(),
            TaggedSvg {
                size: backend,
                canvas: c,
            },
        )
    }

    /// Starts clipping what is drawn to the rectangle (until [`Canvas::end_clip`]).
    pub fn begin_clip(&mut self, id: &str, x: i32, y: i32, w: i32, h: i32) {
        let _ = writeln!(
            self.body,
            "<defs><clipPath id=\"{0}\"><rect x=\"{x}\" y=\"{y}\" width=\"{w}\" height=\"{h}\"/></clipPath></defs><g clip-path=\"url(#{0})\">",
            escape(id)
        );
        self.clips += 1;
    }

    /// Ends the innermost clip.
    pub fn end_clip(&mut self) {
        if self.clips > 0 {
            self.body.push_str("</g>\n");
            self.clips -= 1;
        }
    }

    /// Appends one element as plotters serialised it, with the pending title or stroke.
    fn push(&mut self, element: &str) {
        let mut el = element.trim_end().to_string();
        if el.is_empty() {
            return;
        }
        let tag: String = el
            .trim_start_matches('<')
            .chars()
            .take_while(|c| c.is_ascii_alphabetic())
            .collect();
        if let (true, Some((w, dash))) = (tag == "polyline" || tag == "line", &self.stroke) {
            el = set_attr(&el, "stroke-width", &f1(*w));
            if let Some(d) = dash {
                el = set_attr(&el, "stroke-dasharray", d);
            }
            el = set_attr(&el, "stroke-linejoin", "round");
        }
        if tag == "rect" && el.contains("fill=\"none\"") {
            // plotters' SVG outline rectangles carry no stroke width: one pixel of the picture.
            let w = self.stroke.as_ref().map(|s| s.0).unwrap_or(K);
            el = set_attr(&el, "stroke-width", &f1(w));
        }
        if matches!(tag.as_str(), "circle" | "rect" | "text") {
            if let Some(t) = self.titles.pop_front() {
                el = with_title(&el, &tag, &t);
            }
        }
        self.body.push_str(&el);
        self.body.push('\n');
    }

    /// The whole `<svg>`: its attributes (`data-plot` name, `data-empty`, `class="plot"`, the
    /// accessible name), the plot's `<title>` and what was drawn.
    pub fn finish(&mut self, name: &str, title: &str, empty: bool) -> String {
        while self.clips > 0 {
            self.end_clip();
        }
        let (w, h) = self.size;
        let (vw, vh) = (k(f64::from(w)), k(f64::from(h)));
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"plot\" viewBox=\"0 0 {vw} {vh}\" width=\"{w}\" height=\"{h}\" role=\"img\" aria-label=\"{}\" data-plot=\"{}\"{} font-family=\"{}\"><title>{}</title>\n{}</svg>",
            escape(title),
            escape(name),
            if empty { " data-empty=\"true\"" } else { "" },
            escape(FONT_FAMILY),
            escape(title),
            self.body
        )
    }
}

/// `el` (one `tag` element) with a `<title>` as its first child.
fn with_title(el: &str, tag: &str, title: &str) -> String {
    let title = format!("<title>{}</title>", escape(title));
    if let Some(open) = el.strip_suffix("/>") {
        // `<circle .../>`, `<rect .../>`
        format!("{open}>{title}</{tag}>")
    } else {
        // `<text ...>\ncontent\n</text>`
        match el.find('>') {
            Some(at) => format!("{}{title}{}", &el[..=at], &el[at + 1..]),
            None => el.to_string(),
        }
    }
}

/// `el` with attribute `name` set to `value` (replaced when present).
fn set_attr(el: &str, name: &str, value: &str) -> String {
    let key = format!(" {name}=\"");
    match el.find(&key) {
        Some(at) => {
            let start = at + key.len();
            let end = el[start..].find('"').map(|e| start + e).unwrap_or(el.len());
            format!("{}{}{}", &el[..start], escape(value), &el[end..])
        }
        None => el.replacen("/>", &format!("{key}{}\"/>", escape(value)), 1),
    }
}

/// A plotters backend that draws on a [`Canvas`] through plotters' own SVG serialisation.
pub struct TaggedSvg {
    size: (u32, u32),
    canvas: Shared,
}

type Res = Result<(), DrawingErrorKind<std::io::Error>>;

impl TaggedSvg {
    /// Draws one primitive with a scratch `SVGBackend` and appends its element.
    fn draw(&mut self, f: impl FnOnce(&mut SVGBackend) -> Res) -> Res {
        let mut doc = String::new();
        {
            let mut b = SVGBackend::with_string(&mut doc, self.size);
            f(&mut b)?;
            b.present()?;
        }
        // `<svg ...>\n ELEMENT </svg>\n`: keep the element.
        let start = doc.find(">\n").map(|i| i + 2).unwrap_or(0);
        let end = doc.rfind("</svg>").unwrap_or(doc.len()).max(start);
        self.canvas.borrow_mut().push(&doc[start..end]);
        Ok(())
    }
}

impl DrawingBackend for TaggedSvg {
    type ErrorType = std::io::Error;

    fn get_size(&self) -> (u32, u32) {
        self.size
    }

    fn ensure_prepared(&mut self) -> Res {
        Ok(())
    }

    fn present(&mut self) -> Res {
        Ok(())
    }

    fn draw_pixel(&mut self, point: BackendCoord, color: BackendColor) -> Res {
        self.draw(|b| b.draw_pixel(point, color))
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Res {
        self.draw(|b| b.draw_line(from, to, style))
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Res {
        self.draw(|b| b.draw_rect(upper_left, bottom_right, style, fill))
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Res {
        self.draw(|b| b.draw_path(path, style))
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Res {
        self.draw(|b| b.draw_circle(center, radius, style, fill))
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Res {
        self.draw(|b| b.fill_polygon(vert, style))
    }

    fn draw_text<S: BackendTextStyle>(&mut self, text: &str, style: &S, pos: BackendCoord) -> Res {
        self.draw(|b| b.draw_text(text, style, pos))
    }

    /// An estimate that counts characters, not bytes (plotters' font-less estimate counts UTF-8
    /// bytes, which makes "ρ_e" as wide as five letters).
    fn estimate_text_size<S: BackendTextStyle>(
        &self,
        text: &str,
        style: &S,
    ) -> Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        let px = style.size() / 1.24;
        Ok((
            (text.chars().count() as f64 * px * 0.56).ceil() as u32,
            px.ceil() as u32,
        ))
    }
}

/// Text width estimate [px] of `text` at `px` pixels in the picture (the backend's rule).
pub fn text_width(text: &str, px: f64) -> f64 {
    text.chars().count() as f64 * px * 0.56
}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::*;

    #[test]
    fn titles_strokes_and_clips_are_added_to_plotters_elements() {
        let (canvas, backend) = Canvas::new((100, 50));
        let root = backend.into_drawing_area();
        canvas.borrow_mut().titles.push_back("sample <7>".into());
        root.draw(&Circle::new((10, 10), 3, RED.filled())).unwrap();
        // Without a pending title: no title.
        root.draw(&Circle::new((20, 10), 3, RED.filled())).unwrap();
        canvas.borrow_mut().begin_clip("c1", 0, 0, 50, 50);
        canvas.borrow_mut().stroke = Some((1.5, Some("5 3".into())));
        root.draw(&PathElement::new(vec![(0, 0), (10, 10), (20, 5)], BLACK))
            .unwrap();
        canvas.borrow_mut().stroke = None;
        canvas.borrow_mut().end_clip();
        canvas.borrow_mut().titles.push_back("full name".into());
        root.draw(&Text::new("a&b", (5, 40), ("sans-serif", 12)))
            .unwrap();
        drop(root);
        let svg = canvas.borrow_mut().finish("p<1>", "A & B", false);
        assert!(svg.contains("viewBox=\"0 0 400 200\" width=\"100\" height=\"50\""));
        assert!(svg.starts_with("<svg ") && svg.ends_with("</svg>"));
        assert!(
            svg.contains("data-plot=\"p&lt;1&gt;\"") && svg.contains("<title>A &amp; B</title>")
        );
        assert_eq!(svg.matches("<circle").count(), 2);
        assert!(svg.contains("><title>sample &lt;7&gt;</title></circle>"));
        assert_eq!(svg.matches("</circle>").count(), 1);
        assert!(svg.contains("stroke-dasharray=\"5 3\"") && svg.contains("stroke-width=\"1.5\""));
        assert!(svg.contains("<g clip-path=\"url(#c1)\">"));
        assert!(svg.contains("<title>full name</title>") && svg.contains("a&amp;b"));
        assert!(!svg.contains("data-empty"));
        // Well nested: as many group closes as opens.
        assert_eq!(svg.matches("<g ").count(), svg.matches("</g>").count());
    }

    #[test]
    fn set_attr_replaces_or_adds() {
        assert_eq!(
            set_attr("<line stroke-width=\"2\" x=\"1\"/>", "stroke-width", "1.5"),
            "<line stroke-width=\"1.5\" x=\"1\"/>"
        );
        assert_eq!(
            set_attr("<line x=\"1\"/>", "fill", "none"),
            "<line x=\"1\" fill=\"none\"/>"
        );
    }
}
