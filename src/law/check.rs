//! From statements to a checked [`Law`]: names resolved, types checked (numbers and conditions),
//! `let`s ordered by their dependencies (cycles refused), sums unrolled, and the two tapes built.

use std::collections::HashMap;

use super::error::{did_you_mean, LawError, Span};
use super::inputs::{input_slot, CHANNELS, INPUTS, MAX_PARAMS, MAX_STATES, OUTPUTS};
use super::ir::{Bin, Builder, Law, Op, ParamDef, Program, Reg, StateDef, Un};
use super::parse::{BinOp, Expr, ExprKind, Stmt, StmtKind, UnOp};

/// The functions: name and number of arguments.
pub const FUNCTIONS: [(&str, usize); 16] = [
    ("sin", 1),
    ("cos", 1),
    ("tan", 1),
    ("atan2", 2),
    ("sqrt", 1),
    ("exp", 1),
    ("ln", 1),
    ("abs", 1),
    ("sign", 1),
    ("min", 2),
    ("max", 2),
    ("clamp", 3),
    ("tanh", 1),
    ("pow", 2),
    ("select", 3),
    ("sum", 2),
];

/// Built-in constants.
pub const CONSTANTS: [(&str, f64); 1] = [("pi", std::f64::consts::PI)];

/// The most terms of one `sum`, and the most operations of a tape.
pub const MAX_SUM_TERMS: i64 = 1024;
pub const MAX_OPS: usize = 1 << 16;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ty {
    Num,
    Cond,
}

struct Decls<'a> {
    params: Vec<(ParamDef, Span)>,
    lets: Vec<(&'a str, &'a Expr, Span)>,
    states: Vec<(&'a str, &'a Expr, Span)>,
    ders: HashMap<&'a str, &'a Expr>,
    samples: HashMap<&'a str, &'a Expr>,
    outs: [Option<&'a Expr>; 3],
    breach: [Option<&'a Expr>; 3],
}

/// What a name means.
#[derive(Debug, Clone, Copy, PartialEq)]
enum What {
    Param(usize),
    Let(usize),
    State(usize),
}

impl What {
    fn describe(self) -> &'static str {
        match self {
            What::Param(_) => "a parameter",
            What::Let(_) => "a let",
            What::State(_) => "a state",
        }
    }
}

/// Checks `stmts` and builds the law, or gives every problem found.
pub fn check(stmts: &[Stmt], end: Span) -> Result<Law, Vec<LawError>> {
    let mut errs = Vec::new();
    let mut d = Decls {
        params: Vec::new(),
        lets: Vec::new(),
        states: Vec::new(),
        ders: HashMap::new(),
        samples: HashMap::new(),
        outs: [None; 3],
        breach: [None; 3],
    };
    let mut names: HashMap<String, (What, Span)> = HashMap::new();
    let fn_names: Vec<&str> = FUNCTIONS.iter().map(|f| f.0).collect();
    // Declarations: params, lets, states.
    for s in stmts {
        let (name, name_span, what) = match s {
            Stmt::Param {
                name,
                name_span,
                value,
                lo,
                hi,
                ..
            } => {
                if !(lo <= hi) {
                    errs.push(
                        LawError::new(
                            *name_span,
                            format!("the range of `{name}` is empty: [{lo}, {hi}]"),
                        )
                        .hint("write the range as [LO, HI] with LO <= HI"),
                    );
                } else if !(lo <= value && value <= hi && value.is_finite()) {
                    errs.push(
                        LawError::new(
                            *name_span,
                            format!(
                                "the default {value} of `{name}` is outside its range [{lo}, {hi}]"
                            ),
                        )
                        .hint("a parameter's default must be finite and in its range"),
                    );
                }
                d.params.push((
                    ParamDef {
                        name: name.clone(),
                        default: *value,
                        lo: *lo,
                        hi: *hi,
                    },
                    *name_span,
                ));
                (name, *name_span, What::Param(d.params.len() - 1))
            }
            Stmt::Def {
                kind: StmtKind::Let,
                name,
                name_span,
                expr,
                ..
            } => {
                d.lets.push((name, expr, *name_span));
                (name, *name_span, What::Let(d.lets.len() - 1))
            }
            Stmt::Def {
                kind: StmtKind::State,
                name,
                name_span,
                expr,
                ..
            } => {
                d.states.push((name, expr, *name_span));
                (name, *name_span, What::State(d.states.len() - 1))
            }
            _ => continue,
        };
        if input_slot(name).is_some() {
            errs.push(
                LawError::new(
                    name_span,
                    format!("`{name}` is an input and cannot be assigned"),
                )
                .hint("inputs are read-only (docs/laws.md); choose another name"),
            );
        } else if fn_names.contains(&name.as_str()) || CONSTANTS.iter().any(|c| c.0 == name) {
            errs.push(
                LawError::new(name_span, format!("`{name}` is a built-in name"))
                    .hint("choose another name"),
            );
        } else if let Some((w, sp)) = names.get(name) {
            errs.push(
                LawError::new(
                    name_span,
                    format!("`{name}` is already {} (line {})", w.describe(), sp.line),
                )
                .hint("every name is declared once"),
            );
        } else {
            names.insert(name.clone(), (what, name_span));
        }
    }
    if d.params.len() > MAX_PARAMS {
        errs.push(
            LawError::new(
                d.params[MAX_PARAMS].1,
                format!("more than {MAX_PARAMS} parameters"),
            )
            .hint(format!(
                "a law has at most {MAX_PARAMS} parameters; write fixed numbers as `let`"
            )),
        );
    }
    if d.states.len() > MAX_STATES {
        errs.push(
            LawError::new(d.states[MAX_STATES].2, format!("more than {MAX_STATES} states"))
                .hint(format!("a law has at most {MAX_STATES} states (the controller's slots of the simulated state)")),
        );
    }
    // Updates and outputs.
    let mut out_spans: [Option<Span>; 3] = [None; 3];
    for s in stmts {
        let Stmt::Def {
            kind,
            name,
            name_span,
            expr,
            ..
        } = s
        else {
            continue;
        };
        match kind {
            StmtKind::Der | StmtKind::OnSample => {
                let kw = kind.keyword();
                if input_slot(name).is_some() {
                    errs.push(
                        LawError::new(*name_span, format!("`{name}` is an input and cannot be assigned"))
                            .hint(format!("`{kw}` updates a controller state: declare one with `state NAME = VALUE`")),
                    );
                    continue;
                }
                match names.get(name.as_str()) {
                    Some((What::State(_), _)) => {}
                    Some((w, _)) => {
                        errs.push(
                            LawError::new(
                                *name_span,
                                format!("`{name}` is {}, not a state", w.describe()),
                            )
                            .hint(format!(
                                "`{kw}` updates a state declared with `state {name} = VALUE`"
                            )),
                        );
                        continue;
                    }
                    None => {
                        errs.push(
                            LawError::new(*name_span, format!("state `{name}` has no initial value"))
                                .hint(format!("declare it with `state {name} = VALUE` (VALUE may read the inputs at t = 0)")),
                        );
                        continue;
                    }
                }
                let map = if *kind == StmtKind::Der {
                    &mut d.ders
                } else {
                    &mut d.samples
                };
                if map.insert(name, expr).is_some() {
                    errs.push(
                        LawError::new(*name_span, format!("a second `{kw} {name}`"))
                            .hint("each state has at most one `der` and one `on_sample`"),
                    );
                }
            }
            StmtKind::Breach => match CHANNELS.iter().position(|o| o == name) {
                Some(j) if d.breach[j].is_some() => errs.push(
                    LawError::new(*name_span, format!("a second `breach {name}`"))
                        .hint("each channel has at most one breach condition; join them with `||`"),
                ),
                Some(j) => d.breach[j] = Some(expr),
                None => {
                    let e = LawError::new(*name_span, format!("`{name}` is not a channel"));
                    errs.push(match did_you_mean(name, CHANNELS) {
                        Some(h) => e.hint(h),
                        None => e.hint("a breach names the channel rho, theta or psi"),
                    });
                }
            },
            StmtKind::Out => match OUTPUTS.iter().position(|o| o == name) {
                Some(j) => {
                    if let Some(sp) = out_spans[j] {
                        errs.push(
                            LawError::new(
                                *name_span,
                                format!("output `{name}` is set twice (first on line {})", sp.line),
                            )
                            .hint("set each output once; use `let` for intermediate values"),
                        );
                    } else {
                        out_spans[j] = Some(*name_span);
                        d.outs[j] = Some(expr);
                    }
                }
                None => {
                    let e = LawError::new(*name_span, format!("`{name}` is not an output"));
                    errs.push(match did_you_mean(name, OUTPUTS) {
                        Some(h) => e.hint(h),
                        None => e.hint("the outputs are tau_u, tau_q and tau_r"),
                    });
                }
            },
            _ => {}
        }
    }
    for (j, o) in OUTPUTS.iter().enumerate() {
        if out_spans[j].is_none() {
            errs.push(
                LawError::new(end, format!("output `{o}` is missing")).hint(format!(
                    "add `out {o} = EXPR` (write `out {o} = 0` for no input)"
                )),
            );
        }
    }
    for (name, _, sp) in &d.states {
        if !d.ders.contains_key(name) && !d.samples.contains_key(name) {
            errs.push(
                LawError::new(*sp, format!("state `{name}` is never updated")).hint(format!(
                    "add `der {name} = EXPR` or `on_sample {name} = EXPR`"
                )),
            );
        }
    }
    // The let graph: order and cycles.
    let order = let_order(&d, &names, &mut errs);
    if !errs.is_empty() {
        return Err(errs);
    }
    let order = order.expect("no cycle without an error");
    let reads_state = lets_reading_states(&d, &names, &order);

    let mut cx = Lower {
        d: &d,
        names: &names,
        errs: Vec::new(),
        b: Builder::default(),
        memo: HashMap::new(),
        bound: Vec::new(),
        init: None,
        reads_state: &reads_state,
    };
    // The tape in the order of the file (each value's dependencies first): a value is then made
    // near where it is used, which keeps few values live at once in the generated WGSL (what a
    // GPU allocates registers for). The roots are gathered below in the IR's order; lowering an
    // expression again finds the same registers.
    for st in stmts {
        if let Stmt::Def {
            kind, name, expr, ..
        } = st
        {
            match kind {
                StmtKind::Let => {
                    if let Some((What::Let(i), _)) = names.get(name.as_str()) {
                        cx.lower_let(*i);
                    }
                }
                StmtKind::State => {}
                StmtKind::Breach => {
                    if CHANNELS.contains(&name.as_str()) {
                        cx.cond(expr, "a breach");
                    }
                }
                StmtKind::Out => {
                    if OUTPUTS.contains(&name.as_str()) {
                        cx.num(expr, "an output");
                    }
                }
                StmtKind::Der | StmtKind::OnSample => {
                    let what = if *kind == StmtKind::Der {
                        "a state's derivative"
                    } else {
                        "a state's update"
                    };
                    cx.num(expr, what);
                }
            }
        }
    }
    for &i in &order {
        cx.lower_let(i);
    }
    let mut roots = Vec::new();
    for (j, o) in d.outs.iter().enumerate() {
        let e = o.expect("outputs checked");
        let _ = j;
        roots.push(cx.num(e, "an output"));
    }
    let mut states = Vec::new();
    for (name, _, _) in &d.states {
        let der = d.ders.get(name).map(|e| {
            roots.push(cx.num(e, "a state's derivative"));
            roots.len() - 1
        });
        let on_sample = d.samples.get(name).map(|e| {
            roots.push(cx.num(e, "a state's update"));
            roots.len() - 1
        });
        states.push(StateDef {
            name: name.to_string(),
            der,
            on_sample,
        });
    }
    let mut breach = [None; 3];
    for (j, e) in d.breach.iter().enumerate() {
        if let Some(e) = e {
            roots.push(cx.cond(e, "a breach"));
            breach[j] = Some(roots.len() - 1);
        }
    }
    let main = Program::pruned(std::mem::take(&mut cx.b.tape), roots);
    let mut errs = std::mem::take(&mut cx.errs);

    let mut ci = Lower {
        d: &d,
        names: &names,
        errs: Vec::new(),
        b: Builder::default(),
        memo: HashMap::new(),
        bound: Vec::new(),
        init: Some(""),
        reads_state: &reads_state,
    };
    let mut init_roots = Vec::new();
    for (name, e, _) in &d.states {
        ci.init = Some(name);
        init_roots.push(ci.num(e, "an initial value"));
    }
    let init = Program::pruned(std::mem::take(&mut ci.b.tape), init_roots);
    errs.append(&mut ci.errs);
    for (p, t) in [(&main, "the law"), (&init, "the initial values")] {
        if p.tape.ops.len() > MAX_OPS {
            errs.push(
                LawError::new(
                    end,
                    format!(
                        "{t} takes {} operations, more than {MAX_OPS}",
                        p.tape.ops.len()
                    ),
                )
                .hint("shorten the sums"),
            );
        }
    }
    if !errs.is_empty() {
        errs.sort_by_key(|e| e.span);
        errs.dedup();
        return Err(errs);
    }
    let reads = (0..INPUTS.len())
        .filter(|&i| main.reads_input(i) || init.reads_input(i))
        .fold(0u64, |m, i| m | 1 << i);
    Ok(Law {
        reads,
        params: d.params.into_iter().map(|p| p.0).collect(),
        states,
        main,
        breach,
        init,
    })
}

/// The names `e` reads that are not bound by an enclosing `sum`.
fn free_names<'a>(e: &'a Expr, bound: &mut Vec<&'a str>, out: &mut Vec<(&'a str, Span)>) {
    match &e.kind {
        ExprKind::Num(_) => {}
        ExprKind::Name(n) => {
            if !bound.contains(&n.as_str()) {
                out.push((n, e.span));
            }
        }
        ExprKind::Call(_, args) => args.iter().for_each(|a| free_names(a, bound, out)),
        ExprKind::Sum { var, body, .. } => {
            bound.push(var);
            free_names(body, bound, out);
            bound.pop();
        }
        ExprKind::Unary(_, a) => free_names(a, bound, out),
        ExprKind::Binary(_, a, b) => {
            free_names(a, bound, out);
            free_names(b, bound, out);
        }
    }
}

fn let_deps(d: &Decls, names: &HashMap<String, (What, Span)>, i: usize) -> Vec<(usize, Span)> {
    let mut out = Vec::new();
    free_names(d.lets[i].1, &mut Vec::new(), &mut out);
    out.into_iter()
        .filter_map(|(n, sp)| match names.get(n) {
            Some((What::Let(j), _)) => Some((*j, sp)),
            _ => None,
        })
        .collect()
}

/// The lets in an order where each comes after the lets it reads; `None` (with an error for each
/// cycle) if they read each other in a cycle.
fn let_order(
    d: &Decls,
    names: &HashMap<String, (What, Span)>,
    errs: &mut Vec<LawError>,
) -> Option<Vec<usize>> {
    // 0: not seen, 1: on the path, 2: done.
    let n = d.lets.len();
    let mut mark = vec![0u8; n];
    let mut order = Vec::with_capacity(n);
    let mut ok = true;
    #[allow(clippy::too_many_arguments)]
    fn visit(
        i: usize,
        d: &Decls,
        names: &HashMap<String, (What, Span)>,
        mark: &mut [u8],
        path: &mut Vec<usize>,
        order: &mut Vec<usize>,
        errs: &mut Vec<LawError>,
        ok: &mut bool,
    ) {
        mark[i] = 1;
        path.push(i);
        for (j, _) in let_deps(d, names, i) {
            if mark[j] == 1 {
                let start = path.iter().position(|&k| k == j).expect("on the path");
                let mut cyc: Vec<&str> = path[start..].iter().map(|&k| d.lets[k].0).collect();
                cyc.push(d.lets[j].0);
                errs.push(
                    LawError::new(d.lets[j].2, format!("the lets {} read each other in a cycle", cyc.join(" -> ")))
                        .hint("a let may read only lets that do not read it back; a value that depends on its own past is a `state`"),
                );
                *ok = false;
            } else if mark[j] == 0 {
                visit(j, d, names, mark, path, order, errs, ok);
            }
        }
        path.pop();
        mark[i] = 2;
        order.push(i);
    }
    for i in 0..n {
        if mark[i] == 0 {
            visit(
                i,
                d,
                names,
                &mut mark,
                &mut Vec::new(),
                &mut order,
                errs,
                &mut ok,
            );
        }
    }
    ok.then_some(order)
}

/// For each let, the first state it reads (directly or through other lets).
fn lets_reading_states(
    d: &Decls,
    names: &HashMap<String, (What, Span)>,
    order: &[usize],
) -> Vec<Option<usize>> {
    let mut r: Vec<Option<usize>> = vec![None; d.lets.len()];
    for &i in order {
        let mut out = Vec::new();
        free_names(d.lets[i].1, &mut Vec::new(), &mut out);
        for (n, _) in out {
            let s = match names.get(n) {
                Some((What::State(s), _)) => Some(*s),
                Some((What::Let(j), _)) => r[*j],
                _ => None,
            };
            if r[i].is_none() {
                r[i] = s;
            }
        }
    }
    r
}

struct Lower<'a, 'b> {
    d: &'b Decls<'a>,
    names: &'b HashMap<String, (What, Span)>,
    errs: Vec<LawError>,
    b: Builder,
    memo: HashMap<usize, (Reg, Ty)>,
    /// The enclosing sums' indices and their current values.
    bound: Vec<(&'a str, Reg)>,
    /// Lowering the initial value of this state (no state may be read).
    init: Option<&'a str>,
    reads_state: &'b [Option<usize>],
}

impl<'a> Lower<'a, '_> {
    fn dummy(&mut self) -> Reg {
        self.b.push(Op::Const(0.0))
    }

    fn lower_let(&mut self, i: usize) -> (Reg, Ty) {
        if let Some(&v) = self.memo.get(&i) {
            return v;
        }
        let saved = std::mem::take(&mut self.bound);
        let v = self.expr(self.d.lets[i].1);
        self.bound = saved;
        self.memo.insert(i, v);
        v
    }

    /// `e` as a number (`what` says where it is needed).
    fn num(&mut self, e: &'a Expr, what: &str) -> Reg {
        let (r, t) = self.expr(e);
        if t == Ty::Cond {
            self.errs.push(
                LawError::new(e.span, format!("a condition where {what} needs a number")).hint(
                    "a comparison is true or false; use `select(COND, A, B)` to choose a number",
                ),
            );
        }
        r
    }

    /// `e` as a condition.
    fn cond(&mut self, e: &'a Expr, what: &str) -> Reg {
        let (r, t) = self.expr(e);
        if t == Ty::Num {
            self.errs.push(
                LawError::new(e.span, format!("a number where {what} needs a condition"))
                    .hint("write a comparison, e.g. `x > 0` or `x != 0`"),
            );
        }
        r
    }

    fn expr(&mut self, e: &'a Expr) -> (Reg, Ty) {
        match &e.kind {
            ExprKind::Num(x) => (self.b.push(Op::Const(*x)), Ty::Num),
            ExprKind::Name(n) => self.name(n, e.span),
            ExprKind::Unary(UnOp::Neg, a) => {
                let a = self.num(a, "`-`");
                (self.b.push(Op::Un(Un::Neg, a)), Ty::Num)
            }
            ExprKind::Unary(UnOp::Not, a) => {
                let a = self.cond(a, "`!`");
                (self.b.push(Op::Un(Un::Not, a)), Ty::Cond)
            }
            ExprKind::Binary(op, a, b) => self.binary(*op, a, b),
            ExprKind::Sum { var, lo, hi, body } => {
                let mut acc: Option<Reg> = None;
                if hi <= lo || hi - lo > MAX_SUM_TERMS {
                    self.errs.push(
                        LawError::new(e.span, format!("the range {lo}..{hi} of the sum is empty or longer than {MAX_SUM_TERMS}"))
                            .hint("`sum(i in A..B, ...)` takes i = A, A + 1, .., B - 1 with A < B"),
                    );
                    return (self.dummy(), Ty::Num);
                }
                if input_slot(var).is_some() || self.names.contains_key(var.as_str()) {
                    self.errs.push(
                        LawError::new(
                            e.span,
                            format!("the sum's index `{var}` hides another name"),
                        )
                        .hint("choose an index name that is not an input, parameter, let or state"),
                    );
                    return (self.dummy(), Ty::Num);
                }
                for i in *lo..*hi {
                    let iv = self.b.push(Op::Const(i as f64));
                    self.bound.push((var, iv));
                    let t = self.num(body, "a sum");
                    self.bound.pop();
                    acc = Some(match acc {
                        None => t,
                        Some(s) => self.b.push(Op::Bin(Bin::Add, s, t)),
                    });
                }
                (acc.expect("a non-empty range"), Ty::Num)
            }
            ExprKind::Call(f, args) => self.call(f, args, e.span),
        }
    }

    fn name(&mut self, n: &'a str, span: Span) -> (Reg, Ty) {
        if let Some(&(_, r)) = self.bound.iter().rev().find(|(v, _)| *v == n) {
            return (r, Ty::Num);
        }
        if let Some(c) = CONSTANTS.iter().find(|c| c.0 == n) {
            return (self.b.push(Op::Const(c.1)), Ty::Num);
        }
        if let Some(i) = input_slot(n) {
            return (self.b.push(Op::Input(i as u16)), Ty::Num);
        }
        match self.names.get(n) {
            Some((What::Param(i), _)) => (self.b.push(Op::Param(*i as u16)), Ty::Num),
            Some((What::State(i), _)) => {
                if let Some(s) = self.init {
                    self.errs.push(
                        LawError::new(span, format!("the initial value of state `{s}` reads state `{n}`"))
                            .hint("an initial value may read the inputs (at t = 0), the parameters and lets that read no state"),
                    );
                    return (self.dummy(), Ty::Num);
                }
                (self.b.push(Op::State(*i as u16)), Ty::Num)
            }
            Some((What::Let(i), _)) => {
                if let (Some(s), Some(st)) = (self.init, self.reads_state[*i]) {
                    self.errs.push(
                        LawError::new(span, format!("the initial value of state `{s}` reads let `{n}`, which reads state `{}`", self.d.states[st].0))
                            .hint("an initial value may read the inputs (at t = 0), the parameters and lets that read no state"),
                    );
                    return (self.dummy(), Ty::Num);
                }
                self.lower_let(*i)
            }
            None => {
                let mut cands: Vec<&str> = INPUTS.iter().map(|d| d.name).collect();
                cands.extend(self.names.keys().map(|k| k.as_str()));
                cands.extend(self.bound.iter().map(|b| b.0));
                cands.extend(CONSTANTS.iter().map(|c| c.0));
                let mut err = LawError::new(span, format!("unknown name `{n}`"));
                err = match did_you_mean(n, cands) {
                    Some(h) => err.hint(h),
                    None => err.hint("the inputs are listed in docs/laws.md; declare your own with param, let or state"),
                };
                if let Some((f, _)) = FUNCTIONS.iter().find(|f| f.0 == n) {
                    err = err.hint(format!("`{f}` is a function: write `{f}(...)`"));
                }
                self.errs.push(err);
                (self.dummy(), Ty::Num)
            }
        }
    }

    fn binary(&mut self, op: BinOp, a: &'a Expr, b: &'a Expr) -> (Reg, Ty) {
        let sym = op.symbol();
        let what = format!("`{sym}`");
        let (bin, ty) = match op {
            BinOp::And | BinOp::Or => {
                let x = self.cond(a, &what);
                let y = self.cond(b, &what);
                let k = if op == BinOp::And { Bin::And } else { Bin::Or };
                return (self.b.push(Op::Bin(k, x, y)), Ty::Cond);
            }
            BinOp::Pow => {
                let x = self.num(a, &what);
                let y = self.num(b, &what);
                return (self.pow(x, y), Ty::Num);
            }
            BinOp::Add => (Bin::Add, Ty::Num),
            BinOp::Sub => (Bin::Sub, Ty::Num),
            BinOp::Mul => (Bin::Mul, Ty::Num),
            BinOp::Div => (Bin::Div, Ty::Num),
            BinOp::Lt => (Bin::Lt, Ty::Cond),
            BinOp::Le => (Bin::Le, Ty::Cond),
            BinOp::Gt => (Bin::Gt, Ty::Cond),
            BinOp::Ge => (Bin::Ge, Ty::Cond),
            BinOp::Eq => (Bin::Eq, Ty::Cond),
            BinOp::Ne => (Bin::Ne, Ty::Cond),
        };
        let x = self.num(a, &what);
        let y = self.num(b, &what);
        (self.b.push(Op::Bin(bin, x, y)), ty)
    }

    /// `x^y`: products for a whole constant exponent in [-16, 16], else `exp(y ln x)`.
    fn pow(&mut self, x: Reg, y: Reg) -> Reg {
        if let Some(n) = self.b.constant(y) {
            if n.fract() == 0.0 && n.abs() <= 16.0 {
                let k = n.abs() as u32;
                if k == 0 {
                    return self.b.push(Op::Const(1.0));
                }
                // Left to right: x * x * ... * x.
                let mut p = x;
                for _ in 1..k {
                    p = self.b.push(Op::Bin(Bin::Mul, p, x));
                }
                if n < 0.0 {
                    let one = self.b.push(Op::Const(1.0));
                    p = self.b.push(Op::Bin(Bin::Div, one, p));
                }
                return p;
            }
        }
        self.b.push(Op::Bin(Bin::Pow, x, y))
    }

    fn call(&mut self, f: &'a str, args: &'a [Expr], span: Span) -> (Reg, Ty) {
        let Some(&(_, arity)) = FUNCTIONS.iter().find(|x| x.0 == f) else {
            let e = LawError::new(span, format!("unknown function `{f}`"));
            let names: Vec<&str> = FUNCTIONS.iter().map(|x| x.0).collect();
            self.errs
                .push(match did_you_mean(f, names.iter().copied()) {
                    Some(h) => e.hint(h),
                    None => e.hint(format!("the functions are {}", names.join(", "))),
                });
            return (self.dummy(), Ty::Num);
        };
        if f == "sum" || args.len() != arity {
            let sig = match f {
                "sum" => "sum(i in A..B, EXPR)".to_string(),
                "select" => "select(COND, A, B)".to_string(),
                "clamp" => "clamp(X, LO, HI)".to_string(),
                "atan2" => "atan2(Y, X)".to_string(),
                _ => format!("{f}({})", ["A", "B", "C"][..arity].join(", ")),
            };
            self.errs.push(
                LawError::new(
                    span,
                    format!(
                        "`{f}` takes {arity} argument{}, given {}",
                        if arity == 1 { "" } else { "s" },
                        args.len()
                    ),
                )
                .hint(format!("write {sig}")),
            );
            return (self.dummy(), Ty::Num);
        }
        let what = format!("`{f}`");
        if f == "select" {
            let c = self.cond(&args[0], &what);
            let (a, ta) = self.expr(&args[1]);
            let (b, tb) = self.expr(&args[2]);
            if ta != tb {
                self.errs.push(
                    LawError::new(args[2].span, "the two choices of `select` differ: one is a number, the other a condition")
                        .hint("select(COND, A, B) chooses between two numbers or two conditions"),
                );
            }
            return (self.b.push(Op::Select(c, a, b)), ta);
        }
        let a: Vec<Reg> = args.iter().map(|x| self.num(x, &what)).collect();
        let un = |u| Op::Un(u, a[0]);
        let op = match f {
            "sin" => un(Un::Sin),
            "cos" => un(Un::Cos),
            "tan" => un(Un::Tan),
            "sqrt" => un(Un::Sqrt),
            "exp" => un(Un::Exp),
            "ln" => un(Un::Ln),
            "abs" => un(Un::Abs),
            "sign" => un(Un::Sign),
            "tanh" => un(Un::Tanh),
            "atan2" => Op::Bin(Bin::Atan2, a[0], a[1]),
            "min" => Op::Bin(Bin::Min, a[0], a[1]),
            "max" => Op::Bin(Bin::Max, a[0], a[1]),
            "pow" => return (self.pow(a[0], a[1]), Ty::Num),
            "clamp" => {
                let lo = self.b.push(Op::Bin(Bin::Max, a[0], a[1]));
                Op::Bin(Bin::Min, lo, a[2])
            }
            _ => unreachable!("every function of FUNCTIONS"),
        };
        (self.b.push(op), Ty::Num)
    }
}
