use super::eval::{root, run};
use super::inputs::{slot, MAX_PARAMS, MAX_STATES, N_INPUTS};
use super::ir::Op;
use super::*;
use crate::real::lanes::{PackF32, PackF64};
use crate::Num;

fn ok(src: &str) -> Law {
    compile(src, "t.law").unwrap_or_else(|e| panic!("{e}"))
}

/// The one error of `src`, as printed.
fn err(src: &str) -> String {
    let e = compile(src, "t.law").expect_err("a bad law");
    e.to_string()
}

const OUTS: &str = "out tau_u = 0\nout tau_q = 0\nout tau_r = 0\n";

fn inputs_f64(f: impl Fn(usize) -> f64) -> Vec<f64> {
    (0..N_INPUTS).map(f).collect()
}

/// Main-tape roots of `law` at `inputs`, `params` (defaults if empty) and `states`.
fn eval_main(law: &Law, inputs: &[f64], states: &[f64]) -> Vec<f64> {
    let params: Vec<f64> = law.params.iter().map(|p| p.default).collect();
    let mut regs = Vec::new();
    run(&law.main, inputs, &params, states, &mut regs);
    (0..law.main.roots.len())
        .map(|k| root(&law.main, &regs, k))
        .collect()
}

#[test]
fn a_pd_law_with_a_state_evaluates_as_written() {
    // Lets in any order, a state with both updates, a parameter, comments.
    let law = ok("# PD on the heading
param kp = 2.0 in [0, 50]
param kd = 0.5 in [0, 10]
out tau_r = kp * e_psi - kd * r + i
let e_psi = psi_d - psi   # error
let psi_d = atan2(y_d - y, x_d - x)
state i = 0.25 * t
der i = e_psi
on_sample i = i + dt * e_psi
out tau_u = 10
out tau_q = -kp * theta
");
    assert_eq!(law.params.len(), 2);
    assert_eq!(law.states.len(), 1);
    let inp = inputs_f64(|k| 0.1 * k as f64 + 0.3);
    let st = [0.7];
    let v = eval_main(&law, &inp, &st);
    let psi_d = (inp[slot::y_d] - inp[slot::y]).atan2(inp[slot::x_d] - inp[slot::x]);
    let e = psi_d - inp[slot::psi];
    assert_eq!(v[0], 10.0);
    assert_eq!(v[1], -2.0 * inp[slot::theta]);
    let want_r = 2.0 * e - 0.5 * inp[slot::r] + 0.7;
    assert!(
        (v[2] - want_r).abs() <= 1e-15 * want_r.abs().max(1.0),
        "{} {want_r}",
        v[2]
    );
    let s = &law.states[0];
    let der = v[s.der.unwrap()];
    assert!((der - e).abs() < 1e-15);
    let upd = v[s.on_sample.unwrap()];
    assert!((upd - (0.7 + inp[slot::dt] * e)).abs() < 1e-14);
    // The initial value reads the inputs at t = 0.
    let mut regs = Vec::new();
    run(&law.init, &inp, &[2.0, 0.5], &[], &mut regs);
    assert_eq!(root(&law.init, &regs, 0), 0.25 * inp[slot::t]);
}

#[test]
fn sums_unroll_and_constants_fold() {
    let law = ok("let a = sum(i in 0..5, i^2)\nlet b = sum(k in -1..2, u * k)\nout tau_u = a + b\nout tau_q = a\nout tau_r = 0\n");
    // a folds to 30; b is (u*-1 + u*0) + u*1.
    let ops = &law.main.tape.ops;
    assert!(ops.contains(&Op::Const(30.0)), "{ops:?}");
    let inp = inputs_f64(|k| if k == slot::u { 1.5 } else { 0.0 });
    let v = eval_main(&law, &inp, &[]);
    assert_eq!(v[0], 30.0 + (-1.5 + 0.0) + 1.5);
    assert_eq!(v[1], 30.0);
    // A nested sum sees both indices.
    let law = ok("let s = sum(i in 0..3, sum(j in 0..4, i * j))\nout tau_u = s\nout tau_q = 0\nout tau_r = 0\n");
    assert_eq!(eval_main(&law, &inputs_f64(|_| 0.0), &[])[0], 3.0 * 6.0);
}

#[test]
fn functions_and_conditions_match_their_definitions() {
    let law = ok("
let a = u
let b = v
out tau_u = sin(a) + 10 * cos(b) + 100 * tan(a) + 1000 * atan2(a, b)
out tau_q = select(a < b && !(a == b) || a > 3, sqrt(abs(b)), exp(a)) + ln(abs(a)) + sign(b) * 7 + min(a, b) - max(a, b)
out tau_r = clamp(a, -0.5, 0.25) + tanh(b) + pow(abs(b), 1.5) + a^3 + select(a >= b, 1, 2) + select(a <= b, 3, 4) + select(a != b, 5, 6)
");
    for &(a, b) in &[(0.3f64, -1.2f64), (-0.7, 0.4), (2.0, 2.0), (3.5, 1.0)] {
        let inp = inputs_f64(|k| match k {
            k if k == slot::u => a,
            k if k == slot::v => b,
            _ => 0.0,
        });
        let v = eval_main(&law, &inp, &[]);
        let w0 = a.sin() + 10.0 * b.cos() + 100.0 * a.tan() + 1000.0 * a.atan2(b);
        let cond = (a < b && a != b) || a > 3.0;
        let w1 = if cond { b.abs().sqrt() } else { a.exp() }
            + a.abs().ln()
            + b.signum() * 7.0
            + a.min(b)
            - a.max(b);
        let w2 = a.clamp(-0.5, 0.25)
            + b.tanh()
            + b.abs().powf(1.5)
            + a * a * a
            + if a >= b { 1.0 } else { 2.0 }
            + if a <= b { 3.0 } else { 4.0 }
            + if a != b { 5.0 } else { 6.0 };
        for (g, w) in v.iter().zip([w0, w1, w2]) {
            assert!(
                (g - w).abs() <= 1e-13 * w.abs().max(1.0),
                "({a}, {b}): {g} vs {w}"
            );
        }
    }
}

/// A pack gives, lane by lane, the bits of the scalar evaluation (f64 and f32).
#[test]
fn packs_give_the_scalar_bits_lane_by_lane() {
    let law = ok("param k = 1.5 in [0, 3]
let e = x_d - x
out tau_u = k * e + sum(i in 0..5, exp(-(u - (i - 2))^2 / 4)) + select(e > 0, sqrt(e), -tanh(e))
out tau_q = atan2(z_e, y_e) * pow(abs(w) + 1, 0.7) / (1 + s)
out tau_r = ln(1 + abs(r)) * sign(q) + clamp(s, -1, 1) + tan(psi)
state s = rho_e
der s = -k * s
");
    fn check<L: Num>(law: &Law) {
        let n = L::LANES;
        let lane_in = |lane: usize, k: usize| {
            let x = ((k * 7 + lane * 13) % 23) as f64 / 5.0 - 2.2;
            <L::Scalar as crate::Real>::from_f64(x)
        };
        let inputs: Vec<L> = (0..N_INPUTS)
            .map(|k| crate::real::lanes::from_fn::<L>(|lane| lane_in(lane, k)))
            .collect();
        let params = [crate::real::lanes::from_fn::<L>(|lane| {
            <L::Scalar as crate::Real>::from_f64(0.5 + lane as f64 * 0.1)
        })];
        let states = [crate::real::lanes::from_fn::<L>(|lane| {
            <L::Scalar as crate::Real>::from_f64(lane as f64 - 1.5)
        })];
        let mut regs = Vec::new();
        run(&law.main, &inputs, &params, &states, &mut regs);
        for lane in 0..n {
            let si: Vec<L::Scalar> = inputs.iter().map(|x| x.lane(lane)).collect();
            let mut sr = Vec::new();
            run(
                &law.main,
                &si,
                &[params[0].lane(lane)],
                &[states[0].lane(lane)],
                &mut sr,
            );
            for k in 0..law.main.roots.len() {
                let p = root(&law.main, &regs, k).lane(lane);
                let s = root(&law.main, &sr, k);
                assert!(
                    p == s || (p != p && s != s),
                    "lane {lane} root {k}: {p:?} vs {s:?}"
                );
            }
        }
    }
    check::<PackF64>(&law);
    check::<PackF32>(&law);
}

#[test]
fn syntax_errors_give_line_column_and_a_hint() {
    let e = err("param k = 1 in [0, 2]\nlet a = (u + 2\nout tau_u = a\n");
    assert!(e.starts_with("t.law:"), "{e}");
    assert!(e.contains("expected `)`"), "{e}");
    let e = err("let a = u +* 2\n");
    assert!(
        e.contains("t.law:1:12: expected an expression, found `*`"),
        "{e}"
    );
    let e = err("let a = u;\n");
    assert!(
        e.contains("t.law:1:10: unexpected character `;`") && e.contains("hint"),
        "{e}"
    );
    let e = err("lett a = 1\n");
    assert!(
        e.contains("t.law:1:1: `lett` does not start a statement")
            && e.contains("did you mean `let`?"),
        "{e}"
    );
    let e = err("let a = u v\n");
    assert!(
        e.contains("t.law:1:11: expected the end of the statement"),
        "{e}"
    );
    let e = err("let a = 1 < u < 2\n");
    assert!(e.contains("comparisons do not chain"), "{e}");
    let e = err("param k = 1\n");
    assert!(
        e.contains("t.law:2:1: expected `in [LO, HI]`")
            || e.contains("t.law:1:12: expected `in [LO, HI]`"),
        "{e}"
    );
    // A line that ends with an operator goes on; a parenthesis spans lines.
    ok("let a = u +\n  2\nlet b = (u\n * 3)\nout tau_u = a + b\nout tau_q = 0\nout tau_r = 0\n");
}

#[test]
fn unknown_names_and_functions_get_did_you_mean() {
    let e = err(&format!("let a = thetta + 1\n{OUTS}"));
    assert!(
        e.contains("t.law:1:9: unknown name `thetta`") && e.contains("did you mean `theta`?"),
        "{e}"
    );
    let e = err(&format!(
        "param gain = 1 in [0, 2]\nlet a = gian * u\n{OUTS}"
    ));
    assert!(
        e.contains("t.law:2:9: unknown name `gian`") && e.contains("did you mean `gain`?"),
        "{e}"
    );
    let e = err(&format!("let a = sqr(u)\n{OUTS}"));
    assert!(
        e.contains("t.law:1:9: unknown function `sqr`") && e.contains("did you mean `sqrt`?"),
        "{e}"
    );
    let e = err("out tau_u = 0\nout tau_q = 0\nout tau_rr = 0\n");
    assert!(
        e.contains("t.law:3:5: `tau_rr` is not an output") && e.contains("did you mean `tau_r`?"),
        "{e}"
    );
}

#[test]
fn assignments_to_inputs_are_refused() {
    let e = err(&format!("let u = 1\n{OUTS}"));
    assert!(
        e.contains("t.law:1:5: `u` is an input and cannot be assigned") && e.contains("read-only"),
        "{e}"
    );
    let e = err(&format!("der theta = 1\n{OUTS}"));
    assert!(
        e.contains("t.law:1:5: `theta` is an input and cannot be assigned"),
        "{e}"
    );
    let e = err(&format!("param sin = 1 in [0, 2]\n{OUTS}"));
    assert!(e.contains("`sin` is a built-in name"), "{e}");
    let e = err(&format!("let a = 1\nlet a = 2\n{OUTS}"));
    assert!(
        e.contains("t.law:2:5: `a` is already a let (line 1)"),
        "{e}"
    );
}

#[test]
fn outputs_must_be_set_once_each() {
    let e = err("out tau_u = 0\nout tau_q = 0\n");
    assert!(
        e.contains("output `tau_r` is missing") && e.contains("out tau_r = 0"),
        "{e}"
    );
    assert!(e.starts_with("t.law:2:"), "{e}");
    let e = err(&format!("{OUTS}out tau_q = 1\n"));
    assert!(
        e.contains("t.law:4:5: output `tau_q` is set twice (first on line 2)"),
        "{e}"
    );
}

#[test]
fn states_need_an_initial_value_and_an_update() {
    let e = err(&format!("der x_i = u\n{OUTS}"));
    assert!(
        e.contains("t.law:1:5: state `x_i` has no initial value")
            && e.contains("state x_i = VALUE"),
        "{e}"
    );
    let e = err(&format!("state s = 0\n{OUTS}"));
    assert!(e.contains("t.law:1:7: state `s` is never updated"), "{e}");
    let e = err(&format!("let a = 1\ndder a = 2\n{OUTS}"));
    assert!(e.contains("did you mean `der`?"), "{e}");
    let e = err(&format!("let a = 1\non_sample a = 2\n{OUTS}"));
    assert!(e.contains("t.law:2:11: `a` is a let, not a state"), "{e}");
    let e = err(&format!("state s = 0\nder s = 1\nder s = 2\n{OUTS}"));
    assert!(e.contains("t.law:3:5: a second `der s`"), "{e}");
    // An initial value may read lets that read no state, never a state.
    ok(&format!(
        "let a = 2 * rho_e\nstate s = a\nder s = -s\n{OUTS}"
    ));
    let e = err(&format!("let a = 2 * s\nstate s = a\nder s = -s\n{OUTS}"));
    assert!(
        e.contains(
            "t.law:2:11: the initial value of state `s` reads let `a`, which reads state `s`"
        ),
        "{e}"
    );
    let e = err(&format!(
        "state s = 1\nstate s2 = s\nder s = -s\nder s2 = s\n{OUTS}"
    ));
    assert!(
        e.contains("t.law:2:12: the initial value of state `s2` reads state `s`"),
        "{e}"
    );
    let many: String = (0..10)
        .map(|i| format!("state s{i} = 0\nder s{i} = 0\n"))
        .collect();
    let e = err(&format!("{many}{OUTS}"));
    assert!(e.contains("more than 9 states"), "{e}");
}

#[test]
fn cyclic_lets_are_refused() {
    let e = err(&format!("let a = b + 1\nlet b = c * 2\nlet c = a\n{OUTS}"));
    assert!(
        e.contains("the lets a -> b -> c -> a read each other in a cycle") && e.contains("state"),
        "{e}"
    );
    assert!(e.starts_with("t.law:1:5:"), "{e}");
    let e = err(&format!("let a = a\n{OUTS}"));
    assert!(
        e.contains("the lets a -> a read each other in a cycle"),
        "{e}"
    );
}

#[test]
fn arguments_and_types_are_checked() {
    let e = err(&format!("let a = atan2(u)\n{OUTS}"));
    assert!(
        e.contains("t.law:1:9: `atan2` takes 2 arguments, given 1") && e.contains("atan2(Y, X)"),
        "{e}"
    );
    let e = err(&format!("let a = clamp(u, 1)\n{OUTS}"));
    assert!(e.contains("`clamp` takes 3 arguments, given 2"), "{e}");
    let e = err(&format!("let a = select(u, 1, 2)\n{OUTS}"));
    assert!(
        e.contains("t.law:1:16: a number where `select` needs a condition") && e.contains("x > 0"),
        "{e}"
    );
    let e = err(&format!("let a = u && v > 0\n{OUTS}"));
    assert!(
        e.contains("t.law:1:9: a number where `&&` needs a condition"),
        "{e}"
    );
    let e = err(&format!("let a = (u > 0) + 1\n{OUTS}"));
    assert!(e.contains("a condition where `+` needs a number"), "{e}");
    let e = err("let c = u > 0\nout tau_u = c\nout tau_q = 0\nout tau_r = 0\n");
    assert!(
        e.contains("t.law:2:13: a condition where an output needs a number"),
        "{e}"
    );
    let e = err(&format!("let a = select(u > 0, 1, v > 0)\n{OUTS}"));
    assert!(e.contains("the two choices of `select` differ"), "{e}");
    let e = err(&format!("let a = sum(i in 3..3, u)\n{OUTS}"));
    assert!(e.contains("the range 3..3 of the sum is empty"), "{e}");
    let e = err(&format!("let a = sum(u in 0..3, u)\n{OUTS}"));
    assert!(e.contains("the sum's index `u` hides another name"), "{e}");
    let e = err(&format!("let a = sum(i in 0..2.5, u)\n{OUTS}"));
    assert!(e.contains("(a whole number)"), "{e}");
    // A condition held in a let, and select between conditions, are fine.
    ok("let c = u > 0\nlet d = select(c, v > 0, w > 0)\nout tau_u = select(c && d, 1, 0)\nout tau_q = 0\nout tau_r = 0\n");
}

#[test]
fn parameters_must_lie_in_their_range() {
    let e = err(&format!("param k = 60 in [0, 50]\n{OUTS}"));
    assert!(
        e.contains("t.law:1:7: the default 60 of `k` is outside its range [0, 50]"),
        "{e}"
    );
    let e = err(&format!("param k = 1 in [2, 0]\n{OUTS}"));
    assert!(e.contains("the range of `k` is empty"), "{e}");
    let law = ok(&format!(
        "param k = 1 in [-inf, inf]\nparam m = -2.5e-1 in [-1, 0]\n{OUTS}"
    ));
    assert_eq!(law.params[0].lo, f64::NEG_INFINITY);
    assert_eq!(law.params[1].default, -0.25);
}

#[test]
fn a_missing_file_is_an_error_not_a_panic() {
    let e = load(std::path::Path::new("/nonexistent/x.law"), "laws/x.law").expect_err("no file");
    let s = e.to_string();
    assert!(
        s.starts_with("laws/x.law:1:1: cannot read the law file")
            && s.contains("relative to the study file"),
        "{s}"
    );
}

#[test]
fn several_problems_are_reported_in_file_order() {
    let e = compile(
        "let a = uu\nlet b = vv\nout tau_u = a\nout tau_q = b\nout tau_r = 0\n",
        "t.law",
    )
    .expect_err("bad");
    assert_eq!(e.errors.len(), 2);
    assert_eq!(e.errors[0].span, Span { line: 1, col: 9 });
    assert_eq!(e.errors[1].span, Span { line: 2, col: 9 });
}

#[test]
fn breach_conditions_name_a_channel_once() {
    let law = ok(&format!("breach psi = !(abs(psi_e / beta_r) < 1)\n{OUTS}"));
    assert_eq!(law.breach, [None, None, Some(3)]);
    assert!(law.has_barrier());
    // |psi_e| / beta_r = 0.9 inside, 1.5 past the bound (the condition is 1 there).
    for (psi_e, want) in [(0.9, 0.0), (1.5, 1.0), (-1.0, 1.0)] {
        let inp = inputs_f64(|k| if k == slot::psi_e { psi_e } else { 1.0 });
        assert_eq!(eval_main(&law, &inp, &[])[3], want, "{psi_e}");
    }
    let e = err(&format!("breach rhoo = rho_e > beta_u\n{OUTS}"));
    assert!(
        e.contains("t.law:1:8: `rhoo` is not a channel") && e.contains("did you mean `rho`?"),
        "{e}"
    );
    let e = err(&format!("breach rho = rho_e - beta_u\n{OUTS}"));
    assert!(
        e.contains("t.law:1:14: a number where a breach needs a condition"),
        "{e}"
    );
    let e = err(&format!(
        "breach rho = rho_e > beta_u\nbreach rho = u > 1\n{OUTS}"
    ));
    assert!(e.contains("t.law:2:8: a second `breach rho`"), "{e}");
}

/// The reference the fast evaluator must equal: the tape in order, one register per operation,
/// no slots, no fusion.
fn naive<L: Num>(prog: &ir::Program, inputs: &[L], params: &[L], states: &[L]) -> Vec<L> {
    use ir::{Bin, Un};
    let t = |m: L::Mask| L::select(m, L::one(), L::zero());
    let mut r: Vec<L> = Vec::with_capacity(prog.tape.ops.len());
    for op in &prog.tape.ops {
        let v = match *op {
            Op::Const(x) => L::c(x),
            Op::Input(k) => inputs[k as usize],
            Op::Param(k) => params[k as usize],
            Op::State(k) => states[k as usize],
            Op::Un(u, a) => {
                let a = r[a as usize];
                match u {
                    Un::Neg => -a,
                    Un::Abs => a.abs(),
                    Un::Sqrt => a.sqrt(),
                    Un::Exp => a.exp(),
                    Un::Ln => a.ln(),
                    Un::Sin => a.sin(),
                    Un::Cos => a.cos(),
                    Un::Tan => {
                        let (s, c) = a.sin_cos();
                        s / c
                    }
                    Un::Tanh => a.tanh(),
                    Un::Sign => a.sign(),
                    Un::Not => t(a.eq_mask(L::zero())),
                }
            }
            Op::Bin(b, x, y) => {
                let (x, y) = (r[x as usize], r[y as usize]);
                match b {
                    Bin::Add => x + y,
                    Bin::Sub => x - y,
                    Bin::Mul => x * y,
                    Bin::Div => x / y,
                    Bin::Min => L::select(y.lt(x), y, x),
                    Bin::Max => L::select(x.lt(y), y, x),
                    Bin::Atan2 => x.atan2(y),
                    Bin::Pow => (y * x.ln()).exp(),
                    Bin::Lt => t(x.lt(y)),
                    Bin::Le => t(x.lt(y) | x.eq_mask(y)),
                    Bin::Gt => t(x.gt(y)),
                    Bin::Ge => t(x.gt(y) | x.eq_mask(y)),
                    Bin::Eq => t(x.eq_mask(y)),
                    Bin::Ne => t(!x.eq_mask(y)),
                    Bin::And => {
                        L::select(x.eq_mask(L::zero()), L::zero(), t(!y.eq_mask(L::zero())))
                    }
                    Bin::Or => L::select(x.eq_mask(L::zero()), t(!y.eq_mask(L::zero())), L::one()),
                }
            }
            Op::Select(c, a, b) => L::select(
                r[c as usize].eq_mask(L::zero()),
                r[b as usize],
                r[a as usize],
            ),
        };
        r.push(v);
    }
    prog.roots.iter().map(|&k| r[k as usize]).collect()
}

/// The CPU evaluator (slots reused once a value is dead, leaves read in place, fused
/// arithmetic) gives the naive tape interpreter's bits, root by root, for the shipped laws'
/// main and init tapes at 200 random points each, in f64 and f32. Slots really are reused:
/// tblf.law's 550 operations run in far fewer slots, and fusion removes instructions.
#[test]
fn the_evaluator_gives_the_naive_tapes_bits() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/studies/laws");
    // xorshift64*, seeded: uniform numbers in [0, 1).
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    };
    for f in ["tblf", "los_pid", "pd_ff"] {
        let law = compile(
            &std::fs::read_to_string(format!("{dir}/{f}.law")).unwrap(),
            f,
        )
        .unwrap();
        for prog in [&law.main, &law.init] {
            assert!(prog.code.len() + prog.loads.len() + prog.consts.len() <= prog.tape.ops.len());
            for _ in 0..200 {
                let mut u = || next() * 4.0 - 2.0;
                let inputs: Vec<f64> = (0..N_INPUTS).map(|_| u()).collect();
                let params: Vec<f64> = (0..MAX_PARAMS).map(|_| u().abs() + 0.1).collect();
                let states: Vec<f64> = (0..MAX_STATES).map(|_| u()).collect();
                let mut regs = Vec::new();
                run(prog, &inputs, &params, &states, &mut regs);
                for (k, want) in naive(prog, &inputs, &params, &states).iter().enumerate() {
                    let got = root(prog, &regs, k);
                    assert_eq!(got.to_bits(), want.to_bits(), "{f} f64 root {k}");
                }
                let c = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
                let (i32_, p32, s32) = (c(&inputs), c(&params), c(&states));
                let mut regs = Vec::new();
                run(prog, &i32_, &p32, &s32, &mut regs);
                for (k, want) in naive(prog, &i32_, &p32, &s32).iter().enumerate() {
                    let got = root(prog, &regs, k);
                    assert_eq!(got.to_bits(), want.to_bits(), "{f} f32 root {k}");
                }
            }
        }
    }
    let tblf = compile(
        &std::fs::read_to_string(format!("{dir}/tblf.law")).unwrap(),
        "t",
    )
    .unwrap();
    assert!(
        tblf.main.layout.consts < 64,
        "slots {}",
        tblf.main.layout.consts
    );
    let computing = tblf.main.tape.ops.len() - tblf.main.loads.len() - tblf.main.consts.len();
    assert!(
        tblf.main.code.len() * 4 < computing * 3,
        "{} of {computing}",
        tblf.main.code.len()
    );
}

/// The GPU back end computes the independent parts of a tape in blocks of their own
/// (`wgsl::independent_parts`): tblf.law's main tape has three, its channels, each holding its
/// output, the updates of its own states and its breach condition; what the time, the sample
/// period and the parameters alone give (the filter's `exp(-dt / kappa)`) is shared, not a
/// reason to join them. A law whose outputs share a value of the motion is one part.
#[test]
fn tblf_splits_into_its_three_channels() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/studies/laws");
    let law = compile(
        &std::fs::read_to_string(format!("{dir}/tblf.law")).unwrap(),
        "t",
    )
    .unwrap();
    let (owner, parts) = wgsl::independent_parts(&law.main);
    assert_eq!(parts, 3);
    let part = |k: usize| owner[law.main.roots[k] as usize].expect("a root of a channel");
    assert_eq!((part(0), part(1), part(2)), (0, 1, 2));
    for (st, ch) in law.states.iter().zip([0, 1, 2, 0, 1, 2, 0, 1, 2]) {
        for k in [st.der, st.on_sample].into_iter().flatten() {
            assert_eq!(part(k), ch, "{}", st.name);
        }
    }
    for (ch, b) in law.breach.iter().enumerate() {
        assert_eq!(part(b.expect("a barrier per channel")), ch);
    }
    let joined = ok("out tau_u = sin(x) + u\nout tau_q = sin(x)\nout tau_r = 0\n");
    assert_eq!(wgsl::independent_parts(&joined.main).1, 0);
}
