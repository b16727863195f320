//! Closed-form cases: one agent at the pole under uniform density, symmetric rings,
//! and a configuration converged by Lloyd (equal masses, a fixed point).

#![allow(clippy::unwrap_used)]

mod common;

use std::f64::consts::PI;

use cinedome_coverage::density::{DensityField, Uniform};
use cinedome_coverage::geometry::{Hemisphere, Spherical, Vec3};
use cinedome_coverage::integrals::{Derivatives, integrate_cell};
use cinedome_coverage::laws::{Gains, Law};
use cinedome_coverage::quadrature::QuadratureConfig;
use cinedome_coverage::swarm::{SwarmEvaluator, velocities};
use common::*;

#[test]
fn one_agent_at_the_pole_with_uniform_density() {
    let d = Hemisphere::new(Vec3::new(2.0, 1.0, 0.0), 4.0).unwrap();
    let pole = d.point(&Vec3::z());
    let cell = cinedome_coverage::cell::GeodesicCell::build(&d, 0, &pole, &[]).unwrap();
    let c = integrate_cell(&d, &cell, &Uniform, 0.0, Derivatives::Full, &tight());
    let r: f64 = 4.0;
    // m = 2πr² ∫_0^{π/2} θ cosθ dθ = 2πr²(π/2 − 1);  H = 2πr⁴ ∫ θ² sinθ dθ = 2πr⁴(π − 2)
    let area = cell.area(&d);
    assert!((area - 2.0 * PI * r * r).abs() < 1e-10 * area);
    assert!((c.mass - 2.0 * PI * r * r * (PI / 2.0 - 1.0)).abs() < 1e-10 * c.mass, "{}", c.mass);
    assert!((c.cost - 2.0 * PI * r.powi(4) * (PI - 2.0)).abs() < 1e-10 * c.cost, "{}", c.cost);
    assert!(c.centroid_offset().norm() < 1e-10, "c = p by symmetry");
    assert!(c.dc_dt.norm() < 1e-15);
    assert!(!c.degenerate);
}

#[test]
fn symmetric_ring_around_the_pole() {
    let d = Hemisphere::new(Vec3::zeros(), 6.0).unwrap();
    let k = 7;
    let mut xs = vec![d.point(&Vec3::z())];
    for j in 0..k {
        xs.push(
            d.point_at(Spherical { polar: 1.0, azimuth: 0.3 + j as f64 * 2.0 * PI / k as f64 }),
        );
    }
    let density = DensityField::uniform();
    let mut sw = SwarmEvaluator::new(tight());
    let eval = sw.evaluate(&d, &xs, &density, 0.0, Derivatives::Full).unwrap();
    assert_eq!(eval.cells[0].neighbour_ids(), (1..=k as u32).collect::<Vec<_>>());
    assert!(eval.integrals[0].centroid_offset().norm() < 1e-10);
    let ring = &eval.integrals[1..];
    let area = eval.cells[1].area(&d);
    for (c, cell) in ring.iter().zip(&eval.cells[1..]) {
        assert!((cell.area(&d) - area).abs() < 1e-10 * area);
        assert!((c.mass - ring[0].mass).abs() < 1e-10 * c.mass);
        let off = c.centroid_offset();
        // the offset lies in the agent's meridian plane (spanned by z and p)
        let meridian_normal = Vec3::z().cross(&c.site).normalize();
        assert!(
            off.dot(&meridian_normal).abs() < 1e-10,
            "off-meridian {}",
            off.dot(&meridian_normal)
        );
        assert!((off.norm() - ring[0].centroid_offset().norm()).abs() < 1e-10);
        // each ring cell has the pole and its two ring neighbours
        assert_eq!(eval.cells[c.agent as usize].neighbours().len(), 3);
    }
}

#[test]
fn lloyd_converges_to_an_equal_mass_fixed_point() {
    let d = Hemisphere::new(Vec3::zeros(), 5.0).unwrap();
    // a perturbed ring of 4
    let mut xs: Vec<Vec3> = (0..4)
        .map(|j| {
            d.point_at(Spherical {
                polar: 0.9 + 0.1 * (j as f64),
                azimuth: j as f64 * 1.4 + 0.2 * (j as f64).sin(),
            })
        })
        .collect();
    let density = DensityField::uniform();
    let mut sw = SwarmEvaluator::new(QuadratureConfig::default());
    let gains = Gains { kappa: 2.0, kappa_n: 2.0 };
    let radii = vec![d.radius; xs.len()];
    let dt = 0.05;
    for _ in 0..1500 {
        let eval = sw.evaluate(&d, &xs, &density, 0.0, Derivatives::None).unwrap();
        let v = velocities(&d, &xs, &eval, Law::Lloyd, gains, &radii, Vec3::zeros(), 8.0).unwrap();
        for (x, v) in xs.iter_mut().zip(v) {
            *x = d.project(&(*x + v * dt)).unwrap();
        }
    }
    let eval = sw.evaluate(&d, &xs, &density, 0.0, Derivatives::None).unwrap();
    let m0 = eval.integrals[0].mass;
    for c in &eval.integrals {
        assert!((c.mass - m0).abs() < 1e-6 * m0, "masses {} vs {m0}", c.mass);
        assert!(
            c.centroid_offset().norm() < 1e-7,
            "not a fixed point: {}",
            c.centroid_offset().norm()
        );
    }
    // the symmetric CVT of 4 is a ring: equal polar angles
    let polar0 = d.spherical(&xs[0]).polar;
    for x in &xs {
        assert!((d.spherical(x).polar - polar0).abs() < 1e-6);
    }
}
