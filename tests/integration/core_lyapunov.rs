//! For each barrier, the Lyapunov identity `Vdot = -k V - k1 V^(3/4) + Gamma (e + e1)` of the
//! virtual law at random states, with `Vdot` a central finite difference of `V(z(t), beta(t))`
//! along the closed loop; and no NaN at `z = 0`.

use crate::common::Points;
use auvmc::control::channel::{channel_law, ChannelInput, LawFlags};
use auvmc::control::Barrier;
use auvmc::model::{tracking_errors, Convention};
use auvmc::scenario::{paper_instance, paper_setup};
use auvmc::sim::{dynamics, state, State};

#[test]
fn lyapunov_identity_holds_for_every_barrier_and_convention() {
    let mut pts = Points(7);
    for (preset, barrier) in [
        ("tblf", Barrier::Tan),
        ("log_blf", Barrier::Log),
        ("ft_quadratic", Barrier::Quadratic),
    ] {
        for conv in [Convention::Paper, Convention::Mirrored] {
            let mut setup = paper_setup(preset);
            setup.convention = conv;
            assert_eq!(setup.controller.barrier, barrier);
            let inst = paper_instance();
            let mut checked = 0;
            while checked < 200 {
                let t = pts.uniform(0.0, 30.0);
                let (pd, _) = setup.reference.eval(t);
                let mut x = State::<f64>::zeros();
                for i in 0..3 {
                    x[i] = pd[i] + pts.uniform(-4.0, 4.0);
                }
                x[3] = pts.uniform(-0.8, 0.8);
                x[4] = pts.uniform(-3.0, 3.0);
                for i in 5..state::N {
                    x[i] = pts.uniform(-1.0, 1.0);
                }
                let ev = dynamics(&setup, &inst.vehicle, &inst.disturbance, &[0.0; 5], t, &x);
                let z = ev.errors.channels();
                if ev.errors.rho_e < 0.5
                    || (0..3).any(|j| z[j].abs() > 0.9 * ev.beta[j])
                    || ev.errors.theta_e.abs() > 1.2
                {
                    continue;
                }
                let outs = ev.channels.expect("closed-loop controller");
                let h = 1e-6;
                let v_at = |s: f64, j: usize| {
                    let xs = x + ev.dx * s;
                    let eta = state::eta(&xs);
                    let (pds, _) = setup.reference.eval(t + s);
                    let zs = tracking_errors(&eta, &pds, conv).channels()[j];
                    let (bs, _) = setup.funnels.channels[j].eval(t + s);
                    barrier.eval(zs, bs).v
                };
                for (j, o) in outs.iter().enumerate() {
                    let g = setup.controller.effective_gains(j);
                    let v = o.barrier.v;
                    let vdot_fd = (v_at(h, j) - v_at(-h, j)) / (2.0 * h);
                    let vdot = -g.k * v - g.k1 * v.powf(0.75) + o.gamma * (o.e + o.e1);
                    assert!(
                        (vdot_fd - vdot).abs() < 1e-5 * (1.0 + vdot.abs()),
                        "{preset} {conv:?} channel {j} at t={t}: finite difference {vdot_fd} vs identity {vdot}"
                    );
                }
                checked += 1;
            }
        }
    }
}

#[test]
fn channel_law_is_finite_at_zero_error() {
    let setup = paper_setup("tblf");
    for barrier in [Barrier::Tan, Barrier::Log, Barrier::Quadratic] {
        let flags = LawFlags {
            barrier,
            mlp: true,
            nominal_compensation: true,
            exact_e1: false,
        };
        let gains = setup.controller.effective_gains(1);
        for &(c, alpha_c) in &[(0.0, 0.0), (0.3, 0.3), (0.1, -0.2)] {
            let input = ChannelInput {
                z: 0.0f64,
                beta: 0.5,
                beta_dot: -0.2,
                g: 0.9,
                r: 0.1,
                c,
                alpha_c,
                lambda_hat: 0.0,
                h_hat: 0.0,
                f: 0.0,
                m: 22.5,
            };
            let o = channel_law(flags, &gains, &setup.controller.rbf, &input);
            for x in [
                o.alpha,
                o.alpha_m,
                o.alpha_c_dot,
                o.gamma,
                o.tau,
                o.lambda_dot,
                o.h_dot,
            ] {
                assert!(x.is_finite(), "{barrier:?}: {o:?}");
            }
            assert_eq!(o.gamma, 0.0);
            let o32 = channel_law(
                flags,
                &gains.cast::<f32>(),
                &setup.controller.rbf.cast::<f32>(),
                &ChannelInput {
                    z: 0.0f32,
                    beta: 0.5,
                    beta_dot: -0.2,
                    g: 0.9,
                    r: 0.1,
                    c: c as f32,
                    alpha_c: alpha_c as f32,
                    lambda_hat: 0.0,
                    h_hat: 0.0,
                    f: 0.0,
                    m: 22.5,
                },
            );
            assert!(o32.tau.is_finite() && o32.alpha.is_finite());
        }
    }
}
