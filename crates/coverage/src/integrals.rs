//! Per-cell integrals: σ_i, m_i, c_i (eqs 11–15), the cost term of eq 1, ∂c_i/∂t
//! (eq 21) and the Jacobian blocks ∂c_i/∂p_i, ∂c_i/∂p_j (eqs 22–26).
//!
//! # Formulation
//! With u = (q − o)/r, θ = ∠(u, u_i), v = P_i u = u − cosθ u_i (|v| = sinθ) and the
//! kernels k = θ/sinθ, h = θ cotθ (see [`crate::geometry`]), eqs 11–15 become
//!
//! * m_i = r² ∫ h φ dΩ,   T_i = r² ∫ k φ v dΩ  (tangent at p_i),
//! * σ_i = m_i p_i + r T_i, so c_i − p_i = r T_i / m_i,
//!
//! which is Lemma 2 by construction and keeps full relative accuracy for small cells
//! (σ_i/m_i would cancel p_i's digits). ∂H/∂p_i = 2 m_i (p_i − c_i) = −2 r T_i (eq 16).
//! Differentiating m_i and T_i under the integral (Lemma 1) gives, with δ = c_i − p_i,
//!
//! * ∂c_i/∂t = (r T_t − m_t δ)/m_i with T_t, m_t the same integrals of ∂φ/∂t (eq 21),
//! * ∂c_i/∂p_i = (1/m_i)[−u_i T_iᵀ + ∫ k' v vᵀ φ − (δ/r)(∫ h' v φ)ᵀ]           (area, eq 24)
//!   + Σ_j (1/m_i) ∫_{V_i∩V_j} (r k v − h δ) φ (P_i u)ᵀ / ‖u_i − u_j‖ dl     (arcs, eq 25)
//! * ∂c_i/∂p_j = −(1/m_i) ∫_{V_i∩V_j} (r k v − h δ) φ (P_j u)ᵀ / ‖u_i − u_j‖ dl (eq 26)
//!
//! (r k v − h δ is F₁ − c_i F₂; k' = dk/ds and h' = dh/ds are eq 24's two coefficients.)
//! The radial row of ∂c_i/∂p_i is exactly −u_i (c_i − p_i)ᵀ/r: zero at a CVT.
//!
//! # Degenerate cells
//! m_i ≤ 0 when much of a cell lies more than 90° from p_i (N = 1 or 2): the centroid
//! is undefined. When m_i < [`DEGENERATE_MASS_RATIO`]·∫φ we steer with
//! m_eff = [`DEGENERATE_MASS_RATIO`]·∫φ instead (a positive multiple of the Riemannian
//! gradient −∂H/∂p_i, continuous at the switch), report `degenerate = true`, and set the
//! Jacobian blocks to zero, so TVD-D1 falls back to TVD-D0 there.
//!
//! # Scaling
//! φ is integrated as φ·e^(−s) with s = ln sup_cell φ, so a cell far from a sharp hot
//! spot (φ ~ 1e-300 or below) still has a well-defined centroid. Reported masses and
//! costs are multiplied back by e^s (they may underflow to 0; the centroid does not).

use std::f64::consts::FRAC_PI_2;

use serde::Serialize;

use crate::cell::GeodesicCell;
use crate::density::{Density, DensityFeature, FrozenDensity, Lanes};
use crate::geometry::{Hemisphere, Kernel, Mat3, Vec3};
use crate::nodes;
use crate::quadrature::{
    Chord, GL4, GL5, Integrand, Plan, QuadratureConfig, Refinement, Region, RuleLanes, Rules,
    TrustedArc, TrustedRule, angle_of_chord, geometry_envelope, half_det, integrate_arc,
    integrate_regions, kronrod_gauss_separately, longest_chord2,
};

/// Below this ratio m_i / ∫φ a cell is degenerate (see the module docs).
pub const DEGENERATE_MASS_RATIO: f64 = 0.1;

/// A cell's triangles are at most this long (radians): see [`cell_triangles`].
const MAX_TRIANGLE_EDGE: f64 = 1.0;

/// What to compute beyond mass, centroid and cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub enum Derivatives {
    /// m_i, σ_i, c_i and the cost only (Lloyd).
    None,
    /// Also ∂c_i/∂t (TVD-D0).
    Time,
    /// Also ∂c_i/∂p_i and ∂c_i/∂p_j (TVD-D1, TVD-Dn, TVD-C).
    Full,
}

/// The integrals of one cell at one instant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellIntegrals {
    pub agent: u32,
    /// p_i (world).
    pub site: Vec3,
    /// u_i: the dome's outward unit normal at p_i.
    pub normal: Vec3,
    /// ∫_{V_i} φ dq.
    pub plain_mass: f64,
    /// m_i (eq 14).
    pub mass: f64,
    /// σ_i (eq 13), world frame.
    pub sigma: Vec3,
    /// c_i = σ_i / m_i (eq 15); for a degenerate cell, the steering point p_i + r T_i/m_eff.
    pub centroid: Vec3,
    /// ∫_{V_i} g(q, p_i)² φ dq: this cell's term of H (eq 1).
    pub cost: f64,
    /// ∂c_i/∂t (eq 21); zero unless asked for.
    pub dc_dt: Vec3,
    /// ∂c_i/∂p_i (eq 22); zero unless asked for.
    pub dc_dp_self: Mat3,
    /// ∂c_i/∂p_j for each Delaunay neighbour j (eq 23); empty unless asked for.
    pub dc_dp_neighbours: Vec<(u32, Mat3)>,
    /// m_i < DEGENERATE_MASS_RATIO·∫φ: the centroid is undefined, see the module docs.
    pub degenerate: bool,
    /// ∂H/∂p_i = 2 m_i (p_i − c_i) = −2 r T_i (eq 16).
    pub cost_gradient: Vec3,
    /// Quadrature triangles evaluated (a measure of the work).
    pub triangles: u32,
}

impl CellIntegrals {
    /// Zeros, for [`integrate_with`] to write over.
    pub(crate) fn unset(agent: u32) -> Self {
        CellIntegrals {
            agent,
            site: Vec3::zeros(),
            normal: Vec3::zeros(),
            plain_mass: 0.0,
            mass: 0.0,
            sigma: Vec3::zeros(),
            centroid: Vec3::zeros(),
            cost: 0.0,
            dc_dt: Vec3::zeros(),
            dc_dp_self: Mat3::zeros(),
            dc_dp_neighbours: Vec::new(),
            degenerate: false,
            cost_gradient: Vec3::zeros(),
            triangles: 0,
        }
    }

    /// The steering offset c_i − p_i (tangent at p_i, finite even when degenerate).
    pub fn centroid_offset(&self) -> Vec3 {
        self.centroid - self.site
    }
}

/// Values per quadrature point over the cell (unit-sphere measure dΩ).
const PLAIN: usize = 0;
const MASS: usize = 1;
const T: usize = 2;
const COST: usize = 5;
const T_RATE: usize = 6;
const MASS_RATE: usize = 9;
const K2: usize = 10;
const B: usize = 16;
use crate::nodes::{ARC_K, AREA_K};

#[derive(Clone, Copy)]
struct AreaIntegrand<'a, F> {
    site: Vec3,
    density: &'a F,
    ln_scale: f64,
    /// The density's terms that can change a node's values in this cell
    /// ([`FrozenDensity::scale_features_and_terms`]).
    terms: u64,
    /// 1/(cell size in radians): centroid errors are measured relative to the cell.
    inv_size: f64,
    /// First estimate of T/m (unit sphere): the centroid error of a pair (ΔT, Δm) is
    /// ΔT − (T/m) Δm, up to the factor r/m.
    offset: Vec3,
    features: &'a [DensityFeature],
    /// The parts of the integrand the law needs (∂φ/∂t for TVD laws, the Jacobian's for
    /// D1/Dn/C) and whether the kernels need their closed forms (cells over 17.5°).
    parts: nodes::AreaParts,
    /// Tolerance of the a-priori rule choice ([`crate::quadrature::TrustedRule`]);
    /// `None` (reference runs below 1e-11) always uses the pair and its error estimate.
    trust_tol: Option<f64>,
    /// Terms of the kernel series for this cell ([`Kernel::terms_for`]).
    series_terms: usize,
    /// The density's floor, scaled as φ is (0 without one).
    floor: f64,
}

fn sym_matrix(s: &[f64]) -> Mat3 {
    Mat3::new(s[0], s[1], s[2], s[1], s[3], s[4], s[2], s[4], s[5])
}

fn vec_at(s: &[f64], at: usize) -> Vec3 {
    Vec3::new(s[at], s[at + 1], s[at + 2])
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
    /// The total of trusted rules on triangles (`rule(k)` that of triangle k). Without
    /// the Jacobian the sums are kept per lane pair over all the chunks
    /// ([`nodes::LaneSums`]); with its 19 columns (whose lane-pair sums would stay in
    /// memory) each chunk is summed at once. One vectorized call per triangle, or per
    /// pair of neighbouring triangles under a 12-node rule, which share their last
    /// half-full chunk: one call looping over the triangles compiled to slower code
    /// (13 % more profile samples on a scale-10000 step).
    fn trusted_triangles<'r>(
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
        if self.parts.jacobian {
            let mut total = [0.0; AREA_K];
            each(self, tris, rule, &mut total);
            total
        } else {
            let mut sums = nodes::LaneSums::default();
            each(self, tris, rule, &mut sums);
            sums.total()
        }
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

/// Up to [`nodes::CHUNK`] weights as lanes (0 past the end).
#[inline(always)]
fn lane_weights(weights: &[f64]) -> [f64; nodes::CHUNK] {
    let mut out = [0.0; nodes::CHUNK];
    for (o, w) in out.iter_mut().zip(weights) {
        *o = *w;
    }
    out
}

#[derive(Clone, Copy)]
struct ArcIntegrand<'a, F> {
    site: Vec3,
    density: &'a F,
    ln_scale: f64,
    /// As [`AreaIntegrand::terms`].
    terms: u64,
    features: &'a [DensityFeature],
    /// As [`AreaIntegrand::trust_tol`], for Gauss–Legendre 5 on whole arcs.
    trust_tol: Option<f64>,
    /// Every arc of the cell trusts Gauss–Legendre 5 (or 4) by [`Plan::a_priori_arcs`]:
    /// each arc's own plan is known without computing it.
    all_trusted: bool,
    series_terms: usize,
    /// As [`nodes::AreaParts::exact`].
    exact: bool,
}

impl<F: FrozenDensity> Integrand<ARC_K> for ArcIntegrand<'_, F> {
    #[inline]
    fn eval(&self, u: &Vec3) -> [f64; ARC_K] {
        let mut values = [0.0; ARC_K];
        self.accumulate_nodes(std::slice::from_ref(u), &[1.0], &mut values);
        values
    }

    /// As [`AreaIntegrand`]'s.
    #[inline]
    fn accumulate_nodes(&self, us: &[Vec3], weights: &[f64], acc: &mut [f64; ARC_K]) {
        crate::simd::vectorized(RuleNodes { integrand: self, us, weights, acc });
    }

    /// The nodes placed in lanes, with [`Chord::node`]'s arithmetic.
    #[inline]
    fn accumulate_gauss_legendre(
        &self,
        chord: &Chord,
        mid: f64,
        half: f64,
        acc: &mut [f64; ARC_K],
    ) {
        crate::simd::vectorized(ArcRule { integrand: self, chord, mid, half, acc });
    }

    /// One chunk of nodes when the rule fits in it (Gauss–Kronrod 3/7): the density and
    /// kernels once for both sums. In that rule's layout the Gauss nodes (lanes 2, 3, 6)
    /// are summed in the order a chunk of their own would sum them (see
    /// `nodes::sum_chunk`), so the result is the same bits as evaluating them again.
    #[inline]
    fn accumulate_kronrod_gauss(
        &self,
        us: &[Vec3],
        (wk, wg): (&[f64], &[f64]),
        is_gauss: &[bool],
        kronrod: &mut [f64; ARC_K],
        gauss: &mut [f64; ARC_K],
    ) {
        if us.len() == 7 && is_gauss == &GK7_GAUSS_LANES[..7] {
            crate::simd::vectorized(ArcPair { integrand: self, us, wk, wg, kronrod, gauss });
        } else {
            kronrod_gauss_separately(self, us, (wk, wg), is_gauss, kronrod, gauss);
        }
    }

    fn error_norm(&self, e: &[f64; ARC_K]) -> f64 {
        e.iter().fold(0.0, |m, x| m.max(x.abs()))
    }

    fn plan(&self, ends: &[Vec3], size: f64) -> Plan {
        if self.all_trusted {
            return Plan { must_split: false, rule: None, arc: true, top: false };
        }
        Plan::a_priori(self.features, ends, size, self.trust_tol, true)
    }
}

impl<F: FrozenDensity> Chunked<ARC_K> for ArcIntegrand<'_, F> {
    #[inline(always)]
    fn accumulate_chunks(&self, us: &[Vec3], weights: &[f64], acc: &mut [f64; ARC_K]) {
        let (site, terms) = (&self.site, self.series_terms);
        for (us, weights) in us.chunks(nodes::CHUNK).zip(weights.chunks(nodes::CHUNK)) {
            let lanes = Lanes::load(us);
            let (phi, unused) =
                self.density.sample_lanes_of(&lanes, self.ln_scale, false, self.terms);
            let chunk = nodes::Chunk::weighted(&lanes, &lane_weights(weights), &phi, &unused);
            nodes::accumulate_arc(&chunk, site, terms, self.exact, acc);
        }
    }
}

/// Gauss–Legendre 5 of [`ArcIntegrand`] on one segment of a chord, for
/// [`crate::simd::vectorized`].
struct ArcRule<'a, 'b, F> {
    integrand: &'a ArcIntegrand<'b, F>,
    chord: &'a Chord,
    mid: f64,
    half: f64,
    acc: &'a mut [f64; ARC_K],
}

impl<F: FrozenDensity> crate::simd::NodeWork for ArcRule<'_, '_, F> {
    type Output = ();
    /// [`Chord::node`] lane by lane (lanes past the rule hold +z, as [`Lanes::load`]
    /// pads them), then the density, kernels and sums.
    #[inline(always)]
    fn run(self) {
        let (f, c) = (self.integrand, self.chord);
        let len = GL5.len();
        let mut lanes =
            Lanes { x: [0.0; nodes::CHUNK], y: [0.0; nodes::CHUNK], z: [1.0; nodes::CHUNK], len };
        let mut weights = [0.0; nodes::CHUNK];
        for i in 0..nodes::CHUNK {
            let node = GL5[i.min(len - 1)];
            place_arc_node(c, (self.mid, self.half), node, (&mut lanes, &mut weights), i);
        }
        let (phi, unused) = f.density.sample_lanes_of(&lanes, f.ln_scale, false, f.terms);
        let chunk = nodes::Chunk::weighted(&lanes, &weights, &phi, &unused);
        nodes::accumulate_arc(&chunk, &f.site, f.series_terms, f.exact, self.acc);
    }
}

/// Node x (weight w) of Gauss–Legendre on the segment mid ± half of `chord` into lane
/// `i`, with [`Chord::node`]'s arithmetic; a lane past `lanes.len` holds +z.
#[inline(always)]
fn place_arc_node(
    c: &Chord,
    (mid, half): (f64, f64),
    (x, w): (f64, f64),
    (lanes, weights): (&mut Lanes, &mut [f64; nodes::CHUNK]),
    i: usize,
) {
    let s = half.mul_add(x, mid);
    let (px, py, pz) =
        (c.step.x.mul_add(s, c.a.x), c.step.y.mul_add(s, c.a.y), c.step.z.mul_add(s, c.a.z));
    let inv = crate::fastmath::inv_norm((px, py, pz));
    let inside = i < lanes.len;
    lanes.x[i] = if inside { px * inv } else { 0.0 };
    lanes.y[i] = if inside { py * inv } else { 0.0 };
    lanes.z[i] = if inside { pz * inv } else { 1.0 };
    weights[i] = w * (half * c.rate * (inv * inv));
}

/// Gauss–Legendre 4 or 5 on whole arcs (`chords`), their nodes packed a chunk at a time
/// across arcs (the arc integrand does not depend on the neighbour, see
/// [`nodes::ARC_K`]), each arc's sum added to `sums` (one per arc), for
/// [`crate::simd::vectorized`]. Each node as [`ArcRule`] places it.
struct PackedArcs<'a, 'b, F, const N: usize> {
    integrand: &'a ArcIntegrand<'b, F>,
    /// Gauss–Legendre's (node, weight) on [−1, 1]; N a constant, so that a node's arc
    /// and place in it take no division.
    rule: &'static [(f64, f64); N],
    chords: &'a [Chord],
    sums: &'a mut [[f64; ARC_K]],
}

/// [`PackedArcs`] under `rule`.
fn packed_arcs<F: FrozenDensity>(
    integrand: &ArcIntegrand<'_, F>,
    rule: TrustedArc,
    chords: &[Chord],
    sums: &mut [[f64; ARC_K]],
) {
    match rule {
        TrustedArc::Four => {
            crate::simd::vectorized(PackedArcs { integrand, rule: &GL4, chords, sums });
        }
        TrustedArc::Five => {
            crate::simd::vectorized(PackedArcs { integrand, rule: &GL5, chords, sums });
        }
    }
}

impl<F: FrozenDensity, const N: usize> crate::simd::NodeWork for PackedArcs<'_, '_, F, N> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        if self.integrand.exact {
            return self.sum();
        }
        let plain = ArcIntegrand { exact: false, ..*self.integrand };
        PackedArcs { integrand: &plain, ..self }.sum();
    }
}

impl<F: FrozenDensity, const N: usize> PackedArcs<'_, '_, F, N> {
    /// [`crate::simd::NodeWork::run`]'s work, which `run` compiles with `exact` a
    /// constant (see [`with_constant_parts`]).
    #[inline(always)]
    fn sum(self) {
        let (f, rule) = (self.integrand, self.rule);
        let total = self.chords.len() * rule.len();
        for from in (0..total).step_by(nodes::CHUNK) {
            let len = (total - from).min(nodes::CHUNK);
            let mut lanes = Lanes {
                x: [0.0; nodes::CHUNK],
                y: [0.0; nodes::CHUNK],
                z: [1.0; nodes::CHUNK],
                len,
            };
            let mut weights = [0.0; nodes::CHUNK];
            if N == nodes::CHUNK / 2 {
                // two whole arcs a chunk, each its half's (lanes past the end repeat the
                // last arc, and weigh nothing): one arc's values a half, not one a lane
                let last = self.chords.len() - 1;
                let first = &self.chords[from / N];
                let second = &self.chords[(from / N + 1).min(last)];
                for i in 0..nodes::CHUNK {
                    let c = if i < N { first } else { second };
                    place_arc_node(c, (0.5, 0.5), rule[i % N], (&mut lanes, &mut weights), i);
                }
            } else {
                for i in 0..nodes::CHUNK {
                    let node = (from + i).min(total - 1);
                    let c = &self.chords[node / rule.len()];
                    let x_w = rule[node % rule.len()];
                    place_arc_node(c, (0.5, 0.5), x_w, (&mut lanes, &mut weights), i);
                }
            }
            let (phi, unused) = f.density.sample_lanes_of(&lanes, f.ln_scale, false, f.terms);
            let chunk = nodes::Chunk::weighted(&lanes, &weights, &phi, &unused);
            let columns = nodes::arc_lanes(&chunk, &f.site, f.series_terms, f.exact);
            // each arc's lanes added in their order, its sums held in registers
            let mut i = 0;
            while i < len {
                let arc = (from + i) / rule.len();
                let end = ((arc + 1) * rule.len() - from).min(len);
                let mut sum = self.sums[arc];
                for lane in i..end {
                    for (a, column) in sum.iter_mut().zip(&columns) {
                        *a += column[lane];
                    }
                }
                self.sums[arc] = sum;
                i = end;
            }
        }
    }
}

/// Which lanes of Gauss–Kronrod 3/7's chunk are Gauss nodes (±0.77, 0; the eighth lane
/// is padding).
const GK7_GAUSS_LANES: [bool; nodes::CHUNK] = [false, false, true, true, false, false, true, false];

/// [`ArcIntegrand`]'s Kronrod and Gauss sums of one chunk, for [`crate::simd::vectorized`].
struct ArcPair<'a, 'b, F> {
    integrand: &'a ArcIntegrand<'b, F>,
    us: &'a [Vec3],
    wk: &'a [f64],
    wg: &'a [f64],
    kronrod: &'a mut [f64; ARC_K],
    gauss: &'a mut [f64; ARC_K],
}

impl<F: FrozenDensity> crate::simd::NodeWork for ArcPair<'_, '_, F> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let f = self.integrand;
        let lanes = Lanes::load(self.us);
        let (phi, unused) = f.density.sample_lanes_of(&lanes, f.ln_scale, false, f.terms);
        let kronrod = nodes::Chunk::weighted(&lanes, &lane_weights(self.wk), &phi, &unused);
        let gauss = nodes::Chunk::weighted_where(
            &lanes,
            &lane_weights(self.wg),
            &phi,
            &unused,
            &GK7_GAUSS_LANES,
        );
        nodes::accumulate_arc_twice(
            (&kronrod, self.kronrod),
            (&gauss, self.gauss),
            &f.site,
            f.series_terms,
            f.exact,
        );
    }
}

/// [`Integrand::accumulate_nodes`] of the area and arc integrands, in the chunks of
/// [`crate::nodes`]; `#[inline(always)]`, so that [`RuleNodes`] compiles it into
/// [`crate::simd::vectorized`]'s AVX2 function.
trait Chunked<const K: usize> {
    fn accumulate_chunks(&self, us: &[Vec3], weights: &[f64], acc: &mut [f64; K]);
}

/// One rule's nodes of an integrand, for [`crate::simd::vectorized`].
struct RuleNodes<'a, I, const K: usize> {
    integrand: &'a I,
    us: &'a [Vec3],
    weights: &'a [f64],
    acc: &'a mut [f64; K],
}

impl<I: Chunked<K>, const K: usize> crate::simd::NodeWork for RuleNodes<'_, I, K> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        self.integrand.accumulate_chunks(self.us, self.weights, self.acc);
    }
}

/// A cell's triangles into `out`, for the quadrature (`reach`: its security angle): a
/// cell within ½ `MAX_TRIANGLE_EDGE` of its site is cut into the n − 2 triangles of its
/// n vertices ([`polygon_triangles`]); a wider one (small swarms) into the fan
/// (site, v_k, v_k+1), split until every edge is at most `MAX_TRIANGLE_EDGE`. Every
/// triangle lies in the cell, so its midpoint is within the security angle of the site.
///
/// The n − 2 triangles hold 2/3 of a hexagon's fan's nodes where they take the same
/// rule. They are wider (√3 R for a regular hexagon of circumradius R, against R), which
/// the a-priori model sees in their extents and meets with a higher rule where it must
/// (its envelope test covers triangles that do not hold the site). At N = 10,000 and
/// rel-tol 1e-8 the worst centroid error against a refined run grew from 1.8e-10 to
/// 8.3e-10 of the cell's size on scale-10000's density, and from 2.9e-10 to 9.6e-10 on
/// the paper's; the mean fell, from 1.0e-11 to 7.5e-12 and from 2.0e-11 to 7.7e-12.
fn cell_triangles(cell: &GeodesicCell, reach: f64, ring: &mut Vec<u32>, out: &mut Vec<[Vec3; 3]>) {
    out.clear();
    if cut_by_vertices(cell, reach) {
        polygon_triangles(cell.vertices(), ring, out); // every edge is at most 2R: no split
        return;
    }
    let mut todo: Vec<[Vec3; 3]> = fan(cell).collect();
    while let Some(t) = todo.pop() {
        let longest = [(0, 1), (1, 2), (2, 0)]
            .iter()
            .map(|&(i, j)| crate::geometry::angle_between(&t[i], &t[j]))
            .fold(0.0, f64::max);
        if longest > MAX_TRIANGLE_EDGE {
            let [a, b, c] = t;
            let (ab, bc, ca) = ((a + b).normalize(), (b + c).normalize(), (c + a).normalize());
            todo.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        } else {
            out.push(t);
        }
    }
}

/// The fan (site, v_k, v_k+1) of a cell (security angle `reach`) that [`cell_triangles`]
/// cut into the n − 2 triangles of its vertices, into `out`; false (and `out` unchanged)
/// for a wider cell, whose triangles are a fan already.
fn site_fan(cell: &GeodesicCell, reach: f64, out: &mut Vec<[Vec3; 3]>) -> bool {
    if !cut_by_vertices(cell, reach) {
        return false;
    }
    out.clear();
    out.extend(fan(cell));
    true
}

/// Whether [`cell_triangles`] cuts a cell of security angle `reach` into the n − 2
/// triangles of its vertices (else into its split fan).
fn cut_by_vertices(cell: &GeodesicCell, reach: f64) -> bool {
    reach <= 0.5 * MAX_TRIANGLE_EDGE && cell.vertices().len() >= 3
}

/// The fan (site, v_k, v_k+1) of a cell.
fn fan(cell: &GeodesicCell) -> impl Iterator<Item = [Vec3; 3]> + '_ {
    let (site, verts) = (*cell.site(), cell.vertices());
    (0..verts.len()).map(move |k| [site, verts[k], verts[(k + 1) % verts.len()]])
}

/// The n − 2 triangles of a convex polygon (n ≥ 3, counter-clockwise) into `out`, each
/// counter-clockwise: the ears (v_2k, v_2k+1, v_2k+2) around the ring, then the same over
/// the polygon of the vertices they keep, until one triangle (or none) is left. A
/// hexagon gives three ears and the triangle of every other vertex, not the slivers of
/// a fan from one vertex. `ring` is scratch.
fn polygon_triangles(verts: &[Vec3], ring: &mut Vec<u32>, out: &mut Vec<[Vec3; 3]>) {
    debug_assert!(verts.len() >= 3);
    ring.clear();
    ring.extend(0..verts.len() as u32);
    let at = |k: u32| verts[k as usize];
    loop {
        let m = ring.len();
        if m == 3 {
            out.push([at(ring[0]), at(ring[1]), at(ring[2])]);
            return;
        }
        // the kept vertices are written over the front of the ring: place k/2 is
        // never one that an ear still reads (k, k + 1, k + 2, or 0, which stays)
        let (mut kept, mut k) = (0, 0);
        while k + 2 <= m {
            out.push([at(ring[k]), at(ring[k + 1]), at(ring[(k + 2) % m])]);
            ring[kept] = ring[k];
            (kept, k) = (kept + 1, k + 2);
        }
        if k < m {
            ring[kept] = ring[k];
            kept += 1;
        }
        if kept < 3 {
            return; // the last ear closed the ring
        }
        ring.truncate(kept);
    }
}

/// Per-thread buffers of [`integrate_frozen`], kept between cells so that a swarm's
/// cells allocate nothing but their results.
#[derive(Default)]
struct CellScratch {
    features: Vec<DensityFeature>,
    triangles: Vec<[Vec3; 3]>,
    /// Scratch of [`polygon_triangles`].
    ring: Vec<u32>,
    /// Each triangle's extent and a-priori plan.
    plans: Vec<(f64, Plan)>,
    /// Each triangle's longest chord² (of the unit sphere).
    chords2: Vec<f64>,
    regions: Vec<Region<AREA_K>>,
    refinement: Refinement,
    /// A cell's neighbour arcs under Gauss–Legendre 5, with their neighbour's index
    /// and sums ([`PackedArcs`]).
    arcs: Vec<Chord>,
    arc_owners: Vec<usize>,
    arc_sums: Vec<[f64; ARC_K]>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<CellScratch> = std::cell::RefCell::default();
}

/// Integrate one cell (eqs 11–15, 21–26) at time `t`.
pub fn integrate_cell<D: Density>(
    dome: &Hemisphere,
    cell: &GeodesicCell,
    density: &D,
    t: f64,
    what: Derivatives,
    cfg: &QuadratureConfig,
) -> CellIntegrals {
    integrate_frozen(dome, cell, &density.freeze(dome.radius, t), what, cfg)
}

/// [`integrate_cell`] for a density already frozen at the instant of interest.
pub fn integrate_frozen<F: FrozenDensity>(
    dome: &Hemisphere,
    cell: &GeodesicCell,
    density: &F,
    what: Derivatives,
    cfg: &QuadratureConfig,
) -> CellIntegrals {
    let mut out = CellIntegrals::unset(cell.agent());
    with_scratch(|scratch| integrate_with(dome, cell, density, what, cfg, scratch, &mut out));
    out
}

/// `work` with this thread's [`CellScratch`], borrowed in place (moving its eight lists
/// out and back cost ~1 % of a 10,000-agent step), or with fresh buffers should it be in
/// use already (a density whose sampling integrates a cell itself).
fn with_scratch<R>(work: impl FnOnce(&mut CellScratch) -> R) -> R {
    SCRATCH.with(|s| match s.try_borrow_mut() {
        Ok(mut scratch) => work(&mut scratch),
        Err(_) => work(&mut CellScratch::default()),
    })
}

/// [`integrate_frozen`] over `out`, reusing its list of neighbour Jacobian blocks (the
/// swarm path integrates every cell into the last step's results).
pub fn integrate_frozen_into<F: FrozenDensity>(
    dome: &Hemisphere,
    cell: &GeodesicCell,
    density: &F,
    what: Derivatives,
    cfg: &QuadratureConfig,
    out: &mut CellIntegrals,
) {
    with_scratch(|scratch| integrate_with(dome, cell, density, what, cfg, scratch, out));
}

fn integrate_with<F: FrozenDensity>(
    dome: &Hemisphere,
    cell: &GeodesicCell,
    density: &F,
    what: Derivatives,
    cfg: &QuadratureConfig,
    scratch: &mut CellScratch,
    out: &mut CellIntegrals,
) {
    // written in place: returned by value, the ~300 bytes were moved once more per cell
    // (memmove was ~1.6 % of a scale-10000 step)
    let mut dc_dp_neighbours = std::mem::take(&mut out.dc_dp_neighbours);
    let r = dome.radius;
    let site = *cell.site();
    let CellScratch {
        features,
        triangles,
        ring,
        plans,
        chords2,
        regions,
        refinement,
        arcs,
        arc_owners,
        arc_sums,
    } = scratch;
    let reach = cell.security_angle();
    let (ln_scale, terms) =
        density.scale_features_and_terms(cell, reach, what >= Derivatives::Time, features);
    let features = &features[..];
    let size = reach.max(1e-12);
    // every point of the cell is within `size` of the site
    let sin2_max = size.min(FRAC_PI_2).sin().powi(2);
    let mut f = AreaIntegrand {
        site,
        density,
        ln_scale,
        terms,
        inv_size: 1.0 / size,
        offset: Vec3::zeros(),
        features,
        parts: nodes::AreaParts {
            rate: what >= Derivatives::Time,
            jacobian: what == Derivatives::Full,
            exact: sin2_max >= Kernel::SERIES_MAX_SIN2,
        },
        // half the tolerance: the error model is a measured envelope, not a bound
        trust_tol: (cfg.rel_tol >= 1e-11).then_some(0.5 * cfg.rel_tol),
        series_terms: Kernel::terms_for(sin2_max),
        floor: crate::fastmath::exp(density.ln_floor() - ln_scale),
    };

    cell_triangles(cell, size, ring, triangles);
    let rules = Rules::get();
    // every triangle is in the cell: its midpoint is within `size` of the site
    // each triangle's longest chord², once: the bound takes the largest, the rules each
    let bound = |tris: &[[Vec3; 3]], chords2: &mut Vec<f64>| {
        chords2.clear();
        chords2.extend(tris.iter().map(|tri| longest_chord2(tri)));
        let largest = angle_of_chord(chords2.iter().fold(0.0, |m: f64, &c| m.max(c)).sqrt());
        f.trust_tol.and_then(|tol| Plan::a_priori_cell(features, size, largest, tol))
    };
    let mut bounds = bound(triangles, chords2);
    if bounds.is_none() && site_fan(cell, size, triangles) {
        // some of the n − 2 triangles may have to be refined: the site's fan, of narrower
        // triangles, may trust a rule on each, and otherwise refines from narrower ones
        // (a cell wide against the density's scale: the bench's agent, at rel-tol 1e-8,
        // took 5.3 µs over the n − 2 triangles and 4.0 over its fan)
        bounds = bound(triangles, chords2);
    }
    let (acc, triangles) = if let Some(cell_rules) = bounds {
        // every triangle's own plan trusts its rule here or a cheaper one: planning each
        // is skipped
        let rule = |k: usize| rules.trusted(cell_rules.for_chord2(chords2[k]));
        (f.trusted_triangles(triangles, rule), triangles.len())
    } else {
        let trusted = |(_, plan): &(f64, Plan)| {
            let forced = cfg.max_depth > 0 && plan.must_split;
            plan.rule.filter(|_| !forced)
        };
        plans.clear();
        Region::plan_all(triangles, &f, plans);
        if plans.iter().all(|p| trusted(p).is_some()) {
            // no triangle to refine: only the total is needed (every plan trusts a rule:
            // the default is never taken)
            let rule = |k: usize| rules.trusted(trusted(&plans[k]).unwrap_or(TrustedRule::High));
            (f.trusted_triangles(triangles, rule), triangles.len())
        } else {
            // First pass: every triangle once, for the tolerance's scale and T/m.
            regions.clear();
            Region::push_planned(regions, triangles, plans, 0, cfg.max_depth, &f);
            let plain_est: f64 = regions.iter().map(|r| r.high[PLAIN]).sum();
            let mass_est: f64 = regions.iter().map(|r| r.high[MASS]).sum();
            if mass_est > DEGENERATE_MASS_RATIO * plain_est {
                f.offset = regions.iter().map(|r| vec_at(&r.high, T)).sum::<Vec3>() / mass_est;
            }
            let budget = cfg.rel_tol * plain_est.abs().max(1e-300);
            let max_regions = cfg.max_triangles as usize;
            integrate_regions(regions, refinement, &f, budget, cfg.max_depth, max_regions)
        }
    };

    let plain = acc[PLAIN];
    let m_hat = acc[MASS];
    let t_hat = vec_at(&acc, T);
    let healthy = plain > 0.0
        && m_hat.partial_cmp(&(DEGENERATE_MASS_RATIO * plain)) == Some(std::cmp::Ordering::Greater);
    let degenerate = !healthy;
    let m_eff =
        if degenerate { (DEGENERATE_MASS_RATIO * plain).max(f64::MIN_POSITIVE) } else { m_hat };
    let delta = t_hat * (r / m_eff);
    let p = dome.point(&site);
    let scale = ln_scale.exp();
    let r2 = r * r;

    let mut dc_dt = Vec3::zeros();
    let mut dc_dp_self = Mat3::zeros();
    dc_dp_neighbours.clear();
    if what >= Derivatives::Time {
        dc_dt = (vec_at(&acc, T_RATE) * r - delta * acc[MASS_RATE]) / m_eff;
    }
    if what == Derivatives::Full && !degenerate {
        dc_dp_self = (-site * t_hat.transpose() + sym_matrix(&acc[K2..K2 + 6])
            - (delta / r) * vec_at(&acc, B).transpose())
            / m_hat;
        let arc_budget = cfg.rel_tol * plain.abs().max(1e-300) / cell.arcs().len().max(1) as f64;
        let longest = cell.longest_arc();
        let arc_rule =
            f.trust_tol.and_then(|tol| Plan::a_priori_arcs(features, size, longest, tol));
        let all_trusted = arc_rule.is_some();
        let g = ArcIntegrand {
            site,
            density,
            ln_scale,
            terms,
            features,
            trust_tol: f.trust_tol,
            all_trusted,
            series_terms: f.series_terms,
            exact: f.parts.exact,
        };
        if let Some(rule) = arc_rule {
            // every arc whole under one Gauss–Legendre rule: their nodes packed densely
            arcs.clear();
            arc_owners.clear();
            for (k, nb) in cell.neighbours().iter().enumerate() {
                for (start, end) in cell.neighbour_arcs(nb.id) {
                    arcs.push(Chord::between(start, end));
                    arc_owners.push(k);
                }
            }
            arc_sums.clear();
            arc_sums.resize(arcs.len(), [0.0; ARC_K]);
            packed_arcs(&g, rule, arcs, arc_sums);
        }
        // the packed arcs are grouped by neighbour, in the neighbours' order
        let mut packed = arc_owners.iter().zip(arc_sums.iter()).peekable();
        for (k, nb) in cell.neighbours().iter().enumerate() {
            let mut sum = [0.0; ARC_K];
            if all_trusted {
                while let Some((_, arc_sum)) = packed.next_if(|(owner, _)| **owner == k) {
                    for (a, x) in sum.iter_mut().zip(arc_sum) {
                        *a += x;
                    }
                }
            } else {
                for (start, end) in cell.neighbour_arcs(nb.id) {
                    let budget = arc_budget * nb.chord;
                    let v = integrate_arc(start, end, &g, budget, cfg.max_depth);
                    for (a, x) in sum.iter_mut().zip(v) {
                        *a += x;
                    }
                }
            }
            let gi = sym_matrix(&sum[0..6]);
            let bi = vec_at(&sum, 6);
            // the neighbour's columns from the cell's own (see `nodes::ARC_K`):
            // Σ kφ v (P_j u)ᵀ = G_i + b_i (site − n_j)ᵀ, Σ hφ P_j u = b_i + (Σ hφ s)(site − n_j)
            let toward = site - nb.unit;
            let gj = gi + bi * toward.transpose();
            let bj = bi + toward * sum[9];
            let inv = 1.0 / (m_hat * nb.chord);
            dc_dp_self += (gi - (delta / r) * bi.transpose()) * inv;
            dc_dp_neighbours.push((nb.id, -(gj - (delta / r) * bj.transpose()) * inv));
        }
        // ids are distinct: the unstable sort's order is the stable one's
        dc_dp_neighbours.sort_unstable_by_key(|(id, _)| *id);
    }

    let mass = m_hat * r2 * scale;
    let t_phys = t_hat * (r2 * scale);
    *out = CellIntegrals {
        agent: cell.agent(),
        site: p,
        normal: site,
        plain_mass: plain * r2 * scale,
        mass,
        sigma: p * mass + t_phys * r,
        centroid: p + delta,
        cost: acc[COST] * r2 * r2 * scale,
        dc_dt,
        dc_dp_self,
        dc_dp_neighbours,
        degenerate,
        cost_gradient: -2.0 * r * t_phys,
        triangles: u32::try_from(triangles).unwrap_or(u32::MAX),
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::density::{DensityField, Hotspot};
    use crate::geometry::Spherical;
    use crate::quadrature::extent_range;
    use std::f64::consts::TAU;

    /// The arc integrand with the default `accumulate_kronrod_gauss`: the Gauss nodes
    /// evaluated again, on their own.
    struct Separately<'a, F>(&'a ArcIntegrand<'a, F>);

    impl<F: FrozenDensity> Integrand<ARC_K> for Separately<'_, F> {
        fn eval(&self, u: &Vec3) -> [f64; ARC_K] {
            self.0.eval(u)
        }
        fn accumulate_nodes(&self, us: &[Vec3], weights: &[f64], acc: &mut [f64; ARC_K]) {
            self.0.accumulate_nodes(us, weights, acc);
        }
        fn error_norm(&self, err: &[f64; ARC_K]) -> f64 {
            self.0.error_norm(err)
        }
        fn plan(&self, ends: &[Vec3], size: f64) -> Plan {
            self.0.plan(ends, size)
        }
    }

    /// The cells of `n` agents on a spiral, `polar_step` apart in polar angle.
    fn spiral_cells(dome: &Hemisphere, n: usize, polar_step: f64) -> Vec<GeodesicCell> {
        let positions: Vec<Vec3> = (0..n)
            .map(|k| {
                dome.point_at(Spherical { polar: polar_step * k as f64, azimuth: 2.4 * k as f64 })
            })
            .collect();
        crate::swarm::SwarmEvaluator::new(QuadratureConfig::default())
            .cells(dome, &positions)
            .unwrap()
    }

    /// A density whose sampling integrates another cell (so the thread's scratch is in
    /// use) gets fresh buffers for that inner cell, and the outer cell's integrals are
    /// the same bits as without the re-entry.
    #[test]
    fn a_cell_integrated_from_inside_a_density_gets_its_own_scratch() {
        struct Reentrant<'a> {
            inner: &'a crate::density::FrozenField,
            dome: &'a Hemisphere,
            other: Option<&'a GeodesicCell>,
        }
        impl FrozenDensity for Reentrant<'_> {
            fn sample(&self, u: &Vec3, ln_scale: f64) -> crate::density::DensitySample {
                if let Some(cell) = self.other {
                    let plain = Reentrant { other: None, ..*self };
                    let cfg = QuadratureConfig::default();
                    let c = integrate_frozen(self.dome, cell, &plain, Derivatives::Time, &cfg);
                    assert!(c.mass > 0.0 && c.centroid.iter().all(|x| x.is_finite()));
                }
                self.inner.sample(u, ln_scale)
            }
        }
        let field = DensityField {
            floor: 0.1,
            hotspots: vec![Hotspot::fixed(Spherical { polar: 0.5, azimuth: 0.3 }, 2.0, 5.0)],
        };
        let dome = Hemisphere::new(Vec3::zeros(), 8.0).unwrap();
        let inner = field.freeze(dome.radius, 0.0);
        let cells = spiral_cells(&dome, 12, 0.1);
        let cfg = QuadratureConfig::default();
        let plain = Reentrant { inner: &inner, dome: &dome, other: None };
        let reentrant = Reentrant { other: Some(&cells[3]), ..plain };
        let want = integrate_frozen(&dome, &cells[0], &plain, Derivatives::Full, &cfg);
        let got = integrate_frozen(&dome, &cells[0], &reentrant, Derivatives::Full, &cfg);
        assert_eq!(got, want);
    }

    /// A hot spot that [`FrozenDensity::scale_features_and_terms`] leaves out of a cell
    /// (below 2⁻⁵⁵ of the floor there, steady where the rate is needed) changes no bit of
    /// its integrals: every law's, on a swarm where it is left out of most cells and the
    /// moving one never is.
    #[test]
    fn hot_spots_left_out_of_a_cell_change_no_bit() {
        /// The same density sampled term by term, every term (the trait's defaults).
        struct EveryTerm<'a>(&'a crate::density::FrozenField);
        impl FrozenDensity for EveryTerm<'_> {
            fn sample(&self, u: &Vec3, ln_scale: f64) -> crate::density::DensitySample {
                self.0.sample(u, ln_scale)
            }
            fn ln_floor(&self) -> f64 {
                self.0.ln_floor()
            }
            fn sample_lanes(
                &self,
                lanes: &Lanes,
                ln_scale: f64,
                with_rate: bool,
            ) -> ([f64; crate::density::LANES], [f64; crate::density::LANES]) {
                self.0.sample_lanes(lanes, ln_scale, with_rate)
            }
            fn scale_and_features(
                &self,
                cell: &GeodesicCell,
                features: &mut Vec<DensityFeature>,
            ) -> f64 {
                self.0.scale_and_features(cell, features)
            }
        }
        let field = DensityField {
            floor: 0.2,
            hotspots: vec![
                Hotspot {
                    azimuth_rate: 0.1,
                    ..Hotspot::fixed(Spherical { polar: 0.6, azimuth: 0.5 }, 3.0, 3.0)
                },
                Hotspot::fixed(Spherical { polar: 1.2, azimuth: -2.0 }, 2.0, 2.0),
                Hotspot::fixed(Spherical { polar: 0.3, azimuth: 2.5 }, 1.0, 4.0),
            ],
        };
        let dome = Hemisphere::new(Vec3::zeros(), 10.0).unwrap();
        let frozen = field.freeze(dome.radius, 0.5);
        let cells = spiral_cells(&dome, 600, 1.4 / 600.0);
        let cfg = QuadratureConfig::default();
        let mut left_out = [0usize; 3];
        let mut features = Vec::new();
        for cell in &cells {
            let (_, terms) =
                frozen.scale_features_and_terms(cell, cell.security_angle(), true, &mut features);
            for (k, n) in left_out.iter_mut().enumerate() {
                *n += usize::from(terms & (1 << k) == 0);
            }
            for what in [Derivatives::None, Derivatives::Time, Derivatives::Full] {
                let want = integrate_frozen(&dome, cell, &EveryTerm(&frozen), what, &cfg);
                let got = integrate_frozen(&dome, cell, &frozen, what, &cfg);
                assert_eq!(got, want, "cell {} ({what:?})", cell.agent());
            }
        }
        // the moving hot spot is always sampled; each steady one is left out of hundreds
        assert_eq!(left_out[0], 0);
        assert!(left_out[1] > 200 && left_out[2] > 200, "{left_out:?}");
    }

    /// A cell's n − 2 triangles cover it: counter-clockwise, made of its vertices, their
    /// solid angles summing to the cell's, for cells of 3 to over 9 vertices; and the
    /// ring's scratch carries nothing from one cell to the next.
    #[test]
    fn a_cells_triangles_cover_it() {
        let dome = Hemisphere::new(Vec3::zeros(), 100.0).unwrap();
        let mut rnd = crate::testing::uniform(0x2545_f491_4f6c_dd1d);
        let positions: Vec<Vec3> = (0..400)
            .map(|_| dome.point_at(Spherical { polar: 1.5 * rnd().sqrt(), azimuth: TAU * rnd() }))
            .collect();
        let cells = crate::swarm::SwarmEvaluator::new(QuadratureConfig::default())
            .cells(&dome, &positions)
            .unwrap();
        let (mut tris, mut ring) = (Vec::new(), Vec::new());
        let mut sides = std::collections::BTreeSet::new();
        for cell in &cells {
            let n = cell.vertices().len();
            sides.insert(n);
            cell_triangles(cell, cell.security_angle(), &mut ring, &mut tris);
            assert_eq!(tris.len(), n - 2, "{n} vertices");
            let mut total = 0.0;
            for tri in &tris {
                assert!(half_det(tri) > 0.0, "a clockwise triangle of {n}");
                assert!(tri.iter().all(|v| cell.vertices().contains(v)));
                total += crate::cell::triangle_solid_angle(&tri[0], &tri[1], &tri[2]);
            }
            let area = cell.solid_angle();
            assert!((total - area).abs() <= 1e-12 * area, "{n} vertices: {total} vs {area}");
        }
        assert!(sides.first() <= Some(&4) && sides.last() >= Some(&9), "sides {sides:?}");
    }

    /// Where the cell's bound names a rule, every triangle's own plan (over the n − 2
    /// triangles and over the site's fan) trusts it or a cheaper one, and where the arcs'
    /// bound trusts Gauss–Legendre 5, so does every arc's own plan: swarms of 20 (wide
    /// cells, as fans), 300 and 3,000 over hot spots from sharp to wide, with and without
    /// a floor, at two tolerances; and every triangle's midpoint is within the reach the
    /// bounds were given (the security angle). The bounds must also decide (each rule) in
    /// one cell of five, or the path is dead (here they decide in none to half of the
    /// cells, by density), and name a costlier rule than some triangle's own somewhere
    /// (the cells the per-triangle plans had served).
    #[test]
    fn a_cell_rule_is_trusted_by_every_triangles_own_plan() {
        let dome = Hemisphere::new(Vec3::zeros(), 100.0).unwrap();
        let mut rnd = crate::testing::uniform(0x9e37_79b9_7f4a_7c15);
        let (mut cells_seen, mut decided, mut lows, mut highs, mut fans) = (0, 0, 0, 0, 0);
        let (mut mids, mut cheaper, mut fours, mut narrower) = (0, 0, 0, 0);
        let mut arcs_decided = 0;
        for (n, sigma, floor) in [
            (20, 30.0, 0.2),
            (300, 30.0, 0.2),
            (3000, 30.0, 0.2),
            (3000, 8.0, 0.0),
            (300, 3.0, 0.05),
        ] {
            let field = DensityField {
                floor,
                hotspots: vec![
                    Hotspot::fixed(Spherical { polar: 0.6, azimuth: 0.5 }, sigma, 3.0),
                    Hotspot::fixed(Spherical { polar: 1.2, azimuth: -2.0 }, 0.8 * sigma, 2.0),
                ],
            };
            let density = field.freeze(dome.radius, 0.0);
            let positions: Vec<Vec3> = (0..n)
                .map(|_| {
                    let at = Spherical { polar: 1.5 * rnd().sqrt(), azimuth: TAU * rnd() };
                    dome.point_at(at)
                })
                .collect();
            let cells = crate::swarm::SwarmEvaluator::new(QuadratureConfig::default())
                .cells(&dome, &positions)
                .unwrap();
            let (mut features, mut tris, mut ring) = (Vec::new(), Vec::new(), Vec::new());
            for cell in cells.iter().step_by((n / 300).max(1)) {
                density.scale_and_features(cell, &mut features);
                cell_triangles(cell, cell.security_angle(), &mut ring, &mut tris);
                let size = cell.security_angle().max(1e-12);
                fans += usize::from(size > 0.5 * MAX_TRIANGLE_EDGE);
                let reach = size;
                for tri in &tris {
                    let mid = tri.iter().sum::<Vec3>().normalize();
                    let d = crate::geometry::angle_between(cell.site(), &mid);
                    assert!(d <= reach * (1.0 + 1e-12), "N = {n}: midpoint at {d} > {reach}");
                }
                let longest = cell.longest_arc();
                for tol in [5e-9, 5e-7] {
                    cells_seen += 1;
                    if let Some(rule) = Plan::a_priori_arcs(&features, size, longest, tol) {
                        arcs_decided += 1;
                        fours += usize::from(rule == TrustedArc::Four);
                        for arc in cell.arcs() {
                            let angle = crate::geometry::angle_between(&arc.start, &arc.end);
                            let own = Plan::a_priori(
                                &features,
                                &[arc.start, arc.end],
                                angle,
                                Some(tol),
                                true,
                            );
                            let expected =
                                Plan { must_split: false, rule: None, arc: true, top: false };
                            assert_eq!(own, expected, "arc: N = {n}, σ = {sigma}, tol {tol}");
                        }
                    }
                    // the n − 2 triangles, then the site's fan (their fallback)
                    let mut fan = Vec::new();
                    let both = if site_fan(cell, size, &mut fan) { 2 } else { 1 };
                    for tris in [&tris, &fan].into_iter().take(both) {
                        let bounds = (reach, extent_range(tris));
                        let own = |tri: &[Vec3; 3]| {
                            Plan::a_priori(
                                &features,
                                tri,
                                extent_range(&[*tri]).1,
                                Some(tol),
                                false,
                            )
                        };
                        let Some(rules) = Plan::a_priori_cell(&features, bounds.0, bounds.1.1, tol)
                        else {
                            continue;
                        };
                        decided += 1;
                        match rules.widest {
                            TrustedRule::Low => lows += 1,
                            TrustedRule::Mid => mids += 1,
                            TrustedRule::High => highs += 1,
                            TrustedRule::Top => panic!("the cell bound took the degree-14 rule"),
                        }
                        let (mut any_cheaper, mut any_narrower) = (false, false);
                        for tri in tris {
                            // every triangle trusts the rule it is given or a cheaper one,
                            // and that rule is the widest triangle's or a cheaper one
                            let rule = rules.for_triangle(tri);
                            assert!(rule <= rules.widest, "{rule:?} > {:?}", rules.widest);
                            let own = own(tri);
                            assert!(!own.must_split && !own.arc, "N = {n}, σ = {sigma}: {own:?}");
                            let own_rule = own.rule.unwrap_or_else(|| {
                                panic!("N = {n}, σ = {sigma}, tol {tol}: the cell gives {rule:?}, a triangle trusts none")
                            });
                            assert!(
                                own_rule <= rule,
                                "N = {n}, σ = {sigma}: {own_rule:?} > {rule:?}"
                            );
                            any_cheaper |= own_rule < rule;
                            any_narrower |= rule < rules.widest;
                        }
                        cheaper += usize::from(any_cheaper);
                        narrower += usize::from(any_narrower);
                    }
                }
            }
        }
        assert!(
            lows > 0 && mids > 0 && highs > 0 && 5 * decided > cells_seen && fans > 0,
            "{lows} + {mids} + {highs} of {cells_seen}, {fans} fans"
        );
        // the rule given is costlier than some triangles' own in some cells (the cells
        // the per-triangle plans had served), and cheaper than the widest triangle's
        // in some
        assert!(cheaper > 0, "no triangle ever trusts a cheaper rule than it is given");
        assert!(narrower > 0, "no triangle is ever given a cheaper rule than the widest's");
        assert!(
            5 * arcs_decided > cells_seen && arcs_decided < cells_seen,
            "arcs decided in {arcs_decided} of {cells_seen}"
        );
        // the bound that trusts Gauss–Legendre 5 on every arc is the one Gauss–Legendre 4's
        // model is checked against (its envelope: `quadrature::model`'s tests)
        assert!(fours > 0 && fours < arcs_decided, "Gauss–Legendre 4 in {fours} of {arcs_decided}");
    }

    /// The pass over trusted triangles (sums kept per lane pair across them) gives each
    /// column of the region path (one sum per triangle, then the regions' sum) to
    /// rounding, with the three rules (Gatermann's on two neighbouring triangles, which
    /// share a chunk, and on one alone), with and without the Jacobian's columns.
    #[test]
    fn trusted_triangles_in_one_pass_equal_the_regions_sum() {
        let field = DensityField {
            floor: 0.2,
            hotspots: vec![Hotspot {
                azimuth_rate: 0.1,
                ..Hotspot::fixed(Spherical { polar: 0.6, azimuth: 0.5 }, 30.0, 3.0)
            }],
        };
        let dome = Hemisphere::new(Vec3::zeros(), 100.0).unwrap();
        let density = field.freeze(dome.radius, 0.0);
        let cells = spiral_cells(&dome, 40, 0.02);
        let rules = Rules::get();
        let (mut features, mut tris, mut ring) = (Vec::new(), Vec::new(), Vec::new());
        for (cell, jacobian) in cells.iter().zip([true, false].into_iter().cycle()) {
            let ln_scale = density.scale_and_features(cell, &mut features);
            cell_triangles(cell, cell.security_angle(), &mut ring, &mut tris);
            let f = AreaIntegrand {
                site: *cell.site(),
                density: &density,
                ln_scale,
                terms: u64::MAX,
                inv_size: 1.0,
                offset: Vec3::zeros(),
                features: &features,
                parts: nodes::AreaParts { rate: true, jacobian, exact: false },
                trust_tol: Some(5e-9),
                series_terms: Kernel::terms_for(cell.security_angle().sin().powi(2)),
                floor: 0.0,
            };
            // Gatermann on triangles 1–2 (paired: their last half-chunks shared) and 5 (alone)
            let rule = |k: usize| match k % 4 {
                0 => &rules.low,
                1 | 2 => &rules.mid,
                _ => &rules.high,
            };
            let one_pass = f.trusted_triangles(&tris, rule);
            let mut by_region = [0.0; AREA_K];
            for (k, tri) in tris.iter().enumerate() {
                let mut one = [0.0; AREA_K];
                f.accumulate_rule(rule(k), tri, &mut one);
                for (s, v) in by_region.iter_mut().zip(one) {
                    *s += v;
                }
            }
            let used = if jacobian { AREA_K } else { 10 };
            for (c, (a, b)) in one_pass.iter().zip(by_region).enumerate().take(used) {
                assert!((a - b).abs() <= 1e-14 * by_region[PLAIN], "column {c}: {a} vs {b}");
            }
            assert!(one_pass[used..].iter().all(|&x| x == 0.0));
            assert!(by_region[PLAIN] > 0.0 && by_region[T_RATE].abs() > 0.0);
        }
    }

    /// The arc integrand's own node loops (Gauss–Kronrod 3/7 sharing its Gauss nodes,
    /// Gauss–Legendre 5 placed in lanes) give the bits of the default ones.
    #[test]
    fn arcs_in_lanes_give_the_bits_of_the_default_node_loops() {
        let field = DensityField {
            floor: 0.01,
            hotspots: vec![Hotspot::fixed(Spherical { polar: 0.6, azimuth: 0.1 }, 0.3, 10.0)],
        };
        let density = field.freeze(8.0, 0.0);
        let site = Spherical { polar: 0.55, azimuth: 0.05 }.unit();
        // arcs under 0.5 rad: Gauss–Kronrod 3/7, bisected near the hot spot; a longer
        // one: 7/15; without features and with a tolerance to trust, Gauss–Legendre 5
        let arcs =
            [((0.5, 0.0), (0.62, 0.2)), ((0.3, -0.4), (0.4, 0.3)), ((0.2, -1.0), (0.9, 0.6))];
        for (k, (from, to)) in arcs.into_iter().enumerate() {
            let a = Spherical { polar: from.0, azimuth: from.1 }.unit();
            let b = Spherical { polar: to.0, azimuth: to.1 }.unit();
            for trust_tol in [None, Some(5e-9)] {
                let g = ArcIntegrand {
                    site,
                    density: &density,
                    ln_scale: 0.0,
                    terms: u64::MAX,
                    features: &[],
                    trust_tol,
                    all_trusted: false,
                    series_terms: Kernel::terms_for(0.1),
                    exact: false,
                };
                let ends = [a, b];
                let gauss_legendre = g.plan(&ends, crate::geometry::angle_between(&a, &b)).arc;
                assert_eq!(gauss_legendre, trust_tol.is_some() && k < 2);
                for tol in [1e-4, 1e-9, 1e-12] {
                    let once = integrate_arc(&a, &b, &g, tol, 10);
                    let twice = integrate_arc(&a, &b, &Separately(&g), tol, 10);
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&once), bits(&twice), "arc {k}, {trust_tol:?}, tol {tol:e}");
                    assert!(once.iter().all(|x| x.is_finite()) && once[0] != 0.0);
                }
                // a NaN end gives NaN sums (rejected by the caller), not a panic
                let nan = Vec3::new(f64::NAN, 0.0, 1.0);
                assert!(integrate_arc(&nan, &b, &g, 1e-9, 3).iter().all(|x| x.is_nan()));
            }
        }
    }

    /// Arcs packed across chunks ([`PackedArcs`]) give each arc's own Gauss–Legendre 5
    /// sum (the same nodes and weights, summed in another order), whatever the number of
    /// arcs (their 5 nodes straddle the chunks of 8 differently).
    #[test]
    fn packed_arcs_give_each_arcs_own_sum() {
        let field = DensityField {
            floor: 0.05,
            hotspots: vec![Hotspot::fixed(Spherical { polar: 0.6, azimuth: 0.1 }, 2.2, 10.0)],
        };
        let density = field.freeze(8.0, 0.0);
        let site = Spherical { polar: 0.55, azimuth: 0.05 }.unit();
        let g = ArcIntegrand {
            site,
            density: &density,
            ln_scale: 0.0,
            terms: u64::MAX,
            features: &[],
            trust_tol: Some(5e-9),
            all_trusted: true,
            series_terms: Kernel::terms_for(0.1),
            exact: false,
        };
        let mut rnd = crate::testing::uniform(0x1234_5678_9abc_def1);
        for count in 1..=9 {
            let ends: Vec<(Vec3, Vec3)> = (0..count)
                .map(|_| {
                    let mut at = || Spherical { polar: 0.4 + 0.3 * rnd(), azimuth: rnd() - 0.5 };
                    (at().unit(), at().unit())
                })
                .collect();
            let chords: Vec<Chord> = ends.iter().map(|(a, b)| Chord::between(a, b)).collect();
            for rule in [TrustedArc::Five, TrustedArc::Four] {
                let mut sums = vec![[0.0; ARC_K]; count];
                let nodes = rule.nodes();
                packed_arcs(&g, rule, &chords, &mut sums);
                for ((a, b), packed) in ends.iter().zip(&sums) {
                    let alone = if rule == TrustedArc::Five {
                        integrate_arc(a, b, &g, 1e-9, 10) // trusts Gauss–Legendre 5 whole
                    } else {
                        let chord = Chord::between(a, b);
                        let (us, weights): (Vec<Vec3>, Vec<f64>) = nodes
                            .iter()
                            .map(|&(x, w)| {
                                let (u, jac) = chord.node(0.5, 0.5, x);
                                (u, w * jac)
                            })
                            .unzip();
                        let mut sum = [0.0; ARC_K];
                        g.accumulate_nodes(&us, &weights, &mut sum);
                        sum
                    };
                    let scale = alone.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                    for (p, q) in packed.iter().zip(&alone) {
                        assert!(
                            (p - q).abs() <= 1e-14 * scale,
                            "{count} arcs, {rule:?}: {p:e} against {q:e}"
                        );
                    }
                    assert!(packed[0] != 0.0);
                }
            }
        }
    }

    /// On a bisector the neighbour's columns, built from the cell's own with
    /// site − n_j (see [`nodes::ARC_K`]), are kφ v (P_j u)ᵀ and hφ P_j u summed node by
    /// node.
    #[test]
    fn the_neighbours_arc_columns_follow_from_the_cells_own() {
        let field = DensityField {
            floor: 0.0,
            hotspots: vec![Hotspot::fixed(Spherical { polar: 0.6, azimuth: 0.1 }, 2.2, 10.0)],
        };
        let density = field.freeze(8.0, 0.0);
        let site = Spherical { polar: 0.5, azimuth: 0.0 }.unit();
        let neighbour = Spherical { polar: 0.62, azimuth: 0.15 }.unit();
        // two points of the bisector plane (normal site − n_j), on the sphere
        let normal = (site - neighbour).normalize();
        let mid = (site + neighbour).normalize();
        let along = normal.cross(&mid);
        let (a, b) = ((mid + along * 0.08).normalize(), (mid - along * 0.06).normalize());
        let g = ArcIntegrand {
            site,
            density: &density,
            ln_scale: 0.0,
            terms: u64::MAX,
            features: &[],
            trust_tol: None,
            all_trusted: false,
            series_terms: Kernel::terms_for(0.1),
            exact: false,
        };
        let sum = integrate_arc(&a, &b, &g, 1e-13, 12);
        let (gi, bi) = (sym_matrix(&sum[0..6]), vec_at(&sum, 6));
        let toward = site - neighbour;
        let (gj, bj) = (gi + bi * toward.transpose(), bi + toward * sum[9]);
        // the direct sums, by Gauss–Legendre on many nodes of the same arc
        let (mut gj_direct, mut bj_direct) = (Mat3::zeros(), Vec3::zeros());
        let chord = Chord::between(&a, &b);
        let nodes = 400;
        for k in 0..nodes {
            let (mid_s, half) = ((k as f64 + 0.5) / nodes as f64, 0.5 / nodes as f64);
            for (x, w) in GL5 {
                let (u, jac) = chord.node(mid_s, half, x);
                let s = u.dot(&site);
                let v = u - site * s;
                let kern = Kernel::new(s, v.norm());
                let phi = density.sample(&u, 0.0).value * w * jac;
                let pu = u - neighbour * u.dot(&neighbour);
                gj_direct += v * pu.transpose() * (kern.k * phi);
                bj_direct += pu * (s * kern.k * phi);
            }
        }
        let scale = gi.abs().max();
        assert!((gj - gj_direct).abs().max() <= 1e-11 * scale, "{gj} against {gj_direct}");
        assert!((bj - bj_direct).abs().max() <= 1e-11 * scale, "{bj} against {bj_direct}");
        // and they differ from the cell's own blocks (the test sees the neighbour)
        assert!((gj - gi).abs().max() > 1e-3 * scale);
    }
}
