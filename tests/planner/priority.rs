//! Giving way to priority vessels (J_RoW) as a mariner would: not to a vessel that is past and
//! clear, not astern of its stern, and by slowing down early rather than stopping dead.
//! Closed loop on the evaluation's scenarios (deterministic: behaviour, never wall time).

use std::path::Path;

use canal_planner::mpcc::{give_way_speed, past_and_clear, row_applies, LaneInput};
use canal_planner::path::ReferencePath;
use canal_planner::situation::Kinematics;
use canal_planner::world::{ObservedVessel, VesselKind};
use canal_planner::ComputeModel;
use canal_sim::eval::run_one;
use canal_sim::methods::registry;
use canal_sim::metrics::NormZones;
use canal_sim::scenario::Scenario;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn scenario(rel: &str) -> Scenario {
    let path = Path::new(ROOT).join(rel);
    let text = std::fs::read_to_string(&path).unwrap();
    Scenario::from_toml(&text, &path.display().to_string(), path.parent().unwrap()).unwrap()
}

fn count(a: &canal_sim::metrics::AgentMetrics, key: &str) -> u64 {
    a.values.get(key).and_then(|v| v.as_u64()).unwrap_or(0)
}

/// `ow_three_vessels`: the ego overtakes a rowing boat (priority by kind), meets a motorboat
/// head-on and one crossing from port. Before, every run missed the goal: 35 m ahead of the
/// rowing boat, J_RoW's band followed the ego and, as the boat's heading swung, pushed it 4.5 m
/// to port of its goal (run 0), or its tail astern of the boat kept the ego following it at
/// 0.5 m/s on the wrong side (run 1). With that fixed, the ego met the motorboat from port,
/// which does not give way, and passed astern of it at the hard margin.
#[test]
fn three_vessels_in_open_water_reach_the_goal_without_a_right_handed_pass() {
    let s = scenario("scenarios/open_water/ow_three_vessels.toml");
    let reg = registry();
    for run in [0, 1] {
        let (_, agents) = run_one(&s, "ra-mpcc", run, 1, &reg, &NormZones::default(), ComputeModel::default()).unwrap();
        let a = &agents[0];
        eprintln!("run {run}: goal {} at {:?}, collision {}, stuck {}, RH {} LH {}", a.flag("reached_goal"), a.number("time_to_goal"), a.flag("collision"), a.flag("stuck"), count(a, "rh_violations"), count(a, "lh_violations"));
        assert!(a.flag("reached_goal"), "run {run}: goal not reached");
        assert!(a.number("time_to_goal").is_some_and(|t| t < 120.0), "run {run}: goal reached late (followed the rowing boat)");
        assert!(!a.flag("collision") && !a.flag("stuck"), "run {run}: collision or stuck");
        assert_eq!(count(a, "rh_violations"), 0, "run {run}: a right-handed pass");
        // The motorboat from port does not give way; the ego (stand-on) ends up passing astern
        // of it and keeps the comfort distance (0.13 m from its ellipse without it).
        let clearance = a.values.get("mean_min_clearance_vessels").and_then(|v| v.as_f64()).unwrap();
        eprintln!("run {run}: smallest clearance {clearance:.2} m");
        assert!(clearance > 0.5, "run {run}: passed {clearance:.2} m from a vessel's ellipse");
    }
}

/// `row_priority_cruise_from_port`: the ego gives way to a 22 m cruise crossing from port. It
/// used to run on at cruise speed, stop dead 10 m before the cruise's track and wait 35 s,
/// turning on the spot (a stuck run, every run). Now it slows down early, keeps way on and
/// still passes astern of the cruise.
#[test]
fn giving_way_to_a_priority_cruise_from_port_slows_early_and_passes_astern_without_stopping() {
    let s = scenario("scenarios/right_of_way/row_priority_cruise_from_port.toml");
    let reg = registry();
    for run in [0, 2] {
        let (r, agents) = run_one(&s, "ra-mpcc", run, 1, &reg, &NormZones::default(), ComputeModel::default()).unwrap();
        let a = &agents[0];
        assert!(a.flag("reached_goal") && !a.flag("collision"), "run {run}: goal {} collision {}", a.flag("reached_goal"), a.flag("collision"));
        assert!(!a.flag("stuck"), "run {run}: stuck (less than 1 m of progress in 20 s)");
        // Passing order: when the ego's centre crosses the cruise's track (x = 48), the cruise's
        // stern (11 m behind its centre) is already south of the ego's path (y = 50).
        let cross = r.samples.iter().find(|s| s.vessels[0].is_some_and(|e| e[0] >= 48.0)).unwrap();
        let cruise = cross.vessels[1].unwrap();
        eprintln!("run {run}: ego crosses x = 48 at t = {:.1} s, cruise centre at y = {:.1}", cross.t, cruise[1]);
        assert!(cruise[1] + 11.0 < 50.0, "run {run}: crossed ahead of or alongside the cruise (its centre at y = {:.1})", cruise[1]);
        // No spinning while giving way: the heading stays within 30 deg of the path (east).
        let worst = r.samples.iter().filter_map(|s| s.vessels[0]).map(|e| canal_planner::geometry::wrap_angle(e[2]).abs()).fold(0.0, f64::max);
        assert!(worst < 30f64.to_radians(), "run {run}: heading {:.0} deg off the path", worst.to_degrees());
    }
}

fn vessel(x: f64, y: f64, heading: f64, speed: f64, length: f64, width: f64, kind: VesselKind) -> ObservedVessel {
    ObservedVessel { id: 1, x, y, heading, vx: speed * heading.cos(), vy: speed * heading.sin(), length, width, kind }
}

#[test]
fn a_priority_vessel_left_astern_is_past_and_clear_and_its_band_never_reaches_astern() {
    let ego = Kinematics { x: 0.0, y: 0.0, heading: 0.0, vx: 1.2, vy: 0.0 };
    let rowing = |x: f64| vessel(x, 0.0, 0.0, 0.6, 4.0, 1.2, VesselKind::MusclePowered);
    // Overtaken and 30 m astern, the range opening: past and clear.
    assert!(past_and_clear(&ego, &rowing(-30.0)));
    // Just overtaken (5 m astern, inside the close-quarters distance 8.35 m): not yet.
    assert!(!past_and_clear(&ego, &rowing(-5.0)));
    // Still ahead (being overtaken, closing): not past.
    assert!(!past_and_clear(&ego, &rowing(20.0)));
    // A slow ego that the rowing boat catches up with: not past.
    let slow = Kinematics { vx: 0.3, ..ego };
    assert!(!past_and_clear(&slow, &rowing(-30.0)));
    // J_RoW applies ahead of and alongside the vessel's stern (a = 4 / sqrt 2 = 2.83 m), not astern.
    let a = 4.0 / std::f64::consts::SQRT_2;
    assert!(row_applies(30.0, 0.0, 0.0, 0.0, 0.0, a));
    assert!(row_applies(-2.0, 2.5, 0.0, 0.0, 0.0, a));
    assert!(!row_applies(-3.0, 0.0, 0.0, 0.0, 0.0, a));
    assert!(!row_applies(0.0, -15.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2, a));
}

#[test]
fn give_way_speed_reaches_the_lane_edge_as_the_stern_clears_the_path() {
    let path = ReferencePath::from_waypoints(&[[0.0, 0.0], [100.0, 0.0]]).unwrap();
    let map = canal_planner::map::OccupancyGrid::from_fn(400, 200, 0.5, [-50.0, -50.0, 0.0], |_, _| false).unwrap();
    let input = LaneInput { path: &path, map: &map, theta: 10.0, speed: 1.2, delta: 0.2 };
    // A 22 m cruise 40 m to port of the path at x = 40, heading south at 1.2 m/s.
    let cruise = vessel(40.0, 40.0, -std::f64::consts::FRAC_PI_2, 1.2, 22.0, 4.5, VesselKind::Commercial);
    let d_c = 2.0;
    let g = give_way_speed(&input, &cruise, d_c).unwrap();
    let (a, b) = cruise.ellipse_axes();
    let r = canal_planner::vessel::R_DISC;
    let until = (40.0 + a + r + d_c + canal_planner::vessel::LENGTH) / 1.2;
    assert!((g.until - until).abs() < 1e-6, "{} vs {until}", g.until);
    let edge = 40.0 - (b + r + d_c + 0.5 * canal_planner::vessel::LENGTH) - 10.0;
    assert!((g.speed - edge / until).abs() < 1e-6);
    assert!(g.speed > 0.1 && g.speed < 1.2);
    // Far enough away that the ego at 1.2 m/s arrives after the stern has cleared: no slowing.
    assert!(give_way_speed(&LaneInput { theta: -200.0, ..input }, &cruise, d_c).is_none());
    // Already across the path and clear: none.
    let past = vessel(40.0, -30.0, -std::f64::consts::FRAC_PI_2, 1.2, 22.0, 4.5, VesselKind::Commercial);
    assert!(give_way_speed(&input, &past, d_c).is_none());
    // Crossing the path behind the ego: none.
    assert!(give_way_speed(&LaneInput { theta: 60.0, ..input }, &cruise, d_c).is_none());
}
