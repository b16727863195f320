//! cinedome-wire.
