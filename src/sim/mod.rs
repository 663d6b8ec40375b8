//! The closed loop: fixed-step, deterministic, seeded.
//!
//! Each control period `dt = 1 / control_rate_hz`:
//!
//! 1. the sensors sample the true state ([`crate::plant::sensors`]);
//! 2. the position controller turns the reference `r_d(t)` into `f` and `q_d`
//!    ([`crate::control::position`]), the sign of `q_d` is chosen against the
//!    measured attitude;
//! 3. the attitude law gives `tau_b` ([`crate::control::attitude`]);
//! 4. the allocator turns `(f, tau_b)` into rotor speed commands
//!    ([`crate::allocation`]), divided by the nominal `k_m` (eq. 16);
//! 5. the commands are held (zero-order hold) while the plant advances
//!    `plant_substeps` RK4 steps, the disturbances one exact Gauss-Markov
//!    step per plant step.
//!
//! The same seed gives a bit-identical run. A run whose state goes non-finite
//! or beyond `max_position` / `max_rate` stops with [`SimError::Diverged`],
//! carrying the time and the seed.

pub mod seed;
pub mod trace;
pub mod trajectory;

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use thiserror::Error;

use crate::allocation::{AllocStatus, AllocationError, Allocator, RotorVector, Wrench};
use crate::control::position::PositionController;
use crate::control::{AttitudeLaw, choose_sign};
use crate::params::Scenario;
use crate::plant::disturbance::GaussMarkov;
use crate::plant::sensors::Sensors;
use crate::plant::{Plant, PlantError, PlantState};
use crate::quat;
pub use trace::{Sample, Trace};
pub use trajectory::WaypointPath;

/// Why a run stopped early.
#[derive(Debug, Error)]
pub enum SimError {
    /// The state left the configured envelope or went non-finite.
    #[error("run with seed {seed} diverged at t = {time:.3} s: {reason}")]
    Diverged {
        /// Simulated time (s).
        time: f64,
        /// The run's seed.
        seed: u64,
        /// What was out of bounds.
        reason: String,
    },
    /// The per-run plant could not be drawn.
    #[error("run with seed {seed}: {source}")]
    Plant {
        /// The run's seed.
        seed: u64,
        /// The cause.
        source: PlantError,
    },
    /// The allocator refused a demand or could not be built.
    #[error("allocation: {0}")]
    Allocation(#[from] AllocationError),
}

/// What to perturb in a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Uncertainty {
    /// Draw the +-model_error perturbation of J, k_f, k_tau.
    pub model_error: bool,
    /// Sensor bias and noise.
    pub sensors: bool,
    /// Gauss-Markov disturbances.
    pub disturbances: bool,
}

impl Uncertainty {
    /// Everything the scenario configures (the paper's setting).
    pub const ALL: Self = Self { model_error: true, sensors: true, disturbances: true };
    /// Nothing: nominal plant, exact sensors, no disturbances.
    pub const NONE: Self = Self { model_error: false, sensors: false, disturbances: false };
}

/// One closed-loop run.
pub struct Simulator {
    plant: Plant,
    sensors: Sensors,
    force: GaussMarkov,
    torque: GaussMarkov,
    disturbances: bool,
    allocator: Allocator,
    law: AttitudeLaw,
    position: PositionController,
    k_m: f64,
    path: WaypointPath,
    rng: Xoshiro256PlusPlus,
    state: PlantState,
    dt: f64,
    substeps: usize,
    decay: (f64, f64),
    step: u64,
    steps_total: u64,
    seed: u64,
    max_position: f64,
    max_rate: f64,
    n_rotors: usize,
}

impl Simulator {
    /// A run of the scenario's mission at `speed` m/s with everything the
    /// scenario configures, seeded by `seed`. It starts at rest at the
    /// first waypoint with the rotors at hover speed.
    pub fn new(scenario: &Scenario, speed: f64, seed: u64) -> Result<Self, SimError> {
        Self::with_uncertainty(scenario, speed, seed, Uncertainty::ALL)
    }

    /// As [`Simulator::new`], choosing which uncertainties are on.
    pub fn with_uncertainty(scenario: &Scenario, speed: f64, seed: u64, unc: Uncertainty) -> Result<Self, SimError> {
        let path = WaypointPath::new(&scenario.mission.waypoints, speed);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let v = &scenario.vehicle;
        let plant = if unc.model_error {
            Plant::perturbed(v, scenario.model_error, &mut rng).map_err(|source| SimError::Plant { seed, source })?
        } else {
            Plant::nominal(v)
        };
        let sensors = if unc.sensors { Sensors::new(&scenario.sensors, &mut rng) } else { Sensors::ideal() };
        let h = scenario.sim.control_dt() / scenario.sim.plant_substeps as f64;
        let d = &scenario.disturbance;
        let mut force = GaussMarkov::new(d.beta_f, d.alpha_f, h);
        let mut torque = GaussMarkov::new(d.beta_tau, d.alpha_tau, h);
        if unc.disturbances {
            force.start(&mut rng);
            torque.start(&mut rng);
        }
        let a = &scenario.allocation;
        let allocator =
            Allocator::new(a.allocator, &v.geometry, a.weights, a.regularization, v.speed_min, v.speed_max)?;
        let at = &scenario.attitude;
        let law = AttitudeLaw::new(at.law, at.k5, at.k6, &v.inertia);
        let n = v.geometry.len();
        let state = PlantState::at_rest(path.position(0.0), v.hover_speed(), n);
        let plant_decay = (plant.rotors.decay(0.5 * h), plant.rotors.decay(h));
        let dt = scenario.sim.control_dt();
        let duration = path.duration() + scenario.sim.settle_time;
        Ok(Self {
            plant,
            sensors,
            force,
            torque,
            disturbances: unc.disturbances,
            allocator,
            law,
            position: PositionController::new(&scenario.position, v.mass, v.gravity),
            k_m: v.k_m,
            path,
            rng,
            state,
            dt,
            substeps: scenario.sim.plant_substeps,
            decay: plant_decay,
            step: 0,
            steps_total: (duration / dt).round() as u64,
            seed,
            max_position: scenario.sim.max_position,
            max_rate: scenario.sim.max_rate,
            n_rotors: n,
        })
    }

    /// Replace the initial state (before the first step).
    pub fn set_state(&mut self, state: PlantState) {
        self.state = state;
    }

    /// Override the run length (number of control steps).
    pub fn set_steps(&mut self, steps: u64) {
        self.steps_total = steps;
    }

    /// The current plant state.
    pub fn state(&self) -> &PlantState {
        &self.state
    }

    /// The true plant of this run.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The reference path.
    pub fn path(&self) -> &WaypointPath {
        &self.path
    }

    /// The attitude law in use.
    pub fn law(&self) -> &AttitudeLaw {
        &self.law
    }

    /// Control period (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Number of control steps of the whole run.
    pub fn steps_total(&self) -> u64 {
        self.steps_total
    }

    /// Number of rotors.
    pub fn n_rotors(&self) -> usize {
        self.n_rotors
    }

    /// The seed of this run.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// True if the run has done all its steps.
    pub fn finished(&self) -> bool {
        self.step >= self.steps_total
    }

    /// One control period; returns the sample taken at its start.
    #[inline]
    pub fn step(&mut self) -> Result<Sample, SimError> {
        let t = self.step as f64 * self.dt;
        let s = self.state;
        let r_d = self.path.position(t);
        let m = self.sensors.measure(&s.r, &s.v, &s.q, &s.w, &mut self.rng);
        let pc = self.position.command(&m.r, &m.v, &r_d);
        let q_d = choose_sign(&pc.q_d, &m.q);
        let tau = self.law.torque(&m.q, &m.w, &q_d);
        let alloc = self.allocator.allocate(&Wrench::new(pc.f, tau.x, tau.y, tau.z))?;
        let cmd: RotorVector = alloc.speeds / self.k_m;
        let target = self.plant.rotors.target(&cmd);
        let sample = Sample {
            t,
            r: s.r,
            v: s.v,
            q: s.q,
            w: s.w,
            rotor: s.rotor,
            rotor_cmd: alloc.speeds,
            r_d,
            q_d,
            phi: quat::phi_quat(&s.q, &q_d),
            f: pc.f,
            tau,
            v2: self.law.v2(&s.q, &s.w, &q_d),
            saturated: alloc.status != AllocStatus::Exact,
        };
        let h = self.dt / self.substeps as f64;
        for _ in 0..self.substeps {
            if self.disturbances {
                self.force.step(&mut self.rng);
                self.torque.step(&mut self.rng);
            }
            self.plant.step_with_decay(&mut self.state, &target, h, self.decay, &self.force.value, &self.torque.value);
        }
        self.step += 1;
        self.check(t + self.dt)?;
        Ok(sample)
    }

    #[inline]
    fn check(&self, time: f64) -> Result<(), SimError> {
        let s = &self.state;
        let finite = s.r.iter().chain(s.v.iter()).chain(s.q.iter()).chain(s.w.iter()).all(|x| x.is_finite());
        let reason = if !finite {
            Some("state is not finite".to_string())
        } else if s.r.norm() > self.max_position {
            Some(format!("|r| = {:.3} m exceeds simulation.max_position = {} m", s.r.norm(), self.max_position))
        } else if s.w.norm() > self.max_rate {
            Some(format!("|w| = {:.3} rad/s exceeds simulation.max_rate = {} rad/s", s.w.norm(), self.max_rate))
        } else {
            None
        };
        match reason {
            None => Ok(()),
            Some(reason) => Err(SimError::Diverged { time, seed: self.seed, reason }),
        }
    }

    /// Run to the end, handing every sample to `observe`.
    pub fn run(&mut self, mut observe: impl FnMut(&Sample)) -> Result<PlantState, SimError> {
        while !self.finished() {
            let s = self.step()?;
            observe(&s);
        }
        Ok(self.state)
    }

    /// Run to the end and keep every sample (memory grows with the run;
    /// studies use [`Simulator::run`] with an observer instead).
    pub fn run_trace(&mut self) -> Result<Trace, SimError> {
        let mut t = Trace { samples: Vec::with_capacity(self.steps_total.saturating_sub(self.step) as usize) };
        self.run(|s| t.samples.push(*s))?;
        Ok(t)
    }

    /// Distance from the current position to the last waypoint (m).
    pub fn distance_to_end(&self) -> f64 {
        (self.state.r - self.path.end()).norm()
    }
}

/// Position of the end of the mission (m), for summaries.
pub fn mission_end(scenario: &Scenario) -> Vector3<f64> {
    *scenario.mission.waypoints.last().unwrap_or(&Vector3::zeros())
}
