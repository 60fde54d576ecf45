//! The syntax of a law file (docs/laws.md): one statement per line,
//!
//! ```text
//! param NAME = NUMBER in [LO, HI]
//! let NAME = EXPR
//! state NAME = EXPR          # the initial value (may read the inputs at t = 0)
//! der NAME = EXPR            # continuous update of a state
//! on_sample NAME = EXPR      # discrete update of a state at each control sample
//! out tau_u = EXPR           # also tau_q, tau_r
//! breach rho = COND          # also theta, psi: the run stops as barrier_breached where COND
//! ```
//!
//! Expressions: numbers, names, `+ - * / ^`, unary `-`, comparisons `< <= > >= == !=`, `&& || !`,
//! calls `f(a, b)` and bounded sums `sum(i in 0..25, EXPR)`. Precedence, loosest first: `||`,
//! `&&`, comparisons (not chained), `+ -`, `* /`, unary `- !`, `^` (right-associative, so
//! `-x^2 = -(x^2)`). A line that ends with an operator or a comma goes on to the next.

use super::error::{LawError, Span};
use super::lexer::{lex, Tok};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnOp {
    Neg,
    Not,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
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

impl BinOp {
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::And => "&&",
            BinOp::Or => "||",
        }
    }
}

/// An expression with the position of its first character.
#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    pub span: Span,
    pub kind: ExprKind,
}

#[derive(Debug, Clone, PartialEq)]
pub enum ExprKind {
    Num(f64),
    Name(String),
    Call(String, Vec<Expr>),
    /// `sum(var in lo..hi, body)`: `var` takes `lo, lo + 1, .., hi - 1`.
    Sum {
        var: String,
        lo: i64,
        hi: i64,
        body: Box<Expr>,
    },
    Unary(UnOp, Box<Expr>),
    Binary(BinOp, Box<Expr>, Box<Expr>),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StmtKind {
    Let,
    State,
    Der,
    OnSample,
    Out,
    Breach,
}

impl StmtKind {
    pub fn keyword(self) -> &'static str {
        match self {
            StmtKind::Let => "let",
            StmtKind::State => "state",
            StmtKind::Der => "der",
            StmtKind::OnSample => "on_sample",
            StmtKind::Out => "out",
            StmtKind::Breach => "breach",
        }
    }
}

/// One statement.
#[derive(Debug, Clone, PartialEq)]
pub enum Stmt {
    Param {
        span: Span,
        name: String,
        name_span: Span,
        value: f64,
        lo: f64,
        hi: f64,
    },
    Def {
        kind: StmtKind,
        span: Span,
        name: String,
        name_span: Span,
        expr: Expr,
    },
}

/// The statement keywords.
pub const KEYWORDS: [&str; 7] = ["param", "let", "state", "der", "on_sample", "out", "breach"];

struct Parser {
    toks: Vec<(Tok, Span)>,
    pos: usize,
}

type R<T> = Result<T, LawError>;

impl Parser {
    fn peek(&self) -> &Tok {
        &self.toks[self.pos].0
    }
    fn span(&self) -> Span {
        self.toks[self.pos].1
    }
    fn bump(&mut self) -> (Tok, Span) {
        let t = self.toks[self.pos].clone();
        if self.pos + 1 < self.toks.len() {
            self.pos += 1;
        }
        t
    }
    fn skip_newlines(&mut self) {
        while *self.peek() == Tok::Newline {
            self.bump();
        }
    }
    fn expect(&mut self, want: Tok, what: &str) -> R<Span> {
        if *self.peek() == want {
            Ok(self.bump().1)
        } else {
            Err(LawError::new(
                self.span(),
                format!("expected {what}, found {}", self.peek().describe()),
            ))
        }
    }
    fn ident(&mut self, what: &str) -> R<(String, Span)> {
        match self.peek().clone() {
            Tok::Ident(s) => {
                let sp = self.bump().1;
                Ok((s, sp))
            }
            t => Err(LawError::new(
                self.span(),
                format!("expected {what}, found {}", t.describe()),
            )),
        }
    }

    fn statement(&mut self) -> R<Stmt> {
        let (kw, span) =
            self.ident("a statement (param, let, state, der, on_sample, out or breach)")?;
        let kind = match kw.as_str() {
            "param" => return self.param(span),
            "let" => StmtKind::Let,
            "state" => StmtKind::State,
            "der" => StmtKind::Der,
            "on_sample" => StmtKind::OnSample,
            "out" => StmtKind::Out,
            "breach" => StmtKind::Breach,
            other => {
                let mut e = LawError::new(span, format!("`{other}` does not start a statement"));
                e = match super::error::did_you_mean(other, KEYWORDS) {
                    Some(h) => e.hint(h),
                    None => e.hint(
                        "a statement starts with param, let, state, der, on_sample, out or breach",
                    ),
                };
                return Err(e);
            }
        };
        let (name, name_span) = self.ident("a name")?;
        self.expect(Tok::Assign, "`=`")?;
        let expr = self.expr()?;
        Ok(Stmt::Def {
            kind,
            span,
            name,
            name_span,
            expr,
        })
    }

    fn signed_number(&mut self, what: &str) -> R<f64> {
        let neg = if *self.peek() == Tok::Minus {
            self.bump();
            true
        } else {
            false
        };
        let x = match self.peek().clone() {
            Tok::Num(x) => x,
            Tok::Ident(s) if s == "inf" => f64::INFINITY,
            t => {
                return Err(LawError::new(
                    self.span(),
                    format!("expected {what}, found {}", t.describe()),
                )
                .hint("a parameter's value and range are plain numbers (`inf` for no bound)"))
            }
        };
        self.bump();
        Ok(if neg { -x } else { x })
    }

    fn param(&mut self, span: Span) -> R<Stmt> {
        let (name, name_span) = self.ident("the parameter's name")?;
        self.expect(Tok::Assign, "`=`")?;
        let value = self.signed_number("the parameter's default value")?;
        let in_span = self.span();
        match self.peek() {
            Tok::Ident(s) if s == "in" => {
                self.bump();
            }
            t => {
                return Err(LawError::new(
                    in_span,
                    format!("expected `in [LO, HI]`, found {}", t.describe()),
                )
                .hint(format!(
                    "every parameter has a range: `param {name} = {value} in [LO, HI]`"
                )))
            }
        }
        self.expect(Tok::LBracket, "`[`")?;
        let lo = self.signed_number("the lower bound")?;
        self.expect(Tok::Comma, "`,`")?;
        let hi = self.signed_number("the upper bound")?;
        self.expect(Tok::RBracket, "`]`")?;
        Ok(Stmt::Param {
            span,
            name,
            name_span,
            value,
            lo,
            hi,
        })
    }

    fn expr(&mut self) -> R<Expr> {
        self.binary(0)
    }

    /// Precedence climbing over the binary levels: 0 `||`, 1 `&&`, 2 comparisons, 3 `+ -`, 4 `* /`.
    fn binary(&mut self, level: u8) -> R<Expr> {
        if level == 5 {
            return self.unary();
        }
        let mut lhs = self.binary(level + 1)?;
        loop {
            let op = match (level, self.peek()) {
                (0, Tok::OrOr) => BinOp::Or,
                (1, Tok::AndAnd) => BinOp::And,
                (2, Tok::Lt) => BinOp::Lt,
                (2, Tok::Le) => BinOp::Le,
                (2, Tok::Gt) => BinOp::Gt,
                (2, Tok::Ge) => BinOp::Ge,
                (2, Tok::EqEq) => BinOp::Eq,
                (2, Tok::Ne) => BinOp::Ne,
                (3, Tok::Plus) => BinOp::Add,
                (3, Tok::Minus) => BinOp::Sub,
                (4, Tok::Star) => BinOp::Mul,
                (4, Tok::Slash) => BinOp::Div,
                _ => return Ok(lhs),
            };
            let sp = self.bump().1;
            self.skip_newlines();
            let rhs = self.binary(level + 1)?;
            if level == 2 {
                if let Tok::Lt | Tok::Le | Tok::Gt | Tok::Ge | Tok::EqEq | Tok::Ne = self.peek() {
                    return Err(LawError::new(self.span(), "comparisons do not chain")
                        .hint("write `a < b && b < c`"));
                }
            }
            let span = lhs.span;
            let _ = sp;
            lhs = Expr {
                span,
                kind: ExprKind::Binary(op, Box::new(lhs), Box::new(rhs)),
            };
        }
    }

    fn unary(&mut self) -> R<Expr> {
        let span = self.span();
        let op = match self.peek() {
            Tok::Minus => UnOp::Neg,
            Tok::Bang => UnOp::Not,
            _ => return self.power(),
        };
        self.bump();
        let a = self.unary()?;
        Ok(Expr {
            span,
            kind: ExprKind::Unary(op, Box::new(a)),
        })
    }

    fn power(&mut self) -> R<Expr> {
        let base = self.primary()?;
        if *self.peek() == Tok::Caret {
            self.bump();
            self.skip_newlines();
            let exp = self.unary()?;
            let span = base.span;
            return Ok(Expr {
                span,
                kind: ExprKind::Binary(BinOp::Pow, Box::new(base), Box::new(exp)),
            });
        }
        Ok(base)
    }

    fn int(&mut self, what: &str) -> R<i64> {
        let neg = if *self.peek() == Tok::Minus {
            self.bump();
            true
        } else {
            false
        };
        match self.peek().clone() {
            Tok::Num(x) if x.fract() == 0.0 && x.abs() < 1e9 => {
                self.bump();
                Ok(if neg { -(x as i64) } else { x as i64 })
            }
            t => Err(LawError::new(
                self.span(),
                format!("expected {what} (a whole number), found {}", t.describe()),
            )
            .hint("a sum runs over a constant range: `sum(i in 0..25, ...)`")),
        }
    }

    fn primary(&mut self) -> R<Expr> {
        let (tok, span) = (self.peek().clone(), self.span());
        match tok {
            Tok::Num(x) => {
                self.bump();
                Ok(Expr {
                    span,
                    kind: ExprKind::Num(x),
                })
            }
            Tok::LParen => {
                self.bump();
                let e = self.expr()?;
                self.expect(Tok::RParen, "`)`")?;
                Ok(e)
            }
            Tok::Ident(name) => {
                self.bump();
                if *self.peek() != Tok::LParen {
                    return Ok(Expr {
                        span,
                        kind: ExprKind::Name(name),
                    });
                }
                self.bump();
                if name == "sum" {
                    let (var, _) = self.ident("the index of the sum")?;
                    match self.peek() {
                        Tok::Ident(s) if s == "in" => {
                            self.bump();
                        }
                        t => {
                            return Err(LawError::new(
                                self.span(),
                                format!("expected `in`, found {}", t.describe()),
                            )
                            .hint("a sum reads `sum(i in 0..25, EXPR)`"))
                        }
                    }
                    let lo = self.int("the first index")?;
                    self.expect(Tok::DotDot, "`..`")?;
                    let hi = self.int("the end of the range")?;
                    self.expect(Tok::Comma, "`,`")?;
                    let body = self.expr()?;
                    self.expect(Tok::RParen, "`)`")?;
                    return Ok(Expr {
                        span,
                        kind: ExprKind::Sum {
                            var,
                            lo,
                            hi,
                            body: Box::new(body),
                        },
                    });
                }
                let mut args = Vec::new();
                if *self.peek() != Tok::RParen {
                    loop {
                        args.push(self.expr()?);
                        if *self.peek() == Tok::Comma {
                            self.bump();
                            continue;
                        }
                        break;
                    }
                }
                self.expect(Tok::RParen, "`,` or `)`")?;
                Ok(Expr {
                    span,
                    kind: ExprKind::Call(name, args),
                })
            }
            t => Err(LawError::new(
                span,
                format!("expected an expression, found {}", t.describe()),
            )),
        }
    }
}

/// The statements of `src`, or the first syntax error.
pub fn parse(src: &str) -> Result<Vec<Stmt>, LawError> {
    let toks = lex(src)?;
    let mut p = Parser { toks, pos: 0 };
    let mut out = Vec::new();
    loop {
        p.skip_newlines();
        if *p.peek() == Tok::Eof {
            return Ok(out);
        }
        let s = p.statement()?;
        match p.peek() {
            Tok::Newline | Tok::Eof => {}
            t => {
                return Err(LawError::new(
                    p.span(),
                    format!("expected the end of the statement, found {}", t.describe()),
                )
                .hint("one statement per line; is an operator missing?"))
            }
        }
        out.push(s);
    }
}
