//! Frontiers (docs/original-code.md §6.1–6.2): unknown cells 4-adjacent to the free space reachable from the
//! robot, grouped 8-connected, clusters under a minimum size dropped; and the local-minimum test on L_t.
//!
//! Also the small flood-fill helpers (4-connected component, cross dilation) that the explorable-area
//! computation shares.

use crate::grid::{Cell, OccupancyGrid};

/// Cells of the 4-connected component of `mask` containing `start` (which must be in `mask`).
pub fn component_4(mask: &[bool], nx: usize, ny: usize, start: (usize, usize)) -> Vec<bool> {
    let mut out = vec![false; nx * ny];
    let s = start.0 * ny + start.1;
    if !mask[s] {
        return out;
    }
    let mut stack = vec![s];
    out[s] = true;
    while let Some(i) = stack.pop() {
        let (x, y) = (i / ny, i % ny);
        let mut push = |j: usize| {
            if mask[j] && !out[j] {
                out[j] = true;
                stack.push(j);
            }
        };
        if x > 0 {
            push(i - ny);
        }
        if x + 1 < nx {
            push(i + ny);
        }
        if y > 0 {
            push(i - 1);
        }
        if y + 1 < ny {
            push(i + 1);
        }
    }
    out
}

/// `mask` dilated once with the 4-neighbour cross (scipy's default structure).
pub fn dilate_cross(mask: &[bool], nx: usize, ny: usize) -> Vec<bool> {
    let mut out = mask.to_vec();
    for x in 0..nx {
        for y in 0..ny {
            let i = x * ny + y;
            if mask[i] {
                continue;
            }
            out[i] = (x > 0 && mask[i - ny])
                || (x + 1 < nx && mask[i + ny])
                || (y > 0 && mask[i - 1])
                || (y + 1 < ny && mask[i + 1]);
        }
    }
    out
}

/// Which cell the free space reachable from the robot grows from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ReachableFrom {
    /// The authors' rule: the floored position. If that cell is not free, "reachable" becomes every
    /// non-free cell (their scipy label-0 edge case), so almost every unknown cell is a frontier.
    FlooredCellPaperQuirk,
    /// The cell the robot is in (rounded half to even); if it is not free, off the map or the
    /// position is not finite (NaN), nothing is reachable.
    Cell,
}

/// The cell a start position (grid coordinates) stands in under [`ReachableFrom::Cell`]: rounded
/// half to even; `None` when that is off a grid of `nx × ny` cells or the position is not finite.
pub(crate) fn start_cell(start: (f64, f64), nx: usize, ny: usize) -> Option<(usize, usize)> {
    let (sx, sy) = (start.0.round_ties_even(), start.1.round_ties_even());
    let on_map = |v: f64, n: usize| v.is_finite() && v >= 0.0 && v < n as f64;
    (on_map(sx, nx) && on_map(sy, ny)).then_some((sx as usize, sy as usize))
}

/// The free cells of `map` 4-connected to `start` (none when `start` is not free).
pub(crate) fn reachable_free(map: &OccupancyGrid, start: (usize, usize)) -> Vec<bool> {
    let free: Vec<bool> = map.cells().iter().map(|c| *c == Cell::Free).collect();
    component_4(&free, map.size_x(), map.size_y(), start)
}

/// The unknown cells of `map` in `reachable` or 4-adjacent to one of its cells: the frontier
/// before its clusters are counted.
pub(crate) fn raw_frontier(map: &OccupancyGrid, reachable: &[bool]) -> Vec<bool> {
    let dilated = dilate_cross(reachable, map.size_x(), map.size_y());
    map.cells()
        .iter()
        .zip(&dilated)
        .map(|(c, d)| *c == Cell::Unknown && *d)
        .collect()
}

/// A cluster of frontier cells (8-connected), with its cells as `(x, y)` in row-major order.
#[derive(Clone, Debug, PartialEq)]
pub struct FrontierCluster {
    /// The cluster's cells.
    pub cells: Vec<(usize, usize)>,
}

/// Frontier cells of `map` from `start` (grid coordinates), in row-major order, after dropping
/// 8-connected clusters smaller than `min_cluster_size` cells.
pub fn frontier_cells(
    map: &OccupancyGrid,
    start: (f64, f64),
    rule: ReachableFrom,
    min_cluster_size: usize,
) -> Vec<(usize, usize)> {
    frontier_clusters(map, start, rule, min_cluster_size)
        .into_iter()
        .flat_map(|c| c.cells)
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect()
}

/// [`frontier_cells`] on the known part of `map` only: the same cells, at the cost of the explored
/// area rather than of the map (a building at 0.05 m is millions of cells, most of them unknown).
///
/// Under [`ReachableFrom::Cell`] every frontier cell is an unknown cell beside a reachable free
/// one, so it lies within one cell of the known cells' box, and its 8-connected cluster with it:
/// the box grown by two cells, with the start's cell and an even origin (so the start's
/// round-half-to-even cell is the same cell), holds every frontier and every cell they are tested
/// against. The paper's quirk (the start's floored cell; every non-free cell reachable when that
/// cell is not free) is cut the same way from a free start cell (a floor commutes with a whole-cell
/// shift) and computed on the whole map from any other. Under [`ReachableFrom::Cell`] a start that
/// is not a finite position has no cell: no frontier.
pub fn frontier_cells_in_known(
    map: &OccupancyGrid,
    start: (f64, f64),
    rule: ReachableFrom,
    min_cluster_size: usize,
) -> Vec<(usize, usize)> {
    let (nx, ny) = (map.size_x(), map.size_y());
    let start_cell = match rule {
        ReachableFrom::FlooredCellPaperQuirk => {
            // The cell `frontier_clusters` starts from (its saturating casts included).
            let (fx, fy) = (start.0.floor() as i64, start.1.floor() as i64);
            if map.get_checked(fx, fy) != Some(Cell::Free) {
                return frontier_cells(map, start, rule, min_cluster_size);
            }
            (fx as usize, fy as usize)
        }
        // A start's cell not on the map is not free: nothing is reachable.
        ReachableFrom::Cell => match start_cell(start, nx, ny) {
            Some(cell) => cell,
            None => return Vec::new(),
        },
    };
    let Some(known) = map.known_bounds() else {
        return Vec::new();
    };
    let rect = known
        .with_cell(start_cell.0, start_cell.1)
        .grown(2, nx, ny)
        .with_even_origin();
    let (x0, y0) = (rect.x0, rect.y0);
    frontier_cells(
        &map.cropped(rect),
        (start.0 - x0 as f64, start.1 - y0 as f64),
        rule,
        min_cluster_size,
    )
    .into_iter()
    .map(|(x, y)| (x + x0, y + y0))
    .collect()
}

/// Frontier clusters of `map` from `start` (see [`frontier_cells`]); clusters are ordered by their first
/// cell in row-major order.
pub fn frontier_clusters(
    map: &OccupancyGrid,
    start: (f64, f64),
    rule: ReachableFrom,
    min_cluster_size: usize,
) -> Vec<FrontierCluster> {
    let (nx, ny) = (map.size_x(), map.size_y());
    // The start's cell if it is free (the paper's floor with its saturating casts).
    let start_free = match rule {
        ReachableFrom::FlooredCellPaperQuirk => {
            let (fx, fy) = (start.0.floor() as i64, start.1.floor() as i64);
            (map.get_checked(fx, fy) == Some(Cell::Free)).then_some((fx as usize, fy as usize))
        }
        ReachableFrom::Cell => {
            start_cell(start, nx, ny).filter(|&(x, y)| map.get(x, y) == Cell::Free)
        }
    };
    let reachable = match (start_free, rule) {
        (Some(cell), _) => reachable_free(map, cell),
        (None, ReachableFrom::FlooredCellPaperQuirk) => {
            map.cells().iter().map(|c| *c != Cell::Free).collect()
        }
        (None, ReachableFrom::Cell) => return Vec::new(),
    };
    cluster_8(&raw_frontier(map, &reachable), nx, ny)
        .into_iter()
        .filter(|c| c.cells.len() >= min_cluster_size)
        .collect()
}

/// 8-connected clusters of `mask`, each with its cells sorted row-major.
pub(crate) fn cluster_8(mask: &[bool], nx: usize, ny: usize) -> Vec<FrontierCluster> {
    let mut seen = vec![false; nx * ny];
    let mut clusters = Vec::new();
    for s in 0..nx * ny {
        if !mask[s] || seen[s] {
            continue;
        }
        seen[s] = true;
        let mut stack = vec![s];
        let mut cells = Vec::new();
        while let Some(i) = stack.pop() {
            let (x, y) = (i / ny, i % ny);
            cells.push((x, y));
            for dx in -1i64..=1 {
                for dy in -1i64..=1 {
                    let (xx, yy) = (x as i64 + dx, y as i64 + dy);
                    if xx < 0 || yy < 0 || xx >= nx as i64 || yy >= ny as i64 {
                        continue;
                    }
                    let j = xx as usize * ny + yy as usize;
                    if mask[j] && !seen[j] {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
        cells.sort_unstable();
        clusters.push(FrontierCluster { cells });
    }
    clusters
}

/// The local-minimum test (docs/original-code.md §6.2): no frontier cluster of at least `min_cluster_size`
/// cells is reachable inside the local map from its centre cell.
pub fn is_local_minimum(
    local: &OccupancyGrid,
    rule: ReachableFrom,
    min_cluster_size: usize,
) -> bool {
    let centre = ((local.size_x() / 2) as f64, (local.size_y() / 2) as f64);
    frontier_clusters(local, centre, rule, min_cluster_size).is_empty()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use nalgebra::Point2;

    /// Parses an ASCII fixture: line i = x index i, character j = y index j (`.` free, `#`, `?`).
    pub(crate) fn fixture(s: &str) -> OccupancyGrid {
        let lines: Vec<&str> = s.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
        let mut g = OccupancyGrid::new(
            lines.len(),
            lines[0].len(),
            0.2,
            Point2::origin(),
            Cell::Unknown,
        );
        for (x, l) in lines.iter().enumerate() {
            for (y, ch) in l.chars().enumerate() {
                let c = match ch {
                    '.' => Cell::Free,
                    '#' => Cell::Occupied,
                    _ => Cell::Unknown,
                };
                g.set(x, y, c);
            }
        }
        g
    }

    #[test]
    fn frontiers_are_unknown_cells_next_to_reachable_free_space() {
        let g = fixture(
            "
            ########
            #....#??
            #....#??
            #.....??
            ########
            ",
        );
        let f = frontier_cells(&g, (1.0, 1.0), ReachableFrom::Cell, 1);
        assert_eq!(f, vec![(3, 6)]);
        // A single-cell frontier is dropped by the size filter of 3.
        assert!(frontier_cells(&g, (1.0, 1.0), ReachableFrom::Cell, 3).is_empty());
    }

    #[test]
    fn unreachable_unknown_space_is_not_a_frontier() {
        let g = fixture(
            "
            #######
            #..#..?
            #..#..?
            #..#..?
            #######
            ",
        );
        assert!(frontier_cells(&g, (2.0, 1.0), ReachableFrom::Cell, 1).is_empty());
        assert_eq!(
            frontier_cells(&g, (2.0, 5.0), ReachableFrom::Cell, 3).len(),
            3
        );
    }

    #[test]
    fn a_start_off_the_map_or_not_a_number_reaches_nothing() {
        // Free on every edge but one unknown corner: a start clamped or cast onto the map would
        // find the frontier.
        let g = fixture(
            "
            ...?
            ....
            ....
            ",
        );
        for start in [(1.0, 1.0), (2.4, 1.0), (1.0, 3.4), (-0.4, 0.0)] {
            assert_eq!(
                frontier_cells(&g, start, ReachableFrom::Cell, 1),
                vec![(0, 3)],
                "{start:?}"
            );
        }
        // Off the map on each side (2.6 rounds to 3, past the last row), not a number (a NaN's
        // saturating cast would be index 0, a free cell), and an unknown start cell.
        let starts = [
            (2.6, 1.0),
            (1.0, 3.6),
            (-1.0, 1.0),
            (1.0, -1.0),
            (f64::INFINITY, 1.0),
            (f64::NAN, 1.0),
            (1.0, f64::NAN),
            (0.0, 3.0),
        ];
        for start in starts {
            assert!(
                frontier_cells(&g, start, ReachableFrom::Cell, 1).is_empty(),
                "{start:?}"
            );
            assert!(
                frontier_cells_in_known(&g, start, ReachableFrom::Cell, 1).is_empty(),
                "{start:?}"
            );
        }
    }

    #[test]
    fn paper_quirk_treats_a_blocked_start_as_everything_reachable() {
        let g = fixture(
            "
            ####
            #.#?
            ####
            ",
        );
        assert!(frontier_cells(&g, (0.0, 0.0), ReachableFrom::Cell, 1).is_empty());
        assert_eq!(
            frontier_cells(&g, (0.0, 0.0), ReachableFrom::FlooredCellPaperQuirk, 1),
            vec![(1, 3)]
        );
    }

    #[test]
    fn explorable_area_dilates_the_free_component() {
        let g = fixture(
            "
            #####
            #..##
            #####
            ",
        );
        let free: Vec<bool> = g.cells().iter().map(|c| *c == Cell::Free).collect();
        let comp = component_4(&free, 3, 5, (1, 1));
        assert_eq!(comp.iter().filter(|b| **b).count(), 2);
        // 2 free + 6 wall cells 4-adjacent to them.
        assert_eq!(dilate_cross(&comp, 3, 5).iter().filter(|b| **b).count(), 8);
    }
}
