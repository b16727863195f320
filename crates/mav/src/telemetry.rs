//! What the caller sees of the vehicle: one snapshot, published on a `watch` channel.

use crate::autopilot::{Autopilot, FlightMode};
use crate::frames::{Enu, Geodetic, Ned};
use serde::Serialize;
use std::time::Instant;

/// Health of the MAVLink link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum LinkHealth {
    /// No autopilot HEARTBEAT heard yet.
    WaitingForHeartbeat,
    /// Heartbeats arriving.
    Connected,
    /// No heartbeat for longer than `heartbeat-timeout`: we are not commanding.
    Lost,
}

/// Where the link is in its connect → arm → take off → offboard → land sequence.
///
/// ```text
///  WaitingForHeartbeat ──HEARTBEAT──▶ Idle ──start()──▶ Arming ──armed──▶ TakingOff
///        ▲                              ▲                                   │ altitude reached
///        │                              │ hold()/land()/rtl() accepted      ▼
///   (any) ──heartbeat timeout──▶ Lost ──HEARTBEAT──▶ Idle     Offboard ◀── EnteringOffboard
///                                                      │  ▲ (streaming; PX4 OFFBOARD / AP GUIDED)
///                                  watchdog or request ▼  │ rejected
///                                                 LeavingOffboard ──accepted──▶ Idle
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Phase {
    /// No vehicle yet.
    WaitingForHeartbeat,
    /// Connected; the autopilot flies (or sits) on its own; we do not stream.
    Idle,
    /// Arming (ArduPilot: setting GUIDED, then arming).
    Arming,
    /// Take-off commanded; climbing.
    TakingOff,
    /// Streaming setpoints; asking for (and waiting to see) OFFBOARD/GUIDED.
    EnteringOffboard,
    /// Our velocity setpoints fly the vehicle.
    Offboard,
    /// Streaming zero velocity while a hold/land/return mode change is acknowledged.
    LeavingOffboard,
    /// Heartbeat lost: not commanding.
    Lost,
}

/// Attitude, radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Attitude {
    /// Roll (right wing down positive).
    pub roll_rad: f64,
    /// Pitch (nose up positive).
    pub pitch_rad: f64,
    /// Yaw in the ENU convention (from east, counter-clockwise).
    pub yaw_enu_rad: f64,
}

/// Battery state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Battery {
    /// Voltage, V.
    pub voltage_v: f64,
    /// Current, A, if reported.
    pub current_a: Option<f64>,
    /// Remaining charge, percent, if reported.
    pub remaining_pct: Option<f64>,
}

/// One snapshot of the vehicle as the link knows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Telemetry {
    /// Link health.
    pub link: LinkHealth,
    /// Sequence phase.
    pub phase: Phase,
    /// Detected autopilot.
    pub autopilot: Option<Autopilot>,
    /// Vehicle system id.
    pub system_id: Option<u8>,
    /// Armed (HEARTBEAT base_mode).
    pub armed: bool,
    /// Flight mode (HEARTBEAT custom_mode).
    pub mode: Option<FlightMode>,
    /// Flight mode as the ground station would name it.
    pub mode_name: String,
    /// Position in the shared world frame (ENU), metres.
    pub position_enu: Option<Enu>,
    /// Velocity in the world frame (ENU), m/s.
    pub velocity_enu: Option<Enu>,
    /// The autopilot's own local position (NED), metres.
    pub position_ned: Option<Ned>,
    /// Last GLOBAL_POSITION_INT fix.
    pub geodetic: Option<Geodetic>,
    /// Height above the autopilot's home, metres.
    pub altitude_above_home_m: Option<f64>,
    /// Attitude.
    pub attitude: Option<Attitude>,
    /// Battery.
    pub battery: Option<Battery>,
    /// When the last vehicle HEARTBEAT arrived.
    #[serde(skip)]
    pub last_heartbeat: Option<Instant>,
}

impl Default for Telemetry {
    fn default() -> Self {
        Telemetry {
            link: LinkHealth::WaitingForHeartbeat,
            phase: Phase::WaitingForHeartbeat,
            autopilot: None,
            system_id: None,
            armed: false,
            mode: None,
            mode_name: String::new(),
            position_enu: None,
            velocity_enu: None,
            position_ned: None,
            geodetic: None,
            altitude_above_home_m: None,
            attitude: None,
            battery: None,
            last_heartbeat: None,
        }
    }
}

/// Link counters: everything ignored, rejected, clamped or retried.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Counters {
    /// Frames that decoded.
    pub frames_ok: u64,
    /// Frames with a wrong CRC.
    pub bad_crc: u64,
    /// Frames with an unknown message id.
    pub unknown_message: u64,
    /// Frames whose payload failed to decode.
    pub parse_error: u64,
    /// Truncated or otherwise malformed frames.
    pub malformed: u64,
    /// Bytes skipped between frames.
    pub garbage_bytes: u64,
    /// Frames from a system other than our vehicle.
    pub other_system: u64,
    /// Frames from another component of our vehicle's system (ignored for telemetry).
    pub other_component: u64,
    /// Setpoints sent.
    pub setpoints_sent: u64,
    /// Setpoints with a NaN/inf velocity, replaced by zero.
    pub setpoints_non_finite: u64,
    /// Setpoints with a NaN/inf yaw, replaced.
    pub yaw_non_finite: u64,
    /// Setpoints whose speed was clamped.
    pub speed_clamped: u64,
    /// Setpoints limited by the minimum altitude.
    pub altitude_limited: u64,
    /// Setpoints limited by the geofence.
    pub fence_limited: u64,
    /// Setpoints zeroed because no position was known.
    pub no_position: u64,
    /// COMMAND_LONGs sent (first sends and resends).
    pub commands_sent: u64,
    /// COMMAND_LONG resends.
    pub command_resends: u64,
    /// Commands rejected or timed out.
    pub command_failures: u64,
    /// Times the watchdog switched to zero velocity.
    pub watchdog_zero: u64,
    /// Times the watchdog performed its action.
    pub watchdog_actions: u64,
    /// Heartbeat losses.
    pub link_losses: u64,
    /// Reconnections after a loss.
    pub reconnects: u64,
    /// Frames we could not send (no peer yet, socket error).
    pub send_failures: u64,
}
