//! `[tune]`: the gains (or any other numeric keys that `[sweep]` accepts) that `auvmc tune` moves,
//! each within a range, the controller whose runs judge them, the objective, the training and
//! validation sample counts and the search budget.
//!
//! ```toml
//! [tune]
//! controller = "tblf"
//! params = { "controller.tblf.theta.k" = { from = 0.5, to = 20.0, scale = "log" } }
//! objective = "p_breach_or_diverge"   # or "p_leave_funnel", "settle_p95.<rho|theta|psi>"
//! samples = 256                       # training samples per candidate (the same for all)
//! validate = 2000                     # fresh samples for the final check
//! budget = 3000                       # candidates evaluated in all
//! population = 16                     # candidates per generation (one CMA-ES generation)
//! ```
//!
//! A key is refused for the reasons a swept key is (`super::sweep`): not a numeric key of the
//! study (with a did-you-mean), drawn in `[uncertainty]`, or in a section that changes no run.
//! Both ends of its range must make a valid study (the key's own domain), `from < to`, and a log
//! range must stay above 0.

use super::error::{suggest, ErrorKind, StudyError};
use super::Study;

/// Most tuned keys.
pub const MAX_PARAMS: usize = 16;
/// Most candidates per generation.
pub const MAX_POPULATION: usize = 4096;
/// The default population (candidates per generation).
pub const DEFAULT_POPULATION: usize = 16;

/// The runs a probability objective counts (as the requirements of the same names do).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// Every status but `ok`.
    LeaveFunnel,
    /// `barrier_breached` or `diverged`.
    BreachOrDiverge,
}

/// What a candidate is judged by (on the tuned controller's training runs), smaller is better.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// The fraction of runs with the event: `p_leave_funnel` or `p_breach_or_diverge`.
    Probability(Event),
    /// The 95th percentile of one error channel's settling time [s] (`settle_p95.<ch>`), a run
    /// that did not settle or stopped counting as infinitely slow.
    SettleP95(crate::channels::ErrorChannel),
}

impl Objective {
    /// The names an objective is written as.
    pub const NAMES: [&'static str; 5] = [
        "p_breach_or_diverge",
        "p_leave_funnel",
        "settle_p95.rho",
        "settle_p95.theta",
        "settle_p95.psi",
    ];

    pub fn parse(s: &str) -> Option<Objective> {
        use crate::channels::ErrorChannel;
        Some(match s {
            "p_breach_or_diverge" => Objective::Probability(Event::BreachOrDiverge),
            "p_leave_funnel" => Objective::Probability(Event::LeaveFunnel),
            _ => {
                let ch = s.strip_prefix("settle_p95.")?;
                Objective::SettleP95(ErrorChannel::ALL.into_iter().find(|c| c.name() == ch)?)
            }
        })
    }

    pub fn name(self) -> String {
        match self {
            Objective::Probability(Event::LeaveFunnel) => "p_leave_funnel".into(),
            Objective::Probability(Event::BreachOrDiverge) => "p_breach_or_diverge".into(),
            Objective::SettleP95(ch) => format!("settle_p95.{}", ch.name()),
        }
    }
}

/// One tuned key and its range.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TuneParam {
    /// A dotted key of the study (as `[sweep]` takes it).
    pub key: String,
    pub from: f64,
    pub to: f64,
    /// Searched in the logarithm (both ends > 0).
    pub log: bool,
}

impl TuneParam {
    /// The value at `t` in [0, 1] of the range (in the logarithm on a log scale; the ends exact).
    pub fn at(&self, t: f64) -> f64 {
        if t <= 0.0 {
            return self.from;
        }
        if t >= 1.0 {
            return self.to;
        }
        if self.log {
            (self.from.ln() + t * (self.to.ln() - self.from.ln())).exp()
        } else {
            self.from + t * (self.to - self.from)
        }
    }

    /// Where `v` lies in the range, in [0, 1] (the inverse of [`TuneParam::at`]).
    pub fn position(&self, v: f64) -> f64 {
        let t = if self.log {
            (v.ln() - self.from.ln()) / (self.to.ln() - self.from.ln())
        } else {
            (v - self.from) / (self.to - self.from)
        };
        t.clamp(0.0, 1.0)
    }
}

/// `[tune]`, resolved.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TuneSpec {
    /// The controller whose runs judge a candidate (its name in the study).
    pub controller: String,
    /// The tuned keys, in the order of the file.
    pub params: Vec<TuneParam>,
    pub objective: Objective,
    /// Training samples per candidate (samples `0 .. samples` of the study's seed).
    pub samples: u32,
    /// Fresh samples of the validation run.
    pub validate: u32,
    /// Candidates evaluated in all.
    pub budget: usize,
    /// Candidates per generation.
    pub population: usize,
}

impl serde::Serialize for Objective {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.name())
    }
}

impl<'de> serde::Deserialize<'de> for Objective {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        Objective::parse(&s)
            .ok_or_else(|| serde::de::Error::custom(format!("unknown objective `{s}`")))
    }
}

use super::sweep::Span;

const TUNE_KEYS: [&str; 7] = [
    "controller",
    "params",
    "objective",
    "samples",
    "validate",
    "budget",
    "population",
];
const RANGE_KEYS: [&str; 3] = ["from", "to", "scale"];

/// Reads `[tune]` from the parsed document and checks it against `study` (which it is then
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
            "[tune] must be a table".into(),
            Some("write `[tune]` then `controller = \"...\"` and `params = { ... }`".into()),
        ));
    };
    for (k, _) in t.iter() {
        if !TUNE_KEYS.contains(&k.get_ref().as_ref()) {
            return Err(err(
                ErrorKind::UnknownKey,
                &k.span(),
                format!("[tune]: unknown key `{}`", k.get_ref()),
                Some(suggest(k.get_ref(), TUNE_KEYS)),
            ));
        }
    }
    let names: Vec<&str> = study.controllers.iter().map(|c| c.name.as_str()).collect();
    let controller = match t.get_key_value("controller") {
        None => {
            return Err(err(
                ErrorKind::MissingKey,
                &v.span(),
                "[tune] needs `controller`: the controller whose gains move".into(),
                Some(format!("one of: {}", names.join(", "))),
            ))
        }
        Some((_, c)) => match c.get_ref().as_str() {
            Some(s) if names.contains(&s) => s.to_string(),
            Some(s) => {
                return Err(err(
                    ErrorKind::UnknownName,
                    &c.span(),
                    format!("[tune] controller `{s}` is not a controller of this study"),
                    Some(suggest(s, names.iter().copied())),
                ))
            }
            None => {
                return Err(err(
                    ErrorKind::WrongType,
                    &c.span(),
                    "[tune] controller must be a controller's name (a string)".into(),
                    Some(format!("one of: {}", names.join(", "))),
                ))
            }
        },
    };
    let objective = match t.get_key_value("objective") {
        None => Objective::Probability(Event::BreachOrDiverge),
        Some((_, o)) => match o.get_ref().as_str().map(|s| (s, Objective::parse(s))) {
            Some((_, Some(obj))) => obj,
            Some((s, None)) => {
                return Err(err(
                    ErrorKind::UnknownName,
                    &o.span(),
                    format!("[tune] objective `{s}` is not one auvmc knows"),
                    Some(suggest(s, Objective::NAMES)),
                ))
            }
            None => {
                return Err(err(
                    ErrorKind::WrongType,
                    &o.span(),
                    "[tune] objective must be a string".into(),
                    Some(format!("one of: {}", Objective::NAMES.join(", "))),
                ))
            }
        },
    };
    let count =
        |key: &str, default: u64, lo: u64, hi: u64, what: &str| -> Result<u64, StudyError> {
            let Some((_, x)) = t.get_key_value(key) else {
                return Ok(default);
            };
            match whole(x) {
                Some(n) if (lo..=hi).contains(&n) => Ok(n),
                Some(n) => Err(err(
                    ErrorKind::Invalid,
                    &x.span(),
                    format!("[tune] {key} = {n}: {what} must be {lo} to {hi}"),
                    Some(match key {
                        "budget" => "the candidates evaluated in all, e.g. 3000".into(),
                        "population" => format!(
                            "candidates per generation; {DEFAULT_POPULATION} is a good start"
                        ),
                        _ => "e.g. 256 training samples and 2000 validation samples".into(),
                    }),
                )),
                None => Err(err(
                    ErrorKind::WrongType,
                    &x.span(),
                    format!("[tune] {key} must be a whole number"),
                    None,
                )),
            }
        };
    let samples = count("samples", 256, 1, u32::MAX as u64, "the training samples")? as u32;
    let validate = count(
        "validate",
        2000,
        1,
        u32::MAX as u64,
        "the validation samples",
    )? as u32;
    let budget = count("budget", 3000, 1, 10_000_000, "the budget")? as usize;
    let population = count(
        "population",
        DEFAULT_POPULATION as u64,
        2,
        MAX_POPULATION as u64,
        "the population",
    )? as usize;
    // The keys and their ranges.
    let Some((pk, pv)) = t.get_key_value("params") else {
        return Err(err(
            ErrorKind::MissingKey,
            &v.span(),
            "[tune] needs `params`: the keys to tune and their ranges".into(),
            Some("write e.g. `params = { \"controller.tblf.theta.k\" = { from = 0.5, to = 20.0, scale = \"log\" } }`".into()),
        ));
    };
    let Some(pt) = pv.get_ref().as_table() else {
        return Err(err(
            ErrorKind::WrongType,
            &pv.span(),
            "[tune] params must be a table of keys and ranges".into(),
            None,
        ));
    };
    let mut raw: Vec<(TuneParam, Span, Span, Span)> = Vec::new();
    walk(pt, "", &mut raw, &err)?;
    raw.sort_by_key(|(_, s, _, _)| s.start);
    if raw.is_empty() {
        return Err(err(
            ErrorKind::MissingKey,
            &pk.span(),
            "[tune] params names no key".into(),
            Some("name at least one key with its range `{ from = A, to = B }`".into()),
        ));
    }
    if raw.len() > MAX_PARAMS {
        return Err(err(
            ErrorKind::Invalid,
            &raw[MAX_PARAMS].1,
            format!(
                "[tune] params has {} keys; at most {MAX_PARAMS} are tuned together",
                raw.len()
            ),
            None,
        ));
    }
    let table = super::sweep::base_table(&study);
    for (i, (p, span, from_span, to_span)) in raw.iter().enumerate() {
        if raw[..i].iter().any(|(q, _, _, _)| q.key == p.key) {
            return Err(err(
                ErrorKind::Duplicate,
                span,
                format!("[tune] `{}` is given twice", p.key),
                None,
            ));
        }
        if let Some((kind, msg, hint)) = super::sweep::refusal(&study, &table, &p.key) {
            let msg = msg
                .replace("[sweep]", "[tune]")
                .replace("cannot be swept", "cannot be tuned");
            return Err(err(kind, span, msg, Some(hint)));
        }
        // Both ends must make a valid study (the key's own domain).
        for (v, at) in [(p.from, from_span), (p.to, to_span)] {
            if let Err(e) =
                super::sweep::set_keys(&study, std::slice::from_ref(&p.key), &[v], "[tune]")
            {
                return Err(err(
                    ErrorKind::Invalid,
                    at,
                    e.message().to_string(),
                    Some(e.hint().map(str::to_string).unwrap_or_else(|| {
                        "keep the range inside the key's domain (studies/README.md)".into()
                    })),
                ));
            }
        }
    }
    // The validation run must be able to pass: with no failure at all, the one-sided upper
    // Clopper-Pearson limit of each probability requirement on the tuned controller must fall
    // below its limit.
    let applies = study.requirements.controllers.is_empty()
        || study.requirements.controllers.contains(&controller);
    if applies {
        let need = validation_needed(&study.requirements);
        if let (Some((n, what)), Some((_, vs))) = (need.clone(), t.get_key_value("validate")) {
            if (validate as u64) < n {
                return Err(err(
                    ErrorKind::Invalid,
                    &vs.span(),
                    format!("[tune] validate = {validate}: the validation run cannot show {what} with fewer than {n} samples"),
                    Some(format!("validate = {n} or more (even with no failure, {validate} runs leave the upper limit above the requirement)")),
                ));
            }
        } else if let Some((n, what)) = need {
            if (validate as u64) < n {
                return Err(err(
                    ErrorKind::Invalid,
                    &v.span(),
                    format!("[tune] validate = {validate} (the default): the validation run cannot show {what} with fewer than {n} samples"),
                    Some(format!("set validate = {n} or more")),
                ));
            }
        }
    }
    study.tune = Some(TuneSpec {
        controller,
        params: raw.into_iter().map(|(p, _, _, _)| p).collect(),
        objective,
        samples,
        validate,
        budget,
        population,
    });
    Ok(study)
}

/// The fewest validation samples with which every probability requirement can pass (no failure
/// at all and the one-sided upper Clopper-Pearson limit below the requirement, as the verdict
/// judges it), and the requirement that needs
/// them; `None` when no probability requirement is stated.
pub fn validation_needed(r: &super::Requirements) -> Option<(u64, String)> {
    let c = r.confidence;
    let mut out: Option<(u64, String)> = None;
    for (limit, name) in [
        (r.max_p_leave_funnel, "P(leave funnel)"),
        (r.max_p_breach_or_diverge, "P(breach or diverge)"),
    ] {
        let Some(p) = limit else { continue };
        let n = super::Requirements::runs_to_show_below(p, c);
        if out.as_ref().is_none_or(|(m, _)| n > *m) {
            out = Some((n, format!("{name} < {p} at {}% confidence", c * 100.0)));
        }
    }
    if r.has_p95_bounds() {
        let n = super::Requirements::runs_to_bound_p95(c);
        if out.as_ref().is_none_or(|(m, _)| n > *m) {
            out = Some((
                n,
                format!("a 95th-percentile bound at {}% confidence", c * 100.0),
            ));
        }
    }
    out
}

/// `base` with the tuned keys at `values`, run on `samples` samples of `seed` by the tuned
/// controller alone (the validation and baseline runs of `auvmc tune`): the requirements judge
/// that controller (they are dropped when the study names others only). No `[tune]`, no
/// `[sweep]`. When the study cannot lose its other controllers (a quantity drawn on one of
/// them), they stay.
pub fn fixed_study(
    base: &Study,
    spec: &TuneSpec,
    values: &[f64],
    samples: u32,
    seed: u64,
) -> Result<Study, StudyError> {
    let keys: Vec<String> = spec.params.iter().map(|p| p.key.clone()).collect();
    let mut s = super::sweep::set_keys(base, &keys, values, "[tune]")?;
    s.samples = samples;
    s.seed = seed;
    let r = &mut s.requirements;
    if !r.controllers.is_empty() && !r.controllers.contains(&spec.controller) {
        r.max_p_leave_funnel = None;
        r.max_p_breach_or_diverge = None;
        r.max_settling_p95_s = [None; 3];
        r.max_settling_p95_bound_s = [None; 3];
        r.max_iae_p95 = [None; 3];
        r.max_peak_input_p95 = [None; 3];
        r.controllers.clear();
    } else {
        r.controllers = vec![spec.controller.clone()];
    }
    let mut alone = s.clone();
    alone.controllers.retain(|c| c.name == spec.controller);
    let text = alone.resolved_toml();
    match super::parse_study(&text, &base.source_name) {
        Ok(mut a) => {
            a.source_name = base.source_name.clone();
            Ok(a)
        }
        Err(_) => Ok(s),
    }
}

fn whole(v: &toml::Spanned<toml::de::DeValue<'_>>) -> Option<u64> {
    match v.get_ref() {
        toml::de::DeValue::Integer(_) => {
            let n: i64 =
                serde::Deserialize::deserialize(toml::de::ValueDeserializer::from(v.clone()))
                    .ok()?;
            u64::try_from(n).ok()
        }
        _ => None,
    }
}

use super::sweep::{number, ErrFn};

/// The ranges of `params` (a nested table whose leaves are `{ from, to, scale }`), each with the
/// spans of its key, `from` and `to`.
fn walk(
    t: &toml::de::DeTable<'_>,
    prefix: &str,
    out: &mut Vec<(TuneParam, Span, Span, Span)>,
    err: &ErrFn,
) -> Result<(), StudyError> {
    for (k, v) in t.iter() {
        let name = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        match v.get_ref() {
            toml::de::DeValue::Table(inner)
                if inner.keys().any(|x| RANGE_KEYS.contains(&x.get_ref().as_ref())) =>
            {
                out.push(range(inner, &name, &k.span(), &v.span(), err)?);
            }
            toml::de::DeValue::Table(inner) => walk(inner, &name, out, err)?,
            _ => {
                return Err(err(
                    ErrorKind::WrongType,
                    &v.span(),
                    format!("[tune] `{name}`: expected a range `{{ from = A, to = B }}`"),
                    Some(format!(
                        "write `\"{name}\" = {{ from = A, to = B, scale = \"linear\" }}` (or scale = \"log\")"
                    )),
                ))
            }
        }
    }
    Ok(())
}

fn range(
    t: &toml::de::DeTable<'_>,
    name: &str,
    key_span: &Span,
    span: &Span,
    err: &ErrFn,
) -> Result<(TuneParam, Span, Span, Span), StudyError> {
    let log = super::sweep::range_scale(t, name, &RANGE_KEYS, "[tune]", err)?;
    let get = |key: &str| -> Result<(f64, Span), StudyError> {
        match t.get_key_value(key) {
            None => Err(err(
                ErrorKind::MissingKey,
                span,
                format!("[tune] `{name}`: a range needs `{key}`"),
                Some("write `{ from = A, to = B }` (scale = \"linear\" or \"log\")".into()),
            )),
            Some((_, v)) => match number(v) {
                Some(x) if x.is_finite() => Ok((x, v.span())),
                _ => Err(err(
                    ErrorKind::WrongType,
                    &v.span(),
                    format!("[tune] `{name}`: `{key}` must be a finite number"),
                    None,
                )),
            },
        }
    };
    let (from, from_span) = get("from")?;
    let (to, to_span) = get("to")?;
    if from >= to {
        return Err(err(
            ErrorKind::Invalid,
            &to_span,
            format!("[tune] `{name}`: from = {from} is not below to = {to}"),
            Some("a range goes from its smaller end to its larger one".into()),
        ));
    }
    if log && from <= 0.0 {
        return Err(err(
            ErrorKind::Invalid,
            &from_span,
            format!("[tune] `{name}`: a log range from {from} to {to} reaches or crosses zero"),
            Some("a log scale needs both ends > 0: use scale = \"linear\", or move the range off zero".into()),
        ));
    }
    Ok((
        TuneParam {
            key: name.to_string(),
            from,
            to,
            log,
        },
        key_span.clone(),
        from_span,
        to_span,
    ))
}

/// `[tune]` as written in a resolved file (which [`attach`] reads back to an equal spec).
pub(crate) fn to_lines(spec: &TuneSpec) -> Vec<String> {
    let q = |s: &str| toml::Value::String(s.to_string()).to_string();
    let f = |x: f64| toml::Value::Float(x).to_string();
    let mut out = vec![
        format!("controller = {}", q(&spec.controller)),
        format!("objective = {}", q(&spec.objective.name())),
        format!("samples = {}", spec.samples),
        format!("validate = {}", spec.validate),
        format!("budget = {}", spec.budget),
        format!("population = {}", spec.population),
        String::new(),
        "[tune.params]".to_string(),
    ];
    for p in &spec.params {
        out.push(format!(
            "{} = {{ from = {}, to = {}, scale = {} }}",
            q(&p.key),
            f(p.from),
            f(p.to),
            q(if p.log { "log" } else { "linear" })
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_range_maps_its_ends_exactly_and_inverts() {
        for log in [false, true] {
            let p = TuneParam {
                key: "k".into(),
                from: 0.5,
                to: 20.0,
                log,
            };
            assert_eq!(p.at(0.0), 0.5);
            assert_eq!(p.at(1.0), 20.0);
            assert_eq!(p.at(-3.0), 0.5);
            for t in [0.1, 0.37, 0.5, 0.9] {
                assert!((p.position(p.at(t)) - t).abs() < 1e-12, "{log} {t}");
            }
            // The middle of a log range is the geometric mean.
            let mid = p.at(0.5);
            let want = if log { (0.5f64 * 20.0).sqrt() } else { 10.25 };
            assert!((mid - want).abs() < 1e-12, "{mid} vs {want}");
        }
    }

    #[test]
    fn objectives_round_trip_their_names() {
        for n in Objective::NAMES {
            assert_eq!(Objective::parse(n).unwrap().name(), n);
        }
        assert_eq!(Objective::parse("p_breach"), None);
        assert_eq!(Objective::parse("settle_p95.x"), None);
    }
}
