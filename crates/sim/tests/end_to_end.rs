//! End to end with the real coverage math: short runs of small scenarios that write their
//! files into a temp dir, every law, determinism, and the expected qualitative behaviour.

use std::path::PathBuf;

use cinedome_sim::compare::{Overrides, compare, run_one};
use cinedome_sim::coverage_law::CoverageController;
use cinedome_sim::law::LawChoice;
use cinedome_sim::runner::run;
use cinedome_sim::scenario::Scenario;

const SMALL: &str = r#"
    name = "e2e"
    duration = 1.0
    dt = 0.05
    [dome]
    radius = 5.0
    [subject]
    motion = "circle"
    center = [0.0, 0.0, 0.0]
    radius = 4.0
    frequency = 0.05
    [density]
    floor = 0.05
    [[density.hotspots]]
    polar = 0.785
    azimuth = -0.785
    azimuth-rate = -0.314
    sigma = 2.2
    amplitude = 10.0
    [swarm]
    n = 6
    seed = 11
    init = { kind = "random-cap", polar-min = 0.2, polar-max = 1.3 }
    [control]
    law = "tvd-d1"
    kappa = 2.0
    kappa-n = 5.0
    max-speed = 8.0
    saturation = "priority"
    [quadrature]
    rel-tol = 1e-6
    max-depth = 6
"#;

fn small() -> Scenario {
    Scenario::from_toml(SMALL).expect("the test scenario is valid")
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cinedome-sim-e2e-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn a_short_run_writes_every_file_and_the_summary_keys() {
    let s = small();
    let dir = temp_dir("run");
    let mut calls = 0;
    let (summary, files) =
        run_one(&s, &mut CoverageController::boxed, &dir, &mut |_, _| calls += 1).unwrap();
    assert_eq!(calls, s.steps());
    for name in [
        "metrics.csv",
        "summary.json",
        "fig3-metrics.svg",
        "fig3-metrics.png",
        "fig4-trajectories.svg",
        "fig4-trajectories.png",
        "fig4-snapshot.svg",
        "fig4-snapshot.png",
    ] {
        let path = dir.join(name);
        assert!(files.contains(&path), "{name} listed");
        assert!(std::fs::metadata(&path).unwrap().len() > 200, "{name} is not empty");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for key in [
        "law",
        "n",
        "steps",
        "wall_s",
        "mean_es_per_uav",
        "mean_ecvt_per_uav",
        "min_separation",
        "max_speed_commanded",
    ] {
        assert!(json.get(key).is_some(), "summary.json has {key}");
    }
    assert_eq!(json["law"], "tvd-d1");
    assert_eq!(json["n"], 6);
    assert_eq!(json["steps"], 20);
    assert!(summary.max_speed_commanded <= 8.0 + 1e-9);
    assert!(summary.mean_ecvt_per_uav.is_finite() && summary.mean_ecvt_per_uav > 0.0);
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 21);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_law_runs_and_stays_within_the_speed_limit() {
    let s = Overrides { duration: Some(0.3), ..Default::default() }.apply(&small()).unwrap();
    let dir = temp_dir("compare");
    let cmp = compare(&s, &LawChoice::ALL, &mut CoverageController::boxed, &dir, &mut |_, _, _| {})
        .unwrap();
    assert_eq!(cmp.runs.len(), LawChoice::ALL.len());
    for r in &cmp.runs {
        assert!(r.max_speed_commanded <= 8.0 + 1e-9, "{}: {}", r.law, r.max_speed_commanded);
        assert!(r.mean_es_per_uav.is_finite() && r.mean_ecvt_per_uav.is_finite(), "{}", r.law);
    }
    assert!(dir.join("fig3-compare.png").exists() && dir.join("compare.md").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn runs_are_deterministic_for_a_seed() {
    let s = small();
    let a = run(&s, &mut CoverageController::new(&s).unwrap(), &mut |_, _| {}).unwrap();
    let b = run(&s, &mut CoverageController::new(&s).unwrap(), &mut |_, _| {}).unwrap();
    assert_eq!(a.final_positions, b.final_positions);
    let e =
        |r: &cinedome_sim::runner::RunResult| r.samples.iter().map(|x| x.e_cvt).collect::<Vec<_>>();
    assert_eq!(e(&a), e(&b));
    let other = Overrides { seed: Some(12), ..Default::default() }.apply(&s).unwrap();
    let c = run(&other, &mut CoverageController::new(&other).unwrap(), &mut |_, _| {}).unwrap();
    assert_ne!(a.final_positions, c.final_positions);
}

#[test]
fn lloyd_drives_a_static_swarm_toward_a_cvt() {
    let mut s = small();
    s.subject = cinedome_sim::subject::SubjectMotion::Static { position: [0.0; 3] };
    s.density.hotspots.clear();
    s.density.floor = 1.0;
    s.control.law = LawChoice::Lloyd;
    s.duration = 2.0;
    let r = run(&s, &mut CoverageController::new(&s).unwrap(), &mut |_, _| {}).unwrap();
    let (first, last) = (r.samples[0], *r.samples.last().unwrap());
    assert!(last.e_cvt < 0.3 * first.e_cvt, "{} → {}", first.e_cvt, last.e_cvt);
    assert!(last.h < first.h, "H decreases: {} → {}", first.h, last.h);
}

#[test]
fn tvd_d1_leaves_the_surface_more_than_its_tangent_variant() {
    let s = small();
    let es = |law| {
        let mut s = s.clone();
        s.control.law = law;
        let r = run(&s, &mut CoverageController::new(&s).unwrap(), &mut |_, _| {}).unwrap();
        r.samples.iter().map(|x| x.e_s).sum::<f64>()
    };
    let (d1, tangent) = (es(LawChoice::TvdD1), es(LawChoice::TvdD1Tangent));
    assert!(d1 > 2.0 * tangent, "D1 {d1} vs tangent {tangent}");
}
