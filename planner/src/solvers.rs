//! Generated solvers: one module per model file `models/<name>.py`.
//!
//! Written by this crate's `build.rs` (through `solver_gen::Builder`, models `ra_mpcc` and
//! `tracking_nmpc`) into `OUT_DIR/solvers.rs`; never
//! committed. Each `solvers::<name>` module has the dimension constants `NX, NU, NP, NH,
//! NH_E, N, TAU`, index modules `state`, `input`, `param`, the model description `INFO`, a
//! typed `Params` struct and `Kernels`, which implements [`mpc_runtime::OcpKernels`] on the
//! CasADi-generated C kernels and owns its work buffers (instances are independent, so two
//! solvers can run in two threads). [`all_models`] lists one instance of every model.
//!
//! ```ignore
//! use mpc_runtime::OcpKernels;
//! use canal_planner::solvers::ra_mpcc::{self as di, Kernels, Params};
//!
//! let mut kernels = Kernels::new();
//! let mut p = [0.0; di::NP];
//! Params::default().write_to(&mut p)?;
//! let (x, u) = ([0.0; di::NX], [0.0; di::NU]);
//! let mut x_next = [0.0; di::NX];
//! kernels.dynamics(&x, &u, &p, &mut x_next, None)?;
//! ```

include!(concat!(env!("OUT_DIR"), "/solvers.rs"));

/// Where this crate's build script wrote the generated manifests and C kernels (its
/// `OUT_DIR`), for the C exporter.
pub const GENERATED_DIR: &str = env!("OUT_DIR");
