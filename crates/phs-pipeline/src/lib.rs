//! # phs-pipeline — the paper's examples end to end, from configs
//!
//! A config (TOML) names a model, observers, feedback designs and scenarios; the pipeline
//! builds the design model, designs and certifies every controller, simulates the closed
//! loops and measures them:
//!
//! ```
//! use phs_pipeline::{load::parse_config, setup::Setup};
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
//! ## Layers
//!
//! A module names only modules of the layers below its own (checked by `tests/tests/tidy.rs`),
//! so a config can be followed from the bottom up without returning to a file already read:
//!
//! ```text
//! edge:
//!     io                                — output files written atomically
//! studies:
//!     regress shard tune                — baselines; shards of a sweep; the tuning search
//!     sweep                             — the parallel, resumable sweep engine
//!     grid point sample_rate            — sweep points; one point run; the sample-rate study
//! stages:
//!     codegen design_file               — controllers for processors; design files checked
//!     metrics measure records           — flat metrics; a tune's measurements; records
//!     simulation                        — plants and closed loops
//!     design                            — observers and feedback designs, certified
//!     setup                             — Setup: a config made ready
//!     signals                           — the recorded signals, the settle signal checked
//!     model                             — the design model, parameter matrices
//!     nonlinear_plant                   — a nonlinear plant at its operating point
//! checks:
//!     load                              — parse_config, load_config, with_param
//!     validate params                   — checks of a parsed config; parameter paths
//! config:
//!     loaded                            — LoadedConfig: a config with its source, errors located
//!     config                            — the schema
//!     matexpr                           — parameter matrices as expressions
//!     sources                           — matrices inline or from files
//! leaves:
//!     error                             — PipelineError and the errors it wraps
//!     limits json                       — resource limits; the JSON form of numbers
//!     hash names quote                  — the stable hash; safe names, slugs; quoted values
//! ```
//!
//! * **leaves** — [`error`]: [`PipelineError`] and every error it wraps, as plain data (an
//!   error never looks up where it happened); [`limits`], [`json`], [`hash`], [`names`], [`quote`].
//! * **config** — [`config`], the schema (data and simple accessors); [`matexpr`] and
//!   [`sources`], the matrices it holds; [`loaded`], a config with its source text, the only
//!   place a key becomes file, line and column ([`loaded::located`]).
//! * **checks** — [`load`] reads a config and runs [`validate`]; [`load::with_param`] sets a
//!   number by its [`params`] path and checks again. A [`loaded::LoadedConfig`] that leaves this
//!   layer has passed the checks.
//! * **stages** — [`setup::Setup`], a config made ready: the design model of [`model`] (over
//!   [`nonlinear_plant`]) and its recorded [`signals`]; then [`design`] (observers, feedback
//!   designs, certificates), [`simulation`] (plants, closed loops), [`metrics`], [`measure`] (what a tune measures) and [`records`];
//!   [`design_file`] reads design files back against the model, [`codegen`] makes controllers
//!   for processors. The stages hand each other typed values and write no file.
//! * **studies** — [`point`], one point of a study on a [`point::StudyBase`]; [`grid`], the
//!   points of a sweep and its request; [`sweep`], the parallel resumable engine; [`shard`],
//!   [`tune`], [`regress`], [`sample_rate`]. They report progress through callbacks.
//! * **edge** — [`io`] writes the output files; the crate root re-exports [`PipelineError`].
//!
//! Only this crate and the command line (xtask) read and write TOML and JSON.

pub mod codegen;
pub mod config;
pub mod design;
pub mod design_file;
pub mod error;
pub mod grid;
pub mod hash;
pub mod io;
pub mod json;
pub mod limits;
pub mod load;
pub mod loaded;
pub mod matexpr;
pub mod measure;
pub mod metrics;
pub mod model;
pub mod names;
pub mod nonlinear_plant;
pub mod params;
pub mod point;
pub mod quote;
pub mod records;
pub mod regress;
pub mod sample_rate;
pub mod setup;
pub mod shard;
pub mod signals;
pub mod simulation;
pub mod sources;
pub mod sweep;
pub mod tune;
pub mod validate;

pub use error::PipelineError;
