//! Regulation costs J_HO and J_RoW (paper eqs. 5-9, section III-B; `bench_problem.md`
//! "Cost"), evaluated in Rust for plots, metrics and as a test oracle of the generated model.
//!
//! Both are off-centre 2D Gaussians in the obstacle frame. With (xb, yb) the ego centre minus
//! the Gaussian centre, rotated into the obstacle frame by R(phi_o)^T:
//! - J_HO = Q_HO exp(-(xb^2 / (2 sx^2) + yb^2 / (2 sy^2))), centre p_o + R(phi_o) [c, -d],
//!   sx = g (a_o + r_disc), sy = h (b_o + r_disc): higher cost at the obstacle's bow and
//!   starboard, so the ego passes it on its port side (head-on and overtaking).
//! - J_RoW = priority Q_RoW exp(-(xb^2 / (2 e^2) + yb^2 / (2 (b_o + r_disc)^2))),
//!   centre p_o + R(phi_o) [f, 0]: a long ellipse ahead of a priority vessel.
//!
//! The paper's eq. 5 prints R(phi) [c, d] but its text says "d in the negative y-direction";
//! we follow the text and `bench_problem.md`: [c, -d] (starboard is -y in the body frame).

use crate::situation::ObstacleStageParams;
use thiserror::Error;

/// Invalid [`RegulationParams`] or cost-field grid.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum RegulationError {
    /// A parameter is not finite or out of its range.
    #[error("regulation parameter `{name}` = {value} is invalid: {reason}")]
    InvalidParam {
        /// Field name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is expected.
        reason: &'static str,
    },
}

/// Shape and weights of the regulation costs (paper section III-B).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RegulationParams {
    /// Forward shift of the J_HO centre \[m\].
    pub c: f64,
    /// Starboard shift of the J_HO centre \[m\].
    pub d: f64,
    /// J_HO sigma_x scale: sx = g (a_o + r_disc).
    pub g: f64,
    /// J_HO sigma_y scale: sy = h (b_o + r_disc).
    pub h: f64,
    /// J_RoW sigma_x \[m\].
    pub e: f64,
    /// Forward shift of the J_RoW centre \[m\].
    pub f: f64,
    /// Weight Q_HO.
    pub q_ho: f64,
    /// Weight Q_RoW.
    pub q_row: f64,
}

impl Default for RegulationParams {
    /// RA-MPCC values of `bench_problem.md`.
    fn default() -> Self {
        Self { c: 2.0, d: 2.8, g: 2.0, h: 4.8, e: 33.6, f: 14.4, q_ho: 23.0, q_row: 29.0 }
    }
}

impl RegulationParams {
    /// The LMPCC baseline: the same Gaussian centred on the obstacle (c = d = 0, so it is
    /// symmetric) and no right-of-way cost (Q_RoW = 0).
    pub fn lmpcc() -> Self {
        Self { c: 0.0, d: 0.0, q_row: 0.0, ..Self::default() }
    }

    /// The model's regulation shape parameters in the order [c, d, g, h, e, f, Q_HO, Q_RoW].
    pub fn to_params(&self) -> [f64; 8] {
        [self.c, self.d, self.g, self.h, self.e, self.f, self.q_ho, self.q_row]
    }

    /// All finite; g, h, e > 0; Q_HO, Q_RoW >= 0.
    pub fn validate(&self) -> Result<(), RegulationError> {
        let check = |name: &'static str, value: f64, positive: bool, nonneg: bool| {
            if !value.is_finite() {
                return Err(RegulationError::InvalidParam { name, value, reason: "must be finite" });
            }
            if positive && value <= 0.0 {
                return Err(RegulationError::InvalidParam { name, value, reason: "must be > 0" });
            }
            if nonneg && value < 0.0 {
                return Err(RegulationError::InvalidParam { name, value, reason: "must be >= 0" });
            }
            Ok(())
        };
        check("c", self.c, false, false)?;
        check("d", self.d, false, false)?;
        check("g", self.g, true, false)?;
        check("h", self.h, true, false)?;
        check("e", self.e, true, false)?;
        check("f", self.f, false, false)?;
        check("q_ho", self.q_ho, false, true)?;
        check("q_row", self.q_row, false, true)
    }
}

/// exp(-(xb^2/(2 sx^2) + yb^2/(2 sy^2))) with (xb, yb) = R(phi)^T (p - centre).
fn gaussian(p: [f64; 2], centre: [f64; 2], phi: f64, sx: f64, sy: f64) -> f64 {
    let (s, c) = phi.sin_cos();
    let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
    let (xb, yb) = (c * dx + s * dy, -s * dx + c * dy);
    (-(xb * xb / (2.0 * sx * sx) + yb * yb / (2.0 * sy * sy))).exp()
}

/// Centre of the J_HO Gaussian: p_o + R(phi_o) [c, -d] (eq. 5, sign per the text).
pub fn ho_centre(params: &RegulationParams, obstacle: &ObstacleStageParams) -> [f64; 2] {
    let (s, c) = obstacle.heading.sin_cos();
    [obstacle.x + c * params.c + s * params.d, obstacle.y + s * params.c - c * params.d]
}

/// Centre of the J_RoW Gaussian: p_o + R(phi_o) [f, 0].
pub fn row_centre(params: &RegulationParams, obstacle: &ObstacleStageParams) -> [f64; 2] {
    let (s, c) = obstacle.heading.sin_cos();
    [obstacle.x + c * params.f, obstacle.y + s * params.f]
}

/// J_HO of one obstacle at ego centre `p` (eqs. 5-7).
pub fn j_ho(params: &RegulationParams, p: [f64; 2], obstacle: &ObstacleStageParams, r_disc: f64) -> f64 {
    let sx = params.g * (obstacle.a + r_disc);
    let sy = params.h * (obstacle.b + r_disc);
    params.q_ho * gaussian(p, ho_centre(params, obstacle), obstacle.heading, sx, sy)
}

/// J_HO in the paper's expanded form with lambda, mu, nu (eqs. 7-8); equal to [`j_ho`]
/// (kept as an independent check of the rotation convention).
pub fn j_ho_expanded(params: &RegulationParams, p: [f64; 2], obstacle: &ObstacleStageParams, r_disc: f64) -> f64 {
    let sx = params.g * (obstacle.a + r_disc);
    let sy = params.h * (obstacle.b + r_disc);
    let phi = obstacle.heading;
    let lambda = phi.cos().powi(2) / (2.0 * sx * sx) + phi.sin().powi(2) / (2.0 * sy * sy);
    let mu = (2.0 * phi).sin() / (4.0 * sx * sx) - (2.0 * phi).sin() / (4.0 * sy * sy);
    let nu = phi.sin().powi(2) / (2.0 * sx * sx) + phi.cos().powi(2) / (2.0 * sy * sy);
    let o = ho_centre(params, obstacle);
    let (dx, dy) = (p[0] - o[0], p[1] - o[1]);
    params.q_ho * (-(lambda * dx * dx + 2.0 * mu * dx * dy + nu * dy * dy)).exp()
}

/// J_RoW of one obstacle at ego centre `p` (section III-B "Right of Way"), times its
/// priority flag.
pub fn j_row(params: &RegulationParams, p: [f64; 2], obstacle: &ObstacleStageParams, r_disc: f64) -> f64 {
    if obstacle.priority == 0.0 {
        return 0.0;
    }
    obstacle.priority * params.q_row * gaussian(p, row_centre(params, obstacle), obstacle.heading, params.e, obstacle.b + r_disc)
}

/// J_reg = sum over obstacles of J_HO + J_RoW at ego centre `p`.
pub fn j_reg(params: &RegulationParams, p: [f64; 2], obstacles: &[ObstacleStageParams], r_disc: f64) -> f64 {
    obstacles.iter().map(|o| j_ho(params, p, o, r_disc) + j_row(params, p, o, r_disc)).sum()
}

/// A rectangular sampling grid for [`sample_cost_field`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldGrid {
    /// x of the first column \[m\].
    pub x_min: f64,
    /// x of the last column \[m\].
    pub x_max: f64,
    /// y of the first row \[m\].
    pub y_min: f64,
    /// y of the last row \[m\].
    pub y_max: f64,
    /// Number of columns (>= 2).
    pub nx: usize,
    /// Number of rows (>= 2).
    pub ny: usize,
}

/// Regulation cost sampled on a grid (paper fig. 7).
#[derive(Debug, Clone, PartialEq)]
pub struct CostField {
    /// The grid.
    pub grid: FieldGrid,
    /// Column x values.
    pub xs: Vec<f64>,
    /// Row y values.
    pub ys: Vec<f64>,
    /// J_HO summed over obstacles, row-major: `ho[row * nx + col]`.
    pub ho: Vec<f64>,
    /// J_RoW summed over obstacles, same layout.
    pub row: Vec<f64>,
}

impl CostField {
    /// J_HO + J_RoW at (col, row), or None out of range.
    pub fn total(&self, col: usize, row: usize) -> Option<f64> {
        if col >= self.grid.nx || row >= self.grid.ny {
            return None;
        }
        let i = row * self.grid.nx + col;
        Some(self.ho[i] + self.row[i])
    }
}

/// Samples J_HO and J_RoW of all `obstacles` on `grid` (for the fig. 7 plot).
pub fn sample_cost_field(params: &RegulationParams, obstacles: &[ObstacleStageParams], r_disc: f64, grid: FieldGrid) -> Result<CostField, RegulationError> {
    params.validate()?;
    let bad = |name, value, reason| Err(RegulationError::InvalidParam { name, value, reason });
    if grid.nx < 2 || grid.ny < 2 {
        return bad("grid.nx/ny", grid.nx.min(grid.ny) as f64, "need at least 2 samples per axis");
    }
    if !(grid.x_min.is_finite() && grid.x_max.is_finite() && grid.x_max > grid.x_min) {
        return bad("grid.x_max", grid.x_max, "x range must be finite with x_max > x_min");
    }
    if !(grid.y_min.is_finite() && grid.y_max.is_finite() && grid.y_max > grid.y_min) {
        return bad("grid.y_max", grid.y_max, "y range must be finite with y_max > y_min");
    }
    let xs: Vec<f64> = (0..grid.nx).map(|i| grid.x_min + (grid.x_max - grid.x_min) * i as f64 / (grid.nx - 1) as f64).collect();
    let ys: Vec<f64> = (0..grid.ny).map(|j| grid.y_min + (grid.y_max - grid.y_min) * j as f64 / (grid.ny - 1) as f64).collect();
    let mut ho = Vec::with_capacity(grid.nx * grid.ny);
    let mut row = Vec::with_capacity(grid.nx * grid.ny);
    for &y in &ys {
        for &x in &xs {
            ho.push(obstacles.iter().map(|o| j_ho(params, [x, y], o, r_disc)).sum());
            row.push(obstacles.iter().map(|o| j_row(params, [x, y], o, r_disc)).sum());
        }
    }
    Ok(CostField { grid, xs, ys, ho, row })
}
