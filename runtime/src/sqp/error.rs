//! Hard failures of the SQP (broken invariants), as opposed to non-convergence, which is a
//! [`SqpStatus`](super::SqpStatus) in the report.

use crate::kernel::KernelError;
use crate::qp::QpError;

/// A hard failure: bad input, a kernel failure or a non-finite number. The solver state is
/// left as it was before the failing call (the iterate is never overwritten with bad numbers).
#[derive(Debug, thiserror::Error)]
pub enum SqpError {
    /// A slice had the wrong length.
    #[error("`{what}` has length {got}, expected {expected}")]
    Dimension {
        /// Which argument.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A NaN or infinite number in an input or a kernel output.
    #[error("non-finite value in {what} at stage {stage}, index {index}")]
    NonFinite {
        /// Which input or kernel output (e.g. `"x0"`, `"parameter"`, `"dynamics Jacobian"`).
        what: &'static str,
        /// Stage k (0 for stage-independent inputs such as x0).
        stage: usize,
        /// Component index inside that stage's vector (column-major for matrices).
        index: usize,
    },
    /// A lower bound above its upper bound (or NaN bounds).
    #[error("invalid bounds in {what} at stage {stage}, index {index}: lower bound > upper bound or NaN")]
    InvalidBounds {
        /// Which bound vector.
        what: &'static str,
        /// Stage k.
        stage: usize,
        /// Component index.
        index: usize,
    },
    /// A stage index beyond the horizon.
    #[error("stage {stage} out of range for {what} (valid: 0..={last})")]
    StageOutOfRange {
        /// Which accessor.
        what: &'static str,
        /// Stage asked for.
        stage: usize,
        /// Last valid stage.
        last: usize,
    },
    /// A component index beyond the vector.
    #[error("index {index} out of range for {what} of length {len}")]
    IndexOutOfRange {
        /// Which vector.
        what: &'static str,
        /// Index asked for.
        index: usize,
        /// Vector length.
        len: usize,
    },
    /// A kernel returned an error.
    #[error("kernel `{kernel}` failed at stage {stage}: {error}")]
    Kernel {
        /// Kernel name (`"dynamics"`, `"stage_cost"`, ...).
        kernel: &'static str,
        /// Stage k.
        stage: usize,
        /// The kernel's error.
        error: KernelError,
    },
    /// The QP solver rejected its input or settings.
    #[error("QP solver: {0}")]
    Qp(QpError),
    /// Settings failed `validate()`.
    #[error("invalid settings: {0}")]
    InvalidSettings(&'static str),
    /// The model description (`ModelInfo`) is inconsistent.
    #[error("invalid model description: {0}")]
    InvalidModel(&'static str),
    /// The problem was built for another model (dimensions differ).
    #[error("problem dimensions do not match the solver's model")]
    ModelMismatch,
    /// The requested feature is not available for this model or build.
    #[error("unsupported: {0}")]
    Unsupported(&'static str),
    /// The memory block given to `new_in` is too small.
    #[error(transparent)]
    Memory(crate::mem::MemoryError),
    /// `feedback` was called without a preceding `prepare`.
    #[error("feedback called without a prepared QP (call prepare first)")]
    NotPrepared,
}

impl From<QpError> for SqpError {
    fn from(e: QpError) -> Self {
        SqpError::Qp(e)
    }
}

/// `Err(NonFinite)` naming the first non-finite entry of `v`.
#[inline]
pub(crate) fn check_finite(what: &'static str, stage: usize, v: &[f64]) -> Result<(), SqpError> {
    match v.iter().position(|a| !a.is_finite()) {
        None => Ok(()),
        Some(index) => Err(SqpError::NonFinite { what, stage, index }),
    }
}

/// `Err(Dimension)` unless `got == expected`.
#[inline]
pub(crate) fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), SqpError> {
    if got == expected {
        Ok(())
    } else {
        Err(SqpError::Dimension { what, expected, got })
    }
}
