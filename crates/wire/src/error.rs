//! Why a payload was refused.

use thiserror::Error;

/// A payload that cannot be used: each variant says why, and names the field when one is
/// to blame. Decoding never panics; every failure is one of these.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum WireError {
    /// Zero bytes.
    #[error("empty payload")]
    Empty,
    /// Larger than [`crate::MAX_PAYLOAD_BYTES`].
    #[error("payload of {size} bytes exceeds the limit of {limit} bytes")]
    TooLarge { size: usize, limit: usize },
    /// Not UTF-8 JSON, truncated, or not an object.
    #[error("not a JSON object: {0}")]
    NotJson(String),
    /// The object has no integer `schema` field.
    #[error("missing or non-integer `schema` field")]
    MissingSchema,
    /// A schema version this build does not speak.
    #[error("unsupported schema version {found} (this build speaks {supported})")]
    UnsupportedVersion { found: u64, supported: u32 },
    /// Valid JSON with the right version, but a field is missing, unknown or mistyped.
    #[error("malformed {kind} message: {reason}")]
    Malformed { kind: &'static str, reason: String },
    /// A field holds a value outside its domain (NaN, infinity, negative radius, ...).
    #[error("invalid {kind} message: field `{field}` {reason}")]
    Invalid { kind: &'static str, field: String, reason: String },
    /// The key expression does not name what the payload claims (e.g. another agent's id).
    #[error("key `{key}` does not match the payload: {reason}")]
    KeyMismatch { key: String, reason: String },
}

impl WireError {
    /// A short, stable label for counters and logs (`"not_json"`, `"version"`, ...).
    pub fn label(&self) -> &'static str {
        match self {
            WireError::Empty => "empty",
            WireError::TooLarge { .. } => "too_large",
            WireError::NotJson(_) => "not_json",
            WireError::MissingSchema => "missing_schema",
            WireError::UnsupportedVersion { .. } => "version",
            WireError::Malformed { .. } => "malformed",
            WireError::Invalid { .. } => "invalid",
            WireError::KeyMismatch { .. } => "key_mismatch",
        }
    }
}
