//! JSON encoding and strict decoding.
//!
//! Decoding checks, in order: size, JSON object, `schema` field, schema version, the
//! message's fields (unknown fields refused), then the domain checks of
//! [`WireMessage::validate`]. Every failure is a [`WireError`]; nothing panics.

use serde::Deserialize;

use crate::error::WireError;
use crate::messages::WireMessage;
use crate::{MAX_PAYLOAD_BYTES, SCHEMA_VERSION};

/// Zenoh encoding of every payload: tag samples with it (`Encoding::APPLICATION_JSON`).
pub const ENCODING: &str = "application/json";

/// Encode a message as compact JSON.
///
/// Messages hold only finite numbers once validated; a non-finite number would be written
/// as `null` by serde_json and refused by every decoder, so validate before sending.
pub fn encode<M: WireMessage>(msg: &M) -> Vec<u8> {
    // Serializing plain structs of numbers, strings and vectors into a Vec cannot fail.
    serde_json::to_vec(msg).unwrap_or_default()
}

#[derive(Deserialize)]
struct SchemaProbe {
    schema: Option<serde_json::Value>,
}

/// Decode and validate one message.
pub fn decode<M: WireMessage>(bytes: &[u8]) -> Result<M, WireError> {
    if bytes.is_empty() {
        return Err(WireError::Empty);
    }
    if bytes.len() > MAX_PAYLOAD_BYTES {
        return Err(WireError::TooLarge { size: bytes.len(), limit: MAX_PAYLOAD_BYTES });
    }
    let value: serde_json::Value =
        serde_json::from_slice(bytes).map_err(|e| WireError::NotJson(e.to_string()))?;
    if !value.is_object() {
        return Err(WireError::NotJson("top level is not an object".into()));
    }
    let probe = SchemaProbe::deserialize(&value)
        .map_err(|e| WireError::Malformed { kind: M::KIND, reason: e.to_string() })?;
    let found = probe.schema.as_ref().and_then(|s| s.as_u64()).ok_or(WireError::MissingSchema)?;
    if found != u64::from(SCHEMA_VERSION) {
        return Err(WireError::UnsupportedVersion { found, supported: SCHEMA_VERSION });
    }
    let msg = M::deserialize(value)
        .map_err(|e| WireError::Malformed { kind: M::KIND, reason: e.to_string() })?;
    msg.validate()?;
    Ok(msg)
}
