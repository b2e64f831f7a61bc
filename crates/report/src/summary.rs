//! `summary.json`: the machine-readable result of a demo / run, one entry per scene.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::ReportError;
use crate::raster::write_atomic;

/// The numbers of one scene, exactly the fields of `summary.json`'s `scenes[]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSummary {
    /// Scene name, e.g. "scene1".
    pub name: String,
    /// Obstacles found that the scene's ground truth knows about.
    pub obstacles_known: usize,
    /// Obstacles found that match nothing known.
    pub obstacles_unknown: usize,
    /// Planning time, microseconds.
    pub plan_us: u64,
    /// Joint-space length of the planned path, radians.
    pub path_length_rad: f64,
    /// Execution time on the (simulated) robot, seconds.
    pub execution_s: f64,
    /// Largest difference between commanded and measured joints, radians.
    pub max_tracking_error_rad: f64,
    /// Collisions reported by the controller (must be 0).
    pub collisions: usize,
    /// Whether the motion was executed.
    pub executed: bool,
    /// Whether the robot stopped and replanned on the way.
    pub replanned: bool,
    /// Whether the scene ended in a safe stop that its rule allows instead of at the goal (a
    /// person's forearm keeping the path blocked: the arm stopped, no contact while moving).
    #[serde(default)]
    pub safe_stop: bool,
}

impl SceneSummary {
    /// Whether the scene counts as a success: executed, or ended in an allowed safe stop, with
    /// no collision.
    pub fn passed(&self) -> bool {
        (self.executed || self.safe_stop) && self.collisions == 0
    }

    /// Checks that the name is non-empty and every real number finite and non-negative.
    ///
    /// # Errors
    /// [`ReportError::InvalidSummary`] naming the scene and the field.
    pub fn validate(&self) -> Result<(), ReportError> {
        if self.name.trim().is_empty() {
            return Err(ReportError::InvalidSummary(
                "a scene has an empty name".into(),
            ));
        }
        for (field, value) in [
            ("path_length_rad", self.path_length_rad),
            ("execution_s", self.execution_s),
            ("max_tracking_error_rad", self.max_tracking_error_rad),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ReportError::InvalidSummary(format!(
                    "scene `{}`: {field} is {value}, expected a finite non-negative number",
                    self.name
                )));
            }
        }
        Ok(())
    }
}

/// The content of `summary.json`: `{"scenes": [...]}`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Report {
    /// One entry per scene, in the order run.
    pub scenes: Vec<SceneSummary>,
}

impl Report {
    /// Validates every scene and that names are unique.
    ///
    /// # Errors
    /// [`ReportError::InvalidSummary`] naming what is wrong.
    pub fn validate(&self) -> Result<(), ReportError> {
        for (i, scene) in self.scenes.iter().enumerate() {
            scene.validate()?;
            if self.scenes[..i].iter().any(|s| s.name == scene.name) {
                return Err(ReportError::InvalidSummary(format!(
                    "scene name `{}` appears twice",
                    scene.name
                )));
            }
        }
        Ok(())
    }

    /// Whether every scene passed (and there is at least one).
    pub fn all_passed(&self) -> bool {
        !self.scenes.is_empty() && self.scenes.iter().all(SceneSummary::passed)
    }

    /// Pretty JSON, newline-terminated.
    ///
    /// # Errors
    /// [`ReportError::InvalidSummary`] if a scene is invalid.
    pub fn to_json(&self) -> Result<String, ReportError> {
        self.validate()?;
        let mut text = serde_json::to_string_pretty(self)
            .map_err(|e| ReportError::InvalidSummary(e.to_string()))?;
        text.push('\n');
        Ok(text)
    }

    /// Writes `summary.json` (or any path) atomically: temporary file, then rename.
    ///
    /// # Errors
    /// [`ReportError::InvalidSummary`] or [`ReportError::Io`].
    pub fn write(&self, path: &Path) -> Result<(), ReportError> {
        write_atomic(path, self.to_json()?.as_bytes())
    }

    /// Parses and validates `summary.json` bytes. Never panics, whatever the input (fuzzed).
    ///
    /// # Errors
    /// [`ReportError::InvalidSummary`] describing the first problem.
    pub fn from_json_bytes(bytes: &[u8]) -> Result<Self, ReportError> {
        let report: Report = serde_json::from_slice(bytes)
            .map_err(|e| ReportError::InvalidSummary(format!("summary.json: {e}")))?;
        report.validate()?;
        Ok(report)
    }

    /// Reads and validates a `summary.json` file.
    ///
    /// # Errors
    /// [`ReportError::Io`] or [`ReportError::InvalidSummary`].
    pub fn read(path: &Path) -> Result<Self, ReportError> {
        let bytes = std::fs::read(path).map_err(|source| ReportError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json_bytes(&bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn scene(name: &str) -> SceneSummary {
        SceneSummary {
            name: name.into(),
            obstacles_known: 2,
            obstacles_unknown: 0,
            plan_us: 1234,
            path_length_rad: 2.5,
            execution_s: 3.25,
            max_tracking_error_rad: 0.001,
            collisions: 0,
            executed: true,
            replanned: false,
            safe_stop: false,
        }
    }

    #[test]
    fn json_has_exactly_the_documented_fields() {
        let report = Report {
            scenes: vec![scene("scene1")],
        };
        let text = report.to_json().unwrap();
        let value: serde_json::Value = serde_json::from_str(&text).unwrap();
        let object = value.as_object().unwrap();
        assert_eq!(object.keys().collect::<Vec<_>>(), vec!["scenes"]);
        let expected = [
            "name",
            "obstacles_known",
            "obstacles_unknown",
            "plan_us",
            "path_length_rad",
            "execution_s",
            "max_tracking_error_rad",
            "collisions",
            "executed",
            "replanned",
            "safe_stop",
        ];
        let scene = object["scenes"][0].as_object().unwrap();
        assert_eq!(scene.len(), expected.len());
        // In the documented order in the file.
        let positions: Vec<usize> = expected
            .iter()
            .map(|k| text.find(&format!("\"{k}\":")).unwrap())
            .collect();
        assert!(positions.windows(2).all(|w| w[0] < w[1]), "{text}");
    }

    #[test]
    fn round_trips_through_a_file() {
        let dir = std::env::temp_dir().join(format!("evade-report-summary-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("summary.json");
        let report = Report {
            scenes: vec![scene("a"), scene("b")],
        };
        report.write(&path).unwrap();
        assert_eq!(Report::read(&path).unwrap(), report);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn check_invalid(report: &Report, expected: &str) {
        let err = report.to_json().unwrap_err();
        assert!(err.to_string().contains(expected), "{err}");
    }

    #[test]
    fn invalid_summaries_are_refused_with_the_reason() {
        let mut nan = scene("n");
        nan.execution_s = f64::NAN;
        check_invalid(
            &Report { scenes: vec![nan] },
            "scene `n`: execution_s is NaN",
        );
        check_invalid(
            &Report {
                scenes: vec![scene("x"), scene("x")],
            },
            "`x` appears twice",
        );
        check_invalid(
            &Report {
                scenes: vec![scene(" ")],
            },
            "empty name",
        );
        let err = Report::from_json_bytes(br#"{"scenes":[],"extra":1}"#).unwrap_err();
        assert!(err.to_string().contains("extra"), "{err}");
    }

    #[test]
    fn passing_needs_execution_or_an_allowed_safe_stop_without_collisions() {
        let mut s = scene("a");
        assert!(s.passed());
        s.collisions = 1;
        assert!(!s.passed());
        assert!(!Report::default().all_passed());
        // Not executed: a failure, unless it ended in an allowed safe stop.
        let mut s = scene("b");
        s.executed = false;
        assert!(!s.passed());
        s.safe_stop = true;
        assert!(s.passed());
        s.collisions = 1;
        assert!(!s.passed());
        // Files written before the field read as no safe stop.
        let old = br#"{"scenes":[{"name":"c","obstacles_known":0,"obstacles_unknown":0,"plan_us":0,"path_length_rad":0.0,"execution_s":0.0,"max_tracking_error_rad":0.0,"collisions":0,"executed":false,"replanned":false}]}"#;
        let r = Report::from_json_bytes(old).unwrap();
        assert!(!r.scenes[0].safe_stop && !r.all_passed());
    }
}
