//! The planners the evaluation compares, by name: `ra-mpcc`, `lmpcc`, `bfs-nmpc`.

use canal_planner::bfs_nmpc::{BfsNmpc, METHOD_NAME as BFS_NMPC};
use crate::eval::MethodRegistry;
use canal_planner::mpcc::{Method, PlannerController};
use crate::simulator::{Controller, FactoryError, ScenarioContext};

/// Builds an RA-MPCC or LMPCC planner for one vessel of a scenario.
pub fn planner_factory(method: Method) -> impl Fn(&ScenarioContext) -> Result<Box<dyn Controller>, FactoryError> + Send + Sync + 'static {
    move |ctx| {
        PlannerController::from_context(ctx, method)
            .map(|p| Box::new(p) as Box<dyn Controller>)
            .map_err(|e| FactoryError { method: method.name().to_string(), message: e.to_string() })
    }
}

/// Registry with every method of the paper's comparison.
pub fn registry() -> MethodRegistry {
    let mut r = MethodRegistry::new();
    r.register(Method::RaMpcc.name(), planner_factory(Method::RaMpcc));
    r.register(Method::Lmpcc.name(), planner_factory(Method::Lmpcc));
    r.register(BFS_NMPC, bfs_nmpc_factory);
    r
}

/// Builds the BFS + NMPC baseline for one vessel of a scenario.
pub fn bfs_nmpc_factory(ctx: &ScenarioContext) -> Result<Box<dyn Controller>, FactoryError> {
    BfsNmpc::new(ctx)
        .map(|c| Box::new(c) as Box<dyn Controller>)
        .map_err(|e| FactoryError { method: BFS_NMPC.into(), message: e.to_string() })
}
