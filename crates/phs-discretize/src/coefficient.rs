//! Coefficients and profiles on `[a, b]`: a constant or a piecewise-linear table of `(ζ, value)`
//! points.

use serde::{Deserialize, Serialize};

use crate::error::{DiscretizeError, Result};

/// A scalar function of the position ζ: a constant or a piecewise-linear interpolation table.
///
/// In TOML/JSON it is either a number (`t = 1.0`) or an array of `[ζ, value]` pairs with strictly
/// increasing ζ (`t = [[0.0, 1.0], [0.5, 2.0], [1.0, 1.5]]`). A table used as a model coefficient
/// must cover the domain `[a, b]`; it is never extrapolated.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Coefficient {
    /// The same value everywhere.
    Constant(f64),
    /// Piecewise-linear interpolation of `(ζ, value)` points.
    Table(Vec<[f64; 2]>),
}

/// Hand-written so that a wrong value says what is accepted (serde's untagged enums only say
/// "did not match any variant").
impl<'de> Deserialize<'de> for Coefficient {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::{self, SeqAccess, Visitor};
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Coefficient;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(
                    "a coefficient: a number (`1.5`) or an array of [ζ, value] pairs \
                     (`[[0.0, 1.0], [1.0, 2.0]]`)",
                )
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> std::result::Result<Coefficient, E> {
                Ok(Coefficient::Constant(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> std::result::Result<Coefficient, E> {
                Ok(Coefficient::Constant(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> std::result::Result<Coefficient, E> {
                Ok(Coefficient::Constant(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(
                self,
                seq: A,
            ) -> std::result::Result<Coefficient, A::Error> {
                let rows =
                    Vec::<Vec<f64>>::deserialize(de::value::SeqAccessDeserializer::new(seq))?;
                let mut table = Vec::with_capacity(rows.len());
                for (i, r) in rows.iter().enumerate() {
                    match r.as_slice() {
                        [z, v] => table.push([*z, *v]),
                        _ => {
                            return Err(de::Error::custom(format!(
                                "row {} of the table has {} number(s), a [ζ, value] pair has 2",
                                i + 1,
                                r.len()
                            )))
                        }
                    }
                }
                Ok(Coefficient::Table(table))
            }
        }
        d.deserialize_any(V)
    }
}

/// An initial profile `z_k(ζ, 0)`: same representation as a [`Coefficient`], any sign allowed.
pub type Profile = Coefficient;

/// What a coefficient must satisfy besides being finite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sign {
    /// `> 0` everywhere (energy coefficients 𝓗_kk).
    Positive,
    /// `≥ 0` everywhere (damping coefficients).
    NonNegative,
    /// Any finite value (initial profiles).
    Any,
}

impl From<f64> for Coefficient {
    fn from(v: f64) -> Self {
        Coefficient::Constant(v)
    }
}

impl Coefficient {
    /// Value at ζ (tables are clamped to their end values outside their range).
    pub fn eval(&self, zeta: f64) -> f64 {
        match self {
            Coefficient::Constant(v) => *v,
            Coefficient::Table(t) => {
                let n = t.len();
                if n == 0 {
                    return f64::NAN;
                }
                if zeta <= t[0][0] {
                    return t[0][1];
                }
                if zeta >= t[n - 1][0] {
                    return t[n - 1][1];
                }
                // first index with ζ_k > zeta (k ≥ 1 here)
                let k = t.partition_point(|p| p[0] <= zeta);
                let [z0, v0] = t[k - 1];
                let [z1, v1] = t[k];
                let s = (zeta - z0) / (z1 - z0);
                v0 + s * (v1 - v0)
            }
        }
    }

    /// Checks finiteness, ordering, coverage of `[a, b]` and the sign requirement. `field` names
    /// the coefficient in error messages.
    pub fn validate(&self, field: &str, a: f64, b: f64, sign: Sign) -> Result<()> {
        let check_sign = |value: f64, zeta: f64, f: String| -> Result<()> {
            if !value.is_finite() {
                return Err(DiscretizeError::NonFinite { field: f, value });
            }
            match sign {
                Sign::Positive if value <= 0.0 => Err(DiscretizeError::OutOfRange {
                    field: f,
                    value,
                    zeta,
                    requirement: "positive",
                }),
                Sign::NonNegative if value < 0.0 => Err(DiscretizeError::OutOfRange {
                    field: f,
                    value,
                    zeta,
                    requirement: "non-negative",
                }),
                _ => Ok(()),
            }
        };
        match self {
            Coefficient::Constant(v) => check_sign(*v, a, field.to_string()),
            Coefficient::Table(t) => {
                if t.len() < 2 {
                    return Err(DiscretizeError::TableTooShort {
                        field: field.to_string(),
                        len: t.len(),
                    });
                }
                for (i, p) in t.iter().enumerate() {
                    if !p[0].is_finite() {
                        return Err(DiscretizeError::NonFinite {
                            field: format!("{field}[{i}][0]"),
                            value: p[0],
                        });
                    }
                    check_sign(p[1], p[0], format!("{field}[{i}][1]"))?;
                    if i > 0 && p[0] <= t[i - 1][0] {
                        return Err(DiscretizeError::TableNotSorted {
                            field: field.to_string(),
                            index: i,
                            prev: t[i - 1][0],
                            zeta: p[0],
                        });
                    }
                }
                let (first, last) = (t[0][0], t[t.len() - 1][0]);
                if first > a || last < b {
                    return Err(DiscretizeError::TableDoesNotCover {
                        field: field.to_string(),
                        first,
                        last,
                        a,
                        b,
                    });
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_and_validation() {
        let c = Coefficient::Table(vec![[0.0, 1.0], [0.5, 2.0], [1.0, 0.0]]);
        assert_eq!(c.eval(0.25), 1.5);
        assert_eq!(c.eval(0.75), 1.0);
        assert_eq!(c.eval(0.5), 2.0);
        assert_eq!(c.eval(-1.0), 1.0);
        assert!(c.validate("c", 0.0, 1.0, Sign::NonNegative).is_ok());
        assert!(matches!(
            c.validate("c", 0.0, 1.0, Sign::Positive),
            Err(DiscretizeError::OutOfRange { .. })
        ));
        assert!(matches!(
            c.validate("c", 0.0, 1.5, Sign::Any),
            Err(DiscretizeError::TableDoesNotCover { .. })
        ));
        let bad = Coefficient::Table(vec![[0.0, 1.0], [0.0, 2.0]]);
        let e = bad.validate("rho", 0.0, 0.0, Sign::Any).unwrap_err();
        assert!(e.to_string().contains("rho"), "{e}");
        assert!(matches!(
            Coefficient::Constant(f64::NAN).validate("t", 0.0, 1.0, Sign::Any),
            Err(DiscretizeError::NonFinite { .. })
        ));
    }
}
