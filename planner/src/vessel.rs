//! Hand-written quarter-scale Roboat model (`../shared/reference/bench_problem.md`).
//!
//! This is the plant of the simulator and the reference the generated kernels are tested
//! against, so it is written independently of the CasADi model on purpose.
//!
//! State z = [x, y, psi, u, v, r, theta] in the ENU world frame (psi CCW from x), body
//! velocities u forward, v to port, r CCW; theta is the progress along the path (theta' = u).
//! Input f = [f1, f2, f3, f4] thruster forces [N]: port surge, starboard surge, bow sway,
//! stern sway (positive sway pushes to port).

use nalgebra::{SMatrix, SVector};

/// Number of states.
pub const NX: usize = 7;
/// Number of inputs.
pub const NU: usize = 4;
/// State vector.
pub type State = SVector<f64, NX>;
/// Input vector.
pub type Input = SVector<f64, NU>;

/// Mass and added mass along surge, sway and yaw.
pub const M: [f64; 3] = [12.0, 24.0, 1.5];
/// Linear damping along surge, sway and yaw.
pub const D: [f64; 3] = [6.0, 8.0, 1.35];
/// Lateral distance between the two surge thrusters [m].
pub const AA: f64 = 0.45;
/// Longitudinal distance between the two sway thrusters [m].
pub const BB: f64 = 0.9;
/// Hull length [m].
pub const LENGTH: f64 = 0.9;
/// Hull width [m].
pub const WIDTH: f64 = 0.45;
/// Disc centres on the body x axis [m].
pub const DISC_OFFSETS: [f64; 3] = [-0.3, 0.0, 0.3];
/// Disc radius: covers a 0.3 x 0.45 slice of the hull, sqrt(0.15^2 + 0.225^2).
pub const R_DISC: f64 = 0.270_416_345_659_721_9;
/// Thrust limit per thruster [N].
pub const F_MAX: f64 = 6.0;

/// Generalised body forces tau = B f.
pub fn body_forces(f: &Input) -> [f64; 3] {
    [f[0] + f[1], f[2] + f[3], -AA / 2.0 * f[0] + AA / 2.0 * f[1] + BB / 2.0 * f[2] - BB / 2.0 * f[3]]
}

/// Continuous dynamics z' = f_c(z, f), with optional extra body force `disturbance`
/// (surge, sway, yaw moment) and a world-frame water current `current` (vx, vy) that drifts
/// the position (the simulator's disturbances; zero for the model).
pub fn continuous_with(z: &State, f: &Input, disturbance: [f64; 3], current: [f64; 2]) -> State {
    let (psi, u, v, r) = (z[2], z[3], z[4], z[5]);
    let (s, c) = psi.sin_cos();
    let tau = body_forces(f);
    // M nu' = tau - C(nu) nu - D nu, with C = [[0,0,-m22 v],[0,0,m11 u],[m22 v,-m11 u,0]].
    let cnu = [-M[1] * v * r, M[0] * u * r, M[1] * v * u - M[0] * u * v];
    let mut dz = State::zeros();
    dz[0] = u * c - v * s + current[0];
    dz[1] = u * s + v * c + current[1];
    dz[2] = r;
    dz[3] = (tau[0] + disturbance[0] - cnu[0] - D[0] * u) / M[0];
    dz[4] = (tau[1] + disturbance[1] - cnu[1] - D[1] * v) / M[1];
    dz[5] = (tau[2] + disturbance[2] - cnu[2] - D[2] * r) / M[2];
    dz[6] = u;
    dz
}

/// Continuous dynamics of the model (no disturbance).
pub fn continuous(z: &State, f: &Input) -> State {
    continuous_with(z, f, [0.0; 3], [0.0; 2])
}

/// Jacobians (df_c/dz, df_c/df) of the continuous dynamics, derived by hand.
pub fn continuous_jacobians(z: &State, _f: &Input) -> (SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
    let (psi, u, v, r) = (z[2], z[3], z[4], z[5]);
    let (s, c) = psi.sin_cos();
    let (m11, m22, m33) = (M[0], M[1], M[2]);
    let mut a = SMatrix::<f64, NX, NX>::zeros();
    a[(0, 2)] = -u * s - v * c;
    a[(0, 3)] = c;
    a[(0, 4)] = -s;
    a[(1, 2)] = u * c - v * s;
    a[(1, 3)] = s;
    a[(1, 4)] = c;
    a[(2, 5)] = 1.0;
    // u' = (tau_u + m22 v r - d11 u) / m11
    a[(3, 3)] = -D[0] / m11;
    a[(3, 4)] = m22 * r / m11;
    a[(3, 5)] = m22 * v / m11;
    // v' = (tau_v - m11 u r - d22 v) / m22
    a[(4, 3)] = -m11 * r / m22;
    a[(4, 4)] = -D[1] / m22;
    a[(4, 5)] = -m11 * u / m22;
    // r' = (tau_r - (m22 - m11) u v - d33 r) / m33
    a[(5, 3)] = -(m22 - m11) * v / m33;
    a[(5, 4)] = -(m22 - m11) * u / m33;
    a[(5, 5)] = -D[2] / m33;
    a[(6, 3)] = 1.0;
    let mut b = SMatrix::<f64, NX, NU>::zeros();
    b[(3, 0)] = 1.0 / m11;
    b[(3, 1)] = 1.0 / m11;
    b[(4, 2)] = 1.0 / m22;
    b[(4, 3)] = 1.0 / m22;
    b[(5, 0)] = -AA / 2.0 / m33;
    b[(5, 1)] = AA / 2.0 / m33;
    b[(5, 2)] = BB / 2.0 / m33;
    b[(5, 3)] = -BB / 2.0 / m33;
    (a, b)
}

/// One explicit RK4 step of length `h` with zero-order hold on `f`.
pub fn rk4_step(z: &State, f: &Input, h: f64) -> State {
    rk4_step_with(z, f, h, [0.0; 3], [0.0; 2])
}

/// One explicit RK4 step with disturbances (see [`continuous_with`]).
pub fn rk4_step_with(z: &State, f: &Input, h: f64, disturbance: [f64; 3], current: [f64; 2]) -> State {
    let k1 = continuous_with(z, f, disturbance, current);
    let k2 = continuous_with(&(z + k1 * (h / 2.0)), f, disturbance, current);
    let k3 = continuous_with(&(z + k2 * (h / 2.0)), f, disturbance, current);
    let k4 = continuous_with(&(z + k3 * h), f, disturbance, current);
    z + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
}

/// World positions of the three footprint discs.
pub fn disc_centres(x: f64, y: f64, psi: f64) -> [[f64; 2]; 3] {
    let (s, c) = psi.sin_cos();
    DISC_OFFSETS.map(|o| [x + o * c, y + o * s])
}
