//! What to record, and the recorded [`Trajectory`] (CSV output with a header).

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{invalid, Result, SimError};

/// One recorded signal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ProbeKind {
    /// `row · x` — a linear functional of the plant state (e.g. the tip displacement row
    /// `C_w` of the fine beam). Length n (the plant's, in its own ordering).
    Plant(Vec<f64>),
    /// `row · x̂ + offset` — a functional of the observer state (e.g. `C_w` of the design
    /// model; for deviation coordinates `offset = row · x*` gives the absolute estimate).
    Observer {
        /// Length n_c.
        row: Vec<f64>,
        /// Added constant.
        offset: f64,
    },
    /// `x_i`.
    PlantState(usize),
    /// `x̂_i` (the deviation `δx̂_i` for deviation-coordinate loops).
    ObserverState(usize),
    /// `u_j(t_k)` (absolute: `u* + δu` for deviation loops).
    Input(usize),
    /// `y_j(t_k)` (absolute).
    Output(usize),
    /// `r_j(t_k)`.
    Reference(usize),
    /// Plant energy `H(x_k)`.
    PlantEnergy,
    /// Controller energy `H_c = ½ x̂ᵀQ_c x̂` (needs [`crate::Observer`] with an energy matrix).
    ControllerEnergy,
    /// Discrete power-balance residual of the step ending at `t_k` (0 at `t_0`):
    /// `H(x_k) − H(x_{k−1}) − Δt(−∇̄Hᵀ R ∇̄H + u_{k−½}ᵀ y_{k−½})`, where `∇̄H` is the discrete
    /// gradient (`Q x_{k−½}` for a linear plant). Zero up to rounding for the schemes here.
    PowerBalanceResidual,
}

/// A named signal to record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Probe {
    /// Column name in the CSV header (no commas, quotes or newlines).
    pub name: String,
    /// What is recorded.
    pub kind: ProbeKind,
}

impl Probe {
    /// A probe.
    pub fn new(name: impl Into<String>, kind: ProbeKind) -> Self {
        Self {
            name: name.into(),
            kind,
        }
    }
    /// `row · x`.
    pub fn plant(name: impl Into<String>, row: Vec<f64>) -> Self {
        Self::new(name, ProbeKind::Plant(row))
    }
    /// `row · x̂ + offset`.
    pub fn observer(name: impl Into<String>, row: Vec<f64>, offset: f64) -> Self {
        Self::new(name, ProbeKind::Observer { row, offset })
    }
}

/// Which signals to record, every how many steps (samples at `t_k`, `k = 0, every, 2·every, …`),
/// and which of them to measure at full resolution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recording {
    /// Decimation (≥ 1).
    pub every: usize,
    /// Signals.
    pub probes: Vec<Probe>,
    /// Probes whose step-response metrics are tracked on every integration step (not only on
    /// the recorded samples), in [`Trajectory::metrics`].
    #[serde(default)]
    pub tracked: Vec<TrackedMetric>,
}

/// A probe measured on every integration step ([`crate::metrics::MetricsTracker`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackedMetric {
    /// The probe's name (one of [`Recording::probes`]; not the power-balance residual).
    pub probe: String,
    /// Target and band of the settling test.
    pub spec: crate::metrics::SettlingSpec,
}

impl Recording {
    /// Empty recording at the given decimation.
    pub fn new(every: usize) -> Self {
        Self {
            every,
            probes: Vec::new(),
            tracked: Vec::new(),
        }
    }
    /// Tracks the metrics of probe `probe` towards `spec` on every integration step.
    pub fn track(mut self, probe: impl Into<String>, spec: crate::metrics::SettlingSpec) -> Self {
        self.tracked.push(TrackedMetric {
            probe: probe.into(),
            spec,
        });
        self
    }
    /// Adds a probe.
    pub fn with(mut self, probe: Probe) -> Self {
        self.probes.push(probe);
        self
    }
    /// Adds one probe per plant state, named `{prefix}{i}`.
    pub fn with_plant_states(mut self, prefix: &str, n: usize) -> Self {
        for i in 0..n {
            self.probes
                .push(Probe::new(format!("{prefix}{i}"), ProbeKind::PlantState(i)));
        }
        self
    }
    /// Adds one probe per observer state, named `{prefix}{i}`.
    pub fn with_observer_states(mut self, prefix: &str, n: usize) -> Self {
        for i in 0..n {
            self.probes.push(Probe::new(
                format!("{prefix}{i}"),
                ProbeKind::ObserverState(i),
            ));
        }
        self
    }
}

/// A probe resolved against a loop: rows sparse, in the integrator's internal ordering.
#[derive(Debug, Clone)]
pub(crate) enum Resolved {
    Plant(Vec<(usize, f64)>),
    Observer(Vec<(usize, f64)>, f64),
    Input(usize),
    Output(usize),
    Reference(usize),
    PlantEnergy,
    ControllerEnergy,
    Balance,
}

/// Values available at a recording node.
pub(crate) struct Node<'a> {
    pub x: &'a [f64],
    pub xh: &'a [f64],
    pub u: &'a [f64],
    pub y: &'a [f64],
    pub r: &'a [f64],
    pub h: f64,
    pub hc: f64,
    pub balance: f64,
}

impl Resolved {
    /// Whether the probe reads `u`, `y` or `r` of a node.
    pub(crate) fn needs_io(&self) -> bool {
        matches!(self, Self::Input(_) | Self::Output(_) | Self::Reference(_))
    }
    /// Whether the probe reads an energy of a node.
    pub(crate) fn needs_energy(&self) -> bool {
        matches!(self, Self::PlantEnergy | Self::ControllerEnergy)
    }

    pub(crate) fn eval(&self, nd: &Node<'_>) -> f64 {
        match self {
            Self::Plant(row) => row.iter().map(|&(i, v)| v * nd.x[i]).sum(),
            Self::Observer(row, off) => off + row.iter().map(|&(i, v)| v * nd.xh[i]).sum::<f64>(),
            Self::Input(j) => nd.u[*j],
            Self::Output(j) => nd.y[*j],
            Self::Reference(j) => nd.r[*j],
            Self::PlantEnergy => nd.h,
            Self::ControllerEnergy => nd.hc,
            Self::Balance => nd.balance,
        }
    }
}

/// Resolves probes. `map` sends a plant state index to the internal index.
pub(crate) fn resolve(
    rec: &Recording,
    n: usize,
    nc: usize,
    m: usize,
    has_energy: bool,
    map: &dyn Fn(usize) -> usize,
) -> Result<Vec<Resolved>> {
    if rec.every == 0 {
        return Err(invalid("recording.every", "must be ≥ 1"));
    }
    let mut names = std::collections::BTreeSet::new();
    let mut out = Vec::with_capacity(rec.probes.len());
    for (k, p) in rec.probes.iter().enumerate() {
        let field = format!("recording.probes[{k}] ({})", p.name);
        if p.name.is_empty() || p.name.contains([',', '"', '\n', '\r']) || p.name == "t" {
            return Err(invalid(
                field,
                "name must be non-empty, not \"t\", without , \" or newline",
            ));
        }
        if !names.insert(p.name.clone()) {
            return Err(invalid(field, "duplicate name"));
        }
        let idx = |i: usize, lim: usize, what: &str| -> Result<usize> {
            if i < lim {
                Ok(i)
            } else {
                Err(invalid(
                    format!("recording.probes[{k}]"),
                    format!("{what} index {i} ≥ {lim}"),
                ))
            }
        };
        let sparse_row = |row: &[f64], len: usize, what: &str| -> Result<Vec<(usize, f64)>> {
            if row.len() != len {
                return Err(invalid(
                    format!("recording.probes[{k}]"),
                    format!("{what} row has length {}, expected {len}", row.len()),
                ));
            }
            if row.iter().any(|v| !v.is_finite()) {
                return Err(invalid(
                    format!("recording.probes[{k}]"),
                    "non-finite row entry",
                ));
            }
            Ok(row
                .iter()
                .enumerate()
                .filter(|(_, v)| **v != 0.0)
                .map(|(i, &v)| (i, v))
                .collect())
        };
        out.push(match &p.kind {
            ProbeKind::Plant(row) => Resolved::Plant(
                sparse_row(row, n, "plant")?
                    .into_iter()
                    .map(|(i, v)| (map(i), v))
                    .collect(),
            ),
            ProbeKind::Observer { row, offset } => {
                Resolved::Observer(sparse_row(row, nc, "observer")?, *offset)
            }
            ProbeKind::PlantState(i) => {
                Resolved::Plant(vec![(map(idx(*i, n, "plant state")?), 1.0)])
            }
            ProbeKind::ObserverState(i) => {
                Resolved::Observer(vec![(idx(*i, nc, "observer state")?, 1.0)], 0.0)
            }
            ProbeKind::Input(j) => Resolved::Input(idx(*j, m, "input")?),
            ProbeKind::Output(j) => Resolved::Output(idx(*j, m, "output")?),
            ProbeKind::Reference(j) => Resolved::Reference(idx(*j, m, "reference")?),
            ProbeKind::PlantEnergy => Resolved::PlantEnergy,
            ProbeKind::ControllerEnergy => {
                if !has_energy {
                    return Err(invalid(field, "the observer has no energy matrix Q_c"));
                }
                Resolved::ControllerEnergy
            }
            ProbeKind::PowerBalanceResidual => Resolved::Balance,
        });
    }
    Ok(out)
}

/// The tracked metrics of a recording, resolved: the probe index of each and its tracker.
pub(crate) struct Trackers {
    pub(crate) list: Vec<(usize, crate::metrics::MetricsTracker)>,
    /// Whether some tracked probe reads `u`, `y` or `r`, or an energy.
    pub(crate) needs_io: bool,
    pub(crate) needs_energy: bool,
}

impl Trackers {
    /// Resolves `rec.tracked` against the resolved `probes` (same order as `rec.probes`).
    pub(crate) fn new(rec: &Recording, probes: &[Resolved]) -> Result<Self> {
        let mut list = Vec::with_capacity(rec.tracked.len());
        for (k, tm) in rec.tracked.iter().enumerate() {
            let field = format!("recording.tracked[{k}] ({})", tm.probe);
            let Some(i) = rec.probes.iter().position(|p| p.name == tm.probe) else {
                return Err(invalid(field, "no probe of this name"));
            };
            if matches!(probes[i], Resolved::Balance) {
                return Err(invalid(
                    field,
                    "the power-balance residual is formed on recorded steps only",
                ));
            }
            list.push((i, crate::metrics::MetricsTracker::new(&tm.probe, tm.spec)));
        }
        let needs_io = list.iter().any(|(i, _)| probes[*i].needs_io());
        let needs_energy = list.iter().any(|(i, _)| probes[*i].needs_energy());
        Ok(Self {
            list,
            needs_io,
            needs_energy,
        })
    }

    /// Whether anything is tracked.
    pub(crate) fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// Feeds every tracker its probe's value at the node `nd` (time `t`).
    pub(crate) fn push(&mut self, t: f64, probes: &[Resolved], nd: &Node<'_>) {
        for (i, tr) in &mut self.list {
            tr.push(t, probes[*i].eval(nd));
        }
    }

    /// The metrics, in the order of `Recording::tracked`.
    pub(crate) fn finish(self) -> Result<Vec<crate::metrics::Metrics>> {
        self.list.into_iter().map(|(_, tr)| tr.finish()).collect()
    }
}

/// Recorded time series: sample times and one column per probe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Sample times `t_k = k·Δt` (s).
    pub t: Vec<f64>,
    /// `(name, samples)` in probe order.
    pub signals: Vec<(String, Vec<f64>)>,
    /// The metrics of [`Recording::tracked`], measured on every integration step.
    #[serde(default)]
    pub metrics: Vec<crate::metrics::Metrics>,
}

impl Trajectory {
    pub(crate) fn with_names(names: impl Iterator<Item = String>, cap: usize) -> Self {
        Self {
            t: Vec::with_capacity(cap),
            signals: names.map(|n| (n, Vec::with_capacity(cap))).collect(),
            metrics: Vec::new(),
        }
    }

    pub(crate) fn push(&mut self, t: f64, probes: &[Resolved], nd: &Node<'_>) {
        self.t.push(t);
        for (p, (_, s)) in probes.iter().zip(&mut self.signals) {
            s.push(p.eval(nd));
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// No samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// The samples of a signal by name.
    pub fn signal(&self, name: &str) -> Option<&[f64]> {
        self.signals
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, s)| s.as_slice())
    }
    /// CSV text: header `t,<name>,…`, one row per sample, numbers in shortest round-trip
    /// scientific notation.
    pub fn to_csv(&self) -> String {
        let mut s = String::with_capacity(self.t.len() * (1 + self.signals.len()) * 24);
        s.push('t');
        for (n, _) in &self.signals {
            s.push(',');
            s.push_str(n);
        }
        s.push('\n');
        for (k, t) in self.t.iter().enumerate() {
            s.push_str(&format!("{t:e}"));
            for (_, v) in &self.signals {
                s.push_str(&format!(",{:e}", v[k]));
            }
            s.push('\n');
        }
        s
    }
    /// Writes [`Trajectory::to_csv`] to `path`.
    pub fn write_csv(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let io = |source| SimError::Io {
            path: path.display().to_string(),
            source,
        };
        let mut f = std::fs::File::create(path).map_err(io)?;
        f.write_all(self.to_csv().as_bytes()).map_err(io)?;
        Ok(())
    }
}
