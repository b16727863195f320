//! Invariants: the cells partition the dome, every site is in its own cell, the
//! neighbour relation is symmetric, the grid path equals brute force, and c_i − p_i and
//! ∂c_i/∂t are tangent at p_i (Lemma 2, Corollary 2).

#![allow(clippy::unwrap_used)]

mod common;

use std::f64::consts::PI;

use cinedome_coverage::density::{DensityField, Hotspot};
use cinedome_coverage::geometry::{Hemisphere, Spherical, Vec3};
use cinedome_coverage::integrals::Derivatives;
use cinedome_coverage::laws::{Law, agent_tangential, tracking_term};
use cinedome_coverage::quadrature::QuadratureConfig;
use cinedome_coverage::swarm::SwarmEvaluator;
use common::*;

fn clustered(dome: &Hemisphere, n: usize) -> Vec<Vec3> {
    // half the swarm packed near one point, the rest spread: exercises growing radii
    let mut xs = random_swarm(dome, n / 2, 99, 0.1);
    for k in 0..n - n / 2 {
        let a = k as f64 * 2.399963; // golden angle spiral in a 0.2 rad cap
        let rho = 0.2 * ((k as f64 + 0.5) / (n - n / 2) as f64).sqrt();
        xs.push(
            dome.point_at(Spherical { polar: 0.9 + rho * a.cos(), azimuth: 0.4 + rho * a.sin() }),
        );
    }
    xs
}

#[test]
fn cells_partition_the_dome_and_match_brute_force() {
    let d = dome();
    for xs in [random_swarm(&d, 7, 1, 0.3), random_swarm(&d, 300, 2, 0.0), clustered(&d, 400)] {
        let mut sw = SwarmEvaluator::new(QuadratureConfig::default());
        let cells = sw.cells(&d, &xs).unwrap();
        let total: f64 = cells.iter().map(|c| c.area(&d)).sum();
        let want = 2.0 * PI * d.radius * d.radius;
        assert!((total - want).abs() < 1e-9 * want, "areas sum to {total}, want {want}");
        for (i, c) in cells.iter().enumerate() {
            assert!(c.contains(c.site()), "agent {i} outside its own cell");
            for j in c.neighbour_ids() {
                assert!(
                    cells[j as usize].neighbour_ids().contains(&(i as u32)),
                    "{i} lists {j} as a neighbour but not the reverse"
                );
            }
        }
        // the grid path finds exactly the brute-force cells
        for i in (0..xs.len()).step_by(17) {
            let brute = cell_of(&d, &xs, i);
            assert_eq!(brute.neighbour_ids(), cells[i].neighbour_ids(), "agent {i}");
            assert!((brute.area(&d) - cells[i].area(&d)).abs() < 1e-12 * want);
        }
        // a second evaluation reuses last radii and must give the same cells
        let again = sw.cells(&d, &xs).unwrap();
        assert_eq!(again, cells);
    }
}

#[test]
fn centroid_offset_and_its_rate_are_tangent() {
    let d = dome();
    let density = smooth_density();
    let xs = random_swarm(&d, 40, 5, 0.2);
    let mut sw = SwarmEvaluator::new(QuadratureConfig::default());
    let eval = sw.evaluate(&d, &xs, &density, 2.0, Derivatives::Full).unwrap();
    for c in &eval.integrals {
        let u = c.normal;
        let off = c.centroid_offset();
        assert!(
            off.dot(&u).abs() <= 1e-12 * (1.0 + off.norm()) * d.radius,
            "Lemma 2: {}",
            off.dot(&u)
        );
        assert!(c.dc_dt.dot(&u).abs() <= 1e-12 * (1.0 + c.dc_dt.norm()), "Corollary 2");
        // σ_i / m_i = c_i for a healthy cell
        assert!(!c.degenerate);
        assert!((c.sigma / c.mass - c.centroid).norm() < 1e-9 * d.radius);
        // the radial row of ∂c_i/∂p_i is −u_i (c_i − p_i)ᵀ / r
        let radial_row = u.transpose() * c.dc_dp_self;
        let want = -off.transpose() / d.radius;
        assert!((radial_row - want).norm() < 1e-8, "{radial_row:?} vs {want:?}");
    }
}

#[test]
fn one_hop_agent_law_matches_the_swarm_law() {
    let d = dome();
    let density = smooth_density();
    let xs = random_swarm(&d, 25, 8, 0.0);
    let mut sw = SwarmEvaluator::new(QuadratureConfig::default());
    let eval = sw.evaluate(&d, &xs, &density, 0.5, Derivatives::Full).unwrap();
    let w: Vec<Vec3> = eval.integrals.iter().map(|c| tracking_term(c, 0.8)).collect();
    for law in [Law::Lloyd, Law::TvdD0, Law::TvdD1, Law::TvdD1Tangent] {
        let swarm = eval.tangential_velocities(law, 0.8).unwrap();
        for (i, c) in eval.integrals.iter().enumerate() {
            let own = agent_tangential(law, c, 0.8, &|j| Some(w[j as usize])).unwrap();
            assert!((own - swarm[i]).norm() < 1e-12 * (1.0 + own.norm()), "{law} agent {i}");
        }
    }
    assert!(agent_tangential(Law::TvdC, &eval.integrals[0], 0.8, &|_| None).is_err());
    // the tangent variant has no normal component; D1 generally has one
    let d1 = eval.tangential_velocities(Law::TvdD1, 0.8).unwrap();
    let tangent = eval.tangential_velocities(Law::TvdD1Tangent, 0.8).unwrap();
    let mut normal_d1: f64 = 0.0;
    for ((a, b), c) in d1.iter().zip(&tangent).zip(&eval.integrals) {
        assert!(b.dot(&c.normal).abs() < 1e-12 * (1.0 + b.norm()));
        normal_d1 = normal_d1.max(a.dot(&c.normal).abs());
    }
    assert!(normal_d1 > 1e-6, "far from a CVT, TVD-D1 leaves the surface");
}

#[test]
fn centralized_law_solves_its_linear_system() {
    let d = dome();
    let density = DensityField {
        floor: 0.1,
        hotspots: vec![Hotspot::fixed(Spherical { polar: 0.6, azimuth: 1.0 }, 2.2, 10.0)],
    };
    let xs = random_swarm(&d, 30, 3, 0.0);
    let mut sw = SwarmEvaluator::new(QuadratureConfig::default());
    let eval = sw.evaluate(&d, &xs, &density, 0.0, Derivatives::Full).unwrap();
    let y = eval.tangential_velocities(Law::TvdC, 1.0).unwrap();
    let w = eval.tangential_velocities(Law::TvdD0, 1.0).unwrap();
    let jy = eval.jacobian_times(&y);
    let residual: f64 =
        y.iter().zip(&jy).zip(&w).map(|((a, b), c)| (a - b - c).norm_squared()).sum();
    let scale: f64 = w.iter().map(|v| v.norm_squared()).sum();
    assert!(residual.sqrt() < 1e-8 * scale.sqrt(), "residual {residual}");
    // TVD-Dn approaches it as n grows when the Neumann series converges
    let dn = eval.tangential_velocities(Law::TvdDn { hops: 1 }, 1.0).unwrap();
    let d1 = eval.tangential_velocities(Law::TvdD1, 1.0).unwrap();
    for (a, b) in dn.iter().zip(&d1) {
        assert!((a - b).norm() < 1e-14 * (1.0 + a.norm()), "tvd-dn:1 is tvd-d1");
    }
}

/// `evaluate_into` rebuilds the last step's cells in place: the result is the same as a
/// fresh evaluation, bit for bit, when the swarm moves, grows and shrinks between calls
/// (and the warm start of the candidate radii does not change any cell).
#[test]
fn reused_evaluation_equals_a_fresh_one() {
    let d = dome();
    let density = smooth_density();
    let mut warm = SwarmEvaluator::new(QuadratureConfig::default());
    let mut out = warm
        .evaluate(&d, &random_swarm(&d, 120, 9, 0.0), &density, 0.0, Derivatives::Full)
        .unwrap();
    for (step, (n, seed)) in [(120, 10), (200, 11), (60, 12), (60, 13)].into_iter().enumerate() {
        let xs = random_swarm(&d, n, seed, 0.1);
        let t = 0.1 * step as f64;
        warm.evaluate_into(&d, &xs, &density, t, Derivatives::Full, &mut out).unwrap();
        let mut cold = SwarmEvaluator::new(QuadratureConfig::default());
        let fresh = cold.evaluate(&d, &xs, &density, t, Derivatives::Full).unwrap();
        assert_eq!(out.cells.len(), n);
        assert!(out.cells == fresh.cells, "step {step}: cells differ");
        assert!(out.integrals == fresh.integrals, "step {step}: integrals differ");
    }
}
