use cinedome_coverage::cell::GeodesicCell;
use cinedome_coverage::density::{Density, DensityField, FrozenDensity, Hotspot};
use cinedome_coverage::geometry::{Hemisphere, Spherical, Vec3};
use cinedome_coverage::integrals::{Derivatives, integrate_cell};
use cinedome_coverage::quadrature::QuadratureConfig;
fn main() {
    let d = Hemisphere::new(Vec3::zeros(), 8.0).unwrap();
    let density = DensityField {
        floor: 0.0,
        hotspots: vec![Hotspot::fixed(Spherical { polar: 0.7, azimuth: -0.7 }, 2.2, 10.0)],
    };
    let site = d.point_at(Spherical { polar: 0.6, azimuth: 0.0 });
    let cands: Vec<(u32, Vec3)> = (0..6)
        .map(|k| {
            (
                k as u32 + 1,
                d.point_at(Spherical {
                    polar: 0.6 + 0.25 * (k as f64 * 1.047).cos(),
                    azimuth: 0.25 * (k as f64 * 1.047).sin() / 0.6,
                }),
            )
        })
        .collect();
    let cell = GeodesicCell::build(&d, 0, &site, &cands).unwrap();
    println!("neighbours {:?} verts {}", cell.neighbour_ids(), cell.vertices().len());
    let fr = density.freeze(8.0, 0.0);
    let n = 1_000_000;
    let t0 = std::time::Instant::now();
    let mut acc = 0.0;
    for i in 0..n {
        let u = Spherical { polar: 0.5 + 1e-7 * i as f64, azimuth: 0.1 }.unit();
        acc += fr.sample(&u, 0.0).value;
    }
    println!("density sample: {:.1} ns (acc {acc})", t0.elapsed().as_secs_f64() * 1e9 / n as f64);
    for what in [Derivatives::None, Derivatives::Full] {
        for tol in [1e-6, 1e-8, 1e-10] {
            let cfg = QuadratureConfig { rel_tol: tol, max_depth: 12, max_triangles: 100000 };
            let n = 2000;
            let t0 = std::time::Instant::now();
            let mut tri = 0;
            let mut c = Vec3::zeros();
            for _ in 0..n {
                let r = integrate_cell(&d, &cell, &density, 0.0, what, &cfg);
                tri = r.triangles;
                c = r.centroid;
            }
            println!(
                "{what:?} tol {tol:e}: {:.2} us/cell, triangles {tri}, c {:?}",
                t0.elapsed().as_secs_f64() * 1e6 / n as f64,
                c
            );
        }
    }
}
