//! The interior-point iteration compiled for a model's stage sizes (`StageKernels::sized`)
//! against the general one: the same QP gives bit-for-bit the same report and solution.
//!
//! The random QPs draw the number of general rows per stage, so some stages have the sized
//! copy's sizes (and take it), the others and the terminal stage the general code; soft rows,
//! semidefinite Hessians, tight bounds and every regularisation are covered.

use crate::qp_common;

use mpc_runtime::qp::{QpSettings, QpSolution, QpSolver, Regularization};
use mpc_runtime::StageKernels;
use qp_common::{random_qp, GenOptions, Rng};

/// Solves `qp` with `kernels`; the report and solution as text (`{:?}` of an `f64` is its
/// shortest round-trip form, so equal text means equal bits, signed zeros included).
fn solve_with(qp: &mpc_runtime::OcpQp, settings: QpSettings, kernels: StageKernels) -> String {
    let mut solver = QpSolver::new(qp, settings).unwrap();
    solver.set_stage_kernels(kernels);
    let mut sol = QpSolution::for_qp(qp);
    let rep = solver.solve(qp, &mut sol);
    format!("{rep:?}\n{sol:?}")
}

fn compare<const NX: usize, const NU: usize, const NG: usize>(seed: u64, cases: usize) -> usize {
    let sized = StageKernels::sized::<NX, NU, NG>();
    assert_eq!(sized.sizes(), Some((NX, NU, NG)));
    let mut rng = Rng::new(seed);
    let mut sized_stages = 0;
    for case in 0..cases {
        let o = GenOptions {
            n: rng.int(1, 12),
            nx: NX,
            nu: NU,
            ng_max: NG + 1,
            psd: rng.chance(0.3),
            p_tight: 0.3,
            p_soft: if rng.chance(0.5) { 0.4 } else { 0.0 },
        };
        let qp = random_qp(&mut rng, o);
        sized_stages += qp.stages[..qp.stages.len() - 1].iter().filter(|s| s.ng == NG).count();
        for reg in [Regularization::None, Regularization::Mirror, Regularization::Reduced] {
            let settings = QpSettings { regularization: reg, ..QpSettings::default() };
            let general = solve_with(&qp, settings, StageKernels::general());
            let fixed = solve_with(&qp, settings, sized);
            assert_eq!(general, fixed, "seed {seed} case {case} {reg:?} ({o:?}): sized copy differs");
        }
    }
    sized_stages
}

#[test]
fn the_sized_iteration_gives_the_general_results_bit_for_bit() {
    // canal-bench's sizes, a small model and one without general rows; each run must contain
    // stages of the sized copy's sizes (else the comparison proves nothing). That exactly those
    // stages take the sized code is the unit test in `qp/ipm.rs`.
    assert!(compare::<7, 4, 12>(11, 12) > 0);
    assert!(compare::<3, 2, 2>(12, 25) > 0);
    assert!(compare::<2, 1, 0>(13, 25) > 0);
}
