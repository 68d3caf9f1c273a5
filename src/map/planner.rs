//! A grid planner for pipeline-run: the robot's route from where it is to where the
//! localizer puts the fall (the paper's navigation stage, run on the nav2 map).
//!
//! - Obstacles: cells with occupancy ≥ `lethal_threshold` (nav2's static layer default 100),
//!   and unknown cells (−1) unless `allow_unknown`.
//! - Inflation: every cell whose centre lies within `inflation_radius_m` of an obstacle cell's
//!   centre is blocked too (the robot's radius plus a margin).
//! - The goal snaps to the nearest unblocked cell (Euclidean distance between cell centres;
//!   ties go to the lowest row, then column, of the image); a start on an inflated cell is
//!   allowed (a robot next to a wall must be able to leave), a start on an obstacle is not.
//! - A*: 8-connected, octile costs (1 and √2 cells), no corner cutting (a diagonal step needs
//!   both side cells free), the octile distance as heuristic (consistent, so the path is
//!   shortest). Ties are broken by index, so the same map gives the same path.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use serde::Serialize;

use super::{OCC_GRID_UNKNOWN, OccupancyGrid, Pixel};

#[derive(Debug, Clone, Serialize)]
pub struct PlannerConfig {
    pub inflation_radius_m: f64,
    pub lethal_threshold: i8,
    pub allow_unknown: bool,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            inflation_radius_m: 0.2,
            lethal_threshold: 100,
            allow_unknown: false,
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("the start ({x:.3}, {y:.3}) lies outside the map")]
    StartOutside { x: f64, y: f64 },
    #[error("the goal ({x:.3}, {y:.3}) lies outside the map")]
    GoalOutside { x: f64, y: f64 },
    #[error("the start ({x:.3}, {y:.3}) is on an obstacle")]
    StartBlocked { x: f64, y: f64 },
    #[error("the map has no free cell after inflating obstacles by {radius_m} m")]
    NoFreeCell { radius_m: f64 },
    #[error("no path from the start to the goal ({x:.3}, {y:.3})")]
    Unreachable { x: f64, y: f64 },
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    /// Image pixels from start to goal.
    pub cells: Vec<Pixel>,
    /// Their centres in world coordinates.
    pub waypoints: Vec<(f64, f64)>,
    /// Path length along the cell centres, metres.
    pub length_m: f64,
    /// Where the goal was moved to (cell centre), and how far.
    pub goal: (f64, f64),
    pub goal_snap_m: f64,
}

/// Which cells the robot may not enter: obstacles, and (`inflated`) cells near them.
#[derive(Debug, Clone)]
pub struct Blocked {
    width: usize,
    height: usize,
    obstacle: Vec<bool>,
    inflated: Vec<bool>,
}

impl Blocked {
    /// Indexed like the image: `row * width + col`, row 0 at the top.
    pub fn new(grid: &OccupancyGrid, cfg: &PlannerConfig) -> Self {
        let (w, h) = (grid.width, grid.height);
        let mut obstacle = vec![false; w * h];
        for row in 0..h {
            for col in 0..w {
                let v = grid.data[(h - 1 - row) * w + col];
                obstacle[row * w + col] = if v == OCC_GRID_UNKNOWN {
                    !cfg.allow_unknown
                } else {
                    v >= cfg.lethal_threshold
                };
            }
        }
        let mut inflated = obstacle.clone();
        let r = (cfg.inflation_radius_m.max(0.0) / grid.resolution).max(0.0);
        let reach = r.floor() as i64;
        if reach > 0 {
            for row in 0..h as i64 {
                for col in 0..w as i64 {
                    if !obstacle[(row * w as i64 + col) as usize] {
                        continue;
                    }
                    // Only obstacle cells on a boundary can inflate anything new.
                    let interior = [(0, 1), (0, -1), (1, 0), (-1, 0)].iter().all(|(dr, dc)| {
                        let (rr, cc) = (row + dr, col + dc);
                        rr < 0
                            || cc < 0
                            || rr >= h as i64
                            || cc >= w as i64
                            || obstacle[(rr * w as i64 + cc) as usize]
                    });
                    if interior {
                        continue;
                    }
                    for dr in -reach..=reach {
                        for dc in -reach..=reach {
                            if ((dr * dr + dc * dc) as f64).sqrt() > r {
                                continue;
                            }
                            let (rr, cc) = (row + dr, col + dc);
                            if rr >= 0 && cc >= 0 && rr < h as i64 && cc < w as i64 {
                                inflated[(rr * w as i64 + cc) as usize] = true;
                            }
                        }
                    }
                }
            }
        }
        Self {
            width: w,
            height: h,
            obstacle,
            inflated,
        }
    }

    pub fn is_blocked(&self, p: Pixel) -> bool {
        self.inflated[p.row as usize * self.width + p.col as usize]
    }

    /// The nearest unblocked cell to `p` (itself if free).
    pub fn nearest_free(&self, p: Pixel) -> Option<Pixel> {
        let mut best: Option<(i64, Pixel)> = None;
        for row in 0..self.height as i64 {
            for col in 0..self.width as i64 {
                if self.inflated[row as usize * self.width + col as usize] {
                    continue;
                }
                let d = (row - p.row).pow(2) + (col - p.col).pow(2);
                if best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, Pixel { col, row }));
                }
            }
        }
        best.map(|(_, q)| q)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Open {
    f: f64,
    g: f64,
    index: usize,
}

impl Eq for Open {}

impl Ord for Open {
    // BinaryHeap is a max-heap: the smallest f (then the largest g, then the smallest index)
    // must compare greatest.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .f
            .total_cmp(&self.f)
            .then(self.g.total_cmp(&other.g))
            .then(other.index.cmp(&self.index))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

fn octile(a: Pixel, b: Pixel) -> f64 {
    let dx = (a.col - b.col).abs() as f64;
    let dy = (a.row - b.row).abs() as f64;
    dx.max(dy) + (std::f64::consts::SQRT_2 - 1.0) * dx.min(dy)
}

/// Plans from `start` to `goal` (world metres).
pub fn plan(
    grid: &OccupancyGrid,
    start: (f64, f64),
    goal: (f64, f64),
    cfg: &PlannerConfig,
) -> Result<Plan, PlanError> {
    let s = grid.world_to_pixel(start.0, start.1);
    if !grid.contains(s) {
        return Err(PlanError::StartOutside {
            x: start.0,
            y: start.1,
        });
    }
    let g0 = grid.world_to_pixel(goal.0, goal.1);
    if !grid.contains(g0) {
        return Err(PlanError::GoalOutside {
            x: goal.0,
            y: goal.1,
        });
    }
    let blocked = Blocked::new(grid, cfg);
    let w = grid.width;
    if blocked.obstacle[s.row as usize * w + s.col as usize] {
        return Err(PlanError::StartBlocked {
            x: start.0,
            y: start.1,
        });
    }
    let g = blocked.nearest_free(g0).ok_or(PlanError::NoFreeCell {
        radius_m: cfg.inflation_radius_m,
    })?;
    let goal_world = grid.pixel_to_world(g);
    let goal_snap_m =
        ((g.col - g0.col).pow(2) as f64 + (g.row - g0.row).pow(2) as f64).sqrt() * grid.resolution;

    let n = w * grid.height;
    let idx = |p: Pixel| p.row as usize * w + p.col as usize;
    let mut best_g = vec![f64::INFINITY; n];
    let mut parent = vec![usize::MAX; n];
    let mut heap = BinaryHeap::new();
    best_g[idx(s)] = 0.0;
    heap.push(Open {
        f: octile(s, g),
        g: 0.0,
        index: idx(s),
    });
    let passable = |row: i64, col: i64| {
        row >= 0
            && col >= 0
            && (row as usize) < grid.height
            && (col as usize) < w
            && !blocked.inflated[row as usize * w + col as usize]
    };
    let goal_index = idx(g);
    let mut reached = false;
    while let Some(Open { g: cost, index, .. }) = heap.pop() {
        if cost > best_g[index] {
            continue;
        }
        if index == goal_index {
            reached = true;
            break;
        }
        let (row, col) = ((index / w) as i64, (index % w) as i64);
        for (dr, dc) in [
            (-1, 0),
            (1, 0),
            (0, -1),
            (0, 1),
            (-1, -1),
            (-1, 1),
            (1, -1),
            (1, 1),
        ] {
            let (rr, cc) = (row + dr, col + dc);
            if !passable(rr, cc) {
                continue;
            }
            let diagonal = dr != 0 && dc != 0;
            if diagonal && !(passable(row + dr, col) && passable(row, col + dc)) {
                continue;
            }
            let step = if diagonal {
                std::f64::consts::SQRT_2
            } else {
                1.0
            };
            let k = rr as usize * w + cc as usize;
            let ng = cost + step;
            if ng < best_g[k] {
                best_g[k] = ng;
                parent[k] = index;
                let p = Pixel { col: cc, row: rr };
                heap.push(Open {
                    f: ng + octile(p, g),
                    g: ng,
                    index: k,
                });
            }
        }
    }
    if !reached {
        return Err(PlanError::Unreachable {
            x: goal_world.0,
            y: goal_world.1,
        });
    }
    let mut cells = vec![g];
    let mut k = goal_index;
    while k != idx(s) {
        k = parent[k];
        cells.push(Pixel {
            col: (k % w) as i64,
            row: (k / w) as i64,
        });
    }
    cells.reverse();
    let waypoints = cells.iter().map(|&p| grid.pixel_to_world(p)).collect();
    Ok(Plan {
        cells,
        waypoints,
        length_m: best_g[goal_index] * grid.resolution,
        goal: goal_world,
        goal_snap_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{OCC_GRID_FREE, OCC_GRID_OCCUPIED};

    /// A grid from text rows (top row first): '.' free, '#' occupied, '?' unknown.
    fn grid(rows: &[&str], res: f64) -> OccupancyGrid {
        let h = rows.len();
        let w = rows[0].len();
        let mut data = vec![OCC_GRID_FREE; w * h];
        for (r, line) in rows.iter().enumerate() {
            for (c, ch) in line.chars().enumerate() {
                data[(h - 1 - r) * w + c] = match ch {
                    '#' => OCC_GRID_OCCUPIED,
                    '?' => OCC_GRID_UNKNOWN,
                    _ => OCC_GRID_FREE,
                };
            }
        }
        OccupancyGrid {
            width: w,
            height: h,
            resolution: res,
            origin: [0.0, 0.0, 0.0],
            data,
        }
    }

    fn centre(g: &OccupancyGrid, col: i64, row: i64) -> (f64, f64) {
        g.pixel_to_world(Pixel { col, row })
    }

    fn no_inflation() -> PlannerConfig {
        PlannerConfig {
            inflation_radius_m: 0.0,
            ..Default::default()
        }
    }

    #[test]
    fn open_grid_path_is_octile_length() {
        let g = grid(&[".....", ".....", ".....", "....."], 0.5);
        let p = plan(&g, centre(&g, 0, 3), centre(&g, 4, 0), &no_inflation()).unwrap();
        // 3 diagonal steps and 1 straight step.
        let expected = (3.0 * std::f64::consts::SQRT_2 + 1.0) * 0.5;
        assert!((p.length_m - expected).abs() < 1e-12, "{}", p.length_m);
        assert_eq!(p.cells.first(), Some(&Pixel { col: 0, row: 3 }));
        assert_eq!(p.cells.last(), Some(&Pixel { col: 4, row: 0 }));
        assert_eq!(p.goal_snap_m, 0.0);
    }

    #[test]
    fn goes_around_a_wall_without_cutting_corners() {
        let g = grid(&[".....", ".###.", ".#...", ".#..."], 1.0);
        let p = plan(&g, centre(&g, 0, 3), centre(&g, 2, 3), &no_inflation()).unwrap();
        // Up the left column (3), along the top row (4), down the right column to row 2 (2),
        // then one diagonal and one straight step; every diagonal past a wall corner is
        // forbidden.
        let expected = 10.0 + std::f64::consts::SQRT_2;
        assert!((p.length_m - expected).abs() < 1e-12, "{}", p.length_m);
        for c in &p.cells {
            assert_ne!(g.at_pixel(*c), Some(OCC_GRID_OCCUPIED));
        }
    }

    #[test]
    fn goal_in_an_obstacle_snaps_to_the_nearest_free_cell() {
        let g = grid(&["......", "...###", "...###", "...###"], 1.0);
        let p = plan(&g, centre(&g, 0, 3), centre(&g, 5, 3), &no_inflation()).unwrap();
        // (5, 3) is inside the block; the nearest free cells are (5, 0) and (2, 3), both 3
        // cells away; the one in the lower image row index wins.
        assert_eq!(p.cells.last(), Some(&Pixel { col: 5, row: 0 }));
        assert!((p.goal_snap_m - 3.0).abs() < 1e-12);
    }

    #[test]
    fn inflation_blocks_cells_near_walls() {
        let g = grid(&["#....", ".....", "....."], 1.0);
        let cfg = PlannerConfig {
            inflation_radius_m: 1.0,
            ..Default::default()
        };
        let b = Blocked::new(&g, &cfg);
        assert!(b.is_blocked(Pixel { col: 1, row: 0 }));
        assert!(b.is_blocked(Pixel { col: 0, row: 1 }));
        // √2 > 1: the diagonal neighbour stays free.
        assert!(!b.is_blocked(Pixel { col: 1, row: 1 }));
    }

    #[test]
    fn unreachable_goal_is_an_error() {
        let g = grid(&["..#..", "..#..", "..#.."], 1.0);
        let e = plan(&g, centre(&g, 0, 0), centre(&g, 4, 2), &no_inflation()).unwrap_err();
        assert!(matches!(e, PlanError::Unreachable { .. }), "{e}");
    }

    #[test]
    fn start_outside_or_on_an_obstacle_is_an_error() {
        let g = grid(&["#....", "....."], 1.0);
        let e = plan(&g, (-0.5, 0.5), centre(&g, 4, 1), &no_inflation()).unwrap_err();
        assert!(matches!(e, PlanError::StartOutside { .. }), "{e}");
        let e = plan(&g, centre(&g, 0, 1), (9.0, 9.0), &no_inflation()).unwrap_err();
        assert!(matches!(e, PlanError::GoalOutside { .. }), "{e}");
        let e = plan(&g, centre(&g, 0, 0), centre(&g, 4, 1), &no_inflation()).unwrap_err();
        assert!(matches!(e, PlanError::StartBlocked { .. }), "{e}");
    }

    #[test]
    fn unknown_cells_block_unless_allowed() {
        let g = grid(&["..?..", "..?..", "..?.."], 1.0);
        assert!(plan(&g, centre(&g, 0, 0), centre(&g, 4, 0), &no_inflation()).is_err());
        let cfg = PlannerConfig {
            allow_unknown: true,
            ..no_inflation()
        };
        let p = plan(&g, centre(&g, 0, 0), centre(&g, 4, 0), &cfg).unwrap();
        assert!((p.length_m - 4.0).abs() < 1e-12);
    }

    #[test]
    fn plans_across_the_real_turtlebot3_world() {
        let yaml = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../shared/data/maps/turtlebot3/turtlebot3_navigation2/map/map.yaml");
        let m = crate::map::load(&yaml).unwrap();
        // TurtleBot3 world: free space around the origin between the pillars.
        let p = plan(&m.grid, (-2.0, -0.5), (2.0, 0.5), &PlannerConfig::default()).unwrap();
        let straight = (4.0f64.powi(2) + 1.0).sqrt();
        assert!(p.length_m >= straight - 0.1, "{}", p.length_m);
        assert!(p.length_m < 3.0 * straight, "{}", p.length_m);
        let b = Blocked::new(&m.grid, &PlannerConfig::default());
        assert!(p.cells.iter().skip(1).all(|c| !b.is_blocked(*c)));
    }
}
