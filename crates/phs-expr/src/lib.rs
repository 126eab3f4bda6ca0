//! # phs-expr — nonlinear port-Hamiltonian systems written as expressions
//!
//! A model is given by its Hamiltonian `H(x)` and the structure maps `J(x)`, `R(x)`,
//! `g(x)` of `ẋ = (J(x) − R(x))∇H(x) + g(x)u`, written as strings; [`ExprPhs`] parses them, derives
//! `∇H`, `∇²H` and the Jacobians of the vector field **exactly** (symbolic differentiation, not
//! finite differences) and implements [`phs_core::nonlinear::NonlinearPhs`], so the equilibrium
//! solver, the linearization, the design and the nonlinear simulation of the other crates take
//! it like any hand-written model.
//!
//! * `parse.rs` — the grammar (`+ − * / ^`, `sqrt exp log sin cos tan sinh cosh
//!   tanh atan abs`, `pi`), constants folded while parsing, nesting bounded;
//! * `graph.rs` — the expression DAG (hash-consed, so shared subexpressions are computed once),
//!   its simplifications and the derivative rules (applied iteratively), its size bounded;
//! * `program.rs` — compiled, allocation-free evaluation with domain checks (division by zero,
//!   `log`/`sqrt` of a negative number, overflow) that report the position in the string;
//! * [`model`] — [`ModelSpec`] → [`ExprPhs`], with `J` skew and `R ⪰ 0` checks that name the
//!   entry and the state.
//!
//! ## Bounds
//!
//! Every expression is bounded, so no input exhausts the stack or the memory; beyond a bound the
//! model is refused with [`ExprError::TooLarge`], naming the key, the entry and the position
//! where the bound was met. The bounds are [`Limits`] (a field of [`ModelSpec`]); the defaults:
//!
//! | bound | default | what it counts |
//! |---|---|---|
//! | [`Limits::depth`] | 256 | nesting levels: each `(`, function call, sign (`−x`) and exponent (`a^…`) |
//! | [`Limits::nodes`] | 500 000 | nodes of one expression's graph with all its derivatives (∇, ∇²), checked as each node is built |
//! | [`Limits::diff_steps`] | 4 000 000 | steps of symbolic differentiation of one expression (one per node and state) |
//! | [`Limits::chars`] | 1 000 000 | characters of one expression |
//!
//! Only parsing recurses (at most five stack frames per level; the deepest expression allowed
//! parses within 512 KiB of stack, a quarter of a test thread's 2 MiB); hash-consing,
//! differentiation (an explicit stack), compilation and evaluation are iterative, so a flat sum
//! of 200 000 terms costs no stack. Messages show an excerpt of at most 100 characters around
//! the position.
//!
//! ## Numbers and faults
//!
//! A number is one token (`2.0.0`, `1e5e3`, `2x` are errors naming it) and must be finite
//! (`1e999` is an error); a constant that folds to ±∞ or NaN (`exp(1000)`, `1e300*1e300`) is an
//! error at its operation. The [`phs_core::nonlinear::NonlinearPhs`] methods return NaN where
//! an operation leaves its domain at a state (as Newton iterations expect); the last such
//! failure on the thread is kept, with the entry, the operation, its position and the state,
//! for [`take_fault`].
//!
//! Why a small parser over symbolic derivatives rather than a crate: the derivative nodes keep
//! the position of the text they come from (so a domain error in `∂²H/∂q²` points at the part of
//! `H` that caused it), the Hessian's entries share one compiled program, and evaluation
//! allocates nothing in the simulation's inner loop; expression crates such as exmex return NaN
//! for `log(−1)` without a position, and dual-number crates (num-dual) need the dimension at
//! compile time to avoid an allocation per evaluation.
//!
//! This crate knows no file format: the config layer (phs-pipeline) fills a [`ModelSpec`].
//!
//! ```
//! use phs_core::nonlinear::NonlinearPhs;
//! use phs_expr::{ExprPhs, ModelSpec, Value};
//!
//! // A pendulum: x = (θ, p), H = p²/(2 m l²) + m g l (1 − cos θ), torque input.
//! let n = |v: f64| Value::Number(v);
//! let spec = ModelSpec {
//!     states: vec!["theta".into(), "p".into()],
//!     parameters: vec![("m".into(), n(1.0)), ("l".into(), n(0.5)), ("g0".into(), n(9.81))],
//!     hamiltonian: "p^2 / (2*m*l^2) + m*g0*l*(1 - cos(theta))".into(),
//!     j: vec![vec![n(0.0), n(1.0)], vec![n(-1.0), n(0.0)]],
//!     r: vec![vec![n(0.0), n(0.0)], vec![n(0.0), n(0.1)]],
//!     g: vec![vec![n(0.0)], vec![n(1.0)]],
//!     ..Default::default()
//! };
//! let model = ExprPhs::new(&spec)?;
//! let h = model.hessian(&[0.3, 0.0]).unwrap();
//! assert!((h[(0, 0)] - 9.81 * 0.5 * 0.3f64.cos()).abs() < 1e-14);
//! assert!((h[(1, 1)] - 4.0).abs() < 1e-14);
//! # Ok::<(), phs_expr::ExprError>(())
//! ```
//!
//! ## Layers
//!
//! A module names only modules of the layers below its own (checked by `tests/tests/tidy.rs`):
//!
//! ```text
//! model                        — ExprPhs: the model, its derivatives and evaluation
//! parse program error          — the parser; compiled programs; ExprError
//! graph                        — the expression graph and its limits
//! ```

#![warn(missing_docs)]
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// An `ExprError` carries the key, the entry, the expression text and the offending part so that
// the message stands on its own; it is built once per rejected model, never in the simulation's
// inner loop (which evaluates programs and writes NaN), so its size costs nothing that matters.
#![allow(clippy::result_large_err)]

pub mod error;
mod graph;
pub mod model;
mod parse;
mod program;

pub use error::{DomainKind, ExprError, Limit};
pub use graph::{Func, Limits};
pub use model::{clear_fault, constant_value, take_fault, ExprPhs, ModelSpec, Value};
