//! Evaluation pipeline: runs every method on every scenario of a suite with seeded variation,
//! in parallel (rayon) with a progress bar, and writes
//! - `report.md`: Table I (per method: mean % right-handed violations and % collisions over all
//!   runs) with the other metrics and a per-scenario breakdown,
//! - `metrics.json`: the same numbers, machine readable, plus every run's metrics,
//! - `runs/<scenario>__<method>__<run>.json`: one [`RunRecord`] per run,
//! - `figures/`: a trajectory plot per scenario and method (fig. 6 / fig. 10 style) and the
//!   regulation-cost field (fig. 7).
//!
//! Methods are plugged in by name through a [`MethodRegistry`] of controller factories.
//! Each controlled agent of a run is one sample of its method's statistics (in the paper
//! suite that is the ego; in multi-vessel scenarios every Roboat running the method).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::metrics::{self, AgentMetrics, NormZones};
use crate::plot::{self, TrajectoryPlotOptions};
use crate::scenario::{self, Scenario, ScenarioError};
use crate::stats;
use crate::simulator::{self, ComputeModel, Controller, ControllerFactory, FactoryError, RunRecord, ScenarioContext, SimError};

/// Evaluation failures that stop the whole evaluation (a single run's failure does not: it
/// is reported in the run's `error`).
#[derive(Debug, Error)]
pub enum EvalError {
    /// A method name is not in the registry.
    #[error("unknown method `{method}` (registered: {})", if available.is_empty() { "none".to_string() } else { available.join(", ") })]
    UnknownMethod {
        /// Requested.
        method: String,
        /// Registered names.
        available: Vec<String>,
    },
    /// Bad options.
    #[error("invalid evaluation options: {0}")]
    InvalidOptions(String),
    /// A scenario failed to load.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The simulation could not be set up.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Writing outputs failed.
    #[error("cannot write {path}: {message}")]
    Io {
        /// Path.
        path: String,
        /// Why.
        message: String,
    },
    /// A figure failed.
    #[error(transparent)]
    Plot(#[from] plot::PlotError),
}

fn io_err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> EvalError + '_ {
    move |e| EvalError::Io { path: path.display().to_string(), message: e.to_string() }
}

/// Controller factories by method name (`ra-mpcc`, `lmpcc`, `bfs-nmpc`, ...).
#[derive(Clone, Default)]
pub struct MethodRegistry {
    factories: BTreeMap<String, Arc<ControllerFactory>>,
}

impl MethodRegistry {
    /// Empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// Register (or replace) a method.
    pub fn register<F>(&mut self, name: &str, factory: F)
    where
        F: Fn(&ScenarioContext) -> Result<Box<dyn Controller>, FactoryError> + Send + Sync + 'static,
    {
        self.factories.insert(name.to_string(), Arc::new(factory));
    }

    /// Registered names, sorted.
    pub fn names(&self) -> Vec<String> {
        self.factories.keys().cloned().collect()
    }

    /// The factory of a method, or [`EvalError::UnknownMethod`].
    pub fn get(&self, method: &str) -> Result<Arc<ControllerFactory>, EvalError> {
        self.factories.get(method).cloned().ok_or_else(|| EvalError::UnknownMethod { method: method.to_string(), available: self.names() })
    }

    /// Build a controller (the simulator's factory callback).
    pub fn build(&self, method: &str, ctx: &ScenarioContext) -> Result<Box<dyn Controller>, SimError> {
        let f = self.factories.get(method).ok_or_else(|| SimError::UnknownMethod(method.to_string()))?;
        Ok(f(ctx)?)
    }
}

/// Regulation-cost function for the fig. 7 plot: cost at ego position (x, y) in the frame of
/// an obstacle of the given (length, width) at the origin heading +x.
pub type CostFieldFn = dyn Fn(f64, f64, f64, f64) -> f64 + Send + Sync;

/// Options of [`run_suite`].
#[derive(Clone)]
pub struct EvalOptions {
    /// Directory with the scenario `*.toml` files.
    pub suite_dir: PathBuf,
    /// Runs (seeded variations) per scenario and method.
    pub runs: usize,
    /// Methods to evaluate (registry names).
    pub methods: Vec<String>,
    /// Output directory (created).
    pub out_dir: PathBuf,
    /// Base seed of the variations.
    pub seed: u64,
    /// Draw figures.
    pub plots: bool,
    /// Show a progress bar.
    pub progress: bool,
    /// Worker threads (None: rayon's default, one per core).
    pub threads: Option<usize>,
    /// Violation regions.
    pub zones: NormZones,
    /// The planners' compute budget model (deterministic by default; see [`ComputeModel`]).
    pub compute: ComputeModel,
    /// Regulation cost for the fig. 7 figure (None: the RA-MPCC planner's J_HO + J_RoW
    /// of `regulation.rs` with `PlannerSettings::default().regulation`, priority for the 22 m cruise, not for the 6.5 m motorboat).
    pub cost_field: Option<Arc<CostFieldFn>>,
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self {
            suite_dir: PathBuf::from("scenarios/paper"),
            runs: 10,
            methods: vec!["ra-mpcc".into(), "lmpcc".into(), "bfs-nmpc".into()],
            out_dir: PathBuf::from("results"),
            seed: 1,
            plots: true,
            progress: true,
            threads: None,
            zones: NormZones::default(),
            compute: ComputeModel::default(),
            cost_field: None,
        }
    }
}

impl EvalOptions {
    /// Check the options.
    pub fn validate(&self) -> Result<(), EvalError> {
        if self.runs == 0 {
            return Err(EvalError::InvalidOptions("runs must be >= 1".into()));
        }
        if self.methods.is_empty() {
            return Err(EvalError::InvalidOptions("at least one method is needed".into()));
        }
        if self.threads == Some(0) {
            return Err(EvalError::InvalidOptions("threads must be >= 1".into()));
        }
        Ok(())
    }
}

/// Aggregate statistics of one method (over all its agent-runs of a suite or a scenario).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct MethodSummary {
    /// Agent-runs aggregated (runs that failed with an error excluded).
    pub runs: usize,
    /// Runs that failed with an error.
    pub errors: usize,
    /// Mean over runs of the per-run % of right-handed among all violations.
    pub rh_violation_pct: f64,
    /// % of runs with a collision (vessel or quay).
    pub collision_pct: f64,
    /// % of runs with a vessel collision.
    pub vessel_collision_pct: f64,
    /// % of runs with a quay collision.
    pub quay_collision_pct: f64,
    /// % of runs that reached the goal.
    pub goal_reached_pct: f64,
    /// % of runs without any violation.
    pub violation_free_pct: f64,
    /// Total right-handed violations.
    pub rh_violations: usize,
    /// Total left-handed violations.
    pub lh_violations: usize,
    /// Mean time to goal over the runs that reached it [s].
    pub mean_time_to_goal: Option<f64>,
    /// Smallest footprint-to-vessel clearance over all runs [m].
    pub min_clearance_vessels: Option<f64>,
    /// Mean over runs of the per-run smallest vessel clearance [m].
    pub mean_min_clearance_vessels: Option<f64>,
    /// Smallest footprint-to-quay clearance over all runs [m].
    pub min_clearance_quay: Option<f64>,
    /// Controller calls.
    pub control_steps: usize,
    /// Controller calls with a non-Ok status.
    pub solver_failures: usize,
    /// Median over runs of the per-run median solve time [ms].
    pub solve_ms_median: f64,
    /// Max solve time over all runs [ms].
    pub solve_ms_max: f64,
}

fn summarize(agents: &[&AgentMetrics], errors: usize) -> MethodSummary {
    let n = agents.len();
    let pct = |k: usize| if n == 0 { 0.0 } else { 100.0 * k as f64 / n as f64 };
    let mean = |v: Vec<f64>| if v.is_empty() { None } else { Some(v.iter().sum::<f64>() / v.len() as f64) };
    let vessel_mins: Vec<f64> = agents.iter().filter_map(|a| a.min_clearance_vessels.iter().map(|c| c.2).reduce(f64::min)).collect();
    MethodSummary {
        runs: n,
        errors,
        rh_violation_pct: mean(agents.iter().map(|a| a.rh_violation_pct).collect()).unwrap_or(0.0),
        collision_pct: pct(agents.iter().filter(|a| a.collision).count()),
        vessel_collision_pct: pct(agents.iter().filter(|a| a.vessel_collision).count()),
        quay_collision_pct: pct(agents.iter().filter(|a| a.quay_collision).count()),
        goal_reached_pct: pct(agents.iter().filter(|a| a.reached_goal).count()),
        violation_free_pct: pct(agents.iter().filter(|a| a.violation_free).count()),
        rh_violations: agents.iter().map(|a| a.rh_violations).sum(),
        lh_violations: agents.iter().map(|a| a.lh_violations).sum(),
        mean_time_to_goal: mean(agents.iter().filter_map(|a| a.time_to_goal).collect()),
        min_clearance_vessels: vessel_mins.iter().cloned().reduce(f64::min),
        mean_min_clearance_vessels: mean(vessel_mins.clone()),
        min_clearance_quay: agents.iter().map(|a| a.min_clearance_quay).filter(|v| v.is_finite()).reduce(f64::min),
        control_steps: agents.iter().map(|a| a.control_steps).sum(),
        solver_failures: agents.iter().map(|a| a.solver_failures).sum(),
        solve_ms_median: stats::or_zero(stats::median(&agents.iter().map(|a| a.solve_ms_median).collect::<Vec<_>>())),
        solve_ms_max: agents.iter().map(|a| a.solve_ms_max).fold(0.0, f64::max),
    }
}

/// Result of one run of the suite.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// Scenario name.
    pub scenario: String,
    /// Ego method.
    pub method: String,
    /// Variation index.
    pub run_index: usize,
    /// Seed of the variation.
    pub seed: u64,
    /// Run file, relative to the output directory.
    pub file: Option<String>,
    /// Error that stopped the run, if any.
    pub error: Option<String>,
    /// Simulated time [s].
    pub sim_time: f64,
    /// Wall time of the run (simulation + metrics) [s].
    pub wall_s: f64,
    /// Metrics per controlled agent.
    pub agents: Vec<AgentMetrics>,
}

/// Everything `metrics.json` contains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SuiteReport {
    /// Suite name (directory name).
    pub suite: String,
    /// Suite directory.
    pub suite_dir: String,
    /// Runs per scenario and method.
    pub runs_per_scenario: usize,
    /// Base seed.
    pub seed: u64,
    /// Scenario names.
    pub scenarios: Vec<String>,
    /// Violation regions used.
    pub zones: NormZones,
    /// Per method over the whole suite.
    pub methods: BTreeMap<String, MethodSummary>,
    /// Per scenario, per method.
    pub per_scenario: BTreeMap<String, BTreeMap<String, MethodSummary>>,
    /// Every run.
    pub runs: Vec<RunResult>,
    /// Figures written, relative to the output directory.
    pub figures: Vec<String>,
}

fn sanitize(s: &str) -> String {
    s.chars().map(|c| if c.is_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
}

/// Run one scenario variation: simulate, compute metrics. Returns the record too.
pub fn run_one(
    scenario: &Scenario,
    method: &str,
    run_index: usize,
    seed: u64,
    registry: &MethodRegistry,
    zones: &NormZones,
    compute: ComputeModel,
) -> Result<(RunRecord, Vec<AgentMetrics>), EvalError> {
    let mut setup = scenario.instantiate(method, run_index, seed)?;
    setup.settings.compute = compute;
    let record = simulator::simulate(&setup, &|m, ctx| registry.build(m, ctx))?;
    let agents = metrics::run_metrics(&record, &setup.map, zones);
    Ok((record, agents))
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), EvalError> {
    let text = serde_json::to_string(value).map_err(io_err(path))?;
    std::fs::write(path, text).map_err(io_err(path))
}

/// The default fig. 7 cost: RA-MPCC J_HO + J_RoW (`regulation.rs`, canal-bench-v1 values);
/// vessels longer than 20 m are priority vessels (J_RoW on).
fn default_cost(length: f64, width: f64, x: f64, y: f64) -> f64 {
    let o = canal_planner::situation::ObstacleStageParams {
        x: 0.0,
        y: 0.0,
        heading: 0.0,
        a: length / std::f64::consts::SQRT_2,
        b: width / std::f64::consts::SQRT_2,
        priority: if length > 20.0 { 1.0 } else { 0.0 },
    };
    // The field the RA-MPCC planner actually uses (its regulation parameters, incl. its h).
    canal_planner::regulation::j_reg(&canal_planner::mpcc::PlannerSettings::default().regulation, [x, y], &[o], canal_planner::vessel::R_DISC)
}

/// Run a whole suite (see the module docs).
pub fn run_suite(opts: &EvalOptions, registry: &MethodRegistry) -> Result<SuiteReport, EvalError> {
    opts.validate()?;
    let scenarios = scenario::load_suite(&opts.suite_dir)?;
    for m in &opts.methods {
        registry.get(m)?;
        for s in &scenarios {
            for needed in s.methods_needed(m) {
                registry.get(&needed)?;
            }
        }
    }
    let runs_dir = opts.out_dir.join("runs");
    let fig_dir = opts.out_dir.join("figures");
    std::fs::create_dir_all(&runs_dir).map_err(io_err(&runs_dir))?;
    if opts.plots {
        std::fs::create_dir_all(&fig_dir).map_err(io_err(&fig_dir))?;
    }
    let jobs: Vec<(usize, String, usize)> = scenarios
        .iter()
        .enumerate()
        .flat_map(|(i, _)| opts.methods.iter().flat_map(move |m| (0..opts.runs).map(move |r| (i, m.clone(), r))))
        .collect();
    let pb = if opts.progress { indicatif::ProgressBar::new(jobs.len() as u64) } else { indicatif::ProgressBar::hidden() };
    if let Ok(style) = indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} runs ({eta} left) {msg}") {
        pb.set_style(style.progress_chars("=> "));
    }
    let run_job = |(si, method, r): &(usize, String, usize)| -> RunResult {
        let s = &scenarios[*si];
        let start = Instant::now();
        let seed = s.run_seed(opts.seed, *r);
        let mut res = RunResult {
            scenario: s.name().to_string(),
            method: method.clone(),
            run_index: *r,
            seed,
            file: None,
            error: None,
            sim_time: 0.0,
            wall_s: 0.0,
            agents: Vec::new(),
        };
        match run_one(s, method, *r, opts.seed, registry, &opts.zones, opts.compute) {
            Ok((record, agents)) => {
                let name = format!("{}__{}__{:02}.json", sanitize(s.name()), sanitize(method), r);
                let path = runs_dir.join(&name);
                match write_json(&path, &record) {
                    Ok(()) => res.file = Some(format!("runs/{name}")),
                    Err(e) => res.error = Some(e.to_string()),
                }
                res.sim_time = record.samples.last().map_or(0.0, |x| x.t);
                res.agents = agents;
            }
            Err(e) => res.error = Some(e.to_string()),
        }
        res.wall_s = start.elapsed().as_secs_f64();
        pb.inc(1);
        res
    };
    let results: Vec<RunResult> = match opts.threads {
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build().map_err(|e| EvalError::InvalidOptions(e.to_string()))?;
            pool.install(|| jobs.par_iter().map(run_job).collect())
        }
        None => jobs.par_iter().map(run_job).collect(),
    };
    pb.finish_and_clear();

    // Aggregate.
    let agent_samples = |filter: &dyn Fn(&RunResult) -> bool, method: &str| -> (Vec<&AgentMetrics>, usize) {
        let rs: Vec<&RunResult> = results.iter().filter(|r| filter(r) && r.method == method).collect();
        let errors = rs.iter().filter(|r| r.error.is_some()).count();
        (rs.iter().filter(|r| r.error.is_none()).flat_map(|r| r.agents.iter().filter(|a| a.method == method)).collect(), errors)
    };
    let mut methods = BTreeMap::new();
    for m in &opts.methods {
        let (a, e) = agent_samples(&|_| true, m);
        methods.insert(m.clone(), summarize(&a, e));
    }
    let mut per_scenario = BTreeMap::new();
    for s in &scenarios {
        let mut inner = BTreeMap::new();
        for m in &opts.methods {
            let (a, e) = agent_samples(&|r: &RunResult| r.scenario == s.name(), m);
            inner.insert(m.clone(), summarize(&a, e));
        }
        per_scenario.insert(s.name().to_string(), inner);
    }

    // Figures: run 0 of every scenario and method, and the cost field.
    let mut figures = Vec::new();
    if opts.plots {
        let popts = TrajectoryPlotOptions::default();
        for s in &scenarios {
            for m in &opts.methods {
                let Some(rr) = results.iter().find(|r| r.scenario == s.name() && r.method == *m && r.run_index == 0 && r.file.is_some()) else { continue };
                let Some(file) = &rr.file else { continue };
                let run_path = opts.out_dir.join(file);
                let text = std::fs::read_to_string(&run_path).map_err(io_err(&run_path))?;
                let record: RunRecord = serde_json::from_str(&text).map_err(io_err(&run_path))?;
                let map = s.load_map()?;
                let name = format!("{}__{}.png", sanitize(s.name()), sanitize(m));
                let title = format!("{} - {} (run 0)", s.name(), m);
                plot::plot_run(&record, &map, &fig_dir.join(&name), &title, &popts)?;
                figures.push(format!("figures/{name}"));
            }
        }
        let cost = opts.cost_field.clone();
        for (label, length, width) in [("motorboat_6.5x2.3", 6.5, 2.3), ("cruise_22x4.5", 22.0, 4.5)] {
            let name = format!("regulation_cost_field_{}.png", sanitize(label));
            let f = |x: f64, y: f64| match &cost {
                Some(c) => c(length, width, x, y),
                None => default_cost(length, width, x, y),
            };
            let ext = [length * 2.0 + 10.0, length * 3.0 + 40.0, width * 4.0 + 15.0];
            plot::plot_cost_field(&fig_dir.join(&name), &format!("J_reg around a {label} m vessel"), length, width, ext, &f)?;
            figures.push(format!("figures/{name}"));
        }
    }

    let suite = opts.suite_dir.file_name().map_or_else(|| opts.suite_dir.display().to_string(), |n| n.to_string_lossy().to_string());
    let report = SuiteReport {
        suite,
        suite_dir: opts.suite_dir.display().to_string(),
        runs_per_scenario: opts.runs,
        seed: opts.seed,
        scenarios: scenarios.iter().map(|s| s.name().to_string()).collect(),
        zones: opts.zones,
        methods,
        per_scenario,
        runs: results,
        figures,
    };
    let json_path = opts.out_dir.join("metrics.json");
    let text = serde_json::to_string_pretty(&report).map_err(io_err(&json_path))?;
    std::fs::write(&json_path, text).map_err(io_err(&json_path))?;
    let md_path = opts.out_dir.join("report.md");
    std::fs::write(&md_path, render_report(&report, &scenarios)).map_err(io_err(&md_path))?;
    Ok(report)
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.digits$}"))
}

/// Markdown report of a suite.
pub fn render_report(r: &SuiteReport, scenarios: &[Scenario]) -> String {
    let mut s = String::new();
    s.push_str(&format!("# Evaluation report: suite `{}`\n\n", r.suite));
    s.push_str(&format!(
        "Suite directory `{}`, {} scenarios, {} runs per scenario and method (seeded variation, base seed {}).\n\n",
        r.suite_dir,
        r.scenarios.len(),
        r.runs_per_scenario,
        r.seed
    ));
    s.push_str("## Table I\n\n| Method | % Right-Handed Violations | % Collisions | runs |\n|---|---:|---:|---:|\n");
    for (m, v) in &r.methods {
        s.push_str(&format!("| {m} | {:.2} | {:.2} | {} |\n", v.rh_violation_pct, v.collision_pct, v.runs));
    }
    s.push_str(
        "\nOut of all violations (left and right-handed) of a run, the percentage of right-handed ones; the table shows the mean over all runs \
         (a run without violations counts 0 %). % Collisions: runs in which the ego footprint overlapped another vessel's ellipse or an occupied map cell.\n\n",
    );
    s.push_str("## All metrics per method\n\n| Method | runs | errors | goal % | violation-free % | RH / LH violations | vessel coll. % | quay coll. % | mean time to goal [s] | min / mean-min clearance to vessels [m] | min clearance to quay [m] | solves | solver failures | solve ms median / max |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for (m, v) in &r.methods {
        s.push_str(&format!(
            "| {m} | {} | {} | {:.1} | {:.1} | {} / {} | {:.1} | {:.1} | {} | {} / {} | {} | {} | {} | {:.2} / {:.2} |\n",
            v.runs,
            v.errors,
            v.goal_reached_pct,
            v.violation_free_pct,
            v.rh_violations,
            v.lh_violations,
            v.vessel_collision_pct,
            v.quay_collision_pct,
            opt(v.mean_time_to_goal, 1),
            opt(v.min_clearance_vessels, 2),
            opt(v.mean_min_clearance_vessels, 2),
            opt(v.min_clearance_quay, 2),
            v.control_steps,
            v.solver_failures,
            v.solve_ms_median,
            v.solve_ms_max
        ));
    }
    s.push_str("\n## Per scenario\n\n| Scenario | encounter | Method | % RH violations | % collisions | goal % | RH / LH | min clearance to vessels [m] | solver failures |\n|---|---|---|---:|---:|---:|---:|---:|---:|\n");
    for (sc, per) in &r.per_scenario {
        let enc = scenarios.iter().find(|x| x.name() == sc).map_or("", |x| x.spec.encounter.as_str());
        for (m, v) in per {
            s.push_str(&format!(
                "| {sc} | {enc} | {m} | {:.1} | {:.1} | {:.1} | {} / {} | {} | {} |\n",
                v.rh_violation_pct,
                v.collision_pct,
                v.goal_reached_pct,
                v.rh_violations,
                v.lh_violations,
                opt(v.min_clearance_vessels, 2),
                v.solver_failures
            ));
        }
    }
    let errors: Vec<&RunResult> = r.runs.iter().filter(|x| x.error.is_some()).collect();
    if !errors.is_empty() {
        s.push_str("\n## Runs that failed\n\n");
        for e in errors {
            s.push_str(&format!("- {} / {} / run {}: {}\n", e.scenario, e.method, e.run_index, e.error.as_deref().unwrap_or("")));
        }
    }
    let wall: Vec<f64> = r.runs.iter().map(|x| x.wall_s).collect();
    let simt: f64 = r.runs.iter().map(|x| x.sim_time).sum();
    s.push_str(&format!(
        "\n## Timing\n\n{} runs, {:.0} s simulated in total, wall time per run median {:.2} s (max {:.2} s).\n",
        r.runs.len(),
        simt,
        stats::or_zero(stats::median(&wall)),
        wall.iter().cloned().fold(0.0, f64::max)
    ));
    if !r.figures.is_empty() {
        s.push_str("\n## Figures\n\n");
        for f in &r.figures {
            s.push_str(&format!("- [{f}]({f})\n"));
        }
    }
    s.push_str(
        "\n## Definitions\n\nViolation regions: SA-CADRL norm rectangles scaled to the two hulls, see `scenarios/README.md` and `sim/src/metrics.rs`; \
         a violation is an entry into a region lasting longer than dt = ",
    );
    s.push_str(&format!("{} s. Run files: `runs/*.json` (format in `scenarios/README.md`).\n", r.zones.min_duration));
    s
}

/// Short summary of a single run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Scenario.
    pub scenario: String,
    /// Ego method.
    pub method: String,
    /// Simulated time [s].
    pub sim_time: f64,
    /// Wall time [s].
    pub wall_s: f64,
    /// Metrics per controlled agent.
    pub agents: Vec<AgentMetrics>,
}

impl std::fmt::Display for RunSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{} with {}: {:.1} s simulated in {:.2} s wall", self.scenario, self.method, self.sim_time, self.wall_s)?;
        for a in &self.agents {
            let clear = a.min_clearance_vessels.iter().map(|c| c.2).reduce(f64::min);
            writeln!(
                f,
                "  vessel {} ({}): goal {}, collision {}, violations RH {} / LH {} ({:.0} % RH), min clearance vessels {} m, quay {:.2} m, solves {} (failures {}, median {:.2} ms, max {:.2} ms)",
                a.vessel,
                a.method,
                a.time_to_goal.map_or("not reached".to_string(), |t| format!("at {t:.1} s")),
                if a.collision { "YES" } else { "no" },
                a.rh_violations,
                a.lh_violations,
                a.rh_violation_pct,
                opt(clear, 2),
                a.min_clearance_quay,
                a.control_steps,
                a.solver_failures,
                a.solve_ms_median,
                a.solve_ms_max
            )?;
        }
        Ok(())
    }
}

/// Run one scenario file once (`run <scenario.toml> --method m --plot file.png`). `method`
/// None uses the scenario's `ego.method`.
pub fn run_single(
    scenario_path: &Path,
    method: Option<&str>,
    registry: &MethodRegistry,
    seed: u64,
    run_index: usize,
    plot_path: Option<&Path>,
    run_file: Option<&Path>,
    compute: ComputeModel,
) -> Result<RunSummary, EvalError> {
    let s = Scenario::load(scenario_path)?;
    let method = match method.map(str::to_string).or_else(|| s.spec.ego.method.clone()) {
        Some(m) => m,
        None => return Err(EvalError::InvalidOptions(format!("{}: no --method given and the scenario has no `ego.method`", scenario_path.display()))),
    };
    for m in s.methods_needed(&method) {
        registry.get(&m)?;
    }
    let start = Instant::now();
    let (record, agents) = run_one(&s, &method, run_index, seed, registry, &NormZones::default(), compute)?;
    let wall_s = start.elapsed().as_secs_f64();
    if let Some(p) = run_file {
        write_json(p, &record)?;
    }
    if let Some(p) = plot_path {
        let map = s.load_map()?;
        plot::plot_run(&record, &map, p, &format!("{} - {}", s.name(), method), &TrajectoryPlotOptions::default())?;
    }
    Ok(RunSummary { scenario: s.name().to_string(), method, sim_time: record.samples.last().map_or(0.0, |x| x.t), wall_s, agents })
}
