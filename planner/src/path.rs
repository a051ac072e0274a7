//! Global reference path: a C2 cubic spline through M waypoints, parametrised by (very nearly)
//! arc length theta, cut into the per-stage cubic segments the MPCC model takes (paper
//! section II-D, `bench_problem.md` "Per-stage run-time parameters").
//!
//! # Construction
//! 1. A **natural** cubic spline (zero second derivative at both ends) through the waypoints in
//!    a chordal parameter; the knot intervals are then iterated to the arc lengths of the
//!    segments until they agree to 1e-9 m (a few iterations).
//! 2. **Bound on the distance to the waypoint polyline.** One spline through all waypoints
//!    overshoots at sharp corners and turn-backs (a U-turn of 5 m between two 95 m legs swings
//!    20 m to the side, across both quays of a canal). Every point of the path between
//!    waypoints i and i + 1 must lie within [`PathSettings::max_deviation`] (2.5 m by default)
//!    of the polyline segment from waypoint i to i + 1. Where the spline of step 1 does not,
//!    extra interpolation points are *pinned on that polyline segment*, graded geometrically
//!    from both of its ends (at d, 2d, 4d, ... up to 0.4 of the segment, d = 2 x the bound at
//!    first), and step 1 is repeated; d is halved while the segment still fails, down to
//!    [`MIN_PIN_SPACING`]. The pinned points lie on the polyline, so the spline is held to it
//!    near the corners. Waypoint lists whose spline already keeps the bound (every smooth list,
//!    among them all the committed scenario suites) get no pins and the same path as without
//!    this step. A list that still fails is rejected ([`PathError::LeavesPolyline`]).
//! 3. That curve is sampled at short intervals (at most `max_segment_length`, 2 m by default),
//!    the exact arc length of every sample is integrated (Gauss-Legendre), and a second
//!    natural cubic spline is fitted through the samples *with the arc lengths as knots*.
//!    Halving the sample spacing (only between the waypoints where it is needed, down to
//!    2 cm) is repeated until the speed |d p / d theta|, checked at 16 samples per segment,
//!    deviates from 1 by less than 90 % of `speed_tolerance` (2e-4 by default) along the whole
//!    path, so that it stays within the tolerance between the samples. A curve on which that cannot
//!    be reached has a cusp (a waypoint list that turns straight back on itself): it is
//!    rejected ([`PathError::Cusp`]) rather than returned with a wrong parametrisation.
//! 4. The finished path is checked once more against the bound of step 2, sampled every
//!    5 cm or closer ([`ReferencePath::polyline_deviation`] is the measured maximum).
//!
//! The result is C2 in theta, passes exactly through the waypoints (they are samples), and
//! theta is the distance travelled to within `speed_tolerance`. Natural end conditions are
//! chosen over not-a-knot because they make the curvature zero at the goal, so the straight
//! extension past the end of the path (on which the vessel stops) is C2 with the spline.
//!
//! # Limits
//! At most [`MAX_WAYPOINTS`] waypoints and a polyline of at most [`MAX_POLYLINE_LENGTH`]: the
//! path is stored as one cubic per <= 2 m (more near tight corners), so these keep a path
//! below a few tens of MB and its construction well under a second.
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
    /// More than [`MAX_WAYPOINTS`] waypoints.
    #[error("a reference path takes at most {max} waypoints, got {count}")]
    TooManyWaypoints {
        /// Waypoints given.
        count: usize,
        /// The limit.
        max: usize,
    },
    /// The waypoint polyline is longer than [`MAX_POLYLINE_LENGTH`].
    #[error("the waypoint polyline is {length:.0} m long; at most {max:.0} m is accepted")]
    TooLong {
        /// Polyline length \[m\].
        length: f64,
        /// The limit \[m\].
        max: f64,
    },
    /// Even with points pinned on the polyline the path leaves it by more than the bound.
    #[error(
        "the path between waypoints {index} and {next} cannot be kept within {bound} m of the waypoint polyline \
         (it leaves it by {deviation:.2} m): the corners there are too sharp for a smooth path; \
         add waypoints that describe the turn",
        next = index + 1
    )]
    LeavesPolyline {
        /// First waypoint of the interval.
        index: usize,
        /// Largest distance from the polyline segment \[m\].
        deviation: f64,
        /// [`PathSettings::max_deviation`] \[m\].
        bound: f64,
    },
    /// The path would stop and reverse (a cusp): the waypoints turn straight back on themselves.
    #[error(
        "the waypoints turn back on themselves near waypoint {index} (turn of {turn_degrees:.1} degrees): \
         the path would have a cusp that no boat can follow; add waypoints that describe a turning circle"
    )]
    Cusp {
        /// The waypoint nearest to the cusp.
        index: usize,
        /// Heading change of the polyline at that waypoint \[deg\] (180 = straight back).
        turn_degrees: f64,
    },
    /// Invalid [`PathSettings`].
    #[error("invalid path settings: {0}")]
    InvalidSettings(&'static str),
}

/// Most waypoints a path takes.
pub const MAX_WAYPOINTS: usize = 10_000;
/// Longest waypoint polyline \[m\] (100 km: hours of travel for any canal vessel).
pub const MAX_POLYLINE_LENGTH: f64 = 100_000.0;
/// Closest spacing of the points pinned on the polyline near a corner \[m\] (step 2 of the
/// construction); a corner that needs closer pins is rejected.
pub const MIN_PIN_SPACING: f64 = 0.02;

/// Settings of the arc-length re-parametrisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSettings {
    /// Longest segment of the arc-length spline \[m\]; halved until `speed_tolerance` is met.
    pub max_segment_length: f64,
    /// Largest accepted deviation of |d p / d theta| from 1.
    pub speed_tolerance: f64,
    /// Largest distance \[m\] of the path between waypoints i and i + 1 from the polyline
    /// segment joining them (2.5 m by default: a tenth of the 20-25 m canals of the built-in
    /// maps, so a path whose waypoints keep 2.5 m plus half a beam from the quays stays in the
    /// water; it is also above the 2.2 m the smooth junction paths of the committed suites
    /// need, so that they keep their shape).
    pub max_deviation: f64,
}

impl Default for PathSettings {
    fn default() -> Self {
        Self { max_segment_length: 2.0, speed_tolerance: 2e-4, max_deviation: 2.5 }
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
        if !(self.max_deviation.is_finite() && self.max_deviation >= 10.0 * MIN_PIN_SPACING) {
            return Err(PathError::InvalidSettings("max_deviation must be finite and >= 0.2 m"));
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
    polyline_deviation: f64,
}

impl ReferencePath {
    /// Builds the path with [`PathSettings::default`].
    pub fn from_waypoints(waypoints: &[[f64; 2]]) -> Result<Self, PathError> {
        Self::from_waypoints_with(waypoints, &PathSettings::default())
    }

    /// Builds the path through `waypoints` (at least 2 and at most [`MAX_WAYPOINTS`], finite,
    /// no two consecutive equal, polyline at most [`MAX_POLYLINE_LENGTH`]) that keeps within
    /// `settings.max_deviation` of the waypoint polyline (see the module docs).
    pub fn from_waypoints_with(waypoints: &[[f64; 2]], settings: &PathSettings) -> Result<Self, PathError> {
        settings.validate()?;
        if waypoints.len() < 2 {
            return Err(PathError::TooFewWaypoints(waypoints.len()));
        }
        if waypoints.len() > MAX_WAYPOINTS {
            return Err(PathError::TooManyWaypoints { count: waypoints.len(), max: MAX_WAYPOINTS });
        }
        for (index, p) in waypoints.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(PathError::NonFinite { index, x: p[0], y: p[1] });
            }
        }
        let seg_len: Vec<f64> = waypoints.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).collect();
        for (index, &distance) in seg_len.iter().enumerate() {
            if distance < 1e-6 {
                return Err(PathError::DuplicateWaypoint { index, distance });
            }
        }
        let total: f64 = seg_len.iter().sum();
        if !(total <= MAX_POLYLINE_LENGTH) {
            return Err(PathError::TooLong { length: total, max: MAX_POLYLINE_LENGTH });
        }
        let bound = settings.max_deviation;

        // Steps 1 and 2: chordal natural spline in (nearly) arc length, with points pinned on
        // the polyline segments it leaves by more than the bound. The check uses a margin so
        // that the arc-length refit (which follows this curve to well under a millimetre)
        // keeps the bound too.
        let n_wp_seg = waypoints.len() - 1;
        let mut pin: Vec<Option<f64>> = vec![None; n_wp_seg];
        let mut rounds = 0usize;
        let (points, wp_index, coarse) = loop {
            let (points, wp_index) = pinned_points(waypoints, &seg_len, &pin);
            let coarse = chordal_arc_spline(&points);
            let devs = interval_deviations(&coarse, &wp_index, waypoints, 0.1);
            let failing: Vec<usize> = (0..n_wp_seg).filter(|&i| devs[i] > PIN_MARGIN * bound).collect();
            if failing.is_empty() {
                break (points, wp_index, coarse);
            }
            rounds += 1;
            for &i in &failing {
                let next = pin[i].map_or(2.0 * bound, |d| 0.5 * d);
                if next < MIN_PIN_SPACING || rounds > MAX_PIN_ROUNDS {
                    return Err(PathError::LeavesPolyline { index: i, deviation: devs[i], bound });
                }
                pin[i] = Some(next);
                // The overshoot of a segment is driven by the corners at its ends, so its
                // neighbours are held to the polyline as well.
                for j in [i.wrapping_sub(1), i + 1] {
                    if j < n_wp_seg && pin[j].is_none() {
                        pin[j] = Some(2.0 * bound);
                    }
                }
            }
        };

        // Step 3: sample and refit in arc length; halve the sample spacing only within the
        // point intervals whose speed is off, until |dp/dtheta| = 1 within tolerance.
        // The speed is checked at samples, so refinement aims at 90 % of the tolerance: the
        // maximum between the samples stays within the tolerance itself.
        let speed_target = SPEED_MARGIN * settings.speed_tolerance;
        let n_pt_seg = points.len() - 1;
        let mut max_len = vec![settings.max_segment_length; n_pt_seg];
        let mut best: Option<(Spline2, Vec<f64>, Vec<usize>, Vec<f64>)> = None;
        for _ in 0..14 {
            let (fine, pt_thetas, pt_knots) = refit_in_arc_length(&coarse, &points, &max_len);
            let devs = speed_deviation_per_interval(&fine, &pt_thetas);
            let dev = devs.iter().copied().fold(0.0, f64::max);
            let done = dev <= speed_target;
            for (len, d) in max_len.iter_mut().zip(&devs) {
                if *d > speed_target {
                    *len = (*len * 0.5).max(0.02);
                }
            }
            if best.as_ref().map_or(true, |b| dev < b.3.iter().copied().fold(0.0, f64::max)) {
                best = Some((fine, pt_thetas, pt_knots, devs));
            }
            if done {
                break;
            }
        }
        // `best` is always set: the loop runs at least once.
        let (fine, pt_thetas, pt_knots, speed_devs) = best.ok_or(PathError::InvalidSettings("internal: no refit"))?;
        if let Some((worst, _)) = speed_devs.iter().enumerate().filter(|(_, d)| **d > settings.speed_tolerance).max_by(|a, b| a.1.total_cmp(b.1)) {
            // The point interval `worst` lies in waypoint interval i: name its sharper end.
            let i = wp_index.partition_point(|&k| k <= worst).saturating_sub(1).min(n_wp_seg - 1);
            let (index, turn) = [i, i + 1].into_iter().map(|k| (k, turn_angle(waypoints, k))).max_by(|a, b| a.1.total_cmp(&b.1)).unwrap_or((i, 0.0));
            return Err(PathError::Cusp { index, turn_degrees: turn.to_degrees() });
        }
        let fine_wp_knots: Vec<usize> = wp_index.iter().map(|&k| pt_knots[k]).collect();
        let waypoint_thetas: Vec<f64> = wp_index.iter().map(|&k| pt_thetas[k]).collect();

        // Step 4: the finished path against the bound.
        let devs = interval_deviations(&fine, &fine_wp_knots, waypoints, 0.05);
        let (worst, &polyline_deviation) = devs.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap_or((0, &0.0));
        if polyline_deviation > bound {
            return Err(PathError::LeavesPolyline { index: worst, deviation: polyline_deviation, bound });
        }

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
        Ok(Self { segments, waypoints: waypoints.to_vec(), waypoint_thetas, length, polyline_deviation })
    }

    /// Largest distance \[m\] of the path between waypoints i and i + 1 from the polyline segment
    /// joining them, over all i, measured at construction (samples <= 5 cm apart); at most
    /// [`PathSettings::max_deviation`].
    pub fn polyline_deviation(&self) -> f64 {
        self.polyline_deviation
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

/// Margin of the pinning check against the bound (the refit follows the coarse curve closely).
const PIN_MARGIN: f64 = 0.98;
/// Fraction of `speed_tolerance` the arc-length refinement aims at (its check is sampled).
const SPEED_MARGIN: f64 = 0.9;
/// Most pinning rounds (each halves the pin spacing of the failing segments).
const MAX_PIN_ROUNDS: usize = 64;

/// Natural spline through `points` whose knot intervals are iterated to the arc lengths of
/// its segments (to 1e-9 m).
fn chordal_arc_spline(points: &[[f64; 2]]) -> Spline2 {
    let mut knots = cumulative(points.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])));
    let mut coarse = Spline2::fit(knots.clone(), points);
    for _ in 0..50 {
        let lengths: Vec<f64> = (0..points.len() - 1).map(|i| coarse.arc_length(i, 0.0, knots[i + 1] - knots[i])).collect();
        let mismatch = lengths.iter().zip(knots.windows(2)).map(|(l, k)| (l - (k[1] - k[0])).abs()).fold(0.0, f64::max);
        knots = cumulative(lengths.into_iter());
        coarse = Spline2::fit(knots.clone(), points);
        if mismatch < 1e-9 {
            break;
        }
    }
    coarse
}

/// The waypoints with, on every segment i that has a pin spacing d, points at distances
/// d, 2d, 4d, ... (up to 0.4 of the segment) from both of its ends. Returns the points and the
/// index of each waypoint among them.
fn pinned_points(waypoints: &[[f64; 2]], seg_len: &[f64], pin: &[Option<f64>]) -> (Vec<[f64; 2]>, Vec<usize>) {
    let mut pts = vec![waypoints[0]];
    let mut wp_index = vec![0];
    for (i, w) in waypoints.windows(2).enumerate() {
        let (a, b, l) = (w[0], w[1], seg_len[i]);
        let at = |f: f64| [a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f];
        if let Some(d) = pin[i] {
            let mut from_end = Vec::new();
            let mut s = d;
            while s <= 0.4 * l {
                from_end.push(s);
                s *= 2.0;
            }
            pts.extend(from_end.iter().map(|s| at(s / l)));
            pts.extend(from_end.iter().rev().map(|s| at(1.0 - s / l)));
        }
        pts.push(b);
        wp_index.push(pts.len() - 1);
    }
    (pts, wp_index)
}

/// Distance from `p` to the segment a-b.
fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let f = if l2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0) } else { 0.0 };
    (p[0] - a[0] - f * dx).hypot(p[1] - a[1] - f * dy)
}

/// For every waypoint interval i, the largest distance of `sp` between knots `wp_knots[i]` and
/// `wp_knots[i + 1]` from the polyline segment of waypoints i and i + 1, sampled at most
/// `spacing` apart in the spline parameter (which is close to arc length).
fn interval_deviations(sp: &Spline2, wp_knots: &[usize], waypoints: &[[f64; 2]], spacing: f64) -> Vec<f64> {
    (0..waypoints.len() - 1)
        .map(|i| {
            let (a, b) = (waypoints[i], waypoints[i + 1]);
            let mut worst = 0.0f64;
            for k in wp_knots[i]..wp_knots[i + 1] {
                let h = sp.t[k + 1] - sp.t[k];
                let n = ((h / spacing).ceil() as usize).max(8);
                for j in 1..n {
                    worst = worst.max(segment_distance(sp.point(k, h * j as f64 / n as f64), a, b));
                }
            }
            worst
        })
        .collect()
}

/// Heading change of the polyline at interior waypoint `k` \[rad\] in [0, pi] (0 at the ends).
fn turn_angle(waypoints: &[[f64; 2]], k: usize) -> f64 {
    if k == 0 || k + 1 >= waypoints.len() {
        return 0.0;
    }
    let (a, b, c) = (waypoints[k - 1], waypoints[k], waypoints[k + 1]);
    let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - b[0], c[1] - b[1]]);
    (u[0] * v[1] - u[1] * v[0]).atan2(u[0] * v[0] + u[1] * v[1]).abs()
}

/// Samples `coarse` at <= `max_len[i]` spacing within point interval i (every point is a
/// sample, taken exactly), integrates the arc length of every sample and fits a natural spline
/// with the arc lengths as knots. Returns the new spline, the theta of each point and the
/// index of each point among the new spline's knots.
fn refit_in_arc_length(coarse: &Spline2, points: &[[f64; 2]], max_len: &[f64]) -> (Spline2, Vec<f64>, Vec<usize>) {
    let mut pts = vec![points[0]];
    let mut s = vec![0.0];
    let mut pt_thetas = vec![0.0];
    let mut pt_knots = vec![0];
    for i in 0..coarse.x.len() {
        let h = coarse.t[i + 1] - coarse.t[i];
        let n = ((h / max_len[i]).ceil() as usize).max(1);
        let du = h / n as f64;
        for j in 0..n {
            let (u0, u1) = (du * j as f64, du * (j + 1) as f64);
            let next = s[s.len() - 1] + coarse.arc_length(i, u0, u1);
            s.push(next);
            pts.push(if j + 1 == n { points[i + 1] } else { coarse.point(i, u1) });
        }
        pt_thetas.push(s[s.len() - 1]);
        pt_knots.push(s.len() - 1);
    }
    (Spline2::fit(s, &pts), pt_thetas, pt_knots)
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
