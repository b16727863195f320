//! Central finite differences against the analytic derivatives: ∂H/∂p_i = 2m_i(p_i − c_i)
//! (eq 16), ∂c_i/∂t (eq 21), ∂c_i/∂p_i (eq 22) and ∂c_i/∂p_j (eq 23).

#![allow(clippy::unwrap_used)]

mod common;

use cinedome_coverage::geometry::Vec3;
use cinedome_coverage::integrals::Derivatives;
use common::*;

const H: f64 = 1e-5;

#[test]
fn cost_gradient_matches_finite_differences() {
    let d = dome();
    let density = smooth_density();
    for seed in 0..4 {
        let xs = random_swarm(&d, 9, seed, 0.0);
        for i in [0, 4] {
            let an = integrals_of(&d, &xs, i, &density, 0.3, Derivatives::None);
            let grad = 2.0 * an.mass * (an.site - an.centroid);
            assert!((grad - an.cost_gradient).norm() < 1e-9 * grad.norm().max(1.0));
            let u = d.direction(&xs[i]).unwrap();
            for e in tangent_basis(&d, &xs[i]).into_iter().chain([u]) {
                let mut plus = xs.clone();
                let mut minus = xs.clone();
                plus[i] += e * H;
                minus[i] -= e * H;
                let fd = (total_cost(&d, &plus, &density, 0.3)
                    - total_cost(&d, &minus, &density, 0.3))
                    / (2.0 * H);
                let want = grad.dot(&e);
                let scale = grad.norm().max(1e-3);
                assert!(
                    (fd - want).abs() < 2e-6 * scale,
                    "seed {seed} agent {i}: fd {fd} vs {want}"
                );
            }
        }
    }
}

#[test]
fn centroid_time_derivative_matches_finite_differences() {
    let d = dome();
    let density = smooth_density();
    for seed in 10..14 {
        let xs = random_swarm(&d, 8, seed, 0.0);
        for i in 0..xs.len() {
            let t = 1.7;
            let an = integrals_of(&d, &xs, i, &density, t, Derivatives::Time);
            let cp = integrals_of(&d, &xs, i, &density, t + H, Derivatives::None).centroid;
            let cm = integrals_of(&d, &xs, i, &density, t - H, Derivatives::None).centroid;
            let fd = (cp - cm) / (2.0 * H);
            assert!(
                (fd - an.dc_dt).norm() < 1e-6 * (1.0 + an.dc_dt.norm()),
                "seed {seed} agent {i}: fd {fd:?} vs {:?}",
                an.dc_dt
            );
        }
    }
}

#[test]
fn centroid_jacobians_match_finite_differences() {
    let d = dome();
    let density = smooth_density();
    for seed in 20..24 {
        let xs = random_swarm(&d, 10, seed, 0.0);
        for i in [0, 3, 7] {
            let an = integrals_of(&d, &xs, i, &density, 0.5, Derivatives::Full);
            // ∂c_i/∂p_i
            let mut directions: Vec<Vec3> = tangent_basis(&d, &xs[i]).to_vec();
            directions.push(d.direction(&xs[i]).unwrap());
            for e in &directions {
                let mut plus = xs.clone();
                let mut minus = xs.clone();
                plus[i] += e * H;
                minus[i] -= e * H;
                let cp = integrals_of(&d, &plus, i, &density, 0.5, Derivatives::None).centroid;
                let cm = integrals_of(&d, &minus, i, &density, 0.5, Derivatives::None).centroid;
                let fd = (cp - cm) / (2.0 * H);
                let want = an.dc_dp_self * e;
                assert!(
                    (fd - want).norm() < 2e-6 * (1.0 + want.norm()),
                    "seed {seed} agent {i} self: fd {fd:?} vs {want:?}"
                );
            }
            // ∂c_i/∂p_j for each neighbour; non-neighbours have no effect
            assert!(!an.dc_dp_neighbours.is_empty());
            for j in 0..xs.len() {
                if j == i {
                    continue;
                }
                let block =
                    an.dc_dp_neighbours.iter().find(|(id, _)| *id as usize == j).map(|(_, m)| *m);
                let mut directions: Vec<Vec3> = tangent_basis(&d, &xs[j]).to_vec();
                directions.push(d.direction(&xs[j]).unwrap());
                for e in &directions {
                    let mut plus = xs.clone();
                    let mut minus = xs.clone();
                    plus[j] += e * H;
                    minus[j] -= e * H;
                    let cp = integrals_of(&d, &plus, i, &density, 0.5, Derivatives::None).centroid;
                    let cm = integrals_of(&d, &minus, i, &density, 0.5, Derivatives::None).centroid;
                    let fd = (cp - cm) / (2.0 * H);
                    let want = block.map(|m| m * e).unwrap_or_else(Vec3::zeros);
                    assert!(
                        (fd - want).norm() < 2e-6 * (1.0 + want.norm()),
                        "seed {seed} agent {i} wrt {j} (neighbour: {}): fd {fd:?} vs {want:?}",
                        block.is_some()
                    );
                }
            }
        }
    }
}
