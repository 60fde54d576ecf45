//! `auvmc rare STUDY --out DIR`: a rare failure probability by subset simulation (rare.json,
//! evaluations.csv, the failing points' pinned studies, rare.html). Exit 0 done, 2 bad input (its
//! hint after the error), 3 a run-time failure, 130 interrupted (every evaluated point is on disk).

use super::{search, Failure};
use clap::Args;

#[derive(Args, Debug, Clone)]
pub struct RareArgs {
    #[command(flatten)]
    pub common: search::SearchArgs,
    /// Conditional probability of each level, in (0, 0.5].
    #[arg(long, default_value_t = 0.1)]
    pub p0: f64,
    /// Simulations per level.
    #[arg(long, default_value_t = 1000)]
    pub per_level: usize,
    /// Most levels after the first.
    #[arg(long, default_value_t = 20)]
    pub max_levels: usize,
    /// Failing points listed in rare.json, each with a pinned study that reproduces it.
    #[arg(long, default_value_t = 10)]
    pub report: usize,
    /// Independent subset simulations (seeds S, S+1, ...); the estimate is their mean and, with
    /// 2 or more, rare.json has the cov measured from their scatter.
    #[arg(long, default_value_t = 1)]
    pub replicas: usize,
}

pub fn run(args: RareArgs) -> Result<u8, Failure> {
    let (study, seed, backend) = search::setup(&args.common)?;
    let opts = auvmc::analysis::rare::RareOptions {
        controller: args.common.controller.clone(),
        event: args.common.event,
        subset: auvmc::rare::subset::SubsetOptions {
            p0: args.p0,
            per_level: args.per_level,
            max_levels: args.max_levels,
            seed,
            ..Default::default()
        },
        out: args.common.out.clone(),
        max_reported: args.report,
        replicas: args.replicas,
        interrupt: super::search_interrupt(),
    };
    auvmc::analysis::rare::check_rare(&study, &opts).map_err(|e| search::failure(e.into()))?;
    let r =
        auvmc::analysis::rare::rare(&study, backend.as_ref(), &opts).map_err(search::failure)?;
    match &r.bound {
        // Stopped before the failure domain with no failing point: no estimate, the bound.
        Some(b) if !r.p.is_finite() => println!(
            "P({}) of {}: not reached in {} runs ({} levels; stopped at --max-levels before the failure domain, no failing point): {}",
            r.event.name(),
            r.controller,
            r.runs,
            r.levels.len(),
            b.sentence(r.event.name())
        ),
        _ => print_estimate(&r),
    }
    if let (Some(b), true) = (&r.bound, r.p.is_finite()) {
        println!("not converged: {}", b.sentence(r.event.name()));
    }
    for w in &r.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(c) = r.cov_between_replicas {
        println!(
            "{} replicas: cov of the mean {c:.2} measured from their scatter",
            r.replicas.len()
        );
    }
    if r.p.is_finite() {
        println!(
            "plain Monte Carlo with {} runs: cov {:.2}, {:.2} failures expected, P(no failure) = {:.3}",
            r.plain_mc.runs, r.plain_mc.cov, r.plain_mc.expected_failures, r.plain_mc.p_no_failure
        );
    }
    if let Some(f) = r.failures.first() {
        if let Some(cmd) = &f.replay {
            println!(
                "most severe failure ({}, score {:.3}): {cmd}",
                f.status, f.score
            );
        }
    }
    println!("results: {}", args.common.out.join("rare.json").display());
    Ok(0)
}

/// The estimate line of a subset simulation that has one.
fn print_estimate(r: &auvmc::output::search::RareReport) {
    println!(
        "P({}) of {} = {:.3e} (cov {:.2}; Au-Beck {:.2}, up to {:.2} with correlated levels) from {} runs in {}{}",
        r.event.name(),
        r.controller,
        r.p,
        r.cov,
        r.cov_au_beck,
        r.cov_upper,
        r.runs,
        match r.replicas.len() {
            1 => format!("{} levels", r.levels.len()),
            k => format!("{k} replicas"),
        },
        if r.converged {
            ""
        } else {
            " (stopped at --max-levels before the failure domain)"
        }
    );
}
