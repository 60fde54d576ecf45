//! Sweeps (`[sweep]`): common random numbers at every point, a key whose effect is known, a 2-D
//! grid, resume of an interrupted sweep, shards merged, and bad input refused at its line and
//! column.

use auvmc::analysis::run::RunOptions;
use auvmc::analysis::sweep::{point_dir, run_sweep};
use auvmc::backend::cpu::{CpuBackend, Precision};
use auvmc::backend::{Backend, BackendError, BatchResult, TraceRequest};
use auvmc::output::read_parquet;
use auvmc::output::sweep::Holds;
use auvmc::sim::{Instance, Setup};
use auvmc::study::{parse_study, ErrorKind, Study};
use polars::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

/// Two controllers, two uncertain quantities, 8 samples of 4 s: a point runs in well under a
/// second. `backstepping` (a quadratic Lyapunov function, no barrier) does not use the funnel, so
/// the funnel only judges its runs.
const BASE: &str = r#"
[study]
name = "sweep-test"
seed = 3
samples = 8
horizon_s = 4.0
dt_s = 0.01

[[controller]]
preset = "tblf"

[[controller]]
preset = "backstepping"

[uncertainty]
"vehicle.m11" = { dist = "uniform_pct", pct = 20 }
"initial.x" = { dist = "normal", std = 0.5 }

[requirements]
max_p_leave_funnel = 0.5
"#;

fn study(sweep: &str) -> Study {
    parse_study(&format!("{BASE}\n[sweep]\n{sweep}\n"), "sweep-test.toml")
        .unwrap_or_else(|e| panic!("{e}"))
}

fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "auvmc-sweep-{tag}-{}-{}",
        std::process::id(),
        auvmc::output::utc_stamp()
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn cpu() -> CpuBackend {
    CpuBackend::new(Precision::F64)
}

fn run(study: &Study, dir: &Path) -> auvmc::analysis::sweep::SweepResult {
    let res = run_sweep(
        study,
        &cpu(),
        &RunOptions {
            out: Some(dir.to_path_buf()),
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e:#}"));
    assert!(!res.interrupted);
    res
}

fn f64s(df: &DataFrame, name: &str) -> Vec<f64> {
    df.column(name)
        .unwrap()
        .cast(&DataType::Float64)
        .unwrap()
        .f64()
        .unwrap()
        .iter()
        .map(|v| v.unwrap_or(f64::NAN))
        .collect()
}

fn strs(df: &DataFrame, name: &str) -> Vec<String> {
    df.column(name)
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|v| v.unwrap_or_default().to_string())
        .collect()
}

const RATES: &str = r#""funnel.rho.rate" = [0.01, 0.1, 0.3, 1.0]"#;

#[test]
fn every_point_runs_the_same_draws_and_a_faster_funnel_fails_more_runs() {
    let s = study(RATES);
    let dir = temp("rate");
    let res = run(&s, &dir);
    assert_eq!(res.requirements.len(), 4);
    // Common random numbers: every point's samples carry the same quantity values (q: columns).
    let samples: Vec<DataFrame> = (0..4)
        .map(|k| read_parquet(&point_dir(&dir, k).join("samples.parquet")).unwrap())
        .collect();
    let qcols: Vec<String> = samples[0]
        .get_column_names()
        .iter()
        .filter(|c| c.starts_with("q:"))
        .map(|c| c.to_string())
        .collect();
    assert_eq!(qcols.len(), 2, "{qcols:?}");
    for df in &samples[1..] {
        for c in qcols
            .iter()
            .map(String::as_str)
            .chain(["sample", "controller"])
        {
            assert!(
                df.column(c)
                    .unwrap()
                    .equals_missing(samples[0].column(c).unwrap()),
                "column {c} differs between points"
            );
        }
    }
    // The swept value is the one each point ran with.
    for (k, rate) in [0.01, 0.1, 0.3, 1.0].into_iter().enumerate() {
        let ps = auvmc::output::read::load_run_study(&point_dir(&dir, k)).unwrap();
        assert_eq!(ps.funnels.channels[0].rate, rate);
        assert!(ps.sweep.is_none());
    }
    // backstepping ignores the funnel, so its trajectories are the same at every point and a
    // faster-decaying funnel (narrower at every t > 0) can only add violations: the runs that
    // stay inside at a larger rate stay inside at every smaller one.
    let ok_set = |df: &DataFrame| -> Vec<bool> {
        let c = strs(df, "controller");
        let st = strs(df, "status");
        c.iter()
            .zip(&st)
            .filter(|(c, _)| *c == "backstepping")
            .map(|(_, s)| s == "ok")
            .collect()
    };
    let sets: Vec<Vec<bool>> = samples.iter().map(ok_set).collect();
    for w in sets.windows(2) {
        for (inside_fast, inside_slow) in w[1].iter().zip(&w[0]) {
            assert!(!inside_fast || *inside_slow, "{sets:?}");
        }
    }
    let n_ok: Vec<usize> = sets
        .iter()
        .map(|s| s.iter().filter(|&&x| x).count())
        .collect();
    assert!(n_ok[0] > n_ok[3], "the sweep shows no effect: {n_ok:?}");
    // sweep.parquet: counts and Clopper-Pearson intervals recomputed from the points' samples.
    let t = read_parquet(&dir.join("sweep.parquet")).unwrap();
    assert_eq!(t.height(), 8);
    let ctrl = strs(&t, "controller");
    let (p, lo, hi, n, nok) = (
        f64s(&t, "p_leave_funnel"),
        f64s(&t, "p_leave_funnel_lo"),
        f64s(&t, "p_leave_funnel_hi"),
        f64s(&t, "n"),
        f64s(&t, "n_ok"),
    );
    let x = f64s(&t, "funnel.rho.rate");
    let point = f64s(&t, "point");
    let (m05, m50) = (f64s(&t, "margin_p05"), f64s(&t, "margin_p50"));
    for i in 0..t.height() {
        let k = point[i] as usize;
        assert_eq!(x[i], [0.01, 0.1, 0.3, 1.0][k]);
        // The margin quantiles, from the point's own samples.
        let pc = strs(&samples[k], "controller");
        let mut m: Vec<f64> = f64s(&samples[k], "margin")
            .into_iter()
            .zip(&pc)
            .filter(|(_, c)| **c == ctrl[i])
            .map(|(v, _)| v)
            .collect();
        m.sort_by(f64::total_cmp);
        assert_eq!(m05[i], auvmc::stats::quantile_linear(&m, 0.05));
        assert_eq!(m50[i], auvmc::stats::quantile_linear(&m, 0.5));
        if ctrl[i] == "backstepping" {
            assert_eq!(nok[i] as usize, n_ok[k]);
            let left = 8 - n_ok[k] as u64;
            assert_eq!(n[i], 8.0);
            assert!((p[i] - left as f64 / 8.0).abs() < 1e-15);
            let (l, h) = auvmc::stats::intervals::clopper_pearson(left, 8, 0.95);
            assert!((lo[i] - l).abs() < 1e-12 && (hi[i] - h).abs() < 1e-12);
        }
    }
    // Where the requirement holds for backstepping: from the points' own checks.
    let d = auvmc::analysis::sweep::load(&dir).unwrap();
    let pass: Vec<bool> = (0..4)
        .map(|k| {
            d.checks[k]
                .iter()
                .find(|c| c.controller == "backstepping")
                .unwrap()
                .pass
        })
        .collect();
    let th = auvmc::output::sweep::thresholds(&d);
    let (_, _, h) = th
        .iter()
        .find(|(c, id, _)| c == "backstepping" && id == "max_p_leave_funnel")
        .unwrap();
    assert_eq!(
        *h,
        auvmc::output::sweep::where_holds(&[0.01, 0.1, 0.3, 1.0], &pass)
    );
    assert!(
        !matches!(h, Holds::NotMonotone { .. }),
        "a monotone effect gave {h:?}"
    );
    // The verdict: a requirement that fails at some point fails the sweep.
    assert_eq!(
        res.verdict().passed(),
        Some(d.checks.concat().iter().all(|c| c.pass))
    );
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(html.contains("data-plot=\"sweep-p_leave_funnel\""));
    assert!(html.contains("Where each requirement holds"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_two_key_sweep_runs_the_grid_and_draws_heat_maps() {
    let s = study(
        "\"funnel.rho.rate\" = [0.01, 1.0]\n\"funnel.rho.beta_inf\" = { from = 1.25, to = 4.0, steps = 2 }",
    );
    let dir = temp("grid");
    run(&s, &dir);
    let t = read_parquet(&dir.join("sweep.parquet")).unwrap();
    assert_eq!(t.height(), 8);
    let (rate, beta, point) = (
        f64s(&t, "funnel.rho.rate"),
        f64s(&t, "funnel.rho.beta_inf"),
        f64s(&t, "point"),
    );
    // The first key varies slowest.
    let want = [(0.01, 1.25), (0.01, 4.0), (1.0, 1.25), (1.0, 4.0)];
    for i in 0..t.height() {
        let k = point[i] as usize;
        assert_eq!((rate[i], beta[i]), want[k]);
        let ps = auvmc::output::read::load_run_study(&point_dir(&dir, k)).unwrap();
        assert_eq!(
            (ps.funnels.channels[0].rate, ps.funnels.channels[0].beta_inf),
            want[k]
        );
    }
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    for c in ["tblf", "backstepping"] {
        assert!(
            html.contains(&format!("data-plot=\"sweep-heat-{c}-p_leave_funnel\"")),
            "no heat map for {c}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The CPU path, setting `flag` once `limit` batches have run (an interrupt mid-sweep).
struct StopAfter {
    inner: CpuBackend,
    calls: AtomicUsize,
    limit: usize,
    flag: Arc<AtomicBool>,
}

impl Backend for StopAfter {
    fn name(&self) -> &'static str {
        "stop-after"
    }
    fn device(&self) -> String {
        self.inner.device()
    }
    fn run(
        &self,
        setup: &Setup<f64>,
        instances: &[Instance<f64>],
        traces: &[TraceRequest],
    ) -> Result<BatchResult, BackendError> {
        let r = self.inner.run(setup, instances, traces);
        if self.calls.fetch_add(1, Ordering::SeqCst) + 1 >= self.limit {
            self.flag.store(true, Ordering::SeqCst);
        }
        r
    }
}

#[test]
fn an_interrupted_or_sharded_sweep_ends_in_the_same_table() {
    let s = study(r#""funnel.rho.rate" = [0.01, 0.3, 1.0]"#);
    let full = temp("full");
    run(&s, &full);
    // Batches of 4 samples: a point is 2 batches x 2 controllers = 4 backend calls. Stop after 6:
    // point 0 complete, point 1 with one batch saved, point 2 not started.
    let part = temp("part");
    let flag = Arc::new(AtomicBool::new(false));
    let stopper = StopAfter {
        inner: cpu(),
        calls: AtomicUsize::new(0),
        limit: 6,
        flag: flag.clone(),
    };
    let opts = RunOptions {
        out: Some(part.clone()),
        batch_size: 4,
        interrupt: flag.clone(),
        ..Default::default()
    };
    let res = run_sweep(&s, &stopper, &opts).unwrap();
    assert!(res.interrupted);
    assert_eq!(res.points_done, 1);
    assert!(!point_dir(&part, 2).exists());
    let meta = auvmc::analysis::sweep::SweepMeta::read(&part).unwrap();
    assert_eq!(meta.status, auvmc::output::meta::RunStatus::Interrupted);
    let point0 = std::fs::read(point_dir(&part, 0).join("run.json")).unwrap();
    // Resume: the saved study is the same; point 0 is kept as it is, the rest is computed.
    let again =
        auvmc::analysis::run::resume_study(&part, &s, Path::new("sweep-test.toml")).unwrap();
    flag.store(false, Ordering::SeqCst);
    let res = run_sweep(
        &again,
        &cpu(),
        &RunOptions {
            resume: Some(part.clone()),
            batch_size: 4,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(!res.interrupted);
    assert_eq!(
        std::fs::read(point_dir(&part, 0).join("run.json")).unwrap(),
        point0,
        "a complete point was run again"
    );
    let a = read_parquet(&full.join("sweep.parquet")).unwrap();
    let b = read_parquet(&part.join("sweep.parquet")).unwrap();
    assert!(a.equals_missing(&b), "{a}\n{b}");
    // Another sweep is not resumed into this directory.
    let other = study(r#""funnel.rho.rate" = [0.01, 0.3, 2.0]"#);
    assert!(auvmc::analysis::run::resume_study(&part, &other, Path::new("x.toml")).is_err());
    // Shards of the same sweep (--shard K/M at every point), merged: the unsharded table.
    let shards: Vec<PathBuf> = (0..2)
        .map(|k| {
            let d = temp(&format!("shard{k}"));
            let res = run_sweep(
                &s,
                &cpu(),
                &RunOptions {
                    out: Some(d.clone()),
                    shard: Some(auvmc::output::shard::Shard::new(k, 2).unwrap()),
                    ..Default::default()
                },
            )
            .unwrap();
            assert_eq!(res.shard.map(|x| x.index), Some(k));
            assert!(!d.join("sweep.parquet").exists());
            d
        })
        .collect();
    let lone = auvmc::analysis::sweep::merge_sweep(&temp("lone"), &shards[..1], Vec::new(), &cpu());
    assert!(lone.is_err(), "a merge of one shard of two was accepted");
    let merged = temp("merged");
    let res = auvmc::analysis::sweep::merge_sweep(&merged, &shards, Vec::new(), &cpu()).unwrap();
    assert_eq!(res.requirements.len(), 3);
    let m = read_parquet(&merged.join("sweep.parquet")).unwrap();
    assert!(a.equals_missing(&m), "{a}\n{m}");
    for d in shards.iter().chain([&merged]) {
        std::fs::remove_dir_all(d).unwrap();
    }
    std::fs::remove_dir_all(&full).unwrap();
    std::fs::remove_dir_all(&part).unwrap();
}

/// The error of `sweep` in BASE's [sweep]: its line (1-based, in the file), kind, message, hint.
fn bad(sweep: &str) -> (usize, ErrorKind, String, String) {
    let text = format!("{BASE}\n[sweep]\n{sweep}\n");
    let e = parse_study(&text, "bad.toml").expect_err(sweep);
    let sweep_line = text.lines().position(|l| l == "[sweep]").unwrap() + 1;
    assert!(e.line().is_some() && e.column().is_some(), "{e}");
    (
        e.line().unwrap() - sweep_line,
        e.kind(),
        e.message().to_string(),
        e.hint().unwrap_or_default().to_string(),
    )
}

#[test]
fn bad_sweeps_are_refused_at_their_key_with_a_hint() {
    // A key the study does not have: did you mean.
    let (line, kind, msg, hint) = bad(r#""funnel.rho.beta_in" = [1.0, 2.0]"#);
    assert_eq!((line, kind), (1, ErrorKind::UnknownKey), "{msg}");
    assert!(hint.contains("funnel.rho.beta_inf"), "{hint}");
    // A key drawn in [uncertainty].
    let (line, _, msg, hint) = bad(r#""vehicle.m11" = [20.0, 30.0]"#);
    assert_eq!(line, 1);
    assert!(msg.contains("also drawn in [uncertainty]"), "{msg}");
    assert!(hint.contains("remove"), "{hint}");
    // A log range through zero, at the offending end.
    let (line, kind, msg, _) = bad(
        "\"funnel.rho.rate\" = [0.1, 0.2]\n\"funnel.rho.beta_inf\" = { from = 0.0, to = 2.0, steps = 3, scale = \"log\" }",
    );
    assert_eq!((line, kind), (2, ErrorKind::Invalid));
    assert!(msg.contains("zero"), "{msg}");
    // steps < 2.
    let (_, _, msg, _) = bad(r#""funnel.rho.rate" = { from = 0.1, to = 1.0, steps = 1 }"#);
    assert!(msg.contains("steps = 1"), "{msg}");
    // A single value, a repeated value.
    assert!(bad(r#""funnel.rho.rate" = [0.1]"#).2.contains("2 to"));
    assert_eq!(
        bad(r#""funnel.rho.rate" = [0.1, 0.1]"#).1,
        ErrorKind::Duplicate
    );
    // Three keys.
    let (line, _, msg, _) = bad(
        "\"funnel.rho.rate\" = [0.1, 0.2]\n\"funnel.rho.beta_inf\" = [1.0, 2.0]\n\"funnel.psi.rate\" = [0.1, 0.2]",
    );
    assert_eq!(line, 3);
    assert!(msg.contains("at most 2"), "{msg}");
    // A misspelt range key and scale.
    assert!(
        bad(r#""funnel.rho.rate" = { from = 0.1, to = 1.0, step = 3 }"#)
            .3
            .contains("steps")
    );
    assert!(
        bad(r#""funnel.rho.rate" = { from = 0.1, to = 1.0, steps = 3, scale = "lin" }"#)
            .3
            .contains("linear")
    );
    // Keys that change no run, or break the common random numbers.
    assert!(bad(r#""study.seed" = [1, 2]"#).3.contains("same draws"));
    assert!(bad(r#""requirements.max_p_leave_funnel" = [0.1, 0.2]"#)
        .2
        .contains("cannot be swept"));
    // A value the study itself refuses, at the key, with the study's own message.
    let (line, kind, msg, _) = bad(r#""study.dt_s" = [0.01, -0.01]"#);
    assert_eq!((line, kind), (1, ErrorKind::Invalid));
    assert!(msg.contains("-0.01"), "{msg}");
    // A sea key of a study without that table.
    assert!(bad(r#""actuators.tau_u.max" = [10.0, 20.0]"#)
        .3
        .contains("no [actuators]"));
}

#[test]
fn a_sweep_round_trips_through_the_resolved_file_in_its_axis_order() {
    let s = study(
        "\"funnel.rho.rate\" = { from = 0.01, to = 1.0, steps = 3, scale = \"log\" }\n\"controller.tblf.rho.k\" = [1.0, 2.0]",
    );
    let text = s.resolved_toml();
    let back = parse_study(&text, "sweep-test.toml").unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(back, s);
    let sw = back.sweep.unwrap();
    assert_eq!(sw.axes[0].key, "funnel.rho.rate");
    assert!(sw.axes[0].log);
    assert_eq!(sw.axes[1].key, "controller.tblf.rho.k");
    // A controller gain, addressed by the controller's name, reaches that controller only.
    let p = auvmc::study::sweep::point_study(&s, &sw.point(1)).unwrap();
    assert_eq!(p.controllers[0].controller.channels[0].k, 2.0);
    assert_eq!(
        p.controllers[1].controller.channels[0].k,
        s.controllers[1].controller.channels[0].k
    );
}

/// `[requirements] sequential = true` in a sweep: every point runs under its own gate (its
/// `gate.json`), stops once its probability requirements are decided, and the sweep's table and
/// verdict carry the gate's decisions: a harsh funnel fails after a few batches, a lax one
/// passes, and neither runs all 400 samples. The rows a point ran are the first of the fixed
/// plan's draws (common random numbers: the same samples as without the gate).
#[test]
fn a_sequential_sweep_decides_every_point_with_its_own_gate() {
    let text = BASE
        .replace("samples = 8", "samples = 400")
        .replace("horizon_s = 4.0", "horizon_s = 2.0")
        .replace(
            "max_p_leave_funnel = 0.5",
            "max_p_leave_funnel = 0.5\nsequential = true",
        );
    let study = parse_study(
        &format!("{text}\n[sweep]\n\"funnel.rho.rate\" = [0.001, 30.0]\n"),
        "sweep-test.toml",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let dir = temp("sequential");
    let res = run_sweep(
        &study,
        &cpu(),
        &RunOptions {
            out: Some(dir.clone()),
            batch_size: 8,
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e:#}"));
    assert!(!res.interrupted);
    let table = read_parquet(&dir.join("sweep.parquet")).unwrap();
    let pass = table.column("requirements_pass").unwrap().bool().unwrap();
    let n = f64s(&table, "n");
    let ctrl = strs(&table, "controller");
    let point = f64s(&table, "point");
    let mut decisions = Vec::new();
    for k in 0..2 {
        let pd = point_dir(&dir, k);
        let gate: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(pd.join("gate.json")).unwrap()).unwrap();
        let samples = read_parquet(&pd.join("samples.parquet")).unwrap();
        for t in gate["tracked"].as_array().unwrap() {
            let c = t["controller"].as_str().unwrap();
            let decision = t["decision"].as_str().unwrap().to_string();
            let runs = t["runs"].as_u64().unwrap();
            assert_ne!(decision, "undecided", "point {k} {c}");
            assert!(runs < 400 && runs % 8 == 0, "point {k} {c}: {runs} runs");
            let row = (0..table.height())
                .find(|&i| point[i] == k as f64 && ctrl[i] == c)
                .unwrap();
            assert_eq!(
                n[row], runs as f64,
                "point {k} {c}: the table's n is the gate's runs"
            );
            assert_eq!(pass.get(row), Some(decision == "pass"), "point {k} {c}");
            decisions.push(decision);
        }
        // The samples a point ran are 0, 1, 2, ...: the head of the fixed plan.
        let s = f64s(&samples, "sample");
        let mut ids: Vec<u32> = s.iter().map(|&x| x as u32).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids, (0..ids.len() as u32).collect::<Vec<_>>(), "point {k}");
    }
    // The lax funnel (point 0) passes and the harsh one (point 1) fails, for both controllers.
    assert_eq!(decisions, ["pass", "pass", "fail", "fail"]);
    assert!(!res.verdict().passed().unwrap());
    std::fs::remove_dir_all(&dir).unwrap();
}
