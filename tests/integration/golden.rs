//! The Parquet files of a run, pinned byte for byte: a fresh CPU run of `studies/quick.toml`
//! against copies committed under `tests/data/quick/`.
//!
//! The copies were first the outputs of the tree before the outer-layer redesign (issue 13, commit
//! 762523e), which the redesign reproduced byte for byte. They were regenerated once since, on
//! purpose: the RMS fix of ebfe280 (an input's RMS over the window its integral covers) changes
//! `rms_tau_*` of the two runs that breach at an inner RK4 stage by sqrt(113/112) and the summary's
//! `rms_tau_*_mean`, and nothing else (checked column by column). And once more for the loop at sea
//! (issue 11): `samples.parquet` gained `peak_cmd_tau_*`, `sat_frac_tau_*` and `breach_source`,
//! `traces.parquet` `tau_*_cmd`, `*_e_meas` and `current_*`; every column the files had before is
//! identical (compared column by column with pyarrow). And once for the statistics in bounded
//! memory (issue 14): the summary's means and standard deviations are evaluated over one
//! controller's rows in one chunk instead of in a polars group-by, which moves the last bits of
//! `settle_*_mean`, `settle_*_std` and `rms_tau_*_mean` (at most 4e-15 relative) and nothing else
//! (`summary.parquet` only; checked column by column with pyarrow; summary.md unchanged). And once
//! for the integrals over `[0, t_end_s]` (issue 38): the two runs that breach at an inner RK4 stage
//! no longer integrate the step they did not complete, which changes their `iae_*` and `rms_tau_*`
//! and the summary's `rms_tau_*_mean`, and nothing else (checked column by column with polars;
//! summary.md unchanged). Made with
//!
//!     ./target/release/auvmc run studies/quick.toml --backend cpu --out /tmp/before-quick --quiet
//!
//! and copied from /tmp/before-quick. The bytes do not depend on the thread count, the batch
//! size or the SIMD packing (`run::same_seed_gives_identical_samples_whatever_threads_and_batches`),
//! and the files hold nothing run-dependent (no time stamp, no path). They do depend on the
//! numerics and on the platform's `libm` (`sin`, `exp`, ...): a deliberate change of the numerics
//! or of a table's layout regenerates them with the command above (then copy
//! `samples.parquet`, `summary.parquet`, `sensitivity.parquet` and `traces.parquet` here) and says
//! so in its commit message.

use auvmc::study::load_study;
use std::path::Path;

const PINNED: [&str; 4] = [
    "samples.parquet",
    "summary.parquet",
    "sensitivity.parquet",
    "traces.parquet",
];

#[test]
fn quick_study_parquet_files_are_the_pinned_bytes() {
    let study = load_study(Path::new("studies/quick.toml")).expect("quick.toml parses");
    let dir = super::run::temp_dir("golden");
    super::common::run_cpu_f64(&study, &dir);
    for name in PINNED {
        let fresh = std::fs::read(dir.join(name)).unwrap();
        let pinned = std::fs::read(Path::new("tests/data/quick").join(name)).unwrap();
        assert!(
            fresh == pinned,
            "{name}: {} bytes now, {} pinned: the run's output changed (see this module's doc to regenerate deliberately)",
            fresh.len(),
            pinned.len()
        );
    }
    // The human summary is pinned too (it is made from the saved tables alone).
    let md = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    let pinned = std::fs::read_to_string("tests/data/quick/summary.md").unwrap();
    let body = |s: &str| {
        // The backend line names this machine's CPU and thread count.
        s.lines()
            .filter(|l| !l.starts_with("Backend: "))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(body(&md), body(&pinned));
    std::fs::remove_dir_all(&dir).unwrap();
}
