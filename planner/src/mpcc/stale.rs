//! The last feasible plan, kept for the fail-operational fallback: after a failed or
//! over-budget solve the planner keeps executing the shifted remainder of its inputs (zero-order
//! hold over each tau interval, exactly as the model integrates them), for at most the horizon,
//! as long as the remainder of its predicted trajectory clears the *current* predictions of
//! the other vessels and the quays.

use super::cold_start::PredictedVessel;
use crate::map::OccupancyGrid;
use crate::vessel;

/// A copy of a solved plan's trajectory.
#[derive(Debug, Clone)]
pub(crate) struct StalePlan {
    /// States of stages 0..=N ((N+1) x nx).
    x: Vec<f64>,
    /// Inputs of stages 0..N-1 (N x nu).
    u: Vec<f64>,
    /// Whether a plan is held.
    valid: bool,
    /// Control periods since it was solved.
    pub age_ticks: usize,
    tau: f64,
    n: usize,
}

impl StalePlan {
    pub(crate) fn new(n: usize, tau: f64) -> Self {
        Self { x: vec![0.0; (n + 1) * vessel::NX], u: vec![0.0; n * vessel::NU], valid: false, age_ticks: 0, tau, n }
    }

    /// Keeps a freshly solved plan (age 0).
    pub(crate) fn store(&mut self, states: &[f64], inputs: &[f64]) {
        self.x.copy_from_slice(states);
        self.u.copy_from_slice(inputs);
        self.valid = true;
        self.age_ticks = 0;
    }

    pub(crate) fn forget(&mut self) {
        self.valid = false;
    }

    pub(crate) fn is_valid(&self) -> bool {
        self.valid
    }

    fn horizon(&self) -> f64 {
        self.n as f64 * self.tau
    }

    /// The plan's input at time `t` after it was solved (zero-order hold per interval).
    pub(crate) fn input_at(&self, t: f64) -> [f64; 4] {
        let nu = vessel::NU;
        let k = ((t / self.tau).floor().max(0.0) as usize).min(self.n - 1);
        let mut f = [0.0; 4];
        f.copy_from_slice(&self.u[k * nu..(k + 1) * nu]);
        f
    }

    /// The plan's state at time `t` (linear between stages, the last stage beyond the end).
    pub(crate) fn state_at(&self, t: f64, out: &mut [f64]) {
        let nx = vessel::NX;
        let s = (t / self.tau).max(0.0);
        let k0 = (s.floor() as usize).min(self.n);
        let k1 = (k0 + 1).min(self.n);
        let w = if k0 == k1 { 0.0 } else { s - k0 as f64 };
        for i in 0..nx {
            let (a, b) = (self.x[k0 * nx + i], self.x[k1 * nx + i]);
            out[i] = a + w * (b - a);
        }
    }

    /// Whether the remainder from `t0` (seconds after the plan was solved) to the end of its
    /// horizon exists and clears `vessels` (predicted from now, i.e. from `t0`) and the quays,
    /// every footprint disc by `inflate_vessels` / `inflate_quays` [m].
    pub(crate) fn remainder_clear(&self, t0: f64, vessels: &[PredictedVessel], map: &OccupancyGrid, inflate_vessels: f64, inflate_quays: f64) -> bool {
        if !self.valid || t0 >= self.horizon() {
            return false;
        }
        let nx = vessel::NX;
        let first = (t0 / self.tau).ceil() as usize;
        (first..=self.n).all(|k| {
            let xk = &self.x[k * nx..(k + 1) * nx];
            let t = k as f64 * self.tau - t0;
            vessel::disc_centres(xk[0], xk[1], xk[2]).iter().all(|&p| {
                vessels.iter().all(|o| o.clearance(p, t, inflate_vessels) >= 0.0)
                    && super::cold_start::quay_clearance(map, p, inflate_quays) >= 0.0
            })
        })
    }

    /// The remainder from `t0` resampled on the solver's stages (the last stage repeated
    /// beyond the end), as an initial guess.
    pub(crate) fn shifted_guess(&self, t0: f64, xs: &mut [f64], us: &mut [f64]) {
        let (nx, nu) = (vessel::NX, vessel::NU);
        for k in 0..=self.n {
            self.state_at(t0 + k as f64 * self.tau, &mut xs[k * nx..(k + 1) * nx]);
            if k < self.n {
                us[k * nu..(k + 1) * nu].copy_from_slice(&self.input_at(t0 + k as f64 * self.tau));
            }
        }
    }
}
