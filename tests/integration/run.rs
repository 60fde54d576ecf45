//! The study driver end to end: reproducibility across seeds, thread counts and batch sizes, an
//! interrupted run resumed to the same data, and the files of a run directory.

use auvmc::analysis::run::{run_study, RunOptions};
use auvmc::backend::cpu::{CpuBackend, Precision};
use auvmc::study::{load_study, Study};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

pub fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "auvmc-test-{tag}-{}-{}",
        std::process::id(),
        auvmc::output::utc_stamp()
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn small_quick() -> Study {
    let mut s = load_study(Path::new("studies/quick.toml")).expect("quick.toml parses");
    s.samples = 12;
    s.horizon_s = 4.0;
    s.validate().unwrap();
    s
}

fn opts(out: &Path, batch: u32) -> RunOptions {
    RunOptions {
        out: Some(out.to_path_buf()),
        batch_size: batch,
        ..Default::default()
    }
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Two threads in SIMD packs with batches of 5 against one thread integrating each instance alone
/// (the scalar driver) in one batch: the same bytes.
#[test]
fn same_seed_gives_identical_samples_whatever_threads_and_batches() {
    let study = small_quick();
    let a = temp_dir("repro-a");
    let b = temp_dir("repro-b");
    let c = temp_dir("repro-c");
    run_study(
        &study,
        &CpuBackend::with_threads(Precision::F64, 2),
        &opts(&a, 5),
    )
    .unwrap();
    run_study(
        &study,
        &CpuBackend::with_threads(Precision::F64, 1).scalar(),
        &opts(&b, 12),
    )
    .unwrap();
    let mut other = study.clone();
    other.seed += 1;
    run_study(
        &other,
        &CpuBackend::with_threads(Precision::F64, 2),
        &opts(&c, 12),
    )
    .unwrap();
    assert_eq!(
        bytes(&a.join("samples.parquet")),
        bytes(&b.join("samples.parquet")),
        "thread count, batch size or SIMD packing changed the data"
    );
    assert_eq!(
        bytes(&a.join("traces.parquet")),
        bytes(&b.join("traces.parquet"))
    );
    assert_ne!(
        bytes(&a.join("samples.parquet")),
        bytes(&c.join("samples.parquet")),
        "another seed gave the same data"
    );
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The driver runs the CPU backend it is given (its precision and threads), not a default one:
/// a run with the f32 backend saves exactly what that backend computes for the drawn instances,
/// which is not what the f64 backend computes.
#[test]
fn the_driver_runs_the_cpu_backend_it_is_given() {
    use auvmc::backend::Backend;
    let study = small_quick();
    let (d32, d64) = (temp_dir("given-f32"), temp_dir("given-f64"));
    let f32_backend = CpuBackend::with_threads(Precision::F32, 1);
    run_study(&study, &f32_backend, &opts(&d32, 12)).unwrap();
    run_study(&study, &CpuBackend::new(Precision::F64), &opts(&d64, 12)).unwrap();
    let read = |d: &Path| {
        auvmc::stats::outcomes_from_frame(
            &auvmc::output::read_parquet(&d.join("samples.parquet")).unwrap(),
        )
        .unwrap()
    };
    let (r32, r64) = (read(&d32), read(&d64));
    let sampler = study.sampler();
    let instances: Vec<_> = (0..study.samples)
        .map(|i| sampler.draw(&study, i).instance)
        .collect();
    for (c, ctrl) in study.controllers.iter().enumerate() {
        let mut direct = f32_backend.run(&study.setup(c), &instances, &[]).unwrap();
        // samples.parquet does not store the divergence-limit ratios (read back as 0).
        for o in &mut direct.outcomes {
            assert!(o.limit_ratio.iter().any(|&r| r > 0.0), "{o:?}");
            o.limit_ratio = [0.0; 4];
        }
        let saved: Vec<_> = r32
            .iter()
            .filter(|r| r.controller == ctrl.name)
            .map(|r| r.outcome)
            .collect();
        assert_eq!(
            saved, direct.outcomes,
            "{}: not the f32 backend's outcomes",
            ctrl.name
        );
    }
    assert_ne!(
        r32.iter().map(|r| r.outcome).collect::<Vec<_>>(),
        r64.iter().map(|r| r.outcome).collect::<Vec<_>>(),
        "f32 and f64 runs saved the same outcomes"
    );
    for d in [d32, d64] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn run_directory_has_every_output_and_refuses_reuse() {
    let study = small_quick();
    let d = temp_dir("files");
    let res = run_study(&study, &CpuBackend::new(Precision::F64), &opts(&d, 8)).unwrap();
    assert!(!res.interrupted);
    for f in [
        "samples.parquet",
        "summary.parquet",
        "summary.csv",
        "sensitivity.parquet",
        "traces.parquet",
        "study.resolved.toml",
        "run.json",
        "summary.md",
    ] {
        assert!(d.join(f).is_file(), "{f} missing");
    }
    let samples = auvmc::output::read_parquet(&d.join("samples.parquet")).unwrap();
    assert_eq!(
        samples.height(),
        (study.samples as usize) * study.controllers.len()
    );
    let meta: serde_json::Value = serde_json::from_slice(&bytes(&d.join("run.json"))).unwrap();
    assert_eq!(meta["status"], "complete");
    assert_eq!(meta["backend"], "cpu");
    // The resolved study re-parses to the same study.
    let resolved = std::fs::read_to_string(d.join("study.resolved.toml")).unwrap();
    let again = auvmc::study::parse_study(&resolved, "study.resolved.toml").unwrap();
    let body = |s: &str| {
        s.lines()
            .filter(|l| !l.starts_with('#'))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(body(&again.resolved_toml()), body(&resolved));
    // The readers see what the run wrote: run.json reads back typed, summary.md and report.html
    // are what `auvmc report` makes from the directory (the report's time stamp aside).
    let typed = auvmc::output::RunMeta::read(&d).expect("run.json reads");
    assert_eq!(typed.status, auvmc::output::RunStatus::Complete);
    assert_eq!(
        typed.extra.requirements.as_deref(),
        Some(&res.requirements[..])
    );
    let data = auvmc::output::load(&d).unwrap();
    assert_eq!(data.requirements, res.requirements);
    assert_eq!(data.verdict(), res.verdict());
    let md = auvmc::markdown::summary_markdown(&data).unwrap();
    assert_eq!(md, res.summary_md);
    assert_eq!(std::fs::read_to_string(d.join("summary.md")).unwrap(), md);
    let mask_stamp = |html: String| {
        let end = html.find(" UTC from the saved data").expect("footer");
        format!("{}{}", &html[..end - 15], &html[end..])
    };
    let by_run = std::fs::read_to_string(d.join("report.html")).unwrap();
    auvmc::report::render(&d).unwrap();
    let by_report = std::fs::read_to_string(d.join("report.html")).unwrap();
    assert!(
        mask_stamp(by_run) == mask_stamp(by_report),
        "auvmc report differs from the run's own report"
    );
    // A second run into the same non-empty directory is refused.
    let err = run_study(&study, &CpuBackend::new(Precision::F64), &opts(&d, 8)).unwrap_err();
    assert!(format!("{err:#}").contains("not empty"), "{err:#}");
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn an_interrupted_run_resumes_to_identical_data() {
    let study = small_quick();
    let full = temp_dir("full");
    run_study(&study, &CpuBackend::new(Precision::F64), &opts(&full, 4)).unwrap();

    // Interrupt before the first batch: nothing but the study and run.json.
    let part = temp_dir("part");
    let flag = Arc::new(AtomicBool::new(true));
    let o = RunOptions {
        interrupt: flag.clone(),
        ..opts(&part, 4)
    };
    let r = run_study(&study, &CpuBackend::new(Precision::F64), &o).unwrap();
    assert!(r.interrupted && r.samples_done == 0);
    let meta: serde_json::Value = serde_json::from_slice(&bytes(&part.join("run.json"))).unwrap();
    assert_eq!(meta["status"], "interrupted");
    assert!(
        !part.join("samples.parquet").exists(),
        "an interrupted run must not look complete"
    );

    // Simulate a kill after two batches: keep only the first two batch files of the full run.
    let bd = part.join("batches");
    std::fs::create_dir_all(&bd).unwrap();
    let mut names: Vec<_> = std::fs::read_dir(full.join("batches"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n.to_string_lossy().starts_with("samples-"))
        .collect();
    names.sort();
    for n in &names[..2] {
        std::fs::copy(full.join("batches").join(n), bd.join(n)).unwrap();
        let t = n.to_string_lossy().replace("samples-", "traces-");
        if full.join("batches").join(&t).exists() {
            std::fs::copy(full.join("batches").join(&t), bd.join(&t)).unwrap();
        }
    }
    let o = RunOptions {
        resume: Some(part.clone()),
        out: None,
        batch_size: 3,
        ..Default::default()
    };
    let r = run_study(&study, &CpuBackend::new(Precision::F64), &o).unwrap();
    assert!(!r.interrupted);
    assert_eq!(
        bytes(&full.join("samples.parquet")),
        bytes(&part.join("samples.parquet"))
    );
    assert_eq!(
        bytes(&full.join("summary.parquet")),
        bytes(&part.join("summary.parquet"))
    );
    assert_eq!(
        bytes(&full.join("traces.parquet")),
        bytes(&part.join("traces.parquet"))
    );
    for d in [full, part] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// A backend that injects device faults: out of memory above `max_batch` instances, and the device
/// lost from call `lose_at` on. It integrates on the CPU f64 path, so correct results are known.
struct FaultyBackend {
    max_batch: usize,
    lose_at: usize,
    calls: std::sync::atomic::AtomicUsize,
    inner: CpuBackend,
}

impl auvmc::backend::Backend for FaultyBackend {
    fn name(&self) -> &'static str {
        "gpu"
    }
    fn device(&self) -> String {
        "fault injector".into()
    }
    fn run(
        &self,
        setup: &auvmc::sim::Setup<f64>,
        instances: &[auvmc::sim::Instance<f64>],
        traces: &[auvmc::backend::TraceRequest],
    ) -> Result<auvmc::backend::BatchResult, auvmc::backend::BackendError> {
        let n = self.calls.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        if n >= self.lose_at {
            return Err(auvmc::backend::BackendError::DeviceLost("injected".into()));
        }
        if instances.len() > self.max_batch {
            return Err(auvmc::backend::BackendError::OutOfMemory(format!(
                "injected: {} > {}",
                instances.len(),
                self.max_batch
            )));
        }
        self.inner.run(setup, instances, traces)
    }
}

#[test]
fn device_faults_split_batches_or_fall_back_and_results_stay_correct() {
    let study = small_quick();
    let reference = temp_dir("fault-ref");
    run_study(
        &study,
        &CpuBackend::new(Precision::F64),
        &opts(&reference, 6),
    )
    .unwrap();
    for (tag, max_batch, lose_at) in [
        ("oom", 2, usize::MAX),
        ("lost", usize::MAX, 1),
        ("both", 4, 5),
    ] {
        let d = temp_dir(tag);
        let faulty = FaultyBackend {
            max_batch,
            lose_at,
            calls: Default::default(),
            inner: CpuBackend::new(Precision::F64),
        };
        let r = run_study(
            &study,
            &faulty,
            &RunOptions {
                quiet: true,
                ..opts(&d, 6)
            },
        )
        .unwrap();
        assert!(!r.interrupted);
        assert_eq!(
            bytes(&reference.join("samples.parquet")),
            bytes(&d.join("samples.parquet")),
            "{tag}: results differ"
        );
        assert_eq!(
            bytes(&reference.join("traces.parquet")),
            bytes(&d.join("traces.parquet")),
            "{tag}: traces differ"
        );
        let meta: serde_json::Value = serde_json::from_slice(&bytes(&d.join("run.json"))).unwrap();
        let events = meta["extra"]["backend_events"].as_array().unwrap();
        assert!(!events.is_empty(), "{tag}: the recovery must be recorded");
        let _ = std::fs::remove_dir_all(d);
    }
    let _ = std::fs::remove_dir_all(reference);
}

/// The real binary, killed with SIGKILL in the middle of a study and resumed, gives the same data
/// as an uninterrupted run; SIGTERM stops it cleanly with exit code 130.
#[test]
fn a_killed_study_resumes_to_identical_data() {
    use std::process::Command;
    let exe = env!("CARGO_BIN_EXE_auvmc");
    let args = |out: &Path, extra: &[&str]| {
        let mut v: Vec<String> = [
            "run",
            "studies/quick.toml",
            "--samples",
            "60",
            "--batch-size",
            "3",
            "--backend",
            "cpu",
            "--threads",
            "1",
            "--quiet",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        v.extend(extra.iter().map(|s| s.to_string()));
        let _ = out;
        v
    };
    let full = temp_dir("bin-full");
    // Exit code 0 or 1: done, with the study's requirements holding or not.
    let done = |st: std::process::ExitStatus| matches!(st.code(), Some(0) | Some(1));
    let st = Command::new(exe)
        .args(args(&full, &["--out", full.to_str().unwrap()]))
        .status()
        .unwrap();
    assert!(done(st), "uninterrupted run failed: {st}");

    for signal in ["KILL", "TERM"] {
        let part = temp_dir(&format!("bin-{signal}"));
        let mut child = Command::new(exe)
            .args(args(&part, &["--out", part.to_str().unwrap()]))
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let batches = part.join("batches");
        let t0 = std::time::Instant::now();
        loop {
            let n = std::fs::read_dir(&batches)
                .map(|d| {
                    d.filter(|e| {
                        e.as_ref()
                            .unwrap()
                            .file_name()
                            .to_string_lossy()
                            .starts_with("samples-")
                    })
                    .count()
                })
                .unwrap_or(0);
            if n >= 2 {
                break;
            }
            if let Some(st) = child.try_wait().unwrap() {
                panic!(
                    "the run ended ({st}) before it could be interrupted; make the study longer"
                );
            }
            assert!(t0.elapsed().as_secs() < 120, "no batch written in 120 s");
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        Command::new("kill")
            .args([&format!("-{signal}"), &child.id().to_string()])
            .status()
            .unwrap();
        let out = child.wait_with_output().unwrap();
        let st = out.status;
        // After SIGTERM the run says how to resume: that very command (with --samples 60, the
        // flag that changed the study) is the one run below.
        let mut resume: Vec<String> = args(&part, &["--resume", part.to_str().unwrap()]);
        if signal == "TERM" {
            assert_eq!(st.code(), Some(130), "SIGTERM must stop cleanly with 130");
            let meta: serde_json::Value =
                serde_json::from_slice(&bytes(&part.join("run.json"))).unwrap();
            assert_eq!(meta["status"], "interrupted");
            let err = String::from_utf8_lossy(&out.stderr);
            let hint = err
                .lines()
                .find_map(|l| {
                    l.split_once("resume with: auvmc ")
                        .map(|(_, c)| c.to_string())
                })
                .unwrap_or_else(|| panic!("no resume hint in {err}"));
            resume = hint.split_whitespace().map(str::to_string).collect();
            for flag in [
                "--samples 60",
                "--batch-size 3",
                "--backend cpu",
                "--threads 1",
            ] {
                assert!(hint.contains(flag), "{flag} not in the hint {hint}");
            }
        }
        assert!(
            !part.join("samples.parquet").exists(),
            "an interrupted run must not look complete"
        );
        let st = Command::new(exe).args(&resume).status().unwrap();
        assert!(done(st), "resume failed: {st}");
        assert_eq!(
            bytes(&full.join("samples.parquet")),
            bytes(&part.join("samples.parquet")),
            "{signal}: resumed data differ"
        );
        assert_eq!(
            bytes(&full.join("traces.parquet")),
            bytes(&part.join("traces.parquet")),
            "{signal}: resumed traces differ"
        );
        let _ = std::fs::remove_dir_all(part);
    }
    let _ = std::fs::remove_dir_all(full);
}

/// `Engine::evaluate_groups` (a tune generation) on a device that runs out of memory past a few
/// instances, or is lost after some calls: every group's outcomes are still those of the CPU
/// reference path, in order, for groups of 2, 5 and 8 instances under three setups.
#[test]
fn group_batches_recover_from_device_faults() {
    use auvmc::backend::{Backend, Group};
    let study = small_quick();
    let sampler = study.sampler();
    let inst: Vec<_> = (0..study.samples.min(8))
        .map(|i| sampler.draw(&study, i).instance)
        .collect();
    let setups: Vec<_> = (0..3)
        .map(|c| study.setup(c % study.controllers.len()))
        .collect();
    let sizes = [2usize, 5, 8];
    let groups: Vec<Group> = setups
        .iter()
        .zip(sizes)
        .map(|(setup, n)| Group {
            setup,
            instances: &inst[..n.min(inst.len())],
        })
        .collect();
    let cpu = CpuBackend::new(Precision::F64);
    let want: Vec<_> = groups
        .iter()
        .map(|g| cpu.run(g.setup, g.instances, &[]).unwrap().outcomes)
        .collect();
    for (tag, max_batch, lose_at) in [
        ("oom", 3, usize::MAX),
        ("lost", usize::MAX, 1),
        ("both", 3, 4),
    ] {
        let faulty = FaultyBackend {
            max_batch,
            lose_at,
            calls: Default::default(),
            inner: CpuBackend::new(Precision::F64),
        };
        let mut engine = auvmc::engine::Engine::new(&faulty, true);
        let got = engine.evaluate_groups(&groups).unwrap();
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(&g.outcomes, w, "{tag}: group {k}");
        }
        assert!(!engine.events.is_empty(), "{tag}: the recovery is said");
    }
}
