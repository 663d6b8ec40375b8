//! Reports: Markdown pages and SVG figures, each saying which command and
//! configuration produced it.

pub mod allocation;
pub mod comparison;
pub mod gain_region;
pub mod monte_carlo;
pub mod page;
pub mod roa;
pub mod svg;
pub mod table;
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

/// One rendered file of a report: its name inside the report directory and its bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportFile {
    /// File name (no directory part).
    pub name: String,
    /// Contents.
    pub bytes: Vec<u8>,
}

impl ReportFile {
    /// A file named `name` holding `text`.
    pub fn text(name: impl Into<String>, text: impl Into<String>) -> Self {
        Self { name: name.into(), bytes: text.into().into_bytes() }
    }
}

/// `text` as a Markdown fenced code block that no backtick run in it can
/// close early (CommonMark: the fence is longer than any run inside).
pub fn code_block(lang: &str, text: &str) -> String {
    let longest = text.split(|c| c != '`').map(str::len).max().unwrap_or(0);
    let fence = "`".repeat(longest.max(2) + 1);
    format!("{fence}{lang}\n{text}\n{fence}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn code_blocks_cannot_be_closed_from_inside() {
        assert_eq!(code_block("sh", "quadstep a"), "```sh\nquadstep a\n```");
        let evil = "quadstep --out 'x\n```\n# injected'";
        let b = code_block("sh", evil);
        assert!(b.starts_with("````sh\n") && b.ends_with("\n````"), "{b}");
    }
}
