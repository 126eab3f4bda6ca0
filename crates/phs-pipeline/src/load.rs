//! Reading a config: TOML parsed into the schema with file, line and column on errors, then the
//! checks of [`crate::validate`]; and a config with one number changed ([`with_param`], a sweep
//! point or a tune evaluation), checked again.

use std::path::Path;

use crate::config::Config;
use crate::error::ConfigError;
use crate::loaded::{line_col, locate, LoadedConfig};

/// Parses TOML text into a [`Config`], with file/line/column on errors.
pub fn parse_config(text: &str, file: &Path) -> Result<LoadedConfig, ConfigError> {
    let config: Config = toml::from_str(text).map_err(|e| parse_error(text, file, &e))?;
    let base_dir = file.parent().map(Path::to_path_buf).unwrap_or_default();
    let loaded = LoadedConfig {
        config,
        file: file.to_path_buf(),
        source: text.to_string(),
        base_dir,
    };
    crate::validate::check(&loaded)?;
    Ok(loaded)
}

/// A TOML/serde error located in `text`, with a clearer message where serde's is cryptic.
fn parse_error(text: &str, file: &Path, e: &toml::de::Error) -> ConfigError {
    let message = e.message().trim();
    if message.contains("wanted exactly 1 element") {
        if let Some((path, offset, msg)) = crate::validate::explain_enum_count(text) {
            return ConfigError {
                file: file.to_path_buf(),
                location: Some(line_col(text, offset)),
                path: Some(path),
                message: msg,
            };
        }
    }
    ConfigError {
        file: file.to_path_buf(),
        location: e.span().map(|s| line_col(text, s.start)),
        path: e
            .span()
            .and_then(|s| crate::validate::key_at(text, s.start)),
        message: message.to_string(),
    }
}

/// Reads and parses a config file.
pub fn load_config(file: &Path) -> Result<LoadedConfig, ConfigError> {
    let text = std::fs::read_to_string(file).map_err(|e| ConfigError {
        file: file.to_path_buf(),
        location: None,
        path: None,
        message: format!("cannot read: {e}"),
    })?;
    parse_config(&text, file)
}

/// The config with the number at the dotted `path` set to `value` (a sweep point or a tune
/// evaluation; paths as in [`crate::params`]), checked again.
///
/// The value is set on the parsed config and the source text is kept, so every error — a path
/// that names no number, a value out of range, a check the new value fails — cites the user's
/// file and the line of the key (or of the nearest enclosing key that is written).
pub fn with_param(
    loaded: &LoadedConfig,
    path: &str,
    value: f64,
) -> Result<LoadedConfig, ConfigError> {
    let mut out = loaded.clone();
    crate::params::set_number(&mut out.config, path, value).map_err(|e| ConfigError {
        location: locate(&loaded.source, path).or_else(|| locate(&loaded.source, &e.found)),
        ..loaded.error(path, e.reason)
    })?;
    crate::validate::check_value(&out, path, value)?;
    crate::validate::check_parsed(&out)?;
    Ok(out)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::config::{Coefficient, ModelConfig, ObserverMethod};
    use crate::matexpr::MatExpr;

    /// A minimal linear config (no simulation), shared by the crate's unit tests.
    pub(crate) const MINI: &str = r#"
name = "mini"
Dc = 1.0

[model.linear]
J = [[0, 1], [-1, 0]]
R = [[0, 0], [0, 1]]
Q = [[1, 0], [0, 1]]
B = [[0], [1]]

[observer.lqe]
method = "lqe"
Qbar = { identity = 1 }
Rbar = 1

[feedback.lmi]
Gamma1 = 0.001
Gamma2 = { identity = 1000 }
Delta1 = 0.002
Delta2 = 1
"#;

    #[test]
    fn parses_a_minimal_linear_config() {
        let c = parse_config(MINI, Path::new("mini.toml")).unwrap();
        assert!(matches!(c.config.model, ModelConfig::Linear(_)));
        assert_eq!(c.config.observer["lqe"].method, ObserverMethod::Lqe);
    }

    #[test]
    fn unknown_key_reports_line_column_and_allowed_keys() {
        let bad = MINI.replace("Delta2 = 1", "Delta3 = 1");
        let e = parse_config(&bad, Path::new("configs/x.toml")).unwrap_err();
        let s = e.to_string();
        let line = bad.lines().position(|l| l.starts_with("Delta3")).unwrap() + 1;
        assert!(s.starts_with(&format!("configs/x.toml:{line}:1")), "{s}");
        assert!(
            s.contains("unknown field `Delta3`") && s.contains("`Delta2`"),
            "{s}"
        );
        let bad = MINI.replace("[model.linear]", "[model.linaer]");
        let s = parse_config(&bad, Path::new("x.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            s.contains("unknown variant `linaer`") && s.contains("`timoshenko`"),
            "{s}"
        );
    }

    #[test]
    fn locates_fields_for_semantic_errors() {
        let c = parse_config(MINI, Path::new("m.toml")).unwrap();
        let e = c.error("feedback.lmi.Gamma2", "not positive definite");
        let line = MINI.lines().position(|l| l.starts_with("Gamma2")).unwrap() + 1;
        assert_eq!(e.location.map(|l| l.0), Some(line));
        assert_eq!(
            e.to_string(),
            format!("m.toml:{line}:10: feedback.lmi.Gamma2: not positive definite")
        );
        assert!(locate(MINI, "feedback.lmi.Gamma2.identity").is_some());
        assert!(locate(MINI, "feedback.nope").is_none());
    }

    #[test]
    fn with_param_sets_numbers_and_names_missing_keys() {
        let c = parse_config(MINI, Path::new("m.toml")).unwrap();
        let c2 = with_param(&c, "feedback.lmi.Gamma2.identity", 7.0).unwrap();
        let g = &c2.config.feedback["lmi"].gamma2;
        assert_eq!(g.describe(), "7 I");
        let c3 = with_param(&c, "feedback.lmi.Delta1", 0.5).unwrap();
        assert_eq!(c3.config.feedback["lmi"].delta1, MatExpr::Scalar(0.5));
        let e = with_param(&c, "feedback.lmi.Delta9", 0.5)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no key `Delta9`") && e.contains("`Delta1`"),
            "{e}"
        );
        let e = with_param(&c, "feedback.lmi.Gamma2", 0.5)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a number"), "{e}");
    }

    #[test]
    fn coefficient_tables_interpolate_and_validate() {
        let c = Coefficient::Table(vec![[0.0, 0.01], [1.0, 0.0]]);
        assert!((c.eval(0.25) - 0.0075).abs() < 1e-15);
        let pos = phs_discretize::Sign::Positive;
        assert!(c.validate("c", 0.0, 1.0, phs_discretize::Sign::Any).is_ok());
        assert!(c.validate("c", 0.0, 1.0, pos).is_err());
    }
}

#[cfg(test)]
mod locate_tests {
    use super::*;

    #[test]
    fn a_bad_name_is_located_at_its_key_not_at_a_comment() {
        let src = format!(
            "{}\n# [tune.\"a b\"] tunes Delta1\n[tune.\"a b\"]\nscenario = \"s\"\n\
             params = [{{ path = \"feedback.lmi.Delta1\", range = [1e-4, 1e-2] }}]\n",
            tests::MINI
        );
        let e = parse_config(&src, Path::new("m.toml")).unwrap_err();
        let line = src.lines().position(|l| l.starts_with("[tune")).unwrap() + 1;
        assert_eq!(e.location.map(|l| l.0), Some(line), "{e}");
    }

    #[test]
    fn a_range_takes_two_numbers() {
        let src = format!(
            "{}\n[tune.t]\nscenario = \"s\"\n\
             params = [{{ path = \"feedback.lmi.Delta1\", range = [1e-4, 5e-3, 1e-2] }}]\n",
            tests::MINI
        );
        let e = parse_config(&src, Path::new("m.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`range = [lo, hi]` takes 2 numbers, got 3"),
            "{e}"
        );
    }
}
