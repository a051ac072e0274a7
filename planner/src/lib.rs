//! # canal-planner
//!
//! Motion planners for an autonomous surface vessel (the quarter-scale Roboat) in urban
//! canals, on code-generated SQP solvers (`mpc-runtime` + the generated `ra_mpcc` and
//! `tracking_nmpc` solvers of this crate's build script):
//!
//! * [`Planner`] — RA-MPCC, the regulations-aware model predictive contouring control of de
//!   Vries et al. (paper section III): at each plan it solves
//!   `min sum_k J_MPCC(x_k, u_k) + J_HO + J_RoW` subject to the Roboat dynamics (eq. 1-3),
//!   moving vessels as inflated ellipses (eq. 10) and static obstacles as half-planes from the
//!   occupancy grid (eq. 11); and LMPCC, the same problem without the regulation terms
//!   ([`Method::Lmpcc`]);
//! * [`bfs_nmpc::BfsNmpc`] — the BFS+NMPC baseline (grid search + tracking NMPC);
//! * the geometry they rest on: [`path`] (arc-length spline), [`situation`] (encounter classes
//!   and priority), [`regulation`] (J_HO, J_RoW), [`map`] (occupancy grids, ROS map_server
//!   files), [`static_obstacles`] (half-planes), [`geometry`] (angles, ellipses), [`vessel`]
//!   (the Roboat model) and [`world`] (what a planner observes of other vessels);
//! * [`controller`] — the interface to whatever runs a planner (the simulator or a boat): a
//!   [`Controller`] built from a [`ScenarioContext`] returns a [`ControlOutput`] per period.
//!
//! The crate knows nothing of the simulator or the evaluation: data flows one way, planner ->
//! simulator -> metrics -> report.
#![deny(missing_docs)]

pub mod bfs_nmpc;
pub mod controller;
pub mod geometry;
pub mod map;
pub mod mpcc;
pub mod path;
pub mod regulation;
pub mod situation;
pub mod solvers;
pub mod static_obstacles;
pub mod vessel;
pub mod world;

pub use controller::{CommandSource, ComputeModel, ControlOutput, ControlStatus, Controller, PlanWork, ScenarioContext};
pub use mpcc::{Method, Plan, PlanStatus, Planner, PlannerController, PlannerError, PlannerSettings, Weights};
