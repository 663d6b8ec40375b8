//! Specification files: named requirements in TOML, each a formula in the
//! text syntax of [`super::syntax`].
//!
//! ```toml
//! [[requirement]]
//! name = "tilt"
//! formula = "always tilt < 30"
//! description = "The vehicle never tilts more than 30 degrees."
//! ```

use std::io::Read;
use std::path::Path;

use serde::Deserialize;

use super::syntax::{Formula, SyntaxError, parse};

/// The built-in specification set: the repository's specs/paper.toml,
/// compiled in so every command works from any directory
/// (`quadstep spec` prints it).
pub const PAPER_SPEC: &str = include_str!("../../specs/paper.toml");
/// The origin the built-in specification set is reported under.
pub const PAPER_SPEC_ORIGIN: &str = "specs/paper.toml";

/// The largest specification file read (bytes).
pub const MAX_SPEC_FILE_BYTES: u64 = 1 << 20;
/// The most requirements one file may hold.
pub const MAX_REQUIREMENTS: usize = 256;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecFile {
    requirement: Vec<RequirementFile>,
    #[serde(default)]
    space: Option<super::space::SpaceFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RequirementFile {
    name: String,
    formula: String,
    #[serde(default)]
    description: String,
}

/// One named requirement.
#[derive(Debug, Clone, PartialEq)]
pub struct Requirement {
    /// Its name (letters, digits, `_`, `-`).
    pub name: String,
    /// The formula as written.
    pub text: String,
    /// The parsed formula.
    pub formula: Formula,
    /// What it asks, in words.
    pub description: String,
}

/// The requirements of one file.
#[derive(Debug, Clone, PartialEq)]
pub struct SpecSet {
    /// Where they came from (a path, or "<built-in>").
    pub origin: String,
    /// The requirements, in file order.
    pub requirements: Vec<Requirement>,
    /// The uncertainty space of the `[space]` table (empty if there is none).
    pub space: super::space::Space,
}

/// Why a specification file was refused.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file is too large.
    #[error("{path}: larger than {MAX_SPEC_FILE_BYTES} bytes, not allowed for a specification file")]
    TooLarge {
        /// The file.
        path: String,
    },
    /// Not valid TOML or not the expected tables.
    #[error("{origin}: {message}")]
    Toml {
        /// The file.
        origin: String,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A formula does not parse.
    #[error("{origin}: requirement {name:?}: formula {text:?}:\n{error}")]
    Formula {
        /// The file.
        origin: String,
        /// The requirement.
        name: String,
        /// Its formula text.
        text: String,
        /// Where and why.
        error: SyntaxError,
    },
    /// A name is empty, badly spelled or repeated, or there are no or too many requirements.
    #[error("{origin}: {message}")]
    Invalid {
        /// The file.
        origin: String,
        /// What is wrong and what is allowed.
        message: String,
    },
}

impl SpecSet {
    /// Parse a specification file's text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, SpecError> {
        let file: SpecFile =
            toml::from_str(text).map_err(|e| SpecError::Toml { origin: origin.into(), message: e.to_string() })?;
        let space = match &file.space {
            Some(s) => s.build().map_err(|message| SpecError::Invalid { origin: origin.into(), message })?,
            None => super::space::Space::default(),
        };
        let mut set =
            Self::from_requirements(origin, file.requirement.into_iter().map(|r| (r.name, r.formula, r.description)))?;
        set.space = space;
        Ok(set)
    }

    /// A set of `(name, formula, description)` requirements (no space),
    /// checked as a file's are; `origin` names it in errors.
    pub fn from_requirements(
        origin: &str,
        list: impl IntoIterator<Item = (String, String, String)>,
    ) -> Result<Self, SpecError> {
        let invalid = |message: String| SpecError::Invalid { origin: origin.into(), message };
        let mut requirements: Vec<Requirement> = Vec::new();
        for (name, text, description) in list {
            if requirements.len() == MAX_REQUIREMENTS {
                return Err(invalid(format!(
                    "more than {MAX_REQUIREMENTS} requirements: give 1 to {MAX_REQUIREMENTS} [[requirement]] tables"
                )));
            }
            let ok = !name.is_empty()
                && name.len() <= 64
                && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
            if !ok {
                return Err(invalid(format!(
                    "requirement name {name:?} is not allowed: 1 to 64 of letters, digits, _ and -"
                )));
            }
            if requirements.iter().any(|q| q.name == name) {
                return Err(invalid(format!("requirement name {name:?} appears twice: names must be unique")));
            }
            let formula = parse(&text).map_err(|error| SpecError::Formula {
                origin: origin.into(),
                name: name.clone(),
                text: text.clone(),
                error,
            })?;
            requirements.push(Requirement { name, text, formula, description });
        }
        if requirements.is_empty() {
            return Err(invalid(format!("0 requirements: give 1 to {MAX_REQUIREMENTS} [[requirement]] tables")));
        }
        Ok(Self { origin: origin.into(), requirements, space: super::space::Space::default() })
    }

    /// Read and parse a specification file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, SpecError> {
        let path = path.as_ref();
        let shown = path.display().to_string();
        let io = |source| SpecError::Io { path: shown.clone(), source };
        let f = std::fs::File::open(path).map_err(io)?;
        let mut text = String::new();
        f.take(MAX_SPEC_FILE_BYTES + 1).read_to_string(&mut text).map_err(io)?;
        if text.len() as u64 > MAX_SPEC_FILE_BYTES {
            return Err(SpecError::TooLarge { path: shown });
        }
        Self::from_toml_str(&text, &shown)
    }

    /// The built-in specification set ([`PAPER_SPEC`]).
    pub fn paper() -> Result<Self, SpecError> {
        Self::from_toml_str(PAPER_SPEC, PAPER_SPEC_ORIGIN)
    }

    /// The file at `path`, or the built-in set without one.
    pub fn from_file_or_paper(path: Option<&Path>) -> Result<Self, SpecError> {
        match path {
            Some(p) => Self::from_file(p),
            None => Self::paper(),
        }
    }

    /// Refuse a requirement that reads a rotor the vehicle lacks
    /// (`rotor8` on a quadrotor would read 0, so `always rotor8 < 1` would
    /// be met and `rotor5_cmd > 100` violated by 100: neither means anything).
    pub fn check_rotors(&self, n_rotors: usize) -> Result<(), SpecError> {
        for q in &self.requirements {
            for s in q.formula.signals() {
                if let super::Signal::Rotor(i) | super::Signal::RotorCmd(i) = s
                    && usize::from(i) > n_rotors
                {
                    return Err(SpecError::Invalid {
                        origin: self.origin.clone(),
                        message: format!(
                            "requirement {:?}: signal {} reads rotor {i}, but the vehicle has {n_rotors} rotors: rotor1..rotor{n_rotors} and rotor1_cmd..rotor{n_rotors}_cmd",
                            q.name,
                            s.name()
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// The formulas, in file order.
    pub fn formulas(&self) -> impl Iterator<Item = &Formula> {
        self.requirements.iter().map(|r| &r.formula)
    }
}
