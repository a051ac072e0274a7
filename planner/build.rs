//! Generates the planner's own solvers (and only those) into `OUT_DIR`: the RA-MPCC/LMPCC
//! problem and the NMPC tracker of the BFS+NMPC baseline.
fn main() {
    solver_gen::Builder::new("../models").model("ra_mpcc").model("tracking_nmpc").build();
}
