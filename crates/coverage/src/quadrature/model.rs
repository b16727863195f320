//! The a-priori error model: which rule can be trusted on a region without an error
//! estimate, from what is known of the integrand before any node is evaluated (the
//! density's hot spots, see [`Smoothness`]), and where a region must be split first.

use crate::density::DensityFeature;
use crate::geometry::Vec3;

/// The a-priori envelope of the degree-8 rule's relative error on the geometry alone
/// (a constant density) over a region of extent `size`: C₈ (size·G)⁹.
pub(crate) fn geometry_envelope(size: f64) -> f64 {
    GEOMETRY_C * (size * GEOMETRY_RATE).powi(9)
}

/// An integrand's a-priori view of one region ([`Integrand::plan`](super::Integrand::plan)).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Plan {
    /// Must be split before any rule is trusted on it: a 16-point rule cannot see a hot
    /// spot narrower than its node spacing, and neither can its error estimate.
    pub must_split: bool,
    /// A triangle rule to trust without an error estimate ([`TrustedRule`]); `None`
    /// uses the pair and its estimate.
    pub rule: Option<TrustedRule>,
    /// Whether Gauss–Legendre 5 can be trusted on an arc without an error estimate
    /// (see [`trusted_arc`]).
    pub arc: bool,
    /// Whether [`TrustedRule::Top`] is trusted on a triangle that trusts no cheaper
    /// rule: then, should the pair's estimate ask for a split, the region takes that
    /// rule instead (64 nodes, against the 4 children's 64–92 and what they refine into).
    pub top: bool,
}

impl Plan {
    /// The a-priori model's plan for a triangle, or for an arc when `arc`: split near an
    /// unresolved feature, and the rule to trust at tolerance `trust_tol` (`None`: the
    /// adaptive rules always).
    pub(crate) fn a_priori(
        features: &[DensityFeature],
        points: &[Vec3],
        size: f64,
        trust_tol: Option<f64>,
        arc: bool,
    ) -> Plan {
        let smoothness = Smoothness::of(features, points, size);
        if !arc {
            return Plan::of_triangle(&smoothness, trust_tol);
        }
        Plan {
            must_split: smoothness.unresolved,
            rule: None,
            arc: trust_tol.is_some_and(|t| trusted_arc(&smoothness, t)),
            top: false,
        }
    }

    /// The plan of a triangle of model `s` at tolerance `trust_tol`: the one place both
    /// [`Plan::a_priori`] and [`Plan::a_priori_triangles`] make it.
    fn of_triangle(s: &Smoothness, trust_tol: Option<f64>) -> Plan {
        let rule = trust_tol.and_then(|t| TrustedRule::for_region(s, t));
        Plan {
            must_split: s.unresolved,
            rule,
            arc: false,
            top: rule.is_none() && trust_tol.is_some_and(|t| top_trusted(s, t)),
        }
    }

    /// [`Plan::a_priori`] of up to [`PLAN_LANES`] triangles (`sizes` their extents) into
    /// `plans`: the same plans, made together ([`Smoothness::of_triangles`]).
    pub(crate) fn a_priori_triangles(
        features: &[DensityFeature],
        tris: &[[Vec3; 3]],
        sizes: &[f64],
        trust_tol: Option<f64>,
        plans: &mut [Plan],
    ) {
        let smoothness = Smoothness::of_triangles(features, tris, sizes);
        for (plan, s) in plans.iter_mut().zip(&smoothness).take(tris.len()) {
            *plan = Plan::of_triangle(s, trust_tol);
        }
    }
}

impl Plan {
    /// A rule to trust on every one of a cell's triangles, when a bound of their models
    /// decides it without planning each one: every triangle's midpoint lies within
    /// `reach` of the site the features' `site_distance`s are measured from (the
    /// security angle R: the triangles are in the cell), and none is wider than
    /// `largest` (their largest extent).
    ///
    /// The model grows with a region's extent and with its midpoint's distance to a
    /// feature where the slope is taken, and shrinks with that distance where the
    /// feature's share is. Its upper bound over the triangles takes the largest extent,
    /// the farthest distance for the slope and the nearest for the share and the
    /// resolution test: the cheapest rule it trusts, every triangle's own model trusts
    /// too (or a cheaper one), and that rule is used on all of them. Until session 14 the
    /// cells whose triangles would take different rules (by a lower bound) had each
    /// triangle planned: on scale-10000's density (31 % of its cells) that cost more than
    /// the nodes it saved (10,000 agents, one thread: 18.5 → 17.4 ms an evaluation, and
    /// the centroid errors no larger). `None`: a feature may be unresolved, or the upper
    /// bound trusts no rule.
    ///
    /// A narrower triangle of the same cell is bounded by the same rates and shares over
    /// its own, smaller extent: the bound's ρ scaled down, and its model by the rule's
    /// power of that ratio. So the cheaper rules are trusted below an extent each (see
    /// [`CellRules`]), without a model per triangle.
    pub(crate) fn a_priori_cell(
        features: &[DensityFeature],
        reach: f64,
        largest: f64,
        tol: f64,
    ) -> Option<CellRules> {
        let mut upper = Smoothness::of_extent(largest);
        for f in features {
            let d = f.site_distance;
            upper.add_at(f, (d + reach, (d - reach).max(0.0)), largest);
        }
        if upper.unresolved {
            return None;
        }
        let widest = TrustedRule::for_region(&upper, tol)?;
        // a rule's model C ρⁿ, with ρ ∝ extent, meets `tol` on extents e with
        // eⁿ ≤ (tol / model) largestⁿ (a hair less: rounding must not trust a rule past
        // its own model); −1 where the rule is not cheaper than `widest`
        let limit = [TrustedRule::Low, TrustedRule::Mid].map(|rule| {
            if rule < widest {
                let n = MODEL_EXPONENTS[rule.power_index()];
                tol / rule.model(&upper) * largest.powi(n) * (1.0 - 1e-9)
            } else {
                -1.0
            }
        });
        Some(CellRules { widest, limit })
    }
}

/// The rules a cell's triangles trust by [`Plan::a_priori_cell`]: the widest triangle's
/// (trusted on every one), and each cheaper rule on the triangles narrow enough for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct CellRules {
    /// The rule of the widest triangle.
    pub widest: TrustedRule,
    /// The largest eⁿ (extent e, the rule's exponent n) on which Radon's rule, and
    /// Gatermann's, are trusted (−1 where that rule is not cheaper than `widest`).
    limit: [f64; 2],
}

impl CellRules {
    /// The rule trusted on `tri`, one of the cell's triangles.
    #[cfg(test)]
    pub(crate) fn for_triangle(&self, tri: &[Vec3; 3]) -> TrustedRule {
        self.for_chord2(super::longest_chord2(tri))
    }

    /// The rule trusted on one of the cell's triangles, whose longest chord (of the unit
    /// sphere) is √`chord2`.
    #[inline]
    pub(crate) fn for_chord2(&self, chord2: f64) -> TrustedRule {
        if self.widest == TrustedRule::Low {
            return TrustedRule::Low;
        }
        // the extent e = 2 asin(c/2) of the longest chord c, bounded without the
        // arcsine: asin y ≤ y/√(1 − y²), so e² ≤ c²/(1 − c²/4)
        let e2 = chord2 / (1.0 - 0.25 * chord2).max(f64::MIN_POSITIVE);
        if e2.powi(MODEL_EXPONENTS[0] / 2) <= self.limit[0] {
            TrustedRule::Low
        } else if e2.powi(MODEL_EXPONENTS[1] / 2) <= self.limit[1] {
            TrustedRule::Mid
        } else {
            self.widest
        }
    }
}

impl Plan {
    /// The Gauss–Legendre rule to trust on every one of a cell's arcs whole (none split),
    /// when a bound of their models decides it without planning each one: every arc's
    /// midpoint lies within `reach` of the features' site (the security angle: the arcs bound the
    /// cell) and no arc is longer than `longest`. The bound takes the longest arc, the
    /// farthest distance for the slope and the nearest for the share and the resolution
    /// test, as [`Plan::a_priori_cell`]'s upper bound does. Gauss–Legendre 5 is the rule
    /// [`Plan::a_priori`] trusts on each arc; 4 where its own model allows too.
    pub(crate) fn a_priori_arcs(
        features: &[DensityFeature],
        reach: f64,
        longest: f64,
        tol: f64,
    ) -> Option<TrustedArc> {
        let mut upper = Smoothness::of_extent(longest);
        for f in features {
            let d = f.site_distance;
            upper.add_at(f, (d + reach, (d - reach).max(0.0)), longest);
        }
        if upper.unresolved || !trusted_arc(&upper, tol) {
            return None;
        }
        Some(if TRUST_C_ARC4 * upper.power(1) <= tol { TrustedArc::Four } else { TrustedArc::Five })
    }
}

/// A Gauss–Legendre rule trusted on a cell's arcs ([`Plan::a_priori_arcs`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum TrustedArc {
    /// 4 points, degree 7.
    Four,
    /// 5 points, degree 9.
    Five,
}

#[cfg(test)]
impl TrustedArc {
    /// The rule's (node, weight) on [−1, 1].
    pub(crate) fn nodes(self) -> &'static [(f64, f64)] {
        match self {
            TrustedArc::Four => &super::GL4,
            TrustedArc::Five => &super::GL5,
        }
    }
}

/// Most triangles planned together ([`Plan::a_priori_triangles`]).
pub(crate) const PLAN_LANES: usize = 8;

/// A single rule trusted a priori, without an error estimate, on a region that is small
/// against the integrand's local length scales (see [`Smoothness`]). With that ratio
/// ρ, the relative error of the degree-d rule is modelled as C_d ρ^(d+1); the constants
/// are upper envelopes (×4) of the errors measured on Gaussian hot spots of every width,
/// distance and region size (`tests::trusted_rules_stay_within_their_error_model`).
/// In the order of their cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum TrustedRule {
    /// Radon's degree-5 rule, 7 points.
    Low,
    /// Gatermann's degree-7 rule, 12 points.
    Mid,
    /// Dunavant's degree-8 rule, 16 points.
    High,
    /// The degree-14 conical product of Gauss–Legendre 8, 64 points, trusted on regions
    /// ~3× wider than Dunavant's rule (a triangle long against the density's log-slope,
    /// as a rim cell's far from a hot spot). Never chosen a priori: where the pair's
    /// estimate would split a region it trusts, it replaces the split (and the level or
    /// two of refinement under it), see [`Plan::top`].
    Top,
}

/// Error model of Radon's degree-5 rule: C₅ ρ⁶ (measured envelope 7.1e-7, as below).
const TRUST_C_LOW: f64 = 2.8e-6;
/// Error model of Gatermann's degree-7 rule: C₇ ρ⁸ (measured envelope 3.9e-10, as
/// below).
const TRUST_C_MID: f64 = 1.6e-9;
/// Error model of Dunavant's degree-8 rule: C₈ ρ⁹ (measured envelope 4.2e-12 where the
/// model exceeds 1e-9, below which the tests' rounding allowance dominates; the constant
/// had been 1.2e-10, ~30× that envelope).
const TRUST_C_HIGH: f64 = 1.7e-11;
/// Error model of the degree-14 conical product: C₁₄ ρ¹⁵ (measured envelope 4.0e-21
/// where the error exceeds 1e-10, below which the tests' rounding allowance dominates).
/// At a tolerance of 5e-9 it is trusted up to ρ ≈ 5.7, Dunavant's rule up to ρ ≈ 1.9.
const TRUST_C_TOP: f64 = 1.6e-20;
/// The constant of [`geometry_envelope`]: the degree-8 constant the floor's least error
/// was calibrated with (see `AreaIntegrand::least_error`), kept apart from the trust
/// model's, which it need not follow.
const GEOMETRY_C: f64 = 1.2e-10;
/// The geometry's own rate (1/rad): the radial projection, the area element and the
/// kernels vary on ~0.2 rad (fitted with the density constant: 6/rad). The envelope
/// tests below (φ and its first moments) would still hold at 3/rad, but not everything
/// else: at 3/rad on arcs the Jacobian blocks' error against a refined run grew from
/// 2e-9 to 4e-7 (30 agents, sharp hot spot; `tests/accuracy.rs` checks it), and at 3/rad
/// on triangles alone TVD-C, whose global solve amplifies small differences, still
/// tracked ~1000× worse late in paper-30-circle.
const GEOMETRY_RATE: f64 = 6.0;

impl TrustedRule {
    /// The cheapest rule whose error model is within `tol` on a region, of those
    /// trusted before any node is evaluated (not [`TrustedRule::Top`], which only
    /// replaces a split: see [`Plan::top`]).
    pub(crate) fn for_region(smoothness: &Smoothness, tol: f64) -> Option<Self> {
        [TrustedRule::Low, TrustedRule::Mid, TrustedRule::High]
            .into_iter()
            .find(|r| r.model(smoothness) <= tol)
    }

    /// The modelled relative error of this rule on a region.
    fn model(self, smoothness: &Smoothness) -> f64 {
        let constant = match self {
            TrustedRule::Low => TRUST_C_LOW,
            TrustedRule::Mid => TRUST_C_MID,
            TrustedRule::High => TRUST_C_HIGH,
            TrustedRule::Top => TRUST_C_TOP,
        };
        constant * smoothness.power(self.power_index())
    }

    /// The index of this rule's exponent in [`MODEL_EXPONENTS`].
    fn power_index(self) -> usize {
        match self {
            TrustedRule::Low => 0,
            TrustedRule::Mid => 1,
            TrustedRule::High => 2,
            TrustedRule::Top => 4,
        }
    }
}

/// Whether [`TrustedRule::Top`]'s model is within `tol` on a region the model can see
/// (not near an unresolved feature, which must be split whatever the rule).
fn top_trusted(smoothness: &Smoothness, tol: f64) -> bool {
    !smoothness.unresolved && TrustedRule::Top.model(smoothness) <= tol
}

/// Error model of Gauss–Legendre 5 (degree 9) on an arc: C ρ¹⁰ (the 1D remainder
/// constant of an exponential is 3.9e-13; measured envelope with the geometry ~4e-13).
const TRUST_C_ARC: f64 = 1.6e-12;

/// Error model of Gauss–Legendre 4 (degree 7) on an arc: C ρ⁸, 4× the envelope the same
/// test measures (2.2e-9). [`Plan::a_priori_arcs`] takes it only where Gauss–Legendre 5's
/// holds too (which it implies for ρ < 75 anyway).
const TRUST_C_ARC4: f64 = 9e-9;

/// Whether Gauss–Legendre 5 meets `tol` (relative) on an arc.
pub(crate) fn trusted_arc(smoothness: &Smoothness, tol: f64) -> bool {
    TRUST_C_ARC * smoothness.power(3) <= tol
}

/// Beyond this angular distance from a feature (radians) the model is not used.
const NEAR_ANTIPODE: f64 = 2.5;

/// Exponents n = d + 1 of the models: Radon 5, Gatermann 7, Dunavant 8, Gauss–Legendre 5
/// (degree 9), the conical product (degree 14).
const MODEL_EXPONENTS: [i32; 5] = [6, 8, 9, 10, 15];

/// What the a-priori error model sees of a region: the extent times the fastest rate
/// of change of ln(integrand) there (ρ, see [`Smoothness::of`]), and, where a floor
/// bounds φ from below, the same per feature weighted by the feature's share of φ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Smoothness {
    /// ρ = size · max_k √(G² + rate_k²) (size · G without features).
    pub ratio: f64,
    /// ρ_G^n + Σ_k s_k ρ_k^n for each of [`MODEL_EXPONENTS`].
    shared: [f64; 5],
    /// Near a feature it cannot resolve: more than 1.5 widths across (the 16-point
    /// rule's nodes are ~size/4 apart) within size + 6 widths of the feature's centre.
    pub unresolved: bool,
}

impl Smoothness {
    /// The ratio is the extent times the geometry's [`GEOMETRY_RATE`] G combined with,
    /// for each Gaussian feature exp(−D²/w²) at angular distance D, its rate: the
    /// log-slope 2D/w² (taken half a region beyond the midpoint) plus the curvature
    /// rate 2/w. G and the feature's rate are combined in quadrature, √(G² + rate²):
    /// where one dominates it is the same as their sum, and where they are alike the sum
    /// overstated the errors. The envelope tests' worst case is where one dominates
    /// (its ratio to the model moved from 0.034 to 0.035 for Dunavant), while near a
    /// hot spot of w ≈ 0.3 rad (2/w ≈ G, the paper's density at N = 300) the measured
    /// errors had been 300–1000× below the summed model.
    ///
    /// With a floor f, φ = f + Σ_k g_k and the error of a rule is the sum of its errors
    /// on each part: on the floor (times the geometry) C ρ_G^n relative to ∫f, on g_k
    /// C ρ_k^n relative to ∫g_k. Relative to ∫φ, feature k's error is weighted by its
    /// share s_k = ∫g_k/∫φ ≤ A_k e^{−D_low²/w²}/f, D_low the nearest the region gets to
    /// its centre. Far from a hot spot the floor dominates and the fastest slope no
    /// longer matters. The model is the smaller of the two forms; without a floor the
    /// shares are 1 and the first form (the fastest feature alone) is never larger.
    pub(crate) fn of(features: &[DensityFeature], points: &[Vec3], size: f64) -> Self {
        let (mid, mut smoothness) = Smoothness::geometry(points, size);
        for f in features {
            smoothness.add(f, &mid, size);
        }
        smoothness
    }

    /// [`Smoothness::of`] of several triangles (`sizes` their extents, at most
    /// [`PLAN_LANES`]): the same arithmetic, with the triangles in the inner loop, so that
    /// their chains of square roots and divisions overlap.
    fn of_triangles(
        features: &[DensityFeature],
        tris: &[[Vec3; 3]],
        sizes: &[f64],
    ) -> [Smoothness; PLAN_LANES] {
        debug_assert!(tris.len() <= PLAN_LANES && sizes.len() == tris.len());
        let mut mids = [Vec3::zeros(); PLAN_LANES];
        let mut out = [Smoothness { ratio: 0.0, shared: [0.0; 5], unresolved: false }; PLAN_LANES];
        for ((tri, size), (mid, s)) in tris.iter().zip(sizes).zip(mids.iter_mut().zip(&mut out)) {
            (*mid, *s) = Smoothness::geometry(tri, *size);
        }
        for f in features {
            for ((mid, size), s) in mids.iter().zip(sizes).zip(&mut out) {
                s.add(f, mid, *size);
            }
        }
        out
    }

    /// The region's midpoint, and the model of the geometry alone.
    #[inline(always)]
    fn geometry(points: &[Vec3], size: f64) -> (Vec3, Self) {
        let mid = points.iter().sum::<Vec3>().normalize();
        (mid, Smoothness::of_extent(size))
    }

    /// The model of the geometry alone over a region of extent `size`.
    #[inline(always)]
    fn of_extent(size: f64) -> Self {
        let geometry = size * GEOMETRY_RATE;
        let shared = MODEL_EXPONENTS.map(|n| geometry.powi(n));
        Smoothness { ratio: geometry, shared, unresolved: false }
    }

    /// Feature `f` added to the model of the region around `mid` of extent `size`.
    #[inline(always)]
    fn add(&mut self, f: &DensityFeature, mid: &Vec3, size: f64) {
        let d = crate::geometry::angle_between(mid, &f.center);
        self.add_at(f, (d, d), size);
    }

    /// [`Smoothness::add`] with the midpoint's distance to the feature's centre taken as
    /// `far_d` where the slope is measured and `near_d` where the share and the
    /// resolution are: the same value for one region, the ends of a range for a bound
    /// over many (see [`Plan::a_priori_cell`]).
    #[inline(always)]
    fn add_at(&mut self, f: &DensityFeature, (far_d, near_d): (f64, f64), size: f64) {
        self.unresolved |= size > 1.5 * f.width && near_d < size + 6.0 * f.width;
        let inv_w = 1.0 / f.width;
        let far = far_d + 0.5 * size;
        // D is not smooth at the antipode: no a-priori model there
        let rate =
            if far > NEAR_ANTIPODE { f64::INFINITY } else { 2.0 * inv_w * (far * inv_w + 1.0) };
        // the geometry's and the feature's rates combined in quadrature (see `Smoothness::of`)
        let rho = size * (GEOMETRY_RATE * GEOMETRY_RATE + rate * rate).sqrt();
        self.ratio = self.ratio.max(rho);
        // every point of the region is within `size` of its midpoint
        let near = (near_d - size).max(0.0) * inv_w;
        let share = crate::fastmath::exp((f.ln_peak_over_floor - near * near).min(0.0));
        if share > 0.0 {
            for (s, n) in self.shared.iter_mut().zip(MODEL_EXPONENTS) {
                *s += share * rho.powi(n);
            }
        }
    }

    /// ρ^n, or the share-weighted form where smaller, for [`MODEL_EXPONENTS`]`[k]`.
    fn power(&self, k: usize) -> f64 {
        self.ratio.powi(MODEL_EXPONENTS[k]).min(self.shared[k])
    }
}

#[cfg(test)]
mod tests {
    use super::super::{
        Chord, GL4, GL5, Integrand, Rules, apply_rule, arc_segment, axpy, extent, half_det,
    };
    use super::*;
    use std::f64::consts::TAU;

    /// φ = f + exp(−D²/w²) times (1, (u − s)/size): the integrand of the mass and of the
    /// centroid offset, relative to the cell's size, as `error_norm` measures them.
    struct GaussianMoments {
        floor: f64,
        center: Vec3,
        inv_w2: f64,
        site: Vec3,
        inv_size: f64,
    }

    /// The envelope tests' densities: hot spots of widths 0.01–1 rad, alone (f = 0) and
    /// over floors from 1e-4 to 1 of their peak.
    fn floors_and_widths() -> impl Iterator<Item = (f64, f64)> {
        [0.0, 1e-4, 1e-2, 1.0]
            .into_iter()
            .flat_map(|f| [0.01, 0.03, 0.1, 0.3, 1.0].into_iter().map(move |w| (f, w)))
    }

    impl Integrand<4> for GaussianMoments {
        fn eval(&self, u: &Vec3) -> [f64; 4] {
            let d = crate::geometry::angle_between(u, &self.center);
            let e = self.floor + (-(d * d) * self.inv_w2).exp();
            let x = (u - self.site) * self.inv_size;
            [e, e * x.x, e * x.y, e * x.z]
        }
        fn error_norm(&self, err: &[f64; 4]) -> f64 {
            err.iter().fold(0.0, |m, x| m.max(x.abs()))
        }
    }

    fn uniformly_refined<F: Integrand<4>>(tri: [Vec3; 3], f: &F, depth: u32) -> [f64; 4] {
        if depth == 0 {
            return apply_rule(&Rules::get().high, &tri, f);
        }
        let [a, b, c] = tri;
        let (ab, bc, ca) = ((a + b).normalize(), (b + c).normalize(), (c + a).normalize());
        let mut acc = [0.0; 4];
        for child in [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]] {
            axpy(&mut acc, 1.0, &uniformly_refined(child, f, depth - 1));
        }
        acc
    }

    /// Triangles planned together get the plans, and the very models, of triangles
    /// planned alone: near and far from hot spots, over a floor and without one, up to
    /// the antipode.
    #[test]
    fn triangles_planned_together_are_planned_as_alone() {
        let mut rnd = crate::testing::uniform(0x5851_f42d_4c95_7f2d);
        let mut unit = || Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize();
        let (mut checked, mut kinds) = (0, std::collections::BTreeSet::new());
        for round in 0..300 {
            let features: Vec<DensityFeature> = (0..round % 4)
                .map(|k| DensityFeature {
                    center: unit(),
                    width: [0.01, 0.05, 0.3, 1.0][(round + k) % 4],
                    ln_peak_over_floor: [f64::INFINITY, 3.0, 0.5][(round / 4 + k) % 3],
                    // triangles are planned from their own midpoints, not from a site
                    site_distance: f64::NAN,
                })
                .collect();
            let spread = [0.003, 0.03, 0.3, 1.0][round % 4];
            let n = 1 + round % PLAN_LANES;
            let tris: Vec<[Vec3; 3]> = (0..n)
                .map(|_| {
                    let a = unit();
                    [a, (a + unit() * spread).normalize(), (a + unit() * spread).normalize()]
                })
                .collect();
            let sizes: Vec<f64> = tris.iter().map(|t| super::super::extent(t)).collect();
            let together = Smoothness::of_triangles(&features, &tris, &sizes);
            let tol = Some([1e-6, 1e-8, 1e-10][round % 3]);
            let mut plans = [Plan::default(); PLAN_LANES];
            Plan::a_priori_triangles(&features, &tris, &sizes, tol, &mut plans);
            for (k, (tri, size)) in tris.iter().zip(&sizes).enumerate() {
                let alone = Smoothness::of(&features, tri, *size);
                let bits =
                    |s: &Smoothness| (s.ratio.to_bits(), s.shared.map(f64::to_bits), s.unresolved);
                assert_eq!(bits(&together[k]), bits(&alone), "round {round}, triangle {k}");
                let plan = Plan::a_priori(&features, tri, *size, tol, false);
                assert_eq!(plans[k], plan, "round {round}, triangle {k}");
                kinds.insert(format!("{:?} {}", plan.rule, plan.must_split));
                checked += 1;
            }
        }
        assert!(checked > 1000 && kinds.len() >= 4, "{checked} triangles, plans {kinds:?}");
    }

    /// The a-priori error model of [`TrustedRule`] is an upper envelope of the real
    /// errors: Gaussian hot spots of widths 0.01–1 rad, alone and over floors of 1e-4 to 1
    /// of their peak (the share-weighted form), from their peak to 60 widths away,
    /// on triangles up to 1.5 widths, anchored at the site (a fan's) or not (like a
    /// cell's n − 2 triangles, whose moments are taken about a site that may be outside) (larger ones near a hot spot are split
    /// by [`Plan::must_split`] before any rule is trusted).
    #[test]
    fn trusted_rules_stay_within_their_error_model() {
        let mut rnd = crate::testing::uniform(0x9e37_79b9_7f4a_7c15);
        let rules = Rules::get();
        let mut worst = [0.0f64; 4];
        let mut shared_worst = [0.0f64; 4];
        let mut shared_count = [0usize; 4];
        for (floor, width) in floors_and_widths() {
            for &distance_in_widths in &[0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 20.0, 40.0] {
                for &size_in_widths in &[0.05, 0.1, 0.2, 0.5, 1.0, 1.5] {
                    for sample in 0..24 {
                        let h = size_in_widths * width * (0.5 + 0.5 * rnd());
                        let site = Vec3::new(rnd() - 0.5, rnd() - 0.5, 1.0).normalize();
                        let e1 = site.cross(&Vec3::x()).normalize();
                        let e2 = site.cross(&e1);
                        let a1 = TAU * rnd();
                        let a2 = a1 + 0.3 + 2.0 * rnd();
                        let corner = |a: f64, r: f64| site + (e1 * a.cos() + e2 * a.sin()) * r;
                        let first = if sample % 2 == 0 {
                            site // a triangle of a fan
                        } else {
                            // like one of a cell's n − 2 triangles: corners all around
                            // the site, which need not be in it
                            let a0 = a2 + 0.3 + (TAU - 0.6 - (a2 - a1)).max(0.0) * rnd();
                            corner(a0, h * (0.3 + 0.7 * rnd())).normalize()
                        };
                        let tri = [
                            first,
                            corner(a1, h * (0.3 + 0.7 * rnd())).normalize(),
                            corner(a2, h * (0.3 + 0.7 * rnd())).normalize(),
                        ];
                        let size = extent(&tri);
                        // the moments are scaled as a cell's: by the farthest the
                        // triangle gets from the site (its extent, for a fan's)
                        let reach = tri
                            .iter()
                            .map(|v| crate::geometry::angle_between(&site, v))
                            .fold(size, f64::max);
                        let d = (distance_in_widths * width).min(2.4);
                        let dir = TAU * rnd();
                        let center = site * d.cos() + (e1 * dir.cos() + e2 * dir.sin()) * d.sin();
                        let feature = DensityFeature {
                            center,
                            width,
                            ln_peak_over_floor: -floor.ln(),
                            // a region is planned from its own midpoint, not a site
                            site_distance: f64::NAN,
                        };
                        let f = GaussianMoments {
                            floor,
                            center,
                            inv_w2: 1.0 / (width * width),
                            site,
                            inv_size: 1.0 / reach,
                        };
                        if half_det(&tri).abs() < 1e-3 * size * size {
                            // a sliver: its own relative error is the rounding of its tiny
                            // area (alike for all three rules), which a cell weighs by it
                            continue;
                        }
                        let exact = uniformly_refined(tri, &f, 3);
                        if exact[0] < 1e-250 {
                            continue; // underflow (production scales φ first)
                        }
                        let smoothness = Smoothness::of(&[feature], &tri, size);
                        let rho = smoothness.ratio;
                        for (k, (rule, trusted)) in [
                            (&rules.low, TrustedRule::Low),
                            (&rules.mid, TrustedRule::Mid),
                            (&rules.high, TrustedRule::High),
                            (&rules.top, TrustedRule::Top),
                        ]
                        .into_iter()
                        .enumerate()
                        {
                            let p = trusted.power_index();
                            let v = apply_rule(rule, &tri, &f);
                            let err = (0..4).map(|c| (v[c] - exact[c]).abs()).fold(0.0, f64::max)
                                / exact[0];
                            // 1e-11: rounding of the (u − s)/size moments on tiny triangles
                            let allowed = trusted.model(&smoothness) + 1e-11;
                            worst[k] = worst[k].max(err / allowed);
                            if smoothness.power(p) < rho.powi(MODEL_EXPONENTS[p]) {
                                shared_worst[k] = shared_worst[k].max(err / allowed);
                                shared_count[k] += 1;
                            }
                            assert!(
                                err <= allowed,
                                "{trusted:?}: f={floor} w={width} D={d} size={size:.2e} ρ={rho:.3}: \
                                 error {err:.2e} > model {allowed:.2e}"
                            );
                        }
                    }
                }
            }
        }
        // the model must also be tight enough to be useful: within 10× of the worst case
        // (it is within 2–3×; a stale constant 30× too loose went unnoticed at 100×)
        assert!(worst.iter().all(|w| *w > 0.1), "model far too loose: {worst:?}");
        // over a floor, the share-weighted form is in use and as tight
        assert!(shared_count.iter().all(|c| *c > 1000), "share-weighted form: {shared_count:?}");
        assert!(shared_worst.iter().all(|w| *w > 0.1), "shares far too loose: {shared_worst:?}");
    }
    /// The arc models of Gauss–Legendre 5 ([`trusted_arc`]) and 4 (`TRUST_C_ARC4`) are
    /// upper envelopes of their errors on Gaussian hot spots, as the triangle model is
    /// for its rules.
    #[test]
    fn trusted_arc_rule_stays_within_its_error_model() {
        let mut rnd = crate::testing::uniform(0x51_7cc1_b727_220a);
        let mut worst = 0.0f64;
        let mut worst4 = 0.0f64;
        for (floor, width) in floors_and_widths() {
            for &distance_in_widths in &[0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 20.0, 40.0] {
                for &size_in_widths in &[0.05, 0.1, 0.2, 0.5, 1.0, 1.5] {
                    for _ in 0..12 {
                        let h = size_in_widths * width * (0.5 + 0.5 * rnd());
                        let a = Vec3::new(rnd() - 0.5, rnd() - 0.5, 1.0).normalize();
                        let e1 = a.cross(&Vec3::x()).normalize();
                        let e2 = a.cross(&e1);
                        let dir = TAU * rnd();
                        let b = a * h.cos() + (e1 * dir.cos() + e2 * dir.sin()) * h.sin();
                        let d = (distance_in_widths * width).min(2.4);
                        let off = TAU * rnd();
                        let center = a * d.cos() + (e1 * off.cos() + e2 * off.sin()) * d.sin();
                        let f = GaussianMoments {
                            floor,
                            center,
                            inv_w2: 1.0 / (width * width),
                            site: a,
                            inv_size: 1.0 / h,
                        };
                        let chord = Chord { a, step: b - a, rate: a.cross(&b).norm() };
                        let mut exact = [0.0; 4];
                        let pieces = 16;
                        for k in 0..pieces {
                            let (from, to) =
                                (k as f64 / pieces as f64, (k + 1) as f64 / pieces as f64);
                            axpy(&mut exact, 1.0, &arc_segment(&chord, from, to, &f, 0.0, 0));
                        }
                        if exact[0] < 1e-250 {
                            continue;
                        }
                        let mut gl = [0.0; 4];
                        for &(x, w) in &GL5 {
                            let (u, jac) = chord.node(0.5, 0.5, x);
                            axpy(&mut gl, w * jac, &f.eval(&u));
                        }
                        let mut gl4 = [0.0; 4];
                        for &(x, w) in &GL4 {
                            let (u, jac) = chord.node(0.5, 0.5, x);
                            axpy(&mut gl4, w * jac, &f.eval(&u));
                        }
                        let err4 = (0..4).map(|c| (gl4[c] - exact[c]).abs()).fold(0.0, f64::max)
                            / exact[0];
                        let err =
                            (0..4).map(|c| (gl[c] - exact[c]).abs()).fold(0.0, f64::max) / exact[0];
                        let feature = DensityFeature {
                            center,
                            width,
                            ln_peak_over_floor: -floor.ln(),
                            // a region is planned from its own midpoint, not a site
                            site_distance: f64::NAN,
                        };
                        let smoothness = Smoothness::of(&[feature], &[a, b], h);
                        let rho = smoothness.ratio;
                        let allowed = TRUST_C_ARC * smoothness.power(3) + 1e-11;
                        let allowed4 = TRUST_C_ARC4 * smoothness.power(1) + 1e-11;
                        worst4 = worst4.max(err4 / allowed4);
                        assert!(
                            err4 <= allowed4,
                            "GL4: f={floor} w={width} D={d} h={h:.2e} ρ={rho:.3}: error {err4:.2e} > {allowed4:.2e}"
                        );
                        worst = worst.max(err / allowed);
                        assert!(
                            err <= allowed,
                            "f={floor} w={width} D={d} h={h:.2e} ρ={rho:.3}: error {err:.2e} > {allowed:.2e}"
                        );
                    }
                }
            }
        }
        assert!(worst > 0.1 && worst4 > 0.1, "model far too loose: {worst}, {worst4}");
    }
}
