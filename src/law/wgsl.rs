//! The GPU back end's code generator: a tape as a WGSL function of `f32`, one `let` per operation
//! in tape order, with the project's own scalar functions (`shaders/real.wgsl`: `sin_`, `exp_`,
//! ..., the twins of the CPU's) and exactly the CPU evaluator's definitions of `min`, `max`,
//! `sign`, `tan`, `pow` and the conditions (`src/law/eval.rs`).

use super::inputs::{MAX_PARAMS, MAX_STATES, N_INPUTS};
use super::ir::{Bin, Op, Program, Un};
use std::fmt::Write;

/// An `f32` literal that parses back to `x as f32`; the non-finite ones are made at run time
/// (a WGSL const-expression may not be NaN or infinite).
fn lit(x: f64) -> String {
    let f = x as f32;
    if f.is_nan() {
        "f32_nan()".into()
    } else if f.is_infinite() {
        if f > 0.0 { "f32_inf()" } else { "(-f32_inf())" }.into()
    } else {
        let s = format!("{:?}", f as f64);
        debug_assert_eq!(s.parse::<f64>().expect("a number") as f32, f);
        if s.contains('.') || s.contains('e') {
            s
        } else {
            format!("{s}.0")
        }
    }
}

/// The WGSL expression of one operation, its arguments named `r<i>` and parameter `k` read as
/// `param(k)`.
fn expr(op: &Op, param: &dyn Fn(u16) -> String) -> String {
    let r = |k: u32| format!("r{k}");
    let t = |c: String| format!("select(0.0, 1.0, {c})");
    match *op {
        Op::Const(x) => lit(x),
        Op::Input(k) => format!("inp[{k}]"),
        Op::Param(k) => param(k),
        Op::State(k) => format!("st[{k}]"),
        Op::Un(u, a) => {
            let a = r(a);
            match u {
                Un::Neg => format!("-{a}"),
                Un::Abs => format!("abs({a})"),
                Un::Sqrt => format!("sqrt({a})"),
                Un::Exp => format!("exp_({a})"),
                Un::Ln => format!("ln_({a})"),
                Un::Sin => format!("sin_({a})"),
                Un::Cos => format!("cos_({a})"),
                Un::Tan => format!("sin_({a}) / cos_({a})"),
                Un::Tanh => format!("tanh_({a})"),
                Un::Sign => {
                    format!("select(select(1.0, -1.0, {a} < 0.0), 0.0, {a} == 0.0)")
                }
                Un::Not => t(format!("{a} == 0.0")),
            }
        }
        Op::Bin(b, x, y) => {
            let (x, y) = (r(x), r(y));
            match b {
                Bin::Add => format!("{x} + {y}"),
                Bin::Sub => format!("{x} - {y}"),
                Bin::Mul => format!("{x} * {y}"),
                Bin::Div => format!("{x} / {y}"),
                Bin::Min => format!("select({x}, {y}, {y} < {x})"),
                Bin::Max => format!("select({x}, {y}, {x} < {y})"),
                Bin::Atan2 => format!("atan2_({x}, {y})"),
                Bin::Pow => format!("exp_({y} * ln_({x}))"),
                Bin::Lt => t(format!("{x} < {y}")),
                Bin::Le => t(format!("{x} < {y} || {x} == {y}")),
                Bin::Gt => t(format!("{x} > {y}")),
                Bin::Ge => t(format!("{x} > {y} || {x} == {y}")),
                Bin::Eq => t(format!("{x} == {y}")),
                Bin::Ne => t(format!("!({x} == {y})")),
                Bin::And => format!("select({}, 0.0, {x} == 0.0)", t(format!("!({y} == 0.0)"))),
                Bin::Or => format!("select(1.0, {}, {x} == 0.0)", t(format!("!({y} == 0.0)"))),
            }
        }
        Op::Select(c, a, b) => format!("select({}, {}, r{c} == 0.0)", r(a), r(b)),
    }
}

/// `fn <name>(inp, par, st) -> array<f32, roots>`: the program's roots from the inputs,
/// parameters and states by slot (`N_INPUTS`, `MAX_PARAMS`, `MAX_STATES` long).
pub fn function(prog: &Program, name: &str) -> String {
    let sig = format!("inp: array<f32, {N_INPUTS}>, par: array<f32, {MAX_PARAMS}>");
    function_reading(prog, name, &sig, &|k| format!("par[{k}]"))
}

/// [`function`] with its own arguments before `st` (`args`, WGSL) and parameter `k` read as
/// `param(k)`: the simulator reads each parameter where it is used (from the setup, or drawn
/// from the instance), which keeps no parameter in a register across the whole kernel.
pub fn function_reading(
    prog: &Program,
    name: &str,
    args: &str,
    param: &dyn Fn(u16) -> String,
) -> String {
    let n = prog.roots.len().max(1);
    let mut s = format!("fn {name}({args}, st: array<f32, {MAX_STATES}>) -> array<f32, {n}> {{\n");
    for (i, op) in prog.tape.ops.iter().enumerate() {
        let _ = writeln!(s, "    let r{i} = {};", expr(op, param));
    }
    let _ = writeln!(s, "    var out: array<f32, {n}>;");
    for (k, r) in prog.roots.iter().enumerate() {
        let _ = writeln!(s, "    out[{k}] = r{r};");
    }
    s.push_str("    return out;\n}\n");
    s
}
