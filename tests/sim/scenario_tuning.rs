//! The tuning procedure (`ra-mpcc tune`, `canal_sim::tuning`): refuses a test suite, is
//! deterministic, chooses by its stated objective and tie rule, and the committed planner
//! defaults are optima of the procedure on the committed tuning suite.

use std::path::Path;

use canal_planner::mpcc::Method;
use canal_sim::tuning::{choose, mpc_method, read_result, rerun, shortfall_units, suite_fingerprint, tune, TuneError, TuneOptions, TuneParam, FORMAT};

fn scenarios_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

#[test]
fn tuning_refuses_a_test_suite() {
    let opts = TuneOptions { suite_dir: scenarios_dir().join("paper"), values: vec![1.5], ..TuneOptions::default() };
    assert!(matches!(tune(&opts), Err(TuneError::NotATuningSuite { .. })));
    assert!("h".parse::<TuneParam>().is_ok() && "q_row".parse::<TuneParam>().is_ok());
    let e = "spread".parse::<TuneParam>().unwrap_err();
    assert!(e.contains("spread") && e.contains("h"), "{e}");
    let bfs = TuneOptions { suite_dir: scenarios_dir().join("tuning"), values: vec![1.5], methods: Some(vec!["bfs-nmpc".into()]), ..TuneOptions::default() };
    assert!(matches!(tune(&bfs), Err(TuneError::InvalidOptions(m)) if m.contains("bfs-nmpc")));
}

/// The objective decides; among tied candidates the paper's value wins, else the one closest
/// to it by ratio, else the first listed.
#[test]
fn tie_rule_prefers_the_paper_value() {
    let paper = 4.8;
    // A strictly better value wins whatever its distance from the paper.
    assert_eq!(choose(&[(0.5, [0, 0, 1, 9]), (1.5, [0, 0, 2, 0]), (4.8, [0, 0, 2, 0])], paper), Some(0.5));
    // Collisions before goals before RH before the comfort shortfall.
    assert_eq!(choose(&[(1.0, [1, 0, 0, 0]), (2.0, [0, 3, 9, 9]), (4.8, [0, 4, 0, 0])], paper), Some(2.0));
    // Equal on the first three: the smaller comfort shortfall wins before the tie rule.
    assert_eq!(choose(&[(1.5, [0, 0, 2, 14]), (3.0, [0, 0, 2, 5]), (4.8, [0, 0, 2, 16])], paper), Some(3.0));
    // Tied with the paper's value: the paper's value, wherever it is listed.
    assert_eq!(choose(&[(1.5, [0, 0, 0, 1]), (3.0, [0, 0, 0, 1]), (4.8, [0, 0, 0, 1])], paper), Some(4.8));
    // Tied without it: the closest by ratio (3 is a factor 1.6 from 4.8, 1 a factor 4.8).
    assert_eq!(choose(&[(1.0, [0, 0, 0, 0]), (3.0, [0, 0, 0, 0]), (4.8, [0, 0, 0, 1])], paper), Some(3.0));
    // Equally close: the first listed.
    assert_eq!(choose(&[(2.4, [0, 0, 0, 0]), (9.6, [0, 0, 0, 0])], paper), Some(2.4));
    assert_eq!(choose(&[], paper), None);
    assert_eq!(TuneParam::H.paper_value(), canal_sim::methods::PAPER_H);
    // The shortfall ranks in whole 0.1 m, rounded.
    assert_eq!((shortfall_units(0.0), shortfall_units(0.04), shortfall_units(0.06), shortfall_units(1.385), shortfall_units(f64::NAN)), (0, 0, 1, 14, 0));
}

/// The comfort-shortfall metric agrees with a recomputation from the run record and the
/// per-encounter metrics (CPA clearance and time): per encounter max(0, D_c - clearance) with
/// the planner's `ComfortDistance` at the relative speed at the CPA.
#[test]
fn comfort_shortfall_is_recomputed_from_the_run() {
    use canal_sim::metrics::comfort::{ComfortShortfall, COMFORT_SHORTFALL_KEY};
    let suite = scenarios_dir().join("tuning");
    let scenarios = canal_sim::scenario::load_suite(&suite).unwrap();
    // A canal overtake: the case where the comfort distance is short at some h.
    let s = scenarios.iter().find(|s| s.name() == "tune_canal_overtaking_motorboat").unwrap();
    let mut set = canal_sim::metrics::try_standard_metrics().unwrap();
    set.push(ComfortShortfall).unwrap();
    let registry = canal_sim::tuning::variant_registry(TuneParam::H, 4.8);
    let (rec, agents) = canal_sim::eval::run_one_with(s, "ra-mpcc", 0, 1, &registry, &canal_sim::metrics::NormZones::default(), canal_sim::ComputeModel::default(), &set).unwrap();
    let ego = agents.iter().find(|a| a.vessel == 0).unwrap();
    let settings = canal_planner::mpcc::PlannerSettings::default();
    let mut expected = 0.0;
    let encounters = ego.get("encounters").and_then(|v| v.as_array()).unwrap();
    assert!(!encounters.is_empty());
    for e in encounters {
        let other = e["other"].as_u64().unwrap() as usize;
        let t = e["t_cpa"].as_f64().unwrap();
        let sample = rec.samples.iter().find(|x| x.t == t).unwrap();
        let (me, o) = (sample.vessels[0].unwrap(), sample.vessels[other].unwrap());
        let d_c = settings.seamanship.comfort.distance(rec.vessels[other].length, (o[3] - me[3]).hypot(o[4] - me[4]), settings.delta);
        expected += (d_c - e["cpa_clearance_m"].as_f64().unwrap()).max(0.0);
    }
    let got = ego.get(COMFORT_SHORTFALL_KEY).unwrap();
    assert!((got["comfort_shortfall_m"].as_f64().unwrap() - expected).abs() < 1e-12, "{got} vs {expected}");
    assert_eq!(got["encounters"].as_u64().unwrap() as usize, encounters.len());
    assert!(got["head_on_port_turn_deg"].as_f64().unwrap() >= 0.0);
}

/// A one-scenario tuning suite, one run per value: the same value scores the same in two
/// calls (deterministic budgets), the grid and the choice follow from the recorded runs.
#[test]
fn tuning_is_deterministic_and_chooses_by_the_objective() {
    let dir = tempfile::tempdir().unwrap();
    let src = scenarios_dir().join("tuning").join("tune_head_on_fast_motorboat_mirror.toml");
    std::fs::copy(&src, dir.path().join("s.toml")).unwrap();
    std::fs::write(dir.path().join("suite.toml"), "description = \"t\"\nmethods = [\"ra-mpcc\"]\nruns = 1\nrole = \"tuning\"\n").unwrap();
    let base = TuneOptions { suite_dir: dir.path().to_path_buf(), param: TuneParam::H, values: vec![1.5], threads: Some(1), ..TuneOptions::default() };
    let one = tune(&base).unwrap();
    let two = tune(&TuneOptions { values: vec![4.8, 1.5], ..base.clone() }).unwrap();
    assert_eq!(one.grid[0], two.grid[1], "the same value must score the same");
    assert_eq!(one.records[0], two.records[1]);
    assert_eq!((one.runs, one.grid[0].per_method["ra-mpcc"].runs, two.records.len()), (1, 1, 2));
    let (grid, chosen) = two.recompute();
    assert_eq!((grid, chosen.clone()), (two.grid.clone(), two.chosen.clone()));
    let objectives: Vec<_> = two.grid.iter().map(|p| (p.value, p.per_method["ra-mpcc"].objective)).collect();
    assert_eq!(chosen["ra-mpcc"], choose(&objectives, 4.8).unwrap());
    assert_eq!(two.planner_default["ra-mpcc"], TuneParam::H.planner_default(Method::RaMpcc));
    assert_eq!(two.default_agrees, two.chosen["ra-mpcc"] == two.planner_default["ra-mpcc"]);
    let json = serde_json::to_value(&two).unwrap();
    assert!(two.optimal["ra-mpcc"].contains(&two.chosen["ra-mpcc"]));
    for key in ["format", "suite", "suite_fingerprint", "param", "methods", "runs", "seed", "objective", "values", "paper_value", "grid", "chosen", "planner_default", "default_agrees", "optimal", "default_optimal", "records"] {
        assert!(json.get(key).is_some(), "{key}");
    }
}

/// The committed tuning result (`scenarios/tuning_h.json`, written by
/// `ra-mpcc tune --out scenarios/tuning_h.json`) is the procedure's result on the committed
/// tuning suite, and each MPC method's h default is its choice. Fails when the suite changed
/// (fingerprint), when the recorded choice does not follow from the recorded runs, when a
/// default is not the choice, or when a spot-checked run no longer gives its recorded outcome
/// (the planner changed: re-run the tuning and adopt its choice).
#[test]
fn committed_h_defaults_are_tuning_optima() {
    let suite = scenarios_dir().join("tuning");
    let recorded = read_result(&scenarios_dir().join("tuning_h.json")).unwrap();
    assert_eq!(recorded.param, TuneParam::H);
    assert_eq!(recorded.format, FORMAT);
    assert_eq!(recorded.suite_fingerprint, suite_fingerprint(&suite).unwrap(), "scenarios/tuning changed since scenarios/tuning_h.json was written: re-run `ra-mpcc tune --out scenarios/tuning_h.json`");
    let loaded: Vec<String> = canal_sim::scenario::load_suite(&suite).unwrap().iter().map(|s| s.name().to_string()).collect();
    assert_eq!(recorded.scenarios, loaded);
    assert_eq!(recorded.records.len(), recorded.values.len() * recorded.scenarios.len() * recorded.methods.len() * recorded.runs, "every run of the grid is recorded");
    let (grid, chosen) = recorded.recompute();
    assert_eq!(grid, recorded.grid);
    assert_eq!(chosen, recorded.chosen);
    assert_eq!(recorded.methods, ["ra-mpcc", "lmpcc"], "both MPC methods are tuned");
    let optimal = canal_sim::tuning::TuneResult::optimal_values(&grid, &recorded.methods);
    for (m, v) in &recorded.chosen {
        let method = mpc_method(m).unwrap();
        let default = TuneParam::H.planner_default(method);
        assert!(optimal[m].contains(v));
        assert_eq!(default, *v, "{m}'s default h = {default} is not the tuning choice {v} (scenarios/tuning_h.json): adopt the choice");
    }
    // Spot check: per method, the first run at its chosen value with a violation or a comfort
    // shortfall (else the first at that value) gives the recorded outcome today.
    for (m, v) in &recorded.chosen {
        let at: Vec<_> = recorded.records.iter().filter(|r| &r.method == m && r.value == *v).collect();
        let r = at.iter().find(|r| r.rh + r.lh > 0 || shortfall_units(r.comfort_shortfall_m) > 0).unwrap_or(&at[0]);
        let now = rerun(&suite, TuneParam::H, r, recorded.seed).unwrap();
        assert_eq!(
            (now.failed, now.collision, now.reached_goal, now.rh, now.lh, shortfall_units(now.comfort_shortfall_m)),
            (r.failed, r.collision, r.reached_goal, r.rh, r.lh, shortfall_units(r.comfort_shortfall_m)),
            "{} run {} of {m} at h = {v} no longer gives its recorded outcome: the planner changed; re-run the tuning",
            r.scenario,
            r.run
        );
    }
}
