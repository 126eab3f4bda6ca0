//! Robust evaluations of a tune: a candidate point is also evaluated at neighbouring parameter
//! values and on plant variants, and scored by the worst case (or a quantile) of the nominal loop
//! and its variants.
//!
//! * A **neighbour** multiplies one tuned parameter by a factor (`1 ± ε` for
//!   `neighbourhood = { relative = ε }`; a parameter at 0 moves by `(factor − 1)·(hi − lo)`
//!   instead), everything else as at the candidate: the design and the simulation are redone, so
//!   a knife-edge point scores what its neighbours score.
//! * A **plant variant** sets config paths (a finer or coarser mesh `plant_n_d`, a physical
//!   parameter) on the *simulated plant only*: the candidate's design (made on the nominal
//!   model) runs on the variant's plant, as in the paper's step (iv). For a nonlinear plant the
//!   variant's model replaces the nominal one around the nominal operating point `(x*, u*)`, which
//!   is what the controller was designed for.
//!
//! Every variant is evaluated in parallel (rayon, in the pool the caller installs), and its
//! measurements are stored in the point's record ([`PointResult::variants`], in variant order),
//! so a resumed tune scores a point without re-running it. The score depends only on the
//! measurements: the same for any number of jobs.

use std::collections::BTreeMap;

use rayon::prelude::*;

use super::{ParamSpec, Standing};
use crate::error::PipelineError;
use crate::error::TuneError;
use crate::load::with_param;
use crate::measure::{measure, Measured, VariantResult};
use crate::point::{PointResult, PointRun, StudyBase};
use crate::setup::Setup;
use crate::simulation::PlantModel;

/// The factors of the sensitivity table: ±1 % and ±5 %.
pub const SENSITIVITY_FACTORS: [f64; 4] = [0.95, 0.99, 1.01, 1.05];

/// A best point whose neighbours or plant variants score more than this much worse (relative)
/// is reported as fragile.
pub const FRAGILE: f64 = 0.2;

/// What a robust tune evaluates besides the nominal loop, and how it scores a candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct Robustness {
    /// Factors applied to each tuned parameter in turn (`[1 − ε, 1 + ε]`; empty: no
    /// neighbours).
    pub factors: Vec<f64>,
    /// Plant variants: the paths and values set on the simulated plant.
    pub plants: Vec<Vec<(String, f64)>>,
    /// The score is the `quantile` of the sorted values of the nominal loop and its variants
    /// (1: the worst case).
    pub quantile: f64,
}

impl Default for Robustness {
    fn default() -> Self {
        Self::none()
    }
}

/// One variant of a candidate point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Variant {
    /// Parameter `param` multiplied by `factor`.
    Neighbour {
        /// Index of the tuned parameter.
        param: usize,
        /// The factor.
        factor: f64,
    },
    /// Plant variant `k` of [`Robustness::plants`].
    Plant(usize),
}

impl Robustness {
    /// No variants: the nominal loop only.
    pub fn none() -> Self {
        Self {
            factors: Vec::new(),
            plants: Vec::new(),
            quantile: 1.0,
        }
    }

    /// `neighbourhood = { relative = ε }`, `plants`, `quantile` of a `[tune.NAME]`, checked.
    /// Errors name the key (`neighbourhood.relative`, `plants`, `quantile`).
    pub fn from_config(
        relative: Option<f64>,
        plants: &[BTreeMap<String, f64>],
        quantile: Option<f64>,
    ) -> Result<Self, TuneError> {
        let key = |key: &str, message: String| TuneError::Key {
            key: key.into(),
            message,
        };
        let mut factors = Vec::new();
        if let Some(e) = relative {
            if !(e > 0.0 && e < 1.0) {
                return Err(key(
                    "neighbourhood.relative",
                    format!("{e} is not a relative step in (0, 1) (e.g. 0.02 for ±2 %)"),
                ));
            }
            factors = vec![1.0 - e, 1.0 + e];
        }
        for (k, p) in plants.iter().enumerate() {
            if p.is_empty() {
                return Err(key(
                    "plants",
                    format!("variant {k} sets nothing (expected {{ \"PATH\" = VALUE, … }})"),
                ));
            }
            if let Some((path, v)) = p.iter().find(|(_, v)| !v.is_finite()) {
                return Err(key(
                    "plants",
                    format!("variant {k}: `{path}` = {v} is not finite"),
                ));
            }
        }
        let q = quantile.unwrap_or(1.0);
        if !(q > 0.0 && q <= 1.0) {
            return Err(key(
                "quantile",
                format!("{q} is not in (0, 1] (1 is the worst case)"),
            ));
        }
        if quantile.is_some() && factors.is_empty() && plants.is_empty() {
            return Err(key(
                "quantile",
                "a quantile needs a robustness set (`neighbourhood` or `plants`)".into(),
            ));
        }
        Ok(Self {
            factors,
            plants: plants
                .iter()
                .map(|p| p.iter().map(|(k, v)| (k.clone(), *v)).collect())
                .collect(),
            quantile: q,
        })
    }

    /// Whether only the nominal loop is evaluated.
    pub fn is_empty(&self) -> bool {
        self.factors.is_empty() && self.plants.is_empty()
    }

    /// The variants for `d` parameters: each parameter with each factor, then the plants.
    pub fn variants(&self, d: usize) -> Vec<Variant> {
        let mut v: Vec<Variant> = (0..d)
            .flat_map(|param| {
                self.factors
                    .iter()
                    .map(move |&factor| Variant::Neighbour { param, factor })
            })
            .collect();
        v.extend((0..self.plants.len()).map(Variant::Plant));
        v
    }

    /// A variant's name in records and tables: `LABEL × 1.02`, `plant: PATH = VALUE, …`.
    pub fn name(&self, v: Variant, params: &[ParamSpec]) -> String {
        match v {
            Variant::Neighbour { param, factor } => {
                // Rounded to 1e-6 %: `1 − 0.98` is not exactly 0.02.
                let pct = ((factor - 1.0) * 1e8).round() / 1e6;
                format!("{} {pct:+}%", params[param].label)
            }
            Variant::Plant(k) => {
                let set: Vec<String> = self.plants[k]
                    .iter()
                    .map(|(p, v)| format!("{p} = {v}"))
                    .collect();
                format!("plant: {}", set.join(", "))
            }
        }
    }

    /// The part of a tune's resume key: what each evaluation computes besides the nominal loop.
    pub fn key(&self) -> String {
        if self.is_empty() {
            return String::new();
        }
        let plants: Vec<String> = self
            .plants
            .iter()
            .map(|p| {
                let s: Vec<String> = p.iter().map(|(k, v)| format!("{k}={v:e}")).collect();
                format!("{{{}}}", s.join(","))
            })
            .collect();
        format!(
            "; robust factors={:?} plants=[{}]",
            self.factors,
            plants.join(",")
        )
    }

    /// The index of the scored value among `n` sorted values: `⌈q·n⌉ − 1`.
    fn rank(&self, n: usize) -> usize {
        ((self.quantile * n as f64).ceil() as usize).clamp(1, n) - 1
    }

    /// The score of a candidate from the standings of its nominal loop and its variants: the
    /// standing at the quantile's rank in the ranking order (admissible by objective, then
    /// violating, then failed); the worst by default.
    pub fn score(&self, mut standings: Vec<Standing>) -> Standing {
        standings.sort_by(|a, b| {
            let (ka, kb) = (a.key(), b.key());
            ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
        });
        let r = self.rank(standings.len());
        standings.swap_remove(r)
    }

    /// The quantile of plain values (a second objective of a Pareto tune).
    pub fn score_values(&self, mut values: Vec<f64>) -> f64 {
        if values.is_empty() {
            return f64::NAN;
        }
        values.sort_by(f64::total_cmp);
        values[self.rank(values.len())]
    }
}

/// The parameter values of neighbour `factor` of parameter `i` at `point`.
pub fn neighbour(params: &[ParamSpec], point: &[f64], i: usize, factor: f64) -> Vec<f64> {
    let mut p = point.to_vec();
    p[i] = if point[i] == 0.0 {
        (factor - 1.0) * (params[i].hi - params[i].lo)
    } else {
        point[i] * factor
    };
    p
}

/// The simulation plant of variant `set` of the candidate `run`: the variant's config (the
/// candidate's with `set` applied) builds the plant; a nonlinear plant keeps the candidate's
/// operating point.
pub fn variant_plant(run: &PointRun, set: &[(String, f64)]) -> Result<PlantModel, PipelineError> {
    let mut loaded = run.setup.loaded.clone();
    for (path, v) in set {
        loaded = with_param(&loaded, path, *v)?;
    }
    let vs = Setup::new(loaded)?;
    let plant = vs.plant(None)?;
    Ok(match (plant, &run.setup.nonlinear) {
        (PlantModel::Nonlinear { plant, x0 }, Some(nominal)) => PlantModel::Nonlinear {
            plant: crate::nonlinear_plant::NonlinearPlant {
                model: plant.model,
                expr: plant.expr,
                ..nominal.clone()
            },
            x0,
        },
        (p, _) => p,
    })
}

/// What a robust evaluation needs besides the point.
pub struct RobustContext<'a> {
    /// The base config, its observers, the scenario and the design options.
    pub study: &'a StudyBase<'a>,
    /// The tuned parameters.
    pub params: &'a [ParamSpec],
}

impl RobustContext<'_> {
    fn paths(&self) -> Vec<String> {
        self.params.iter().map(|p| p.path.clone()).collect()
    }

    /// Designs and simulates the scenario at `point` on the configured plant.
    fn run(&self, point: &[f64]) -> Result<PointRun, PipelineError> {
        let loaded = super::apply_params(&self.study.setup.loaded, &self.paths(), point)?;
        self.study.run(loaded)
    }

    /// The nominal evaluation at `point` and each variant of `robust` (in parallel), stored in
    /// the result's `variants`. A failed nominal design or simulation is the point's error.
    pub fn evaluate(
        &self,
        robust: &Robustness,
        point: &[f64],
    ) -> Result<PointResult, PipelineError> {
        let run = self.run(point)?;
        let variants = robust
            .variants(self.params.len())
            .par_iter()
            .map(|&v| {
                let outcome = self.variant(robust, &run, point, v);
                VariantResult {
                    name: robust.name(v, self.params),
                    tune: outcome.as_ref().ok().cloned(),
                    error: outcome.err().map(|e| e.to_string()),
                }
            })
            .collect();
        Ok(PointResult {
            tune: Some(measure(&run.sim, &run.margins())),
            variants,
            ..run.result()
        })
    }

    fn variant(
        &self,
        robust: &Robustness,
        run: &PointRun,
        point: &[f64],
        v: Variant,
    ) -> Result<Measured, PipelineError> {
        match v {
            Variant::Neighbour { param, factor } => {
                let r = self.run(&neighbour(self.params, point, param, factor))?;
                Ok(measure(&r.sim, &r.margins()))
            }
            Variant::Plant(k) => {
                let plant = variant_plant(run, &robust.plants[k])?;
                let sim = run.setup.run_scenario_tracking(
                    &plant,
                    &run.set,
                    &self.study.scenario,
                    None,
                    true,
                )?;
                Ok(measure(&sim, &run.margins()))
            }
        }
    }
}

/// One row of the sensitivity table of a best point.
#[derive(Debug, Clone, PartialEq)]
pub struct SensitivityRow {
    /// The variant ([`Robustness::name`]).
    pub name: String,
    /// Its standing (the objective of its loop, or why it has none).
    pub standing: Standing,
}

impl SensitivityRow {
    /// `objective / nominal − 1` (∞ for a failed variant).
    pub fn change(&self, nominal: f64) -> f64 {
        match self.standing.objective() {
            Some(v) => v / nominal - 1.0,
            None => f64::INFINITY,
        }
    }
}

/// The objective of the best point at ±1 % and ±5 % of each parameter and on each plant
/// variant ([`SENSITIVITY_FACTORS`]), evaluated in a pool of `jobs` threads; with the nominal
/// standing first.
pub fn sensitivity(
    ctx: &RobustContext<'_>,
    spec: &super::TuneSpec,
    point: &[f64],
    jobs: usize,
) -> Result<(Standing, Vec<SensitivityRow>), PipelineError> {
    let probe = Robustness {
        factors: SENSITIVITY_FACTORS.to_vec(),
        plants: spec.robust.plants.clone(),
        quantile: 1.0,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .map_err(|e| {
            crate::error::invalid(format!("cannot build a pool of {jobs} threads: {e}"))
        })?;
    let r = pool.install(|| ctx.evaluate(&probe, point))?;
    let nominal = r
        .tune
        .as_ref()
        .map(|m| spec.standing_of(m))
        .unwrap_or(Standing::Failed {
            reason: "no measurement".into(),
        });
    let rows = r
        .variants
        .iter()
        .map(|v| SensitivityRow {
            name: v.name.clone(),
            standing: match (&v.tune, &v.error) {
                (Some(m), _) => spec.standing_of(m),
                (None, e) => Standing::Failed {
                    reason: e.clone().unwrap_or_else(|| "no measurement".into()),
                },
            },
        })
        .collect();
    Ok((nominal, rows))
}

/// Whether a best point of objective `nominal` is fragile: a row more than [`FRAGILE`] worse.
pub fn fragile(nominal: f64, rows: &[SensitivityRow]) -> bool {
    rows.iter().any(|r| r.change(nominal) > FRAGILE)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn adm(v: f64) -> Standing {
        Standing::Admissible { objective: v }
    }

    #[test]
    fn scores_are_the_worst_case_or_the_quantile() {
        let worst = Robustness {
            factors: vec![0.98, 1.02],
            ..Robustness::none()
        };
        let s = vec![adm(2.0), adm(3.5), adm(2.5)];
        assert_eq!(worst.score(s.clone()), adm(3.5));
        let q = Robustness {
            quantile: 0.5,
            ..worst.clone()
        };
        // ⌈0.5·3⌉ − 1 = 1: the median.
        assert_eq!(q.score(s), adm(2.5));
        // A failed variant is the worst case; a quantile below it passes over it.
        let f = Standing::Failed { reason: "x".into() };
        let s = vec![adm(2.0), f.clone(), adm(2.5), adm(2.2)];
        assert_eq!(worst.score(s.clone()), f);
        let q = Robustness {
            quantile: 0.75,
            ..worst.clone()
        };
        assert_eq!(q.score(s), adm(2.5));
        assert_eq!(worst.score_values(vec![1.0, 4.0, 2.0]), 4.0);
    }

    #[test]
    fn variants_names_and_checks() {
        let params = vec![ParamSpec {
            path: "a.b".into(),
            label: "δ".into(),
            lo: 0.0,
            hi: 2.0,
            scale: crate::config::TuneScale::Linear,
        }];
        let mut plant = BTreeMap::new();
        plant.insert("model.timoshenko.plant_n_d".to_string(), 50.0);
        let r = Robustness::from_config(Some(0.02), std::slice::from_ref(&plant), None).unwrap();
        let v = r.variants(1);
        assert_eq!(v.len(), 3);
        assert_eq!(r.name(v[0], &params), "δ -2%");
        assert_eq!(r.name(v[1], &params), "δ +2%");
        assert_eq!(
            r.name(v[2], &params),
            "plant: model.timoshenko.plant_n_d = 50"
        );
        assert!(r.key().contains("plant_n_d=5e1"), "{}", r.key());
        assert_eq!(Robustness::none().key(), "");
        // Relative steps; a parameter at 0 moves by a fraction of its range.
        assert_eq!(neighbour(&params, &[0.5], 0, 1.02), vec![0.51]);
        assert!((neighbour(&params, &[0.0], 0, 0.98)[0] + 0.04).abs() < 1e-15);
        let e = |r: Result<Robustness, TuneError>| r.unwrap_err().to_string();
        assert!(e(Robustness::from_config(Some(1.5), &[], None))
            .starts_with("neighbourhood.relative: 1.5"));
        assert!(e(Robustness::from_config(None, &[BTreeMap::new()], None))
            .starts_with("plants: variant 0 sets nothing"));
        assert!(e(Robustness::from_config(Some(0.1), &[], Some(0.0))).starts_with("quantile: 0"));
        assert!(e(Robustness::from_config(None, &[], Some(0.5))).contains("needs a robustness set"));
    }
}
