//! The area integrand of a cell (eqs 11–15, 21, 24): its values at a chunk of nodes, and
//! the a-priori rules on the cell's triangles, one vectorized call per triangle or pair.

use super::{Chunked, MASS, PLAIN, RuleNodes, T, lane_weights, vec_at};
use crate::density::{DensityFeature, FrozenDensity, Lanes};
use crate::geometry::Vec3;
use crate::nodes::{self, AREA_K};
use crate::quadrature::{Integrand, Plan, RuleLanes, geometry_envelope, half_det};

#[derive(Clone, Copy)]
pub(super) struct AreaIntegrand<'a, F> {
    pub(super) site: Vec3,
    pub(super) density: &'a F,
    pub(super) ln_scale: f64,
    /// The density's terms that can change a node's values in this cell
    /// ([`FrozenDensity::scale_features_and_terms`]).
    pub(super) terms: u64,
    /// 1/(cell size in radians): centroid errors are measured relative to the cell.
    pub(super) inv_size: f64,
    /// First estimate of T/m (unit sphere): the centroid error of a pair (ΔT, Δm) is
    /// ΔT − (T/m) Δm, up to the factor r/m.
    pub(super) offset: Vec3,
    pub(super) features: &'a [DensityFeature],
    /// The parts of the integrand the law needs (∂φ/∂t for TVD laws, the Jacobian's for
    /// D1/Dn/C) and whether the kernels need their closed forms (cells over 17.5°).
    pub(super) parts: nodes::AreaParts,
    /// Tolerance of the a-priori rule choice ([`crate::quadrature::TrustedRule`]);
    /// `None` (reference runs below 1e-11) always uses the pair and its error estimate.
    pub(super) trust_tol: Option<f64>,
    /// Terms of the kernel series for this cell
    /// ([`Kernel::terms_for`](crate::geometry::Kernel::terms_for)).
    pub(super) series_terms: usize,
    /// The density's floor, scaled as φ is (0 without one).
    pub(super) floor: f64,
}

impl<F: FrozenDensity> Integrand<AREA_K> for AreaIntegrand<'_, F> {
    #[inline]
    fn eval(&self, u: &Vec3) -> [f64; AREA_K] {
        let mut values = [0.0; AREA_K];
        self.accumulate_nodes(std::slice::from_ref(u), &[1.0], &mut values);
        values
    }

    /// The density first for every node, then the kernels and sums, in vectorized
    /// chunks ([`crate::nodes`]).
    #[inline]
    fn accumulate_nodes(&self, us: &[Vec3], weights: &[f64], acc: &mut [f64; AREA_K]) {
        crate::simd::vectorized(RuleNodes { integrand: self, us, weights, acc });
    }

    /// Nodes placed in lanes, then the density, kernels and sums, all in the vectorized
    /// chunks of [`crate::nodes`].
    #[inline]
    fn accumulate_rule(&self, rule: &RuleLanes, tri: &[Vec3; 3], acc: &mut [f64; AREA_K]) {
        crate::simd::vectorized(TriangleRule { integrand: self, rule, tri, acc });
    }

    /// Error of the centroid relative to the cell's size (in units of ∫φ), and of the
    /// masses at 1/100 of that weight.
    fn error_norm(&self, e: &[f64; AREA_K]) -> f64 {
        let dc = vec_at(e, T) - self.offset * e[MASS];
        (dc.amax() * self.inv_size).max(0.01 * e[PLAIN].abs()).max(0.01 * e[MASS].abs())
    }

    fn magnitude(&self, value: &[f64; AREA_K]) -> f64 {
        value[PLAIN].abs()
    }

    fn plan(&self, points: &[Vec3], size: f64) -> Plan {
        Plan::a_priori(self.features, points, size, self.trust_tol, false)
    }

    fn plan_triangles(&self, tris: &[[Vec3; 3]], sizes: &[f64], plans: &mut [Plan]) {
        Plan::a_priori_triangles(self.features, tris, sizes, self.trust_tol, plans);
    }

    /// Over a floor the integrand contains the geometry alone (floor × kernels), on which
    /// Radon and Dunavant can agree by luck on a large triangle: the estimate is kept
    /// above the geometry's envelope times ∫floor. In a sweep of random 10–300-agent
    /// swarms over a floor (seeds 10–15) the centroid error at rel-tol 1e-8 reached
    /// 2.2e-8 of the cell without this, 9.9e-9 with it; `tests/accuracy.rs` keeps a case
    /// that fails without it. Without a floor the pair's estimate is calibrated.
    fn least_error(&self, tri: &[Vec3; 3], size: f64) -> f64 {
        if self.floor <= 0.0 {
            return 0.0;
        }
        // a lower bound of the spherical area is enough
        geometry_envelope(size) * self.floor * half_det(tri).abs()
    }
}

impl<F: FrozenDensity> Chunked<AREA_K> for AreaIntegrand<'_, F> {
    #[inline(always)]
    fn accumulate_chunks(&self, us: &[Vec3], weights: &[f64], acc: &mut [f64; AREA_K]) {
        for (us, weights) in us.chunks(nodes::CHUNK).zip(weights.chunks(nodes::CHUNK)) {
            let lanes = Lanes::load(us);
            let (phi, rate) =
                self.density.sample_lanes_of(&lanes, self.ln_scale, self.parts.rate, self.terms);
            let chunk = nodes::Chunk::weighted(&lanes, &lane_weights(weights), &phi, &rate);
            nodes::accumulate_area(&chunk, &self.site, self.series_terms, self.parts, acc);
        }
    }
}

/// One triangle rule of the area integrand added into a sink, for
/// [`crate::simd::vectorized`].
struct TriangleRule<'a, F, S> {
    integrand: &'a AreaIntegrand<'a, F>,
    rule: &'a RuleLanes,
    tri: &'a [Vec3; 3],
    acc: &'a mut S,
}

impl<F: FrozenDensity, S: nodes::ColumnSink<AREA_K>> crate::simd::NodeWork
    for TriangleRule<'_, F, S>
{
    type Output = ();
    #[inline(always)]
    fn run(self) {
        with_constant_parts!(self, TriangleRule)
    }
}

impl<F: FrozenDensity, S: nodes::ColumnSink<AREA_K>> TriangleRule<'_, F, S> {
    #[inline(always)]
    fn sum(self) {
        let (rule, tri) = (self.rule, self.tri);
        let chunks = rule.len.div_ceil(nodes::CHUNK);
        self.integrand.triangle_in_lanes(rule, (tri, half_det(tri)), chunks, self.acc);
    }
}

/// One rule of 12 nodes on two triangles, their last half-full chunks shared, added into
/// a sink, for [`crate::simd::vectorized`].
struct TrianglePairRule<'a, F, S> {
    integrand: &'a AreaIntegrand<'a, F>,
    rule: &'a RuleLanes,
    tris: [&'a [Vec3; 3]; 2],
    acc: &'a mut S,
}

impl<F: FrozenDensity, S: nodes::ColumnSink<AREA_K>> crate::simd::NodeWork
    for TrianglePairRule<'_, F, S>
{
    type Output = ();
    #[inline(always)]
    fn run(self) {
        with_constant_parts!(self, TrianglePairRule)
    }
}

impl<F: FrozenDensity, S: nodes::ColumnSink<AREA_K>> TrianglePairRule<'_, F, S> {
    #[inline(always)]
    fn sum(self) {
        let (f, rule) = (self.integrand, self.rule);
        let [a, b] = self.tris.map(|tri| (tri, half_det(tri)));
        let full = rule.len / nodes::CHUNK;
        f.triangle_in_lanes(rule, a, full, self.acc);
        f.triangle_in_lanes(rule, b, full, self.acc);
        let halves = nodes::Chunk::placed_halves(rule, full * nodes::CHUNK, a, b, f);
        f.add_chunk(&halves, self.acc);
    }
}

/// `$node_work.sum()` (a [`crate::simd::NodeWork`] over an [`AreaIntegrand`]) with the
/// integrand's `parts` constants, for each combination the laws take on cells under
/// 17.5° (Lloyd's, TVD-D0's and the D1 family's, without the kernels' closed forms):
/// each branch is then compiled without the code of the others, and the node loops of
/// one law hold only their own. The closed forms alone, unused in those loops, had made
/// them a fifth longer and 3.7 % slower (a 10,000-cell D1 evaluation on one thread);
/// the other laws' columns, with a second density variant (steady hot spots, now
/// sampled by the rate's), another 0.6–1.8 %.
macro_rules! with_constant_parts {
    ($node_work:ident, $ty:ident) => {{
        use nodes::AreaParts;
        let parts = $node_work.integrand.parts;
        let constant = |parts: AreaParts| AreaIntegrand { parts, ..*$node_work.integrand };
        const LLOYD: AreaParts = AreaParts { rate: false, jacobian: false, exact: false };
        const D0: AreaParts = AreaParts { rate: true, jacobian: false, exact: false };
        const D1: AreaParts = AreaParts { rate: true, jacobian: true, exact: false };
        if parts == D1 {
            $ty { integrand: &constant(D1), ..$node_work }.sum()
        } else if parts == D0 {
            $ty { integrand: &constant(D0), ..$node_work }.sum()
        } else if parts == LLOYD {
            $ty { integrand: &constant(LLOYD), ..$node_work }.sum()
        } else {
            $node_work.sum()
        }
    }};
}
use with_constant_parts;

impl<F: FrozenDensity> AreaIntegrand<'_, F> {
    /// The total of trusted rules on triangles (`rule(k)` that of triangle k), its sums
    /// kept per lane pair over all the chunks ([`nodes::LaneSums`]). With the Jacobian's
    /// 19 columns those stay in memory, yet this took 1–2 % less of a 10,000-cell D1
    /// evaluation than a horizontal sum per chunk. One vectorized call per triangle, or per
    /// pair of neighbouring triangles under a 12-node rule, which share their last
    /// half-full chunk: one call looping over the triangles compiled to slower code
    /// (13 % more profile samples on a scale-10000 step).
    pub(super) fn trusted_triangles<'r>(
        &self,
        tris: &[[Vec3; 3]],
        rule: impl Fn(usize) -> &'r RuleLanes,
    ) -> [f64; AREA_K] {
        fn each<
            'r,
            F: FrozenDensity,
            S: nodes::ColumnSink<AREA_K>,
            R: Fn(usize) -> &'r RuleLanes,
        >(
            f: &AreaIntegrand<'_, F>,
            tris: &[[Vec3; 3]],
            rule: R,
            acc: &mut S,
        ) {
            let mut k = 0;
            while k < tris.len() {
                let lanes = rule(k);
                // two triangles of a 12-node rule share their half-full last chunks
                let halves = lanes.len % nodes::CHUNK == nodes::CHUNK / 2;
                if halves && k + 1 < tris.len() && std::ptr::eq(lanes, rule(k + 1)) {
                    crate::simd::vectorized(TrianglePairRule {
                        integrand: f,
                        rule: lanes,
                        tris: [&tris[k], &tris[k + 1]],
                        acc: &mut *acc,
                    });
                    k += 2;
                } else {
                    let (integrand, tri, acc) = (f, &tris[k], &mut *acc);
                    crate::simd::vectorized(TriangleRule { integrand, rule: lanes, tri, acc });
                    k += 1;
                }
            }
        }
        let mut sums = nodes::LaneSums::default();
        each(self, tris, rule, &mut sums);
        sums.total()
    }
}

impl<F: FrozenDensity> nodes::LaneDensity for AreaIntegrand<'_, F> {
    #[inline(always)]
    fn sample(&self, lanes: &Lanes) -> ([f64; nodes::CHUNK], [f64; nodes::CHUNK]) {
        self.density.sample_lanes_of(lanes, self.ln_scale, self.parts.rate, self.terms)
    }
}

impl<F: FrozenDensity> AreaIntegrand<'_, F> {
    /// `acc +=` the first `chunks` chunks of `rule` on `tri` (with its half_det), its
    /// nodes placed in lanes.
    #[inline(always)]
    fn triangle_in_lanes<S: nodes::ColumnSink<AREA_K>>(
        &self,
        rule: &RuleLanes,
        (tri, half_det): (&[Vec3; 3], f64),
        chunks: usize,
        acc: &mut S,
    ) {
        for c in 0..chunks {
            self.add_chunk(&nodes::Chunk::placed(rule, c, tri, half_det, self), acc);
        }
    }

    /// `acc +=` the area integrand over one chunk of placed nodes.
    #[inline(always)]
    fn add_chunk<S: nodes::ColumnSink<AREA_K>>(&self, chunk: &nodes::Chunk, acc: &mut S) {
        nodes::accumulate_area(chunk, &self.site, self.series_terms, self.parts, acc);
    }
}
