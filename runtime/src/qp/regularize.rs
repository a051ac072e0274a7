//! Hessian regularisation of one stage block (acados' `mirror`, `project`, Levenberg).
//!
//! Writes the convexified block into the solver's own matrix, never into the QP data.

use super::Regularization;
use crate::linalg as la;

/// Scratch for one block of size up to `n`.
#[derive(Debug)]
pub(crate) struct RegWork<'a> {
    a: &'a mut [f64],
    vecs: &'a mut [f64],
    vals: &'a mut [f64],
}

impl<'a> RegWork<'a> {
    pub(crate) fn new(arena: &mut crate::mem::Arena<'a>, n: usize) -> Self {
        RegWork { a: arena.zeros(n * n), vecs: arena.zeros(n * n), vals: arena.zeros(n) }
    }
}

/// Jacobi sweeps allowed per block; cyclic Jacobi converges quadratically, 10 sweeps is
/// plenty below n = 30.
const MAX_SWEEPS: usize = 30;

/// Writes into `out` the symmetric `n x n` block `h` made positive definite according to
/// `reg`; returns `false` (and leaves `out` unspecified) when the block is used unchanged.
///
/// For `Mirror` and `Project`, a Cholesky test of `h - eps I` first checks whether every
/// eigenvalue is already above `eps`; then the block is used bit-for-bit unchanged and the
/// eigen-decomposition is skipped (the common case for a convex QP).
pub(crate) fn regularize(reg: Regularization, eps: f64, n: usize, h: &[f64], out: &mut [f64], w: &mut RegWork<'_>) -> bool {
    match reg {
        // Reduced: the Riccati recursion regularises the reduced Hessian where needed
        Regularization::None | Regularization::Reduced => false,
        Regularization::Levenberg => {
            out[..n * n].copy_from_slice(&h[..n * n]);
            for i in 0..n {
                out[i + i * n] += eps;
            }
            true
        }
        Regularization::Mirror | Regularization::Project => {
            let a = &mut w.a[..n * n];
            a.copy_from_slice(&h[..n * n]);
            for i in 0..n {
                a[i + i * n] -= eps;
            }
            if la::cholesky(n, a).is_ok() {
                return false;
            }
            a.copy_from_slice(&h[..n * n]);
            la::sym_eigen_jacobi(n, a, &mut w.vals[..n], &mut w.vecs[..n * n], MAX_SWEEPS);
            for v in w.vals[..n].iter_mut() {
                if *v < eps {
                    *v = match reg {
                        Regularization::Mirror => la::abs(*v).max(eps),
                        _ => eps,
                    };
                }
            }
            la::sym_from_eigen(n, &w.vals[..n], &w.vecs[..n * n], out);
            true
        }
    }
}
