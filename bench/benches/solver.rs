//! Criterion benchmarks on fixed canal-bench-v1 snapshots (`shared/reference/bench_problem.md`):
//!
//! * `first_snapshot`: the first solve of the closed loop, from the zero-input rollout;
//! * `mid_run_step35`: step 35 of the closed loop (following obstacle 1, its ellipse active),
//!   from the shifted previous solution the closed loop started from. Multipliers cannot be
//!   set through the API, so this is a primal warm start (zero multipliers), unlike the bench
//!   run, which also shifts the multipliers.
//!
//! For each: one QP solve (the QP of the first SQP iteration at that guess, Riccati IPM) and
//! one converged SQP solve (default settings). Run: `cargo bench -p ra-mpcc --bench solver`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use mpc_runtime::sqp::{OcpProblem, SqpSettings, SqpSolver};
use mpc_runtime::{OcpQp, QpSolution, QpSolver};
use canal_bench::{closed_loop, measured_state, params_at, zero_input_rollout, Snapshot, EGO_START};
use canal_bench::solvers::canal_bench_v1::Kernels;
use canal_planner::vessel;

/// Closed-loop step of the mid-run snapshot.
const MID_STEP: usize = 35;

struct Case {
    name: &'static str,
    problem: OcpProblem,
    guess: (Vec<f64>, Vec<f64>),
}

fn cases() -> Vec<Case> {
    let z0 = vessel::State::from_column_slice(&EGO_START);
    let first = Snapshot { time: 0.0, x0: measured_state(&z0), params: params_at(0.0).expect("parameters") };
    let first_guess = zero_input_rollout(&first).expect("rollout");
    let run = closed_loop(SqpSettings::default(), MID_STEP + 1, None, false).expect("closed loop");
    let mid = &run.steps[MID_STEP];
    vec![
        Case { name: "first_snapshot", problem: first.problem().expect("problem"), guess: first_guess },
        Case { name: "mid_run_step35", problem: mid.snapshot.problem().expect("problem"), guess: mid.guess.clone() },
    ]
}

/// The QP of the first SQP iteration at the case's guess (RTI preparation + x0 step).
fn first_qp(case: &Case, settings: &SqpSettings) -> OcpQp {
    let mut solver = SqpSolver::new(Kernels::new(), *settings).expect("solver");
    solver.set_initial_guess(&case.guess.0, &case.guess.1).expect("guess");
    solver.prepare(&case.problem).expect("prepare");
    let mut qp = solver.qp().clone();
    for (d, (m, x)) in qp.x0.iter_mut().zip(case.problem.x0().iter().zip(&case.guess.0)) {
        *d = m - x;
    }
    qp
}

fn bench(c: &mut Criterion) {
    let settings = SqpSettings::default();
    for case in cases() {
        let qp = first_qp(&case, &settings);
        let mut qp_solver = QpSolver::new(&qp, settings.effective_qp_settings(&canal_bench::solvers::canal_bench_v1::INFO.dims)).expect("QP solver");
        let mut sol = QpSolution::for_qp(&qp);
        let qp_rep = qp_solver.solve(&qp, &mut sol).expect("QP solve");

        let mut sqp = SqpSolver::new(Kernels::new(), settings).expect("solver");
        sqp.set_initial_guess(&case.guess.0, &case.guess.1).expect("guess");
        let rep = *sqp.solve(&case.problem).expect("SQP solve");
        eprintln!(
            "{}: QP {:?} in {} IPM iterations; SQP {:?} in {} iterations ({} IPM iterations), objective {:.10}, \
             time {:.2} ms (kernels {:.2}, QP {:.2}, line search {:.2})",
            case.name,
            qp_rep.status,
            qp_rep.iterations,
            rep.status,
            rep.iterations,
            rep.qp_iterations,
            rep.objective,
            rep.timing.total * 1e3,
            rep.timing.kernels * 1e3,
            rep.timing.qp * 1e3,
            rep.timing.line_search * 1e3
        );

        let mut group = c.benchmark_group(case.name);
        group.sample_size(20).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(3));
        group.bench_function("qp_solve", |b| b.iter(|| black_box(qp_solver.solve(black_box(&qp), &mut sol).expect("QP solve"))));
        group.bench_function("sqp_solve", |b| {
            b.iter(|| {
                sqp.set_initial_guess(&case.guess.0, &case.guess.1).expect("guess");
                black_box(*sqp.solve(black_box(&case.problem)).expect("SQP solve"))
            })
        });
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
