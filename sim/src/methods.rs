//! The planners the evaluation compares, by name: `ra-mpcc`, `lmpcc`, `bfs-nmpc`, and the
//! ablation variants of the MPC planners ([`ABLATIONS`]): the same planner code with one
//! setting of [`PlannerSettings`] changed.

use canal_planner::bfs_nmpc::{BfsNmpc, METHOD_NAME as BFS_NMPC};
use canal_planner::mpcc::{Method, PlannerController, PlannerSettings, Seamanship};
use canal_planner::regulation::RegulationParams;

use crate::eval::MethodRegistry;
use crate::simulator::{Controller, FactoryError, ScenarioContext};

/// Builds an RA-MPCC or LMPCC planner for one vessel of a scenario.
pub fn planner_factory(method: Method) -> impl Fn(&ScenarioContext) -> Result<Box<dyn Controller>, FactoryError> + Send + Sync + 'static {
    settings_factory(method.name(), PlannerSettings::for_method(method))
}

/// Builds an RA-MPCC / LMPCC planner with these settings (the scenario still sets the
/// reference speed, period, thrust limit and compute model), reporting errors as `name`.
pub fn settings_factory(name: &str, settings: PlannerSettings) -> impl Fn(&ScenarioContext) -> Result<Box<dyn Controller>, FactoryError> + Send + Sync + 'static {
    let name = name.to_string();
    move |ctx| {
        PlannerController::with_settings(ctx, settings.clone())
            .map(|p| Box::new(p) as Box<dyn Controller>)
            .map_err(|e| FactoryError { method: name.clone(), message: e.to_string() })
    }
}

/// The spread factor h of the paper (and of `canal-bench-v1`), used by the `*-paper-h` variants.
pub const PAPER_H: f64 = 4.8;

/// One ablation: a registered variant of a planner with one setting changed.
#[derive(Debug, Clone, Copy)]
pub struct Ablation {
    /// Method name in the registry.
    pub name: &'static str,
    /// The method it varies.
    pub base: Method,
    /// `metrics.json` group (`ablation` -> group -> method).
    pub group: &'static str,
    /// What changes (one line for the report).
    pub change: &'static str,
    /// The settings: the base method's defaults with the change.
    pub settings: fn() -> PlannerSettings,
}

fn paper_h(method: Method) -> PlannerSettings {
    let s = PlannerSettings::for_method(method);
    PlannerSettings { regulation: RegulationParams { h: PAPER_H, ..s.regulation }, ..s }
}

/// The ablation variants. `paper_h`: the paper's lateral spread h = 4.8 instead of the tuned
/// `planner_spread_h` (issue 13.6, 15.3; RA-MPCC 1.25, LMPCC 1), for both MPC methods; `no_row`: RA-MPCC without the
/// right-of-way rule (Q_RoW = 0 and the seamanship give-way decisions off, issue 15.2).
pub const ABLATIONS: [Ablation; 3] = [
    Ablation { name: "ra-mpcc-paper-h", base: Method::RaMpcc, group: "paper_h", change: "RA-MPCC with the paper's h = 4.8", settings: || paper_h(Method::RaMpcc) },
    Ablation { name: "lmpcc-paper-h", base: Method::Lmpcc, group: "paper_h", change: "LMPCC with the paper's h = 4.8", settings: || paper_h(Method::Lmpcc) },
    Ablation {
        name: "ra-mpcc-no-row",
        base: Method::RaMpcc,
        group: "no_row",
        change: "RA-MPCC without the right-of-way rule: no J_RoW (Q_RoW = 0), no give-way lane offset, speed or port-heading penalty",
        settings: || {
            let s = PlannerSettings::for_method(Method::RaMpcc);
            // The rule acts through J_RoW and through the give-way decisions of the
            // seamanship terms (the lane offset to starboard, slowing for a priority vessel
            // from port, no heading to port while giving way): switching J_RoW off alone leaves
            // the decisions giving way, so the ablation would not show what the rule changes.
            let seamanship = Seamanship { give_way_offset: 0.0, give_way_speed: false, q_port: 0.0, ..s.seamanship };
            PlannerSettings { regulation: RegulationParams { q_row: 0.0, ..s.regulation }, seamanship, ..s }
        },
    },
];

/// The ablation of a method name, if it is one.
pub fn ablation(name: &str) -> Option<&'static Ablation> {
    ABLATIONS.iter().find(|a| a.name == name)
}

/// Names of the ablation variants run on the top-level (paper) suite by default.
pub fn default_ablation_methods() -> Vec<String> {
    ABLATIONS.iter().map(|a| a.name.to_string()).collect()
}

/// Registry with every method of the paper's comparison and the ablation variants.
pub fn registry() -> MethodRegistry {
    let mut r = MethodRegistry::new();
    r.register(Method::RaMpcc.name(), planner_factory(Method::RaMpcc));
    r.register(Method::Lmpcc.name(), planner_factory(Method::Lmpcc));
    r.register(BFS_NMPC, bfs_nmpc_factory);
    for a in &ABLATIONS {
        r.register(a.name, settings_factory(a.name, (a.settings)()));
    }
    r
}

/// Builds the BFS + NMPC baseline for one vessel of a scenario.
pub fn bfs_nmpc_factory(ctx: &ScenarioContext) -> Result<Box<dyn Controller>, FactoryError> {
    BfsNmpc::new(ctx)
        .map(|c| Box::new(c) as Box<dyn Controller>)
        .map_err(|e| FactoryError { method: BFS_NMPC.into(), message: e.to_string() })
}
