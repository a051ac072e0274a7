//! The interface between a motion planner and whatever runs it (the simulator, or a boat):
//! a [`Controller`] is called once per control period with the measured own state and the
//! other vessels as observed, and returns a thrust command with its status and timing.
//! Built from a [`ScenarioContext`] (the mission: map, waypoints, start, speed, limits).

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::map::OccupancyGrid;
use crate::vessel::State;
use crate::world::{ObservedVessel, ThrustCommand};

/// Outcome of one controller call (non-convergence is a status, not an error).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "status", content = "detail")]
pub enum ControlStatus {
    /// A converged plan.
    Ok,
    /// The solver did not converge or failed; `command` is the fallback (zero thrust in the paper).
    SolverFailure(String),
    /// The controller considered its input state invalid (e.g. NaN, far off the path).
    InvalidState(String),
}

impl ControlStatus {
    /// Whether this is [`ControlStatus::Ok`].
    pub fn is_ok(&self) -> bool {
        matches!(self, ControlStatus::Ok)
    }
}

/// What a controller returns each control period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControlOutput {
    /// Thruster forces f1..f4 [N] to hold for the next period.
    pub command: ThrustCommand,
    /// Solver outcome.
    pub status: ControlStatus,
    /// Wall time of the solve [ms].
    pub solve_ms: f64,
    /// Predicted poses (x, y, psi) per stage; may be empty.
    pub predicted: Vec<[f64; 3]>,
    /// Total slack used by soft constraints (0 when all hard constraints hold or none exist).
    pub slack_used: f64,
}

impl ControlOutput {
    /// A successful output with no prediction.
    pub fn ok(command: ThrustCommand) -> Self {
        Self { command, status: ControlStatus::Ok, solve_ms: 0.0, predicted: Vec::new(), slack_used: 0.0 }
    }
}

/// A motion planner / controller for one vessel (RA-MPCC, LMPCC, BFS+NMPC, test controllers).
pub trait Controller: Send {
    /// Method name (for reports).
    fn name(&self) -> &str;
    /// Command for the next control period, given the time, the measured own state
    /// z = [x, y, psi, u, v, r, theta] (theta = the true progress integrated by the plant; a
    /// planner re-projects it on its path) and the other vessels as observed now.
    fn control(&mut self, t: f64, measured: &State, others: &[ObservedVessel]) -> ControlOutput;
}

/// Everything a controller gets at construction.
#[derive(Debug, Clone)]
pub struct ScenarioContext {
    /// Scenario name.
    pub scenario: String,
    /// Static map.
    pub map: Arc<OccupancyGrid>,
    /// Index of the controlled vessel in the scenario (0 = ego); equals its `ObservedVessel::id`.
    pub vessel_id: usize,
    /// Global path waypoints [[x, y], ...] [m].
    pub waypoints: Vec<[f64; 2]>,
    /// Reference surge speed u_ref [m/s].
    pub reference_speed: f64,
    /// Initial state.
    pub start: State,
    /// Distance to the last waypoint at which the goal counts as reached [m].
    pub goal_tolerance: f64,
    /// Control period [s].
    pub control_period: f64,
    /// Thrust limit actually applied by the plant [N] (min of the vessel's F_MAX and any
    /// saturation disturbance).
    pub thrust_limit: f64,
}
