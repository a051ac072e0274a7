//! Hand-written test problems implementing `OcpKernels` (no code generation), and a dense
//! linear solver for closed-form reference solutions.
#![allow(dead_code)]

pub mod cartpole;
pub mod dense;
pub mod double_integrator;
pub mod unicycle;

/// Largest |a_i - b_i|.
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}
