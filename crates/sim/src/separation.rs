//! Smallest distance between two drones, in O(N) expected time with a uniform grid
//! (cells compared in parallel).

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

/// Cell offsets of the forward half of a cell's 26 neighbours: each pair of adjacent
/// cells is visited once, from the lower of the two.
const FORWARD: [(i64, i64, i64); 13] = [
    (0, 0, 1),
    (0, 1, -1),
    (0, 1, 0),
    (0, 1, 1),
    (1, -1, -1),
    (1, -1, 0),
    (1, -1, 1),
    (1, 0, -1),
    (1, 0, 0),
    (1, 0, 1),
    (1, 1, -1),
    (1, 1, 0),
    (1, 1, 1),
];

type CellKey = (i64, i64, i64);

/// The smallest distance if some pair is closer than `h`.
///
/// The points are sorted by grid cell (runs of one flat array, no list per cell), and
/// each occupied cell is compared with itself and its forward neighbours, the cells
/// in parallel. The minimum does not depend on the order, so the result is exact and
/// deterministic.
fn grid_search(points: &[Vec3], lo: &Vec3, h: f64) -> Option<f64> {
    let key = |p: &Vec3| -> CellKey {
        let q = (p - lo) / h;
        (q.x.floor() as i64, q.y.floor() as i64, q.z.floor() as i64)
    };
    let mut sorted: Vec<(CellKey, u32)> =
        points.iter().enumerate().map(|(i, p)| (key(p), i as u32)).collect();
    sorted.sort_unstable();
    // runs of equal keys: cell -> [start, end) in `sorted`
    let mut runs: Vec<(CellKey, usize, usize)> = Vec::new();
    for (at, (k, _)) in sorted.iter().enumerate() {
        match runs.last_mut() {
            Some((last, _, end)) if last == k => *end = at + 1,
            _ => runs.push((*k, at, at + 1)),
        }
    }
    let mut cells: HashMap<CellKey, (usize, usize), BuildHasherDefault<CellHasher>> =
        HashMap::with_capacity_and_hasher(runs.len(), Default::default());
    cells.extend(runs.iter().map(|&(k, start, end)| (k, (start, end))));
    let at = |k: usize| &points[sorted[k].1 as usize];
    let closest_from = |&(k, start, end): &(CellKey, usize, usize)| {
        let mut best = f64::INFINITY;
        for a in start..end {
            for b in a + 1..end {
                best = best.min((at(a) - at(b)).norm_squared());
            }
        }
        for (dx, dy, dz) in FORWARD {
            if let Some(&(from, to)) = cells.get(&(k.0 + dx, k.1 + dy, k.2 + dz)) {
                for a in start..end {
                    for b in from..to {
                        best = best.min((at(a) - at(b)).norm_squared());
                    }
                }
            }
        }
        best
    };
    use rayon::prelude::*;
    let best = runs.par_iter().map(closest_from).reduce(|| f64::INFINITY, f64::min).sqrt();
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
    fn thousands_of_points_match_brute_force() {
        // a dome-like shell of 3000 points: many occupied cells, several passes of h
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut rnd = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let points: Vec<Vec3> = (0..3000)
            .map(|_| {
                let (z, az) = (rnd(), std::f64::consts::TAU * rnd());
                let s = (1.0 - z * z).sqrt();
                Vec3::new(s * az.cos(), s * az.sin(), z) * (20.0 + rnd())
            })
            .collect();
        assert_eq!(min_separation(&points), brute_force(&points));
    }

    #[test]
    fn clustered_points_with_one_outlier() {
        let mut pts: Vec<Vec3> = (0..200).map(|k| Vec3::new(k as f64 * 1e-3, 0.0, 0.0)).collect();
        pts.push(Vec3::new(1e4, 1e4, 1e4));
        let d = min_separation(&pts);
        assert!((d - 1e-3).abs() < 1e-12, "{d}");
    }
}
