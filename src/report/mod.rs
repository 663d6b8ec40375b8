//! Reports: Markdown pages and SVG figures, each saying which command and
//! configuration produced it.

pub mod allocation;
pub mod gain_region;
pub mod monte_carlo;
pub mod output;
pub mod roa;
pub mod svg;
pub mod table;
pub mod trace;
pub mod tuning;
pub mod verification;

/// Why a report could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// There is nothing to report.
    #[error("no study results to report")]
    Empty,
    /// A table could not be written.
    #[error("writing a CSV table")]
    Csv(#[from] csv::Error),
    /// An allocation the report evaluates was refused.
    #[error(transparent)]
    Allocation(#[from] crate::allocation::AllocationError),
    /// A certificate could not be serialised.
    #[error("writing JSON: {0}")]
    Json(String),
    /// A scenario file the report writes was refused.
    #[error(transparent)]
    Config(#[from] crate::params::ConfigError),
    /// A rotor layout the report evaluates was refused.
    #[error(transparent)]
    Geometry(#[from] crate::allocation::geometry::GeometryError),
}
