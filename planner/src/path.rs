//! Global reference path: a C2 cubic spline through M waypoints, parametrised by (very nearly)
//! arc length theta, cut into the per-stage cubic segments the MPCC model takes (paper
//! section II-D, `bench_problem.md` "Per-stage run-time parameters").
//!
//! # Construction
//! 1. A **natural** cubic spline (zero second derivative at both ends) through the waypoints in
//!    a chordal parameter; the knot intervals are then iterated to the arc lengths of the
//!    segments until they agree to 1e-9 m (a few iterations).
//! 2. That curve is sampled at short intervals (at most `max_segment_length`, 2 m by default),
//!    the exact arc length of every sample is integrated (Gauss-Legendre), and a second
//!    natural cubic spline is fitted through the samples *with the arc lengths as knots*.
//!    Halving the sample spacing (only between the waypoints where it is needed, down to
//!    2 cm) is repeated until the speed |d p / d theta| deviates from 1 by less than
//!    `speed_tolerance` (2e-4 by default) along the whole path.
//!
//! The result is C2 in theta, passes exactly through the waypoints (they are samples), and
//! theta is the distance travelled to within `speed_tolerance`. Natural end conditions are
//! chosen over not-a-knot because they make the curvature zero at the goal, so the straight
//! extension past the end of the path (on which the vessel stops) is C2 with the spline.
//!
//! # Evaluation outside [0, L]
//! [`ReferencePath::position`] is by definition what the model sees for that theta: for
//! theta < 0 the first segment's cubic (extrapolated), for theta >= L the straight
//! extension along the final tangent ([`ReferencePath::extension_segment`]).

use thiserror::Error;

/// Why a path could not be built.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PathError {
    /// Fewer than two waypoints.
    #[error("a reference path needs at least 2 waypoints, got {0}")]
    TooFewWaypoints(usize),
    /// A waypoint coordinate is NaN or infinite.
    #[error("waypoint {index} is not finite: [{x}, {y}]")]
    NonFinite {
        /// Index of the waypoint.
        index: usize,
        /// Its x.
        x: f64,
        /// Its y.
        y: f64,
    },
    /// Two consecutive waypoints coincide (closer than 1 micrometre).
    #[error("waypoints {index} and {next} coincide (distance {distance:e} m)", next = index + 1)]
    DuplicateWaypoint {
        /// Index of the first of the two.
        index: usize,
        /// Their distance \[m\].
        distance: f64,
    },
    /// Invalid [`PathSettings`].
    #[error("invalid path settings: {0}")]
    InvalidSettings(&'static str),
}

/// Settings of the arc-length re-parametrisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSettings {
    /// Longest segment of the arc-length spline \[m\]; halved until `speed_tolerance` is met.
    pub max_segment_length: f64,
    /// Largest accepted deviation of |d p / d theta| from 1.
    pub speed_tolerance: f64,
}

impl Default for PathSettings {
    fn default() -> Self {
        Self { max_segment_length: 2.0, speed_tolerance: 2e-4 }
    }
}

impl PathSettings {
    /// Checks that both fields are finite and positive.
    pub fn validate(&self) -> Result<(), PathError> {
        if !(self.max_segment_length.is_finite() && self.max_segment_length > 0.0) {
            return Err(PathError::InvalidSettings("max_segment_length must be finite and > 0"));
        }
        if !(self.speed_tolerance.is_finite() && self.speed_tolerance > 0.0) {
            return Err(PathError::InvalidSettings("speed_tolerance must be finite and > 0"));
        }
        Ok(())
    }
}

/// One path segment in the layout the MPCC model takes per stage:
/// x_p(s) = ax s^3 + bx s^2 + cx s + dx, y_p(s) likewise, with s = theta - theta_start.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SegmentCoeffs {
    /// Cubic coefficient of x_p.
    pub ax: f64,
    /// Quadratic coefficient of x_p.
    pub bx: f64,
    /// Linear coefficient of x_p.
    pub cx: f64,
    /// Constant coefficient of x_p.
    pub dx: f64,
    /// Cubic coefficient of y_p.
    pub ay: f64,
    /// Quadratic coefficient of y_p.
    pub by: f64,
    /// Linear coefficient of y_p.
    pub cy: f64,
    /// Constant coefficient of y_p.
    pub dy: f64,
    /// theta at which s = 0.
    pub theta_start: f64,
    /// theta at which the segment ends (`f64::INFINITY` for the extension past the goal).
    /// Not a model parameter.
    pub theta_end: f64,
}

impl SegmentCoeffs {
    /// The 9 model parameters in the order [ax, bx, cx, dx, ay, by, cy, dy, theta_start].
    pub fn to_params(&self) -> [f64; 9] {
        [self.ax, self.bx, self.cx, self.dx, self.ay, self.by, self.cy, self.dy, self.theta_start]
    }
    /// (x_p, y_p) at `theta` (the cubic is evaluated also outside [theta_start, theta_end]).
    pub fn position(&self, theta: f64) -> [f64; 2] {
        let s = theta - self.theta_start;
        [((self.ax * s + self.bx) * s + self.cx) * s + self.dx, ((self.ay * s + self.by) * s + self.cy) * s + self.dy]
    }
    /// (x_p', y_p') = d p / d theta at `theta` (not normalised).
    pub fn derivative(&self, theta: f64) -> [f64; 2] {
        let s = theta - self.theta_start;
        [(3.0 * self.ax * s + 2.0 * self.bx) * s + self.cx, (3.0 * self.ay * s + 2.0 * self.by) * s + self.cy]
    }
    /// d^2 p / d theta^2 at `theta`.
    pub fn second_derivative(&self, theta: f64) -> [f64; 2] {
        let s = theta - self.theta_start;
        [6.0 * self.ax * s + 2.0 * self.bx, 6.0 * self.ay * s + 2.0 * self.by]
    }
}

/// One coordinate of a cubic piece in a local parameter u = t - t_start.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Cubic {
    a: f64,
    b: f64,
    c: f64,
    d: f64,
}

impl Cubic {
    fn eval(&self, u: f64) -> f64 {
        ((self.a * u + self.b) * u + self.c) * u + self.d
    }
    fn deriv(&self, u: f64) -> f64 {
        (3.0 * self.a * u + 2.0 * self.b) * u + self.c
    }
}

/// A planar natural cubic spline over knots `t` (strictly increasing).
#[derive(Debug, Clone)]
struct Spline2 {
    t: Vec<f64>,
    x: Vec<Cubic>,
    y: Vec<Cubic>,
}

/// Natural cubic spline coefficients of one coordinate (Thomas algorithm on the second
/// derivatives M_i, M_0 = M_{n-1} = 0).
fn natural_spline_1d(t: &[f64], v: &[f64]) -> Vec<Cubic> {
    let n = t.len();
    let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let mut m = vec![0.0; n];
    if n > 2 {
        // Interior equations h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1} = rhs_i.
        let k = n - 2;
        let mut diag = vec![0.0; k];
        let mut rhs = vec![0.0; k];
        for i in 1..n - 1 {
            diag[i - 1] = 2.0 * (h[i - 1] + h[i]);
            rhs[i - 1] = 6.0 * ((v[i + 1] - v[i]) / h[i] - (v[i] - v[i - 1]) / h[i - 1]);
        }
        // Forward elimination; sub- and super-diagonal of row r are h[r] and h[r + 1].
        for r in 1..k {
            let w = h[r] / diag[r - 1];
            diag[r] -= w * h[r];
            rhs[r] -= w * rhs[r - 1];
        }
        m[k] = rhs[k - 1] / diag[k - 1];
        for r in (0..k - 1).rev() {
            m[r + 1] = (rhs[r] - h[r + 1] * m[r + 2]) / diag[r];
        }
    }
    (0..n - 1)
        .map(|i| Cubic {
            a: (m[i + 1] - m[i]) / (6.0 * h[i]),
            b: m[i] / 2.0,
            c: (v[i + 1] - v[i]) / h[i] - h[i] * (2.0 * m[i] + m[i + 1]) / 6.0,
            d: v[i],
        })
        .collect()
}

impl Spline2 {
    fn fit(t: Vec<f64>, pts: &[[f64; 2]]) -> Self {
        let xs: Vec<f64> = pts.iter().map(|p| p[0]).collect();
        let ys: Vec<f64> = pts.iter().map(|p| p[1]).collect();
        let x = natural_spline_1d(&t, &xs);
        let y = natural_spline_1d(&t, &ys);
        Self { t, x, y }
    }
    fn point(&self, i: usize, u: f64) -> [f64; 2] {
        [self.x[i].eval(u), self.y[i].eval(u)]
    }
    fn speed(&self, i: usize, u: f64) -> f64 {
        self.x[i].deriv(u).hypot(self.y[i].deriv(u))
    }
    /// Arc length of segment `i` between local parameters u0 and u1 (composite 5-point
    /// Gauss-Legendre on 4 panels: exact to ~1e-12 for the smooth speeds met here).
    fn arc_length(&self, i: usize, u0: f64, u1: f64) -> f64 {
        const X: [f64; 5] = [0.0, -0.538_469_310_105_683_1, 0.538_469_310_105_683_1, -0.906_179_845_938_664, 0.906_179_845_938_664];
        const W: [f64; 5] = [0.568_888_888_888_888_9, 0.478_628_670_499_366_5, 0.478_628_670_499_366_5, 0.236_926_885_056_189_1, 0.236_926_885_056_189_1];
        const PANELS: usize = 4;
        let hp = (u1 - u0) / PANELS as f64;
        let mut sum = 0.0;
        for p in 0..PANELS {
            let mid = u0 + (p as f64 + 0.5) * hp;
            for (x, w) in X.iter().zip(W) {
                sum += w * self.speed(i, mid + 0.5 * hp * x);
            }
        }
        sum * 0.5 * hp
    }
}

/// Global reference path parametrised by arc length theta (see the module docs).
#[derive(Debug, Clone)]
pub struct ReferencePath {
    segments: Vec<SegmentCoeffs>,
    waypoints: Vec<[f64; 2]>,
    waypoint_thetas: Vec<f64>,
    length: f64,
}

impl ReferencePath {
    /// Builds the path with [`PathSettings::default`].
    pub fn from_waypoints(waypoints: &[[f64; 2]]) -> Result<Self, PathError> {
        Self::from_waypoints_with(waypoints, &PathSettings::default())
    }

    /// Builds the path through `waypoints` (at least 2, finite, no two consecutive equal).
    pub fn from_waypoints_with(waypoints: &[[f64; 2]], settings: &PathSettings) -> Result<Self, PathError> {
        settings.validate()?;
        if waypoints.len() < 2 {
            return Err(PathError::TooFewWaypoints(waypoints.len()));
        }
        for (index, p) in waypoints.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(PathError::NonFinite { index, x: p[0], y: p[1] });
            }
        }
        for (index, w) in waypoints.windows(2).enumerate() {
            let distance = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            if distance < 1e-6 {
                return Err(PathError::DuplicateWaypoint { index, distance });
            }
        }

        // Step 1: chordal natural spline, knot intervals iterated to the segment arc lengths.
        let mut knots = cumulative(waypoints.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])));
        let mut coarse = Spline2::fit(knots.clone(), waypoints);
        for _ in 0..50 {
            let lengths: Vec<f64> = (0..waypoints.len() - 1).map(|i| coarse.arc_length(i, 0.0, knots[i + 1] - knots[i])).collect();
            let mismatch = lengths.iter().zip(knots.windows(2)).map(|(l, k)| (l - (k[1] - k[0])).abs()).fold(0.0, f64::max);
            knots = cumulative(lengths.into_iter());
            coarse = Spline2::fit(knots.clone(), waypoints);
            if mismatch < 1e-9 {
                break;
            }
        }

        // Step 2: sample and refit in arc length; halve the sample spacing only within the
        // waypoint intervals whose speed is off, until |dp/dtheta| = 1 within tolerance.
        let n_wp_seg = waypoints.len() - 1;
        let mut max_len = vec![settings.max_segment_length; n_wp_seg];
        let mut best: Option<(Spline2, Vec<f64>, f64)> = None;
        for _ in 0..14 {
            let (fine, wp_thetas) = refit_in_arc_length(&coarse, waypoints, &max_len);
            let devs = speed_deviation_per_interval(&fine, &wp_thetas);
            let dev = devs.iter().copied().fold(0.0, f64::max);
            let done = dev <= settings.speed_tolerance;
            for (len, d) in max_len.iter_mut().zip(&devs) {
                if *d > settings.speed_tolerance {
                    *len = (*len * 0.5).max(0.02);
                }
            }
            if best.as_ref().map_or(true, |b| dev < b.2) {
                best = Some((fine, wp_thetas, dev));
            }
            if done {
                break;
            }
        }
        // `best` is always set: the loop runs at least once.
        let (fine, waypoint_thetas, _) = best.ok_or(PathError::InvalidSettings("internal: no refit"))?;
        let length = *fine.t.last().unwrap_or(&0.0);
        let segments = (0..fine.x.len())
            .map(|i| SegmentCoeffs {
                ax: fine.x[i].a,
                bx: fine.x[i].b,
                cx: fine.x[i].c,
                dx: fine.x[i].d,
                ay: fine.y[i].a,
                by: fine.y[i].b,
                cy: fine.y[i].c,
                dy: fine.y[i].d,
                theta_start: fine.t[i],
                theta_end: fine.t[i + 1],
            })
            .collect();
        Ok(Self { segments, waypoints: waypoints.to_vec(), waypoint_thetas, length })
    }

    /// Path length L \[m\] (theta of the final waypoint).
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Number of spline segments (the extension past the goal not counted).
    pub fn segment_count(&self) -> usize {
        self.segments.len()
    }

    /// The waypoints the path was built from.
    pub fn waypoints(&self) -> &[[f64; 2]] {
        &self.waypoints
    }

    /// theta of every waypoint (the first is 0, the last is [`Self::length`]).
    pub fn waypoint_thetas(&self) -> &[f64] {
        &self.waypoint_thetas
    }

    /// Index of the segment that contains `theta`: 0 for theta < 0 (the first cubic is
    /// extrapolated), [`Self::segment_count`] (the straight extension) for theta >= L or NaN;
    /// at a junction the later segment.
    pub fn segment_index(&self, theta: f64) -> usize {
        if theta.is_nan() || theta >= self.length {
            return self.segments.len();
        }
        // Number of segments whose start is <= theta, minus one.
        self.segments.partition_point(|s| s.theta_start <= theta).saturating_sub(1)
    }

    /// Coefficients of segment `i`; any `i >= segment_count()` gives the extension segment.
    pub fn segment_coefficients(&self, i: usize) -> SegmentCoeffs {
        match self.segments.get(i) {
            Some(s) => *s,
            None => self.extension_segment(),
        }
    }

    /// The straight line past the goal along the final tangent, as a segment with
    /// theta_start = L and theta_end = infinity.
    pub fn extension_segment(&self) -> SegmentCoeffs {
        let last = self.segments[self.segments.len() - 1];
        let p = last.position(self.length);
        let t = normalise(last.derivative(self.length));
        SegmentCoeffs { ax: 0.0, bx: 0.0, cx: t[0], dx: p[0], ay: 0.0, by: 0.0, cy: t[1], dy: p[1], theta_start: self.length, theta_end: f64::INFINITY }
    }

    /// Path point at `theta` (see the module docs for theta outside [0, L]).
    pub fn position(&self, theta: f64) -> [f64; 2] {
        self.segment_coefficients(self.segment_index(theta)).position(theta)
    }

    /// Unit tangent at `theta`.
    pub fn tangent(&self, theta: f64) -> [f64; 2] {
        normalise(self.derivative(theta))
    }

    /// d p / d theta at `theta` (norm 1 within `speed_tolerance` on [0, L]).
    pub fn derivative(&self, theta: f64) -> [f64; 2] {
        self.segment_coefficients(self.segment_index(theta)).derivative(theta)
    }

    /// Signed curvature at `theta` (positive turning left) \[1/m\].
    pub fn curvature(&self, theta: f64) -> f64 {
        let seg = self.segment_coefficients(self.segment_index(theta));
        let d1 = seg.derivative(theta);
        let d2 = seg.second_derivative(theta);
        let sp = d1[0].hypot(d1[1]);
        (d1[0] * d2[1] - d1[1] * d2[0]) / (sp * sp * sp).max(1e-12)
    }

    /// theta of the path point closest to `point`, searched only in
    /// [max(0, theta_guess - window), theta_guess + window] so that it cannot jump to another
    /// branch of a loop or a junction. The search may go past L onto the straight extension.
    /// A non-finite `theta_guess` is replaced by 0; a non-finite `point` or a window that is
    /// not finite and positive returns the guess clamped to >= 0, without searching.
    pub fn project(&self, point: [f64; 2], theta_guess: f64, window: f64) -> f64 {
        let guess = if theta_guess.is_finite() { theta_guess.max(0.0) } else { 0.0 };
        if !(point[0].is_finite() && point[1].is_finite() && window.is_finite() && window > 0.0) {
            return guess;
        }
        let lo = (guess - window).max(0.0);
        let hi = guess + window;
        let dist2 = |th: f64| {
            let p = self.position(th);
            (p[0] - point[0]).powi(2) + (p[1] - point[1]).powi(2)
        };
        // Coarse scan at <= 5 cm (at most 4000 samples) then golden section in the bracket.
        let n = (((hi - lo) / 0.05).ceil() as usize).clamp(2, 4000);
        let step = (hi - lo) / n as f64;
        let (mut best_i, mut best_d) = (0usize, f64::INFINITY);
        for i in 0..=n {
            let d = dist2(lo + step * i as f64);
            if d < best_d {
                best_d = d;
                best_i = i;
            }
        }
        let mut a = (lo + step * (best_i as f64 - 1.0)).max(lo);
        let mut b = (lo + step * (best_i as f64 + 1.0)).min(hi);
        const INV_PHI: f64 = 0.618_033_988_749_894_9;
        let mut c = b - INV_PHI * (b - a);
        let mut d = a + INV_PHI * (b - a);
        let (mut fc, mut fd) = (dist2(c), dist2(d));
        for _ in 0..60 {
            if fc < fd {
                b = d;
                d = c;
                fd = fc;
                c = b - INV_PHI * (b - a);
                fc = dist2(c);
            } else {
                a = c;
                c = d;
                fc = fd;
                d = a + INV_PHI * (b - a);
                fd = dist2(d);
            }
        }
        0.5 * (a + b)
    }

    /// For every stage, the segment that contains that stage's theta (from the previous plan):
    /// allocating twin of [`Self::stage_segments_into`].
    pub fn stage_segments(&self, theta_per_stage: &[f64]) -> Vec<SegmentCoeffs> {
        theta_per_stage.iter().map(|&th| self.segment_coefficients(self.segment_index(th))).collect()
    }

    /// Writes into `out[k]` the segment containing `theta_per_stage[k]` for
    /// k < min(len of both); past the goal it is the straight [`Self::extension_segment`].
    pub fn stage_segments_into(&self, theta_per_stage: &[f64], out: &mut [SegmentCoeffs]) {
        for (o, &th) in out.iter_mut().zip(theta_per_stage) {
            *o = self.segment_coefficients(self.segment_index(th));
        }
    }
}

fn cumulative(steps: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut out = vec![0.0];
    let mut acc = 0.0;
    for s in steps {
        acc += s;
        out.push(acc);
    }
    out
}

fn normalise(v: [f64; 2]) -> [f64; 2] {
    let n = v[0].hypot(v[1]);
    if n > 0.0 && n.is_finite() {
        [v[0] / n, v[1] / n]
    } else {
        [1.0, 0.0]
    }
}

/// Samples `coarse` at <= `max_len[i]` spacing within waypoint interval i (every waypoint
/// is a sample, taken exactly), integrates the arc length of every sample and fits a natural
/// spline with the arc lengths as knots. Returns the new spline and the theta of each waypoint.
fn refit_in_arc_length(coarse: &Spline2, waypoints: &[[f64; 2]], max_len: &[f64]) -> (Spline2, Vec<f64>) {
    let mut pts = vec![waypoints[0]];
    let mut s = vec![0.0];
    let mut wp_thetas = vec![0.0];
    for i in 0..coarse.x.len() {
        let h = coarse.t[i + 1] - coarse.t[i];
        let n = ((h / max_len[i]).ceil() as usize).max(1);
        let du = h / n as f64;
        for j in 0..n {
            let (u0, u1) = (du * j as f64, du * (j + 1) as f64);
            let next = s[s.len() - 1] + coarse.arc_length(i, u0, u1);
            s.push(next);
            pts.push(if j + 1 == n { waypoints[i + 1] } else { coarse.point(i, u1) });
        }
        wp_thetas.push(s[s.len() - 1]);
    }
    (Spline2::fit(s, &pts), wp_thetas)
}

/// max |speed - 1| (16 samples per spline segment) within each waypoint interval.
fn speed_deviation_per_interval(sp: &Spline2, wp_thetas: &[f64]) -> Vec<f64> {
    let mut devs = vec![0.0f64; wp_thetas.len() - 1];
    let mut interval = 0;
    for i in 0..sp.x.len() {
        // Segments never straddle a waypoint: the waypoints are knots.
        while interval + 1 < devs.len() && sp.t[i] >= wp_thetas[interval + 1] {
            interval += 1;
        }
        let h = sp.t[i + 1] - sp.t[i];
        for j in 0..=16 {
            devs[interval] = devs[interval].max((sp.speed(i, h * j as f64 / 16.0) - 1.0).abs());
        }
    }
    devs
}
