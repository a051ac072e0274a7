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
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

extern crate alloc;

pub mod kernel;
pub mod linalg;
pub mod math;
pub mod qp;
pub mod sqp;
pub mod diagnostics;

pub use qp::{OcpQp, QpError, QpSettings, QpSolution, QpSolver, QpStatus};
pub use kernel::{Bound, ConstraintSpec, HessianMode, KernelError, ModelInfo, OcpDims, OcpKernels, SoftPenalty};
pub use sqp::{Globalization, OcpProblem, SqpError, SqpMode, SqpReport, SqpSettings, SqpSolver, SqpStatus};
