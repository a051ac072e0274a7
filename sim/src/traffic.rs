//! Other vessels' trajectories: recorded tracks (time-stamped positions and headings, as AIS
//! reports are) replayed with interpolation, and a generator of human-like tracks used to
//! build the scenario suite, since real AIS tracks of Amsterdam canals are not available here.
//!
//! Replay: positions are interpolated linearly or with a cubic Hermite spline in time (tangents
//! by central differences over the non-uniform time stamps, one-sided at the ends); headings are
//! interpolated linearly along the shorter arc, so a track crossing +-pi turns the short way.
//! The velocity reported to planners is the time derivative of the position interpolant.
//! Outside its time span a recorded vessel is absent (not in the canal section).

use serde::{Deserialize, Serialize};
use thiserror::Error;

use canal_planner::geometry::wrap_angle;

use crate::limits::{self, Lower, RangeError};
use crate::rng::SimRng;

/// One time-stamped report of a recorded track.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackPoint {
    /// Time [s] (simulation clock).
    pub t: f64,
    /// World position [m].
    pub x: f64,
    /// World position [m].
    pub y: f64,
    /// Heading [rad], CCW from east.
    pub heading: f64,
}

/// How positions are interpolated between reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// Piecewise linear (velocity piecewise constant).
    Linear,
    /// Cubic Hermite in time with central-difference tangents (velocity continuous).
    #[default]
    Cubic,
}

/// Pose and world velocity of a replayed vessel at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackSample {
    /// World position [m].
    pub x: f64,
    /// World position [m].
    pub y: f64,
    /// Heading [rad] in (-pi, pi].
    pub heading: f64,
    /// World velocity [m/s].
    pub vx: f64,
    /// World velocity [m/s].
    pub vy: f64,
}

/// Why a track is not usable.
#[derive(Debug, Error, PartialEq)]
pub enum TrackError {
    /// Fewer than two reports.
    #[error("a track needs at least 2 points, got {0}")]
    TooFewPoints(usize),
    /// A NaN or infinite number.
    #[error("point {0} has a non-finite value")]
    NonFinite(usize),
    /// Time stamps must strictly increase.
    #[error("time stamps must strictly increase (point {0}: t = {1} after {2})")]
    NotIncreasing(usize, f64, f64),
    /// Invalid generator parameter.
    #[error("invalid track generator parameter `{0}`: {1}")]
    BadParameter(&'static str, String),
    /// More than [`limits::MAX_TRACK_POINTS`] reports.
    #[error("a track takes at most {max} points, got {0}", max = limits::MAX_TRACK_POINTS)]
    TooManyPoints(usize),
    /// Between two reports the vessel would move faster than [`limits::MAX_TRACK_SPEED`].
    #[error("between points {prev} and {index} the vessel moves at {speed:.1} m/s (at most {max} m/s): check the units of t, x and y", prev = index - 1, max = limits::MAX_TRACK_SPEED)]
    TooFast {
        /// The later of the two points.
        index: usize,
        /// Their distance over their time difference \[m/s\].
        speed: f64,
    },
    /// A number outside its range; the key is relative to the track or generator table.
    #[error("`{key}`: {err}", key = .0.key, err = .0)]
    Range(#[from] RangeError),
}

/// A recorded track, replayed with interpolation.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    points: Vec<TrackPoint>,
    interpolation: Interpolation,
}

impl Track {
    /// Build a track from reports sorted by strictly increasing time.
    pub fn new(points: Vec<TrackPoint>, interpolation: Interpolation) -> Result<Self, TrackError> {
        if points.len() < 2 {
            return Err(TrackError::TooFewPoints(points.len()));
        }
        if points.len() > limits::MAX_TRACK_POINTS {
            return Err(TrackError::TooManyPoints(points.len()));
        }
        for (i, p) in points.iter().enumerate() {
            if !(p.t.is_finite() && p.x.is_finite() && p.y.is_finite() && p.heading.is_finite()) {
                return Err(TrackError::NonFinite(i));
            }
            for (k, v, max, unit) in [(0, p.t, limits::MAX_COORDINATE, "s"), (1, p.x, limits::MAX_COORDINATE, "m"), (2, p.y, limits::MAX_COORDINATE, "m"), (3, p.heading, limits::MAX_HEADING, "rad")] {
                limits::check_magnitude(&format!("points[{i}][{k}]"), v, max, unit)?;
            }
            if i > 0 {
                let q = &points[i - 1];
                if p.t <= q.t {
                    return Err(TrackError::NotIncreasing(i, p.t, q.t));
                }
                let speed = (p.x - q.x).hypot(p.y - q.y) / (p.t - q.t);
                if !(speed <= limits::MAX_TRACK_SPEED) {
                    return Err(TrackError::TooFast { index: i, speed });
                }
            }
        }
        Ok(Self { points, interpolation })
    }

    /// The reports.
    pub fn points(&self) -> &[TrackPoint] {
        &self.points
    }

    /// The interpolation used.
    pub fn interpolation(&self) -> Interpolation {
        self.interpolation
    }

    /// Time of the first report.
    pub fn start_time(&self) -> f64 {
        self.points[0].t
    }

    /// Time of the last report.
    pub fn end_time(&self) -> f64 {
        self.points[self.points.len() - 1].t
    }

    /// Central-difference tangent (dx/dt, dy/dt) at report `i`.
    fn tangent(&self, i: usize) -> (f64, f64) {
        let p = &self.points;
        let (a, b) = if i == 0 {
            (0, 1)
        } else if i == p.len() - 1 {
            (i - 1, i)
        } else {
            (i - 1, i + 1)
        };
        let dt = p[b].t - p[a].t;
        ((p[b].x - p[a].x) / dt, (p[b].y - p[a].y) / dt)
    }

    /// Pose and velocity at time `t`; `None` outside [start_time, end_time].
    pub fn sample(&self, t: f64) -> Option<TrackSample> {
        if !t.is_finite() || t < self.start_time() || t > self.end_time() {
            return None;
        }
        let p = &self.points;
        // Segment k with p[k].t <= t <= p[k+1].t.
        let k = match p.binary_search_by(|q| q.t.partial_cmp(&t).unwrap_or(std::cmp::Ordering::Less)) {
            Ok(i) => i.min(p.len() - 2),
            Err(i) => i.saturating_sub(1).min(p.len() - 2),
        };
        let (p0, p1) = (p[k], p[k + 1]);
        let h = p1.t - p0.t;
        let s = ((t - p0.t) / h).clamp(0.0, 1.0);
        let heading = wrap_angle(p0.heading + wrap_angle(p1.heading - p0.heading) * s);
        let (x, y, vx, vy) = match self.interpolation {
            Interpolation::Linear => {
                let (vx, vy) = ((p1.x - p0.x) / h, (p1.y - p0.y) / h);
                (p0.x + (p1.x - p0.x) * s, p0.y + (p1.y - p0.y) * s, vx, vy)
            }
            Interpolation::Cubic => {
                let (m0, m1) = (self.tangent(k), self.tangent(k + 1));
                // Cubic Hermite basis on s in [0, 1]; tangents scaled by the segment length h.
                let (s2, s3) = (s * s, s * s * s);
                let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
                let h10 = s3 - 2.0 * s2 + s;
                let h01 = -2.0 * s3 + 3.0 * s2;
                let h11 = s3 - s2;
                let d00 = (6.0 * s2 - 6.0 * s) / h;
                let d10 = 3.0 * s2 - 4.0 * s + 1.0;
                let d01 = (-6.0 * s2 + 6.0 * s) / h;
                let d11 = 3.0 * s2 - 2.0 * s;
                let x = h00 * p0.x + h10 * h * m0.0 + h01 * p1.x + h11 * h * m1.0;
                let y = h00 * p0.y + h10 * h * m0.1 + h01 * p1.y + h11 * h * m1.1;
                let vx = d00 * p0.x + d10 * m0.0 + d01 * p1.x + d11 * m1.0;
                let vy = d00 * p0.y + d10 * m0.1 + d01 * p1.y + d11 * m1.1;
                (x, y, vx, vy)
            }
        };
        Some(TrackSample { x, y, heading, vx, vy })
    }

    /// The same track shifted in time by `time_shift`, replayed `speed_scale` times faster about
    /// its first report, and translated by `offset` (the variation of repeated runs).
    pub fn varied(&self, time_shift: f64, speed_scale: f64, offset: [f64; 2]) -> Track {
        let t0 = self.start_time();
        let points = self
            .points
            .iter()
            .map(|p| TrackPoint {
                t: t0 + (p.t - t0) / speed_scale + time_shift,
                x: p.x + offset[0],
                y: p.y + offset[1],
                heading: p.heading,
            })
            .collect();
        Track { points, interpolation: self.interpolation }
    }

    /// Heading of the first displacement (used to orient lateral variation).
    pub fn initial_course(&self) -> f64 {
        let (a, b) = (self.points[0], self.points[self.points.len() - 1]);
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        if dx.hypot(dy) > 1e-9 {
            dy.atan2(dx)
        } else {
            a.heading
        }
    }
}

/// Parameters of the human-like track generator.
///
/// The boat follows `route` (a polyline along the canal, corners rounded by Chaikin corner
/// cutting so turns are smooth) at a speed that wanders around `speed` (Ornstein-Uhlenbeck
/// process with standard deviation `speed_std` and time constant `speed_time_constant`, kept
/// within [0.5, 1.5] x `speed`), offset `starboard_offset` metres to its starboard of the route
/// (keeping to its side of the canal), plus a slow sinusoidal weave of `weave_amplitude` and
/// `weave_period` and a small random lateral wander (`lateral_std`). Heading is the direction of
/// motion. Reports are written every `report_interval` seconds starting at `start_time`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HumanLikeParams {
    /// Route polyline [[x, y], ...] [m], at least 2 points.
    #[serde(deserialize_with = "crate::scenario::exact_len::vec_of_arrays")]
    pub route: Vec<[f64; 2]>,
    /// Mean speed [m/s].
    pub speed: f64,
    /// Standard deviation of the speed wander [m/s].
    #[serde(default = "default_speed_std")]
    pub speed_std: f64,
    /// Time constant of the speed wander [s].
    #[serde(default = "default_speed_tau")]
    pub speed_time_constant: f64,
    /// Offset to the boat's starboard of the route [m] (negative: to port).
    #[serde(default)]
    pub starboard_offset: f64,
    /// Weave amplitude [m].
    #[serde(default = "default_weave_amplitude")]
    pub weave_amplitude: f64,
    /// Weave period [s].
    #[serde(default = "default_weave_period")]
    pub weave_period: f64,
    /// Standard deviation of the random lateral wander [m].
    #[serde(default = "default_lateral_std")]
    pub lateral_std: f64,
    /// Time of the first report [s].
    #[serde(default)]
    pub start_time: f64,
    /// Interval between reports [s].
    #[serde(default = "default_report_interval")]
    pub report_interval: f64,
    /// Seed of the random parts.
    #[serde(default)]
    pub seed: u64,
}

fn default_speed_std() -> f64 {
    0.1
}
fn default_speed_tau() -> f64 {
    15.0
}
fn default_weave_amplitude() -> f64 {
    0.4
}
fn default_weave_period() -> f64 {
    40.0
}
fn default_lateral_std() -> f64 {
    0.2
}
fn default_report_interval() -> f64 {
    1.0
}

impl HumanLikeParams {
    /// Defaults for everything but the route and speed.
    pub fn new(route: Vec<[f64; 2]>, speed: f64) -> Self {
        Self {
            route,
            speed,
            speed_std: default_speed_std(),
            speed_time_constant: default_speed_tau(),
            starboard_offset: 0.0,
            weave_amplitude: default_weave_amplitude(),
            weave_period: default_weave_period(),
            lateral_std: default_lateral_std(),
            start_time: 0.0,
            report_interval: default_report_interval(),
            seed: 0,
        }
    }

    /// Check the parameters against their ranges ([`crate::limits`]); errors name the
    /// parameter. A slow boat on a long route (more than [`limits::MAX_GENERATOR_STEPS`]
    /// generator steps) is rejected here, before anything is generated.
    pub fn validate(&self) -> Result<(), TrackError> {
        let bad = |k: &'static str, m: &str| Err(TrackError::BadParameter(k, m.to_string()));
        if self.route.len() < 2 {
            return bad("route", "needs at least 2 points");
        }
        if self.route.len() > crate::limits::MAX_TRACK_POINTS {
            return bad("route", &format!("has {} points; at most {} are accepted", self.route.len(), limits::MAX_TRACK_POINTS));
        }
        for (i, p) in self.route.iter().enumerate() {
            for (k, v) in p.iter().enumerate() {
                limits::check_magnitude(&format!("route[{i}][{k}]"), *v, limits::MAX_COORDINATE, "m")?;
            }
        }
        let (lateral, tau) = (limits::MAX_GENERATED_LATERAL, limits::MAX_TIME_CONSTANT);
        limits::check("speed", self.speed, Lower::Exclusive(0.0), limits::MAX_GENERATED_SPEED, "m/s")?;
        limits::check("speed_std", self.speed_std, Lower::Inclusive(0.0), limits::MAX_GENERATED_SPEED, "m/s")?;
        limits::check("speed_time_constant", self.speed_time_constant, Lower::Exclusive(0.0), tau, "s")?;
        limits::check_magnitude("starboard_offset", self.starboard_offset, lateral, "m")?;
        limits::check("weave_amplitude", self.weave_amplitude, Lower::Inclusive(0.0), lateral, "m")?;
        limits::check("weave_period", self.weave_period, Lower::Exclusive(0.0), tau, "s")?;
        limits::check("lateral_std", self.lateral_std, Lower::Inclusive(0.0), lateral, "m")?;
        limits::check_magnitude("start_time", self.start_time, limits::MAX_COORDINATE, "s")?;
        let (lo, hi) = limits::GENERATED_REPORT_INTERVAL;
        limits::check("report_interval", self.report_interval, Lower::Inclusive(lo), hi, "s")?;
        // The generator moves at >= 0.5 x speed in steps of GENERATOR_STEP.
        let length: f64 = self.route.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).sum();
        let steps = length / (0.5 * self.speed) / GENERATOR_STEP;
        if steps > limits::MAX_GENERATOR_STEPS {
            return bad(
                "route",
                &format!("{length:.0} m at {} m/s may take {:.0} s to generate; at most {:.0} s ({} steps of {GENERATOR_STEP} s) are accepted", self.speed, steps * GENERATOR_STEP, limits::MAX_GENERATOR_STEPS * GENERATOR_STEP, limits::MAX_GENERATOR_STEPS),
            );
        }
        Ok(())
    }
}

/// Time step of the track generator \[s\].
const GENERATOR_STEP: f64 = 0.1;

/// Chaikin corner cutting, keeping the end points: rounds the corners of a polyline.
pub fn chaikin(route: &[[f64; 2]], iterations: usize) -> Vec<[f64; 2]> {
    let mut pts = route.to_vec();
    for _ in 0..iterations {
        if pts.len() < 3 {
            break;
        }
        let mut next = Vec::with_capacity(2 * pts.len());
        next.push(pts[0]);
        for w in pts.windows(2) {
            let (a, b) = (w[0], w[1]);
            next.push([0.75 * a[0] + 0.25 * b[0], 0.75 * a[1] + 0.25 * b[1]]);
            next.push([0.25 * a[0] + 0.75 * b[0], 0.25 * a[1] + 0.75 * b[1]]);
        }
        next.push(pts[pts.len() - 1]);
        pts = next;
    }
    pts
}

/// A polyline parametrised by arc length.
struct Polyline {
    pts: Vec<[f64; 2]>,
    cum: Vec<f64>,
}

impl Polyline {
    fn new(pts: Vec<[f64; 2]>) -> Self {
        let mut cum = vec![0.0];
        for w in pts.windows(2) {
            let l = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            cum.push(cum[cum.len() - 1] + l);
        }
        Self { pts, cum }
    }
    fn length(&self) -> f64 {
        self.cum[self.cum.len() - 1]
    }
    /// Point and unit tangent at arc length s.
    fn at(&self, s: f64) -> ([f64; 2], [f64; 2]) {
        let s = s.clamp(0.0, self.length());
        let mut k = self.cum.partition_point(|&c| c <= s).saturating_sub(1);
        k = k.min(self.pts.len() - 2);
        // Skip zero-length segments.
        while k + 1 < self.pts.len() - 1 && self.cum[k + 1] - self.cum[k] < 1e-12 {
            k += 1;
        }
        let (a, b) = (self.pts[k], self.pts[k + 1]);
        let l = (self.cum[k + 1] - self.cum[k]).max(1e-12);
        let f = ((s - self.cum[k]) / l).clamp(0.0, 1.0);
        let t = [(b[0] - a[0]) / l, (b[1] - a[1]) / l];
        ([a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f], t)
    }
}

/// Generate a human-like recorded track (see [`HumanLikeParams`]).
pub fn generate_human_like(p: &HumanLikeParams) -> Result<Track, TrackError> {
    p.validate()?;
    let line = Polyline::new(chaikin(&p.route, 4));
    if line.length() < 1e-6 {
        return Err(TrackError::BadParameter("route", "has zero length".into()));
    }
    let mut rng = SimRng::new(p.seed);
    let h = GENERATOR_STEP;
    let weave_phase = rng.uniform(0.0, 2.0 * std::f64::consts::PI);
    let (mut s, mut t) = (0.0, 0.0);
    let mut dv = 0.0;
    let (mut lat_raw, mut lat_noise) = (0.0, 0.0);
    let (lat_tau, lat_smooth) = (20.0, 5.0);
    let mut fine: Vec<(f64, [f64; 2])> = Vec::new();
    let offset_at = |t: f64, lat_noise: f64| {
        // Lateral offset to port (left) of the route.
        -p.starboard_offset
            + p.weave_amplitude * (2.0 * std::f64::consts::PI * t / p.weave_period + weave_phase).sin()
            + lat_noise
    };
    loop {
        let (c, tan) = line.at(s);
        let d = offset_at(t, lat_noise);
        fine.push((t, [c[0] - tan[1] * d, c[1] + tan[0] * d]));
        if s >= line.length() {
            break;
        }
        // Ornstein-Uhlenbeck wander of speed and lateral offset (exact discretisation).
        let a = (-h / p.speed_time_constant).exp();
        dv = a * dv + p.speed_std * (1.0 - a * a).sqrt() * rng.normal();
        // Lateral wander: an OU process low-pass filtered once more, so its rate (and hence
        // the heading) is smooth; the second filter keeps roughly the OU's spread.
        let al = (-h / lat_tau).exp();
        lat_raw = al * lat_raw + p.lateral_std * (1.0 - al * al).sqrt() * rng.normal();
        lat_noise += (lat_raw - lat_noise) * h / lat_smooth;
        let v = (p.speed + dv).clamp(0.5 * p.speed, 1.5 * p.speed);
        s = (s + v * h).min(line.length());
        t += h;
        // Unreachable after `validate` (kept as the guard of the loop's memory).
        if fine.len() as f64 > 2.0 * limits::MAX_GENERATOR_STEPS {
            return Err(TrackError::BadParameter("route", "too long for the generator".into()));
        }
    }
    // Resample at the report interval; heading = direction of motion of the fine trajectory.
    // Central difference over +-0.5 s.
    let heading_at = |i: usize| {
        let (a, b) = (i.saturating_sub(5), (i + 5).min(fine.len() - 1));
        let (dx, dy) = (fine[b].1[0] - fine[a].1[0], fine[b].1[1] - fine[a].1[1]);
        dy.atan2(dx)
    };
    let step = ((p.report_interval / h).round() as usize).max(1);
    let mut points = Vec::new();
    let mut i = 0;
    while i < fine.len() {
        let (ti, q) = fine[i];
        points.push(TrackPoint { t: p.start_time + ti, x: q[0], y: q[1], heading: heading_at(i) });
        if i == fine.len() - 1 {
            break;
        }
        i = (i + step).min(fine.len() - 1);
    }
    Track::new(points, Interpolation::Cubic)
}
