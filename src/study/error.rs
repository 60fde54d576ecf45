//! Typed errors of study files: every one names the file and, where the file is known, the line
//! and column of the offending key or value, plus an optional hint.

use std::fmt;

/// What kind of problem a study file has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// The file could not be read.
    Io,
    /// The text is not valid TOML.
    Syntax,
    /// A key the schema does not know (misspelt or misplaced).
    UnknownKey,
    /// A value of the wrong TOML type (a string for a number, a negative integer for a count...).
    WrongType,
    /// A required key is absent.
    MissingKey,
    /// A name that is not in its catalogue: preset, uncertain quantity, distribution, controller.
    UnknownName,
    /// A value of the right type outside its allowed range, or inconsistent with another value.
    Invalid,
    /// Two entries that must differ do not (controller names, quantities given twice).
    Duplicate,
}

/// A problem in a study file: `FILE:LINE:COL: message` and an optional `hint:` line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StudyError {
    kind: ErrorKind,
    file: String,
    line: Option<u32>,
    column: Option<u32>,
    message: String,
    hint: Option<String>,
    key: Option<String>,
}

impl StudyError {
    /// 1-based line of the offending key or value, when known.
    pub fn line(&self) -> Option<usize> {
        self.line.map(|x| x as usize)
    }

    /// 1-based column (in characters), when known.
    pub fn column(&self) -> Option<usize> {
        self.column.map(|x| x as usize)
    }

    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The file name as given to [`crate::study::load_study`] / [`crate::study::parse_study`].
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The message alone (no position, no hint).
    pub fn message(&self) -> &str {
        &self.message
    }

    pub fn hint(&self) -> Option<&str> {
        self.hint.as_deref()
    }

    /// The dotted key path the error is about (e.g. `controller[1].rho.kappa`), when known.
    pub fn key(&self) -> Option<&str> {
        self.key.as_deref()
    }

    pub(crate) fn new(kind: ErrorKind, file: &str, message: impl Into<String>) -> Self {
        StudyError {
            kind,
            file: file.to_string(),
            line: None,
            column: None,
            message: message.into(),
            hint: None,
            key: None,
        }
    }

    pub(crate) fn with_hint(mut self, hint: Option<String>) -> Self {
        self.hint = hint;
        self
    }

    /// Sets line and column from a byte offset into `text`.
    pub(crate) fn at_offset(mut self, text: &str, offset: usize) -> Self {
        let (line, column) = line_col(text, offset);
        self.line = u32::try_from(line).ok();
        self.column = u32::try_from(column).ok();
        self
    }
}

impl fmt::Display for StudyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.column) {
            (Some(l), Some(c)) => write!(f, "{}:{}:{}: {}", self.file, l, c, self.message)?,
            (Some(l), None) => write!(f, "{}:{}: {}", self.file, l, self.message)?,
            _ => write!(f, "{}: {}", self.file, self.message)?,
        }
        if let Some(h) = &self.hint {
            write!(f, "\n  hint: {h}")?;
        }
        Ok(())
    }
}

impl std::error::Error for StudyError {}

/// 1-based (line, column) of byte `offset` in `text`; the column counts characters.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = text[line_start..offset].chars().count() + 1;
    (line, column)
}

pub use crate::names::closest;

/// `did you mean `x`?` or the list of valid names.
pub fn suggest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str> + Clone) -> String {
    match closest(name, candidates.clone()) {
        Some(c) => format!("did you mean `{c}`?"),
        None => {
            let all: Vec<&str> = candidates.into_iter().collect();
            if all.len() <= 24 {
                format!("expected one of: {}", all.join(", "))
            } else {
                format!(
                    "expected one of: {}, ... (see studies/README.md)",
                    all[..24].join(", ")
                )
            }
        }
    }
}

/// A semantic problem found while resolving or validating a study, located by key paths that
/// [`crate::study::parse_study`] turns into a line and column.
#[derive(Debug, Clone)]
pub(crate) struct Issue {
    pub kind: ErrorKind,
    pub message: String,
    pub hint: Option<String>,
    /// Candidate locations, best first: the first that exists in the file wins, else the deepest
    /// partial match.
    pub at: Vec<Path>,
    /// Point at the key rather than at its value.
    pub on_key: bool,
}

impl Issue {
    pub fn invalid(at: Path, message: impl Into<String>) -> Self {
        Issue {
            kind: ErrorKind::Invalid,
            message: message.into(),
            hint: None,
            at: vec![at],
            on_key: false,
        }
    }

    pub fn kind(mut self, kind: ErrorKind) -> Self {
        self.kind = kind;
        self
    }

    pub fn hint(mut self, hint: impl Into<String>) -> Self {
        self.hint = Some(hint.into());
        self
    }

    pub fn or_at(mut self, at: Path) -> Self {
        self.at.push(at);
        self
    }

    pub fn on_key(mut self) -> Self {
        self.on_key = true;
        self
    }

    /// The error without a position (for [`crate::study::Study::validate`]).
    pub fn into_error(self, file: &str) -> StudyError {
        let key = self.at.first().map(|p| p.to_string());
        StudyError {
            kind: self.kind,
            file: file.to_string(),
            line: None,
            column: None,
            message: self.message,
            hint: self.hint,
            key,
        }
    }
}

/// One step of a key path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seg {
    Key(String),
    Idx(usize),
}

/// A key path into the study file, e.g. `controller[1].rho.kappa`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Path(pub Vec<Seg>);

impl Path {
    pub fn root() -> Self {
        Path(Vec::new())
    }

    /// `[a, b, c]` as keys.
    pub fn of(keys: &[&str]) -> Self {
        Path(keys.iter().map(|k| Seg::Key(k.to_string())).collect())
    }

    pub fn k(mut self, key: impl Into<String>) -> Self {
        self.0.push(Seg::Key(key.into()));
        self
    }

    pub fn i(mut self, idx: usize) -> Self {
        self.0.push(Seg::Idx(idx));
        self
    }
}

fn is_bare(key: &str) -> bool {
    !key.is_empty()
        && key
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

impl fmt::Display for Path {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (n, seg) in self.0.iter().enumerate() {
            match seg {
                Seg::Key(k) => {
                    if n > 0 {
                        f.write_str(".")?;
                    }
                    if is_bare(k) {
                        f.write_str(k)?;
                    } else {
                        write!(f, "{k:?}")?;
                    }
                }
                Seg::Idx(i) => write!(f, "[{i}]")?,
            }
        }
        Ok(())
    }
}

/// Finds spans of key paths in the parsed document.
pub(crate) struct Locator<'a, 'i> {
    pub root: &'a toml::de::DeTable<'i>,
}

type Span = std::ops::Range<usize>;

impl<'a, 'i> Locator<'a, 'i> {
    /// How many segments of `path` exist, and the span of the deepest one (its key's span when
    /// `on_key` and the last segment is a key, else its value's span).
    fn walk(&self, path: &Path, on_key: bool) -> (usize, Option<Span>) {
        let mut table: Option<&toml::de::DeTable<'i>> = Some(self.root);
        let mut value: Option<&toml::Spanned<toml::de::DeValue<'i>>> = None;
        let mut span = None;
        for (depth, seg) in path.0.iter().enumerate() {
            let last = depth + 1 == path.0.len();
            match seg {
                Seg::Key(k) => {
                    let Some(t) = table else { return (depth, span) };
                    let Some((key, v)) = t.get_key_value(k.as_str()) else {
                        return (depth, span);
                    };
                    // A scalar's value is where the problem is; for a key, a whole table or an
                    // intermediate step, the key is where a reader looks.
                    span = Some(if last && !on_key && !v.get_ref().is_table() {
                        v.span()
                    } else {
                        key.span()
                    });
                    value = Some(v);
                }
                Seg::Idx(i) => {
                    let Some(arr) = value.and_then(|v| v.get_ref().as_array()) else {
                        return (depth, span);
                    };
                    let Some(v) = arr.get(*i) else {
                        return (depth, span);
                    };
                    span = Some(v.span());
                    value = Some(v);
                }
            }
            table = value.and_then(|v| v.get_ref().as_table());
        }
        (path.0.len(), span)
    }

    /// The string value at `path`, if the file has one there.
    pub fn str_at(&self, path: &Path) -> Option<String> {
        let mut table: Option<&toml::de::DeTable<'i>> = Some(self.root);
        let mut value: Option<&toml::Spanned<toml::de::DeValue<'i>>> = None;
        for seg in &path.0 {
            value = match seg {
                Seg::Key(k) => Some(table?.get(k.as_str())?),
                Seg::Idx(i) => Some(value?.get_ref().as_array()?.get(*i)?),
            };
            table = value.and_then(|v| v.get_ref().as_table());
        }
        value?.get_ref().as_str().map(str::to_string)
    }

    /// The span for an issue: the first candidate that exists fully, else the deepest partial.
    pub fn locate(&self, issue: &Issue) -> Option<Span> {
        let mut best: Option<(usize, Span)> = None;
        for p in &issue.at {
            let (depth, span) = self.walk(p, issue.on_key);
            if depth == p.0.len() && span.is_some() {
                return span;
            }
            if let Some(s) = span {
                if best.as_ref().is_none_or(|(d, _)| depth > *d) {
                    best = Some((depth, s));
                }
            }
        }
        best.map(|(_, s)| s)
    }

    /// The key path of the key or value whose span is exactly `span` (to name the table of an
    /// unknown key, or the key of a value of the wrong type).
    pub fn path_of(&self, span: &Span) -> Option<Path> {
        fn search(t: &toml::de::DeTable<'_>, span: &Span, here: &mut Vec<Seg>) -> Option<Path> {
            for (k, v) in t.iter() {
                here.push(Seg::Key(k.get_ref().to_string()));
                // The deepest match first: an array of tables shares its first element's span.
                if let Some(p) = search_value(v.get_ref(), span, here) {
                    return Some(p);
                }
                if k.span() == *span || v.span() == *span {
                    return Some(Path(here.clone()));
                }
                here.pop();
            }
            None
        }
        fn search_value(
            v: &toml::de::DeValue<'_>,
            span: &Span,
            here: &mut Vec<Seg>,
        ) -> Option<Path> {
            match v {
                toml::de::DeValue::Table(t) => search(t, span, here),
                toml::de::DeValue::Array(a) => {
                    for (i, e) in a.iter().enumerate() {
                        here.push(Seg::Idx(i));
                        if let Some(p) = search_value(e.get_ref(), span, here) {
                            return Some(p);
                        }
                        if e.span() == *span {
                            return Some(Path(here.clone()));
                        }
                        here.pop();
                    }
                    None
                }
                _ => None,
            }
        }
        search(self.root, span, &mut Vec::new())
    }

    /// The span of key `name` inside the table whose value span is `span` (to point an error
    /// reported on a whole inline table at the one key it is about).
    pub fn key_inside(&self, span: &Span, name: &str) -> Option<Span> {
        fn find_table<'b, 'i>(
            v: &'b toml::Spanned<toml::de::DeValue<'i>>,
            span: &Span,
            name: &str,
        ) -> Option<Span> {
            match v.get_ref() {
                toml::de::DeValue::Table(t) => {
                    if v.span() == *span {
                        return t.get_key_value(name).map(|(k, _)| k.span());
                    }
                    t.values().find_map(|c| find_table(c, span, name))
                }
                toml::de::DeValue::Array(a) => a.iter().find_map(|c| find_table(c, span, name)),
                _ => None,
            }
        }
        self.root.values().find_map(|v| find_table(v, span, name))
    }
}
