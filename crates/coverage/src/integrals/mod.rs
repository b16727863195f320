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
//!
//! # Layout
//! This file holds the results, one cell's driver ([`integrate_frozen`], with the area
//! part of ∂c_i/∂p_i, eq 24), its per-thread scratch, the column indices and the chunk
//! helpers both integrands share; `triangulation` cuts the cell into triangles, `area`
//! integrates over them, `arcs` along the boundary for the Jacobian blocks (eqs 25–26),
//! and `tests` checks them.

use std::f64::consts::FRAC_PI_2;

use serde::Serialize;

use crate::cell::GeodesicCell;
use crate::density::{Density, DensityFeature, FrozenDensity};
use crate::geometry::{Hemisphere, Kernel, Mat3, Vec3};
use crate::nodes::{self, AREA_K};
use crate::quadrature::{
    Plan, QuadratureConfig, Refinement, Region, Rules, TrustedRule, angle_of_chord,
    integrate_regions, longest_chord2,
};

mod arcs;
mod area;
#[cfg(test)]
mod tests;
mod triangulation;

use arcs::{ArcIntegrand, AreaResults};
use area::AreaIntegrand;
use triangulation::{cell_triangles, site_fan};

/// Below this ratio m_i / ∫φ a cell is degenerate (see the module docs).
pub const DEGENERATE_MASS_RATIO: f64 = 0.1;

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

fn sym_matrix(s: &[f64]) -> Mat3 {
    Mat3::new(s[0], s[1], s[2], s[1], s[3], s[4], s[2], s[4], s[5])
}

fn vec_at(s: &[f64], at: usize) -> Vec3 {
    Vec3::new(s[at], s[at + 1], s[at + 2])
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

/// [`Integrand::accumulate_nodes`](crate::quadrature::Integrand::accumulate_nodes) of
/// the area and arc integrands, in the chunks of [`crate::nodes`]; `#[inline(always)]`,
/// so that [`RuleNodes`] compiles it into [`crate::simd::vectorized`]'s AVX2 function.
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

/// Per-thread buffers of [`integrate_frozen`], kept between cells so that a swarm's
/// cells allocate nothing but their results.
#[derive(Default)]
struct CellScratch {
    features: Vec<DensityFeature>,
    triangles: Vec<[Vec3; 3]>,
    /// Scratch of the triangulation (`triangulation::polygon_triangles`).
    ring: Vec<u32>,
    /// Each triangle's extent and a-priori plan.
    plans: Vec<(f64, Plan)>,
    /// Each triangle's longest chord² (of the unit sphere).
    chords2: Vec<f64>,
    regions: Vec<Region<AREA_K>>,
    refinement: Refinement,
    arcs: arcs::ArcScratch,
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

/// `work` with this thread's [`CellScratch`], borrowed in place (moving its lists out
/// and back cost ~1 % of a 10,000-agent step), or with fresh buffers should it be in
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
        arcs: arc_scratch,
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
        let g = ArcIntegrand {
            site,
            density,
            ln_scale,
            terms,
            features,
            trust_tol: f.trust_tol,
            all_trusted: false, // decided by `add_neighbour_blocks`
            series_terms: f.series_terms,
            exact: f.parts.exact,
        };
        let area = AreaResults { plain, m_hat, delta, radius: r, size };
        let blocks = (&mut dc_dp_self, &mut dc_dp_neighbours);
        arcs::add_neighbour_blocks(cell, g, area, cfg, arc_scratch, blocks);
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
