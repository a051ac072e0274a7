//! Sharded evaluation: `evaluate --shard i/n` runs a deterministic slice of a suite's work and
//! writes a shard result; [`merge`] combines the `n` shard results into the folder one
//! unsharded evaluation writes (identical apart from timing fields, see
//! [`crate::metrics::is_timing_key`]).
//!
//! # Which shard runs what
//! The work items of a suite are its (K, scenario, method, run) quadruples
//! ([`super::work_list`]). Each has an expected cost
//! `duration [s] x sum over the run's controlled vessels of the weight of the vessel's method`
//! ([`CostModel`]; the weights are relative CPU time per simulated second measured on the
//! paper suite: RA-MPCC 1, LMPCC 0.75, BFS-NMPC 0.25, any other method 1). K does not enter:
//! a slower planner computer gets a smaller deterministic budget, which, if anything, makes a
//! run cheaper. Items are assigned by longest-processing-time first: in order of decreasing
//! cost (ties: report order), each goes to the shard with the least cost so far (ties: the
//! lowest index). The plan depends only on the suite files and the options, so every shard
//! process computes the same plan, every item belongs to exactly one shard, and no shard's
//! expected cost exceeds another's by more than one item's cost. Several suites of one
//! evaluation (the CLI's paper and multi-vessel suites) are planned in one pass
//! ([`plan_suites`]): the loads carry over from one suite to the next.
//!
//! Shards are numbered 1..=n (`--shard 1/3` is the first of three); schedulers that count
//! from 0 (Kubernetes' `JOB_COMPLETION_INDEX`) add 1 (see `deploy/`).
//!
//! # The shard result
//! A shard writes the run files (`runs/`), timing files (`timing/`) and the figures of the
//! runs it owns (plus the suite-level figures, which every shard draws) like an evaluation,
//! and, instead of `metrics.json` / `report.md` (whose summaries would cover a slice only),
//! [`SHARD_FILE`]: a [`ShardResult`] with the [`ShardManifest`] (commit, suite, seed, settings,
//! i/n), the plan, the scenario files' text, and every owned run's result with its per-agent
//! metric values. The CLI's multi-vessel suite has its own shard result in `multi/`.
//!
//! # Merge
//! [`merge`] reads the shard results, refuses shards whose manifests differ in anything but
//! the index (naming the first differing field: `build.commit`, `suite.files_hash`, `seed`,
//! `settings.methods`, ...), a missing or a duplicated shard, and a shard whose runs are not
//! exactly its part of the plan; then it copies the files, recomputes the summaries from the
//! per-agent values with the same code as an evaluation, and writes `metrics.json` and
//! `report.md` into a results folder that appears atomically (see [`super::output`]).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use serde_json::Value;
use thiserror::Error;

use super::{io_err, load_scenarios, run_figure_name, slowdown_key, summarize_runs, work_list, write_report, EvalError, EvalOptions, ResultsDir, RunResult, SuiteReport};
use crate::metrics::{MetricSet, NormZones};
use crate::rng::hash_str;
use crate::scenario::{self, OtherMotion, Scenario};

/// The shard result file of a shard's results folder.
pub const SHARD_FILE: &str = "shard.json";

/// Format tag of [`ShardResult`].
pub const SHARD_FORMAT: &str = "ra-mpcc-shard-v1";

/// Errors of sharding and merging.
#[derive(Debug, Error)]
pub enum ShardError {
    /// `--shard` is not `i/n` with 1 <= i <= n.
    #[error("invalid shard `{0}`: expected i/n with 1 <= i <= n (e.g. 2/8; shards count from 1)")]
    BadSpec(String),
    /// Shards disagree on a manifest field.
    #[error("cannot merge: the shards disagree on `{field}`: {left} has {left_value}, {right} has {right_value}")]
    Mismatch {
        /// Dotted manifest field (`build.commit`, `seed`, `settings.methods`, ...).
        field: String,
        /// First shard folder.
        left: String,
        /// Its value.
        left_value: String,
        /// The other shard folder.
        right: String,
        /// Its value.
        right_value: String,
    },
    /// Shards of 1..=n are missing.
    #[error("cannot merge: shard(s) {missing} of {count} missing (given: {given})")]
    Missing {
        /// The missing indices, `2/3, 3/3`.
        missing: String,
        /// n.
        count: usize,
        /// What was given (`1/3 from dir`).
        given: String,
    },
    /// The same shard twice.
    #[error("cannot merge: shard {index}/{count} is given twice: {first} and {second}")]
    Duplicate {
        /// i.
        index: usize,
        /// n.
        count: usize,
        /// One folder.
        first: String,
        /// The other.
        second: String,
    },
    /// A folder is not a (complete) shard result, or its content contradicts its manifest.
    #[error("{path}: {message}")]
    BadShard {
        /// The folder or file.
        path: String,
        /// Why.
        message: String,
    },
    /// Reading or writing failed.
    #[error(transparent)]
    Eval(#[from] EvalError),
}

/// Shard `index` of `count` (1-based: `1/3`, `2/3`, `3/3`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardSpec {
    /// i, 1..=count.
    pub index: usize,
    /// n >= 1.
    pub count: usize,
}

impl FromStr for ShardSpec {
    type Err = ShardError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || ShardError::BadSpec(s.to_string());
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

impl std::fmt::Display for ShardSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Expected cost of a work item (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CostModel {
    /// Relative CPU time per simulated second and controlled vessel, by method.
    pub method_weights: BTreeMap<String, f64>,
    /// Weight of a method not listed.
    pub default_weight: f64,
}

impl Default for CostModel {
    fn default() -> Self {
        let method_weights = [("ra-mpcc", 1.0), ("lmpcc", 0.75), ("bfs-nmpc", 0.25)].into_iter().map(|(m, w)| (m.to_string(), w)).collect();
        Self { method_weights, default_weight: 1.0 }
    }
}

impl CostModel {
    fn weight(&self, method: &str) -> f64 {
        self.method_weights.get(method).copied().unwrap_or(self.default_weight)
    }

    /// Expected cost of one run of `scenario` with ego method `method`.
    pub fn cost(&self, scenario: &Scenario, method: &str) -> f64 {
        let others: f64 = scenario
            .others
            .iter()
            .filter_map(|o| match &o.motion {
                OtherMotion::Controlled(c) => Some(if c.method == "same" { self.weight(method) } else { self.weight(&c.method) }),
                OtherMotion::Track(_) => None,
            })
            .sum();
        scenario.spec.duration * (self.weight(method) + others)
    }
}

/// One work item of a suite's plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanItem {
    /// K.
    pub cpu_slowdown: f64,
    /// Scenario name.
    pub scenario: String,
    /// Ego method.
    pub method: String,
    /// Variation index.
    pub run_index: usize,
    /// Expected cost ([`CostModel`]).
    pub cost: f64,
    /// The shard (1-based) that runs it.
    pub shard: usize,
}

impl PlanItem {
    fn key(&self) -> (String, String, String, usize) {
        (slowdown_key(self.cpu_slowdown), self.scenario.clone(), self.method.clone(), self.run_index)
    }
}

/// A shard's part of one suite: the whole plan (every item with its shard) and which shard
/// this is. Set as [`EvalOptions::shard`].
#[derive(Debug, Clone, PartialEq)]
pub struct ShardAssignment {
    /// This shard.
    pub spec: ShardSpec,
    /// Every item of the suite, in report order.
    pub plan: Vec<PlanItem>,
    /// The cost model of the plan.
    pub cost_model: CostModel,
}

impl ShardAssignment {
    /// This shard's items.
    pub fn owned(&self) -> impl Iterator<Item = &PlanItem> {
        self.plan.iter().filter(move |p| p.shard == self.spec.index)
    }

    /// This shard's expected cost and the whole suite's.
    pub fn costs(&self) -> (f64, f64) {
        (self.owned().map(|p| p.cost).sum(), self.plan.iter().map(|p| p.cost).sum())
    }

    /// Keep the jobs of this shard; the plan must list exactly `jobs` (else the suite changed
    /// between planning and running).
    pub(crate) fn select(&self, jobs: Vec<(f64, usize, String, usize)>, scenarios: &[Scenario]) -> Result<Vec<(f64, usize, String, usize)>, EvalError> {
        let keys: Vec<_> = jobs.iter().map(|(k, si, m, r)| (slowdown_key(*k), scenarios[*si].name().to_string(), m.clone(), *r)).collect();
        let planned: Vec<_> = self.plan.iter().map(PlanItem::key).collect();
        if keys != planned {
            return Err(EvalError::InvalidOptions(format!("the shard plan ({} items) does not match the suite's work ({} items): the suite changed after planning", planned.len(), keys.len())));
        }
        Ok(jobs.into_iter().zip(&self.plan).filter(|(_, p)| p.shard == self.spec.index).map(|(j, _)| j).collect())
    }
}

/// Plan several suites of one evaluation for shard `spec` (see the module docs); one
/// assignment per suite, in order.
pub fn plan_suites(suites: &[&EvalOptions], spec: ShardSpec, cost_model: &CostModel) -> Result<Vec<ShardAssignment>, EvalError> {
    let mut loads = vec![0.0_f64; spec.count];
    let mut out = Vec::new();
    for opts in suites {
        opts.validate()?;
        let (scenarios, _) = load_scenarios(&opts.suite_dir)?;
        let mut plan: Vec<PlanItem> = work_list(opts, &scenarios)
            .into_iter()
            .map(|(k, si, m, r)| PlanItem { cpu_slowdown: k, scenario: scenarios[si].name().to_string(), cost: cost_model.cost(&scenarios[si], &m), method: m, run_index: r, shard: 0 })
            .collect();
        let mut order: Vec<usize> = (0..plan.len()).collect();
        // Longest first; equal costs in report order (a stable sort keeps it).
        order.sort_by(|a, b| plan[*b].cost.total_cmp(&plan[*a].cost));
        for i in order {
            let mut best = 0;
            for s in 1..spec.count {
                if loads[s] < loads[best] {
                    best = s;
                }
            }
            loads[best] += plan[i].cost;
            plan[i].shard = best + 1;
        }
        out.push(ShardAssignment { spec, plan, cost_model: cost_model.clone() });
    }
    Ok(out)
}

/// The build that wrote a shard.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BuildInfo {
    /// `canal-sim` package version.
    pub version: String,
    /// `git rev-parse HEAD` when the binary was built (None: built outside a git checkout;
    /// uncommitted changes are not seen, so build cluster binaries from a clean checkout).
    pub commit: Option<String>,
}

impl BuildInfo {
    /// This binary's.
    pub fn current() -> Self {
        Self { version: env!("CARGO_PKG_VERSION").to_string(), commit: option_env!("CANAL_SIM_GIT_COMMIT").map(str::to_string) }
    }
}

/// What a shard was computed from: everything except `shard.index` must agree between the
/// shards of one merge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardManifest {
    /// This shard.
    pub shard: ShardSpec,
    /// The build.
    pub build: BuildInfo,
    /// The suite.
    pub suite: SuiteIdentity,
    /// Base seed.
    pub seed: u64,
    /// The evaluation settings.
    pub settings: ShardSettings,
    /// Hash of the whole plan (items, costs, shards; FNV-1a of its JSON, hex).
    pub plan_hash: String,
}

/// The suite of a shard.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SuiteIdentity {
    /// Suite name (directory name).
    pub name: String,
    /// Suite directory as given.
    pub suite_dir: String,
    /// Hash of every `*.toml` file of the suite (names and contents; FNV-1a, hex).
    pub files_hash: String,
}

/// The evaluation settings of a shard.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardSettings {
    /// Runs per scenario and method.
    pub runs: usize,
    /// Methods.
    pub methods: Vec<String>,
    /// K values.
    pub cpu_slowdowns: Vec<f64>,
    /// Wall-clock limit on.
    pub wall_clock_limit: bool,
    /// Violation regions.
    pub zones: NormZones,
    /// Metric keys, in order.
    pub metrics: Vec<String>,
    /// Figures drawn.
    pub plots: bool,
    /// The cost model of the plan.
    pub cost_model: CostModel,
}

/// A scenario file of the suite (so that `merge` needs no access to the suite).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioText {
    /// Path as loaded.
    pub file: String,
    /// Its text.
    pub text: String,
}

/// One run of a shard: its result (as in `metrics.json`) and the per-agent metric values the
/// summaries aggregate (`metrics.json` has only the per-agent entries).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardRun {
    /// The run's result.
    pub result: RunResult,
    /// Per agent (in `result.agents` order): metric key -> value.
    pub agent_values: Vec<BTreeMap<String, Value>>,
}

/// Contents of [`SHARD_FILE`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardResult {
    /// [`SHARD_FORMAT`].
    pub format: String,
    /// What the shard was computed from.
    pub manifest: ShardManifest,
    /// The shard's suite report without summaries, runs and figures (the suite-level fields
    /// `merge` copies).
    pub header: SuiteReport,
    /// The suite's scenario files.
    pub scenario_files: Vec<ScenarioText>,
    /// The whole plan.
    pub plan: Vec<PlanItem>,
    /// The runs this shard owns, in report order.
    pub runs: Vec<ShardRun>,
    /// Figures written, relative to the folder, in report order.
    pub figures: Vec<String>,
}

fn hex(h: u64) -> String {
    format!("{h:016x}")
}

fn scenario_texts(dir: &Path) -> Result<Vec<ScenarioText>, EvalError> {
    scenario::suite_files(dir)?
        .into_iter()
        .map(|f| Ok(ScenarioText { text: std::fs::read_to_string(&f).map_err(io_err(&f))?, file: f.display().to_string() }))
        .collect()
}

fn files_hash(files: &[ScenarioText]) -> String {
    let names: Vec<String> = files.iter().map(|f| format!("{}\u{0}{}", Path::new(&f.file).file_name().map_or(String::new(), |n| n.to_string_lossy().to_string()), hex(hash_str(&f.text)))).collect();
    hex(hash_str(&names.join("\u{1}")))
}

/// Write the shard result of `report` (the shard's runs) into `dir` (called by
/// [`super::run_suite_into`] when [`EvalOptions::shard`] is set).
pub(crate) fn write_shard_result(dir: &Path, opts: &EvalOptions, assignment: &ShardAssignment, report: &SuiteReport) -> Result<(), EvalError> {
    let scenario_files = scenario_texts(&opts.suite_dir)?;
    let plan_json = serde_json::to_string(&assignment.plan).map_err(io_err(dir))?;
    let manifest = ShardManifest {
        shard: assignment.spec,
        build: BuildInfo::current(),
        suite: SuiteIdentity { name: report.suite.clone(), suite_dir: report.suite_dir.clone(), files_hash: files_hash(&scenario_files) },
        seed: opts.seed,
        settings: ShardSettings {
            runs: opts.runs,
            methods: opts.methods.clone(),
            cpu_slowdowns: opts.slowdowns(),
            wall_clock_limit: opts.compute.wall_clock_limit,
            zones: opts.zones,
            metrics: opts.metrics.iter().map(|m| m.key().to_string()).collect(),
            plots: opts.plots,
            cost_model: assignment.cost_model.clone(),
        },
        plan_hash: hex(hash_str(&plan_json)),
    };
    let runs = report.runs.iter().map(|r| ShardRun { agent_values: r.agents.iter().map(|a| a.values.clone()).collect(), result: r.clone() }).collect();
    let header = SuiteReport { methods: BTreeMap::new(), per_scenario: BTreeMap::new(), by_slowdown: BTreeMap::new(), runs: Vec::new(), figures: Vec::new(), ablation: BTreeMap::new(), suites: BTreeMap::new(), ..report.clone() };
    let result = ShardResult { format: SHARD_FORMAT.into(), manifest, header, scenario_files, plan: assignment.plan.clone(), runs, figures: report.figures.clone() };
    let path = dir.join(SHARD_FILE);
    let text = serde_json::to_string(&result).map_err(io_err(&path))?;
    std::fs::write(&path, text).map_err(io_err(&path))
}

/// A shard result as read by [`merge`].
struct LoadedShard {
    dir: PathBuf,
    result: ShardResult,
}

fn read_shard(dir: &Path) -> Result<LoadedShard, ShardError> {
    let bad = |m: String| ShardError::BadShard { path: dir.display().to_string(), message: m };
    if dir.join(super::INCOMPLETE_MARKER).exists() {
        return Err(bad("this shard did not complete (it has an INCOMPLETE marker)".into()));
    }
    let path = dir.join(SHARD_FILE);
    if !path.exists() {
        return Err(bad(format!("no {SHARD_FILE}: not a shard result (write one with `evaluate --shard i/n`)")));
    }
    let text = std::fs::read_to_string(&path).map_err(|e| bad(e.to_string()))?;
    let result: ShardResult = serde_json::from_str(&text).map_err(|e| ShardError::BadShard { path: path.display().to_string(), message: e.to_string() })?;
    if result.format != SHARD_FORMAT {
        return Err(bad(format!("shard format `{}`, this merge reads `{SHARD_FORMAT}`", result.format)));
    }
    Ok(LoadedShard { dir: dir.to_path_buf(), result })
}

/// Dotted leaves of a JSON document (for naming the first differing manifest field).
fn leaves(prefix: &str, v: &Value, out: &mut Vec<(String, String)>) {
    match v {
        Value::Object(m) => m.iter().for_each(|(k, x)| leaves(&if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") }, x, out)),
        other => out.push((prefix.to_string(), other.to_string())),
    }
}

fn check_same(a: &LoadedShard, b: &LoadedShard) -> Result<(), ShardError> {
    let fields = |s: &LoadedShard| -> Vec<(String, String)> {
        let mut v = serde_json::to_value(&s.result.manifest).unwrap_or(Value::Null);
        if let Some(Value::Object(shard)) = v.get_mut("shard") {
            shard.remove("index");
        }
        let mut out = Vec::new();
        leaves("", &v, &mut out);
        out
    };
    let (fa, fb) = (fields(a), fields(b));
    let get = |f: &[(String, String)], k: &str| f.iter().find(|(x, _)| x == k).map_or("nothing".to_string(), |(_, v)| v.clone());
    // Report the fields in manifest order (shard count, build, suite, seed, settings, plan).
    for (k, _) in fa.iter().chain(fb.iter().filter(|(k, _)| !fa.iter().any(|(x, _)| x == k))) {
        let (va, vb) = (get(&fa, k), get(&fb, k));
        if va != vb {
            let field = if k == "shard.count" { "shard count".to_string() } else { k.clone() };
            return Err(ShardError::Mismatch { field, left: a.dir.display().to_string(), left_value: va, right: b.dir.display().to_string(), right_value: vb });
        }
    }
    Ok(())
}

/// Subfolders of a shard result that hold a shard result of another suite (`multi`).
fn sub_suites(dir: &Path) -> Result<BTreeSet<String>, EvalError> {
    let mut out = BTreeSet::new();
    for e in std::fs::read_dir(dir).map_err(io_err(dir))? {
        let e = e.map_err(io_err(dir))?;
        if e.path().is_dir() && e.path().join(SHARD_FILE).exists() {
            out.insert(e.file_name().to_string_lossy().to_string());
        }
    }
    Ok(out)
}

fn copy_file(from: &Path, to: &Path) -> Result<(), ShardError> {
    if to.exists() {
        return Err(ShardError::BadShard { path: from.display().to_string(), message: format!("{} is also in another shard (a duplicated run)", to.display()) });
    }
    std::fs::copy(from, to).map_err(io_err(from))?;
    Ok(())
}

/// Check the shards of one suite (in any order): same manifests but for the index, every
/// index once, the same plan, this merge's metrics, each shard's runs exactly its part of the
/// plan. Returns them by index.
fn validate<'a>(shards: &'a [LoadedShard], metrics: &MetricSet) -> Result<Vec<&'a LoadedShard>, ShardError> {
    let first = shards.first().ok_or_else(|| ShardError::BadShard { path: ".".into(), message: "no shard folder given".into() })?;
    let count = first.result.manifest.shard.count;
    for s in shards {
        check_same(first, s)?;
    }
    // Every index 1..=n exactly once.
    let mut by_index: BTreeMap<usize, &LoadedShard> = BTreeMap::new();
    for s in shards {
        let i = s.result.manifest.shard.index;
        if let Some(prev) = by_index.insert(i, s) {
            return Err(ShardError::Duplicate { index: i, count, first: prev.dir.display().to_string(), second: s.dir.display().to_string() });
        }
    }
    let missing: Vec<String> = (1..=count).filter(|i| !by_index.contains_key(i)).map(|i| format!("{i}/{count}")).collect();
    if !missing.is_empty() {
        let given = by_index.iter().map(|(i, s)| format!("{i}/{count} from {}", s.dir.display())).collect::<Vec<_>>().join(", ");
        return Err(ShardError::Missing { missing: missing.join(", "), count, given });
    }
    let ordered: Vec<&LoadedShard> = by_index.values().copied().collect();
    let plan = &first.result.plan;
    for s in &ordered {
        if s.result.plan != *plan {
            return Err(ShardError::Mismatch {
                field: "plan".into(),
                left: first.dir.display().to_string(),
                left_value: first.result.manifest.plan_hash.clone(),
                right: s.dir.display().to_string(),
                right_value: s.result.manifest.plan_hash.clone(),
            });
        }
    }
    let metric_keys: Vec<String> = metrics.iter().map(|m| m.key().to_string()).collect();
    if metric_keys != first.result.manifest.settings.metrics {
        return Err(ShardError::BadShard {
            path: first.dir.display().to_string(),
            message: format!("the shards computed the metrics [{}], this merge summarises [{}]", first.result.manifest.settings.metrics.join(", "), metric_keys.join(", ")),
        });
    }
    // Each shard's runs are exactly its part of the plan.
    let mut runs: BTreeSet<(String, String, String, usize)> = BTreeSet::new();
    for s in &ordered {
        let idx = s.result.manifest.shard.index;
        let want: BTreeSet<_> = plan.iter().filter(|p| p.shard == idx).map(PlanItem::key).collect();
        let mut got = BTreeSet::new();
        for r in &s.result.runs {
            let key = (slowdown_key(r.result.cpu_slowdown), r.result.scenario.clone(), r.result.method.clone(), r.result.run_index);
            if !got.insert(key.clone()) || !runs.insert(key.clone()) {
                return Err(ShardError::BadShard { path: s.dir.display().to_string(), message: format!("run {key:?} is given twice (a duplicated run)") });
            }
        }
        if got != want {
            let lacks: Vec<String> = want.difference(&got).map(|k| format!("{k:?}")).collect();
            let extra: Vec<String> = got.difference(&want).map(|k| format!("{k:?}")).collect();
            return Err(ShardError::BadShard {
                path: s.dir.display().to_string(),
                message: format!("shard {idx}/{count} does not hold exactly its part of the plan (missing runs: [{}]; runs of other shards: [{}])", lacks.join(", "), extra.join(", ")),
            });
        }
    }
    Ok(ordered)
}

/// Merge the shards of one suite (`shards` in any order) into `out` (an existing folder).
fn merge_suite(shards: &[LoadedShard], out: &Path, metrics: &MetricSet) -> Result<(SuiteReport, Vec<Scenario>), ShardError> {
    let ordered = validate(shards, metrics)?;
    let first = ordered[0];
    let plan = &first.result.plan;
    let by_index: BTreeMap<usize, &LoadedShard> = ordered.iter().map(|s| (s.result.manifest.shard.index, *s)).collect();
    let runs: BTreeMap<(String, String, String, usize), (usize, &ShardRun)> = ordered
        .iter()
        .flat_map(|s| s.result.runs.iter().map(move |r| ((slowdown_key(r.result.cpu_slowdown), r.result.scenario.clone(), r.result.method.clone(), r.result.run_index), (s.result.manifest.shard.index, r))))
        .collect();
    let mut results: Vec<RunResult> = Vec::with_capacity(plan.len());
    let mut owners: Vec<usize> = Vec::with_capacity(plan.len());
    for p in plan {
        let Some((idx, r)) = runs.get(&p.key()) else { continue };
        let mut result = r.result.clone();
        if r.agent_values.len() != result.agents.len() {
            return Err(ShardError::BadShard { path: by_index[idx].dir.display().to_string(), message: format!("run {:?}: {} agents but {} value sets", p.key(), result.agents.len(), r.agent_values.len()) });
        }
        for (a, v) in result.agents.iter_mut().zip(&r.agent_values) {
            a.values = v.clone();
        }
        results.push(result);
        owners.push(*idx);
    }

    // Files: every shard's run and timing files (a name in two shards is a duplicate), the
    // run figures of each shard's runs, the suite figures of shard 1.
    for sub in ["runs", "timing"] {
        let dst = out.join(sub);
        std::fs::create_dir_all(&dst).map_err(io_err(&dst))?;
        for s in &ordered {
            let src = s.dir.join(sub);
            if !src.exists() {
                continue;
            }
            for e in std::fs::read_dir(&src).map_err(io_err(&src))? {
                let e = e.map_err(io_err(&src))?;
                copy_file(&e.path(), &dst.join(e.file_name()))?;
            }
        }
    }
    let header = &first.result.header;
    let mut figures = Vec::new();
    let mut run_figures = BTreeSet::new();
    if first.result.manifest.settings.plots {
        let fig_dir = out.join("figures");
        std::fs::create_dir_all(&fig_dir).map_err(io_err(&fig_dir))?;
        // Run figures: run 0 of every scenario and method at every K, in report order.
        for (r, idx) in results.iter().zip(&owners) {
            if r.run_index != 0 || r.file.is_none() {
                continue;
            }
            let name = format!("figures/{}", run_figure_name(&r.scenario, &r.method, r.cpu_slowdown));
            let owner = by_index[idx];
            if !owner.result.figures.contains(&name) {
                return Err(ShardError::BadShard { path: owner.dir.display().to_string(), message: format!("shard lacks the figure {name} of its run") });
            }
            copy_file(&owner.dir.join(&name), &out.join(&name))?;
            run_figures.insert(name.clone());
            figures.push(name);
        }
        let all_run_figures: BTreeSet<String> = plan.iter().filter(|p| p.run_index == 0).map(|p| format!("figures/{}", run_figure_name(&p.scenario, &p.method, p.cpu_slowdown))).collect();
        let suite_figures: Vec<String> = first.result.figures.iter().filter(|f| !all_run_figures.contains(*f)).cloned().collect();
        for s in &ordered {
            let theirs: Vec<&String> = s.result.figures.iter().filter(|f| !all_run_figures.contains(*f)).collect();
            if theirs != suite_figures.iter().collect::<Vec<_>>() {
                return Err(ShardError::Mismatch { field: "figures".into(), left: first.dir.display().to_string(), left_value: format!("{suite_figures:?}"), right: s.dir.display().to_string(), right_value: format!("{theirs:?}") });
            }
        }
        for f in suite_figures {
            copy_file(&first.dir.join(&f), &out.join(&f))?;
            figures.push(f);
        }
    }

    // The scenarios as the evaluation loaded them (for the report's encounter column).
    let mut parsed = Vec::new();
    for t in &first.result.scenario_files {
        let base = Path::new(&t.file).parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf);
        if let Ok(s) = Scenario::from_toml(&t.text, &t.file, &base) {
            parsed.push(s);
        }
    }
    let mut scenarios = Vec::new();
    for name in &header.scenarios {
        let s = parsed.iter().find(|s| s.name() == name).ok_or_else(|| ShardError::BadShard { path: first.dir.display().to_string(), message: format!("scenario `{name}` is not in the shard's scenario files") })?;
        scenarios.push(s.clone());
    }
    let slowdowns = &first.result.manifest.settings.cpu_slowdowns;
    let methods = &first.result.manifest.settings.methods;
    let by_slowdown = summarize_runs(methods, slowdowns, &scenarios, metrics, &results);
    let primary = slowdowns.first().and_then(|k| by_slowdown.get(&slowdown_key(*k))).cloned();
    let methods = primary.as_ref().map(|p| p.methods.clone()).unwrap_or_default();
    let report = SuiteReport {
        ablation: super::ablation_groups(&methods),
        suites: BTreeMap::new(),
        methods,
        per_scenario: primary.map(|p| p.per_scenario).unwrap_or_default(),
        by_slowdown,
        runs: results,
        figures,
        ..header.clone()
    };
    write_report(out, &report, &scenarios, metrics)?;
    Ok((report, scenarios))
}

/// Merge shard results (folders written by `evaluate --shard i/n`, in any order) into the
/// results folder `out` (refused if it exists and is not empty, unless `force`; it appears
/// complete or not at all). Returns the report of every suite: `""` for the top folder, then
/// the sub-suites (`multi`).
pub fn merge(shard_dirs: &[PathBuf], out: &Path, force: bool, metrics: &MetricSet) -> Result<Vec<(String, SuiteReport)>, ShardError> {
    if shard_dirs.is_empty() {
        return Err(ShardError::BadShard { path: out.display().to_string(), message: "no shard folder given".into() });
    }
    let top: Vec<LoadedShard> = shard_dirs.iter().map(|d| read_shard(d)).collect::<Result<_, _>>()?;
    // Check the shards before the sub-suites so that the error names the real mismatch.
    validate(&top, metrics)?;
    let subs = sub_suites(&top[0].dir)?;
    for s in &top {
        let theirs = sub_suites(&s.dir)?;
        if theirs != subs {
            return Err(ShardError::Mismatch {
                field: "sub-suites".into(),
                left: top[0].dir.display().to_string(),
                left_value: format!("{subs:?}"),
                right: s.dir.display().to_string(),
                right_value: format!("{theirs:?}"),
            });
        }
    }
    let mut suites = Vec::new();
    for sub in subs {
        let shards: Vec<LoadedShard> = shard_dirs.iter().map(|d| read_shard(&d.join(&sub))).collect::<Result<_, _>>()?;
        validate(&shards, metrics)?;
        suites.push((sub, shards));
    }
    // Everything checked: nothing is staged for a merge that is refused.
    let dir = ResultsDir::prepare(out, force)?;
    let (top_report, top_scenarios) = merge_suite(&top, dir.path(), metrics)?;
    let mut reports = vec![(String::new(), top_report)];
    for (sub, shards) in suites {
        let target = dir.path().join(&sub);
        std::fs::create_dir_all(&target).map_err(io_err(&target))?;
        reports.push((sub, merge_suite(&shards, &target, metrics)?.0));
    }
    // The top level of the plan: the other suites' summaries and the ablations, as `evaluate`.
    if reports.len() > 1 {
        let mut combined = super::combine_reports(&reports[0].1, &reports[1..]);
        // The shards do not carry the suites root: the tuning statement is read beside the
        // top-level suite (`scenarios/paper` -> `scenarios/`), where a default `evaluate` reads it.
        combined.tuning = Path::new(&combined.suite_dir).parent().map(crate::tuning::TuningStatement::read);
        write_report(dir.path(), &combined, &top_scenarios, metrics)?;
        reports[0].1 = combined;
    }
    dir.commit()?;
    Ok(reports)
}
