//! What a solve did: status, residuals, timing and the worst violations by model name.

use crate::qp::{QpReport, QpStatus};

/// One SQP iteration as logged by the solver ([`crate::sqp::SqpSolver::iteration_log`]):
/// the residuals at the linearisation point, then what the QP and the step acceptance did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IterationRecord {
    /// Iteration index (0 = the starting point).
    pub iteration: usize,
    /// KKT residuals at the linearisation point (as in [`SqpReport`]).
    pub res_stat: f64,
    /// Equality residual.
    pub res_eq: f64,
    /// Hard inequality violation.
    pub res_ineq: f64,
    /// Complementarity.
    pub res_comp: f64,
    /// Cost plus soft penalties (phi).
    pub objective: f64,
    /// l1 norm of all hard constraint violations incl. dynamics and x0 (theta).
    pub violation: f64,
    /// Merit weight rho after its update (merit line search; 0 otherwise).
    pub merit_penalty: f64,
    /// Step length taken (0 when the iteration stopped before or in the step).
    pub step: f64,
    /// Trial points evaluated by the line search.
    pub trials: usize,
    /// Interior-point iterations of this QP (both attempts when the fallback was used).
    pub qp_iterations: usize,
    /// Status of the QP (of the fallback attempt when it was used).
    pub qp_status: QpStatus,
    /// The QP was re-solved with the fallback regularisation.
    pub qp_fallback: bool,
    /// Second-order corrections solved in this iteration's line search (their interior-point
    /// iterations are in `qp_iterations`); the step is a corrected one if `step` is 1 and
    /// the last correction was accepted.
    pub corrections: usize,
}

/// Outcome of a solve (an outcome, not an error: the iterate is always available).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SqpStatus {
    /// All four KKT residuals are below their tolerances.
    #[default]
    Converged,
    /// One real-time iteration was done (RTI mode); the residuals are those at the
    /// linearisation point, i.e. of the guess before the step.
    RealTimeIteration,
    /// `max_iter` QPs were solved without meeting the tolerances, or the work budget
    /// (`SqpSettings::work_budget`) had no room for another iteration.
    MaxIterations,
    /// `max_time` elapsed.
    MaxTime,
    /// The QP solver stopped without a solution (iteration limit or numerical failure).
    QpFailure,
    /// The linearised constraints are inconsistent (QP primal infeasible), or the line search
    /// cannot reduce a constraint violation above tolerance.
    Infeasible,
    /// No step length down to `min_step` decreased the merit function at a feasible point.
    LineSearchFailure,
}

/// Which kind of constraint a [`Violation`] refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConstraintKind {
    /// x_0 differs from the measured state.
    InitialState,
    /// Dynamics defect `F(x_k, u_k) - x_{k+1}`, component named by the state.
    Dynamics,
    /// State bound, named by the state.
    StateBound,
    /// Input bound, named by the input.
    InputBound,
    /// Row of the stage constraint h, named by its `ConstraintSpec.name`.
    Stage,
    /// Row of the terminal constraint h_N, named by its `ConstraintSpec.name`.
    Terminal,
}

/// One violated constraint at the returned iterate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Violation {
    /// Kind of constraint.
    pub kind: ConstraintKind,
    /// Model name (constraint row, state or input name).
    pub name: &'static str,
    /// Stage k.
    pub stage: usize,
    /// Row / component index.
    pub index: usize,
    /// Amount of violation (> 0).
    pub amount: f64,
}

/// Number of worst violations kept in a report.
pub const WORST_VIOLATIONS: usize = 5;

/// Wall time per phase of a solve, in seconds (zero without the `std` feature).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SqpTiming {
    /// Kernel evaluations for linearisation (values, Jacobians, Hessians) and QP assembly.
    pub kernels: f64,
    /// QP solves.
    pub qp: f64,
    /// Line search (merit evaluations at trial points).
    pub line_search: f64,
    /// Whole call.
    pub total: f64,
    /// RTI preparation phase (linearise + build QP), 0 in converged mode.
    pub prepare: f64,
    /// RTI feedback phase (set x0, solve QP, update), 0 in converged mode.
    pub feedback: f64,
}

/// Report of the last `solve`, `prepare`/`feedback` or `rti_step`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SqpReport {
    /// Outcome.
    pub status: SqpStatus,
    /// SQP iterations (QP solves that produced a step).
    pub iterations: usize,
    /// Interior-point iterations summed over all QPs (fallback attempts included).
    pub qp_iterations: usize,
    /// QPs solved a second time with `SqpSettings::fallback_regularization`.
    pub qp_fallbacks: usize,
    /// Line-search trial points evaluated.
    pub line_search_trials: usize,
    /// Second-order corrections (extra QP solves of the line search; their interior-point
    /// iterations are in `qp_iterations`) and how many of them gave the accepted step.
    pub corrections: usize,
    /// Accepted second-order corrections.
    pub corrections_accepted: usize,
    /// Modelled work of the solve by `SqpSettings::work_budget` (0 without one).
    pub work: f64,
    /// Stationarity of the Lagrangian (inf-norm) at the returned iterate.
    pub res_stat: f64,
    /// Equality residual: dynamics defects and x_0 - x̂_0 (inf-norm).
    pub res_eq: f64,
    /// Violation of hard bounds and constraint rows (inf-norm).
    pub res_ineq: f64,
    /// Complementarity (inf-norm of multiplier x distance to its bound).
    pub res_comp: f64,
    /// Objective (cost + soft-constraint penalties) at the returned iterate.
    pub objective: f64,
    /// l1 merit penalty weight at the end.
    pub merit_penalty: f64,
    /// Step length of the last iteration.
    pub last_step: f64,
    /// Report of the last QP solve.
    pub last_qp: QpReport,
    /// Wall time per phase.
    pub timing: SqpTiming,
    /// Worst violated constraints, largest first (filled when not converged; `None` pads).
    pub worst_violations: [Option<Violation>; WORST_VIOLATIONS],
}

impl SqpReport {
    /// Whether the status is [`SqpStatus::Converged`].
    pub fn converged(&self) -> bool {
        self.status == SqpStatus::Converged
    }
    /// The worst violations present, largest first.
    pub fn violations(&self) -> impl Iterator<Item = &Violation> {
        self.worst_violations.iter().flatten()
    }
}

/// Keeps the `WORST_VIOLATIONS` largest entries, sorted, without allocating.
pub(crate) fn insert_violation(list: &mut [Option<Violation>; WORST_VIOLATIONS], v: Violation) {
    let pos = list.iter().position(|e| e.is_none_or(|e| v.amount > e.amount));
    if let Some(pos) = pos {
        for j in (pos + 1..WORST_VIOLATIONS).rev() {
            list[j] = list[j - 1];
        }
        list[pos] = Some(v);
    }
}
