//! Validation of settings: every settings type of the pipeline has a `validate()` that the
//! library calls before any work, and each refusal is an [`InvalidSetting`] naming the value,
//! what it was and what is allowed.
//!
//! ```
//! use bimanual::settings::{positive, InvalidSetting};
//!
//! assert!(positive("margin", 0.01).is_ok());
//! let e: InvalidSetting = positive("margin", f64::NAN).unwrap_err();
//! assert_eq!(e.to_string(), "margin = NaN: must be a positive, finite number");
//! ```

use crate::Real;

/// A setting outside its allowed range. Give a value in the range the message states.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{name} = {value}: must be {expected}")]
pub struct InvalidSetting {
    /// The setting's name, as a user spells it (`margin`, `--safety-distance`, `[retarget] reach`).
    pub name: String,
    /// The value given, as text.
    pub value: String,
    /// What is allowed.
    pub expected: &'static str,
}

impl InvalidSetting {
    /// A refusal of `value` for `name`.
    pub fn new(name: impl Into<String>, value: impl std::fmt::Display, expected: &'static str) -> Self {
        Self {
            name: name.into(),
            value: value.to_string(),
            expected,
        }
    }
}

/// `value` is finite and > 0.
///
/// # Errors
/// Otherwise, naming `name`.
pub fn positive(name: &str, value: Real) -> Result<(), InvalidSetting> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(InvalidSetting::new(name, value, "a positive, finite number"))
    }
}

/// `value` is finite and ≥ 0.
///
/// # Errors
/// Otherwise, naming `name`.
pub fn non_negative(name: &str, value: Real) -> Result<(), InvalidSetting> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(InvalidSetting::new(name, value, "a finite number ≥ 0"))
    }
}

/// `value` is finite and within `[lo, hi]`.
///
/// # Errors
/// Otherwise, naming `name` and `expected`.
pub fn within(
    name: &str,
    value: Real,
    lo: Real,
    hi: Real,
    expected: &'static str,
) -> Result<(), InvalidSetting> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(InvalidSetting::new(name, value, expected))
    }
}

/// A count within `[lo, hi]`.
///
/// # Errors
/// Otherwise, naming `name` and `expected`.
pub fn count(
    name: &str,
    value: usize,
    lo: usize,
    hi: usize,
    expected: &'static str,
) -> Result<(), InvalidSetting> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(InvalidSetting::new(name, value, expected))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusals_name_the_value() {
        assert!(non_negative("w", 0.0).is_ok());
        assert!(non_negative("w", -1e-300).is_err());
        assert!(non_negative("w", Real::INFINITY).is_err());
        assert!(positive("w", 0.0).is_err());
        let e = within("reach", 2.0, 0.1, 1.0, "within [0.1, 1]").unwrap_err();
        assert_eq!(e.to_string(), "reach = 2: must be within [0.1, 1]");
        assert!(count("iterations", 0, 1, 1000, "1 to 1000").is_err());
    }
}
