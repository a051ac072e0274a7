//! Seamanship on top of the paper's cost (issue 13): a comfort passing distance and an
//! encounter-level lane decision that starts the give-way manoeuvre before the vessel is inside
//! the 10 s horizon. Both are run-time parameters of the `ra_mpcc` model (`ec_ref`,
//! `q_comfort`, `obs_comfort`; `models/common/ra_mpcc.py`).
//!
//! # Comfort passing distance
//! The hard rows keep the disc centres delta = 0.2 m outside each vessel's ellipse grown by
//! r_disc. Mariners keep more than that when there is room: a ship domain (Fujii & Tanaka 1971
//! for narrow waterways: a lateral semi-axis of 1.6 own lengths; Coldwell 1983 for head-on and
//! overtaking in restricted waters; Wang & Chin 2015: the domain grows with speed) scaled to
//! the quarter-scale Roboat (0.9 m) meeting full-size canal boats. We take the clearance to the
//! same grown ellipse as
//!
//! `D_c = clamp(base + per_length L_o + per_speed |v_o - v_ego|, delta, max)`
//!
//! with base 0.45 m (half a Roboat length: the Roboat's own domain), 0.05 m per metre of the
//! other's length (wash and the other skipper's view: a 22 m cruise boat gets 1.1 m more than
//! nothing), 0.4 s times the relative speed (0.4 s of closing at the pass; a head-on
//! motorboat at 2.4 m/s closing adds 1 m), capped at 2 m. So: overtaking a 6.5 m motorboat at
//! 0.6 m/s relative speed 1.0 m; a head-on motorboat 1.6 m; a head-on 22 m cruise 2 m (cap).
//! It is a cost (`q_comfort` times the squared intrusion per disc and stage), so in a narrow
//! canal the ego gives up comfort for the quay margin and the pass degrades to the hard margin.
//! It is a passing distance: the planner applies it to the vessels it has a lane decision for
//! (below); crossing traffic is left to the hard rows and J_RoW, except a vessel from port that
//! the ego stands on for: it gets the comfort distance too, held until it is past and clear
//! (when it does not give way the ego passes astern of it at close quarters, COLREG 17(b)).
//!
//! # Lane decision (early and apparent action)
//! For each vessel the ego must pass on a given side, the planner predicts (constant
//! velocities, ego along its path at the reference speed) where the vessel will be when the ego
//! meets it, and shifts the contour reference (`ec_ref`) to the side the rules say by what the
//! pass needs: the vessel's lateral position on the path plus its half-width, r_disc and D_c,
//! limited to the water available there (the quay minus r_disc, delta and `quay_clearance`).
//! - head-on (BPR art. 6.04, COLREG 14): to starboard, to pass port to port;
//! - overtaking (BPR art. 6.10: the overtaking vessel passes on the other's port side here as
//!   the paper asks): to port of the overtaken vessel;
//! - giving way to a vessel crossing from starboard (crossing rule, or a priority vessel from
//!   starboard; BPR art. 6.03 / COLREG 15-16: early, substantial action, not to port): a
//!   starboard offset of `give_way_offset` held until the vessel has crossed the path, so the
//!   course change to starboard is visible and the ego heads for the vessel's stern; until the
//!   vessel's stern is across the path, stages also carry `q_port` (a penalty on any heading
//!   to port of the path), so a slowed ego does not pre-turn its bow to port for the return.
//! The offset follows a smoothstep in time: it is fully established `lead` (8 s) before the
//! vessel's comfort ellipse reaches the ego, held until the vessel's stern is past the ego's
//! stern (`hold` either side of the meeting), ramps in over the time a `course_change_deg`
//! course change at the reference speed needs to make it, and back out at half that rate.
//! Where the water beside the path is too narrow for the full offset, the shortfall comes off
//! that vessel's comfort distance (never below delta): the graceful degradation in a canal. The meeting may be far beyond the horizon (up to `look_ahead`): the
//! stages inside the horizon then already carry the start of the ramp, which is the longer
//! look-ahead of the issue. Offsets of several vessels: per stage the largest to port plus the
//! largest to starboard (continuous in time).

use crate::map::OccupancyGrid;
use crate::path::ReferencePath;
use crate::situation::{Encounter, Region};
use crate::vessel;
use crate::world::ObservedVessel;

/// The comfort passing distance model (module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ComfortDistance {
    /// Clearance with a zero-length vessel at zero relative speed \[m\].
    pub base: f64,
    /// Added per metre of the other vessel's length \[m/m\].
    pub per_length: f64,
    /// Added per m/s of relative speed \[s\].
    pub per_speed: f64,
    /// Upper limit \[m\].
    pub max: f64,
}

impl Default for ComfortDistance {
    fn default() -> Self {
        Self { base: 0.45, per_length: 0.05, per_speed: 0.4, max: 2.0 }
    }
}

impl ComfortDistance {
    /// D_c for a vessel of `length` at relative speed `rel_speed`, never below the hard margin
    /// `delta`.
    pub fn distance(&self, length: f64, rel_speed: f64, delta: f64) -> f64 {
        (self.base + self.per_length * length.max(0.0) + self.per_speed * rel_speed.abs()).min(self.max).max(delta)
    }
}

/// Seamanship settings of the planner (module docs). [`Seamanship::off`] is the paper's cost.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Seamanship {
    /// Comfort distance model.
    pub comfort: ComfortDistance,
    /// Weight of the squared intrusion into the comfort distance, per disc and stage
    /// \[1/m^2\]; 0 switches the comfort distance off. Ten times the contour weight: the ego
    /// gives up about 0.1 m of comfort per metre it is off its lane.
    pub q_comfort: f64,
    /// Whether the lane decision shifts the contour reference.
    pub lane: bool,
    /// Vessels met later than this are not given a lane offset yet \[s\].
    pub look_ahead: f64,
    /// Course change with which the offset is made \[deg\].
    pub course_change_deg: f64,
    /// Largest lane offset \[m\].
    pub max_offset: f64,
    /// Water kept to the quay beyond r_disc + delta when the lane offset is limited \[m\].
    pub quay_clearance: f64,
    /// Starboard offset when giving way to a vessel crossing from starboard \[m\].
    pub give_way_offset: f64,
    /// Give way by speed to a priority vessel crossing from port ([`give_way_speed`]).
    pub give_way_speed: bool,
    /// The offset is complete this long before the vessel's comfort ellipse reaches the ego,
    /// so the other skipper sees the intention early \[s\].
    pub lead: f64,
    /// Weight on heading to port of the path while giving way to a vessel from starboard
    /// (until its stern has crossed the path by the comfort distance): per stage
    /// `q_port sin^2(psi - psi_path)` for a heading to port. 500: a 5 deg port heading costs as
    /// much as 1.2 m of contour error.
    pub q_port: f64,
}

impl Default for Seamanship {
    fn default() -> Self {
        Self { comfort: ComfortDistance::default(), q_comfort: 10.0, lane: true, look_ahead: 40.0, course_change_deg: 20.0, max_offset: 8.0, quay_clearance: 0.5, give_way_offset: 3.0, give_way_speed: true, lead: 8.0, q_port: 500.0 }
    }
}

impl Seamanship {
    /// The paper's cost: no comfort distance, no lane offset.
    pub fn off() -> Self {
        Self { q_comfort: 0.0, lane: false, q_port: 0.0, give_way_speed: false, ..Self::default() }
    }

    /// Whether any term is on.
    pub fn is_on(&self) -> bool {
        self.q_comfort > 0.0 || self.lane || self.give_way_speed
    }

    /// Checks every field: finite, non-negative; course change in (0, 60] deg.
    pub fn validate(&self) -> Result<(), (&'static str, f64)> {
        let c = &self.comfort;
        for (name, v) in [
            ("seamanship.comfort.base", c.base),
            ("seamanship.comfort.per_length", c.per_length),
            ("seamanship.comfort.per_speed", c.per_speed),
            ("seamanship.comfort.max", c.max),
            ("seamanship.q_comfort", self.q_comfort),
            ("seamanship.look_ahead", self.look_ahead),
            ("seamanship.max_offset", self.max_offset),
            ("seamanship.quay_clearance", self.quay_clearance),
            ("seamanship.give_way_offset", self.give_way_offset),
            ("seamanship.lead", self.lead),
            ("seamanship.q_port", self.q_port),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((name, v));
            }
        }
        if !(self.course_change_deg > 0.0 && self.course_change_deg <= 60.0) {
            return Err(("seamanship.course_change_deg", self.course_change_deg));
        }
        Ok(())
    }
}

/// One vessel's lane request: offset `offset` (+ = to port of the path) held on
/// [t_meet - hold, t_meet + hold], ramping over `ramp` seconds either side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneRequest {
    /// Vessel id.
    pub id: usize,
    /// Lateral offset from the path, + to port \[m\].
    pub offset: f64,
    /// Predicted time of the meeting from now \[s\].
    pub t_meet: f64,
    /// Half-duration of the full offset around the meeting \[s\].
    pub hold: f64,
    /// The full offset is reached this long before the hold starts \[s\].
    pub lead: f64,
    /// Ramp-in duration \[s\].
    pub ramp: f64,
    /// Ramp-out duration (back to the path after the pass) \[s\].
    pub ramp_out: f64,
    /// The decision it was made for.
    pub decision: LaneDecision,
    /// The comfort distance the pass can keep: D_c less what the water beside the path lacks
    /// for the full offset, never below delta \[m\].
    pub comfort: f64,
}

impl LaneRequest {
    /// The offset at time `t` from now (+ to port) \[m\].
    pub fn offset_at(&self, t: f64) -> f64 {
        let smooth = |x: f64| {
            let x = x.clamp(0.0, 1.0);
            x * x * (3.0 - 2.0 * x)
        };
        let ramp = self.ramp.max(1e-6);
        let rise = smooth((t - (self.t_meet - self.hold - self.lead - ramp)) / ramp);
        let fall = 1.0 - smooth((t - (self.t_meet + self.hold)) / self.ramp_out.max(1e-6));
        self.offset * rise.min(fall)
    }
}

/// What the lane decision needs to know about the ego.
pub struct LaneInput<'a> {
    /// The global path.
    pub path: &'a ReferencePath,
    /// The map (for the water available beside the path).
    pub map: &'a OccupancyGrid,
    /// The ego's path progress theta_0 \[m\].
    pub theta: f64,
    /// The ego's speed along the path used for the prediction \[m/s\].
    pub speed: f64,
    /// Hard margin delta \[m\].
    pub delta: f64,
}

/// Free water from the path point at `s` along its normal to side `sign` (+1 port, -1
/// starboard), up to `limit` \[m\].
fn water_beside(input: &LaneInput, s: f64, sign: f64, limit: f64) -> f64 {
    let p = input.path.position(s);
    let t = input.path.tangent(s);
    let n = [-t[1] * sign, t[0] * sign];
    let step = input.map.resolution().max(0.05);
    let mut d = 0.0;
    while d < limit {
        let q = [p[0] + n[0] * (d + step), p[1] + n[1] * (d + step)];
        if input.map.is_occupied(q[0], q[1]) {
            return d;
        }
        d += step;
    }
    limit
}

/// The passing decision a lane request is made for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LaneDecision {
    /// Pass port to port (head-on).
    PortToPort,
    /// Overtake on the other's port side.
    OvertakeToPort,
    /// Give way to a vessel from starboard with a starboard offset.
    GiveWayToStarboard,
}

impl LaneDecision {
    /// The decision the encounter calls for now, if any.
    pub fn for_encounter(enc: &Encounter) -> Option<Self> {
        match enc.ego_view.region {
            Region::HeadOn => Some(Self::PortToPort),
            Region::Overtaking => Some(Self::OvertakeToPort),
            Region::CrossingFromStarboard if enc.priority.is_priority() => Some(Self::GiveWayToStarboard),
            _ => None,
        }
    }
}

/// A vessel in the ego path's frame at its projection onto the path: arc length `s_o`, lateral
/// offset `lat` (to port positive) and its velocity along (`v_s`) and across (`v_n`) the path.
struct PathFrame {
    s_o: f64,
    lat: f64,
    v_s: f64,
    v_n: f64,
}

fn path_frame(input: &LaneInput, o: &ObservedVessel) -> PathFrame {
    let window = input.path.length() + 1.0;
    let s_o = input.path.project([o.x, o.y], input.theta, window);
    let p = input.path.position(s_o);
    let t = input.path.tangent(s_o);
    let n = [-t[1], t[0]];
    let lat = n[0] * (o.x - p[0]) + n[1] * (o.y - p[1]);
    let v_s = t[0] * o.vx + t[1] * o.vy;
    let v_n = n[0] * o.vx + n[1] * o.vy;
    PathFrame { s_o, lat, v_s, v_n }
}

/// The lane request for one vessel under `decision` (module docs), or None. The planner keeps
/// a decision per vessel until its request has ramped out, so the offset is held through the
/// pass even when the vessel leaves the head-on cone alongside; `t_meet` is then negative.
pub fn lane_request(settings: &Seamanship, input: &LaneInput, o: &ObservedVessel, decision: LaneDecision, comfort: f64) -> Option<LaneRequest> {
    let PathFrame { s_o, lat, v_s, v_n } = path_frame(input, o);
    let (a, b) = o.ellipse_axes();
    let u = input.speed.max(0.1);
    let half_width = b + vessel::R_DISC + comfort;
    let (offset, t_meet, hold) = if decision == LaneDecision::GiveWayToStarboard {
        // Until the vessel has crossed the path (its lateral position changes sign).
        if v_n.abs() < 0.05 {
            return None;
        }
        let t_x = -lat / v_n;
        // Held until its stern is past the path by the comfort distance and the ego's length.
        let along = (a + vessel::R_DISC + comfort + vessel::LENGTH) / v_n.abs();
        (-settings.give_way_offset, t_x, along)
    } else {
        let closing = u - v_s;
        if closing < 0.05 {
            return None;
        }
        let t_m = (s_o - input.theta) / closing;
        // The vessel's lateral position at the meeting (its drift, at most 3 m further).
        let lat_m = lat + (v_n * t_m.max(0.0)).clamp(-3.0, 3.0);
        let want = match decision {
            // Port to port: the ego to starboard of the vessel.
            LaneDecision::PortToPort => (lat_m - half_width).min(0.0),
            // Overtake on its port side: the ego to port of it.
            _ => (lat_m + half_width).max(0.0),
        };
        // Until its stern is past the ego's stern, with the comfort distance.
        let hold = (a + vessel::R_DISC + comfort + vessel::LENGTH) / closing;
        (want, t_m, hold)
    };
    if offset == 0.0 || t_meet > settings.look_ahead {
        return None;
    }
    let s_meet = (input.theta + u * t_meet.max(0.0)).min(input.path.length());
    let sign = offset.signum();
    let room = (water_beside(input, s_meet, sign, settings.max_offset + 2.0) - vessel::R_DISC - input.delta - settings.quay_clearance).max(0.0);
    let wanted = offset.abs().min(settings.max_offset);
    let offset = sign * wanted.min(room);
    if offset == 0.0 {
        return None;
    }
    // Graceful degradation: what the water lacks comes off the comfort distance.
    let comfort = (comfort - (wanted - room).max(0.0)).max(input.delta);
    let lateral_speed = u * settings.course_change_deg.to_radians().tan();
    // Smoothstep peak slope is 1.5 / ramp: the course change peaks at `course_change_deg`.
    let ramp = 1.5 * offset.abs() / lateral_speed;
    // Back to the path at half that rate: the ego may be slow after giving way.
    let r = LaneRequest { id: o.id, offset, t_meet, hold, lead: settings.lead, ramp, ramp_out: 2.0 * ramp, decision, comfort };
    // Fully ramped out: the decision is over.
    (r.t_meet + r.hold + r.ramp_out > 0.0).then_some(r)
}

/// A reduced reference speed while giving way to a vessel that crosses the path ahead
/// ([`give_way_speed`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GiveWaySpeed {
    /// Vessel id.
    pub id: usize,
    /// Reference speed until `until` \[m/s\].
    pub speed: f64,
    /// The vessel's stern has cleared the path (by the comfort distance and the ego's length)
    /// this long from now \[s\].
    pub until: f64,
}

/// Giving way by speed to a vessel that crosses the path ahead (a priority vessel from port,
/// for which the ego has no lateral manoeuvre: BPR art. 6.03 / COLREG 15-16 ask the give-way
/// vessel to keep out of the way and avoid crossing ahead, COLREG 8(e) to slacken speed if
/// needed, early and apparent). With constant velocities the vessel's stern clears the path
/// (by the comfort distance and the ego's length) at `until`; the ego, at the reference speed
/// `input.speed`, would reach the edge of the vessel's lane (half-width, r_disc and D_c from
/// its track) earlier, so it slows to the speed that reaches that edge at `until` and passes
/// astern without stopping. None when the vessel does not cross the path ahead, has already
/// cleared it, or the ego at the reference speed arrives after it has.
///
/// Without it the ego ran at cruise speed until J_RoW's band came into its 10 s horizon,
/// stopped dead 10 m before the track of the 22 m cruise of `row_priority_cruise_from_port`
/// and waited 35 s, turning on the spot (every run a stuck run: less than 1 m of progress in
/// 20 s); a skipper slows down early instead.
pub fn give_way_speed(input: &LaneInput, o: &ObservedVessel, comfort: f64) -> Option<GiveWaySpeed> {
    let PathFrame { s_o, lat, v_s, v_n } = path_frame(input, o);
    if v_n.abs() < 0.05 {
        return None;
    }
    let (a, b) = o.ellipse_axes();
    // Its centre crosses the path at t_x (negative: already across), its stern has cleared it
    // at `until`.
    let t_x = -lat / v_n;
    let until = t_x + (a + vessel::R_DISC + comfort + vessel::LENGTH) / v_n.abs();
    if until <= 0.0 {
        return None;
    }
    // Where its track crosses the path, and the edge of its lane on the ego's side.
    let s_x = s_o + v_s * t_x.max(0.0);
    let to_edge = s_x - (b + vessel::R_DISC + comfort + 0.5 * vessel::LENGTH) - input.theta;
    if to_edge <= 0.0 || to_edge >= input.speed * until {
        return None;
    }
    Some(GiveWaySpeed { id: o.id, speed: to_edge / until, until })
}

/// Whether at `t` from now the ego is still giving way to a vessel from starboard (no turn to
/// port: until the vessel's stern has crossed the path, `hold` after it crosses).
pub fn giving_way_at(requests: &[LaneRequest], t: f64) -> bool {
    requests.iter().any(|r| r.decision == LaneDecision::GiveWayToStarboard && t <= r.t_meet + r.hold)
}

/// The lane offset at `t` from all requests (+ to port) \[m\]: the largest to port plus the
/// largest to starboard, so that it is continuous in time when requests of opposite sides
/// overlap (they then partly cancel, and the comfort cost and the hard rows share the water).
pub fn lane_offset_at(requests: &[LaneRequest], t: f64) -> f64 {
    let (port, stb) = requests.iter().map(|r| r.offset_at(t)).fold((0.0_f64, 0.0_f64), |(p, s), v| (p.max(v), s.min(v)));
    port + stb
}
