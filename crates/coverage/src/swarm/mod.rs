//! The whole swarm at once (the simulator's path): every cell, every integral, and the
//! velocities of every law, fast for 10,000+ agents.
//!
//! Candidates come from a uniform grid over the sites' unit vectors. Each cell starts
//! from the chord radius that sufficed last step (or ~2.5 mean spacings) and grows it in
//! shells until no uncovered agent can cut the cell (the security radius of
//! [`crate::cell`]): the result is exact, whatever the distribution. A cell keeps the
//! sites its grid query found, and takes its candidates from them while the sites have
//! moved too little for any other to reach it (see `candidates`): the same cell, without
//! the query; most often it need not clip at all, and follows its last neighbour cycle
//! to the sites' new positions. Cells and integrals are computed in parallel (rayon)
//! when the `parallel` feature is on.

mod candidates;

use candidates::{Built, CellMemory};

use crate::cell::GeodesicCell;
use crate::density::Density;
use crate::error::CoverageError;
use crate::geometry::{Hemisphere, Vec3, tangent_part};
use crate::grid::UnitGrid;
use crate::integrals::{CellIntegrals, Derivatives, integrate_frozen_into};
use crate::laws::{Gains, Law, compose, normal_term, tracking_term};
use crate::quadrature::QuadratureConfig;

/// Whole-swarm evaluation with a warm start across steps.
#[derive(Debug, Clone, Default)]
pub struct SwarmEvaluator {
    cfg: QuadratureConfig,
    /// Each agent's cell's radius and kept sites, from the last evaluation.
    memory: Vec<CellMemory>,
    /// The sites' unit vectors at the last evaluation.
    last_units: Vec<Vec3>,
    /// The sum over evaluations of the largest displacement of any site's unit vector
    /// (see `candidates`).
    drift: f64,
}

/// Cells and integrals of every agent (agent ids are indices).
#[derive(Debug, Clone, Default)]
pub struct SwarmEvaluation {
    pub cells: Vec<GeodesicCell>,
    pub integrals: Vec<CellIntegrals>,
}

fn par_map<T: Send, F: Fn(usize) -> T + Sync + Send>(n: usize, f: F) -> Vec<T> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        (0..n).into_par_iter().map(f).collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        (0..n).map(f).collect()
    }
}

/// Most consecutive indices per task of [`par_update`]: long enough for the prefetch of
/// the next element to pay, short enough for small swarms to spread over the cores.
const MOST_RUN: usize = 32;

/// Most runs per rayon job of [`par_update`]. Left to itself, rayon splits an indexed
/// iterator into a few pieces per thread and splits a piece again only when it is
/// stolen before it starts: the last pieces ran on one core while the other had
/// nothing left (with two threads, one finished 1.5–4 ms before the other in an 18 ms
/// evaluation of 10,000 D1 cells). Jobs of at most 4 runs (~128 cells, ~0.2 ms) leave
/// a tail that short; the evaluation took 7 % less.
const MOST_RUNS_PER_JOB: usize = 4;

/// `f(i, a_i, b_i, c_i)` for every i, in parallel with the `parallel` feature, in runs of
/// up to [`MOST_RUN`] consecutive indices (at least 64 runs), with `ahead(a_{i+1},
/// c_{i+1})` called before each `f(i, …)` (so that the next element's memory can be
/// asked for early); the error of the lowest i, if any (as a sequential loop would
/// report).
fn par_update<A, B, C, P, F>(
    a: &mut [A],
    b: &mut [B],
    c: &mut [C],
    ahead: P,
    f: F,
) -> Result<(), CoverageError>
where
    A: Send,
    B: Send,
    C: Send,
    P: Fn(&A, &C) + Sync + Send,
    F: Fn(usize, &mut A, &mut B, &mut C) -> Result<(), CoverageError> + Sync + Send,
{
    let run_len = (a.len() / 64).clamp(1, MOST_RUN);
    let run = |first: usize, a: &mut [A], b: &mut [B], c: &mut [C]| {
        for k in 0..a.len() {
            if let (Some(next_a), Some(next_c)) = (a.get(k + 1), c.get(k + 1)) {
                ahead(next_a, next_c);
            }
            // the elements themselves two ahead, so that `ahead` finds the next one's
            // pointers in the cache, and its memory its kept sites (a cell's three are
            // ~700 bytes in three arrays of MB, past a core's cache): a 10,000-cell D1
            // evaluation took 3.5 % less on one thread, against 1.2 % for the next
            // memory asked for alone
            if let (Some(a), Some(b), Some(c)) = (a.get(k + 2), b.get(k + 2), c.get(k + 2)) {
                crate::simd::prefetch_value(a);
                crate::simd::prefetch_value(b);
                crate::simd::prefetch_value(c);
            }
            f(first + k, &mut a[k], &mut b[k], &mut c[k])?;
        }
        Ok(())
    };
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        a.par_chunks_mut(run_len)
            .zip(b.par_chunks_mut(run_len))
            .zip(c.par_chunks_mut(run_len))
            .enumerate()
            .with_max_len(MOST_RUNS_PER_JOB)
            .map(|(k, ((a, b), c))| run(k * run_len, a, b, c))
            .filter_map(Result::err)
            .find_first(|_| true)
            .map_or(Ok(()), Err)
    }
    #[cfg(not(feature = "parallel"))]
    {
        a.chunks_mut(run_len)
            .zip(b.chunks_mut(run_len))
            .zip(c.chunks_mut(run_len))
            .enumerate()
            .try_for_each(|(k, ((a, b), c))| run(k * run_len, a, b, c))
    }
}

impl SwarmEvaluator {
    pub fn new(cfg: QuadratureConfig) -> Self {
        SwarmEvaluator { cfg, memory: Vec::new(), last_units: Vec::new(), drift: 0.0 }
    }

    /// The quadrature settings.
    pub fn config(&self) -> &QuadratureConfig {
        &self.cfg
    }

    /// Geodesic Voronoi cells of all agents (exact; candidates from a grid).
    pub fn cells(
        &mut self,
        dome: &Hemisphere,
        positions: &[Vec3],
    ) -> Result<Vec<GeodesicCell>, CoverageError> {
        let mut cells = Vec::new();
        self.cells_into(dome, positions, &mut cells)?;
        Ok(cells)
    }

    /// [`Self::cells`] into `cells`, reusing its cells' vectors. On error the content of
    /// `cells` is unspecified.
    pub fn cells_into(
        &mut self,
        dome: &Hemisphere,
        positions: &[Vec3],
        cells: &mut Vec<GeodesicCell>,
    ) -> Result<(), CoverageError> {
        let sites = self.prepare(dome, positions, cells)?;
        let mut none = vec![(); cells.len()]; // no third list (zero-sized: no allocation)
        let ahead = |cell: &GeodesicCell, _: &()| cell.prefetch();
        let built = par_update(cells, &mut self.memory, &mut none, ahead, |i, cell, memory, ()| {
            sites.rebuild(i, cell, memory)
        });
        self.last_units = sites.units;
        built
    }

    /// How many cells of the last evaluation asked the grid for their candidates (the
    /// others took them from the sites they kept; after a failed evaluation, the cells
    /// it did not reach count as they did the time before).
    pub fn grid_queries(&self) -> usize {
        self.built_from(Built::Grid)
    }

    /// How many cells of the last evaluation followed their last neighbour cycle, with
    /// no clip at all (counted as [`SwarmEvaluator::grid_queries`] is).
    pub fn cycles_followed(&self) -> usize {
        self.built_from(Built::Cycle)
    }

    fn built_from(&self, built: Built) -> usize {
        self.memory.iter().filter(|m| m.built() == built).count()
    }

    /// The sites' unit vectors, the drift grown by their largest displacement since the
    /// last evaluation, `memory` and `cells` sized to the swarm (new cells are
    /// placeholders, rebuilt before use).
    fn prepare(
        &mut self,
        dome: &Hemisphere,
        positions: &[Vec3],
        cells: &mut Vec<GeodesicCell>,
    ) -> Result<Sites, CoverageError> {
        if positions.is_empty() {
            return Err(CoverageError::EmptySwarm);
        }
        let units = positions
            .iter()
            .enumerate()
            .map(|(i, x)| dome.agent_direction(i as u32, x))
            .collect::<Result<Vec<_>, _>>()?;
        let default_start = 2.5 * (2.0 * std::f64::consts::PI / units.len() as f64).sqrt();
        if self.memory.len() != units.len() || self.last_units.len() != units.len() {
            self.memory = vec![CellMemory::new(default_start); units.len()];
            self.drift = 0.0;
        } else {
            let moved =
                units.iter().zip(&self.last_units).map(|(u, v)| (u - v).norm()).fold(0.0, f64::max);
            // rounded up, so that the sum bounds the displacements it adds up (NaN cannot
            // reach here: the directions are validated); a step without motion adds
            // nothing and rounds nothing: rounding 0 up would make the drift a subnormal
            // number, whose arithmetic in every cell's certificate is many times slower
            if moved > 0.0 {
                self.drift = (self.drift + moved * (1.0 + 1e-12)).next_up();
            }
        }
        cells.truncate(units.len());
        while cells.len() < units.len() {
            cells.push(GeodesicCell::hemisphere(cells.len() as u32, Vec3::z()));
        }
        Ok(Sites { units, grid: std::sync::OnceLock::new(), drift: self.drift })
    }

    /// Cells and integrals of every agent at time `t`.
    pub fn evaluate<D: Density>(
        &mut self,
        dome: &Hemisphere,
        positions: &[Vec3],
        density: &D,
        t: f64,
        what: Derivatives,
    ) -> Result<SwarmEvaluation, CoverageError> {
        let mut out = SwarmEvaluation::default();
        self.evaluate_into(dome, positions, density, t, what, &mut out)?;
        Ok(out)
    }

    /// [`Self::evaluate`] into `out`, reusing its storage: a simulator that hands the
    /// last step's evaluation back keeps its cells' vectors, the two big arrays and each
    /// cell's list of neighbour Jacobian blocks (the quadrature's buffers, refinement's
    /// included, are per thread), so a step allocates only where a list outgrows the
    /// last. On error `out` has no integrals and its cells are unspecified.
    pub fn evaluate_into<D: Density>(
        &mut self,
        dome: &Hemisphere,
        positions: &[Vec3],
        density: &D,
        t: f64,
        what: Derivatives,
        out: &mut SwarmEvaluation,
    ) -> Result<(), CoverageError> {
        let frozen = density.freeze(dome.radius, t);
        let cfg = self.cfg;
        if out.integrals.len() != positions.len() {
            // first evaluation (or a new swarm size): slots to write into
            out.integrals = (0..positions.len() as u32).map(CellIntegrals::unset).collect();
        }
        // each cell is integrated as soon as it is built, while it is in this core's cache
        let SwarmEvaluation { cells, integrals } = out;
        let fused =
            dome.validate().and_then(|()| self.prepare(dome, positions, cells)).and_then(|sites| {
                // the next cell's lists and Jacobian blocks: each its own allocation, which
                // the hardware's prefetchers cannot follow (~6 % of a step at N = 10,000)
                let ahead = |cell: &GeodesicCell, slot: &CellIntegrals| {
                    cell.prefetch();
                    crate::simd::prefetch_lines(&slot.dc_dp_neighbours, 8);
                };
                let built = par_update(
                    cells,
                    &mut self.memory,
                    integrals,
                    ahead,
                    |i, cell, memory, slot| {
                        sites.rebuild(i, cell, memory)?;
                        integrate_frozen_into(dome, cell, &frozen, what, &cfg, slot);
                        Ok(())
                    },
                );
                self.last_units = sites.units;
                built
            });
        if fused.is_err() {
            out.integrals.clear();
        }
        fused
    }
}

/// The sites of one evaluation, from [`SwarmEvaluator::prepare`].
struct Sites {
    units: Vec<Vec3>,
    /// Built when a first cell needs it (none do when every cell's kept sites suffice).
    grid: std::sync::OnceLock<UnitGrid>,
    drift: f64,
}

impl Sites {
    /// Rebuilds the cell of site `i` (see [`candidates::rebuild`]).
    fn rebuild(
        &self,
        i: usize,
        cell: &mut GeodesicCell,
        memory: &mut CellMemory,
    ) -> Result<(), CoverageError> {
        candidates::rebuild(&self.grid, &self.units, self.drift, i, cell, memory)
    }
}

impl SwarmEvaluation {
    /// (∂C/∂P) y for a stacked vector y (one 3-vector per agent).
    pub fn jacobian_times(&self, y: &[Vec3]) -> Vec<Vec3> {
        par_map(self.integrals.len(), |i| self.jacobian_row_times(i, y))
    }

    /// Agent i's row of (∂C/∂P) y.
    fn jacobian_row_times(&self, i: usize, y: &[Vec3]) -> Vec3 {
        let c = &self.integrals[i];
        let mut out = c.dc_dp_self * y[i];
        for (j, block) in &c.dc_dp_neighbours {
            out += block * y[*j as usize];
        }
        out
    }

    /// u_{i,t} of every agent under `law` (see [`crate::laws`]).
    pub fn tangential_velocities(&self, law: Law, kappa: f64) -> Result<Vec<Vec3>, CoverageError> {
        let laws = self.tangential(law, kappa)?;
        Ok(par_map(self.integrals.len(), |i| laws.at(self, i)))
    }

    /// What [`Self::tangential_velocities`] needs beyond each agent's own cell: nothing
    /// (Lloyd), every agent's tracking term w (TVD-D0, and TVD-D1, whose row i of
    /// w + (∂C/∂P) w is then agent i's alone), or the whole answer (TVD-Dn, TVD-C).
    fn tangential(&self, law: Law, kappa: f64) -> Result<Tangential, CoverageError> {
        let n = self.integrals.len();
        let w = || par_map(n, |i| tracking_term(&self.integrals[i], kappa));
        Ok(match law {
            Law::Lloyd => Tangential::Lloyd(kappa),
            Law::TvdD0 => Tangential::Given(w()),
            Law::TvdD1 => Tangential::D1 { w: w(), tangent: false },
            Law::TvdD1Tangent => Tangential::D1 { w: w(), tangent: true },
            Law::TvdDn { hops } => {
                let w = w();
                let mut term = w.clone();
                let mut sum = w;
                for _ in 0..hops {
                    term = self.jacobian_times(&term);
                    sum = add(&sum, &term);
                }
                Tangential::Given(sum)
            }
            Law::TvdC => Tangential::Given(self.solve_centralized(&w())?),
        })
    }

    /// Solve (I − ∂C/∂P) y = w by BiCGSTAB (eq 19).
    fn solve_centralized(&self, w: &[Vec3]) -> Result<Vec<Vec3>, CoverageError> {
        let apply = |y: &[Vec3]| sub(y, &self.jacobian_times(y));
        let dot = |a: &[Vec3], b: &[Vec3]| a.iter().zip(b).map(|(x, y)| x.dot(y)).sum::<f64>();
        let norm_w = dot(w, w).sqrt();
        if norm_w == 0.0 {
            return Ok(w.to_vec());
        }
        let mut x = w.to_vec(); // D0 as the first guess
        let mut r = sub(w, &apply(&x));
        let r0 = r.clone();
        let (mut rho, mut alpha, mut omega) = (1.0, 1.0, 1.0);
        let mut v = vec![Vec3::zeros(); w.len()];
        let mut p = v.clone();
        for _ in 0..500 {
            if dot(&r, &r).sqrt() <= 1e-10 * norm_w {
                return Ok(x);
            }
            let rho_new = dot(&r0, &r);
            if rho_new.abs() < 1e-300 {
                break;
            }
            let beta = (rho_new / rho) * (alpha / omega);
            rho = rho_new;
            p = r
                .iter()
                .zip(&p)
                .zip(&v)
                .map(|((ri, pi), vi)| ri + (pi - vi * omega) * beta)
                .collect();
            v = apply(&p);
            alpha = rho / dot(&r0, &v);
            let s: Vec<Vec3> = r.iter().zip(&v).map(|(ri, vi)| ri - vi * alpha).collect();
            let t = apply(&s);
            let tt = dot(&t, &t);
            omega = if tt > 0.0 { dot(&t, &s) / tt } else { 0.0 };
            for i in 0..x.len() {
                x[i] += p[i] * alpha + s[i] * omega;
            }
            r = s.iter().zip(&t).map(|(si, ti)| si - ti * omega).collect();
            if omega == 0.0 {
                break;
            }
        }
        if dot(&r, &r).sqrt() <= 1e-8 * norm_w {
            return Ok(x);
        }
        // BiCGSTAB can stall or break down on a nonsymmetric system that is still
        // regular: up to DENSE_SOLVE_MAX agents, solve it directly instead.
        match self.solve_dense(w) {
            Some(y) => Ok(y),
            None => Err(CoverageError::Invalid(format!(
                "tvd-c: (I − ∂C/∂P) y = w did not converge (residual {:.1e} of ‖w‖; the \
                 centralized law is undefined here)",
                dot(&r, &r).sqrt() / norm_w
            ))),
        }
    }

    /// (I − ∂C/∂P) y = w by LU with partial pivoting, for swarms of at most
    /// [`DENSE_SOLVE_MAX`] agents; `None` when larger, singular, not accurate to 1e-8,
    /// or nearly singular (‖y‖ > [`DENSE_SOLVE_GAIN`]·‖w‖: LU's residual is small even
    /// then, but y is dominated by a near-null direction and the law is undefined).
    fn solve_dense(&self, w: &[Vec3]) -> Option<Vec<Vec3>> {
        let n = self.integrals.len();
        if n > DENSE_SOLVE_MAX || w.len() != n {
            return None;
        }
        let mut a = nalgebra::DMatrix::<f64>::identity(3 * n, 3 * n);
        for (i, c) in self.integrals.iter().enumerate() {
            let blocks = std::iter::once((i, &c.dc_dp_self))
                .chain(c.dc_dp_neighbours.iter().map(|(j, m)| (*j as usize, m)));
            for (j, block) in blocks {
                if j >= n {
                    return None;
                }
                let mut view = a.fixed_view_mut::<3, 3>(3 * i, 3 * j);
                view -= block;
            }
        }
        let b = nalgebra::DVector::from_iterator(3 * n, w.iter().flat_map(|v| [v.x, v.y, v.z]));
        let y = a.clone().lu().solve(&b)?;
        let residual = (&a * &y - &b).norm();
        // NaN (a singular factor) fails these tests too
        let accurate = residual <= 1e-8 * b.norm();
        let bounded = y.norm() <= DENSE_SOLVE_GAIN * b.norm();
        if !(accurate && bounded) {
            return None;
        }
        Some((0..n).map(|i| Vec3::new(y[3 * i], y[3 * i + 1], y[3 * i + 2])).collect())
    }
}

/// The tangential velocities of one law, for [`SwarmEvaluation::tangential`].
enum Tangential {
    /// κ (c_i − p_i).
    Lloyd(f64),
    /// Every agent's, computed whole.
    Given(Vec<Vec3>),
    /// w_i + ((∂C/∂P) w)_i from every agent's tracking term w, projected on the
    /// tangent plane when `tangent`.
    D1 { w: Vec<Vec3>, tangent: bool },
}

impl Tangential {
    /// Agent i's u_{i,t}.
    fn at(&self, eval: &SwarmEvaluation, i: usize) -> Vec3 {
        let c = &eval.integrals[i];
        match self {
            Tangential::Lloyd(kappa) => c.centroid_offset() * *kappa,
            Tangential::Given(u) => u[i],
            Tangential::D1 { w, tangent } => {
                // the Jacobian blocks of an agent a few ahead: each agent's are an
                // allocation of their own, which the hardware's prefetchers cannot follow
                // (8 lines: the usual 6 blocks of 80 bytes)
                if let Some(ahead) = eval.integrals.get(i + BLOCKS_AHEAD) {
                    crate::simd::prefetch_lines(&ahead.dc_dp_neighbours, 8);
                }
                let d1 = w[i] + eval.jacobian_row_times(i, w);
                if *tangent { tangent_part(&c.normal, &d1) } else { d1 }
            }
        }
    }
}

/// How many agents ahead TVD-D1's velocities ask the cache for the Jacobian blocks
/// (right after an evaluation, the velocities of 10,000 agents took 0.50–0.96 ms instead
/// of 0.79–1.15 on two threads, faster in 15 of 16 alternating runs; 8 ahead was no
/// better).
const BLOCKS_AHEAD: usize = 4;

/// Largest swarm whose centralized system is solved directly when BiCGSTAB fails
/// (3N unknowns: 900 × 900, ~0.2 s of LU and 13 MB here).
const DENSE_SOLVE_MAX: usize = 300;
/// Largest ‖y‖/‖w‖ accepted from the direct solve.
const DENSE_SOLVE_GAIN: f64 = 1e3;

fn add(a: &[Vec3], b: &[Vec3]) -> Vec<Vec3> {
    a.iter().zip(b).map(|(x, y)| x + y).collect()
}

fn sub(a: &[Vec3], b: &[Vec3]) -> Vec<Vec3> {
    a.iter().zip(b).map(|(x, y)| x - y).collect()
}

/// ẋ_i of every agent (eq 17): the law's tangential term scaled to each agent's own
/// radius r_i (same angular rate on a dome of radius r_i), the normal term (eq 18)
/// toward r_i, and the target's velocity, saturated at `max_speed`
/// (see [`crate::laws::compose`]).
#[allow(clippy::too_many_arguments)]
pub fn velocities(
    dome: &Hemisphere,
    positions: &[Vec3],
    eval: &SwarmEvaluation,
    law: Law,
    gains: Gains,
    radii: &[f64],
    target_velocity: Vec3,
    max_speed: f64,
) -> Result<Vec<Vec3>, CoverageError> {
    if radii.len() != positions.len() || eval.integrals.len() != positions.len() {
        return Err(CoverageError::Invalid(format!(
            "velocities: {} positions, {} radii, {} cells",
            positions.len(),
            radii.len(),
            eval.integrals.len()
        )));
    }
    // the local laws' u_{i,t} are computed here, agent by agent, with the rest
    let tangential = eval.tangential(law, gains.kappa)?;
    Ok(par_map(positions.len(), |i| {
        let (x, r_i) = (&positions[i], radii[i]);
        let u_n = normal_term(dome, x, r_i, gains.kappa_n);
        let u_t = tangential.at(eval, i);
        compose(u_t * (r_i / dome.radius), u_n, target_velocity, max_speed)
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::density::{DensityField, Hotspot};
    use crate::geometry::{Mat3, Spherical};

    /// `n` agents on a spiral over the top `1 − cap` of z (polar up to acos(1 − cap)),
    /// every third turned by `shift` (rad) in azimuth.
    fn spiral(dome: &Hemisphere, n: usize, cap: f64, shift: f64) -> Vec<Vec3> {
        (0..n)
            .map(|k| {
                let z = 1.0 - cap * (k as f64 + 0.5) / n as f64;
                let azimuth = k as f64 * 2.399_963_229_728_653 + shift * (k % 3) as f64;
                dome.point_at(Spherical { polar: z.acos(), azimuth })
            })
            .collect()
    }

    /// An evaluation into the last step's storage (with the cells' last radii and kept
    /// sites) gives the same cells and integrals as a fresh evaluator's, for the same and
    /// for moved positions; a bad position still fails, and leaves no integrals.
    #[test]
    fn a_warm_evaluation_gives_a_fresh_evaluators_results() {
        let dome = Hemisphere::new(Vec3::zeros(), 8.0).unwrap_or_else(|e| panic!("{e}"));
        let at = |n: usize, shift: f64| spiral(&dome, n, 0.95, shift);
        let density = DensityField {
            floor: 0.1,
            hotspots: vec![Hotspot::fixed(Spherical { polar: 0.6, azimuth: 0.3 }, 1.0, 5.0)],
        };
        let mut warm = SwarmEvaluator::new(QuadratureConfig::default());
        let mut out = warm
            .evaluate(&dome, &at(500, 0.0), &density, 0.0, Derivatives::Full)
            .unwrap_or_else(|e| panic!("{e}"));
        for shift in [0.0, 0.01, 0.03] {
            let xs = at(500, shift);
            warm.evaluate_into(&dome, &xs, &density, 0.0, Derivatives::Full, &mut out)
                .unwrap_or_else(|e| panic!("{e}"));
            let fresh = SwarmEvaluator::new(QuadratureConfig::default())
                .evaluate(&dome, &xs, &density, 0.0, Derivatives::Full)
                .unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(out.cells, fresh.cells, "shift {shift}");
            assert_eq!(out.integrals, fresh.integrals, "shift {shift}");
        }
        let mut bad = at(500, 0.0);
        bad[7] = Vec3::new(f64::NAN, 0.0, 1.0);
        assert!(
            warm.evaluate_into(&dome, &bad, &density, 0.0, Derivatives::Full, &mut out).is_err()
        );
        assert!(out.integrals.is_empty());
    }

    /// The local laws computed agent by agent give the bits of the whole-swarm algebra:
    /// TVD-D1 is w + (∂C/∂P) w, its tangent variant that projected, TVD-D0 w, Lloyd
    /// κ (c − p); and `velocities` composes each with the normal term.
    #[test]
    fn local_laws_agent_by_agent_are_the_swarms_algebra() {
        let dome = Hemisphere::new(Vec3::zeros(), 8.0).unwrap_or_else(|e| panic!("{e}"));
        // off the dome by up to 4 mm, so that the normal term is not zero
        let xs: Vec<Vec3> = (spiral(&dome, 200, 0.9, 0.0).into_iter().enumerate())
            .map(|(k, x)| x * (1.0 + 1e-3 * (k % 5) as f64))
            .collect();
        let density = DensityField {
            floor: 0.1,
            hotspots: vec![Hotspot::fixed(Spherical { polar: 0.6, azimuth: 0.3 }, 1.5, 5.0)],
        };
        let eval = SwarmEvaluator::new(QuadratureConfig::default())
            .evaluate(&dome, &xs, &density, 0.0, Derivatives::Full)
            .unwrap_or_else(|e| panic!("{e}"));
        let kappa = 0.7;
        let law = |l| eval.tangential_velocities(l, kappa).unwrap_or_else(|e| panic!("{e}"));
        let w: Vec<Vec3> = eval.integrals.iter().map(|c| tracking_term(c, kappa)).collect();
        let d1 = add(&w, &eval.jacobian_times(&w));
        assert_eq!(law(Law::TvdD0), w);
        assert_eq!(law(Law::TvdD1), d1);
        let tangent: Vec<Vec3> =
            d1.iter().zip(&eval.integrals).map(|(u, c)| tangent_part(&c.normal, u)).collect();
        assert_eq!(law(Law::TvdD1Tangent), tangent);
        let lloyd: Vec<Vec3> = eval.integrals.iter().map(|c| c.centroid_offset() * kappa).collect();
        assert_eq!(law(Law::Lloyd), lloyd);
        assert!(d1.iter().zip(&w).any(|(a, b)| (a - b).norm() > 1e-6), "no Jacobian term");
        let gains = Gains { kappa, kappa_n: 2.0 };
        let radii: Vec<f64> = (0..xs.len()).map(|k| 8.0 + 0.01 * (k % 3) as f64).collect();
        let target = Vec3::new(0.3, -0.1, 0.0);
        let v = velocities(&dome, &xs, &eval, Law::TvdD1, gains, &radii, target, 2.0)
            .unwrap_or_else(|e| panic!("{e}"));
        for (i, v) in v.iter().enumerate() {
            let u_n = normal_term(&dome, &xs[i], radii[i], gains.kappa_n);
            assert_eq!(*v, compose(d1[i] * (radii[i] / dome.radius), u_n, target, 2.0));
        }
    }

    /// The direct fallback of TVD-C solves the same system as BiCGSTAB, and declines
    /// swarms above its size limit.
    #[test]
    fn dense_and_iterative_centralized_solves_agree() {
        let dome = Hemisphere::new(Vec3::zeros(), 8.0).unwrap_or_else(|e| panic!("{e}"));
        let xs = spiral(&dome, 40, 0.9, 0.0);
        let density = DensityField {
            floor: 0.1,
            hotspots: vec![Hotspot::fixed(Spherical { polar: 0.6, azimuth: 0.3 }, 2.0, 5.0)],
        };
        let mut sw = SwarmEvaluator::new(QuadratureConfig::default());
        let eval = sw
            .evaluate(&dome, &xs, &density, 0.0, Derivatives::Full)
            .unwrap_or_else(|e| panic!("{e}"));
        let w: Vec<Vec3> = eval.integrals.iter().map(|c| tracking_term(c, 1.0)).collect();
        let iterative = eval.solve_centralized(&w).unwrap_or_else(|e| panic!("{e}"));
        let dense = eval.solve_dense(&w).unwrap_or_else(|| panic!("dense solve failed"));
        let scale = iterative.iter().map(|v| v.norm()).fold(0.0, f64::max);
        for (a, b) in iterative.iter().zip(&dense) {
            assert!((a - b).norm() <= 1e-7 * scale, "{a} vs {b}");
        }
        // a solution that differs from w: the Jacobian is really applied
        assert!(iterative.iter().zip(&w).any(|(y, w)| (y - w).norm() > 1e-3 * scale));
        let too_many = SwarmEvaluation {
            cells: Vec::new(),
            integrals: vec![eval.integrals[0].clone(); DENSE_SOLVE_MAX + 1],
        };
        assert!(too_many.solve_dense(&vec![Vec3::zeros(); DENSE_SOLVE_MAX + 1]).is_none());
    }

    /// BiCGSTAB breaks down on A = I − ∂C/∂P a quarter turn about z (r₀·A r₀ = 0 at the
    /// first step, so α = ∞): the direct fallback still solves the regular system, and a
    /// singular system (∂C/∂P = I) is reported, not answered.
    #[test]
    fn centralized_solve_falls_back_to_lu_when_bicgstab_breaks_down() {
        let dome = Hemisphere::new(Vec3::zeros(), 8.0).unwrap_or_else(|e| panic!("{e}"));
        let xs = [dome.point_at(Spherical { polar: 0.3, azimuth: 0.2 })];
        let mut sw = SwarmEvaluator::new(QuadratureConfig::default());
        let mut eval = sw
            .evaluate(&dome, &xs, &crate::density::Uniform, 0.0, Derivatives::Full)
            .unwrap_or_else(|e| panic!("{e}"));
        let quarter_turn = Mat3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        eval.integrals[0].dc_dp_self = Mat3::identity() - quarter_turn;
        let w = [Vec3::x()];
        let y = eval.solve_centralized(&w).unwrap_or_else(|e| panic!("{e}"));
        assert!((quarter_turn * y[0] - w[0]).norm() < 1e-12, "A y = {}", quarter_turn * y[0]);
        assert!((y[0] + Vec3::y()).norm() < 1e-12, "y = {}", y[0]);
        eval.integrals[0].dc_dp_self = Mat3::identity();
        let e = eval.solve_centralized(&w).map(|_| ()).unwrap_err().to_string();
        assert!(e.contains("did not converge"), "{e}");
    }
}
