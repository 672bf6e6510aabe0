//! Errors as values, shared by every module.
//!
//! Every rejection of user input names the parameter, the value that was given and what is
//! allowed, so the CLI and the GUI can show it as one clear line without further context.

use std::fmt;

/// Result alias used across the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What went wrong, as a value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A parameter outside its allowed range or of the wrong form.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// A numerical procedure failed (e.g. did not converge, or produced a non-finite value).
    #[error("numerical failure in {context}: {reason}")]
    Numerical { context: String, reason: String },
    /// Anything else that is not the user's fault, with its context.
    #[error("{0}")]
    Other(String),
}

/// A rejected parameter: its name, the value given and the allowed range or set.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamError {
    pub name: String,
    pub value: String,
    pub allowed: String,
}

impl ParamError {
    pub fn new(
        name: impl Into<String>,
        value: impl fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        Self {
            name: name.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "invalid {} = {}: allowed {}",
            self.name, self.value, self.allowed
        )
    }
}

impl std::error::Error for ParamError {}

impl Error {
    /// Shorthand for a rejected parameter.
    pub fn param(
        name: impl Into<String>,
        value: impl fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        Error::Param(ParamError::new(name, value, allowed))
    }

    /// Shorthand for a numerical failure.
    pub fn numerical(context: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::Numerical {
            context: context.into(),
            reason: reason.into(),
        }
    }
}

/// Checks that `value` is finite and within `[lo, hi]`; the error names `name` and the range.
pub fn check_range(name: &str, value: f64, lo: f64, hi: f64) -> Result<f64> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(Error::param(
            name,
            value,
            format!("a finite number in [{lo}, {hi}]"),
        ))
    }
}

/// Checks that `value` is finite and strictly positive.
pub fn check_positive(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::param(name, value, "a finite number > 0"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn param_error_names_value_and_range() {
        let e = check_range("alpha", 2.5, -2.0, 2.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid alpha = 2.5: allowed a finite number in [-2, 2]"
        );
        assert!(check_range("alpha", f64::NAN, -2.0, 2.0).is_err());
        assert!(check_positive("ts", 0.0).is_err());
        assert_eq!(check_positive("ts", 1e-3).unwrap(), 1e-3);
    }
}
