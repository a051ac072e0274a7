//! Evaluation pipeline: runs every method on every scenario of a suite with seeded variation,
//! at every planner-computer slowdown K asked for, in parallel (rayon) with a progress bar,
//! and writes into a fresh results folder (atomically, see [`output`]):
//! - `report.md`: per K, Table I (per method: % right-handed violations under three readings,
//!   the headline the mean over the runs with violations, and % collisions; the same under the
//!   paper's per-entry counting), the reliability table, every metric, the per-encounter
//!   metrics, a per-scenario breakdown; the ablations and the other suites; failed runs,
//! - `metrics.json`: the same numbers, machine readable, plus every run's metrics (layout below),
//! - `runs/<scenario>__<method>[__k<K>]__<run>.json`: one [`RunRecord`] per run (deterministic:
//!   no wall time), `timing/<same name>`: its measured times ([`output::RunTiming`]),
//! - `figures/`: a trajectory plot per scenario and method (fig. 6 / fig. 10 style) and the
//!   regulation-cost field (fig. 7).
//!
//! Methods are plugged in by name through a [`MethodRegistry`] of controller factories, metrics
//! through a [`MetricSet`] ([`EvalOptions::metrics`]). Each controlled agent of a run is one
//! sample of its method's statistics (in the paper suite that is the ego; in multi-vessel
//! scenarios every Roboat running the method).
//!
//! What a default `evaluate` runs (the top-level suite, the test suites of `suite.toml`, the
//! ablations) is the [`plan::EvalPlan`]; [`run_plan`] writes it into one results folder: the
//! top-level suite at its top, every other entry into its sub-folder (`<suite>/`,
//! `ablation/`) with its own `metrics.json` and `report.md`.
//!
//! # `metrics.json`
//! ```text
//! { suite, suite_dir, description, runs_per_scenario, seed, scenarios, zones,
//!   cpu_slowdowns: [1, 4], wall_clock_limit,
//!   methods:      { <method>: MethodSummary },            // the first K (K = 1 by default)
//!   per_scenario: { <scenario>: { <method>: MethodSummary } },   // the first K
//!   by_slowdown:  { "1": { cpu_slowdown, methods, per_scenario, per_side }, "4": { ... } },
//!                 // per_side: { port | starboard: { <method>: MethodSummary } }, only when
//!                 // the scenarios have a `side` (a balanced suite: Table I per mirror side)
//!   ablation:     { paper_h: { ra-mpcc-paper-h: MethodSummary, lmpcc-paper-h: ... },
//!                   no_row: { ra-mpcc-no-row: MethodSummary } },   // first K
//!   suites:       { <name>: SuiteSummary },   // top level of a plan: the other test suites,
//!                 // { suite, suite_dir, results_dir, description, runs_per_scenario, scenarios,
//!                 //   cpu_slowdowns, methods, per_scenario, by_slowdown, ablation, ... }
//!   scenario_errors: [ { file, error } ],                 // scenarios that could not be loaded
//!   runs: [ RunResult ],                                  // every run of every K
//!   figures: [ ... ] }
//! ```
//! A [`MethodSummary`] is `runs` (agent-runs aggregated), `errors`, `diverged_runs`,
//! `failed_runs` and one key per metric (`goal_reached_pct`, `collision_pct`,
//! `rh_violation_pct`, `rh_violation_pct_runs_with_violations` (the headline),
//! `rh_violation_pct_pooled`, `violation_free_runs`, `per_entry_counting`,
//! `per_encounter` -> `head_on` | `overtaking` | `crossing_starboard` | `crossing_port`,
//! `solver_failures`, `fallback_ticks`, `longest_fallback_streak`,
//! `stuck_runs`, `plan_ms_p50`, `plan_ms_p99`, `plan_ms_max`, ...: see
//! [`metrics::standard_metrics`]). Failed runs (a setup error, a panic, a diverged simulation)
//! are excluded from every metric and counted in `failed_runs`: they are never scored as
//! collision-free. Wall-clock values are exactly the keys of [`metrics::is_timing_key`]
//! (`*_ms`, `*_ms_*`, `*_s` but the simulated [`metrics::SIMULATED_SECONDS_KEYS`]); without
//! them two evaluations of the same command are identical.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::metrics::{self, AgentMetrics, MetricSet, NormZones};
use crate::plot::{self, TrajectoryPlotOptions};
use crate::scenario::{self, Scenario, ScenarioError};
use crate::simulator::{self, ComputeModel, Controller, ControllerFactory, FactoryError, RunRecord, ScenarioContext, SimError};

pub mod output;
pub mod plan;
mod report;
pub mod shard;

pub use output::{load_run, write_run, ResultsDir, RunTiming, INCOMPLETE_MARKER};
pub use plan::{EvalPlan, PlanRequest, PlannedSuite, SuiteKind};
pub use report::render_report;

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
    /// The output folder cannot be used.
    #[error("will not write results into {path}: {why}")]
    OutputExists {
        /// The folder.
        path: String,
        /// Why.
        why: String,
    },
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
    /// Methods to evaluate (registry names, each once).
    pub methods: Vec<String>,
    /// Output directory: must not exist or be empty, unless `force` (see [`output`]).
    pub out_dir: PathBuf,
    /// Replace the contents of an existing results folder.
    pub force: bool,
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
    /// The planners' compute budget model (deterministic by default; see [`ComputeModel`]);
    /// its `cpu_slowdown` is the K evaluated when `cpu_slowdowns` is empty.
    pub compute: ComputeModel,
    /// Planner-computer slowdowns K to evaluate, each a full pass over the suite (each
    /// finite, >= 1, listed once); empty: `[compute.cpu_slowdown]`.
    pub cpu_slowdowns: Vec<f64>,
    /// The metrics computed, summarised and reported.
    pub metrics: MetricSet,
    /// Regulation cost for the fig. 7 figure (None: the RA-MPCC planner's J_HO + J_RoW
    /// of `regulation.rs` with `PlannerSettings::default().regulation`, priority for the 22 m cruise, not for the 6.5 m motorboat).
    pub cost_field: Option<Arc<CostFieldFn>>,
    /// Run only this shard's slice of the work and write a shard result (`shard.json`)
    /// instead of `metrics.json` / `report.md` (see [`shard`]); None: the whole suite.
    pub shard: Option<shard::ShardAssignment>,
    /// One line about the suite for the report (its `suite.toml` description).
    pub description: String,
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self {
            suite_dir: PathBuf::from("scenarios/paper"),
            runs: 10,
            methods: vec!["ra-mpcc".into(), "lmpcc".into(), "bfs-nmpc".into()],
            out_dir: PathBuf::from("results"),
            force: false,
            seed: 1,
            plots: true,
            progress: true,
            threads: None,
            zones: NormZones::default(),
            compute: ComputeModel::default(),
            cpu_slowdowns: Vec::new(),
            metrics: metrics::standard_metrics(),
            cost_field: None,
            shard: None,
            description: String::new(),
        }
    }
}

impl EvalOptions {
    /// Check the options.
    pub fn validate(&self) -> Result<(), EvalError> {
        let bad = |m: String| Err(EvalError::InvalidOptions(m));
        if self.runs == 0 {
            return bad("runs must be >= 1".into());
        }
        if self.methods.is_empty() {
            return bad("at least one method is needed".into());
        }
        for (i, m) in self.methods.iter().enumerate() {
            if self.methods[..i].contains(m) {
                return bad(format!("method `{m}` is listed twice (every run would be counted twice)"));
            }
        }
        if self.threads == Some(0) {
            return bad("threads must be >= 1".into());
        }
        let ks = self.slowdowns();
        for (i, k) in ks.iter().enumerate() {
            if !(k.is_finite() && *k >= 1.0) {
                return bad(format!("cpu slowdown must be a finite number >= 1 (got {k})"));
            }
            if ks[..i].contains(k) {
                return bad(format!("cpu slowdown {k} is listed twice"));
            }
        }
        Ok(())
    }

    /// The slowdowns K evaluated, in order (see [`EvalOptions::cpu_slowdowns`]).
    pub fn slowdowns(&self) -> Vec<f64> {
        if self.cpu_slowdowns.is_empty() {
            vec![self.compute.cpu_slowdown]
        } else {
            self.cpu_slowdowns.clone()
        }
    }
}

/// The `by_slowdown` key of a K: `"1"`, `"4"`, `"2.5"`.
pub fn slowdown_key(k: f64) -> String {
    format!("{k}")
}

/// Aggregate statistics of one method (over all its agent-runs of a suite or a scenario, at
/// one K): bookkeeping fields and one entry per summarised metric.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct MethodSummary {
    /// Agent-runs aggregated (failed runs excluded).
    pub runs: usize,
    /// Runs that failed with an error (setup, panic).
    pub errors: usize,
    /// Runs whose simulation diverged (stopped on a non-finite or implausible state).
    #[serde(default)]
    pub diverged_runs: usize,
    /// errors + diverged_runs: runs excluded from every metric.
    #[serde(default)]
    pub failed_runs: usize,
    /// Metric values by key (see [`metrics::standard_metrics`]).
    #[serde(flatten)]
    pub values: BTreeMap<String, serde_json::Value>,
}

impl MethodSummary {
    /// The value of metric `key`.
    pub fn get(&self, key: &str) -> Option<&serde_json::Value> {
        self.values.get(key)
    }

    /// The value of metric `key` as a number (None when absent or `null`).
    pub fn number(&self, key: &str) -> Option<f64> {
        self.get(key).and_then(serde_json::Value::as_f64)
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
    /// Planner-computer slowdown K of the run.
    #[serde(default = "one")]
    pub cpu_slowdown: f64,
    /// Run file, relative to the output directory.
    pub file: Option<String>,
    /// Timing file (the run's measured times), relative to the output directory.
    #[serde(default)]
    pub timing_file: Option<String>,
    /// Error that stopped the run, if any.
    pub error: Option<String>,
    /// Why the simulation diverged, if it did (the run is failed).
    #[serde(default)]
    pub diverged: Option<String>,
    /// Simulated time [s].
    pub sim_time: f64,
    /// Wall time of the run (simulation + metrics) [s].
    pub wall_s: f64,
    /// Metrics per controlled agent.
    pub agents: Vec<AgentMetrics>,
}

fn one() -> f64 {
    1.0
}

impl RunResult {
    /// Whether the run is excluded from the metrics (an error or a diverged simulation).
    pub fn failed(&self) -> bool {
        self.error.is_some() || self.diverged.is_some()
    }
}

/// The summaries of one slowdown K.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlowdownReport {
    /// K.
    pub cpu_slowdown: f64,
    /// Per method over the whole suite.
    pub methods: BTreeMap<String, MethodSummary>,
    /// Per scenario, per method.
    pub per_scenario: BTreeMap<String, BTreeMap<String, MethodSummary>>,
    /// Per placement side of the other vessel (the scenarios' `side` key, set in a balanced
    /// suite's base scenarios and their mirror images), per method: Table I per mirror side, so
    /// that a placement that favours one method shows. Empty when no scenario has a side.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub per_side: BTreeMap<String, BTreeMap<String, MethodSummary>>,
}

/// A scenario file that could not be loaded (the rest of the suite is evaluated).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioLoadError {
    /// The file.
    pub file: String,
    /// The error (names file, key and line where it can).
    pub error: String,
}

/// Everything `metrics.json` contains (layout in the module docs).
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
    /// The slowdowns K evaluated, in order.
    #[serde(default)]
    pub cpu_slowdowns: Vec<f64>,
    /// Whether plans were also stopped at the wall-clock limit (results then depend on the host).
    #[serde(default)]
    pub wall_clock_limit: bool,
    /// Per method over the whole suite, at the first K.
    pub methods: BTreeMap<String, MethodSummary>,
    /// Per scenario, per method, at the first K.
    pub per_scenario: BTreeMap<String, BTreeMap<String, MethodSummary>>,
    /// Per K ([`slowdown_key`]).
    #[serde(default)]
    pub by_slowdown: BTreeMap<String, SlowdownReport>,
    /// Scenario files that could not be loaded.
    #[serde(default)]
    pub scenario_errors: Vec<ScenarioLoadError>,
    /// Every run of every K.
    pub runs: Vec<RunResult>,
    /// Figures written, relative to the output directory.
    pub figures: Vec<String>,
    /// One line about the suite (its `suite.toml` description).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Ablation variants among the methods ([`crate::methods::ABLATIONS`]), at the first K:
    /// group (`paper_h`, `no_row`) -> method -> summary; at the top level also the
    /// top-level suite's ablation runs ([`plan::ABLATION_DIR`]).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub ablation: BTreeMap<String, BTreeMap<String, MethodSummary>>,
    /// Top level of an evaluation plan only: the other test suites by name.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub suites: BTreeMap<String, SuiteSummary>,
    /// Top level of an evaluation plan only: what was tuned, on what, and how
    /// ([`crate::tuning::TuningStatement`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tuning: Option<crate::tuning::TuningStatement>,
}

/// A test suite's part of the top-level `metrics.json` (`suites` -> name): the suite report's
/// summaries in the top-level layout; its runs and figures are in its own folder's
/// `metrics.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SuiteSummary {
    /// Suite name.
    pub suite: String,
    /// Suite directory.
    pub suite_dir: String,
    /// Its sub-folder of the results folder (its full `metrics.json`, `report.md`, runs, figures).
    pub results_dir: String,
    /// Its `suite.toml` description.
    #[serde(default)]
    pub description: String,
    /// Runs per scenario and method.
    pub runs_per_scenario: usize,
    /// Scenario names.
    pub scenarios: Vec<String>,
    /// The slowdowns K evaluated.
    pub cpu_slowdowns: Vec<f64>,
    /// Per method at the first K.
    pub methods: BTreeMap<String, MethodSummary>,
    /// Per scenario, per method, at the first K.
    pub per_scenario: BTreeMap<String, BTreeMap<String, MethodSummary>>,
    /// Per K.
    pub by_slowdown: BTreeMap<String, SlowdownReport>,
    /// Ablation variants among its methods.
    #[serde(default)]
    pub ablation: BTreeMap<String, BTreeMap<String, MethodSummary>>,
    /// Scenario files that could not be loaded.
    #[serde(default)]
    pub scenario_errors: Vec<ScenarioLoadError>,
    /// Runs that failed.
    pub failed_runs: usize,
}

impl SuiteSummary {
    /// The summary of a suite report written into `results_dir`.
    pub fn of(r: &SuiteReport, results_dir: &str) -> Self {
        Self {
            suite: r.suite.clone(),
            suite_dir: r.suite_dir.clone(),
            results_dir: results_dir.to_string(),
            description: r.description.clone(),
            runs_per_scenario: r.runs_per_scenario,
            scenarios: r.scenarios.clone(),
            cpu_slowdowns: r.cpu_slowdowns.clone(),
            methods: r.methods.clone(),
            per_scenario: r.per_scenario.clone(),
            by_slowdown: r.by_slowdown.clone(),
            ablation: r.ablation.clone(),
            scenario_errors: r.scenario_errors.clone(),
            failed_runs: r.failed_runs(),
        }
    }
}

/// The ablation variants among `methods` by group ([`crate::methods::ABLATIONS`]).
pub fn ablation_groups(methods: &BTreeMap<String, MethodSummary>) -> BTreeMap<String, BTreeMap<String, MethodSummary>> {
    let mut out: BTreeMap<String, BTreeMap<String, MethodSummary>> = BTreeMap::new();
    for (m, v) in methods {
        if let Some(a) = crate::methods::ablation(m) {
            out.entry(a.group.to_string()).or_default().insert(m.clone(), v.clone());
        }
    }
    out
}

/// The top-level report of a plan: the top-level suite's report with the test suites under
/// `suites` and the ablation runs' groups merged into `ablation`. `others` are the other
/// entries' (sub-folder, report), in plan order.
pub fn combine_reports(top: &SuiteReport, others: &[(String, SuiteReport)]) -> SuiteReport {
    let mut out = top.clone();
    for (subdir, r) in others {
        if subdir == plan::ABLATION_DIR {
            for (group, methods) in &r.ablation {
                out.ablation.entry(group.clone()).or_default().extend(methods.clone());
            }
        } else {
            out.suites.insert(r.suite.clone(), SuiteSummary::of(r, subdir));
        }
    }
    out
}

impl SuiteReport {
    /// Runs that failed (error or diverged).
    pub fn failed_runs(&self) -> usize {
        self.runs.iter().filter(|r| r.failed()).count()
    }

    /// Whether anything went wrong: failed runs or scenarios that could not be loaded.
    pub fn has_failures(&self) -> bool {
        self.failed_runs() > 0 || !self.scenario_errors.is_empty()
    }
}

fn sanitize(s: &str) -> String {
    s.chars().map(|c| if c.is_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
}

/// File-name tag of a K: empty for K = 1 (the names of a plain evaluation), `__k4` otherwise.
fn k_tag(k: f64) -> String {
    if k == 1.0 {
        String::new()
    } else {
        format!("__k{}", sanitize(&slowdown_key(k)))
    }
}

/// File name (in `figures/`) of the trajectory figure of run 0 of a scenario and method at K.
pub(crate) fn run_figure_name(scenario: &str, method: &str, k: f64) -> String {
    format!("{}__{}{}.png", sanitize(scenario), sanitize(method), k_tag(k))
}

/// The work of a suite, in report order: (K, scenario index, method, run index).
pub(crate) fn work_list(opts: &EvalOptions, scenarios: &[Scenario]) -> Vec<(f64, usize, String, usize)> {
    opts.slowdowns()
        .iter()
        .flat_map(|&k| scenarios.iter().enumerate().flat_map(move |(i, _)| opts.methods.iter().flat_map(move |m| (0..opts.runs).map(move |r| (k, i, m.clone(), r)))))
        .collect()
}

/// Run one scenario variation: simulate, compute the standard metrics. Returns the record too.
pub fn run_one(
    scenario: &Scenario,
    method: &str,
    run_index: usize,
    seed: u64,
    registry: &MethodRegistry,
    zones: &NormZones,
    compute: ComputeModel,
) -> Result<(RunRecord, Vec<AgentMetrics>), EvalError> {
    run_one_with(scenario, method, run_index, seed, registry, zones, compute, &metrics::standard_metrics())
}

/// [`run_one`] with a chosen metric set.
#[allow(clippy::too_many_arguments)]
pub fn run_one_with(
    scenario: &Scenario,
    method: &str,
    run_index: usize,
    seed: u64,
    registry: &MethodRegistry,
    zones: &NormZones,
    compute: ComputeModel,
    metric_set: &MetricSet,
) -> Result<(RunRecord, Vec<AgentMetrics>), EvalError> {
    let mut setup = scenario.instantiate(method, run_index, seed)?;
    setup.settings.compute = compute;
    let record = simulator::simulate(&setup, &|m, ctx| registry.build(m, ctx))?;
    let agents = metric_set.run_metrics(&record, &setup.map, zones);
    Ok((record, agents))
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

/// The message of a panic payload.
fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned()).unwrap_or_else(|| "unknown panic".into())
}

/// Load the scenarios of a suite: a file that cannot be loaded is reported, not fatal (unless
/// none can be loaded).
pub(crate) fn load_scenarios(dir: &Path) -> Result<(Vec<Scenario>, Vec<ScenarioLoadError>), EvalError> {
    let files = scenario::suite_files(dir)?;
    if files.is_empty() {
        return Err(ScenarioError::Io { file: dir.display().to_string(), message: "no *.toml scenario files in this directory".into() }.into());
    }
    let (mut ok, mut bad): (Vec<Scenario>, Vec<ScenarioLoadError>) = (Vec::new(), Vec::new());
    for f in files {
        match Scenario::load(&f) {
            Ok(s) => match ok.iter().find(|p| p.name() == s.name()) {
                Some(prev) => bad.push(ScenarioLoadError { file: s.file.clone(), error: format!("duplicate scenario name `{}` (also in {}); skipped", s.name(), prev.file) }),
                None => ok.push(s),
            },
            Err(e) => bad.push(ScenarioLoadError { file: f.display().to_string(), error: e.to_string() }),
        }
    }
    if ok.is_empty() {
        let all = bad.iter().map(|b| b.error.clone()).collect::<Vec<_>>().join("; ");
        return Err(ScenarioError::Io { file: dir.display().to_string(), message: format!("no scenario of the suite could be loaded: {all}") }.into());
    }
    Ok((ok, bad))
}

/// Run a whole suite into a fresh results folder `opts.out_dir` (see [`output`] for how it
/// refuses, replaces with `force`, and appears atomically).
pub fn run_suite(opts: &EvalOptions, registry: &MethodRegistry) -> Result<SuiteReport, EvalError> {
    opts.validate()?;
    let dir = ResultsDir::prepare(&opts.out_dir, opts.force)?;
    let report = run_suite_into(opts, registry, dir.path())?;
    dir.commit()?;
    Ok(report)
}

/// Run a whole evaluation plan into a fresh results folder `out` (refused if it exists and is
/// not empty, unless `force`; it appears complete or not at all, see [`output`]): the
/// top-level suite into `out`, every other entry into its sub-folder; then, when the plan has
/// more than one entry and is not sharded, the top-level `metrics.json` / `report.md` with the
/// other suites (`suites`) and the ablations (`ablation`) ([`combine_reports`]). A sharded
/// plan ([`EvalPlan::shard`]) writes every entry's shard result instead and [`shard::merge`]
/// does the combining. Returns the folder and every entry's (sub-folder, report), the
/// top-level one (combined) first.
pub fn run_plan(plan: &EvalPlan, registry: &MethodRegistry, out: &Path, force: bool) -> Result<(PathBuf, Vec<(String, SuiteReport)>), EvalError> {
    let entries = &plan.suites;
    let sharded = entries.iter().any(|e| e.options.shard.is_some());
    for e in entries {
        e.options.validate()?;
    }
    let dir = ResultsDir::prepare(out, force)?;
    let mut reports = Vec::new();
    for e in entries {
        let target = dir.path().join(&e.subdir);
        std::fs::create_dir_all(&target).map_err(io_err(&target))?;
        reports.push((e.subdir.clone(), run_suite_into(&e.options, registry, &target)?));
    }
    if !sharded && reports.len() > 1 {
        if let Some(top) = entries.first() {
            let (scenarios, _) = load_scenarios(&top.options.suite_dir)?;
            let mut combined = combine_reports(&reports[0].1, &reports[1..]);
            combined.tuning = plan.tuning.clone();
            write_report(dir.path(), &combined, &scenarios, &top.options.metrics)?;
            reports[0].1 = combined;
        }
    }
    let path = dir.commit()?;
    Ok((path, reports))
}

/// Run a whole suite and write its results into `dir` (an existing folder, e.g. a
/// [`ResultsDir::path`]; `opts.out_dir` and `opts.force` are not used).
pub fn run_suite_into(opts: &EvalOptions, registry: &MethodRegistry, dir: &Path) -> Result<SuiteReport, EvalError> {
    opts.validate()?;
    let (scenarios, scenario_errors) = load_scenarios(&opts.suite_dir)?;
    for m in &opts.methods {
        registry.get(m)?;
        for s in &scenarios {
            for needed in s.methods_needed(m) {
                registry.get(&needed)?;
            }
        }
    }
    let slowdowns = opts.slowdowns();
    let runs_dir = dir.join("runs");
    let timing_dir = dir.join("timing");
    let fig_dir = dir.join("figures");
    for d in [&runs_dir, &timing_dir] {
        std::fs::create_dir_all(d).map_err(io_err(d))?;
    }
    if opts.plots {
        std::fs::create_dir_all(&fig_dir).map_err(io_err(&fig_dir))?;
    }
    let mut jobs = work_list(opts, &scenarios);
    if let Some(assignment) = &opts.shard {
        jobs = assignment.select(jobs, &scenarios)?;
    }
    let pb = if opts.progress { indicatif::ProgressBar::new(jobs.len() as u64) } else { indicatif::ProgressBar::hidden() };
    if let Ok(style) = indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} runs ({eta} left) {msg}") {
        pb.set_style(style.progress_chars("=> "));
    }
    let run_job = |(k, si, method, r): &(f64, usize, String, usize)| -> RunResult {
        let s = &scenarios[*si];
        let start = Instant::now();
        let seed = s.run_seed(opts.seed, *r);
        let mut res = RunResult {
            scenario: s.name().to_string(),
            method: method.clone(),
            run_index: *r,
            seed,
            cpu_slowdown: *k,
            file: None,
            timing_file: None,
            error: None,
            diverged: None,
            sim_time: 0.0,
            wall_s: 0.0,
            agents: Vec::new(),
        };
        let compute = ComputeModel { cpu_slowdown: *k, ..opts.compute };
        // A panic in one run (a controller bug, an absurd input) fails that run only.
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_one_with(s, method, *r, opts.seed, registry, &opts.zones, compute, &opts.metrics)));
        match outcome {
            Ok(Ok((record, agents))) => {
                let name = format!("{}__{}{}__{:02}.json", sanitize(s.name()), sanitize(method), k_tag(*k), r);
                res.wall_s = start.elapsed().as_secs_f64();
                match write_run(&runs_dir.join(&name), &record, res.wall_s) {
                    Ok(_) => {
                        res.file = Some(format!("runs/{name}"));
                        res.timing_file = Some(format!("timing/{name}"));
                        res.error = crate::replay::write_run_replay(&record, &runs_dir.join(&name)).err().map(|e| e.to_string());
                    }
                    Err(e) => res.error = Some(e.to_string()),
                }
                res.diverged = record.divergence.as_ref().map(|d| d.to_string());
                res.sim_time = record.samples.last().map_or(0.0, |x| x.t);
                res.agents = agents;
            }
            Ok(Err(e)) => res.error = Some(e.to_string()),
            Err(p) => res.error = Some(format!("the run panicked: {}", panic_message(p.as_ref()))),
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

    let by_slowdown = summarize_runs(&opts.methods, &slowdowns, &scenarios, &opts.metrics, &results);
    let primary = by_slowdown.get(&slowdown_key(slowdowns[0])).cloned().unwrap_or(SlowdownReport { cpu_slowdown: slowdowns[0], methods: BTreeMap::new(), per_scenario: BTreeMap::new(), per_side: BTreeMap::new() });

    // Figures: run 0 of every scenario and method at every K, and the cost field.
    let mut figures = Vec::new();
    if opts.plots {
        let popts = TrajectoryPlotOptions::default();
        for &k in &slowdowns {
            for s in &scenarios {
                for m in &opts.methods {
                    let Some(rr) = results.iter().find(|r| r.cpu_slowdown == k && r.scenario == s.name() && r.method == *m && r.run_index == 0 && r.file.is_some()) else { continue };
                    let Some(file) = &rr.file else { continue };
                    let record = load_run(&dir.join(file))?;
                    let map = s.load_map()?;
                    let name = run_figure_name(s.name(), m, k);
                    let kk = if slowdowns.len() > 1 || k != 1.0 { format!(", K = {k}") } else { String::new() };
                    let title = format!("{} - {} (run 0{kk})", s.name(), m);
                    plot::plot_run(&record, &map, &fig_dir.join(&name), &title, &popts)?;
                    figures.push(format!("figures/{name}"));
                }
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
        cpu_slowdowns: slowdowns.clone(),
        wall_clock_limit: opts.compute.wall_clock_limit,
        ablation: ablation_groups(&primary.methods),
        methods: primary.methods,
        per_scenario: primary.per_scenario,
        by_slowdown,
        scenario_errors,
        runs: results,
        figures,
        description: opts.description.clone(),
        suites: BTreeMap::new(),
        tuning: None,
    };
    match &opts.shard {
        // A shard's summaries cover only its slice: it writes the shard result that `merge` reads.
        Some(assignment) => shard::write_shard_result(dir, opts, assignment, &report)?,
        None => write_report(dir, &report, &scenarios, &opts.metrics)?,
    }
    Ok(report)
}

/// The summaries per K ([`slowdown_key`]) of a suite's runs (`results` in any order).
pub(crate) fn summarize_runs(methods: &[String], slowdowns: &[f64], scenarios: &[Scenario], metrics: &MetricSet, results: &[RunResult]) -> BTreeMap<String, SlowdownReport> {
    // Aggregate per K, per method (and per scenario); failed runs are excluded and counted.
    let summarize = |filter: &dyn Fn(&RunResult) -> bool, method: &str| -> MethodSummary {
        let rs: Vec<&RunResult> = results.iter().filter(|r| filter(r) && r.method == method).collect();
        let agents: Vec<&AgentMetrics> = rs.iter().filter(|r| !r.failed()).flat_map(|r| r.agents.iter().filter(|a| a.method == method)).collect();
        let errors = rs.iter().filter(|r| r.error.is_some()).count();
        let diverged_runs = rs.iter().filter(|r| r.error.is_none() && r.diverged.is_some()).count();
        MethodSummary { runs: agents.len(), errors, diverged_runs, failed_runs: errors + diverged_runs, values: metrics.summarize(&agents) }
    };
    let mut by_slowdown = BTreeMap::new();
    for &k in slowdowns {
        let at_k = |r: &RunResult| r.cpu_slowdown == k;
        let by_method: BTreeMap<String, MethodSummary> = methods.iter().map(|m| (m.clone(), summarize(&at_k, m))).collect();
        let mut per_scenario = BTreeMap::new();
        for s in scenarios {
            let inner = methods.iter().map(|m| (m.clone(), summarize(&|r: &RunResult| at_k(r) && r.scenario == s.name(), m))).collect();
            per_scenario.insert(s.name().to_string(), inner);
        }
        let mut per_side = BTreeMap::new();
        let sides: std::collections::BTreeSet<&str> = scenarios.iter().filter_map(|s| s.spec.side.as_deref()).collect();
        for side in sides {
            let on_side: std::collections::BTreeSet<&str> = scenarios.iter().filter(|s| s.spec.side.as_deref() == Some(side)).map(|s| s.name()).collect();
            let inner = methods.iter().map(|m| (m.clone(), summarize(&|r: &RunResult| at_k(r) && on_side.contains(r.scenario.as_str()), m))).collect();
            per_side.insert(side.to_string(), inner);
        }
        by_slowdown.insert(slowdown_key(k), SlowdownReport { cpu_slowdown: k, methods: by_method, per_scenario, per_side });
    }
    by_slowdown
}

/// Write `metrics.json` and `report.md` of a suite report into `dir`.
pub(crate) fn write_report(dir: &Path, report: &SuiteReport, scenarios: &[Scenario], metrics: &MetricSet) -> Result<(), EvalError> {
    let json_path = dir.join("metrics.json");
    let text = serde_json::to_string_pretty(report).map_err(io_err(&json_path))?;
    std::fs::write(&json_path, text).map_err(io_err(&json_path))?;
    let md_path = dir.join("report.md");
    std::fs::write(&md_path, render_report(report, scenarios, metrics)).map_err(io_err(&md_path))?;
    Ok(())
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
    /// Why the simulation diverged, if it did.
    #[serde(default)]
    pub diverged: Option<String>,
    /// Metrics per controlled agent.
    pub agents: Vec<AgentMetrics>,
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.digits$}"))
}

impl std::fmt::Display for RunSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{} with {}: {:.1} s simulated in {:.2} s wall", self.scenario, self.method, self.sim_time, self.wall_s)?;
        if let Some(d) = &self.diverged {
            writeln!(f, "  FAILED RUN: {d}")?;
        }
        for a in &self.agents {
            let clear = a.get("min_clearance_vessels").and_then(|l| l.as_array()).and_then(|l| l.iter().filter_map(|c| c.get(2).and_then(|x| x.as_f64())).reduce(f64::min));
            writeln!(
                f,
                "  vessel {} ({}): goal {}, collision {}, violations RH {} / LH {} ({:.0} % RH), min clearance vessels {} m, quay {} m, solves {} (failures {}, fallbacks {}, longest streak {}{}, median {:.2} ms, max {:.2} ms)",
                a.vessel,
                a.method,
                a.number("time_to_goal").map_or("not reached".to_string(), |t| format!("at {t:.1} s")),
                if a.flag("collision") { "YES" } else { "no" },
                a.count("rh_violations"),
                a.count("lh_violations"),
                a.number("rh_violation_pct").unwrap_or(0.0),
                opt(clear, 2),
                opt(a.number("min_clearance_quay"), 2),
                a.count("control_steps"),
                a.count("solver_failures"),
                a.count("fallback_ticks"),
                a.count("longest_fallback_streak"),
                if a.flag("stuck") { ", STUCK" } else { "" },
                a.number("solve_ms_median").unwrap_or(0.0),
                a.number("solve_ms_max").unwrap_or(0.0)
            )?;
        }
        Ok(())
    }
}

/// Run one scenario file once (`run <scenario.toml> --method m --plot file.png`). `method`
/// None uses the scenario's `ego.method`. A run file gets its timing file beside it
/// (`<run file>.timing.json`).
#[allow(clippy::too_many_arguments)]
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
        write_run(p, &record, wall_s)?;
    }
    if let Some(p) = plot_path {
        let map = s.load_map()?;
        plot::plot_run(&record, &map, p, &format!("{} - {}", s.name(), method), &TrajectoryPlotOptions::default())?;
    }
    Ok(RunSummary {
        scenario: s.name().to_string(),
        method,
        sim_time: record.samples.last().map_or(0.0, |x| x.t),
        wall_s,
        diverged: record.divergence.as_ref().map(|d| d.to_string()),
        agents,
    })
}
