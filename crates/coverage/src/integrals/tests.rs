use super::arcs::packed_arcs;
use super::triangulation::MAX_TRIANGLE_EDGE;
use super::*;
use crate::density::Lanes;
use crate::density::{DensityField, Hotspot};
use crate::geometry::Spherical;
use crate::nodes::ARC_K;
use crate::quadrature::{Chord, GL5, Integrand, TrustedArc, extent_range, half_det, integrate_arc};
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
        .map(|k| dome.point_at(Spherical { polar: polar_step * k as f64, azimuth: 2.4 * k as f64 }))
        .collect();
    crate::swarm::SwarmEvaluator::new(QuadratureConfig::default()).cells(dome, &positions).unwrap()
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
    for (n, sigma, floor) in
        [(20, 30.0, 0.2), (300, 30.0, 0.2), (3000, 30.0, 0.2), (3000, 8.0, 0.0), (300, 3.0, 0.05)]
    {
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
                        Plan::a_priori(&features, tri, extent_range(&[*tri]).1, Some(tol), false)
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
                        assert!(own_rule <= rule, "N = {n}, σ = {sigma}: {own_rule:?} > {rule:?}");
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
    let arcs = [((0.5, 0.0), (0.62, 0.2)), ((0.3, -0.4), (0.4, 0.3)), ((0.2, -1.0), (0.9, 0.6))];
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

/// Arcs packed across chunks ([`PackedArcs`](super::arcs::PackedArcs)) give each arc's
/// own Gauss–Legendre 5 sum (the same nodes and weights, summed in another order),
/// whatever the number of arcs (their 5 nodes straddle the chunks of 8 differently).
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
