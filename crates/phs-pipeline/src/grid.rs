//! The points of a sweep: one parameter over a list of values, the cartesian product of several
//! (`grid`), or rows of a CSV file (`points`); their global indices, their identities, and the
//! config hash that ties results to the exact inputs that produced them.
//!
//! # Order
//!
//! * A single parameter: the values in the order given.
//! * A grid `{ p₁ = [a…], p₂ = [b…], … }`: the parameters sorted by path (byte order), the last
//!   one varying fastest (row-major). Point `i` of a grid with value counts `n₁, …, n_m` has
//!   coordinates `(i_1, …, i_m)` with `i = ((i_1·n₂ + i_2)·n₃ + …)·n_m + i_m`.
//! * A points file: the rows in file order.
//!
//! The index of a point is its position in this order; it does not depend on sharding, jobs or
//! the machine.

use std::collections::BTreeMap;
use std::hash::Hasher;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::{LoadedConfig, SweepConfig};
use crate::error::{invalid, PipelineError};
use crate::pipeline::named;

/// What is wrong with a sweep's points.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    /// A parameter has no values.
    #[error("parameter `{0}` has no values")]
    NoValues(String),
    /// A value is NaN or infinite.
    #[error("value {index} of `{param}` is not finite: {value}")]
    NotFinite {
        /// The parameter path.
        param: String,
        /// Position in its list (or row of the points file).
        index: usize,
        /// The value.
        value: f64,
    },
    /// A points file cannot be read or parsed.
    #[error("{file}:{line}: {message}")]
    PointsFile {
        /// The file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The sweep table does not say which points to run.
    #[error("{0}")]
    Definition(String),
}

/// The ordered points of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepSpace {
    /// Dotted config paths, one per coordinate.
    pub params: Vec<String>,
    /// The points, each with one value per parameter, in index order.
    pub points: Vec<Vec<f64>>,
}

impl SweepSpace {
    /// One parameter over `values`.
    pub fn single(param: &str, values: &[f64]) -> Result<Self, GridError> {
        if values.is_empty() {
            return Err(GridError::NoValues(param.to_string()));
        }
        check_finite(param, values)?;
        Ok(Self {
            params: vec![param.to_string()],
            points: values.iter().map(|&v| vec![v]).collect(),
        })
    }

    /// The cartesian product of `grid` (parameters sorted by path, the last varying fastest).
    pub fn grid(grid: &BTreeMap<String, Vec<f64>>) -> Result<Self, GridError> {
        if grid.is_empty() {
            return Err(GridError::Definition("`grid` has no parameters".into()));
        }
        for (p, vals) in grid {
            if vals.is_empty() {
                return Err(GridError::NoValues(p.clone()));
            }
            check_finite(p, vals)?;
        }
        let mut points: Vec<Vec<f64>> = vec![Vec::new()];
        for vals in grid.values() {
            points = points
                .into_iter()
                .flat_map(|prefix| {
                    vals.iter().map(move |&v| {
                        let mut p = prefix.clone();
                        p.push(v);
                        p
                    })
                })
                .collect();
        }
        Ok(Self {
            params: grid.keys().cloned().collect(),
            points,
        })
    }

    /// The rows of a CSV file: a header of parameter paths, then one point per line (blank
    /// lines and lines starting with `#` are skipped).
    pub fn from_csv(file: &Path) -> Result<Self, GridError> {
        let err = |line: usize, message: String| GridError::PointsFile {
            file: file.to_path_buf(),
            line,
            message,
        };
        let text =
            std::fs::read_to_string(file).map_err(|e| err(0, format!("cannot read: {e}")))?;
        let mut rows = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (hline, header) = rows.next().ok_or_else(|| {
            err(
                1,
                "empty file (expected a header of parameter paths)".into(),
            )
        })?;
        let params: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
        if let Some(c) = params.iter().position(|p| p.is_empty()) {
            return Err(err(
                hline,
                format!("column {} of the header is empty", c + 1),
            ));
        }
        for (i, p) in params.iter().enumerate() {
            if params[..i].contains(p) {
                return Err(err(hline, format!("parameter `{p}` appears twice")));
            }
        }
        let mut points = Vec::new();
        for (line, row) in rows {
            let cells: Vec<&str> = row.split(',').map(str::trim).collect();
            if cells.len() != params.len() {
                return Err(err(
                    line,
                    format!(
                        "{} value(s), expected {} (one per column: {})",
                        cells.len(),
                        params.len(),
                        params.join(", ")
                    ),
                ));
            }
            let mut point = Vec::with_capacity(cells.len());
            for (c, cell) in cells.iter().enumerate() {
                let v: f64 = cell.parse().map_err(|e| {
                    err(
                        line,
                        format!("`{cell}` ({}) is not a number: {e}", params[c]),
                    )
                })?;
                if !v.is_finite() {
                    return Err(err(line, format!("`{cell}` ({}) is not finite", params[c])));
                }
                point.push(v);
            }
            points.push(point);
        }
        if points.is_empty() {
            return Err(err(hline, "no points after the header".into()));
        }
        Ok(Self { params, points })
    }

    /// The points of a config's `[sweep.NAME]` (a points file is relative to the config's
    /// directory). Errors name the file, line and key.
    pub fn of_config(loaded: &LoadedConfig, name: &str) -> Result<Self, PipelineError> {
        let path = format!("sweep.{name}");
        let sw: &SweepConfig = named(loaded, &loaded.config.sweep, name, "sweep", "sweep")?;
        let at = |key: &str, e: GridError| loaded.error(&format!("{path}.{key}"), e.to_string());
        let given = [
            sw.param.is_some() || !sw.values.is_empty(),
            !sw.grid.is_empty(),
            sw.points.is_some(),
        ];
        if given.iter().filter(|&&g| g).count() != 1 {
            return Err(PipelineError::from(loaded.error(
                &path,
                "give exactly one of `param` with `values`, `grid = { \"PATH\" = [...], … }` \
                     or `points = \"FILE.csv\"`",
            )));
        }
        if let Some(p) = &sw.param {
            return Self::single(p, &sw.values).map_err(|e| PipelineError::from(at("values", e)));
        }
        if sw.param.is_none() && !sw.values.is_empty() {
            return Err(PipelineError::from(
                loaded.error(&format!("{path}.values"), "`values` needs `param`"),
            ));
        }
        if !sw.grid.is_empty() {
            return Self::grid(&sw.grid).map_err(|e| PipelineError::from(at("grid", e)));
        }
        let file = sw.points.as_ref().map(|p| loaded.base_dir.join(p));
        let file = file.unwrap_or_default();
        Self::from_csv(&file).map_err(|e| PipelineError::from(at("points", e)))
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The identity of point `index`: (path, value) per parameter.
    pub fn identity(&self, index: usize) -> Vec<(String, f64)> {
        self.params
            .iter()
            .cloned()
            .zip(self.points[index].iter().copied())
            .collect()
    }

    /// Whether `point` is point `index` (bit for bit).
    pub fn is_point(&self, index: usize, point: &[(String, f64)]) -> bool {
        self.points.get(index).is_some_and(|p| {
            p.len() == point.len()
                && self
                    .params
                    .iter()
                    .zip(p)
                    .zip(point)
                    .all(|((name, v), (n, w))| name == n && v.to_bits() == w.to_bits())
        })
    }

    /// `path = value, …` of point `index`, for messages.
    pub fn describe(&self, index: usize) -> String {
        match self.points.get(index) {
            Some(_) => describe_point(&self.identity(index)),
            None => format!("(no point {index})"),
        }
    }

    /// The stem of the output files: the parameter's slug for one parameter, else `name`'s.
    pub fn slug(&self, name: &str) -> String {
        match self.params.as_slice() {
            [p] => crate::pipeline::slug(p),
            _ => crate::pipeline::slug(name),
        }
    }
}

/// `path = value, …`.
pub fn describe_point(point: &[(String, f64)]) -> String {
    point
        .iter()
        .map(|(p, v)| format!("{p} = {}", crate::matexpr::fmt_num(*v)))
        .collect::<Vec<_>>()
        .join(", ")
}

fn check_finite(param: &str, values: &[f64]) -> Result<(), GridError> {
    match values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((index, &value)) => Err(GridError::NotFinite {
            param: param.to_string(),
            index,
            value,
        }),
        None => Ok(()),
    }
}

/// A 64-bit FNV-1a hash (hex) of everything that determines a sweep's numbers: the config text,
/// the scenario, and every point bit for bit. Records and shard files carry it, so results of
/// different inputs are never mixed. FNV is used for being fixed by its definition (the standard
/// library's hasher may change between Rust releases); it is not a cryptographic hash.
pub fn config_hash(config_source: &str, scenario: &str, space: &SweepSpace) -> String {
    let mut h = fnv::FnvHasher::default();
    let mut field = |b: &[u8]| {
        h.write(&(b.len() as u64).to_le_bytes());
        h.write(b);
    };
    field(config_source.as_bytes());
    field(scenario.as_bytes());
    for p in &space.params {
        field(p.as_bytes());
    }
    for point in &space.points {
        for v in point {
            field(&v.to_bits().to_le_bytes());
        }
    }
    format!("{:016x}", h.finish())
}

/// What a sweep is asked to run, as given on a command line or in a call: each field falls
/// back to the named `[sweep.NAME]` (or the config's only sweep).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SweepRequest {
    /// The dotted config path of a one-parameter sweep.
    pub param: Option<String>,
    /// Its values.
    pub values: Option<Vec<f64>>,
    /// The `[sweep.NAME]` table.
    pub name: Option<String>,
    /// The scenario simulated at every point.
    pub scenario: Option<String>,
}

/// A sweep resolved against its config: the points, the scenario and the names of its files.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedSweep {
    /// The points.
    pub space: SweepSpace,
    /// The scenario simulated at every point.
    pub scenario: String,
    /// The label of the swept parameter(s) in summaries and figures.
    pub label: String,
    /// The file-name slug of the sweep (`sweep_SLUG.jsonl`, …).
    pub slug: String,
}

impl SweepRequest {
    /// Resolves the request on `setup`'s config. A wrong parameter path fails here, once,
    /// before any point runs (located at the path in the config).
    pub fn resolve(&self, setup: &crate::pipeline::Setup) -> Result<ResolvedSweep, PipelineError> {
        let loaded = &setup.loaded;
        let cfg = &loaded.config;
        let name = match &self.name {
            Some(n) => {
                named(loaded, &cfg.sweep, n, "sweep", "sweep")?;
                Some(n.clone())
            }
            None if cfg.sweep.len() == 1 => cfg.sweep.keys().next().cloned(),
            None => None,
        };
        let sw = name.as_ref().and_then(|n| cfg.sweep.get(n));
        let space = self.space(loaded, sw, name.as_deref())?;
        let scenario = self
            .scenario
            .clone()
            .or_else(|| sw.map(|s| s.scenario.clone()))
            .ok_or_else(|| {
                invalid("a scenario is required (the config has no single [sweep.NAME])")
            })?;
        let mut probe = loaded.clone();
        for (p, v) in space.identity(0) {
            probe = crate::config::with_param(&probe, &p, v)?;
        }
        let label = sw
            .and_then(|s| s.label.clone())
            .unwrap_or_else(|| space.params.join(", "));
        let slug = space.slug(name.as_deref().unwrap_or("sweep"));
        Ok(ResolvedSweep {
            space,
            scenario,
            label,
            slug,
        })
    }

    /// The points: the request's parameter and values (each defaulting to the sweep's), else
    /// the sweep's `param`/`values`, `grid` or `points`.
    fn space(
        &self,
        loaded: &LoadedConfig,
        sw: Option<&SweepConfig>,
        name: Option<&str>,
    ) -> Result<SweepSpace, PipelineError> {
        let space = match (&self.param, &self.values) {
            (None, None) => match name {
                Some(n) => return SweepSpace::of_config(loaded, n),
                None => {
                    return Err(invalid(
                        "a parameter is required (the config has no single [sweep.NAME])",
                    ))
                }
            },
            (Some(p), Some(v)) => SweepSpace::single(p, v),
            (Some(p), None) => match sw {
                Some(s) if !s.values.is_empty() => SweepSpace::single(p, &s.values),
                _ => return Err(invalid("values are required (the sweep has no `values`)")),
            },
            (None, Some(v)) => match sw.and_then(|s| s.param.as_deref()) {
                Some(p) => SweepSpace::single(p, v),
                None => {
                    return Err(invalid(
                        "a parameter is required (the sweep has no `param`)",
                    ))
                }
            },
        };
        Ok(space?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_is_row_major_over_sorted_paths() {
        let mut g = BTreeMap::new();
        g.insert("b.y".to_string(), vec![10.0, 20.0, 30.0]);
        g.insert("a.x".to_string(), vec![1.0, 2.0]);
        let s = SweepSpace::grid(&g).unwrap();
        assert_eq!(s.params, vec!["a.x", "b.y"]);
        assert_eq!(s.len(), 6);
        // i = i_a·3 + i_b.
        assert_eq!(s.points[0], vec![1.0, 10.0]);
        assert_eq!(s.points[2], vec![1.0, 30.0]);
        assert_eq!(s.points[4], vec![2.0, 20.0]);
        assert_eq!(s.describe(5), "a.x = 2, b.y = 30");
        assert!(s.is_point(4, &s.identity(4)));
        assert!(!s.is_point(3, &s.identity(4)));
        g.insert("c".into(), vec![]);
        assert_eq!(SweepSpace::grid(&g), Err(GridError::NoValues("c".into())));
    }

    #[test]
    fn points_file_rows_and_errors() {
        let dir = std::env::temp_dir().join(format!("phs-grid-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("p.csv");
        std::fs::write(&f, "# two parameters\na.x, b.y\n1,2\n\n3e-3,4\n").unwrap();
        let s = SweepSpace::from_csv(&f).unwrap();
        assert_eq!(s.params, vec!["a.x", "b.y"]);
        assert_eq!(s.points, vec![vec![1.0, 2.0], vec![3e-3, 4.0]]);
        std::fs::write(&f, "a.x,b.y\n1,2\n3\n").unwrap();
        let e = SweepSpace::from_csv(&f).unwrap_err().to_string();
        assert!(
            e.ends_with("p.csv:3: 1 value(s), expected 2 (one per column: a.x, b.y)"),
            "{e}"
        );
        std::fs::write(&f, "a.x\nfoo\n").unwrap();
        let e = SweepSpace::from_csv(&f).unwrap_err().to_string();
        assert!(e.contains("p.csv:2: `foo` (a.x) is not a number"), "{e}");
        std::fs::write(&f, "a.x\n").unwrap();
        assert!(SweepSpace::from_csv(&f)
            .unwrap_err()
            .to_string()
            .contains("no points"));
        std::fs::remove_dir_all(&dir).ok();
    }

    /// The `[simulation]` tables appended to `config`'s minimal config.
    const SIM: &str = r#"
[simulation]
horizon = 1.0
dt = 0.01
settle_signal = "y"
initial_state = { values = [0.1, 0.0] }

[simulation.scenarios.s]
law = "feedthrough"
observer = "lqe"
"#;

    /// The minimal config with a simulation and one more `[sweep.NAME]` table.
    fn with_sweep(table: &str) -> Result<crate::config::LoadedConfig, crate::config::ConfigError> {
        let cfg = crate::config::tests::MINI;
        crate::config::parse_config(&format!("{cfg}{SIM}\n{table}"), Path::new("m.toml"))
    }

    #[test]
    fn config_sweeps_resolve_files_and_name_bad_keys() {
        let dir = std::env::temp_dir().join(format!("phs-grid-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("pts.csv"), "feedback.lmi.Delta1\n0.001\n0.002\n").unwrap();
        let mut l = with_sweep("[sweep.file]\npoints = \"pts.csv\"\nscenario = \"s\"\n").unwrap();
        l.base_dir = dir.clone();
        let s = SweepSpace::of_config(&l, "file").unwrap();
        assert_eq!(s.points, vec![vec![0.001], vec![0.002]]);
        assert_eq!(s.slug("file"), "feedback.lmi.Delta1");
        let e = with_sweep(
            "[sweep.both]\nparam = \"feedback.lmi.Delta1\"\nvalues = [1.0]\n\
             grid = { \"feedback.lmi.Delta2\" = [1.0] }\nscenario = \"s\"\n",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("sweep.both") && e.contains("exactly one of"),
            "{e}"
        );
        let e = with_sweep(
            "[sweep.empty]\ngrid = { \"feedback.lmi.Delta2\" = [] }\nscenario = \"s\"\n",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("sweep.empty.grid") && e.contains("has no values"),
            "{e}"
        );
        assert!(SweepSpace::of_config(&l, "nope")
            .unwrap_err()
            .to_string()
            .contains("no sweep `nope`"));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn hash_depends_on_every_input() {
        let s = SweepSpace::single("p", &[1.0, 2.0]).unwrap();
        let h = config_hash("cfg", "sc", &s);
        assert_eq!(h.len(), 16);
        assert_eq!(h, config_hash("cfg", "sc", &s));
        assert_ne!(h, config_hash("cfg ", "sc", &s));
        assert_ne!(h, config_hash("cfg", "sd", &s));
        let s2 = SweepSpace::single("p", &[1.0, 2.0000000000000004]).unwrap();
        assert_ne!(h, config_hash("cfg", "sc", &s2));
        let s3 = SweepSpace::single("q", &[1.0, 2.0]).unwrap();
        assert_ne!(h, config_hash("cfg", "sc", &s3));
        assert!(SweepSpace::single("p", &[]).is_err());
        assert!(SweepSpace::single("p", &[f64::NAN]).is_err());
    }
}
