//! Smallest distance between two drones, in O(N) expected time with a uniform grid.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use cinedome_coverage::geometry::Vec3;

/// min_{i≠j} ‖x_i − x_j‖, or +∞ for fewer than two agents (and for non-finite input).
///
/// Buckets the points in a grid of cell size h (first guess: the mean spacing of N points
/// spread over the bounding box's largest face) and searches the 27 neighbouring cells; if
/// no pair is closer than h, h doubles and the search repeats.
pub fn min_separation(points: &[Vec3]) -> f64 {
    if points.len() < 2 || points.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
        return f64::INFINITY;
    }
    if points.len() <= 64 {
        return brute_force(points);
    }
    let (lo, hi) = points
        .iter()
        .fold((Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)), |(lo, hi), p| {
            (lo.inf(p), hi.sup(p))
        });
    let ext = hi - lo;
    let face = (ext.x * ext.y).max(ext.y * ext.z).max(ext.x * ext.z);
    // twice the mean spacing of N points spread over that face: one pass in practice
    let mut h = 2.0 * (face / points.len() as f64).sqrt().max(ext.max() * 1e-9);
    if h <= 0.0 {
        return 0.0; // every point coincides
    }
    loop {
        if let Some(d) = grid_search(points, &lo, h) {
            return d;
        }
        h *= 2.0;
    }
}

fn brute_force(points: &[Vec3]) -> f64 {
    let mut best = f64::INFINITY;
    for i in 0..points.len() {
        for j in 0..i {
            best = best.min((points[i] - points[j]).norm_squared());
        }
    }
    best.sqrt()
}

/// The smallest distance if some pair is closer than `h`.
fn grid_search(points: &[Vec3], lo: &Vec3, h: f64) -> Option<f64> {
    let key = |p: &Vec3| -> (i64, i64, i64) {
        let q = (p - lo) / h;
        (q.x.floor() as i64, q.y.floor() as i64, q.z.floor() as i64)
    };
    let mut grid: HashMap<(i64, i64, i64), Vec<usize>, BuildHasherDefault<CellHasher>> =
        HashMap::with_capacity_and_hasher(points.len(), Default::default());
    for (i, p) in points.iter().enumerate() {
        grid.entry(key(p)).or_default().push(i);
    }
    let mut best = f64::INFINITY;
    for (i, p) in points.iter().enumerate() {
        let (kx, ky, kz) = key(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(bucket) = grid.get(&(kx + dx, ky + dy, kz + dz)) {
                        for &j in bucket {
                            if j < i {
                                best = best.min((points[i] - points[j]).norm_squared());
                            }
                        }
                    }
                }
            }
        }
    }
    let best = best.sqrt();
    (best < h).then_some(best)
}

/// A fast multiplicative hasher for small integer keys (the std SipHash dominated the
/// search for 10,000 agents).
#[derive(Debug, Default, Clone, Copy)]
struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }
    fn write_i64(&mut self, v: i64) {
        self.write_u64(v as u64);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn small_cases() {
        assert!(min_separation(&[]).is_infinite());
        assert!(min_separation(&[Vec3::x()]).is_infinite());
        let d = min_separation(&[Vec3::zeros(), Vec3::new(3.0, 4.0, 0.0)]);
        assert!((d - 5.0).abs() < 1e-15);
        assert!(min_separation(&[Vec3::zeros(), Vec3::new(f64::NAN, 0.0, 0.0)]).is_infinite());
    }

    proptest! {
        #[test]
        fn grid_matches_brute_force(
            pts in proptest::collection::vec((-50.0f64..50.0, -50.0f64..50.0, 0.0f64..20.0), 65..300)
        ) {
            let points: Vec<Vec3> = pts.iter().map(|&(x, y, z)| Vec3::new(x, y, z)).collect();
            let fast = min_separation(&points);
            let slow = brute_force(&points);
            prop_assert!((fast - slow).abs() <= 1e-12 * slow.max(1.0), "{} vs {}", fast, slow);
        }
    }

    #[test]
    fn clustered_points_with_one_outlier() {
        let mut pts: Vec<Vec3> = (0..200).map(|k| Vec3::new(k as f64 * 1e-3, 0.0, 0.0)).collect();
        pts.push(Vec3::new(1e4, 1e4, 1e4));
        let d = min_separation(&pts);
        assert!((d - 1e-3).abs() < 1e-12, "{d}");
    }
}
