//! Round trips and strict decoding of every message.
#![allow(clippy::float_cmp)] // exact defaults from JSON

use cinedome_coverage::density::{DensityField, Hotspot};
use cinedome_coverage::geometry::{Spherical, Vec3};
use proptest::prelude::*;

use crate::*;

fn state() -> AgentState {
    AgentState {
        schema: SCHEMA_VERSION,
        id: 3,
        seq: 17,
        stamp: 1_765_000_000.25,
        mode: Mode::Active,
        health: Health {
            vehicle: InputHealth::Fresh,
            target: InputHealth::None,
            density: InputHealth::Fresh,
            rejected: 2,
        },
        position: Vec3::new(1.0, 2.0, 7.5),
        velocity: Vec3::new(0.1, -0.2, 0.0),
        projection: Vec3::new(1.0, 2.0, 7.4),
        centroid: Vec3::new(1.2, 2.1, 7.4),
        dc_dt: Vec3::zeros(),
        tracking: Vec3::new(0.2, 0.1, 0.0),
        radius: 8.0,
        mass: 1e-20,
        degenerate: false,
        neighbours: vec![1, 2, 5],
        density_version: 4,
    }
}

fn target() -> Target {
    Target {
        schema: SCHEMA_VERSION,
        stamp: 10.0,
        position: Vec3::new(0.0, 0.0, 1.5),
        velocity: Vec3::new(1.0, 0.0, 0.0),
        radius: Some(8.0),
        prediction: vec![
            TargetSample { t: 10.5, position: Vec3::new(0.5, 0.0, 1.5), velocity: Vec3::x() },
            TargetSample { t: 11.0, position: Vec3::new(1.0, 0.0, 1.5), velocity: Vec3::x() },
        ],
    }
}

fn density() -> DensityUpdate {
    DensityUpdate {
        schema: SCHEMA_VERSION,
        version: 2,
        epoch: 5.0,
        field: DensityField {
            floor: 0.1,
            hotspots: vec![Hotspot::fixed(Spherical { polar: 0.7, azimuth: -0.7 }, 2.2, 10.0)],
        },
    }
}

fn command() -> SwarmCommand {
    SwarmCommand {
        schema: SCHEMA_VERSION,
        seq: 9,
        command: CommandKind::Land,
        target: Some(3),
        stamp: 1.0,
    }
}

fn ack() -> CommandAck {
    CommandAck {
        schema: SCHEMA_VERSION,
        id: 3,
        seq: 9,
        command: CommandKind::Land,
        accepted: true,
        mode: Mode::Landing,
        reason: None,
        stamp: 1.5,
    }
}

/// Every message as bytes, with a decoder that reports only success or the error.
type Decoder = fn(&[u8]) -> Result<(), WireError>;

fn all_encoded() -> Vec<(&'static str, Vec<u8>, Decoder)> {
    vec![
        ("state", encode(&state()), |b| decode::<AgentState>(b).map(drop)),
        ("target", encode(&target()), |b| decode::<Target>(b).map(drop)),
        ("density", encode(&density()), |b| decode::<DensityUpdate>(b).map(drop)),
        ("command", encode(&command()), |b| decode::<SwarmCommand>(b).map(drop)),
        ("ack", encode(&ack()), |b| decode::<CommandAck>(b).map(drop)),
    ]
}

#[test]
fn every_message_round_trips() {
    assert_eq!(decode::<AgentState>(&encode(&state())).unwrap(), state());
    assert_eq!(decode::<Target>(&encode(&target())).unwrap(), target());
    assert_eq!(decode::<DensityUpdate>(&encode(&density())).unwrap(), density());
    assert_eq!(decode::<SwarmCommand>(&encode(&command())).unwrap(), command());
    assert_eq!(decode::<CommandAck>(&encode(&ack())).unwrap(), ack());
}

#[test]
fn vectors_are_json_arrays_and_enums_snake_case() {
    let v: serde_json::Value = serde_json::from_slice(&encode(&state())).unwrap();
    assert_eq!(v["position"], serde_json::json!([1.0, 2.0, 7.5]));
    assert_eq!(v["mode"], "active");
    assert_eq!(v["health"]["target"], "none");
    assert_eq!(v["schema"], 1);
}

#[test]
fn hand_written_json_as_a_python_client_sends_it() {
    let density = br#"{"schema": 1, "version": 1700000000000, "epoch": 1700000000.0,
        "field": {"hotspots": [{"polar": 0.785, "azimuth": -0.785, "sigma": 2.2, "amplitude": 10}]}}"#;
    let d = decode::<DensityUpdate>(density).unwrap();
    assert_eq!(d.field.floor, 0.0);
    assert_eq!(d.field.hotspots[0].a, 0.0);
    let target = br#"{"schema":1,"stamp":3.0,"position":[0,0,0],"velocity":[0,0,0]}"#;
    let t = decode::<Target>(target).unwrap();
    assert!(t.prediction.is_empty() && t.radius.is_none());
    let cmd = br#"{"schema":1,"seq":1,"command":"return","stamp":0}"#;
    assert_eq!(decode::<SwarmCommand>(cmd).unwrap().target, None);
}

#[test]
fn every_truncation_is_an_error() {
    for (name, bytes, dec) in all_encoded() {
        assert!(dec(&bytes).is_ok(), "{name}");
        for cut in 0..bytes.len() {
            assert!(dec(&bytes[..cut]).is_err(), "{name} truncated at {cut} decoded");
        }
    }
}

#[test]
fn wrong_or_missing_version_is_typed() {
    let mut v: serde_json::Value = serde_json::from_slice(&encode(&density())).unwrap();
    v["schema"] = serde_json::json!(2);
    let e = decode::<DensityUpdate>(&serde_json::to_vec(&v).unwrap()).unwrap_err();
    assert_eq!(e, WireError::UnsupportedVersion { found: 2, supported: SCHEMA_VERSION });
    v["schema"] = serde_json::json!("1");
    assert_eq!(
        decode::<DensityUpdate>(&serde_json::to_vec(&v).unwrap()),
        Err(WireError::MissingSchema)
    );
    v.as_object_mut().unwrap().remove("schema");
    assert_eq!(
        decode::<DensityUpdate>(&serde_json::to_vec(&v).unwrap()),
        Err(WireError::MissingSchema)
    );
}

#[test]
fn garbage_and_wrong_shapes_are_refused() {
    for bytes in [&b""[..], b"\xff\xfe", b"null", b"[1,2]", b"42", b"{", b"{\"schema\":1}"] {
        for (name, _, dec) in all_encoded() {
            assert!(dec(bytes).is_err(), "{name} accepted {bytes:?}");
        }
    }
    let huge = vec![b' '; MAX_PAYLOAD_BYTES + 1];
    assert!(matches!(decode::<Target>(&huge), Err(WireError::TooLarge { .. })));
    // A state sent on the target key is not a target.
    assert!(matches!(decode::<Target>(&encode(&state())), Err(WireError::Malformed { .. })));
}

#[test]
fn unknown_fields_are_refused() {
    let mut v: serde_json::Value = serde_json::from_slice(&encode(&state())).unwrap();
    v["colour"] = serde_json::json!("red");
    let e = decode::<AgentState>(&serde_json::to_vec(&v).unwrap()).unwrap_err();
    assert!(e.to_string().contains("colour"), "{e}");
}

#[test]
fn non_finite_numbers_are_refused_and_name_the_field() {
    // serde_json writes NaN as null: refused as a type error.
    let mut s = state();
    s.centroid.x = f64::NAN;
    assert!(decode::<AgentState>(&encode(&s)).is_err());
    // 1e999 overflows to infinity in some parsers: refused here.
    let text =
        String::from_utf8(encode(&state())).unwrap().replace("\"radius\":8.0", "\"radius\":1e999");
    assert!(decode::<AgentState>(text.as_bytes()).is_err());
    // Domain checks name the field.
    let mut s = state();
    s.radius = -1.0;
    let e = decode::<AgentState>(&encode(&s)).unwrap_err();
    assert!(matches!(&e, WireError::Invalid { field, .. } if field == "radius"), "{e}");
    let mut d = density();
    d.field.hotspots[0].sigma = 0.0;
    let e = decode::<DensityUpdate>(&encode(&d)).unwrap_err();
    assert!(e.to_string().contains("sigma"), "{e}");
    let mut t = target();
    t.prediction[1].t = 10.0;
    let e = decode::<Target>(&encode(&t)).unwrap_err();
    assert!(e.to_string().contains("prediction[1].t"), "{e}");
}

proptest! {
    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        for (_, _, dec) in all_encoded() {
            let _ = dec(&bytes);
        }
    }

    #[test]
    fn corrupted_messages_never_panic(index in 0usize..400, byte in any::<u8>()) {
        for (_, mut bytes, dec) in all_encoded() {
            let i = index % bytes.len();
            bytes[i] = byte;
            let _ = dec(&bytes);
        }
    }
}
