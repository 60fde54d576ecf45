//! The report end to end, as a person would see it: run studies/quick.toml on the CPU path,
//! render report.html from the saved run directory, check the page's sections and plots, replay
//! a sample alone, then load the page in headless Chromium (Debian's `chromium`, installed by
//! .ci/run), check in the rendered DOM that it loaded without errors, that every section and
//! plot is there and laid out and that it fits a 1280 px window, and keep a screenshot
//! (`report.png`) in the run directory.
//!
//! Without Chromium the browser part is skipped with a message, except under `CI=true`, where
//! it fails.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use auvmc::analysis::run::{run_study, RunOptions};
use auvmc::backend::cpu::{CpuBackend, Precision};
use auvmc::report::page::SECTION_IDS;
use auvmc::study::load_study;

const CHROMIUM: &str = "/usr/bin/chromium";

fn fresh_dir(tag: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    std::env::temp_dir().join(format!("auvmc-{tag}-{}-{nanos}", std::process::id()))
}

fn slug(s: &str) -> String {
    auvmc::report::svg::slug(s)
}

/// The `data-plot` names the page must hold for these controllers and worst-case samples.
fn expected_plots(controllers: &[String], cases: &[(String, u32)]) -> Vec<String> {
    let mut v: Vec<String> = vec![
        "status-breakdown".into(),
        "p-leave-funnel".into(),
        "trajectory-3d".into(),
        "trajectory-xy".into(),
        "trajectory-xz".into(),
    ];
    for ch in ["rho", "theta", "psi"] {
        v.push(format!("settling-ecdf-{ch}"));
        v.push(format!("peak-ratio-hist-{ch}"));
        v.push(format!("adaptive-lambda_{ch}"));
    }
    for i in ["tau_u", "tau_q", "tau_r"] {
        v.push(format!("peak-input-ecdf-{i}"));
        v.push(format!("inputs-{i}"));
    }
    for c in controllers {
        for ch in ["rho", "theta", "psi"] {
            v.push(format!("funnel-{}-{ch}", slug(c)));
        }
        v.push(format!("sensitivity-bars-{}", slug(c)));
        v.push(format!("sensitivity-scatter-{}", slug(c)));
    }
    for (c, s) in cases {
        for kind in ["errors", "inputs", "xy"] {
            v.push(format!("worst-{}-{s}-{kind}", slug(c)));
        }
    }
    v
}

/// The `data-plot` value of every `<svg ...>` start tag in `html`, and whether it is empty.
fn plots_in(html: &str) -> Vec<(String, bool)> {
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(at) = rest.find("<svg") {
        rest = &rest[at..];
        let end = rest.find('>').unwrap_or(rest.len());
        let tag = &rest[..end];
        if let Some(p) = tag.find("data-plot=\"") {
            let v = &tag[p + 11..];
            let name = &v[..v.find('"').unwrap_or(v.len())];
            out.push((name.to_string(), tag.contains("data-empty=\"true\"")));
        }
        rest = &rest[end.min(rest.len())..];
    }
    out
}

/// The value of attribute `name` on the `<body ...>` start tag.
fn body_attr(dom: &str, name: &str) -> Option<String> {
    let at = dom.find("<body")?;
    let tag = &dom[at..at + dom[at..].find('>')?];
    let key = format!("{name}=\"");
    let p = tag.find(&key)?;
    let v = &tag[p + key.len()..];
    Some(v[..v.find('"')?].to_string())
}

/// Runs `cmd` to its end or `limit`, returning (success, stdout, stderr).
fn run_with_timeout(mut cmd: Command, limit: Duration) -> (bool, String, String) {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting chromium");
    let mut out = child.stdout.take().expect("stdout");
    let mut err = child.stderr.take().expect("stderr");
    let t_out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut out, &mut s);
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut err, &mut s);
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().expect("waiting for chromium") {
            break Some(st);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let (o, e) = (
        t_out.join().unwrap_or_default(),
        t_err.join().unwrap_or_default(),
    );
    (status.is_some_and(|s| s.success()), o, e)
}

fn chromium(profile: &Path, extra: &[String], url: &str) -> Command {
    let mut c = Command::new(CHROMIUM);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-dev-shm-usage",
        "--hide-scrollbars",
    ]);
    c.arg(format!("--user-data-dir={}", profile.display()));
    c.args(extra);
    c.arg(url);
    c
}

/// Width and height of a PNG file (from its IHDR chunk).
fn png_size(bytes: &[u8]) -> Option<(u32, u32)> {
    if bytes.len() < 24 || &bytes[..8] != b"\x89PNG\r\n\x1a\n" || &bytes[12..16] != b"IHDR" {
        return None;
    }
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    Some((be(&bytes[16..20]), be(&bytes[20..24])))
}

#[test]
fn report_of_quick_study_end_to_end() {
    let study_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/quick.toml");
    let study = load_study(&study_path)
        .unwrap_or_else(|e| panic!("studies/quick.toml does not load:\n{e}"));
    let dir = fresh_dir("report");
    let res = super::common::run_cpu_f64(&study, &dir);
    println!("report test run directory: {}", dir.display());

    // Render from the saved data (again, if the run already wrote one).
    let path = auvmc::report::render(&res.dir).expect("rendering the report");
    assert_eq!(path, res.dir.join("report.html"));
    let html = std::fs::read_to_string(&path).unwrap();
    assert!(
        html.len() < 6_000_000,
        "report.html is {} bytes",
        html.len()
    );

    // Self-contained: nothing to fetch.
    for bad in ["<link", "src=\"http", "src='http", "@import", "url(http"] {
        assert!(
            !html.contains(bad),
            "report.html references an external resource ({bad})"
        );
    }
    let without_ns = html.replace("xmlns=\"http://www.w3.org/2000/svg\"", "");
    assert!(
        !without_ns.contains("http://") && !without_ns.contains("https://"),
        "report.html contains a URL"
    );
    assert!(
        !html.contains("data-error"),
        "report.html has an error box:\n{}",
        &html[html.find("data-error").unwrap().saturating_sub(200)..]
            [..1200.min(html.len() - html.find("data-error").unwrap() + 200)]
    );

    // Every section, every plot.
    for id in SECTION_IDS {
        assert!(
            html.contains(&format!("<section id=\"{id}\"")),
            "no section {id}"
        );
    }
    let controllers: Vec<String> = study.controllers.iter().map(|c| c.name.clone()).collect();
    let rows = auvmc::stats::outcomes_from_frame(
        &auvmc::output::read_parquet(&res.dir.join("samples.parquet")).unwrap(),
    )
    .unwrap();
    let (cases, _) = auvmc::report::select_cases(
        &rows,
        &controllers,
        study.output.worst_cases as usize,
        auvmc::report::MAX_FAILURE_CASES,
    );
    assert!(!cases.is_empty());
    let case_ids: Vec<(String, u32)> = cases
        .iter()
        .map(|c| (c.controller.clone(), c.sample))
        .collect();
    let plots = plots_in(&html);
    let names: Vec<&str> = plots.iter().map(|p| p.0.as_str()).collect();
    let mut uniq = names.clone();
    uniq.sort_unstable();
    uniq.dedup();
    assert_eq!(uniq.len(), names.len(), "plot names repeat");
    for want in expected_plots(&controllers, &case_ids) {
        assert!(
            names.contains(&want.as_str()),
            "no plot {want} (have: {names:?})"
        );
    }
    // The core pictures have data.
    let must_have_data: Vec<String> = expected_plots(&controllers, &case_ids)
        .into_iter()
        .filter(|n| !n.starts_with("sensitivity-"))
        .collect();
    for (name, empty) in &plots {
        if must_have_data.contains(name) {
            assert!(!empty, "plot {name} is empty");
        }
    }
    // Every plot has a title, axis labels with units where it has axes.
    assert_eq!(
        html.matches("<svg").count(),
        plots.len(),
        "an <svg> without data-plot"
    );
    assert!(html.matches("<title>").count() > plots.len());
    for unit in [
        "t [s]",
        "x [m]",
        "y [m]",
        "z [m]",
        "[N]",
        "[N m]",
        "[rad]",
        "fraction of runs [-]",
    ] {
        assert!(html.contains(unit), "no axis label with {unit}");
    }
    // The reproduce command and the requirement verdict.
    assert!(html.contains(&format!("auvmc replay {}", res.dir.display())));
    // quick.toml's one requirement: P(breach or diverge) of log_blf below 0.2, by the one-sided
    // 95 % upper limit of 24 samples: 0.117 for no failure, 0.183 for one, 0.240 for two (by hand).
    let failed = rows
        .iter()
        .filter(|r| {
            r.controller == "log_blf"
                && matches!(
                    r.outcome.status,
                    auvmc::sim::Status::BarrierBreached | auvmc::sim::Status::Diverged
                )
        })
        .count();
    assert_eq!(study.samples, 24);
    assert_eq!(study.requirements.max_p_breach_or_diverge, Some(0.2));
    let verdict = if failed <= 1 { "pass" } else { "fail" };
    let badge = if failed <= 1 { "PASS" } else { "FAIL" };
    assert!(
        html.contains(&format!(
            "<div class=\"verdict {verdict}\"><span class=\"badge {verdict}\">{badge}</span>"
        )),
        "{failed} log_blf failures: the verdict must be {badge}"
    );
    assert!(html.contains("Clopper"));

    // The library side of `auvmc replay`: sample 0 alone gives the saved outcome (CPU f64 both).
    let saved = rows
        .iter()
        .find(|r| r.sample == 0 && r.controller == controllers[0])
        .unwrap();
    let (outcome, trace) = auvmc::report::replay(&res.dir, 0, &controllers[0]).expect("replay");
    assert_eq!(outcome.status, saved.outcome.status);
    assert_eq!(outcome.steps, saved.outcome.steps);
    for j in 0..3 {
        assert_eq!(
            outcome.channels[j].peak_ratio,
            saved.outcome.channels[j].peak_ratio
        );
    }
    assert_eq!(
        trace.len() as u32,
        outcome.steps + 1,
        "a full trace has a row per step point"
    );
    assert!(auvmc::report::replay(&res.dir, study.samples, &controllers[0]).is_err());
    assert!(auvmc::report::replay(&res.dir, 0, "no-such-controller").is_err());

    // The browser.
    if !Path::new(CHROMIUM).exists() {
        if std::env::var("CI").as_deref() == Ok("true") {
            panic!(
                "{CHROMIUM} is missing under CI=true (.ci/run installs Debian's chromium package)"
            );
        }
        println!("skipping the browser check: {CHROMIUM} not found (apt-get install chromium)");
        return;
    }
    let url = format!("file://{}", path.canonicalize().unwrap().display());
    let profile = fresh_dir("chromium-profile");
    std::fs::create_dir_all(&profile).unwrap();
    let shot = res.dir.join("report.png");
    let (ok, _, err) = run_with_timeout(
        chromium(
            &profile,
            &[
                format!("--screenshot={}", shot.display()),
                "--window-size=1280,4000".into(),
            ],
            &url,
        ),
        Duration::from_secs(180),
    );
    assert!(
        ok && shot.exists(),
        "chromium could not take the screenshot:\n{err}"
    );
    let png = std::fs::read(&shot).unwrap();
    assert_eq!(
        png_size(&png).map(|s| s.0),
        Some(1280),
        "the screenshot is not a 1280 px wide PNG"
    );
    assert!(
        png.len() > 50_000,
        "the screenshot is suspiciously small ({} bytes)",
        png.len()
    );

    let (ok, dom, err) = run_with_timeout(
        chromium(
            &profile,
            &["--dump-dom".into(), "--window-size=1280,1000".into()],
            &url,
        ),
        Duration::from_secs(180),
    );
    let _ = std::fs::remove_dir_all(&profile);
    assert!(
        ok && dom.contains("</html>"),
        "chromium could not load the page:\n{err}"
    );
    assert_page_checks(&dom, plots.len(), "report");
    assert!(body_attr(&dom, "data-js-error").is_none());
    for id in SECTION_IDS {
        assert!(
            dom.contains(&format!("id=\"{id}\"")),
            "rendered DOM has no section {id}"
        );
    }
    let dom_plots: Vec<String> = plots_in(&dom).into_iter().map(|p| p.0).collect();
    for want in expected_plots(&controllers, &case_ids) {
        assert!(dom_plots.contains(&want), "rendered DOM has no plot {want}");
    }
    println!(
        "report: {} ({} bytes, {} plots); screenshot: {}",
        path.display(),
        html.len(),
        plots.len(),
        shot.display()
    );
}

#[test]
fn report_of_a_missing_run_directory_is_an_error() {
    let dir = fresh_dir("no-run");
    let err = auvmc::report::render(&dir).unwrap_err();
    assert!(
        format!("{err:#}").contains("study.resolved.toml"),
        "{err:#}"
    );
}

#[test]
fn report_of_quick_study_from_batches_alone() {
    // An interrupted run has only its batches: the report reads them and recomputes the rest.
    let study_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/quick.toml");
    let mut study = load_study(&study_path)
        .unwrap_or_else(|e| panic!("studies/quick.toml does not load:\n{e}"));
    study.samples = study.samples.min(8);
    let dir = fresh_dir("report-batches");
    let res = run_study(
        &study,
        &CpuBackend::new(Precision::F64),
        &RunOptions {
            out: Some(dir.clone()),
            batch_size: 3,
            ..Default::default()
        },
    )
    .expect("running quick.toml");
    for f in [
        "samples.parquet",
        "summary.parquet",
        "summary.csv",
        "sensitivity.parquet",
        "traces.parquet",
        "report.html",
    ] {
        let _ = std::fs::remove_file(res.dir.join(f));
    }
    let path = auvmc::report::render(&res.dir).expect("rendering from the batches");
    let html = std::fs::read_to_string(&path).unwrap();
    assert!(!html.contains("data-error"), "the report has an error box");
    assert!(html.contains("recomputed from the samples"));
    for id in SECTION_IDS {
        assert!(
            html.contains(&format!("<section id=\"{id}\"")),
            "no section {id}"
        );
    }
    let _ = std::fs::remove_dir_all(&res.dir);
}

/// The report of a sweep (1-D curves with bands, 2-D heat maps) loads in the browser: no script
/// error, every plot sized, no horizontal overflow at 1280 px, the plots the HTML holds.
#[test]
fn sweep_reports_load_in_the_browser() {
    let base = "[study]\nname = \"sw\"\nseed = 3\nsamples = 6\nhorizon_s = 3.0\n\n\
                [[controller]]\npreset = \"tblf\"\n\n[[controller]]\npreset = \"backstepping\"\n\n\
                [uncertainty]\n\"initial.x\" = { dist = \"normal\", std = 0.5 }\n\n\
                [requirements]\nmax_p_leave_funnel = 0.6\n\n[sweep]\n";
    for (tag, sweep, want) in [
        (
            "sweep1",
            "\"funnel.rho.rate\" = { from = 0.01, to = 1.0, steps = 3, scale = \"log\" }",
            vec!["sweep-p_leave_funnel", "sweep-p_breach_or_diverge"],
        ),
        (
            "sweep2",
            "\"funnel.rho.rate\" = [0.01, 1.0]\n\"funnel.rho.beta_inf\" = [1.25, 4.0]",
            vec![
                "sweep-heat-tblf-p_leave_funnel",
                "sweep-heat-backstepping-p_breach_or_diverge",
            ],
        ),
    ] {
        let study = auvmc::study::parse_study(&format!("{base}{sweep}\n"), "sw.toml").unwrap();
        let dir = fresh_dir(tag);
        let res = auvmc::analysis::sweep::run_sweep(
            &study,
            &auvmc::backend::cpu::CpuBackend::new(auvmc::backend::cpu::Precision::F64),
            &auvmc::analysis::run::RunOptions {
                out: Some(dir.clone()),
                ..Default::default()
            },
        )
        .unwrap();
        let path = res.dir.join("report.html");
        let html = std::fs::read_to_string(&path).unwrap();
        let plots: Vec<String> = plots_in(&html).into_iter().map(|p| p.0).collect();
        for w in &want {
            assert!(
                plots.iter().any(|p| p == w),
                "{tag}: no plot {w} in {plots:?}"
            );
        }
        if !Path::new(CHROMIUM).exists() {
            if std::env::var("CI").as_deref() == Ok("true") {
                panic!("{CHROMIUM} is missing under CI=true");
            }
            println!("skipping the browser check: {CHROMIUM} not found");
            continue;
        }
        let url = format!("file://{}", path.canonicalize().unwrap().display());
        let profile = fresh_dir(&format!("{tag}-profile"));
        std::fs::create_dir_all(&profile).unwrap();
        let (ok, dom, err) = run_with_timeout(
            chromium(
                &profile,
                &["--dump-dom".into(), "--window-size=1280,1000".into()],
                &url,
            ),
            Duration::from_secs(180),
        );
        let _ = std::fs::remove_dir_all(&profile);
        assert!(ok && dom.contains("</html>"), "{tag}: chromium:\n{err}");
        assert_page_checks(&dom, plots.len(), tag);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// The page's own checks as the browser left them on `<body>`: the in-page check passed (no
/// script error, every plot sized), nothing wider than the 1280 px window, and the browser sees
/// `plots` plots.
fn assert_page_checks(dom: &str, plots: usize, tag: &str) {
    assert_eq!(
        body_attr(dom, "data-check").as_deref(),
        Some("ok"),
        "{tag}: the in-page check failed: js errors {:?}, unsized plots {:?}",
        body_attr(dom, "data-js-error"),
        body_attr(dom, "data-plots-unsized")
    );
    assert_eq!(
        body_attr(dom, "data-overflow").as_deref(),
        Some("no"),
        "{tag}: the page is wider than a 1280 px window"
    );
    assert_eq!(
        body_attr(dom, "data-plots"),
        Some(plots.to_string()),
        "{tag}: the browser sees another number of plots"
    );
}
