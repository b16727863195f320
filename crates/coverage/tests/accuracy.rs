//! The default quadrature delivers centroids accurate to 1e-8 of the cell's size
//! (against a refined run), for a smooth and for a sharp density, and its time
//! derivative and Jacobians to 1e-6.

#![allow(clippy::unwrap_used)]

mod common;

use cinedome_coverage::density::{DensityField, Hotspot};
use cinedome_coverage::geometry::{Hemisphere, Spherical, Vec3};
use cinedome_coverage::integrals::{Derivatives, integrate_cell};
use cinedome_coverage::quadrature::QuadratureConfig;
use common::*;

/// Worst centroid error (relative to the cell's size) and derivative error over the
/// cells within `near_sigmas` hot-spot widths of a hot spot, and the worst centroid
/// error over the others.
fn worst_errors(
    density: &DensityField,
    n: usize,
    every: usize,
    seed: u64,
    near_sigmas: f64,
) -> (f64, f64, f64) {
    let d = Hemisphere::new(Vec3::zeros(), 8.0).unwrap();
    let xs = random_swarm(&d, n, seed, 0.0);
    let fine = QuadratureConfig { rel_tol: 1e-13, max_depth: 14, max_triangles: 1 << 22 };
    // far cells: a boundary layer; a cheaper reference is enough for a 5e-2 check
    let far_ref = QuadratureConfig { rel_tol: 1e-9, max_depth: 14, max_triangles: 1 << 13 };
    let default = QuadratureConfig::default();
    let mut worst_c: f64 = 0.0;
    let mut worst_j: f64 = 0.0;
    let mut worst_far: f64 = 0.0;
    for i in (0..n).step_by(every) {
        let cell = cell_of(&d, &xs, i);
        let size = cell.security_angle() * d.radius;
        let a = integrate_cell(&d, &cell, density, 0.4, Derivatives::Full, &default);
        let h = &density.hotspots[0];
        let distance = cell.angular_distance_to(&h.center_at(0.4).unit()) * d.radius / h.sigma;
        if distance > near_sigmas {
            let b = integrate_cell(&d, &cell, density, 0.4, Derivatives::None, &far_ref);
            worst_far = worst_far.max((a.centroid - b.centroid).norm() / size);
            continue;
        }
        let b = integrate_cell(&d, &cell, density, 0.4, Derivatives::Full, &fine);
        if a.degenerate {
            continue;
        }
        worst_c = worst_c.max((a.centroid - b.centroid).norm() / size);
        let jn = b.dc_dp_self.norm().max(1.0);
        worst_j = worst_j.max((a.dc_dp_self - b.dc_dp_self).norm() / jn);
        for ((_, ja), (_, jb)) in a.dc_dp_neighbours.iter().zip(&b.dc_dp_neighbours) {
            worst_j = worst_j.max((ja - jb).norm() / jn);
        }
        worst_j = worst_j.max((a.dc_dt - b.dc_dt).norm() / (b.dc_dt.norm().max(1e-3)));
    }
    (worst_c, worst_j, worst_far)
}

fn paper_density(sigma: f64) -> DensityField {
    DensityField {
        floor: 0.0,
        hotspots: vec![Hotspot {
            polar_rate: 0.0,
            azimuth_rate: -std::f64::consts::PI / 10.0,
            ..Hotspot::fixed(Spherical { polar: 0.785, azimuth: -0.785 }, sigma, 10.0)
        }],
    }
}

#[test]
fn smooth_density_centroids_to_1e8_of_the_cell() {
    for (n, seed) in [(30, 1), (120, 2)] {
        // σ = 2.2 m on r = 8 m: every cell is within 6σ, all are checked
        let (c, j, far) = worst_errors(&paper_density(2.2), n, 1, seed, f64::INFINITY);
        assert_eq!(far, 0.0);
        eprintln!("smooth n={n}: centroid {c:e}, derivatives {j:e}");
        assert!(c < 1e-8, "n={n}: centroid error {c:e} of the cell size");
        assert!(j < 1e-6, "n={n}: derivative error {j:e}");
    }
}

/// The scale scenarios' kind of density, scaled to r = 8 m: a floor and two hot spots
/// (σ = 2.4 and 2.0 m). Far from the hot spots the floor dominates and the a-priori model
/// weighs each hot spot's error by its share of φ, so that most fan triangles trust the
/// 7-point rule: the centroids must still meet 1e-8 (every 25th cell of 10,000 is
/// checked).
#[test]
fn floored_density_centroids_to_1e8_of_the_cell() {
    let density = DensityField {
        floor: 0.2,
        hotspots: vec![
            Hotspot {
                azimuth_rate: 0.1,
                ..Hotspot::fixed(Spherical { polar: 0.6, azimuth: 0.5 }, 2.4, 3.0)
            },
            Hotspot::fixed(Spherical { polar: 1.2, azimuth: -2.0 }, 2.0, 2.0),
        ],
    };
    // every 25th of 10,000 cells: fan triangles of ~0.025 rad, small enough for the
    // shares to matter (a third of the triangles trust Radon instead of Dunavant)
    let (c, j, far) = worst_errors(&density, 10_000, 25, 7, f64::INFINITY);
    assert_eq!(far, 0.0);
    eprintln!("floored n=10000: centroid {c:e}, derivatives {j:e}");
    assert!(c < 1e-8, "centroid error {c:e} of the cell size");
    assert!(j < 1e-6, "derivative error {j:e}");
}

/// σ = 0.3 m on r = 8 m, narrower than most cells. Within 6σ of the hot spot the
/// default quadrature meets 1e-8; farther away (density below e^-36 of the peak, no
/// floor) the work cap applies and the centroid stays within 5e-2 of the cell.
#[test]
fn sharp_density_centroids_to_1e8_of_the_cell() {
    for (n, seed) in [(30, 3), (80, 4)] {
        let (c, j, far) = worst_errors(&paper_density(0.3), n, 1, seed, 6.0);
        eprintln!("sharp n={n}: centroid {c:e}, derivatives {j:e}, far cells {far:e}");
        assert!(c < 1e-8, "n={n}: centroid error {c:e} of the cell size");
        assert!(j < 1e-6, "n={n}: derivative error {j:e}");
        assert!(far < 5e-2, "n={n}: far-cell centroid error {far:e}");
    }
}

/// The Jacobian blocks (∂c_i/∂p_i, ∂c_i/∂p_j) of a 30-agent lattice around a sharp hot
/// spot with a floor, against a refined run. The arcs' a-priori rule is the sensitive
/// part: with its geometry rate halved this error grew from 2e-9 to 4e-7 (and TVD-C,
/// whose global solve amplifies it, tracked ~1000× worse in paper-30-circle).
#[test]
fn jacobian_blocks_to_1e7_near_a_sharp_hot_spot() {
    let d = Hemisphere::new(Vec3::zeros(), 8.0).unwrap();
    let n = 30;
    let zmin = 85f64.to_radians().cos();
    let xs: Vec<Vec3> = (0..n)
        .map(|k| {
            let z = 1.0 - (1.0 - zmin) * (k as f64 + 0.5) / n as f64;
            d.point_at(Spherical { polar: z.acos(), azimuth: k as f64 * 2.399_963_229_728_653 })
        })
        .collect();
    let density = DensityField {
        floor: 0.05,
        hotspots: vec![Hotspot::fixed(Spherical { polar: 0.6, azimuth: 0.1 }, 0.3, 10.0)],
    };
    let fine = QuadratureConfig { rel_tol: 1e-13, max_depth: 14, max_triangles: 1 << 20 };
    let mut worst: f64 = 0.0;
    for i in 0..n {
        let cell = cell_of(&d, &xs, i);
        let a = integrate_cell(&d, &cell, &density, 1.0, Derivatives::Full, &Default::default());
        let b = integrate_cell(&d, &cell, &density, 1.0, Derivatives::Full, &fine);
        let scale = b.dc_dp_self.norm();
        worst = worst.max((a.dc_dp_self - b.dc_dp_self).norm() / scale);
        for ((ja_id, ja), (jb_id, jb)) in a.dc_dp_neighbours.iter().zip(&b.dc_dp_neighbours) {
            assert_eq!(ja_id, jb_id);
            worst = worst.max((ja - jb).norm() / scale);
        }
    }
    eprintln!("lattice n={n}, sharp: Jacobian error {worst:e}");
    assert!(worst < 1e-7, "Jacobian error {worst:e} of ‖∂c_i/∂p_i‖");
}
