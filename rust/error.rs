//! The one error type of the core. Every variant names the argument at fault; the binding layer
//! turns all of them into a Python `ValueError` subclass.
use std::fmt;

/// An error of the core: bad input (never an internal failure), or a cancelled batch.
#[derive(Debug, Clone, PartialEq)]
pub enum CoreError {
    /// An argument has a value outside its domain.
    InvalidArgument { name: &'static str, detail: String },
    /// An array has the wrong shape or length.
    Shape {
        name: &'static str,
        expected: String,
        got: String,
    },
    /// The work was cancelled through its [`Cancel`](crate::cancel::Cancel) token (a signal
    /// arrived); not bad input, and its partial results are discarded.
    Interrupted,
}

impl CoreError {
    pub fn invalid(name: &'static str, detail: impl Into<String>) -> Self {
        CoreError::InvalidArgument {
            name,
            detail: detail.into(),
        }
    }
    pub fn shape(name: &'static str, expected: impl Into<String>, got: impl Into<String>) -> Self {
        CoreError::Shape {
            name,
            expected: expected.into(),
            got: got.into(),
        }
    }
    /// `Ok` when a vector argument has the length `want`, else the shape error "(want,)" against
    /// "(got,)".
    pub fn check_len(name: &'static str, got: usize, want: usize) -> Result<(), CoreError> {
        if got == want {
            Ok(())
        } else {
            Err(CoreError::shape(
                name,
                format!("({want},)"),
                format!("({got},)"),
            ))
        }
    }
    /// The argument named in the error.
    pub fn argument(&self) -> &'static str {
        match self {
            CoreError::InvalidArgument { name, .. } | CoreError::Shape { name, .. } => name,
            CoreError::Interrupted => "interrupted",
        }
    }
}

impl fmt::Display for CoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CoreError::InvalidArgument { name, detail } => write!(f, "{name}: {detail}"),
            CoreError::Shape {
                name,
                expected,
                got,
            } => {
                write!(f, "{name}: expected shape {expected}, got {got}")
            }
            CoreError::Interrupted => write!(f, "interrupted"),
        }
    }
}

impl std::error::Error for CoreError {}

/// Checks that every value of a slice is finite.
pub fn check_finite(name: &'static str, values: &[f64]) -> Result<(), CoreError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(CoreError::invalid(
            name,
            format!("non-finite value {} at index {i}", values[i]),
        )),
    }
}

/// Checks that a scalar is finite and strictly positive.
pub fn check_positive(name: &'static str, value: f64) -> Result<(), CoreError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(CoreError::invalid(
            name,
            format!("must be finite and > 0, got {value}"),
        ))
    }
}
