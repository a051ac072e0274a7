//! What a default `evaluate` runs: the evaluation plan. The CLI no longer chooses suites; it
//! hands a [`PlanRequest`] (its options) to [`EvalPlan::build`], which lists:
//! 1. the **top-level suite** (`scenarios/paper`): every method of the comparison at every K of
//!    `--cpu-slowdown`; its results are the top level of the results folder (`methods`,
//!    `by_slowdown`, ... of `metrics.json`);
//! 2. every **test suite**: each directory under the suites root (`scenarios/`) with a
//!    `suite.toml` whose `role` is `"test"`, in name order, into `<name>/`; `metrics.json` has
//!    its summaries under `suites` -> name, in the same layout as the top level. Its
//!    `methods` (default: the command line's), `runs` (default: `--runs`) and `stress` (true:
//!    every K; false: the first K only, K = 1 by default) come from its `suite.toml`;
//! 3. the **ablations** of the top-level suite: the [`crate::methods::ABLATIONS`] variants on
//!    the top-level suite at the first K only, into `ablation/`; `metrics.json` has them under
//!    `ablation` -> group (`paper_h`, `no_row`) -> method. An ablation variant listed in a
//!    test suite's `methods` is evaluated there like any method and reported under that
//!    suite's `ablation`.
//!
//! Explicit `--methods` and `--runs` override every suite's `suite.toml` (a quick look at one
//! method); suites with `role = "tuning"` are never evaluated by default.
//!
//! The plan is data: every entry is an [`EvalOptions`] with its output sub-folder, so that
//! sharding ([`super::shard::plan_suites`]) balances the whole plan and [`super::run_plan`]
//! writes all of it into one results folder that appears atomically.

use std::path::{Path, PathBuf};

use super::{EvalError, EvalOptions};
use crate::scenario::{discover_suites, SuiteManifest, SuiteRole, SUITE_MANIFEST};

/// Sub-folder (and `metrics.json` section) of the top-level suite's ablation runs.
pub const ABLATION_DIR: &str = "ablation";

/// The `suite.toml` of a suite directory (parsed by [`SuiteManifest`]), or None when it has none.
pub fn read_manifest(dir: &Path) -> Result<Option<SuiteManifest>, EvalError> {
    let path = dir.join(SUITE_MANIFEST);
    Ok(if path.is_file() { Some(SuiteManifest::load(&path)?) } else { None })
}

/// What an entry of the plan is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SuiteKind {
    /// The top-level suite.
    Top,
    /// A test suite (`suites` -> name).
    Test,
    /// The ablation variants on the top-level suite (`ablation`).
    Ablation,
}

/// One entry of the plan.
#[derive(Clone)]
pub struct PlannedSuite {
    /// Suite name (the directory name; `ablation` for the ablation runs).
    pub name: String,
    /// Output sub-folder of the results folder ("" for the top-level suite).
    pub subdir: String,
    /// What it is.
    pub kind: SuiteKind,
    /// Its `suite.toml` description (empty without one).
    pub description: String,
    /// The evaluation of this entry (`out_dir` and `force` are not used: see [`super::run_plan`]).
    pub options: EvalOptions,
}

/// The command line's choices (see the module docs).
#[derive(Clone)]
pub struct PlanRequest {
    /// The top-level suite directory.
    pub top_suite: PathBuf,
    /// Where test suites are discovered (None: the top-level suite only).
    pub suites_root: Option<PathBuf>,
    /// Run the ablation variants on the top-level suite.
    pub ablations: bool,
    /// Methods given explicitly (override every `suite.toml`); None: the defaults.
    pub methods: Option<Vec<String>>,
    /// Runs given explicitly (override every `suite.toml`); None: the defaults.
    pub runs: Option<usize>,
    /// Everything else (seed, K values, plots, threads, compute, metrics, ...); its `methods`
    /// and `runs` are the defaults used where neither the command line nor a `suite.toml` says.
    pub base: EvalOptions,
}

/// The evaluation plan: the top-level suite first.
#[derive(Clone)]
pub struct EvalPlan {
    /// The entries, in run and report order.
    pub suites: Vec<PlannedSuite>,
    /// The tuning statement of the top-level report (None without a suites root).
    pub tuning: Option<crate::tuning::TuningStatement>,
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

impl EvalPlan {
    /// The plan of a request (module docs). Fails on a `suite.toml` that does not parse, a
    /// suite name that collides with [`ABLATION_DIR`], and invalid options.
    pub fn build(req: &PlanRequest) -> Result<Self, EvalError> {
        let first_k = req.base.slowdowns().first().copied().unwrap_or(1.0);
        let entry = |dir: &Path, manifest: Option<&SuiteManifest>, top: bool| -> EvalOptions {
            let methods = req.methods.clone().or_else(|| manifest.and_then(|m| m.methods.clone())).unwrap_or_else(|| req.base.methods.clone());
            let runs = req.runs.or(manifest.and_then(|m| m.runs)).unwrap_or(req.base.runs);
            // The top-level suite is a stress suite unless its suite.toml says otherwise.
            let stress = manifest.map_or(top, |m| m.stress);
            let cpu_slowdowns = if stress { req.base.slowdowns() } else { vec![first_k] };
            EvalOptions { suite_dir: dir.to_path_buf(), methods, runs, cpu_slowdowns, shard: None, ..req.base.clone() }
        };
        let top_manifest = read_manifest(&req.top_suite)?;
        let top_name = req.top_suite.file_name().map_or_else(|| req.top_suite.display().to_string(), |n| n.to_string_lossy().to_string());
        let top = entry(&req.top_suite, top_manifest.as_ref(), true);
        let mut suites = vec![PlannedSuite { name: top_name, subdir: String::new(), kind: SuiteKind::Top, description: top_manifest.as_ref().map_or(String::new(), |m| m.description.clone()), options: top.clone() }];
        if let Some(root) = &req.suites_root {
            for e in discover_suites(root)? {
                if e.manifest.role != SuiteRole::Test || same_dir(&e.dir, &req.top_suite) {
                    continue;
                }
                if e.name == ABLATION_DIR {
                    return Err(EvalError::InvalidOptions(format!("{}: a suite cannot be named `{ABLATION_DIR}` (the results folder's ablation section)", e.dir.display())));
                }
                let options = entry(&e.dir, Some(&e.manifest), false);
                suites.push(PlannedSuite { subdir: e.name.clone(), name: e.name, kind: SuiteKind::Test, description: e.manifest.description.clone(), options });
            }
        }
        if req.ablations {
            let methods: Vec<String> = crate::methods::default_ablation_methods().into_iter().filter(|m| !top.methods.contains(m)).collect();
            if !methods.is_empty() {
                let options = EvalOptions { methods, cpu_slowdowns: vec![first_k], ..top.clone() };
                let description = "the ablation variants of the MPC planners on the top-level suite (first K only)".to_string();
                suites.push(PlannedSuite { name: ABLATION_DIR.into(), subdir: ABLATION_DIR.into(), kind: SuiteKind::Ablation, description, options });
            }
        }
        for s in &mut suites {
            s.options.description = s.description.clone();
            s.options.validate()?;
        }
        let tuning = req.suites_root.as_deref().map(crate::tuning::TuningStatement::read);
        Ok(Self { suites, tuning })
    }

    /// Make this plan shard `spec` of a sharded evaluation: the whole plan is balanced in one
    /// pass ([`super::shard::plan_suites`]) and every entry gets its assignment.
    pub fn shard(&mut self, spec: super::shard::ShardSpec, cost_model: &super::shard::CostModel) -> Result<(), EvalError> {
        let assignments = super::shard::plan_suites(&self.options(), spec, cost_model)?;
        for (e, a) in self.suites.iter_mut().zip(assignments) {
            e.options.shard = Some(a);
        }
        Ok(())
    }

    /// The options of every entry, in order (for [`super::shard::plan_suites`]).
    pub fn options(&self) -> Vec<&EvalOptions> {
        self.suites.iter().map(|s| &s.options).collect()
    }
}
