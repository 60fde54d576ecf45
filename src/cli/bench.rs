//! `auvmc bench`: sample-steps per second of every backend on a study's first controller, as JSON
//! under reports/ (docs/performance.md). Exit 0, 2 bad input.

use super::{load, warn_sweep, Failure};

pub use auvmc::bench::BenchOptions as BenchArgs;

pub fn run(opts: BenchArgs) -> Result<u8, Failure> {
    let study = if opts.study == std::path::Path::new(auvmc::bench::DEFAULT_STUDY)
        && !opts.study.exists()
    {
        // Outside the source tree: the copy of studies/paper.toml built into the binary.
        eprintln!(
            "bench: {} is not here: benchmarking the copy built into auvmc",
            auvmc::bench::DEFAULT_STUDY
        );
        let s = auvmc::study::parse_study(auvmc::bench::PAPER_STUDY, auvmc::bench::DEFAULT_STUDY)?;
        for w in s.warnings() {
            eprintln!("warning: {w}");
        }
        s
    } else {
        load(&opts.study, None, None)?
    };
    warn_sweep(&study, "bench");
    let report = auvmc::bench::run(&study, &opts, |line| println!("{line}"))?;
    let path = auvmc::bench::write_json(&report, opts.json.as_deref())?;
    println!("bench results: {}", path.display());
    Ok(0)
}
