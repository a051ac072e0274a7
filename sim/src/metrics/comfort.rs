//! Comfort-distance shortfall and port turns in head-on encounters: the seamanship figures of
//! the tuning objective (issue 15.3, `crate::tuning`). One [`Metric`] type, [`ComfortShortfall`]
//! (key `comfort_shortfall`); it is not one of the standard evaluation metrics, the tuning
//! adds it to its metric set.
//!
//! Per encounter ([`super::EncounterWindow`], the one definition of an encounter and its
//! closest point of approach, CPA, shared with [`super::encounter`]):
//! - **D_c**: the comfort passing distance the planner asks for,
//!   `canal_planner::mpcc::ComfortDistance::distance` with the planner's default model and
//!   hard margin delta (clamp(0.45 + 0.05 L + 0.4 |v_rel|, delta, 2) m), for the other
//!   vessel's length L and the relative speed over ground at the CPA;
//! - **shortfall**: max(0, D_c - clearance at the CPA) [m] (the footprint-to-ellipse clearance
//!   of the window's CPA);
//! - **port turn** (head-on encounters only, typed by [`super::encounter::encounter_type`] as
//!   the per-encounter metrics type them): the largest heading to port of the path tangent at
//!   the ego's progress, from the window's start to the CPA, at least 0 [deg]. Turning to
//!   port in a head-on meeting is what the rules forbid (both alter to starboard).
//!
//! Per agent: `{"comfort_shortfall_m": sum over its encounters, "head_on_port_turn_deg": the
//! largest port turn over its head-on encounters (0 without any), "encounters": count}`; the
//! summary over a method's agents sums the shortfalls and takes the largest port turn.

use serde_json::{json, Value};

use canal_planner::geometry::wrap_angle;
use canal_planner::mpcc::PlannerSettings;
use canal_planner::path::ReferencePath;

use super::encounter::encounter_type;
use super::metric::{AgentRun, Metric};

/// Key of [`ComfortShortfall`].
pub const COMFORT_SHORTFALL_KEY: &str = "comfort_shortfall";

/// See the module docs.
pub struct ComfortShortfall;

impl Metric for ComfortShortfall {
    fn key(&self) -> &str {
        COMFORT_SHORTFALL_KEY
    }
    fn description(&self) -> &str {
        "comfort-distance shortfall: per encounter max(0, D_c - clearance at the closest point of approach) with the planner's comfort distance D_c (other vessel's length, relative speed at the CPA), summed over the encounters [m]; and the largest heading to port of the path tangent before the CPA in head-on encounters [deg]; see sim/src/metrics/comfort.rs"
    }
    fn agent_value(&self, run: &AgentRun<'_>) -> Value {
        let settings = PlannerSettings::default();
        let (comfort, delta) = (settings.seamanship.comfort, settings.delta);
        let rec = run.record;
        let pose = |i: usize, id: usize| rec.samples.get(i).and_then(|s| s.vessels.get(id).copied().flatten());
        let path = ReferencePath::from_waypoints(&run.info().waypoints).ok();
        // Progress per sample index (the progress list has one entry per sample where the ego
        // is present, in order).
        let mut progress = run.progress().iter();
        let theta: Vec<Option<f64>> = rec.samples.iter().map(|s| s.vessels.get(run.vessel).copied().flatten().and_then(|_| progress.next().map(|p| p.1))).collect();
        let (mut shortfall, mut port, mut n) = (0.0f64, 0.0f64, 0usize);
        for w in run.encounters() {
            let (Some(e), Some(o), Some(info)) = (pose(w.cpa, run.vessel), pose(w.cpa, w.other), rec.vessels.get(w.other)) else { continue };
            n += 1;
            let d_c = comfort.distance(info.length, (o[3] - e[3]).hypot(o[4] - e[4]), delta);
            shortfall += (d_c - w.cpa_clearance).max(0.0);
            let head_on = (w.start..=w.cpa).find_map(|i| encounter_type(pose(i, run.vessel)?, pose(i, w.other)?)) == Some("head_on");
            if let (true, Some(path)) = (head_on, path.as_ref()) {
                for i in w.start..=w.cpa {
                    let (Some(p), Some(Some(th))) = (pose(i, run.vessel), theta.get(i)) else { continue };
                    let tan = path.tangent(*th);
                    port = port.max(wrap_angle(p[2] - tan[1].atan2(tan[0])).to_degrees());
                }
            }
        }
        json!({ "comfort_shortfall_m": shortfall, "head_on_port_turn_deg": port, "encounters": n })
    }
    fn aggregate(&self, values: &[&Value]) -> Option<Value> {
        let f = |k: &str| -> Vec<f64> { values.iter().filter_map(|v| v[k].as_f64()).collect() };
        Some(json!({
            "comfort_shortfall_m": f("comfort_shortfall_m").iter().sum::<f64>(),
            "head_on_port_turn_deg": f("head_on_port_turn_deg").iter().copied().fold(0.0, f64::max),
            "encounters": values.iter().filter_map(|v| v["encounters"].as_u64()).sum::<u64>(),
        }))
    }
}
