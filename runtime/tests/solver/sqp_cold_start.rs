//! Cold starts on a nonconvex problem: the cart-pole swing-up from hanging down with u = 0,
//! exact Hessian. The reference is IPOPT's local minimum of the same discretised problem
//! (`runtime/tests/cartpole_ipopt.py`).

use crate::common;

use common::cartpole::{self as cp, CartPole, HyperDual, Scalar};
use mpc_runtime::sqp::{Globalization, SocSettings, SqpReport, SqpSettings, SqpSolver, SqpStatus, WorkBudget};
use mpc_runtime::{HessianMode, OcpKernels};

fn cold(settings: SqpSettings) -> (SqpReport, SqpSolver<CartPole>) {
    let mut solver = SqpSolver::new(CartPole, SqpSettings { warm_start: false, ..settings }).unwrap();
    let rep = *solver.solve(&cp::problem()).unwrap();
    (rep, solver)
}

fn print_log(label: &str, rep: &SqpReport, solver: &SqpSolver<CartPole>) {
    println!("{label}: {:?} after {} iterations, objective {:.10}, trials {}", rep.status, rep.iterations, rep.objective, rep.line_search_trials);
    let steps: Vec<String> = solver.iteration_log().iter().map(|r| format!("{:.3}", r.step)).collect();
    println!("  steps {}", steps.join(" "));
}

#[test]
fn cartpole_derivatives_match_finite_differences() {
    let mut k = CartPole;
    let (x, u) = ([0.3, 2.0, -0.7, 1.9], [3.5]);
    let lam = [0.4, -1.3, 0.8, 2.1];
    let (nz, h) = (cp::NX + cp::NU, 1e-6);
    let mut xn = [0.0; cp::NX];
    let (mut a, mut b) = ([0.0; cp::NX * cp::NX], [0.0; cp::NX * cp::NU]);
    k.dynamics(&x, &u, &[], &mut xn, Some((&mut a, &mut b))).unwrap();
    assert_eq!(xn, cp::rk4(x, u[0]));
    let z0 = [x[0], x[1], x[2], x[3], u[0]];
    let f_at = |z: [f64; 5]| cp::rk4([z[0], z[1], z[2], z[3]], z[4]);
    // Jacobian against central differences
    for j in 0..nz {
        let (mut zp, mut zm) = (z0, z0);
        zp[j] += h;
        zm[j] -= h;
        let (fp, fm) = (f_at(zp), f_at(zm));
        for i in 0..cp::NX {
            let fd = (fp[i] - fm[i]) / (2.0 * h);
            let an = if j < cp::NX { a[i + j * cp::NX] } else { b[i + (j - cp::NX) * cp::NX] };
            assert!((fd - an).abs() <= 1e-7 * (1.0 + an.abs()), "dF{i}/dz{j}: {an} vs {fd}");
        }
    }
    // Hessian of sigma l + lam^T F against central differences of its gradient
    let sigma = 0.7;
    let mut hess = [0.0; 25];
    k.stage_hessian(HessianMode::Exact, &x, &u, &[], sigma, &lam, &[], &mut hess).unwrap();
    let grad = |z: [f64; 5]| -> [f64; 5] {
        let mut kk = CartPole;
        let (mut xn, mut a, mut b, mut g) = ([0.0; 4], [0.0; 16], [0.0; 4], [0.0; 5]);
        kk.dynamics(&z[..4], &z[4..], &[], &mut xn, Some((&mut a, &mut b))).unwrap();
        kk.stage_cost(&z[..4], &z[4..], &[], Some(&mut g)).unwrap();
        core::array::from_fn(|j| sigma * g[j] + (0..4).map(|i| lam[i] * if j < 4 { a[i + j * 4] } else { b[i] }).sum::<f64>())
    };
    for j in 0..nz {
        let (mut zp, mut zm) = (z0, z0);
        zp[j] += h;
        zm[j] -= h;
        let (gp, gm) = (grad(zp), grad(zm));
        for i in 0..nz {
            let fd = (gp[i] - gm[i]) / (2.0 * h);
            let an = hess[i + j * nz];
            assert!((fd - an).abs() <= 1e-6 * (1.0 + an.abs()), "H[{i},{j}]: {an} vs {fd}");
        }
    }
    // the cost gradient against central differences
    let mut g = [0.0; 5];
    k.stage_cost(&x, &u, &[], Some(&mut g)).unwrap();
    for j in 0..nz {
        let (mut zp, mut zm) = (z0, z0);
        zp[j] += h;
        zm[j] -= h;
        let fd = (k.stage_cost(&zp[..4], &zp[4..], &[], None).unwrap() - k.stage_cost(&zm[..4], &zm[4..], &[], None).unwrap()) / (2.0 * h);
        assert!((fd - g[j]).abs() <= 1e-7, "dl/dz{j}");
    }
    // hyper-dual arithmetic: d^2 (sin(z) / z) / dz^2 at z = 1.3
    let z = HyperDual { a: 1.3, b: 1.0, c: 1.0, d: 0.0 };
    let f = z.sin() / z;
    let exact = -(1.3f64).sin() / 1.3 - 2.0 * (1.3f64).cos() / 1.69 + 2.0 * (1.3f64).sin() / (1.3f64).powi(3);
    assert!((f.d - exact).abs() < 1e-14);
}

/// IPOPT on the same discretised problem from the same guess (`cartpole_ipopt.py`, tol 1e-8):
/// 60 iterations, this objective.
const IPOPT_OBJECTIVE: f64 = 86.9580010726;
const IPOPT_ITERATIONS: usize = 60;
/// Agreement with IPOPT's local minimum (both solvers stop at tolerances ~1e-6 to 1e-8).
const OBJECTIVE_RTOL: f64 = 1e-7;

/// The settings before the second-order corrections (the defaults, with globalisation `g`).
fn without_corrections(g: Globalization) -> SqpSettings {
    SqpSettings { globalization: g, ..Default::default() }
}

/// The same with corrections.
fn with_corrections(g: Globalization) -> SqpSettings {
    SqpSettings { globalization: g, soc: SocSettings::enabled(), ..Default::default() }
}

fn assert_ipopt_minimum(rep: &SqpReport, what: &str) {
    assert_eq!(rep.status, SqpStatus::Converged, "{what}: {rep:?}");
    let rel = (rep.objective - IPOPT_OBJECTIVE).abs() / IPOPT_OBJECTIVE;
    assert!(rel < OBJECTIVE_RTOL, "{what}: objective {} is not IPOPT's {IPOPT_OBJECTIVE} (rel {rel:.1e})", rep.objective);
}

#[test]
fn swing_up_from_hanging_down_reaches_ipopts_minimum_in_fewer_iterations() {
    // measured (deterministic): merit 61 -> 44 iterations, filter 31 -> 24; IPOPT 60
    let cases = [(Globalization::MeritLineSearch, 61, 46), (Globalization::Filter, 31, 26)];
    for (g, before_measured, bound) in cases {
        let (before, _) = cold(without_corrections(g));
        assert_ipopt_minimum(&before, "without corrections");
        assert_eq!(before.iterations, before_measured, "{g:?} without corrections");
        assert_eq!(before.corrections, 0, "corrections are off by default");
        let (after, solver) = cold(with_corrections(g));
        print_log(&format!("{g:?}"), &after, &solver);
        assert_ipopt_minimum(&after, "with corrections");
        assert!(after.iterations <= bound, "{g:?}: {} iterations (bound {bound})", after.iterations);
        assert!(after.iterations < before.iterations && after.iterations < IPOPT_ITERATIONS);
        assert!(after.corrections_accepted > 0 && after.corrections >= after.corrections_accepted);
        // every correction's QP is in the log and the report
        let logged: usize = solver.iteration_log().iter().map(|r| r.corrections).sum();
        assert_eq!(logged, after.corrections);
        let qp_logged: usize = solver.iteration_log().iter().map(|r| r.qp_iterations).sum();
        assert_eq!(qp_logged, after.qp_iterations);
    }
}

#[test]
fn corrections_are_for_cold_solves_unless_asked() {
    // a warm solve (from the previous solution) of a disturbed swing-up: hit while upright
    let mut x0 = cp::X_DOWN;
    x0[3] = 6.0;
    let mut moved = cp::problem();
    moved.set_x0(&x0).unwrap();
    let mut counts = vec![];
    for warm_solves in [false, true] {
        let settings = SqpSettings { soc: SocSettings { warm_solves, ..SocSettings::enabled() }, ..Default::default() };
        let mut solver = SqpSolver::new(CartPole, settings).unwrap();
        assert!(solver.solve(&cp::problem()).unwrap().corrections > 0, "the first solve is cold");
        let warm = *solver.solve(&moved).unwrap();
        assert_eq!(warm.status, SqpStatus::Converged);
        println!("warm_solves {warm_solves}: {} iterations, {} corrections", warm.iterations, warm.corrections);
        counts.push(warm.corrections);
        // a guess makes the next solve cold again
        let (x, u) = (solver.states().to_vec(), solver.inputs().to_vec());
        solver.set_initial_guess(&x, &u).unwrap();
        assert_eq!(solver.solve(&moved).unwrap().status, SqpStatus::Converged);
    }
    assert_eq!(counts[0], 0);
    assert!(counts[1] > 0, "with warm_solves the warm solve corrects too");
    assert!(SqpSettings { soc: SocSettings { kappa: 1.0, ..Default::default() }, ..Default::default() }.validate().is_err());
    assert!(SqpSettings { soc: SocSettings { kappa: 0.0, ..Default::default() }, ..Default::default() }.validate().is_err());
}

#[test]
fn corrections_are_counted_in_the_work_budget() {
    const UNIT: WorkBudget = WorkBudget { limit: 1e9, per_iteration: 0.3, per_qp_iteration: 0.14, per_trial: 0.05, min_qp_iterations: 4 };
    let (free, _) = cold(SqpSettings { work_budget: Some(UNIT), ..with_corrections(Globalization::MeritLineSearch) });
    assert_eq!(free.status, SqpStatus::Converged);
    assert!(free.corrections > 0);
    let full = UNIT.work(free.iterations + 1, free.qp_iterations, free.line_search_trials);
    assert!((free.work - full).abs() < 1e-9, "work {} = counts {full}", free.work);
    for tenth in 1..=12 {
        let limit = full * tenth as f64 / 10.0;
        let (r, solver) = cold(SqpSettings { work_budget: Some(WorkBudget { limit, ..UNIT }), ..with_corrections(Globalization::MeritLineSearch) });
        assert!(r.work <= limit + 1e-12, "limit {limit}: work {} ({r:?})", r.work);
        let counted = UNIT.work(r.iterations + 1, r.qp_iterations, r.line_search_trials);
        assert!((r.work - counted).abs() < 1e-9);
        assert!(matches!(r.status, SqpStatus::Converged | SqpStatus::MaxIterations), "{r:?}");
        assert!(solver.states().iter().all(|v| v.is_finite()));
    }
}

#[test]
fn cold_start_preset_is_the_filter_with_corrections() {
    let s = SqpSettings::cold_start();
    assert_eq!((s.globalization, s.soc), (Globalization::Filter, SocSettings::enabled()));
    assert!(s.validate().is_ok());
    let (rep, _) = cold(s);
    assert_ipopt_minimum(&rep, "cold_start()");
    assert!(rep.iterations <= 26);
    // the unicycle cold solve of `sqp_alloc.rs` (with corrections there too): they happen
    use common::unicycle::{self as uni, Unicycle};
    for g in [Globalization::MeritLineSearch, Globalization::Filter] {
        let mut solver = SqpSolver::new(Unicycle::default(), with_corrections(g)).unwrap();
        let rep = *solver.solve(&uni::problem_at(0.0, &uni::X0)).unwrap();
        assert_eq!(rep.status, SqpStatus::Converged);
        assert!(rep.corrections > 0, "{g:?}: {rep:?}");
    }
}

/// `cargo test --release -p mpc-runtime --test solver cold_start_report -- --nocapture --ignored`:
/// the table of the README (iterations, QP iterations, objective before / after).
#[test]
#[ignore = "measurement: prints the cold-start table of the README (the asserted cold-start tests are the others in this file)"]
fn cold_start_report() {
    use common::unicycle::{self as uni, Unicycle};
    for g in [Globalization::MeritLineSearch, Globalization::Filter] {
        for (label, s) in [("before", without_corrections(g)), ("after", with_corrections(g))] {
            let (rep, solver) = cold(s);
            print_log(&format!("cart-pole {g:?} {label}"), &rep, &solver);
            println!("  qp iterations {} corrections {} accepted {}", rep.qp_iterations, rep.corrections, rep.corrections_accepted);
            for (t, x0) in [(0.0, uni::X0), (0.3, uni::X0), (0.0, [0.0; 4]), (0.0, [-1.0, 1.0, 1.0, 0.5])] {
                let mut solver = SqpSolver::new(Unicycle::default(), SqpSettings { warm_start: false, ..s }).unwrap();
                let rep = *solver.solve(&uni::problem_at(t, &x0)).unwrap();
                println!("unicycle t {t} x0 {x0:?} {g:?} {label}: {:?} {} it, {} qp it, {} corrections, objective {:.8}", rep.status, rep.iterations, rep.qp_iterations, rep.corrections, rep.objective);
            }
        }
    }
}
