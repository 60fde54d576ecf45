//! Law files: a user's controller in a small language (docs/laws.md), checked once into one
//! typed intermediate form ([`ir::Law`]: two expression tapes) that the back ends consume: the
//! CPU evaluator ([`eval`], generic over the lane types) and the WGSL generator.
//!
//! Front end: [`lexer`] -> [`parse`] (statements) -> [`check`] (names, types, let order, sums
//! unrolled) -> [`ir`]. Every problem is reported with the law file's line and column and a hint,
//! never a panic.

pub mod check;
pub mod controller;
pub mod error;
pub mod eval;
pub mod inputs;
pub mod ir;
pub mod lexer;
pub mod parse;
pub mod wgsl;

pub use controller::{intern, Compiled, LawRef};
pub use error::{LawError, LawErrors, Span};
pub use inputs::{
    InputDef, INPUTS, MAX_LAW_DRAWS, MAX_PARAMS, MAX_STATES, NO_DRAW, N_INPUTS, OUTPUTS,
};
pub use ir::Law;

/// Checks the law text `src`; `file` names it in the errors.
pub fn compile(src: &str, file: &str) -> Result<Law, LawErrors> {
    let fail = |errors| LawErrors {
        file: file.to_string(),
        errors,
    };
    let stmts = parse::parse(src).map_err(|e| fail(vec![e]))?;
    let lines = src.lines().count() as u32;
    let end = Span {
        line: lines.max(1),
        col: src
            .lines()
            .last()
            .map_or(1, |l| l.chars().count() as u32 + 1),
    };
    check::check(&stmts, end).map_err(fail)
}

/// Reads and checks the law file at `path`; `shown` is how the errors name it.
pub fn load(path: &std::path::Path, shown: &str) -> Result<(String, Law), LawErrors> {
    let src = std::fs::read_to_string(path).map_err(|e| LawErrors {
        file: shown.to_string(),
        errors: vec![LawError::new(
            Span { line: 1, col: 1 },
            format!("cannot read the law file: {e}"),
        )
        .hint("a law path is relative to the study file, or absolute")],
    })?;
    let law = compile(&src, shown)?;
    Ok((src, law))
}

#[cfg(test)]
mod tests;
