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

/// A tape with the registers it delivers.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Program {
    pub tape: Tape,
    pub roots: Vec<Reg>,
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
        Program {
            roots: roots.iter().map(|&r| map[r as usize]).collect(),
            tape: Tape { ops },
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
