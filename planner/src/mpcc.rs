//! The RA-MPCC planner (paper section III) and its LMPCC variant, on the generated
//! `ra_mpcc` solver (`models/ra_mpcc.py`).
//!
//! Each plan (5 Hz, as in the paper):
//! 1. check the measured state; project it on the global path to get theta_0; put the
//!    measured heading on the 2 pi branch of the guess (the simulator wraps it to (-pi, pi]);
//! 2. the initial guess: the previous plan (or the last iterate of a failed solve) shifted by
//!    one control period; with neither, the stale plan's remainder; with nothing at all, a
//!    cold start: a closed-loop rollout of the model along the path that clears the predicted
//!    vessels ([`cold_start`]);
//! 3. per stage k, the path segment containing the guess's theta_k ("pick from the previous
//!    plan": exact on each segment, and the guess moves by less than one segment per plan, so
//!    no blending is needed — `ReferencePath::stage_segments_into`);
//! 4. the nearest `MAX_OBSTACLES` vessels, classified (head-on, overtaking, crossing; priority
//!    by kind, length or the crossing rule) and predicted with constant velocity to t + k tau;
//! 5. per stage and disc, half-planes from the occupancy grid around the guess's disc
//!    positions (nearest occupied points, `static_obstacles.rs`);
//! 6. rows that cannot matter in this plan (empty obstacle slots, filler half-planes, a vessel
//!    or a quay more than `row_activation_distance` from the guess) get infinite bounds, which
//!    removes them, their slacks and their complementarity pairs from the interior-point
//!    method; the solution is checked against every removed row afterwards;
//! 7. solve the SQP within the deterministic budget ([`PlannerSettings::budget_iterations`]);
//!    on failure the command comes from the [`FallbackPolicy`]: the remainder of the last
//!    feasible plan while it clears the current predictions, else zero thrust.
//!
//! LMPCC is the same problem with the Gaussian centred on the obstacle (c = d = 0) and no
//! right-of-way cost: only run-time parameters differ ([`Method::Lmpcc`]).

mod cold_start;
mod seamanship;
mod stale;

pub use cold_start::{quay_clearance, ColdStartChoice, PredictedVessel};
pub use seamanship::{give_way_speed, giving_way_at, lane_offset_at, lane_request, ComfortDistance, GiveWaySpeed, LaneDecision, LaneInput, LaneRequest, Seamanship};

use std::sync::Arc;
use std::time::Instant;

use mpc_runtime::sqp::{OcpProblem, SqpError, SqpReport, SqpSettings, SqpSolver, SqpStatus, WorkBudget};
use thiserror::Error;

use crate::controller::{CommandSource, ComputeModel, ControlOutput, ControlStatus, Controller, PlanWork, ScenarioContext};
use crate::geometry::wrap_angle;
use crate::map::OccupancyGrid;
use crate::path::{PathError, ReferencePath, SegmentCoeffs};
use crate::regulation::{RegulationError, RegulationParams};
use crate::situation::{assess_with_previous, Encounter, Kinematics, Region};
use crate::solvers::ra_mpcc;
use crate::static_obstacles::{halfplanes_for_disc, HalfPlane, HalfPlaneError, HalfPlaneSettings};
use crate::vessel::{self, State};
use crate::world::{ObservedVessel, ThrustCommand};
use cold_start::ColdStartInput;
use stale::StalePlan;

/// Obstacle slots of the planner model.
pub const MAX_OBSTACLES: usize = 6;
/// Half-planes per disc of the planner model.
pub const HALFPLANES_PER_DISC: usize = 3;
/// Footprint discs of the Roboat.
const DISCS: usize = 3;
const N: usize = ra_mpcc::N;
const NX: usize = ra_mpcc::NX;
const NU: usize = ra_mpcc::NU;
const THETA: usize = ra_mpcc::state::THETA;
const PSI: usize = ra_mpcc::state::PSI;

/// Lateral spread factor h of RA-MPCC's J_HO Gaussian (sigma_y = h (b_o + r_disc)): 1.25, the
/// tuning procedure's choice.
///
/// The tuning procedure (`ra-mpcc tune`, `sim/src/tuning.rs`) on the tuning suite
/// `scenarios/tuning/` (20 encounters with mirrors in two canals and an open-water basin, 2 runs
/// each; never a test suite), with the seamanship criterion (the comfort-distance shortfall at
/// the closest points of approach) after the right-handed violations, chooses h = 1.25 for
/// RA-MPCC: 0 collisions, 0 goals missed and 0 right-handed violations as at h = 1, and 3.97 m of
/// comfort shortfall over the 40 runs against 5.71 m at 1; 1.5 (the former default) has 2
/// right-handed violations and 4.00 m. The open-water overtake that failed the seamanship test
/// with 1.25 before (0.66 m of its 1.02 m comfort distance) lost its lane offset when the ego came
/// abeam, not for want of spread: the held overtaking decision now carries the pass (see the
/// lane decisions in `Planner::plan`), and every seamanship test passes with 1.25.
pub const RA_MPCC_SPREAD_H: f64 = 1.25;

/// Lateral spread factor h of LMPCC's J_HO Gaussian: 1, the tuning procedure's choice for
/// LMPCC on the same tuning suite, tuned on LMPCC's own runs (18 right-handed violations for
/// h = 0.5-1.25, 19 for 1.5, 18-20 and 2 goals missed for 2-4.8; among those with 18 the
/// smallest comfort shortfall, 33.4 m over the 40 runs against 35.0 m at 0.75 and 35.9 m at
/// 1.25; LMPCC has no seamanship terms). See [`RA_MPCC_SPREAD_H`].
pub const LMPCC_SPREAD_H: f64 = 1.0;

/// The default h of `method` ([`RA_MPCC_SPREAD_H`], [`LMPCC_SPREAD_H`]).
pub const fn planner_spread_h(method: Method) -> f64 {
    match method {
        Method::RaMpcc => RA_MPCC_SPREAD_H,
        Method::Lmpcc => LMPCC_SPREAD_H,
    }
}

/// The deterministic per-plan budget at K = 1: the modelled time of the plan's solves on the
/// reference computer (the 2-core 2.6 GHz Xeon of the README), from its work counts.
///
/// Unit costs [ms]: one SQP iteration (linearisation with the exact Hessians of 21 stages and
/// the QP assembly) 0.30, one interior-point iteration (a Riccati factorisation and solve)
/// 0.14, one line-search trial point (dynamics, cost and constraints of every stage) 0.05.
/// They reproduce the quiet-machine evaluation of `0b20536` (median plan: 2 SQP and 9
/// interior-point iterations, 1.8 ms; the longest: 40 and 653, 105.8 ms) with a margin of
/// about 10 %; `bench planner` prints the unit costs it measures, to check them on another
/// machine. The limit, 40 ms, keeps the worst plan with the planner's own work around the
/// solve (projection, guess, half-plane search, parameters, about 1 ms) under 50 ms on the
/// reference computer by construction; `PlannerSettings::budget_work` divides it by K.
pub const PLAN_WORK_BUDGET: WorkBudget = WorkBudget { limit: 40.0, per_iteration: 0.30, per_qp_iteration: 0.14, per_trial: 0.05, min_qp_iterations: MIN_QP_ITERATIONS };

/// Which planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Method {
    /// Regulations-aware MPCC (J_HO shifted to the obstacle's starboard and bow, J_RoW).
    RaMpcc,
    /// LMPCC (Brito et al. 2019): repulsive Gaussian centred on the obstacle, no RoW cost.
    Lmpcc,
}

impl Method {
    /// Method name used in reports and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::RaMpcc => "ra-mpcc",
            Method::Lmpcc => "lmpcc",
        }
    }
}

/// Tracking, speed and input weights (eq. 5); defaults from `bench_problem.md`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Weights {
    /// Contour error weight Qc.
    pub q_c: f64,
    /// Lag error weight Ql.
    pub q_l: f64,
    /// Surge speed weight Qv.
    pub q_v: f64,
    /// Surge thrust weight Qf (f1, f2).
    pub q_f: f64,
    /// Sway thrust weight Qs (f3, f4).
    pub q_s: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Weights { q_c: 1.0, q_l: 2.0, q_v: 12.0, q_f: 0.05, q_s: 1.0 }
    }
}

/// What the planner commands after a failed or over-budget solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum FallbackPolicy {
    /// Fail operational: keep executing the remainder of the last feasible plan (zero-order
    /// hold of its inputs, for at most its horizon) while its predicted trajectory clears the
    /// current predictions of the other vessels and the quays; zero thrust only when no such
    /// remainder exists. The next solve is warm-started, never cold while a plan exists.
    #[default]
    StalePlan,
    /// The paper's rule (section IV-A): zero thrust, and the next plan starts cold.
    ZeroThrust,
}

/// The initial guess of a plan that has no previous plan to start from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum ColdStartPolicy {
    /// A closed-loop rollout along the path that clears the predicted vessels ([`ColdStartChoice`]).
    #[default]
    PathRollout,
    /// The model rolled out with zero thrust from the measured state (`bench_problem.md`).
    ZeroThrustRollout,
}

/// Planner settings. `Default` is RA-MPCC at the paper's 5 Hz.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerSettings {
    /// RA-MPCC or LMPCC.
    pub method: Method,
    /// Regulation cost shape (overridden with [`RegulationParams::lmpcc`] for LMPCC by
    /// [`PlannerSettings::for_method`]).
    pub regulation: RegulationParams,
    /// Cost weights.
    pub weights: Weights,
    /// Comfort passing distance and lane decision (issue 13; `mpcc/seamanship.rs`);
    /// [`Seamanship::off`] for LMPCC and [`PlannerSettings::paper`].
    pub seamanship: Seamanship,
    /// Reference surge speed u_ref [m/s].
    pub reference_speed: f64,
    /// Give the solver the speed parameter that makes the open-water optimum equal
    /// `reference_speed` (see [`PlannerSettings::speed_parameter`]); false: the paper's u_ref
    /// as is, which cruises at 1.12 m/s for 1.2 m/s.
    pub compensate_cruise_speed: bool,
    /// Collision safety margin delta [m] (eqs. 10-11).
    pub delta: f64,
    /// Planning period [s] (0.2 s = 5 Hz).
    pub control_period: f64,
    /// Vessels farther than this are not given to the solver [m].
    pub obstacle_range: f64,
    /// Half window of the path projection around the previous theta [m].
    pub projection_window: f64,
    /// Thrust limit of the command [N] (the model bounds are 6 N).
    pub thrust_limit: f64,
    /// Half-plane search around each predicted disc.
    pub halfplanes: HalfPlaneSettings,
    /// A collision row whose vessel or half-plane is farther than this from the guess's disc
    /// at that stage (beyond the margin) is removed from the QP (infinite bounds) [m]; the
    /// solution is checked against it afterwards (and re-solved with it if it is violated).
    pub row_activation_distance: f64,
    /// A plan that hit an iteration or time limit is still used when its dynamics defect and
    /// hard-bound violation are below this (inf-norm).
    pub feasibility_tol: f64,
    /// After a failed or over-budget solve.
    pub fallback: FallbackPolicy,
    /// The guess when there is no plan to start from.
    pub cold_start: ColdStartPolicy,
    /// After a failed solve whose last iterate is dynamically consistent (defect below
    /// `resume_tol`), warm-start the next solve from that iterate rather than from the stale
    /// plan: the work already done is kept, so a plan that needs more iterations than one
    /// period's budget converges over two periods instead of failing again from the same point.
    pub resume_failed_iterate: bool,
    /// Dynamics defect (inf-norm) below which a failed iterate is resumed.
    pub resume_tol: f64,
    /// The compute model: `cpu_slowdown` divides the SQP-iteration budget; `wall_clock_limit`
    /// also applies `sqp.max_time`.
    pub compute: ComputeModel,
    /// SQP settings. `max_iter` is the per-plan iteration budget on the reference machine
    /// (divided by `compute.cpu_slowdown`); `max_time` is the real-time limit of a deployment,
    /// used only with `compute.wall_clock_limit`.
    pub sqp: SqpSettings,
}

impl PlannerSettings {
    /// Defaults for `method` (LMPCC gets the centred, RoW-free regulation parameters).
    pub fn for_method(method: Method) -> Self {
        let base = match method {
            Method::RaMpcc => RegulationParams::default(),
            Method::Lmpcc => RegulationParams::lmpcc(),
        };
        // The lateral spread h tuned per method on the tuning suite: see `planner_spread_h`.
        let regulation = RegulationParams { h: planner_spread_h(method), ..base };
        let sqp = SqpSettings {
            // The deterministic budget: warm-started plans need 2-6 iterations; 40 covers the
            // cold starts and re-plans after a vessel appears. The wall-clock limit applies
            // only with `compute.wall_clock_limit` (a boat, or an evaluation that asks for it).
            max_iter: 40,
            max_time: Some(std::time::Duration::from_millis(150)),
            work_budget: Some(PLAN_WORK_BUDGET),
            ..SqpSettings::default()
        };
        // Seamanship is part of the regulations-aware planner; LMPCC stays the paper's baseline.
        let seamanship = match method {
            Method::RaMpcc => Seamanship::default(),
            Method::Lmpcc => Seamanship::off(),
        };
        PlannerSettings {
            method,
            regulation,
            seamanship,
            weights: Weights::default(),
            reference_speed: 1.2,
            compensate_cruise_speed: true,
            delta: 0.2,
            control_period: 0.2,
            obstacle_range: 60.0,
            projection_window: 5.0,
            thrust_limit: vessel::F_MAX,
            halfplanes: HalfPlaneSettings::default(),
            row_activation_distance: 5.0,
            feasibility_tol: 1e-4,
            fallback: FallbackPolicy::StalePlan,
            cold_start: ColdStartPolicy::PathRollout,
            resume_failed_iterate: true,
            resume_tol: 1e-2,
            compute: ComputeModel::default(),
            sqp,
        }
    }

    /// The paper's configuration for replication: zero-thrust fallback and cold restart,
    /// u_ref given to the solver as is.
    pub fn paper(method: Method) -> Self {
        Self { fallback: FallbackPolicy::ZeroThrust, resume_failed_iterate: false, compensate_cruise_speed: false, seamanship: Seamanship::off(), ..Self::for_method(method) }
    }

    /// The modelled-time budget of a plan's solves: `sqp.work_budget` with its limit divided
    /// by `compute.cpu_slowdown` (see [`PLAN_WORK_BUDGET`]).
    pub fn budget_work(&self) -> Option<WorkBudget> {
        self.sqp.work_budget.map(|b| b.scaled(self.compute.cpu_slowdown))
    }

    /// SQP iterations allowed per plan: `sqp.max_iter / compute.cpu_slowdown`, at least 1.
    /// Deterministic: a plan's work never depends on the host's speed or load.
    pub fn budget_iterations(&self) -> usize {
        ((self.sqp.max_iter as f64 / self.compute.cpu_slowdown).floor() as usize).max(1)
    }

    /// The SQP settings the solver runs with: the scaled iteration budget, and `max_time` only
    /// with the wall-clock limit.
    pub fn effective_sqp(&self) -> SqpSettings {
        SqpSettings {
            max_iter: self.budget_iterations(),
            max_time: if self.compute.wall_clock_limit { self.sqp.max_time } else { None },
            work_budget: self.budget_work(),
            ..self.sqp
        }
    }

    /// The surge-speed parameter given to the solver. In open water the stage cost in surge is
    /// `Qv (u_ref - u)^2 + Qf (f1^2 + f2^2)` and holding speed u against the drag D_u u needs
    /// f1 = f2 = D_u u / 2, so the optimum is `u* = Qv u_ref / (Qv + Qf D_u^2 / 2)`: 1.116 m/s
    /// for u_ref = 1.2 with the paper's weights (Qv = 12, Qf = 0.05, D_u = 6). The lag error
    /// does not change it (theta' = u keeps it at zero on a straight path). Compensated, the
    /// parameter is `u_ref (Qv + Qf D_u^2 / 2) / Qv` and the ego cruises at u_ref.
    pub fn speed_parameter(&self) -> f64 {
        let w = &self.weights;
        if self.compensate_cruise_speed && w.q_v > 0.0 {
            self.reference_speed * (w.q_v + w.q_f * vessel::D[0] * vessel::D[0] / 2.0) / w.q_v
        } else {
            self.reference_speed
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), PlannerError> {
        let pos = |name: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(PlannerError::InvalidSetting { name, value: v })
            }
        };
        pos("reference_speed", self.reference_speed)?;
        pos("control_period", self.control_period)?;
        pos("obstacle_range", self.obstacle_range)?;
        pos("projection_window", self.projection_window)?;
        pos("thrust_limit", self.thrust_limit)?;
        pos("feasibility_tol", self.feasibility_tol)?;
        pos("resume_tol", self.resume_tol)?;
        pos("row_activation_distance", self.row_activation_distance)?;
        if !(self.compute.cpu_slowdown.is_finite() && self.compute.cpu_slowdown >= 1.0) {
            return Err(PlannerError::InvalidSetting { name: "compute.cpu_slowdown", value: self.compute.cpu_slowdown });
        }
        if !(self.delta.is_finite() && self.delta >= 0.0) {
            return Err(PlannerError::InvalidSetting { name: "delta", value: self.delta });
        }
        let w = &self.weights;
        for (name, v) in [("q_c", w.q_c), ("q_l", w.q_l), ("q_v", w.q_v), ("q_f", w.q_f), ("q_s", w.q_s)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(PlannerError::InvalidSetting { name, value: v });
            }
        }
        self.regulation.validate()?;
        self.seamanship.validate().map_err(|(name, value)| PlannerError::InvalidSetting { name, value })?;
        self.halfplanes.validate()?;
        self.sqp.validate()?;
        self.effective_sqp().validate()?;
        Ok(())
    }
}

impl Default for PlannerSettings {
    fn default() -> Self {
        Self::for_method(Method::RaMpcc)
    }
}

/// Hard failures building a planner (a failing plan is a status, not an error).
#[derive(Debug, Error)]
pub enum PlannerError {
    /// The global path is unusable.
    #[error("global path: {0}")]
    Path(#[from] PathError),
    /// A setting is out of range.
    #[error("planner setting `{name}` = {value} is out of range")]
    InvalidSetting {
        /// Field name.
        name: &'static str,
        /// Value given.
        value: f64,
    },
    /// Regulation parameters invalid.
    #[error("regulation parameters: {0}")]
    Regulation(#[from] RegulationError),
    /// Half-plane settings invalid.
    #[error("half-plane settings: {0}")]
    HalfPlanes(#[from] HalfPlaneError),
    /// Solver construction failed.
    #[error("solver: {0}")]
    Solver(#[from] SqpError),
    /// The generated model lacks a constraint row the planner sets.
    #[error("model `ra_mpcc` has no constraint row `{0}`")]
    MissingRow(String),
}

/// Why a plan produced no usable trajectory (a status, carried by [`PlanStatus`]).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlanFailure {
    /// The SQP-iteration budget ran out before a feasible iterate was reached.
    #[error("over budget: {iterations} SQP iterations (budget {budget}) without a feasible iterate (dynamics {res_eq:.1e}, bounds {res_ineq:.1e})")]
    OverBudget {
        /// SQP iterations done.
        iterations: usize,
        /// The budget.
        budget: usize,
        /// Dynamics defect of the last iterate.
        res_eq: f64,
        /// Hard-bound violation of the last iterate.
        res_ineq: f64,
    },
    /// The wall-clock limit (deployment mode) stopped the SQP before a feasible iterate.
    #[error("wall-clock limit after {iterations} SQP iterations without a feasible iterate (dynamics {res_eq:.1e}, bounds {res_ineq:.1e})")]
    WallClock {
        /// SQP iterations done.
        iterations: usize,
        /// Dynamics defect of the last iterate.
        res_eq: f64,
        /// Hard-bound violation of the last iterate.
        res_ineq: f64,
    },
    /// The SQP stopped for another reason (QP failure, infeasible linearisation, line search).
    #[error("SQP status {status:?} after {iterations} iterations (dynamics {res_eq:.1e}, bounds {res_ineq:.1e})")]
    NotConverged {
        /// The SQP's status.
        status: SqpStatus,
        /// SQP iterations done.
        iterations: usize,
        /// Dynamics defect of the last iterate.
        res_eq: f64,
        /// Hard-bound violation of the last iterate.
        res_ineq: f64,
    },
    /// A hard solver error (non-finite kernel output, bad data); the message of the
    /// [`SqpError`].
    #[error("solver error: {0}")]
    Solver(String),
    /// The half-plane search failed.
    #[error("half-planes: {0}")]
    HalfPlanes(#[from] HalfPlaneError),
}

impl From<SqpError> for PlanFailure {
    fn from(e: SqpError) -> Self {
        PlanFailure::Solver(e.to_string())
    }
}

impl From<mpc_runtime::KernelError> for PlanFailure {
    fn from(e: mpc_runtime::KernelError) -> Self {
        PlanFailure::Solver(format!("parameters: {e:?}"))
    }
}

/// Outcome of one plan.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanStatus {
    /// A usable plan (converged, or stopped at a limit with a feasible iterate); the command is
    /// its first input.
    Ok,
    /// No usable plan; the command is the fallback (see [`Plan::source`]).
    SolverFailure(PlanFailure),
    /// The measured state was not finite; the command is the fallback.
    InvalidState(String),
}

/// One observed vessel as the planner saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleAssessment {
    /// The vessel's id.
    pub id: usize,
    /// Both views and the priority.
    pub encounter: Encounter,
    /// Whether it was given to the solver (one of the nearest `MAX_OBSTACLES` within range).
    pub in_solver: bool,
    /// Whether the ego gives way to it (RA-MPCC applies J_RoW): a priority vessel by kind or
    /// length until it is past and clear ([`past_and_clear`]), or by the crossing rule with a
    /// risk of collision ([`crossing_risk`]).
    pub give_way: bool,
}

/// CPA below this many times the sum of the two lengths (plus [`CROSSING_RISK_MARGIN`]) is a
/// risk of collision for the crossing rule ([`crossing_risk`]).
pub const CROSSING_RISK_LENGTHS: f64 = 1.5;
/// Added to the CPA threshold of [`crossing_risk`] [m].
pub const CROSSING_RISK_MARGIN: f64 = 1.0;

/// Whether a vessel crossing from starboard becomes a give-way case: COLREG rule 15 binds two
/// vessels "crossing so as to involve risk of collision", and rule 7 judges that risk from the
/// closest point of approach. With constant velocities, the vessels have not yet passed
/// (TCPA >= 0) and the CPA is below `CROSSING_RISK_LENGTHS` x (both lengths) +
/// `CROSSING_RISK_MARGIN` (3.7 m for two Roboats, 11.4 m for a 6 m motorboat and the ego).
/// The planner then holds the give-way while the crossing geometry lasts.
///
/// Without it, a crossing vessel whose track passes well clear still made the ego give way:
/// at the `four_roboats_junction` a Roboat leaving the side arm stopped in the mouth of the
/// arm for a Roboat that would pass 10 m away (CPA) and for one turning into that arm, whose
/// right-of-way band then swept over it as it turned; it had to back off, and waited more
/// than 20 s (stuck), with plans of 40 SQP iterations.
pub fn crossing_risk(ego: &Kinematics, other: &ObservedVessel) -> bool {
    let (px, py) = (other.x - ego.x, other.y - ego.y);
    let (vx, vy) = (other.vx - ego.vx, other.vy - ego.vy);
    let v2 = vx * vx + vy * vy;
    let tcpa = if v2 > 1e-12 { -(px * vx + py * vy) / v2 } else { 0.0 };
    if tcpa < 0.0 {
        return false;
    }
    let cpa = (px + vx * tcpa).hypot(py + vy * tcpa);
    cpa < close_quarters(other)
}

/// The close-quarters distance of [`crossing_risk`] and [`past_and_clear`]: 1.5 x the two
/// lengths + 1 m \[m\].
fn close_quarters(other: &ObservedVessel) -> f64 {
    CROSSING_RISK_LENGTHS * (other.length + vessel::LENGTH) + CROSSING_RISK_MARGIN
}

/// Whether a vessel is past and clear (COLREG 8(d), 13(d): "finally past and clear"): the
/// two have passed their closest point of approach (constant velocities: the range is
/// opening) and are farther apart than the close-quarters distance of [`crossing_risk`].
///
/// The ego stops giving way to a priority vessel (by kind or length) that is past and clear:
/// J_RoW keeps the ego out of the long band ahead of a priority vessel, which is right while
/// the two approach each other, but after overtaking a slow rowing boat the ego runs ahead of
/// it on the same track; the band (sigma 33.6 m along the rowing boat's heading) then follows
/// the ego, and as the boat's heading swung by 0.1 rad the band swept sideways onto the ego,
/// which was pushed 4.5 m off its path 35 m ahead of the boat and missed its goal
/// (`ow_three_vessels`, every run). The give-way engages again only with a new risk of
/// collision (the vessel closes in again to a CPA below the close-quarters distance).
pub fn past_and_clear(ego: &Kinematics, other: &ObservedVessel) -> bool {
    let (px, py) = (other.x - ego.x, other.y - ego.y);
    let (vx, vy) = (other.vx - ego.vx, other.vy - ego.vy);
    px * vx + py * vy > 0.0 && px.hypot(py) > close_quarters(other)
}

/// Everything one plan produced.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Thrust command f1..f4 [N] to hold for the next period.
    pub command: ThrustCommand,
    /// Outcome.
    pub status: PlanStatus,
    /// Where the command came from (this plan, the stale remainder, zero thrust).
    pub source: CommandSource,
    /// Predicted poses (x, y, psi) for stages 0..=N (empty after a failure).
    pub predicted: Vec<[f64; 3]>,
    /// Situation and priority of every observed vessel.
    pub obstacles: Vec<ObstacleAssessment>,
    /// SQP report of this plan's solve (default when the solver was not reached; the report
    /// of the failed attempt after a failure).
    pub report: SqpReport,
    /// SQP and QP iterations of this plan (both solves when a removed row had to be restored).
    pub work: PlanWork,
    /// The cold-start guess, when this plan started cold.
    pub cold_start: Option<ColdStartChoice>,
    /// Collision rows removed from the QP (summed over stages).
    pub rows_removed: usize,
    /// Wall time of the whole plan (assembly + solve) [ms].
    pub plan_ms: f64,
    /// Wall time of the SQP alone [ms].
    pub solve_ms: f64,
    /// Largest slack of the softened collision constraints in the plan [m-ish, row units].
    pub max_slack: f64,
}

/// Where the next solve starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Guess {
    /// The solver's iterate (a solution or a resumable failed iterate), shifted one period.
    ShiftIterate,
    /// The stale plan's remainder.
    StalePlan,
    /// A cold-start rollout.
    Cold,
}

/// Row indices of the collision constraints in the model (the same order in h and h_N).
#[derive(Debug, Clone)]
struct RowMap {
    /// `ellipse[obs=i,disc=j]`.
    ellipse: [[usize; DISCS]; MAX_OBSTACLES],
    /// `halfplane[w=w,disc=j]`.
    halfplane: [[usize; DISCS]; HALFPLANES_PER_DISC],
    /// Per row: one of the above (only those are ever removed).
    collision: Vec<bool>,
}

impl RowMap {
    fn from_model() -> Result<Self, PlannerError> {
        let find = |name: String| -> Result<usize, PlannerError> {
            let stage = ra_mpcc::INFO.stage_constraints.iter().position(|c| c.name == name);
            let terminal = ra_mpcc::INFO.terminal_constraints.iter().position(|c| c.name == name);
            match (stage, terminal) {
                (Some(a), Some(b)) if a == b => Ok(a),
                _ => Err(PlannerError::MissingRow(name)),
            }
        };
        let mut m = RowMap { ellipse: [[0; DISCS]; MAX_OBSTACLES], halfplane: [[0; DISCS]; HALFPLANES_PER_DISC], collision: vec![false; ra_mpcc::NH.max(ra_mpcc::NH_E)] };
        for i in 0..MAX_OBSTACLES {
            for j in 0..DISCS {
                m.ellipse[i][j] = find(format!("ellipse[obs={i},disc={j}]"))?;
            }
        }
        for w in 0..HALFPLANES_PER_DISC {
            for j in 0..DISCS {
                m.halfplane[w][j] = find(format!("halfplane[w={w},disc={j}]"))?;
            }
        }
        for &r in m.ellipse.iter().flatten().chain(m.halfplane.iter().flatten()) {
            m.collision[r] = true;
        }
        Ok(m)
    }
}

/// The RA-MPCC / LMPCC planner.
pub struct Planner {
    settings: PlannerSettings,
    solver: SqpSolver<ra_mpcc::Kernels>,
    problem: OcpProblem,
    path: ReferencePath,
    map: Arc<OccupancyGrid>,
    /// Where the next solve starts.
    guess: Guess,
    theta: f64,
    /// Whether `theta` comes from a previous plan (projection near it) or not (global search).
    theta_known: bool,
    params: Vec<f64>,
    segments: Vec<SegmentCoeffs>,
    planes: Vec<HalfPlane>,
    rows: RowMap,
    /// The model's bounds of h_k / h_N per stage (stage-major), before any row is removed.
    model_lh: Vec<f64>,
    model_uh: Vec<f64>,
    /// Per stage, whether each row is in the QP of the current plan.
    row_on: Vec<bool>,
    stale: StalePlan,
    /// Scratch: guess states / inputs, constraint values.
    gx: Vec<f64>,
    gu: Vec<f64>,
    xu: Vec<f64>,
    h: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
    predicted_vessels: Vec<PredictedVessel>,
    /// Vessels the ego gives way to by the crossing rule (engaged with a risk of collision,
    /// held while the crossing lasts).
    crossing_give_way: Vec<usize>,
    /// Priority vessels (by kind or length) that were past and clear at the last plan: no
    /// give-way until a new risk of collision ([`past_and_clear`]).
    priority_released: Vec<usize>,
    /// Vessels crossing from port that the ego stands on for and keeps the comfort distance
    /// to (until past and clear).
    stand_on_comfort: Vec<usize>,
    /// Conservative running estimate of one interior-point iteration's wall time [ms] (for the
    /// per-QP cap in wall-clock mode).
    ipm_ms_estimate: f64,
    /// Each vessel's encounter at the previous plan (id, encounter): the situation classes'
    /// hysteresis (`situation::classify_with_previous`).
    previous: Vec<(usize, Encounter)>,
    /// Lane requests of the current plan (scratch).
    lane: Vec<LaneRequest>,
    /// Each vessel's passing decision (id, decision), kept until its lane request has ramped
    /// out after the pass.
    decisions: Vec<(usize, LaneDecision)>,
    name: String,
}

impl Planner {
    /// A planner for the global path through `waypoints` on `map`.
    pub fn new(waypoints: &[[f64; 2]], map: Arc<OccupancyGrid>, settings: PlannerSettings) -> Result<Self, PlannerError> {
        settings.validate()?;
        let path = ReferencePath::from_waypoints(waypoints)?;
        let solver = SqpSolver::new(ra_mpcc::Kernels::new(), settings.effective_sqp())?;
        let problem = OcpProblem::new(&ra_mpcc::INFO)?;
        let (nh, nh_e) = (ra_mpcc::NH, ra_mpcc::NH_E);
        let mut model_lh = Vec::with_capacity(N * nh + nh_e);
        let mut model_uh = Vec::with_capacity(N * nh + nh_e);
        for k in 0..=N {
            let (lb, ub) = problem.constraint_bounds(k);
            model_lh.extend_from_slice(lb);
            model_uh.extend_from_slice(ub);
        }
        Ok(Planner {
            settings,
            solver,
            problem,
            path,
            map,
            guess: Guess::Cold,
            theta: 0.0,
            theta_known: false,
            params: vec![0.0; ra_mpcc::NP],
            segments: vec![placeholder_segment(); N + 1],
            planes: vec![HalfPlane::inactive([0.0, 0.0], 100.0); HALFPLANES_PER_DISC],
            rows: RowMap::from_model()?,
            row_on: vec![true; N * nh + nh_e],
            model_lh,
            model_uh,
            stale: StalePlan::new(N, ra_mpcc::TAU),
            gx: vec![0.0; (N + 1) * NX],
            gu: vec![0.0; N * NU],
            xu: Vec::with_capacity(NX + NU),
            h: vec![0.0; nh.max(nh_e)],
            lb: vec![0.0; nh.max(nh_e)],
            ub: vec![0.0; nh.max(nh_e)],
            predicted_vessels: Vec::with_capacity(MAX_OBSTACLES),
            crossing_give_way: Vec::new(),
            priority_released: Vec::new(),
            stand_on_comfort: Vec::new(),
            ipm_ms_estimate: 1.0,
            previous: Vec::new(),
            lane: Vec::new(),
            decisions: Vec::new(),
            name: settings.method.name().to_string(),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &PlannerSettings {
        &self.settings
    }

    /// The global path.
    pub fn path(&self) -> &ReferencePath {
        &self.path
    }

    /// The SQP solver (its iterate, iteration log and settings).
    pub fn solver(&self) -> &SqpSolver<ra_mpcc::Kernels> {
        &self.solver
    }

    /// The problem data of the last plan (parameters, bounds with the removed rows).
    pub fn problem(&self) -> &OcpProblem {
        &self.problem
    }

    /// Changes the compute model from the next plan on (a host whose speed or load changed,
    /// or a test).
    pub fn set_compute(&mut self, compute: ComputeModel) -> Result<(), PlannerError> {
        let settings = PlannerSettings { compute, ..self.settings };
        settings.validate()?;
        self.solver.set_settings(settings.effective_sqp())?;
        self.settings = settings;
        Ok(())
    }

    /// Forgets the previous plan and the stale plan: the next plan starts cold.
    pub fn reset(&mut self) {
        self.previous.clear();
        self.decisions.clear();
        self.guess = Guess::Cold;
        self.theta_known = false;
        self.stale.forget();
        self.crossing_give_way.clear();
        self.priority_released.clear();
        self.stand_on_comfort.clear();
    }

    /// Interior-point iterations allowed per QP: `sqp.qp.max_iter`, and with the wall-clock
    /// limit at most what fits in half the limit at the running estimate of one iteration's
    /// time, so that a single SQP iteration cannot overrun the limit by more than that.
    pub fn qp_iteration_cap(&self) -> usize {
        let cap = self.settings.sqp.qp.max_iter;
        match (self.settings.compute.wall_clock_limit, self.settings.sqp.max_time) {
            (true, Some(limit)) => {
                let fit = (0.5 * limit.as_secs_f64() * 1e3 / self.ipm_ms_estimate.max(1e-3)).floor() as usize;
                fit.clamp(MIN_QP_ITERATIONS.min(cap), cap)
            }
            _ => cap,
        }
    }

    /// Plans from the measured state `z` (theta is re-projected on the path) among `others`.
    pub fn plan(&mut self, z: &State, others: &[ObservedVessel]) -> Plan {
        let t_start = Instant::now();
        let ego = Kinematics::from_ego_state(z);
        let mut obstacles: Vec<ObstacleAssessment> = others
            .iter()
            .filter(|o| o.x.is_finite() && o.y.is_finite() && o.heading.is_finite() && o.vx.is_finite() && o.vy.is_finite())
            .map(|o| {
                let previous = self.previous.iter().find(|(id, _)| *id == o.id).map(|(_, e)| e);
                let encounter = assess_with_previous(&ego, o, previous);
                let p = &encounter.priority;
                // Once engaged, the crossing give-way holds while the crossing lasts (rule 8:
                // until the other is finally past and clear), even when the ego's own action
                // has removed the risk; otherwise giving way would switch itself off.
                let crossing = p.by_crossing && (self.crossing_give_way.contains(&o.id) || crossing_risk(&ego, o));
                // A priority vessel (by kind or length) is given way to until it is past and
                // clear; once released, again only with a new risk of collision.
                let rank = (p.by_kind || p.by_length) && if self.priority_released.contains(&o.id) { crossing_risk(&ego, o) } else { !past_and_clear(&ego, o) };
                ObstacleAssessment { id: o.id, encounter, in_solver: false, give_way: rank || crossing }
            })
            .collect();
        self.previous.clear();
        self.previous.extend(obstacles.iter().map(|a| (a.id, a.encounter)));
        self.priority_released.clear();
        self.priority_released.extend(obstacles.iter().filter(|o| (o.encounter.priority.by_kind || o.encounter.priority.by_length) && !o.give_way).map(|o| o.id));
        self.crossing_give_way.clear();
        self.crossing_give_way.extend(obstacles.iter().filter(|o| o.encounter.priority.by_crossing && o.give_way).map(|o| o.id));
        let order = self.solver_order(&mut obstacles);
        self.predicted_vessels.clear();
        for &i in &order {
            if let Some(o) = others.iter().find(|o| o.id == obstacles[i].id) {
                let (a, b) = o.ellipse_axes();
                self.predicted_vessels.push(PredictedVessel { x: o.x, y: o.y, vx: o.vx, vy: o.vy, heading: o.heading, a, b });
            }
        }
        if let Some(i) = (0..6).find(|&i| !z[i].is_finite()) {
            let status = PlanStatus::InvalidState(format!("state component {i} is not finite"));
            return self.fallback(status, obstacles, SqpReport::default(), PlanWork::default(), t_start);
        }
        match self.plan_inner(z, others, &obstacles, &order) {
            Ok(mut plan) => {
                plan.obstacles = obstacles;
                plan.plan_ms = t_start.elapsed().as_secs_f64() * 1e3;
                plan
            }
            Err((failure, report, work)) => self.fallback(PlanStatus::SolverFailure(failure), obstacles, report, work, t_start),
        }
    }

    /// The nearest vessels within range get the solver's obstacle slots (indices into
    /// `obstacles`, nearest first).
    fn solver_order(&self, obstacles: &mut [ObstacleAssessment]) -> Vec<usize> {
        let mut order: Vec<usize> = (0..obstacles.len()).filter(|&i| obstacles[i].encounter.ego_view.distance <= self.settings.obstacle_range).collect();
        order.sort_by(|&a, &b| obstacles[a].encounter.ego_view.distance.total_cmp(&obstacles[b].encounter.ego_view.distance));
        order.truncate(MAX_OBSTACLES);
        for &i in &order {
            obstacles[i].in_solver = true;
        }
        order
    }

    /// The command after a failed plan, by the fallback policy, and where the next solve starts.
    fn fallback(&mut self, status: PlanStatus, obstacles: Vec<ObstacleAssessment>, report: SqpReport, work: PlanWork, t_start: Instant) -> Plan {
        let mut command = [0.0; 4];
        let mut source = CommandSource::ZeroThrust;
        match self.settings.fallback {
            FallbackPolicy::ZeroThrust => {
                // The paper: zero thrust, and the next plan starts from scratch.
                self.stale.forget();
                self.guess = Guess::Cold;
                self.theta_known = false;
            }
            FallbackPolicy::StalePlan => {
                self.stale.age_ticks += 1;
                let t0 = self.stale.age_ticks as f64 * self.settings.control_period;
                let inflate_vessels = vessel::R_DISC + 0.5 * self.settings.delta;
                if self.stale.remainder_clear(t0, &self.predicted_vessels, &self.map, inflate_vessels, vessel::R_DISC) {
                    let lim = self.settings.thrust_limit;
                    command = self.stale.input_at(t0).map(|f| f.clamp(-lim, lim));
                    source = CommandSource::StalePlan { age_ticks: self.stale.age_ticks };
                } else {
                    self.stale.forget();
                }
                // Resume a dynamically consistent iterate, or one that the solve improved by its
                // l1 merit (with the final penalty weight): restarting from the same stale plan
                // every period would redo the same work and never finish a plan that needs more
                // than one period's budget (measured at K = 4: 51 failed plans in a row).
                let improved = match (self.solver.iteration_log().first(), self.solver.iteration_log().last()) {
                    (Some(a), Some(b)) if report.iterations > 0 => {
                        let rho = report.merit_penalty.max(1.0);
                        b.objective + rho * b.violation < a.objective + rho * a.violation
                    }
                    _ => false,
                };
                let resumable = matches!(status, PlanStatus::SolverFailure(ref f) if !matches!(f, PlanFailure::Solver(_) | PlanFailure::HalfPlanes(_)))
                    && self.settings.resume_failed_iterate
                    && (report.res_eq <= self.settings.resume_tol || improved)
                    && self.solver.states().iter().chain(self.solver.inputs()).all(|v| v.is_finite());
                self.guess = if resumable {
                    Guess::ShiftIterate
                } else if self.stale.is_valid() {
                    Guess::StalePlan
                } else {
                    Guess::Cold
                };
            }
        }
        Plan {
            command,
            status,
            source,
            predicted: Vec::new(),
            obstacles,
            report,
            work,
            cold_start: None,
            rows_removed: 0,
            plan_ms: t_start.elapsed().as_secs_f64() * 1e3,
            solve_ms: report.timing.total * 1e3,
            max_slack: 0.0,
        }
    }

    fn plan_inner(&mut self, z: &State, others: &[ObservedVessel], obstacles: &[ObstacleAssessment], order: &[usize]) -> Result<Plan, (PlanFailure, SqpReport, PlanWork)> {
        let no_solve = |e: PlanFailure| (e, SqpReport::default(), PlanWork::default());
        let tau = ra_mpcc::TAU;
        // theta_0: the projection near the previous progress (no jumps across junctions).
        let guess = if self.theta_known { self.theta } else { self.path.project([z[0], z[1]], 0.0, self.path.length() + 1.0) };
        let window = if self.theta_known { self.settings.projection_window } else { self.path.length() + 1.0 };
        self.theta = self.path.project([z[0], z[1]], guess, window);
        self.theta_known = true;
        let mut x0 = [0.0; NX];
        x0.copy_from_slice(z.as_slice());
        x0[THETA] = self.theta;

        // The initial guess.
        let mut cold = None;
        match self.guess {
            Guess::ShiftIterate => self.solver.shift_fraction(self.settings.control_period / tau).map_err(|e| no_solve(e.into()))?,
            Guess::StalePlan => {
                let t0 = (self.stale.age_ticks + 1) as f64 * self.settings.control_period;
                self.stale.shifted_guess(t0, &mut self.gx, &mut self.gu);
                // The remainder's inputs rolled out from the measured state (the model's RK4
                // step, so the guess is dynamically consistent): the stale plan was executed
                // open loop and the boat has drifted from its states, a mismatch that grows
                // with every period on it (measured at K = 4: plans starting 0.4-2 m off
                // failed 45 times in a row).
                let psi = self.gx[PSI];
                let mut z0 = State::from_row_slice(&x0);
                z0[PSI] = psi + wrap_angle(z[2] - psi);
                self.gx[..NX].copy_from_slice(z0.as_slice());
                for k in 0..N {
                    let f = vessel::Input::from_row_slice(&self.gu[k * NU..(k + 1) * NU]);
                    z0 = vessel::rk4_step(&z0, &f, tau);
                    self.gx[(k + 1) * NX..(k + 2) * NX].copy_from_slice(z0.as_slice());
                }
                self.solver.set_initial_guess(&self.gx, &self.gu).map_err(|e| no_solve(e.into()))?;
            }
            Guess::Cold if self.settings.cold_start == ColdStartPolicy::ZeroThrustRollout => {
                self.problem.set_x0(&x0).map_err(|e| no_solve(e.into()))?;
                self.solver.set_initial_guess_rollout(&self.problem, &[0.0; NU]).map_err(|e| no_solve(e.into()))?;
            }
            Guess::Cold => {
                let input = ColdStartInput {
                    path: &self.path,
                    map: &self.map,
                    vessels: &self.predicted_vessels,
                    reference_speed: self.settings.reference_speed,
                    thrust_limit: self.settings.thrust_limit,
                    inflate: vessel::R_DISC + self.settings.delta,
                    tau,
                    n: N,
                };
                cold = Some(cold_start::rollout_guess(&input, &State::from_row_slice(&x0), &mut self.gx, &mut self.gu));
                self.solver.set_initial_guess(&self.gx, &self.gu).map_err(|e| no_solve(e.into()))?;
            }
        }
        // The measured heading on the 2 pi branch of the guess (the plant wraps it), and the
        // progress relative to the guess's stage 0.
        let psi_guess = self.solver.x(0)[PSI];
        x0[PSI] = psi_guess + wrap_angle(z[2] - psi_guess);
        self.problem.set_x0(&x0).map_err(|e| no_solve(e.into()))?;
        let theta_shift = self.theta - self.solver.x(0)[THETA];
        let thetas: Vec<f64> = (0..=N).map(|k| self.solver.x(k)[THETA] + theta_shift).collect();
        self.path.stage_segments_into(&thetas, &mut self.segments);

        let reg = self.settings.regulation;
        let w = self.settings.weights;
        let u_ref = self.settings.speed_parameter();
        let activation = self.settings.row_activation_distance;
        let inflate = vessel::R_DISC + self.settings.delta;
        let mut rows_removed = 0;
        // Seamanship: each solver vessel's comfort distance and the lane requests.
        let sea = self.settings.seamanship;
        let ego_k = Kinematics::from_ego_state(z);
        let mut comfort = [0.0; MAX_OBSTACLES];
        // Each vessel's comfort distance D_c (also where J_RoW ends astern, `row_applies`).
        let mut domain = [0.0; MAX_OBSTACLES];
        self.lane.clear();
        let mut decisions = Vec::with_capacity(order.len());
        let mut slow: Option<GiveWaySpeed> = None;
        let mut stand_on_ids = Vec::new();
        for (slot, &i) in order.iter().enumerate() {
            let Some(o) = others.iter().find(|o| o.id == obstacles[i].id) else { continue };
            comfort[slot] = sea.comfort.distance(o.length, (o.vx - ego_k.vx).hypot(o.vy - ego_k.vy), self.settings.delta);
            domain[slot] = comfort[slot];
            // The encounter's decision now, then the one taken earlier (held through the pass):
            // the first of them that still asks for a lane offset. A vessel being overtaken
            // turns into one "crossing from starboard" when the ego comes abeam of it; giving way
            // to it then asks for nothing (it does not cross the path), and without the held
            // overtaking decision the ego swung back towards it alongside (0.66 m of a 1.02 m
            // comfort distance in the open-water overtake of `tests/planner/seamanship.rs`).
            let now = LaneDecision::for_encounter(&obstacles[i].encounter);
            let held = self.decisions.iter().find(|(id, _)| *id == o.id).map(|(_, d)| *d);
            // The comfort distance is a passing distance: it applies to the vessels the ego
            // passes (head-on, overtaking, giving way to starboard); crossing traffic is left to
            // the hard rows and J_RoW (with it on every crossing vessel the crowded junction of
            // the multi suite ran out of SQP budget at K = 4).
            let mut passing_comfort = 0.0;
            if sea.lane {
                let input = LaneInput { path: &self.path, map: &self.map, theta: self.theta, speed: self.settings.reference_speed, delta: self.settings.delta };
                let candidates = [now, held.filter(|h| Some(*h) != now)];
                if let Some((d, r)) = candidates.into_iter().flatten().find_map(|d| lane_request(&sea, &input, o, d, comfort[slot]).map(|r| (d, r))) {
                    passing_comfort = r.comfort;
                    self.lane.push(r);
                    decisions.push((o.id, d));
                }
            }
            // A vessel crossing from port that the ego stands on for (not given way to) gets the
            // comfort distance too, held until it is past and clear: when it does not give way
            // the ego ends up passing astern of it at close quarters (rule 17(b)), at the hard
            // margin without it (0.18 m in `ow_three_vessels`).
            let stand_on = !obstacles[i].give_way
                && (obstacles[i].encounter.ego_view.region == Region::CrossingFromPort || (self.stand_on_comfort.contains(&o.id) && !past_and_clear(&ego_k, o)));
            if passing_comfort == 0.0 && sea.lane && stand_on {
                passing_comfort = comfort[slot];
                stand_on_ids.push(o.id);
            }
            comfort[slot] = passing_comfort;
            // Giving way to a priority vessel from port: by speed, to pass astern without
            // stopping (`give_way_speed`); the slowest such request holds until its vessel
            // has cleared the path.
            if sea.give_way_speed && obstacles[i].give_way && obstacles[i].encounter.ego_view.region == Region::CrossingFromPort {
                let input = LaneInput { path: &self.path, map: &self.map, theta: self.theta, speed: self.settings.reference_speed, delta: self.settings.delta };
                let d_c = sea.comfort.distance(o.length, (o.vx - ego_k.vx).hypot(o.vy - ego_k.vy), self.settings.delta);
                if let Some(g) = give_way_speed(&input, o, d_c) {
                    if slow.is_none_or(|s: GiveWaySpeed| g.speed < s.speed) {
                        slow = Some(g);
                    }
                }
            }
        }
        self.decisions = decisions;
        self.stand_on_comfort = stand_on_ids;
        let mut axes = [(0.0, 0.0); MAX_OBSTACLES];
        for (slot, &i) in order.iter().enumerate() {
            if let Some(o) = others.iter().find(|o| o.id == obstacles[i].id) {
                let (a, b) = o.ellipse_axes();
                axes[slot] = row_axes(a, b, inflate);
            }
        }
        let search = HalfPlaneSettings { search_radius: self.settings.halfplanes.search_radius.min(activation + inflate + 0.5), ..self.settings.halfplanes };
        for k in 0..=N {
            let mut p = ra_mpcc::Params::default();
            let seg = &self.segments[k];
            (p.ax, p.bx, p.cx, p.dx) = (seg.ax, seg.bx, seg.cx, seg.dx);
            (p.ay, p.by, p.cy, p.dy) = (seg.ay, seg.by, seg.cy, seg.dy);
            p.theta_start = seg.theta_start;
            (p.q_c, p.q_l, p.q_v, p.q_f, p.q_s) = (w.q_c, w.q_l, w.q_v, w.q_f, w.q_s);
            p.u_ref = u_ref;
            (p.q_ho, p.q_row) = (reg.q_ho, reg.q_row);
            (p.ho_c, p.ho_d, p.ho_g, p.ho_h, p.row_e, p.row_f) = (reg.c, reg.d, reg.g, reg.h, reg.e, reg.f);
            p.delta = self.settings.delta;
            let t_k = k as f64 * tau;
            // The speed parameter scales with the reference speed (`speed_parameter`).
            if let Some(g) = slow.filter(|g| t_k < g.until) {
                p.u_ref = u_ref * g.speed / self.settings.reference_speed;
            }
            // The model's e_c is positive to starboard; lane offsets are positive to port.
            p.ec_ref = -lane_offset_at(&self.lane, t_k);
            p.q_comfort = sea.q_comfort;
            p.q_port = if giving_way_at(&self.lane, t_k) { sea.q_port } else { 0.0 };
            p.obs_comfort[..order.len()].copy_from_slice(&comfort[..order.len()]);
            let xk = self.solver.x(k);
            let discs = vessel::disc_centres(xk[0], xk[1], xk[2]);
            let base = if k < N { k * ra_mpcc::NH } else { N * ra_mpcc::NH };
            // Rows of this stage start removed; each one that can matter is switched on.
            let nrows = if k < N { ra_mpcc::NH } else { ra_mpcc::NH_E };
            self.row_on[base..base + nrows].fill(false);
            for (slot, &i) in order.iter().enumerate() {
                let Some(o) = others.iter().find(|o| o.id == obstacles[i].id) else { continue };
                let (xo, yo) = o.predict(t_k);
                let (a, b) = o.ellipse_axes();
                p.obs_x[slot] = xo;
                p.obs_y[slot] = yo;
                p.obs_phi[slot] = o.heading;
                // The row's ellipse grown by r_disc + delta must contain every point within
                // that distance of the vessel's ellipse (`row_axes`).
                (p.obs_a[slot], p.obs_b[slot]) = axes[slot];
                // J_RoW keeps the ego out of the way *ahead* of a priority vessel; its Gaussian
                // (sigma 33.6 m centred 14.4 m ahead) also reaches 30 m astern, where the ego is
                // never in the vessel's way. A stage whose guess is astern of the vessel's stern
                // by more than r_disc + D_c gets no J_RoW (see `row_applies`).
                let astern = a + vessel::R_DISC + domain[slot];
                p.obs_priority[slot] = if row_applies(xk[0], xk[1], xo, yo, o.heading, astern) { priority_flag(&obstacles[i], self.settings.method) } else { 0.0 };
                let pv = PredictedVessel { x: o.x, y: o.y, vx: o.vx, vy: o.vy, heading: o.heading, a, b };
                for (j, c) in discs.iter().enumerate() {
                    if pv.clearance(*c, t_k, inflate) <= activation {
                        self.row_on[base + self.rows.ellipse[slot][j]] = true;
                    }
                }
            }
            // Half-planes around each disc of the guess at this stage. A plane farther than the
            // activation distance would be removed from the QP anyway, so the search stops
            // there (it was half of the plan time with the 10 m radius).
            for (j, c) in discs.iter().enumerate() {
                halfplanes_for_disc(&self.map, *c, &search, &mut self.planes).map_err(|e| no_solve(e.into()))?;
                for (wi, hp) in self.planes.iter().enumerate() {
                    let idx = j * HALFPLANES_PER_DISC + wi;
                    p.hp_nx[idx] = hp.n[0];
                    p.hp_ny[idx] = hp.n[1];
                    p.hp_beta[idx] = hp.beta;
                    if hp.active && hp.margin(*c) - inflate <= activation {
                        self.row_on[base + self.rows.halfplane[wi][j]] = true;
                    }
                }
            }
            p.write_to(&mut self.params).map_err(|e| no_solve(e.into()))?;
            self.problem.set_params(k, &self.params).map_err(|e| no_solve(e.into()))?;
            rows_removed += self.apply_row_bounds(k).map_err(|e| no_solve(e.into()))?;
        }

        self.solver.set_settings(SqpSettings { qp: mpc_runtime::qp::QpIterationSettings { max_iter: self.qp_iteration_cap(), ..self.settings.sqp.qp }, ..self.settings.effective_sqp() }).map_err(|e| no_solve(e.into()))?;
        let t_solve = Instant::now();
        let mut report = *self.solver.solve(&self.problem).map_err(|e| no_solve(e.into()))?;
        let mut work = PlanWork { sqp_iterations: report.iterations, qp_iterations: report.qp_iterations, line_search_trials: report.line_search_trials, modelled_ms: report.work };
        // A removed row that the solution violates goes back in, and the plan is solved again
        // from where it is, with what is left of the budget (iterations and modelled work).
        let (_, restored) = self.slack_and_restore();
        if restored > 0 {
            let left = self.settings.budget_iterations().saturating_sub(report.iterations).max(1);
            let budget = self.settings.budget_work().map(|b| WorkBudget { limit: b.limit - report.work, ..b });
            if budget.is_some_and(|b| b.limit < b.per_iteration + b.per_qp_iteration * b.min_qp_iterations as f64) {
                // No room to re-solve with the restored rows: the solution is not used.
                let failure = PlanFailure::OverBudget { iterations: work.sqp_iterations, budget: self.settings.budget_iterations(), res_eq: report.res_eq, res_ineq: report.res_ineq };
                return Err((failure, report, work));
            }
            self.solver.set_settings(SqpSettings { max_iter: left, work_budget: budget, ..*self.solver.settings() }).map_err(|e| no_solve(e.into()))?;
            rows_removed = 0;
            for k in 0..=N {
                rows_removed += self.apply_row_bounds(k).map_err(|e| no_solve(e.into()))?;
            }
            let second = *self.solver.solve(&self.problem).map_err(|e| no_solve(e.into()))?;
            work.sqp_iterations += second.iterations;
            work.qp_iterations += second.qp_iterations;
            work.line_search_trials += second.line_search_trials;
            work.modelled_ms += second.work;
            report = second;
        }
        let solve_ms = t_solve.elapsed().as_secs_f64() * 1e3;
        if work.qp_iterations > 0 {
            let per = report.timing.qp * 1e3 / report.qp_iterations.max(1) as f64;
            self.ipm_ms_estimate = per.max(0.9 * self.ipm_ms_estimate);
        }
        // The paper's rule (section IV-A): the fallback is for "no feasible solution within
        // the maximum number of iterations". An iterate that stopped on an iteration or time
        // limit but satisfies the dynamics and every hard bound is such a feasible plan (soft
        // rows are feasible by construction); it is used and its status kept in the report.
        let feasible = report.res_eq <= self.settings.feasibility_tol && report.res_ineq <= self.settings.feasibility_tol;
        let usable = match report.status {
            SqpStatus::Converged => true,
            SqpStatus::MaxIterations | SqpStatus::MaxTime | SqpStatus::LineSearchFailure => feasible,
            _ => false,
        };
        if !usable {
            let failure = match report.status {
                SqpStatus::MaxIterations => PlanFailure::OverBudget { iterations: work.sqp_iterations, budget: self.settings.budget_iterations(), res_eq: report.res_eq, res_ineq: report.res_ineq },
                SqpStatus::MaxTime => PlanFailure::WallClock { iterations: work.sqp_iterations, res_eq: report.res_eq, res_ineq: report.res_ineq },
                status => PlanFailure::NotConverged { status, iterations: work.sqp_iterations, res_eq: report.res_eq, res_ineq: report.res_ineq },
            };
            return Err((failure, report, work));
        }
        self.guess = Guess::ShiftIterate;
        self.stale.store(self.solver.states(), self.solver.inputs());
        let lim = self.settings.thrust_limit;
        let u0 = self.solver.u(0);
        let command = [u0[0].clamp(-lim, lim), u0[1].clamp(-lim, lim), u0[2].clamp(-lim, lim), u0[3].clamp(-lim, lim)];
        let predicted = (0..=N)
            .map(|k| {
                let x = self.solver.x(k);
                [x[0], x[1], wrap_angle(x[2])]
            })
            .collect();
        let (max_slack, _) = self.slack_and_restore();
        Ok(Plan {
            command,
            status: PlanStatus::Ok,
            source: CommandSource::Fresh,
            predicted,
            obstacles: Vec::new(),
            report,
            work,
            cold_start: cold,
            rows_removed,
            plan_ms: 0.0,
            solve_ms,
            max_slack,
        })
    }

    /// Writes stage k's constraint bounds: the model's for rows switched on, infinite for the
    /// others. Returns the number of rows removed.
    fn apply_row_bounds(&mut self, k: usize) -> Result<usize, SqpError> {
        let (base, n) = if k < N { (k * ra_mpcc::NH, ra_mpcc::NH) } else { (N * ra_mpcc::NH, ra_mpcc::NH_E) };
        let mut removed = 0;
        for i in 0..n {
            let (lo, hi) = (self.model_lh[base + i], self.model_uh[base + i]);
            let model_has_row = lo.is_finite() || hi.is_finite();
            if self.row_on[base + i] || !model_has_row || !self.rows.collision[i] {
                self.lb[i] = lo;
                self.ub[i] = hi;
            } else {
                self.lb[i] = f64::NEG_INFINITY;
                self.ub[i] = f64::INFINITY;
                removed += 1;
            }
        }
        self.problem.set_constraint_bounds(k, &self.lb[..n], &self.ub[..n])?;
        Ok(removed)
    }

    /// Over stages 1..=N of the current iterate: the largest violation of a row in the QP (its
    /// slack), and the number of removed rows the iterate violates (switched back on in
    /// `row_on`). Uses the planner's buffers: no allocation per plan.
    fn slack_and_restore(&mut self) -> (f64, usize) {
        use mpc_runtime::OcpKernels;
        let mut worst: f64 = 0.0;
        let mut restored = 0;
        for k in 1..=N {
            let (base, nrows) = if k < N { (k * ra_mpcc::NH, ra_mpcc::NH) } else { (N * ra_mpcc::NH, ra_mpcc::NH_E) };
            self.xu.clear();
            self.xu.extend_from_slice(self.solver.x(k));
            let h = &mut self.h[..nrows];
            let ok = if k < N {
                self.xu.extend_from_slice(self.solver.u(k));
                let (x, u) = self.xu.split_at(NX);
                self.solver.kernels_mut().stage_constraints(x, u, self.problem.params(k), h, None).is_ok()
            } else {
                self.solver.kernels_mut().terminal_constraints(&self.xu, self.problem.params(k), h, None).is_ok()
            };
            if !ok {
                return (f64::NAN, 0);
            }
            for i in 0..nrows {
                let v = (self.model_lh[base + i] - h[i]).max(h[i] - self.model_uh[base + i]);
                if self.row_on[base + i] {
                    worst = worst.max(v);
                } else if v > 0.0 {
                    self.row_on[base + i] = true;
                    restored += 1;
                }
            }
        }
        (worst, restored)
    }
}

/// Smallest per-QP interior-point cap in wall-clock mode (fewer cannot solve a QP).
const MIN_QP_ITERATIONS: usize = 8;

/// The model's priority flag: RA-MPCC applies J_RoW to the vessels it gives way to; LMPCC has
/// none.
fn priority_flag(o: &ObstacleAssessment, method: Method) -> f64 {
    match method {
        Method::RaMpcc if o.give_way => 1.0,
        _ => 0.0,
    }
}

/// Semi-axes (a', b') >= (a, b) such that the collision row's ellipse, (a' + grow, b' + grow),
/// contains every point within `grow` (r_disc + delta) of the vessel's ellipse (a, b).
///
/// The row grows the semi-axes by `grow`, but an ellipse with semi-axes a + c, b + c lies
/// closer than c to the original between its vertices: for a 6 x 2.2 m motorboat
/// (a = 4.24, b = 1.56 m, c = 0.47 m) down to 0.425 m, for the 22 m cruise to 0.36 m, so a
/// disc on the row's boundary cleared the ellipse by 0.15 / 0.09 m rather than the margin
/// delta = 0.2 m (the smallest clearances of the open-water and multi-vessel suites, 0.13 m,
/// with no row violated). Both axes get the smallest extra e (bisection, to 1 mm) that puts
/// the offset curve, sampled at 128 points per quadrant, inside; e is 0.05 m for the
/// motorboat, 0.014 m for a Roboat, 0.14 m for the cruise. J_HO, J_RoW and the comfort cost use the same axes (a few
/// per cent wider).
pub fn row_axes(a: f64, b: f64, grow: f64) -> (f64, f64) {
    if !(a > 0.0 && b > 0.0 && grow > 0.0) {
        return (a, b);
    }
    let outside = |e: f64| {
        let (ga, gb) = (a + grow + e, b + grow + e);
        (0..=128).any(|i| {
            let (st, ct) = (std::f64::consts::FRAC_PI_2 * i as f64 / 128.0).sin_cos();
            // Outward normal of the ellipse at (a cos t, b sin t): (b cos t, a sin t).
            let (nx, ny) = (b * ct, a * st);
            let nn = nx.hypot(ny);
            let (x, y) = (a * ct + grow * nx / nn, b * st + grow * ny / nn);
            (x / ga).powi(2) + (y / gb).powi(2) > 1.0 + 1e-12
        })
    };
    let (mut lo, mut hi) = (0.0, grow);
    if !outside(lo) {
        return (a, b);
    }
    while hi - lo > 1e-3 {
        let mid = 0.5 * (lo + hi);
        if outside(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (a + hi, b + hi)
}

/// Whether J_RoW applies at an ego position (xe, ye) to a vessel at (xo, yo) with heading
/// `heading`: unless the ego is more than `astern` behind the vessel's centre (the planner
/// uses the ellipse's semi-axis a + r_disc + D_c: astern of the stern by the comfort distance,
/// so a give-way pass astern keeps J_RoW's distance close to the stern).
///
/// Without it the band's tail held an ego that came up astern of a slow priority vessel off
/// the vessel's track, on the side it happened to be (`ow_three_vessels` run 1: to starboard
/// of a rowing boat it had to overtake to port; it followed at 0.5 m/s for 90 s), and held a
/// give-way ego waiting astern of a crossing priority cruise after the cruise had passed.
pub fn row_applies(xe: f64, ye: f64, xo: f64, yo: f64, heading: f64, astern: f64) -> bool {
    let (s, c) = heading.sin_cos();
    c * (xe - xo) + s * (ye - yo) > -astern
}

/// A placeholder segment for buffers before the first plan (overwritten by every plan).
fn placeholder_segment() -> SegmentCoeffs {
    SegmentCoeffs { ax: 0.0, bx: 0.0, cx: 1.0, dx: 0.0, ay: 0.0, by: 0.0, cy: 0.0, dy: 0.0, theta_start: 0.0, theta_end: 1.0 }
}

/// The planner as a simulator controller.
pub struct PlannerController {
    planner: Planner,
    /// Plans of the run, for inspection by tests and tools (status and obstacle assessments).
    pub last_plan: Option<Plan>,
}

impl PlannerController {
    /// Builds a planner controller for one vessel of a scenario, with the default settings
    /// of `method` and the scenario's speed, period, thrust limit and compute model.
    pub fn from_context(ctx: &ScenarioContext, method: Method) -> Result<Self, PlannerError> {
        Self::with_settings(ctx, PlannerSettings::for_method(method))
    }

    /// Builds a planner controller from `settings`, overridden by the scenario's reference
    /// speed, control period, thrust limit and compute model.
    pub fn with_settings(ctx: &ScenarioContext, mut settings: PlannerSettings) -> Result<Self, PlannerError> {
        settings.reference_speed = ctx.reference_speed;
        settings.control_period = ctx.control_period;
        settings.thrust_limit = ctx.thrust_limit.min(vessel::F_MAX);
        settings.compute = ctx.compute;
        let planner = Planner::new(&ctx.waypoints, ctx.map.clone(), settings)?;
        Ok(PlannerController { planner, last_plan: None })
    }

    /// The planner.
    pub fn planner(&self) -> &Planner {
        &self.planner
    }
}

impl Controller for PlannerController {
    fn name(&self) -> &str {
        &self.planner.name
    }

    fn control(&mut self, _t: f64, measured: &State, others: &[ObservedVessel]) -> ControlOutput {
        let plan = self.planner.plan(measured, others);
        let status = match &plan.status {
            PlanStatus::Ok => ControlStatus::Ok,
            PlanStatus::SolverFailure(f) => ControlStatus::SolverFailure(f.to_string()),
            PlanStatus::InvalidState(m) => ControlStatus::InvalidState(m.clone()),
        };
        let out = ControlOutput {
            command: plan.command,
            status,
            source: plan.source,
            work: plan.work,
            solve_ms: plan.plan_ms,
            predicted: plan.predicted.clone(),
            slack_used: plan.max_slack,
        };
        self.last_plan = Some(plan);
        out
    }
}
