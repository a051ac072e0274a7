//! Accepted ranges of the numeric inputs of scenarios and simulations, with the reason for
//! each bound, and the one range check every loader uses ([`check`]).
//!
//! A value outside its range is an error that names its key ([`RangeError`]); nothing is
//! clamped. The bounds are far outside anything the canal study needs, but each one keeps a
//! run's memory and time bounded or rejects a value that would make the result meaningless
//! (a disturbance the Roboat cannot possibly counter, a speed it cannot reach). Map limits
//! (cells, resolution) are in `canal_planner::map` and path limits in `canal_planner::path`.

use thiserror::Error;

use canal_planner::vessel;

/// Longest simulated duration \[s\] (1 h). The simulator records every vessel at every plant
/// step (0.05 s): an hour is 72 000 samples, about 3.5 MB of memory per vessel (and a
/// proportionally large run file); the suites run 120-150 s. `duration = 1e9` would need
/// 640 GB.
pub const MAX_DURATION: f64 = 3600.0;
/// Most other vessels in a scenario (each one is observed by every planner at every call,
/// and controlled ones run a planner each).
pub const MAX_OTHER_VESSELS: usize = 32;
/// Top speed of the quarter-scale Roboat \[m/s\]: 2 x 6 N surge thrust against 6 N s/m surge
/// damping. Bounds `reference_speed` and the start speed.
pub const ROBOAT_TOP_SPEED: f64 = 2.0 * vessel::F_MAX / vessel::D[0];
/// Largest goal tolerance \[m\] (the suites use 1.5 m; beyond 10 m "reached" says little).
pub const MAX_GOAL_TOLERANCE: f64 = 10.0;
/// Largest |heading| \[rad\] of a start or a track report (one turn either way; larger values
/// are typing errors such as degrees).
pub const MAX_HEADING: f64 = 2.0 * std::f64::consts::PI;
/// Largest |coordinate| \[m\] of a start, waypoint, route or track point, and largest |time| \[s\]
/// of a track report (1000 km / 11.6 days: far beyond any map, but every product of such
/// numbers stays exact to well under a millimetre in f64).
pub const MAX_COORDINATE: f64 = 1e6;
/// Longest vessel \[m\] (the largest inland ships and pushed convoys).
pub const MAX_VESSEL_LENGTH: f64 = 200.0;
/// Widest vessel \[m\].
pub const MAX_VESSEL_WIDTH: f64 = 50.0;
/// Most reports in a recorded track (an hour at 25 Hz).
pub const MAX_TRACK_POINTS: usize = 90_000;
/// Fastest motion between two reports of a track \[m/s\] (fast motorboats reach 15-20 m/s; a
/// faster track is a unit or time-stamp error).
pub const MAX_TRACK_SPEED: f64 = 30.0;
/// Largest mean speed of a generated track \[m/s\] (its wander reaches 1.5 x the mean, which
/// stays below [`MAX_TRACK_SPEED`]).
pub const MAX_GENERATED_SPEED: f64 = 15.0;
/// Largest lateral quantity of the track generator (offset, weave amplitude, lateral std) \[m\].
pub const MAX_GENERATED_LATERAL: f64 = 50.0;
/// Largest time constant or period of the track generator and the wind \[s\].
pub const MAX_TIME_CONSTANT: f64 = 3600.0;
/// Interval between generated reports \[s\]: from 0.1 s (the generator's step) to 10 min.
pub const GENERATED_REPORT_INTERVAL: (f64, f64) = (0.1, 600.0);
/// Most internal steps (0.1 s) of the track generator: 10^6 steps is a track of 28 h and
/// 24 MB while it is built; a slow boat on a long route is rejected before it is generated.
pub const MAX_GENERATOR_STEPS: f64 = 1e6;
/// Largest variation time shift \[s\].
pub const MAX_TIME_SHIFT: f64 = 3600.0;
/// Largest variation position shift \[m\] (wider than any canal).
pub const MAX_POSITION_SHIFT: f64 = 50.0;
/// Fastest water current \[m/s\]: the Roboat's top speed (a faster current cannot be
/// countered at all, and canal currents are centimetres per second).
pub const MAX_CURRENT: f64 = ROBOAT_TOP_SPEED;
/// Largest wind force (mean per axis, stationary std) \[N\]: twice the Roboat's total thrust
/// (4 x 6 N). Beyond that no planner can hold the boat and the run measures nothing.
pub const MAX_WIND_FORCE: f64 = 8.0 * vessel::F_MAX;
/// Shortest wind correlation time \[s\] (one plant step).
pub const MIN_WIND_TIME_CONSTANT: f64 = 0.05;
/// Largest position noise std \[m\].
pub const MAX_POSITION_NOISE: f64 = 5.0;
/// Largest heading noise std \[rad\].
pub const MAX_HEADING_NOISE: f64 = std::f64::consts::PI;
/// Largest velocity noise std \[m/s\] (the top speed).
pub const MAX_VELOCITY_NOISE: f64 = ROBOAT_TOP_SPEED;
/// Largest yaw-rate noise std \[rad/s\].
pub const MAX_YAW_RATE_NOISE: f64 = 2.0;
/// Longest control period \[s\] (the paper plans at 5 Hz, 0.2 s).
pub const MAX_CONTROL_PERIOD: f64 = 10.0;
/// Most plant steps per control period.
pub const MAX_SUBSTEPS: usize = 1000;

/// A number outside its accepted range.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{} is out of range: expected {expected}", show_number(*value))]
pub struct RangeError {
    /// Dotted key of the value (e.g. `disturbances.wind.std`).
    pub key: String,
    /// The value given.
    pub value: f64,
    /// The accepted range in words, with its unit.
    pub expected: String,
}

/// `v` for a message: plain for ordinary magnitudes, in exponent form for huge and tiny ones
/// (so that 1e300 is not printed as 301 digits).
pub fn show_number(v: f64) -> String {
    let a = v.abs();
    if v.is_finite() && a != 0.0 && !(1e-4..1e9).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Lower end of a range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lower {
    /// value >= bound.
    Inclusive(f64),
    /// value > bound.
    Exclusive(f64),
}

/// `Ok(value)` when `value` is finite, above `lower` and <= `max`; otherwise a [`RangeError`]
/// for `key` that states the range in `unit`.
pub fn check(key: &str, value: f64, lower: Lower, max: f64, unit: &str) -> Result<f64, RangeError> {
    let above = match lower {
        Lower::Inclusive(b) => value >= b,
        Lower::Exclusive(b) => value > b,
    };
    if value.is_finite() && above && value <= max {
        return Ok(value);
    }
    let unit = if unit.is_empty() { String::new() } else { format!(" {unit}") };
    let expected = match lower {
        Lower::Inclusive(b) if b == -max => format!("a finite number with magnitude <= {max}{unit}"),
        Lower::Inclusive(b) => format!("a finite number in [{b}, {max}]{unit}"),
        Lower::Exclusive(b) => format!("a finite number in ({b}, {max}]{unit}"),
    };
    Err(RangeError { key: key.to_string(), value, expected })
}

/// [`check`] for a value whose magnitude must not exceed `max`.
pub fn check_magnitude(key: &str, value: f64, max: f64, unit: &str) -> Result<f64, RangeError> {
    check(key, value, Lower::Inclusive(-max), max, unit)
}

/// [`check`] for a duration in (0, [`MAX_DURATION`]].
pub fn check_duration(key: &str, value: f64) -> Result<f64, RangeError> {
    check(key, value, Lower::Exclusive(0.0), MAX_DURATION, "s")
}
