//! Small dense column-major kernels for the QP and the SQP.
//!
//! Every matrix is a slice holding an `r x c` matrix column by column with leading dimension
//! `r` (entry `(i, j)` at `i + j * r`). Nothing allocates, nothing needs `std`. The sizes here
//! are the stage sizes of an optimal control problem (tens), so plain loops ordered for
//! column-major access beat anything clever; lengths are checked once with `debug_assert!`
//! and callers (which validate user shapes first) guarantee them.

use crate::math;

/// `|x|` without relying on `std`.
#[inline(always)]
pub fn abs(x: f64) -> f64 {
    f64::from_bits(x.to_bits() & !(1u64 << 63))
}

/// `max(init, v_0, v_1, ...)` as a chain of `f64::max` gives it when `init` is not NaN: NaN
/// entries are passed over. A maximum does not depend on the order it is taken in (up to the
/// sign of a zero result), so four lanes run side by side (`a > m ? a : m` is one `maxpd`).
#[inline(always)]
pub(crate) fn max_of(init: f64, v: &[f64]) -> f64 {
    max_by(init, v, |x| x)
}

/// `max(init, |v_0|, |v_1|, ...)`, as [`max_of`].
#[inline(always)]
pub(crate) fn max_abs(init: f64, v: &[f64]) -> f64 {
    max_by(init, v, abs)
}

#[inline(always)]
fn max_by(init: f64, v: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    max_map(init, v.len(), |i| f(v[i]))
}

/// `max(init, f(0), ..., f(n - 1))`, as [`max_of`] (`f` is inlined into four lanes).
#[inline(always)]
pub(crate) fn max_map(init: f64, n: usize, f: impl Fn(usize) -> f64) -> f64 {
    let pick = |m: f64, x: f64| if x > m { x } else { m };
    let mut acc = [init; 4];
    let mut i = 0;
    while i + 4 <= n {
        for (l, a) in acc.iter_mut().enumerate() {
            *a = pick(*a, f(i + l));
        }
        i += 4;
    }
    let mut m = pick(pick(acc[0], acc[1]), pick(acc[2], acc[3]));
    while i < n {
        m = pick(m, f(i));
        i += 1;
    }
    m
}

/// `y = beta * y + alpha * A x`, `A` is `m x n`.
#[inline]
pub fn gemv_n(m: usize, n: usize, alpha: f64, a: &[f64], x: &[f64], beta: f64, y: &mut [f64]) {
    // small row counts (state / input dimensions) get a copy with `m` known at compile time:
    // the same operations in the same order, without the loop and bounds overhead
    match m {
        #[cfg(feature = "fixed-size-kernels")]
        4 => gemv_n_any::<false>(4, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        5 => gemv_n_any::<false>(5, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        6 => gemv_n_any::<false>(6, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        7 => gemv_n_any::<false>(7, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        8 => gemv_n_any::<false>(8, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        9 => gemv_n_any::<false>(9, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        10 => gemv_n_any::<false>(10, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        11 => gemv_n_any::<false>(11, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        12 => gemv_n_any::<false>(12, n, alpha, a, x, beta, y),
        _ => gemv_n_any::<false>(m, n, alpha, a, x, beta, y),
    }
}

/// [`gemv_n`] (inlined into each call with a constant `m`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn gemv_n_k(m: usize, n: usize, alpha: f64, a: &[f64], x: &[f64], beta: f64, y: &mut [f64]) {
    gemv_n_any::<true>(m, n, alpha, a, x, beta, y)
}

/// [`gemv_n_k`] with (`LOCAL`) or without the local copy of `y`: the sized iteration takes the
/// copy, the general dispatchers (the general iteration, the exported firmware library) keep
/// the compact code without it.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gemv_n_any<const LOCAL: bool>(m: usize, n: usize, alpha: f64, a: &[f64], x: &[f64], beta: f64, y: &mut [f64]) {
    debug_assert!(a.len() >= m * n && x.len() >= n && y.len() >= m);
    if LOCAL && m <= GEMV_LOCAL_MAX {
        // `y` on a local copy, which lives in registers: the compiler cannot prove `y` apart
        // from `a` and `x` (views of one block), so on `y` itself every column pass stores
        // and reloads it. Each entry receives the same operations in the same order. (Written
        // out, not through `on_local`: through the closure the copy was not kept in registers,
        // 76.0 M -> 94.9 M instructions in the bench's QP.)
        let mut v = [0.0f64; GEMV_LOCAL_MAX];
        let v = &mut v[..m];
        v.copy_from_slice(&y[..m]);
        gemv_n_body(m, n, alpha, a, x, beta, v);
        y[..m].copy_from_slice(v);
    } else {
        gemv_n_body(m, n, alpha, a, x, beta, y);
    }
}

/// Longest `y` [`gemv_n_k`] works on as a local copy (a stage's rows).
const GEMV_LOCAL_MAX: usize = 16;

/// `f(v)` on a local copy of `v` when `LOCAL` and `v` has at most [`GEMV_LOCAL_MAX`] entries
/// (see [`gemv_n_any`]), on `v` itself otherwise.
#[inline(always)]
fn on_local<const LOCAL: bool>(v: &mut [f64], f: impl FnOnce(&mut [f64])) {
    let n = v.len();
    if LOCAL && n <= GEMV_LOCAL_MAX {
        let mut buf = [0.0f64; GEMV_LOCAL_MAX];
        let copy = &mut buf[..n];
        copy.copy_from_slice(v);
        f(copy);
        v.copy_from_slice(copy);
    } else {
        f(v)
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gemv_n_body(m: usize, n: usize, alpha: f64, a: &[f64], x: &[f64], beta: f64, y: &mut [f64]) {
    let y = &mut y[..m];
    if beta == 0.0 {
        y.iter_mut().for_each(|v| *v = 0.0);
    } else if beta != 1.0 {
        y.iter_mut().for_each(|v| *v *= beta);
    }
    if m == 0 {
        return;
    }
    let (a, x) = (&a[..m * n], &x[..n]);
    // Four columns per pass over y: each y_i still receives its column terms one by one in
    // column order (the same roundings as one column per pass), with a quarter of the loads
    // and stores of y.
    let mut cols = a.chunks_exact(4 * m);
    let mut xs = x.chunks_exact(4);
    for (block, xj) in (&mut cols).zip(&mut xs) {
        let (c0, rest) = block.split_at(m);
        let (c1, rest) = rest.split_at(m);
        let (c2, c3) = rest.split_at(m);
        let (s0, s1, s2, s3) = (alpha * xj[0], alpha * xj[1], alpha * xj[2], alpha * xj[3]);
        for ((((yi, &a0), &a1), &a2), &a3) in y.iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
            let mut v = *yi;
            v += a0 * s0;
            v += a1 * s1;
            v += a2 * s2;
            v += a3 * s3;
            *yi = v;
        }
    }
    // The last 1-3 columns in one pass (each y_i again gets them one by one in column order).
    let (rest, xr) = (cols.remainder(), xs.remainder());
    match xr.len() {
        3 => {
            let (c0, rest) = rest.split_at(m);
            let (c1, c2) = rest.split_at(m);
            let (s0, s1, s2) = (alpha * xr[0], alpha * xr[1], alpha * xr[2]);
            for (((yi, &a0), &a1), &a2) in y.iter_mut().zip(c0).zip(c1).zip(c2) {
                let mut v = *yi;
                v += a0 * s0;
                v += a1 * s1;
                v += a2 * s2;
                *yi = v;
            }
        }
        2 => {
            let (c0, c1) = rest.split_at(m);
            let (s0, s1) = (alpha * xr[0], alpha * xr[1]);
            for ((yi, &a0), &a1) in y.iter_mut().zip(c0).zip(c1) {
                let mut v = *yi;
                v += a0 * s0;
                v += a1 * s1;
                *yi = v;
            }
        }
        1 => {
            let s0 = alpha * xr[0];
            for (yi, &a0) in y.iter_mut().zip(rest) {
                *yi += a0 * s0;
            }
        }
        _ => {}
    }
}

/// `x . y` over `x.len()` entries with four independent partial sums (the products of a
/// stage-sized dot product overlap instead of waiting on one another).
#[inline(always)]
pub fn dot(x: &[f64], y: &[f64]) -> f64 {
    let y = &y[..x.len()];
    // The four partial sums as one array: lane l of every chunk goes to sum l, which the
    // compiler maps onto SIMD lanes (the roundings are those of four scalar sums).
    let mut acc = [0.0f64; 4];
    let mut xc = x.chunks_exact(4);
    let mut yc = y.chunks_exact(4);
    for (p, q) in (&mut xc).zip(&mut yc) {
        for l in 0..4 {
            acc[l] += p[l] * q[l];
        }
    }
    let mut s0 = acc[0];
    for (p, q) in xc.remainder().iter().zip(yc.remainder()) {
        s0 += p * q;
    }
    (s0 + acc[1]) + (acc[2] + acc[3])
}

/// `(x0 . y, x1 . y)` over `y.len()` entries, each summed exactly as [`dot`] sums it (two
/// dot products sharing `y`: one pass over `y`, twice the independent work per load).
#[inline(always)]
pub fn dot2(x0: &[f64], x1: &[f64], y: &[f64]) -> (f64, f64) {
    let k = y.len();
    let (x0, x1) = (&x0[..k], &x1[..k]);
    let mut a0 = [0.0f64; 4];
    let mut a1 = [0.0f64; 4];
    let mut yc = y.chunks_exact(4);
    let mut c0 = x0.chunks_exact(4);
    let mut c1 = x1.chunks_exact(4);
    for ((q, p0), p1) in (&mut yc).zip(&mut c0).zip(&mut c1) {
        for l in 0..4 {
            a0[l] += p0[l] * q[l];
            a1[l] += p1[l] * q[l];
        }
    }
    let (mut s0, mut t0) = (a0[0], a1[0]);
    for ((q, p0), p1) in yc.remainder().iter().zip(c0.remainder()).zip(c1.remainder()) {
        s0 += p0 * q;
        t0 += p1 * q;
    }
    ((s0 + a0[1]) + (a0[2] + a0[3]), (t0 + a1[1]) + (a1[2] + a1[3]))
}

/// The `P x Q` dot products `xs[a] . ys[b]` over `ys[0].len()` entries (result `[b][a]`),
/// each summed exactly as [`dot`] sums it: a register block of a product `A^T B` in which
/// every load of a column chunk serves `P` (or `Q`) dot products.
#[inline(always)]
fn dot_block<const P: usize, const Q: usize>(xs: [&[f64]; P], ys: [&[f64]; Q]) -> [[f64; P]; Q] {
    let k = ys[0].len();
    // The four partial sums of every dot product as one four-lane vector under explicit
    // control (the auto-vectoriser shuffles lanes across the dot products).
    let mut acc = [[F4::zero(); P]; Q];
    let full = k - k % 4;
    let mut c = 0;
    while c < full {
        let mut xl = [F4::zero(); P];
        for a in 0..P {
            xl[a] = F4::load(&xs[a][c..c + 4]);
        }
        for b in 0..Q {
            let y = F4::load(&ys[b][c..c + 4]);
            for a in 0..P {
                acc[b][a] = acc[b][a].add_mul(xl[a], y);
            }
        }
        c += 4;
    }
    let mut out = [[0.0f64; P]; Q];
    if P * Q == 4 {
        // Four dot products: their partial sums transposed into one vector per lane, so the
        // tail terms and the final `(s0 + a1) + (a2 + a3)` of all four are lane-wise vector
        // operations (each lane's operations are those of the scalar form below).
        // entry e is (a, b) = (e % P, e / P)
        let [l0, l1, l2, l3] = F4::transpose([acc[0][0], acc[1 / P][1 % P], acc[2 / P][2 % P], acc[3 / P][3 % P]]);
        let mut s0 = l0;
        for r in full..k {
            let x = F4::set([xs[0][r], xs[1 % P][r], xs[2 % P][r], xs[3 % P][r]]);
            let y = F4::set([ys[0][r], ys[1 / P][r], ys[2 / P][r], ys[3 / P][r]]);
            s0 = s0.add_mul(x, y);
        }
        let [v0, v1, v2, v3] = s0.add(l1).add(l2.add(l3)).lanes();
        out[0][0] = v0;
        out[1 / P][1 % P] = v1;
        out[2 / P][2 % P] = v2;
        out[3 / P][3 % P] = v3;
        return out;
    }
    for b in 0..Q {
        for a in 0..P {
            let [a0, a1, a2, a3] = acc[b][a].lanes();
            let mut s0 = a0;
            for r in full..k {
                s0 += xs[a][r] * ys[b][r];
            }
            out[b][a] = (s0 + a1) + (a2 + a3);
        }
    }
    out
}

/// Four `f64` lanes with lane-wise IEEE operations: one AVX register where the build targets
/// a CPU with AVX (`.cargo/config.toml`), else two [`F2`]. Each lane's result is the scalar
/// operation's, bit for bit, in both forms (no fused multiply-add).
#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
#[derive(Clone, Copy)]
struct F4(core::arch::x86_64::__m256d);

#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
impl F4 {
    #[inline(always)]
    fn zero() -> Self {
        // SAFETY (every intrinsic of this impl): AVX is enabled at compile time (cfg above),
        // and the intrinsics only touch registers.
        F4(unsafe { core::arch::x86_64::_mm256_setzero_pd() })
    }
    /// The first four entries of `s` (`s.len() >= 4`).
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        F4(unsafe { core::arch::x86_64::_mm256_set_pd(s[3], s[2], s[1], s[0]) })
    }
    /// `self + x * y` lane by lane.
    #[inline(always)]
    fn add_mul(self, x: F4, y: F4) -> Self {
        use core::arch::x86_64::{_mm256_add_pd, _mm256_mul_pd};
        F4(unsafe { _mm256_add_pd(self.0, _mm256_mul_pd(x.0, y.0)) })
    }
    /// `self + x` lane by lane.
    #[inline(always)]
    fn add(self, x: F4) -> Self {
        F4(unsafe { core::arch::x86_64::_mm256_add_pd(self.0, x.0) })
    }
    /// The lanes `v`.
    #[inline(always)]
    fn set(v: [f64; 4]) -> Self {
        F4(unsafe { core::arch::x86_64::_mm256_set_pd(v[3], v[2], v[1], v[0]) })
    }
    /// The 4 x 4 transpose: lane `l` of result `i` is lane `i` of `v[l]`.
    #[inline(always)]
    fn transpose(v: [F4; 4]) -> [F4; 4] {
        use core::arch::x86_64::{_mm256_permute2f128_pd, _mm256_unpackhi_pd, _mm256_unpacklo_pd};
        unsafe {
            let (t0, t1) = (_mm256_unpacklo_pd(v[0].0, v[1].0), _mm256_unpackhi_pd(v[0].0, v[1].0));
            let (t2, t3) = (_mm256_unpacklo_pd(v[2].0, v[3].0), _mm256_unpackhi_pd(v[2].0, v[3].0));
            [
                F4(_mm256_permute2f128_pd::<0x20>(t0, t2)),
                F4(_mm256_permute2f128_pd::<0x20>(t1, t3)),
                F4(_mm256_permute2f128_pd::<0x31>(t0, t2)),
                F4(_mm256_permute2f128_pd::<0x31>(t1, t3)),
            ]
        }
    }
    #[inline(always)]
    fn lanes(self) -> [f64; 4] {
        use core::arch::x86_64::{_mm256_castpd256_pd128, _mm256_extractf128_pd, _mm_cvtsd_f64, _mm_unpackhi_pd};
        unsafe {
            let (lo, hi) = (_mm256_castpd256_pd128(self.0), _mm256_extractf128_pd::<1>(self.0));
            [_mm_cvtsd_f64(lo), _mm_cvtsd_f64(_mm_unpackhi_pd(lo, lo)), _mm_cvtsd_f64(hi), _mm_cvtsd_f64(_mm_unpackhi_pd(hi, hi))]
        }
    }
}

#[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
#[derive(Clone, Copy)]
struct F4([F2; 2]);

#[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
impl F4 {
    #[inline(always)]
    fn zero() -> Self {
        F4([F2::zero(); 2])
    }
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        F4([F2::load(&s[..2]), F2::load(&s[2..4])])
    }
    #[inline(always)]
    fn add_mul(self, x: F4, y: F4) -> Self {
        F4([self.0[0].add_mul(x.0[0], y.0[0]), self.0[1].add_mul(x.0[1], y.0[1])])
    }
    #[inline(always)]
    fn add(self, x: F4) -> Self {
        let (a, b) = (self.lanes(), x.lanes());
        Self::set([a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]])
    }
    #[inline(always)]
    fn set(v: [f64; 4]) -> Self {
        Self::load(&v)
    }
    #[inline(always)]
    fn transpose(v: [F4; 4]) -> [F4; 4] {
        let l = [v[0].lanes(), v[1].lanes(), v[2].lanes(), v[3].lanes()];
        let col = |i: usize| Self::set([l[0][i], l[1][i], l[2][i], l[3][i]]);
        [col(0), col(1), col(2), col(3)]
    }
    #[inline(always)]
    fn lanes(self) -> [f64; 4] {
        let ([a0, a1], [a2, a3]) = (self.0[0].lanes(), self.0[1].lanes());
        [a0, a1, a2, a3]
    }
}

/// Two `f64` lanes with lane-wise IEEE operations: SSE2 (part of every x86_64 CPU, so no
/// run-time dispatch) or two scalars elsewhere. Each lane's result is the scalar operation's,
/// bit for bit, on every machine: `acc + x * y` is a rounded product then a rounded sum (no
/// fused multiply-add).
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
#[cfg_attr(target_feature = "avx", allow(dead_code))]
#[derive(Clone, Copy)]
struct F2(core::arch::x86_64::__m128d);

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
#[cfg_attr(target_feature = "avx", allow(dead_code))]
impl F2 {
    #[inline(always)]
    fn zero() -> Self {
        // SAFETY (every intrinsic of this impl): SSE2 is enabled at compile time (cfg above),
        // and the intrinsics only touch registers.
        F2(unsafe { core::arch::x86_64::_mm_setzero_pd() })
    }
    /// The first two entries of `s` (`s.len() >= 2`).
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        F2(unsafe { core::arch::x86_64::_mm_set_pd(s[1], s[0]) })
    }
    /// `self + x * y` lane by lane.
    #[inline(always)]
    fn add_mul(self, x: F2, y: F2) -> Self {
        use core::arch::x86_64::{_mm_add_pd, _mm_mul_pd};
        F2(unsafe { _mm_add_pd(self.0, _mm_mul_pd(x.0, y.0)) })
    }
    #[inline(always)]
    fn lanes(self) -> [f64; 2] {
        use core::arch::x86_64::{_mm_cvtsd_f64, _mm_unpackhi_pd};
        unsafe { [_mm_cvtsd_f64(self.0), _mm_cvtsd_f64(_mm_unpackhi_pd(self.0, self.0))] }
    }
}

#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
#[derive(Clone, Copy)]
struct F2([f64; 2]);

#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
impl F2 {
    #[inline(always)]
    fn zero() -> Self {
        F2([0.0; 2])
    }
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        F2([s[0], s[1]])
    }
    #[inline(always)]
    fn add_mul(self, x: F2, y: F2) -> Self {
        F2([self.0[0] + x.0[0] * y.0[0], self.0[1] + x.0[1] * y.0[1]])
    }
    #[inline(always)]
    fn lanes(self) -> [f64; 2] {
        self.0
    }
}

/// [`gemv_n`], inlined with the caller's sizes when `inline_sizes` (a compile-time constant
/// where the sizes are: the kernel is then specialised to them); the same operations either way.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn gemv_n_sized(inline_sizes: bool, m: usize, n: usize, alpha: f64, a: &[f64], x: &[f64], beta: f64, y: &mut [f64]) {
    if inline_sizes {
        // (`m`, `n` are known to the compiler here where the caller's test implies them)
        gemv_n_k(m, n, alpha, a, x, beta, y)
    } else {
        gemv_n(m, n, alpha, a, x, beta, y)
    }
}

/// [`gemv_t`] as [`gemv_n_sized`] is [`gemv_n`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn gemv_t_sized(inline_sizes: bool, m: usize, n: usize, alpha: f64, a: &[f64], x: &[f64], beta: f64, y: &mut [f64]) {
    if inline_sizes {
        gemv_t_k(m, n, alpha, a, x, beta, y)
    } else {
        gemv_t(m, n, alpha, a, x, beta, y)
    }
}

/// `y = beta * y + alpha * A^T x`, `A` is `m x n` (so `x` has `m` entries, `y` has `n`).
#[inline]
pub fn gemv_t(m: usize, n: usize, alpha: f64, a: &[f64], x: &[f64], beta: f64, y: &mut [f64]) {
    // small dot lengths `m` get a compile-time-constant copy (same operations, as in `gemv_n`)
    match m {
        #[cfg(feature = "fixed-size-kernels")]
        4 => gemv_t_k(4, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        5 => gemv_t_k(5, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        6 => gemv_t_k(6, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        7 => gemv_t_k(7, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        8 => gemv_t_k(8, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        9 => gemv_t_k(9, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        10 => gemv_t_k(10, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        11 => gemv_t_k(11, n, alpha, a, x, beta, y),
        #[cfg(feature = "fixed-size-kernels")]
        12 => gemv_t_k(12, n, alpha, a, x, beta, y),
        _ => gemv_t_k(m, n, alpha, a, x, beta, y),
    }
}

/// [`gemv_t`] (inlined into each call with a constant `m`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn gemv_t_k(m: usize, n: usize, alpha: f64, a: &[f64], x: &[f64], beta: f64, y: &mut [f64]) {
    debug_assert!(a.len() >= m * n && x.len() >= m && y.len() >= n);
    let y = &mut y[..n];
    if m == 0 {
        for yj in y.iter_mut() {
            *yj = if beta == 0.0 { 0.0 } else { beta * *yj };
        }
        return;
    }
    gemv_t_dots(m, n, a, x, |j, d| {
        if let Some(yj) = y.get_mut(j) {
            *yj = if beta == 0.0 { alpha * d } else { beta * *yj + alpha * d };
        }
    });
}

/// The `n` dot products `a_j . x` of [`gemv_t_k`] (`m > 0`: the columns `a_j` of the `m x n`
/// matrix `a`), handed to `put(j, a_j . x)` in order of `j`: four columns per `dot_block`, then
/// a pair, then one, each summed as [`dot`] sums it.
#[inline(always)]
fn gemv_t_dots(m: usize, n: usize, a: &[f64], x: &[f64], mut put: impl FnMut(usize, f64)) {
    let x = &x[..m];
    let mut cols = a[..m * n].chunks_exact(4 * m);
    let mut j = 0;
    for quad in &mut cols {
        let (c0, rest) = quad.split_at(m);
        let (c1, rest) = rest.split_at(m);
        let (c2, c3) = rest.split_at(m);
        // dot(c_i, x): `dot` sums `x . col` and `col . x` alike (products commute).
        let [d] = dot_block([c0, c1, c2, c3], [x]);
        for dj in d {
            put(j, dj);
            j += 1;
        }
    }
    let mut cols = cols.remainder().chunks_exact(2 * m);
    for pair in &mut cols {
        let (c0, c1) = pair.split_at(m);
        let (d0, d1) = dot2(c0, c1, x);
        put(j, d0);
        put(j + 1, d1);
        j += 2;
    }
    for col in cols.remainder().chunks_exact(m) {
        put(j, dot(col, x));
        j += 1;
    }
}

/// `y = beta * base + alpha A^T x` (`beta != 0`): each entry as [`gemv_t_k`] forms it from a
/// `y` holding `base`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn gemv_t_into(m: usize, n: usize, alpha: f64, a: &[f64], x: &[f64], beta: f64, base: &[f64], y: &mut [f64]) {
    let (base, y) = (&base[..n], &mut y[..n]);
    if m == 0 {
        for (yj, bj) in y.iter_mut().zip(base) {
            *yj = beta * *bj;
        }
        return;
    }
    gemv_t_dots(m, n, a, x, |j, d| {
        if let (Some(yj), Some(bj)) = (y.get_mut(j), base.get(j)) {
            *yj = beta * *bj + alpha * d;
        }
    });
}

/// `y = base + alpha A^T x` (`A` is `m x n`): the operations of copying `base` into `y` and
/// [`gemv_t`] with `beta = 1`, without the copy.
#[inline]
pub fn gemv_t_from(m: usize, n: usize, alpha: f64, a: &[f64], x: &[f64], base: &[f64], y: &mut [f64]) {
    // small dot lengths get a compile-time-constant copy (same operations, as in `gemv_t`)
    match m {
        #[cfg(feature = "fixed-size-kernels")]
        4 => gemv_t_into(4, n, alpha, a, x, 1.0, base, y),
        #[cfg(feature = "fixed-size-kernels")]
        5 => gemv_t_into(5, n, alpha, a, x, 1.0, base, y),
        #[cfg(feature = "fixed-size-kernels")]
        6 => gemv_t_into(6, n, alpha, a, x, 1.0, base, y),
        #[cfg(feature = "fixed-size-kernels")]
        7 => gemv_t_into(7, n, alpha, a, x, 1.0, base, y),
        #[cfg(feature = "fixed-size-kernels")]
        8 => gemv_t_into(8, n, alpha, a, x, 1.0, base, y),
        _ => gemv_t_into(m, n, alpha, a, x, 1.0, base, y),
    }
}

/// [`gemv_n_from`] (inlined into each call with a constant `m`).
#[inline(always)]
pub(crate) fn gemv_n_from_k(m: usize, n: usize, alpha: f64, a: &[f64], x: &[f64], base: &[f64], y: &mut [f64]) {
    gemv_n_from_any::<true>(m, n, alpha, a, x, base, y)
}

#[inline(always)]
fn gemv_n_from_any<const LOCAL: bool>(m: usize, n: usize, alpha: f64, a: &[f64], x: &[f64], base: &[f64], y: &mut [f64]) {
    y[..m].copy_from_slice(&base[..m]);
    gemv_n_any::<LOCAL>(m, n, alpha, a, x, 1.0, y);
}

/// `y = base + alpha A x` (`A` is `m x n`): the operations of copying `base` into `y` and
/// [`gemv_n`] with `beta = 1` (the copy has a compile-time length for the small `m`).
#[inline]
pub fn gemv_n_from(m: usize, n: usize, alpha: f64, a: &[f64], x: &[f64], base: &[f64], y: &mut [f64]) {
    let k = gemv_n_from_any::<false>;
    match m {
        #[cfg(feature = "fixed-size-kernels")]
        4 => k(4, n, alpha, a, x, base, y),
        #[cfg(feature = "fixed-size-kernels")]
        5 => k(5, n, alpha, a, x, base, y),
        #[cfg(feature = "fixed-size-kernels")]
        6 => k(6, n, alpha, a, x, base, y),
        #[cfg(feature = "fixed-size-kernels")]
        7 => k(7, n, alpha, a, x, base, y),
        #[cfg(feature = "fixed-size-kernels")]
        8 => k(8, n, alpha, a, x, base, y),
        _ => k(m, n, alpha, a, x, base, y),
    }
}

/// `C += A^T B` for a product known to be symmetric (e.g. `A^T P A` with `B = P A`, `P`
/// symmetric): the lower triangle is computed and mirrored. `A`, `B` are `k x n`.
pub fn gemm_tn_sym(n: usize, k: usize, a: &[f64], b: &[f64], c: &mut [f64]) {
    debug_assert!(a.len() >= k * n && b.len() >= k * n && c.len() >= n * n);
    // Small inner dimensions (a state dimension) get a copy with `k` known at compile time:
    // the same operations in the same order, without the loop and bounds overhead.
    match k {
        0 => {}
        #[cfg(feature = "fixed-size-kernels")]
        4 => gemm_tn_sym_k(n, 4, a, b, c),
        #[cfg(feature = "fixed-size-kernels")]
        5 => gemm_tn_sym_k(n, 5, a, b, c),
        #[cfg(feature = "fixed-size-kernels")]
        6 => gemm_tn_sym_k(n, 6, a, b, c),
        #[cfg(feature = "fixed-size-kernels")]
        7 => gemm_tn_sym_k(n, 7, a, b, c),
        #[cfg(feature = "fixed-size-kernels")]
        8 => gemm_tn_sym_k(n, 8, a, b, c),
        _ => gemm_tn_sym_k(n, k, a, b, c),
    }
}

/// [`gemm_tn_sym`] for `k > 0` (inlined into each call with a constant `k`).
#[inline(always)]
pub(crate) fn gemm_tn_sym_k(n: usize, k: usize, a: &[f64], b: &[f64], c: &mut [f64]) {
    let (a, b, c) = (&a[..k * n], &b[..k * n], &mut c[..n * n]);
    let mut j = 0;
    while j + 1 < n {
        sym_column_pair(n, k, j, a, &b[j * k..j * k + k], &b[(j + 1) * k..(j + 2) * k], c, |d| d);
        j += 2;
    }
    if j < n {
        sym_last(n, k, a, &b[j * k..j * k + k], c, |d| d);
    }
}

/// `C += alpha * A^T A`, `A` is `k x n`, `C` is `n x n`; the product is computed once per
/// pair and written to both triangles.
pub fn syrk_tn(n: usize, k: usize, alpha: f64, a: &[f64], c: &mut [f64]) {
    debug_assert!(a.len() >= k * n && c.len() >= n * n);
    // as in `gemm_tn_sym`: small `k` with a compile-time constant, same operations
    match k {
        0 => {}
        #[cfg(feature = "fixed-size-kernels")]
        4 => syrk_tn_k(n, 4, alpha, a, c),
        #[cfg(feature = "fixed-size-kernels")]
        5 => syrk_tn_k(n, 5, alpha, a, c),
        #[cfg(feature = "fixed-size-kernels")]
        6 => syrk_tn_k(n, 6, alpha, a, c),
        #[cfg(feature = "fixed-size-kernels")]
        7 => syrk_tn_k(n, 7, alpha, a, c),
        #[cfg(feature = "fixed-size-kernels")]
        8 => syrk_tn_k(n, 8, alpha, a, c),
        _ => syrk_tn_k(n, k, alpha, a, c),
    }
}

/// [`syrk_tn`] for `k > 0` (inlined into each call with a constant `k`).
#[inline(always)]
pub(crate) fn syrk_tn_k(n: usize, k: usize, alpha: f64, a: &[f64], c: &mut [f64]) {
    let a = &a[..k * n];
    let c = &mut c[..n * n];
    let mut j = 0;
    while j + 1 < n {
        sym_column_pair(n, k, j, a, &a[j * k..j * k + k], &a[(j + 1) * k..(j + 2) * k], c, |d| alpha * d);
        j += 2;
    }
    if j < n {
        sym_last(n, k, a, &a[j * k..j * k + k], c, |d| alpha * d);
    }
}

/// Adds `v` to `c[i, j]` and, for `i != j`, to `c[j, i]` (`n x n`).
#[inline(always)]
fn sym_add(n: usize, c: &mut [f64], i: usize, j: usize, v: f64) {
    c[i + j * n] += v;
    if i != j {
        c[j + i * n] += v;
    }
}

/// Columns `j` and `j + 1` of a symmetric product: for `i >= j` (resp. `i >= j + 1`),
/// `v = f(a_i . y0)` (resp. `f(a_i . y1)`) with the columns `a_i` of the `k x n` matrix `a`
/// is added to `c[i, j]` and, off the diagonal, to `c[j, i]` (resp. column `j + 1`). Each
/// dot product is the one of [`dot`]; 2 x 2 blocks share their column loads.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn sym_column_pair(n: usize, k: usize, j: usize, a: &[f64], y0: &[f64], y1: &[f64], c: &mut [f64], f: impl Fn(f64) -> f64) {
    let col = |i: usize| &a[i * k..i * k + k];
    // Diagonal block: (j, j), (j + 1, j), (j + 1, j + 1); a_j . y1 is not part of the product.
    let [[d00, d10], [_, d11]] = dot_block([col(j), col(j + 1)], [y0, y1]);
    sym_add(n, c, j, j, f(d00));
    sym_add(n, c, j + 1, j, f(d10));
    sym_add(n, c, j + 1, j + 1, f(d11));
    let mut i = j + 2;
    while i + 1 < n {
        let [[v00, v10], [v01, v11]] = dot_block([col(i), col(i + 1)], [y0, y1]);
        sym_add(n, c, i, j, f(v00));
        sym_add(n, c, i + 1, j, f(v10));
        sym_add(n, c, i, j + 1, f(v01));
        sym_add(n, c, i + 1, j + 1, f(v11));
        i += 2;
    }
    if i < n {
        let [[v0], [v1]] = dot_block([col(i)], [y0, y1]);
        sym_add(n, c, i, j, f(v0));
        sym_add(n, c, i, j + 1, f(v1));
    }
}

/// The last column `n - 1` of a symmetric product (its diagonal entry only).
#[inline(always)]
fn sym_last(n: usize, k: usize, a: &[f64], y: &[f64], c: &mut [f64], f: impl Fn(f64) -> f64) {
    let j = n - 1;
    let v = f(dot(&a[j * k..j * k + k], y));
    c[j + j * n] += v;
}

/// `C = beta * C + alpha * A B`, `A` is `m x k`, `B` is `k x n`, `C` is `m x n`.
#[allow(clippy::too_many_arguments)]
pub fn gemm_nn(m: usize, n: usize, k: usize, alpha: f64, a: &[f64], b: &[f64], beta: f64, c: &mut [f64]) {
    // small row counts get a compile-time-constant copy (same operations, as in `gemv_n`)
    match m {
        #[cfg(feature = "fixed-size-kernels")]
        4 => gemm_nn_any::<false>(4, n, k, alpha, a, b, beta, c),
        #[cfg(feature = "fixed-size-kernels")]
        5 => gemm_nn_any::<false>(5, n, k, alpha, a, b, beta, c),
        #[cfg(feature = "fixed-size-kernels")]
        6 => gemm_nn_any::<false>(6, n, k, alpha, a, b, beta, c),
        #[cfg(feature = "fixed-size-kernels")]
        7 => gemm_nn_any::<false>(7, n, k, alpha, a, b, beta, c),
        #[cfg(feature = "fixed-size-kernels")]
        8 => gemm_nn_any::<false>(8, n, k, alpha, a, b, beta, c),
        _ => gemm_nn_any::<false>(m, n, k, alpha, a, b, beta, c),
    }
}

/// [`gemm_nn`] (inlined into each call with a constant `m`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn gemm_nn_k(m: usize, n: usize, k: usize, alpha: f64, a: &[f64], b: &[f64], beta: f64, c: &mut [f64]) {
    gemm_nn_any::<true>(m, n, k, alpha, a, b, beta, c)
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gemm_nn_any<const LOCAL: bool>(m: usize, n: usize, k: usize, alpha: f64, a: &[f64], b: &[f64], beta: f64, c: &mut [f64]) {
    debug_assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n);
    let mut j = 0;
    if m > 0 {
        // Two columns of C per pass over A (each column computed exactly as `gemv_n` does).
        while j + 1 < n {
            let (c0, c1) = c[j * m..(j + 2) * m].split_at_mut(m);
            gemv_n2::<LOCAL>(m, k, alpha, a, &b[j * k..j * k + k], &b[(j + 1) * k..(j + 2) * k], beta, c0, c1);
            j += 2;
        }
    }
    for j in j..n {
        gemv_n_any::<LOCAL>(m, k, alpha, a, &b[j * k..j * k + k], beta, &mut c[j * m..j * m + m]);
    }
}

/// `gemv_n` for two vectors `x0`, `x1` at once (`m > 0`), sharing the loads of `A`; each
/// `y` entry receives the operations `gemv_n` performs, in its order.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gemv_n2<const LOCAL: bool>(m: usize, n: usize, alpha: f64, a: &[f64], x0: &[f64], x1: &[f64], beta: f64, y0: &mut [f64], y1: &mut [f64]) {
    if LOCAL && m <= GEMV_LOCAL_MAX {
        // On local copies, written out as in `gemv_n_any`.
        let (mut v0, mut v1) = ([0.0f64; GEMV_LOCAL_MAX], [0.0f64; GEMV_LOCAL_MAX]);
        let (v0, v1) = (&mut v0[..m], &mut v1[..m]);
        v0.copy_from_slice(&y0[..m]);
        v1.copy_from_slice(&y1[..m]);
        gemv_n2_body(m, n, alpha, a, x0, x1, beta, v0, v1);
        y0[..m].copy_from_slice(v0);
        y1[..m].copy_from_slice(v1);
    } else {
        gemv_n2_body(m, n, alpha, a, x0, x1, beta, y0, y1);
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gemv_n2_body(m: usize, n: usize, alpha: f64, a: &[f64], x0: &[f64], x1: &[f64], beta: f64, y0: &mut [f64], y1: &mut [f64]) {
    let (y0, y1) = (&mut y0[..m], &mut y1[..m]);
    for y in [&mut *y0, &mut *y1] {
        if beta == 0.0 {
            y.iter_mut().for_each(|v| *v = 0.0);
        } else if beta != 1.0 {
            y.iter_mut().for_each(|v| *v *= beta);
        }
    }
    let (a, x0, x1) = (&a[..m * n], &x0[..n], &x1[..n]);
    let mut cols = a.chunks_exact(4 * m);
    let mut xs0 = x0.chunks_exact(4);
    let mut xs1 = x1.chunks_exact(4);
    for ((block, p), q) in (&mut cols).zip(&mut xs0).zip(&mut xs1) {
        let (c0, rest) = block.split_at(m);
        let (c1, rest) = rest.split_at(m);
        let (c2, c3) = rest.split_at(m);
        let (s0, s1, s2, s3) = (alpha * p[0], alpha * p[1], alpha * p[2], alpha * p[3]);
        let (t0, t1, t2, t3) = (alpha * q[0], alpha * q[1], alpha * q[2], alpha * q[3]);
        for i in 0..m {
            let (a0, a1, a2, a3) = (c0[i], c1[i], c2[i], c3[i]);
            let mut v = y0[i];
            v += a0 * s0;
            v += a1 * s1;
            v += a2 * s2;
            v += a3 * s3;
            y0[i] = v;
            let mut w = y1[i];
            w += a0 * t0;
            w += a1 * t1;
            w += a2 * t2;
            w += a3 * t3;
            y1[i] = w;
        }
    }
    let (rest, p, q) = (cols.remainder(), xs0.remainder(), xs1.remainder());
    if p.len() == 3 {
        // The last three columns in one pass (each entry gets them one by one in column order).
        let (c0, rest) = rest.split_at(m);
        let (c1, c2) = rest.split_at(m);
        let (s0, s1, s2) = (alpha * p[0], alpha * p[1], alpha * p[2]);
        let (t0, t1, t2) = (alpha * q[0], alpha * q[1], alpha * q[2]);
        for i in 0..m {
            let (a0, a1, a2) = (c0[i], c1[i], c2[i]);
            let mut v = y0[i];
            v += a0 * s0;
            v += a1 * s1;
            v += a2 * s2;
            y0[i] = v;
            let mut w = y1[i];
            w += a0 * t0;
            w += a1 * t1;
            w += a2 * t2;
            y1[i] = w;
        }
        return;
    }
    for ((col, &p), &q) in rest.chunks_exact(m).zip(p).zip(q) {
        let (s, t) = (alpha * p, alpha * q);
        for ((v, w), &aij) in y0.iter_mut().zip(y1.iter_mut()).zip(col) {
            *v += aij * s;
            *w += aij * t;
        }
    }
}

/// `C = beta * C + alpha * A^T B`, `A` is `k x m`, `B` is `k x n`, `C` is `m x n`.
#[allow(clippy::too_many_arguments)]
pub fn gemm_tn(m: usize, n: usize, k: usize, alpha: f64, a: &[f64], b: &[f64], beta: f64, c: &mut [f64]) {
    // small inner dimensions (a state dimension) get a compile-time-constant copy (same
    // operations, as in `gemm_tn_sym`)
    match k {
        #[cfg(feature = "fixed-size-kernels")]
        4 => gemm_tn_k(m, n, 4, alpha, a, b, beta, c),
        #[cfg(feature = "fixed-size-kernels")]
        5 => gemm_tn_k(m, n, 5, alpha, a, b, beta, c),
        #[cfg(feature = "fixed-size-kernels")]
        6 => gemm_tn_k(m, n, 6, alpha, a, b, beta, c),
        #[cfg(feature = "fixed-size-kernels")]
        7 => gemm_tn_k(m, n, 7, alpha, a, b, beta, c),
        #[cfg(feature = "fixed-size-kernels")]
        8 => gemm_tn_k(m, n, 8, alpha, a, b, beta, c),
        _ => gemm_tn_k(m, n, k, alpha, a, b, beta, c),
    }
}

/// [`gemm_tn`] (inlined into each call with a constant `k`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn gemm_tn_k(m: usize, n: usize, k: usize, alpha: f64, a: &[f64], b: &[f64], beta: f64, c: &mut [f64]) {
    debug_assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n);
    if m == 0 {
        return;
    }
    if k == 0 {
        for j in 0..n {
            gemv_t(k, m, alpha, a, &[], beta, &mut c[j * m..j * m + m]);
        }
        return;
    }
    let (a, b, c) = (&a[..m * k], &b[..k * n], &mut c[..m * n]);
    let acol = |i: usize| &a[i * k..i * k + k];
    let put = |c: &mut f64, d: f64| *c = if beta == 0.0 { alpha * d } else { beta * *c + alpha * d };
    // 2 x 2 blocks of dot products (each summed as `gemv_t` sums it), then the odd column.
    let mut j = 0;
    while j + 1 < n {
        let (b0, b1) = (&b[j * k..j * k + k], &b[(j + 1) * k..(j + 2) * k]);
        let (c0, c1) = c[j * m..(j + 2) * m].split_at_mut(m);
        let mut i = 0;
        while i + 1 < m {
            let [[v00, v10], [v01, v11]] = dot_block([acol(i), acol(i + 1)], [b0, b1]);
            put(&mut c0[i], v00);
            put(&mut c0[i + 1], v10);
            put(&mut c1[i], v01);
            put(&mut c1[i + 1], v11);
            i += 2;
        }
        if i < m {
            let [[v0], [v1]] = dot_block([acol(i)], [b0, b1]);
            put(&mut c0[i], v0);
            put(&mut c1[i], v1);
        }
        j += 2;
    }
    if j < n {
        gemv_t(k, m, alpha, a, &b[j * k..j * k + k], beta, &mut c[j * m..j * m + m]);
    }
}

/// `C += A^T diag(w) A`, `A` is `k x n`, `C` is `n x n` (both triangles are written).
pub fn syrk_tn_diag(n: usize, k: usize, a: &[f64], w: &[f64], c: &mut [f64]) {
    // small row counts `k` get a compile-time-constant copy (same operations, as in `gemv_n`)
    match k {
        #[cfg(feature = "fixed-size-kernels")]
        4 => syrk_tn_diag_k(n, 4, a, w, c),
        #[cfg(feature = "fixed-size-kernels")]
        5 => syrk_tn_diag_k(n, 5, a, w, c),
        #[cfg(feature = "fixed-size-kernels")]
        6 => syrk_tn_diag_k(n, 6, a, w, c),
        #[cfg(feature = "fixed-size-kernels")]
        7 => syrk_tn_diag_k(n, 7, a, w, c),
        #[cfg(feature = "fixed-size-kernels")]
        8 => syrk_tn_diag_k(n, 8, a, w, c),
        #[cfg(feature = "fixed-size-kernels")]
        9 => syrk_tn_diag_k(n, 9, a, w, c),
        #[cfg(feature = "fixed-size-kernels")]
        10 => syrk_tn_diag_k(n, 10, a, w, c),
        #[cfg(feature = "fixed-size-kernels")]
        11 => syrk_tn_diag_k(n, 11, a, w, c),
        #[cfg(feature = "fixed-size-kernels")]
        12 => syrk_tn_diag_k(n, 12, a, w, c),
        _ => syrk_tn_diag_k(n, k, a, w, c),
    }
}

/// [`syrk_tn_diag`] (inlined into each call with a constant `k`).
#[inline(always)]
pub(crate) fn syrk_tn_diag_k(n: usize, k: usize, a: &[f64], w: &[f64], c: &mut [f64]) {
    debug_assert!(a.len() >= k * n && w.len() >= k && c.len() >= n * n);
    if k == 0 {
        return;
    }
    let w = &w[..k];
    let a = &a[..k * n];
    let c = &mut c[..n * n];
    // column j of diag(w) A, once per column instead of once per pair
    let mut wa0 = [0.0; 64];
    let mut wa1 = [0.0; 64];
    if k <= wa0.len() {
        let scale = |j: usize, wa: &mut [f64; 64]| {
            for ((d, p), r) in wa.iter_mut().zip(&a[j * k..j * k + k]).zip(w) {
                *d = p * r;
            }
        };
        let mut j = 0;
        while j + 1 < n {
            scale(j, &mut wa0);
            scale(j + 1, &mut wa1);
            sym_column_pair(n, k, j, a, &wa0[..k], &wa1[..k], c, |d| d);
            j += 2;
        }
        if j < n {
            scale(j, &mut wa0);
            sym_last(n, k, a, &wa0[..k], c, |d| d);
        }
        return;
    }
    for j in 0..n {
        let aj = &a[j * k..j * k + k];
        for i in j..n {
            let ai = &a[i * k..i * k + k];
            let s: f64 = ai.iter().zip(aj).zip(w).map(|((p, q), r)| p * q * r).sum();
            c[i + j * n] += s;
            if i != j {
                c[j + i * n] += s;
            }
        }
    }
}

/// Replaces the square `n x n` matrix by its symmetric part `(A + A^T) / 2`.
pub fn symmetrize(n: usize, a: &mut [f64]) {
    debug_assert!(a.len() >= n * n);
    for j in 0..n {
        for i in j + 1..n {
            let s = 0.5 * (a[i + j * n] + a[j + i * n]);
            a[i + j * n] = s;
            a[j + i * n] = s;
        }
    }
}

/// In-place Cholesky factorisation `A = L L^T` of a symmetric `n x n` matrix (lower triangle
/// read, `L` written to the lower triangle, the strict upper triangle left as it was).
///
/// Returns `Err(j)` with the first column whose pivot is not positive and finite, i.e. the
/// matrix is not (numerically) positive definite.
pub fn cholesky(n: usize, a: &mut [f64]) -> Result<(), usize> {
    // small orders get a compile-time-constant copy (same operations, as in `gemv_n`)
    match n {
        #[cfg(feature = "fixed-size-kernels")]
        4 => cholesky_k(4, a),
        #[cfg(feature = "fixed-size-kernels")]
        5 => cholesky_k(5, a),
        #[cfg(feature = "fixed-size-kernels")]
        6 => cholesky_k(6, a),
        #[cfg(feature = "fixed-size-kernels")]
        7 => cholesky_k(7, a),
        #[cfg(feature = "fixed-size-kernels")]
        8 => cholesky_k(8, a),
        _ => cholesky_k(n, a),
    }
}

/// [`cholesky`] (inlined into each call with a constant `n`).
#[inline(always)]
pub(crate) fn cholesky_k(n: usize, a: &mut [f64]) -> Result<(), usize> {
    debug_assert!(a.len() >= n * n);
    let a = &mut a[..n * n];
    for j in 0..n {
        // Left-looking: column j minus the contributions of the finished columns.
        let (done, rest) = a.split_at_mut(j * n);
        let colj = &mut rest[j..n];
        for colp in done.chunks_exact(n) {
            let ljp = colp[j];
            if ljp != 0.0 {
                for (v, &l) in colj.iter_mut().zip(&colp[j..n]) {
                    *v -= l * ljp;
                }
            }
        }
        let d = colj[0];
        // `!(d > 0)` also catches NaN.
        if !(d > 0.0) || !d.is_finite() {
            return Err(j);
        }
        let ljj = math::sqrt(d);
        let inv = 1.0 / ljj;
        colj[0] = ljj;
        for v in colj[1..].iter_mut() {
            *v *= inv;
        }
    }
    Ok(())
}

/// Cholesky factorisation of a symmetric positive *semi*definite matrix: a pivot below
/// `rel_tol * max(diag)` (rounding noise, or a genuinely singular direction) zeroes its
/// column instead of failing, so `L L^T` reproduces `A` up to that tolerance. The strict
/// upper triangle is zeroed. Returns the number of dropped pivots.
pub fn cholesky_psd(n: usize, a: &mut [f64], rel_tol: f64) -> usize {
    cholesky_psd_k(n, a, rel_tol)
}

/// [`cholesky_psd`] (inlined into a caller with a constant `n`).
#[inline(always)]
pub(crate) fn cholesky_psd_k(n: usize, a: &mut [f64], rel_tol: f64) -> usize {
    debug_assert!(a.len() >= n * n);
    let mut dmax: f64 = 0.0;
    for j in 0..n {
        dmax = dmax.max(a[j + j * n]);
    }
    let floor = rel_tol * dmax;
    let mut dropped = 0;
    let a = &mut a[..n * n];
    for j in 0..n {
        let (done, rest) = a.split_at_mut(j * n);
        let (upper, colj) = rest[..n].split_at_mut(j);
        for colp in done.chunks_exact(n) {
            let ljp = colp[j];
            if ljp != 0.0 {
                for (v, &l) in colj.iter_mut().zip(&colp[j..n]) {
                    *v -= l * ljp;
                }
            }
        }
        let d = colj[0];
        if d > floor && d.is_finite() {
            let ljj = math::sqrt(d);
            let inv = 1.0 / ljj;
            colj[0] = ljj;
            for v in colj[1..].iter_mut() {
                *v *= inv;
            }
        } else {
            dropped += 1;
            colj.iter_mut().for_each(|v| *v = 0.0);
        }
        upper.iter_mut().for_each(|v| *v = 0.0);
    }
    dropped
}

/// Solves `L x = b` in place (`L` lower triangular `n x n`, `x` holds `b` on entry).
pub fn trsv_ln(n: usize, l: &[f64], x: &mut [f64]) {
    // small orders get a compile-time-constant copy (same operations, as in `gemv_n`)
    match n {
        #[cfg(feature = "fixed-size-kernels")]
        4 => trsv_ln_any::<false>(4, l, x),
        #[cfg(feature = "fixed-size-kernels")]
        5 => trsv_ln_any::<false>(5, l, x),
        #[cfg(feature = "fixed-size-kernels")]
        6 => trsv_ln_any::<false>(6, l, x),
        #[cfg(feature = "fixed-size-kernels")]
        7 => trsv_ln_any::<false>(7, l, x),
        #[cfg(feature = "fixed-size-kernels")]
        8 => trsv_ln_any::<false>(8, l, x),
        _ => trsv_ln_any::<false>(n, l, x),
    }
}

/// [`trsv_ln`] (inlined into each call with a constant `n`).
#[inline(always)]
pub(crate) fn trsv_ln_k(n: usize, l: &[f64], x: &mut [f64]) {
    trsv_ln_any::<true>(n, l, x)
}

/// [`trsv_ln_k`] with (`LOCAL`) or without the local copy of `x`, as in [`gemv_n_any`].
#[inline(always)]
fn trsv_ln_any<const LOCAL: bool>(n: usize, l: &[f64], x: &mut [f64]) {
    debug_assert!(l.len() >= n * n && x.len() >= n);
    on_local::<LOCAL>(&mut x[..n], |x| trsv_ln_body(n, l, x));
}

#[inline(always)]
fn trsv_ln_body(n: usize, l: &[f64], x: &mut [f64]) {
    let x = &mut x[..n];
    for (j, col) in l[..n * n].chunks_exact(n).enumerate() {
        let (head, tail) = x.split_at_mut(j + 1);
        let xj = head[j] / col[j];
        head[j] = xj;
        for (v, &lij) in tail.iter_mut().zip(&col[j + 1..]) {
            *v -= lij * xj;
        }
    }
}

/// Solves `L^T x = b` in place (`L` lower triangular `n x n`).
pub fn trsv_lt(n: usize, l: &[f64], x: &mut [f64]) {
    // small orders get a compile-time-constant copy (same operations, as in `gemv_n`)
    match n {
        #[cfg(feature = "fixed-size-kernels")]
        4 => trsv_lt_any::<false>(4, l, x),
        #[cfg(feature = "fixed-size-kernels")]
        5 => trsv_lt_any::<false>(5, l, x),
        #[cfg(feature = "fixed-size-kernels")]
        6 => trsv_lt_any::<false>(6, l, x),
        #[cfg(feature = "fixed-size-kernels")]
        7 => trsv_lt_any::<false>(7, l, x),
        #[cfg(feature = "fixed-size-kernels")]
        8 => trsv_lt_any::<false>(8, l, x),
        _ => trsv_lt_any::<false>(n, l, x),
    }
}

/// [`trsv_lt`] (inlined into each call with a constant `n`).
#[inline(always)]
pub(crate) fn trsv_lt_k(n: usize, l: &[f64], x: &mut [f64]) {
    trsv_lt_any::<true>(n, l, x)
}

/// [`trsv_lt_k`] with (`LOCAL`) or without the local copy of `x`, as in [`gemv_n_any`].
#[inline(always)]
fn trsv_lt_any<const LOCAL: bool>(n: usize, l: &[f64], x: &mut [f64]) {
    debug_assert!(l.len() >= n * n && x.len() >= n);
    on_local::<LOCAL>(&mut x[..n], |x| trsv_lt_body(n, l, x));
}

#[inline(always)]
fn trsv_lt_body(n: usize, l: &[f64], x: &mut [f64]) {
    let x = &mut x[..n];
    for (j, col) in l[..n * n].chunks_exact(n).enumerate().rev() {
        let (head, tail) = x.split_at_mut(j + 1);
        let mut s = head[j];
        for (&lij, &xi) in col[j + 1..].iter().zip(tail.iter()) {
            s -= lij * xi;
        }
        head[j] = s / col[j];
    }
}

/// Solves `L X = B` in place for `m` right-hand sides (`B` is `n x m`).
pub fn trsm_lln(n: usize, m: usize, l: &[f64], b: &mut [f64]) {
    debug_assert!(b.len() >= n * m);
    // small orders get a compile-time-constant copy (same operations, as in `gemv_n`)
    match n {
        #[cfg(feature = "fixed-size-kernels")]
        4 => trsm_lln_any::<false>(4, m, l, b),
        #[cfg(feature = "fixed-size-kernels")]
        5 => trsm_lln_any::<false>(5, m, l, b),
        #[cfg(feature = "fixed-size-kernels")]
        6 => trsm_lln_any::<false>(6, m, l, b),
        #[cfg(feature = "fixed-size-kernels")]
        7 => trsm_lln_any::<false>(7, m, l, b),
        #[cfg(feature = "fixed-size-kernels")]
        8 => trsm_lln_any::<false>(8, m, l, b),
        _ => trsm_lln_any::<false>(n, m, l, b),
    }
}

/// [`trsm_lln`] (inlined into each call with a constant `n`).
#[inline(always)]
pub(crate) fn trsm_lln_k(n: usize, m: usize, l: &[f64], b: &mut [f64]) {
    trsm_lln_any::<true>(n, m, l, b)
}

#[inline(always)]
fn trsm_lln_any<const LOCAL: bool>(n: usize, m: usize, l: &[f64], b: &mut [f64]) {
    for j in 0..m {
        trsv_ln_any::<LOCAL>(n, l, &mut b[j * n..j * n + n]);
    }
}

/// Solves `A x = b` in place given the Cholesky factor `L` of `A` (from [`cholesky`]).
pub fn cholesky_solve(n: usize, l: &[f64], x: &mut [f64]) {
    trsv_ln(n, l, x);
    trsv_lt(n, l, x);
}

/// Symmetric eigen-decomposition `A = V diag(vals) V^T` by cyclic Jacobi rotations.
///
/// `a` (`n x n`, symmetric) is destroyed; `vecs` (`n x n`) receives the eigenvectors as
/// columns and `vals` (`n`) the eigenvalues (unordered). Returns the number of sweeps used.
/// Jacobi is slow for large `n` but accurate and simple, which is what a stage block needs.
pub fn sym_eigen_jacobi(n: usize, a: &mut [f64], vals: &mut [f64], vecs: &mut [f64], max_sweeps: usize) -> usize {
    debug_assert!(a.len() >= n * n && vals.len() >= n && vecs.len() >= n * n);
    for j in 0..n {
        for i in 0..n {
            vecs[i + j * n] = if i == j { 1.0 } else { 0.0 };
        }
    }
    let mut sweeps = 0;
    let total: f64 = a[..n * n].iter().map(|v| v * v).sum();
    while sweeps < max_sweeps {
        let mut off = 0.0;
        for (j, col) in a[..n * n].chunks_exact(n).enumerate() {
            for v in &col[..j] {
                off += v * v;
            }
        }
        if off <= 1e-30 * total || off == 0.0 {
            break;
        }
        sweeps += 1;
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p + q * n];
                if apq == 0.0 {
                    continue;
                }
                let app = a[p + p * n];
                let aqq = a[q + q * n];
                // Rotation angle zeroing a_pq (Golub & Van Loan, Alg. 8.4.1).
                let theta = (aqq - app) / (2.0 * apq);
                let t = if theta >= 0.0 {
                    1.0 / (theta + math::sqrt(1.0 + theta * theta))
                } else {
                    -1.0 / (-theta + math::sqrt(1.0 + theta * theta))
                };
                let c = 1.0 / math::sqrt(1.0 + t * t);
                let s = t * c;
                // Columns p < q of a, then rows p and q (entries p, q of every column), then
                // columns p, q of vecs: the updates of the indexed loops, in their order.
                let rotate_columns = |m: &mut [f64]| {
                    let (left, right) = m.split_at_mut(q * n);
                    let (cp, cq) = (&mut left[p * n..p * n + n], &mut right[..n]);
                    for (vp, vq) in cp.iter_mut().zip(cq.iter_mut()) {
                        let (xp, xq) = (*vp, *vq);
                        *vp = c * xp - s * xq;
                        *vq = s * xp + c * xq;
                    }
                };
                rotate_columns(&mut a[..n * n]);
                for col in a[..n * n].chunks_exact_mut(n) {
                    let (apk, aqk) = (col[p], col[q]);
                    col[p] = c * apk - s * aqk;
                    col[q] = s * apk + c * aqk;
                }
                rotate_columns(&mut vecs[..n * n]);
            }
        }
    }
    for i in 0..n {
        vals[i] = a[i + i * n];
    }
    sweeps
}

/// Rebuilds `A = V diag(vals) V^T` into `a` (`n x n`).
pub fn sym_from_eigen(n: usize, vals: &[f64], vecs: &[f64], a: &mut [f64]) {
    debug_assert!(a.len() >= n * n);
    for j in 0..n {
        for i in j..n {
            let mut s = 0.0;
            for k in 0..n {
                s += vecs[i + k * n] * vals[k] * vecs[j + k * n];
            }
            a[i + j * n] = s;
            a[j + i * n] = s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn matmul(m: usize, n: usize, k: usize, a: &[f64], b: &[f64]) -> alloc::vec::Vec<f64> {
        let mut c = alloc::vec![0.0; m * n];
        for j in 0..n {
            for i in 0..m {
                for l in 0..k {
                    c[i + j * m] += a[i + l * m] * b[l + j * k];
                }
            }
        }
        c
    }

    fn spd(n: usize, seed: u64) -> alloc::vec::Vec<f64> {
        let mut s = seed;
        let mut r = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % 10000) as f64 / 5000.0 - 1.0
        };
        let m: alloc::vec::Vec<f64> = (0..n * n).map(|_| r()).collect();
        let mut a = alloc::vec![0.0; n * n];
        gemm_tn(n, n, n, 1.0, &m, &m, 0.0, &mut a);
        for i in 0..n {
            a[i + i * n] += 0.1;
        }
        a
    }

    #[test]
    fn gemm_and_gemv_agree_with_naive() {
        let a: alloc::vec::Vec<f64> = (0..12).map(|v| v as f64 * 0.3 - 1.0).collect(); // 3 x 4
        let b: alloc::vec::Vec<f64> = (0..8).map(|v| 1.0 - v as f64 * 0.2).collect(); // 4 x 2
        let mut c = alloc::vec![1.0; 6];
        gemm_nn(3, 2, 4, 2.0, &a, &b, 0.5, &mut c);
        let r = matmul(3, 2, 4, &a, &b);
        for i in 0..6 {
            assert!((c[i] - (0.5 + 2.0 * r[i])).abs() < 1e-12);
        }
        // A^T A via gemm_tn against naive with explicit transpose.
        let mut at = alloc::vec![0.0; 12];
        for i in 0..3 {
            for j in 0..4 {
                at[j + i * 4] = a[i + j * 3];
            }
        }
        let mut ata = alloc::vec![0.0; 16];
        gemm_tn(4, 4, 3, 1.0, &a, &a, 0.0, &mut ata);
        let r = matmul(4, 4, 3, &at, &a);
        for i in 0..16 {
            assert!((ata[i] - r[i]).abs() < 1e-12);
        }
        let w = [1.0, 2.0, 3.0];
        let mut s = alloc::vec![0.0; 16];
        syrk_tn_diag(4, 3, &a, &w, &mut s);
        let mut wa = a.clone();
        for j in 0..4 {
            for i in 0..3 {
                wa[i + j * 3] *= w[i];
            }
        }
        let r = matmul(4, 4, 3, &at, &wa);
        for i in 0..16 {
            assert!((s[i] - r[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn blocked_kernels_round_like_the_plain_loops() {
        // gemv_n (four columns per pass), gemv_t and syrk_tn (two dot products per pass) must
        // give bit for bit what one column / one dot product at a time gives.
        for (m, n) in [(7, 11), (15, 11), (4, 7), (3, 1), (5, 4), (1, 3), (7, 6), (12, 5), (12, 8), (4, 2), (6, 9), (8, 13), (8, 1), (9, 5), (10, 7), (11, 11)] {
            let a: alloc::vec::Vec<f64> = (0..m * n).map(|v| ((v * 37 % 101) as f64) * 0.013 - 0.6).collect();
            let xm: alloc::vec::Vec<f64> = (0..m).map(|v| 0.7 - v as f64 * 0.11).collect();
            let xn: alloc::vec::Vec<f64> = (0..n).map(|v| 0.3 + v as f64 * 0.17).collect();
            let mut y = alloc::vec![0.5; n];
            gemv_t(m, n, 1.5, &a, &xm, 0.25, &mut y);
            for j in 0..n {
                let d = dot(&a[j * m..j * m + m], &xm);
                assert_eq!(y[j].to_bits(), (0.25 * 0.5 + 1.5 * d).to_bits());
            }
            let mut y = alloc::vec![0.5; m];
            gemv_n(m, n, 1.5, &a, &xn, 1.0, &mut y);
            let mut r = alloc::vec![0.5; m];
            for j in 0..n {
                let s = 1.5 * xn[j];
                for i in 0..m {
                    r[i] += a[i + j * m] * s;
                }
            }
            assert_eq!(y, r);
            // gemm_nn (two columns per pass) against gemv_n column by column, B = a^T-shaped data.
            let b: alloc::vec::Vec<f64> = (0..n * 5).map(|v| ((v * 53 % 89) as f64) * 0.021 - 0.9).collect();
            for beta in [0.0, 1.0, 0.5] {
                let mut c = alloc::vec![0.25; m * 5];
                gemm_nn(m, 5, n, 1.5, &a, &b, beta, &mut c);
                let mut r = alloc::vec![0.25; m * 5];
                for j in 0..5 {
                    gemv_n(m, n, 1.5, &a, &b[j * n..j * n + n], beta, &mut r[j * m..j * m + m]);
                }
                assert_eq!(c, r);
            }
            let mut c = alloc::vec![0.0; n * n];
            syrk_tn(n, m, 2.0, &a, &mut c);
            for j in 0..n {
                for i in 0..n {
                    let (p, q) = (i.max(j), i.min(j));
                    let v = 2.0 * dot(&a[p * m..p * m + m], &a[q * m..q * m + m]);
                    assert_eq!(c[i + j * n].to_bits(), (0.0 + v).to_bits());
                }
            }
        }
    }

    #[test]
    fn symmetric_products_round_like_one_dot_per_pair() {
        // syrk_tn, syrk_tn_diag, gemm_tn_sym and gemm_tn (register blocks of dot products) must
        // give bit for bit what one `dot` per output entry gives, for every parity of n and k
        // (4..=8, for syrk_tn_diag 4..=12, are the compile-time-constant copies).
        for n in 1..=12 {
            for k in [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13] {
                let a: alloc::vec::Vec<f64> = (0..k * n).map(|v| ((v * 37 % 101) as f64) * 0.013 - 0.6).collect();
                let b: alloc::vec::Vec<f64> = (0..k * n).map(|v| ((v * 53 % 89) as f64) * 0.021 - 0.9).collect();
                let w: alloc::vec::Vec<f64> = (0..k).map(|v| 0.5 + v as f64 * 0.37).collect();
                let c0: alloc::vec::Vec<f64> = (0..n * n).map(|v| (v % 7) as f64 * 0.1).collect();
                let col = |m: &[f64], i: usize| m[i * k..i * k + k].to_vec();
                let wcol = |i: usize| col(&a, i).iter().zip(&w).map(|(p, r)| p * r).collect::<alloc::vec::Vec<f64>>();
                let mut s = c0.clone();
                syrk_tn(n, k, -1.5, &a, &mut s);
                let mut d = c0.clone();
                syrk_tn_diag(n, k, &a, &w, &mut d);
                let mut g = c0.clone();
                gemm_tn_sym(n, k, &a, &b, &mut g);
                for j in 0..n {
                    for i in 0..n {
                        let (p, q) = (i.max(j), i.min(j));
                        let e = c0[i + j * n];
                        assert_eq!(s[i + j * n].to_bits(), (e + -1.5 * dot(&col(&a, p), &col(&a, q))).to_bits());
                        assert_eq!(d[i + j * n].to_bits(), (e + dot(&col(&a, p), &wcol(q))).to_bits());
                        assert_eq!(g[i + j * n].to_bits(), (e + dot(&col(&a, p), &col(&b, q))).to_bits());
                    }
                }
                for beta in [0.0, 1.0, 0.5] {
                    let mut t = alloc::vec![0.25; n * n];
                    gemm_tn(n, n, k, 1.5, &a, &b, beta, &mut t);
                    for j in 0..n {
                        for i in 0..n {
                            let v = dot(&col(&a, i), &col(&b, j));
                            let e = if beta == 0.0 { 1.5 * v } else { beta * 0.25 + 1.5 * v };
                            assert_eq!(t[i + j * n].to_bits(), e.to_bits());
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn constant_order_copies_round_like_the_generic_loops() {
        // cholesky, trsv_ln, trsv_lt and trsm_lln dispatch orders 4..=8 to copies with the
        // order known at compile time: bit for bit the generic code (order hidden by black_box).
        for n in 1..=10 {
            let g = core::hint::black_box(n);
            let a = spd(n, 7 + n as u64);
            let (mut l, mut r) = (a.clone(), a.clone());
            cholesky(n, &mut l).unwrap();
            cholesky_k(g, &mut r).unwrap();
            assert_eq!(l.iter().map(|v| v.to_bits()).collect::<alloc::vec::Vec<_>>(), r.iter().map(|v| v.to_bits()).collect::<alloc::vec::Vec<_>>());
            let b: alloc::vec::Vec<f64> = (0..3 * n).map(|v| ((v * 37 % 101) as f64) * 0.013 - 0.6).collect();
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<alloc::vec::Vec<_>>();
            let (mut x, mut y) = (b.clone(), b.clone());
            trsv_ln(n, &l, &mut x);
            trsv_ln_k(g, &l, &mut y);
            assert_eq!(bits(&x), bits(&y));
            trsv_lt(n, &l, &mut x);
            trsv_lt_k(g, &l, &mut y);
            assert_eq!(bits(&x), bits(&y));
            let (mut x, mut y) = (b.clone(), b.clone());
            trsm_lln(n, 3, &l, &mut x);
            trsm_lln_k(g, 3, &l, &mut y);
            assert_eq!(bits(&x), bits(&y));
        }
    }

    #[test]
    fn cholesky_solves_and_detects_indefinite() {
        let n = 6;
        let a = spd(n, 7);
        let mut l = a.clone();
        cholesky(n, &mut l).unwrap();
        let b: alloc::vec::Vec<f64> = (0..n).map(|i| i as f64 - 2.0).collect();
        let mut x = b.clone();
        cholesky_solve(n, &l, &mut x);
        let mut ax = alloc::vec![0.0; n];
        gemv_n(n, n, 1.0, &a, &x, 0.0, &mut ax);
        for i in 0..n {
            assert!((ax[i] - b[i]).abs() < 1e-9);
        }
        let mut bad = a.clone();
        bad[2 + 2 * n] = -100.0;
        assert!(cholesky(n, &mut bad).is_err());
        let mut nan = a;
        nan[0] = f64::NAN;
        assert_eq!(cholesky(n, &mut nan), Err(0));
    }

    #[test]
    fn jacobi_reconstructs() {
        let n = 7;
        let mut a = spd(n, 3);
        a[1 + 2 * n] -= 3.0;
        a[2 + n] -= 3.0;
        let orig = a.clone();
        let mut vals = alloc::vec![0.0; n];
        let mut vecs = alloc::vec![0.0; n * n];
        sym_eigen_jacobi(n, &mut a, &mut vals, &mut vecs, 50);
        let mut back = alloc::vec![0.0; n * n];
        sym_from_eigen(n, &vals, &vecs, &mut back);
        for i in 0..n * n {
            assert!((back[i] - orig[i]).abs() < 1e-10);
        }
        assert!(vals.iter().any(|&v| v < 0.0));
    }
}
