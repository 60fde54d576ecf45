//! Study-file tests: the shipped studies, every kind of bad file (with its line), the sampler's
//! determinism and stratification, the distributions' quantiles and the resolved-TOML round trip.

use std::path::{Path, PathBuf};

use auvmc::control::{presets, Barrier, Law};
use auvmc::model::{Convention, Disturbance, Funnels, Reference, Vehicle};
use auvmc::rng::{self, Stream};
use auvmc::scenario::{paper_instance, paper_setup};
use auvmc::study::{
    load_study, normal_cdf, normal_quantile, parse_study, quantity_id, Design, Distribution,
    ErrorKind, Study, StudyError,
};

fn studies_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("studies")
}

fn shipped(name: &str) -> Study {
    let path = studies_dir().join(name);
    load_study(&path).unwrap_or_else(|e| panic!("{name} does not load:\n{e}"))
}

fn parse(text: &str) -> Study {
    parse_study(text, "t.toml")
        .unwrap_or_else(|e| panic!("should parse:\n{e}\n--- text ---\n{text}"))
}

fn parse_err(text: &str) -> StudyError {
    match parse_study(text, "bad.toml") {
        Ok(_) => panic!("should be rejected:\n{text}"),
        Err(e) => e,
    }
}

/// Asserts the error kind and line, that the display starts with `bad.toml:LINE:COL:` and that
/// the message (or hint) contains `needle`.
#[track_caller]
fn assert_bad(text: &str, kind: ErrorKind, line: usize, needle: &str) -> StudyError {
    let e = parse_err(text);
    let shown = e.to_string();
    assert_eq!(e.kind(), kind, "kind of\n{shown}\n--- text ---\n{text}");
    assert_eq!(
        e.line(),
        Some(line),
        "line of\n{shown}\n--- text ---\n{text}"
    );
    let col = e.column().expect("a column");
    assert!(
        shown.starts_with(&format!("bad.toml:{line}:{col}: ")),
        "{shown}"
    );
    assert!(shown.contains(needle), "`{needle}` not in\n{shown}");
    e
}

// ---------------------------------------------------------------------------------------------
// Shipped studies

#[test]
fn shipped_studies_parse_validate_and_have_no_warnings() {
    let mut names: Vec<String> = std::fs::read_dir(studies_dir())
        .expect("studies/ exists")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    names.sort();
    for must in ["paper.toml", "quick.toml", "template.toml"] {
        assert!(names.iter().any(|n| n == must), "studies/{must} is shipped");
    }
    for name in &names {
        let s = shipped(name);
        s.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
        // remus100.toml, its cross-flow and 6-DOF variants and its tuning study fly los_pid under the
        // paper's convention on purpose (their comments say so): that warning, and no other.
        let w = s.warnings();
        let (paper_los, rest): (Vec<&String>, Vec<&String>) = w
            .iter()
            .partition(|x| x.contains("(los_pid) runs under convention = \"paper\""));
        assert!(rest.is_empty(), "{name}: {rest:?}");
        assert_eq!(
            paper_los.len(),
            usize::from(
                [
                    "remus100.toml",
                    "remus100_crossflow.toml",
                    "remus100_6dof.toml",
                    "tune_remus100.toml"
                ]
                .contains(&name.as_str())
            ),
            "{name}: {w:?}"
        );
        assert_eq!(
            s.source_name,
            studies_dir().join(name).display().to_string()
        );
    }
}

#[test]
fn paper_study_is_the_papers_scenario_with_four_controllers() {
    let s = shipped("paper.toml");
    assert_eq!(s.nominal_instance(), paper_instance());
    assert_eq!(
        (s.dt_s, s.horizon_s, s.convention),
        (0.01, 60.0, Convention::Paper)
    );
    let names: Vec<&str> = s.controllers.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["tblf", "log_blf", "ft_quadratic", "backstepping"]);
    for (i, n) in names.iter().enumerate() {
        let mut want = paper_setup(n);
        want.seed = s.seed;
        assert_eq!(s.setup(i), want, "{n}");
    }
    // Masses and damping +-20 %, disturbance amplitude and phase, start position and heading.
    for p in [
        "m11", "m22", "m33", "m55", "m66", "d11", "d22", "d33", "d55", "d66",
    ] {
        let q = s
            .quantities
            .iter()
            .find(|q| q.name == format!("vehicle.{p}"))
            .expect(p);
        assert_eq!(q.dist, Distribution::UniformPct { pct: 20.0 });
    }
    for ch in ["u", "v", "w", "q", "r"] {
        for f in [
            "sines.0.amp",
            "sines.0.phase",
            "sines.1.amp",
            "sines.1.phase",
        ] {
            assert!(
                s.quantities
                    .iter()
                    .any(|q| q.name == format!("disturbance.{ch}.{f}")),
                "{ch}.{f}"
            );
        }
    }
    for f in ["x", "y", "z", "psi"] {
        assert!(s
            .quantities
            .iter()
            .any(|q| q.name == format!("initial.{f}")));
    }
    assert_eq!(s.requirements.max_p_leave_funnel, Some(0.01));
    assert_eq!(s.requirements.confidence, 0.95);
}

#[test]
fn quick_study_is_small() {
    let s = shipped("quick.toml");
    assert!(s.samples <= 32 && s.horizon_s <= 20.0 && s.dt_s == 0.01);
    assert!((2..=3).contains(&s.controllers.len()));
    assert_eq!(s.output.trace_samples, [0, 1, 2, 3]);
    assert!(s.requirements.any());
}

#[test]
fn quick_study_nominal_runs_of_every_controller_complete() {
    let s = shipped("quick.toml");
    let draw = s.sampler().draw(&s, 0);
    for i in 0..s.controllers.len() {
        let (out, _) = auvmc::sim::simulate(&s.setup(i), &draw.instance, None);
        assert!(
            out.t_end_s > 0.0 && out.channels.iter().all(|c| c.peak_ratio.is_finite()),
            "{}: {out:?}",
            s.controllers[i].name
        );
    }
}

#[test]
fn an_empty_file_is_the_paper_scenario_with_documented_defaults() {
    let s = parse_study("", "studies/my-run.toml").unwrap();
    assert_eq!(s.name, "my-run");
    assert_eq!((s.seed, s.samples, s.design), (1, 100, Design::MonteCarlo));
    assert_eq!((s.dt_s, s.horizon_s), (0.01, 60.0));
    assert_eq!(s.nominal_vehicle, Vehicle::PAPER);
    assert_eq!(s.disturbance, Disturbance::paper());
    assert_eq!(s.reference, Reference::paper());
    assert_eq!(s.funnels, Funnels::paper());
    assert_eq!(s.nominal_instance(), paper_instance());
    assert_eq!(s.controllers.len(), 1);
    assert_eq!(s.controllers[0].name, "tblf");
    let mut want = paper_setup("tblf");
    want.seed = 1;
    assert_eq!(s.setup(0), want);
    assert!(s.quantities.is_empty());
    assert_eq!(s.requirements.confidence, 0.95);
    assert!(!s.requirements.any());
    assert_eq!(s.requirements.controllers, ["tblf"]);
    assert_eq!(s.output.dir, PathBuf::from("reports"));
    assert_eq!(s.output.trace_samples, [0]);
    assert_eq!((s.output.trace_interval_s, s.output.worst_cases), (0.1, 5));
    assert_eq!(s.trace_every(), 10);
    assert_eq!(s.steps(), 6000);
}

// ---------------------------------------------------------------------------------------------
// Overrides

#[test]
fn controller_overrides_take_precedence_per_channel() {
    let s = parse(
        r#"
[[controller]]
name = "mine"
preset = "log_blf"
finite_time = false
exact_e1 = true
[controller.gains]
kappa = 0.02
k = 1.5
[controller.theta]
k = 9.0
[controller.rbf]
levels = [-1.0, 0.0, 1.0]
width = 1.5

[[controller]]
preset = "open_loop"
open_loop_tau = [10.0, 0.0, -1.0]
"#,
    );
    let c = &s.controllers[0].controller;
    assert_eq!(s.controllers[0].name, "mine");
    assert_eq!(c.barrier, Barrier::Log);
    assert!(!c.finite_time && c.exact_e1 && c.mlp && c.nominal_compensation);
    assert_eq!(
        [c.channels[0].k, c.channels[1].k, c.channels[2].k],
        [1.5, 9.0, 1.5]
    );
    assert!(c.channels.iter().all(|g| g.kappa == 0.02));
    // Untouched gains keep the preset's values.
    assert_eq!(c.channels[2].kc, presets::paper_gains()[2].kc);
    assert_eq!((c.rbf.n_levels, c.rbf.width), (3, 1.5));
    assert_eq!(&c.rbf.levels[..4], &[-1.0, 0.0, 1.0, 0.0]);
    assert_eq!(s.controllers[1].name, "open_loop");
    assert_eq!(
        s.controllers[1].controller.law,
        Law::OpenLoop {
            tau: [10.0, 0.0, -1.0]
        }
    );
}

#[test]
fn nominal_overrides_and_settle_band_default() {
    let s = parse(
        r#"
[vehicle]
m11 = 30
[initial]
x = 14.0
u = 0.2
[disturbance.all]
gm_sigma = 0.05
[disturbance.r]
bias = 0.1
sines = []
[funnel.rho]
beta_inf = 2.0
[reference.z]
offset = -12.0
"#,
    );
    assert_eq!(s.nominal_vehicle.m11, 30.0);
    assert_eq!(
        s.controllers[0].controller.nominal, s.nominal_vehicle,
        "the controller believes the nominal vehicle"
    );
    assert_eq!((s.eta0[0], s.nu0[0]), (14.0, 0.2));
    assert!(s.disturbance.channels.iter().all(|c| c.gm_sigma == 0.05));
    assert_eq!(s.disturbance.channels[4].bias, 0.1);
    assert!(s.disturbance.channels[4].sines.iter().all(|x| x.amp == 0.0));
    assert_eq!(
        s.disturbance.channels[0].sines,
        Disturbance::paper().channels[0].sines
    );
    assert_eq!(
        s.funnels.channels[0].settle_band, 2.0,
        "settle_band follows beta_inf"
    );
    assert_eq!(s.reference.axes[2].offset, -12.0);
    assert_eq!(s.reference.axes[2].slope, -0.1);
}

#[test]
fn uncertainty_names_wildcards_and_nested_tables() {
    let s = parse(
        r#"
[uncertainty]
"disturbance.*.sines.0.phase" = { dist = "uniform", low = -3.0, high = 3.0 }
"disturbance.q.sines.0.phase" = { dist = "normal", std = 0.5 }
"vehicle.m11" = { dist = "uniform_pct", pct = 20 }
"disturbance.u.gm_tau_s" = { dist = "log_normal", sigma = 0.2 }
[uncertainty.initial]
psi = { dist = "truncated_normal", std = 0.1, low = -0.6, high = -0.3 }
"#,
    );
    let names: Vec<&str> = s.quantities.iter().map(|q| q.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "vehicle.m11",
            "initial.psi",
            "disturbance.u.gm_tau_s",
            "disturbance.u.sines.0.phase",
            "disturbance.v.sines.0.phase",
            "disturbance.w.sines.0.phase",
            "disturbance.q.sines.0.phase",
            "disturbance.r.sines.0.phase",
        ],
        "catalogue order"
    );
    let get = |n: &str| s.quantities.iter().find(|q| q.name == n).unwrap();
    assert_eq!(
        get("disturbance.q.sines.0.phase").dist,
        Distribution::Normal {
            mean: 0.0,
            std: 0.5
        },
        "explicit beats wildcard"
    );
    assert_eq!(
        get("disturbance.r.sines.0.phase").dist,
        Distribution::Uniform {
            low: -3.0,
            high: 3.0
        }
    );
    assert_eq!(
        get("disturbance.u.gm_tau_s").dist,
        Distribution::LogNormal {
            mu: 10.0f64.ln(),
            sigma: 0.2
        }
    );
    let psi = get("initial.psi");
    assert_eq!(psi.nominal, -std::f64::consts::PI / 7.0);
    assert_eq!(
        psi.dist,
        Distribution::TruncatedNormal {
            mean: psi.nominal,
            std: 0.1,
            low: -0.6,
            high: -0.3
        }
    );
    // Nested and quoted spellings are the same quantity.
    let nested = parse("[uncertainty.vehicle]\nm11 = { dist = \"uniform_pct\", pct = 20 }\n");
    let quoted = parse("[uncertainty]\n\"vehicle.m11\" = { dist = \"uniform_pct\", pct = 20 }\n");
    assert_eq!(nested.quantities, quoted.quantities);
}

// ---------------------------------------------------------------------------------------------
// Bad files: every kind, with its line

#[test]
fn unknown_keys_get_line_and_did_you_mean() {
    let e = assert_bad(
        "[vehicle]\nm11 = 25.0\nm111 = 3.0\n",
        ErrorKind::UnknownKey,
        3,
        "did you mean `m11`?",
    );
    assert_eq!(
        e.to_string(),
        format!("bad.toml:3:1: unknown key `m111` in [vehicle]\n  hint: did you mean `m11`?")
    );
    assert_bad(
        "# comment\n[vehical]\nm11 = 1\n",
        ErrorKind::UnknownKey,
        2,
        "did you mean `vehicle`?",
    );
    assert_bad(
        "[study]\nsamples = 3\nhorizon = 20\n",
        ErrorKind::UnknownKey,
        3,
        "did you mean `horizon_s`?",
    );
    assert_bad(
        "[[controller]]\npreset = \"tblf\"\n\n[controller.rho]\nkapa = 0.02\n",
        ErrorKind::UnknownKey,
        5,
        "did you mean `kappa`?",
    );
    assert_bad(
        "[funnel]\nrho = { beta_0 = 15, beta_infinity = 1 }\n",
        ErrorKind::UnknownKey,
        2,
        "did you mean `beta_inf`?",
    );
    assert_bad(
        "[uncertainty]\n\n\"vehicle.m11\" = { dist = \"uniform_pct\", pcd = 20 }\n",
        ErrorKind::UnknownKey,
        3,
        "did you mean `pct`?",
    );
    assert_bad(
        "[output]\ntrace_sample = [0]\n",
        ErrorKind::UnknownKey,
        2,
        "did you mean `trace_samples`?",
    );
}

#[test]
fn wrong_types_and_syntax_errors_get_lines() {
    assert_bad(
        "[study]\nsamples = 10\ndt_s = \"fast\"\n",
        ErrorKind::WrongType,
        3,
        "expected a number",
    );
    assert_bad(
        "[study]\nsamples = -4\n",
        ErrorKind::WrongType,
        2,
        "non-negative integer",
    );
    assert_bad(
        "[study]\nsamples = 2.5\n",
        ErrorKind::WrongType,
        2,
        "samples",
    );
    assert_bad("[study]\nseed = -1\n", ErrorKind::WrongType, 2, "seed");
    assert_bad(
        "\n[vehicle]\nm11 = [1, 2]\n",
        ErrorKind::WrongType,
        3,
        "expected a number",
    );
    assert_bad(
        "[study]\ndesign = \"latin_hypercub\"\n",
        ErrorKind::UnknownName,
        2,
        "did you mean `latin_hypercube`?",
    );
    assert_bad(
        "[[controller]]\npreset = \"tblf\"\nbarrier = \"tangent\"\n",
        ErrorKind::UnknownName,
        3,
        "barrier",
    );
    assert_bad(
        "[uncertainty]\n\"vehicle.m11\" = { dist = \"gaussian\", std = 1 }\n",
        ErrorKind::UnknownName,
        2,
        "normal",
    );
    assert_bad(
        "[uncertainty]\n\"vehicle.m11\" = { dist = \"uniform\", low = 1 }\n",
        ErrorKind::MissingKey,
        2,
        "high",
    );
    assert_bad(
        "[uncertainty]\n\"vehicle.m11\" = { pct = 20 }\n",
        ErrorKind::MissingKey,
        2,
        "dist",
    );
    assert_bad(
        "[uncertainty]\n\"vehicle.m11\" = 20\n",
        ErrorKind::WrongType,
        2,
        "distribution table",
    );
    assert_bad(
        "[[controller]]\nname = \"x\"\n",
        ErrorKind::MissingKey,
        1,
        "preset",
    );
    assert_bad("[study\nseed = 1\n", ErrorKind::Syntax, 1, "TOML");
    assert_bad(
        "[study]\nseed = 1\nseed = 2\n",
        ErrorKind::Syntax,
        3,
        "TOML",
    );
}

#[test]
fn out_of_range_values_get_lines() {
    assert_bad(
        "[vehicle]\nm11 = 25.0\n\nm22 = -17.5\n",
        ErrorKind::Invalid,
        4,
        "vehicle.m22 = -17.5 must be positive",
    );
    assert_bad(
        "[vehicle]\nd55 = 0\n",
        ErrorKind::Invalid,
        2,
        "must be positive",
    );
    assert_bad("[vehicle]\nm11 = nan\n", ErrorKind::Invalid, 2, "finite");
    // A quadratic damping term may be 0 (the default) but not negative.
    let e = assert_bad(
        "[vehicle]\nd11q = 0.0\nd66q = -9.4\n",
        ErrorKind::Invalid,
        3,
        "vehicle.d66q = -9.4 must be >= 0",
    );
    assert!(e.to_string().contains("quadratic damping"), "{e}");
    parse("[vehicle]\nd11q = 0.0\nd22q = 131.0\n");
    // A lift coefficient may have either sign, but must be finite.
    parse("[vehicle]\ny_uv = -28.6\nm_uw = -10.57\nn_uv = 10.57\n");
    assert_bad(
        "[vehicle]\ny_uv = -28.6\n\nn_ur = inf\n",
        ErrorKind::Invalid,
        4,
        "vehicle.n_ur = inf is not a finite number",
    );
    // The los_pid preset: a look-ahead of 0, a negative gain, a zero anti-windup time, and its
    // table under another preset.
    let e = assert_bad(
        "[[controller]]\npreset = \"los_pid\"\n[controller.los_pid]\nkp_u = 3.0\nlookahead_m = 0.0\n",
        ErrorKind::Invalid,
        5,
        "los_pid.lookahead_m = 0 must be a distance > 0 m",
    );
    assert!(e.to_string().contains("hint: the look-ahead"), "{e}");
    let e = assert_bad(
        "[[controller]]\npreset = \"los_pid\"\n[controller.los_pid]\nkd_psi = -2.0\n",
        ErrorKind::Invalid,
        4,
        "los_pid.kd_psi = -2 must be a finite gain >= 0",
    );
    assert!(e.to_string().contains("pole placement"), "{e}");
    assert_bad(
        "[[controller]]\npreset = \"los_pid\"\nlos_pid = { tt_theta_s = 0.0 }\n",
        ErrorKind::Invalid,
        3,
        "los_pid.tt_theta_s = 0 must be a time > 0 s",
    );
    assert_bad(
        "[[controller]]\npreset = \"los_pid\"\nlos_pid = { max_pitch_rad = 1.6 }\n",
        ErrorKind::Invalid,
        3,
        "(0, pi/2)",
    );
    assert_bad(
        "[[controller]]\npreset = \"tblf\"\nlos_pid = { kp_u = 1.0 }\n",
        ErrorKind::Invalid,
        3,
        "applies only to the preset `los_pid`",
    );
    parse("[[controller]]\npreset = \"los_pid\"\nlos_pid = { kp_u = 0.0, lookahead_m = 2.0 }\n");
    assert_bad(
        "[study]\nname = \"x\"\ndt_s = 0\n",
        ErrorKind::Invalid,
        3,
        "dt_s",
    );
    assert_bad("[study]\ndt_s = -0.01\n", ErrorKind::Invalid, 2, "positive");
    assert_bad(
        "[study]\nname = \"x\"\nsamples = 0\n",
        ErrorKind::Invalid,
        3,
        "at least one sample",
    );
    assert_bad(
        "[study]\nhorizon_s = 0.001\n",
        ErrorKind::Invalid,
        2,
        "shorter than one step",
    );
    assert_bad(
        "[study]\nhorizon_s = 0.001\ndt_s = 0.005\n",
        ErrorKind::Invalid,
        2,
        "shorter than one step",
    );
    assert_bad(
        "[funnel.theta]\nbeta_inf = 0.05\nbeta_0 = 0.04\n",
        ErrorKind::Invalid,
        3,
        "must exceed beta_inf",
    );
    assert_bad(
        "[funnel.psi]\nbeta_0 = 1.0\nbeta_inf = 1.0\n",
        ErrorKind::Invalid,
        2,
        "must exceed beta_inf",
    );
    assert_bad(
        "[funnel]\nrho = { rate = 0 }\n",
        ErrorKind::Invalid,
        2,
        "rate",
    );
    assert_bad(
        "[limits]\nmax_abs_pitch_rad = 1.6\n",
        ErrorKind::Invalid,
        2,
        "pi/2",
    );
    assert_bad(
        "[output]\ntrace_interval_s = 0.001\n",
        ErrorKind::Invalid,
        2,
        "shorter than one step",
    );
    assert_bad("[output]\ndir = \"\"\n", ErrorKind::Invalid, 2, "dir");
    assert_bad(
        "[requirements]\nconfidence = 1.0\n",
        ErrorKind::Invalid,
        2,
        "(0, 1)",
    );
    assert_bad(
        "[requirements]\nmax_p_leave_funnel = 0\n",
        ErrorKind::Invalid,
        2,
        "(0, 1]",
    );
    assert_bad(
        "[requirements]\nmax_settling_p95_s = { psi = -1 }\n",
        ErrorKind::Invalid,
        2,
        "positive",
    );
    assert_bad(
        "[requirements]\nmax_settling_p95_bound_s = { theta = 0 }\n",
        ErrorKind::Invalid,
        2,
        "positive",
    );
    assert_bad(
        "[disturbance.v]\ngm_sigma = -0.1\n",
        ErrorKind::Invalid,
        2,
        "gm_sigma",
    );
    assert_bad(
        "[disturbance.all]\ngm_tau_s = 0\n",
        ErrorKind::Invalid,
        2,
        "gm_tau_s",
    );
    assert_bad(
        "[reference.x]\nsines = [{ amp = 1, freq = 1 }, { amp = 1, freq = 1 }, { amp = 1, freq = 1 }, { amp = 1, freq = 1 }, { amp = 1, freq = 1 }]\n",
        ErrorKind::Invalid,
        2,
        &format!("at most {}", auvmc::model::MAX_SINES),
    );
    assert_bad(
        "[[controller]]\npreset = \"tblf\"\n[controller.rho]\nkappa = 0\n",
        ErrorKind::Invalid,
        4,
        "must be positive",
    );
    assert_bad(
        "[[controller]]\npreset = \"tblf\"\n[controller.gains]\nk = -1\n",
        ErrorKind::Invalid,
        4,
        ">= 0",
    );
    assert_bad(
        "[[controller]]\npreset = \"tblf\"\nrbf = { levels = [1, 2, 3, 4, 5, 6, 7, 8] }\n",
        ErrorKind::Invalid,
        3,
        "RBF levels",
    );
    assert_bad(
        "[[controller]]\npreset = \"tblf\"\nopen_loop_tau = [1, 0, 0]\n",
        ErrorKind::Invalid,
        3,
        "open_loop",
    );
}

#[test]
fn a_funnel_the_nominal_start_violates_is_rejected() {
    // The paper's rho_e(0) = 12.25 m: the OCR's beta_u0 = 11 puts its own start outside.
    let e = assert_bad(
        "[funnel.rho]\nbeta_0 = 11.0\n",
        ErrorKind::Invalid,
        2,
        "nominal start is outside the rho funnel",
    );
    assert!(e.to_string().contains("12.24"), "{e}");
    assert_bad(
        "[funnel]\ntheta = { beta_0 = 0.2 }\n",
        ErrorKind::Invalid,
        2,
        "theta_e",
    );
    // A start moved away from a default funnel points at [initial].
    assert_bad(
        "# far away\n[initial]\nx = 40.0\n",
        ErrorKind::Invalid,
        2,
        "rho funnel",
    );
    // ...and the whole start is checked against the limits.
    assert_bad(
        "[initial]\ntheta = 1.5\n",
        ErrorKind::Invalid,
        2,
        "max_abs_pitch_rad",
    );
}

#[test]
fn a_step_too_large_for_the_fastest_dsc_filter_is_rejected() {
    let e = assert_bad("[study]\ndt_s = 0.05\n", ErrorKind::Invalid, 2, "2.78");
    assert!(e.hint().unwrap().contains("dt_s <= 0.02"), "{e}");
    assert_bad("[study]\ndt_s = 0.01\n[[controller]]\npreset = \"tblf\"\n[controller.psi]\nkappa = 0.004\n", ErrorKind::Invalid, 6, "(psi)");
    // dt = 2 kappa is allowed; open-loop controllers have no filter.
    parse("[study]\ndt_s = 0.02\nhorizon_s = 1\n");
    parse("[study]\ndt_s = 0.1\nhorizon_s = 1\n[[controller]]\npreset = \"open_loop\"\n");
}

#[test]
fn unknown_names_get_did_you_mean() {
    assert_bad(
        "[[controller]]\npreset = \"tblff\"\n",
        ErrorKind::UnknownName,
        2,
        "did you mean `tblf`?",
    );
    assert_bad(
        "[[controller]]\npreset = \"xyz\"\n",
        ErrorKind::UnknownName,
        2,
        "backstepping",
    );
    assert_bad(
        "[uncertainty]\n\"vehicle.m111\" = { dist = \"uniform_pct\", pct = 20 }\n",
        ErrorKind::UnknownName,
        2,
        "did you mean `vehicle.m11`?",
    );
    assert_bad(
        "[uncertainty]\n\n\"initial.yaw\" = { dist = \"normal\", std = 0.1 }\n",
        ErrorKind::UnknownName,
        3,
        "unknown uncertain quantity",
    );
    assert_bad(
        "[uncertainty]\n\"disturbance.*.sines.0.phaze\" = { dist = \"uniform\", low = 0, high = 1 }\n",
        ErrorKind::UnknownName,
        2,
        "did you mean `disturbance.*.sines.0.phase`?",
    );
    assert_bad(
        "[uncertainty]\n\"vehicle.*\" = { dist = \"uniform_pct\", pct = 20 }\n",
        ErrorKind::UnknownName,
        2,
        "wildcard",
    );
    assert_bad(
        "[[controller]]\npreset = \"tblf\"\n[requirements]\nmax_p_leave_funnel = 0.1\ncontrollers = [\"tbfl\"]\n",
        ErrorKind::UnknownName,
        5,
        "did you mean `tblf`?",
    );
    assert_bad(
        "[[controller]]\npreset = \"tblf\"\n\n[[controller]]\npreset = \"tblf\"\n",
        ErrorKind::Duplicate,
        5,
        "used twice",
    );
    assert_bad(
        "[uncertainty]\n\"vehicle.m11\" = { dist = \"uniform_pct\", pct = 20 }\n[uncertainty.vehicle]\nm11 = { dist = \"uniform_pct\", pct = 10 }\n",
        ErrorKind::Duplicate,
        4,
        "twice",
    );
}

#[test]
fn inconsistent_distributions_are_rejected() {
    let u = |d: &str| format!("[uncertainty]\n# a comment\n\"initial.x\" = {d}\n");
    assert_bad(
        &u("{ dist = \"uniform\", low = 16, high = 14 }"),
        ErrorKind::Invalid,
        3,
        "low < high",
    );
    assert_bad(
        &u("{ dist = \"uniform\", low = 15, high = 15 }"),
        ErrorKind::Invalid,
        3,
        "low < high",
    );
    assert_bad(
        &u("{ dist = \"normal\", std = 0 }"),
        ErrorKind::Invalid,
        3,
        "std = 0 must be positive",
    );
    assert_bad(
        &u("{ dist = \"normal\", mean = 15, std = -1 }"),
        ErrorKind::Invalid,
        3,
        "positive",
    );
    assert_bad(
        &u("{ dist = \"truncated_normal\", std = 1, low = 16, high = 15 }"),
        ErrorKind::Invalid,
        3,
        "low < high",
    );
    assert_bad(
        &u("{ dist = \"truncated_normal\", std = 0.001, low = 40, high = 41 }"),
        ErrorKind::Invalid,
        3,
        "no probability",
    );
    // The lower tail (both bounds below the mean): the mass Phi(-37.5) - Phi(-38.5) is less than
    // the density at 37.5 standard deviations times the width 1, exp(-703.125)/sqrt(2 pi), about
    // 2.5e-306: no probability. The message names the quantity and its distribution.
    assert_bad(
        &u("{ dist = \"truncated_normal\", mean = 15, std = 1, low = -23.5, high = -22.5 }"),
        ErrorKind::Invalid,
        3,
        "`initial.x` (truncated_normal): [-23.5, -22.5] lies so far in the tail",
    );
    // Around the mean but so narrow for its std that the mass is at most the peak density times
    // the width, 2 / (1e300 sqrt(2 pi)) < 1e-300: no probability either.
    assert_bad(
        &u("{ dist = \"truncated_normal\", mean = 15, std = 1e300, low = 14, high = 16 }"),
        ErrorKind::Invalid,
        3,
        "no probability",
    );
    assert_bad(
        &u("{ dist = \"uniform_pct\", pct = 120 }"),
        ErrorKind::Invalid,
        3,
        "(0, 100)",
    );
    assert_bad(
        &u("{ dist = \"uniform_pct\", pct = 0 }"),
        ErrorKind::Invalid,
        3,
        "(0, 100)",
    );
    assert_bad(
        &u("{ dist = \"uniform_pct\", pct = -5 }"),
        ErrorKind::Invalid,
        3,
        "(0, 100)",
    );
    assert_bad(
        "[uncertainty]\n\"initial.z\" = { dist = \"log_normal\", sigma = 0.1 }\n",
        ErrorKind::Invalid,
        2,
        "mu",
    );
    assert_bad(
        &u("{ dist = \"fixed\", value = 3 }"),
        ErrorKind::Invalid,
        3,
        "differs from the nominal",
    );
    let v = |d: &str| format!("[uncertainty]\n\"vehicle.m11\" = {d}\n");
    assert_bad(
        &v("{ dist = \"normal\", std = 10 }"),
        ErrorKind::Invalid,
        2,
        "truncated_normal",
    );
    assert_bad(
        &v("{ dist = \"uniform\", low = -1, high = 30 }"),
        ErrorKind::Invalid,
        2,
        "positive",
    );
    assert_bad(
        &v("{ dist = \"log_normal\", sigma = 0 }"),
        ErrorKind::Invalid,
        2,
        "sigma",
    );
    assert_bad(
        "[uncertainty]\n\"initial.u\" = { dist = \"uniform_pct\", pct = 10 }\n",
        ErrorKind::Invalid,
        2,
        "zero nominal",
    );
    assert_bad(
        "[uncertainty]\n\"disturbance.*.gm_sigma\" = { dist = \"uniform\", low = -1, high = 1 }\n",
        ErrorKind::Invalid,
        2,
        "negative",
    );
    // A narrow normal on a mass is fine: its draws stay positive.
    parse(&v("{ dist = \"normal\", std = 2 }"));
    parse(&v("{ dist = \"fixed\" }"));
}

#[test]
fn missing_file_and_validate_after_overrides_give_errors_without_panicking() {
    let e = load_study(Path::new("/nonexistent/study.toml")).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Io);
    assert!(
        e.to_string()
            .starts_with("/nonexistent/study.toml: cannot read"),
        "{e}"
    );
    assert_eq!(e.line(), None);

    let mut s = shipped("quick.toml");
    s.samples = 0;
    let e = s.validate().unwrap_err();
    assert_eq!((e.line(), e.column()), (None, None));
    assert!(e.to_string().contains("study.samples = 0"), "{e}");
    s.samples = 5000;
    s.seed = u64::MAX;
    s.validate().unwrap();
    s.dt_s = 0.03;
    assert!(s.validate().unwrap_err().to_string().contains("2.78"));
}

// ---------------------------------------------------------------------------------------------
// Sampler

const UNIFORM_STUDY: &str = r#"
[study]
seed = 99
samples = 40
design = "DESIGN"
[uncertainty]
"vehicle.m11" = { dist = "uniform", low = 0.5, high = 1.5 }
"initial.x" = { dist = "uniform", low = 0.0, high = 1.0 }
"disturbance.*.sines.0.phase" = { dist = "uniform", low = 0.0, high = 1.0 }
"vehicle.d66" = { dist = "normal", std = 1.0 }
"#;

fn uniform_study(design: &str, samples: u32) -> Study {
    let text = UNIFORM_STUDY
        .replace("DESIGN", design)
        .replace("samples = 40", &format!("samples = {samples}"));
    // initial.x = 0..1 puts the start far from the default funnel; widen it.
    parse(&format!("{text}[funnel.rho]\nbeta_0 = 40\n"))
}

#[test]
fn sample_zero_is_the_nominal_instance() {
    for s in [
        shipped("paper.toml"),
        shipped("quick.toml"),
        uniform_study("latin_hypercube", 7),
    ] {
        let d = s.sampler().draw(&s, 0);
        assert_eq!(d.instance, s.nominal_instance());
        assert_eq!(d.instance.sample, 0);
        let nominal: Vec<f64> = s.quantities.iter().map(|q| q.nominal).collect();
        assert_eq!(d.values, nominal);
    }
    let s = shipped("paper.toml");
    assert_eq!(s.sampler().draw(&s, 0).instance, paper_instance());
}

#[test]
fn draws_depend_only_on_seed_and_index() {
    for design in ["monte_carlo", "latin_hypercube"] {
        let s = uniform_study(design, 40);
        let a = s.sampler();
        let forward: Vec<_> = (0..40).map(|i| a.draw(&s, i)).collect();
        let backward: Vec<_> = (0..40).rev().map(|i| s.sampler().draw(&s, i)).collect();
        for (i, d) in forward.iter().enumerate() {
            assert_eq!(*d, backward[39 - i], "{design} sample {i}");
            assert_eq!(d.instance.sample, i as u32);
            assert_eq!(d.values.len(), s.quantities.len());
        }
        // Values land in the instance.
        let d = &forward[5];
        let m11 = s
            .quantities
            .iter()
            .position(|q| q.name == "vehicle.m11")
            .unwrap();
        assert_eq!(d.instance.vehicle.m11, d.values[m11]);
        let x = s
            .quantities
            .iter()
            .position(|q| q.name == "initial.x")
            .unwrap();
        assert_eq!(d.instance.eta0[0], d.values[x]);
        assert_ne!(forward[1].values, forward[2].values);
        // Another seed, other draws.
        let mut other = s.clone();
        other.seed = 100;
        assert_ne!(other.sampler().draw(&other, 3).values, forward[3].values);
    }
}

#[test]
fn monte_carlo_uses_the_documented_counter_and_quantity_ids() {
    let s = uniform_study("monte_carlo", 40);
    let sampler = s.sampler();
    let x = s
        .quantities
        .iter()
        .position(|q| q.name == "initial.x")
        .unwrap();
    let id = quantity_id("initial.x").unwrap();
    for i in 1..40 {
        let u: f64 = rng::unit_open(rng::words(99, Stream::Sampler, i, id)[0]);
        assert_eq!(sampler.draw(&s, i).values[x], u);
    }
    // A quantity's draws do not change when other quantities become uncertain (MC).
    let alone = parse("[study]\nseed = 99\nsamples = 40\n[funnel.rho]\nbeta_0 = 40\n[uncertainty]\n\"initial.x\" = { dist = \"uniform\", low = 0.0, high = 1.0 }\n");
    for i in 0..40 {
        assert_eq!(
            alone.sampler().draw(&alone, i).values[0],
            sampler.draw(&s, i).values[x]
        );
    }
}

#[test]
fn latin_hypercube_puts_one_draw_in_each_stratum() {
    for n in [2u32, 3, 5, 17, 40, 257, 1000] {
        let s = uniform_study("latin_hypercube", n);
        let sampler = s.sampler();
        let strata = (n - 1) as usize;
        for (q, quantity) in s.quantities.iter().enumerate() {
            if !matches!(
                quantity.dist,
                Distribution::Uniform {
                    low: 0.0,
                    high: 1.0
                }
            ) {
                continue;
            }
            let mut seen = vec![0u32; strata];
            for i in 1..n {
                let u = sampler.draw(&s, i).values[q];
                assert!(u > 0.0 && u < 1.0);
                assert_eq!(sampler.unit(i, q), u);
                seen[(u * strata as f64).floor() as usize] += 1;
            }
            assert!(
                seen.iter().all(|&c| c == 1),
                "n {n}, {}: {seen:?}",
                quantity.name
            );
        }
        // Different quantities are paired differently.
        if n > 5 {
            let a: Vec<u32> = (1..n).map(|i| sampler.stratum(0, i - 1)).collect();
            let b: Vec<u32> = (1..n).map(|i| sampler.stratum(1, i - 1)).collect();
            assert_ne!(a, b);
        }
    }
}

/// The Latin-hypercube permutation of the sampler's documentation (`study::sampler`), written out
/// here: an 8-round Feistel network on the smallest even number of bits `2h >= 2` with
/// `4^h >= samples - 1`, round `k` keyed on `Stream::Lhs` at counter `(id, k << 16 | right half)`,
/// cycle-walked into `0..samples-1`; and `u = (stratum + jitter) / (samples - 1)` with the jitter of
/// the Monte Carlo draw.
#[test]
fn latin_hypercube_is_the_documented_feistel_permutation() {
    fn feistel(seed: u64, id: u32, h: u32, x: u32) -> u32 {
        let mask = (1u32 << h) - 1;
        let (mut l, mut r) = (x >> h, x & mask);
        for round in 0..8u32 {
            let f = rng::words(seed, Stream::Lhs, id, (round << 16) | r)[0] & mask;
            (l, r) = (r, l ^ f);
        }
        (l << h) | r
    }
    for n in [2u32, 3, 4, 6, 17, 40, 65, 257, 1000, 5000] {
        let s = uniform_study("latin_hypercube", n);
        let sampler = s.sampler();
        let m = n - 1;
        let h = (1..=16u32).find(|h| 4u64.pow(*h) >= m as u64).unwrap();
        for (q, quantity) in s.quantities.iter().enumerate() {
            let id = quantity_id(&quantity.name).unwrap();
            for pos in 0..m {
                let mut x = feistel(s.seed, id, h, pos);
                while x >= m {
                    x = feistel(s.seed, id, h, x);
                }
                assert_eq!(
                    sampler.stratum(q, pos),
                    x,
                    "n {n}, {}, {pos}",
                    quantity.name
                );
                let i = pos + 1;
                let jitter: f64 = rng::unit_open(rng::words(s.seed, Stream::Sampler, i, id)[0]);
                assert_eq!(sampler.unit(i, q), (x as f64 + jitter) / m as f64);
            }
        }
    }
}

/// `unit_bounds` against its closed form: the smallest `u` is `unit_open(0) = 2^-24` (Monte Carlo)
/// or that divided by the `samples - 1` strata (Latin hypercube, at least one stratum), and the
/// bounds are symmetric; every draw lies within them.
#[test]
fn unit_bounds_are_the_extreme_draws() {
    use auvmc::study::sampler::unit_bounds;
    let u0 = 2f64.powi(-24);
    assert_eq!(unit_bounds(40, Design::MonteCarlo), (u0, 1.0 - u0));
    assert_eq!(unit_bounds(1, Design::MonteCarlo), (u0, 1.0 - u0));
    for (n, strata) in [
        (0u32, 1.0),
        (1, 1.0),
        (2, 1.0),
        (3, 2.0),
        (24, 23.0),
        (1001, 1000.0),
    ] {
        let lo = u0 / strata;
        assert_eq!(
            unit_bounds(n, Design::LatinHypercube),
            (lo, 1.0 - lo),
            "n {n}"
        );
    }
    for design in ["monte_carlo", "latin_hypercube"] {
        let s = uniform_study(design, 40);
        let (lo, hi) = unit_bounds(40, s.design);
        let sampler = s.sampler();
        for i in 1..40 {
            for q in 0..s.quantities.len() {
                let u = sampler.unit(i, q);
                assert!(lo <= u && u <= hi, "{design}: u {u} outside [{lo}, {hi}]");
            }
        }
    }
}

#[test]
fn every_controller_sees_the_same_draws() {
    let s = shipped("paper.toml");
    // The setups differ only in the controller.
    for i in 0..s.controllers.len() {
        let mut a = s.setup(i);
        let b = s.setup(0);
        if i > 0 {
            assert_ne!(
                a.controller, b.controller,
                "controller {i} is controller 0's twin"
            );
        }
        a.controller = b.controller;
        assert_eq!(a, b);
    }
    // Through a run: every controller's row of a sample holds that sample's draw.
    let mut q = shipped("quick.toml");
    q.samples = 6;
    q.horizon_s = 0.5;
    q.validate().unwrap();
    let dir = std::env::temp_dir().join(format!(
        "auvmc-test-draws-{}-{}",
        std::process::id(),
        auvmc::output::utc_stamp()
    ));
    auvmc::analysis::run::run_study(
        &q,
        &auvmc::backend::cpu::CpuBackend::new(auvmc::backend::cpu::Precision::F64),
        &auvmc::analysis::run::RunOptions {
            out: Some(dir.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    let df = auvmc::output::read_parquet(&dir.join("samples.parquet")).unwrap();
    let rows = auvmc::stats::outcomes_from_frame(&df).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    // The table's quantity columns, in the study's order of quantities.
    let names: Vec<String> = q.quantities.iter().map(|x| x.name.clone()).collect();
    assert_eq!(auvmc::stats::quantities_of(&df), names);
    assert_eq!(rows.len(), 6 * q.controllers.len());
    let sampler = q.sampler();
    for i in 0..6 {
        let want = sampler.draw(&q, i).values;
        let mine: Vec<_> = rows.iter().filter(|r| r.sample == i).collect();
        assert_eq!(mine.len(), q.controllers.len());
        for r in mine {
            assert_eq!(r.values, want, "sample {i}, controller {}", r.controller);
        }
    }
    assert_ne!(sampler.draw(&q, 1).values, sampler.draw(&q, 2).values);
}

// ---------------------------------------------------------------------------------------------
// Distributions

#[test]
fn normal_quantiles_match_known_values() {
    let cases = [
        (0.975, 1.959963984540054),
        (0.5, 0.0),
        (0.841344746068543, 1.0),
        (0.001, -3.090232306167813),
        (0.02425, -1.972961051311885),
        (1e-10, -6.361340902404056),
        (1e-300, -37.0470962993612),
        (0.9999, 3.719016485455709),
    ];
    for (p, want) in cases {
        let got = normal_quantile(p);
        assert!(
            (got - want).abs() < 1e-12 * want.abs().max(1.0),
            "quantile({p}) = {got}, want {want}"
        );
    }
    assert!((normal_cdf(-10.0) / 7.619853024160527e-24 - 1.0).abs() < 1e-12);
    assert!((normal_cdf(1.959963984540054) - 0.975).abs() < 1e-15);
    let n = Distribution::Normal {
        mean: 2.0,
        std: 3.0,
    };
    assert!((n.quantile(0.0, 0.975) - (2.0 + 3.0 * 1.959963984540054)).abs() < 1e-12);
}

/// `Distribution::check` on each parameter of each kind: the exact message for a non-finite value,
/// for a bound or width on the wrong side, and acceptance just inside every edge.
#[test]
fn distribution_checks_name_each_bad_parameter_and_accept_just_inside() {
    use Distribution::*;
    let (inf, nan) = (f64::INFINITY, f64::NAN);
    let msg = |d: Distribution| match d.check() {
        Err((m, _)) => m,
        Ok(()) => panic!("{d:?} should be rejected"),
    };
    let ok = |d: Distribution| assert_eq!(d.check(), Ok(()), "{d:?}");
    assert_eq!(msg(Fixed { value: inf }), "value = inf is not finite");
    ok(Fixed { value: -3.5 });
    assert_eq!(
        msg(Uniform {
            low: -inf,
            high: 1.0
        }),
        "low = -inf is not finite"
    );
    assert_eq!(
        msg(Uniform {
            low: 0.0,
            high: nan
        }),
        "high = NaN is not finite"
    );
    ok(Uniform {
        low: 1.0,
        high: 1.0 + f64::EPSILON,
    });
    for pct in [0.0, 100.0, -1.0, nan] {
        let d = UniformPct { pct };
        assert_eq!(msg(d), format!("pct = {pct} must lie in (0, 100)"));
        let hint = d.check().unwrap_err().1.expect("a hint");
        assert!(hint.contains("half-width in percent"), "{hint}");
    }
    ok(UniformPct { pct: 1e-9 });
    ok(UniformPct { pct: 99.999 });
    assert_eq!(
        msg(Normal {
            mean: nan,
            std: 1.0
        }),
        "mean = NaN is not finite"
    );
    assert_eq!(
        msg(Normal {
            mean: 0.0,
            std: inf
        }),
        "std = inf must be positive"
    );
    ok(Normal {
        mean: 0.0,
        std: 1e-300,
    });
    let tn = |mean, std, low, high| TruncatedNormal {
        mean,
        std,
        low,
        high,
    };
    assert_eq!(msg(tn(inf, 1.0, 0.0, 1.0)), "mean = inf is not finite");
    assert_eq!(msg(tn(0.0, 1.0, nan, 1.0)), "low = NaN is not finite");
    assert_eq!(msg(tn(0.0, 1.0, 0.0, -inf)), "high = -inf is not finite");
    assert_eq!(msg(tn(0.0, -1.0, 0.0, 1.0)), "std = -1 must be positive");
    assert_eq!(msg(tn(0.0, nan, 0.0, 1.0)), "std = NaN must be positive");
    assert_eq!(msg(tn(0.0, 0.0, 0.0, 1.0)), "std = 0 must be positive");
    assert_eq!(
        msg(tn(0.0, 1.0, 2.0, 2.0)),
        "truncation bounds need low < high, got low = 2, high = 2"
    );
    // Both bounds far in the upper tail: Phi(-8) - Phi(-9) = 6.2e-16 of probability (in f64,
    // Phi(9) - Phi(8) is already only one ulp of 1).
    ok(tn(0.0, 1.0, 8.0, 9.0));
    ok(tn(0.0, 1.0, -9.0, -8.0));
    // Phi(-10) - Phi(-11) = 7.6e-24; Phi(11) - Phi(10) is 1 - 1 = 0 in f64.
    ok(tn(0.0, 1.0, 10.0, 11.0));
    // Above the mean and so narrow for its std that the mass is 0.5 - 0.5 in f64: none.
    let narrow = msg(tn(15.0, 1e300, 16.0, 17.0));
    assert!(narrow.contains("has no probability"), "{narrow}");
    ok(tn(0.0, 1.0, 0.0, 1e-3));
    let tail = msg(tn(0.0, 1.0, 40.0, 41.0));
    assert!(
        tail.starts_with("[40, 41] lies so far in the tail of N(0, 1^2)"),
        "{tail}"
    );
    assert_eq!(
        msg(LogNormal {
            mu: -inf,
            sigma: 1.0
        }),
        "mu = -inf is not finite"
    );
    assert_eq!(
        msg(LogNormal {
            mu: 0.0,
            sigma: 0.0
        }),
        "sigma = 0 must be positive"
    );
    assert_eq!(
        msg(LogNormal {
            mu: 0.0,
            sigma: inf
        }),
        "sigma = inf must be positive"
    );
    ok(LogNormal {
        mu: 0.0,
        sigma: 1e-300,
    });
}

/// The standard normal density against mpmath (50 digits), on both sides of 0.
#[test]
fn normal_density_matches_known_values() {
    use auvmc::study::dist::normal_pdf;
    for (z, want) in [
        (0.0, 0.398_942_280_401_432_7),
        (1.0, 0.241_970_724_519_143_35),
        (-2.0, 0.053_990_966_513_188_05),
        (3.5, 8.726_826_950_457_6e-4),
    ] {
        let got = normal_pdf(z);
        assert!(
            ((got - want) / want).abs() < 1e-15,
            "pdf({z}) = {got:e}, want {want:e}"
        );
    }
}

/// The normal quantile at and outside the ends of (0, 1), and in the subnormal tail, where the
/// Halley step's scale `exp(x^2/2)` overflows and the step must be left out.
#[test]
fn normal_quantile_and_cdf_at_the_ends_and_the_subnormal_tail() {
    assert_eq!(normal_quantile(0.0), f64::NEG_INFINITY);
    assert_eq!(normal_quantile(1.0), f64::INFINITY);
    for p in [-1e-300, 1.0 + f64::EPSILON, f64::NAN, f64::INFINITY] {
        assert!(normal_quantile(p).is_nan(), "{p}");
    }
    // The smallest subnormal 2^-1074 and the smallest normal 2^-1022: their quantiles -38.467406
    // and -37.519379 (mpmath at 50 digits; the CDF itself has few bits left there, hence 1e-3).
    let x = normal_quantile(f64::from_bits(1));
    assert!(x.is_finite() && (x + 38.4674).abs() < 1e-3, "{x}");
    let x = normal_quantile(f64::MIN_POSITIVE);
    assert!((x + 37.5194).abs() < 1e-3, "{x}");
    assert_eq!(normal_quantile(0.5), 0.0);
    // The CDF's limits, which the continued fraction alone would turn into inf/inf = NaN.
    assert_eq!(normal_cdf(f64::NEG_INFINITY), 0.0);
    assert_eq!(normal_cdf(f64::INFINITY), 1.0);
    assert_eq!(auvmc::study::dist::erfc(f64::INFINITY), 0.0);
    assert!(normal_cdf(f64::NAN).is_nan());
}

#[test]
fn uniform_pct_and_other_distributions_have_the_right_bounds_and_medians() {
    let d = Distribution::UniformPct { pct: 20.0 };
    assert_eq!(d.quantile(25.0, 0.5), 25.0);
    assert!(
        (d.quantile(25.0, 1e-12) - 20.0).abs() < 1e-9
            && (d.quantile(25.0, 1.0 - 1e-12) - 30.0).abs() < 1e-9
    );
    assert!(
        (d.quantile(-5.0, 1e-12) + 6.0).abs() < 1e-9
            && (d.quantile(-5.0, 1.0 - 1e-12) + 4.0).abs() < 1e-9
    );
    let u = Distribution::Uniform {
        low: -1.0,
        high: 3.0,
    };
    assert_eq!(u.quantile(7.0, 0.25), 0.0);
    assert_eq!(Distribution::Fixed { value: 4.0 }.quantile(4.0, 0.3), 4.0);
    let ln = Distribution::LogNormal {
        mu: 2.0,
        sigma: 0.5,
    };
    assert!((ln.quantile(0.0, 0.5) - 2.0f64.exp()).abs() < 1e-12);
    assert!((ln.quantile(0.0, 0.975) - (2.0 + 0.5 * 1.959963984540054f64).exp()).abs() < 1e-10);
    // Truncated normal: inside the bounds, monotone, and the CDF identity holds.
    for (mean, std, low, high) in [
        (0.0, 1.0, -1.0, 1.0),
        (0.0, 1.0, 2.0, 3.0),
        (5.0, 2.0, -10.0, 4.0),
        (0.0, 1.0, 8.0, 9.0),
        // std != 1 with both bounds within a few std of the mean: the standardised bounds
        // (low - mean)/std and (high - mean)/std both matter (in either tail).
        (1.0, 2.0, 0.0, 5.0),
        (3.0, 0.5, 3.2, 4.0),
    ] {
        let t = Distribution::TruncatedNormal {
            mean,
            std,
            low,
            high,
        };
        let (a, b) = ((low - mean) / std, (high - mean) / std);
        let mut last = f64::NEG_INFINITY;
        for k in 1..100 {
            let p = k as f64 / 100.0;
            let x = t.quantile(mean, p);
            assert!(x >= low && x <= high && x >= last, "{t:?} at {p}: {x}");
            last = x;
            let z = (x - mean) / std;
            let back = if a > 0.0 {
                (normal_cdf(-a) - normal_cdf(-z)) / (normal_cdf(-a) - normal_cdf(-b))
            } else {
                (normal_cdf(z) - normal_cdf(a)) / (normal_cdf(b) - normal_cdf(a))
            };
            assert!((back - p).abs() < 1e-9, "{t:?} at {p}: back {back}");
        }
    }
    let sym = Distribution::TruncatedNormal {
        mean: 0.0,
        std: 1.0,
        low: -1.0,
        high: 1.0,
    };
    assert!(sym.quantile(0.0, 0.5).abs() < 1e-15);
}

// ---------------------------------------------------------------------------------------------
// Resolved TOML

#[test]
fn resolved_toml_round_trips_to_an_equal_study() {
    let mut studies: Vec<Study> = ["paper.toml", "quick.toml", "template.toml"]
        .iter()
        .map(|n| shipped(n))
        .collect();
    studies.push(parse(
        r#"
[study]
seed = 5
samples = 12
design = "lhs"
convention = "mirrored"
[funnel.theta]
beta_0 = 0.6
[funnel.psi]
beta_0 = 3.0
[disturbance.w]
gm_sigma = 0.02
gm_tau_s = 3.5
sines = [{ amp = 0.1, freq = 2.0, phase = 0.3 }]
[[controller]]
name = "a"
preset = "backstepping"
exact_e1 = true
[controller.rho]
k = 0.123456789012345
[[controller]]
preset = "open_loop"
open_loop_tau = [1.0, 0.0, 0.5]
[uncertainty]
"vehicle.rho_g_gml" = { dist = "normal", mean = 5.0, std = 1.0 }
"disturbance.*.bias" = { dist = "truncated_normal", std = 0.1, low = -0.2, high = 0.2 }
"initial.r" = { dist = "uniform", low = -0.01, high = 0.01 }
"vehicle.m33" = { dist = "fixed" }
"vehicle.m55" = { dist = "log_normal", sigma = 0.1 }
[requirements]
confidence = 0.9
max_p_breach_or_diverge = 0.5
max_settling_p95_s = { rho = 30, psi = 10 }
controllers = ["a"]
[output]
dir = "out/runs"
trace_samples = [3, 0, 3, 1]
trace_interval_s = 0.5
worst_cases = 2
"#,
    ));
    let mut big_seed = shipped("quick.toml");
    big_seed.seed = u64::MAX;
    studies.push(big_seed);
    for s in &studies {
        let text = s.resolved_toml();
        let back = parse_study(&text, &s.source_name)
            .unwrap_or_else(|e| panic!("resolved TOML of {} does not parse:\n{e}\n{text}", s.name));
        assert_eq!(&back, s, "{}:\n{text}", s.name);
        assert_eq!(back.resolved_toml(), text, "resolving is idempotent");
    }
}

/// Every single-line corruption of the shipped studies is either accepted or rejected with a
/// line number: never a panic, never an error without a position.
#[test]
fn corrupted_shipped_studies_never_panic_and_always_locate_the_error() {
    let junk = [
        "-1",
        "0",
        "\"x\"",
        "1e300",
        "nan",
        "-inf",
        "[]",
        "{}",
        "[1, 2, 3, 4, 5, 6, 7, 8]",
        "true",
        "{ dist = \"uniform\" }",
    ];
    for name in ["paper.toml", "quick.toml", "template.toml"] {
        let text = std::fs::read_to_string(studies_dir().join(name)).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let mut rejected = 0;
        for (n, line) in lines.iter().enumerate() {
            let mut variants = vec![String::new()];
            if let Some((key, _)) = line.split_once(" = ") {
                variants.extend(junk.iter().map(|j| format!("{key} = {j}")));
            }
            for v in variants {
                let mut corrupted = lines.clone();
                corrupted[n] = &v;
                let corrupted = corrupted.join("\n");
                let result = std::panic::catch_unwind(|| parse_study(&corrupted, name));
                let result =
                    result.unwrap_or_else(|_| panic!("{name}: line {} as `{v}` panics", n + 1));
                if let Err(e) = result {
                    rejected += 1;
                    assert!(
                        e.line().is_some() && e.column().is_some(),
                        "{name}: line {} as `{v}`: no position in\n{e}",
                        n + 1
                    );
                }
            }
        }
        assert!(
            rejected > 100,
            "{name}: only {rejected} corruptions rejected"
        );
    }
}

/// `studies/remus100_crossflow.toml` is `studies/remus100.toml` with the other cross-flow drag
/// coefficients of Prestero's table (Y_v|v| = -1310 kg/m, M_q|q| = -188, N_r|r| = -94 kg m^2):
/// with those three nominals (the vehicle's, the controllers' copies, the quantities') and the
/// name set back, the two resolved studies are equal.
#[test]
fn the_crossflow_variant_differs_from_remus100_in_three_coefficients() {
    let base = shipped("remus100.toml");
    let mut alt = shipped("remus100_crossflow.toml");
    let (b, a) = (&base.nominal_vehicle, &alt.nominal_vehicle);
    assert_eq!((b.d22q, b.d55q, b.d66q), (131.0, 9.4, 9.4));
    assert_eq!((a.d22q, a.d55q, a.d66q), (1310.0, 188.0, 94.0));
    assert_eq!(a.d33q, b.d33q, "Z_w|w| is the same in every copy");
    // The vehicle, and the copy of it each controller holds (whose laws use its linear part
    // alone: `Vehicle::drift_actuated_at`).
    let (d22q, d55q, d66q) = (b.d22q, b.d55q, b.d66q);
    for v in std::iter::once(&mut alt.nominal_vehicle).chain(
        alt.controllers
            .iter_mut()
            .map(|c| &mut c.controller.nominal),
    ) {
        (v.d22q, v.d55q, v.d66q) = (d22q, d55q, d66q);
    }
    for q in &mut alt.quantities {
        if let Some(bq) = base.quantities.iter().find(|bq| bq.name == q.name) {
            if ["vehicle.d22q", "vehicle.d55q", "vehicle.d66q"].contains(&q.name.as_str()) {
                assert_ne!(q.nominal, bq.nominal, "{}", q.name);
                q.nominal = bq.nominal;
            }
        }
    }
    assert_eq!(alt.name, "remus100_crossflow");
    alt.name = base.name.clone();
    alt.source_name = base.source_name.clone();
    assert_eq!(alt, base);
}

// ---------------------------------------------------------------------------------------------
// Warnings on values that parse but were most likely meant otherwise

#[test]
fn an_angle_beyond_two_pi_and_a_pct_below_one_warn() {
    let warned = |text: &str, needle: &str| {
        let w = parse(text).warnings();
        assert!(
            w.iter().any(|x| x.contains(needle)),
            "`{needle}` not in {w:?}\n{text}"
        );
    };
    let quiet = |text: &str| {
        let w = parse(text).warnings();
        assert!(w.is_empty(), "{w:?}\n{text}");
    };
    warned(
        "[study]\nsamples = 4\n[initial]\npsi = 154.3\n[funnel]\ntheta = { beta_0 = 3.2 }\npsi = { beta_0 = 3.2 }\n",
        "initial.psi = 154.3 rad is beyond 2 pi",
    );
    quiet("[study]\nsamples = 4\n[initial]\npsi = 6.28\n[funnel]\ntheta = { beta_0 = 3.2 }\npsi = { beta_0 = 3.2 }\n");
    warned(
        "[study]\nsamples = 4\n[uncertainty]\n\"initial.psi\" = { dist = \"uniform\", low = -30.0, high = 30.0 }\n",
        "beyond 2 pi",
    );
    quiet("[study]\nsamples = 4\n[uncertainty]\n\"initial.psi\" = { dist = \"uniform\", low = -3.0, high = 3.0 }\n");
    warned(
        "[study]\nsamples = 4\n[uncertainty]\n\"vehicle.m11\" = { dist = \"uniform_pct\", pct = 0.1 }\n",
        "pct = 0.1 is 0.1 % of the nominal, not 10 %",
    );
    quiet("[study]\nsamples = 4\n[uncertainty]\n\"vehicle.m11\" = { dist = \"uniform_pct\", pct = 1 }\n");
    // los_pid under the paper's convention (target astern at zero error) warns; mirrored does not.
    warned(
        "[study]\nsamples = 4\n[[controller]]\npreset = \"los_pid\"\n",
        "(los_pid) runs under convention = \"paper\"",
    );
    quiet("[study]\nsamples = 4\nconvention = \"mirrored\"\n[initial]\ntheta = 0.3141592653589793\npsi = 2.6927937030769655\n[[controller]]\npreset = \"los_pid\"\n");
}

/// studies/README.md's rule for a distribution on a positive quantity: rejected exactly when the
/// most extreme draw the sampler can make (u = 2^-24 under `monte_carlo`, z = -5.29) is not
/// positive. A normal of mean 25 kg passes with std 4.6 kg (25 - 5.29 * 4.6 = 0.64 > 0) and is
/// rejected with std 4.8 kg (25 - 5.29 * 4.8 = -0.41).
#[test]
fn a_normal_on_a_mass_is_rejected_exactly_when_its_extreme_draw_is_not_positive() {
    let z = normal_quantile(rng::unit_open::<f64>(0));
    assert!((z + 5.2947).abs() < 1e-3, "{z}");
    let text = |std: f64| {
        format!("[study]\nsamples = 50\n[uncertainty]\n\"vehicle.m11\" = {{ dist = \"normal\", std = {std} }}\n")
    };
    parse(&text(4.6));
    let e = parse_err(&text(4.8));
    assert!(e.to_string().contains("outside (0, inf)"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// Keys by law: a los_pid or open_loop controller refuses the barrier pattern's keys

#[test]
fn keys_of_another_law_are_refused_with_hints_from_the_right_list() {
    for (body, key) in [
        ("barrier = \"log\"\n", "barrier"),
        ("mlp = false\n", "mlp"),
        ("rho_standoff_m = 1.0\n", "rho_standoff_m"),
        ("[controller.gains]\nk = 1.0\n", "gains"),
        ("[controller.theta]\nkc = 1.0\n", "theta"),
        ("[controller.rbf]\nwidth = 1.0\n", "rbf"),
    ] {
        let text = format!("[[controller]]\npreset = \"los_pid\"\n{body}");
        let e = assert_bad(
            &text,
            ErrorKind::Invalid,
            3,
            &format!("`{key}` does not apply to the preset `los_pid`"),
        );
        assert!(e.hint().unwrap().contains("kp_theta"), "{e}");
    }
    let e = assert_bad(
        "[[controller]]\npreset = \"open_loop\"\nfinite_time = false\n",
        ErrorKind::Invalid,
        3,
        "`finite_time` does not apply to the preset `open_loop`",
    );
    assert!(e.hint().unwrap().contains("open_loop_tau"), "{e}");
    // A pattern key on a pattern preset is fine.
    parse("[[controller]]\npreset = \"backstepping\"\nbarrier = \"log\"\n[controller.theta]\nkc = 1.0\n");
    // A los_pid gain written where the pattern's gains go, or mistyped: suggested from
    // [controller.los_pid]'s keys, not the pattern's (`k`, `kc`, ...).
    for (body, want) in [
        (
            "[controller.theta]\nkp_thta = 3.0\n",
            "did you mean `kp_theta`?",
        ),
        ("kd_psii = 3.0\n", "did you mean `kd_psi`?"),
    ] {
        let text = format!("[[controller]]\npreset = \"los_pid\"\n{body}");
        let e = parse_err(&text);
        assert_eq!(e.kind(), ErrorKind::UnknownKey, "{e}");
        let h = e.hint().unwrap_or_default();
        assert!(
            h.contains(want) && h.contains("[controller.los_pid]"),
            "{e}"
        );
    }
    // Inside [controller.los_pid] serde's own list is the right one.
    let e =
        parse_err("[[controller]]\npreset = \"los_pid\"\n[controller.los_pid]\nkp_thta = 3.0\n");
    assert!(e.hint().unwrap_or_default().contains("kp_theta"), "{e}");
    // Under a pattern preset the pattern's list stays.
    let e = parse_err("[[controller]]\npreset = \"tblf\"\n[controller.theta]\nkcc = 3.0\n");
    assert!(e.hint().unwrap_or_default().contains("`kc`"), "{e}");
}

/// The resolved file writes a los_pid or open_loop controller by what it is: its preset and its
/// own table, none of the barrier pattern's keys; and it reads back to the same study.
#[test]
fn the_resolved_file_writes_each_law_by_its_own_keys() {
    let s = parse(
        "[[controller]]\npreset = \"los_pid\"\nlos_pid = { kp_u = 7.0 }\n[[controller]]\npreset = \"open_loop\"\nopen_loop_tau = [1.0, 0.0, 0.0]\n[[controller]]\npreset = \"tblf\"\n",
    );
    let text = s.resolved_toml();
    let tables: Vec<&str> = text.split("[[controller]]").skip(1).collect();
    assert_eq!(tables.len(), 3, "{text}");
    for t in &tables[..2] {
        for key in [
            "barrier",
            "mlp",
            "finite_time",
            "[controller.rho]",
            "[controller.rbf]",
        ] {
            assert!(!t.contains(key), "`{key}` written for\n{t}");
        }
    }
    assert!(tables[0].contains("kp_u = 7.0"), "{}", tables[0]);
    assert!(tables[2].contains("barrier = \"tan\""), "{}", tables[2]);
    let back = parse_study(&text, &s.source_name).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(back, s);
}

/// The percentile requirements parse, round-trip through the resolved file, refuse a bad limit
/// on its key, and warn when the samples cannot show them (59 at 95 %).
#[test]
fn percentile_requirements_parse_check_and_warn() {
    let text = |n: u32, body: &str| format!("[study]\nsamples = {n}\n[requirements]\n{body}\n");
    let good = "max_iae_p95 = { theta = 5.0 }\nmax_peak_input_p95 = { tau_u = 60.0, tau_r = 8.0 }";
    let s = parse(&text(59, good));
    assert_eq!(s.requirements.max_iae_p95, [None, Some(5.0), None]);
    assert_eq!(
        s.requirements.max_peak_input_p95,
        [Some(60.0), None, Some(8.0)]
    );
    assert!(s.warnings().is_empty(), "{:?}", s.warnings());
    let back = parse_study(&s.resolved_toml(), "t.toml").unwrap();
    assert_eq!(back, s);
    let w = parse(&text(58, good)).warnings();
    assert!(w.iter().any(|x| x.contains("needs at least 59")), "{w:?}");
    assert_bad(
        &text(59, "max_iae_p95 = { rho = -1.0 }"),
        ErrorKind::Invalid,
        4,
        "requirements.max_iae_p95.rho",
    );
    let e = assert_bad(
        &text(59, "max_peak_input_p95 = { tau_x = 1.0 }"),
        ErrorKind::UnknownKey,
        4,
        "tau_x",
    );
    assert!(e.hint().unwrap_or_default().contains("tau_"), "{e}");
}

/// A funnel is switched off by making it wider than its error can get: `psi_e` lies in
/// (-pi, pi], so beta_inf = 3.5 rad is never reached. los_pid under the paper's convention, whose
/// heading error stays near pi, leaves the default psi funnel and never that one (studies/README.md,
/// "Switching a funnel off").
#[test]
fn a_funnel_wider_than_its_error_can_get_is_never_left() {
    use auvmc::backend::Backend;
    let run = |funnel: &str| {
        let s = parse(&format!(
            "[study]\nsamples = 1\nhorizon_s = 10.0\n[[controller]]\npreset = \"los_pid\"\n{funnel}"
        ));
        let inst = s.sampler().draw(&s, 0).instance;
        let cpu = auvmc::backend::cpu_backend(Some(1));
        cpu.run(&s.setup(0), &[inst], &[]).unwrap().outcomes[0]
    };
    let default = run("");
    assert!(
        default.channels[2].first_violation_s.is_some(),
        "{default:?}"
    );
    let off = run("[funnel]\npsi = { beta_0 = 4.0, beta_inf = 3.5 }\n");
    assert!(off.channels[2].first_violation_s.is_none(), "{off:?}");
    assert!(
        off.channels[2].peak_ratio <= std::f64::consts::PI / 3.5 + 1e-12,
        "{off:?}"
    );
}
