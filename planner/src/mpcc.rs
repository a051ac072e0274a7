//! The RA-MPCC planner (paper section III) and its LMPCC variant, on the generated
//! `ra_mpcc` solver (`models/ra_mpcc.py`).
//!
//! Each plan (5 Hz, as in the paper):
//! 1. check the measured state; project it on the global path to get theta_0;
//! 2. warm start: shift the previous plan by one control period (0.2 s = 0.4 tau), or, with
//!    no valid previous plan, roll the model out with zero thrust (as `bench_problem.md`);
//! 3. per stage k, the path segment containing the guess's theta_k ("pick from the previous
//!    plan": exact on each segment, and the guess moves by less than one segment per plan, so
//!    no blending is needed — `ReferencePath::stage_segments_into`);
//! 4. the nearest `MAX_OBSTACLES` vessels, classified (head-on, overtaking, crossing; priority
//!    by kind, length or the crossing rule) and predicted with constant velocity to t + k tau;
//! 5. per stage and disc, half-planes from the occupancy grid around the guess's disc
//!    positions (nearest occupied points, `static_obstacles.rs`);
//! 6. solve the SQP; on failure or an invalid state the command is zero thrust (the paper's
//!    fallback), the failure is reported and the next plan starts cold.
//!
//! LMPCC is the same problem with the Gaussian centred on the obstacle (c = d = 0) and no
//! right-of-way cost: only run-time parameters differ ([`Method::Lmpcc`]).

use std::sync::Arc;
use std::time::Instant;

use mpc_runtime::sqp::{OcpProblem, SqpError, SqpReport, SqpSettings, SqpSolver, SqpStatus};
use thiserror::Error;

use crate::map::OccupancyGrid;
use crate::path::{PathError, ReferencePath, SegmentCoeffs};
use crate::regulation::RegulationParams;
use crate::controller::{CommandSource, ControlOutput, ControlStatus, Controller, PlanWork, ScenarioContext};
use crate::situation::{assess, Encounter, Kinematics, Priority};
use crate::solvers::ra_mpcc;
use crate::static_obstacles::{halfplanes_for_disc, HalfPlane, HalfPlaneError, HalfPlaneSettings};
use crate::vessel::{self, State};
use crate::world::{ObservedVessel, ThrustCommand};

/// Obstacle slots of the planner model.
pub const MAX_OBSTACLES: usize = 6;
/// Half-planes per disc of the planner model.
pub const HALFPLANES_PER_DISC: usize = 3;
const N: usize = ra_mpcc::N;

/// Lateral spread factor h of the J_HO Gaussian used by the planner (sigma_y = h (b_o + r_disc)).
///
/// The paper's h = 4.8 (kept in `canal-bench-v1`) was tuned for its obstacle sizes; with the
/// ellipse of a real 6.5 x 2.3 m canal motorboat (b_o = 1.63 m) it gives sigma_y = 9.1 m, a
/// Gaussian wider than the 25 m canal whose 2.8 m starboard shift d then changes the cost on
/// the two sides of the vessel by only ~16 %: too little to decide the passing side against
/// the contour cost. h = 1.5 (sigma_y = 2.8 m for that boat) restores the asymmetry the cost
/// exists for. Measured on the head-on, overtaking and crossing scenarios (one run each,
/// `evaluate --runs 1`): mean right-handed share 53 % -> 17 % for RA-MPCC while LMPCC, which
/// uses the same h, stays at 58 %. LMPCC gets the same value so the comparison isolates the
/// regulation shift (c, d) and J_RoW.
pub const PLANNER_SPREAD_H: f64 = 1.5;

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
    /// Reference surge speed u_ref [m/s].
    pub reference_speed: f64,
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
    /// A plan that hit an iteration or time limit is still used when its dynamics defect and
    /// hard-bound violation are below this (inf-norm).
    pub feasibility_tol: f64,
    /// SQP settings.
    pub sqp: SqpSettings,
}

impl PlannerSettings {
    /// Defaults for `method` (LMPCC gets the centred, RoW-free regulation parameters).
    pub fn for_method(method: Method) -> Self {
        let base = match method {
            Method::RaMpcc => RegulationParams::default(),
            Method::Lmpcc => RegulationParams::lmpcc(),
        };
        // Lateral spread for real-size canal vessels (the same for both methods): see
        // `PLANNER_SPREAD_H`.
        let regulation = RegulationParams { h: PLANNER_SPREAD_H, ..base };
        let sqp = SqpSettings {
            // A plan must be ready within the 0.2 s period; more iterations than this means
            // the problem changed too much and the fallback is the honest answer.
            max_iter: 40,
            max_time: Some(std::time::Duration::from_millis(150)),
            ..SqpSettings::default()
        };
        PlannerSettings {
            method,
            regulation,
            weights: Weights::default(),
            reference_speed: 1.2,
            delta: 0.2,
            control_period: 0.2,
            obstacle_range: 60.0,
            projection_window: 5.0,
            thrust_limit: vessel::F_MAX,
            halfplanes: HalfPlaneSettings::default(),
            feasibility_tol: 1e-4,
            sqp,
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
        if !(self.delta.is_finite() && self.delta >= 0.0) {
            return Err(PlannerError::InvalidSetting { name: "delta", value: self.delta });
        }
        let w = &self.weights;
        for (name, v) in [("q_c", w.q_c), ("q_l", w.q_l), ("q_v", w.q_v), ("q_f", w.q_f), ("q_s", w.q_s)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(PlannerError::InvalidSetting { name, value: v });
            }
        }
        self.regulation.validate().map_err(|e| PlannerError::Regulation(e.to_string()))?;
        self.halfplanes.validate()?;
        self.sqp.validate()?;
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
    Regulation(String),
    /// Half-plane settings invalid.
    #[error("half-plane settings: {0}")]
    HalfPlanes(#[from] HalfPlaneError),
    /// Solver construction failed.
    #[error("solver: {0}")]
    Solver(#[from] SqpError),
}

/// Outcome of one plan.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanStatus {
    /// The SQP converged; the command is its first input.
    Ok,
    /// The SQP did not converge (or failed hard); the command is zero thrust.
    SolverFailure(String),
    /// The measured state was not finite; the command is zero thrust.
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
}

/// Everything one plan produced.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Thrust command f1..f4 [N] to hold for the next period.
    pub command: ThrustCommand,
    /// Outcome.
    pub status: PlanStatus,
    /// Predicted poses (x, y, psi) for stages 0..=N (empty after a failure).
    pub predicted: Vec<[f64; 3]>,
    /// Situation and priority of every observed vessel.
    pub obstacles: Vec<ObstacleAssessment>,
    /// SQP report (default when the solver was not reached).
    pub report: SqpReport,
    /// Wall time of the whole plan (assembly + solve) [ms].
    pub plan_ms: f64,
    /// Wall time of the SQP alone [ms].
    pub solve_ms: f64,
    /// Largest slack of the softened collision constraints in the plan [m-ish, row units].
    pub max_slack: f64,
}

/// The RA-MPCC / LMPCC planner.
pub struct Planner {
    settings: PlannerSettings,
    solver: SqpSolver<ra_mpcc::Kernels>,
    problem: OcpProblem,
    path: ReferencePath,
    map: Arc<OccupancyGrid>,
    /// Whether the solver holds a valid previous plan to shift.
    warm: bool,
    theta: f64,
    params: Vec<f64>,
    segments: Vec<SegmentCoeffs>,
    planes: Vec<HalfPlane>,
    /// Scratch for the slack report: [x; u] of one stage and constraint values.
    xu: Vec<f64>,
    h: Vec<f64>,
    name: String,
}

impl Planner {
    /// A planner for the global path through `waypoints` on `map`.
    pub fn new(waypoints: &[[f64; 2]], map: Arc<OccupancyGrid>, settings: PlannerSettings) -> Result<Self, PlannerError> {
        settings.validate()?;
        let path = ReferencePath::from_waypoints(waypoints)?;
        let solver = SqpSolver::new(ra_mpcc::Kernels::new(), settings.sqp)?;
        let problem = OcpProblem::new(&ra_mpcc::INFO)?;
        Ok(Planner {
            settings,
            solver,
            problem,
            path,
            map,
            warm: false,
            theta: 0.0,
            params: vec![0.0; ra_mpcc::NP],
            segments: vec![placeholder_segment(); N + 1],
            planes: vec![HalfPlane::inactive([0.0, 0.0], 100.0); HALFPLANES_PER_DISC],
            xu: Vec::with_capacity(ra_mpcc::NX + ra_mpcc::NU),
            h: vec![0.0; ra_mpcc::NH.max(ra_mpcc::NH_E)],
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

    /// Forgets the previous plan: the next plan starts cold.
    pub fn reset(&mut self) {
        self.warm = false;
    }

    /// Plans from the measured state `z` (theta is re-projected on the path) among `others`.
    pub fn plan(&mut self, z: &State, others: &[ObservedVessel]) -> Plan {
        let t_start = Instant::now();
        let ego = Kinematics::from_ego_state(z);
        let mut obstacles: Vec<ObstacleAssessment> = others
            .iter()
            .filter(|o| o.x.is_finite() && o.y.is_finite() && o.heading.is_finite() && o.vx.is_finite() && o.vy.is_finite())
            .map(|o| ObstacleAssessment { id: o.id, encounter: assess(&ego, o), in_solver: false })
            .collect();
        if let Some(i) = (0..6).find(|&i| !z[i].is_finite()) {
            self.warm = false;
            return self.fallback(PlanStatus::InvalidState(format!("state component {i} is not finite")), obstacles, t_start);
        }
        match self.plan_inner(z, others, &mut obstacles) {
            Ok(mut plan) => {
                plan.obstacles = obstacles;
                plan.plan_ms = t_start.elapsed().as_secs_f64() * 1e3;
                plan
            }
            Err(msg) => {
                self.warm = false;
                self.fallback(PlanStatus::SolverFailure(msg), obstacles, t_start)
            }
        }
    }

    fn fallback(&self, status: PlanStatus, obstacles: Vec<ObstacleAssessment>, t_start: Instant) -> Plan {
        Plan {
            command: [0.0; 4],
            status,
            predicted: Vec::new(),
            obstacles,
            report: SqpReport::default(),
            plan_ms: t_start.elapsed().as_secs_f64() * 1e3,
            solve_ms: 0.0,
            max_slack: 0.0,
        }
    }

    fn plan_inner(&mut self, z: &State, others: &[ObservedVessel], obstacles: &mut [ObstacleAssessment]) -> Result<Plan, String> {
        let tau = ra_mpcc::TAU;
        let err = |e: SqpError| e.to_string();
        // theta_0: the projection near the previous progress (no jumps across junctions).
        let guess = if self.warm { self.theta } else { self.path.project([z[0], z[1]], 0.0, self.path.length() + 1.0) };
        self.theta = self.path.project([z[0], z[1]], guess, self.settings.projection_window);
        let mut x0 = [0.0; vessel::NX];
        x0.copy_from_slice(z.as_slice());
        x0[ra_mpcc::state::THETA] = self.theta;
        self.problem.set_x0(&x0).map_err(err)?;

        // Warm start (shifted previous plan) or a zero-thrust rollout, then make the guess
        // start at the measured state so segment and half-plane selection use fresh data.
        if self.warm {
            self.solver.shift_fraction(self.settings.control_period / tau).map_err(err)?;
        } else {
            self.write_stage_params_defaults()?;
            self.solver.set_initial_guess_rollout(&self.problem, &[0.0; 4]).map_err(err)?;
        }
        let thetas: Vec<f64> = (0..=N)
            .map(|k| if self.warm { self.solver.x(k)[ra_mpcc::state::THETA] - self.solver.x(0)[ra_mpcc::state::THETA] + self.theta } else { self.solver.x(k)[ra_mpcc::state::THETA] })
            .collect();
        self.path.stage_segments_into(&thetas, &mut self.segments);

        // The nearest vessels within range get the solver's obstacle slots.
        let mut order: Vec<usize> = (0..obstacles.len())
            .filter(|&i| obstacles[i].encounter.ego_view.distance <= self.settings.obstacle_range)
            .collect();
        order.sort_by(|&a, &b| obstacles[a].encounter.ego_view.distance.total_cmp(&obstacles[b].encounter.ego_view.distance));
        order.truncate(MAX_OBSTACLES);
        for &i in &order {
            obstacles[i].in_solver = true;
        }

        let reg = self.settings.regulation;
        let w = self.settings.weights;
        for k in 0..=N {
            let mut p = ra_mpcc::Params::default();
            let seg = &self.segments[k];
            (p.ax, p.bx, p.cx, p.dx) = (seg.ax, seg.bx, seg.cx, seg.dx);
            (p.ay, p.by, p.cy, p.dy) = (seg.ay, seg.by, seg.cy, seg.dy);
            p.theta_start = seg.theta_start;
            (p.q_c, p.q_l, p.q_v, p.q_f, p.q_s) = (w.q_c, w.q_l, w.q_v, w.q_f, w.q_s);
            p.u_ref = self.settings.reference_speed;
            (p.q_ho, p.q_row) = (reg.q_ho, reg.q_row);
            (p.ho_c, p.ho_d, p.ho_g, p.ho_h, p.row_e, p.row_f) = (reg.c, reg.d, reg.g, reg.h, reg.e, reg.f);
            p.delta = self.settings.delta;
            let t_k = k as f64 * tau;
            for (slot, &i) in order.iter().enumerate() {
                let o = others.iter().find(|o| o.id == obstacles[i].id).copied().ok_or("obstacle vanished")?;
                let (xo, yo) = o.predict(t_k);
                let (a, b) = o.ellipse_axes();
                p.obs_x[slot] = xo;
                p.obs_y[slot] = yo;
                p.obs_phi[slot] = o.heading;
                p.obs_a[slot] = a;
                p.obs_b[slot] = b;
                p.obs_priority[slot] = priority_flag(&obstacles[i].encounter.priority, self.settings.method);
            }
            // Half-planes around each disc of the guess at this stage.
            let xk = self.solver.x(k);
            let discs = vessel::disc_centres(xk[0], xk[1], xk[2]);
            for (j, c) in discs.iter().enumerate() {
                halfplanes_for_disc(&self.map, *c, &self.settings.halfplanes, &mut self.planes).map_err(|e| e.to_string())?;
                for (wi, hp) in self.planes.iter().enumerate() {
                    let idx = j * HALFPLANES_PER_DISC + wi;
                    p.hp_nx[idx] = hp.n[0];
                    p.hp_ny[idx] = hp.n[1];
                    p.hp_beta[idx] = hp.beta;
                }
            }
            p.write_to(&mut self.params).map_err(|e| e.to_string())?;
            self.problem.set_params(k, &self.params).map_err(err)?;
        }

        let t_solve = Instant::now();
        let result = self.solver.solve(&self.problem).map(|r| *r);
        let solve_ms = t_solve.elapsed().as_secs_f64() * 1e3;
        let report = result.map_err(err)?;
        // The paper's rule (section IV-A): the zero command is for "no feasible solution within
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
            return Err(format!(
                "SQP status {:?} after {} iterations (eq {:.1e}, ineq {:.1e})",
                report.status, report.iterations, report.res_eq, report.res_ineq
            ));
        }
        self.warm = true;
        let lim = self.settings.thrust_limit;
        let u0 = self.solver.u(0);
        let command = [u0[0].clamp(-lim, lim), u0[1].clamp(-lim, lim), u0[2].clamp(-lim, lim), u0[3].clamp(-lim, lim)];
        let predicted = (0..=N).map(|k| {
            let x = self.solver.x(k);
            [x[0], x[1], x[2]]
        }).collect();
        Ok(Plan {
            command,
            status: PlanStatus::Ok,
            predicted,
            obstacles: Vec::new(),
            report,
            plan_ms: 0.0,
            solve_ms,
            max_slack: self.max_slack(),
        })
    }

    /// Parameters for the cold-start rollout: only the dynamics are used, which take none,
    /// but the problem must hold finite values.
    fn write_stage_params_defaults(&mut self) -> Result<(), String> {
        let p = ra_mpcc::Params::default();
        p.write_to(&mut self.params).map_err(|e| e.to_string())?;
        for k in 0..=N {
            self.problem.set_params(k, &self.params).map_err(|e| e.to_string())?;
        }
        Ok(())
    }

    /// Largest violation of a softened row's bounds in the current plan (its slack), over the
    /// stage rows of stages 1..N-1 and the terminal rows h_N. Uses the planner's buffers: no
    /// allocation per plan.
    fn max_slack(&mut self) -> f64 {
        use mpc_runtime::OcpKernels;
        let (nx, nu) = (ra_mpcc::NX, ra_mpcc::NU);
        let mut worst: f64 = 0.0;
        for k in 1..=N {
            let (lb, ub) = self.problem.constraint_bounds(k);
            self.xu.clear();
            self.xu.extend_from_slice(self.solver.x(k));
            let h = &mut self.h[..lb.len()];
            let ok = if k < N {
                self.xu.extend_from_slice(self.solver.u(k));
                let (x, u) = self.xu.split_at(nx);
                debug_assert_eq!(u.len(), nu);
                self.solver.kernels_mut().stage_constraints(x, u, self.problem.params(k), h, None).is_ok()
            } else {
                self.solver.kernels_mut().terminal_constraints(&self.xu, self.problem.params(k), h, None).is_ok()
            };
            if !ok {
                return f64::NAN;
            }
            for i in 0..h.len() {
                worst = worst.max(lb[i] - h[i]).max(h[i] - ub[i]);
            }
        }
        worst
    }
}

/// The model's priority flag: RA-MPCC applies J_RoW to priority vessels; LMPCC has none.
fn priority_flag(p: &Priority, method: Method) -> f64 {
    match method {
        Method::RaMpcc => p.flag(),
        Method::Lmpcc => 0.0,
    }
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
    /// Builds a planner controller for one vessel of a scenario.
    pub fn from_context(ctx: &ScenarioContext, method: Method) -> Result<Self, PlannerError> {
        let mut settings = PlannerSettings::for_method(method);
        settings.reference_speed = ctx.reference_speed;
        settings.control_period = ctx.control_period;
        settings.thrust_limit = ctx.thrust_limit.min(vessel::F_MAX);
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
            PlanStatus::SolverFailure(m) => ControlStatus::SolverFailure(m.clone()),
            PlanStatus::InvalidState(m) => ControlStatus::InvalidState(m.clone()),
        };
        let source = if status.is_ok() { CommandSource::Fresh } else { CommandSource::ZeroThrust };
        let out = ControlOutput {
            command: plan.command,
            status,
            source,
            work: PlanWork { sqp_iterations: plan.report.iterations, qp_iterations: plan.report.qp_iterations },
            solve_ms: plan.plan_ms,
            predicted: plan.predicted.clone(),
            slack_used: plan.max_slack,
        };
        self.last_plan = Some(plan);
        out
    }
}
