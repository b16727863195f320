//! Bad input gets a clear error, never a panic or a NaN.

#![allow(clippy::unwrap_used)]

mod common;

use cinedome_coverage::CoverageError;
use cinedome_coverage::density::{DensityField, Hotspot, Uniform};
use cinedome_coverage::geometry::{Hemisphere, Spherical, Vec3};
use cinedome_coverage::integrals::Derivatives;
use cinedome_coverage::laws::{Gains, Law};
use cinedome_coverage::quadrature::QuadratureConfig;
use cinedome_coverage::swarm::{SwarmEvaluator, velocities};
use common::*;

fn eval_err(xs: &[Vec3]) -> CoverageError {
    let d = dome();
    SwarmEvaluator::new(QuadratureConfig::default())
        .evaluate(&d, xs, &Uniform, 0.0, Derivatives::Full)
        .unwrap_err()
}

#[test]
fn swarm_inputs_are_validated() {
    let d = dome();
    let mut xs = random_swarm(&d, 6, 4, 0.0);
    assert_eq!(eval_err(&[]), CoverageError::EmptySwarm);
    let mut coincident = xs.clone();
    coincident[4] = coincident[1];
    let e = eval_err(&coincident);
    assert!(matches!(e, CoverageError::Coincident { .. }), "{e}");
    assert!(e.to_string().contains("same point"));
    xs[2] = d.center;
    assert!(matches!(eval_err(&xs), CoverageError::AtCentre { agent: 2 }));
    xs[2] = d.center + Vec3::new(1.0, 1.0, -0.2);
    let e = eval_err(&xs);
    assert!(matches!(e, CoverageError::BelowEquator { agent: 2, .. }), "{e}");
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        xs[2] = Vec3::new(bad, 0.0, 3.0);
        assert!(matches!(eval_err(&xs), CoverageError::NotFinite { .. }));
    }
    assert!(Hemisphere::new(Vec3::zeros(), 0.0).is_err());
    assert!(Hemisphere::new(Vec3::zeros(), -3.0).is_err());
    let bad_dome = Hemisphere { center: Vec3::zeros(), radius: f64::NAN };
    let e = SwarmEvaluator::new(QuadratureConfig::default())
        .evaluate(&bad_dome, &random_swarm(&d, 3, 1, 0.0), &Uniform, 0.0, Derivatives::None)
        .unwrap_err();
    assert!(e.to_string().contains("radius"), "{e}");
}

#[test]
fn bad_densities_are_refused() {
    for sigma in [0.0, -1.0, f64::NAN] {
        let d = DensityField {
            floor: 0.0,
            hotspots: vec![Hotspot::fixed(Spherical { polar: 0.3, azimuth: 0.0 }, sigma, 1.0)],
        };
        assert!(d.validate().unwrap_err().to_string().contains("sigma"));
    }
}

/// m_i ≤ 0 (N = 1 or 2, cells reaching past 90° from p_i): the centroid is undefined;
/// every law stays finite and moves the agents toward the better configuration.
#[test]
fn degenerate_cells_stay_finite_and_move_sensibly() {
    let d = Hemisphere::new(Vec3::zeros(), 5.0).unwrap();
    let gains = Gains { kappa: 1.0, kappa_n: 1.0 };
    // one agent near the equator: its cell is the whole hemisphere; the optimum is the pole
    let one = vec![d.point_at(Spherical { polar: 1.5, azimuth: 0.4 })];
    // two agents close together near the equator: each cell is a lune reaching past 90°
    let two = vec![
        d.point_at(Spherical { polar: 1.5, azimuth: 0.0 }),
        d.point_at(Spherical { polar: 1.5, azimuth: 0.3 }),
    ];
    for xs in [one, two] {
        let mut sw = SwarmEvaluator::new(QuadratureConfig::default());
        let eval = sw.evaluate(&d, &xs, &Uniform, 0.0, Derivatives::Full).unwrap();
        assert!(eval.integrals.iter().any(|c| c.degenerate), "expected m_i ≤ 0.1∫φ here");
        for law in Law::ALL {
            let radii = vec![d.radius; xs.len()];
            let v = match velocities(&d, &xs, &eval, law, gains, &radii, Vec3::zeros(), 8.0) {
                Ok(v) => v,
                Err(e) => {
                    assert_eq!(law, Law::TvdC, "{law}: {e}");
                    continue;
                }
            };
            for (x, v) in xs.iter().zip(&v) {
                assert!(v.iter().all(|c| c.is_finite()), "{law}: {v:?}");
                // moving up toward the pole (polar angle decreasing)
                let ahead = d.spherical(&(x + v * 1e-3)).polar;
                assert!(ahead < d.spherical(x).polar, "{law}: does not climb");
            }
        }
    }
}
