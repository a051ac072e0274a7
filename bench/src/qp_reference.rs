//! The QP solver against HPIPM on the same QPs, in the same run.
//!
//! Two sets of QPs from the benchmark's closed loops, each with the settings it was solved
//! with: the QP of every RTI step (`rti`: one full QP per control period, the real-time
//! case), and the last QP of every converged SQP solve (`sqp_last`: near the solution, the
//! step is small). Each is solved again, cold, by our interior-point method (with the
//! generated solver's sized stage kernels, as in the SQP) and by HPIPM
//! (`python -m codegen hpipm-qp`, `codegen/hpipm.py`: CasADi's `libhpipm.so` through its C
//! API, only the `d_ocp_qp_ipm_solve` call timed). Both get the same tolerances and iteration
//! limit and start cold; each QP is solved [`REPEATS`] times and its median time kept.
//!
//! Figures per solver: `us_per_ipm_iteration` as the issue defines it (total solve time over
//! total interior-point iterations, so per-solve work is spread over the iterations), and a
//! least-squares fit `time = per_solve_us + marginal_us_per_ipm_iteration * iterations` over
//! the QPs, which separates the cost of one more iteration from the per-solve set-up. The
//! objectives are compared QP by QP (difference over `max(1, |objective|)`: these QPs are in
//! step form, their objectives are often 1e-7; and within the duality gap the tolerances
//! allow), which also checks that both solved the same problem.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use mpc_runtime::qp::{OcpQp, QpSettings, QpSolution, QpSolver, QpStatus};
use canal_sim::stats::{linear_fit, median};
use mpc_runtime::OcpKernels;
use serde::{Deserialize, Serialize};

use crate::solvers::canal_bench_v1::Kernels;
use crate::{run_codegen_tool, BenchError, ClosedLoop};

/// Timed solves per QP (the median is kept).
pub const REPEATS: usize = 5;
/// HPIPM modes run (`enum hpipm_mode`): SPEED is its fastest relative-formulation mode,
/// BALANCE acados's default.
pub const HPIPM_MODES: [&str; 2] = ["SPEED", "BALANCE"];
/// Objective difference (over `max(1, |objective|)`) under which two solves count as the
/// same solution.
pub const SAME_OBJECTIVE_TOL: f64 = 1e-6;

/// One solver's figures over the QP set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QpSolverFigures {
    /// QPs solved (status solved / success).
    pub solved: usize,
    /// QPs not solved, by status.
    pub failures: BTreeMap<String, usize>,
    /// Interior-point iterations per QP (mean over all QPs).
    pub iterations_per_qp: f64,
    /// Total solve time over total interior-point iterations [µs].
    pub us_per_ipm_iteration: f64,
    /// Median solve time [µs].
    pub median_solve_us: f64,
    /// Slope of the least-squares fit of solve time against iterations [µs]: the cost of one
    /// more interior-point iteration.
    pub marginal_us_per_ipm_iteration: f64,
    /// Intercept of that fit [µs]: the per-solve work (checks, set-up, initial point).
    pub per_solve_us: f64,
    /// Of the QPs both solved: largest and median objective difference to ours over
    /// `max(1, |objective|)` (0 for ours).
    pub objective_max_rel_diff: f64,
    /// See `objective_max_rel_diff`.
    pub objective_median_rel_diff: f64,
    /// QPs both solved whose objectives agree to [`SAME_OBJECTIVE_TOL`] (same scaling).
    pub same_objective: usize,
    /// Indices (in the set, step order) of the QPs both solved whose objectives differ.
    pub differing_qps: Vec<usize>,
    /// QPs both solved whose objectives differ by at most [`SAME_OBJECTIVE_TOL`] `max(1, |J|)`
    /// plus `2 m tol_comp` (`m` the QP's inequality sides): an interior point that meets a
    /// complementarity tolerance on the *mean* product (ours) or the largest (HPIPM) has a
    /// duality gap of at most `m tol_comp`, so two correct solves of a convex QP agree to that.
    pub same_within_duality_gap: usize,
}

/// The comparison on one set of QPs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QpSetComparison {
    /// QPs compared.
    pub qps: usize,
    /// Timed solves per QP.
    pub repeats: usize,
    /// Tolerances and iteration limit given to both.
    pub settings: BTreeMap<String, f64>,
    /// Our interior-point method.
    pub ours: QpSolverFigures,
    /// HPIPM, per mode.
    pub hpipm: BTreeMap<String, QpSolverFigures>,
    /// Ours over HPIPM's `us_per_ipm_iteration`, per mode (below 1: ours is faster per iteration).
    pub ratio_ours_over_hpipm_per_ipm_iteration: BTreeMap<String, f64>,
    /// Ours over HPIPM's median solve time, per mode.
    pub ratio_ours_over_hpipm_median_solve: BTreeMap<String, f64>,
    /// Ours over HPIPM's `marginal_us_per_ipm_iteration`, per mode.
    pub ratio_ours_over_hpipm_marginal_iteration: BTreeMap<String, f64>,
}

/// The comparison (the bench JSON's `qp_reference`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QpReference {
    /// Per set of QPs: `rti` (the RTI run's QPs), `sqp_last` (the last QP of each converged
    /// SQP solve).
    pub sets: BTreeMap<String, QpSetComparison>,
    /// The BLASFEO build HPIPM runs on (its target picks the kernels: a generic target has
    /// no AVX2 kernels) and where the libraries were found.
    pub hpipm_build: BTreeMap<String, String>,
    /// How it was measured.
    pub conditions: String,
}

#[derive(Debug, Deserialize)]
struct HpipmRow {
    status: String,
    iterations: i64,
    solve_us: f64,
    objective: Option<f64>,
}

#[derive(Debug, Deserialize)]
struct HpipmOutput {
    casadi_version: String,
    library_dir: String,
    blasfeo_target: String,
    ric_alg: i64,
    modes: BTreeMap<String, Vec<HpipmRow>>,
}

/// JSON of one QP for `codegen/hpipm.py` (infinite bounds become `null`, as serde_json writes
/// non-finite numbers).
fn qp_json(qp: &OcpQp) -> serde_json::Value {
    serde_json::json!({
        "nx": qp.nx,
        "x0": qp.x0,
        "stages": qp.stages.iter().map(|s| serde_json::json!({
            "nu": s.nu, "ng": s.ng, "h": s.h, "g": s.g, "a": s.a, "b": s.b, "bvec": s.bvec,
            "c": s.c, "d": s.d, "lg": s.lg, "ug": s.ug, "lbx": s.lbx, "ubx": s.ubx,
            "lbu": s.lbu, "ubu": s.ubu,
            "soft": s.soft.iter().map(|p| p.map(|p| [p.l1, p.l2])).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

/// One solver's rows: (solved, status, iterations, median time [µs], objective).
type Row = (bool, String, usize, f64, f64);

/// `|a - b| / max(1, |a|, |b|)`.
fn scaled_diff(a: f64, b: f64) -> f64 {
    (a - b).abs() / 1f64.max(a.abs()).max(b.abs())
}

/// `2 m tol_comp` of [`QpSolverFigures::same_within_duality_gap`]: `m` counts the finite sides
/// of the boxes (states from stage 1, x_0 is fixed) and rows, and one slack bound per finite
/// side of a soft row.
fn duality_gap_allowance(qp: &OcpQp, tol_comp: f64) -> f64 {
    let finite = |v: &[f64]| v.iter().filter(|b| b.is_finite()).count();
    let mut m = 0;
    for (k, s) in qp.stages.iter().enumerate() {
        if k > 0 {
            m += finite(&s.lbx) + finite(&s.ubx);
        }
        m += finite(&s.lbu) + finite(&s.ubu) + finite(&s.lg) + finite(&s.ug);
        for (j, soft) in s.soft.iter().enumerate() {
            if soft.is_some() {
                m += usize::from(s.lg.get(j).is_some_and(|b| b.is_finite())) + usize::from(s.ug.get(j).is_some_and(|b| b.is_finite()));
            }
        }
    }
    2.0 * m as f64 * tol_comp
}

fn figures(rows: &[Row], ours: &[Row], gap: &[f64]) -> QpSolverFigures {
    let mut failures = BTreeMap::new();
    for r in rows.iter().filter(|r| !r.0) {
        *failures.entry(r.1.clone()).or_insert(0) += 1;
    }
    let iters: usize = rows.iter().map(|r| r.2).sum();
    let total_us: f64 = rows.iter().map(|r| r.3).sum();
    let times: Vec<f64> = rows.iter().map(|r| r.3).collect();
    // The QPs both solved, once: (index in the set, scaled objective difference, |difference|
    // within the tolerance plus the QP's duality-gap allowance).
    let both: Vec<(usize, f64, bool)> = rows
        .iter()
        .zip(ours)
        .zip(gap)
        .enumerate()
        .filter(|(_, ((r, o), _))| r.0 && o.0)
        .map(|(i, ((r, o), g))| (i, scaled_diff(r.4, o.4), (r.4 - o.4).abs() <= SAME_OBJECTIVE_TOL * 1f64.max(r.4.abs()).max(o.4.abs()) + g))
        .collect();
    let diffs: Vec<f64> = both.iter().map(|b| b.1).collect();
    let same = diffs.iter().filter(|d| **d <= SAME_OBJECTIVE_TOL).count();
    let differing_qps = both.iter().filter(|b| b.1 > SAME_OBJECTIVE_TOL).map(|b| b.0).collect();
    let same_within_duality_gap = both.iter().filter(|b| b.2).count();
    let pts: Vec<(f64, f64)> = rows.iter().filter(|r| r.0).map(|r| (r.2 as f64, r.3)).collect();
    let (per_solve_us, marginal_us_per_ipm_iteration) = linear_fit(&pts);
    QpSolverFigures {
        marginal_us_per_ipm_iteration,
        per_solve_us,
        solved: rows.iter().filter(|r| r.0).count(),
        failures,
        iterations_per_qp: iters as f64 / rows.len().max(1) as f64,
        us_per_ipm_iteration: total_us / iters.max(1) as f64,
        median_solve_us: median(&times),
        objective_max_rel_diff: diffs.iter().copied().fold(0.0, f64::max),
        objective_median_rel_diff: median(&diffs),
        same_objective: same,
        differing_qps,
        same_within_duality_gap,
    }
}

/// Our solves of `qps` (cold, sized stage kernels as in the SQP), `REPEATS` each.
fn solve_ours(qps: &[&(OcpQp, QpSettings)]) -> Result<Vec<Row>, BenchError> {
    let kernels = Kernels::new().stage_kernels();
    let mut rows = Vec::with_capacity(qps.len());
    let mut solver: Option<(QpSolver, QpSettings)> = None;
    for &(qp, settings) in qps {
        let settings = QpSettings { warm_start: false, ..*settings };
        let s = match solver.as_mut() {
            Some((s, current)) if *current == settings && s.horizon() == qp.horizon() => s,
            _ => {
                let mut s = QpSolver::new(qp, settings).map_err(|e| BenchError::Model(format!("QP reference: {e}")))?;
                s.set_stage_kernels(kernels);
                &mut solver.insert((s, settings)).0
            }
        };
        let mut sol = QpSolution::for_qp(qp);
        let mut times = Vec::with_capacity(REPEATS);
        let mut last = None;
        for _ in 0..REPEATS {
            let start = Instant::now();
            let rep = s.solve(qp, &mut sol);
            times.push(start.elapsed().as_secs_f64() * 1e6);
            last = Some(rep);
        }
        let row = match last {
            Some(Ok(rep)) => (rep.status == QpStatus::Solved, format!("{:?}", rep.status), rep.iterations, median(&times), rep.objective),
            Some(Err(e)) => (false, format!("error: {e}"), 0, median(&times), f64::NAN),
            None => (false, "not run".into(), 0, 0.0, f64::NAN),
        };
        rows.push(row);
    }
    Ok(rows)
}

/// Runs `python -m codegen hpipm-qp` on `qps`.
fn solve_hpipm(python: &Path, repo_root: &Path, qps: &[&(OcpQp, QpSettings)]) -> Result<HpipmOutput, BenchError> {
    let settings = qps.first().map(|q| q.1).unwrap_or_default();
    if qps.iter().any(|q| q.1.tol_stat != settings.tol_stat || q.1.max_iter != settings.max_iter) {
        return Err(BenchError::Hpipm("the QPs were solved with different tolerances".into()));
    }
    let input = serde_json::json!({
        "settings": {
            "tol_stat": settings.tol_stat, "tol_eq": settings.tol_eq, "tol_ineq": settings.tol_ineq,
            "tol_comp": settings.tol_comp, "max_iter": settings.max_iter,
        },
        "repeats": REPEATS,
        "modes": HPIPM_MODES,
        "qps": qps.iter().map(|q| qp_json(&q.0)).collect::<Vec<_>>(),
    });
    let text = run_codegen_tool(python, repo_root, &["hpipm-qp"], &input, BenchError::Hpipm)?;
    serde_json::from_str::<HpipmOutput>(&text).map_err(|e| BenchError::Hpipm(format!("`hpipm-qp` output: {e}")))
}

/// The comparison on one set of QPs.
fn compare_set(python: &Path, repo_root: &Path, qps: &[&(OcpQp, QpSettings)]) -> Result<(QpSetComparison, BTreeMap<String, String>), BenchError> {
    let ours = solve_ours(qps)?;
    let hp = solve_hpipm(python, repo_root, qps)?;
    let mut hpipm = BTreeMap::new();
    let (mut ratio_iter, mut ratio_median, mut ratio_marginal) = (BTreeMap::new(), BTreeMap::new(), BTreeMap::new());
    let gap: Vec<f64> = qps.iter().map(|(qp, s)| duality_gap_allowance(qp, s.tol_comp)).collect();
    let ours_fig = figures(&ours, &ours, &gap);
    for (mode, rows) in &hp.modes {
        if rows.len() != qps.len() {
            return Err(BenchError::Hpipm(format!("mode {mode}: {} results for {} QPs", rows.len(), qps.len())));
        }
        let rows: Vec<Row> = rows
            .iter()
            .map(|r| (r.status == "SUCCESS", r.status.clone(), r.iterations.max(0) as usize, r.solve_us, r.objective.unwrap_or(f64::NAN)))
            .collect();
        let fig = figures(&rows, &ours, &gap);
        ratio_iter.insert(mode.clone(), ours_fig.us_per_ipm_iteration / fig.us_per_ipm_iteration);
        ratio_median.insert(mode.clone(), ours_fig.median_solve_us / fig.median_solve_us);
        ratio_marginal.insert(mode.clone(), ours_fig.marginal_us_per_ipm_iteration / fig.marginal_us_per_ipm_iteration);
        hpipm.insert(mode.clone(), fig);
    }
    let s = qps[0].1;
    let settings = BTreeMap::from([
        ("tol_stat".to_string(), s.tol_stat),
        ("tol_eq".to_string(), s.tol_eq),
        ("tol_ineq".to_string(), s.tol_ineq),
        ("tol_comp".to_string(), s.tol_comp),
        ("max_iter".to_string(), s.max_iter as f64),
    ]);
    let build = BTreeMap::from([
        ("casadi_version".to_string(), hp.casadi_version),
        ("library_dir".to_string(), hp.library_dir),
        ("blasfeo_target".to_string(), hp.blasfeo_target),
        ("ric_alg".to_string(), hp.ric_alg.to_string()),
    ]);
    let set = QpSetComparison {
        qps: qps.len(),
        repeats: REPEATS,
        settings,
        ours: ours_fig,
        hpipm,
        ratio_ours_over_hpipm_per_ipm_iteration: ratio_iter,
        ratio_ours_over_hpipm_median_solve: ratio_median,
        ratio_ours_over_hpipm_marginal_iteration: ratio_marginal,
    };
    Ok((set, build))
}

/// The QPs a closed loop's successful steps solved last, with their settings (borrowed: the
/// run keeps them).
fn qps_of(run: &ClosedLoop) -> Vec<&(OcpQp, QpSettings)> {
    run.steps.iter().filter(|s| s.success).filter_map(|s| s.qp.as_ref()).collect()
}

/// The comparison on the QPs of the RTI run (if given) and of the SQP run (module docs).
pub fn qp_reference(python: &Path, repo_root: &Path, sqp_run: &ClosedLoop, rti_run: Option<&ClosedLoop>) -> Result<QpReference, BenchError> {
    let mut sets = BTreeMap::new();
    let mut build = BTreeMap::new();
    for (name, run) in [("rti", rti_run), ("sqp_last", Some(sqp_run))] {
        let Some(run) = run else { continue };
        let qps = qps_of(run);
        if qps.is_empty() {
            return Err(BenchError::Hpipm(format!("{name}: no successful step to take QPs from")));
        }
        let (set, b) = compare_set(python, repo_root, &qps)?;
        sets.insert(name.to_string(), set);
        build = b;
    }
    Ok(QpReference {
        sets,
        hpipm_build: build,
        conditions: "one thread, after the closed loops; each QP solved cold REPEATS times in a row by \
                     each solver, median kept; ours: std::time::Instant around QpSolver::solve; HPIPM: \
                     time.perf_counter_ns around d_ocp_qp_ipm_solve (ctypes), data set before the clock"
            .into(),
    })
}
