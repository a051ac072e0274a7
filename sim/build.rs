//! Records the git commit the crate is built from (`CANAL_SIM_GIT_COMMIT`, for the shard
//! manifests of a sharded evaluation: shards of different commits must not be merged). Without
//! git or outside a checkout nothing is set and the manifest says so.
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string()).filter(|s| !s.is_empty())
}

fn main() {
    // Re-run when HEAD moves (a commit, a checkout): HEAD itself, the branch it points to, packed refs.
    let mut watched = vec![git(&["rev-parse", "--git-path", "HEAD"])];
    if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]) {
        watched.push(git(&["rev-parse", "--git-path", &branch]));
    }
    watched.push(git(&["rev-parse", "--git-path", "packed-refs"]));
    for p in watched.into_iter().flatten() {
        // Only existing files: a missing one would make cargo re-run this script on every build.
        if std::path::Path::new(&p).exists() {
            println!("cargo:rerun-if-changed={p}");
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
    if let Some(commit) = git(&["rev-parse", "HEAD"]) {
        println!("cargo:rustc-env=CANAL_SIM_GIT_COMMIT={commit}");
    }
}
