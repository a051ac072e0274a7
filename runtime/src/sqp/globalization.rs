//! Step acceptance: full step, backtracking on the l1 exact-penalty merit function
//! `phi(w) + rho theta(w)` with `phi = f + P_soft` (cost plus soft-constraint penalties) and
//! `theta = |x_0 - x̂_0|_1 + sum_k |F_k - x_{k+1}|_1 + hard violations` (Nocedal & Wright,
//! sec. 18.3) with an Armijo condition on its directional derivative, or a filter line
//! search on the pair (theta, phi) (Waechter & Biegler 2006).
//!
//! Soft rows are inside `phi` exactly (their l1 term is itself an exact penalty), so only the
//! multipliers of hard constraints set the merit weight `rho`: counting the soft-row
//! multipliers (up to l1 = 1e3 on the planner) would stiffen the merit by orders of magnitude
//! and make it reject good steps for tiny dynamics defects (Maratos).
// index loops mirror the matrix formulas (column-major) more plainly than iterators
#![allow(clippy::needless_range_loop)]

use super::eval::{row_terms, soft_penalty};
use super::settings::{FilterSettings, LineSearchSettings, MAX_FILTER_ENTRIES, MAX_MERIT_MEMORY};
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
                viol += (ws.xnext[i] - x1[i]).abs();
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
    }
    let fin = |v: f64| if v.is_finite() { v } else { f64::INFINITY };
    Ok((fin(f), fin(viol)))
}

/// Writes `w + alpha d` into the trial buffers.
fn fill_trial(ws: &mut SqpWorkspace<'_>, alpha: f64) {
    let lay = ws.lay;
    for k in 0..=lay.n {
        let xr = lay.x(k);
        for ((t, x), d) in ws.x_trial[xr.clone()].iter_mut().zip(&ws.x[xr]).zip(ws.qp_solver.st[k].x()) {
            *t = x + alpha * d;
        }
        if k < lay.n {
            let ur = lay.u(k);
            for ((t, u), d) in ws.u_trial[ur.clone()].iter_mut().zip(&ws.u[ur]).zip(ws.qp_solver.st[k].u()) {
                *t = u + alpha * d;
            }
        }
    }
}

/// Makes the trial point the iterate and blends the multipliers.
fn accept_trial(ws: &mut SqpWorkspace<'_>, alpha: f64) {
    core::mem::swap(&mut ws.x, &mut ws.x_trial);
    core::mem::swap(&mut ws.u, &mut ws.u_trial);
    ws.mult.blend_from_qp(&ws.qp_solver, alpha);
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

/// Backtracking line search on the l1 merit; updates `rho` (non-decreasing), and on
/// success the iterate and the multipliers.
pub(crate) fn merit_line_search<K: OcpKernels>(
    kern: &mut K,
    prob: &OcpProblemIn<'_>,
    ws: &mut SqpWorkspace<'_>,
    ls: &LineSearchSettings,
    rho: &mut f64,
    history: &mut MeritHistory,
) -> Result<LineSearch, SqpError> {
    let rho_needed = ls.penalty_margin * max_hard_multiplier(prob, ws);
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
pub(crate) fn filter_line_search<K: OcpKernels>(
    kern: &mut K,
    prob: &OcpProblemIn<'_>,
    ws: &mut SqpWorkspace<'_>,
    ls: &LineSearchSettings,
    fs: &FilterSettings,
    filter: &mut Filter,
) -> Result<LineSearch, SqpError> {
    let theta0 = ws.viol_l1;
    let phi0 = ws.cost + ws.soft_pen;
    if filter.theta_max == f64::INFINITY {
        filter.theta_max = fs.theta_max_factor * theta0.max(1.0);
        filter.theta_min = 1e-4 * theta0.max(1.0);
    }
    let dphi = objective_derivative(prob, ws);
    let noise = 1e-13 * (1.0 + phi0.abs());
    let mut alpha = 1.0;
    let mut trials = 0;
    loop {
        trials += 1;
        fill_trial(ws, alpha);
        let (phi, theta) = trial_values(kern, prob, ws)?;
        if filter.acceptable(theta, phi) {
            // switching condition: the step promises an objective decrease that dominates the
            // current violation, so it must deliver it (Armijo) instead of only reducing theta
            let f_type = dphi < 0.0 && theta0 <= filter.theta_min && alpha * libm::pow(-dphi, fs.s_phi) > fs.switching_delta * libm::pow(theta0, fs.s_theta);
            let ok = if f_type {
                phi <= phi0 + ls.armijo * alpha * dphi + noise
            } else {
                theta <= (1.0 - fs.gamma_theta) * theta0 || phi <= phi0 - fs.gamma_phi * theta0 + noise
            };
            if ok {
                if !f_type {
                    filter.add((1.0 - fs.gamma_theta) * theta0, phi0 - fs.gamma_phi * theta0);
                }
                accept_trial(ws, alpha);
                return Ok(LineSearch::Accepted(alpha, trials));
            }
        }
        alpha *= ls.backtrack;
        if alpha < ls.min_step {
            return Ok(LineSearch::Failed(trials));
        }
    }
}
