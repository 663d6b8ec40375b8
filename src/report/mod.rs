//! Reports: Markdown and SVG.
