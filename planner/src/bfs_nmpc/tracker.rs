//! NMPC tracking controller of the baseline: the generated `tracking_nmpc` OCP
//! (`models/tracking_nmpc.py`: Roboat dynamics, RK4, N = 20, tau = 0.5 s, least-squares
//! tracking of (x_ref, y_ref, psi_ref, u_ref) per stage, thrust and velocity bounds) solved by
//! the SQP runtime to convergence every control period.
//!
//! Warm start: the previous solution shifted by one control period (0.2 s = 0.4 tau, linear
//! interpolation between stages, last stage repeated). The first solve, and the first after a
//! failure, starts from the rollout of the measured state with zero thrust (as in
//! `bench_problem.md`). The measured heading is put on the branch of the warm start's stage-0
//! heading, so a heading that the simulator wraps at +-pi never jumps by 2 pi inside the
//! iterate; the reference headings are moved to the same branch.

use mpc_runtime::sqp::{OcpProblem, SqpError, SqpReport, SqpSettings, SqpSolver, SqpStatus};
use mpc_runtime::HessianMode;
use thiserror::Error;

use super::reference::StageReference;
use crate::geometry::wrap_angle;
use crate::solvers::tracking_nmpc::{self as model, Kernels, Params};
use crate::vessel::State;

/// Settings of the tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerSettings {
    /// SQP settings: converged mode, exact Hessian (2 iterations per warm-started solve where
    /// Gauss-Newton, converging linearly on these non-zero residuals, needs 7-10), at most 50.
    pub sqp: SqpSettings,
    /// Weights (the reference fields x_ref .. u_ref are overwritten every stage).
    pub weights: Params,
}

impl Default for TrackerSettings {
    fn default() -> Self {
        Self {
            // The runtime's defaults (QP tolerances tied to the SQP's, QP warm start, reduced
            // Hessian regularisation) are the best general choice; only the iteration cap is
            // the tracker's own.
            sqp: SqpSettings { hessian: HessianMode::Exact, max_iter: 50, ..SqpSettings::default() },
            weights: Params::default(),
        }
    }
}

/// Why a tracking solve produced no usable command.
#[derive(Debug, Error)]
pub enum TrackError {
    /// The solver reported a hard failure (bad data, non-finite kernel output).
    #[error("SQP error: {0}")]
    Solver(#[from] SqpError),
    /// The SQP stopped without converging.
    #[error("SQP did not converge: {status:?} after {iterations} iterations (stationarity {res_stat:.2e}, equality {res_eq:.2e}, inequality {res_ineq:.2e}, complementarity {res_comp:.2e})")]
    NotConverged {
        /// Status.
        status: SqpStatus,
        /// Iterations.
        iterations: usize,
        /// Stationarity residual.
        res_stat: f64,
        /// Equality residual.
        res_eq: f64,
        /// Inequality residual.
        res_ineq: f64,
        /// Complementarity residual.
        res_comp: f64,
    },
    /// The reference has the wrong number of stages or non-finite entries.
    #[error("tracking reference: {0}")]
    BadReference(&'static str),
}

/// The NMPC tracker: solver, problem data and warm-start bookkeeping.
#[derive(Debug)]
pub struct NmpcTracker {
    solver: SqpSolver<Kernels>,
    problem: OcpProblem,
    weights: Params,
    stage_params: [f64; model::NP],
    x0: [f64; model::NX],
    control_period: f64,
    /// The solver holds a converged solution to warm-start from.
    warm: bool,
}

impl NmpcTracker {
    /// Tracker with per-thruster limit `thrust_limit` [N] (tightens the model's bound) and the
    /// closed-loop period `control_period` [s] used to shift the warm start.
    pub fn new(settings: TrackerSettings, thrust_limit: f64, control_period: f64) -> Result<Self, TrackError> {
        if !(thrust_limit.is_finite() && thrust_limit > 0.0) {
            return Err(TrackError::Solver(SqpError::InvalidSettings("thrust limit must be finite and > 0")));
        }
        if !(control_period.is_finite() && control_period > 0.0) {
            return Err(TrackError::Solver(SqpError::InvalidSettings("control period must be finite and > 0")));
        }
        let solver = SqpSolver::new(Kernels::new(), settings.sqp)?;
        let mut problem = OcpProblem::new(&model::INFO)?;
        for k in 0..model::N {
            let (lb, ub) = problem.input_bounds(k);
            let lb: [f64; model::NU] = std::array::from_fn(|i| lb[i].max(-thrust_limit));
            let ub: [f64; model::NU] = std::array::from_fn(|i| ub[i].min(thrust_limit));
            problem.set_input_bounds(k, &lb, &ub)?;
        }
        Ok(Self {
            solver,
            problem,
            weights: settings.weights,
            stage_params: [0.0; model::NP],
            x0: [0.0; model::NX],
            control_period,
            warm: false,
        })
    }

    /// Forgets the warm start: the next solve starts from a zero-thrust rollout.
    pub fn reset(&mut self) {
        self.warm = false;
    }

    /// Number of stages of the reference [`Self::solve`] takes (N + 1).
    pub const STAGES: usize = model::N + 1;
    /// Interval of the model [s].
    pub const TAU: f64 = model::TAU;

    /// Solves for the measured state `z` and the reference `refs` (N + 1 stages, headings on
    /// the branch of `z`'s heading). On success the solution is available through
    /// [`Self::first_input`] / [`Self::predicted_pose`]; on failure the warm start is dropped.
    pub fn solve(&mut self, z: &State, refs: &[StageReference]) -> Result<&SqpReport, TrackError> {
        let result = self.solve_inner(z, refs);
        if result.is_err() {
            self.warm = false;
        }
        result?;
        Ok(self.solver.report())
    }

    fn solve_inner(&mut self, z: &State, refs: &[StageReference]) -> Result<(), TrackError> {
        if refs.len() != Self::STAGES {
            return Err(TrackError::BadReference("needs N + 1 stages"));
        }
        if refs.iter().any(|r| ![r.x, r.y, r.psi, r.u].iter().all(|v| v.is_finite())) {
            return Err(TrackError::BadReference("non-finite entry"));
        }
        for (i, v) in z.iter().enumerate() {
            self.x0[i] = *v;
        }
        if self.warm {
            self.solver.shift_fraction(self.control_period / model::TAU)?;
            let psi_ws = self.solver.x(0)[model::state::PSI];
            self.x0[model::state::PSI] = psi_ws + wrap_angle(z[2] - psi_ws);
        }
        // Same 2 pi branch for the reference as for the state.
        let branch = self.x0[model::state::PSI] - z[2];
        self.problem.set_x0(&self.x0)?;
        for (k, r) in refs.iter().enumerate() {
            let p = Params { x_ref: r.x, y_ref: r.y, psi_ref: r.psi + branch, u_ref: r.u, ..self.weights };
            p.write_to(&mut self.stage_params).map_err(|error| SqpError::Kernel { kernel: "params", stage: k, error })?;
            self.problem.set_params(k, &self.stage_params)?;
        }
        if !self.warm {
            self.solver.set_initial_guess_rollout(&self.problem, &[0.0; model::NU])?;
        }
        let report = *self.solver.solve(&self.problem)?;
        let finite = self.solver.states().iter().chain(self.solver.inputs()).all(|v| v.is_finite());
        if report.status != SqpStatus::Converged || !finite {
            return Err(TrackError::NotConverged {
                status: report.status,
                iterations: report.iterations,
                res_stat: report.res_stat,
                res_eq: report.res_eq,
                res_ineq: report.res_ineq,
                res_comp: report.res_comp,
            });
        }
        self.warm = true;
        Ok(())
    }

    /// First input f_0 of the last solution.
    pub fn first_input(&self) -> [f64; 4] {
        let u = self.solver.u(0);
        [u[0], u[1], u[2], u[3]]
    }

    /// Predicted pose (x, y, psi wrapped to (-pi, pi]) of stage k = 0..=N.
    pub fn predicted_pose(&self, k: usize) -> [f64; 3] {
        let x = self.solver.x(k);
        [x[model::state::X], x[model::state::Y], wrap_angle(x[model::state::PSI])]
    }

    /// The SQP solver (its report, iterate and settings).
    pub fn solver(&self) -> &SqpSolver<Kernels> {
        &self.solver
    }
}
