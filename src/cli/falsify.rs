//! `auvmc falsify STUDY --out DIR`: a search of the uncertain quantities for one failing run
//! (CMA-ES against random search; falsify.csv, falsify.parquet, falsify.json, best/, falsify.html).
//! Exit 1 when a failing run was found, 0 when none was, 2 bad input (its hint after the error), 3 a
//! run-time failure, 130 interrupted.

use super::{search, Failure};
use clap::Args;

#[derive(Args, Debug, Clone)]
pub struct FalsifyArgs {
    #[command(flatten)]
    pub common: search::SearchArgs,
    /// Most simulations of the search (and of the random-search baseline).
    #[arg(long, default_value_t = 2000)]
    pub budget: usize,
    /// Points per CMA-ES generation (one batch).
    #[arg(long, default_value_t = 64)]
    pub population: usize,
    /// Half-width of the search box, in standard deviations of each quantity's distribution.
    #[arg(long, default_value_t = 5.0)]
    pub z_box: f64,
    /// Initial CMA-ES step size, in standard deviations.
    #[arg(long, default_value_t = 1.5)]
    pub sigma0: f64,
    /// Do not run the random-search baseline.
    #[arg(long)]
    pub no_baseline: bool,
    /// Go on to the budget after the first failure.
    #[arg(long)]
    pub full_budget: bool,
}

pub fn run(args: FalsifyArgs) -> Result<u8, Failure> {
    let (study, seed, backend) = search::setup(&args.common)?;
    let opts = auvmc::analysis::falsify::FalsifyOptions {
        controller: args.common.controller.clone(),
        event: args.common.event,
        search: auvmc::rare::cmaes::SearchOptions {
            population: args.population,
            budget: args.budget,
            z_box: args.z_box,
            sigma0: args.sigma0,
            stop_at_failure: !args.full_budget,
            seed,
        },
        out: args.common.out.clone(),
        baseline: !args.no_baseline,
        interrupt: super::search_interrupt(),
    };
    auvmc::analysis::falsify::check_falsify(&study, &opts)
        .map_err(|e| search::failure(e.into()))?;
    let r = auvmc::analysis::falsify::falsify(&study, backend.as_ref(), &opts)
        .map_err(search::failure)?;
    let line = |s: &auvmc::analysis::falsify::SearchSummary| match s.first_failure {
        Some(n) => format!(
            "{}: first failure after {n} simulations (best score {:.3}, {})",
            s.method, s.best.score, s.best.status
        ),
        None => format!(
            "{}: no failure in {} simulations (best score {:.3})",
            s.method, s.evaluations, s.best.score
        ),
    };
    println!("{}", line(&r.cmaes));
    if let Some(rs) = &r.random_search {
        println!("{}", line(rs));
    }
    for s in std::iter::once(&r.cmaes).chain(r.random_search.as_ref()) {
        if let Some(e) = s.edge_sentence(r.z_box) {
            println!("note: {e}");
        }
    }
    if let Some(cmd) = &r.cmaes.best.replay {
        println!("best point: {cmd}");
    }
    println!(
        "results: {}",
        args.common.out.join("falsify.json").display()
    );
    Ok(if r.cmaes.first_failure.is_some() {
        1
    } else {
        0
    })
}
