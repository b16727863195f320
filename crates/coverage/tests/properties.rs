//! Property tests (proptest): for arbitrary swarms and densities the cells partition the
//! dome, the neighbour relation is symmetric, every integral and command is finite, and
//! c_i − p_i is tangent at p_i.

#![allow(clippy::unwrap_used)]

use std::f64::consts::PI;

use cinedome_coverage::density::{DensityField, Hotspot};
use cinedome_coverage::geometry::{Hemisphere, Spherical, Vec3};
use cinedome_coverage::integrals::Derivatives;
use cinedome_coverage::laws::{Gains, Law};
use cinedome_coverage::quadrature::QuadratureConfig;
use cinedome_coverage::swarm::{SwarmEvaluator, velocities};
use proptest::prelude::*;

fn swarm() -> impl Strategy<Value = Vec<(f64, f64, f64)>> {
    // (cos polar, azimuth, radius factor): any direction of the upper hemisphere
    prop::collection::vec((0.0f64..1.0, -PI..PI, 0.5f64..1.5), 1..40)
}

fn hotspot() -> impl Strategy<Value = Hotspot> {
    (
        0.0f64..PI,
        -PI..PI,
        -0.5f64..0.5,
        -0.5f64..0.5,
        0.2f64..6.0,
        0.5f64..20.0,
        0.0f64..3.0,
        0.0f64..1.0,
    )
        .prop_map(|(polar, azimuth, polar_rate, azimuth_rate, sigma, amplitude, a, f)| {
            Hotspot { polar, azimuth, polar_rate, azimuth_rate, sigma, amplitude, a, f }
        })
}

fn positions(dome: &Hemisphere, raw: &[(f64, f64, f64)]) -> Vec<Vec3> {
    let mut xs: Vec<Vec3> = Vec::new();
    for &(z, az, scale) in raw {
        let u = Spherical { polar: z.acos(), azimuth: az }.unit();
        // keep distinct directions (coincident agents are a tested error elsewhere)
        if xs.iter().all(|x| ((x - dome.center).normalize() - u).norm() > 1e-6) {
            xs.push(dome.center + u * dome.radius * scale);
        }
    }
    xs
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn cells_partition_and_commands_stay_finite(
        raw in swarm(),
        spots in prop::collection::vec(hotspot(), 0..3),
        floor in prop_oneof![Just(0.0), 0.01f64..1.0],
        t in 0.0f64..20.0,
    ) {
        let dome = Hemisphere::new(Vec3::new(3.0, -1.0, 0.5), 6.0).unwrap();
        let xs = positions(&dome, &raw);
        let density = DensityField { floor: if spots.is_empty() { 1.0 } else { floor }, hotspots: spots };
        prop_assume!(density.validate().is_ok());
        let mut sw = SwarmEvaluator::new(QuadratureConfig::default());
        let eval = sw.evaluate(&dome, &xs, &density, t, Derivatives::Full).unwrap();
        let total: f64 = eval.cells.iter().map(|c| c.area(&dome)).sum();
        let want = 2.0 * PI * dome.radius * dome.radius;
        prop_assert!((total - want).abs() < 1e-9 * want, "areas {total} vs {want}");
        for (i, (cell, c)) in eval.cells.iter().zip(&eval.integrals).enumerate() {
            prop_assert!(cell.contains(cell.site()));
            for j in cell.neighbour_ids() {
                prop_assert!(eval.cells[j as usize].neighbour_ids().contains(&(i as u32)));
            }
            let off = c.centroid_offset();
            prop_assert!(off.iter().chain(c.dc_dt.iter()).all(|v| v.is_finite()));
            prop_assert!(c.dc_dp_self.iter().all(|v| v.is_finite()));
            prop_assert!(off.dot(&c.normal).abs() <= 1e-9 * (1.0 + off.norm()) * dome.radius);
        }
        let gains = Gains { kappa: 1.0, kappa_n: 1.0 };
        let radii = vec![dome.radius; xs.len()];
        for law in [Law::Lloyd, Law::TvdD0, Law::TvdD1, Law::TvdD1Tangent, Law::TvdDn { hops: 3 }] {
            let v = velocities(&dome, &xs, &eval, law, gains, &radii, Vec3::new(1.0, 0.0, 0.0), 8.0).unwrap();
            for u in &v {
                prop_assert!(u.iter().all(|c| c.is_finite()) && u.norm() <= 8.0 + 1e-9, "{law}: {u:?}");
            }
        }
    }
}
