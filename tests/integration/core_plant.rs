//! Open-loop plant checks with closed-form answers, through the full simulator, and the
//! controllers' model of the plant (its drift and input gain) against the plant and eq. (2).

use auvmc::control::Law;
use auvmc::model::{Disturbance, Vehicle, VEHICLE_PARAMS};
use auvmc::real::lanes::PackF64;
use auvmc::scenario::{paper_instance, paper_setup};
use auvmc::sim::{simulate, state, Instance, Setup, Status};
use auvmc::Num;

fn open_loop(tau: [f64; 3]) -> (Setup<f64>, Instance<f64>) {
    let mut setup = paper_setup("open_loop");
    setup.controller.law = Law::OpenLoop { tau };
    let mut inst = paper_instance();
    inst.disturbance = Disturbance::none();
    inst.eta0 = [10.0, 0.0, -10.0, 0.0, 0.3];
    (setup, inst)
}

#[test]
fn pure_surge_decays_to_tau_over_d11_with_time_constant_m11_over_d11() {
    let tau_u = 12.0;
    let (setup, inst) = open_loop([tau_u, 0.0, 0.0]);
    let (out, trace) = simulate(&setup, &inst, Some(50));
    assert!(
        matches!(out.status, Status::Ok | Status::BoundViolated),
        "{out:?}"
    );
    let v = &inst.vehicle;
    let (u_inf, tc) = (tau_u / v.d11, v.m11 / v.d11);
    for row in trace.unwrap() {
        let t = row.t;
        let u = u_inf * (1.0 - (-t / tc).exp());
        let s = u_inf * (t - tc * (1.0 - (-t / tc).exp()));
        assert!((row.state[state::NU] - u).abs() < 1e-9, "u at t={t}");
        assert!(
            (row.state[0] - (10.0 + s * 0.3f64.cos())).abs() < 1e-8,
            "x at t={t}"
        );
        assert!((row.state[1] - s * 0.3f64.sin()).abs() < 1e-8, "y at t={t}");
        for i in [2, 3, 4] {
            let expect = [-10.0, 0.0, 0.3][i - 2];
            assert!(
                (row.state[i] - expect).abs() < 1e-12,
                "component {i} at t={t}"
            );
        }
        for i in 6..10 {
            assert!(row.state[i].abs() < 1e-12, "velocity {i} at t={t}");
        }
    }
}

#[test]
fn pure_yaw_spins_up_to_tau_over_d66() {
    let tau_r = 3.0;
    let (setup, inst) = open_loop([0.0, 0.0, tau_r]);
    let (_, trace) = simulate(&setup, &inst, Some(25));
    let v = &inst.vehicle;
    let (r_inf, tc) = (tau_r / v.d66, v.m66 / v.d66);
    for row in trace.unwrap() {
        let t = row.t;
        let r = r_inf * (1.0 - (-t / tc).exp());
        let psi = 0.3 + r_inf * (t - tc * (1.0 - (-t / tc).exp()));
        assert!((row.state[9] - r).abs() < 1e-9, "r at t={t}");
        assert!((row.state[4] - psi).abs() < 1e-8, "psi at t={t}");
    }
}

#[test]
fn constant_sway_disturbance_settles_at_d_times_m22_over_d22() {
    let (setup, mut inst) = open_loop([0.0; 3]);
    inst.disturbance.channels[1].bias = 0.4;
    let (_, trace) = simulate(&setup, &inst, Some(100));
    let v = &inst.vehicle;
    let (v_inf, tc) = (0.4 * v.m22 / v.d22, v.m22 / v.d22);
    for row in trace.unwrap() {
        let expect = v_inf * (1.0 - (-row.t / tc).exp());
        assert!((row.state[6] - expect).abs() < 1e-9, "v at t={}", row.t);
    }
}

/// A physical vehicle whose masses, damping and restoring coefficient all differ (the paper's
/// has `d11 = d22 = d33`), so that a term with a wrong coefficient shows; no lift, no
/// quadratic damping.
fn distinct_vehicle() -> Vehicle {
    Vehicle {
        m11: 25.0,
        m22: 17.5,
        m33: 31.0,
        m55: 22.5,
        m66: 15.5,
        d11: 30.0,
        d22: 27.0,
        d33: 33.0,
        d55: 20.0,
        d66: 18.0,
        rho_g_gml: 5.5,
        ..Vehicle::PAPER
    }
}

/// States with every component away from 0 (so that no product term vanishes), both signs.
const POINTS: [([f64; 5], [f64; 5]); 3] = [
    ([1.0, -2.0, -3.0, 0.2, 0.7], [1.3, -0.4, 0.25, 0.15, -0.35]),
    (
        [-4.0, 5.0, -1.0, -0.35, -2.5],
        [-0.6, 0.9, -0.45, -0.3, 0.5],
    ),
    ([0.0, 0.0, -8.0, 0.9, 3.0], [2.1, 0.05, 1.1, -0.8, 0.02]),
];

/// The controllers' nominal drift `(f_u, f_q, f_r)` (`Vehicle::drift_actuated`, the `-M f` of
/// the law) is, without lift and quadratic damping, the plant's actuated accelerations at zero
/// input and disturbance, bit for bit; and both are eq. (2) of the paper written out here:
/// `f_u = (m22 v r - m33 w q - d11 u) / m11`, `f_q = ((m33 - m11) u w - d55 q - rho g GM_L
/// sin(theta)) / m55`, `f_r = ((m11 - m22) u v - d66 r) / m66`. The same on each lane of a
/// SIMD pack (`Vehicle::splat`), and in `f32` (`Vehicle::cast`).
#[test]
fn the_controllers_drift_is_the_plants_and_the_papers_eq_2() {
    let v = distinct_vehicle();
    for (eta, nu) in POINTS {
        let (_, nu_dot) = v.derivatives(&eta, &nu, &[0.0; 3], &[0.0; 5]);
        let f = v.drift_actuated(eta[3], &nu);
        assert_eq!(f, [nu_dot[0], nu_dot[3], nu_dot[4]], "{eta:?} {nu:?}");
        let [u, vv, w, q, r] = nu;
        let paper = [
            (v.m22 * vv * r - v.m33 * w * q - v.d11 * u) / v.m11,
            ((v.m33 - v.m11) * u * w - v.d55 * q - v.rho_g_gml * eta[3].sin()) / v.m55,
            ((v.m11 - v.m22) * u * vv - v.d66 * r) / v.m66,
        ];
        for k in 0..3 {
            assert!(
                (f[k] - paper[k]).abs() <= 1e-13 * (1.0 + paper[k].abs()),
                "{k}: {f:?} {paper:?}"
            );
        }
        // f32: the cast vehicle's drift is the f64 drift to f32 accuracy.
        let v32 = v.cast::<f32>();
        let f32_ = v32.drift_actuated(eta[3] as f32, &nu.map(|x| x as f32));
        for k in 0..3 {
            assert!(
                ((f32_[k] as f64) - f[k]).abs() <= 1e-5 * (1.0 + f[k].abs()),
                "f32 {k}"
            );
        }
    }
    // A pack holding the three points in its first lanes gives each point's bits.
    let vp = v.splat::<PackF64>();
    let lane_of = |i: usize| POINTS[i.min(POINTS.len() - 1)];
    let theta: Vec<f64> = (0..PackF64::LANES).map(|i| lane_of(i).0[3]).collect();
    let nu: [PackF64; 5] = std::array::from_fn(|k| {
        let a: Vec<f64> = (0..PackF64::LANES).map(|i| lane_of(i).1[k]).collect();
        PackF64::from_lanes(&a)
    });
    let fp = vp.drift_actuated(PackF64::from_lanes(&theta), &nu);
    for i in 0..PackF64::LANES {
        let (eta, nu) = lane_of(i);
        let f = v.drift_actuated(eta[3], &nu);
        for k in 0..3 {
            assert_eq!(
                fp[k].lane(i).to_bits(),
                f[k].to_bits(),
                "lane {i} channel {k}"
            );
        }
    }
}

/// `Vehicle::inertia_actuated` is the plant's input gain: a unit of `tau_u`, `tau_q`, `tau_r`
/// adds `1 / m11`, `1 / m55`, `1 / m66` to `u_dot`, `q_dot`, `r_dot` and nothing elsewhere.
#[test]
fn inertia_actuated_is_the_inverse_of_the_plants_input_gain() {
    let v = distinct_vehicle();
    let m = v.inertia_actuated();
    assert_eq!(m, [v.m11, v.m55, v.m66]);
    for (eta, nu) in POINTS {
        let (_, base) = v.derivatives(&eta, &nu, &[0.0; 3], &[0.0; 5]);
        for (j, k) in [(0, 0), (1, 3), (2, 4)] {
            let mut tau = [0.0; 3];
            tau[j] = 2.0;
            let (_, pushed) = v.derivatives(&eta, &nu, &tau, &[0.0; 5]);
            for i in 0..5 {
                if i == k {
                    let gain = (pushed[i] - base[i]) / 2.0;
                    assert!((gain * m[j] - 1.0).abs() < 1e-12, "tau {j}: gain {gain}");
                } else {
                    assert_eq!(pushed[i], base[i], "tau {j} moved nu_dot {i}");
                }
            }
        }
    }
}

/// `Vehicle::has_lift` (which picks the GPU module with the lift terms) is true exactly when one
/// of the eight lift coefficients is not 0, of either sign; the quadratic damping, the restoring
/// moment and the masses do not count.
#[test]
fn has_lift_sees_each_lift_coefficient_and_nothing_else() {
    let lift = [
        "y_uv", "y_ur", "z_uw", "z_uq", "m_uw", "m_uq", "n_uv", "n_ur",
    ];
    let base = distinct_vehicle();
    assert!(!base.has_lift());
    assert!(!base.cast::<f32>().has_lift());
    for (i, name) in VEHICLE_PARAMS.iter().enumerate() {
        for x in [0.5, -0.25] {
            let mut a = base.to_array();
            a[i] += x;
            let v = Vehicle::from_array(a);
            assert_eq!(v.has_lift(), lift.contains(name), "{name} {x}");
            assert_eq!(
                v.cast::<f32>().has_lift(),
                lift.contains(name),
                "{name} {x} f32"
            );
        }
    }
}
