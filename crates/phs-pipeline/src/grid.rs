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

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::SweepConfig;
use crate::error::{invalid, GridError, PipelineError};
use crate::hash::StableHash;
use crate::limits::{Limit, Limits, OverLimit};
use crate::load::with_param;
use crate::loaded::{named, LoadedConfig};
use crate::matexpr::fmt_num;
use crate::names::slug;
use crate::quote::shown;
use crate::setup::Setup;

/// Where the points of a points file came from (for messages about its columns).
#[derive(Debug, Clone, PartialEq)]
pub struct PointsOrigin {
    /// The CSV file.
    pub file: PathBuf,
    /// 1-based line of its header.
    pub header_line: usize,
}

/// The ordered points of a sweep. A grid is kept as its axes and its points are decoded from
/// their index (mixed radix, the last parameter fastest), so a shard of a large grid never
/// builds the whole grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SpaceRepr", into = "SpaceRepr")]
pub struct SweepSpace {
    /// Dotted config paths, one per coordinate.
    pub params: Vec<String>,
    points: Points,
    origin: Option<PointsOrigin>,
}

#[derive(Debug, Clone, PartialEq)]
enum Points {
    /// The points one by one (a parameter's values, a points file, a tune's evaluations).
    List(Vec<Vec<f64>>),
    /// The cartesian product of one list of values per parameter, `len` points.
    Grid { axes: Vec<Vec<f64>>, len: usize },
}

/// How a [`SweepSpace`] is written in a shard manifest: `points` (one list per point) or `axes`
/// (one list of values per parameter of a grid).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpaceRepr {
    params: Vec<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    points: Option<Vec<Vec<f64>>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    axes: Option<Vec<Vec<f64>>>,
}

impl From<SweepSpace> for SpaceRepr {
    fn from(s: SweepSpace) -> Self {
        let (points, axes) = match s.points {
            Points::List(p) => (Some(p), None),
            Points::Grid { axes, .. } => (None, Some(axes)),
        };
        SpaceRepr {
            params: s.params,
            points,
            axes,
        }
    }
}

impl TryFrom<SpaceRepr> for SweepSpace {
    type Error = GridError;

    fn try_from(r: SpaceRepr) -> Result<Self, GridError> {
        match (r.points, r.axes) {
            (Some(points), None) => Self::from_points(r.params, points),
            (None, Some(axes)) => {
                if axes.len() != r.params.len() {
                    return Err(GridError::Definition(format!(
                        "a grid of {} parameter(s) with {} list(s) of values",
                        r.params.len(),
                        axes.len()
                    )));
                }
                if !r.params.windows(2).all(|w| w[0] < w[1]) {
                    return Err(GridError::Definition(
                        "the parameters of a grid are not sorted by path without repeats".into(),
                    ));
                }
                Self::grid(&r.params.into_iter().zip(axes).collect())
            }
            _ => Err(GridError::Definition(
                "a sweep's points are given by exactly one of `points` and `axes`".into(),
            )),
        }
    }
}

impl SweepSpace {
    /// One parameter over `values`.
    pub fn single(param: &str, values: &[f64]) -> Result<Self, GridError> {
        if values.is_empty() {
            return Err(GridError::NoValues(param.to_string()));
        }
        check_finite(param, values)?;
        Limits::from_env()?
            .check(
                Limit::SweepPoints,
                values.len() as f64,
                format!("the values of `{}`", shown(param)),
            )
            .map_err(GridError::OverLimit)?;
        Ok(Self {
            params: vec![param.to_string()],
            points: Points::List(values.iter().map(|&v| vec![v]).collect()),
            origin: None,
        })
    }

    /// Points given one by one: `params`, one finite value each per point, at least one point.
    pub fn from_points(params: Vec<String>, points: Vec<Vec<f64>>) -> Result<Self, GridError> {
        check_params(&params)?;
        if points.is_empty() {
            return Err(GridError::Definition("no points".into()));
        }
        let limits = Limits::from_env()?;
        limits
            .check(Limit::SweepPoints, points.len() as f64, "the points")
            .map_err(GridError::OverLimit)?;
        for (i, p) in points.iter().enumerate() {
            if p.len() != params.len() {
                return Err(GridError::Definition(format!(
                    "point {i} has {} coordinate(s) for {} parameter(s)",
                    p.len(),
                    params.len()
                )));
            }
            for (name, &v) in params.iter().zip(p) {
                if !v.is_finite() {
                    return Err(GridError::NotFinite {
                        param: name.clone(),
                        index: i,
                        value: v,
                    });
                }
            }
        }
        Ok(Self {
            params,
            points: Points::List(points),
            origin: None,
        })
    }

    /// The cartesian product of `grid` (parameters sorted by path, the last varying fastest).
    /// The number of points is counted (without overflow) and checked against
    /// [`Limits::sweep_points`] before anything is built; the points themselves are never
    /// built, [`Self::point`] decodes them from their index.
    pub fn grid(grid: &BTreeMap<String, Vec<f64>>) -> Result<Self, GridError> {
        if grid.is_empty() {
            return Err(GridError::Definition("`grid` has no parameters".into()));
        }
        let params: Vec<String> = grid.keys().cloned().collect();
        check_params(&params)?;
        for (p, vals) in grid {
            if vals.is_empty() {
                return Err(GridError::NoValues(p.clone()));
            }
            check_finite(p, vals)?;
        }
        let limits = Limits::from_env()?;
        let counts: Vec<usize> = grid.values().map(Vec::len).collect();
        let len = counts.iter().try_fold(1usize, |a, &n| a.checked_mul(n));
        let estimate = counts.iter().map(|&n| n as f64).product::<f64>();
        let how = || {
            let c: Vec<String> = counts.iter().map(usize::to_string).collect();
            format!(
                "a grid of {} parameter(s) with {} values",
                counts.len(),
                c.join(" × ")
            )
        };
        let len = len
            .filter(|&l| l as u64 <= limits.sweep_points)
            .ok_or_else(|| over(&limits, Limit::SweepPoints, estimate, how()))?;
        Ok(Self {
            params,
            points: Points::Grid {
                axes: grid.values().cloned().collect(),
                len,
            },
            origin: None,
        })
    }

    /// The rows of a CSV file: a header of parameter paths, then one point per line (blank
    /// lines and lines starting with `#` are skipped; a leading UTF-8 byte-order mark is
    /// ignored). Checked in one pass, in time linear in the file's size; the columns and rows
    /// are checked against [`Limits::sweep_params`] and [`Limits::sweep_points`].
    pub fn from_csv(file: &Path) -> Result<Self, GridError> {
        let err = |line: usize, message: String| GridError::PointsFile {
            file: file.to_path_buf(),
            line,
            message,
        };
        let limits = Limits::from_env()?;
        let bytes = std::fs::read(file).map_err(|e| GridError::PointsRead {
            file: file.to_path_buf(),
            message: e.to_string(),
        })?;
        let text = std::str::from_utf8(&bytes).map_err(|e| {
            let line = bytes[..e.valid_up_to()]
                .iter()
                .filter(|&&b| b == b'\n')
                .count()
                + 1;
            err(line, "not UTF-8 text (save the file as UTF-8 CSV)".into())
        })?;
        let text = text.strip_prefix('\u{FEFF}').unwrap_or(text);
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
        let params = header_params(header, &limits, |m| err(hline, m))?;
        let mut points = Vec::new();
        for (line, row) in rows {
            if points.len() as u64 >= limits.sweep_points {
                let n = points.len() as f64 + 1.0;
                let o = over(
                    &limits,
                    Limit::SweepPoints,
                    n,
                    "the rows of the points file".into(),
                );
                return Err(err(line, o.to_string()));
            }
            points.push(csv_row(row, &params, |m| err(line, m))?);
        }
        if points.is_empty() {
            return Err(err(hline, "no points after the header".into()));
        }
        Ok(Self {
            params,
            points: Points::List(points),
            origin: Some(PointsOrigin {
                file: file.to_path_buf(),
                header_line: hline,
            }),
        })
    }

    /// The points of a config's `[sweep.NAME]` (a points file is relative to the config's
    /// directory). Errors name the file, line and key (a points file's own errors name that
    /// file and its line).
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
        Self::from_csv(&file).map_err(|e| match e {
            GridError::PointsFile { .. } => PipelineError::Grid(e),
            e => PipelineError::from(at("points", e)),
        })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        match &self.points {
            Points::List(p) => p.len(),
            Points::Grid { len, .. } => *len,
        }
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The points file the points were read from.
    pub fn origin(&self) -> Option<&PointsOrigin> {
        self.origin.as_ref()
    }

    /// The values of point `index` (one per parameter), `None` past the last point.
    pub fn point(&self, index: usize) -> Option<Vec<f64>> {
        match &self.points {
            Points::List(p) => p.get(index).cloned(),
            Points::Grid { axes, len } => {
                if index >= *len {
                    return None;
                }
                let mut rest = index;
                let mut out = vec![0.0; axes.len()];
                for (slot, axis) in out.iter_mut().zip(axes).rev() {
                    *slot = axis[rest % axis.len()];
                    rest /= axis.len();
                }
                Some(out)
            }
        }
    }

    /// The identity of point `index`: (path, value) per parameter (empty past the last point).
    pub fn identity(&self, index: usize) -> Vec<(String, f64)> {
        self.params
            .iter()
            .cloned()
            .zip(self.point(index).unwrap_or_default())
            .collect()
    }

    /// Whether `point` is point `index` (bit for bit).
    pub fn is_point(&self, index: usize, point: &[(String, f64)]) -> bool {
        self.point(index).is_some_and(|p| {
            p.len() == point.len()
                && self
                    .params
                    .iter()
                    .zip(&p)
                    .zip(point)
                    .all(|((name, v), (n, w))| name == n && v.to_bits() == w.to_bits())
        })
    }

    /// `path = value, …` of point `index`, for messages.
    pub fn describe(&self, index: usize) -> String {
        match self.point(index) {
            Some(_) => describe_point(&self.identity(index)),
            None => format!("(no point {index})"),
        }
    }

    /// The stem of the output files: the parameter's slug for one parameter, else `name`'s.
    pub fn slug(&self, name: &str) -> String {
        match self.params.as_slice() {
            [p] => slug(p),
            _ => slug(name),
        }
    }
}

/// `estimate` over `limit` (for counts known to be over it, or too large to count).
fn over(limits: &Limits, limit: Limit, estimate: f64, how: String) -> GridError {
    GridError::OverLimit(OverLimit {
        limit,
        estimate,
        max: limits.get(limit),
        how,
    })
}

/// Parameters are non-empty and distinct, and not more than [`Limits::sweep_params`].
fn check_params(params: &[String]) -> Result<(), GridError> {
    let limits = Limits::from_env()?;
    limits
        .check(
            Limit::SweepParams,
            params.len() as f64,
            "the sweep's parameters",
        )
        .map_err(GridError::OverLimit)?;
    let mut seen = HashSet::new();
    for p in params {
        if p.is_empty() {
            return Err(GridError::Definition("a parameter path is empty".into()));
        }
        if !seen.insert(p.as_str()) {
            return Err(GridError::Definition(format!(
                "parameter `{}` appears twice",
                shown(p)
            )));
        }
    }
    Ok(())
}

/// The parameter paths of a points file's header (linear time: the columns are counted and
/// checked against the limit first, repeats found with a hash set); `at` places a reason at the
/// header's line.
fn header_params(
    header: &str,
    limits: &Limits,
    at: impl Fn(String) -> GridError,
) -> Result<Vec<String>, GridError> {
    let columns = header.bytes().filter(|&b| b == b',').count() + 1;
    limits
        .check(
            Limit::SweepParams,
            columns as f64,
            "the header's columns (one per parameter)",
        )
        .map_err(|o| at(o.to_string()))?;
    let params: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
    let mut seen = HashSet::new();
    for (c, p) in params.iter().enumerate() {
        if p.is_empty() {
            return Err(at(format!("column {} of the header is empty", c + 1)));
        }
        if !seen.insert(p.as_str()) {
            return Err(at(format!(
                "column {}: parameter `{}` appears twice in the header",
                c + 1,
                shown(p)
            )));
        }
    }
    Ok(params)
}

/// One row of a points file: one finite number per column; `at` places a reason at the row's
/// line.
fn csv_row(
    row: &str,
    params: &[String],
    at: impl Fn(String) -> GridError,
) -> Result<Vec<f64>, GridError> {
    let cells = row.split(',').count();
    if cells != params.len() {
        return Err(at(format!(
            "{cells} value(s), expected {} (one per column: {})",
            params.len(),
            shown(&params.join(", "))
        )));
    }
    let mut point = Vec::with_capacity(cells);
    for (c, cell) in row.split(',').map(str::trim).enumerate() {
        let v: f64 = cell.parse().map_err(|e| {
            at(format!(
                "`{}` (column {}, {}) is not a number: {e}",
                shown(cell),
                c + 1,
                shown(&params[c])
            ))
        })?;
        if !v.is_finite() {
            return Err(at(format!(
                "`{}` (column {}, {}) is not finite",
                shown(cell),
                c + 1,
                shown(&params[c])
            )));
        }
        point.push(v);
    }
    Ok(point)
}

/// `path = value, …`.
pub fn describe_point(point: &[(String, f64)]) -> String {
    point
        .iter()
        .map(|(p, v)| format!("{p} = {}", fmt_num(*v)))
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
/// the scenario, and every point bit for bit (a grid's values per axis, which determine its
/// points). Records and shard files carry it, so results of
/// different inputs are never mixed ([`StableHash`], length-prefixed fields).
pub fn config_hash(config_source: &str, scenario: &str, space: &SweepSpace) -> String {
    let mut h = StableHash::default();
    let mut field = |b: &[u8]| h.field(b);
    field(config_source.as_bytes());
    field(scenario.as_bytes());
    for p in &space.params {
        field(p.as_bytes());
    }
    match &space.points {
        Points::List(points) => {
            for point in points {
                for v in point {
                    field(&v.to_bits().to_le_bytes());
                }
            }
        }
        Points::Grid { axes, .. } => {
            field(b"grid axes");
            for axis in axes {
                field(&(axis.len() as u64).to_le_bytes());
                for v in axis {
                    field(&v.to_bits().to_le_bytes());
                }
            }
        }
    }
    h.hex()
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
    pub fn resolve(&self, setup: &Setup) -> Result<ResolvedSweep, PipelineError> {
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
        for (c, (p, v)) in space.identity(0).into_iter().enumerate() {
            probe = with_param(&probe, &p, v).map_err(|e| match space.origin() {
                Some(o) => PipelineError::Grid(GridError::PointsFile {
                    file: o.file.clone(),
                    line: o.header_line,
                    message: format!(
                        "column {} `{}` (with the first row's value {}): {} (the config {})",
                        c + 1,
                        shown(&p),
                        fmt_num(v),
                        e.message,
                        loaded.file.display()
                    ),
                }),
                None => PipelineError::from(e),
            })?;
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
        assert_eq!(s.point(0), Some(vec![1.0, 10.0]));
        assert_eq!(s.point(2), Some(vec![1.0, 30.0]));
        assert_eq!(s.point(4), Some(vec![2.0, 20.0]));
        assert_eq!(s.point(6), None);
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
        assert_eq!(s.point(0), Some(vec![1.0, 2.0]));
        assert_eq!(s.point(1), Some(vec![3e-3, 4.0]));
        assert_eq!(s.len(), 2);
        std::fs::write(&f, "a.x,b.y\n1,2\n3\n").unwrap();
        let e = SweepSpace::from_csv(&f).unwrap_err().to_string();
        assert!(
            e.ends_with("p.csv:3: 1 value(s), expected 2 (one per column: a.x, b.y)"),
            "{e}"
        );
        std::fs::write(&f, "a.x\nfoo\n").unwrap();
        let e = SweepSpace::from_csv(&f).unwrap_err().to_string();
        assert!(
            e.contains("p.csv:2: `foo` (column 1, a.x) is not a number"),
            "{e}"
        );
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
    fn with_sweep(table: &str) -> Result<crate::loaded::LoadedConfig, crate::error::ConfigError> {
        let cfg = crate::load::tests::MINI;
        crate::load::parse_config(&format!("{cfg}{SIM}\n{table}"), Path::new("m.toml"))
    }

    #[test]
    fn config_sweeps_resolve_files_and_name_bad_keys() {
        let dir = std::env::temp_dir().join(format!("phs-grid-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("pts.csv"), "feedback.lmi.Delta1\n0.001\n0.002\n").unwrap();
        let mut l = with_sweep("[sweep.file]\npoints = \"pts.csv\"\nscenario = \"s\"\n").unwrap();
        l.base_dir = dir.clone();
        let s = SweepSpace::of_config(&l, "file").unwrap();
        assert_eq!((s.len(), s.point(1)), (2, Some(vec![0.002])));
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
