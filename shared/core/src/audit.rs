//! An after-the-fact audit of a driven trajectory against the ground truth, independent of the
//! simulator: it shares no code with the move-acceptance checks of [`crate::sim`] (no
//! `segment_all`, no `traverse_cells`), only the grid's cell convention (cell centres at integers,
//! round half to even).
//!
//! Every pose must lie on a free cell; every driven segment is sampled every 1/64 voxel and each
//! sample's cell must be free (a sample exactly on a cell boundary or corner may take any free cell
//! it touches: grazing a wall is not entering it), and where two samples in a row change cell diagonally at least one
//! of the two cells beside the corner must be free (a point robot cannot squeeze between two
//! obstacles that touch at a corner). Teleports (the paper preset's global moves) are not driven:
//! only their target pose is checked. The audit also adds up the driven length, which must equal
//! the distance the episode reports.

use crate::episode::EpisodeResult;
use crate::grid::{Cell, OccupancyGrid};
use nalgebra::Point2;

/// Samples per voxel along a driven segment.
pub const SAMPLES_PER_VOXEL: f64 = 64.0;

/// What the audit found wrong with one trajectory point or segment.
#[derive(Clone, Debug, PartialEq)]
pub struct Violation {
    /// Index of the trajectory point (the segment's end for a segment).
    pub index: usize,
    /// What is wrong, with the cell and the positions (grid coordinates).
    pub problem: String,
}

/// The audit of one episode.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Audit {
    /// Driven (non-teleport) segments checked.
    pub segments: usize,
    /// Their total length (voxels).
    pub driven_vox: f64,
    /// Everything that went through or onto an obstacle (empty for a clean run).
    pub violations: Vec<Violation>,
}

fn cell_of(p: Point2<f64>) -> (i64, i64) {
    (p.x.round_ties_even() as i64, p.y.round_ties_even() as i64)
}

fn free(truth: &OccupancyGrid, (x, y): (i64, i64)) -> bool {
    truth.get_checked(x, y) == Some(Cell::Free)
}

/// Within this of a cell boundary (grid units) a point touches the cells on both sides.
const ON_BOUNDARY: f64 = 1e-9;

/// The cell indices along one axis that a coordinate touches: its own, and the neighbour when it
/// lies on the boundary between them.
fn touched_indices(v: f64) -> ([i64; 2], usize) {
    let own = v.round_ties_even() as i64;
    if ((v - v.floor()) - 0.5).abs() < ON_BOUNDARY {
        let lo = v.floor() as i64;
        ([own, if own == lo { lo + 1 } else { lo }], 2)
    } else {
        ([own, own], 1)
    }
}

/// The cell a point occupies for the audit: its own cell if free, else — when it lies exactly on a
/// cell boundary or corner — a free cell it touches (grazing a wall is not entering it); `None` if
/// every cell it touches is not free.
fn free_cell_at(truth: &OccupancyGrid, p: Point2<f64>) -> Option<(i64, i64)> {
    let (xs, nx) = touched_indices(p.x);
    let (ys, ny) = touched_indices(p.y);
    xs[..nx]
        .iter()
        .flat_map(|&x| ys[..ny].iter().map(move |&y| (x, y)))
        .find(|&c| free(truth, c))
}

/// One driven (not teleported) segment of a trajectory with a finite length: it starts at point
/// `i` and ends at point `i + 1` (grid coordinates), `len` voxels long.
struct Segment {
    i: usize,
    a: Point2<f64>,
    b: Point2<f64>,
    len: f64,
}

/// The driven segments of `traj` (a non-finite one is reported by the pose checks).
fn driven_segments(traj: &[crate::episode::TrajectoryPoint]) -> impl Iterator<Item = Segment> + '_ {
    traj.windows(2).enumerate().filter_map(|(i, w)| {
        let (a, b) = (w[0].pose.position, w[1].pose.position);
        let len = (b - a).norm();
        (!w[1].teleported && len.is_finite()).then_some(Segment { i, a, b, len })
    })
}

/// Audits `result.trajectory` against `truth` (see the module doc).
pub fn audit_trajectory(truth: &OccupancyGrid, result: &EpisodeResult) -> Audit {
    let mut audit = Audit::default();
    let traj = &result.trajectory;
    for (i, p) in traj.iter().enumerate() {
        let q = p.pose.position;
        if !(q.x.is_finite() && q.y.is_finite() && p.pose.yaw_rad.is_finite()) {
            audit.violations.push(Violation {
                index: i,
                problem: format!("pose {:?} is not finite", p.pose),
            });
        } else if free_cell_at(truth, q).is_none() {
            audit.violations.push(Violation {
                index: i,
                problem: format!(
                    "pose ({:.3}, {:.3}) is on cell {:?}, which is not free",
                    q.x,
                    q.y,
                    cell_of(q)
                ),
            });
        }
    }
    for Segment { i, a, b, len } in driven_segments(traj) {
        let d = b - a;
        audit.segments += 1;
        audit.driven_vox += len;
        let n = (len * SAMPLES_PER_VOXEL).ceil().max(1.0) as usize;
        let mut prev = free_cell_at(truth, a).unwrap_or_else(|| cell_of(a));
        for k in 1..=n {
            let sample = a + d * (k as f64 / n as f64);
            let (c, problem) = match free_cell_at(truth, sample) {
                None => (
                    cell_of(sample),
                    Some(format!(
                        "passes through cell {:?}, which is not free",
                        cell_of(sample)
                    )),
                ),
                Some(c) => (c, None),
            };
            let problem = if problem.is_some() {
                problem
            } else if c.0 != prev.0
                && c.1 != prev.1
                && !free(truth, (prev.0, c.1))
                && !free(truth, (c.0, prev.1))
            {
                Some(format!(
                    "squeezes between the obstacles at {:?} and {:?}",
                    (prev.0, c.1),
                    (c.0, prev.1)
                ))
            } else {
                None
            };
            if let Some(problem) = problem {
                audit.violations.push(Violation {
                    index: i + 1,
                    problem: format!(
                        "segment ({:.3}, {:.3}) -> ({:.3}, {:.3}) {problem}",
                        a.x, a.y, b.x, b.y
                    ),
                });
                break;
            }
            prev = c;
        }
    }
    let body = result.config.robot.radius_m / truth.resolution_m();
    if body > 0.0 {
        audit_clearance(truth, result, body, &mut audit);
    }
    audit
}

/// Distance (voxels) from `p` to the nearest cell of `truth` that is not free (or outside it),
/// searched by brute force within `radius + 2` voxels; infinity when none is that close.
fn clearance(truth: &OccupancyGrid, p: Point2<f64>, radius_vox: f64) -> f64 {
    let reach = radius_vox.ceil() as i64 + 2;
    let (px, py) = cell_of(p);
    let mut best = f64::INFINITY;
    for x in px - reach..=px + reach {
        for y in py - reach..=py + reach {
            if free(truth, (x, y)) {
                continue;
            }
            let dx = ((p.x - x as f64).abs() - 0.5).max(0.0);
            let dy = ((p.y - y as f64).abs() - 0.5).max(0.0);
            best = best.min((dx * dx + dy * dy).sqrt());
        }
    }
    best
}

/// The body's check: every pose and every driven sample at least `radius_vox` from a blocked cell.
fn audit_clearance(
    truth: &OccupancyGrid,
    result: &EpisodeResult,
    radius_vox: f64,
    audit: &mut Audit,
) {
    const SLACK_VOX: f64 = 1e-6;
    let traj = &result.trajectory;
    let too_close = |p: Point2<f64>| {
        let d = clearance(truth, p, radius_vox);
        (d < radius_vox - SLACK_VOX).then_some(d)
    };
    for (i, p) in traj.iter().enumerate() {
        let q = p.pose.position;
        if !(q.x.is_finite() && q.y.is_finite()) {
            continue; // reported by the point checks
        }
        if let Some(d) = too_close(q) {
            audit.violations.push(Violation {
                index: i,
                problem: format!(
                    "the body (radius {radius_vox:.3} voxels) at ({:.3}, {:.3}) is {d:.3} voxels from a wall",
                    q.x, q.y
                ),
            });
        }
    }
    for Segment { i, a, b, len } in driven_segments(traj) {
        let d = b - a;
        let n = (len * SAMPLES_PER_VOXEL).ceil().max(1.0) as usize;
        if let Some((sample, dist)) = (1..n)
            .map(|k| a + d * (k as f64 / n as f64))
            .find_map(|s| too_close(s).map(|dist| (s, dist)))
        {
            audit.violations.push(Violation {
                index: i + 1,
                problem: format!(
                    "segment ({:.3}, {:.3}) -> ({:.3}, {:.3}): the body passes {dist:.3} voxels from a wall at ({:.3}, {:.3})",
                    a.x, a.y, b.x, b.y, sample.x, sample.y
                ),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{EndReason, EpisodeConfig, Preset, TrajectoryPoint};
    use crate::grid::GridPose;
    use crate::mapfile::parse_text_grid;
    use std::path::Path;

    fn result(truth: &OccupancyGrid, points: &[(f64, f64, bool)]) -> EpisodeResult {
        EpisodeResult {
            method: "test".into(),
            world: "test".into(),
            config: EpisodeConfig::preset(Preset::Default, truth.resolution_m()),
            explorable_cells: 1,
            series: Vec::new(),
            end_reason: EndReason::Complete,
            end_time_s: 0.0,
            distance_vox: 0.0,
            local_steps: 0,
            global_calls: Default::default(),
            plan_ms: Vec::new(),
            true_utility: Vec::new(),
            collisions: 0,
            trajectory: points
                .iter()
                .map(|&(x, y, teleported)| TrajectoryPoint {
                    pose: GridPose::new(Point2::new(x, y), 0.0),
                    teleported,
                })
                .collect(),
            last_plan: None,
            final_map: truth.clone(),
        }
    }

    #[test]
    fn the_audit_finds_walls_corners_and_bad_poses_and_passes_clean_paths() {
        // x = line, y = column: a wall at x = 2 with doors at y = 3 and y = 5; the obstacles
        // (4, 2) and (5, 3) touch at a corner.
        let truth = parse_text_grid(
            "#######\n#.....#\n###.#.#\n#.....#\n#.#...#\n#..#..#\n#.....#\n#######\n",
            0.1,
            Path::new("audit.txt"),
        )
        .expect("grid");
        let a = audit_trajectory(
            &truth,
            &result(&truth, &[(1.0, 1.0, false), (1.0, 5.0, false)]),
        );
        assert!(a.violations.is_empty(), "{:?}", a.violations);
        assert_eq!(a.segments, 1);
        assert!((a.driven_vox - 4.0).abs() < 1e-12);
        // Straight through the wall at x = 2.
        let a = audit_trajectory(
            &truth,
            &result(&truth, &[(1.0, 1.0, false), (3.0, 1.0, false)]),
        );
        assert_eq!(a.violations.len(), 1, "{:?}", a.violations);
        assert!(
            a.violations[0].problem.contains("(2, 1)"),
            "{:?}",
            a.violations
        );
        // Through the door: clean.
        let a = audit_trajectory(
            &truth,
            &result(&truth, &[(1.0, 3.0, false), (3.0, 3.0, false)]),
        );
        assert!(a.violations.is_empty(), "{:?}", a.violations);
        // (4, 3) -> (5, 2) runs through the corner that (4, 2) and (5, 3) share: both ends free,
        // every sample on a free cell, yet no robot fits through.
        let a = audit_trajectory(
            &truth,
            &result(&truth, &[(4.0, 3.0, false), (5.0, 2.0, false)]),
        );
        assert!(
            a.violations.iter().any(|v| v.problem.contains("squeezes")),
            "{:?}",
            a.violations
        );
        // A teleport through the wall is not driven; its target must still be free.
        let a = audit_trajectory(
            &truth,
            &result(&truth, &[(1.0, 1.0, false), (3.0, 1.0, true)]),
        );
        assert!(a.violations.is_empty() && a.segments == 0, "{a:?}");
        let a = audit_trajectory(
            &truth,
            &result(&truth, &[(1.0, 1.0, false), (2.0, 1.0, true)]),
        );
        assert!(a.violations[0].problem.contains("not free"), "{a:?}");
        let a = audit_trajectory(&truth, &result(&truth, &[(f64::NAN, 1.0, false)]));
        assert!(a.violations[0].problem.contains("not finite"), "{a:?}");
    }

    #[test]
    fn a_body_must_keep_its_radius_from_every_wall() {
        // A free room 9 × 9 inside walls, 0.1 m cells: the walls' squares end at 0.5 and 9.5.
        let mut text = String::from("###########\n");
        for _ in 0..9 {
            text.push_str("#.........#\n");
        }
        text.push_str("###########\n");
        let truth = parse_text_grid(&text, 0.1, Path::new("room.txt")).expect("grid");
        let with_radius = |r_m: f64, points: &[(f64, f64, bool)]| {
            let mut res = result(&truth, points);
            res.config.robot.radius_m = r_m;
            audit_trajectory(&truth, &res)
        };
        // Along the middle, 0.2 m radius (2 voxels): 3 voxels from the walls, clean.
        let a = with_radius(0.2, &[(5.0, 3.5, false), (5.0, 6.5, false)]);
        assert!(a.violations.is_empty(), "{:?}", a.violations);
        // The same path for a 0.35 m body: both ends and the samples are 3 voxels from a wall.
        let a = with_radius(0.35, &[(5.0, 3.5, false), (5.0, 6.5, false)]);
        assert_eq!(a.violations.len(), 3, "{:?}", a.violations);
        // Exactly the radius from the walls is touching, not overlapping; 1.5 voxels is a hit.
        let a = with_radius(0.2, &[(2.5, 2.5, false), (2.5, 7.5, false)]);
        assert!(a.violations.is_empty(), "{:?}", a.violations);
        let a = with_radius(0.2, &[(2.0, 2.5, false), (2.0, 7.5, false)]);
        assert!(
            a.violations.iter().all(|v| v.problem.contains("body")),
            "{:?}",
            a.violations
        );
        assert_eq!(a.violations.len(), 3, "{:?}", a.violations);
        // A point robot is not held to any clearance.
        let a = with_radius(0.0, &[(1.0, 1.0, false), (1.0, 9.0, false)]);
        assert!(a.violations.is_empty(), "{:?}", a.violations);
    }

    #[test]
    fn grazing_an_obstacle_edge_is_not_entering_it_and_crossing_it_still_is() {
        // One occupied cell (2, 2) in a free room (x = line, y = column): it spans [1.5, 2.5]².
        let truth = parse_text_grid(
            "#######\n#.....#\n#.#...#\n#.....#\n#.....#\n#.....#\n#######\n",
            0.1,
            Path::new("edge.txt"),
        )
        .expect("grid");
        assert_eq!(truth.get(2, 2), Cell::Occupied);
        // Along its edge x = 1.5: every sample touches (1, y) and (2, y); round half to even alone
        // would put the samples beside the obstacle onto it.
        let a = audit_trajectory(
            &truth,
            &result(&truth, &[(1.5, 1.0, false), (1.5, 3.0, false)]),
        );
        assert!(a.violations.is_empty(), "{:?}", a.violations);
        // Straight through it is still caught.
        let a = audit_trajectory(
            &truth,
            &result(&truth, &[(2.0, 1.0, false), (2.0, 3.0, false)]),
        );
        assert!(
            a.violations.iter().any(|v| v.problem.contains("(2, 2)")),
            "{:?}",
            a.violations
        );
        // Just inside the edge (x = 1.6) is inside.
        let a = audit_trajectory(
            &truth,
            &result(&truth, &[(1.6, 1.0, false), (1.6, 3.0, false)]),
        );
        assert!(!a.violations.is_empty(), "1.6 is inside the obstacle");
    }
}
