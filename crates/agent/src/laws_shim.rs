//! TEMPORARY stand-in for `cinedome_coverage::laws` (same signatures) until it lands.
#![allow(dead_code)]

use cinedome_coverage::geometry::{Hemisphere, Vec3, tangent_part};
use cinedome_coverage::integrals::{CellIntegrals, Derivatives};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Law {
    Lloyd,
    TvdD0,
    TvdD1,
    TvdD1Tangent,
}

impl Law {
    pub fn needs(self) -> Derivatives {
        match self {
            Law::Lloyd => Derivatives::None,
            Law::TvdD0 => Derivatives::Time,
            Law::TvdD1 | Law::TvdD1Tangent => Derivatives::Full,
        }
    }
}

pub fn tracking_term(own: &CellIntegrals, kappa: f64) -> Vec3 {
    kappa * own.centroid_offset() + own.dc_dt
}

pub fn agent_tangential(
    law: Law,
    own: &CellIntegrals,
    kappa: f64,
    neighbour_w: &dyn Fn(u32) -> Option<Vec3>,
) -> Vec3 {
    let w = tracking_term(own, kappa);
    match law {
        Law::Lloyd => kappa * own.centroid_offset(),
        Law::TvdD0 => w,
        Law::TvdD1 | Law::TvdD1Tangent => {
            let mut corr = own.dc_dp_self * w;
            for (j, m) in &own.dc_dp_neighbours {
                if let Some(wj) = neighbour_w(*j) {
                    corr += m * wj;
                }
            }
            if law == Law::TvdD1Tangent {
                let u = own.site.normalize();
                corr = tangent_part(&u, &corr);
            }
            w + corr
        }
    }
}

pub fn normal_term(dome: &Hemisphere, x: &Vec3, radius_i: f64, kappa_n: f64) -> Vec3 {
    let d = x - dome.center;
    let n = d.norm();
    if n > 0.0 { -kappa_n * (n - radius_i) * d / n } else { Vec3::zeros() }
}

pub fn compose(u_t: Vec3, u_n: Vec3, u_o: Vec3, max_speed: f64) -> Vec3 {
    let v = u_t + u_n + u_o;
    if !v.iter().all(|c| c.is_finite()) {
        return Vec3::zeros();
    }
    let s = v.norm();
    if s > max_speed { v * (max_speed / s) } else { v }
}
