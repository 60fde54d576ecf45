//! `auvmc rare` and `auvmc falsify` through the built binary on a tiny study (3 s, the CPU
//! path): the files they write, that every reported point replays to the same run, that
//! `auvmc report` on their directories shows their numbers (read back from report.html and
//! compared with rare.json / falsify.json), and the refusals of bad input (exit 2).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "auvmc-rare-{tag}-{}-{}",
        std::process::id(),
        auvmc::output::utc_stamp()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn auvmc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_auvmc"))
        .args(args)
        .env("NODEVICE_SELECT", "1")
        .output()
        .expect("running auvmc")
}

#[track_caller]
fn expect(out: &Output, code: i32, what: &str) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(
        out.status.code(),
        Some(code),
        "{what}\nstdout:\n{stdout}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout + &String::from_utf8_lossy(&out.stderr)
}

/// The proposed controller under a surge-mass spread where it diverges in about 2 % of the
/// runs (m11 above ~25.16 kg, ln m11 ~ N(ln 25, 0.003^2)), over 3 s.
fn study(dir: &Path, uncertain: bool) -> PathBuf {
    let p = dir.join("tiny.toml");
    let unc = if uncertain {
        "[uncertainty]\n\"vehicle.m11\" = { dist = \"log_normal\", sigma = 0.003 }\n\
         \"initial.psi\" = { dist = \"normal\", std = 0.002 }\n"
    } else {
        ""
    };
    std::fs::write(
        &p,
        format!(
            "[study]\nname = \"tiny\"\nseed = 5\nsamples = 10\nhorizon_s = 3.0\n\n\
             [[controller]]\npreset = \"tblf\"\n\n{unc}"
        ),
    )
    .unwrap();
    p
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `auvmc replay DIR --sample 1 --controller tblf`: (status, event time).
fn replay(dir: &str) -> (String, Option<f64>) {
    let out = auvmc(&["replay", dir, "--sample", "1", "--controller", "tblf"]);
    let text = expect(&out, 0, "replay");
    let body = &text[text.find('{').unwrap()..text.rfind('}').unwrap() + 1];
    let v: serde_json::Value = serde_json::from_str(body).unwrap();
    (
        v["status"].as_str().unwrap().to_string(),
        v["event_time_s"].as_f64(),
    )
}

/// The rows of the table `<table class="{class}">` of `html`: the cells' text of each row
/// (header cells `<th>` are skipped).
fn table_rows(html: &str, class: &str) -> Vec<Vec<String>> {
    let head = format!("<table class=\"{class}\">");
    let at = html
        .find(&head)
        .unwrap_or_else(|| panic!("no table {class}"));
    let t = &html[at..];
    let t = &t[..t.find("</table>").unwrap()];
    t.split("<tr>")
        .map(|r| {
            r.split("<td")
                .skip(1)
                .map(|c| {
                    let c = &c[c.find('>').unwrap() + 1..];
                    c[..c.find("</td>").unwrap()].to_string()
                })
                .collect::<Vec<_>>()
        })
        .filter(|cells| !cells.is_empty())
        .collect()
}

/// The numbers of a cell in order (`-`, printed for a missing value, as nothing).
fn numbers(cell: &str) -> Vec<f64> {
    let mut out = Vec::new();
    let mut tok = String::new();
    for ch in cell.chars().chain(std::iter::once(' ')) {
        if ch.is_ascii_digit() || ".-+e".contains(ch) {
            tok.push(ch);
        } else {
            if let Ok(v) = tok.parse::<f64>() {
                out.push(v);
            }
            tok.clear();
        }
    }
    out
}

/// `printed` is `want` to the 4 significant digits the page prints (a NaN or null: "-").
#[track_caller]
fn same4(what: &str, printed: Option<f64>, want: Option<f64>) {
    match (printed, want.filter(|w| w.is_finite())) {
        (None, None) => {}
        (Some(p), Some(w)) => assert!(
            (p - w).abs() <= 5.0001e-4 * w.abs().max(f64::MIN_POSITIVE) + 1e-300,
            "{what}: printed {p} vs {w}"
        ),
        (p, w) => panic!("{what}: printed {p:?} vs {w:?}"),
    }
}

/// `auvmc report DIR` on the output of `auvmc rare`: report.html has the subset-simulation
/// section whose estimate, plain Monte Carlo and levels are those of rare.json.
fn check_rare_report(out: &Path, r: &serde_json::Value) -> String {
    let o = auvmc(&["report", out.to_str().unwrap()]);
    expect(&o, 0, "report of a rare directory");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("<section id=\"rare\""), "no rare section");
    assert!(html.contains("<svg"), "no plot");
    let est = table_rows(&html, "rare-estimate");
    assert_eq!(est.len(), 2);
    let ss: Vec<f64> = est[0][1..4].iter().flat_map(|c| numbers(c)).collect();
    assert_eq!(ss[0] as u64, r["runs"].as_u64().unwrap());
    same4("p", Some(ss[1]), r["p"].as_f64());
    same4("cov", Some(ss[2]), r["cov"].as_f64());
    same4("cov_au_beck", Some(ss[3]), r["cov_au_beck"].as_f64());
    same4("cov_upper", Some(ss[4]), r["cov_upper"].as_f64());
    let mc = &r["plain_mc"];
    assert_eq!(numbers(&est[1][1])[0] as u64, mc["runs"].as_u64().unwrap());
    same4(
        "plain cov",
        numbers(&est[1][3]).first().copied(),
        mc["cov"].as_f64(),
    );
    let e = numbers(&est[1][4]);
    same4(
        "expected failures",
        Some(e[0]),
        mc["expected_failures"].as_f64(),
    );
    same4("P(no failure)", Some(e[1]), mc["p_no_failure"].as_f64());
    let rows = table_rows(&html, "rare-levels");
    let levels = r["levels"].as_array().unwrap();
    assert_eq!(rows.len(), levels.len());
    let mut reached = 1.0;
    for (row, l) in rows.iter().zip(levels) {
        let n = |i: usize| numbers(&row[i]).first().copied();
        assert_eq!(n(0), l["level"].as_f64());
        same4("threshold", n(1), l["threshold"].as_f64());
        same4("p_conditional", n(2), l["p_conditional"].as_f64());
        reached *= l["p_conditional"].as_f64().unwrap();
        same4("P reached", n(3), Some(reached));
        same4("level cov", n(4), l["cov"].as_f64());
        same4("gamma", n(5), l["gamma"].as_f64());
        assert_eq!(n(6), l["runs"].as_f64());
        same4("acceptance", n(7), l["acceptance"].as_f64());
        assert_eq!(n(8), l["lineages"].as_f64());
    }
    html
}

/// `auvmc report DIR` on the output of `auvmc falsify`: report.html has the search section with
/// both methods' numbers from falsify.json and the counterexample replayed (three errors in
/// their funnels and three inputs, besides the best-score plot).
fn check_falsify_report(out: &Path, r: &serde_json::Value) {
    let o = auvmc(&["report", out.to_str().unwrap()]);
    expect(&o, 0, "report of a falsify directory");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.contains("<section id=\"falsify\""),
        "no falsify section"
    );
    assert!(html.contains("Replayed") && html.matches("<svg").count() >= 7);
    let rows = table_rows(&html, "falsify-summary");
    let methods = [&r["cmaes"], &r["random_search"]];
    assert_eq!(rows.len(), 2);
    for (row, m) in rows.iter().zip(methods) {
        let n = |i: usize| numbers(&row[i]).first().copied();
        assert_eq!(n(1), m["evaluations"].as_f64());
        assert_eq!(n(2), m["first_failure"].as_f64());
        assert_eq!(n(3), m["generations"].as_f64());
        assert_eq!(n(4), m["restarts"].as_f64());
        same4("best score", n(5), m["best"]["score"].as_f64());
    }
}

#[test]
fn rare_writes_an_estimate_whose_failures_replay() {
    let dir = temp("subset");
    let s = study(&dir, true);
    let out = dir.join("out");
    let o = auvmc(&[
        "rare",
        s.to_str().unwrap(),
        "--event",
        "breach_or_diverge",
        "--per-level",
        "50",
        "--report",
        "2",
        "--replicas",
        "2",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    expect(&o, 0, "rare");
    let r = json(&out.join("rare.json"));
    let html = std::fs::read_to_string(out.join("rare.html")).unwrap();
    assert!(html.contains("<svg") && html.contains("Levels"));
    let p = r["p"].as_f64().unwrap();
    assert!(p > 1e-4 && p < 0.2, "p {p}");
    assert!(r["cov"].as_f64().unwrap() > 0.0 && r["converged"].as_bool().unwrap());
    let levels = r["levels"].as_array().unwrap();
    assert!(!levels.is_empty(), "{levels:?}");
    assert_eq!(r["thresholds"].as_array().unwrap().len(), levels.len() - 1);
    let runs = r["runs"].as_u64().unwrap();
    let reps = r["replicas"].as_array().unwrap();
    assert_eq!(reps.len(), 2);
    assert_eq!(
        runs,
        reps.iter()
            .map(|x| x["runs"].as_u64().unwrap())
            .sum::<u64>()
    );
    assert!(r["cov_between_replicas"].as_f64().unwrap() >= 0.0);
    assert_eq!(r["plain_mc"]["runs"].as_u64(), Some(runs));
    // Every evaluation is in the log (header + one row per run).
    let rows = std::fs::read_to_string(out.join("evaluations.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(rows as u64, runs + 1);
    let failures = r["failures"].as_array().unwrap();
    assert_eq!(failures.len(), 2);
    for f in failures {
        let pinned = f["pinned"].as_str().unwrap();
        let (status, t) = replay(pinned);
        assert_eq!(status, f["status"].as_str().unwrap());
        assert_eq!(t, f["event_time_s"].as_f64());
        assert!(f["score"].as_f64().unwrap() < 0.0);
    }
    // `auvmc run` of the pinned study: sample 1 is the point.
    let pinned = failures[0]["pinned"].as_str().unwrap();
    let run_dir = dir.join("run");
    let o = auvmc(&[
        "run",
        &format!("{pinned}/study.resolved.toml"),
        "--backend",
        "cpu",
        "-q",
        "--out",
        run_dir.to_str().unwrap(),
    ]);
    expect(&o, 0, "run of the pinned study");
    let df = auvmc::output::read_parquet(&run_dir.join("samples.parquet")).unwrap();
    let status = auvmc::output::str_column(&df, "status").unwrap();
    assert_eq!(status[1], failures[0]["status"].as_str().unwrap());
    // The report of the rare directory shows rare.json's numbers.
    check_rare_report(&out, &r);
    // A run directory that holds rare.json gets the section after its own.
    std::fs::copy(out.join("rare.json"), run_dir.join("rare.json")).unwrap();
    let html = check_rare_report(&run_dir, &r);
    let (sobol, rare) = (
        html.find("<section id=\"sobol\"").unwrap(),
        html.find("<section id=\"rare\"").unwrap(),
    );
    assert!(sobol < rare);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn falsify_finds_pins_and_logs_every_point() {
    let dir = temp("falsify");
    let s = study(&dir, true);
    let out = dir.join("out");
    let o = auvmc(&[
        "falsify",
        s.to_str().unwrap(),
        "--event",
        "breach_or_diverge",
        "--budget",
        "96",
        "--population",
        "8",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    // Exit 1: a failing run was found.
    let text = expect(&o, 1, "falsify");
    assert!(text.contains("cmaes: first failure after"), "{text}");
    let r = json(&out.join("falsify.json"));
    let html = std::fs::read_to_string(out.join("falsify.html")).unwrap();
    assert!(html.contains("Replayed") && html.matches("<svg").count() >= 7);
    let first = r["cmaes"]["first_failure"].as_u64().unwrap();
    assert!(first <= 96);
    assert!(r["random_search"]["evaluations"].as_u64().unwrap() >= 1);
    let df = auvmc::output::read_parquet(&out.join("falsify.parquet")).unwrap();
    for c in [
        "method",
        "generation",
        "z:vehicle.m11",
        "vehicle.m11",
        "score",
        "margin",
        "status",
    ] {
        assert!(df.column(c).is_ok(), "no column {c}");
    }
    let csv_rows = std::fs::read_to_string(out.join("falsify.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(csv_rows, df.height() + 1);
    let best = &r["cmaes"]["best"];
    let (status, t) = replay(best["pinned"].as_str().unwrap());
    assert_eq!(status, best["status"].as_str().unwrap());
    assert_eq!(t, best["event_time_s"].as_f64());
    check_falsify_report(&out, &r);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_search_input_exits_2() {
    let dir = temp("bad");
    let s = study(&dir, true);
    let plain = dir.join("plain");
    std::fs::create_dir_all(&plain).unwrap();
    let certain = study(&plain, false);
    let out = dir.join("out");
    let (s, certain, out) = (
        s.to_str().unwrap(),
        certain.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    let cases: [(&[&str], &str); 8] = [
        (
            &["rare", s, "--p0", "0.7", "--out", out],
            "p0 = 0.7 must lie in (0, 0.5]",
        ),
        (
            &["rare", s, "--p0", "0", "--out", out],
            "must lie in (0, 0.5]",
        ),
        (
            &["rare", s, "--per-level", "5", "--out", out],
            "leave no chain",
        ),
        (
            &["rare", s, "--replicas", "0", "--out", out],
            "--replicas 0",
        ),
        (&["rare", certain, "--out", out], "no uncertain quantity"),
        (&["falsify", s, "--budget", "0", "--out", out], "--budget 0"),
        (
            &["falsify", s, "--controller", "pid", "--out", out],
            "no controller \"pid\"",
        ),
        (&["rare", s, "--event", "capsize", "--out", out], "capsize"),
    ];
    for (args, msg) in cases {
        let o = auvmc(args);
        let text = expect(&o, 2, &format!("{args:?}"));
        assert!(text.contains(msg), "{args:?}: {text}");
        assert!(!text.contains("panicked"), "{text}");
        // A hint follows the error it explains.
        if let Some(h) = text.find("hint:") {
            let e = text.find("error:").expect("an error line");
            assert!(e < h, "{args:?}: the hint before its error: {text}");
        }
    }
    assert!(!Path::new(out).exists(), "nothing written for bad input");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `[requirements] sequential = true`: sampling stops at the batch where the gate decides, and
/// the verdict (exit code, summary, gate.json) is the gate's.
#[test]
fn sequential_gate_stops_when_decided() {
    let dir = temp("seq");
    let p = dir.join("seq.toml");
    for (ctrl, code, decision) in [("log_blf", 0, "pass"), ("tblf", 1, "fail")] {
        std::fs::write(
            &p,
            format!(
                "[study]\nname = \"seq\"\nseed = 3\nsamples = 1000\nhorizon_s = 2.0\n\n\
                 [[controller]]\npreset = \"tblf\"\n\n[[controller]]\npreset = \"log_blf\"\n\n\
                 [uncertainty]\n\"vehicle.m11\" = {{ dist = \"uniform_pct\", pct = 5 }}\n\n\
                 [requirements]\nmax_p_breach_or_diverge = 0.05\nsequential = true\n\
                 controllers = [\"{ctrl}\"]\n"
            ),
        )
        .unwrap();
        let out = dir.join(ctrl);
        let o = auvmc(&[
            "run",
            p.to_str().unwrap(),
            "--backend",
            "cpu",
            "--batch-size",
            "20",
            "--out",
            out.to_str().unwrap(),
        ]);
        let text = expect(&o, code, ctrl);
        assert!(text.contains("sequential gate: decided after"), "{text}");
        let g = json(&out.join("gate.json"));
        let t = &g["tracked"][0];
        assert_eq!(t["decision"].as_str(), Some(decision));
        let n = t["decided_at"].as_u64().unwrap();
        // Stopped at the deciding batch: the saved samples are the runs the gate saw.
        let df = auvmc::output::read_parquet(&out.join("samples.parquet")).unwrap();
        assert_eq!(df.height() as u64, 2 * n, "{ctrl}");
        assert!(n < 1000 && n.is_multiple_of(20));
        // `auvmc report` shows the gate's verdict too.
        let data = auvmc::output::load(&out).unwrap();
        assert_eq!(data.requirements.len(), 1);
        assert_eq!(data.requirements[0].pass, decision == "pass");
        assert!(data.requirements[0].requirement.contains("sequential gate"));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// SIGTERM in the middle of a search stops it after the batch in flight with exit code 130, and
/// every point evaluated until then is in falsify.csv, whole batches of complete rows.
#[test]
fn an_interrupted_search_keeps_every_evaluated_point() {
    let dir = temp("term");
    let s = study(&dir, true);
    let out = dir.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_auvmc"))
        .args([
            "falsify",
            s.to_str().unwrap(),
            "--budget",
            "10000000",
            "--full-budget",
            "--no-baseline",
            "--population",
            "16",
            "--backend",
            "cpu",
            "--threads",
            "1",
            "--out",
            out.to_str().unwrap(),
        ])
        .env("NODEVICE_SELECT", "1")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let text = terminate_after_lines(&mut child, &out.join("falsify.csv"), 1 + 3 * 16);
    let mut rows = text.lines();
    let width = rows.next().unwrap().split(',').count();
    let n = rows
        .inspect(|r| assert_eq!(r.split(',').count(), width, "{r}"))
        .count();
    assert!(n >= 3 * 16 && n.is_multiple_of(16), "{n} rows");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// SIGTERM in the middle of a subset simulation stops it after the batch in flight with exit
/// code 130, and every point evaluated until then is in evaluations.csv: complete rows, and the
/// batches numbered without a gap.
#[test]
fn an_interrupted_subset_simulation_keeps_every_evaluated_point() {
    let dir = temp("rare-term");
    let s = study(&dir, true);
    let out = dir.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_auvmc"))
        .args([
            "rare",
            s.to_str().unwrap(),
            "--per-level",
            "100",
            "--replicas",
            "1000000",
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ])
        .env("NODEVICE_SELECT", "1")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let text = terminate_after_lines(&mut child, &out.join("evaluations.csv"), 1 + 300);
    assert!(text.ends_with('\n'));
    let mut rows = text.lines();
    let width = rows.next().unwrap().split(',').count();
    let mut last_batch = 0u64;
    let mut n = 0;
    for r in rows {
        let cells: Vec<&str> = r.split(',').collect();
        assert_eq!(cells.len(), width, "{r}");
        let b: u64 = cells[1].parse().unwrap();
        assert!(
            b == last_batch || b == last_batch + 1,
            "batch {b} after {last_batch}"
        );
        last_batch = b;
        n += 1;
    }
    assert!(
        n >= 300 && last_batch >= 2,
        "{n} rows, {last_batch} batches"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Waits until `csv` (written by `child` as it evaluates) has `lines` lines, sends SIGTERM,
/// asserts exit code 130 and returns the file as the child left it.
fn terminate_after_lines(
    child: &mut std::process::Child,
    csv: &std::path::Path,
    lines: usize,
) -> String {
    let count = || {
        std::fs::read_to_string(csv)
            .map(|t| t.lines().count())
            .unwrap_or(0)
    };
    let t0 = std::time::Instant::now();
    while count() < lines {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the search ended early"
        );
        assert!(t0.elapsed().as_secs() < 120, "no batch in 120 s");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert_eq!(child.wait().unwrap().code(), Some(130));
    std::fs::read_to_string(csv).unwrap()
}

/// A subset simulation that stops before the failure domain with no failing point writes no
/// estimate (rare.json's p is null, never 0) and gives the bound its runs support: with no
/// failure in the 50 plain Monte Carlo runs of level 0, the one-sided 95 % Clopper-Pearson limit
/// 1 - 0.05^(1/50) = 0.0582; stdout and the page say it was not reached.
#[test]
fn rare_that_does_not_reach_the_event_gives_a_bound_not_zero() {
    let dir = temp("bound");
    let s = study(&dir, true);
    let text = std::fs::read_to_string(&s)
        .unwrap()
        .replace("preset = \"tblf\"", "preset = \"los_pid\"");
    std::fs::write(&s, text).unwrap();
    let out = dir.join("out");
    let o = auvmc(&[
        "rare",
        s.to_str().unwrap(),
        "--event",
        "breach_or_diverge",
        "--per-level",
        "50",
        "--max-levels",
        "2",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    expect(&o, 0, "rare that stops early");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("not reached in"), "{stdout}");
    assert!(!stdout.contains("= 0.000e0"), "{stdout}");
    let r = json(&out.join("rare.json"));
    assert!(r["p"].is_null(), "p {:?}", r["p"]);
    assert_eq!(r["converged"].as_bool(), Some(false));
    let b = &r["bound"];
    assert_eq!(b["mc_runs"].as_u64(), Some(50));
    assert_eq!(b["mc_failures"].as_u64(), Some(0));
    let want = 1.0 - 0.05f64.powf(1.0 / 50.0);
    assert!((b["mc_upper"].as_f64().unwrap() - want).abs() < 1e-9, "{b}");
    // The deepest level's probability is the product of the levels' p0 before it.
    let reached = b["reached"].as_f64().unwrap();
    let levels = r["levels"].as_array().unwrap();
    let product: f64 = levels[..levels.len() - 1]
        .iter()
        .map(|l| l["p_conditional"].as_f64().unwrap())
        .product();
    assert!((reached - product).abs() < 1e-12, "{reached} vs {product}");
    let html = std::fs::read_to_string(out.join("rare.html")).unwrap();
    assert!(
        html.contains("Not reached: no failing point"),
        "no bound on the page"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A falsification whose box is too small to hold a failure ends on its edge and says so: in
/// falsify.json (`on_edge`, exactly the coordinates at |z| = z_box), on stdout and on the page.
#[test]
fn falsify_on_the_edge_of_its_box_says_so() {
    let dir = temp("edge");
    let s = study(&dir, true);
    let out = dir.join("out");
    let o = auvmc(&[
        "falsify",
        s.to_str().unwrap(),
        "--z-box",
        "0.05",
        "--budget",
        "48",
        "--population",
        "8",
        "--no-baseline",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    let r = json(&out.join("falsify.json"));
    let best = &r["cmaes"]["best"];
    let z: Vec<f64> = best["z"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let names: Vec<&str> = r["quantities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    let edge: Vec<&str> = r["cmaes"]["on_edge"]
        .as_array()
        .map(|a| a.iter().map(|v| v.as_str().unwrap()).collect())
        .unwrap_or_default();
    for (n, z) in names.iter().zip(&z) {
        assert_eq!(
            edge.contains(n),
            z.abs() >= 0.05 * (1.0 - 1e-9),
            "{n}: z = {z}, on_edge {edge:?}"
        );
    }
    assert!(
        !edge.is_empty(),
        "a 0.05-sigma box holds no optimum inside: {z:?}\n{stdout}"
    );
    assert!(
        stdout.contains("lies on the edge of the search box"),
        "{stdout}"
    );
    let html = std::fs::read_to_string(out.join("falsify.html")).unwrap();
    assert!(html.contains("On the edge of the box"), "not on the page");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Subset simulation on a controller without a barrier and a divergence of known probability:
/// the open-loop vehicle pushed by a constant 1200 N (no disturbance, level start) is a pure
/// surge `m11 u' = tau - d11 u` (m11 = 25 kg), which diverges (speed past 50 m/s) within the
/// 20 s horizon exactly when its RK4 solution `u_n = (tau/d11) (1 - R^n)`, `R = 1 + h + h^2/2 +
/// h^3/6 + h^4/24`, `h = -d11 dt/m11`, exceeds 50 m/s at the last step: when d11 < d* = 24.0 N s/m
/// (bisection below). With d11 log-normal of median 30 and sigma 0.0722, P = Phi(ln(d*/30)/0.0722)
/// = 1.0e-3 (brute force would need 10^5 runs for a 10 % cov). The `breach_or_diverge` score
/// grades these runs by their peak speed (the outcome's limit ratios), and the estimate lies within
/// three of its stated cov of P.
#[test]
fn rare_estimates_a_known_divergence_probability_without_a_barrier() {
    let dir = temp("known");
    let p = dir.join("ol.toml");
    std::fs::write(
        &p,
        "[study]\nname = \"ol\"\nseed = 3\nsamples = 10\nhorizon_s = 20.0\n\n[initial]\ntheta = 0.0\n\n\
         [disturbance.all]\nsines = []\n\n[[controller]]\npreset = \"open_loop\"\nopen_loop_tau = [1200.0, 0.0, 0.0]\n\n\
         [uncertainty]\n\"vehicle.d11\" = { dist = \"log_normal\", sigma = 0.0722 }\n",
    )
    .unwrap();
    let (tau, m, dt, n, vmax) = (1200.0f64, 25.0f64, 0.01f64, 2000i32, 50.0f64);
    let u_end = |d: f64| {
        let h = -d * dt / m;
        let r = 1.0 + h + h * h / 2.0 + h.powi(3) / 6.0 + h.powi(4) / 24.0;
        tau / d * (1.0 - r.powi(n))
    };
    let (mut lo, mut hi) = (10.0f64, 30.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if u_end(mid) > vmax {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let d_star = 0.5 * (lo + hi);
    assert!((d_star - 24.0).abs() < 1e-6, "{d_star}");
    let p_true = auvmc::study::normal_cdf((d_star / 30.0).ln() / 0.0722);
    assert!((p_true - 1.0e-3).abs() < 2e-5, "{p_true}");
    let out = dir.join("out");
    let o = auvmc(&[
        "rare",
        p.to_str().unwrap(),
        "--event",
        "breach_or_diverge",
        "--per-level",
        "2000",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    expect(&o, 0, "rare on the open-loop surge");
    let r = json(&out.join("rare.json"));
    assert_eq!(r["converged"].as_bool(), Some(true), "{r}");
    let (est, cov) = (r["p"].as_f64().unwrap(), r["cov"].as_f64().unwrap());
    assert!(cov > 0.0 && cov < 0.5, "cov {cov}");
    assert!(
        (est - p_true).abs() <= 3.0 * cov * est,
        "estimate {est} (cov {cov}) vs the known {p_true}"
    );
    // Every failure is a speed divergence.
    for f in r["failures"].as_array().unwrap() {
        assert_eq!(f["status"], "diverged", "{f}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
