//! Field-by-field validation of the calibration files: every failure names the file and the
//! field, and says what the value should have been.

use super::CalibError;
use std::path::Path;

/// Builds `CalibError::Invalid` for `field` of the file at `path`.
pub(crate) struct Checker<'a> {
    pub(crate) path: &'a Path,
}

impl Checker<'_> {
    pub(crate) fn fail(&self, field: &'static str, problem: impl Into<String>) -> CalibError {
        CalibError::Invalid {
            path: self.path.to_path_buf(),
            field,
            problem: problem.into(),
        }
    }

    pub(crate) fn finite(&self, field: &'static str, values: &[f64]) -> Result<(), CalibError> {
        match values.iter().all(|v| v.is_finite()) {
            true => Ok(()),
            false => Err(self.fail(field, "must hold finite numbers")),
        }
    }

    pub(crate) fn positive(&self, field: &'static str, value: f64) -> Result<(), CalibError> {
        self.finite(field, &[value])?;
        match value > 0.0 {
            true => Ok(()),
            false => Err(self.fail(field, format!("must be positive, got {value}"))),
        }
    }

    /// `value` finite and within `range` (the field's documented range).
    pub(crate) fn within(
        &self,
        field: &'static str,
        value: f64,
        range: std::ops::RangeInclusive<f64>,
    ) -> Result<(), CalibError> {
        self.finite(field, &[value])?;
        match range.contains(&value) {
            true => Ok(()),
            false => Err(self.fail(
                field,
                format!(
                    "is {value}, outside its range {} to {}",
                    range.start(),
                    range.end()
                ),
            )),
        }
    }

    pub(crate) fn array<const N: usize>(
        &self,
        field: &'static str,
        values: &[f64],
    ) -> Result<[f64; N], CalibError> {
        self.finite(field, values)?;
        values.try_into().map_err(|_| {
            self.fail(
                field,
                format!("must have {N} entries, got {}", values.len()),
            )
        })
    }
}
