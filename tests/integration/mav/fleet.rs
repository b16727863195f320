//! Several simulated vehicles on consecutive ports, as `cinedome-sim vehicles` lays them
//! out: distinct system ids, and positions that agree in the shared world frame whether
//! they come from per-vehicle offsets or from a geodetic origin.

use super::{agent_config, sim_config, telemetry_until};
use cinedome_mav::frames::Geodetic;
use cinedome_mav::{Vehicle, VehicleHandle, WorldConfig};
use cinedome_sitl::{FleetConfig, spawn_fleet};
use tokio_util::sync::CancellationToken;

const N: u16 = 3;
const SPACING: f64 = 4.0;

/// Agents on N consecutive free loopback ports (retrying if one is taken).
async fn agents(shutdown: &CancellationToken, home: Geodetic) -> (u16, Vec<VehicleHandle>) {
    for _ in 0..20 {
        let probe = std::net::UdpSocket::bind("127.0.0.1:0").expect("probe socket");
        let base = probe.local_addr().expect("address").port();
        drop(probe);
        if u32::from(base) + u32::from(N) > 65_535 {
            continue;
        }
        let mut handles = Vec::new();
        for i in 0..N {
            let mut cfg = agent_config();
            cfg.connection = format!("udpin:127.0.0.1:{}", base + i);
            cfg.system_id = Some(i as u8 + 1);
            // The last vehicle uses the geodetic origin, the others their spawn offsets.
            cfg.world = if i + 1 == N {
                WorldConfig::Origin(home)
            } else {
                WorldConfig::OffsetEnu([f64::from(i) * SPACING, 0.0, 0.0])
            };
            match Vehicle::connect(cfg, shutdown.clone()).await {
                Ok(h) => handles.push(h),
                Err(_) => break,
            }
        }
        if handles.len() == usize::from(N) {
            return (base, handles);
        }
    }
    panic!("no {N} consecutive free loopback ports found");
}

#[tokio::test]
async fn a_fleet_on_consecutive_ports_with_distinct_ids_in_one_world_frame() {
    let shutdown = CancellationToken::new();
    let home = Geodetic { lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0 };
    let (base, agents) = agents(&shutdown, home).await;
    let fleet =
        FleetConfig { n: N as u8, base_port: base, home, spacing: SPACING, template: sim_config() };
    let sims = spawn_fleet(&fleet, &shutdown).await.expect("fleet starts");
    assert_eq!(sims.iter().map(|s| s.system_id).collect::<Vec<_>>(), vec![1, 2, 3]);
    for (i, agent) in agents.iter().enumerate() {
        let mut rx = agent.telemetry();
        let t =
            telemetry_until(&mut rx, 3.0, "vehicle position", |t| t.position_enu.is_some()).await;
        assert_eq!(t.system_id, Some(i as u8 + 1), "vehicle {i} on base+{i}");
        let p = t.position_enu.expect("position");
        let expected_east = i as f64 * SPACING;
        assert!(
            (p[0] - expected_east).abs() < 0.05 && p[1].abs() < 0.05 && p[2].abs() < 0.05,
            "vehicle {i}: {p:?}"
        );
        assert_eq!(agent.counters().other_system, 0, "each port carries one vehicle");
    }
    shutdown.cancel();
}
