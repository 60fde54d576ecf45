//! Sobol' indices (`auvmc::stats::sobol`): the Saltelli design and Jansen's estimators against
//! functions with known indices (pure arithmetic, no simulation).

use auvmc::stats::sobol::{estimate, jansen, Saltelli};
use std::f64::consts::PI;

/// Outputs of `f` over the design of `n_base` rows.
fn outputs(n_base: u64, d: usize, seed: u64, f: impl Fn(&[f64]) -> f64) -> (Saltelli, Vec<f64>) {
    let s = Saltelli::new(n_base, d, seed).unwrap();
    let y = s.points().iter().map(|u| f(u)).collect();
    (s, y)
}

fn ishigami(u: &[f64]) -> f64 {
    let x: Vec<f64> = u.iter().map(|v| -PI + 2.0 * PI * v).collect();
    let (a, b) = (7.0, 0.1);
    x[0].sin() + a * x[1].sin().powi(2) + b * x[2].powi(4) * x[0].sin()
}

#[test]
fn ishigami_indices_within_0_01_at_2_14() {
    let (s, y) = outputs(1 << 14, 3, 1, ishigami);
    let idx = jansen(&y, s.n_base as usize, 3).unwrap();
    let s1 = [0.3139, 0.4424, 0.0];
    let st = [0.5576, 0.4424, 0.2437];
    for i in 0..3 {
        assert!((idx.s1[i] - s1[i]).abs() < 0.01, "S1[{i}] = {}", idx.s1[i]);
        assert!((idx.st[i] - st[i]).abs() < 0.01, "ST[{i}] = {}", idx.st[i]);
    }
    eprintln!("ishigami S1 {:?} ST {:?}", idx.s1, idx.st);
    // Intervals hold the estimate; the first half agrees to 0.03.
    let est = estimate(&y, s.n_base as usize, 3, 100, 0.95, 3).unwrap();
    for (i, e) in est.iter().enumerate() {
        assert!(e.s1_lo <= e.s1 && e.s1 <= e.s1_hi, "{e:?}");
        assert!(e.st_lo <= e.st && e.st <= e.st_hi, "{e:?}");
        assert!(e.st_hi - e.st_lo < 0.1, "{e:?}");
        assert!((e.s1_half.unwrap() - s1[i]).abs() < 0.03, "{e:?}");
        assert!((e.st_half.unwrap() - st[i]).abs() < 0.03, "{e:?}");
    }
}

#[test]
fn g_function_indices_match_the_closed_form() {
    let a = [0.0, 1.0, 4.5, 9.0, 99.0, 99.0];
    let g = |u: &[f64]| {
        u.iter()
            .zip(a)
            .map(|(x, ai)| ((4.0 * x - 2.0).abs() + ai) / (1.0 + ai))
            .product::<f64>()
    };
    let vi: Vec<f64> = a
        .iter()
        .map(|ai| 1.0 / (3.0 * (1.0 + ai) * (1.0 + ai)))
        .collect();
    let v = vi.iter().map(|x| 1.0 + x).product::<f64>() - 1.0;
    let (s, y) = outputs(1 << 14, 6, 2, g);
    let idx = jansen(&y, s.n_base as usize, 6).unwrap();
    let mut worst: f64 = 0.0;
    for i in 0..6 {
        let s1 = vi[i] / v;
        let st = vi[i]
            * vi.iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, x)| 1.0 + x)
                .product::<f64>()
            / v;
        worst = worst
            .max((idx.s1[i] - s1).abs())
            .max((idx.st[i] - st).abs());
        assert!(
            (idx.s1[i] - s1).abs() < 0.01,
            "S1[{i}] = {} vs {s1}",
            idx.s1[i]
        );
        assert!(
            (idx.st[i] - st).abs() < 0.01,
            "ST[{i}] = {} vs {st}",
            idx.st[i]
        );
    }
    eprintln!("G-function worst error {worst}");
}

#[test]
fn a_constant_output_has_no_indices_and_an_indicator_has_them() {
    let (s, y) = outputs(64, 2, 1, |_| 1.0);
    assert!(jansen(&y, s.n_base as usize, 2).is_none());
    // A failure indicator (1 when x0 > 0.8): only x0 matters.
    let (s, y) = outputs(1 << 12, 2, 1, |u| f64::from(u8::from(u[0] > 0.8)));
    let idx = jansen(&y, s.n_base as usize, 2).unwrap();
    assert!(
        (idx.s1[0] - 1.0).abs() < 0.02 && idx.st[1].abs() < 1e-12,
        "{idx:?}"
    );
}

#[test]
fn bootstrap_percentiles_and_the_half_check_follow_their_definitions() {
    let (s, y) = outputs(1 << 8, 3, 4, ishigami);
    let n = s.n_base as usize;
    let full = jansen(&y, n, 3).unwrap();
    // With two resamples r1 <= r2, the linear percentile interval at confidence c is
    // [r1 + a (r2 - r1), r2 - a (r2 - r1)], a = (1 - c) / 2: its width is c (r2 - r1) and its
    // midpoint (r1 + r2) / 2, whatever c. The same seed gives the same resamples.
    let e90 = estimate(&y, n, 3, 2, 0.9, 11).unwrap();
    let e50 = estimate(&y, n, 3, 2, 0.5, 11).unwrap();
    for (i, (a, b)) in e90.iter().zip(&e50).enumerate() {
        assert_eq!((a.s1, a.st), (full.s1[i], full.st[i]));
        for (lo9, hi9, lo5, hi5) in [
            (a.s1_lo, a.s1_hi, b.s1_lo, b.s1_hi),
            (a.st_lo, a.st_hi, b.st_lo, b.st_hi),
        ] {
            let w9 = hi9 - lo9;
            assert!(w9 > 1e-6, "{a:?}");
            assert!(((hi5 - lo5) - w9 * 0.5 / 0.9).abs() < 1e-12, "{a:?} {b:?}");
            assert!(((lo9 + hi9) - (lo5 + hi5)).abs() < 1e-12, "{a:?} {b:?}");
        }
    }
    // The convergence check is the estimate of the study of half the size: that design's rows
    // are the first half of these (a prefix of the same sequence), so the values are the same
    // bit for bit.
    let (sh, yh) = outputs(1 << 7, 3, 4, ishigami);
    let half = jansen(&yh, sh.n_base as usize, 3).unwrap();
    for (i, e) in e90.iter().enumerate() {
        assert_eq!((e.s1_half, e.st_half), (Some(half.s1[i]), Some(half.st[i])));
    }
}

#[test]
fn every_bit_of_the_seed_changes_the_bootstrap() {
    // The bootstrap stream starts from the whole 64-bit seed: seeds that differ in any one bit
    // resample different rows, so their intervals differ (the estimates themselves do not).
    let (s, y) = outputs(64, 3, 1, ishigami);
    let n = s.n_base as usize;
    let base = estimate(&y, n, 3, 3, 0.9, 0).unwrap();
    for k in 0..64 {
        let e = estimate(&y, n, 3, 3, 0.9, 1u64 << k).unwrap();
        assert_ne!(e, base, "seed bit {k}");
        assert!(e
            .iter()
            .zip(&base)
            .all(|(a, b)| (a.s1, a.st) == (b.s1, b.st)));
    }
}

/// A two-quantity, two-second study of tblf, with `extra` appended.
fn tiny_study(dir: &std::path::Path, extra: &str) -> std::path::PathBuf {
    let p = dir.join("tiny.toml");
    std::fs::write(
        &p,
        format!(
            "[study]\nname = \"tiny\"\nseed = 5\nsamples = 4\nhorizon_s = 2.0\n\n\
             [[controller]]\npreset = \"tblf\"\n\n\
             [uncertainty]\n\"vehicle.m11\" = {{ dist = \"uniform_pct\", pct = 20 }}\n\
             \"initial.psi\" = {{ dist = \"normal\", std = 0.1 }}\n\n{extra}"
        ),
    )
    .unwrap();
    p
}

fn temp(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("auvmc-sobol-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn auvmc(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_auvmc"))
        .args(args)
        .env("NODEVICE_SELECT", "1")
        .output()
        .unwrap()
}

#[test]
fn n_base_not_a_power_of_two_is_refused_with_exit_2() {
    let dir = temp("refuse");
    let p = tiny_study(&dir, "[sensitivity]\nmethod = \"sobol\"\nn_base = 1000\n");
    let out = auvmc(&["validate", p.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("tiny.toml:16:10") && err.contains("not a power of two"),
        "{err}"
    );
    assert!(
        err.contains("hint: ") && err.contains("512 or 1024"),
        "{err}"
    );
    let p = tiny_study(&dir, "");
    let o = dir.join("o");
    let out = auvmc(&[
        "sobol",
        p.to_str().unwrap(),
        "--n-base",
        "48",
        "--out",
        o.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--n-base 48") && err.contains("use 32 or 64"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sobol_command_writes_the_indices_and_says_the_cost() {
    let dir = temp("cmd");
    let p = tiny_study(&dir, "[sensitivity]\nmethod = \"sobol\"\nn_base = 16\n");
    let o = dir.join("o");
    let out = auvmc(&[
        "sobol",
        p.to_str().unwrap(),
        "--out",
        o.to_str().unwrap(),
        "--backend",
        "cpu",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    // n_base (d + 2) = 16 * 4 runs, said before running.
    assert!(err.contains("64 runs"), "{err}");
    let df = auvmc::output::read_parquet(&o.join("sobol.parquet")).unwrap();
    let names: Vec<String> = df
        .get_column_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    for c in [
        "quantity", "metric", "S1", "S1_lo", "S1_hi", "ST", "ST_lo", "ST_hi",
    ] {
        assert!(names.iter().any(|n| n == c), "{c} in {names:?}");
    }
    // 1 controller x 2 quantities x 5 metrics; no NaN anywhere (a failed run is an outcome).
    assert_eq!(df.height(), 2 * auvmc::analysis::sobol::SOBOL_METRICS.len());
    for c in ["S1", "ST", "S1_lo", "ST_hi"] {
        let v = auvmc::output::col_f64(&df, c);
        assert!(v.iter().flatten().all(|x| x.is_finite()), "{c}: {v:?}");
    }
    assert!(o.join("study.resolved.toml").exists());
    // The new directory gets a report of the indices alone, and `auvmc report` remakes it.
    let page =
        std::fs::read_to_string(o.join("report.html")).expect("sobol --out writes report.html");
    assert!(
        page.contains("data-plot=\"sobol-tblf-margin\""),
        "no margin chart"
    );
    assert!(
        page.contains("S1, first half") && page.contains("ΣST"),
        "no convergence bars or reading"
    );
    std::fs::remove_file(o.join("report.html")).unwrap();
    let again = auvmc(&["report", o.to_str().unwrap()]);
    assert_eq!(
        again.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert!(o.join("report.html").exists());
    // `auvmc run` of a study with method = "sobol": the same indices land in the run directory
    // (the cost said before running), and its report shows them.
    let run = dir.join("run");
    let (ps, rs) = (p.to_str().unwrap(), run.to_str().unwrap());
    let out = auvmc(&["run", ps, "--out", rs, "--backend", "cpu", "--quiet"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let said = err.find("64 more runs").expect(&err);
    assert!(
        said < err.find("Sobol' indices from 64 runs").expect(&err),
        "{err}"
    );
    let in_run = auvmc::output::read_parquet(&run.join("sobol.parquet")).unwrap();
    assert!(in_run.equals_missing(&df), "{in_run}\n{df}");
    let html = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert!(html.contains("data-plot=\"sobol-tblf-margin\""));
    assert!(!html.contains("No Sobol' indices in this run directory"));
    // A Spearman study (the default) gets no indices.
    let spear = dir.join("spearman");
    let p2 = tiny_study(&dir, "");
    let out = auvmc(&[
        "run",
        p2.to_str().unwrap(),
        "--out",
        spear.to_str().unwrap(),
        "--backend",
        "cpu",
        "--quiet",
    ]);
    assert_eq!(out.status.code(), Some(0));
    assert!(!spear.join("sobol.parquet").exists());
    assert!(spear.join("sensitivity.parquet").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_merged_run_and_every_sweep_point_get_the_indices_of_one_run() {
    // `[sensitivity] method = "sobol"`: the run analysis computes the indices, so the merge of
    // two shards and each point of a sweep give what one machine's run gives (the design depends
    // on the study only), and a shard gives none.
    let dir = temp("merge");
    let p = tiny_study(&dir, "[sensitivity]\nmethod = \"sobol\"\nn_base = 8\n");
    let ps = p.to_str().unwrap();
    let one = dir.join("one");
    let out = auvmc(&[
        "run",
        ps,
        "--out",
        one.to_str().unwrap(),
        "--backend",
        "cpu",
        "--quiet",
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut shards = Vec::new();
    for k in 0..2 {
        let s = dir.join(format!("s{k}"));
        let spec = format!("{k}/2");
        let out = auvmc(&[
            "run",
            ps,
            "--shard",
            &spec,
            "--out",
            s.to_str().unwrap(),
            "--backend",
            "cpu",
            "--quiet",
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{err}");
        assert!(err.contains("a shard computes no indices"), "{err}");
        assert!(!s.join("sobol.parquet").exists());
        shards.push(s.to_str().unwrap().to_string());
    }
    let merged = dir.join("merged");
    let mut args = vec!["merge", merged.to_str().unwrap(), "--backend", "cpu"];
    args.extend(shards.iter().map(String::as_str));
    let out = auvmc(&args);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = |d: &std::path::Path| std::fs::read(d.join("sobol.parquet")).unwrap();
    assert_eq!(
        bytes(&merged),
        bytes(&one),
        "the merge's indices differ from one run's"
    );
    // A sweep of one key at two values: each point a run of its own study, with its indices;
    // at the study's own value the point is the run above.
    let sw = tiny_study(
        &dir,
        "[sensitivity]\nmethod = \"sobol\"\nn_base = 8\n\n[sweep]\n\"controller.tblf.rho.k\" = [1.0, 2.0]\n",
    );
    let swd = dir.join("sweep");
    let out = auvmc(&[
        "run",
        sw.to_str().unwrap(),
        "--out",
        swd.to_str().unwrap(),
        "--backend",
        "cpu",
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(matches!(out.status.code(), Some(0 | 1)), "{err}");
    let (a, b) = (
        bytes(&swd.join("points/0000")),
        bytes(&swd.join("points/0001")),
    );
    assert_ne!(a, b, "the swept gain changed no index");
    std::fs::remove_dir_all(&dir).unwrap();
}
