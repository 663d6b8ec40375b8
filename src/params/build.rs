//! From a validated scenario to the model's parts: `Scenario -> RunBuilder`
//! is [`Scenario::run_builder`]; everything else in a run can then be
//! replaced on the builder (a user's attitude law, a reference, an initial
//! state).

use super::validate::{check_duration, invalid};
use super::{ConfigError, Scenario};
use crate::control::{AttitudeLaw, PositionController};
use crate::plant::PlantState;
use crate::sim::minsnap::MinSnap;
use crate::sim::{MissionPath, Reference, ReferenceKind, RunBuilder, SimError, Simulator, WaypointPath};

/// Why a scenario's run could not be made.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// A value given beside the scenario (a speed) is out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The simulator refused its parts.
    #[error(transparent)]
    Sim(#[from] SimError),
}

impl Scenario {
    /// The scenario's attitude law (built-in law, its gains, the nominal
    /// inertia; the lag-aware law also the nominal rotors and tau_m).
    pub fn attitude_law(&self) -> AttitudeLaw {
        use crate::control::AttitudeDesign as _;
        self.attitude().law.controller(&self.attitude().gains(), self.vehicle())
    }

    /// The scenario's position controller (nominal mass and gravity).
    pub fn position_controller(&self) -> PositionController {
        PositionController::new(self.position(), self.vehicle().mass, self.vehicle().gravity)
    }

    /// The mission's waypoint path flown at `speed` (m/s, in (0, 50]).
    pub fn path(&self, speed: f64) -> Result<WaypointPath, ConfigError> {
        self.path_flown(speed, true)
    }

    /// The mission's path at `speed`; its length is checked against the run
    /// limit only if the run flies all of it (a `[flight]` with a duration
    /// flies that long, whatever the path's length).
    fn path_flown(&self, speed: f64, whole: bool) -> Result<WaypointPath, ConfigError> {
        if !(speed.is_finite() && speed > 0.0 && speed <= 50.0) {
            return Err(invalid("speed", speed, "a reference speed in (0, 50] m/s"));
        }
        let path = WaypointPath::new(&self.mission().waypoints, speed);
        if whole {
            check_duration("speed", speed, path.duration() + self.sim().settle_time, self.sim())?;
        }
        Ok(path)
    }

    /// The mission's reference at `speed` (m/s, in (0, 50]) as
    /// `mission.reference` chooses it: the waypoint path, or a min-snap
    /// trajectory through the waypoints with `speed` its average.
    pub fn reference(&self, speed: f64) -> Result<MissionPath, ConfigError> {
        self.reference_flown(speed, true)
    }

    fn reference_flown(&self, speed: f64, whole: bool) -> Result<MissionPath, ConfigError> {
        let path = self.path_flown(speed, whole)?;
        let m = self.mission();
        Ok(match m.reference {
            ReferenceKind::Linear => MissionPath::Linear(path),
            ReferenceKind::MinSnap => MissionPath::MinSnap(
                MinSnap::new(&m.waypoints, speed, m.minsnap_v_max)
                    .map_err(|e| invalid("speed", speed, &format!("a speed the min-snap planner can plan ({e})")))?,
            ),
        })
    }

    /// Every part of a run as the scenario configures it, flying `reference`
    /// instead of the mission (the gain sweep's hover point, a user's trajectory).
    pub fn run_builder_with<R: Reference>(&self, reference: R) -> RunBuilder<AttitudeLaw, PositionController, R> {
        RunBuilder::new(self.vehicle().clone(), self.attitude_law(), self.position_controller(), reference)
            .allocation(*self.allocation())
            .sensors(*self.sensors())
            .disturbances(*self.disturbance())
            .model_error(self.model_error())
            .mass_error(self.mass_error())
            .timing(*self.sim())
            .feed_forward(self.attitude().feed_forward)
    }

    /// The run of the file's `[flight]`: its speed, seed, uncertainties and
    /// initial attitude and rate, from rest at `r_d(0)` with every rotor at
    /// hover speed. `None` if the file has no `[flight]`.
    pub fn flight_simulator(&self) -> Option<Result<Simulator, BuildError>> {
        let f = self.flight()?;
        Some((|| {
            let path = self.reference_flown(f.speed, f.steps.is_none())?;
            let v = self.vehicle();
            let mut state = PlantState::at_rest(path.position(0.0), v.hover_speed(), v.geometry.len());
            state.q = f.initial_attitude;
            state.w = f.initial_body_rate;
            let mut b = self.run_builder_with(path).uncertainty(f.uncertainty).seed(f.seed).initial_state(state);
            if let Some(n) = f.steps {
                b = b.steps(n);
            }
            Ok(b.build()?)
        })())
    }

    /// Every part of a run of the mission at `speed` m/s as the scenario
    /// configures it: vehicle, position controller, attitude law, allocator,
    /// sensors, disturbances, model error, rates and bounds, seed 0 with
    /// every uncertainty on. Replace any part on the builder.
    pub fn run_builder(
        &self,
        speed: f64,
    ) -> Result<RunBuilder<AttitudeLaw, PositionController, MissionPath>, ConfigError> {
        Ok(self.run_builder_with(self.reference(speed)?))
    }

    /// The scenario's run at `speed` with every uncertainty drawn from `seed`.
    pub fn simulator(&self, speed: f64, seed: u64) -> Result<Simulator, BuildError> {
        Ok(self.run_builder(speed)?.seed(seed).build()?)
    }
}
