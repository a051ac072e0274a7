//! Workspace tests of the planner area, one test binary (one link, one set of
//! monomorphised dependencies) instead of one per file; each module was a file of tests/.
#![allow(dead_code)]


mod bfs_planner;
mod bfs_reference;
mod bfs_tracking;
mod clearance;
mod closed_loop;
mod geometry_map;
mod geometry_path;
mod geometry_regulation;
mod geometry_situation;
mod geometry_static_obstacles;
mod realtime;
mod junction;
mod priority;
mod seamanship;
mod track;
