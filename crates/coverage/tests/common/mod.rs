//! Shared fixtures for the coverage tests: seeded random swarms and densities.
#![allow(dead_code, clippy::unwrap_used)]

use cinedome_coverage::cell::GeodesicCell;
use cinedome_coverage::density::{DensityField, Hotspot};
use cinedome_coverage::geometry::{Hemisphere, Spherical, Vec3};
use cinedome_coverage::integrals::{CellIntegrals, Derivatives, integrate_cell};
use cinedome_coverage::quadrature::QuadratureConfig;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

pub fn dome() -> Hemisphere {
    Hemisphere::new(Vec3::new(1.5, -0.5, 0.25), 5.0).unwrap()
}

/// N agents at random on the dome (polar ≤ 80°), at distance `r·(1 ± jitter)` from o.
pub fn random_swarm(dome: &Hemisphere, n: usize, seed: u64, jitter: f64) -> Vec<Vec3> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let z: f64 = rng.random_range(0.18..1.0);
            let az: f64 = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let s = Spherical { polar: z.acos(), azimuth: az };
            let scale = 1.0 + jitter * rng.random_range(-1.0..1.0);
            dome.center + s.unit() * dome.radius * scale
        })
        .collect()
}

/// A smooth moving, pulsing two-hot-spot density with a floor.
pub fn smooth_density() -> DensityField {
    DensityField {
        floor: 0.2,
        hotspots: vec![
            Hotspot {
                polar: 0.7,
                azimuth: -0.8,
                polar_rate: 0.05,
                azimuth_rate: -0.3,
                sigma: 2.2,
                amplitude: 10.0,
                a: 0.0,
                f: 0.0,
            },
            Hotspot {
                polar: 1.2,
                azimuth: 2.0,
                polar_rate: -0.02,
                azimuth_rate: 0.2,
                sigma: 3.0,
                amplitude: 1.0,
                a: 1.5,
                f: 0.2,
            },
        ],
    }
}

/// Tight quadrature for finite-difference checks.
pub fn tight() -> QuadratureConfig {
    QuadratureConfig { rel_tol: 1e-12, max_depth: 12, max_triangles: 1 << 16 }
}

/// Cell of agent i with every other agent as a candidate (brute force reference).
pub fn cell_of(dome: &Hemisphere, xs: &[Vec3], i: usize) -> GeodesicCell {
    let cands: Vec<(u32, Vec3)> =
        xs.iter().enumerate().filter(|(j, _)| *j != i).map(|(j, x)| (j as u32, *x)).collect();
    GeodesicCell::build(dome, i as u32, &xs[i], &cands).unwrap()
}

pub fn integrals_of(
    dome: &Hemisphere,
    xs: &[Vec3],
    i: usize,
    density: &DensityField,
    t: f64,
    what: Derivatives,
) -> CellIntegrals {
    integrate_cell(dome, &cell_of(dome, xs, i), density, t, what, &tight())
}

/// Total cost H (eq 1).
pub fn total_cost(dome: &Hemisphere, xs: &[Vec3], density: &DensityField, t: f64) -> f64 {
    (0..xs.len()).map(|i| integrals_of(dome, xs, i, density, t, Derivatives::None).cost).sum()
}

/// Two unit tangent directions at p.
pub fn tangent_basis(dome: &Hemisphere, x: &Vec3) -> [Vec3; 2] {
    let u = dome.direction(x).unwrap();
    let a = if u.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
    let e1 = (a - u * u.dot(&a)).normalize();
    [e1, u.cross(&e1)]
}
