//! The core's error type. No pyo3 here: `py/` maps each variant to a Python exception.

use std::fmt;

/// Every failure the core reports instead of panicking.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// A bad argument: `name` is the argument, `message` says what is allowed and what was given.
    /// Maps to Python's `ValueError`.
    InvalidArgument { name: &'static str, message: String },
    /// A file that could not be read or written. Maps to `OSError`.
    Io(String),
    /// A file that is truncated, corrupted or of an unknown format version. Maps to `ValueError`.
    Format(String),
    /// A simulation whose state turned non-finite or left its bounds. Maps to `RuntimeError`.
    Diverged {
        step: usize,
        time: f64,
        message: String,
    },
}

/// The core's result type.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// A bad argument `name`; `message` states the allowed range and the value given.
    pub fn invalid(name: &'static str, message: impl Into<String>) -> Self {
        Error::InvalidArgument {
            name,
            message: message.into(),
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidArgument { name, message } => write!(f, "{name}: {message}"),
            Error::Io(m) => write!(f, "{m}"),
            Error::Format(m) => write!(f, "{m}"),
            Error::Diverged {
                step,
                time,
                message,
            } => {
                write!(f, "diverged at step {step} (t = {time} s): {message}")
            }
        }
    }
}

impl std::error::Error for Error {}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Self {
        Error::Io(e.to_string())
    }
}

/// Checks that `value` is finite, naming `name` in the error.
pub fn require_finite(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::invalid(name, format!("must be finite, got {value}")))
    }
}

/// Checks that `value` is finite and `>= 0`.
pub fn require_non_negative(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(Error::invalid(
            name,
            format!("must be finite and >= 0, got {value}"),
        ))
    }
}

/// Checks that `value` is finite and `> 0`.
pub fn require_positive(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::invalid(
            name,
            format!("must be finite and > 0, got {value}"),
        ))
    }
}

/// Checks that `len` (of argument `name`) equals `expected`, the size called `what`
/// (e.g. `"outputs"`).
pub fn require_len(name: &'static str, len: usize, what: &str, expected: usize) -> Result<()> {
    if len == expected {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            format!("must have length {what} = {expected}, got {len}"),
        ))
    }
}

/// Checks that every entry of `values` is finite.
pub fn require_all_finite(name: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Error::invalid(
            name,
            format!("must be finite, got {} at index {i}", values[i]),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_argument() {
        let e = require_positive("dt", -1.0).unwrap_err();
        assert_eq!(e.to_string(), "dt: must be finite and > 0, got -1");
        assert!(require_all_finite("x", &[1.0, f64::NAN])
            .unwrap_err()
            .to_string()
            .contains("index 1"));
        assert!(require_non_negative("nu", 0.0).is_ok());
    }
}
