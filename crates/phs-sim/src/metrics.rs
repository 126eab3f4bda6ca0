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
}

impl Metrics {
    /// Computes the metrics of samples `s` at times `t`.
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
        if s.iter().chain(t).any(|v| !v.is_finite()) || !spec.target.is_finite() {
            return Err(invalid(
                format!("metrics({name})"),
                "non-finite sample or target",
            ));
        }
        let settling = Self::settling_time(t, s, spec)?;
        let target = spec.target;
        let dev0 = s[0] - target;
        let band = band_width(s[0], spec)?;
        let (mut ip, mut maxdev) = (0, 0.0f64);
        for (i, &v) in s.iter().enumerate() {
            if (v - target).abs() > maxdev {
                maxdev = (v - target).abs();
                ip = i;
            }
        }
        let (overshoot, overshoot_fraction) = if dev0 == 0.0 {
            (None, None)
        } else {
            let dir = -dev0.signum();
            let os = s.iter().map(|&v| (v - target) * dir).fold(0.0f64, f64::max);
            (Some(os), Some(os / dev0.abs()))
        };
        Ok(Self {
            signal: name.to_string(),
            spec,
            initial: s[0],
            final_value: *s.last().expect("non-empty"),
            band,
            settling,
            peak_value: s[ip],
            peak_time: t[ip],
            max_abs_deviation: maxdev,
            overshoot,
            overshoot_fraction,
        })
    }

    /// Settling time: the last exit from `[target − band, target + band]`.
    pub fn settling_time(t: &[f64], s: &[f64], spec: SettlingSpec) -> Result<Settling> {
        if t.is_empty() || t.len() != s.len() {
            return Err(invalid("settling_time", "needs equal non-zero lengths"));
        }
        let band = band_width(s[0], spec)?;
        let e = |i: usize| (s[i] - spec.target).abs();
        let last = t.len() - 1;
        if e(last) > band {
            return Ok(Settling::NotSettled {
                reason: format!(
                    "outside the band at the horizon: |s(T) − target| = {:.4e} > {band:.4e}",
                    e(last)
                ),
                final_deviation: e(last),
                band,
                horizon: t[last],
            });
        }
        match (0..last).rev().find(|&i| e(i) > band) {
            None => Ok(Settling::Settled { time: t[0] }),
            Some(i) => {
                // Linear interpolation of the band crossing between samples i and i+1.
                let (e0, e1) = (e(i), e(i + 1));
                let th = if e0 > e1 {
                    (e0 - band) / (e0 - e1)
                } else {
                    1.0
                };
                Ok(Settling::Settled {
                    time: t[i] + th.clamp(0.0, 1.0) * (t[i + 1] - t[i]),
                })
            }
        }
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
