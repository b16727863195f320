//! Dome geometry: the hemisphere S, projection onto it, geodesic distance (eq 8),
//! the tangent projector of eq 7, and spherical coordinates.
//!
//! Conventions (DESIGN.md): world frame ENU; the dome is the upper half (z ≥ o_z) of the
//! sphere of centre `o` and radius `r`; spherical coordinates are
//! [polar from +z, azimuth from +x toward +y], angles in radians.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{CoverageError, check_finite3, check_positive};

/// A 3-vector in the world frame (ENU, metres) or a unit direction.
pub type Vec3 = Vector3<f64>;
/// A 3×3 matrix (Jacobian blocks, projectors).
pub type Mat3 = Matrix3<f64>;

/// The virtual hemisphere S centred on the subject.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Hemisphere {
    /// Centre o (world ENU, metres): the subject.
    pub center: Vec3,
    /// Radius r (metres).
    pub radius: f64,
}

/// [polar, azimuth] in radians: polar from +z, azimuth from +x toward +y.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spherical {
    pub polar: f64,
    pub azimuth: f64,
}

impl Spherical {
    /// The unit direction of these angles.
    pub fn unit(self) -> Vec3 {
        let (sp, cp) = self.polar.sin_cos();
        let (sa, ca) = self.azimuth.sin_cos();
        Vec3::new(sp * ca, sp * sa, cp)
    }

    /// ∂unit/∂polar and ∂unit/∂azimuth (both tangent at `unit()`).
    pub fn unit_partials(self) -> (Vec3, Vec3) {
        let (sp, cp) = self.polar.sin_cos();
        let (sa, ca) = self.azimuth.sin_cos();
        (Vec3::new(cp * ca, cp * sa, -sp), Vec3::new(-sp * sa, sp * ca, 0.0))
    }

    /// Angles of a direction (need not be unit length; must be non-zero).
    pub fn of(direction: &Vec3) -> Self {
        let rho = direction.xy().norm();
        Spherical { polar: rho.atan2(direction.z), azimuth: direction.y.atan2(direction.x) }
    }
}

impl Hemisphere {
    /// A validated dome: finite centre, positive finite radius.
    pub fn new(center: Vec3, radius: f64) -> Result<Self, CoverageError> {
        check_finite3("dome centre", &center)?;
        check_positive("dome radius", radius)?;
        Ok(Hemisphere { center, radius })
    }

    /// Check a dome that came from deserialization.
    pub fn validate(&self) -> Result<(), CoverageError> {
        Hemisphere::new(self.center, self.radius).map(|_| ())
    }

    /// Unit direction u_ox = (x − o)/‖x − o‖, or `None` at the centre or for non-finite x.
    pub fn direction(&self, x: &Vec3) -> Option<Vec3> {
        let d = x - self.center;
        let n = d.norm();
        (n.is_finite() && n > self.radius * 1e-12).then(|| d / n)
    }

    /// The projection p = o + r u_ox of a position onto the (full) sphere of the dome.
    pub fn project(&self, x: &Vec3) -> Option<Vec3> {
        self.direction(x).map(|u| self.point(&u))
    }

    /// The dome point o + r u of a unit direction.
    pub fn point(&self, unit: &Vec3) -> Vec3 {
        self.center + self.radius * unit
    }

    /// The dome point at the given spherical angles.
    pub fn point_at(&self, angles: Spherical) -> Vec3 {
        self.point(&angles.unit())
    }

    /// Spherical angles of a position as seen from the centre.
    pub fn spherical(&self, x: &Vec3) -> Spherical {
        Spherical::of(&(x - self.center))
    }

    /// Validate one agent's position and return its unit direction u_i.
    ///
    /// Rejects non-finite coordinates, the dome centre, and projections below the
    /// equator (by more than a relative 1e-9 of the radius: an agent exactly on the
    /// equator is allowed).
    pub fn agent_direction(&self, agent: u32, x: &Vec3) -> Result<Vec3, CoverageError> {
        check_finite3("agent position", x)?;
        let u = self.direction(x).ok_or(CoverageError::AtCentre { agent })?;
        if u.z < -1e-9 {
            return Err(CoverageError::BelowEquator {
                agent,
                polar_deg: Spherical::of(&u).polar.to_degrees(),
            });
        }
        Ok(u)
    }

    /// Geodesic (great-circle) distance g(a, b) = r·∠(a − o, b − o) (eq 8), in metres.
    ///
    /// Computed with `atan2(‖u×v‖, u·v)`, accurate at every angle (arccos of eq 8 loses
    /// half the digits near 0 and π).
    pub fn geodesic_distance(&self, a: &Vec3, b: &Vec3) -> f64 {
        self.radius * angle_between(&(a - self.center), &(b - self.center))
    }

    /// Off-surface error |‖x − o‖ − r| (the per-agent term of E_S).
    pub fn off_surface(&self, x: &Vec3) -> f64 {
        ((x - self.center).norm() - self.radius).abs()
    }
}

/// Angle between two non-zero vectors, in [0, π].
#[inline]
pub fn angle_between(a: &Vec3, b: &Vec3) -> f64 {
    crate::fastmath::angle_of(a.cross(b).norm(), a.dot(b))
}

/// Tangent projector P = I − u uᵀ at unit direction u (eq 7).
pub fn tangent_projector(unit: &Vec3) -> Mat3 {
    Mat3::identity() - unit * unit.transpose()
}

/// Tangent part of `v` at unit direction `unit`: P v.
pub fn tangent_part(unit: &Vec3, v: &Vec3) -> Vec3 {
    v - unit * unit.dot(v)
}

/// θ / sin θ, stable at θ → 0 (series) — the factor g/(r√(1−in²)) of eqs 11–12.
pub fn theta_over_sin(theta: f64) -> f64 {
    if theta.abs() < 1e-3 {
        let t2 = theta * theta;
        1.0 + t2 / 6.0 + 7.0 * t2 * t2 / 360.0
    } else {
        theta / theta.sin()
    }
}

/// θ/sinθ from θ and sinθ already at hand, by its series below 1e-3 rad; selects only,
/// so node loops vectorize (the quadrature's form of [`theta_over_sin`]).
#[inline(always)]
pub(crate) fn theta_over_sin_given(theta: f64, sin: f64) -> f64 {
    let t2 = theta * theta;
    let series = 1.0 + t2 * (1.0 / 6.0 + t2 * (7.0 / 360.0));
    // finite at the antipode (sin = 0), where ∂φ/∂t's factor θ/sinθ meets ⟨u, du_c/dt⟩ = 0
    if theta < 1e-3 { series } else { theta / sin.max(1e-300) }
}

/// dk/ds = −(sinθ − θ cosθ)/sin³θ of [`Kernel`] from θ, sinθ, cosθ, by its series below
/// 5e-3 rad (the numerator cancels like θ³); selects only.
#[inline(always)]
pub(crate) fn kernel_dk_given(theta: f64, sin: f64, cos: f64) -> f64 {
    let t2 = theta * theta;
    let series = -(1.0 / 3.0 + t2 * (2.0 / 15.0 + t2 * (2.0 / 63.0)));
    let closed = -(sin - theta * cos) / (sin * sin * sin).max(f64::MIN_POSITIVE);
    if theta < 5e-3 { series } else { closed }
}

/// The radial kernels of the generalized mass and centroid at a point q, as functions of
/// the angle θ between p and q. With s = cos θ:
///
/// * `k = θ/sinθ` (eqs 11, 12),
/// * `h = s·k = θ cotθ` (the integrand of m_i, eq 14),
/// * `dk = dk/ds = −(sinθ − θ cosθ)/sin³θ` (→ −1/3), and
/// * `dh = dh/ds = k + s·dk` (→ 2/3),
///
/// which are the two coefficients of eq 24 (times r): both numerators vanish like θ³,
/// so `dk` is evaluated by its series near θ = 0. The quadrature evaluates them a chunk
/// of nodes at a time (`crate::nodes`); this scalar form is their reference in tests.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) struct Kernel {
    pub theta: f64,
    pub k: f64,
    pub h: f64,
    pub dk: f64,
    pub dh: f64,
}

impl Kernel {
    /// From s = cos θ and sin θ ≥ 0 (both from the same unit vectors).
    #[inline]
    #[cfg(test)]
    pub fn new(cos: f64, sin: f64) -> Self {
        Self::with_terms(cos, sin, ASIN_SERIES.len())
    }

    /// [`Kernel::new`] where sin²θ ≤ x_max is known, with the series cut to
    /// [`Kernel::terms_for`]`(x_max)` terms (a small cell needs 5 instead of 15).
    #[inline]
    #[cfg(test)]
    pub fn with_terms(cos: f64, sin: f64, terms: usize) -> Self {
        let x = sin * sin;
        if cos > 0.0 && x < SERIES_MAX_SIN2 {
            return Self::series(cos, sin, x, terms);
        }
        let theta = crate::fastmath::angle_of(sin, cos);
        let k = if theta < 1e-3 { theta_over_sin(theta) } else { theta / sin };
        let h = cos * k;
        let dk = if theta < 5e-3 {
            let t2 = theta * theta;
            -(1.0 / 3.0 + t2 * (2.0 / 15.0 + t2 * (2.0 / 63.0)))
        } else {
            -(sin - theta * cos) / (sin * sin * sin)
        };
        Kernel { theta, k, h, dk, dh: k + cos * dk }
    }

    /// θ < 17.5°: k = asin(y)/y = Σ cₙ xⁿ with y = sin θ, x = y², and
    /// dk/ds = −2s dk/dx — no transcendental call, no cancellation (cells of N ≳ 30).
    #[inline]
    #[cfg(test)]
    fn series(cos: f64, sin: f64, x: f64, terms: usize) -> Self {
        let mut k = 0.0;
        let mut dk_dx = 0.0;
        let terms = terms.min(ASIN_SERIES.len());
        for (n, c) in ASIN_SERIES[..terms].iter().enumerate().rev() {
            k = f64::mul_add(k, x, *c);
            if n > 0 {
                dk_dx = f64::mul_add(dk_dx, x, c * n as f64);
            }
        }
        let theta = sin * k;
        let dk = -2.0 * cos * dk_dx;
        Kernel { theta, k, h: cos * k, dk, dh: k + cos * dk }
    }
}

impl Kernel {
    /// Largest sin²θ for which `Kernel::with_terms` (the tests' scalar reference) uses
    /// the series (θ ≈ 17.5°).
    pub const SERIES_MAX_SIN2: f64 = SERIES_MAX_SIN2;

    /// The first `terms` coefficients cₙ of asin(y)/y = Σ cₙ y²ⁿ.
    #[inline]
    pub fn series_coefficients(terms: usize) -> &'static [f64] {
        &ASIN_SERIES[..terms.min(ASIN_SERIES.len())]
    }

    /// Series terms enough for every point with sin²θ ≤ `x_max`: the first dropped term
    /// of dk/dx, n cₙ xⁿ⁻¹ (the larger of it and k's cₙ xⁿ), is below 1e-17.
    pub fn terms_for(x_max: f64) -> usize {
        if x_max.is_nan() || x_max >= SERIES_MAX_SIN2 {
            return ASIN_SERIES.len();
        }
        let mut power = 1.0;
        for (n, c) in ASIN_SERIES.iter().enumerate().skip(1) {
            if n as f64 * c * power < 1e-17 {
                return n;
            }
            power *= x_max;
        }
        ASIN_SERIES.len()
    }
}

/// Largest sin²θ for the series path (θ ≈ 17.5°): the 14th term is below 1e-17.
const SERIES_MAX_SIN2: f64 = 0.09;

/// cₙ = (2n)! / (4ⁿ (n!)² (2n + 1)): asin(y)/y = Σ cₙ y²ⁿ.
const ASIN_SERIES: [f64; 15] = {
    let mut c = [0.0; 15];
    let mut central = 1.0; // (2n)! / (4^n (n!)^2)
    let mut n = 0;
    while n < 15 {
        c[n] = central / (2 * n + 1) as f64;
        central *= (2 * n + 1) as f64 / (2 * n + 2) as f64;
        n += 1;
    }
    c
};

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn spherical_round_trip() {
        for &(polar, azimuth) in &[(0.3, 0.0), (PI / 4.0, -PI / 4.0), (1.5, 2.9), (0.01, -3.0)] {
            let s = Spherical { polar, azimuth };
            let back = Spherical::of(&(s.unit() * 7.0));
            assert!((back.polar - polar).abs() < 1e-14);
            assert!((back.azimuth - azimuth).abs() < 1e-14);
        }
        let z = Spherical { polar: 0.0, azimuth: 0.0 }.unit();
        assert!((z - Vec3::z()).norm() < 1e-15);
        let y = Spherical { polar: PI / 2.0, azimuth: PI / 2.0 }.unit();
        assert!((y - Vec3::y()).norm() < 1e-15, "azimuth goes from +x toward +y");
    }

    #[test]
    fn unit_partials_match_finite_differences() {
        let s = Spherical { polar: 0.7, azimuth: -1.1 };
        let (dp, da) = s.unit_partials();
        let h = 1e-6;
        let fd_p = (Spherical { polar: s.polar + h, ..s }.unit()
            - Spherical { polar: s.polar - h, ..s }.unit())
            / (2.0 * h);
        let fd_a = (Spherical { azimuth: s.azimuth + h, ..s }.unit()
            - Spherical { azimuth: s.azimuth - h, ..s }.unit())
            / (2.0 * h);
        assert!((dp - fd_p).norm() < 1e-9);
        assert!((da - fd_a).norm() < 1e-9);
    }

    #[test]
    fn geodesic_distance_closed_forms() {
        let dome = Hemisphere::new(Vec3::new(1.0, -2.0, 0.5), 5.0).unwrap();
        let pole = dome.point(&Vec3::z());
        let east = dome.point(&Vec3::x());
        assert!((dome.geodesic_distance(&pole, &east) - 5.0 * PI / 2.0).abs() < 1e-12);
        assert!(dome.geodesic_distance(&pole, &pole).abs() < 1e-15);
        // tiny angles keep full relative accuracy (arccos would not)
        let near = dome.point(&Spherical { polar: 1e-9, azimuth: 0.3 }.unit());
        let g = dome.geodesic_distance(&pole, &near);
        assert!((g / (5.0 * 1e-9) - 1.0).abs() < 1e-6, "{g}");
    }

    #[test]
    fn projection_and_validation() {
        let dome = Hemisphere::new(Vec3::zeros(), 2.0).unwrap();
        let p = dome.project(&Vec3::new(0.0, 3.0, 4.0)).unwrap();
        assert!((p - Vec3::new(0.0, 1.2, 1.6)).norm() < 1e-15);
        assert!(dome.project(&Vec3::zeros()).is_none());
        assert!(matches!(
            dome.agent_direction(3, &Vec3::zeros()),
            Err(CoverageError::AtCentre { agent: 3 })
        ));
        assert!(matches!(
            dome.agent_direction(1, &Vec3::new(1.0, 0.0, -0.5)),
            Err(CoverageError::BelowEquator { agent: 1, .. })
        ));
        assert!(matches!(
            dome.agent_direction(1, &Vec3::new(f64::NAN, 0.0, 1.0)),
            Err(CoverageError::NotFinite { .. })
        ));
        assert!(dome.agent_direction(1, &Vec3::new(1.0, 0.0, 0.0)).is_ok(), "equator is allowed");
        assert!(Hemisphere::new(Vec3::zeros(), 0.0).is_err());
        assert!(Hemisphere::new(Vec3::zeros(), -1.0).is_err());
        assert!(Hemisphere::new(Vec3::zeros(), f64::INFINITY).is_err());
        assert!(Hemisphere::new(Vec3::new(f64::NAN, 0.0, 0.0), 1.0).is_err());
    }

    #[test]
    fn tangent_projector_is_idempotent_and_kills_the_normal() {
        let u = Vec3::new(1.0, 2.0, 2.0) / 3.0;
        let p = tangent_projector(&u);
        assert!((p * u).norm() < 1e-15);
        assert!((p * p - p).norm() < 1e-15);
    }

    #[test]
    fn kernels_match_direct_formulas_and_limits() {
        for &theta in &[1e-8, 1e-4, 4.9e-3, 5.1e-3, 0.1, 1.0, 1.5, 2.5] {
            let (s, c) = f64::sin_cos(theta);
            let kern = Kernel::new(c, s);
            assert!((kern.theta - theta).abs() < 1e-15);
            // compare with high-order series (small θ) or direct formula (large θ)
            let dk_exact = if theta < 0.05 {
                let t2 = theta * theta;
                -(1.0 / 3.0 + 2.0 * t2 / 15.0 + 2.0 * t2 * t2 / 63.0)
            } else {
                -(s - theta * c) / (s * s * s)
            };
            assert!((kern.dk - dk_exact).abs() < 1e-10 * dk_exact.abs(), "θ={theta}");
            assert!((kern.k - theta / s).abs() < 1e-14 * kern.k);
        }
        let k0 = Kernel::new(1.0, 0.0);
        assert!((k0.k - 1.0).abs() < 1e-15 && (k0.h - 1.0).abs() < 1e-15);
        assert!((k0.dk + 1.0 / 3.0).abs() < 1e-15 && (k0.dh - 2.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn series_and_direct_kernels_agree_at_the_switch() {
        for &theta in &[1e-6, 0.01, 0.1, 0.2, 0.3, 0.302] {
            let (s, c) = f64::sin_cos(theta);
            let series = Kernel::series(c, s, s * s, ASIN_SERIES.len());
            let t2 = theta * theta;
            let dk_direct = if theta < 0.05 {
                -(1.0 / 3.0 + t2 * (2.0 / 15.0 + t2 * (2.0 / 63.0 + t2 * 4.0 / 675.0)))
            } else {
                -(s - theta * c) / (s * s * s)
            };
            assert!((series.theta - theta).abs() < 1e-15 * theta.max(1e-300) * 4.0, "θ={theta}");
            assert!((series.k - theta / s).abs() < 2e-16 * 8.0, "θ={theta}");
            assert!(
                (series.dk - dk_direct).abs() < 1e-12,
                "θ={theta}: {} vs {dk_direct}",
                series.dk
            );
        }
    }

    #[test]
    fn truncated_series_keep_full_accuracy_inside_their_bound() {
        for &theta_max in &[1e-4, 0.003, 0.02, 0.1, 0.25, 0.3] {
            let x_max = f64::sin(theta_max).powi(2);
            let terms = Kernel::terms_for(x_max);
            assert!(terms <= ASIN_SERIES.len());
            for k in 0..=20 {
                let theta = theta_max * k as f64 / 20.0;
                let (s, c) = theta.sin_cos();
                let (full, cut) = (Kernel::new(c, s), Kernel::with_terms(c, s, terms));
                assert!((full.k - cut.k).abs() <= 2e-16 * full.k, "θ={theta}, {terms} terms");
                assert!((full.dk - cut.dk).abs() <= 1e-15, "θ={theta}, {terms} terms");
            }
        }
        assert!(Kernel::terms_for(1e-4) < 8, "small cells need few terms");
    }

    #[test]
    fn dk_is_the_derivative_of_k_in_cos_theta() {
        for &theta in &[0.02, 0.3, 1.2, 2.0] {
            let h = 1e-6;
            let k = |t: f64| t / t.sin();
            // dk/ds = (dk/dθ)/(ds/dθ) = (dk/dθ)/(−sinθ)
            let dk_dtheta = (k(theta + h) - k(theta - h)) / (2.0 * h);
            let fd = dk_dtheta / (-theta.sin());
            let kern = Kernel::new(theta.cos(), theta.sin());
            assert!((kern.dk - fd).abs() < 1e-7 * fd.abs().max(1.0), "θ={theta}");
        }
    }
}
