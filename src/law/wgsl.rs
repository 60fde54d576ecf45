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

/// The WGSL expression of one operation, its arguments named `r<i>`, input `k` read as
/// `input(k)` and parameter `k` as `param(k)`.
fn expr(op: &Op, input: &dyn Fn(u16) -> String, param: &dyn Fn(u16) -> String) -> String {
    let r = |k: u32| format!("r{k}");
    let t = |c: String| format!("select(0.0, 1.0, {c})");
    match *op {
        Op::Const(x) => lit(x),
        Op::Input(k) => input(k),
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
    let input = |k: u16| format!("inp[{k}]");
    let param = |k: u16| format!("par[{k}]");
    function_reading(prog, name, &sig, &|_| String::new(), None, &input, &param)
}

/// The statements at the top of a scope of the generated function, for the operations of that
/// scope, which read input slot `k` where the argument says so.
pub type Prologue<'a> = dyn Fn(&dyn Fn(usize) -> bool) -> String + 'a;

/// [`function`] with its own arguments before `st` (`args`, WGSL), `prologue(reads)` (WGSL
/// statements for the operations of one scope, which read input `k` where `reads(k)`) at the
/// top of each scope, input `k` read as `input(k)` and parameter `k` as `param(k)`: the
/// simulator reads each input and parameter where the law uses it, from what the kernel has in
/// hand, instead of an array of all of them made before the call. With `guard` (a condition
/// that always holds but that the compiler cannot fold), each of [`independent_parts`] is
/// computed in a branch of its own.
pub fn function_reading(
    prog: &Program,
    name: &str,
    args: &str,
    prologue: &Prologue<'_>,
    guard: Option<&str>,
    input: &dyn Fn(u16) -> String,
    param: &dyn Fn(u16) -> String,
) -> String {
    let n = prog.roots.len().max(1);
    let (owner, groups) = match guard {
        Some(_) => independent_parts(prog),
        None => (vec![None; prog.tape.ops.len()], 0),
    };
    let ops = &prog.tape.ops;
    // The prologue of the operations of part `g` (`None`: the top): the input groups they read.
    let scope = |g: Option<usize>| {
        let reads = |k: usize| {
            ops.iter()
                .zip(&owner)
                .any(|(op, o)| *o == g && matches!(op, Op::Input(i) if *i as usize == k))
        };
        prologue(&reads)
    };
    let mut s = format!(
        "fn {name}({args}, st: array<f32, {MAX_STATES}>) -> array<f32, {n}> {{\n{}",
        scope(None)
    );
    let _ = writeln!(s, "    var out: array<f32, {n}>;");
    let emit = |s: &mut String, i: usize, pad: &str| {
        let _ = writeln!(s, "{pad}let r{i} = {};", expr(&ops[i], input, param));
    };
    for i in (0..ops.len()).filter(|&i| owner[i].is_none()) {
        emit(&mut s, i, "    ");
    }
    for (k, r) in prog.roots.iter().enumerate() {
        if owner[*r as usize].is_none() {
            let _ = writeln!(s, "    out[{k}] = r{r};");
        }
    }
    for g in 0..groups {
        // A branch the kernel always takes (`guard`): a basic block of its own, which the GPU
        // compiler schedules apart from the other parts.
        let _ = writeln!(s, "    if ({}) {{", guard.unwrap_or("true"));
        s.push_str(&scope(Some(g)));
        for i in (0..ops.len()).filter(|&i| owner[i] == Some(g)) {
            emit(&mut s, i, "        ");
        }
        for (k, r) in prog.roots.iter().enumerate() {
            if owner[*r as usize] == Some(g) {
                let _ = writeln!(s, "        out[{k}] = r{r};");
            }
        }
        s.push_str("    }\n");
    }
    s.push_str("    return out;\n}\n");
    s
}

/// The parts of a program that share no computed value (for tblf.law: its three channels):
/// roots are joined when their cones share an operation that depends on the motion, and
/// each operation needed by one part only is that part's (`Some(part)`); the rest (constants,
/// parameters, what depends on them alone, and what several parts read) is computed before the
/// parts (`None`). The simulator computes each part in a basic block of its own, so that the GPU
/// compiler, which schedules within a block, does not interleave the parts and keep all their
/// values live at once.
pub fn independent_parts(prog: &Program) -> (Vec<Option<usize>>, usize) {
    let ops = &prog.tape.ops;
    let n = ops.len();
    // Whether each operation depends on the instance's motion: an input other than the time,
    // the sample period and the nominal model, or a state. What depends on those alone (the
    // filter's `exp(-dt / kappa)`, say) is the same for every part and computed before them.
    use super::inputs::slot;
    let fixed = |k: u16| {
        let k = k as usize;
        k == slot::t || k == slot::dt || (slot::m11..=slot::rho_g_gml).contains(&k)
    };
    let mut varying = vec![false; n];
    for (i, op) in ops.iter().enumerate() {
        varying[i] = match op {
            Op::Input(k) => !fixed(*k),
            Op::State(_) => true,
            _ => op.args().any(|a| varying[a as usize]),
        };
    }
    let nr = prog.roots.len();
    // The roots whose cone holds each operation, as a bit set (at most 64 roots are split).
    if nr == 0 || nr > 64 {
        return (vec![None; n], 0);
    }
    let mut need = vec![0u64; n];
    for (k, &r) in prog.roots.iter().enumerate() {
        need[r as usize] |= 1 << k;
    }
    for i in (0..n).rev() {
        for a in ops[i].args() {
            need[a as usize] |= need[i];
        }
    }
    // Union-find over the roots.
    let mut parent: Vec<usize> = (0..nr).collect();
    fn find(p: &mut [usize], x: usize) -> usize {
        let mut x = x;
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for i in 0..n {
        if !varying[i] || matches!(ops[i], Op::Input(_) | Op::State(_)) {
            continue;
        }
        let bits = need[i];
        if bits == 0 {
            continue;
        }
        let first = bits.trailing_zeros() as usize;
        for k in (first + 1..nr).filter(|k| bits >> k & 1 == 1) {
            let (a, b) = (find(&mut parent, first), find(&mut parent, k));
            parent[b] = a;
        }
    }
    // Parts numbered in the order of their first root.
    let mut part_of_root = vec![usize::MAX; nr];
    let mut parts = 0;
    for k in 0..nr {
        if !varying[prog.roots[k] as usize] {
            continue; // a root fixed by the parameters alone: computed before the parts
        }
        let r = find(&mut parent, k);
        if part_of_root[r] == usize::MAX {
            part_of_root[r] = parts;
            parts += 1;
        }
        part_of_root[k] = part_of_root[r];
    }
    let owner = (0..n)
        .map(|i| {
            let bits = need[i];
            if bits == 0 || !varying[i] {
                return None;
            }
            let p = part_of_root[bits.trailing_zeros() as usize];
            let one = (0..nr)
                .filter(|k| bits >> k & 1 == 1)
                .all(|k| part_of_root[k] == p);
            (one && p != usize::MAX).then_some(p)
        })
        .collect();
    if parts < 2 {
        return (vec![None; n], 0);
    }
    (owner, parts)
}
