//! The per-node integrands of [`crate::integrals`], laid out as structure-of-arrays
//! chunks so that the loops have no branch and vectorize.
//!
//! The kernels are those of `Kernel::with_terms` (the tests' scalar reference): on a
//! cell under 17.5° (every cell of N ≳ 30) every node has sin²θ <
//! [`Kernel::SERIES_MAX_SIN2`] and the series alone is used (no atan, no division):
//! k = Σ cₙ xⁿ with x = ‖v‖², θ = ‖v‖k, dk/ds = −2s dk/dx.
//! On larger cells the closed forms are computed too and picked per lane. h = s k and
//! dh/ds = k + s dk/ds. The values and the order of the sums are fixed, so results do not
//! depend on the vector width.

// Lane loops index several structure-of-arrays columns in step.
#![allow(clippy::needless_range_loop)]

use crate::density::Lanes;
use crate::fastmath::{dot3, inv_norm};
use crate::geometry::{Kernel, Vec3, kernel_dk_given, theta_over_sin_given};
use crate::quadrature::{MAX_NODES, RuleLanes};

/// Nodes per chunk: two AVX2 vectors, four SSE2 ones.
pub(crate) const CHUNK: usize = crate::density::LANES;

/// Σ of one chunk in a fixed order (a tree, as a vector unit would add it).
#[cfg(test)]
fn sum_chunk(a: &[f64; CHUNK]) -> f64 {
    let b = [a[0] + a[4], a[1] + a[5], a[2] + a[6], a[3] + a[7]];
    (b[0] + b[2]) + (b[1] + b[3])
}

/// Every column's value at one lane, as the product of two factors (`Factors::of` for a
/// value that is no product): [`pair_sums`] adds one lane's product to the other's in
/// one fused multiply-add.
pub(crate) struct Factors<const K: usize>(pub [f64; K], pub [f64; K]);

impl<const K: usize> Factors<K> {
    /// Plain values (each times 1, which the fused add does exactly).
    #[cfg(test)]
    pub fn of(values: [f64; K]) -> Self {
        Factors(values, [1.0; K])
    }

    /// Each column's product.
    #[inline(always)]
    fn products(&self) -> [f64; K] {
        std::array::from_fn(|c| self.0[c] * self.1[c])
    }
}

/// The first level of `sum_chunk`'s tree (the tests' reference) for every column of a
/// chunk, lane j + lane j + 4, from the columns' factors at each lane (`lane(i)`), the
/// low lane's product fused into the sum with the high lane's: computed two lanes at a
/// time, so that no chunk-sized table of values is built (and zeroed) first.
#[inline(always)]
fn pair_sums<const K: usize, L: Fn(usize) -> Factors<K>>(lane: L) -> [[f64; CHUNK / 2]; K] {
    let mut pairs = [[0.0; CHUNK / 2]; K];
    for j in 0..CHUNK / 2 {
        let (Factors(la, lb), Factors(ha, hb)) = (lane(j), lane(j + CHUNK / 2));
        for c in 0..K {
            pairs[c][j] = la[c].mul_add(lb[c], ha[c] * hb[c]);
        }
    }
    pairs
}

/// `acc[..used] +=` the chunk sums from [`pair_sums`]: the rest of `sum_chunk`'s tree.
#[inline(always)]
fn add_pair_sums<const K: usize>(pairs: &[[f64; CHUNK / 2]; K], used: usize, acc: &mut [f64; K]) {
    for (a, p) in acc.iter_mut().zip(pairs).take(used) {
        *a += (p[0] + p[2]) + (p[1] + p[3]);
    }
}

/// Where a chunk's column values go: summed over the chunk at once (`[f64; K]`, the
/// region path, which needs each triangle's value), or kept per lane over many chunks
/// ([`LaneSums`], a pass over trusted triangles, which needs only the total).
pub(crate) trait ColumnSink<const K: usize> {
    /// Adds the first `used` columns of the values at each lane, `lane(i)`.
    fn add_lanes<L: Fn(usize) -> Factors<K>>(&mut self, lane: L, used: usize);
}

impl<const K: usize> ColumnSink<K> for [f64; K] {
    #[inline(always)]
    fn add_lanes<L: Fn(usize) -> Factors<K>>(&mut self, lane: L, used: usize) {
        add_pair_sums(&pair_sums(lane), used, self);
    }
}

/// Running sums of K columns over any number of chunks, kept per lane pair (the first
/// level of `sum_chunk`'s tree, lane j + lane j + 4) and added across the pairs once, at
/// the end ([`LaneSums::total`]): no horizontal sum per chunk, and the same result for
/// any vector width.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LaneSums<const K: usize>([[f64; CHUNK / 2]; K]);

impl<const K: usize> Default for LaneSums<K> {
    fn default() -> Self {
        LaneSums([[0.0; CHUNK / 2]; K])
    }
}

impl<const K: usize> LaneSums<K> {
    /// Each column summed over the lane pairs.
    #[inline(always)]
    pub fn total(&self) -> [f64; K] {
        self.0.map(|p| (p[0] + p[2]) + (p[1] + p[3]))
    }
}

impl<const K: usize> ColumnSink<K> for LaneSums<K> {
    #[inline(always)]
    fn add_lanes<L: Fn(usize) -> Factors<K>>(&mut self, lane: L, used: usize) {
        let pairs = pair_sums(lane);
        for (sum, pair) in self.0.iter_mut().zip(&pairs).take(used) {
            for j in 0..CHUNK / 2 {
                sum[j] += pair[j];
            }
        }
    }
}

/// The density (φ and ∂φ/∂t) at a chunk's lanes, for [`Chunk::placed`]: a trait rather
/// than a closure, so that its `#[inline(always)]` keeps it inside the caller's code
/// (compiled for the caller's vector features; a closure called from a loop over
/// triangles was not inlined there).
pub(crate) trait LaneDensity {
    fn sample(&self, lanes: &Lanes) -> ([f64; CHUNK], [f64; CHUNK]);
}

/// One chunk of nodes: u (unit), and the weighted density φ·w and ∂φ/∂t·w; lanes past
/// the chunk's length are u = +z with φ·w = 0, so they add nothing.
#[derive(Debug, Default)]
pub(crate) struct Chunk {
    x: [f64; CHUNK],
    y: [f64; CHUNK],
    z: [f64; CHUNK],
    phi: [f64; CHUNK],
    rate: [f64; CHUNK],
}

impl Chunk {
    /// Chunk `c` of the nodes `us`, with φ·w and ∂φ/∂t·w from `phi`, `rate` and `weights`.
    #[cfg(test)]
    pub fn load(c: usize, us: &[Vec3], weights: &[f64], phi: &[f64], rate: &[f64]) -> Self {
        let from = (c * CHUNK).min(us.len());
        let lanes = Lanes::load(&us[from..]);
        let at = |v: &[f64]| {
            let mut out = [0.0; CHUNK];
            for (o, x) in out.iter_mut().zip(v.iter().skip(from)) {
                *o = *x;
            }
            out
        };
        Chunk::weighted(&lanes, &at(weights), &at(phi), &at(rate))
    }

    /// The nodes of `lanes` with φ·w and ∂φ/∂t·w from their `weights`, `phi`, `rate`;
    /// lanes past `lanes.len` get φ·w = ∂φ/∂t·w = 0 (whatever φ is there).
    #[inline(always)]
    pub fn weighted(
        lanes: &Lanes,
        weights: &[f64; CHUNK],
        phi: &[f64; CHUNK],
        rate: &[f64; CHUNK],
    ) -> Self {
        let mut keep = [false; CHUNK];
        for (i, k) in keep.iter_mut().enumerate() {
            *k = i < lanes.len;
        }
        Chunk::weighted_where(lanes, weights, phi, rate, &keep)
    }

    /// [`Chunk::weighted`] with only the lanes where `keep` is set (the others get
    /// φ·w = ∂φ/∂t·w = 0 whatever φ is there).
    #[inline(always)]
    pub fn weighted_where(
        lanes: &Lanes,
        weights: &[f64; CHUNK],
        phi: &[f64; CHUNK],
        rate: &[f64; CHUNK],
        keep: &[bool; CHUNK],
    ) -> Self {
        let mut chunk = Chunk { x: lanes.x, y: lanes.y, z: lanes.z, ..Chunk::default() };
        for i in 0..CHUNK {
            // a bit mask rather than a select (φ may be infinite past the end)
            let mask = if keep[i] { u64::MAX } else { 0 };
            chunk.phi[i] = f64::from_bits((phi[i] * weights[i]).to_bits() & mask);
            chunk.rate[i] = f64::from_bits((rate[i] * weights[i]).to_bits() & mask);
        }
        chunk
    }

    /// Chunk `c` of `rule` placed on `tri` (half_det = [`crate::quadrature::half_det`] of
    /// it), with the density `phi_of` gives for the placed lanes: the same arithmetic,
    /// in the same order, as [`crate::quadrature::RuleLanes::place`] and
    /// [`Chunk::weighted`].
    #[inline(always)]
    pub fn placed<D: LaneDensity>(
        rule: &RuleLanes,
        c: usize,
        tri: &[Vec3; 3],
        half_det: f64,
        phi_of: &D,
    ) -> Self {
        let from = c * CHUNK;
        let len = rule.len.saturating_sub(from).min(CHUNK);
        let mut lanes = Lanes { x: [0.0; CHUNK], y: [0.0; CHUNK], z: [0.0; CHUNK], len };
        let mut weights = [0.0; CHUNK];
        let nodes = RuleSpan::<CHUNK>::at(rule, from);
        for i in 0..CHUNK {
            place_node(nodes.node(i), tri, half_det, &mut lanes, &mut weights, i);
        }
        let (phi, rate) = phi_of.sample(&lanes);
        Chunk::weighted(&lanes, &weights, &phi, &rate)
    }

    /// The nodes of `rule` from `from` on, half a chunk of them on each of two
    /// triangles (`first`, `second`, each with its half_det): the last, half-full chunks
    /// of a 12-node rule on two triangles in one. The same arithmetic per node as
    /// [`Chunk::placed`]; `from` + half a chunk must not pass the rule's end.
    #[inline(always)]
    pub fn placed_halves<D: LaneDensity>(
        rule: &RuleLanes,
        from: usize,
        first: (&[Vec3; 3], f64),
        second: (&[Vec3; 3], f64),
        phi_of: &D,
    ) -> Self {
        debug_assert!(from + CHUNK / 2 <= rule.len);
        let mut lanes = Lanes { x: [0.0; CHUNK], y: [0.0; CHUNK], z: [0.0; CHUNK], len: CHUNK };
        let mut weights = [0.0; CHUNK];
        let nodes = RuleSpan::<{ CHUNK / 2 }>::at(rule, from);
        for i in 0..CHUNK / 2 {
            place_node(nodes.node(i), first.0, first.1, &mut lanes, &mut weights, i);
            let j = i + CHUNK / 2;
            place_node(nodes.node(i), second.0, second.1, &mut lanes, &mut weights, j);
        }
        let (phi, rate) = phi_of.sample(&lanes);
        Chunk::weighted(&lanes, &weights, &phi, &rate)
    }

    /// s = u·site, v = u − s·site and the kernels θ², k, and when `DK` dk/ds (see
    /// [`Kernel`]; 0 otherwise): by the series with `terms` terms, and, when `exact`, by
    /// atan and division for every lane outside the series' range (selected per lane, as
    /// the tests' scalar reference `Kernel::with_terms` does).
    #[inline(always)]
    fn kernels<const DK: bool>(&self, site: &Vec3, terms: usize, exact: bool) -> Kernels {
        let mut out = Kernels::default();
        let mut x2 = [0.0; CHUNK];
        for i in 0..CHUNK {
            let s = dot3((self.x[i], self.y[i], self.z[i]), (site.x, site.y, site.z));
            out.s[i] = s;
            out.vx[i] = (-site.x).mul_add(s, self.x[i]);
            out.vy[i] = (-site.y).mul_add(s, self.y[i]);
            out.vz[i] = (-site.z).mul_add(s, self.z[i]);
            let v = (out.vx[i], out.vy[i], out.vz[i]);
            x2[i] = dot3(v, v);
        }
        let mut dk_dx = [0.0f64; CHUNK];
        let coeffs = Kernel::series_coefficients(terms);
        for (n, &c) in coeffs.iter().enumerate().rev() {
            for i in 0..CHUNK {
                out.k[i] = out.k[i].mul_add(x2[i], c);
            }
            if DK && n > 0 {
                let cn = c * n as f64;
                for i in 0..CHUNK {
                    dk_dx[i] = dk_dx[i].mul_add(x2[i], cn);
                }
            }
        }
        for i in 0..CHUNK {
            // θ = sinθ · k: θ² needs no square root
            out.theta2[i] = x2[i] * (out.k[i] * out.k[i]);
            if DK {
                out.dk[i] = -2.0 * out.s[i] * dk_dx[i];
            }
        }
        if exact {
            for i in 0..CHUNK {
                let (sin, cos) = (x2[i].sqrt(), out.s[i]);
                let theta = crate::fastmath::angle_of_norm(sin, cos);
                let k = theta_over_sin_given(theta, sin);
                let series = cos > 0.0 && x2[i] < Kernel::SERIES_MAX_SIN2;
                out.theta2[i] = if series { out.theta2[i] } else { theta * theta };
                out.k[i] = if series { out.k[i] } else { k };
                if DK {
                    let dk = kernel_dk_given(theta, sin, cos);
                    out.dk[i] = if series { out.dk[i] } else { dk };
                }
            }
        }
        out
    }
}

/// `N` consecutive nodes of a rule, copied out of its lanes at once: indexed one node
/// at a time (each index clamped to the lanes), the loads were a scalar load and an
/// insert per node and column.
struct RuleSpan<const N: usize> {
    l0: [f64; N],
    l1: [f64; N],
    l2: [f64; N],
    w: [f64; N],
}

impl<const N: usize> RuleSpan<N> {
    /// The nodes `from`..`from + N` of `rule` (the lanes' last `N` when that passes
    /// their end, which no caller asks for: a rule's chunks lie within its lanes).
    #[inline(always)]
    fn at(rule: &RuleLanes, from: usize) -> Self {
        let from = from.min(MAX_NODES - N);
        let span = |column: &[f64; MAX_NODES]| -> [f64; N] {
            std::array::from_fn(|i| column[from..from + N][i])
        };
        RuleSpan { l0: span(&rule.l0), l1: span(&rule.l1), l2: span(&rule.l2), w: span(&rule.w) }
    }

    /// Node `i`'s barycentric coordinates and weight.
    #[inline(always)]
    fn node(&self, i: usize) -> ([f64; 3], f64) {
        ([self.l0[i], self.l1[i], self.l2[i]], self.w[i])
    }
}

/// One node of a rule, `([λ₀, λ₁, λ₂], weight)`, on `tri` (radially projected, weighted
/// by the area element) into lane `i`: as [`crate::quadrature::RuleLanes::place`]
/// computes it.
#[inline(always)]
fn place_node(
    ([l0, l1, l2], w): ([f64; 3], f64),
    [a, b, t]: &[Vec3; 3],
    half_det: f64,
    lanes: &mut Lanes,
    weights: &mut [f64; CHUNK],
    i: usize,
) {
    let x = dot3((a.x, b.x, t.x), (l0, l1, l2));
    let y = dot3((a.y, b.y, t.y), (l0, l1, l2));
    let z = dot3((a.z, b.z, t.z), (l0, l1, l2));
    let inv = inv_norm((x, y, z));
    (lanes.x[i], lanes.y[i], lanes.z[i]) = (x * inv, y * inv, z * inv);
    weights[i] = w * half_det * inv * inv * inv;
}

#[derive(Debug, Default)]
struct Kernels {
    s: [f64; CHUNK],
    vx: [f64; CHUNK],
    vy: [f64; CHUNK],
    vz: [f64; CHUNK],
    /// θ² (the cost's g²/r²).
    theta2: [f64; CHUNK],
    k: [f64; CHUNK],
    dk: [f64; CHUNK],
}

/// Columns of [`crate::integrals`]' area integrand (see its index constants).
pub(crate) const AREA_K: usize = 19;

/// Which optional parts of the area integrand a law needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct AreaParts {
    /// k∂φ/∂t v and h∂φ/∂t (∂c/∂t: TVD laws).
    pub rate: bool,
    /// k'φ vvᵀ and h'φ v (∂c/∂p: TVD-D1, Dn, C).
    pub jacobian: bool,
    /// Some node may lie outside the kernel series' range (a cell over 17.5°).
    pub exact: bool,
}

/// `acc +=` the area integrand summed over one chunk: φ, hφ, kφv (T), θ²φ, k∂φ/∂t v,
/// h∂φ/∂t, k'φ vvᵀ (6, symmetric), h'φ v — the order of `integrals`' constants. Parts
/// not in `parts` are left as they are.
#[inline(always)]
pub(crate) fn accumulate_area<S: ColumnSink<AREA_K>>(
    chunk: &Chunk,
    site: &Vec3,
    terms: usize,
    parts: AreaParts,
    acc: &mut S,
) {
    let kern = if parts.jacobian {
        chunk.kernels::<true>(site, terms, parts.exact)
    } else {
        chunk.kernels::<false>(site, terms, parts.exact)
    };
    match (parts.jacobian, parts.rate) {
        (true, _) => area_columns::<true, S>(chunk, &kern, AREA_K, acc),
        (false, true) => area_columns::<false, S>(chunk, &kern, 10, acc),
        (false, false) => area_columns::<false, S>(chunk, &kern, 6, acc),
    }
}

/// `acc[..used] +=` the first `used` columns of [`accumulate_area`], all in one loop over
/// the lanes (their values loaded once); the Jacobian's 9 only when `JACOBIAN` (then
/// `used` = [`AREA_K`]). Lloyd needs 6, TVD-D0 the rate's 4 more.
#[inline(always)]
fn area_columns<const JACOBIAN: bool, S: ColumnSink<AREA_K>>(
    chunk: &Chunk,
    kern: &Kernels,
    used: usize,
    acc: &mut S,
) {
    let lane = |i: usize| {
        let (s, k, phi, rate) = (kern.s[i], kern.k[i], chunk.phi[i], chunk.rate[i]);
        let (vx, vy, vz) = (kern.vx[i], kern.vy[i], kern.vz[i]);
        let theta2 = kern.theta2[i];
        let h = s * k;
        let (kphi, krate) = (k * phi, k * rate);
        let (mut a, mut b) = ([0.0; AREA_K], [0.0; AREA_K]);
        a[..10].copy_from_slice(&[phi, h, kphi, kphi, kphi, theta2, krate, krate, krate, h]);
        b[..10].copy_from_slice(&[1.0, phi, vx, vy, vz, phi, vx, vy, vz, rate]);
        if JACOBIAN {
            let dk = kern.dk[i];
            let dkphi = dk * phi;
            let dhphi = (k + s * dk) * phi;
            let Factors(oa, ob) = outer_and_scaled(dkphi, dhphi, (vx, vy, vz));
            a[10..].copy_from_slice(&oa);
            b[10..].copy_from_slice(&ob);
        }
        Factors(a, b)
    };
    acc.add_lanes(lane, used);
}

/// Columns of the arc integrand on the bisector shared with a neighbour j: kφ vvᵀ (6,
/// symmetric), hφ v and hφ s. On the bisector u·n_j = u·site = s, so the tangent part
/// at the neighbour is P_j u = u − s n_j = v + s (site − n_j), and the neighbour's
/// columns of eqs 22–23, kφ v (P_j u)ᵀ and hφ P_j u, are these three sums combined with
/// site − n_j once per arc (see `integrals`): the lanes need not know the neighbour.
pub(crate) const ARC_K: usize = 10;

/// `acc +=` the arc integrand summed over one chunk: kφ vvᵀ (6), hφ v, hφ s.
#[inline(always)]
pub(crate) fn accumulate_arc(
    chunk: &Chunk,
    site: &Vec3,
    terms: usize,
    exact: bool,
    acc: &mut [f64; ARC_K],
) {
    let kern = chunk.kernels::<false>(site, terms, exact);
    arc_columns(chunk, &kern, acc);
}

/// [`accumulate_arc`] of one chunk of nodes under two weightings, `first` and
/// `second` (the same nodes, φ·w differing): the kernels are computed once.
#[inline(always)]
pub(crate) fn accumulate_arc_twice(
    first: (&Chunk, &mut [f64; ARC_K]),
    second: (&Chunk, &mut [f64; ARC_K]),
    site: &Vec3,
    terms: usize,
    exact: bool,
) {
    let kern = first.0.kernels::<false>(site, terms, exact);
    arc_columns(first.0, &kern, first.1);
    arc_columns(second.0, &kern, second.1);
}

/// The columns of [`accumulate_arc`] from the chunk's φ·w and its nodes' kernels.
#[inline(always)]
fn arc_columns(chunk: &Chunk, kern: &Kernels, acc: &mut [f64; ARC_K]) {
    add_pair_sums(&pair_sums(|i| arc_lane(chunk, kern, i)), ARC_K, acc);
}

/// The arc integrand's columns at each lane of one chunk, column by column: for arcs
/// packed several to a chunk, whose lanes are summed arc by arc.
#[inline(always)]
pub(crate) fn arc_lanes(
    chunk: &Chunk,
    site: &Vec3,
    terms: usize,
    exact: bool,
) -> [[f64; CHUNK]; ARC_K] {
    let kern = chunk.kernels::<false>(site, terms, exact);
    let mut out = [[0.0; CHUNK]; ARC_K];
    for i in 0..CHUNK {
        for (column, v) in out.iter_mut().zip(arc_lane(chunk, &kern, i).products()) {
            column[i] = v;
        }
    }
    out
}

/// Lane `i`'s columns of [`accumulate_arc`], as factors.
#[inline(always)]
fn arc_lane(chunk: &Chunk, kern: &Kernels, i: usize) -> Factors<ARC_K> {
    let v = (kern.vx[i], kern.vy[i], kern.vz[i]);
    let kphi = kern.k[i] * chunk.phi[i];
    let hphi = kern.s[i] * kern.k[i] * chunk.phi[i];
    let Factors([a0, a1, a2, a3, a4, a5, b0, b1, b2], [c0, c1, c2, c3, c4, c5, d0, d1, d2]) =
        outer_and_scaled(kphi, hphi, v);
    Factors(
        [a0, a1, a2, a3, a4, a5, b0, b1, b2, hphi],
        [c0, c1, c2, c3, c4, c5, d0, d1, d2, kern.s[i]],
    )
}

/// a vvᵀ (its 6 upper entries, row by row) and b v, as factors: the shape of the
/// Jacobian's columns on triangles (k'φ, h'φ) and on arcs (kφ, hφ).
#[inline(always)]
fn outer_and_scaled(a: f64, b: f64, (vx, vy, vz): (f64, f64, f64)) -> Factors<9> {
    Factors(
        [a, a, a, a, a, a, b, b, b],
        [vx * vx, vx * vy, vx * vz, vy * vy, vy * vz, vz * vz, vx, vy, vz],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::density::{Density, DensityField, FrozenDensity, FrozenField, Hotspot};
    use crate::geometry::Spherical;
    use crate::quadrature::RuleLanes;
    use crate::simd::{NodeWork, vectorized};

    /// Density, area and arc integrands of one rule's worth of nodes.
    struct Work<'a> {
        density: &'a FrozenField,
        site: Vec3,
        us: &'a [Vec3],
        weights: &'a [f64],
        exact: bool,
    }

    impl NodeWork for Work<'_> {
        type Output = (Vec<u64>, Vec<u64>);
        #[inline(always)]
        fn run(self) -> (Vec<u64>, Vec<u64>) {
            let n = self.us.len();
            let (mut phi, mut rate) = ([0.0; 16], [0.0; 16]);
            self.density.sample_many(self.us, 0.3, true, &mut phi[..n], &mut rate[..n]);
            let (mut area, mut arc, mut light) = ([0.0; AREA_K], [0.0; ARC_K], [0.0; AREA_K]);
            for c in 0..n.div_ceil(CHUNK) {
                let chunk = Chunk::load(c, self.us, self.weights, &phi, &rate);
                accumulate_area(
                    &chunk,
                    &self.site,
                    6,
                    AreaParts { rate: true, jacobian: true, exact: self.exact },
                    &mut area,
                );
                accumulate_arc(&chunk, &self.site, 6, self.exact, &mut arc);
                let d0 = AreaParts { rate: true, jacobian: false, exact: self.exact };
                accumulate_area(&chunk, &self.site, 6, d0, &mut light);
            }
            assert_eq!(light[..10], area[..10], "the TVD-D0 path sums the same columns");
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let sampled: Vec<f64> = phi.iter().chain(&rate).copied().collect();
            (bits(&sampled), bits(&area.iter().chain(&arc).copied().collect::<Vec<_>>()))
        }
    }

    /// Lane pairs, then their tree, add each column in [`sum_chunk`]'s order.
    #[test]
    fn pair_sums_are_the_chunk_sums() {
        let mut rnd = crate::testing::uniform(0x2545_f491_4f6c_dd1d);
        for _ in 0..200 {
            // magnitudes 1e-8..1e8 and both signs, so that another order would round
            // differently
            let cols: [[f64; CHUNK]; 5] = std::array::from_fn(|_| {
                std::array::from_fn(|_| (rnd() - 0.5) * 10f64.powf(16.0 * rnd() - 8.0))
            });
            let lane = |i: usize| Factors::of(std::array::from_fn::<f64, 5, _>(|c| cols[c][i]));
            let start = std::array::from_fn::<f64, 5, _>(|c| cols[c][0] * 0.3);
            let (mut paired, mut summed) = (start, start);
            add_pair_sums(&pair_sums(lane), 4, &mut paired);
            for (a, col) in summed.iter_mut().zip(&cols).take(4) {
                *a += sum_chunk(col);
            }
            assert_eq!(paired.map(f64::to_bits), summed.map(f64::to_bits));
        }
    }

    /// Lane-pair running sums over many chunks add each column's lanes in a fixed order:
    /// pair j over the chunks, then the pairs' tree; unused columns stay zero.
    #[test]
    fn lane_sums_add_pairs_over_chunks_then_the_tree() {
        let mut rnd = crate::testing::uniform(0x6c07_8965_5c4f_1b2d);
        for chunks in [1usize, 2, 7] {
            let cols: Vec<[[f64; CHUNK]; 5]> = (0..chunks)
                .map(|_| {
                    std::array::from_fn(|_| {
                        std::array::from_fn(|_| (rnd() - 0.5) * 10f64.powf(16.0 * rnd() - 8.0))
                    })
                })
                .collect();
            let mut sums = LaneSums::<5>::default();
            for chunk in &cols {
                sums.add_lanes(|i| Factors::of(std::array::from_fn(|c| chunk[c][i])), 4);
            }
            let mut expected = [0.0; 5];
            for (c, e) in expected.iter_mut().enumerate().take(4) {
                let mut pairs = [0.0; CHUNK / 2];
                for chunk in &cols {
                    for (j, p) in pairs.iter_mut().enumerate() {
                        *p += chunk[c][j] + chunk[c][j + CHUNK / 2];
                    }
                }
                *e = (pairs[0] + pairs[2]) + (pairs[1] + pairs[3]);
            }
            assert_eq!(sums.total().map(f64::to_bits), expected.map(f64::to_bits));
        }
    }

    #[test]
    fn the_vectorized_build_gives_the_same_bits() {
        let field = DensityField {
            floor: 0.05,
            hotspots: vec![
                Hotspot {
                    polar_rate: 0.02,
                    azimuth_rate: -0.3,
                    a: 0.5,
                    f: 0.2,
                    ..Hotspot::fixed(Spherical { polar: 0.7, azimuth: -0.8 }, 2.2, 10.0)
                },
                Hotspot::fixed(Spherical { polar: 0.2, azimuth: 2.0 }, 0.3, 4.0),
            ],
        };
        let density = field.freeze(8.0, 1.3);
        let mut rnd = crate::testing::uniform(0x9e37_79b9_7f4a_7c15);
        let site = Spherical { polar: 0.5, azimuth: 0.4 }.unit();
        // cells under 17.5° (series kernels) and larger ones (closed forms too)
        for (spread, exact) in [(0.2, false), (2.0, true)] {
            for n in [1, 5, 7, 8, 13, 16] {
                let us: Vec<Vec3> = (0..n)
                    .map(|_| {
                        let d = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * spread;
                        (site + d).normalize()
                    })
                    .collect();
                let weights: Vec<f64> = (0..n).map(|_| rnd()).collect();
                let work = || Work { density: &density, site, us: &us, weights: &weights, exact };
                let (plain, fast) = (work().run(), vectorized(work()));
                assert_eq!(plain, fast, "{n} nodes: the AVX2 build differs from the baseline");
                assert!(plain.1.iter().any(|&b| f64::from_bits(b) != 0.0));
            }
        }
    }

    /// Nodes placed in lanes ([`Chunk::placed`]) are those of the scalar reference
    /// ([`RuleLanes::place`], then [`Chunk::weighted`]) bit for bit, in the baseline
    /// and in the AVX2 build.
    struct Placed<'a> {
        rule: &'a RuleLanes,
        tri: [Vec3; 3],
        density: &'a FrozenField,
    }

    impl LaneDensity for Placed<'_> {
        #[inline(always)]
        fn sample(&self, lanes: &Lanes) -> ([f64; CHUNK], [f64; CHUNK]) {
            self.density.sample_lanes(lanes, 0.3, true)
        }
    }

    impl NodeWork for Placed<'_> {
        type Output = Vec<u64>;
        #[inline(always)]
        fn run(self) -> Vec<u64> {
            let half_det = crate::quadrature::half_det(&self.tri);
            let mut bits = Vec::new();
            for c in 0..self.rule.len.div_ceil(CHUNK) {
                let chunk = Chunk::placed(self.rule, c, &self.tri, half_det, &self);
                for v in [chunk.x, chunk.y, chunk.z, chunk.phi, chunk.rate] {
                    bits.extend(v.iter().map(|x| x.to_bits()));
                }
            }
            bits
        }
    }

    #[test]
    fn nodes_placed_in_lanes_are_the_scalar_placement() {
        let field = DensityField {
            floor: 0.05,
            hotspots: vec![Hotspot {
                azimuth_rate: -0.3,
                ..Hotspot::fixed(Spherical { polar: 0.7, azimuth: -0.8 }, 2.2, 10.0)
            }],
        };
        let density = field.freeze(8.0, 1.3);
        let rules = crate::quadrature::Rules::get();
        let tri = [
            Spherical { polar: 0.5, azimuth: 0.4 }.unit(),
            Spherical { polar: 0.58, azimuth: 0.45 }.unit(),
            Spherical { polar: 0.52, azimuth: 0.55 }.unit(),
        ];
        for rule in [&rules.low, &rules.high] {
            let (us, weights) = rule.place(&tri);
            let mut reference = Vec::new();
            for c in 0..rule.len.div_ceil(CHUNK) {
                let from = c * CHUNK;
                let lanes = Lanes::load(&us[from..rule.len]);
                let (phi, rate) = density.sample_lanes(&lanes, 0.3, true);
                let mut w = [0.0; CHUNK];
                w.copy_from_slice(&weights[from..from + CHUNK]);
                let chunk = Chunk::weighted(&lanes, &w, &phi, &rate);
                for v in [chunk.x, chunk.y, chunk.z, chunk.phi, chunk.rate] {
                    reference.extend(v.iter().map(|x| x.to_bits()));
                }
            }
            let work = || Placed { rule, tri, density: &density };
            // lanes past the rule's end differ (+z against a corner) but weigh nothing
            let live = |bits: Vec<u64>| -> Vec<u64> {
                bits.chunks(CHUNK)
                    .enumerate()
                    .flat_map(|(k, lane)| {
                        let chunk = k / 5;
                        let n = rule.len.saturating_sub(chunk * CHUNK).min(CHUNK);
                        lane[..n].to_vec()
                    })
                    .collect()
            };
            let (plain, fast) = (live(work().run()), live(vectorized(work())));
            assert_eq!(plain, live(reference), "{} nodes: placed ≠ scalar reference", rule.len);
            assert_eq!(plain, fast, "{} nodes: the AVX2 build differs", rule.len);
        }
    }

    #[test]
    fn chunk_kernels_agree_with_the_scalar_kernel() {
        let mut rnd = crate::testing::uniform(0x2545_f491_4f6c_dd1d);
        let site = Spherical { polar: 0.5, azimuth: 0.4 }.unit();
        let mut worst = 0.0f64;
        for spread in [1e-4, 0.05, 0.3, 1.0, 3.0] {
            let mut chunk = Chunk::default();
            for i in 0..CHUNK {
                let d = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * spread;
                let u = (site + d).normalize();
                (chunk.x[i], chunk.y[i], chunk.z[i]) = (u.x, u.y, u.z);
            }
            let kern = chunk.kernels::<true>(&site, 15, true);
            for i in 0..CHUNK {
                let u = Vec3::new(chunk.x[i], chunk.y[i], chunk.z[i]);
                // the lanes' arithmetic for s and v, whose cancellation near the site
                // would otherwise dominate
                let s = dot3((u.x, u.y, u.z), (site.x, site.y, site.z));
                let v = Vec3::new(
                    (-site.x).mul_add(s, u.x),
                    (-site.y).mul_add(s, u.y),
                    (-site.z).mul_add(s, u.z),
                );
                let reference =
                    Kernel::with_terms(s, dot3((v.x, v.y, v.z), (v.x, v.y, v.z)).sqrt(), 15);
                for (a, b) in [
                    (kern.theta2[i], reference.theta * reference.theta),
                    (kern.k[i], reference.k),
                    (kern.dk[i], reference.dk),
                ] {
                    worst = worst.max((a - b).abs() / b.abs().max(1e-300));
                }
            }
        }
        assert!(worst < 1e-14, "relative difference {worst:e}");
    }
}
