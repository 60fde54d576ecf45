//! Law files in studies (docs/laws.md): a law-file controller against the preset it re-expresses
//! (same outcomes, sample by sample), its parameters as study keys, its text recorded in the
//! resolved study, and its faults.

use auvmc::sim::{simulate, DivergeCause, Status};
use auvmc::study::{parse_study, Sampler, Study};

fn repo(p: &str) -> String {
    format!("{}/{p}", env!("CARGO_MANIFEST_DIR"))
}

/// `quick.toml`'s scenario and draws with the controllers `controllers` (TOML) and `extra`
/// tables, parsed as if it lived in studies/.
fn study(controllers: &str, extra: &str) -> Study {
    let quick = std::fs::read_to_string(repo("studies/quick.toml")).unwrap();
    let start = quick.find("[[controller]]").unwrap();
    let end = quick.find("[uncertainty]").unwrap();
    let end_req = quick.find("[requirements]").unwrap();
    let text = format!(
        "{}{controllers}\n{}{extra}\n",
        &quick[..start],
        &quick[end..end_req]
    );
    parse_study(&text, &repo("studies/law_test.toml")).unwrap_or_else(|e| panic!("{e}"))
}

/// Every sample of `s` under controllers 0 and 1 (CPU f64, one instance at a time) gives the
/// same outcome, bit for bit: the steps integrated and the statuses met.
fn same_outcomes(s: &Study) -> (usize, Vec<Status>) {
    let sampler = Sampler::new(s);
    let (a, b) = (s.setup(0), s.setup(1));
    let mut ran = 0;
    let mut statuses = Vec::new();
    for i in 0..s.samples {
        let inst = sampler.draw(s, i).instance;
        let (oa, _) = simulate(&a, &inst, None);
        let (ob, _) = simulate(&b, &inst, None);
        assert_eq!(oa, ob, "sample {i}");
        ran += oa.steps as usize;
        statuses.push(oa.status);
    }
    (ran, statuses)
}

const LOS_PID: &str = "[[controller]]\npreset = \"los_pid\"\n\n[[controller]]\nname = \"los_pid_law\"\nlaw = \"laws/los_pid.law\"\n";

/// studies/laws/los_pid.law keeps the preset's order of operations: every sample of quick.toml
/// gives the preset's outcome bit for bit, on the continuous loop and on a sampled loop with
/// actuators (which turns the anti-windup on).
#[test]
fn los_pid_law_gives_the_presets_outcomes() {
    let s = study(LOS_PID, "");
    assert!(same_outcomes(&s).0 > 1000);
    let sea = "[actuators]\ntau_u.max = 40.0\ntau_u.min = -40.0\ntau_q.max = 8.0\ntau_q.min = -8.0\ntau_r.max = 8.0\ntau_r.min = -8.0\n\n[control]\nrate_hz = 20.0\n";
    let s = study(LOS_PID, sea);
    assert!(s.setup(1).sea.sampled());
    assert!(same_outcomes(&s).0 > 1000);
}

/// The nominal trace of the law equals the preset's to 1e-10 relative over 20 s (here: exactly,
/// in the plant's states and the inputs).
#[test]
fn los_pid_law_nominal_trace_matches() {
    let s = study(LOS_PID, "");
    let inst = s.nominal_instance();
    let (_, ta) = simulate(&s.setup(0), &inst, Some(10));
    let (_, tb) = simulate(&s.setup(1), &inst, Some(10));
    let (ta, tb) = (ta.unwrap(), tb.unwrap());
    assert_eq!(ta.len(), tb.len());
    assert!(ta.len() > 150);
    for (ra, rb) in ta.iter().zip(&tb) {
        // The integrals sit in other slots (lambda for the preset, the first ones for the law).
        assert_eq!(ra.t, rb.t);
        assert_eq!(
            ra.state[..10],
            rb.state[..10],
            "plant state at t = {}",
            ra.t
        );
        assert_eq!(
            ra.state[13..16],
            rb.state[10..13],
            "integrals at t = {}",
            ra.t
        );
        assert_eq!(
            (ra.tau, ra.tau_cmd, ra.errors),
            (rb.tau, rb.tau_cmd, rb.errors),
            "t = {}",
            ra.t
        );
    }
}

/// An open-loop law is the open-loop preset with the same inputs.
#[test]
fn constant_law_is_the_open_loop_preset() {
    let dir = tempdir("const");
    std::fs::write(
        dir.join("c.law"),
        "out tau_u = 3\nout tau_q = -0.5 # moment\nout tau_r = 0.25\n",
    )
    .unwrap();
    let text = "[study]\nsamples = 4\nhorizon_s = 5.0\n\n[[controller]]\npreset = \"open_loop\"\nopen_loop_tau = [3.0, -0.5, 0.25]\n\n[[controller]]\nlaw = \"c.law\"\n\n[uncertainty]\n\"initial.x\" = { dist = \"normal\", std = 0.5 }\n";
    let s = parse_study(text, dir.join("s.toml").to_str().unwrap()).unwrap();
    assert_eq!(s.controllers[1].name, "c");
    assert!(same_outcomes(&s).0 >= 4 * 500);
}

fn tempdir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("auvmc-law-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A law's parameters are study keys: overridden in [controller.params], range-checked, swept;
/// the resolved study records the law's text, so it re-resolves without the file.
#[test]
fn parameters_are_study_keys_and_the_text_is_recorded() {
    let dir = tempdir("params");
    let law = "param k = 2 in [0, 10]\nstate s = 0\nder s = -k * s + u\nout tau_u = -k * u + s\nout tau_q = 0\nout tau_r = 0\n";
    std::fs::write(dir.join("p.law"), law).unwrap();
    let path = dir.join("s.toml");
    let base = "[study]\nsamples = 2\nhorizon_s = 2.0\n\n[[controller]]\nname = \"mine\"\nlaw = \"p.law\"\n";
    let s = parse_study(
        &format!("{base}[controller.params]\nk = 4.5\n"),
        path.to_str().unwrap(),
    )
    .unwrap();
    let auvmc::control::Law::File(l) = s.controllers[0].controller.law else {
        panic!("a law-file controller")
    };
    assert_eq!(l.param_values().collect::<Vec<_>>(), vec![("k", 4.5)]);
    let resolved = s.resolved_toml();
    assert!(resolved.contains("law_source"), "{resolved}");
    // Without the file, from the resolved text alone.
    std::fs::remove_file(dir.join("p.law")).unwrap();
    let again = parse_study(&resolved, path.to_str().unwrap()).unwrap();
    assert_eq!(again.controllers[0].controller, s.controllers[0].controller);
    assert_eq!(again.resolved_toml(), resolved);
    // Out of range, unknown parameter, missing file, a law that does not check.
    let e = parse_study(
        &format!("{base}law_source = \"\"\"{law}\"\"\"\n[controller.params]\nk = 11\n"),
        path.to_str().unwrap(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("k = 11 is outside its range [0, 10]"), "{e}");
    let e = parse_study(
        &format!("{base}law_source = \"\"\"{law}\"\"\"\n[controller.params]\nkk = 1\n"),
        path.to_str().unwrap(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("has no parameter `kk`") && e.contains("did you mean `k`?"),
        "{e}"
    );
    let e = parse_study(base, path.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("cannot read the law file") && e.contains("p.law"),
        "{e}"
    );
    std::fs::write(
        dir.join("p.law"),
        "out tau_u = thetaa\nout tau_q = 0\nout tau_r = 0\n",
    )
    .unwrap();
    let e = parse_study(base, path.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("p.law:1:13: unknown name `thetaa`") && e.contains("did you mean `theta`?"),
        "{e}"
    );
    let e = parse_study(
        &format!("{base}preset = \"tblf\"\n"),
        path.to_str().unwrap(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("a `preset` or a `law`, not both"), "{e}");
    let e = parse_study(&format!("{base}mlp = false\n"), path.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("`mlp` is a key of the presets"), "{e}");
    // A state with only on_sample needs a sampled loop.
    std::fs::write(
        dir.join("p.law"),
        "state s = 0\non_sample s = s + dt\nout tau_u = s\nout tau_q = 0\nout tau_r = 0\n",
    )
    .unwrap();
    let e = parse_study(base, path.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("has only `on_sample`"), "{e}");
    parse_study(
        &format!("{base}\n[control]\nrate_hz = 10.0\n"),
        path.to_str().unwrap(),
    )
    .unwrap();
}

/// A sweep of a law's parameter sets it in each point's study.
#[test]
fn a_law_parameter_can_be_swept() {
    let dir = tempdir("sweep");
    std::fs::write(
        dir.join("p.law"),
        "param k = 2 in [0, 10]\nout tau_u = -k * u\nout tau_q = 0\nout tau_r = 0\n",
    )
    .unwrap();
    let text = "[study]\nsamples = 2\nhorizon_s = 1.0\n\n[[controller]]\nname = \"mine\"\nlaw = \"p.law\"\n\n[sweep]\n\"controller.mine.params.k\" = [1.0, 3.0]\n";
    let s =
        parse_study(text, dir.join("s.toml").to_str().unwrap()).unwrap_or_else(|e| panic!("{e}"));
    for (v, want) in [(1.0, 1.0), (3.0, 3.0)] {
        let p = auvmc::study::sweep::point_study(&s, &[v]).unwrap();
        let auvmc::control::Law::File(l) = p.controllers[0].controller.law else {
            panic!("a law-file controller")
        };
        assert_eq!(l.params[0], want);
    }
}

/// A non-finite output ends the run as diverged with its own cause, at the step point where it
/// first shows; the statistics see nothing non-finite.
#[test]
fn a_non_finite_output_ends_the_run_as_law_nonfinite() {
    let dir = tempdir("nan");
    std::fs::write(
        dir.join("n.law"),
        "out tau_u = select(t > 1.005, sqrt(-1), 0)\nout tau_q = 0\nout tau_r = 0\n",
    )
    .unwrap();
    let text = "[study]\nsamples = 1\nhorizon_s = 5.0\n\n[[controller]]\nlaw = \"n.law\"\n";
    let s = parse_study(text, dir.join("s.toml").to_str().unwrap()).unwrap();
    let (o, _) = simulate(&s.setup(0), &s.nominal_instance(), None);
    assert_eq!(o.status, Status::Diverged);
    assert_eq!(o.diverge_cause, Some(DivergeCause::LawNonFinite));
    // The stage at t = 1.005 + is the step from 1.00; the point 1.01 carries the NaN.
    let t = o.event_time_s.unwrap();
    assert!((t - 1.01).abs() < 1e-9, "{t}");
    assert!(o
        .inputs
        .iter()
        .all(|i| i.peak_abs.is_finite() && i.rms.is_finite()));
}

const TBLF: &str = "[[controller]]\npreset = \"tblf\"\n\n[[controller]]\nname = \"tblf_law\"\nlaw = \"laws/tblf.law\"\n";

/// studies/laws/tblf.law, written from docs/model.md in the built-in's order of operations:
/// every sample of quick.toml (about half of them breach the barrier) gives the preset's outcome
/// bit for bit, on the continuous loop and on a sampled loop (exact ZOH filter step).
#[test]
fn tblf_law_gives_the_presets_outcomes() {
    let s = study(TBLF, "");
    let (steps, st) = same_outcomes(&s);
    assert!(steps > 1000);
    // Both the law's barrier (breach) and runs that reach the horizon are exercised.
    assert!(st.contains(&Status::BarrierBreached), "{st:?}");
    assert!(st.iter().any(|x| *x != Status::BarrierBreached), "{st:?}");
    let s = study(TBLF, "[control]\nrate_hz = 20.0\n");
    assert!(s.setup(1).sea.sampled());
    assert!(same_outcomes(&s).0 > 1000);
}

/// The nominal trace of tblf.law is the preset's: every state (the law's states sit in the
/// preset's slots) and every input, over the first 20 s.
#[test]
fn tblf_law_nominal_trace_matches() {
    let s = study(TBLF, "");
    let inst = s.nominal_instance();
    let (_, ta) = simulate(&s.setup(0), &inst, Some(10));
    let (_, tb) = simulate(&s.setup(1), &inst, Some(10));
    let (ta, tb) = (ta.unwrap(), tb.unwrap());
    assert_eq!(ta.len(), tb.len());
    assert!(ta.len() > 190);
    for (ra, rb) in ta.iter().zip(&tb) {
        assert_eq!(ra.t, rb.t);
        assert_eq!(ra.state, rb.state, "t = {}", ra.t);
        assert_eq!((ra.tau, ra.errors), (rb.tau, rb.errors), "t = {}", ra.t);
    }
}

/// studies/laws/pd_ff.law (not a preset) imposes its designed poles on the nominal plant: the
/// surge speed follows `cruise (1 - exp(-w_u t))` from rest, and a heading error `e0` from rest
/// decays as `e0 (1 + w t) exp(-w t)` (critical damping), to RK4's accuracy.
#[test]
fn pd_ff_law_has_its_designed_poles() {
    let dir = tempdir("pdff");
    let law = std::fs::read_to_string(repo("studies/laws/pd_ff.law")).unwrap();
    // A target fixed far along +x (surge), or fixed at a bearing of 1 rad from a vehicle that
    // stays put (cruise = 0: heading).
    let run = |params: &str, x_d: f64, y_d: f64| {
        std::fs::write(dir.join("pd.law"), &law).unwrap();
        let text = format!(
            "[study]\nsamples = 1\nhorizon_s = 8.0\ndt_s = 0.01\n\n[[controller]]\nname = \"pd\"\nlaw = \"pd.law\"\n[controller.params]\n{params}\n\n\
             [initial]\nx = 0.0\ny = 0.0\nz = -10.0\ntheta = 0.0\npsi = 0.0\n\n\
             [reference]\nx = {{ offset = {x_d}, slope = 0.0, sines = [] }}\ny = {{ offset = {y_d}, slope = 0.0, sines = [] }}\nz = {{ offset = -10.0, slope = 0.0, sines = [] }}\n\n\
             [disturbance.all]\nsines = []\n\n\
             [funnel]\nrho = {{ beta_0 = 1e6, beta_inf = 1e5 }}\ntheta = {{ beta_0 = 1.5, beta_inf = 1.4 }}\npsi = {{ beta_0 = 3.15, beta_inf = 3.14 }}\n"
        );
        let s = parse_study(&text, dir.join("s.toml").to_str().unwrap())
            .unwrap_or_else(|e| panic!("{e}\n{text}"));
        let (o, t) = simulate(&s.setup(0), &s.nominal_instance(), Some(1));
        assert!(
            matches!(o.status, Status::Ok | Status::BoundViolated),
            "{o:?}"
        );
        t.unwrap()
    };
    let rows = run("cruise = 1.2\nw_u = 0.8", 1e4, 0.0);
    let mut worst: f64 = 0.0;
    for r in &rows {
        let want = 1.2 * (1.0 - (-0.8 * r.t).exp());
        worst = worst.max((r.state[5] - want).abs());
        assert_eq!(r.state[4], 0.0, "psi stays 0");
    }
    assert!(worst < 1e-9, "surge: {worst}");
    let rows = run(
        "cruise = 0\nw_psi = 1.5\nzeta = 1",
        1000.0 * 1f64.cos(),
        1000.0 * 1f64.sin(),
    );
    let mut worst: f64 = 0.0;
    for r in &rows {
        let w = 1.5;
        let want = 1.0 + (0.0 - 1.0) * (1.0 + w * r.t) * (-w * r.t).exp();
        worst = worst.max((r.state[4] - want).abs());
    }
    assert!(worst < 1e-7, "heading: {worst}");
}

/// `--resume` refuses a law file changed since the run began (the resolved study carries the
/// law's text, so the study no longer resolves to the saved one), and resumes with the saved
/// text when the file is unchanged.
#[test]
fn resume_refuses_a_changed_law_file() {
    let dir = tempdir("resume");
    let run_dir = dir.join("run");
    std::fs::create_dir_all(&run_dir).unwrap();
    let law = "param k = 2 in [0, 10]\nout tau_u = -k * u\nout tau_q = 0\nout tau_r = 0\n";
    std::fs::write(dir.join("p.law"), law).unwrap();
    let path = dir.join("s.toml");
    let text = "[study]\nsamples = 2\nhorizon_s = 1.0\n\n[[controller]]\nname = \"mine\"\nlaw = \"p.law\"\n";
    std::fs::write(&path, text).unwrap();
    let s = auvmc::study::load_study(&path).unwrap();
    std::fs::write(
        run_dir.join(auvmc::output::run_dir::STUDY_RESOLVED),
        s.resolved_toml(),
    )
    .unwrap();
    let same = auvmc::analysis::run::resume_study(&run_dir, &s, &path).unwrap();
    assert_eq!(same.controllers[0].controller, s.controllers[0].controller);
    std::fs::write(dir.join("p.law"), law.replace("-k * u", "-k * u - 1")).unwrap();
    let changed = auvmc::study::load_study(&path).unwrap();
    let e = auvmc::analysis::run::resume_study(&run_dir, &changed, &path).unwrap_err();
    assert!(
        e.downcast_ref::<auvmc::analysis::run::ResumeMismatch>()
            .is_some(),
        "{e:#}"
    );
}

/// The loop at sea (studies/sea.toml: actuator limits and lags, 20 Hz control with a sample of
/// delay, noisy sensors, a drawn current): tblf.law and los_pid.law give their presets' outcomes
/// bit for bit over its first 16 samples (20 s).
#[test]
fn law_files_at_sea_give_the_presets_outcomes() {
    let sea = std::fs::read_to_string(repo("studies/sea.toml")).unwrap();
    // Section headers at the start of a line (a comment names `[uncertainty]` too).
    let start = sea.find("\n[[controller]]").unwrap() + 1;
    let end = sea.find("\n[uncertainty]").unwrap() + 1;
    let req = sea.find("\n[requirements]").unwrap() + 1;
    for controllers in [TBLF, LOS_PID] {
        let text = format!("{}{controllers}\n{}", &sea[..start], &sea[end..req])
            .replace("samples = 400", "samples = 16")
            .replace("horizon_s = 60.0", "horizon_s = 20.0");
        let s = parse_study(&text, &repo("studies/law_sea.toml")).unwrap_or_else(|e| panic!("{e}"));
        assert!(s.setup(1).sea.sampled() && s.setup(1).sea.sensors());
        assert!(same_outcomes(&s).0 > 1000);
    }
}

const PD: &str = "[[controller]]\nname = \"pd\"\nlaw = \"laws/pd_ff.law\"\n";
const DRAWN: &str = "\"controller.pd.w_psi\" = { dist = \"uniform\", low = 0.5, high = 2.0 }\n\"controller.pd.params.zeta\" = { dist = \"uniform_pct\", pct = 30 }\n";

/// The parameter values of `study`'s controller 0 with its drawn parameters set from `inst`: the
/// setup of the same law with those values fixed (nothing drawn).
fn fixed_setup(s: &Study, inst: &auvmc::sim::Instance<f64>) -> auvmc::sim::Setup<f64> {
    let mut setup = s.setup(0);
    let auvmc::control::Law::File(l) = setup.controller.law else {
        panic!("a law-file controller")
    };
    let mut fixed = auvmc::law::LawRef {
        drawn: [auvmc::law::NO_DRAW; auvmc::law::MAX_PARAMS],
        ..l
    };
    for (k, &slot) in l.drawn.iter().enumerate() {
        if slot != auvmc::law::NO_DRAW {
            fixed = fixed.with_param(k, inst.law_draw[slot as usize]);
        }
    }
    setup.controller.law = auvmc::control::Law::File(fixed);
    setup
}

/// A law parameter drawn in `[uncertainty]` (by its study key `controller.<name>.<param>` or by
/// `controller.<name>.params.<param>`) is a quantity of the study: every sample draws its own
/// value within the distribution, sample 0 keeps the controller's, and a run with drawn values
/// is, bit for bit, the run of the same law with those values fixed: alone, in the CPU's SIMD
/// packs, and on a sampled loop. The other quantities keep their draws, and the resolved study
/// reads back the same.
#[test]
fn drawn_law_parameters_run_as_their_fixed_values() {
    use auvmc::backend::{cpu::CpuBackend, cpu::Precision, Backend};
    for sea in ["", "[control]\nrate_hz = 10.0\n"] {
        let s = study(PD, &format!("{DRAWN}{sea}"));
        let plain = study(PD, sea);
        let names: Vec<&str> = s.quantities.iter().map(|q| q.name.as_str()).collect();
        assert!(names.contains(&"controller.pd.w_psi") && names.contains(&"controller.pd.zeta"));
        // The resolved study reads back to the same quantities and controllers (the draw slots
        // and the controller's map to them included).
        let again = parse_study(&s.resolved_toml(), &repo("studies/law_test.toml"))
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(again.quantities, s.quantities);
        assert_eq!(again.controllers, s.controllers);
        let sampler = s.sampler();
        let plain_sampler = plain.sampler();
        let insts: Vec<_> = (0..s.samples)
            .map(|i| sampler.draw(&s, i).instance)
            .collect();
        let slot = |name: &str| {
            let q = s.quantities.iter().find(|q| q.name == name).unwrap();
            q.law.expect("a law quantity").slot as usize
        };
        let (sw, sz) = (slot("controller.pd.w_psi"), slot("controller.pd.zeta"));
        let (w, z) = (insts[0].law_draw[sw], insts[0].law_draw[sz]);
        assert_eq!((w, z), (1.0, 1.0), "sample 0 is nominal");
        let mut ws = Vec::new();
        for (i, inst) in insts.iter().enumerate() {
            let (w, z) = (inst.law_draw[sw], inst.law_draw[sz]);
            assert!(
                (0.5..=2.0).contains(&w) && (0.7..=1.3).contains(&z),
                "{i}: {w} {z}"
            );
            ws.push(w);
            let other = plain_sampler.draw(&plain, i as u32).instance;
            assert_eq!(
                auvmc::sim::Instance {
                    law_draw: other.law_draw,
                    ..*inst
                },
                other,
                "sample {i}: the other quantities keep their draws"
            );
            let (drawn, _) = simulate(&s.setup(0), inst, None);
            let (fixed, _) = simulate(&fixed_setup(&s, inst), inst, None);
            assert_eq!(drawn, fixed, "sample {i} {sea}");
        }
        ws.sort_by(f64::total_cmp);
        ws.dedup();
        assert_eq!(ws.len(), insts.len(), "every sample its own value");
        let packs = CpuBackend::new(Precision::F64)
            .run(&s.setup(0), &insts, &[])
            .unwrap()
            .outcomes;
        for (i, inst) in insts.iter().enumerate() {
            assert_eq!(
                packs[i],
                simulate(&s.setup(0), inst, None).0,
                "pack lane {i}"
            );
        }
    }
}

/// Drawn law parameters that cannot be: a preset's gain, a parameter the law lacks (with a
/// did-you-mean), a controller the study lacks, a distribution reaching outside the parameter's
/// range, one parameter under both its keys; each at its line and column with a hint.
#[test]
fn bad_drawn_law_parameters_are_located() {
    let quick = std::fs::read_to_string(repo("studies/quick.toml")).unwrap();
    let end = quick.find("[uncertainty]").unwrap();
    let base = format!("{}{PD}\n[uncertainty]\n", &quick[..end]);
    let line = base.lines().count() + 1;
    for (entry, want) in [
        (
            "\"controller.pd.w_ps\" = { dist = \"uniform_pct\", pct = 10 }",
            "did you mean `w_psi`?",
        ),
        (
            "\"controller.tblf.rho.k\" = { dist = \"uniform_pct\", pct = 10 }",
            "is a preset",
        ),
        (
            "\"controller.nope.k\" = { dist = \"uniform_pct\", pct = 10 }",
            "no controller `nope`",
        ),
        (
            "\"controller.pd.zeta\" = { dist = \"uniform\", low = 0.05, high = 1.0 }",
            "outside [0.1, 5]",
        ),
    ] {
        let text = format!("{base}{entry}\n");
        let e = parse_study(&text, &repo("studies/bad.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("bad.toml:{line}:")), "{entry}: {e}");
        assert!(e.contains(want), "{entry}: {e}");
    }
    let both = format!(
        "{base}\"controller.pd.zeta\" = {{ dist = \"uniform_pct\", pct = 10 }}\n\
         \"controller.pd.params.zeta\" = {{ dist = \"uniform_pct\", pct = 5 }}\n"
    );
    let e = parse_study(&both, &repo("studies/bad.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("`controller.pd.zeta` is given twice"), "{e}");
    assert!(
        e.contains(&format!("bad.toml:{line}:")) || e.contains(&format!("bad.toml:{}:", line + 1)),
        "{e}"
    );
}

/// A run with a drawn law parameter: the report's law-file table says which parameter each
/// sample draws and from what, and the samples table has the parameter's column with the
/// draws of the instances.
#[test]
fn a_run_reports_its_drawn_law_parameters() {
    use auvmc::analysis::run::{run_study, RunOptions};
    use auvmc::backend::cpu::{CpuBackend, Precision};
    let s = study(PD, DRAWN);
    let dir = tempdir("drawn-run").join("run");
    let r = run_study(
        &s,
        &CpuBackend::new(Precision::F64),
        &RunOptions {
            out: Some(dir.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(!r.interrupted);
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    for name in ["controller.pd.w_psi", "controller.pd.zeta"] {
        assert!(
            html.contains("drawn per sample: uniform") && html.contains(name),
            "{name} in the report"
        );
    }
    let df = auvmc::output::read_parquet(&dir.join("samples.parquet")).unwrap();
    let names: Vec<String> = df
        .get_column_names()
        .iter()
        .map(|c| c.to_string())
        .collect();
    let col = names
        .iter()
        .find(|c| c.contains("controller.pd.w_psi"))
        .unwrap_or_else(|| panic!("no column of the drawn parameter in {names:?}"));
    let got: Vec<f64> = df
        .column(col)
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    let sampler = s.sampler();
    let slot = s
        .quantities
        .iter()
        .find(|q| q.name == "controller.pd.w_psi")
        .and_then(|q| q.law)
        .unwrap()
        .slot as usize;
    for (i, g) in got.iter().enumerate() {
        let want = sampler.draw(&s, i as u32).instance.law_draw[slot];
        assert_eq!(g.to_bits(), want.to_bits(), "sample {i}");
    }
}
