//! # phs-pipeline — the paper's examples end to end, from configs
//!
//! * [`config`] — typed configs (TOML) with file/line/column error reporting.
//! * [`matexpr`] — parameter matrices as combinations of I, diag, CᵀC and named CᵢᵀCᵢ terms.
//! * [`sources`] — matrices inline or from JSON / CSV / NPY / NPZ files.
//! * [`validate`], [`limits`], [`names`] — checks run when a config is read: finite numbers,
//!   safe names, resource limits estimated before any allocation.
//! * [`sweep`], [`tune`] — parallel, resumable parameter sweeps and the search of design
//!   parameters for the best certified closed loop.

pub mod config;
pub mod design_file;
pub mod grid;
pub mod io;
pub mod limits;
pub mod matexpr;
pub mod names;
pub mod nonlinear_plant;
pub mod pipeline;
pub mod regress;
pub mod runner;
pub mod shard;
pub mod sources;
pub mod sweep;
pub mod tune;
pub mod validate;
