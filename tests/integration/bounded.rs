//! Statistics in bounded memory (issue 14): the samples table read a column at a time from its
//! Parquet file gives the same statistics as the table in memory; the streamed samples file does
//! not depend on how the run was batched, whatever its row-group size; a reader holding only the
//! first samples in memory still judges and summarises all of them.

use auvmc::analysis::run::{run_study, RunOptions};
use auvmc::output::{self, read_parquet, run_dir};
use auvmc::stats::{self, failures, requirements, sensitivity, summary, SampleTable};
use auvmc::study::{load_study, Study};
use polars::prelude::*;
use std::path::Path;

fn quick() -> Study {
    load_study(Path::new("studies/quick.toml")).expect("quick.toml parses")
}

fn run_batched(study: &Study, tag: &str, batch: u32) -> std::path::PathBuf {
    let dir = super::run::temp_dir(tag);
    run_study(
        study,
        &auvmc::backend::cpu::CpuBackend::new(auvmc::backend::cpu::Precision::F64),
        &RunOptions {
            out: Some(dir.clone()),
            batch_size: batch,
            ..Default::default()
        },
    )
    .unwrap();
    dir
}

fn same_frame(a: &DataFrame, b: &DataFrame, what: &str) {
    assert_eq!(a.shape(), b.shape(), "{what}: shape");
    let differ: Vec<String> = a
        .columns()
        .iter()
        .zip(b.columns())
        .filter(|(x, y)| {
            !x.as_materialized_series()
                .equals_missing(y.as_materialized_series())
        })
        .map(|(x, y)| format!("{}: {:?} vs {:?}", x.name(), x, y))
        .collect();
    assert!(differ.is_empty(), "{what}: differs in {differ:#?}");
}

/// Every statistic of the run from the Parquet file, a column at a time, against the same from
/// the whole table in memory (quick.toml: three controllers, breaches and divergences among its
/// runs, so every cause and every null pattern of the settling columns occurs).
#[test]
fn column_reads_of_the_file_agree_with_the_table_in_memory() {
    let study = quick();
    let dir = run_batched(&study, "bounded-cols", 4096);
    let path = dir.join(run_dir::SAMPLES);
    let table = SampleTable::parquet(&path).unwrap();
    let df = read_parquet(&path).unwrap();
    assert_eq!(table.height(), df.height());
    assert_eq!(table.height(), 72);
    let rows = stats::outcomes_from_frame(&df).unwrap();
    let ctrl: Vec<String> = study.controllers.iter().map(|c| c.name.clone()).collect();
    assert!(
        rows.iter()
            .any(|r| r.outcome.status != auvmc::sim::Status::Ok),
        "the check needs failing runs"
    );

    same_frame(
        &summary::summarize_table(&table, &ctrl, 0.95).unwrap(),
        &stats::summarize(&df, &ctrl, 0.95).unwrap(),
        "summary",
    );
    // What the run wrote is the same table.
    same_frame(
        &summary::summarize_table(&table, &ctrl, 0.95).unwrap(),
        &read_parquet(&dir.join(run_dir::SUMMARY)).unwrap(),
        "summary.parquet",
    );
    same_frame(
        &sensitivity::sensitivity_table(&table, &ctrl).unwrap(),
        &stats::sensitivity(&df, &ctrl).unwrap(),
        "sensitivity",
    );
    let mut strict = study.clone();
    strict.requirements.max_p_leave_funnel = Some(0.5);
    strict.requirements.max_settling_p95_s = [Some(10.0), Some(3.0), None];
    strict.requirements.controllers.clear();
    let by_columns = requirements::check_requirements_table(&strict, &table).unwrap();
    assert_eq!(by_columns, stats::check_requirements(&strict, &rows));
    assert_eq!(
        by_columns.len(),
        3 * 4,
        "every requirement for every controller"
    );

    let classes = failures::classify(&rows, &ctrl);
    let quantities = table.quantities().unwrap();
    assert_eq!(quantities, stats::quantities_of(&df));
    let (f_cols, s_cols) =
        failures::failure_tables_of(&classes, &table, &ctrl, &quantities).unwrap();
    let (f_rows, s_rows) = failures::failure_tables(&rows, &ctrl, &quantities).unwrap();
    same_frame(&f_cols, &f_rows, "failures");
    same_frame(&s_cols, &s_rows, "failure shifts");
    same_frame(
        &f_cols,
        &read_parquet(&dir.join(run_dir::FAILURES)).unwrap(),
        "failures.parquet",
    );

    // A controller without rows: n = 0, zero counts, null statistics (as before the change).
    let mut with_absent = ctrl.clone();
    with_absent.push("absent".into());
    let s = summary::summarize_table(&table, &with_absent, 0.95).unwrap();
    assert_eq!(s.height(), 4);
    let n = s.column(summary::col::N).unwrap().u64().unwrap().get(3);
    assert_eq!(n, Some(0));
    let p50 = s
        .column(&summary::col::peak_ratio(
            auvmc::channels::ErrorChannel::Rho,
            summary::Stat::P50,
        ))
        .unwrap()
        .f64()
        .unwrap()
        .get(3);
    assert_eq!(p50, None);
    let _ = std::fs::remove_dir_all(&dir);
}

/// samples.parquet streamed from the batches: the same bytes from runs batched by 5 and by 24
/// samples, at a row-group size (7 rows) that cuts through batches and samples; 11 row groups
/// for 72 rows; the same rows as the gathered table.
#[test]
fn the_streamed_samples_file_does_not_depend_on_batching() {
    let study = quick();
    let a = run_batched(&study, "bounded-b5", 5);
    let b = run_batched(&study, "bounded-b24", 24);
    let bytes = |d: &Path| std::fs::read(d.join(run_dir::SAMPLES)).unwrap();
    let written = bytes(&b);
    for d in [&a, &b] {
        assert_eq!(run_dir::write_samples_in_groups(d, 7).unwrap(), 72);
    }
    assert!(bytes(&a) == bytes(&b), "batching changed the streamed file");
    let f = std::fs::File::open(a.join(run_dir::SAMPLES)).unwrap();
    let groups = ParquetReader::new(f)
        .get_metadata()
        .unwrap()
        .row_groups
        .len();
    assert_eq!(groups, 72usize.div_ceil(7));
    same_frame(
        &read_parquet(&a.join(run_dir::SAMPLES)).unwrap(),
        &output::gather(&a).unwrap().0,
        "streamed vs gathered",
    );
    // The default row-group size (more rows than the table): the file the run wrote.
    run_dir::write_samples_from_batches(&b).unwrap();
    assert!(bytes(&b) == written);
    for d in [a, b] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// A reader that may hold only 30 rows: the first 10 samples of every controller in memory (the
/// same draws for each), the statistics and the verdict of all 24 samples, a note saying so, and
/// a report made from it.
#[test]
fn a_reader_holding_the_first_samples_judges_all_of_them() {
    let mut study = quick();
    study.requirements.max_p_leave_funnel = Some(0.9);
    let dir = run_batched(&study, "bounded-cap", 4096);
    let full = output::load(&dir).unwrap();
    let capped = output::load_with_cap(&dir, 31).unwrap();
    assert_eq!(full.rows.len(), 72);
    assert_eq!(capped.samples.height(), 30);
    assert_eq!(capped.rows.len(), 30);
    assert_eq!(capped.table_rows, 72);
    assert!(capped.rows.iter().all(|r| r.sample < 10));
    assert_eq!(&full.rows[..30], &capped.rows[..]);
    assert_eq!(capped.requirements, full.requirements);
    assert!(!capped.requirements.is_empty());
    assert!(capped.summary.equals_missing(&full.summary));
    assert!(capped.failures.equals_missing(&full.failures));
    assert!(
        capped
            .notes
            .iter()
            .any(|n| n.contains("first 10 samples") && n.contains("all 24 samples")),
        "{:?}",
        capped.notes
    );
    let html = std::fs::read_to_string(auvmc::report::render_data(&capped).unwrap()).unwrap();
    assert!(html.contains("first 10 samples"));
    assert!(html.contains("(72 in the saved table)"));
    let _ = std::fs::remove_dir_all(&dir);
}
