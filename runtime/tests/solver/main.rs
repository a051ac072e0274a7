//! The runtime's tests, one test binary instead of one per file (the counting-allocator tests
//! `qp_alloc` and `sqp_alloc` stay separate: each installs its own global allocator).
#![allow(dead_code)]

#[path = "../common/mod.rs"]
mod common;
#[path = "../qp_common/mod.rs"]
mod qp_common;

mod capi;
mod memory_block;
mod qp_cases;
mod qp_oracle;
mod qp_reduced;
mod qp_sized;
mod sqp_cold_start;
mod sqp_convergence;
mod sqp_errors;
mod sqp_globalization;
mod sqp_kernels;
mod sqp_threads;
mod sqp_work_budget;
