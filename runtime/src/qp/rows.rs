//! Products with the general rows `[C D]` of a stage restricted to the span of their nonzero
//! columns.
//!
//! The rows of an optimal control problem usually touch a few components of `[x; u]` only
//! (canal-bench: 3 of 11, the position and the heading, columns 0-2), yet the interior-point
//! iteration multiplies by `[C D]` five to eight times per iteration and forms
//! `[C D]^T W [C D]` once. When a solve starts, the first and the last column of `[C D]` that
//! hold a nonzero are found; the products then run over the columns between them, which lie
//! side by side in the column-major `[C D]` already, so nothing is copied and the solver's
//! memory holds no scratch for them (the symmetric product's `p x p` block is formed in a
//! scratch the caller lends, the Riccati recursion's `nx x nz` one; a span whose block does
//! not fit takes the dense kernel).
//!
//! Bit for bit the results are those of the dense kernels: with finite operands a zero
//! column contributes products `+-0`, and every sum these kernels form starts at `+0` and is
//! never `-0`, so leaving such a term out changes nothing; where the dense kernel would add
//! a zero to an existing entry (`y + 0`, which turns `-0` into `+0`) that addition is kept.
//! Non-finite operands (which the dense products would turn into NaN through `0 * inf`) take
//! the dense path.

use crate::linalg as la;

/// The span of the nonzero columns of a stage's `[C D]` (`ng x nz`, column-major).
#[derive(Debug)]
pub(crate) struct RowCols {
    ng: usize,
    nz: usize,
    /// First nonzero column.
    j0: usize,
    /// Columns from `j0` through the last nonzero one (0: `[C D]` is zero; `nz`: dense).
    p: usize,
}

impl RowCols {
    pub(crate) fn new(ng: usize, nz: usize) -> Self {
        RowCols { ng, nz, j0: 0, p: nz }
    }

    /// Finds the first and the last nonzero column of `cd` (the stage's `[C D]`).
    pub(crate) fn load(&mut self, cd: &[f64]) {
        let (ng, nz) = (self.ng, self.nz);
        let (mut first, mut last) = (nz, 0);
        if ng > 0 {
            for (j, col) in cd[..ng * nz].chunks_exact(ng).enumerate() {
                if col.iter().any(|v| *v != 0.0) {
                    first = first.min(j);
                    last = j;
                }
            }
        }
        if first < nz {
            self.j0 = first;
            self.p = last + 1 - first;
        } else {
            self.j0 = 0;
            self.p = 0;
        }
    }

    /// Whether the compact products apply (some column is left out, there are rows, `v` finite).
    #[inline]
    fn compact(&self, v: &[f64]) -> bool {
        self.ng > 0 && self.p < self.nz && v.iter().all(|x| x.is_finite())
    }

    /// The span's columns of `cd`, side by side (`ng x p`).
    #[inline]
    fn span<'c>(&self, cd: &'c [f64]) -> &'c [f64] {
        &cd[self.j0 * self.ng..(self.j0 + self.p) * self.ng]
    }

    /// `out = [C D] x` (`out` has `ng` entries): `gemv_n(ng, nz, 1, cd, x, 0, out)`.
    pub(crate) fn mul(&self, cd: &[f64], x: &[f64], out: &mut [f64]) {
        self.mul_k(false, self.nz, self.ng, cd, x, out);
    }

    /// [`mul`](Self::mul) inlined into the caller; with `sized` (a compile-time `true` in a
    /// sized copy, where `nz`, `ng` are the constant stage sizes) the row kernel is specialised
    /// to them. The same operations either way.
    #[inline(always)]
    pub(crate) fn mul_k(&self, sized: bool, nz: usize, ng: usize, cd: &[f64], x: &[f64], out: &mut [f64]) {
        let (p, j0) = (self.p, self.j0);
        if !self.compact(&x[..nz]) {
            la::gemv_n_sized(sized, ng, nz, 1.0, cd, x, 0.0, out);
            return;
        }
        let span = &cd[j0 * ng..(j0 + p) * ng];
        la::gemv_n_sized(sized, ng, p, 1.0, span, &x[j0..j0 + p], 0.0, out);
    }

    /// `y = y + [C D]^T q` (`q` has `ng` entries, `y` has `nz`): `gemv_t(ng, nz, 1, cd, q, 1, y)`
    /// (the solver calls [`mul_t_add_k`](Self::mul_t_add_k) directly).
    #[cfg(test)]
    pub(crate) fn mul_t_add(&self, cd: &[f64], q: &[f64], y: &mut [f64]) {
        self.mul_t_add_k(false, self.nz, self.ng, cd, q, y);
    }

    /// [`mul_t_add`](Self::mul_t_add) inlined, `sized` as in [`mul_k`](Self::mul_k).
    #[inline(always)]
    pub(crate) fn mul_t_add_k(&self, sized: bool, nz: usize, ng: usize, cd: &[f64], q: &[f64], y: &mut [f64]) {
        let (p, j0) = (self.p, self.j0);
        if !self.compact(&q[..ng]) {
            la::gemv_t_sized(sized, ng, nz, 1.0, cd, q, 1.0, y);
            return;
        }
        // A zero column's entry: `1 * y + 1 * (+0)`, as the dense kernel computes it.
        for v in y[..nz].iter_mut() {
            *v = 1.0 * *v + 1.0 * 0.0;
        }
        // The span's entries were just rewritten as `y + 0`; the dense kernel computes
        // `1 * y + 1 * d` from the original `y`. Both agree: `(y + 0) + d == y + d` for every
        // `d` that is not `-0`, and a dot product is never `-0`.
        let span = &cd[j0 * ng..(j0 + p) * ng];
        la::gemv_t_sized(sized, ng, p, 1.0, span, q, 1.0, &mut y[j0..j0 + p]);
    }

    /// `c += [C D]^T diag(w) [C D]` (`c` is `nz x nz`): `syrk_tn_diag(nz, ng, cd, w, c)`;
    /// `scratch` (any contents) holds the span's `p x p` block if it is long enough, else the
    /// dense kernel is used.
    /// (the solver calls [`syrk_diag_k`](Self::syrk_diag_k) directly)
    #[cfg(test)]
    pub(crate) fn syrk_diag(&self, cd: &[f64], w: &[f64], c: &mut [f64], scratch: &mut [f64]) {
        self.syrk_diag_k(false, self.nz, self.ng, cd, w, c, scratch);
    }

    /// [`syrk_diag`](Self::syrk_diag) inlined, `sized` as in [`mul_k`](Self::mul_k).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn syrk_diag_k(&self, sized: bool, nz: usize, ng: usize, cd: &[f64], w: &[f64], c: &mut [f64], scratch: &mut [f64]) {
        let (p, j0) = (self.p, self.j0);
        if p * p > scratch.len() || !self.compact(&w[..ng]) {
            if sized {
                la::syrk_tn_diag_k(nz, ng, cd, w, c);
            } else {
                la::syrk_tn_diag(nz, ng, cd, w, c);
            }
            return;
        }
        // Every entry of the dense product receives one dot product, `+0` for a zero column;
        // `(c + 0) + v == c + v` as above.
        for v in c[..nz * nz].iter_mut() {
            *v += 0.0;
        }
        if p == 0 {
            return;
        }
        let tc = &mut scratch[..p * p];
        tc.iter_mut().for_each(|v| *v = 0.0);
        // `0 + v == v` exactly (v is never -0), so tc holds the dot products themselves.
        if sized {
            la::syrk_tn_diag_k(p, ng, self.span(cd), w, tc);
        } else {
            la::syrk_tn_diag(p, ng, self.span(cd), w, tc);
        }
        for (b, tcol) in tc.chunks_exact(p).enumerate() {
            let ccol = &mut c[(j0 + b) * nz + j0..(j0 + b) * nz + j0 + p];
            for (cv, tv) in ccol.iter_mut().zip(tcol) {
                *cv += *tv;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec;
    use alloc::vec::Vec;

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn compact_products_match_the_dense_kernels_bit_for_bit() {
        // Zero columns in various places (none, some, all), signed zeros in the outputs, and
        // zero entries inside nonzero columns; then non-finite operands (dense fallback).
        let (ng, nz) = (5, 7);
        let patterns: [&[usize]; 7] = [&[], &[1, 3, 4, 5, 6], &[0, 6], &[0, 1, 2, 3, 4, 5, 6], &[2], &[0, 1, 5, 6], &[0, 1, 2, 4]];
        for zero in patterns {
            let mut cd: Vec<f64> = (0..ng * nz).map(|v| ((v * 37 % 23) as f64) * 0.11 - 1.2).collect();
            cd[3] = 0.0;
            cd[ng + 1] = -0.0;
            for &j in zero {
                for i in 0..ng {
                    cd[i + j * ng] = if i % 2 == 0 { 0.0 } else { -0.0 };
                }
            }
            let mut rows = RowCols::new(ng, nz);
            rows.load(&cd);
            let x: Vec<f64> = (0..nz).map(|v| 0.3 - v as f64 * 0.7).collect();
            let q: Vec<f64> = (0..ng).map(|v| 1.1 - v as f64 * 0.45).collect();
            let w: Vec<f64> = (0..ng).map(|v| 0.2 + v as f64 * 3.1).collect();
            let y0: Vec<f64> = (0..nz).map(|v| if v % 3 == 0 { -0.0 } else { v as f64 * 0.25 - 0.5 }).collect();
            let c0: Vec<f64> = (0..nz * nz).map(|v| if v % 4 == 0 { -0.0 } else { (v % 9) as f64 * 0.5 - 2.0 }).collect();
            for (xs, qs, ws) in [(x.clone(), q.clone(), w.clone()), {
                let (mut xn, mut qn, mut wn) = (x.clone(), q.clone(), w.clone());
                xn[zero.first().copied().unwrap_or(0)] = f64::INFINITY;
                qn[1] = f64::NAN;
                wn[2] = f64::INFINITY;
                (xn, qn, wn)
            }] {
                let (mut a, mut b, mut b_sized) = (vec![7.0; ng], vec![7.0; ng], vec![7.0; ng]);
                la::gemv_n(ng, nz, 1.0, &cd, &xs, 0.0, &mut a);
                rows.mul(&cd, &xs, &mut b);
                rows.mul_k(true, nz, ng, &cd, &xs, &mut b_sized);
                assert_eq!(bits(&a), bits(&b));
                assert_eq!(bits(&a), bits(&b_sized));
                let (mut a, mut b, mut b_sized) = (y0.clone(), y0.clone(), y0.clone());
                la::gemv_t(ng, nz, 1.0, &cd, &qs, 1.0, &mut a);
                rows.mul_t_add(&cd, &qs, &mut b);
                rows.mul_t_add_k(true, nz, ng, &cd, &qs, &mut b_sized);
                assert_eq!(bits(&a), bits(&b));
                assert_eq!(bits(&a), bits(&b_sized));
                let (mut a, mut b) = (c0.clone(), c0.clone());
                la::syrk_tn_diag(nz, ng, &cd, &ws, &mut a);
                rows.syrk_diag(&cd, &ws, &mut b, &mut vec![f64::NAN; nz * nz]);
                let mut c_sized = c0.clone();
                rows.syrk_diag_k(true, nz, ng, &cd, &ws, &mut c_sized, &mut vec![f64::NAN; nz * nz]);
                assert_eq!(bits(&a), bits(&c_sized));
                let mut c_short = c0.clone();
                rows.syrk_diag(&cd, &ws, &mut c_short, &mut [f64::NAN; 1]);
                assert_eq!(bits(&a), bits(&c_short));
                assert_eq!(bits(&a), bits(&b));
            }
        }
    }
}
