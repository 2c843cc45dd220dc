//! The global planner for local minima (docs/original-code.md §6.3): pick a frontier and get there.
//!
//! * [`plan_teleport`] — the authors' rule (the `paper` preset): closest frontier cell by straight-line
//!   distance, a random observed-free goal within ±11 voxels of it, a random yaw; the caller teleports.
//! * [`plan_drive`] — the default: the frontier closest *by path* through known free space (Dijkstra,
//!   8-connected, no corner cutting), a path to the free cell next to it, shortened by line-of-sight
//!   checks, ending facing the frontier. The robot drives it and the time and distance count.
//!
//! Both read frontiers on the observed map and put the robot only where its body fits: goals and
//! paths are checked on the robot's free space ([`crate::footprint::free_space`], the observed map
//! itself for a point robot). A robot with a body stops next to the frontier at the nearest cell its
//! disc fits in, and a frontier behind a gap narrower than the robot is not reachable.

mod incremental;

pub use incremental::{GlobalPlanner, PlannerStats, LOCAL_CLUSTER_MAX, MAX_KEPT_RADIUS_VOX};

use crate::frontier::{frontier_cells, frontier_cells_in_known, ReachableFrom};
use crate::grid::{Cell, CellRect, GridPose, OccupancyGrid};
use crate::sim::{is_safe, SegmentCheck};
use nalgebra::{Point2, Vector2};
use rand::{Rng, RngCore};
use std::f64::consts::TAU;

/// Parameters of the global planner (metres, as in the original's config).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GlobalParams {
    /// Frontier clusters smaller than this (cells) are ignored (3).
    pub min_frontier_cells: usize,
    /// Frontier cells closer than this to a rejected target are dropped with it (1 m).
    pub consolidation_radius_m: f64,
    /// Half-width of the square in which a teleport goal is sampled around the frontier (2 m → ±11 cells).
    pub goal_radius_m: f64,
}

impl Default for GlobalParams {
    fn default() -> Self {
        Self {
            min_frontier_cells: 3,
            consolidation_radius_m: 1.0,
            goal_radius_m: 2.0,
        }
    }
}

/// The authors' global move: returns the teleport goal, or `None` when no frontier is left (exploration
/// complete). The goal is a free cell of `free_space` (the robot's configuration space of `observed`).
///
/// The authors take the nearest frontier cell, drop the cells within the consolidation radius of it,
/// try 1000 random goals around it and, if none is free, go on with the nearest cell left. That is
/// the frontier cells in order of distance (ties in `frontier_cells`' order, as the authors' first
/// minimum), each skipped when it is within the radius of a target tried before: sorted once and
/// checked against the tried targets near it, `O(F log F)` in the F frontier cells instead of a scan
/// of the frontier per target; the frontier is found on the known part of the map
/// ([`frontier_cells_in_known`]). The targets, goals and random draws are the authors'.
pub fn plan_teleport(
    observed: &OccupancyGrid,
    free_space: &OccupancyGrid,
    pose: &GridPose,
    params: &GlobalParams,
    rng: &mut dyn RngCore,
) -> Option<GridPose> {
    let res = observed.resolution_m();
    let mut frontier = frontier_cells_in_known(
        observed,
        (pose.position.x, pose.position.y),
        ReachableFrom::FlooredCellPaperQuirk,
        params.min_frontier_cells,
    );
    let d2 = |c: &(usize, usize)| {
        (c.0 as f64 - pose.position.x).powi(2) + (c.1 as f64 - pose.position.y).powi(2)
    };
    // Stable: equally near cells keep their order, so the first of them is taken first.
    frontier.sort_by(|a, b| d2(a).total_cmp(&d2(b)));
    let range = (params.goal_radius_m / res) as i64 + 1;
    let mut tried = TriedTargets::new(params.consolidation_radius_m / res);
    for target in frontier {
        if tried.within_radius_of_one(target, res, params.consolidation_radius_m) {
            continue;
        }
        tried.insert(target);
        let yaw = rng.gen_range(0.0..TAU);
        for _ in 0..1000 {
            let gx = target.0 as i64 + rng.gen_range(-range..=range);
            let gy = target.1 as i64 + rng.gen_range(-range..=range);
            if free_space.get_checked(gx, gy) == Some(Cell::Free) {
                return Some(GridPose::new(Point2::new(gx as f64, gy as f64), yaw));
            }
        }
    }
    None
}

/// The frontier cells [`plan_teleport`] has tried as targets, bucketed in squares of the
/// consolidation radius (cells), so that a cell is checked against the targets of its own and the
/// eight neighbouring squares only: every target within the radius is in one of them.
struct TriedTargets {
    bucket_cells: f64,
    buckets: std::collections::HashMap<(i64, i64), Vec<(usize, usize)>>,
}

impl TriedTargets {
    /// No target yet; squares a cell wider than `radius_cells` (a radius that is not finite puts
    /// every target in one square).
    fn new(radius_cells: f64) -> Self {
        // One cell wider than the radius, so that no rounding of the distance test puts a target
        // within the radius two squares away.
        let bucket_cells = if radius_cells.is_finite() {
            radius_cells.max(0.0).ceil() + 1.0
        } else {
            f64::MAX
        };
        Self {
            bucket_cells,
            buckets: Default::default(),
        }
    }

    fn bucket(&self, c: (usize, usize)) -> (i64, i64) {
        (
            (c.0 as f64 / self.bucket_cells) as i64,
            (c.1 as f64 / self.bucket_cells) as i64,
        )
    }

    fn insert(&mut self, c: (usize, usize)) {
        let key = self.bucket(c);
        self.buckets.entry(key).or_default().push(c);
    }

    /// Whether `c` is closer than `radius_m` to a tried target, by the authors' test (distance in
    /// cells times the resolution `res`, in metres, below the radius).
    fn within_radius_of_one(&self, c: (usize, usize), res: f64, radius_m: f64) -> bool {
        let (bx, by) = self.bucket(c);
        (-1..=1).any(|dx| {
            (-1..=1).any(|dy| {
                self.buckets
                    .get(&(bx.saturating_add(dx), by.saturating_add(dy)))
                    .is_some_and(|targets| {
                        targets.iter().any(|t| {
                            let d = ((c.0 as f64 - t.0 as f64).powi(2)
                                + (c.1 as f64 - t.1 as f64).powi(2))
                            .sqrt();
                            // The authors keep a cell when `d · res >= radius` (so a radius
                            // that is not a number drops every cell).
                            !(d * res).ge(&radius_m)
                        })
                    })
            })
        })
    }
}

/// A path to drive: waypoints in grid coordinates (the first is the robot's position) and the heading
/// to take at the end.
#[derive(Clone, Debug, PartialEq)]
pub struct GlobalPath {
    /// Waypoints (grid coordinates), robot position first; consecutive points are safe straight segments.
    pub waypoints: Vec<Point2<f64>>,
    /// Heading at the goal, facing the frontier (rad).
    pub final_yaw_rad: f64,
    /// The frontier cell the path leads to.
    pub frontier_cell: (usize, usize),
}

impl GlobalPath {
    /// The poses to drive through (grid coordinates), one per straight segment: its end, heading
    /// along the segment, the last one facing the frontier. A path of one waypoint (already next to
    /// the frontier) is a single turn in place at that waypoint.
    pub fn legs(&self) -> Vec<GridPose> {
        let w = &self.waypoints;
        let n = w.len();
        if n <= 1 {
            return w
                .first()
                .map(|p| GridPose::new(*p, self.final_yaw_rad))
                .into_iter()
                .collect();
        }
        (1..n)
            .map(|k| {
                let delta = w[k] - w[k - 1];
                let yaw = if k + 1 == n || delta.norm() < 1e-9 {
                    self.final_yaw_rad
                } else {
                    delta.y.atan2(delta.x)
                };
                GridPose::new(w[k], yaw)
            })
            .collect()
    }

    /// The same path `offset` cells (whole numbers) further along the grid: a plan made on a
    /// crop of the map, in the map's coordinates.
    fn shifted(self, offset: Vector2<f64>) -> Self {
        let (ox, oy) = (offset.x as usize, offset.y as usize);
        Self {
            waypoints: self.waypoints.into_iter().map(|p| p + offset).collect(),
            final_yaw_rad: self.final_yaw_rad,
            frontier_cell: (self.frontier_cell.0 + ox, self.frontier_cell.1 + oy),
        }
    }

    /// Path length (voxels).
    pub fn length_vox(&self) -> f64 {
        self.waypoints
            .windows(2)
            .map(|w| (w[1] - w[0]).norm())
            .sum()
    }
}

const ORTHO: u32 = 10;
const DIAG: u32 = 14;

/// The default global move: the frontier nearest by path, and a collision-free path to it through known
/// free space. `None` when no frontier is reachable (exploration complete). Frontiers come from
/// `observed`; the path runs through free cells of `free_space` (the robot's configuration space
/// of `observed` for a disc of `radius_vox`, [`crate::footprint::free_space`]; `observed` itself
/// and 0 for a point robot) and ends at a free cell within one cell of the disc's reach of a
/// frontier cell (a point robot: a 4-neighbour of one).
pub fn plan_drive(
    observed: &OccupancyGrid,
    free_space: &OccupancyGrid,
    radius_vox: f64,
    pose: &GridPose,
    params: &GlobalParams,
    check: SegmentCheck,
) -> Option<GlobalPath> {
    let (nx, ny) = (observed.size_x(), observed.size_y());
    let frontier = frontier_cells(
        observed,
        (pose.position.x, pose.position.y),
        ReachableFrom::Cell,
        params.min_frontier_cells,
    );
    if frontier.is_empty() {
        return None;
    }
    if (free_space.size_x(), free_space.size_y()) != (nx, ny) {
        return None;
    }
    let mut is_frontier = vec![false; nx * ny];
    for &(x, y) in &frontier {
        is_frontier[observed.index(x, y)] = true;
    }
    let near = if has_body(radius_vox) {
        Near::Mask(crate::footprint::grow(
            &is_frontier,
            nx,
            ny,
            radius_vox + 1.0,
            false,
        ))
    } else {
        Near::Point
    };
    let frontier = FrontierView {
        is_frontier: &is_frontier,
        near,
    };
    plan_drive_on(
        observed,
        free_space,
        radius_vox,
        pose,
        &frontier,
        &mut Search::default(),
        check,
    )
}

/// Whether a radius (voxels) makes a body for the goal test (a disc's goals, not a point's).
fn has_body(radius_vox: f64) -> bool {
    radius_vox.is_finite() && radius_vox > 0.0
}

/// The frontier a global plan heads for, as masks over the grid: the frontier cells (their
/// clusters' minimum size applied; at least one) and the cells from which a disc's goal test may
/// find one.
pub(crate) struct FrontierView<'a> {
    /// Frontier cells (grid layout as [`OccupancyGrid::index`]).
    pub(crate) is_frontier: &'a [bool],
    /// Which cells come within reach of a frontier cell.
    pub(crate) near: Near<'a>,
}

/// The cells within `radius + 1` (square gap) of a frontier cell, where a disc's path may end.
pub(crate) enum Near<'a> {
    /// A point robot: its goals are the 4-neighbours of frontier cells.
    Point,
    /// A mask over the grid ([`crate::footprint::grow`] of the frontier).
    Mask(Vec<bool>),
    /// How many frontier cells reach each cell (0: none), kept up to date by a
    /// [`GlobalPlanner`].
    Counts(&'a [u16]),
}

/// [`plan_drive`]'s search once the frontier is known: Dijkstra from the robot's cell through the
/// free cells of `free_space` to the first goal, the path shortened, the heading facing the
/// frontier's centroid near its cell.
pub(crate) fn plan_drive_on(
    observed: &OccupancyGrid,
    free_space: &OccupancyGrid,
    radius_vox: f64,
    pose: &GridPose,
    frontier: &FrontierView<'_>,
    search: &mut Search,
    check: SegmentCheck,
) -> Option<GlobalPath> {
    let ny = observed.size_y();
    let (sx, sy) = pose.cell(observed);
    let start = observed.index(sx, sy);
    let goal_test = GoalTest::new(observed, frontier, radius_vox);
    let goal = search.run(
        free_space,
        start,
        |i| goal_test.candidate(i),
        |i| goal_test.is_goal(i),
    )?;
    let frontier_idx = goal_test.frontier_of(goal)?;
    let cells = reconstruct(search, start, goal, ny);
    let mut waypoints = vec![pose.position];
    waypoints.extend(shortcut(free_space, pose.position, &cells, check));
    let frontier_cell = (frontier_idx / ny, frontier_idx % ny);
    let last = *waypoints.last()?;
    let cell = Point2::new(frontier_cell.0 as f64, frontier_cell.1 as f64);
    // Relative to whole cells, so the same plan on a crop of the map faces the same way exactly.
    let facing = (cell - last)
        + frontier_centroid_offset(frontier.is_frontier, observed, frontier_cell, 8.0);
    let final_yaw_rad = if facing.norm() > 1e-9 {
        facing.y.atan2(facing.x).rem_euclid(TAU)
    } else {
        pose.yaw_rad
    };
    Some(GlobalPath {
        waypoints,
        final_yaw_rad,
        frontier_cell,
    })
}

/// [`plan_drive`] for a robot of `radius_vox` on `observed`, computed only on the part of the map
/// that holds known cells (their bounding box and the robot's cell, grown by the disc's reach and
/// two cells): the configuration space, the frontier search and the Dijkstra all cost the explored
/// area, not the map. A building map of 10000² cells of which the robot has seen a few rooms plans
/// in milliseconds (docs/performance.md).
///
/// The plan is [`plan_drive`]'s on the whole map: every frontier cell (unknown, next to reachable
/// free space) and every free cell of the configuration space lies inside that box, a disc that
/// reaches past the box overlaps unknown cells (not free either way), and the box's origin is even
/// so cell rounding (half to even) and the search's tie-breaks are the same. The path is in the
/// map's grid coordinates. (One exception in principle: a segment check that adds a non-integer
/// start and offset may round a sum that lands exactly on a half cell differently; not seen in the
/// test's random buildings.) A pose that is not a finite position gets `None`.
pub fn plan_drive_in_known(
    observed: &OccupancyGrid,
    radius_vox: f64,
    pose: &GridPose,
    params: &GlobalParams,
    check: SegmentCheck,
) -> Option<GlobalPath> {
    let window = KnownWindow::around(observed, radius_vox, pose, None)?;
    let fs =
        crate::footprint::free_space(&window.grid, radius_vox, Some(window.to_sub(pose.position)));
    let sub_pose = GridPose::new(window.to_sub(pose.position), pose.yaw_rad);
    let path = plan_drive(&window.grid, &fs, radius_vox, &sub_pose, params, check)?;
    Some(window.path_back(path))
}

/// [`plan_drive_to`] for a robot of `radius_vox` on `observed`, on the known part of the map as
/// [`plan_drive_in_known`] (the goal's cell, and the slack around it, are kept in the box): a path
/// home costs the explored area, not the map.
pub fn plan_drive_to_in_known(
    observed: &OccupancyGrid,
    radius_vox: f64,
    pose: &GridPose,
    goal: &GridPose,
    slack_cells: i64,
    check: SegmentCheck,
) -> Option<GlobalPath> {
    let window = KnownWindow::around(observed, radius_vox, pose, Some((goal, slack_cells)))?;
    let sub = |p: &GridPose| GridPose::new(window.to_sub(p.position), p.yaw_rad);
    let fs =
        crate::footprint::free_space(&window.grid, radius_vox, Some(window.to_sub(pose.position)));
    let path = plan_drive_to(&fs, &sub(pose), &sub(goal), slack_cells, check)?;
    Some(window.path_back(path))
}

/// The known part of a map, cut out for a global plan: its cells and where they lie.
struct KnownWindow {
    /// The cut-out cells (map frame placement kept).
    grid: OccupancyGrid,
    /// Grid coordinates of the cut-out's cell (0, 0) in the map (both even).
    offset: Vector2<f64>,
}

impl KnownWindow {
    /// The known cells' box with the robot's cell (and a goal's cell with its slack) cut out of
    /// `map` ([`known_rect`]). `None` when the pose or the goal is not a finite position.
    fn around(
        map: &OccupancyGrid,
        radius_vox: f64,
        pose: &GridPose,
        goal: Option<(&GridPose, i64)>,
    ) -> Option<Self> {
        let rect = known_rect(map, radius_vox, pose, goal)?;
        Some(Self {
            grid: map.cropped(rect),
            offset: Vector2::new(rect.x0 as f64, rect.y0 as f64),
        })
    }

    /// A map grid coordinate in the cut-out's (exact: the offset is a whole number).
    fn to_sub(&self, p: Point2<f64>) -> Point2<f64> {
        p - self.offset
    }

    /// A path planned in the cut-out, in the map's grid coordinates.
    fn path_back(&self, path: GlobalPath) -> GlobalPath {
        path.shifted(self.offset)
    }
}

/// The part of `map` a global plan for a disc of `radius_vox` needs: the known cells' box with
/// the robot's cell (and a goal's cell with its slack), grown by the disc's reach plus two cells,
/// its origin rounded down to even indices. `None` when the map is empty or the pose or the goal
/// is not a finite position.
fn known_rect(
    map: &OccupancyGrid,
    radius_vox: f64,
    pose: &GridPose,
    goal: Option<(&GridPose, i64)>,
) -> Option<CellRect> {
    let (nx, ny) = (map.size_x(), map.size_y());
    if nx == 0 || ny == 0 || !(pose.position.x.is_finite() && pose.position.y.is_finite()) {
        return None;
    }
    let (rx, ry) = pose.cell(map);
    let mut rect = map
        .known_bounds()
        .unwrap_or(CellRect {
            x0: rx,
            y0: ry,
            w: 1,
            h: 1,
        })
        .with_cell(rx, ry);
    let cap = nx.max(ny);
    if let Some((goal, slack)) = goal {
        if !(goal.position.x.is_finite() && goal.position.y.is_finite()) {
            return None;
        }
        let (gx, gy) = map.clamp_cell(goal.position.x, goal.position.y);
        let slack = slack.clamp(0, cap as i64) as usize;
        let around_goal = CellRect {
            x0: gx,
            y0: gy,
            w: 1,
            h: 1,
        }
        .grown(slack, nx, ny);
        rect = rect.with_cell(around_goal.x0, around_goal.y0).with_cell(
            around_goal.x0 + around_goal.w - 1,
            around_goal.y0 + around_goal.h - 1,
        );
    }
    let reach = if radius_vox.is_finite() && radius_vox > 0.0 {
        (radius_vox + 1.0).ceil().min(cap as f64) as usize + 1
    } else {
        1
    };
    // Even origin: round-half-to-even of a coordinate is then the same in both grids.
    Some(rect.grown(reach + 2, nx, ny).with_even_origin())
}

/// The least slack (cells, Chebyshev) around the goal's cell where a path home may end when the
/// goal's own cell is not free in the configuration space (a wall's inflation covers it).
pub const HOME_SLACK_CELLS: i64 = 2;

/// A collision-free path from `pose` to `goal` (grid coordinates) through the free cells of
/// `free_space` (the robot's configuration space, as for [`plan_drive`]): Dijkstra, 8-connected, no
/// corner cutting, shortened by line-of-sight checks, ending at the goal (where its cell is free
/// and the last segment to it is safe; else its cell's centre; or, where that cell is not free or
/// not reachable, the reachable free cell within `slack_cells` (Chebyshev) of it nearest the goal
/// in a straight line) with the goal's heading. `None` when no such cell
/// is reachable. The returned path's `frontier_cell` is the goal's cell.
pub fn plan_drive_to(
    free_space: &OccupancyGrid,
    pose: &GridPose,
    goal: &GridPose,
    slack_cells: i64,
    check: SegmentCheck,
) -> Option<GlobalPath> {
    let (nx, ny) = (free_space.size_x() as i64, free_space.size_y() as i64);
    let (gx, gy) = (goal.position.x.round(), goal.position.y.round());
    if !(gx.is_finite() && gy.is_finite()) || gx < 0.0 || gy < 0.0 {
        return None;
    }
    let (gx, gy) = (gx as i64, gy as i64);
    if gx >= nx || gy >= ny {
        return None;
    }
    let (sx, sy) = pose.cell(free_space);
    let start = free_space.index(sx, sy);
    let goal_cell = free_space.index(gx as usize, gy as usize);
    let exact_free = free_space.get(gx as usize, gy as usize) == Cell::Free;
    // To the goal's cell; or every cell the robot can reach, then the free one within the slack
    // nearest the goal.
    let mut search = Search::default();
    let found = search.run(
        free_space,
        start,
        |i| i == goal_cell,
        |i| exact_free && i == goal_cell,
    );
    let slack_cells = slack_cells.clamp(0, nx.max(ny));
    let end = if let Some(end) = found {
        end
    } else {
        let reachable = |i: usize| i == start || search.parent(i, ny as usize).is_some();
        let mut best: Option<(i64, usize)> = None;
        for x in (gx - slack_cells).max(0)..=(gx + slack_cells).min(nx - 1) {
            for y in (gy - slack_cells).max(0)..=(gy + slack_cells).min(ny - 1) {
                let i = (x * ny + y) as usize;
                let d2 = (x - gx).pow(2) + (y - gy).pow(2);
                if free_space.cells()[i] == Cell::Free
                    && reachable(i)
                    && best.is_none_or(|(b, _)| d2 < b)
                {
                    best = Some((d2, i));
                }
            }
        }
        best?.1
    };
    let cells = reconstruct(&search, start, end, ny as usize);
    let mut waypoints = vec![pose.position];
    waypoints.extend(shortcut(free_space, pose.position, &cells, check));
    // End on the goal itself, not its cell's centre, where the last segment allows.
    if exact_free {
        let n = waypoints.len();
        let from = waypoints[n.saturating_sub(2)];
        if is_safe(free_space, from, goal.position - from, check) {
            waypoints[n - 1] = goal.position;
        }
    }
    Some(GlobalPath {
        waypoints,
        final_yaw_rad: goal.yaw_rad.rem_euclid(TAU),
        frontier_cell: (gx as usize, gy as usize),
    })
}

/// Which free cells end a global path, and the frontier cell each one faces.
struct GoalTest<'a> {
    observed: &'a OccupancyGrid,
    is_frontier: &'a [bool],
    nx: i64,
    ny: i64,
    /// For a robot with a body: cells from which a frontier cell is within reach.
    near: &'a Near<'a>,
    /// How far (cells, Chebyshev) a goal may be from its frontier cell.
    reach: i64,
    /// The disc's radius (voxels; 0 for a point).
    radius_vox: f64,
}

impl<'a> GoalTest<'a> {
    /// Goals for a disc of `radius_vox`: a point robot's are the 4-neighbours of frontier cells;
    /// a disc's are the cells whose square comes within `radius_vox + 1` of a frontier cell's (the
    /// nearest cells its configuration space can leave free: `frontier.near`) and that see it (no
    /// occupied cell of `observed` on the line between their centres).
    fn new(observed: &'a OccupancyGrid, frontier: &'a FrontierView<'a>, radius_vox: f64) -> Self {
        let (nx, ny) = (observed.size_x(), observed.size_y());
        let body = has_body(radius_vox) && !matches!(frontier.near, Near::Point);
        let cap = nx.max(ny) as f64 + 2.0;
        Self {
            observed,
            is_frontier: frontier.is_frontier,
            nx: nx as i64,
            ny: ny as i64,
            near: &frontier.near,
            reach: if body {
                (radius_vox + 1.0).ceil().min(cap) as i64 + 1
            } else {
                1
            },
            radius_vox: if body { radius_vox.min(cap) } else { 0.0 },
        }
    }

    /// Whether a disc's goal test may find a frontier cell from cell `i` (a point robot: always).
    fn near(&self, i: usize) -> bool {
        match self.near {
            Near::Point => true,
            Near::Mask(mask) => mask[i],
            Near::Counts(counts) => counts[i] > 0,
        }
    }

    fn frontier_at(&self, x: i64, y: i64) -> bool {
        x >= 0
            && y >= 0
            && x < self.nx
            && y < self.ny
            && self.is_frontier[(x * self.ny + y) as usize]
    }

    /// Whether the straight line from cell `a`'s centre to cell `b`'s passes no occupied cell
    /// (before `b`).
    fn sees(&self, a: (i64, i64), b: (i64, i64)) -> bool {
        let (dx, dy) = ((b.0 - a.0) as f64, (b.1 - a.1) as f64);
        let len = dx.hypot(dy);
        if len == 0.0 {
            return true;
        }
        let mut clear = true;
        crate::sensor::traverse_cells(
            self.observed,
            a.0 as f64,
            a.1 as f64,
            dx / len,
            dy / len,
            len,
            |x, y| {
                if (x as i64, y as i64) == b {
                    return false;
                }
                clear = self.observed.get(x, y) != Cell::Occupied;
                clear
            },
        );
        clear
    }

    /// Whether cell `i` may end the path: the part of [`GoalTest::is_goal`] one read decides (a
    /// disc: within reach of a frontier cell; a point: beside one).
    fn candidate(&self, i: usize) -> bool {
        if matches!(self.near, Near::Point) {
            let (x, y) = ((i as i64) / self.ny, (i as i64) % self.ny);
            return [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)]
                .into_iter()
                .any(|(dx, dy)| self.frontier_at(x + dx, y + dy));
        }
        self.near(i)
    }

    /// Whether the settled cell `i` ends the path.
    fn is_goal(&self, i: usize) -> bool {
        self.near(i) && self.frontier_of(i).is_some()
    }

    /// The frontier cell goal `i` faces: a point robot's first 4-neighbour frontier cell (+x, −x,
    /// +y, −y), a disc's nearest frontier cell within `radius + 1` (square gap) in sight: the line
    /// between the cells' centres crosses no occupied cell (unknown ones are transparent, as for the
    /// sensor; a line through an occupied cell's corner is blocked).
    fn frontier_of(&self, i: usize) -> Option<usize> {
        let (x, y) = ((i as i64) / self.ny, (i as i64) % self.ny);
        let index = |(fx, fy): (i64, i64)| (fx * self.ny + fy) as usize;
        if matches!(self.near, Near::Point) {
            return [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)]
                .into_iter()
                .map(|(dx, dy)| (x + dx, y + dy))
                .find(|&(fx, fy)| self.frontier_at(fx, fy))
                .map(index);
        }
        let r = self.reach;
        let within = self.radius_vox + 1.0;
        let mut in_reach: Vec<(i64, i64)> = (-r..=r)
            .flat_map(|dx| (-r..=r).map(move |dy| (x + dx, y + dy)))
            .filter(|&(fx, fy)| {
                self.frontier_at(fx, fy) && crate::footprint::square_gap(fx - x, fy - y) < within
            })
            .collect();
        in_reach.sort_by_key(|&(fx, fy)| ((fx - x).pow(2) + (fy - y).pow(2), fx, fy));
        in_reach
            .into_iter()
            .find(|&f| self.sees((x, y), f))
            .map(index)
    }
}

/// Distances of a grid search come in steps of 10 (a side) and 14 (a diagonal): a ring of 15
/// buckets holds every distance the queue can hold at once.
const RING: u32 = DIAG + 1;

/// Dijkstra over the free cells of a grid (8-connected, no corner cutting, steps of
/// [`ORTHO`] and [`DIAG`]), its arrays kept for the next search: a [`GlobalPlanner`] searches the
/// same grid again and again.
///
/// The queue is a ring of buckets by distance (Dial's algorithm), each bucket sorted by cell
/// index when its turn comes: cells are settled in order of (distance, index), exactly the order
/// of a binary heap of `(distance, index)`, so the goal, the parents and every tie are the
/// heap's (a test compares them), at a constant cost a cell instead of the heap's logarithm.
/// A cell's distance and parent lie side by side in one array over the grid with a border, and a
/// blocked cell's distance is 0 (distances start at 1): a neighbour costs one read, no bounds
/// test, no separate free mask — on a big map each read is a cache miss. For the same reason
/// whether a cell may be a goal (`candidate`, asked of every free cell in order while the array
/// is filled) is a bit beside its parent, and only those cells are asked `is_goal` when settled.
#[derive(Default)]
pub(crate) struct Search {
    /// Per cell of the grid with a one-cell border (`(x + 1) · (ny + 2) + y + 1`): distance + 1
    /// (0: blocked or the border, `u32::MAX`: not reached) and parent (the grid index of the cell
    /// it was reached from, [`NO_PARENT`] for none; the top bit is [`CANDIDATE`]).
    nodes: Vec<[u32; 2]>,
    /// Rows of the bordered grid (`ny + 2`).
    stride: usize,
    buckets: Vec<Vec<u32>>,
    /// The bucket being settled (its allocation kept between searches).
    current: Vec<u32>,
}

/// A grid with a border of at least this many cells (≈ 3.07 · 10^8) is not searched: indices and
/// parents are 31 bits, and a distance (at most 14 a step, one step a cell, plus one) must stay
/// below `u32::MAX`. No map Vantage reads comes near (map images are at most 2^28 cells, wire maps
/// 2^25).
const MAX_SEARCH_CELLS: usize = (u32::MAX / DIAG) as usize - 1;

/// A cell's distance that says it is blocked (or the border).
const BLOCKED: u32 = 0;
/// The parent's bit that says the cell may be a goal.
const CANDIDATE: u32 = 1 << 31;
/// A parent (flag aside) that says none.
const NO_PARENT: u32 = CANDIDATE - 1;

impl Search {
    /// Searches `g` from `start` until the first settled cell that is a `candidate` and
    /// `is_goal` (returned), or every reachable cell settled (`None`). [`Search::parent`] then
    /// holds the search tree. `candidate` must hold for every goal (it is the cheap, sequential
    /// half of the test). A grid of [`MAX_SEARCH_CELLS`] cells or more (border included) finds
    /// nothing.
    pub(crate) fn run(
        &mut self,
        g: &OccupancyGrid,
        start: usize,
        candidate: impl Fn(usize) -> bool,
        is_goal: impl Fn(usize) -> bool,
    ) -> Option<usize> {
        let (nx, ny) = (g.size_x(), g.size_y());
        self.stride = ny + 2;
        let bordered = (nx + 2).checked_mul(self.stride);
        self.nodes.clear();
        if start >= nx * ny || bordered.is_none_or(|n| n >= MAX_SEARCH_CELLS) {
            return None;
        }
        // From here on grid indices leave the parent's top bit to the candidate flag.
        self.nodes
            .resize((nx + 2) * self.stride, [BLOCKED, NO_PARENT]);
        for (x, column) in g.cells().chunks_exact(ny.max(1)).enumerate() {
            let from = (x + 1) * self.stride + 1;
            for (y, (node, c)) in self.nodes[from..from + ny]
                .iter_mut()
                .zip(column)
                .enumerate()
            {
                if *c == Cell::Free {
                    node[0] = u32::MAX;
                    if candidate(x * ny + y) {
                        node[1] = NO_PARENT | CANDIDATE;
                    }
                }
            }
        }
        // The start may be settled whatever its cell (the robot is there).
        if candidate(start) {
            let q = (start / ny + 1) * self.stride + start % ny + 1;
            self.nodes[q][1] |= CANDIDATE;
        }
        self.buckets.resize_with(RING as usize, Vec::new);
        self.buckets.iter_mut().for_each(Vec::clear);
        let found = self.settle_in_order(ny, start, is_goal);
        self.buckets.iter_mut().for_each(Vec::clear);
        found
    }

    fn settle_in_order(
        &mut self,
        ny: usize,
        start: usize,
        is_goal: impl Fn(usize) -> bool,
    ) -> Option<usize> {
        let stride = self.stride;
        let s = stride as isize;
        // The 4 sides, then the 4 diagonals with the two sides each must not cut.
        let sides: [isize; 4] = [-s, s, -1, 1];
        let diagonals: [(isize, usize, usize); 4] =
            [(-s - 1, 0, 2), (-s + 1, 0, 3), (s - 1, 1, 2), (s + 1, 1, 3)];
        let q0 = (start / ny + 1) * stride + start % ny + 1;
        // The start is where the robot is: searched from whatever its cell is. A blocked start
        // then counts as a free side for the diagonals around it (the heap asked the grid), which
        // changes nothing: such a diagonal joins two of the start's 4-neighbours, each reached
        // from the start at distance ORTHO, by a step of DIAG after them.
        let mut d = 1u32;
        self.nodes[q0][0] = d;
        self.buckets[(d % RING) as usize].push(q0 as u32);
        let mut pending = 1usize;
        let mut current = std::mem::take(&mut self.current);
        let found = loop {
            if pending == 0 {
                break None;
            }
            let slot = (d % RING) as usize;
            // Every entry of this bucket is at distance `d`; the cells it settles push only to
            // `d + ORTHO` and `d + DIAG`, other buckets.
            std::mem::swap(&mut current, &mut self.buckets[slot]);
            pending -= current.len();
            current.sort_unstable();
            let mut goal = None;
            for &q in &current {
                let q = q as usize;
                if self.nodes[q][0] < d {
                    continue; // settled nearer already
                }
                let i = (q / stride - 1) * ny + q % stride - 1;
                if self.nodes[q][1] & CANDIDATE != 0 && is_goal(i) {
                    goal = Some(i);
                    break;
                }
                let mut open = [false; 4];
                for (k, &dq) in sides.iter().enumerate() {
                    let j = q.wrapping_add_signed(dq);
                    open[k] = self.nodes[j][0] != BLOCKED;
                    pending += usize::from(self.relax(j, d + ORTHO, i));
                }
                for &(dq, a, b) in &diagonals {
                    if open[a] && open[b] {
                        let j = q.wrapping_add_signed(dq);
                        pending += usize::from(self.relax(j, d + DIAG, i));
                    }
                }
            }
            current.clear();
            std::mem::swap(&mut current, &mut self.buckets[slot]);
            if goal.is_some() {
                break goal;
            }
            d += 1;
        };
        current.clear();
        self.current = current;
        found
    }

    /// Reaches bordered cell `j` at distance `nd` from grid cell `from` if that is nearer than
    /// it was (never for a blocked cell, whose distance is 0); whether it did.
    fn relax(&mut self, j: usize, nd: u32, from: usize) -> bool {
        let node = &mut self.nodes[j];
        if nd >= node[0] {
            return false;
        }
        *node = [nd, from as u32 | (node[1] & CANDIDATE)];
        self.buckets[(nd % RING) as usize].push(j as u32);
        true
    }

    /// The cell grid cell `i` was reached from in the last search (`None`: not reached, or the
    /// start).
    pub(crate) fn parent(&self, i: usize, ny: usize) -> Option<usize> {
        let q = (i / ny + 1) * self.stride + i % ny + 1;
        let p = self.nodes.get(q)?[1] & !CANDIDATE;
        (p != NO_PARENT).then_some(p as usize)
    }
}

fn reconstruct(search: &Search, start: usize, goal: usize, ny: usize) -> Vec<Point2<f64>> {
    let mut cells = vec![goal];
    let mut i = goal;
    while i != start {
        let Some(p) = search.parent(i, ny) else {
            debug_assert!(false, "cell {i} is on no path from the start");
            break;
        };
        i = p;
        cells.push(i);
    }
    cells.reverse();
    cells
        .into_iter()
        .map(|i| Point2::new((i / ny) as f64, (i % ny) as f64))
        .collect()
}

/// The most cells of a path a waypoint's look-ahead tries: the shortening checks the segments from
/// a waypoint to at most this many later cells of the path. Each check walks its segment's cells,
/// so a look-ahead costs up to this number squared over 2 cell visits and a path of `L` cells about
/// `L ·` this over 2, where an unbounded one cost `L²` over 2 on a long straight path (a hall of a
/// building at 0.05 m). 512 cells are 25.6 m at 0.05 m and 102 m at the paper's 0.2 m. On the
/// paper's 250² mazes a stretch of a shortest path in sight of a waypoint has at most about
/// `dx + dy` ≤ 498 cells, so the bound does not bind there (their golden values are unchanged).
pub(crate) const MAX_HOP_CELLS: usize = 512;

/// Greedy line-of-sight shortening: from each waypoint, jump to the farthest later cell reachable in a
/// straight safe segment, looking at most [`MAX_HOP_CELLS`] cells of the path on. A waypoint placed
/// only because the look-ahead ended there is dropped when the next waypoint is in sight of the one
/// before it, so a straight hall stays one segment. The merge re-checks the longer segment, at
/// most once per look-ahead that ran its whole bound (≥ 503 cells of the path on), each check at
/// most the map's diagonal `D` long: at most `L · D / 503` cell visits in all, `m²/1024` for one
/// line in sight over `m` cells (against `m²/2` unbounded).
/// Returns the waypoints after `from` (the goal cell last).
fn shortcut(
    g: &OccupancyGrid,
    from: Point2<f64>,
    cells: &[Point2<f64>],
    check: SegmentCheck,
) -> Vec<Point2<f64>> {
    let mut out = Vec::new();
    let mut current = from;
    // The waypoint before `current` when the look-ahead that placed `current` ended at the bound.
    let mut cut_short_from: Option<Point2<f64>> = None;
    let mut i = usize::from(cells.first() == Some(&from));
    while i < cells.len() {
        let (j, cut_short) = farthest_in_sight(g, current, cells, i, check);
        let mut start = current;
        if let Some(before) = cut_short_from {
            if is_safe(g, before, cells[j] - before, check) {
                out.pop();
                start = before;
            }
        }
        cut_short_from = cut_short.then_some(start);
        current = cells[j];
        out.push(current);
        i = j + 1;
    }
    out
}

/// The farthest of the path's cells `cells[i..]`, at most [`MAX_HOP_CELLS`] of them, that a safe
/// straight segment from `from` reaches (`i` when none is: the next grid step is always safe for
/// an 8-connected path without corner cutting), and whether the look-ahead ended at that bound
/// with a cell in sight and cells of the path left beyond it (rather than at the path's end or
/// after 9 cells out of sight). `i` must be an index of `cells`.
fn farthest_in_sight(
    g: &OccupancyGrid,
    from: Point2<f64>,
    cells: &[Point2<f64>],
    i: usize,
    check: SegmentCheck,
) -> (usize, bool) {
    debug_assert!(
        i < cells.len(),
        "look-ahead from index {i} of {}",
        cells.len()
    );
    let mut best = None;
    for (j, c) in cells.iter().enumerate().skip(i).take(MAX_HOP_CELLS) {
        if is_safe(g, from, *c - from, check) {
            best = Some(j);
        } else if let Some(b) = best.filter(|&b| j > b + 8) {
            return (b, false);
        }
    }
    let cut_short = best.is_some() && cells.len() - i > MAX_HOP_CELLS;
    (best.unwrap_or(i), cut_short)
}

/// Mean offset (voxels) from `cell` of the frontier cells (`is_frontier` over `grid`'s layout)
/// within `radius_vox` of it (zero when none): the centroid of the frontier near `cell` is `cell`
/// plus it. Summed in row-major order (the frontier list's), so a crop of the map gives the same
/// sum to the bit.
fn frontier_centroid_offset(
    is_frontier: &[bool],
    grid: &OccupancyGrid,
    cell: (usize, usize),
    radius_vox: f64,
) -> Vector2<f64> {
    let (nx, ny) = (grid.size_x(), grid.size_y());
    let r = if radius_vox.is_finite() {
        radius_vox.max(0.0).min(nx.max(ny) as f64) as usize
    } else {
        nx.max(ny)
    };
    let (mut sum, mut n) = (Vector2::zeros(), 0.0);
    for x in cell.0.saturating_sub(r)..=(cell.0 + r).min(nx - 1) {
        for y in cell.1.saturating_sub(r)..=(cell.1 + r).min(ny - 1) {
            if !is_frontier[x * ny + y] {
                continue;
            }
            let d = Vector2::new(x as f64 - cell.0 as f64, y as f64 - cell.1 as f64);
            if d.norm() <= radius_vox {
                sum += d;
                n += 1.0;
            }
        }
    }
    if n > 0.0 {
        sum / n
    } else {
        Vector2::zeros()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;

    /// Dijkstra with a binary heap of `(distance, index)`, as the planner searched before
    /// [`Search`]: the reference its settling order must equal.
    fn dijkstra_with_a_heap(
        g: &OccupancyGrid,
        start: usize,
        is_goal: impl Fn(usize) -> bool,
    ) -> (Option<usize>, Vec<u32>) {
        let ny = g.size_y() as i64;
        let mut dist = vec![u32::MAX; g.cells().len()];
        let mut parent = vec![u32::MAX; g.cells().len()];
        let mut heap = BinaryHeap::new();
        dist[start] = 0;
        heap.push(Reverse((0u32, start)));
        let free = |x: i64, y: i64| g.get_checked(x, y) == Some(Cell::Free);
        while let Some(Reverse((d, i))) = heap.pop() {
            if d > dist[i] {
                continue;
            }
            if is_goal(i) {
                return (Some(i), parent);
            }
            let (x, y) = ((i as i64) / ny, (i as i64) % ny);
            for ddx in -1i64..=1 {
                for ddy in -1i64..=1 {
                    if (ddx, ddy) == (0, 0) || !free(x + ddx, y + ddy) {
                        continue;
                    }
                    let diagonal = ddx != 0 && ddy != 0;
                    if diagonal && !(free(x + ddx, y) && free(x, y + ddy)) {
                        continue;
                    }
                    let j = ((x + ddx) * ny + y + ddy) as usize;
                    let nd = d + if diagonal { DIAG } else { ORTHO };
                    if nd < dist[j] {
                        dist[j] = nd;
                        parent[j] = i as u32;
                        heap.push(Reverse((nd, j)));
                    }
                }
            }
        }
        (None, parent)
    }

    #[test]
    fn the_bucket_search_settles_cells_in_the_heaps_order() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut search = Search::default();
        let mut goals_found = 0;
        for round in 0..200 {
            let (nx, ny) = (rng.gen_range(1..40), rng.gen_range(1..40));
            let mut g = OccupancyGrid::new(nx, ny, 0.05, Point2::origin(), Cell::Free);
            let walls = rng.gen_range(0.0..0.5);
            for i in 0..nx * ny {
                if rng.gen_bool(walls) {
                    g.set_at(i, Cell::Occupied);
                }
            }
            // The robot's cell may be blocked (inside a wall's inflation): searched from all the same.
            let start = rng.gen_range(0..nx * ny);
            if round % 3 != 0 {
                g.set_at(start, Cell::Free);
            }
            // Goals: a few random cells, or none (every reachable cell settled).
            let goals: Vec<usize> = (0..rng.gen_range(0..4))
                .map(|_| rng.gen_range(0..nx * ny))
                .collect();
            let is_goal = |i: usize| goals.contains(&i);
            let (want_goal, want_parents) = dijkstra_with_a_heap(&g, start, is_goal);
            // Every cell a candidate, or the goals only (the candidate test is exact).
            let goal = if round % 2 == 0 {
                search.run(&g, start, |_| true, is_goal)
            } else {
                search.run(&g, start, is_goal, is_goal)
            };
            assert_eq!(goal, want_goal, "round {round}: the goal");
            let parents: Vec<u32> = (0..nx * ny)
                .map(|i| search.parent(i, ny).map_or(u32::MAX, |p| p as u32))
                .collect();
            assert_eq!(parents, want_parents, "round {round}: parents");
            goals_found += usize::from(goal.is_some());
        }
        assert!(goals_found > 40, "{goals_found} searches found a goal");
    }

    #[test]
    fn legs_head_along_each_segment_and_face_the_frontier_at_the_end() {
        let path = |w: &[(f64, f64)]| GlobalPath {
            waypoints: w.iter().map(|&(x, y)| Point2::new(x, y)).collect(),
            final_yaw_rad: 0.5,
            frontier_cell: (0, 0),
        };
        assert!(path(&[]).legs().is_empty());
        // Already there: one turn in place, at the robot's position.
        let turn = path(&[(3.0, 4.0)]).legs();
        assert_eq!(turn, vec![GridPose::new(Point2::new(3.0, 4.0), 0.5)]);
        let legs = path(&[(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (2.0, 2.0), (5.0, 2.0)]).legs();
        assert_eq!(legs.len(), 4);
        assert_eq!(legs[0].position, Point2::new(2.0, 0.0));
        assert!(legs[0].yaw_rad.abs() < 1e-12, "east");
        assert!(
            (legs[1].yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12,
            "north"
        );
        // A zero-length segment keeps the final heading instead of atan2(0, 0).
        assert_eq!(legs[2].yaw_rad, 0.5);
        assert_eq!(legs[3], GridPose::new(Point2::new(5.0, 2.0), 0.5));
    }
    use crate::frontier::tests::fixture;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const ROOMS: &str = "
        ##############
        #.....#......#
        #.....#......#
        #.....#...????
        #............#
        ##############
        ";

    #[test]
    fn driven_path_goes_around_walls_to_the_frontier() {
        let g = fixture(ROOMS);
        let pose = GridPose::new(Point2::new(2.0, 2.0), 0.0);
        let path = plan_drive(
            &g,
            &g,
            0.0,
            &pose,
            &GlobalParams::default(),
            SegmentCheck::ExactTraversal,
        )
        .expect("frontier reachable");
        assert_eq!(path.waypoints[0], pose.position);
        for w in path.waypoints.windows(2) {
            assert!(
                is_safe(&g, w[0], w[1] - w[0], SegmentCheck::ExactTraversal),
                "segment {w:?} must be safe"
            );
        }
        let goal = *path.waypoints.last().unwrap();
        let (fx, fy) = path.frontier_cell;
        assert_eq!(g.get(fx, fy), Cell::Unknown);
        assert!(
            (goal.x - fx as f64).abs() + (goal.y - fy as f64).abs() == 1.0,
            "goal next to the frontier"
        );
        assert!(
            !is_safe(
                &g,
                pose.position,
                goal - pose.position,
                SegmentCheck::ExactTraversal
            ),
            "no straight way"
        );
        assert!(
            path.length_vox() > (goal - pose.position).norm() + 0.5,
            "the path detours through the door"
        );
    }

    /// A hall of `len` × 9 cells, free but its walls, and unknown beyond its far end.
    fn hall(len: usize) -> OccupancyGrid {
        let mut g = OccupancyGrid::new(len + 2, 9, 0.05, Point2::origin(), Cell::Free);
        for x in 0..len + 2 {
            for y in 0..9 {
                let c = match (x, y) {
                    (_, 0 | 8) => Cell::Occupied,
                    (x, _) if x > len => Cell::Unknown,
                    _ => Cell::Free,
                };
                g.set(x, y, c);
            }
        }
        g
    }

    #[test]
    fn a_look_ahead_tries_max_hop_cells_of_the_path_and_says_when_more_were_left() {
        let g = hall(2000);
        let cells: Vec<_> = (1..=2000).map(|x| Point2::new(x as f64, 4.0)).collect();
        let check = SegmentCheck::ExactTraversal;
        // Every cell of the hall is in sight of its start: the bound alone ends the look-ahead.
        assert_eq!(
            farthest_in_sight(&g, cells[0], &cells, 1, check),
            (MAX_HOP_CELLS, true)
        );
        // Fewer than the bound left: the path's end.
        assert_eq!(
            farthest_in_sight(&g, cells[1500], &cells, 1501, check),
            (1999, false)
        );
        // A wall across the hall at x = 101: out of sight after cell 100, 9 cells on it stops.
        let mut walled = g.clone();
        (1..8).for_each(|y| walled.set(101, y, Cell::Occupied));
        assert_eq!(
            farthest_in_sight(&walled, cells[0], &cells, 1, check),
            (99, false)
        );
    }

    #[test]
    fn a_waypoint_at_the_look_ahead_bound_stays_when_the_line_past_it_is_blocked() {
        // A hall 1300 × 20: the cell path runs along y = 4 to x = 1000, diagonally up to y = 15
        // and on to x = 1200. Posts at (300, 6..=8) stand off the path but on the line from its
        // start to the cell 1024 cells on, where the second look-ahead ends.
        let mut g = OccupancyGrid::new(1300, 20, 0.05, Point2::origin(), Cell::Free);
        for x in 0..1300 {
            g.set(x, 0, Cell::Occupied);
            g.set(x, 19, Cell::Occupied);
        }
        (6..=8).for_each(|y| g.set(300, y, Cell::Occupied));
        let cells: Vec<Point2<f64>> = (1..=1000)
            .map(|x| Point2::new(x as f64, 4.0))
            .chain((1..=11).map(|d| Point2::new(1000.0 + d as f64, 4.0 + d as f64)))
            .chain((1012..=1200).map(|x| Point2::new(x as f64, 15.0)))
            .collect();
        let check = SegmentCheck::ExactTraversal;
        let start = cells[0];
        assert!(
            !is_safe(&g, start, cells[1024] - start, check),
            "the posts block it"
        );
        let out = shortcut(&g, start, &cells, check);
        // The first look-ahead's end is kept (the merge is refused); the second's goes (the goal
        // is in sight of the first).
        assert_eq!(out, vec![cells[512], cells[1199]], "{out:?}");
        let mut from = start;
        for w in &out {
            assert!(is_safe(&g, from, *w - from, check), "{from:?} → {w:?}");
            from = *w;
        }
    }

    #[test]
    fn a_long_hall_stays_one_segment_though_each_look_ahead_ends_at_its_bound() {
        let len = 2000;
        let g = hall(len);
        let pose = GridPose::new(Point2::new(1.0, 4.0), 0.0);
        let path = drive(&g, &pose, 0.0).expect("the hall's end is a frontier");
        assert_eq!(
            path.waypoints,
            vec![pose.position, Point2::new(len as f64, 4.0)],
            "one stop at the hall's end, none every {MAX_HOP_CELLS} cells"
        );
    }

    #[test]
    fn an_open_room_crossed_on_a_bent_cell_path_longer_than_the_bound_is_one_segment() {
        // 1200 × 700 cells, free inside a wall, an unknown block in the far corner.
        let mut g = OccupancyGrid::new(1200, 700, 0.05, Point2::origin(), Cell::Free);
        for x in 0..1200 {
            for y in 0..700 {
                let wall = x == 0 || y == 0 || x == 1199 || y == 699;
                let unknown = (1150..1190).contains(&x) && (640..690).contains(&y);
                if wall || unknown {
                    g.set(x, y, if wall { Cell::Occupied } else { Cell::Unknown });
                }
            }
        }
        let pose = GridPose::new(Point2::new(2.0, 2.0), 0.0);
        let path = drive(&g, &pose, 0.0).expect("the block is a frontier");
        // The search's 8-connected cells run diagonal, then straight (≈ 1150 cells): the cell at
        // the first look-ahead's bound is off the straight line, yet the goal is in sight.
        let goal = *path.waypoints.last().unwrap();
        assert!(goal.x > 1100.0 && goal.y > 600.0, "{path:?}");
        assert_eq!(path.waypoints, vec![pose.position, goal], "{path:?}");
        assert!(is_safe(
            &g,
            pose.position,
            goal - pose.position,
            SegmentCheck::ExactTraversal
        ));
    }

    #[test]
    fn the_way_home_goes_around_walls_to_the_goal_cell_with_its_heading() {
        let g = fixture(ROOMS);
        let pose = GridPose::new(Point2::new(2.0, 2.0), 0.0);
        let home = GridPose::new(Point2::new(1.0, 10.0), -1.0);
        let path = plan_drive_to(
            &g,
            &pose,
            &home,
            HOME_SLACK_CELLS,
            SegmentCheck::ExactTraversal,
        )
        .expect("reachable");
        assert_eq!(path.waypoints[0], pose.position);
        assert_eq!(path.waypoints.last(), Some(&Point2::new(1.0, 10.0)));
        assert!((path.final_yaw_rad - (TAU - 1.0)).abs() < 1e-12);
        for w in path.waypoints.windows(2) {
            assert!(
                is_safe(&g, w[0], w[1] - w[0], SegmentCheck::ExactTraversal),
                "{w:?}"
            );
        }
        assert!(
            path.length_vox() > 9.0,
            "through the door in row 4: {path:?}"
        );
        // Off a cell's centre: the path ends on the goal itself.
        let off = GridPose::new(Point2::new(1.3, 9.8), 0.0);
        let path = plan_drive_to(
            &g,
            &pose,
            &off,
            HOME_SLACK_CELLS,
            SegmentCheck::ExactTraversal,
        )
        .expect("reachable");
        assert_eq!(path.waypoints.last(), Some(&off.position));
        // A goal whose cell is no longer free: the nearest free cell within the slack.
        let in_wall = GridPose::new(Point2::new(0.0, 10.0), 0.0);
        let path = plan_drive_to(
            &g,
            &pose,
            &in_wall,
            HOME_SLACK_CELLS,
            SegmentCheck::ExactTraversal,
        )
        .expect("slack");
        let end = path.waypoints.last().expect("an end");
        assert_eq!(g.get(end.x as usize, end.y as usize), Cell::Free);
        assert!((end.x - 0.0).abs().max((end.y - 10.0).abs()) <= HOME_SLACK_CELLS as f64);
        // Walled off, outside the grid, or not a number: no path.
        let mut closed = g.clone();
        for x in 1..5 {
            closed.set(x, 6, Cell::Occupied);
        }
        assert!(plan_drive_to(
            &closed,
            &pose,
            &home,
            HOME_SLACK_CELLS,
            SegmentCheck::ExactTraversal
        )
        .is_none());
        for bad in [(99.0, 1.0), (-3.0, 1.0), (f64::NAN, 1.0)] {
            let goal = GridPose::new(Point2::new(bad.0, bad.1), 0.0);
            assert!(plan_drive_to(
                &g,
                &pose,
                &goal,
                HOME_SLACK_CELLS,
                SegmentCheck::ExactTraversal
            )
            .is_none());
        }
    }

    #[test]
    fn no_frontier_means_done() {
        let g = fixture(
            "
            #####
            #...#
            #####
            ",
        );
        let pose = GridPose::new(Point2::new(1.0, 1.0), 0.0);
        assert!(plan_drive(
            &g,
            &g,
            0.0,
            &pose,
            &GlobalParams::default(),
            SegmentCheck::ExactTraversal
        )
        .is_none());
        assert!(plan_teleport(
            &g,
            &g,
            &pose,
            &GlobalParams::default(),
            &mut ChaCha8Rng::seed_from_u64(1)
        )
        .is_none());
    }

    /// The authors' loop as they wrote it (a scan of the frontier for the nearest cell and a
    /// `retain` per target): [`plan_teleport`] must give the same goal and draw the same random
    /// numbers.
    fn authors_teleport(
        observed: &OccupancyGrid,
        free_space: &OccupancyGrid,
        pose: &GridPose,
        params: &GlobalParams,
        rng: &mut dyn RngCore,
    ) -> Option<GridPose> {
        let res = observed.resolution_m();
        let mut frontier = frontier_cells(
            observed,
            (pose.position.x, pose.position.y),
            ReachableFrom::FlooredCellPaperQuirk,
            params.min_frontier_cells,
        );
        let range = (params.goal_radius_m / res) as i64 + 1;
        let d2 = |c: &(usize, usize)| {
            (c.0 as f64 - pose.position.x).powi(2) + (c.1 as f64 - pose.position.y).powi(2)
        };
        while !frontier.is_empty() {
            let mut best = 0;
            for (i, c) in frontier.iter().enumerate() {
                if d2(c) < d2(&frontier[best]) {
                    best = i;
                }
            }
            let target = frontier.remove(best);
            let yaw = rng.gen_range(0.0..TAU);
            frontier.retain(|c| {
                let d = ((c.0 as f64 - target.0 as f64).powi(2)
                    + (c.1 as f64 - target.1 as f64).powi(2))
                .sqrt();
                d * res >= params.consolidation_radius_m
            });
            for _ in 0..1000 {
                let gx = target.0 as i64 + rng.gen_range(-range..=range);
                let gy = target.1 as i64 + rng.gen_range(-range..=range);
                if free_space.get_checked(gx, gy) == Some(Cell::Free) {
                    return Some(GridPose::new(Point2::new(gx as f64, gy as f64), yaw));
                }
            }
        }
        None
    }

    #[test]
    fn teleport_picks_the_authors_targets_goals_and_draws() {
        let mut maps = ChaCha8Rng::seed_from_u64(11);
        let (mut found, mut none, mut retried) = (0, 0, 0);
        for case in 0..60 {
            let n = 30 + case % 4 * 10;
            let mut observed = OccupancyGrid::new(n, n, 0.2, Point2::origin(), Cell::Unknown);
            let mut free_space = observed.like(Cell::Occupied);
            // Sparse free cells in the robot's space: many targets have none within reach.
            let sparse = [0.0, 0.0003, 0.002, 0.05][case % 4];
            for i in 0..n * n {
                let roll: f64 = maps.gen();
                observed.set_at(
                    i,
                    match roll {
                        r if r < 0.15 => Cell::Occupied,
                        r if r < 0.6 => Cell::Free,
                        _ => Cell::Unknown,
                    },
                );
                if maps.gen::<f64>() < sparse {
                    free_space.set_at(i, Cell::Free);
                }
            }
            let params = GlobalParams {
                min_frontier_cells: [1, 3][case % 2],
                consolidation_radius_m: [0.0, 0.3, 1.0, 4.0][case / 4 % 4],
                goal_radius_m: [0.2, 2.0][case / 16 % 2],
            };
            let pose = GridPose::new(
                Point2::new(maps.gen_range(0.0..n as f64), maps.gen_range(0.0..n as f64)),
                0.0,
            );
            let (mut ours, mut theirs) = (
                ChaCha8Rng::seed_from_u64(case as u64),
                ChaCha8Rng::seed_from_u64(case as u64),
            );
            let got = plan_teleport(&observed, &free_space, &pose, &params, &mut ours);
            let want = authors_teleport(&observed, &free_space, &pose, &params, &mut theirs);
            assert_eq!(got, want, "case {case}");
            assert_eq!(
                ours.get_word_pos(),
                theirs.get_word_pos(),
                "case {case}: the draws"
            );
            match got {
                Some(_) => found += 1,
                None => none += 1,
            }
            // A target whose 1000 goals all missed (a yaw and 1000 pairs of draws).
            retried += usize::from(ours.get_word_pos() > 4000);
        }
        assert!(
            found > 10 && none > 5 && retried > 10,
            "{found} found, {none} none, {retried} retried"
        );
    }

    #[test]
    fn teleport_goal_is_known_free_near_the_closest_frontier() {
        let g = fixture(ROOMS);
        let pose = GridPose::new(Point2::new(2.0, 2.0), 0.0);
        let goal = plan_teleport(
            &g,
            &g,
            &pose,
            &GlobalParams::default(),
            &mut ChaCha8Rng::seed_from_u64(5),
        )
        .unwrap();
        let (x, y) = (goal.position.x as usize, goal.position.y as usize);
        assert_eq!(g.get(x, y), Cell::Free);
        assert!((0.0..TAU).contains(&goal.yaw_rad));
    }

    /// Two rooms (x = line, y = column): a one-cell gap near the start and a three-cell door far
    /// from it, unknown space beyond the wall at x = 7.
    const GAPS: &str = "
        ####################
        #..................#
        #..................#
        #..................#
        #..................#
        #..................#
        #..................#
        ###.##########...###
        #..................#
        #..................#
        #..................#
        #..................#
        #..........?????????
        ####################
        ";

    fn drive(g: &OccupancyGrid, pose: &GridPose, radius_vox: f64) -> Option<GlobalPath> {
        let fs = crate::footprint::free_space(g, radius_vox, Some(pose.position));
        plan_drive(
            g,
            &fs,
            radius_vox,
            pose,
            &GlobalParams::default(),
            SegmentCheck::ExactTraversal,
        )
    }

    #[test]
    fn a_robot_with_a_body_takes_the_door_it_fits_through_and_stops_short_of_the_frontier() {
        let g = fixture(GAPS);
        let pose = GridPose::new(Point2::new(3.0, 3.0), 0.0);
        let crosses_wall_at = |path: &GlobalPath| {
            // The y where the driven path crosses the wall line x = 7.
            path.waypoints.windows(2).find_map(|w| {
                let (a, b) = (w[0], w[1]);
                ((a.x - 7.0) * (b.x - 7.0) <= 0.0 && a.x != b.x)
                    .then(|| a.y + (b.y - a.y) * (7.0 - a.x) / (b.x - a.x))
            })
        };
        let point = drive(&g, &pose, 0.0).expect("the point robot reaches the frontier");
        let y = crosses_wall_at(&point).expect("crosses the wall");
        assert!(
            (y - 3.0).abs() < 0.5,
            "the point robot squeezes through the gap: {y}"
        );
        // A TurtleBot3 Burger with its margin on a 0.2 m grid: 0.625 voxel.
        let radius = 0.625;
        let body = drive(&g, &pose, radius).expect("the disc reaches the frontier");
        let y = crosses_wall_at(&body).expect("crosses the wall");
        assert!(
            (14.0..=16.0).contains(&y),
            "the disc takes the wide door: {y}"
        );
        for w in body.waypoints.windows(2) {
            assert!(
                crate::footprint::disc_sweep_clear(&g, w[0], w[1] - w[0], radius, |c| c
                    != Cell::Free),
                "segment {w:?}: the disc leaves known free space"
            );
        }
        let goal = *body.waypoints.last().unwrap();
        let (fx, fy) = body.frontier_cell;
        assert_eq!(g.get(fx, fy), Cell::Unknown);
        let d = (goal - Point2::new(fx as f64, fy as f64)).norm();
        assert!(
            d > radius && d <= radius + 3.0,
            "stops next to the frontier: {d}"
        );
        // Close the wide door: the frontier is behind a gap the disc cannot pass.
        let mut closed = g.clone();
        for y in 14..=16 {
            closed.set(7, y, Cell::Occupied);
        }
        assert!(drive(&closed, &pose, 0.0).is_some());
        assert!(drive(&closed, &pose, radius).is_none());
    }

    /// A building patch (rooms 9 cells apart, doors, walls with one-cell gaps, unknown holes) of
    /// `w × h` cells pasted at `(ox, oy)` into an unknown `nx × ny` map.
    fn patch_map(
        nx: usize,
        ny: usize,
        ox: usize,
        oy: usize,
        w: usize,
        h: usize,
        seed: u64,
    ) -> OccupancyGrid {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut g = OccupancyGrid::new(nx, ny, 0.05, Point2::new(-1.0, 2.0), Cell::Unknown);
        for x in 0..w {
            for y in 0..h {
                let wall = (x % 9 == 0 || y % 9 == 0) && rng.gen_range(0..10) > 1;
                let hole = rng.gen_range(0..100) < 3;
                let c = if hole {
                    Cell::Unknown
                } else if wall {
                    Cell::Occupied
                } else {
                    Cell::Free
                };
                g.set(ox + x, oy + y, c);
            }
        }
        g
    }

    #[test]
    fn the_frontiers_of_the_known_part_are_those_of_the_whole_map() {
        use crate::frontier::{frontier_cells, frontier_cells_in_known, ReachableFrom};
        let mut found = 0;
        for (seed, (ox, oy)) in [(37usize, 51usize), (40, 50), (0, 0), (83, 1), (85, 55)]
            .into_iter()
            .enumerate()
        {
            let g = patch_map(130, 95, ox, oy, 45, 40, seed as u64);
            // Inside the patch (some on walls), beside it in the unknown, off the map, not a number.
            for (px, py) in [
                (5.5, 5.0),
                (14.0, 13.5),
                (22.3, 30.7),
                (40.0, 4.5),
                (-3.0, 20.0),
                (200.0, 5.0),
                (f64::NAN, 3.0),
            ] {
                let start = (ox as f64 + px, oy as f64 + py);
                for min in [1, 3, 8] {
                    let got = frontier_cells_in_known(&g, start, ReachableFrom::Cell, min);
                    if start.0.is_finite() {
                        let expected = frontier_cells(&g, start, ReachableFrom::Cell, min);
                        assert_eq!(got, expected, "seed {seed} at {start:?}, clusters ≥ {min}");
                    } else {
                        assert!(
                            got.is_empty(),
                            "a start that is no position has no frontier"
                        );
                    }
                    found += usize::from(!got.is_empty());
                    // The paper's quirk: the same cells, in the same order, from any start.
                    let quirk = ReachableFrom::FlooredCellPaperQuirk;
                    assert_eq!(
                        frontier_cells_in_known(&g, start, quirk, min),
                        frontier_cells(&g, start, quirk, min),
                        "quirk: seed {seed} at {start:?}, clusters ≥ {min}"
                    );
                }
            }
        }
        assert!(
            found >= 30,
            "most starts in the patch see frontiers: {found}"
        );
        let blank = OccupancyGrid::new(20, 20, 0.05, Point2::origin(), Cell::Unknown);
        assert!(frontier_cells_in_known(&blank, (10.0, 10.0), ReachableFrom::Cell, 1).is_empty());
    }

    #[test]
    fn planning_on_the_known_part_is_planning_on_the_whole_map() {
        let params = GlobalParams::default();
        let check = SegmentCheck::ExactTraversal;
        let (mut planned, mut homes) = (0, 0);
        for (seed, (ox, oy)) in [(37usize, 51usize), (40, 50), (0, 0), (83, 1)]
            .into_iter()
            .enumerate()
        {
            let g = patch_map(130, 95, ox, oy, 45, 40, seed as u64);
            for radius in [0.0, 0.625, 1.3, 2.5] {
                for (px, py) in [(5.5, 5.0), (14.0, 13.5), (22.3, 30.7), (40.0, 4.5)] {
                    let position = Point2::new(ox as f64 + px, oy as f64 + py);
                    let pose = GridPose::new(position, 0.3);
                    let whole = crate::footprint::free_space(&g, radius, Some(position));
                    let expected = plan_drive(&g, &whole, radius, &pose, &params, check);
                    let got = plan_drive_in_known(&g, radius, &pose, &params, check);
                    assert_eq!(got, expected, "seed {seed} radius {radius} at {position:?}");
                    planned += usize::from(got.is_some());
                    let home = GridPose::new(Point2::new(ox as f64 + 3.0, oy as f64 + 38.4), 1.0);
                    let expected = plan_drive_to(&whole, &pose, &home, 3, check);
                    let got = plan_drive_to_in_known(&g, radius, &pose, &home, 3, check);
                    assert_eq!(
                        got, expected,
                        "home: seed {seed} radius {radius} at {position:?}"
                    );
                    homes += usize::from(got.is_some());
                    // A goal inside the map but in its unknown part, outside the known box.
                    let beyond = GridPose::new(Point2::new(ox as f64 + 70.0, 90.0), 0.0);
                    let expected = plan_drive_to(&whole, &pose, &beyond, 3, check);
                    let got = plan_drive_to_in_known(&g, radius, &pose, &beyond, 3, check);
                    assert_eq!(got, expected, "beyond: seed {seed} radius {radius}");
                }
            }
        }
        assert!(planned >= 20, "many cases find a frontier: {planned} of 64");
        assert!(homes >= 10, "many cases find the way home: {homes} of 64");
        // A goal outside the map, or a pose that is not a number: no path, as on the whole map.
        let g = patch_map(60, 60, 11, 7, 30, 30, 9);
        let pose = GridPose::new(Point2::new(20.0, 20.0), 0.0);
        let out = GridPose::new(Point2::new(75.0, 20.0), 0.0);
        assert_eq!(
            plan_drive_to_in_known(&g, 0.625, &pose, &out, 3, check),
            None
        );
        let nan = GridPose::new(Point2::new(f64::NAN, 20.0), 0.0);
        assert_eq!(plan_drive_in_known(&g, 0.625, &nan, &params, check), None);
        // A map with nothing known but the robot's own cell: no frontier reachable, no panic.
        let blank = OccupancyGrid::new(20, 20, 0.05, Point2::origin(), Cell::Unknown);
        let inside = GridPose::new(Point2::new(10.0, 10.0), 0.0);
        assert_eq!(
            plan_drive_in_known(&blank, 0.625, &inside, &params, check),
            None
        );
    }
}
