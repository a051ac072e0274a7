//! Cart-pole swing-up (RK4, N = 40, T = 2 s), a nonconvex OCP for cold-start tests:
//! `x = [p, theta, v, omega]` (theta = 0 hanging down, pi upright), `u = [f]` (force on the
//! cart), continuous dynamics (Tedrake, *Underactuated Robotics*, ch. 3)
//!
//! ```text
//!  p'' = (f + mp sin th (l om^2 + g cos th)) / (mc + mp sin^2 th)
//!  th'' = (-f cos th - mp l om^2 cos th sin th - (mc + mp) g sin th) / (l (mc + mp sin^2 th))
//! ```
//!
//! discretised with one RK4 step per stage (tau = T / N);
//! `l = 1/2 (x - x_up)^T Q (x - x_up) + 1/2 r f^2`, `l_N = 1/2 (x - x_up)^T Q_N (x - x_up)`,
//! `|f| <= F_MAX`, `|p| <= P_MAX` on stages 1..N. The integrator is written once, generic over
//! the scalar, and evaluated on hyper-dual numbers: its Jacobians and the Hessian of
//! `lam^T F` are exact to round-off (no finite differences, no code generation). The same
//! discretised problem is solved by IPOPT in `runtime/tests/cartpole_ipopt.py`.

use core::ops::{Add, Div, Mul, Neg, Sub};

use mpc_runtime::kernel::check_len;
use mpc_runtime::sqp::OcpProblem;
use mpc_runtime::{Bound, HessianMode, KernelError, ModelInfo, OcpDims, OcpKernels};

pub const N: usize = 40;
pub const T: f64 = 2.0;
pub const TAU: f64 = T / N as f64;
pub const NX: usize = 4;
pub const NU: usize = 1;
const NZ: usize = NX + NU;
pub const MC: f64 = 1.0;
pub const MP: f64 = 0.3;
pub const L: f64 = 0.5;
pub const G: f64 = 9.81;
pub const F_MAX: f64 = 20.0;
pub const P_MAX: f64 = 1.5;
/// Stage weights of `[p, theta, v, omega]` and of `f`.
pub const Q: [f64; NX] = [1.0, 1.0, 0.1, 0.1];
pub const R: f64 = 0.01;
/// Terminal weights.
pub const QN: [f64; NX] = [100.0, 100.0, 10.0, 10.0];
/// Upright at rest at the origin.
pub const X_UP: [f64; NX] = [0.0, core::f64::consts::PI, 0.0, 0.0];
/// Hanging down at rest at the origin: the measured state and the trivial guess.
pub const X_DOWN: [f64; NX] = [0.0; NX];

pub static INFO: ModelInfo = ModelInfo {
    name: "cartpole",
    dims: OcpDims { nx: NX, nu: NU, np: 0, nh: 0, nh_e: 0, n: N },
    tau: TAU,
    state_names: &["p", "theta", "v", "omega"],
    input_names: &["f"],
    param_names: &[],
    param_defaults: &[],
    state_bounds: &[Bound { index: 0, lb: -P_MAX, ub: P_MAX, first_stage: 1, last_stage: N }],
    input_bounds: &[Bound { index: 0, lb: -F_MAX, ub: F_MAX, first_stage: 0, last_stage: N - 1 }],
    stage_constraints: &[],
    terminal_constraints: &[],
    has_gauss_newton: false,
};

/// The arithmetic the integrator needs.
pub trait Scalar: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self> {
    fn c(v: f64) -> Self;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
}

impl Scalar for f64 {
    fn c(v: f64) -> Self {
        v
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
}

/// Hyper-dual number `a + b e1 + c e2 + d e1 e2` (`e1^2 = e2^2 = 0`): seeding `e1` on input i
/// and `e2` on input j gives `df/dz_i` in `b` and `d^2 f / dz_i dz_j` in `d`, exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HyperDual {
    pub a: f64,
    pub b: f64,
    pub c: f64,
    pub d: f64,
}

impl HyperDual {
    /// `f(self)` from `f(a), f'(a), f''(a)`.
    fn chain(self, f: f64, f1: f64, f2: f64) -> Self {
        HyperDual { a: f, b: f1 * self.b, c: f1 * self.c, d: f1 * self.d + f2 * self.b * self.c }
    }
}

impl Add for HyperDual {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        HyperDual { a: self.a + o.a, b: self.b + o.b, c: self.c + o.c, d: self.d + o.d }
    }
}
impl Sub for HyperDual {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        HyperDual { a: self.a - o.a, b: self.b - o.b, c: self.c - o.c, d: self.d - o.d }
    }
}
impl Neg for HyperDual {
    type Output = Self;
    fn neg(self) -> Self {
        HyperDual { a: -self.a, b: -self.b, c: -self.c, d: -self.d }
    }
}
impl Mul for HyperDual {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        HyperDual { a: self.a * o.a, b: self.a * o.b + self.b * o.a, c: self.a * o.c + self.c * o.a, d: self.a * o.d + self.b * o.c + self.c * o.b + self.d * o.a }
    }
}
impl Div for HyperDual {
    type Output = Self;
    #[allow(clippy::suspicious_arithmetic_impl)]
    fn div(self, o: Self) -> Self {
        let r = 1.0 / o.a;
        self * o.chain(r, -r * r, 2.0 * r * r * r)
    }
}
impl Scalar for HyperDual {
    fn c(v: f64) -> Self {
        HyperDual { a: v, b: 0.0, c: 0.0, d: 0.0 }
    }
    fn sin(self) -> Self {
        let (s, c) = self.a.sin_cos();
        self.chain(s, c, -s)
    }
    fn cos(self) -> Self {
        let (s, c) = self.a.sin_cos();
        self.chain(c, -s, -c)
    }
}

/// Continuous-time cart-pole.
pub fn ode<S: Scalar>(x: [S; NX], f: S) -> [S; NX] {
    let (th, v, om) = (x[1], x[2], x[3]);
    let (s, c) = (th.sin(), th.cos());
    let den = S::c(MC) + S::c(MP) * s * s;
    let pdd = (f + S::c(MP) * s * (S::c(L) * om * om + S::c(G) * c)) / den;
    let thdd = (-(f * c) - S::c(MP * L) * om * om * c * s - S::c((MC + MP) * G) * s) / (S::c(L) * den);
    [v, om, pdd, thdd]
}

/// One RK4 step of length `TAU`.
pub fn rk4<S: Scalar>(x: [S; NX], f: S) -> [S; NX] {
    let axpy = |a: f64, k: [S; NX]| core::array::from_fn(|i| x[i] + S::c(a) * k[i]);
    let k1 = ode(x, f);
    let k2 = ode(axpy(0.5 * TAU, k1), f);
    let k3 = ode(axpy(0.5 * TAU, k2), f);
    let k4 = ode(axpy(TAU, k3), f);
    core::array::from_fn(|i| x[i] + S::c(TAU / 6.0) * (k1[i] + S::c(2.0) * k2[i] + S::c(2.0) * k3[i] + k4[i]))
}

/// `rk4` at `z = [x; u]` seeded with `e1` on `z_i` and `e2` on `z_j` (`None`: no seed).
fn rk4_seeded(x: &[f64], u: &[f64], i: Option<usize>, j: Option<usize>) -> [HyperDual; NX] {
    let z = |k: usize| HyperDual {
        a: if k < NX { x[k] } else { u[k - NX] },
        b: if i == Some(k) { 1.0 } else { 0.0 },
        c: if j == Some(k) { 1.0 } else { 0.0 },
        d: 0.0,
    };
    rk4(core::array::from_fn(z), z(NX))
}

/// The cart-pole kernels (no parameters).
#[derive(Debug, Clone, Default)]
pub struct CartPole;

impl OcpKernels for CartPole {
    fn info(&self) -> &ModelInfo {
        &INFO
    }
    fn dynamics(&mut self, x: &[f64], u: &[f64], _p: &[f64], xn: &mut [f64], jac: Option<(&mut [f64], &mut [f64])>) -> Result<(), KernelError> {
        check_len("x", x.len(), NX)?;
        check_len("u", u.len(), NU)?;
        check_len("x_next", xn.len(), NX)?;
        let xa: [f64; NX] = core::array::from_fn(|i| x[i]);
        xn.copy_from_slice(&rk4(xa, u[0]));
        if let Some((a, b)) = jac {
            check_len("A", a.len(), NX * NX)?;
            check_len("B", b.len(), NX * NU)?;
            for j in 0..NZ {
                let col = rk4_seeded(x, u, Some(j), None);
                let dst = if j < NX { &mut a[j * NX..(j + 1) * NX] } else { &mut b[(j - NX) * NX..(j - NX + 1) * NX] };
                for (d, v) in dst.iter_mut().zip(col) {
                    *d = v.b;
                }
            }
        }
        Ok(())
    }
    fn stage_cost(&mut self, x: &[f64], u: &[f64], _p: &[f64], grad: Option<&mut [f64]>) -> Result<f64, KernelError> {
        check_len("x", x.len(), NX)?;
        check_len("u", u.len(), NU)?;
        let mut l = 0.5 * R * u[0] * u[0];
        for i in 0..NX {
            l += 0.5 * Q[i] * (x[i] - X_UP[i]).powi(2);
        }
        if let Some(g) = grad {
            check_len("grad", g.len(), NZ)?;
            for i in 0..NX {
                g[i] = Q[i] * (x[i] - X_UP[i]);
            }
            g[NX] = R * u[0];
        }
        Ok(l)
    }
    fn terminal_cost(&mut self, x: &[f64], _p: &[f64], grad: Option<&mut [f64]>) -> Result<f64, KernelError> {
        check_len("x", x.len(), NX)?;
        let mut l = 0.0;
        for i in 0..NX {
            l += 0.5 * QN[i] * (x[i] - X_UP[i]).powi(2);
        }
        if let Some(g) = grad {
            check_len("grad", g.len(), NX)?;
            for i in 0..NX {
                g[i] = QN[i] * (x[i] - X_UP[i]);
            }
        }
        Ok(l)
    }
    fn stage_constraints(&mut self, _x: &[f64], _u: &[f64], _p: &[f64], _h: &mut [f64], _jac: Option<(&mut [f64], &mut [f64])>) -> Result<(), KernelError> {
        Ok(())
    }
    fn terminal_constraints(&mut self, _x: &[f64], _p: &[f64], _h: &mut [f64], _jac: Option<&mut [f64]>) -> Result<(), KernelError> {
        Ok(())
    }
    fn stage_hessian(&mut self, mode: HessianMode, x: &[f64], u: &[f64], _p: &[f64], sigma: f64, lam: &[f64], _mu: &[f64], hess: &mut [f64]) -> Result<(), KernelError> {
        check_len("x", x.len(), NX)?;
        check_len("u", u.len(), NU)?;
        check_len("lam", lam.len(), NX)?;
        check_len("hess", hess.len(), NZ * NZ)?;
        hess.fill(0.0);
        for i in 0..NX {
            hess[i + i * NZ] = sigma * Q[i];
        }
        hess[NX + NX * NZ] = sigma * R;
        if mode == HessianMode::Exact {
            for i in 0..NZ {
                for j in i..NZ {
                    let f = rk4_seeded(x, u, Some(i), Some(j));
                    let v: f64 = f.iter().zip(lam).map(|(f, l)| l * f.d).sum();
                    hess[i + j * NZ] += v;
                    if i != j {
                        hess[j + i * NZ] += v;
                    }
                }
            }
        }
        Ok(())
    }
    fn terminal_hessian(&mut self, _mode: HessianMode, x: &[f64], _p: &[f64], sigma: f64, _mu: &[f64], hess: &mut [f64]) -> Result<(), KernelError> {
        check_len("x", x.len(), NX)?;
        check_len("hess", hess.len(), NX * NX)?;
        hess.fill(0.0);
        for i in 0..NX {
            hess[i + i * NX] = sigma * QN[i];
        }
        Ok(())
    }
}

/// The swing-up from hanging down at rest.
pub fn problem() -> OcpProblem {
    let mut p = OcpProblem::new(&INFO).expect("valid model");
    p.set_x0(&X_DOWN).unwrap();
    p
}
