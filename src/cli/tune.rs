//! `auvmc tune STUDY --out DIR`: gains that hold the study's requirement under its uncertainty
//! (`[tune]`: CMA-ES on common random numbers, then a validation run on fresh samples). Exit 0
//! when the requirements hold on the validation run (or none is stated), 1 when not, 2 bad input,
//! 3 a run-time failure, 130 interrupted (resume with `--resume DIR`).

use super::{load, run_interrupt, select_backend, verdict_code, Failure};
use anyhow::Context;
use auvmc::analysis::run::resume_study;
use auvmc::analysis::tune::{cost, tune, TuneOptions};
use auvmc::backend::BackendChoice;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct TuneArgs {
    /// The study file (with a [tune] table).
    pub study: PathBuf,
    /// The output directory (new or empty).
    #[arg(long, value_name = "DIR", required_unless_present = "resume")]
    pub out: Option<PathBuf>,
    /// Continue the tune in DIR from its last complete generation.
    #[arg(long, value_name = "DIR", conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    /// Override [tune] budget (candidates evaluated in all).
    #[arg(long, value_name = "N")]
    pub budget: Option<usize>,
    /// Override the study's seed (the training draws, the search's and, + 1, the validation's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Where to integrate.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// CPU threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar and no line per generation.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(args: TuneArgs) -> Result<u8, Failure> {
    let mut study = load(&args.study, None, args.seed)?;
    if study.sweep.is_some() {
        return Err(Failure::bad_input(anyhow::anyhow!(
            "{}: a study with [sweep] is not tuned (each point would need its own gains)\n  hint: tune a study without [sweep], then sweep the tuned study (tuned.toml)",
            args.study.display()
        )));
    }
    let Some(spec) = study.tune.as_mut() else {
        return Err(Failure::bad_input(anyhow::anyhow!(
            "{}: no [tune] table, so there is nothing to tune\n  hint: add [tune] with controller, params, objective, samples, validate and budget (studies/README.md)",
            args.study.display()
        )));
    };
    if let Some(b) = args.budget {
        if b == 0 {
            return Err(Failure::bad_input(anyhow::anyhow!(
                "--budget 0 leaves nothing to evaluate\n  hint: e.g. --budget 3000 (candidates)"
            )));
        }
        spec.budget = b;
    }
    let (out, resume) = match (&args.out, &args.resume) {
        (_, Some(d)) => {
            study = resume_study(d, &study, &args.study)?;
            (d.clone(), true)
        }
        (Some(o), None) => (o.clone(), false),
        (None, None) => unreachable!("clap requires --out or --resume"),
    };
    let spec = study.tune.clone().context("the study's [tune]")?;
    let backend = select_backend(args.backend, args.threads)?;
    let (train, validate) = cost(&spec, spec.budget);
    eprintln!(
        "tune: {} candidates x {} training samples = {train} runs of {}, then {validate} validation runs (the tuned and the study's own values on {} fresh samples)",
        spec.budget, spec.samples, spec.controller, spec.validate
    );
    let res = tune(
        &study,
        backend.as_ref(),
        &TuneOptions {
            out,
            resume,
            quiet: args.quiet,
            interrupt: run_interrupt(),
            command_line: std::env::args().collect(),
        },
    )?;
    if res.interrupted {
        eprintln!(
            "interrupted after {} candidates; resume with: auvmc tune {} --resume {}",
            res.candidates,
            args.study.display(),
            res.dir.display()
        );
        return Ok(130);
    }
    if let Some(r) = &res.report {
        let vals: Vec<String> = r
            .best_values
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect();
        println!("best: {}", vals.join(", "));
        let est = |e: &auvmc::output::tune::Estimate| match (e.lo, e.hi) {
            (Some(a), Some(b)) => format!("{} [{a:.4}, {b:.4}] ({} of {})", e.value, e.n_fail, e.n),
            _ => format!("{} ({} of {} did not settle)", e.value, e.n_fail, e.n),
        };
        println!("training {}: {}", r.objective, est(&r.training));
        println!(
            "validation {}: {}",
            r.objective,
            est(&r.validation.estimate)
        );
        if let Some(b) = &r.baseline {
            println!(
                "the study's own values on the validation samples: {}",
                est(&b.estimate)
            );
        }
        println!("requirements on the validation run: {}", r.verdict);
    }
    println!("results: {}", res.dir.display());
    Ok(verdict_code(res.verdict()))
}
