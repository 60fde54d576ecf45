//! `auvmc tune` (docs/tune.md): the search finds a known optimum, a candidate's fitness ranks by
//! the failure count first, the tune is deterministic (threads, an interrupt and a resume), the
//! verdict is the validation run's, GPU candidates agree with CPU f32, and bad `[tune]` input
//! exits 2 at its place.

use crate::run::temp_dir;
use auvmc::analysis::tune::{judge, judge_generation, search, Judged};
use auvmc::backend::cpu::{CpuBackend, Precision};
use auvmc::engine::Engine;
use auvmc::study::tune::{Objective, TuneParam, TuneSpec};
use std::path::Path;
use std::process::Command;

fn spec(params: Vec<TuneParam>, population: usize) -> TuneSpec {
    TuneSpec {
        controller: "c".into(),
        params,
        // Fitness = score for a settling objective: the test's function is the fitness.
        objective: Objective::SettleP95(auvmc::channels::ErrorChannel::Rho),
        samples: 1,
        validate: 1,
        budget: 0,
        population,
    }
}

fn param(key: &str, from: f64, to: f64, log: bool) -> TuneParam {
    TuneParam {
        key: key.into(),
        from,
        to,
        log,
    }
}

fn judged(score: f64) -> Judged {
    Judged {
        objective: score,
        score,
        n_fail: 0,
        n: 1,
    }
}

#[test]
fn the_search_finds_the_optimum_of_a_quadratic() {
    // In the logarithm of a log-scale gain and on a linear one: the minimum of
    // (ln a - ln 3.7)^2 + 4 (b - 0.25)^2 + (ln a - ln 3.7)(b - 0.25) is at a = 3.7, b = 0.25 (a
    // positive-definite quadratic form), inside the box [0.5, 20] x [-1, 1].
    let s = spec(
        vec![param("a", 0.5, 20.0, true), param("b", -1.0, 1.0, false)],
        8,
    );
    let f = |v: &[f64]| {
        let (x, y) = (v[0].ln() - 3.7f64.ln(), v[1] - 0.25);
        x * x + 4.0 * y * y + x * y
    };
    let res = search(
        &s,
        11,
        800,
        |vals| Ok(vals.iter().map(|v| judged(f(v))).collect()),
        |_| Ok(()),
    )
    .unwrap();
    let best = &res.rows[res.best].values;
    assert!((best[0] / 3.7 - 1.0).abs() < 1e-3, "{best:?}");
    assert!((best[1] - 0.25).abs() < 1e-3, "{best:?}");
    assert_eq!(res.rows.len(), 800);
    // The best row is the smallest fitness, the first on a tie.
    let min = res
        .rows
        .iter()
        .map(|r| r.score)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(res.rows[res.best].score, min);
    assert!(res.rows[..res.best].iter().all(|r| r.score > min));
    // An optimum on the edge of the box: the search ends on the edge, at its value exactly.
    let s = spec(vec![param("k", 0.5, 20.0, true)], 6);
    let res = search(
        &s,
        3,
        200,
        |vals| Ok(vals.iter().map(|v| judged((v[0] - 40.0).powi(2))).collect()),
        |_| Ok(()),
    )
    .unwrap();
    assert_eq!(res.rows[res.best].values, vec![20.0]);
}

#[test]
fn the_search_is_a_function_of_its_seed_and_records_every_generation() {
    let s = spec(
        vec![param("a", 1.0, 2.0, false), param("b", 0.1, 10.0, true)],
        5,
    );
    let f = |vals: &[Vec<f64>]| -> anyhow::Result<Vec<Judged>> {
        Ok(vals
            .iter()
            .map(|v| judged((v[0] - 1.3).abs() + v[1].ln().abs()))
            .collect())
    };
    let mut seen = Vec::new();
    let a = search(&s, 5, 23, f, |rows| {
        seen.push(rows.len());
        Ok(())
    })
    .unwrap();
    let b = search(&s, 5, 23, f, |_| Ok(())).unwrap();
    let c = search(&s, 6, 23, f, |_| Ok(())).unwrap();
    assert_eq!(a, b);
    assert_ne!(a.rows, c.rows);
    // Generations of the population, the last one cut to the budget.
    assert_eq!(seen, vec![5, 5, 5, 5, 3]);
    assert!(a
        .rows
        .iter()
        .all(|r| (1.0..=2.0).contains(&r.values[0]) && (0.1..=10.0).contains(&r.values[1])));
}

#[test]
fn fitness_ranks_the_failure_count_first_then_the_graded_score() {
    // Real outcomes of quick.toml's tblf: the graded score lies in [0, 1) whenever one run
    // passes, so one more failing run always ranks a candidate lower, whatever the scores.
    let study = auvmc::study::load_study(Path::new("studies/quick.toml")).unwrap();
    let sampler = study.sampler();
    let inst: Vec<_> = (0..24).map(|i| sampler.draw(&study, i).instance).collect();
    let res = auvmc::backend::Backend::run(
        &CpuBackend::new(Precision::F64),
        &study.setup(0),
        &inst,
        &[],
    )
    .unwrap()
    .outcomes;
    let scale = auvmc::rare::score::Scale::of(&study);
    let obj = Objective::Probability(auvmc::study::tune::Event::BreachOrDiverge);
    let all = judge(&res, obj, &scale);
    assert!(all.n_fail > 0 && all.n_fail < 24, "{all:?}");
    assert!((0.0..1.0).contains(&all.score), "{all:?}");
    assert_eq!(all.objective, all.n_fail as f64 / 24.0);
    // Drop one failing and one passing run: the subsets differ by one failure exactly.
    let fail = res.iter().position(obj_fails).unwrap();
    let pass = res.iter().position(|o| !obj_fails(o)).unwrap();
    let without = |k: usize| -> Vec<_> {
        res.iter()
            .enumerate()
            .filter(|(i, _)| *i != k)
            .map(|(_, o)| *o)
            .collect()
    };
    let (a, b) = (
        judge(&without(fail), obj, &scale),
        judge(&without(pass), obj, &scale),
    );
    assert_eq!(a.n_fail + 1, b.n_fail);
    assert!(a.fitness(obj) < b.fitness(obj), "{a:?} {b:?}");
    // The graded score is the mean of (1 - s) / 2 over the runs.
    let want: f64 = res
        .iter()
        .map(|o| (1.0 - auvmc::rare::score(o, auvmc::rare::Event::BreachOrDiverge, &scale)) / 2.0)
        .sum::<f64>()
        / 24.0;
    assert!((all.score - want).abs() < 1e-15);
}

fn obj_fails(o: &auvmc::sim::Outcome) -> bool {
    auvmc::rare::Event::BreachOrDiverge.fails(o.status)
}

/// quick.toml judged on tblf, with `[tune]` of `tune` appended (and its requirement on tblf).
fn tune_study(dir: &Path, tune: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string("studies/quick.toml")
        .unwrap()
        .replace("controllers = [\"log_blf\"]", "controllers = [\"tblf\"]");
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join("qt.toml");
    std::fs::write(&p, format!("{text}\n[tune]\n{tune}")).unwrap();
    p
}

const TUNE: &str = "controller = \"tblf\"\n\
    params = { \"controller.tblf.rho.k\" = { from = 0.02, to = 2.0, scale = \"log\" }, \"controller.tblf.rho.kc\" = { from = 0.5, to = 8.0, scale = \"log\" } }\n\
    samples = 8\nvalidate = 16\nbudget = 64\npopulation = 4\n";

fn auvmc(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_auvmc"))
        .args(args)
        .env("NODEVICE_SELECT", "1")
        .output()
        .unwrap()
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn a_tune_is_deterministic_across_threads_and_an_interrupt() {
    let dir = temp_dir("tune-det");
    let p = tune_study(&dir, TUNE);
    let ps = p.to_str().unwrap();
    let run = |out: &Path, threads: &str| {
        auvmc(&[
            "tune",
            ps,
            "--out",
            out.to_str().unwrap(),
            "--backend",
            "cpu",
            "--threads",
            threads,
            "--quiet",
        ])
    };
    let (one, two) = (dir.join("one"), dir.join("two"));
    let a = run(&one, "1");
    assert!(
        matches!(a.status.code(), Some(0 | 1)),
        "{}",
        String::from_utf8_lossy(&a.stderr)
    );
    let b = run(&two, "2");
    assert_eq!(a.status.code(), b.status.code());
    for f in [
        "tune.parquet",
        "tuned.toml",
        "validation/samples.parquet",
        "baseline/samples.parquet",
    ] {
        assert!(bytes(&one.join(f)) == bytes(&two.join(f)), "{f} differs");
    }
    // SIGTERM after the first generation: exit 130 with the complete generations on disk; the
    // resumed tune gives the uninterrupted one's bytes.
    let part = dir.join("part");
    let mut child = Command::new(env!("CARGO_BIN_EXE_auvmc"))
        .args([
            "tune",
            ps,
            "--out",
            part.to_str().unwrap(),
            "--backend",
            "cpu",
            "--threads",
            "1",
            "--quiet",
        ])
        .env("NODEVICE_SELECT", "1")
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !part.join("tune.parquet").exists() {
        if let Some(st) = child.try_wait().unwrap() {
            panic!("the tune ended ({st}) before it could be interrupted");
        }
        assert!(t0.elapsed().as_secs() < 120, "no generation in 120 s");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    let st = child.wait().unwrap();
    assert_eq!(st.code(), Some(130), "SIGTERM must stop a tune with 130");
    assert!(!part.join("tune.json").exists());
    let rows = auvmc::output::read_parquet(&part.join("tune.parquet"))
        .unwrap()
        .height();
    assert!(
        rows > 0 && rows < 64 && rows.is_multiple_of(4),
        "{rows} rows: whole generations"
    );
    let r = auvmc(&[
        "tune",
        ps,
        "--resume",
        part.to_str().unwrap(),
        "--backend",
        "cpu",
        "--quiet",
    ]);
    assert_eq!(
        r.status.code(),
        a.status.code(),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(bytes(&one.join("tune.parquet")) == bytes(&part.join("tune.parquet")));
    // The same study (its header comment names the file it was resolved from).
    let body = |p: &Path| -> Vec<String> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(str::to_string)
            .collect()
    };
    assert!(body(&one.join("tuned.toml")) == body(&part.join("tuned.toml")));
    // The tuned study is a study auvmc runs as is, with the best values written in.
    let v = auvmc(&["validate", part.join("tuned.toml").to_str().unwrap()]);
    assert_eq!(
        v.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&v.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&bytes(&part.join("tune.json"))).unwrap();
    let k = json["best_values"]["controller.tblf.rho.k"]
        .as_f64()
        .unwrap();
    let tuned: toml::Table = std::fs::read_to_string(part.join("tuned.toml"))
        .unwrap()
        .parse()
        .unwrap();
    let written = tuned["controller"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"].as_str() == Some("tblf"))
        .unwrap()["rho"]["k"]
        .as_float()
        .unwrap();
    assert_eq!(written, k);
    assert!(!tuned.contains_key("tune"));
    // A resume of another study is refused (exit 2).
    let other = tune_study(&dir, &TUNE.replace("samples = 8", "samples = 9"));
    let r = auvmc(&[
        "tune",
        other.to_str().unwrap(),
        "--resume",
        part.to_str().unwrap(),
        "--backend",
        "cpu",
        "--quiet",
    ]);
    assert_eq!(
        r.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_verdict_is_the_validation_runs_not_the_training_sets() {
    // One training sample (sample 0, the nominal instance, which tblf flies through): every
    // candidate has no failure in training. The 64 fresh samples fail the requirement
    // (P(breach or diverge) < 0.2 on tblf): the tune exits 1.
    let dir = temp_dir("tune-verdict");
    let p = tune_study(
        &dir,
        &TUNE
            .replace("samples = 8", "samples = 1")
            .replace("validate = 16", "validate = 64")
            .replace("budget = 64", "budget = 8"),
    );
    let out = dir.join("o");
    let r = auvmc(&[
        "tune",
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--backend",
        "cpu",
        "--quiet",
    ]);
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert_eq!(
        r.status.code(),
        Some(1),
        "{stdout}\n{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&bytes(&out.join("tune.json"))).unwrap();
    assert_eq!(json["training"]["value"], 0.0);
    assert_eq!(json["training"]["n"], 1);
    assert_eq!(json["verdict"], "fail");
    assert!(json["validation"]["estimate"]["value"].as_f64().unwrap() > 0.0);
    assert!(json["train_minus_validation"].as_f64().unwrap() < 0.0);
    assert!(
        stdout.contains("requirements on the validation run: fail"),
        "{stdout}"
    );
    // The validation run is an ordinary run directory of the tuned controller alone.
    let v = auvmc::output::load(&out.join("validation")).unwrap();
    assert_eq!(v.controllers, vec!["tblf".to_string()]);
    assert_eq!(v.study.samples, 64);
    assert_eq!(v.study.seed, 8);
    // Its report has the tune's sections, then the validation run's.
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let (t, o) = (
        html.find("id=\"tune\"").unwrap(),
        html.find("id=\"overview\"").unwrap(),
    );
    assert!(t < o);
    assert!(html.contains("data-plot=\"tune-objective\""));
    // `auvmc report` makes the same page again from the files.
    let again = auvmc(&["report", out.to_str().unwrap()]);
    assert_eq!(again.status.code(), Some(0));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn gpu_candidates_agree_with_cpu_f32() {
    let Some(gpu) = crate::gpu::gpu() else { return };
    let dir = temp_dir("tune-gpu");
    let p = tune_study(&dir, TUNE);
    let study = auvmc::study::load_study(&p).unwrap();
    let spec = study.tune.clone().unwrap();
    let values = vec![vec![0.1, 2.0], vec![0.03, 7.0], vec![1.5, 0.6]];
    let cpu = CpuBackend::new(Precision::F32);
    let a = judge_generation(&study, &spec, &values, &mut Engine::new(gpu, true)).unwrap();
    let b = judge_generation(&study, &spec, &values, &mut Engine::new(&cpu, true)).unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((x.n_fail, x.n), (y.n_fail, y.n), "{a:?}\n{b:?}");
        assert!((x.score - y.score).abs() < 1e-3, "{a:?}\n{b:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_tune_input_exits_2_at_its_place_with_a_hint() {
    let dir = temp_dir("tune-bad");
    let k = "\"controller.tblf.rho.k\"";
    let cases: Vec<(String, &str, &str)> = vec![
        (
            TUNE.replace("controller.tblf.rho.kc", "controller.tblf.rho.kx"),
            "not a numeric key",
            "did you mean",
        ),
        (
            TUNE.replace(k, "\"vehicle.m11\""),
            "also drawn in [uncertainty]",
            "remove `vehicle.m11`",
        ),
        (
            TUNE.replace("from = 0.02, to = 2.0", "from = 2.0, to = 0.02"),
            "is not below",
            "smaller end",
        ),
        (
            TUNE.replace(
                "from = 0.02, to = 2.0, scale = \"log\"",
                "from = 0.0, to = 2.0, scale = \"log\"",
            ),
            "reaches or crosses zero",
            "log scale needs both ends > 0",
        ),
        (
            TUNE.replace("controller = \"tblf\"", "controller = \"tbfl\""),
            "not a controller of this study",
            "did you mean `tblf`",
        ),
        (
            TUNE.replace("budget = 64", "budget = 0"),
            "the budget must be",
            "hint",
        ),
        (
            TUNE.replace("samples = 8", "samples = 0"),
            "the training samples must be",
            "hint",
        ),
        (
            TUNE.replace("validate = 16", "validate = 5"),
            "cannot show P(breach or diverge) < 0.2 at 95% confidence with fewer than 14 samples",
            "validate = 14 or more",
        ),
        (
            format!("{TUNE}budgit = 3\n"),
            "unknown key `budgit`",
            "did you mean `budget`",
        ),
        (
            format!("{TUNE}objective = \"p_breach\"\n"),
            "not one auvmc knows",
            "did you mean `p_breach_or_diverge`",
        ),
    ];
    for (i, (tune, msg, hint)) in cases.iter().enumerate() {
        let sub = dir.join(format!("c{i}"));
        std::fs::create_dir_all(&sub).unwrap();
        let p = tune_study(&sub, tune);
        let r = auvmc(&["validate", p.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "case {i}: {err}");
        assert!(err.contains(msg), "case {i}: {err}");
        assert!(err.contains(hint), "case {i}: {err}");
        // file:line:col inside the [tune] table (after quick.toml's 41 lines).
        let at = err.split("qt.toml:").nth(1).unwrap_or_default();
        let line: usize = at.split(':').next().unwrap_or("0").parse().unwrap_or(0);
        assert!(line > 41, "case {i}: no line in the [tune] table: {err}");
    }
    // The tune command refuses a study without [tune], and --budget 0.
    let plain = auvmc(&[
        "tune",
        "studies/quick.toml",
        "--out",
        dir.join("x").to_str().unwrap(),
    ]);
    assert_eq!(plain.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&plain.stderr).contains("no [tune] table"));
    let p = tune_study(&dir, TUNE);
    let zero = auvmc(&[
        "tune",
        p.to_str().unwrap(),
        "--budget",
        "0",
        "--out",
        dir.join("y").to_str().unwrap(),
    ]);
    assert_eq!(zero.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_validation_size_is_the_fewest_runs_that_can_pass() {
    // `validation_needed`'s closed form against the verdict's own limit: with no failure in n
    // runs the one-sided upper Clopper-Pearson limit (the two-sided interval at 2c - 1) is below
    // p at the n it gives and not one run earlier.
    for (p, c) in [
        (0.2, 0.95),
        (0.05, 0.95),
        (0.01, 0.95),
        (0.01, 0.99),
        (0.001, 0.9),
        (0.3, 0.8),
    ] {
        let r = auvmc::study::Requirements {
            confidence: c,
            max_p_leave_funnel: None,
            max_p_breach_or_diverge: Some(p),
            max_settling_p95_s: [None; 3],
            max_settling_p95_bound_s: [None; 3],
            max_iae_p95: [None; 3],
            max_peak_input_p95: [None; 3],
            controllers: Vec::new(),
            sequential: false,
        };
        let (n, _) = auvmc::study::tune::validation_needed(&r).unwrap();
        let upper = |n: u64| auvmc::stats::clopper_pearson(0, n, 2.0 * c - 1.0).1;
        assert!(upper(n) < p, "p {p} c {c}: n = {n}, upper {}", upper(n));
        assert!(
            upper(n - 1) >= p,
            "p {p} c {c}: n - 1 = {} already passes",
            n - 1
        );
    }
}

#[test]
fn a_law_files_parameters_are_tuned_like_any_key_and_run_json_has_its_hash() {
    // studies/custom.toml's pd_ff law file: its surge pole `w_u` tuned on P(leave funnel) (the
    // key `controller.pd_ff.params.w_u`, within the parameter's declared range); the validation
    // run's run.json records the SHA-256 of the law text that ran, the text the resolved study
    // holds.
    use sha2::Digest;
    let dir = temp_dir("tune-law");
    std::fs::create_dir_all(dir.join("laws")).unwrap();
    for f in ["pd_ff.law", "tblf.law"] {
        std::fs::copy(format!("studies/laws/{f}"), dir.join("laws").join(f)).unwrap();
    }
    let text = std::fs::read_to_string("studies/custom.toml")
        .unwrap()
        .replace("samples = 300", "samples = 8")
        .replace("horizon_s = 60.0", "horizon_s = 10.0");
    let p = dir.join("custom.toml");
    std::fs::write(
        &p,
        format!(
            "{text}\n[tune]\ncontroller = \"pd_ff\"\nobjective = \"p_leave_funnel\"\nsamples = 4\nvalidate = 8\nbudget = 8\npopulation = 4\n\n[tune.params]\n\"controller.pd_ff.params.w_u\" = {{ from = 0.1, to = 10.0, scale = \"log\" }}\n"
        ),
    )
    .unwrap();
    // A range beyond the parameter's declared one is refused at its place.
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        std::fs::read_to_string(&p)
            .unwrap()
            .replace("from = 0.1, to = 10.0", "from = 0.1, to = 30.0"),
    )
    .unwrap();
    let r = auvmc(&["validate", bad.to_str().unwrap()]);
    assert_eq!(
        r.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let out = dir.join("o");
    let r = auvmc(&[
        "tune",
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--backend",
        "cpu",
        "--quiet",
    ]);
    assert!(
        matches!(r.status.code(), Some(0 | 1)),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let rows = auvmc::output::tune::read_rows(
        &out.join("tune.parquet"),
        &["controller.pd_ff.params.w_u".to_string()],
    )
    .unwrap();
    assert_eq!(rows.len(), 8);
    assert!(rows.iter().all(|r| (0.1..=10.0).contains(&r.values[0])));
    // Different gains, different runs: the search moved the law's parameter for real.
    assert!(rows.iter().any(|r| r.score != rows[0].score), "{rows:?}");
    let meta: serde_json::Value =
        serde_json::from_slice(&bytes(&out.join("validation/run.json"))).unwrap();
    let law = std::fs::read_to_string(dir.join("laws/pd_ff.law")).unwrap();
    let want: String = sha2::Sha256::digest(law.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(meta["law_sha256"]["pd_ff"], want.as_str(), "{meta}");
    std::fs::remove_dir_all(&dir).unwrap();
}
