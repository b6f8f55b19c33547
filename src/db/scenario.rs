//! The scenario config: model parameters (ξ, q, τ), capture radius and team size bounds.

#![forbid(unsafe_code)]

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{line_col, read_to_string, DataError, Result};

/// Parameters of the proficiency model (`[model]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// Proficiency threshold ξ: a team is proficient for an area when f_p > ξ. In [0, 1). Default 0.25.
    pub xi: f64,
    /// Capture quorum q: police needed within the capture radius. At least 1. Default 2 (the paper).
    pub quorum: u32,
    /// Response time constant τ in seconds for multi-area planning: f_p is multiplied by
    /// exp(−t_(q)/τ). Greater than 0. Default 60.
    pub tau_s: f64,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            xi: 0.25,
            quorum: 2,
            tau_s: 60.0,
        }
    }
}

/// Capture rule of the simulator (`[capture]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CaptureConfig {
    /// Capture radius in metres: the quorum of police must be this close to the target. Default 1.0 (the paper).
    pub radius_m: f64,
}

impl Default for CaptureConfig {
    fn default() -> Self {
        Self { radius_m: 1.0 }
    }
}

/// Team size bounds for planning (`[team]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TeamConfig {
    /// Smallest team sent to an area. Default 2.
    pub min_size: u32,
    /// Largest team sent to an area (k_max). Default 4.
    pub max_size: u32,
}

impl Default for TeamConfig {
    fn default() -> Self {
        Self {
            min_size: 2,
            max_size: 4,
        }
    }
}

/// The whole scenario config. Every section and key is optional; missing ones take
/// their defaults; unknown ones are errors.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// `[model]`.
    pub model: ModelConfig,
    /// `[capture]`.
    pub capture: CaptureConfig,
    /// `[team]`.
    pub team: TeamConfig,
}

impl Scenario {
    /// Load and validate a config file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = read_to_string(path)?;
        Ok(Self::parse(path, &text)?)
    }

    /// Parse and validate config text; `path` is used in messages.
    pub fn parse(path: &Path, text: &str) -> Result<Self, DataError> {
        let s: Scenario = toml::from_str(text).map_err(|e| {
            let (line, col) = e.span().map_or((1, 1), |sp| line_col(text, sp.start));
            DataError::new(
                path,
                Some(line),
                "",
                e.message().replace('\n', " ").trim().to_string(),
            )
            .at_col(col)
        })?;
        s.validate().map_err(|(key, msg)| {
            DataError::new(
                path,
                key_line(text, key.rsplit('.').next().unwrap_or(key)),
                key,
                msg,
            )
        })?;
        Ok(s)
    }

    /// Check every value's range; on failure returns the dotted key and the problem.
    pub fn validate(&self) -> std::result::Result<(), (&'static str, String)> {
        let m = &self.model;
        if !m.xi.is_finite() || !(0.0..1.0).contains(&m.xi) {
            return Err(("model.xi", format!("{} is outside [0, 1)", m.xi)));
        }
        if m.quorum == 0 {
            return Err(("model.quorum", "must be at least 1".into()));
        }
        if m.tau_s.is_nan() || m.tau_s <= 0.0 {
            return Err(("model.tau_s", format!("{} must be greater than 0", m.tau_s)));
        }
        let r = self.capture.radius_m;
        if !r.is_finite() || r <= 0.0 {
            return Err((
                "capture.radius_m",
                format!("{r} must be a finite number greater than 0"),
            ));
        }
        let t = &self.team;
        if t.min_size == 0 {
            return Err(("team.min_size", "must be at least 1".into()));
        }
        if t.max_size < t.min_size {
            return Err((
                "team.max_size",
                format!("{} is smaller than min_size {}", t.max_size, t.min_size),
            ));
        }
        Ok(())
    }

    /// The config as TOML with a comment per field (what `mixrl config` prints).
    pub fn to_commented_toml(&self) -> String {
        let m = &self.model;
        let d = Scenario::default();
        format!(
            "# mixrl scenario config. Every key is optional; a missing key takes the default shown\n\
             # in its comment. Use with `--scenario FILE.toml`.\n\
             \n\
             [model]\n\
             # Proficiency threshold xi: a team is proficient for an area when f_p > xi. Range [0, 1). Default {}.\n\
             xi = {:?}\n\
             # Capture quorum q: police needed within the capture radius; f_eta uses the q-th fastest robot. Default {}.\n\
             quorum = {}\n\
             # Response time constant tau in seconds (multi-area planning): f_p *= exp(-t_(q) / tau). Default {:?}.\n\
             tau_s = {:?}\n\
             \n\
             [capture]\n\
             # Capture radius in metres: q police this close to the target capture it. Default {:?}.\n\
             radius_m = {:?}\n\
             \n\
             [team]\n\
             # Smallest team sent to an area in multi-area planning. Default {}.\n\
             min_size = {}\n\
             # Largest team sent to an area in multi-area planning (k_max). Default {}.\n\
             max_size = {}\n",
            d.model.xi,
            m.xi,
            d.model.quorum,
            m.quorum,
            d.model.tau_s,
            m.tau_s,
            d.capture.radius_m,
            self.capture.radius_m,
            d.team.min_size,
            self.team.min_size,
            d.team.max_size,
            self.team.max_size,
        )
    }
}

/// Line of the first `key = ...` in `text`, if any.
fn key_line(text: &str, key: &str) -> Option<usize> {
    text.lines()
        .position(|l| {
            let l = l.trim_start();
            l.strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='))
        })
        .map(|i| i + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commented_defaults_parse_back_to_defaults() {
        let d = Scenario::default();
        let text = d.to_commented_toml();
        assert_eq!(Scenario::parse(Path::new("c.toml"), &text).unwrap(), d);
        assert!(text.contains("xi = 0.25"));
    }

    #[test]
    fn partial_config_keeps_other_defaults() {
        let s = Scenario::parse(Path::new("c.toml"), "[model]\nxi = 0.5\n").unwrap();
        assert_eq!(s.model.xi, 0.5);
        assert_eq!(s.model.quorum, 2);
        assert_eq!(s.team.max_size, 4);
    }

    #[test]
    fn bad_values_name_the_line_and_key() {
        let e =
            Scenario::parse(Path::new("c.toml"), "[model]\nquorum = 2\nxi = 1.5\n").unwrap_err();
        assert_eq!(e.to_string(), "c.toml:3: model.xi: 1.5 is outside [0, 1)");
        let e = Scenario::parse(Path::new("c.toml"), "[model]\nxi = nan\n").unwrap_err();
        assert!(e.to_string().starts_with("c.toml:2: model.xi:"), "{e}");
        let e = Scenario::parse(Path::new("c.toml"), "[model]\nzeta = 1\n").unwrap_err();
        assert!(e.to_string().starts_with("c.toml:2:"), "{e}");
        assert!(e.to_string().contains("zeta"), "{e}");
    }
}
