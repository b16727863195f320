//! Every shipped scenario (`configs/scenarios/*.toml`) loads and validates, and the paper's
//! cases carry the paper's parameters.

use std::f64::consts::PI;
use std::path::PathBuf;

use cinedome_sim::dynamics::DynamicsConfig;
use cinedome_sim::scenario::{SPEED_LIMIT, Scenario};
use cinedome_sim::subject::SubjectMotion;

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/scenarios")
}

fn load(name: &str) -> Scenario {
    Scenario::load(&dir().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn every_shipped_scenario_loads() {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(s.control.max_speed <= SPEED_LIMIT);
            assert_eq!(
                path.file_stem().unwrap().to_str().unwrap(),
                s.name,
                "file name and scenario name agree"
            );
            names.push(s.name);
        }
    }
    for expected in [
        "paper-4-static",
        "paper-4-moving",
        "paper-30-circle",
        "scale-1000",
        "scale-10000",
        "pulsing-hotspots",
    ] {
        assert!(names.iter().any(|n| n == expected), "{expected} is shipped");
    }
}

fn assert_paper_density(s: &Scenario) {
    let h = &s.density.hotspots;
    assert_eq!(h.len(), 1);
    assert!((h[0].polar - PI / 4.0).abs() < 1e-12 && (h[0].azimuth + PI / 4.0).abs() < 1e-12);
    assert!(h[0].polar_rate.abs() < 1e-15 && (h[0].azimuth_rate + PI / 10.0).abs() < 1e-12);
    assert!((h[0].sigma - 2.2).abs() < 1e-12 && (h[0].amplitude - 10.0).abs() < 1e-12);
    assert!(h[0].a.abs() < 1e-15 && s.density.floor.abs() < 1e-15);
}

#[test]
fn the_paper_cases_have_the_paper_parameters() {
    for name in ["paper-4-static.toml", "paper-4-moving.toml"] {
        let s = load(name);
        assert_eq!(s.swarm.n, 4);
        assert!((s.dome.radius - 5.0).abs() < 1e-12);
        assert_paper_density(&s);
        assert!(matches!(s.dynamics, DynamicsConfig::Multicopter(_)), "PX4 SITL stand-in");
    }
    assert!(matches!(load("paper-4-static.toml").subject, SubjectMotion::Static { .. }));
    assert!(load("paper-4-moving.toml").subject.max_speed() > 0.0);

    let s = load("paper-30-circle.toml");
    assert_eq!(s.swarm.n, 30);
    assert!((s.dome.radius - 8.0).abs() < 1e-12);
    assert_paper_density(&s);
    assert!(matches!(s.dynamics, DynamicsConfig::SingleIntegrator { .. }));
    let SubjectMotion::Circle { radius, frequency, .. } = s.subject else {
        panic!("the 30-UAV subject moves on a circle");
    };
    assert!((radius - 10.0).abs() < 1e-12 && (frequency - 0.033).abs() < 1e-12);

    assert_eq!(load("scale-1000.toml").swarm.n, 1000);
    assert_eq!(load("scale-10000.toml").swarm.n, 10_000);
    let p = load("pulsing-hotspots.toml");
    assert!(p.density.hotspots.len() >= 2);
    assert!(p.density.hotspots.iter().all(|h| h.a > 0.0 && h.f > 0.0));
    assert!(p.subject.max_speed() > 0.0);
}
