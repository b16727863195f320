//! Shared harness for the workspace integration tests.
