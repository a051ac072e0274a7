//! Progress along a controlled vessel's reference path: the ONE definition the simulator uses
//! to decide that a goal is reached and the metrics use to find stuck runs.
//!
//! Progress is the arc length theta of the path point nearest to the vessel, *tracked*: after
//! the first sample it is searched only within [`TRACKING_WINDOW`] of the previous value, so a
//! path that passes the same place several times (laps, a turn-back) is followed in order and
//! a vessel at the start of a 6-lap path is at progress 0, not at the end. The first value is
//! the smallest theta whose distance is within [`START_AMBIGUITY`] of the nearest path point
//! (a start near a place the path passes twice counts as the earlier pass).
//!
//! The goal is reached when progress is within the goal tolerance of the path length L *and*
//! the vessel is within the tolerance of the last waypoint: the path has been followed to its
//! end, not merely touched at its last waypoint.

use canal_planner::path::{PathError, ReferencePath};

/// Half-width of the tracking search around the previous progress [m]. A vessel moves less
/// than 0.1 m per plant step; 2 m leaves room for a lateral excursion at a corner while staying
/// far below any lap length of a canal path.
pub const TRACKING_WINDOW: f64 = 2.0;

/// A start point counts as the earliest pass of the path within this much of the nearest
/// distance [m].
pub const START_AMBIGUITY: f64 = 0.5;

/// Tracked progress of one vessel along its path.
#[derive(Debug, Clone)]
pub struct PathProgress {
    path: ReferencePath,
    theta: Option<f64>,
}

impl PathProgress {
    /// A tracker for the path through `waypoints` (the planners' [`ReferencePath`]).
    pub fn new(waypoints: &[[f64; 2]]) -> Result<Self, PathError> {
        Ok(Self { path: ReferencePath::from_waypoints(waypoints)?, theta: None })
    }

    /// Path length L [m].
    pub fn length(&self) -> f64 {
        self.path.length()
    }

    /// Current progress (None before the first update) [m].
    pub fn theta(&self) -> Option<f64> {
        self.theta
    }

    /// Update with the vessel's position and return the progress [m]; a non-finite position
    /// keeps the previous value (0 if there is none).
    pub fn update(&mut self, p: [f64; 2]) -> f64 {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return *self.theta.get_or_insert(0.0);
        }
        let theta = match self.theta {
            Some(prev) => self.path.project(p, prev, TRACKING_WINDOW),
            None => self.first_projection(p),
        };
        self.theta = Some(theta);
        theta
    }

    fn first_projection(&self, p: [f64; 2]) -> f64 {
        let l = self.path.length();
        let n = ((l / 0.05).ceil() as usize).clamp(2, 200_000);
        let dist = |th: f64| {
            let q = self.path.position(th);
            (q[0] - p[0]).hypot(q[1] - p[1])
        };
        let samples: Vec<(f64, f64)> = (0..=n).map(|i| l * i as f64 / n as f64).map(|th| (th, dist(th))).collect();
        let best = samples.iter().map(|s| s.1).fold(f64::INFINITY, f64::min);
        let first = samples.iter().find(|s| s.1 <= best + START_AMBIGUITY).map_or(0.0, |s| s.0);
        // Refine locally around the earliest candidate.
        self.path.project(p, first, TRACKING_WINDOW.min(l))
    }

    /// Whether the vessel at `p` with progress `theta` has followed the path to its end
    /// (see the module docs).
    pub fn at_goal(&self, theta: f64, p: [f64; 2], tolerance: f64) -> bool {
        let goal = self.path.waypoints().last().copied().unwrap_or(p);
        theta >= self.path.length() - tolerance && (p[0] - goal[0]).hypot(p[1] - goal[1]) <= tolerance
    }
}
