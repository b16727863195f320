//! Every shipped vehicle config parses and validates.

use cinedome_mav::{FleetLayout, VehicleConfig};
use std::path::PathBuf;

fn configs_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs")
}

#[test]
fn shipped_sitl_layouts_parse() {
    let dir = configs_dir().join("sitl");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("configs/sitl exists") {
        let path = entry.expect("dir entry").path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).expect("readable");
        let layout =
            FleetLayout::from_toml(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(layout.vehicles.len(), 4, "{}: instances 0..3", path.display());
        for (i, v) in layout.vehicles.iter().enumerate() {
            assert!(
                v.connection.ends_with(&format!(":{}", 14540 + i)),
                "{}: instance {i} on 14540+{i}",
                path.display()
            );
            assert_eq!(v.system_id, Some(i as u8 + 1));
        }
        n += 1;
    }
    assert!(n >= 2, "expected the PX4 SITL and cinedome-sim layouts, found {n}");
}

#[test]
fn shipped_vehicle_config_parses() {
    let text =
        std::fs::read_to_string(configs_dir().join("vehicle.toml")).expect("configs/vehicle.toml");
    let cfg =
        VehicleConfig::from_toml(&text).unwrap_or_else(|e| panic!("configs/vehicle.toml: {e}"));
    assert_eq!(
        cfg,
        VehicleConfig { limits: cfg.limits, ..VehicleConfig::default() },
        "documents the defaults"
    );
    assert!(cfg.limits.geofence.is_some());
}
