//! Shared pieces of the evaluation tests: small scenario files, a temporary suite, and test
//! controllers that report fallbacks.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

#[path = "../sim_support/mod.rs"]
pub mod sim_support;

use canal_planner::vessel::State;
use canal_planner::world::ObservedVessel;
use canal_sim::eval::{EvalOptions, MethodRegistry};
use canal_sim::simulator::{CommandSource, ControlOutput, ControlStatus, Controller, ScenarioContext};
#[allow(unused_imports)]
pub use sim_support::{ConstantThrust, PdController};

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

/// A suite folder with these (file name, text) scenarios.
pub fn suite(root: &Path, files: &[(&str, &str)]) -> PathBuf {
    let dir = root.join("suite");
    std::fs::create_dir_all(&dir).unwrap();
    for (name, text) in files {
        std::fs::write(dir.join(name), text).unwrap();
    }
    dir
}

/// Quick options: no plots, no progress bar, two threads.
pub fn options(suite_dir: &Path, out: &Path, methods: &[&str], runs: usize) -> EvalOptions {
    EvalOptions {
        suite_dir: suite_dir.to_path_buf(),
        runs,
        methods: methods.iter().map(|m| m.to_string()).collect(),
        out_dir: out.to_path_buf(),
        seed: 5,
        plots: false,
        progress: false,
        threads: Some(2),
        ..Default::default()
    }
}

/// The PD follower as method `pd`.
pub fn pd_registry() -> MethodRegistry {
    let mut r = MethodRegistry::new();
    r.register("pd", |ctx| Ok(Box::new(PdController::new(ctx)) as Box<dyn Controller>));
    r
}

/// The PD follower that, in the control periods listed, reports a failed plan and a fallback
/// command of the given source (it still steers with the PD command, as a stale plan would).
pub struct FlakyPd {
    pub inner: PdController,
    pub tick: usize,
    pub failures: Vec<(std::ops::Range<usize>, CommandSource, &'static str)>,
}

impl FlakyPd {
    pub fn new(ctx: &ScenarioContext, failures: Vec<(std::ops::Range<usize>, CommandSource, &'static str)>) -> Self {
        Self { inner: PdController::new(ctx), tick: 0, failures }
    }
}

impl Controller for FlakyPd {
    fn name(&self) -> &str {
        "flaky"
    }
    fn control(&mut self, t: f64, z: &State, others: &[ObservedVessel]) -> ControlOutput {
        let mut out = self.inner.control(t, z, others);
        if let Some((_, source, message)) = self.failures.iter().find(|f| f.0.contains(&self.tick)) {
            out.source = *source;
            out.status = ControlStatus::SolverFailure(message.to_string());
            if *source == CommandSource::ZeroThrust {
                out.command = [0.0; 4];
            }
        }
        self.tick += 1;
        out
    }
}

/// Every file of a folder tree (relative path, bytes), sorted.
pub fn tree(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    fn walk(base: &Path, d: &Path, out: &mut Vec<(String, Vec<u8>)>) {
        let mut entries: Vec<_> = std::fs::read_dir(d).unwrap().map(|e| e.unwrap().path()).collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                out.push((p.strip_prefix(base).unwrap().display().to_string(), std::fs::read(&p).unwrap()));
            }
        }
    }
    walk(dir, dir, &mut out);
    out
}
