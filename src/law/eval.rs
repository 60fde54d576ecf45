//! The CPU back end: a tape interpreter generic over the lane type (`Num`: `f64`, `f32` and their
//! SIMD packs), so that one dispatch per operation covers a whole pack of instances. Every
//! function is the `Num` one the built-in laws use (the `wide` crate's), so a law written in the
//! built-in's order of operations gives the built-in's bits.

use super::ir::{Bin, Op, Program, Un};
use crate::Num;

/// `1` where `m` is set, else `0`.
#[inline(always)]
fn truth<L: Num>(m: L::Mask) -> L {
    L::select(m, L::one(), L::zero())
}

/// Evaluates `prog` with the inputs, parameters and states given by slot, leaving register `i`
/// in `regs[i]` (the roots are `regs[prog.roots[k]]`).
pub fn run<L: Num>(prog: &Program, inputs: &[L], params: &[L], states: &[L], regs: &mut Vec<L>) {
    let ops = &prog.tape.ops;
    regs.clear();
    regs.resize(ops.len(), L::zero());
    for (i, op) in ops.iter().enumerate() {
        // SAFETY: a tape is in SSA order (`Program::pruned` and the builder only ever refer to
        // earlier registers), so every register read is `< i < ops.len() = regs.len()`.
        let r = |k: u32| -> L {
            debug_assert!((k as usize) < i);
            unsafe { *regs.get_unchecked(k as usize) }
        };
        let v = match *op {
            Op::Const(x) => L::c(x),
            Op::Input(k) => inputs[k as usize],
            Op::Param(k) => params[k as usize],
            Op::State(k) => states[k as usize],
            Op::Un(u, a) => {
                let a = r(a);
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
                    Un::Not => truth::<L>(a.eq_mask(L::zero())),
                }
            }
            Op::Bin(b, x, y) => {
                let (x, y) = (r(x), r(y));
                match b {
                    Bin::Add => x + y,
                    Bin::Sub => x - y,
                    Bin::Mul => x * y,
                    Bin::Div => x / y,
                    Bin::Min => L::select(y.lt(x), y, x),
                    Bin::Max => L::select(x.lt(y), y, x),
                    Bin::Atan2 => x.atan2(y),
                    Bin::Pow => pow(x, y),
                    Bin::Lt => truth::<L>(x.lt(y)),
                    Bin::Le => truth::<L>(x.lt(y) | x.eq_mask(y)),
                    Bin::Gt => truth::<L>(x.gt(y)),
                    Bin::Ge => truth::<L>(x.gt(y) | x.eq_mask(y)),
                    Bin::Eq => truth::<L>(x.eq_mask(y)),
                    Bin::Ne => truth::<L>(!x.eq_mask(y)),
                    Bin::And => L::select(
                        x.eq_mask(L::zero()),
                        L::zero(),
                        truth::<L>(!y.eq_mask(L::zero())),
                    ),
                    Bin::Or => L::select(
                        x.eq_mask(L::zero()),
                        truth::<L>(!y.eq_mask(L::zero())),
                        L::one(),
                    ),
                }
            }
            Op::Select(c, a, b) => L::select(r(c).eq_mask(L::zero()), r(b), r(a)),
        };
        // SAFETY: `i < ops.len() = regs.len()`.
        unsafe { *regs.get_unchecked_mut(i) = v };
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

/// Runs `f` with this thread's register file for lane type `L` (empty on the first use).
pub fn with_scratch<L: Num, R>(f: impl FnOnce(&mut Vec<L>) -> R) -> R {
    let id = std::any::TypeId::of::<L>();
    let mut regs: Vec<L> = SCRATCH.with(|s| {
        let mut s = s.borrow_mut();
        match s.iter().position(|(t, _)| *t == id) {
            Some(i) => *s
                .swap_remove(i)
                .1
                .downcast::<Vec<L>>()
                .expect("keyed by type"),
            None => Vec::new(),
        }
    });
    let r = f(&mut regs);
    SCRATCH.with(|s| s.borrow_mut().push((id, Box::new(regs))));
    r
}

/// The value of root `k` after [`run`].
#[inline(always)]
pub fn root<L: Num>(prog: &Program, regs: &[L], k: usize) -> L {
    regs[prog.roots[k] as usize]
}
