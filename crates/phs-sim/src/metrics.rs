//! Step-response metrics of a recorded signal: settling time (last exit from a band), overshoot,
//! peak — with an explicit "not settled within the horizon".

use serde::{Deserialize, Serialize};

use crate::error::{invalid, Result};

/// Half-width of the settling band around the target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", content = "value", rename_all = "snake_case")]
pub enum Band {
    /// `fraction · |s(t_0) − target|` (the default: 2 %).
    RelativeToInitial(f64),
    /// An absolute half-width in the signal's unit.
    Absolute(f64),
}

/// Target value and band of the settling test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SettlingSpec {
    /// The value the signal should settle to (0 for the beam regulation, `q*` for the MEMS).
    pub target: f64,
    /// Band half-width.
    pub band: Band,
}

impl SettlingSpec {
    /// A spec whose band holds every finite value (`Band::Absolute(f64::MAX)`): for a signal
    /// tracked for its peak deviation from `target` and its error integrals only (a control
    /// input), whose settling test is then trivially passed.
    pub fn unbounded(target: f64) -> Self {
        Self {
            target,
            band: Band::Absolute(f64::MAX),
        }
    }
}

impl Default for SettlingSpec {
    fn default() -> Self {
        Self {
            target: 0.0,
            band: Band::RelativeToInitial(0.02),
        }
    }
}

/// Outcome of the settling test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Settling {
    /// `|s(t) − target| ≤ band` for all `t ≥ time`; `time` interpolates linearly the last
    /// crossing of the band edge (0 if the signal never leaves the band).
    Settled {
        /// Settling time (s, same clock as the samples).
        time: f64,
    },
    /// The last sample is outside the band.
    NotSettled {
        /// Human-readable reason.
        reason: String,
        /// `|s(T) − target|` at the horizon `T`.
        final_deviation: f64,
        /// The band half-width.
        band: f64,
        /// Horizon `T`.
        horizon: f64,
    },
}

impl Settling {
    /// `Some(time)` when settled.
    pub fn time(&self) -> Option<f64> {
        match self {
            Self::Settled { time } => Some(*time),
            Self::NotSettled { .. } => None,
        }
    }
}

/// Metrics of one signal (JSON-serializable).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Signal name.
    pub signal: String,
    /// Spec used.
    pub spec: SettlingSpec,
    /// `s(t_0)`.
    pub initial: f64,
    /// `s(T)`.
    pub final_value: f64,
    /// Band half-width actually used.
    pub band: f64,
    /// Settling outcome.
    pub settling: Settling,
    /// Sample with the largest `|s − target|` (signed value of `s`).
    pub peak_value: f64,
    /// Its time.
    pub peak_time: f64,
    /// `max_t |s(t) − target|`.
    pub max_abs_deviation: f64,
    /// Overshoot: the largest excursion beyond the target on the far side from `s(t_0)`,
    /// `max_t (target − s(t))·sign(target − s(t_0))`, clipped at 0 (`None` if `s(t_0) = target`).
    pub overshoot: Option<f64>,
    /// Overshoot relative to `|s(t_0) − target|`.
    pub overshoot_fraction: Option<f64>,
    /// `∫|s − target| dt` over the samples (trapezoidal rule; on every integration step when
    /// tracked by a simulator).
    #[serde(default)]
    pub iae: f64,
    /// `∫(s − target)² dt` (trapezoidal rule).
    #[serde(default)]
    pub ise: f64,
    /// `∫(t − t₀)|s − target| dt` (trapezoidal rule).
    #[serde(default)]
    pub itae: f64,
}

impl Metrics {
    /// `(∫|e| dt, ∫e² dt, ∫(t − t₀)|e| dt)` divided by `|e(0)|`, `e(0)²` and `|e(0)|`
    /// (`e = s − target`): the error integrals of a step response in seconds (and s²), independent
    /// of the signal's unit and size; `None` when `s(t₀) = target`.
    pub fn relative_integrals(&self) -> Option<(f64, f64, f64)> {
        let e0 = (self.initial - self.spec.target).abs();
        (e0 > 0.0).then(|| (self.iae / e0, self.ise / (e0 * e0), self.itae / e0))
    }
}

impl Metrics {
    /// Computes the metrics of samples `s` at times `t` (a [`MetricsTracker`] fed with every
    /// sample: one definition of every metric).
    pub fn compute(name: &str, t: &[f64], s: &[f64], spec: SettlingSpec) -> Result<Self> {
        if t.is_empty() || t.len() != s.len() {
            return Err(invalid(
                format!("metrics({name})"),
                format!(
                    "needs equal non-zero lengths, got t: {}, s: {}",
                    t.len(),
                    s.len()
                ),
            ));
        }
        let mut tr = MetricsTracker::new(name, spec);
        for (&ti, &si) in t.iter().zip(s) {
            tr.push(ti, si);
        }
        tr.finish()
    }

    /// Settling time: the last exit from `[target − band, target + band]`.
    pub fn settling_time(t: &[f64], s: &[f64], spec: SettlingSpec) -> Result<Settling> {
        if t.is_empty() || t.len() != s.len() {
            return Err(invalid("settling_time", "needs equal non-zero lengths"));
        }
        Ok(Self::compute("settling_time", t, s, spec)?.settling)
    }
}

/// The metrics of one signal computed online, one sample at a time, in `O(1)` memory: the
/// simulators feed it on every integration step, so settling time, overshoot, peak and final
/// deviation do not depend on how the recording is decimated.
///
/// Settling time is the last exit from the band `|s − target| ≤ band`, interpolated linearly
/// between the last sample outside the band and the sample after it (kept as the stream
/// goes); the band is fixed by the first sample (`Band::RelativeToInitial`). The error integrals
/// `∫|e|`, `∫e²`, `∫t|e|` (`e = s − target`) accumulate by the trapezoidal rule between
/// consecutive samples.
#[derive(Debug)]
pub struct MetricsTracker {
    name: String,
    spec: SettlingSpec,
    /// `(t₀, s₀, band)` once the first sample has arrived.
    first: Option<(f64, f64, f64)>,
    /// The band could not be formed from the first sample.
    band_error: Option<crate::error::SimError>,
    /// A non-finite `(t, s)` was pushed.
    non_finite: bool,
    last: (f64, f64),
    /// The last sample outside the band `(t, e)`, and the one after it.
    last_out: Option<(f64, f64)>,
    after_out: Option<(f64, f64)>,
    peak: (f64, f64, f64),
    overshoot: f64,
    /// `(∫|e|, ∫e², ∫(t − t₀)|e|)` so far.
    integrals: (f64, f64, f64),
}

impl MetricsTracker {
    /// A tracker of signal `name` towards `spec`.
    pub fn new(name: &str, spec: SettlingSpec) -> Self {
        Self {
            name: name.to_string(),
            spec,
            first: None,
            band_error: None,
            non_finite: false,
            last: (f64::NAN, f64::NAN),
            last_out: None,
            after_out: None,
            peak: (f64::NAN, f64::NAN, 0.0),
            overshoot: 0.0,
            integrals: (0.0, 0.0, 0.0),
        }
    }

    /// Feeds the sample `s` at time `t` (times increasing).
    pub fn push(&mut self, t: f64, s: f64) {
        if !(t.is_finite() && s.is_finite()) {
            self.non_finite = true;
            return;
        }
        let target = self.spec.target;
        let (_, s0, band) = match self.first {
            Some(f) => {
                self.accumulate(f.0, t, s);
                f
            }
            None => {
                let band = match band_width(s, self.spec) {
                    Ok(b) => b,
                    Err(e) => {
                        self.band_error = Some(e);
                        f64::NAN
                    }
                };
                self.first = Some((t, s, band));
                self.peak = (s, t, (s - target).abs());
                (t, s, band)
            }
        };
        let e = (s - target).abs();
        if e > self.peak.2 {
            self.peak = (s, t, e);
        }
        let dev0 = s0 - target;
        if dev0 != 0.0 {
            self.overshoot = self.overshoot.max((s - target) * -dev0.signum());
        }
        if self.last_out.is_some() && self.after_out.is_none() {
            self.after_out = Some((t, e));
        }
        if e > band {
            self.last_out = Some((t, e));
            self.after_out = None;
        }
        self.last = (t, s);
    }

    /// Adds the trapezoid from the previous sample to `(t, s)` to the error integrals.
    fn accumulate(&mut self, t0: f64, t: f64, s: f64) {
        let target = self.spec.target;
        let (tp, sp) = self.last;
        let dt = t - tp;
        let (a, b) = ((sp - target).abs(), (s - target).abs());
        let (i, q, w) = &mut self.integrals;
        *i += 0.5 * dt * (a + b);
        *q += 0.5 * dt * (a * a + b * b);
        *w += 0.5 * dt * ((tp - t0) * a + (t - t0) * b);
    }

    /// The metrics of the samples pushed so far.
    pub fn finish(self) -> Result<Metrics> {
        let what = || format!("metrics({})", self.name);
        if self.non_finite || !self.spec.target.is_finite() {
            return Err(invalid(what(), "non-finite sample or target"));
        }
        let Some((t0, s0, band)) = self.first else {
            return Err(invalid(what(), "no samples"));
        };
        if let Some(e) = self.band_error {
            return Err(e);
        }
        let target = self.spec.target;
        let (t_end, s_end) = self.last;
        let e_end = (s_end - target).abs();
        let settling = if e_end > band {
            Settling::NotSettled {
                reason: format!(
                    "outside the band at the horizon: |s(T) − target| = {e_end:.4e} > {band:.4e}"
                ),
                final_deviation: e_end,
                band,
                horizon: t_end,
            }
        } else {
            match (self.last_out, self.after_out) {
                (Some((ti, e0)), Some((tn, e1))) => {
                    // Linear interpolation of the band crossing between the two samples.
                    let th = if e0 > e1 {
                        (e0 - band) / (e0 - e1)
                    } else {
                        1.0
                    };
                    Settling::Settled {
                        time: ti + th.clamp(0.0, 1.0) * (tn - ti),
                    }
                }
                _ => Settling::Settled { time: t0 },
            }
        };
        let dev0 = s0 - target;
        let (overshoot, overshoot_fraction) = if dev0 == 0.0 {
            (None, None)
        } else {
            (Some(self.overshoot), Some(self.overshoot / dev0.abs()))
        };
        Ok(Metrics {
            signal: self.name,
            spec: self.spec,
            initial: s0,
            final_value: s_end,
            band,
            settling,
            peak_value: self.peak.0,
            peak_time: self.peak.1,
            max_abs_deviation: self.peak.2,
            overshoot,
            overshoot_fraction,
            iae: self.integrals.0,
            ise: self.integrals.1,
            itae: self.integrals.2,
        })
    }
}

fn band_width(s0: f64, spec: SettlingSpec) -> Result<f64> {
    let b = match spec.band {
        Band::RelativeToInitial(f) => {
            if !(f > 0.0 && f.is_finite()) {
                return Err(invalid("band", format!("relative band {f} must be > 0")));
            }
            f * (s0 - spec.target).abs()
        }
        Band::Absolute(b) => {
            if !(b > 0.0 && b.is_finite()) {
                return Err(invalid("band", format!("absolute band {b} must be > 0")));
            }
            b
        }
    };
    if b == 0.0 {
        return Err(invalid(
            "band",
            "relative band is zero because the initial deviation s(t_0) − target is zero; \
             use Band::Absolute",
        ));
    }
    Ok(b)
}
