//! The collision row's ellipse keeps the margin as a true distance (`mpcc::row_axes`).

use canal_planner::mpcc::row_axes;

/// Smallest distance from the boundary of the ellipse (ga, gb) to the ellipse (a, b), sampled.
fn gap(a: f64, b: f64, ga: f64, gb: f64) -> f64 {
    let q = std::f64::consts::FRAC_PI_2;
    let mut best = f64::INFINITY;
    for i in 0..=600 {
        let t = q * i as f64 / 600.0;
        let (px, py) = (ga * t.cos(), gb * t.sin());
        for j in 0..=1200 {
            let s = q * j as f64 / 1200.0;
            best = best.min((px - a * s.cos()).hypot(py - b * s.sin()));
        }
    }
    best
}

#[test]
fn the_collision_row_clears_the_vessel_ellipse_by_r_disc_plus_delta_everywhere() {
    let grow = canal_planner::vessel::R_DISC + 0.2;
    for (l, w) in [(6.0, 2.2), (6.5, 2.3), (0.9, 0.45), (4.0, 1.2), (22.0, 4.5)] {
        let (a, b) = (l / std::f64::consts::SQRT_2, w / std::f64::consts::SQRT_2);
        // The plain grown ellipse comes closer than `grow` between its vertices ...
        let plain = gap(a, b, a + grow, b + grow);
        // ... the row's axes do not (to the sampling of both curves), and grow no more than needed.
        let (ra, rb) = row_axes(a, b, grow);
        let row = gap(a, b, ra + grow, rb + grow);
        eprintln!("{l} x {w} m: plain grown ellipse {plain:.3} m, row {row:.3} m (axes +{:.3} m)", ra - a);
        assert!(plain < grow - 0.01, "{l} x {w}: {plain}");
        assert!(row >= grow - 2e-3, "{l} x {w}: the row's ellipse comes within {row} m");
        assert!(row <= grow + 5e-3 && ra - a < grow && (ra - a - (rb - b)).abs() < 1e-12);
    }
    // Degenerate input is returned as is.
    assert_eq!(row_axes(0.0, 1.0, grow), (0.0, 1.0));
}
