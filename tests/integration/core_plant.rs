//! Open-loop plant checks with closed-form answers, through the full simulator.

use auvmc::control::Law;
use auvmc::model::Disturbance;
use auvmc::scenario::{paper_instance, paper_setup};
use auvmc::sim::{simulate, state, Instance, Setup, Status};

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
