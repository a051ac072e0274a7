//! The cold-start guess of the RA-MPCC planner: a closed-loop rollout of the Roboat model
//! along the global path, dynamically consistent by construction and chosen among a few
//! speeds and lateral offsets so that it clears the predicted vessels and the quays.
//!
//! A zero-thrust rollout (the guess of `bench_problem.md`) drifts straight on from the
//! measured state: through a vessel that cuts in, or away from a path behind the ego. The
//! SQP then spends most of its iterations pulling the guess out of the obstacles (73 on the
//! cut-in test). Here each candidate tracks the path shifted sideways by `offset` with a
//! simple feedback law (pure pursuit on the heading, a surge speed that drops while the heading
//! error is large, sway damped), integrated with the same RK4 step as the model (one step per
//! tau), so the guess satisfies the dynamics exactly. The first candidate, in order of
//! preference (on the path, full speed), that keeps every footprint disc outside every
//! inflated vessel ellipse and off the quays at every stage is used; when none does, the one
//! with the largest clearance.

use crate::geometry::wrap_angle;
use crate::map::OccupancyGrid;
use crate::path::ReferencePath;
use crate::vessel::{self, Input, State};

/// Fractions of the reference speed tried, in order of preference.
/// The last one backs away (a vessel cutting in across the bow).
const SPEED_FRACTIONS: [f64; 6] = [1.0, 0.7, 0.4, 0.15, 0.0, -0.4];
/// Lateral offsets from the path tried [m], + to port; starboard first (the regulations'
/// side for head-on and crossing encounters).
const LATERAL_OFFSETS: [f64; 5] = [0.0, -1.5, 1.5, -3.0, 3.0];
/// Look-ahead distance of the pure-pursuit target along the path [m].
const LOOKAHEAD: f64 = 3.0;
/// Heading gain: yaw-rate demand per radian of heading error [1/s].
const K_HEADING: f64 = 1.0;
/// Largest yaw-rate demand [rad/s] (inside the model's |r| <= 1).
const R_MAX: f64 = 0.6;
/// Surge, yaw-rate and sway velocity loop gains [1/s].
const K_SURGE: f64 = 0.6;
const K_YAW: f64 = 1.5;
const K_SWAY: f64 = 0.5;

/// A vessel predicted with constant velocity from now, with its hull ellipse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictedVessel {
    /// Position now [m].
    pub x: f64,
    /// Position now [m].
    pub y: f64,
    /// World velocity [m/s].
    pub vx: f64,
    /// World velocity [m/s].
    pub vy: f64,
    /// Heading [rad].
    pub heading: f64,
    /// Hull ellipse semi-axis along the heading [m].
    pub a: f64,
    /// Hull ellipse semi-axis across the heading [m].
    pub b: f64,
}

impl PredictedVessel {
    /// Clearance of the disc centre `p` at time `t` from now to the hull ellipse inflated by
    /// `inflate` [m]: positive outside. A metric lower bound scaled from the ellipse's level
    /// value `q` (q = 1 on the inflated ellipse): `(sqrt(q) - 1) * min axis`.
    pub fn clearance(&self, p: [f64; 2], t: f64, inflate: f64) -> f64 {
        let (ox, oy) = (self.x + self.vx * t, self.y + self.vy * t);
        let (s, c) = self.heading.sin_cos();
        let (dx, dy) = (p[0] - ox, p[1] - oy);
        let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
        let (a, b) = (self.a + inflate, self.b + inflate);
        let q = (lx / a).powi(2) + (ly / b).powi(2);
        (q.sqrt() - 1.0) * a.min(b)
    }
}

/// Clearance of the disc centre `p` to the nearest blocked map cell minus `inflate` [m]
/// (the distance transform is centre to centre: half a cell is taken off). Infinite on a map
/// without obstacles or outside it (the half-planes handle what the grid does not cover).
pub fn quay_clearance(map: &OccupancyGrid, p: [f64; 2], inflate: f64) -> f64 {
    map.distance_to_obstacle(p[0], p[1]).map_or(f64::INFINITY, |d| d - 0.5 * map.resolution() - inflate)
}

/// What the cold start chose (for reports and tests).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColdStartChoice {
    /// Lateral offset from the path [m] (+ to port).
    pub offset: f64,
    /// Fraction of the reference speed.
    pub speed_fraction: f64,
    /// Smallest clearance of the guess to vessels and quays over stages 1..N [m] (>= 0: clear).
    pub clearance: f64,
}

/// Everything the rollout needs.
pub(crate) struct ColdStartInput<'a> {
    pub path: &'a ReferencePath,
    pub map: &'a OccupancyGrid,
    pub vessels: &'a [PredictedVessel],
    pub reference_speed: f64,
    pub thrust_limit: f64,
    /// Inflation of the vessel ellipses and quay distance: r_disc + delta [m].
    pub inflate: f64,
    pub tau: f64,
    pub n: usize,
}

/// Writes the chosen rollout from `z0` (with theta) into `xs` ((n+1) x 7) and `us` (n x 4).
pub(crate) fn rollout_guess(input: &ColdStartInput, z0: &State, xs: &mut [f64], us: &mut [f64]) -> ColdStartChoice {
    let (nx, nu) = (vessel::NX, vessel::NU);
    let mut best: Option<(ColdStartChoice, f64)> = None;
    let mut scratch_x = vec![0.0; xs.len()];
    let mut scratch_u = vec![0.0; us.len()];
    'search: for &offset in &LATERAL_OFFSETS {
        for &fraction in &SPEED_FRACTIONS {
            let (clearance, intrusion) = rollout(input, z0, offset, fraction, &mut scratch_x, &mut scratch_u);
            // Preference order: on the path and fast first; the first clear candidate wins.
            // Without one, the least total intrusion (what the soft rows' L1 penalty charges).
            let choice = ColdStartChoice { offset, speed_fraction: fraction, clearance };
            let better = match &best {
                None => true,
                Some((_, b)) => intrusion < *b,
            };
            if better {
                xs.copy_from_slice(&scratch_x);
                us.copy_from_slice(&scratch_u);
                best = Some((choice, intrusion));
            }
            if clearance >= 0.0 {
                break 'search;
            }
        }
    }
    debug_assert_eq!(xs.len(), (input.n + 1) * nx);
    debug_assert_eq!(us.len(), input.n * nu);
    best.map_or(ColdStartChoice { offset: 0.0, speed_fraction: 0.0, clearance: f64::NEG_INFINITY }, |(c, _)| c)
}

/// One candidate: track the path shifted by `offset` at `fraction * u_ref`; returns its
/// smallest clearance over stages 1..N and the sum of its intrusions (negative clearances).
fn rollout(input: &ColdStartInput, z0: &State, offset: f64, fraction: f64, xs: &mut [f64], us: &mut [f64]) -> (f64, f64) {
    let (nx, nu) = (vessel::NX, vessel::NU);
    let mut z = *z0;
    xs[..nx].copy_from_slice(z.as_slice());
    let mut clearance = f64::INFINITY;
    let mut intrusion = 0.0;
    let len = input.path.length();
    for k in 0..input.n {
        let f = feedback(input, &z, offset, fraction * input.reference_speed, len);
        us[k * nu..(k + 1) * nu].copy_from_slice(&f);
        z = vessel::rk4_step(&z, &Input::from_row_slice(&f), input.tau);
        xs[(k + 1) * nx..(k + 2) * nx].copy_from_slice(z.as_slice());
        let t = (k + 1) as f64 * input.tau;
        for p in vessel::disc_centres(z[0], z[1], z[2]) {
            for c in input.vessels.iter().map(|o| o.clearance(p, t, input.inflate)).chain([quay_clearance(input.map, p, input.inflate)]) {
                clearance = clearance.min(c);
                intrusion += (-c).max(0.0);
            }
        }
    }
    (clearance, intrusion)
}

/// Thrusts that steer towards the look-ahead point of the offset path at surge speed `u_d`.
fn feedback(input: &ColdStartInput, z: &State, offset: f64, u_d: f64, len: f64) -> [f64; 4] {
    let (m, d) = (vessel::M, vessel::D);
    let (u, v, r) = (z[3], z[4], z[5]);
    let theta = input.path.project([z[0], z[1]], z[6], LOOKAHEAD + 2.0);
    let s = (theta + LOOKAHEAD).min(len);
    let p = input.path.position(s);
    let t = input.path.tangent(s);
    let target = [p[0] - offset * t[1], p[1] + offset * t[0]];
    let heading_error = wrap_angle((target[1] - z[1]).atan2(target[0] - z[0]) - z[2]);
    let r_d = (K_HEADING * heading_error).clamp(-R_MAX, R_MAX);
    // Slow down while turning; turn on the spot when facing away from the target.
    let u_d = u_d * heading_error.cos().max(0.0);
    // Body-frame generalised forces from M nu' + C(nu) nu + D nu = tau (bench_problem.md).
    let tau_u = m[0] * K_SURGE * (u_d - u) + d[0] * u - m[1] * v * r;
    let tau_v = -m[1] * K_SWAY * v + d[1] * v + m[0] * u * r;
    let tau_r = m[2] * K_YAW * (r_d - r) + d[2] * r + (m[1] - m[0]) * u * v;
    // Allocation: tau_u = f1 + f2, tau_v = f3 + f4, tau_r = aa/2 (f2 - f1) + bb/2 (f3 - f4);
    // the yaw moment is split to minimise Qf (f1^2 + f2^2) + Qs (f3^2 + f4^2) with the
    // bench weights (most of it from the cheap surge pair).
    let (ha, hb) = (vessel::AA / 2.0, vessel::BB / 2.0);
    let (wf, ws) = (1.0 / 0.05, 1.0 / 1.0);
    let lambda = tau_r / (ha * ha * wf + hb * hb * ws);
    let (ds, dw) = (lambda * ha * wf, lambda * hb * ws);
    let lim = input.thrust_limit;
    [
        ((tau_u - ds) / 2.0).clamp(-lim, lim),
        ((tau_u + ds) / 2.0).clamp(-lim, lim),
        ((tau_v + dw) / 2.0).clamp(-lim, lim),
        ((tau_v - dw) / 2.0).clamp(-lim, lim),
    ]
}
