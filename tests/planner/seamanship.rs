//! Closed-loop seamanship of RA-MPCC in open water (issue 13): the comfort passing distance,
//! early and apparent action, no turn to port when giving way to a vessel from starboard, and
//! situation classes that hold at their limits. The plant is the model's own dynamics (RK4 at
//! 0.05 s, zero-order hold at 5 Hz); the other vessels keep constant velocity. Every scene also
//! runs with the seamanship terms off (the paper's cost) and prints both, so the before/after
//! figures of the README come from this file (`cargo test --release --test planner_seamanship
//! -- --nocapture`). The assertions are on behaviour only, never on wall time.

use std::sync::Arc;

use canal_planner::geometry::{point_ellipse_signed_distance, wrap_angle};
use canal_planner::map::OccupancyGrid;
use canal_planner::mpcc::{Method, PlanStatus, Planner, PlannerSettings, Seamanship};
use canal_planner::situation::{Kinematics, Region};
use canal_planner::vessel::{self, Input, State};
use canal_planner::world::{ObservedVessel, VesselKind};

/// Open water: a 240 m x 160 m basin, the ego's track along y = 0 in the middle.
fn open_water() -> Arc<OccupancyGrid> {
    let res = 0.5;
    Arc::new(OccupancyGrid::from_fn((240.0 / res) as usize, (160.0 / res) as usize, res, [-40.0, -80.0, 0.0], |x, y| x.abs() > 199.0 || y.abs() > 79.0).unwrap())
}

/// A straight canal along x, `half_width` m from the centre line to each quay.
fn canal(half_width: f64) -> Arc<OccupancyGrid> {
    let res = 0.2;
    let w = (200.0 / res) as usize;
    let h = ((2.0 * half_width + 4.0) / res) as usize;
    Arc::new(OccupancyGrid::from_fn(w, h, res, [-20.0, -half_width - 2.0, 0.0], |_, y| y.abs() > half_width).unwrap())
}

use crate::track::Track;

/// A 6.5 x 2.3 m canal motorboat.
fn motorboat(id: usize, x: f64, y: f64, heading: f64, speed: f64) -> Track {
    Track { id, x, y, heading, speed, length: 6.5, width: 2.3, kind: VesselKind::Motorboat }
}

/// One closed-loop sample.
#[derive(Clone, Copy)]
struct Sample {
    t: f64,
    z: State,
}

struct Run {
    samples: Vec<Sample>,
    /// Per plan: the region the planner gave each vessel (id, region).
    regions: Vec<Vec<(usize, Region)>>,
    failures: usize,
    sqp_iterations: usize,
    qp_iterations: usize,
    plans: usize,
}

fn settings(seamanship: bool) -> PlannerSettings {
    let mut s = PlannerSettings::for_method(Method::RaMpcc);
    if !seamanship {
        s.seamanship = Seamanship::off();
    }
    s
}

fn simulate(map: Arc<OccupancyGrid>, settings: PlannerSettings, tracks: &[Track], waypoints: &[[f64; 2]], start: State, duration: f64) -> Run {
    let mut planner = Planner::new(waypoints, map, settings).unwrap();
    let mut z = start;
    let (dt_ctrl, dt_plant) = (0.2, 0.05);
    let mut out = Run { samples: vec![Sample { t: 0.0, z }], regions: Vec::new(), failures: 0, sqp_iterations: 0, qp_iterations: 0, plans: 0 };
    for i in 0..(duration / dt_ctrl).round() as usize {
        let t = i as f64 * dt_ctrl;
        let others: Vec<ObservedVessel> = tracks.iter().map(|tr| tr.at(t)).collect();
        let plan = planner.plan(&z, &others);
        if plan.status != PlanStatus::Ok {
            out.failures += 1;
            eprintln!("  t {t:.1}: {:?} ({:?})", plan.status, plan.source);
        }
        out.plans += 1;
        out.sqp_iterations += plan.work.sqp_iterations;
        out.qp_iterations += plan.work.qp_iterations;
        out.regions.push(plan.obstacles.iter().map(|a| (a.id, a.encounter.ego_view.region)).collect());
        if std::env::var_os("SEA_TRACE").is_some() && i % 5 == 0 {
            let o = &others[0];
            eprintln!("  trace t {t:5.1} ego ({:6.1}, {:5.2}) psi {:6.1} u {:.2} | other ({:6.1}, {:6.1}) {:?}", z[0], z[1], wrap_angle(z[2]).to_degrees(), z[3], o.x, o.y, plan.obstacles.first().map(|a| a.encounter.ego_view.region));
        }
        let f = Input::from_row_slice(&plan.command);
        for _ in 0..4 {
            z = vessel::rk4_step(&z, &f, dt_plant);
        }
        out.samples.push(Sample { t: t + dt_ctrl, z });
    }
    out
}

/// Clearance of the ego's discs to the vessel's ellipse (the hard rows keep it >= delta).
fn ellipse_clearance(z: &State, o: &ObservedVessel) -> f64 {
    let (a, b) = o.ellipse_axes();
    let (s, c) = o.heading.sin_cos();
    vessel::disc_centres(z[0], z[1], z[2])
        .iter()
        .map(|p| {
            let (dx, dy) = (p[0] - o.x, p[1] - o.y);
            point_ellipse_signed_distance(a, b, c * dx + s * dy, -s * dx + c * dy) - vessel::R_DISC
        })
        .fold(f64::INFINITY, f64::min)
}

/// Hull-to-hull distance (two rectangles, sampled perimeters, 5 cm).
fn hull_clearance(z: &State, o: &ObservedVessel) -> f64 {
    fn perimeter(x: f64, y: f64, psi: f64, l: f64, w: f64) -> Vec<[f64; 2]> {
        let (s, c) = psi.sin_cos();
        let n = ((2.0 * (l + w)) / 0.05).ceil() as usize;
        (0..n)
            .map(|i| {
                let d = i as f64 * 2.0 * (l + w) / n as f64;
                let (bx, by) = if d < l {
                    (-l / 2.0 + d, -w / 2.0)
                } else if d < l + w {
                    (l / 2.0, -w / 2.0 + d - l)
                } else if d < 2.0 * l + w {
                    (l / 2.0 - (d - l - w), w / 2.0)
                } else {
                    (-l / 2.0, w / 2.0 - (d - 2.0 * l - w))
                };
                [x + c * bx - s * by, y + s * bx + c * by]
            })
            .collect()
    }
    let e = perimeter(z[0], z[1], z[2], vessel::LENGTH, vessel::WIDTH);
    let v = perimeter(o.x, o.y, o.heading, o.length, o.width);
    e.iter().flat_map(|p| v.iter().map(move |q| (p[0] - q[0]).hypot(p[1] - q[1]))).fold(f64::INFINITY, f64::min)
}

/// The seamanship figures of one encounter (ego path along +x, so the unobstructed plan is
/// heading 0 at the cruise speed).
#[derive(Debug, Clone, Copy)]
struct Figures {
    /// Clearance to the ellipse at the closest point of approach \[m\].
    cpa_ellipse: f64,
    /// Hull to hull there \[m\].
    cpa_hull: f64,
    /// Time of the closest point of approach \[s\].
    t_cpa: f64,
    /// Seconds before the CPA at which the heading first departs from the path by more than
    /// 3 deg or the surge speed drops 0.1 m/s below the cruise speed (None: never).
    onset_before_cpa: Option<f64>,
    /// Largest |heading - path heading| \[deg\] before the CPA.
    max_course_change_deg: f64,
    /// Largest heading to port (positive) before the ego is abeam of the other's centre \[deg\].
    max_port_deg: f64,
    /// Cruise speed minus the lowest surge speed, in % of the cruise speed.
    speed_loss_pct: f64,
    /// Time with the ego alongside (its centre within the other's length plus the ego's,
    /// along the other's heading) \[s\].
    alongside_s: f64,
    /// Ego's lateral position in the other's frame at the CPA (+ = the other's port side).
    side_at_cpa: f64,
}

fn figures(run: &Run, track: &Track, cruise: f64) -> Figures {
    let mut best = (f64::INFINITY, 0usize);
    for (i, s) in run.samples.iter().enumerate() {
        let c = ellipse_clearance(&s.z, &track.at(s.t));
        if c < best.0 {
            best = (c, i);
        }
    }
    let cpa = run.samples[best.1];
    let o = track.at(cpa.t);
    let (sn, cs) = o.heading.sin_cos();
    let side_at_cpa = -sn * (cpa.z[0] - o.x) + cs * (cpa.z[1] - o.y);
    // Start counting once the ego is up to speed (the run starts at 1.0 m/s).
    let settled = run.samples.iter().position(|s| s.z[3] >= cruise - 0.05).unwrap_or(0);
    let before = &run.samples[settled..=best.1.max(settled)];
    let onset = before.iter().find(|s| wrap_angle(s.z[2]).to_degrees().abs() > 3.0 || s.z[3] < cruise - 0.1).map(|s| cpa.t - s.t);
    let max_course = before.iter().map(|s| wrap_angle(s.z[2]).to_degrees().abs()).fold(0.0, f64::max);
    let along = |s: &Sample| {
        let o = track.at(s.t);
        let (sn, cs) = o.heading.sin_cos();
        cs * (s.z[0] - o.x) + sn * (s.z[1] - o.y)
    };
    let sign0 = along(&run.samples[0]).signum();
    let max_port = run.samples[settled..].iter().take_while(|s| along(s).signum() == sign0).map(|s| wrap_angle(s.z[2]).to_degrees()).fold(0.0, f64::max);
    let min_u = before.iter().map(|s| s.z[3]).fold(f64::INFINITY, f64::min);
    let half = 0.5 * (track.length + vessel::LENGTH);
    let alongside = run
        .samples
        .windows(2)
        .filter(|w| {
            let o = track.at(w[1].t);
            let (sn, cs) = o.heading.sin_cos();
            (cs * (w[1].z[0] - o.x) + sn * (w[1].z[1] - o.y)).abs() <= half
        })
        .map(|w| w[1].t - w[0].t)
        .sum();
    Figures {
        cpa_ellipse: best.0,
        cpa_hull: hull_clearance(&cpa.z, &o),
        t_cpa: cpa.t,
        onset_before_cpa: onset,
        max_course_change_deg: max_course,
        max_port_deg: max_port,
        speed_loss_pct: 100.0 * (cruise - min_u).max(0.0) / cruise,
        alongside_s: alongside,
        side_at_cpa,
    }
}

fn start() -> State {
    State::from_row_slice(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
}

const WPS: [[f64; 2]; 3] = [[0.0, 0.0], [90.0, 0.0], [180.0, 0.0]];

/// Runs `tracks` with and without the seamanship terms, prints both, returns the "with" run's
/// figures for `tracks[0]` and the run.
fn scene(name: &str, map: Arc<OccupancyGrid>, tracks: &[Track], duration: f64) -> (Figures, Run) {
    let cruise = PlannerSettings::default().reference_speed;
    let mut out = None;
    for on in [false, true] {
        let run = simulate(map.clone(), settings(on), tracks, &WPS, start(), duration);
        let f = figures(&run, &tracks[0], cruise);
        let goal = run.samples.last().map(|s| s.z[0]).unwrap_or(0.0);
        eprintln!(
            "{name} [{}]: CPA ellipse {:.2} m hull {:.2} m at t {:.1} s (side {:+.2}), onset {} before CPA, max course change {:.1} deg (port {:.1}), speed loss {:.0} %, alongside {:.1} s, x_end {:.0} m, failures {}, SQP/plan {:.2}, QP/plan {:.1}",
            if on { "seamanship" } else { "paper cost" },
            f.cpa_ellipse,
            f.cpa_hull,
            f.t_cpa,
            f.side_at_cpa,
            f.onset_before_cpa.map_or("never".to_string(), |s| format!("{s:.1} s")),
            f.max_course_change_deg,
            f.max_port_deg,
            f.speed_loss_pct,
            f.alongside_s,
            goal,
            run.failures,
            run.sqp_iterations as f64 / run.plans as f64,
            run.qp_iterations as f64 / run.plans as f64,
        );
        if on {
            out = Some((f, run));
        }
    }
    out.unwrap()
}

/// The comfort distance the planner asks for against `track` when the ego cruises at `u`.
fn comfort(track: &Track, u: f64) -> f64 {
    let s = PlannerSettings::default();
    let o = track.at(0.0);
    s.seamanship.comfort.distance(track.length, (o.vx - u).hypot(o.vy), s.delta)
}

#[test]
fn head_on_in_open_water_keeps_the_comfort_distance_and_acts_early() {
    let track = motorboat(1, 110.0, 0.0, std::f64::consts::PI, 1.2);
    let (f, run) = scene("head-on", open_water(), &[track], 75.0);
    let d_c = comfort(&track, 1.2);
    assert_eq!(run.failures, 0);
    assert!(f.side_at_cpa > 0.0, "passed starboard to starboard ({:+.2})", f.side_at_cpa);
    // The comfort distance is a cost: a small intrusion is the price of the contour error.
    assert!(f.cpa_ellipse >= 0.85 * d_c, "CPA clearance {:.2} m below the comfort distance {d_c:.2} m", f.cpa_ellipse);
    let onset = f.onset_before_cpa.expect("the ego acted");
    assert!(onset >= 20.0, "action only {onset:.1} s before the CPA");
    assert!(f.max_course_change_deg >= 10.0, "course change {:.1} deg is not apparent", f.max_course_change_deg);
    // No port turn: a heading within 1.5 deg of the path is none (1.0 deg measured with the
    // vessel's plain ellipse axes, 1.006 deg with the collision rows' true-distance axes).
    assert!(f.max_port_deg <= 1.5, "turned {:.3} deg to port in a head-on encounter", f.max_port_deg);
}

#[test]
fn overtaking_in_open_water_keeps_the_comfort_distance_on_the_port_side() {
    let track = motorboat(1, 20.0, 0.0, 0.0, 0.6);
    let (f, run) = scene("overtaking", open_water(), &[track], 90.0);
    let d_c = comfort(&track, 1.2);
    assert_eq!(run.failures, 0);
    assert!(f.side_at_cpa > 0.0, "overtook on the starboard side ({:+.2})", f.side_at_cpa);
    assert!(f.cpa_ellipse >= 0.85 * d_c, "CPA clearance {:.2} m below the comfort distance {d_c:.2} m", f.cpa_ellipse);
    // Alongside: at a 0.6 m/s speed difference the 7.4 m overlap takes 12 s; allow for the
    // slower progress of the offset.
    assert!(f.alongside_s <= 25.0, "alongside for {:.1} s", f.alongside_s);
}

#[test]
fn an_overtake_keeps_its_lane_while_the_overtaken_vessel_is_abeam() {
    // As the ego comes abeam of the vessel it overtakes, the vessel's region turns into
    // "crossing from starboard" and then "no encounter"; the overtaking lane offset must hold
    // through the pass whatever the J_HO spread h does. With the smallest h of the tuning grid
    // (0.5, least lateral push from J_HO) the ego used to drop its offset there and swing back
    // towards the vessel alongside (0.66 m of a 1.02 m comfort distance at h = 1.25).
    let track = motorboat(1, 20.0, 0.0, 0.0, 0.6);
    let d_c = comfort(&track, 1.2);
    for h in [0.5, 1.0] {
        let mut s = settings(true);
        s.regulation.h = h;
        let run = simulate(open_water(), s, &[track], &WPS, start(), 90.0);
        let f = figures(&run, &track, PlannerSettings::default().reference_speed);
        eprintln!("h {h}: CPA ellipse {:.2} m (side {:+.2}) of comfort {d_c:.2} m", f.cpa_ellipse, f.side_at_cpa);
        assert_eq!(run.failures, 0);
        assert!(f.side_at_cpa > 0.0, "h {h}: overtook on the starboard side ({:+.2})", f.side_at_cpa);
        assert!(f.cpa_ellipse >= 0.85 * d_c, "h {h}: CPA clearance {:.2} m below the comfort distance {d_c:.2} m", f.cpa_ellipse);
        // Still clear of the vessel's comfort distance when its bow is abeam of the ego's
        // stern (the pass is over only then): no swing back while alongside.
        let half = 0.5 * (track.length + vessel::LENGTH);
        for smp in run.samples.iter().filter(|smp| (smp.z[0] - track.at(smp.t).x).abs() <= half) {
            let c = ellipse_clearance(&smp.z, &track.at(smp.t));
            assert!(c >= 0.85 * d_c, "h {h}: alongside at t {:.1} s with {c:.2} m of {d_c:.2} m", smp.t);
        }
    }
}

#[test]
fn giving_way_to_starboard_turns_to_starboard_never_to_port() {
    // A motorboat from the ego's starboard (south), heading north, on a collision course.
    let track = motorboat(1, 45.0, -38.0, std::f64::consts::FRAC_PI_2, 1.0);
    let (f, run) = scene("crossing from starboard", open_water(), &[track], 80.0);
    assert_eq!(run.failures, 0);
    assert!(f.cpa_ellipse > 0.0, "collision: {:.2}", f.cpa_ellipse);
    // Until the vessel's stern is across the ego's track, the ego never heads to port of its
    // path.
    let crossed = |t: f64| track.at(t).y - track.length / 2.0 > 0.0;
    let worst_port = run.samples.iter().filter(|s| !crossed(s.t)).map(|s| wrap_angle(s.z[2]).to_degrees()).fold(f64::NEG_INFINITY, f64::max);
    let worst_stb = run.samples.iter().filter(|s| !crossed(s.t)).map(|s| wrap_angle(s.z[2]).to_degrees()).fold(f64::INFINITY, f64::min);
    eprintln!("crossing from starboard: heading range while giving way {worst_stb:.1} .. {worst_port:.1} deg");
    assert!(worst_port <= 1.0, "turned {worst_port:.1} deg to port while giving way to starboard");
    assert!(worst_stb <= -10.0, "the course change to starboard ({:.1} deg) is not apparent", -worst_stb);
    // It passes astern: when the ego crosses the vessel's track, the vessel is ahead (north).
    let cross = run.samples.windows(2).find(|w| w[0].z[0] < track.x && w[1].z[0] >= track.x).expect("crossed the track");
    assert!(track.at(cross[1].t).y > cross[1].z[1], "crossed ahead of the give-way vessel");
}

#[test]
fn narrow_canal_degrades_to_the_hard_margin() {
    // 8 m of water and a 22 m cruise boat head-on: no room for 2 m of comfort on the ego's
    // side; the pass keeps the hard margin and the quay, nothing breaks.
    let track = Track { id: 1, x: 110.0, y: 0.8, heading: std::f64::consts::PI, speed: 1.0, length: 22.0, width: 4.5, kind: VesselKind::Commercial };
    let (f, run) = scene("narrow canal head-on", canal(4.0), &[track], 90.0);
    assert!(f.cpa_ellipse >= 0.0, "inside the vessel's ellipse: {:.2}", f.cpa_ellipse);
    assert!(f.side_at_cpa > 0.0, "passed starboard to starboard ({:+.2})", f.side_at_cpa);
    let quay = run.samples.iter().map(|s| 4.0 - s.z[1].abs()).fold(f64::INFINITY, f64::min);
    assert!(quay > vessel::R_DISC, "hit the quay ({quay:.2} m)");
    assert!(run.failures <= 2, "{} failed plans", run.failures);
}

#[test]
fn classes_hold_at_their_limits_in_closed_loop() {
    // A vessel ahead whose heading relative to ours sits on the head-on / crossing limit
    // (150 deg) with 1e-6 rad of jitter, and a second one on the overtaking / crossing limit
    // (30 deg) to starboard: each changes class at most once over the run.
    let mut planner = Planner::new(&WPS, open_water(), PlannerSettings::default()).unwrap();
    let z = start();
    let base = |id: usize, bearing: f64, dist: f64, rel: f64, speed: f64| {
        let h = rel;
        ObservedVessel { id, x: dist * bearing.cos(), y: dist * bearing.sin(), heading: h, vx: speed * h.cos(), vy: speed * h.sin(), length: 6.5, width: 2.3, kind: VesselKind::Motorboat }
    };
    let mut history: Vec<Vec<Region>> = vec![Vec::new(), Vec::new()];
    for i in 0..40 {
        let jitter = if i % 2 == 0 { 1e-6 } else { -1e-6 };
        let a = base(1, 0.0, 40.0, (150f64).to_radians() + jitter, 1.0);
        let b = base(2, (-20f64).to_radians(), 30.0, (30f64).to_radians() + jitter, 0.5);
        let plan = planner.plan(&z, &[a, b]);
        for (k, id) in [1usize, 2].iter().enumerate() {
            history[k].push(plan.obstacles.iter().find(|o| o.id == *id).unwrap().encounter.ego_view.region);
        }
    }
    for h in &history {
        let changes = h.windows(2).filter(|w| w[0] != w[1]).count();
        assert!(changes <= 1, "class flipped {changes} times: {h:?}");
    }
    // The memoryless classification does flip on the same input (the test can fail).
    let ego = Kinematics::from_ego_state(&z);
    let flips = (0..2)
        .map(|i| {
            let jitter = if i == 0 { 1e-6 } else { -1e-6 };
            canal_planner::situation::classify(&ego, &Kinematics::from_observed(&base(1, 0.0, 40.0, (150f64).to_radians() + jitter, 1.0))).region
        })
        .collect::<Vec<_>>();
    assert_ne!(flips[0], flips[1], "the limit is not where the test puts it");
}
