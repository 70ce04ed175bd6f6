//! Maps the core's `Error` to Python exceptions. Nothing else lives here.

use crate::error::Error;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::PyErr;

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        match e {
            Error::InvalidArgument { .. } | Error::Format(_) => {
                PyValueError::new_err(e.to_string())
            }
            Error::Io(_) => PyOSError::new_err(e.to_string()),
            Error::Diverged { .. } => PyRuntimeError::new_err(e.to_string()),
        }
    }
}
