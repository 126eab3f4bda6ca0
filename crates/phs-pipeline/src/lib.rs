//! # phs-pipeline — the paper's examples end to end, from configs
//!
//! A config (TOML) names a model, observers, feedback designs and scenarios; the pipeline
//! builds the design model, designs and certifies every controller, simulates the closed
//! loops and measures them:
//!
//! ```
//! use phs_pipeline::{config::parse_config, pipeline::Setup};
//!
//! let toml = r#"
//! name = "chain"
//! Dc = 1.0
//! [model.linear]
//! J = [[0, 1], [-1, 0]]
//! R = [[0, 0], [0, 0.5]]
//! Q = [[1, 0], [0, 1]]
//! B = [[0], [1]]
//! outputs = { C_q = [[1, 0]] }
//! [observer.lqe]
//! method = "lqe"
//! Qbar = 1
//! Rbar = 1
//! [feedback.lmi]
//! Gamma1 = 0.001
//! Gamma2 = 1000
//! Delta1 = 0.01
//! Delta2 = 100
//! [designs.obsf]
//! observer = "lqe"
//! feedback = "lmi"
//! [simulation]
//! horizon = 30.0
//! dt = 0.01
//! settle_signal = "C_q"
//! initial_state = { values = [0.1, 0.0] }
//! [simulation.scenarios.obsf]
//! law = "obsf"
//! design = "obsf"
//! "#;
//! let setup = Setup::new(parse_config(toml, std::path::Path::new("chain.toml"))?)?;
//! let designs = setup.design_all(&Default::default());
//! let plant = setup.plant(None)?;
//! let run = setup.run_scenario(&plant, &designs, "obsf", None)?;
//! assert!(run.metrics.settling.time().is_some_and(|t| t < 30.0));
//! # Ok::<(), phs_pipeline::PipelineError>(())
//! ```
//!
//! The stages, in order:
//!
//! * [`config`] — typed configs (TOML) with file/line/column error reporting; [`matexpr`]
//!   (parameter matrices as combinations of I, diag, CᵀC and named CᵢᵀCᵢ terms) and
//!   [`sources`] (matrices inline or from JSON / CSV / NPY / NPZ files).
//! * [`validate`], [`limits`], [`names`] — checks run when a config is read: finite numbers,
//!   safe names, resource limits estimated before any allocation.
//! * [`pipeline`] — [`pipeline::Setup`], a config made ready; [`model`] (the design model),
//!   [`design`] (observers, feedback designs, certificates), [`simulation`] (plants, closed
//!   loops, settling metrics), [`nonlinear_plant`] (any nonlinear PHS: the MEMS and expression models), [`records`] (design files).
//! * [`runner`], [`grid`], [`sweep`], [`shard`], [`tune`], [`regress`] — sweep points,
//!   parallel resumable sweeps and their shards, the search of design parameters for the best
//!   certified closed loop, regression baselines; [`design_file`] checks design files against
//!   the config's model; [`io`] writes output files atomically.
//! * [`codegen`] — a design record re-certified, discretized for a sample time with its
//!   discrete certificate, and written for another program: C99 code, JSON, `.npz`;
//!   [`sample_rate`] — the sample-rate study of a scenario's sampled-data loop.
//! * [`error`] — [`PipelineError`]: every error names the config file, line, column and key
//!   (or the other file) and the reason.
//!
//! Only this crate and the command line (xtask) read and write TOML and JSON.

pub mod codegen;
pub mod config;
pub mod design;
pub mod design_file;
pub mod error;
pub mod grid;
pub mod io;
pub mod limits;
pub mod matexpr;
pub mod model;
pub mod names;
pub mod nonlinear_plant;
pub mod params;
pub mod pipeline;
pub mod records;
pub mod regress;
pub mod runner;
pub mod sample_rate;
pub mod shard;
pub mod simulation;
pub mod sources;
pub mod sweep;
pub mod tune;
pub mod validate;

pub use error::PipelineError;
