//! Generated canal maps modelled on Amsterdam canals, as occupancy grids.
//!
//! Each geometry is a set of water polygons (their union is navigable) and obstacle polygons
//! on the water (moored boats, house boats, jetties) in world coordinates [m], rasterised at the
//! cell centres. The map origin (lower-left corner) is (0, 0); x east, y north.
//!
//! | name | size | resolution | modelled on |
//! |------|------|------------|-------------|
//! | `straight_canal` | 120 x 31 m | 0.1 m | a straight canal 25 m quay to quay (y = 3..28) with moored boats along both quays narrowing it to about 18.5 m |
//! | `herengracht_junction` | 140 x 70 m | 0.2 m | a three-way junction: a 25 m main canal along x (y = 42..67) and a 24 m side canal to the south (x = 58..82) |
//! | `canal_crossing` | 100 x 100 m | 0.2 m | two 20 m canals crossing at right angles (y = 40..60 and x = 40..60) |
//!
//! Scale: the ego is the quarter-scale Roboat (0.9 m) with a 10 s horizon at about 1.2 m/s
//! (12 m of look-ahead), so the canals are real-size and the other boats are real boats.
//!
//! Maps are generated deterministically on demand and cached in memory ([`builtin_map`]);
//! [`generate_maps`] writes them as ROS map_server YAML + PGM for other tools.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use thiserror::Error;

use canal_planner::map::OccupancyGrid;

/// A simple polygon [[x, y], ...] (closed implicitly).
pub type Polygon = Vec<[f64; 2]>;

/// Axis-aligned rectangle as a polygon.
pub fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Polygon {
    vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
}

/// Even-odd point in polygon test.
pub fn point_in_polygon(p: [f64; 2], poly: &[[f64; 2]]) -> bool {
    let mut inside = false;
    let n = poly.len();
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (a, b) = (poly[i], poly[j]);
        if (a[1] > p[1]) != (b[1] > p[1]) && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0] {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// A canal geometry as polygons.
#[derive(Debug, Clone, PartialEq)]
pub struct CanalGeometry {
    /// Map name.
    pub name: &'static str,
    /// Extent along x [m].
    pub width: f64,
    /// Extent along y [m].
    pub height: f64,
    /// Cell size [m].
    pub resolution: f64,
    /// Water polygons (union = navigable water).
    pub water: Vec<Polygon>,
    /// Obstacles on the water (moored boats etc.).
    pub obstacles: Vec<Polygon>,
}

impl CanalGeometry {
    /// Whether world point (x, y) is occupied (land, quay or obstacle).
    pub fn occupied(&self, x: f64, y: f64) -> bool {
        let p = [x, y];
        !self.water.iter().any(|w| point_in_polygon(p, w)) || self.obstacles.iter().any(|o| point_in_polygon(p, o))
    }

    /// Rasterise into an occupancy grid (cell centres tested).
    pub fn to_grid(&self) -> Result<OccupancyGrid, CanalMapError> {
        let nx = (self.width / self.resolution).round() as usize;
        let ny = (self.height / self.resolution).round() as usize;
        OccupancyGrid::from_fn(nx, ny, self.resolution, [0.0, 0.0, 0.0], |x, y| self.occupied(x, y))
            .map_err(|e| CanalMapError::Build { name: self.name.to_string(), message: e.to_string() })
    }
}

/// Names of the built-in maps.
pub const BUILTIN_MAPS: [&str; 3] = ["straight_canal", "herengracht_junction", "canal_crossing"];

/// Straight canal, 25 m quay to quay, with moored boats (house boats 4 m wide, motorboats
/// 2.5 m wide) along both quays.
pub fn straight_canal() -> CanalGeometry {
    CanalGeometry {
        name: "straight_canal",
        width: 120.0,
        height: 31.0,
        resolution: 0.1,
        water: vec![rect(-1.0, 3.0, 121.0, 28.0)],
        obstacles: vec![
            // North quay: two house boats.
            rect(8.0, 24.0, 30.0, 28.5),
            rect(72.0, 24.5, 92.0, 28.5),
            // South quay: moored motorboats.
            rect(38.0, 2.5, 45.0, 5.5),
            rect(50.0, 2.5, 58.0, 5.3),
            rect(100.0, 2.5, 108.0, 5.5),
        ],
    }
}

/// Three-way junction like the Herengracht one: main canal along x, side canal to the south.
pub fn herengracht_junction() -> CanalGeometry {
    CanalGeometry {
        name: "herengracht_junction",
        width: 140.0,
        height: 70.0,
        resolution: 0.2,
        water: vec![rect(-1.0, 42.0, 141.0, 67.0), rect(58.0, -1.0, 82.0, 43.0)],
        obstacles: vec![
            // Main canal, north quay.
            rect(10.0, 63.5, 32.0, 67.5),
            rect(95.0, 63.8, 118.0, 67.5),
            // Main canal, south quay (either side of the side canal).
            rect(20.0, 41.5, 34.0, 44.5),
            rect(100.0, 41.5, 112.0, 44.3),
            // Side canal, west quay.
            rect(57.5, 6.0, 60.5, 22.0),
        ],
    }
}

/// Two 20 m canals crossing at right angles.
pub fn canal_crossing() -> CanalGeometry {
    CanalGeometry {
        name: "canal_crossing",
        width: 100.0,
        height: 100.0,
        resolution: 0.2,
        water: vec![rect(-1.0, 40.0, 101.0, 60.0), rect(40.0, -1.0, 60.0, 101.0)],
        obstacles: vec![
            rect(5.0, 39.5, 20.0, 42.5),
            rect(75.0, 57.5, 95.0, 60.5),
            rect(57.5, 72.0, 60.5, 92.0),
            rect(39.5, 8.0, 42.5, 25.0),
        ],
    }
}

/// Geometry of a built-in map by name.
pub fn builtin_geometry(name: &str) -> Option<CanalGeometry> {
    match name {
        "straight_canal" => Some(straight_canal()),
        "herengracht_junction" => Some(herengracht_junction()),
        "canal_crossing" => Some(canal_crossing()),
        _ => None,
    }
}

/// Map generation / lookup failures.
#[derive(Debug, Error)]
pub enum CanalMapError {
    /// Unknown built-in map name.
    #[error("unknown built-in map `{name}` (available: {})", BUILTIN_MAPS.join(", "))]
    Unknown {
        /// The name asked for.
        name: String,
    },
    /// Rasterising a geometry failed.
    #[error("cannot build map `{name}`: {message}")]
    Build {
        /// Map name.
        name: String,
        /// Why.
        message: String,
    },
    /// A file to be written exists already and overwriting was not asked for.
    #[error("refusing to overwrite {} (ask for overwriting, e.g. `maps --force`, to replace them)", paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))]
    Exists {
        /// The files that exist.
        paths: Vec<PathBuf>,
    },
    /// Writing a map failed.
    #[error("cannot write map `{name}` to {path}: {message}")]
    Write {
        /// Map name.
        name: String,
        /// Target path.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

fn cache() -> &'static Mutex<HashMap<String, Arc<OccupancyGrid>>> {
    static CACHE: OnceLock<Mutex<HashMap<String, Arc<OccupancyGrid>>>> = OnceLock::new();
    CACHE.get_or_init(|| Mutex::new(HashMap::new()))
}

/// A built-in map, generated on first use and cached for the process.
pub fn builtin_map(name: &str) -> Result<Arc<OccupancyGrid>, CanalMapError> {
    if let Some(m) = cache().lock().ok().and_then(|c| c.get(name).cloned()) {
        return Ok(m);
    }
    let geometry = builtin_geometry(name).ok_or_else(|| CanalMapError::Unknown { name: name.to_string() })?;
    let grid = Arc::new(geometry.to_grid()?);
    if let Ok(mut c) = cache().lock() {
        c.entry(name.to_string()).or_insert_with(|| grid.clone());
    }
    Ok(grid)
}

/// Write every built-in map to `out_dir` as `<name>.yaml` + `<name>.pgm` (ROS map_server
/// format). Returns the YAML paths. Unless `overwrite`, nothing is written when any of these
/// files exists ([`CanalMapError::Exists`] lists them); other files in `out_dir` are never
/// touched.
pub fn generate_maps(out_dir: &Path, overwrite: bool) -> Result<Vec<PathBuf>, CanalMapError> {
    if !overwrite {
        let existing: Vec<PathBuf> = BUILTIN_MAPS
            .iter()
            .flat_map(|name| [out_dir.join(format!("{name}.yaml")), out_dir.join(format!("{name}.pgm"))])
            .filter(|p| p.symlink_metadata().is_ok())
            .collect();
        if !existing.is_empty() {
            return Err(CanalMapError::Exists { paths: existing });
        }
    }
    std::fs::create_dir_all(out_dir).map_err(|e| CanalMapError::Write {
        name: "*".into(),
        path: out_dir.to_path_buf(),
        message: e.to_string(),
    })?;
    let mut out = Vec::new();
    for name in BUILTIN_MAPS {
        let grid = builtin_map(name)?;
        let path = out_dir.join(format!("{name}.yaml"));
        grid.save(&path).map_err(|e| CanalMapError::Write { name: name.into(), path: path.clone(), message: e.to_string() })?;
        out.push(path);
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// Scenario suites built on these maps.

use crate::traffic::{generate_human_like, HumanLikeParams};

/// A recorded other vessel of a generated scenario.
struct TrafficSpec {
    name: &'static str,
    kind: &'static str,
    length: f64,
    width: f64,
    params: HumanLikeParams,
}

/// A controlled other Roboat of a generated scenario.
struct RoboatSpec {
    name: &'static str,
    start: [f64; 4],
    waypoints: Vec<[f64; 2]>,
}

struct SuiteScenario {
    file: &'static str,
    name: &'static str,
    encounter: &'static str,
    description: &'static str,
    map: &'static str,
    duration: f64,
    ego_start: [f64; 4],
    ego_waypoints: Vec<[f64; 2]>,
    traffic: Vec<TrafficSpec>,
    roboats: Vec<RoboatSpec>,
    variation: [f64; 3],
}

fn fmt_pts(p: &[[f64; 2]]) -> String {
    let v: Vec<String> = p.iter().map(|q| format!("[{:.2}, {:.2}]", q[0], q[1])).collect();
    format!("[{}]", v.join(", "))
}

fn human(route: Vec<[f64; 2]>, speed: f64, starboard_offset: f64, start_time: f64, seed: u64) -> HumanLikeParams {
    let mut p = HumanLikeParams::new(route, speed);
    p.starboard_offset = starboard_offset;
    p.start_time = start_time;
    p.seed = seed;
    p.speed_std = 0.1 * speed;
    p
}

fn render_scenario(s: &SuiteScenario) -> Result<String, crate::traffic::TrackError> {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(o, "# Generated by `ra_mpcc::canal_maps::write_scenario_suites` (do not edit by hand; regenerate).");
    let _ = writeln!(o, "name = \"{}\"", s.name);
    let _ = writeln!(o, "encounter = \"{}\"", s.encounter);
    let _ = writeln!(o, "description = \"{}\"", s.description);
    let _ = writeln!(o, "map = \"builtin:{}\"", s.map);
    let _ = writeln!(o, "duration = {:.1}", s.duration);
    let _ = writeln!(o, "goal_tolerance = 1.5\n");
    let _ = writeln!(o, "[ego]");
    let e = s.ego_start;
    let _ = writeln!(o, "start = {{ x = {:.2}, y = {:.2}, heading = {:.4}, speed = {:.2} }}", e[0], e[1], e[2], e[3]);
    let _ = writeln!(o, "waypoints = {}", fmt_pts(&s.ego_waypoints));
    let _ = writeln!(o, "reference_speed = 1.2");
    let _ = writeln!(o, "method = \"ra-mpcc\"\n");
    for t in &s.traffic {
        let track = generate_human_like(&t.params)?;
        let p = &t.params;
        let _ = writeln!(o, "[[vessels]]");
        let _ = writeln!(o, "name = \"{}\"", t.name);
        let _ = writeln!(o, "kind = \"{}\"", t.kind);
        let _ = writeln!(o, "length = {:.1}", t.length);
        let _ = writeln!(o, "width = {:.1}", t.width);
        let _ = writeln!(
            o,
            "# Human-like track from the generator: route {}, speed {:.2} m/s (std {:.2}), {:.1} m to its starboard, weave {:.1} m / {:.0} s, seed {}.",
            fmt_pts(&p.route),
            p.speed,
            p.speed_std,
            p.starboard_offset,
            p.weave_amplitude,
            p.weave_period,
            p.seed
        );
        let _ = writeln!(o, "[vessels.recorded]");
        let _ = writeln!(o, "interpolation = \"cubic\"");
        let _ = writeln!(o, "points = [  # [t, x, y, heading]");
        for q in track.points() {
            let _ = writeln!(o, "  [{:.1}, {:.3}, {:.3}, {:.4}],", q.t, q.x, q.y, q.heading);
        }
        let _ = writeln!(o, "]\n");
    }
    for r in &s.roboats {
        let _ = writeln!(o, "[[vessels]]");
        let _ = writeln!(o, "name = \"{}\"", r.name);
        let _ = writeln!(o, "[vessels.controlled]");
        let st = r.start;
        let _ = writeln!(o, "start = {{ x = {:.2}, y = {:.2}, heading = {:.4}, speed = {:.2} }}", st[0], st[1], st[2], st[3]);
        let _ = writeln!(o, "waypoints = {}", fmt_pts(&r.waypoints));
        let _ = writeln!(o, "reference_speed = 1.2");
        let _ = writeln!(o, "method = \"same\"\n");
    }
    let _ = writeln!(o, "[variation]");
    let _ = writeln!(o, "start_time_shift = {:.1}", s.variation[0]);
    let _ = writeln!(o, "position_shift = {:.1}", s.variation[1]);
    let _ = writeln!(o, "speed_scale = {:.2}", s.variation[2]);
    Ok(o)
}

fn paper_suite() -> Vec<SuiteScenario> {
    use std::f64::consts::{FRAC_PI_2, PI};
    let straight_ego = || (([5.0, 15.5, 0.0, 1.0]), vec![[5.0, 15.5], [60.0, 15.5], [115.0, 15.5]]);
    let cross_ego = || (([3.0, 50.0, 0.0, 1.0]), vec![[3.0, 50.0], [50.0, 50.0], [97.0, 50.0]]);
    let pv = [3.0, 1.0, 0.1];
    let mut v = Vec::new();
    let (s, w) = straight_ego();
    v.push(SuiteScenario {
        file: "head_on_motorboat.toml",
        name: "head_on_motorboat",
        encounter: "head_on",
        description: "Straight canal: a 6.5 m motorboat comes head-on, drifting 0.8 m to its port of the centre line the ego's path follows (towards the ego's starboard side, so the symmetric evasion is the wrong one).",
        map: "straight_canal",
        duration: 140.0,
        ego_start: s,
        ego_waypoints: w,
        traffic: vec![TrafficSpec { name: "motorboat", kind: "motorboat", length: 6.5, width: 2.3, params: human(vec![[119.0, 15.5], [0.0, 15.5]], 1.5, -0.8, 0.0, 11) }],
        roboats: vec![],
        variation: pv,
    });
    let (s, w) = straight_ego();
    v.push(SuiteScenario {
        file: "head_on_canal_cruise.toml",
        name: "head_on_canal_cruise",
        encounter: "head_on",
        description: "Straight canal: a 22 m canal cruise (priority vessel) comes head-on, 0.5 m to its port of the centre line.",
        map: "straight_canal",
        duration: 140.0,
        ego_start: s,
        ego_waypoints: w,
        traffic: vec![TrafficSpec { name: "canal_cruise", kind: "commercial", length: 22.0, width: 4.5, params: human(vec![[130.0, 15.5], [-10.0, 15.5]], 1.2, -0.5, 0.0, 12) }],
        roboats: vec![],
        variation: pv,
    });
    let (s, w) = straight_ego();
    v.push(SuiteScenario {
        file: "overtaking_rowing_boat.toml",
        name: "overtaking_rowing_boat",
        encounter: "overtaking",
        description: "Straight canal: the ego catches up with a 4 m rowing boat ahead on its path.",
        map: "straight_canal",
        duration: 140.0,
        ego_start: s,
        ego_waypoints: w,
        traffic: vec![TrafficSpec { name: "rowing_boat", kind: "muscle_powered", length: 4.0, width: 1.2, params: human(vec![[20.0, 15.5], [125.0, 15.5]], 0.35, 0.5, 0.0, 13) }],
        roboats: vec![],
        variation: pv,
    });
    let (s, w) = straight_ego();
    v.push(SuiteScenario {
        file: "overtaking_motorboat.toml",
        name: "overtaking_motorboat",
        encounter: "overtaking",
        description: "Straight canal: the ego catches up with a slow 5 m motorboat ahead, slightly to port of its path.",
        map: "straight_canal",
        duration: 140.0,
        ego_start: s,
        ego_waypoints: w,
        traffic: vec![TrafficSpec { name: "slow_motorboat", kind: "motorboat", length: 5.0, width: 2.0, params: human(vec![[24.0, 15.5], [125.0, 15.5]], 0.35, -0.5, 0.0, 14) }],
        roboats: vec![],
        variation: pv,
    });
    let (s, w) = cross_ego();
    v.push(SuiteScenario {
        file: "crossing_starboard_motorboat.toml",
        name: "crossing_starboard_motorboat",
        encounter: "crossing_starboard",
        description: "Canal crossing: a 6 m motorboat comes from the ego's starboard (northbound) and reaches the crossing about 5 s after the ego would (the ego must give way).",
        map: "canal_crossing",
        duration: 120.0,
        ego_start: s,
        ego_waypoints: w,
        traffic: vec![TrafficSpec { name: "motorboat", kind: "motorboat", length: 6.0, width: 2.2, params: human(vec![[50.0, 1.0], [50.0, 99.0]], 1.4, 2.0, 10.0, 15) }],
        roboats: vec![],
        variation: pv,
    });
    let (s, w) = cross_ego();
    v.push(SuiteScenario {
        file: "crossing_starboard_fast_motorboat.toml",
        name: "crossing_starboard_fast_motorboat",
        encounter: "crossing_starboard",
        description: "Canal crossing: a faster 7 m motorboat from the ego's starboard reaches the crossing a few seconds after the ego would (the ego must give way).",
        map: "canal_crossing",
        duration: 120.0,
        ego_start: s,
        ego_waypoints: w,
        traffic: vec![TrafficSpec { name: "fast_motorboat", kind: "motorboat", length: 7.0, width: 2.5, params: human(vec![[50.0, 1.0], [50.0, 99.0]], 1.8, 2.5, 16.0, 16) }],
        roboats: vec![],
        variation: pv,
    });
    let (s, w) = cross_ego();
    v.push(SuiteScenario {
        file: "crossing_port_motorboat.toml",
        name: "crossing_port_motorboat",
        encounter: "crossing_port",
        description: "Canal crossing: a 6 m motorboat comes from the ego's port (southbound) and reaches the crossing at about the same time.",
        map: "canal_crossing",
        duration: 120.0,
        ego_start: s,
        ego_waypoints: w,
        traffic: vec![TrafficSpec { name: "motorboat", kind: "motorboat", length: 6.0, width: 2.2, params: human(vec![[50.0, 99.0], [50.0, 1.0]], 1.4, 2.0, 5.0, 17) }],
        roboats: vec![],
        variation: pv,
    });
    let (s, w) = cross_ego();
    v.push(SuiteScenario {
        file: "crossing_port_fast_motorboat.toml",
        name: "crossing_port_fast_motorboat",
        encounter: "crossing_port",
        description: "Canal crossing: a faster 6.5 m motorboat from the ego's port arrives slightly before the ego.",
        map: "canal_crossing",
        duration: 120.0,
        ego_start: s,
        ego_waypoints: w,
        traffic: vec![TrafficSpec { name: "fast_motorboat", kind: "motorboat", length: 6.5, width: 2.3, params: human(vec![[50.0, 99.0], [50.0, 1.0]], 1.7, 2.5, 8.0, 18) }],
        roboats: vec![],
        variation: pv,
    });
    let _ = (FRAC_PI_2, PI);
    v
}

fn multi_suite() -> Vec<SuiteScenario> {
    use std::f64::consts::{FRAC_PI_2, PI};
    let mv = [0.0, 0.5, 0.05];
    vec![
        SuiteScenario {
            file: "two_roboats_head_on.toml",
            name: "two_roboats_head_on",
            encounter: "head_on",
            description: "Straight canal: two Roboats running the same planner meet head-on on the same centre-line path (fig. 10 left).",
            map: "straight_canal",
            duration: 140.0,
            ego_start: [5.0, 15.5, 0.0, 1.0],
            ego_waypoints: vec![[5.0, 15.5], [60.0, 15.5], [115.0, 15.5]],
            traffic: vec![],
            roboats: vec![RoboatSpec { name: "roboat_b", start: [115.0, 15.5, PI, 1.0], waypoints: vec![[115.0, 15.5], [60.0, 15.5], [5.0, 15.5]] }],
            variation: mv,
        },
        SuiteScenario {
            file: "two_roboats_crossing.toml",
            name: "two_roboats_crossing",
            encounter: "crossing_starboard",
            description: "Canal crossing: two Roboats running the same planner reach the crossing together; B comes from the ego's starboard (fig. 10 right).",
            map: "canal_crossing",
            duration: 120.0,
            ego_start: [3.0, 50.0, 0.0, 1.0],
            ego_waypoints: vec![[3.0, 50.0], [50.0, 50.0], [97.0, 50.0]],
            traffic: vec![],
            roboats: vec![RoboatSpec { name: "roboat_b", start: [50.0, 3.0, FRAC_PI_2, 1.0], waypoints: vec![[50.0, 3.0], [50.0, 50.0], [50.0, 97.0]] }],
            variation: mv,
        },
        SuiteScenario {
            file: "four_roboats_junction.toml",
            name: "four_roboats_junction",
            encounter: "multi",
            description: "Herengracht-like three-way junction: four Roboats running the same planner meet at the junction (from west, east, south, and east turning south).",
            map: "herengracht_junction",
            duration: 150.0,
            ego_start: [5.0, 54.5, 0.0, 1.0],
            ego_waypoints: vec![[5.0, 54.5], [70.0, 54.5], [135.0, 54.5]],
            traffic: vec![],
            roboats: vec![
                RoboatSpec { name: "roboat_east", start: [135.0, 54.5, PI, 1.0], waypoints: vec![[135.0, 54.5], [70.0, 54.5], [5.0, 54.5]] },
                RoboatSpec { name: "roboat_south", start: [70.0, 3.0, FRAC_PI_2, 1.0], waypoints: vec![[70.0, 3.0], [70.0, 40.0], [64.0, 51.0], [50.0, 54.5], [5.0, 54.5]] },
                RoboatSpec { name: "roboat_east_to_south", start: [125.0, 57.0, PI, 1.0], waypoints: vec![[125.0, 57.0], [85.0, 57.0], [73.0, 50.0], [70.0, 40.0], [70.0, 3.0]] },
            ],
            variation: mv,
        },
    ]
}

/// Write the paper suite (`<dir>/paper/*.toml`, eight scenarios: two each of head-on,
/// overtaking, crossing from starboard and crossing from port, with human-like tracks stored
/// in the files) and the multi-vessel suite (`<dir>/multi/*.toml`). Deterministic.
pub fn write_scenario_suites(dir: &Path) -> Result<Vec<PathBuf>, CanalMapError> {
    let mut out = Vec::new();
    for (sub, suite) in [("paper", paper_suite()), ("multi", multi_suite())] {
        let d = dir.join(sub);
        std::fs::create_dir_all(&d).map_err(|e| CanalMapError::Write { name: sub.into(), path: d.clone(), message: e.to_string() })?;
        for s in &suite {
            let text = render_scenario(s).map_err(|e| CanalMapError::Write { name: s.name.into(), path: d.clone(), message: e.to_string() })?;
            let path = d.join(s.file);
            std::fs::write(&path, text).map_err(|e| CanalMapError::Write { name: s.name.into(), path: path.clone(), message: e.to_string() })?;
            out.push(path);
        }
    }
    Ok(out)
}

/// The text [`write_scenario_suites`] writes for `<suite>/<file>` (for up-to-date checks).
pub fn scenario_suite_text(suite: &str, file: &str) -> Option<String> {
    let scenarios = match suite {
        "paper" => paper_suite(),
        "multi" => multi_suite(),
        _ => return None,
    };
    scenarios.iter().find(|s| s.file == file).and_then(|s| render_scenario(s).ok())
}
