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
pub const BUILTIN_MAPS: [&str; 4] = ["straight_canal", "herengracht_junction", "canal_crossing", "narrow_canal"];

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

/// A narrow canal, 10 m quay to quay (y = 2..12), with a moored boat on either quay that
/// narrows it to 7.5 m over 10 m each: too narrow to wait beside the other vessel's track
/// (like the smaller Amsterdam canals, e.g. the Groenburgwal).
pub fn narrow_canal() -> CanalGeometry {
    CanalGeometry {
        name: "narrow_canal",
        width: 120.0,
        height: 14.0,
        resolution: 0.1,
        water: vec![rect(-1.0, 2.0, 121.0, 12.0)],
        obstacles: vec![rect(30.0, 1.5, 40.0, 3.5), rect(80.0, 10.8, 90.0, 12.5)],
    }
}

/// Open water: 200 x 120 m free of obstacles, bounded by a 2 m bank on every side (the map's
/// edge). Not a built-in: the open-water suite stores it as a ROS map
/// (`scenarios/open_water/open_water.yaml` + `.pgm`) written by [`write_scenario_suites`].
pub fn open_water() -> CanalGeometry {
    CanalGeometry { name: "open_water", width: 200.0, height: 120.0, resolution: 0.5, water: vec![rect(2.0, 2.0, 198.0, 118.0)], obstacles: vec![] }
}

/// The tuning canal: 140 x 20 m, 16 m quay to quay (y = 2..18, centre line y = 10) with moored
/// boats on both quays (a 3 m wide house boat narrowing the north side to 13 m over 20 m, two
/// moored motorboats on the south quay). A width between the 25 m straight canal and the 10 m
/// narrow canal of the test suites, used by no test scenario. Not a built-in: the tuning suite
/// stores it as a ROS map (`scenarios/tuning/tuning_canal.yaml` + `.pgm`).
pub fn tuning_canal() -> CanalGeometry {
    CanalGeometry {
        name: "tuning_canal",
        width: 140.0,
        height: 20.0,
        resolution: 0.1,
        water: vec![rect(-1.0, 2.0, 141.0, 18.0)],
        obstacles: vec![rect(55.0, 15.0, 75.0, 18.5), rect(20.0, 1.5, 27.0, 4.0), rect(100.0, 1.5, 108.0, 4.0)],
    }
}

/// The tuning open water: 160 x 100 m free of obstacles, bounded by a 2 m bank on every side
/// (a basin of another size than the open-water test suite's 200 x 120 m). Not a built-in: the
/// tuning suite stores it as a ROS map (`scenarios/tuning/tuning_open_water.yaml` + `.pgm`).
pub fn tuning_open_water() -> CanalGeometry {
    CanalGeometry { name: "tuning_open_water", width: 160.0, height: 100.0, resolution: 0.5, water: vec![rect(2.0, 2.0, 158.0, 98.0)], obstacles: vec![] }
}

/// Geometry of a built-in map by name.
pub fn builtin_geometry(name: &str) -> Option<CanalGeometry> {
    match name {
        "narrow_canal" => Some(narrow_canal()),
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

use crate::scenario::{SuiteManifest, SuiteRole, SUITE_MANIFEST};
use crate::simulator::{Disturbances, MeasurementNoise, WindDisturbance};
use crate::traffic::{generate_human_like, HumanLikeParams, Track};
use canal_planner::geometry::wrap_angle;

/// A straight line about which a mirrored scenario reflects the other vessels' tracks: the
/// centre line of the other vessel's canal (through `point`, direction `angle` [rad]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MirrorLine {
    /// A point on the line [m].
    pub point: [f64; 2],
    /// Direction of the line [rad], CCW from east.
    pub angle: f64,
}

impl MirrorLine {
    /// The line along the first leg of a route.
    pub fn along(route: &[[f64; 2]]) -> Self {
        let (a, b) = (route[0], route[route.len().min(2) - 1]);
        MirrorLine { point: a, angle: (b[1] - a[1]).atan2(b[0] - a[0]) }
    }

    /// The mirror image of pose (x, y, heading): position reflected about the line, heading
    /// reflected (2 angle - heading, wrapped to (-pi, pi]).
    pub fn reflect(&self, x: f64, y: f64, heading: f64) -> (f64, f64, f64) {
        let (s2, c2) = (2.0 * self.angle).sin_cos();
        let (dx, dy) = (x - self.point[0], y - self.point[1]);
        (self.point[0] + c2 * dx + s2 * dy, self.point[1] + s2 * dx - c2 * dy, wrap_angle(2.0 * self.angle - heading))
    }
}

/// A recorded other vessel of a generated scenario.
#[derive(Clone)]
struct TrafficSpec {
    name: &'static str,
    kind: &'static str,
    length: f64,
    width: f64,
    params: HumanLikeParams,
    /// Store the generated track reflected about this line (a mirror image).
    mirror: Option<MirrorLine>,
}

/// A controlled other Roboat of a generated scenario.
#[derive(Clone)]
struct RoboatSpec {
    name: &'static str,
    start: [f64; 4],
    waypoints: Vec<[f64; 2]>,
}

#[derive(Clone)]
struct SuiteScenario {
    file: String,
    name: String,
    encounter: &'static str,
    description: String,
    /// The `map` value: `builtin:<name>` or a YAML path relative to the scenario file.
    map: String,
    duration: f64,
    ego_start: [f64; 4],
    ego_waypoints: Vec<[f64; 2]>,
    traffic: Vec<TrafficSpec>,
    roboats: Vec<RoboatSpec>,
    variation: [f64; 3],
    mirror_of: Option<String>,
    side: Option<&'static str>,
    disturbances: Option<Disturbances>,
}

impl SuiteScenario {
    /// A scenario on a built-in map with no mirror, side or disturbances.
    #[allow(clippy::too_many_arguments)]
    fn new(name: &str, encounter: &'static str, description: &str, map: &str, duration: f64, ego: ([f64; 4], Vec<[f64; 2]>), traffic: Vec<TrafficSpec>, variation: [f64; 3]) -> Self {
        SuiteScenario {
            file: format!("{name}.toml"),
            name: name.to_string(),
            encounter,
            description: description.to_string(),
            map: if map.ends_with(".yaml") { map.to_string() } else { format!("builtin:{map}") },
            duration,
            ego_start: ego.0,
            ego_waypoints: ego.1,
            traffic,
            roboats: vec![],
            variation,
            mirror_of: None,
            side: None,
            disturbances: None,
        }
    }

    /// The side of its canal's centre line the (first) other vessel is offset to, in its own
    /// frame: "starboard" (keeping right, as the rules ask), "port", or None on the line.
    fn offset_side(&self) -> Option<&'static str> {
        let off = self.traffic.first()?.params.starboard_offset;
        (off != 0.0).then_some(if off > 0.0 { "starboard" } else { "port" })
    }

    /// This scenario with its side recorded, and its mirror image `<name>_mirror`: every other
    /// vessel's track reflected about the centre line of its canal (its route's first leg), the
    /// ego unchanged. The mirror's run r meets the reflection of the base's run r (same seed,
    /// lateral shift negated: see `Scenario::instantiate`).
    fn with_mirror(mut self) -> [SuiteScenario; 2] {
        self.side = self.offset_side();
        let mut m = self.clone();
        m.name = format!("{}_mirror", self.name);
        m.file = format!("{}.toml", m.name);
        m.mirror_of = Some(self.name.clone());
        m.side = self.side.map(|s| if s == "port" { "starboard" } else { "port" });
        for t in &mut m.traffic {
            let line = MirrorLine::along(&t.params.route);
            t.mirror = Some(line);
        }
        let lines: Vec<String> = m.traffic.iter().filter_map(|t| t.mirror).map(|l| describe_line(&l)).collect();
        m.description = format!("Mirror image of `{}`: the other vessel's track reflected about the centre line of its canal ({}), so that its lateral offset lies on the other side.", self.name, lines.join(", "));
        [self, m]
    }
}

fn describe_line(l: &MirrorLine) -> String {
    let (s, c) = l.angle.sin_cos();
    if s.abs() < 1e-9 {
        format!("y = {:.1}", l.point[1])
    } else if c.abs() < 1e-9 {
        format!("x = {:.1}", l.point[0])
    } else {
        format!("through ({:.1}, {:.1}) at {:.1} deg", l.point[0], l.point[1], l.angle.to_degrees())
    }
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

fn traffic(name: &'static str, kind: &'static str, length: f64, width: f64, params: HumanLikeParams) -> TrafficSpec {
    TrafficSpec { name, kind, length, width, params, mirror: None }
}

/// The stored track of a traffic spec (the generator's, reflected for a mirror image).
fn stored_track(t: &TrafficSpec) -> Result<Vec<[f64; 4]>, crate::traffic::TrackError> {
    let track: Track = generate_human_like(&t.params)?;
    Ok(track
        .points()
        .iter()
        .map(|q| match &t.mirror {
            Some(l) => {
                let (x, y, h) = l.reflect(q.x, q.y, q.heading);
                [q.t, x, y, h]
            }
            None => [q.t, q.x, q.y, q.heading],
        })
        .collect())
}

fn render_scenario(s: &SuiteScenario) -> Result<String, crate::traffic::TrackError> {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(o, "# Generated by `ra_mpcc::canal_maps::write_scenario_suites` (do not edit by hand; regenerate).");
    let _ = writeln!(o, "name = \"{}\"", s.name);
    let _ = writeln!(o, "encounter = \"{}\"", s.encounter);
    let _ = writeln!(o, "description = \"{}\"", s.description);
    let _ = writeln!(o, "map = \"{}\"", s.map);
    let _ = writeln!(o, "duration = {:.1}", s.duration);
    let _ = writeln!(o, "goal_tolerance = 1.5");
    if let Some(m) = &s.mirror_of {
        let _ = writeln!(o, "mirror_of = \"{m}\"");
    }
    if let Some(side) = s.side {
        let _ = writeln!(o, "side = \"{side}\"");
    }
    let _ = writeln!(o);
    let _ = writeln!(o, "[ego]");
    let e = s.ego_start;
    let _ = writeln!(o, "start = {{ x = {:.2}, y = {:.2}, heading = {:.4}, speed = {:.2} }}", e[0], e[1], e[2], e[3]);
    let _ = writeln!(o, "waypoints = {}", fmt_pts(&s.ego_waypoints));
    let _ = writeln!(o, "reference_speed = 1.2");
    let _ = writeln!(o, "method = \"ra-mpcc\"\n");
    for t in &s.traffic {
        let points = stored_track(t)?;
        let p = &t.params;
        let _ = writeln!(o, "[[vessels]]");
        let _ = writeln!(o, "name = \"{}\"", t.name);
        let _ = writeln!(o, "kind = \"{}\"", t.kind);
        let _ = writeln!(o, "length = {:.1}", t.length);
        let _ = writeln!(o, "width = {:.1}", t.width);
        let _ = writeln!(
            o,
            "# Human-like track from the generator: route {}, speed {:.2} m/s (std {:.2}), {:.1} m to its starboard, weave {:.1} m / {:.0} s, seed {}{}.",
            fmt_pts(&p.route),
            p.speed,
            p.speed_std,
            p.starboard_offset,
            p.weave_amplitude,
            p.weave_period,
            p.seed,
            t.mirror.map(|l| format!("; then reflected about {}", describe_line(&l))).unwrap_or_default()
        );
        let _ = writeln!(o, "[vessels.recorded]");
        let _ = writeln!(o, "interpolation = \"cubic\"");
        let _ = writeln!(o, "points = [  # [t, x, y, heading]");
        for q in &points {
            let _ = writeln!(o, "  [{:.1}, {:.3}, {:.3}, {:.4}],", q[0], q[1], q[2], q[3]);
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
    if let Some(d) = &s.disturbances {
        let _ = writeln!(o, "[disturbances]");
        let _ = writeln!(o, "current = [{:?}, {:?}]", d.current[0], d.current[1]);
        if let Some(f) = d.thrust_saturation {
            let _ = writeln!(o, "thrust_saturation = {f:?}");
        }
        if let Some(w) = &d.wind {
            let _ = writeln!(o, "[disturbances.wind]");
            let _ = writeln!(o, "mean_force = [{:?}, {:?}]", w.mean_force[0], w.mean_force[1]);
            let _ = writeln!(o, "std = {:?}", w.std);
            let _ = writeln!(o, "time_constant = {:?}", w.time_constant);
        }
        if let Some(n) = &d.noise {
            let _ = writeln!(o, "[disturbances.noise]");
            let _ = writeln!(o, "position_std = {:?}", n.position_std);
            let _ = writeln!(o, "heading_std = {:?}", n.heading_std);
            let _ = writeln!(o, "velocity_std = {:?}", n.velocity_std);
            let _ = writeln!(o, "yaw_rate_std = {:?}", n.yaw_rate_std);
        }
        let _ = writeln!(o);
    }
    let _ = writeln!(o, "[variation]");
    let _ = writeln!(o, "start_time_shift = {:.1}", s.variation[0]);
    let _ = writeln!(o, "position_shift = {:.1}", s.variation[1]);
    let _ = writeln!(o, "speed_scale = {:.2}", s.variation[2]);
    Ok(o)
}

fn render_manifest(m: &SuiteManifest) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(o, "# Generated by `ra_mpcc::canal_maps::write_scenario_suites` (do not edit by hand; regenerate).");
    let _ = writeln!(o, "# How the evaluation treats this suite (format: scenarios/README.md).");
    let _ = writeln!(o, "description = \"{}\"", m.description);
    if let Some(methods) = &m.methods {
        let v: Vec<String> = methods.iter().map(|x| format!("\"{x}\"")).collect();
        let _ = writeln!(o, "methods = [{}]", v.join(", "));
    }
    if let Some(r) = m.runs {
        let _ = writeln!(o, "runs = {r}");
    }
    let _ = writeln!(o, "stress = {}", m.stress);
    let _ = writeln!(o, "role = \"{}\"", match m.role {
        SuiteRole::Test => "test",
        SuiteRole::Tuning => "tuning",
    });
    o
}

fn manifest(description: &str, methods: &[&str], runs: Option<usize>, stress: bool, role: SuiteRole) -> SuiteManifest {
    SuiteManifest { description: description.into(), methods: (!methods.is_empty()).then(|| methods.iter().map(|m| m.to_string()).collect()), runs, stress, role }
}

const ALL_METHODS: [&str; 3] = ["ra-mpcc", "lmpcc", "bfs-nmpc"];

fn straight_ego() -> ([f64; 4], Vec<[f64; 2]>) {
    ([5.0, 15.5, 0.0, 1.0], vec![[5.0, 15.5], [60.0, 15.5], [115.0, 15.5]])
}

fn cross_ego() -> ([f64; 4], Vec<[f64; 2]>) {
    ([3.0, 50.0, 0.0, 1.0], vec![[3.0, 50.0], [50.0, 50.0], [97.0, 50.0]])
}

fn paper_suite() -> Vec<SuiteScenario> {
    let pv = [3.0, 1.0, 0.1];
    vec![
        SuiteScenario::new(
            "head_on_motorboat",
            "head_on",
            "Straight canal: a 6.5 m motorboat comes head-on, drifting 0.8 m to its port of the centre line the ego's path follows (towards the ego's starboard side, so the symmetric evasion is the wrong one).",
            "straight_canal",
            140.0,
            straight_ego(),
            vec![traffic("motorboat", "motorboat", 6.5, 2.3, human(vec![[119.0, 15.5], [0.0, 15.5]], 1.5, -0.8, 0.0, 11))],
            pv,
        ),
        SuiteScenario::new(
            "head_on_canal_cruise",
            "head_on",
            "Straight canal: a 22 m canal cruise (priority vessel) comes head-on, 0.5 m to its port of the centre line.",
            "straight_canal",
            140.0,
            straight_ego(),
            vec![traffic("canal_cruise", "commercial", 22.0, 4.5, human(vec![[130.0, 15.5], [-10.0, 15.5]], 1.2, -0.5, 0.0, 12))],
            pv,
        ),
        SuiteScenario::new(
            "overtaking_rowing_boat",
            "overtaking",
            "Straight canal: the ego catches up with a 4 m rowing boat ahead on its path.",
            "straight_canal",
            140.0,
            straight_ego(),
            vec![traffic("rowing_boat", "muscle_powered", 4.0, 1.2, human(vec![[20.0, 15.5], [125.0, 15.5]], 0.35, 0.5, 0.0, 13))],
            pv,
        ),
        SuiteScenario::new(
            "overtaking_motorboat",
            "overtaking",
            "Straight canal: the ego catches up with a slow 5 m motorboat ahead, slightly to port of its path.",
            "straight_canal",
            140.0,
            straight_ego(),
            vec![traffic("slow_motorboat", "motorboat", 5.0, 2.0, human(vec![[24.0, 15.5], [125.0, 15.5]], 0.35, -0.5, 0.0, 14))],
            pv,
        ),
        SuiteScenario::new(
            "crossing_starboard_motorboat",
            "crossing_starboard",
            "Canal crossing: a 6 m motorboat comes from the ego's starboard (northbound) and reaches the crossing about 5 s after the ego would (the ego must give way).",
            "canal_crossing",
            120.0,
            cross_ego(),
            vec![traffic("motorboat", "motorboat", 6.0, 2.2, human(vec![[50.0, 1.0], [50.0, 99.0]], 1.4, 2.0, 10.0, 15))],
            pv,
        ),
        SuiteScenario::new(
            "crossing_starboard_fast_motorboat",
            "crossing_starboard",
            "Canal crossing: a faster 7 m motorboat from the ego's starboard reaches the crossing a few seconds after the ego would (the ego must give way).",
            "canal_crossing",
            120.0,
            cross_ego(),
            vec![traffic("fast_motorboat", "motorboat", 7.0, 2.5, human(vec![[50.0, 1.0], [50.0, 99.0]], 1.8, 2.5, 16.0, 16))],
            pv,
        ),
        SuiteScenario::new(
            "crossing_port_motorboat",
            "crossing_port",
            "Canal crossing: a 6 m motorboat comes from the ego's port (southbound) and reaches the crossing at about the same time.",
            "canal_crossing",
            120.0,
            cross_ego(),
            vec![traffic("motorboat", "motorboat", 6.0, 2.2, human(vec![[50.0, 99.0], [50.0, 1.0]], 1.4, 2.0, 5.0, 17))],
            pv,
        ),
        SuiteScenario::new(
            "crossing_port_fast_motorboat",
            "crossing_port",
            "Canal crossing: a faster 6.5 m motorboat from the ego's port arrives slightly before the ego.",
            "canal_crossing",
            120.0,
            cross_ego(),
            vec![traffic("fast_motorboat", "motorboat", 6.5, 2.3, human(vec![[50.0, 99.0], [50.0, 1.0]], 1.7, 2.5, 8.0, 18))],
            pv,
        ),
    ]
}

fn multi_suite() -> Vec<SuiteScenario> {
    use std::f64::consts::{FRAC_PI_2, PI};
    let mv = [0.0, 0.5, 0.05];
    let roboats = |name: &str, encounter: &'static str, description: &str, map: &str, duration: f64, ego: ([f64; 4], Vec<[f64; 2]>), roboats: Vec<RoboatSpec>| SuiteScenario {
        roboats,
        ..SuiteScenario::new(name, encounter, description, map, duration, ego, vec![], mv)
    };
    vec![
        roboats(
            "two_roboats_head_on",
            "head_on",
            "Straight canal: two Roboats running the same planner meet head-on on the same centre-line path (fig. 10 left).",
            "straight_canal",
            140.0,
            straight_ego(),
            vec![RoboatSpec { name: "roboat_b", start: [115.0, 15.5, PI, 1.0], waypoints: vec![[115.0, 15.5], [60.0, 15.5], [5.0, 15.5]] }],
        ),
        roboats(
            "two_roboats_crossing",
            "crossing_starboard",
            "Canal crossing: two Roboats running the same planner reach the crossing together; B comes from the ego's starboard (fig. 10 right).",
            "canal_crossing",
            120.0,
            cross_ego(),
            vec![RoboatSpec { name: "roboat_b", start: [50.0, 3.0, FRAC_PI_2, 1.0], waypoints: vec![[50.0, 3.0], [50.0, 50.0], [50.0, 97.0]] }],
        ),
        roboats(
            "four_roboats_junction",
            "multi",
            "Herengracht-like three-way junction: four Roboats running the same planner meet at the junction (from west, east, south, and east turning south).",
            "herengracht_junction",
            150.0,
            ([5.0, 54.5, 0.0, 1.0], vec![[5.0, 54.5], [70.0, 54.5], [135.0, 54.5]]),
            vec![
                RoboatSpec { name: "roboat_east", start: [135.0, 54.5, PI, 1.0], waypoints: vec![[135.0, 54.5], [70.0, 54.5], [5.0, 54.5]] },
                RoboatSpec { name: "roboat_south", start: [70.0, 3.0, FRAC_PI_2, 1.0], waypoints: vec![[70.0, 3.0], [70.0, 40.0], [64.0, 51.0], [50.0, 54.5], [5.0, 54.5]] },
                RoboatSpec { name: "roboat_east_to_south", start: [125.0, 57.0, PI, 1.0], waypoints: vec![[125.0, 57.0], [85.0, 57.0], [73.0, 50.0], [70.0, 40.0], [70.0, 3.0]] },
            ],
        ),
    ]
}

/// The balanced suite: every paper scenario (each depends on the other vessel's lateral
/// offset) and its mirror image.
fn balanced_suite() -> Vec<SuiteScenario> {
    paper_suite().into_iter().flat_map(SuiteScenario::with_mirror).collect()
}

/// The disturbances of the disturbed suite (issue 13.7): a 0.1 m/s current and a 0.5 N mean
/// (0.3 N std) wind, both across the canal towards the ego's port (north: the ego heads east
/// in every paper scenario), position noise 0.05 m, heading noise 0.01 rad, thrust 4 N.
pub fn disturbed_suite_disturbances() -> Disturbances {
    Disturbances {
        current: [0.0, 0.1],
        wind: Some(WindDisturbance { mean_force: [0.0, 0.5], std: 0.3, time_constant: 20.0 }),
        noise: Some(MeasurementNoise { position_std: 0.05, heading_std: 0.01, velocity_std: 0.0, yaw_rate_std: 0.0 }),
        thrust_saturation: Some(4.0),
    }
}

fn disturbed_suite() -> Vec<SuiteScenario> {
    paper_suite()
        .into_iter()
        .map(|mut s| {
            s.description = format!("`{}` with a 0.1 m/s cross current and a 0.5 N (std 0.3 N) cross wind to the ego's port, position noise 0.05 m, heading noise 0.01 rad and thrusters saturated at 4 N. {}", s.name, s.description);
            s.name = format!("{}_disturbed", s.name);
            s.file = format!("{}.toml", s.name);
            s.disturbances = Some(disturbed_suite_disturbances());
            s
        })
        .collect()
}

/// Encounters in which the right-of-way rules, not collision avoidance alone, decide the
/// outcome (issue 15.2).
fn right_of_way_suite() -> Vec<SuiteScenario> {
    let v = [2.0, 0.5, 0.05];
    let narrow_ego = || ([5.0, 7.0, 0.0, 1.0], vec![[5.0, 7.0], [60.0, 7.0], [115.0, 7.0]]);
    vec![
        SuiteScenario::new(
            "row_priority_cruise_from_port",
            "crossing_port",
            "Canal crossing: a 22 m canal cruise (a priority vessel: commercial and over 20 m) comes from the ego's port and reaches the crossing about 6 s after the ego would. A vessel from port alone would make the ego the stand-on vessel; the cruise's priority makes it the give-way vessel, so it must pass astern of the cruise rather than cross ahead.",
            "canal_crossing",
            150.0,
            cross_ego(),
            vec![traffic("canal_cruise", "commercial", 22.0, 4.5, human(vec![[48.0, 119.0], [48.0, -19.0]], 1.2, 0.0, 7.0, 21))],
            v,
        ),
        SuiteScenario::new(
            "row_crossing_starboard_early",
            "crossing_starboard",
            "Canal crossing: a 6 m motorboat from the ego's starboard reaches the crossing about 13 s after the ego would: there is room to cross ahead of it (stand on) or to pass astern (give way, as the rules ask); the two give opposite passing orders.",
            "canal_crossing",
            120.0,
            cross_ego(),
            vec![traffic("motorboat", "motorboat", 6.0, 2.2, human(vec![[52.0, -1.0], [52.0, 101.0]], 1.4, 0.0, 18.0, 22))],
            v,
        ),
        SuiteScenario::new(
            "row_crossing_port_early",
            "crossing_port",
            "Canal crossing: the mirror of the starboard case, a 6 m motorboat from the ego's port reaching the crossing about 13 s after the ego would; here the ego is the stand-on vessel and crossing ahead is right (the control case: both methods should do the same).",
            "canal_crossing",
            120.0,
            cross_ego(),
            vec![traffic("motorboat", "motorboat", 6.0, 2.2, human(vec![[48.0, 101.0], [48.0, -1.0]], 1.4, 0.0, 18.0, 23))],
            v,
        ),
        SuiteScenario::new(
            "row_narrow_head_on_motorboat",
            "head_on",
            "Narrow canal (10 m): a 6.5 m motorboat comes head-on on the centre line. Slowing down does not resolve a head-on; the ego must keep to its starboard side (port-to-port pass) in a canal with 3-4 m on either side of the other boat.",
            "narrow_canal",
            130.0,
            narrow_ego(),
            vec![traffic("motorboat", "motorboat", 6.5, 2.3, human(vec![[121.0, 7.0], [-1.0, 7.0]], 1.2, 0.0, 0.0, 24))],
            v,
        ),
        SuiteScenario::new(
            "row_narrow_overtaking_rowing_boat",
            "overtaking",
            "Narrow canal (10 m): the ego catches up with a 4 m rowing boat (a priority vessel: muscle-powered) at 0.5 m/s on the centre line. Following it does not reach the goal in time; the rules ask to overtake on its port side (keeping it to the ego's starboard).",
            "narrow_canal",
            130.0,
            narrow_ego(),
            vec![traffic("rowing_boat", "muscle_powered", 4.0, 1.2, human(vec![[18.0, 7.0], [121.0, 7.0]], 0.5, 0.0, 0.0, 25))],
            v,
        ),
    ]
}

/// The tuning suite: encounters not used by any test suite (the Herengracht-like junction's
/// main canal, the 16 m [`tuning_canal`], the [`tuning_open_water`] basin, other vessel sizes
/// (4-15 m), speeds and offsets, other crossing timings), each lateral-offset case with its
/// mirror image, so that no side of the centre line is favoured in the tuning either.
fn tuning_suite() -> Vec<SuiteScenario> {
    let v = [3.0, 1.0, 0.1];
    let main_ego = || ([5.0, 54.5, 0.0, 1.0], vec![[5.0, 54.5], [70.0, 54.5], [135.0, 54.5]]);
    let mut out = Vec::new();
    for s in [
        SuiteScenario::new(
            "tune_head_on_barge",
            "head_on",
            "Junction main canal: a 12 m work barge (commercial) comes head-on at 1.0 m/s, 0.6 m to its starboard of the centre line.",
            "herengracht_junction",
            140.0,
            main_ego(),
            vec![traffic("barge", "commercial", 12.0, 3.5, human(vec![[141.0, 54.5], [-1.0, 54.5]], 1.0, 0.6, 0.0, 31))],
            v,
        ),
        SuiteScenario::new(
            "tune_head_on_fast_motorboat",
            "head_on",
            "Junction main canal: a 5.5 m motorboat comes head-on at 1.8 m/s, 0.3 m to its port of the centre line.",
            "herengracht_junction",
            140.0,
            main_ego(),
            vec![traffic("fast_motorboat", "motorboat", 5.5, 2.1, human(vec![[141.0, 54.5], [-1.0, 54.5]], 1.8, -0.3, 8.0, 32))],
            v,
        ),
        SuiteScenario::new(
            "tune_overtaking_sailing_boat",
            "overtaking",
            "Junction main canal: the ego catches up with a 6 m sailing boat at 0.45 m/s, 0.4 m to its starboard of the ego's path.",
            "herengracht_junction",
            140.0,
            main_ego(),
            vec![traffic("sailing_boat", "sailing", 6.0, 2.0, human(vec![[25.0, 54.5], [141.0, 54.5]], 0.45, 0.4, 0.0, 33))],
            v,
        ),
    ] {
        out.extend(s.with_mirror());
    }
    // The 16 m tuning canal: head-on and overtaking encounters with vessels of 4-15 m (h
    // scales the J_HO spread with the vessel's width) on both sides of the centre line, in a
    // canal narrow enough that the spread of the cost reaches the quays.
    let map = "tuning_canal.yaml";
    let canal_ego = || ([5.0, 10.0, 0.0, 1.0], vec![[5.0, 10.0], [70.0, 10.0], [135.0, 10.0]]);
    for s in [
        SuiteScenario::new(
            "tune_canal_head_on_tour_boat",
            "head_on",
            "Tuning canal (16 m): a 15 m tour boat (commercial) comes head-on at 1.0 m/s, 0.5 m to its port of the centre line.",
            map,
            140.0,
            canal_ego(),
            vec![traffic("tour_boat", "commercial", 15.0, 4.0, human(vec![[141.0, 10.0], [-1.0, 10.0]], 1.0, -0.5, 0.0, 36))],
            v,
        ),
        SuiteScenario::new(
            "tune_canal_head_on_motorboat",
            "head_on",
            "Tuning canal (16 m): an 8 m motorboat comes head-on at 1.3 m/s, 0.7 m to its starboard of the centre line.",
            map,
            140.0,
            canal_ego(),
            vec![traffic("motorboat", "motorboat", 8.0, 2.6, human(vec![[141.0, 10.0], [-1.0, 10.0]], 1.3, 0.7, 4.0, 37))],
            v,
        ),
        SuiteScenario::new(
            "tune_canal_head_on_rowing_boat",
            "head_on",
            "Tuning canal (16 m): a 4 m rowing boat (muscle-powered) comes head-on at 0.8 m/s, 0.4 m to its port of the centre line.",
            map,
            140.0,
            canal_ego(),
            vec![traffic("rowing_boat", "muscle_powered", 4.0, 1.2, human(vec![[141.0, 10.0], [-1.0, 10.0]], 0.8, -0.4, 0.0, 38))],
            v,
        ),
        SuiteScenario::new(
            "tune_canal_overtaking_motorboat",
            "overtaking",
            "Tuning canal (16 m): the ego catches up with a 7 m motorboat at 0.5 m/s, 0.6 m to its port of the ego's path.",
            map,
            140.0,
            canal_ego(),
            vec![traffic("slow_motorboat", "motorboat", 7.0, 2.4, human(vec![[22.0, 10.0], [141.0, 10.0]], 0.5, -0.6, 0.0, 39))],
            v,
        ),
    ] {
        out.extend(s.with_mirror());
    }
    // Open water (the tuning basin): an overtake and a head-on slightly off the ego's track,
    // with mirrors. Without quays the lateral room is the planner's own choice: the comfort
    // distance at the closest point of approach tells the h values apart where the canals'
    // quays do not.
    let map = "tuning_open_water.yaml";
    let basin_ego = || ([15.0, 50.0, 0.0, 1.0], vec![[15.0, 50.0], [80.0, 50.0], [145.0, 50.0]]);
    for s in [
        SuiteScenario::new(
            "tune_open_water_overtaking_motorboat",
            "overtaking",
            "Tuning open water: the ego catches up with a 6 m motorboat at 0.55 m/s, 0.4 m to its starboard of the ego's path.",
            map,
            140.0,
            basin_ego(),
            vec![traffic("slow_motorboat", "motorboat", 6.0, 2.2, human(vec![[32.0, 50.0], [158.0, 50.0]], 0.55, 0.4, 0.0, 46))],
            v,
        ),
        SuiteScenario::new(
            "tune_open_water_head_on_motorboat",
            "head_on",
            "Tuning open water: a 7 m motorboat comes head-on at 1.3 m/s, 0.5 m to its port of the ego's path.",
            map,
            140.0,
            basin_ego(),
            vec![traffic("motorboat", "motorboat", 7.0, 2.4, human(vec![[158.0, 50.0], [2.0, 50.0]], 1.3, -0.5, 0.0, 47))],
            v,
        ),
    ] {
        out.extend(s.with_mirror());
    }
    out.push(SuiteScenario::new(
        "tune_crossing_starboard_slow",
        "crossing_starboard",
        "Canal crossing: a 5 m motorboat from the ego's starboard at 1.1 m/s, 1.5 m to its starboard, reaching the crossing about 3 s after the ego would.",
        "canal_crossing",
        120.0,
        cross_ego(),
        vec![traffic("motorboat", "motorboat", 5.0, 2.0, human(vec![[50.0, 5.0], [50.0, 99.0]], 1.1, 1.5, 3.0, 34))],
        v,
    ));
    out.push(SuiteScenario::new(
        "tune_crossing_port_slow",
        "crossing_port",
        "Canal crossing: a 5 m motorboat from the ego's port at 1.1 m/s, 1.5 m to its starboard, reaching the crossing about 3 s after the ego would.",
        "canal_crossing",
        120.0,
        cross_ego(),
        vec![traffic("motorboat", "motorboat", 5.0, 2.0, human(vec![[50.0, 95.0], [50.0, 1.0]], 1.1, 1.5, 3.0, 35))],
        v,
    ));
    out
}

/// Open-water encounters (issue 13.8) on the generated 200 x 120 m free map: straight tracks,
/// the ego's 120 m path taking 100 s at the real cruise speed of 1.2 m/s.
fn open_water_suite() -> Vec<SuiteScenario> {
    let v = [3.0, 1.0, 0.1];
    let map = "open_water.yaml";
    let ego = || ([30.0, 60.0, 0.0, 1.0], vec![[30.0, 60.0], [90.0, 60.0], [150.0, 60.0]]);
    let head_on = || traffic("motorboat", "motorboat", 6.5, 2.3, human(vec![[196.0, 60.0], [4.0, 60.0]], 1.5, 0.0, 0.0, 41));
    let from_starboard = || traffic("crossing_motorboat", "motorboat", 6.0, 2.2, human(vec![[100.0, 4.0], [100.0, 116.0]], 1.4, 0.0, 23.0, 42));
    let from_port = || traffic("crossing_motorboat", "motorboat", 6.0, 2.2, human(vec![[100.0, 116.0], [100.0, 4.0]], 1.4, 0.0, 20.0, 43));
    let rowing = || traffic("rowing_boat", "muscle_powered", 4.0, 1.2, human(vec![[45.0, 60.0], [196.0, 60.0]], 0.6, 0.0, 0.0, 44));
    vec![
        SuiteScenario::new("ow_head_on", "head_on", "Open water: a 6.5 m motorboat comes head-on at 1.5 m/s on the ego's track.", map, 150.0, ego(), vec![head_on()], v),
        SuiteScenario::new(
            "ow_crossing_starboard",
            "crossing_starboard",
            "Open water: a 6 m motorboat crosses from the ego's starboard at 1.4 m/s, reaching the ego's track about 3 s after the ego would (give way).",
            map,
            150.0,
            ego(),
            vec![from_starboard()],
            v,
        ),
        SuiteScenario::new(
            "ow_crossing_port",
            "crossing_port",
            "Open water: a 6 m motorboat crosses from the ego's port at 1.4 m/s, reaching the ego's track at about the same time (stand on).",
            map,
            150.0,
            ego(),
            vec![from_port()],
            v,
        ),
        SuiteScenario::new(
            "ow_overtaking",
            "overtaking",
            "Open water: the ego overtakes a 5 m motorboat at 0.6 m/s on its track.",
            map,
            150.0,
            ego(),
            vec![traffic("slow_motorboat", "motorboat", 5.0, 2.0, human(vec![[45.0, 60.0], [196.0, 60.0]], 0.6, 0.0, 0.0, 45))],
            v,
        ),
        SuiteScenario::new(
            "ow_head_on_and_crossing_starboard",
            "multi",
            "Open water: a head-on motorboat and a motorboat crossing from starboard at about the same time.",
            map,
            150.0,
            ego(),
            vec![head_on(), from_starboard()],
            v,
        ),
        SuiteScenario::new(
            "ow_three_vessels",
            "multi",
            "Open water: the ego overtakes a 4 m rowing boat (priority) at 0.6 m/s while a motorboat comes head-on and another crosses from port.",
            map,
            150.0,
            ego(),
            vec![rowing(), head_on(), from_port()],
            v,
        ),
    ]
}

/// One generated suite: its manifest, scenarios and map files.
struct SuiteDef {
    name: &'static str,
    manifest: SuiteManifest,
    scenarios: Vec<SuiteScenario>,
    /// Maps stored in the suite directory as `<name>.yaml` + `<name>.pgm`.
    maps: Vec<CanalGeometry>,
}

fn suite_defs() -> Vec<SuiteDef> {
    let test = SuiteRole::Test;
    vec![
        SuiteDef {
            name: "paper",
            manifest: manifest("The eight scenarios of Table I (2 head-on, 2 overtaking, 2 crossing from starboard, 2 crossing from port).", &ALL_METHODS, None, true, test),
            scenarios: paper_suite(),
            maps: vec![],
        },
        SuiteDef {
            name: "multi",
            manifest: manifest("Roboats that all run RA-MPCC: head-on and crossing (fig. 10) and four Roboats at a junction.", &["ra-mpcc"], None, true, test),
            scenarios: multi_suite(),
            maps: vec![],
        },
        SuiteDef {
            name: "balanced",
            manifest: manifest("The paper scenarios and their mirror images (the other vessel's offset reflected about its canal's centre line): no placement favours a method.", &ALL_METHODS, Some(4), false, test),
            scenarios: balanced_suite(),
            maps: vec![],
        },
        SuiteDef {
            name: "right_of_way",
            manifest: manifest(
                "Encounters where the right of way decides: a priority cruise from port, crossings with room to stand on or give way, head-on passes in a 10 m canal; with the J_RoW ablation.",
                &["ra-mpcc", "lmpcc", "bfs-nmpc", "ra-mpcc-no-row"],
                Some(5),
                false,
                test,
            ),
            scenarios: right_of_way_suite(),
            maps: vec![],
        },
        SuiteDef {
            name: "disturbed",
            manifest: manifest("The paper scenarios with cross current 0.1 m/s, wind 0.5 N (std 0.3 N), position noise 0.05 m, heading noise 0.01 rad, thrust saturation 4 N.", &ALL_METHODS, Some(4), false, test),
            scenarios: disturbed_suite(),
            maps: vec![],
        },
        SuiteDef {
            name: "open_water",
            manifest: manifest("Open-water encounters (head-on, crossings from either side, overtaking, two and three vessels) on a 200 x 120 m free map.", &ALL_METHODS, Some(4), false, test),
            scenarios: open_water_suite(),
            maps: vec![open_water()],
        },
        SuiteDef {
            name: "tuning",
            manifest: manifest(
                "Tuning suite (never reported as a test): head-on and overtaking encounters with mirrors in the junction's main canal, a 16 m canal and an open-water basin, slow crossings; used by `ra-mpcc tune`.",
                &["ra-mpcc", "lmpcc"],
                Some(2),
                false,
                SuiteRole::Tuning,
            ),
            scenarios: tuning_suite(),
            maps: vec![tuning_canal(), tuning_open_water()],
        },
    ]
}

/// Names of the generated suites (subdirectories of `scenarios/`).
pub fn generated_suite_names() -> Vec<&'static str> {
    suite_defs().iter().map(|d| d.name).collect()
}

/// The mirrored pairs of the generated suites: (suite, base scenario, mirror scenario, the
/// line each other vessel's track is reflected about, per vessel).
pub fn mirror_pairs() -> Vec<(&'static str, String, String, Vec<MirrorLine>)> {
    let mut out = Vec::new();
    for d in suite_defs() {
        for s in &d.scenarios {
            if let Some(base) = &s.mirror_of {
                out.push((d.name, base.clone(), s.name.clone(), s.traffic.iter().filter_map(|t| t.mirror).collect()));
            }
        }
    }
    out
}

/// Write every generated suite under `dir`: `<dir>/<suite>/suite.toml`, its scenario files
/// (human-like tracks stored in the files) and its map files. Suites: `paper` (the eight
/// scenarios of Table I), `multi` (Roboats only), `balanced` (paper + mirror images),
/// `right_of_way`, `disturbed`, `open_water` and the `tuning` suite. Deterministic: the same
/// bytes on every call. Returns the paths written.
pub fn write_scenario_suites(dir: &Path) -> Result<Vec<PathBuf>, CanalMapError> {
    let mut out = Vec::new();
    for def in suite_defs() {
        let d = dir.join(def.name);
        let werr = |name: &str, path: &Path, e: &dyn std::fmt::Display| CanalMapError::Write { name: name.into(), path: path.to_path_buf(), message: e.to_string() };
        std::fs::create_dir_all(&d).map_err(|e| werr(def.name, &d, &e))?;
        let path = d.join(SUITE_MANIFEST);
        std::fs::write(&path, render_manifest(&def.manifest)).map_err(|e| werr(def.name, &path, &e))?;
        out.push(path);
        for g in &def.maps {
            let path = d.join(format!("{}.yaml", g.name));
            g.to_grid()?.save(&path).map_err(|e| werr(g.name, &path, &e))?;
            out.push(path);
            out.push(d.join(format!("{}.pgm", g.name)));
        }
        for s in &def.scenarios {
            let text = render_scenario(s).map_err(|e| werr(&s.name, &d, &e))?;
            let path = d.join(&s.file);
            std::fs::write(&path, text).map_err(|e| werr(&s.name, &path, &e))?;
            out.push(path);
        }
    }
    Ok(out)
}
