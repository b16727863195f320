//! The default quadrature delivers centroids accurate to 1e-8 of the cell's size
//! (against a refined run), for a smooth, a sharp and a floored density, and its time
//! derivative and Jacobians to 1e-6 (∂c/∂t to 1e-5 over a floor).

#![allow(clippy::unwrap_used)]

mod common;

use cinedome_coverage::density::{DensityField, Hotspot};
use cinedome_coverage::geometry::{Hemisphere, Spherical, Vec3};
use cinedome_coverage::integrals::{Derivatives, integrate_cell};
use cinedome_coverage::quadrature::QuadratureConfig;
use common::*;

/// Worst errors against a refined run, over every `every`-th cell of a random swarm.
#[derive(Debug, Default)]
struct Errors {
    /// Centroid error relative to the cell's size, within `near_sigmas` of a hot spot.
    centroid: f64,
    /// ∂c_i/∂p_i and ∂c_i/∂p_j, relative to max(‖∂c_i/∂p_i‖, 1).
    jacobian: f64,
    /// ∂c_i/∂t, relative to max(‖∂c_i/∂t‖, 1e-3 m/s).
    dc_dt: f64,
    /// Centroid error relative to the cell's size, farther than `near_sigmas`.
    far: f64,
}

impl Errors {
    fn derivatives(&self) -> f64 {
        self.jacobian.max(self.dc_dt)
    }
}

fn worst_errors(
    density: &DensityField,
    n: usize,
    every: usize,
    seed: u64,
    near_sigmas: f64,
) -> Errors {
    let d = Hemisphere::new(Vec3::zeros(), 8.0).unwrap();
    let xs = random_swarm(&d, n, seed, 0.0);
    let fine = QuadratureConfig { rel_tol: 1e-13, max_depth: 14, max_triangles: 1 << 22 };
    // far cells: a boundary layer; a cheaper reference is enough for a 5e-2 check
    let far_ref = QuadratureConfig { rel_tol: 1e-9, max_depth: 14, max_triangles: 1 << 13 };
    let default = QuadratureConfig::default();
    let mut worst = Errors::default();
    for i in (0..n).step_by(every) {
        let cell = cell_of(&d, &xs, i);
        let size = cell.security_angle() * d.radius;
        let a = integrate_cell(&d, &cell, density, 0.4, Derivatives::Full, &default);
        let h = &density.hotspots[0];
        let distance = cell.angular_distance_to(&h.center_at(0.4).unit()) * d.radius / h.sigma;
        if distance > near_sigmas {
            let b = integrate_cell(&d, &cell, density, 0.4, Derivatives::None, &far_ref);
            worst.far = worst.far.max((a.centroid - b.centroid).norm() / size);
            continue;
        }
        let b = integrate_cell(&d, &cell, density, 0.4, Derivatives::Full, &fine);
        if a.degenerate {
            continue;
        }
        worst.centroid = worst.centroid.max((a.centroid - b.centroid).norm() / size);
        let jn = b.dc_dp_self.norm().max(1.0);
        worst.jacobian = worst.jacobian.max((a.dc_dp_self - b.dc_dp_self).norm() / jn);
        for ((_, ja), (_, jb)) in a.dc_dp_neighbours.iter().zip(&b.dc_dp_neighbours) {
            worst.jacobian = worst.jacobian.max((ja - jb).norm() / jn);
        }
        let dc_dt = (a.dc_dt - b.dc_dt).norm() / (b.dc_dt.norm().max(1e-3));
        worst.dc_dt = worst.dc_dt.max(dc_dt);
    }
    worst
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
        let e = worst_errors(&paper_density(2.2), n, 1, seed, f64::INFINITY);
        let (c, j) = (e.centroid, e.derivatives());
        assert_eq!(e.far, 0.0);
        eprintln!("smooth n={n}: {e:?}");
        assert!(c < 1e-8, "n={n}: centroid error {c:e} of the cell size");
        assert!(j < 1e-6, "n={n}: derivative error {j:e}");
    }
}

/// A floor and two hot spots (σ = 2.4 and 2.0 m, one moving), the kind of density an
/// operator sets. Over a floor two things differ from the paper's density:
/// * few drones, large cells: the geometry, not the density, limits the rules, and the
///   pair's difference can be small by luck; the estimate is kept above the geometry's
///   a-priori envelope (without it: 2.2e-8 of the cell on 10–300 random agents);
/// * many drones, small cells: far from the hot spots the floor dominates and the
///   a-priori model weighs each hot spot by its share of φ, so that most fan triangles
///   trust the 7-point rule (every 25th cell of 10,000 is checked).
///
/// ∂c/∂t is held to 1e-5: the rate integrand has no floor, and the error estimate
/// measures φ's moments only.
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
    for (n, every, seed) in [(30, 1, 15), (100, 1, 5), (10_000, 25, 7)] {
        let e = worst_errors(&density, n, every, seed, f64::INFINITY);
        eprintln!("floored n={n}: {e:?}");
        assert_eq!(e.far, 0.0);
        assert!(e.centroid < 1e-8, "n={n}: centroid error {:e} of the cell size", e.centroid);
        assert!(e.jacobian < 1e-6, "n={n}: Jacobian error {:e}", e.jacobian);
        assert!(e.dc_dt < 1e-5, "n={n}: ∂c/∂t error {:e}", e.dc_dt);
    }
}

/// σ = 0.3 m on r = 8 m, narrower than most cells. Within 6σ of the hot spot the
/// default quadrature meets 1e-8; farther away (density below e^-36 of the peak, no
/// floor) the work cap applies and the centroid stays within 5e-2 of the cell.
#[test]
fn sharp_density_centroids_to_1e8_of_the_cell() {
    for (n, seed) in [(30, 3), (80, 4)] {
        let e = worst_errors(&paper_density(0.3), n, 1, seed, 6.0);
        let (c, j, far) = (e.centroid, e.derivatives(), e.far);
        eprintln!("sharp n={n}: {e:?}");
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
