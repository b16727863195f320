//! The spatial bins of the dome that agent states are published under.
//!
//! The dome (directions from its centre) is cut into rings of [`RING_WIDTH_DEG`] of polar
//! angle, ring k covering polar ∈ [k·w, (k+1)·w) (the last ring also takes directions
//! below the equator). Ring k is cut into `sectors(k)` equal azimuth sectors,
//! `sectors(k) = max(1, round(360° · sin((k + ½)·w) / w))`, so bins are roughly
//! w × w everywhere; sector s covers azimuth ∈ [s, s+1) · 360°/sectors(k), azimuth
//! measured in [0°, 360°) from +x toward +y. The tiling is part of the protocol: every
//! publisher and subscriber of a swarm must use the same one.
//!
//! An agent subscribes to the bins that meet a spherical cap around its own direction
//! ([`cap_selectors`]); whole rings and the whole dome are selected with wildcards so that
//! small swarms with large cells need few subscriptions.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use cinedome_coverage::geometry::{Spherical, Vec3};

/// Polar width of a ring (degrees). Part of the protocol.
pub const RING_WIDTH_DEG: f64 = 5.0;
/// Number of rings from the pole to the equator.
pub const RINGS: u32 = 18;

fn ring_width() -> f64 {
    RING_WIDTH_DEG.to_radians()
}

/// One bin: ring (from the pole) and azimuth sector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Bin {
    pub ring: u32,
    pub sector: u32,
}

/// A set of bins one subscription covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum BinSelector {
    /// Every bin of the dome.
    All,
    /// Every sector of one ring.
    Ring(u32),
    /// One bin.
    Bin(Bin),
}

impl BinSelector {
    /// Whether this selector covers `bin`.
    pub fn covers(&self, bin: Bin) -> bool {
        match *self {
            BinSelector::All => true,
            BinSelector::Ring(r) => r == bin.ring,
            BinSelector::Bin(b) => b == bin,
        }
    }
}

/// Number of azimuth sectors of ring `ring` (rings past the last count as the last).
pub fn sectors(ring: u32) -> u32 {
    let ring = ring.min(RINGS - 1);
    let mid = (f64::from(ring) + 0.5) * ring_width();
    let n = (TAU * mid.sin() / ring_width()).round();
    // n ≤ 72 for a 5° ring: the cast cannot truncate.
    (n as u32).max(1)
}

fn ring_of_polar(polar: f64) -> u32 {
    let k = (polar / ring_width()).floor();
    if k.is_nan() || k <= 0.0 { 0 } else { (k as u32).min(RINGS - 1) }
}

fn sector_of_azimuth(ring: u32, azimuth: f64) -> u32 {
    let n = sectors(ring);
    let a = azimuth.rem_euclid(TAU);
    let s = (a / TAU * f64::from(n)).floor();
    if s.is_nan() || s <= 0.0 { 0 } else { (s as u32).min(n - 1) }
}

/// The bin of a direction from the dome centre (need not be unit; non-finite → bin 0/0).
pub fn bin_of(direction: &Vec3) -> Bin {
    let s = Spherical::of(direction);
    let ring = ring_of_polar(s.polar);
    Bin { ring, sector: sector_of_azimuth(ring, s.azimuth) }
}

/// Largest azimuth half-width of the cap (centre polar `tc`, radius `rho`) over polar
/// angles in [a, b]; π when the cap wraps all the way around.
fn cap_half_width(tc: f64, rho: f64, a: f64, b: f64) -> f64 {
    if tc <= rho && a <= rho - tc {
        return PI; // the cap contains the pole and this band's upper edge
    }
    let (lo, hi) = (a.max(tc - rho), b.min(tc + rho));
    let mut samples = vec![lo, hi];
    if rho < FRAC_PI_2 {
        let star = (tc.cos() / rho.cos()).clamp(-1.0, 1.0).acos();
        if star > lo && star < hi {
            samples.push(star);
        }
    }
    let mut widest: f64 = 0.0;
    for t in samples {
        let denom = tc.sin() * t.sin();
        if denom < 1e-12 {
            return PI;
        }
        let ratio = (rho.cos() - tc.cos() * t.cos()) / denom;
        if ratio <= -1.0 {
            return PI;
        }
        widest = widest.max(ratio.min(1.0).acos());
    }
    widest
}

/// Selectors covering every bin that meets the spherical cap of angular radius `radius`
/// (radians) around `direction`. Conservative: may cover a little more, never less.
pub fn cap_selectors(direction: &Vec3, radius: f64) -> Vec<BinSelector> {
    if !(radius.is_finite() && radius < PI / 2.0 && direction.iter().all(|c| c.is_finite())) {
        return vec![BinSelector::All];
    }
    const SLACK: f64 = 1e-9;
    let radius = radius.max(0.0) + SLACK;
    let centre = Spherical::of(direction);
    let tc = centre.polar.clamp(0.0, FRAC_PI_2);
    let first = ring_of_polar(tc - radius);
    let last = ring_of_polar(tc + radius);
    let w = ring_width();
    let mut out = Vec::new();
    for ring in first..=last {
        let (a, b) = (f64::from(ring) * w, f64::from(ring + 1) * w);
        let b = if ring == RINGS - 1 { b.max(tc + radius) } else { b };
        let half = cap_half_width(tc, radius, a, b);
        let n = sectors(ring);
        if half >= PI - SLACK {
            out.push(BinSelector::Ring(ring));
            continue;
        }
        let start = (centre.azimuth - half).rem_euclid(TAU);
        let first_sector = sector_of_azimuth(ring, start);
        let span = ((2.0 * half) / TAU * f64::from(n)).ceil() as u32 + 1;
        if span >= n {
            out.push(BinSelector::Ring(ring));
        } else {
            out.extend(
                (0..=span).map(|k| BinSelector::Bin(Bin { ring, sector: (first_sector + k) % n })),
            );
        }
    }
    if out.len() == RINGS as usize && out.iter().all(|s| matches!(s, BinSelector::Ring(_))) {
        return vec![BinSelector::All];
    }
    out.sort();
    out.dedup();
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use cinedome_coverage::geometry::angle_between;
    use proptest::prelude::*;

    #[test]
    fn tiling_is_roughly_square_and_covers_the_dome() {
        assert_eq!(sectors(0), 3);
        assert_eq!(sectors(RINGS - 1), 72);
        let total: u32 = (0..RINGS).map(sectors).sum();
        assert!((700..1000).contains(&total), "{total} bins");
        assert_eq!(bin_of(&Vec3::z()), Bin { ring: 0, sector: 0 });
        assert_eq!(bin_of(&Vec3::new(1.0, -1e-9, -0.01)).ring, RINGS - 1);
        assert_eq!(bin_of(&Vec3::new(0.0, -1.0, 0.0)).sector, 54);
    }

    #[test]
    fn small_caps_select_few_bins_and_big_caps_everything() {
        let u = Spherical { polar: 1.0, azimuth: 0.5 }.unit();
        let few = cap_selectors(&u, 0.1);
        assert!(few.len() < 30 && few.iter().all(|s| matches!(s, BinSelector::Bin(_))), "{few:?}");
        assert_eq!(cap_selectors(&u, 2.0), vec![BinSelector::All]);
        let near_pole = cap_selectors(&Spherical { polar: 0.05, azimuth: 0.0 }.unit(), 0.1);
        assert!(near_pole.contains(&BinSelector::Ring(0)), "{near_pole:?}");
    }

    proptest! {
        #[test]
        fn every_direction_in_the_cap_is_covered(
            tc in 0.0..FRAC_PI_2, ac in -PI..PI, rho in 0.0..1.2,
            tp in 0.0..1.0_f64, ap in -PI..PI, frac in 0.0..1.0_f64,
        ) {
            let c = Spherical { polar: tc, azimuth: ac }.unit();
            // A point at angle frac·rho from the centre in a random direction.
            let q0 = Spherical { polar: tp * 2.0 + 0.1, azimuth: ap }.unit();
            let axis = c.cross(&q0);
            prop_assume!(axis.norm() > 1e-6);
            let axis = axis.normalize();
            let ang: f64 = frac * rho;
            let q = c * ang.cos() + axis.cross(&c) * ang.sin();
            prop_assume!(q.z >= 0.0);
            prop_assert!(angle_between(&c, &q) <= rho + 1e-9);
            let sel = cap_selectors(&c, rho);
            let bin = bin_of(&q);
            prop_assert!(sel.iter().any(|s| s.covers(bin)), "bin {:?} not in {:?}", bin, sel);
        }
    }
}
