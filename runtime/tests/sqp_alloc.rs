//! `solve`, RTI steps and shifts allocate nothing once the solver is built.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::unicycle::{self as uni, Unicycle};
use mpc_runtime::sqp::{SqpSettings, SqpSolver, SqpStatus};
use mpc_runtime::HessianMode;

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // Only allocations of the measuring thread count: the test harness's main thread
    // allocates (its table of running tests) while the test thread starts, which made a
    // process-wide count flaky.
    static MEASURING: core::cell::Cell<bool> = const { core::cell::Cell::new(false) };
}

fn count() {
    if MEASURING.with(|m| m.get()) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_during<R>(f: impl FnOnce() -> R) -> (usize, R) {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    MEASURING.with(|m| m.set(true));
    let r = f();
    MEASURING.with(|m| m.set(false));
    (ALLOCATIONS.load(Ordering::SeqCst) - before, r)
}

// one test function: the harness runs tests of one binary in parallel threads
#[test]
fn solve_rti_and_shift_do_not_allocate() {
    let mut problem = uni::problem_at(0.0, &uni::X0);
    let soft = mpc_runtime::SoftPenalty { l1: 100.0, l2: 10.0 };
    problem.set_stage_soft(0, Some(soft)).unwrap();
    for hessian in [HessianMode::Exact, HessianMode::GaussNewton] {
        let mut solver = SqpSolver::new(Unicycle::default(), SqpSettings { hessian, ..Default::default() }).unwrap();
        // the very first solve (cold start, line search, many QPs) allocates nothing
        let (n, status) = allocations_during(|| solver.solve(&problem).map(|r| r.status));
        assert_eq!(status.unwrap(), SqpStatus::Converged);
        assert_eq!(n, 0, "converged solve allocated {n} times ({hessian:?})");
        let (n, _) = allocations_during(|| solver.shift_fraction(0.4));
        assert_eq!(n, 0);
        let (n, _) = allocations_during(|| solver.shift(1));
        assert_eq!(n, 0);
        // a failing solve (max_iter) builds its worst-violation list without allocating
        let mut s = *solver.settings();
        s.max_iter = 1;
        solver.set_settings(s).unwrap();
        problem.set_param(5, 4, 0.3).unwrap();
        let (n, status) = allocations_during(|| solver.solve(&problem).map(|r| r.status));
        assert_eq!(status.unwrap(), SqpStatus::MaxIterations);
        assert_eq!(n, 0);
        problem.set_param(5, 4, uni::OBSTACLE[1]).unwrap();
    }
    let mut rti = SqpSolver::new(Unicycle::default(), SqpSettings::real_time()).unwrap();
    for step in 0..5 {
        let (n, status) = allocations_during(|| rti.rti_step(&problem).map(|r| r.status));
        assert_eq!(status.unwrap(), SqpStatus::RealTimeIteration);
        assert_eq!(n, 0, "RTI step {step} allocated {n} times");
        let (n, _) = allocations_during(|| {
            rti.prepare(&problem).unwrap();
            rti.feedback(&uni::X0).unwrap().status
        });
        assert_eq!(n, 0);
    }
    // nor do the second-order corrections (both line searches; `sqp_cold_start.rs` checks that
    // this solve makes some)
    for globalization in [mpc_runtime::sqp::Globalization::MeritLineSearch, mpc_runtime::sqp::Globalization::Filter] {
        let s = SqpSettings { globalization, soc: mpc_runtime::sqp::SocSettings::enabled(), ..Default::default() };
        let mut solver = SqpSolver::new(Unicycle::default(), s).unwrap();
        let cold = uni::problem_at(0.0, &uni::X0);
        let (n, rep) = allocations_during(|| solver.solve(&cold).map(|r| (r.status, r.corrections)));
        let (status, corrections) = rep.unwrap();
        assert_eq!(status, SqpStatus::Converged);
        assert!(corrections > 0);
        assert_eq!(n, 0, "solve with corrections allocated {n} times ({globalization:?})");
    }
    // the filter line search and the iteration log allocate nothing either
    let filter = SqpSettings { globalization: mpc_runtime::sqp::Globalization::Filter, ..Default::default() };
    let mut solver = SqpSolver::new(Unicycle::default(), filter).unwrap();
    let (n, status) = allocations_during(|| solver.solve(&problem).map(|r| r.status));
    assert_eq!(status.unwrap(), SqpStatus::Converged);
    assert_eq!(n, 0, "filter solve allocated {n} times");
    assert_eq!(solver.iteration_log().len(), solver.report().iterations + 1);
    // the counter works
    let (n, _) = allocations_during(|| vec![1.0_f64; 10]);
    assert!(n >= 1);
}
