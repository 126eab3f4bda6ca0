//! Expressions as a directed acyclic graph (an arena of nodes with hash-consing), the algebraic
//! simplifications applied while nodes are built, and symbolic differentiation.
//!
//! Every node keeps the span (character positions) of the source text it comes from; a
//! derivative node keeps the span of the node it differentiates, so that a domain error met while
//! evaluating `∂²H/∂x∂y` points at the part of the Hamiltonian that caused it.
//!
//! Derivative rules (`u' = ∂u/∂x_k`, `v` the node itself):
//!
//! ```text
//! (a ± b)' = a' ± b'        (a b)' = a' b + a b'       (a / b)' = a'/b − a b' / b²
//! (a^k)'  = k a^(k−1) a'    (a^b)' = v (b' ln a + b a'/a)
//! √a' = a' / (2 v)   exp' = v a'   ln' = a'/a   sin' = cos a · a'   cos' = −sin a · a'
//! tan' = (1 + v²) a'   sinh' = cosh a · a'   cosh' = sinh a · a'   tanh' = (1 − v²) a'
//! atan' = a' / (1 + a²)   |a|' = sign(a) a'   sign' = 0
//! ```

use std::collections::HashMap;

/// A node index in a [`Graph`].
pub(crate) type Id = u32;

/// Characters `start..end` (0-based, in `char`s) of the source text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct Span {
    pub(crate) start: u32,
    pub(crate) end: u32,
}

/// The functions of one argument an expression may call.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Func {
    /// `sqrt`.
    Sqrt,
    /// `exp`.
    Exp,
    /// `log` (natural logarithm; `ln` is an alias).
    Log,
    /// `sin`.
    Sin,
    /// `cos`.
    Cos,
    /// `tan`.
    Tan,
    /// `sinh`.
    Sinh,
    /// `cosh`.
    Cosh,
    /// `tanh`.
    Tanh,
    /// `atan`.
    Atan,
    /// `abs`.
    Abs,
    /// `sign` (−1, 0, 1; the derivative of `abs`).
    Sign,
}

impl Func {
    /// The function called `name`, if any.
    pub(crate) fn by_name(name: &str) -> Option<Func> {
        Some(match name {
            "sqrt" => Func::Sqrt,
            "exp" => Func::Exp,
            "log" | "ln" => Func::Log,
            "sin" => Func::Sin,
            "cos" => Func::Cos,
            "tan" => Func::Tan,
            "sinh" => Func::Sinh,
            "cosh" => Func::Cosh,
            "tanh" => Func::Tanh,
            "atan" => Func::Atan,
            "abs" => Func::Abs,
            "sign" => Func::Sign,
            _ => return None,
        })
    }

    /// The names accepted, for error messages.
    pub const NAMES: &'static str =
        "sqrt, exp, log (ln), sin, cos, tan, sinh, cosh, tanh, atan, abs, sign";
}

/// One operation, with its constants of type `C`: [`Op`] (values) or [`Key`] (bits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum Node<C> {
    Const(C),
    Var(u32),
    Neg(Id),
    Add(Id, Id),
    Sub(Id, Id),
    Mul(Id, Id),
    Div(Id, Id),
    Powi(Id, i32),
    Pow(Id, Id),
    Call(Func, Id),
}

/// One operation of the graph.
pub(crate) type Op = Node<f64>;

/// The hash-consing key of an [`Op`]: constants by their bits, the arguments of `+` and `·`
/// sorted (so `a + b` and `b + a` share a key).
type Key = Node<u64>;

fn key(op: Op) -> Key {
    match op {
        Op::Const(c) => Key::Const(c.to_bits()),
        Op::Var(i) => Key::Var(i),
        Op::Neg(a) => Key::Neg(a),
        Op::Add(a, b) => Key::Add(a.min(b), a.max(b)),
        Op::Sub(a, b) => Key::Sub(a, b),
        Op::Mul(a, b) => Key::Mul(a.min(b), a.max(b)),
        Op::Div(a, b) => Key::Div(a, b),
        Op::Powi(a, k) => Key::Powi(a, k),
        Op::Pow(a, b) => Key::Pow(a, b),
        Op::Call(f, a) => Key::Call(f, a),
    }
}

/// Why an operation has no value at its arguments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DomainKind {
    /// `a / 0` (or `0^k` with `k < 0`).
    DivisionByZero,
    /// `log(a)` with `a ≤ 0`.
    LogOfNonPositive(f64),
    /// `sqrt(a)` with `a < 0`.
    SqrtOfNegative(f64),
    /// `a^b` with `a < 0` and `b` not a whole number (or `0^b`, `b ≤ 0`).
    PowerOfNegative(f64),
    /// A finite argument gave an infinite or NaN value (e.g. `exp(1000)`).
    NotFinite,
}

impl std::fmt::Display for DomainKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DomainKind::DivisionByZero => write!(f, "division by zero"),
            DomainKind::LogOfNonPositive(a) => write!(f, "log of a non-positive number ({a:e})"),
            DomainKind::SqrtOfNegative(a) => write!(f, "sqrt of a negative number ({a:e})"),
            DomainKind::PowerOfNegative(a) => {
                write!(
                    f,
                    "power of a non-positive base ({a:e}) with a non-integer exponent"
                )
            }
            DomainKind::NotFinite => write!(f, "the value overflows (not finite)"),
        }
    }
}

/// `op` applied to the values `a`, `b` of its arguments (`b` unused by unary operations).
/// Infinite or NaN arguments propagate without an error (the error was reported where they
/// arose).
#[inline]
pub(crate) fn apply(op: Op, a: f64, b: f64) -> Result<f64, DomainKind> {
    let v = match op {
        Op::Const(c) => return Ok(c),
        Op::Var(_) => return Ok(a),
        Op::Neg(_) => -a,
        Op::Add(..) => a + b,
        Op::Sub(..) => a - b,
        Op::Mul(..) => a * b,
        Op::Div(..) => {
            if b == 0.0 {
                return Err(DomainKind::DivisionByZero);
            }
            a / b
        }
        Op::Powi(_, k) => {
            if k < 0 && a == 0.0 {
                return Err(DomainKind::DivisionByZero);
            }
            a.powi(k)
        }
        Op::Pow(..) => {
            if a < 0.0 || (a == 0.0 && b <= 0.0) {
                return Err(DomainKind::PowerOfNegative(a));
            }
            a.powf(b)
        }
        Op::Call(f, _) => call(f, a)?,
    };
    if !v.is_finite() && a.is_finite() && b.is_finite() {
        return Err(DomainKind::NotFinite);
    }
    Ok(v)
}

#[inline]
fn call(f: Func, a: f64) -> Result<f64, DomainKind> {
    Ok(match f {
        Func::Sqrt => {
            if a < 0.0 {
                return Err(DomainKind::SqrtOfNegative(a));
            }
            a.sqrt()
        }
        Func::Log => {
            if a <= 0.0 {
                return Err(DomainKind::LogOfNonPositive(a));
            }
            a.ln()
        }
        Func::Exp => a.exp(),
        Func::Sin => a.sin(),
        Func::Cos => a.cos(),
        Func::Tan => a.tan(),
        Func::Sinh => a.sinh(),
        Func::Cosh => a.cosh(),
        Func::Tanh => a.tanh(),
        Func::Atan => a.atan(),
        Func::Abs => a.abs(),
        Func::Sign => {
            if a > 0.0 {
                1.0
            } else if a < 0.0 {
                -1.0
            } else {
                0.0
            }
        }
    })
}

/// The bounds on the size of an expression and on the work its derivatives may take, so that
/// no input can exhaust the stack or the memory (see the crate documentation for the values).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Nesting levels of one expression: each `(`, function call, sign (`−x`, `+x`) and
    /// exponent (`a^…`) opens one level.
    pub depth: usize,
    /// Nodes of the graph of one expression together with every derivative taken of it.
    pub nodes: usize,
    /// Steps of symbolic differentiation of one expression (one per node and variable).
    pub diff_steps: usize,
    /// Characters of one expression.
    pub chars: usize,
}

impl Limits {
    /// The defaults: depth 256, 500 000 nodes, 4 000 000 differentiation steps, 1 000 000
    /// characters.
    pub const DEFAULT: Limits = Limits {
        depth: 256,
        nodes: 500_000,
        diff_steps: 4_000_000,
        chars: 1_000_000,
    };
}

impl Default for Limits {
    fn default() -> Self {
        Limits::DEFAULT
    }
}

/// Which bound of [`Limits`] an expression exceeded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limit {
    /// [`Limits::depth`].
    Depth(usize),
    /// [`Limits::nodes`].
    Nodes(usize),
    /// [`Limits::diff_steps`].
    DiffSteps(usize),
    /// [`Limits::chars`].
    Chars(usize),
}

impl std::fmt::Display for Limit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Limit::Depth(d) => write!(
                f,
                "nested more than {d} levels deep (each `(`, function call, sign and exponent \
                 is one level)"
            ),
            Limit::Nodes(n) => write!(
                f,
                "the expression with its derivatives needs more than {n} nodes"
            ),
            Limit::DiffSteps(n) => write!(
                f,
                "differentiating the expression takes more than {n} steps (nodes × states)"
            ),
            Limit::Chars(n) => write!(f, "the expression is longer than {n} characters"),
        }
    }
}

/// Why building a node failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum FoldKind {
    /// A constant operation outside its domain.
    Domain(DomainKind),
    /// A bound of [`Limits`].
    Limit(Limit),
}

/// A failure while building: constant folding outside the domain, or a limit; and where.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FoldError {
    pub(crate) kind: FoldKind,
    pub(crate) span: Span,
}

/// An arena of expression nodes; children always precede their parents.
#[derive(Debug, Clone)]
pub(crate) struct Graph {
    pub(crate) ops: Vec<Op>,
    pub(crate) spans: Vec<Span>,
    dedup: HashMap<Key, Id>,
    limits: Limits,
    /// Differentiation steps taken so far.
    steps: usize,
}

/// The arguments of `op` (`.1` of them are used).
pub(crate) fn args(op: Op) -> ([Id; 2], usize) {
    match op {
        Op::Const(_) | Op::Var(_) => ([0, 0], 0),
        Op::Neg(a) | Op::Powi(a, _) | Op::Call(_, a) => ([a, 0], 1),
        Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Div(a, b) | Op::Pow(a, b) => {
            ([a, b], 2)
        }
    }
}

impl Graph {
    /// An empty graph bounded by `limits`.
    pub(crate) fn new(limits: Limits) -> Graph {
        Graph {
            ops: Vec::new(),
            spans: Vec::new(),
            dedup: HashMap::new(),
            limits,
            steps: 0,
        }
    }

    /// The limits of this graph.
    pub(crate) fn limits(&self) -> Limits {
        self.limits
    }

    fn push(&mut self, op: Op, span: Span) -> Result<Id, FoldError> {
        let key = key(op);
        if let Some(&id) = self.dedup.get(&key) {
            return Ok(id);
        }
        if self.ops.len() >= self.limits.nodes {
            return Err(FoldError {
                kind: FoldKind::Limit(Limit::Nodes(self.limits.nodes)),
                span,
            });
        }
        let id = self.ops.len() as Id;
        self.ops.push(op);
        self.spans.push(span);
        self.dedup.insert(key, id);
        Ok(id)
    }

    fn constant(&self, id: Id) -> Option<f64> {
        match self.ops[id as usize] {
            Op::Const(c) => Some(c),
            _ => None,
        }
    }

    fn is(&self, id: Id, c: f64) -> bool {
        self.constant(id) == Some(c)
    }

    /// Folds `op` when every argument is constant.
    fn fold(&mut self, op: Op, span: Span) -> Result<Id, FoldError> {
        let (a, b) = match op {
            Op::Const(_) | Op::Var(_) => return self.push(op, span),
            Op::Neg(a) | Op::Powi(a, _) | Op::Call(_, a) => (self.constant(a), Some(0.0)),
            Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Div(a, b) | Op::Pow(a, b) => {
                (self.constant(a), self.constant(b))
            }
        };
        match (a, b) {
            (Some(a), Some(b)) => {
                let v = apply(op, a, b).map_err(|kind| FoldError {
                    kind: FoldKind::Domain(kind),
                    span,
                })?;
                self.push(Op::Const(v), span)
            }
            _ => self.push(op, span),
        }
    }

    pub(crate) fn konst(&mut self, c: f64, span: Span) -> Result<Id, FoldError> {
        self.push(Op::Const(c), span)
    }

    pub(crate) fn var(&mut self, i: u32, span: Span) -> Result<Id, FoldError> {
        self.push(Op::Var(i), span)
    }

    pub(crate) fn neg(&mut self, a: Id, span: Span) -> Result<Id, FoldError> {
        if let Op::Neg(inner) = self.ops[a as usize] {
            return Ok(inner);
        }
        self.fold(Op::Neg(a), span)
    }

    pub(crate) fn add(&mut self, a: Id, b: Id, span: Span) -> Result<Id, FoldError> {
        if self.is(a, 0.0) {
            return Ok(b);
        }
        if self.is(b, 0.0) {
            return Ok(a);
        }
        self.fold(Op::Add(a, b), span)
    }

    pub(crate) fn sub(&mut self, a: Id, b: Id, span: Span) -> Result<Id, FoldError> {
        if self.is(b, 0.0) {
            return Ok(a);
        }
        if self.is(a, 0.0) {
            return self.neg(b, span);
        }
        if a == b {
            return self.konst(0.0, span);
        }
        self.fold(Op::Sub(a, b), span)
    }

    pub(crate) fn mul(&mut self, a: Id, b: Id, span: Span) -> Result<Id, FoldError> {
        if self.is(a, 0.0) || self.is(b, 0.0) {
            return self.konst(0.0, span);
        }
        if self.is(a, 1.0) {
            return Ok(b);
        }
        if self.is(b, 1.0) {
            return Ok(a);
        }
        if self.is(a, -1.0) {
            return self.neg(b, span);
        }
        if self.is(b, -1.0) {
            return self.neg(a, span);
        }
        self.fold(Op::Mul(a, b), span)
    }

    pub(crate) fn div(&mut self, a: Id, b: Id, span: Span) -> Result<Id, FoldError> {
        if self.is(b, 1.0) {
            return Ok(a);
        }
        self.fold(Op::Div(a, b), span)
    }

    pub(crate) fn powi(&mut self, a: Id, k: i32, span: Span) -> Result<Id, FoldError> {
        match k {
            0 => self.konst(1.0, span),
            1 => Ok(a),
            _ => self.fold(Op::Powi(a, k), span),
        }
    }

    /// `a^b`: a whole constant exponent (|b| ≤ 64) becomes [`Op::Powi`].
    pub(crate) fn pow(&mut self, a: Id, b: Id, span: Span) -> Result<Id, FoldError> {
        if let Some(e) = self.constant(b) {
            if e.fract() == 0.0 && e.abs() <= 64.0 {
                return self.powi(a, e as i32, span);
            }
        }
        self.fold(Op::Pow(a, b), span)
    }

    pub(crate) fn call(&mut self, f: Func, a: Id, span: Span) -> Result<Id, FoldError> {
        self.fold(Op::Call(f, a), span)
    }

    /// `∂(root)/∂x_var`, memoized in `memo` (one memo per variable). Iterative (an explicit
    /// stack, children before parents), so the depth of the graph costs no call stack; every
    /// node differentiated counts one step against [`Limits::diff_steps`] and every node built
    /// against [`Limits::nodes`].
    pub(crate) fn diff(
        &mut self,
        root: Id,
        var: u32,
        memo: &mut HashMap<Id, Id>,
    ) -> Result<Id, FoldError> {
        let mut stack = vec![root];
        while let Some(&node) = stack.last() {
            if memo.contains_key(&node) {
                stack.pop();
                continue;
            }
            let (ch, k) = args(self.ops[node as usize]);
            let before = stack.len();
            stack.extend(ch[..k].iter().filter(|c| !memo.contains_key(c)));
            if stack.len() > before {
                continue;
            }
            stack.pop();
            self.steps += 1;
            if self.steps > self.limits.diff_steps {
                return Err(FoldError {
                    kind: FoldKind::Limit(Limit::DiffSteps(self.limits.diff_steps)),
                    span: self.spans[node as usize],
                });
            }
            let d = self.diff_node(node, var, memo)?;
            memo.insert(node, d);
        }
        Ok(memo[&root])
    }

    /// The derivative of `node` from the derivatives of its arguments (in `memo`).
    fn diff_node(&mut self, node: Id, var: u32, memo: &HashMap<Id, Id>) -> Result<Id, FoldError> {
        let op = self.ops[node as usize];
        let sp = self.spans[node as usize];
        let (ch, _) = args(op);
        let d = |i: usize| memo[&ch[i]];
        match op {
            Op::Const(_) => self.konst(0.0, sp),
            Op::Var(i) => self.konst(if i == var { 1.0 } else { 0.0 }, sp),
            Op::Neg(_) => self.neg(d(0), sp),
            Op::Add(..) => self.add(d(0), d(1), sp),
            Op::Sub(..) => self.sub(d(0), d(1), sp),
            Op::Mul(a, b) => {
                let (l, r) = (self.mul(d(0), b, sp)?, self.mul(a, d(1), sp)?);
                self.add(l, r, sp)
            }
            Op::Div(a, b) => self.quotient_rule(a, b, d(0), d(1), sp),
            Op::Powi(a, k) => {
                let kc = self.konst(k as f64, sp)?;
                let p = self.powi(a, k - 1, sp)?;
                let kp = self.mul(kc, p, sp)?;
                self.mul(kp, d(0), sp)
            }
            Op::Pow(a, b) => self.power_rule(node, a, b, d(0), d(1), sp),
            Op::Call(f, a) => self.chain_rule(node, f, a, d(0), sp),
        }
    }

    /// `∂(a/b) = da/b − a·db/b²` (the second term left out when `db = 0`).
    fn quotient_rule(&mut self, a: Id, b: Id, da: Id, db: Id, sp: Span) -> Result<Id, FoldError> {
        let first = self.div(da, b, sp)?;
        if self.is(db, 0.0) {
            return Ok(first);
        }
        let adb = self.mul(a, db, sp)?;
        let b2 = self.powi(b, 2, sp)?;
        let second = self.div(adb, b2, sp)?;
        self.sub(first, second, sp)
    }

    /// `∂(a^b) = a^b·(db·ln a + b·da/a)` for `node = a^b` (the `ln a` term left out when
    /// `db = 0`).
    fn power_rule(
        &mut self,
        node: Id,
        a: Id,
        b: Id,
        da: Id,
        db: Id,
        sp: Span,
    ) -> Result<Id, FoldError> {
        let t1 = if self.is(db, 0.0) {
            db
        } else {
            let ln_a = self.call(Func::Log, a, sp)?;
            self.mul(db, ln_a, sp)?
        };
        let bda = self.mul(b, da, sp)?;
        let t2 = self.div(bda, a, sp)?;
        let s = self.add(t1, t2, sp)?;
        self.mul(node, s, sp)
    }

    /// `∂f(a) = f′(a)·da` for `node = f(a)`.
    fn chain_rule(&mut self, node: Id, f: Func, a: Id, da: Id, sp: Span) -> Result<Id, FoldError> {
        if self.is(da, 0.0) {
            return self.konst(0.0, sp);
        }
        let one = self.konst(1.0, sp)?;
        let outer = match f {
            Func::Sqrt => {
                let two = self.konst(2.0, sp)?;
                let den = self.mul(two, node, sp)?;
                return self.div(da, den, sp);
            }
            Func::Log => return self.div(da, a, sp),
            Func::Atan => {
                let a2 = self.powi(a, 2, sp)?;
                let den = self.add(one, a2, sp)?;
                return self.div(da, den, sp);
            }
            Func::Exp => node,
            Func::Sin => self.call(Func::Cos, a, sp)?,
            Func::Cos => {
                let s = self.call(Func::Sin, a, sp)?;
                self.neg(s, sp)?
            }
            Func::Tan => {
                let v2 = self.powi(node, 2, sp)?;
                self.add(one, v2, sp)?
            }
            Func::Sinh => self.call(Func::Cosh, a, sp)?,
            Func::Cosh => self.call(Func::Sinh, a, sp)?,
            Func::Tanh => {
                let v2 = self.powi(node, 2, sp)?;
                self.sub(one, v2, sp)?
            }
            Func::Abs => self.call(Func::Sign, a, sp)?,
            Func::Sign => return self.konst(0.0, sp),
        };
        self.mul(outer, da, sp)
    }
}
