//! The settings of the structured solver and their checks.

use crate::problem::BackendError;

/// Backend name reported in [`LmiSolution::backend`](crate::problem::LmiSolution::backend)
/// and in the errors of the settings.
pub const BACKEND: &str = "structured";

/// Settings of the structured solver (build with [`StructuredSettings::builder`], or start
/// from [`Default`]; [`solve`](crate::structured::solve) checks them). The iteration trace goes
/// to the [`log`] facade: one line per iteration and the kernels' timings at `debug`, the CG
/// steps at `trace`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct StructuredSettings {
    /// Iteration limit.
    pub max_iter: u32,
    /// Relative duality gap `g / max(1, min(|bᵀy|, |⟨C,Z⟩|))` to stop at, with
    /// `g = max(|⟨C,Z⟩ − bᵀy|, ⟨S,Z⟩)` (Clarabel's `tol_gap_rel`); stopping also needs the
    /// residuals below `tol_feas`.
    pub tol_gap_rel: f64,
    /// Absolute duality gap `g` that also stops the iteration (Clarabel's `tol_gap_abs`).
    pub tol_gap_abs: f64,
    /// Relative primal `‖C + 𝒜ᵀy − S‖ / max(1, ‖C‖_∞ + ‖y‖ + ‖S‖)` and dual
    /// `‖𝒜Z + b‖ / max(1, ‖b‖_∞ + ‖y‖ + ‖Z‖)` residuals to stop at — Clarabel's normalisation,
    /// evaluated in the solver's block-normalised data.
    pub tol_feas: f64,
    /// Threshold for the infeasibility / unboundedness detection.
    pub tol_infeas: f64,
    /// Reduced gap tolerance: a stopped iteration meeting it reports `AlmostSolved`.
    pub reduced_tol_gap_rel: f64,
    /// Reduced feasibility tolerance.
    pub reduced_tol_feas: f64,
}

impl Default for StructuredSettings {
    fn default() -> Self {
        Self {
            max_iter: 100,
            tol_gap_rel: 1e-8,
            tol_gap_abs: 1e-8,
            tol_feas: 1e-8,
            tol_infeas: 1e-8,
            reduced_tol_gap_rel: 5e-5,
            reduced_tol_feas: 1e-4,
        }
    }
}

impl StructuredSettings {
    /// A builder starting from the defaults, in the style of Clarabel's
    /// `DefaultSettingsBuilder`:
    ///
    /// ```
    /// use phs_lmi::structured::StructuredSettings;
    /// let st = StructuredSettings::builder().max_iter(50).tol_feas(1e-9).build()?;
    /// assert_eq!(st.max_iter, 50);
    /// assert!(StructuredSettings::builder().tol_gap_rel(-1.0).build().is_err());
    /// # Ok::<(), phs_lmi::problem::BackendError>(())
    /// ```
    pub fn builder() -> StructuredSettingsBuilder {
        StructuredSettingsBuilder(Self::default())
    }
}

/// Builder of [`StructuredSettings`]; [`build`](StructuredSettingsBuilder::build) checks the
/// tolerances.
#[derive(Debug, Clone)]
pub struct StructuredSettingsBuilder(StructuredSettings);

macro_rules! setters {
    ($($(#[$doc:meta])* $field:ident: $ty:ty),* $(,)?) => {
        impl StructuredSettingsBuilder {
            $(
                $(#[$doc])*
                pub fn $field(mut self, v: $ty) -> Self {
                    self.0.$field = v;
                    self
                }
            )*
        }
    };
}

setters! {
    /// [`StructuredSettings::max_iter`].
    max_iter: u32,
    /// [`StructuredSettings::tol_gap_rel`].
    tol_gap_rel: f64,
    /// [`StructuredSettings::tol_gap_abs`].
    tol_gap_abs: f64,
    /// [`StructuredSettings::tol_feas`].
    tol_feas: f64,
    /// [`StructuredSettings::tol_infeas`].
    tol_infeas: f64,
    /// [`StructuredSettings::reduced_tol_gap_rel`].
    reduced_tol_gap_rel: f64,
    /// [`StructuredSettings::reduced_tol_feas`].
    reduced_tol_feas: f64,
}

impl StructuredSettingsBuilder {
    /// The settings, or the first tolerance that is not finite and positive.
    pub fn build(self) -> Result<StructuredSettings, BackendError> {
        check_settings(&self.0)?;
        Ok(self.0)
    }
}

pub(super) fn check_settings(st: &StructuredSettings) -> Result<(), BackendError> {
    let bad = |field: &str, v: f64| BackendError {
        backend: BACKEND,
        message: format!("settings.{field} = {v}: must be finite and positive"),
    };
    for (f, v) in [
        ("tol_gap_rel", st.tol_gap_rel),
        ("tol_gap_abs", st.tol_gap_abs),
        ("tol_feas", st.tol_feas),
        ("tol_infeas", st.tol_infeas),
        ("reduced_tol_gap_rel", st.reduced_tol_gap_rel),
        ("reduced_tol_feas", st.reduced_tol_feas),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(f, v));
        }
    }
    Ok(())
}
