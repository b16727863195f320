//! cinedome-sim.
