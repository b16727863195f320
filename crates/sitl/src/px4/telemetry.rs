//! Telemetry streams of the simulated vehicle, each at its own rate.

use super::Px4Sim;
use cinedome_mav::autopilot::{px4_main, px4_split};
use cinedome_mav::frames::enu_from_ned;
use cinedome_mav::mavlink::dialects::ardupilotmega::{
    ATTITUDE_DATA, BATTERY_STATUS_DATA, GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA,
    LOCAL_POSITION_NED_DATA, MavAutopilot, MavBatteryFunction, MavBatteryType, MavMessage,
    MavModeFlag, MavState, MavSysStatusSensor, MavType, SYS_STATUS_DATA,
};
use std::time::Duration;

const CAPACITY_MAH: f64 = 5000.0;

impl Px4Sim {
    /// Every telemetry message due at time `t` (advance with [`Px4Sim::step`] first).
    pub fn poll_telemetry(&mut self, t: Duration) -> Vec<MavMessage> {
        self.step(t);
        let r = self.cfg.rates;
        let periods = [r.heartbeat, r.local_position, r.attitude, r.global_position, r.battery];
        let mut out = Vec::new();
        for (stream, hz) in periods.iter().enumerate() {
            if t < self.next_due[stream] {
                continue;
            }
            let period = Duration::from_secs_f64(1.0 / hz);
            // Keep the cadence without bursts after a stall.
            self.next_due[stream] = (self.next_due[stream] + period).max(t);
            match stream {
                0 => out.push(self.heartbeat()),
                1 => out.push(self.local_position()),
                2 => out.push(self.attitude()),
                3 => out.push(self.global_position()),
                _ => {
                    out.push(self.sys_status());
                    out.push(self.battery_status());
                }
            }
        }
        out
    }

    fn time_boot_ms(&self) -> u32 {
        self.now.as_millis() as u32
    }

    /// HEARTBEAT as PX4 sends it.
    pub fn heartbeat(&self) -> MavMessage {
        let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if self.armed {
            base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        let (main, _) = px4_split(self.custom_mode);
        if matches!(main, px4_main::AUTO | px4_main::OFFBOARD) {
            base_mode |=
                MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
        }
        base_mode |= MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: self.custom_mode,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode,
            system_status: if self.armed {
                MavState::MAV_STATE_ACTIVE
            } else {
                MavState::MAV_STATE_STANDBY
            },
            mavlink_version: 3,
        })
    }

    fn local_position(&self) -> MavMessage {
        let p = self.body.position_ned;
        let v = self.body.velocity_ned;
        MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: self.time_boot_ms(),
            x: p[0] as f32,
            y: p[1] as f32,
            z: p[2] as f32,
            vx: v[0] as f32,
            vy: v[1] as f32,
            vz: v[2] as f32,
        })
    }

    fn attitude(&self) -> MavMessage {
        let (roll, pitch) = self.body.roll_pitch();
        MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: self.time_boot_ms(),
            roll: roll as f32,
            pitch: pitch as f32,
            yaw: self.body.yaw_ned_rad as f32,
            rollspeed: 0.0,
            pitchspeed: 0.0,
            yawspeed: self.body.yaw_rate as f32,
        })
    }

    fn global_position(&self) -> MavMessage {
        let fix = self.cfg.home.offset_by_enu(enu_from_ned(self.body.position_ned));
        let v = self.body.velocity_ned;
        let hdg = self.body.yaw_ned_rad.to_degrees().rem_euclid(360.0);
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: self.time_boot_ms(),
            lat: (fix.lat_deg * 1e7).round() as i32,
            lon: (fix.lon_deg * 1e7).round() as i32,
            alt: (fix.alt_m * 1e3).round() as i32,
            relative_alt: (self.body.altitude() * 1e3).round() as i32,
            vx: (v[0] * 100.0).round() as i16,
            vy: (v[1] * 100.0).round() as i16,
            vz: (v[2] * 100.0).round() as i16,
            hdg: ((hdg * 100.0).round() as u16) % 36000,
        })
    }

    fn battery(&self) -> (f64, f64, i8) {
        let remaining = (1.0 - self.used_mah / CAPACITY_MAH).clamp(0.0, 1.0);
        let voltage = 14.0 + 2.8 * remaining;
        let current = if self.armed { if self.body.on_ground() { 3.0 } else { 15.0 } } else { 0.5 };
        (voltage, current, (remaining * 100.0).round() as i8)
    }

    fn sys_status(&self) -> MavMessage {
        let (voltage, current, remaining) = self.battery();
        MavMessage::SYS_STATUS(SYS_STATUS_DATA {
            onboard_control_sensors_present: MavSysStatusSensor::empty(),
            onboard_control_sensors_enabled: MavSysStatusSensor::empty(),
            onboard_control_sensors_health: MavSysStatusSensor::empty(),
            load: 250,
            voltage_battery: (voltage * 1e3).round() as u16,
            current_battery: (current * 100.0).round() as i16,
            drop_rate_comm: 0,
            errors_comm: 0,
            errors_count1: 0,
            errors_count2: 0,
            errors_count3: 0,
            errors_count4: 0,
            battery_remaining: remaining,
        })
    }

    fn battery_status(&self) -> MavMessage {
        let (voltage, current, remaining) = self.battery();
        let mut voltages = [u16::MAX; 10];
        voltages[0] = (voltage * 1e3).round() as u16;
        MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
            current_consumed: self.used_mah.round() as i32,
            energy_consumed: -1,
            temperature: i16::MAX,
            voltages,
            current_battery: (current * 100.0).round() as i16,
            id: 0,
            battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
            mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
            battery_remaining: remaining,
        })
    }
}
