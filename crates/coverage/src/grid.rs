//! A uniform 3D grid over unit vectors, for finding every site within a chord radius.
//!
//! Built by counting sort in O(N); a query visits the bins overlapping the cube around
//! the query point. The swarm path gathers candidates in growing shells until the cell's
//! security radius is covered (see [`crate::cell`]).

use crate::geometry::Vec3;

#[derive(Debug, Clone)]
pub(crate) struct UnitGrid {
    dim: usize,
    inv_h: f64,
    /// `start[b]..start[b+1]` index `order` (and `sorted`) for bin b.
    start: Vec<u32>,
    order: Vec<u32>,
    /// The sites in `order`'s order, so that a query reads them contiguously.
    sorted: Vec<Vec3>,
}

impl UnitGrid {
    /// A grid with ~3 sites per occupied bin.
    pub fn new(units: &[Vec3]) -> Self {
        let n = units.len().max(1) as f64;
        let h = (6.0 * std::f64::consts::PI / n).sqrt().clamp(2.0 / 128.0, 2.0);
        let dim = (2.0 / h).ceil().max(1.0) as usize;
        let inv_h = dim as f64 / 2.0;
        let bins = dim * dim * dim;
        // counting sort: bin b's count goes to slot b + 2, so that after the prefix sums
        // slot b + 1 is bin b's first place, which the scatter advances to bin b + 1's:
        // slots 0..=bins are then the bins' starts, with no second copy of the counts
        let mut slots = vec![0u32; bins + 2];
        let keys: Vec<u32> = units.iter().map(|u| Self::key(dim, inv_h, u) as u32).collect();
        for &k in &keys {
            slots[k as usize + 2] += 1;
        }
        for b in 2..bins + 2 {
            slots[b] += slots[b - 1];
        }
        let mut order = vec![0u32; units.len()];
        for (i, &k) in keys.iter().enumerate() {
            let at = &mut slots[k as usize + 1];
            order[*at as usize] = i as u32;
            *at += 1;
        }
        slots.truncate(bins + 1);
        let sorted = order.iter().map(|&i| units[i as usize]).collect();
        UnitGrid { dim, inv_h, start: slots, order, sorted }
    }

    fn coord(dim: usize, inv_h: f64, x: f64) -> usize {
        // `as` truncates, which is the floor of a value ≥ 0 (and maps NaN to 0)
        (((x + 1.0) * inv_h).max(0.0) as usize).min(dim - 1)
    }

    fn key(dim: usize, inv_h: f64, u: &Vec3) -> usize {
        let (i, j, k) = (
            Self::coord(dim, inv_h, u.x),
            Self::coord(dim, inv_h, u.y),
            Self::coord(dim, inv_h, u.z),
        );
        (i * dim + j) * dim + k
    }

    /// Every site with `inner < ‖u_j − u‖ ≤ outer`, as (index, chord²).
    pub fn shell(
        &self,
        units: &[Vec3],
        u: &Vec3,
        inner: f64,
        outer: f64,
        out: &mut Vec<(u32, f64)>,
    ) {
        if outer >= 2.0 {
            let all = units.iter().enumerate().map(|(j, v)| (j as u32, v));
            push_in_shell(u, inner, outer, all, out);
            return;
        }
        let lo = |x: f64| Self::coord(self.dim, self.inv_h, x - outer);
        let hi = |x: f64| Self::coord(self.dim, self.inv_h, x + outer);
        for i in lo(u.x)..=hi(u.x) {
            for j in lo(u.y)..=hi(u.y) {
                let row = (i * self.dim + j) * self.dim;
                let (k0, k1) = (row + lo(u.z), row + hi(u.z));
                let (s, e) = (self.start[k0] as usize, self.start[k1 + 1] as usize);
                let bins = self.order[s..e].iter().copied().zip(&self.sorted[s..e]);
                push_in_shell(u, inner, outer, bins, out);
            }
        }
    }
}

/// Appends to `out` every one of `sites` (index, unit vector) with
/// `inner < ‖v − u‖ ≤ outer`, as (index, chord²); a negative `inner` keeps u itself. Every
/// site is written, and kept by advancing the end past it: no branch on a comparison that
/// goes either way (a third of a grid query's sites pass).
#[inline(always)]
pub(crate) fn push_in_shell<'a>(
    u: &Vec3,
    inner: f64,
    outer: f64,
    sites: impl ExactSizeIterator<Item = (u32, &'a Vec3)>,
    out: &mut Vec<(u32, f64)>,
) {
    let (inner2, outer2) = (if inner < 0.0 { -1.0 } else { inner * inner }, outer * outer);
    let mut end = out.len();
    out.resize(end + sites.len(), (0, 0.0));
    for (idx, v) in sites {
        let d2 = (v - u).norm_squared();
        out[end] = (idx, d2);
        end += usize::from(d2 > inner2 && d2 <= outer2);
    }
    out.truncate(end);
}
