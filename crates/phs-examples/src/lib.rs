//! # phs-examples — the paper's examples end to end, from configs
//!
//! * [`mems`] — the MEMS optical switch of Section III-B (nonlinear PHS, eq. (15)), its
//!   equilibrium and linearization (eq. (16)).
//! * [`config`] — typed configs (TOML) with file/line/column error reporting.
//! * [`matexpr`] — parameter matrices as combinations of I, diag, CᵀC and named CᵢᵀCᵢ terms.
//! * [`sources`] — matrices inline or from JSON / CSV / NPY files.

pub mod config;
pub mod grid;
pub mod io;
pub mod matexpr;
pub mod mems;
pub mod pipeline;
pub mod regress;
pub mod runner;
pub mod shard;
pub mod sources;
pub mod sweep;
