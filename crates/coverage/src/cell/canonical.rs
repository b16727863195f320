//! One form of a cell whichever way it was built, and the cell rebuilt from its last
//! neighbour cycle.
//!
//! A cell is a set (eq 2); the lists that describe it are not unique: its first vertex,
//! the order of its neighbours and the last bits of its vertices depend on how it was
//! clipped (the chart's or the sphere's arithmetic, the candidates' order). The
//! canonical form fixes all three: the boundary of least key first (a neighbour's id,
//! the equator last), the neighbours in boundary order, and each vertex from the two
//! bisectors it lies on, ±(n_k−1 × n_k)/‖n_k−1 × n_k‖. Every path of the library ends
//! with it, so a cell has the same bits from the grid, from its kept sites, from an
//! agent's own candidates ([`GeodesicCell::build`]) or from its last cycle.
//!
//! The last cycle ([`GeodesicCell::follow`]): from one step to the next the sites move
//! little and a cell keeps its neighbours. Its vertices then follow from their two
//! bisectors at the new positions, and the polygon is the cell if every vertex lies
//! strictly inside the other bisectors of the cycle (each arc keeps a positive length),
//! and no other site within the cell's cutting chord cuts it — the candidates that the
//! clip would have had to try, from the kept sites that hold every site within that
//! chord. Each test takes a margin far above the clip's tolerances ([`FOLLOW_MARGIN`],
//! [`FOLLOW_EDGE`]), so that the clip of the same sites has the same cycle, and the
//! canonical form the same bits. A cell that fails any test is clipped as before.

use super::{Boundary, COINCIDENT_EPS, CellNeighbour, GeodesicCell, cutting_chord_of};
use crate::geometry::Vec3;

/// Most arcs of a cell that [`GeodesicCell::follow`] rebuilds (its lists on the stack).
const FOLLOW_MAX: usize = 16;
/// Least distance (unit sphere) from a vertex to a bisector or to the equator that it
/// does not lie on, and from a vertex to a site's bisector that does not cut the cell,
/// for [`GeodesicCell::follow`]: 10⁴ times the clip's classification tolerance.
const FOLLOW_MARGIN: f64 = 1e-10;
/// Least arc chord (unit sphere) [`GeodesicCell::follow`] keeps: 10⁴ times the clip's
/// merging distance.
const FOLLOW_EDGE: f64 = 1e-8;
/// Largest angle from the site to a vertex that [`GeodesicCell::follow`] takes (45°, as
/// its cosine): every such cell is clipped in its chart (square sides at 50.2°).
const FOLLOW_MIN_COS: f64 = std::f64::consts::FRAC_1_SQRT_2;
/// Least ‖n_k−1 × n_k‖² of two bisectors whose crossing is a canonical vertex.
const CROSSING_MIN2: f64 = 1e-12;

/// The vertex where the great circles of unit normals `a` and `b` cross, on the side
/// of `near`; `None` when they are too close to parallel for it to be well defined.
#[inline]
fn crossing(a: &Vec3, b: &Vec3, near: &Vec3) -> Option<Vec3> {
    let c = a.cross(b);
    let c2 = c.norm_squared();
    if c2.is_nan() || c2 <= CROSSING_MIN2 {
        return None;
    }
    let v = c / c2.sqrt();
    Some(if v.dot(near) < 0.0 { -v } else { v })
}

/// The order of a boundary in the canonical form: neighbours by id, the equator last.
fn key(b: &Boundary) -> u64 {
    match b {
        Boundary::Neighbour(id) => u64::from(*id),
        Boundary::Equator => u64::MAX,
    }
}

impl GeodesicCell {
    /// The canonical form (see the module docs). A boundary of least key that appears
    /// twice (never in a cell of more than a few agents) leaves the first vertex as it
    /// is; a vertex between two nearly parallel bisectors keeps the clip's value.
    pub(crate) fn canonicalize(&mut self) {
        let n = self.vertices.len();
        if n == 0 {
            return;
        }
        let least = (0..n).min_by_key(|&k| key(&self.boundaries[k])).unwrap_or(0);
        let once = self.boundaries.iter().filter(|b| **b == self.boundaries[least]).count() == 1;
        if once && least != 0 {
            self.vertices.rotate_left(least);
            self.boundaries.rotate_left(least);
            self.normals.rotate_left(least);
        }
        for k in 0..n {
            let before = &self.normals[(k + n - 1) % n];
            if let Some(v) = crossing(before, &self.normals[k], &self.vertices[k]) {
                self.vertices[k] = v;
            }
        }
        // the neighbours in boundary order (each once)
        let mut k = 0;
        for b in &self.boundaries {
            let Boundary::Neighbour(id) = *b else { continue };
            if let Some(at) = self.neighbours[k..].iter().position(|nb| nb.id == id) {
                self.neighbours.swap(k, k + at);
                k += 1;
            }
        }
    }

    /// Rebuilds the cell, canonical, at the sites' new unit directions `units` from its
    /// own neighbour cycle (see the module docs), if that still gives the cell: `kept`
    /// must hold every site within chord `certain` of the cell's site. `false` leaves
    /// the cell as it was, for the clip.
    pub(crate) fn follow(&mut self, units: &[Vec3], kept: &[u32], certain: f64) -> bool {
        let n = self.boundaries.len();
        let Some(&u) = units.get(self.agent as usize) else { return false };
        if !(3..=FOLLOW_MAX).contains(&n) {
            return false;
        }
        let distinct = (1..n).all(|k| !self.boundaries[..k].contains(&self.boundaries[k]));
        if !distinct {
            return false;
        }
        let mut normals = [Vec3::zeros(); FOLLOW_MAX];
        let mut chords = [0.0; FOLLOW_MAX];
        let mut equator = false;
        for k in 0..n {
            match self.boundaries[k] {
                Boundary::Neighbour(j) => {
                    let Some(uj) = units.get(j as usize) else { return false };
                    let diff = u - uj;
                    let chord = diff.norm();
                    if chord.is_nan() || chord < COINCIDENT_EPS {
                        return false; // the clip reports it
                    }
                    (normals[k], chords[k]) = (diff / chord, chord);
                }
                Boundary::Equator => (normals[k], equator) = (Vec3::z(), true),
            }
        }
        let mut vertices = [Vec3::zeros(); FOLLOW_MAX];
        for k in 0..n {
            let before = &normals[(k + n - 1) % n];
            let Some(v) = crossing(before, &normals[k], &self.vertices[k]) else { return false };
            vertices[k] = v;
        }
        let mut far2 = 0.0f64;
        for k in 0..n {
            let v = &vertices[k];
            let edge = vertices[(k + 1) % n] - v;
            if !(v.dot(&u) > FOLLOW_MIN_COS && edge.norm_squared() > FOLLOW_EDGE * FOLLOW_EDGE) {
                return false;
            }
            if !equator && (v.z.is_nan() || v.z <= FOLLOW_MARGIN) {
                return false;
            }
            let before = (k + n - 1) % n;
            let inside = |m: usize| m == k || m == before || normals[m].dot(v) > FOLLOW_MARGIN;
            if !(0..n).all(inside) {
                return false;
            }
            far2 = far2.max((v - u).norm_squared());
        }
        let cutting = cutting_chord_of(far2);
        if cutting.is_nan() || cutting >= certain {
            return false;
        }
        let bounds = |m: u32| self.boundaries[..n].contains(&Boundary::Neighbour(m));
        for &m in kept {
            let Some(um) = units.get(m as usize) else { return false };
            let diff = u - um;
            let chord2 = diff.norm_squared();
            if chord2 > cutting * cutting || m == self.agent || bounds(m) {
                continue;
            }
            let margin = FOLLOW_MARGIN * chord2.sqrt();
            if !vertices[..n].iter().all(|v| diff.dot(v) > margin) {
                return false; // it cuts the cell, or nearly: the clip decides
            }
        }
        self.site = u;
        self.vertices.clear();
        self.vertices.extend_from_slice(&vertices[..n]);
        self.normals.clear();
        self.normals.extend_from_slice(&normals[..n]);
        self.neighbours.clear();
        for (b, &chord) in self.boundaries.iter().zip(&chords[..n]) {
            if let Boundary::Neighbour(id) = *b {
                self.neighbours.push(CellNeighbour { id, unit: units[id as usize], chord });
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hexagonal patch around the pole: the site (id 0), six neighbours and a second
    /// ring of six, as unit vectors indexed by id.
    fn patch() -> Vec<Vec3> {
        let at = |polar: f64, azimuth: f64| {
            Vec3::new(polar.sin() * azimuth.cos(), polar.sin() * azimuth.sin(), polar.cos())
        };
        let mut units = vec![at(0.0, 0.0)];
        units.extend((0..6).map(|k| at(0.1, f64::from(k) * std::f64::consts::FRAC_PI_3)));
        units.extend((0..6).map(|k| at(0.2, (f64::from(k) + 0.5) * std::f64::consts::FRAC_PI_3)));
        units
    }

    fn cell_of(units: &[Vec3]) -> GeodesicCell {
        let mut candidates: Vec<(u32, Vec3)> =
            units.iter().enumerate().skip(1).map(|(j, u)| (j as u32, *u)).collect();
        GeodesicCell::from_units(0, units[0], &mut candidates).unwrap_or_else(|e| panic!("{e}"))
    }

    fn all(units: &[Vec3]) -> Vec<u32> {
        (1..units.len() as u32).collect()
    }

    #[test]
    fn the_canonical_form_is_a_fixed_point_and_starts_at_the_least_id() {
        let cell = cell_of(&patch());
        let ids: Vec<u32> = cell.neighbours().iter().map(|nb| nb.id).collect();
        assert_eq!(ids, [1, 2, 3, 4, 5, 6]);
        let mut again = cell.clone();
        again.canonicalize();
        assert_eq!(again, cell);
    }

    #[test]
    fn a_cell_follows_a_small_motion_to_the_clips_bits() {
        let mut units = patch();
        let mut cell = cell_of(&units);
        // everything moves a little, but no neighbour changes
        for (k, u) in units.iter_mut().enumerate() {
            let k = k as f64;
            *u = (*u + Vec3::new(1e-3 * k.sin(), 1e-3 * k.cos(), 0.0)).normalize();
        }
        assert!(cell.follow(&units, &all(&units), 2.0));
        assert_eq!(cell, cell_of(&units));
    }

    #[test]
    fn a_cell_does_not_follow_where_its_cycle_no_longer_holds() {
        let units = patch();
        let cell = cell_of(&units);
        // a second-ring site moved next to the site cuts the cell
        let mut closer = units.clone();
        closer[7] = (units[0] + units[7] * 0.2).normalize();
        let mut c = cell.clone();
        assert!(!c.follow(&closer, &all(&closer), 2.0));
        assert_eq!(c, cell, "a refused follow leaves the cell as it was");
        // a neighbour moved away (polar 0.1 → 0.3) leaves an arc of negative length
        let mut away = units.clone();
        away[1] = Vec3::new(0.3f64.sin(), 0.0, 0.3f64.cos());
        assert!(cell_of(&away).neighbours().iter().all(|nb| nb.id != 1), "1 still bounds");
        assert!(!c.follow(&away, &all(&away), 2.0));
        // while a smaller move keeps the cycle, and follows to the clip's bits
        let mut less = units.clone();
        less[1] = Vec3::new(0.15f64.sin(), 0.0, 0.15f64.cos());
        let mut followed = cell.clone();
        assert!(followed.follow(&less, &all(&less), 2.0));
        assert_eq!(followed, cell_of(&less));
        // a kept list that is not certain out to the cutting chord
        assert!(!c.follow(&units, &all(&units), 0.05));
        // non-finite and missing sites
        let mut nan = units.clone();
        nan[3] = Vec3::new(f64::NAN, 0.0, 1.0);
        assert!(!c.follow(&nan, &all(&units), 2.0));
        nan[3] = units[3];
        nan[10] = Vec3::new(f64::NAN, 0.0, 1.0);
        assert!(!c.follow(&nan, &all(&units), 2.0), "a NaN kept site is the clip's to report");
        assert!(!c.follow(&units[..5], &all(&units), 2.0));
        assert_eq!(c, cell);
    }
}
