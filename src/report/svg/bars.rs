//! Horizontal bar charts over categories (one row per category), series grouped or stacked,
//! with interval whiskers and value labels, drawn with plotters: a 2D cartesian chart whose x axis
//! is the value (plotters' mesh gives its ticks, grid and label) and whose y axis holds one unit
//! per category row; every bar is a plotters rectangle carrying its value as a hover title, and
//! every category label carries the full name (labels are cut at 30 characters).

use super::canvas::{k, text_width, Canvas, Shared};
use super::numbers::{finite_extent, fmt_sig, fmt_tick, nice_domain, truncate};
use super::plot::{label, tick_hint};
use super::style::{
    draw_frame, draw_legend, fill, font, render_svg, stroked, titled, Drawn, LegendItem,
    LegendKind, Root, Stroke,
};
use plotters::coord::ranged1d::Ranged;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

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

/// About how many intervals the value axis is divided into.
const X_TICKS: usize = 5;
/// Most characters of a category label.
const LABEL_CHARS: usize = 30;
/// Category label font size [px].
const LABEL_PX: f64 = 11.0;

/// One bar: value range [a, b], its row's top (in rows from the top), thickness (in rows),
/// colour, hover title and the series' interval.
struct Bar {
    a: f64,
    b: f64,
    v: f64,
    top: f64,
    thick: f64,
    color: String,
    tip: String,
    interval: Option<(f64, f64)>,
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

    fn legend_items(&self) -> Vec<LegendItem> {
        if !self.legend || (self.series.len() <= 1 && !self.stacked) {
            return Vec::new();
        }
        self.series
            .iter()
            .map(|s| LegendItem {
                label: s.label.clone(),
                color: s.color.clone(),
                kind: LegendKind::Patch,
            })
            .collect()
    }

    /// The value domain: the fixed one, else the data (stacked sums, intervals) and 0, widened
    /// to nice steps.
    fn value_domain(&self) -> (f64, f64) {
        if let Some(d) = self.domain.filter(|d| d.1 > d.0) {
            return d;
        }
        let mut vals: Vec<f64> = vec![0.0];
        if self.stacked {
            for c in 0..self.categories.len() {
                let (mut pos, mut neg) = (0.0, 0.0);
                for v in self.series.iter().filter_map(|s| s.values.get(c)) {
                    if v.is_finite() {
                        if *v >= 0.0 {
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
        let (a, b) = finite_extent(vals).unwrap_or((0.0, 1.0));
        nice_domain(a, b, 5)
    }

    /// The bars, row by row (stacked: end to end from 0; grouped: one thin bar per series).
    fn bars(&self) -> Vec<Bar> {
        let groups = if self.stacked {
            1
        } else {
            self.series.len().max(1)
        };
        let band = 0.78;
        let thick = band / groups as f64;
        let mut out = Vec::new();
        for (c, cat) in self.categories.iter().enumerate() {
            let row_top = c as f64 + (1.0 - band) / 2.0;
            let (mut pos, mut neg) = (0.0, 0.0);
            for (k, ser) in self.series.iter().enumerate() {
                let v = ser.values.get(c).copied().unwrap_or(f64::NAN);
                if !v.is_finite() {
                    continue;
                }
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
                    (v.min(0.0), v.max(0.0), row_top + k as f64 * thick)
                };
                out.push(Bar {
                    a,
                    b,
                    v,
                    top,
                    thick,
                    color: ser
                        .bar_colors
                        .as_ref()
                        .and_then(|b| b.get(c))
                        .unwrap_or(&ser.color)
                        .clone(),
                    tip: format!("{} / {}: {}", cat, ser.label, fmt_sig(v, 4)),
                    interval: ser
                        .intervals
                        .as_ref()
                        .and_then(|iv| iv.get(c))
                        .copied()
                        .filter(|(lo, hi)| lo.is_finite() && hi.is_finite() && !self.stacked),
                });
            }
        }
        out
    }

    /// The SVG.
    pub fn render(&self) -> String {
        let w = self.width.round() as u32;
        let empty = !self.has_data();
        let label_chars = self
            .categories
            .iter()
            .map(|c| c.chars().count())
            .max()
            .unwrap_or(4)
            .min(LABEL_CHARS);
        let left = 16 + text_width(&"m".repeat(label_chars), LABEL_PX).ceil() as i32;
        let items = self.legend_items();
        // The legend's height decides the plot's: lay it out once on a scratch canvas.
        let leg_h = {
            let (c, b) = Canvas::new((w, 100));
            draw_legend(&b.into_drawing_area(), &c, &items, 12, 26, w as i32 - 24).unwrap_or(0)
        };
        let top = 30 + if leg_h > 0 { leg_h + 4 } else { 0 };
        let plot_h = (self.row_height * self.categories.len() as f64).round() as i32;
        let h = if empty {
            200
        } else {
            (top + plot_h + 42) as u32
        };
        render_svg(&self.name, &self.title, (w, h), empty, |root, canvas| {
            self.draw(root, canvas, (w, h), left, top, empty)
        })
    }

    fn draw(
        &self,
        root: &Root,
        canvas: &Shared,
        (w, h): (u32, u32),
        left: i32,
        top: i32,
        empty: bool,
    ) -> Drawn {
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
        draw_legend(root, canvas, &self.legend_items(), 12, 26, w as i32 - 24)?;
        let right = if self.show_values { 52 } else { 16 };
        let n = self.categories.len() as f64;
        let dom = self.value_domain();
        let x = RangedCoordf64::from(dom.0..dom.1);
        let nx = tick_hint(dom, X_TICKS, false);
        let step = match x.key_points(nx).as_slice() {
            [a, b, ..] => b - a,
            _ => 1.0,
        };
        let px = |v: i32| k(f64::from(v));
        let (x0, x1, y0, y1) = (px(left), px(w as i32 - right), px(top), px(h as i32 - 42));
        // Rows from the top: the y axis runs from n (bottom) to 0 (top).
        let mut chart = ChartBuilder::on(root)
            .margin_top(y0 as u32)
            .margin_right(px(right) as u32)
            .margin_left(x0 as u32)
            .margin_bottom(px(4) as u32)
            .x_label_area_size(px(38) as u32)
            .build_cartesian_2d(x, n..0.0)?;
        chart
            .configure_mesh()
            .x_labels(nx)
            .x_label_formatter(&|v| fmt_tick(*v, step))
            .disable_y_mesh()
            .disable_y_axis()
            .label_style(font(10.5, "#444"))
            .axis_desc_style(font(11.5, "#222"))
            .x_desc(self.value_label.as_str())
            .bold_line_style(Stroke::solid("#e6e6e6", 1.0).style())
            .light_line_style(TRANSPARENT)
            .axis_style(TRANSPARENT)
            .set_all_tick_mark_size(px(3))
            .draw()?;
        let zero = 0.0_f64.clamp(dom.0, dom.1);
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(zero, 0.0), (zero, n)],
            Stroke::solid("#999", 1.0).style(),
        )))?;
        // Category labels, cut, with the full name as hover title.
        let rows: Vec<(String, (i32, i32))> = self
            .categories
            .iter()
            .enumerate()
            .map(|(c, cat)| {
                let p = chart.backend_coord(&(dom.0, c as f64 + 0.5));
                (cat.clone(), (x0 - px(6), p.1))
            })
            .collect();
        titled(canvas, rows.iter().map(|r| r.0.clone()).collect(), || {
            for (cat, at) in &rows {
                label(
                    root,
                    &truncate(cat, LABEL_CHARS),
                    *at,
                    HPos::Right,
                    LABEL_PX,
                    "#222",
                )?;
            }
            Ok(())
        })?;
        let bars = self.bars();
        let clamp = |v: f64| v.clamp(dom.0, dom.1);
        titled(canvas, bars.iter().map(|b| b.tip.clone()).collect(), || {
            chart
                .draw_series(bars.iter().map(|b| {
                    Rectangle::new(
                        [(clamp(b.a), b.top), (clamp(b.b), b.top + b.thick * 0.96)],
                        fill(&b.color, 0.85),
                    )
                }))
                .map(|_| ())
        })?;
        let whisker = Stroke::solid("#111", 1.3);
        for b in &bars {
            let cy = b.top + b.thick / 2.0;
            if let Some((lo, hi)) = b.interval {
                let cap = 4.0 / self.row_height;
                let (lo, hi) = (clamp(lo), clamp(hi));
                stroked(canvas, &whisker, || {
                    chart
                        .draw_series(
                            [
                                vec![(lo, cy), (hi, cy)],
                                vec![(lo, cy - cap), (lo, cy + cap)],
                                vec![(hi, cy - cap), (hi, cy + cap)],
                            ]
                            .into_iter()
                            .map(|p| PathElement::new(p, whisker.style())),
                        )
                        .map(|_| ())
                })?;
            }
            if self.show_values && !self.stacked {
                self.value_label_of(root, &chart, b, (x0, x1 + px(right)), cy)?;
            }
        }
        root.draw(&Rectangle::new(
            [(x0, y0), (x1, y1)],
            Stroke::solid("#888", 1.0).style(),
        ))
    }

    /// A bar's value at its end: outside when there is room, else inside it in white.
    fn value_label_of(
        &self,
        root: &Root,
        chart: &ChartContext<super::canvas::TaggedSvg, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        b: &Bar,
        (x0, x_max): (i32, i32),
        cy: f64,
    ) -> Drawn {
        let px = |v: f64| chart.backend_coord(&(v, cy));
        let (pa, pb) = (px(b.a).0, px(b.b).0);
        let y = px(b.a).1;
        let end = b.interval.map(|(_, hi)| px(hi).0.max(pb)).unwrap_or(pb);
        let text = fmt_sig(b.v, 3);
        let need = k(text_width(&text, 10.0) + 6.0);
        let gap = k(3.0);
        let (x, anchor, color) = if b.v < 0.0 {
            if pa - x0 >= need {
                (pa - gap, HPos::Right, "#333")
            } else {
                (pa + gap, HPos::Left, "#fff")
            }
        } else if x_max - end >= need {
            (end + gap, HPos::Left, "#333")
        } else {
            (pb - gap, HPos::Right, "#fff")
        };
        label(root, &text, (x, y), anchor, 10.0, color)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stacked_bars_have_titles_legend_and_labels() {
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
        assert!(svg.contains("ok") && svg.contains("bad") && svg.contains("runs"));
        // Three bars, each with its value as a hover title; the category labels carry theirs.
        assert_eq!(svg.matches("</rect>").count(), 3, "{svg}");
        assert!(
            svg.contains("<title>a / ok: 3</title>") && svg.contains("<title>b / ok: 1</title>")
        );
        assert!(svg.contains("<title>a</title>") && svg.contains("<title>b</title>"));
        assert!(
            b.bars().iter().any(|x| x.a == 3.0 && x.b == 4.0),
            "stacked end to end"
        );
        assert!(BarChart::new("e", "Empty", "count")
            .render()
            .contains("data-empty"));
    }

    #[test]
    fn grouped_bars_have_whiskers_and_values() {
        let mut b = BarChart::new("p", "P", "probability [-]");
        b.categories = vec!["a very long controller name that is cut somewhere".into()];
        b.show_values = true;
        b.series = vec![BarSeries {
            label: "P".into(),
            color: "#00f".into(),
            values: vec![0.25],
            intervals: Some(vec![(0.1, 0.4)]),
            bar_colors: None,
        }];
        let svg = b.render();
        assert!(svg.contains(">\n0.25\n<"), "the value at the bar's end");
        assert!(
            svg.contains("…")
                && svg.contains("<title>a very long controller name that is cut somewhere</title>")
        );
        assert!(svg.contains("stroke=\"#111111\""), "whiskers");
        assert_eq!(b.value_domain(), (0.0, 0.4));
    }
}
