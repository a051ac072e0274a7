//! Shared pieces of the sharding and deployment tests: the binary, two short scenarios.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

#[path = "../sim_support/mod.rs"]
mod sim_support;
/// A 25 s head-on scenario (the evaluation tests' own).
pub use sim_support::HEAD_ON;

/// The real command line.
pub const EXE: &str = env!("CARGO_BIN_EXE_ra-mpcc");


pub const OVERTAKE: &str = r#"
name = "shard_overtake"
encounter = "overtaking"
map = "builtin:straight_canal"
duration = 20.0
[ego]
start = { x = 5.0, y = 15.5, heading = 0.0, speed = 1.0 }
waypoints = [[5.0, 15.5], [40.0, 15.5]]
reference_speed = 1.2
[[vessels]]
name = "rowing_boat"
length = 3.0
width = 1.0
[vessels.generated]
route = [[12.0, 15.0], [60.0, 15.0]]
speed = 0.5
seed = 2
"#;

/// Two Roboats crossing, both controlled (the CLI's multi-vessel suite runs RA-MPCC on both).
pub const TWO_ROBOATS: &str = r#"
name = "shard_two_roboats"
encounter = "crossing_starboard"
map = "builtin:canal_crossing"
duration = 12.0
[ego]
start = { x = 35.0, y = 50.0, heading = 0.0, speed = 1.0 }
waypoints = [[35.0, 50.0], [65.0, 50.0]]
reference_speed = 1.2
[[vessels]]
name = "roboat_b"
[vessels.controlled]
start = { x = 52.0, y = 40.0, heading = 1.5708, speed = 1.0 }
waypoints = [[52.0, 40.0], [52.0, 65.0]]
reference_speed = 1.2
"#;

/// A suite folder `root/suite` with these (file name, text) scenarios.
pub fn suite(root: &Path, files: &[(&str, &str)]) -> PathBuf {
    let dir = root.join("suite");
    std::fs::create_dir_all(&dir).unwrap();
    for (name, text) in files {
        std::fs::write(dir.join(name), text).unwrap();
    }
    dir
}

/// Assert that a process succeeded, with its output in the message.
pub fn ok(o: &std::process::Output) {
    assert!(o.status.success(), "status {:?}\nstdout: {}\nstderr: {}", o.status, String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
}

/// Sorted file names of a folder (empty when it does not exist).
pub fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir).map(|rd| rd.map(|e| e.unwrap().file_name().to_string_lossy().to_string()).collect()).unwrap_or_default();
    v.sort();
    v
}

/// A JSON file.
pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}
