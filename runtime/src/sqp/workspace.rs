//! Memory of the SQP, sized once from the model dimensions.

use core::ops::Range;

use crate::kernel::OcpDims;
use crate::mem::Arena;
use crate::qp::{QpSettings, QpSolverIn};


/// Index arithmetic of the flat stage-by-stage vectors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Layout {
    pub nx: usize,
    pub nu: usize,
    pub np: usize,
    pub nh: usize,
    pub nh_e: usize,
    pub n: usize,
}

impl Layout {
    pub(crate) fn new(d: OcpDims) -> Self {
        Layout { nx: d.nx, nu: d.nu, np: d.np, nh: d.nh, nh_e: d.nh_e, n: d.n }
    }
    #[inline]
    pub(crate) fn x(&self, k: usize) -> Range<usize> {
        k * self.nx..(k + 1) * self.nx
    }
    #[inline]
    pub(crate) fn u(&self, k: usize) -> Range<usize> {
        k * self.nu..(k + 1) * self.nu
    }
    #[inline]
    pub(crate) fn p(&self, k: usize) -> Range<usize> {
        k * self.np..(k + 1) * self.np
    }
    /// Rows of h at stage k < N, or of h_N at k = N, in the flat constraint vectors.
    #[inline]
    pub(crate) fn h(&self, k: usize) -> Range<usize> {
        if k < self.n {
            k * self.nh..(k + 1) * self.nh
        } else {
            self.n * self.nh..self.n * self.nh + self.nh_e
        }
    }
    #[inline]
    pub(crate) fn h_len(&self) -> usize {
        self.n * self.nh + self.nh_e
    }
}

/// NLP multipliers, in the sign convention of [`crate::qp`] (inequality multipliers >= 0).
#[derive(Debug)]
pub struct Multipliers<'a> {
    pub(crate) lay: Layout,
    pub(crate) pi: &'a mut [f64],
    pub(crate) lam_lbx: &'a mut [f64],
    pub(crate) lam_ubx: &'a mut [f64],
    pub(crate) lam_lbu: &'a mut [f64],
    pub(crate) lam_ubu: &'a mut [f64],
    pub(crate) lam_lh: &'a mut [f64],
    pub(crate) lam_uh: &'a mut [f64],
}

impl<'a> Multipliers<'a> {
    fn new(a: &mut Arena<'a>, lay: Layout) -> Self {
        let nxs = (lay.n + 1) * lay.nx;
        let nus = lay.n * lay.nu;
        Multipliers {
            lay,
            pi: a.zeros(lay.n * lay.nx),
            lam_lbx: a.zeros(nxs),
            lam_ubx: a.zeros(nxs),
            lam_lbu: a.zeros(nus),
            lam_ubu: a.zeros(nus),
            lam_lh: a.zeros(lay.h_len()),
            lam_uh: a.zeros(lay.h_len()),
        }
    }
    pub(crate) fn zero(&mut self) {
        for v in [&mut *self.pi, &mut *self.lam_lbx, &mut *self.lam_ubx, &mut *self.lam_lbu, &mut *self.lam_ubu, &mut *self.lam_lh, &mut *self.lam_uh] {
            v.fill(0.0);
        }
    }
    /// Dynamics multiplier pi_k of `x_{k+1} = F(x_k, u_k)`, k = 0..N-1 (empty beyond).
    pub fn pi(&self, k: usize) -> &[f64] {
        if k >= self.lay.n {
            return &[];
        }
        &self.pi[self.lay.x(k)]
    }
    /// Multipliers of the lower / upper state bounds at stage k = 0..=N (empty beyond).
    pub fn state_bounds(&self, k: usize) -> (&[f64], &[f64]) {
        if k > self.lay.n {
            return (&[], &[]);
        }
        (&self.lam_lbx[self.lay.x(k)], &self.lam_ubx[self.lay.x(k)])
    }
    /// Multipliers of the lower / upper input bounds at stage k = 0..N-1 (empty beyond).
    pub fn input_bounds(&self, k: usize) -> (&[f64], &[f64]) {
        if k >= self.lay.n {
            return (&[], &[]);
        }
        (&self.lam_lbu[self.lay.u(k)], &self.lam_ubu[self.lay.u(k)])
    }
    /// Multipliers of the lower / upper bounds of h at k < N (h_N at k = N; empty beyond).
    pub fn constraints(&self, k: usize) -> (&[f64], &[f64]) {
        if k > self.lay.n {
            return (&[], &[]);
        }
        (&self.lam_lh[self.lay.h(k)], &self.lam_uh[self.lay.h(k)])
    }

    /// `self += alpha * (qp - self)`: the QP multipliers estimate those of the next iterate.
    pub(crate) fn blend_from_qp(&mut self, sol: &QpSolverIn<'_>, alpha: f64) {
        self.each_from_qp(sol, |dst, src| {
            for (d, s) in dst.iter_mut().zip(src) {
                *d += alpha * (*s - *d);
            }
        });
    }

    /// `self = qp` (the multipliers of a QP solution, kept while the QP is solved again).
    pub(crate) fn copy_from_qp(&mut self, sol: &QpSolverIn<'_>) {
        self.each_from_qp(sol, |dst, src| dst.copy_from_slice(src));
    }

    /// `self += alpha * (other - self)` on the entries [`blend_from_qp`](Self::blend_from_qp)
    /// touches (other: a [`copy_from_qp`](Self::copy_from_qp)).
    pub(crate) fn blend_from(&mut self, other: &Multipliers<'_>, alpha: f64) {
        let lay = self.lay;
        let blend = |dst: &mut [f64], src: &[f64]| {
            for (d, s) in dst.iter_mut().zip(src) {
                *d += alpha * (*s - *d);
            }
        };
        blend(&mut *self.pi, other.pi);
        blend(&mut *self.lam_lbu, other.lam_lbu);
        blend(&mut *self.lam_ubu, other.lam_ubu);
        // x_0 is fixed, its bounds are not part of the problem
        let x1 = lay.nx..self.lam_lbx.len();
        blend(&mut self.lam_lbx[x1.clone()], &other.lam_lbx[x1.clone()]);
        blend(&mut self.lam_ubx[x1.clone()], &other.lam_ubx[x1]);
        blend(&mut *self.lam_lh, other.lam_lh);
        blend(&mut *self.lam_uh, other.lam_uh);
    }

    /// Applies `op(nlp, qp)` to every multiplier block of the QP solution.
    fn each_from_qp(&mut self, sol: &QpSolverIn<'_>, op: impl Fn(&mut [f64], &[f64])) {
        let lay = self.lay;
        let blend = &op;
        for k in 0..=lay.n {
            let st = &sol.st[k];
            if k < lay.n {
                blend(&mut self.pi[lay.x(k)], st.it.pi);
                blend(&mut self.lam_lbu[lay.u(k)], st.lam_lbu());
                blend(&mut self.lam_ubu[lay.u(k)], st.lam_ubu());
            }
            // x_0 is fixed, its bounds are not part of the problem
            if k > 0 {
                blend(&mut self.lam_lbx[lay.x(k)], st.lam_lbx());
                blend(&mut self.lam_ubx[lay.x(k)], st.lam_ubx());
            }
            blend(&mut self.lam_lh[lay.h(k)], st.lam_lg());
            blend(&mut self.lam_uh[lay.h(k)], st.lam_ug());
        }
    }
}

/// Everything the SQP touches during a solve, carved once from the solver's memory block.
/// The QP is assembled inside the QP solver's block, and its solution is read there.
#[derive(Debug)]
pub struct SqpWorkspace<'a> {
    pub(crate) lay: Layout,
    /// The QP solver, which holds the QP built at the current iterate (step variables) and
    /// its solution.
    pub(crate) qp_solver: QpSolverIn<'a>,
    /// Current iterate, stage after stage.
    pub(crate) x: &'a mut [f64],
    pub(crate) u: &'a mut [f64],
    pub(crate) mult: Multipliers<'a>,
    /// Trial point of the line search.
    pub(crate) x_trial: &'a mut [f64],
    pub(crate) u_trial: &'a mut [f64],
    /// The search direction of the line search (the QP step, kept while a second-order
    /// correction solves the QP again) and its multipliers.
    pub(crate) dx: &'a mut [f64],
    pub(crate) du: &'a mut [f64],
    pub(crate) mult_step: Multipliers<'a>,
    /// At the last trial point: the dynamics defects `F(x_k, u_k) - x_{k+1}` (N x nx) and h.
    pub(crate) defect_trial: &'a mut [f64],
    pub(crate) h_at_trial: &'a mut [f64],
    /// Second-order correction: the accumulated shift of the constraint constants of h, and
    /// the dynamics constants of the QP as linearised (restored after the corrections).
    pub(crate) soc_shift: &'a mut [f64],
    pub(crate) bvec_save: &'a mut [f64],
    /// Constraint values h_k (then h_N) at the current iterate.
    pub(crate) h: &'a mut [f64],
    /// Cost (without soft penalties) at the current iterate.
    pub(crate) cost: f64,
    /// Soft-constraint penalty at the current iterate.
    pub(crate) soft_pen: f64,
    /// l1 norm of all hard constraint violations (incl. dynamics and x0) at the iterate.
    pub(crate) viol_l1: f64,
    /// Scratch: F(x, u) (nx), h at a trial point and mu = lam_uh - lam_lh (max(nh, nh_e)),
    /// a stationarity residual (nx + nu).
    pub(crate) xnext: &'a mut [f64],
    pub(crate) h_trial: &'a mut [f64],
    pub(crate) mu: &'a mut [f64],
    pub(crate) r: &'a mut [f64],
    /// Guess the last solve started from (for snapshots).
    pub(crate) guess_x: &'a mut [f64],
    pub(crate) guess_u: &'a mut [f64],
}

impl<'a> SqpWorkspace<'a> {
    /// Writes the QP's warm start into its iterate: a zero step and the current NLP
    /// multipliers (the QP's multipliers are the next NLP estimates, so these are its
    /// prediction), and soft slacks at the current violation.
    pub(crate) fn load_qp_warm_start(&mut self) {
        let lay = self.lay;
        let (nx, m) = (lay.nx, &self.mult);
        for k in 0..=lay.n {
            let w = &mut self.qp_solver.st[k];
            let (nz, ng) = (w.nz, w.ng);
            let it = &mut w.it;
            it.z.fill(0.0);
            it.lam_l[..nx].copy_from_slice(&m.lam_lbx[lay.x(k)]);
            it.lam_u[..nx].copy_from_slice(&m.lam_ubx[lay.x(k)]);
            if k < lay.n {
                it.pi.copy_from_slice(&m.pi[lay.x(k)]);
                it.lam_l[nx..nz].copy_from_slice(&m.lam_lbu[lay.u(k)]);
                it.lam_u[nx..nz].copy_from_slice(&m.lam_ubu[lay.u(k)]);
            }
            it.lam_l[nz..].copy_from_slice(&m.lam_lh[lay.h(k)]);
            it.lam_u[nz..].copy_from_slice(&m.lam_uh[lay.h(k)]);
            let st = &w.qp;
            for i in 0..ng {
                // st.lg = lh - h > 0 and st.ug = uh - h < 0 are violations
                it.s_l[i] = st.lg[i].max(0.0);
                it.s_u[i] = (-st.ug[i]).max(0.0);
            }
        }
    }

    /// Keeps the QP solution (step and multipliers) as the line search's direction.
    pub(crate) fn load_step(&mut self) {
        let lay = self.lay;
        for k in 0..=lay.n {
            let w = &self.qp_solver.st[k];
            self.dx[lay.x(k)].copy_from_slice(w.x());
            if k < lay.n {
                self.du[lay.u(k)].copy_from_slice(w.u());
            }
        }
        self.mult_step.copy_from_qp(&self.qp_solver);
    }

    /// Carves everything for a model of dimensions `dims` out of `arena`.
    pub(crate) fn build(arena: &mut Arena<'a>, dims: OcpDims, qp_settings: QpSettings) -> Self {
        let lay = Layout::new(dims);
        let qp_solver = QpSolverIn::build(arena, dims.nx, dims.n, |k| if k == dims.n { (0, dims.nh_e) } else { (dims.nu, dims.nh) }, qp_settings);
        let nxs = (dims.n + 1) * dims.nx;
        let nus = dims.n * dims.nu;
        let nhm = dims.nh.max(dims.nh_e);
        SqpWorkspace {
            lay,
            qp_solver,
            x: arena.zeros(nxs),
            u: arena.zeros(nus),
            mult: Multipliers::new(arena, lay),
            x_trial: arena.zeros(nxs),
            u_trial: arena.zeros(nus),
            dx: arena.zeros(nxs),
            du: arena.zeros(nus),
            mult_step: Multipliers::new(arena, lay),
            defect_trial: arena.zeros(dims.n * dims.nx),
            h_at_trial: arena.zeros(lay.h_len()),
            soc_shift: arena.zeros(lay.h_len()),
            bvec_save: arena.zeros(dims.n * dims.nx),
            h: arena.zeros(lay.h_len()),
            cost: 0.0,
            soft_pen: 0.0,
            viol_l1: 0.0,
            xnext: arena.zeros(dims.nx),
            h_trial: arena.zeros(nhm),
            mu: arena.zeros(nhm),
            r: arena.zeros(dims.nx + dims.nu),
            guess_x: arena.zeros(nxs),
            guess_u: arena.zeros(nus),
        }
    }
}
