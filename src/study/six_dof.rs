//! `[vehicle] model` and the `[vehicle.six_dof]` table: the 6-DOF plant's coefficients
//! (docs/model.md, "Six degrees of freedom"; every key in studies/README.md).
//!
//! The table is walked here against the one key list [`FIELDS`], so that an unknown key gets a
//! "did you mean" and its position, a missing coefficient is named, and every problem
//! [`SixDofParams::problems`] finds points at the key it is about. `base = "remus100_fossen"`
//! starts from the anchor's values ([`SixDofParams::remus100_fossen`]); without it every key is
//! required.

use super::error::{suggest, ErrorKind, Issue, Path};
use super::schema::VehicleSection;
use super::sea::{flatten, path_of};
use crate::model::six_dof::SixDofParams;
use crate::sim::six_dof::{Plant, PAPER_5DOF, SIX_DOF};

/// The value kinds of the table's keys.
enum Slot<'a> {
    Num(&'a mut f64),
    Vec(&'a mut [f64]),
    Mat3(&'a mut [[f64; 3]; 3]),
    Mat6(&'a mut [[f64; 6]; 6]),
    Count(&'a mut usize),
    Flag(&'a mut bool),
}

/// One key of `[vehicle.six_dof]`: its dotted name inside the table, unit, and where its value
/// goes.
pub struct Field {
    pub key: &'static str,
    pub unit: &'static str,
    slot: fn(&mut SixDofParams<f64>) -> Slot<'_>,
}

macro_rules! num {
    ($key:expr, $unit:literal, $($f:ident).+) => {
        Field { key: $key, unit: $unit, slot: |p| Slot::Num(&mut p.$($f).+) }
    };
}
macro_rules! arr {
    ($key:expr, $unit:literal, $($f:ident).+) => {
        Field { key: $key, unit: $unit, slot: |p| Slot::Vec(&mut p.$($f).+[..]) }
    };
}

macro_rules! actuator_fields {
    ($name:literal, $f:ident, $unit:literal, $rate:literal) => {
        [
            num!(concat!($name, ".limit"), $unit, $f.actuator.limit),
            num!(concat!($name, ".rate"), $rate, $f.actuator.rate),
            num!(
                concat!($name, ".time_constant"),
                "s",
                $f.actuator.time_constant
            ),
        ]
    };
}

macro_rules! fin_fields {
    ($name:literal, $f:ident) => {
        [
            num!(concat!($name, ".area"), "m^2", $f.area),
            num!(concat!($name, ".cl_delta"), "1/rad", $f.cl_delta),
            num!(concat!($name, ".cd_delta2"), "1/rad^2", $f.cd_delta2),
            num!(concat!($name, ".x"), "m", $f.x),
            num!(concat!($name, ".stall"), "rad", $f.stall),
            num!(concat!($name, ".inflow"), "-", $f.inflow),
        ]
    };
}

/// Every key of `[vehicle.six_dof]` (but `base`), in the order the resolved study writes them.
pub fn fields() -> Vec<Field> {
    let mut v = vec![
        num!("rho", "kg/m^3", rho),
        num!("gravity", "m/s^2", gravity),
        num!("mass", "kg", mass),
        Field {
            key: "inertia_cg",
            unit: "kg m^2",
            slot: |p| Slot::Mat3(&mut p.inertia_cg),
        },
        arr!("r_g", "m", r_g),
        arr!("r_b", "m", r_b),
        num!("buoyancy", "N", buoyancy),
        Field {
            key: "added_mass",
            unit: "kg, kg m, kg m^2",
            slot: |p| Slot::Mat6(&mut p.added_mass),
        },
        num!("coriolis_rb", "-", coriolis_rb),
        Field {
            key: "coriolis_added",
            unit: "-",
            slot: |p| Slot::Mat6(&mut p.coriolis_added),
        },
        arr!("damping_linear", "kg/s, kg m^2/s", damping_linear),
        arr!("damping_fade", "s/m", damping_fade),
        arr!("damping_quadratic", "kg/m, kg m^2", damping_quadratic),
        num!("current_tilt", "-", current_tilt),
        Field {
            key: "roll_unstable_ok",
            unit: "bool",
            slot: |p| Slot::Flag(&mut p.roll_unstable_ok),
        },
        num!("crossflow.cd", "-", crossflow.cd),
        num!("crossflow.width", "m", crossflow.width),
        num!("crossflow.x0", "m", crossflow.x0),
        num!("crossflow.dx", "m", crossflow.dx),
        Field {
            key: "crossflow.strips",
            unit: "count",
            slot: |p| Slot::Count(&mut p.crossflow.strips),
        },
        arr!("crossflow.dofs", "-", crossflow.dofs),
        num!("hull.area", "m^2", hull.area),
        num!("hull.cd0", "-", hull.cd0),
        num!("hull.cl_alpha", "1/rad", hull.cl_alpha),
        num!("hull.aspect", "-", hull.aspect),
        num!("hull.oswald", "-", hull.oswald),
        num!("hull.sway", "-", hull.sway),
        num!("hull.arm", "m", hull.arm),
    ];
    v.extend(actuator_fields!("propeller", propeller, "rpm", "rpm/s"));
    v.extend([
        num!("propeller.diameter", "m", propeller.diameter),
        num!("propeller.kt0", "-", propeller.kt0),
        num!("propeller.kt_j", "-", propeller.kt_j),
        num!("propeller.kq0", "-", propeller.kq0),
        num!("propeller.kq_j", "-", propeller.kq_j),
        num!("propeller.wake_factor", "-", propeller.wake_factor),
        num!(
            "propeller.thrust_deduction",
            "-",
            propeller.thrust_deduction
        ),
        num!("propeller.torque_scale", "-", propeller.torque_scale),
        num!("propeller.inflow_relative", "-", propeller.inflow_relative),
    ]);
    v.extend(actuator_fields!("rudder", rudder, "rad", "rad/s"));
    v.extend(fin_fields!("rudder", rudder));
    v.extend(actuator_fields!("stern_plane", stern_plane, "rad", "rad/s"));
    v.extend(fin_fields!("stern_plane", stern_plane));
    v
}

/// Where the table sits in the study file.
const PREFIX: &str = "vehicle.six_dof";

/// `base = "..."`: the parameter sets a table can start from.
pub const BASES: [&str; 1] = ["remus100_fossen"];

fn base_params(name: &str) -> Option<SixDofParams<f64>> {
    (name == "remus100_fossen").then(SixDofParams::remus100_fossen)
}

/// A parameter set with every value NaN (what no key has set yet).
fn unset() -> SixDofParams<f64> {
    SixDofParams::remus100_fossen().map(|_| f64::NAN)
}

/// The study's dotted name of table key `key` (`vehicle.six_dof.<key>`).
fn full(key: &str) -> String {
    format!("{PREFIX}.{key}")
}

fn at(key: &str) -> Path {
    path_of(&full(key))
}

fn number(key: &str, v: &toml::Value) -> Result<f64, Issue> {
    super::sea::number(&full(key), v)
}

fn numbers(key: &str, v: &toml::Value, n: usize) -> Result<Vec<f64>, Issue> {
    let wrong = || {
        Issue::invalid(
            at(key),
            format!("`vehicle.six_dof.{key}` must be an array of {n} numbers"),
        )
        .kind(ErrorKind::WrongType)
    };
    let a = v.as_array().ok_or_else(wrong)?;
    if a.len() != n {
        return Err(wrong());
    }
    a.iter()
        .map(|x| number(key, x).map_err(|_| wrong()))
        .collect()
}

fn matrix<const N: usize>(key: &str, v: &toml::Value) -> Result<[[f64; N]; N], Issue> {
    let wrong = || {
        Issue::invalid(
            at(key),
            format!("`vehicle.six_dof.{key}` must be a {N}x{N} array of arrays of numbers"),
        )
        .kind(ErrorKind::WrongType)
    };
    let rows = v.as_array().filter(|a| a.len() == N).ok_or_else(wrong)?;
    let mut m = [[0.0; N]; N];
    for (i, r) in rows.iter().enumerate() {
        let r = numbers(key, r, N).map_err(|_| wrong())?;
        m[i].copy_from_slice(&r);
    }
    Ok(m)
}

/// The plant of a `[vehicle]` table as written (none: the paper's 5-DOF plant).
pub(crate) fn resolve(v: Option<&VehicleSection>) -> Result<Plant, Issue> {
    let model = v.and_then(|v| v.model.as_deref()).unwrap_or(PAPER_5DOF);
    let table = v.and_then(|v| v.six_dof.as_ref());
    match model {
        PAPER_5DOF => {
            return match table {
                None => Ok(Plant::Paper5Dof),
                Some(_) => Err(Issue::invalid(
                    Path::of(&["vehicle", "six_dof"]),
                    "`[vehicle.six_dof]` is the 6-DOF plant's, but the model is `paper_5dof`",
                )
                .on_key()
                .hint("set `model = \"six_dof\"` in `[vehicle]`, or remove the table")),
            }
        }
        SIX_DOF => {}
        other => {
            return Err(Issue::invalid(
                Path::of(&["vehicle", "model"]),
                format!("unknown vehicle model `{other}`"),
            )
            .kind(ErrorKind::UnknownName)
            .hint(suggest(other, [PAPER_5DOF, SIX_DOF])))
        }
    }
    let Some(table) = table else {
        return Err(Issue::invalid(
            Path::of(&["vehicle", "model"]),
            "the 6-DOF plant needs its coefficients: `[vehicle.six_dof]` is missing",
        )
        .kind(ErrorKind::MissingKey)
        .hint(
            "add `[vehicle.six_dof]` with `base = \"remus100_fossen\"` to start from Fossen's \
             REMUS-100, or give every coefficient (studies/README.md)",
        ));
    };
    let fields = fields();
    let mut leaves = Vec::new();
    flatten(PREFIX, table, &mut leaves);
    let leaves: Vec<(String, toml::Value)> = leaves
        .into_iter()
        .map(|(k, v)| (k[PREFIX.len() + 1..].to_string(), v))
        .collect();
    let mut p = match table.get("base") {
        None => unset(),
        Some(toml::Value::String(b)) => base_params(b).ok_or_else(|| {
            Issue::invalid(at("base"), format!("unknown base `{b}`"))
                .kind(ErrorKind::UnknownName)
                .hint(suggest(b, BASES))
        })?,
        Some(other) => {
            return Err(Issue::invalid(
                at("base"),
                format!("`base` must be a string, found a {}", other.type_str()),
            )
            .kind(ErrorKind::WrongType))
        }
    };
    let mut given = vec![false; fields.len()];
    for (key, v) in &leaves {
        if key == "base" {
            continue;
        }
        let Some(i) = fields.iter().position(|f| f.key == key) else {
            return Err(
                Issue::invalid(at(key), format!("unknown key `vehicle.six_dof.{key}`"))
                    .kind(ErrorKind::UnknownKey)
                    .on_key()
                    .hint(suggest(key, fields.iter().map(|f| f.key))),
            );
        };
        given[i] = true;
        match (fields[i].slot)(&mut p) {
            Slot::Num(x) => *x = number(key, v)?,
            Slot::Vec(x) => {
                let n = x.len();
                x.copy_from_slice(&numbers(key, v, n)?)
            }
            Slot::Mat3(x) => *x = matrix::<3>(key, v)?,
            Slot::Mat6(x) => *x = matrix::<6>(key, v)?,
            Slot::Count(x) => {
                *x = v
                    .as_integer()
                    .filter(|&n| (0..=10_000).contains(&n))
                    .ok_or_else(|| {
                        Issue::invalid(
                            at(key),
                            format!("`vehicle.six_dof.{key}` must be a whole number 0..=10000"),
                        )
                        .kind(ErrorKind::WrongType)
                    })? as usize
            }
            Slot::Flag(x) => {
                *x = v.as_bool().ok_or_else(|| {
                    Issue::invalid(
                        at(key),
                        format!("`vehicle.six_dof.{key}` must be true or false"),
                    )
                    .kind(ErrorKind::WrongType)
                })?
            }
        }
    }
    if !table.contains_key("base") {
        // Without a base every coefficient is the study's (the flag may be left out: false).
        let missing: Vec<&str> = fields
            .iter()
            .zip(&given)
            .filter(|(f, g)| !**g && f.key != "roll_unstable_ok")
            .map(|(f, _)| f.key)
            .collect();
        if !missing.is_empty() {
            let shown = missing
                .iter()
                .take(6)
                .copied()
                .collect::<Vec<_>>()
                .join(", ");
            let more = if missing.len() > 6 {
                format!(" and {} more", missing.len() - 6)
            } else {
                String::new()
            };
            return Err(Issue::invalid(
                Path::of(&["vehicle", "six_dof"]),
                format!(
                    "`[vehicle.six_dof]` lacks {} coefficient(s) the model needs: {shown}{more}",
                    missing.len()
                ),
            )
            .kind(ErrorKind::MissingKey)
            .on_key()
            .hint(
                "give each (studies/README.md lists them with their units), or start from \
                 `base = \"remus100_fossen\"` and override",
            ));
        }
    }
    if let Some((key, msg)) = p.problems().into_iter().next() {
        let (message, hint) = match msg.split_once("; hint: ") {
            Some((m, h)) => (m.to_string(), Some(h.to_string())),
            None => (msg, None),
        };
        let mut issue = Issue::invalid(at(&key), message)
            .or_at(Path::of(&["vehicle", "six_dof", "base"]))
            .or_at(Path::of(&["vehicle", "six_dof"]));
        if let Some(h) = hint {
            issue = issue.hint(h);
        }
        return Err(issue);
    }
    Ok(Plant::SixDof(p))
}

/// The `[vehicle.six_dof]` table of the resolved study: every key, no base.
pub(crate) fn table(p: &SixDofParams<f64>) -> toml::Table {
    let mut p = *p;
    let mut out = toml::Table::new();
    for f in fields() {
        let v = match (f.slot)(&mut p) {
            Slot::Num(x) => toml::Value::Float(*x),
            Slot::Vec(x) => toml::Value::Array(x.iter().map(|&v| toml::Value::Float(v)).collect()),
            Slot::Mat3(m) => rows(m.iter().map(|r| &r[..])),
            Slot::Mat6(m) => rows(m.iter().map(|r| &r[..])),
            Slot::Count(n) => toml::Value::Integer(*n as i64),
            Slot::Flag(b) => toml::Value::Boolean(*b),
        };
        let mut t = &mut out;
        let parts: Vec<&str> = f.key.split('.').collect();
        for part in &parts[..parts.len() - 1] {
            t = t
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .expect("a group is a table");
        }
        t.insert(parts[parts.len() - 1].to_string(), v);
    }
    out
}

fn rows<'a>(m: impl Iterator<Item = &'a [f64]>) -> toml::Value {
    toml::Value::Array(
        m.map(|r| toml::Value::Array(r.iter().map(|&v| toml::Value::Float(v)).collect()))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every field of the parameters has exactly one key: setting all keys from the anchor's
    /// values, starting from nothing, gives the anchor back.
    #[test]
    fn every_coefficient_has_one_key() {
        let anchor = SixDofParams::remus100_fossen();
        let t = table(&anchor);
        let v = VehicleSection {
            model: Some(SIX_DOF.into()),
            six_dof: Some(t),
            ..Default::default()
        };
        assert_eq!(resolve(Some(&v)).unwrap(), Plant::SixDof(anchor));
        let keys: Vec<&str> = fields().iter().map(|f| f.key).collect();
        let mut dedup = keys.clone();
        dedup.sort_unstable();
        dedup.dedup();
        assert_eq!(dedup.len(), keys.len());
    }
}
