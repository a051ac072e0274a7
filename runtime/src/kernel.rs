//! The kernel trait: the only way the SQP sees an optimal control problem.
//!
//! Storage conventions, used by every implementor (generated or hand-written):
//! * all matrices are dense and **column-major**; a `r x c` matrix is a slice of `r*c` values;
//! * the stage variable is `z = [x; u]` (length `nx + nu`), so stage gradients have length
//!   `nx + nu` and stage Hessians are `(nx+nu) x (nx+nu)`;
//! * the terminal stage has only `x`: gradient `nx`, Hessian `nx x nx`.
//!
//! Every method checks slice lengths and returns [`KernelError`] instead of panicking.

use core::fmt;

/// Problem dimensions, fixed at generation time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OcpDims {
    /// Number of states.
    pub nx: usize,
    /// Number of inputs.
    pub nu: usize,
    /// Number of run-time parameters per stage (each stage k = 0..=N has its own vector).
    pub np: usize,
    /// Rows of the stage constraint function h(x, u, p), used on stages 0..N-1.
    pub nh: usize,
    /// Rows of the terminal constraint function h_N(x, p), used on stage N.
    pub nh_e: usize,
    /// Horizon length N (number of intervals).
    pub n: usize,
}

/// Which Hessian approximation a Hessian kernel computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HessianMode {
    /// Exact Hessian of the Lagrangian `sigma*l + lam^T F + mu^T h`.
    #[default]
    Exact,
    /// Gauss-Newton: `sigma * (J_r^T J_r + Hess(l - 0.5|r|^2))`, i.e. the residual part is
    /// approximated by `J_r^T J_r` and any non-least-squares cost term keeps its exact Hessian;
    /// dynamics and constraint curvature are dropped (the multipliers are ignored).
    GaussNewton,
}

/// A simple bound on one state or input component over a range of stages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// Component index into x or u.
    pub index: usize,
    /// Lower bound (`f64::NEG_INFINITY` for none).
    pub lb: f64,
    /// Upper bound (`f64::INFINITY` for none).
    pub ub: f64,
    /// First stage the bound applies to.
    pub first_stage: usize,
    /// Last stage the bound applies to (inclusive).
    pub last_stage: usize,
}

/// Penalty on the slack of a soft constraint row: `l1 * s + 0.5 * l2 * s^2`, `s >= 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftPenalty {
    /// Linear (exact-penalty) weight.
    pub l1: f64,
    /// Quadratic weight.
    pub l2: f64,
}

/// One row of h (or h_N) with its default bounds and the stages it is enforced on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstraintSpec {
    /// Model name of this row, e.g. `"ellipse[obs=1,disc=0]"`.
    pub name: &'static str,
    /// Lower bound (`f64::NEG_INFINITY` for none).
    pub lb: f64,
    /// Upper bound (`f64::INFINITY` for none).
    pub ub: f64,
    /// First stage the row is enforced on.
    pub first_stage: usize,
    /// Last stage the row is enforced on (inclusive).
    pub last_stage: usize,
    /// `Some` when the row is soft.
    pub soft: Option<SoftPenalty>,
}

/// Static description of a model: names, defaults and constraint layout.
#[derive(Debug, Clone, Copy)]
pub struct ModelInfo {
    /// Model name (as in the model file).
    pub name: &'static str,
    /// Dimensions.
    pub dims: OcpDims,
    /// Interval length tau [s].
    pub tau: f64,
    /// State names, `nx` of them.
    pub state_names: &'static [&'static str],
    /// Input names, `nu` of them.
    pub input_names: &'static [&'static str],
    /// Names of the `np` parameter components (vector parameters as `name[i]`).
    pub param_names: &'static [&'static str],
    /// Default value of each parameter component.
    pub param_defaults: &'static [f64],
    /// State bounds.
    pub state_bounds: &'static [Bound],
    /// Input bounds.
    pub input_bounds: &'static [Bound],
    /// Rows of the stage constraint h, `nh` of them.
    pub stage_constraints: &'static [ConstraintSpec],
    /// Rows of the terminal constraint h_N, `nh_e` of them.
    pub terminal_constraints: &'static [ConstraintSpec],
    /// Whether a least-squares residual was declared, so [`HessianMode::GaussNewton`] is available.
    pub has_gauss_newton: bool,
}

/// A kernel evaluation failed.
#[derive(Debug, Clone, PartialEq)]
pub enum KernelError {
    /// A slice had the wrong length.
    Dimension {
        /// Which argument.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// The generated C function returned a non-zero code.
    Evaluation {
        /// C function name.
        function: &'static str,
        /// Return code.
        code: i32,
    },
    /// The requested Hessian mode is not available for this model.
    Unsupported(&'static str),
}

impl fmt::Display for KernelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            KernelError::Dimension { what, expected, got } => {
                write!(f, "kernel argument `{what}` has length {got}, expected {expected}")
            }
            KernelError::Evaluation { function, code } => {
                write!(f, "generated function `{function}` returned error code {code}")
            }
            KernelError::Unsupported(what) => write!(f, "unsupported: {what}"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for KernelError {}

/// Derivative kernels of one optimal control problem.
///
/// `&mut self` because implementors own their evaluation work buffers (CasADi `w`/`iw`):
/// two instances never share memory, so two solvers can run in two threads.
pub trait OcpKernels {
    /// Names, dimensions and defaults.
    fn info(&self) -> &ModelInfo;

    /// The QP's interior-point iteration for this model: generated models return the copy
    /// compiled for their own stage sizes, `StageKernels::sized::<NX, NU, NH>()` (the sizes are
    /// known when the bindings are generated); the default is the general one. Both give the
    /// same results bit for bit; the sized one is faster.
    fn stage_kernels(&self) -> crate::qp::StageKernels {
        crate::qp::StageKernels::general()
    }

    /// Discrete dynamics `x_next = F(x, u, p)`; with `jac = Some((a, b))` also
    /// `a = dF/dx` (nx x nx) and `b = dF/du` (nx x nu).
    fn dynamics(
        &mut self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        x_next: &mut [f64],
        jac: Option<(&mut [f64], &mut [f64])>,
    ) -> Result<(), KernelError>;

    /// Stage cost `l(x, u, p)`; with `grad = Some(g)` also `g = [dl/dx; dl/du]` (nx + nu).
    fn stage_cost(&mut self, x: &[f64], u: &[f64], p: &[f64], grad: Option<&mut [f64]>) -> Result<f64, KernelError>;

    /// Terminal cost `l_N(x, p)`; with `grad = Some(g)` also `g = dl_N/dx` (nx).
    fn terminal_cost(&mut self, x: &[f64], p: &[f64], grad: Option<&mut [f64]>) -> Result<f64, KernelError>;

    /// Stage constraints `h = h(x, u, p)` (nh); with `jac = Some((c, d))` also
    /// `c = dh/dx` (nh x nx) and `d = dh/du` (nh x nu). A no-op when nh = 0.
    fn stage_constraints(
        &mut self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        h: &mut [f64],
        jac: Option<(&mut [f64], &mut [f64])>,
    ) -> Result<(), KernelError>;

    /// Terminal constraints `h = h_N(x, p)` (nh_e); with `jac = Some(c)` also `c = dh_N/dx`
    /// (nh_e x nx). A no-op when nh_e = 0.
    fn terminal_constraints(&mut self, x: &[f64], p: &[f64], h: &mut [f64], jac: Option<&mut [f64]>) -> Result<(), KernelError>;

    /// Stage Hessian `(nx+nu) x (nx+nu)` of `sigma*l + lam^T F + mu^T h` w.r.t. `[x; u]`
    /// (see [`HessianMode`] for the Gauss-Newton variant, which ignores `lam` and `mu`).
    /// `lam` has length nx, `mu` length nh.
    #[allow(clippy::too_many_arguments)]
    fn stage_hessian(
        &mut self,
        mode: HessianMode,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        sigma: f64,
        lam: &[f64],
        mu: &[f64],
        hess: &mut [f64],
    ) -> Result<(), KernelError>;

    /// Terminal Hessian `nx x nx` of `sigma*l_N + mu^T h_N` w.r.t. `x`; `mu` has length nh_e.
    fn terminal_hessian(
        &mut self,
        mode: HessianMode,
        x: &[f64],
        p: &[f64],
        sigma: f64,
        mu: &[f64],
        hess: &mut [f64],
    ) -> Result<(), KernelError>;
}

/// Returns `Err(KernelError::Dimension)` unless `got == expected`; for implementors.
#[inline]
pub fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), KernelError> {
    if got == expected {
        Ok(())
    } else {
        Err(KernelError::Dimension { what, expected, got })
    }
}
