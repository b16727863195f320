//! cinedome-coverage.
