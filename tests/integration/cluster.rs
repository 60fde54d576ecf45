//! Shards, merge, Slurm and Kubernetes (issue 14): a study cut into M shards and merged gives
//! the Parquet bytes of one machine's run; the merge refuses any shard set that is not exactly
//! the M finished shards of one study (exit 2, naming the shard); the Slurm jobs run on a real
//! Slurm (`.ci/slurm-up.sh`); the Kubernetes manifest parses as the Indexed Job it must be.

use auvmc::analysis::run::{run_study, RunOptions};
use auvmc::backend::cpu::{CpuBackend, Precision};
use auvmc::output::shard::{Shard, ShardManifest};
use auvmc::study::{parse_study, Study};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "auvmc-cluster-{tag}-{}-{}",
        std::process::id(),
        auvmc::output::utc_stamp()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A 20-sample, half-second study of two controllers with a Latin-hypercube design (whose draws
/// depend on N: the shards must know it), three traced samples in different shards.
fn tiny_toml(seed: u64, samples: u32, horizon_s: f64) -> String {
    format!(
        "[study]\nname = \"tiny\"\nseed = {seed}\nsamples = {samples}\nhorizon_s = {horizon_s}\n\
         design = \"latin_hypercube\"\n\n\
         [[controller]]\npreset = \"tblf\"\n\n[[controller]]\npreset = \"log_blf\"\n\n\
         [uncertainty]\n\"vehicle.m11\" = {{ dist = \"uniform_pct\", pct = 20 }}\n\
         \"initial.x\" = {{ dist = \"normal\", std = 0.5 }}\n\n\
         [requirements]\nmax_p_breach_or_diverge = 0.99\n\n\
         [output]\ntrace_samples = [0, 7, 15]\n"
    )
}

fn tiny() -> Study {
    parse_study(&tiny_toml(11, 20, 0.5), "tiny.toml").unwrap()
}

fn write_study(dir: &Path, name: &str, toml: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, toml).unwrap();
    p
}

fn cpu() -> CpuBackend {
    CpuBackend::new(Precision::F64)
}

fn run_into(study: &Study, out: &Path, batch: u32, shard: Option<Shard>) {
    let r = run_study(
        study,
        &cpu(),
        &RunOptions {
            out: Some(out.to_path_buf()),
            batch_size: batch,
            shard,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(!r.interrupted);
    assert_eq!(r.shard, shard);
}

fn auvmc(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_auvmc"));
    c.args(args).env("NODEVICE_SELECT", "1");
    for v in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_MIN",
        "SLURM_ARRAY_TASK_MAX",
        "SLURM_ARRAY_TASK_COUNT",
        "JOB_COMPLETION_INDEX",
        "AUVMC_SHARDS",
    ] {
        c.env_remove(v);
    }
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

fn s(p: &Path) -> String {
    p.to_str().unwrap().to_string()
}

#[track_caller]
fn same_bytes(a: &Path, b: &Path, file: &str) {
    let (x, y) = (
        std::fs::read(a.join(file)).unwrap(),
        std::fs::read(b.join(file)).unwrap(),
    );
    assert!(
        x == y,
        "{file} of {} and {} differ",
        a.display(),
        b.display()
    );
}

#[test]
fn merged_shards_are_byte_identical_to_one_machine() {
    let d = temp("identical");
    let study = tiny();
    let single = d.join("single");
    run_into(&study, &single, 4096, None);
    for m in [1u32, 2, 3, 7] {
        // Shards batch differently from the single run and from each other.
        let dirs: Vec<PathBuf> = (0..m)
            .map(|k| {
                let dir = d.join(format!("m{m}-shard{k}"));
                run_into(&study, &dir, 2 + k, Some(Shard::new(k, m).unwrap()));
                dir
            })
            .collect();
        // Given in any order.
        let mut given = dirs.clone();
        given.reverse();
        let merged = d.join(format!("merged-{m}"));
        let r = auvmc::analysis::merge::merge(
            &merged,
            &given,
            vec!["test".into()],
            &auvmc::backend::cpu_backend(None),
        )
        .unwrap();
        assert_eq!(r.shards, m);
        for f in [
            "samples.parquet",
            "summary.parquet",
            "summary.csv",
            "sensitivity.parquet",
        ] {
            same_bytes(&single, &merged, f);
        }
        for f in ["traces.parquet", "report.html", "summary.md"] {
            assert!(merged.join(f).exists(), "{f} missing for M = {m}");
        }
        let meta = auvmc::output::RunMeta::read(&merged).unwrap();
        assert_eq!(meta.status, auvmc::output::RunStatus::Complete);
        let shards = meta.extra.shards.unwrap();
        assert_eq!(shards.len(), m as usize);
        for (k, rec) in shards.iter().enumerate() {
            assert_eq!(rec.shard, k as u32);
            assert_eq!(rec.backend, "cpu");
            assert!(rec.time_s.is_some());
            assert_eq!(rec.ranges, vec![Shard::new(k as u32, m).unwrap().range(20)]);
        }
        assert_eq!(meta.extra.requirements_pass, Some(Some(true)));
    }
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn shard_cli_fixed_and_auto_from_slurm_and_kubernetes() {
    let d = temp("cli");
    let study = write_study(&d, "tiny.toml", &tiny_toml(11, 20, 0.5));
    let run = |out: &Path, shard: &str, env: &[(&str, &str)]| {
        auvmc(
            &[
                "run",
                &s(&study),
                "--backend",
                "cpu",
                "--quiet",
                "--shard",
                shard,
                "--out",
                &s(out),
            ],
            env,
        )
    };
    let out = run(&d.join("a"), "1/3", &[]);
    expect(&out, 0, "--shard 1/3");
    assert!(String::from_utf8_lossy(&out.stdout).contains("shard 1/3: samples 6..13 of 20"));
    let m = ShardManifest::read(&d.join("a")).unwrap().unwrap();
    assert_eq!((m.shard, m.shards, m.samples, m.seed), (1, 3, 20, 11));
    assert_eq!(m.ranges, vec![(6, 13)]);
    assert!(m.complete && m.auvmc_version == env!("CARGO_PKG_VERSION"));
    assert_eq!(m.study_hash, auvmc::output::shard::study_hash(&tiny()));
    assert!(!m.build_cpu_target.is_empty());
    // No aggregated tables in a shard directory: the merge makes them.
    assert!(!d.join("a").join("samples.parquet").exists());

    let slurm = [
        ("SLURM_ARRAY_TASK_ID", "12"),
        ("SLURM_ARRAY_TASK_MIN", "10"),
        ("SLURM_ARRAY_TASK_MAX", "12"),
        ("SLURM_ARRAY_TASK_COUNT", "3"),
    ];
    let err = expect(
        &run(&d.join("b"), "auto", &slurm),
        0,
        "--shard auto (Slurm)",
    );
    assert!(err.contains("shard 2/3 from Slurm"), "{err}");
    assert_eq!(ShardManifest::read(&d.join("b")).unwrap().unwrap().shard, 2);
    let k8s = [("JOB_COMPLETION_INDEX", "0"), ("AUVMC_SHARDS", "3")];
    let err = expect(
        &run(&d.join("c"), "auto", &k8s),
        0,
        "--shard auto (Kubernetes)",
    );
    assert!(
        err.contains("shard 0/3 from a Kubernetes Indexed Job"),
        "{err}"
    );
    // The three, run by three routes, merge.
    let merged = d.join("merged");
    expect(
        &auvmc(
            &[
                "merge",
                &s(&merged),
                &s(&d.join("c")),
                &s(&d.join("a")),
                &s(&d.join("b")),
            ],
            &[],
        ),
        0,
        "merge",
    );
    assert!(merged.join("summary.parquet").exists());

    // A merged run that fails a requirement exits 1, as a run does.
    let strict = write_study(
        &d,
        "strict.toml",
        &tiny_toml(11, 20, 0.5).replace(
            "max_p_breach_or_diverge = 0.99",
            "max_p_breach_or_diverge = 0.01",
        ),
    );
    let halves: Vec<PathBuf> = (0..2).map(|k| d.join(format!("strict{k}"))).collect();
    for (k, h) in halves.iter().enumerate() {
        let spec = format!("{k}/2");
        expect(
            &auvmc(
                &[
                    "run",
                    &s(&strict),
                    "--backend",
                    "cpu",
                    "--quiet",
                    "--shard",
                    &spec,
                    "--out",
                    &s(h),
                ],
                &[],
            ),
            0,
            "a shard judges no requirement",
        );
    }
    expect(
        &auvmc(
            &[
                "merge",
                &s(&d.join("strict-merged")),
                &s(&halves[0]),
                &s(&halves[1]),
            ],
            &[],
        ),
        1,
        "merge of a study that fails its requirement",
    );

    // Bad shard specs and environments: exit 2.
    for (spec, env, says) in [
        ("3/3", &[][..], "does not exist"),
        ("x/3", &[][..], "not a whole number"),
        ("auto", &[][..], "neither a Slurm array task"),
        ("auto", &[("JOB_COMPLETION_INDEX", "1")][..], "AUVMC_SHARDS"),
        ("30/40", &[][..], "40 shards for 20 samples"),
    ] {
        let err = expect(&run(&d.join("bad"), spec, env), 2, spec);
        assert!(err.contains(says), "{spec}: {err}");
    }
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn an_interrupted_shard_resumes_and_only_then_merges() {
    let d = temp("resume");
    let study_file = write_study(&d, "tiny.toml", &tiny_toml(11, 20, 0.5));
    let study = tiny();
    let single = d.join("single");
    run_into(&study, &single, 4096, None);
    run_into(&study, &d.join("s0"), 4096, Some(Shard::new(0, 2).unwrap()));
    // Shard 1 stopped before its first batch (as by Ctrl-C or SIGTERM).
    let s1 = d.join("s1");
    let r = run_study(
        &study,
        &cpu(),
        &RunOptions {
            out: Some(s1.clone()),
            shard: Some(Shard::new(1, 2).unwrap()),
            interrupt: std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true)),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(r.interrupted && r.samples_done == 0);
    let merged = d.join("merged");
    let merge = || auvmc(&["merge", &s(&merged), &s(&d.join("s0")), &s(&s1)], &[]);
    let err = expect(&merge(), 2, "merge with an unfinished shard");
    assert!(
        err.contains(&format!(
            "{} (shard 1/2) is unfinished: 0 of its 10 samples",
            s1.display()
        )),
        "{err}"
    );
    assert!(err.contains("--resume"), "{err}");
    // A resume as another shard is refused; the resume takes the directory's shard.
    let resume = |extra: &[&str]| {
        let mut a = vec![
            "run",
            study_file.to_str().unwrap(),
            "--backend",
            "cpu",
            "--quiet",
        ];
        a.extend_from_slice(extra);
        a.extend_from_slice(&["--resume", s1.to_str().unwrap()]);
        auvmc(&a, &[])
    };
    let err = expect(&resume(&["--shard", "0/2"]), 2, "resume as another shard");
    assert!(err.contains("is shard 1/2 but --shard says 0/2"), "{err}");
    let out = resume(&[]);
    expect(&out, 0, "resume the shard");
    assert!(String::from_utf8_lossy(&out.stdout).contains("shard 1/2: samples 10..20"));
    expect(&merge(), 0, "merge after the resume");
    same_bytes(&single, &merged, "samples.parquet");
    same_bytes(&single, &merged, "summary.parquet");
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn merge_refuses_what_is_not_the_shards_of_one_study() {
    let d = temp("refuse");
    let study = tiny();
    let shard = |k: u32, m: u32| Shard::new(k, m).unwrap();
    let mk = |name: &str, st: &Study, k: u32, m: u32| -> PathBuf {
        let dir = d.join(name);
        run_into(st, &dir, 4096, Some(shard(k, m)));
        dir
    };
    let s0 = mk("s0", &study, 0, 3);
    let s1 = mk("s1", &study, 1, 3);
    let s2 = mk("s2", &study, 2, 3);
    let other = |toml: String| parse_study(&toml, "other.toml").unwrap();
    let seed = mk("seed", &other(tiny_toml(12, 20, 0.5)), 1, 3);
    let count = mk("count", &other(tiny_toml(11, 21, 0.5)), 1, 3);
    let cut = mk("cut", &study, 1, 4);
    let horizon = mk("horizon", &other(tiny_toml(11, 20, 0.6)), 1, 3);
    let version = d.join("version");
    std::fs::create_dir_all(&version).unwrap();
    for e in std::fs::read_dir(&s1).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_file() {
            std::fs::copy(e.path(), version.join(e.file_name())).unwrap();
        }
    }
    let mut m = ShardManifest::read(&version).unwrap().unwrap();
    m.auvmc_version = "0.0.1".into();
    m.write(&version).unwrap();
    let plain = d.join("plain");
    run_into(&study, &plain, 4096, None);

    let cases: Vec<(&str, Vec<&PathBuf>, String)> = vec![
        ("missing", vec![&s0, &s2], "shard 1 of 3 missing".into()),
        (
            "duplicated",
            vec![&s0, &s1, &s1, &s2],
            format!("shard 1/3 is given twice: {} and {}", s1.display(), s1.display()),
        ),
        (
            "another seed",
            vec![&s0, &seed, &s2],
            format!("{} (shard 1/3) is not a shard of the same study as {}: its seed is 12, not 11", seed.display(), s0.display()),
        ),
        (
            "another N",
            vec![&s0, &count, &s2],
            format!("{} (shard 1/3) is not a shard of the same study as {}: its sample count N is 21, not 20", count.display(), s0.display()),
        ),
        (
            "another M",
            vec![&s0, &cut, &s2],
            format!("{} (shard 1/4) is not a shard of the same study as {}: its shard count M is 4, not 3", cut.display(), s0.display()),
        ),
        (
            "another study",
            vec![&s0, &horizon, &s2],
            format!("{} (shard 1/3) is not a shard of the same study as {}: its study hash", horizon.display(), s0.display()),
        ),
        (
            "another version",
            vec![&s0, &version, &s2],
            format!("{} (shard 1/3) was run by auvmc 0.0.1", version.display()),
        ),
        (
            "not a shard",
            vec![&s0, &plain, &s2],
            format!("{} is not a shard directory", plain.display()),
        ),
    ];
    for (what, dirs, says) in cases {
        let out_dir = d.join(format!("out-{}", what.replace(' ', "-")));
        let mut args = vec!["merge".to_string(), s(&out_dir)];
        args.extend(dirs.iter().map(|p| s(p)));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let err = expect(&auvmc(&args, &[]), 2, what);
        assert!(err.contains(&says), "{what}: expected {says:?} in\n{err}");
        assert!(
            !out_dir.exists(),
            "{what}: a refused merge wrote {}",
            out_dir.display()
        );
    }
    // Nor over an earlier run.
    let err = expect(
        &auvmc(&["merge", &s(&plain), &s(&s0), &s(&s1), &s(&s2)], &[]),
        2,
        "merge over a run",
    );
    assert!(err.contains("exists and is not empty"), "{err}");
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn slurm_scripts_carry_the_flags() {
    let d = temp("sbatch");
    let study = write_study(&d, "tiny.toml", &tiny_toml(11, 20, 0.5));
    let jobs = d.join("jobs");
    let out = auvmc(
        &[
            "slurm",
            &s(&study),
            "--shards",
            "4",
            "--out",
            &s(&jobs),
            "--partition",
            "gpu-a100",
            "--time",
            "01:30:00",
            "--gpus-per-task",
            "1",
            "--cpus-per-task",
            "8",
            "--backend",
            "gpu",
            "--account",
            "proj42",
            "--qos",
            "normal",
            "--mem",
            "16G",
            "--sbatch=--constraint=a100",
            "--sbatch",
            "--mail-type=END",
        ],
        &[],
    );
    expect(&out, 0, "auvmc slurm");
    let shards = std::fs::read_to_string(jobs.join("shards.sbatch")).unwrap();
    for line in [
        "#SBATCH --array=0-3",
        "#SBATCH --partition=gpu-a100",
        "#SBATCH --time=01:30:00",
        "#SBATCH --gpus-per-task=1",
        "#SBATCH --cpus-per-task=8",
        "#SBATCH --account=proj42",
        "#SBATCH --qos=normal",
        "#SBATCH --mem=16G",
        "#SBATCH --constraint=a100",
        "#SBATCH --mail-type=END",
        "--shard auto --out \"$SHARD\" --backend gpu",
        "--shard auto --resume \"$SHARD\" --backend gpu",
    ] {
        assert!(shards.contains(line), "{line:?} not in\n{shards}");
    }
    let merge = std::fs::read_to_string(jobs.join("merge.sbatch")).unwrap();
    assert!(merge.contains(" merge "), "{merge}");
    assert!(merge.contains("shards/shard-3"), "{merge}");
    assert!(!merge.contains("gpus-per-task"), "{merge}");
    for line in [
        "#SBATCH --account=proj42",
        "#SBATCH --qos=normal",
        "#SBATCH --mem=16G",
        "#SBATCH --constraint=a100",
    ] {
        assert!(merge.contains(line), "{line:?} not in\n{merge}");
    }
    // Every #SBATCH line comes before the first command (sbatch stops reading them there).
    let first_cmd = shards.find("set -euo").unwrap();
    assert!(shards.rfind("#SBATCH").unwrap() < first_cmd, "{shards}");
    // The job directory's study is the study (every default filled in).
    let back = auvmc::study::load_study(&jobs.join("study.toml")).unwrap();
    assert_eq!(
        auvmc::output::shard::study_hash(&back),
        auvmc::output::shard::study_hash(&tiny())
    );
    for (args, says) in [
        (vec!["--time", "90 minutes"], "--time"),
        (vec!["--partition", "a b"], "--partition"),
        (vec!["--cpus-per-task", "0"], "--cpus-per-task 0"),
        (vec!["--account", "a;b"], "--account"),
        (vec!["--mem", "16 G"], "--mem"),
        (vec!["--sbatch=constraint=a100"], "--sbatch"),
        (vec!["--sbatch=--x=1; rm -rf ~"], "--sbatch"),
    ] {
        let fresh = d.join("fresh");
        let mut a = vec!["slurm", study.to_str().unwrap(), "--shards", "2", "--out"];
        let fresh_s = s(&fresh);
        a.push(&fresh_s);
        a.extend(args);
        let err = expect(&auvmc(&a, &[]), 2, says);
        assert!(err.contains(says), "{err}");
    }
    // Written again over a job directory whose scripts never ran (shards/ empty), with the
    // new flags.
    expect(
        &auvmc(
            &["slurm", &s(&study), "--shards", "2", "--out", &s(&jobs)],
            &[],
        ),
        0,
        "slurm again over scripts that never ran",
    );
    let again = std::fs::read_to_string(jobs.join("shards.sbatch")).unwrap();
    assert!(
        again.contains("#SBATCH --array=0-1") && !again.contains("--account"),
        "{again}"
    );
    // Not over a job directory whose shards have started.
    std::fs::create_dir_all(jobs.join("shards").join("shard-0")).unwrap();
    let err = expect(
        &auvmc(
            &["slurm", &s(&study), "--shards", "2", "--out", &s(&jobs)],
            &[],
        ),
        2,
        "slurm over an earlier job directory",
    );
    assert!(err.contains("holds an earlier run"), "{err}");
    let _ = std::fs::remove_dir_all(d);
}

/// Whether a Slurm controller answers with an idle node (`.ci/slurm-up.sh` starts one).
fn slurm_up() -> Result<(), String> {
    let out = Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .output()
        .map_err(|e| format!("sinfo cannot be run ({e}): Slurm is not installed"))?;
    let states = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(format!(
            "sinfo failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    if !states.lines().any(|l| matches!(l.trim(), "idle" | "mixed")) {
        return Err(format!(
            "no idle Slurm node (sinfo says {:?})",
            states.trim()
        ));
    }
    Ok(())
}

/// `auvmc slurm --submit` on a real Slurm: the array of three shards and the merge after it,
/// whose merged Parquet is byte for byte a single-machine run. Under CI=true a Slurm that is
/// not there fails the test; elsewhere the test says why it skips.
#[test]
fn slurm_array_and_merge_on_a_real_slurm() {
    if let Err(why) = slurm_up() {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!(
                "CI=true and Slurm is unreachable: {why} (.ci/run starts it with .ci/slurm-up.sh)"
            );
        }
        eprintln!("skipping slurm_array_and_merge_on_a_real_slurm: {why}; start one with `bash .ci/slurm-up.sh`");
        return;
    }
    let d = temp("slurm");
    let study = write_study(&d, "tiny.toml", &tiny_toml(11, 20, 0.5));
    let jobs = d.join("jobs");
    let out = auvmc(
        &[
            "slurm",
            &s(&study),
            "--shards",
            "3",
            "--out",
            &s(&jobs),
            "--backend",
            "cpu",
            "--cpus-per-task",
            "1",
            "--time",
            "00:05:00",
            "--submit",
        ],
        &[],
    );
    expect(&out, 0, "auvmc slurm --submit");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let id = |key: &str| -> String {
        stdout
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .unwrap_or_else(|| panic!("no {key:?} in\n{stdout}"))
            .trim()
            .to_string()
    };
    let (array, merge) = (id("shards job id:"), id("merge job id:"));
    let single = d.join("single");
    run_into(&tiny(), &single, 4096, None);
    // Wait for the merge job to end (scontrol keeps a finished job for MinJobAge seconds).
    let t0 = std::time::Instant::now();
    let state = loop {
        let o = Command::new("scontrol")
            .args(["show", "job", &merge])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        let st = text
            .split_whitespace()
            .find_map(|w| w.strip_prefix("JobState="))
            .unwrap_or("")
            .to_string();
        if !["PENDING", "RUNNING", "CONFIGURING", "COMPLETING", ""].contains(&st.as_str()) {
            break st;
        }
        if t0.elapsed().as_secs() > 180 {
            let _ = Command::new("scancel").args([&array, &merge]).status();
            panic!("the merge job {merge} did not end in 180 s: {text}");
        }
        std::thread::sleep(std::time::Duration::from_millis(500));
    };
    let logs = || {
        std::fs::read_dir(jobs.join("logs"))
            .map(|rd| {
                rd.filter_map(|e| e.ok())
                    .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default())
                    .collect::<Vec<_>>()
                    .join("\n")
            })
            .unwrap_or_default()
    };
    assert_eq!(state, "COMPLETED", "merge job {merge}; logs:\n{}", logs());
    let merged = jobs.join("merged");
    same_bytes(&single, &merged, "samples.parquet");
    same_bytes(&single, &merged, "summary.parquet");
    let meta = auvmc::output::RunMeta::read(&merged).unwrap();
    assert_eq!(meta.extra.shards.map(|s| s.len()), Some(3));
    assert!(
        logs().contains("from Slurm (SLURM_ARRAY_TASK_ID="),
        "{}",
        logs()
    );
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn k8s_prints_an_indexed_job_and_its_merge() {
    let d = temp("k8s");
    let study = write_study(&d, "tiny.toml", &tiny_toml(11, 20, 0.5));
    let k8s = |extra: &[&str]| {
        let mut a = vec![
            "k8s",
            study.to_str().unwrap(),
            "--shards",
            "5",
            "--image",
            "registry.example.org/auvmc:0.1.0",
        ];
        a.extend_from_slice(extra);
        let out = auvmc(&a, &[]);
        expect(&out, 0, "auvmc k8s");
        serde_norway::Deserializer::from_str(&String::from_utf8_lossy(&out.stdout))
            .map(|doc| serde_json::Value::deserialize(doc).unwrap())
            .collect::<Vec<_>>()
    };
    let docs = k8s(&[
        "--parallelism",
        "2",
        "--gpus-per-pod",
        "1",
        "--pvc",
        "shared",
    ]);
    assert_eq!(docs.len(), 2, "{docs:?}");
    let (config, job) = (&docs[0], &docs[1]);
    assert_eq!(config["kind"], "ConfigMap");
    let toml = config["data"]["study.toml"].as_str().unwrap();
    assert_eq!(
        auvmc::output::shard::study_hash(&parse_study(toml, "configmap").unwrap()),
        auvmc::output::shard::study_hash(&tiny())
    );
    assert_eq!(job["apiVersion"], "batch/v1");
    assert_eq!(job["kind"], "Job");
    assert_eq!(job["metadata"]["name"], "auvmc-tiny-shards");
    let spec = &job["spec"];
    assert_eq!(spec["completionMode"], "Indexed");
    assert_eq!(spec["completions"], 5);
    assert_eq!(spec["parallelism"], 2);
    let pod = &spec["template"]["spec"];
    let c = &pod["containers"][0];
    assert_eq!(c["image"], "registry.example.org/auvmc:0.1.0");
    assert_eq!(c["env"][0]["name"], "AUVMC_SHARDS");
    assert_eq!(c["env"][0]["value"], "5");
    assert_eq!(c["resources"]["limits"]["nvidia.com/gpu"], 1);
    let cmd: Vec<&str> = c["command"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(&cmd[..2], ["/bin/sh", "-c"]);
    for part in [
        "auvmc run /etc/auvmc/study.toml --shard auto --out \"$D\"",
        "--resume \"$D\"",
        "D=/data/auvmc-tiny/shards/shard-$JOB_COMPLETION_INDEX",
    ] {
        assert!(cmd[2].contains(part), "{part:?} not in {:?}", cmd[2]);
    }
    let mounts = c["volumeMounts"].as_array().unwrap();
    assert!(mounts.iter().any(|m| m["mountPath"] == "/data"));
    let vols = pod["volumes"].as_array().unwrap();
    assert!(vols
        .iter()
        .any(|v| v["persistentVolumeClaim"]["claimName"] == "shared"));
    assert!(vols
        .iter()
        .any(|v| v["configMap"]["name"] == config["metadata"]["name"]));

    let docs = k8s(&["--merge"]);
    assert_eq!(docs.len(), 1);
    let job = &docs[0];
    assert_eq!(job["metadata"]["name"], "auvmc-tiny-merge");
    assert!(job["spec"].get("completionMode").is_none());
    let cmd = job["spec"]["template"]["spec"]["containers"][0]["command"][2]
        .as_str()
        .unwrap();
    assert!(
        cmd.starts_with("exec auvmc merge /data/auvmc-tiny/merged "),
        "{cmd}"
    );
    for k in 0..5 {
        assert!(
            cmd.contains(&format!("/data/auvmc-tiny/shards/shard-{k}")),
            "{cmd}"
        );
    }
    let err = expect(
        &auvmc(&["k8s", &s(&study), "--shards", "2", "--image", "a b"], &[]),
        2,
        "a bad image",
    );
    assert!(err.contains("--image"), "{err}");
    let _ = std::fs::remove_dir_all(d);
}
