//! Densities φ(q, t) on the dome: Gaussian hot spots in geodesic distance (eqs 28–29),
//! their sums, a positive floor, and the uniform density.
//!
//! Densities are evaluated at unit directions u = (q − o)/r of the dome, so they move
//! with the subject. Time `t` counts from the density's epoch t₀ (the wire message
//! carries it). For the integrals, a density is first *frozen* at (r, t): the hot spots'
//! centres, velocities and amplitudes are computed once per cell, not once per point.
//!
//! Far from a sharp hot spot φ underflows (σ = 0.5 m on a 20 m dome gives e^(−14000)).
//! Every quantity the control needs is a ratio of integrals of φ over one cell, so the
//! integrator multiplies φ by e^(−s) with s = ln sup_cell φ (see
//! [`FrozenDensity::scale_and_features`]) and never underflows to 0/0.

use std::f64::consts::TAU;

use serde::{Deserialize, Serialize};

use crate::cell::GeodesicCell;
use crate::error::{CoverageError, check_positive};
use crate::fastmath::dot3;
use crate::geometry::{Spherical, Vec3, angle_between, theta_over_sin_given};

/// Points per [`Lanes`]: two AVX2 vectors of f64.
pub const LANES: usize = 8;

/// Up to [`LANES`] unit vectors as structure-of-arrays lanes, the unit of the
/// quadrature's vectorized node loops ([`FrozenDensity::sample_lanes`]). Lanes past
/// `len` hold +z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lanes {
    pub x: [f64; LANES],
    pub y: [f64; LANES],
    pub z: [f64; LANES],
    pub len: usize,
}

impl Lanes {
    /// The first [`LANES`] of `us` (fewer if shorter).
    #[inline(always)]
    pub fn load(us: &[Vec3]) -> Self {
        let len = us.len().min(LANES);
        let mut padded = [Vec3::z(); LANES];
        padded[..len].copy_from_slice(&us[..len]);
        let mut lanes = Lanes { x: [0.0; LANES], y: [0.0; LANES], z: [0.0; LANES], len };
        for (i, u) in padded.iter().enumerate() {
            (lanes.x[i], lanes.y[i], lanes.z[i]) = (u.x, u.y, u.z);
        }
        lanes
    }
}

/// φ and ∂φ/∂t at one point, both multiplied by the same factor e^(−ln_scale).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DensitySample {
    pub value: f64,
    pub rate: f64,
}

/// A density on the dome: φ(q, t) > 0 and ∂φ/∂t.
pub trait Density: Sync {
    /// The density at one instant, ready for many evaluations.
    type Frozen<'a>: FrozenDensity
    where
        Self: 'a;

    /// Freeze at time `t` (seconds since the density's epoch) on a dome of radius `radius`.
    fn freeze(&self, radius: f64, t: f64) -> Self::Frozen<'_>;

    /// φ(q, t) at unit direction `u`.
    fn phi(&self, radius: f64, u: &Vec3, t: f64) -> f64 {
        self.freeze(radius, t).sample(u, 0.0).value
    }

    /// ∂φ/∂t(q, t) at unit direction `u`.
    fn dphi_dt(&self, radius: f64, u: &Vec3, t: f64) -> f64 {
        self.freeze(radius, t).sample(u, 0.0).rate
    }
}

/// A density frozen at one instant.
pub trait FrozenDensity: Sync {
    /// φ·e^(−ln_scale) and ∂φ/∂t·e^(−ln_scale) at unit direction `u`.
    fn sample(&self, u: &Vec3, ln_scale: f64) -> DensitySample;

    /// φ·e^(−ln_scale) alone (cheaper where ∂φ/∂t is not needed).
    fn value(&self, u: &Vec3, ln_scale: f64) -> f64 {
        self.sample(u, ln_scale).value
    }

    /// ln of a constant part of φ (a floor; −∞ without one). Where it dominates, the
    /// integrand is the geometry alone, and the quadrature's error estimate is kept
    /// above the geometry's own error envelope.
    fn ln_floor(&self) -> f64 {
        f64::NEG_INFINITY
    }

    /// [`FrozenDensity::sample`] at every point of `us` (the nodes of one rule), into
    /// `values` and, when `with_rate`, `rates` (left untouched otherwise). An
    /// implementation can hoist per-feature work out of the loop over points, whose
    /// iterations are independent.
    fn sample_many(
        &self,
        us: &[Vec3],
        ln_scale: f64,
        with_rate: bool,
        values: &mut [f64],
        rates: &mut [f64],
    ) {
        for ((u, v), r) in us.iter().zip(values.iter_mut()).zip(rates.iter_mut()) {
            if with_rate {
                let d = self.sample(u, ln_scale);
                (*v, *r) = (d.value, d.rate);
            } else {
                *v = self.value(u, ln_scale);
            }
        }
    }

    /// [`FrozenDensity::sample`] at the unit vectors of `lanes`, as (values, rates);
    /// rates are 0 unless `with_rate`. The caller ignores the values past `lanes.len`
    /// (this default leaves them 0). Override for a branch-free body over all the lanes,
    /// which vectorizes.
    #[inline(always)]
    fn sample_lanes(
        &self,
        lanes: &Lanes,
        ln_scale: f64,
        with_rate: bool,
    ) -> ([f64; LANES], [f64; LANES]) {
        let (mut values, mut rates) = ([0.0; LANES], [0.0; LANES]);
        for i in 0..lanes.len.min(LANES) {
            let u = Vec3::new(lanes.x[i], lanes.y[i], lanes.z[i]);
            if with_rate {
                let d = self.sample(&u, ln_scale);
                (values[i], rates[i]) = (d.value, d.rate);
            } else {
                values[i] = self.value(&u, ln_scale);
            }
        }
        (values, rates)
    }

    /// For one cell: ln of an upper bound of φ over it (so that scaled values are ≤ 1,
    /// and not below e^-30 everywhere), returned, and the narrow features (hot spots)
    /// that matter inside it, written over `features`, which the quadrature resolves to
    /// their width before trusting its error estimate (the list may be more inclusive
    /// than needed). The default, 0 and none, suits densities of moderate range without
    /// narrow features.
    fn scale_and_features(&self, _cell: &GeodesicCell, features: &mut Vec<DensityFeature>) -> f64 {
        features.clear();
        0.0
    }

    /// [`FrozenDensity::scale_and_features`] of a cell of security angle `reach`
    /// ([`GeodesicCell::security_angle`], which the caller has at hand), and which of the
    /// density's terms (its hot spots, in order) can change φ, or ∂φ/∂t when `with_rate`,
    /// anywhere in the cell: bit k for term k, for [`FrozenDensity::sample_lanes_of`].
    /// Every bit by default.
    fn scale_features_and_terms(
        &self,
        cell: &GeodesicCell,
        _reach: f64,
        _with_rate: bool,
        features: &mut Vec<DensityFeature>,
    ) -> (f64, u64) {
        (self.scale_and_features(cell, features), u64::MAX)
    }

    /// [`FrozenDensity::sample_lanes`] of the terms in `terms` alone
    /// ([`FrozenDensity::scale_features_and_terms`]): the same bits in the cell it was
    /// made for. The default samples every term.
    #[inline(always)]
    fn sample_lanes_of(
        &self,
        lanes: &Lanes,
        ln_scale: f64,
        with_rate: bool,
        _terms: u64,
    ) -> ([f64; LANES], [f64; LANES]) {
        self.sample_lanes(lanes, ln_scale, with_rate)
    }
}

/// A localized feature of a density: centre (unit vector), angular width w (radians) of
/// its profile exp(−D²/w²), and ln(peak / floor) where a floor bounds the density from
/// below (+∞ without one): the quadrature weighs the feature's error by its share of φ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DensityFeature {
    pub center: Vec3,
    pub width: f64,
    pub ln_peak_over_floor: f64,
    /// The angle from the site of the cell the list was made for to `center`
    /// (`angle_between(site, center)`), which the a-priori model's bounds over the cell
    /// start from: measured once, where the list is made.
    pub site_distance: f64,
}

/// φ ≡ 1.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Uniform;

impl Density for Uniform {
    type Frozen<'a> = Uniform;
    fn freeze(&self, _radius: f64, _t: f64) -> Uniform {
        Uniform
    }
}

impl FrozenDensity for Uniform {
    fn sample(&self, _u: &Vec3, ln_scale: f64) -> DensitySample {
        DensitySample { value: (-ln_scale).exp(), rate: 0.0 }
    }

    fn ln_floor(&self) -> f64 {
        0.0
    }
}

/// One Gaussian hot spot in geodesic distance (eq 28):
/// φ_k(q, t) = A(t) exp(−g(q, p_c(t))² / σ²), with A(t) = (a+1) + a sin(2πft) when a > 0
/// and the constant `amplitude` when a = 0; the centre p_c moves at constant
/// [polar, azimuth] rates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hotspot {
    /// Polar angle of the centre at t = 0 (radians from +z).
    pub polar: f64,
    /// Azimuth of the centre at t = 0 (radians from +x toward +y).
    pub azimuth: f64,
    /// d(polar)/dt, rad/s.
    #[serde(default)]
    pub polar_rate: f64,
    /// d(azimuth)/dt, rad/s.
    #[serde(default)]
    pub azimuth_rate: f64,
    /// σ_g of eq 28, metres of geodesic distance.
    pub sigma: f64,
    /// Constant amplitude A, used when `a` = 0.
    #[serde(default = "one")]
    pub amplitude: f64,
    /// Pulsing depth a ≥ 0 of A(t) = (a+1) + a sin(2πft).
    #[serde(default)]
    pub a: f64,
    /// Pulsing frequency f ≥ 0, Hz.
    #[serde(default)]
    pub f: f64,
}

fn one() -> f64 {
    1.0
}

impl Hotspot {
    /// A constant-amplitude, static hot spot.
    pub fn fixed(at: Spherical, sigma: f64, amplitude: f64) -> Self {
        Hotspot {
            polar: at.polar,
            azimuth: at.azimuth,
            polar_rate: 0.0,
            azimuth_rate: 0.0,
            sigma,
            amplitude,
            a: 0.0,
            f: 0.0,
        }
    }

    /// Check every field; the message names the field.
    pub fn validate(&self) -> Result<(), CoverageError> {
        for (name, v) in [
            ("hotspot.polar", self.polar),
            ("hotspot.azimuth", self.azimuth),
            ("hotspot.polar_rate", self.polar_rate),
            ("hotspot.azimuth_rate", self.azimuth_rate),
        ] {
            if !v.is_finite() {
                return Err(CoverageError::Invalid(format!("{name} is not finite: {v}")));
            }
        }
        check_positive("hotspot.sigma", self.sigma)?;
        if self.a == 0.0 {
            check_positive("hotspot.amplitude", self.amplitude)?;
        }
        if !(self.a.is_finite() && self.a >= 0.0) {
            return Err(CoverageError::Invalid(format!(
                "hotspot.a must be ≥ 0 and finite, got {}",
                self.a
            )));
        }
        if !(self.f.is_finite() && self.f >= 0.0) {
            return Err(CoverageError::Invalid(format!(
                "hotspot.f must be ≥ 0 and finite, got {}",
                self.f
            )));
        }
        Ok(())
    }

    /// A(t) and dA/dt.
    pub fn amplitude_at(&self, t: f64) -> (f64, f64) {
        if self.a == 0.0 {
            (self.amplitude, 0.0)
        } else {
            let (s, c) = (TAU * self.f * t).sin_cos();
            ((self.a + 1.0) + self.a * s, self.a * TAU * self.f * c)
        }
    }

    /// Centre angles at time t.
    pub fn center_at(&self, t: f64) -> Spherical {
        Spherical {
            polar: self.polar + self.polar_rate * t,
            azimuth: self.azimuth + self.azimuth_rate * t,
        }
    }
}

/// floor + Σ_k φ_k: the density the operator edits. `floor > 0` keeps φ > 0 everywhere,
/// as the paper assumes; the paper's experiments use floor = 0.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DensityField {
    #[serde(default)]
    pub floor: f64,
    #[serde(default)]
    pub hotspots: Vec<Hotspot>,
}

impl DensityField {
    /// φ ≡ 1.
    pub fn uniform() -> Self {
        DensityField { floor: 1.0, hotspots: Vec::new() }
    }

    /// Validate: floor ≥ 0 and finite, every hot spot valid, and φ not identically zero.
    pub fn validate(&self) -> Result<(), CoverageError> {
        if !(self.floor.is_finite() && self.floor >= 0.0) {
            return Err(CoverageError::Invalid(format!(
                "density.floor must be ≥ 0 and finite, got {}",
                self.floor
            )));
        }
        for (i, h) in self.hotspots.iter().enumerate() {
            h.validate()
                .map_err(|e| CoverageError::Invalid(format!("density.hotspots[{i}]: {e}")))?;
        }
        if self.floor == 0.0 && self.hotspots.is_empty() {
            return Err(CoverageError::Invalid(
                "density is zero everywhere: give a floor > 0 or at least one hot spot".into(),
            ));
        }
        Ok(())
    }
}

/// A hot spot matters to a cell's quadrature where it is within e^-40 of the cell's peak.
const FEATURE_RANGE: f64 = 40.0;

/// A hot spot frozen at one instant.
#[derive(Debug, Clone, Copy)]
struct FrozenHotspot {
    center: Vec3,
    /// du_c/dt (tangent at `center`).
    center_rate: Vec3,
    ln_amplitude: f64,
    /// (dA/dt)/A.
    amplitude_rate: f64,
    /// 1/σ² in units of the unit sphere: r²/σ².
    inv_sigma2: f64,
}

impl FrozenHotspot {
    /// Neither moving nor pulsing at this instant: ∂φ_k/∂t = 0 (eq 29).
    fn is_steady(&self) -> bool {
        self.center_rate == Vec3::zeros() && self.amplitude_rate == 0.0
    }
}

/// [`DensityField`] frozen at (r, t).
#[derive(Debug, Clone)]
pub struct FrozenField {
    ln_floor: f64,
    hotspots: Vec<FrozenHotspot>,
}

impl Density for DensityField {
    type Frozen<'a> = FrozenField;

    fn freeze(&self, radius: f64, t: f64) -> FrozenField {
        let hotspots = self
            .hotspots
            .iter()
            .map(|h| {
                let at = h.center_at(t);
                let (dpolar, dazimuth) = at.unit_partials();
                let (a, da) = h.amplitude_at(t);
                FrozenHotspot {
                    center: at.unit(),
                    center_rate: dpolar * h.polar_rate + dazimuth * h.azimuth_rate,
                    ln_amplitude: a.ln(),
                    amplitude_rate: da / a,
                    inv_sigma2: radius * radius / (h.sigma * h.sigma),
                }
            })
            .collect();
        FrozenField {
            ln_floor: if self.floor > 0.0 { self.floor.ln() } else { f64::NEG_INFINITY },
            hotspots,
        }
    }
}

impl FrozenDensity for FrozenField {
    #[inline]
    fn sample(&self, u: &Vec3, ln_scale: f64) -> DensitySample {
        let (value, rate) =
            self.sample_lanes(&Lanes::load(std::slice::from_ref(u)), ln_scale, true);
        DensitySample { value: value[0], rate: rate[0] }
    }

    fn ln_floor(&self) -> f64 {
        self.ln_floor
    }

    #[inline]
    fn value(&self, u: &Vec3, ln_scale: f64) -> f64 {
        self.sample_lanes(&Lanes::load(std::slice::from_ref(u)), ln_scale, false).0[0]
    }

    // always: it must be compiled inside `crate::simd::vectorized`'s AVX2 function
    #[inline(always)]
    fn sample_many(
        &self,
        us: &[Vec3],
        ln_scale: f64,
        with_rate: bool,
        values: &mut [f64],
        rates: &mut [f64],
    ) {
        let n = us.len().min(values.len());
        let n_rates = if with_rate { n.min(rates.len()) } else { 0 };
        for from in (0..n).step_by(LANES) {
            let lanes = Lanes::load(&us[from..n.min(from + LANES)]);
            let (v, r) = self.sample_lanes(&lanes, ln_scale, with_rate);
            let to = n.min(from + LANES);
            values[from..to].copy_from_slice(&v[..to - from]);
            if from < n_rates {
                let to = n_rates.min(from + LANES);
                rates[from..to].copy_from_slice(&r[..to - from]);
            }
        }
    }

    // always, as `sample_many`
    #[inline(always)]
    fn sample_lanes(
        &self,
        lanes: &Lanes,
        ln_scale: f64,
        with_rate: bool,
    ) -> ([f64; LANES], [f64; LANES]) {
        self.sample_lanes_of(lanes, ln_scale, with_rate, u64::MAX)
    }

    #[inline(always)]
    fn sample_lanes_of(
        &self,
        lanes: &Lanes,
        ln_scale: f64,
        with_rate: bool,
        terms: u64,
    ) -> ([f64; LANES], [f64; LANES]) {
        let mut values = [crate::fastmath::exp(self.ln_floor - ln_scale); LANES];
        let mut rates = [0.0; LANES];
        for (k, h) in self.hotspots.iter().enumerate() {
            // a hot spot past the 64th is always sampled
            if k < 64 && terms & (1 << k) == 0 {
                continue;
            }
            let shift = h.ln_amplitude - ln_scale;
            // a hot spot that neither moves nor pulses adds exactly 0 to ∂φ/∂t: its terms
            // are 0 (not sampled separately, so that the node loops hold one variant)
            if with_rate {
                hotspot_lanes::<true>(h, shift, lanes, &mut values, &mut rates);
            } else {
                hotspot_lanes::<false>(h, shift, lanes, &mut values, &mut rates);
            }
        }
        (values, rates)
    }

    /// One pass: each hot spot's distance to the cell is bounded below by its distance
    /// to the site minus the security angle R — exact enough when that bound is within
    /// e^30 of φ at the site, else the exact distance to the polygon is computed.
    fn scale_and_features(&self, cell: &GeodesicCell, features: &mut Vec<DensityFeature>) -> f64 {
        self.scale_features_and_terms(cell, cell.security_angle(), true, features).0
    }

    /// A hot spot is left out where it is below 2⁻⁵⁵ of the floor over the whole cell
    /// (at its lower bound of the distance), and steady when `with_rate`: added to the
    /// floor (and to the other hot spots, which only make the sum larger), it changes no
    /// bit of φ, as its ∂φ/∂t of 0 changes none of the rate's. Far from a hot spot over
    /// a floor, that saves its arctangent and exponential at every node.
    fn scale_features_and_terms(
        &self,
        cell: &GeodesicCell,
        reach: f64,
        with_rate: bool,
        features: &mut Vec<DensityFeature>,
    ) -> (f64, u64) {
        let nearest = |d_site: f64, h: &FrozenHotspot| {
            let d_low = (d_site - reach).max(0.0);
            if (d_site * d_site - d_low * d_low) * h.inv_sigma2 <= 30.0 {
                d_low
            } else {
                cell.angular_distance_to(&h.center)
            }
        };
        // the first few distances are kept (no allocation); the rest are recomputed
        let site_distance = |h: &FrozenHotspot| angle_between(cell.site(), &h.center);
        let mut kept = [(0.0, 0.0); KEPT_DISTANCES];
        for (d, h) in kept.iter_mut().zip(&self.hotspots) {
            let d_site = site_distance(h);
            *d = (d_site, nearest(d_site, h));
        }
        let site_distance = |k: usize, h: &FrozenHotspot| {
            kept.get(k).map_or_else(|| site_distance(h), |&(d_site, _)| d_site)
        };
        let distance = |k: usize, h: &FrozenHotspot| {
            kept.get(k).map_or_else(|| nearest(site_distance(k, h), h), |&(_, d)| d)
        };
        let ln_peak = |h: &FrozenHotspot, d: f64| h.ln_amplitude - d * d * h.inv_sigma2;
        let ln_scale = self
            .hotspots
            .iter()
            .enumerate()
            .fold(self.ln_floor, |acc, (k, h)| acc.max(ln_peak(h, distance(k, h))));
        features.clear();
        features.extend(
            self.hotspots
                .iter()
                .enumerate()
                .filter(|&(k, h)| ln_peak(h, distance(k, h)) > ln_scale - FEATURE_RANGE)
                .map(|(k, h)| DensityFeature {
                    center: h.center,
                    width: h.inv_sigma2.sqrt().recip(),
                    // ln_floor = −∞ without a floor
                    ln_peak_over_floor: h.ln_amplitude - self.ln_floor,
                    site_distance: site_distance(k, h),
                }),
        );
        // −∞ without a floor: nothing is left out. Below 90° every point of the cell is
        // within `reach` of the site (along an edge the angle from the site peaks at an
        // end), so the distance bound holds at every node; a wider cell (N ≲ 4) keeps
        // every term.
        let negligible = self.ln_floor - 55.0 * std::f64::consts::LN_2;
        let mut terms = u64::MAX;
        let can_leave_out = reach < std::f64::consts::FRAC_PI_2;
        for (k, h) in self.hotspots.iter().enumerate().take(64).filter(|_| can_leave_out) {
            if (!with_rate || h.is_steady()) && ln_peak(h, distance(k, h)) < negligible {
                terms &= !(1 << k);
            }
        }
        (ln_scale, terms)
    }
}

/// Hot spots whose distance to a cell [`FrozenField::scale_and_features`] keeps.
const KEPT_DISTANCES: usize = 8;

/// One hot spot's φ (and, when `RATE`, ∂φ/∂t, eq 29) added to every lane, in one loop
/// over the lanes: no branch per lane, so it vectorizes (see [`crate::simd`]), and one
/// loop rather than one per quantity, so that the lanes' values stay in registers.
#[inline(always)]
fn hotspot_lanes<const RATE: bool>(
    h: &FrozenHotspot,
    shift: f64,
    lanes: &Lanes,
    values: &mut [f64; LANES],
    rates: &mut [f64; LANES],
) {
    let (x, y, z) = (&lanes.x, &lanes.y, &lanes.z);
    let (c, d) = (h.center, h.center_rate);
    for i in 0..LANES {
        let (cx, cy, cz) = (
            y[i].mul_add(c.z, -(z[i] * c.y)),
            z[i].mul_add(c.x, -(x[i] * c.z)),
            x[i].mul_add(c.y, -(y[i] * c.x)),
        );
        let sin = dot3((cx, cy, cz), (cx, cy, cz)).sqrt();
        let cos = dot3((x[i], y[i], z[i]), (c.x, c.y, c.z));
        let theta = crate::fastmath::angle_of_norm(sin, cos);
        let e = crate::fastmath::exp_fused((theta * theta).mul_add(-h.inv_sigma2, shift));
        values[i] += e;
        if RATE {
            // ∂φ_k/∂t = φ_k (2 (r²/σ²) (θ/sinθ) ⟨u, du_c/dt⟩ + Ȧ/A)
            let k = theta_over_sin_given(theta, sin);
            let along = x[i] * d.x + y[i] * d.y + z[i] * d.z;
            rates[i] += e * (2.0 * h.inv_sigma2 * k * along + h.amplitude_rate);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn moving_pulsing() -> DensityField {
        DensityField {
            floor: 0.05,
            hotspots: vec![
                Hotspot {
                    polar: PI / 4.0,
                    azimuth: -PI / 4.0,
                    polar_rate: 0.02,
                    azimuth_rate: -PI / 10.0,
                    sigma: 2.2,
                    amplitude: 10.0,
                    a: 0.0,
                    f: 0.0,
                },
                Hotspot {
                    polar: 1.0,
                    azimuth: 2.0,
                    polar_rate: -0.05,
                    azimuth_rate: 0.1,
                    sigma: 1.3,
                    amplitude: 1.0,
                    a: 2.0,
                    f: 0.3,
                },
            ],
        }
    }

    #[test]
    fn gaussian_closed_form() {
        let d = DensityField {
            floor: 0.0,
            hotspots: vec![Hotspot::fixed(Spherical { polar: 0.0, azimuth: 0.0 }, 2.0, 3.0)],
        };
        let r: f64 = 5.0;
        let u = Spherical { polar: 0.4, azimuth: 1.0 }.unit();
        let g = r * 0.4;
        let expect = 3.0 * (-(g * g) / 4.0).exp();
        assert!((d.phi(r, &u, 0.0) - expect).abs() < 1e-14 * expect);
        assert!(d.dphi_dt(r, &u, 0.0).abs() < 1e-15);
    }

    #[test]
    fn pulsing_amplitude_follows_the_paper() {
        let h = Hotspot {
            a: 2.0,
            f: 0.5,
            ..Hotspot::fixed(Spherical { polar: 0.1, azimuth: 0.0 }, 1.0, 99.0)
        };
        let (a0, da0) = h.amplitude_at(0.0);
        assert!((a0 - 3.0).abs() < 1e-15, "A(0) = a + 1");
        assert!((da0 - 2.0 * TAU * 0.5).abs() < 1e-12);
        let (a_quarter, _) = h.amplitude_at(0.5);
        assert!((a_quarter - 5.0).abs() < 1e-12, "A(1/(4f)) = 2a + 1");
    }

    #[test]
    fn time_derivative_matches_finite_differences() {
        let d = moving_pulsing();
        let r = 8.0;
        for (i, &(polar, azimuth)) in
            [(0.3, 0.1), (0.9, -0.8), (1.4, 2.2), (0.05, 3.0)].iter().enumerate()
        {
            let u = Spherical { polar, azimuth }.unit();
            for &t in &[0.0, 1.3, 7.7] {
                let h = 1e-5;
                let fd = (d.phi(r, &u, t + h) - d.phi(r, &u, t - h)) / (2.0 * h);
                let an = d.dphi_dt(r, &u, t);
                assert!((fd - an).abs() < 1e-6 * (1.0 + an.abs()), "point {i} t={t}: {fd} vs {an}");
            }
        }
    }

    /// A steady hot spot (no motion, no pulse) is skipped in ∂φ/∂t: the rate is that of
    /// the others alone, bit for bit, and still matches finite differences; its φ counts.
    #[test]
    fn a_steady_hot_spot_adds_nothing_to_the_rate() {
        let moving = moving_pulsing();
        let mut with_steady = moving.clone();
        with_steady.hotspots.push(Hotspot::fixed(Spherical { polar: 0.7, azimuth: 1.0 }, 1.5, 4.0));
        let r = 8.0;
        for (polar, azimuth) in [(0.3, 0.1), (0.7, 1.1), (1.4, 2.2)] {
            let u = Spherical { polar, azimuth }.unit();
            for t in [0.0, 1.3] {
                let rate = with_steady.dphi_dt(r, &u, t);
                assert_eq!(rate.to_bits(), moving.dphi_dt(r, &u, t).to_bits());
                let h = 1e-5;
                let fd =
                    (with_steady.phi(r, &u, t + h) - with_steady.phi(r, &u, t - h)) / (2.0 * h);
                assert!((fd - rate).abs() < 1e-6 * (1.0 + rate.abs()), "{fd} vs {rate}");
                assert!(with_steady.phi(r, &u, t) > moving.phi(r, &u, t));
            }
        }
    }

    #[test]
    fn many_samples_agree_with_one_at_a_time() {
        let frozen = moving_pulsing().freeze(8.0, 2.0);
        let us: Vec<Vec3> = (0..16)
            .map(|k| Spherical { polar: 0.1 * k as f64, azimuth: 0.4 * k as f64 - 3.0 }.unit())
            .collect();
        let (mut values, mut rates) = ([0.0; 16], [0.0; 16]);
        frozen.sample_many(&us, 1.5, true, &mut values, &mut rates);
        for (i, u) in us.iter().enumerate() {
            let one = frozen.sample(u, 1.5);
            assert!((values[i] - one.value).abs() <= 1e-15 * one.value, "point {i}");
            assert!((rates[i] - one.rate).abs() <= 1e-14 * one.rate.abs().max(1e-300), "point {i}");
        }
        let mut plain = [0.0; 16];
        frozen.sample_many(&us, 1.5, false, &mut plain, &mut rates);
        assert_eq!(plain, values);
    }

    #[test]
    fn scaled_samples_are_consistent() {
        let frozen = moving_pulsing().freeze(8.0, 2.0);
        let u = Spherical { polar: 0.7, azimuth: 0.2 }.unit();
        let a = frozen.sample(&u, 0.0);
        let b = frozen.sample(&u, 3.0);
        assert!((a.value * (-3.0_f64).exp() - b.value).abs() < 1e-15 * a.value);
        assert!((a.rate * (-3.0_f64).exp() - b.rate).abs() < 1e-14 * a.rate.abs().max(1e-300));
    }

    #[test]
    fn validation_names_the_field() {
        let mut d = moving_pulsing();
        d.hotspots[1].sigma = 0.0;
        let e = d.validate().unwrap_err().to_string();
        assert!(e.contains("hotspots[1]") && e.contains("sigma"), "{e}");
        d.hotspots[1].sigma = f64::NAN;
        assert!(d.validate().is_err());
        let mut d = moving_pulsing();
        d.floor = -1.0;
        assert!(d.validate().unwrap_err().to_string().contains("floor"));
        let mut d = moving_pulsing();
        d.hotspots[0].polar = f64::INFINITY;
        assert!(d.validate().unwrap_err().to_string().contains("polar"));
        assert!(DensityField { floor: 0.0, hotspots: vec![] }.validate().is_err());
        assert!(moving_pulsing().validate().is_ok());
        assert!(DensityField::uniform().validate().is_ok());
    }

    #[test]
    fn json_schema_defaults() {
        let d: DensityField = serde_json::from_str(
            r#"{"floor":0.1,"hotspots":[{"polar":0.5,"azimuth":1.0,"sigma":2.2,"amplitude":10}]}"#,
        )
        .unwrap();
        assert_eq!(d.hotspots[0].a, 0.0);
        assert_eq!(d.hotspots[0].polar_rate, 0.0);
        assert!(serde_json::from_str::<DensityField>(r#"{"floor":1,"bogus":2}"#).is_err());
    }
}
