//! Reports: Markdown pages and SVG figures, each saying which command and
//! configuration produced it.

pub mod allocation;
pub mod gain_region;
pub mod monte_carlo;
pub mod svg;
pub mod table;
pub mod trace;
