//! `cinedome-operator target mavlink …`: relay a MAVLink tracker carried by the subject
//! (GLOBAL_POSITION_INT) as the swarm's target, with a constant-velocity prediction.
//!
//! Frames: GLOBAL_POSITION_INT gives WGS84 lat/lon (degE7), altitude AMSL (mm) and a
//! ground velocity in NED (cm/s); the world frame is ENU about a configured geodetic
//! origin (the same origin the agents use), converted by `cinedome-mav`'s frames.

use std::future::Future;

use cinedome_coverage::geometry::Vec3;
use cinedome_mav::Geodetic;
use cinedome_mav::address::Address;
use cinedome_mav::codec::Decoder;
use cinedome_mav::frames::enu_from_ned;
use cinedome_mav::mavlink::dialects::ardupilotmega::{GLOBAL_POSITION_INT_DATA, MavMessage};
use cinedome_mav::transport::Transport;
use cinedome_wire::{Keys, SCHEMA_VERSION, Target, TargetSample, encode};
use zenoh::Session;

use crate::error::{OperatorError, Result};
use crate::holder::reply;
use crate::net;
use crate::parse;
use crate::runner::TargetOptions;

/// Parse and validate a geodetic origin `LAT,LON,ALT` (degrees, degrees, metres AMSL).
pub fn origin(text: &str) -> Result<Geodetic> {
    let p = parse::point("origin", text)?;
    if !(-90.0..=90.0).contains(&p.x) {
        return Err(OperatorError::invalid(
            "origin",
            format!("latitude {} is outside [-90, 90]", p.x),
        ));
    }
    if !(-180.0..=180.0).contains(&p.y) {
        return Err(OperatorError::invalid(
            "origin",
            format!("longitude {} is outside [-180, 180]", p.y),
        ));
    }
    Ok(Geodetic { lat_deg: p.x, lon_deg: p.y, alt_m: p.z })
}

/// Parse and validate a MAVLink connection string (`udpin:127.0.0.1:14550`, …).
pub fn connection(text: &str) -> Result<Address> {
    Address::parse(text).map_err(|e| OperatorError::invalid("connection", e.to_string()))
}

/// The target message for one fix, stamped `stamp`, predicted at constant velocity.
pub fn target_from_fix(
    fix: &GLOBAL_POSITION_INT_DATA,
    origin: &Geodetic,
    opts: &TargetOptions,
    stamp: f64,
) -> Target {
    let position =
        Vec3::from(Geodetic::from_mavlink(fix.lat, fix.lon, fix.alt).enu_relative_to(origin));
    let ned = [f64::from(fix.vx) / 100.0, f64::from(fix.vy) / 100.0, f64::from(fix.vz) / 100.0];
    let velocity = Vec3::from(enu_from_ned(ned));
    let n = (opts.horizon / opts.step).round().max(1.0) as usize;
    let prediction = (1..=n)
        .map(|k| {
            let dt = opts.step * k as f64;
            TargetSample { t: stamp + dt, position: position + velocity * dt, velocity }
        })
        .collect();
    Target { schema: SCHEMA_VERSION, stamp, position, velocity, radius: opts.radius, prediction }
}

/// Relay fixes from `address` (of system `sysid` only, if given) until `stop`; returns
/// the number of targets published.
pub async fn run(
    session: &Session,
    keys: &Keys,
    address: &Address,
    origin: &Geodetic,
    sysid: Option<u8>,
    opts: &TargetOptions,
    stop: impl Future<Output = ()>,
) -> Result<u64> {
    opts.validate()?;
    let mut transport = Transport::open(address)
        .await
        .map_err(|e| OperatorError::invalid("connection", format!("{address}: {e}")))?;
    let mut decoder = Decoder::new(transport.framing());
    let key = keys.target();
    let queryable = session.declare_queryable(&key).await.map_err(OperatorError::zenoh)?;
    let mut latest: Option<Target> = None;
    let mut count = 0u64;
    let mut buf = vec![0u8; 4096];
    tracing::info!(%address, "relaying GLOBAL_POSITION_INT as the target");
    tokio::pin!(stop);
    loop {
        tokio::select! {
            () = &mut stop => break,
            r = transport.recv(&mut buf) => {
                let (n, _) = r.map_err(|e| OperatorError::invalid("connection", format!("{address}: {e}")))?;
                if n == 0 {
                    tracing::warn!(%address, "tracker link closed");
                    break;
                }
                for frame in decoder.push(&buf[..n]) {
                    if sysid.is_some_and(|s| u32::from(s) != frame.header.system_id) {
                        continue;
                    }
                    if let MavMessage::GLOBAL_POSITION_INT(fix) = frame.message {
                        let msg = target_from_fix(&fix, origin, opts, net::now());
                        net::put(session, &key, &msg).await?;
                        latest = Some(msg);
                        count += 1;
                    }
                }
            }
            Ok(q) = queryable.recv_async() => {
                reply(&q, &key, latest.as_ref().map(encode)).await;
            }
        }
    }
    Ok(count)
}

#[cfg(test)]
mod tests {
    use super::*;
    use cinedome_wire::WireMessage;

    #[test]
    fn fix_becomes_an_enu_target() {
        let o = origin("47.397742,8.545594,488.0").unwrap();
        let at = o.offset_by_enu([30.0, -20.0, 5.0]);
        let fix = GLOBAL_POSITION_INT_DATA {
            time_boot_ms: 0,
            lat: (at.lat_deg * 1e7).round() as i32,
            lon: (at.lon_deg * 1e7).round() as i32,
            alt: (at.alt_m * 1e3).round() as i32,
            relative_alt: 5000,
            vx: 100,  // 1 m/s north
            vy: -200, // 2 m/s west
            vz: -50,  // 0.5 m/s up
            hdg: 0,
        };
        let t = target_from_fix(&fix, &o, &TargetOptions::default(), 10.0);
        t.validate().unwrap();
        assert!((t.position - Vec3::new(30.0, -20.0, 5.0)).norm() < 0.05, "{:?}", t.position);
        assert!((t.velocity - Vec3::new(-2.0, 1.0, 0.5)).norm() < 1e-12);
        assert_eq!(t.prediction.len(), 10);
        assert!((t.prediction[9].position - (t.position + t.velocity * 2.0)).norm() < 1e-9);
    }

    #[test]
    fn bad_origin_and_connection_are_named() {
        assert!(origin("91,0,0").unwrap_err().to_string().contains("latitude"));
        assert!(origin("0,200,0").unwrap_err().to_string().contains("longitude"));
        assert!(origin("0,0").unwrap_err().to_string().contains("origin"));
        assert!(connection("carrier-pigeon:1").unwrap_err().to_string().contains("connection"));
        assert!(connection("udpin:127.0.0.1:14550").is_ok());
    }
}
