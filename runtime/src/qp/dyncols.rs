//! The cost-to-go product `P [A B]` of the Riccati recursion with the unit columns of `[A B]`
//! taken as copies.
//!
//! A column of `[A B]` that is a unit vector `e_l` (exactly one entry `1`, the others `+-0`)
//! is common in the discretised models of an optimal control problem: a state that no
//! derivative depends on (canal-bench / the planner model: the position `x`, `y` and the path
//! progress `theta`, 3 of 11 columns) maps to itself. When a solve starts, these columns are
//! listed; the explicit cost-to-go product `Pab = P [A B]` (`gemm_nn`, taken in most stages)
//! then copies `0 + P[:, l]` for such a column instead of forming `P e_l`.
//!
//! Bit for bit this is what the dense kernel computes: with `P` finite the other products are
//! `+-0`, the kernel's sum starts at `+0` and is never `-0` (a sum of two numbers is `-0` only
//! when both are), so each `+-0` term leaves it unchanged and the one term `P[i, l] * 1` gives
//! `0 + P[i, l]` (which turns `-0` into `+0`, as the dense sum does). With a non-finite `P`
//! the dense product would turn a `0 * inf` into NaN, so the dense kernel runs then.
//!
//! Measured and left out (callgrind, canal-bench-v1): the same copies in `[A B]^T x` (the
//! Riccati vector pass and the residuals) and in the rows of `[A B]^T Pab`: at 7 x 11 the
//! bookkeeping (finiteness test, split calls, the copy loop) cost more than the 40-60
//! instructions a call saved.

use super::data::all_finite;
use crate::linalg as la;
use crate::mem::Arena;

/// No unit column (entry of [`UnitCols::row`]).
const GENERAL: usize = usize::MAX;

/// The unit columns of a stage's `[A B]` (`nx x nz`, column-major), found when a solve starts.
#[derive(Debug)]
pub(crate) struct UnitCols<'a> {
    nx: usize,
    nz: usize,
    /// For each column, the row of its `1` if it is a unit column, else `GENERAL`.
    row: &'a mut [usize],
    /// The other columns, ascending (the first `n_gen` entries).
    gen: &'a mut [usize],
    n_gen: usize,
    /// The runs of consecutive other columns as (first column, length) pairs (the first
    /// `2 n_runs` entries).
    runs: &'a mut [usize],
    n_runs: usize,
}

impl<'a> UnitCols<'a> {
    /// Memory for a stage with `nz` columns (`nx = 0`: the terminal stage, no dynamics).
    pub(crate) fn new(a: &mut Arena<'a>, nx: usize, nz: usize) -> Self {
        let cols = if nx == 0 { 0 } else { nz };
        UnitCols { nx, nz: cols, row: a.slice(cols, GENERAL), gen: a.slice(cols, 0usize), n_gen: cols, runs: a.slice(cols + 1, 0usize), n_runs: 0 }
    }

    /// Finds the unit columns of `ab` (the stage's `[A B]`, finite: the data is checked
    /// before a solve starts).
    pub(crate) fn load(&mut self, ab: &[f64]) {
        let (nx, nz) = (self.nx, self.nz);
        self.n_gen = 0;
        self.n_runs = 0;
        if nx == 0 {
            return;
        }
        for (j, col) in ab[..nx * nz].chunks_exact(nx).enumerate() {
            let mut one = GENERAL;
            let mut unit = true;
            for (i, v) in col.iter().enumerate() {
                if *v == 1.0 && one == GENERAL {
                    one = i;
                } else if *v != 0.0 {
                    unit = false;
                    break;
                }
            }
            if unit && one != GENERAL {
                self.row[j] = one;
            } else {
                self.row[j] = GENERAL;
                self.gen[self.n_gen] = j;
                self.n_gen += 1;
                if self.n_runs > 0 && {
                    let r = 2 * (self.n_runs - 1);
                    self.runs[r] + self.runs[r + 1] == j
                } {
                    self.runs[2 * (self.n_runs - 1) + 1] += 1;
                } else {
                    self.runs[2 * self.n_runs] = j;
                    self.runs[2 * self.n_runs + 1] = 1;
                    self.n_runs += 1;
                }
            }
        }
    }

    /// The explicit cost-to-go product of the Riccati recursion: `pab = P [A B]` and
    /// `hc += [A B]^T pab` (`gemm_nn(nx, nz, nx, 1, p, ab, 0, pab)` then
    /// `gemm_tn_sym(nz, nx, ab, pab, hc)`, `pab` bit for bit that of the dense `gemm_nn`).
    pub(crate) fn cost_to_go(&self, p: &[f64], ab: &[f64], pab: &mut [f64], hc: &mut [f64]) {
        let (nx, nz) = (self.nx, self.nz);
        if self.n_gen == self.nz || self.n_gen == 0 {
            la::gemm_nn(nx, nz, nx, 1.0, p, ab, 0.0, pab);
        } else {
            for r in 0..self.n_runs {
                let (j0, len) = (self.runs[2 * r], self.runs[2 * r + 1]);
                la::gemm_nn(nx, len, nx, 1.0, p, &ab[j0 * nx..(j0 + len) * nx], 0.0, &mut pab[j0 * nx..(j0 + len) * nx]);
            }
            // A non-finite entry in row i of `P` makes row i of every dense column of `pab`
            // non-finite (the product with it is infinite or NaN, and a sum with an infinite
            // or NaN term is never finite): one dense column that is finite shows `P` finite,
            // and the copies are then exact.
            let j0 = self.runs[0];
            if all_finite(&pab[j0 * nx..(j0 + 1) * nx]) {
                for (j, &l) in self.row.iter().enumerate() {
                    if l != GENERAL {
                        for (d, s) in pab[j * nx..(j + 1) * nx].iter_mut().zip(&p[l * nx..(l + 1) * nx]) {
                            *d = 0.0 + *s;
                        }
                    }
                }
            } else {
                la::gemm_nn(nx, nz, nx, 1.0, p, ab, 0.0, pab);
            }
        }
        la::gemm_tn_sym(nz, nx, ab, pab, hc);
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
    fn unit_column_products_match_the_dense_kernels_bit_for_bit() {
        // Unit columns in various places (none, some, all), signed zeros in them and in the
        // outputs, near-unit columns that are not unit; then non-finite operands (dense path).
        let (nx, nu) = (7, 4);
        let nz = nx + nu;
        let patterns: [&[(usize, usize)]; 6] = [&[], &[(0, 0), (1, 1), (6, 6)], &[(0, 3), (10, 6)], &[(2, 2)], &[(1, 0), (2, 1), (3, 2), (4, 3), (5, 4), (6, 5), (7, 6), (8, 0), (9, 1), (10, 2), (0, 4)], &[(5, 5), (6, 6), (7, 0)]];
        let mut bufs = vec![0u8; 4096];
        for (pi, unit) in patterns.iter().enumerate() {
            let mut ab: Vec<f64> = (0..nx * nz).map(|v| ((v * 37 % 23) as f64) * 0.11 - 1.2).collect();
            ab[3] = 0.0;
            ab[nx + 1] = -0.0;
            for &(j, l) in unit.iter() {
                for i in 0..nx {
                    ab[i + j * nx] = if i == l { 1.0 } else if (i + pi) % 2 == 0 { 0.0 } else { -0.0 };
                }
            }
            if pi == 3 {
                // two ones: not a unit column
                for i in 0..nx {
                    ab[i + 9 * nx] = if i == 4 || i == 0 { 1.0 } else { 0.0 };
                }
            }
            let mut arena = Arena::new(&mut bufs);
            let mut uc = UnitCols::new(&mut arena, nx, nz);
            uc.load(&ab);
            assert_eq!(uc.nz - uc.n_gen, unit.iter().map(|u| u.0).collect::<alloc::collections::BTreeSet<_>>().len());
            let mut p: Vec<f64> = (0..nx * nx).map(|v| ((v * 13 % 17) as f64) * 0.3 - 2.0).collect();
            la::symmetrize(nx, &mut p);
            p[2 + 2 * nx] = -0.0;
            p[1 + 4 * nx] = 0.0;
            p[4 + nx] = -0.0;
            let c0: Vec<f64> = (0..nz * nz).map(|v| if v % 4 == 0 { -0.0 } else { (v % 9) as f64 * 0.5 - 2.0 }).collect();
            for bad in 0..4 {
                let mut ps = p.clone();
                match bad {
                    1 => ps[0] = f64::INFINITY,
                    2 => ps[3 + 5 * nx] = f64::NAN,
                    3 => ps[1] = 1e308,
                    _ => {}
                }
                let (mut a, mut b) = (c0.clone(), c0.clone());
                let (mut pa, mut pb) = (vec![f64::NAN; nx * nz], vec![f64::NAN; nx * nz]);
                la::gemm_nn(nx, nz, nx, 1.0, &ps, &ab, 0.0, &mut pa);
                la::gemm_tn_sym(nz, nx, &ab, &pa, &mut a);
                uc.cost_to_go(&ps, &ab, &mut pb, &mut b);
                assert_eq!(bits(&pa), bits(&pb), "pattern {pi} bad {bad}");
                assert_eq!(bits(&a), bits(&b), "pattern {pi} bad {bad}");
            }
        }
    }
}
