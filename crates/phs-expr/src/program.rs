//! Compiled evaluation of several roots of a [`Graph`] at once: the nodes reachable from the
//! roots, in topological order, each writing one slot. Shared subexpressions (hash-consed in
//! the graph) are computed once, so `∇²H` costs little more than its distinct entries.
//!
//! Evaluation allocates nothing for programs of up to [`STACK_SLOTS`] slots (the slots live on
//! the stack), which keeps the nonlinear simulation's inner loop free of allocations.

use crate::graph::{apply, args, DomainKind, Graph, Id, Op, Span};

/// Programs with at most this many slots evaluate without a heap allocation.
pub(crate) const STACK_SLOTS: usize = 256;

/// One instruction: an operation over earlier slots.
#[derive(Debug, Clone, Copy)]
struct Ins {
    op: Op,
    a: u32,
    b: u32,
}

/// A failed evaluation: what went wrong and where in the source text.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EvalFailure {
    pub(crate) kind: DomainKind,
    pub(crate) span: Span,
}

/// Several expressions of one source text, compiled together.
#[derive(Debug, Clone)]
pub(crate) struct Program {
    ins: Vec<Ins>,
    spans: Vec<Span>,
    roots: Vec<u32>,
}

impl Program {
    /// The program computing `roots` of `graph`.
    pub(crate) fn new(graph: &Graph, roots: &[Id]) -> Program {
        let n = graph.ops.len();
        let mut needed = vec![false; n];
        for &r in roots {
            needed[r as usize] = true;
        }
        for i in (0..n).rev() {
            if needed[i] {
                let (ch, k) = args(graph.ops[i]);
                for &c in &ch[..k] {
                    needed[c as usize] = true;
                }
            }
        }
        let mut slot = vec![u32::MAX; n];
        let (mut ins, mut spans) = (Vec::new(), Vec::new());
        for i in 0..n {
            if !needed[i] {
                continue;
            }
            let op = graph.ops[i];
            let (ch, k) = args(op);
            let a = if k > 0 { slot[ch[0] as usize] } else { 0 };
            let b = if k > 1 { slot[ch[1] as usize] } else { 0 };
            let a = match op {
                Op::Var(v) => v,
                _ => a,
            };
            slot[i] = ins.len() as u32;
            ins.push(Ins { op, a, b });
            spans.push(graph.spans[i]);
        }
        let roots = roots.iter().map(|&r| slot[r as usize]).collect();
        Program { ins, spans, roots }
    }

    /// Number of results.
    pub(crate) fn len(&self) -> usize {
        self.roots.len()
    }

    /// Evaluates at `x`, writing root `k` to `out[k]`. On a domain error `out` is filled with
    /// NaN and the failure returned.
    pub(crate) fn eval(&self, x: &[f64], out: &mut [f64]) -> Result<(), EvalFailure> {
        let mut stack = [0.0f64; STACK_SLOTS];
        let mut heap = Vec::new();
        let vals: &mut [f64] = if self.ins.len() <= STACK_SLOTS {
            &mut stack[..self.ins.len()]
        } else {
            heap.resize(self.ins.len(), 0.0);
            &mut heap
        };
        for (k, ins) in self.ins.iter().enumerate() {
            let (a, b) = match ins.op {
                Op::Const(c) => (c, 0.0),
                Op::Var(_) => (x[ins.a as usize], 0.0),
                Op::Neg(_) | Op::Powi(..) | Op::Call(..) => (vals[ins.a as usize], 0.0),
                _ => (vals[ins.a as usize], vals[ins.b as usize]),
            };
            match apply(ins.op, a, b) {
                Ok(v) => vals[k] = v,
                Err(kind) => {
                    out.iter_mut().for_each(|o| *o = f64::NAN);
                    return Err(EvalFailure {
                        kind,
                        span: self.spans[k],
                    });
                }
            }
        }
        for (o, &r) in out.iter_mut().zip(&self.roots) {
            *o = vals[r as usize];
        }
        Ok(())
    }
}
