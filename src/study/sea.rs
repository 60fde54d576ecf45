//! The study's loop at sea: the `[actuators]`, `[control]`, `[sensors]` and `[current]` tables
//! (docs/model.md#14-the-loop-at-sea; every key in studies/README.md).
//!
//! The per-sample keys are the fields of [`crate::sea_fields!`] (their names, units, defaults and
//! ranges come from that one list, [`SEA_FIELDS`]); the schedule keys (`control.rate_hz`,
//! `control.delay_samples`, `sensors.<group>.rate_hz`) are the same for every sample. The tables
//! are read as TOML tables and walked here, so that an unknown key gets a "did you mean" from the
//! same list and its position in the file.

use super::error::{closest, ErrorKind, Issue, Path};
use super::quantity::QuantityRef;
use super::Study;
use crate::sea::{
    sea_field, Schedule, SeaParams, MAX_DELAY_SAMPLES, N_SENSOR_GROUPS, SEA_FIELDS, SENSOR_GROUPS,
};

/// The four tables of a study, resolved.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SeaSpec {
    /// The nominal per-sample parameters (every key not given at its default).
    pub params: SeaParams<f64>,
    /// `control.rate_hz` [Hz]; `None`: the continuous controller.
    pub control_rate_hz: Option<f64>,
    /// `control.delay_samples` (default 0).
    pub delay_samples: u32,
    /// `sensors.<group>.rate_hz` [Hz] per group of [`SENSOR_GROUPS`]; `None`: the truth.
    pub sensor_rate_hz: [Option<f64>; N_SENSOR_GROUPS],
    /// Which tables the study has.
    pub actuators: bool,
    pub current: bool,
    /// Which sensor groups have any key (a group with noise keys and no rate is an error).
    pub sensor_keys: [bool; N_SENSOR_GROUPS],
}

impl Default for SeaSpec {
    fn default() -> Self {
        SeaSpec {
            params: SeaParams::default(),
            control_rate_hz: None,
            delay_samples: 0,
            sensor_rate_hz: [None; N_SENSOR_GROUPS],
            actuators: false,
            current: false,
            sensor_keys: [false; N_SENSOR_GROUPS],
        }
    }
}

/// Plant steps of `dt_s` in the period `1 / rate_hz`, when that is a whole number.
fn whole_steps(rate_hz: f64, dt_s: f64) -> Option<u32> {
    let n = 1.0 / (rate_hz * dt_s);
    let r = n.round();
    ((n - r).abs() <= 1e-9 * r.max(1.0) && r >= 1.0 && r < u32::MAX as f64).then_some(r as u32)
}

impl SeaSpec {
    /// The schedule in plant steps of `dt_s` (for a validated study).
    pub fn schedule(&self, dt_s: f64) -> Schedule {
        Schedule {
            sample_steps: self
                .control_rate_hz
                .map_or(0, |r| whole_steps(r, dt_s).unwrap_or(0)),
            delay_samples: self.delay_samples,
            sensor_steps: self
                .sensor_rate_hz
                .map(|r| r.map_or(0, |r| whole_steps(r, dt_s).unwrap_or(0))),
            actuators: self.actuators,
            current: self.current,
        }
    }

    /// Whether the study says anything of the loop at sea.
    pub fn any(&self) -> bool {
        self.actuators
            || self.current
            || self.control_rate_hz.is_some()
            || self.sensor_keys.iter().any(|&x| x)
    }
}

/// The keys a table knows: its per-sample fields and its schedule keys.
fn known_keys(table: &str) -> Vec<String> {
    let mut v: Vec<String> = SEA_FIELDS
        .iter()
        .filter(|f| f.key.split('.').next() == Some(table))
        .map(|f| f.key.to_string())
        .collect();
    match table {
        "control" => v.extend(["control.rate_hz".into(), "control.delay_samples".into()]),
        "sensors" => v.extend(SENSOR_GROUPS.iter().map(|g| format!("sensors.{g}.rate_hz"))),
        _ => {}
    }
    v
}

/// The leaves of table `t` as `(prefix.key.subkey..., value)`.
pub(crate) fn flatten(prefix: &str, t: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in t {
        let name = format!("{prefix}.{k}");
        match v {
            toml::Value::Table(inner) => flatten(&name, inner, out),
            other => out.push((name, other.clone())),
        }
    }
}

/// The path of a dotted key.
pub(crate) fn path_of(key: &str) -> Path {
    let parts: Vec<&str> = key.split('.').collect();
    Path::of(&parts)
}

/// The number of key `key` (a float or an integer), or a wrong-type issue at it.
pub(crate) fn number(key: &str, v: &toml::Value) -> Result<f64, Issue> {
    match v {
        toml::Value::Float(x) => Ok(*x),
        toml::Value::Integer(i) => Ok(*i as f64),
        other => Err(Issue::invalid(
            path_of(key),
            format!("`{key}` must be a number, found a {}", other.type_str()),
        )
        .kind(ErrorKind::WrongType)),
    }
}

/// Reads the four tables as written (absent tables: the ideal loop).
pub(crate) fn resolve(tables: [(&str, Option<&toml::Table>); 4]) -> Result<SeaSpec, Issue> {
    let mut spec = SeaSpec::default();
    let mut values = spec.params.to_array();
    for (name, table) in tables {
        let Some(t) = table else { continue };
        match name {
            "actuators" => spec.actuators = true,
            "current" => spec.current = true,
            _ => {}
        }
        let mut leaves = Vec::new();
        flatten(name, t, &mut leaves);
        for (key, v) in leaves {
            if let Some(i) = sea_field(&key) {
                values[i] = number(&key, &v)?;
                if let Some(g) = sensor_group(&key) {
                    spec.sensor_keys[g] = true;
                }
                continue;
            }
            if key == "control.rate_hz" {
                spec.control_rate_hz = Some(number(&key, &v)?);
                continue;
            }
            if key == "control.delay_samples" {
                spec.delay_samples = match v {
                    toml::Value::Integer(i) if (0..=MAX_DELAY_SAMPLES as i64).contains(&i) => i as u32,
                    toml::Value::Integer(i) => {
                        return Err(Issue::invalid(
                            path_of(&key),
                            format!("control.delay_samples = {i} is outside 0 ..= {MAX_DELAY_SAMPLES}"),
                        )
                        .hint("the delay line holds at most MAX_DELAY_SAMPLES commands; a longer delay is a slower control rate"))
                    }
                    other => {
                        return Err(Issue::invalid(
                            path_of(&key),
                            format!("control.delay_samples must be a whole number of samples, found a {}", other.type_str()),
                        )
                        .kind(ErrorKind::WrongType))
                    }
                };
                continue;
            }
            if let Some(g) = key
                .strip_prefix("sensors.")
                .and_then(|r| r.strip_suffix(".rate_hz"))
                .and_then(|g| SENSOR_GROUPS.iter().position(|x| *x == g))
            {
                spec.sensor_rate_hz[g] = Some(number(&key, &v)?);
                spec.sensor_keys[g] = true;
                continue;
            }
            let known = known_keys(name);
            let hint = match closest(&key, known.iter().map(|s| s.as_str())) {
                Some(c) => format!("did you mean `{c}`?"),
                None => format!("[{name}] knows: {}", known.join(", ")),
            };
            return Err(
                Issue::invalid(path_of(&key), format!("unknown key `{key}`"))
                    .kind(ErrorKind::UnknownKey)
                    .hint(hint)
                    .on_key(),
            );
        }
    }
    spec.params = SeaParams::from_array(values);
    Ok(spec)
}

/// The sensor group a per-sample key belongs to.
fn sensor_group(key: &str) -> Option<usize> {
    let g = key.strip_prefix("sensors.")?.split('.').next()?;
    SENSOR_GROUPS.iter().position(|x| *x == g)
}

fn range_issue(key: &str, x: f64) -> Option<Issue> {
    let f = &SEA_FIELDS[sea_field(key)?];
    let below = if f.open_low { x <= f.low } else { x < f.low };
    if !(below || x > f.high || x.is_nan()) {
        return None;
    }
    let range = format!(
        "{}{}, {}]",
        if f.open_low { "(" } else { "[" },
        f.low,
        f.high
    );
    Some(
        Issue::invalid(
            path_of(key),
            format!("`{key}` = {x} is outside {range} {}", f.unit),
        )
        .hint(format!("{key}: {}", f.doc)),
    )
}

/// The semantic checks of the four tables.
pub(crate) fn validate(s: &Study) -> Result<(), Issue> {
    let sea = &s.sea;
    let values = sea.params.to_array();
    for (i, f) in SEA_FIELDS.iter().enumerate() {
        if let Some(issue) = range_issue(f.key, values[i]) {
            return Err(issue);
        }
    }
    let sampled = sea.control_rate_hz.is_some();
    if let Some(rate) = sea.control_rate_hz {
        if !(rate > 0.0 && rate.is_finite()) {
            return Err(Issue::invalid(
                path_of("control.rate_hz"),
                format!("control.rate_hz = {rate} must be a positive number of samples per second"),
            )
            .hint("leave [control] rate_hz out for the paper's continuous controller"));
        }
        if whole_steps(rate, s.dt_s).is_none() {
            return Err(Issue::invalid(
                path_of("control.rate_hz"),
                format!(
                    "the sample period 1/{rate} Hz = {:.6} s is not a whole number of plant steps dt_s = {} s",
                    1.0 / rate,
                    s.dt_s
                ),
            )
            .hint("the plant step must divide the sample period: choose rate_hz = 1/(n dt_s) for a whole n (at dt_s = 0.01: 100, 50, 25, 20, 10, 5 ... Hz), or change [study] dt_s"));
        }
    } else if sea.delay_samples > 0 {
        return Err(Issue::invalid(
            path_of("control.delay_samples"),
            "a computation delay needs a sampled controller".to_string(),
        )
        .hint("set [control] rate_hz (samples per second)"));
    }
    let p = &sea.params;
    for (j, input) in ["tau_u", "tau_q", "tau_r"].iter().enumerate() {
        let [lo, hi, rate, lag, fin, _] = crate::sea::actuator::input(p, j);
        if !sampled && (lag > 0.0 || rate.is_finite()) {
            let key = if lag > 0.0 { "lag_s" } else { "rate_per_s" };
            return Err(Issue::invalid(
                path_of(&format!("actuators.{input}.{key}")),
                format!("actuators.{input}.{key} needs a sampled controller (the command has no sample to hold)"),
            )
            .hint("set [control] rate_hz, or leave the lag and rate limit out (saturation alone works with the continuous controller)"));
        }
        if fin > 0.0 && !(lo.is_finite() && hi.is_finite()) {
            return Err(Issue::invalid(
                path_of(&format!("actuators.{input}.fin_speed_mps")),
                format!("actuators.{input}.fin_speed_mps scales the limits, but min and max of {input} are not both set"),
            )
            .hint("give finite min and max (the limits at and above fin_speed_mps)"));
        }
    }
    for (g, group) in SENSOR_GROUPS.iter().enumerate() {
        let key = format!("sensors.{group}.rate_hz");
        match sea.sensor_rate_hz[g] {
            None if sea.sensor_keys[g] => {
                return Err(Issue::invalid(
                    Path::of(&["sensors", group]),
                    format!("[sensors.{group}] has noise keys but no rate_hz"),
                )
                .hint(format!(
                    "set {key} (updates per second), or remove the table"
                )));
            }
            None => {}
            Some(rate) => {
                if !sampled {
                    return Err(Issue::invalid(
                        path_of(&key),
                        format!("sensors.{group} needs a sampled controller to read it"),
                    )
                    .hint("set [control] rate_hz (samples per second)"));
                }
                if !(rate > 0.0 && rate.is_finite()) || whole_steps(rate, s.dt_s).is_none() {
                    return Err(Issue::invalid(
                        path_of(&key),
                        format!(
                            "{key} = {rate}: the update period must be a whole number of plant steps dt_s = {} s",
                            s.dt_s
                        ),
                    )
                    .hint(format!(
                        "a sensor updates at most once per plant step ({} Hz here); choose rate_hz = 1/(n dt_s)",
                        1.0 / s.dt_s
                    )));
                }
            }
        }
    }
    // Drawn parameters of a part of the loop the study does not have would be ignored.
    for q in &s.quantities {
        let Some(QuantityRef::Sea(i)) = q.quantity_ref() else {
            continue;
        };
        let key = SEA_FIELDS[i].key;
        let table = key.split('.').next().unwrap_or("");
        let missing = match table {
            "actuators" => (!sea.actuators).then(|| "[actuators]".to_string()),
            "current" => (!sea.current).then(|| "[current]".to_string()),
            _ => sensor_group(key)
                .filter(|&g| sea.sensor_rate_hz[g].is_none())
                .map(|g| format!("sensors.{}.rate_hz", SENSOR_GROUPS[g])),
        };
        let dynamic = key.ends_with(".lag_s") || key.ends_with(".rate_per_s");
        if let Some(what) = missing {
            return Err(Issue::invalid(
                Path::of(&["uncertainty", key]),
                format!(
                    "`{key}` is drawn but the study has no {what}: the draw would change nothing"
                ),
            )
            .hint(format!("add {what} to the study, or remove the draw"))
            .on_key());
        }
        if dynamic && !sampled {
            return Err(Issue::invalid(
                Path::of(&["uncertainty", key]),
                format!("`{key}` is drawn but the controller is continuous"),
            )
            .hint("set [control] rate_hz: actuator lags and rate limits act on a sampled command")
            .on_key());
        }
    }
    Ok(())
}

/// Warnings of the loop at sea (the study is valid). A sensor faster than the controller is not
/// one: the controller reads the latest update, as a real one reads the latest AHRS message.
pub(crate) fn warnings(_s: &Study) -> Vec<String> {
    Vec::new()
}

/// The four tables as the resolved study file writes them (`None`: the table is absent).
pub(crate) fn to_tables(sea: &SeaSpec) -> [(&'static str, Option<toml::Table>); 4] {
    let values = sea.params.to_array();
    let mut tables: [(&'static str, Option<toml::Table>); 4] = [
        ("actuators", sea.actuators.then(toml::Table::new)),
        ("control", sea.control_rate_hz.map(|_| toml::Table::new())),
        (
            "sensors",
            sea.sensor_rate_hz
                .iter()
                .any(|r| r.is_some())
                .then(toml::Table::new),
        ),
        ("current", sea.current.then(toml::Table::new)),
    ];
    let insert = |t: &mut toml::Table, key: &str, v: toml::Value| {
        let parts: Vec<&str> = key.split('.').collect();
        let mut here = t;
        for p in &parts[1..parts.len() - 1] {
            here = here
                .entry(p.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .expect("a table");
        }
        here.insert(parts[parts.len() - 1].to_string(), v);
    };
    for (name, table) in tables.iter_mut() {
        let Some(t) = table else { continue };
        if *name == "control" {
            insert(
                t,
                "control.rate_hz",
                toml::Value::Float(sea.control_rate_hz.unwrap_or(0.0)),
            );
            insert(
                t,
                "control.delay_samples",
                toml::Value::Integer(sea.delay_samples as i64),
            );
        }
        if *name == "sensors" {
            for (g, r) in sea.sensor_rate_hz.iter().enumerate() {
                if let Some(r) = r {
                    insert(
                        t,
                        &format!("sensors.{}.rate_hz", SENSOR_GROUPS[g]),
                        toml::Value::Float(*r),
                    );
                }
            }
        }
        for (i, f) in SEA_FIELDS.iter().enumerate() {
            if f.key.split('.').next() != Some(*name) {
                continue;
            }
            if *name == "sensors"
                && sensor_group(f.key).is_some_and(|g| sea.sensor_rate_hz[g].is_none())
            {
                continue;
            }
            insert(t, f.key, toml::Value::Float(values[i]));
        }
    }
    tables
}

/// Whether `name` is a schedule key (fixed for every sample, so never an uncertain quantity).
pub fn is_schedule_key(name: &str) -> bool {
    name == "control.rate_hz"
        || name == "control.delay_samples"
        || (name.starts_with("sensors.") && name.ends_with(".rate_hz"))
}
