//! RH-NBVP, the receding-horizon next-best-view baseline (docs/original-code.md §7): a random tree of short
//! edges around the robot, node gain = parent gain + visible unknown · exp(−λ · edge length), execute the
//! first edge of the best branch, keep that branch as the next tree.

use super::{Candidate, LocalPlan, LocalPlanner, PlanContext, PlannerError, ScoredCandidate};
use crate::grid::{Cell, GridPose, OccupancyGrid};
use crate::sensor::GainScratch;
use nalgebra::{Point2, Vector2};
use rand::{Rng, RngCore};
use std::f64::consts::TAU;

#[derive(Clone, Debug)]
struct Node {
    position: Point2<f64>,
    yaw_rad: f64,
    gain: f64,
    children: Vec<usize>,
}

/// The RH-NBVP planner with the original's parameters (λ = 0.5 per voxel, edges ≤ 5 voxels).
#[derive(Clone, Debug)]
pub struct NbvpPlanner {
    /// Tree size target: the tree is topped up to `n_samples + 1` nodes each step.
    pub n_samples: usize,
    /// Gain decay per voxel of edge length.
    pub lambda_per_vox: f64,
    /// Longest edge (voxels); farther samples are rejected, not steered.
    pub max_edge_vox: f64,
    /// Try cap while no node could be added (10 000 in the original).
    pub max_tries_without_node: usize,
    nodes: Vec<Node>,
    chosen: Option<usize>,
    scratch: GainScratch,
}

impl NbvpPlanner {
    /// RH-NBVP with `n` samples and the original's parameters.
    pub fn new(n: usize) -> Self {
        Self {
            n_samples: n,
            lambda_per_vox: 0.5,
            max_edge_vox: 5.0,
            max_tries_without_node: 10_000,
            nodes: Vec::new(),
            chosen: None,
            scratch: GainScratch::default(),
        }
    }

    fn visible(&mut self, ctx: &PlanContext<'_>, position: Point2<f64>, yaw_rad: f64) -> f64 {
        ctx.sensor.visible_unknown(
            ctx.observed,
            &GridPose::new(position, yaw_rad),
            &mut self.scratch,
        ) as f64
    }

    fn reset_at(&mut self, pose: GridPose) {
        self.nodes = vec![Node {
            position: pose.position,
            yaw_rad: pose.yaw_rad,
            gain: 0.0,
            children: Vec::new(),
        }];
        self.chosen = None;
    }

    fn nearest(&self, p: Point2<f64>) -> (usize, f64) {
        let mut best = (0, f64::INFINITY);
        for (i, n) in self.nodes.iter().enumerate() {
            let d = (n.position - p).norm();
            if d < best.1 {
                best = (i, d);
            }
        }
        best
    }

    /// Tries to add one random node; returns whether it was added.
    fn add_sample(&mut self, ctx: &PlanContext<'_>, rng: &mut dyn RngCore) -> bool {
        let h = ctx.half_extent_vox;
        let root = self.nodes[0].position;
        let p = root + Vector2::new(rng.gen_range(-h..=h) as f64, rng.gen_range(-h..=h) as f64);
        let (parent, dist) = self.nearest(p);
        if dist > self.max_edge_vox {
            return false;
        }
        let from = self.nodes[parent].position;
        if !edge_is_feasible(ctx, from, p) {
            return false;
        }
        let yaw = rng.gen_range(0.0..1.0) * TAU;
        let gain = self.nodes[parent].gain
            + self.visible(ctx, p, yaw) * (-self.lambda_per_vox * dist).exp();
        let id = self.nodes.len();
        self.nodes.push(Node {
            position: p,
            yaw_rad: yaw,
            gain,
            children: Vec::new(),
        });
        self.nodes[parent].children.push(id);
        true
    }

    fn best_in_subtree(&self, i: usize) -> f64 {
        let n = &self.nodes[i];
        n.children
            .iter()
            .map(|&c| self.best_in_subtree(c))
            .fold(n.gain, f64::max)
    }

    /// Keeps the subtree of `new_root` as the tree, gains recomputed on the current map.
    fn reroot(&mut self, ctx: &PlanContext<'_>, new_root: usize) {
        let old = std::mem::take(&mut self.nodes);
        let mut order = vec![(new_root, None::<usize>)];
        while let Some((oi, parent)) = order.pop() {
            let id = self.nodes.len();
            let n = &old[oi];
            let gain = match parent {
                None => 0.0,
                Some(p) => {
                    let d = (n.position - self.nodes[p].position).norm();
                    self.nodes[p].gain
                        + self.visible(ctx, n.position, n.yaw_rad)
                            * (-self.lambda_per_vox * d).exp()
                }
            };
            self.nodes.push(Node {
                position: n.position,
                yaw_rad: n.yaw_rad,
                gain,
                children: Vec::new(),
            });
            if let Some(p) = parent {
                self.nodes[p].children.push(id);
            }
            for &c in old[oi].children.iter().rev() {
                order.push((c, Some(id)));
            }
        }
        self.chosen = None;
    }
}

/// An edge the tree may grow: the original's sampled check *and* the segment rule the simulator
/// executes moves with (`ctx.segment_check`, on the robot's free space; the parent may be any node, so
/// not [`PlanContext::is_feasible`], which starts at the robot). The sampled check alone cuts
/// corners — a diagonal edge through a cell corner never looks at the two cells beside it — and
/// the simulator refused such moves as collisions (91 of 1000 soak episodes).
fn edge_is_feasible(ctx: &PlanContext<'_>, from: Point2<f64>, to: Point2<f64>) -> bool {
    edge_is_safe(ctx.free_space, from, to)
        && crate::sim::is_safe(ctx.free_space, from, to - from, ctx.segment_check)
}

/// The original's vector-mode edge check: `max(1, ceil(len / 0.1))` points from `from` to `to`, both
/// ends included, each rounded half-to-even and clamped, must all be known free.
fn edge_is_safe(observed: &OccupancyGrid, from: Point2<f64>, to: Point2<f64>) -> bool {
    let delta = to - from;
    let m = ((delta.norm() / 0.1).ceil() as usize).max(1);
    (0..m).all(|k| {
        let f = if m > 1 {
            k as f64 / (m - 1) as f64
        } else {
            0.0
        };
        let (x, y) = observed.clamp_cell(from.x + delta.x * f, from.y + delta.y * f);
        observed.get(x, y) == Cell::Free
    })
}

impl LocalPlanner for NbvpPlanner {
    fn name(&self) -> String {
        "nbvp".into()
    }

    fn plan(
        &mut self,
        ctx: &PlanContext<'_>,
        rng: &mut dyn RngCore,
    ) -> Result<Option<LocalPlan>, PlannerError> {
        if self.nodes.is_empty() || (self.nodes[0].position - ctx.pose.position).norm() > 1e-9 {
            self.reset_at(ctx.pose);
        }
        let to_add = (self.n_samples + 1).saturating_sub(self.nodes.len());
        let (mut added, mut tries) = (0, 0usize);
        // The original loops until a node was added and `to_add` were added; the cap applies only while
        // nothing could be added. A hard cap of 100× keeps a pathological map from looping forever.
        while added < to_add {
            tries += 1;
            if self.add_sample(ctx, rng) {
                added += 1;
            }
            if (added == 0 && tries >= self.max_tries_without_node)
                || tries >= 100 * self.max_tries_without_node
            {
                break;
            }
        }
        let root = &self.nodes[0];
        let Some((child, value)) = root
            .children
            .iter()
            .map(|&c| (c, self.best_in_subtree(c)))
            .fold(None, |best: Option<(usize, f64)>, (c, v)| match best {
                Some((_, bv)) if bv >= v => best,
                _ => Some((c, v)),
            })
        else {
            return Ok(None);
        };
        self.chosen = Some(child);
        let n = &self.nodes[child];
        let candidate = Candidate {
            offset_vox: n.position - root.position,
            yaw_rad: n.yaw_rad,
            predicted_gain: None,
        };
        let scored = |i: usize| {
            let n = &self.nodes[i];
            ScoredCandidate {
                candidate: Candidate::new(
                    n.position.x - root.position.x,
                    n.position.y - root.position.y,
                    n.yaw_rad,
                ),
                gain: n.gain,
                utility: n.gain,
            }
        };
        Ok(Some(LocalPlan {
            chosen: ScoredCandidate {
                candidate,
                gain: value,
                utility: value,
            },
            candidates: (1..self.nodes.len()).map(scored).collect(),
            tries,
        }))
    }

    fn after_move(&mut self, ctx: &PlanContext<'_>, _plan: &LocalPlan) {
        match self.chosen {
            Some(c) if (self.nodes[c].position - ctx.pose.position).norm() <= 1e-9 => {
                self.reroot(ctx, c)
            }
            _ => self.reset_at(ctx.pose),
        }
    }

    fn reset(&mut self) {
        self.nodes.clear();
        self.chosen = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encoding::LocalMap;
    use crate::motion::{MotionModel, RobotProfile};
    use crate::sensor::{Sensor, SensorModel};
    use crate::sim::SegmentCheck;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn nbvp_moves_along_short_safe_edges_and_keeps_its_branch() {
        let mut map = OccupancyGrid::new(100, 100, 0.2, Point2::origin(), Cell::Unknown);
        for x in 40..60 {
            for y in 40..60 {
                map.set(x, y, Cell::Free);
            }
        }
        let p = RobotProfile::paper();
        let sensor = Sensor::new(p.fov_deg, p.range_m, 0.2, SensorModel::PaperSampled);
        let motion = MotionModel::for_resolution(&p, 0.2);
        let pose = GridPose::new(Point2::new(50.0, 50.0), 0.0);
        let local = LocalMap::crop(&map, &pose, 50);
        let ctx = PlanContext {
            observed: &map,
            free_space: &map,
            local: &local,
            pose,
            sensor: &sensor,
            motion: &motion,
            segment_check: SegmentCheck::PaperSampled,
            half_extent_vox: 25,
        };
        let mut planner = NbvpPlanner::new(5);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let plan = planner
            .plan(&ctx, &mut rng)
            .unwrap()
            .expect("tree grows in free space");
        assert!(plan.chosen.candidate.offset_vox.norm() <= 5.0);
        assert_eq!(planner.nodes.len(), 6);
        assert!(plan.chosen.gain > 0.0);
        // Executing exactly the chosen edge keeps its subtree as the new tree.
        let moved = GridPose::new(
            pose.position + plan.chosen.candidate.offset_vox,
            plan.chosen.candidate.yaw_rad,
        );
        let ctx2 = PlanContext { pose: moved, ..ctx };
        planner.after_move(&ctx2, &plan);
        assert_eq!(planner.nodes[0].position, moved.position);
        assert!(!planner.nodes.is_empty() && planner.nodes.len() < 6);
    }

    #[test]
    fn no_edge_slips_between_two_occupied_corners() {
        // A checkerboard: every diagonal step passes exactly between two occupied cells.
        let mut map = OccupancyGrid::new(100, 100, 0.2, Point2::origin(), Cell::Unknown);
        for x in 40..61 {
            for y in 40..61 {
                let free = (x + y) % 2 == 0;
                map.set(x, y, if free { Cell::Free } else { Cell::Occupied });
            }
        }
        let p = RobotProfile::paper();
        let motion = MotionModel::for_resolution(&p, 0.2);
        let pose = GridPose::new(Point2::new(50.0, 50.0), 0.0);
        let local = LocalMap::crop(&map, &pose, 50);
        for model in [SensorModel::ExactTraversal, SensorModel::PaperSampled] {
            let sensor = Sensor::new(p.fov_deg, p.range_m, 0.2, model);
            let segment_check = match model {
                SensorModel::ExactTraversal => SegmentCheck::ExactTraversal,
                SensorModel::PaperSampled => SegmentCheck::PaperSampled,
            };
            let ctx = PlanContext {
                observed: &map,
                free_space: &map,
                local: &local,
                pose,
                sensor: &sensor,
                motion: &motion,
                segment_check,
                half_extent_vox: 25,
            };
            for seed in 0..20 {
                let mut planner = NbvpPlanner::new(5);
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                // Every edge of the tree, not only the chosen one, must be one the simulator runs.
                let _ = planner.plan(&ctx, &mut rng).expect("plan");
                for n in &planner.nodes {
                    for &c in &n.children {
                        let to = planner.nodes[c].position;
                        assert!(
                            crate::sim::is_safe(&map, n.position, to - n.position, segment_check),
                            "{segment_check:?} seed {seed}: edge {:?} -> {to:?} crosses an occupied corner",
                            n.position
                        );
                    }
                }
            }
        }
    }
}
