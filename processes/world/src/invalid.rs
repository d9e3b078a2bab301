//! The settings error every check returns: the key as the user wrote it, and why.

/// A setting whose value cannot be used: its key and why.
///
/// A process's own keys are relative to its settings table (`design.p2`); the process
/// runtime reports them from the top of the pipeline file
/// (`processes.contact-controller.settings.design.p2`). Keys of the shared model start with
/// `world.` or `hand.` ([`InvalidSetting::is_model_key`]) and are reported as they are.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {reason}")]
pub struct InvalidSetting {
    /// The offending key, dotted (`camera.fx_px`, `world.object.mass_kg`).
    pub key: String,
    /// What is wrong with its value.
    pub reason: String,
}

impl InvalidSetting {
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        InvalidSetting {
            key: key.into(),
            reason: reason.into(),
        }
    }

    /// The same error with its key under `table` (`design` + `p2` = `design.p2`).
    pub fn under(self, table: &str) -> Self {
        InvalidSetting {
            key: format!("{table}.{}", self.key),
            reason: self.reason,
        }
    }

    /// Whether the key names a value of `[world]` or `[hand]`.
    pub fn is_model_key(&self) -> bool {
        self.key.starts_with("world.") || self.key.starts_with("hand.")
    }

    /// `Err` naming `key` unless `value` is finite and `> 0`.
    pub fn positive(key: &str, value: f64) -> Result<(), InvalidSetting> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(InvalidSetting::new(
                key,
                format!("must be finite and > 0, got {value}"),
            ))
        }
    }

    /// `Err` naming `key` unless `value` is finite and `>= 0`.
    pub fn non_negative(key: &str, value: f64) -> Result<(), InvalidSetting> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            Err(InvalidSetting::new(
                key,
                format!("must be finite and >= 0, got {value}"),
            ))
        }
    }

    /// `Err` naming `key` unless `value` lies in `min..=max` (finite).
    pub fn within(key: &str, value: f64, min: f64, max: f64) -> Result<(), InvalidSetting> {
        if value.is_finite() && (min..=max).contains(&value) {
            Ok(())
        } else {
            Err(InvalidSetting::new(
                key,
                format!("must be in {min}..={max}, got {value}"),
            ))
        }
    }
}
