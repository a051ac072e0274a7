//! Step acceptance: full step, backtracking on the l1 exact-penalty merit function
//! `phi(w) + rho theta(w)` with `phi = f + P_soft` (cost plus soft-constraint penalties) and
//! `theta = |x_0 - x̂_0|_1 + sum_k |F_k - x_{k+1}|_1 + hard violations` (Nocedal & Wright,
//! sec. 18.3) with an Armijo condition on its directional derivative, or a filter line
//! search on the pair (theta, phi) (Waechter & Biegler 2006). Both try second-order
//! corrections when the full step is rejected although it did not reduce theta
//! ([`SocSettings`](super::SocSettings)): the QP is re-solved with its constraint constants
//! shifted by the linearisation error at the trial point (IPOPT's `c_soc`), the search
//! direction and its multipliers kept aside (`SqpWorkspace::dx`, `du`, `mult_step`) so that a
//! rejected correction leaves the backtracking on the original step.
//!
//! Soft rows are inside `phi` exactly (their l1 term is itself an exact penalty), so only the
//! multipliers of hard constraints set the merit weight `rho`: counting the soft-row
//! multipliers (up to l1 = 1e3 on the planner) would stiffen the merit by orders of magnitude
//! and make it reject good steps for tiny dynamics defects (Maratos).
// index loops mirror the matrix formulas (column-major) more plainly than iterators
#![allow(clippy::needless_range_loop)]

use super::eval::{row_terms, soft_penalty};
use super::settings::{FilterSettings, LineSearchSettings, PenaltyUpdate, MAX_FILTER_ENTRIES, MAX_MERIT_MEMORY};
use crate::qp::{QpSettings, QpStatus};
use super::workspace::SqpWorkspace;
use super::{OcpProblemIn, SqpError};
use crate::kernel::OcpKernels;

/// Merit values of the last accepted iterates, for the non-monotone rule.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct MeritHistory {
    values: [f64; MAX_MERIT_MEMORY],
    len: usize,
    next: usize,
}

impl MeritHistory {
    pub(crate) fn clear(&mut self) {
        self.len = 0;
        self.next = 0;
    }
    fn push(&mut self, v: f64, memory: usize) {
        self.values[self.next] = v;
        self.next = (self.next + 1) % memory;
        self.len = (self.len + 1).min(memory);
    }
    fn max(&self) -> f64 {
        self.values[..self.len].iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v))
    }
}

/// Result of a line search, with the number of trial points evaluated.
pub(crate) enum LineSearch {
    /// Step length taken.
    Accepted(f64, usize),
    /// No step length down to `min_step` gave sufficient decrease.
    Failed(usize),
}

/// Takes the step `alpha` along the QP solution into the iterate and the multipliers.
pub(crate) fn apply_step(ws: &mut SqpWorkspace<'_>, alpha: f64) {
    let lay = ws.lay;
    for k in 0..=lay.n {
        let xr = lay.x(k);
        for (x, d) in ws.x[xr].iter_mut().zip(ws.qp_solver.st[k].x()) {
            *x += alpha * d;
        }
        if k < lay.n {
            for (u, d) in ws.u[lay.u(k)].iter_mut().zip(ws.qp_solver.st[k].u()) {
                *u += alpha * d;
            }
        }
    }
    ws.mult.blend_from_qp(&ws.qp_solver, alpha);
}

/// Largest |multiplier| of the hard constraints in the QP solution (the exact-penalty
/// threshold of `theta`); soft rows are excluded, they are penalised inside `phi`.
fn max_hard_multiplier(prob: &OcpProblemIn<'_>, ws: &SqpWorkspace<'_>) -> f64 {
    let max_abs = |m: f64, v: &[f64]| v.iter().fold(m, |m, a| m.max(a.abs()));
    let mut m = 0.0_f64;
    for (k, st) in ws.qp_solver.st.iter().enumerate() {
        m = max_abs(max_abs(max_abs(m, st.it.pi), st.lam_lbu()), st.lam_ubu());
        // x_0 is fixed: the QP ignores its bounds, so stage 0 of lam_lbx / lam_ubx is skipped
        if k > 0 {
            m = max_abs(max_abs(m, st.lam_lbx()), st.lam_ubx());
        }
        for (i, (l, u)) in st.lam_lg().iter().zip(st.lam_ug()).enumerate() {
            if prob.soft_at(k, i).is_none() {
                m = m.max(l.abs()).max(u.abs());
            }
        }
    }
    m
}

/// `(phi, theta)` at `(ws.x_trial, ws.u_trial)`; `+inf` if any value is non-finite there.
fn trial_values<K: OcpKernels>(kern: &mut K, prob: &OcpProblemIn<'_>, ws: &mut SqpWorkspace<'_>) -> Result<(f64, f64), SqpError> {
    let lay = ws.lay;
    let (nx, n) = (lay.nx, lay.n);
    let mut f = 0.0;
    let mut viol = 0.0;
    for i in 0..nx {
        viol += (prob.x0[i] - ws.x_trial[i]).abs();
    }
    for k in 0..=n {
        let xk = &ws.x_trial[lay.x(k)];
        let pk = &prob.params[lay.p(k)];
        let hr = lay.h(k);
        let h = &mut ws.h_trial[..hr.len()];
        if k < n {
            let uk = &ws.u_trial[lay.u(k)];
            kern.dynamics(xk, uk, pk, &mut ws.xnext, None)
                .map_err(|error| SqpError::Kernel { kernel: "dynamics", stage: k, error })?;
            let x1 = &ws.x_trial[lay.x(k + 1)];
            for i in 0..nx {
                let d = ws.xnext[i] - x1[i];
                ws.defect_trial[k * nx + i] = d;
                viol += d.abs();
            }
            f += kern.stage_cost(xk, uk, pk, None).map_err(|error| SqpError::Kernel { kernel: "stage_cost", stage: k, error })?;
            if lay.nh > 0 {
                kern.stage_constraints(xk, uk, pk, h, None)
                    .map_err(|error| SqpError::Kernel { kernel: "stage_constraints", stage: k, error })?;
            }
            let (lbu, ubu) = prob.input_bounds(k);
            for i in 0..lay.nu {
                viol += (lbu[i] - uk[i]).max(0.0) + (uk[i] - ubu[i]).max(0.0);
            }
        } else {
            f += kern.terminal_cost(xk, pk, None).map_err(|error| SqpError::Kernel { kernel: "terminal_cost", stage: k, error })?;
            if lay.nh_e > 0 {
                kern.terminal_constraints(xk, pk, h, None)
                    .map_err(|error| SqpError::Kernel { kernel: "terminal_constraints", stage: k, error })?;
            }
        }
        if k > 0 {
            let (lbx, ubx) = prob.state_bounds(k);
            for i in 0..nx {
                viol += (lbx[i] - xk[i]).max(0.0) + (xk[i] - ubx[i]).max(0.0);
            }
        }
        let (lh, uh) = prob.constraint_bounds(k);
        for i in 0..h.len() {
            let (p, v) = row_terms(h[i], lh[i], uh[i], prob.soft_at(k, i));
            f += p;
            viol += v;
        }
        ws.h_at_trial[hr].copy_from_slice(h);
    }
    let fin = |v: f64| if v.is_finite() { v } else { f64::INFINITY };
    Ok((fin(f), fin(viol)))
}

/// Writes `w + alpha d` into the trial buffers (`d`: the direction `ws.dx`, `ws.du`).
fn fill_trial(ws: &mut SqpWorkspace<'_>, alpha: f64) {
    for ((t, x), d) in ws.x_trial.iter_mut().zip(ws.x.iter()).zip(ws.dx.iter()) {
        *t = x + alpha * d;
    }
    for ((t, u), d) in ws.u_trial.iter_mut().zip(ws.u.iter()).zip(ws.du.iter()) {
        *t = u + alpha * d;
    }
}

/// Writes `w + d` into the trial buffers, `d` the step in the QP solver (a correction).
fn fill_trial_from_qp(ws: &mut SqpWorkspace<'_>) {
    let lay = ws.lay;
    for k in 0..=lay.n {
        let xr = lay.x(k);
        for ((t, x), d) in ws.x_trial[xr.clone()].iter_mut().zip(&ws.x[xr]).zip(ws.qp_solver.st[k].x()) {
            *t = x + d;
        }
        if k < lay.n {
            let ur = lay.u(k);
            for ((t, u), d) in ws.u_trial[ur.clone()].iter_mut().zip(&ws.u[ur]).zip(ws.qp_solver.st[k].u()) {
                *t = u + d;
            }
        }
    }
}

/// Makes the trial point the iterate and blends the multipliers of the direction.
fn accept_trial(ws: &mut SqpWorkspace<'_>, alpha: f64) {
    core::mem::swap(&mut ws.x, &mut ws.x_trial);
    core::mem::swap(&mut ws.u, &mut ws.u_trial);
    ws.mult.blend_from(&ws.mult_step, alpha);
}

/// Makes the trial point of an accepted correction the iterate, with its QP's multipliers.
fn accept_correction(ws: &mut SqpWorkspace<'_>) {
    core::mem::swap(&mut ws.x, &mut ws.x_trial);
    core::mem::swap(&mut ws.u, &mut ws.u_trial);
    ws.mult.blend_from_qp(&ws.qp_solver, 1.0);
}

/// The second-order corrections one line search may try.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Soc {
    /// Most corrections (0: none).
    pub max: usize,
    /// Required violation reduction from one correction to the next.
    pub kappa: f64,
    /// QP settings of the corrections (those the step's QP was solved with).
    pub qp: QpSettings,
    /// QP settings to leave in the solver afterwards.
    pub restore: QpSettings,
    /// Warm-start each correction's QP like the SQP's QPs (zero step, NLP multipliers).
    pub warm_start: bool,
    /// Interior-point iterations the corrections may spend together (the work budget's
    /// share); `None`: no limit.
    pub cap: Option<usize>,
    /// A correction is started only if at least this many interior-point iterations are left.
    pub min_qp_iterations: usize,
}

/// What the corrections of one line search did.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct SocStats {
    /// Corrections solved (QP solves).
    pub corrections: usize,
    /// Their interior-point iterations.
    pub qp_iterations: usize,
    /// A corrected step was accepted.
    pub accepted: bool,
}

/// Shifts the constraint constants of the QP by the linearisation error at the trial point
/// `w + d` (`d` the QP solver's current solution): the dynamics constants by the defects
/// `F(x_k + dx_k, u_k + du_k) - (x_{k+1} + dx_{k+1})` (zero for the linearisation), the
/// constant of h by `h(w + d) - (h + C dx + D du)`.
fn shift_constants(prob: &OcpProblemIn<'_>, ws: &mut SqpWorkspace<'_>) {
    let lay = ws.lay;
    let (nx, n) = (lay.nx, lay.n);
    for k in 0..n {
        for (b, e) in ws.qp_solver.st[k].qp.bvec.iter_mut().zip(&ws.defect_trial[lay.x(k)]) {
            *b += e;
        }
    }
    for k in 0..=n {
        let hr = lay.h(k);
        if hr.is_empty() {
            continue;
        }
        let w = &ws.qp_solver.st[k];
        let st = &w.qp;
        let dx = w.x();
        let du: &[f64] = if k < n { w.u() } else { &[] };
        for i in 0..st.ng {
            let r = hr.start + i;
            let mut lin = ws.h[r] + ws.soc_shift[r];
            for j in 0..nx {
                lin += st.c()[i + j * st.ng] * dx[j];
            }
            for j in 0..du.len() {
                lin += st.d()[i + j * st.ng] * du[j];
            }
            ws.soc_shift[r] += ws.h_at_trial[r] - lin;
        }
        let (lh, uh) = prob.constraint_bounds(k);
        let st = &mut ws.qp_solver.st[k].qp;
        for i in 0..st.ng {
            let c = ws.h[hr.start + i] + ws.soc_shift[hr.start + i];
            st.lg[i] = lh[i] - c;
            st.ug[i] = uh[i] - c;
        }
    }
}

/// Puts the QP's constraint constants back to the linearisation's (as `linearize` wrote them).
fn restore_constants(prob: &OcpProblemIn<'_>, ws: &mut SqpWorkspace<'_>) {
    let lay = ws.lay;
    for k in 0..=lay.n {
        let st = &mut ws.qp_solver.st[k].qp;
        if k < lay.n {
            st.bvec.copy_from_slice(&ws.bvec_save[lay.x(k)]);
        }
        let (lh, uh) = prob.constraint_bounds(k);
        let hk = &ws.h[lay.h(k)];
        for i in 0..st.ng {
            st.lg[i] = lh[i] - hk[i];
            st.ug[i] = uh[i] - hk[i];
        }
    }
}

/// Second-order corrections after a rejected full step whose trial point (in the trial
/// buffers, violation `theta_trial`) did not reduce the violation: up to `soc.max` times,
/// shift the constraint constants by the linearisation error at the last trial point, solve
/// the QP again and test the corrected full step with `accept(phi, theta)`. On acceptance the
/// corrected point is the iterate (`true`); otherwise the iterate and the direction are
/// untouched. The QP's data and settings are restored either way; `trials` counts the
/// trial points evaluated.
#[allow(clippy::too_many_arguments)]
fn second_order_corrections<K: OcpKernels>(
    kern: &mut K,
    prob: &OcpProblemIn<'_>,
    ws: &mut SqpWorkspace<'_>,
    soc: &Soc,
    stats: &mut SocStats,
    trials: &mut usize,
    theta_trial: f64,
    mut accept: impl FnMut(f64, f64) -> bool,
) -> Result<bool, SqpError> {
    let lay = ws.lay;
    for k in 0..lay.n {
        ws.bvec_save[lay.x(k)].copy_from_slice(ws.qp_solver.st[k].qp.bvec);
    }
    ws.soc_shift.fill(0.0);
    let mut theta_prev = theta_trial;
    let mut outcome = Ok(false);
    for _ in 0..soc.max {
        let left = soc.cap.map(|c| c.saturating_sub(stats.qp_iterations));
        if left.is_some_and(|l| l < soc.min_qp_iterations) {
            break;
        }
        shift_constants(prob, ws);
        let mut s = soc.qp;
        if let Some(l) = left {
            s.max_iter = s.max_iter.min(l);
        }
        if let Err(e) = ws.qp_solver.set_settings(s) {
            outcome = Err(e.into());
            break;
        }
        if soc.warm_start {
            ws.load_qp_warm_start();
        }
        let rep = match ws.qp_solver.solve_in_place() {
            Ok(r) => r,
            Err(e) => {
                outcome = Err(e.into());
                break;
            }
        };
        stats.corrections += 1;
        stats.qp_iterations += rep.iterations;
        let finite = ws.qp_solver.st.iter().all(|w| w.x().iter().chain(w.u()).all(|a| a.is_finite()));
        if rep.status != QpStatus::Solved || !finite {
            break;
        }
        *trials += 1;
        fill_trial_from_qp(ws);
        let (phi, theta) = match trial_values(kern, prob, ws) {
            Ok(v) => v,
            Err(e) => {
                outcome = Err(e);
                break;
            }
        };
        if accept(phi, theta) {
            accept_correction(ws);
            outcome = Ok(true);
            break;
        }
        if !(theta <= soc.kappa * theta_prev) {
            break;
        }
        theta_prev = theta;
    }
    restore_constants(prob, ws);
    let restored = ws.qp_solver.set_settings(soc.restore);
    let accepted = outcome?;
    restored?;
    stats.accepted = accepted;
    Ok(accepted)
}

/// Upper bound of the directional derivative of `phi = f + P_soft` along the QP step:
/// `g^T d + P_soft(h + J d) - P_soft(h)` (the soft penalty is convex, so its difference
/// quotient over the unit step bounds its directional derivative from above). The merit's
/// derivative adds `-rho theta`: the linearised hard constraints hold at the QP solution.
fn objective_derivative(prob: &OcpProblemIn<'_>, ws: &SqpWorkspace<'_>) -> f64 {
    let lay = ws.lay;
    let (nx, n) = (lay.nx, lay.n);
    let mut dd = -ws.soft_pen;
    for k in 0..=n {
        let w = &ws.qp_solver.st[k];
        let st = &w.qp;
        let dx = w.x();
        let du: &[f64] = if k < n { w.u() } else { &[] };
        for i in 0..nx {
            dd += st.g[i] * dx[i];
        }
        for i in 0..du.len() {
            dd += st.g[nx + i] * du[i];
        }
        let hk = &ws.h[lay.h(k)];
        let (lh, uh) = prob.constraint_bounds(k);
        for i in 0..st.ng {
            if let Some(p) = prob.soft_at(k, i) {
                let mut hl = hk[i];
                for j in 0..nx {
                    hl += st.c()[i + j * st.ng] * dx[j];
                }
                for j in 0..du.len() {
                    hl += st.d()[i + j * st.ng] * du[j];
                }
                dd += soft_penalty(p, (hl - uh[i]).max(0.0)) + soft_penalty(p, (lh[i] - hl).max(0.0));
            }
        }
    }
    dd
}

/// `d^T H d` of the QP step with the QP's Hessian (as assembled, before regularisation).
fn step_curvature(ws: &SqpWorkspace<'_>) -> f64 {
    let lay = ws.lay;
    let mut s = 0.0;
    for k in 0..=lay.n {
        let w = &ws.qp_solver.st[k];
        let nz = w.qp.nz;
        let dz = |i: usize| if i < lay.nx { ws.dx[k * lay.nx + i] } else { ws.du[k * lay.nu + i - lay.nx] };
        for j in 0..nz {
            let dj = dz(j);
            for i in 0..nz {
                s += dz(i) * w.qp.h[i + j * nz] * dj;
            }
        }
    }
    s
}

/// Backtracking line search on the l1 merit; updates `rho` (non-decreasing), and on
/// success the iterate and the multipliers.
#[allow(clippy::too_many_arguments)]
pub(crate) fn merit_line_search<K: OcpKernels>(
    kern: &mut K,
    prob: &OcpProblemIn<'_>,
    ws: &mut SqpWorkspace<'_>,
    ls: &LineSearchSettings,
    rho: &mut f64,
    history: &mut MeritHistory,
    soc: &Soc,
    soc_stats: &mut SocStats,
) -> Result<LineSearch, SqpError> {
    ws.load_step();
    let rho_needed = match ls.penalty_update {
        PenaltyUpdate::Multipliers => ls.penalty_margin * max_hard_multiplier(prob, ws),
        PenaltyUpdate::Model => {
            let theta = ws.viol_l1;
            if theta > 0.0 {
                let dhd = step_curvature(ws);
                let pred = objective_derivative(prob, ws) + if dhd > 0.0 { 0.5 * dhd } else { 0.0 };
                pred / ((1.0 - 0.1) * theta)
            } else {
                0.0
            }
        }
    };
    if rho_needed > *rho {
        *rho = rho_needed;
        // merits stored with the old weight are not comparable any more
        history.clear();
    }
    let phi0 = ws.cost + ws.soft_pen + *rho * ws.viol_l1;
    let phi_ref = phi0.max(history.max());
    // a non-descent direction only arises from round-off near a solution
    let dd = (objective_derivative(prob, ws) - *rho * ws.viol_l1).min(0.0);
    // slack for round-off in phi itself
    let noise = 1e-13 * (1.0 + phi0.abs());
    let mut alpha = 1.0;
    let mut trials = 0;
    loop {
        trials += 1;
        fill_trial(ws, alpha);
        let (f, theta) = trial_values(kern, prob, ws)?;
        let phi = f + *rho * theta;
        if phi <= phi_ref + ls.armijo * alpha * dd + noise {
            if history.len == 0 {
                history.push(phi0, ls.memory);
            }
            history.push(phi, ls.memory);
            accept_trial(ws, alpha);
            return Ok(LineSearch::Accepted(alpha, trials));
        }
        if alpha == 1.0 && soc.max > 0 && theta >= ws.viol_l1 {
            let r = *rho;
            let mut phi_soc = 0.0;
            let test = |f: f64, theta: f64| {
                phi_soc = f + r * theta;
                phi_soc <= phi_ref + ls.armijo * dd + noise
            };
            if second_order_corrections(kern, prob, ws, soc, soc_stats, &mut trials, theta, test)? {
                if history.len == 0 {
                    history.push(phi0, ls.memory);
                }
                history.push(phi_soc, ls.memory);
                return Ok(LineSearch::Accepted(1.0, trials));
            }
        }
        alpha *= ls.backtrack;
        if alpha < ls.min_step {
            return Ok(LineSearch::Failed(trials));
        }
    }
}


/// The filter: pairs (theta, phi) a trial point must not be dominated by (with margins).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Filter {
    entries: [(f64, f64); MAX_FILTER_ENTRIES],
    len: usize,
    /// Upper limit on theta, set at the first iteration of a solve.
    theta_max: f64,
    /// Below this theta, descent steps are judged by Armijo on phi (IPOPT `theta_min`).
    theta_min: f64,
}

impl Default for Filter {
    fn default() -> Self {
        Filter { entries: [(0.0, 0.0); MAX_FILTER_ENTRIES], len: 0, theta_max: f64::INFINITY, theta_min: 0.0 }
    }
}

impl Filter {
    pub(crate) fn clear(&mut self) {
        self.len = 0;
        self.theta_max = f64::INFINITY;
        self.theta_min = 0.0;
    }
    /// Not dominated by any entry (the margins are in the entries already).
    fn acceptable(&self, theta: f64, phi: f64) -> bool {
        theta <= self.theta_max && self.entries[..self.len].iter().all(|&(t, p)| theta < t || phi < p)
    }
    /// Adds an entry, dropping those it dominates; when full, replaces the largest theta.
    fn add(&mut self, theta: f64, phi: f64) {
        let mut j = 0;
        for i in 0..self.len {
            let (t, p) = self.entries[i];
            if !(t >= theta && p >= phi) {
                self.entries[j] = (t, p);
                j += 1;
            }
        }
        self.len = j;
        if self.len == MAX_FILTER_ENTRIES {
            let worst = (0..self.len).fold(0, |w, i| if self.entries[i].0 > self.entries[w].0 { i } else { w });
            self.entries[worst] = (theta, phi);
        } else {
            self.entries[self.len] = (theta, phi);
            self.len += 1;
        }
    }
}

/// Backtracking filter line search (Waechter & Biegler 2006, Algorithm A, without the
/// restoration phase: a failed search is reported like a failed merit search).
#[allow(clippy::too_many_arguments)]
pub(crate) fn filter_line_search<K: OcpKernels>(
    kern: &mut K,
    prob: &OcpProblemIn<'_>,
    ws: &mut SqpWorkspace<'_>,
    ls: &LineSearchSettings,
    fs: &FilterSettings,
    filter: &mut Filter,
    soc: &Soc,
    soc_stats: &mut SocStats,
) -> Result<LineSearch, SqpError> {
    ws.load_step();
    let theta0 = ws.viol_l1;
    let phi0 = ws.cost + ws.soft_pen;
    if filter.theta_max == f64::INFINITY {
        filter.theta_max = fs.theta_max_factor * theta0.max(1.0);
        filter.theta_min = 1e-4 * theta0.max(1.0);
    }
    let dphi = objective_derivative(prob, ws);
    let noise = 1e-13 * (1.0 + phi0.abs());
    // `Some(f_type)` when the trial point at `alpha` is accepted
    let judge = |filter: &Filter, alpha: f64, phi: f64, theta: f64| -> Option<bool> {
        if !filter.acceptable(theta, phi) {
            return None;
        }
        // switching condition: the step promises an objective decrease that dominates the
        // current violation, so it must deliver it (Armijo) instead of only reducing theta
        let f_type = dphi < 0.0 && theta0 <= filter.theta_min && alpha * libm::pow(-dphi, fs.s_phi) > fs.switching_delta * libm::pow(theta0, fs.s_theta);
        let ok = if f_type {
            phi <= phi0 + ls.armijo * alpha * dphi + noise
        } else {
            theta <= (1.0 - fs.gamma_theta) * theta0 || phi <= phi0 - fs.gamma_phi * theta0 + noise
        };
        ok.then_some(f_type)
    };
    let mut alpha = 1.0;
    let mut trials = 0;
    loop {
        trials += 1;
        fill_trial(ws, alpha);
        let (phi, theta) = trial_values(kern, prob, ws)?;
        if let Some(f_type) = judge(filter, alpha, phi, theta) {
            if !f_type {
                filter.add((1.0 - fs.gamma_theta) * theta0, phi0 - fs.gamma_phi * theta0);
            }
            accept_trial(ws, alpha);
            return Ok(LineSearch::Accepted(alpha, trials));
        }
        if alpha == 1.0 && soc.max > 0 && theta >= theta0 {
            let mut f_type_soc = false;
            let f: &Filter = filter;
            let test = |phi: f64, theta: f64| match judge(f, 1.0, phi, theta) {
                Some(t) => {
                    f_type_soc = t;
                    true
                }
                None => false,
            };
            if second_order_corrections(kern, prob, ws, soc, soc_stats, &mut trials, theta, test)? {
                if !f_type_soc {
                    filter.add((1.0 - fs.gamma_theta) * theta0, phi0 - fs.gamma_phi * theta0);
                }
                return Ok(LineSearch::Accepted(1.0, trials));
            }
        }
        alpha *= ls.backtrack;
        if alpha < ls.min_step {
            return Ok(LineSearch::Failed(trials));
        }
    }
}
