//! canal-bench-v1's QP reference: our QP solver and HPIPM (CasADi's `libhpipm.so`, driven by
//! `python -m codegen hpipm-qp`) on the QPs of the bench's closed loops. Checks that HPIPM
//! solves the same QPs (objectives agree QP by QP) and that the figures are measured; the
//! figures themselves are reported by the bench, never asserted (shared, noisy machines).
//! Needs a Python with CasADi, found as the build finds it.

use canal_bench::qp_reference::HPIPM_MODES;
use canal_bench::{run_canal_bench, BenchOptions};

#[test]
fn hpipm_solves_the_qps_of_the_closed_loops_with_our_objectives() {
    let steps = 30;
    let opts = BenchOptions { steps, run_ipopt: false, run_hpipm: true, trace: false, ..Default::default() };
    let result = run_canal_bench(&opts).unwrap_or_else(|e| panic!("{e}"));
    let reference = result.qp_reference.expect("the bench ran the QP reference");
    assert_eq!(reference.sets.keys().map(String::as_str).collect::<Vec<_>>(), ["rti", "sqp_last"]);
    for (name, set) in &reference.sets {
        assert_eq!(set.qps, steps, "{name}: one QP per successful step");
        assert_eq!(set.ours.solved, set.qps, "{name}: our solver failed on {:?}", set.ours.failures);
        assert!(set.ours.us_per_ipm_iteration.is_finite() && set.ours.us_per_ipm_iteration > 0.0);
        // Iteration counts are deterministic: the centred cold start with inputs at zero takes
        // 5.3 per QP on both sets here, the earlier one (unit multipliers, box midpoints) 7.7 / 8.1.
        assert!(set.ours.iterations_per_qp <= 6.5, "{name}: {} cold iterations per QP", set.ours.iterations_per_qp);
        for mode in HPIPM_MODES {
            let h = set.hpipm.get(mode).unwrap_or_else(|| panic!("{name}: no HPIPM {mode} figures"));
            eprintln!(
                "{name} {mode}: HPIPM solved {}/{}, same objective {} ({} within the duality gap), {:.1} us/iteration ({:.1} it) vs ours {:.1} ({:.1} it)",
                h.solved, set.qps, h.same_objective, h.same_within_duality_gap, h.us_per_ipm_iteration, h.iterations_per_qp, set.ours.us_per_ipm_iteration, set.ours.iterations_per_qp
            );
            // The second RTI QP is nonconvex (the exact Hessian of a step far from the
            // solution; reduced-Hessian eigenvalue -0.65): HPIPM's classic Riccati recursion
            // fails on it, ours convexifies it (reduced-Hessian regularisation). Every QP both
            // solved must give the same objective within the duality gap the tolerances allow:
            // the same QP was solved.
            let allowed = if name == "rti" { 1 } else { 0 };
            assert!(h.solved + allowed >= set.qps, "{name} {mode}: HPIPM failed on {:?}", h.failures);
            assert_eq!(h.same_within_duality_gap, h.solved, "{name} {mode}: objectives differ at {:?}", h.differing_qps);
            assert!(h.us_per_ipm_iteration.is_finite() && h.us_per_ipm_iteration > 0.0);
            assert!(set.ratio_ours_over_hpipm_per_ipm_iteration[mode].is_finite());
        }
    }
    assert!(!reference.hpipm_build["blasfeo_target"].is_empty());
}
