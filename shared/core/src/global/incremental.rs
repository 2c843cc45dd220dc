//! [`GlobalPlanner`]: [`super::plan_drive_in_known`]'s plan, with what it derives from the map kept
//! between plans and brought up to date only where the map changed.
//!
//! A global plan needs four layers of the map: the robot's configuration space, the free space
//! reachable from the robot, the frontier along it (clusters under the minimum size dropped) and,
//! for a disc, the cells within reach of a frontier cell. Derived afresh they cost the explored
//! area: on a 4000² map at 0.05 m seen all but its edge, ≈ 0.9 s of the 1.28 s plan (kept, it
//! is 393 ms; docs/performance.md). Between two plans a robot's scans change a few thousand cells. The
//! planner keeps the layers for a window of the map (the known part's box with a margin) and, at
//! each plan, compares the map with its copy of the window column by column:
//!
//! * the configuration space is recomputed in each changed 32 × 32 tile grown by the disc's reach
//!   (a cell's value depends only on the cells its disc can touch);
//! * the reachable free space (4-connected from the robot's cell) grows by a flood from the cells
//!   that became free beside it; cells it loses are checked locally — their remaining neighbours
//!   still joined within 8 cells of them — and only when that fails, or the robot stands in
//!   another part, is it flooded again whole;
//! * frontier cells are re-tested beside the cells that changed or joined or left the reachable
//!   space, and the minimum cluster size near those that changed (a cluster of `m` cells lies
//!   within `m − 1` cells of each of its cells; for `m` over [`LOCAL_CLUSTER_MAX`] the clusters
//!   are found again whole);
//! * the cells within a disc's reach of the frontier are kept as counts, one per frontier cell
//!   whose reach covers them, moved where a frontier cell comes or goes.
//!
//! The plan is [`super::plan_drive_in_known`]'s to the bit: the same layers, the same search (a
//! test compares the two on random maps changed at random between plans, and every kept layer
//! with the layer derived afresh), with `plan_drive_in_known`'s own exception in principle: the
//! window's origin is not the known box's, and a segment check whose sum lands exactly on a half
//! cell may round differently. The window is derived anew — the needed part with a quarter's
//! margin — when the known part leaves it, and for a map of another size, origin or resolution,
//! another radius or cluster size (a SLAM map relayed whole that grows at each update is derived
//! anew each time: what `plan_drive_in_known` costs). What a plan still costs is one pass over the
//! map for its known box, one comparison of the window with its copy, filling the search's array
//! over the window, and the search itself: Dijkstra to the nearest frontier, which settles every
//! free cell nearer than it.

use super::{
    has_body, known_rect, plan_drive_in_known, plan_drive_on, FrontierView, GlobalParams,
    GlobalPath, Near, Search,
};
use crate::footprint::{cells_under_disc, free_space, grow_offsets};
use crate::frontier::{cluster_8, raw_frontier, reachable_free};
use crate::grid::{Cell, CellRect, GridPose, OccupancyGrid};
use crate::sim::SegmentCheck;
use nalgebra::Vector2;
use std::borrow::Cow;

/// Side (cells) of the tiles in which the configuration space is brought up to date.
const TILE: usize = 32;

/// How far (cells, Chebyshev) from a cell the reachable space loses may its remaining neighbours
/// be joined for the loss to leave it in one piece without a flood of the whole.
const REJOIN_WITHIN: usize = 8;

/// Above this minimum cluster size (cells) the frontier's clusters are found again whole when the
/// frontier changes, instead of around each change (whose cost grows with the size's square).
pub const LOCAL_CLUSTER_MAX: usize = 16;

/// Above this radius (voxels) the planner keeps nothing and plans as
/// [`super::plan_drive_in_known`] (its reach counts are `u16`; no robot profile comes near it:
/// a TurtleBot3 Waffle is 4.8 voxels at 0.05 m).
pub const MAX_KEPT_RADIUS_VOX: f64 = 100.0;

/// What a [`GlobalPlanner`] did, counted over its plans.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PlannerStats {
    /// Plans asked for.
    pub plans: u64,
    /// Plans that derived every layer afresh: the first, a map of another size, origin or
    /// resolution, another radius or cluster size, the known part grown out of the window.
    pub rebuilds: u64,
    /// Plans that flooded the reachable free space whole again (a loss it could not check
    /// locally, the robot in another part of it).
    pub reach_floods: u64,
    /// Tiles of [`TILE`]² cells where the map had changed since the plan before.
    pub tiles_changed: u64,
}

/// A global planner for one robot on one map that keeps what it derived from the map between
/// plans: [`GlobalPlanner::plan`] is [`super::plan_drive_in_known`], at the cost of the cells that
/// changed since the last plan plus the search (module docs).
#[derive(Default)]
pub struct GlobalPlanner {
    kept: Option<Kept>,
    search: Search,
    stats: PlannerStats,
}

impl GlobalPlanner {
    /// A planner that has kept nothing yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// What the planner did so far.
    pub fn stats(&self) -> PlannerStats {
        self.stats
    }

    /// [`super::plan_drive_in_known`] for a robot of `radius_vox` (voxels of `observed`) at `pose`
    /// (grid coordinates) on `observed`: the frontier nearest by path and the way there, in the
    /// map's grid coordinates; `None` when no frontier is reachable or the pose is not a finite
    /// position. A radius that is not finite or over [`MAX_KEPT_RADIUS_VOX`] plans without
    /// keeping anything.
    pub fn plan(
        &mut self,
        observed: &OccupancyGrid,
        radius_vox: f64,
        pose: &GridPose,
        params: &GlobalParams,
        check: SegmentCheck,
    ) -> Option<GlobalPath> {
        self.stats.plans += 1;
        if !(radius_vox.is_finite() && radius_vox <= MAX_KEPT_RADIUS_VOX) {
            self.kept = None;
            return plan_drive_in_known(observed, radius_vox, pose, params, check);
        }
        let needed = known_rect(observed, radius_vox, pose, None)?;
        let key = Key::of(observed, radius_vox, params.min_frontier_cells);
        let keeps = self
            .kept
            .as_ref()
            .is_some_and(|k| k.key == key && k.rect.holds_rect(&needed));
        if keeps {
            if let Some(kept) = self.kept.as_mut() {
                kept.catch_up(observed, pose, &mut self.stats);
            }
        } else {
            self.stats.rebuilds += 1;
            self.kept = Some(Kept::derive(
                observed,
                window_around(needed, observed),
                key,
                pose,
            ));
        }
        let kept = self.kept.as_mut()?;
        kept.plan(pose, &mut self.search, check)
    }
}

/// What the kept layers were derived for: a map's geometry, the radius, the cluster size.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Key {
    size: (usize, usize),
    resolution_bits: u64,
    origin_bits: (u64, u64),
    radius_bits: u64,
    min_cluster: usize,
}

impl Key {
    fn of(map: &OccupancyGrid, radius_vox: f64, min_cluster: usize) -> Self {
        Self {
            size: (map.size_x(), map.size_y()),
            resolution_bits: map.resolution_m().to_bits(),
            origin_bits: (map.origin_m().x.to_bits(), map.origin_m().y.to_bits()),
            radius_bits: radius_vox.to_bits(),
            min_cluster,
        }
    }

    fn radius_vox(&self) -> f64 {
        f64::from_bits(self.radius_bits)
    }
}

/// The window kept for a plan that needs `needed`: grown by a quarter of its larger side (at
/// least 64 cells) so that a robot exploring on does not outgrow it at once, its origin even
/// (as [`known_rect`]'s, so that cell rounding is the same as on the map).
fn window_around(needed: CellRect, map: &OccupancyGrid) -> CellRect {
    let margin = (needed.w.max(needed.h) / 4).max(64);
    needed
        .grown(margin, map.size_x(), map.size_y())
        .with_even_origin()
}

/// The layers kept for one window of the map (window cell coordinates, layout as
/// [`OccupancyGrid::index`]).
struct Kept {
    key: Key,
    /// The window in the map's cells (origin even).
    rect: CellRect,
    /// The window's cells as of the last plan.
    observed: OccupancyGrid,
    /// The configuration space of `observed` without the robot's cell freed (`None` for a point
    /// robot: `observed` itself).
    cspace: Option<OccupancyGrid>,
    /// Free cells 4-connected to the robot's cell (none when that cell is not free).
    reach: Vec<bool>,
    /// Unknown cells 4-adjacent to `reach`.
    raw_frontier: Vec<bool>,
    /// `raw_frontier` in clusters (8-connected) of at least the minimum size.
    frontier: Vec<bool>,
    frontier_count: usize,
    /// For a disc: how many `frontier` cells reach each cell (grow by radius + 1); empty else.
    near: Vec<u16>,
    /// The cells one frontier cell reaches, as offsets.
    near_offsets: Vec<(i64, i64)>,
}

impl Kept {
    /// Every layer derived afresh for the window `rect` of `map`, the robot at `pose`.
    fn derive(map: &OccupancyGrid, rect: CellRect, key: Key, pose: &GridPose) -> Self {
        let observed = map.cropped(rect);
        let radius = key.radius_vox();
        // `free_space` hands back the map itself for a point robot: nothing to keep.
        let cspace = match free_space(&observed, radius, None) {
            Cow::Borrowed(_) => None,
            Cow::Owned(cspace) => Some(cspace),
        };
        let n = observed.cells().len();
        let mut kept = Self {
            key,
            rect,
            observed,
            cspace,
            reach: vec![false; n],
            raw_frontier: vec![false; n],
            frontier: vec![false; n],
            frontier_count: 0,
            near: if has_body(radius) {
                vec![0; n]
            } else {
                Vec::new()
            },
            near_offsets: if has_body(radius) {
                grow_offsets(radius + 1.0)
            } else {
                Vec::new()
            },
        };
        let start = kept.start_cell(pose);
        kept.flood_reach(start);
        kept.derive_frontier();
        kept
    }

    fn size(&self) -> (usize, usize) {
        (self.observed.size_x(), self.observed.size_y())
    }

    fn offset(&self) -> Vector2<f64> {
        Vector2::new(self.rect.x0 as f64, self.rect.y0 as f64)
    }

    /// The window cell the reachable space grows from: the robot's cell rounded half to even (as
    /// [`crate::frontier::ReachableFrom::Cell`]), if it is in the window and free.
    fn start_cell(&self, pose: &GridPose) -> Option<usize> {
        let p = pose.position - self.offset();
        let (w, h) = self.size();
        let (sx, sy) = crate::frontier::start_cell((p.x, p.y), w, h)?;
        let i = self.observed.index(sx, sy);
        (self.observed.at(i) == Cell::Free).then_some(i)
    }

    /// The reachable space flooded whole from `start`.
    fn flood_reach(&mut self, start: Option<usize>) {
        let (w, h) = self.size();
        self.reach = match start {
            Some(s) => reachable_free(&self.observed, (s / h, s % h)),
            None => vec![false; w * h],
        };
    }

    /// The frontier, its clusters and the reach counts derived whole from `reach`.
    fn derive_frontier(&mut self) {
        self.raw_frontier = raw_frontier(&self.observed, &self.reach);
        self.cluster_frontier_whole();
    }

    /// `frontier` and the reach counts derived whole from `raw_frontier`.
    fn cluster_frontier_whole(&mut self) {
        let (w, h) = self.size();
        self.frontier.iter_mut().for_each(|f| *f = false);
        self.near.iter_mut().for_each(|c| *c = 0);
        self.frontier_count = 0;
        for cluster in cluster_8(&self.raw_frontier, w, h) {
            if cluster.cells.len() >= self.key.min_cluster {
                for (x, y) in cluster.cells {
                    self.set_frontier(x * h + y, true);
                }
            }
        }
    }

    /// Sets whether window cell `i` is a frontier cell, its reach counts with it.
    fn set_frontier(&mut self, i: usize, on: bool) {
        if self.frontier[i] == on {
            return;
        }
        self.frontier[i] = on;
        if on {
            self.frontier_count += 1;
        } else {
            self.frontier_count -= 1;
        }
        if self.near.is_empty() {
            return;
        }
        let (w, h) = self.size();
        let (x, y) = ((i / h) as i64, (i % h) as i64);
        for &(dx, dy) in &self.near_offsets {
            let (cx, cy) = (x + dx, y + dy);
            if cx < 0 || cy < 0 || cx >= w as i64 || cy >= h as i64 {
                continue;
            }
            let c = &mut self.near[cx as usize * h + cy as usize];
            *c = if on { *c + 1 } else { *c - 1 };
        }
    }

    /// Brings every layer up to date with `map` (same geometry, the needed part inside the
    /// window), the robot at `pose`.
    fn catch_up(&mut self, map: &OccupancyGrid, pose: &GridPose, stats: &mut PlannerStats) {
        let (changed, tiles) = self.take_changes(map);
        stats.tiles_changed += tiles.len() as u64;
        self.update_cspace(&tiles);
        let start = self.start_cell(pose);
        match self.update_reach(&changed, start) {
            Some(reach_changed) => self.update_frontier(&changed, &reach_changed),
            None => {
                stats.reach_floods += 1;
                self.flood_reach(start);
                self.derive_frontier();
            }
        }
    }

    /// Copies the window's cells of `map` that differ from the kept ones: their window indices
    /// (ascending) and the tiles (x, y in tiles) they lie in.
    fn take_changes(&mut self, map: &OccupancyGrid) -> (Vec<usize>, Vec<(usize, usize)>) {
        let (w, h) = self.size();
        let ny = map.size_y();
        let mut changed = Vec::new();
        let mut tiles = Vec::new();
        let tiles_y = h.div_ceil(TILE);
        let mut tile_seen = vec![false; w.div_ceil(TILE) * tiles_y];
        for x in 0..w {
            let from = (x + self.rect.x0) * ny + self.rect.y0;
            let new = &map.cells()[from..from + h];
            if new == &self.observed.cells()[x * h..(x + 1) * h] {
                continue;
            }
            for (y, &cell) in new.iter().enumerate() {
                let i = x * h + y;
                if self.observed.at(i) == cell {
                    continue;
                }
                self.observed.set_at(i, cell);
                changed.push(i);
                let t = (x / TILE) * tiles_y + y / TILE;
                if !tile_seen[t] {
                    tile_seen[t] = true;
                    tiles.push((x / TILE, y / TILE));
                }
            }
        }
        (changed, tiles)
    }

    /// The configuration space recomputed where the changed `tiles` can reach: each tile grown
    /// by the disc's reach (+ 1), from a crop one reach (+ 1) wider still, whose own edges no
    /// recomputed cell's disc comes near unless they are the window's.
    fn update_cspace(&mut self, tiles: &[(usize, usize)]) {
        let Some(cspace) = self.cspace.as_mut() else {
            return;
        };
        let (w, h) = (self.observed.size_x(), self.observed.size_y());
        let radius = self.key.radius_vox();
        let margin = crate::footprint::reach_cells(radius, w, h) as usize + 1;
        for &(tx, ty) in tiles {
            let tile = CellRect {
                x0: tx * TILE,
                y0: ty * TILE,
                w: TILE.min(w - tx * TILE),
                h: TILE.min(h - ty * TILE),
            };
            let affected = tile.grown(margin, w, h);
            let crop = affected.grown(margin, w, h);
            let cut = self.observed.cropped(crop);
            let fresh = free_space(&cut, radius, None);
            for x in affected.x0..affected.x0 + affected.w {
                for y in affected.y0..affected.y0 + affected.h {
                    cspace.set(x, y, fresh.get(x - crop.x0, y - crop.y0));
                }
            }
        }
    }

    /// Brings `reach` up to date with the `changed` cells, the robot's cell now `start`: the
    /// cells that joined or left it, or `None` when it has to be flooded whole (a loss that may
    /// have cut it, no start, a start outside it).
    fn update_reach(&mut self, changed: &[usize], start: Option<usize>) -> Option<Vec<usize>> {
        let start = start?;
        let lost: Vec<usize> = changed
            .iter()
            .copied()
            .filter(|&i| self.reach[i] && self.observed.at(i) != Cell::Free)
            .collect();
        for &i in &lost {
            self.reach[i] = false;
        }
        if !self.reach[start] || !self.losses_keep_reach_whole(&lost) {
            return None;
        }
        let mut joined = Vec::new();
        let mut stack = Vec::new();
        for &i in changed {
            if self.observed.at(i) == Cell::Free
                && !self.reach[i]
                && self.neighbours_4(i).any(|j| self.reach[j])
            {
                self.reach[i] = true;
                stack.push(i);
            }
        }
        while let Some(i) = stack.pop() {
            joined.push(i);
            let next: Vec<usize> = self
                .neighbours_4(i)
                .filter(|&j| !self.reach[j] && self.observed.at(j) == Cell::Free)
                .collect();
            for j in next {
                self.reach[j] = true;
                stack.push(j);
            }
        }
        joined.extend(lost);
        Some(joined)
    }

    /// Whether `reach`, with the `lost` cells taken out, is still one piece: for each group of
    /// lost cells (4-connected), every reachable cell beside the group is joined to the others
    /// through reachable cells within [`REJOIN_WITHIN`] of the group's box. (A path through the
    /// group enters and leaves it by two of those cells; joined, they route around it.) `false`
    /// may be wrong (a longer way round); `true` never is.
    fn losses_keep_reach_whole(&self, lost: &[usize]) -> bool {
        let (w, h) = self.size();
        let mut is_lost: std::collections::HashSet<usize> = lost.iter().copied().collect();
        for &first in lost {
            if !is_lost.remove(&first) {
                continue; // in a group checked already
            }
            let mut group = vec![first];
            let mut k = 0;
            while k < group.len() {
                let more: Vec<usize> = self
                    .neighbours_4(group[k])
                    .filter(|j| is_lost.contains(j))
                    .collect();
                for j in more {
                    is_lost.remove(&j);
                    group.push(j);
                }
                k += 1;
            }
            let beside: Vec<usize> = group
                .iter()
                .flat_map(|&i| self.neighbours_4(i))
                .filter(|&j| self.reach[j])
                .collect();
            let Some(&seed) = beside.first() else {
                continue;
            };
            let (x0, x1) = span(group.iter().map(|&i| i / h), w);
            let (y0, y1) = span(group.iter().map(|&i| i % h), h);
            let in_box = |j: usize| (x0..=x1).contains(&(j / h)) && (y0..=y1).contains(&(j % h));
            let mut seen = std::collections::HashSet::from([seed]);
            let mut stack = vec![seed];
            while let Some(i) = stack.pop() {
                for j in self.neighbours_4(i) {
                    if self.reach[j] && in_box(j) && seen.insert(j) {
                        stack.push(j);
                    }
                }
            }
            if !beside.iter().all(|j| seen.contains(j)) {
                return false;
            }
        }
        true
    }

    /// The frontier brought up to date around the `changed` cells and the cells that joined or
    /// left `reach` (`reach_changed`): raw frontier cells re-tested beside them, clusters around
    /// the raw cells that came or went.
    fn update_frontier(&mut self, changed: &[usize], reach_changed: &[usize]) {
        let mut retest: Vec<usize> = changed
            .iter()
            .chain(reach_changed)
            .flat_map(|&i| std::iter::once(i).chain(self.neighbours_4(i)))
            .collect();
        retest.sort_unstable();
        retest.dedup();
        let mut flipped = Vec::new();
        for i in retest {
            let raw = self.observed.at(i) == Cell::Unknown
                && (self.reach[i] || self.neighbours_4(i).any(|j| self.reach[j]));
            if raw != self.raw_frontier[i] {
                self.raw_frontier[i] = raw;
                flipped.push(i);
            }
        }
        if flipped.is_empty() {
            return;
        }
        let min = self.key.min_cluster;
        if min > LOCAL_CLUSTER_MAX {
            self.cluster_frontier_whole();
            return;
        }
        let (w, h) = self.size();
        let r = min.saturating_sub(1);
        let mut around: Vec<usize> = Vec::new();
        for &i in &flipped {
            let (x, y) = (i / h, i % h);
            for cx in x.saturating_sub(r)..=(x + r).min(w - 1) {
                for cy in y.saturating_sub(r)..=(y + r).min(h - 1) {
                    let c = cx * h + cy;
                    if self.raw_frontier[c] || self.frontier[c] {
                        around.push(c);
                    }
                }
            }
        }
        around.sort_unstable();
        around.dedup();
        for c in around {
            let on = self.raw_frontier[c] && self.cluster_reaches(c, min);
            self.set_frontier(c, on);
        }
    }

    /// Whether the 8-connected cluster of raw frontier cell `c` has at least `min` cells.
    fn cluster_reaches(&self, c: usize, min: usize) -> bool {
        let (w, h) = self.size();
        let mut cluster = vec![c];
        let mut k = 0;
        while k < cluster.len() && cluster.len() < min {
            let (x, y) = ((cluster[k] / h) as i64, (cluster[k] % h) as i64);
            for dx in -1i64..=1 {
                for dy in -1i64..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let j = nx as usize * h + ny as usize;
                    if self.raw_frontier[j] && !cluster.contains(&j) {
                        cluster.push(j);
                    }
                }
            }
            k += 1;
        }
        cluster.len() >= min
    }

    /// The 4-neighbours of window cell `i` inside the window.
    fn neighbours_4(&self, i: usize) -> impl Iterator<Item = usize> {
        let (w, h) = self.size();
        let (x, y) = (i / h, i % h);
        [
            (x > 0).then(|| i - h),
            (x + 1 < w).then(|| i + h),
            (y > 0).then(|| i - 1),
            (y + 1 < h).then(|| i + 1),
        ]
        .into_iter()
        .flatten()
    }

    /// The plan from `pose` (map grid coordinates) on the kept layers, in the map's coordinates.
    fn plan(
        &mut self,
        pose: &GridPose,
        search: &mut Search,
        check: SegmentCheck,
    ) -> Option<GlobalPath> {
        if self.frontier_count == 0 {
            return None;
        }
        let offset = self.offset();
        let sub = GridPose::new(pose.position - offset, pose.yaw_rad);
        // The robot's cell is free whatever the map says (`free_space`'s robot): freed for the
        // plan, put back after.
        let mut freed = Vec::new();
        if let Some(cspace) = self.cspace.as_mut() {
            for (x, y) in cells_under_disc(cspace, sub.position, 0.0) {
                let i = cspace.index(x, y);
                freed.push((i, cspace.at(i)));
                cspace.set_at(i, Cell::Free);
            }
        }
        let near = if self.near.is_empty() {
            Near::Point
        } else {
            Near::Counts(&self.near)
        };
        let view = FrontierView {
            is_frontier: &self.frontier,
            near,
        };
        let free = self.cspace.as_ref().unwrap_or(&self.observed);
        let radius = self.key.radius_vox();
        let path = plan_drive_on(&self.observed, free, radius, &sub, &view, search, check);
        if let Some(cspace) = self.cspace.as_mut() {
            for (i, cell) in freed.into_iter().rev() {
                cspace.set_at(i, cell);
            }
        }
        Some(path?.shifted(offset))
    }
}

#[cfg(test)]
impl GlobalPlanner {
    /// Panics unless every kept layer equals the layer derived afresh from the kept cells, the
    /// robot at `pose`.
    fn assert_layers_fresh(&self, pose: &GridPose, context: &str) {
        let Some(kept) = self.kept.as_ref() else {
            return;
        };
        let fresh = Kept::derive(
            &kept.observed,
            CellRect::whole(kept.size().0, kept.size().1),
            kept.key,
            &GridPose::new(pose.position - kept.offset(), pose.yaw_rad),
        );
        assert!(
            kept.cspace == fresh.cspace,
            "{context}: configuration space"
        );
        assert!(kept.reach == fresh.reach, "{context}: reachable space");
        assert!(
            kept.raw_frontier == fresh.raw_frontier,
            "{context}: raw frontier"
        );
        assert!(kept.frontier == fresh.frontier, "{context}: frontier");
        assert_eq!(
            kept.frontier_count, fresh.frontier_count,
            "{context}: frontier count"
        );
        assert!(kept.near == fresh.near, "{context}: reach counts");
        // And against the functions a plan afresh calls, not the planner's own derivation.
        let (w, h) = kept.size();
        let start = pose.position - kept.offset();
        let mut frontier = vec![false; w * h];
        for (x, y) in crate::frontier::frontier_cells(
            &kept.observed,
            (start.x, start.y),
            crate::frontier::ReachableFrom::Cell,
            kept.key.min_cluster,
        ) {
            frontier[x * h + y] = true;
        }
        assert!(kept.frontier == frontier, "{context}: frontier_cells");
        let radius = kept.key.radius_vox();
        if has_body(radius) {
            let near = crate::footprint::grow(&frontier, w, h, radius + 1.0, false);
            let counted: Vec<bool> = kept.near.iter().map(|&n| n > 0).collect();
            assert!(
                counted == near,
                "{context}: the frontier grown by the reach"
            );
        }
    }
}

/// The cells (one axis) within [`REJOIN_WITHIN`] of `values`' range, inside `0..n`.
fn span(values: impl Iterator<Item = usize>, n: usize) -> (usize, usize) {
    let (lo, hi) = values.fold((usize::MAX, 0), |(lo, hi), v| (lo.min(v), hi.max(v)));
    (
        lo.saturating_sub(REJOIN_WITHIN),
        (hi + REJOIN_WITHIN).min(n - 1),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point2;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A building of square rooms of `room` cells over the whole of an `nx` × `ny` map (what the
    /// robot's map shows where it has looked): each wall cell there with probability `walls`,
    /// but for a door of `door` cells in the middle of each room's side.
    fn truth(
        nx: usize,
        ny: usize,
        room: usize,
        door: usize,
        walls: f64,
        rng: &mut ChaCha8Rng,
    ) -> OccupancyGrid {
        let mut g = OccupancyGrid::new(nx, ny, 0.05, Point2::new(-1.0, 2.0), Cell::Free);
        let in_door =
            |along: usize| (room - door) / 2 <= along % room && along % room < (room + door) / 2;
        for x in 0..nx {
            for y in 0..ny {
                let wall = (x % room == 0 && !in_door(y)) || (y % room == 0 && !in_door(x));
                if wall && rng.gen_bool(walls) {
                    g.set(x, y, Cell::Occupied);
                }
            }
        }
        g
    }

    /// Copies the cells of `truth` within a square of half side `r` around `(cx, cy)` into `map`.
    fn reveal(map: &mut OccupancyGrid, truth: &OccupancyGrid, cx: i64, cy: i64, r: i64) {
        for x in cx - r..=cx + r {
            for y in cy - r..=cy + r {
                if let Some(c) = truth.get_checked(x, y) {
                    map.set(x as usize, y as usize, c);
                }
            }
        }
    }

    /// A robot of `radius` at `start` that plans with a kept planner, drives to each frontier it
    /// is given and looks around there (`truth` within 8 cells; the building does not change),
    /// for at most `max_legs` plans. Every plan is checked against `plan_drive_in_known` and
    /// every kept layer against the layer derived afresh; `each_leg` sees the planner after each
    /// plan. Returns the legs driven and the planner's counts.
    fn drive_and_look(
        truth: &OccupancyGrid,
        radius: f64,
        start: (i64, i64),
        max_legs: usize,
        mut each_leg: impl FnMut(&GlobalPlanner),
    ) -> (usize, PlannerStats) {
        let check = SegmentCheck::ExactTraversal;
        let params = GlobalParams::default();
        let mut map = truth.like(Cell::Unknown);
        let mut pose = GridPose::new(Point2::new(start.0 as f64, start.1 as f64), 0.0);
        reveal(&mut map, truth, start.0, start.1, 8);
        let mut planner = GlobalPlanner::new();
        let mut legs = 0;
        while legs < max_legs {
            let Some(path) = planner.plan(&map, radius, &pose, &params, check) else {
                break;
            };
            let want = plan_drive_in_known(&map, radius, &pose, &params, check);
            assert_eq!(Some(&path), want.as_ref(), "radius {radius}, leg {legs}");
            planner.assert_layers_fresh(&pose, &format!("radius {radius}, leg {legs}"));
            each_leg(&planner);
            let end = *path.waypoints.last().expect("a path has its start");
            pose = GridPose::new(end, path.final_yaw_rad);
            reveal(
                &mut map,
                truth,
                end.x.round() as i64,
                end.y.round() as i64,
                8,
            );
            legs += 1;
        }
        (legs, planner.stats())
    }

    /// One random change of a robot's map: a look around somewhere known (most often), or a few
    /// known cells turned to something else (a noisy scan, a door closed, a cell forgotten), or
    /// a wall drawn across a stretch of free space (it may cut the reachable space in two).
    fn change(map: &mut OccupancyGrid, truth: &OccupancyGrid, rng: &mut ChaCha8Rng) {
        let Some(known) = map.known_bounds() else {
            return;
        };
        let x = rng.gen_range(known.x0..known.x0 + known.w) as i64;
        let y = rng.gen_range(known.y0..known.y0 + known.h) as i64;
        match rng.gen_range(0..10) {
            0..=5 => reveal(map, truth, x, y, rng.gen_range(2..9)),
            6..=7 => {
                for _ in 0..rng.gen_range(1..12) {
                    let (dx, dy) = (rng.gen_range(-6..=6), rng.gen_range(-6..=6));
                    let c = [Cell::Free, Cell::Occupied, Cell::Unknown][rng.gen_range(0..3)];
                    if map.contains(x + dx, y + dy) {
                        map.set((x + dx) as usize, (y + dy) as usize, c);
                    }
                }
            }
            _ => {
                let horizontal = rng.gen_bool(0.5);
                for k in -12..=12 {
                    let (cx, cy) = if horizontal { (x + k, y) } else { (x, y + k) };
                    if map.get_checked(cx, cy) == Some(Cell::Free) {
                        map.set(cx as usize, cy as usize, Cell::Occupied);
                    }
                }
            }
        }
    }

    /// A pose for the robot: usually on a free cell of `map` (off its centre), sometimes where it
    /// cannot be (a wall, the unknown).
    fn somewhere(map: &OccupancyGrid, rng: &mut ChaCha8Rng) -> GridPose {
        let free: Vec<usize> = (0..map.cells().len())
            .filter(|&i| map.at(i) == Cell::Free)
            .collect();
        let ny = map.size_y();
        if rng.gen_bool(0.03) {
            // Off the map.
            return GridPose::new(Point2::new(-4.0, map.size_y() as f64 + 2.5), 0.0);
        }
        let i = if free.is_empty() || rng.gen_bool(0.1) {
            rng.gen_range(0..map.cells().len())
        } else {
            free[rng.gen_range(0..free.len())]
        };
        let jitter = [0.0, 0.5, 0.3, -0.2][rng.gen_range(0..4)];
        GridPose::new(
            Point2::new((i / ny) as f64 + jitter, (i % ny) as f64 - jitter / 2.0),
            rng.gen_range(0.0..6.0),
        )
    }

    #[test]
    fn a_kept_plan_is_the_plan_from_scratch_while_the_map_changes() {
        let check = SegmentCheck::ExactTraversal;
        let (mut found, mut total) = (0, PlannerStats::default());
        for seed in 0..3u64 {
            for radius in [0.0, 0.625, 1.3, 2.5] {
                for min in [1, 3, LOCAL_CLUSTER_MAX + 4] {
                    let mut rng = ChaCha8Rng::seed_from_u64(seed * 100 + min as u64);
                    let (nx, ny) = (150 + seed as usize * 17, 110);
                    let truth = truth(nx, ny, 9, 0, 0.7, &mut rng);
                    let mut map = truth.like(Cell::Unknown);
                    reveal(&mut map, &truth, 60, 50, 10);
                    let params = GlobalParams {
                        min_frontier_cells: min,
                        ..GlobalParams::default()
                    };
                    let mut planner = GlobalPlanner::new();
                    let mut pose = GridPose::new(Point2::new(60.3, 50.5), 0.0);
                    for step in 0..30 {
                        for _ in 0..rng.gen_range(1..4) {
                            change(&mut map, &truth, &mut rng);
                        }
                        if rng.gen_bool(0.6) {
                            pose = somewhere(&map, &mut rng);
                        }
                        let want = plan_drive_in_known(&map, radius, &pose, &params, check);
                        let got = planner.plan(&map, radius, &pose, &params, check);
                        assert_eq!(
                            got, want,
                            "seed {seed} radius {radius} clusters ≥ {min}, step {step}, \
                             at {:?}",
                            pose.position
                        );
                        planner.assert_layers_fresh(
                            &pose,
                            &format!("seed {seed} radius {radius} clusters ≥ {min}, step {step}"),
                        );
                        found += usize::from(got.is_some());
                    }
                    let stats = planner.stats();
                    total.plans += stats.plans;
                    total.rebuilds += stats.rebuilds;
                    total.reach_floods += stats.reach_floods;
                    total.tiles_changed += stats.tiles_changed;
                }
            }
        }
        // Every path of the planner taken, and most plans kept what they had.
        assert_eq!(total.plans, 3 * 4 * 3 * 30);
        eprintln!("{found} plans found a frontier; {total:?}");
        assert!(found > 300, "many plans find a frontier: {found}");
        assert!(
            total.rebuilds > 36 && total.rebuilds < total.plans / 5,
            "the window grew now and then: {total:?}"
        );
        // Random poses land in other parts of the map or on walls (a flood each), and random
        // losses cut the reachable space; a third of the plans still keep every layer.
        assert!(
            total.reach_floods > 20
                && total.plans - total.rebuilds - total.reach_floods > total.plans / 3,
            "the reachable space was flooded again only sometimes: {total:?}"
        );
        assert!(total.tiles_changed > total.plans, "{total:?}");
    }

    #[test]
    fn a_window_the_known_part_outgrows_is_derived_anew_inside_a_larger_map() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (nx, ny) = (420, 380);
        let truth = truth(nx, ny, 16, 8, 0.9, &mut rng);
        let mut windows_inside = 0;
        let (legs, stats) = drive_and_look(&truth, 1.3, (200, 184), 150, |planner| {
            let rect = planner.kept.as_ref().expect("a plan keeps a window").rect;
            // A window smaller than the map: the cells outside it must stay out of every layer.
            windows_inside += usize::from(rect.w < nx && rect.h < ny);
        });
        eprintln!("{legs} legs, {windows_inside} in a window inside the map; {stats:?}");
        assert!(legs >= 100, "{legs} legs");
        assert!(
            stats.rebuilds >= 3,
            "the known part outgrew its window at least twice: {stats:?}"
        );
        assert!(
            windows_inside >= 50,
            "{windows_inside} plans in a window inside the map"
        );
    }

    #[test]
    fn a_robot_that_drives_to_each_frontier_and_looks_keeps_every_layer() {
        for (seed, radius) in [(1u64, 0.0), (2, 0.625), (3, 2.5)] {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            // Doors the widest disc gets through; the robot starts in the middle of a room.
            let truth = truth(200, 160, 16, 8, 0.9, &mut rng);
            let (legs, stats) = drive_and_look(&truth, radius, (104, 88), 60, |_| {});
            assert!(legs >= 20, "seed {seed}: {legs} legs");
            assert_eq!(stats.reach_floods, 0, "seed {seed}: {stats:?}");
            assert!(
                stats.rebuilds <= 4,
                "seed {seed}: the window grew: {stats:?}"
            );
        }
    }

    #[test]
    fn a_map_of_another_geometry_a_radius_out_of_range_or_no_position_is_planned_afresh() {
        let check = SegmentCheck::ExactTraversal;
        let params = GlobalParams::default();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let truth = truth(80, 80, 16, 8, 0.9, &mut rng);
        let mut map = truth.like(Cell::Unknown);
        reveal(&mut map, &truth, 40, 40, 12);
        let pose = GridPose::new(Point2::new(40.0, 41.0), 0.0);
        let mut planner = GlobalPlanner::new();
        let first = planner.plan(&map, 1.3, &pose, &params, check);
        assert!(first.is_some());
        assert_eq!(planner.plan(&map, 1.3, &pose, &params, check), first);
        assert_eq!(planner.stats().rebuilds, 1, "the same map: kept");
        // Another radius, another cluster size, the map moved, the map grown: derived again.
        let mut grown = OccupancyGrid::new(80, 96, 0.05, Point2::new(3.0, 0.0), Cell::Unknown);
        for x in 0..80 {
            for y in 0..80 {
                grown.set(x, y, map.get(x, y));
            }
        }
        let other = GlobalParams {
            min_frontier_cells: 5,
            ..params
        };
        for (map, radius, params) in [
            (map.clone(), 2.0, params),
            (map.clone(), 2.0, other),
            (
                OccupancyGrid::from_occupancy_row_major(
                    80,
                    80,
                    0.05,
                    Point2::new(3.0, 0.0),
                    &map.occupancy_row_major(),
                )
                .expect("the same cells elsewhere"),
                2.0,
                other,
            ),
            (grown, 2.0, other),
        ] {
            let before = planner.stats().rebuilds;
            let want = plan_drive_in_known(&map, radius, &pose, &params, check);
            assert_eq!(planner.plan(&map, radius, &pose, &params, check), want);
            assert_eq!(planner.stats().rebuilds, before + 1);
        }
        // Out of range: planned as from scratch, nothing kept, no panic.
        for radius in [f64::NAN, f64::INFINITY, MAX_KEPT_RADIUS_VOX * 2.0] {
            let want = plan_drive_in_known(&map, radius, &pose, &params, check);
            assert_eq!(planner.plan(&map, radius, &pose, &params, check), want);
        }
        let nowhere = GridPose::new(Point2::new(f64::NAN, 3.0), 0.0);
        assert_eq!(planner.plan(&map, 1.3, &nowhere, &params, check), None);
        let blank = truth.like(Cell::Unknown);
        assert_eq!(planner.plan(&blank, 1.3, &pose, &params, check), None);
    }
}
