//! Deterministic tuning of a planner parameter on a tuning suite (`role = "tuning"` in its
//! `suite.toml`), kept apart from the test suites the evaluation reports (issue 15.3).
//!
//! The procedure (`ra-mpcc tune --suite scenarios/tuning --param h --values 0.5,0.75,1,1.25,1.5,2,3,4.8`):
//! for every candidate value, every scenario of the suite is run `runs` times (the manifest's
//! `runs`, seeded variations 0..runs, base seed `seed`) with every tuned method (the manifest's
//! `methods`: RA-MPCC and LMPCC) built with that value. Each method is tuned on its own runs
//! (h is a parameter of both MPC planners; neither method's value is chosen on the other's
//! outcomes). The runs are scored with the standard metrics and, per method, the candidates
//! are ranked by the lexicographic objective [`OBJECTIVE`]:
//!
//! 1. runs with a collision or a failed (diverged / errored) run: fewer is better;
//! 2. runs that did not reach the goal: fewer is better;
//! 3. right-handed violations, summed over the runs: fewer is better;
//! 4. the comfort-distance shortfall ([`crate::metrics::comfort`]): per encounter,
//!    max(0, D_c - clearance at the closest point of approach), with D_c the comfort passing
//!    distance the planner itself asks for (`canal_planner::mpcc::ComfortDistance`,
//!    clamp(0.45 + 0.05 L + 0.4 |v_rel|, delta, 2) m for the other vessel's length L and the
//!    relative speed at the CPA), summed over the encounters of all the method's runs and
//!    ranked in whole [`SHORTFALL_UNIT_M`] = 0.1 m (rounded): less is better. What a mariner
//!    asks of a pass beyond "no collision, right side": enough room. Among values that are
//!    equal on 1-3 (for RA-MPCC every h from 0.5 to 4.8 was, with format v2), the one that
//!    keeps the comfort distance best wins instead of the tie rule.
//!
//! The largest heading to port of the path tangent before the CPA of a head-on encounter
//! (the other seamanship figure of the metric) is recorded per run and value but does not
//! rank: in the canal scenarios it mixes the return from a lane offset and the path's bends
//! with port turns, and it does not order the candidates (see the README).
//!
//! Ties (equal on all four) go to the paper's value of the parameter if it is among the tied
//! candidates, otherwise to the tied candidate closest to it (|ln(v / paper)|; then the first
//! listed): no deviation from the paper without evidence. The mean time to goal is reported
//! but does not rank (a 1 s difference over a few runs is not evidence). Every run uses the
//! deterministic compute budget, so the same command gives the same grid and choice on every
//! machine. The result records every run and says whether the planner's defaults equal the
//! choices or are at least among the tied optima; `scenarios/tuning_h.json` is the committed
//! result on the committed suite, checked by `tests/sim/scenario_tuning.rs` against the
//! defaults (each must be a tied optimum of its method).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use canal_planner::bfs_nmpc::METHOD_NAME as BFS_NMPC;
use canal_planner::mpcc::{Method, PlannerController, PlannerSettings};
use canal_planner::regulation::RegulationParams;

use crate::eval::{self, MethodRegistry};
use crate::metrics::comfort::{ComfortShortfall, COMFORT_SHORTFALL_KEY};
use crate::metrics::{MetricSet, NormZones};
use crate::scenario::{self, Scenario, ScenarioError, SuiteManifest, SuiteRole};
use crate::simulator::{Controller, FactoryError};
use crate::ComputeModel;

/// The format of a result: v3 adds the seamanship figures to every run and score and the
/// comfort shortfall to the objective (a v2 result does not read as v3).
pub const FORMAT: &str = "ra-mpcc-tune-v3";

/// The objective, as written into the result.
pub const OBJECTIVE: &str = "per method, lexicographic, smaller is better: (1) runs with a collision or that failed, (2) runs that did not reach the goal, (3) right-handed violations summed over the runs, (4) comfort-distance shortfall, per encounter max(0, D_c - clearance at the closest point of approach) with the planner's comfort distance D_c = clamp(0.45 + 0.05 L + 0.4 |v_rel|, delta, 2) m, summed over the runs, in whole 0.1 m; ties go to the paper's value if tied, else to the tied value closest to it (|ln(v / paper)|), then to the first listed; the mean time to goal and the largest port turn in a head-on encounter are reported, not ranked";

/// Number of criteria of the lexicographic objective.
pub const OBJECTIVE_LEN: usize = 4;

/// The objective of one method at one value: [collision or failed runs, goal-missed runs,
/// right-handed violations, comfort shortfall in [`SHORTFALL_UNIT_M`] units]; smaller is
/// better, compared lexicographically.
pub type Objective = [u64; OBJECTIVE_LEN];

/// The resolution at which the summed comfort shortfall ranks [m]: 0.1 m over all the runs
/// of a method (differences below it are not evidence; see the module docs).
pub const SHORTFALL_UNIT_M: f64 = 0.1;

/// The summed comfort shortfall in whole [`SHORTFALL_UNIT_M`] units (rounded to nearest).
pub fn shortfall_units(shortfall_m: f64) -> u64 {
    if shortfall_m.is_finite() && shortfall_m > 0.0 {
        (shortfall_m / SHORTFALL_UNIT_M).round() as u64
    } else {
        0
    }
}

/// Tuning failures.
#[derive(Debug, Error)]
pub enum TuneError {
    /// The suite could not be read.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// Running the suite failed.
    #[error(transparent)]
    Eval(#[from] eval::EvalError),
    /// The suite is not a tuning suite.
    #[error("{suite}: not a tuning suite (its suite.toml must say role = \"tuning\"): tuning on a test suite would report Table I on the data it was tuned on")]
    NotATuningSuite {
        /// Suite directory.
        suite: String,
    },
    /// Bad options.
    #[error("tune: {0}")]
    InvalidOptions(String),
    /// Writing the result failed.
    #[error("cannot write {path}: {message}")]
    Write {
        /// Target file.
        path: String,
        /// Why.
        message: String,
    },
}

/// A tunable planner parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TuneParam {
    /// The J_HO lateral spread factor h (`planner_spread_h`), a parameter of RA-MPCC and LMPCC.
    H,
    /// The right-of-way weight Q_RoW of RA-MPCC.
    QRow,
    /// The head-on / overtaking weight Q_HO of RA-MPCC (LMPCC uses the same value).
    QHo,
}

impl std::str::FromStr for TuneParam {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "h" => Ok(TuneParam::H),
            "q_row" => Ok(TuneParam::QRow),
            "q_ho" => Ok(TuneParam::QHo),
            _ => Err(format!("unknown tunable parameter `{s}` (available: h, q_row, q_ho)")),
        }
    }
}

impl TuneParam {
    /// Name on the command line and in the result.
    pub fn name(self) -> &'static str {
        match self {
            TuneParam::H => "h",
            TuneParam::QRow => "q_row",
            TuneParam::QHo => "q_ho",
        }
    }

    /// The paper's value (`bench_problem.md`): h = 4.8 ([`crate::methods::PAPER_H`]), Q_RoW and
    /// Q_HO as in [`RegulationParams::default`].
    pub fn paper_value(self) -> f64 {
        match self {
            TuneParam::H => crate::methods::PAPER_H,
            TuneParam::QRow => RegulationParams::default().q_row,
            TuneParam::QHo => RegulationParams::default().q_ho,
        }
    }

    /// The planner's default value for `method` (read from its default settings: one source of
    /// truth).
    pub fn planner_default(self, method: Method) -> f64 {
        let r = PlannerSettings::for_method(method).regulation;
        match self {
            TuneParam::H => r.h,
            TuneParam::QRow => r.q_row,
            TuneParam::QHo => r.q_ho,
        }
    }

    /// `settings` with this parameter set to `value` (Q_RoW only where it is on: LMPCC has none).
    pub fn apply(self, mut settings: PlannerSettings, value: f64) -> PlannerSettings {
        let r = &mut settings.regulation;
        match self {
            TuneParam::H => r.h = value,
            TuneParam::QRow if settings.method == Method::RaMpcc => r.q_row = value,
            TuneParam::QRow => {}
            TuneParam::QHo => r.q_ho = value,
        }
        settings
    }
}

/// The MPC method of a registry name (`ra-mpcc`, `lmpcc`), or None.
pub fn mpc_method(name: &str) -> Option<Method> {
    [Method::RaMpcc, Method::Lmpcc].into_iter().find(|m| m.name() == name)
}

/// The registry of the compared methods with `param` = `value` in both MPC planners
/// (`ra-mpcc`, `lmpcc`; `bfs-nmpc` unchanged).
pub fn variant_registry(param: TuneParam, value: f64) -> MethodRegistry {
    let mut r = MethodRegistry::new();
    for method in [Method::RaMpcc, Method::Lmpcc] {
        r.register(method.name(), move |ctx: &crate::ScenarioContext| {
            let settings = param.apply(PlannerSettings::for_method(method), value);
            PlannerController::with_settings(ctx, settings)
                .map(|p| Box::new(p) as Box<dyn Controller>)
                .map_err(|e| FactoryError { method: method.name().to_string(), message: e.to_string() })
        });
    }
    r.register(BFS_NMPC, crate::methods::bfs_nmpc_factory);
    r
}

/// Options of [`tune`].
#[derive(Debug, Clone, PartialEq)]
pub struct TuneOptions {
    /// The tuning suite (its `suite.toml` must have `role = "tuning"`).
    pub suite_dir: PathBuf,
    /// The parameter.
    pub param: TuneParam,
    /// Candidate values, in order (the tie rule: the paper's value, else the closest to it, else the first listed).
    pub values: Vec<f64>,
    /// Methods run with each value, each tuned on its own runs (None: the manifest's, or `ra-mpcc` and `lmpcc`).
    pub methods: Option<Vec<String>>,
    /// Runs per scenario (None: the manifest's, or 2).
    pub runs: Option<usize>,
    /// Base seed of the variations.
    pub seed: u64,
    /// Worker threads (None: one per core).
    pub threads: Option<usize>,
}

impl Default for TuneOptions {
    fn default() -> Self {
        Self { suite_dir: PathBuf::from("scenarios/tuning"), param: TuneParam::H, values: vec![0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0, 4.8], methods: None, runs: None, seed: 1, threads: None }
    }
}

/// One run of the grid, as scored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuneRun {
    /// Parameter value.
    pub value: f64,
    /// Scenario name.
    pub scenario: String,
    /// Method.
    pub method: String,
    /// Run index (seeded variation).
    pub run: usize,
    /// The run failed (diverged or errored): then every other field is its worst.
    pub failed: bool,
    /// The ego collided.
    pub collision: bool,
    /// The ego reached its goal.
    pub reached_goal: bool,
    /// Right-handed violations.
    pub rh: u64,
    /// Left-handed violations.
    pub lh: u64,
    /// Time to goal [s] (runs that reached it).
    pub time_to_goal: Option<f64>,
    /// Comfort-distance shortfall summed over the run's encounters [m]
    /// ([`crate::metrics::comfort`]; 0 for a failed run, which ranks worst already).
    pub comfort_shortfall_m: f64,
    /// Largest heading to port of the path tangent before the CPA in the run's head-on
    /// encounters [deg] ([`crate::metrics::comfort`]).
    pub head_on_port_turn_deg: f64,
}

/// The score of one method at one candidate value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuneScore {
    /// Runs scored.
    pub runs: usize,
    /// Runs with a collision.
    pub collision_runs: usize,
    /// Runs that failed (diverged or errored).
    pub failed_runs: usize,
    /// Runs that did not reach the goal.
    pub goal_missed_runs: usize,
    /// Right-handed violations (sum).
    pub rh_violations: u64,
    /// Left-handed violations (sum).
    pub lh_violations: u64,
    /// RH / (RH + LH) in % (0 without violations).
    pub rh_violation_pct_pooled: f64,
    /// Mean time to goal over the runs that reached it [s] (reported, not ranked).
    pub mean_time_to_goal: Option<f64>,
    /// Comfort-distance shortfall summed over the runs' encounters [m] (ranked in
    /// [`SHORTFALL_UNIT_M`] units).
    pub comfort_shortfall_m: f64,
    /// Largest heading to port of the path tangent before the CPA of a head-on encounter,
    /// over the runs [deg] (reported, not ranked).
    pub head_on_port_turn_deg: f64,
    /// The objective [collisions + failed, goal missed, RH violations, comfort shortfall in
    /// [`SHORTFALL_UNIT_M`] units].
    pub objective: Objective,
}

impl TuneScore {
    /// The score of `runs`.
    pub fn of<'a>(runs: impl IntoIterator<Item = &'a TuneRun>) -> Self {
        let mut s = TuneScore { runs: 0, collision_runs: 0, failed_runs: 0, goal_missed_runs: 0, rh_violations: 0, lh_violations: 0, rh_violation_pct_pooled: 0.0, mean_time_to_goal: None, comfort_shortfall_m: 0.0, head_on_port_turn_deg: 0.0, objective: [0; OBJECTIVE_LEN] };
        let (mut t_sum, mut t_n) = (0.0, 0usize);
        for r in runs {
            s.runs += 1;
            s.failed_runs += r.failed as usize;
            s.collision_runs += (r.collision && !r.failed) as usize;
            s.rh_violations += r.rh;
            s.lh_violations += r.lh;
            s.comfort_shortfall_m += r.comfort_shortfall_m;
            s.head_on_port_turn_deg = s.head_on_port_turn_deg.max(r.head_on_port_turn_deg);
            match r.time_to_goal.filter(|_| r.reached_goal && !r.failed) {
                Some(t) => {
                    t_sum += t;
                    t_n += 1;
                }
                None => s.goal_missed_runs += 1,
            }
        }
        let total = s.rh_violations + s.lh_violations;
        s.rh_violation_pct_pooled = if total > 0 { 100.0 * s.rh_violations as f64 / total as f64 } else { 0.0 };
        s.mean_time_to_goal = (t_n > 0).then(|| t_sum / t_n as f64);
        s.objective = [(s.collision_runs + s.failed_runs) as u64, s.goal_missed_runs as u64, s.rh_violations, shortfall_units(s.comfort_shortfall_m)];
        s
    }
}

/// The scores of one candidate value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TunePoint {
    /// Parameter value.
    pub value: f64,
    /// Per method.
    pub per_method: BTreeMap<String, TuneScore>,
}

/// The tie rule's distance of `value` from the paper's value: |ln(v / paper)| for positive
/// values (a factor counts the same either way), |v - paper| otherwise.
fn distance_from_paper(value: f64, paper: f64) -> f64 {
    if value > 0.0 && paper > 0.0 {
        (value / paper).ln().abs()
    } else {
        (value - paper).abs()
    }
}

/// The procedure's choice among `(value, objective)` candidates listed in order (see the
/// module docs): the smallest objective; among the tied, the paper's value, else the one
/// closest to it, else the first listed. None for no candidates.
pub fn choose(candidates: &[(f64, Objective)], paper: f64) -> Option<f64> {
    let best = candidates.iter().map(|c| c.1).min()?;
    let tied: Vec<f64> = candidates.iter().filter(|c| c.1 == best).map(|c| c.0).collect();
    if tied.contains(&paper) {
        return Some(paper);
    }
    let mut pick = tied[0];
    for v in &tied[1..] {
        if distance_from_paper(*v, paper) < distance_from_paper(pick, paper) {
            pick = *v;
        }
    }
    Some(pick)
}

/// The result of a tuning run (written as JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuneResult {
    /// [`FORMAT`].
    pub format: String,
    /// Suite directory.
    pub suite: String,
    /// FNV-1a (64 bit, hex) of the suite's files (sorted names and bytes): a stale result is
    /// detectable.
    pub suite_fingerprint: String,
    /// Scenarios of the suite.
    pub scenarios: Vec<String>,
    /// Parameter tuned.
    pub param: TuneParam,
    /// Methods run with each value (each tuned on its own runs).
    pub methods: Vec<String>,
    /// Runs per scenario and method.
    pub runs: usize,
    /// Base seed.
    pub seed: u64,
    /// The objective and tie rule.
    pub objective: String,
    /// The candidates, in the order given.
    pub values: Vec<f64>,
    /// The paper's value of the parameter (the tie rule's reference).
    pub paper_value: f64,
    /// One entry per candidate, in the order given.
    pub grid: Vec<TunePoint>,
    /// Per method: the chosen value.
    pub chosen: BTreeMap<String, f64>,
    /// Per method: the planner's default value.
    pub planner_default: BTreeMap<String, f64>,
    /// Whether every method's planner default equals its chosen value.
    pub default_agrees: bool,
    /// Per method: the candidates tied at the best objective (the tie rule picks `chosen` among
    /// them; the tuning suite does not distinguish them). Absent in results written before it
    /// existed (then empty; [`TuneResult::optimal_values`] recomputes it).
    #[serde(default)]
    pub optimal: BTreeMap<String, Vec<f64>>,
    /// Whether every method's planner default is among its `optimal` candidates.
    #[serde(default)]
    pub default_optimal: bool,
    /// Every run of the grid, in the fixed work order (value, scenario, method, run).
    pub records: Vec<TuneRun>,
}

impl TuneResult {
    /// Per method: the candidates of `grid` tied at the best objective.
    pub fn optimal_values(grid: &[TunePoint], methods: &[String]) -> BTreeMap<String, Vec<f64>> {
        methods
            .iter()
            .map(|m| {
                let best = grid.iter().filter_map(|p| p.per_method.get(m)).map(|s| s.objective).min();
                (m.clone(), grid.iter().filter(|p| p.per_method.get(m).map(|s| s.objective) == best).map(|p| p.value).collect())
            })
            .collect()
    }

    /// Recompute the grid and the choices from `records` with the procedure's rules (what a
    /// recorded result must agree with).
    pub fn recompute(&self) -> (Vec<TunePoint>, BTreeMap<String, f64>) {
        let grid: Vec<TunePoint> = self
            .values
            .iter()
            .map(|v| TunePoint {
                value: *v,
                per_method: self.methods.iter().map(|m| (m.clone(), TuneScore::of(self.records.iter().filter(|r| r.value == *v && &r.method == m)))).collect(),
            })
            .collect();
        let chosen = self
            .methods
            .iter()
            .filter_map(|m| {
                let c: Vec<(f64, Objective)> = grid.iter().map(|p| (p.value, p.per_method[m].objective)).collect();
                choose(&c, self.paper_value).map(|v| (m.clone(), v))
            })
            .collect();
        (grid, chosen)
    }
}

impl std::fmt::Display for TuneResult {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "tuning {} on {} ({} scenarios x {} runs, methods {}, each tuned on its own runs):", self.param.name(), self.suite, self.scenarios.len(), self.runs, self.methods.join(", "))?;
        for m in &self.methods {
            writeln!(f, "{m}:")?;
            writeln!(f, "{:>8} {:>6} {:>10} {:>7} {:>11} {:>6} {:>6} {:>9} {:>11} {:>11} {:>13} {:>11}", self.param.name(), "runs", "collisions", "failed", "goal missed", "RH", "LH", "% RH pool", "shortfall m", "(0.1 m units)", "port deg HO", "time goal s")?;
            for p in &self.grid {
                let Some(s) = p.per_method.get(m) else { continue };
                let mut tags = Vec::new();
                if self.chosen.get(m) == Some(&p.value) {
                    tags.push("chosen");
                }
                if self.planner_default.get(m) == Some(&p.value) {
                    tags.push("planner default");
                }
                if p.value == self.paper_value {
                    tags.push("paper");
                }
                writeln!(
                    f,
                    "{:>8} {:>6} {:>10} {:>7} {:>11} {:>6} {:>6} {:>9.1} {:>11.2} {:>13} {:>11.1} {:>11.1}{}",
                    p.value,
                    s.runs,
                    s.collision_runs,
                    s.failed_runs,
                    s.goal_missed_runs,
                    s.rh_violations,
                    s.lh_violations,
                    s.rh_violation_pct_pooled,
                    s.comfort_shortfall_m,
                    s.objective[3],
                    s.head_on_port_turn_deg,
                    s.mean_time_to_goal.unwrap_or(f64::NAN),
                    if tags.is_empty() { String::new() } else { format!("   <- {}", tags.join(", ")) }
                )?;
            }
        }
        writeln!(f, "objective: {}", self.objective)?;
        for m in &self.methods {
            let (c, d) = (self.chosen.get(m).copied().unwrap_or(f64::NAN), self.planner_default.get(m).copied().unwrap_or(f64::NAN));
            let tied = self.optimal.get(m).map(|v| v.contains(&d)).unwrap_or(false);
            let verdict = if c == d {
                " (agrees)"
            } else if tied {
                " (differs from the tie rule's choice but is tied with it: the tuning suite does not distinguish them; say why the tie is broken otherwise)"
            } else {
                " (DIFFERS and is not optimal on the tuning suite: adopt the choice)"
            };
            writeln!(f, "{m}: chosen {} = {c} (tied optimum: {:?}), planner default {d}{verdict}", self.param.name(), self.optimal.get(m).cloned().unwrap_or_default())?;
        }
        write!(f, "planner defaults {} the procedure's choices", if self.default_agrees { "equal" } else if self.default_optimal { "are tied-optimal with" } else { "differ from" })
    }
}

/// FNV-1a (64 bit) of the files of `dir` (sorted names, each name and its bytes).
pub fn suite_fingerprint(dir: &Path) -> Result<String, TuneError> {
    let rerr = |e: std::io::Error| TuneError::InvalidOptions(format!("cannot read {}: {e}", dir.display()));
    let mut names: Vec<PathBuf> = std::fs::read_dir(dir).map_err(rerr)?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect();
    names.sort();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for p in names {
        eat(p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default().as_bytes());
        eat(&[0]);
        eat(&std::fs::read(&p).map_err(rerr)?);
        eat(&[0]);
    }
    Ok(format!("{h:016x}"))
}

/// The metrics a tuning run is scored with: the standard ones and the seamanship figures
/// ([`ComfortShortfall`]).
fn tuning_metrics() -> Result<MetricSet, TuneError> {
    let mut set = crate::metrics::try_standard_metrics().map_err(|e| TuneError::InvalidOptions(e.to_string()))?;
    set.push(ComfortShortfall).map_err(|e| TuneError::InvalidOptions(e.to_string()))?;
    Ok(set)
}

/// Score one run (`scenario` / `method` / `run` at `value`).
fn score_run(s: &Scenario, method: &str, run: usize, value: f64, seed: u64, registry: &MethodRegistry, zones: &NormZones, metric_set: &crate::metrics::MetricSet) -> TuneRun {
    let agent = eval::run_one_with(s, method, run, seed, registry, zones, ComputeModel::default(), metric_set)
        .ok()
        .filter(|(rec, _)| rec.divergence.is_none())
        .and_then(|(_, agents)| agents.into_iter().find(|a| a.vessel == 0));
    let mut out = TuneRun { value, scenario: s.name().to_string(), method: method.to_string(), run, failed: true, collision: false, reached_goal: false, rh: 0, lh: 0, time_to_goal: None, comfort_shortfall_m: 0.0, head_on_port_turn_deg: 0.0 };
    if let Some(a) = agent {
        let count = |k: &str| a.values.get(k).and_then(|v| v.as_u64()).unwrap_or(0);
        out.failed = false;
        out.collision = a.flag("collision");
        out.reached_goal = a.flag("reached_goal");
        out.rh = count("rh_violations");
        out.lh = count("lh_violations");
        out.time_to_goal = a.number("time_to_goal").filter(|_| out.reached_goal);
        let sea = a.values.get(COMFORT_SHORTFALL_KEY);
        let real = |k: &str| sea.and_then(|v| v[k].as_f64()).unwrap_or(0.0);
        out.comfort_shortfall_m = real("comfort_shortfall_m");
        out.head_on_port_turn_deg = real("head_on_port_turn_deg");
    }
    out
}

/// Re-run one recorded run of a tuning result on `suite_dir` (a spot check that a recorded
/// result is what the procedure gives today).
pub fn rerun(suite_dir: &Path, param: TuneParam, record: &TuneRun, seed: u64) -> Result<TuneRun, TuneError> {
    let scenarios = scenario::load_suite(suite_dir)?;
    let s = scenarios.iter().find(|s| s.name() == record.scenario).ok_or_else(|| TuneError::InvalidOptions(format!("no scenario {} in {}", record.scenario, suite_dir.display())))?;
    let registry = variant_registry(param, record.value);
    registry.get(&record.method)?;
    Ok(score_run(s, &record.method, record.run, record.value, seed, &registry, &NormZones::default(), &tuning_metrics()?))
}

/// Run the tuning procedure (see the module docs).
pub fn tune(opts: &TuneOptions) -> Result<TuneResult, TuneError> {
    let manifest = SuiteManifest::for_suite(&opts.suite_dir)?;
    if manifest.role != SuiteRole::Tuning {
        return Err(TuneError::NotATuningSuite { suite: opts.suite_dir.display().to_string() });
    }
    if opts.values.is_empty() {
        return Err(TuneError::InvalidOptions("at least one value is needed".into()));
    }
    for (i, v) in opts.values.iter().enumerate() {
        if !v.is_finite() || opts.values[..i].contains(v) {
            return Err(TuneError::InvalidOptions(format!("values must be finite and listed once (got {v})")));
        }
    }
    let methods = opts.methods.clone().or_else(|| manifest.methods.clone()).unwrap_or_else(|| vec![Method::RaMpcc.name().to_string(), Method::Lmpcc.name().to_string()]);
    let runs = opts.runs.or(manifest.runs).unwrap_or(2);
    if runs == 0 || methods.is_empty() {
        return Err(TuneError::InvalidOptions("at least one run and one method are needed".into()));
    }
    let mpc: Vec<Method> = methods
        .iter()
        .map(|m| mpc_method(m).ok_or_else(|| TuneError::InvalidOptions(format!("`{m}` is not a tunable MPC method (ra-mpcc, lmpcc)"))))
        .collect::<Result<_, _>>()?;
    let scenarios = scenario::load_suite(&opts.suite_dir)?;
    let registries: Vec<MethodRegistry> = opts.values.iter().map(|v| variant_registry(opts.param, *v)).collect();
    // The work in a fixed order; the results are collected in that order.
    let mut work: Vec<(usize, usize, &str, usize)> = Vec::new();
    for vi in 0..opts.values.len() {
        for si in 0..scenarios.len() {
            for m in &methods {
                for r in 0..runs {
                    work.push((vi, si, m.as_str(), r));
                }
            }
        }
    }
    let zones = NormZones::default();
    let metric_set = tuning_metrics()?;
    let run = |&(vi, si, m, r): &(usize, usize, &str, usize)| score_run(&scenarios[si], m, r, opts.values[vi], opts.seed, &registries[vi], &zones, &metric_set);
    let records: Vec<TuneRun> = match opts.threads {
        Some(n) => rayon::ThreadPoolBuilder::new().num_threads(n).build().map_err(|e| TuneError::InvalidOptions(e.to_string()))?.install(|| work.par_iter().map(run).collect()),
        None => work.par_iter().map(run).collect(),
    };
    let planner_default: BTreeMap<String, f64> = mpc.iter().map(|m| (m.name().to_string(), opts.param.planner_default(*m))).collect();
    let mut result = TuneResult {
        format: FORMAT.into(),
        suite: opts.suite_dir.display().to_string(),
        suite_fingerprint: suite_fingerprint(&opts.suite_dir)?,
        scenarios: scenarios.iter().map(|s| s.name().to_string()).collect(),
        param: opts.param,
        methods,
        runs,
        seed: opts.seed,
        objective: OBJECTIVE.into(),
        values: opts.values.clone(),
        paper_value: opts.param.paper_value(),
        grid: vec![],
        chosen: BTreeMap::new(),
        planner_default,
        default_agrees: false,
        optimal: BTreeMap::new(),
        default_optimal: false,
        records,
    };
    let (grid, chosen) = result.recompute();
    result.default_agrees = result.methods.iter().all(|m| chosen.get(m) == result.planner_default.get(m));
    result.optimal = TuneResult::optimal_values(&grid, &result.methods);
    result.default_optimal = result.methods.iter().all(|m| result.optimal[m].iter().any(|v| Some(v) == result.planner_default.get(m)));
    result.grid = grid;
    result.chosen = chosen;
    Ok(result)
}

/// Read a result written by [`write_result`].
pub fn read_result(path: &Path) -> Result<TuneResult, TuneError> {
    let text = std::fs::read_to_string(path).map_err(|e| TuneError::InvalidOptions(format!("cannot read {}: {e}", path.display())))?;
    serde_json::from_str(&text).map_err(|e| TuneError::InvalidOptions(format!("{}: {e}", path.display())))
}

/// Write a result as pretty JSON.
pub fn write_result(result: &TuneResult, path: &Path) -> Result<(), TuneError> {
    let werr = |e: &dyn std::fmt::Display| TuneError::Write { path: path.display().to_string(), message: e.to_string() };
    if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(|e| werr(&e))?;
    }
    let text = serde_json::to_string_pretty(result).map_err(|e| werr(&e))?;
    std::fs::write(path, text + "\n").map_err(|e| werr(&e))
}

/// The committed result file of the h tuning, relative to the suites root (`scenarios/`).
pub const COMMITTED_H_RESULT: &str = "tuning_h.json";

/// What was tuned, on what, and how: the tuning statement of an evaluation's report
/// (`report.md` section "Tuning", `metrics.json` key `tuning`), read from the committed tuning
/// result ([`COMMITTED_H_RESULT`] under the suites root) and today's planner defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuningStatement {
    /// The result file read (`<suites root>/tuning_h.json`).
    pub result_file: String,
    /// The suites with `role = "tuning"` under the suites root (never evaluated by `evaluate`).
    pub tuning_suites: Vec<String>,
    /// The parameter tuned (`h`).
    pub param: String,
    /// Today's planner default of the parameter per MPC method (the value this evaluation ran).
    pub in_use: BTreeMap<String, f64>,
    /// The paper's value.
    pub paper_value: f64,
    /// From the result file, when it could be read.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recorded: Option<RecordedTuning>,
    /// Why the result file could not be read (missing, malformed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub problem: Option<String>,
}

/// The part of a [`TuneResult`] a tuning statement reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordedTuning {
    /// The tuning suite.
    pub suite: String,
    /// Its scenarios.
    pub scenarios: usize,
    /// Runs per scenario and method.
    pub runs: usize,
    /// Base seed.
    pub seed: u64,
    /// Candidate values.
    pub values: Vec<f64>,
    /// The objective and tie rule.
    pub objective: String,
    /// The choice per method.
    pub chosen: BTreeMap<String, f64>,
    /// The tied optima per method.
    pub optimal: BTreeMap<String, Vec<f64>>,
    /// Whether the suite's files still have the recorded fingerprint (false: the result is
    /// stale, the suite changed since).
    pub fingerprint_matches: bool,
}

impl TuningStatement {
    /// The statement for the suites under `suites_root`. Never fails: a missing or unreadable
    /// result is stated in [`TuningStatement::problem`].
    pub fn read(suites_root: &Path) -> Self {
        let file = suites_root.join(COMMITTED_H_RESULT);
        let tuning_suites = scenario::discover_suites(suites_root)
            .map(|v| v.into_iter().filter(|e| e.manifest.role == SuiteRole::Tuning).map(|e| e.dir.display().to_string()).collect())
            .unwrap_or_default();
        let in_use = [Method::RaMpcc, Method::Lmpcc].into_iter().map(|m| (m.name().to_string(), TuneParam::H.planner_default(m))).collect();
        let mut out = Self { result_file: file.display().to_string(), tuning_suites, param: TuneParam::H.name().into(), in_use, paper_value: RegulationParams::default().h, recorded: None, problem: None };
        if !file.is_file() {
            out.problem = Some(format!("no committed tuning result at {}", file.display()));
            return out;
        }
        match read_result(&file) {
            Ok(r) => {
                let suite_dir = suites_root.join(Path::new(&r.suite).file_name().unwrap_or_default());
                let fingerprint_matches = suite_fingerprint(&suite_dir).is_ok_and(|f| f == r.suite_fingerprint);
                out.param = r.param.name().into();
                out.paper_value = r.paper_value;
                out.recorded = Some(RecordedTuning { suite: r.suite, scenarios: r.scenarios.len(), runs: r.runs, seed: r.seed, values: r.values, objective: r.objective, chosen: r.chosen, optimal: r.optimal, fingerprint_matches });
            }
            Err(e) => out.problem = Some(e.to_string()),
        }
        out
    }

    /// The `report.md` section.
    pub fn render(&self) -> String {
        let mut s = String::from("## Tuning\n\n");
        let fmt_v = |v: &[f64], sep: &str| v.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join(sep);
        s.push_str(&format!(
            "Tuned planner parameters: one, the J_HO lateral spread `{}` (per MPC method, each on its own runs). Tuning suites (role \"tuning\", never evaluated by `evaluate`, so no suite of this report was used for tuning): {}.\n\n",
            self.param,
            if self.tuning_suites.is_empty() { "none found".to_string() } else { self.tuning_suites.iter().map(|d| format!("`{d}`")).collect::<Vec<_>>().join(", ") }
        ));
        match &self.recorded {
            Some(r) => {
                s.push_str(&format!(
                    "Procedure: `ra-mpcc tune --suite {} --param {} --values {} --out {}` ({} scenarios x {} runs, seed {}, K = 1, deterministic budgets). Objective: {}.\n\n",
                    r.suite,
                    self.param,
                    fmt_v(&r.values, ","),
                    self.result_file,
                    r.scenarios,
                    r.runs,
                    r.seed,
                    r.objective
                ));
                if !r.fingerprint_matches {
                    s.push_str(&format!("**Warning: the tuning suite's files changed since `{}` was written: the recorded choice is stale; re-run the procedure.**\n\n", self.result_file));
                }
                s.push_str("| method | procedure's choice | tied optima | value in this evaluation | paper's value |\n|---|---:|---:|---:|---:|\n");
                for (m, v) in &self.in_use {
                    let chosen = r.chosen.get(m).map_or("-".to_string(), |c| format!("{c}"));
                    let optimal = r.optimal.get(m).map_or("-".to_string(), |o| fmt_v(o, ", "));
                    let flag = if r.chosen.get(m) == Some(v) { String::new() } else { " (not the choice)".to_string() };
                    s.push_str(&format!("| {m} | {chosen} | {optimal} | {v}{flag} | {} |\n", self.paper_value));
                }
                s.push('\n');
            }
            None => s.push_str(&format!("No tuning result could be read: {}.\n\n", self.problem.as_deref().unwrap_or("unknown"))),
        }
        s.push_str("Table I with the paper's value: the `paper_h` ablation rows. Every other planner parameter is the paper's or an engineering / literature value, none chosen by a search on a test suite (`scenarios/README.md`, \"The other planner parameters\").\n\n");
        s
    }
}
