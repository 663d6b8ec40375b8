//! The mission's reference as a scenario chooses it (`mission.reference`):
//! the paper's waypoint path or a min-snap trajectory through the same
//! waypoints ([`MissionPath`]), matched once per step.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::minsnap::MinSnap;
use super::trajectory::{Flat, Reference, WaypointPath};

/// Which reference a mission flies through its waypoints (`mission.reference`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum ReferenceKind {
    /// The paper's: constant speed along the polyline ([`WaypointPath`]).
    #[default]
    Linear,
    /// A minimum-snap trajectory, the speed its average ([`MinSnap`]).
    #[serde(rename = "minsnap")]
    #[cfg_attr(feature = "cli", value(name = "minsnap"))]
    MinSnap,
}

impl ReferenceKind {
    /// The name a scenario file spells it with.
    pub fn name(self) -> &'static str {
        match self {
            Self::Linear => "linear",
            Self::MinSnap => "minsnap",
        }
    }
}

/// The mission's reference at one speed, as the scenario chooses it.
#[derive(Debug, Clone, PartialEq)]
pub enum MissionPath {
    /// The paper's waypoint path.
    Linear(WaypointPath),
    /// A min-snap trajectory through the waypoints.
    MinSnap(MinSnap),
}

impl MissionPath {
    /// Distance from `r` to the reference's path (m): the polyline, or the min-snap curve.
    pub fn distance_to_path(&self, r: &Vector3<f64>) -> f64 {
        match self {
            Self::Linear(p) => p.distance_to_path(r),
            Self::MinSnap(m) => m.distance_to_path(r),
        }
    }

    /// Which reference it is.
    pub fn kind(&self) -> ReferenceKind {
        match self {
            Self::Linear(_) => ReferenceKind::Linear,
            Self::MinSnap(_) => ReferenceKind::MinSnap,
        }
    }
}

impl Reference for MissionPath {
    #[inline]
    fn position(&self, t: f64) -> Vector3<f64> {
        match self {
            Self::Linear(p) => p.position(t),
            Self::MinSnap(m) => m.flat(t).position,
        }
    }

    fn duration(&self) -> f64 {
        match self {
            Self::Linear(p) => p.duration(),
            Self::MinSnap(m) => Reference::duration(m),
        }
    }

    fn end(&self) -> Vector3<f64> {
        match self {
            Self::Linear(p) => p.end(),
            Self::MinSnap(m) => Reference::end(m),
        }
    }

    fn waypoint_times(&self) -> Vec<f64> {
        match self {
            Self::Linear(p) => Reference::waypoint_times(p),
            Self::MinSnap(m) => m.waypoint_times(),
        }
    }

    #[inline]
    fn flat(&self, t: f64) -> Flat {
        match self {
            Self::Linear(p) => Reference::flat(p, t),
            Self::MinSnap(m) => m.flat(t),
        }
    }
}
