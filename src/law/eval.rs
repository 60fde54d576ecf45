//! The CPU back end: a tape interpreter generic over the lane type (`Num`: `f64`, `f32` and their
//! SIMD packs), so that one dispatch per operation covers a whole pack of instances. Every
//! function is the `Num` one the built-in laws use (the `wide` crate's), so a law written in the
//! built-in's order of operations gives the built-in's bits.

use super::ir::{Ins, Op, Program};
use crate::Num;

/// `1` where `m` is set, else `0`.
#[inline(always)]
fn truth<L: Num>(m: L::Mask) -> L {
    L::select(m, L::one(), L::zero())
}

/// Evaluates `prog` with the inputs, parameters and states given by slot, in the operand file
/// `regs` (resized to the program's layout); the roots are then read with [`root`].
pub fn run<L: Num>(prog: &Program, inputs: &[L], params: &[L], states: &[L], regs: &mut Vec<L>) {
    prepare(prog, regs);
    for &(op, at) in &prog.loads {
        regs[at as usize] = match op {
            Op::Input(k) => inputs[k as usize],
            Op::Param(k) => params[k as usize],
            Op::State(k) => states[k as usize],
            _ => unreachable!("a load is an input, a parameter or a state"),
        };
    }
    run_placed(prog, regs)
}

/// Makes `regs` an operand file of `prog`'s layout (at least `layout.len` slots).
#[inline]
pub fn prepare<L: Num>(prog: &Program, regs: &mut Vec<L>) {
    let len = prog.layout.len as usize;
    if regs.len() < len {
        regs.resize(len, L::zero());
    }
}

/// Evaluates `prog` in the operand file `regs` whose inputs, parameters and states the caller
/// has written in place (`layout.inputs + k`, `layout.params + k`, `layout.states + k`): the
/// constants are written, then the instructions run. Nothing is copied in between.
#[inline]
pub fn run_placed<L: Num>(prog: &Program, regs: &mut [L]) {
    assert!(
        regs.len() >= prog.layout.len as usize,
        "an operand file of the layout"
    );
    for &(x, at) in &prog.consts {
        regs[at as usize] = L::c(x);
    }
    for &(op, dst) in &prog.code {
        // SAFETY: every operand index of `code` is `< layout.len <= regs.len()`
        // (`ir::allocate`), and a tape is in SSA order with no slot reused before its value's
        // last use, so every index read holds the value the operation names.
        let r = |k: u32| -> L { unsafe { *regs.get_unchecked(k as usize) } };
        let v = match op {
            Ins::Neg(a) => -r(a),
            Ins::Abs(a) => r(a).abs(),
            Ins::Sqrt(a) => r(a).sqrt(),
            Ins::Exp(a) => r(a).exp(),
            Ins::Ln(a) => r(a).ln(),
            Ins::Sin(a) => r(a).sin(),
            Ins::Cos(a) => r(a).cos(),
            Ins::Tan(a) => {
                let (s, c) = r(a).sin_cos();
                s / c
            }
            Ins::Tanh(a) => r(a).tanh(),
            Ins::Sign(a) => r(a).sign(),
            Ins::Not(a) => truth::<L>(r(a).eq_mask(L::zero())),
            Ins::Add(x, y) => r(x) + r(y),
            Ins::Sub(x, y) => r(x) - r(y),
            Ins::Mul(x, y) => r(x) * r(y),
            Ins::Div(x, y) => r(x) / r(y),
            Ins::Min(x, y) => {
                let (x, y) = (r(x), r(y));
                L::select(y.lt(x), y, x)
            }
            Ins::Max(x, y) => {
                let (x, y) = (r(x), r(y));
                L::select(x.lt(y), y, x)
            }
            Ins::Atan2(x, y) => r(x).atan2(r(y)),
            Ins::Pow(x, y) => pow(r(x), r(y)),
            Ins::Lt(x, y) => truth::<L>(r(x).lt(r(y))),
            Ins::Le(x, y) => {
                let (x, y) = (r(x), r(y));
                truth::<L>(x.lt(y) | x.eq_mask(y))
            }
            Ins::Gt(x, y) => truth::<L>(r(x).gt(r(y))),
            Ins::Ge(x, y) => {
                let (x, y) = (r(x), r(y));
                truth::<L>(x.gt(y) | x.eq_mask(y))
            }
            Ins::Eq(x, y) => truth::<L>(r(x).eq_mask(r(y))),
            Ins::Ne(x, y) => truth::<L>(!r(x).eq_mask(r(y))),
            Ins::And(x, y) => L::select(
                r(x).eq_mask(L::zero()),
                L::zero(),
                truth::<L>(!r(y).eq_mask(L::zero())),
            ),
            Ins::Or(x, y) => L::select(
                r(x).eq_mask(L::zero()),
                truth::<L>(!r(y).eq_mask(L::zero())),
                L::one(),
            ),
            Ins::Select(c, a, b) => L::select(r(c).eq_mask(L::zero()), r(b), r(a)),
            // The fused comparison's mask selects directly: `truth` and `!= 0` give the same.
            Ins::SelLt(p, q, a, b) => L::select(r(p).lt(r(q)), r(a), r(b)),
            Ins::SelLe(p, q, a, b) => {
                let (p, q) = (r(p), r(q));
                L::select(p.lt(q) | p.eq_mask(q), r(a), r(b))
            }
            Ins::SelGt(p, q, a, b) => L::select(r(p).gt(r(q)), r(a), r(b)),
            Ins::SelGe(p, q, a, b) => {
                let (p, q) = (r(p), r(q));
                L::select(p.gt(q) | p.eq_mask(q), r(a), r(b))
            }
            Ins::SelEq(p, q, a, b) => L::select(r(p).eq_mask(r(q)), r(a), r(b)),
            Ins::SelNe(p, q, a, b) => L::select(!r(p).eq_mask(r(q)), r(a), r(b)),
            Ins::SqrtAbs(a) => r(a).abs().sqrt(),
            Ins::AddNegL(a, c) => (-r(a)) + r(c),
            Ins::AddNegR(a, c) => r(c) + (-r(a)),
            Ins::AddAbsL(a, c) => (r(a).abs()) + r(c),
            Ins::AddAbsR(a, c) => r(c) + (r(a).abs()),
            Ins::AddSqrtL(a, c) => (r(a).sqrt()) + r(c),
            Ins::AddSqrtR(a, c) => r(c) + (r(a).sqrt()),
            Ins::AddSignL(a, c) => (r(a).sign()) + r(c),
            Ins::AddSignR(a, c) => r(c) + (r(a).sign()),
            Ins::SubNegL(a, c) => (-r(a)) - r(c),
            Ins::SubNegR(a, c) => r(c) - (-r(a)),
            Ins::SubAbsL(a, c) => (r(a).abs()) - r(c),
            Ins::SubAbsR(a, c) => r(c) - (r(a).abs()),
            Ins::SubSqrtL(a, c) => (r(a).sqrt()) - r(c),
            Ins::SubSqrtR(a, c) => r(c) - (r(a).sqrt()),
            Ins::SubSignL(a, c) => (r(a).sign()) - r(c),
            Ins::SubSignR(a, c) => r(c) - (r(a).sign()),
            Ins::MulNegL(a, c) => (-r(a)) * r(c),
            Ins::MulNegR(a, c) => r(c) * (-r(a)),
            Ins::MulAbsL(a, c) => (r(a).abs()) * r(c),
            Ins::MulAbsR(a, c) => r(c) * (r(a).abs()),
            Ins::MulSqrtL(a, c) => (r(a).sqrt()) * r(c),
            Ins::MulSqrtR(a, c) => r(c) * (r(a).sqrt()),
            Ins::MulSignL(a, c) => (r(a).sign()) * r(c),
            Ins::MulSignR(a, c) => r(c) * (r(a).sign()),
            Ins::DivNegL(a, c) => (-r(a)) / r(c),
            Ins::DivNegR(a, c) => r(c) / (-r(a)),
            Ins::DivAbsL(a, c) => (r(a).abs()) / r(c),
            Ins::DivAbsR(a, c) => r(c) / (r(a).abs()),
            Ins::DivSqrtL(a, c) => (r(a).sqrt()) / r(c),
            Ins::DivSqrtR(a, c) => r(c) / (r(a).sqrt()),
            Ins::DivSignL(a, c) => (r(a).sign()) / r(c),
            Ins::DivSignR(a, c) => r(c) / (r(a).sign()),
            Ins::AddAddL(a, b, c) => (r(a) + r(b)) + r(c),
            Ins::AddAddR(a, b, c) => r(c) + (r(a) + r(b)),
            Ins::AddSubL(a, b, c) => (r(a) - r(b)) + r(c),
            Ins::AddSubR(a, b, c) => r(c) + (r(a) - r(b)),
            Ins::AddMulL(a, b, c) => (r(a) * r(b)) + r(c),
            Ins::AddMulR(a, b, c) => r(c) + (r(a) * r(b)),
            Ins::AddDivL(a, b, c) => (r(a) / r(b)) + r(c),
            Ins::AddDivR(a, b, c) => r(c) + (r(a) / r(b)),
            Ins::SubAddL(a, b, c) => (r(a) + r(b)) - r(c),
            Ins::SubAddR(a, b, c) => r(c) - (r(a) + r(b)),
            Ins::SubSubL(a, b, c) => (r(a) - r(b)) - r(c),
            Ins::SubSubR(a, b, c) => r(c) - (r(a) - r(b)),
            Ins::SubMulL(a, b, c) => (r(a) * r(b)) - r(c),
            Ins::SubMulR(a, b, c) => r(c) - (r(a) * r(b)),
            Ins::SubDivL(a, b, c) => (r(a) / r(b)) - r(c),
            Ins::SubDivR(a, b, c) => r(c) - (r(a) / r(b)),
            Ins::MulAddL(a, b, c) => (r(a) + r(b)) * r(c),
            Ins::MulAddR(a, b, c) => r(c) * (r(a) + r(b)),
            Ins::MulSubL(a, b, c) => (r(a) - r(b)) * r(c),
            Ins::MulSubR(a, b, c) => r(c) * (r(a) - r(b)),
            Ins::MulMulL(a, b, c) => (r(a) * r(b)) * r(c),
            Ins::MulMulR(a, b, c) => r(c) * (r(a) * r(b)),
            Ins::MulDivL(a, b, c) => (r(a) / r(b)) * r(c),
            Ins::MulDivR(a, b, c) => r(c) * (r(a) / r(b)),
            Ins::DivAddL(a, b, c) => (r(a) + r(b)) / r(c),
            Ins::DivAddR(a, b, c) => r(c) / (r(a) + r(b)),
            Ins::DivSubL(a, b, c) => (r(a) - r(b)) / r(c),
            Ins::DivSubR(a, b, c) => r(c) / (r(a) - r(b)),
            Ins::DivMulL(a, b, c) => (r(a) * r(b)) / r(c),
            Ins::DivMulR(a, b, c) => r(c) / (r(a) * r(b)),
            Ins::DivDivL(a, b, c) => (r(a) / r(b)) / r(c),
            Ins::DivDivR(a, b, c) => r(c) / (r(a) / r(b)),
        };
        // SAFETY: as above.
        unsafe { *regs.get_unchecked_mut(dst as usize) = v };
    }
}

/// `x^y = exp(y ln x)`; `0^y = 0` for `y > 0` (`exp(-inf)`), NaN for `x < 0`.
#[inline(always)]
pub fn pow<L: Num>(x: L, y: L) -> L {
    (y * x.ln()).exp()
}

thread_local! {
    /// One register file per lane type and thread, reused across evaluations.
    static SCRATCH: std::cell::RefCell<Vec<(std::any::TypeId, Box<dyn std::any::Any>)>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

/// Runs `f` with this thread's register file for lane type `L` (empty on the first use), in
/// place: nothing is allocated after the first call. `f` must not call `with_scratch` again.
pub fn with_scratch<L: Num, R>(f: impl FnOnce(&mut Vec<L>) -> R) -> R {
    let id = std::any::TypeId::of::<L>();
    SCRATCH.with(|s| {
        let mut s = s.borrow_mut();
        let i = match s.iter().position(|(t, _)| *t == id) {
            Some(i) => i,
            None => {
                s.push((id, Box::new(Vec::<L>::new())));
                s.len() - 1
            }
        };
        let regs = s[i].1.downcast_mut::<Vec<L>>().expect("keyed by type");
        f(regs)
    })
}

/// The value of root `k` after [`run`].
#[inline(always)]
pub fn root<L: Num>(prog: &Program, regs: &[L], k: usize) -> L {
    regs[prog.at[prog.roots[k] as usize] as usize]
}
