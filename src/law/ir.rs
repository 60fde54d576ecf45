//! The one typed intermediate form both back ends consume: a checked law as two expression tapes
//! (SSA lists of operations, each reading only earlier results), with every input, parameter and
//! state resolved to a slot and every `let` and `sum` inlined.
//!
//! Conditions are values too: a comparison gives exactly 1 (true) or 0 (false), `&&`, `||`, `!`
//! and `select` read "not 0" as true, and the checker never lets a condition reach arithmetic
//! or a number reach a condition, so that the 0/1 encoding is never observable.

use std::collections::HashMap;

/// The index of an operation's result in its tape.
pub type Reg = u32;

/// One-argument operations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Un {
    Neg,
    Abs,
    Sqrt,
    Exp,
    Ln,
    Sin,
    Cos,
    Tan,
    Tanh,
    /// `-1`, `0` (for `+-0`) or `1` (`Num::sign`).
    Sign,
    /// Condition: `1` where the argument is 0, else `0`.
    Not,
}

/// Two-argument operations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Bin {
    Add,
    Sub,
    Mul,
    Div,
    /// `b < a ? b : a`.
    Min,
    /// `a < b ? b : a`.
    Max,
    /// `atan2(a, b)` (`a` the ordinate), `atan2(0, 0) = 0`.
    Atan2,
    /// `exp(b ln a)`: NaN for `a < 0`, `0` for `a = 0, b > 0`. A whole constant exponent is
    /// lowered to products instead.
    Pow,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
}

/// One operation of a tape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Op {
    Const(f64),
    Input(u16),
    Param(u16),
    State(u16),
    Un(Un, Reg),
    Bin(Bin, Reg, Reg),
    /// `c != 0 ? a : b`.
    Select(Reg, Reg, Reg),
}

impl Op {
    /// Whether the operation reads no register: a constant, an input, a parameter or a state.
    pub fn is_leaf(&self) -> bool {
        matches!(
            self,
            Op::Const(_) | Op::Input(_) | Op::Param(_) | Op::State(_)
        )
    }

    /// The registers the operation reads.
    pub fn args(&self) -> impl Iterator<Item = Reg> {
        let (n, a) = match *self {
            Op::Const(_) | Op::Input(_) | Op::Param(_) | Op::State(_) => (0, [0; 3]),
            Op::Un(_, a) => (1, [a, 0, 0]),
            Op::Bin(_, a, b) => (2, [a, b, 0]),
            Op::Select(c, a, b) => (3, [c, a, b]),
        };
        a.into_iter().take(n)
    }

    fn key(&self) -> (u8, u64, u32, u32, u32) {
        match *self {
            Op::Const(x) => (0, x.to_bits(), 0, 0, 0),
            Op::Input(i) => (1, i as u64, 0, 0, 0),
            Op::Param(i) => (2, i as u64, 0, 0, 0),
            Op::State(i) => (3, i as u64, 0, 0, 0),
            Op::Un(u, a) => (4, u as u64, a, 0, 0),
            Op::Bin(b, x, y) => (5, b as u64, x, y, 0),
            Op::Select(c, a, b) => (6, 0, c, a, b),
        }
    }
}

/// An SSA list of operations: operation `i` writes register `i` and reads only registers `< i`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Tape {
    pub ops: Vec<Op>,
}

/// Builds a tape with common subexpressions shared (the same operation on the same registers
/// is one register) and arithmetic on constants folded in `f64`.
#[derive(Debug, Default)]
pub struct Builder {
    pub tape: Tape,
    seen: HashMap<(u8, u64, u32, u32, u32), Reg>,
}

impl Builder {
    pub fn push(&mut self, op: Op) -> Reg {
        let op = self.fold(op);
        let key = op.key();
        if let Some(&r) = self.seen.get(&key) {
            return r;
        }
        let r = self.tape.ops.len() as Reg;
        self.tape.ops.push(op);
        self.seen.insert(key, r);
        r
    }

    pub fn constant(&self, r: Reg) -> Option<f64> {
        match self.tape.ops[r as usize] {
            Op::Const(x) => Some(x),
            _ => None,
        }
    }

    /// Exact IEEE arithmetic on two constants is the constant (it rounds once more to `f32` on
    /// an `f32` path, the same on both back ends); transcendental functions are never folded.
    fn fold(&self, op: Op) -> Op {
        match op {
            Op::Un(Un::Neg, a) => self.constant(a).map_or(op, |x| Op::Const(-x)),
            Op::Bin(b @ (Bin::Add | Bin::Sub | Bin::Mul | Bin::Div), x, y) => {
                match (self.constant(x), self.constant(y)) {
                    (Some(x), Some(y)) => Op::Const(match b {
                        Bin::Add => x + y,
                        Bin::Sub => x - y,
                        Bin::Mul => x * y,
                        _ => x / y,
                    }),
                    _ => op,
                }
            }
            _ => op,
        }
    }
}

/// A tape with the registers it delivers, and the form the CPU evaluator runs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Program {
    pub tape: Tape,
    pub roots: Vec<Reg>,
    /// Per operation, where the CPU evaluator finds its value: an index of the evaluator's
    /// operand file `[slots | constants | inputs | parameters | states]` ([`Layout`]). A
    /// computed value takes a slot, reused once the value in it has had its last use (so the
    /// file holds the values live at once, a few KB that stay in L1), a root's never; a constant,
    /// input, parameter or state is read where the evaluator puts it, with no operation of its
    /// own.
    pub at: Vec<u32>,
    /// The operand file's layout.
    pub layout: Layout,
    /// The computing operations as the CPU evaluator runs them (one flat instruction each, its
    /// arguments operand indices), with the slot each writes.
    pub code: Vec<(Ins, u32)>,
    /// The inputs, parameters and states the tape reads, with where each goes in the operand
    /// file (`eval::run` writes them from its arguments; the closed loop writes them in place).
    pub loads: Vec<(Op, u32)>,
    /// The tape's constants, with where each goes (`eval::run_placed` writes them).
    pub consts: Vec<(f64, u32)>,
}

/// Where the parts of the CPU evaluator's operand file start (`Program::at`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Layout {
    /// Slots of computed values: `0 .. consts`.
    pub consts: u32,
    /// The program's constants (`Program::consts` in order): `consts .. inputs`.
    pub inputs: u32,
    /// `N_INPUTS` inputs, then `MAX_PARAMS` parameters, then `MAX_STATES` states.
    pub params: u32,
    pub states: u32,
    /// The file's length.
    pub len: u32,
}

/// Which operations the CPU evaluator runs fused: an arithmetic operation (`+ - * /`) whose
/// operand is another arithmetic operation (`+ - * /`, or unary `- abs sqrt sign`) used nowhere
/// else (and not a root) computes both in one instruction, `o(i(a, b), c)` or `o(c, i(a, b))`,
/// with the same roundings in the same order, so the same bits; so do a select and the
/// comparison that is its condition, and `sqrt(abs(x))`. The inner one is `absorbed` (no
/// instruction, no slot).
struct Fusion {
    /// Per operation: its absorbed operand and whether it is the left one.
    inner: Vec<Option<(Reg, bool)>>,
    absorbed: Vec<bool>,
}

fn arith(b: Bin) -> bool {
    matches!(b, Bin::Add | Bin::Sub | Bin::Mul | Bin::Div)
}

fn compare(b: Bin) -> bool {
    matches!(b, Bin::Lt | Bin::Le | Bin::Gt | Bin::Ge | Bin::Eq | Bin::Ne)
}

impl Fusion {
    fn of(tape: &Tape, roots: &[Reg]) -> Fusion {
        let n = tape.ops.len();
        let mut uses = vec![0u32; n];
        for op in &tape.ops {
            for a in op.args() {
                uses[a as usize] += 1;
            }
        }
        for &r in roots {
            uses[r as usize] += 2;
        }
        let mut f = Fusion {
            inner: vec![None; n],
            absorbed: vec![false; n],
        };
        let free = |f: &Fusion, r: Reg| {
            let r = r as usize;
            uses[r] == 1 && f.inner[r].is_none() && !f.absorbed[r]
        };
        for j in 0..n {
            // A select on a comparison used nowhere else: `select(a < b, x, y)` in one.
            if let Op::Select(c, _, _) = tape.ops[j] {
                if free(&f, c) && matches!(tape.ops[c as usize], Op::Bin(b, _, _) if compare(b)) {
                    f.inner[j] = Some((c, true));
                    f.absorbed[c as usize] = true;
                }
                continue;
            }
            // `sqrt(abs(x))` with the `abs` used nowhere else.
            if let Op::Un(Un::Sqrt, a) = tape.ops[j] {
                if free(&f, a) && matches!(tape.ops[a as usize], Op::Un(Un::Abs, _)) {
                    f.inner[j] = Some((a, true));
                    f.absorbed[a as usize] = true;
                }
                continue;
            }
            let Op::Bin(o, x, y) = tape.ops[j] else {
                continue;
            };
            if !arith(o) {
                continue;
            }
            let can = |f: &Fusion, r: Reg| {
                free(f, r)
                    && match tape.ops[r as usize] {
                        Op::Bin(i, _, _) => arith(i),
                        Op::Un(u, _) => matches!(u, Un::Neg | Un::Abs | Un::Sqrt | Un::Sign),
                        _ => false,
                    }
            };
            let pick = if can(&f, x) {
                Some((x, true))
            } else if x != y && can(&f, y) {
                Some((y, false))
            } else {
                None
            };
            if let Some((r, left)) = pick {
                f.inner[j] = Some((r, left));
                f.absorbed[r as usize] = true;
            }
        }
        f
    }

    /// The operations operation `i` reads as it runs (an absorbed operand's own arguments in
    /// its place).
    fn reads(&self, tape: &Tape, i: usize) -> Vec<Reg> {
        let inner_args = |r: Reg| -> Vec<Reg> { tape.ops[r as usize].args().collect() };
        match (tape.ops[i], self.inner[i]) {
            (Op::Select(_, a, b), Some((c, _))) => {
                let mut v = inner_args(c);
                v.extend([a, b]);
                v
            }
            (Op::Un(_, _), Some((a, _))) => inner_args(a),
            (Op::Bin(_, x, y), Some((r, left))) => {
                let c = if left { y } else { x };
                match tape.ops[r as usize] {
                    Op::Bin(_, a, b) => vec![a, b, c],
                    Op::Un(_, a) => vec![a, c],
                    _ => unreachable!("an absorbed operand is an arithmetic operation"),
                }
            }
            (op, _) => op.args().collect(),
        }
    }
}

/// The operand indices of [`Program::at`] and the layout.
fn allocate(tape: &Tape, roots: &[Reg], fused: &Fusion) -> (Vec<u32>, Layout) {
    use super::inputs::{MAX_PARAMS, MAX_STATES, N_INPUTS};
    let n = tape.ops.len();
    const KEEP: usize = usize::MAX;
    let mut last = vec![None::<usize>; n];
    for i in 0..n {
        for a in fused.reads(tape, i) {
            last[a as usize] = Some(i);
        }
    }
    for &r in roots {
        last[r as usize] = Some(KEEP);
    }
    let mut free: std::collections::BTreeSet<u32> = Default::default();
    let mut slot = vec![u32::MAX; n];
    let mut n_slots = 0u32;
    for (i, op) in tape.ops.iter().enumerate() {
        if op.is_leaf() || fused.absorbed[i] {
            continue;
        }
        for a in fused.reads(tape, i) {
            if last[a as usize] == Some(i) && !tape.ops[a as usize].is_leaf() {
                free.insert(slot[a as usize]);
            }
        }
        let s = free.pop_first().unwrap_or_else(|| {
            n_slots += 1;
            n_slots - 1
        });
        slot[i] = s;
        if last[i].is_none() {
            free.insert(s);
        }
    }
    let n_consts = tape
        .ops
        .iter()
        .filter(|o| matches!(o, Op::Const(_)))
        .count() as u32;
    let inputs = n_slots + n_consts;
    let layout = Layout {
        consts: n_slots,
        inputs,
        params: inputs + N_INPUTS as u32,
        states: inputs + (N_INPUTS + MAX_PARAMS) as u32,
        len: inputs + (N_INPUTS + MAX_PARAMS + MAX_STATES) as u32,
    };
    let mut k = 0u32;
    let at = tape
        .ops
        .iter()
        .enumerate()
        .map(|(i, op)| match *op {
            Op::Const(_) => {
                k += 1;
                layout.consts + k - 1
            }
            Op::Input(j) => layout.inputs + j as u32,
            Op::Param(j) => layout.params + j as u32,
            Op::State(j) => layout.states + j as u32,
            _ => slot[i],
        })
        .collect();
    (at, layout)
}

/// One operation of [`Program::code`]: [`Op`] flattened to one level, its arguments slots of
/// the register file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ins {
    Neg(u32),
    Abs(u32),
    Sqrt(u32),
    Exp(u32),
    Ln(u32),
    Sin(u32),
    Cos(u32),
    Tan(u32),
    Tanh(u32),
    Sign(u32),
    Not(u32),
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    Min(u32, u32),
    Max(u32, u32),
    Atan2(u32, u32),
    Pow(u32, u32),
    Lt(u32, u32),
    Le(u32, u32),
    Gt(u32, u32),
    Ge(u32, u32),
    Eq(u32, u32),
    Ne(u32, u32),
    And(u32, u32),
    Or(u32, u32),
    Select(u32, u32, u32),
    /// `select(a < b, x, y)` (a comparison used nowhere else fused into its select); likewise
    /// `<=`, `>`, `>=`, `==`, `!=`.
    SelLt(u32, u32, u32, u32),
    SelLe(u32, u32, u32, u32),
    SelGt(u32, u32, u32, u32),
    SelGe(u32, u32, u32, u32),
    SelEq(u32, u32, u32, u32),
    SelNe(u32, u32, u32, u32),
    /// `sqrt(abs(a))`.
    SqrtAbs(u32),
    /// `add(neg(a), c)` .
    AddNegL(u32, u32),
    /// `add(neg(a), c)` mirrored: `c + neg(a)`.
    AddNegR(u32, u32),
    /// `add(abs(a), c)` .
    AddAbsL(u32, u32),
    /// `add(abs(a), c)` mirrored: `c + abs(a)`.
    AddAbsR(u32, u32),
    /// `add(sqrt(a), c)` .
    AddSqrtL(u32, u32),
    /// `add(sqrt(a), c)` mirrored: `c + sqrt(a)`.
    AddSqrtR(u32, u32),
    /// `add(sign(a), c)` .
    AddSignL(u32, u32),
    /// `add(sign(a), c)` mirrored: `c + sign(a)`.
    AddSignR(u32, u32),
    /// `sub(neg(a), c)` .
    SubNegL(u32, u32),
    /// `sub(neg(a), c)` mirrored: `c - neg(a)`.
    SubNegR(u32, u32),
    /// `sub(abs(a), c)` .
    SubAbsL(u32, u32),
    /// `sub(abs(a), c)` mirrored: `c - abs(a)`.
    SubAbsR(u32, u32),
    /// `sub(sqrt(a), c)` .
    SubSqrtL(u32, u32),
    /// `sub(sqrt(a), c)` mirrored: `c - sqrt(a)`.
    SubSqrtR(u32, u32),
    /// `sub(sign(a), c)` .
    SubSignL(u32, u32),
    /// `sub(sign(a), c)` mirrored: `c - sign(a)`.
    SubSignR(u32, u32),
    /// `mul(neg(a), c)` .
    MulNegL(u32, u32),
    /// `mul(neg(a), c)` mirrored: `c * neg(a)`.
    MulNegR(u32, u32),
    /// `mul(abs(a), c)` .
    MulAbsL(u32, u32),
    /// `mul(abs(a), c)` mirrored: `c * abs(a)`.
    MulAbsR(u32, u32),
    /// `mul(sqrt(a), c)` .
    MulSqrtL(u32, u32),
    /// `mul(sqrt(a), c)` mirrored: `c * sqrt(a)`.
    MulSqrtR(u32, u32),
    /// `mul(sign(a), c)` .
    MulSignL(u32, u32),
    /// `mul(sign(a), c)` mirrored: `c * sign(a)`.
    MulSignR(u32, u32),
    /// `div(neg(a), c)` .
    DivNegL(u32, u32),
    /// `div(neg(a), c)` mirrored: `c / neg(a)`.
    DivNegR(u32, u32),
    /// `div(abs(a), c)` .
    DivAbsL(u32, u32),
    /// `div(abs(a), c)` mirrored: `c / abs(a)`.
    DivAbsR(u32, u32),
    /// `div(sqrt(a), c)` .
    DivSqrtL(u32, u32),
    /// `div(sqrt(a), c)` mirrored: `c / sqrt(a)`.
    DivSqrtR(u32, u32),
    /// `div(sign(a), c)` .
    DivSignL(u32, u32),
    /// `div(sign(a), c)` mirrored: `c / sign(a)`.
    DivSignR(u32, u32),
    /// `(a + b) + c`.
    AddAddL(u32, u32, u32),
    /// `c + (a + b)`.
    AddAddR(u32, u32, u32),
    /// `(a - b) + c`.
    AddSubL(u32, u32, u32),
    /// `c + (a - b)`.
    AddSubR(u32, u32, u32),
    /// `(a * b) + c`.
    AddMulL(u32, u32, u32),
    /// `c + (a * b)`.
    AddMulR(u32, u32, u32),
    /// `(a / b) + c`.
    AddDivL(u32, u32, u32),
    /// `c + (a / b)`.
    AddDivR(u32, u32, u32),
    /// `(a + b) - c`.
    SubAddL(u32, u32, u32),
    /// `c - (a + b)`.
    SubAddR(u32, u32, u32),
    /// `(a - b) - c`.
    SubSubL(u32, u32, u32),
    /// `c - (a - b)`.
    SubSubR(u32, u32, u32),
    /// `(a * b) - c`.
    SubMulL(u32, u32, u32),
    /// `c - (a * b)`.
    SubMulR(u32, u32, u32),
    /// `(a / b) - c`.
    SubDivL(u32, u32, u32),
    /// `c - (a / b)`.
    SubDivR(u32, u32, u32),
    /// `(a + b) * c`.
    MulAddL(u32, u32, u32),
    /// `c * (a + b)`.
    MulAddR(u32, u32, u32),
    /// `(a - b) * c`.
    MulSubL(u32, u32, u32),
    /// `c * (a - b)`.
    MulSubR(u32, u32, u32),
    /// `(a * b) * c`.
    MulMulL(u32, u32, u32),
    /// `c * (a * b)`.
    MulMulR(u32, u32, u32),
    /// `(a / b) * c`.
    MulDivL(u32, u32, u32),
    /// `c * (a / b)`.
    MulDivR(u32, u32, u32),
    /// `(a + b) / c`.
    DivAddL(u32, u32, u32),
    /// `c / (a + b)`.
    DivAddR(u32, u32, u32),
    /// `(a - b) / c`.
    DivSubL(u32, u32, u32),
    /// `c / (a - b)`.
    DivSubR(u32, u32, u32),
    /// `(a * b) / c`.
    DivMulL(u32, u32, u32),
    /// `c / (a * b)`.
    DivMulR(u32, u32, u32),
    /// `(a / b) / c`.
    DivDivL(u32, u32, u32),
    /// `c / (a / b)`.
    DivDivR(u32, u32, u32),
}

impl Ins {
    /// The fused instruction `o(i(a, b), c)` (`left`) or `o(c, i(a, b))`.
    fn fused(o: Bin, i: Bin, left: bool, a: u32, b: u32, c: u32) -> Ins {
        match (o, i, left) {
            (Bin::Add, Bin::Add, true) => Ins::AddAddL(a, b, c),
            (Bin::Add, Bin::Add, false) => Ins::AddAddR(a, b, c),
            (Bin::Add, Bin::Sub, true) => Ins::AddSubL(a, b, c),
            (Bin::Add, Bin::Sub, false) => Ins::AddSubR(a, b, c),
            (Bin::Add, Bin::Mul, true) => Ins::AddMulL(a, b, c),
            (Bin::Add, Bin::Mul, false) => Ins::AddMulR(a, b, c),
            (Bin::Add, Bin::Div, true) => Ins::AddDivL(a, b, c),
            (Bin::Add, Bin::Div, false) => Ins::AddDivR(a, b, c),
            (Bin::Sub, Bin::Add, true) => Ins::SubAddL(a, b, c),
            (Bin::Sub, Bin::Add, false) => Ins::SubAddR(a, b, c),
            (Bin::Sub, Bin::Sub, true) => Ins::SubSubL(a, b, c),
            (Bin::Sub, Bin::Sub, false) => Ins::SubSubR(a, b, c),
            (Bin::Sub, Bin::Mul, true) => Ins::SubMulL(a, b, c),
            (Bin::Sub, Bin::Mul, false) => Ins::SubMulR(a, b, c),
            (Bin::Sub, Bin::Div, true) => Ins::SubDivL(a, b, c),
            (Bin::Sub, Bin::Div, false) => Ins::SubDivR(a, b, c),
            (Bin::Mul, Bin::Add, true) => Ins::MulAddL(a, b, c),
            (Bin::Mul, Bin::Add, false) => Ins::MulAddR(a, b, c),
            (Bin::Mul, Bin::Sub, true) => Ins::MulSubL(a, b, c),
            (Bin::Mul, Bin::Sub, false) => Ins::MulSubR(a, b, c),
            (Bin::Mul, Bin::Mul, true) => Ins::MulMulL(a, b, c),
            (Bin::Mul, Bin::Mul, false) => Ins::MulMulR(a, b, c),
            (Bin::Mul, Bin::Div, true) => Ins::MulDivL(a, b, c),
            (Bin::Mul, Bin::Div, false) => Ins::MulDivR(a, b, c),
            (Bin::Div, Bin::Add, true) => Ins::DivAddL(a, b, c),
            (Bin::Div, Bin::Add, false) => Ins::DivAddR(a, b, c),
            (Bin::Div, Bin::Sub, true) => Ins::DivSubL(a, b, c),
            (Bin::Div, Bin::Sub, false) => Ins::DivSubR(a, b, c),
            (Bin::Div, Bin::Mul, true) => Ins::DivMulL(a, b, c),
            (Bin::Div, Bin::Mul, false) => Ins::DivMulR(a, b, c),
            (Bin::Div, Bin::Div, true) => Ins::DivDivL(a, b, c),
            (Bin::Div, Bin::Div, false) => Ins::DivDivR(a, b, c),
            _ => unreachable!("only + - * / fuse"),
        }
    }

    /// The fused instruction `o(u(a), c)` (`left`) or `o(c, u(a))`.
    fn fused_unary(o: Bin, u: Un, left: bool, a: u32, c: u32) -> Ins {
        match (o, u, left) {
            (Bin::Add, Un::Neg, true) => Ins::AddNegL(a, c),
            (Bin::Add, Un::Neg, false) => Ins::AddNegR(a, c),
            (Bin::Add, Un::Abs, true) => Ins::AddAbsL(a, c),
            (Bin::Add, Un::Abs, false) => Ins::AddAbsR(a, c),
            (Bin::Add, Un::Sqrt, true) => Ins::AddSqrtL(a, c),
            (Bin::Add, Un::Sqrt, false) => Ins::AddSqrtR(a, c),
            (Bin::Add, Un::Sign, true) => Ins::AddSignL(a, c),
            (Bin::Add, Un::Sign, false) => Ins::AddSignR(a, c),
            (Bin::Sub, Un::Neg, true) => Ins::SubNegL(a, c),
            (Bin::Sub, Un::Neg, false) => Ins::SubNegR(a, c),
            (Bin::Sub, Un::Abs, true) => Ins::SubAbsL(a, c),
            (Bin::Sub, Un::Abs, false) => Ins::SubAbsR(a, c),
            (Bin::Sub, Un::Sqrt, true) => Ins::SubSqrtL(a, c),
            (Bin::Sub, Un::Sqrt, false) => Ins::SubSqrtR(a, c),
            (Bin::Sub, Un::Sign, true) => Ins::SubSignL(a, c),
            (Bin::Sub, Un::Sign, false) => Ins::SubSignR(a, c),
            (Bin::Mul, Un::Neg, true) => Ins::MulNegL(a, c),
            (Bin::Mul, Un::Neg, false) => Ins::MulNegR(a, c),
            (Bin::Mul, Un::Abs, true) => Ins::MulAbsL(a, c),
            (Bin::Mul, Un::Abs, false) => Ins::MulAbsR(a, c),
            (Bin::Mul, Un::Sqrt, true) => Ins::MulSqrtL(a, c),
            (Bin::Mul, Un::Sqrt, false) => Ins::MulSqrtR(a, c),
            (Bin::Mul, Un::Sign, true) => Ins::MulSignL(a, c),
            (Bin::Mul, Un::Sign, false) => Ins::MulSignR(a, c),
            (Bin::Div, Un::Neg, true) => Ins::DivNegL(a, c),
            (Bin::Div, Un::Neg, false) => Ins::DivNegR(a, c),
            (Bin::Div, Un::Abs, true) => Ins::DivAbsL(a, c),
            (Bin::Div, Un::Abs, false) => Ins::DivAbsR(a, c),
            (Bin::Div, Un::Sqrt, true) => Ins::DivSqrtL(a, c),
            (Bin::Div, Un::Sqrt, false) => Ins::DivSqrtR(a, c),
            (Bin::Div, Un::Sign, true) => Ins::DivSignL(a, c),
            (Bin::Div, Un::Sign, false) => Ins::DivSignR(a, c),
            _ => unreachable!("only - abs sqrt sign fuse into + - * /"),
        }
    }

    /// `op` with its register arguments mapped to operand indices by `at`; `None` for a
    /// constant, input, parameter or state (read in place, no instruction).
    fn of(op: &Op, at: impl Fn(Reg) -> u32) -> Option<Ins> {
        Some(match *op {
            Op::Const(_) | Op::Input(_) | Op::Param(_) | Op::State(_) => return None,
            Op::Un(u, a) => {
                let a = at(a);
                match u {
                    Un::Neg => Ins::Neg(a),
                    Un::Abs => Ins::Abs(a),
                    Un::Sqrt => Ins::Sqrt(a),
                    Un::Exp => Ins::Exp(a),
                    Un::Ln => Ins::Ln(a),
                    Un::Sin => Ins::Sin(a),
                    Un::Cos => Ins::Cos(a),
                    Un::Tan => Ins::Tan(a),
                    Un::Tanh => Ins::Tanh(a),
                    Un::Sign => Ins::Sign(a),
                    Un::Not => Ins::Not(a),
                }
            }
            Op::Bin(b, x, y) => {
                let (x, y) = (at(x), at(y));
                match b {
                    Bin::Add => Ins::Add(x, y),
                    Bin::Sub => Ins::Sub(x, y),
                    Bin::Mul => Ins::Mul(x, y),
                    Bin::Div => Ins::Div(x, y),
                    Bin::Min => Ins::Min(x, y),
                    Bin::Max => Ins::Max(x, y),
                    Bin::Atan2 => Ins::Atan2(x, y),
                    Bin::Pow => Ins::Pow(x, y),
                    Bin::Lt => Ins::Lt(x, y),
                    Bin::Le => Ins::Le(x, y),
                    Bin::Gt => Ins::Gt(x, y),
                    Bin::Ge => Ins::Ge(x, y),
                    Bin::Eq => Ins::Eq(x, y),
                    Bin::Ne => Ins::Ne(x, y),
                    Bin::And => Ins::And(x, y),
                    Bin::Or => Ins::Or(x, y),
                }
            }
            Op::Select(c, a, b) => Ins::Select(at(c), at(a), at(b)),
        })
    }
}

impl Program {
    /// The program with the operations no root needs removed (registers renumbered, order kept).
    pub fn pruned(tape: Tape, roots: Vec<Reg>) -> Program {
        let n = tape.ops.len();
        let mut live = vec![false; n];
        for &r in &roots {
            live[r as usize] = true;
        }
        for i in (0..n).rev() {
            if live[i] {
                for a in tape.ops[i].args() {
                    live[a as usize] = true;
                }
            }
        }
        let mut map = vec![Reg::MAX; n];
        let mut ops = Vec::new();
        for (i, op) in tape.ops.into_iter().enumerate() {
            if !live[i] {
                continue;
            }
            let m = |r: Reg| map[r as usize];
            let op = match op {
                Op::Un(u, a) => Op::Un(u, m(a)),
                Op::Bin(b, x, y) => Op::Bin(b, m(x), m(y)),
                Op::Select(c, a, b) => Op::Select(m(c), m(a), m(b)),
                o => o,
            };
            map[i] = ops.len() as Reg;
            ops.push(op);
        }
        let tape = Tape { ops };
        let roots: Vec<Reg> = roots.iter().map(|&r| map[r as usize]).collect();
        let fused = Fusion::of(&tape, &roots);
        let (at, layout) = allocate(&tape, &roots, &fused);
        let code = tape
            .ops
            .iter()
            .enumerate()
            .filter(|(i, _)| !fused.absorbed[*i])
            .filter_map(|(i, op)| {
                let g = |r: Reg| at[r as usize];
                let ins = match (*op, fused.inner[i]) {
                    (Op::Select(_, a, b), Some((c, _))) => {
                        let Op::Bin(cmp, p, q) = tape.ops[c as usize] else {
                            unreachable!("a fused condition is a comparison")
                        };
                        let (p, q, a, b) = (g(p), g(q), g(a), g(b));
                        match cmp {
                            Bin::Lt => Ins::SelLt(p, q, a, b),
                            Bin::Le => Ins::SelLe(p, q, a, b),
                            Bin::Gt => Ins::SelGt(p, q, a, b),
                            Bin::Ge => Ins::SelGe(p, q, a, b),
                            Bin::Eq => Ins::SelEq(p, q, a, b),
                            _ => Ins::SelNe(p, q, a, b),
                        }
                    }
                    (Op::Un(Un::Sqrt, _), Some((a, _))) => {
                        let Op::Un(Un::Abs, x) = tape.ops[a as usize] else {
                            unreachable!("a fused square root reads an abs")
                        };
                        Ins::SqrtAbs(g(x))
                    }
                    (Op::Bin(o, x, y), Some((r, left))) => {
                        let c = if left { y } else { x };
                        match tape.ops[r as usize] {
                            Op::Bin(inner, a, b) => Ins::fused(o, inner, left, g(a), g(b), g(c)),
                            Op::Un(u, a) => Ins::fused_unary(o, u, left, g(a), g(c)),
                            _ => unreachable!("an absorbed operand is an arithmetic operation"),
                        }
                    }
                    _ => Ins::of(op, |r| at[r as usize])?,
                };
                Some((ins, at[i]))
            })
            .collect();
        let loads: Vec<(Op, u32)> = tape
            .ops
            .iter()
            .zip(&at)
            .filter(|(op, _)| op.is_leaf() && !matches!(op, Op::Const(_)))
            .map(|(op, &a)| (*op, a))
            .collect();
        let consts = tape
            .ops
            .iter()
            .zip(&at)
            .filter_map(|(op, &a)| match op {
                Op::Const(x) => Some((*x, a)),
                _ => None,
            })
            .collect();
        Program {
            roots,
            tape,
            at,
            layout,
            code,
            loads,
            consts,
        }
    }

    /// Whether the program reads input slot `i`.
    pub fn reads_input(&self, i: usize) -> bool {
        self.tape
            .ops
            .iter()
            .any(|o| matches!(o, Op::Input(k) if *k as usize == i))
    }
}

/// A parameter of a law: its default and its range.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamDef {
    pub name: String,
    pub default: f64,
    pub lo: f64,
    pub hi: f64,
}

/// A controller state and how it is updated.
#[derive(Debug, Clone, PartialEq)]
pub struct StateDef {
    pub name: String,
    /// Index into `Law::main.roots` of its `der` (continuous update), if any.
    pub der: Option<usize>,
    /// Index into `Law::main.roots` of its `on_sample` (discrete update), if any.
    pub on_sample: Option<usize>,
}

/// A checked law.
#[derive(Debug, Clone, PartialEq)]
pub struct Law {
    pub params: Vec<ParamDef>,
    pub states: Vec<StateDef>,
    /// Roots: `tau_u, tau_q, tau_r`, then the `der` and `on_sample` updates of the states, then
    /// the `breach` conditions.
    pub main: Program,
    /// Index into `main.roots` of the `breach` condition of channel (rho, theta, psi), if any.
    pub breach: [Option<usize>; 3],
    /// Roots: the initial value of each state, in state order. Reads no state.
    pub init: Program,
    /// Bit `i` set where `main` or `init` reads input slot `i` (the inputs a back end must
    /// compute).
    pub reads: u64,
}

impl Law {
    /// The slot of parameter `name`.
    pub fn param(&self, name: &str) -> Option<usize> {
        self.params.iter().position(|p| p.name == name)
    }

    /// Whether the law reads input slot `i`.
    #[inline(always)]
    pub fn reads(&self, i: usize) -> bool {
        self.reads >> i & 1 == 1
    }

    /// Whether the law declares a barrier (a `breach` condition) in some channel.
    pub fn has_barrier(&self) -> bool {
        self.breach.iter().any(|b| b.is_some())
    }
}
