//! Linearisation of the NLP at the current iterate (QP assembly), Hessians, and the KKT
//! residuals and constraint violations of the NLP, all from kernel values.
// index loops mirror the matrix formulas (column-major) more plainly than iterators
#![allow(clippy::needless_range_loop)]

use super::error::check_finite;
use super::report::{insert_violation, ConstraintKind, Violation, WORST_VIOLATIONS};
use super::workspace::SqpWorkspace;
use super::{OcpProblemIn, SqpError};
use crate::kernel::{HessianMode, ModelInfo, OcpKernels, SoftPenalty};

/// `l1 s + 0.5 l2 s^2`.
#[inline]
pub(crate) fn soft_penalty(p: SoftPenalty, s: f64) -> f64 {
    s * (p.l1 + 0.5 * p.l2 * s)
}

/// (soft penalty, hard l1 violation, hard inf violation) of one constraint row value.
#[inline]
pub(crate) fn row_terms(h: f64, lb: f64, ub: f64, soft: Option<SoftPenalty>) -> (f64, f64) {
    // infinite bounds give -inf here, clipped to 0
    let su = (h - ub).max(0.0);
    let sl = (lb - h).max(0.0);
    match soft {
        Some(p) => (soft_penalty(p, su) + soft_penalty(p, sl), 0.0),
        None => (0.0, su + sl),
    }
}

#[inline]
fn box_violation(v: &[f64], lb: &[f64], ub: &[f64]) -> (f64, f64) {
    let (mut l1, mut inf) = (0.0_f64, 0.0_f64);
    for i in 0..v.len() {
        let e = (lb[i] - v[i]).max(0.0) + (v[i] - ub[i]).max(0.0);
        l1 += e;
        inf = inf.max(e);
    }
    (l1, inf)
}

/// `y_j = sum_i M[i + j*rows] v_i`, i.e. `M^T v`, accumulated into `y`.
#[inline]
fn add_mat_t_vec(m: &[f64], rows: usize, v: &[f64], y: &mut [f64]) {
    for (j, yj) in y.iter_mut().enumerate() {
        let col = &m[j * rows..(j + 1) * rows];
        let mut s = 0.0;
        for i in 0..rows {
            s += col[i] * v[i];
        }
        *yj += s;
    }
}

macro_rules! kernel_call {
    ($call:expr, $name:literal, $k:expr) => {
        $call.map_err(|error| SqpError::Kernel { kernel: $name, stage: $k, error })?
    };
}

/// Evaluates values and first derivatives at the iterate and fills the QP except the
/// Hessians: g, A, B, b = F(x_k, u_k) - x_{k+1}, C, D, shifted bounds, x0 step.
/// Also stores h, cost, soft penalty and l1 violation of the iterate.
pub(crate) fn linearize<K: OcpKernels>(kern: &mut K, prob: &OcpProblemIn<'_>, ws: &mut SqpWorkspace<'_>) -> Result<(), SqpError> {
    let lay = ws.lay;
    let (nx, nu, n) = (lay.nx, lay.nu, lay.n);
    let mut cost = 0.0;
    let mut soft_pen = 0.0;
    let mut viol = 0.0;
    for i in 0..nx {
        let d = prob.x0[i] - ws.x[i];
        ws.qp_solver.x0[i] = d;
        viol += d.abs();
    }
    for k in 0..=n {
        let st = &mut ws.qp_solver.st[k].qp;
        let xk = &ws.x[lay.x(k)];
        let pk = &prob.params[lay.p(k)];
        let hr = lay.h(k);
        if k < n {
            let uk = &ws.u[lay.u(k)];
            let (a, b) = st.a_b_mut();
            kernel_call!(kern.dynamics(xk, uk, pk, ws.xnext, Some((a, b))), "dynamics", k);
            check_finite("dynamics", k, ws.xnext)?;
            check_finite("dynamics Jacobian A", k, st.a())?;
            check_finite("dynamics Jacobian B", k, st.b())?;
            let x1 = &ws.x[lay.x(k + 1)];
            for i in 0..nx {
                let d = ws.xnext[i] - x1[i];
                st.bvec[i] = d;
                viol += d.abs();
            }
            let l = kernel_call!(kern.stage_cost(xk, uk, pk, Some(&mut *st.g)), "stage_cost", k);
            if !l.is_finite() {
                return Err(SqpError::NonFinite { what: "stage cost", stage: k, index: 0 });
            }
            check_finite("stage cost gradient", k, st.g)?;
            cost += l;
            if lay.nh > 0 {
                let (c, d) = st.c_d_mut();
                kernel_call!(kern.stage_constraints(xk, uk, pk, &mut ws.h[hr.clone()], Some((c, d))), "stage_constraints", k);
                check_finite("stage constraints", k, &ws.h[hr.clone()])?;
                check_finite("stage constraint Jacobian C", k, st.c())?;
                check_finite("stage constraint Jacobian D", k, st.d())?;
            }
            let (lbu, ubu) = prob.input_bounds(k);
            for i in 0..nu {
                st.lbu[i] = lbu[i] - uk[i];
                st.ubu[i] = ubu[i] - uk[i];
            }
            viol += box_violation(uk, lbu, ubu).0;
        } else {
            let l = kernel_call!(kern.terminal_cost(xk, pk, Some(&mut *st.g)), "terminal_cost", k);
            if !l.is_finite() {
                return Err(SqpError::NonFinite { what: "terminal cost", stage: k, index: 0 });
            }
            check_finite("terminal cost gradient", k, st.g)?;
            cost += l;
            if lay.nh_e > 0 {
                kernel_call!(kern.terminal_constraints(xk, pk, &mut ws.h[hr.clone()], Some(&mut *st.cd)), "terminal_constraints", k);
                check_finite("terminal constraints", k, &ws.h[hr.clone()])?;
                check_finite("terminal constraint Jacobian", k, st.c())?;
            }
        }
        if k > 0 {
            let (lbx, ubx) = prob.state_bounds(k);
            for i in 0..nx {
                st.lbx[i] = lbx[i] - xk[i];
                st.ubx[i] = ubx[i] - xk[i];
            }
            viol += box_violation(xk, lbx, ubx).0;
        }
        let (lh, uh) = prob.constraint_bounds(k);
        let hk = &ws.h[hr];
        for i in 0..hk.len() {
            st.lg[i] = lh[i] - hk[i];
            st.ug[i] = uh[i] - hk[i];
            let soft = prob.soft_at(k, i);
            st.soft[i] = soft;
            let (p, v) = row_terms(hk[i], lh[i], uh[i], soft);
            soft_pen += p;
            viol += v;
        }
    }
    ws.cost = cost;
    ws.soft_pen = soft_pen;
    ws.viol_l1 = viol;
    Ok(())
}

/// Stage Hessians of the Lagrangian with sigma = 1, pi_k and mu = lam_uh - lam_lh.
pub(crate) fn hessians<K: OcpKernels>(kern: &mut K, mode: HessianMode, prob: &OcpProblemIn<'_>, ws: &mut SqpWorkspace<'_>) -> Result<(), SqpError> {
    let lay = ws.lay;
    for k in 0..=lay.n {
        let hr = lay.h(k);
        let mu = &mut ws.mu[..hr.len()];
        for (i, j) in hr.enumerate() {
            mu[i] = ws.mult.lam_uh[j] - ws.mult.lam_lh[j];
        }
        let st = &mut ws.qp_solver.st[k].qp;
        let xk = &ws.x[lay.x(k)];
        let pk = &prob.params[lay.p(k)];
        if k < lay.n {
            let uk = &ws.u[lay.u(k)];
            let pi = &ws.mult.pi[lay.x(k)];
            kernel_call!(kern.stage_hessian(mode, xk, uk, pk, 1.0, pi, mu, st.h), "stage_hessian", k);
            check_finite("stage Hessian", k, st.h)?;
        } else {
            kernel_call!(kern.terminal_hessian(mode, xk, pk, 1.0, mu, st.h), "terminal_hessian", k);
            check_finite("terminal Hessian", k, st.h)?;
        }
    }
    Ok(())
}

/// KKT residuals of the NLP (inf-norms).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Residuals {
    pub stat: f64,
    pub eq: f64,
    pub ineq: f64,
    pub comp: f64,
}

/// Complementarity of one bound pair, or 0 if the bound is infinite.
#[inline]
fn comp_term(lam: f64, gap: f64) -> f64 {
    if gap.is_finite() {
        (lam * gap).abs()
    } else {
        0.0
    }
}

/// KKT residuals at the linearised iterate with the current multipliers. Uses the QP data
/// (g, A, B, C, D, b, shifted bounds) filled by [`linearize`].
pub(crate) fn kkt(prob: &OcpProblemIn<'_>, ws: &mut SqpWorkspace<'_>) -> Residuals {
    let lay = ws.lay;
    let (nx, nu, n) = (lay.nx, lay.nu, lay.n);
    let m = &ws.mult;
    let mut res = Residuals::default();
    for i in 0..nx {
        res.eq = res.eq.max(ws.qp_solver.x0[i].abs());
    }
    for k in 0..=n {
        let st = &ws.qp_solver.st[k].qp;
        let nuk = if k < n { nu } else { 0 };
        let r = &mut ws.r[..nx + nuk];
        r.copy_from_slice(st.g);
        let hr = lay.h(k);
        let ng = hr.len();
        let mu = &mut ws.mu[..ng];
        // rows: mu, soft slack dual feasibility, inequality, complementarity
        for (i, j) in hr.clone().enumerate() {
            let (lam_l, lam_u) = (m.lam_lh[j], m.lam_uh[j]);
            mu[i] = lam_u - lam_l;
            // st.lg = lh - h, st.ug = uh - h
            let (gap_l, gap_u) = (-st.lg[i], st.ug[i]);
            match prob.soft_at(k, i) {
                None => {
                    res.ineq = res.ineq.max((-gap_l).max(0.0)).max((-gap_u).max(0.0));
                    res.comp = res.comp.max(comp_term(lam_l, gap_l)).max(comp_term(lam_u, gap_u));
                }
                Some(p) => {
                    let (sl, su) = ((-gap_l).max(0.0), (-gap_u).max(0.0));
                    res.comp = res
                        .comp
                        .max(comp_term(lam_l, gap_l + sl))
                        .max(comp_term(lam_u, gap_u + su))
                        .max(((p.l1 + p.l2 * sl - lam_l) * sl).abs())
                        .max(((p.l1 + p.l2 * su - lam_u) * su).abs());
                    res.stat = res.stat.max(lam_l - p.l1 - p.l2 * sl).max(lam_u - p.l1 - p.l2 * su);
                }
            }
        }
        if ng > 0 {
            add_mat_t_vec(st.c(), ng, mu, &mut r[..nx]);
            if nuk > 0 {
                add_mat_t_vec(st.d(), ng, mu, &mut r[nx..]);
            }
        }
        if k < n {
            let pi = &m.pi[lay.x(k)];
            add_mat_t_vec(st.a(), nx, pi, &mut r[..nx]);
            add_mat_t_vec(st.b(), nx, pi, &mut r[nx..]);
            for i in 0..nx {
                res.eq = res.eq.max(st.bvec[i].abs());
            }
            let ur = lay.u(k);
            for i in 0..nu {
                let (ll, lu) = (m.lam_lbu[ur.start + i], m.lam_ubu[ur.start + i]);
                r[nx + i] += lu - ll;
                // st.lbu = lbu - u, st.ubu = ubu - u
                res.ineq = res.ineq.max(st.lbu[i].max(0.0)).max((-st.ubu[i]).max(0.0));
                res.comp = res.comp.max(comp_term(ll, -st.lbu[i])).max(comp_term(lu, st.ubu[i]));
            }
        }
        if k > 0 {
            let pi_prev = &m.pi[lay.x(k - 1)];
            let xr = lay.x(k);
            for i in 0..nx {
                let (ll, lu) = (m.lam_lbx[xr.start + i], m.lam_ubx[xr.start + i]);
                r[i] += lu - ll - pi_prev[i];
                res.ineq = res.ineq.max(st.lbx[i].max(0.0)).max((-st.ubx[i]).max(0.0));
                res.comp = res.comp.max(comp_term(ll, -st.lbx[i])).max(comp_term(lu, st.ubx[i]));
            }
        }
        // x_0 is fixed: its stationarity row defines the free multiplier of x_0 = x̂_0
        let first = if k == 0 { nx } else { 0 };
        for v in &r[first..] {
            res.stat = res.stat.max(v.abs());
        }
    }
    res
}

/// The largest constraint violations at the linearised iterate, named by model names.
pub(crate) fn worst_violations(info: &ModelInfo, prob: &OcpProblemIn<'_>, ws: &SqpWorkspace<'_>) -> [Option<Violation>; WORST_VIOLATIONS] {
    let lay = ws.lay;
    let mut list = [None; WORST_VIOLATIONS];
    let mut push = |kind, name: &'static str, stage, index, amount: f64| {
        if amount > 0.0 {
            insert_violation(&mut list, Violation { kind, name, stage, index, amount });
        }
    };
    let state_name = |i: usize| info.state_names.get(i).copied().unwrap_or("?");
    for i in 0..lay.nx {
        push(ConstraintKind::InitialState, state_name(i), 0, i, ws.qp_solver.x0[i].abs());
    }
    for k in 0..=lay.n {
        let st = &ws.qp_solver.st[k].qp;
        if k < lay.n {
            for i in 0..lay.nx {
                push(ConstraintKind::Dynamics, state_name(i), k, i, st.bvec[i].abs());
            }
            for i in 0..lay.nu {
                let name = info.input_names.get(i).copied().unwrap_or("?");
                push(ConstraintKind::InputBound, name, k, i, st.lbu[i].max(0.0) + (-st.ubu[i]).max(0.0));
            }
        }
        if k > 0 {
            for i in 0..lay.nx {
                push(ConstraintKind::StateBound, state_name(i), k, i, st.lbx[i].max(0.0) + (-st.ubx[i]).max(0.0));
            }
        }
        let (kind, specs) = if k < lay.n {
            (ConstraintKind::Stage, info.stage_constraints)
        } else {
            (ConstraintKind::Terminal, info.terminal_constraints)
        };
        for i in 0..st.ng {
            if prob.soft_at(k, i).is_none() {
                let name = specs.get(i).map_or("?", |s| s.name);
                push(kind, name, k, i, st.lg[i].max(0.0) + (-st.ug[i]).max(0.0));
            }
        }
    }
    list
}
