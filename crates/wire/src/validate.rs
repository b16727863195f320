//! Field checks shared by the messages.

use cinedome_coverage::geometry::Vec3;

use crate::error::WireError;

fn invalid(kind: &'static str, field: &str, reason: String) -> WireError {
    WireError::Invalid { kind, field: field.to_owned(), reason }
}

pub(crate) fn check_finite(kind: &'static str, field: &str, v: f64) -> Result<(), WireError> {
    if v.is_finite() { Ok(()) } else { Err(invalid(kind, field, format!("is not finite: {v}"))) }
}

pub(crate) fn check_positive(kind: &'static str, field: &str, v: f64) -> Result<(), WireError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(kind, field, format!("must be positive and finite, got {v}")))
    }
}

pub(crate) fn check_vec(kind: &'static str, field: &str, v: &Vec3) -> Result<(), WireError> {
    if v.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(invalid(kind, field, format!("is not finite: [{}, {}, {}]", v.x, v.y, v.z)))
    }
}

pub(crate) fn check_count(
    kind: &'static str,
    field: &str,
    len: usize,
    max: usize,
) -> Result<(), WireError> {
    if len <= max {
        Ok(())
    } else {
        Err(invalid(kind, field, format!("has {len} entries, max {max}")))
    }
}
