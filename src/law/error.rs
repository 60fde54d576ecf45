//! What a law file's checks report: the position (line and column, 1-based) of the offending
//! text, what is wrong, and a hint.

use std::fmt;

/// A position in a law file: line and column, both from 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default)]
pub struct Span {
    pub line: u32,
    pub col: u32,
}

/// One problem of a law file.
#[derive(Debug, Clone, PartialEq)]
pub struct LawError {
    pub span: Span,
    pub message: String,
    pub hint: Option<String>,
}

impl LawError {
    pub fn new(span: Span, message: impl Into<String>) -> Self {
        LawError {
            span,
            message: message.into(),
            hint: None,
        }
    }

    pub fn hint(mut self, hint: impl Into<String>) -> Self {
        self.hint = Some(hint.into());
        self
    }
}

/// Every problem found in one law file, in the order of the file.
#[derive(Debug, Clone, PartialEq)]
pub struct LawErrors {
    /// The file as the user named it (or `<law>` for a text without a file).
    pub file: String,
    pub errors: Vec<LawError>,
}

impl fmt::Display for LawErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.errors.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(
                f,
                "{}:{}:{}: {}",
                self.file, e.span.line, e.span.col, e.message
            )?;
            if let Some(h) = &e.hint {
                write!(f, "\n  hint: {h}")?;
            }
        }
        Ok(())
    }
}

impl std::error::Error for LawErrors {}

/// `did you mean `x`?` for the closest of `candidates`, if any is close.
pub fn did_you_mean<'a>(
    name: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<String> {
    crate::names::closest(name, candidates).map(|c| format!("did you mean `{c}`?"))
}
