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
//! As in the paper (after Chen et al. 2017, SA-CADRL), a region counts when another vessel is
//! inside one of the violation regions of the ego for longer than `dt` = 0.17 s (how such
//! entries become counted violations: "Counting" below). The regions are rectangles in the ego frame (x forward, y to port), in units scaled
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
//! violations among all violations, reported under three readings ([`rh_share`]).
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
//!
//! # Range cap
//! Scaled with hull length, the regions grow without bound: for the 22 m canal cruise the
//! head-on region reaches 19-76 m ahead, where every method "violates" before any manoeuvre,
//! decided by a 0-1.6 m lateral offset. The regions therefore end [`MAX_GAP`] = 20 m of open
//! water beyond the two hulls' contact distance along each ego axis (`|x| <= k_x 0.6 + 20`,
//! `|y| <= k_y 0.6 + 20`; near the ego they keep their SA-CADRL shape). 20 m is what the
//! planners can act on: their 10 s horizon at the canal's closing speeds (ego 1.2 m/s plus
//! 0.8-1.5 m/s of traffic) spans 20-27 m, and we take the lower end so that no region reaches
//! beyond the horizon of any encounter; it is also the close-quarters scale of the paper's
//! own encounters (the 6.5 m motorboat's head-on region, 6.2-24.7 m, loses only its last metre,
//! to 23.7 m). `max_gap = None` is the unbounded published geometry.
//!
//! # Counting
//! Default ([`Counting::PerEncounter`]): an **encounter** with another vessel is a maximal
//! stretch of samples in which both are present within [`ENCOUNTER_RANGE`] = 60 m (the
//! planners' obstacle range), its **closest point of approach** (CPA) the sample of the
//! smallest footprint-to-ellipse clearance ([`encounter_windows`]). For each encounter and
//! rule (head-on, overtaking, crossing) whose regions, of either rule set, were entered for
//! longer than `dt`, exactly one violation is counted, its rule set decided by how the
//! encounter resolved at the CPA ([`rule_at_cpa`]): head-on, the other vessel on the ego's
//! starboard side (a starboard-to-starboard pass) is right-handed, on its port side left;
//! overtaking, the overtaken vessel on the ego's port side (overtaken on its starboard side)
//! is right-handed, else left; crossing, a violation only if the ego passed ahead of the
//! other vessel (crossed its bow), right-handed when the other vessel came from starboard
//! (heads to the ego's port), left when from port; a crossing passed astern counts nothing.
//! A weaving pass therefore counts once, by its outcome, not R-L-R.
//! [`Counting::PerEntry`] is the paper's counting (one violation per entry); the evaluation
//! reports it beside the default, without the range cap ([`NormZones::per_entry`],
//! [`rh_share::PerEntryCounting`]).

use serde::{Deserialize, Serialize};

use canal_planner::geometry::{point_ellipse_signed_distance, wrap_angle};
use canal_planner::map::OccupancyGrid;
use canal_planner::vessel;
use canal_planner::world::ObservedVessel;

use crate::simulator::{RunRecord, VesselInfo};

pub mod comfort;
pub mod encounter;
mod metric;
pub mod reliability;
pub mod rh_share;
pub mod standard;

pub use metric::{agg, is_timing_key, SIMULATED_SECONDS_KEYS, strip_timing, AgentMetrics, AgentRun, CellFormat, Column, Contacts, Metric, MetricError, MetricSet, Table};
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

/// How violations are counted (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Counting {
    /// At most one violation per (other vessel, rule) per encounter, its rule set decided by
    /// the geometry at the closest point of approach (the default).
    #[default]
    PerEncounter,
    /// One violation per entry into a region (the paper's and SA-CADRL's counting): a weaving
    /// pass can score R-L-R.
    PerEntry,
}

/// Violation-region geometry and counting (see the module docs).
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
    /// Range cap of the scaled regions: a region ends this much open water beyond the two
    /// hulls' contact distance along each ego axis [m] (None: unbounded, as published).
    #[serde(default = "default_max_gap")]
    pub max_gap: Option<f64>,
    /// How violations are counted.
    #[serde(default)]
    pub counting: Counting,
    /// An encounter with another vessel lasts while the two reference points are closer
    /// than this [m] (the planners' obstacle range: the distance at which a vessel is
    /// considered at all).
    #[serde(default = "default_encounter_range")]
    pub encounter_range: f64,
}

/// [`NormZones::max_gap`] of the evaluation [m]: see the module docs ("Range cap").
pub const MAX_GAP: f64 = 20.0;

/// [`NormZones::encounter_range`] of the evaluation [m].
pub const ENCOUNTER_RANGE: f64 = 60.0;

fn default_max_gap() -> Option<f64> {
    Some(MAX_GAP)
}

fn default_encounter_range() -> f64 {
    ENCOUNTER_RANGE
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
            max_gap: Some(MAX_GAP),
            counting: Counting::PerEncounter,
            encounter_range: ENCOUNTER_RANGE,
        }
    }
}

impl NormZones {
    /// The paper's counting: unbounded regions, one violation per entry (reported beside the
    /// default for comparison).
    pub fn per_entry(&self) -> Self {
        Self { max_gap: None, counting: Counting::PerEntry, ..*self }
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
    if let Some(gap) = zones.max_gap {
        // kx * reference_contact is the two hulls' contact distance along the ego's x axis.
        if px.abs() > kx * zones.reference_contact + gap || py.abs() > ky * zones.reference_contact + gap {
            return Vec::new();
        }
    }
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
    /// Entry time [s] (per encounter: the first entry into a region of this rule).
    pub t_start: f64,
    /// Time spent inside [s] (samples x sample interval; per encounter: summed over the
    /// encounter's entries into regions of this rule).
    pub duration: f64,
    /// Per-encounter counting: time of the closest point of approach, where the rule set was
    /// decided [s] (None with per-entry counting).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_cpa: Option<f64>,
}

pub(crate) fn observed(info: &VesselInfo, p: [f64; 5]) -> ObservedVessel {
    ObservedVessel { id: info.id, x: p[0], y: p[1], heading: p[2], vx: p[3], vy: p[4], length: info.length, width: info.width, kind: info.kind }
}

/// Violations of vessel `ego` against every other vessel of the record, counted as
/// `zones.counting` says (see the module docs), in order of their first entry.
pub fn violations(record: &RunRecord, ego: usize, zones: &NormZones) -> Vec<ViolationEvent> {
    match zones.counting {
        Counting::PerEntry => region_entries(record, ego, zones),
        Counting::PerEncounter => per_encounter_violations(record, ego, zones, &encounter_windows(record, ego, zones)),
    }
}

/// Entries of `other` into the regions of vessel `ego`: one per entry lasting longer than
/// `zones.min_duration` (each sample stands for one sample interval); the per-entry counting.
pub fn region_entries(record: &RunRecord, ego: usize, zones: &NormZones) -> Vec<ViolationEvent> {
    let dt = record.sample_interval;
    let Some(ego_info) = record.vessels.get(ego) else { return Vec::new() };
    // Open runs: (other, encounter, hand) -> (t_start, samples).
    let mut open: std::collections::BTreeMap<(usize, Encounter, Handedness), (f64, usize)> = Default::default();
    let mut events = Vec::new();
    let close = |key: (usize, Encounter, Handedness), (t0, n): (f64, usize), events: &mut Vec<ViolationEvent>| {
        let duration = n as f64 * dt;
        if duration > zones.min_duration + 1e-12 {
            events.push(ViolationEvent { other: key.0, encounter: key.1, handedness: key.2, t_start: t0, duration, t_cpa: None });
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

/// One encounter of vessel `ego` with vessel `other`: a maximal stretch of samples in which
/// both are present and their reference points are within `zones.encounter_range`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncounterWindow {
    /// Other vessel id.
    pub other: usize,
    /// First sample index.
    pub start: usize,
    /// Last sample index (inclusive).
    pub end: usize,
    /// Sample index of the closest point of approach: the smallest footprint-to-ellipse
    /// clearance of the window (the first one on ties).
    pub cpa: usize,
    /// That clearance [m].
    pub cpa_clearance: f64,
}

/// The encounters of vessel `ego` with every other vessel, ordered by start, then vessel.
pub fn encounter_windows(record: &RunRecord, ego: usize, zones: &NormZones) -> Vec<EncounterWindow> {
    let mut out = Vec::new();
    for j in 0..record.vessels.len() {
        if j == ego {
            continue;
        }
        let mut cur: Option<EncounterWindow> = None;
        for (i, s) in record.samples.iter().enumerate() {
            let near = match (s.vessels.get(ego).copied().flatten(), s.vessels.get(j).copied().flatten()) {
                (Some(e), Some(p)) if (p[0] - e[0]).hypot(p[1] - e[1]) <= zones.encounter_range => Some((e, p)),
                _ => None,
            };
            match near {
                Some((e, p)) => {
                    let c = footprint_ellipse_clearance(e[0], e[1], e[2], &observed(&record.vessels[j], p));
                    let w = cur.get_or_insert(EncounterWindow { other: j, start: i, end: i, cpa: i, cpa_clearance: c });
                    w.end = i;
                    if c < w.cpa_clearance {
                        (w.cpa, w.cpa_clearance) = (i, c);
                    }
                }
                None => out.extend(cur.take()),
            }
        }
        out.extend(cur.take());
    }
    out.sort_by_key(|w| (w.start, w.other));
    out
}

/// Pose of vessel `id` at sample `i` (None when absent).
fn pose(record: &RunRecord, i: usize, id: usize) -> Option<Pose5> {
    record.samples.get(i)?.vessels.get(id).copied().flatten()
}

/// `b`'s position in the body frame of pose `a` (x forward, y to port).
pub(crate) fn body_frame(a: Pose5, b: [f64; 2]) -> (f64, f64) {
    let (s, c) = a[2].sin_cos();
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    (c * dx + s * dy, -s * dx + c * dy)
}

/// The rule set an encounter of type `enc` broke, decided at its closest point of approach
/// (module docs): head-on, passed starboard-to-starboard -> right-handed, port-to-port -> left;
/// overtaking on the overtaken vessel's starboard (it is on the ego's port) -> right, else
/// left; crossing: only if the ego passed ahead of the other (crossed its bow), right when the
/// other heads to the ego's port (it came from starboard), left when it heads to starboard.
pub fn rule_at_cpa(enc: Encounter, ego: Pose5, other: Pose5) -> Option<Handedness> {
    let (_, py) = body_frame(ego, [other[0], other[1]]);
    let hand = |right: bool| if right { Handedness::Right } else { Handedness::Left };
    match enc {
        Encounter::HeadOn => Some(hand(py < 0.0)),
        Encounter::Overtaking => Some(hand(py > 0.0)),
        Encounter::Crossing => {
            let (ex, _) = body_frame(other, [ego[0], ego[1]]);
            (ex > 0.0).then(|| hand(wrap_angle(other[2] - ego[2]) > 0.0))
        }
    }
}

/// Per-encounter counting: for every encounter window and rule whose regions (either rule
/// set) were entered for longer than `zones.min_duration` inside the window, one violation
/// whose rule set is [`rule_at_cpa`] (none for a crossing passed astern).
fn per_encounter_violations(record: &RunRecord, ego: usize, zones: &NormZones, windows: &[EncounterWindow]) -> Vec<ViolationEvent> {
    let entries = region_entries(record, ego, &NormZones { counting: Counting::PerEntry, ..*zones });
    let t = |i: usize| record.samples.get(i).map_or(f64::NAN, |s| s.t);
    let mut out = Vec::new();
    for w in windows {
        let (Some(e), Some(o)) = (pose(record, w.cpa, ego), pose(record, w.cpa, w.other)) else { continue };
        for enc in [Encounter::HeadOn, Encounter::Overtaking, Encounter::Crossing] {
            let mine: Vec<&ViolationEvent> = entries.iter().filter(|v| v.other == w.other && v.encounter == enc && v.t_start >= t(w.start) - 1e-9 && v.t_start <= t(w.end) + 1e-9).collect();
            let Some(first) = mine.first() else { continue };
            if let Some(handedness) = rule_at_cpa(enc, e, o) {
                out.push(ViolationEvent { other: w.other, encounter: enc, handedness, t_start: first.t_start, duration: mine.iter().map(|v| v.duration).sum(), t_cpa: Some(t(w.cpa)) });
            }
        }
    }
    out.sort_by(|a, b| a.t_start.total_cmp(&b.t_start));
    out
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
