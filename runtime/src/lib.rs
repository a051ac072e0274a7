//! # mpc-runtime
//!
//! SQP and a structured interior-point QP solver for discrete-time optimal control problems
//! of the form
//!
//! ```text
//!   min_{x_0..x_N, u_0..u_{N-1}}  sum_{k=0}^{N-1} l(x_k, u_k, p_k) + l_N(x_N, p_N)
//!   s.t.  x_0 = x̂_0                                  (measured state)
//!         x_{k+1} = F(x_k, u_k, p_k)                  k = 0..N-1
//!         lbx_k <= x_k <= ubx_k,  lbu_k <= u_k <= ubu_k
//!         lh_k <= h(x_k, u_k, p_k) <= uh_k            k = 0..N-1   (soft rows: + slack)
//!         lh_N <= h_N(x_N, p_N) <= uh_N
//! ```
//!
//! The problem is reached only through the [`OcpKernels`] trait: generated code (see the
//! `solver-gen` crate) implements it from CasADi kernels, and tests implement it by hand.
//! Data, settings, workspace and report are separate types; the workspace is sized once
//! from the problem dimensions and nothing allocates inside a solve.
//!
//! Features: `std` (default; clock, `std::error::Error`), `alloc` (owned convenience types
//! and constructors), `serde` (default; serialisable settings, JSON snapshots in
//! [`diagnostics`]), `capi` (default; the C API of an exported firmware library, written
//! once in `capi` and instantiated per model by [`export_c_api!`]; needs neither `std`
//! nor `alloc`). With `--no-default-features` the crate is `no_std` and needs no
//! allocator: every solver lives in a block the caller provides (`new_in`), time limits read
//! a [`sqp::Clock`] the integrator implements.
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]
// No panic reachable from the API on user input (issue 10): checked by clippy in the
// library code (tests may unwrap).
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

#[cfg(feature = "alloc")]
extern crate alloc;

pub mod kernel;
pub mod mem;
pub mod linalg;
pub mod math;
pub mod qp;
pub mod sqp;
#[cfg(feature = "serde")]
pub mod diagnostics;
#[cfg(feature = "capi")]
pub mod capi;

#[cfg(feature = "alloc")]
pub use qp::{OcpQp, QpSolution};
pub use qp::{QpError, QpSettings, QpSolver, QpSolverIn, QpStatus, StageKernels};
pub use kernel::{Bound, ConstraintSpec, HessianMode, KernelError, ModelInfo, OcpDims, OcpKernels, SoftPenalty};
pub use sqp::{Globalization, OcpProblem, OcpProblemIn, SqpError, SqpMode, SqpReport, SqpSettings, SqpSolver, SqpSolverIn, SqpStatus};
