//! Semantic checks of a resolved study. Each problem is an [`Issue`] with the key paths that
//! [`super::parse_study`] turns into a line and column.

use super::error::{suggest, ErrorKind, Issue, Path};
use super::quantity::QuantityRef;
use super::sampler::unit_bounds;
use super::{Distribution, Study};
use crate::control::{Law, MAX_RBF_LEVELS};
use crate::model::disturbance::CHANNEL_NAMES;
use crate::model::{tracking_errors, Sign, VEHICLE_FIELDS};
use crate::study::quantity::INITIAL_NAMES;
use crate::study::schema::{gains_to_array, GAIN_NAMES};

/// The funnel channels.
pub const FUNNEL_NAMES: [&str; 3] = ["rho", "theta", "psi"];
const AXES: [&str; 3] = ["x", "y", "z"];
/// The largest number of steps: the Gauss-Markov RNG counter `step * 5 + channel` must fit a u32.
pub const MAX_STEPS: u32 = (u32::MAX / 5) - 1;
/// RK4 on `kappa x' = -x` is stable for `dt/kappa < 2.785`; a study allows `dt <= 2 kappa`.
pub const DT_OVER_KAPPA_MAX: f64 = 2.0;

fn p(keys: &[&str]) -> Path {
    Path::of(keys)
}

fn finite(at: Path, what: &str, x: f64) -> Result<(), Issue> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(Issue::invalid(
            at,
            format!("{what} = {x} is not a finite number"),
        ))
    }
}

fn positive(at: Path, what: &str, x: f64, unit: &str) -> Result<(), Issue> {
    if x > 0.0 && x.is_finite() {
        Ok(())
    } else {
        Err(Issue::invalid(
            at,
            format!("{what} = {x}{unit} must be positive"),
        ))
    }
}

pub(crate) fn validate(s: &Study) -> Result<(), Issue> {
    study_section(s)?;
    vehicle(s)?;
    limits(s)?;
    initial(s)?;
    reference(s)?;
    disturbance(s)?;
    funnels(s)?;
    controllers(s)?;
    quantities(s)?;
    correlations(s)?;
    requirements(s)?;
    output(s)?;
    sensitivity(s)?;
    super::sea::validate(s)?;
    Ok(())
}

fn study_section(s: &Study) -> Result<(), Issue> {
    if s.name.trim().is_empty() {
        return Err(Issue::invalid(
            p(&["study", "name"]),
            "study.name must not be empty",
        ));
    }
    if s.samples == 0 {
        return Err(Issue::invalid(
            p(&["study", "samples"]),
            "study.samples = 0: a study needs at least one sample",
        )
        .hint("sample 0 is the nominal instance; samples = 1 runs it alone"));
    }
    if !(s.dt_s > 0.0 && s.dt_s.is_finite()) {
        return Err(Issue::invalid(
            p(&["study", "dt_s"]),
            format!("study.dt_s = {} s must be a positive step", s.dt_s),
        )
        .hint("the paper integrates with dt_s = 0.01"));
    }
    if !(s.horizon_s > 0.0 && s.horizon_s.is_finite()) {
        return Err(Issue::invalid(
            p(&["study", "horizon_s"]),
            format!("study.horizon_s = {} s must be positive", s.horizon_s),
        ));
    }
    if s.horizon_s < s.dt_s {
        return Err(Issue::invalid(
            p(&["study", "horizon_s"]),
            format!(
                "study.horizon_s = {} s is shorter than one step (dt_s = {} s)",
                s.horizon_s, s.dt_s
            ),
        )
        .or_at(p(&["study", "dt_s"]))
        .hint("horizon_s is the simulated time in seconds, dt_s the RK4 step"));
    }
    let steps = (s.horizon_s / s.dt_s).round();
    if steps > MAX_STEPS as f64 {
        return Err(Issue::invalid(
            p(&["study", "horizon_s"]),
            format!("horizon_s / dt_s = {steps:.0} steps; at most {MAX_STEPS} are supported"),
        )
        .or_at(p(&["study", "dt_s"])));
    }
    Ok(())
}

fn vehicle(s: &Study) -> Result<(), Issue> {
    for (f, x) in VEHICLE_FIELDS.iter().zip(s.nominal_vehicle.to_array()) {
        let name = f.name;
        let at = p(&["vehicle", name]);
        finite(at.clone(), &format!("vehicle.{name}"), x)?;
        match f.sign {
            Sign::Positive if x <= 0.0 => {
                return Err(Issue::invalid(at, format!("vehicle.{name} = {x} must be positive"))
                .hint("masses, inertias (m..) and linear damping coefficients (d..) are > 0; only rho_g_gml may be negative, the quadratic terms (d..q) zero"));
            }
            Sign::NonNegative if x < 0.0 => {
                return Err(Issue::invalid(at, format!("vehicle.{name} = {x} must be >= 0"))
                .hint("a quadratic damping coefficient (d..q) is the magnitude of the drag on |x| x: 0 (none) or positive, a negative one would push the vehicle faster"));
            }
            _ => {}
        }
    }
    Ok(())
}

fn limits(s: &Study) -> Result<(), Issue> {
    let l = &s.limits;
    for (name, x, unit) in [
        ("max_abs_position_m", l.max_abs_position_m, " m"),
        ("max_speed_mps", l.max_speed_mps, " m/s"),
        ("max_rate_radps", l.max_rate_radps, " rad/s"),
        ("max_abs_pitch_rad", l.max_abs_pitch_rad, " rad"),
        ("max_abs_roll_rad", l.max_abs_roll_rad, " rad"),
    ] {
        positive(p(&["limits", name]), &format!("limits.{name}"), x, unit)?;
    }
    if l.max_abs_pitch_rad >= std::f64::consts::FRAC_PI_2 {
        return Err(Issue::invalid(
            p(&["limits", "max_abs_pitch_rad"]),
            format!(
                "limits.max_abs_pitch_rad = {} rad must be below pi/2 = 1.5708",
                l.max_abs_pitch_rad
            ),
        )
        .hint("the 5-DOF kinematics divide by cos(theta); the default is 1.45"));
    }
    Ok(())
}

fn initial(s: &Study) -> Result<(), Issue> {
    let init: Vec<f64> = s.eta0.iter().chain(&s.nu0).copied().collect();
    for (k, (name, x)) in INITIAL_NAMES.iter().zip(&init).enumerate() {
        let at = p(&["initial", name]);
        finite(at.clone(), &format!("initial.{name}"), *x)?;
        let (lo, hi, _) = QuantityRef::Initial(k).domain(&s.limits);
        if *x < lo || *x > hi {
            let limit = match k {
                0..=2 => "max_abs_position_m",
                3 => "max_abs_pitch_rad",
                5..=7 => "max_speed_mps",
                _ => "max_rate_radps",
            };
            return Err(Issue::invalid(
                at,
                format!("initial.{name} = {x} lies outside limits.{limit} = {hi}"),
            )
            .or_at(p(&["limits", limit]))
            .hint(
                "a start outside [limits] counts as diverged at t = 0; move it or raise the limit",
            ));
        }
    }
    Ok(())
}

fn sines_finite(base: Path, what: &str, sines: &[crate::model::Sine<f64>]) -> Result<(), Issue> {
    for (k, sn) in sines.iter().enumerate() {
        for (f, x) in [("amp", sn.amp), ("freq", sn.freq), ("phase", sn.phase)] {
            finite(
                base.clone().k("sines").i(k).k(f),
                &format!("{what}.sines[{k}].{f}"),
                x,
            )?;
        }
    }
    Ok(())
}

fn reference(s: &Study) -> Result<(), Issue> {
    for (a, axis) in AXES.iter().enumerate() {
        let sig = &s.reference.axes[a];
        let base = p(&["reference", axis]);
        finite(
            base.clone().k("offset"),
            &format!("reference.{axis}.offset"),
            sig.offset,
        )?;
        finite(
            base.clone().k("slope"),
            &format!("reference.{axis}.slope"),
            sig.slope,
        )?;
        sines_finite(base, &format!("reference.{axis}"), &sig.sines)?;
    }
    Ok(())
}

fn disturbance(s: &Study) -> Result<(), Issue> {
    for (c, ch) in CHANNEL_NAMES.iter().enumerate() {
        let d = &s.disturbance.channels[c];
        let at1 = |f: &str| p(&["disturbance", ch, f]);
        let what = |f: &str| format!("disturbance.{ch}.{f}");
        finite(at1("bias"), &what("bias"), d.bias)
            .map_err(|i| i.or_at(p(&["disturbance", "all", "bias"])))?;
        sines_finite(
            p(&["disturbance", ch]),
            &format!("disturbance.{ch}"),
            &d.sines,
        )
        .map_err(|i| i.or_at(p(&["disturbance", "all", "sines"])))?;
        if !(d.gm_sigma >= 0.0 && d.gm_sigma.is_finite()) {
            return Err(Issue::invalid(p(&["disturbance", ch, "gm_sigma"]), format!("{} = {} must be >= 0", what("gm_sigma"), d.gm_sigma))
                .or_at(p(&["disturbance", "all", "gm_sigma"]))
                .hint("gm_sigma is the stationary standard deviation of the Gauss-Markov current; 0 switches it off"));
        }
        positive(at1("gm_tau_s"), &what("gm_tau_s"), d.gm_tau, " s")
            .map_err(|i| i.or_at(p(&["disturbance", "all", "gm_tau_s"])))?;
    }
    Ok(())
}

fn funnels(s: &Study) -> Result<(), Issue> {
    for (j, name) in FUNNEL_NAMES.iter().enumerate() {
        let f = &s.funnels.channels[j];
        let at = |k: &str| p(&["funnel", name, k]);
        let unit = if j == 0 { " m" } else { " rad" };
        positive(
            at("beta_inf"),
            &format!("funnel.{name}.beta_inf"),
            f.beta_inf,
            unit,
        )?;
        finite(at("beta_0"), &format!("funnel.{name}.beta_0"), f.beta_0)?;
        if f.beta_0 <= f.beta_inf {
            return Err(Issue::invalid(
                at("beta_0"),
                format!("funnel.{name}.beta_0 = {} must exceed beta_inf = {}: the funnel shrinks from beta_0 to beta_inf", f.beta_0, f.beta_inf),
            )
            .or_at(at("beta_inf")));
        }
        positive(at("rate"), &format!("funnel.{name}.rate"), f.rate, " 1/s")?;
        positive(
            at("settle_band"),
            &format!("funnel.{name}.settle_band"),
            f.settle_band,
            unit,
        )?;
    }
    // The nominal start must lie inside every funnel (a sampled start outside is a finding).
    let (pd, _) = s.reference.eval(0.0);
    let e = tracking_errors(&s.eta0, &pd, s.convention);
    let z = e.channels();
    let symbol = ["rho_e", "theta_e", "psi_e"];
    for (j, name) in FUNNEL_NAMES.iter().enumerate() {
        let b0 = s.funnels.channels[j].beta_0;
        if z[j].is_nan() || z[j].abs() >= b0 {
            let unit = if j == 0 { "m" } else { "rad" };
            return Err(Issue::invalid(
                p(&["funnel", name, "beta_0"]),
                format!(
                    "the nominal start is outside the {name} funnel: |{}(0)| = {:.4} {unit} >= funnel.{name}.beta_0 = {b0} {unit}",
                    symbol[j],
                    z[j].abs()
                ),
            )
            .or_at(p(&["funnel", name]))
            .or_at(p(&["initial"]))
            .or_at(p(&["reference"]))
            .or_at(p(&["study", "convention"]))
            .hint(format!(
                "raise funnel.{name}.beta_0 above {:.4} (e.g. {:.3}) or move [initial]; the paper's start has rho_e(0) = 12.25 m, \
                 theta_e(0) = 0.218 rad, psi_e(0) = 0.832 rad",
                z[j].abs(),
                (z[j].abs() * 1.2).max(z[j].abs() + 1e-3)
            )));
        }
    }
    Ok(())
}

fn controllers(s: &Study) -> Result<(), Issue> {
    if s.controllers.is_empty() {
        return Err(Issue::invalid(
            p(&["controller"]),
            "a study needs at least one [[controller]]",
        )
        .hint("add e.g.\n    [[controller]]\n    preset = \"tblf\""));
    }
    for (i, nc) in s.controllers.iter().enumerate() {
        let base = Path::of(&["controller"]).i(i);
        if nc.name.trim().is_empty() {
            return Err(Issue::invalid(
                base.clone().k("name"),
                "a controller name must not be empty",
            ));
        }
        if let Some(first) = s.controllers[..i].iter().position(|c| c.name == nc.name) {
            return Err(Issue::invalid(base.clone().k("name"), format!("controller name `{}` is used twice (also by controller {first})", nc.name))
                .kind(ErrorKind::Duplicate)
                .or_at(base.clone().k("preset"))
                .hint("give each [[controller]] a unique name = \"...\" (the name defaults to the preset)"));
        }
        let c = &nc.controller;
        if !(c.rho_standoff_m >= 0.0 && c.rho_standoff_m.is_finite()) {
            return Err(Issue::invalid(
                base.clone().k("rho_standoff_m"),
                format!("rho_standoff_m = {} must be a distance >= 0 m", c.rho_standoff_m),
            )
            .hint("the stand-off rho_d steers rho_e to rho_d > 0 instead of 0; leave it out (0) for the paper's law"));
        }
        if c.nominal != s.nominal_vehicle {
            return Err(Issue::invalid(
                base.clone(),
                format!(
                    "controller `{}` believes in another nominal vehicle than [vehicle]",
                    nc.name
                ),
            ));
        }
        match c.law {
            Law::File(l) => {
                let sampled = s.sea.control_rate_hz.is_some();
                for st in &l.law().states {
                    if st.der.is_none() && !sampled {
                        return Err(Issue::invalid(
                            base.clone().k("law"),
                            format!(
                                "state `{}` of the law file {} has only `on_sample`, and this study's loop is continuous",
                                st.name, l.compiled.file
                            ),
                        )
                        .hint(format!("add `der {} = ...` to the law, or a sampled loop ([control] rate_hz)", st.name)));
                    }
                }
            }
            Law::OpenLoop { tau } => {
                for x in tau {
                    finite(
                        base.clone().k("open_loop_tau"),
                        &format!("controller `{}` open_loop_tau", nc.name),
                        x,
                    )?;
                }
            }
            Law::LosPid(g) => {
                let at = base.clone().k("los_pid");
                let issue = |key: &str, msg: String| {
                    Issue::invalid(at.clone().k(key), msg).or_at(base.clone().k("preset"))
                };
                let name = &nc.name;
                if !(g.lookahead_m > 0.0 && g.lookahead_m.is_finite()) {
                    return Err(issue(
                        "lookahead_m",
                        format!("controller `{name}` los_pid.lookahead_m = {} must be a distance > 0 m", g.lookahead_m),
                    )
                    .hint("the look-ahead Delta fades the approach term near the target; with 0 the desired course jumps as the vehicle passes it (a few vehicle lengths is usual)"));
                }
                if !(g.approach_speed_mps >= 0.0 && g.approach_speed_mps.is_finite()) {
                    return Err(issue(
                        "approach_speed_mps",
                        format!("controller `{name}` los_pid.approach_speed_mps = {} must be a speed >= 0 m/s", g.approach_speed_mps),
                    ));
                }
                if !(g.max_pitch_rad > 0.0 && g.max_pitch_rad < std::f64::consts::FRAC_PI_2) {
                    return Err(issue(
                        "max_pitch_rad",
                        format!("controller `{name}` los_pid.max_pitch_rad = {} must lie in (0, pi/2) rad", g.max_pitch_rad),
                    ));
                }
                for (l, ch) in g.loops.iter().zip(["u", "theta", "psi"]) {
                    let mut gains = vec![("kp", l.kp), ("ki", l.ki)];
                    if ch != "u" {
                        gains.push(("kd", l.kd));
                    }
                    for (k, x) in gains {
                        if !(x >= 0.0 && x.is_finite()) {
                            let key = format!("{k}_{ch}");
                            return Err(issue(
                                &key,
                                format!("controller `{name}` los_pid.{key} = {x} must be a finite gain >= 0"),
                            )
                            .hint("a negative gain destabilises the loop; the defaults come from pole placement (docs/model.md#15-the-los-pid-baseline)"));
                        }
                    }
                    if !(l.tt_s > 0.0 && l.tt_s.is_finite()) {
                        let key = format!("tt_{ch}_s");
                        return Err(issue(
                            &key,
                            format!(
                                "controller `{name}` los_pid.{key} = {} must be a time > 0 s",
                                l.tt_s
                            ),
                        )
                        .hint("the anti-windup tracking time; about 1/bandwidth of the loop"));
                    }
                }
            }
            Law::Pattern => {
                let rbf = &c.rbf;
                if rbf.n_levels == 0 || rbf.n_levels as usize > MAX_RBF_LEVELS {
                    return Err(Issue::invalid(
                        base.clone().k("rbf").k("levels"),
                        format!("{} RBF levels, 1 to {MAX_RBF_LEVELS} allowed", rbf.n_levels),
                    ));
                }
                for x in &rbf.levels[..rbf.n_levels as usize] {
                    finite(base.clone().k("rbf").k("levels"), "an RBF level", *x)?;
                }
                positive(
                    base.clone().k("rbf").k("width"),
                    &format!("controller `{}` rbf.width", nc.name),
                    rbf.width,
                    "",
                )?;
                for (j, ch) in FUNNEL_NAMES.iter().enumerate() {
                    let g = gains_to_array(&c.channels[j]);
                    for (n, (field, x)) in GAIN_NAMES.iter().zip(g).enumerate() {
                        let at = base.clone().k(*ch).k(*field);
                        let issue = |msg: String| {
                            Issue::invalid(at.clone(), msg)
                                .or_at(base.clone().k("gains").k(*field))
                                .or_at(base.clone().k("preset"))
                        };
                        let what = format!("controller `{}` {ch}.{field}", nc.name);
                        if !x.is_finite() {
                            return Err(issue(format!("{what} = {x} is not a finite number")));
                        }
                        let must_be_positive = matches!(*field, "kappa" | "l" | "mlp_b")
                            || (*field == "eps" && !c.exact_e1);
                        if must_be_positive && x <= 0.0 {
                            return Err(issue(format!("{what} = {x} must be positive")));
                        }
                        // Gains and leakages are >= 0; the initial estimates (the last two) are free.
                        if n < GAIN_NAMES.len() - 2 && x < 0.0 {
                            return Err(issue(format!("{what} = {x} must be >= 0")).hint(
                                "a negative gain destabilises the law; 0 switches the term off",
                            ));
                        }
                    }
                }
                let (j, kappa) = (0..3)
                    .map(|j| (j, c.channels[j].kappa))
                    .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
                if s.dt_s > DT_OVER_KAPPA_MAX * kappa {
                    let ch = FUNNEL_NAMES[j];
                    return Err(Issue::invalid(
                        base.clone().k(ch).k("kappa"),
                        format!(
                            "study.dt_s = {} s is too large for controller `{}`: its fastest DSC filter has kappa = {kappa} s ({ch}), \
                             and RK4 on kappa x' = -x is stable only for dt/kappa < 2.78",
                            s.dt_s, nc.name
                        ),
                    )
                    .or_at(base.clone().k("gains").k("kappa"))
                    .or_at(p(&["study", "dt_s"]))
                    .hint(format!("use dt_s <= {} (2 kappa), or raise kappa", DT_OVER_KAPPA_MAX * kappa)));
                }
            }
        }
    }
    Ok(())
}

/// Candidate key paths of a quantity in `[uncertainty]`: quoted dotted name, nested tables, and
/// the same two for the disturbance wildcard.
fn quantity_paths(name: &str) -> Vec<Path> {
    let mut out = vec![p(&["uncertainty", name])];
    let parts: Vec<&str> = name.split('.').collect();
    out.push(Path::of(&[&["uncertainty"], parts.as_slice()].concat()));
    if parts.len() > 2 && parts[0] == "disturbance" {
        let mut w = parts.clone();
        w[1] = "*";
        out.push(p(&["uncertainty", &w.join(".")]));
        out.push(Path::of(&[&["uncertainty"], w.as_slice()].concat()));
    }
    out
}

fn quantity_issue(name: &str, msg: String) -> Issue {
    let mut paths = quantity_paths(name).into_iter();
    let mut issue = Issue::invalid(paths.next().expect("at least one path"), msg);
    for x in paths {
        issue = issue.or_at(x);
    }
    issue
}

fn quantities(s: &Study) -> Result<(), Issue> {
    let nominal = s.nominal_instance();
    let (u_lo, u_hi) = unit_bounds(s.samples, s.design);
    for (n, q) in s.quantities.iter().enumerate() {
        let (Some(r), Some(((dlo, dhi, open), reason))) = (q.quantity_ref(), q.domain(&s.limits))
        else {
            return Err(quantity_issue(
                &q.name,
                format!("unknown uncertain quantity `{}`", q.name),
            )
            .kind(ErrorKind::UnknownName)
            .on_key());
        };
        if s.quantities[..n].iter().any(|o| o.name == q.name) {
            return Err(
                quantity_issue(&q.name, format!("`{}` is uncertain twice", q.name))
                    .kind(ErrorKind::Duplicate)
                    .on_key(),
            );
        }
        let study_nominal = r.get(&nominal);
        if q.nominal.to_bits() != study_nominal.to_bits() && q.nominal != study_nominal {
            return Err(quantity_issue(
                &q.name,
                format!(
                    "`{}`: nominal {} differs from the study's value {study_nominal}",
                    q.name, q.nominal
                ),
            ));
        }
        if let Err((msg, hint)) = q.dist.check() {
            let mut issue = quantity_issue(
                &q.name,
                format!("`{}` ({}): {msg}", q.name, q.dist.kind_name()),
            );
            if let Some(h) = hint {
                issue = issue.hint(h);
            }
            return Err(issue);
        }
        match q.dist {
            Distribution::UniformPct { .. } if q.nominal == 0.0 => {
                return Err(quantity_issue(&q.name, format!("`{}`: uniform_pct of a zero nominal value is no spread at all", q.name))
                    .hint("use { dist = \"uniform\", low = ..., high = ... } for a quantity whose nominal is 0"));
            }
            Distribution::Fixed { value } if value != q.nominal => {
                return Err(quantity_issue(&q.name, format!("`{}`: fixed value {value} differs from the nominal {}", q.name, q.nominal))
                    .hint("sample 0 is the nominal instance: set the nominal value in [vehicle] / [initial] / [disturbance] instead"));
            }
            _ => {}
        }
        let lo = q.dist.quantile(q.nominal, u_lo);
        let hi = q.dist.quantile(q.nominal, u_hi);
        let below = if open { lo <= dlo } else { lo < dlo };
        if below || hi > dhi || !lo.is_finite() || !hi.is_finite() {
            let hint = match q.dist {
                Distribution::Normal { .. } => "a normal draw is unbounded: use truncated_normal (with low/high inside the domain), log_normal or uniform",
                _ => "narrow the distribution",
            };
            let domain = if open {
                format!("({dlo}, {dhi})")
            } else {
                format!("[{dlo}, {dhi}]")
            };
            return Err(quantity_issue(
                &q.name,
                format!(
                    "`{}`: {} can draw values in [{lo:.6}, {hi:.6}], outside {domain} ({})",
                    q.name,
                    q.dist.kind_name(),
                    reason
                ),
            )
            .hint(hint));
        }
    }
    Ok(())
}

/// The most samples of a Latin hypercube with correlated quantities: its re-pairing holds every
/// member's strata in memory (about 12 bytes per member and sample while it is computed).
pub const MAX_CORRELATED_LHS_SAMPLES: u32 = (1 << 22) + 1;

fn corr_at(b: usize) -> Path {
    Path::of(&["correlation"]).i(b)
}

/// `[[correlation]]`: names, shape, entries, positive definiteness.
fn correlations(s: &Study) -> Result<(), Issue> {
    use super::correlation::{matrix_text, smallest_eigenvalue, suggestion, MIN_EIGENVALUE};
    use super::CorrelationKind;
    let names: Vec<&str> = s.quantities.iter().map(|q| q.name.as_str()).collect();
    let mut seen: Vec<(&str, usize)> = Vec::new();
    for (b, c) in s.correlations.iter().enumerate() {
        let at = corr_at(b);
        let k = c.quantities.len();
        if k < 2 {
            return Err(Issue::invalid(
                at.clone().k("quantities"),
                format!("correlation block {b} names {k} quantit{}: a block correlates at least two", if k == 1 { "y" } else { "ies" }),
            )
            .hint("list the quantities of [uncertainty] that move together, e.g. quantities = [\"vehicle.m22\", \"vehicle.m33\"]"));
        }
        for (n, name) in c.quantities.iter().enumerate() {
            let here = at.clone().k("quantities").i(n);
            let Some(q) = s.quantities.iter().find(|q| q.name == *name) else {
                let hint = if QuantityRef::parse(name).is_some() {
                    format!("`{name}` is not uncertain in this study: give it a distribution in [uncertainty] first")
                } else {
                    suggest(name, names.iter().copied())
                };
                return Err(Issue::invalid(
                    here,
                    format!("correlation block {b} names `{name}`, which is not a quantity of [uncertainty]"),
                )
                .kind(ErrorKind::UnknownName)
                .hint(hint));
            };
            if c.quantities[..n].contains(name) {
                return Err(Issue::invalid(
                    here,
                    format!("correlation block {b} names `{name}` twice"),
                )
                .kind(ErrorKind::Duplicate)
                .hint("each quantity has one row and one column of the matrix: name it once"));
            }
            if let Some(&(_, other)) = seen.iter().find(|(x, _)| x == name) {
                return Err(Issue::invalid(
                    here,
                    format!("`{name}` is in two correlation blocks ({other} and {b})"),
                )
                .kind(ErrorKind::Duplicate)
                .or_at(corr_at(other))
                .hint("merge the two blocks into one (a quantity's correlations with all the others belong in one matrix)"));
            }
            if let Distribution::Fixed { .. } = q.dist {
                return Err(Issue::invalid(
                    here,
                    format!("`{name}` is fixed: a quantity that does not vary has no correlation"),
                )
                .or_at(at.clone())
                .hint("remove it from the block, or give it a distribution in [uncertainty]"));
            }
            seen.push((name, b));
        }
        let m = &c.matrix;
        let mat = at.clone().k("matrix");
        if m.len() != k {
            return Err(Issue::invalid(
                mat,
                format!("correlation block {b}: the matrix has {} rows for {k} quantities", m.len()),
            )
            .hint(format!("a {k} x {k} matrix: one row and one column per quantity, in the order of `quantities`")));
        }
        for (i, row) in m.iter().enumerate() {
            if row.len() != k {
                return Err(Issue::invalid(
                    mat.clone().i(i),
                    format!("correlation block {b}: matrix row {i} has {} entries, the matrix is not square ({k} quantities)", row.len()),
                )
                .or_at(mat.clone())
                .hint(format!("a {k} x {k} matrix: one row and one column per quantity, in the order of `quantities`")));
            }
        }
        for (i, row) in m.iter().enumerate() {
            for (j, &x) in row.iter().enumerate() {
                let entry = mat.clone().i(i).i(j);
                if !x.is_finite() || !(-1.0..=1.0).contains(&x) {
                    return Err(Issue::invalid(
                        entry,
                        format!(
                            "correlation block {b}: matrix[{i}][{j}] = {x} lies outside [-1, 1]"
                        ),
                    )
                    .or_at(mat.clone())
                    .hint("a correlation lies in [-1, 1]; 0 is none"));
                }
                if i == j && x != 1.0 {
                    return Err(Issue::invalid(
                        entry,
                        format!("correlation block {b}: matrix[{i}][{i}] = {x}, the diagonal must be 1 (`{}` with itself)", c.quantities[i]),
                    )
                    .or_at(mat.clone())
                    .hint("write 1.0 on the diagonal"));
                }
                if j > i && x != m[j][i] {
                    return Err(Issue::invalid(
                        entry,
                        format!(
                            "correlation block {b}: the matrix is not symmetric: matrix[{i}][{j}] = {x} but matrix[{j}][{i}] = {}",
                            m[j][i]
                        ),
                    )
                    .or_at(mat.clone())
                    .hint(format!("the correlation of `{}` and `{}` is one number: write it in both places", c.quantities[i], c.quantities[j])));
                }
            }
        }
        let r = c.normal_scores();
        let lambda = smallest_eigenvalue(&r);
        if !(lambda > MIN_EIGENVALUE) || super::correlation::cholesky(&r).is_none() {
            let what = match c.kind {
                CorrelationKind::Spearman => {
                    "the normal-score matrix 2 sin(pi rho / 6) of this Spearman matrix"
                }
                CorrelationKind::NormalScores => "the matrix",
            };
            let hint = match suggestion(c) {
                Some(near) => format!(
                    "no such joint distribution exists; the nearest valid matrix (not applied) is matrix = {}",
                    matrix_text(&near)
                ),
                None => "no such joint distribution exists: weaken the correlations".to_string(),
            };
            return Err(Issue::invalid(
                mat,
                format!(
                    "correlation block {b}: {what} is not positive definite: its smallest eigenvalue is {lambda:.4} (it must be > 0)"
                ),
            )
            .hint(hint));
        }
        if s.design == super::Design::LatinHypercube
            && s.samples > MAX_CORRELATED_LHS_SAMPLES
            && !c.is_identity()
        {
            return Err(Issue::invalid(
                p(&["study", "samples"]),
                format!(
                    "a Latin hypercube with correlated quantities allows at most {MAX_CORRELATED_LHS_SAMPLES} samples, this study has {}",
                    s.samples
                ),
            )
            .or_at(p(&["study", "design"]))
            .hint("use design = \"monte_carlo\" (its copula needs no memory), or fewer samples"));
        }
    }
    Ok(())
}

/// The first `[[correlation]]` block that is not the identity, as the refusal of a method that
/// assumes independent inputs.
pub(crate) fn independent_inputs(s: &Study) -> Result<(), Issue> {
    match s.correlations.iter().position(|c| !c.is_identity()) {
        None => Ok(()),
        Some(b) => Err(Issue::invalid(
            corr_at(b).k("quantities"),
            format!(
                "Sobol' indices assume independent inputs, and correlation block {b} makes {} dependent",
                s.correlations[b].quantities.join(", ")
            ),
        )
        .or_at(corr_at(b))
        .hint("with correlated inputs the Spearman sensitivities (method = \"spearman\", the default) still apply; or remove the [[correlation]] block to compute Sobol' indices of the independent model")),
    }
}

fn requirements(s: &Study) -> Result<(), Issue> {
    let r = &s.requirements;
    let at = |k: &str| p(&["requirements", k]);
    if !(r.confidence > 0.0 && r.confidence < 1.0) {
        return Err(Issue::invalid(
            at("confidence"),
            format!(
                "requirements.confidence = {} must lie in (0, 1)",
                r.confidence
            ),
        )
        .hint("e.g. 0.95"));
    }
    for (k, v) in [
        ("max_p_leave_funnel", r.max_p_leave_funnel),
        ("max_p_breach_or_diverge", r.max_p_breach_or_diverge),
    ] {
        if let Some(x) = v {
            if !(x > 0.0 && x <= 1.0) {
                return Err(Issue::invalid(
                    at(k),
                    format!("requirements.{k} = {x} must lie in (0, 1]"),
                )
                .hint("a probability, e.g. 0.01 for 1 %"));
            }
        }
    }
    for (j, ch) in FUNNEL_NAMES.iter().enumerate() {
        if let Some(x) = r.max_settling_p95_s[j] {
            positive(
                p(&["requirements", "max_settling_p95_s", ch]),
                &format!("requirements.max_settling_p95_s.{ch}"),
                x,
                " s",
            )?;
        }
    }
    for (j, ch) in FUNNEL_NAMES.iter().enumerate() {
        if let Some(x) = r.max_settling_p95_bound_s[j] {
            positive(
                p(&["requirements", "max_settling_p95_bound_s", ch]),
                &format!("requirements.max_settling_p95_bound_s.{ch}"),
                x,
                " s",
            )?;
        }
    }
    for (j, ch) in FUNNEL_NAMES.iter().enumerate() {
        if let Some(x) = r.max_iae_p95[j] {
            positive(
                p(&["requirements", "max_iae_p95", ch]),
                &format!("requirements.max_iae_p95.{ch}"),
                x,
                if j == 0 { " m s" } else { " rad s" },
            )?;
        }
    }
    for (j, input) in ["tau_u", "tau_q", "tau_r"].iter().enumerate() {
        if let Some(x) = r.max_peak_input_p95[j] {
            positive(
                p(&["requirements", "max_peak_input_p95", input]),
                &format!("requirements.max_peak_input_p95.{input}"),
                x,
                if j == 0 { " N" } else { " N m" },
            )?;
        }
    }
    for (k, name) in r.controllers.iter().enumerate() {
        if s.controller_index(name).is_none() {
            let names: Vec<&str> = s.controllers.iter().map(|c| c.name.as_str()).collect();
            return Err(Issue::invalid(
                Path::of(&["requirements", "controllers"]).i(k),
                format!("requirements.controllers names `{name}`, which is not a controller of this study"),
            )
            .or_at(at("controllers"))
            .kind(ErrorKind::UnknownName)
            .hint(suggest(name, names.iter().copied())));
        }
    }
    Ok(())
}

fn output(s: &Study) -> Result<(), Issue> {
    let o = &s.output;
    if o.dir.as_os_str().is_empty() {
        return Err(
            Issue::invalid(p(&["output", "dir"]), "output.dir must not be empty")
                .hint("the default is \"reports\""),
        );
    }
    if !(o.trace_interval_s.is_finite() && o.trace_interval_s >= s.dt_s) {
        return Err(Issue::invalid(
            p(&["output", "trace_interval_s"]),
            format!(
                "output.trace_interval_s = {} s is shorter than one step (dt_s = {} s)",
                o.trace_interval_s, s.dt_s
            ),
        )
        .hint(format!(
            "trace rows fall on step points: use trace_interval_s >= {}",
            s.dt_s
        )));
    }
    Ok(())
}

fn sensitivity(s: &Study) -> Result<(), Issue> {
    use super::saltelli::{check_n_base, SobolError, MAX_INPUTS, MAX_N_BASE};
    let n = s.sensitivity.n_base;
    if let Err(e) = check_n_base(n) {
        let hint = match e {
            SobolError::NotPowerOfTwo(_) => {
                let hi = n.next_power_of_two().min(MAX_N_BASE as u64);
                format!(
                    "the Saltelli design stands on a Sobol sequence, whose nets have 2^k points: use {} or {hi}",
                    (hi / 2).max(2)
                )
            }
            _ => format!("use a power of two from 2 to {MAX_N_BASE} (default 1024)"),
        };
        return Err(Issue::invalid(
            p(&["sensitivity", "n_base"]),
            format!("sensitivity.n_base = {n}: {e}"),
        )
        .hint(hint));
    }
    if s.sensitivity.method == super::SensitivityMethod::Sobol
        && !(1..=MAX_INPUTS).contains(&s.quantities.len())
    {
        return Err(Issue::invalid(
            p(&["sensitivity", "method"]),
            format!(
                "sensitivity.method = \"sobol\" needs 1 to {MAX_INPUTS} uncertain quantities; this study has {}",
                s.quantities.len()
            ),
        )
        .hint("list the uncertain quantities in [uncertainty], or use method = \"spearman\""));
    }
    if s.sensitivity.method == super::SensitivityMethod::Sobol {
        independent_inputs(s).map_err(|mut i| {
            i.at.insert(0, p(&["sensitivity", "method"]));
            i.message = format!("sensitivity.method = \"sobol\": {}", i.message);
            i
        })?;
    }
    Ok(())
}

/// Legal but suspicious settings.
pub(crate) fn warnings(s: &Study) -> Vec<String> {
    let mut out = super::sea::warnings(s);
    let r = &s.requirements;
    let n = s.samples as f64;
    // The requirement is checked against the one-sided upper Clopper-Pearson limit at
    // `confidence`; with zero failures in n samples that is 1 - (1-c)^(1/n).
    let alpha_half = 1.0 - r.confidence;
    let best_ucl = 1.0 - alpha_half.powf(1.0 / n);
    for (k, v) in [
        ("max_p_leave_funnel", r.max_p_leave_funnel),
        ("max_p_breach_or_diverge", r.max_p_breach_or_diverge),
    ] {
        if let Some(x) = v {
            if best_ucl >= x {
                let need = super::Requirements::runs_to_show_below(x, r.confidence);
                out.push(format!(
                    "requirements.{k} = {x} cannot hold with {} samples: even with no failure the one-sided {:.0} % upper Clopper-Pearson \
                     limit is {best_ucl:.4}; at least {need} samples are needed",
                    s.samples,
                    100.0 * r.confidence
                ));
            }
        }
    }
    let need = super::Requirements::runs_to_bound_p95(r.confidence);
    if r.has_p95_bounds() && (s.samples as u64) < need {
        out.push(format!(
            "requirements.max_settling_p95_bound_s / max_iae_p95 / max_peak_input_p95 cannot be shown with {} samples: an upper bound of the 95th percentile at {:.0} % confidence needs at least {need}",
            s.samples,
            100.0 * r.confidence
        ));
    }
    let ignored: Vec<String> = s
        .output
        .trace_samples
        .iter()
        .filter(|&&t| t >= s.samples)
        .map(|t| t.to_string())
        .collect();
    if !ignored.is_empty() {
        out.push(format!(
            "output.trace_samples {} are >= samples = {} and are ignored",
            ignored.join(", "),
            s.samples
        ));
    }
    let steps = s.steps() as f64;
    if ((steps * s.dt_s) - s.horizon_s).abs() > 1e-9 * s.horizon_s {
        out.push(format!(
            "horizon_s = {} is not a whole number of steps; it is rounded to {steps} steps = {} s",
            s.horizon_s,
            steps * s.dt_s
        ));
    }
    let (u_lo, u_hi) = unit_bounds(s.samples, s.design);
    for q in &s.quantities {
        let (lo, hi) = (
            q.dist.quantile(q.nominal, u_lo),
            q.dist.quantile(q.nominal, u_hi),
        );
        if q.nominal < lo || q.nominal > hi {
            out.push(format!(
                "`{}`: the nominal {} lies outside the draws [{lo}, {hi}] of its {} distribution (sample 0 is not a typical draw)",
                q.name,
                q.nominal,
                q.dist.kind_name()
            ));
        }
        if is_angle(&q.name) && lo.abs().max(hi.abs()) > ANGLE_WARN_RAD {
            out.push(format!(
                "`{}` draws values in [{lo:.6}, {hi:.6}] rad, beyond 2 pi: angles are in radians (degrees? multiply by pi/180)",
                q.name
            ));
        }
        if let Distribution::UniformPct { pct } = q.dist {
            if pct < 1.0 {
                out.push(format!(
                    "`{}`: pct = {pct} is {pct} % of the nominal, not {:.0} %: pct is a percentage (10 % is pct = 10)",
                    q.name,
                    100.0 * pct
                ));
            }
        }
    }
    if s.convention == crate::model::Convention::Paper {
        for c in &s.controllers {
            if matches!(c.controller.law, Law::LosPid(_)) {
                out.push(format!(
                    "controller `{}` (los_pid) runs under convention = \"paper\", where zero error puts the target dead astern: \
                     LOS guidance steers towards the target, so its heading error stays near pi and its funnel verdicts say nothing \
                     about tracking; for a fair funnel comparison use convention = \"mirrored\" with the start turned by pi in \
                     heading (psi + pi) and mirrored in pitch (-theta) (studies/README.md, [study] convention)",
                    c.name
                ));
            }
        }
    }
    let nominal = s.nominal_instance();
    for name in ["initial.psi", "current.direction_rad"] {
        let Some(r) = QuantityRef::parse(name) else {
            continue;
        };
        let v = r.get(&nominal);
        if v.abs() > ANGLE_WARN_RAD {
            out.push(format!(
                "{name} = {v} rad is beyond 2 pi: angles are in radians (degrees? {v} deg is {:.6} rad)",
                v.to_radians()
            ));
        }
    }
    out
}

/// Beyond this magnitude [rad] an angle was most likely written in degrees (2 pi plus a margin
/// for rounding).
const ANGLE_WARN_RAD: f64 = std::f64::consts::TAU * (1.0 + 1e-9);

/// Whether the quantity `name` is an angle [rad]: a heading, a pitch, a direction or a phase.
fn is_angle(name: &str) -> bool {
    name == "initial.theta"
        || name == "initial.psi"
        || name.ends_with(".phase")
        || name.ends_with("_rad")
}
