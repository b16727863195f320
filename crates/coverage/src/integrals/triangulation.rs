//! A cell cut into the spherical triangles the area rules integrate over.

use crate::cell::GeodesicCell;
use crate::geometry::Vec3;

/// A cell's triangles are at most this long (radians): see [`cell_triangles`].
pub(super) const MAX_TRIANGLE_EDGE: f64 = 1.0;

/// A cell's triangles into `out`, for the quadrature (`reach`: its security angle): a
/// cell within ½ `MAX_TRIANGLE_EDGE` of its site is cut into the n − 2 triangles of its
/// n vertices ([`polygon_triangles`]); a wider one (small swarms) into the fan
/// (site, v_k, v_k+1), split until every edge is at most `MAX_TRIANGLE_EDGE`. Every
/// triangle lies in the cell, so its midpoint is within the security angle of the site.
///
/// The n − 2 triangles hold 2/3 of a hexagon's fan's nodes where they take the same
/// rule. They are wider (√3 R for a regular hexagon of circumradius R, against R), which
/// the a-priori model sees in their extents and meets with a higher rule where it must
/// (its envelope test covers triangles that do not hold the site). At N = 10,000 and
/// rel-tol 1e-8 the worst centroid error against a refined run grew from 1.8e-10 to
/// 8.3e-10 of the cell's size on scale-10000's density, and from 2.9e-10 to 9.6e-10 on
/// the paper's; the mean fell, from 1.0e-11 to 7.5e-12 and from 2.0e-11 to 7.7e-12.
pub(super) fn cell_triangles(
    cell: &GeodesicCell,
    reach: f64,
    ring: &mut Vec<u32>,
    out: &mut Vec<[Vec3; 3]>,
) {
    out.clear();
    if cut_by_vertices(cell, reach) {
        polygon_triangles(cell.vertices(), ring, out); // every edge is at most 2R: no split
        return;
    }
    let mut todo: Vec<[Vec3; 3]> = fan(cell).collect();
    while let Some(t) = todo.pop() {
        let longest = [(0, 1), (1, 2), (2, 0)]
            .iter()
            .map(|&(i, j)| crate::geometry::angle_between(&t[i], &t[j]))
            .fold(0.0, f64::max);
        if longest > MAX_TRIANGLE_EDGE {
            let [a, b, c] = t;
            let (ab, bc, ca) = ((a + b).normalize(), (b + c).normalize(), (c + a).normalize());
            todo.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        } else {
            out.push(t);
        }
    }
}

/// The fan (site, v_k, v_k+1) of a cell (security angle `reach`) that [`cell_triangles`]
/// cut into the n − 2 triangles of its vertices, into `out`; false (and `out` unchanged)
/// for a wider cell, whose triangles are a fan already.
pub(super) fn site_fan(cell: &GeodesicCell, reach: f64, out: &mut Vec<[Vec3; 3]>) -> bool {
    if !cut_by_vertices(cell, reach) {
        return false;
    }
    out.clear();
    out.extend(fan(cell));
    true
}

/// Whether [`cell_triangles`] cuts a cell of security angle `reach` into the n − 2
/// triangles of its vertices (else into its split fan).
fn cut_by_vertices(cell: &GeodesicCell, reach: f64) -> bool {
    reach <= 0.5 * MAX_TRIANGLE_EDGE && cell.vertices().len() >= 3
}

/// The fan (site, v_k, v_k+1) of a cell.
fn fan(cell: &GeodesicCell) -> impl Iterator<Item = [Vec3; 3]> + '_ {
    let (site, verts) = (*cell.site(), cell.vertices());
    (0..verts.len()).map(move |k| [site, verts[k], verts[(k + 1) % verts.len()]])
}

/// The n − 2 triangles of a convex polygon (n ≥ 3, counter-clockwise) into `out`, each
/// counter-clockwise: the ears (v_2k, v_2k+1, v_2k+2) around the ring, then the same over
/// the polygon of the vertices they keep, until one triangle (or none) is left. A
/// hexagon gives three ears and the triangle of every other vertex, not the slivers of
/// a fan from one vertex. `ring` is scratch.
fn polygon_triangles(verts: &[Vec3], ring: &mut Vec<u32>, out: &mut Vec<[Vec3; 3]>) {
    debug_assert!(verts.len() >= 3);
    ring.clear();
    ring.extend(0..verts.len() as u32);
    let at = |k: u32| verts[k as usize];
    loop {
        let m = ring.len();
        if m == 3 {
            out.push([at(ring[0]), at(ring[1]), at(ring[2])]);
            return;
        }
        // the kept vertices are written over the front of the ring: place k/2 is
        // never one that an ear still reads (k, k + 1, k + 2, or 0, which stays)
        let (mut kept, mut k) = (0, 0);
        while k + 2 <= m {
            out.push([at(ring[k]), at(ring[k + 1]), at(ring[(k + 2) % m])]);
            ring[kept] = ring[k];
            (kept, k) = (kept + 1, k + 2);
        }
        if k < m {
            ring[kept] = ring[k];
            kept += 1;
        }
        if kept < 3 {
            return; // the last ear closed the ring
        }
        ring.truncate(kept);
    }
}
