//! Quadrature on the unit sphere: cubature over spherical triangles and Gauss rules
//! along great-circle arcs, each either trusted a priori or adaptive with an error
//! estimate.
//!
//! A spherical triangle (a, b, c) is the radial projection of the planar triangle with
//! the same corners: x(λ) = λ₀a + λ₁b + λ₂c, u = x/‖x‖, dΩ = det(a, b, c)/‖x‖³ dλ₁dλ₂.
//!
//! * **A priori.** Where the integrand's smoothness is known (the density's hot spots,
//!   see `Smoothness`), a single rule is used when its measured error model is
//!   within the tolerance: the 7-point degree-5 rule of Radon (1948), else the 16-point
//!   degree-8 rule of Dunavant (1985) (`TrustedRule`); Gauss–Legendre 5 on arcs.
//! * **Adaptive.** Otherwise both triangle rules are applied and their difference
//!   estimates the error of the degree-8 result; triangles whose estimate exceeds their
//!   share of the tolerance are split in four at the edge midpoints (exactly tiling the
//!   spherical triangle), worst first, up to `max_depth`. Arcs use Gauss–Kronrod 3/7 or
//!   7/15 with bisection, on the arc's chord (no trigonometry per node).

use serde::{Deserialize, Serialize};

use crate::density::DensityFeature;
use crate::error::{CoverageError, check_positive};
use crate::geometry::Vec3;

/// Accuracy of the cell integrals.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct QuadratureConfig {
    /// Relative tolerance: target error of the mass relative to the cell's ∫φ, and of
    /// the centroid relative to the cell's size.
    pub rel_tol: f64,
    /// Maximum number of 4-way subdivisions of a fan triangle (or bisections of an arc).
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

/// Barycentric point (λ₀, λ₁, λ₂) and weight (weights sum to 1).
type Node = ([f64; 3], f64);

fn orbit3(a: f64, b: f64, w: f64, out: &mut Vec<Node>) {
    out.push(([a, b, b], w));
    out.push(([b, a, b], w));
    out.push(([b, b, a], w));
}

fn orbit6(a: f64, b: f64, c: f64, w: f64, out: &mut Vec<Node>) {
    for p in [[a, b, c], [a, c, b], [b, a, c], [b, c, a], [c, a, b], [c, b, a]] {
        out.push((p, w));
    }
}

/// Dunavant's degree-8 rule, 16 points.
fn dunavant8() -> Vec<Node> {
    let mut n = vec![([1.0 / 3.0; 3], 0.144_315_607_677_787)];
    orbit3(0.081_414_823_414_554, 0.459_292_588_292_723, 0.095_091_634_267_285, &mut n);
    orbit3(0.658_861_384_496_480, 0.170_569_307_751_760, 0.103_217_370_534_718, &mut n);
    orbit3(0.898_905_543_365_938, 0.050_547_228_317_031, 0.032_458_497_623_198, &mut n);
    orbit6(
        0.008_394_777_409_958,
        0.263_112_829_634_638,
        0.728_492_392_955_404,
        0.027_230_314_174_435,
        &mut n,
    );
    n
}

/// Radon's degree-5 rule, 7 points.
fn radon5() -> Vec<Node> {
    let s15 = 15f64.sqrt();
    let mut n = vec![([1.0 / 3.0; 3], 9.0 / 40.0)];
    let (a1, w1) = ((6.0 - s15) / 21.0, (155.0 - s15) / 1200.0);
    let (a2, w2) = ((6.0 + s15) / 21.0, (155.0 + s15) / 1200.0);
    orbit3(1.0 - 2.0 * a1, a1, w1, &mut n);
    orbit3(1.0 - 2.0 * a2, a2, w2, &mut n);
    n
}

/// Gauss–Kronrod 7/15 on [−1, 1]: (node, Kronrod weight, Gauss weight or 0).
const GK15: [(f64, f64, f64); 8] = [
    (0.991_455_371_120_812_6, 0.022_935_322_010_529_22, 0.0),
    (0.949_107_912_342_758_5, 0.063_092_092_629_978_55, 0.129_484_966_168_869_7),
    (0.864_864_423_359_769_1, 0.104_790_010_322_250_2, 0.0),
    (0.741_531_185_599_394_4, 0.140_653_259_715_525_9, 0.279_705_391_489_276_7),
    (0.586_087_235_467_691_1, 0.169_004_726_639_267_9, 0.0),
    (0.405_845_151_377_397_2, 0.190_350_578_064_785_4, 0.381_830_050_505_118_9),
    (0.207_784_955_007_898_5, 0.204_432_940_075_298_9, 0.0),
    (0.0, 0.209_482_141_084_727_8, 0.417_959_183_673_469_4),
];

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

/// Gauss–Kronrod 3/7 on [−1, 1], for short arcs.
const GK7: [(f64, f64, f64); 4] = [
    (0.960_491_268_708_020_3, 0.104_656_226_026_467_3, 0.0),
    (0.774_596_669_241_483_4, 0.268_488_089_868_333_4, 5.0 / 9.0),
    (0.434_243_749_346_802_6, 0.401_397_414_775_962_2, 0.0),
    (0.0, 0.450_916_538_658_474_1, 8.0 / 9.0),
];

/// Arcs shorter than this (radians) use GK 3/7 instead of 7/15.
const SHORT_ARC: f64 = 0.5;

/// The fixed rules, built once.
#[derive(Debug, Clone)]
pub(crate) struct Rules {
    high: RuleLanes,
    low: RuleLanes,
}

impl Rules {
    pub fn get() -> &'static Rules {
        static RULES: std::sync::OnceLock<Rules> = std::sync::OnceLock::new();
        RULES.get_or_init(|| Rules {
            high: RuleLanes::new(&dunavant8()),
            low: RuleLanes::new(&radon5()),
        })
    }
}

/// A triangle rule as structure-of-arrays lanes: barycentric λ₀, λ₁, λ₂ and weights,
/// padded to [`MAX_NODES`] with the corner λ = (1, 0, 0) of weight 0.
#[derive(Debug, Clone)]
pub(crate) struct RuleLanes {
    pub l0: [f64; MAX_NODES],
    pub l1: [f64; MAX_NODES],
    pub l2: [f64; MAX_NODES],
    pub w: [f64; MAX_NODES],
    pub len: usize,
}

impl RuleLanes {
    fn new(nodes: &[Node]) -> Self {
        assert!(nodes.len() <= MAX_NODES, "a rule with more than MAX_NODES nodes");
        let mut lanes = RuleLanes {
            l0: [1.0; MAX_NODES],
            l1: [0.0; MAX_NODES],
            l2: [0.0; MAX_NODES],
            w: [0.0; MAX_NODES],
            len: nodes.len(),
        };
        for (k, (l, w)) in nodes.iter().enumerate() {
            (lanes.l0[k], lanes.l1[k], lanes.l2[k], lanes.w[k]) = (l[0], l[1], l[2], *w);
        }
        lanes
    }

    /// The nodes on `tri` as unit vectors and weights (the scalar reference of
    /// [`crate::nodes::place_triangle`]).
    fn place(&self, tri: &[Vec3; 3]) -> ([Vec3; MAX_NODES], [f64; MAX_NODES]) {
        let half_det = half_det(tri);
        let mut us = [Vec3::zeros(); MAX_NODES];
        let mut weights = [0.0; MAX_NODES];
        for k in 0..self.len {
            let x = tri[0] * self.l0[k] + tri[1] * self.l1[k] + tri[2] * self.l2[k];
            let inv = x.norm_squared().sqrt().recip();
            us[k] = x * inv;
            weights[k] = self.w[k] * half_det * inv * inv * inv;
        }
        (us, weights)
    }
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
    /// The least error the pair's estimate may claim on a triangle (in the units of
    /// `error_norm`; see [`Region`]'s `error`). The default: none.
    fn least_error(&self, _tri: &[Vec3; 3], _size: f64) -> f64 {
        0.0
    }
}

/// The a-priori envelope of the degree-8 rule's relative error on the geometry alone
/// (a constant density) over a region of extent `size`: C₈ (size·G)⁹.
pub(crate) fn geometry_envelope(size: f64) -> f64 {
    TRUST_C_HIGH * (size * GEOMETRY_RATE).powi(9)
}

/// An integrand's a-priori view of one region ([`Integrand::plan`]).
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
        let trusted_triangle = |t| TrustedRule::for_region(&smoothness, t);
        Plan {
            must_split: smoothness.unresolved,
            rule: if arc { None } else { trust_tol.and_then(trusted_triangle) },
            arc: arc && trust_tol.is_some_and(|t| trusted_arc(&smoothness, t)),
        }
    }
}

/// det(a, b, c)/2 of a triangle of unit vectors, as a·((b−a)×(c−a))/2: the differences
/// keep full relative accuracy on tiny triangles, where b×c of nearly parallel unit
/// vectors would cancel. The radially projected rules' area factor; below the spherical
/// area by O(size²).
pub(crate) fn half_det(tri: &[Vec3; 3]) -> f64 {
    0.5 * tri[0].dot(&(tri[1] - tri[0]).cross(&(tri[2] - tri[0])))
}

/// A single rule trusted a priori, without an error estimate, on a region that is small
/// against the integrand's local length scales (see [`Smoothness`]). With that ratio
/// ρ, the relative error of the degree-d rule is modelled as C_d ρ^(d+1); the constants
/// are upper envelopes (×4) of the errors measured on Gaussian hot spots of every width,
/// distance and region size (`tests::trusted_rules_stay_within_their_error_model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum TrustedRule {
    Low,
    High,
}

/// Error model of Radon's degree-5 rule: C₅ ρ⁶ (measured envelope 1.3e-6).
const TRUST_C_LOW: f64 = 5e-6;
/// Error model of Dunavant's degree-8 rule: C₈ ρ⁹ (measured envelope 3e-11).
const TRUST_C_HIGH: f64 = 1.2e-10;
/// The geometry's own rate (1/rad): the radial projection, the area element and the
/// kernels vary on ~0.2 rad (fitted with the density constant: 6/rad). The envelope
/// tests below (φ and its first moments) would still hold at 3/rad, but not everything
/// else: at 3/rad on arcs the Jacobian blocks' error against a refined run grew from
/// 2e-9 to 4e-7 (30 agents, sharp hot spot; `tests/accuracy.rs` checks it), and at 3/rad
/// on triangles alone TVD-C, whose global solve amplifies small differences, still
/// tracked ~1000× worse late in paper-30-circle.
const GEOMETRY_RATE: f64 = 6.0;

impl TrustedRule {
    /// The cheapest rule whose error model is within `tol` on a region.
    pub(crate) fn for_region(smoothness: &Smoothness, tol: f64) -> Option<Self> {
        [TrustedRule::Low, TrustedRule::High].into_iter().find(|r| r.model(smoothness) <= tol)
    }

    /// The modelled relative error of this rule on a region.
    fn model(self, smoothness: &Smoothness) -> f64 {
        match self {
            TrustedRule::Low => TRUST_C_LOW * smoothness.power(0),
            TrustedRule::High => TRUST_C_HIGH * smoothness.power(1),
        }
    }
}

/// Error model of Gauss–Legendre 5 (degree 9) on an arc: C ρ¹⁰ (the 1D remainder
/// constant of an exponential is 3.9e-13; measured envelope with the geometry ~4e-13).
const TRUST_C_ARC: f64 = 1.6e-12;

/// Whether Gauss–Legendre 5 meets `tol` (relative) on an arc.
pub(crate) fn trusted_arc(smoothness: &Smoothness, tol: f64) -> bool {
    TRUST_C_ARC * smoothness.power(2) <= tol
}

/// Gauss–Legendre 5 on [−1, 1]: (node, weight).
const GL5: [(f64, f64); 5] = [
    (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
    (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.0, 0.568_888_888_888_888_9),
    (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.906_179_845_938_664, 0.236_926_885_056_189_1),
];

/// Beyond this angular distance from a feature (radians) the model is not used.
const NEAR_ANTIPODE: f64 = 2.5;

/// Exponents n = d + 1 of the models: Radon 5, Dunavant 8, Gauss–Legendre 5 (degree 9).
const MODEL_EXPONENTS: [i32; 3] = [6, 9, 10];

/// What the a-priori error model sees of a region: the extent times the fastest rate
/// of change of ln(integrand) there (ρ, see [`Smoothness::of`]), and, where a floor
/// bounds φ from below, the same per feature weighted by the feature's share of φ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Smoothness {
    /// ρ = size · (G + max_k rate_k).
    pub ratio: f64,
    /// ρ_G^n + Σ_k s_k ρ_k^n for each of [`MODEL_EXPONENTS`].
    shared: [f64; 3],
    /// Near a feature it cannot resolve: more than 1.5 widths across (the 16-point
    /// rule's nodes are ~size/4 apart) within size + 6 widths of the feature's centre.
    pub unresolved: bool,
}

impl Smoothness {
    /// The ratio is the extent times the geometry's [`GEOMETRY_RATE`] plus, for each
    /// Gaussian feature exp(−D²/w²) at angular distance D, its log-slope 2D/w² (taken
    /// half a region beyond the midpoint) and its curvature rate 2/w.
    ///
    /// With a floor f, φ = f + Σ_k g_k and the error of a rule is the sum of its errors
    /// on each part: on the floor (times the geometry) C ρ_G^n relative to ∫f, on g_k
    /// C ρ_k^n relative to ∫g_k. Relative to ∫φ, feature k's error is weighted by its
    /// share s_k = ∫g_k/∫φ ≤ A_k e^{−D_low²/w²}/f, D_low the nearest the region gets to
    /// its centre. Far from a hot spot the floor dominates and the fastest slope no
    /// longer matters. The model is the smaller of the two forms; without a floor the
    /// shares are 1 and the first form (the fastest feature alone) is never larger.
    pub(crate) fn of(features: &[DensityFeature], points: &[Vec3], size: f64) -> Self {
        let mid = points.iter().sum::<Vec3>().normalize();
        let geometry = size * GEOMETRY_RATE;
        let mut ratio = geometry;
        let mut shared = MODEL_EXPONENTS.map(|n| geometry.powi(n));
        let mut unresolved = false;
        for f in features {
            let d = crate::geometry::angle_between(&mid, &f.center);
            unresolved |= size > 1.5 * f.width && d < size + 6.0 * f.width;
            let inv_w = 1.0 / f.width;
            let far = d + 0.5 * size;
            // D is not smooth at the antipode: no a-priori model there
            let rate =
                if far > NEAR_ANTIPODE { f64::INFINITY } else { 2.0 * inv_w * (far * inv_w + 1.0) };
            let rho = size * (GEOMETRY_RATE + rate);
            ratio = ratio.max(rho);
            // every point of the region is within `size` of its midpoint
            let near = (d - size).max(0.0) * inv_w;
            let share = crate::fastmath::exp((f.ln_peak_over_floor - near * near).min(0.0));
            if share > 0.0 {
                for (s, n) in shared.iter_mut().zip(MODEL_EXPONENTS) {
                    *s += share * rho.powi(n);
                }
            }
        }
        Smoothness { ratio, shared, unresolved }
    }

    /// ρ^n, or the share-weighted form where smaller, for [`MODEL_EXPONENTS`]`[k]`.
    fn power(&self, k: usize) -> f64 {
        self.ratio.powi(MODEL_EXPONENTS[k]).min(self.shared[k])
    }
}

/// Largest angle between any two of `points` (radians; chord-based, fine for sizes).
fn extent(points: &[Vec3]) -> f64 {
    let mut chord: f64 = 0.0;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            chord = chord.max((a - b).norm());
        }
    }
    2.0 * (0.5 * chord).min(1.0).asin()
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

/// Most nodes of one triangle rule (Dunavant 8).
pub(crate) const MAX_NODES: usize = 16;

/// One triangle of a globally adaptive integration.
#[derive(Debug, Clone)]
pub(crate) struct Region<const K: usize> {
    tri: [Vec3; 3],
    /// Degree-8 value.
    pub high: [f64; K],
    /// Degree-8 minus degree-5 (zero for a forced region).
    diff: [f64; K],
    depth: u32,
    /// Must be split before its value is trusted (see [`Plan::must_split`]).
    forced: bool,
    /// Least error of the pair's estimate ([`Integrand::least_error`]; zero for a
    /// trusted region, whose model includes it).
    least_error: f64,
}

impl<const K: usize> Region<K> {
    pub(crate) fn new<F: Integrand<K>>(tri: [Vec3; 3], depth: u32, max_depth: u32, f: &F) -> Self {
        let rules = Rules::get();
        let size = extent(&tri);
        let plan = f.plan(&tri, size);
        let forced = depth < max_depth && plan.must_split;
        if !forced && let Some(trusted) = plan.rule {
            let rule = if trusted == TrustedRule::Low { &rules.low } else { &rules.high };
            let high = apply_rule(rule, &tri, f);
            return Region { tri, high, diff: [0.0; K], depth, forced, least_error: 0.0 };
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
        Region { tri, high, diff, depth, forced, least_error }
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

/// Globally adaptive ∫ f dΩ over a set of spherical triangles: always split the
/// triangle with the largest estimated error (forced ones first) until the total
/// estimate is within `tol`, no triangle may be split further (`max_depth`), or
/// `max_regions` triangles have been added by error-driven splits. Returns the integral
/// and the number of triangles evaluated.
pub(crate) fn integrate_regions<const K: usize, F: Integrand<K>>(
    regions: &mut Vec<Region<K>>,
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
    let mut heap: std::collections::BinaryHeap<ByError> =
        regions.iter().enumerate().map(|(i, r)| ByError(r.error(f), i)).collect();
    let mut alive = vec![true; regions.len()];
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
            estimated_splits += 4;
        }
        alive[idx] = false;
        let [a, b, c] = regions[idx].tri;
        let depth = regions[idx].depth + 1;
        let (ab, bc, ca) = ((a + b).normalize(), (b + c).normalize(), (c + a).normalize());
        for child in [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]] {
            let r = Region::new(child, depth, max_depth, f);
            let e = r.error(f);
            if e.is_infinite() {
                forced += 1;
            } else {
                total_err += e;
            }
            heap.push(ByError(e, regions.len()));
            regions.push(r);
            alive.push(true);
        }
        evaluated += 4;
    }
    (sum_values(regions, &alive), evaluated)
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
    integrate_regions(&mut vec![Region::new(tri, 0, max_depth, f)], f, tol, max_depth, usize::MAX)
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
    let chord = Chord { a: *a, step: b - a, rate: a.cross(b).norm() };
    if chord.rate <= 0.0 && a.dot(b) > 0.0 {
        return [0.0; K];
    }
    arc_segment(&chord, 0.0, 1.0, f, tol, max_depth)
}

/// The chord a + s·step of an arc and ‖a × b‖.
struct Chord {
    a: Vec3,
    step: Vec3,
    rate: f64,
}

impl Chord {
    fn unit(&self, s: f64) -> Vec3 {
        (self.a + self.step * s).normalize()
    }

    /// The unit vector at s = mid + half·x and its arc-length element dα/dx.
    #[inline]
    fn node(&self, mid: f64, half: f64, x: f64) -> (Vec3, f64) {
        let p = self.a + self.step * (mid + half * x);
        let n2 = p.norm_squared();
        (p / n2.sqrt(), half * self.rate / n2)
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
        let mut us = [Vec3::zeros(); GL5.len()];
        let mut weights = [0.0; GL5.len()];
        for (k, &(x, w)) in GL5.iter().enumerate() {
            let (u, jac) = chord.node(mid, half, x);
            (us[k], weights[k]) = (u, w * jac);
        }
        let mut acc = [0.0; K];
        f.accumulate_nodes(&us, &weights, &mut acc);
        return acc;
    }
    // The Kronrod nodes in one batch, then the Gauss subset in another (3 of 7 or 7 of
    // 15 nodes again: cheaper than evaluating one node at a time).
    let rule: &[(f64, f64, f64)] = if angle < SHORT_ARC { &GK7 } else { &GK15 };
    let (mut us, mut wk, mut wg) = ([Vec3::zeros(); 15], [0.0; 15], [0.0; 15]);
    let (mut gauss_us, mut count, mut gauss_count) = ([Vec3::zeros(); 8], 0, 0);
    for &(x, w_kronrod, w_gauss) in rule {
        let nodes: &[f64] = if x == 0.0 { &[0.0] } else { &[x, -x] };
        for &s in nodes {
            let (u, jac) = chord.node(mid, half, s);
            (us[count], wk[count]) = (u, w_kronrod * jac);
            count += 1;
            if w_gauss != 0.0 {
                (gauss_us[gauss_count], wg[gauss_count]) = (u, w_gauss * jac);
                gauss_count += 1;
            }
        }
    }
    let mut kronrod = [0.0; K];
    f.accumulate_nodes(&us[..count], &wk[..count], &mut kronrod);
    if depth == 0 {
        return kronrod;
    }
    let mut gauss = [0.0; K];
    f.accumulate_nodes(&gauss_us[..gauss_count], &wg[..gauss_count], &mut gauss);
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
    use std::f64::consts::{PI, TAU};

    /// ∫_T λ₁^i λ₂^j over the reference triangle = i! j! / (i + j + 2)!.
    fn exact_monomial(i: u32, j: u32) -> f64 {
        let fact = |n: u32| (1..=n).map(f64::from).product::<f64>();
        fact(i) * fact(j) / fact(i + j + 2)
    }

    fn check_degree(rule: &[Node], degree: u32) {
        let total: f64 = rule.iter().map(|(_, w)| w).sum();
        assert!((total - 1.0).abs() < 1e-14, "weights sum to {total}");
        for i in 0..=degree {
            for j in 0..=(degree - i) {
                let q: f64 = rule
                    .iter()
                    .map(|(l, w)| 0.5 * w * l[1].powi(i as i32) * l[2].powi(j as i32))
                    .sum();
                let e = exact_monomial(i, j);
                assert!((q - e).abs() < 1e-14, "monomial ({i},{j}): {q} vs {e}");
            }
        }
    }

    #[test]
    fn dunavant8_is_exact_to_degree_8() {
        check_degree(&dunavant8(), 8);
    }

    #[test]
    fn radon5_is_exact_to_degree_5() {
        check_degree(&radon5(), 5);
    }

    #[test]
    fn short_gauss_kronrod_is_exact() {
        // Kronrod 7: degree 10; Gauss 3: degree 5.
        for p in 0..=10 {
            let exact = if p % 2 == 1 { 0.0 } else { 2.0 / (p as f64 + 1.0) };
            let (mut k, mut g) = (0.0, 0.0);
            for &(x, wk, wg) in &GK7 {
                let nodes: &[f64] = if x == 0.0 { &[0.0] } else { &[x, -x] };
                for &s in nodes {
                    k += wk * s.powi(p);
                    g += wg * s.powi(p);
                }
            }
            assert!((k - exact).abs() < 1e-14, "kronrod-7 degree {p}: {k}");
            if p <= 5 {
                assert!((g - exact).abs() < 1e-14, "gauss-3 degree {p}: {g}");
            }
        }
    }

    #[test]
    fn gauss_kronrod_nodes_are_exact() {
        // Kronrod 15: degree 22; Gauss 7: degree 13.
        for p in 0..=22 {
            let exact = if p % 2 == 1 { 0.0 } else { 2.0 / (p as f64 + 1.0) };
            let mut k = 0.0;
            let mut g = 0.0;
            for &(x, wk, wg) in &GK15 {
                let nodes: &[f64] = if x == 0.0 { &[0.0] } else { &[x, -x] };
                for &s in nodes {
                    k += wk * s.powi(p);
                    g += wg * s.powi(p);
                }
            }
            assert!((k - exact).abs() < 1e-14, "kronrod degree {p}: {k}");
            if p <= 13 {
                assert!((g - exact).abs() < 1e-14, "gauss degree {p}: {g}");
            }
        }
    }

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

    /// The a-priori error model of [`TrustedRule`] is an upper envelope of the real
    /// errors: Gaussian hot spots of widths 0.01–1 rad, alone and over floors of 1e-4 to 1
    /// of their peak (the share-weighted form), from their peak to 60 widths away,
    /// on site-anchored triangles up to 1.5 widths (larger ones near a hot spot are split
    /// by [`Plan::must_split`] before any rule is trusted).
    #[test]
    fn trusted_rules_stay_within_their_error_model() {
        let mut rnd = crate::testing::uniform(0x9e37_79b9_7f4a_7c15);
        let rules = Rules::get();
        let mut worst = [0.0f64; 2];
        let mut shared_worst = [0.0f64; 2];
        let mut shared_count = [0usize; 2];
        for (floor, width) in floors_and_widths() {
            for &distance_in_widths in &[0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 20.0, 40.0] {
                for &size_in_widths in &[0.05, 0.1, 0.2, 0.5, 1.0, 1.5] {
                    for _ in 0..12 {
                        let h = size_in_widths * width * (0.5 + 0.5 * rnd());
                        let site = Vec3::new(rnd() - 0.5, rnd() - 0.5, 1.0).normalize();
                        let e1 = site.cross(&Vec3::x()).normalize();
                        let e2 = site.cross(&e1);
                        let a1 = TAU * rnd();
                        let a2 = a1 + 0.3 + 2.0 * rnd();
                        let corner = |a: f64, r: f64| site + (e1 * a.cos() + e2 * a.sin()) * r;
                        let tri = [
                            site,
                            corner(a1, h * (0.3 + 0.7 * rnd())).normalize(),
                            corner(a2, h * (0.3 + 0.7 * rnd())).normalize(),
                        ];
                        let size = extent(&tri);
                        let d = (distance_in_widths * width).min(2.4);
                        let dir = TAU * rnd();
                        let center = site * d.cos() + (e1 * dir.cos() + e2 * dir.sin()) * d.sin();
                        let feature =
                            DensityFeature { center, width, ln_peak_over_floor: -floor.ln() };
                        let f = GaussianMoments {
                            floor,
                            center,
                            inv_w2: 1.0 / (width * width),
                            site,
                            inv_size: 1.0 / size,
                        };
                        let exact = uniformly_refined(tri, &f, 3);
                        if exact[0] < 1e-250 {
                            continue; // underflow (production scales φ first)
                        }
                        let smoothness = Smoothness::of(&[feature], &tri, size);
                        let rho = smoothness.ratio;
                        for (k, (rule, trusted)) in
                            [(&rules.low, TrustedRule::Low), (&rules.high, TrustedRule::High)]
                                .into_iter()
                                .enumerate()
                        {
                            let v = apply_rule(rule, &tri, &f);
                            let err = (0..4).map(|c| (v[c] - exact[c]).abs()).fold(0.0, f64::max)
                                / exact[0];
                            // 1e-11: rounding of the (u − s)/size moments on tiny triangles
                            let allowed = trusted.model(&smoothness) + 1e-11;
                            worst[k] = worst[k].max(err / allowed);
                            if smoothness.power(k) < rho.powi(MODEL_EXPONENTS[k]) {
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
        // the model must also be tight enough to be useful: within 100× of the worst case
        assert!(worst.iter().all(|w| *w > 0.01), "model far too loose: {worst:?}");
        // over a floor, the share-weighted form is in use and as tight
        assert!(shared_count.iter().all(|c| *c > 1000), "share-weighted form: {shared_count:?}");
        assert!(shared_worst.iter().all(|w| *w > 0.01), "shares far too loose: {shared_worst:?}");
    }
    /// The arc model of [`trusted_arc`] is an upper envelope of Gauss–Legendre 5's
    /// errors on Gaussian hot spots, as the triangle model is for its rules.
    #[test]
    fn trusted_arc_rule_stays_within_its_error_model() {
        let mut rnd = crate::testing::uniform(0x51_7cc1_b727_220a);
        let mut worst = 0.0f64;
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
                        let err =
                            (0..4).map(|c| (gl[c] - exact[c]).abs()).fold(0.0, f64::max) / exact[0];
                        let feature =
                            DensityFeature { center, width, ln_peak_over_floor: -floor.ln() };
                        let smoothness = Smoothness::of(&[feature], &[a, b], h);
                        let rho = smoothness.ratio;
                        let allowed = TRUST_C_ARC * smoothness.power(2) + 1e-11;
                        worst = worst.max(err / allowed);
                        assert!(
                            err <= allowed,
                            "f={floor} w={width} D={d} h={h:.2e} ρ={rho:.3}: error {err:.2e} > {allowed:.2e}"
                        );
                    }
                }
            }
        }
        assert!(worst > 0.01, "model far too loose: {worst}");
    }
}
