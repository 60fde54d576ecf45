//! Page assembly: one self-contained HTML document (inline CSS, inline SVG, a few lines of inline
//! script that check the page after layout; nothing is fetched). Sections carry fixed ids:
//! [`SECTION_IDS`].

use super::svg::escape;
use std::fmt::Write;

/// The section ids, in page order.
pub const SECTION_IDS: [&str; 9] = [
    "overview",
    "controllers",
    "failures",
    "funnels",
    "trajectories",
    "at-sea",
    "worst-cases",
    "sensitivity",
    "sobol",
];

/// One section of the page.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    pub id: String,
    pub heading: String,
    /// HTML.
    pub body: String,
}

/// The page.
#[derive(Debug, Clone, PartialEq)]
pub struct Page {
    pub title: String,
    /// HTML under the title.
    pub subtitle: String,
    pub sections: Vec<Section>,
    pub footer: String,
}

const CSS: &str = r#"
:root { --fg: #1b1f24; --muted: #5b6470; --line: #d8dde3; --bg: #ffffff; --panel: #f6f8fa; --ok: #1a7f37; --bad: #cf222e; --warn: #9a6700; }
* { box-sizing: border-box; }
html { -webkit-text-size-adjust: 100%; }
body { margin: 0; color: var(--fg); background: var(--bg); font: 15px/1.5 system-ui, -apple-system, "Segoe UI", "DejaVu Sans", sans-serif; }
header.top { background: #0d2137; color: #fff; padding: 18px 24px 10px; }
header.top h1 { margin: 0 0 4px; font-size: 24px; }
header.top p { margin: 0 0 8px; color: #c9d6e3; }
header.top code { color: #fff; background: rgba(255, 255, 255, 0.14); }
nav.toc { display: flex; flex-wrap: wrap; gap: 4px 16px; font-size: 14px; }
nav.toc a { color: #9fd0ff; text-decoration: none; }
nav.toc a:hover { text-decoration: underline; }
main { max-width: 1280px; margin: 0 auto; padding: 8px 20px 40px; }
section { border-bottom: 1px solid var(--line); padding: 8px 0 20px; }
h2 { font-size: 21px; margin: 18px 0 8px; }
h3 { font-size: 17px; margin: 16px 0 6px; }
h4 { font-size: 15px; margin: 10px 0 4px; }
p { margin: 6px 0; max-width: 100ch; }
.muted, figcaption { color: var(--muted); font-size: 13px; }
code { font: 13px/1.4 ui-monospace, "DejaVu Sans Mono", monospace; background: var(--panel); padding: 1px 4px; border-radius: 3px; overflow-wrap: anywhere; }
pre { background: var(--panel); padding: 8px; overflow-x: auto; font-size: 13px; }
.grid { display: grid; grid-template-columns: repeat(auto-fill, minmax(360px, 1fr)); gap: 14px; align-items: start; }
.grid.two { grid-template-columns: repeat(auto-fill, minmax(520px, 1fr)); }
.grid.three { grid-template-columns: repeat(3, minmax(0, 1fr)); }
@media (max-width: 1000px) { .grid.three { grid-template-columns: repeat(auto-fill, minmax(320px, 1fr)); } .grid.two { grid-template-columns: 1fr; } }
figure { margin: 0; background: #fff; border: 1px solid var(--line); border-radius: 6px; padding: 6px; min-width: 0; }
figure svg { display: block; width: 100%; height: auto; }
figcaption { padding: 4px 4px 0; }
.table-wrap { overflow-x: auto; max-width: 100%; }
table { border-collapse: collapse; font-size: 13.5px; margin: 6px 0 10px; }
th, td { border: 1px solid var(--line); padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: var(--panel); font-weight: 600; }
td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
table.kv th { width: 15em; }
.badge { display: inline-block; padding: 0 8px; border-radius: 10px; font-size: 12.5px; font-weight: 700; color: #fff; }
.badge.pass { background: var(--ok); }
.badge.fail { background: var(--bad); }
.badge.none { background: #8c959f; }
.verdict { font-size: 17px; font-weight: 600; margin: 10px 0; padding: 8px 12px; border-radius: 6px; }
.verdict.pass { background: #dafbe1; color: #116329; }
.verdict.fail { background: #ffebe9; color: #a40e26; }
.verdict.none { background: var(--panel); color: var(--muted); }
.note { background: #fff8c5; border: 1px solid #eed888; border-radius: 6px; padding: 6px 10px; font-size: 13.5px; margin: 8px 0; }
.report-error { background: #ffebe9; border: 1px solid #ff8182; border-radius: 6px; padding: 6px 10px; color: #82071e; }
details.case { border: 1px solid var(--line); border-radius: 6px; margin: 8px 0; padding: 4px 10px; background: #fff; }
details.case > summary { cursor: pointer; font-weight: 600; padding: 4px 0; }
.controller-block { margin-top: 6px; }
.swatch { display: inline-block; width: 11px; height: 11px; border-radius: 2px; margin-right: 5px; vertical-align: -1px; }
.heat td.num { min-width: 4.2em; }
"#;

/// A small check that runs after layout: it records on `<body>` how many plots there are, which
/// visible plots have no size, whether the page is wider than the window, and any script error.
/// Headless tests read these attributes from the dumped DOM; a reader never sees them.
const CHECK_JS: &str = r#"
(function () {
  var errors = [];
  window.addEventListener('error', function (e) { errors.push(String(e.message || e)); });
  function check() {
    var b = document.body, plots = document.querySelectorAll('svg[data-plot]'), unsized = [];
    for (var i = 0; i < plots.length; i++) {
      var s = plots[i];
      if (s.closest('details:not([open])')) continue;
      var r = s.getBoundingClientRect();
      if (!(r.width > 0 && r.height > 0)) unsized.push(s.getAttribute('data-plot'));
    }
    var wide = document.documentElement.scrollWidth > window.innerWidth + 1;
    b.setAttribute('data-plots', String(plots.length));
    b.setAttribute('data-plots-unsized', unsized.join(' '));
    b.setAttribute('data-overflow', wide ? 'yes' : 'no');
    if (errors.length) b.setAttribute('data-js-error', errors.join(' | '));
    b.setAttribute('data-check', errors.length || unsized.length ? 'failed' : 'ok');
  }
  if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', check); else check();
})();
"#;

/// The whole document.
pub fn html(page: &Page) -> String {
    let mut s = String::with_capacity(1 << 20);
    s.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    let _ = writeln!(s, "<title>{}</title>", escape(&page.title));
    let _ = writeln!(
        s,
        "<style>{CSS}</style>\n</head>\n<body data-check=\"pending\">"
    );
    let _ = write!(
        s,
        "<header class=\"top\"><h1>{}</h1><p>{}</p><nav class=\"toc\" aria-label=\"sections\">",
        escape(&page.title),
        page.subtitle
    );
    for sec in &page.sections {
        let _ = write!(
            s,
            "<a href=\"#{}\">{}</a>",
            escape(&sec.id),
            escape(&sec.heading)
        );
    }
    s.push_str("</nav></header>\n<main>\n");
    for sec in &page.sections {
        let _ = write!(s, "<section id=\"{}\" aria-labelledby=\"{}-h\">\n<h2 id=\"{}-h\">{}</h2>\n{}\n</section>\n", escape(&sec.id), escape(&sec.id), escape(&sec.id), escape(&sec.heading), sec.body);
    }
    let _ = write!(s, "</main>\n<footer class=\"muted\" style=\"max-width:1280px;margin:0 auto;padding:0 20px 24px\">{}</footer>\n", page.footer);
    let _ = write!(s, "<script>{CHECK_JS}</script>\n</body>\n</html>\n");
    s
}

/// A figure: an SVG and an optional caption (HTML).
pub fn figure(svg: &str, caption: &str) -> String {
    if caption.is_empty() {
        format!("<figure>{svg}</figure>")
    } else {
        format!("<figure>{svg}<figcaption>{caption}</figcaption></figure>")
    }
}

/// Items in a responsive grid (`class` extra: "", "two" or "three").
pub fn grid(class: &str, items: &[String]) -> String {
    let mut s = format!("<div class=\"grid {}\">", escape(class));
    for i in items {
        s.push_str(i);
    }
    s.push_str("</div>");
    s
}

/// A table cell: text (escaped) or raw HTML, left or right aligned.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    Text(String),
    Num(String),
    Html(String),
    /// A numeric cell with a background colour.
    Shaded(String, String),
}

/// A table with a header row, in a horizontally scrolling wrapper.
pub fn table(class: &str, headers: &[String], rows: &[Vec<Cell>]) -> String {
    let mut s = format!(
        "<div class=\"table-wrap\"><table class=\"{}\"><thead><tr>",
        escape(class)
    );
    for (i, h) in headers.iter().enumerate() {
        let _ = write!(
            s,
            "<th{}>{}</th>",
            if i > 0 && class.contains("numeric") {
                " class=\"num\""
            } else {
                ""
            },
            escape(h)
        );
    }
    s.push_str("</tr></thead><tbody>");
    for r in rows {
        s.push_str("<tr>");
        for c in r {
            match c {
                Cell::Text(t) => {
                    let _ = write!(s, "<td>{}</td>", escape(t));
                }
                Cell::Num(t) => {
                    let _ = write!(s, "<td class=\"num\">{}</td>", escape(t));
                }
                Cell::Html(h) => {
                    let _ = write!(s, "<td>{h}</td>");
                }
                Cell::Shaded(t, bg) => {
                    let _ = write!(
                        s,
                        "<td class=\"num\" style=\"background:{}\">{}</td>",
                        escape(bg),
                        escape(t)
                    );
                }
            }
        }
        s.push_str("</tr>");
    }
    s.push_str("</tbody></table></div>");
    s
}

/// A key/value table (keys escaped, values HTML).
pub fn kv_table(rows: &[(&str, String)]) -> String {
    let mut s = String::from("<div class=\"table-wrap\"><table class=\"kv\"><tbody>");
    for (k, v) in rows {
        let _ = write!(s, "<tr><th>{}</th><td>{v}</td></tr>", escape(k));
    }
    s.push_str("</tbody></table></div>");
    s
}

/// A PASS / FAIL badge.
pub fn badge(pass: Option<bool>) -> String {
    match pass {
        Some(true) => "<span class=\"badge pass\">PASS</span>".into(),
        Some(false) => "<span class=\"badge fail\">FAIL</span>".into(),
        None => "<span class=\"badge none\">n/a</span>".into(),
    }
}

/// A visible error box (the part of the page that could not be built), marked for tests.
pub fn error_box(what: &str, err: &anyhow::Error) -> String {
    format!("<div class=\"report-error\" data-error=\"{}\"><strong>Could not build {}:</strong> {}</div>", escape(what), escape(what), escape(&format!("{err:#}")))
}

/// A paragraph of escaped text.
pub fn p(text: &str) -> String {
    format!("<p>{}</p>", escape(text))
}

/// A colour swatch.
pub fn swatch(color: &str) -> String {
    format!(
        "<span class=\"swatch\" style=\"background:{}\"></span>",
        escape(color)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn page_has_sections_in_order_and_escapes() {
        let page = Page {
            title: "Study <x>".into(),
            subtitle: "sub".into(),
            sections: SECTION_IDS
                .iter()
                .map(|id| Section {
                    id: id.to_string(),
                    heading: format!("H {id}"),
                    body: p("a & b"),
                })
                .collect(),
            footer: String::new(),
        };
        let h = html(&page);
        assert!(h.starts_with("<!DOCTYPE html>"));
        assert!(h.contains("<title>Study &lt;x&gt;</title>"));
        let mut last = 0;
        for id in SECTION_IDS {
            let at = h.find(&format!("<section id=\"{id}\"")).unwrap();
            assert!(at > last);
            last = at;
            assert!(h.contains(&format!("href=\"#{id}\"")));
        }
        assert!(h.contains("<p>a &amp; b</p>"));
        assert!(!h.contains("http://") || !h.contains("<link"));
        assert!(!h.contains("<link") && !h.contains("src=\"http"));
    }

    #[test]
    fn tables_and_badges() {
        let t = table(
            "numeric",
            &["a".into(), "b<".into()],
            &[vec![Cell::Text("x<".into()), Cell::Num("1".into())]],
        );
        assert!(
            t.contains("<th class=\"num\">b&lt;</th>")
                && t.contains("<td>x&lt;</td>")
                && t.contains("<td class=\"num\">1</td>")
        );
        assert!(badge(Some(true)).contains("PASS") && badge(Some(false)).contains("FAIL"));
        let e = error_box("plots", &anyhow::anyhow!("bad <thing>"));
        assert!(e.contains("data-error") && e.contains("bad &lt;thing&gt;"));
    }
}
