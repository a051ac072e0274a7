//! Issue 12 item 1: an evaluation writes into a fresh folder, refuses a non-empty one unless
//! forced (which removes the old contents), appears atomically (an interrupted evaluation
//! leaves the old results or a folder marked incomplete), and rejects duplicate methods.

use crate::eval_support;

use std::process::Command;

use canal_sim::eval::{run_suite, EvalError, ResultsDir, INCOMPLETE_MARKER};
use eval_support::*;

#[test]
fn an_existing_results_folder_is_refused_unless_forced_and_then_replaced_whole() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = suite(tmp.path(), &[("a.toml", HEAD_ON)]);
    let out = tmp.path().join("results");
    let opts = options(&dir, &out, &["pd"], 1);
    run_suite(&opts, &pd_registry()).unwrap();
    let before = tree(&out);
    assert!(before.iter().any(|f| f.0 == "metrics.json") && before.iter().all(|f| f.0 != INCOMPLETE_MARKER));

    let e = run_suite(&opts, &pd_registry()).unwrap_err();
    assert!(matches!(e, EvalError::OutputExists { .. }), "{e}");
    assert!(e.to_string().contains("--force"), "{e}");
    assert_eq!(tree(&out), before, "a refused evaluation changes nothing");

    // A stale file of an earlier evaluation does not survive --force.
    std::fs::write(out.join("runs/stale__run__09.json"), "{}").unwrap();
    let forced = canal_sim::eval::EvalOptions { force: true, runs: 2, ..opts.clone() };
    let report = run_suite(&forced, &pd_registry()).unwrap();
    assert_eq!(report.runs.len(), 2);
    assert!(!out.join("runs/stale__run__09.json").exists());
    assert!(out.join("runs/smoke_head_on__pd__01.json").exists());
    // No staging folders are left behind.
    let leftovers: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().to_string()).filter(|n| n.starts_with('.')).collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    // --force does not delete a folder that is not a results folder.
    let precious = tmp.path().join("precious");
    std::fs::create_dir_all(&precious).unwrap();
    std::fs::write(precious.join("thesis.tex"), "x").unwrap();
    let e = run_suite(&canal_sim::eval::EvalOptions { out_dir: precious.clone(), ..forced.clone() }, &pd_registry()).unwrap_err();
    assert!(e.to_string().contains("does not look like a results folder"), "{e}");
    assert!(precious.join("thesis.tex").exists());
    // An empty folder is fresh.
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    run_suite(&canal_sim::eval::EvalOptions { out_dir: empty.clone(), ..opts.clone() }, &pd_registry()).unwrap();
    assert!(empty.join("report.md").exists());
}

#[test]
fn an_interrupted_evaluation_leaves_the_old_results_and_a_folder_marked_incomplete() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = suite(tmp.path(), &[("a.toml", HEAD_ON)]);
    let out = tmp.path().join("results");
    let opts = options(&dir, &out, &["pd"], 1);
    run_suite(&opts, &pd_registry()).unwrap();
    let before = tree(&out);
    // What `evaluate --force` does up to the moment it is killed: everything but the commit.
    let staging = ResultsDir::prepare(&out, true).unwrap();
    canal_sim::eval::run_suite_into(&canal_sim::eval::EvalOptions { runs: 2, ..opts.clone() }, &pd_registry(), staging.path()).unwrap();
    let partial = staging.path().to_path_buf();
    drop(staging);
    assert_eq!(tree(&out), before, "the old results are complete and untouched");
    assert!(partial.join(INCOMPLETE_MARKER).exists(), "the partial results are marked");
    assert!(partial.file_name().unwrap().to_string_lossy().starts_with(".results.incomplete-"));
    // Committing publishes the new results without the marker.
    let staging = ResultsDir::prepare(&out, true).unwrap();
    canal_sim::eval::run_suite_into(&canal_sim::eval::EvalOptions { runs: 2, ..opts.clone() }, &pd_registry(), staging.path()).unwrap();
    staging.commit().unwrap();
    assert!(!out.join(INCOMPLETE_MARKER).exists());
    assert!(out.join("runs/smoke_head_on__pd__01.json").exists());
}

#[test]
fn duplicate_methods_and_slowdowns_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = suite(tmp.path(), &[("a.toml", HEAD_ON)]);
    let out = tmp.path().join("out");
    let e = run_suite(&options(&dir, &out, &["pd", "pd"], 1), &pd_registry()).unwrap_err();
    assert!(e.to_string().contains("method `pd` is listed twice"), "{e}");
    let mut opts = options(&dir, &out, &["pd"], 1);
    opts.cpu_slowdowns = vec![1.0, 4.0, 4.0];
    assert!(run_suite(&opts, &pd_registry()).unwrap_err().to_string().contains("listed twice"));
    opts.cpu_slowdowns = vec![0.5];
    assert!(run_suite(&opts, &pd_registry()).unwrap_err().to_string().contains(">= 1"));
    assert!(!out.exists(), "nothing is written for bad options");
}

#[test]
fn the_command_line_refuses_duplicates_and_an_existing_folder_before_running() {
    let tmp = tempfile::tempdir().unwrap();
    let exe = env!("CARGO_BIN_EXE_ra-mpcc");
    let out = tmp.path().join("r");
    let o = Command::new(exe).args(["evaluate", "--methods", "ra-mpcc,ra-mpcc", "--no-multi", "--out"]).arg(&out).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("method `ra-mpcc` is listed twice"), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new(exe).args(["evaluate", "--cpu-slowdown", "1,0.5", "--out"]).arg(&out).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains(">= 1"), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("metrics.json"), "{}").unwrap();
    let o = Command::new(exe).args(["evaluate", "--out"]).arg(&out).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--force"), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!tmp.path().read_dir().unwrap().any(|e| e.unwrap().file_name().to_string_lossy().contains("incomplete")), "refused before anything was staged");
}

#[test]
fn ctrl_c_in_the_middle_of_an_evaluation_leaves_the_old_results_and_a_marked_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tmp.path().join("suite");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(root.join("scenarios/paper/head_on_motorboat.toml"), dir.join("head_on_motorboat.toml")).unwrap();
    // Old, complete results.
    let out = tmp.path().join("results");
    std::fs::create_dir_all(out.join("runs")).unwrap();
    std::fs::write(out.join("metrics.json"), "{\"old\": true}").unwrap();
    std::fs::write(out.join("report.md"), "# old report\n").unwrap();
    std::fs::write(out.join("runs/old__run__00.json"), "{}").unwrap();
    let before = tree(&out);
    // Three RA-MPCC runs of 140 s simulated on one thread: seconds of work even on a fast machine.
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_ra-mpcc"));
    cmd.args(["evaluate", "--force", "--no-multi", "--no-plots", "--runs", "3", "--threads", "1", "--methods", "ra-mpcc", "--suite"])
        .arg(&dir)
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    // A non-interactive shell that starts the tests in the background (`cmd &`, nohup) ignores
    // SIGINT, and the evaluation would inherit that and finish despite the Ctrl-C below:
    // restore the default action in the child, as a terminal's Ctrl-C meets it.
    // SAFETY: `signal` is async-signal-safe, and nothing else runs between fork and exec.
    unsafe {
        std::os::unix::process::CommandExt::pre_exec(&mut cmd, || {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            Ok(())
        });
    }
    let mut child = cmd.spawn().unwrap();
    let staging = tmp.path().join(format!(".results.incomplete-{}", child.id()));
    let t0 = std::time::Instant::now();
    while !staging.join("runs").exists() && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    assert!(child.try_wait().unwrap().is_none(), "the evaluation ended before it could be interrupted");
    let sent = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(sent.success());
    let status = child.wait().unwrap();
    assert!(!status.success());
    assert_eq!(tree(&out), before, "the old results are complete and untouched");
    assert!(staging.join(INCOMPLETE_MARKER).exists(), "the partial results are marked incomplete");
}
