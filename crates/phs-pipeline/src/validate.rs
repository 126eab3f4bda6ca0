//! Checks of a parsed config that need no model: run by [`crate::load::parse_config`], so a
//! config that passes them has
//!
//! * only finite numbers (TOML's `nan` and `inf` are rejected at their key), each 0 or of a
//!   magnitude in [`MAGNITUDE_RANGE`], so that products of parameters stay finite;
//! * names from the safe alphabet of [`crate::names`];
//! * resolutions `n_d ≥ 1` and model sizes, step counts and recorded samples within
//!   [`crate::limits`] (estimated from the config before anything is allocated);
//! * time settings, settling band, MEMS check tolerance and sweep values that make sense.
//!
//! Every error names the key and is located in the user's file.

use crate::config::{Config, InitialState, ModelConfig, SimulationConfig};
use crate::error::ConfigError;
use crate::limits::{Limit, Limits, MAGNITUDE_RANGE};
use crate::loaded::{line_col, locate, LoadedConfig};
use crate::names::{check_name, BadName};

/// Runs every check; the first failure is returned.
pub fn check(loaded: &LoadedConfig) -> Result<(), ConfigError> {
    check_finite(loaded)?;
    check_parsed(loaded)
}

/// The checks of the parsed config (all but the scan of the source text for non-finite
/// numbers), run again when a sweep point or a tune evaluation sets a value.
pub fn check_parsed(loaded: &LoadedConfig) -> Result<(), ConfigError> {
    check_names(loaded)?;
    let limits = Limits::from_env().map_err(|e| ConfigError {
        file: loaded.file.clone(),
        location: None,
        path: None,
        message: e.to_string(),
    })?;
    check_model(loaded, &limits)?;
    if let Some(sim) = &loaded.config.simulation {
        check_simulation(loaded, sim, &limits)?;
    }
    check_regress(loaded, &limits)?;
    check_sweeps(loaded)?;
    Ok(())
}

/// Non-fatal remarks on a valid config (printed by the command line on stderr).
pub fn warnings(loaded: &LoadedConfig) -> Vec<String> {
    let mut w = Vec::new();
    if let Some((path, design, plant)) = resolution_keys(&loaded.config) {
        if plant < design {
            w.push(
                loaded
                    .error(
                        &format!("{path}.plant_n_d"),
                        format!(
                            "warning: the simulation plant ({plant} elements) is coarser than \
                             the design model ({design} elements)"
                        ),
                    )
                    .to_string(),
            );
        }
    }
    w
}

/// The first non-finite float of the raw TOML, with its dotted path.
fn check_finite(loaded: &LoadedConfig) -> Result<(), ConfigError> {
    let Ok(doc) = toml_edit::ImDocument::parse(loaded.source.as_str()) else {
        return Ok(());
    };
    let mut found = None;
    walk_item(doc.as_item(), &mut Vec::new(), &mut found);
    let (lo, hi) = MAGNITUDE_RANGE;
    match found {
        None => Ok(()),
        Some((path, v)) if !v.is_finite() => Err(loaded.error(
            &path,
            format!(
                "{} is not a finite number (nan and inf are not accepted)",
                toml_spelling(v)
            ),
        )),
        Some((path, v)) => Err(loaded.error(
            &path,
            format!(
                "|{v:e}| is outside [{lo:e}, {hi:e}]: products with it overflow or underflow \
                 f64, which makes the problem ill-posed; rescale the units"
            ),
        )),
    }
}

/// A value set at `path` (a sweep point): finite, and 0 or of a magnitude in
/// [`MAGNITUDE_RANGE`], as a number written in the file must be.
pub fn check_value(loaded: &LoadedConfig, path: &str, v: f64) -> Result<(), ConfigError> {
    if acceptable(v) {
        return Ok(());
    }
    let (lo, hi) = MAGNITUDE_RANGE;
    let reason = if v.is_finite() {
        format!("|{v:e}| is outside [{lo:e}, {hi:e}]")
    } else {
        format!("{v} is not a finite number")
    };
    Err(loaded.error(path, reason))
}

/// `nan`, `inf`, `-inf` as written in TOML.
fn toml_spelling(v: f64) -> &'static str {
    if v.is_nan() {
        "nan"
    } else if v > 0.0 {
        "inf"
    } else {
        "-inf"
    }
}

/// The dotted path of the innermost key whose value spans `offset` in `text` (for serde errors,
/// which carry a span but not the key).
pub fn key_at(text: &str, offset: usize) -> Option<String> {
    let doc = toml_edit::ImDocument::parse(text).ok()?;
    let mut best: Option<(usize, String)> = None;
    key_at_table(doc.as_table(), offset, &mut Vec::new(), &mut best);
    best.map(|(_, p)| p)
}

fn key_at_table(
    t: &dyn toml_edit::TableLike,
    offset: usize,
    path: &mut Vec<String>,
    best: &mut Option<(usize, String)>,
) {
    for (k, item) in t.iter() {
        path.push(k.to_string());
        if let Some(span) = item.span() {
            if span.contains(&offset) || span.start == offset {
                let len = span.end - span.start;
                if best.as_ref().is_none_or(|(l, _)| len <= *l) {
                    *best = Some((len, path.join(".")));
                }
            }
        }
        if let Some(inner) = item.as_table_like() {
            key_at_table(inner, offset, path, best);
        }
        path.pop();
    }
}

/// Finite, and 0 or of a magnitude in [`MAGNITUDE_RANGE`].
fn acceptable(v: f64) -> bool {
    let (lo, hi) = MAGNITUDE_RANGE;
    v.is_finite() && (v == 0.0 || (lo..=hi).contains(&v.abs()))
}

fn walk_item(item: &toml_edit::Item, path: &mut Vec<String>, found: &mut Option<(String, f64)>) {
    if found.is_some() {
        return;
    }
    match item {
        toml_edit::Item::Value(v) => walk_value(v, path, found),
        toml_edit::Item::Table(t) => {
            for (k, it) in t.iter() {
                path.push(k.to_string());
                walk_item(it, path, found);
                path.pop();
            }
        }
        toml_edit::Item::ArrayOfTables(a) => {
            for t in a.iter() {
                for (k, it) in t.iter() {
                    path.push(k.to_string());
                    walk_item(it, path, found);
                    path.pop();
                }
            }
        }
        toml_edit::Item::None => {}
    }
}

fn walk_value(v: &toml_edit::Value, path: &mut Vec<String>, found: &mut Option<(String, f64)>) {
    if found.is_some() {
        return;
    }
    match v {
        toml_edit::Value::Float(f) if !acceptable(*f.value()) => {
            *found = Some((path.join("."), *f.value()));
        }
        toml_edit::Value::Array(a) => {
            for e in a.iter() {
                walk_value(e, path, found);
            }
        }
        toml_edit::Value::InlineTable(t) => {
            for (k, e) in t.iter() {
                path.push(k.to_string());
                walk_value(e, path, found);
                path.pop();
            }
        }
        _ => {}
    }
}

/// An error at `table.NAME`, located at the name's key (looked up as one key, so that a name
/// containing dots or quotes is found where it is written, never in a comment that mentions it).
fn name_error(loaded: &LoadedConfig, table: &str, name: &str, e: BadName) -> ConfigError {
    let location =
        locate_name(&loaded.source, table, name).or_else(|| locate(&loaded.source, table));
    ConfigError {
        file: loaded.file.clone(),
        location,
        path: Some(format!("{table}.\"{}\"", crate::quote::shown(name))),
        message: e.to_string(),
    }
}

/// The line and column of the key `name` of the table at the dotted path `table`.
fn locate_name(src: &str, table: &str, name: &str) -> Option<(usize, usize)> {
    let doc = toml_edit::ImDocument::parse(src).ok()?;
    let mut item: &toml_edit::Item = doc.as_item();
    for key in table.split('.') {
        item = item.as_table_like()?.get(key)?;
    }
    let (k, v) = item.as_table_like()?.get_key_value(name)?;
    let span = k.span().or_else(|| v.span())?;
    Some(line_col(src, span.start))
}

fn check_names(loaded: &LoadedConfig) -> Result<(), ConfigError> {
    let c = &loaded.config;
    check_name(&c.name).map_err(|m| loaded.error("name", m.to_string()))?;
    let tables: [(&str, Vec<&String>); 6] = [
        ("observer", c.observer.keys().collect()),
        ("feedback", c.feedback.keys().collect()),
        ("designs", c.designs.keys().collect()),
        ("sweep", c.sweep.keys().collect()),
        ("tune", c.tune.keys().collect()),
        ("figures", c.figures.keys().collect()),
    ];
    for (table, names) in tables {
        for n in names {
            check_name(n).map_err(|m| name_error(loaded, table, n, m))?;
        }
    }
    if let Some(sim) = &c.simulation {
        for n in sim.scenarios.keys() {
            check_name(n).map_err(|m| name_error(loaded, "simulation.scenarios", n, m))?;
        }
    }
    Ok(())
}

/// `(table path, design n_d, plant n_d)` of a BC-PHS model.
fn resolution_keys(c: &Config) -> Option<(&'static str, usize, usize)> {
    match &c.model {
        ModelConfig::Timoshenko(t) => Some(("model.timoshenko", t.design_n_d, t.plant_n_d)),
        ModelConfig::String(s) => Some(("model.string", s.design_n_d, s.plant_n_d)),
        ModelConfig::Bcphs(b) => Some(("model.bcphs", b.spec.n_d, b.plant_n_d)),
        _ => None,
    }
}

/// Number of state variables of a BC-PHS model (states = variables × n_d).
fn variables(c: &Config) -> usize {
    match &c.model {
        ModelConfig::Timoshenko(_) => 4,
        ModelConfig::String(_) => 2,
        ModelConfig::Bcphs(b) => b.spec.variables.len().max(1),
        _ => 1,
    }
}

fn check_model(loaded: &LoadedConfig, limits: &Limits) -> Result<(), ConfigError> {
    let c = &loaded.config;
    if let Some((path, design, plant)) = resolution_keys(c) {
        let design_key = if matches!(c.model, ModelConfig::Bcphs(_)) {
            format!("{path}.spec.n_d")
        } else {
            format!("{path}.design_n_d")
        };
        let plant_key = format!("{path}.plant_n_d");
        let vars = variables(c);
        check_resolution(
            loaded,
            limits,
            &design_key,
            design,
            vars,
            Limit::DesignStates,
        )?;
        check_resolution(loaded, limits, &plant_key, plant, vars, Limit::PlantStates)?;
    }
    if let ModelConfig::Linear(l) = &c.model {
        if let crate::sources::MatrixSource::Inline(rows) = &l.j {
            let n = rows.len();
            limits
                .check(Limit::DesignStates, n as f64, format!("J has {n} rows"))
                .map_err(|e| loaded.error("model.linear.J", e.to_string()))?;
        }
    }
    check_tolerances(loaded)
}

fn check_resolution(
    loaded: &LoadedConfig,
    limits: &Limits,
    key: &str,
    n_d: usize,
    vars: usize,
    limit: Limit,
) -> Result<(), ConfigError> {
    if n_d == 0 {
        return Err(loaded.error(key, "must be ≥ 1 (elements per state variable)"));
    }
    let estimate = vars as f64 * n_d as f64;
    limits
        .check(
            limit,
            estimate,
            format!("{vars} variables × {n_d} elements"),
        )
        .map_err(|e| loaded.error(key, e.to_string()))
}

/// Magnitudes are checked on the raw text by [`check_finite`]; the MEMS check tolerance here.
fn check_tolerances(loaded: &LoadedConfig) -> Result<(), ConfigError> {
    if let ModelConfig::Mems(m) = &loaded.config.model {
        if let Some(x) = &m.expect {
            if x.rtol.is_nan() || x.rtol < 0.0 {
                return Err(loaded.error(
                    "model.mems.expect.rtol",
                    format!("must be a relative tolerance ≥ 0, got {:e}", x.rtol),
                ));
            }
        }
    }
    Ok(())
}

/// A positive finite time (horizon or step) at `key`.
fn positive_time(loaded: &LoadedConfig, key: &str, v: f64) -> Result<f64, ConfigError> {
    if v > 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(loaded.error(
            key,
            format!("must be a positive finite time in s, got {v:e}"),
        ))
    }
}

/// Steps and recorded samples of a run of `horizon` with step `dt` recording every
/// `interval` seconds, against the limits.
fn check_run_size(
    loaded: &LoadedConfig,
    limits: &Limits,
    key: &str,
    horizon: f64,
    dt: f64,
    interval: f64,
) -> Result<(), ConfigError> {
    let steps = (horizon / dt).round();
    limits
        .check(
            Limit::Steps,
            steps,
            format!("horizon / dt = {horizon:e} s / {dt:e} s"),
        )
        .map_err(|e| loaded.error(key, e.to_string()))?;
    let samples = (horizon / interval).floor() + 1.0;
    limits
        .check(
            Limit::Recorded,
            samples,
            "horizon / (dt·record_every) (samples of one signal)",
        )
        .map_err(|e| loaded.error(key, e.to_string()))
}

fn check_simulation(
    loaded: &LoadedConfig,
    sim: &SimulationConfig,
    limits: &Limits,
) -> Result<(), ConfigError> {
    let horizon = positive_time(loaded, "simulation.horizon", sim.horizon)?;
    let dt = positive_time(loaded, "simulation.dt", sim.dt)?;
    if sim.record_every == 0 {
        return Err(loaded.error("simulation.record_every", "must be ≥ 1"));
    }
    if !(sim.settle_band > 0.0 && sim.settle_band < 1.0) {
        return Err(loaded.error(
            "simulation.settle_band",
            format!(
                "must be a relative band in (0, 1) (0.02 is ±2 % of the initial deviation), got {:e}",
                sim.settle_band
            ),
        ));
    }
    let interval = dt * sim.record_every as f64;
    check_run_size(loaded, limits, "simulation.horizon", horizon, dt, interval)?;
    check_initial_state(loaded, &sim.initial_state)?;
    for (name, sc) in &sim.scenarios {
        let path = format!("simulation.scenarios.{name}");
        let h = match sc.horizon {
            Some(h) => positive_time(loaded, &format!("{path}.horizon"), h)?,
            None => horizon,
        };
        let d = match sc.dt {
            Some(d) => positive_time(loaded, &format!("{path}.dt"), d)?,
            None => dt,
        };
        let key = if sc.horizon.is_some() {
            format!("{path}.horizon")
        } else if sc.dt.is_some() {
            format!("{path}.dt")
        } else {
            continue;
        };
        check_run_size(loaded, limits, &key, h, d, interval)?;
    }
    Ok(())
}

fn check_initial_state(loaded: &LoadedConfig, s: &InitialState) -> Result<(), ConfigError> {
    let (key, len) = match s {
        InitialState::Profile(p) => ("simulation.initial_state.profile", p.len()),
        InitialState::EquilibriumScale(v) => {
            ("simulation.initial_state.equilibrium_scale", v.len())
        }
        InitialState::Values(v) => ("simulation.initial_state.values", v.len()),
    };
    if len == 0 {
        return Err(loaded.error(key, "is empty"));
    }
    Ok(())
}

fn check_regress(loaded: &LoadedConfig, limits: &Limits) -> Result<(), ConfigError> {
    let Some(r) = &loaded.config.regress else {
        return Ok(());
    };
    let horizon = positive_time(loaded, "regress.horizon", r.horizon)?;
    let dt = positive_time(loaded, "regress.dt", r.dt)?;
    // `regress` records every step.
    check_run_size(loaded, limits, "regress.horizon", horizon, dt, dt)?;
    if let Some(pnd) = r.plant_n_d {
        let vars = variables(&loaded.config);
        check_resolution(
            loaded,
            limits,
            "regress.plant_n_d",
            pnd,
            vars,
            Limit::PlantStates,
        )?;
    }
    if r.scenarios.is_empty() {
        return Err(loaded.error("regress.scenarios", "is empty"));
    }
    Ok(())
}

fn check_sweeps(loaded: &LoadedConfig) -> Result<(), ConfigError> {
    let not_a_path = |p: &str| p.is_empty() || p.split('.').any(str::is_empty);
    for (name, s) in &loaded.config.sweep {
        let path = format!("sweep.{name}");
        let given = [
            s.param.is_some() || !s.values.is_empty(),
            !s.grid.is_empty(),
            s.points.is_some(),
        ];
        if given.iter().filter(|&&g| g).count() != 1 {
            return Err(loaded.error(
                &path,
                "give exactly one of `param` with `values`, `grid = { \"PATH\" = [...], … }` \
                 or `points = \"FILE.csv\"`",
            ));
        }
        if let Some(param) = &s.param {
            if s.values.is_empty() {
                return Err(loaded.error(
                    &format!("{path}.values"),
                    "is empty; give at least one value",
                ));
            }
            if not_a_path(param) {
                return Err(loaded.error(
                    &format!("{path}.param"),
                    format!("`{param}` is not a dotted key path"),
                ));
            }
        }
        for (param, values) in &s.grid {
            if not_a_path(param) {
                return Err(loaded.error(
                    &format!("{path}.grid"),
                    format!("`{param}` is not a dotted key path"),
                ));
            }
            if values.is_empty() {
                return Err(loaded.error(
                    &format!("{path}.grid"),
                    format!("`{param}` has no values; give at least one"),
                ));
            }
        }
        let known = loaded
            .config
            .simulation
            .as_ref()
            .is_some_and(|sim| sim.scenarios.contains_key(&s.scenario));
        if !known {
            return Err(loaded.error(
                &format!("{path}.scenario"),
                format!(
                    "no scenario `{}` in [simulation.scenarios]; defined: {}",
                    s.scenario,
                    scenario_list(&loaded.config)
                ),
            ));
        }
    }
    Ok(())
}

fn scenario_list(c: &Config) -> String {
    let names: Vec<String> = c
        .simulation
        .iter()
        .flat_map(|s| s.scenarios.keys())
        .map(|k| format!("`{k}`"))
        .collect();
    if names.is_empty() {
        "(none)".into()
    } else {
        names.join(", ")
    }
}

/// A clearer message for serde's "wanted exactly 1 element" on an externally tagged enum
/// (`[model]`, `initial_state` or a `centering` with two kinds), located at the table; `None`
/// when the raw text shows no such case. A `*` in a case's path stands for every name.
pub fn explain_enum_count(text: &str) -> Option<(String, usize, String)> {
    let doc = toml_edit::ImDocument::parse(text).ok()?;
    let centering = "`max_margin = CAP` or `feasibility = MARGIN` (or the string \"analytic\")";
    let cases: [(&[&str], &str); 4] = [
        (
            &["model"],
            "`timoshenko`, `mems`, `linear`, `string`, `bcphs`, `nonlinear`",
        ),
        (
            &["simulation", "initial_state"],
            "`profile`, `equilibrium_scale`, `values`",
        ),
        (&["observer", "*", "centering"], centering),
        (&["feedback", "*", "centering"], centering),
    ];
    for (path, allowed) in cases {
        let mut found = Vec::new();
        tables_at(doc.as_table(), path, String::new(), None, &mut found);
        for (at, item, span) in found {
            if item.len() == 1 {
                continue;
            }
            let keys: Vec<String> = item.iter().map(|(k, _)| format!("`{k}`")).collect();
            let msg = if keys.is_empty() {
                format!("needs exactly one of {allowed}; found none")
            } else {
                format!(
                    "needs exactly one of {allowed}; found {}: {}",
                    keys.len(),
                    keys.join(", ")
                )
            };
            return Some((at, span.map_or(0, |s| s.start), msg));
        }
    }
    None
}

/// Tables found by [`tables_at`]: dotted path, table, span of the innermost written key or value.
type FoundTables<'a> = Vec<(
    String,
    &'a dyn toml_edit::TableLike,
    Option<std::ops::Range<usize>>,
)>;

/// The tables at `path` under `item` (`*` matching every key), with their dotted paths and the
/// span of the innermost written key or value.
fn tables_at<'a>(
    item: &'a dyn toml_edit::TableLike,
    path: &[&str],
    at: String,
    span: Option<std::ops::Range<usize>>,
    out: &mut FoundTables<'a>,
) {
    let Some((first, rest)) = path.split_first() else {
        out.push((at, item, span));
        return;
    };
    for (key, v) in item.iter() {
        if *first != "*" && key != *first {
            continue;
        }
        let Some(t) = v.as_table_like() else {
            continue;
        };
        let span = v
            .span()
            .or_else(|| item.get_key_value(key).and_then(|(k, _)| k.span()))
            .or(span.clone());
        let at = if at.is_empty() {
            key.to_string()
        } else {
            format!("{at}.{key}")
        };
        tables_at(t, rest, at, span, out);
    }
}
