//! The geodesic Voronoi cell of one agent on the dome (eq 2), clipped to the upper
//! hemisphere.
//!
//! On a sphere the geodesic bisector of two sites is a great circle, so
//! V_i = S ∩ ⋂_j {q : ⟨q − o, u_i − u_j⟩ ≥ 0} ∩ {q : q_z ≥ o_z}
//! is a spherically convex polygon bounded by great-circle arcs. We build it by
//! Sutherland–Hodgman clipping on the unit sphere: start from the upper hemisphere
//! (four 90° arcs of the equator) and clip by each candidate's bisector half-space,
//! nearest candidates first. Every arc remembers what bounds it (a neighbour's bisector
//! or the equator); arcs are kept shorter than 120° so that each is a unique minor arc.
//!
//! The cell is complete once no other agent can cut it: an agent j cuts V_i only if
//! ∠(u_i, u_j) < 2·R_i where R_i is the largest angle from u_i to a vertex
//! ([`GeodesicCell::security_angle`]). The swarm path uses this to stop searching.
//!
//! Cells that fit in a square around their site in its gnomonic chart (every cell within
//! 50° of its site: every cell of a swarm of more than a few agents) are clipped in that
//! chart instead, where bisectors are straight lines (the `gnomonic` module); the
//! sphere's clip is the fallback for larger cells.

mod canonical;
mod gnomonic;

pub(crate) use gnomonic::{GnomonicClip, with_chart};
use serde::Serialize;

use crate::error::CoverageError;
use crate::geometry::{Hemisphere, Vec3, angle_between};

/// What bounds one arc of a cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub enum Boundary {
    /// The bisector with this neighbour (a Delaunay neighbour).
    Neighbour(u32),
    /// The dome's equator (z = o_z).
    Equator,
}

/// A neighbour of the cell: its id and unit direction u_j.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellNeighbour {
    pub id: u32,
    pub unit: Vec3,
    /// ‖u_i − u_j‖: the factor 1/‖u_{op_j} − u_{op_i}‖ of eqs 25–26.
    pub chord: f64,
}

/// One great-circle arc of the boundary, from `start` to `end` (unit vectors),
/// counter-clockwise around the cell seen from outside the sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellArc {
    pub start: Vec3,
    pub end: Vec3,
    pub boundary: Boundary,
    /// Unit normal of the arc's great-circle plane, pointing into the cell.
    pub inward_normal: Vec3,
}

impl CellArc {
    /// Angle subtended by the arc (radians, in (0, 2π/3]).
    pub fn angle(&self) -> f64 {
        angle_between(&self.start, &self.end)
    }
}

/// The geodesic Voronoi cell of one agent, on the unit sphere of the dome.
#[derive(Debug, Clone, PartialEq)]
pub struct GeodesicCell {
    agent: u32,
    site: Vec3,
    vertices: Vec<Vec3>,
    boundaries: Vec<Boundary>,
    normals: Vec<Vec3>,
    neighbours: Vec<CellNeighbour>,
    /// Buffers the next clip writes into (no allocation per cut).
    spare: ClipSpare,
}

/// Initial capacity of a cell's vertex and neighbour lists.
const CAPACITY: usize = 12;

/// Scratch buffers of [`GeodesicCell::clip`]; not part of the cell's value.
#[derive(Default)]
struct ClipSpare(Vec<Vec3>, Vec<Boundary>, Vec<Vec3>);

impl Clone for ClipSpare {
    fn clone(&self) -> Self {
        ClipSpare::default()
    }
}

impl PartialEq for ClipSpare {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for ClipSpare {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ClipSpare")
    }
}

/// Longest arc kept (radians): longer new arcs get intermediate vertices.
const MAX_ARC: f64 = 2.0 * std::f64::consts::FRAC_PI_3;
/// Classification tolerance of a vertex against a clipping plane (unit sphere).
const PLANE_EPS: f64 = 1e-14;
/// Vertices closer than this (unit sphere) are merged.
const MERGE_EPS: f64 = 1e-12;
/// Sites closer than this (chord, unit sphere) are coincident.
pub(crate) const COINCIDENT_EPS: f64 = 1e-10;

impl GeodesicCell {
    /// The cell of `agent` at world position `position`, from candidate neighbours'
    /// world positions (from the agent's own point of view: its cell only).
    ///
    /// Candidates that do not bound the cell are ignored; candidates at the same id as
    /// the agent are skipped. Errors for non-finite input, the dome centre, positions
    /// below the equator and coincident agents.
    pub fn build(
        dome: &Hemisphere,
        agent: u32,
        position: &Vec3,
        candidates: &[(u32, Vec3)],
    ) -> Result<Self, CoverageError> {
        let site = dome.agent_direction(agent, position)?;
        let mut units = Vec::with_capacity(candidates.len());
        for (id, x) in candidates {
            if *id == agent {
                continue;
            }
            units.push((*id, dome.agent_direction(*id, x)?));
        }
        Self::from_units(agent, site, &mut units)
    }

    /// The cell from unit directions; sorts `candidates` nearest first.
    pub(crate) fn from_units(
        agent: u32,
        site: Vec3,
        candidates: &mut [(u32, Vec3)],
    ) -> Result<Self, CoverageError> {
        candidates
            .sort_by(|a, b| (a.1 - site).norm_squared().total_cmp(&(b.1 - site).norm_squared()));
        let mut cell = Self::hemisphere(agent, site);
        let in_chart = with_chart(agent, site, |chart| {
            clip_nearest_first(chart, &site, candidates).is_ok() && chart.finish(&mut cell).is_ok()
        });
        if !in_chart {
            // a large cell, or an error, which the sphere's clip reports in its own terms
            clip_nearest_first(&mut cell, &site, candidates)?;
        }
        cell.canonicalize();
        Ok(cell)
    }

    /// The whole upper hemisphere as the cell of `site` (no neighbours yet).
    pub(crate) fn hemisphere(agent: u32, site: Vec3) -> Self {
        // room for the usual 5–8 sides and a few more, so that clipping rarely reallocates
        let mut cell = GeodesicCell {
            agent,
            site,
            vertices: Vec::with_capacity(CAPACITY),
            boundaries: Vec::with_capacity(CAPACITY),
            normals: Vec::with_capacity(CAPACITY),
            neighbours: Vec::with_capacity(CAPACITY),
            // the sphere's clip only (large cells): allocated on first use
            spare: ClipSpare::default(),
        };
        cell.reset(agent, site);
        cell
    }

    /// Back to the whole hemisphere of another site, keeping the allocations (the
    /// swarm path rebuilds every cell in place each step).
    pub(crate) fn reset(&mut self, agent: u32, site: Vec3) {
        self.agent = agent;
        self.site = site;
        self.vertices.clear();
        self.vertices.extend([Vec3::x(), Vec3::y(), -Vec3::x(), -Vec3::y()]);
        self.boundaries.clear();
        self.boundaries.extend([Boundary::Equator; 4]);
        self.normals.clear();
        self.normals.extend([Vec3::z(); 4]);
        self.neighbours.clear();
    }

    /// Asks the cache for the cell's lists, which its next rebuild writes: each is its
    /// own allocation, which the hardware's prefetchers cannot follow. The first three
    /// lines of each (a hexagon's vertices span three 64-byte lines).
    pub(crate) fn prefetch(&self) {
        use crate::simd::prefetch_lines;
        prefetch_lines(&self.vertices, 3);
        prefetch_lines(&self.normals, 3);
        prefetch_lines(&self.neighbours, 3);
        prefetch_lines(&self.boundaries, 1);
    }

    /// The chord ‖u_i − u_j‖ beyond which no agent j can cut the cell: that of 2R_i.
    pub(crate) fn cutting_chord(&self) -> f64 {
        cutting_chord_of(self.largest_vertex_chord2())
    }

    /// max_v ‖v − u_i‖² over the vertices: the chord of R_i, squared.
    fn largest_vertex_chord2(&self) -> f64 {
        self.vertices.iter().map(|v| (v - self.site).norm_squared()).fold(0.0, f64::max)
    }

    /// Clip by the bisector half-space of neighbour `id` at unit direction `unit`;
    /// whether it cut the cell.
    pub(crate) fn clip(&mut self, id: u32, unit: Vec3) -> Result<bool, CoverageError> {
        let diff = self.site - unit;
        let chord = diff.norm();
        if chord < COINCIDENT_EPS {
            return Err(CoverageError::Coincident { a: self.agent, b: id });
        }
        let n = diff / chord;
        // Most candidates do not cut the cell: decide that without allocating.
        if self.vertices.iter().all(|v| n.dot(v) >= -PLANE_EPS) {
            return Ok(false);
        }
        let label = Boundary::Neighbour(id);
        let count = self.vertices.len();
        // the clipped polygon goes into the spare buffers, which are then swapped in
        let ClipSpare(mut verts, mut bounds, mut norms) = std::mem::take(&mut self.spare);
        verts.clear();
        bounds.clear();
        norms.clear();
        let mut exit_at = None;
        let mut d_next = n.dot(&self.vertices[0]);
        for k in 0..count {
            let next = (k + 1) % count;
            let (a, b) = (self.vertices[k], self.vertices[next]);
            let da = d_next;
            let db = n.dot(&b);
            d_next = db;
            let a_out = da < -PLANE_EPS;
            let b_out = db < -PLANE_EPS;
            match (a_out, b_out) {
                (false, false) => {
                    verts.push(a);
                    bounds.push(self.boundaries[k]);
                    norms.push(self.normals[k]);
                }
                (false, true) => {
                    if da > PLANE_EPS {
                        verts.push(a);
                        bounds.push(self.boundaries[k]);
                        norms.push(self.normals[k]);
                        verts.push(((b * da - a * db) / (da - db)).normalize());
                    } else {
                        verts.push(a); // a lies on the bisector: it is the exit point
                    }
                    exit_at = Some(verts.len() - 1);
                    bounds.push(label);
                    norms.push(n);
                }
                (true, false) => {
                    if db > PLANE_EPS {
                        verts.push(((b * da - a * db) / (da - db)).normalize());
                        bounds.push(self.boundaries[k]);
                        norms.push(self.normals[k]);
                    }
                }
                (true, true) => {}
            }
        }
        let Some(exit) = exit_at else {
            // every vertex outside while the site is inside: numerically degenerate input
            return Err(CoverageError::Invalid(format!(
                "cell of agent {} vanished when clipped by agent {id}",
                self.agent
            )));
        };
        // Split a long new arc (e.g. a lune's 180° bisector arc) into minor arcs.
        let start = verts[exit];
        let end = verts[(exit + 1) % verts.len()];
        let (sin_sweep, cos_sweep) = (n.dot(&start.cross(&end)), start.dot(&end));
        // sweep > 120° ⟺ sin < 0 (past 180°) or cos < −1/2; atan2 only then
        if sin_sweep < 0.0 || cos_sweep < MAX_ARC.cos() {
            let mut sweep = sin_sweep.atan2(cos_sweep);
            if sweep < 0.0 {
                sweep += std::f64::consts::TAU;
            }
            let pieces = (sweep / MAX_ARC).ceil() as usize;
            let side = n.cross(&start);
            for p in (1..pieces).rev() {
                let beta = sweep * p as f64 / pieces as f64;
                let v = (start * beta.cos() + side * beta.sin()).normalize();
                verts.insert(exit + 1, v);
                bounds.insert(exit + 1, label);
                norms.insert(exit + 1, n);
            }
        }
        let old_vertices = std::mem::replace(&mut self.vertices, verts);
        let old_boundaries = std::mem::replace(&mut self.boundaries, bounds);
        let old_normals = std::mem::replace(&mut self.normals, norms);
        self.spare = ClipSpare(old_vertices, old_boundaries, old_normals);
        self.merge_close_vertices();
        if self.vertices.len() < 3 {
            return Err(CoverageError::Invalid(format!(
                "cell of agent {} degenerated to {} vertices",
                self.agent,
                self.vertices.len()
            )));
        }
        self.neighbours.retain(|nb| self.boundaries.contains(&Boundary::Neighbour(nb.id)));
        if self.boundaries.contains(&label) {
            self.neighbours.push(CellNeighbour { id, unit, chord });
        }
        Ok(true)
    }

    /// Drop zero-length arcs (vertex k merged into k+1 keeps k+1's outgoing arc).
    fn merge_close_vertices(&mut self) {
        let mut k = 0;
        while self.vertices.len() > 3 && k < self.vertices.len() {
            let next = (k + 1) % self.vertices.len();
            // squared: no square root per vertex
            if (self.vertices[k] - self.vertices[next]).norm_squared() < MERGE_EPS * MERGE_EPS {
                self.vertices.remove(k);
                self.boundaries.remove(k);
                self.normals.remove(k);
            } else {
                k += 1;
            }
        }
    }

    /// The agent this cell belongs to.
    pub fn agent(&self) -> u32 {
        self.agent
    }

    /// The site u_i (unit direction of p_i).
    pub fn site(&self) -> &Vec3 {
        &self.site
    }

    /// Vertices (unit vectors), counter-clockwise seen from outside.
    pub fn vertices(&self) -> &[Vec3] {
        &self.vertices
    }

    /// The boundary arcs, in order.
    pub fn arcs(&self) -> impl ExactSizeIterator<Item = CellArc> + '_ {
        let n = self.vertices.len();
        (0..n).map(move |k| CellArc {
            start: self.vertices[k],
            end: self.vertices[(k + 1) % n],
            boundary: self.boundaries[k],
            inward_normal: self.normals[k],
        })
    }

    /// The ends of the arcs on neighbour `id`'s bisector, in the boundary's order (one,
    /// or the pieces of one): [`Self::arcs`] filtered, without building the others.
    pub(crate) fn neighbour_arcs(&self, id: u32) -> impl Iterator<Item = (&Vec3, &Vec3)> + '_ {
        let n = self.vertices.len();
        let on = Boundary::Neighbour(id);
        let ends = move |k: usize| (&self.vertices[k], &self.vertices[(k + 1) % n]);
        self.boundaries
            .iter()
            .enumerate()
            .filter(move |(_, b)| **b == on)
            .map(move |(k, _)| ends(k))
    }

    /// Delaunay neighbours: the agents whose bisectors bound the cell.
    pub fn neighbours(&self) -> &[CellNeighbour] {
        &self.neighbours
    }

    /// Ids of the Delaunay neighbours, ascending.
    pub fn neighbour_ids(&self) -> Vec<u32> {
        let mut ids: Vec<u32> = self.neighbours.iter().map(|n| n.id).collect();
        ids.sort_unstable();
        ids
    }

    /// Whether the equator bounds the cell.
    pub fn touches_equator(&self) -> bool {
        self.boundaries.contains(&Boundary::Equator)
    }

    /// Area on the unit sphere (steradians): the sum of the fan triangles from the site.
    pub fn solid_angle(&self) -> f64 {
        let n = self.vertices.len();
        let fan = |k: usize| (&self.vertices[k], &self.vertices[(k + 1) % n]);
        if self.largest_vertex_chord2() >= 2.0 {
            // R ≥ 90°: the half-angles may sum to π, which one argument cannot tell
            return (0..n).map(|k| triangle_solid_angle(&self.site, fan(k).0, fan(k).1)).sum();
        }
        // Σ_k 2 atan2(y_k, x_k) = 2 arg Π_k (x_k + i y_k): the fan's half-angles sum to
        // less than π within R < 90°, so one arctangent of the product gives the total.
        // Each factor is scaled by 1/4 (exactly), as |x_k + i y_k| ≤ 4.
        let (mut re, mut im) = (1.0, 0.0);
        for k in 0..n {
            let (x, y) = triangle_half_angle_terms(&self.site, fan(k).0, fan(k).1);
            (re, im) = (0.25 * (re * x - im * y), 0.25 * (re * y + im * x));
        }
        2.0 * crate::fastmath::angle_of(im, re)
    }

    /// Area on the dome (m²).
    pub fn area(&self, dome: &Hemisphere) -> f64 {
        self.solid_angle() * dome.radius * dome.radius
    }

    /// Largest angle from the site to a vertex: R_i. Agents farther than 2·R_i from the
    /// site cannot cut the cell.
    #[inline]
    pub fn security_angle(&self) -> f64 {
        2.0 * (0.5 * self.largest_vertex_chord2().sqrt()).min(1.0).asin()
    }

    /// The angle of the cell's longest boundary arc (radians).
    #[inline]
    pub(crate) fn longest_arc(&self) -> f64 {
        let n = self.vertices.len();
        let chord2 = (0..n)
            .map(|k| (self.vertices[k] - self.vertices[(k + 1) % n]).norm_squared())
            .fold(0.0, f64::max);
        2.0 * (0.5 * chord2.sqrt()).min(1.0).asin()
    }

    /// Whether a unit direction lies in the cell (closed, with a 1e-12 tolerance).
    pub fn contains(&self, u: &Vec3) -> bool {
        self.normals.iter().all(|n| n.dot(u) >= -1e-12)
    }

    /// Angle from a unit direction to the nearest point of the cell (0 inside).
    pub fn angular_distance_to(&self, u: &Vec3) -> f64 {
        if self.contains(u) {
            return 0.0;
        }
        self.arcs().map(|arc| angle_to_arc(u, &arc)).fold(f64::INFINITY, f64::min)
    }
}

/// The chord of 2R from the chord² c² of R: c = 2 sin(R/2) and 2 sin R = 2c·√(1 − c²/4)
/// (2 past 90°), with a margin for rounding.
fn cutting_chord_of(c2: f64) -> f64 {
    if c2 >= 2.0 { 2.0 } else { 2.0 * (c2 * (1.0 - 0.25 * c2)).sqrt() * (1.0 + 1e-9) }
}

/// A cell being clipped: on the sphere ([`GeodesicCell`]) or in a chart
/// ([`GnomonicClip`]).
pub(crate) trait Clip {
    /// Clip by the bisector with agent `id` at unit direction `unit`; whether it cut.
    fn clip(&mut self, id: u32, unit: Vec3) -> Result<bool, CoverageError>;
    /// The chord beyond which no agent can cut the cell.
    fn cutting_chord(&self) -> f64;
}

impl Clip for GeodesicCell {
    fn clip(&mut self, id: u32, unit: Vec3) -> Result<bool, CoverageError> {
        GeodesicCell::clip(self, id, unit)
    }
    fn cutting_chord(&self) -> f64 {
        GeodesicCell::cutting_chord(self)
    }
}

impl Clip for GnomonicClip {
    fn clip(&mut self, id: u32, unit: Vec3) -> Result<bool, CoverageError> {
        GnomonicClip::clip(self, id, unit)
    }
    fn cutting_chord(&self) -> f64 {
        GnomonicClip::cutting_chord(self)
    }
}

/// Clip by `candidates` (sorted nearest `site` first) until none left can cut.
fn clip_nearest_first(
    cell: &mut impl Clip,
    site: &Vec3,
    candidates: &[(u32, Vec3)],
) -> Result<(), CoverageError> {
    let mut reach2 = f64::INFINITY;
    for &(id, unit) in candidates {
        if (unit - site).norm_squared() > reach2 {
            break; // sorted: no farther candidate can cut the cell
        }
        if cell.clip(id, unit)? {
            reach2 = cell.cutting_chord().powi(2);
        }
    }
    Ok(())
}

/// Solid angle of the spherical triangle (a, b, c) of unit vectors, positive when
/// counter-clockwise (Van Oosterom–Strackee).
pub fn triangle_solid_angle(a: &Vec3, b: &Vec3, c: &Vec3) -> f64 {
    let (x, y) = triangle_half_angle_terms(a, b, c);
    // atan2 (the fast form for y ≥ 0, the library's otherwise)
    2.0 * crate::fastmath::angle_of(y, x)
}

/// (x, y) with half the solid angle of (a, b, c) = atan2(y, x): y = a·(b×c), computed as
/// a·((b−a)×(c−a)) for full relative accuracy on tiny triangles, x = 1 + a·b + b·c + c·a.
fn triangle_half_angle_terms(a: &Vec3, b: &Vec3, c: &Vec3) -> (f64, f64) {
    (1.0 + a.dot(b) + b.dot(c) + c.dot(a), a.dot(&(b - a).cross(&(c - a))))
}

/// Angle from u to the nearest point of a minor great-circle arc.
fn angle_to_arc(u: &Vec3, arc: &CellArc) -> f64 {
    let n = arc.inward_normal;
    let foot = u - n * n.dot(u);
    if foot.norm() > 1e-15 {
        let between = n.dot(&arc.start.cross(&foot)) >= 0.0 && n.dot(&foot.cross(&arc.end)) >= 0.0;
        if between {
            return n.dot(u).abs().atan2(foot.norm());
        }
    }
    angle_between(u, &arc.start).min(angle_between(u, &arc.end))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Spherical;
    use std::f64::consts::PI;

    fn dome() -> Hemisphere {
        Hemisphere::new(Vec3::new(0.5, -1.0, 2.0), 3.0).unwrap()
    }

    fn at(dome: &Hemisphere, polar: f64, azimuth: f64) -> Vec3 {
        dome.point_at(Spherical { polar, azimuth })
    }

    #[test]
    fn one_agent_owns_the_hemisphere() {
        let d = dome();
        let cell = GeodesicCell::build(&d, 0, &at(&d, 0.3, 1.0), &[]).unwrap();
        assert!((cell.area(&d) - 2.0 * PI * 9.0).abs() < 1e-12);
        assert!(cell.neighbours().is_empty());
        assert!(cell.touches_equator());
    }

    /// The solid angle by one argument of the fan's product is the sum of its
    /// triangles' (to rounding), from cells of a few agents (over 90°, the sum itself)
    /// to cells of 3,000.
    #[test]
    fn the_solid_angle_is_the_sum_of_the_fan_triangles() {
        let d = dome();
        let mut rnd = crate::testing::uniform(0x5bd1_e995_1234_5678);
        for n in [2usize, 5, 30, 300, 3000] {
            let xs: Vec<Vec3> =
                (0..n).map(|_| at(&d, 1.5 * rnd().sqrt(), std::f64::consts::TAU * rnd())).collect();
            for i in (0..n).step_by((n / 7).max(1)) {
                let others: Vec<(u32, Vec3)> =
                    (0..n).filter(|&j| j != i).map(|j| (j as u32, xs[j])).collect();
                let cell = GeodesicCell::build(&d, i as u32, &xs[i], &others).unwrap();
                let k = cell.vertices().len();
                let sum: f64 = (0..k)
                    .map(|m| {
                        let (a, b) = (&cell.vertices()[m], &cell.vertices()[(m + 1) % k]);
                        triangle_solid_angle(cell.site(), a, b)
                    })
                    .sum();
                let by_product = cell.solid_angle();
                assert!(
                    (by_product - sum).abs() <= 1e-14 * sum,
                    "N={n}: {by_product} against {sum}"
                );
            }
        }
    }

    #[test]
    fn two_agents_split_into_lunes() {
        let d = dome();
        let a = at(&d, PI / 4.0, 0.0);
        let b = at(&d, PI / 4.0, PI);
        let ca = GeodesicCell::build(&d, 0, &a, &[(1, b)]).unwrap();
        let cb = GeodesicCell::build(&d, 1, &b, &[(0, a)]).unwrap();
        assert!((ca.area(&d) - PI * 9.0).abs() < 1e-11, "{}", ca.area(&d));
        assert!((cb.area(&d) - PI * 9.0).abs() < 1e-11);
        assert_eq!(ca.neighbour_ids(), vec![1]);
        assert!(ca.arcs().all(|arc| arc.angle() <= MAX_ARC + 1e-12));
        assert!(ca.contains(ca.site()));
    }

    #[test]
    fn far_candidates_do_not_bound() {
        let d = dome();
        let p = at(&d, 0.2, 0.0);
        let cands = [(1, at(&d, 0.4, 0.0)), (2, at(&d, 1.4, 0.0)), (3, at(&d, 0.4, PI))];
        let cell = GeodesicCell::build(&d, 0, &p, &cands).unwrap();
        // agent 2 is hidden behind agent 1's bisector
        assert_eq!(cell.neighbour_ids(), vec![1, 3]);
    }

    #[test]
    fn coincident_and_invalid_inputs_are_errors() {
        let d = dome();
        let p = at(&d, 0.5, 0.5);
        assert!(matches!(
            GeodesicCell::build(&d, 0, &p, &[(7, p)]),
            Err(CoverageError::Coincident { a: 0, b: 7 })
        ));
        // the same direction at another distance from the centre is still coincident
        let farther = d.center + (p - d.center) * 2.0;
        assert!(GeodesicCell::build(&d, 0, &p, &[(7, farther)]).is_err());
        assert!(GeodesicCell::build(&d, 0, &d.center, &[]).is_err());
        let below = d.center + Vec3::new(1.0, 0.0, -0.1);
        assert!(matches!(
            GeodesicCell::build(&d, 0, &p, &[(3, below)]),
            Err(CoverageError::BelowEquator { agent: 3, .. })
        ));
        let nan = Vec3::new(f64::NAN, 0.0, 0.0);
        assert!(GeodesicCell::build(&d, 0, &nan, &[]).is_err());
        assert!(GeodesicCell::build(&d, 0, &p, &[(1, nan)]).is_err());
    }

    #[test]
    fn distance_to_cell() {
        let d = dome();
        let p = at(&d, 0.0, 0.0);
        let ring: Vec<(u32, Vec3)> =
            (0..6).map(|k| (k + 1, at(&d, 0.8, k as f64 * PI / 3.0))).collect();
        let cell = GeodesicCell::build(&d, 0, &p, &ring).unwrap();
        assert_eq!(cell.neighbour_ids(), vec![1, 2, 3, 4, 5, 6]);
        assert!(cell.angular_distance_to(&Vec3::z()).abs() < 1e-300);
        // straight toward neighbour 1: the bisector is at polar 0.4
        let toward = Spherical { polar: 1.0, azimuth: 0.0 }.unit();
        assert!((cell.angular_distance_to(&toward) - 0.6).abs() < 1e-12);
        assert!(cell.security_angle() > 0.4 && cell.security_angle() < 0.5);
    }
}
