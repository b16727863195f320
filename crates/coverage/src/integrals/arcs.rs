//! The arc integrand of a cell's Jacobian blocks (eqs 25–26): its values at a chunk of
//! nodes, Gauss–Legendre rules packed across arcs, and the blocks it adds up to.

use super::{Chunked, RuleNodes, lane_weights, sym_matrix, vec_at};
use crate::cell::GeodesicCell;
use crate::density::{DensityFeature, FrozenDensity, Lanes};
use crate::geometry::{Mat3, Vec3};
use crate::nodes::{self, ARC_K};
use crate::quadrature::{
    Chord, GL4, GL5, Integrand, Plan, QuadratureConfig, TrustedArc, integrate_arc,
    kronrod_gauss_separately,
};

#[derive(Clone, Copy)]
pub(super) struct ArcIntegrand<'a, F> {
    pub(super) site: Vec3,
    pub(super) density: &'a F,
    pub(super) ln_scale: f64,
    /// As [`AreaIntegrand::terms`](super::area::AreaIntegrand::terms).
    pub(super) terms: u64,
    pub(super) features: &'a [DensityFeature],
    /// As [`AreaIntegrand::trust_tol`](super::area::AreaIntegrand::trust_tol), for
    /// Gauss–Legendre 4 or 5 on whole arcs.
    pub(super) trust_tol: Option<f64>,
    /// Every arc of the cell trusts Gauss–Legendre 5 (or 4) by [`Plan::a_priori_arcs`]:
    /// each arc's own plan is known without computing it. Set by
    /// [`add_neighbour_blocks`], which decides it.
    pub(super) all_trusted: bool,
    pub(super) series_terms: usize,
    /// As [`nodes::AreaParts::exact`].
    pub(super) exact: bool,
}

impl<F: FrozenDensity> Integrand<ARC_K> for ArcIntegrand<'_, F> {
    #[inline]
    fn eval(&self, u: &Vec3) -> [f64; ARC_K] {
        let mut values = [0.0; ARC_K];
        self.accumulate_nodes(std::slice::from_ref(u), &[1.0], &mut values);
        values
    }

    /// As [`AreaIntegrand`](super::area::AreaIntegrand)'s.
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
pub(super) fn packed_arcs<F: FrozenDensity>(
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
    /// constant (as the area rules compile theirs).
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

/// Buffers of [`add_neighbour_blocks`], kept between cells: a cell's neighbour arcs
/// under one Gauss–Legendre rule, with their neighbour's index and sums
/// ([`PackedArcs`]).
#[derive(Default)]
pub(super) struct ArcScratch {
    /// The cell's neighbour arcs, grouped by neighbour in the neighbours' order.
    chords: Vec<Chord>,
    /// Each arc's neighbour, an index into [`GeodesicCell::neighbours`].
    owners: Vec<usize>,
    /// Each arc's sums ([`ARC_K`] columns).
    sums: Vec<[f64; ARC_K]>,
}

/// What the arc terms take from the cell's area integrals and its geometry.
#[derive(Clone, Copy)]
pub(super) struct AreaResults {
    /// ∫φ dΩ over the cell (unit sphere, φ scaled by e^(−s) as the arcs' φ is), for the
    /// tolerance's scale.
    pub(super) plain: f64,
    /// m̂_i = ∫h φ dΩ, the same scale: m_i/(r² e^s). Positive (a degenerate cell has no
    /// Jacobian blocks).
    pub(super) m_hat: f64,
    /// c_i − p_i (metres, world frame).
    pub(super) delta: Vec3,
    /// The dome's radius r (metres).
    pub(super) radius: f64,
    /// The cell's size, its security angle (radians).
    pub(super) size: f64,
}

/// The arcs' terms of ∂c_i/∂p_i (eq 25) added to `dc_dp_self`, and the blocks ∂c_i/∂p_j
/// (eq 26) pushed onto `dc_dp_neighbours` (empty on entry), which is then sorted by
/// neighbour id. Every arc whole under
/// Gauss–Legendre 4 or 5 where [`Plan::a_priori_arcs`] trusts one on the cell's longest
/// arc, their nodes packed densely; otherwise each arc adaptively, to a share of
/// rel-tol × ∫φ weighted by its neighbour's chord.
pub(super) fn add_neighbour_blocks<F: FrozenDensity>(
    cell: &GeodesicCell,
    mut g: ArcIntegrand<'_, F>,
    AreaResults { plain, m_hat, delta, radius: r, size }: AreaResults,
    cfg: &QuadratureConfig,
    scratch: &mut ArcScratch,
    (dc_dp_self, dc_dp_neighbours): (&mut Mat3, &mut Vec<(u32, Mat3)>),
) {
    let site = g.site;
    let arc_budget = cfg.rel_tol * plain.abs().max(1e-300) / cell.arcs().len().max(1) as f64;
    let longest = cell.longest_arc();
    let arc_rule = g.trust_tol.and_then(|tol| Plan::a_priori_arcs(g.features, size, longest, tol));
    g.all_trusted = arc_rule.is_some();
    let ArcScratch { chords, owners, sums } = scratch;
    if let Some(rule) = arc_rule {
        chords.clear();
        owners.clear();
        for (k, nb) in cell.neighbours().iter().enumerate() {
            for (start, end) in cell.neighbour_arcs(nb.id) {
                chords.push(Chord::between(start, end));
                owners.push(k);
            }
        }
        sums.clear();
        sums.resize(chords.len(), [0.0; ARC_K]);
        packed_arcs(&g, rule, chords, sums);
    }
    // the packed arcs are grouped by neighbour, in the neighbours' order
    let mut packed = owners.iter().zip(sums.iter()).peekable();
    for (k, nb) in cell.neighbours().iter().enumerate() {
        let mut sum = [0.0; ARC_K];
        if g.all_trusted {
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
        *dc_dp_self += (gi - (delta / r) * bi.transpose()) * inv;
        dc_dp_neighbours.push((nb.id, -(gj - (delta / r) * bj.transpose()) * inv));
    }
    // ids are distinct: the unstable sort's order is the stable one's
    dc_dp_neighbours.sort_unstable_by_key(|(id, _)| *id);
}
