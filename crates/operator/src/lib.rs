//! cinedome-operator.
