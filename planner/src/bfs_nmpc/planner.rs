//! Breadth-first-search local planner on the inflated occupancy grid (Wang et al. 2018, as
//! used by the BFS + NMPC baseline of the paper, section IV-B).
//!
//! Each plan works on a square window of the static map centred on the ego:
//! 1. **Inflation.** A cell is blocked when its centre is closer than
//!    `R = footprint_radius + margin` (+ half a cell, see [`BfsSettings::inflation_radius`])
//!    to the centre of a blocked map cell (exact Euclidean distance transform of
//!    [`OccupancyGrid`], precomputed once for the whole map), or lies outside the map.
//! 2. **Other vessels.** BFS plans in a static world, so every observed vessel is rasterised
//!    into the window at its *current* position as its hull ellipse
//!    ([`ObservedVessel::ellipse_axes`]) with both semi-axes grown by the same `R` — the same
//!    ellipse RA-MPCC's collision constraint uses (`a_o + r_disc + 0.2` per disc, the discs
//!    being at most 0.3 m from the hull centre).
//! 3. **Search.** Breadth-first search from the ego's cell, 8-connected (or 4-connected) with
//!    unit cost per move, so the path is a shortest path in cell steps; a diagonal move is only
//!    allowed when both orthogonal cells it passes are free (no corner cutting). The goal is
//!    the first free candidate of a list (the caller passes points of the global path from the
//!    look-ahead point back towards the ego). When the ego's own cell is blocked the search
//!    starts from the Euclidean-nearest free cell; when the goal cannot be reached the path
//!    ends at the reached cell closest to it.
//! 4. **Smoothing.** Greedy line-of-sight shortcutting on the same inflated window: from each
//!    kept vertex, advance along the raw path while the straight segment stays on free cells
//!    (sampled every quarter cell).
//!
//! All buffers are sized for the window in [`BfsPlanner::new`] and reused by every plan.

use std::sync::Arc;

use thiserror::Error;

use crate::map::OccupancyGrid;
use crate::vessel;
use crate::world::ObservedVessel;

/// Neighbourhood of a cell in the search.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Connectivity {
    /// Up, down, left, right.
    Four,
    /// The four above plus the diagonals (unit cost each: path length in cell steps).
    #[default]
    Eight,
}

/// Settings of the BFS local planner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BfsSettings {
    /// Neighbourhood of the search.
    pub connectivity: Connectivity,
    /// Side of the square search window centred on the ego [m].
    pub window_size: f64,
    /// Radius of the circle around the hull centre that covers the ego's footprint [m]: the
    /// farthest point of the three discs, 0.3 + r_disc.
    pub footprint_radius: f64,
    /// Extra clearance [m] (RA-MPCC's collision constraints use 0.2 m).
    pub margin: f64,
}

impl Default for BfsSettings {
    fn default() -> Self {
        Self {
            connectivity: Connectivity::Eight,
            window_size: 50.0,
            footprint_radius: vessel::DISC_OFFSETS[2] + vessel::R_DISC,
            margin: 0.2,
        }
    }
}

impl BfsSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), PlannerError> {
        if !(self.window_size.is_finite() && self.window_size > 0.0) {
            return Err(PlannerError::InvalidSettings("window_size must be finite and > 0"));
        }
        if !(self.footprint_radius.is_finite() && self.footprint_radius >= 0.0) {
            return Err(PlannerError::InvalidSettings("footprint_radius must be finite and >= 0"));
        }
        if !(self.margin.is_finite() && self.margin >= 0.0) {
            return Err(PlannerError::InvalidSettings("margin must be finite and >= 0"));
        }
        Ok(())
    }

    /// Inflation radius R = footprint_radius + margin applied to vessels [m].
    pub fn vessel_inflation(&self) -> f64 {
        self.footprint_radius + self.margin
    }

    /// Threshold on the centre-to-centre distance transform for static cells at resolution
    /// `res`: R + res / 2, since a blocked cell extends half a cell beyond its centre.
    pub fn inflation_radius(&self, res: f64) -> f64 {
        self.vessel_inflation() + 0.5 * res
    }
}

/// Hard failures of the planner (bad settings or input); an unreachable goal is an outcome.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlannerError {
    /// A settings field is out of range.
    #[error("invalid BFS settings: {0}")]
    InvalidSettings(&'static str),
    /// The window would not fit the cell index type.
    #[error("BFS window of {0} x {0} cells is too large")]
    WindowTooLarge(usize),
    /// The start position is NaN or infinite.
    #[error("BFS start position is not finite: [{0}, {1}]")]
    NonFiniteStart(f64, f64),
    /// No free cell at all in the window around the ego.
    #[error("no free cell in the {0} m BFS window around the ego")]
    NoFreeCell(f64),
}

/// How a plan ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanOutcome {
    /// The path ends at the first goal candidate.
    Reached,
    /// The first candidate was blocked or outside the window; the path ends at a later
    /// (free) candidate.
    GoalBlocked,
    /// No free candidate could be reached; the path ends at the reached cell closest to the
    /// first free candidate (or to the first candidate if all are blocked).
    Unreachable,
}

/// Summary of the last plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanReport {
    /// How the plan ended.
    pub outcome: PlanOutcome,
    /// Index of the goal candidate used (`None` when unreachable / all blocked).
    pub goal_index: Option<usize>,
    /// The ego's cell was blocked and the search started from the nearest free cell.
    pub start_shifted: bool,
    /// Length of the raw path in cell steps.
    pub steps: usize,
    /// Cells expanded by the search.
    pub expanded: usize,
    /// Length of the smoothed path [m].
    pub length: f64,
}

/// Sentinel of `parent`: not reached.
const UNVISITED: u32 = u32::MAX;
/// Line-of-sight samples per cell.
const LOS_SAMPLES_PER_CELL: f64 = 4.0;

/// The BFS local planner with its reusable buffers.
#[derive(Debug, Clone)]
pub struct BfsPlanner {
    settings: BfsSettings,
    map: Arc<OccupancyGrid>,
    /// Inflated static map, whole grid, `j * width + i`.
    static_blocked: Vec<bool>,
    /// Window side in cells (odd).
    side: usize,
    /// Map cell index of the window's cell (0, 0).
    i0: i64,
    j0: i64,
    /// Inflated window (static + vessels), `wj * side + wi`.
    blocked: Vec<bool>,
    /// BFS predecessor (window index) or UNVISITED.
    parent: Vec<u32>,
    /// BFS FIFO (each cell is pushed at most once, so a plain vector with a head index).
    queue: Vec<u32>,
    /// Raw path, window indices, start to goal.
    cells: Vec<u32>,
    /// Raw path in world coordinates.
    raw: Vec<[f64; 2]>,
    /// Smoothed path in world coordinates.
    smoothed: Vec<[f64; 2]>,
    report: PlanReport,
}

impl BfsPlanner {
    /// Planner on `map`: precomputes the inflated static map and sizes every buffer.
    pub fn new(map: Arc<OccupancyGrid>, settings: BfsSettings) -> Result<Self, PlannerError> {
        settings.validate()?;
        let res = map.resolution();
        let half = (0.5 * settings.window_size / res).ceil() as usize;
        let side = 2 * half + 1;
        if side.checked_mul(side).is_none_or(|n| n >= UNVISITED as usize) {
            return Err(PlannerError::WindowTooLarge(side));
        }
        let threshold = settings.inflation_radius(res);
        let (w, h) = (map.width(), map.height());
        let mut static_blocked = vec![false; w * h];
        for j in 0..h {
            for i in 0..w {
                // None: the map has no blocked cell at all, so nothing inside it is blocked.
                static_blocked[j * w + i] = map.cell_distance(i, j).is_some_and(|d| d < threshold);
            }
        }
        let n = side * side;
        Ok(Self {
            settings,
            map,
            static_blocked,
            side,
            i0: 0,
            j0: 0,
            blocked: vec![true; n],
            parent: vec![UNVISITED; n],
            queue: Vec::with_capacity(n),
            cells: Vec::with_capacity(4 * side),
            raw: Vec::with_capacity(4 * side),
            smoothed: Vec::with_capacity(4 * side),
            report: PlanReport { outcome: PlanOutcome::Unreachable, goal_index: None, start_shifted: false, steps: 0, expanded: 0, length: 0.0 },
        })
    }

    /// Settings.
    pub fn settings(&self) -> &BfsSettings {
        &self.settings
    }
    /// The static map.
    pub fn map(&self) -> &OccupancyGrid {
        &self.map
    }
    /// Report of the last plan.
    pub fn report(&self) -> &PlanReport {
        &self.report
    }
    /// Smoothed path of the last plan (world coordinates, starts at the ego position).
    pub fn path(&self) -> &[[f64; 2]] {
        &self.smoothed
    }
    /// Raw BFS path of the last plan (ego position, then cell centres).
    pub fn raw_path(&self) -> &[[f64; 2]] {
        &self.raw
    }
    /// Window side in cells.
    pub fn window_cells(&self) -> usize {
        self.side
    }

    /// Whether the world point is blocked in the current window (static inflation plus the
    /// vessels of the last plan); outside the window counts as blocked.
    pub fn is_blocked(&self, p: [f64; 2]) -> bool {
        self.window_index(p).is_none_or(|k| self.blocked[k])
    }

    /// Whether the world point is blocked in the inflated static map (no vessels).
    pub fn is_statically_blocked(&self, p: [f64; 2]) -> bool {
        match self.map.world_to_cell(p[0], p[1]) {
            Some((i, j)) => self.static_blocked[j * self.map.width() + i],
            None => true,
        }
    }

    /// Plans from `start` to the first free, reachable point of `goal_candidates` (ordered by
    /// preference: the look-ahead point first, then points of the global path before it),
    /// treating `others` as static obstacles at their current pose.
    pub fn plan(&mut self, start: [f64; 2], goal_candidates: &[[f64; 2]], others: &[ObservedVessel]) -> Result<&PlanReport, PlannerError> {
        if !(start[0].is_finite() && start[1].is_finite()) {
            return Err(PlannerError::NonFiniteStart(start[0], start[1]));
        }
        let (ci, cj) = self.map.world_to_cell_unbounded(start[0], start[1]).ok_or(PlannerError::NonFiniteStart(start[0], start[1]))?;
        let half = (self.side / 2) as i64;
        self.i0 = ci - half;
        self.j0 = cj - half;
        self.fill_window(others);
        let start_cell = (half as usize) * self.side + half as usize;

        let (from, start_shifted) = if self.blocked[start_cell] {
            (self.nearest_free(start_cell).ok_or(PlannerError::NoFreeCell(self.settings.window_size))?, true)
        } else {
            (start_cell, false)
        };

        // Goal: the first candidate on a free window cell.
        let mut goal = None;
        for (n, p) in goal_candidates.iter().enumerate() {
            if let Some(k) = self.window_index(*p) {
                if !self.blocked[k] {
                    goal = Some((n, k));
                    break;
                }
            }
        }
        // Target for the closest-cell fallback: the free goal, else the first candidate.
        let aim = match (goal, goal_candidates.first()) {
            (Some((_, k)), _) => Some(self.cell_coords(k)),
            (None, Some(p)) => self.map.world_to_cell_unbounded(p[0], p[1]).map(|(i, j)| (i - self.i0, j - self.j0)),
            (None, None) => None,
        };
        let (end, expanded) = self.search(from, goal.map(|(_, k)| k), aim);
        let reached = goal.is_some_and(|(_, k)| k == end);

        // Raw path: parents back from the end cell.
        self.cells.clear();
        let mut k = end;
        loop {
            self.cells.push(k as u32);
            let p = self.parent[k] as usize;
            if p == k {
                break;
            }
            k = p;
        }
        self.cells.reverse();
        self.raw.clear();
        self.raw.push(start);
        for n in 0..self.cells.len() {
            let k = self.cells[n] as usize;
            let c = self.window_cell_centre(k);
            // The ego's own (free) cell is represented by the ego position itself.
            if n != 0 || start_shifted {
                self.raw.push(c);
            }
        }
        if let (true, Some((n, _))) = (reached, goal) {
            // The exact goal point lies in the goal cell, which is free.
            if self.raw.len() > 1 {
                if let Some(last) = self.raw.last_mut() {
                    *last = goal_candidates[n];
                }
            } else {
                self.raw.push(goal_candidates[n]);
            }
        }
        self.smooth(start_shifted);
        let length = self.smoothed.windows(2).map(|w| dist(w[0], w[1])).sum();
        self.report = PlanReport {
            outcome: match goal {
                Some((0, _)) if reached => PlanOutcome::Reached,
                Some(_) if reached => PlanOutcome::GoalBlocked,
                _ => PlanOutcome::Unreachable,
            },
            goal_index: if reached { goal.map(|(n, _)| n) } else { None },
            start_shifted,
            steps: self.cells.len().saturating_sub(1),
            expanded,
            length,
        };
        Ok(&self.report)
    }

    /// Copies the inflated static map into the window and rasterises the vessels.
    fn fill_window(&mut self, others: &[ObservedVessel]) {
        let (w, h) = (self.map.width() as i64, self.map.height() as i64);
        let side = self.side;
        for wj in 0..side {
            let mj = self.j0 + wj as i64;
            let row = &mut self.blocked[wj * side..(wj + 1) * side];
            if mj < 0 || mj >= h {
                row.fill(true);
                continue;
            }
            for (wi, b) in row.iter_mut().enumerate() {
                let mi = self.i0 + wi as i64;
                *b = mi < 0 || mi >= w || self.static_blocked[(mj * w + mi) as usize];
            }
        }
        let grow = self.settings.vessel_inflation();
        let res = self.map.resolution();
        for o in others {
            if ![o.x, o.y, o.heading, o.length, o.width].iter().all(|v| v.is_finite()) {
                continue;
            }
            let (a, b) = o.ellipse_axes();
            let (a, b) = (a.max(0.0) + grow, b.max(0.0) + grow);
            let Some((oi, oj)) = self.map.world_to_cell_unbounded(o.x, o.y) else { continue };
            // Rotation-invariant bounding square of the ellipse in cells.
            let r = (a.max(b) / res).ceil() as i64 + 1;
            let (s, c) = o.heading.sin_cos();
            let wi_lo = (oi - r - self.i0).max(0);
            let wi_hi = (oi + r - self.i0).min(side as i64 - 1);
            let wj_lo = (oj - r - self.j0).max(0);
            let wj_hi = (oj + r - self.j0).min(side as i64 - 1);
            for wj in wj_lo..=wj_hi {
                for wi in wi_lo..=wi_hi {
                    let k = wj as usize * side + wi as usize;
                    let p = self.window_cell_centre(k);
                    let (dx, dy) = (p[0] - o.x, p[1] - o.y);
                    // Cell centre in the vessel frame (x along its heading).
                    let (ex, ey) = (c * dx + s * dy, -s * dx + c * dy);
                    if (ex / a).powi(2) + (ey / b).powi(2) <= 1.0 {
                        self.blocked[k] = true;
                    }
                }
            }
        }
    }

    /// Euclidean-nearest free window cell to `k` (scanning square rings outwards).
    fn nearest_free(&self, k: usize) -> Option<usize> {
        let side = self.side as i64;
        let (ci, cj) = ((k % self.side) as i64, (k / self.side) as i64);
        let mut best: Option<(i64, usize)> = None;
        for r in 1..side {
            // Every cell of ring r is at least r cells away: stop once that exceeds the best.
            if best.is_some_and(|(d2, _)| r * r > d2) {
                break;
            }
            for dj in -r..=r {
                let step = if dj == -r || dj == r { 1 } else { 2 * r };
                let mut di = -r;
                while di <= r {
                    let (i, j) = (ci + di, cj + dj);
                    if i >= 0 && j >= 0 && i < side && j < side {
                        let kk = (j * side + i) as usize;
                        let d2 = di * di + dj * dj;
                        if !self.blocked[kk] && best.is_none_or(|(b, _)| d2 < b) {
                            best = Some((d2, kk));
                        }
                    }
                    di += step;
                }
            }
        }
        best.map(|(_, kk)| kk)
    }

    /// Breadth-first search from `from`; stops at `goal`. Returns the end cell (the goal if
    /// reached, else the reached cell closest to `aim`, else `from`) and the expansions.
    fn search(&mut self, from: usize, goal: Option<usize>, aim: Option<(i64, i64)>) -> (usize, usize) {
        self.parent.fill(UNVISITED);
        self.queue.clear();
        self.parent[from] = from as u32;
        self.queue.push(from as u32);
        let side = self.side as i64;
        let eight = self.settings.connectivity == Connectivity::Eight;
        let d2_to_aim = |k: usize| {
            aim.map_or(0, |(ai, aj)| {
                let (i, j) = ((k as i64) % side, (k as i64) / side);
                (i - ai).pow(2) + (j - aj).pow(2)
            })
        };
        let (mut closest, mut closest_d2) = (from, d2_to_aim(from));
        let mut head = 0;
        while head < self.queue.len() {
            let k = self.queue[head] as usize;
            head += 1;
            if Some(k) == goal {
                return (k, head);
            }
            let d2 = d2_to_aim(k);
            if d2 < closest_d2 {
                closest = k;
                closest_d2 = d2;
            }
            let (i, j) = ((k as i64) % side, (k as i64) / side);
            // Orthogonal moves first, so ties prefer straight steps.
            const MOVES: [(i64, i64); 8] = [(1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1)];
            let n_moves = if eight { 8 } else { 4 };
            for &(di, dj) in &MOVES[..n_moves] {
                let (ni, nj) = (i + di, j + dj);
                if ni < 0 || nj < 0 || ni >= side || nj >= side {
                    continue;
                }
                let nk = (nj * side + ni) as usize;
                if self.blocked[nk] || self.parent[nk] != UNVISITED {
                    continue;
                }
                if di != 0 && dj != 0 {
                    // No corner cutting: both cells the diagonal passes must be free.
                    let (a, b) = ((j * side + ni) as usize, (nj * side + i) as usize);
                    if self.blocked[a] || self.blocked[b] {
                        continue;
                    }
                }
                self.parent[nk] = k as u32;
                self.queue.push(nk as u32);
            }
        }
        (closest, head)
    }

    /// Greedy line-of-sight shortcutting of `raw` into `smoothed`. When the start was moved
    /// off a blocked cell, the first segment (ego -> free cell) is kept as it is.
    fn smooth(&mut self, start_shifted: bool) {
        self.smoothed.clear();
        let n = self.raw.len();
        if n == 0 {
            return;
        }
        self.smoothed.push(self.raw[0]);
        let mut i = 0;
        if start_shifted && n > 1 {
            self.smoothed.push(self.raw[1]);
            i = 1;
        }
        while i + 1 < n {
            let mut j = i + 1;
            while j + 1 < n && self.line_of_sight(self.raw[i], self.raw[j + 1]) {
                j += 1;
            }
            self.smoothed.push(self.raw[j]);
            i = j;
        }
    }

    /// Whether the segment a-b stays on free window cells (sampled every quarter cell).
    fn line_of_sight(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let res = self.map.resolution();
        let n = ((dist(a, b) / res * LOS_SAMPLES_PER_CELL).ceil() as usize).max(1);
        (0..=n).all(|m| {
            let t = m as f64 / n as f64;
            !self.is_blocked([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])])
        })
    }

    fn window_index(&self, p: [f64; 2]) -> Option<usize> {
        let (i, j) = self.map.world_to_cell_unbounded(p[0], p[1])?;
        let (wi, wj) = (i - self.i0, j - self.j0);
        let side = self.side as i64;
        (wi >= 0 && wj >= 0 && wi < side && wj < side).then(|| (wj * side + wi) as usize)
    }

    fn cell_coords(&self, k: usize) -> (i64, i64) {
        ((k % self.side) as i64, (k / self.side) as i64)
    }

    fn window_cell_centre(&self, k: usize) -> [f64; 2] {
        let (wi, wj) = self.cell_coords(k);
        let res = self.map.resolution();
        self.map.map_to_world(((self.i0 + wi) as f64 + 0.5) * res, ((self.j0 + wj) as f64 + 0.5) * res)
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}
