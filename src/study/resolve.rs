//! From the file as written ([`StudyFile`]) to a [`Study`] with every default filled in: the paper
//! scenario of docs/model.md#12-default-scenario wherever the file is silent.

use super::error::{suggest, ErrorKind, Issue, Locator, Path, StudyError};
use super::quantity::{catalogue_names, QuantityRef};
use super::schema::{
    ChannelSpec, DistSpec, GainsSpec, SignalSpec, SineSpec, StudyFile, DIST_KINDS,
};
use super::{Design, Distribution, NamedController, OutputSpec, Quantity, Requirements, Study};
use crate::control::{presets, ChannelGains, MAX_RBF_LEVELS};
use crate::model::disturbance::CHANNEL_NAMES;
use crate::model::{
    Convention, Disturbance, DisturbanceChannel, Funnels, Reference, Signal, Sine, Vehicle,
    MAX_SINES,
};
use crate::scenario::{paper_eta0, PAPER_DT_S, PAPER_HORIZON_S};
use crate::sim::Limits;

/// Defaults of `[study]`.
pub const DEFAULT_SEED: u64 = 1;
pub const DEFAULT_SAMPLES: u32 = 100;
pub const DEFAULT_CONFIDENCE: f64 = 0.95;
pub const DEFAULT_OUTPUT_DIR: &str = "reports";
pub const DEFAULT_TRACE_INTERVAL_S: f64 = 0.1;
pub const DEFAULT_WORST_CASES: u32 = 5;
/// The controller of a study without `[[controller]]`.
pub const DEFAULT_PRESET: &str = "tblf";

/// One `[uncertainty]` entry as written, with the key path it came from.
pub(crate) struct RawQuantity {
    pub name: String,
    pub path: Path,
    pub spec: DistSpec,
    /// Byte offset of its key in the file.
    pub offset: usize,
}

/// Collects the `[uncertainty]` entries. A table with a `dist` key is a distribution; any other
/// table groups entries, so `"vehicle.m11" = {...}` and `[uncertainty.vehicle] m11 = {...}` name
/// the same quantity.
pub(crate) fn walk_uncertainty(
    v: &toml::Spanned<toml::de::DeValue<'_>>,
    text: &str,
    file: &str,
    locator: &Locator,
) -> Result<Vec<RawQuantity>, StudyError> {
    let mut out = Vec::new();
    if let Some(t) = v.get_ref().as_table() {
        walk(
            t,
            "",
            Path::of(&["uncertainty"]),
            &mut out,
            text,
            file,
            locator,
        )?;
    }
    Ok(out)
}

const DIST_EXAMPLE: &str = "write it as `\"vehicle.m11\" = { dist = \"uniform_pct\", pct = 20 }`";

fn walk(
    t: &toml::de::DeTable<'_>,
    prefix: &str,
    path: Path,
    out: &mut Vec<RawQuantity>,
    text: &str,
    file: &str,
    locator: &Locator,
) -> Result<(), StudyError> {
    for (k, v) in t.iter() {
        let key = k.get_ref().as_ref();
        let name = if prefix.is_empty() {
            key.to_string()
        } else {
            format!("{prefix}.{key}")
        };
        let p = path.clone().k(key);
        match v.get_ref() {
            toml::de::DeValue::Table(inner) if inner.contains_key("dist") => {
                let spec: DistSpec =
                    serde::Deserialize::deserialize(toml::de::ValueDeserializer::from(v.clone()))
                        // Errors of a top-level value deserializer carry no span: fall back on the table's.
                        .map_err(|e| {
                            super::from_toml_error(&e, Some(v.span()), text, file, Some(locator))
                        })?;
                out.push(RawQuantity {
                    name,
                    path: p,
                    spec,
                    offset: k.span().start,
                });
            }
            toml::de::DeValue::Table(inner)
                if inner.is_empty() || inner.values().any(|x| x.get_ref().is_table()) =>
            {
                walk(inner, &name, p, out, text, file, locator)?;
            }
            toml::de::DeValue::Table(_) => {
                return Err(StudyError::new(
                    ErrorKind::MissingKey,
                    file,
                    format!("missing key `dist` in the distribution of `{name}`"),
                )
                .with_hint(Some(format!(
                    "one of: {}; e.g. {{ dist = \"uniform_pct\", pct = 20 }}",
                    DIST_KINDS.join(", ")
                )))
                .at_offset(text, v.span().start));
            }
            other => {
                return Err(StudyError::new(
                    ErrorKind::WrongType,
                    file,
                    format!(
                        "`{name}` in [uncertainty] must be a distribution table, found a {}",
                        other.type_str()
                    ),
                )
                .with_hint(Some(DIST_EXAMPLE.into()))
                .at_offset(text, v.span().start));
            }
        }
    }
    Ok(())
}

fn sines(spec: &[SineSpec], at: Path) -> Result<[Sine<f64>; MAX_SINES], Issue> {
    if spec.len() > MAX_SINES {
        return Err(Issue::invalid(
            at,
            format!(
                "{} sinusoids given, at most {MAX_SINES} are allowed",
                spec.len()
            ),
        )
        .hint("the GPU layout holds a fixed number of sinusoids per signal (MAX_SINES)"));
    }
    let mut out = [Sine::default(); MAX_SINES];
    for (o, s) in out.iter_mut().zip(spec) {
        *o = Sine {
            amp: s.amp,
            freq: s.freq,
            phase: s.phase,
        };
    }
    Ok(out)
}

fn apply_signal(sig: &mut Signal<f64>, spec: &SignalSpec, at: Path) -> Result<(), Issue> {
    if let Some(x) = spec.offset {
        sig.offset = x;
    }
    if let Some(x) = spec.slope {
        sig.slope = x;
    }
    if let Some(s) = &spec.sines {
        sig.sines = sines(s, at.k("sines"))?;
    }
    Ok(())
}

fn apply_channel(
    ch: &mut DisturbanceChannel<f64>,
    spec: &ChannelSpec,
    at: Path,
) -> Result<(), Issue> {
    if let Some(x) = spec.bias {
        ch.bias = x;
    }
    if let Some(s) = &spec.sines {
        ch.sines = sines(s, at.k("sines"))?;
    }
    if let Some(x) = spec.gm_sigma {
        ch.gm_sigma = x;
    }
    if let Some(x) = spec.gm_tau_s {
        ch.gm_tau = x;
    }
    Ok(())
}

fn apply_gains(g: &mut ChannelGains<f64>, spec: &GainsSpec) {
    let mut a = super::schema::gains_to_array(g);
    for (slot, v) in a.iter_mut().zip(spec.fields()) {
        if let Some(v) = v {
            *slot = v;
        }
    }
    *g = super::schema::gains_from_array(a);
}

/// The wildcard forms accepted in `[uncertainty]` (for "did you mean").
fn wildcard_names() -> Vec<String> {
    catalogue_names()
        .into_iter()
        .filter(|n| n.starts_with("disturbance.u."))
        .map(|n| n.replacen("disturbance.u.", "disturbance.*.", 1))
        .collect()
}

/// A `[[controller]]` with `law`: the law file read (relative to the study file) or its recorded
/// text (`law_source`) checked, and its parameters set from `params`.
fn law_controller(
    c: &super::schema::ControllerSection,
    at: &Path,
    file_name: &str,
    nominal: Vehicle<f64>,
) -> Result<NamedController, Issue> {
    let Some(file) = &c.law else {
        return Err(Issue::invalid(
            at.clone().k("law"),
            "`law_source` and `params` need `law` (the law file's path)",
        )
        .hint("law = \"laws/my.law\", relative to the study file"));
    };
    if !c.preset.is_empty() {
        return Err(Issue::invalid(
            at.clone().k("preset"),
            format!(
                "a controller has a `preset` or a `law`, not both (preset `{}`, law `{file}`)",
                c.preset
            ),
        )
        .hint("remove one of them"));
    }
    let preset_only = [
        ("barrier", c.barrier.is_some()),
        ("finite_time", c.finite_time.is_some()),
        ("mlp", c.mlp.is_some()),
        ("nominal_compensation", c.nominal_compensation.is_some()),
        ("exact_e1", c.exact_e1.is_some()),
        ("rho_standoff_m", c.rho_standoff_m.is_some()),
        ("open_loop_tau", c.open_loop_tau.is_some()),
        ("gains", c.gains.is_some()),
        ("rho", c.rho.is_some()),
        ("theta", c.theta.is_some()),
        ("psi", c.psi.is_some()),
        ("rbf", c.rbf.is_some()),
        ("los_pid", c.los_pid.is_some()),
    ];
    if let Some((k, _)) = preset_only.iter().find(|x| x.1) {
        return Err(Issue::invalid(
            at.clone().k(*k),
            format!("`{k}` is a key of the presets, not of the law file `{file}`"),
        )
        .hint("a law file's own numbers are its `param`s: set them in [controller.params]"));
    }
    let path = std::path::Path::new(file);
    let shown = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::path::Path::new(file_name)
            .parent()
            .unwrap_or(std::path::Path::new(""))
            .join(path)
    };
    let shown_s = shown.display().to_string();
    let source = match &c.law_source {
        Some(t) => t.clone(),
        None => std::fs::read_to_string(&shown).map_err(|e| {
            Issue::invalid(
                at.clone().k("law"),
                format!("cannot read the law file {shown_s}: {e}"),
            )
            .hint("a law path is relative to the study file, or absolute")
        })?,
    };
    let compiled = crate::law::intern(file, &source).map_err(|e| {
        let mut e = e;
        e.file = shown_s.clone();
        Issue::invalid(
            at.clone().k("law"),
            format!("the law file does not check:\n{e}"),
        )
        .hint("docs/laws.md is the language reference")
    })?;
    let mut lr = crate::law::LawRef::new(compiled);
    for (name, &v) in c.params.iter().flatten() {
        let law = lr.law();
        let Some(k) = law.param(name) else {
            let names: Vec<&str> = law.params.iter().map(|p| p.name.as_str()).collect();
            return Err(Issue::invalid(
                at.clone().k("params").k(name),
                format!("the law file {shown_s} has no parameter `{name}`"),
            )
            .kind(ErrorKind::UnknownName)
            .hint(suggest(name, names.iter().copied())));
        };
        let d = &law.params[k];
        if !(d.lo <= v && v <= d.hi && v.is_finite()) {
            return Err(Issue::invalid(
                at.clone().k("params").k(name),
                format!(
                    "{name} = {v} is outside its range [{}, {}] in {shown_s}",
                    d.lo, d.hi
                ),
            )
            .hint("the law file's `param` line gives the range"));
        }
        lr = lr.with_param(k, v);
    }
    let mut ctrl = presets::preset(DEFAULT_PRESET, nominal).expect("the default preset exists");
    ctrl.law = crate::control::Law::File(lr);
    let name = c.name.clone().unwrap_or_else(|| {
        path.file_stem()
            .and_then(|x| x.to_str())
            .unwrap_or("law")
            .to_string()
    });
    Ok(NamedController {
        name,
        controller: ctrl,
    })
}

pub(crate) fn resolve(
    f: &StudyFile,
    raw: Vec<RawQuantity>,
    file_name: &str,
) -> Result<Study, Issue> {
    // [study]
    let s = f.study.clone().unwrap_or_default();
    let default_name = std::path::Path::new(file_name)
        .file_stem()
        .and_then(|x| x.to_str())
        .filter(|x| !x.is_empty())
        .unwrap_or("study");
    let name = s.name.clone().unwrap_or_else(|| default_name.to_string());

    // [vehicle]
    let mut va = Vehicle::PAPER.to_array();
    if let Some(v) = &f.vehicle {
        for (slot, x) in va.iter_mut().zip(v.to_array()) {
            if let Some(x) = x {
                *slot = x;
            }
        }
    }
    let nominal_vehicle = Vehicle::from_array(va);

    // [initial]
    let mut init = [0.0; 10];
    init[..5].copy_from_slice(&paper_eta0());
    if let Some(i) = &f.initial {
        for (slot, x) in init.iter_mut().zip(i.to_array()) {
            if let Some(x) = x {
                *slot = x;
            }
        }
    }
    let eta0: [f64; 5] = init[..5].try_into().expect("5 pose components");
    let nu0: [f64; 5] = init[5..].try_into().expect("5 velocity components");

    // [reference]
    let mut reference = Reference::paper();
    if let Some(r) = &f.reference {
        for (a, (axis, spec)) in [("x", &r.x), ("y", &r.y), ("z", &r.z)]
            .into_iter()
            .enumerate()
        {
            if let Some(spec) = spec {
                apply_signal(&mut reference.axes[a], spec, Path::of(&["reference", axis]))?;
            }
        }
    }

    // [disturbance]
    let mut disturbance = Disturbance::paper();
    if let Some(d) = &f.disturbance {
        if let Some(all) = &d.all {
            for ch in disturbance.channels.iter_mut() {
                apply_channel(ch, all, Path::of(&["disturbance", "all"]))?;
            }
        }
        for (c, spec) in d.channels().into_iter().enumerate() {
            if let Some(spec) = spec {
                apply_channel(
                    &mut disturbance.channels[c],
                    spec,
                    Path::of(&["disturbance", CHANNEL_NAMES[c]]),
                )?;
            }
        }
    }

    // [funnel]
    let mut funnels = Funnels::paper();
    if let Some(fs) = &f.funnel {
        for (j, spec) in [fs.rho, fs.theta, fs.psi].into_iter().enumerate() {
            let ch = &mut funnels.channels[j];
            if let Some(spec) = spec {
                if let Some(x) = spec.beta_0 {
                    ch.beta_0 = x;
                }
                if let Some(x) = spec.beta_inf {
                    ch.beta_inf = x;
                }
                if let Some(x) = spec.rate {
                    ch.rate = x;
                }
                // The settling band follows beta_inf unless given.
                ch.settle_band = spec.settle_band.unwrap_or(ch.beta_inf);
            }
        }
    }

    // [limits]
    let mut limits = Limits::default();
    if let Some(l) = &f.limits {
        if let Some(x) = l.max_abs_position_m {
            limits.max_abs_position_m = x;
        }
        if let Some(x) = l.max_speed_mps {
            limits.max_speed_mps = x;
        }
        if let Some(x) = l.max_rate_radps {
            limits.max_rate_radps = x;
        }
        if let Some(x) = l.max_abs_pitch_rad {
            limits.max_abs_pitch_rad = x;
        }
        if let Some(x) = l.max_abs_roll_rad {
            limits.max_abs_roll_rad = x;
        }
    }

    // [[controller]]
    let mut controllers = Vec::new();
    match &f.controller {
        None => controllers.push(NamedController {
            name: DEFAULT_PRESET.to_string(),
            controller: presets::preset(DEFAULT_PRESET, nominal_vehicle)
                .expect("the default preset exists"),
        }),
        Some(list) => {
            for (i, c) in list.iter().enumerate() {
                let at = Path::of(&["controller"]).i(i);
                if c.law.is_some() || c.law_source.is_some() || c.params.is_some() {
                    controllers.push(law_controller(c, &at, file_name, nominal_vehicle)?);
                    continue;
                }
                if c.preset.is_empty() {
                    return Err(Issue::invalid(at.k("preset"), "a controller needs a `preset` or a `law`")
                        .kind(ErrorKind::MissingKey)
                        .hint("preset = \"tblf\" (studies/README.md), or law = \"laws/my.law\" (docs/laws.md)"));
                }
                let Some(mut ctrl) = presets::preset(&c.preset, nominal_vehicle) else {
                    let names: Vec<&str> = presets::PRESETS.iter().map(|p| p.0).collect();
                    return Err(Issue::invalid(
                        at.k("preset"),
                        format!("unknown controller preset `{}`", c.preset),
                    )
                    .kind(ErrorKind::UnknownName)
                    .hint(suggest(&c.preset, names.iter().copied())));
                };
                let law_name = match ctrl.law {
                    // A preset is never a law file.
                    crate::control::Law::Pattern | crate::control::Law::File(_) => None,
                    crate::control::Law::LosPid(_) => Some("los_pid"),
                    crate::control::Law::OpenLoop { .. } => Some("open_loop"),
                };
                if let (Some(law), Some(key)) = (law_name, c.pattern_keys_given().first()) {
                    let (what, hint) = if law == "los_pid" {
                        (
                            "LOS guidance with PID autopilots: no barrier, no finite-time terms, no MLP, no DSC filters",
                            format!(
                                "remove `{key}`; a los_pid controller's parameters go in [controller.los_pid]: {}",
                                super::schema::LOS_PID_KEYS.join(", ")
                            ),
                        )
                    } else {
                        (
                            "constant inputs",
                            format!("remove `{key}`; an open_loop controller takes only open_loop_tau = [tau_u, tau_q, tau_r]"),
                        )
                    };
                    return Err(Issue::invalid(
                        at.k(*key),
                        format!(
                            "`{key}` does not apply to the preset `{}` ({what}); it applies only to the barrier-pattern presets (tblf, log_blf, ft_quadratic, backstepping)",
                            c.preset
                        ),
                    )
                    .on_key()
                    .hint(hint));
                }
                if let Some(b) = c.barrier {
                    ctrl.barrier = b;
                }
                if let Some(x) = c.finite_time {
                    ctrl.finite_time = x;
                }
                if let Some(x) = c.mlp {
                    ctrl.mlp = x;
                }
                if let Some(x) = c.nominal_compensation {
                    ctrl.nominal_compensation = x;
                }
                if let Some(x) = c.exact_e1 {
                    ctrl.exact_e1 = x;
                }
                if let Some(x) = c.rho_standoff_m {
                    ctrl.rho_standoff_m = x;
                }
                if let Some(tau) = c.open_loop_tau {
                    match &mut ctrl.law {
                        crate::control::Law::OpenLoop { tau: t } => *t = tau,
                        crate::control::Law::Pattern
                        | crate::control::Law::LosPid(_)
                        | crate::control::Law::File(_) => {
                            return Err(Issue::invalid(
                                at.k("open_loop_tau"),
                                format!(
                                "open_loop_tau applies only to the preset `open_loop`, not `{}`",
                                c.preset
                            ),
                            )
                            .hint("remove open_loop_tau, or set preset = \"open_loop\""))
                        }
                    }
                }
                if let Some(spec) = &c.los_pid {
                    match &mut ctrl.law {
                        crate::control::Law::LosPid(g) => spec.apply(g),
                        _ => {
                            return Err(Issue::invalid(
                                at.k("los_pid"),
                                format!(
                                    "[controller.los_pid] applies only to the preset `los_pid`, not `{}`",
                                    c.preset
                                ),
                            )
                            .hint("remove the los_pid table, or set preset = \"los_pid\""))
                        }
                    }
                }
                if let Some(g) = &c.gains {
                    for ch in ctrl.channels.iter_mut() {
                        apply_gains(ch, g);
                    }
                }
                for (j, spec) in [&c.rho, &c.theta, &c.psi].into_iter().enumerate() {
                    if let Some(g) = spec {
                        apply_gains(&mut ctrl.channels[j], g);
                    }
                }
                if let Some(rbf) = &c.rbf {
                    if let Some(levels) = &rbf.levels {
                        if levels.is_empty() || levels.len() > MAX_RBF_LEVELS {
                            return Err(Issue::invalid(
                                at.k("rbf").k("levels"),
                                format!(
                                    "{} RBF levels given, 1 to {MAX_RBF_LEVELS} are allowed",
                                    levels.len()
                                ),
                            ));
                        }
                        ctrl.rbf.levels = [0.0; MAX_RBF_LEVELS];
                        ctrl.rbf.levels[..levels.len()].copy_from_slice(levels);
                        ctrl.rbf.n_levels = levels.len() as u32;
                    }
                    if let Some(w) = rbf.width {
                        ctrl.rbf.width = w;
                    }
                }
                controllers.push(NamedController {
                    name: c.name.clone().unwrap_or_else(|| c.preset.clone()),
                    controller: ctrl,
                });
            }
        }
    }

    // [actuators], [control], [sensors], [current]
    let sea = super::sea::resolve([
        ("actuators", f.actuators.as_ref()),
        ("control", f.control.as_ref()),
        ("sensors", f.sensors.as_ref()),
        ("current", f.current.as_ref()),
    ])?;

    // [vehicle] model, [vehicle.six_dof]
    let plant = super::six_dof::resolve(f.vehicle.as_ref())?;
    if plant.six_dof().is_some() && sea.actuators {
        return Err(Issue::invalid(
            Path::of(&["actuators"]),
            "`[actuators]` limits the 5-DOF plant's moments; the 6-DOF plant's actuators are its \
             propeller and fins",
        )
        .on_key()
        .hint(
            "give their limits, rates and time constants in `[vehicle.six_dof.propeller]`, \
             `.rudder` and `.stern_plane`, and remove `[actuators]`",
        ));
    }

    // [uncertainty]: explicit names first, then wildcards fill the channels not given explicitly.
    let nominal =
        super::quantity::nominal_instance(nominal_vehicle, eta0, nu0, disturbance, sea.params);
    let mut quantities: Vec<(QuantityRef, Quantity, Path, usize)> = Vec::new();
    let mut wild: Vec<&RawQuantity> = Vec::new();
    let mut law_slots = 0usize;
    for rq in &raw {
        if rq.name.split('.').any(|p| p == "*") {
            wild.push(rq);
            continue;
        }
        if let Some(q) = law_quantity(rq, &controllers, &mut law_slots)? {
            if let Some((_, _, other, _)) = quantities.iter().find(|(_, o, _, _)| o.name == q.name)
            {
                return Err(Issue::invalid(
                    rq.path.clone(),
                    format!("`{}` is given twice (also as {other})", q.name),
                )
                .kind(ErrorKind::Duplicate)
                .on_key());
            }
            let r = q.quantity_ref().expect("a law quantity has its slot");
            quantities.push((r, q, rq.path.clone(), rq.offset));
            continue;
        }
        let q = parse_name(&rq.name, &rq.path)?;
        if let (QuantityRef::Vehicle(_), Some(_)) = (q, plant.six_dof()) {
            return Err(Issue::invalid(
                rq.path.clone(),
                format!(
                    "`{}` is a parameter of the 5-DOF plant; with `model = \"six_dof\"` the \
                     `[vehicle]` parameters are the controllers' design model alone",
                    rq.name
                ),
            )
            .on_key()
            .hint(
                "the 6-DOF plant's coefficients (`[vehicle.six_dof]`) are the same for every \
                 sample; draw the start, the disturbance, the sea or law parameters",
            ));
        }
        if let Some((_, _, other, off)) = quantities.iter().find(|(r, _, _, _)| *r == q) {
            // Point at the later of the two.
            let (here, there) = if *off > rq.offset {
                (other.clone(), rq.path.clone())
            } else {
                (rq.path.clone(), other.clone())
            };
            return Err(Issue::invalid(
                here,
                format!("`{}` is given twice (also as {there})", q.name()),
            )
            .kind(ErrorKind::Duplicate)
            .on_key());
        }
        let dist = resolve_dist(&rq.spec, q.get(&nominal), &rq.name, &rq.path)?;
        quantities.push((
            q,
            Quantity {
                name: q.name(),
                nominal: q.get(&nominal),
                dist,
                law: None,
            },
            rq.path.clone(),
            rq.offset,
        ));
    }
    let mut from_wildcard: Vec<(QuantityRef, Path, usize)> = Vec::new();
    for rq in wild {
        let parts: Vec<&str> = rq.name.split('.').collect();
        if parts.len() < 3
            || parts[0] != "disturbance"
            || parts[1] != "*"
            || parts[2..].contains(&"*")
        {
            return Err(Issue::invalid(
                rq.path.clone(),
                format!(
                    "`{}`: the wildcard `*` is allowed only as the disturbance channel",
                    rq.name
                ),
            )
            .kind(ErrorKind::UnknownName)
            .hint("e.g. \"disturbance.*.sines.0.phase\" (expands to the channels u, v, w, q, r)")
            .on_key());
        }
        let tail = parts[2..].join(".");
        for ch in CHANNEL_NAMES {
            let name = format!("disturbance.{ch}.{tail}");
            let q = parse_name(&name, &rq.path).map_err(|mut i| {
                i.message = format!("unknown uncertain quantity `{}`", rq.name);
                i.hint = Some(suggest(
                    &rq.name,
                    wildcard_names().iter().map(|s| s.as_str()),
                ));
                i
            })?;
            if let Some((_, other, off)) = from_wildcard.iter().find(|(r, _, _)| *r == q) {
                let (here, there) = if *off > rq.offset {
                    (other.clone(), rq.path.clone())
                } else {
                    (rq.path.clone(), other.clone())
                };
                return Err(Issue::invalid(
                    here,
                    format!("`{}` is given twice (also as {there})", rq.name),
                )
                .kind(ErrorKind::Duplicate)
                .on_key());
            }
            from_wildcard.push((q, rq.path.clone(), rq.offset));
            if quantities.iter().any(|(r, _, _, _)| *r == q) {
                continue; // the explicit entry wins
            }
            let dist = resolve_dist(&rq.spec, q.get(&nominal), &name, &rq.path)?;
            quantities.push((
                q,
                Quantity {
                    name: q.name(),
                    nominal: q.get(&nominal),
                    dist,
                    law: None,
                },
                rq.path.clone(),
                rq.offset,
            ));
        }
    }
    quantities.sort_by_key(|(q, _, _, _)| q.id());
    // The drawn law parameters take their draw slots in this order (by the id of their name),
    // so that either spelling of a key, and the resolved study read back, give the same slots.
    let mut slot = 0u8;
    for (_, q, _, _) in quantities.iter_mut() {
        let Some(l) = q.law.as_mut() else {
            continue;
        };
        l.slot = slot;
        let (ci, k) = (l.controller, l.param);
        let c = &mut controllers[ci].controller;
        if let crate::control::Law::File(lr) = c.law {
            c.law = crate::control::Law::File(lr.with_drawn(k, slot as usize));
        }
        slot += 1;
    }
    let quantities = quantities.into_iter().map(|(_, q, _, _)| q).collect();

    // [requirements]
    let r = f.requirements.clone().unwrap_or_default();
    let settle = r.max_settling_p95_s.unwrap_or_default();
    let settle_bound = r.max_settling_p95_bound_s.unwrap_or_default();
    let iae = r.max_iae_p95.unwrap_or_default();
    let peak = r.max_peak_input_p95.unwrap_or_default();
    let requirements = Requirements {
        confidence: r.confidence.unwrap_or(DEFAULT_CONFIDENCE),
        max_p_leave_funnel: r.max_p_leave_funnel,
        max_p_breach_or_diverge: r.max_p_breach_or_diverge,
        sequential: r.sequential.unwrap_or(false),
        max_settling_p95_s: [settle.rho, settle.theta, settle.psi],
        max_settling_p95_bound_s: [settle_bound.rho, settle_bound.theta, settle_bound.psi],
        max_iae_p95: [iae.rho, iae.theta, iae.psi],
        max_peak_input_p95: [peak.tau_u, peak.tau_q, peak.tau_r],
        controllers: r.controllers.unwrap_or_else(|| {
            controllers
                .iter()
                .map(|c: &NamedController| c.name.clone())
                .collect()
        }),
    };

    // [output]
    let o = f.output.clone().unwrap_or_default();
    let mut trace_samples = o.trace_samples.unwrap_or_else(|| vec![0]);
    trace_samples.sort_unstable();
    trace_samples.dedup();
    let output = OutputSpec {
        dir: o
            .dir
            .unwrap_or_else(|| DEFAULT_OUTPUT_DIR.to_string())
            .into(),
        trace_samples,
        trace_interval_s: o.trace_interval_s.unwrap_or(DEFAULT_TRACE_INTERVAL_S),
        worst_cases: o.worst_cases.unwrap_or(DEFAULT_WORST_CASES),
    };

    Ok(Study {
        name,
        seed: s.seed.map_or(DEFAULT_SEED, |x| x.0),
        samples: s.samples.unwrap_or(DEFAULT_SAMPLES),
        design: s.design.unwrap_or(Design::MonteCarlo),
        dt_s: s.dt_s.unwrap_or(PAPER_DT_S),
        horizon_s: s.horizon_s.unwrap_or(PAPER_HORIZON_S),
        convention: s.convention.unwrap_or(Convention::Paper),
        limits,
        plant,
        nominal_vehicle,
        eta0,
        nu0,
        disturbance,
        reference,
        funnels,
        controllers,
        quantities,
        correlations: f
            .correlation
            .iter()
            .flatten()
            .map(|c| super::Correlation {
                quantities: c.quantities.clone(),
                matrix: c.matrix.clone(),
                kind: c.kind.unwrap_or_default(),
            })
            .collect(),
        requirements,
        output,
        sensitivity: super::SensitivitySpec {
            method: f
                .sensitivity
                .as_ref()
                .and_then(|x| x.method)
                .unwrap_or_default(),
            n_base: f
                .sensitivity
                .as_ref()
                .and_then(|x| x.n_base)
                .unwrap_or(super::DEFAULT_N_BASE),
        },
        sea,
        sweep: None,
        tune: None,
        source_name: file_name.to_string(),
    })
}

/// An `[uncertainty]` entry `controller.<name>.<param>` (or `controller.<name>.params.<param>`)
/// of a law-file controller: its quantity (its draw slot of `Instance::law_draw`, which the
/// controller reads per instance, is given once every quantity is read); `None` for any other
/// name.
fn law_quantity(
    rq: &RawQuantity,
    controllers: &[NamedController],
    slots: &mut usize,
) -> Result<Option<Quantity>, Issue> {
    let parts: Vec<&str> = rq.name.split('.').collect();
    let (cname, pname) = match parts.as_slice() {
        ["controller", c, "params", p] => (*c, Some(*p)),
        ["controller", c, p] => (*c, Some(*p)),
        ["controller", c, ..] => (*c, None),
        _ => return Ok(None),
    };
    let names: Vec<String> = controllers.iter().map(|c| c.name.clone()).collect();
    let Some(ci) = controllers.iter().position(|c| c.name == cname) else {
        return Err(Issue::invalid(
            rq.path.clone(),
            format!("`{}`: the study has no controller `{cname}`", rq.name),
        )
        .kind(ErrorKind::UnknownName)
        .hint(suggest(cname, names.iter().map(|s| s.as_str())))
        .on_key());
    };
    let crate::control::Law::File(lr) = controllers[ci].controller.law else {
        return Err(Issue::invalid(
            rq.path.clone(),
            format!("`{}`: `{cname}` is a preset, whose gains are not drawn", rq.name),
        )
        .hint("only a law file's parameters can be uncertain; sweep or tune a preset's gains ([sweep], [tune])")
        .on_key());
    };
    let Some(pname) = pname else {
        return Err(Issue::invalid(
            rq.path.clone(),
            format!(
                "`{}` is not a parameter of the law file of `{cname}`",
                rq.name
            ),
        )
        .kind(ErrorKind::UnknownName)
        .hint("a law-file controller's parameter is drawn as \"controller.<name>.<param>\"")
        .on_key());
    };
    let law = lr.law();
    let Some(k) = law.param(pname) else {
        let ps: Vec<&str> = law.params.iter().map(|p| p.name.as_str()).collect();
        return Err(Issue::invalid(
            rq.path.clone(),
            format!(
                "`{}`: the law of `{cname}` has no parameter `{pname}`",
                rq.name
            ),
        )
        .kind(ErrorKind::UnknownName)
        .hint(suggest(pname, ps.iter().copied()))
        .on_key());
    };
    if *slots >= crate::law::MAX_LAW_DRAWS {
        return Err(Issue::invalid(
            rq.path.clone(),
            format!(
                "`{}`: a study draws at most {} law parameters",
                rq.name,
                crate::law::MAX_LAW_DRAWS
            ),
        )
        .hint("fix the others at their values, or run one study per group of parameters")
        .on_key());
    }
    *slots += 1;
    let value = lr.params[k];
    let d = &law.params[k];
    let name = format!("controller.{cname}.{pname}");
    let dist = resolve_dist(&rq.spec, value, &name, &rq.path)?;
    Ok(Some(Quantity {
        name,
        nominal: value,
        dist,
        law: Some(super::LawQuantity {
            // Set once every quantity is read (in the order of their ids).
            slot: 0,
            controller: ci,
            param: k,
            lo: d.lo,
            hi: d.hi,
        }),
    }))
}

fn parse_name(name: &str, at: &Path) -> Result<QuantityRef, Issue> {
    if super::sea::is_schedule_key(name) {
        return Err(Issue::invalid(at.clone(), format!("`{name}` cannot be uncertain"))
            .kind(ErrorKind::UnknownName)
            .hint("the control and sensor rates and the delay fix the loop's schedule, the same for every sample; draw the limits, lags, noise and current instead")
            .on_key());
    }
    QuantityRef::parse(name).ok_or_else(|| {
        let mut names = catalogue_names();
        names.extend(wildcard_names());
        let hint = match super::error::closest(name, names.iter().map(|s| s.as_str())) {
            Some(c) => format!("did you mean `{c}`?"),
            None => "names are vehicle.<m11..rho_g_gml>, initial.<x y z theta psi u v w q r>, \
                     disturbance.<u v w q r | *>.<bias | gm_sigma | gm_tau_s | sines.<0-3>.<amp freq phase>> (see studies/README.md)"
                .to_string(),
        };
        Issue::invalid(at.clone(), format!("unknown uncertain quantity `{name}`")).kind(ErrorKind::UnknownName).hint(hint).on_key()
    })
}

/// The distribution with the values taken from the nominal filled in.
fn resolve_dist(
    spec: &DistSpec,
    nominal: f64,
    name: &str,
    at: &Path,
) -> Result<Distribution, Issue> {
    Ok(match *spec {
        DistSpec::Fixed { value } => Distribution::Fixed {
            value: value.unwrap_or(nominal),
        },
        DistSpec::Uniform { low, high } => Distribution::Uniform { low, high },
        DistSpec::UniformPct { pct } => Distribution::UniformPct { pct },
        DistSpec::Normal { mean, std } => Distribution::Normal {
            mean: mean.unwrap_or(nominal),
            std,
        },
        DistSpec::TruncatedNormal {
            mean,
            std,
            low,
            high,
        } => Distribution::TruncatedNormal {
            mean: mean.unwrap_or(nominal),
            std,
            low,
            high,
        },
        DistSpec::LogNormal { mu, sigma } => {
            let mu = match mu {
                Some(mu) => mu,
                None if nominal > 0.0 => nominal.ln(),
                None => {
                    return Err(Issue::invalid(
                        at.clone(),
                        format!("`{name}`: log_normal without mu needs a positive nominal value, the nominal is {nominal}"),
                    )
                    .hint("give mu (the mean of ln x) explicitly, or use normal / uniform"))
                }
            };
            Distribution::LogNormal { mu, sigma }
        }
    })
}
