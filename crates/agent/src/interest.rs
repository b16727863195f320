//! Which dome bins an agent listens to.
//!
//! Agent j can cut agent i's cell only if ∠(u_i, u_j) < 2 R_i, R_i being the cell's
//! security angle (largest angle from the site to a vertex). An agent therefore needs
//! the states published in the bins meeting the cap of angle 2 R_i + margin around its
//! direction, the margin covering how far agents move during a neighbour timeout. Before
//! it has a cell (R unknown) it listens to the whole dome. The cap is re-planned, with
//! hysteresis, only when the needed cap leaves the subscribed one or becomes much smaller.

use cinedome_coverage::geometry::{Vec3, angle_between};
use cinedome_wire::{BinSelector, cap_selectors};

/// The subscribed cap and its bins.
#[derive(Debug, Clone, PartialEq)]
pub struct Interest {
    centre: Option<Vec3>,
    radius: f64,
    selectors: Vec<BinSelector>,
}

impl Default for Interest {
    fn default() -> Self {
        Interest { centre: None, radius: std::f64::consts::PI, selectors: vec![BinSelector::All] }
    }
}

impl Interest {
    /// The bins currently wanted.
    pub fn selectors(&self) -> &[BinSelector] {
        &self.selectors
    }

    /// Subscribed cap radius (rad).
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Re-plan for an agent at unit direction `unit` needing a cap of `needed` radians.
    /// Returns true when the selectors changed. The new cap is `slack`× the needed one
    /// so that small motions do not re-plan.
    pub fn update(&mut self, unit: &Vec3, needed: f64, slack: f64) -> bool {
        let needed = if needed.is_finite() { needed.max(0.0) } else { std::f64::consts::PI };
        let contained = match self.centre {
            Some(c) => angle_between(&c, unit) + needed <= self.radius,
            None => false,
        };
        let too_big = self.radius > slack * slack * needed.max(1e-3);
        if contained && !too_big {
            return false;
        }
        let radius = (needed * slack).min(std::f64::consts::PI);
        let selectors = cap_selectors(unit, radius);
        self.centre = Some(*unit);
        self.radius = radius;
        if selectors == self.selectors {
            return false;
        }
        self.selectors = selectors;
        true
    }

    /// Back to listening to everything (e.g. after losing our own cell).
    pub fn reset(&mut self) -> bool {
        let changed = self.selectors != [BinSelector::All];
        *self = Interest::default();
        changed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cinedome_coverage::geometry::Spherical;

    #[test]
    fn hysteresis_avoids_replanning_for_small_moves() {
        let mut i = Interest::default();
        assert_eq!(i.selectors(), &[BinSelector::All]);
        let u = Spherical { polar: 1.0, azimuth: 0.3 }.unit();
        assert!(i.update(&u, 0.15, 1.5));
        assert!(i.selectors().len() > 1);
        let nudged = Spherical { polar: 1.01, azimuth: 0.31 }.unit();
        assert!(!i.update(&nudged, 0.15, 1.5), "a 0.01 rad move stays inside the cap");
        let far = Spherical { polar: 0.5, azimuth: 2.0 }.unit();
        assert!(i.update(&far, 0.15, 1.5));
        assert!(i.update(&far, 2.0, 1.5));
        assert_eq!(i.selectors(), &[BinSelector::All]);
    }
}
