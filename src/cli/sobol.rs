//! `auvmc sobol STUDY --out DIR`: Sobol' indices of the study's uncertain quantities from a
//! Saltelli design, into `DIR/sobol.parquet`, and
//! `DIR/report.html` (the run's page when DIR is a run directory, else the indices alone). Exit 0 done, 2 bad input (`--n-base` not a power of
//! two, no uncertain quantity), 3 a run-time failure.

use super::{load, select_backend, warn_sweep, Failure};
use auvmc::analysis::sobol::{cost, run_sobol, SOBOL_FILE};
use auvmc::backend::BackendChoice;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct SobolArgs {
    /// The study file.
    pub study: PathBuf,
    /// Rows of the Saltelli design, a power of two (default: the study's [sensitivity] n_base).
    #[arg(long, value_name = "N")]
    pub n_base: Option<u64>,
    /// The output directory (created; sobol.parquet and study.resolved.toml land in it).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Override the seed (it scrambles the Sobol sequence).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Where to integrate.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// CPU threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

pub fn run(args: SobolArgs) -> Result<u8, Failure> {
    let study = load(&args.study, None, args.seed)?;
    warn_sweep(&study, "sobol");
    let n_base = args.n_base.unwrap_or(study.sensitivity.n_base);
    if let Err(e) = auvmc::stats::sobol::check_n_base(n_base) {
        let hi = n_base.clamp(2, 1 << 16).next_power_of_two().min(1 << 16);
        return Err(Failure::bad_input(anyhow::anyhow!(
            "--n-base {n_base}: {e}\n  hint: use {} or {hi} (a Sobol sequence's nets have 2^k points)",
            (hi / 2).max(2)
        )));
    }
    if study.quantities.is_empty() {
        return Err(Failure::bad_input(anyhow::anyhow!(
            "{}: no uncertain quantity, so there is nothing to attribute variance to\n  hint: list the quantities in [uncertainty]",
            args.study.display()
        )));
    }
    // The estimators assume independent inputs: a study with [[correlation]] is refused.
    study.independent_inputs()?;
    let backend = select_backend(args.backend, args.threads)?;
    eprintln!(
        "sobol: n_base = {n_base}, {} quantities, {} controllers: {} runs (n_base (d + 2) per controller)",
        study.quantities.len(),
        study.controllers.len(),
        cost(&study, n_base)
    );
    let res = run_sobol(&study, backend.as_ref(), n_base, &args.out, false)?;
    println!(
        "sobol: {} runs; indices: {}",
        res.runs,
        res.dir.join(SOBOL_FILE).display()
    );
    // The report of the directory: the run's page with the indices when it is a run directory,
    // else the Sobol' section alone.
    match auvmc::report::render(&res.dir) {
        Ok(path) => println!("report: {}", path.display()),
        Err(e) => eprintln!(
            "warning: report.html not written: {e:#} (retry with: auvmc report {})",
            res.dir.display()
        ),
    }
    Ok(0)
}
