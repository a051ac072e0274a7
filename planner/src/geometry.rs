//! Plane geometry shared by the planner, the simulator, the metrics and the benchmark: the one
//! angle-wrapping function and the signed point-to-ellipse distance.

use std::f64::consts::PI;

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}

/// Distance from (px, py) to the ellipse x^2/a^2 + y^2/b^2 = 1 (axis-aligned, centred),
/// negative inside (Eberly, "Distance from a point to an ellipse", robust bisection).
pub fn point_ellipse_signed_distance(a: f64, b: f64, px: f64, py: f64) -> f64 {
    // Work in the first quadrant with e0 >= e1.
    let (e0, e1, y0, y1) = if a >= b { (a, b, px.abs(), py.abs()) } else { (b, a, py.abs(), px.abs()) };
    let inside = (y0 / e0).powi(2) + (y1 / e1).powi(2) < 1.0;
    let d = if y1 > 0.0 {
        if y0 > 0.0 {
            let (z0, z1) = (y0 / e0, y1 / e1);
            let g = z0 * z0 + z1 * z1 - 1.0;
            if g != 0.0 {
                let r0 = (e0 / e1).powi(2);
                let sbar = robust_root(r0, z0, z1, g);
                let x0 = r0 * y0 / (sbar + r0);
                let x1 = y1 / (sbar + 1.0);
                (x0 - y0).hypot(x1 - y1)
            } else {
                0.0
            }
        } else {
            (y1 - e1).abs()
        }
    } else {
        let numer0 = e0 * y0;
        let denom0 = e0 * e0 - e1 * e1;
        if numer0 < denom0 {
            let xde0 = numer0 / denom0;
            let x0 = e0 * xde0;
            let x1 = e1 * (1.0 - xde0 * xde0).max(0.0).sqrt();
            (x0 - y0).hypot(x1)
        } else {
            (y0 - e0).abs()
        }
    };
    if inside {
        -d
    } else {
        d
    }
}

fn robust_root(r0: f64, z0: f64, z1: f64, g: f64) -> f64 {
    let n0 = r0 * z0;
    let mut s0 = z1 - 1.0;
    let mut s1 = if g < 0.0 { 0.0 } else { n0.hypot(z1) - 1.0 };
    let mut s = 0.0;
    for _ in 0..200 {
        s = 0.5 * (s0 + s1);
        if s == s0 || s == s1 {
            break;
        }
        let r = (n0 / (s + r0)).powi(2) + (z1 / (s + 1.0)).powi(2) - 1.0;
        if r > 0.0 {
            s0 = s;
        } else if r < 0.0 {
            s1 = s;
        } else {
            break;
        }
    }
    s
}
