//! A resume must take the saved batches as they are and compute only what is missing: a
//! sentinel planted in a saved batch has to reach the resumed `samples.parquet` (a resume that
//! recomputed everything would give the fresh value instead, results being deterministic).

use auvmc::analysis::run::{run_study, RunOptions};
use auvmc::backend::cpu::{CpuBackend, Precision};
use auvmc::output::{read_parquet, write_parquet};
use auvmc::stats::outcomes_from_frame;
use auvmc::study::load_study;
use polars::prelude::{Column, DataFrame};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "auvmc-resume-{tag}-{}-{}",
        std::process::id(),
        auvmc::output::utc_stamp()
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

const SENTINEL: f64 = 12345.678;

/// `df` with `iae_rho` of row `row` set to [`SENTINEL`].
fn plant(df: &DataFrame, row: usize) -> DataFrame {
    let col = df.column("iae_rho").unwrap();
    let mut v: Vec<Option<f64>> = col.f64().unwrap().iter().collect();
    assert_ne!(v[row], Some(SENTINEL));
    v[row] = Some(SENTINEL);
    let mut out = df.clone();
    out.with_column(Column::new("iae_rho".into(), v)).unwrap();
    out
}

#[test]
fn a_resume_keeps_the_saved_batches_and_computes_only_the_rest() {
    let mut study = load_study(Path::new("studies/quick.toml")).unwrap();
    study.samples = 10;
    study.horizon_s = 2.0;
    study.validate().unwrap();
    let cpu = CpuBackend::new(Precision::F64);
    let full = temp("full");
    run_study(
        &study,
        &cpu,
        &RunOptions {
            out: Some(full.clone()),
            batch_size: 4,
            ..Default::default()
        },
    )
    .unwrap();

    // A run interrupted before its first batch, then given the full run's first batch (samples
    // 0..4) with a sentinel in it.
    let part = temp("part");
    let stop = RunOptions {
        out: Some(part.clone()),
        batch_size: 4,
        interrupt: Arc::new(AtomicBool::new(true)),
        ..Default::default()
    };
    assert_eq!(run_study(&study, &cpu, &stop).unwrap().samples_done, 0);
    let name = "samples-000000000-000000004.parquet";
    let saved = read_parquet(&full.join("batches").join(name)).unwrap();
    let row = 4; // sample 1 of the second controller (rows go by sample, then controller)
    let planted = plant(&saved, row);
    let who = outcomes_from_frame(&planted).unwrap()[row].clone();
    std::fs::create_dir_all(part.join("batches")).unwrap();
    write_parquet(&part.join("batches").join(name), &planted).unwrap();
    let traces = "traces-000000000-000000004.parquet";
    std::fs::copy(
        full.join("batches").join(traces),
        part.join("batches").join(traces),
    )
    .unwrap();

    let r = run_study(
        &study,
        &cpu,
        &RunOptions {
            resume: Some(part.clone()),
            batch_size: 3,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(!r.interrupted && r.samples_done == study.samples);
    let a = outcomes_from_frame(&read_parquet(&full.join("samples.parquet")).unwrap()).unwrap();
    let b = outcomes_from_frame(&read_parquet(&part.join("samples.parquet")).unwrap()).unwrap();
    assert_eq!(a.len(), b.len());
    let mut found = 0;
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((x.sample, &x.controller), (y.sample, &y.controller));
        if (y.sample, &y.controller) == (who.sample, &who.controller) {
            assert_eq!(
                y.outcome.channels[0].iae, SENTINEL,
                "the saved batch was recomputed"
            );
            assert_ne!(x.outcome.channels[0].iae, SENTINEL);
            found += 1;
        } else {
            assert_eq!(
                format!("{x:?}"),
                format!("{y:?}"),
                "sample {} of {}",
                x.sample,
                x.controller
            );
        }
    }
    assert_eq!(found, 1);
    // The batches the resume computed are the ones that were missing, cut at its batch size.
    let mut names: Vec<String> = std::fs::read_dir(part.join("batches"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("samples-"))
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "samples-000000000-000000004.parquet",
            "samples-000000004-000000007.parquet",
            "samples-000000007-000000010.parquet"
        ]
    );
    for d in [full, part] {
        let _ = std::fs::remove_dir_all(d);
    }
}
