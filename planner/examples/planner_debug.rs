use std::sync::Arc;
use canal_planner::map::OccupancyGrid;
use canal_planner::mpcc::{Method, Planner, PlannerSettings};
use canal_planner::vessel::{self, Input, State};
use canal_planner::world::{ObservedVessel, VesselKind};
fn main() {
    let hw = 6.0; let res = 0.2;
    let map = Arc::new(OccupancyGrid::from_fn((140.0/res) as usize, ((2.0*hw+4.0)/res) as usize, res, [-20.0, -hw-2.0, 0.0], |_, y| y.abs() > hw).unwrap());
    let mut st = PlannerSettings::for_method(Method::RaMpcc); if std::env::var("GN").is_ok() { st.sqp.hessian = mpc_runtime::HessianMode::GaussNewton; } if std::env::var("FS").is_ok() { st.sqp.globalization = mpc_runtime::sqp::Globalization::FullStep; } if let Ok(r) = std::env::var("REG") { st.sqp.regularization = match r.as_str() { "project" => mpc_runtime::qp::Regularization::Project, "lev" => mpc_runtime::qp::Regularization::Levenberg, _ => mpc_runtime::qp::Regularization::Mirror }; if let Ok(e) = std::env::var("EPS") { st.sqp.reg_eps = e.parse().unwrap(); } } let mut planner = Planner::new(&[[0.0,0.0],[50.0,0.0],[100.0,0.0]], map, st).unwrap();
    let mut z = State::from_row_slice(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    for i in 0..150 {
        let t = i as f64 * 0.2;
        let o = ObservedVessel { id: 1, x: 45.0 - t, y: 0.0, heading: std::f64::consts::PI, vx: -1.0, vy: 0.0, length: 4.0, width: 1.6, kind: VesselKind::Motorboat };
        let plan = planner.plan(&z, &[o]);
        let r = &plan.report;
        if i % 5 == 0 || !matches!(plan.status, canal_planner::mpcc::PlanStatus::Ok) {
            println!("t={t:.1} z=({:.2},{:.2},{:.2},u={:.2}) st={:?} it={} qp={} res=({:.1e},{:.1e},{:.1e},{:.1e}) ms={:.1} cmd={:.2?} viol={:?}", z[0], z[1], z[2], z[3], plan.status, r.iterations, r.qp_iterations, r.res_stat, r.res_eq, r.res_ineq, r.res_comp, plan.plan_ms, plan.command, r.violations().next());
        }
        let f = Input::from_row_slice(&plan.command);
        for _ in 0..4 { z = vessel::rk4_step(&z, &f, 0.05); }
    }
}
