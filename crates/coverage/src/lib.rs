//! Coverage control on a hemisphere: the math of cinedome.
//!
//! Implements sections II–III of *Interactive Multi-Robot Aerial Cinematography Through
//! Hemispherical Manifold Coverage* (equation numbers cited throughout). Pure and
//! deterministic: no I/O, no async, no clock — time is an argument.
//!
//! # Layout
//! * [`geometry`]: the dome, projection, geodesic distance (eq 8), spherical coordinates.
//! * [`cell`]: the geodesic Voronoi cell of one agent (eq 2), its arcs and neighbours.
//! * [`density`]: φ(q, t) and ∂φ/∂t: Gaussian hot spots (eqs 28–29), floor, uniform.
//! * [`quadrature`]: cubature on spherical triangles and arcs (a-priori or adaptive).
//! * [`fastmath`]: atan2 and exp for the quadrature's inner loop.
//! * `nodes`: the integrands per chunk of nodes, vectorizable, for cells under 17.5°.
//! * `simd`: runtime dispatch of those loops to AVX2.
//! * [`integrals`]: σ_i, m_i, c_i, ∂c_i/∂t, ∂c_i/∂p_i, ∂c_i/∂p_j (eqs 11–26).
//! * [`laws`]: Lloyd, TVD-D0/D1/Dn/C, tangent TVD-D1, normal term, eq 17.
//! * [`swarm`]: the whole swarm at once, parallel, for the simulator.
//! * [`metrics`]: E_S, E_CVT, H (section IV).
//! * [`report`]: one evaluation as plain data (`cinedome-sim cells`).
//!
//! # Example
//! ```
//! use cinedome_coverage::{geometry::{Hemisphere, Vec3}, cell::GeodesicCell};
//! let dome = Hemisphere::new(Vec3::zeros(), 5.0)?;
//! let cell = GeodesicCell::build(&dome, 0, &Vec3::new(0.0, 0.0, 5.0), &[])?;
//! assert!((cell.area(&dome) - 2.0 * std::f64::consts::PI * 25.0).abs() < 1e-9);
//! # Ok::<(), cinedome_coverage::CoverageError>(())
//! ```

pub mod cell;
pub mod density;
pub mod error;
pub mod fastmath;
pub mod geometry;
mod grid;
pub mod integrals;
pub mod laws;
pub mod metrics;
mod nodes;
pub mod quadrature;
pub mod report;
mod simd;
pub mod swarm;
#[cfg(test)]
mod testing;

pub use error::CoverageError;
