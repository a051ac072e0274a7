//! Sequential quadratic programming on [`OcpKernels`].
//!
//! Each iteration linearises the NLP at the iterate `w = (x, u)` with multipliers
//! `(pi, lam)` and solves, in the step variables `d = (dx, du)`,
//!
//! ```text
//!  min  sum_k 0.5 d_k^T H_k d_k + g_k^T d_k  (+ soft penalties)
//!  s.t. dx_0 = x̂_0 - x_0,   dx_{k+1} = A_k dx_k + B_k du_k + (F(x_k, u_k) - x_{k+1})
//!       lbx_k - x_k <= dx_k <= ubx_k - x_k,   lbu_k - u_k <= du_k <= ubu_k - u_k
//!       lh_k - h_k <= C_k dx_k + D_k du_k <= uh_k - h_k
//! ```
//!
//! with `H_k` the Hessian of `l + pi_k^T F + (lam_uh - lam_lh)^T h` (exact) or its
//! Gauss-Newton approximation, `g_k` the cost gradient and `A, B, C, D` the Jacobians.
//! The QP multipliers are the next multiplier estimates. Steps are accepted by a
//! backtracking l1-merit line search, a filter line search, or taken in full; in
//! real-time-iteration mode one QP is solved per call, split into `prepare` (everything that
//! does not need x̂_0) and `feedback` (set x̂_0, solve, update).
//!
//! Defaults ([`SqpSettings::default`]) and why (measured on canal-bench-v1 and the planner):
//! * the exact Hessian is handed to the QP unmodified and only the *reduced* Hessian is
//!   regularised where it is not positive definite ([`Regularization::Reduced`]): convexifying
//!   each stage block (Mirror) changes the Hessian wherever a nonlinear constraint is active
//!   and turned quadratic into linear convergence (15-100 iterations instead of 3-6);
//!   a QP that still fails is solved again with Mirror (`fallback_regularization`);
//! * each QP is warm-started from a zero step and the current multipliers;
//! * the QP tolerances are tied to the SQP's ([`SqpSettings::effective_qp_settings`]);
//! * no second-order corrections ([`SocSettings`]): they save SQP iterations on cold starts
//!   but cost more QP iterations with the merit search; [`SqpSettings::cold_start`] (filter
//!   with corrections) takes the cart-pole swing-up from hanging down in 24 iterations
//!   instead of 61 (IPOPT: 60).
//!
//! [`Regularization::Reduced`]: crate::qp::Regularization::Reduced
//!
//! ```no_run
//! # use mpc_runtime::{OcpKernels, sqp::{OcpProblem, SqpSettings, SqpSolver, SqpStatus}};
//! # fn demo<K: OcpKernels>(kernels: K, x_measured: &[f64]) -> Result<(), mpc_runtime::sqp::SqpError> {
//! let mut problem = OcpProblem::new(kernels.info())?;
//! let mut solver = SqpSolver::new(kernels, SqpSettings::default())?;
//! problem.set_x0(x_measured)?;
//! let report = solver.solve(&problem)?;
//! if report.status != SqpStatus::Converged {
//!     for v in report.violations() {
//!         eprintln!("{} at stage {} violated by {:.2e}", v.name, v.stage, v.amount);
//!     }
//! }
//! let u0 = solver.u(0); // apply, then shift for the next sample
//! # let _ = u0;
//! solver.shift(1);
//! # Ok(()) }
//! ```

mod clock;
pub use clock::{Clock, DefaultClock, NoClock};
#[cfg(feature = "std")]
pub use clock::StdClock;
mod error;
mod eval;
mod globalization;
mod problem;
mod report;
mod settings;
mod workspace;

pub use error::SqpError;
pub use problem::{validate_model, OcpProblem, OcpProblemIn};
pub use report::{ConstraintKind, IterationRecord, SqpReport, SqpStatus, SqpTiming, Violation, WORST_VIOLATIONS};
pub use settings::{FilterSettings, Globalization, LineSearchSettings, PenaltyUpdate, SocSettings, SqpMode, SqpSettings, WorkBudget, MAX_FILTER_ENTRIES, MAX_MERIT_MEMORY, QP_TOL_FRACTION};
pub use workspace::{Multipliers, SqpWorkspace};

#[cfg(feature = "serde")]
pub(crate) use settings::QpSettingsDef;

use crate::kernel::{HessianMode, ModelInfo, OcpKernels};
use crate::qp::QpStatus;
#[cfg(feature = "alloc")]
use crate::qp::{OcpQp, QpSolution};
use clock::Stopwatch;
use error::{check_finite, check_len};
use globalization::LineSearch;

/// The SQP solver: owns the kernels and the settings; every buffer of the SQP, of its QP
/// (data, iterate, factorisation) and its iteration log is in one memory block, the caller's
/// ([`SqpSolverIn::new_in`], sized by [`SqpSolverIn::memory_size`]) or its own heap block
/// ([`SqpSolver::new`], the owned convenience).
/// Nothing allocates in `solve`, `prepare`, `feedback`, `rti_step` or `shift`.
#[derive(Debug)]
pub struct SqpSolverIn<'a, K: OcpKernels, C: Clock = DefaultClock> {
    kernels: K,
    /// Clock of `max_time` and the timing report.
    clock: C,
    info: ModelInfo,
    settings: SqpSettings,
    ws: SqpWorkspace<'a>,
    report: SqpReport,
    /// The iterate holds a solution or a guess (else the next solve initialises it).
    initialized: bool,
    /// `set_initial_guess` was called since the last solve.
    guess_pending: bool,
    /// A QP was prepared at the current iterate and not yet used by `feedback`.
    prepared: bool,
    /// l1 merit penalty weight.
    rho: f64,
    /// Recent merit values (non-monotone line search).
    merit_history: globalization::MeritHistory,
    /// Filter of the filter line search.
    filter: globalization::Filter,
    /// Per-iteration records of the last solve (room for `max_iter + 1` of the settings the
    /// solver was built with); the first `log_len` are filled.
    log: &'a mut [IterationRecord],
    log_len: usize,
    /// The last QP was solved with the fallback regularisation.
    last_qp_fallback: bool,
    /// The current solve started from a guess or the default start, not from the previous
    /// solution (second-order corrections apply, see `SocSettings::warm_solves`).
    cold_solve: bool,
    /// The heap block of an owned solver (`None` in a caller's block); freed last.
    #[cfg(feature = "alloc")]
    _owned: Option<crate::mem::OwnedBlock>,
}

/// An [`SqpSolverIn`] in its own heap block.
pub type SqpSolver<K> = SqpSolverIn<'static, K, DefaultClock>;

#[cfg(feature = "alloc")]
impl<K: OcpKernels> SqpSolverIn<'static, K, DefaultClock> {
    /// Validates the settings and the model description, and places the solver in its own
    /// heap block of [`memory_size`](SqpSolverIn::memory_size) bytes.
    pub fn new(kernels: K, settings: SqpSettings) -> Result<Self, SqpError> {
        let info = *kernels.info();
        validate_model(&info)?;
        Self::check_settings(&info, &settings, &DefaultClock::default())?;
        let (owned, block) = crate::mem::OwnedBlock::new(Self::memory_size(&info, &settings));
        let mut solver = Self::place(kernels, settings, block, DefaultClock::default())?;
        solver._owned = Some(owned);
        Ok(solver)
    }
}

impl<'a, K: OcpKernels> SqpSolverIn<'a, K, DefaultClock> {
    /// Validates the settings and the model description, and places every buffer of the
    /// solver in `block` (at least [`memory_size`](Self::memory_size) bytes, any alignment).
    /// The clock is the [`DefaultClock`] (`std::time` with `std`; none without).
    pub fn new_in(kernels: K, settings: SqpSettings, block: &'a mut [u8]) -> Result<Self, SqpError> {
        Self::new_in_with_clock(kernels, settings, block, DefaultClock::default())
    }
}

impl<'a, K: OcpKernels, C: Clock> SqpSolverIn<'a, K, C> {
    /// Bytes of the memory block a solver for `info`'s model with `settings` needs (any
    /// alignment of the block): from the dimensions and `settings.max_iter` (iteration log).
    pub fn memory_size(info: &ModelInfo, settings: &SqpSettings) -> usize {
        let mut a = crate::mem::Arena::counting();
        let _ = SqpWorkspace::build(&mut a, info.dims, settings.effective_qp_settings(&info.dims));
        let _ = a.slice(settings.max_iter.saturating_add(1), IterationRecord::default());
        a.used()
    }


    /// [`new_in`](Self::new_in) with the integrator's clock (for `max_time` and timing).
    pub fn new_in_with_clock(kernels: K, settings: SqpSettings, block: &'a mut [u8], clock: C) -> Result<Self, SqpError> {
        let info = *kernels.info();
        validate_model(&info)?;
        Self::check_settings(&info, &settings, &clock)?;
        Self::place(kernels, settings, block, clock)
    }

    fn place(kernels: K, settings: SqpSettings, block: &'a mut [u8], clock: C) -> Result<Self, SqpError> {
        let info = *kernels.info();
        let required = Self::memory_size(&info, &settings);
        if block.len() < required {
            return Err(SqpError::Memory(crate::mem::MemoryError { required, given: block.len() }));
        }
        let qp_settings = settings.effective_qp_settings(&info.dims);
        qp_settings.validate()?;
        let mut a = crate::mem::Arena::new(block);
        let mut ws = SqpWorkspace::build(&mut a, info.dims, qp_settings);
        ws.qp_solver.set_stage_kernels(kernels.stage_kernels());
        let log = a.slice(settings.max_iter.saturating_add(1), IterationRecord::default());
        a.finish().map_err(SqpError::Memory)?;
        Ok(SqpSolverIn {
            kernels,
            clock,
            info,
            settings,
            ws,
            report: SqpReport::default(),
            initialized: false,
            guess_pending: false,
            prepared: false,
            rho: settings.line_search.initial_penalty,
            merit_history: Default::default(),
            filter: Default::default(),
            log,
            log_len: 0,
            last_qp_fallback: false,
            cold_solve: true,
            #[cfg(feature = "alloc")]
            _owned: None,
        })
    }

    /// The record of the current iteration, if the log has room for it.
    fn last_record(&mut self) -> Option<&mut IterationRecord> {
        match self.log_len {
            0 => None,
            n => self.log.get_mut(n - 1),
        }
    }

    fn check_settings(info: &ModelInfo, s: &SqpSettings, clock: &C) -> Result<(), SqpError> {
        s.validate()?;
        if s.max_time.is_some() && clock.now().is_none() {
            return Err(SqpError::InvalidSettings("max_time needs a clock (std, or new_in_with_clock)"));
        }
        if s.hessian == HessianMode::GaussNewton && !info.has_gauss_newton {
            return Err(SqpError::Unsupported("Gauss-Newton Hessian: the model declares no least-squares residual"));
        }
        Ok(())
    }

    /// Model description of the kernels.
    pub fn info(&self) -> &ModelInfo {
        &self.info
    }
    /// Current settings.
    pub fn settings(&self) -> &SqpSettings {
        &self.settings
    }
    /// Replaces the settings (validated; the QP solver is reconfigured without reallocating).
    pub fn set_settings(&mut self, settings: SqpSettings) -> Result<(), SqpError> {
        Self::check_settings(&self.info, &settings, &self.clock)?;
        self.ws.qp_solver.set_settings(settings.effective_qp_settings(&self.info.dims))?;
        self.settings = settings;
        Ok(())
    }
    /// The kernels.
    pub fn kernels(&self) -> &K {
        &self.kernels
    }
    /// The kernels, mutably (e.g. to change a model-side option between solves).
    pub fn kernels_mut(&mut self) -> &mut K {
        &mut self.kernels
    }
    /// Report of the last solve / RTI phase.
    pub fn report(&self) -> &SqpReport {
        &self.report
    }
    /// Per-iteration records of the last converged-mode `solve` (residuals, objective,
    /// violation, merit weight, step length, trials, QP iterations and status): the first
    /// place to look when a solve is slow or fails.
    ///
    /// The log has room for `max_iter + 1` records of the settings the solver was built with;
    /// after `set_settings` with a larger `max_iter` the later iterations are not logged.
    pub fn iteration_log(&self) -> &[IterationRecord] {
        &self.log[..self.log_len]
    }
    /// State of stage k = 0..=N of the current iterate (the solution after a solve); empty
    /// for k > N.
    pub fn x(&self, k: usize) -> &[f64] {
        if k > self.ws.lay.n {
            return &[];
        }
        &self.ws.x[self.ws.lay.x(k)]
    }
    /// Input of stage k = 0..N-1; empty for k >= N.
    pub fn u(&self, k: usize) -> &[f64] {
        if k >= self.ws.lay.n {
            return &[];
        }
        &self.ws.u[self.ws.lay.u(k)]
    }
    /// All states, stage after stage ((N+1) x nx).
    pub fn states(&self) -> &[f64] {
        self.ws.x
    }
    /// All inputs, stage after stage (N x nu).
    pub fn inputs(&self) -> &[f64] {
        self.ws.u
    }
    /// Multipliers of the current iterate.
    pub fn multipliers(&self) -> &Multipliers<'a> {
        &self.ws.mult
    }
    /// A copy of the QP of the last iteration (step variables), for diagnostics (allocates).
    #[cfg(feature = "alloc")]
    pub fn qp(&self) -> OcpQp {
        let st = &self.ws.qp_solver.st;
        OcpQp { nx: self.info.dims.nx, stages: st.iter().map(|w| w.qp.to_owned_stage()).collect(), x0: self.ws.qp_solver.x0.to_vec() }
    }
    /// A copy of the solution of the last QP, for diagnostics (allocates).
    #[cfg(feature = "alloc")]
    pub fn qp_solution(&self) -> QpSolution {
        self.ws.qp_solver.solution()
    }
    /// The QP settings the last QP was (finally) solved with: the effective ones, or the
    /// fallback ones if the first attempt failed (to replay it offline).
    pub fn last_qp_settings(&self) -> crate::qp::QpSettings {
        if self.last_qp_fallback {
            self.settings.fallback_qp_settings(&self.info.dims)
        } else {
            self.settings.effective_qp_settings(&self.info.dims)
        }
    }
    /// The guess the last solve started from: (states, inputs).
    pub fn last_initial_guess(&self) -> (&[f64], &[f64]) {
        (self.ws.guess_x, self.ws.guess_u)
    }

    /// Sets the primal guess of the next solve ((N+1) x nx states, N x nu inputs, finite)
    /// and zeroes the multipliers.
    pub fn set_initial_guess(&mut self, x: &[f64], u: &[f64]) -> Result<(), SqpError> {
        let lay = self.ws.lay;
        check_len("initial guess x", x.len(), self.ws.x.len())?;
        check_len("initial guess u", u.len(), self.ws.u.len())?;
        for k in 0..=lay.n {
            check_finite("initial guess x", k, &x[lay.x(k)])?;
            if k < lay.n {
                check_finite("initial guess u", k, &u[lay.u(k)])?;
            }
        }
        self.ws.x.copy_from_slice(x);
        self.ws.u.copy_from_slice(u);
        self.ws.mult.zero();
        self.initialized = true;
        self.guess_pending = true;
        self.prepared = false;
        Ok(())
    }

    /// Sets the guess of the next solve to the simulation from `problem.x0()` with the
    /// constant input `u` (length nu), and zeroes the multipliers.
    pub fn set_initial_guess_rollout(&mut self, problem: &OcpProblemIn<'_>, u: &[f64]) -> Result<(), SqpError> {
        self.check_problem(problem)?;
        let lay = self.ws.lay;
        check_len("rollout input", u.len(), lay.nu)?;
        check_finite("rollout input", 0, u)?;
        // simulate into the trial buffers so a failure leaves the iterate untouched
        self.ws.x_trial[lay.x(0)].copy_from_slice(&problem.x0);
        for k in 0..lay.n {
            self.ws.u_trial[lay.u(k)].copy_from_slice(u);
            let (done, rest) = self.ws.x_trial.split_at_mut((k + 1) * lay.nx);
            self.kernels
                .dynamics(&done[lay.x(k)], u, &problem.params[lay.p(k)], &mut rest[..lay.nx], None)
                .map_err(|error| SqpError::Kernel { kernel: "dynamics", stage: k, error })?;
            check_finite("dynamics", k, &rest[..lay.nx])?;
        }
        core::mem::swap(&mut self.ws.x, &mut self.ws.x_trial);
        core::mem::swap(&mut self.ws.u, &mut self.ws.u_trial);
        self.ws.mult.zero();
        self.initialized = true;
        self.guess_pending = true;
        self.prepared = false;
        Ok(())
    }

    /// Shifts the iterate and multipliers by `steps` intervals for the next sample of a
    /// receding horizon, repeating the last stage.
    pub fn shift(&mut self, steps: usize) {
        self.shift_by(steps as f64);
    }

    /// Shifts by `fraction` intervals (any value >= 0, e.g. control period / tau = 0.4),
    /// interpolating linearly between stages and repeating the last stage.
    pub fn shift_fraction(&mut self, fraction: f64) -> Result<(), SqpError> {
        if !(fraction.is_finite() && fraction >= 0.0) {
            return Err(SqpError::InvalidSettings("shift fraction must be finite and >= 0"));
        }
        self.shift_by(fraction);
        Ok(())
    }

    fn shift_by(&mut self, s: f64) {
        let lay = self.ws.lay;
        let (nx, nu, n) = (lay.nx, lay.nu, lay.n);
        let m = &mut self.ws.mult;
        shift_stages(&mut self.ws.x, nx, n + 1, s);
        shift_stages(&mut self.ws.u, nu, n, s);
        shift_stages(&mut m.pi, nx, n, s);
        shift_stages(&mut m.lam_lbx, nx, n + 1, s);
        shift_stages(&mut m.lam_ubx, nx, n + 1, s);
        shift_stages(&mut m.lam_lbu, nu, n, s);
        shift_stages(&mut m.lam_ubu, nu, n, s);
        // terminal rows (h_N) are a different function and stay where they are
        shift_stages(&mut m.lam_lh[..n * lay.nh], lay.nh, n, s);
        shift_stages(&mut m.lam_uh[..n * lay.nh], lay.nh, n, s);
        self.prepared = false;
    }

    fn check_problem(&self, problem: &OcpProblemIn<'_>) -> Result<(), SqpError> {
        if problem.dims != self.info.dims {
            return Err(SqpError::ModelMismatch);
        }
        Ok(())
    }

    /// Chooses the starting point of a solve: a pending guess, the previous solution (warm
    /// start) or the default (x_k = x̂_0, u_k = 0 clipped to the bounds, zero multipliers).
    fn begin(&mut self, problem: &OcpProblemIn<'_>) {
        let lay = self.ws.lay;
        let keep = self.guess_pending || (self.settings.warm_start && self.initialized);
        self.cold_solve = self.guess_pending || !keep;
        if !keep {
            for k in 0..=lay.n {
                self.ws.x[lay.x(k)].copy_from_slice(&problem.x0);
            }
            for (i, u) in self.ws.u.iter_mut().enumerate() {
                *u = 0.0_f64.max(problem.lbu[i]).min(problem.ubu[i]);
            }
            self.ws.mult.zero();
        }
        self.guess_pending = false;
        self.initialized = true;
        self.ws.guess_x.copy_from_slice(&self.ws.x);
        self.ws.guess_u.copy_from_slice(&self.ws.u);
        self.rho = self.settings.line_search.initial_penalty;
        self.merit_history.clear();
        self.filter.clear();
        self.log_len = 0;
        self.report = SqpReport::default();
    }

    /// The second-order corrections the coming line search may try: at most
    /// `soc.max_corrections`, with the QP settings the step's QP was solved with, and under a
    /// work budget only the interior-point iterations left after the reserve of the next
    /// linearisation and of every trial point the line search and the corrections can take
    /// (so the solve's work stays within the limit).
    fn soc_plan(&self) -> globalization::Soc {
        let s = &self.settings;
        let cap = s.work_budget.as_ref().map(|b| {
            let trials = s.line_search.max_trials() + s.soc.max_corrections;
            let fit = (b.limit - self.report.work - b.per_iteration - b.per_trial * trials as f64) / b.per_qp_iteration;
            if fit >= 1.0 {
                libm::floor(fit) as usize
            } else {
                0
            }
        });
        globalization::Soc {
            max: if self.cold_solve || s.soc.warm_solves { s.soc.max_corrections } else { 0 },
            kappa: s.soc.kappa,
            qp: self.last_qp_settings(),
            restore: s.effective_qp_settings(&self.info.dims),
            warm_start: s.qp.warm_start,
            cap,
            min_qp_iterations: s.work_budget.as_ref().map_or(1, |b| b.min_qp_iterations),
        }
    }

    fn store_residuals(&mut self, r: eval::Residuals) {
        let rep = &mut self.report;
        rep.res_stat = r.stat;
        rep.res_eq = r.eq;
        rep.res_ineq = r.ineq;
        rep.res_comp = r.comp;
        rep.objective = self.ws.cost + self.ws.soft_pen;
    }

    fn converged(&self, r: &eval::Residuals) -> bool {
        let s = &self.settings;
        r.stat <= s.tol_stat && r.eq <= s.tol_eq && r.ineq <= s.tol_ineq && r.comp <= s.tol_comp
    }

    /// Solves the QP in the workspace (a second time with the fallback regularisation if the
    /// first attempt fails); `Some(status)` when the SQP must stop.
    ///
    /// `cap`: interior-point iterations the work budget leaves for this QP (both attempts
    /// together); a QP stopped by a cap below `qp.max_iter` ends the solve (`MaxIterations`).
    fn solve_qp(&mut self, cap: Option<usize>) -> Result<Option<SqpStatus>, SqpError> {
        let t = Stopwatch::start(&self.clock);
        if self.settings.qp.warm_start {
            self.ws.load_qp_warm_start();
        }
        let dims = self.info.dims;
        // With a work budget each attempt gets at most what is left of the cap; a QP that
        // stops at a cap below `qp.max_iter` ran out of budget, not of iterations.
        let limited = |mut s: crate::qp::QpSettings, left: usize| {
            let binding = left < s.max_iter;
            s.max_iter = s.max_iter.min(left);
            (s, binding)
        };
        let mut binding = false;
        let has_fallback = self.settings.fallback_regularization != self.settings.regularization;
        if let Some(c) = cap {
            // A tight budget is shared by the two attempts: a QP the first regularisation
            // cannot solve in half of it is left the other half for the fallback one.
            let first = if has_fallback && c < 2 * self.settings.qp.max_iter { c.div_ceil(2) } else { c };
            let (s, b) = limited(self.settings.effective_qp_settings(&dims), first);
            binding = b;
            self.ws.qp_solver.set_settings(s)?;
        }
        // Multipliers of a solve that continues from the previous one are a neighbouring QP's.
        self.ws.qp_solver.warm_duals = !self.cold_solve;
        let mut qp_rep = self.ws.qp_solver.solve_in_place();
        let (mut first_attempt, mut fell_back) = (0, false);
        let failed = |r: &Result<crate::qp::QpReport, crate::qp::QpError>| {
            matches!(r, Ok(rep) if matches!(rep.status, QpStatus::MaxIterations | QpStatus::NumericalFailure))
        };
        // room for a second attempt: no budget, or the first left some of the cap
        let room = cap.is_none_or(|c| qp_rep.as_ref().map_or(0, |r| r.iterations) < c);
        let mut out_of_budget = binding && matches!(&qp_rep, Ok(r) if r.status == QpStatus::MaxIterations);
        if failed(&qp_rep) && has_fallback && room {
            first_attempt = qp_rep.as_ref().map_or(0, |r| r.iterations);
            let left = cap.map(|c| c.saturating_sub(first_attempt));
            if left == Some(0) {
                out_of_budget = true;
            } else {
                fell_back = true;
                let (s, b) = match left {
                    Some(l) => limited(self.settings.fallback_qp_settings(&dims), l),
                    None => (self.settings.fallback_qp_settings(&dims), false),
                };
                self.ws.qp_solver.set_settings(s)?;
                // The fallback starts where the first attempt stopped, floored as usual.
                self.ws.qp_solver.warm_duals = false;
                qp_rep = self.ws.qp_solver.solve_in_place();
                out_of_budget = b && matches!(&qp_rep, Ok(r) if r.status == QpStatus::MaxIterations);
                self.report.qp_fallbacks += 1;
                self.report.qp_iterations += first_attempt;
            }
        }
        if fell_back || cap.is_some() {
            self.ws.qp_solver.set_settings(self.settings.effective_qp_settings(&dims))?;
        }
        self.report.timing.qp += t.seconds(&self.clock);
        self.last_qp_fallback = fell_back;
        let qp_rep = qp_rep?;
        let spent = qp_rep.iterations + if fell_back { first_attempt } else { 0 };
        self.report.qp_iterations += qp_rep.iterations;
        self.report.last_qp = qp_rep;
        if let Some(b) = &self.settings.work_budget {
            self.report.work += b.per_qp_iteration * spent as f64;
        }
        if let Some(rec) = self.last_record() {
            rec.qp_iterations = spent;
            rec.qp_status = qp_rep.status;
            rec.qp_fallback = fell_back;
        }
        if out_of_budget {
            return Ok(Some(SqpStatus::MaxIterations));
        }
        Ok(match qp_rep.status {
            QpStatus::Solved => {
                let finite = self.ws.qp_solver.st.iter().all(|w| w.it.z.iter().chain(w.it.pi.iter()).all(|a| a.is_finite()));
                if finite {
                    None
                } else {
                    Some(SqpStatus::QpFailure)
                }
            }
            QpStatus::PrimalInfeasible => Some(SqpStatus::Infeasible),
            QpStatus::MaxIterations | QpStatus::NumericalFailure => Some(SqpStatus::QpFailure),
        })
    }

    /// Solves `problem`: to convergence (converged mode) or one real-time iteration.
    ///
    /// Hard failures (non-finite kernel output, kernel error, dimension mismatch) are `Err`
    /// and leave the iterate as it was; non-convergence is the report's status, with the
    /// last iterate available through the accessors.
    pub fn solve(&mut self, problem: &OcpProblemIn<'_>) -> Result<&SqpReport, SqpError> {
        if self.settings.mode == SqpMode::RealTimeIteration {
            return self.rti_step(problem);
        }
        self.check_problem(problem)?;
        let total = Stopwatch::start(&self.clock);
        self.begin(problem);
        let mode = self.settings.hessian;
        let mut iter = 0;
        let status = loop {
            let t = Stopwatch::start(&self.clock);
            eval::linearize(&mut self.kernels, problem, &mut self.ws)?;
            let res = eval::kkt(problem, &mut self.ws);
            self.report.timing.kernels += t.seconds(&self.clock);
            if let Some(b) = &self.settings.work_budget {
                self.report.work += b.per_iteration;
            }
            self.store_residuals(res);
            if self.log_len < self.log.len() {
                self.log[self.log_len] = IterationRecord {
                    iteration: iter,
                    res_stat: res.stat,
                    res_eq: res.eq,
                    res_ineq: res.ineq,
                    res_comp: res.comp,
                    objective: self.ws.cost + self.ws.soft_pen,
                    violation: self.ws.viol_l1,
                    ..IterationRecord::default()
                };
                self.log_len += 1;
            }
            if self.converged(&res) {
                break SqpStatus::Converged;
            }
            if iter >= self.settings.max_iter {
                break SqpStatus::MaxIterations;
            }
            if let Some(limit) = self.settings.max_time {
                if total.seconds(&self.clock) >= limit.as_secs_f64() {
                    break SqpStatus::MaxTime;
                }
            }
            // The work budget: start the iteration only if its worst case fits (the next
            // linearisation, the fewest useful interior-point iterations, a full line
            // search), and give the QP what is left after that reserve.
            let cap = match &self.settings.work_budget {
                Some(b) => {
                    let trials = if self.settings.globalization == Globalization::FullStep { 0 } else { self.settings.line_search.max_trials() };
                    let reserve = b.per_iteration + b.per_trial * trials as f64;
                    let fit = (b.limit - self.report.work - reserve) / b.per_qp_iteration;
                    if !(fit >= b.min_qp_iterations as f64) {
                        break SqpStatus::MaxIterations;
                    }
                    Some(libm::floor(fit) as usize)
                }
                None => None,
            };
            let t = Stopwatch::start(&self.clock);
            eval::hessians(&mut self.kernels, mode, problem, &mut self.ws)?;
            self.report.timing.kernels += t.seconds(&self.clock);
            if let Some(stop) = self.solve_qp(cap)? {
                break stop;
            }
            match self.settings.globalization {
                Globalization::FullStep => {
                    globalization::apply_step(&mut self.ws, 1.0);
                    self.report.last_step = 1.0;
                    if let Some(rec) = self.last_record() {
                        rec.step = 1.0;
                    }
                }
                Globalization::MeritLineSearch | Globalization::Filter => {
                    let t = Stopwatch::start(&self.clock);
                    let soc = self.soc_plan();
                    let mut soc_stats = globalization::SocStats::default();
                    let ls = if self.settings.globalization == Globalization::Filter {
                        globalization::filter_line_search(&mut self.kernels, problem, &mut self.ws, &self.settings.line_search, &self.settings.filter, &mut self.filter, &soc, &mut soc_stats)
                    } else {
                        globalization::merit_line_search(&mut self.kernels, problem, &mut self.ws, &self.settings.line_search, &mut self.rho, &mut self.merit_history, &soc, &mut soc_stats)
                    };
                    // the corrections' QPs are counted whatever the line search's outcome
                    self.report.qp_iterations += soc_stats.qp_iterations;
                    self.report.corrections += soc_stats.corrections;
                    self.report.corrections_accepted += usize::from(soc_stats.accepted);
                    if let Some(b) = &self.settings.work_budget {
                        self.report.work += b.per_qp_iteration * soc_stats.qp_iterations as f64;
                    }
                    if let Some(rec) = self.last_record() {
                        rec.qp_iterations += soc_stats.qp_iterations;
                        rec.corrections = soc_stats.corrections;
                    }
                    self.report.timing.line_search += t.seconds(&self.clock);
                    self.report.merit_penalty = self.rho;
                    let ls = ls?;
                    let merit_penalty = if self.settings.globalization == Globalization::Filter { 0.0 } else { self.rho };
                    let trials = match ls {
                        LineSearch::Accepted(_, n) | LineSearch::Failed(n) => n,
                    };
                    self.report.line_search_trials += trials;
                    if let Some(b) = &self.settings.work_budget {
                        self.report.work += b.per_trial * trials as f64;
                    }
                    if let Some(rec) = self.last_record() {
                        rec.merit_penalty = merit_penalty;
                        (rec.step, rec.trials) = match ls {
                            LineSearch::Accepted(alpha, trials) => (alpha, trials),
                            LineSearch::Failed(trials) => (0.0, trials),
                        };
                    }
                    match ls {
                        LineSearch::Accepted(alpha, _) => self.report.last_step = alpha,
                        LineSearch::Failed(_) => {
                            // stuck at an infeasible point, or no progress at a feasible one
                            let infeasible = res.eq > self.settings.tol_eq || res.ineq > self.settings.tol_ineq;
                            break if infeasible { SqpStatus::Infeasible } else { SqpStatus::LineSearchFailure };
                        }
                    }
                }
            }
            iter += 1;
        };
        self.finish(problem, status, iter);
        self.report.timing.total = total.seconds(&self.clock);
        Ok(&self.report)
    }

    fn finish(&mut self, problem: &OcpProblemIn<'_>, status: SqpStatus, iterations: usize) {
        self.report.status = status;
        self.report.iterations = iterations;
        self.report.worst_violations = if status == SqpStatus::Converged {
            [None; WORST_VIOLATIONS]
        } else {
            eval::worst_violations(&self.info, problem, &self.ws)
        };
    }

    /// RTI preparation: linearises at the current guess and builds the QP (everything that
    /// does not need the measured state). The report holds the residuals of the guess.
    pub fn prepare(&mut self, problem: &OcpProblemIn<'_>) -> Result<&SqpReport, SqpError> {
        self.check_problem(problem)?;
        let t = Stopwatch::start(&self.clock);
        self.begin(problem);
        self.prepared = false;
        eval::linearize(&mut self.kernels, problem, &mut self.ws)?;
        let res = eval::kkt(problem, &mut self.ws);
        eval::hessians(&mut self.kernels, self.settings.hessian, problem, &mut self.ws)?;
        self.store_residuals(res);
        self.report.worst_violations = eval::worst_violations(&self.info, problem, &self.ws);
        self.prepared = true;
        let dt = t.seconds(&self.clock);
        self.report.timing.kernels = dt;
        self.report.timing.prepare = dt;
        self.report.timing.total = dt;
        Ok(&self.report)
    }

    /// RTI feedback: sets the measured state, solves the prepared QP and takes the full step.
    pub fn feedback(&mut self, x0: &[f64]) -> Result<&SqpReport, SqpError> {
        let lay = self.ws.lay;
        check_len("x0", x0.len(), lay.nx)?;
        check_finite("x0", 0, x0)?;
        if !self.prepared {
            return Err(SqpError::NotPrepared);
        }
        let t = Stopwatch::start(&self.clock);
        for ((d, m), x) in self.ws.qp_solver.x0.iter_mut().zip(x0).zip(self.ws.x.iter()) {
            *d = m - x;
        }
        let stop = self.solve_qp(None);
        // the QP is consumed whatever happens: a second feedback would step from a stale point
        self.prepared = false;
        let status = match stop? {
            None => {
                globalization::apply_step(&mut self.ws, 1.0);
                self.report.last_step = 1.0;
                self.report.iterations = 1;
                SqpStatus::RealTimeIteration
            }
            Some(s) => s,
        };
        self.report.status = status;
        let dt = t.seconds(&self.clock);
        self.report.timing.feedback = dt;
        self.report.timing.total = self.report.timing.prepare + dt;
        Ok(&self.report)
    }

    /// One real-time iteration: [`prepare`](Self::prepare) then
    /// [`feedback`](Self::feedback) with `problem.x0()`.
    pub fn rti_step(&mut self, problem: &OcpProblemIn<'_>) -> Result<&SqpReport, SqpError> {
        self.prepare(problem)?;
        self.feedback(&problem.x0)
    }
}

/// In-place shift of `count` stages of `stride` values by `s >= 0` stages, linear
/// interpolation between neighbours, clamped to the last stage. Forward order is safe:
/// stage k reads only stages >= k.
fn shift_stages(v: &mut [f64], stride: usize, count: usize, s: f64) {
    if stride == 0 || count == 0 {
        return;
    }
    let last = count - 1;
    let whole = libm::floor(s);
    let w = s - whole;
    let whole = if whole >= count as f64 { count } else { whole as usize };
    for k in 0..count {
        let i0 = (k + whole).min(last);
        let i1 = (i0 + 1).min(last);
        for j in 0..stride {
            let a = v[i0 * stride + j];
            let b = v[i1 * stride + j];
            v[k * stride + j] = if w == 0.0 { a } else { a + w * (b - a) };
        }
    }
}
