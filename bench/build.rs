//! Generates the benchmark's solver, `canal_bench_v1`, into `OUT_DIR`.
fn main() {
    solver_gen::Builder::new("../models").model("canal_bench_v1").build();
}
