//! Structured QP for optimal control: data, solution, settings and report types, and the
//! interior-point solver that factorises its Newton systems with a Riccati recursion.
//!
//! The QP, in the SQP's step variables, is
//!
//! ```text
//!  min  sum_k  0.5 z_k^T H_k z_k + g_k^T z_k  +  sum_{soft rows} l1 (sl + su) + 0.5 l2 (sl^2 + su^2)
//!  s.t. x_0 = x0                                   (fixed)
//!       x_{k+1} = A_k x_k + B_k u_k + b_k          k = 0..N-1
//!       lbx_k <= x_k <= ubx_k,  lbu_k <= u_k <= ubu_k
//!       lg_k - sl_k <= C_k x_k + D_k u_k <= ug_k + su_k,  sl, su >= 0 (only on soft rows)
//! ```
//!
//! with `z_k = [x_k; u_k]` (stage N has no input). Bounds may be infinite: those sides are
//! dropped. All matrices are dense column-major.
//!
//! Multiplier convention (all inequality multipliers are >= 0), used by the SQP:
//! `L = cost + sum_k pi_k^T (A_k x_k + B_k u_k + b_k - x_{k+1})
//!       + lam_ug^T (C x + D u - ug - su) + lam_lg^T (lg - sl - C x - D u)
//!       + lam_ubx^T (x - ubx) + lam_lbx^T (lbx - x) + (same for u)`.

#[cfg(feature = "alloc")]
use alloc::{vec, vec::Vec};

/// Data of one stage. At the terminal stage `nu = 0` and `a`, `b`, `bvec` are empty.
#[cfg(feature = "alloc")]
#[derive(Debug, Clone, PartialEq)]
pub struct QpStage {
    /// Number of inputs at this stage (0 at the terminal stage).
    pub nu: usize,
    /// Number of general constraint rows.
    pub ng: usize,
    /// Hessian of `[x; u]`, (nx+nu)^2, column-major, symmetric.
    pub h: Vec<f64>,
    /// Gradient of `[x; u]`, nx+nu.
    pub g: Vec<f64>,
    /// Dynamics `A_k`, nx x nx (empty at the terminal stage).
    pub a: Vec<f64>,
    /// Dynamics `B_k`, nx x nu (empty at the terminal stage).
    pub b: Vec<f64>,
    /// Dynamics offset `b_k`, nx (empty at the terminal stage).
    pub bvec: Vec<f64>,
    /// Constraint matrix on x, ng x nx.
    pub c: Vec<f64>,
    /// Constraint matrix on u, ng x nu.
    pub d: Vec<f64>,
    /// Lower bounds of the general constraint rows (may be -inf).
    pub lg: Vec<f64>,
    /// Upper bounds of the general constraint rows (may be +inf).
    pub ug: Vec<f64>,
    /// Lower state bounds (may be -inf); ignored at stage 0 because x_0 is fixed.
    pub lbx: Vec<f64>,
    /// Upper state bounds (may be +inf); ignored at stage 0.
    pub ubx: Vec<f64>,
    /// Lower input bounds (may be -inf).
    pub lbu: Vec<f64>,
    /// Upper input bounds (may be +inf).
    pub ubu: Vec<f64>,
    /// Per general row: `Some` when the row is soft.
    pub soft: Vec<Option<crate::kernel::SoftPenalty>>,
}

#[cfg(feature = "alloc")]
impl QpStage {
    /// A stage of zeros with infinite bounds.
    pub fn zeros(nx: usize, nu: usize, ng: usize, terminal: bool) -> Self {
        let nz = nx + nu;
        let nxd = if terminal { 0 } else { nx };
        QpStage {
            nu,
            ng,
            h: vec![0.0; nz * nz],
            g: vec![0.0; nz],
            a: vec![0.0; nxd * nx],
            b: vec![0.0; nxd * nu],
            bvec: vec![0.0; nxd],
            c: vec![0.0; ng * nx],
            d: vec![0.0; ng * nu],
            lg: vec![f64::NEG_INFINITY; ng],
            ug: vec![f64::INFINITY; ng],
            lbx: vec![f64::NEG_INFINITY; nx],
            ubx: vec![f64::INFINITY; nx],
            lbu: vec![f64::NEG_INFINITY; nu],
            ubu: vec![f64::INFINITY; nu],
            soft: vec![None; ng],
        }
    }
}

/// An optimal-control-structured QP with horizon `N = stages.len() - 1`.
#[cfg(feature = "alloc")]
#[derive(Debug, Clone, PartialEq)]
pub struct OcpQp {
    /// Number of states (the same at every stage).
    pub nx: usize,
    /// Stages 0..=N; the last one is terminal (nu = 0).
    pub stages: Vec<QpStage>,
    /// Fixed value of x_0.
    pub x0: Vec<f64>,
}

#[cfg(feature = "alloc")]
impl OcpQp {
    /// Zero QP with `n` intervals, `nu` inputs per stage and `ng[k]` general rows at stage k.
    pub fn zeros(nx: usize, nu: usize, ng: &[usize]) -> Self {
        let n = ng.len() - 1;
        let stages = (0..=n).map(|k| QpStage::zeros(nx, if k == n { 0 } else { nu }, ng[k], k == n)).collect();
        OcpQp { nx, stages, x0: vec![0.0; nx] }
    }
    /// Horizon length N.
    pub fn horizon(&self) -> usize {
        self.stages.len().saturating_sub(1)
    }
}

/// Primal-dual solution of an [`OcpQp`], laid out stage by stage like the data.
#[cfg(feature = "alloc")]
#[derive(Debug, Clone, PartialEq, Default)]
pub struct QpSolution {
    /// States x_0..x_N.
    pub x: Vec<Vec<f64>>,
    /// Inputs u_0..u_{N-1}.
    pub u: Vec<Vec<f64>>,
    /// Dynamics multipliers pi_0..pi_{N-1} (nx each).
    pub pi: Vec<Vec<f64>>,
    /// Multipliers of the lower state bounds, per stage.
    pub lam_lbx: Vec<Vec<f64>>,
    /// Multipliers of the upper state bounds, per stage.
    pub lam_ubx: Vec<Vec<f64>>,
    /// Multipliers of the lower input bounds, per stage (empty at N).
    pub lam_lbu: Vec<Vec<f64>>,
    /// Multipliers of the upper input bounds, per stage (empty at N).
    pub lam_ubu: Vec<Vec<f64>>,
    /// Multipliers of the lower general bounds, per stage.
    pub lam_lg: Vec<Vec<f64>>,
    /// Multipliers of the upper general bounds, per stage.
    pub lam_ug: Vec<Vec<f64>>,
    /// Lower slacks of the general rows (zero on hard rows), per stage.
    pub sl: Vec<Vec<f64>>,
    /// Upper slacks of the general rows (zero on hard rows), per stage.
    pub su: Vec<Vec<f64>>,
}

#[cfg(feature = "alloc")]
impl QpSolution {
    /// A zero solution shaped for `qp`.
    pub fn for_qp(qp: &OcpQp) -> Self {
        let nx = qp.nx;
        let n = qp.horizon();
        let per = |f: &dyn Fn(&QpStage) -> usize| qp.stages.iter().map(|s| vec![0.0; f(s)]).collect::<Vec<_>>();
        QpSolution {
            x: (0..=n).map(|_| vec![0.0; nx]).collect(),
            u: qp.stages[..n].iter().map(|s| vec![0.0; s.nu]).collect(),
            pi: (0..n).map(|_| vec![0.0; nx]).collect(),
            lam_lbx: per(&|_| nx),
            lam_ubx: per(&|_| nx),
            lam_lbu: per(&|s| s.nu),
            lam_ubu: per(&|s| s.nu),
            lam_lg: per(&|s| s.ng),
            lam_ug: per(&|s| s.ng),
            sl: per(&|s| s.ng),
            su: per(&|s| s.ng),
        }
    }
}

/// How an indefinite stage Hessian is made positive definite before the QP is solved.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Regularization {
    /// Use the Hessian as given (it must be positive semidefinite with a PD reduced Hessian).
    None,
    /// Eigen-decompose each stage block and replace eigenvalues below `eps` by `|lambda|`
    /// floored at `eps` (the "mirror" of acados).
    #[default]
    Mirror,
    /// Eigen-decompose each stage block and clip eigenvalues below `eps` to `eps`
    /// (the "project" of acados).
    Project,
    /// Add `eps * I` to every stage block (a Levenberg-Marquardt term).
    Levenberg,
    /// Leave the stage blocks as given (they may be indefinite) and regularise only the
    /// reduced Hessian, inside the Riccati recursion: when the input block of a stage is not
    /// positive definite (with the barrier terms of the current interior-point iterate), the
    /// smallest shift `eps 4^j` that makes its pivots exceed `eps` is added to that stage's
    /// input block of the Hessian for the rest of the solve (HPIPM's approach). Where the
    /// reduced Hessian is positive definite the QP is solved with the exact Hessian, so an
    /// exact-Hessian SQP keeps its quadratic convergence with active nonlinear constraints.
    Reduced,
}

/// Settings of the interior-point QP solver.
///
/// The regularisation fields belong to the QP only when it is used on its own; inside the
/// SQP the regularisation is chosen by the SQP ([`crate::sqp::SqpSettings::regularization`])
/// and the SQP's QP settings are a [`QpIterationSettings`], which has no such fields: each
/// setting has one source.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpSettings {
    /// Maximum number of interior-point iterations.
    pub max_iter: usize,
    /// Tolerance on the stationarity residual (inf-norm).
    pub tol_stat: f64,
    /// Tolerance on the equality (dynamics) residual (inf-norm).
    pub tol_eq: f64,
    /// Tolerance on the inequality residual (inf-norm).
    pub tol_ineq: f64,
    /// Tolerance on the complementarity measure (mean of s_i * lam_i).
    pub tol_comp: f64,
    /// Hessian regularisation applied to each stage block before solving.
    pub regularization: Regularization,
    /// Eigenvalue floor / Levenberg weight used by `regularization`.
    pub reg_eps: f64,
    /// Start from the primal-dual point in the solution passed to `solve` (pushed inside).
    pub warm_start: bool,
    /// After every tolerance is met, drive complementarity 1000x further down (at most 4 extra
    /// iterations, each kept only if the residuals stay within tolerance). An interior point
    /// at mean complementarity mu can sit O(sqrt(mu)) off weakly active constraints; the
    /// end-game brings the solution to ~1e-7 of an exact QP solution (measured against
    /// Clarabel) at ~15 % more iterations. The SQP turns it off: its own KKT test decides.
    pub polish: bool,
}

impl Default for QpSettings {
    fn default() -> Self {
        QpSettings {
            max_iter: 50,
            tol_stat: 1e-8,
            tol_eq: 1e-8,
            tol_ineq: 1e-8,
            tol_comp: 1e-8,
            regularization: Regularization::Mirror,
            reg_eps: 1e-6,
            warm_start: false,
            polish: true,
        }
    }
}

impl QpSettings {
    /// Checks that every setting is in range.
    pub fn validate(&self) -> Result<(), QpError> {
        self.iteration().validate()?;
        if !(self.reg_eps.is_finite() && self.reg_eps >= 0.0) {
            return Err(QpError::InvalidSettings("reg_eps must be non-negative and finite"));
        }
        if self.regularization != Regularization::None && self.reg_eps == 0.0 {
            return Err(QpError::InvalidSettings("reg_eps must be positive when a regularisation is selected"));
        }
        Ok(())
    }

    /// The iteration part (everything but the regularisation).
    pub fn iteration(&self) -> QpIterationSettings {
        QpIterationSettings {
            max_iter: self.max_iter,
            tol_stat: self.tol_stat,
            tol_eq: self.tol_eq,
            tol_ineq: self.tol_ineq,
            tol_comp: self.tol_comp,
            warm_start: self.warm_start,
            polish: self.polish,
        }
    }

    /// Settings from an iteration part and a regularisation.
    pub fn with_regularization(it: QpIterationSettings, regularization: Regularization, reg_eps: f64) -> Self {
        QpSettings {
            max_iter: it.max_iter,
            tol_stat: it.tol_stat,
            tol_eq: it.tol_eq,
            tol_ineq: it.tol_ineq,
            tol_comp: it.tol_comp,
            regularization,
            reg_eps,
            warm_start: it.warm_start,
            polish: it.polish,
        }
    }
}

/// The interior-point iteration settings without the Hessian regularisation: what the SQP
/// lets its user set for its QPs (the SQP itself picks the regularisation).
/// Fields as in [`QpSettings`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpIterationSettings {
    /// Maximum number of interior-point iterations.
    pub max_iter: usize,
    /// Tolerance on the stationarity residual (inf-norm).
    pub tol_stat: f64,
    /// Tolerance on the equality (dynamics) residual (inf-norm).
    pub tol_eq: f64,
    /// Tolerance on the inequality residual (inf-norm).
    pub tol_ineq: f64,
    /// Tolerance on the complementarity measure (mean of s_i * lam_i).
    pub tol_comp: f64,
    /// Start from the primal-dual point given (see [`QpSettings::warm_start`]).
    pub warm_start: bool,
    /// End-game after convergence (see [`QpSettings::polish`]).
    pub polish: bool,
}

impl Default for QpIterationSettings {
    fn default() -> Self {
        QpSettings::default().iteration()
    }
}

impl QpIterationSettings {
    /// Checks that every setting is in range.
    pub fn validate(&self) -> Result<(), QpError> {
        if self.max_iter == 0 {
            return Err(QpError::InvalidSettings("max_iter must be at least 1"));
        }
        let tols = [self.tol_stat, self.tol_eq, self.tol_ineq, self.tol_comp];
        if tols.iter().any(|t| !(t.is_finite() && *t > 0.0)) {
            return Err(QpError::InvalidSettings("tolerances must be positive and finite"));
        }
        Ok(())
    }
}

/// A hard failure of the QP solver (bad input); non-convergence is a [`QpStatus`] instead.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    /// A vector or matrix has the wrong length.
    #[error("QP stage {stage}: `{what}` has length {got}, expected {expected}")]
    Dimension {
        /// Stage index (0..=N); for the horizon itself, the number of stages expected.
        stage: usize,
        /// Field name, e.g. `"h"` or `"sol.lam_ug"`.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A data entry is NaN or an infinity where none is allowed.
    #[error("QP stage {stage}: `{what}[{index}]` is not finite")]
    NonFinite {
        /// Stage index.
        stage: usize,
        /// Field name.
        what: &'static str,
        /// Index into the (column-major) field.
        index: usize,
    },
    /// A soft row has a negative quadratic penalty `l2`, which makes the QP non-convex.
    #[error("QP stage {stage}: soft row {index} has a negative quadratic penalty l2")]
    NegativePenalty {
        /// Stage index.
        stage: usize,
        /// General row index.
        index: usize,
    },
    /// A setting is out of range.
    #[error("invalid QP settings: {0}")]
    InvalidSettings(&'static str),
    /// The memory block given to [`QpSolverIn::new_in`] is too small.
    #[error(transparent)]
    Memory(#[from] crate::mem::MemoryError),
}

/// Outcome of a QP solve (an outcome, not an error).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum QpStatus {
    /// All residuals are below their tolerances.
    #[default]
    Solved,
    /// Stopped at `max_iter`.
    MaxIterations,
    /// The constraints are (numerically) inconsistent.
    PrimalInfeasible,
    /// A factorisation broke down or the iterates became non-finite.
    NumericalFailure,
}

/// What a QP solve did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct QpReport {
    /// Status.
    pub status: QpStatus,
    /// Interior-point iterations.
    pub iterations: usize,
    /// Objective value at the returned point (including slack penalties).
    pub objective: f64,
    /// Stationarity residual (inf-norm).
    pub res_stat: f64,
    /// Equality residual (inf-norm).
    pub res_eq: f64,
    /// Inequality residual (inf-norm).
    pub res_ineq: f64,
    /// Complementarity measure.
    pub res_comp: f64,
}

mod data;
mod ipm;
mod regularize;
mod riccati;
mod rows;

pub use ipm::{QpDims, QpSolver, QpSolverIn, StageKernels};
