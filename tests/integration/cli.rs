//! The exit codes of every subcommand and failure kind, asserted exactly through the built
//! binary: 0 done and every requirement holds, 1 a requirement failed, 2 bad input, 3 a run-time
//! failure. (130, an interrupted run, is asserted by `run::a_killed_study_resumes_to_identical_data`
//! with SIGTERM.)

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "auvmc-cli-{tag}-{}-{}",
        std::process::id(),
        auvmc::output::utc_stamp()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn auvmc(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_auvmc"));
    c.args(args).env("NODEVICE_SELECT", "1");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("running auvmc")
}

#[track_caller]
fn expect(out: &Output, code: i32, what: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(code),
        "{what}\nstdout:\n{}\nstderr:\n{err}",
        String::from_utf8_lossy(&out.stdout)
    );
    err
}

/// A four-sample, one-second study of the nominal log-BLF run (every sample the nominal
/// instance: no uncertainty), with a breach-or-diverge requirement `limit`. Four runs without a
/// failure give the one-sided 95 % upper limit 1 - 0.05^(1/4) = 0.527.
fn study_file(dir: &Path, name: &str, limit: f64) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(
        &p,
        format!(
            "[study]\nname = \"{name}\"\nseed = 3\nsamples = 4\nhorizon_s = 1.0\n\n\
             [[controller]]\npreset = \"log_blf\"\n\n\
             [requirements]\nmax_p_breach_or_diverge = {limit}\n\n\
             [output]\ndir = \"{}\"\ntrace_samples = [0]\n",
            dir.join("runs").display()
        ),
    )
    .unwrap();
    p
}

#[test]
fn run_and_validate_exit_codes() {
    let d = temp("run");
    let pass = study_file(&d, "pass", 0.99);
    let fail = study_file(&d, "fail", 0.5);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let out_ok = d.join("ok");
    expect(
        &auvmc(
            &[
                "run",
                &s(&pass),
                "--backend",
                "cpu",
                "--quiet",
                "--out",
                &s(&out_ok),
            ],
            &[],
        ),
        0,
        "a study whose requirement holds",
    );
    // `auvmc STUDY` is `auvmc run STUDY`.
    expect(
        &auvmc(
            &[
                &s(&fail),
                "--backend",
                "cpu",
                "--quiet",
                "--out",
                &s(&d.join("f")),
            ],
            &[],
        ),
        1,
        "a study whose requirement fails",
    );
    // A requirement-free study cannot fail one.
    let none = d.join("none.toml");
    std::fs::write(
        &none,
        std::fs::read_to_string(&pass)
            .unwrap()
            .replace("max_p_breach_or_diverge = 0.99", ""),
    )
    .unwrap();
    expect(
        &auvmc(
            &[
                "run",
                &s(&none),
                "--backend",
                "cpu",
                "--quiet",
                "--out",
                &s(&d.join("n")),
            ],
            &[],
        ),
        0,
        "no requirements",
    );
    // Bad input: 2.
    let bad = d.join("bad.toml");
    std::fs::write(&bad, "[study]\nsamples = 4\nhorizon = 3.0\n").unwrap();
    let err = expect(
        &auvmc(&["validate", &s(&bad)], &[]),
        2,
        "validate: unknown key",
    );
    assert!(
        err.contains("bad.toml:3:"),
        "the message locates the key: {err}"
    );
    expect(
        &auvmc(&["run", &s(&bad), "--backend", "cpu", "--quiet"], &[]),
        2,
        "run: unknown key",
    );
    // A look-ahead of zero for the LOS + PID baseline: 2, located, with a hint.
    let los = d.join("los.toml");
    std::fs::write(
        &los,
        "[[controller]]\npreset = \"los_pid\"\n[controller.los_pid]\nlookahead_m = 0.0\n",
    )
    .unwrap();
    let err = expect(
        &auvmc(&["run", &s(&los), "--backend", "cpu", "--quiet"], &[]),
        2,
        "run: los_pid look-ahead 0",
    );
    assert!(
        err.contains("los.toml:4:") && err.contains("hint:"),
        "located, with a hint: {err}"
    );
    expect(
        &auvmc(&["validate", &s(&d.join("missing.toml"))], &[]),
        2,
        "validate: no such file",
    );
    expect(
        &auvmc(
            &["run", &s(&d.join("missing.toml")), "--backend", "cpu"],
            &[],
        ),
        2,
        "run: no such file",
    );
    expect(
        &auvmc(&["run", &s(&pass), "--samples", "many"], &[]),
        2,
        "a malformed flag",
    );
    expect(
        &auvmc(&["validate", &s(&pass)], &[]),
        0,
        "validate: a good study",
    );
    // Resuming with flags that change the study is bad input too.
    expect(
        &auvmc(
            &[
                "run",
                &s(&pass),
                "--samples",
                "5",
                "--resume",
                &s(&out_ok),
                "--backend",
                "cpu",
                "--quiet",
            ],
            &[],
        ),
        2,
        "resume of another study",
    );
    // A --out that names a non-empty directory is a usage error: 2.
    expect(
        &auvmc(
            &[
                "run",
                &s(&pass),
                "--backend",
                "cpu",
                "--quiet",
                "--out",
                &s(&out_ok),
            ],
            &[],
        ),
        2,
        "a run into a non-empty directory",
    );
    // Run-time failures: 3.
    expect(
        &auvmc(
            &[
                "run",
                &s(&pass),
                "--backend",
                "cpu",
                "--quiet",
                "--resume",
                &s(&d.join("nothing")),
            ],
            &[],
        ),
        3,
        "resume of a directory that is no run",
    );
    expect(
        &auvmc(
            &[
                "run",
                &s(&pass),
                "--backend",
                "gpu",
                "--quiet",
                "--out",
                &s(&d.join("g")),
            ],
            &[("AUVMC_ADAPTER", "no-such-adapter-anywhere")],
        ),
        3,
        "--backend gpu without that adapter",
    );
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn report_replay_and_verify_exit_codes() {
    let d = temp("post");
    let pass = study_file(&d, "post", 0.99);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let run = d.join("run");
    expect(
        &auvmc(
            &[
                "run",
                &s(&pass),
                "--backend",
                "cpu",
                "--quiet",
                "--out",
                &s(&run),
            ],
            &[],
        ),
        0,
        "the run",
    );
    expect(&auvmc(&["report", &s(&run)], &[]), 0, "report of a run");
    expect(
        &auvmc(&["report", &s(&d.join("nothing"))], &[]),
        3,
        "report of no run directory",
    );
    expect(&auvmc(&["report"], &[]), 2, "report without a directory");
    let csv = d.join("trace.csv");
    expect(
        &auvmc(
            &[
                "replay",
                &s(&run),
                "--sample",
                "3",
                "--controller",
                "log_blf",
                "--trace-csv",
                &s(&csv),
            ],
            &[],
        ),
        0,
        "replay of a sample",
    );
    assert!(
        std::fs::read_to_string(&csv).unwrap().lines().count() > 100,
        "one row per step"
    );
    expect(
        &auvmc(
            &[
                "replay",
                &s(&run),
                "--sample",
                "4",
                "--controller",
                "log_blf",
            ],
            &[],
        ),
        3,
        "replay of a sample past the study",
    );
    expect(
        &auvmc(
            &["replay", &s(&run), "--sample", "0", "--controller", "tblf"],
            &[],
        ),
        3,
        "replay of a controller not in the study",
    );
    expect(
        &auvmc(&["replay", &s(&run), "--controller", "log_blf"], &[]),
        2,
        "replay without --sample",
    );
    expect(
        &auvmc(&["verify", &s(&d.join("missing.toml"))], &[]),
        2,
        "verify: no such file",
    );
    expect(
        &auvmc(
            &["verify", &s(&pass), "--samples", "2"],
            &[("AUVMC_ADAPTER", "no-such-adapter-anywhere")],
        ),
        3,
        "verify without that adapter",
    );
    // With an adapter (lavapipe on CI) the same samples agree: 0.
    let have_gpu = !auvmc::backend::gpu::device::list_adapters().is_empty();
    if have_gpu {
        expect(
            &auvmc(&["verify", &s(&pass), "--samples", "2"], &[]),
            0,
            "verify on a GPU",
        );
    } else if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("CI=true and no GPU adapter for verify");
    }
    let _ = std::fs::remove_dir_all(d);
}

/// `[sweep]` through the binary: 0 when the requirement holds at every point, 1 when it fails at
/// one, 2 (with file:line:col) for a bad sweep; `auvmc report` re-renders a sweep directory.
#[test]
fn sweep_exit_codes() {
    let dir = temp("sweep");
    let with_sweep = |name: &str, limit: f64, sweep: &str| {
        let p = study_file(&dir, name, limit);
        let mut text = std::fs::read_to_string(&p).unwrap();
        text.push_str(&format!("\n[sweep]\n{sweep}\n"));
        std::fs::write(&p, text).unwrap();
        p
    };
    let ok = with_sweep("sw-pass", 0.6, "\"funnel.psi.settle_band\" = [0.05, 0.1]");
    let out_dir = dir.join("pass");
    let out = auvmc(
        &[
            "run",
            ok.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
            "--backend",
            "cpu",
            "-q",
        ],
        &[],
    );
    let err = expect(&out, 0, "a sweep whose requirement holds at every point");
    assert!(err.contains("2 points x 4 runs"), "{err}");
    assert!(out_dir.join("sweep.parquet").exists());
    let out = auvmc(&["report", out_dir.to_str().unwrap()], &[]);
    expect(&out, 0, "report of a sweep directory");
    let fail = with_sweep("sw-fail", 0.5, "\"funnel.psi.settle_band\" = [0.05, 0.1]");
    let out = auvmc(
        &[
            "run",
            fail.to_str().unwrap(),
            "--out",
            dir.join("fail").to_str().unwrap(),
            "--backend",
            "cpu",
            "-q",
        ],
        &[],
    );
    expect(&out, 1, "a sweep whose requirement fails at a point");
    let bad = with_sweep("sw-bad", 0.5, "\"funnel.psi.settle_bnd\" = [0.05, 0.1]");
    let out = auvmc(&["validate", bad.to_str().unwrap()], &[]);
    let err = expect(&out, 2, "a sweep of a key the study does not have");
    let line = std::fs::read_to_string(&bad)
        .unwrap()
        .lines()
        .position(|l| l.contains("settle_bnd"))
        .unwrap()
        + 1;
    assert!(
        err.contains(&format!("sw-bad.toml:{line}:1:"))
            && err.contains("did you mean `funnel.psi.settle_band`"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `auvmc bench` away from the source tree: its default study and the whole-study timing use the
/// copies built into the binary, and nothing says a study could not be read.
#[test]
fn bench_runs_outside_the_source_tree() {
    let d = temp("bench");
    let json = d.join("bench.json");
    let out = Command::new(env!("CARGO_BIN_EXE_auvmc"))
        .current_dir(&d)
        .env("NODEVICE_SELECT", "1")
        .args([
            "bench",
            "--no-gpu",
            "--steps",
            "20",
            "--max-instances",
            "100",
            "--json",
        ])
        .arg(&json)
        .output()
        .expect("running auvmc");
    let err = expect(&out, 0, "bench outside the source tree");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(err.contains("the copy built into auvmc"), "{err}");
    assert!(
        !err.contains("cannot read") && !err.contains("did not run"),
        "{err}"
    );
    assert!(
        stdout.contains("whole study studies/quick.toml"),
        "{stdout}"
    );
    assert!(json.exists());
    std::fs::remove_dir_all(&d).unwrap();
}
