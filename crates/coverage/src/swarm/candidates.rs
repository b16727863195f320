//! Each cell's candidates, shell by shell: from the grid over every site (exact, whatever
//! the distribution), or from the sites the cell's last grid query found, while they
//! provably still hold every site that can cut the cell.
//!
//! # Kept candidates
//! A grid query that builds cell i also keeps every site within chord R of u_i, with R
//! [`KEPT_REACH`] times the cell's cutting chord. Let D be the sum, over the evaluations
//! since, of the largest displacement of any site (the evaluator's drift). A site that was
//! farther than R then is farther than R − 2D now (both ends moved by at most D), so the
//! kept list holds every site within R − 2D. The cell is clipped by the kept sites within
//! that radius, nearest first, as the grid's shells would clip it: when its cutting chord
//! ends within the radius, every site that can cut it was visited in the grid's order,
//! and the cell is the grid's, bit for bit. Otherwise the grid is asked, and the list
//! renewed.
//!
//! # The last cycle
//! Before any clip, a cell whose kept sites hold its whole cutting chord tries its last
//! neighbour cycle at the new positions ([`GeodesicCell::follow`]): the kept sites are
//! the only ones it has to rule out. Every path ends in the cell's canonical form, so
//! that all three give the grid's cell, bit for bit.

use crate::cell::{Clip, GeodesicCell, with_chart};
use crate::error::CoverageError;
use crate::geometry::Vec3;
use crate::grid::UnitGrid;

/// Most sites a cell keeps in place; a cell that finds more (a long cell at the
/// equator, whose cutting chord is long) keeps them in a list of its own.
const KEPT: usize = 30;
/// The kept reach R as a multiple of the cell's cutting chord: the slack R − chord lets
/// the list outlast the sites' motion for a few steps (a cell of scale-10000 keeps 17
/// sites on average, 8–24 mostly; 1.3 renewed lists ~2× as often, for no fewer
/// sites visited per step, since the first shell's radius does not depend on R).
const KEPT_REACH: f64 = 1.6;

/// What one cell remembers from one evaluation to the next.
#[derive(Debug, Clone)]
pub(super) struct CellMemory {
    /// The chord radius that covered the cell last time.
    radius: f64,
    /// R: the list held every site within this chord of the site when it was kept.
    reach: f64,
    /// The drift when the list was kept: it holds every site within
    /// R − 2·(drift − kept_at) now.
    kept_at: f64,
    len: u32,
    /// Where the last build found the cell.
    built: Built,
    kept: [u32; KEPT],
    /// The kept sites when there are more than [`KEPT`] (else empty).
    spill: Vec<u32>,
}

impl CellMemory {
    /// A cell that starts from chord radius `radius` and keeps nothing yet.
    pub(super) fn new(radius: f64) -> Self {
        CellMemory {
            radius,
            reach: f64::NEG_INFINITY,
            kept_at: 0.0,
            len: 0,
            built: Built::Grid,
            kept: [0; KEPT],
            spill: Vec::new(),
        }
    }

    /// The kept sites.
    fn sites(&self) -> &[u32] {
        if self.spill.is_empty() { &self.kept[..self.len as usize] } else { &self.spill }
    }

    /// Keeps `sites`, which hold every site within chord `reach` of the cell's site now,
    /// when the evaluator's drift is `drift`.
    fn keep(&mut self, sites: &[u32], reach: f64, drift: f64) {
        self.spill.clear();
        if sites.len() <= KEPT {
            self.kept[..sites.len()].copy_from_slice(sites);
            self.len = sites.len() as u32;
        } else {
            self.spill.extend_from_slice(sites);
        }
        (self.reach, self.kept_at) = (reach, drift);
    }

    /// The chord within which the kept sites hold every site now, at drift `drift`; a
    /// hair inside, for the rounding of the chords (relative) and of the drifts (on
    /// their own scale, which grows over a long run).
    fn certain(&self, drift: f64) -> f64 {
        let moved = 2.0 * (drift - self.kept_at);
        (self.reach - moved) * (1.0 - 1e-12) - 1e-15 - 8.0 * f64::EPSILON * drift
    }

    /// Where the last build found the cell.
    pub(super) fn built(&self) -> Built {
        self.built
    }
}

/// Where a build found the cell: each is the grid's cell, bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Built {
    /// The grid's shells.
    Grid,
    /// A clip by the kept sites.
    Kept,
    /// Its last neighbour cycle, at the sites' new positions
    /// ([`GeodesicCell::follow`]).
    Cycle,
}

/// Rebuilds `cell` as the cell of site `i` among `units`, growing the candidate radius
/// from 1.1× the one that covered it last time, from its kept sites when they hold
/// every site that can cut it and from `grid` (built on first use) otherwise.
/// `drift` bounds how far any site has moved in all (see the module docs).
pub(super) fn rebuild(
    grid: &std::sync::OnceLock<UnitGrid>,
    units: &[Vec3],
    drift: f64,
    i: usize,
    cell: &mut GeodesicCell,
    memory: &mut CellMemory,
) -> Result<(), CoverageError> {
    let start = memory.radius * 1.1;
    let certain = memory.certain(drift);
    if certain > 0.0 {
        // the last cycle first: no clip at all, when it still holds
        if cell.agent() == i as u32 && cell.follow(units, memory.sites(), certain) {
            memory.radius = cell.cutting_chord();
            memory.built = Built::Cycle;
            return Ok(());
        }
        let kept = Kept { sites: memory.sites(), limit: certain };
        if let Some(radius) =
            SHELL.with_borrow_mut(|shell| in_chart(&kept, units, i, start, cell, shell))
        {
            cell.canonicalize();
            memory.radius = radius;
            memory.built = Built::Kept;
            return Ok(());
        }
    }
    let grid = grid.get_or_init(|| UnitGrid::new(units));
    let radius = SHELL.with_borrow_mut(|shell| {
        let radius = from_grid(grid, units, i, start, cell, shell)?;
        // keep the sites within R: those of the shells visited, and the rest up to R
        let reach = (KEPT_REACH * radius).min(2.0);
        if reach > shell.outer {
            shell.found.clear();
            grid.shell(units, &units[i], shell.outer, reach, &mut shell.found);
            shell.sort();
            shell.keep_in_order();
        }
        memory.keep(&shell.kept, reach.max(shell.outer), drift);
        Ok::<_, CoverageError>(radius)
    })?;
    cell.canonicalize();
    memory.radius = radius;
    memory.built = Built::Grid;
    Ok(())
}

/// The cell of site `i` from the grid: in its chart, or on the sphere for a large cell
/// (or an error, which the sphere's clip reports in its own terms). Leaves in `shell` the
/// sites of every shell visited and the last shell's outer radius.
fn from_grid(
    grid: &UnitGrid,
    units: &[Vec3],
    i: usize,
    start: f64,
    cell: &mut GeodesicCell,
    shell: &mut Shell,
) -> Result<f64, CoverageError> {
    if let Some(radius) = in_chart(grid, units, i, start, cell, shell) {
        return Ok(radius);
    }
    cell.reset(i as u32, units[i]);
    let radius = grow_cell(grid, units, i, start, cell, shell)?;
    Ok(radius.unwrap_or(2.0)) // the grid always answers
}

/// The cell of site `i` clipped in its chart from `source`'s candidates, written into
/// `cell`; `None` when the chart cannot hold it, on any error, or when `source` cannot
/// tell (the caller asks the grid, on the sphere if need be).
fn in_chart(
    source: &impl Source,
    units: &[Vec3],
    i: usize,
    start: f64,
    cell: &mut GeodesicCell,
    shell: &mut Shell,
) -> Option<f64> {
    with_chart(i as u32, units[i], |chart| {
        let radius = grow_cell(source, units, i, start, chart, shell).ok()??;
        chart.finish(cell).is_ok().then_some(radius)
    })
}

thread_local! {
    /// Candidates of [`rebuild`], kept between cells.
    static SHELL: std::cell::RefCell<Shell> = std::cell::RefCell::default();
}

/// The candidates of one shell and their order, nearest first; and, for a grid query,
/// every site of the shells visited so far.
#[derive(Default)]
struct Shell {
    found: Vec<(u32, f64)>,
    /// Keys of [`Shell::sort`]: a candidate's chord² bits above its index.
    order: Vec<u128>,
    /// The sites of every shell visited (a grid query's, to keep).
    kept: Vec<u32>,
    /// The outer chord radius of the last shell visited.
    outer: f64,
}

impl Shell {
    /// Orders the candidates nearest first, ties by index: chords² are ≥ 0, so their bits
    /// order as their values do. The order does not depend on where the candidates came
    /// from (the grid's bins or a kept list), so neither do the cell's bits. The
    /// library's sort of plain integers runs without a branch per comparison (an
    /// insertion sort by `total_cmp` mispredicted most of its moves).
    fn sort(&mut self) {
        self.order.clear();
        self.order.extend(
            self.found.iter().map(|&(j, chord2)| (u128::from(chord2.to_bits()) << 32) | j as u128),
        );
        self.order.sort_unstable();
    }

    /// Notes the sorted candidates in [`Shell::kept`]: the shells are visited outward,
    /// so the kept sites are nearest first, and the next build's sort of them (the sites
    /// have moved little) has little to do.
    fn keep_in_order(&mut self) {
        self.kept.extend(self.order.iter().map(|&key| key as u32));
    }

    /// The candidates in the order of [`Shell::sort`], with their chords².
    fn nearest_first(&self) -> impl Iterator<Item = (u32, f64)> + '_ {
        self.order.iter().map(|&key| (key as u32, f64::from_bits((key >> 32) as u64)))
    }
}

/// Where a cell's candidates come from.
trait Source {
    /// Largest outer chord radius [`Source::shell`] answers for.
    fn limit(&self) -> f64;
    /// Every site with `inner < ‖u_j − u‖ ≤ outer` (`outer` ≤ the limit) into `out`, as
    /// (index, chord²).
    fn shell(&self, units: &[Vec3], u: &Vec3, inner: f64, outer: f64, out: &mut Vec<(u32, f64)>);
    /// Whether `shell` should note its sites in [`Shell::kept`].
    const KEEPS: bool;
}

impl Source for UnitGrid {
    fn limit(&self) -> f64 {
        2.0
    }
    fn shell(&self, units: &[Vec3], u: &Vec3, inner: f64, outer: f64, out: &mut Vec<(u32, f64)>) {
        UnitGrid::shell(self, units, u, inner, outer, out);
    }
    const KEEPS: bool = true;
}

/// A cell's kept sites, which hold every site within `limit` of it.
struct Kept<'a> {
    sites: &'a [u32],
    limit: f64,
}

impl Source for Kept<'_> {
    fn limit(&self) -> f64 {
        self.limit
    }
    fn shell(&self, units: &[Vec3], u: &Vec3, inner: f64, outer: f64, out: &mut Vec<(u32, f64)>) {
        // `grid::push_in_shell`'s test on the same chords², its loop written out: through
        // an iterator of (index, &unit) the cells took 2–3 % longer
        let (inner2, outer2) = (if inner < 0.0 { -1.0 } else { inner * inner }, outer * outer);
        let mut end = out.len();
        out.resize(end + self.sites.len(), (0, 0.0));
        for &j in self.sites {
            let d2 = (units[j as usize] - u).norm_squared();
            out[end] = (j, d2);
            end += usize::from(d2 > inner2 && d2 <= outer2);
        }
        out.truncate(end);
    }
    const KEEPS: bool = false;
}

/// Clips `cell` by `source`'s candidates in shells growing from chord radius `start`
/// until no site beyond can cut it; the radius that covered it, or `None` when that
/// is past what `source` can tell.
fn grow_cell<S: Source>(
    source: &S,
    units: &[Vec3],
    i: usize,
    start: f64,
    cell: &mut impl Clip,
    shell: &mut Shell,
) -> Result<Option<f64>, CoverageError> {
    let site = units[i];
    let limit = source.limit();
    let (mut inner, mut outer) = (-1.0, start.min(2.0).min(limit));
    if S::KEEPS {
        shell.kept.clear();
    }
    loop {
        shell.found.clear();
        source.shell(units, &site, inner, outer, &mut shell.found);
        shell.sort();
        if S::KEEPS {
            shell.keep_in_order();
            shell.outer = outer;
        }
        let mut needed = cell.cutting_chord();
        for (j, chord2) in shell.nearest_first() {
            if chord2 > needed * needed {
                break; // sorted: no farther candidate can cut the cell
            }
            if j as usize != i && cell.clip(j, units[j as usize])? {
                needed = cell.cutting_chord();
            }
        }
        if outer >= needed || outer >= 2.0 {
            return Ok(Some(needed));
        }
        if outer >= limit {
            return Ok(None);
        }
        inner = outer;
        outer = needed.max(outer * 1.5).min(2.0).min(limit);
    }
}

#[cfg(test)]
mod tests {
    use super::Built;
    use crate::density::{DensityField, Hotspot};
    use crate::geometry::{Hemisphere, Spherical, Vec3};
    use crate::integrals::Derivatives;
    use crate::quadrature::QuadratureConfig;
    use crate::swarm::SwarmEvaluator;

    fn dome() -> Hemisphere {
        Hemisphere::new(Vec3::zeros(), 8.0).unwrap_or_else(|e| panic!("{e}"))
    }

    /// A spiral of `n` agents, every third turned by `shift` (rad) in azimuth.
    fn spiral(n: usize, shift: f64) -> Vec<Vec3> {
        (0..n)
            .map(|k| {
                let z = 1.0 - 0.95 * (k as f64 + 0.5) / n as f64;
                let azimuth = k as f64 * 2.399_963_229_728_653 + shift * (k % 3) as f64;
                dome().point_at(Spherical { polar: z.acos(), azimuth })
            })
            .collect()
    }

    /// An evaluator that has built the cells of `xs` twice (the second time from the
    /// sites the first kept), and those cells.
    fn warmed(xs: &[Vec3]) -> (SwarmEvaluator, Vec<crate::cell::GeodesicCell>) {
        let mut warm = SwarmEvaluator::new(QuadratureConfig::default());
        let mut cells = warm.cells(&dome(), xs).unwrap_or_else(|e| panic!("{e}"));
        warm.cells_into(&dome(), xs, &mut cells).unwrap_or_else(|e| panic!("{e}"));
        (warm, cells)
    }

    /// The cells of a fresh evaluator (every cell from the grid).
    fn fresh_cells(xs: &[Vec3]) -> Vec<crate::cell::GeodesicCell> {
        SwarmEvaluator::new(QuadratureConfig::default())
            .cells(&dome(), xs)
            .unwrap_or_else(|e| panic!("{e}"))
    }

    /// Sites that move a little, step after step, keep most cells off the grid, and the
    /// cells are the grid's bit for bit; once their motion adds up past the kept reach,
    /// the cells ask the grid again, and are still the grid's.
    #[test]
    fn kept_sites_give_the_grids_cells_while_they_can() {
        let n = 600;
        let mut warm = SwarmEvaluator::new(QuadratureConfig::default());
        let mut cells = warm.cells(&dome(), &spiral(n, 0.0)).unwrap_or_else(|e| panic!("{e}"));
        let (mut kept, mut queried, mut followed) = (0, 0, 0);
        for step in 1..=40 {
            let xs = spiral(n, 1e-3 * step as f64);
            warm.cells_into(&dome(), &xs, &mut cells).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(cells, fresh_cells(&xs), "step {step}");
            let asked = warm.grid_queries();
            kept += n - asked;
            queried += asked;
            followed += warm.cycles_followed();
        }
        // the lists last for most steps, and are renewed as the motion outgrows them
        assert!(kept > 40 * n * 3 / 4, "{kept} cells from kept sites in 40 steps");
        // and most of those cells follow their last cycle, with no clip
        assert!(followed > kept * 3 / 4, "{followed} of {kept} cells followed their cycle");
        assert!(queried > n / 4, "{queried} grid queries in 40 steps");
    }

    /// One agent that jumps across the dome next to another (so that it cuts cells whose
    /// kept sites do not hold it) makes every cell ask the grid: the same cells as a
    /// fresh evaluation, before and after the jump.
    #[test]
    fn a_site_that_jumps_is_seen_by_every_cell() {
        let n = 300;
        let mut xs = spiral(n, 0.0);
        let (mut warm, mut cells) = warmed(&xs);
        assert!(warm.grid_queries() < n / 2, "{} cells asked the grid", warm.grid_queries());
        // no motion, no drift: not even rounded up to a subnormal number, whose
        // arithmetic in every cell's certificate is slow
        assert_eq!(warm.drift, 0.0);
        let beside = dome().point_at(Spherical { polar: 0.71, azimuth: 1.3 });
        xs[0] = beside;
        warm.cells_into(&dome(), &xs, &mut cells).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(cells, fresh_cells(&xs));
        assert_eq!(warm.grid_queries(), n);
        assert!(cells[0].neighbours().len() >= 3);
    }

    /// A site just beyond a cell's kept reach R that moves toward the cell while the cell's
    /// site moves toward it, each by δ (the chord between them shrinks by up to 2δ, so
    /// the drift δ must count twice), until it cuts the cell: the cell asks the grid and
    /// has it as a neighbour, as a fresh evaluation does. Counting the drift once would
    /// trust the kept sites within R − δ, which hold the cell's whole cutting chord but
    /// not that site.
    #[test]
    fn a_site_that_crosses_the_kept_reach_from_outside_is_seen() {
        let n = 300;
        let mut xs = spiral(n, 0.0);
        let (mut warm, mut cells) = warmed(&xs);
        let i = 150;
        let unit = |x: &Vec3| x.normalize();
        let (ui, memory) = (unit(&xs[i]), &warm.memory[i]);
        let needed = memory.radius;
        // the nearest site that the cell did not keep
        let k = (0..n)
            .filter(|j| !memory.sites().contains(&(*j as u32)))
            .min_by(|&a, &b| (unit(&xs[a]) - ui).norm().total_cmp(&(unit(&xs[b]) - ui).norm()))
            .unwrap_or_else(|| panic!("every site kept"));
        let uk = unit(&xs[k]);
        let chord = (uk - ui).norm();
        assert!(chord > memory.reach, "{chord} within the kept reach {}", memory.reach);
        // both move by δ along their chord, to half the cell's cutting chord apart
        let delta = 0.5 * (chord - 0.5 * needed);
        let toward = (uk - ui) / chord;
        xs[i] = dome().point(&(ui + toward * delta).normalize());
        xs[k] = dome().point(&(uk - toward * delta).normalize());
        warm.cells_into(&dome(), &xs, &mut cells).unwrap_or_else(|e| panic!("{e}"));
        let fresh = fresh_cells(&xs);
        assert!(fresh[i].neighbours().iter().any(|nb| nb.id == k as u32), "{k} does not cut");
        assert_eq!(warm.memory[i].built(), Built::Grid);
        assert_eq!(cells, fresh);
    }

    /// The site nearest to cutting a cell it does not bound moves just far enough to cut
    /// it (a Delaunay flip: the cell gains it, and two of its neighbours lose each other):
    /// the cells on both sides of the flip are clipped again, not followed, and every
    /// cell is the grid's; the cells away from the flip still follow their cycles.
    #[test]
    fn a_flip_is_clipped_not_followed() {
        let n = 300;
        let mut xs = spiral(n, 0.0);
        let (mut warm, mut cells) = warmed(&xs);
        assert!(warm.cycles_followed() > n / 2, "{} followed", warm.cycles_followed());
        let units: Vec<Vec3> = xs.iter().map(|x| x.normalize()).collect();
        // k at fraction t of the way to i (along the chord, back on the sphere)
        let toward =
            |i: usize, k: usize, t: f64| (units[k] + (units[i] - units[k]) * t).normalize();
        // by how much k's bisector with i passes inside cell i's farthest vertex
        let cut = |i: usize, k: usize, t: f64| {
            let uk = toward(i, k, t);
            cells[i].vertices().iter().map(|v| v.dot(&(uk - units[i]))).fold(f64::MIN, f64::max)
        };
        // the (cell, site) pair that needs the least motion to cut, among the kept sites
        let mut best: Option<(usize, usize, f64, f64)> = None;
        for (i, cell) in cells.iter().enumerate() {
            for &k in warm.memory[i].sites() {
                let k = k as usize;
                let bounds = cell.neighbours().iter().any(|nb| nb.id == k as u32);
                if k == i || bounds || cut(i, k, 0.5) <= 0.0 {
                    continue;
                }
                let (mut lo, mut hi) = (0.0, 0.5);
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    if cut(i, k, mid) > 0.0 { hi = mid } else { lo = mid }
                }
                let moved = (toward(i, k, hi) - units[k]).norm();
                if best.is_none_or(|b| moved < b.3) {
                    best = Some((i, k, hi, moved));
                }
            }
        }
        let (i, k, t, moved) = best.unwrap_or_else(|| panic!("no site can cut a cell"));
        assert!(moved < 0.02, "the nearest flip needs a move of {moved}");
        // past the flip by a clear margin
        let t = t + 0.2 * (0.5 - t).min(t.max(1e-3));
        // each cell's neighbour ids, as a set
        let ids = |c: &crate::cell::GeodesicCell| {
            let mut ids: Vec<u32> = c.neighbours().iter().map(|nb| nb.id).collect();
            ids.sort_unstable();
            ids
        };
        let before: Vec<Vec<u32>> = cells.iter().map(ids).collect();
        xs[k] = dome().point(&toward(i, k, t));
        warm.cells_into(&dome(), &xs, &mut cells).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(cells, fresh_cells(&xs));
        assert!(cells[i].neighbours().iter().any(|nb| nb.id == k as u32), "{k} does not cut {i}");
        let changed: Vec<usize> = (0..n).filter(|&j| ids(&cells[j]) != before[j]).collect();
        assert!(changed.len() >= 3, "the flip changed the neighbours of {changed:?}");
        for &j in &changed {
            assert_ne!(warm.memory[j].built(), Built::Cycle, "cell {j} followed its old cycle");
        }
        assert!(warm.cycles_followed() > n / 2, "{} followed", warm.cycles_followed());
    }

    /// Long cells at the equator (a swarm that stops 10° above it) keep more sites than
    /// fit in place, and take them from their own list: the grid's cells, without asking
    /// it.
    #[test]
    fn long_cells_keep_their_many_sites_apart() {
        let n = 2000;
        let xs: Vec<Vec3> = (0..n)
            .map(|k| {
                let z = 1.0 - (1.0 - 80f64.to_radians().cos()) * (k as f64 + 0.5) / n as f64;
                let azimuth = k as f64 * 2.399_963_229_728_653;
                dome().point_at(Spherical { polar: z.acos(), azimuth })
            })
            .collect();
        let (mut warm, mut cells) = warmed(&xs);
        let spilled = warm.memory.iter().filter(|m| !m.spill.is_empty()).count();
        assert!(spilled > 10, "{spilled} cells kept more than {} sites", super::KEPT);
        warm.cells_into(&dome(), &xs, &mut cells).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(warm.grid_queries(), 0);
        assert_eq!(cells, fresh_cells(&xs));
    }

    /// Kept sites serve the fused evaluation too: the same integrals as a fresh one.
    #[test]
    fn kept_sites_serve_the_fused_evaluation() {
        let density = DensityField {
            floor: 0.1,
            hotspots: vec![Hotspot::fixed(Spherical { polar: 0.6, azimuth: 0.3 }, 1.0, 5.0)],
        };
        let evaluate = |sw: &mut SwarmEvaluator, xs: &[Vec3]| {
            sw.evaluate(&dome(), xs, &density, 0.0, Derivatives::Full)
                .unwrap_or_else(|e| panic!("{e}"))
        };
        let mut warm = SwarmEvaluator::new(QuadratureConfig::default());
        let mut out = evaluate(&mut warm, &spiral(400, 0.0));
        let xs = spiral(400, 1e-4);
        warm.evaluate_into(&dome(), &xs, &density, 0.0, Derivatives::Full, &mut out)
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(warm.grid_queries() < 200, "{} cells asked the grid", warm.grid_queries());
        let fresh = evaluate(&mut SwarmEvaluator::new(QuadratureConfig::default()), &xs);
        assert_eq!(out.cells, fresh.cells);
        assert_eq!(out.integrals, fresh.integrals);
    }
}
