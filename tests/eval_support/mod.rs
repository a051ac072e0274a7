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
pub use sim_support::{ConstantThrust, PdController, HEAD_ON, TWO_ROBOATS};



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
