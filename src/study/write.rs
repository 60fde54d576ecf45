//! `Study::resolved_toml`: the study with every default filled in, as a TOML file that parses back
//! to an equal study.

use super::schema::{
    ChannelSpec, ControllerSection, DistSpec, DisturbanceSection, FunnelSection, FunnelSpec,
    GainsSpec, InitialSection, LimitsSection, LosPidSpec, OutputSection, RbfSpec, ReferenceSection,
    RequirementsSection, Seed, SettlingSpec, SignalSpec, SineSpec, StudyFile, StudySection,
    VehicleSection,
};
use super::{Distribution, Study};
use crate::control::{presets, Controller, Law};
use crate::model::{Sine, Vehicle};
use std::fmt::Write as _;

/// The sines up to the last one that is not all zero (the rest is padding).
fn sine_list(sines: &[Sine<f64>]) -> Vec<SineSpec> {
    let used = sines
        .iter()
        .rposition(|s| *s != Sine::default())
        .map_or(0, |i| i + 1);
    sines[..used]
        .iter()
        .map(|s| SineSpec {
            amp: s.amp,
            freq: s.freq,
            phase: s.phase,
        })
        .collect()
}

/// The preset whose switches match the controller (its name in the resolved file; every field is
/// written anyway, so the choice only keeps the file readable).
fn preset_of(c: &Controller<f64>) -> &'static str {
    for (name, _) in presets::PRESETS {
        if let Some(p) = presets::preset(name, Vehicle::PAPER) {
            let same_law = matches!(
                (p.law, c.law),
                (Law::Pattern, Law::Pattern)
                    | (Law::OpenLoop { .. }, Law::OpenLoop { .. })
                    | (Law::LosPid(_), Law::LosPid(_))
            );
            if same_law
                && (matches!(c.law, Law::OpenLoop { .. } | Law::LosPid(_))
                    || (p.barrier == c.barrier && p.finite_time == c.finite_time))
            {
                return name;
            }
        }
    }
    if matches!(c.law, Law::OpenLoop { .. }) {
        "open_loop"
    } else {
        "tblf"
    }
}

pub(crate) fn to_file(s: &Study) -> StudyFile {
    let study = StudySection {
        name: Some(s.name.clone()),
        seed: Some(Seed(s.seed)),
        samples: Some(s.samples),
        horizon_s: Some(s.horizon_s),
        dt_s: Some(s.dt_s),
        design: Some(s.design),
        convention: Some(s.convention),
    };
    let mut init = [0.0; 10];
    init[..5].copy_from_slice(&s.eta0);
    init[5..].copy_from_slice(&s.nu0);
    let signal = |a: usize| {
        let sig = &s.reference.axes[a];
        Some(SignalSpec {
            offset: Some(sig.offset),
            slope: Some(sig.slope),
            sines: Some(sine_list(&sig.sines)),
        })
    };
    let channel = |c: usize| {
        let ch = &s.disturbance.channels[c];
        Some(ChannelSpec {
            bias: Some(ch.bias),
            sines: Some(sine_list(&ch.sines)),
            gm_sigma: Some(ch.gm_sigma),
            gm_tau_s: Some(ch.gm_tau),
        })
    };
    let funnel = |j: usize| {
        let f = &s.funnels.channels[j];
        Some(FunnelSpec {
            beta_0: Some(f.beta_0),
            beta_inf: Some(f.beta_inf),
            rate: Some(f.rate),
            settle_band: Some(f.settle_band),
        })
    };
    let controllers = s
        .controllers
        .iter()
        .map(|nc| {
            let c = &nc.controller;
            if let Law::File(l) = &c.law {
                return ControllerSection {
                    name: Some(nc.name.clone()),
                    law: Some(l.compiled.file.clone()),
                    law_source: Some(l.compiled.source.clone()),
                    params: Some(l.param_values().map(|(n, v)| (n.to_string(), v)).collect()),
                    ..ControllerSection::default()
                };
            }
            let rbf = RbfSpec {
                levels: Some(c.rbf.levels[..c.rbf.n_levels as usize].to_vec()),
                width: Some(c.rbf.width),
            };
            let section = ControllerSection {
                name: Some(nc.name.clone()),
                preset: preset_of(c).to_string(),
                barrier: Some(c.barrier),
                finite_time: Some(c.finite_time),
                mlp: Some(c.mlp),
                nominal_compensation: Some(c.nominal_compensation),
                exact_e1: Some(c.exact_e1),
                rho_standoff_m: Some(c.rho_standoff_m),
                open_loop_tau: match c.law {
                    Law::OpenLoop { tau } => Some(tau),
                    Law::Pattern | Law::LosPid(_) | Law::File(_) => None,
                },
                los_pid: match &c.law {
                    Law::LosPid(g) => Some(LosPidSpec::from_law(g)),
                    _ => None,
                },
                gains: None,
                rho: Some(GainsSpec::from_gains(&c.channels[0])),
                theta: Some(GainsSpec::from_gains(&c.channels[1])),
                psi: Some(GainsSpec::from_gains(&c.channels[2])),
                rbf: Some(rbf),
                law: None,
                law_source: None,
                params: None,
            };
            match c.law {
                Law::Pattern | Law::File(_) => section,
                // The keys of the pattern law do not apply to the others (and are refused):
                // only the name, the preset and the law's own table.
                Law::LosPid(_) | Law::OpenLoop { .. } => ControllerSection {
                    name: section.name,
                    preset: section.preset,
                    open_loop_tau: section.open_loop_tau,
                    los_pid: section.los_pid,
                    ..Default::default()
                },
            }
        })
        .collect();
    let mut uncertainty = toml::Table::new();
    for q in &s.quantities {
        let spec = match q.dist {
            Distribution::Fixed { value } => DistSpec::Fixed { value: Some(value) },
            Distribution::Uniform { low, high } => DistSpec::Uniform { low, high },
            Distribution::UniformPct { pct } => DistSpec::UniformPct { pct },
            Distribution::Normal { mean, std } => DistSpec::Normal {
                mean: Some(mean),
                std,
            },
            Distribution::TruncatedNormal {
                mean,
                std,
                low,
                high,
            } => DistSpec::TruncatedNormal {
                mean: Some(mean),
                std,
                low,
                high,
            },
            Distribution::LogNormal { mu, sigma } => DistSpec::LogNormal {
                mu: Some(mu),
                sigma,
            },
        };
        uncertainty.insert(
            q.name.clone(),
            toml::Value::try_from(spec).expect("a distribution serialises"),
        );
    }
    let r = &s.requirements;
    let [sr, st, sp] = r.max_settling_p95_s;
    let requirements = RequirementsSection {
        confidence: Some(r.confidence),
        max_p_leave_funnel: r.max_p_leave_funnel,
        max_p_breach_or_diverge: r.max_p_breach_or_diverge,
        sequential: r.sequential.then_some(true),
        max_settling_p95_s: r.max_settling_p95_s.iter().any(|x| x.is_some()).then_some(
            SettlingSpec {
                rho: sr,
                theta: st,
                psi: sp,
            },
        ),
        max_settling_p95_bound_s: r
            .max_settling_p95_bound_s
            .iter()
            .any(|x| x.is_some())
            .then_some(SettlingSpec {
                rho: r.max_settling_p95_bound_s[0],
                theta: r.max_settling_p95_bound_s[1],
                psi: r.max_settling_p95_bound_s[2],
            }),
        max_iae_p95: r
            .max_iae_p95
            .iter()
            .any(|x| x.is_some())
            .then_some(SettlingSpec {
                rho: r.max_iae_p95[0],
                theta: r.max_iae_p95[1],
                psi: r.max_iae_p95[2],
            }),
        max_peak_input_p95: r.max_peak_input_p95.iter().any(|x| x.is_some()).then_some(
            super::schema::InputLimitSpec {
                tau_u: r.max_peak_input_p95[0],
                tau_q: r.max_peak_input_p95[1],
                tau_r: r.max_peak_input_p95[2],
            },
        ),
        controllers: Some(r.controllers.clone()),
    };
    let output = OutputSection {
        dir: Some(s.output.dir.to_string_lossy().into_owned()),
        trace_samples: Some(s.output.trace_samples.clone()),
        trace_interval_s: Some(s.output.trace_interval_s),
        worst_cases: Some(s.output.worst_cases),
    };
    StudyFile {
        study: Some(study),
        vehicle: Some(VehicleSection {
            model: s.plant.six_dof().map(|_| s.plant.name().to_string()),
            six_dof: s.plant.six_dof().map(super::six_dof::table),
            ..VehicleSection::from_array(s.nominal_vehicle.to_array())
        }),
        initial: Some(InitialSection::from_array(init)),
        reference: Some(ReferenceSection {
            x: signal(0),
            y: signal(1),
            z: signal(2),
        }),
        disturbance: Some(DisturbanceSection {
            all: None,
            u: channel(0),
            v: channel(1),
            w: channel(2),
            q: channel(3),
            r: channel(4),
        }),
        funnel: Some(FunnelSection {
            rho: funnel(0),
            theta: funnel(1),
            psi: funnel(2),
        }),
        limits: Some(LimitsSection {
            max_abs_position_m: Some(s.limits.max_abs_position_m),
            max_speed_mps: Some(s.limits.max_speed_mps),
            max_rate_radps: Some(s.limits.max_rate_radps),
            max_abs_pitch_rad: Some(s.limits.max_abs_pitch_rad),
            // Only where a plant rolls, so that a 5-DOF study's resolved file is as before.
            max_abs_roll_rad: s.plant.six_dof().map(|_| s.limits.max_abs_roll_rad),
        }),
        controller: Some(controllers),
        uncertainty: Some(uncertainty),
        requirements: Some(requirements),
        output: Some(output),
        // Written only when it is not the default, so that the resolved file of a study without
        // it is as before.
        sensitivity: (s.sensitivity.method != super::SensitivityMethod::Spearman).then_some(
            super::schema::SensitivitySection {
                method: Some(s.sensitivity.method),
                n_base: Some(s.sensitivity.n_base),
            },
        ),
        actuators: None,
        control: None,
        sensors: None,
        current: None,
        // Written by `resolved_toml` itself, in the order of its axes.
        sweep: None,
        // Written by `resolved_toml` itself, in the order of its keys.
        tune: None,
        correlation: (!s.correlations.is_empty()).then(|| {
            s.correlations
                .iter()
                .map(|c| super::schema::CorrelationSection {
                    quantities: c.quantities.clone(),
                    matrix: c.matrix.clone(),
                    kind: Some(c.kind),
                })
                .collect()
        }),
    }
    .with_sea(&s.sea)
}

impl StudyFile {
    fn with_sea(mut self, sea: &super::sea::SeaSpec) -> Self {
        let [a, c, se, cu] = super::sea::to_tables(sea).map(|(_, t)| t);
        (self.actuators, self.control, self.sensors, self.current) = (a, c, se, cu);
        self
    }
}

/// A key, bare when it can be.
fn key(k: &str) -> String {
    if !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        k.to_string()
    } else {
        toml::Value::String(k.to_string()).to_string()
    }
}

/// A value inline; arrays of tables one element per line.
fn value(v: &toml::Value) -> String {
    match v {
        toml::Value::Array(a) if !a.is_empty() && a.iter().all(|x| x.is_table()) => {
            let mut s = String::from("[\n");
            for x in a {
                let _ = writeln!(s, "    {x},");
            }
            s.push(']');
            s
        }
        other => other.to_string(),
    }
}

/// Whether a sub-table is written inline (`k = { ... }`) rather than as its own `[header]`.
fn inline(t: &toml::Table, force: bool) -> bool {
    force || (t.len() <= 4 && t.values().all(|v| !v.is_table() && !v.is_array()))
}

fn emit(out: &mut String, header: &str, t: &toml::Table, array_elt: bool, force_inline: bool) {
    let (subs, direct): (Vec<_>, Vec<_>) = t
        .iter()
        .partition(|(_, v)| matches!(v, toml::Value::Table(st) if !inline(st, force_inline)));
    // A table with sub-tables only needs no header of its own (unless it is an array element).
    if array_elt {
        let _ = writeln!(out, "\n[[{header}]]");
    } else if !direct.is_empty() || subs.is_empty() {
        let _ = writeln!(out, "\n[{header}]");
    }
    for (k, v) in direct {
        let _ = writeln!(out, "{} = {}", key(k), value(v));
    }
    let subs: Vec<(&String, &toml::Table)> = subs
        .into_iter()
        .filter_map(|(k, v)| v.as_table().map(|t| (k, t)))
        .collect();
    for (k, st) in subs {
        emit(out, &format!("{header}.{}", key(k)), st, false, false);
    }
}

pub(crate) fn resolved_toml(s: &Study) -> String {
    let file = to_file(s);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Study `{}` resolved from {}: every default filled in (auvmc).",
        s.name, s.source_name
    );
    let _ = writeln!(
        out,
        "# Uncertain quantities: {}; samples: {}; controllers: {}.",
        s.quantities.len(),
        s.samples,
        s.controllers.len()
    );
    let table = toml::Table::try_from(&file).expect("the study serialises");
    for section in [
        "study",
        "vehicle",
        "initial",
        "reference",
        "disturbance",
        "funnel",
        "limits",
        "controller",
        "uncertainty",
        "correlation",
        "actuators",
        "control",
        "sensors",
        "current",
        "requirements",
        "output",
        "sensitivity",
    ] {
        match table.get(section) {
            Some(toml::Value::Table(t)) => {
                emit(&mut out, section, t, false, section == "uncertainty")
            }
            Some(toml::Value::Array(a)) => {
                for x in a {
                    if let toml::Value::Table(t) = x {
                        emit(&mut out, section, t, true, false);
                    }
                }
            }
            _ => {}
        }
    }
    // `[sweep]` in the order of its axes (a table would sort them; the order is the grid's).
    if let Some(sw) = &s.sweep {
        out.push_str("\n[sweep]\n");
        for (k, v) in super::sweep::to_table(sw) {
            let _ = writeln!(out, "{} = {}", key(&k), value(&v));
        }
    }
    // `[tune]` with its keys in the order of the file.
    if let Some(t) = &s.tune {
        out.push_str("\n[tune]\n");
        for line in super::tune::to_lines(t) {
            let _ = writeln!(out, "{line}");
        }
    }
    out
}
