//! Quadrature on the unit sphere: cubature over spherical triangles and Gauss rules
//! along great-circle arcs, each either trusted a priori or adaptive with an error
//! estimate.
//!
//! A spherical triangle (a, b, c) is the radial projection of the planar triangle with
//! the same corners: x(λ) = λ₀a + λ₁b + λ₂c, u = x/‖x‖, dΩ = det(a, b, c)/‖x‖³ dλ₁dλ₂.
//!
//! * **A priori.** Where the integrand's smoothness is known (the density's hot spots,
//!   see `Smoothness`), a single rule is used when its measured error model is
//!   within the tolerance: the 7-point degree-5 rule of Radon (1948), else the 12-point
//!   degree-7 rule of Gatermann (1988), else the 16-point degree-8 rule of Dunavant (1985)
//!   (`TrustedRule`); Gauss–Legendre 5, or 4 where its own model allows, on arcs
//!   (`TrustedArc`). Where an upper bound of their models over the cell trusts a rule,
//!   all of a cell's triangles take it without being planned one by one (each trusts it
//!   or a cheaper one; `Plan::a_priori_cell`). Two neighbouring triangles under
//!   Gatermann's rule share the last, half-full chunk of their nodes.
//! * **Adaptive.** Otherwise both triangle rules are applied and their difference
//!   estimates the error of the degree-8 result; triangles whose estimate exceeds their
//!   share of the tolerance are split in four at the edge midpoints (exactly tiling the
//!   spherical triangle), worst first, up to `max_depth`; a triangle whose model trusts
//!   the degree-14 conical product of Gauss–Legendre 8 (64 points, `TrustedRule::Top`)
//!   takes that rule instead of its split. Arcs use Gauss–Kronrod 3/7 or 7/15 with
//!   bisection, on the arc's chord (no trigonometry per node).

use serde::{Deserialize, Serialize};

use crate::error::{CoverageError, check_positive};
use crate::geometry::Vec3;

mod model;
mod rules;

pub(crate) use model::{PLAN_LANES, Plan, TrustedArc, TrustedRule, geometry_envelope};
use rules::{GK7, GK15, SHORT_ARC};
pub(crate) use rules::{GL4, GL5};
pub(crate) use rules::{MAX_NODES, RuleLanes, Rules};

/// Accuracy of the cell integrals.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct QuadratureConfig {
    /// Relative tolerance: target error of the mass relative to the cell's ∫φ, and of
    /// the centroid relative to the cell's size.
    pub rel_tol: f64,
    /// Maximum number of 4-way subdivisions of a cell's triangle (or bisections of an arc).
    pub max_depth: u32,
    /// Most triangles added per cell by error-driven refinement (refinement forced by a
    /// narrow hot spot is bounded by `max-depth` alone). Reached where the density varies
    /// by more than ~e^40 across a cell (a sharp hot spot, no floor, a cell far from it:
    /// there the centroid is a boundary-layer limit and ~1e-3 of the cell is plenty), and
    /// by the largest cells (N ≤ 6) over a floor or a uniform density, where the
    /// geometry's error envelope keeps the estimate up (their centroids are then within
    /// ~1e-11 of the cell).
    pub max_triangles: u32,
}

impl Default for QuadratureConfig {
    fn default() -> Self {
        QuadratureConfig { rel_tol: 1e-8, max_depth: 10, max_triangles: 160 }
    }
}

impl QuadratureConfig {
    /// Errors name the field.
    pub fn validate(&self) -> Result<(), CoverageError> {
        check_positive("quadrature.rel-tol", self.rel_tol)?;
        if self.max_triangles < 16 {
            return Err(CoverageError::Invalid(format!(
                "quadrature.max-triangles must be ≥ 16, got {}",
                self.max_triangles
            )));
        }
        if self.max_depth > 20 {
            return Err(CoverageError::Invalid(format!(
                "quadrature.max-depth must be ≤ 20, got {}",
                self.max_depth
            )));
        }
        Ok(())
    }
}

/// Error of the higher-order result from the difference of the pair.
///
/// |high − low| measures the *lower* rule's error. The pairs here (degree 8/5 on
/// triangles, 22/13 on arcs) have errors that scale like e_high ≈ e_low^1.5 relative to
/// the integral's size, so we use the form of QUADPACK's estimate (QK21 et al.),
/// `size · min(1, (c · |high − low| / size)^1.5)`, with c = 4 instead of QUADPACK's 200
/// (calibrated on Gaussian hot spots: the degree-8 error was at most 2.5·e₅^1.5; the
/// delivered centroid accuracy is checked against refined runs in `tests/accuracy.rs`
/// for smooth and sharp densities, and reported by the benchmarks).
fn estimated_error(diff: f64, size: f64) -> f64 {
    if size <= 0.0 || !size.is_finite() {
        return diff;
    }
    let x = 4.0 * diff / size;
    size * (x * x.sqrt()).min(1.0) // x^1.5 without powf
}

/// A vector-valued integrand over unit directions.
pub(crate) trait Integrand<const K: usize> {
    /// Values at unit direction `u` (to be multiplied by the area or length element).
    fn eval(&self, u: &Vec3) -> [f64; K];
    /// `acc += Σ_k weights[k] · eval(us[k])` over the nodes of one rule; an integrand may
    /// evaluate its parts for all nodes at once (independent iterations, shared setup)
    /// and fold the weights in early.
    #[inline]
    fn accumulate_nodes(&self, us: &[Vec3], weights: &[f64], acc: &mut [f64; K]) {
        for (u, w) in us.iter().zip(weights) {
            axpy(acc, *w, &self.eval(u));
        }
    }
    /// `kronrod +=` the nodes `us` under the weights `wk`, and `gauss +=` the nodes where
    /// `is_gauss` is set under the weights `wg`: the same sums as
    /// [`Integrand::accumulate_nodes`] on the Gauss nodes alone, in their order. An
    /// integrand may evaluate the shared nodes once.
    #[inline]
    fn accumulate_kronrod_gauss(
        &self,
        us: &[Vec3],
        (wk, wg): (&[f64], &[f64]),
        is_gauss: &[bool],
        kronrod: &mut [f64; K],
        gauss: &mut [f64; K],
    ) {
        kronrod_gauss_separately(self, us, (wk, wg), is_gauss, kronrod, gauss);
    }
    /// `acc +=` Gauss–Legendre 5 on the parameters mid ± half of `chord`
    /// ([`Chord::node`]); an integrand may place the nodes itself, in lanes.
    #[inline]
    fn accumulate_gauss_legendre(&self, chord: &Chord, mid: f64, half: f64, acc: &mut [f64; K]) {
        let mut us = [Vec3::zeros(); GL5.len()];
        let mut weights = [0.0; GL5.len()];
        for (k, &(x, w)) in GL5.iter().enumerate() {
            let (u, jac) = chord.node(mid, half, x);
            (us[k], weights[k]) = (u, w * jac);
        }
        self.accumulate_nodes(&us, &weights, acc);
    }
    /// `acc +=` the triangle rule `rule` on `tri` (radially projected, see the module
    /// docs); an integrand may place the nodes itself, in lanes.
    #[inline]
    fn accumulate_rule(&self, rule: &RuleLanes, tri: &[Vec3; 3], acc: &mut [f64; K]) {
        let (us, weights) = rule.place(tri);
        self.accumulate_nodes(&us[..rule.len], &weights[..rule.len], acc);
    }
    /// The size of an error vector, in the units the tolerance is given in.
    fn error_norm(&self, err: &[f64; K]) -> f64;
    /// The magnitude of a value, in the same units (the `size` of [`estimated_error`]).
    fn magnitude(&self, value: &[f64; K]) -> f64 {
        self.error_norm(value)
    }
    /// What is known of a region before any node is evaluated: `points` are the corners
    /// (triangle) or ends (arc), `size` its largest extent in radians. The default:
    /// nothing (no forced split, the adaptive pair).
    fn plan(&self, _points: &[Vec3], _size: f64) -> Plan {
        Plan::default()
    }
    /// [`Integrand::plan`] of several triangles (at most [`PLAN_LANES`]; `sizes` their
    /// extents) into `plans`; an integrand may plan them together.
    fn plan_triangles(&self, tris: &[[Vec3; 3]], sizes: &[f64], plans: &mut [Plan]) {
        for ((tri, size), plan) in tris.iter().zip(sizes).zip(plans) {
            *plan = self.plan(tri, *size);
        }
    }
    /// The least error the pair's estimate may claim on a triangle (in the units of
    /// `error_norm`; see [`Region`]'s `error`). The default: none.
    fn least_error(&self, _tri: &[Vec3; 3], _size: f64) -> f64 {
        0.0
    }
}

/// [`Integrand::accumulate_kronrod_gauss`] with the Gauss nodes evaluated again, on their
/// own (the default). The rules here have at most [`MOST_GAUSS_NODES`] Gauss nodes; any
/// beyond are not summed.
pub(crate) fn kronrod_gauss_separately<const K: usize, F: Integrand<K> + ?Sized>(
    f: &F,
    us: &[Vec3],
    (wk, wg): (&[f64], &[f64]),
    is_gauss: &[bool],
    kronrod: &mut [f64; K],
    acc: &mut [f64; K],
) {
    f.accumulate_nodes(us, wk, kronrod);
    let mut gauss_us = [Vec3::zeros(); MOST_GAUSS_NODES];
    let (mut weights, mut count) = ([0.0; MOST_GAUSS_NODES], 0);
    let nodes = us.iter().zip(wg).zip(is_gauss).filter(|(_, g)| **g);
    for ((u, w), _) in nodes.take(MOST_GAUSS_NODES) {
        (gauss_us[count], weights[count]) = (*u, *w);
        count += 1;
    }
    f.accumulate_nodes(&gauss_us[..count], &weights[..count], acc);
}

/// The Gauss nodes of Gauss–Kronrod 7/15, the larger rule.
const MOST_GAUSS_NODES: usize = 7;

/// det(a, b, c)/2 of a triangle of unit vectors, as a·((b−a)×(c−a))/2: the differences
/// keep full relative accuracy on tiny triangles, where b×c of nearly parallel unit
/// vectors would cancel. The radially projected rules' area factor; below the spherical
/// area by O(size²).
#[inline]
pub(crate) fn half_det(tri: &[Vec3; 3]) -> f64 {
    0.5 * tri[0].dot(&(tri[1] - tri[0]).cross(&(tri[2] - tri[0])))
}

/// Largest angle between any two of `points` (radians; chord-based, fine for sizes).
fn extent(points: &[Vec3]) -> f64 {
    angle_of_chord(longest_chord2(points).sqrt())
}

/// The square of the largest distance between any two of `points` (√ is monotone and
/// correctly rounded: its root is the largest of the distances).
#[inline]
pub(crate) fn longest_chord2(points: &[Vec3]) -> f64 {
    let mut chord2: f64 = 0.0;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            chord2 = chord2.max((a - b).norm_squared());
        }
    }
    chord2
}

/// The angle of a chord of the unit sphere.
#[inline]
pub(crate) fn angle_of_chord(chord: f64) -> f64 {
    2.0 * (0.5 * chord).min(1.0).asin()
}

/// The least and the largest [`extent`] of `tris` (two arcsines, not one per triangle).
#[cfg(test)]
pub(crate) fn extent_range(tris: &[[Vec3; 3]]) -> (f64, f64) {
    let (mut least, mut largest) = (f64::INFINITY, 0.0f64);
    for tri in tris {
        let chord2 = longest_chord2(tri);
        least = least.min(chord2);
        largest = largest.max(chord2);
    }
    (angle_of_chord(least.sqrt()), angle_of_chord(largest.sqrt()))
}

#[inline]
fn axpy<const K: usize>(acc: &mut [f64; K], w: f64, x: &[f64; K]) {
    for (a, v) in acc.iter_mut().zip(x) {
        *a += w * v;
    }
}

fn apply_rule<const K: usize, F: Integrand<K>>(
    rule: &RuleLanes,
    tri: &[Vec3; 3],
    f: &F,
) -> [f64; K] {
    let mut acc = [0.0; K];
    f.accumulate_rule(rule, tri, &mut acc);
    acc
}

/// One triangle of a globally adaptive integration.
#[derive(Debug, Clone)]
pub(crate) struct Region<const K: usize> {
    tri: [Vec3; 3],
    /// Degree-8 value (zero, never read, for a forced region below the first pass).
    pub high: [f64; K],
    /// Degree-8 minus degree-5 (zero for a forced region).
    diff: [f64; K],
    depth: u32,
    /// Must be split before its value is trusted (see [`Plan::must_split`]).
    forced: bool,
    /// Least error of the pair's estimate ([`Integrand::least_error`]; zero for a
    /// trusted region, whose model includes it).
    least_error: f64,
    /// Takes [`TrustedRule::Top`] rather than a split ([`Plan::top`]).
    top: bool,
}

impl<const K: usize> Region<K> {
    #[cfg(test)]
    pub(crate) fn new<F: Integrand<K>>(tri: [Vec3; 3], depth: u32, max_depth: u32, f: &F) -> Self {
        let size = extent(&tri);
        let plan = f.plan(&tri, size);
        Region::planned(tri, depth, max_depth, f, size, plan)
    }

    /// `regions +=` the triangles `tris` at `depth`, planned together
    /// ([`Integrand::plan_triangles`]): each the same as if planned alone.
    pub(crate) fn push_all<F: Integrand<K>>(
        regions: &mut Vec<Self>,
        tris: &[[Vec3; 3]],
        depth: u32,
        max_depth: u32,
        f: &F,
    ) {
        for batch in tris.chunks(PLAN_LANES) {
            let mut plans = [(0.0, Plan::default()); PLAN_LANES];
            Region::<K>::plan_batch(batch, f, &mut plans[..batch.len()]);
            for (tri, (size, plan)) in batch.iter().zip(plans) {
                regions.push(Region::planned(*tri, depth, max_depth, f, size, plan));
            }
        }
    }

    /// `plans +=` each triangle's extent and plan, as [`Region::push_all`] makes them.
    pub(crate) fn plan_all<F: Integrand<K>>(
        tris: &[[Vec3; 3]],
        f: &F,
        plans: &mut Vec<(f64, Plan)>,
    ) {
        for batch in tris.chunks(PLAN_LANES) {
            let mut batch_plans = [(0.0, Plan::default()); PLAN_LANES];
            Region::<K>::plan_batch(batch, f, &mut batch_plans[..batch.len()]);
            plans.extend_from_slice(&batch_plans[..batch.len()]);
        }
    }

    /// [`Region::push_all`] with the plans of [`Region::plan_all`].
    pub(crate) fn push_planned<F: Integrand<K>>(
        regions: &mut Vec<Self>,
        tris: &[[Vec3; 3]],
        plans: &[(f64, Plan)],
        depth: u32,
        max_depth: u32,
        f: &F,
    ) {
        for (tri, &(size, plan)) in tris.iter().zip(plans) {
            regions.push(Region::planned(*tri, depth, max_depth, f, size, plan));
        }
    }

    /// The extents and plans of up to [`PLAN_LANES`] triangles, made together.
    fn plan_batch<F: Integrand<K>>(batch: &[[Vec3; 3]], f: &F, out: &mut [(f64, Plan)]) {
        let mut sizes = [0.0; PLAN_LANES];
        for (size, tri) in sizes.iter_mut().zip(batch) {
            *size = extent(tri);
        }
        let mut plans = [Plan::default(); PLAN_LANES];
        f.plan_triangles(batch, &sizes[..batch.len()], &mut plans[..batch.len()]);
        for ((o, size), plan) in out.iter_mut().zip(sizes).zip(plans) {
            *o = (size, plan);
        }
    }

    /// The region of `tri`, whose extent is `size`, under `plan`.
    #[inline(always)] // built in place in the regions' vector, not copied there
    fn planned<F: Integrand<K>>(
        tri: [Vec3; 3],
        depth: u32,
        max_depth: u32,
        f: &F,
        size: f64,
        plan: Plan,
    ) -> Self {
        let rules = Rules::get();
        let forced = depth < max_depth && plan.must_split;
        if forced && depth > 0 {
            // split before its value is ever read: `integrate_regions` pops the infinite
            // errors first, and a forced region lies above `max_depth`. Only a first
            // pass's values are read before that (for the tolerance's scale), so deeper
            // forced regions are not evaluated at all: 23 nodes each.
            let (high, diff) = ([0.0; K], [0.0; K]);
            return Region { tri, high, diff, depth, forced, least_error: 0.0, top: false };
        }
        if !forced && let Some(trusted) = plan.rule {
            let high = apply_rule(rules.trusted(trusted), &tri, f);
            return Region {
                tri,
                high,
                diff: [0.0; K],
                depth,
                forced,
                least_error: 0.0,
                top: false,
            };
        }
        let high = apply_rule(&rules.high, &tri, f);
        let diff = if forced {
            [0.0; K]
        } else {
            let mut d = high;
            axpy(&mut d, -1.0, &apply_rule(&rules.low, &tri, f));
            d
        };
        let least_error = f.least_error(&tri, size);
        Region { tri, high, diff, depth, forced, least_error, top: !forced && plan.top }
    }

    /// The region under [`TrustedRule::Top`], in place of its split: its model is within
    /// the tolerance, so its value is trusted (no error left).
    fn take_top<F: Integrand<K>>(&mut self, f: &F) {
        self.high = apply_rule(&Rules::get().top, &self.tri, f);
        self.diff = [0.0; K];
        self.least_error = 0.0;
        self.top = false;
    }

    /// The pair's estimate ([`estimated_error`]), but never below the integrand's
    /// [`Integrand::least_error`].
    fn error<F: Integrand<K>>(&self, f: &F) -> f64 {
        if self.forced {
            f64::INFINITY
        } else {
            let estimate = estimated_error(f.error_norm(&self.diff), f.magnitude(&self.high));
            // not `max`, which would turn a NaN estimate into a number
            if self.least_error > estimate { self.least_error } else { estimate }
        }
    }
}

#[derive(Debug, PartialEq)]
struct ByError(f64, usize);
impl Eq for ByError {}
impl PartialOrd for ByError {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for ByError {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// The working storage of [`integrate_regions`]' refinement, kept between calls.
#[derive(Debug, Default)]
pub(crate) struct Refinement {
    heap: std::collections::BinaryHeap<ByError>,
    alive: Vec<bool>,
}

/// Globally adaptive ∫ f dΩ over a set of spherical triangles: always split the
/// triangle with the largest estimated error (forced ones first) until the total
/// estimate is within `tol`, no triangle may be split further (`max_depth`), or
/// `max_regions` triangles have been added by error-driven splits. Returns the integral
/// and the number of triangles evaluated.
pub(crate) fn integrate_regions<const K: usize, F: Integrand<K>>(
    regions: &mut Vec<Region<K>>,
    refinement: &mut Refinement,
    f: &F,
    tol: f64,
    max_depth: u32,
    max_regions: usize,
) -> ([f64; K], usize) {
    let mut evaluated = regions.len();
    let (mut total_err, mut forced) = (0.0, 0usize);
    for r in regions.iter() {
        let e = r.error(f);
        if e.is_finite() {
            total_err += e;
        } else if e.is_infinite() {
            forced += 1;
        }
    }
    let sum_values = |regions: &[Region<K>], alive: &[bool]| {
        let mut acc = [0.0; K];
        for (r, _) in regions.iter().zip(alive).filter(|(_, a)| **a) {
            axpy(&mut acc, 1.0, &r.high);
        }
        acc
    };
    if forced == 0 && total_err <= tol {
        let mut acc = [0.0; K];
        for r in regions.iter() {
            axpy(&mut acc, 1.0, &r.high);
        }
        return (acc, evaluated);
    }
    let Refinement { heap, alive } = refinement;
    heap.clear();
    heap.extend(regions.iter().enumerate().map(|(i, r)| ByError(r.error(f), i)));
    alive.clear();
    alive.resize(regions.len(), true);
    // Forced splits are bounded by geometry (and max_depth); `max_regions` caps the
    // splits driven by the error estimate.
    let mut estimated_splits = 0usize;
    while forced > 0 || (total_err > tol && estimated_splits + 4 <= max_regions) {
        let Some(ByError(err, idx)) = heap.pop() else { break };
        if regions[idx].depth >= max_depth {
            continue; // cannot split: its value and error stay
        }
        if err.is_infinite() {
            forced -= 1;
        } else {
            total_err -= err;
            if regions[idx].top {
                // one rule trusted on the whole region instead of its refinement
                regions[idx].take_top(f);
                heap.push(ByError(regions[idx].error(f), idx));
                estimated_splits += 1;
                evaluated += 1;
                continue;
            }
            estimated_splits += 4;
        }
        alive[idx] = false;
        let [a, b, c] = regions[idx].tri;
        let depth = regions[idx].depth + 1;
        let (ab, bc, ca) = ((a + b).normalize(), (b + c).normalize(), (c + a).normalize());
        let first_child = regions.len();
        let children = [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]];
        Region::push_all(regions, &children, depth, max_depth, f);
        for (k, r) in regions.iter().enumerate().skip(first_child) {
            let e = r.error(f);
            if e.is_infinite() {
                forced += 1;
            } else {
                total_err += e;
            }
            heap.push(ByError(e, k));
            alive.push(true);
        }
        evaluated += 4;
    }
    (sum_values(regions, alive), evaluated)
}

/// ∫ f dΩ over one spherical triangle (counter-clockwise unit vectors) to an absolute
/// error `tol`.
#[cfg(test)]
pub(crate) fn integrate_triangle<const K: usize, F: Integrand<K>>(
    tri: [Vec3; 3],
    f: &F,
    tol: f64,
    max_depth: u32,
) -> ([f64; K], usize) {
    let mut regions = vec![Region::new(tri, 0, max_depth, f)];
    integrate_regions(&mut regions, &mut Refinement::default(), f, tol, max_depth, usize::MAX)
}

/// ∫ f dα along the minor great-circle arc from `a` to `b` (unit vectors), adaptively
/// to an absolute error `tol`; α is arc length on the unit sphere.
///
/// The arc is the radial projection of the chord x(s) = a + s(b − a), s ∈ [0, 1], with
/// dα = ‖a × b‖/‖x‖² ds: no trigonometry per node (arcs are at most 120°).
pub(crate) fn integrate_arc<const K: usize, F: Integrand<K>>(
    a: &Vec3,
    b: &Vec3,
    f: &F,
    tol: f64,
    max_depth: u32,
) -> [f64; K] {
    let chord = Chord::between(a, b);
    if chord.rate <= 0.0 && a.dot(b) > 0.0 {
        return [0.0; K];
    }
    arc_segment(&chord, 0.0, 1.0, f, tol, max_depth)
}

/// The chord a + s·step of an arc and ‖a × b‖.
pub(crate) struct Chord {
    pub a: Vec3,
    pub step: Vec3,
    pub rate: f64,
}

impl Chord {
    /// The chord from `a` to `b` (unit vectors).
    #[inline]
    pub(crate) fn between(a: &Vec3, b: &Vec3) -> Self {
        Chord { a: *a, step: b - a, rate: a.cross(b).norm() }
    }

    fn unit(&self, s: f64) -> Vec3 {
        (self.a + self.step * s).normalize()
    }

    /// The unit vector at s = mid + half·x and its arc-length element dα/dx.
    #[inline]
    pub(crate) fn node(&self, mid: f64, half: f64, x: f64) -> (Vec3, f64) {
        let s = half.mul_add(x, mid);
        let (a, step) = (self.a, self.step);
        let p = Vec3::new(step.x.mul_add(s, a.x), step.y.mul_add(s, a.y), step.z.mul_add(s, a.z));
        // one division per node: the reciprocal of the norm, then products
        let inv = crate::fastmath::inv_norm((p.x, p.y, p.z));
        (p * inv, half * self.rate * (inv * inv))
    }
}

fn arc_segment<const K: usize, F: Integrand<K>>(
    chord: &Chord,
    from: f64,
    to: f64,
    f: &F,
    tol: f64,
    depth: u32,
) -> [f64; K] {
    let half = 0.5 * (to - from);
    let mid = 0.5 * (to + from);
    let ends = [chord.unit(from), chord.unit(to)];
    let angle = crate::geometry::angle_between(&ends[0], &ends[1]);
    let plan = f.plan(&ends, angle);
    if depth > 0 && plan.must_split {
        let mut left = arc_segment(chord, from, mid, f, tol / 2.0, depth - 1);
        axpy(&mut left, 1.0, &arc_segment(chord, mid, to, f, tol / 2.0, depth - 1));
        return left;
    }
    if plan.arc {
        let mut acc = [0.0; K];
        f.accumulate_gauss_legendre(chord, mid, half, &mut acc);
        return acc;
    }
    // The Kronrod nodes, and the Gauss subset's sum (an integrand may reuse the shared
    // nodes' values, see `accumulate_kronrod_gauss`).
    let rule: &[(f64, f64, f64)] = if angle < SHORT_ARC { &GK7 } else { &GK15 };
    let (mut us, mut wk, mut wg) = ([Vec3::zeros(); 15], [0.0; 15], [0.0; 15]);
    let (mut is_gauss, mut count) = ([false; 15], 0);
    for &(x, w_kronrod, w_gauss) in rule {
        let nodes: &[f64] = if x == 0.0 { &[0.0] } else { &[x, -x] };
        for &s in nodes {
            let (u, jac) = chord.node(mid, half, s);
            (us[count], wk[count], wg[count]) = (u, w_kronrod * jac, w_gauss * jac);
            is_gauss[count] = w_gauss != 0.0;
            count += 1;
        }
    }
    let (mut kronrod, mut gauss) = ([0.0; K], [0.0; K]);
    if depth == 0 {
        f.accumulate_nodes(&us[..count], &wk[..count], &mut kronrod);
        return kronrod;
    }
    let weights = (&wk[..count], &wg[..count]);
    f.accumulate_kronrod_gauss(&us[..count], weights, &is_gauss[..count], &mut kronrod, &mut gauss);
    let mut diff = kronrod;
    axpy(&mut diff, -1.0, &gauss);
    if estimated_error(f.error_norm(&diff), f.magnitude(&kronrod)) <= tol {
        return kronrod;
    }
    let mut left = arc_segment(chord, from, mid, f, tol / 2.0, depth - 1);
    axpy(&mut left, 1.0, &arc_segment(chord, mid, to, f, tol / 2.0, depth - 1));
    left
}
#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    struct Poly;
    impl Integrand<2> for Poly {
        fn eval(&self, u: &Vec3) -> [f64; 2] {
            [1.0, (3.0 * u.z).exp()]
        }
        fn error_norm(&self, err: &[f64; 2]) -> f64 {
            err[0].abs().max(err[1].abs())
        }
    }

    #[test]
    fn octant_area_and_an_exponential_moment() {
        let tri = [Vec3::x(), Vec3::y(), Vec3::z()];
        let (v, _) = integrate_triangle(tri, &Poly, 1e-13, 10);
        assert!((v[0] - PI / 2.0).abs() < 1e-12, "{}", v[0]);
        // ∫ e^{3z} over the octant = (π/2) ∫_0^1 e^{3z} dz = (π/2)(e³ − 1)/3
        let exact = PI / 2.0 * (3f64.exp() - 1.0) / 3.0;
        assert!((v[1] - exact).abs() < 1e-11 * exact, "{} vs {exact}", v[1]);
    }

    /// [`Poly`], counting its evaluations, with the plan `plan(size)` for a region of
    /// extent `size`.
    struct CountingPoly<P> {
        plan: P,
        evaluations: std::cell::Cell<usize>,
    }
    impl<P: Fn(f64) -> Plan> CountingPoly<P> {
        fn new(plan: P) -> Self {
            CountingPoly { plan, evaluations: Default::default() }
        }
    }
    impl<P: Fn(f64) -> Plan> Integrand<2> for CountingPoly<P> {
        fn eval(&self, u: &Vec3) -> [f64; 2] {
            self.evaluations.set(self.evaluations.get() + 1);
            Poly.eval(u)
        }
        fn error_norm(&self, err: &[f64; 2]) -> f64 {
            Poly.error_norm(err)
        }
        fn plan(&self, _points: &[Vec3], size: f64) -> Plan {
            (self.plan)(size)
        }
    }

    /// A forced region is split before its value is read: only the first pass's is
    /// evaluated (for the tolerance's scale), deeper ones not at all; the result is
    /// still the refinement's to the tolerance.
    #[test]
    fn forced_regions_below_the_first_pass_are_not_evaluated() {
        let octant = [Vec3::x(), Vec3::y(), Vec3::z()];
        // every region wider than 0.6 rad forced to split, as a hot spot narrower than the
        // rule's node spacing forces it
        let forced = CountingPoly::new(|size| Plan { must_split: size > 0.6, ..Plan::default() });
        let (v, regions) = integrate_triangle(octant, &forced, 1e-13, 10);
        // the forced regions, as the refinement subdivides them (each into 4)
        fn forced_in(tri: [Vec3; 3], split_above: f64) -> usize {
            if extent(&tri) <= split_above {
                return 0;
            }
            let [a, b, c] = tri;
            let (ab, bc, ca) = ((a + b).normalize(), (b + c).normalize(), (c + a).normalize());
            let children = [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]];
            1 + children.into_iter().map(|t| forced_in(t, split_above)).sum::<usize>()
        }
        let deeper = forced_in(octant, 0.6) - 1;
        assert!(deeper >= 4, "{deeper} forced regions below the first");
        let rules = Rules::get();
        let pair = rules.high.len + rules.low.len;
        // the first pass's degree-8 value, nothing for the deeper forced regions, the
        // pair on every other region
        let expected = rules.high.len + pair * (regions - 1 - deeper);
        assert_eq!(forced.evaluations.get(), expected, "{regions} regions");
        let exact = PI / 2.0 * (3f64.exp() - 1.0) / 3.0;
        assert!((v[1] - exact).abs() < 1e-11 * exact, "{} vs {exact}", v[1]);
    }

    /// A region whose pair's estimate asks for a split takes the degree-14 rule instead,
    /// when its plan trusts that rule: no child is evaluated.
    #[test]
    fn a_region_trusting_the_degree_14_rule_takes_it_instead_of_a_split() {
        let octant = [Vec3::x(), Vec3::y(), Vec3::z()];
        // the degree-14 rule trusted on every region (as the model trusts it on one long
        // against a smooth density)
        let top = CountingPoly::new(|_| Plan { top: true, ..Plan::default() });
        let (v, regions) = integrate_triangle(octant, &top, 1e-13, 10);
        let rules = Rules::get();
        assert_eq!(rules.top.len, 64);
        assert_eq!(regions, 2, "the octant, then its degree-14 value");
        assert_eq!(top.evaluations.get(), rules.high.len + rules.low.len + rules.top.len);
        // the pair alone is far from 1e-13 here: the octant's own refinement splits it
        let (_, plain_regions) = integrate_triangle(octant, &Poly, 1e-13, 10);
        assert!(plain_regions > 20, "{plain_regions}");
        // on the whole octant (edges of 90°, where the area element alone varies 5×) the
        // degree-14 value is far closer than Dunavant's
        let exact = PI / 2.0 * (3f64.exp() - 1.0) / 3.0;
        let dunavant = apply_rule(&rules.high, &octant, &Poly);
        let (e14, e8) = ((v[1] - exact).abs(), (dunavant[1] - exact).abs());
        assert!(e14 < 1e-5 * exact && e14 < 0.01 * e8, "{e14:e} against Dunavant's {e8:e}");
        assert_eq!(v, apply_rule(&rules.top, &octant, &Poly));
    }

    #[test]
    fn arc_length_and_moment() {
        let a = Vec3::x();
        let b = Vec3::new(0.0, 0.6, 0.8);
        let v = integrate_arc(&a, &b, &Poly, 1e-13, 10);
        assert!((v[0] - PI / 2.0).abs() < 1e-13);
        // along the arc z = 0.8 sin t, t ∈ [0, π/2]: ∫ e^{2.4 sin t} dt
        let n = 200_000;
        let h = PI / 2.0 / n as f64;
        let reference: f64 = (0..n).map(|i| (2.4 * ((i as f64 + 0.5) * h).sin()).exp() * h).sum();
        assert!((v[1] - reference).abs() < 1e-9, "{} vs {reference}", v[1]);
    }

    #[test]
    fn config_validation() {
        assert!(QuadratureConfig::default().validate().is_ok());
        let bad = QuadratureConfig { rel_tol: 0.0, ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("rel-tol"));
    }
    /// An integrand that is NaN everywhere (a broken density).
    struct NotANumber;

    impl Integrand<1> for NotANumber {
        fn eval(&self, _u: &Vec3) -> [f64; 1] {
            [f64::NAN]
        }
        fn error_norm(&self, err: &[f64; 1]) -> f64 {
            err[0].abs()
        }
    }

    #[test]
    fn a_nan_integrand_is_not_refined_to_the_depth_limit() {
        let tri =
            [Vec3::z(), Vec3::new(0.3, 0.0, 1.0).normalize(), Vec3::new(0.0, 0.3, 1.0).normalize()];
        let (value, evaluated) = integrate_triangle(tri, &NotANumber, 1e-10, 10);
        assert!(value[0].is_nan(), "the NaN reaches the caller, which rejects it");
        assert!(evaluated <= 5, "{evaluated} triangles for a NaN integrand");
    }
}
