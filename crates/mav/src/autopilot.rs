//! Autopilot flavours and their flight modes, as carried in HEARTBEAT.custom_mode.
//!
//! PX4 packs its mode as `custom_mode = sub_mode << 24 | main_mode << 16` (see PX4's
//! `px4_custom_mode.h`); ArduPilot Copter puts its mode number in `custom_mode` directly.
//! Both are set with MAV_CMD_DO_SET_MODE, param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
//! param2 = main mode (PX4) or mode number (ArduPilot), param3 = PX4 sub mode.

use serde::Serialize;
use std::fmt;

/// Which autopilot firmware is on the other end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Autopilot {
    /// PX4: offboard control through OFFBOARD mode.
    Px4,
    /// ArduPilot (Copter): offboard control through GUIDED mode.
    ArduPilot,
}

/// PX4 main modes (`PX4_CUSTOM_MAIN_MODE_*`).
pub mod px4_main {
    /// Manual.
    pub const MANUAL: u8 = 1;
    /// Altitude control.
    pub const ALTCTL: u8 = 2;
    /// Position control.
    pub const POSCTL: u8 = 3;
    /// Auto (sub modes below).
    pub const AUTO: u8 = 4;
    /// Acro.
    pub const ACRO: u8 = 5;
    /// Offboard.
    pub const OFFBOARD: u8 = 6;
    /// Stabilized.
    pub const STABILIZED: u8 = 7;
}

/// PX4 AUTO sub modes (`PX4_CUSTOM_SUB_MODE_AUTO_*`).
pub mod px4_auto {
    /// Ready.
    pub const READY: u8 = 1;
    /// Take-off.
    pub const TAKEOFF: u8 = 2;
    /// Loiter (hold).
    pub const LOITER: u8 = 3;
    /// Mission.
    pub const MISSION: u8 = 4;
    /// Return to launch.
    pub const RTL: u8 = 5;
    /// Land.
    pub const LAND: u8 = 6;
}

/// ArduPilot Copter mode numbers used here.
pub mod apm_copter {
    /// Stabilize.
    pub const STABILIZE: u32 = 0;
    /// Guided: accepts SET_POSITION_TARGET_LOCAL_NED.
    pub const GUIDED: u32 = 4;
    /// Loiter (hold).
    pub const LOITER: u32 = 5;
    /// Return to launch.
    pub const RTL: u32 = 6;
    /// Land.
    pub const LAND: u32 = 9;
    /// Brake.
    pub const BRAKE: u32 = 17;
}

/// The flight modes the link cares about, independent of the firmware.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum FlightMode {
    /// PX4 OFFBOARD or ArduPilot GUIDED: our setpoints fly the vehicle.
    Offboard,
    /// Taking off under the autopilot's own control.
    Takeoff,
    /// Holding position (PX4 AUTO.LOITER, ArduPilot LOITER/BRAKE).
    Hold,
    /// Landing.
    Land,
    /// Returning to launch.
    ReturnToLaunch,
    /// Position control (PX4 POSCTL): a pilot mode; without sticks it holds.
    Position,
    /// Any other mode, by its raw `custom_mode`.
    Other(u32),
}

impl fmt::Display for FlightMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FlightMode::Offboard => write!(f, "OFFBOARD/GUIDED"),
            FlightMode::Takeoff => write!(f, "TAKEOFF"),
            FlightMode::Hold => write!(f, "HOLD"),
            FlightMode::Land => write!(f, "LAND"),
            FlightMode::ReturnToLaunch => write!(f, "RTL"),
            FlightMode::Position => write!(f, "POSCTL"),
            FlightMode::Other(raw) => write!(f, "custom_mode {raw:#010x}"),
        }
    }
}

/// PX4 custom_mode word from main and sub mode.
pub fn px4_custom_mode(main: u8, sub: u8) -> u32 {
    (u32::from(sub) << 24) | (u32::from(main) << 16)
}

/// PX4 main and sub mode from a custom_mode word.
pub fn px4_split(custom_mode: u32) -> (u8, u8) {
    (((custom_mode >> 16) & 0xff) as u8, ((custom_mode >> 24) & 0xff) as u8)
}

/// PX4 mode name as QGroundControl shows it, e.g. "AUTO.LOITER".
pub fn px4_mode_name(custom_mode: u32) -> String {
    let (main, sub) = px4_split(custom_mode);
    let main_name = match main {
        px4_main::MANUAL => "MANUAL",
        px4_main::ALTCTL => "ALTCTL",
        px4_main::POSCTL => "POSCTL",
        px4_main::AUTO => "AUTO",
        px4_main::ACRO => "ACRO",
        px4_main::OFFBOARD => "OFFBOARD",
        px4_main::STABILIZED => "STABILIZED",
        _ => return format!("PX4 main mode {main}"),
    };
    if main != px4_main::AUTO {
        return main_name.to_owned();
    }
    let sub_name = match sub {
        px4_auto::READY => "READY",
        px4_auto::TAKEOFF => "TAKEOFF",
        px4_auto::LOITER => "LOITER",
        px4_auto::MISSION => "MISSION",
        px4_auto::RTL => "RTL",
        px4_auto::LAND => "LAND",
        _ => return format!("AUTO sub mode {sub}"),
    };
    format!("AUTO.{sub_name}")
}

impl Autopilot {
    /// Classify a HEARTBEAT.custom_mode.
    pub fn flight_mode(self, custom_mode: u32) -> FlightMode {
        match self {
            Autopilot::Px4 => match px4_split(custom_mode) {
                (px4_main::OFFBOARD, _) => FlightMode::Offboard,
                (px4_main::POSCTL, _) => FlightMode::Position,
                (px4_main::AUTO, px4_auto::TAKEOFF) => FlightMode::Takeoff,
                (px4_main::AUTO, px4_auto::LOITER) => FlightMode::Hold,
                (px4_main::AUTO, px4_auto::LAND) => FlightMode::Land,
                (px4_main::AUTO, px4_auto::RTL) => FlightMode::ReturnToLaunch,
                _ => FlightMode::Other(custom_mode),
            },
            Autopilot::ArduPilot => match custom_mode {
                apm_copter::GUIDED => FlightMode::Offboard,
                apm_copter::LOITER | apm_copter::BRAKE => FlightMode::Hold,
                apm_copter::LAND => FlightMode::Land,
                apm_copter::RTL => FlightMode::ReturnToLaunch,
                other => FlightMode::Other(other),
            },
        }
    }

    /// Human-readable mode name for logs.
    pub fn mode_name(self, custom_mode: u32) -> String {
        match self {
            Autopilot::Px4 => px4_mode_name(custom_mode),
            Autopilot::ArduPilot => match custom_mode {
                apm_copter::STABILIZE => "STABILIZE".to_owned(),
                apm_copter::GUIDED => "GUIDED".to_owned(),
                apm_copter::LOITER => "LOITER".to_owned(),
                apm_copter::RTL => "RTL".to_owned(),
                apm_copter::LAND => "LAND".to_owned(),
                apm_copter::BRAKE => "BRAKE".to_owned(),
                other => format!("Copter mode {other}"),
            },
        }
    }

    /// DO_SET_MODE params 2 and 3 for a mode we command, or None if we never command it.
    pub fn set_mode_params(self, mode: FlightMode) -> Option<(f32, f32)> {
        match self {
            Autopilot::Px4 => {
                let (main, sub) = match mode {
                    FlightMode::Offboard => (px4_main::OFFBOARD, 0),
                    FlightMode::Hold => (px4_main::AUTO, px4_auto::LOITER),
                    FlightMode::Land => (px4_main::AUTO, px4_auto::LAND),
                    FlightMode::ReturnToLaunch => (px4_main::AUTO, px4_auto::RTL),
                    FlightMode::Takeoff => (px4_main::AUTO, px4_auto::TAKEOFF),
                    FlightMode::Position => (px4_main::POSCTL, 0),
                    FlightMode::Other(_) => return None,
                };
                Some((f32::from(main), f32::from(sub)))
            }
            Autopilot::ArduPilot => {
                let number = match mode {
                    FlightMode::Offboard => apm_copter::GUIDED,
                    FlightMode::Hold => apm_copter::LOITER,
                    FlightMode::Land => apm_copter::LAND,
                    FlightMode::ReturnToLaunch => apm_copter::RTL,
                    _ => return None,
                };
                Some((number as f32, 0.0))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn px4_mode_words_match_px4() {
        // Values as QGroundControl and pymavlink's mode_mapping_px4 decode them.
        assert_eq!(px4_custom_mode(px4_main::OFFBOARD, 0), 0x0006_0000);
        assert_eq!(px4_custom_mode(px4_main::AUTO, px4_auto::LOITER), 0x0304_0000);
        assert_eq!(px4_mode_name(0x0304_0000), "AUTO.LOITER");
        assert_eq!(px4_mode_name(0x0003_0000), "POSCTL");
        assert_eq!(Autopilot::Px4.flight_mode(0x0604_0000), FlightMode::Land);
        assert_eq!(Autopilot::Px4.flight_mode(0x0006_0000), FlightMode::Offboard);
    }

    #[test]
    fn ardupilot_modes() {
        assert_eq!(Autopilot::ArduPilot.flight_mode(4), FlightMode::Offboard);
        assert_eq!(Autopilot::ArduPilot.set_mode_params(FlightMode::Land), Some((9.0, 0.0)));
        assert_eq!(Autopilot::ArduPilot.set_mode_params(FlightMode::Takeoff), None);
    }
}
