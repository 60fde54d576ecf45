//! What a subset simulation and a falsification search show, drawn with the report's plot code
//! (`crate::report::svg`): for subset simulation the estimate against plain Monte Carlo at equal
//! cost and the levels and thresholds; for the search the best score per generation of both
//! methods and the counterexample replayed (its three errors inside their funnels and its
//! inputs). [`rare_body`] and [`falsify_body`] are the sections of `report.html`
//! (`crate::report::sections::search`, from rare.json / falsify.json); [`rare_page`] and
//! [`falsify_page`] wrap the same bodies as the `rare.html` / `falsify.html` the commands write
//! ([`write_rare_page`], [`write_falsify_page`], from the JSON files alone).

use crate::output::search::{read_falsify, read_rare, FalsifyReport, PointReport, RareReport};
use crate::report::svg::{color, escape, fmt_sig, Layer, Plot, Stroke};
use crate::sim::TraceRow;

const STYLE: &str = "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;color:#222}\
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}\
th{background:#f4f4f4}code{background:#f4f4f4;padding:1px 4px}.plots{display:flex;flex-wrap:wrap;gap:12px}";

fn page(title: &str, body: &str) -> String {
    format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>{}</title><style>{STYLE}</style></head><body><h1>{}</h1>{body}</body></html>\n",
        escape(title),
        escape(title)
    )
}

fn g(v: f64) -> String {
    if v.is_finite() {
        fmt_sig(v, 4)
    } else {
        "-".into()
    }
}

/// The backend's recovery events (empty: nothing).
fn events(ev: &[String]) -> String {
    if ev.is_empty() {
        return String::new();
    }
    let mut s = String::from("<p><b>Backend</b>: not every batch ran where asked:</p><ul>");
    for e in ev {
        s.push_str(&format!("<li>{}</li>", escape(e)));
    }
    s.push_str("</ul>");
    s
}

fn points_table(points: &[PointReport]) -> String {
    let mut s = String::from(
        "<table><tr><th>#</th><th>status</th><th>score</th><th>stopped at [s]</th><th>values</th><th>replay</th></tr>",
    );
    for (i, p) in points.iter().enumerate() {
        let values: Vec<String> = p
            .values
            .iter()
            .map(|(k, v)| format!("{k} = {}", fmt_sig(*v, 7)))
            .collect();
        s.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td style=\"text-align:left\">{}</td><td style=\"text-align:left\"><code>{}</code></td></tr>",
            i + 1,
            escape(&p.status),
            g(p.score),
            p.event_time_s.map(g).unwrap_or_else(|| "-".into()),
            escape(&values.join(", ")),
            escape(p.replay.as_deref().unwrap_or("-"))
        ));
    }
    s.push_str("</table>");
    s
}

/// The page of a subset simulation.
pub fn rare_page(r: &RareReport) -> String {
    page(&format!("Subset simulation: {}", r.study), &rare_body(r))
}

/// What a subset simulation shows (HTML): the estimate against plain Monte Carlo at equal cost
/// (`table.rare-estimate`), the warnings, the levels and thresholds (plots and
/// `table.rare-levels`) and the failing points.
pub fn rare_body(r: &RareReport) -> String {
    let mut b = format!(
        "<p>Study <code>{}</code>, controller <code>{}</code>, event <code>{}</code>, p0 = {}, {} points per level, seed {}; {} on {}.</p>",
        escape(&r.source),
        escape(&r.controller),
        r.event.name(),
        r.p0,
        r.per_level,
        r.seed,
        escape(&r.backend),
        escape(&r.device)
    );
    b.push_str(&format!(
        "<table class=\"rare-estimate\"><tr><th></th><th>runs</th><th>estimate of P</th><th>cov (lineages)</th><th>expected failures</th></tr>\
         <tr><td>subset simulation</td><td>{}</td><td>{}</td><td>{} (Au-Beck {}, up to {}{})</td><td>-</td></tr>\
         <tr><td>plain Monte Carlo, same runs</td><td>{}</td><td>-</td><td>{}</td><td>{} (none seen with probability {})</td></tr></table>\
         <p>Plain Monte Carlo needs {} runs for the same cov.</p>",
        r.runs,
        g(r.p),
        g(r.cov),
        g(r.cov_au_beck),
        g(r.cov_upper),
        r.cov_between_replicas
            .map(|c| format!("; {} from {} replicas", g(c), r.replicas.len()))
            .unwrap_or_default(),
        r.plain_mc.runs,
        g(r.plain_mc.cov),
        g(r.plain_mc.expected_failures),
        g(r.plain_mc.p_no_failure),
        g(r.plain_mc.runs_for_same_cov),
    ));
    if let Some(bound) = &r.bound {
        b.push_str(&format!(
            "<p class=\"rare-bound\"><b>{}</b> {}.</p>",
            if r.p.is_finite() {
                "Not converged: the estimate is biased low."
            } else {
                "Not reached: no failing point, so there is no estimate (0 would be none)."
            },
            escape(&bound.sentence(r.event.name()))
        ));
    }
    b.push_str(&events(&r.backend_events));
    if !r.warnings.is_empty() {
        b.push_str("<p><b>Warnings</b> (the estimate or its cov is doubtful):</p><ul class=\"rare-warnings\">");
        for w in &r.warnings {
            b.push_str(&format!("<li>{}</li>", escape(w)));
        }
        b.push_str("</ul>");
    }
    // Levels: the probability reached and the threshold of each.
    let mut cum = 1.0;
    let (mut lx, mut lp, mut lt) = (Vec::new(), Vec::new(), Vec::new());
    let mut rows = String::from("<table class=\"rare-levels\"><tr><th>level</th><th>threshold (score)</th><th>conditional p</th><th>P reached</th><th>cov (Au-Beck)</th><th>gamma</th><th>runs</th><th>acceptance</th><th>lineages</th></tr>");
    for l in &r.levels {
        cum *= l.p_conditional;
        lx.push(l.level as f64);
        lp.push(cum);
        lt.push(l.threshold);
        rows.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            l.level,
            g(l.threshold),
            g(l.p_conditional),
            g(cum),
            g(l.cov),
            g(l.gamma),
            l.runs,
            g(l.acceptance),
            l.lineages
        ));
    }
    rows.push_str("</table>");
    let mut p_plot = Plot::new(
        "rare-probability",
        "Probability reached per level",
        "level",
        "P(score <= threshold)",
    )
    .layer(Layer::Scatter {
        x: lx.clone(),
        y: lp.clone(),
        color: color(0).into(),
        radius: 3.0,
        label: Some("subset simulation".into()),
        tips: lp.iter().map(|p| g(*p)).collect(),
    })
    .layer(Layer::line(lx.clone(), lp, color(0), None));
    p_plot.y_log = true;
    let t_plot = Plot::new(
        "rare-thresholds",
        "Threshold of each level",
        "level",
        "score threshold",
    )
    .layer(Layer::line(lx, lt, color(1), None))
    .layer(Layer::HLine {
        y: 0.0,
        stroke: Stroke::dashed("#c00", 1.0),
        label: Some("failure".into()),
    });
    b.push_str(&format!(
        "<h3>Levels</h3><div class=\"plots\">{}{}</div>{rows}",
        p_plot.render(),
        t_plot.render()
    ));
    b.push_str(&format!(
        "<h3>Failing points ({} distinct found; the most severe)</h3>{}",
        r.failures_found,
        points_table(&r.failures)
    ));
    b
}

/// The page of a falsification search; `trace` is the best point replayed (when it could be).
pub fn falsify_page(r: &FalsifyReport, trace: Option<&[TraceRow]>) -> String {
    page(
        &format!("Falsification: {}", r.study),
        &falsify_body(r, trace),
    )
}

/// What a falsification search shows (HTML): both methods (`table.falsify-summary`), the best
/// score so far against simulations, the best point and, with `trace`, its run replayed.
pub fn falsify_body(r: &FalsifyReport, trace: Option<&[TraceRow]>) -> String {
    let first = |s: &crate::output::search::SearchSummary| match s.first_failure {
        Some(n) => format!("first failure after {n} simulations"),
        None => format!("no failure in {} simulations", s.evaluations),
    };
    let mut b = format!(
        "<p>Study <code>{}</code>, controller <code>{}</code>, event <code>{}</code>, budget {}, population {}, box +-{} standard deviations, seed {}; {} on {}.</p><ul><li>CMA-ES: {} ({} generations, {} restarts), best score {}</li>",
        escape(&r.source),
        escape(&r.controller),
        r.event.name(),
        r.budget,
        r.population,
        r.z_box,
        r.seed,
        escape(&r.backend),
        escape(&r.device),
        first(&r.cmaes),
        r.cmaes.generations,
        r.cmaes.restarts,
        g(r.cmaes.best.score)
    );
    if let Some(rs) = &r.random_search {
        b.push_str(&format!(
            "<li>random search: {}, best score {}</li>",
            first(rs),
            g(rs.best.score)
        ));
    }
    b.push_str("</ul>");
    for s in std::iter::once(&r.cmaes).chain(r.random_search.as_ref()) {
        if let Some(e) = s.edge_sentence(r.z_box) {
            b.push_str(&format!(
                "<p class=\"falsify-edge\"><b>On the edge of the box:</b> {}.</p>",
                escape(&e)
            ));
        }
    }
    b.push_str(&events(&r.backend_events));
    b.push_str("<table class=\"falsify-summary\"><tr><th>method</th><th>evaluations</th><th>first failure after</th><th>generations</th><th>restarts</th><th>best score</th></tr>");
    for (name, s) in std::iter::once(("CMA-ES", &r.cmaes))
        .chain(r.random_search.as_ref().map(|s| ("random search", s)))
    {
        b.push_str(&format!(
            "<tr><td>{name}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            s.evaluations,
            s.first_failure
                .map(|n| n.to_string())
                .unwrap_or_else(|| "-".into()),
            s.generations,
            s.restarts,
            g(s.best.score)
        ));
    }
    b.push_str("</table>");
    let series = |s: &crate::output::search::SearchSummary| {
        let mut best = f64::INFINITY;
        let mut x = Vec::new();
        let mut y = Vec::new();
        for (i, v) in s.best_score_per_generation.iter().enumerate() {
            best = best.min(*v);
            x.push((i + 1) as f64 * r.population as f64);
            y.push(best);
        }
        (x, y)
    };
    let (cx, cy) = series(&r.cmaes);
    let mut plot = Plot::new(
        "falsify-best",
        "Best score so far",
        "simulations",
        "score (below 0: failure)",
    )
    .layer(Layer::Scatter {
        x: cx.clone(),
        y: cy.clone(),
        color: color(0).into(),
        radius: 2.5,
        label: None,
        tips: cy.iter().map(|v| g(*v)).collect(),
    })
    .layer(Layer::line(cx, cy, color(0), Some("CMA-ES".to_string())))
    .layer(Layer::HLine {
        y: 0.0,
        stroke: Stroke::dashed("#c00", 1.0),
        label: Some("failure".into()),
    });
    if let Some(rs) = &r.random_search {
        let (rx, ry) = series(rs);
        plot = plot.layer(Layer::line(
            rx,
            ry,
            color(1),
            Some("random search".to_string()),
        ));
    }
    b.push_str(&format!("<div class=\"plots\">{}</div>", plot.render()));
    b.push_str(&format!(
        "<h3>Best point</h3>{}",
        points_table(std::slice::from_ref(&r.cmaes.best))
    ));
    if let Some(rows) = trace {
        let t: Vec<f64> = rows.iter().map(|r| r.t).collect();
        let mut plots = String::new();
        for (j, (name, unit)) in [("rho_e", "m"), ("theta_e", "rad"), ("psi_e", "rad")]
            .iter()
            .enumerate()
        {
            let e: Vec<f64> = rows.iter().map(|r| r.errors[j]).collect();
            let hi: Vec<f64> = rows.iter().map(|r| r.beta[j]).collect();
            let lo: Vec<f64> = hi.iter().map(|v| -v).collect();
            plots.push_str(
                &Plot::new(
                    format!("falsify-{name}"),
                    format!("{name} in its funnel"),
                    "t [s]",
                    format!("{name} [{unit}]"),
                )
                .layer(Layer::Band {
                    x: t.clone(),
                    lo,
                    hi,
                    color: "#9ab".into(),
                    opacity: 0.3,
                    label: Some("funnel".into()),
                })
                .layer(Layer::line(t.clone(), e, color(0), None))
                .render(),
            );
        }
        for (j, (name, unit)) in [("tau_u", "N"), ("tau_q", "N m"), ("tau_r", "N m")]
            .iter()
            .enumerate()
        {
            let u: Vec<f64> = rows.iter().map(|r| r.tau[j]).collect();
            plots.push_str(
                &Plot::new(
                    format!("falsify-{name}"),
                    format!("input {name}"),
                    "t [s]",
                    format!("{name} [{unit}]"),
                )
                .layer(Layer::line(t.clone(), u, color(2), None))
                .render(),
            );
        }
        b.push_str(&format!(
            "<h3>Replayed (CPU f64 reference path)</h3><div class=\"plots\">{plots}</div>"
        ));
    }
    b
}

/// Writes `dir/rare.html` from `dir/rare.json`.
pub fn write_rare_page(dir: &std::path::Path) -> anyhow::Result<()> {
    let r = read_rare(dir)?;
    crate::output::atomic_write(&dir.join("rare.html"), rare_page(&r).as_bytes())
}

/// Writes `dir/falsify.html` from `dir/falsify.json`, with the best point replayed from its
/// pinned study (where falsify.json says it was written) when it has one.
pub fn write_falsify_page(dir: &std::path::Path) -> anyhow::Result<()> {
    let r = read_falsify(dir)?;
    let trace = r.cmaes.best.pinned.as_ref().and_then(|d| {
        super::sections::search::replay_pinned(std::path::Path::new(d), &r.controller).ok()
    });
    crate::output::atomic_write(
        &dir.join("falsify.html"),
        falsify_page(&r, trace.as_deref()).as_bytes(),
    )
}
