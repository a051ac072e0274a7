//! Workspace tests of the toolchain area, one test binary (one link, one set of
//! monomorphised dependencies) instead of one per file; each module was a file of tests/.
#![allow(dead_code)]

#[path = "../common/mod.rs"]
mod common;

mod bench_hpipm;
mod bench_ipopt;
mod bench_protocol;
mod codegen_build_loop;
mod codegen_errors;
mod codegen_fd;
mod codegen_readme;
mod codegen_regen;
mod codegen_roboat;
mod codegen_snapshot;
mod export_c_library;
mod export_cortex_m4;
mod own_crate;
