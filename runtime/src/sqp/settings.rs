//! Typed SQP settings with defaults and validation.

use core::time::Duration;

#[cfg(feature = "serde")]
use serde::{Deserialize, Serialize};

use super::SqpError;
use crate::kernel::{HessianMode, OcpDims};
use crate::qp::{QpIterationSettings, QpSettings, Regularization};

/// How far each call to `solve` iterates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
pub enum SqpMode {
    /// Iterate until the KKT tolerances are met (or a limit is hit).
    #[default]
    Converged,
    /// One real-time iteration per call: linearise at the current guess, solve one QP, take
    /// the full step (Diehl's RTI scheme; split into `prepare` / `feedback` for latency).
    RealTimeIteration,
}

/// How a QP step is turned into the next iterate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
pub enum Globalization {
    /// Backtracking on the l1 exact-penalty merit function with an Armijo condition.
    #[default]
    MeritLineSearch,
    /// Always take the full step (alpha = 1).
    FullStep,
    /// Backtracking filter line search (Waechter & Biegler 2006, as in IPOPT): a trial point
    /// is accepted when it sufficiently reduces the hard-constraint violation `theta` or the
    /// objective `phi` (cost + soft penalties) against the current point and every filter
    /// entry; Armijo on `phi` when the step is a clear descent step with small `theta`.
    /// No penalty weight is needed, so large soft-constraint multipliers do not stiffen it.
    Filter,
}

/// Parameters of the filter line search ([`Globalization::Filter`]); the step reduction,
/// Armijo fraction and smallest step are those of [`LineSearchSettings`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
pub struct FilterSettings {
    /// Required relative reduction of the violation theta, in (0, 1) (IPOPT `gamma_theta`).
    pub gamma_theta: f64,
    /// Required reduction of phi relative to theta, in (0, 1) (IPOPT `gamma_phi`).
    pub gamma_phi: f64,
    /// Switching-condition factor delta > 0: a step is an objective ("f-type") step when
    /// `alpha (-dphi)^s_phi > delta theta^s_theta`.
    pub switching_delta: f64,
    /// Exponent on theta in the switching condition (> 1).
    pub s_theta: f64,
    /// Exponent on the predicted decrease in the switching condition (>= 1; IPOPT uses 2.3).
    pub s_phi: f64,
    /// Trial points with `theta > theta_max_factor * max(1, theta_0)` are rejected (> 1).
    pub theta_max_factor: f64,
}

impl Default for FilterSettings {
    fn default() -> Self {
        FilterSettings { gamma_theta: 1e-5, gamma_phi: 1e-8, switching_delta: 1.0, s_theta: 1.1, s_phi: 2.3, theta_max_factor: 1e4 }
    }
}

/// Capacity of the filter (dominated entries are dropped; when full, the entry with the
/// largest theta is replaced).
pub const MAX_FILTER_ENTRIES: usize = 32;

/// Parameters of the merit line search.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
pub struct LineSearchSettings {
    /// Armijo sufficient-decrease fraction, in (0, 0.5).
    pub armijo: f64,
    /// Step reduction factor per backtrack, in (0, 1).
    pub backtrack: f64,
    /// Smallest step length tried before reporting a line-search failure, in (0, 1).
    pub min_step: f64,
    /// The penalty weight is kept at least `penalty_margin * max |multiplier|` (> 1).
    pub penalty_margin: f64,
    /// Penalty weight at the first iteration of a solve (> 0).
    pub initial_penalty: f64,
    /// Non-monotone memory: a step is compared with the largest merit of the last
    /// `memory` accepted iterates (Grippo-Lampariello-Lucidi), which lets full steps through
    /// the Maratos effect near a solution; 1 is the classic monotone Armijo rule.
    /// At most [`MAX_MERIT_MEMORY`].
    pub memory: usize,
    /// How the penalty weight follows the iterates ([`PenaltyUpdate`]).
    #[cfg_attr(feature = "serde", serde(default))]
    pub penalty_update: PenaltyUpdate,
}

/// The rule that raises the merit's penalty weight `rho` (it never decreases within a solve).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
pub enum PenaltyUpdate {
    /// `rho >= penalty_margin * max |multiplier|` of the hard constraints in the QP solution:
    /// the exact-penalty threshold, from the first iteration on.
    #[default]
    Multipliers,
    /// The QP model's rule (Nocedal & Wright, eq. 18.36):
    /// `rho >= (g^T d + sigma/2 d^T H d) / ((1 - 0.1) theta)` with `sigma = 1` if
    /// `d^T H d > 0`: the least weight for which the step reduces the merit's model by at
    /// least a tenth of `rho theta`. Far from a solution it is usually much smaller than the
    /// multiplier rule (the objective may rise while the violation falls); near it, it
    /// approaches `lambda^T c / |c|_1 <= max |lambda|`.
    Model,
}

/// Second-order corrections of the line searches (Nocedal & Wright, sec. 18.3; IPOPT's
/// `max_soc`): when the full step is rejected although it did not reduce the constraint
/// violation (the Maratos effect: the linearisation misses the curvature of the dynamics or
/// of h), the QP is solved once more with the same matrices and the constraint constants
/// shifted by the linearisation error at the trial point, and the corrected full step is
/// tried before backtracking. Each correction costs one QP solve (its interior-point
/// iterations are counted in the report and the work budget) and one trial point.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
pub struct SocSettings {
    /// Most corrections per SQP iteration (0: off).
    pub max_corrections: usize,
    /// A further correction is tried only if the last one reduced the violation of the trial
    /// point to at most `kappa` times the previous one, in (0, 1) (IPOPT `kappa_soc`).
    pub kappa: f64,
    /// Also correct in solves that continue from the previous solution (`warm_start`, after
    /// `shift`); `false`: only in cold solves, those that start from a guess
    /// (`set_initial_guess*`) or the default start, with zero multipliers.
    pub warm_solves: bool,
}

/// Off by default: on every cold start measured the corrections saved SQP iterations but cost
/// more interior-point iterations than they saved with the merit search (cart-pole swing-up
/// 61 -> 44 iterations but 584 -> 1068 QP iterations; canal-bench-v1 first solve 9 -> 10; a
/// planner cold start with a vessel cutting in ran out of its work budget). With the filter
/// they pay ([`SocSettings::enabled`], [`SqpSettings::cold_start`]).
impl Default for SocSettings {
    fn default() -> Self {
        SocSettings { max_corrections: 0, ..Self::enabled() }
    }
}

impl SocSettings {
    /// Up to 2 corrections per iteration in cold solves (`kappa` 0.99 as IPOPT): with the filter
    /// the cart-pole swing-up from hanging down takes 24 iterations instead of 31 (342 instead
    /// of 315 QP iterations; IPOPT: 60), only full steps, the same local minimum.
    pub fn enabled() -> Self {
        SocSettings { max_corrections: 2, kappa: 0.99, warm_solves: false }
    }
}

/// QP tolerances are at most this fraction of the SQP's ([`SqpSettings::effective_qp_settings`]).
pub const QP_TOL_FRACTION: f64 = 0.1;

/// Largest `LineSearchSettings::memory`.
pub const MAX_MERIT_MEMORY: usize = 8;

impl LineSearchSettings {
    /// The most trial points one line search evaluates: the step is reduced by `backtrack`
    /// until it falls below `min_step`.
    pub fn max_trials(&self) -> usize {
        let mut alpha = 1.0;
        let mut trials = 0;
        while alpha >= self.min_step && trials < 10_000 {
            trials += 1;
            alpha *= self.backtrack;
        }
        trials
    }
}

impl Default for LineSearchSettings {
    fn default() -> Self {
        LineSearchSettings { armijo: 1e-4, backtrack: 0.5, min_step: 1e-6, penalty_margin: 1.5, initial_penalty: 1.0, memory: 4, penalty_update: PenaltyUpdate::Multipliers }
    }
}

/// A deterministic budget on the work of one converged-mode solve, in modelled time: the
/// work counts of the solve weighted with unit costs (for instance milliseconds on a reference
/// computer, calibrated once). Unlike `max_time` it never depends on the host's speed or load,
/// so a simulation that uses it is reproducible, and a solve's modelled work never exceeds
/// `limit`:
/// * each SQP iteration costs `per_iteration` (linearisation, Hessians, QP assembly; the final
///   linearisation that checks convergence is charged too), each interior-point iteration
///   `per_qp_iteration` (both attempts of a QP), each line-search trial point `per_trial`;
/// * an iteration starts only if its worst case fits in what is left: `per_iteration` +
///   `min_qp_iterations` interior-point iterations + the largest number of trials the line
///   search can take ([`LineSearchSettings::max_trials`]); otherwise the solve stops with
///   [`SqpStatus::MaxIterations`](super::SqpStatus::MaxIterations);
/// * each QP is capped at the interior-point iterations that fit in what is left after that
///   reserve; a QP stopped by this cap ends the solve with `MaxIterations` too (no fallback
///   attempt), at the last accepted iterate.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
pub struct WorkBudget {
    /// Modelled work allowed per solve (> 0).
    pub limit: f64,
    /// Cost of one SQP iteration: linearisation, Hessians and QP assembly (>= 0).
    pub per_iteration: f64,
    /// Cost of one interior-point iteration (> 0).
    pub per_qp_iteration: f64,
    /// Cost of one line-search trial point (>= 0).
    pub per_trial: f64,
    /// Fewest interior-point iterations an iteration must be able to spend to be started (>= 1).
    pub min_qp_iterations: usize,
}

impl WorkBudget {
    /// The modelled work of a solve with these counts.
    pub fn work(&self, iterations: usize, qp_iterations: usize, trials: usize) -> f64 {
        self.per_iteration * iterations as f64 + self.per_qp_iteration * qp_iterations as f64 + self.per_trial * trials as f64
    }

    /// The same unit costs with the limit divided by `factor` (a computer `factor` times slower
    /// gets `limit / factor` of the reference computer's work in the same time).
    pub fn scaled(&self, factor: f64) -> Self {
        WorkBudget { limit: self.limit / factor, ..*self }
    }

    fn validate(&self) -> Result<(), SqpError> {
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if !(self.limit.is_finite() && self.limit > 0.0 && self.per_qp_iteration.is_finite() && self.per_qp_iteration > 0.0) {
            return Err(SqpError::InvalidSettings("work_budget: limit and per_qp_iteration must be finite and > 0"));
        }
        if !(nonneg(self.per_iteration) && nonneg(self.per_trial)) {
            return Err(SqpError::InvalidSettings("work_budget: per_iteration and per_trial must be finite and >= 0"));
        }
        if self.limit < self.per_iteration {
            return Err(SqpError::InvalidSettings("work_budget: limit must cover at least one linearisation (per_iteration)"));
        }
        if self.min_qp_iterations == 0 {
            return Err(SqpError::InvalidSettings("work_budget: min_qp_iterations must be >= 1"));
        }
        Ok(())
    }
}

/// Settings of the SQP solver.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
pub struct SqpSettings {
    /// Converged SQP or real-time iteration.
    pub mode: SqpMode,
    /// Exact Hessian of the Lagrangian or Gauss-Newton.
    #[cfg_attr(feature = "serde", serde(with = "HessianModeDef"))]
    pub hessian: HessianMode,
    /// Line search or full steps.
    pub globalization: Globalization,
    /// Line-search parameters (backtracking, Armijo, smallest step: both line searches;
    /// penalty and memory: [`Globalization::MeritLineSearch`]).
    pub line_search: LineSearchSettings,
    /// Filter parameters (used with [`Globalization::Filter`]).
    pub filter: FilterSettings,
    /// Second-order corrections of both line searches ([`SocSettings`]).
    #[cfg_attr(feature = "serde", serde(default))]
    pub soc: SocSettings,
    /// Hessian regularisation applied by the QP solver (the only place it is set for the
    /// SQP's QPs: `qp` has no regularisation fields).
    /// Default `Reduced`: the exact Hessian is kept where the reduced Hessian is positive
    /// definite, which keeps exact-Hessian SQP quadratically convergent with active nonlinear
    /// constraints (Mirror: 29 iterations mean on canal-bench-v1, Reduced: 3.2).
    #[cfg_attr(feature = "serde", serde(with = "RegularizationDef"))]
    pub regularization: Regularization,
    /// Eigenvalue floor / Levenberg weight / reduced-Hessian pivot floor of `regularization`
    /// (and of `fallback_regularization`).
    pub reg_eps: f64,
    /// Regularisation of a second attempt when the QP with `regularization` fails
    /// (iteration limit or numerical failure, e.g. a non-convex QP): the same QP is solved
    /// once more with this one. Equal to `regularization`: no second attempt.
    #[cfg_attr(feature = "serde", serde(with = "RegularizationDef"))]
    pub fallback_regularization: Regularization,
    /// Maximum number of SQP iterations (QP solves) per `solve` in converged mode.
    pub max_iter: usize,
    /// Wall-time limit of one `solve` (needs the `std` feature for a clock).
    pub max_time: Option<Duration>,
    /// Deterministic work limit of one converged-mode `solve` ([`WorkBudget`]); `None`: none.
    #[cfg_attr(feature = "serde", serde(default))]
    pub work_budget: Option<WorkBudget>,
    /// Tolerance on the stationarity of the Lagrangian (inf-norm).
    pub tol_stat: f64,
    /// Tolerance on the equality residual: dynamics defects and initial state (inf-norm).
    pub tol_eq: f64,
    /// Tolerance on the violation of hard inequalities and bounds (inf-norm).
    pub tol_ineq: f64,
    /// Tolerance on complementarity (inf-norm of multiplier x distance to bound).
    pub tol_comp: f64,
    /// Start each solve from the previous solution and multipliers (closed loop); when false
    /// every solve starts from x_k = x0, u_k = 0 (projected on the bounds), zero multipliers,
    /// unless `set_initial_guess` was called.
    pub warm_start: bool,
    /// Iteration settings of the interior-point QP solver (its tolerances are tightened to the
    /// SQP's: see [`SqpSettings::effective_qp_settings`]). With
    /// `qp.warm_start` the SQP starts each QP from a zero step and the current NLP
    /// multipliers (shifted ones after `shift`), its best prediction of the QP's solution.
    #[cfg_attr(feature = "serde", serde(with = "QpIterationSettingsDef"))]
    pub qp: QpIterationSettings,
}

impl Default for SqpSettings {
    fn default() -> Self {
        SqpSettings {
            mode: SqpMode::Converged,
            hessian: HessianMode::Exact,
            globalization: Globalization::MeritLineSearch,
            line_search: LineSearchSettings::default(),
            filter: FilterSettings::default(),
            soc: SocSettings::default(),
            regularization: Regularization::Reduced,
            reg_eps: 1e-6,
            fallback_regularization: Regularization::Mirror,
            max_iter: 100,
            max_time: None,
            work_budget: None,
            tol_stat: 1e-6,
            tol_eq: 1e-6,
            tol_ineq: 1e-6,
            tol_comp: 1e-6,
            warm_start: true,
            // warm-started from the SQP's multipliers: 10 instead of 18-35 interior-point
            // iterations per QP on canal-bench-v1
            // and without the QP end-game, which the SQP's own KKT test makes redundant: with it
            // the canal-bench-v1 median solve goes from 1.78 to 2.98 ms (6.6 instead of 5.1
            // interior-point iterations per QP)
            qp: QpIterationSettings { warm_start: true, polish: false, ..QpIterationSettings::default() },
        }
    }
}

impl SqpSettings {
    /// Defaults for real-time iteration (one QP per call, full step). Every QP is convexified
    /// where it needs it (Reduced: the Riccati recursion regularises the reduced Hessian where
    /// it is not positive definite, so each QP has a unique minimiser and RTI, which has no line
    /// search, never takes an unbounded step; where the reduced Hessian is positive definite the
    /// exact Hessian is kept, as the converged SQP does).
    pub fn real_time() -> Self {
        SqpSettings {
            mode: SqpMode::RealTimeIteration,
            globalization: Globalization::FullStep,
            regularization: Regularization::Reduced,
            ..Default::default()
        }
    }

    /// Defaults for cold starts on nonconvex problems (no guess near the solution): the filter
    /// line search with second-order corrections ([`SocSettings::enabled`]). On the cart-pole
    /// swing-up from hanging down at rest (`runtime/tests/common/cartpole.rs`): 24 iterations
    /// (the default merit search: 61; IPOPT: 60), IPOPT's local minimum.
    pub fn cold_start() -> Self {
        SqpSettings { globalization: Globalization::Filter, soc: SocSettings::enabled(), ..Default::default() }
    }

    /// Checks every field; the QP settings are checked by the QP solver when it is built.
    pub fn validate(&self) -> Result<(), SqpError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !(pos(self.tol_stat) && pos(self.tol_eq) && pos(self.tol_ineq) && pos(self.tol_comp)) {
            return Err(SqpError::InvalidSettings("KKT tolerances must be finite and > 0"));
        }
        if self.max_iter == 0 {
            return Err(SqpError::InvalidSettings("max_iter must be >= 1"));
        }
        if !pos(self.reg_eps) {
            return Err(SqpError::InvalidSettings("reg_eps must be finite and > 0"));
        }
        let ls = &self.line_search;
        if !(ls.armijo > 0.0 && ls.armijo < 0.5) {
            return Err(SqpError::InvalidSettings("line_search.armijo must be in (0, 0.5)"));
        }
        if !(ls.backtrack > 0.0 && ls.backtrack < 1.0) {
            return Err(SqpError::InvalidSettings("line_search.backtrack must be in (0, 1)"));
        }
        if !(ls.min_step > 0.0 && ls.min_step < 1.0) {
            return Err(SqpError::InvalidSettings("line_search.min_step must be in (0, 1)"));
        }
        if !(ls.penalty_margin.is_finite() && ls.penalty_margin > 1.0) {
            return Err(SqpError::InvalidSettings("line_search.penalty_margin must be finite and > 1"));
        }
        if ls.memory == 0 || ls.memory > MAX_MERIT_MEMORY {
            return Err(SqpError::InvalidSettings("line_search.memory must be in 1..=MAX_MERIT_MEMORY"));
        }
        if !pos(ls.initial_penalty) {
            return Err(SqpError::InvalidSettings("line_search.initial_penalty must be finite and > 0"));
        }
        let f = &self.filter;
        if !(f.gamma_theta > 0.0 && f.gamma_theta < 1.0 && f.gamma_phi > 0.0 && f.gamma_phi < 1.0) {
            return Err(SqpError::InvalidSettings("filter.gamma_theta and filter.gamma_phi must be in (0, 1)"));
        }
        if !(pos(f.switching_delta) && f.s_theta.is_finite() && f.s_theta > 1.0 && f.s_phi.is_finite() && f.s_phi >= 1.0) {
            return Err(SqpError::InvalidSettings("filter: switching_delta > 0, s_theta > 1, s_phi >= 1 required"));
        }
        if !(f.theta_max_factor.is_finite() && f.theta_max_factor > 1.0) {
            return Err(SqpError::InvalidSettings("filter.theta_max_factor must be finite and > 1"));
        }
        if !(self.soc.kappa > 0.0 && self.soc.kappa < 1.0) {
            return Err(SqpError::InvalidSettings("soc.kappa must be in (0, 1)"));
        }
        if let Some(b) = &self.work_budget {
            b.validate()?;
        }
        if let Some(t) = self.max_time {
            if t.is_zero() {
                return Err(SqpError::InvalidSettings("max_time must be > 0"));
            }
        }
        Ok(())
    }

    /// The QP settings of the fallback attempt (`fallback_regularization`). The attempt
    /// starts where the first one stopped (measured: on an infeasible QP that end point lets
    /// the second attempt certify infeasibility in 2 iterations, a cold start does not).
    pub fn fallback_qp_settings(&self, dims: &OcpDims) -> QpSettings {
        QpSettings { regularization: self.fallback_regularization, warm_start: true, ..self.effective_qp_settings(dims) }
    }

    /// The QP settings the solver uses for a model of dimensions `dims`: `qp` with this
    /// struct's regularisation, and QP tolerances tight enough for the SQP's. At a fixed
    /// point of the SQP the NLP's KKT residuals are those of the QP, so a QP solved less
    /// accurately than the SQP asks stalls it just above its tolerance:
    /// * stationarity, equality, inequality: at most `QP_TOL_FRACTION` of the SQP's;
    /// * complementarity: the QP measures the *mean* of its products `t_i lam_i` while the
    ///   SQP's test is the *largest* `|lam_i gap_i|`; with `m` sides the largest product is at
    ///   most `m` times the mean, so the QP's tolerance is at most
    ///   `QP_TOL_FRACTION * tol_comp / m` with `m` the number of bound sides of the model
    ///   (measured: an active thrust bound among ~500 rows stalled the SQP at comp 1.5e-6 with
    ///   the QP's default 1e-8). In real-time iteration there is no KKT test to stall (one QP
    ///   per step, full step), so `m` is not applied there: the QP's complementarity tolerance
    ///   is `min(qp.tol_comp, QP_TOL_FRACTION * tol_comp)` (measured on canal-bench-v1, 200
    ///   steps: 4.73 -> 4.22 interior-point iterations per RTI step, the RTI closed-loop cost
    ///   3001.667523 -> 3001.667501).
    pub fn effective_qp_settings(&self, dims: &OcpDims) -> QpSettings {
        let sides = match self.mode {
            SqpMode::Converged => 2 * (dims.n * (dims.nx + dims.nu + dims.nh) + dims.nh_e),
            SqpMode::RealTimeIteration => 1,
        };
        let it = QpIterationSettings {
            tol_stat: self.qp.tol_stat.min(QP_TOL_FRACTION * self.tol_stat),
            tol_eq: self.qp.tol_eq.min(QP_TOL_FRACTION * self.tol_eq),
            tol_ineq: self.qp.tol_ineq.min(QP_TOL_FRACTION * self.tol_ineq),
            tol_comp: self.qp.tol_comp.min(QP_TOL_FRACTION * self.tol_comp / sides.max(1) as f64),
            ..self.qp
        };
        QpSettings::with_regularization(it, self.regularization, self.reg_eps)
    }
}

// serde mirrors of the foreign (kernel / QP) settings types, so settings round-trip through
// JSON snapshots without the QP module depending on serde.

#[cfg(feature = "serde")]
#[derive(Serialize, Deserialize)]
#[serde(remote = "HessianMode")]
pub(crate) enum HessianModeDef {
    Exact,
    GaussNewton,
}

#[cfg(feature = "serde")]
#[derive(Serialize, Deserialize)]
#[serde(remote = "Regularization")]
pub(crate) enum RegularizationDef {
    None,
    Mirror,
    Project,
    Levenberg,
    Reduced,
}

#[cfg(feature = "serde")]
#[derive(Serialize, Deserialize)]
#[serde(remote = "QpIterationSettings")]
pub(crate) struct QpIterationSettingsDef {
    max_iter: usize,
    tol_stat: f64,
    tol_eq: f64,
    tol_ineq: f64,
    tol_comp: f64,
    warm_start: bool,
    #[serde(default)]
    polish: bool,
}

#[cfg(feature = "serde")]
#[derive(Serialize, Deserialize)]
#[serde(remote = "QpSettings")]
pub(crate) struct QpSettingsDef {
    max_iter: usize,
    tol_stat: f64,
    tol_eq: f64,
    tol_ineq: f64,
    tol_comp: f64,
    #[serde(with = "RegularizationDef")]
    regularization: Regularization,
    reg_eps: f64,
    warm_start: bool,
    #[serde(default)]
    polish: bool,
}
