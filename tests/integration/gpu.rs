//! The GPU path, run for real (on CI: the lavapipe software Vulkan driver): shader validation and
//! struct reflection with naga, the RNG twin, agreement with the CPU f32 and f64 paths,
//! classification of breaches and divergences, repeatability, traces, batching.
//!
//! Without an adapter these tests print a line and pass, except under `CI=true`, where they fail.

use crate::common::Points;
use auvmc::backend::cpu::{CpuBackend, Precision};
use auvmc::backend::gpu::layout::*;
use auvmc::backend::gpu::{shader, DispatchConfig, GpuBackend, MAX_STEPS_PER_DISPATCH};
use auvmc::backend::{Backend, BackendError, TraceRequest};
use auvmc::rng;
use auvmc::scenario::{paper_instance, paper_setup};
use auvmc::sim::{DivergeCause, Instance, Outcome, Setup, Status};
use auvmc::verify::{metrics, verify, TOL_VS_F64};
use std::mem::{offset_of, size_of};
use std::sync::OnceLock;

static GPU: OnceLock<Option<GpuBackend>> = OnceLock::new();

/// The shared backend, or `None` (skip) without an adapter; under `CI=true` no adapter fails.
pub fn gpu() -> Option<&'static GpuBackend> {
    GPU.get_or_init(|| match GpuBackend::new() {
        Ok(g) => {
            eprintln!("gpu tests on {}", g.device());
            Some(g)
        }
        Err(e @ BackendError::NoAdapter(_)) => {
            if std::env::var("CI").is_ok_and(|v| v == "true") {
                panic!("CI=true and no GPU adapter: {e}");
            }
            eprintln!("skipping GPU test: {e}");
            None
        }
        Err(e) => panic!("the GPU backend failed to start: {e}"),
    })
    .as_ref()
}

fn short(name: &str, horizon_s: f64) -> Setup<f64> {
    let mut s = paper_setup(name);
    s.steps = Setup::<f64>::steps_for(horizon_s, s.dt);
    s.seed = 0x1234_5678_9abc_def0;
    s
}

/// `n` instances around the paper's: vehicle parameters within +-20 %, start pose and velocity
/// perturbed, Gauss-Markov currents on every other sample.
fn varied(n: usize, seed: u64) -> Vec<Instance<f64>> {
    let mut p = Points(seed);
    (0..n)
        .map(|i| {
            let mut inst = paper_instance();
            inst.sample = i as u32;
            let mut v = inst.vehicle.to_array();
            // The parameters the paper's vehicle has (the quadratic damping, 0, is left out and
            // draws nothing: the instances are those from before it existed).
            for x in v.iter_mut().filter(|x| **x != 0.0) {
                *x *= p.uniform(0.8, 1.2);
            }
            inst.vehicle = auvmc::model::Vehicle::from_array(v);
            for k in 0..3 {
                inst.eta0[k] += p.uniform(-1.5, 1.5);
            }
            inst.eta0[3] += p.uniform(-0.1, 0.1);
            inst.eta0[4] += p.uniform(-0.2, 0.2);
            inst.nu0[0] = p.uniform(-0.3, 0.3);
            inst.nu0[4] = p.uniform(-0.05, 0.05);
            if i % 2 == 1 {
                for c in &mut inst.disturbance.channels {
                    c.gm_sigma = 0.1;
                    c.gm_tau = 4.0;
                }
            }
            inst
        })
        .collect()
}

fn cpu32() -> CpuBackend {
    CpuBackend::new(Precision::F32)
}

/// Outcomes as exact bit patterns (NaN-safe equality).
fn bits(o: &[Outcome]) -> Vec<Vec<Option<u64>>> {
    o.iter().map(bits_of).collect()
}

fn bits_of(o: &Outcome) -> Vec<Option<u64>> {
    let mut v: Vec<Option<u64>> = metrics(o)
        .into_iter()
        .map(|(_, x)| x.map(f64::to_bits))
        .collect();
    v.push(Some(o.status.code() as u64));
    v.push(Some(o.steps as u64));
    v.push(o.diverge_cause.map(|c| c.code() as u64));
    v
}

#[test]
fn gpu_shader_validates_with_naga() {
    for (what, src) in [
        ("simulator", shader::source()),
        ("probe", shader::probe_source()),
    ] {
        let module = naga::front::wgsl::parse_str(&src)
            .unwrap_or_else(|e| panic!("{what}: {}", e.emit_to_string(&src)));
        let info = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{what}: {}", e.emit_to_string(&src)));
        let entries: Vec<&str> = module
            .entry_points
            .iter()
            .map(|e| e.name.as_str())
            .collect();
        assert!(
            entries.contains(&"init") && entries.contains(&"step_chunk"),
            "{entries:?}"
        );
        for e in &module.entry_points {
            assert_eq!(
                e.workgroup_size,
                [shader::WORKGROUP_SIZE, 1, 1],
                "{}",
                e.name
            );
        }
        drop(info);
    }
}

/// A struct's name, size and (field, offset) list.
type Layout = (&'static str, usize, Vec<(&'static str, usize)>);

/// The generated WGSL structs against the Rust ones: the declarations come from one list
/// (`layout::STRUCTS`), and naga's own layout of what it parsed must give Rust's sizes and offsets
/// (the check that the generator and WGSL's layout rules agree). The offsets in `STRUCTS` are
/// `offset_of!` of the real fields; a spot check here keeps that honest.
#[test]
fn gpu_struct_layouts_match_wgsl() {
    assert_eq!(
        STRUCTS
            .iter()
            .find(|d| d.name == "OutcomeGpu")
            .unwrap()
            .fields[6]
            .offset,
        offset_of!(OutcomeGpu, peak_ratio)
    );
    assert_eq!(
        STRUCTS.iter().find(|d| d.name == "SetupGpu").unwrap().size,
        size_of::<SetupGpu>()
    );
    assert_eq!(STRUCTS.len(), 20, "every shared struct is in the list");
    let rust: Vec<Layout> = STRUCTS
        .iter()
        .map(|d| {
            (
                d.name,
                d.size,
                d.fields.iter().map(|f| (f.name, f.offset)).collect(),
            )
        })
        .collect();
    let src = shader::source();
    let module = naga::front::wgsl::parse_str(&src).unwrap();
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    for (name, size, fields) in rust {
        let (handle, ty) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("no WGSL struct {name}"));
        let naga::TypeInner::Struct { members, span } = &ty.inner else {
            panic!("{name} is no struct")
        };
        assert_eq!(
            *span as usize, size,
            "{name}: WGSL size {span}, Rust {size}"
        );
        assert_eq!(
            layouter[handle].size as usize, size,
            "{name}: layouter size"
        );
        assert_eq!(
            layouter[handle].alignment * 1u32,
            naga::proc::Alignment::FOUR * 1u32,
            "{name}: alignment"
        );
        let wgsl: Vec<(&str, usize)> = members
            .iter()
            .map(|m| (m.name.as_deref().unwrap(), m.offset as usize))
            .collect();
        assert_eq!(wgsl, fields, "{name}: members and offsets");
        // Arrays: element stride equals the element's size (no padding between elements).
        for m in members {
            if let naga::TypeInner::Array { base, stride, .. } = module.types[m.ty].inner {
                assert_eq!(
                    stride, layouter[base].size,
                    "{name}.{:?}: array stride",
                    m.name
                );
            }
        }
    }
}

/// Adapter choice apart from the work: by name, hardware before software, and errors that list
/// what was seen. `auto` falls back to the CPU path when only software adapters exist.
#[test]
fn gpu_adapter_selection() {
    let Some(g) = gpu() else { return };
    use auvmc::backend::gpu::device::{adapters, instance, select_adapter, AdapterRequest};
    let inst = instance();
    let all: Vec<wgpu::AdapterInfo> = adapters(&inst).iter().map(|a| a.get_info()).collect();
    assert!(!all.is_empty());
    let name = g.adapter_info().name.clone();
    // By a case-insensitive substring of the name, software or not.
    let want = AdapterRequest {
        name: Some(name[..name.len().min(6)].to_uppercase()),
        allow_software: false,
    };
    assert_eq!(select_adapter(&inst, &want).unwrap().get_info().name, name);
    // A name that matches nothing: NoAdapter, listing the adapters seen.
    let none = AdapterRequest {
        name: Some("no such adapter xyz".into()),
        allow_software: true,
    };
    match select_adapter(&inst, &none) {
        Err(BackendError::NoAdapter(m)) => assert!(m.contains(&name), "{m}"),
        other => panic!("{:?}", other.map(|a| a.get_info())),
    }
    let hardware = all.iter().any(|a| a.device_type != wgpu::DeviceType::Cpu);
    let hw = select_adapter(
        &inst,
        &AdapterRequest {
            name: None,
            allow_software: false,
        },
    );
    assert_eq!(hw.is_ok(), hardware);
    if std::env::var(auvmc::backend::gpu::device::ADAPTER_ENV).is_err() {
        let (b, line) = auvmc::backend::gpu::auto(Precision::F32);
        eprintln!("{line}");
        assert_eq!(b.name(), if hardware { "gpu" } else { "cpu" }, "{line}");
        assert!(line.starts_with("backend: "));
    }
}

#[test]
fn gpu_rng_is_the_cpu_rng_bit_for_bit() {
    let Some(g) = gpu() else { return };
    let mut input = vec![
        [0, 0, 0, 0],
        [u32::MAX, u32::MAX, u32::MAX, u32::MAX],
        [0x1319_8a2e, 0x0370_7344, 0x243f_6a88, 0x85a3_08d3],
    ];
    let mut p = Points(99);
    for _ in 0..4093 {
        let w = p.next_u64();
        let c = p.next_u64();
        input.push([w as u32, (w >> 32) as u32, c as u32, (c >> 32) as u32]);
    }
    // The keys and counters the Gauss-Markov noise uses.
    for i in 0..1000u32 {
        let k = rng::key(0x1234_5678_9abc_def0, rng::Stream::Current);
        input.push([k[0], k[1], i % 7, i.wrapping_mul(5).wrapping_add(3)]);
    }
    let out = g.probe_rng(&input).unwrap();
    let mut worst_normal = 0.0f64;
    for (i, o) in input.iter().zip(&out) {
        let w = rng::threefry2x32([i[0], i[1]], [i[2], i[3]]);
        assert_eq!([o[0], o[1]], w, "threefry of {i:?}");
        assert_eq!(
            f32::from_bits(o[2]),
            rng::unit_open::<f32>(w[0]),
            "unit_open"
        );
        let n_gpu = f32::from_bits(o[3]) as f64;
        let n_cpu = rng::normal::<f32>(w) as f64;
        worst_normal = worst_normal.max((n_gpu - n_cpu).abs());
    }
    assert_eq!(&out[0][..2], &[0x6b20_0159, 0x99ba_4efe]);
    eprintln!(
        "normal(): largest |GPU - CPU f32| = {worst_normal:.3e} over {} draws",
        input.len()
    );
    assert!(worst_normal < 1e-5, "{worst_normal}");
}

/// The device's scalar functions against Rust's f32 and f64 (informational, with loose bounds on
/// the functions written in WGSL here).
#[test]
fn gpu_scalar_functions_are_close_to_rust() {
    let Some(g) = gpu() else { return };
    let mut p = Points(5);
    type F = fn(f64, f64) -> f64;
    type Case = (u32, &'static str, F, (f64, f64), (f64, f64));
    let cases: [Case; 20] = [
        (0, "sin_", |x, _| x.sin(), (-70.0, 70.0), (0.0, 0.0)),
        (1, "cos_", |x, _| x.cos(), (-70.0, 70.0), (0.0, 0.0)),
        (2, "tan_", |x, _| x.tan(), (-1.5, 1.5), (0.0, 0.0)),
        (3, "exp_", |x, _| x.exp(), (-30.0, 10.0), (0.0, 0.0)),
        (4, "ln_", |x, _| x.ln(), (1e-6, 50.0), (0.0, 0.0)),
        (5, "ln_1p", |x, _| x.ln_1p(), (-0.999, 0.999), (0.0, 0.0)),
        (6, "atan2_", |x, y| x.atan2(y), (-20.0, 20.0), (-20.0, 20.0)),
        (7, "tanh_", |x, _| x.tanh(), (-3.0, 3.0), (0.0, 0.0)),
        (
            8,
            "powf_(x, 0.75)",
            |x, _| x.powf(0.75),
            (0.0, 20.0),
            (0.75, 0.75),
        ),
        (9, "sqrt", |x, _| x.sqrt(), (0.0, 100.0), (0.0, 0.0)),
        (
            10,
            "tanh (builtin)",
            |x, _| x.tanh(),
            (-3.0, 3.0),
            (0.0, 0.0),
        ),
        (
            11,
            "pow (builtin, 0.75)",
            |x, _| x.powf(0.75),
            (0.0, 20.0),
            (0.75, 0.75),
        ),
        (
            12,
            "sinc (sinc2_tanc at x/2)",
            |x, _| if x == 0.0 { 1.0 } else { x.sin() / x },
            (-3.0, 3.0),
            (0.0, 0.0),
        ),
        (
            13,
            "tanc (sinc2_tanc)",
            |x, _| if x == 0.0 { 1.0 } else { x.tan() / x },
            (-1.5, 1.5),
            (0.0, 0.0),
        ),
        (
            14,
            "neg_log1m_over",
            |s, _| if s == 0.0 { 1.0 } else { -(-s).ln_1p() / s },
            (0.0, 0.999),
            (0.0, 0.0),
        ),
        (
            15,
            "exp (builtin)",
            |x, _| x.exp(),
            (-30.0, 10.0),
            (0.0, 0.0),
        ),
        (16, "log (builtin)", |x, _| x.ln(), (1e-6, 50.0), (0.0, 0.0)),
        (
            17,
            "atan2 (builtin)",
            |x, y| x.atan2(y),
            (-20.0, 20.0),
            (-20.0, 20.0),
        ),
        (
            18,
            "sin (builtin)",
            |x, _| x.sin(),
            (-70.0, 70.0),
            (0.0, 0.0),
        ),
        (
            19,
            "cos (builtin)",
            |x, _| x.cos(),
            (-70.0, 70.0),
            (0.0, 0.0),
        ),
    ];
    for (f, name, exact, (lo, hi), (ylo, yhi)) in cases {
        let mut input = Vec::new();
        for i in 0..2000 {
            // Uniform points plus small ones, where relative accuracy is hardest.
            let x = if i % 4 == 0 {
                p.uniform(lo, hi) * 1e-3
            } else {
                p.uniform(lo, hi)
            };
            input.push((f, x as f32, p.uniform(ylo, yhi) as f32));
        }
        let out = g.probe_math(&input).unwrap();
        let (mut worst_rel, mut worst_abs) = (0.0f64, 0.0f64);
        for ((_, x, y), r) in input.iter().zip(&out) {
            let e = exact(*x as f64, *y as f64);
            let d = (*r as f64 - e).abs();
            worst_abs = worst_abs.max(d);
            if e.abs() > 1e-30 {
                worst_rel = worst_rel.max(d / e.abs());
            }
        }
        eprintln!(
            "{name:22} max abs err {worst_abs:.2e}  max rel err {worst_rel:.2e}  (f32 ulp 6.0e-8)"
        );
        // The functions written in WGSL here: a few ulp of the exact value.
        if matches!(f, 0..=8 | 12..=14) {
            assert!(worst_rel < 1e-6, "{name}: {worst_rel}");
        }
    }
    // The helpers give Rust's special values where WGSL leaves them undefined.
    let special = g
        .probe_math(&[
            (4, 0.0, 0.0),
            (4, -1.0, 0.0),
            (5, -1.0, 0.0),
            (5, -1.5, 0.0),
            (8, -2.0, 0.75),
            (14, 1.0, 0.0),
            (14, 1.2, 0.0),
        ])
        .unwrap();
    // atan2 at the signed zeros and axes, exp at its ends, as Rust's.
    let edges: Vec<(u32, f32, f32)> = vec![
        (6, 0.0, 1.0),
        (6, -0.0, 1.0),
        (6, 0.0, -1.0),
        (6, -0.0, -1.0),
        (6, 1.0, 0.0),
        (6, -1.0, 0.0),
        (6, 2.0, -3.0),
        (6, -2.0, -3.0),
        (3, 100.0, 0.0),
        (3, -200.0, 0.0),
        (3, 0.0, 0.0),
    ];
    let got = g.probe_math(&edges).unwrap();
    for ((f, x, y), r) in edges.iter().zip(&got) {
        let want = if *f == 6 { x.atan2(*y) } else { x.exp() };
        assert!(
            r.to_bits() == want.to_bits() || (r - want).abs() <= 2e-7 * want.abs(),
            "f{f}({x}, {y}): gpu {r} rust {want}"
        );
    }
    assert_eq!(special[0], f32::NEG_INFINITY);
    assert!(
        special[1].is_nan() && special[3].is_nan() && special[4].is_nan() && special[6].is_nan(),
        "{special:?}"
    );
    assert_eq!(special[2], f32::NEG_INFINITY);
    assert_eq!(special[5], f32::INFINITY);
    for (f, x, y) in [
        (14u32, 1.0f32, 0.0f32),
        (14, 1.2, 0.0),
        (8, -2.0, 0.75),
        (4, -1.0, 0.0),
    ] {
        let cpu = match f {
            14 => -(-x).ln_1p() / x,
            8 => x.powf(y),
            _ => x.ln(),
        };
        let gpu = g.probe_math(&[(f, x, y)]).unwrap()[0];
        assert!(
            cpu.to_bits() == gpu.to_bits() || (cpu.is_nan() && gpu.is_nan()),
            "f{f}({x}): cpu {cpu} gpu {gpu}"
        );
    }
}

/// The report of GPU against CPU f32 on `n` varied instances must show full status agreement and
/// metrics within the f32 tolerance.
fn agree(name: &str, n: usize, horizon_s: f64) {
    let Some(g) = gpu() else { return };
    let setup = short(name, horizon_s);
    let instances = varied(n, 11);
    let report = verify(&[(name.to_string(), setup)], &instances, g).unwrap();
    eprintln!("{report}");
    let c = &report.controllers[0];
    assert_eq!(
        c.vs_f32.status_agree, n,
        "status disagreement with CPU f32:\n{report}"
    );
    assert!(c.vs_f32.failures().is_empty(), "{:?}", c.vs_f32.failures());
    assert!(c.vs_f64.failures().is_empty(), "{:?}", c.vs_f64.failures());
    for m in &c.vs_f32.metrics {
        assert_eq!(m.presence_mismatch, 0, "{}", m.name);
        if !m.name.ends_with("_s") {
            assert!(m.max_rel < 1e-3, "{}: max rel {}", m.name, m.max_rel);
        }
    }
}

#[test]
fn gpu_agrees_with_cpu_f32_tblf() {
    agree("tblf", 32, 5.0);
}

#[test]
fn gpu_agrees_with_cpu_f32_log_blf() {
    agree("log_blf", 32, 5.0);
}

#[test]
fn gpu_agrees_with_cpu_f32_ft_quadratic() {
    agree("ft_quadratic", 32, 5.0);
}

/// The mirrored convention (error = target minus vehicle) from starts that face the target.
#[test]
fn gpu_agrees_with_cpu_f32_mirrored_convention() {
    let Some(g) = gpu() else { return };
    for name in ["tblf", "log_blf"] {
        let mut setup = short(name, 5.0);
        setup.convention = auvmc::model::Convention::Mirrored;
        let instances: Vec<Instance<f64>> = varied(16, 13)
            .into_iter()
            .map(crate::cases::mirrored_start)
            .collect();
        let report = verify(&[(name.to_string(), setup)], &instances, g).unwrap();
        eprintln!("{report}");
        let c = &report.controllers[0];
        assert_eq!(c.vs_f32.status_agree, 16, "{report}");
        assert!(c.vs_f32.failures().is_empty(), "{:?}", c.vs_f32.failures());
        let cpu = cpu32().run(&setup, &instances, &[]).unwrap().outcomes;
        assert!(
            cpu.iter()
                .filter(|o| o.status != Status::InfeasibleAtT0)
                .count()
                >= 12,
            "the mirrored starts are mostly feasible"
        );
    }
}

#[test]
fn gpu_agrees_with_cpu_f32_backstepping() {
    agree("backstepping", 32, 5.0);
}

/// The LOS + PID baseline runs in its own module (`shader::source_for(LAW_LOS_PID, _)`): the paper's
/// convention and the mirrored one from starts that face the target.
#[test]
fn gpu_agrees_with_cpu_f32_los_pid() {
    agree("los_pid", 32, 5.0);
    let Some(g) = gpu() else { return };
    let mut setup = short("los_pid", 5.0);
    setup.convention = auvmc::model::Convention::Mirrored;
    let instances: Vec<Instance<f64>> = varied(16, 13)
        .into_iter()
        .map(crate::cases::mirrored_start)
        .collect();
    let report = verify(&[("los_pid".to_string(), setup)], &instances, g).unwrap();
    eprintln!("{report}");
    let c = &report.controllers[0];
    assert_eq!(c.vs_f32.status_agree, 16, "{report}");
    assert!(c.vs_f32.failures().is_empty(), "{:?}", c.vs_f32.failures());
    assert!(c.vs_f64.failures().is_empty(), "{:?}", c.vs_f64.failures());
}

#[test]
fn gpu_agrees_with_cpu_f32_open_loop() {
    let Some(g) = gpu() else { return };
    let mut setup = short("open_loop", 5.0);
    setup.controller.law = auvmc::control::Law::OpenLoop {
        tau: [20.0, 1.0, -2.0],
    };
    let instances = varied(32, 12);
    let report = verify(&[("open_loop".to_string(), setup)], &instances, g).unwrap();
    eprintln!("{report}");
    assert!(report.passed(), "{report}");
    assert_eq!(report.controllers[0].vs_f32.status_agree, 32);
}

fn same_class(a: &Outcome, b: &Outcome) {
    assert_eq!(a.status, b.status, "\n{a:?}\n{b:?}");
    assert_eq!(a.diverge_cause, b.diverge_cause);
    assert_eq!(a.steps, b.steps, "stop step");
    assert_eq!(a.event_time_s, b.event_time_s, "event time");
    for j in 0..3 {
        assert_eq!(
            a.channels[j].first_violation_s, b.channels[j].first_violation_s,
            "first violation of channel {j}"
        );
    }
}

#[test]
fn gpu_classifies_breach_divergence_and_infeasibility_like_cpu() {
    let Some(g) = gpu() else { return };
    let c32 = cpu32();
    // Every status and every divergence cause (tests/integration/cases.rs), the log-barrier
    // breach included; each case alone and again in a batch beside others.
    // The kernels integrate the 5-DOF plant only: the 6-DOF cases (roll) are the CPU's.
    let all: Vec<_> = crate::cases::all()
        .into_iter()
        .filter(|c| c.setup.plant.six_dof().is_none())
        .collect();
    for s in Status::ALL {
        assert!(all.iter().any(|c| c.status == s), "no case ends {s:?}");
    }
    for d in DivergeCause::ALL {
        assert!(
            d == DivergeCause::Roll || all.iter().any(|c| c.cause == Some(d)),
            "no case of {d:?}"
        );
    }
    for c in &all {
        let a = g.run(&c.setup, &[c.inst], &[]).unwrap().outcomes[0];
        let b = c32.run(&c.setup, &[c.inst], &[]).unwrap().outcomes[0];
        eprintln!(
            "{:36} gpu {} {:?} at {:?}; cpu f32 {} {:?} at {:?}",
            c.name,
            a.status.name(),
            a.diverge_cause,
            a.event_time_s,
            b.status.name(),
            b.diverge_cause,
            b.event_time_s
        );
        assert_eq!(
            b.status, c.status,
            "{}: the case is not what it should test",
            c.name
        );
        assert_eq!(
            b.diverge_cause, c.cause,
            "{}: the case is not what it should test",
            c.name
        );
        same_class(&a, &b);
        let mut other = paper_instance();
        other.sample = 5;
        let batch = [other, c.inst, other];
        let a = g.run(&c.setup, &batch, &[]).unwrap().outcomes;
        let b = c32.run(&c.setup, &batch, &[]).unwrap().outcomes;
        for (x, y) in a.iter().zip(&b) {
            same_class(x, y);
        }
    }
    let a = g
        .run(&short("open_loop", 1.0), &[paper_instance()], &[])
        .unwrap()
        .outcomes[0];
    assert_eq!(a.diverge_cause, None);
}

#[test]
fn gpu_runs_are_bit_identical_and_do_not_depend_on_batching_or_chunking() {
    let Some(g) = gpu() else { return };
    let setup = short("tblf", 3.0);
    let instances = varied(100, 21);
    let a = g.run(&setup, &instances, &[]).unwrap().outcomes;
    let b = g.run(&setup, &instances, &[]).unwrap().outcomes;
    assert_eq!(bits(&a), bits(&b));
    let other = g.with_dispatch(DispatchConfig {
        fixed_steps: Some(7),
        max_batch: Some(30),
        ..Default::default()
    });
    assert_eq!(other.max_batch(), 30);
    let c = other
        .run(
            &setup,
            &instances,
            &[TraceRequest {
                index: 45,
                every_steps: 10,
            }],
        )
        .unwrap();
    assert_eq!(
        bits(&a),
        bits(&c.outcomes),
        "4 batches of <= 30, 7 steps per dispatch"
    );
    assert_eq!(c.traces.len(), 1);
    assert_eq!(c.traces[0].0, 45);
    // Many lanes, some ending inside a chunk, with chunks far past llvmpipe's loop budget (cut and
    // rerun) and far under it.
    let setup = short("log_blf", 6.0);
    let instances = varied(64, 22);
    let want = bits(
        &g.with_dispatch(DispatchConfig {
            fixed_steps: Some(5),
            ..Default::default()
        })
        .run(&setup, &instances, &[])
        .unwrap()
        .outcomes,
    );
    for n in [1000, 333, 97] {
        let got = bits(
            &g.with_dispatch(DispatchConfig {
                fixed_steps: Some(n),
                ..Default::default()
            })
            .run(&setup, &instances, &[])
            .unwrap()
            .outcomes,
        );
        assert_eq!(got, want, "{n} steps per dispatch");
    }
    assert_eq!(
        bits(&g.run(&setup, &instances, &[]).unwrap().outcomes),
        want,
        "adaptive"
    );
}

/// Chunks around the driver's loop budget (llvmpipe cuts an invocation's loops after 65535
/// iterations, about 330 steps of one instance here): every chunk size gives the same bits, the
/// cut chunks being detected and rerun.
#[test]
fn gpu_chunks_around_the_drivers_loop_budget_give_the_same_bits() {
    let Some(g) = gpu() else { return };
    let mut setup = paper_setup("log_blf");
    setup.steps = 700;
    let inst = paper_instance();
    let want = bits(&g.run(&setup, &[inst], &[]).unwrap().outcomes);
    let cpu = cpu32().run(&setup, &[inst], &[]).unwrap().outcomes;
    assert_eq!(
        want[0][..2],
        bits(&cpu)[0][..2],
        "event and end times as on the CPU"
    );
    let mut sizes: Vec<u32> = (300..=345).collect();
    sizes.extend([1, 2, 64, 163, 164, 165, 166, 500, 699, 700, 701, 1000]);
    let mut cut = Vec::new();
    for n in sizes {
        let b = g.with_dispatch(DispatchConfig {
            fixed_steps: Some(n),
            ..Default::default()
        });
        let got = bits(&b.run(&setup, &[inst], &[]).unwrap().outcomes);
        assert_eq!(got, want, "{n} steps per dispatch");
        if b.steps_per_dispatch_cap() < MAX_STEPS_PER_DISPATCH {
            cut.push(n);
        }
    }
    eprintln!("chunk sizes cut by the driver and rerun: {cut:?}");
    // llvmpipe's budget is a few hundred steps here: a 1000-step chunk is cut, one of 64 steps or
    // fewer never; a hardware adapter has no such budget and cuts none.
    if g.device().contains("llvmpipe") {
        assert!(
            cut.contains(&1000),
            "the 1000-step chunk was not cut: {cut:?}"
        );
        assert!(cut.iter().all(|&n| n > 64), "{cut:?}");
    } else {
        assert!(cut.is_empty(), "chunks were cut on {}: {cut:?}", g.device());
    }
}

#[test]
fn gpu_trace_matches_cpu_f32_trace() {
    let Some(g) = gpu() else { return };
    let c32 = cpu32();
    let mut breach = short("tblf", 10.0);
    breach.funnels.channels[2].beta_inf = 0.005;
    breach.funnels.channels[2].rate = 5.0;
    // Well-behaved runs (a diverging run's last rows differ as much as chaos makes them): the
    // paper's instance, one with Gauss-Markov currents, one with a heavier vehicle.
    let mut noisy = paper_instance();
    for c in &mut noisy.disturbance.channels {
        c.gm_sigma = 0.1;
        c.gm_tau = 4.0;
    }
    noisy.sample = 1;
    let mut heavy = paper_instance();
    heavy.vehicle = auvmc::model::Vehicle::from_array(heavy.vehicle.to_array().map(|x| x * 1.1));
    heavy.sample = 2;
    let insts = [paper_instance(), noisy, heavy];
    for (setup, every) in [
        (short("tblf", 4.0), 7u32),
        (breach, 25),
        (short("log_blf", 2.0), 1),
    ] {
        let traces = [
            TraceRequest {
                index: 1,
                every_steps: every,
            },
            TraceRequest {
                index: 2,
                every_steps: every + 1,
            },
        ];
        let a = g.run(&setup, &insts, &traces).unwrap();
        let b = c32.run(&setup, &insts, &traces).unwrap();
        assert_eq!(a.traces.len(), 2);
        assert_eq!(b.traces.len(), 2);
        for ((ia, ta), (ib, tb)) in a.traces.iter().zip(&b.traces) {
            assert_eq!(ia, ib);
            assert_eq!(ta.len(), tb.len(), "rows of instance {ia}");
            assert!(ta.len() >= 2, "instance {ia}: a trace of {} rows", ta.len());
            let mut worst = (0.0f64, 0usize, 0usize);
            let early = !matches!(b.outcomes[*ib].status, Status::Ok | Status::BoundViolated);
            assert_eq!(a.outcomes[*ia].status, b.outcomes[*ib].status);
            for (r, (ra, rb)) in ta.iter().zip(tb).enumerate() {
                assert_eq!(ra.t, rb.t, "row times are the same f32 step times");
                if early && r + 1 == ta.len() {
                    // The stop point of a run that breached or diverged comes after steps taken at
                    // the barrier, where the controller amplifies last-bit differences without
                    // bound (measured: r differs by 20 % at the stop row, 2e-4 a row before).
                    continue;
                }
                // The inputs only away from the barrier: there tau grows like sec^2 of the barrier
                // angle and amplifies the last-bit differences of the state (measured: 2e-2 at
                // |z|/beta = 0.987, while the state agrees to 1e-5).
                let near = (0..3).any(|j| rb.errors[j].abs() / rb.beta[j] > 0.9);
                let tau: Vec<(&f64, &f64)> = if near {
                    Vec::new()
                } else {
                    ra.tau.iter().zip(&rb.tau).collect()
                };
                let pairs = ra
                    .state
                    .iter()
                    .zip(&rb.state)
                    .chain(tau)
                    .chain(ra.errors.iter().zip(&rb.errors))
                    .chain(ra.beta.iter().zip(&rb.beta))
                    .chain(ra.reference.iter().zip(&rb.reference))
                    .chain(ra.disturbance.iter().zip(&rb.disturbance));
                // tau is a difference of large terms (tau_q of 0.25 from terms of 100s): scaled by
                // the row's largest input.
                let tau_scale = rb.tau.iter().fold(0.0f64, |m, t| m.max(t.abs()));
                for (c, (x, y)) in pairs.enumerate() {
                    let n = auvmc::sim::state::N;
                    let scale = if !near && (n..n + 3).contains(&c) {
                        tau_scale
                    } else {
                        x.abs().max(y.abs())
                    };
                    let d = (x - y).abs() / (1.0 + scale);
                    if d > worst.0 {
                        worst = (d, r, c);
                    }
                }
            }
            let (worst, wr, wc) = worst;
            eprintln!("trace of instance {ia}: {} rows, largest scaled difference {worst:.2e} (row {wr}, column {wc} after t, tau excluded near the barrier)", ta.len());
            if worst > 1e-3 {
                eprintln!("gpu {:?}\ncpu {:?}", ta[wr], tb[wr]);
            }
            assert!(worst < 1e-3, "{worst}");
        }
    }
}

#[test]
#[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must count as a disagreement
fn gpu_paper_nominal_60s_against_cpu_f64() {
    let Some(g) = gpu() else { return };
    let mut lines = Vec::new();
    let mut bad = Vec::new();
    for name in ["tblf", "log_blf", "ft_quadratic", "backstepping"] {
        let setup = paper_setup(name);
        let inst = paper_instance();
        let t0 = std::time::Instant::now();
        let a = g.run(&setup, &[inst], &[]).unwrap().outcomes[0];
        let wall = t0.elapsed().as_secs_f64();
        let b = CpuBackend::new(Precision::F64)
            .run(&setup, &[inst], &[])
            .unwrap()
            .outcomes[0];
        let c = cpu32().run(&setup, &[inst], &[]).unwrap().outcomes[0];
        lines.push(format!(
            "{name}: gpu {} ({wall:.2} s wall), cpu f32 {}, cpu f64 {}",
            a.status.name(),
            c.status.name(),
            b.status.name()
        ));
        for ((n, x), ((_, y), (_, z))) in metrics(&a)
            .into_iter()
            .zip(metrics(&b).into_iter().zip(metrics(&c)))
        {
            lines.push(format!(
                "  {n:26} gpu {:>12}  cpu f32 {:>12}  cpu f64 {:>12}",
                fmt(x),
                fmt(z),
                fmt(y)
            ));
            if a.status == b.status {
                if let (Some(x), Some(y)) = (x, y) {
                    if !n.ends_with("settling_time_s") {
                        let tol = if n.ends_with("_s") {
                            TOL_VS_F64.abs_time_s
                        } else {
                            TOL_VS_F64.abs
                        };
                        if !((x - y).abs() <= tol + TOL_VS_F64.rel * x.abs().max(y.abs())) {
                            bad.push(format!("{name} {n}: gpu {x} vs f64 {y}"));
                        }
                    }
                }
            }
        }
        if a.status != c.status {
            bad.push(format!(
                "{name}: status gpu {} vs cpu f32 {}",
                a.status.name(),
                c.status.name()
            ));
        }
    }
    eprintln!("{}", lines.join("\n"));
    assert!(bad.is_empty(), "{bad:#?}");
}

fn fmt(x: Option<f64>) -> String {
    x.map_or("-".into(), |v| format!("{v:.6}"))
}

/// Throughput of the GPU path against the CPU path (all threads), in sample-steps per second
/// (instances x steps / wall), on instances that all run to the horizon.
/// `cargo test --release --test integration gpu_throughput -- --ignored --nocapture`
#[test]
#[ignore]
fn gpu_throughput() {
    let Some(g) = gpu() else { return };
    let mut p = Points(41);
    let mild = |n: usize, p: &mut Points| -> Vec<Instance<f64>> {
        (0..n)
            .map(|i| {
                let mut inst = paper_instance();
                inst.sample = i as u32;
                inst.vehicle = auvmc::model::Vehicle::from_array(
                    inst.vehicle.to_array().map(|x| x * p.uniform(0.95, 1.05)),
                );
                inst.eta0[0] += p.uniform(-0.5, 0.5);
                for c in &mut inst.disturbance.channels {
                    c.gm_sigma = 0.05;
                }
                inst
            })
            .collect()
    };
    let cpu32 = CpuBackend::new(Precision::F32);
    let cpu64 = CpuBackend::new(Precision::F64);
    eprintln!("gpu: {}; cpu: {}", g.device(), cpu32.device());
    for name in ["tblf", "log_blf"] {
        let setup = short(name, 4.0);
        let steps = setup.steps as f64;
        for n in [256usize, 1024, 4096] {
            let instances = mild(n, &mut p);
            let mut line = format!("{name:8} {n:5} instances x {} steps:", setup.steps);
            let backends: [(&str, &dyn Backend); 3] =
                [("gpu", g), ("cpu f32", &cpu32), ("cpu f64", &cpu64)];
            for (label, b) in backends {
                let t0 = std::time::Instant::now();
                let out = b.run(&setup, &instances, &[]).unwrap().outcomes;
                let wall = t0.elapsed().as_secs_f64();
                let full = out.iter().filter(|o| o.steps == setup.steps).count();
                line.push_str(&format!(
                    "  {label} {:.2e}/s ({wall:.2} s, {full} full)",
                    n as f64 * steps / wall
                ));
            }
            eprintln!("{line}");
        }
    }
    eprintln!(
        "steps per dispatch cap learnt: {}",
        g.steps_per_dispatch_cap()
    );
}

// ---- The loop at sea (issue 11): saturation, current, stand-off, the sampled loop. ----

/// The continuous loop at sea: every instance of [`varied`] with actuator limits (asymmetric in
/// surge, fin-like authority in pitch), a current with Gauss-Markov speed and direction, and the
/// Pattern law's stand-off; the tighter limits make some runs breach or diverge.
fn sea_continuous(name: &str, n: usize, horizon_s: f64) -> (Setup<f64>, Vec<Instance<f64>>) {
    let mut setup = short(name, horizon_s);
    setup.sea.actuators = true;
    setup.sea.current = true;
    setup.controller.rho_standoff_m = 0.5;
    let mut p = Points(31);
    let instances = varied(n, 32)
        .into_iter()
        .map(|mut inst| {
            let s = &mut inst.sea;
            s.u_max = p.uniform(150.0, 1500.0);
            s.u_min = -0.5 * s.u_max;
            s.q_max = p.uniform(60.0, 300.0);
            s.q_min = -s.q_max;
            s.q_fin_speed_mps = 0.5;
            s.q_fin_floor = 0.5;
            s.r_max = p.uniform(100.0, 1200.0);
            s.r_min = -s.r_max;
            s.r_fin_speed_mps = p.uniform(0.0, 0.8);
            s.r_fin_floor = 0.5;
            s.current_speed_mps = p.uniform(0.0, 0.5);
            s.current_direction_rad = p.uniform(-3.0, 3.0);
            s.current_vertical_mps = p.uniform(-0.05, 0.05);
            s.current_speed_sigma_mps = 0.05;
            s.current_speed_tau_s = 10.0;
            s.current_direction_sigma_rad = 0.2;
            s.current_direction_tau_s = 20.0;
            inst
        })
        .collect();
    (setup, instances)
}

/// The sampled loop at sea: a controller at `1 / (sample_steps dt)` with a delay, every sensor
/// group at its own rate with white noise and a Gauss-Markov bias (and a velocity scale error),
/// actuators with limits, rate limits and lags, and a varying current.
fn sea_sampled(
    name: &str,
    n: usize,
    horizon_s: f64,
    sample_steps: u32,
    delay: u32,
) -> (Setup<f64>, Vec<Instance<f64>>) {
    let (mut setup, instances) = sea_continuous(name, n, horizon_s);
    setup.sea.sample_steps = sample_steps;
    setup.sea.delay_samples = delay;
    setup.sea.sensor_steps = [20, 2, 1, 1, 4, 1];
    let mut p = Points(41);
    let instances = instances
        .into_iter()
        .map(|mut inst| {
            let s = &mut inst.sea;
            s.u_rate = p.uniform(500.0, 20000.0);
            s.u_lag_s = p.uniform(0.0, 0.2);
            s.q_rate = 2000.0;
            s.q_lag_s = 0.05;
            s.r_rate = if inst.sample % 3 == 0 {
                f64::INFINITY
            } else {
                8000.0
            };
            s.r_lag_s = if inst.sample % 4 == 0 { 0.0 } else { 0.03 };
            s.pos_sigma = 0.05;
            s.pos_bias_sigma = 0.1;
            s.pos_bias_tau_s = 30.0;
            s.depth_sigma = 0.01;
            s.depth_bias_sigma = 0.02;
            s.depth_bias_tau_s = 50.0;
            s.pitch_sigma = 0.002;
            s.pitch_bias_sigma = 0.002;
            s.pitch_bias_tau_s = 100.0;
            s.heading_sigma = 0.003;
            s.heading_bias_sigma = 0.005;
            s.heading_bias_tau_s = 60.0;
            s.vel_sigma = 0.01;
            s.vel_bias_sigma = 0.005;
            s.vel_bias_tau_s = 20.0;
            s.vel_scale_sigma = 0.01;
            s.rates_sigma = 0.002;
            s.rates_bias_sigma = 0.001;
            s.rates_bias_tau_s = 40.0;
            inst
        })
        .collect();
    (setup, instances)
}

/// GPU against CPU f32 (and f64) on a study at sea, by `auvmc verify`'s rules and the f32 test's
/// bounds: every status agrees, no metric fails. Returns the GPU's outcomes (for the caller's
/// checks of what the runs exercised) and what failed, in words.
fn sea_agree(
    label: &str,
    setup: &Setup<f64>,
    instances: &[Instance<f64>],
) -> (Vec<Outcome>, Vec<String>) {
    let Some(g) = gpu() else {
        return (Vec::new(), Vec::new());
    };
    let report = verify(&[(label.to_string(), *setup)], instances, g).unwrap();
    eprintln!("{report}");
    let c = &report.controllers[0];
    let mut bad: Vec<String> = c
        .vs_f32
        .failures()
        .into_iter()
        .chain(c.vs_f64.failures())
        .map(|f| format!("{label}: {f}"))
        .collect();
    if c.vs_f32.status_agree != instances.len() {
        bad.push(format!(
            "{label}: statuses agree with CPU f32 on {}/{}",
            c.vs_f32.status_agree,
            instances.len()
        ));
    }
    for m in &c.vs_f32.metrics {
        if m.presence_mismatch != 0 {
            bad.push(format!("{label}: {} present on one path only", m.name));
        }
    }
    (g.run(setup, instances, &[]).unwrap().outcomes, bad)
}

/// Prints what the runs exercised: statuses, saturated inputs, peak commands.
fn sea_summary(label: &str, out: &[Outcome]) -> (usize, usize) {
    let sat = out
        .iter()
        .filter(|o| o.inputs.iter().any(|i| i.sat_frac > 0.0))
        .count();
    let early = out
        .iter()
        .filter(|o| matches!(o.status, Status::BarrierBreached | Status::Diverged))
        .count();
    let mut counts = [0usize; 5];
    for o in out {
        counts[o.status.code() as usize] += 1;
    }
    eprintln!(
        "{label}: statuses {counts:?} (ok, bound_violated, breached, diverged, infeasible), {sat} of {} saturated at some point, {early} ended early",
        out.len()
    );
    (sat, early)
}

#[test]
fn gpu_sea_continuous_agrees_with_cpu_f32() {
    let mut bad = Vec::new();
    for name in ["tblf", "log_blf", "backstepping"] {
        let (setup, instances) = sea_continuous(name, 32, 5.0);
        let (out, b) = sea_agree(name, &setup, &instances);
        if out.is_empty() {
            return;
        }
        bad.extend(b);
        let (sat, _) = sea_summary(name, &out);
        assert!(sat >= 8, "{name}: the limits bind on too few runs ({sat})");
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

#[test]
fn gpu_sea_sampled_agrees_with_cpu_f32() {
    let mut bad = Vec::new();
    for (name, ns, delay) in [("tblf", 2, 1), ("log_blf", 5, 2), ("backstepping", 1, 0)] {
        let (setup, instances) = sea_sampled(name, 100, 5.0, ns, delay);
        let (out, b) = sea_agree(&format!("{name} sampled"), &setup, &instances);
        if out.is_empty() {
            return;
        }
        bad.extend(b);
        let (sat, _) = sea_summary(name, &out);
        assert!(sat >= 4, "{name}: the limits bind on too few runs ({sat})");
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// The LOS + PID baseline at sea against CPU f32: continuous with saturation (its anti-windup
/// active) and sampled with a delay.
#[test]
fn gpu_sea_los_pid_agrees_with_cpu_f32() {
    let (setup, instances) = sea_continuous("los_pid", 32, 5.0);
    let (out, mut bad) = sea_agree("los_pid", &setup, &instances);
    if out.is_empty() {
        return;
    }
    let (sat, _) = sea_summary("los_pid", &out);
    assert!(sat >= 4, "los_pid: the limits bind on too few runs ({sat})");
    let (setup, instances) = sea_sampled("los_pid", 64, 5.0, 5, 1);
    let (_, b) = sea_agree("los_pid sampled", &setup, &instances);
    bad.extend(b);
    assert!(bad.is_empty(), "{bad:#?}");
}

/// Traces at sea, every column against CPU f32 (the new ones included: the command, the measured
/// errors, the current), on the runs that reach the horizon; the row structure (times, count) on
/// every run, the early stops included.
#[test]
fn gpu_sea_trace_matches_cpu_f32_trace() {
    let Some(g) = gpu() else { return };
    let c32 = cpu32();
    let (cont, ci) = sea_continuous("tblf", 8, 3.0);
    let (samp, si) = sea_sampled("tblf", 8, 3.0, 2, 1);
    let mut compared = 0;
    for (label, setup, insts, every) in [("continuous", cont, ci, 3u32), ("sampled", samp, si, 1)] {
        let traces: Vec<TraceRequest> = (0..insts.len())
            .map(|index| TraceRequest {
                index,
                every_steps: every + index as u32 % 2,
            })
            .collect();
        let a = g.run(&setup, &insts, &traces).unwrap();
        let b = c32.run(&setup, &insts, &traces).unwrap();
        assert_eq!(a.traces.len(), insts.len());
        for ((ia, ta), (ib, tb)) in a.traces.iter().zip(&b.traces) {
            assert_eq!(ia, ib);
            assert_eq!(
                a.outcomes[*ia].status, b.outcomes[*ib].status,
                "{label} #{ia}"
            );
            assert_eq!(ta.len(), tb.len(), "{label}: rows of instance {ia}");
            for (ra, rb) in ta.iter().zip(tb) {
                assert_eq!(ra.t, rb.t, "{label}: row times are the same f32 step times");
            }
            if !matches!(b.outcomes[*ib].status, Status::Ok | Status::BoundViolated) {
                continue;
            }
            compared += 1;
            let mut worst = (0.0f64, 0usize, 0usize);
            for (r, (ra, rb)) in ta.iter().zip(tb).enumerate() {
                // Inputs and commands are differences of large terms: scaled by the row's largest.
                let tau_scale = rb
                    .tau
                    .iter()
                    .chain(&rb.tau_cmd)
                    .fold(0.0f64, |m, t| m.max(t.abs()));
                let inputs = ra
                    .tau
                    .iter()
                    .zip(&rb.tau)
                    .chain(ra.tau_cmd.iter().zip(&rb.tau_cmd))
                    .map(|p| (p, tau_scale));
                let rest = ra
                    .state
                    .iter()
                    .zip(&rb.state)
                    .chain(ra.errors.iter().zip(&rb.errors))
                    .chain(ra.errors_measured.iter().zip(&rb.errors_measured))
                    .chain(ra.beta.iter().zip(&rb.beta))
                    .chain(ra.reference.iter().zip(&rb.reference))
                    .chain(ra.disturbance.iter().zip(&rb.disturbance))
                    .chain(ra.current.iter().zip(&rb.current))
                    .map(|(x, y)| ((x, y), x.abs().max(y.abs())));
                for (c, ((x, y), scale)) in inputs.chain(rest).enumerate() {
                    let d = (x - y).abs() / (1.0 + scale);
                    if d > worst.0 {
                        worst = (d, r, c);
                    }
                }
            }
            let (w, wr, wc) = worst;
            eprintln!("{label} trace of instance {ia}: {} rows, largest scaled difference {w:.2e} (row {wr}, column {wc} of inputs, commands, then the rest)", ta.len());
            assert!(
                w < 1e-3,
                "{label} #{ia}: {w}\ngpu {:?}\ncpu {:?}",
                ta[wr],
                tb[wr]
            );
            let cur = ta.iter().map(|r| r.current[0].abs()).fold(0.0, f64::max);
            assert!(cur > 0.0, "{label} #{ia}: the current is in the trace");
        }
    }
    assert!(compared >= 4, "only {compared} traces reached the horizon");
}

/// Runs that end because the actuators cannot deliver: pitch authority too small for the law (a
/// barrier breach, or the pitch diverging for the law without a barrier), a sampled law blowing
/// up past the speed limit, a start past the pitch limit; each ends as on CPU f32 (status, cause,
/// stop step, event time, first violations).
#[test]
fn gpu_sea_saturation_driven_ends_like_cpu() {
    let Some(g) = gpu() else { return };
    let c32 = cpu32();
    let mut causes = Vec::new();
    for name in ["tblf", "log_blf", "backstepping"] {
        for (q_max, pitch_limit, ns) in [
            (5.0, 0.6, 0u32),
            (5.0, 0.3, 0),
            (2.0, 0.5, 0),
            (5.0, 0.6, 10),
            (10.0, 0.4, 20),
        ] {
            let mut setup = short(name, 10.0);
            setup.sea.actuators = true;
            setup.sea.sample_steps = ns;
            setup.limits.max_abs_pitch_rad = pitch_limit;
            let mut inst = paper_instance();
            inst.sea.q_max = q_max;
            inst.sea.q_min = -q_max;
            let a = g.run(&setup, &[inst], &[]).unwrap().outcomes[0];
            let b = c32.run(&setup, &[inst], &[]).unwrap().outcomes[0];
            eprintln!(
                "{name} q_max {q_max} pitch limit {pitch_limit} sample steps {ns}: gpu {} {:?} at {:?}, cpu f32 {} {:?} at {:?}",
                a.status.name(),
                a.diverge_cause,
                a.event_time_s,
                b.status.name(),
                b.diverge_cause,
                b.event_time_s
            );
            same_class(&a, &b);
            assert!(
                (a.inputs[1].sat_frac - b.inputs[1].sat_frac).abs() < 1e-9,
                "{name}: sat_frac"
            );
            causes.push((a.status, a.diverge_cause));
        }
    }
    for want in [
        (Status::BarrierBreached, None),
        (Status::Diverged, Some(DivergeCause::Pitch)),
        (Status::Diverged, Some(DivergeCause::Speed)),
    ] {
        assert!(causes.contains(&want), "no run ends {want:?}");
    }
}

/// The loop at sea's state (sensors, delay line, lag, water) lives in the state buffer, so a run
/// does not depend on how it is cut into chunks and batches, the chunks the driver cuts and the
/// host reruns included: the same bits with 5, 97, 333 and 1000 steps per dispatch (llvmpipe cuts
/// the 1000-step chunks of the sampled kernel, and the 333- and 1000-step ones of `step_chunk`
/// here), batches of 7, and adaptively; the continuous loop at sea likewise.
#[test]
fn gpu_sea_runs_do_not_depend_on_batching_or_chunking() {
    let Some(g) = gpu() else { return };
    for (label, (setup, instances)) in [
        ("sampled", sea_sampled("tblf", 24, 12.0, 2, 3)),
        ("continuous", sea_continuous("log_blf", 24, 6.0)),
    ] {
        let mut cut = Vec::new();
        let mut run = |fixed: Option<u32>, batch: Option<usize>| {
            let b = g.with_dispatch(DispatchConfig {
                fixed_steps: fixed,
                max_batch: batch,
                ..Default::default()
            });
            let out = bits(&b.run(&setup, &instances, &[]).unwrap().outcomes);
            if b.steps_per_dispatch_cap() < MAX_STEPS_PER_DISPATCH {
                cut.push(fixed);
            }
            out
        };
        let want = run(Some(5), None);
        for n in [97, 333, 1000] {
            assert_eq!(run(Some(n), None), want, "{label}: {n} steps per dispatch");
        }
        assert_eq!(run(Some(64), Some(7)), want, "{label}: batches of 7");
        assert_eq!(run(None, None), want, "{label}: adaptive");
        eprintln!("{label}: chunks cut by the driver and rerun: {cut:?}");
        if g.device().contains("llvmpipe") {
            assert!(
                cut.contains(&Some(1000)),
                "{label}: no chunk was cut: {cut:?}"
            );
        }
    }
}

/// Sample-steps per second (steps actually taken) of the ideal loop, the continuous loop at sea
/// and the sampled loop at sea, GPU and CPU f32, on the same instances (run by hand:
/// `cargo test --release --test integration -- --ignored gpu_sea_throughput --nocapture`).
#[test]
#[ignore]
fn gpu_sea_throughput() {
    let Some(g) = gpu() else { return };
    let cpu32 = CpuBackend::new(Precision::F32);
    eprintln!("gpu: {}; cpu: {}", g.device(), cpu32.device());
    let n = 1024;
    let (sea, insts) = sea_continuous("log_blf", n, 2.0);
    let (sampled, sinsts) = sea_sampled("log_blf", n, 2.0, 5, 1);
    let ideal = short("log_blf", 2.0);
    let plain: Vec<Instance<f64>> = insts
        .iter()
        .map(|i| Instance {
            sea: Default::default(),
            ..*i
        })
        .collect();
    for (label, setup, instances) in [
        ("ideal", ideal, &plain),
        ("continuous at sea", sea, &insts),
        ("sampled at sea", sampled, &sinsts),
    ] {
        let mut line = format!("{label:18} {n} x {} steps:", setup.steps);
        let backends: [(&str, &dyn Backend); 2] = [("gpu", g), ("cpu f32", &cpu32)];
        for (name, b) in backends {
            let t0 = std::time::Instant::now();
            let out = b.run(&setup, instances, &[]).unwrap().outcomes;
            let wall = t0.elapsed().as_secs_f64();
            let steps: u64 = out.iter().map(|o| o.steps as u64).sum();
            line.push_str(&format!(
                "  {name} {:.2e}/s ({wall:.2} s)",
                steps as f64 / wall
            ));
        }
        eprintln!("{line}");
    }
}

/// The searches' batches go through the backend they are given: on the GPU (lavapipe on CI) a
/// batch of points gets the statuses of the CPU f32 path and scores within 1e-3 of it, and
/// nothing falls back to the CPU (`auvmc rare` and `auvmc falsify` evaluate through
/// `Problem::evaluate`).
#[test]
fn gpu_runs_the_batches_of_a_search() {
    use auvmc::analysis::search::Problem;
    let Some(g) = gpu() else { return };
    // The tiny study of tests/integration/rare.rs: tblf over 3 s, ln m11 ~ N(ln 25, 0.003^2).
    let dir = std::env::temp_dir().join(format!("auvmc-gpu-search-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("tiny.toml");
    std::fs::write(
        &path,
        "[study]\nname = \"tiny\"\nseed = 5\nsamples = 10\nhorizon_s = 3.0\n\n\
         [[controller]]\npreset = \"tblf\"\n\n[uncertainty]\n\
         \"vehicle.m11\" = { dist = \"log_normal\", sigma = 0.003 }\n\
         \"initial.psi\" = { dist = \"normal\", std = 0.002 }\n",
    )
    .unwrap();
    let study = auvmc::study::load_study(&path).unwrap();
    let problem = Problem::new(&study, Some("tblf"), auvmc::rare::Event::BreachOrDiverge).unwrap();
    // m11 from -2 to 4 standard deviations (the divergence starts near +2.1), the heading spread.
    let zs: Vec<Vec<f64>> = (0..16)
        .map(|i| {
            vec![
                -2.0 + 6.0 * i as f64 / 15.0,
                ((i * 7) % 11) as f64 / 5.0 - 1.0,
            ]
        })
        .collect();
    let mut engine = auvmc::engine::Engine::new(g, true);
    let on_gpu = problem.evaluate(&mut engine, &zs).unwrap();
    assert!(engine.events.is_empty(), "{:?}", engine.events);
    let instances: Vec<_> = on_gpu.iter().map(|(v, _)| problem.instance(v)).collect();
    let cpu = cpu32()
        .run(&study.setup(problem.controller), &instances, &[])
        .unwrap();
    let mut failing = 0;
    for ((v, g), c) in on_gpu.iter().zip(&cpu.outcomes) {
        assert_eq!(g.status, c.status, "{v:?}");
        let (sg, sc) = (problem.score(g), problem.score(c));
        assert!((sg - sc).abs() < 1e-3, "{v:?}: {sg} vs {sc}");
        failing += usize::from(sg < 0.0);
    }
    assert!(failing > 0 && failing < zs.len(), "{failing} failing");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// One instance traced every 10 steps on the GPU and on CPU f32: both reach the same status, the
/// GPU's `nu[channel]` is CPU f32's within `1e-5 scale` at every row (at least `min_rows`), and
/// CPU f32's is `want(t)` within the same.
fn gpu_and_cpu32_follow(
    setup: &Setup<f64>,
    inst: Instance<f64>,
    channel: usize,
    min_rows: usize,
    scale: f64,
    want: impl Fn(f64) -> f64,
) {
    let Some(g) = gpu() else { return };
    let traces = [TraceRequest {
        index: 0,
        every_steps: 10,
    }];
    let a = g.run(setup, &[inst], &traces).unwrap();
    let b = cpu32().run(setup, &[inst], &traces).unwrap();
    assert_eq!(a.outcomes[0].status, b.outcomes[0].status);
    assert!(matches!(
        b.outcomes[0].status,
        Status::Ok | Status::BoundViolated
    ));
    let (ta, tb) = (&a.traces[0].1, &b.traces[0].1);
    assert_eq!(ta.len(), tb.len());
    assert!(ta.len() > min_rows, "{} rows", ta.len());
    for (ra, rb) in ta.iter().zip(tb) {
        let (x, y) = (
            ra.state[auvmc::sim::state::NU + channel],
            rb.state[auvmc::sim::state::NU + channel],
        );
        let w = want(rb.t);
        assert!(
            (x - y).abs() < 1e-5 * scale,
            "t = {}: gpu {x}, cpu {y}",
            rb.t
        );
        assert!(
            (y - w).abs() < 1e-5 * scale,
            "t = {}: cpu {y}, closed form {w}",
            rb.t
        );
    }
}

/// The shader's quadratic damping is the CPU's: coasting in each channel (`cases::
/// quadratic_coast`, `cases::QUADRATIC_COASTS`), the GPU trace against the f32 CPU trace and both
/// against the closed form.
#[test]
fn gpu_quadratic_damping_matches_cpu_f32_and_the_closed_form() {
    for (channel, x0) in crate::cases::QUADRATIC_COASTS {
        let (setup, inst, m, dq) = crate::cases::quadratic_coast(channel, x0, 10.0);
        gpu_and_cpu32_follow(&setup, inst, channel, 90, x0, |t| {
            x0 / (1.0 + dq * x0 * t / m)
        });
    }
}

/// The shader's lift terms (the module built with `LIFT_BUILD`) are the CPU's: the glides of
/// `cases::lift_glide` on the GPU against the f32 CPU path and both against the closed form.
#[test]
fn gpu_lift_terms_match_cpu_f32_and_the_closed_form() {
    for (channel, x0) in [(1usize, 0.2), (2, 0.2), (3, 0.1), (4, 0.1)] {
        let (setup, inst, rate, _) = crate::cases::lift_glide(channel, x0, 3.0);
        assert!(inst.vehicle.has_lift());
        gpu_and_cpu32_follow(&setup, inst, channel, 25, x0, |t| x0 * (-rate * t).exp());
    }
}

/// The modules built with the plant's lift terms (`LIFT_BUILD`) at sea, against CPU f32 and f64:
/// the pattern law and los_pid, continuous and sampled, REMUS-like lift coefficients on every
/// other instance. A batch with lift runs the lift module for all its instances, so the half
/// without (all coefficients 0) checks that the module computes the plant without lift too.
#[test]
fn gpu_lift_modules_agree_with_cpu_at_sea() {
    let mut bad = Vec::new();
    for name in ["tblf", "los_pid"] {
        for sampled in [false, true] {
            let (setup, mut instances) = if sampled {
                sea_sampled(name, 16, 2.0, 5, 1)
            } else {
                sea_continuous(name, 16, 2.0)
            };
            for inst in instances.iter_mut().step_by(2) {
                let v = &mut inst.vehicle;
                (v.y_uv, v.y_ur, v.z_uw, v.z_uq) = (-28.6, 6.15, -28.6, -6.15);
                (v.m_uw, v.m_uq, v.n_uv, v.n_ur) = (-10.57, -3.92, 10.57, -3.92);
            }
            let label = format!("{name} with lift, sampled: {sampled}");
            let (out, b) = sea_agree(&label, &setup, &instances);
            if out.is_empty() {
                return;
            }
            bad.extend(b);
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// A run its barrier stops inside an RK4 step integrates over `[0, t_end_s]` on the GPU as on
/// the CPU (the step from `t_end_s` left out: `Accumulator::pending`): the paper's vehicle with
/// saturation only under tblf, against CPU f32 (the same stop step and saturated steps, the
/// integrals to f32 rounding) and CPU f64.
#[test]
fn gpu_run_stopped_inside_a_step_integrates_over_its_own_time() {
    let Some(g) = gpu() else { return };
    let mut setup = paper_setup("tblf");
    setup.sea.actuators = true;
    setup.steps = 400;
    let mut inst = paper_instance();
    let s = &mut inst.sea;
    (s.u_min, s.u_max, s.q_min, s.q_max, s.r_min, s.r_max) =
        (-50.0, 100.0, -20.0, 20.0, -15.0, 20.0);
    let a = g.run(&setup, &[inst], &[]).unwrap().outcomes[0];
    let b = cpu32().run(&setup, &[inst], &[]).unwrap().outcomes[0];
    let c = CpuBackend::new(Precision::F64)
        .run(&setup, &[inst], &[])
        .unwrap()
        .outcomes[0];
    eprintln!("gpu {a:?}\ncpu f32 {b:?}\ncpu f64 {c:?}");
    assert_eq!(a.status, Status::BarrierBreached);
    assert!(a.event_time_s.unwrap() > a.t_end_s, "inside the step");
    for o in [&b, &c] {
        assert_eq!((a.status, a.steps), (o.status, o.steps));
    }
    let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1e-9);
    for j in 0..3 {
        assert_eq!(a.inputs[j].sat_frac, b.inputs[j].sat_frac, "sat_frac[{j}]");
        assert_eq!(a.channels[j].time_outside_s, b.channels[j].time_outside_s);
        for (o, tol) in [(&b, 1e-4), (&c, 1e-3)] {
            assert!(rel(a.inputs[j].rms, o.inputs[j].rms) < tol, "rms[{j}]");
            assert!(rel(a.channels[j].iae, o.channels[j].iae) < tol, "iae[{j}]");
        }
    }
}

/// The GPU's trace of a run its barrier stops at a step point ends, as the CPU's, in a row with
/// no command and no input (`sim::finish_trace`), every row before it finite.
#[test]
fn gpu_trace_at_a_breach_holds_no_command() {
    let Some(g) = gpu() else { return };
    let c = crate::cases::all()
        .into_iter()
        .find(|c| c.name == "tan breach at a step point")
        .unwrap();
    let traces = [TraceRequest {
        index: 0,
        every_steps: 7,
    }];
    let a = g.run(&c.setup, &[c.inst], &traces).unwrap();
    let b = cpu32().run(&c.setup, &[c.inst], &traces).unwrap();
    let (o, rows) = (&a.outcomes[0], &a.traces[0].1);
    assert_eq!(o.status, Status::BarrierBreached);
    assert_eq!(o.event_time_s, Some(o.t_end_s), "at a step point");
    assert_eq!(
        (o.status, o.steps),
        (b.outcomes[0].status, b.outcomes[0].steps)
    );
    assert_eq!(rows.len(), b.traces[0].1.len());
    let (last, before) = rows.split_last().unwrap();
    assert!(last.tau.iter().chain(&last.tau_cmd).all(|v| v.is_nan()));
    assert!(before
        .iter()
        .all(|r| r.tau.iter().chain(&r.tau_cmd).all(|v| v.is_finite())));
}

/// A shader defect: what it is, the edit of the source that makes it, the metric it must fail.
type Defect = (&'static str, fn(String) -> String, &'static str);

/// The RK4 step's weight `dt/6` as `dt/5.99`, in both kernels.
fn rk4_weight_off(s: String) -> String {
    s.replace("let w6 = dt / 6.0;", "let w6 = dt / 5.99;")
}

/// The IAE's step 0.2 % too long.
fn iae_step_off(s: String) -> String {
    s.replace(
        "pend = vec2<f32>(a * dt,",
        "pend = vec2<f32>(a * dt * 1.002,",
    )
}

/// `auvmc verify` still fails on a real defect, its rounding rule (a miss no larger than CPU
/// f32's own distance from CPU f64 on that sample is f32 rounding) notwithstanding: the shaders
/// broken on purpose in the dynamics and in a metric, each on 40 samples (where the f32 rule
/// allows no miss at all), fail on the metrics they break, while the intact shaders pass.
#[test]
fn gpu_verify_fails_on_a_shader_broken_on_purpose() {
    let Some(g) = gpu() else { return };
    let setup = short("tblf", 5.0);
    let instances = varied(40, 11);
    let run = |b: &GpuBackend| verify(&[("tblf".to_string(), setup)], &instances, b).unwrap();
    let good = run(g);
    assert!(good.passed(), "{good}");
    let defects: [Defect; 2] = [
        ("RK4 weight dt/5.99", rk4_weight_off, ".iae"),
        ("IAE step 0.2 % long", iae_step_off, "theta_e.iae"),
    ];
    for (what, patch, metric) in defects {
        assert_ne!(
            patch(shader::source()),
            shader::source(),
            "{what}: the patch applies"
        );
        let report = run(&g.with_source_patch(patch).unwrap());
        eprintln!("{what}:\n{report}");
        let failures = report.failures();
        assert!(
            failures.iter().any(|f| f.contains(metric)),
            "{what}: verify must fail on {metric}: {failures:?}"
        );
    }
}

/// A random well-formed expression of depth `d` over a few inputs, parameters and states, its
/// every function taken where it is defined and well conditioned (so that the comparison measures
/// the back ends, not a cancellation): arguments of `ln` and `pow` are >= 0.1, of `exp` and `tan`
/// bounded, divisors >= 1.
fn random_expr(p: &mut crate::common::Points, d: u32) -> String {
    let leaf = |p: &mut crate::common::Points| -> String {
        match p.next_u64() % 5 {
            0 => ["u", "v", "w", "q", "r", "t", "rho_e", "beta_q"][(p.next_u64() % 8) as usize]
                .into(),
            1 => ["ka", "kb"][(p.next_u64() % 2) as usize].into(),
            2 => ["s0", "s1"][(p.next_u64() % 2) as usize].into(),
            _ => format!("{:.3}", p.uniform(-2.0, 2.0)),
        }
    };
    if d == 0 {
        return leaf(p);
    }
    let mut e = || random_expr(p, d - 1);
    let (a, b) = (e(), e());
    let c = e();
    match p.next_u64() % 20 {
        0 => format!("({a} + {b})"),
        1 => format!("({a} - {b})"),
        2 => format!("({a} * {b})"),
        3 => format!("({a} / (1 + {b} * {b}))"),
        4 => format!("sin({a})"),
        5 => format!("cos({a})"),
        6 => format!("tan(clamp({a}, -1.2, 1.2))"),
        7 => format!("atan2({a}, {b})"),
        8 => format!("sqrt(abs({a}))"),
        9 => format!("exp(clamp({a}, -8, 8))"),
        10 => format!("ln(abs({a}) + 0.1)"),
        11 => format!("sign({a}) * {b}"),
        12 => format!("min({a}, {b})"),
        13 => format!("max({a}, {b})"),
        14 => format!("clamp({a}, -1, {b} * {b})"),
        15 => format!("tanh({a})"),
        16 => format!("pow(abs({a}) + 0.1, clamp({b}, -2, 2))"),
        17 => format!("select({a} < {b} && !({b} > {c}) || {a} == {c}, {b}, {c})"),
        18 => format!("sum(i in 0..3, {a} * (i + 1))"),
        _ => format!("({a}^2 - {b})"),
    }
}

/// The two back ends of a law file agree: random well-formed expressions (seeded), evaluated by
/// the CPU evaluator in f32 and by the WGSL generated from the same tape on the device, differ by
/// at most 64 f32 ulp of the larger magnitude (with a floor of 1: absolute near 0). A case where
/// the expression is ill-conditioned (the CPU's f32 value is itself more than 64 ulp from its f64
/// value: a comparison, `sign` or `atan2`'s cut decided by rounding) compares the rounding, not
/// the back ends, and is skipped; at most 2 % are. The measured worst is printed.
#[test]
fn law_wgsl_agrees_with_the_cpu_evaluator() {
    use auvmc::law::{eval, MAX_PARAMS, MAX_STATES, N_INPUTS};
    let Some(g) = gpu() else { return };
    let mut p = crate::common::Points(34);
    let mut worst: f64 = 0.0;
    let mut compared = 0;
    let mut skipped = 0;
    for law_i in 0..12 {
        let outs: Vec<String> = (0..3).map(|_| random_expr(&mut p, 4)).collect();
        let text = format!(
            "param ka = 0.7 in [-10, 10]\nparam kb = -1.3 in [-10, 10]\nstate s0 = 0\nstate s1 = 0\nder s0 = {}\nder s1 = -s1\nout tau_u = {}\nout tau_q = {}\nout tau_r = {}\n",
            random_expr(&mut p, 3),
            outs[0],
            outs[1],
            outs[2]
        );
        let law =
            auvmc::law::compile(&text, "random.law").unwrap_or_else(|e| panic!("{e}\n{text}"));
        let stride = N_INPUTS + MAX_PARAMS + MAX_STATES;
        let n_cases = 256;
        let mut cases = vec![0f32; n_cases * stride];
        for c in cases.iter_mut() {
            *c = p.uniform(-3.0, 3.0) as f32;
        }
        let got = g.probe_law(&law.main, &cases).unwrap();
        let nr = law.main.roots.len();
        let mut regs = Vec::new();
        let mut regs64 = Vec::new();
        for i in 0..n_cases {
            let case = &cases[i * stride..(i + 1) * stride];
            let (inp, rest) = case.split_at(N_INPUTS);
            let (par, st) = rest.split_at(MAX_PARAMS);
            eval::run(&law.main, inp, par, st, &mut regs);
            let wide = |x: &[f32]| x.iter().map(|&v| v as f64).collect::<Vec<f64>>();
            eval::run(&law.main, &wide(inp), &wide(par), &wide(st), &mut regs64);
            for k in 0..nr {
                let cpu = eval::root(&law.main, &regs, k) as f64;
                let gpu = got[i * nr + k] as f64;
                let exact = eval::root(&law.main, &regs64, k);
                let ulp_of = |a: f64, b: f64| f32::EPSILON as f64 * a.abs().max(b.abs()).max(1.0);
                if !(cpu.is_finite() && exact.is_finite())
                    || (cpu - exact).abs() > 64.0 * ulp_of(cpu, exact)
                {
                    skipped += 1;
                    continue;
                }
                assert_eq!(
                    cpu.is_finite(),
                    gpu.is_finite(),
                    "law {law_i} case {i} root {k}: {cpu} vs {gpu}\n{text}"
                );
                if cpu.is_finite() {
                    let ulp = f32::EPSILON as f64 * cpu.abs().max(gpu.abs()).max(1.0);
                    let e = (cpu - gpu).abs() / ulp;
                    assert!(
                        e <= 64.0,
                        "law {law_i} case {i} root {k}: {cpu} vs {gpu} ({e} ulp)\n{text}"
                    );
                    worst = worst.max(e);
                    compared += 1;
                }
            }
        }
    }
    eprintln!(
        "law back ends: {compared} values, worst {worst:.2} ulp, {skipped} ill-conditioned skipped"
    );
    assert!(
        skipped * 50 <= compared + skipped,
        "{skipped} of {} skipped",
        compared + skipped
    );
}

/// Law files on the GPU (the WGSL spliced into the simulator kernel, `shader::source_for_file`):
/// tblf.law and los_pid.law give, sample by sample, the status of their presets on the device and
/// of their own CPU f32 runs, continuous and sampled with actuators (the anti-windup and the
/// exact filter step), and their metrics agree with the CPU f32 path to 1e-3 relative.
#[test]
fn law_files_on_the_gpu_match_their_presets_and_the_cpu() {
    let Some(g) = gpu() else { return };
    let c32 = cpu32();
    let laws = env!("CARGO_MANIFEST_DIR").to_string() + "/studies/laws";
    for sea in ["", "[actuators]\ntau_u.max = 40.0\ntau_u.min = -40.0\ntau_q.max = 8.0\ntau_q.min = -8.0\ntau_r.max = 8.0\ntau_r.min = -8.0\n[control]\nrate_hz = 20.0\n"] {
        let text = format!(
            "[study]\nseed = 7\nsamples = 8\nhorizon_s = 10.0\n\
             [[controller]]\npreset = \"tblf\"\n[[controller]]\nname = \"a\"\nlaw = \"{laws}/tblf.law\"\n\
             [[controller]]\npreset = \"los_pid\"\n[[controller]]\nname = \"b\"\nlaw = \"{laws}/los_pid.law\"\n\
             [uncertainty]\n\"vehicle.m11\" = {{ dist = \"uniform_pct\", pct = 20 }}\n\"initial.x\" = {{ dist = \"normal\", std = 0.5 }}\n{sea}"
        );
        let s = auvmc::study::parse_study(&text, "gpu_law.toml").unwrap_or_else(|e| panic!("{e}"));
        let sampler = s.sampler();
        let inst: Vec<_> = (0..s.samples).map(|i| sampler.draw(&s, i).instance).collect();
        for pair in [0, 2] {
            let preset = g.run(&s.setup(pair), &inst, &[]).unwrap().outcomes;
            let law = g.run(&s.setup(pair + 1), &inst, &[]).unwrap().outcomes;
            let cpu = c32.run(&s.setup(pair + 1), &inst, &[]).unwrap().outcomes;
            for i in 0..inst.len() {
                assert_eq!(law[i].status, preset[i].status, "{} sample {i} {sea}", s.controllers[pair + 1].name);
                assert_eq!(law[i].status, cpu[i].status, "{} sample {i} {sea}", s.controllers[pair + 1].name);
                for j in 0..3 {
                    let (a, b) = (law[i].channels[j].iae, cpu[i].channels[j].iae);
                    assert!((a - b).abs() <= 1e-3 * b.abs() + 1e-4, "iae {j} sample {i}: {a} vs {b}");
                }
            }
        }
    }
}

/// Law parameters drawn per instance on the GPU (`InstanceGpu::law_draw`): pd_ff.law with its
/// heading frequency and damping ratio drawn gives, sample by sample, the status of the CPU f32
/// path and its IAE to 1e-3 relative, continuous and sampled. With `Params::FromSetup` (a tune
/// generation's module) two values of a law share one module (the same WGSL text).
#[test]
fn drawn_law_parameters_on_the_gpu_match_the_cpu() {
    let laws = env!("CARGO_MANIFEST_DIR").to_string() + "/studies/laws";
    let text = |sea: &str, psi: f64| {
        format!(
            "[study]\nseed = 5\nsamples = 16\nhorizon_s = 10.0\n\
             [[controller]]\nname = \"pd\"\nlaw = \"{laws}/pd_ff.law\"\n[controller.params]\nw_u = {psi}\n\
             [uncertainty]\n\"vehicle.m11\" = {{ dist = \"uniform_pct\", pct = 20 }}\n\
             \"controller.pd.w_psi\" = {{ dist = \"uniform\", low = 0.3, high = 3.0 }}\n\
             \"controller.pd.zeta\" = {{ dist = \"uniform\", low = 0.3, high = 2.0 }}\n{sea}"
        )
    };
    let parse = |t: String| {
        auvmc::study::parse_study(&t, "gpu_drawn.toml").unwrap_or_else(|e| panic!("{e}"))
    };
    let law_of = |s: &auvmc::study::Study| match s.controllers[0].controller.law {
        auvmc::control::Law::File(l) => l,
        _ => panic!("a law file"),
    };
    let (a, b) = (parse(text("", 0.5)), parse(text("", 2.0)));
    assert_ne!(law_of(&a).params, law_of(&b).params);
    let p = shader::Params::FromSetup;
    assert_eq!(
        shader::source_for_file(&law_of(&a), shader::PlantBuild::Linear, p),
        shader::source_for_file(&law_of(&b), shader::PlantBuild::Linear, p)
    );
    let Some(g) = gpu() else { return };
    let c32 = cpu32();
    for sea in ["", "[control]\nrate_hz = 20.0\n"] {
        let s = parse(text(sea, 0.5));
        let sampler = s.sampler();
        let inst: Vec<_> = (0..s.samples)
            .map(|i| sampler.draw(&s, i).instance)
            .collect();
        let gpu = g.run(&s.setup(0), &inst, &[]).unwrap().outcomes;
        let cpu = c32.run(&s.setup(0), &inst, &[]).unwrap().outcomes;
        for i in 0..inst.len() {
            assert_eq!(gpu[i].status, cpu[i].status, "sample {i} {sea}");
            for j in 0..3 {
                let (x, y) = (gpu[i].channels[j].iae, cpu[i].channels[j].iae);
                assert!(
                    (x - y).abs() <= 1e-3 * y.abs() + 1e-4,
                    "iae {j} sample {i}: {x} vs {y}"
                );
            }
        }
    }
}

/// A batch of several setups (`Backend::run_groups`, a tune generation): the GPU runs the groups
/// that share a module as one dispatch sequence, each on workgroups of its own. Every group's
/// outcomes are, bit for bit, those of the group run alone: setups of different gains and law
/// parameter values, groups of 5, 64 and 70 instances (a part, a whole and more than a whole
/// workgroup), the pattern law beside a law file (two modules in one call), continuous and
/// sampled. The CPU's groups equal its own single runs too.
#[test]
fn groups_in_one_batch_give_each_groups_own_outcomes() {
    use auvmc::backend::Group;
    let laws = env!("CARGO_MANIFEST_DIR").to_string() + "/studies/laws";
    let c32 = cpu32();
    let gpu = gpu();
    for sea in [
        "",
        "[actuators]\ntau_u.max = 40.0\ntau_u.min = -40.0\n[control]\nrate_hz = 20.0\n",
    ] {
        let text = format!(
            "[study]\nseed = 3\nsamples = 70\nhorizon_s = 4.0\n\
             [[controller]]\npreset = \"tblf\"\n\
             [[controller]]\nname = \"pd\"\nlaw = \"{laws}/pd_ff.law\"\n\
             [uncertainty]\n\"vehicle.m11\" = {{ dist = \"uniform_pct\", pct = 20 }}\n\
             \"initial.x\" = {{ dist = \"normal\", std = 0.5 }}\n{sea}"
        );
        let s = auvmc::study::parse_study(&text, "groups.toml").unwrap_or_else(|e| panic!("{e}"));
        let sampler = s.sampler();
        let inst: Vec<_> = (0..s.samples)
            .map(|i| sampler.draw(&s, i).instance)
            .collect();
        let mut setups = Vec::new();
        for (f, n) in [(1.0, 5usize), (0.5, 64), (2.0, 70)] {
            let mut a = s.setup(0);
            a.controller.channels[1].k *= f;
            setups.push((a, n));
            let mut b = s.setup(1);
            if let auvmc::control::Law::File(l) = b.controller.law {
                b.controller.law = auvmc::control::Law::File(l.with_param(2, f));
            }
            setups.push((b, n));
        }
        // Pattern-law groups first, then the law files: two batches of three groups each.
        setups.sort_by_key(|(st, _)| matches!(st.controller.law, auvmc::control::Law::File(_)));
        let groups: Vec<Group> = setups
            .iter()
            .map(|(setup, n)| Group {
                setup,
                instances: &inst[..*n],
            })
            .collect();
        let backends: Vec<(&str, &dyn Backend)> = match &gpu {
            Some(g) => vec![("gpu", *g), ("cpu f32", &c32)],
            None => vec![("cpu f32", &c32)],
        };
        for (name, b) in backends {
            let together = b.run_groups(&groups).unwrap();
            for (k, g) in groups.iter().enumerate() {
                let alone = b.run(g.setup, g.instances, &[]).unwrap().outcomes;
                assert_eq!(
                    bits(&together[k].outcomes),
                    bits(&alone),
                    "{name} group {k} {sea}"
                );
            }
        }
    }
}

/// The WGSL 6-DOF plant (`shaders/six_dof.wgsl`, not yet in the simulator kernels) against the
/// CPU's `SixDof::<f32>::derivatives` at 512 seeded states of the REMUS-100 in Fossen's
/// configuration and in the textbook one (every departure off: the Munk moments, a tilted
/// current, the hull lift's moment), with commands and currents: every derivative within
/// 2e-4 of the CPU's, relative to the largest of that state's derivatives over the cases (a
/// few f32 roundings of sums of many terms; the scalar functions are the CPU's twins).
#[test]
fn six_dof_wgsl_agrees_with_the_cpu() {
    use auvmc::backend::gpu::layout::SixDofGpu;
    use auvmc::model::six_dof::{SixDof, SixDofParams, STATE_N};
    let Some(g) = gpu() else { return };
    let mut textbook = SixDofParams::remus100_fossen();
    textbook.coriolis_added = [[1.0; 6]; 6];
    textbook.current_tilt = 1.0;
    textbook.hull.arm = 0.3;
    textbook.hull.sway = 1.0;
    textbook.damping_fade = [0.0; 6];
    for params in [SixDofParams::remus100_fossen(), textbook] {
        let cpu = SixDof::<f32>::new(&params);
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut u = move |lo: f64, hi: f64| {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            let r = (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64;
            (lo + r * (hi - lo)) as f32
        };
        let n = 512;
        let mut cases = Vec::with_capacity(n * 21);
        for _ in 0..n {
            let x: [f32; STATE_N] = [
                u(-5.0, 5.0),
                u(-5.0, 5.0),
                u(0.0, 20.0),
                u(-0.5, 0.5),
                u(-0.5, 0.5),
                u(-3.0, 3.0),
                u(0.3, 2.6),
                u(-0.3, 0.3),
                u(-0.3, 0.3),
                u(-0.3, 0.3),
                u(-0.3, 0.3),
                u(-0.3, 0.3),
                u(-200.0, 1600.0),
                u(-0.3, 0.3),
                u(-0.3, 0.3),
            ];
            cases.extend_from_slice(&x);
            cases.extend_from_slice(&[u(-0.3, 0.3), u(-0.3, 0.3), u(0.0, 1500.0)]);
            cases.extend_from_slice(&[u(-0.4, 0.4), u(-0.4, 0.4), u(-0.1, 0.1)]);
        }
        let got = g
            .probe_six_dof(&SixDofGpu::from_params(&params), &cases)
            .unwrap();
        let want: Vec<[f32; STATE_N]> = cases
            .chunks(21)
            .map(|c| {
                let x: [f32; STATE_N] = c[..15].try_into().unwrap();
                cpu.derivatives(&x, &[c[15], c[16], c[17]], &[c[18], c[19], c[20]])
            })
            .collect();
        let scale: Vec<f64> = (0..STATE_N)
            .map(|k| {
                want.iter()
                    .map(|w| (w[k] as f64).abs())
                    .fold(1e-6, f64::max)
            })
            .collect();
        let mut worst = 0.0f64;
        for (i, w) in want.iter().enumerate() {
            for k in 0..STATE_N {
                let e = (got[i * 15 + k] as f64 - w[k] as f64).abs() / scale[k];
                worst = worst.max(e);
                assert!(
                    e <= 2e-4,
                    "case {i} state {k}: gpu {} cpu {}",
                    got[i * 15 + k],
                    w[k]
                );
            }
        }
        eprintln!("six-dof wgsl vs cpu f32: worst {worst:.2e} of each state's scale");
    }
}
