//! [`ExprPhs`]: a nonlinear port-Hamiltonian system `ẋ = (J(x) − R(x))∇H(x) + g(x)u` whose
//! Hamiltonian and structure maps are expression strings, with exact `∇H`, `∇²H` and exact
//! Jacobians of the vector field (symbolic differentiation, `graph.rs`).
//!
//! A model is built from a [`ModelSpec`] (plain strings and numbers: this crate knows no file
//! format). Parameters are numbers or expressions of earlier parameters and are folded into the
//! expressions as constants. Entries of `J`, `R`, `g` that are numbers (or expressions of
//! parameters only) are constants; when all of them are, the structure is checked once
//! (`J = −Jᵀ`, `R = Rᵀ ⪰ 0`) at construction, otherwise at every state handed to
//! [`NonlinearPhs::check_state`] (the equilibrium and every simulated step).

use std::cell::RefCell;
use std::collections::HashMap;

use faer::Mat;
use phs_core::linear::StructureTol;
use phs_core::nonlinear::NonlinearPhs;
use phs_core::PhsError;

use crate::error::ExprError;
use crate::graph::{FoldKind, Func, Graph, Id, Limit, Limits, Span};
use crate::parse::{names, parse_into, ParseFailure, Symbol};
use crate::program::{EvalFailure, Program};

/// A number or an expression string.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A number.
    Number(f64),
    /// An expression (of the parameters, and of the states where allowed).
    Expr(String),
}

/// The description of an expression model (what a config's `[model.nonlinear]` holds).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelSpec {
    /// State names, in order (`x_0, x_1, …`).
    pub states: Vec<String>,
    /// Parameters in order; each may use the ones before it.
    pub parameters: Vec<(String, Value)>,
    /// `H(x)`.
    pub hamiltonian: String,
    /// `J(x)`, n×n, rows.
    pub j: Vec<Vec<Value>>,
    /// `R(x)`, n×n, rows.
    pub r: Vec<Vec<Value>>,
    /// `g(x)`, n×m, rows.
    pub g: Vec<Vec<Value>>,
    /// Named outputs, expressions of the state.
    pub outputs: Vec<(String, String)>,
    /// Expressions that must stay > 0 (the model's domain, e.g. a gap `q_max - q`).
    pub positive: Vec<String>,
    /// Typical magnitudes of the states (default all ones).
    pub scale: Option<Vec<f64>>,
    /// Bounds on every expression ([`Limits::DEFAULT`] by default).
    pub limits: Limits,
}

/// Where a text sits in the model table.
#[derive(Debug, Clone)]
struct Source {
    key: String,
    item: String,
    text: String,
}

/// Characters of an expression shown in a message (an excerpt around the position when the
/// expression is longer), and of the offending part.
const EXCERPT: usize = 100;
const PART: usize = 60;

/// At most `max` names of `names`, then how many more.
fn capped_list<'a>(names: impl ExactSizeIterator<Item = &'a str>, max: usize) -> String {
    let total = names.len();
    let out: Vec<&str> = names.take(max).collect();
    let more = if total > max {
        format!(", … ({} more)", total - max)
    } else {
        String::new()
    };
    format!("{}{more}", out.join(", "))
}

impl Source {
    fn new(key: &str, item: impl Into<String>, text: &str) -> Self {
        Source {
            key: key.into(),
            item: item.into(),
            text: text.into(),
        }
    }

    fn part(&self, start: u32, end: u32) -> String {
        let len = (end.max(start + 1) - start) as usize;
        let mut p: String = self
            .text
            .chars()
            .skip(start as usize)
            .take(len.min(PART))
            .collect();
        if len > PART {
            p.push('…');
        }
        p
    }

    /// The text, or an excerpt of [`EXCERPT`] characters around the 0-based position `at`.
    fn excerpt(&self, at: u32) -> String {
        let n = self.text.chars().count();
        if n <= EXCERPT {
            return self.text.clone();
        }
        let start = (at as usize).saturating_sub(EXCERPT / 2).min(n - EXCERPT);
        let body: String = self.text.chars().skip(start).take(EXCERPT).collect();
        let pre = if start > 0 { "…" } else { "" };
        let post = if start + EXCERPT < n { "…" } else { "" };
        format!("{pre}{body}{post}")
    }

    fn too_large(&self, limit: Limit, span: Span) -> ExprError {
        ExprError::TooLarge {
            key: self.key.clone(),
            item: self.item.clone(),
            text: self.excerpt(span.start),
            pos: span.start as usize + 1,
            limit,
        }
    }

    fn parse_error(&self, f: ParseFailure, known: &str) -> ExprError {
        match f {
            ParseFailure::Syntax { reason, span } => self.syntax(span, reason),
            ParseFailure::Unknown { name, span } => ExprError::UnknownSymbol {
                key: self.key.clone(),
                item: self.item.clone(),
                text: self.excerpt(span.start),
                pos: span.start as usize + 1,
                name,
                known: known.into(),
            },
            ParseFailure::Limit { limit, span } => self.too_large(limit, span),
            ParseFailure::Fold(e) => match e.kind {
                FoldKind::Domain(kind) => {
                    self.domain(EvalFailure { kind, span: e.span }, String::new())
                }
                FoldKind::Limit(limit) => self.too_large(limit, e.span),
            },
        }
    }

    fn syntax(&self, span: Span, reason: String) -> ExprError {
        ExprError::Syntax {
            key: self.key.clone(),
            item: self.item.clone(),
            text: self.excerpt(span.start),
            pos: span.start as usize + 1,
            reason,
        }
    }

    fn domain(&self, f: EvalFailure, at: String) -> ExprError {
        ExprError::Domain {
            key: self.key.clone(),
            item: self.item.clone(),
            text: self.excerpt(f.span.start),
            pos: f.span.start as usize + 1,
            part: self.part(f.span.start, f.span.end),
            kind: f.kind,
            at,
        }
    }
}

/// A scalar of the model: a constant, or an expression of the state with its gradient.
// The expression variant is the common one for non-constant entries; boxing it would add an
// indirection to every evaluation of `J(x)`, `R(x)`, `g(x)`.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
enum Entry {
    Const(f64),
    Expr {
        src: Source,
        value: Program,
        grad: Program,
    },
}

impl Entry {
    fn is_const(&self) -> bool {
        matches!(self, Entry::Const(_))
    }

    fn value(&self, x: &[f64]) -> Result<f64, (Source, EvalFailure)> {
        match self {
            Entry::Const(c) => Ok(*c),
            Entry::Expr { src, value, .. } => {
                let mut v = [0.0];
                value.eval(x, &mut v).map_err(|f| (src.clone(), f))?;
                Ok(v[0])
            }
        }
    }

    /// `∂/∂x` into `out` (zeros for constants; NaN and the failure outside the domain).
    fn grad(&self, x: &[f64], out: &mut [f64]) -> Result<(), (&Source, EvalFailure)> {
        match self {
            Entry::Const(_) => {
                out.iter_mut().for_each(|v| *v = 0.0);
                Ok(())
            }
            Entry::Expr { grad, src, .. } => grad.eval(x, out).map_err(|f| (src, f)),
        }
    }
}

thread_local! {
    /// The last evaluation on this thread that failed inside the [`NonlinearPhs`] methods
    /// (which return NaN, not an error): see [`take_fault`].
    static FAULT: RefCell<Option<ExprError>> = const { RefCell::new(None) };
}

/// The last evaluation of an [`ExprPhs`] on this thread that failed (an operation outside its
/// domain or an overflow) inside a [`NonlinearPhs`] method, which returns NaN there, as the
/// simulation's and the equilibrium's Newton iterations expect; `None` if none failed since
/// the last call. Taking it clears it.
///
/// The error names the entry (`hamiltonian`, `R[1][1]`, …), the operation and its position,
/// and the state. Recording costs nothing while every value is finite: it happens only when an
/// evaluation fails. Call it (or [`clear_fault`]) before a computation and again when the
/// computation fails to learn which expression produced the NaN.
pub fn take_fault() -> Option<ExprError> {
    FAULT.with(|f| f.borrow_mut().take())
}

/// Forgets the fault [`take_fault`] would return.
pub fn clear_fault() {
    FAULT.with(|f| *f.borrow_mut() = None);
}

fn record_fault(e: ExprError) {
    FAULT.with(|f| *f.borrow_mut() = Some(e));
}

/// A nonlinear PHS given by expressions (see the module documentation).
#[derive(Debug, Clone)]
pub struct ExprPhs {
    states: Vec<String>,
    m: usize,
    h_src: Source,
    h_value: Program,
    h_grad: Program,
    h_hess: Program,
    j: Vec<Entry>,
    r: Vec<Entry>,
    g: Vec<Entry>,
    outputs: Vec<(String, Entry)>,
    positive: Vec<(Source, Program)>,
    scale: Vec<f64>,
    constant_structure: bool,
    parameters: Vec<(String, f64)>,
}

/// The symbol table: parameters folded to numbers, then states.
struct Symbols {
    map: HashMap<String, Symbol>,
    params: Vec<String>,
    limits: Limits,
}

impl Symbols {
    fn known(&self, with_states: bool, states: &[String]) -> String {
        let mut names: Vec<&str> = Vec::new();
        if with_states {
            names.extend(states.iter().map(String::as_str));
        }
        names.extend(self.params.iter().map(String::as_str));
        names.push("pi");
        capped_list(names.into_iter(), 40)
    }
}

fn check_name(key: &str, name: &str, taken: &HashMap<String, Symbol>) -> Result<(), ExprError> {
    let mut chars = name.chars();
    let ok_start = chars.next().is_some_and(|c| c.is_alphabetic() || c == '_');
    if !ok_start || !chars.all(|c| c.is_alphanumeric() || c == '_') {
        return Err(ExprError::invalid(
            key,
            format!("{key}.{name}"),
            format!("`{name}` is not a name (letters, digits and `_`, not starting with a digit)"),
        ));
    }
    if Func::by_name(name).is_some() || name == "pi" {
        return Err(ExprError::invalid(
            key,
            format!("{key}.{name}"),
            format!("`{name}` is reserved (a function or the constant pi)"),
        ));
    }
    if taken.contains_key(name) {
        return Err(ExprError::invalid(
            key,
            format!("{key}.{name}"),
            format!("`{name}` is defined twice (states and parameters share one namespace)"),
        ));
    }
    Ok(())
}

/// The parameters, each a number or an expression of other parameters, evaluated in an order
/// that puts every parameter after the ones it uses (a cycle is an error).
fn fold_parameters(spec: &ModelSpec) -> Result<Symbols, ExprError> {
    let mut state_names = HashMap::new();
    for (i, name) in spec.states.iter().enumerate() {
        check_name("states", name, &state_names)?;
        state_names.insert(name.clone(), Symbol::State(i as u32));
    }
    let mut declared = HashMap::new();
    for (name, _) in &spec.parameters {
        check_name("parameters", name, &declared)?;
        if state_names.contains_key(name) {
            return Err(ExprError::invalid(
                "parameters",
                format!("parameters.{name}"),
                format!("`{name}` is also a state"),
            ));
        }
        declared.insert(name.clone(), Symbol::Value(0.0));
    }
    let mut map = HashMap::new();
    let mut params = Vec::new();
    let mut pending: Vec<&(String, Value)> = spec.parameters.iter().collect();
    while !pending.is_empty() {
        let mut deferred = Vec::new();
        let mut first_err = None;
        for p in &pending {
            let (name, v) = (&p.0, &p.1);
            let item = format!("parameters.{name}");
            let value = match v {
                Value::Number(x) => Ok(*x),
                Value::Expr(text) => {
                    parameter_value(&item, text, &map, &params, &state_names, spec.limits)
                }
            };
            match value {
                Ok(value) if !value.is_finite() => {
                    return Err(ExprError::invalid(
                        "parameters",
                        item,
                        format!("is not finite ({value})"),
                    ))
                }
                Ok(value) => {
                    map.insert(name.clone(), Symbol::Value(value));
                    params.push(name.clone());
                }
                Err(e) if names_pending(&e, &declared, &map) => {
                    first_err.get_or_insert(e);
                    deferred.push(*p);
                }
                Err(e) => return Err(e),
            }
        }
        if let (true, Some(e)) = (deferred.len() == pending.len(), first_err) {
            return Err(parameter_cycle(&deferred, &map).unwrap_or(e));
        }
        pending = deferred;
    }
    map.extend(state_names);
    Ok(Symbols {
        map,
        params,
        limits: spec.limits,
    })
}

/// The error for parameters that wait for each other (`stuck`, each using at least one of the
/// others): a cycle found by following, from the first of them, the first parameter of `stuck`
/// each one names; reported at the member of the cycle declared first, with the position
/// where it names the next one.
fn parameter_cycle(
    stuck: &[&(String, Value)],
    done: &HashMap<String, Symbol>,
) -> Option<ExprError> {
    let index: HashMap<&str, usize> = stuck
        .iter()
        .enumerate()
        .map(|(i, p)| (p.0.as_str(), i))
        .collect();
    // The first reference of each stuck parameter to another stuck one: (target, span).
    let next: Vec<Option<(usize, Span)>> = stuck
        .iter()
        .map(|p| match &p.1 {
            Value::Expr(text) => names(text).into_iter().find_map(|(n, sp)| {
                (!done.contains_key(&n))
                    .then(|| index.get(n.as_str()).map(|&i| (i, sp)))
                    .flatten()
            }),
            Value::Number(_) => None,
        })
        .collect();
    let mut seen = vec![usize::MAX; stuck.len()];
    let mut path = Vec::new();
    let mut at = 0;
    while seen[at] == usize::MAX {
        seen[at] = path.len();
        path.push(at);
        at = next[at]?.0;
    }
    let cycle = &path[seen[at]..];
    let lowest = *cycle.iter().min()?;
    let first = cycle.iter().position(|&i| i == lowest)?;
    let order: Vec<usize> = cycle[first..]
        .iter()
        .chain(&cycle[..first])
        .copied()
        .collect();
    let (name, text) = (
        &stuck[order[0]].0,
        match &stuck[order[0]].1 {
            Value::Expr(t) => t.as_str(),
            Value::Number(_) => return None,
        },
    );
    let (_, span) = next[order[0]]?;
    let reason = if order.len() == 1 {
        format!("`{name}` is defined in terms of itself")
    } else {
        let chain: Vec<&str> = order
            .iter()
            .chain(std::iter::once(&order[0]))
            .map(|&i| stuck[i].0.as_str())
            .collect();
        format!(
            "the parameters refer to each other in a cycle: {}",
            chain.join(" → ")
        )
    };
    let src = Source::new("parameters", format!("parameters.{name}"), text);
    Some(src.syntax(span, reason))
}

/// Whether `e` is an unknown symbol that is a parameter not evaluated yet.
fn names_pending(
    e: &ExprError,
    declared: &HashMap<String, Symbol>,
    done: &HashMap<String, Symbol>,
) -> bool {
    matches!(e, ExprError::UnknownSymbol { name, .. }
        if declared.contains_key(name) && !done.contains_key(name))
}

/// The value of a parameter expression (numbers and earlier parameters only).
fn parameter_value(
    item: &str,
    text: &str,
    map: &HashMap<String, Symbol>,
    params: &[String],
    states: &HashMap<String, Symbol>,
    limits: Limits,
) -> Result<f64, ExprError> {
    let src = Source::new("parameters", item, text);
    let mut g = Graph::new(limits);
    let known = Symbols {
        map: HashMap::new(),
        params: params.to_vec(),
        limits,
    };
    let root = parse_into(text, &mut g, map).map_err(|f| match f {
        ParseFailure::Unknown { name, span } if states.contains_key(&name) => src.syntax(
            span,
            format!(
                "`{name}` is a state: a parameter is a number or an expression of other \
                 parameters"
            ),
        ),
        f => src.parse_error(f, &known.known(false, &[])),
    })?;
    match g.ops[root as usize] {
        crate::graph::Op::Const(c) => Ok(c),
        _ => Err(ExprError::invalid(
            "parameters",
            item,
            "does not reduce to a number",
        )),
    }
}

/// The value of a constant expression `text` (numbers, `+ − * / ^`, the functions and `pi`;
/// no names), e.g. `"1/0.6"`; the error names `key` and `item` like a parameter's.
pub fn constant_value(key: &str, item: &str, text: &str) -> Result<f64, ExprError> {
    let v = parameter_value(
        item,
        text,
        &HashMap::new(),
        &[],
        &HashMap::new(),
        Limits::DEFAULT,
    )
    .map_err(|e| match e {
        ExprError::Syntax {
            item,
            text,
            pos,
            reason,
            ..
        } => ExprError::Syntax {
            key: key.into(),
            item,
            text,
            pos,
            reason,
        },
        e => e,
    })?;
    if !v.is_finite() {
        return Err(ExprError::invalid(
            key,
            item,
            format!("is not finite ({v})"),
        ));
    }
    Ok(v)
}

/// A parsed expression: its graph, the root, `∂/∂x_k` of the root for every state, and the
/// derivative memo of each state (reused for second derivatives).
type Differentiated = (Graph, Id, Vec<Id>, Vec<HashMap<Id, Id>>);

/// Parses `src` and differentiates it (see [`Differentiated`]).
fn parse_with_gradient(
    src: &Source,
    syms: &Symbols,
    states: &[String],
) -> Result<Differentiated, ExprError> {
    let mut g = Graph::new(syms.limits);
    let root = parse_into(&src.text, &mut g, &syms.map)
        .map_err(|f| src.parse_error(f, &syms.known(true, states)))?;
    let mut memos = vec![HashMap::new(); states.len()];
    let mut grads = Vec::with_capacity(states.len());
    for (k, memo) in memos.iter_mut().enumerate() {
        let d = g
            .diff(root, k as u32, memo)
            .map_err(|e| src.parse_error(e.into(), ""))?;
        grads.push(d);
    }
    Ok((g, root, grads, memos))
}

fn entry(src: Source, syms: &Symbols, states: &[String]) -> Result<Entry, ExprError> {
    let (g, root, grads, _) = parse_with_gradient(&src, syms, states)?;
    if let crate::graph::Op::Const(c) = g.ops[root as usize] {
        return Ok(Entry::Const(c));
    }
    Ok(Entry::Expr {
        value: Program::new(&g, &[root]),
        grad: Program::new(&g, &grads),
        src,
    })
}

fn value_entry(
    key: &str,
    item: String,
    v: &Value,
    syms: &Symbols,
    states: &[String],
) -> Result<Entry, ExprError> {
    match v {
        Value::Number(c) if c.is_finite() => Ok(Entry::Const(*c)),
        Value::Number(c) => Err(ExprError::invalid(
            key,
            item,
            format!("is not finite ({c})"),
        )),
        Value::Expr(text) => entry(Source::new(key, item, text), syms, states),
    }
}

/// A matrix of entries, shape-checked: `rows × cols` (`cols = None`: any, equal in every row).
fn matrix(
    key: &str,
    rows: &[Vec<Value>],
    n: usize,
    cols: Option<usize>,
    syms: &Symbols,
    states: &[String],
) -> Result<(Vec<Entry>, usize), ExprError> {
    if rows.len() != n {
        return Err(ExprError::invalid(
            key,
            key,
            format!("has {} rows, the model has {n} states", rows.len()),
        ));
    }
    let width = cols.unwrap_or_else(|| rows.first().map_or(0, Vec::len));
    let mut out = Vec::with_capacity(n * width);
    for (i, row) in rows.iter().enumerate() {
        if row.len() != width {
            return Err(ExprError::invalid(
                key,
                format!("{key}[{i}]"),
                format!("has {} entries, expected {width}", row.len()),
            ));
        }
        for (k, v) in row.iter().enumerate() {
            out.push(value_entry(
                key,
                format!("{key}[{i}][{k}]"),
                v,
                syms,
                states,
            )?);
        }
    }
    Ok((out, width))
}

impl ExprPhs {
    /// Parses, differentiates and checks a model.
    ///
    /// Errors name the key and entry, and for expressions the position in the string: a text
    /// that does not parse, an unknown symbol, a constant division by zero, wrong shapes, a
    /// constant `J` that is not skew or a constant `R` that is not symmetric positive
    /// semidefinite.
    pub fn new(spec: &ModelSpec) -> Result<ExprPhs, ExprError> {
        let n = spec.states.len();
        if n == 0 {
            return Err(ExprError::invalid(
                "states",
                "states",
                "at least one state is needed",
            ));
        }
        let syms = fold_parameters(spec)?;
        let states = &spec.states;
        let h_src = Source::new("hamiltonian", "hamiltonian", &spec.hamiltonian);
        let (h_value, h_grad, h_hess) = hamiltonian_programs(&h_src, &syms, states)?;
        let (j, _) = matrix("J", &spec.j, n, Some(n), &syms, states)?;
        let (r, _) = matrix("R", &spec.r, n, Some(n), &syms, states)?;
        let (g, m) = matrix("g", &spec.g, n, None, &syms, states)?;
        if m == 0 {
            return Err(ExprError::invalid(
                "g",
                "g",
                "needs at least one column (input)",
            ));
        }
        let mut outputs = Vec::new();
        for (name, text) in &spec.outputs {
            let src = Source::new("outputs", format!("outputs.{name}"), text);
            outputs.push((name.clone(), entry(src, &syms, states)?));
        }
        let mut positive = Vec::new();
        for (k, text) in spec.positive.iter().enumerate() {
            let src = Source::new("positive", format!("positive[{k}]"), text);
            let (g, root, _, _) = parse_with_gradient(&src, &syms, states)?;
            positive.push((src, Program::new(&g, &[root])));
        }
        let scale = match &spec.scale {
            None => vec![1.0; n],
            Some(s) if s.len() == n && s.iter().all(|v| v.is_finite() && *v > 0.0) => s.clone(),
            Some(s) => {
                return Err(ExprError::invalid(
                    "scale",
                    "scale",
                    format!("needs {n} finite entries > 0, got {s:?}"),
                ))
            }
        };
        let constant_structure = j.iter().chain(&r).chain(&g).all(Entry::is_const);
        let parameters = spec
            .parameters
            .iter()
            .filter_map(|(name, _)| match syms.map.get(name) {
                Some(Symbol::Value(v)) => Some((name.clone(), *v)),
                _ => None,
            })
            .collect();
        let model = ExprPhs {
            states: states.clone(),
            m,
            h_src,
            h_value,
            h_grad,
            h_hess,
            j,
            r,
            g,
            outputs,
            positive,
            scale,
            constant_structure,
            parameters,
        };
        if constant_structure {
            model.check_structure(&vec![0.0; n])?;
        }
        Ok(model)
    }

    /// State names.
    pub fn state_names(&self) -> &[String] {
        &self.states
    }

    /// The parameters with their values, in the order of the [`ModelSpec`].
    pub fn parameters(&self) -> &[(String, f64)] {
        &self.parameters
    }

    /// Records the failure of an evaluation at `x` for [`take_fault`].
    fn note<T>(&self, r: Result<T, (&Source, EvalFailure)>, x: &[f64]) {
        if let Err((src, f)) = r {
            record_fault(src.domain(f, self.at(x)));
        }
    }

    /// Output names, in the order of [`ExprPhs::outputs_at`].
    pub fn output_names(&self) -> Vec<String> {
        self.outputs.iter().map(|(n, _)| n.clone()).collect()
    }

    /// The named outputs at `x`.
    pub fn outputs_at(&self, x: &[f64]) -> Result<Vec<f64>, ExprError> {
        self.outputs
            .iter()
            .map(|(_, e)| e.value(x).map_err(|(s, f)| s.domain(f, self.at(x))))
            .collect()
    }

    /// The gradients of the named outputs at `x` (one row of length n per output): the output
    /// rows of the linearization.
    pub fn output_gradients(&self, x: &[f64]) -> Vec<Vec<f64>> {
        self.outputs
            .iter()
            .map(|(_, e)| {
                let mut row = vec![0.0; self.states.len()];
                self.note(e.grad(x, &mut row), x);
                row
            })
            .collect()
    }

    /// `" at x = (q = …, p = …)"`.
    fn at(&self, x: &[f64]) -> String {
        let parts: Vec<String> = self
            .states
            .iter()
            .zip(x)
            .map(|(n, v)| format!("{n} = {v:e}"))
            .collect();
        format!(" at x = ({})", parts.join(", "))
    }

    /// Every check at the state `x`: the domain conditions (`positive`), every expression
    /// evaluable (with `∇H`, `∇²H`), `J(x)` skew and `R(x)` symmetric positive semidefinite.
    /// The error names the entry, the state and (for expressions) the position in the string.
    pub fn check_at(&self, x: &[f64]) -> Result<(), ExprError> {
        let n = self.states.len();
        if x.len() != n {
            return Err(ExprError::invalid(
                "states",
                "x",
                format!("has {} entries, the model has {n} states", x.len()),
            ));
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(ExprError::invalid(
                "states",
                format!("x.{}", self.states[i]),
                format!("is not finite{}", self.at(x)),
            ));
        }
        for (src, p) in &self.positive {
            let mut v = [0.0];
            p.eval(x, &mut v).map_err(|f| src.domain(f, self.at(x)))?;
            if !(v[0] > 0.0) {
                return Err(ExprError::invalid(
                    "positive",
                    src.item.clone(),
                    format!(
                        "`{}` = {:e} must be > 0 (outside the model's domain){}",
                        src.excerpt(0),
                        v[0],
                        self.at(x)
                    ),
                ));
            }
        }
        let mut buf = vec![0.0; n * (n + 1) / 2];
        let dom = |f| self.h_src.domain(f, self.at(x));
        self.h_value.eval(x, &mut buf[..1]).map_err(dom)?;
        self.h_grad.eval(x, &mut buf[..n]).map_err(dom)?;
        self.h_hess.eval(x, &mut buf).map_err(dom)?;
        if self.constant_structure {
            // Checked once, at construction.
            return Ok(());
        }
        self.check_structure(x)
    }

    fn eval_matrix(&self, e: &[Entry], rows: usize, x: &[f64]) -> Result<Mat<f64>, ExprError> {
        let cols = e.len() / rows;
        let mut out = Mat::zeros(rows, cols);
        for i in 0..rows {
            for k in 0..cols {
                out[(i, k)] = e[i * cols + k]
                    .value(x)
                    .map_err(|(s, f)| s.domain(f, self.at(x)))?;
            }
        }
        Ok(out)
    }

    fn check_structure(&self, x: &[f64]) -> Result<(), ExprError> {
        let n = self.states.len();
        let tol = StructureTol::default();
        let at = if self.constant_structure {
            String::new()
        } else {
            self.at(x)
        };
        let j = self.eval_matrix(&self.j, n, x)?;
        check_pair("J", &j, tol.skew, -1.0, &at)?;
        let r = self.eval_matrix(&self.r, n, x)?;
        check_pair("R", &r, tol.sym, 1.0, &at)?;
        check_psd(&r, tol.psd, &at)?;
        self.eval_matrix(&self.g, n, x)?;
        Ok(())
    }
}

fn hamiltonian_programs(
    src: &Source,
    syms: &Symbols,
    states: &[String],
) -> Result<(Program, Program, Program), ExprError> {
    let n = states.len();
    let (mut g, root, grads, mut memos) = parse_with_gradient(src, syms, states)?;
    let mut hess = Vec::with_capacity(n * (n + 1) / 2);
    for (i, &gi) in grads.iter().enumerate() {
        for (k, memo) in memos.iter_mut().enumerate().skip(i) {
            let d = g
                .diff(gi, k as u32, memo)
                .map_err(|e| src.parse_error(e.into(), ""))?;
            hess.push(d);
        }
    }
    Ok((
        Program::new(&g, &[root]),
        Program::new(&g, &grads),
        Program::new(&g, &hess),
    ))
}

/// `M[i][k] − sign·M[k][i]` within `rtol·max|M|` for every pair (sign −1: skew, +1: symmetric).
fn check_pair(key: &str, m: &Mat<f64>, rtol: f64, sign: f64, at: &str) -> Result<(), ExprError> {
    let n = m.nrows();
    let big = phs_core::dense::max_abs(m.as_ref()).max(f64::MIN_POSITIVE);
    let what = if sign < 0.0 { "skew" } else { "symmetric" };
    for i in 0..n {
        for k in i..n {
            let (a, b) = (m[(i, k)], m[(k, i)]);
            let defect = (a - sign * b).abs();
            if defect > rtol * big {
                let (rel, detail) = if i == k {
                    (format!("{key}[{i}][{i}]"), format!("= {a:e} must be 0"))
                } else {
                    (
                        format!("{key}[{i}][{k}]"),
                        format!("= {a:e} and {key}[{k}][{i}] = {b:e}"),
                    )
                };
                return Err(ExprError::invalid(
                    key,
                    rel.clone(),
                    format!("{key}(x) must be {what}: {rel} {detail}{at}"),
                ));
            }
        }
    }
    Ok(())
}

fn check_psd(r: &Mat<f64>, rtol: f64, at: &str) -> Result<(), ExprError> {
    let n = r.nrows();
    if let Some(i) = (0..n).find(|&i| r[(i, i)] < 0.0) {
        return Err(ExprError::invalid(
            "R",
            format!("R[{i}][{i}]"),
            format!(
                "R(x) must be positive semidefinite: R[{i}][{i}] = {:e} < 0{at}",
                r[(i, i)]
            ),
        ));
    }
    let ev = phs_core::dense::sym_eigenvalues("R(x)", r.as_ref())
        .map_err(|e| ExprError::invalid("R", "R", e.to_string()))?;
    let big = phs_core::dense::max_abs(r.as_ref());
    if let Some(&lmin) = ev.first() {
        if lmin < -rtol * big {
            return Err(ExprError::invalid(
                "R",
                "R",
                format!("R(x) must be positive semidefinite: it has eigenvalue {lmin:e}{at}"),
            ));
        }
    }
    Ok(())
}

/// The [`PhsError`] of an [`ExprError`]: named by its entry.
fn to_phs(e: ExprError) -> PhsError {
    let item = e.item().to_string();
    let msg = e.to_string();
    let reason = msg
        .strip_prefix(&format!("{item}: "))
        .unwrap_or(&msg)
        .to_string();
    PhsError::Invalid { name: item, reason }
}

impl NonlinearPhs for ExprPhs {
    fn n(&self) -> usize {
        self.states.len()
    }

    fn m(&self) -> usize {
        self.m
    }

    fn check_state(&self, x: &[f64]) -> phs_core::Result<()> {
        self.check_at(x).map_err(to_phs)
    }

    fn hamiltonian(&self, x: &[f64]) -> f64 {
        let mut v = [0.0];
        let r = self.h_value.eval(x, &mut v);
        self.note(r.map_err(|f| (&self.h_src, f)), x);
        v[0]
    }

    fn grad_hamiltonian(&self, x: &[f64], out: &mut [f64]) {
        let r = self.h_grad.eval(x, out);
        self.note(r.map_err(|f| (&self.h_src, f)), x);
    }

    fn hessian(&self, x: &[f64]) -> Option<Mat<f64>> {
        let n = self.states.len();
        let mut tri = vec![0.0; self.h_hess.len()];
        let r = self.h_hess.eval(x, &mut tri);
        self.note(r.map_err(|f| (&self.h_src, f)), x);
        let mut h = Mat::zeros(n, n);
        let mut t = 0;
        for i in 0..n {
            for k in i..n {
                h[(i, k)] = tri[t];
                h[(k, i)] = tri[t];
                t += 1;
            }
        }
        Some(h)
    }

    fn j(&self, x: &[f64]) -> Mat<f64> {
        let n = self.states.len();
        self.eval_matrix(&self.j, n, x).unwrap_or_else(|e| {
            record_fault(e);
            Mat::from_fn(n, n, |_, _| f64::NAN)
        })
    }

    fn r(&self, x: &[f64]) -> Mat<f64> {
        let n = self.states.len();
        self.eval_matrix(&self.r, n, x).unwrap_or_else(|e| {
            record_fault(e);
            Mat::from_fn(n, n, |_, _| f64::NAN)
        })
    }

    fn g(&self, x: &[f64]) -> Mat<f64> {
        let n = self.states.len();
        self.eval_matrix(&self.g, n, x).unwrap_or_else(|e| {
            record_fault(e);
            Mat::from_fn(n, self.m, |_, _| f64::NAN)
        })
    }

    fn state_scale(&self) -> Vec<f64> {
        self.scale.clone()
    }

    fn constant_structure(&self) -> bool {
        self.constant_structure
    }

    /// `∂f/∂x = Σ_l ∂(J − R)_{·l}/∂x ∂_l H + (J − R)∇²H + Σ_j ∂g_{·j}/∂x u_j`, `∂f/∂u = g`.
    fn rhs_jacobian(&self, x: &[f64], u: &[f64]) -> Option<(Mat<f64>, Mat<f64>)> {
        let (n, m) = (self.states.len(), self.m);
        let hess = self.hessian(x)?;
        let mut e = vec![0.0; n];
        self.grad_hamiltonian(x, &mut e);
        let (j, r, g) = (self.j(x), self.r(x), self.g(x));
        let mut jx = Mat::zeros(n, n);
        let mut dj = vec![0.0; n];
        let mut dr = vec![0.0; n];
        for i in 0..n {
            for l in 0..n {
                let jr = j[(i, l)] - r[(i, l)];
                for k in 0..n {
                    jx[(i, k)] += jr * hess[(l, k)];
                }
                self.note(self.j[i * n + l].grad(x, &mut dj), x);
                self.note(self.r[i * n + l].grad(x, &mut dr), x);
                for k in 0..n {
                    jx[(i, k)] += (dj[k] - dr[k]) * e[l];
                }
            }
            for (c, uc) in u.iter().enumerate().take(m) {
                self.note(self.g[i * m + c].grad(x, &mut dj), x);
                for k in 0..n {
                    jx[(i, k)] += dj[k] * uc;
                }
            }
        }
        Some((jx, g))
    }
}
