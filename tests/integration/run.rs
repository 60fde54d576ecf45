//! The study driver end to end: reproducibility across seeds, thread counts and batch sizes, an
//! interrupted run resumed to the same data, and the files of a run directory.

use auvmc::backend::cpu::{CpuBackend, Precision};
use auvmc::run::{run_study, RunOptions};
use auvmc::study::{load_study, Study};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

pub fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auvmc-test-{tag}-{}-{}", std::process::id(), auvmc::output::utc_stamp()));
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
    RunOptions { out: Some(out.to_path_buf()), batch_size: batch, ..Default::default() }
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn same_seed_gives_identical_samples_whatever_threads_and_batches() {
    let study = small_quick();
    let a = temp_dir("repro-a");
    let b = temp_dir("repro-b");
    let c = temp_dir("repro-c");
    run_study(&study, &CpuBackend::with_threads(Precision::F64, 2), &opts(&a, 5)).unwrap();
    run_study(&study, &CpuBackend::with_threads(Precision::F64, 1), &opts(&b, 12)).unwrap();
    let mut other = study.clone();
    other.seed += 1;
    run_study(&other, &CpuBackend::with_threads(Precision::F64, 2), &opts(&c, 12)).unwrap();
    assert_eq!(bytes(&a.join("samples.parquet")), bytes(&b.join("samples.parquet")), "thread count or batch size changed the data");
    assert_eq!(bytes(&a.join("traces.parquet")), bytes(&b.join("traces.parquet")));
    assert_ne!(bytes(&a.join("samples.parquet")), bytes(&c.join("samples.parquet")), "another seed gave the same data");
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn run_directory_has_every_output_and_refuses_reuse() {
    let study = small_quick();
    let d = temp_dir("files");
    let res = run_study(&study, &CpuBackend::new(Precision::F64), &opts(&d, 8)).unwrap();
    assert!(!res.interrupted);
    for f in ["samples.parquet", "summary.parquet", "summary.csv", "sensitivity.parquet", "traces.parquet", "study.resolved.toml", "run.json", "summary.md"] {
        assert!(d.join(f).is_file(), "{f} missing");
    }
    let samples = auvmc::output::read_parquet(&d.join("samples.parquet")).unwrap();
    assert_eq!(samples.height(), (study.samples as usize) * study.controllers.len());
    let meta: serde_json::Value = serde_json::from_slice(&bytes(&d.join("run.json"))).unwrap();
    assert_eq!(meta["status"], "complete");
    assert_eq!(meta["backend"], "cpu");
    // The resolved study re-parses to the same study.
    let resolved = std::fs::read_to_string(d.join("study.resolved.toml")).unwrap();
    let again = auvmc::study::parse_study(&resolved, "study.resolved.toml").unwrap();
    assert_eq!(again.resolved_toml(), resolved);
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
    let o = RunOptions { interrupt: flag.clone(), ..opts(&part, 4) };
    let r = run_study(&study, &CpuBackend::new(Precision::F64), &o).unwrap();
    assert!(r.interrupted && r.samples_done == 0);
    let meta: serde_json::Value = serde_json::from_slice(&bytes(&part.join("run.json"))).unwrap();
    assert_eq!(meta["status"], "interrupted");
    assert!(!part.join("samples.parquet").exists(), "an interrupted run must not look complete");

    // Simulate a kill after two batches: keep only the first two batch files of the full run.
    let bd = part.join("batches");
    std::fs::create_dir_all(&bd).unwrap();
    let mut names: Vec<_> = std::fs::read_dir(full.join("batches")).unwrap().map(|e| e.unwrap().file_name()).filter(|n| n.to_string_lossy().starts_with("samples-")).collect();
    names.sort();
    for n in &names[..2] {
        std::fs::copy(full.join("batches").join(n), bd.join(n)).unwrap();
        let t = n.to_string_lossy().replace("samples-", "traces-");
        if full.join("batches").join(&t).exists() {
            std::fs::copy(full.join("batches").join(&t), bd.join(&t)).unwrap();
        }
    }
    let o = RunOptions { resume: Some(part.clone()), out: None, batch_size: 3, ..Default::default() };
    let r = run_study(&study, &CpuBackend::new(Precision::F64), &o).unwrap();
    assert!(!r.interrupted);
    assert_eq!(bytes(&full.join("samples.parquet")), bytes(&part.join("samples.parquet")));
    assert_eq!(bytes(&full.join("summary.parquet")), bytes(&part.join("summary.parquet")));
    assert_eq!(bytes(&full.join("traces.parquet")), bytes(&part.join("traces.parquet")));
    for d in [full, part] {
        let _ = std::fs::remove_dir_all(d);
    }
}
