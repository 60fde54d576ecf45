//! `[sweep]`: one or two numeric study keys, each with a list of values or a `{ from, to, steps,
//! scale }` range. A sweep of P points is P ordinary studies, each the base study with the swept
//! keys set ([`point_study`]); every point keeps the seed, the sample count and the uncertain
//! quantities, so every point runs the same draws (common random numbers).
//!
//! A swept key is any numeric value of the study's resolved file (`study.resolved.toml`) outside
//! `[study] seed / samples`, `[uncertainty]`, `[requirements]`, `[output]` and `[sensitivity]`,
//! written as a dotted path (`funnel.rho.beta_inf`, `actuators.tau_u.max`, `limits.max_speed_mps`,
//! `controller.tblf.rho.k` or `controller.0.rho.k`, `reference.z.sines.0.amp`). A key that is
//! also drawn in `[uncertainty]` is refused: its value would not be the swept one.

use super::error::{suggest, ErrorKind, StudyError};
use super::Study;

/// Most values of one axis.
pub const MAX_STEPS: usize = 1000;
/// Most keys of a sweep.
pub const MAX_AXES: usize = 2;

/// One swept key and its values (in the order written; distinct).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SweepAxis {
    /// The key as written (a dotted path into the resolved study file).
    pub key: String,
    pub values: Vec<f64>,
    /// Plotted on a log axis (`scale = "log"`; every value is then > 0).
    pub log: bool,
}

/// `[sweep]`, resolved: one or two axes, in the order of the file.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SweepSpec {
    pub axes: Vec<SweepAxis>,
}

impl SweepSpec {
    /// Number of points (the product of the axes' lengths).
    pub fn n_points(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    /// The values of point `k` (one per axis): the first axis varies slowest.
    pub fn point(&self, k: usize) -> Vec<f64> {
        let mut rest = k;
        let mut out = vec![0.0; self.axes.len()];
        for (i, a) in self.axes.iter().enumerate().rev() {
            out[i] = a.values[rest % a.values.len()];
            rest /= a.values.len();
        }
        out
    }

    /// The axis indices of point `k`.
    pub fn index(&self, k: usize) -> Vec<usize> {
        let mut rest = k;
        let mut out = vec![0; self.axes.len()];
        for (i, a) in self.axes.iter().enumerate().rev() {
            out[i] = rest % a.values.len();
            rest /= a.values.len();
        }
        out
    }
}

/// The values of a range: `steps` values from `from` to `to` (both included), evenly spaced or
/// (log) evenly spaced in the logarithm.
pub fn range_values(from: f64, to: f64, steps: usize, log: bool) -> Vec<f64> {
    let n = steps.max(2);
    (0..n)
        .map(|i| {
            if i == 0 {
                return from;
            }
            if i + 1 == n {
                return to;
            }
            let t = i as f64 / (n - 1) as f64;
            if log {
                (from.ln() + t * (to.ln() - from.ln())).exp()
            } else {
                from + t * (to - from)
            }
        })
        .collect()
}

/// Sections whose keys are not swept, with why.
const NOT_SWEPT: [(&str, &str); 7] = [
    ("uncertainty", "a distribution is not a study value; sweep the nominal key (e.g. `vehicle.m11`) of a quantity that is not drawn"),
    ("correlation", "a correlation matrix is not a study value (one entry alone would break its symmetry); run one study per matrix"),
    ("requirements", "requirements are judged at every point; they change no run"),
    ("output", "output settings change no run"),
    ("sensitivity", "sensitivity settings change no run"),
    ("sweep", "a sweep cannot sweep itself"),
    ("study.seed", "every point must run the same draws (common random numbers)"),
];

/// A resolved study as a TOML table (without its sweep).
pub(crate) fn base_table(study: &Study) -> toml::Table {
    let mut s = study.clone();
    s.sweep = None;
    s.tune = None;
    toml::Table::try_from(super::write::to_file(&s)).expect("the study serialises")
}

/// Every numeric key of a study's resolved table (controllers by name), for "did you mean".
fn numeric_keys(t: &toml::Table) -> Vec<String> {
    fn walk(v: &toml::Value, prefix: &str, out: &mut Vec<String>) {
        match v {
            toml::Value::Integer(_) | toml::Value::Float(_) => out.push(prefix.to_string()),
            toml::Value::Table(t) => {
                for (k, x) in t {
                    walk(x, &format!("{prefix}.{k}"), out);
                }
            }
            toml::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    walk(x, &format!("{prefix}.{i}"), out);
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    for (k, v) in t {
        if k == "controller" {
            if let Some(a) = v.as_array() {
                for c in a {
                    let name = c.get("name").and_then(|n| n.as_str()).unwrap_or_default();
                    walk(c, &format!("controller.{name}"), &mut out);
                    if let Some(ps) = c.get("params").and_then(|p| p.as_table()) {
                        out.extend(ps.keys().map(|p| format!("controller.{name}.{p}")));
                    }
                }
            }
            continue;
        }
        walk(v, k, &mut out);
    }
    out.retain(|k| {
        !NOT_SWEPT
            .iter()
            .any(|(p, _)| k == p || k.starts_with(&format!("{p}.")))
            && k != "study.samples"
    });
    out
}

/// Why `key` cannot be swept in `study`, as (message, hint); `None` when it can.
pub(crate) fn refusal(
    study: &Study,
    table: &toml::Table,
    key: &str,
) -> Option<(ErrorKind, String, String)> {
    for (p, why) in NOT_SWEPT {
        if key == p || key.starts_with(&format!("{p}.")) {
            return Some((
                ErrorKind::Invalid,
                format!("[sweep] `{key}` cannot be swept"),
                why.to_string(),
            ));
        }
    }
    if key == "study.samples" {
        return Some((
            ErrorKind::Invalid,
            format!("[sweep] `{key}` cannot be swept"),
            "every point runs the same samples; run the study with --samples N instead".into(),
        ));
    }
    if study
        .quantities
        .iter()
        .any(|q| q.name == canonical_key(key))
    {
        return Some((
            ErrorKind::Invalid,
            format!("[sweep] `{key}` is also drawn in [uncertainty]"),
            format!("a swept key must have one value per point: remove `{key}` from [uncertainty] (or sweep another key)"),
        ));
    }
    if lookup(table, key).is_none() {
        let keys = numeric_keys(table);
        let section = key.split('.').next().unwrap_or_default();
        let hint = if ["actuators", "control", "sensors", "current"].contains(&section)
            && !table.contains_key(section)
        {
            format!(
                "the study has no [{section}] table: add one (studies/README.md) to sweep its keys"
            )
        } else {
            suggest(key, keys.iter().map(String::as_str))
        };
        return Some((
            ErrorKind::UnknownKey,
            format!("[sweep] `{key}` is not a numeric key of this study"),
            hint,
        ));
    }
    None
}

/// The number at dotted `key` of a study's table ([`base_table`]).
pub(crate) fn value_of(t: &toml::Table, key: &str) -> Option<f64> {
    match lookup(t, key)? {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(f) => Some(*f),
        _ => None,
    }
}

/// `key` as it is written in the study's table: a law-file parameter's study key
/// `controller.<name>.<param>` is `controller.<name>.params.<param>` there (both are accepted).
fn table_key(t: &toml::Table, key: &str) -> String {
    let parts: Vec<&str> = key.split('.').collect();
    if let ["controller", c, p] = parts.as_slice() {
        let long = format!("controller.{c}.params.{p}");
        if lookup_exact(t, key).is_none() && lookup_exact(t, &long).is_some() {
            return long;
        }
    }
    key.to_string()
}

/// The study key of a law-file parameter written `controller.<name>.params.<param>`:
/// `controller.<name>.<param>` (the name `[uncertainty]` gives it); any other key as it is.
pub(crate) fn canonical_key(key: &str) -> String {
    match key.split('.').collect::<Vec<_>>().as_slice() {
        ["controller", c, "params", p] => format!("controller.{c}.{p}"),
        _ => key.to_string(),
    }
}

/// The value at dotted `key` (controllers by name or index; a law parameter by either key).
fn lookup<'t>(t: &'t toml::Table, key: &str) -> Option<&'t toml::Value> {
    lookup_exact(t, &table_key(t, key))
}

fn lookup_exact<'t>(t: &'t toml::Table, key: &str) -> Option<&'t toml::Value> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut here: &toml::Value = t.get(*parts.first()?)?;
    for (i, p) in parts.iter().enumerate().skip(1) {
        here = match here {
            toml::Value::Table(t) => t.get(*p)?,
            toml::Value::Array(a) => match p.parse::<usize>() {
                Ok(n) => a.get(n)?,
                Err(_) if i == 1 && parts[0] == "controller" => a
                    .iter()
                    .find(|c| c.get("name").and_then(|n| n.as_str()) == Some(p))?,
                Err(_) => return None,
            },
            _ => return None,
        };
    }
    matches!(here, toml::Value::Integer(_) | toml::Value::Float(_)).then_some(here)
}

fn lookup_mut<'t>(t: &'t mut toml::Table, key: &str) -> Option<&'t mut toml::Value> {
    let key = table_key(t, key);
    let parts: Vec<&str> = key.split('.').collect();
    let mut here: &mut toml::Value = t.get_mut(*parts.first()?)?;
    for (i, p) in parts.iter().enumerate().skip(1) {
        here = match here {
            toml::Value::Table(t) => t.get_mut(*p)?,
            toml::Value::Array(a) => match p.parse::<usize>() {
                Ok(n) => a.get_mut(n)?,
                Err(_) if i == 1 && parts[0] == "controller" => a
                    .iter_mut()
                    .find(|c| c.get("name").and_then(|n| n.as_str()) == Some(p))?,
                Err(_) => return None,
            },
            _ => return None,
        };
    }
    Some(here)
}

/// The study of one sweep point: `base` with every swept key set to `values` (one per axis), no
/// sweep of its own. The same seed, samples and quantities: the same draws as every other point.
pub fn point_study(base: &Study, values: &[f64]) -> Result<Study, StudyError> {
    let spec = base.sweep.as_ref().ok_or_else(|| {
        StudyError::new(
            ErrorKind::Invalid,
            &base.source_name,
            "the study has no [sweep]",
        )
    })?;
    let keys: Vec<String> = spec.axes.iter().map(|a| a.key.clone()).collect();
    let mut s = set_keys(base, &keys, values, "[sweep]")?;
    s.sweep = None;
    Ok(s)
}

/// `base` with every dotted key of `keys` set to its value of `values` (controllers by name or
/// index; a whole-number key takes whole numbers only), re-read and validated as a study, so a
/// value outside a key's domain is refused with the study's own message (prefixed by `what`, the
/// table that asked: `[sweep]`, `[tune]`). Its sweep and tune are dropped; the seed, samples and
/// quantities are `base`'s.
pub fn set_keys(
    base: &Study,
    keys: &[String],
    values: &[f64],
    what: &str,
) -> Result<Study, StudyError> {
    let mut table = base_table(base);
    let mut label = Vec::new();
    for (key, &v) in keys.iter().zip(values) {
        let slot = lookup_mut(&mut table, key).ok_or_else(|| {
            StudyError::new(
                ErrorKind::UnknownKey,
                &base.source_name,
                format!("{what} `{key}` is not a numeric key of this study"),
            )
        })?;
        *slot = match slot {
            toml::Value::Integer(_) => {
                if v.fract() != 0.0 || v.abs() > 9.0e15 {
                    return Err(StudyError::new(
                        ErrorKind::Invalid,
                        &base.source_name,
                        format!("{what} `{key}` = {v}: this key takes whole numbers"),
                    ));
                }
                toml::Value::Integer(v as i64)
            }
            _ => toml::Value::Float(v),
        };
        label.push(format!("{key} = {v}"));
    }
    let text = toml::to_string(&table).expect("a table serialises");
    let name = if what == "[sweep]" {
        format!("{} [sweep point {}]", base.source_name, label.join(", "))
    } else {
        format!("{} [{what} {}]", base.source_name, label.join(", "))
    };
    let mut s = super::parse_study(&text, &name).map_err(|e| {
        StudyError::new(
            ErrorKind::Invalid,
            &base.source_name,
            format!("{what} {}: {}", label.join(", "), e.message()),
        )
        .with_hint(e.hint().map(str::to_string))
    })?;
    s.source_name = base.source_name.clone();
    Ok(s)
}

pub(crate) type Span = std::ops::Range<usize>;

/// Reads `[sweep]` from the parsed document and checks it against `study` (which it is then
/// attached to): every error at its key or value, with a hint.
pub(crate) fn attach(
    mut study: Study,
    v: &toml::Spanned<toml::de::DeValue<'_>>,
    text: &str,
    file: &str,
) -> Result<Study, StudyError> {
    let err = |kind, span: &Span, msg: String, hint: Option<String>| {
        StudyError::new(kind, file, msg)
            .with_hint(hint)
            .at_offset(text, span.start)
    };
    let Some(t) = v.get_ref().as_table() else {
        return Err(err(
            ErrorKind::WrongType,
            &v.span(),
            "[sweep] must be a table of keys".into(),
            Some("write e.g. `[sweep]` then `\"funnel.rho.beta_inf\" = [0.5, 1.0, 2.0]`".into()),
        ));
    };
    let mut raw: Vec<(SweepAxis, Span)> = Vec::new();
    walk(t, "", &mut raw, &err)?;
    raw.sort_by_key(|(_, s)| s.start);
    if raw.is_empty() {
        return Err(err(
            ErrorKind::MissingKey,
            &v.span(),
            "[sweep] names no key".into(),
            Some(
                "write e.g. `\"funnel.rho.beta_inf\" = [0.5, 1.0, 2.0]`, or remove [sweep]".into(),
            ),
        ));
    }
    if raw.len() > MAX_AXES {
        return Err(err(
            ErrorKind::Invalid,
            &raw[MAX_AXES].1,
            format!(
                "[sweep] has {} keys; at most {MAX_AXES} are swept together",
                raw.len()
            ),
            Some("sweep one or two keys (a 2-D sweep is a grid of every pair)".into()),
        ));
    }
    if raw.len() == 2 && raw[0].0.key == raw[1].0.key {
        return Err(err(
            ErrorKind::Duplicate,
            &raw[1].1,
            format!("[sweep] `{}` is given twice", raw[1].0.key),
            None,
        ));
    }
    let table = base_table(&study);
    for (axis, span) in &raw {
        if let Some((kind, msg, hint)) = refusal(&study, &table, &axis.key) {
            return Err(err(kind, span, msg, Some(hint)));
        }
    }
    let spec = SweepSpec {
        axes: raw.iter().map(|(a, _)| a.clone()).collect(),
    };
    study.sweep = Some(spec.clone());
    // Every point must be a valid study: say which value is not, at its key.
    for k in 0..spec.n_points() {
        if let Err(e) = point_study(&study, &spec.point(k)) {
            let ix = spec.index(k);
            // The first axis whose value alone is refused, else the first.
            let at = (0..spec.axes.len())
                .find(|&i| {
                    let mut vals: Vec<f64> = spec.axes.iter().map(|a| a.values[0]).collect();
                    vals[i] = spec.axes[i].values[ix[i]];
                    point_study(&study, &vals).is_err()
                })
                .unwrap_or(0);
            return Err(err(
                ErrorKind::Invalid,
                &raw[at].1,
                e.message().to_string(),
                e.hint().map(str::to_string),
            ));
        }
    }
    Ok(study)
}

pub(crate) type ErrFn<'a> = dyn Fn(ErrorKind, &Span, String, Option<String>) -> StudyError + 'a;

const RANGE_KEYS: [&str; 5] = ["from", "to", "steps", "scale", "values"];

/// A TOML integer or float as f64 (`None` for anything else).
pub(crate) fn number(v: &toml::Spanned<toml::de::DeValue<'_>>) -> Option<f64> {
    match v.get_ref() {
        toml::de::DeValue::Integer(_) | toml::de::DeValue::Float(_) => {
            serde::Deserialize::deserialize(toml::de::ValueDeserializer::from(v.clone())).ok()
        }
        _ => None,
    }
}

fn walk(
    t: &toml::de::DeTable<'_>,
    prefix: &str,
    out: &mut Vec<(SweepAxis, Span)>,
    err: &ErrFn,
) -> Result<(), StudyError> {
    for (k, v) in t.iter() {
        let name = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        let span = k.span();
        match v.get_ref() {
            toml::de::DeValue::Array(a) => {
                let values = list(a, &name, err)?;
                out.push((
                    SweepAxis {
                        key: name,
                        values,
                        log: false,
                    },
                    span,
                ));
            }
            toml::de::DeValue::Table(inner)
                if inner.keys().any(|x| RANGE_KEYS.contains(&x.get_ref().as_ref())) =>
            {
                out.push((range(inner, &name, &v.span(), err)?, span));
            }
            toml::de::DeValue::Table(inner) => walk(inner, &name, out, err)?,
            _ => {
                return Err(err(
                    ErrorKind::WrongType,
                    &v.span(),
                    format!("[sweep] `{name}`: expected a list of values or a range"),
                    Some(format!(
                        "write `\"{name}\" = [v1, v2, ...]` or `\"{name}\" = {{ from = A, to = B, steps = N, scale = \"linear\" }}`"
                    )),
                ))
            }
        }
    }
    Ok(())
}

fn list(
    a: &[toml::Spanned<toml::de::DeValue<'_>>],
    name: &str,
    err: &ErrFn,
) -> Result<Vec<f64>, StudyError> {
    let mut values = Vec::with_capacity(a.len());
    for x in a {
        match number(x) {
            Some(f) if f.is_finite() => {
                if values.contains(&f) {
                    return Err(err(
                        ErrorKind::Duplicate,
                        &x.span(),
                        format!("[sweep] `{name}`: the value {f} is listed twice"),
                        None,
                    ));
                }
                values.push(f);
            }
            _ => {
                return Err(err(
                    ErrorKind::WrongType,
                    &x.span(),
                    format!("[sweep] `{name}`: every value must be a finite number"),
                    None,
                ))
            }
        }
    }
    if values.len() < 2 || values.len() > MAX_STEPS {
        let at = a.first().map_or(0..0, |x| x.span());
        return Err(err(
            ErrorKind::Invalid,
            &at,
            format!(
                "[sweep] `{name}` lists {} values; a sweep needs 2 to {MAX_STEPS}",
                values.len()
            ),
            Some(
                "list at least two values (a single value is a plain study: set the key instead)"
                    .into(),
            ),
        ));
    }
    Ok(values)
}

/// Checks the keys of a range table `t` (of key `name`) against `allowed` and reads its `scale`
/// (`true`: log; default linear), every error at its place, prefixed by `what` (`[sweep]`,
/// `[tune]`).
pub(crate) fn range_scale(
    t: &toml::de::DeTable<'_>,
    name: &str,
    allowed: &[&str],
    what: &str,
    err: &ErrFn,
) -> Result<bool, StudyError> {
    for (k, _) in t.iter() {
        let key = k.get_ref().as_ref();
        if !allowed.contains(&key) {
            return Err(err(
                ErrorKind::UnknownKey,
                &k.span(),
                format!("{what} `{name}`: unknown key `{key}` in a range"),
                Some(suggest(key, allowed.iter().copied())),
            ));
        }
    }
    match t.get_key_value("scale") {
        None => Ok(false),
        Some((_, v)) => match v.get_ref().as_str() {
            Some("linear") => Ok(false),
            Some("log") => Ok(true),
            _ => Err(err(
                ErrorKind::UnknownName,
                &v.span(),
                format!("{what} `{name}`: scale must be \"linear\" or \"log\""),
                v.get_ref().as_str().map(|s| suggest(s, ["linear", "log"])),
            )),
        },
    }
}

fn range(
    t: &toml::de::DeTable<'_>,
    name: &str,
    span: &Span,
    err: &ErrFn,
) -> Result<SweepAxis, StudyError> {
    let log = range_scale(t, name, &RANGE_KEYS, "[sweep]", err)?;
    if let Some((_, v)) = t.get_key_value("values") {
        if t.contains_key("from") || t.contains_key("to") || t.contains_key("steps") {
            return Err(err(
                ErrorKind::Invalid,
                &v.span(),
                format!("[sweep] `{name}`: give either `values` or `from`, `to`, `steps`"),
                None,
            ));
        }
        let Some(a) = v.get_ref().as_array() else {
            return Err(err(
                ErrorKind::WrongType,
                &v.span(),
                format!("[sweep] `{name}`: `values` must be a list of numbers"),
                None,
            ));
        };
        let values = list(a, name, err)?;
        if log && values.iter().any(|&x| x <= 0.0) {
            return Err(err(
                ErrorKind::Invalid,
                &v.span(),
                format!("[sweep] `{name}`: a log scale needs values > 0"),
                Some("use scale = \"linear\", or positive values".into()),
            ));
        }
        return Ok(SweepAxis {
            key: name.to_string(),
            values,
            log,
        });
    }
    let get = |key: &str| -> Result<(f64, Span), StudyError> {
        match t.get_key_value(key) {
            None => Err(err(
                ErrorKind::MissingKey,
                span,
                format!("[sweep] `{name}`: a range needs `{key}`"),
                Some(
                    "write `{ from = A, to = B, steps = N }` (scale = \"linear\" or \"log\")"
                        .into(),
                ),
            )),
            Some((_, v)) => match number(v) {
                Some(x) if x.is_finite() => Ok((x, v.span())),
                _ => Err(err(
                    ErrorKind::WrongType,
                    &v.span(),
                    format!("[sweep] `{name}`: `{key}` must be a finite number"),
                    None,
                )),
            },
        }
    };
    let (from, from_span) = get("from")?;
    let (to, to_span) = get("to")?;
    let (steps, steps_span) = get("steps")?;
    if steps.fract() != 0.0 || steps < 2.0 || steps > MAX_STEPS as f64 {
        return Err(err(
            ErrorKind::Invalid,
            &steps_span,
            format!("[sweep] `{name}`: steps = {steps}; a range needs a whole number of 2 to {MAX_STEPS} steps"),
            Some("steps counts the values, both ends included: steps = 2 is just `from` and `to`".into()),
        ));
    }
    if from == to {
        return Err(err(
            ErrorKind::Invalid,
            &to_span,
            format!("[sweep] `{name}`: from = to = {from}; a range needs two different ends"),
            None,
        ));
    }
    if log && (from <= 0.0 || to <= 0.0) {
        let at = if from <= 0.0 { from_span } else { to_span };
        return Err(err(
            ErrorKind::Invalid,
            &at,
            format!("[sweep] `{name}`: a log range from {from} to {to} reaches or crosses zero"),
            Some("a log scale needs both ends > 0: use scale = \"linear\", or move the range off zero".into()),
        ));
    }
    Ok(SweepAxis {
        key: name.to_string(),
        values: range_values(from, to, steps as usize, log),
        log,
    })
}

/// `[sweep]` as written in a resolved file: every axis as an explicit list (with its scale when
/// log), which [`attach`] reads back to an equal spec.
pub(crate) fn to_table(spec: &SweepSpec) -> Vec<(String, toml::Value)> {
    let mut t = Vec::new();
    for a in &spec.axes {
        let values = toml::Value::Array(a.values.iter().map(|&v| toml::Value::Float(v)).collect());
        let v = if a.log {
            let mut r = toml::Table::new();
            r.insert("values".into(), values);
            r.insert("scale".into(), toml::Value::String("log".into()));
            toml::Value::Table(r)
        } else {
            values
        };
        t.push((a.key.clone(), v));
    }
    t
}

/// (points, runs of one point, runs of the sweep): a sweep of P points costs P times one point.
pub fn cost(study: &Study) -> (usize, u64, u64) {
    let p = study.sweep.as_ref().map_or(1, SweepSpec::n_points);
    let one = study.samples as u64 * study.controllers.len() as u64;
    (p, one, p as u64 * one)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_enumerate_the_grid_first_axis_slowest() {
        let spec = SweepSpec {
            axes: vec![
                SweepAxis {
                    key: "a".into(),
                    values: vec![1.0, 2.0],
                    log: false,
                },
                SweepAxis {
                    key: "b".into(),
                    values: vec![10.0, 20.0, 30.0],
                    log: false,
                },
            ],
        };
        assert_eq!(spec.n_points(), 6);
        let pts: Vec<Vec<f64>> = (0..6).map(|k| spec.point(k)).collect();
        assert_eq!(pts[0], vec![1.0, 10.0]);
        assert_eq!(pts[2], vec![1.0, 30.0]);
        assert_eq!(pts[3], vec![2.0, 10.0]);
        assert_eq!(pts[5], vec![2.0, 30.0]);
        assert_eq!(spec.index(4), vec![1, 1]);
    }

    #[test]
    fn ranges_include_both_ends_and_space_evenly() {
        let lin = range_values(1.0, 3.0, 5, false);
        assert_eq!(lin, vec![1.0, 1.5, 2.0, 2.5, 3.0]);
        let log = range_values(0.01, 100.0, 5, true);
        assert_eq!(log[0], 0.01);
        assert_eq!(log[4], 100.0);
        for (got, want) in log.iter().zip([0.01, 0.1, 1.0, 10.0, 100.0]) {
            assert!((got / want - 1.0).abs() < 1e-12, "{got} vs {want}");
        }
        // Descending ranges are ranges too.
        assert_eq!(range_values(2.0, 1.0, 3, false), vec![2.0, 1.5, 1.0]);
    }
}
