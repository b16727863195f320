//! cinedome-mav.
