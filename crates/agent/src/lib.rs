//! cinedome-agent.
