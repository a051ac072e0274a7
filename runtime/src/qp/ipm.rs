//! Primal-dual interior-point method (Mehrotra predictor-corrector) for [`OcpQp`].
//!
//! Every one-sided inequality is written `c_i(v) + t_i = 0`, `t_i >= 0`, with multiplier
//! `lam_i >= 0`; per stage the rows are the `nx + nu` box rows (one per component of `z`) and
//! the `ng` general rows, each with a lower and an upper side (infinite sides masked out).
//! A soft side has its own slack `s >= 0` (a simple bound, so `s` is its own `t`) with
//! multiplier `lam_s`. Newton's equations are condensed stage by stage, as in HPIPM:
//!
//! * `dt`, `dlam` are eliminated with the complementarity rows: a side adds the weight
//!   `W = lam / t` to the row's `a a^T` and `q = (lam r_t - r_c) / t` to its gradient;
//! * a soft side's slack is eliminated from its scalar stationarity row
//!   `(l2 + W + W_s) ds = rho + W a^T dz`, which turns the side's weight into
//!   `W (l2 + W_s) / (l2 + W + W_s)`: an L1/L2 penalty caps how stiff a soft row can become;
//! * what is left is an equality-constrained LQ problem in `dz`, solved by the Riccati
//!   recursion of `riccati.rs`, after which all eliminated quantities are recovered.
//!
//! Once every tolerance is met, a short end-game keeps iterating with the centring floor
//! lowered to `POLISH_FRACTION * tol_comp`, accepting a step only while the residuals stay
//! within tolerance and mu decreases (else the last accepted iterate is returned): this
//! sharpens the primal solution on weakly active constraints from O(sqrt(tol_comp)).
//!
//! Infeasibility is detected with a Farkas certificate built from the dual iterate: for
//! `y = (pi, lam)`, `G^T y = 0` (no cost terms) with `h^T y > 0` proves the constraints
//! inconsistent; an infeasible problem drives the duals along such a `y`.

use super::data::StageData;
use super::regularize::{regularize, RegWork};
use super::riccati::{self, LqAccess, LqScratch, LqStage};
use super::rows::RowCols;
use super::{QpError, QpReport, QpSettings, QpStatus, Regularization};
#[cfg(feature = "alloc")]
use super::{OcpQp, QpSolution};
use crate::linalg as la;
use crate::mem::Arena;
use core::fmt;

/// Fraction of the distance to the boundary a step may cover.
const TAU: f64 = 0.995;
/// Initial value of slacks and multipliers on a cold start.
const INIT_INTERIOR: f64 = 1.0;
/// Product `t lam` of every side on a cold start: each side starts centred, `lam =
/// COLD_PRODUCT / t` (HPIPM initialises its multipliers as `mu0 / t` too). With `lam =
/// INIT_INTERIOR` instead, a side far from its bound started with a product as large as its
/// distance, and the iteration spent its first steps centring. Measured on canal-bench-v1's QP
/// reference (200 RTI QPs and 200 final SQP QPs, cold): 17.1 -> 11.5 and 18.2 -> 12.0
/// interior-point iterations per QP, all solved; products of 0.1 gave 10.6 / 11.1, of 0.01
/// and 0.001 a failed QP.
const COLD_PRODUCT: f64 = 1.0;
/// Floor applied to the slacks of a warm start (and to the soft slacks and their multipliers).
const WARM_FLOOR: f64 = 1e-2;
/// In a solve that continues from the previous one (`warm_duals`, set by the SQP) the warm
/// start keeps each side's multiplier, raised only where its product with the slack is below
/// `max(WARM_PRODUCT * tol_comp, WARM_CENTRING * mu0)`, `mu0` the point's mean product
/// (HPIPM's full warm start keeps them as they are); otherwise multipliers are floored at
/// `WARM_FLOOR`. An inactive side of the previous solution, whose multiplier is tiny, then
/// starts near its own complementarity instead of at `WARM_FLOOR * t`. Measured on
/// canal-bench-v1 (200 steps): 5.08 -> 3.43 interior-point iterations per converged-SQP QP,
/// 6.52 -> 4.73 per RTI step; product floors of 1e4 / 1e2 `tol_comp` gave 3.97 / 3.73 and
/// 5.35 / 5.07. Without the centring floor an RTI run of the unicycle from `X0` stalls its
/// QPs (complementarity stuck at 6e-3 after 50 iterations); in cold solves (first solve, a
/// guess) the small multipliers broke infeasibility detection and filter cold starts.
const WARM_PRODUCT: f64 = 1.0;
/// See `WARM_PRODUCT`: the centring floor of a warm start, as a fraction of its mean product.
const WARM_CENTRING: f64 = 0.1;
/// A dual iterate `y` certifies infeasibility when `|G^T y|_inf <= CERT_TOL * h^T y`
/// and `|y|_inf` is large against the cost (the cost terms are then negligible).
const CERT_TOL: f64 = 1e-7;
/// Minimum `h^T y / |y|_inf` of a certificate.
const CERT_H_TOL: f64 = 1e-6;
/// `|y|_inf` must exceed this multiple of `1 + |g|_inf + l1_max` for the certificate test.
const CERT_DUAL_SCALE: f64 = 1e4;
/// The centring target is never below this fraction of `tol_comp`.
const COMP_FLOOR: f64 = 0.1;
/// The corrector is dropped when its step is shorter than this fraction of the predictor's.
const CORRECTOR_GUARD: f64 = 0.5;
/// Residual-to-mu ratio above which the centring target is held at `mu` (pure centring):
/// on an infeasible QP this keeps mu from vanishing, so the duals grow along the certificate.
const LAG_RATIO: f64 = 1e2;
/// Fraction of mu the centring target is held at when complementarity leads.
const LAG_HOLD: f64 = 0.5;
/// Iterative refinement stops when the Newton defect is below this fraction of
/// `max(tol_stat, res_stat)`.
const REFINE_FRACTION: f64 = 1e-2;
/// Maximum refinement passes per Newton solve.
const MAX_REFINE: usize = 3;
/// Step length below which the iteration is considered stalled.
const MIN_STEP: f64 = 1e-12;
/// End-game ("polish"): once every tolerance is met, complementarity is driven further down
/// to `POLISH_FRACTION * tol_comp`. At mean complementarity mu an interior point is off a
/// weakly active constraint by up to O(sqrt(mu)), so the iterate that first meets tol_comp
/// can be 1e-4 away from the solution while the objective already agrees to 1e-9.
const POLISH_FRACTION: f64 = 1e-3;
/// Maximum end-game iterations; each is accepted only if the stationarity, equality and
/// inequality residuals stay within their tolerances and mu decreases, otherwise the last
/// accepted iterate is restored (so the end-game can never make the returned point worse).
const POLISH_MAX_ITER: usize = 4;
/// Refinement passes per Newton solve in the end-game, where the barrier weights are largest.
const POLISH_MAX_REFINE: usize = 8;

/// The primal-dual vectors of one stage: the iterate, and with the same shapes the step
/// (`z` holds `dz`, `pi` holds `dpi`, ...), its copy during refinement and the end-game's
/// saved iterate.
#[derive(Debug)]
pub(crate) struct Vectors<'a> {
    /// `[x; u]` (nz).
    pub(crate) z: &'a mut [f64],
    /// Dynamics multiplier (nx, empty at N).
    pub(crate) pi: &'a mut [f64],
    /// Slacks of the lower / upper sides of the nz box rows and ng general rows (m each).
    pub(crate) t_l: &'a mut [f64],
    pub(crate) t_u: &'a mut [f64],
    /// Their multipliers (m each).
    pub(crate) lam_l: &'a mut [f64],
    pub(crate) lam_u: &'a mut [f64],
    /// Soft-row slacks (ng each) and the multipliers of `s >= 0`.
    pub(crate) s_l: &'a mut [f64],
    pub(crate) s_u: &'a mut [f64],
    pub(crate) lam_sl: &'a mut [f64],
    pub(crate) lam_su: &'a mut [f64],
}

impl<'a> Vectors<'a> {
    fn new(a: &mut Arena<'a>, nz: usize, nxd: usize, m: usize, ng: usize) -> Self {
        Vectors {
            z: a.zeros(nz),
            pi: a.zeros(nxd),
            t_l: a.zeros(m),
            t_u: a.zeros(m),
            lam_l: a.zeros(m),
            lam_u: a.zeros(m),
            s_l: a.zeros(ng),
            s_u: a.zeros(ng),
            lam_sl: a.zeros(ng),
            lam_su: a.zeros(ng),
        }
    }
    fn parts(&self) -> [&[f64]; 10] {
        [&*self.z, &*self.pi, &*self.t_l, &*self.t_u, &*self.lam_l, &*self.lam_u, &*self.s_l, &*self.s_u, &*self.lam_sl, &*self.lam_su]
    }
    fn parts_mut(&mut self) -> [&mut [f64]; 10] {
        [
            &mut *self.z,
            &mut *self.pi,
            &mut *self.t_l,
            &mut *self.t_u,
            &mut *self.lam_l,
            &mut *self.lam_u,
            &mut *self.s_l,
            &mut *self.s_u,
            &mut *self.lam_sl,
            &mut *self.lam_su,
        ]
    }
    fn copy_from(&mut self, other: &Vectors<'_>) {
        for (d, s) in self.parts_mut().into_iter().zip(other.parts()) {
            d.copy_from_slice(s);
        }
    }
    fn add(&mut self, other: &Vectors<'_>) {
        for (d, s) in self.parts_mut().into_iter().zip(other.parts()) {
            for (x, y) in d.iter_mut().zip(s) {
                *x += y;
            }
        }
    }
}

/// The inequality sides of one stage, derived from the QP data when a solve starts.
#[derive(Debug)]
struct Sides<'a> {
    /// Row bounds (0 on masked sides) and side masks (1 active, 0 dropped), m each.
    lb: &'a mut [f64],
    ub: &'a mut [f64],
    ml: &'a mut [f64],
    mu: &'a mut [f64],
    /// Soft penalties per general row (0 on hard rows) and soft side flags.
    l1: &'a mut [f64],
    l2: &'a mut [f64],
    sl_on: &'a mut [bool],
    su_on: &'a mut [bool],
    /// Indices of the active upper / lower sides (first `n_on_u` / `n_on_l` entries of m)
    /// and of the soft slacks in use (first `n_on_su` / `n_on_sl` of ng), listed when a
    /// solve starts: the step-length test visits only these, without a mask test per row.
    on_u: &'a mut [usize],
    on_l: &'a mut [usize],
    on_su: &'a mut [usize],
    on_sl: &'a mut [usize],
    n_on_u: usize,
    n_on_l: usize,
    n_on_su: usize,
    n_on_sl: usize,
}

/// Residuals of the Newton system of one stage.
#[derive(Debug)]
struct StageResiduals<'a> {
    r_z: &'a mut [f64],
    r_tl: &'a mut [f64],
    r_tu: &'a mut [f64],
    r_sl: &'a mut [f64],
    r_su: &'a mut [f64],
    /// Complementarity right-hand sides (t lam - sigma mu, plus the corrector term).
    c_l: &'a mut [f64],
    c_u: &'a mut [f64],
    c_sl: &'a mut [f64],
    c_su: &'a mut [f64],
}

impl<'a> StageResiduals<'a> {
    fn new(a: &mut Arena<'a>, nz: usize, m: usize, ng: usize) -> Self {
        StageResiduals {
            r_z: a.zeros(nz),
            r_tl: a.zeros(m),
            r_tu: a.zeros(m),
            r_sl: a.zeros(ng),
            r_su: a.zeros(ng),
            c_l: a.zeros(m),
            c_u: a.zeros(m),
            c_sl: a.zeros(ng),
            c_su: a.zeros(ng),
        }
    }
}

/// Barrier weights and condensation scratch of one stage.
#[derive(Debug)]
struct Condensation<'a> {
    w_l: &'a mut [f64],
    w_u: &'a mut [f64],
    w_row: &'a mut [f64],
    q_row: &'a mut [f64],
    big_q_l: &'a mut [f64],
    big_q_u: &'a mut [f64],
    rho_l: &'a mut [f64],
    rho_u: &'a mut [f64],
    /// Row values `[z; [C D] z]` (m).
    rowv: &'a mut [f64],
    /// `mask / t` of every side (m each) and `1 / s` of the soft slacks (ng each), computed
    /// once per iteration with the weights: the Newton solves (2 to 5 per iteration) then
    /// multiply instead of divide.
    inv_tu: &'a mut [f64],
    inv_tl: &'a mut [f64],
    inv_su: &'a mut [f64],
    inv_sl: &'a mut [f64],
}

/// Everything the solver holds for one stage, in named parts.
#[derive(Debug)]
pub(crate) struct StageWork<'a> {
    pub(crate) nx: usize,
    pub(crate) nu: usize,
    pub(crate) ng: usize,
    pub(crate) nz: usize,
    /// Rows: nz box rows then ng general rows.
    m: usize,
    /// The QP data of the stage (assembled here by the SQP, or copied from an [`OcpQp`]).
    pub(crate) qp: StageData<'a>,
    side: Sides<'a>,
    /// The iterate: on return the primal-dual solution.
    pub(crate) it: Vectors<'a>,
    step: Vectors<'a>,
    /// Copy of the step during iterative refinement.
    bk: Vectors<'a>,
    /// Last accepted iterate of the end-game.
    saved: Vectors<'a>,
    res: StageResiduals<'a>,
    /// The defect of the Newton system during iterative refinement, kept apart so that `res`
    /// still holds the iterate's residuals afterwards (nothing has to recompute them).
    defect: StageResiduals<'a>,
    /// `lq.rb` while a refinement solve runs on the defect (whose dynamics rows are zero).
    rb_bk: &'a mut [f64],
    cond: Condensation<'a>,
    lq: LqStage<'a>,
    /// The span of the nonzero columns of `[C D]` (found when a solve starts).
    rows: RowCols,
    /// Convexified Hessian (Mirror, Project, Levenberg) when it differs from `qp.h`.
    hreg: &'a mut [f64],
    use_hreg: bool,
}

/// The Hessian the iteration uses (the data's, or its convexified copy), without the
/// reduced-Hessian shift (`lq.u_shift`), which is added where the Hessian is applied.
#[inline]
fn hess<'s>(qp: &'s StageData<'_>, hreg: &'s [f64], use_hreg: bool) -> &'s [f64] {
    if use_hreg {
        hreg
    } else {
        qp.h
    }
}

impl<'a> LqAccess<'a> for StageWork<'a> {
    fn lq(&self) -> &LqStage<'a> {
        &self.lq
    }
    fn parts(&mut self) -> (&[f64], &mut LqStage<'a>, &mut [f64], &mut [f64]) {
        (&*self.qp.ab, &mut self.lq, &mut *self.step.z, &mut *self.step.pi)
    }
}

impl<'a> StageWork<'a> {
    /// Solution accessors (the iterate), in the layout of [`QpSolution`].
    pub(crate) fn x(&self) -> &[f64] {
        &self.it.z[..self.nx]
    }
    pub(crate) fn u(&self) -> &[f64] {
        &self.it.z[self.nx..self.nz]
    }
    pub(crate) fn lam_lbx(&self) -> &[f64] {
        &self.it.lam_l[..self.nx]
    }
    pub(crate) fn lam_ubx(&self) -> &[f64] {
        &self.it.lam_u[..self.nx]
    }
    pub(crate) fn lam_lbu(&self) -> &[f64] {
        &self.it.lam_l[self.nx..self.nz]
    }
    pub(crate) fn lam_ubu(&self) -> &[f64] {
        &self.it.lam_u[self.nx..self.nz]
    }
    pub(crate) fn lam_lg(&self) -> &[f64] {
        &self.it.lam_l[self.nz..]
    }
    pub(crate) fn lam_ug(&self) -> &[f64] {
        &self.it.lam_u[self.nz..]
    }

    fn new(a: &mut Arena<'a>, nx: usize, nu: usize, ng: usize, terminal: bool) -> Self {
        let nz = nx + nu;
        let m = nz + ng;
        let nxd = if terminal { 0 } else { nx };
        StageWork {
            nx,
            nu,
            ng,
            nz,
            m,
            qp: StageData::new(a, nx, nu, ng, terminal),
            side: Sides {
                lb: a.zeros(m),
                ub: a.zeros(m),
                ml: a.zeros(m),
                mu: a.zeros(m),
                l1: a.zeros(ng),
                l2: a.zeros(ng),
                sl_on: a.slice(ng, false),
                su_on: a.slice(ng, false),
                on_u: a.slice(m, 0usize),
                on_l: a.slice(m, 0usize),
                on_su: a.slice(ng, 0usize),
                on_sl: a.slice(ng, 0usize),
                n_on_u: 0,
                n_on_l: 0,
                n_on_su: 0,
                n_on_sl: 0,
            },
            it: Vectors::new(a, nz, nxd, m, ng),
            step: Vectors::new(a, nz, nxd, m, ng),
            bk: Vectors::new(a, nz, nxd, m, ng),
            saved: Vectors::new(a, nz, nxd, m, ng),
            res: StageResiduals::new(a, nz, m, ng),
            defect: StageResiduals::new(a, nz, m, ng),
            rb_bk: a.zeros(nxd),
            cond: Condensation {
                w_l: a.zeros(m),
                w_u: a.zeros(m),
                w_row: a.zeros(m),
                q_row: a.zeros(m),
                big_q_l: a.zeros(ng),
                big_q_u: a.zeros(ng),
                rho_l: a.zeros(ng),
                rho_u: a.zeros(ng),
                rowv: a.zeros(m),
                inv_tu: a.zeros(m),
                inv_tl: a.zeros(m),
                inv_su: a.zeros(ng),
                inv_sl: a.zeros(ng),
            },
            lq: LqStage::new(a, nx, nu, terminal),
            rows: RowCols::new(ng, nz),
            hreg: a.zeros(nz * nz),
            use_hreg: false,
        }
    }
}

/// Residual norms and certificate quantities of the current iterate.
#[derive(Debug, Clone, Copy, Default)]
struct Residuals {
    stat: f64,
    eq: f64,
    ineq: f64,
    mu: f64,
    /// `|G^T y|_inf` (stationarity without the cost terms).
    gty: f64,
    /// `h^T y` (constant parts of the constraints weighted by the duals).
    hty: f64,
    /// `|y|_inf`.
    ynorm: f64,
    finite: bool,
}

/// Shape of a QP with the structure of an optimal control problem: the same `nu` and `ng`
/// at stages 0..N-1, no input and `ng_e` rows at the terminal stage N.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QpDims {
    /// Horizon N (stages 0..=N).
    pub n: usize,
    /// States.
    pub nx: usize,
    /// Inputs at stages 0..N-1.
    pub nu: usize,
    /// General rows at stages 0..N-1.
    pub ng: usize,
    /// General rows at stage N.
    pub ng_e: usize,
}

impl QpDims {
    /// `(nu, ng)` of stage k.
    fn stage(&self, k: usize) -> (usize, usize) {
        if k == self.n {
            (0, self.ng_e)
        } else {
            (self.nu, self.ng)
        }
    }
}

/// Structured interior-point QP solver. All its memory (the QP data, the iterate, which is
/// the solution, the factorisation and every scratch vector) is one block: a caller's
/// ([`QpSolverIn::new_in`], sized by [`QpSolverIn::memory_size`]) or its own heap block
/// ([`QpSolver::new`], the owned convenience). Nothing allocates after construction.
#[derive(Debug)]
pub struct QpSolverIn<'a> {
    settings: QpSettings,
    nx: usize,
    pub(crate) st: &'a mut [StageWork<'a>],
    /// Fixed value of x_0.
    pub(crate) x0: &'a mut [f64],
    reg: RegWork<'a>,
    /// The Riccati recursion's per-stage scratch, one copy shared by all stages.
    lq_scratch: LqScratch<'a>,
    /// Number of active complementarity pairs of the current QP.
    ncomp: usize,
    /// `1 + |g|_inf + max l1` of the current QP (scale for the certificate test).
    cost_scale: f64,
    /// A hard row or box has `lower > upper` (infeasible without iterating).
    crossed: bool,
    /// The warm start's multipliers come from a previous solution of a neighbouring QP (set by
    /// the SQP in solves that continue from the previous one): a warm start keeps them, raised
    /// only to the product floor of `WARM_PRODUCT` / `WARM_CENTRING`, instead of flooring them
    /// at `WARM_FLOOR`.
    pub(crate) warm_duals: bool,
    /// The Riccati passes (general, or compiled for the model's stage sizes).
    kernels: StageKernels,
    /// The heap block of an owned solver (`None` in a caller's block); freed last.
    #[cfg(feature = "alloc")]
    _owned: Option<crate::mem::OwnedBlock>,
}

/// A [`QpSolverIn`] in its own heap block.
pub type QpSolver = QpSolverIn<'static>;

/// The interior-point iteration a solver runs: a copy compiled for one model's stage sizes
/// ([`StageKernels::sized`]; generated solvers pass theirs through
/// [`OcpKernels::stage_kernels`](crate::OcpKernels::stage_kernels)) or the general one.
///
/// Both give bit-for-bit the same results: the sized copy performs the same operations in the
/// same order, with every loop bound of its stages a constant (the Riccati recursion and the
/// per-stage passes unrolled, without bounds checks). It applies to the stages of exactly its
/// sizes; the terminal stage and any other take the general code.
#[derive(Clone, Copy)]
pub struct StageKernels {
    solve: for<'s, 'w> fn(&'s mut QpSolverIn<'w>) -> Result<QpReport, QpError>,
    sizes: Option<(usize, usize, usize)>,
}

impl StageKernels {
    /// The iteration for any stage sizes.
    pub const fn general() -> Self {
        StageKernels { solve: solve_general, sizes: None }
    }

    /// The iteration compiled for stages with `NX` states, `NU` inputs (both positive) and
    /// `NG` general rows.
    pub const fn sized<const NX: usize, const NU: usize, const NG: usize>() -> Self {
        const { assert!(NX > 0 && NU > 0, "StageKernels::sized needs NX > 0 and NU > 0") };
        StageKernels { solve: solve_with::<NX, NU, NG>, sizes: Some((NX, NU, NG)) }
    }

    /// `(nx, nu, ng)` of a sized iteration, `None` for the general one.
    pub const fn sizes(&self) -> Option<(usize, usize, usize)> {
        self.sizes
    }
}

/// The general iteration: a function of this crate, not an instance of the generic
/// [`solve_with`], so every crate that names [`StageKernels::general`] links the same single
/// copy (an instance would be compiled again in each crate that names it).
fn solve_general(qp: &mut QpSolverIn<'_>) -> Result<QpReport, QpError> {
    qp.solve_sized::<0, 0, 0>()
}

/// The iteration on a solver (its lifetime a parameter of the function pointer, not of the
/// `StageKernels` value).
fn solve_with<const NX: usize, const NU: usize, const NG: usize>(qp: &mut QpSolverIn<'_>) -> Result<QpReport, QpError> {
    qp.solve_sized::<NX, NU, NG>()
}

/// Whether stage `w` has the sizes of the sized copy `<NX, NU, NG>` (never for `NX = 0`).
#[inline(always)]
fn is_sized<const NX: usize, const NU: usize, const NG: usize>(w: &StageWork<'_>) -> bool {
    sized::<NX, NU, NG>(w.nz, w.ng) && w.nx == NX
}

/// Whether `(nz, ng)` are the sized copy's stage sizes: a constant `true` inside the sized
/// branch of [`with_sizes`] (where `nz`, `ng` are constants), so the kernels called with it
/// are inlined with constant sizes there.
#[inline(always)]
fn sized<const NX: usize, const NU: usize, const NG: usize>(nz: usize, ng: usize) -> bool {
    NX > 0 && NU > 0 && nz == NX + NU && ng == NG
}

/// [`with_sizes`] for a shared stage.
#[inline(always)]
fn with_sizes_ref<const NX: usize, const NU: usize, const NG: usize, R>(w: &StageWork<'_>, f: impl FnOnce(&StageWork<'_>, usize, usize) -> R) -> R {
    if is_sized::<NX, NU, NG>(w) {
        f(w, NX + NU, NG)
    } else {
        f(w, w.nz, w.ng)
    }
}

/// `f(w, nz, ng)` with the stage's `nz = nx + nu` and `ng`: compile-time constants on a stage
/// of the sized copy's sizes (`f` is inlined into both branches).
#[inline(always)]
fn with_sizes<const NX: usize, const NU: usize, const NG: usize, R>(w: &mut StageWork<'_>, f: impl FnOnce(&mut StageWork<'_>, usize, usize) -> R) -> R {
    if is_sized::<NX, NU, NG>(w) {
        f(w, NX + NU, NG)
    } else {
        let (nz, ng) = (w.nz, w.ng);
        f(w, nz, ng)
    }
}

impl Default for StageKernels {
    fn default() -> Self {
        Self::general()
    }
}

impl fmt::Debug for StageKernels {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("StageKernels").field("sizes", &self.sizes).finish()
    }
}

#[cfg(feature = "alloc")]
impl QpSolverIn<'static> {
    /// A solver for QPs shaped like `qp` (nx, nu and ng per stage, N) in its own heap block;
    /// validates the settings.
    pub fn new(qp: &OcpQp, settings: QpSettings) -> Result<Self, QpError> {
        settings.validate()?;
        if qp.stages.is_empty() {
            return Err(QpError::Dimension { stage: 0, what: "stages", expected: 1, got: 0 });
        }
        let n = qp.stages.len() - 1;
        if qp.stages[n].nu != 0 {
            return Err(QpError::Dimension { stage: n, what: "nu", expected: 0, got: qp.stages[n].nu });
        }
        let (owned, block) = crate::mem::OwnedBlock::new(Self::memory_size_for(qp));
        let mut a = Arena::new(block);
        let mut solver = QpSolverIn::build(&mut a, qp.nx, n, |k| qp.stages.get(k).map_or((0, 0), |s| (s.nu, s.ng)), settings);
        a.finish()?;
        solver._owned = Some(owned);
        solver.check_shapes(qp)?;
        Ok(solver)
    }

    /// A solver of shape `dims` in its own heap block; validates the settings.
    pub fn with_dims(dims: QpDims, settings: QpSettings) -> Result<Self, QpError> {
        settings.validate()?;
        Self::check_dims(&dims)?;
        let (owned, block) = crate::mem::OwnedBlock::new(Self::memory_size(dims));
        let mut a = Arena::new(block);
        let mut solver = QpSolverIn::build(&mut a, dims.nx, dims.n, |k| dims.stage(k), settings);
        a.finish()?;
        solver._owned = Some(owned);
        Ok(solver)
    }
}

impl<'a> QpSolverIn<'a> {
    /// Carves a solver for stages shaped by `shape(k) = (nu_k, ng_k)` out of `arena`.
    pub(crate) fn build(arena: &mut Arena<'a>, nx: usize, n: usize, shape: impl Fn(usize) -> (usize, usize), settings: QpSettings) -> Self {
        let mut nzmax = 0;
        for k in 0..=n {
            nzmax = nzmax.max(nx + shape(k).0);
        }
        let st = arena.slice_with(n + 1, |a, k| {
            let (nu, ng) = shape(k);
            StageWork::new(a, nx, nu, ng, k == n)
        });
        QpSolverIn {
            settings,
            nx,
            st,
            x0: arena.zeros(nx),
            reg: RegWork::new(arena, nzmax),
            lq_scratch: LqScratch::new(arena, nx, nzmax),
            ncomp: 0,
            cost_scale: 1.0,
            crossed: false,
            warm_duals: false,
            kernels: StageKernels::general(),
            #[cfg(feature = "alloc")]
            _owned: None,
        }
    }

    /// Bytes of the memory block a solver of shape `dims` needs (any alignment of the block).
    pub fn memory_size(dims: QpDims) -> usize {
        let mut a = Arena::counting();
        let _ = QpSolverIn::build(&mut a, dims.nx, dims.n, |k| dims.stage(k), QpSettings::default());
        a.used()
    }

    fn check_dims(dims: &QpDims) -> Result<(), QpError> {
        if dims.nx == 0 {
            return Err(QpError::Dimension { stage: 0, what: "nx", expected: 1, got: 0 });
        }
        Ok(())
    }

    /// A solver of shape `dims` placed entirely in `block` (at least
    /// [`memory_size`](Self::memory_size) bytes, any alignment); validates the settings.
    pub fn new_in(dims: QpDims, settings: QpSettings, block: &'a mut [u8]) -> Result<Self, QpError> {
        settings.validate()?;
        Self::check_dims(&dims)?;
        let required = Self::memory_size(dims);
        if block.len() < required {
            return Err(crate::mem::MemoryError { required, given: block.len() }.into());
        }
        let mut a = Arena::new(block);
        let solver = QpSolverIn::build(&mut a, dims.nx, dims.n, |k| dims.stage(k), settings);
        a.finish()?;
        Ok(solver)
    }

    /// Bytes of the memory block a solver for QPs shaped like `qp` needs.
    #[cfg(feature = "alloc")]
    pub fn memory_size_for(qp: &OcpQp) -> usize {
        let mut a = Arena::counting();
        let n = qp.stages.len().saturating_sub(1);
        let _ = QpSolverIn::build(&mut a, qp.nx, n, |k| qp.stages.get(k).map_or((0, 0), |s| (s.nu, s.ng)), QpSettings::default());
        a.used()
    }

    /// Uses `kernels` for the Riccati recursion from the next solve on (the results do not
    /// change, see [`StageKernels`]).
    pub fn set_stage_kernels(&mut self, kernels: StageKernels) {
        self.kernels = kernels;
    }

    /// The Riccati recursion in use.
    pub fn stage_kernels(&self) -> StageKernels {
        self.kernels
    }

    /// The settings in use.
    pub fn settings(&self) -> &QpSettings {
        &self.settings
    }

    /// Replaces the settings (validated first).
    pub fn set_settings(&mut self, s: QpSettings) -> Result<(), QpError> {
        s.validate()?;
        self.settings = s;
        Ok(())
    }

    /// Horizon N.
    pub fn horizon(&self) -> usize {
        self.st.len().saturating_sub(1)
    }

    /// Solves `qp`; reads the warm start from `sol` when `settings.warm_start`; writes the
    /// primal-dual solution into `sol` (shaped by [`QpSolution::for_qp`]). Allocates nothing.
    ///
    /// This is the convenience path for owned data: `qp` is copied into the solver's block
    /// and the solution out of it. Residuals, objective and convergence refer to the QP with
    /// the regularised Hessian.
    #[cfg(feature = "alloc")]
    pub fn solve(&mut self, qp: &OcpQp, sol: &mut QpSolution) -> Result<QpReport, QpError> {
        self.check_shapes(qp)?;
        check_solution_shapes(qp, sol)?;
        for (index, v) in qp.x0.iter().enumerate() {
            if !v.is_finite() {
                return Err(QpError::NonFinite { stage: 0, what: "x0", index });
            }
        }
        for (s, w) in qp.stages.iter().zip(self.st.iter_mut()) {
            w.qp.load(s);
        }
        self.x0.copy_from_slice(&qp.x0);
        if self.settings.warm_start {
            self.read_solution(sol);
        }
        let report = self.solve_in_place()?;
        self.write_solution(sol);
        Ok(report)
    }

    /// Solves the QP held in the solver's block (assembled there by the SQP), starting from
    /// the iterate in the block when `settings.warm_start`; the solution is the iterate.
    pub(crate) fn solve_in_place(&mut self) -> Result<QpReport, QpError> {
        (self.kernels.solve)(self)
    }

    /// [`solve_in_place`](Self::solve_in_place) with the passes of stages of sizes
    /// `(NX, NU, NG)` compiled for them (`NX = 0`: the general code only).
    fn solve_sized<const NX: usize, const NU: usize, const NG: usize>(&mut self) -> Result<QpReport, QpError> {
        for (index, v) in self.x0.iter().enumerate() {
            if !v.is_finite() {
                return Err(QpError::NonFinite { stage: 0, what: "x0", index });
            }
        }
        for (k, w) in self.st.iter().enumerate() {
            w.qp.check_finite(k)?;
        }
        self.load::<NX, NU, NG>();
        if self.settings.warm_start {
            self.init_warm();
        } else {
            self.init_cold();
        }
        let mut report = QpReport { status: QpStatus::MaxIterations, ..QpReport::default() };
        if self.crossed {
            // A hard side pair with lower > upper: infeasible, nothing to iterate.
            report.status = QpStatus::PrimalInfeasible;
            report.objective = self.objective();
            return Ok(report);
        }
        let max_iter = self.settings.max_iter;
        let mut stalled = 0usize;
        let mut it = 0;
        let polish_tol = POLISH_FRACTION * self.settings.tol_comp;
        // End-game state: `Some((mu of the saved iterate, end-game iterations done))`.
        let mut polish: Option<(f64, usize)> = None;
        loop {
            let r = self.residuals::<NX, NU, NG>();
            let s = &self.settings;
            let feasible = r.finite && r.stat <= s.tol_stat && r.eq <= s.tol_eq && r.ineq <= s.tol_ineq;
            if let Some((best_mu, done)) = polish {
                if !(feasible && r.mu < best_mu) {
                    // The end-game step made things worse: return the last accepted iterate.
                    self.restore_iterate();
                    self.residuals::<NX, NU, NG>();
                    report.iterations = it;
                    report.status = QpStatus::Solved;
                    break;
                }
                self.save_iterate();
                polish = Some((r.mu, done));
            }
            report.iterations = it;
            report.res_stat = r.stat;
            report.res_eq = r.eq;
            report.res_ineq = r.ineq;
            report.res_comp = r.mu;
            if !r.finite {
                report.status = QpStatus::NumericalFailure;
                break;
            }
            if feasible && r.mu <= self.settings.tol_comp {
                match polish {
                    None if self.settings.polish && self.ncomp > 0 && r.mu > polish_tol && it < max_iter => {
                        self.save_iterate();
                        polish = Some((r.mu, 0));
                    }
                    Some((_, done)) if r.mu > polish_tol && done < POLISH_MAX_ITER && it < max_iter => {}
                    _ => {
                        report.status = QpStatus::Solved;
                        break;
                    }
                }
            }
            let polishing = polish.is_some();
            if let Some((mu, done)) = polish {
                polish = Some((mu, done + 1));
            }
            // The end-game starts from a point that meets every tolerance: no certificate test.
            if !polishing && self.certifies_infeasible(&r, CERT_TOL, CERT_DUAL_SCALE) {
                report.status = QpStatus::PrimalInfeasible;
                break;
            }
            if it >= max_iter {
                report.status = QpStatus::MaxIterations;
                break;
            }
            if stalled >= 3 {
                // No progress possible and no certificate: report it as such rather than
                // guess infeasibility from a stalled iterate.
                report.status = QpStatus::NumericalFailure;
                break;
            }
            it += 1;
            let reduced = (self.settings.regularization == Regularization::Reduced).then_some(self.settings.reg_eps);
            // `shifted`: the factorisation added a shift to some input block, which is part of
            // the Hessian from now on, so the residuals above no longer describe this QP.
            let shifted = match riccati::factor::<_, NX, NU>(self.st, &mut self.lq_scratch, reduced, #[inline(always)] |w, scr| Self::weights_stage::<NX, NU, NG>(w, scr)) {
                Ok(shifted) => shifted,
                Err(_) => {
                    if polishing {
                        // The saved iterate is still the current one (nothing was updated).
                        report.status = QpStatus::Solved;
                    } else {
                        report.status = QpStatus::NumericalFailure;
                    }
                    break;
                }
            };
            let alpha = if self.ncomp == 0 {
                // No inequalities: one Newton step solves the equality-constrained QP.
                self.newton_step::<NX, NU, NG>(Some((0.0, false)));
                1.0
            } else {
                // Predictor (affine scaling) direction.
                self.newton_step::<NX, NU, NG>(Some((0.0, false)));
                let a_aff = self.step_length(1.0);
                let mu_aff = self.mu_after::<NX, NU, NG>(a_aff);
                let sigma = {
                    let ratio = (mu_aff / r.mu).clamp(0.0, 1.0);
                    ratio * ratio * ratio
                };
                // Corrector: centring plus the second-order term dt_aff * dlam_aff.
                // Centring target, floored just below the tolerance: driving mu far below
                // tol_comp only inflates the barrier weights and costs digits elsewhere.
                let refine_passes = if polishing { POLISH_MAX_REFINE } else { MAX_REFINE };
                let floor = if polishing { polish_tol } else { self.settings.tol_comp };
                let mut target = (sigma * r.mu).max(COMP_FLOOR * floor);
                if !polishing && r.stat.max(r.ineq) > LAG_RATIO * r.mu {
                    // Complementarity is ahead of feasibility: slow mu down, or the iterate
                    // reaches the boundary before the residuals vanish and the steps collapse.
                    target = target.max(LAG_HOLD * r.mu);
                }
                self.newton_step::<NX, NU, NG>(Some((target, true)));
                self.refine_all::<NX, NU, NG>(r.stat, refine_passes, !shifted);
                let mut a = self.step_length(TAU);
                if a < CORRECTOR_GUARD * a_aff {
                    // The second-order term hurt (it can near the solution): take the centred
                    // Newton direction without it (`refine` keeps the residuals; they only need
                    // recomputing for a Hessian shifted since they were formed).
                    if shifted {
                        self.residuals::<NX, NU, NG>();
                    }
                    self.newton_step::<NX, NU, NG>(Some((target, false)));
                    self.refine_all::<NX, NU, NG>(r.stat, refine_passes, true);
                    a = self.step_length(TAU);
                }
                a
            };
            if alpha < MIN_STEP {
                stalled += 1;
            } else {
                stalled = 0;
            }
            self.update::<NX, NU, NG>(alpha);
        }
        report.objective = self.objective();
        Ok(report)
    }

    #[cfg(feature = "alloc")]
    fn check_shapes(&self, qp: &OcpQp) -> Result<(), QpError> {
        let n = self.st.len() - 1;
        if qp.stages.len() != n + 1 {
            return Err(QpError::Dimension { stage: n, what: "stages", expected: n + 1, got: qp.stages.len() });
        }
        let nx = self.nx;
        if qp.nx != nx {
            return Err(QpError::Dimension { stage: 0, what: "nx", expected: nx, got: qp.nx });
        }
        if qp.x0.len() != nx {
            return Err(QpError::Dimension { stage: 0, what: "x0", expected: nx, got: qp.x0.len() });
        }
        for (k, (s, w)) in qp.stages.iter().zip(self.st.iter()).enumerate() {
            w.qp.check_shape(k, s)?;
        }
        Ok(())
    }

    /// Derives what the iteration needs from the QP data: the Hessian's symmetric part (in
    /// place) and its convexified copy if one is selected, bounds with masks, penalties.
    fn load<const NX: usize, const NU: usize, const NG: usize>(&mut self) {
        let nx = self.nx;
        let mut ncomp = 0;
        let mut gmax: f64 = 0.0;
        let mut crossed = false;
        let (reg, eps) = (self.settings.regularization, self.settings.reg_eps);
        let reg_work = &mut self.reg;
        for (k, w) in self.st.iter_mut().enumerate() {
            with_sizes::<NX, NU, NG, _>(w, #[inline(always)] |w, nz, ng| {
                let nu = w.nu;
                la::symmetrize(nz, w.qp.h);
                w.rows.load(w.qp.cd);
                w.use_hreg = regularize(reg, eps, nz, w.qp.h, w.hreg, reg_work);
                w.lq.u_shift = 0.0;
                for v in w.qp.g.iter() {
                    gmax = gmax.max(la::abs(*v));
                }
                let s = &w.qp;
                let side = &mut w.side;
                // `hard`: a pair of sides with lower > upper makes the QP infeasible (soft rows
                // may cross: their slacks absorb it).
                let mut set = |i: usize, lo: f64, hi: f64, on: bool, hard: bool| {
                    let lo_on = on && lo != f64::NEG_INFINITY;
                    let hi_on = on && hi != f64::INFINITY;
                    side.ml[i] = if lo_on { 1.0 } else { 0.0 };
                    side.mu[i] = if hi_on { 1.0 } else { 0.0 };
                    side.lb[i] = if lo_on { lo } else { 0.0 };
                    side.ub[i] = if hi_on { hi } else { 0.0 };
                    if hard && lo_on && hi_on && lo > hi {
                        crossed = true;
                    }
                    usize::from(lo_on) + usize::from(hi_on)
                };
                for i in 0..nx {
                    // Bounds on x_0 are ignored: x_0 is fixed.
                    ncomp += set(i, s.lbx[i], s.ubx[i], k > 0, true);
                }
                for i in 0..nu {
                    ncomp += set(nx + i, s.lbu[i], s.ubu[i], true, true);
                }
                for i in 0..ng {
                    ncomp += set(nz + i, s.lg[i], s.ug[i], true, s.soft[i].is_none());
                }
                for i in 0..ng {
                    match s.soft[i] {
                        Some(p) => {
                            side.l1[i] = p.l1;
                            side.l2[i] = p.l2;
                            gmax = gmax.max(la::abs(p.l1));
                            side.sl_on[i] = side.ml[nz + i] != 0.0;
                            side.su_on[i] = side.mu[nz + i] != 0.0;
                        }
                        None => {
                            side.l1[i] = 0.0;
                            side.l2[i] = 0.0;
                            side.sl_on[i] = false;
                            side.su_on[i] = false;
                        }
                    }
                    ncomp += usize::from(side.sl_on[i]) + usize::from(side.su_on[i]);
                }
                // Index lists (monomorphic loops: no call per entry). `on` is as long as `flags`.
                fn list<T: Copy>(on: &mut [usize], flags: &[T], is_on: impl Fn(T) -> bool) -> usize {
                    let mut n = 0;
                    for (i, &f) in flags.iter().enumerate() {
                        if is_on(f) {
                            if let Some(slot) = on.get_mut(n) {
                                *slot = i;
                            }
                            n += 1;
                        }
                    }
                    n
                }
                side.n_on_u = list(side.on_u, side.mu, |v: f64| v != 0.0);
                side.n_on_l = list(side.on_l, side.ml, |v: f64| v != 0.0);
                side.n_on_su = list(side.on_su, side.su_on, |f: bool| f);
                side.n_on_sl = list(side.on_sl, side.sl_on, |f: bool| f);
            });
        }
        self.ncomp = ncomp;
        self.cost_scale = 1.0 + gmax;
        self.crossed = crossed;
    }

    /// Cold start: inputs at zero (projected onto finite boxes), states rolled out through the
    /// dynamics, slacks at the distance to the bound floored at `INIT_INTERIOR` and
    /// multipliers that centre them (`COLD_PRODUCT / t`); soft slacks and their multipliers at
    /// `INIT_INTERIOR`.
    fn init_cold(&mut self) {
        let nx = self.nx;
        let n = self.st.len() - 1;
        self.st[0].it.z[..nx].copy_from_slice(self.x0);
        for k in 0..=n {
            {
                let w = &mut self.st[k];
                let nz = w.nz;
                // Zero projected onto the box, not its midpoint: an SQP's QP is in step form,
                // where zero is the linearisation point and the midpoint of a box is a large
                // step that the rollout below carries through every stage (on canal-bench-v1
                // the rolled-out states reached 1e6 and rows were violated by as much).
                // Measured on the bench's QP reference, cold: 11.5 -> 8.9 iterations per RTI
                // QP, 12.0 -> 7.0 per final SQP QP.
                for i in nx..nz {
                    let mut u = 0.0f64;
                    if w.side.ml[i] != 0.0 {
                        u = u.max(w.side.lb[i]);
                    }
                    if w.side.mu[i] != 0.0 {
                        u = u.min(w.side.ub[i]);
                    }
                    w.it.z[i] = u;
                }
                w.it.pi.iter_mut().for_each(|v| *v = 0.0);
                for j in 0..w.ng {
                    w.it.s_l[j] = if w.side.sl_on[j] { INIT_INTERIOR } else { 0.0 };
                    w.it.s_u[j] = if w.side.su_on[j] { INIT_INTERIOR } else { 0.0 };
                    w.it.lam_sl[j] = if w.side.sl_on[j] { INIT_INTERIOR } else { 0.0 };
                    w.it.lam_su[j] = if w.side.su_on[j] { INIT_INTERIOR } else { 0.0 };
                }
            }
            if k < n {
                let (cur, next) = self.st.split_at_mut(k + 1);
                let w = &cur[k];
                let xn = &mut next[0].it.z[..nx];
                xn.copy_from_slice(w.qp.bvec);
                la::gemv_n(nx, w.nz, 1.0, w.qp.ab, w.it.z, 1.0, xn);
            }
            self.push_inside(k, INIT_INTERIOR, None);
        }
    }

    /// Warm start from the iterate in the block (x_0 set to the data's), pushed into the
    /// interior (slacks and multipliers floored).
    fn init_warm(&mut self) {
        let product = if self.warm_duals { Some(WARM_PRODUCT * self.settings.tol_comp) } else { None };
        let nx = self.nx;
        let n = self.st.len() - 1;
        self.st[0].it.z[..nx].copy_from_slice(self.x0);
        for k in 0..=n {
            let w = &mut self.st[k];
            let (nz, ng, m) = (w.nz, w.ng, w.m);
            // Slices bound to locals of their exact lengths (same operations as indexed).
            let (side, it) = (&w.side, &mut w.it);
            let (sl_on, su_on, l1, l2) = (&side.sl_on[..ng], &side.su_on[..ng], &side.l1[..ng], &side.l2[..ng]);
            let (lam_l, lam_u) = (&it.lam_l[nz..m], &it.lam_u[nz..m]);
            let (s_l, s_u, lam_sl, lam_su) = (&mut it.s_l[..ng], &mut it.s_u[..ng], &mut it.lam_sl[..ng], &mut it.lam_su[..ng]);
            for j in 0..ng {
                s_l[j] = if sl_on[j] { s_l[j].max(WARM_FLOOR) } else { 0.0 };
                s_u[j] = if su_on[j] { s_u[j].max(WARM_FLOOR) } else { 0.0 };
                // The slack-bound multipliers are not part of a solution: take them from the
                // slack stationarity l1 + l2 s - lam - lam_s = 0.
                lam_sl[j] = if sl_on[j] { (l1[j] + l2[j] * s_l[j] - lam_l[j]).max(WARM_FLOOR) } else { 0.0 };
                lam_su[j] = if su_on[j] { (l1[j] + l2[j] * s_u[j] - lam_u[j]).max(WARM_FLOOR) } else { 0.0 };
            }
            // Kept multipliers: floored here, or raised by `raise_products` below.
            self.push_inside(k, WARM_FLOOR, Some(if product.is_some() { 0.0 } else { WARM_FLOOR }));
        }
        if let Some(p) = product {
            self.raise_products(p, WARM_CENTRING);
        }
    }

    /// Raises the multipliers of the active sides so that every product `t lam` is at least
    /// `max(product, gamma * mu0)`, `mu0` the mean product of the point.
    fn raise_products(&mut self, product: f64, gamma: f64) {
        // Slices bound to locals of their exact lengths; the sum's order is the indexed
        // loops' (stage by stage, upper then lower side of each row).
        let (mut sum, mut cnt) = (0.0, 0usize);
        for w in self.st.iter() {
            let m = w.m;
            let (mu, ml, t_u, t_l) = (&w.side.mu[..m], &w.side.ml[..m], &w.it.t_u[..m], &w.it.t_l[..m]);
            let (lam_u, lam_l) = (&w.it.lam_u[..m], &w.it.lam_l[..m]);
            for i in 0..m {
                if mu[i] != 0.0 {
                    sum += t_u[i] * lam_u[i];
                    cnt += 1;
                }
                if ml[i] != 0.0 {
                    sum += t_l[i] * lam_l[i];
                    cnt += 1;
                }
            }
        }
        if cnt == 0 {
            return;
        }
        let low = product.max(gamma * sum / cnt as f64);
        for w in self.st.iter_mut() {
            let m = w.m;
            let (mu, ml, t_u, t_l) = (&w.side.mu[..m], &w.side.ml[..m], &w.it.t_u[..m], &w.it.t_l[..m]);
            let (lam_u, lam_l) = (&mut w.it.lam_u[..m], &mut w.it.lam_l[..m]);
            for i in 0..m {
                if mu[i] != 0.0 {
                    lam_u[i] = lam_u[i].max(low / t_u[i]);
                }
                if ml[i] != 0.0 {
                    lam_l[i] = lam_l[i].max(low / t_l[i]);
                }
            }
        }
    }

    /// Sets `t` to the distance to the bound floored at `floor`; multipliers to
    /// `COLD_PRODUCT / t` on a cold start (`keep_lam` None: a centred point), or on a warm start
    /// kept and floored at `keep_lam`; masked sides get `t = 1`, `lam = 0`.
    fn push_inside(&mut self, k: usize, floor: f64, keep_lam: Option<f64>) {
        #[inline(always)]
        fn side(on: f64, dist: f64, floor: f64, keep_lam: Option<f64>, t: &mut f64, lam: &mut f64) {
            if on != 0.0 {
                *t = dist.max(floor);
                *lam = match keep_lam {
                    Some(f) => lam.max(f),
                    None => COLD_PRODUCT / *t,
                };
            } else {
                *t = 1.0;
                *lam = 0.0;
            }
        }
        let Some(w) = self.st.get_mut(k) else { return };
        let (nz, ng, m) = (w.nz, w.ng, w.m);
        // Box rows are `z` itself (no slack: `+ 0.0` kept, as in the one-loop form); only the
        // general rows are formed. Slices bound to locals of their exact lengths.
        w.rows.mul(w.qp.cd, w.it.z, &mut w.cond.rowv[nz..]);
        let it = &mut w.it;
        let (mu, ml, ub, lb) = (&w.side.mu[..m], &w.side.ml[..m], &w.side.ub[..m], &w.side.lb[..m]);
        let (z, rv, s_u, s_l) = (&it.z[..nz], &w.cond.rowv[nz..m], &it.s_u[..ng], &it.s_l[..ng]);
        let (t_u, t_l, lam_u, lam_l) = (&mut it.t_u[..m], &mut it.t_l[..m], &mut it.lam_u[..m], &mut it.lam_l[..m]);
        for i in 0..nz {
            side(mu[i], ub[i] + 0.0 - z[i], floor, keep_lam, &mut t_u[i], &mut lam_u[i]);
            side(ml[i], z[i] + 0.0 - lb[i], floor, keep_lam, &mut t_l[i], &mut lam_l[i]);
        }
        for j in 0..ng {
            let i = nz + j;
            side(mu[i], ub[i] + s_u[j] - rv[j], floor, keep_lam, &mut t_u[i], &mut lam_u[i]);
            side(ml[i], rv[j] + s_l[j] - lb[i], floor, keep_lam, &mut t_l[i], &mut lam_l[i]);
        }
    }

    /// Residuals of the KKT conditions at the current iterate (on the unscaled problem).
    fn residuals<const NX: usize, const NU: usize, const NG: usize>(&mut self) -> Residuals {
        let nx = self.nx;
        let n = self.st.len() - 1;
        let mut r = Residuals { finite: true, ..Residuals::default() };
        let mut comp = 0.0;
        // Every slice is bound to a local of its exact length before the loops below, so the
        // compiler keeps pointers in registers and drops the bounds checks; the floating-point
        // operations and their order are those of the plain indexed loops.
        let (mut ineq, mut ynorm, mut hty, mut gty, mut stat, mut eq) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for k in 0..=n {
            let (cur, next) = self.st.split_at_mut(k + 1);
            let (prev, w) = cur.split_at_mut(k);
            let w = &mut w[0];
            with_sizes::<NX, NU, NG, _>(w, #[inline(always)] |w, nz, ng| {
                let m = nz + ng;
                let (it, side, res, cond, qp, lq, rows) = (&w.it, &w.side, &mut w.res, &mut w.cond, &w.qp, &mut w.lq, &mut w.rows);
                let z = &it.z[..nz];
                let (t_u, t_l, lam_u, lam_l) = (&it.t_u[..m], &it.t_l[..m], &it.lam_u[..m], &it.lam_l[..m]);
                let (s_u, s_l, lam_su, lam_sl) = (&it.s_u[..ng], &it.s_l[..ng], &it.lam_su[..ng], &it.lam_sl[..ng]);
                let (mu, ml, ub, lb) = (&side.mu[..m], &side.ml[..m], &side.ub[..m], &side.lb[..m]);
                let (su_on, sl_on, l1, l2) = (&side.su_on[..ng], &side.sl_on[..ng], &side.l1[..ng], &side.l2[..ng]);
                // Row values and inequality residuals.
                // Box rows are `z` itself: only the general rows are formed (no small memcpy).
                let rowv = &mut cond.rowv[..m];
                rows.mul_k(sized::<NX, NU, NG>(nz, ng), nz, ng, qp.cd, z, &mut rowv[nz..]);
                let (r_tu, r_tl) = (&mut res.r_tu[..m], &mut res.r_tl[..m]);
                let cd = &qp.cd[..ng * nz];
                // Box rows have no slack: `x - 0.0` is exactly `x`, so the slack terms are left out;
                // the `+ 0.0` of h^T y stays (it turns a -0 into +0 like the one-loop form did).
                // The entries' terms are formed in a vectorised pass (`side_residuals`, into the
                // scratch `q_row` and `rowv[..nz]`, both rewritten before they are read), then
                // reduced one by one in the order of the one-loop form.
                {
                    let (pc, ph) = (&mut cond.q_row[..nz], &mut cond.rowv[..nz]);
                    side_residuals::<false>([z, &[], &[], mu, ml, ub, lb, t_u, t_l, lam_u, lam_l], [&mut r_tu[..nz], &mut r_tl[..nz], pc, ph]);
                    let (pc, ph) = (&cond.q_row[..nz], &cond.rowv[..nz]);
                    for i in 0..nz {
                        comp += pc[i];
                        // h^T y: constant parts -ub and lb.
                        hty += ph[i];
                    }
                }
                let rowv = &cond.rowv[..m];
                {
                    // General rows: every slice from row nz on, all of length m - nz (no bounds
                    // checks); the operations are those of the loop over i = nz + j.
                    let g = m - nz;
                    let (mu, ml, ub, lb) = (&mu[nz..m], &ml[nz..m], &ub[nz..m], &lb[nz..m]);
                    let (t_u, t_l, lam_u, lam_l) = (&t_u[nz..m], &t_l[nz..m], &lam_u[nz..m], &lam_l[nz..m]);
                    let (s_u, s_l, rv) = (&s_u[..g], &s_l[..g], &rowv[nz..m]);
                    let (r_tu, r_tl) = (&mut r_tu[nz..m], &mut r_tl[nz..m]);
                    if k == 0 {
                        for j in 0..g {
                            let (su, sl) = (s_u[j], s_l[j]);
                            r_tu[j] = mu[j] * (rv[j] - ub[j] - su + t_u[j]);
                            r_tl[j] = ml[j] * (lb[j] - sl - rv[j] + t_l[j]);
                            comp += mu[j] * t_u[j] * lam_u[j] + ml[j] * t_l[j] * lam_l[j];
                            // h^T y: constant parts -ub and lb (x_0 is constant at stage 0).
                            let mut cx = 0.0;
                            for c in 0..nx {
                                cx += cd[j + c * ng] * z[c];
                            }
                            hty += -lam_u[j] * ub[j] + lam_l[j] * lb[j] + cx * (lam_u[j] - lam_l[j]);
                        }
                    } else {
                        // `+ 0.0 * 0.0` of the stage-0 form is the `+ 0.0` of the box rows. The
                        // scratch: `q_row[nz..]` and `r_su` (rewritten below before any read).
                        let (pc, ph) = (&mut cond.q_row[nz..m], &mut res.r_su[..g]);
                        side_residuals::<true>([rv, s_u, s_l, mu, ml, ub, lb, t_u, t_l, lam_u, lam_l], [&mut *r_tu, &mut *r_tl, pc, ph]);
                        let (pc, ph) = (&cond.q_row[nz..m], &res.r_su[..g]);
                        for j in 0..g {
                            comp += pc[j];
                            hty += ph[j];
                        }
                    }
                }
                // The maxima of every row (their order does not matter, see `la::max_of`).
                ineq = la::max_abs(la::max_abs(ineq, r_tu), r_tl);
                ynorm = la::max_of(la::max_of(ynorm, lam_u), lam_l);
                // Stationarity, first without the cost (G^T y) for the certificate.
                let q_row = &mut cond.q_row[..m];
                for i in 0..m {
                    q_row[i] = lam_u[i] - lam_l[i];
                }
                let r_z = &mut res.r_z[..nz];
                r_z.copy_from_slice(&q_row[..nz]);
                rows.mul_t_add_k(sized::<NX, NU, NG>(nz, ng), nz, ng, qp.cd, &q_row[nz..], r_z);
                if k < n {
                    la::gemv_t_sized(sized::<NX, NU, NG>(nz, ng) && nx == NX, nx, nz, 1.0, qp.ab, it.pi, 1.0, r_z);
                    ynorm = la::max_abs(ynorm, it.pi);
                }
                if k > 0 {
                    let pprev = &prev[k - 1].it.pi[..nx];
                    for (v, p) in r_z[..nx].iter_mut().zip(pprev) {
                        *v -= p;
                    }
                }
                let first = if k == 0 { nx } else { 0 };
                gty = la::max_abs(gty, &r_z[first..]);
                la::gemv_n_sized(sized::<NX, NU, NG>(nz, ng), nz, nz, 1.0, hess(qp, w.hreg, w.use_hreg), z, 1.0, r_z);
                for (v, g) in r_z.iter_mut().zip(&qp.g[..nz]) {
                    *v += g;
                }
                let u_shift = lq.u_shift;
                for (v, zi) in r_z[w.nx..].iter_mut().zip(&z[w.nx..]) {
                    *v += u_shift * zi;
                }
                stat = la::max_abs(stat, &r_z[first..]);
                let (r_su, r_sl) = (&mut res.r_su[..ng], &mut res.r_sl[..ng]);
                for j in 0..ng {
                    if su_on[j] {
                        let lt = -lam_u[nz + j] - lam_su[j];
                        gty = gty.max(la::abs(lt));
                        r_su[j] = l1[j] + l2[j] * s_u[j] + lt;
                        stat = stat.max(la::abs(r_su[j]));
                        comp += s_u[j] * lam_su[j];
                        ynorm = ynorm.max(lam_su[j]);
                    } else {
                        r_su[j] = 0.0;
                    }
                    if sl_on[j] {
                        let lt = -lam_l[nz + j] - lam_sl[j];
                        gty = gty.max(la::abs(lt));
                        r_sl[j] = l1[j] + l2[j] * s_l[j] + lt;
                        stat = stat.max(la::abs(r_sl[j]));
                        comp += s_l[j] * lam_sl[j];
                        ynorm = ynorm.max(lam_sl[j]);
                    } else {
                        r_sl[j] = 0.0;
                    }
                }
                // Dynamics residual rb = A x + B u + b - x_{k+1}.
                if k < n {
                    let xn = &next[0].it.z[..nx];
                    let (rb, bvec, pi) = (&mut lq.rb[..nx], &qp.bvec[..nx], &it.pi[..nx]);
                    for i in 0..nx {
                        rb[i] = bvec[i] - xn[i];
                    }
                    la::gemv_n_sized(sized::<NX, NU, NG>(nz, ng) && nx == NX, nx, nz, 1.0, qp.ab, z, 1.0, rb);
                    eq = la::max_abs(eq, rb);
                    for i in 0..nx {
                        // h^T y: the constant b_k (+ A_0 x_0 at stage 0).
                        hty += pi[i] * bvec[i];
                    }
                    if k == 0 {
                        let ab = &qp.ab[..nx * nx];
                        for c in 0..nx {
                            for i in 0..nx {
                                hty += pi[i] * ab[i + c * nx] * z[c];
                            }
                        }
                    }
                }
            });
        }
        r.ineq = ineq;
        r.ynorm = ynorm;
        r.hty = hty;
        r.gty = gty;
        r.stat = stat;
        r.eq = eq;
        r.mu = if self.ncomp > 0 { comp / self.ncomp as f64 } else { 0.0 };
        r.finite = r.stat.is_finite() && r.eq.is_finite() && r.ineq.is_finite() && r.mu.is_finite() && r.hty.is_finite();
        r
    }

    /// Farkas test on the dual iterate normalised to `|y|_inf = 1`: `h^T y` clearly
    /// positive (a consistent but degenerate QP has null vectors with `h^T y = 0`), `G^T y`
    /// negligible, and `|y|` large against the cost so the cost terms cannot explain it.
    fn certifies_infeasible(&self, r: &Residuals, g_tol: f64, dual_scale: f64) -> bool {
        if !(r.ynorm > dual_scale * self.cost_scale) {
            return false;
        }
        let hty = r.hty / r.ynorm;
        let gty = r.gty / r.ynorm;
        hty > CERT_H_TOL && gty <= g_tol * hty
    }

    /// Barrier weights of every side, condensed Hessian `Hc = H + sum W a a^T`.
    ///
    /// Run per stage inside the factorisation's sweep (`riccati::factor`).
    #[inline(always)]
    fn weights_stage<const NX: usize, const NU: usize, const NG: usize>(w: &mut StageWork<'_>, scr: &mut LqScratch<'_>) {
        with_sizes::<NX, NU, NG, _>(w, #[inline(always)] |w, nz, ng| {
            let m = nz + ng;
            // Slices bound to locals of their exact lengths (no reloads, no bounds checks);
            // the arithmetic is that of the indexed loops.
            let (it, side, cond) = (&w.it, &w.side, &mut w.cond);
            let (t_u, t_l, lam_u, lam_l) = (&it.t_u[..m], &it.t_l[..m], &it.lam_u[..m], &it.lam_l[..m]);
            let (mu, ml) = (&side.mu[..m], &side.ml[..m]);
            let (inv_tu, inv_tl) = (&mut cond.inv_tu[..m], &mut cond.inv_tl[..m]);
            let (w_u, w_l, w_row) = (&mut cond.w_u[..m], &mut cond.w_l[..m], &mut cond.w_row[..m]);
            side_weights([mu, ml, t_u, t_l, lam_u, lam_l], [inv_tu, inv_tl, w_u, w_l, w_row]);
            let (su_on, sl_on, l2) = (&side.su_on[..ng], &side.sl_on[..ng], &side.l2[..ng]);
            let (s_u, s_l, lam_su, lam_sl) = (&it.s_u[..ng], &it.s_l[..ng], &it.lam_su[..ng], &it.lam_sl[..ng]);
            let (inv_su, inv_sl) = (&mut cond.inv_su[..ng], &mut cond.inv_sl[..ng]);
            let (big_q_u, big_q_l) = (&mut cond.big_q_u[..ng], &mut cond.big_q_l[..ng]);
            soft_weights([su_on, sl_on], [s_u, s_l, lam_su, lam_sl, l2, &w_u[nz..m], &w_l[nz..m]], [inv_su, inv_sl, big_q_u, big_q_l, &mut w_row[nz..m]]);
            let hc = &mut scr.hc[..nz * nz];
            hc.copy_from_slice(hess(&w.qp, w.hreg, w.use_hreg));
            // The diagonal (entries `i (nz + 1)`): the barrier weights, then the shift of the
            // input block (iterators instead of indexing: no bounds checks, same additions).
            for (h, wr) in hc.iter_mut().step_by(nz + 1).zip(&w.cond.w_row[..nz]) {
                *h += *wr;
            }
            let u_shift = w.lq.u_shift;
            for h in hc.iter_mut().step_by(nz + 1).skip(w.nx) {
                *h += u_shift;
            }
            // `pab` is the factorisation's scratch, free until the recursion uses it at this stage.
            w.rows.syrk_diag_k(sized::<NX, NU, NG>(nz, ng), nz, ng, w.qp.cd, &w.cond.w_row[nz..], hc, &mut scr.pab[..w.nx * nz]);
        });
    }

    /// Complementarity right-hand sides of one stage: `t lam - target` (predictor: target 0),
    /// plus `dt dlam` of the predictor step when `CORR`, and in the same pass the condensed
    /// rows `q` of [`newton_step`](Self::newton_step) (each entry's operations and their
    /// order are those of two separate loops: the right-hand sides, then `q`).
    #[inline(always)]
    fn comp_rhs_stage<const CORR: bool>(w: &mut StageWork<'_>, target: f64, m: usize, ng: usize) {
        let (it, st, side, res, cond) = (&w.it, &w.step, &w.side, &mut w.res, &mut w.cond);
        let (t_u, t_l, lam_u, lam_l) = (&it.t_u[..m], &it.t_l[..m], &it.lam_u[..m], &it.lam_l[..m]);
        let (dt_u, dt_l, dlam_u, dlam_l) = (&st.t_u[..m], &st.t_l[..m], &st.lam_u[..m], &st.lam_l[..m]);
        let (mu, ml, c_u, c_l) = (&side.mu[..m], &side.ml[..m], &mut res.c_u[..m], &mut res.c_l[..m]);
        let (r_tu, r_tl, inv_tu, inv_tl) = (&res.r_tu[..m], &res.r_tl[..m], &cond.inv_tu[..m], &cond.inv_tl[..m]);
        let q_row = &mut cond.q_row[..m];
        comp_rhs_rows::<CORR>(target, [t_u, t_l, lam_u, lam_l, dt_u, dt_l, dlam_u, dlam_l, mu, ml, r_tu, r_tl, inv_tu, inv_tl], [c_u, c_l, q_row]);
        let (s_u, s_l, lam_su, lam_sl) = (&it.s_u[..ng], &it.s_l[..ng], &it.lam_su[..ng], &it.lam_sl[..ng]);
        let (ds_u, ds_l, dlam_su, dlam_sl) = (&st.s_u[..ng], &st.s_l[..ng], &st.lam_su[..ng], &st.lam_sl[..ng]);
        let (su_on, sl_on, c_su, c_sl) = (&side.su_on[..ng], &side.sl_on[..ng], &mut res.c_su[..ng], &mut res.c_sl[..ng]);
        for j in 0..ng {
            let (mut cu, mut cl) = (s_u[j] * lam_su[j] - target, s_l[j] * lam_sl[j] - target);
            if CORR {
                cu += ds_u[j] * dlam_su[j];
                cl += ds_l[j] * dlam_sl[j];
            }
            c_su[j] = if su_on[j] { cu } else { 0.0 };
            c_sl[j] = if sl_on[j] { cl } else { 0.0 };
        }
    }

    /// Condensed gradient, Riccati vector pass, recovery of the eliminated step components.
    ///
    /// `rhs = Some((target, corrector))` first forms the complementarity right-hand sides
    /// (`t lam - target`, plus `dt dlam` of the predictor step when `corrector`) in the same
    /// pass; `None` (refinement) uses those in `res`.
    ///
    /// Both stage passes run inside the recursion's sweeps (`riccati::solve`): a stage's
    /// right-hand side just before the backward pass reaches it, its recovery just after the
    /// forward pass has its `dz`, so each stage is visited twice per solve instead of four times.
    fn newton_step<const NX: usize, const NU: usize, const NG: usize>(&mut self, rhs: Option<(f64, bool)>) {
        riccati::solve::<_, NX, NU>(self.st, &mut self.lq_scratch, #[inline(always)] |w| Self::newton_rhs_stage::<NX, NU, NG>(w, rhs), #[inline(always)] |w| Self::newton_recover_stage::<NX, NU, NG>(w));
    }

    /// The right-hand side of one stage of [`newton_step`](Self::newton_step): complementarity
    /// terms and the condensed gradient `gc`.
    #[inline(always)]
    fn newton_rhs_stage<const NX: usize, const NU: usize, const NG: usize>(w: &mut StageWork<'_>, rhs: Option<(f64, bool)>) {
        with_sizes::<NX, NU, NG, _>(w, #[inline(always)] |w, nz, ng| {
            let m = nz + ng;
            match rhs {
                Some((target, false)) => Self::comp_rhs_stage::<false>(w, target, m, ng),
                Some((target, true)) => Self::comp_rhs_stage::<true>(w, target, m, ng),
                None => {
                    let (it, res, cond) = (&w.it, &w.res, &mut w.cond);
                    let (lam_u, lam_l, r_tu, r_tl) = (&it.lam_u[..m], &it.lam_l[..m], &res.r_tu[..m], &res.r_tl[..m]);
                    let (c_u, c_l, inv_tu, inv_tl) = (&res.c_u[..m], &res.c_l[..m], &cond.inv_tu[..m], &cond.inv_tl[..m]);
                    for (i, q) in cond.q_row[..m].iter_mut().enumerate() {
                        let qu = (lam_u[i] * r_tu[i] - c_u[i]) * inv_tu[i];
                        let ql = (lam_l[i] * r_tl[i] - c_l[i]) * inv_tl[i];
                        *q = qu - ql;
                    }
                }
            }
            let (it, res, cond, side) = (&w.it, &w.res, &mut w.cond, &w.side);
            // Only the soft sides in use (index lists of `load`); upper before lower for each
            // row as in the flagged loop, and rows do not interact. `q_row` holds `q_u - q_l`:
            // the lower side enters with a minus sign.
            let l2 = &side.l2[..ng];
            soft_side_rows(
                &side.on_su[..side.n_on_su],
                1.0,
                [&it.lam_u[nz..m], &res.r_tu[nz..m], &res.c_u[nz..m], &cond.inv_tu[nz..m], &cond.w_u[nz..m], &it.lam_su[..ng], &cond.inv_su[..ng], &res.r_su[..ng], &res.c_su[..ng], &cond.big_q_u[..ng], l2],
                &mut cond.rho_u[..ng],
                &mut cond.q_row[nz..m],
            );
            soft_side_rows(
                &side.on_sl[..side.n_on_sl],
                -1.0,
                [&it.lam_l[nz..m], &res.r_tl[nz..m], &res.c_l[nz..m], &cond.inv_tl[nz..m], &cond.w_l[nz..m], &it.lam_sl[..ng], &cond.inv_sl[..ng], &res.r_sl[..ng], &res.c_sl[..ng], &cond.big_q_l[..ng], l2],
                &mut cond.rho_l[..ng],
                &mut cond.q_row[nz..m],
            );
            let gc = &mut w.lq.gc[..nz];
            for ((g, r), q) in gc.iter_mut().zip(&res.r_z[..nz]).zip(&cond.q_row[..nz]) {
                *g = r + q;
            }
            w.rows.mul_t_add_k(sized::<NX, NU, NG>(nz, ng), nz, ng, w.qp.cd, &cond.q_row[nz..], gc);
        });
    }

    /// The recovery of one stage's eliminated step components (`dt`, `dlam`, `ds`, `dlam_s`)
    /// from its `dz`, in [`newton_step`](Self::newton_step).
    #[inline(always)]
    fn newton_recover_stage<const NX: usize, const NU: usize, const NG: usize>(w: &mut StageWork<'_>) {
        with_sizes::<NX, NU, NG, _>(w, #[inline(always)] |w, nz, ng| {
            let m = nz + ng;
            let (it, res, cond, side, step) = (&w.it, &w.res, &mut w.cond, &w.side, &mut w.step);
            // Box rows are `dz` itself: only the general rows are formed (no small memcpy).
            let rowv = &mut cond.rowv[..m];
            w.rows.mul_k(sized::<NX, NU, NG>(nz, ng), nz, ng, w.qp.cd, step.z, &mut rowv[nz..]);
            let (rowv, dz) = (&*rowv, &step.z[..nz]);
            {
                let (su_on, sl_on, rho_u, rho_l) = (&side.su_on[..ng], &side.sl_on[..ng], &cond.rho_u[..ng], &cond.rho_l[..ng]);
                let (w_u, w_l, big_q_u, big_q_l) = (&cond.w_u[nz..m], &cond.w_l[nz..m], &cond.big_q_u[..ng], &cond.big_q_l[..ng]);
                let (c_su, c_sl, lam_su, lam_sl) = (&res.c_su[..ng], &res.c_sl[..ng], &it.lam_su[..ng], &it.lam_sl[..ng]);
                let (inv_su, inv_sl, rv) = (&cond.inv_su[..ng], &cond.inv_sl[..ng], &rowv[nz..m]);
                let (ds_u, ds_l) = (&mut step.s_u[..ng], &mut step.s_l[..ng]);
                let (dlam_su, dlam_sl) = (&mut step.lam_su[..ng], &mut step.lam_sl[..ng]);
                for j in 0..ng {
                    let v = rv[j];
                    let (mut dsu, mut dsl) = (0.0, 0.0);
                    if su_on[j] {
                        dsu = (rho_u[j] + w_u[j] * v) / big_q_u[j];
                        dlam_su[j] = (-c_su[j] - lam_su[j] * dsu) * inv_su[j];
                    } else {
                        dlam_su[j] = 0.0;
                    }
                    if sl_on[j] {
                        dsl = (rho_l[j] - w_l[j] * v) / big_q_l[j];
                        dlam_sl[j] = (-c_sl[j] - lam_sl[j] * dsl) * inv_sl[j];
                    } else {
                        dlam_sl[j] = 0.0;
                    }
                    ds_u[j] = dsu;
                    ds_l[j] = dsl;
                }
            }
            let (mu, ml, r_tu, r_tl) = (&side.mu[..m], &side.ml[..m], &res.r_tu[..m], &res.r_tl[..m]);
            let (c_u, c_l, lam_u, lam_l) = (&res.c_u[..m], &res.c_l[..m], &it.lam_u[..m], &it.lam_l[..m]);
            let (inv_tu, inv_tl, ds_u, ds_l) = (&cond.inv_tu[..m], &cond.inv_tl[..m], &step.s_u[..ng], &step.s_l[..ng]);
            let (dt_u, dt_l) = (&mut step.t_u[..m], &mut step.t_l[..m]);
            let (dlam_u, dlam_l) = (&mut step.lam_u[..m], &mut step.lam_l[..m]);
            // Box rows (no slack: `ds = +0`, the `+ 0.0` of the one-loop form, which keeps its
            // signed zeros).
            let (dt_bu, dt_gu) = dt_u.split_at_mut(nz);
            let (dt_bl, dt_gl) = dt_l.split_at_mut(nz);
            let (dlam_bu, dlam_gu) = dlam_u.split_at_mut(nz);
            let (dlam_bl, dlam_gl) = dlam_l.split_at_mut(nz);
            side_steps::<false>(
                [&mu[..nz], &ml[..nz], &r_tu[..nz], &r_tl[..nz], &c_u[..nz], &c_l[..nz], &lam_u[..nz], &lam_l[..nz], &inv_tu[..nz], &inv_tl[..nz]],
                dz,
                [&[], &[]],
                [dt_bu, dt_bl, dlam_bu, dlam_bl],
            );
            // General rows: every slice from row nz on, all of length m - nz.
            side_steps::<true>(
                [&mu[nz..], &ml[nz..], &r_tu[nz..], &r_tl[nz..], &c_u[nz..], &c_l[nz..], &lam_u[nz..], &lam_l[nz..], &inv_tu[nz..], &inv_tl[nz..]],
                &rowv[nz..m],
                [ds_u, ds_l],
                [dt_gu, dt_gl, dlam_gu, dlam_gl],
            );
        });
    }

    /// One step of iterative refinement: the stationarity rows of the (uncondensed) Newton
    /// system are re-evaluated with the computed step and the defect is solved for with the
    /// same factorisation. Large barrier weights on active constraints make the condensed
    /// system ill-conditioned near the solution; this recovers the lost digits.
    fn refine<const NX: usize, const NU: usize, const NG: usize>(&mut self, thresh: f64) -> bool {
        let mut defect: f64 = 0.0;
        let n = self.st.len() - 1;
        let nx = self.nx;
        for k in 0..=n {
            let (cur, _) = self.st.split_at_mut(k + 1);
            let (prev, w) = cur.split_at_mut(k);
            let w = &mut w[0];
            with_sizes::<NX, NU, NG, _>(w, #[inline(always)] |w, nz, ng| {
                let m = nz + ng;
                {
                    let (q_row, dlam_u, dlam_l) = (&mut w.cond.q_row[..m], &w.step.lam_u[..m], &w.step.lam_l[..m]);
                    for i in 0..m {
                        q_row[i] = dlam_u[i] - dlam_l[i];
                    }
                }
                // e_z = r_z + H dz + [A B]^T dpi_k - [dpi_{k-1}; 0] + rows^T dlam, accumulated
                // in `defect.r_z` starting from the residual `r_z`.
                w.defect.r_z[..nz].copy_from_slice(&w.res.r_z[..nz]);
                la::gemv_n_sized(sized::<NX, NU, NG>(nz, ng), nz, nz, 1.0, hess(&w.qp, w.hreg, w.use_hreg), w.step.z, 1.0, w.defect.r_z);
                {
                    let (r_z, dz, q_row, u_shift) = (&mut w.defect.r_z[..nz], &w.step.z[..nz], &w.cond.q_row[..nz], w.lq.u_shift);
                    for (r, d) in r_z[w.nx..].iter_mut().zip(&dz[w.nx..]) {
                        *r += u_shift * d;
                    }
                    for (r, q) in r_z.iter_mut().zip(q_row) {
                        *r += q;
                    }
                }
                w.rows.mul_t_add_k(sized::<NX, NU, NG>(nz, ng), nz, ng, w.qp.cd, &w.cond.q_row[nz..], w.defect.r_z);
                if k < n {
                    la::gemv_t_sized(sized::<NX, NU, NG>(nz, ng) && nx == NX, nx, nz, 1.0, &w.qp.ab, &w.step.pi, 1.0, &mut w.defect.r_z);
                }
                if k > 0 {
                    for i in 0..nx {
                        w.defect.r_z[i] -= prev[k - 1].step.pi[i];
                    }
                }
                {
                    let (e_su, e_sl, r_su, r_sl) = (&mut w.defect.r_su[..ng], &mut w.defect.r_sl[..ng], &w.res.r_su[..ng], &w.res.r_sl[..ng]);
                    let (su_on, sl_on, l2) = (&w.side.su_on[..ng], &w.side.sl_on[..ng], &w.side.l2[..ng]);
                    let (ds_u, ds_l, dlam_u, dlam_l) = (&w.step.s_u[..ng], &w.step.s_l[..ng], &w.step.lam_u[nz..m], &w.step.lam_l[nz..m]);
                    let (dlam_su, dlam_sl) = (&w.step.lam_su[..ng], &w.step.lam_sl[..ng]);
                    for j in 0..ng {
                        e_su[j] = if su_on[j] { r_su[j] + l2[j] * ds_u[j] - dlam_u[j] - dlam_su[j] } else { 0.0 };
                        e_sl[j] = if sl_on[j] { r_sl[j] + l2[j] * ds_l[j] - dlam_l[j] - dlam_sl[j] } else { 0.0 };
                    }
                }
                let first = if k == 0 { nx } else { 0 };
                defect = la::max_abs(defect, &w.defect.r_z[first..nz]);
                defect = la::max_abs(la::max_abs(defect, &w.defect.r_su[..ng]), &w.defect.r_sl[..ng]);
            });
        }
        if !(defect > thresh) {
            return false;
        }
        for w in self.st.iter_mut() {
            // The other rows of the Newton system hold exactly by construction.
            w.defect.r_tl.iter_mut().for_each(|v| *v = 0.0);
            w.defect.r_tu.iter_mut().for_each(|v| *v = 0.0);
            w.defect.c_l.iter_mut().for_each(|v| *v = 0.0);
            w.defect.c_u.iter_mut().for_each(|v| *v = 0.0);
            w.defect.c_sl.iter_mut().for_each(|v| *v = 0.0);
            w.defect.c_su.iter_mut().for_each(|v| *v = 0.0);
            w.rb_bk.copy_from_slice(w.lq.rb);
            w.lq.rb.iter_mut().for_each(|v| *v = 0.0);
            // The solve reads its right-hand side from `res`: lend it the defect.
            core::mem::swap(&mut w.res, &mut w.defect);
            w.bk.copy_from(&w.step);
        }
        self.newton_step::<NX, NU, NG>(None);
        for w in self.st.iter_mut() {
            w.step.add(&w.bk);
            core::mem::swap(&mut w.res, &mut w.defect);
            w.lq.rb.copy_from_slice(w.rb_bk);
        }
        true
    }

    /// Up to `MAX_REFINE` refinement passes, until the defect is far below `tol_stat`.
    ///
    /// `fresh`: the residuals were formed with the current Hessian (no shift since); the
    /// first pass uses them either way, later passes recompute stale ones once.
    fn refine_all<const NX: usize, const NU: usize, const NG: usize>(&mut self, res_stat: f64, passes: usize, mut fresh: bool) {
        // Only digits that matter: the defect must be small against the tolerance and against
        // the stationarity residual the step is meant to remove.
        let thresh = REFINE_FRACTION * self.settings.tol_stat.max(res_stat);
        // `refine` leaves the residuals in place: each pass starts from them.
        for pass in 0..passes {
            if pass > 0 && !fresh {
                self.residuals::<NX, NU, NG>();
                fresh = true;
            }
            if !self.refine::<NX, NU, NG>(thresh) {
                break;
            }
        }
    }

    /// Copies the iterate into `saved` (end-game).
    fn save_iterate(&mut self) {
        for w in self.st.iter_mut() {
            w.saved.copy_from(&w.it);
        }
    }

    /// Restores the iterate saved by `save_iterate`.
    fn restore_iterate(&mut self) {
        for w in self.st.iter_mut() {
            w.it.copy_from(&w.saved);
        }
    }

    /// Largest `alpha <= 1` keeping every `t, lam, s, lam_s` above `(1 - frac)` of its value.
    ///
    /// Only the active sides and the soft slacks in use are visited (index lists of `load`),
    /// upper sides first: the minimum of the same ratios as the masked row loop.
    fn step_length(&self, frac: f64) -> f64 {
        #[inline(always)]
        fn ratio(mut amax: f64, on: &[usize], v: &[f64], dv: &[f64], lam: &[f64], dlam: &[f64]) -> f64 {
            for &i in on {
                if let (Some(&x), Some(&dx), Some(&l), Some(&dl)) = (v.get(i), dv.get(i), lam.get(i), dlam.get(i)) {
                    if dx < 0.0 {
                        amax = amax.min(-x / dx);
                    }
                    if dl < 0.0 {
                        amax = amax.min(-l / dl);
                    }
                }
            }
            amax
        }
        let mut amax: f64 = 1.0 / frac;
        for w in self.st.iter() {
            let (it, st, sd) = (&w.it, &w.step, &w.side);
            amax = ratio(amax, &sd.on_u[..sd.n_on_u], it.t_u, st.t_u, it.lam_u, st.lam_u);
            amax = ratio(amax, &sd.on_l[..sd.n_on_l], it.t_l, st.t_l, it.lam_l, st.lam_l);
            amax = ratio(amax, &sd.on_su[..sd.n_on_su], it.s_u, st.s_u, it.lam_su, st.lam_su);
            amax = ratio(amax, &sd.on_sl[..sd.n_on_sl], it.s_l, st.s_l, it.lam_sl, st.lam_sl);
        }
        (frac * amax).min(1.0)
    }

    /// Mean complementarity after a step of length `alpha` along the current direction.
    fn mu_after<const NX: usize, const NU: usize, const NG: usize>(&self, alpha: f64) -> f64 {
        let mut c = 0.0;
        for w in self.st.iter() {
            with_sizes_ref::<NX, NU, NG, _>(w, #[inline(always)] |w, nz, ng| {
                let m = nz + ng;
                let (it, st, side) = (&w.it, &w.step, &w.side);
                let (t_u, t_l, lam_u, lam_l) = (&it.t_u[..m], &it.t_l[..m], &it.lam_u[..m], &it.lam_l[..m]);
                let (dt_u, dt_l, dlam_u, dlam_l) = (&st.t_u[..m], &st.t_l[..m], &st.lam_u[..m], &st.lam_l[..m]);
                let (mu, ml) = (&side.mu[..m], &side.ml[..m]);
                for i in 0..m {
                    c += mu[i] * (t_u[i] + alpha * dt_u[i]) * (lam_u[i] + alpha * dlam_u[i]);
                    c += ml[i] * (t_l[i] + alpha * dt_l[i]) * (lam_l[i] + alpha * dlam_l[i]);
                }
                let (s_u, s_l, lam_su, lam_sl) = (&it.s_u[..ng], &it.s_l[..ng], &it.lam_su[..ng], &it.lam_sl[..ng]);
                let (ds_u, ds_l, dlam_su, dlam_sl) = (&st.s_u[..ng], &st.s_l[..ng], &st.lam_su[..ng], &st.lam_sl[..ng]);
                let (su_on, sl_on) = (&side.su_on[..ng], &side.sl_on[..ng]);
                for j in 0..ng {
                    if su_on[j] {
                        c += (s_u[j] + alpha * ds_u[j]) * (lam_su[j] + alpha * dlam_su[j]);
                    }
                    if sl_on[j] {
                        c += (s_l[j] + alpha * ds_l[j]) * (lam_sl[j] + alpha * dlam_sl[j]);
                    }
                }
            });
        }
        c / self.ncomp as f64
    }

    fn update<const NX: usize, const NU: usize, const NG: usize>(&mut self, alpha: f64) {
        #[inline(always)]
        fn axpy(alpha: f64, y: &mut [f64], x: &[f64]) {
            let x = &x[..y.len()];
            for (a, b) in y.iter_mut().zip(x) {
                *a += alpha * b;
            }
        }
        for (k, w) in self.st.iter_mut().enumerate() {
            with_sizes::<NX, NU, NG, _>(w, #[inline(always)] |w, nz, ng| {
                let nx = w.nx;
                let m = nz + ng;
                let nxd = w.it.pi.len();
                let (it, st) = (&mut w.it, &w.step);
                // x_0 stays exactly at x0.
                if k == 0 {
                    axpy(alpha, &mut it.z[nx..nz], &st.z[nx..nz]);
                } else {
                    axpy(alpha, &mut it.z[..nz], &st.z[..nz]);
                }
                axpy(alpha, &mut it.pi[..nxd], &st.pi[..nxd]);
                axpy(alpha, &mut it.lam_u[..m], &st.lam_u[..m]);
                axpy(alpha, &mut it.lam_l[..m], &st.lam_l[..m]);
                axpy(alpha, &mut it.s_u[..ng], &st.s_u[..ng]);
                axpy(alpha, &mut it.s_l[..ng], &st.s_l[..ng]);
                axpy(alpha, &mut it.lam_su[..ng], &st.lam_su[..ng]);
                axpy(alpha, &mut it.lam_sl[..ng], &st.lam_sl[..ng]);
                // The slacks of the sides, in the same pass: masked sides keep t = 1 so their
                // divisions stay harmless.
                side_update(alpha, &w.side.mu[..m], &w.side.ml[..m], &st.t_u[..m], &st.t_l[..m], &mut it.t_u[..m], &mut it.t_l[..m]);
            });
        }
    }

    /// `sum 0.5 z^T H z + g^T z` + slack penalties, at the current iterate.
    fn objective(&mut self) -> f64 {
        let mut f = 0.0;
        for w in self.st.iter_mut() {
            let nz = w.nz;
            let hz = &mut w.lq.gc[..nz];
            la::gemv_n(nz, nz, 0.5, hess(&w.qp, w.hreg, w.use_hreg), w.it.z, 0.0, hz);
            for i in w.nx..nz {
                hz[i] += 0.5 * w.lq.u_shift * w.it.z[i];
            }
            for i in 0..nz {
                f += (hz[i] + w.qp.g[i]) * w.it.z[i];
            }
            for j in 0..w.ng {
                if w.side.su_on[j] {
                    f += (w.side.l1[j] + 0.5 * w.side.l2[j] * w.it.s_u[j]) * w.it.s_u[j];
                }
                if w.side.sl_on[j] {
                    f += (w.side.l1[j] + 0.5 * w.side.l2[j] * w.it.s_l[j]) * w.it.s_l[j];
                }
            }
        }
        f
    }

    /// A copy of the iterate (the solution after a solve) as an owned solution.
    #[cfg(feature = "alloc")]
    pub fn solution(&self) -> QpSolution {
        let mut sol = QpSolution {
            x: self.st.iter().map(|w| w.x().to_vec()).collect(),
            u: self.st[..self.st.len() - 1].iter().map(|w| w.u().to_vec()).collect(),
            pi: self.st[..self.st.len() - 1].iter().map(|w| w.it.pi.to_vec()).collect(),
            ..QpSolution::default()
        };
        for w in self.st.iter() {
            sol.lam_lbx.push(w.lam_lbx().to_vec());
            sol.lam_ubx.push(w.lam_ubx().to_vec());
            sol.lam_lbu.push(w.lam_lbu().to_vec());
            sol.lam_ubu.push(w.lam_ubu().to_vec());
            sol.lam_lg.push(w.lam_lg().to_vec());
            sol.lam_ug.push(w.lam_ug().to_vec());
            sol.sl.push(w.it.s_l.to_vec());
            sol.su.push(w.it.s_u.to_vec());
        }
        sol
    }

    /// Copies the iterate out into an owned solution.
    #[cfg(feature = "alloc")]
    fn write_solution(&self, sol: &mut QpSolution) {
        let nx = self.nx;
        let n = self.st.len() - 1;
        for (k, w) in self.st.iter().enumerate() {
            let nz = w.nz;
            sol.x[k].copy_from_slice(&w.it.z[..nx]);
            if k < n {
                sol.u[k].copy_from_slice(&w.it.z[nx..nz]);
                sol.pi[k].copy_from_slice(w.it.pi);
            }
            sol.lam_lbx[k].copy_from_slice(&w.it.lam_l[..nx]);
            sol.lam_ubx[k].copy_from_slice(&w.it.lam_u[..nx]);
            sol.lam_lbu[k].copy_from_slice(&w.it.lam_l[nx..nz]);
            sol.lam_ubu[k].copy_from_slice(&w.it.lam_u[nx..nz]);
            sol.lam_lg[k].copy_from_slice(&w.it.lam_l[nz..]);
            sol.lam_ug[k].copy_from_slice(&w.it.lam_u[nz..]);
            sol.sl[k].copy_from_slice(w.it.s_l);
            sol.su[k].copy_from_slice(w.it.s_u);
        }
    }

    /// Copies an owned solution in as the iterate (warm start).
    #[cfg(feature = "alloc")]
    fn read_solution(&mut self, sol: &QpSolution) {
        let nx = self.nx;
        let n = self.st.len() - 1;
        for (k, w) in self.st.iter_mut().enumerate() {
            let nz = w.nz;
            w.it.z[..nx].copy_from_slice(&sol.x[k]);
            if k < n {
                w.it.z[nx..nz].copy_from_slice(&sol.u[k]);
                w.it.pi.copy_from_slice(&sol.pi[k]);
            }
            w.it.lam_l[..nx].copy_from_slice(&sol.lam_lbx[k]);
            w.it.lam_u[..nx].copy_from_slice(&sol.lam_ubx[k]);
            w.it.lam_l[nx..nz].copy_from_slice(&sol.lam_lbu[k]);
            w.it.lam_u[nx..nz].copy_from_slice(&sol.lam_ubu[k]);
            w.it.lam_l[nz..].copy_from_slice(&sol.lam_lg[k]);
            w.it.lam_u[nz..].copy_from_slice(&sol.lam_ug[k]);
            w.it.s_l.copy_from_slice(&sol.sl[k]);
            w.it.s_u.copy_from_slice(&sol.su[k]);
        }
    }
}

/// The inequality residuals of a run of `n = v.len()` sides at the row values `v` and the
/// terms the residual pass sums: `r_tu = mu (v - ub [- s_u] + t_u)`,
/// `r_tl = ml (lb [- s_l] - v + t_l)`, the complementarity `mu t_u lam_u + ml t_l lam_l` and
/// the `h^T y` term `-lam_u ub + lam_l lb + 0`. `input` is
/// `[v, s_u, s_l, mu, ml, ub, lb, t_u, t_l, lam_u, lam_l]` (`s_u`, `s_l` unused without
/// `SOFT`), `out` is `[r_tu, r_tl, comp terms, h^T y terms]`. Distinct slice parameters so
/// the loop is vectorised (see [`side_steps`]); each entry's operations are those of the
/// scalar loop.
#[inline(always)]
fn side_residuals<const SOFT: bool>(input: [&[f64]; 11], out: [&mut [f64]; 4]) {
    let [v, s_u, s_l, mu, ml, ub, lb, t_u, t_l, lam_u, lam_l] = input;
    let [r_tu, r_tl, pc, ph] = out;
    side_residuals_k::<SOFT>(v, s_u, s_l, mu, ml, ub, lb, t_u, t_l, lam_u, lam_l, r_tu, r_tl, pc, ph);
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn side_residuals_k<const SOFT: bool>(
    v: &[f64],
    s_u: &[f64],
    s_l: &[f64],
    mu: &[f64],
    ml: &[f64],
    ub: &[f64],
    lb: &[f64],
    t_u: &[f64],
    t_l: &[f64],
    lam_u: &[f64],
    lam_l: &[f64],
    r_tu: &mut [f64],
    r_tl: &mut [f64],
    pc: &mut [f64],
    ph: &mut [f64],
) {
    let n = v.len();
    let (mu, ml, ub, lb, t_u, t_l, lam_u, lam_l) = (&mu[..n], &ml[..n], &ub[..n], &lb[..n], &t_u[..n], &t_l[..n], &lam_u[..n], &lam_l[..n]);
    let (r_tu, r_tl, pc, ph) = (&mut r_tu[..n], &mut r_tl[..n], &mut pc[..n], &mut ph[..n]);
    let (s_u, s_l) = if SOFT { (&s_u[..n], &s_l[..n]) } else { (&[][..], &[][..]) };
    for i in 0..n {
        if SOFT {
            r_tu[i] = mu[i] * (v[i] - ub[i] - s_u[i] + t_u[i]);
            r_tl[i] = ml[i] * (lb[i] - s_l[i] - v[i] + t_l[i]);
        } else {
            r_tu[i] = mu[i] * (v[i] - ub[i] + t_u[i]);
            r_tl[i] = ml[i] * (lb[i] - v[i] + t_l[i]);
        }
        pc[i] = mu[i] * t_u[i] * lam_u[i] + ml[i] * t_l[i] * lam_l[i];
        ph[i] = -lam_u[i] * ub[i] + lam_l[i] * lb[i] + 0.0;
    }
}

/// Slack and multiplier steps of a run of `n = v.len()` sides from the row values `v` of the
/// step: `dt_u = mu (-r_tu - v + ds_u)`, `dt_l = ml (-r_tl + v + ds_l)`,
/// `dlam = (-c - lam dt) inv_t` (`ds = +0` without `SOFT`). `input` is
/// The soft rows' part of [`weights`](QpSolverIn::weights): `1 / s`, the `Q` of each soft side
/// in use and the rows' condensed weights. `on` is `[su_on, sl_on]`, `input`
/// `[s_u, s_l, lam_su, lam_sl, l2, w_u, w_l]` (the weights of the general rows), `out`
/// `[inv_su, inv_sl, big_q_u, big_q_l, w_row]`. Without branches (a side not in use takes the
/// other value of each select; its `Q` is never read) and with distinct slice parameters as
/// in [`side_steps`]; the values are those of the flagged loop.
#[inline(always)]
fn soft_weights(on: [&[bool]; 2], input: [&[f64]; 7], out: [&mut [f64]; 5]) {
    let [su_on, sl_on] = on;
    let [s_u, s_l, lam_su, lam_sl, l2, w_u, w_l] = input;
    let [inv_su, inv_sl, big_q_u, big_q_l, w_row] = out;
    soft_weights_k(su_on, sl_on, s_u, s_l, lam_su, lam_sl, l2, w_u, w_l, inv_su, inv_sl, big_q_u, big_q_l, w_row);
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn soft_weights_k(
    su_on: &[bool],
    sl_on: &[bool],
    s_u: &[f64],
    s_l: &[f64],
    lam_su: &[f64],
    lam_sl: &[f64],
    l2: &[f64],
    w_u: &[f64],
    w_l: &[f64],
    inv_su: &mut [f64],
    inv_sl: &mut [f64],
    big_q_u: &mut [f64],
    big_q_l: &mut [f64],
    w_row: &mut [f64],
) {
    let ng = w_row.len();
    let (su_on, sl_on, s_u, s_l, lam_su, lam_sl, l2) = (&su_on[..ng], &sl_on[..ng], &s_u[..ng], &s_l[..ng], &lam_su[..ng], &lam_sl[..ng], &l2[..ng]);
    let (w_u, w_l, inv_su, inv_sl, big_q_u, big_q_l) = (&w_u[..ng], &w_l[..ng], &mut inv_su[..ng], &mut inv_sl[..ng], &mut big_q_u[..ng], &mut big_q_l[..ng]);
    for j in 0..ng {
        let iu = if su_on[j] { 1.0 / s_u[j] } else { 0.0 };
        let il = if sl_on[j] { 1.0 / s_l[j] } else { 0.0 };
        inv_su[j] = iu;
        inv_sl[j] = il;
        let (wsu, wsl) = (lam_su[j] * iu, lam_sl[j] * il);
        let (qu, ql) = (l2[j] + w_u[j] + wsu, l2[j] + w_l[j] + wsl);
        big_q_u[j] = qu;
        big_q_l[j] = ql;
        let mut wr = 0.0;
        wr += if su_on[j] { w_u[j] * (l2[j] + wsu) / qu } else { w_u[j] };
        wr += if sl_on[j] { w_l[j] * (l2[j] + wsl) / ql } else { w_l[j] };
        w_row[j] = wr;
    }
}

/// `t += alpha dt` on the sides in use, `t = 1` on the others ([`update`](QpSolverIn::update));
/// distinct slice parameters as in [`side_steps`].
#[inline(always)]
fn side_update(alpha: f64, mu: &[f64], ml: &[f64], dt_u: &[f64], dt_l: &[f64], t_u: &mut [f64], t_l: &mut [f64]) {
    let m = t_u.len();
    let (mu, ml, dt_u, dt_l, t_l) = (&mu[..m], &ml[..m], &dt_u[..m], &dt_l[..m], &mut t_l[..m]);
    for i in 0..m {
        t_u[i] = if mu[i] == 0.0 { 1.0 } else { t_u[i] + alpha * dt_u[i] };
        t_l[i] = if ml[i] == 0.0 { 1.0 } else { t_l[i] + alpha * dt_l[i] };
    }
}

/// The barrier weights of the `m` sides ([`weights`](QpSolverIn::weights)): `input` is
/// `[mu, ml, t_u, t_l, lam_u, lam_l]`, `out` is `[inv_tu, inv_tl, w_u, w_l, w_row]`; distinct
/// slice parameters as in [`side_steps`], each entry's operations those of the indexed loop.
#[inline(always)]
fn side_weights(input: [&[f64]; 6], out: [&mut [f64]; 5]) {
    let [mu, ml, t_u, t_l, lam_u, lam_l] = input;
    let [inv_tu, inv_tl, w_u, w_l, w_row] = out;
    side_weights_k(mu, ml, t_u, t_l, lam_u, lam_l, inv_tu, inv_tl, w_u, w_l, w_row);
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn side_weights_k(mu: &[f64], ml: &[f64], t_u: &[f64], t_l: &[f64], lam_u: &[f64], lam_l: &[f64], inv_tu: &mut [f64], inv_tl: &mut [f64], w_u: &mut [f64], w_l: &mut [f64], w_row: &mut [f64]) {
    let m = w_row.len();
    let (mu, ml, t_u, t_l, lam_u, lam_l) = (&mu[..m], &ml[..m], &t_u[..m], &t_l[..m], &lam_u[..m], &lam_l[..m]);
    let (inv_tu, inv_tl, w_u, w_l) = (&mut inv_tu[..m], &mut inv_tl[..m], &mut w_u[..m], &mut w_l[..m]);
    for i in 0..m {
        inv_tu[i] = mu[i] / t_u[i];
        inv_tl[i] = ml[i] / t_l[i];
        w_u[i] = lam_u[i] * inv_tu[i];
        w_l[i] = lam_l[i] * inv_tl[i];
        w_row[i] = w_u[i] + w_l[i];
    }
}

/// The soft-row terms of one side of [`newton_rhs_stage`](QpSolverIn::newton_rhs_stage) for the
/// rows in `on`: `rho = rho' + q` and `q_row += sign (q~ - q)` with
/// `q~ = q - W rho / Q`, written as `(q (l2 + W_s) - W rho') / Q` to avoid cancelling two huge
/// terms when `W >> W_s`. `input` is `[lam, r_t, c, inv_t, w, lam_s, inv_s, r_s, c_s, big_q, l2]`
/// of the side (row-indexed, general rows only); `sign` is 1 for the upper side, -1 for the
/// lower (`q += -x` is `q -= x` exactly).
#[inline(always)]
fn soft_side_rows(on: &[usize], sign: f64, input: [&[f64]; 11], rho: &mut [f64], q_row: &mut [f64]) {
    let [lam, r_t, c, inv_t, w, lam_s, inv_s, r_s, c_s, big_q, l2] = input;
    for &j in on {
        if let (Some(q), Some(rho)) = (q_row.get_mut(j), rho.get_mut(j)) {
            let qs = (lam[j] * r_t[j] - c[j]) * inv_t[j];
            let ws = lam_s[j] * inv_s[j];
            let rho_p = -r_s[j] - c_s[j] * inv_s[j];
            *rho = rho_p + qs;
            let qt = (qs * (l2[j] + ws) - w[j] * rho_p) / big_q[j];
            *q += sign * (qt - qs);
        }
    }
}

/// The complementarity right-hand sides `c` and condensed rows `q` of
/// [`comp_rhs_stage`](QpSolverIn::comp_rhs_stage) for the `m` sides. `input` is
/// `[t_u, t_l, lam_u, lam_l, dt_u, dt_l, dlam_u, dlam_l, mu, ml, r_tu, r_tl, inv_tu, inv_tl]`,
/// `out` is `[c_u, c_l, q_row]`: distinct slice parameters, as in [`side_steps`]; each entry's
/// operations are those of the loop in the stage's fields.
#[inline(always)]
fn comp_rhs_rows<const CORR: bool>(target: f64, input: [&[f64]; 14], out: [&mut [f64]; 3]) {
    let [t_u, t_l, lam_u, lam_l, dt_u, dt_l, dlam_u, dlam_l, mu, ml, r_tu, r_tl, inv_tu, inv_tl] = input;
    let [c_u, c_l, q_row] = out;
    comp_rhs_rows_k::<CORR>(target, t_u, t_l, lam_u, lam_l, dt_u, dt_l, dlam_u, dlam_l, mu, ml, r_tu, r_tl, inv_tu, inv_tl, c_u, c_l, q_row);
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn comp_rhs_rows_k<const CORR: bool>(
    target: f64,
    t_u: &[f64],
    t_l: &[f64],
    lam_u: &[f64],
    lam_l: &[f64],
    dt_u: &[f64],
    dt_l: &[f64],
    dlam_u: &[f64],
    dlam_l: &[f64],
    mu: &[f64],
    ml: &[f64],
    r_tu: &[f64],
    r_tl: &[f64],
    inv_tu: &[f64],
    inv_tl: &[f64],
    c_u: &mut [f64],
    c_l: &mut [f64],
    q_row: &mut [f64],
) {
    let m = q_row.len();
    let (t_u, t_l, lam_u, lam_l, mu, ml) = (&t_u[..m], &t_l[..m], &lam_u[..m], &lam_l[..m], &mu[..m], &ml[..m]);
    let (r_tu, r_tl, inv_tu, inv_tl, c_u, c_l) = (&r_tu[..m], &r_tl[..m], &inv_tu[..m], &inv_tl[..m], &mut c_u[..m], &mut c_l[..m]);
    let (dt_u, dt_l, dlam_u, dlam_l) = if CORR { (&dt_u[..m], &dt_l[..m], &dlam_u[..m], &dlam_l[..m]) } else { (&[][..], &[][..], &[][..], &[][..]) };
    for i in 0..m {
        let (mut cu, mut cl) = (t_u[i] * lam_u[i] - target, t_l[i] * lam_l[i] - target);
        if CORR {
            cu += dt_u[i] * dlam_u[i];
            cl += dt_l[i] * dlam_l[i];
        }
        let (cu, cl) = (mu[i] * cu, ml[i] * cl);
        c_u[i] = cu;
        c_l[i] = cl;
        let qu = (lam_u[i] * r_tu[i] - cu) * inv_tu[i];
        let ql = (lam_l[i] * r_tl[i] - cl) * inv_tl[i];
        q_row[i] = qu - ql;
    }
}

/// `[mu, ml, r_tu, r_tl, c_u, c_l, lam_u, lam_l, inv_tu, inv_tl]`, `out` is
/// `[dt_u, dt_l, dlam_u, dlam_l]`. A function of its own so that every slice is a distinct
/// parameter: the compiler then knows the outputs overlap no input and vectorises the loop
/// (slices read from the stage's struct carry no such guarantee, and the loop stayed scalar);
/// each entry's operations are those of the scalar loop.
#[inline(always)]
fn side_steps<const SOFT: bool>(input: [&[f64]; 10], v: &[f64], ds: [&[f64]; 2], out: [&mut [f64]; 4]) {
    // (`side_steps_k` cuts every slice to `v.len()`)
    let [mu, ml, r_tu, r_tl, c_u, c_l, lam_u, lam_l, inv_tu, inv_tl] = input;
    let [dt_u, dt_l, dlam_u, dlam_l] = out;
    side_steps_k::<SOFT>(mu, ml, r_tu, r_tl, c_u, c_l, lam_u, lam_l, inv_tu, inv_tl, v, ds[0], ds[1], dt_u, dt_l, dlam_u, dlam_l);
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn side_steps_k<const SOFT: bool>(
    mu: &[f64],
    ml: &[f64],
    r_tu: &[f64],
    r_tl: &[f64],
    c_u: &[f64],
    c_l: &[f64],
    lam_u: &[f64],
    lam_l: &[f64],
    inv_tu: &[f64],
    inv_tl: &[f64],
    v: &[f64],
    ds_u: &[f64],
    ds_l: &[f64],
    dt_u: &mut [f64],
    dt_l: &mut [f64],
    dlam_u: &mut [f64],
    dlam_l: &mut [f64],
) {
    let n = v.len();
    let (mu, ml, r_tu, r_tl, c_u, c_l) = (&mu[..n], &ml[..n], &r_tu[..n], &r_tl[..n], &c_u[..n], &c_l[..n]);
    let (lam_u, lam_l, inv_tu, inv_tl) = (&lam_u[..n], &lam_l[..n], &inv_tu[..n], &inv_tl[..n]);
    let (dt_u, dt_l, dlam_u, dlam_l) = (&mut dt_u[..n], &mut dt_l[..n], &mut dlam_u[..n], &mut dlam_l[..n]);
    let (ds_u, ds_l) = if SOFT { (&ds_u[..n], &ds_l[..n]) } else { (&[][..], &[][..]) };
    for i in 0..n {
        let (dsu, dsl) = if SOFT { (ds_u[i], ds_l[i]) } else { (0.0, 0.0) };
        let dtu = mu[i] * (-r_tu[i] - v[i] + dsu);
        let dtl = ml[i] * (-r_tl[i] + v[i] + dsl);
        dt_u[i] = dtu;
        dt_l[i] = dtl;
        dlam_u[i] = (-c_u[i] - lam_u[i] * dtu) * inv_tu[i];
        dlam_l[i] = (-c_l[i] - lam_l[i] * dtl) * inv_tl[i];
    }
}

#[cfg(feature = "alloc")]
fn check_solution_shapes(qp: &OcpQp, sol: &QpSolution) -> Result<(), QpError> {
    let n = qp.horizon();
    let nx = qp.nx;
    let outer = |what: &'static str, expected: usize, got: usize| {
        if expected == got {
            Ok(())
        } else {
            Err(QpError::Dimension { stage: 0, what, expected, got })
        }
    };
    outer("sol.x", n + 1, sol.x.len())?;
    outer("sol.u", n, sol.u.len())?;
    outer("sol.pi", n, sol.pi.len())?;
    for (what, v) in [
        ("sol.lam_lbx", &sol.lam_lbx),
        ("sol.lam_ubx", &sol.lam_ubx),
        ("sol.lam_lbu", &sol.lam_lbu),
        ("sol.lam_ubu", &sol.lam_ubu),
        ("sol.lam_lg", &sol.lam_lg),
        ("sol.lam_ug", &sol.lam_ug),
        ("sol.sl", &sol.sl),
        ("sol.su", &sol.su),
    ] {
        outer(what, n + 1, v.len())?;
    }
    for (k, s) in qp.stages.iter().enumerate() {
        let dim = |what: &'static str, expected: usize, got: usize| {
            if expected == got {
                Ok(())
            } else {
                Err(QpError::Dimension { stage: k, what, expected, got })
            }
        };
        dim("sol.x", nx, sol.x[k].len())?;
        if k < n {
            dim("sol.u", s.nu, sol.u[k].len())?;
            dim("sol.pi", nx, sol.pi[k].len())?;
        }
        dim("sol.lam_lbx", nx, sol.lam_lbx[k].len())?;
        dim("sol.lam_ubx", nx, sol.lam_ubx[k].len())?;
        dim("sol.lam_lbu", s.nu, sol.lam_lbu[k].len())?;
        dim("sol.lam_ubu", s.nu, sol.lam_ubu[k].len())?;
        dim("sol.lam_lg", s.ng, sol.lam_lg[k].len())?;
        dim("sol.lam_ug", s.ng, sol.lam_ug[k].len())?;
        dim("sol.sl", s.ng, sol.sl[k].len())?;
        dim("sol.su", s.ng, sol.su[k].len())?;
    }
    Ok(())
}

#[cfg(all(test, feature = "alloc"))]
mod tests {
    use super::*;

    /// The sized copy is taken on exactly the stages of its sizes: stages 0..N of a solver
    /// shaped (nx, nu, ng), not the terminal stage (no inputs), and none for other sizes.
    #[test]
    fn the_sized_copy_applies_to_the_stages_of_its_sizes() {
        let dims = QpDims { n: 5, nx: 7, nu: 4, ng: 12, ng_e: 3 };
        let solver = QpSolverIn::with_dims(dims, QpSettings::default()).unwrap();
        let n = solver.st.len() - 1;
        for (k, w) in solver.st.iter().enumerate() {
            assert_eq!(is_sized::<7, 4, 12>(w), k < n, "stage {k}");
            assert!(!is_sized::<7, 4, 11>(w) && !is_sized::<7, 3, 12>(w) && !is_sized::<6, 5, 12>(w), "stage {k}");
            assert!(!is_sized::<0, 0, 0>(w), "stage {k}");
        }
        assert_eq!(solver.stage_kernels().sizes(), None);
        let mut solver = solver;
        solver.set_stage_kernels(StageKernels::sized::<7, 4, 12>());
        assert_eq!(solver.stage_kernels().sizes(), Some((7, 4, 12)));
    }

    /// A solver for `qp` with its data loaded and the cold start done, before any iteration:
    /// the first steps of `solve_in_place`, for tests that drive the iteration by hand.
    fn cold_started(qp: &OcpQp) -> QpSolverIn<'static> {
        let mut solver = QpSolverIn::new(qp, QpSettings::default()).unwrap();
        for (s, w) in qp.stages.iter().zip(solver.st.iter_mut()) {
            w.qp.load(s);
        }
        solver.x0.copy_from_slice(&qp.x0);
        solver.load::<0, 0, 0>();
        solver.init_cold();
        solver
    }

    /// The residual vectors of every stage, bit for bit (the dynamics residual included).
    fn residual_bits(solver: &QpSolverIn<'_>) -> std::vec::Vec<u64> {
        let mut out = std::vec::Vec::new();
        for w in solver.st.iter() {
            for v in [&*w.res.r_z, &*w.res.r_tu, &*w.res.r_tl, &*w.res.r_su, &*w.res.r_sl, &*w.lq.rb] {
                out.extend(v.iter().map(|x| x.to_bits()));
            }
        }
        out
    }

    /// A cold start puts the inputs at zero projected onto their boxes (not at the midpoints)
    /// and centres every side: `t lam = COLD_PRODUCT`, with `t` the distance to the bound.
    #[test]
    fn cold_start_is_centred_with_inputs_at_zero_projected_onto_their_boxes() {
        // Two inputs: a box around zero that is not centred on it, and one that excludes zero;
        // a hard row with one finite side, a soft row with two; x0 away from the bounds.
        let mut qp = OcpQp::zeros(2, 2, &[2, 2, 2]);
        let n = qp.horizon();
        for (k, s) in qp.stages.iter_mut().enumerate() {
            let nz = if k < n { 4 } else { 2 };
            s.h = (0..nz * nz).map(|i| if i % (nz + 1) == 0 { 1.0 } else { 0.0 }).collect();
            if k < n {
                s.a = std::vec![1.0, 0.0, 0.1, 1.0];
                s.b = std::vec![0.005, 0.1, 0.0, 0.05];
                s.lbu = std::vec![-1.0, 0.5];
                s.ubu = std::vec![3.0, 2.0];
            }
            s.lbx = std::vec![-5.0, f64::NEG_INFINITY];
            s.ubx = std::vec![5.0, 4.0];
            s.c = std::vec![1.0, 0.5, 0.5, -1.0];
            s.lg = std::vec![f64::NEG_INFINITY, -2.0];
            s.ug = std::vec![0.9, 2.0];
            s.soft = std::vec![None, Some(crate::SoftPenalty { l1: 5.0, l2: 1.0 })];
        }
        qp.x0 = std::vec![1.0, -0.5];
        let solver = cold_started(&qp);
        let mut sides = 0;
        for (k, w) in solver.st.iter().enumerate() {
            if k < n {
                // zero projected onto [-1, 3] and onto [0.5, 2] (the midpoints are 1 and 1.25)
                assert_eq!(&w.it.z[2..4], &[0.0, 0.5], "stage {k}: inputs");
            }
            for i in 0..w.m {
                for (on, t, lam) in [(w.side.mu[i], w.it.t_u[i], w.it.lam_u[i]), (w.side.ml[i], w.it.t_l[i], w.it.lam_l[i])] {
                    if on != 0.0 {
                        assert!(t >= INIT_INTERIOR, "stage {k} side {i}: slack {t} below the floor");
                        assert!((t * lam - COLD_PRODUCT).abs() <= 4.0 * f64::EPSILON, "stage {k} side {i}: product {} not centred", t * lam);
                        sides += 1;
                    } else {
                        assert_eq!(lam, 0.0, "stage {k} side {i}: a masked side has a multiplier");
                    }
                }
            }
        }
        // the slacks of the distant sides are their distances, not the floor: the products
        // are equal although the slacks are not
        assert!(sides > 10);
        let t_far = solver.st[1].it.t_u[0];
        assert!(t_far > 2.0 * INIT_INTERIOR, "x upper bound 5 from x = {}: slack {t_far}", solver.st[1].it.z[0]);
    }

    /// Refinement computes its defect in a buffer of its own and solves on it, so the
    /// residuals of the iterate are still in place afterwards: the corrector guard and the
    /// later refinement passes rely on that instead of recomputing them. Checked on iterations
    /// of a small QP with active bounds, a soft row and a hard row, with a threshold that makes
    /// every pass solve.
    #[test]
    fn refinement_leaves_the_residuals_of_the_iterate_in_place() {
        // Double integrator, N = 4, |u| <= 0.4, a soft and a hard row on the state, x0 = (1, 0).
        let mut qp = OcpQp::zeros(2, 1, &[1, 1, 1, 1, 1]);
        let n = qp.horizon();
        for (k, s) in qp.stages.iter_mut().enumerate() {
            s.h = if k < n { std::vec![1.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.5] } else { std::vec![2.0, 0.0, 0.0, 1.0] };
            s.g[0] = -0.2;
            if k < n {
                s.a = std::vec![1.0, 0.0, 0.1, 1.0];
                s.b = std::vec![0.005, 0.1];
                s.lbu = std::vec![-0.4];
                s.ubu = std::vec![0.4];
            }
            s.c = std::vec![1.0, 0.5];
            s.ug = std::vec![0.9];
            if k % 2 == 1 {
                s.soft = std::vec![Some(crate::SoftPenalty { l1: 5.0, l2: 1.0 })];
            }
        }
        qp.x0 = std::vec![1.0, 0.0];
        let mut solver = cold_started(&qp);
        assert!(solver.ncomp > 0);
        for it in 0..6 {
            let r = solver.residuals::<0, 0, 0>();
            riccati::factor::<_, 0, 0>(&mut solver.st, &mut solver.lq_scratch, None, |w, scr| QpSolverIn::weights_stage::<0, 0, 0>(w, scr)).unwrap();
            solver.newton_step::<0, 0, 0>(Some((0.0, false)));
            solver.newton_step::<0, 0, 0>(Some((0.1 * r.mu, true)));
            let before = residual_bits(&solver);
            let step: std::vec::Vec<u64> = solver.st.iter().flat_map(|w| w.step.z.iter().map(|x| x.to_bits())).collect();
            // A negative threshold: every defect is above it, so the pass solves on it.
            assert!(solver.refine::<0, 0, 0>(-1.0), "iteration {it}: no correction solve");
            let after: std::vec::Vec<u64> = solver.st.iter().flat_map(|w| w.step.z.iter().map(|x| x.to_bits())).collect();
            assert_ne!(step, after, "iteration {it}: the correction changed nothing");
            assert_eq!(residual_bits(&solver), before, "iteration {it}: refinement changed the residuals");
            solver.residuals::<0, 0, 0>();
            assert_eq!(residual_bits(&solver), before, "iteration {it}: the residuals are not the iterate's");
            let alpha = solver.step_length(TAU);
            solver.update::<0, 0, 0>(alpha);
        }
    }
}
