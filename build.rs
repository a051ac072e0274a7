//! Generates the toolchain's textbook test model (`models/double_integrator.py`) into
//! `OUT_DIR` for the workspace-level tests; the planner and benchmark crates generate their own
//! models in their own build scripts.
fn main() {
    solver_gen::Builder::new("models").model("double_integrator").build();
}
