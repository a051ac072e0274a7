//! Static-obstacle half-planes n . p <= beta around the predicted disc positions (paper
//! section III-C, eq. 10; the model adds r_disc + delta to the right-hand side itself).
//!
//! # Method
//! For one disc centre c (from the previous plan, per stage and per disc), half-planes are
//! chosen greedily, nearest first, in the spirit of IRIS (Deits & Tedrake):
//! 1. candidate points are the obstacle boundary cells (blocked, with a free 8-neighbour:
//!    only they can be nearest to a free point) within `search_radius`; the point q of a
//!    cell is the point of the *cell square* closest to c (its boundary, not its centre: half
//!    a cell more conservative than the centre);
//! 2. a cell is skipped if it lies entirely behind a half-plane chosen already (that plane
//!    keeps the disc away from it), or if the direction from c to q lies within
//!    `cone_half_angle_deg` (60 deg) of a chosen normal (so a second plane is not spent on
//!    another piece of the same, possibly curved, wall: a disc in a corridor gets both walls);
//! 3. the nearest remaining cell gives n = (q - c) / |q - c| and beta = n . q;
//! 4. unused slots get an inactive plane `inactive_distance` (100 m) beyond c.
//!
//! # Why the distance transform and not a convex decomposition of the free space
//! The paper decomposes the grid into convex shapes with OpenCV. A decomposition of a
//! rasterised canal is not unique, has many slivers, must be redone when the map changes
//! and still needs a nearest-point query per disc. The exact Euclidean distance transform of
//! [`OccupancyGrid`] (computed once at load) answers "how far is the nearest obstacle from
//! here" in O(1): the search starts at the ring where the first obstacle can be, and while
//! scanning a ring it jumps over runs of cells that the transform proves free. The planes are
//! the tightest valid ones for the chosen cells, so no free space is given up in front of
//! the nearest wall.
//!
//! # Guarantees (tested)
//! - The square of every active plane's cell lies entirely in n . p >= beta, and c itself is
//!   on the free side (n . c < beta), with beta - n . c = distance from c to that square.
//! - The first plane is at the exact clearance: no blocked cell square within the search
//!   radius is closer to c than beta_1 - n_1 . c. Hence the intersection of the planes with
//!   the ball of that radius around c is obstacle-free.
//! - Active normals are pairwise more than the cone half-angle apart.
//!
//! *Not* guaranteed: that every blocked cell within the radius is behind some plane. With
//! only K planes a disc between more than K obstacle directions, or inside a concave bend,
//! keeps some obstacles in front of all planes; the margin delta and the re-computation at
//! every plan (5 Hz) cover that.
//!
//! If c is inside a blocked cell (the previous plan went through an obstacle), the first
//! plane instead separates c from the nearest *free* cell, with the sign chosen so that the
//! disc is pushed back into free water; the other slots are inactive.

use crate::map::OccupancyGrid;
use thiserror::Error;

/// Invalid [`HalfPlaneSettings`].
#[derive(Debug, Error, Clone, PartialEq)]
pub enum HalfPlaneError {
    /// A setting is not finite or out of range.
    #[error("half-plane setting `{name}` = {value} is invalid: {reason}")]
    InvalidSetting {
        /// Field name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is expected.
        reason: &'static str,
    },
}

/// One constraint n . p <= beta (model parameters [n_x, n_y, beta]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HalfPlane {
    /// Unit normal, pointing from the disc towards the obstacle.
    pub n: [f64; 2],
    /// Offset: the obstacle side is n . p >= beta.
    pub beta: f64,
    /// False for a far-away filler plane.
    pub active: bool,
}

impl HalfPlane {
    /// The 3 model parameters [n_x, n_y, beta].
    pub fn to_params(&self) -> [f64; 3] {
        [self.n[0], self.n[1], self.beta]
    }
    /// Signed distance of `p` to the plane, positive on the free side (beta - n . p).
    pub fn margin(&self, p: [f64; 2]) -> f64 {
        self.beta - (self.n[0] * p[0] + self.n[1] * p[1])
    }
    /// An inactive plane `distance` metres beyond `c` (normal +x).
    pub fn inactive(c: [f64; 2], distance: f64) -> Self {
        let beta = if c[0].is_finite() { c[0] + distance } else { 1e6 };
        Self { n: [1.0, 0.0], beta, active: false }
    }
}

/// Settings of the half-plane search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfPlaneSettings {
    /// Obstacles farther than this from the disc centre are ignored \[m\].
    pub search_radius: f64,
    /// A further plane's direction must differ from every chosen normal by more than this
    /// \[deg\]; 0 disables the cone test.
    pub cone_half_angle_deg: f64,
    /// Distance of the inactive filler planes beyond the disc centre \[m\].
    pub inactive_distance: f64,
}

impl Default for HalfPlaneSettings {
    fn default() -> Self {
        Self { search_radius: 10.0, cone_half_angle_deg: 60.0, inactive_distance: 100.0 }
    }
}

impl HalfPlaneSettings {
    /// search_radius > 0, cone in [0, 180), inactive_distance > search_radius, all finite.
    pub fn validate(&self) -> Result<(), HalfPlaneError> {
        let bad = |name, value, reason| Err(HalfPlaneError::InvalidSetting { name, value, reason });
        if !(self.search_radius.is_finite() && self.search_radius > 0.0) {
            return bad("search_radius", self.search_radius, "must be finite and > 0");
        }
        if !(self.cone_half_angle_deg.is_finite() && (0.0..180.0).contains(&self.cone_half_angle_deg)) {
            return bad("cone_half_angle_deg", self.cone_half_angle_deg, "must be in [0, 180)");
        }
        if !(self.inactive_distance.is_finite() && self.inactive_distance > self.search_radius) {
            return bad("inactive_distance", self.inactive_distance, "must be finite and > search_radius");
        }
        Ok(())
    }
}

/// K half-planes for every disc position (e.g. 3 discs x 21 stages flattened, in the order
/// given). Allocating; see [`halfplanes_for_disc`] for the in-place form.
pub fn halfplanes_for_discs<const K: usize>(grid: &OccupancyGrid, disc_positions: &[[f64; 2]], settings: &HalfPlaneSettings) -> Result<Vec<[HalfPlane; K]>, HalfPlaneError> {
    settings.validate()?;
    Ok(disc_positions
        .iter()
        .map(|&c| {
            let mut planes = [HalfPlane::inactive(c, settings.inactive_distance); K];
            fill_planes(grid, c, settings, &mut planes);
            planes
        })
        .collect())
}

/// Fills `out` (its length is the number of planes) for the disc centre `c`, nearest first.
pub fn halfplanes_for_disc(grid: &OccupancyGrid, c: [f64; 2], settings: &HalfPlaneSettings, out: &mut [HalfPlane]) -> Result<(), HalfPlaneError> {
    settings.validate()?;
    fill_planes(grid, c, settings, out);
    Ok(())
}

/// A chosen obstacle cell and its plane.
#[derive(Clone, Copy)]
struct Candidate {
    i: usize,
    j: usize,
    q: [f64; 2],
    dist: f64,
}

fn fill_planes(grid: &OccupancyGrid, c: [f64; 2], settings: &HalfPlaneSettings, out: &mut [HalfPlane]) {
    for p in out.iter_mut() {
        *p = HalfPlane::inactive(c, settings.inactive_distance);
    }
    if out.is_empty() || !(c[0].is_finite() && c[1].is_finite()) {
        return;
    }
    let Some((ci, cj)) = grid.world_to_cell_unbounded(c[0], c[1]) else { return };
    let res = grid.resolution();
    let max_ring = (settings.search_radius / res).ceil() as i64 + 1;
    let inside = grid.world_to_cell(c[0], c[1]);

    // Disc centre inside an obstacle: push it back towards the nearest free cell.
    if let Some((i, j)) = inside {
        if grid.cell_state(i, j).is_some_and(|s| s.is_blocked()) {
            let free = ring_search(grid, c, (ci, cj), 0, max_ring, settings.search_radius, |_, _| true, |i, j| grid.cell_state(i, j).is_some_and(|s| !s.is_blocked()), false);
            if let Some(f) = free {
                // n points from the free cell into the obstacle; c violates n . c <= beta.
                let n = unit([c[0] - f.q[0], c[1] - f.q[1]]).unwrap_or_else(|| {
                    let fc = grid.cell_to_world(f.i, f.j);
                    unit([c[0] - fc[0], c[1] - fc[1]]).unwrap_or([1.0, 0.0])
                });
                out[0] = HalfPlane { n, beta: n[0] * f.q[0] + n[1] * f.q[1], active: true };
            }
            return;
        }
    }

    // No blocked cell can be closer (centre to centre) than the transform says: start at the
    // first Chebyshev ring that can hold one (a ring r cell is at least r cells away).
    let start_ring = match inside.and_then(|(i, j)| grid.cell_distance(i, j)) {
        Some(d) if d.is_finite() => ((d / res) / core::f64::consts::SQRT_2).floor() as i64 - 1,
        Some(_) => return, // the grid has no obstacle at all
        None => 0,
    }
    .max(0);
    if start_ring > max_ring {
        return;
    }
    let cos_cone = settings.cone_half_angle_deg.to_radians().cos();
    let mut chosen = 0usize;
    while chosen < out.len() {
        let planes = &out[..chosen];
        let admissible = |i: usize, j: usize| {
            let corners = cell_corners(grid, i, j);
            // Entirely behind an existing plane: already kept away from it.
            let covered = planes.iter().any(|p| corners.iter().all(|s| p.margin(*s) <= 1e-7));
            if covered {
                return false;
            }
            let q = grid.closest_point_in_cell(i, j, c);
            match unit([q[0] - c[0], q[1] - c[1]]) {
                Some(dir) => settings.cone_half_angle_deg == 0.0 || planes.iter().all(|p| dir[0] * p.n[0] + dir[1] * p.n[1] < cos_cone),
                None => true,
            }
        };
        // Only obstacle boundary cells can be nearest to a free point (an interior cell's
        // neighbour towards c is at least as close).
        let blocked = |i: usize, j: usize| grid.is_boundary(i, j);
        let Some(best) = ring_search(grid, c, (ci, cj), start_ring, max_ring, settings.search_radius, admissible, blocked, true) else { break };
        let n = unit([best.q[0] - c[0], best.q[1] - c[1]]).unwrap_or_else(|| {
            // c lies on the cell's boundary: use the direction to its centre.
            let bc = grid.cell_to_world(best.i, best.j);
            unit([bc[0] - c[0], bc[1] - c[1]]).unwrap_or([1.0, 0.0])
        });
        out[chosen] = HalfPlane { n, beta: n[0] * best.q[0] + n[1] * best.q[1], active: true };
        chosen += 1;
    }
}

/// Nearest (by distance from `c` to the cell square) cell with `is_target && admissible`,
/// within `radius`, scanning Chebyshev rings `start..=max_ring` around cell `centre`.
/// With `skip`, runs of cells proven free, or proven interior to an obstacle, by the distance
/// transforms are jumped over (only valid when the targets are obstacle boundary cells).
#[allow(clippy::too_many_arguments)]
fn ring_search(
    grid: &OccupancyGrid,
    c: [f64; 2],
    centre: (i64, i64),
    start: i64,
    max_ring: i64,
    radius: f64,
    mut admissible: impl FnMut(usize, usize) -> bool,
    is_target: impl Fn(usize, usize) -> bool,
    skip: bool,
) -> Option<Candidate> {
    let res = grid.resolution();
    let (w, h) = (grid.width() as i64, grid.height() as i64);
    let mut best: Option<Candidate> = None;
    let mut visit = |i: i64, j: i64, best: &mut Option<Candidate>| -> i64 {
        let (iu, ju) = (i as usize, j as usize);
        if is_target(iu, ju) {
            let q = grid.closest_point_in_cell(iu, ju, c);
            let dist = (q[0] - c[0]).hypot(q[1] - c[1]);
            if dist <= radius && best.map_or(true, |b| dist < b.dist) && admissible(iu, ju) {
                *best = Some(Candidate { i: iu, j: ju, q, dist });
            }
            1
        } else if skip {
            match grid.cell_distance(iu, ju) {
                // Free: cells closer than d (centre to centre) are free too.
                Some(d) if d > 0.0 && d.is_finite() => ((d / res) - 1e-9).ceil().max(1.0) as i64,
                Some(d) if d > 0.0 => i64::MAX / 4,
                // Blocked at depth D: a cell m < D - sqrt 2 further on has all its neighbours
                // blocked, so it is no boundary cell.
                _ => match grid.blocked_depth(iu, ju) {
                    Some(depth) if depth.is_finite() => (depth - core::f64::consts::SQRT_2 - 1e-9).ceil().max(1.0) as i64,
                    _ => i64::MAX / 4,
                },
            }
        } else {
            1
        }
    };
    for r in start..=max_ring {
        // Every cell of ring r is at least (r - 1) cells from c.
        if let Some(b) = best {
            if (r - 1) as f64 * res > b.dist {
                break;
            }
        }
        if (r - 1) as f64 * res > radius {
            break;
        }
        let (i0, i1) = (centre.0 - r, centre.0 + r);
        let (j0, j1) = (centre.1 - r, centre.1 + r);
        // Bottom and top rows (full width), then left and right columns (without corners).
        let rows = [j0, j1];
        for &j in &rows[..if r == 0 { 1 } else { 2 }] {
            if j < 0 || j >= h {
                continue;
            }
            let mut i = i0.max(0);
            while i <= i1.min(w - 1) {
                i += visit(i, j, &mut best);
            }
        }
        if r > 0 {
            for i in [i0, i1] {
                if i < 0 || i >= w {
                    continue;
                }
                let mut j = (j0 + 1).max(0);
                while j <= (j1 - 1).min(h - 1) {
                    j += visit(i, j, &mut best);
                }
            }
        }
    }
    best
}

fn cell_corners(grid: &OccupancyGrid, i: usize, j: usize) -> [[f64; 2]; 4] {
    let r = grid.resolution();
    let (x0, y0) = (i as f64 * r, j as f64 * r);
    [grid.map_to_world(x0, y0), grid.map_to_world(x0 + r, y0), grid.map_to_world(x0, y0 + r), grid.map_to_world(x0 + r, y0 + r)]
}

fn unit(v: [f64; 2]) -> Option<[f64; 2]> {
    let n = v[0].hypot(v[1]);
    (n > 1e-12).then(|| [v[0] / n, v[1] / n])
}
