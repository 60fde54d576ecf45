//! Study files: schema, validation, sampling.
//!
//! A study file (TOML, documented key by key in `studies/README.md`) becomes a typed, validated
//! [`Study`]; [`Study::sampler`] then gives the instances to simulate. Sample 0 is always the
//! nominal instance; the draw of sample `i >= 1` depends only on `(seed, i)` (and, for a Latin
//! hypercube, on `samples`), never on threads, batches or backend. Every controller of a study
//! sees the same draws (common random numbers).
//!
//! Errors are [`StudyError`]s with the file, line, column and a hint; nothing here panics on a
//! bad file.

pub mod correlation;
pub mod dist;
pub mod error;
pub mod quantity;
mod resolve;
pub mod saltelli;
pub mod sampler;
pub mod schema;
pub mod sea;
pub mod six_dof;
pub mod sweep;
pub mod tune;
mod validate;
mod write;

use std::path::{Path as FsPath, PathBuf};

pub use correlation::{Correlation, CorrelationKind};
pub use dist::{normal_cdf, normal_quantile, Distribution};
pub use error::{ErrorKind, StudyError};
pub use quantity::{catalogue_names, quantity_id, QuantityRef};
pub use sampler::{Draw, Sampler};

use crate::control::Controller;
use crate::model::{Convention, Disturbance, Funnels, Reference, Vehicle};
use crate::sim::{Instance, Limits, Setup};
use error::{Issue, Locator, Path};

/// How the sensitivity of the metrics to the quantities is measured (`[sensitivity] method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensitivityMethod {
    /// Spearman rank correlations of every run (`sensitivity.parquet`).
    #[default]
    Spearman,
    /// Sobol' indices from a Saltelli design (`auvmc sobol`, `sobol.parquet`).
    Sobol,
}

/// `[sensitivity]`, resolved.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SensitivitySpec {
    pub method: SensitivityMethod,
    /// Rows of the Saltelli design (a power of two, 2 ..= 65536; default 1024): it costs
    /// `n_base (d + 2)` runs per controller for `d` uncertain quantities.
    pub n_base: u64,
}

/// The default `[sensitivity] n_base`.
pub const DEFAULT_N_BASE: u64 = 1024;

/// How samples `1..samples` are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Design {
    /// Independent uniforms per (sample, quantity).
    #[default]
    #[serde(alias = "mc")]
    MonteCarlo,
    /// One draw per stratum `[k, k+1)/(samples-1)` of every quantity, strata paired at random.
    #[serde(alias = "lhs")]
    LatinHypercube,
}

impl Design {
    pub fn name(self) -> &'static str {
        match self {
            Design::MonteCarlo => "monte_carlo",
            Design::LatinHypercube => "latin_hypercube",
        }
    }
}

/// A controller of the comparison under its study name.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NamedController {
    pub name: String,
    pub controller: Controller<f64>,
}

/// An uncertain quantity: its catalogue name (`vehicle.m11`, `initial.x`,
/// `disturbance.u.sines.0.amp`, `disturbance.r.gm_sigma`...), nominal value and distribution.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Quantity {
    pub name: String,
    pub nominal: f64,
    pub dist: Distribution,
    /// A law-file controller's parameter drawn per instance (`controller.<name>.<param>`, not a
    /// catalogue name); `None` for a catalogue quantity.
    #[serde(skip)]
    pub law: Option<LawQuantity>,
}

/// Where a drawn law parameter goes: its draw slot (`Instance::law_draw`), the controller and
/// parameter it belongs to, and the parameter's range from its law file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawQuantity {
    pub slot: u8,
    /// Index into [`Study::controllers`].
    pub controller: usize,
    /// The parameter's index in its law.
    pub param: usize,
    pub lo: f64,
    pub hi: f64,
}

impl Quantity {
    /// The catalogue entry, or the draw slot of a law parameter (`None` only for a name not in
    /// the catalogue, which validation rejects).
    pub fn quantity_ref(&self) -> Option<QuantityRef> {
        match self.law {
            Some(l) => Some(QuantityRef::Law {
                slot: l.slot,
                id: quantity::law_param_id(&self.name),
            }),
            None => QuantityRef::parse(&self.name),
        }
    }

    /// The values the quantity may take (`QuantityRef::domain`; a law parameter's range from
    /// its law file) and what that means.
    pub fn domain(&self, limits: &Limits<f64>) -> Option<((f64, f64, bool), &'static str)> {
        match self.law {
            Some(l) => Some((
                (l.lo, l.hi, false),
                "a law parameter's range is its `param ... in [lo, hi]` line",
            )),
            None => {
                let r = QuantityRef::parse(&self.name)?;
                Some((r.domain(limits), r.domain_reason()))
            }
        }
    }

    /// The catalogue id that keys this quantity's random numbers.
    pub fn id(&self) -> Option<u32> {
        self.quantity_ref().map(|q| q.id())
    }
}

/// Pass/fail criteria of a study (all optional); the run's exit code says whether they hold.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Requirements {
    /// Confidence level of the upper confidence limits (default 0.95).
    pub confidence: f64,
    /// Upper confidence limit of P(status != ok) must be below this.
    pub max_p_leave_funnel: Option<f64>,
    /// Upper confidence limit of P(barrier_breached or diverged) must be below this.
    pub max_p_breach_or_diverge: Option<f64>,
    /// 95th percentile of the settling time [s] of (rho, theta, psi) must be below these.
    pub max_settling_p95_s: [Option<f64>; 3],
    /// An upper confidence bound (at `confidence`, an order statistic) of the 95th percentile of
    /// the settling time [s] of (rho, theta, psi), unsettled and stopped runs infinitely slow,
    /// must be below these.
    pub max_settling_p95_bound_s: [Option<f64>; 3],
    /// An upper confidence bound (at `confidence`, an order statistic) of the 95th percentile of
    /// the IAE of (rho [m s], theta, psi [rad s]) must be below these.
    pub max_iae_p95: [Option<f64>; 3],
    /// The same of the peak |input| the plant received, (tau_u [N], tau_q, tau_r [N m]).
    pub max_peak_input_p95: [Option<f64>; 3],
    /// The controllers the requirements apply to (default: all).
    pub controllers: Vec<String>,
    /// Stop sampling as soon as every probability requirement is decided by the anytime-valid
    /// gate of `crate::stats::gate` (default false).
    pub sequential: bool,
}

impl Requirements {
    /// The fewest runs with which `P < p` can be shown at `confidence` (the one-sided upper
    /// Clopper-Pearson limit below `p` with no failure at all): with none in `n` runs that limit
    /// is `1 - (1 - c)^(1/n)`, below `p` exactly when `n > ln(1 - c) / ln(1 - p)`.
    pub fn runs_to_show_below(p: f64, confidence: f64) -> u64 {
        if p >= 1.0 {
            return 1;
        }
        ((1.0 - confidence).ln() / (1.0 - p).ln()).floor() as u64 + 1
    }

    /// The fewest runs for which an order-statistic upper bound of the 95th percentile exists at
    /// `confidence`: `1 - 0.95^n >= c` (the largest of `n` runs is then the bound).
    pub fn runs_to_bound_p95(confidence: f64) -> u64 {
        ((1.0 - confidence).ln() / 0.95f64.ln()).ceil().max(1.0) as u64
    }

    /// Whether a 95th-percentile requirement judged on such a bound is set.
    pub fn has_p95_bounds(&self) -> bool {
        self.max_settling_p95_bound_s
            .iter()
            .chain(&self.max_iae_p95)
            .chain(&self.max_peak_input_p95)
            .any(Option::is_some)
    }

    /// Whether any criterion is set.
    pub fn any(&self) -> bool {
        self.max_p_leave_funnel.is_some()
            || self.max_p_breach_or_diverge.is_some()
            || self.max_settling_p95_s.iter().any(|x| x.is_some())
            || self.has_p95_bounds()
    }
}

/// What to write and trace.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OutputSpec {
    /// Parent directory of run directories (default `reports`), relative to the working directory.
    pub dir: PathBuf,
    /// Samples whose trajectories are traced (default `[0]`), sorted, without repeats. Indices at
    /// or above `samples` are ignored.
    pub trace_samples: Vec<u32>,
    /// Interval between trace rows [s] (default 0.1), rounded to whole steps.
    pub trace_interval_s: f64,
    /// How many worst samples the report details (default 5).
    pub worst_cases: u32,
}

/// A validated study with every default filled in.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Study {
    pub name: String,
    pub seed: u64,
    pub samples: u32,
    pub design: Design,
    pub dt_s: f64,
    pub horizon_s: f64,
    pub convention: Convention,
    pub limits: Limits<f64>,
    /// `[vehicle] model`: the plant every sample integrates (default the paper's 5-DOF plant;
    /// its `[vehicle]` parameters are then the controllers' design model alone).
    pub plant: crate::sim::Plant,
    pub nominal_vehicle: Vehicle<f64>,
    pub eta0: [f64; 5],
    pub nu0: [f64; 5],
    pub disturbance: Disturbance<f64>,
    pub reference: Reference<f64>,
    pub funnels: Funnels<f64>,
    pub controllers: Vec<NamedController>,
    /// Uncertain quantities in catalogue-id order.
    pub quantities: Vec<Quantity>,
    /// `[[correlation]]` blocks of quantities drawn with a Gaussian copula (empty: every
    /// quantity independent).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub correlations: Vec<Correlation>,
    pub requirements: Requirements,
    pub output: OutputSpec,
    /// `[sensitivity]`.
    pub sensitivity: SensitivitySpec,
    /// The loop at sea (`[actuators]`, `[control]`, `[sensors]`, `[current]`).
    pub sea: sea::SeaSpec,
    /// `[sweep]`: the keys swept and their values (`None`: a single study).
    pub sweep: Option<sweep::SweepSpec>,
    /// `[tune]`: what `auvmc tune` moves and how it judges it (`None`: no tuning table).
    pub tune: Option<tune::TuneSpec>,
    /// The file name the study came from (as given to [`load_study`] / [`parse_study`]).
    pub source_name: String,
}

impl Study {
    /// Controller name -> SHA-256 (hex) of the text of its law file, for every law-file
    /// controller (run.json records them).
    pub fn law_hashes(&self) -> std::collections::BTreeMap<String, String> {
        self.controllers
            .iter()
            .filter_map(|c| match &c.controller.law {
                crate::control::Law::File(l) => Some((c.name.clone(), l.compiled.sha256.clone())),
                _ => None,
            })
            .collect()
    }

    /// The setup of controller `controller` (an index into [`Study::controllers`]).
    pub fn setup(&self, controller: usize) -> Setup<f64> {
        Setup {
            reference: self.reference,
            funnels: self.funnels,
            controller: self.controllers[controller].controller,
            convention: self.convention,
            dt: self.dt_s,
            steps: self.steps(),
            limits: self.limits,
            seed: self.seed,
            sea: self.sea.schedule(self.dt_s),
            plant: self.plant,
        }
    }

    /// Number of RK4 steps: the horizon rounded to whole steps.
    pub fn steps(&self) -> u32 {
        Setup::<f64>::steps_for(self.horizon_s, self.dt_s)
    }

    /// Steps between trace rows (`trace_interval_s / dt_s` rounded, at least 1).
    pub fn trace_every(&self) -> u32 {
        ((self.output.trace_interval_s / self.dt_s).round().max(1.0)).min(u32::MAX as f64) as u32
    }

    /// The traced samples that exist (`< samples`).
    pub fn traced_samples(&self) -> Vec<u32> {
        self.output
            .trace_samples
            .iter()
            .copied()
            .filter(|&s| s < self.samples)
            .collect()
    }

    /// The index of the controller named `name`.
    pub fn controller_index(&self, name: &str) -> Option<usize> {
        self.controllers.iter().position(|c| c.name == name)
    }

    /// The nominal instance (sample 0): its drawn law parameters at their controllers' values.
    pub fn nominal_instance(&self) -> Instance<f64> {
        let mut inst = quantity::nominal_instance(
            self.nominal_vehicle,
            self.eta0,
            self.nu0,
            self.disturbance,
            self.sea.params,
        );
        for q in &self.quantities {
            if let Some(l) = q.law {
                inst.law_draw[l.slot as usize] = q.nominal;
            }
        }
        inst
    }

    pub fn sampler(&self) -> Sampler {
        Sampler::new(self)
    }

    /// The study with every default filled in, as TOML that [`parse_study`] reads back to an
    /// equal `Study` (given the same file name).
    pub fn resolved_toml(&self) -> String {
        write::resolved_toml(self)
    }

    /// The semantic checks (also run by [`parse_study`]); errors carry no line or column.
    pub fn validate(&self) -> Result<(), StudyError> {
        validate::validate(self).map_err(|i| i.into_error(&self.source_name))
    }

    /// `Ok` when the uncertain quantities are drawn independently (no `[[correlation]]` block,
    /// or only blocks with the identity matrix); else the error that refuses a method which
    /// assumes independent inputs (Sobol' indices), located at the first such block.
    pub fn independent_inputs(&self) -> Result<(), StudyError> {
        validate::independent_inputs(self).map_err(|i| i.into_error(&self.source_name))
    }

    /// The standard-normal scores `z` of independent inputs (one per study quantity, in study
    /// order) mapped in place to those of this study's Gaussian copula: `z <- L z` over the
    /// members of every `[[correlation]]` block that is not the identity (`L` the lower Cholesky
    /// factor of its normal-score matrix, members in study order, as the Monte Carlo sampler
    /// does); the other entries are left as they are. For searches in standard-normal space
    /// (`auvmc rare`, `falsify`). Panics when `z.len() != quantities.len()`.
    pub fn correlate_scores(&self, z: &mut [f64]) {
        assert_eq!(z.len(), self.quantities.len(), "one score per quantity");
        let names: Vec<&str> = self.quantities.iter().map(|q| q.name.as_str()).collect();
        for c in self.correlations.iter().filter(|c| !c.is_identity()) {
            let block = correlation::CopulaBlock::new(c, &names)
                .expect("a validated study's correlation blocks name its quantities and are positive definite");
            let x: Vec<f64> = block.members.iter().map(|&q| z[q]).collect();
            for (j, &q) in block.members.iter().enumerate() {
                if !block.row_is_unit(j) {
                    z[q] = (0..=j).map(|m| block.at(j, m) * x[m]).sum();
                }
            }
        }
    }

    /// Things that are legal but probably not meant, one line each (e.g. requirements that the
    /// sample count cannot demonstrate even with zero failures).
    pub fn warnings(&self) -> Vec<String> {
        validate::warnings(self)
    }
}

/// Reads and parses a study file. A missing or unreadable file is a [`StudyError`] too.
pub fn load_study(path: &FsPath) -> Result<Study, StudyError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| {
        StudyError::new(ErrorKind::Io, &name, format!("cannot read the study file: {e}"))
            .with_hint(Some("check the path; shipped studies live in studies/ (paper.toml, quick.toml, template.toml)".into()))
    })?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let off = e.utf8_error().valid_up_to();
        let text = String::from_utf8_lossy(e.as_bytes()).into_owned();
        StudyError::new(
            ErrorKind::Syntax,
            &name,
            "the study file is not valid UTF-8",
        )
        .at_offset(&text, off)
    })?;
    parse_study(&text, &name)
}

/// Parses and validates a study from its text; `file_name` is used in messages and as the default
/// study name (its stem).
pub fn parse_study(text: &str, file_name: &str) -> Result<Study, StudyError> {
    let doc = toml::de::DeTable::parse(text)
        .map_err(|e| from_toml_error(&e, None, text, file_name, None))?;
    let locator = Locator {
        root: doc.get_ref(),
    };
    let file: schema::StudyFile =
        serde::Deserialize::deserialize(toml::de::Deserializer::from(doc.clone()))
            .map_err(|e| from_toml_error(&e, None, text, file_name, Some(&locator)))?;
    let raw_quantities = match doc.get_ref().get("uncertainty") {
        Some(v) => resolve::walk_uncertainty(v, text, file_name, &locator)?,
        None => Vec::new(),
    };
    let located = |issue: Issue| -> StudyError {
        let span = locator.locate(&issue);
        let mut err = issue.into_error(file_name);
        if let Some(s) = span {
            err = err.at_offset(text, s.start);
        }
        err
    };
    let study = resolve::resolve(&file, raw_quantities, file_name).map_err(located)?;
    validate::validate(&study).map_err(located)?;
    let study = match doc.get_ref().get("sweep") {
        Some(v) => sweep::attach(study, v, text, file_name)?,
        None => study,
    };
    match doc.get_ref().get("tune") {
        Some(v) => tune::attach(study, v, text, file_name),
        None => Ok(study),
    }
}

/// A toml / serde error as a [`StudyError`], with a "did you mean" for unknown keys and names.
fn from_toml_error(
    e: &toml::de::Error,
    fallback_span: Option<std::ops::Range<usize>>,
    text: &str,
    file: &str,
    locator: Option<&Locator>,
) -> StudyError {
    let msg = e.message().trim().to_string();
    let mut span = e.span().or(fallback_span);
    let (kind, message, hint) =
        if let Some((name, expected)) = parse_unknown(&msg, "unknown field `") {
            // Point at the key itself when serde reported the whole table.
            if let (Some(l), Some(s)) = (locator, span.clone()) {
                if let Some(k) = l.key_inside(&s, &name) {
                    span = Some(k);
                }
            }
            let table = match (locator, span.clone()) {
                (Some(l), Some(s)) => l.path_of(&s).map(|mut p| {
                    p.0.pop();
                    p
                }),
                _ => None,
            };
            let place = match table {
                Some(ref p) if !p.0.is_empty() => format!(" in [{}]", display_table(p)),
                Some(_) => " at the top level".to_string(),
                None => String::new(),
            };
            // In a los_pid controller, a gain table's or the controller's own unknown key is
            // most likely one of [controller.los_pid]'s: suggest from that list.
            let los_pid = match (locator, &table) {
                (Some(l), Some(p)) => match p.0.as_slice() {
                    [error::Seg::Key(c), error::Seg::Idx(i), rest @ ..]
                        if c == "controller" && rest.len() <= 1 =>
                    {
                        l.str_at(&Path::of(&["controller"]).i(*i).k("preset"))
                            .is_some_and(|p| p == "los_pid")
                    }
                    _ => false,
                },
                _ => false,
            };
            let hint = if los_pid
                && !table
                    .as_ref()
                    .is_some_and(|p| p.to_string().ends_with("los_pid"))
            {
                Some(format!(
                    "{} (a los_pid controller's parameters go in [controller.los_pid])",
                    error::suggest(&name, schema::LOS_PID_KEYS.iter().copied())
                ))
            } else if expected.is_empty() {
                None
            } else {
                Some(error::suggest(&name, expected.iter().map(|s| s.as_str())))
            };
            (
                ErrorKind::UnknownKey,
                format!("unknown key `{name}`{place}"),
                hint,
            )
        } else if let Some((name, expected)) = parse_unknown(&msg, "unknown variant `") {
            let hint = if expected.is_empty() {
                None
            } else {
                Some(error::suggest(&name, expected.iter().map(|s| s.as_str())))
            };
            let key = match (locator, span.clone()) {
                (Some(l), Some(s)) => l
                    .path_of(&s)
                    .map(|k| format!(" for {k}"))
                    .unwrap_or_default(),
                _ => String::new(),
            };
            (
                ErrorKind::UnknownName,
                format!("unknown value `{name}`{key}"),
                hint,
            )
        } else if msg.starts_with("invalid type")
            || msg.starts_with("invalid value")
            || msg.starts_with("invalid length")
        {
            let msg = msg
                .replace("expected f64", "expected a number")
                .replace("expected u32", "expected a non-negative integer");
            // Name the key whose value this is.
            let key = match (locator, span.clone()) {
                (Some(l), Some(s)) => l.path_of(&s),
                _ => None,
            };
            let msg = match key {
                Some(k) => format!("{k}: {msg}"),
                None => msg,
            };
            (ErrorKind::WrongType, msg, None)
        } else if msg.starts_with("missing field") {
            let mut msg = msg.replacen("missing field", "missing key", 1);
            if let (Some(l), Some(s)) = (locator, span.clone()) {
                if let Some(p) = l.path_of(&s) {
                    msg = format!("{msg} in [{p}]");
                }
            }
            (ErrorKind::MissingKey, msg, None)
        } else if locator.is_none() {
            (ErrorKind::Syntax, format!("TOML syntax error: {msg}"), None)
        } else {
            (ErrorKind::Invalid, msg, None)
        };
    let mut err = StudyError::new(kind, file, message).with_hint(hint);
    if let Some(s) = span {
        err = err.at_offset(text, s.start);
    }
    err
}

/// `[controller[1].rho]` style.
fn display_table(p: &Path) -> String {
    p.to_string()
}

/// From serde's "unknown field `x`, expected one of `a`, `b`" (or "expected `a` or `b`", "there
/// are no fields"): the name and the expected names.
fn parse_unknown(msg: &str, prefix: &str) -> Option<(String, Vec<String>)> {
    let rest = msg.strip_prefix(prefix)?;
    let end = rest.find('`')?;
    let name = rest[..end].to_string();
    let tail = &rest[end + 1..];
    let expected: Vec<String> = tail
        .split('`')
        .skip(1)
        .step_by(2)
        .map(|s| s.to_string())
        .collect();
    Some((name, expected))
}
