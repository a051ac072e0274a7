//! Run metrics: collisions, regulation violations (paper section IV-B, fig. 9, Table I),
//! goal reaching, clearances, solver statistics and reliability (fallbacks, stuck runs), all
//! computed from a [`RunRecord`] so that anyone can recompute them from the run files.
//!
//! Every metric is one [`Metric`] type (per-agent value, aggregation over agents, JSON keys,
//! report column): [`standard`] has the paper's, [`reliability`] the planner-reliability ones,
//! and [`standard_metrics`] is the set the evaluation writes to `metrics.json` and `report.md`.
//! This module holds the geometry they share: violation regions and footprint clearances.
//!
//! # Collision
//! The Roboat footprint is three discs of radius r_disc = 0.2704 m at body x = -0.3, 0, 0.3
//! (`vessel.rs`). A collision with another vessel is a disc overlapping that vessel's ellipse
//! (semi-axes from [`ObservedVessel::ellipse_axes`]: L/sqrt(2), W/sqrt(2)), tested with the
//! exact point-to-ellipse distance (Eberly's bisection); a collision with the quay is a disc
//! overlapping an occupied map cell (disc centre closer than r_disc to an occupied cell's
//! area). Minimum distances are footprint-to-ellipse (exact for the disc union) and
//! footprint-to-nearest-occupied-cell (to the cell's square, so exact up to the grid).
//!
//! # Regulation violations
//! As in the paper (after Chen et al. 2017, SA-CADRL), a violation is another vessel inside
//! one of the violation regions of the ego for longer than `dt` = 0.17 s, counted once per
//! entry. The regions are rectangles in the ego frame (x forward, y to port), in units scaled
//! to the two hulls, and conditioned on the relative heading dphi = wrap(phi_other - psi_ego):
//!
//! | region (right-handed rule broken) | x~ | y~ | condition |
//! |---|---|---|---|
//! | head-on, passed starboard-to-starboard | 1 < x~ < 4 | -2 < y~ < 0 (other on the ego's starboard) | \|dphi\| > 3 pi/4 |
//! | overtaking on the overtaken vessel's starboard | 0 < x~ < 3 | 0 < y~ < 2 (other on the ego's port) | \|dphi\| < pi/4 and the ego is faster |
//! | crossing ahead of a vessel from starboard (not giving way) | 0 < x~ < 2 | -2 < y~ < 0 (other on the ego's starboard) | pi/4 < dphi < 3 pi/4 (it heads to the ego's port) and its bearing moves aft (d beta/dt < 0, the ego crosses its bow) |
//!
//! The left-handed regions are the mirror images (y~ -> -y~, dphi -> -dphi, d beta/dt ->
//! -d beta/dt): passing port-to-port, overtaking on the overtaken vessel's port side, crossing
//! ahead of a vessel from port. A right-handed-compliant encounter therefore registers a
//! left-handed violation and vice versa; per run, the metric is the share of right-handed
//! violations among all violations (a run without violations counts 0 % and is flagged
//! violation-free).
//!
//! Scaling: SA-CADRL defines its rectangles in metres for two pedestrians of radius 0.3 m,
//! whose contact distance is 0.6 m along every axis. Here each axis is scaled by the two
//! hulls' contact distance along it divided by 0.6 m: x~ = x / k_x, y~ = y / k_y with
//! k_x = (L_ego / 2 + h_x) / 0.6, k_y = (W_ego / 2 + h_y) / 0.6, where (h_x, h_y) are the
//! other hull's half-extents projected on the ego axes:
//! h_x = |L/2 cos dphi| + |W/2 sin dphi|, h_y = |L/2 sin dphi| + |W/2 cos dphi|.
//! For a 6.5 x 2.3 m motorboat met head-on by the 0.9 x 0.45 m Roboat, k_x = 6.17 and
//! k_y = 2.29: the head-on region is 6.2..24.7 m ahead and 0..4.6 m to starboard.
//! (Both vessels keep to starboard in a head-on encounter, so a compliant port-to-port pass
//! leaves the other vessel on the ego's port side; the violation is meeting it on the
//! starboard side. SA-CADRL's passing rectangle is mirrored accordingly for vessels.)
//! The SA-CADRL rectangles (pass 1..4 x 0..2, overtake 0..3, cross 0..2 x 2) and heading
//! limits are taken as published; the overtaking lateral extent is widened from 1 to 2 units
//! because vessels overtake with more lateral room than pedestrians (the other way, no
//! overtaking pass in a canal would register); and the crossing "rotation" condition of
//! SA-CADRL is expressed with the true-bearing rate. The goal-distance condition of SA-CADRL
//! (d_g > 3) is not used. All numbers are fields of [`NormZones`].

use serde::{Deserialize, Serialize};

use canal_planner::geometry::{point_ellipse_signed_distance, wrap_angle};
use canal_planner::map::OccupancyGrid;
use canal_planner::vessel;
use canal_planner::world::ObservedVessel;

use crate::simulator::{RunRecord, VesselInfo};

mod metric;
pub mod reliability;
pub mod standard;

pub use metric::{agg, is_timing_key, strip_timing, AgentMetrics, AgentRun, CellFormat, Column, Contacts, Metric, MetricError, MetricSet, Table};
pub use standard::{standard_metrics, try_standard_metrics};

/// A rectangle in scaled ego-frame units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ZoneRect {
    /// Lower x~.
    pub x_min: f64,
    /// Upper x~.
    pub x_max: f64,
    /// Lower y~ (of the right-handed region; mirrored for left-handed).
    pub y_min: f64,
    /// Upper y~.
    pub y_max: f64,
}

impl ZoneRect {
    fn contains(&self, x: f64, y: f64) -> bool {
        x > self.x_min && x < self.x_max && y > self.y_min && y < self.y_max
    }
}

/// Violation-region geometry (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NormZones {
    /// Contact distance of the reference agents (SA-CADRL: 2 x 0.3 m) [m].
    pub reference_contact: f64,
    /// Head-on region.
    pub head_on: ZoneRect,
    /// |dphi| above which an encounter is head-on [rad].
    pub head_on_min_relative_heading: f64,
    /// Overtaking region.
    pub overtaking: ZoneRect,
    /// |dphi| below which an encounter is overtaking [rad].
    pub overtaking_max_relative_heading: f64,
    /// Crossing region (right-handed: starboard side).
    pub crossing: ZoneRect,
    /// dphi range of a crossing from starboard [rad].
    pub crossing_relative_heading: [f64; 2],
    /// Minimum time inside a region to count as a violation [s] (paper: 0.17).
    pub min_duration: f64,
}

impl Default for NormZones {
    fn default() -> Self {
        use std::f64::consts::PI;
        Self {
            reference_contact: 0.6,
            head_on: ZoneRect { x_min: 1.0, x_max: 4.0, y_min: -2.0, y_max: 0.0 },
            head_on_min_relative_heading: 0.75 * PI,
            overtaking: ZoneRect { x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0 },
            overtaking_max_relative_heading: 0.25 * PI,
            crossing: ZoneRect { x_min: 0.0, x_max: 2.0, y_min: -2.0, y_max: 0.0 },
            crossing_relative_heading: [0.25 * PI, 0.75 * PI],
            min_duration: 0.17,
        }
    }
}

/// Encounter type of a violation region.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Encounter {
    /// Head-on.
    HeadOn,
    /// Overtaking.
    Overtaking,
    /// Crossing.
    Crossing,
}

/// Which rule set a region belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Handedness {
    /// Right-handed (the canal norm).
    Right,
    /// Left-handed (mirrored).
    Left,
}

/// Ego pose and world velocity [x, y, psi, vx, vy].
pub type Pose5 = [f64; 5];

/// Which violation regions `other` is in, seen from the ego (length/width of the ego hull).
/// Returns the (encounter, handedness) pairs (at most one per encounter).
pub fn regions_occupied(zones: &NormZones, ego: Pose5, ego_length: f64, ego_width: f64, other: &ObservedVessel) -> Vec<(Encounter, Handedness)> {
    let (s, c) = ego[2].sin_cos();
    let (dx, dy) = (other.x - ego[0], other.y - ego[1]);
    let px = c * dx + s * dy;
    let py = -s * dx + c * dy;
    let dphi = wrap_angle(other.heading - ego[2]);
    let (cd, sd) = (dphi.cos().abs(), dphi.sin().abs());
    let hx = other.length / 2.0 * cd + other.width / 2.0 * sd;
    let hy = other.length / 2.0 * sd + other.width / 2.0 * cd;
    let kx = (ego_length / 2.0 + hx) / zones.reference_contact;
    let ky = (ego_width / 2.0 + hy) / zones.reference_contact;
    let (xt, yt) = (px / kx, py / ky);
    // True-bearing rate: d/dt atan2(dy, dx) with the relative world velocity.
    let (rvx, rvy) = (other.vx - ego[3], other.vy - ego[4]);
    let r2 = (dx * dx + dy * dy).max(1e-12);
    let bearing_rate = (dx * rvy - dy * rvx) / r2;
    let ego_speed = ego[3].hypot(ego[4]);
    let mut hits = Vec::new();
    for (hand, m) in [(Handedness::Right, 1.0), (Handedness::Left, -1.0)] {
        // Mirror: y~ -> -y~, dphi -> -dphi, bearing rate -> -rate.
        let (y, ph, br) = (m * yt, m * dphi, m * bearing_rate);
        if zones.head_on.contains(xt, y) && ph.abs() > zones.head_on_min_relative_heading {
            hits.push((Encounter::HeadOn, hand));
        }
        if zones.overtaking.contains(xt, y) && ph.abs() < zones.overtaking_max_relative_heading && ego_speed > other.speed() {
            hits.push((Encounter::Overtaking, hand));
        }
        if zones.crossing.contains(xt, y) && ph > zones.crossing_relative_heading[0] && ph < zones.crossing_relative_heading[1] && br < 0.0 {
            hits.push((Encounter::Crossing, hand));
        }
    }
    hits
}

/// One counted violation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViolationEvent {
    /// Other vessel id.
    pub other: usize,
    /// Region type.
    pub encounter: Encounter,
    /// Rule set broken.
    pub handedness: Handedness,
    /// Entry time [s].
    pub t_start: f64,
    /// Time spent inside [s] (samples x sample interval).
    pub duration: f64,
}

fn observed(info: &VesselInfo, p: [f64; 5]) -> ObservedVessel {
    ObservedVessel { id: info.id, x: p[0], y: p[1], heading: p[2], vx: p[3], vy: p[4], length: info.length, width: info.width, kind: info.kind }
}

/// Violations of vessel `ego` against every other vessel of the record: one per entry into a
/// region lasting longer than `zones.min_duration` (each sample stands for one sample interval).
pub fn violations(record: &RunRecord, ego: usize, zones: &NormZones) -> Vec<ViolationEvent> {
    let dt = record.sample_interval;
    let Some(ego_info) = record.vessels.get(ego) else { return Vec::new() };
    // Open runs: (other, encounter, hand) -> (t_start, samples).
    let mut open: std::collections::BTreeMap<(usize, Encounter, Handedness), (f64, usize)> = Default::default();
    let mut events = Vec::new();
    let close = |key: (usize, Encounter, Handedness), (t0, n): (f64, usize), events: &mut Vec<ViolationEvent>| {
        let duration = n as f64 * dt;
        if duration > zones.min_duration + 1e-12 {
            events.push(ViolationEvent { other: key.0, encounter: key.1, handedness: key.2, t_start: t0, duration });
        }
    };
    for s in &record.samples {
        let mut now = std::collections::BTreeSet::new();
        if let Some(Some(e)) = s.vessels.get(ego) {
            for (j, p) in s.vessels.iter().enumerate() {
                let (Some(p), true) = (p, j != ego) else { continue };
                let o = observed(&record.vessels[j], *p);
                for (enc, hand) in regions_occupied(zones, *e, ego_info.length, ego_info.width, &o) {
                    now.insert((j, enc, hand));
                }
            }
        }
        let ended: Vec<_> = open.keys().filter(|k| !now.contains(*k)).cloned().collect();
        for k in ended {
            if let Some(v) = open.remove(&k) {
                close(k, v, &mut events);
            }
        }
        for k in now {
            open.entry(k).or_insert((s.t, 0)).1 += 1;
        }
    }
    for (k, v) in open {
        close(k, v, &mut events);
    }
    events.sort_by(|a, b| a.t_start.total_cmp(&b.t_start));
    events
}

/// Clearance between the Roboat footprint at pose (x, y, psi) and another vessel's ellipse:
/// min over the discs of (signed distance of the disc centre to the ellipse - r_disc);
/// <= 0 means overlap (collision).
pub fn footprint_ellipse_clearance(x: f64, y: f64, psi: f64, other: &ObservedVessel) -> f64 {
    let (a, b) = other.ellipse_axes();
    let (s, c) = other.heading.sin_cos();
    vessel::disc_centres(x, y, psi)
        .iter()
        .map(|p| {
            let (dx, dy) = (p[0] - other.x, p[1] - other.y);
            let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
            point_ellipse_signed_distance(a, b, lx, ly) - vessel::R_DISC
        })
        .fold(f64::INFINITY, f64::min)
}

/// Clearance between the footprint and the occupied cells of the map: min over discs of
/// (distance from the disc centre to the nearest occupied cell's square - r_disc); <= 0 means
/// the footprint overlaps the quay. Outside the map counts as occupied.
pub fn footprint_map_clearance(map: &OccupancyGrid, x: f64, y: f64, psi: f64) -> f64 {
    vessel::disc_centres(x, y, psi).iter().map(|p| map_distance(map, p[0], p[1]) - vessel::R_DISC).fold(f64::INFINITY, f64::min)
}

/// Distance [m] from a point to the nearest occupied cell (0 inside one).
/// Uses the map's distance transform to find the nearest blocked cell of the cell containing
/// the point, then the exact distance to that cell's square (so it is exact up to the choice of
/// cell, an error below one resolution). Outside the map and on blocked cells it is 0; a map
/// without blocked cells gives infinity.
pub fn map_distance(map: &OccupancyGrid, x: f64, y: f64) -> f64 {
    if map.is_occupied(x, y) {
        return 0.0;
    }
    let Some((i, j)) = map.world_to_cell(x, y) else { return 0.0 };
    match map.nearest_obstacle_cell(i, j) {
        Some((ni, nj)) => {
            let q = map.closest_point_in_cell(ni, nj, [x, y]);
            (q[0] - x).hypot(q[1] - y)
        }
        None => f64::INFINITY,
    }
}

/// Metrics of controlled vessel `ego` of a record: the [`standard_metrics`].
pub fn agent_metrics(record: &RunRecord, map: &OccupancyGrid, ego: usize, zones: &NormZones) -> AgentMetrics {
    standard_metrics().agent_metrics(record, map, ego, zones)
}

/// Metrics of every controlled vessel of a record: the [`standard_metrics`].
pub fn run_metrics(record: &RunRecord, map: &OccupancyGrid, zones: &NormZones) -> Vec<AgentMetrics> {
    standard_metrics().run_metrics(record, map, zones)
}
