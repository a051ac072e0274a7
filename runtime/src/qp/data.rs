//! The QP data of one stage as the solver holds it: slices of the solver's memory block.
//!
//! The SQP assembles its QP here directly from the kernel outputs (the Jacobians are written
//! into `[A B]` and `[C D]`, which are contiguous in column-major order: `A` is the first
//! `nx` columns of `[A B]`), and the interior-point method reads it in place.

use super::QpError;
#[cfg(feature = "alloc")]
use super::QpStage;
use crate::kernel::SoftPenalty;
use crate::mem::Arena;

/// Data of one stage (see [`QpStage`] for the meaning of each field).
#[derive(Debug)]
#[cfg_attr(not(feature = "alloc"), allow(dead_code))]
pub(crate) struct StageData<'a> {
    pub(crate) nx: usize,
    pub(crate) nu: usize,
    pub(crate) ng: usize,
    /// `nx + nu`.
    pub(crate) nz: usize,
    /// Hessian of `[x; u]`, nz x nz.
    pub(crate) h: &'a mut [f64],
    /// Gradient, nz.
    pub(crate) g: &'a mut [f64],
    /// `[A B]`, nx x nz (empty at N).
    pub(crate) ab: &'a mut [f64],
    /// Dynamics offset (empty at N).
    pub(crate) bvec: &'a mut [f64],
    /// `[C D]`, ng x nz.
    pub(crate) cd: &'a mut [f64],
    pub(crate) lg: &'a mut [f64],
    pub(crate) ug: &'a mut [f64],
    pub(crate) lbx: &'a mut [f64],
    pub(crate) ubx: &'a mut [f64],
    pub(crate) lbu: &'a mut [f64],
    pub(crate) ubu: &'a mut [f64],
    pub(crate) soft: &'a mut [Option<SoftPenalty>],
}

impl<'a> StageData<'a> {
    pub(crate) fn new(a: &mut Arena<'a>, nx: usize, nu: usize, ng: usize, terminal: bool) -> Self {
        let nz = nx + nu;
        let nxd = if terminal { 0 } else { nx };
        StageData {
            nx,
            nu,
            ng,
            nz,
            h: a.zeros(nz * nz),
            g: a.zeros(nz),
            ab: a.zeros(nxd * nz),
            bvec: a.zeros(nxd),
            cd: a.zeros(ng * nz),
            lg: a.slice(ng, f64::NEG_INFINITY),
            ug: a.slice(ng, f64::INFINITY),
            lbx: a.slice(nx, f64::NEG_INFINITY),
            ubx: a.slice(nx, f64::INFINITY),
            lbu: a.slice(nu, f64::NEG_INFINITY),
            ubu: a.slice(nu, f64::INFINITY),
            soft: a.slice(ng, None),
        }
    }

    /// `(A, B)` as separate column-major blocks of `[A B]`.
    pub(crate) fn a_b_mut(&mut self) -> (&mut [f64], &mut [f64]) {
        let nxd = self.bvec.len();
        self.ab.split_at_mut(nxd * self.nx)
    }
    /// `(C, D)` as separate column-major blocks of `[C D]`.
    pub(crate) fn c_d_mut(&mut self) -> (&mut [f64], &mut [f64]) {
        self.cd.split_at_mut(self.ng * self.nx)
    }
    /// `A` (nx x nx).
    pub(crate) fn a(&self) -> &[f64] {
        &self.ab[..self.bvec.len() * self.nx]
    }
    /// `B` (nx x nu).
    pub(crate) fn b(&self) -> &[f64] {
        &self.ab[self.bvec.len() * self.nx..]
    }
    /// `C` (ng x nx).
    pub(crate) fn c(&self) -> &[f64] {
        &self.cd[..self.ng * self.nx]
    }
    /// `D` (ng x nu).
    pub(crate) fn d(&self) -> &[f64] {
        &self.cd[self.ng * self.nx..]
    }

    /// Checks the shape of an owned stage against this one.
    #[cfg(feature = "alloc")]
    pub(crate) fn check_shape(&self, k: usize, s: &QpStage) -> Result<(), QpError> {
        let dim = |what: &'static str, expected: usize, got: usize| {
            if expected == got {
                Ok(())
            } else {
                Err(QpError::Dimension { stage: k, what, expected, got })
            }
        };
        let (nx, nu, ng, nz) = (self.nx, self.nu, self.ng, self.nz);
        let nxd = self.bvec.len();
        dim("nu", nu, s.nu)?;
        dim("ng", ng, s.ng)?;
        dim("h", nz * nz, s.h.len())?;
        dim("g", nz, s.g.len())?;
        dim("a", nxd * nx, s.a.len())?;
        dim("b", nxd * nu, s.b.len())?;
        dim("bvec", nxd, s.bvec.len())?;
        dim("c", ng * nx, s.c.len())?;
        dim("d", ng * nu, s.d.len())?;
        dim("lg", ng, s.lg.len())?;
        dim("ug", ng, s.ug.len())?;
        dim("lbx", nx, s.lbx.len())?;
        dim("ubx", nx, s.ubx.len())?;
        dim("lbu", nu, s.lbu.len())?;
        dim("ubu", nu, s.ubu.len())?;
        dim("soft", ng, s.soft.len())
    }

    /// Copies an owned stage in (shapes checked by `check_shape`).
    #[cfg(feature = "alloc")]
    pub(crate) fn load(&mut self, s: &QpStage) {
        self.h.copy_from_slice(&s.h);
        self.g.copy_from_slice(&s.g);
        let (a, b) = self.a_b_mut();
        a.copy_from_slice(&s.a);
        b.copy_from_slice(&s.b);
        self.bvec.copy_from_slice(&s.bvec);
        let (c, d) = self.c_d_mut();
        c.copy_from_slice(&s.c);
        d.copy_from_slice(&s.d);
        self.lg.copy_from_slice(&s.lg);
        self.ug.copy_from_slice(&s.ug);
        self.lbx.copy_from_slice(&s.lbx);
        self.ubx.copy_from_slice(&s.ubx);
        self.lbu.copy_from_slice(&s.lbu);
        self.ubu.copy_from_slice(&s.ubu);
        self.soft.copy_from_slice(&s.soft);
    }

    /// An owned copy (for diagnostics and snapshots).
    #[cfg(feature = "alloc")]
    pub(crate) fn to_owned_stage(&self) -> QpStage {
        QpStage {
            nu: self.nu,
            ng: self.ng,
            h: self.h.to_vec(),
            g: self.g.to_vec(),
            a: self.a().to_vec(),
            b: self.b().to_vec(),
            bvec: self.bvec.to_vec(),
            c: self.c().to_vec(),
            d: self.d().to_vec(),
            lg: self.lg.to_vec(),
            ug: self.ug.to_vec(),
            lbx: self.lbx.to_vec(),
            ubx: self.ubx.to_vec(),
            lbu: self.lbu.to_vec(),
            ubu: self.ubu.to_vec(),
            soft: self.soft.to_vec(),
        }
    }

    /// NaN or infinity in the matrices and vectors; NaN (or the wrong infinity) in bounds;
    /// non-finite or negative-`l2` soft penalties.
    pub(crate) fn check_finite(&self, k: usize) -> Result<(), QpError> {
        // The branch-free `all_finite` first; the position only when it finds something.
        let fin = |what: &'static str, data: &[f64]| match all_finite(data) {
            true => Ok(()),
            false => match data.iter().position(|v| !v.is_finite()) {
                Some(index) => Err(QpError::NonFinite { stage: k, what, index }),
                None => Ok(()),
            },
        };
        fin("h", self.h)?;
        fin("g", self.g)?;
        fin("a", self.a())?;
        fin("b", self.b())?;
        fin("bvec", self.bvec)?;
        fin("c", self.c())?;
        fin("d", self.d())?;
        // A lower bound may be -inf, an upper bound +inf; NaN and the other infinity are errors.
        let lower = |what: &'static str, data: &[f64]| match data.iter().position(|v| v.is_nan() || *v == f64::INFINITY) {
            Some(index) => Err(QpError::NonFinite { stage: k, what, index }),
            None => Ok(()),
        };
        let upper = |what: &'static str, data: &[f64]| match data.iter().position(|v| v.is_nan() || *v == f64::NEG_INFINITY) {
            Some(index) => Err(QpError::NonFinite { stage: k, what, index }),
            None => Ok(()),
        };
        lower("lbx", self.lbx)?;
        upper("ubx", self.ubx)?;
        lower("lbu", self.lbu)?;
        upper("ubu", self.ubu)?;
        lower("lg", self.lg)?;
        upper("ug", self.ug)?;
        for (index, p) in self.soft.iter().enumerate() {
            if let Some(p) = p {
                if !(p.l1.is_finite() && p.l2.is_finite()) {
                    return Err(QpError::NonFinite { stage: k, what: "soft", index });
                }
                if p.l2 < 0.0 {
                    return Err(QpError::NegativePenalty { stage: k, index });
                }
            }
        }
        Ok(())
    }
}

/// Whether every entry is finite: `v - v` is `+0` exactly for a finite `v` and NaN for an
/// infinity or a NaN, so the sums are `0` exactly iff all are finite (four independent sums,
/// no branch per entry: about half the instructions of a `position` scan).
#[allow(clippy::eq_op)] // `v - v` is the point: 0 or NaN
fn all_finite(data: &[f64]) -> bool {
    let mut acc = [0.0f64; 4];
    let mut chunks = data.chunks_exact(4);
    for c in &mut chunks {
        for (a, v) in acc.iter_mut().zip(c) {
            *a += v - v;
        }
    }
    for v in chunks.remainder() {
        acc[0] += v - v;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) == 0.0
}

#[cfg(test)]
mod tests {
    use super::all_finite;

    #[test]
    fn all_finite_finds_every_non_finite_entry() {
        for len in 0..11 {
            let base: std::vec::Vec<f64> = (0..len).map(|i| (i as f64 - 3.5) * 1e300).collect();
            assert!(all_finite(&base), "len {len}");
            for pos in 0..len {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let mut v = base.clone();
                    v[pos] = bad;
                    assert!(!all_finite(&v), "len {len} pos {pos} {bad}");
                }
            }
        }
        assert!(all_finite(&[f64::MAX, -f64::MAX, f64::MIN_POSITIVE, -0.0, 5e-324]));
    }
}
