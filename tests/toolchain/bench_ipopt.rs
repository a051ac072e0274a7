//! canal-bench-v1: our converged SQP against CasADi+IPOPT (`python -m codegen ipopt-solve`) on
//! the same snapshots from the same starting guess, and the shape of the bench result.
//!
//! Objectives are compared only where both solvers converged to the same local minimum
//! (states within `SAME_MINIMUM_TOL`); the first snapshot (cold, zero-input rollout) must be in
//! that case. Needs a Python with CasADi, found as the build finds it (the build needs one too).

use mpc_runtime::sqp::{SqpSettings, SqpSolver, SqpStatus};
use canal_bench::{
    closed_loop, max_abs_diff, measured_state, params_at, rel_diff, run_canal_bench, zero_input_rollout, BenchOptions, IpoptReference, Snapshot,
    EGO_START, SAME_MINIMUM_TOL,
};
use canal_bench::solvers::canal_bench_v1::{self as cb, Kernels};
use canal_planner::vessel;

/// Relative objective agreement required at the same local minimum.
const OBJECTIVE_REL_TOL: f64 = 1e-5;

fn reference() -> IpoptReference {
    IpoptReference::new(None, std::path::Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap_or_else(|e| panic!("{e}"))
}

struct Comparison {
    sqp_status: SqpStatus,
    ipopt_success: bool,
    max_state_diff: f64,
    max_input_diff: f64,
    rel_objective_diff: f64,
    sqp_objective: f64,
    ipopt_objective: f64,
}

/// Both solvers from the same primal guess (zero multipliers on both sides).
fn compare(reference: &mut IpoptReference, snapshot: &Snapshot, guess: (&[f64], &[f64])) -> Comparison {
    let problem = snapshot.problem().unwrap();
    let mut solver = SqpSolver::new(Kernels::new(), SqpSettings::default()).unwrap();
    solver.set_initial_guess(guess.0, guess.1).unwrap();
    let report = *solver.solve(&problem).unwrap();
    let ip = reference.solve(snapshot, guess).unwrap();
    Comparison {
        sqp_status: report.status,
        ipopt_success: ip.success,
        max_state_diff: max_abs_diff(solver.states(), &ip.states()),
        max_input_diff: max_abs_diff(solver.inputs(), &ip.inputs()),
        rel_objective_diff: rel_diff(report.objective, ip.objective),
        sqp_objective: report.objective,
        ipopt_objective: ip.objective,
    }
}

#[test]
fn first_snapshot_cold_from_rollout_agrees_with_ipopt() {
    let mut reference = reference();
    let z0 = vessel::State::from_column_slice(&EGO_START);
    let snapshot = Snapshot { time: 0.0, x0: measured_state(&z0), params: params_at(0.0).unwrap() };
    let (gx, gu) = zero_input_rollout(&snapshot).unwrap();
    let c = compare(&mut reference, &snapshot, (&gx, &gu));
    eprintln!(
        "first snapshot: SQP {:?} J = {:.10}, IPOPT J = {:.10}, rel diff {:.2e}, max |dx| {:.2e}, max |du| {:.2e}",
        c.sqp_status, c.sqp_objective, c.ipopt_objective, c.rel_objective_diff, c.max_state_diff, c.max_input_diff
    );
    assert_eq!(c.sqp_status, SqpStatus::Converged);
    assert!(c.ipopt_success, "IPOPT did not converge on the first snapshot");
    assert!(c.max_state_diff < SAME_MINIMUM_TOL, "different local minima: max state difference {:.3e}", c.max_state_diff);
    assert!(c.rel_objective_diff < OBJECTIVE_REL_TOL, "objectives {} vs {}: rel diff {:.3e}", c.sqp_objective, c.ipopt_objective, c.rel_objective_diff);
}

#[test]
fn closed_loop_snapshots_agree_with_ipopt() {
    let mut reference = reference();
    // 60 steps: free running, then following obstacle 1 with its ellipse active
    let run = closed_loop(SqpSettings::default(), 60, None, false).unwrap();
    let mut compared = 0;
    let mut compared_with_obstacle_active = 0;
    for &k in &[5, 20, 35, 50, 59] {
        let rec = &run.steps[k];
        // same start for both: the shifted previous SQP solution the closed loop started from
        let c = compare(&mut reference, &rec.snapshot, (&rec.guess.0, &rec.guess.1));
        eprintln!(
            "step {k}: SQP {:?}, IPOPT success {}, rel obj diff {:.2e}, max |dx| {:.2e}, obstacle active {:?}",
            c.sqp_status, c.ipopt_success, c.rel_objective_diff, c.max_state_diff, rec.active.obstacle
        );
        assert!(c.ipopt_success, "IPOPT failed at step {k}");
        if c.sqp_status == SqpStatus::Converged && c.max_state_diff < SAME_MINIMUM_TOL {
            assert!(c.rel_objective_diff < OBJECTIVE_REL_TOL, "step {k}: objectives {} vs {}: rel diff {:.3e}", c.sqp_objective, c.ipopt_objective, c.rel_objective_diff);
            compared += 1;
            compared_with_obstacle_active += usize::from(rec.active.obstacle.iter().any(|&a| a));
        }
    }
    assert!(compared >= 3, "only {compared} of 5 snapshots reached the same minimum with both solvers");
    assert!(compared_with_obstacle_active >= 1, "no compared snapshot had an active obstacle constraint");
}

fn field<'a>(v: &'a serde_json::Value, path: &[&str]) -> &'a serde_json::Value {
    path.iter().fold(v, |v, k| v.get(k).unwrap_or_else(|| panic!("missing field {}", path.join("."))))
}

fn number(v: &serde_json::Value, path: &[&str]) -> f64 {
    field(v, path).as_f64().unwrap_or_else(|| panic!("{} is not a number", path.join(".")))
}

fn check_solver_fields(v: &serde_json::Value, solver: &str, steps: usize) {
    for key in ["median_ms", "p90_ms", "max_ms", "mean_iterations", "first_objective"] {
        assert!(number(v, &[solver, key]).is_finite(), "{solver}.{key}");
    }
    let (med, p90, max) = (number(v, &[solver, "median_ms"]), number(v, &[solver, "p90_ms"]), number(v, &[solver, "max_ms"]));
    assert!(0.0 < med && med <= p90 && p90 <= max, "{solver}: median {med}, p90 {p90}, max {max}");
    let failures = field(v, &[solver, "failures"]).as_u64().unwrap() as usize;
    assert!(failures <= steps);
    let statuses = field(v, &[solver, "statuses"]).as_object().unwrap();
    assert_eq!(statuses.values().map(|c| c.as_u64().unwrap() as usize).sum::<usize>(), steps, "{solver}: status counts");
}

#[test]
fn bench_json_with_ipopt_on_3_steps() {
    let opts = BenchOptions { steps: 3, ..Default::default() };
    let result = run_canal_bench(&opts).unwrap();
    eprintln!("{result}");
    let v: serde_json::Value = serde_json::from_str(&result.to_json()).unwrap();
    assert_eq!(field(&v, &["bench"]), "canal-bench-v1");
    for solver in ["sqp", "rti", "ipopt"] {
        check_solver_fields(&v, solver, 3);
    }
    let ratio = number(&v, &["ratio_ipopt_over_sqp"]);
    assert!((ratio - number(&v, &["ipopt", "median_ms"]) / number(&v, &["sqp", "median_ms"])).abs() < 1e-12);
    // both start from the same zero-input rollout: the first solves reach the same minimum
    if field(&v, &["trace", "sqp_status"])[0] == "Converged" {
        let (a, b) = (number(&v, &["sqp", "first_objective"]), number(&v, &["ipopt", "first_objective"]));
        assert!(rel_diff(a, b) < OBJECTIVE_REL_TOL, "first objectives {a} vs {b}");
    }
    for key in ["obstacle_ellipse", "starboard_wall_and_obstacle_2", "thrust_bound", "state_bound", "wall"] {
        for part in [&["sqp_active"][..], &["rti_active"], &["ipopt_details", "active"]] {
            let mut p = part.to_vec();
            p.push(key);
            let f = number(&v, &p);
            assert!((0.0..=1.0).contains(&f), "{} = {f}", p.join("."));
        }
    }
    for part in ["sqp_closed_loop", "rti_closed_loop"] {
        let c = field(&v, &[part, "min_clearance_m"]).as_array().unwrap();
        assert_eq!(c.len(), 2);
        // at t <= 0.6 s the bow disc ends before x = 1.3 and obstacle 1's stern is beyond 9.5
        let clearance = c[0].as_f64().unwrap();
        assert!(clearance > 8.0 && clearance < 9.5, "{part}: clearance to obstacle 1 {clearance}");
    }
    for key in ["kernels_ms", "qp_ms", "line_search_ms", "qp_iterations_per_sqp_iteration"] {
        assert!(number(&v, &["sqp_breakdown", key]) >= 0.0, "sqp_breakdown.{key}");
    }
    assert!(field(&v, &["machine", "cpu"]).is_string());
    assert_eq!(field(&v, &["trace", "ipopt_ms"]).as_array().unwrap().len(), 3);
    assert_eq!(number(&v, &["ipopt_details", "settings", "ipopt.tol"]), 1e-6);
    assert_eq!(field(&v, &["ipopt_details", "settings", "ipopt.linear_solver"]), "mumps");
}

#[test]
fn bench_json_without_ipopt_on_10_steps() {
    let opts = BenchOptions { steps: 10, run_ipopt: false, ..Default::default() };
    let result = run_canal_bench(&opts).unwrap();
    let v: serde_json::Value = serde_json::from_str(&result.to_json()).unwrap();
    check_solver_fields(&v, "sqp", 10);
    check_solver_fields(&v, "rti", 10);
    assert!(field(&v, &["ipopt"]).is_null() && field(&v, &["ratio_ipopt_over_sqp"]).is_null());
    let status = field(&v, &["trace", "sqp_status"]).as_array().unwrap();
    assert_eq!(status.len(), 10);
    let not_converged = status.iter().filter(|s| *s != "Converged").count();
    assert_eq!(field(&v, &["sqp", "failures"]).as_u64().unwrap() as usize, not_converged);
    let its = field(&v, &["trace", "sqp_iterations"]).as_array().unwrap();
    let mean = its.iter().map(|i| i.as_f64().unwrap()).sum::<f64>() / 10.0;
    assert!((mean - number(&v, &["sqp", "mean_iterations"])).abs() < 1e-12);
    // the table names every solver that ran
    let table = result.to_string();
    assert!(table.contains("SQP (converged)") && table.contains("RTI (own closed loop)") && !table.contains("IPOPT (replay"));
    let _ = cb::N;
}
