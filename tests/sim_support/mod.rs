//! Test-only controllers for the simulator tests: a PD heading / speed controller that steers
//! towards a look-ahead point on the waypoint polyline (ignores other vessels), and helpers.
#![allow(dead_code)]

use canal_sim::simulator::{ControlOutput, Controller, ScenarioContext};
use canal_planner::vessel::{self, State};
use canal_planner::world::ObservedVessel;

/// PD waypoint follower.
pub struct PdController {
    pub waypoints: Vec<[f64; 2]>,
    pub u_ref: f64,
    pub lookahead: f64,
    pub seen: Vec<Vec<ObservedVessel>>,
    pub measured: Vec<State>,
}

impl PdController {
    pub fn new(ctx: &ScenarioContext) -> Self {
        Self { waypoints: ctx.waypoints.clone(), u_ref: ctx.reference_speed, lookahead: 4.0, seen: Vec::new(), measured: Vec::new() }
    }

    /// Closest point on the polyline, then a point `lookahead` further along it.
    fn target(&self, p: [f64; 2]) -> ([f64; 2], f64) {
        let w = &self.waypoints;
        let (mut best, mut best_s, mut s_acc) = (f64::INFINITY, 0.0, 0.0);
        let mut total = 0.0;
        for k in 0..w.len() - 1 {
            let (a, b) = (w[k], w[k + 1]);
            let l = (b[0] - a[0]).hypot(b[1] - a[1]);
            let t = (((p[0] - a[0]) * (b[0] - a[0]) + (p[1] - a[1]) * (b[1] - a[1])) / (l * l)).clamp(0.0, 1.0);
            let q = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            let d = (q[0] - p[0]).hypot(q[1] - p[1]);
            if d < best {
                best = d;
                best_s = s_acc + t * l;
            }
            s_acc += l;
            total = s_acc;
        }
        let s = (best_s + self.lookahead).min(total);
        let mut acc = 0.0;
        for k in 0..w.len() - 1 {
            let (a, b) = (w[k], w[k + 1]);
            let l = (b[0] - a[0]).hypot(b[1] - a[1]);
            if acc + l >= s {
                let t = (s - acc) / l;
                return ([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])], total - best_s);
            }
            acc += l;
        }
        (w[w.len() - 1], total - best_s)
    }
}

impl Controller for PdController {
    fn name(&self) -> &str {
        "pd"
    }
    fn control(&mut self, _t: f64, z: &State, others: &[ObservedVessel]) -> ControlOutput {
        self.seen.push(others.to_vec());
        self.measured.push(*z);
        let (tgt, remaining) = self.target([z[0], z[1]]);
        let psi_d = (tgt[1] - z[1]).atan2(tgt[0] - z[0]);
        let e = canal_planner::geometry::wrap_angle(psi_d - z[2]);
        let u_d = self.u_ref * (remaining / 3.0).clamp(0.3, 1.0);
        // Generalised forces: surge = damping feed-forward + P; sway damps the sway velocity
        // (the Munk moment of a sliding hull destabilises the heading otherwise); yaw = PD.
        let x_force = vessel::D[0] * u_d + 20.0 * (u_d - z[3]);
        let y_force = -30.0 * z[4];
        let n = 3.0 * e - 2.5 * z[5];
        // Allocation: half of the yaw moment on each thruster pair; the yaw moment has
        // priority, surge and sway get what is left of each pair's 2 x 6 N.
        let n = n.clamp(-0.9 * vessel::F_MAX * (vessel::AA + vessel::BB), 0.9 * vessel::F_MAX * (vessel::AA + vessel::BB));
        let room_x = (2.0 * vessel::F_MAX - (n / vessel::AA).abs()).max(0.0);
        let room_y = (2.0 * vessel::F_MAX - (n / vessel::BB).abs()).max(0.0);
        let (x_force, y_force) = (x_force.clamp(-room_x, room_x), y_force.clamp(-room_y, room_y));
        let f = [
            0.5 * (x_force - n / vessel::AA),
            0.5 * (x_force + n / vessel::AA),
            0.5 * (y_force + n / vessel::BB),
            0.5 * (y_force - n / vessel::BB),
        ];
        let mut out = ControlOutput::ok(f.map(|x| x.clamp(-vessel::F_MAX, vessel::F_MAX)));
        out.solve_ms = 0.01;
        out
    }
}

/// A controller that always commands the same thrust.
pub struct ConstantThrust(pub [f64; 4]);

impl Controller for ConstantThrust {
    fn name(&self) -> &str {
        "constant"
    }
    fn control(&mut self, _t: f64, _z: &State, _o: &[ObservedVessel]) -> ControlOutput {
        ControlOutput::ok(self.0)
    }
}

/// A 25 s head-on encounter in the straight canal with seeded variation: the small scenario of
/// the evaluation, sharding and deployment tests.
pub const HEAD_ON: &str = r#"
name = "smoke_head_on"
encounter = "head_on"
map = "builtin:straight_canal"
duration = 25.0
[ego]
start = { x = 5.0, y = 15.5, heading = 0.0, speed = 1.0 }
waypoints = [[5.0, 15.5], [40.0, 15.5]]
reference_speed = 1.2
[[vessels]]
name = "motorboat"
length = 6.5
width = 2.3
[vessels.generated]
route = [[45.0, 18.0], [0.0, 18.0]]
speed = 1.5
seed = 4
[variation]
start_time_shift = 2.0
position_shift = 0.5
speed_scale = 0.1
"#;

/// Two controlled Roboats crossing at the junction with a weak current and position noise.
pub const TWO_ROBOATS: &str = r#"
name = "smoke_two_roboats"
encounter = "crossing_starboard"
map = "builtin:canal_crossing"
duration = 20.0
[ego]
start = { x = 35.0, y = 50.0, heading = 0.0, speed = 1.0 }
waypoints = [[35.0, 50.0], [65.0, 50.0]]
reference_speed = 1.2
[[vessels]]
name = "roboat_b"
[vessels.controlled]
start = { x = 52.0, y = 36.0, heading = 1.5708, speed = 1.0 }
waypoints = [[52.0, 36.0], [52.0, 65.0]]
reference_speed = 1.2
[disturbances]
current = [0.02, 0.0]
[disturbances.noise]
position_std = 0.02
"#;
