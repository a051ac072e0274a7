//! Closed-loop canal simulator.
//!
//! Every controlled vessel (the ego, and in multi-robot scenarios other Roboats) runs its own
//! [`Controller`] at the planner rate (5 Hz, `control_period` = 0.2 s, as in the paper); the
//! plant integrates the hand-written Roboat model [`vessel::rk4_step_with`] with a finer step
//! (`plant_step` = 0.05 s) and holds each command constant over the control period (zero-order
//! hold). Controllers do not communicate: each sees every other vessel only as an
//! [`ObservedVessel`] (recorded boats with their hull size, other Roboats as 0.9 x 0.45).
//!
//! Optional, seeded disturbances ([`Disturbances`]): a constant world-frame water current, a
//! slowly varying wind-like force (Ornstein-Uhlenbeck in the world frame, applied as a body
//! force), Gaussian noise on the measured pose and velocities, and thrust saturation
//! |f_i| <= f_sat applied to the commands before they reach the plant.
//!
//! The simulator records every vessel's pose and world velocity at every plant step (so the
//! regulation metric's dt = 0.17 s threshold can be resolved) and every controller output; the
//! [`RunRecord`] is the run file written by the evaluation and everything the metrics need.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use canal_planner::geometry::wrap_angle;
use canal_planner::map::OccupancyGrid;
use canal_planner::vessel::{self, Input, State};
use canal_planner::world::{ObservedVessel, ThrustCommand, VesselKind};
pub use canal_planner::{CommandSource, ComputeModel, ControlOutput, ControlStatus, Controller, PlanWork, ScenarioContext};

use crate::limits::{self, Lower, RangeError};
use crate::progress::PathProgress;
use crate::rng::SimRng;
use crate::traffic::Track;

/// Error a controller factory returns when it cannot build a controller.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("cannot build controller `{method}`: {message}")]
pub struct FactoryError {
    /// Method name.
    pub method: String,
    /// Why.
    pub message: String,
}

/// Builds a controller for one vessel of a scenario.
pub type ControllerFactory = dyn Fn(&ScenarioContext) -> Result<Box<dyn Controller>, FactoryError> + Send + Sync;

/// Slowly varying wind-like force: an Ornstein-Uhlenbeck process per world axis around
/// `mean_force`, with stationary standard deviation `std` and time constant `time_constant`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindDisturbance {
    /// Mean world-frame force [N] (x, y).
    #[serde(default, deserialize_with = "crate::scenario::exact_len::array")]
    pub mean_force: [f64; 2],
    /// Stationary standard deviation per axis [N].
    #[serde(default)]
    pub std: f64,
    /// Correlation time [s].
    #[serde(default = "default_wind_tau")]
    pub time_constant: f64,
}

fn default_wind_tau() -> f64 {
    20.0
}

/// Gaussian measurement noise on the state the controllers receive (standard deviations).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct MeasurementNoise {
    /// Position [m] (each axis).
    #[serde(default)]
    pub position_std: f64,
    /// Heading [rad].
    #[serde(default)]
    pub heading_std: f64,
    /// Surge and sway velocity [m/s].
    #[serde(default)]
    pub velocity_std: f64,
    /// Yaw rate [rad/s].
    #[serde(default)]
    pub yaw_rate_std: f64,
}

/// Optional disturbances of a scenario (all zero/off by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Disturbances {
    /// Constant water current, world frame [m/s].
    #[serde(default, deserialize_with = "crate::scenario::exact_len::array")]
    pub current: [f64; 2],
    /// Wind-like force.
    #[serde(default)]
    pub wind: Option<WindDisturbance>,
    /// Measurement noise.
    #[serde(default)]
    pub noise: Option<MeasurementNoise>,
    /// Thrust saturation per thruster [N] (applied in addition to the vessel's 6 N limit).
    #[serde(default)]
    pub thrust_saturation: Option<f64>,
}

impl WindDisturbance {
    /// Checks every field against its range in [`crate::limits`]; `prefix` is the dotted key
    /// of this table (e.g. `disturbances.wind`) for the error.
    pub fn check_ranges(&self, prefix: &str) -> Result<(), RangeError> {
        for (i, f) in self.mean_force.iter().enumerate() {
            limits::check_magnitude(&format!("{prefix}.mean_force[{i}]"), *f, limits::MAX_WIND_FORCE, "N")?;
        }
        limits::check(&format!("{prefix}.std"), self.std, Lower::Inclusive(0.0), limits::MAX_WIND_FORCE, "N")?;
        limits::check(&format!("{prefix}.time_constant"), self.time_constant, Lower::Inclusive(limits::MIN_WIND_TIME_CONSTANT), limits::MAX_TIME_CONSTANT, "s")?;
        Ok(())
    }

    /// [`Self::check_ranges`] as a [`SimError`].
    pub fn validate(&self) -> Result<(), SimError> {
        self.check_ranges("disturbances.wind").map_err(SimError::from)
    }
}

impl MeasurementNoise {
    /// Checks every standard deviation against its range in [`crate::limits`]; `prefix` is the
    /// dotted key of this table for the error.
    pub fn check_ranges(&self, prefix: &str) -> Result<(), RangeError> {
        for (key, v, max, unit) in [
            ("position_std", self.position_std, limits::MAX_POSITION_NOISE, "m"),
            ("heading_std", self.heading_std, limits::MAX_HEADING_NOISE, "rad"),
            ("velocity_std", self.velocity_std, limits::MAX_VELOCITY_NOISE, "m/s"),
            ("yaw_rate_std", self.yaw_rate_std, limits::MAX_YAW_RATE_NOISE, "rad/s"),
        ] {
            limits::check(&format!("{prefix}.{key}"), v, Lower::Inclusive(0.0), max, unit)?;
        }
        Ok(())
    }

    /// [`Self::check_ranges`] as a [`SimError`].
    pub fn validate(&self) -> Result<(), SimError> {
        self.check_ranges("disturbances.noise").map_err(SimError::from)
    }
}

impl Disturbances {
    /// Checks every value against its range in [`crate::limits`], naming it by its key under
    /// `disturbances`.
    pub fn check_ranges(&self) -> Result<(), RangeError> {
        for (i, c) in self.current.iter().enumerate() {
            limits::check_magnitude(&format!("disturbances.current[{i}]"), *c, limits::MAX_CURRENT, "m/s")?;
        }
        limits::check("disturbances.current", self.current[0].hypot(self.current[1]), Lower::Inclusive(0.0), limits::MAX_CURRENT, "m/s (the current's speed)")?;
        if let Some(w) = &self.wind {
            w.check_ranges("disturbances.wind")?;
        }
        if let Some(n) = &self.noise {
            n.check_ranges("disturbances.noise")?;
        }
        if let Some(f) = self.thrust_saturation {
            limits::check("disturbances.thrust_saturation", f, Lower::Exclusive(0.0), vessel::F_MAX, "N (the Roboat's thrusters give at most 6 N)")?;
        }
        Ok(())
    }

    /// [`Self::check_ranges`] as a [`SimError`].
    pub fn validate(&self) -> Result<(), SimError> {
        self.check_ranges().map_err(SimError::from)
    }
}

/// Timing of the closed loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimSettings {
    /// Planner period [s] (5 Hz in the paper).
    pub control_period: f64,
    /// Plant integration step [s]; must divide the control period.
    pub plant_step: f64,
    /// The planners' compute budget model (deterministic by default).
    #[serde(default)]
    pub compute: ComputeModel,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self { control_period: 0.2, plant_step: 0.05, compute: ComputeModel::default() }
    }
}

impl SimSettings {
    /// Checks the ranges: control period in (0, 10] s, plant step in (0, control period]
    /// dividing it into at most 1000 steps, CPU slowdown finite and >= 1.
    pub fn validate(&self) -> Result<(), SimError> {
        self.substeps().map(|_| ())
    }

    /// Number of plant steps per control period, if the settings are valid (see
    /// [`Self::validate`]).
    pub fn substeps(&self) -> Result<usize, SimError> {
        limits::check("control_period", self.control_period, Lower::Exclusive(0.0), limits::MAX_CONTROL_PERIOD, "s")?;
        limits::check("plant_step", self.plant_step, Lower::Exclusive(0.0), self.control_period, "s (at most the control period)")?;
        let n = (self.control_period / self.plant_step).round();
        if ((n * self.plant_step) - self.control_period).abs() > 1e-9 {
            return Err(SimError::InvalidSetup("plant_step must divide control_period".into()));
        }
        if n > limits::MAX_SUBSTEPS as f64 {
            return Err(SimError::InvalidSetup(format!("{n} plant steps per control period: at most {}", limits::MAX_SUBSTEPS)));
        }
        let slowdown = self.compute.cpu_slowdown;
        if !(slowdown.is_finite() && slowdown >= 1.0) {
            return Err(SimError::InvalidSetup(format!("compute.cpu_slowdown = {slowdown}: expected a finite number >= 1")));
        }
        Ok(n as usize)
    }
}

/// A controlled vessel of a simulation (always a quarter-scale Roboat).
#[derive(Debug, Clone, PartialEq)]
pub struct ControlledSpec {
    /// Method name (registry key).
    pub method: String,
    /// Initial state.
    pub start: State,
    /// Global path waypoints.
    pub waypoints: Vec<[f64; 2]>,
    /// Reference speed [m/s].
    pub reference_speed: f64,
}

/// How a vessel of a simulation moves.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// Replayed recorded track.
    Recorded(Track),
    /// Runs a controller.
    Controlled(ControlledSpec),
}

/// One vessel of a simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct SimVessel {
    /// Display name.
    pub name: String,
    /// Kind.
    pub kind: VesselKind,
    /// Length over all [m].
    pub length: f64,
    /// Beam [m].
    pub width: f64,
    /// Motion.
    pub motion: Motion,
}

/// A fully instantiated simulation (a scenario with one variation applied). Vessel 0 is the ego.
#[derive(Debug, Clone)]
pub struct SimSetup {
    /// Scenario name.
    pub scenario: String,
    /// Where the map came from (path or `builtin:<name>`), for the run file.
    pub map_source: String,
    /// Static map.
    pub map: Arc<OccupancyGrid>,
    /// Vessels; index 0 must be controlled (the ego).
    pub vessels: Vec<SimVessel>,
    /// Simulated duration [s].
    pub duration: f64,
    /// Goal tolerance [m].
    pub goal_tolerance: f64,
    /// Disturbances.
    pub disturbances: Disturbances,
    /// Seed of the disturbance and noise streams.
    pub seed: u64,
    /// Variation index (for the run file).
    pub run_index: usize,
    /// Loop timing.
    pub settings: SimSettings,
}

/// Hard failures of a simulation (bad setup, a controller that cannot be built).
#[derive(Debug, Error)]
pub enum SimError {
    /// The setup is inconsistent.
    #[error("invalid simulation setup: {0}")]
    InvalidSetup(String),
    /// A controller factory failed.
    #[error(transparent)]
    Factory(#[from] FactoryError),
    /// No factory for a method.
    #[error("no controller registered for method `{0}`")]
    UnknownMethod(String),
}

impl From<RangeError> for SimError {
    fn from(e: RangeError) -> Self {
        SimError::InvalidSetup(format!("`{}` = {}", e.key, e))
    }
}

/// Static description of a vessel in a run file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VesselInfo {
    /// Index (= `ObservedVessel::id`).
    pub id: usize,
    /// Name.
    pub name: String,
    /// Kind.
    pub kind: VesselKind,
    /// Length over all [m].
    pub length: f64,
    /// Beam [m].
    pub width: f64,
    /// Method name if controlled, `None` if replayed.
    pub method: Option<String>,
    /// Global path if controlled.
    pub waypoints: Vec<[f64; 2]>,
    /// Reference speed if controlled [m/s].
    pub reference_speed: Option<f64>,
}

/// Pose and world velocity of one vessel at a sample: [x, y, psi, vx, vy]; `None` when absent.
pub type PoseSample = Option<[f64; 5]>;

/// One recorded time step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Time [s].
    pub t: f64,
    /// Per vessel (index = id).
    pub vessels: Vec<PoseSample>,
}

/// One controller call.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControlRecord {
    /// Time of the call [s].
    pub t: f64,
    /// Controlled vessel id.
    pub vessel: usize,
    /// Command as returned.
    pub command: ThrustCommand,
    /// Command as applied after saturation / sanitising.
    pub applied: ThrustCommand,
    /// Solver status.
    pub status: ControlStatus,
    /// Where the command came from (fresh plan, stale plan, zero thrust).
    #[serde(default)]
    pub source: CommandSource,
    /// Work counts of the plan.
    #[serde(default)]
    pub work: PlanWork,
    /// Solve time [ms] (wall clock, measured only). Not written to the run file, which is
    /// deterministic: the evaluation writes the times of a run to its timing file
    /// (`timing/<run>.json`, see `eval::RunTiming`).
    #[serde(skip_serializing, default)]
    pub solve_ms: f64,
    /// Slack used.
    pub slack_used: f64,
    /// The plan's predicted poses [x, y, psi] per stage (empty when the controller gives
    /// none), for replays; absent in run files written before it was recorded.
    #[serde(default)]
    pub predicted: Vec<[f64; 3]>,
}

/// Per controlled vessel outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GoalOutcome {
    /// Vessel id.
    pub vessel: usize,
    /// Time the goal was reached [s], if it was.
    pub reached_at: Option<f64>,
    /// Whether the simulation stopped integrating this vessel because its state became invalid.
    pub diverged: bool,
}

/// Everything about one run (serialised as the run file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Format tag: "ra-mpcc-run-v1".
    pub format: String,
    /// Scenario name.
    pub scenario: String,
    /// Method of the ego.
    pub method: String,
    /// Variation index.
    pub run_index: usize,
    /// Seed used.
    pub seed: u64,
    /// Map source.
    pub map: String,
    /// Sample interval [s] (the plant step).
    pub sample_interval: f64,
    /// Control period [s].
    pub control_period: f64,
    /// Goal tolerance [m].
    pub goal_tolerance: f64,
    /// Vessels (index = id).
    pub vessels: Vec<VesselInfo>,
    /// Samples at every plant step.
    pub samples: Vec<Sample>,
    /// Controller calls of all controlled vessels.
    pub controls: Vec<ControlRecord>,
    /// Goal outcome per controlled vessel.
    pub goals: Vec<GoalOutcome>,
    /// Why the run was stopped early because a state blew up (None: it was not).
    #[serde(default)]
    pub divergence: Option<Divergence>,
}

/// A controlled vessel's state became non-finite or left the physical range: the simulation
/// stops there and the run counts as failed, never as a normal (collision-free) run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Divergence {
    /// Vessel id.
    pub vessel: usize,
    /// Simulated time of the first bad state [s].
    pub t: f64,
    /// What was wrong.
    pub reason: String,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "simulation diverged: vessel {} at t = {:.2} s: {}", self.vessel, self.t, self.reason)
    }
}

/// Largest plausible speed of any vessel in a canal simulation [m/s]; a faster state has
/// diverged (the Roboat's top speed is about 1.5 m/s).
pub const DIVERGED_SPEED: f64 = 50.0;
/// Largest plausible yaw rate [rad/s].
pub const DIVERGED_YAW_RATE: f64 = 50.0;
/// Largest plausible distance from the map origin [m].
pub const DIVERGED_DISTANCE: f64 = 1.0e6;

/// Why a state is not a physical one (non-finite or beyond the `DIVERGED_*` limits), if it is not.
pub fn divergence_reason(z: &State) -> Option<String> {
    const NAMES: [&str; 7] = ["x", "y", "psi", "u", "v", "r", "theta"];
    if let Some(i) = z.iter().position(|x| !x.is_finite()) {
        return Some(format!("state component {} is {}", NAMES.get(i).unwrap_or(&"?"), z[i]));
    }
    let speed = z[3].hypot(z[4]);
    if speed > DIVERGED_SPEED {
        return Some(format!("speed {speed:.3e} m/s exceeds {DIVERGED_SPEED} m/s"));
    }
    if z[5].abs() > DIVERGED_YAW_RATE {
        return Some(format!("yaw rate {:.3e} rad/s exceeds {DIVERGED_YAW_RATE} rad/s", z[5]));
    }
    if z[0].hypot(z[1]) > DIVERGED_DISTANCE {
        return Some(format!("position ({:.3e}, {:.3e}) is more than {DIVERGED_DISTANCE:.0e} m from the origin", z[0], z[1]));
    }
    None
}

impl RunRecord {
    /// Ids of the controlled vessels.
    pub fn controlled_ids(&self) -> Vec<usize> {
        self.vessels.iter().filter(|v| v.method.is_some()).map(|v| v.id).collect()
    }
}

/// World velocity of a Roboat state.
fn world_velocity(z: &State) -> (f64, f64) {
    let (s, c) = z[2].sin_cos();
    (z[3] * c - z[4] * s, z[3] * s + z[4] * c)
}

struct ControlledRuntime {
    id: usize,
    controller: Box<dyn Controller>,
    state: State,
    progress: PathProgress,
    command: Input,
    reached_at: Option<f64>,
    diverged: bool,
    wind: [f64; 2],
    rng: SimRng,
}

impl ControlledRuntime {
    fn active(&self) -> bool {
        self.reached_at.is_none() && !self.diverged
    }
}

/// Run one simulation. `factory(method, ctx)` builds the controller of every controlled vessel.
///
/// Stops at `duration` or when every controlled vessel has reached its goal; a vessel that
/// reaches its goal (its path followed to the end, see [`crate::progress`]) leaves the scene,
/// as does a recorded vessel outside its track's time span. A controller output with
/// non-finite forces is replaced by zero thrust (and recorded as applied). A state that blows
/// up ([`divergence_reason`]) stops the run at once: the record ends there with
/// [`RunRecord::divergence`] set (and the vessel's [`GoalOutcome::diverged`]).
pub fn simulate(
    setup: &SimSetup,
    factory: &dyn Fn(&str, &ScenarioContext) -> Result<Box<dyn Controller>, SimError>,
) -> Result<RunRecord, SimError> {
    let substeps = setup.settings.substeps()?;
    setup.disturbances.validate()?;
    limits::check_duration("duration", setup.duration)?;
    if !matches!(setup.vessels.first().map(|v| &v.motion), Some(Motion::Controlled(_))) {
        return Err(SimError::InvalidSetup("vessel 0 (the ego) must be controlled".into()));
    }
    let thrust_limit = setup.disturbances.thrust_saturation.map_or(vessel::F_MAX, |f| f.min(vessel::F_MAX));
    let base_rng = SimRng::new(setup.seed);
    let mut controlled = Vec::new();
    let mut infos = Vec::new();
    for (id, v) in setup.vessels.iter().enumerate() {
        let mut info = VesselInfo {
            id,
            name: v.name.clone(),
            kind: v.kind,
            length: v.length,
            width: v.width,
            method: None,
            waypoints: Vec::new(),
            reference_speed: None,
        };
        if let Motion::Controlled(spec) = &v.motion {
            if spec.waypoints.len() < 2 {
                return Err(SimError::InvalidSetup(format!("vessel {id} ({}) needs at least 2 waypoints", v.name)));
            }
            if spec.start.iter().any(|x| !x.is_finite()) {
                return Err(SimError::InvalidSetup(format!("vessel {id} ({}) has a non-finite start state", v.name)));
            }
            let ctx = ScenarioContext {
                scenario: setup.scenario.clone(),
                map: setup.map.clone(),
                vessel_id: id,
                waypoints: spec.waypoints.clone(),
                reference_speed: spec.reference_speed,
                start: spec.start,
                goal_tolerance: setup.goal_tolerance,
                control_period: setup.settings.control_period,
                thrust_limit,
                compute: setup.settings.compute,
            };
            let progress = PathProgress::new(&spec.waypoints).map_err(|e| SimError::InvalidSetup(format!("vessel {id} ({}): path: {e}", v.name)))?;
            let controller = factory(&spec.method, &ctx)?;
            let mut rng = base_rng.fork(id as u64 + 1);
            let wind = match &setup.disturbances.wind {
                Some(w) => [w.mean_force[0] + w.std * rng.normal(), w.mean_force[1] + w.std * rng.normal()],
                None => [0.0; 2],
            };
            controlled.push(ControlledRuntime {
                id,
                controller,
                state: spec.start,
                progress,
                command: Input::zeros(),
                reached_at: None,
                diverged: false,
                wind,
                rng,
            });
            info.method = Some(spec.method.clone());
            info.waypoints = spec.waypoints.clone();
            info.reference_speed = Some(spec.reference_speed);
        }
        infos.push(info);
    }
    let h = setup.settings.plant_step;
    let n_control = (setup.duration / setup.settings.control_period).ceil() as usize;
    // Reserve for a typical run only: a huge duration must not turn into a huge allocation
    // up front (the vectors grow as the run goes).
    const RESERVE_CONTROL_PERIODS: usize = 3000;
    let reserve = n_control.min(RESERVE_CONTROL_PERIODS);
    let mut samples = Vec::with_capacity(reserve * substeps + 1);
    let mut controls = Vec::with_capacity(reserve * controlled.len());
    let mut divergence: Option<Divergence> = None;
    for c in controlled.iter_mut() {
        c.progress.update([c.state[0], c.state[1]]);
    }

    // Current poses of everyone (for observations and samples).
    let snapshot = |t: f64, controlled: &[ControlledRuntime]| -> Vec<PoseSample> {
        setup
            .vessels
            .iter()
            .enumerate()
            .map(|(id, v)| match &v.motion {
                Motion::Recorded(track) => track.sample(t).map(|s| [s.x, s.y, s.heading, s.vx, s.vy]),
                Motion::Controlled(_) => {
                    let c = controlled.iter().find(|c| c.id == id)?;
                    if !c.active() {
                        return None;
                    }
                    let (vx, vy) = world_velocity(&c.state);
                    Some([c.state[0], c.state[1], c.state[2], vx, vy])
                }
            })
            .collect()
    };

    let mut t = 0.0;
    samples.push(Sample { t, vessels: snapshot(t, &controlled) });
    for k in 0..n_control {
        t = k as f64 * setup.settings.control_period;
        let poses = snapshot(t, &controlled);
        // Controller calls (each sees the others, never itself).
        for c in controlled.iter_mut().filter(|c| c.active()) {
            let others: Vec<ObservedVessel> = poses
                .iter()
                .enumerate()
                .filter(|(id, _)| *id != c.id)
                .filter_map(|(id, p)| {
                    let p = (*p)?;
                    let v = &setup.vessels[id];
                    Some(ObservedVessel {
                        id,
                        x: p[0],
                        y: p[1],
                        heading: p[2],
                        vx: p[3],
                        vy: p[4],
                        length: v.length,
                        width: v.width,
                        kind: v.kind,
                    })
                })
                .collect();
            let mut measured = c.state;
            if let Some(n) = &setup.disturbances.noise {
                measured[0] += n.position_std * c.rng.normal();
                measured[1] += n.position_std * c.rng.normal();
                measured[2] = wrap_angle(measured[2] + n.heading_std * c.rng.normal());
                measured[3] += n.velocity_std * c.rng.normal();
                measured[4] += n.velocity_std * c.rng.normal();
                measured[5] += n.yaw_rate_std * c.rng.normal();
            }
            let out = c.controller.control(t, &measured, &others);
            let mut applied = out.command;
            if applied.iter().any(|f| !f.is_finite()) {
                applied = [0.0; 4];
            }
            for f in applied.iter_mut() {
                *f = f.clamp(-thrust_limit, thrust_limit);
            }
            c.command = Input::from_column_slice(&applied);
            controls.push(ControlRecord {
                t,
                vessel: c.id,
                command: out.command,
                applied,
                status: out.status,
                source: out.source,
                work: out.work,
                solve_ms: out.solve_ms,
                slack_used: out.slack_used,
                predicted: out.predicted,
            });
        }
        // Plant: substeps with the command held.
        for j in 0..substeps {
            let tj = t + (j + 1) as f64 * h;
            for c in controlled.iter_mut().filter(|c| c.active()) {
                if let Some(w) = &setup.disturbances.wind {
                    // Exact OU discretisation around the mean force.
                    let a = (-h / w.time_constant).exp();
                    let q = w.std * (1.0 - a * a).sqrt();
                    for ax in 0..2 {
                        c.wind[ax] = w.mean_force[ax] + a * (c.wind[ax] - w.mean_force[ax]) + q * c.rng.normal();
                    }
                }
                // World force to body surge/sway.
                let (s, co) = c.state[2].sin_cos();
                let body = [co * c.wind[0] + s * c.wind[1], -s * c.wind[0] + co * c.wind[1], 0.0];
                let next = vessel::rk4_step_with(&c.state, &c.command, h, body, setup.disturbances.current);
                if let Some(reason) = divergence_reason(&next) {
                    c.diverged = true;
                    divergence.get_or_insert(Divergence { vessel: c.id, t: tj, reason });
                    continue;
                }
                c.state = next;
                c.state[2] = wrap_angle(c.state[2]);
                let p = [c.state[0], c.state[1]];
                let theta = c.progress.update(p);
                if c.progress.at_goal(theta, p, setup.goal_tolerance) {
                    c.reached_at = Some(tj);
                }
            }
            samples.push(Sample { t: tj, vessels: snapshot(tj, &controlled) });
            // Record the goal-reaching pose once more before the vessel leaves the scene.
            if let Some(last) = samples.last_mut() {
                for c in controlled.iter().filter(|c| c.reached_at == Some(tj)) {
                    let (vx, vy) = world_velocity(&c.state);
                    last.vessels[c.id] = Some([c.state[0], c.state[1], c.state[2], vx, vy]);
                }
            }
            if divergence.is_some() {
                break;
            }
        }
        if divergence.is_some() || controlled.iter().all(|c| !c.active()) {
            break;
        }
    }
    Ok(RunRecord {
        format: "ra-mpcc-run-v1".into(),
        scenario: setup.scenario.clone(),
        method: match &setup.vessels[0].motion {
            Motion::Controlled(s) => s.method.clone(),
            Motion::Recorded(_) => String::new(),
        },
        run_index: setup.run_index,
        seed: setup.seed,
        map: setup.map_source.clone(),
        sample_interval: h,
        control_period: setup.settings.control_period,
        goal_tolerance: setup.goal_tolerance,
        vessels: infos,
        samples,
        controls,
        goals: controlled.iter().map(|c| GoalOutcome { vessel: c.id, reached_at: c.reached_at, diverged: c.diverged }).collect(),
        divergence,
    })
}
