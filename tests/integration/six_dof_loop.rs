//! The 6-DOF plant in the closed loop (issue 40): the shipped study, its keys and their errors
//! at file:line:col, packs against single runs bit for bit on both loops, and the allocation's
//! demand against what the fins and propeller deliver.

use auvmc::backend::cpu::{CpuBackend, Precision};
use auvmc::backend::Backend;
use auvmc::model::six_dof::{SixDof, SixDofParams};
use auvmc::sim::{simulate, state, Instance, Plant, Status};
use auvmc::study::{parse_study, ErrorKind, Study};

fn repo(p: &str) -> String {
    format!("{}/{p}", env!("CARGO_MANIFEST_DIR"))
}

fn shipped_text() -> String {
    std::fs::read_to_string(repo("studies/remus100_6dof.toml")).unwrap()
}

fn parse(text: &str) -> Study {
    parse_study(text, &repo("studies/t.toml")).unwrap_or_else(|e| panic!("{e}\n---\n{text}"))
}

/// The shipped study with `from` replaced by `to` (each must occur once), and its samples cut.
fn variant(edits: &[(&str, &str)], samples: u32) -> String {
    let mut t = shipped_text();
    for (from, to) in edits {
        assert_eq!(t.matches(from).count(), 1, "`{from}` once in the study");
        t = t.replacen(from, to, 1);
    }
    t.replacen("samples = 300", &format!("samples = {samples}"), 1)
}

/// The study's continuous loop: no `[control]`, no sensors (the controller on the true state).
fn continuous(text: &str) -> String {
    let a = text.find("[control]").unwrap();
    let b = text.find("[current]").unwrap();
    format!("{}{}", &text[..a], &text[b..])
}

fn instances(s: &Study) -> Vec<Instance<f64>> {
    let sampler = s.sampler();
    (0..s.samples)
        .map(|i| sampler.draw(s, i).instance)
        .collect()
}

#[test]
fn the_shipped_study_is_the_anchor_vehicle_and_reads_back_equal() {
    let s = parse(&shipped_text());
    assert_eq!(s.plant, Plant::SixDof(SixDofParams::remus100_fossen()));
    assert_eq!(s.limits.max_abs_roll_rad, std::f64::consts::FRAC_PI_3);
    let text = s.resolved_toml();
    assert!(text.contains("model = \"six_dof\""), "{text}");
    let back = parse_study(&text, &s.source_name).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(back.plant, s.plant);
    assert_eq!(back.resolved_toml(), text);
    // A 5-DOF study's resolved file names no model and no roll limit (its bytes are as before).
    let quick = parse(&std::fs::read_to_string(repo("studies/quick.toml")).unwrap());
    let q = quick.resolved_toml();
    assert!(
        !q.contains("model") && !q.contains("max_abs_roll_rad"),
        "{q}"
    );
}

/// Every instance's outcome from the CPU backend (SIMD packs, several threads) equals, bit for
/// bit, its run alone through the scalar driver, on the sampled loop at sea and on the
/// continuous loop, in f64 and f32.
#[test]
fn six_dof_packs_equal_single_runs_on_both_loops() {
    let sampled = parse(&variant(&[("horizon_s = 60.0", "horizon_s = 4.0")], 19));
    let continuous = parse(&continuous(&variant(
        &[("horizon_s = 60.0", "horizon_s = 4.0")],
        19,
    )));
    assert!(sampled.setup(0).sea.sampled() && !continuous.setup(0).sea.sampled());
    for s in [&sampled, &continuous] {
        let list = instances(s);
        for c in 0..s.controllers.len() {
            let setup = s.setup(c);
            let packs = CpuBackend::new(Precision::F64)
                .run(&setup, &list, &[])
                .unwrap()
                .outcomes;
            let f32_packs = CpuBackend::new(Precision::F32)
                .run(&setup, &list, &[])
                .unwrap()
                .outcomes;
            let s32 = setup.cast::<f32>();
            for (i, inst) in list.iter().enumerate() {
                let alone = simulate(&setup, inst, None).0;
                assert_eq!(packs[i], alone, "f64 sample {i}, controller {c}");
                let alone32 = simulate(&s32, &inst.cast::<f32>(), None).0;
                assert_eq!(f32_packs[i], alone32, "f32 sample {i}, controller {c}");
                let roll = alone.peak_roll_rad.expect("a 6-DOF run has a peak roll");
                assert!(roll.is_finite() && roll >= 0.0);
            }
        }
    }
}

/// An open-loop surge demand within the propeller's reach, with no fins and no current: the
/// allocation's rpm delivers the demand at every step point (to rounding of the inverse), the
/// vehicle settles at the speed where that thrust meets the hull's drag, and the propeller's
/// torque rolls it to the side its sign says.
#[test]
fn a_surge_demand_is_delivered_and_settles_the_speed() {
    let text = continuous(&variant(
        &[
            (
                "[[controller]]\npreset = \"tblf\"",
                "[[controller]]\nname = \"push\"\npreset = \"open_loop\"\nopen_loop_tau = [20.0, 0.0, 0.0]",
            ),
            ("controllers = [\"tblf\"]", "controllers = [\"push\"]"),
        ],
        1,
    ));
    let s = parse(&text);
    let c = s.controller_index("push").unwrap();
    let mut setup = s.setup(c);
    setup.funnels = auvmc::model::Funnels::paper(); // wide: the run is judged on its inputs
    setup.funnels.channels.iter_mut().for_each(|f| {
        f.beta_0 = 1e6;
        f.beta_inf = 1e6;
    });
    let mut inst = s.nominal_instance();
    inst.eta0 = [0.0, 0.0, 10.0, 0.0, 0.0];
    inst.nu0 = [0.0; 5];
    inst.disturbance = auvmc::model::Disturbance::none();
    inst.sea.current_speed_mps = 0.0;
    let (o, rows) = simulate(&setup, &inst, Some(100));
    assert_eq!(o.status, Status::Ok, "{o:?}");
    let rows = rows.unwrap();
    let last = rows.last().unwrap();
    // The demand is delivered once the propeller has spun up (its 1 s time constant).
    assert!(
        (last.tau[0] - 20.0).abs() < 1e-6,
        "delivered {} N of 20",
        last.tau[0]
    );
    assert_eq!(last.tau_cmd, [20.0, 0.0, 0.0]);
    // Settled: the model's own surge acceleration at the final state and commands is ~0.
    let p = SixDof::<f64>::new(s.plant.six_dof().unwrap());
    let x =
        auvmc::sim::six_dof::plant_state(&nalgebra::SVector::<f64, { state::N }>::from(last.state));
    let alloc = p.allocate(&[20.0, 0.0, 0.0], x[6]);
    let der = p.derivatives(&x, &alloc.cmd, &[0.0; 3]);
    assert!(der[6].abs() < 1e-4, "u_dot = {}", der[6]);
    assert!(x[6] > 1.0 && x[6] < 3.0, "u = {}", x[6]);
    // The propeller torque (times the anchor's 0.1) against the roll stiffness W z_g: a steady
    // heel of K / (W z_g), of the propeller torque's sign.
    let f = p.forces(&x, &[x[6], x[7], x[8], x[9], x[10], x[11]], &[0.0; 3]);
    let heel = f.propeller[3] / s.plant.six_dof().unwrap().roll_stiffness();
    assert!(
        (last.state[state::PHI] - heel.asin()).abs() < 2e-3,
        "phi {} against {}",
        last.state[state::PHI],
        heel.asin()
    );
    assert!(o.peak_roll_rad.unwrap() >= last.state[state::PHI].abs());
}

/// Each kind of bad 6-DOF input is refused at the key it is about, with a hint.
#[test]
fn bad_six_dof_input_is_reported_at_its_key() {
    let bad = |edits: &[(&str, &str)], kind: ErrorKind, line: usize, needle: &str| {
        let text = variant(edits, 3);
        let e = match parse_study(&text, "bad.toml") {
            Ok(_) => panic!("should be rejected: {edits:?}"),
            Err(e) => e,
        };
        let shown = e.to_string();
        assert_eq!(e.kind(), kind, "{shown}");
        assert_eq!(e.line(), Some(line), "{shown}");
        assert!(shown.starts_with(&format!("bad.toml:{line}:")), "{shown}");
        assert!(shown.contains(needle), "`{needle}` not in {shown}");
        assert!(e.hint().is_some(), "a hint in {shown}");
    };
    let line_of = |needle: &str| {
        shipped_text()
            .lines()
            .position(|l| l.starts_with(needle))
            .unwrap()
            + 1
    };
    let t = line_of("[vehicle.six_dof]");
    let base = "base = \"remus100_fossen\"\n";
    bad(
        &[(base, &format!("{base}mas = 30.0\n"))],
        ErrorKind::UnknownKey,
        t + 2,
        "did you mean `mass`",
    );
    bad(
        &[(base, &format!("{base}rudder.limit = 0.6\n"))],
        ErrorKind::Invalid,
        t + 2,
        "stall",
    );
    bad(
        &[(base, &format!("{base}r_g = [0.0, 0.0, -0.05]\n"))],
        ErrorKind::Invalid,
        t + 2,
        "roll stability",
    );
    bad(
        &[(base, &format!("{base}added_mass = {}\n", mass_not_spd()))],
        ErrorKind::Invalid,
        t + 2,
        "positive definite",
    );
    bad(
        &[(base, "mass = 30.0\n")],
        ErrorKind::MissingKey,
        t,
        "lacks",
    );
    bad(
        &[("model = \"six_dof\"", "model = \"six_dog\"")],
        ErrorKind::UnknownName,
        line_of("model = "),
        "six_dof",
    );
    bad(
        &[("[control]", "[actuators.tau_u]\nmax = 10.0\n\n[control]")],
        ErrorKind::Invalid,
        line_of("[control]"),
        "propeller and fins",
    );
    bad(
        &[(
            "\"initial.x\" =",
            "\"vehicle.m11\" = { dist = \"uniform_pct\", pct = 10 }\n\"initial.x\" =",
        )],
        ErrorKind::Invalid,
        line_of("\"initial.x\""),
        "design model",
    );
}

/// An added-mass matrix that makes `M` indefinite: a heave added mass of -100 kg.
fn mass_not_spd() -> String {
    let mut m = SixDofParams::remus100_fossen().added_mass;
    m[2][2] = -100.0;
    let rows: Vec<String> = m
        .iter()
        .map(|r| {
            let v: Vec<String> = r.iter().map(|x| format!("{x:?}")).collect();
            format!("[{}]", v.join(", "))
        })
        .collect();
    format!("[{}]", rows.join(", "))
}

/// The GPU kernels built for the 6-DOF plant against the CPU path by `auvmc verify`'s rules, on
/// the sampled loop at sea and the continuous loop, for LOS + PID:
/// every status agrees with CPU f32, no metric fails, the peak roll is there and agrees; and a
/// GPU trace carries the roll and actuator states as the CPU f32 trace does.
#[test]
fn the_gpu_six_dof_kernels_agree_with_the_cpu() {
    let Some(g) = crate::gpu::gpu() else { return };
    let sampled = parse(&variant(&[("horizon_s = 60.0", "horizon_s = 4.0")], 24));
    let cont = parse(&continuous(&variant(
        &[("horizon_s = 60.0", "horizon_s = 4.0")],
        24,
    )));
    for s in [&sampled, &cont] {
        let list = instances(s);
        // LOS + PID alone: each law family's 6-DOF module takes lavapipe some 20 s to build
        // (`auvmc verify studies/remus100_6dof.toml` runs the paper's controller too).
        let c = s.controller_index("los_pid").unwrap();
        let setups = vec![(s.controllers[c].name.clone(), s.setup(c))];
        let report = auvmc::verify::verify(&setups, &list, g).unwrap();
        eprintln!("{report}");
        assert!(report.passed(), "{report}");
        for c in &report.controllers {
            assert_eq!(c.vs_f32.status_agree, list.len(), "{}", c.controller);
        }
        let setup = s.setup(c);
        let gpu = g.run(&setup, &list, &[]).unwrap().outcomes;
        let cpu = CpuBackend::new(Precision::F32)
            .run(&setup, &list, &[])
            .unwrap()
            .outcomes;
        for (a, b) in gpu.iter().zip(&cpu) {
            let (ra, rb) = (a.peak_roll_rad.unwrap(), b.peak_roll_rad.unwrap());
            assert!((ra - rb).abs() <= 1e-4 + 1e-3 * rb.abs(), "{ra} {rb}");
        }
        let req = [auvmc::backend::TraceRequest {
            index: 1,
            every_steps: 50,
        }];
        let tg = &g.run(&setup, &list, &req).unwrap().traces[0].1;
        let tc = &CpuBackend::new(Precision::F32)
            .run(&setup, &list, &req)
            .unwrap()
            .traces[0]
            .1;
        assert_eq!(tg.len(), tc.len());
        let last = (tg.last().unwrap(), tc.last().unwrap());
        for c in state::N_PAPER..state::N {
            let (x, y) = (last.0.state[c], last.1.state[c]);
            assert!(
                (x - y).abs() <= 1e-3 * (1.0 + y.abs()),
                "{}: gpu {x} cpu {y}",
                state::NAMES[c]
            );
        }
        assert!(last.1.state[state::RPM] > 100.0, "the propeller turns");
    }
}

/// A law file reads the 6-DOF plant's roll and roll rate (`phi`, `p`): its yaw command is a
/// linear function of them, at every step point of the CPU's trace exactly that function of the
/// traced state; on the GPU (a law-file module built for the 6-DOF plant) the run agrees with
/// the CPU by `auvmc verify`'s rules.
#[test]
fn a_law_file_reads_the_roll() {
    let law = "out tau_u = 20\nout tau_q = 0\nout tau_r = 50 * phi + 7 * p\n";
    let text = continuous(&variant(
        &[
            (
                "[[controller]]\npreset = \"tblf\"",
                &format!(
                    "[[controller]]\nname = \"roll\"\nlaw = \"roll.law\"\nlaw_source = \"\"\"{law}\"\"\""
                ),
            ),
            ("controllers = [\"tblf\"]", "controllers = [\"roll\"]"),
            ("horizon_s = 60.0", "horizon_s = 8.0"),
        ],
        4,
    ));
    let s = parse(&text);
    let c = s.controller_index("roll").unwrap();
    let mut setup = s.setup(c);
    setup.funnels.channels.iter_mut().for_each(|f| {
        f.beta_0 = 1e6;
        f.beta_inf = 1e6;
    });
    let (o, rows) = simulate(&setup, &s.nominal_instance(), Some(10));
    assert_eq!(o.status, Status::Ok, "{o:?}");
    let rows = rows.unwrap();
    let mut rolled = 0;
    for r in &rows {
        let want = 50.0 * r.state[state::PHI] + 7.0 * r.state[state::P];
        assert!(
            (r.tau_cmd[2] - want).abs() <= 1e-12 * (1.0 + want.abs()),
            "t {}: tau_r_cmd {} for {want}",
            r.t,
            r.tau_cmd[2]
        );
        rolled += usize::from(r.state[state::PHI] != 0.0);
    }
    assert!(
        rolled > rows.len() / 2,
        "the propeller's torque rolls the vehicle"
    );
    if let Some(g) = crate::gpu::gpu() {
        let list = instances(&s);
        let report = auvmc::verify::verify(&[("roll".into(), setup)], &list, g).unwrap();
        assert!(report.passed(), "{report}");
        assert_eq!(report.controllers[0].vs_f32.status_agree, list.len());
    }
}

/// Every analysis runs a 6-DOF study unchanged, through the binary: sweep, Sobol', subset
/// simulation, falsification, tuning, and shards whose merge is the whole run byte for byte (the
/// traces' 6-DOF columns included).
#[test]
fn every_analysis_runs_a_six_dof_study() {
    let dir = std::env::temp_dir().join(format!("auvmc-six-dof-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let base = variant(&[("horizon_s = 60.0", "horizon_s = 2.0")], 8);
    let write = |name: &str, extra: &str| {
        let p = dir.join(name);
        std::fs::write(&p, format!("{base}\n{extra}")).unwrap();
        p.to_str().unwrap().to_string()
    };
    let plain = write("plain.toml", "");
    let sweep = write(
        "sweep.toml",
        "[sweep]\n\"control.rate_hz\" = [10.0, 20.0]\n",
    );
    let tune = write(
        "tune.toml",
        "[tune]\ncontroller = \"los_pid\"\nobjective = \"p_breach_or_diverge\"\nsamples = 4\n\
         validate = 8\nbudget = 8\npopulation = 4\n[tune.params]\n\
         \"controller.los_pid.los_pid.kp_u\" = { from = 12.5, to = 314.0, scale = \"log\" }\n",
    );
    let out = |d: &str| dir.join(d).to_str().unwrap().to_string();
    let run = |args: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_auvmc"))
            .args(args)
            .env("NODEVICE_SELECT", "1")
            .output()
            .unwrap();
        // 0: every requirement holds, 1: one failed (tblf's); never bad input or a failure.
        assert!(
            matches!(o.status.code(), Some(0 | 1)),
            "{args:?}: {:?}\n{}",
            o.status,
            String::from_utf8_lossy(&o.stderr)
        );
    };
    let cpu = ["--backend", "cpu"];
    run(&[&["run", &sweep, "--out", &out("sweep")][..], &cpu].concat());
    run(&[
        &["sobol", &plain, "--n-base", "4", "--out", &out("sobol")][..],
        &cpu,
    ]
    .concat());
    let rare = [
        "rare",
        &plain,
        "--controller",
        "los_pid",
        "--per-level",
        "20",
    ];
    run(&[
        &rare[..],
        &["--max-levels", "2", "--out", &out("rare")],
        &cpu,
    ]
    .concat());
    let fal = ["falsify", &plain, "--controller", "tblf", "--budget", "8"];
    run(&[&fal[..], &["--population", "4", "--out", &out("fal")], &cpu].concat());
    run(&[&["tune", &tune, "--out", &out("tune")][..], &cpu].concat());
    for k in ["0/2", "1/2"] {
        let d = out(&format!("shard{}", &k[..1]));
        run(&[&["run", &plain, "--shard", k, "--out", &d][..], &cpu].concat());
    }
    run(&["merge", &out("merged"), &out("shard0"), &out("shard1")]);
    run(&[&["run", &plain, "--out", &out("whole")][..], &cpu].concat());
    for f in [
        "sweep/sweep.json",
        "sobol/sobol.parquet",
        "rare/rare.json",
        "fal/falsify.json",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    for f in ["samples.parquet", "traces.parquet", "summary.csv"] {
        let a = std::fs::read(dir.join("merged").join(f)).unwrap();
        let b = std::fs::read(dir.join("whole").join(f)).unwrap();
        assert!(a == b, "{f}: the merged shards differ from the whole run");
    }
    // The report says which actuators the loop has, plots demanded against delivered, and
    // gives the roll.
    let html = std::fs::read_to_string(dir.join("whole/report.html")).unwrap();
    for want in [
        "the 6-DOF plant&#39;s propeller (at most 1525 rpm",
        "what the propeller and fins delivered",
        "peak |roll| up to",
    ] {
        assert!(html.contains(want), "report.html lacks {want}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
