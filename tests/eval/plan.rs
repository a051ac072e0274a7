//! The evaluation plan (sim/src/eval/plan.rs): which suites a default `evaluate` runs, with
//! which methods, runs and K values, from the suites' `suite.toml` files (temporary fixture
//! suites; the real ones are in scenarios/).

use std::path::{Path, PathBuf};

use canal_sim::eval::{EvalOptions, EvalPlan, PlanRequest, SuiteKind};

use crate::shard_support;
use shard_support::{HEAD_ON, OVERTAKE};

fn suite_dir(root: &Path, name: &str, manifest: Option<&str>) -> PathBuf {
    let d = root.join(name);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("a_head_on.toml"), HEAD_ON).unwrap();
    std::fs::write(d.join("b_overtake.toml"), OVERTAKE).unwrap();
    if let Some(m) = manifest {
        std::fs::write(d.join("suite.toml"), m).unwrap();
    }
    d
}

fn request(top: &Path, root: Option<&Path>) -> PlanRequest {
    PlanRequest {
        top_suite: top.to_path_buf(),
        suites_root: root.map(Path::to_path_buf),
        ablations: true,
        methods: None,
        runs: None,
        base: EvalOptions { cpu_slowdowns: vec![1.0, 4.0], plots: false, progress: false, ..Default::default() },
    }
}

#[test]
fn the_plan_lists_the_top_suite_every_test_suite_and_the_ablations() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let top = suite_dir(root, "paper", Some("description = \"the paper's eight\"\nstress = true\nrole = \"test\"\n"));
    suite_dir(root, "mirrored", Some("description = \"mirror images\"\nruns = 3\nrole = \"test\"\n"));
    suite_dir(root, "right_of_way", Some("methods = [\"ra-mpcc\", \"lmpcc\", \"ra-mpcc-no-row\"]\nstress = false\n"));
    suite_dir(root, "tuning", Some("role = \"tuning\"\n"));
    suite_dir(root, "no_manifest", None);
    let plan = EvalPlan::build(&request(&top, Some(root))).unwrap();
    let names: Vec<(&str, &str, SuiteKind)> = plan.suites.iter().map(|s| (s.name.as_str(), s.subdir.as_str(), s.kind.clone())).collect();
    assert_eq!(
        names,
        vec![("paper", "", SuiteKind::Top), ("mirrored", "mirrored", SuiteKind::Test), ("right_of_way", "right_of_way", SuiteKind::Test), ("ablation", "ablation", SuiteKind::Ablation)],
        "tuning suites and folders without suite.toml are not evaluated"
    );
    let [paper, mirrored, row, ablation] = &plan.suites[..] else { unreachable!() };
    let three: Vec<String> = ["ra-mpcc", "lmpcc", "bfs-nmpc"].iter().map(|s| s.to_string()).collect();
    // The top-level suite: the comparison's methods at every K.
    assert_eq!((&paper.options.methods, paper.options.runs, paper.options.slowdowns()), (&three, 10, vec![1.0, 4.0]));
    assert_eq!(paper.description, "the paper's eight");
    // A test suite: its runs; stress defaults to false (the first K only).
    assert_eq!((&mirrored.options.methods, mirrored.options.runs, mirrored.options.slowdowns()), (&three, 3, vec![1.0]));
    assert_eq!(mirrored.description, "mirror images");
    // Its methods, an ablation variant among them.
    assert_eq!(row.options.methods, vec!["ra-mpcc", "lmpcc", "ra-mpcc-no-row"]);
    // The ablations: the three variants on the top-level suite at the first K.
    assert_eq!((&ablation.options.methods, ablation.options.suite_dir.as_path(), ablation.options.slowdowns()), (&vec!["ra-mpcc-paper-h".to_string(), "lmpcc-paper-h".into(), "ra-mpcc-no-row".into()], top.as_path(), vec![1.0]));
    for s in &plan.suites {
        s.options.validate().unwrap();
    }
}

#[test]
fn explicit_methods_and_runs_apply_to_every_suite_and_options_switch_parts_off() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let top = suite_dir(root, "paper", None);
    suite_dir(root, "other", Some("methods = [\"lmpcc\"]\nruns = 3\n"));
    let mut req = request(&top, Some(root));
    req.methods = Some(vec!["bfs-nmpc".into()]);
    req.runs = Some(2);
    let plan = EvalPlan::build(&req).unwrap();
    assert_eq!(plan.suites.len(), 3);
    for s in &plan.suites[..2] {
        assert_eq!((s.options.methods.clone(), s.options.runs), (vec!["bfs-nmpc".to_string()], 2), "{}", s.name);
    }
    // No suite.toml at the top: a stress suite all the same (every K).
    assert_eq!(plan.suites[0].options.slowdowns(), vec![1.0, 4.0]);
    req.ablations = false;
    req.suites_root = None;
    let plan = EvalPlan::build(&req).unwrap();
    assert_eq!(plan.suites.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(), vec!["paper"]);
}

#[test]
fn a_bad_suite_toml_is_an_error_naming_the_file_and_key() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let top = suite_dir(root, "paper", None);
    let bad = suite_dir(root, "bad", Some("role = \"test\"\nrunz = 3\n"));
    let e = EvalPlan::build(&request(&top, Some(root))).err().unwrap().to_string();
    assert!(e.contains(&bad.join("suite.toml").display().to_string()) && e.contains("runz"), "{e}");
    std::fs::write(bad.join("suite.toml"), "runs = 0\n").unwrap();
    let e = EvalPlan::build(&request(&top, Some(root))).err().unwrap().to_string();
    assert!(e.contains("runs"), "{e}");
    std::fs::write(bad.join("suite.toml"), "methods = [\"ra-mpcc\", \"ra-mpcc\"]\n").unwrap();
    let e = EvalPlan::build(&request(&top, Some(root))).err().unwrap().to_string();
    assert!(e.contains("listed twice"), "{e}");
    // A suite may not take the ablation section's name.
    std::fs::remove_dir_all(&bad).unwrap();
    suite_dir(root, "ablation", Some("role = \"test\"\n"));
    let e = EvalPlan::build(&request(&top, Some(root))).err().unwrap().to_string();
    assert!(e.contains("cannot be named `ablation`"), "{e}");
}

#[test]
fn every_entry_carries_its_description_into_its_report() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let top = suite_dir(root, "paper", Some("description = \"eight\"\n"));
    suite_dir(root, "other", Some("description = \"mirror images\"\n"));
    let plan = EvalPlan::build(&request(&top, Some(root))).unwrap();
    let d: Vec<&str> = plan.suites.iter().map(|s| s.options.description.as_str()).collect();
    assert_eq!(d[..2], ["eight", "mirror images"]);
    assert!(d[2].contains("ablation"));
}

#[test]
fn the_report_states_what_was_tuned_on_what_from_the_committed_result() {
    // The real suites: the committed h tuning result and today's defaults.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let t = canal_sim::tuning::TuningStatement::read(&root);
    assert_eq!(t.problem, None);
    assert_eq!(t.param, "h");
    assert_eq!(t.paper_value, 4.8);
    assert!(t.tuning_suites.iter().any(|d| d.ends_with("tuning")), "{:?}", t.tuning_suites);
    let r = t.recorded.as_ref().expect("scenarios/tuning_h.json is read");
    assert!(r.fingerprint_matches, "scenarios/tuning changed since scenarios/tuning_h.json was written");
    for m in ["ra-mpcc", "lmpcc"] {
        assert_eq!(r.chosen.get(m), t.in_use.get(m), "{m}: the value evaluated is the procedure's choice");
    }
    let text = t.render();
    assert!(text.starts_with("## Tuning\n"));
    for (m, v) in &t.in_use {
        // The value evaluated is its method's sole tied optimum (the committed result has one per method).
        assert_eq!(r.optimal[m], vec![*v], "{m}");
        assert!(text.contains(&format!("| {m} | {v} | {v} | {v} | {} |", t.paper_value)), "{m}: {text}");
    }
    assert!(!text.contains("not the choice") && !text.contains("stale"), "{text}");
    // A plan over these suites carries it into the top-level report.
    let plan = EvalPlan::build(&request(&root.join("paper"), Some(&root))).unwrap();
    assert_eq!(plan.tuning.as_ref(), Some(&t));
}

#[test]
fn a_missing_tuning_result_is_stated_not_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let top = suite_dir(root, "paper", Some("description = \"eight\"\n"));
    suite_dir(root, "tuning", Some("role = \"tuning\"\n"));
    let plan = EvalPlan::build(&request(&top, Some(root))).unwrap();
    let t = plan.tuning.expect("a suites root gives a statement");
    assert!(t.recorded.is_none());
    assert!(t.problem.as_deref().is_some_and(|p| p.contains("tuning_h.json")), "{:?}", t.problem);
    assert_eq!(t.tuning_suites.len(), 1);
    let text = t.render();
    assert!(text.contains("No tuning result could be read"), "{text}");
    // A malformed one names the file.
    std::fs::write(root.join("tuning_h.json"), "{ \"format\": 3 }").unwrap();
    let t = canal_sim::tuning::TuningStatement::read(root);
    assert!(t.problem.as_deref().is_some_and(|p| p.contains("tuning_h.json")), "{:?}", t.problem);
    // Without a suites root (the top-level suite only) there is none.
    let mut req = request(&top, None);
    req.ablations = false;
    assert!(EvalPlan::build(&req).unwrap().tuning.is_none());
}
