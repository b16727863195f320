//! `cargo bench -p cinedome-coverage`: one agent's TVD-D1 step and the whole swarm's
//! step at N = 30, 1,000, 10,000 (single-threaded and across all cores), on a still
//! swarm and, at 10,000, on one whose agents sway.
//!
//! The accuracy of the same settings against a refined run is printed first, so that
//! speed is always read next to the error it buys.

#![allow(clippy::unwrap_used, clippy::print_stdout)]

use std::f64::consts::PI;

use cinedome_coverage::cell::GeodesicCell;
use cinedome_coverage::density::{DensityField, Hotspot};
use cinedome_coverage::geometry::{Hemisphere, Spherical, Vec3};
use cinedome_coverage::integrals::{Derivatives, integrate_cell};
use cinedome_coverage::laws::{Gains, Law, agent_tangential, compose, normal_term};
use cinedome_coverage::quadrature::QuadratureConfig;
use cinedome_coverage::swarm::{SwarmEvaluator, velocities};
use divan::Bencher;

fn dome() -> Hemisphere {
    Hemisphere::new(Vec3::zeros(), 8.0).unwrap()
}

/// The paper's density (σ = 2.2 m, A = 10, moving), smooth against N ≥ 30 cells.
fn smooth() -> DensityField {
    DensityField {
        floor: 0.0,
        hotspots: vec![Hotspot {
            azimuth_rate: -PI / 10.0,
            ..Hotspot::fixed(Spherical { polar: PI / 4.0, azimuth: -PI / 4.0 }, 2.2, 10.0)
        }],
    }
}

/// A sharp hot spot (σ = 0.3 m) plus a floor.
fn sharp() -> DensityField {
    DensityField {
        floor: 0.05,
        hotspots: vec![Hotspot::fixed(Spherical { polar: 0.6, azimuth: 0.1 }, 0.3, 10.0)],
    }
}

/// N agents spread quasi-uniformly (Fibonacci lattice on the upper cap, polar ≤ 85°).
fn swarm(n: usize) -> Vec<Vec3> {
    let d = dome();
    let zmin = (85f64).to_radians().cos();
    (0..n)
        .map(|k| {
            let z = 1.0 - (1.0 - zmin) * (k as f64 + 0.5) / n as f64;
            let az = k as f64 * 2.399_963_229_728_653;
            d.point_at(Spherical { polar: z.acos(), azimuth: az })
        })
        .collect()
}

/// 64 steps of N agents that sway about the lattice of [`swarm`], each along a tangent
/// of its own, by up to 2e-3 r, five whole periods (0.49 rad a step; ~1e-3 r a step, 4 %
/// of the mean spacing at N = 10,000).
fn swaying(n: usize) -> Vec<Vec<Vec3>> {
    let d = dome();
    let base = swarm(n);
    let sway: Vec<(Vec3, f64)> = base
        .iter()
        .enumerate()
        .map(|(k, x)| {
            let u = x.normalize();
            let turn = k as f64 * 0.618_033_988_749_895 * 2.0 * PI;
            let e1 = u.cross(&Vec3::z()).try_normalize(1e-12).unwrap_or(Vec3::x());
            let e2 = u.cross(&e1);
            (e1 * turn.cos() + e2 * turn.sin(), (k % 7) as f64)
        })
        .collect();
    (0..64)
        .map(|step| {
            let angle = 2.0 * PI * 5.0 * f64::from(step) / 64.0;
            base.iter()
                .zip(&sway)
                .map(|(x, (e, phase))| {
                    d.point(&(x / d.radius + e * 2e-3 * (angle + phase).sin()).normalize())
                })
                .collect()
        })
        .collect()
}

/// One agent and its 12 nearest candidates, from a 300-agent lattice.
fn agent_case() -> (Vec3, Vec<(u32, Vec3)>) {
    let xs = swarm(300);
    let me = xs[120];
    let mut others: Vec<(u32, Vec3)> =
        xs.iter().enumerate().filter(|(i, _)| *i != 120).map(|(i, x)| (i as u32, *x)).collect();
    others.sort_by(|a, b| (a.1 - me).norm().total_cmp(&(b.1 - me).norm()));
    others.truncate(12);
    (me, others)
}

fn main() {
    report_accuracy();
    report_reuse();
    divan::main();
}

fn report_accuracy() {
    let d = dome();
    let fine = QuadratureConfig { rel_tol: 1e-13, max_depth: 14, max_triangles: 1 << 20 };
    // the agent bench's own cell, at both of its tolerances
    let (me, cands) = agent_case();
    let cell = GeodesicCell::build(&d, 0, &me, &cands).unwrap();
    for (name, density) in [("smooth σ=2.2", smooth()), ("sharp σ=0.3", sharp())] {
        let refined = integrate_cell(&d, &cell, &density, 1.0, Derivatives::Full, &fine);
        for rel_tol in [1e-8, 1e-6] {
            let cfg = QuadratureConfig { rel_tol, ..Default::default() };
            let c = integrate_cell(&d, &cell, &density, 1.0, Derivatives::Full, &cfg);
            let e = (c.centroid - refined.centroid).norm() / (cell.security_angle() * d.radius);
            let jacobian = (c.dc_dp_self - refined.dc_dp_self).norm() / refined.dc_dp_self.norm();
            println!(
                "accuracy {name:<13} agent  rel-tol {rel_tol:.0e}: centroid error / cell size: \
                 {e:.1e}, ∂c/∂p_i relative {jacobian:.1e}; {} triangles",
                c.triangles
            );
        }
    }
    for (name, density) in [("smooth σ=2.2", smooth()), ("sharp σ=0.3", sharp())] {
        for n in [30usize, 1000, 10000] {
            let xs = swarm(n);
            let eb = SwarmEvaluator::new(fine)
                .evaluate(&d, &xs, &density, 0.5, Derivatives::Full)
                .unwrap();
            for rel_tol in [1e-8, 1e-6] {
                let mut a = SwarmEvaluator::new(QuadratureConfig { rel_tol, ..Default::default() });
                let ea = a.evaluate(&d, &xs, &density, 0.5, Derivatives::Full).unwrap();
                let (mut worst, mut sum) = (0.0f64, 0.0);
                for ((ca, cb), cell) in ea.integrals.iter().zip(&eb.integrals).zip(&ea.cells) {
                    let size = cell.security_angle() * d.radius;
                    let e = (ca.centroid - cb.centroid).norm() / size;
                    worst = worst.max(e);
                    sum += e;
                }
                let tris: u32 = ea.integrals.iter().map(|c| c.triangles).sum();
                println!(
                    "accuracy {name:<13} N={n:<5} rel-tol {rel_tol:.0e}: centroid error / cell \
                     size: max {worst:.1e}, mean {:.1e}; {:.1} triangles per cell",
                    sum / n as f64,
                    tris as f64 / n as f64
                );
            }
        }
    }
}

/// How the cells of the swaying swarm are built, step after step: from their last
/// neighbour cycle, from their kept sites, or from the grid.
fn report_reuse() {
    let d = dome();
    for n in [1000, 10000] {
        let frames = swaying(n);
        let mut sw = SwarmEvaluator::new(QuadratureConfig::default());
        let mut cells = sw.cells(&d, &frames[0]).unwrap();
        let (mut followed, mut queried) = (0, 0);
        for xs in frames.iter().cycle().skip(1).take(128) {
            sw.cells_into(&d, xs, &mut cells).unwrap();
            followed += sw.cycles_followed();
            queried += sw.grid_queries();
        }
        let all = 128.0 * n as f64 / 100.0;
        println!(
            "reuse swaying N={n:<5}: over 128 steps, {:.1} % of cells followed their last \
             cycle, {:.1} % clipped by kept sites, {:.1} % asked the grid",
            followed as f64 / all,
            (128 * n - followed - queried) as f64 / all,
            queried as f64 / all
        );
    }
}

/// `rel-tol` = 10^(−TOL): 8 is the library default, 6 the agent's (configs/agent.toml).
fn config<const TOL: i32>() -> QuadratureConfig {
    QuadratureConfig { rel_tol: 10f64.powi(-TOL), ..Default::default() }
}

/// One agent's full TVD-D1 step: its cell from 12 candidates, the integrals with ∂c/∂t
/// and the Jacobian blocks, and the command (eq 17).
#[divan::bench(args = ["smooth", "sharp"], consts = [8, 6])]
fn agent_tvd_d1_step<const TOL: i32>(bencher: Bencher, density: &str) {
    let d = dome();
    let density = if density == "smooth" { smooth() } else { sharp() };
    let (me, cands) = agent_case();
    let cfg = config::<TOL>();
    let gains = Gains { kappa: 1.0, kappa_n: 1.0 };
    bencher.bench(|| {
        let cell = GeodesicCell::build(&d, 0, &me, divan::black_box(&cands)).unwrap();
        let c = integrate_cell(&d, &cell, &density, 1.0, Derivatives::Full, &cfg);
        let u_t =
            agent_tangential(Law::TvdD1, &c, gains.kappa, &|_| Some(Vec3::new(0.01, 0.0, 0.0)))
                .unwrap();
        compose(u_t, normal_term(&d, &me, d.radius, gains.kappa_n), Vec3::zeros(), 8.0)
    });
}

/// Only the cell (clipping 12 candidates).
#[divan::bench]
fn agent_cell_only(bencher: Bencher) {
    let d = dome();
    let (me, cands) = agent_case();
    bencher.bench(|| GeodesicCell::build(&d, 0, &me, divan::black_box(&cands)).unwrap());
}

/// The whole swarm's TVD-D1 step: all cells (reusing last step's radii and storage),
/// integrals, velocities. Uses every core (rayon).
#[divan::bench(args = [30, 1000, 10000], consts = [8, 6], sample_count = 20)]
fn swarm_tvd_d1_step<const TOL: i32>(bencher: Bencher, n: usize) {
    swarm_steps::<TOL>(bencher, vec![swarm(n)]);
}

/// The same step while every agent moves: each sways about its lattice point along a
/// tangent of its own, by up to 2e-3 r at 0.49 rad a step (~1e-3 r a step, 4 % of the
/// mean spacing at N = 10,000), so that cells change, the kept lists age and are
/// renewed, and some neighbour cycles flip, as in a run.
#[divan::bench(args = [10000], consts = [8, 6], sample_count = 20)]
fn swarm_tvd_d1_step_moving<const TOL: i32>(bencher: Bencher, n: usize) {
    swarm_steps::<TOL>(bencher, swaying(n));
}

/// The swarm's TVD-D1 step, each iteration on the next of `frames` (cyclically).
fn swarm_steps<const TOL: i32>(bencher: Bencher, frames: Vec<Vec<Vec3>>) {
    let d = dome();
    let density = smooth();
    let radii = vec![d.radius; frames[0].len()];
    let mut sw = SwarmEvaluator::new(config::<TOL>());
    let mut eval = sw.evaluate(&d, &frames[0], &density, 1.0, Derivatives::Full).unwrap();
    let gains = Gains { kappa: 1.0, kappa_n: 1.0 };
    let mut step = 0;
    bencher.bench_local(|| {
        step = (step + 1) % frames.len();
        let xs = &frames[step];
        sw.evaluate_into(&d, xs, &density, 1.0, Derivatives::Full, &mut eval).unwrap();
        velocities(&d, xs, &eval, Law::TvdD1, gains, &radii, Vec3::zeros(), 8.0).unwrap()
    });
}

/// Cells only, whole swarm (the part scipy's SphericalVoronoi does).
#[divan::bench(args = [1000, 10000], sample_count = 20)]
fn swarm_cells_only(bencher: Bencher, n: usize) {
    let d = dome();
    let xs = swarm(n);
    let mut sw = SwarmEvaluator::new(QuadratureConfig::default());
    let mut cells = sw.cells(&d, &xs).unwrap();
    bencher.bench_local(|| sw.cells_into(&d, &xs, &mut cells).unwrap());
}
