//! The fixed rules: a degree-14 conical product, Dunavant's degree-8, Gatermann's degree-7
//! and Radon's degree-5 rules on triangles (as structure-of-arrays lanes), Gauss–Kronrod
//! 3/7 and 7/15 and Gauss–Legendre 4 and 5 on arcs.

use crate::fastmath::{dot3, inv_norm};
use crate::geometry::Vec3;

use super::half_det;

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

/// The rotations (a, b, c), (b, c, a), (c, a, b) of a barycentric point, c = 1 − a − b.
fn rotations(a: f64, b: f64, w: f64, out: &mut Vec<Node>) {
    let c = 1.0 - a - b;
    for l in [[a, b, c], [b, c, a], [c, a, b]] {
        out.push((l, w));
    }
}

/// Gatermann's degree-7 rule, 12 points (the fewest for degree 7; rotationally
/// symmetric, positive weights, interior points): K. Gatermann, "The construction of
/// symmetric cubature formulas for the square and the triangle", Computing 40 (1988)
/// 229–240, with the values quadpy lists (its moments of degree ≤ 7 exact to 2e-14).
fn gatermann7() -> Vec<Node> {
    let mut n = Vec::with_capacity(12);
    for (w, a, b) in [
        (0.026_517_028_157_434_5, 0.062_382_265_094_390_84, 0.067_517_867_073_924_36),
        (0.043_881_408_714_448_11, 0.055_225_456_656_92, 0.321_502_493_852_015_6),
        (0.028_775_042_784_975_28, 0.034_324_302_945_094_88, 0.660_949_196_186_798),
        (0.067_493_187_009_808_79, 0.515_842_334_353_6, 0.277_716_166_976_405),
    ] {
        rotations(a, b, 2.0 * w, &mut n);
    }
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

/// Gauss–Legendre 8 on [−1, 1], the positive half: (node, weight).
const GL8_HALF: [(f64, f64); 4] = [
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
];

/// A degree-14 rule of 64 points: the conical product of Gauss–Legendre 8 with itself
/// (Stroud 1971, §2.7). The square (s, t) ∈ [0, 1]² is collapsed onto the triangle by
/// λ₁ = s, λ₂ = (1 − s) t, with the area element (1 − s); a polynomial of degree d in λ
/// is then of degree d + 1 in s and d in t, which Gauss–Legendre 8 integrates exactly
/// up to d = 14. Asymmetric, but all its weights are positive and its points interior;
/// never chosen a priori: it replaces the split of a region whose model trusts it
/// ([`super::TrustedRule::Top`]), and the level or two of refinement under it.
fn conical_product14() -> Vec<Node> {
    let gl8: Vec<(f64, f64)> = GL8_HALF
        .iter()
        .rev()
        .map(|&(x, w)| (-x, w))
        .chain(GL8_HALF.iter().copied())
        .map(|(x, w)| (0.5 * (x + 1.0), 0.5 * w))
        .collect();
    let mut n = Vec::with_capacity(64);
    for &(s, ws) in &gl8 {
        for &(t, wt) in &gl8 {
            let (l1, l2) = (s, (1.0 - s) * t);
            n.push(([1.0 - l1 - l2, l1, l2], 2.0 * ws * wt * (1.0 - s)));
        }
    }
    n
}

/// Gauss–Kronrod 7/15 on [−1, 1]: (node, Kronrod weight, Gauss weight or 0).
pub(super) const GK15: [(f64, f64, f64); 8] = [
    (0.991_455_371_120_812_6, 0.022_935_322_010_529_22, 0.0),
    (0.949_107_912_342_758_5, 0.063_092_092_629_978_55, 0.129_484_966_168_869_7),
    (0.864_864_423_359_769_1, 0.104_790_010_322_250_2, 0.0),
    (0.741_531_185_599_394_4, 0.140_653_259_715_525_9, 0.279_705_391_489_276_7),
    (0.586_087_235_467_691_1, 0.169_004_726_639_267_9, 0.0),
    (0.405_845_151_377_397_2, 0.190_350_578_064_785_4, 0.381_830_050_505_118_9),
    (0.207_784_955_007_898_5, 0.204_432_940_075_298_9, 0.0),
    (0.0, 0.209_482_141_084_727_8, 0.417_959_183_673_469_4),
];

/// Gauss–Kronrod 3/7 on [−1, 1], for short arcs.
pub(super) const GK7: [(f64, f64, f64); 4] = [
    (0.960_491_268_708_020_3, 0.104_656_226_026_467_3, 0.0),
    (0.774_596_669_241_483_4, 0.268_488_089_868_333_4, 5.0 / 9.0),
    (0.434_243_749_346_802_6, 0.401_397_414_775_962_2, 0.0),
    (0.0, 0.450_916_538_658_474_1, 8.0 / 9.0),
];

/// Arcs shorter than this (radians) use GK 3/7 instead of 7/15.
pub(super) const SHORT_ARC: f64 = 0.5;

/// The fixed rules, built once.
#[derive(Debug, Clone)]
pub(crate) struct Rules {
    pub(crate) top: RuleLanes,
    pub(crate) high: RuleLanes,
    pub(crate) mid: RuleLanes,
    pub(crate) low: RuleLanes,
}

impl Rules {
    pub fn get() -> &'static Rules {
        static RULES: std::sync::OnceLock<Rules> = std::sync::OnceLock::new();
        RULES.get_or_init(|| Rules {
            top: RuleLanes::new(&conical_product14()),
            high: RuleLanes::new(&dunavant8()),
            mid: RuleLanes::new(&gatermann7()),
            low: RuleLanes::new(&radon5()),
        })
    }

    /// The lanes of a rule trusted a priori.
    pub(crate) fn trusted(&self, rule: super::TrustedRule) -> &RuleLanes {
        match rule {
            super::TrustedRule::Low => &self.low,
            super::TrustedRule::Mid => &self.mid,
            super::TrustedRule::High => &self.high,
            super::TrustedRule::Top => &self.top,
        }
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
    /// [`crate::nodes::Chunk::placed`]).
    pub(crate) fn place(&self, tri: &[Vec3; 3]) -> ([Vec3; MAX_NODES], [f64; MAX_NODES]) {
        let half_det = half_det(tri);
        let mut us = [Vec3::zeros(); MAX_NODES];
        let mut weights = [0.0; MAX_NODES];
        for k in 0..self.len {
            let l = (self.l0[k], self.l1[k], self.l2[k]);
            let x = Vec3::new(
                dot3((tri[0].x, tri[1].x, tri[2].x), l),
                dot3((tri[0].y, tri[1].y, tri[2].y), l),
                dot3((tri[0].z, tri[1].z, tri[2].z), l),
            );
            let inv = inv_norm((x.x, x.y, x.z));
            us[k] = x * inv;
            weights[k] = self.w[k] * half_det * inv * inv * inv;
        }
        (us, weights)
    }
}

/// Gauss–Legendre 5 on [−1, 1]: (node, weight).
pub(crate) const GL5: [(f64, f64); 5] = [
    (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
    (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.0, 0.568_888_888_888_888_9),
    (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.906_179_845_938_664, 0.236_926_885_056_189_1),
];

/// Gauss–Legendre 4 on [−1, 1]: (node, weight).
pub(crate) const GL4: [(f64, f64); 4] = [
    (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
    (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
];

/// Most nodes of one triangle rule (the conical product).
pub(crate) const MAX_NODES: usize = 64;

#[cfg(test)]
mod tests {
    use super::*;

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
    fn the_conical_product_is_exact_to_degree_14() {
        let rule = conical_product14();
        assert_eq!(rule.len(), 64);
        check_degree(&rule, 14);
        assert!(rule.iter().all(|(l, w)| *w > 0.0 && l.iter().all(|x| *x > 0.0)));
    }

    #[test]
    fn gatermann7_is_exact_to_degree_7() {
        check_degree(&gatermann7(), 7);
        assert!(gatermann7().iter().all(|(l, w)| *w > 0.0 && l.iter().all(|x| *x > 0.0)));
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
}
