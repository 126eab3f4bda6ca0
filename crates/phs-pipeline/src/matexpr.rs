//! Parameter matrices written the way the paper's tables write them: combinations of the
//! identity, a diagonal, the output Gram matrix `CᵀC` and named-output terms `CᵢᵀCᵢ`.
//!
//! ```toml
//! Gamma1 = 0.001                                   # 0.001·I
//! Gamma1 = { identity = 0.001, CtC = 320 }         # 0.001·I + 320·CᵀC   (Table II, LQE column)
//! Qbar   = { outputs = { C_w = 1000, C_phi = 1000, C_1 = 100, C_2 = 100 } }
//! Lambda1 = { scale = 1e-2, diag = [1, 200, 1] }   # 1e−2·diag(1, 200, 1)  (Table IV)
//! Xi1    = { matrix = [[1, 0], [0, 2]] }           # explicit (or { matrix = { file = "X.npy" } })
//! Delta1 = "1/0.6"                                 # an arithmetic string: (1/0.6)·I
//! ```
//!
//! A number — the scalar form and `scale`, `identity`, `CtC` — may be written as an arithmetic
//! string with the operators and functions of model parameters (no names).
//!
//! The value is `scale · (identity·I + diag(d) + CtC·CᵀC + Σᵢ wᵢ·CᵢᵀCᵢ + M)`; `scale` defaults
//! to 1 and every term is optional (an empty table is the zero matrix).

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use faer::Mat;
use phs_core::dense::matmul;
use serde::de::{self, MapAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};

use crate::error::{invalid, PipelineError};
use crate::sources::MatrixSource;

/// A parameter matrix expression (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum MatExpr {
    /// `c · I`.
    Scalar(f64),
    /// A combination of terms.
    Terms(MatTerms),
}

/// The terms of a [`MatExpr`].
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MatTerms {
    /// Overall factor (default 1).
    #[serde(
        default,
        deserialize_with = "number_or_arithmetic",
        skip_serializing_if = "Option::is_none"
    )]
    pub scale: Option<f64>,
    /// Coefficient of the identity.
    #[serde(
        default,
        deserialize_with = "number_or_arithmetic",
        skip_serializing_if = "Option::is_none"
    )]
    pub identity: Option<f64>,
    /// Diagonal entries.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diag: Option<Vec<f64>>,
    /// Coefficient of `CᵀC` with `C = BᵀQ` the design model's collocated output.
    #[serde(
        default,
        rename = "CtC",
        deserialize_with = "number_or_arithmetic",
        skip_serializing_if = "Option::is_none"
    )]
    pub ctc: Option<f64>,
    /// Coefficients of `CᵢᵀCᵢ` for named output rows `Cᵢ` of the model.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub outputs: BTreeMap<String, f64>,
    /// An explicit matrix.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub matrix: Option<MatrixSource>,
}

impl<'de> Deserialize<'de> for MatExpr {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = MatExpr;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "a number c (meaning c·I; also an arithmetic string such as \"1/0.6\") or a \
                     table with keys among `scale`, `identity`, `diag`, `CtC`, `outputs`, \
                     `matrix`",
                )
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<MatExpr, E> {
                Ok(MatExpr::Scalar(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<MatExpr, E> {
                Ok(MatExpr::Scalar(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<MatExpr, E> {
                Ok(MatExpr::Scalar(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<MatExpr, E> {
                arithmetic(v).map(MatExpr::Scalar)
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<MatExpr, A::Error> {
                MatTerms::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(MatExpr::Terms)
            }
        }
        d.deserialize_any(V)
    }
}

/// The value of an arithmetic string (`"1/0.6"`, `"2*pi"`, `"1e-3^2"`; the operators and
/// functions of model parameters, no names) as a deserialization error on failure.
fn arithmetic<E: de::Error>(text: &str) -> Result<f64, E> {
    phs_expr::constant_value("value", "value", text).map_err(|e| E::custom(e.to_string()))
}

/// A number or an arithmetic string (see [`arithmetic`]), for the coefficients of [`MatTerms`].
fn number_or_arithmetic<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    struct N;
    impl<'de> Visitor<'de> for N {
        type Value = f64;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a number or an arithmetic string such as \"1/0.6\"")
        }
        fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
            Ok(v)
        }
        fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
            Ok(v as f64)
        }
        fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
            Ok(v as f64)
        }
        fn visit_str<E: de::Error>(self, v: &str) -> Result<f64, E> {
            arithmetic(v)
        }
    }
    d.deserialize_any(N).map(Some)
}

/// What a [`MatExpr`] may refer to when it is evaluated.
pub struct MatContext<'a> {
    /// The dimension of the result.
    pub dim: usize,
    /// The collocated output matrix `C` (m×dim), if `CtC` terms are allowed here.
    pub c: Option<&'a Mat<f64>>,
    /// Named output rows (each k×dim), if `outputs` terms are allowed here.
    pub outputs: Option<&'a BTreeMap<String, Mat<f64>>>,
    /// Directory against which `matrix = { file = … }` paths are resolved.
    pub base_dir: &'a Path,
}

impl MatExpr {
    /// `c · I`.
    pub fn identity(c: f64) -> Self {
        MatExpr::Scalar(c)
    }

    /// Evaluates the expression; the error is a reason (the caller adds the field path).
    pub fn eval(&self, ctx: &MatContext<'_>) -> Result<Mat<f64>, PipelineError> {
        let n = ctx.dim;
        let t = match self {
            MatExpr::Scalar(c) => {
                check_finite_scalar("value", *c)?;
                return Ok(Mat::from_fn(n, n, |i, j| if i == j { *c } else { 0.0 }));
            }
            MatExpr::Terms(t) => t,
        };
        let mut m = Mat::<f64>::zeros(n, n);
        if let Some(c) = t.identity {
            check_finite_scalar("identity", c)?;
            for i in 0..n {
                m[(i, i)] += c;
            }
        }
        if let Some(d) = &t.diag {
            if d.len() != n {
                return Err(invalid(format!(
                    "diag has {} entries, expected {n}",
                    d.len()
                )));
            }
            for (i, v) in d.iter().enumerate() {
                check_finite_scalar("diag", *v)?;
                m[(i, i)] += v;
            }
        }
        if let Some(w) = t.ctc {
            check_finite_scalar("CtC", w)?;
            let c = ctx.c.ok_or_else(|| {
                invalid(
                    "`CtC` is not allowed here (this matrix is not of the state dimension); \
                     allowed keys: `scale`, `identity`, `diag`, `matrix`",
                )
            })?;
            add_gram(&mut m, c, w);
        }
        if !t.outputs.is_empty() {
            let outs = ctx.outputs.ok_or_else(|| {
                invalid("`outputs` is not allowed here (this matrix is not of the state dimension)")
            })?;
            for (name, w) in &t.outputs {
                check_finite_scalar(&format!("outputs.{name}"), *w)?;
                let ci = outs.get(name).ok_or_else(|| {
                    let known: Vec<_> = outs.keys().map(|k| format!("`{k}`")).collect();
                    invalid(format!(
                        "unknown output `{name}`; the model's named outputs are: {}",
                        if known.is_empty() {
                            "(none)".into()
                        } else {
                            known.join(", ")
                        }
                    ))
                })?;
                add_gram(&mut m, ci, *w);
            }
        }
        if let Some(src) = &t.matrix {
            let x = src.load(ctx.base_dir)?;
            if x.nrows() != n || x.ncols() != n {
                return Err(invalid(format!(
                    "matrix is {}×{}, expected {n}×{n}",
                    x.nrows(),
                    x.ncols()
                )));
            }
            m = &m + &x;
        }
        if let Some(s) = t.scale {
            check_finite_scalar("scale", s)?;
            m = Mat::from_fn(n, n, |i, j| s * m[(i, j)]);
        }
        Ok(m)
    }

    /// A short human-readable form (for tables and plot legends), e.g. `0.001 I + 320 CᵀC`.
    pub fn describe(&self) -> String {
        match self {
            MatExpr::Scalar(c) => format!("{} I", fmt_num(*c)),
            MatExpr::Terms(t) => {
                let mut parts = Vec::new();
                if let Some(c) = t.identity {
                    parts.push(format!("{} I", fmt_num(c)));
                }
                if let Some(d) = &t.diag {
                    let ds: Vec<_> = d.iter().map(|v| fmt_num(*v)).collect();
                    parts.push(format!("diag({})", ds.join(", ")));
                }
                if let Some(w) = t.ctc {
                    parts.push(format!("{} CᵀC", fmt_num(w)));
                }
                for (k, w) in &t.outputs {
                    parts.push(format!("{} {k}ᵀ{k}", fmt_num(*w)));
                }
                if t.matrix.is_some() {
                    parts.push("M".into());
                }
                let body = if parts.is_empty() {
                    "0".into()
                } else {
                    parts.join(" + ")
                };
                match t.scale {
                    Some(s) if parts.len() > 1 => format!("{}·({body})", fmt_num(s)),
                    Some(s) => format!("{}·{body}", fmt_num(s)),
                    None => body,
                }
            }
        }
    }
}

/// Formats a number compactly (`0.001`, `1e-6`, `320`).
pub fn fmt_num(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let s = format!("{v:.6}");
        let s = s.trim_end_matches('0').trim_end_matches('.').to_string();
        s
    } else {
        format!("{v:e}")
    }
}

fn check_finite_scalar(name: &str, v: f64) -> Result<(), PipelineError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(format!("{name} must be finite, got {v}")))
    }
}

fn add_gram(m: &mut Mat<f64>, c: &Mat<f64>, w: f64) {
    let g = matmul(c.transpose(), c.as_ref());
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            m[(i, j)] += w * g[(i, j)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct T {
        x: MatExpr,
    }

    fn parse(s: &str) -> Result<MatExpr, PipelineError> {
        toml::from_str::<T>(s)
            .map(|t| t.x)
            .map_err(|e| invalid(e.to_string()))
    }

    #[test]
    fn evaluates_identity_ctc_and_outputs() {
        let c = Mat::from_fn(1, 3, |_, j| (j + 1) as f64);
        let mut outs = BTreeMap::new();
        outs.insert(
            "C_a".to_string(),
            Mat::from_fn(1, 3, |_, j| if j == 0 { 2.0 } else { 0.0 }),
        );
        let ctx = MatContext {
            dim: 3,
            c: Some(&c),
            outputs: Some(&outs),
            base_dir: Path::new("."),
        };
        let e = parse("x = { identity = 0.5, CtC = 2, outputs = { C_a = 3 } }").unwrap();
        let m = e.eval(&ctx).unwrap();
        // 0.5 I + 2 [1 2 3]ᵀ[1 2 3] + 3·4 e₁e₁ᵀ
        assert_eq!(m[(0, 0)], 0.5 + 2.0 + 12.0);
        assert_eq!(m[(1, 2)], 12.0);
        assert_eq!(m[(2, 2)], 0.5 + 18.0);
        let s = parse("x = 7").unwrap().eval(&ctx).unwrap();
        assert_eq!(s[(1, 1)], 7.0);
        assert_eq!(s[(0, 1)], 0.0);
        let d = parse("x = { scale = 1e-2, diag = [1, 200, 1] }")
            .unwrap()
            .eval(&ctx)
            .unwrap();
        assert_eq!(d[(1, 1)], 2.0);
    }

    #[test]
    fn errors_name_what_is_allowed() {
        let err = parse("x = { identity = 1, ctc = 2 }")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("unknown field `ctc`") && err.contains("`CtC`"),
            "{err}"
        );
        let ctx = MatContext {
            dim: 2,
            c: None,
            outputs: None,
            base_dir: Path::new("."),
        };
        let err = parse("x = { CtC = 2 }")
            .unwrap()
            .eval(&ctx)
            .unwrap_err()
            .to_string();
        assert!(err.contains("not allowed here"), "{err}");
        let err = parse("x = { diag = [1, 2, 3] }")
            .unwrap()
            .eval(&ctx)
            .unwrap_err()
            .to_string();
        assert!(err.contains("expected 2"), "{err}");
        let outs = BTreeMap::new();
        let ctx = MatContext {
            dim: 2,
            c: None,
            outputs: Some(&outs),
            base_dir: Path::new("."),
        };
        let err = parse("x = { outputs = { C_z = 1 } }")
            .unwrap()
            .eval(&ctx)
            .unwrap_err()
            .to_string();
        assert!(err.contains("unknown output `C_z`"), "{err}");
    }

    #[test]
    fn describes_like_the_tables() {
        let e = parse("x = { identity = 0.001, CtC = 320 }").unwrap();
        assert_eq!(e.describe(), "0.001 I + 320 CᵀC");
        assert_eq!(parse("x = 1e-6").unwrap().describe(), "1e-6 I");
    }
}
