//! The controller's switches `exact_e1`, `mlp` and `nominal_compensation`, numerically: the actual
//! law assembled by hand from docs/model.md section 7 at a chosen point, and what each switch removes
//! or adds.

use auvmc::control::channel::{channel_law, virtual_law, ChannelInput, ChannelOutput, LawFlags};
use auvmc::control::{Barrier, ChannelGains};
use auvmc::scenario::paper_setup;
use auvmc::sim::{simulate, state};

fn sig_sqrt(x: f64) -> f64 {
    x.signum() * x.abs().sqrt()
}

fn gains() -> ChannelGains<f64> {
    let mut g = paper_setup("tblf").controller.effective_gains(2);
    // Large enough that every term shows at the chosen point.
    g.kappa1 = 0.5;
    g.k_lambda1 = 0.2;
    g.k_h1 = 0.3;
    // And not the preset's 1, where `2 b` and `2 / b` agree.
    g.mlp_b = 0.8;
    g
}

fn input(c: f64) -> ChannelInput<f64> {
    ChannelInput {
        z: 0.4,
        beta: 1.0,
        beta_dot: -0.1,
        g: -0.8,
        r: 0.2,
        c,
        // Near alpha_m (about 0.93), so that alpha_c_dot (about 1) lies on the RBF grid and D shows.
        alpha_c: 0.92,
        lambda_hat: 0.7,
        h_hat: 0.5,
        f: 0.25,
        m: 15.0,
    }
}

fn flags(exact_e1: bool, mlp: bool, nominal_compensation: bool) -> LawFlags {
    LawFlags {
        barrier: Barrier::Tan,
        mlp,
        nominal_compensation,
        exact_e1,
    }
}

fn law(f: LawFlags, x: &ChannelInput<f64>) -> ChannelOutput<f64> {
    channel_law(f, &gains(), &paper_setup("tblf").controller.rbf, x)
}

/// `D = |phi|^2 / (2 b)` by the direct sum over the 5 x 5 grid of centres `{-2..2}^2`, width 2.
fn d_direct(c: f64, cd: f64, b: f64) -> f64 {
    let lv = [-2.0, -1.0, 0.0, 1.0, 2.0];
    let mut s = 0.0;
    for a in lv {
        for bb in lv {
            let phi: f64 = (-((c - a) * (c - a) + (cd - bb) * (cd - bb)) / 4.0).exp();
            s += phi * phi;
        }
    }
    s / (2.0 * b)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn the_actual_law_with_every_term_is_assembled_as_written() {
    let g = gains();
    let x = input(0.3);
    for (exact, mlp, nominal) in [
        (false, true, true),
        (true, true, true),
        (false, false, true),
        (false, true, false),
        (true, false, false),
    ] {
        let out = law(flags(exact, mlp, nominal), &x);
        let (alpha, gamma, b) = virtual_law(Barrier::Tan, &g, x.z, x.beta, x.beta_dot, x.g, x.r);
        // alpha = (-k V/Vz - k1 V^(3/4)/Vz - (Vb/Vz) beta_dot - R)/g, Gamma = Vz g.
        let alpha_hand =
            (-g.k * b.v / b.vz - g.k1 * b.v.powf(0.75) / b.vz - b.vb / b.vz * x.beta_dot - x.r)
                / x.g;
        assert!(close(alpha, alpha_hand) && close(gamma, b.vz * x.g));
        let alpha_m = alpha - g.kappa * gamma;
        let alpha_c_dot = (alpha_m - x.alpha_c) / g.kappa;
        let e = x.c - x.alpha_c;
        let e1 = x.alpha_c - alpha;
        let inject = if exact {
            e1.abs().powf(1.5) / e
        } else {
            e1.abs().powf(1.5) * e / (e * e + g.eps * g.eps)
        };
        let d = d_direct(x.c, alpha_c_dot, g.mlp_b);
        assert!(
            d > 1e-3,
            "D {d} at alpha_c_dot {alpha_c_dot}: too small to show"
        );
        let mut u = -g.kc * e - g.kc1 * sig_sqrt(e) - g.kappa1 * inject + alpha_c_dot - gamma;
        if nominal {
            u -= x.f;
        }
        if mlp {
            u -= x.lambda_hat * d * e + (e / g.l).tanh() * x.h_hat;
        }
        let what = format!("exact_e1 {exact}, mlp {mlp}, nominal {nominal}");
        assert!(
            close(out.tau, x.m * u),
            "{what}: tau {} vs {}",
            out.tau,
            x.m * u
        );
        assert!(
            close(out.alpha_c_dot, alpha_c_dot) && close(out.e, e) && close(out.e1, e1),
            "{what}"
        );
        if mlp {
            assert!(close(out.d_mlp, d), "{what}: D {} vs {d}", out.d_mlp);
            let lam = d * e * e - g.k_lambda * x.lambda_hat - g.k_lambda1 * sig_sqrt(x.lambda_hat);
            let h = e * (e / g.l).tanh() - g.k_h * x.h_hat - g.k_h1 * sig_sqrt(x.h_hat);
            assert!(close(out.lambda_dot, lam) && close(out.h_dot, h), "{what}");
        } else {
            assert_eq!(
                (out.d_mlp, out.lambda_dot, out.h_dot),
                (0.0, 0.0, 0.0),
                "{what}"
            );
        }
    }
}

#[test]
fn each_switch_removes_exactly_its_term() {
    let g = gains();
    let x = input(0.3);
    let all = law(flags(false, true, true), &x);
    // nominal_compensation: the term -M f.
    let no_f = law(flags(false, true, false), &x);
    assert!(close(no_f.tau - all.tau, x.m * x.f));
    // mlp: the terms -M (lambda_hat D e + tanh(e/l) h_hat); the estimates stand still.
    let no_mlp = law(flags(false, false, true), &x);
    let e = all.e;
    let d = d_direct(x.c, all.alpha_c_dot, g.mlp_b);
    assert!(close(
        no_mlp.tau - all.tau,
        x.m * (x.lambda_hat * d * e + (e / g.l).tanh() * x.h_hat)
    ));
    let moved = ChannelInput {
        lambda_hat: 3.0,
        h_hat: -2.0,
        ..x
    };
    assert_eq!(
        law(flags(false, false, true), &moved).tau,
        no_mlp.tau,
        "mlp off ignores the estimates"
    );
    assert_ne!(law(flags(false, true, true), &moved).tau, all.tau);
    // exact_e1: |e1|^(3/2)/e instead of |e1|^(3/2) e/(e^2 + eps^2); equal to 1e-6 relative where
    // e^2 >> eps^2 ...
    let exact = law(flags(true, true, true), &x);
    let e1_32 = all.e1.abs().powf(1.5);
    let diff = -x.m * g.kappa1 * (e1_32 / e - e1_32 * e / (e * e + g.eps * g.eps));
    assert!(close(exact.tau - all.tau, diff));
    assert!((exact.tau - all.tau).abs() < 1e-4 * all.tau.abs());
    // ... singular at e = 0 where the regularised form is 0.
    let at_zero = input(x.alpha_c);
    assert!(!law(flags(true, true, true), &at_zero).tau.is_finite());
    let reg = law(flags(false, true, true), &at_zero);
    assert!(reg.tau.is_finite() && reg.e == 0.0);
    // Near e = 0 the two part ways: e = eps/10 gives a factor (e^2 + eps^2)/e^2 = 101.
    let near = input(x.alpha_c + g.eps / 10.0);
    let t_exact = law(flags(true, true, true), &near).tau;
    let t_reg = law(flags(false, true, true), &near).tau;
    let no_inject = {
        let mut g0 = g;
        g0.kappa1 = 0.0;
        channel_law(
            flags(false, true, true),
            &g0,
            &paper_setup("tblf").controller.rbf,
            &near,
        )
        .tau
    };
    let ratio = (t_exact - no_inject) / (t_reg - no_inject);
    assert!((ratio - 101.0).abs() < 1e-6, "{ratio}");
}

/// Through the simulator: with `mlp = false` the estimates never leave their start, with it they
/// do; `nominal_compensation = false` changes the run.
#[test]
fn switches_act_in_the_closed_loop() {
    let base = {
        let mut s = paper_setup("tblf");
        s.steps = 300;
        s
    };
    let inst = auvmc::scenario::paper_instance();
    let mut no_mlp = base;
    no_mlp.controller.mlp = false;
    let rows = simulate(&no_mlp, &inst, Some(10)).1.unwrap();
    for r in &rows {
        for j in 0..3 {
            assert_eq!(r.state[state::LAMBDA + j], 0.0);
            assert_eq!(r.state[state::H_HAT + j], 0.0);
        }
    }
    let rows = simulate(&base, &inst, Some(10)).1.unwrap();
    let last = rows.last().unwrap();
    assert!(
        (0..3).all(|j| last.state[state::LAMBDA + j] > 0.0 && last.state[state::H_HAT + j] > 0.0)
    );
    let mut no_f = base;
    no_f.controller.nominal_compensation = false;
    let a = simulate(&no_f, &inst, Some(10)).1.unwrap();
    let d = (a.last().unwrap().tau[0] - last.tau[0]).abs();
    assert!(d > 1e-3, "tau_u moved by {d}");
}

/// The presets and their gains as docs/model.md section 8 prints them (both tables read from the
/// document): each closed-loop preset's barrier and finite-time switch, `mlp` and the nominal
/// compensation on, the gains per channel, and what `effective_gains` leaves of the finite-time
/// gains; every preset of `PRESETS` in the table and an unknown name refused.
#[test]
fn presets_are_the_documented_tables() {
    use auvmc::control::{presets, Law};
    let doc =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/model.md")).unwrap();
    let rows = |header: &str| -> Vec<Vec<String>> {
        let start = doc
            .find(header)
            .unwrap_or_else(|| panic!("{header} in docs/model.md"));
        doc[start..]
            .lines()
            .skip(2)
            .take_while(|l| l.starts_with('|'))
            .map(|l| {
                l.trim_matches('|')
                    .split('|')
                    .map(|c| c.trim().trim_matches('`').to_string())
                    .collect()
            })
            .collect()
    };
    let nominal = paper_setup("tblf").controller.nominal;
    let table = rows("| preset | barrier | finite-time terms |");
    assert_eq!(
        table.iter().map(|r| r[0].as_str()).collect::<Vec<_>>(),
        presets::PRESETS.iter().map(|p| p.0).collect::<Vec<_>>()
    );
    let gain_rows = rows("| gain | field |");
    for r in &table {
        let c = presets::preset(&r[0], nominal).unwrap_or_else(|| panic!("preset {}", r[0]));
        if r[0] == "open_loop" {
            assert_eq!(c.law, Law::OpenLoop { tau: [0.0; 3] });
            continue;
        }
        if r[0] == "los_pid" {
            assert!(matches!(c.law, Law::LosPid(_)), "{:?}", c.law);
            continue;
        }
        assert_eq!(c.law, Law::Pattern, "{}", r[0]);
        let barrier = match r[1].as_str() {
            "tan" => Barrier::Tan,
            "log" => Barrier::Log,
            "quadratic" => Barrier::Quadratic,
            other => panic!("barrier {other}"),
        };
        let ft = r[2] == "on";
        assert_eq!((c.barrier, c.finite_time), (barrier, ft), "{}", r[0]);
        assert!(c.mlp && c.nominal_compensation && !c.exact_e1, "{}", r[0]);
        for ch in 0..3 {
            let g = c.effective_gains(ch);
            let mut checked = 0;
            for gr in &gain_rows {
                for field in gr[1].split(',').map(|f| f.trim().trim_matches('`')) {
                    let got = match field {
                        "k" => g.k,
                        "k1" => g.k1,
                        "kc" => g.kc,
                        "kc1" => g.kc1,
                        "kappa" => g.kappa,
                        "k_lambda" => g.k_lambda,
                        "k_h" => g.k_h,
                        "kappa1" => g.kappa1,
                        "k_lambda1" => g.k_lambda1,
                        "k_h1" => g.k_h1,
                        "l" => g.l,
                        "mlp_b" => g.mlp_b,
                        "eps" => g.eps,
                        "lambda0" => g.lambda0,
                        "h0" => g.h0,
                        _ => continue,
                    };
                    let text = gr[2].replace("$10^{-3}$", "0.001");
                    let values: Vec<f64> =
                        text.split('/').map(|v| v.trim().parse().unwrap()).collect();
                    let doc_value = values[if values.len() == 3 { ch } else { 0 }];
                    let finite_time_gain =
                        ["k1", "kc1", "kappa1", "k_lambda1", "k_h1"].contains(&field);
                    let want = if finite_time_gain && !ft {
                        0.0
                    } else {
                        doc_value
                    };
                    assert_eq!(got, want, "{}, channel {ch}, {field}", r[0]);
                    checked += 1;
                }
            }
            assert_eq!(checked, 15, "every gain of ChannelGains in the table");
        }
    }
    assert!(presets::preset("tblf2", nominal).is_none());
}

/// The controller's states at t = 0 (docs/model.md section 7): the DSC filter starts on its input,
/// `alpha_c(0) = alpha_m(0)`, so `alpha_c'(0) = 0` (the law at the start, through `law_at`, is the
/// independent path), and each channel's estimates at its own `lambda0`, `h0` (all different here:
/// the preset's are all 0, where a state written to the wrong slot cannot show).
#[test]
fn the_controller_starts_on_its_filter_input_with_each_channels_initial_estimates() {
    use auvmc::model::Attitude;
    use auvmc::scenario::paper_instance;
    use auvmc::sim::{initial_state, law_at, TimeTerms};
    let mut s = paper_setup("tblf");
    let (lambda0, h0) = ([0.1, 1.1, 2.1], [-0.3, -1.3, -2.3]);
    for (j, ch) in s.controller.channels.iter_mut().enumerate() {
        (ch.lambda0, ch.h0) = (lambda0[j], h0[j]);
    }
    let inst = paper_instance();
    let x = initial_state(&s, &inst);
    let (eta, nu) = (state::eta(&x), state::nu(&x));
    assert_eq!((eta, nu), (inst.eta0, inst.nu0));
    let tt = TimeTerms::at(&s, &inst.disturbance, 0.0);
    let law = law_at(
        &s,
        &inst.sea,
        &inst.law_draw,
        &tt,
        &Attitude::of(eta[3], eta[4]),
        &eta,
        &nu,
        &x,
    );
    let ch = law.channels.expect("the pattern law's channels");
    for j in 0..3 {
        assert_eq!(x[state::LAMBDA + j], lambda0[j], "lambda_hat_{j}(0)");
        assert_eq!(x[state::H_HAT + j], h0[j], "h_hat_{j}(0)");
        let a = x[state::ALPHA_C + j];
        assert!(
            close(a, ch[j].alpha_m),
            "alpha_c_{j}(0) {a} vs {}",
            ch[j].alpha_m
        );
        let kappa = s.controller.effective_gains(j).kappa;
        assert!(ch[j].alpha_c_dot.abs() < 1e-9 * (1.0 + a.abs()) / kappa);
    }
}
