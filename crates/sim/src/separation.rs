//! Smallest distance between two drones, in O(N) expected time with a uniform grid: in
//! the plane of the two widest axes when the points spread over a surface (a dome seen
//! from above), else in 3D (cells compared in parallel).

use cinedome_coverage::geometry::Vec3;

/// min_{i≠j} ‖x_i − x_j‖, or +∞ for fewer than two agents (and for non-finite input).
///
/// First in the plane of the bounding box's two widest axes ([`in_the_plane`]); where
/// that declines, buckets the points in a 3D grid of cell size h (first guess: 2.6 mean
/// spacings of N points spread over the bounding box's largest face) and searches the 27
/// neighbouring cells; if no pair is closer than h, h doubles and the search repeats.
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
    if let Some(d) = in_the_plane(points, &lo, &ext) {
        return d;
    }
    let face = (ext.x * ext.y).max(ext.y * ext.z).max(ext.x * ext.z);
    // 2.6 mean spacings of N points spread over that face: one pass in practice, and few
    // enough cells that their own work stays below the pairs' (on scale-10000's dome, h =
    // 5.2 m took 0.8 ms a step where 4 m took 1.0 and 3 m 1.8)
    let mut h = 2.6 * (face / points.len() as f64).sqrt().max(ext.max() * 1e-9);
    if h <= 0.0 {
        return 0.0; // every point coincides
    }
    loop {
        if let Some(d) = Grid::new(points, &lo, &ext, h).closest_pair_below_h() {
            return d;
        }
        h *= 2.0;
    }
}

/// The smallest distance by a grid of squares in the plane of the box's two widest axes:
/// points closer than the side h in 3D are closer than h in that plane too, so they lie
/// in the same or neighbouring squares, and the 3D distances of those pairs give the
/// minimum once one is below h. `None`, for the 3D grid, when the squares would hold
/// more than [`MOST_PAIRS_PER_POINT`] pairs per point (the projection crowds some of
/// them: a surface seen edge-on; a volume projects evenly, and is searched here), when
/// there would be too many squares or h is not a positive number (points on a line),
/// or when no pair is closer than h.
fn in_the_plane(points: &[Vec3], lo: &Vec3, ext: &Vec3) -> Option<f64> {
    // the two widest axes
    let mut axes = [0usize, 1, 2];
    axes.sort_by(|&a, &b| ext[b].total_cmp(&ext[a]));
    let (a, b) = (axes[0], axes[1]);
    let n = points.len();
    // ~1.3 mean spacings of N points over the plane's rectangle: on a dome seen from
    // above, most squares hold one to three points, those over its steep rim a few more
    let h = 1.3 * (ext[a] * ext[b] / n as f64).sqrt();
    if h <= 0.0 || !h.is_finite() {
        return None; // points on a line (or one point): the 3D grid handles it
    }
    let dim = |e: f64| ((e / h) as usize).saturating_add(1);
    let (na, nb) = (dim(ext[a]), dim(ext[b]));
    if na.checked_mul(nb).is_none_or(|cells| cells > MOST_CELLS_PER_POINT * n + 4096) {
        return None;
    }
    let square = |p: &Vec3| {
        let at = |v: f64, d: usize| ((v / h) as usize).min(d - 1); // v ≥ 0: p is in the box
        at(p[a] - lo[a], na) * nb + at(p[b] - lo[b], nb)
    };
    let keys: Vec<u32> = points.iter().map(|p| square(p) as u32).collect();
    let Buckets { start, sorted, .. } = Buckets::new(points, keys, na * nb);
    // the pairs within squares: past a few per point, the points crowd some squares
    let pairs: usize = start.windows(2).map(|w| ((w[1] - w[0]) as usize).pow(2) / 2).sum();
    if pairs > MOST_PAIRS_PER_POINT * n {
        return None;
    }
    let at =
        |i: usize, j: usize| &sorted[start[i * nb + j] as usize..start[i * nb + j + 1] as usize];
    // each row of squares with itself and the next, the rows in parallel
    let row = |i: usize| {
        let mut best = f64::INFINITY;
        for j in 0..nb {
            let here = at(i, j);
            if here.is_empty() {
                continue;
            }
            best = best.min(closest_within(here));
            // the forward half of the eight neighbours: each pair of squares once
            let mut there: [&[Vec3]; 4] = [&[]; 4];
            if j + 1 < nb {
                there[0] = at(i, j + 1);
            }
            if i + 1 < na {
                there[1] = at(i + 1, j);
                if j > 0 {
                    there[2] = at(i + 1, j - 1);
                }
                if j + 1 < nb {
                    there[3] = at(i + 1, j + 1);
                }
            }
            for other in there {
                best = best.min(closest_between(here, other));
            }
        }
        best
    };
    use rayon::prelude::*;
    let best = (0..na).into_par_iter().with_min_len(8).map(row).reduce(|| f64::INFINITY, f64::min);
    let best = best.sqrt();
    (best < h).then_some(best)
}

/// Most pairs per point within the plane's squares before [`in_the_plane`] declines.
const MOST_PAIRS_PER_POINT: usize = 8;

fn brute_force(points: &[Vec3]) -> f64 {
    closest_within(points).sqrt()
}

/// The least squared distance between two of `points` (+∞ for fewer than two).
fn closest_within(points: &[Vec3]) -> f64 {
    let mut best = f64::INFINITY;
    for (k, p) in points.iter().enumerate() {
        best = best.min(closest_between(std::slice::from_ref(p), &points[k + 1..]));
    }
    best
}

/// The least squared distance from one of `a` to one of `b` (+∞ if either is empty).
fn closest_between(a: &[Vec3], b: &[Vec3]) -> f64 {
    let mut best = f64::INFINITY;
    for p in a {
        for q in b {
            best = best.min((p - q).norm_squared());
        }
    }
    best
}

/// Points bucketed by a counting sort on their keys (each below the number of buckets):
/// bucket k's points are `sorted[start[k]..start[k + 1]]`, and `keys` are their keys in
/// that order.
struct Buckets {
    start: Vec<u32>,
    sorted: Vec<Vec3>,
    keys: Vec<u32>,
}

impl Buckets {
    fn new(points: &[Vec3], keys: Vec<u32>, buckets: usize) -> Self {
        // as in the coverage crate's `UnitGrid`: bucket k's count in slot k + 2, prefix
        // sums, then the scatter advances slot k + 1 from k's first place to k + 1's, so
        // that slots 0..=buckets are the starts
        let mut start = vec![0u32; buckets + 2];
        for &k in &keys {
            start[k as usize + 2] += 1;
        }
        for k in 2..start.len() {
            start[k] += start[k - 1];
        }
        let mut sorted = vec![Vec3::zeros(); points.len()];
        let mut sorted_keys = vec![0u32; points.len()];
        for (p, &k) in points.iter().zip(&keys) {
            let at = &mut start[k as usize + 1];
            (sorted[*at as usize], sorted_keys[*at as usize]) = (*p, k);
            *at += 1;
        }
        start.pop();
        Buckets { start, sorted, keys: sorted_keys }
    }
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

/// Most grid cells per point: a sparser grid (points along a line or a plane edge-on)
/// gets a larger h instead, which only puts more points in each cell.
const MOST_CELLS_PER_POINT: usize = 16;

/// The points bucketed in a dense grid of cubes of side `h` over their bounding box, by
/// a counting sort: the points of cell c are `sorted[start[c]..start[c + 1]]`.
struct Grid {
    h: f64,
    dims: [usize; 3],
    start: Vec<u32>,
    sorted: Vec<Vec3>,
    /// The cells that hold a point, in increasing order.
    occupied: Vec<u32>,
}

impl Grid {
    /// The grid of side `h`, or of the least doubling of `h` that keeps it within
    /// [`MOST_CELLS_PER_POINT`].
    fn new(points: &[Vec3], lo: &Vec3, ext: &Vec3, mut h: f64) -> Self {
        let most = MOST_CELLS_PER_POINT * points.len() + 4096;
        let dims = loop {
            // saturating: a huge extent in h counts as too many cells, and h doubles
            let dim = |e: f64| ((e / h) as usize).saturating_add(1);
            let dims = [dim(ext.x), dim(ext.y), dim(ext.z)];
            let total = dims.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
            if total.is_some_and(|t| t <= most) {
                break dims;
            }
            h *= 2.0;
        };
        let index = |p: &Vec3| {
            let q = (p - lo) / h;
            let at = |v: f64, d: usize| (v as usize).min(d - 1); // v ≥ 0: p is in the box
            ((at(q.x, dims[0]) * dims[1] + at(q.y, dims[1])) * dims[2] + at(q.z, dims[2])) as u32
        };
        let cells: Vec<u32> = points.iter().map(index).collect();
        let Buckets { start, sorted, keys } =
            Buckets::new(points, cells, dims[0] * dims[1] * dims[2]);
        // the occupied cells from the sorted points: O(N), not a scan of every cell
        let mut occupied = keys;
        occupied.dedup();
        Grid { h, dims, start, sorted, occupied }
    }

    /// The points of cell `(x, y, z)`, none outside the grid.
    fn points_at(&self, x: i64, y: i64, z: i64) -> &[Vec3] {
        let inside = |v: i64, d: usize| (0..d as i64).contains(&v);
        if !(inside(x, self.dims[0]) && inside(y, self.dims[1]) && inside(z, self.dims[2])) {
            return &[];
        }
        let c = (x as usize * self.dims[1] + y as usize) * self.dims[2] + z as usize;
        &self.sorted[self.start[c] as usize..self.start[c + 1] as usize]
    }

    /// The smallest distance if some pair is closer than h: each occupied cell is
    /// compared with itself and its forward neighbours, the cells in parallel. The minimum
    /// does not depend on the order, so the result is exact and deterministic.
    fn closest_pair_below_h(&self) -> Option<f64> {
        let (ny, nz) = (self.dims[1] as u32, self.dims[2] as u32);
        let closest_from = |&c: &u32| {
            let (x, y, z) = (i64::from(c / (ny * nz)), i64::from(c / nz % ny), i64::from(c % nz));
            let here = self.points_at(x, y, z);
            let mut best = closest_within(here);
            for (dx, dy, dz) in FORWARD {
                best = best.min(closest_between(here, self.points_at(x + dx, y + dy, z + dz)));
            }
            best
        };
        use rayon::prelude::*;
        let best = self
            .occupied
            .par_iter()
            .with_min_len(256)
            .map(closest_from)
            .reduce(|| f64::INFINITY, f64::min)
            .sqrt();
        (best < self.h).then_some(best)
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

    /// Uniform numbers in [0, 1) from a xorshift generator seeded with `state`.
    fn xorshift(mut state: u64) -> impl FnMut() -> f64 {
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn thousands_of_points_match_brute_force() {
        // a dome-like shell of 3000 points: many occupied cells, several passes of h
        let mut rnd = xorshift(0x9e37_79b9_7f4a_7c15_u64);
        let points: Vec<Vec3> = (0..3000)
            .map(|_| {
                let (z, az) = (rnd(), std::f64::consts::TAU * rnd());
                let s = (1.0 - z * z).sqrt();
                Vec3::new(s * az.cos(), s * az.sin(), z) * (20.0 + rnd())
            })
            .collect();
        assert_eq!(min_separation(&points), brute_force(&points));
    }

    /// A dome's points are searched in the plane, and give the brute force's minimum; a
    /// cylinder's wall, which the plane sees edge-on (its points crowd a ring of
    /// squares), is left to the 3D grid, which gives it too.
    #[test]
    fn a_dome_is_searched_in_the_plane_and_a_wall_seen_edge_on_in_3d() {
        let mut rnd = xorshift(0x2545_f491_4f6c_dd1d_u64);
        let dome: Vec<Vec3> = (0..4000)
            .map(|k| {
                let z = 1.0 - 0.99 * (k as f64 + 0.5) / 4000.0;
                let (s, az) = ((1.0 - z * z).sqrt(), k as f64 * 2.399_963_229_728_653);
                Vec3::new(s * az.cos(), s * az.sin(), z) * (100.0 + 0.01 * rnd())
            })
            .collect();
        let wall: Vec<Vec3> = (0..4000)
            .map(|_| {
                let az = std::f64::consts::TAU * rnd();
                Vec3::new(100.0 * az.cos(), 100.0 * az.sin(), 90.0 * rnd())
            })
            .collect();
        for (points, planar) in [(&dome, true), (&wall, false)] {
            let (lo, hi) = points.iter().fold(
                (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)),
                |(lo, hi), p| (lo.inf(p), hi.sup(p)),
            );
            let exact = brute_force(points);
            assert_eq!(in_the_plane(points, &lo, &(hi - lo)).is_some(), planar);
            if planar {
                assert_eq!(in_the_plane(points, &lo, &(hi - lo)), Some(exact));
            }
            assert_eq!(min_separation(points), exact);
        }
    }

    #[test]
    fn points_on_a_line_get_a_coarser_grid_not_a_huge_one() {
        // a flat bounding box: the first h is ~1e-9 of the extent, a grid of 1e9 cells
        let points: Vec<Vec3> = (0..1000)
            .map(|k| Vec3::new((k * k % 997) as f64 + 0.001 * k as f64, 0.0, 0.0))
            .collect();
        let ext = Vec3::new(997.0, 0.0, 0.0);
        for h in [2e-6, 1e-300] {
            // 1e-300: 1e303 cells along x, more than usize holds
            let grid = Grid::new(&points, &Vec3::zeros(), &ext, h);
            assert!(grid.start.len() <= MOST_CELLS_PER_POINT * points.len() + 4097, "h = {h}");
        }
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
