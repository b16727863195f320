//! Control laws: Lloyd, TVD-D0, TVD-D1 (eq 27), TVD-Dn (eq 20), TVD-C (eq 19), the
//! tangent-projected TVD-D1, the normal term (eq 18), target feed-forward and their sum
//! (eq 17) with speed saturation.
//!
//! All laws are built from the per-agent tracking term w_i = κ(c_i − p_i) + ∂c_i/∂t and
//! the Jacobian blocks of ∂C/∂P:
//!
//! | law | u_{i,t} |
//! |---|---|
//! | `lloyd` | κ(c_i − p_i) |
//! | `tvd-d0` | w_i |
//! | `tvd-d1` | w_i + ∂c_i/∂p_i w_i + Σ_j ∂c_i/∂p_j w_j (eq 27) |
//! | `tvd-dn:n` | Σ_{ℓ=0..n} (∂C/∂P)^ℓ w (eq 20; n hops of information) |
//! | `tvd-c` | (I − ∂C/∂P)⁻¹ w (eq 19; centralized reference) |
//! | `tvd-d1-tangent` | P_i (tvd-d1): D1's tracking without its normal component |
//!
//! TVD-D1's correction has a normal component −u_i⟨c_i − p_i, ŵ⟩/r (see
//! [`crate::integrals`]) that pushes agents off the dome far from a CVT (the paper's
//! Fig. 4); `tvd-d1-tangent` removes exactly that and leaves the normal direction to
//! eq 18. Degenerate cells (m_i ≤ 0, see [`crate::integrals`]) have zero Jacobian
//! blocks, so every law reduces to TVD-D0 on them and stays finite.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::{CoverageError, check_positive};
use crate::geometry::{Hemisphere, Vec3, tangent_part};
use crate::integrals::{CellIntegrals, Derivatives};

/// A control law for the tangential term u_{i,t} of eq 17.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Law {
    Lloyd,
    TvdD0,
    TvdD1,
    /// Neumann series of eq 20 truncated after `hops` terms beyond the identity.
    TvdDn {
        hops: u32,
    },
    TvdC,
    TvdD1Tangent,
}

impl Law {
    /// Every law, with TVD-Dn at two hops (for `--compare all` and tests).
    pub const ALL: [Law; 6] =
        [Law::Lloyd, Law::TvdD0, Law::TvdD1, Law::TvdDn { hops: 2 }, Law::TvdC, Law::TvdD1Tangent];

    /// What the per-cell integrals must include for this law.
    pub fn needs(self) -> Derivatives {
        match self {
            Law::Lloyd => Derivatives::None,
            Law::TvdD0 => Derivatives::Time,
            _ => Derivatives::Full,
        }
    }

    /// Whether an agent can run it from its own cell and its 1-hop neighbours' messages.
    pub fn is_one_hop(self) -> bool {
        matches!(self, Law::Lloyd | Law::TvdD0 | Law::TvdD1 | Law::TvdD1Tangent)
    }
}

impl fmt::Display for Law {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Law::Lloyd => f.write_str("lloyd"),
            Law::TvdD0 => f.write_str("tvd-d0"),
            Law::TvdD1 => f.write_str("tvd-d1"),
            Law::TvdDn { hops } => write!(f, "tvd-dn:{hops}"),
            Law::TvdC => f.write_str("tvd-c"),
            Law::TvdD1Tangent => f.write_str("tvd-d1-tangent"),
        }
    }
}

impl FromStr for Law {
    type Err = CoverageError;

    /// `lloyd`, `tvd-d0`, `tvd-d1`, `tvd-dn` (2 hops) or `tvd-dn:N`, `tvd-c`,
    /// `tvd-d1-tangent` (case-insensitive).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let lower = s.trim().to_ascii_lowercase();
        Ok(match lower.as_str() {
            "lloyd" => Law::Lloyd,
            "tvd-d0" => Law::TvdD0,
            "tvd-d1" => Law::TvdD1,
            "tvd-dn" => Law::TvdDn { hops: 2 },
            "tvd-c" => Law::TvdC,
            "tvd-d1-tangent" => Law::TvdD1Tangent,
            other => match other.strip_prefix("tvd-dn:").map(str::parse::<u32>) {
                Some(Ok(hops)) if (1..=64).contains(&hops) => Law::TvdDn { hops },
                _ => {
                    return Err(CoverageError::Invalid(format!(
                        "unknown law {s:?}: expected lloyd, tvd-d0, tvd-d1, tvd-dn, tvd-dn:N \
                         (1 ≤ N ≤ 64), tvd-c or tvd-d1-tangent"
                    )));
                }
            },
        })
    }
}

impl TryFrom<String> for Law {
    type Error = CoverageError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<Law> for String {
    fn from(l: Law) -> String {
        l.to_string()
    }
}

/// Gains of eq 17–18.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct Gains {
    /// κ: rate of the centroid tracking term (1/s).
    pub kappa: f64,
    /// κ_n: rate of the normal term, eq 18 (1/s).
    pub kappa_n: f64,
}

impl Gains {
    pub fn validate(&self) -> Result<(), CoverageError> {
        check_positive("gains.kappa", self.kappa)?;
        check_positive("gains.kappa-n", self.kappa_n)?;
        Ok(())
    }
}

/// w_i = κ(c_i − p_i) + ∂c_i/∂t: what an agent publishes for its TVD-D1 neighbours.
pub fn tracking_term(own: &CellIntegrals, kappa: f64) -> Vec3 {
    own.centroid_offset() * kappa + own.dc_dt
}

/// u_{i,t} of one agent from its own integrals and its neighbours' published w_j
/// (a neighbour whose w_j is unknown contributes nothing). One-hop laws only.
pub fn agent_tangential(
    law: Law,
    own: &CellIntegrals,
    kappa: f64,
    neighbour_w: &dyn Fn(u32) -> Option<Vec3>,
) -> Result<Vec3, CoverageError> {
    let w = tracking_term(own, kappa);
    let d1 = || {
        let mut u = w + own.dc_dp_self * w;
        for (j, block) in &own.dc_dp_neighbours {
            if let Some(wj) = neighbour_w(*j) {
                u += block * wj;
            }
        }
        u
    };
    Ok(match law {
        Law::Lloyd => own.centroid_offset() * kappa,
        Law::TvdD0 => w,
        Law::TvdD1 => d1(),
        Law::TvdD1Tangent => tangent_part(&own.normal, &d1()),
        Law::TvdDn { .. } | Law::TvdC => {
            return Err(CoverageError::Invalid(format!(
                "law {law} needs more than one hop of information: an agent runs \
                 lloyd, tvd-d0, tvd-d1 or tvd-d1-tangent"
            )));
        }
    })
}

/// u_{i,n} = −κ_n (‖x_i − o‖ − r_i) u_{ox_i} (eq 18). Zero at the centre.
pub fn normal_term(dome: &Hemisphere, x: &Vec3, radius_i: f64, kappa_n: f64) -> Vec3 {
    let d = x - dome.center;
    let n = d.norm();
    if !(n > 0.0 && n.is_finite()) {
        return Vec3::zeros();
    }
    d * (-kappa_n * (n - radius_i) / n)
}

/// ẋ_i = u_{i,t} + u_{i,n} + u_o (eq 17), saturated at `max_speed` with priorities: the
/// target feed-forward first (it keeps the subject framed), then the normal term, then
/// as much of the tangential term as fits. Never NaN: non-finite input gives zero.
pub fn compose(u_t: Vec3, u_n: Vec3, u_o: Vec3, max_speed: f64) -> Vec3 {
    let finite = |v: &Vec3| v.iter().all(|c| c.is_finite());
    if !(finite(&u_t) && finite(&u_n) && finite(&u_o) && max_speed.is_finite() && max_speed > 0.0) {
        return Vec3::zeros();
    }
    let total = u_t + u_n + u_o;
    if total.norm() <= max_speed {
        return total;
    }
    let base = clamp_norm(clamp_norm(u_o, max_speed) + u_n, max_speed);
    // largest α ∈ [0, 1] with ‖base + α u_t‖ ≤ max_speed
    let a = u_t.norm_squared();
    if a == 0.0 {
        return base;
    }
    let b = 2.0 * base.dot(&u_t);
    let c = base.norm_squared() - max_speed * max_speed;
    let disc = (b * b - 4.0 * a * c).max(0.0);
    let alpha = ((-b + disc.sqrt()) / (2.0 * a)).clamp(0.0, 1.0);
    clamp_norm(base + u_t * alpha, max_speed)
}

fn clamp_norm(v: Vec3, max: f64) -> Vec3 {
    let n = v.norm();
    if n > max { v * (max / n) } else { v }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn law_names_round_trip() {
        for law in Law::ALL.into_iter().chain([Law::TvdDn { hops: 5 }]) {
            assert_eq!(law.to_string().parse::<Law>().unwrap(), law);
            let json = serde_json::to_string(&law).unwrap();
            assert_eq!(serde_json::from_str::<Law>(&json).unwrap(), law);
        }
        assert_eq!("TVD-D1".parse::<Law>().unwrap(), Law::TvdD1);
        assert_eq!("tvd-dn".parse::<Law>().unwrap(), Law::TvdDn { hops: 2 });
        let err = "tvd-d7".parse::<Law>().unwrap_err().to_string();
        assert!(err.contains("unknown law") && err.contains("tvd-d1-tangent"), "{err}");
        assert!("tvd-dn:0".parse::<Law>().is_err());
    }

    #[test]
    fn normal_term_points_back_to_the_dome() {
        let dome = Hemisphere::new(Vec3::new(1.0, 0.0, 0.0), 5.0).unwrap();
        let outside = Vec3::new(1.0, 0.0, 7.0);
        let u = normal_term(&dome, &outside, 5.0, 2.0);
        assert!((u - Vec3::new(0.0, 0.0, -4.0)).norm() < 1e-12);
        let inside = Vec3::new(1.0, 3.0, 0.0);
        assert!(normal_term(&dome, &inside, 5.0, 1.0).y > 0.0);
        assert_eq!(normal_term(&dome, &dome.center, 5.0, 1.0), Vec3::zeros());
        // an agent flying its own radius r_i = 6 is at rest at distance 6
        assert!(normal_term(&dome, &Vec3::new(1.0, 6.0, 0.0), 6.0, 1.0).norm() < 1e-15);
    }

    #[test]
    fn compose_saturates_with_priorities_and_never_nans() {
        let u_o = Vec3::new(3.0, 0.0, 0.0);
        let u_n = Vec3::new(0.0, 0.0, 1.0);
        let u_t = Vec3::new(0.0, 20.0, 0.0);
        let v = compose(u_t, u_n, u_o, 8.0);
        assert!((v.norm() - 8.0).abs() < 1e-12);
        assert!((v.x - 3.0).abs() < 1e-12 && (v.z - 1.0).abs() < 1e-12, "feed-forward kept: {v:?}");
        let small = compose(Vec3::new(0.1, 0.0, 0.0), Vec3::zeros(), Vec3::zeros(), 8.0);
        assert_eq!(small, Vec3::new(0.1, 0.0, 0.0));
        let nan = compose(Vec3::new(f64::NAN, 0.0, 0.0), u_n, u_o, 8.0);
        assert_eq!(nan, Vec3::zeros());
        let huge_ff = compose(Vec3::zeros(), Vec3::zeros(), Vec3::new(100.0, 0.0, 0.0), 8.0);
        assert!((huge_ff.norm() - 8.0).abs() < 1e-12);
    }

    #[test]
    fn gains_validation_names_the_field() {
        let e = Gains { kappa: 1.0, kappa_n: -1.0 }.validate().unwrap_err().to_string();
        assert!(e.contains("kappa-n"), "{e}");
        assert!(Gains { kappa: f64::NAN, kappa_n: 1.0 }.validate().is_err());
    }
}
