//! Backward Riccati factorisation and forward substitution for the condensed Newton system
//!
//! ```text
//!  min sum_k 0.5 dz_k^T Hc_k dz_k + gc_k^T dz_k   s.t.  dx_{k+1} = [A_k B_k] dz_k + rb_k,  dx_0 = 0
//! ```
//!
//! (`Hc`, `gc` hold the barrier terms condensed in by the interior-point method). With the cost-to-go
//! `0.5 x^T P_k x + p_k^T x`, stage k's block `Hc_k + [A B]^T P_{k+1} [A B]` is split
//! `[Qb Sb^T; Sb Rb]`; `Rb = Lr Lr^T`, `Y = Lr^{-1} Sb` and `P_k = Qb - Y^T Y`.
//! The matrix pass (`factor`) is done once per interior-point iteration; the vector pass
//! (`solve`) twice (Mehrotra predictor and corrector share the factorisation).
//! Cost O(N (nx + nu)^3).

use crate::linalg as la;
use crate::math;
use crate::mem::Arena;

/// The Riccati recursion's own memory for one stage: the part of the condensed system it is
/// given that outlives a sweep (`gc`, `rb`; the condensed Hessian is formed in [`LqScratch`]),
/// its factorisation and the vector pass's results.
#[derive(Debug)]
pub(crate) struct LqStage<'a> {
    pub(crate) nx: usize,
    pub(crate) nu: usize,
    pub(crate) nz: usize,
    /// Condensed gradient (input), nz.
    pub(crate) gc: &'a mut [f64],
    /// Dynamics residual (input), nx (empty at N).
    pub(crate) rb: &'a mut [f64],
    /// Shift added to the input block of the Hessian by the reduced-Hessian regularisation
    /// during the current QP solve (0 when none was needed); the interior-point method adds it
    /// wherever it uses the Hessian, so the QP it solves is the convexified one.
    pub(crate) u_shift: f64,
    lr: &'a mut [f64],
    ym: &'a mut [f64],
    pm: &'a mut [f64],
    /// Cholesky factor of `pm` when it is positive definite (`lp_ok`).
    lp: &'a mut [f64],
    lp_ok: bool,
    pv: &'a mut [f64],
    yv: &'a mut [f64],
}

impl<'a> LqStage<'a> {
    pub(crate) fn new(a: &mut Arena<'a>, nx: usize, nu: usize, terminal: bool) -> Self {
        let nz = nx + nu;
        let nxd = if terminal { 0 } else { nx };
        LqStage {
            nx,
            nu,
            nz,
            gc: a.zeros(nz),
            rb: a.zeros(nxd),
            u_shift: 0.0,
            lr: a.zeros(nu * nu),
            ym: a.zeros(nu * nx),
            pm: a.zeros(nx * nx),
            lp: a.zeros(nx * nx),
            lp_ok: false,
            pv: a.zeros(nx),
            yv: a.zeros(nu),
        }
    }
}

/// What the recursion needs only while it is at one stage: the stage's condensed Hessian, the
/// matrix pass's product and the vector passes' intermediates. Each is written before it is
/// read at a stage and dead once the recursion moves on, so all stages share one copy (sized
/// for the largest stage): it stays in the L1 cache across a sweep, and the solver's block is
/// `N` copies smaller (`(nz^2 + nx nz + nz + nx + nu)` values per stage).
#[derive(Debug)]
pub(crate) struct LqScratch<'a> {
    /// Condensed Hessian of the stage at hand (formed by the caller's `prepare`; the matrix
    /// pass adds the cost-to-go), nz x nz.
    pub(crate) hc: &'a mut [f64],
    /// Scratch of the matrix pass (`nx x nz`; the caller's `prepare` may use it too).
    pub(crate) pab: &'a mut [f64],
    gbar: &'a mut [f64],
    tmp: &'a mut [f64],
    tmpu: &'a mut [f64],
}

impl<'a> LqScratch<'a> {
    /// Scratch for stages of `nx` states and at most `nz_max` states and inputs.
    pub(crate) fn new(a: &mut Arena<'a>, nx: usize, nz_max: usize) -> Self {
        LqScratch { hc: a.zeros(nz_max * nz_max), pab: a.zeros(nx * nz_max), gbar: a.zeros(nz_max), tmp: a.zeros(nx), tmpu: a.zeros(nz_max - nx) }
    }
}

/// How the recursion reaches a stage of its caller: the dynamics `[A B]`, its own memory and
/// where the step `(dz, dpi)` goes. The interior-point method implements it for its stages.
pub(crate) trait LqAccess<'a> {
    /// The Riccati memory of the stage.
    fn lq(&self) -> &LqStage<'a>;
    /// `([A B], Riccati memory, dz, dpi)`.
    fn parts(&mut self) -> (&[f64], &mut LqStage<'a>, &mut [f64], &mut [f64]);
}

/// Relative diagonal shift tried once when a stage's input block fails to factorise.
const FACTOR_SHIFT: f64 = 1e-12;
/// Relative pivot below which the PSD Cholesky of `P` drops a direction (only non-positive
/// pivots: P spans many orders of magnitude, any relative cut would drop real curvature).
const PSD_PIVOT_TOL: f64 = 0.0;

/// Shifts tried per stage by the reduced-Hessian regularisation: `eps, 4 eps, 16 eps, ...`
/// (up to about 1e24 eps).
const MAX_SHIFTS: usize = 40;
/// Growth of the shift between two attempts.
const SHIFT_GROWTH: f64 = 4.0;

/// Matrix pass. `Err(k)` when the input block `Rb` of stage k is not positive definite.
///
/// With `reduced = Some(eps)` (`Regularization::Reduced`) the cost-to-go `P` may be
/// indefinite (it is then used in explicit form), and an input block `Rb` whose Cholesky
/// factorisation fails gets the smallest shift
/// `4^j eps I` that makes it positive definite with pivots above `eps`: only the reduced Hessian
/// is regularised, and only where it is not positive definite (HPIPM / IPOPT inertia
/// correction). The shift is added to the stage's input block of the Hessian for the rest of
/// the QP solve: the QP solved is then the convexified one, so the interior-point iteration
/// converges as on a convex QP. Returns whether any stage was shifted.
///
/// `NX`, `NU` (0: none): stages of exactly these sizes run a copy of the pass compiled for
/// them (every loop bound a constant: unrolled, no bounds checks); the operations and their
/// order are those of the general copy, so the results are bit for bit the same.
///
/// `prepare(stage, scratch)` runs on each stage just before the recursion reaches it (N first,
/// then N-1 .. 0) and forms the stage's condensed Hessian in `scratch.hc`, while the stage is
/// in cache, in the same sweep. A stage the recursion does not reach (it stopped at a failed
/// factorisation) is not prepared.
pub(crate) fn factor<'a, S: LqAccess<'a>, const NX: usize, const NU: usize>(st: &mut [S], scr: &mut LqScratch<'_>, reduced: Option<f64>, mut prepare: impl FnMut(&mut S, &mut LqScratch<'_>)) -> Result<bool, usize> {
    let n = st.len() - 1;
    let mut shifted = false;
    prepare(&mut st[n], scr);
    {
        let (_, s, _, _) = st[n].parts();
        let nx = s.nx;
        s.pm[..nx * nx].copy_from_slice(&scr.hc[..nx * nx]);
        factor_p(s, reduced.is_some());
    }
    for k in (0..n).rev() {
        prepare(&mut st[k], scr);
        let (cur, next) = st.split_at_mut(k + 1);
        let (ab, s, _, _) = cur[k].parts();
        let next = next[0].lq();
        let r = if NX > 0 && NU > 0 && s.nx == NX && s.nu == NU && next.nx == NX {
            factor_stage::<true>(NX, NU, k, ab, s, next, scr, reduced)
        } else {
            factor_stage::<false>(s.nx, s.nu, k, ab, s, next, scr, reduced)
        };
        if r.map_err(|_| k)? {
            shifted = true;
        }
    }
    Ok(shifted)
}

/// One stage of the matrix pass; `FIXED`: `nx`, `nu` are the constants of a sized copy (both
/// positive), whose kernels are inlined with them.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn factor_stage<const FIXED: bool>(nx: usize, nu: usize, k: usize, ab: &[f64], s: &mut LqStage<'_>, next: &LqStage<'_>, scr: &mut LqScratch<'_>, reduced: Option<f64>) -> Result<bool, ()> {
    let nz = nx + nu;
    let mut shifted = false;
    let (ab, hc, pab) = (&ab[..nx * nz], &mut scr.hc[..nz * nz], &mut scr.pab[..nx * nz]);
    if next.lp_ok {
        // Square-root form: with P = Lp Lp^T, M = Lp^T [A B] and Hc += M^T M, a Gram
        // matrix, so the added curvature stays PSD in floating point even when the barrier
        // weights make P huge (the explicit product loses definiteness there).
        let lp = &next.lp[..nx * nx];
        if FIXED {
            la::gemm_tn_k(nx, nz, nx, 1.0, lp, ab, 0.0, pab);
            la::syrk_tn_k(nz, nx, 1.0, pab, hc);
        } else {
            la::gemm_tn(nx, nz, nx, 1.0, lp, ab, 0.0, pab);
            la::syrk_tn(nz, nx, 1.0, pab, hc);
        }
    } else {
        // P is only semidefinite: pab = P [A B];  Hc += [A B]^T pab.
        let pm = &next.pm[..nx * nx];
        if FIXED {
            la::gemm_nn_k(nx, nz, nx, 1.0, pm, ab, 0.0, pab);
            la::gemm_tn_sym_k(nz, nx, ab, pab, hc);
        } else {
            la::gemm_nn(nx, nz, nx, 1.0, pm, ab, 0.0, pab);
            la::gemm_tn_sym(nz, nx, ab, pab, hc);
        }
    }
    copy_block(&scr.hc[..nz * nz], nz, nx, nx, nu, nu, s.lr);
    let chol = |n: usize, a: &mut [f64]| if FIXED { la::cholesky_k(n, &mut a[..n * n]) } else { la::cholesky(n, a) };
    if let Some(eps) = reduced {
        if factor_shifted::<FIXED>(nu, s, scr.hc, eps)? {
            shifted = true;
        }
    } else if chol(nu, s.lr).is_err() {
        // Rounding in huge barrier weights can cost definiteness of a block that is PD in
        // exact arithmetic: retry once with a tiny relative shift (iterative refinement
        // in the IPM removes the perturbation from the step).
        let mut dmax: f64 = 1.0;
        for i in 0..nu {
            dmax = dmax.max(la::abs(scr.hc[(nx + i) + (nx + i) * nz]));
        }
        for j in 0..nu {
            for i in 0..nu {
                s.lr[i + j * nu] = scr.hc[(nx + i) + (nx + j) * nz];
            }
            s.lr[j + j * nu] += FACTOR_SHIFT * dmax;
        }
        la::cholesky(nu, s.lr).map_err(|_| ())?;
    }
    copy_block(&scr.hc[..nz * nz], nz, nx, 0, nu, nx, s.ym);
    if FIXED {
        la::trsm_lln_k(nu, nx, &s.lr[..nu * nu], &mut s.ym[..nu * nx]);
    } else {
        la::trsm_lln(nu, nx, s.lr, s.ym);
    }
    if k > 0 {
        copy_block(&scr.hc[..nz * nz], nz, 0, 0, nx, nx, s.pm);
        if FIXED {
            la::syrk_tn_k(nx, nu, -1.0, &s.ym[..nu * nx], &mut s.pm[..nx * nx]);
        } else {
            la::syrk_tn(nx, nu, -1.0, s.ym, s.pm);
        }
        factor_p_k::<FIXED>(s, nx, reduced.is_some());
    }
    Ok(shifted)
}

/// Copies the `r x c` block of the column-major `src` (leading dimension `ld`) starting at
/// row `r0`, column `c0` into `dst` (`r x c`, column-major).
#[inline]
fn copy_block(src: &[f64], ld: usize, r0: usize, c0: usize, r: usize, c: usize, dst: &mut [f64]) {
    if r == 0 {
        return;
    }
    for (d, s) in dst[..r * c].chunks_exact_mut(r).zip(src[c0 * ld..].chunks(ld)) {
        d.copy_from_slice(&s[r0..r0 + r]);
    }
}

/// Cholesky of the input block copied into `lr`, shifted by the smallest `eps 4^j` that makes
/// it positive definite with pivots `d_i >= eps`; `Ok(true)` if a shift was needed, `Err` if
/// none of them works (non-finite data). `FIXED`: `nu` is a sized copy's constant.
#[inline(always)]
fn factor_shifted<const FIXED: bool>(nu: usize, s: &mut LqStage<'_>, hc: &mut [f64], eps: f64) -> Result<bool, ()> {
    // pivots of the factor are sqrt(d_i)
    let pivot_floor = math::sqrt(eps);
    let good = |lr: &[f64]| (0..nu).all(|i| lr[i + i * nu] >= pivot_floor);
    let first = if FIXED { la::cholesky_k(nu, &mut s.lr[..nu * nu]) } else { la::cholesky(nu, s.lr) };
    if first.is_ok() && good(s.lr) {
        return Ok(false);
    }
    factor_shifted_retry(s, hc, eps, pivot_floor)
}

/// The shifted attempts of [`factor_shifted`] (rare: kept out of line).
#[inline(never)]
fn factor_shifted_retry(s: &mut LqStage<'_>, hc: &mut [f64], eps: f64, pivot_floor: f64) -> Result<bool, ()> {
    let (nx, nu, nz) = (s.nx, s.nu, s.nz);
    let good = |lr: &[f64]| (0..nu).all(|i| lr[i + i * nu] >= pivot_floor);
    let mut shift = eps;
    for _ in 0..MAX_SHIFTS {
        for j in 0..nu {
            for i in 0..nu {
                s.lr[i + j * nu] = hc[(nx + i) + (nx + j) * nz];
            }
            s.lr[j + j * nu] += shift;
        }
        if la::cholesky(nu, s.lr).is_ok() && good(s.lr) {
            // the shift becomes part of this QP's Hessian (for the rest of the solve), so the
            // QP solved is convex and residuals, refinement and factorisation agree
            for i in 0..nu {
                hc[(nx + i) + (nx + i) * nz] += shift;
            }
            s.u_shift += shift;
            return Ok(true);
        }
        shift *= SHIFT_GROWTH;
    }
    Err(())
}

/// Cholesky factor of the cost-to-go `P` into `lp` (PSD variant: rounding-level pivots are
/// dropped); `lp_ok = false` when `P` has non-finite entries or, if `P` may be indefinite
/// (`indefinite_ok`), when any pivot was dropped: the square-root form would then silently
/// replace `P` by a semidefinite part of it.
///
/// With `indefinite_ok` any dropped pivot means `lp_ok = false` (and `lp` unused), so the
/// factorisation stops at the first pivot that is not positive and finite: a diagonal entry
/// of `P` that is not in `(0, inf)` fails it at once (a pivot is its diagonal entry minus
/// squares, never larger in floating point), else the strict Cholesky, whose column
/// operations are those of the PSD one while no pivot is dropped, so an accepted `lp` is
/// bit for bit the PSD factor (its strict upper triangle zeroed as there).
fn factor_p(s: &mut LqStage<'_>, indefinite_ok: bool) {
    let nx = s.nx;
    factor_p_k::<false>(s, nx, indefinite_ok);
}

/// [`factor_p`] for a stage of `nx` states (`FIXED`: a sized copy's constant).
#[inline(always)]
fn factor_p_k<const FIXED: bool>(s: &mut LqStage<'_>, nx: usize, indefinite_ok: bool) {
    let (pm, lp) = (&s.pm[..nx * nx], &mut s.lp[..nx * nx]);
    if indefinite_ok {
        if !(0..nx).all(|i| {
            let d = pm[i + i * nx];
            d > 0.0 && d.is_finite()
        }) {
            s.lp_ok = false;
            return;
        }
        lp.copy_from_slice(pm);
        let chol = if FIXED { la::cholesky_k(nx, lp) } else { la::cholesky(nx, lp) };
        if chol.is_err() {
            s.lp_ok = false;
            return;
        }
        for j in 1..nx {
            lp[j * nx..j * nx + j].iter_mut().for_each(|v| *v = 0.0);
        }
        s.lp_ok = lp.iter().all(|v| v.is_finite());
        return;
    }
    lp.copy_from_slice(pm);
    if FIXED {
        la::cholesky_psd_k(nx, lp, PSD_PIVOT_TOL);
    } else {
        la::cholesky_psd(nx, lp, PSD_PIVOT_TOL);
    }
    s.lp_ok = lp.iter().all(|v| v.is_finite());
}

/// Vector pass and forward substitution: from `gc` and `rb` writes `dz` and `dpi`
/// (`NX`, `NU`: sized copies as in [`factor`]).
///
/// `prepare(stage)` runs on each stage just before the backward pass reaches it (N first,
/// then N-1 .. 0) and `finish(stage)` just after the forward pass has its `dz` (0 .. N): a
/// caller forms a stage's `gc` and recovers the stage's eliminated step components there, in
/// the recursion's sweeps, while the stage is in cache.
pub(crate) fn solve<'a, S: LqAccess<'a>, const NX: usize, const NU: usize>(st: &mut [S], scr: &mut LqScratch<'_>, mut prepare: impl FnMut(&mut S), mut finish: impl FnMut(&mut S)) {
    let n = st.len() - 1;
    prepare(&mut st[n]);
    {
        let (_, s, _, _) = st[n].parts();
        let nx = s.nx;
        s.pv[..nx].copy_from_slice(&s.gc[..nx]);
    }
    let sized = |s: &LqStage<'_>| NX > 0 && NU > 0 && s.nx == NX && s.nu == NU;
    for k in (0..n).rev() {
        prepare(&mut st[k]);
        let (cur, next) = st.split_at_mut(k + 1);
        let (ab, s, _, _) = cur[k].parts();
        let nxt = next[0].lq();
        if sized(s) && nxt.nx == NX {
            backward_stage::<true>(NX, NU, k, ab, s, nxt, scr);
        } else {
            backward_stage::<false>(s.nx, s.nu, k, ab, s, nxt, scr);
        }
    }
    // Forward: dx_0 = 0 (x_0 is fixed); du = -Lr^{-T} (Y dx + y); dx+ = [A B] dz + rb.
    {
        let (_, s, dz, _) = st[0].parts();
        dz[..s.nx].iter_mut().for_each(|v| *v = 0.0);
    }
    for k in 0..n {
        let (cur, next) = st.split_at_mut(k + 1);
        let (ab, s, dz, dpi) = cur[k].parts();
        let (_, nxt, dz_next, _) = next[0].parts();
        if sized(s) && nxt.nx == NX {
            forward_stage::<true>(NX, NU, ab, s, nxt, scr, dz, dz_next, dpi);
        } else {
            forward_stage::<false>(s.nx, s.nu, ab, s, nxt, scr, dz, dz_next, dpi);
        }
        // dz_k is complete: its x part came from stage k - 1, its u part from this one.
        finish(&mut st[k]);
    }
    finish(&mut st[n]);
}

/// Stage k of the backward vector pass (`FIXED`: `nx`, `nu` are a sized copy's constants).
#[inline(always)]
fn backward_stage<const FIXED: bool>(nx: usize, nu: usize, k: usize, ab: &[f64], s: &mut LqStage<'_>, nxt: &LqStage<'_>, scr: &mut LqScratch<'_>) {
    let nz = nx + nu;
    let (tmp, gbar) = (&mut *scr.tmp, &mut *scr.gbar);
    // tmp = P_{k+1} rb_k + p_{k+1};  gbar = gc + [A B]^T tmp.
    // (the `_from` kernels: a copy of the base vector, then `y += ...`, in one pass)
    if FIXED {
        la::gemv_n_from_k(nx, nx, 1.0, &nxt.pm[..nx * nx], &s.rb[..nx], &nxt.pv[..nx], &mut tmp[..nx]);
        la::gemv_t_into(nx, nz, 1.0, &ab[..nx * nz], &tmp[..nx], 1.0, &s.gc[..nz], &mut gbar[..nz]);
    } else {
        la::gemv_n_from(nx, nx, 1.0, nxt.pm, s.rb, &nxt.pv[..nx], &mut tmp[..nx]);
        la::gemv_t_from(nx, nz, 1.0, ab, &tmp[..nx], &s.gc[..nz], &mut gbar[..nz]);
    }
    s.yv[..nu].copy_from_slice(&gbar[nx..nz]);
    if FIXED {
        la::trsv_ln_k(nu, &s.lr[..nu * nu], &mut s.yv[..nu]);
    } else {
        la::trsv_ln(nu, s.lr, s.yv);
    }
    if k > 0 {
        if FIXED {
            la::gemv_t_into(nu, nx, -1.0, &s.ym[..nu * nx], &s.yv[..nu], 1.0, &gbar[..nx], &mut s.pv[..nx]);
        } else {
            la::gemv_t_from(nu, nx, -1.0, s.ym, s.yv, &gbar[..nx], s.pv);
        }
    }
}

/// Stage k of the forward substitution (`FIXED` as in [`backward_stage`]).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn forward_stage<const FIXED: bool>(nx: usize, nu: usize, ab: &[f64], s: &mut LqStage<'_>, nxt: &LqStage<'_>, scr: &mut LqScratch<'_>, dz: &mut [f64], dz_next: &mut [f64], dpi: &mut [f64]) {
    let nz = nx + nu;
    let tmpu = &mut scr.tmpu[..nu];
    if FIXED {
        la::gemv_n_from_k(nu, nx, 1.0, &s.ym[..nu * nx], &dz[..nx], &s.yv[..nu], tmpu);
        la::trsv_lt_k(nu, &s.lr[..nu * nu], tmpu);
    } else {
        la::gemv_n_from(nu, nx, 1.0, s.ym, &dz[..nx], &s.yv[..nu], tmpu);
        la::trsv_lt(nu, s.lr, tmpu);
    }
    for i in 0..nu {
        dz[nx + i] = -tmpu[i];
    }
    // dx_{k+1} = [A B] dz + rb;  dpi_k = P_{k+1} dx_{k+1} + p_{k+1}  (stationarity in x_{k+1}).
    if FIXED {
        la::gemv_n_from_k(nx, nz, 1.0, &ab[..nx * nz], &dz[..nz], &s.rb[..nx], &mut dz_next[..nx]);
        la::gemv_n_from_k(nx, nx, 1.0, &nxt.pm[..nx * nx], &dz_next[..nx], &nxt.pv[..nx], &mut dpi[..nx]);
    } else {
        la::gemv_n_from(nx, nz, 1.0, ab, dz, &s.rb[..nx], &mut dz_next[..nx]);
        la::gemv_n_from(nx, nx, 1.0, nxt.pm, &dz_next[..nx], &nxt.pv[..nx], dpi);
    }
}
