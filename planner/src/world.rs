//! Shared world types: what a planner observes and what it commands. Used by the planners,
//! the simulator and the metrics so they all speak one language.
//!
//! Frames as in `bench_problem.md`: world ENU (x east, y north, yaw CCW from x); body frame
//! u forward, v to port.

use serde::{Deserialize, Serialize};

/// What kind of vessel another boat is; decides priority by kind (paper section III-B).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum VesselKind {
    /// Small motorboat like the Roboat: no priority by kind.
    #[default]
    Motorboat,
    /// Sailing vessel: priority.
    Sailing,
    /// Muscle-powered (rowing boat, canoe, pedal boat): priority.
    MusclePowered,
    /// Commercial or passenger vessel such as a canal cruise: priority.
    Commercial,
}

/// An observed other vessel at the current time (position, heading, velocity, size).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObservedVessel {
    /// Stable identifier (for reports and per-vessel metrics).
    pub id: usize,
    /// World position [m].
    pub x: f64,
    /// World position [m].
    pub y: f64,
    /// Heading [rad], CCW from east.
    pub heading: f64,
    /// World velocity [m/s] (constant-velocity prediction uses this).
    pub vx: f64,
    /// World velocity [m/s].
    pub vy: f64,
    /// Length over all [m].
    pub length: f64,
    /// Beam [m].
    pub width: f64,
    /// Kind.
    pub kind: VesselKind,
}

impl ObservedVessel {
    /// Semi-axes (a along the heading, b across) of the ellipse that covers the hull: the
    /// ellipse through the corners of a L x W rectangle with the rectangle's aspect ratio is
    /// a = L / sqrt(2), b = W / sqrt(2).
    pub fn ellipse_axes(&self) -> (f64, f64) {
        (self.length / core::f64::consts::SQRT_2, self.width / core::f64::consts::SQRT_2)
    }
    /// Speed [m/s].
    pub fn speed(&self) -> f64 {
        self.vx.hypot(self.vy)
    }
    /// Position predicted with constant velocity `dt` seconds ahead.
    pub fn predict(&self, dt: f64) -> (f64, f64) {
        (self.x + self.vx * dt, self.y + self.vy * dt)
    }
}

/// Thruster command [N], f1..f4 as in `vessel.rs`.
pub type ThrustCommand = [f64; 4];
