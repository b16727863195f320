//! cinedome-sitl.
