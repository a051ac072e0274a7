//! The smoothed BFS path as a time-indexed reference for the tracking NMPC.
//!
//! The path is a polyline parametrised by arc length s. Stage k of the tracker gets the point
//! at s_k, where s_0 is the projection of the ego and s_{k+1} = s_k + tau * v(s_k) with the
//! speed profile v(s) = min(u_ref, sqrt(2 a_stop (L - s))): constant u_ref (s_k = s_0 + u_ref
//! k tau) until the vessel must brake to stop at the end of the path L (the final goal, or
//! where a blocked path ends). Headings come from the path tangent averaged over a short
//! chord, so the corners of the shortcut polyline do not become heading steps, and are
//! unwrapped relative to the current heading so that no stage sees a 2 pi jump.

use crate::geometry::wrap_angle;

/// One stage of the tracking reference.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StageReference {
    /// Position [m].
    pub x: f64,
    /// Position [m].
    pub y: f64,
    /// Heading [rad], unwrapped relative to the previous stage (stage 0: to the ego heading).
    pub psi: f64,
    /// Surge speed [m/s].
    pub u: f64,
}

/// A polyline with cumulative arc length.
#[derive(Debug, Clone, Default)]
pub struct LocalReference {
    points: Vec<[f64; 2]>,
    s: Vec<f64>,
}

impl LocalReference {
    /// Empty reference with room for `capacity` vertices.
    pub fn with_capacity(capacity: usize) -> Self {
        Self { points: Vec::with_capacity(capacity), s: Vec::with_capacity(capacity) }
    }

    /// Replaces the polyline (consecutive duplicate vertices are dropped).
    pub fn set_points(&mut self, points: &[[f64; 2]]) {
        self.points.clear();
        self.s.clear();
        for &p in points {
            match self.points.last() {
                Some(&q) => {
                    let d = (p[0] - q[0]).hypot(p[1] - q[1]);
                    if d > 1e-9 {
                        let s = self.s[self.s.len() - 1] + d;
                        self.points.push(p);
                        self.s.push(s);
                    }
                }
                None => {
                    self.points.push(p);
                    self.s.push(0.0);
                }
            }
        }
    }

    /// Vertices.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }
    /// Length L [m] (0 for an empty or single-point reference).
    pub fn length(&self) -> f64 {
        self.s.last().copied().unwrap_or(0.0)
    }

    /// Point at arc length s (clamped to [0, L]); None when empty.
    pub fn position(&self, s: f64) -> Option<[f64; 2]> {
        let n = self.points.len();
        if n == 0 {
            return None;
        }
        if n == 1 || s <= 0.0 {
            return Some(self.points[0]);
        }
        if s >= self.length() {
            return Some(self.points[n - 1]);
        }
        let seg = self.s.partition_point(|&si| si <= s).clamp(1, n - 1) - 1;
        let t = (s - self.s[seg]) / (self.s[seg + 1] - self.s[seg]);
        let (a, b) = (self.points[seg], self.points[seg + 1]);
        Some([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])])
    }

    /// Tangent heading at s: direction of the chord from s - half_chord to s + half_chord
    /// (clamped to the path); None when the path has no length.
    pub fn heading(&self, s: f64, half_chord: f64) -> Option<f64> {
        let l = self.length();
        if l <= 0.0 {
            return None;
        }
        let (mut lo, mut hi) = ((s - half_chord).max(0.0), (s + half_chord).min(l));
        if hi - lo < 1e-6 {
            lo = (hi - 1e-3).max(0.0);
            hi = (lo + 1e-3).min(l);
        }
        let (a, b) = (self.position(lo)?, self.position(hi)?);
        Some((b[1] - a[1]).atan2(b[0] - a[0]))
    }

    /// Arc length of the point of the polyline closest to `p` (0 when empty).
    pub fn project(&self, p: [f64; 2]) -> f64 {
        let mut best = (f64::INFINITY, 0.0);
        for (k, w) in self.points.windows(2).enumerate() {
            let (a, b) = (w[0], w[1]);
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            let len2 = ex * ex + ey * ey;
            let t = (((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / len2).clamp(0.0, 1.0);
            let (qx, qy) = (a[0] + t * ex, a[1] + t * ey);
            let d2 = (p[0] - qx).powi(2) + (p[1] - qy).powi(2);
            if d2 < best.0 {
                best = (d2, self.s[k] + t * len2.sqrt());
            }
        }
        best.1
    }

    /// Fills `out` (one entry per stage) with the reference from arc length `s0`: stage k at
    /// s_k (see the module docs) with speed v(s_k), time step `tau`, cruise speed `u_ref`,
    /// braking deceleration `a_stop` [m/s^2], headings from a chord of 2 `half_chord`
    /// unwrapped starting from `psi_now`. A path shorter than the chord (the vessel has
    /// reached the end, or slightly overshot it, where the chord would point backwards) gets
    /// the heading `psi_short` on every stage instead.
    #[allow(clippy::too_many_arguments)]
    pub fn stage_references(&self, s0: f64, tau: f64, u_ref: f64, a_stop: f64, half_chord: f64, psi_now: f64, psi_short: f64, out: &mut [StageReference]) {
        let l = self.length();
        let speed = |s: f64| u_ref.min((2.0 * a_stop * (l - s).max(0.0)).sqrt());
        let short = l < 2.0 * half_chord;
        let mut s = s0.clamp(0.0, l);
        let mut psi_prev = psi_now;
        for r in out.iter_mut() {
            let p = self.position(s).unwrap_or([f64::NAN; 2]);
            let psi = if short { psi_short } else { self.heading(s, half_chord).unwrap_or(psi_short) };
            // Unwrap: closest branch to the previous stage's heading.
            let psi = psi_prev + wrap_angle(psi - psi_prev);
            let u = speed(s);
            *r = StageReference { x: p[0], y: p[1], psi, u };
            psi_prev = psi;
            s = (s + tau * u).min(l);
        }
    }
}

