//! The cell clipped in the gnomonic chart of its site: the fast path of [`super`].
//!
//! The central (gnomonic) projection onto the tangent plane at the site u maps great
//! circles to straight lines. With q ∝ u + x e₁ + y e₂, a bisector's half-space ⟨q, n⟩ ≥ 0
//! is the half-plane a x + b y + c ≥ 0, (a, b, c) = (n·e₁, n·e₂, n·u), and the value
//! there is s·⟨q̂, n⟩ with s = ‖u + x e₁ + y e₂‖ = √(1 + x² + y²). So the clip of
//! [`GeodesicCell::clip`] becomes a planar one: the same classification (s·`PLANE_EPS`),
//! the same rules for vertices on a bisector, but no normalization, no square root per
//! test and no trigonometry; a vertex goes back to the sphere once, at the end, as
//! (u + x e₁ + y e₂)/s.
//!
//! The chart covers only the open hemisphere around u, so the clip starts from a square
//! whose sides lie 50.2° and corners 59.5° from u: any two of its points are under 120°
//! apart, so every
//! arc is a unique minor arc ([`super::MAX_ARC`]). A cell that still touches that square
//! at the end reaches beyond it (few agents): the caller clips on the sphere instead.
//! So does a cell with more sides than the fixed-size buffers hold.

use super::{Boundary, COINCIDENT_EPS, CellNeighbour, GeodesicCell, MERGE_EPS, PLANE_EPS};
use crate::error::CoverageError;
use crate::geometry::Vec3;

/// Most vertices, and most clipping lines, the chart holds.
const CAP: usize = 40;
const _: () = assert!(CAP <= 64, "finish keeps the bounding lines in a u64");
/// Half the side of the starting square: its corners lie atan(1.2·√2) = 59.5° from u.
const HALF_SIDE: f64 = 1.2;
/// Edge labels: the starting square, the equator, then line k as `FIRST_LINE + k`.
const SQUARE: u8 = 0;
const EQUATOR: u8 = 1;
const FIRST_LINE: u8 = 2;

/// A vertex in the chart: (x, y), s = √(1 + x² + y²), and its chord² from the site,
/// ‖v − u‖² = 2(1 − 1/s) = 2(x² + y²)/(s(s + 1)).
#[derive(Clone, Copy)]
struct Vertex {
    x: f64,
    y: f64,
    s: f64,
    chord2: f64,
}

impl Vertex {
    fn at(x: f64, y: f64) -> Self {
        let r2 = x * x + y * y;
        let s = (1.0 + r2).sqrt();
        Vertex { x, y, s, chord2: 2.0 * r2 / (s * (s + 1.0)) }
    }
}

/// A polygon in the chart, as columns: edge k runs from vertex k to vertex k + 1 along
/// the line `edge[k]`.
#[derive(Clone, Copy)]
struct Polygon {
    x: [f64; CAP],
    y: [f64; CAP],
    s: [f64; CAP],
    chord2: [f64; CAP],
    edge: [u8; CAP],
    len: usize,
}

impl Polygon {
    const EMPTY: Polygon = Polygon {
        x: [0.0; CAP],
        y: [0.0; CAP],
        s: [0.0; CAP],
        chord2: [0.0; CAP],
        edge: [0; CAP],
        len: 0,
    };

    #[inline]
    fn vertex(&self, k: usize) -> Vertex {
        Vertex { x: self.x[k], y: self.y[k], s: self.s[k], chord2: self.chord2[k] }
    }

    /// Appends a vertex; false when full.
    #[inline]
    fn push(&mut self, v: Vertex, edge: u8) -> bool {
        if self.len == CAP {
            return false;
        }
        let k = self.len;
        (self.x[k], self.y[k], self.s[k], self.chord2[k], self.edge[k]) =
            (v.x, v.y, v.s, v.chord2, edge);
        self.len += 1;
        true
    }

    fn remove(&mut self, k: usize) {
        for i in k..self.len - 1 {
            let v = self.vertex(i + 1);
            (self.x[i], self.y[i], self.s[i], self.chord2[i], self.edge[i]) =
                (v.x, v.y, v.s, v.chord2, self.edge[i + 1]);
        }
        self.len -= 1;
    }
}

/// A bisector met while clipping (it may bound the cell or have been cut away since).
#[derive(Clone, Copy)]
struct Line {
    neighbour: CellNeighbour,
    /// Unit normal of the bisector, toward the site.
    normal: Vec3,
}

impl Line {
    const UNSET: Line = Line {
        neighbour: CellNeighbour { id: 0, unit: Vec3::new(0.0, 0.0, 0.0), chord: 0.0 },
        normal: Vec3::new(0.0, 0.0, 0.0),
    };
}

/// Why the chart cannot give the cell: clip on the sphere instead.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Unsupported {
    /// The cell reaches past the starting square.
    Large,
    /// More vertices or lines than the buffers hold.
    Full,
}

/// The clip of one cell in its site's gnomonic chart (see the module's doc).
#[derive(Clone)]
pub(crate) struct GnomonicClip {
    agent: u32,
    site: Vec3,
    e1: Vec3,
    e2: Vec3,
    /// The polygon, `polys[current]`, and the buffer the next clip writes into.
    polys: [Polygon; 2],
    current: usize,
    /// The bisectors met, in order: edge label `FIRST_LINE + k` is line k.
    lines: [Line; CAP],
    line_count: usize,
    /// Scratch: a clipping line's value at each vertex.
    values: [f64; CAP],
    full: bool,
}

thread_local! {
    /// One chart per thread, reused: it is a few kilobytes, not worth clearing per cell.
    static CHART: std::cell::RefCell<GnomonicClip> =
        std::cell::RefCell::new(GnomonicClip::new(0, Vec3::z()));
}

/// `f` on this thread's chart, reset to `site` first.
pub(crate) fn with_chart<R>(agent: u32, site: Vec3, f: impl FnOnce(&mut GnomonicClip) -> R) -> R {
    CHART.with_borrow_mut(|chart| {
        chart.reset(agent, site);
        f(chart)
    })
}

/// An orthonormal tangent basis (e₁, e₂) at a unit vector n with e₁ × e₂ = n, without
/// square roots (Duff et al. 2017, "Building an orthonormal basis, revisited").
fn tangent_basis(n: &Vec3) -> (Vec3, Vec3) {
    let sign = 1f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

impl GnomonicClip {
    pub(crate) fn new(agent: u32, site: Vec3) -> Self {
        let (e1, e2) = tangent_basis(&site);
        let mut clip = GnomonicClip {
            agent,
            site,
            e1,
            e2,
            polys: [Polygon::EMPTY; 2],
            current: 0,
            lines: [Line::UNSET; CAP],
            line_count: 0,
            values: [0.0; CAP],
            full: false,
        };
        clip.reset(agent, site);
        clip
    }

    /// The upper hemisphere seen from `site` (the starting square clipped by the
    /// equator), keeping the buffers.
    pub(crate) fn reset(&mut self, agent: u32, site: Vec3) {
        self.agent = agent;
        self.site = site;
        (self.e1, self.e2) = tangent_basis(&site);
        self.line_count = 0;
        self.full = false;
        let poly = &mut self.polys[self.current];
        poly.len = 0;
        for (x, y) in [(1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            poly.push(Vertex::at(x * HALF_SIDE, y * HALF_SIDE), SQUARE);
        }
        // the equator, ⟨q, z⟩ ≥ 0, at once: no candidate bounds a cell on that side. It
        // leaves a polygon, as the site is inside (or within 1e-9 of the equator).
        let (a, b, c) = (self.e1.z, self.e2.z, site.z);
        self.cut(a, b, c, 1.0, EQUATOR);
    }

    fn poly(&self) -> &Polygon {
        &self.polys[self.current]
    }

    /// max over the vertices of ‖v − u‖².
    fn largest_vertex_chord2(&self) -> f64 {
        let p = self.poly();
        p.chord2[..p.len].iter().fold(0.0, |m, &c| f64::max(m, c))
    }

    /// As [`GeodesicCell::cutting_chord`].
    pub(crate) fn cutting_chord(&self) -> f64 {
        super::cutting_chord_of(self.largest_vertex_chord2())
    }

    /// As [`GeodesicCell::clip`]: clip by the bisector with neighbour `id` at `unit`.
    pub(crate) fn clip(&mut self, id: u32, unit: Vec3) -> Result<bool, CoverageError> {
        let diff = self.site - unit;
        let chord = diff.norm();
        if chord < COINCIDENT_EPS {
            return Err(CoverageError::Coincident { a: self.agent, b: id });
        }
        if self.full || self.line_count == CAP - usize::from(FIRST_LINE) {
            self.full = true; // nothing more fits: the caller clips on the sphere instead
            return Ok(false);
        }
        // the unnormalized normal: most candidates do not cut, and need no division
        let (a, b, c) = (diff.dot(&self.e1), diff.dot(&self.e2), diff.dot(&self.site));
        let label = FIRST_LINE + self.line_count as u8;
        if !self.cut(a, b, c, chord, label) {
            return Ok(false);
        }
        if self.poly().len == 0 {
            return Err(CoverageError::Invalid(format!(
                "cell of agent {} vanished when clipped by agent {id}",
                self.agent
            )));
        }
        if self.poly().len < 3 {
            return Err(CoverageError::Invalid(format!(
                "cell of agent {} degenerated to {} vertices",
                self.agent,
                self.poly().len
            )));
        }
        let normal = diff / chord;
        self.lines[self.line_count] = Line { neighbour: CellNeighbour { id, unit, chord }, normal };
        self.line_count += 1;
        Ok(true)
    }

    /// Clip by the half-plane a x + b y + c ≥ 0 (the values of ⟨q, n⟩ for a normal n of
    /// length `n_norm`), labelling its new edge `label`; whether it cut. A vanished
    /// polygon (numerically degenerate input) is left empty.
    fn cut(&mut self, a: f64, b: f64, c: f64, n_norm: f64, label: u8) -> bool {
        let [first, second] = &mut self.polys;
        let (p, out) = if self.current == 0 { (&*first, second) } else { (&*second, first) };
        let eps = PLANE_EPS * n_norm;
        // the values, then the classification, in passes that vectorize
        let value = &mut self.values;
        for ((v, x), y) in value.iter_mut().zip(&p.x).zip(&p.y).take(p.len) {
            *v = a * x + b * y + c;
        }
        let outside = |k: usize| value[k] < -eps * p.s[k];
        if !(0..p.len).any(outside) {
            return false;
        }
        out.len = 0;
        let mut exited = false;
        for k in 0..p.len {
            let next = if k + 1 == p.len { 0 } else { k + 1 };
            let (da, db) = (value[k], value[next]);
            let crossing = || {
                let t = da / (da - db);
                Vertex::at(p.x[k] + t * (p.x[next] - p.x[k]), p.y[k] + t * (p.y[next] - p.y[k]))
            };
            let fits = match (outside(k), outside(next)) {
                (false, false) => out.push(p.vertex(k), p.edge[k]),
                (false, true) => {
                    exited = true;
                    if da > eps * p.s[k] {
                        out.push(p.vertex(k), p.edge[k]) && out.push(crossing(), label)
                    } else {
                        out.push(p.vertex(k), label) // on the line: the exit
                    }
                }
                (true, false) if db > eps * p.s[next] => out.push(crossing(), p.edge[k]),
                (true, _) => true,
            };
            if !fits {
                self.full = true;
                return true;
            }
        }
        self.current = 1 - self.current;
        if !exited {
            self.polys[self.current].len = 0; // every vertex outside while the site is inside
            return true;
        }
        self.merge_close_vertices();
        true
    }

    /// As [`GeodesicCell::merge_close_vertices`], in the chart.
    fn merge_close_vertices(&mut self) {
        let p = &mut self.polys[self.current];
        let mut k = 0;
        while p.len > 3 && k < p.len {
            let next = if k + 1 == p.len { 0 } else { k + 1 };
            let (dx, dy) = (p.x[k] - p.x[next], p.y[k] - p.y[next]);
            if dx * dx + dy * dy < MERGE_EPS * MERGE_EPS {
                p.remove(k);
            } else {
                k += 1;
            }
        }
    }

    /// The cell on the sphere, written into `cell` (its buffers kept), or why the chart
    /// cannot give it.
    pub(crate) fn finish(&self, cell: &mut GeodesicCell) -> Result<(), Unsupported> {
        let p = self.poly();
        if self.full {
            return Err(Unsupported::Full);
        }

        if p.edge[..p.len].contains(&SQUARE) {
            return Err(Unsupported::Large);
        }
        cell.agent = self.agent;
        cell.site = self.site;
        cell.vertices.clear();
        cell.boundaries.clear();
        cell.normals.clear();
        cell.neighbours.clear();
        // bit k: line k bounds the cell (CAP ≤ 64)
        let mut bounds = 0u64;
        for k in 0..p.len {
            let v = (self.site + self.e1 * p.x[k] + self.e2 * p.y[k]) / p.s[k];
            cell.vertices.push(v);
            match p.edge[k] {
                EQUATOR => {
                    cell.boundaries.push(Boundary::Equator);
                    cell.normals.push(Vec3::z());
                }
                label => {
                    let line = usize::from(label - FIRST_LINE);
                    bounds |= 1 << line;
                    let Line { neighbour, normal } = self.lines[line];
                    cell.boundaries.push(Boundary::Neighbour(neighbour.id));
                    cell.normals.push(normal);
                }
            }
        }
        // in the order they were met, as the sphere's clip keeps them
        for (k, line) in self.lines[..self.line_count].iter().enumerate() {
            if bounds & (1 << k) != 0 {
                cell.neighbours.push(line.neighbour);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::{CellArc, clip_nearest_first};
    use super::*;
    use crate::geometry::angle_between;

    #[test]
    fn the_tangent_basis_is_right_handed_and_orthonormal() {
        for n in [Vec3::z(), Vec3::x(), Vec3::new(0.3, -0.8, 0.2).normalize(), -Vec3::y()] {
            let (e1, e2) = tangent_basis(&n);
            assert!((e1.norm() - 1.0).abs() < 1e-15 && (e2.norm() - 1.0).abs() < 1e-15);
            assert!(e1.dot(&e2).abs() < 1e-15 && e1.dot(&n).abs() < 1e-15);
            assert!((e1.cross(&e2) - n).norm() < 1e-15, "{n:?}");
        }
    }

    /// The cell clipped on the sphere alone: the reference.
    fn on_the_sphere(site: Vec3, candidates: &[(u32, Vec3)]) -> GeodesicCell {
        let mut cell = GeodesicCell::hemisphere(0, site);
        clip_nearest_first(&mut cell, &site, candidates).unwrap();
        cell
    }

    fn in_the_chart(site: Vec3, candidates: &[(u32, Vec3)]) -> Result<GeodesicCell, Unsupported> {
        let mut cell = GeodesicCell::hemisphere(0, site);
        with_chart(0, site, |chart| {
            clip_nearest_first(chart, &site, candidates).unwrap();
            chart.finish(&mut cell)
        })?;
        Ok(cell)
    }

    /// `n` random sites on the upper hemisphere, site 0 first, the others as candidates
    /// sorted nearest it first.
    fn scene(n: usize, rnd: &mut impl FnMut() -> f64) -> (Vec3, Vec<(u32, Vec3)>) {
        let mut sites: Vec<Vec3> = (0..n)
            .map(|_| {
                let (z, az) = (rnd(), std::f64::consts::TAU * rnd());
                let r = (1.0 - z * z).sqrt();
                Vec3::new(r * az.cos(), r * az.sin(), z)
            })
            .collect();
        if rnd() < 0.2 {
            sites[0].z = 1e-3 * rnd(); // by the equator
            sites[0] = sites[0].normalize();
        }
        let site = sites[0];
        let mut others: Vec<(u32, Vec3)> =
            sites.iter().enumerate().skip(1).map(|(i, u)| (i as u32, *u)).collect();
        others.sort_by(|a, b| (a.1 - site).norm_squared().total_cmp(&(b.1 - site).norm_squared()));
        (site, others)
    }

    /// The arcs of a cell that start a new boundary (a split arc's pieces made one).
    fn corners(cell: &GeodesicCell) -> Vec<CellArc> {
        let arcs: Vec<CellArc> = cell.arcs().collect();
        let n = arcs.len();
        (0..n)
            .filter(|&k| arcs[(k + n - 1) % n].boundary != arcs[k].boundary)
            .map(|k| arcs[k])
            .collect()
    }

    #[test]
    fn the_chart_gives_the_spheres_cells() {
        let mut rnd = crate::testing::uniform(0x9e37_79b9_7f4a_7c15);
        for (n, least_in_chart) in [(6, 0), (30, 80), (300, 95), (3000, 95)] {
            let (mut in_chart, mut large, mut canonical) = (0, 0, 0);
            for _ in 0..100 {
                let (site, others) = scene(n, &mut rnd);
                let sphere = on_the_sphere(site, &others);
                let Ok(chart) = in_the_chart(site, &others) else {
                    // only a cell reaching past the square's sides (50.2°) falls back
                    let farthest = sphere
                        .vertices()
                        .iter()
                        .map(|v| angle_between(v, &site))
                        .fold(0.0, f64::max);
                    assert!(farthest > HALF_SIDE.atan(), "N = {n}: {farthest}");
                    large += 1;
                    continue;
                };
                in_chart += 1;
                assert_eq!(chart.neighbours(), sphere.neighbours(), "N = {n}");
                // the sphere's clip may have split an arc over 120° that later cuts
                // shortened: its pieces are one arc of the chart's polygon
                let arcs_s = corners(&sphere);
                let arcs_c: Vec<CellArc> = chart.arcs().collect();
                assert_eq!(arcs_c.len(), arcs_s.len(), "N = {n}");
                assert!(arcs_c.windows(2).all(|w| w[0].boundary != w[1].boundary));
                // the same polygon, maybe from another first vertex
                let shift = (0..arcs_c.len())
                    .min_by(|&a, &b| {
                        let d = |k: usize| (arcs_c[k].start - arcs_s[0].start).norm();
                        d(a).total_cmp(&d(b))
                    })
                    .unwrap();
                for (k, s) in arcs_s.iter().enumerate() {
                    let c = &arcs_c[(k + shift) % arcs_c.len()];
                    assert!((c.start - s.start).norm() < 1e-13, "N = {n}: vertex {k}");
                    assert_eq!(c.boundary, s.boundary, "N = {n}: arc {k}");
                    assert!((c.inward_normal - s.inward_normal).norm() < 1e-15);
                }
                assert!((chart.solid_angle() - sphere.solid_angle()).abs() < 1e-13);
                // and in canonical form the same bits, where every arc is its own bisector's
                let distinct = |c: &GeodesicCell| {
                    let b: Vec<CellArc> = c.arcs().collect();
                    (1..b.len()).all(|k| b[..k].iter().all(|a| a.boundary != b[k].boundary))
                };
                if distinct(&chart) && distinct(&sphere) {
                    let (mut chart, mut sphere) = (chart.clone(), sphere.clone());
                    chart.canonicalize();
                    sphere.canonicalize();
                    assert_eq!(chart, sphere, "N = {n}");
                    canonical += 1;
                }
            }
            assert!(in_chart >= least_in_chart, "N = {n}: {in_chart} of 100 in the chart");
            // (the sphere's pieces of one bisector are the rest: most of N = 6's cells)
            assert!(n == 6 || 2 * canonical >= in_chart, "N = {n}: {canonical} compared");
            if n == 6 {
                assert!(large > 0, "a few agents' cells reach past the square");
            }
        }
    }

    #[test]
    fn a_cell_with_more_sides_than_the_chart_holds_is_clipped_on_the_sphere() {
        // the pole ringed by 60 agents: a 60-gon
        let ring: Vec<(u32, Vec3)> = (0..60)
            .map(|k| {
                let az = k as f64 * std::f64::consts::TAU / 60.0;
                (k + 1, Vec3::new(0.2 * az.cos(), 0.2 * az.sin(), 1.0).normalize())
            })
            .collect();
        let mut units = ring.clone();
        let cell = GeodesicCell::from_units(0, Vec3::z(), &mut units).unwrap(); // sorts `units`
        assert_eq!(in_the_chart(Vec3::z(), &units).err(), Some(Unsupported::Full));
        let mut sphere = on_the_sphere(Vec3::z(), &units);
        sphere.canonicalize();
        assert!(cell == sphere, "the sphere's clip gives the cell");
        assert_eq!(cell.neighbours().len(), 60);
    }
}
