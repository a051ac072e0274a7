//! canal-bench-v1 closed loop (`shared/reference/bench_problem.md`) on the converged SQP,
//! written against the generated kernels and `mpc-runtime` only (no planner code):
//! 200 steps at 5 Hz, plant = `vessel::rk4_step` with 0.2 s, theta reset to x, first solve
//! from the zero-input rollout, later ones from the previous solution shifted by 0.2 / 0.5.
//!
//! ```text
//! cargo run --release --example bench_closed_loop [-- --globalization merit|filter|full]
//!     [--regularization mirror|project|levenberg|none|reduced] [--reg-eps 1e-8] [--steps 200]
//!     [--hessian exact|gn] [--qp-warm-start true|false] [--memory 1..8] [--log STEP]...
//! ```
//! The per-iteration log (`SqpSolver::iteration_log`) is printed for every failing solve and
//! for each `--log STEP`.
//! Prints per-solve wall time (median, p90, max), mean iterations, failures and the time split
//! kernels / QP / line search, all from the solver's own report.

use std::time::Instant;

use mpc_runtime::qp::Regularization;
use mpc_runtime::sqp::{Globalization, OcpProblem, SqpSettings, SqpSolver, SqpStatus};
use canal_bench::solvers::canal_bench_v1::{self as cb, Kernels, Params};
use canal_planner::vessel;

const CONTROL_PERIOD: f64 = 0.2;

/// (x0, y0, heading, speed, a_o, b_o, priority) of the two obstacles.
const OBSTACLES: [(f64, f64, f64, f64, f64, f64, f64); 2] =
    [(12.0, -1.5, 0.0, 0.1, 2.5, 1.0, 0.0), (70.0, -1.0, std::f64::consts::PI, 1.0, 3.0, 1.25, 0.0)];

fn stage_params(t: f64, k: usize) -> Params {
    let tk = t + k as f64 * cb::TAU;
    let pos = |o: &(f64, f64, f64, f64, f64, f64, f64)| (o.0 + o.3 * tk * o.2.cos(), o.1 + o.3 * tk * o.2.sin());
    let (p1, p2) = (pos(&OBSTACLES[0]), pos(&OBSTACLES[1]));
    let (o1, o2) = (OBSTACLES[0], OBSTACLES[1]);
    Params {
        ax: 0.0, bx: 0.0, cx: 1.0, dx: 0.0,
        ay: 0.0, by: 0.0, cy: 0.0, dy: -1.5,
        theta_start: 0.0,
        q_c: 1.0, q_l: 2.0, q_v: 12.0, q_f: 0.05, q_s: 1.0, u_ref: 1.2,
        q_ho: 23.0, q_row: 29.0, ho_c: 2.0, ho_d: 2.8, ho_g: 2.0, ho_h: 4.8, row_e: 33.6, row_f: 14.4,
        delta: 0.2,
        obs_x: [p1.0, p2.0],
        obs_y: [p1.1, p2.1],
        obs_phi: [o1.2, o2.2],
        obs_a: [o1.4, o2.4],
        obs_b: [o1.5, o2.5],
        obs_priority: [o1.6, o2.6],
        hp_nx: [0.0, 0.0],
        hp_ny: [1.0, -1.0],
        hp_beta: [3.25, 3.25],
    }
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    // nearest rank
    let i = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted[i]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut settings = SqpSettings::default();
    let mut steps = 200;
    // steps whose per-iteration log is printed (all failing ones are printed anyway)
    let mut log_steps: Vec<usize> = Vec::new();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < args.len() {
        let value = args.get(i + 1).ok_or("missing value after an option")?;
        match args[i].as_str() {
            "--globalization" => {
                settings.globalization = match value.as_str() {
                    "merit" => Globalization::MeritLineSearch,
                    "filter" => Globalization::Filter,
                    "full" => Globalization::FullStep,
                    v => return Err(format!("unknown globalization {v}").into()),
                }
            }
            "--regularization" => {
                settings.regularization = match value.as_str() {
                    "mirror" => Regularization::Mirror,
                    "project" => Regularization::Project,
                    "levenberg" => Regularization::Levenberg,
                    "none" => Regularization::None,
                    "reduced" => Regularization::Reduced,
                    v => return Err(format!("unknown regularization {v}").into()),
                }
            }
            "--reg-eps" => settings.reg_eps = value.parse()?,
            "--memory" => settings.line_search.memory = value.parse()?,
            "--hessian" => {
                settings.hessian = match value.as_str() {
                    "exact" => mpc_runtime::HessianMode::Exact,
                    "gn" => mpc_runtime::HessianMode::GaussNewton,
                    v => return Err(format!("unknown hessian {v}").into()),
                }
            }
            "--steps" => steps = value.parse()?,
            "--qp-warm-start" => settings.qp.warm_start = value.parse()?,
            "--log" => log_steps.push(value.parse::<usize>()?),
            o => return Err(format!("unknown option {o}").into()),
        }
        i += 2;
    }
    let mut solver = SqpSolver::new(Kernels::new(), settings)?;
    let mut problem = OcpProblem::new(&cb::INFO)?;
    let mut p = vec![0.0; cb::NP];
    let mut z = vessel::State::from_column_slice(&[0.0, -1.5, 0.0, 1.0, 0.0, 0.0, 0.0]);
    let (mut times, mut iters, mut qp_iters) = (Vec::new(), Vec::new(), Vec::new());
    let (mut t_kern, mut t_qp, mut t_ls, mut t_total) = (0.0, 0.0, 0.0, 0.0);
    let mut failures = Vec::new();
    let mut first_objective = f64::NAN;
    let mut fallbacks = 0;
    for step in 0..steps {
        let t = step as f64 * CONTROL_PERIOD;
        let mut x0 = [0.0; cb::NX];
        x0.copy_from_slice(z.as_slice());
        x0[6] = x0[0];
        problem.set_x0(&x0)?;
        for k in 0..=cb::N {
            stage_params(t, k).write_to(&mut p)?;
            problem.set_params(k, &p)?;
        }
        if step == 0 {
            solver.set_initial_guess_rollout(&problem, &[0.0; cb::NU])?;
        } else {
            solver.shift_fraction(CONTROL_PERIOD / cb::TAU)?;
        }
        let start = Instant::now();
        let r = *solver.solve(&problem)?;
        times.push(start.elapsed().as_secs_f64() * 1e3);
        iters.push(r.iterations as f64);
        qp_iters.push(r.qp_iterations as f64);
        t_kern += r.timing.kernels;
        t_qp += r.timing.qp;
        t_ls += r.timing.line_search;
        t_total += r.timing.total;
        fallbacks += r.qp_fallbacks;
        if step == 0 {
            first_objective = r.objective;
        }
        if r.status != SqpStatus::Converged {
            failures.push((step, r.status, r.iterations, r.res_stat, r.res_comp));
        }
        if r.status != SqpStatus::Converged || log_steps.contains(&step) {
            println!("step {step}: {:?}", r.status);
            for it in solver.iteration_log() {
                println!(
                    "  it {:3} stat {:.2e} eq {:.2e} ineq {:.2e} comp {:.2e} phi {:.10e} theta {:.2e} rho {:.2e} step {:.3e} trials {} qp {:?}/{}{}",
                    it.iteration, it.res_stat, it.res_eq, it.res_ineq, it.res_comp, it.objective, it.violation, it.merit_penalty, it.step, it.trials, it.qp_status, it.qp_iterations,
                    if it.qp_fallback { " (fallback)" } else { "" }
                );
            }
        }
        let f = vessel::Input::from_column_slice(solver.u(0));
        z = vessel::rk4_step(&z, &f, CONTROL_PERIOD);
    }
    let n = times.len() as f64;
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    println!("canal-bench-v1 closed loop, {steps} steps, {:?} / {:?} (eps {:.0e})", settings.globalization, settings.regularization, settings.reg_eps);
    println!(
        "solve time [ms]: median {:.2}  p90 {:.2}  max {:.2}  mean {:.2}",
        percentile(&sorted, 0.5),
        percentile(&sorted, 0.9),
        sorted[sorted.len() - 1],
        times.iter().sum::<f64>() / n
    );
    let max_it = iters.iter().cloned().fold(0.0, f64::max);
    println!(
        "SQP iterations: mean {:.2}  max {max_it}   QP iterations per SQP iteration {:.1}",
        iters.iter().sum::<f64>() / n,
        qp_iters.iter().sum::<f64>() / iters.iter().sum::<f64>().max(1.0)
    );
    println!(
        "time split per solve [ms]: kernels {:.3}  QP {:.3}  line search {:.3}  other {:.3}",
        t_kern / n * 1e3,
        t_qp / n * 1e3,
        t_ls / n * 1e3,
        (t_total - t_kern - t_qp - t_ls) / n * 1e3
    );
    let slowest = (0..times.len()).max_by(|&a, &b| times[a].total_cmp(&times[b])).unwrap_or(0);
    println!("slowest solve: step {slowest}, {:.2} ms, {} iterations, {} QP iterations", times[slowest], iters[slowest], qp_iters[slowest]);
    println!("objective of the first solve: {first_objective:.10}");
    println!("QPs re-solved with the fallback regularisation: {fallbacks}");
    println!("failures: {}", failures.len());
    for (step, status, it, stat, comp) in &failures {
        println!("  step {step}: {status:?} after {it} iterations (stat {stat:.1e}, comp {comp:.1e})");
    }
    Ok(())
}
