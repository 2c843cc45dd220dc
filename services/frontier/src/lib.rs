//! The frontier planner: on a global `plan_request` it waits for a map and an odometry at least as
//! new as the request, finds the frontier nearest by path through known free space and a
//! collision-free path to it (the core's `GlobalPlanner`: `plan_drive` with what it derived from
//! the map kept between requests, brought up to date where the map changed), and publishes it on
//! `global_path`. An empty
//! path means no reachable frontier is left: exploration is complete. The path keeps the robot's
//! body (the profile's radius plus margin, `[robot] profile`) in known free space.
//!
//! A `plan_request` of scope `Home` (the tracker's `return_to_start`) is answered the same way
//! with a path to the request's goal instead of a frontier (kind `Home`; empty when the goal cannot
//! be reached in known free space).
//!
//! Path poses: one per straight segment end, heading along the segment, the last facing the
//! frontier (as the lab drives it) or with the goal's heading; a single pose at the robot's
//! position when it only has to turn.

use serde::Deserialize;
use vantage_bus::{Service, ServiceContext, ServiceError, ServicePorts, Settings};
use vantage_core::footprint::{body_radius_vox, disc_sweep_clear, planning_radius_vox};
use vantage_core::global::{plan_drive_to_in_known, GlobalParams, GlobalPlanner, HOME_SLACK_CELLS};
use vantage_core::motion::RobotProfile;
use vantage_core::sim::SegmentCheck;
use vantage_core::{GridPose, OccupancyGrid};
use vantage_msgs::{frames, topics, Header, Path, PathKind, PlanScope, Stamp};

use vantage_runtime::settings::{robot_profile, section};
use vantage_runtime::situation::FreshInputs;
use vantage_runtime::RuntimeError;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    min_frontier_cells: usize,
}

/// The frontier service.
pub struct Frontier {
    params: GlobalParams,
    profile: RobotProfile,
}

/// Path poses (map frame) to a frontier for a robot of `profile` at `pose` on `map` (the core's
/// [`GlobalPlanner`]: `plan_drive` on the configuration space of the robot's body, on the known
/// part of the map, what it derived from the map kept from `planner`'s last plan and brought up
/// to date where the map changed; and [`vantage_core::global::GlobalPath::legs`]), or `None` when
/// none is left.
pub fn frontier_path(
    planner: &mut GlobalPlanner,
    map: &OccupancyGrid,
    pose: &GridPose,
    params: &GlobalParams,
    profile: &RobotProfile,
) -> Option<Vec<nalgebra::Isometry2<f64>>> {
    let radius = planning_radius_vox(profile, map.resolution_m());
    let path = planner.plan(map, radius, pose, params, SegmentCheck::ExactTraversal)?;
    Some(
        path.legs()
            .iter()
            .map(|leg| map.map_pose_from_grid(leg))
            .collect(),
    )
}

/// Path poses (map frame) from `pose` to the map-frame pose `goal` through the configuration space
/// of a robot of `profile` on `map` (the core's [`plan_drive_to_in_known`]), or `None` when it cannot be
/// reached.
pub fn home_path(
    map: &OccupancyGrid,
    pose: &GridPose,
    goal: &nalgebra::Isometry2<f64>,
    profile: &RobotProfile,
) -> Option<Vec<nalgebra::Isometry2<f64>>> {
    let radius = planning_radius_vox(profile, map.resolution_m());
    let goal = map.grid_pose_from_map(goal);
    // A start beside a wall (a dock) lies in the wall's inflation, outside the configuration
    // space: the path may end anywhere within the inflation of it, and a last straight hop takes
    // the body to the start itself where it sweeps only known free cells (the robot stood there).
    let slack = (radius + 1.0).ceil().max(HOME_SLACK_CELLS as f64) as i64;
    let path = plan_drive_to_in_known(
        map,
        radius,
        pose,
        &goal,
        slack,
        SegmentCheck::ExactTraversal,
    )?;
    let mut legs = path.legs();
    let last = legs.last().map_or(pose.position, |l| l.position);
    let body = body_radius_vox(profile, map.resolution_m());
    if (last - goal.position).norm() > 1e-9
        && disc_sweep_clear(map, last, goal.position - last, body, |c| {
            c != vantage_core::Cell::Free
        })
    {
        // Arrive heading along the hop, so that it is driven straight, then turn to the start's.
        let hop = goal.position - last;
        if let Some(l) = legs.last_mut() {
            l.yaw_rad = hop.y.atan2(hop.x);
        }
        legs.push(goal);
    }
    Some(legs.iter().map(|leg| map.map_pose_from_grid(leg)).collect())
}

/// Frontier cells a point robot at `pose` could still reach on `map` (the explanation of an empty
/// path for a robot with a body).
fn frontiers_left(map: &OccupancyGrid, pose: &GridPose, params: &GlobalParams) -> usize {
    vantage_core::frontier::frontier_cells_in_known(
        map,
        (pose.position.x, pose.position.y),
        vantage_core::frontier::ReachableFrom::Cell,
        params.min_frontier_cells,
    )
    .len()
}

impl Frontier {
    /// From settings.
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        let r: Raw = section(s, "frontier")?;
        if r.min_frontier_cells == 0 {
            return Err(RuntimeError::config(
                "frontier.min_frontier_cells",
                "must be ≥ 1",
            ));
        }
        Ok(Self {
            params: GlobalParams {
                min_frontier_cells: r.min_frontier_cells,
                ..GlobalParams::default()
            },
            profile: robot_profile(s)?,
        })
    }
}

impl Service for Frontier {
    fn name(&self) -> &str {
        "frontier"
    }

    fn ports(&self) -> ServicePorts {
        ServicePorts {
            subscribes: vec![
                topics::PLAN_REQUEST.name(),
                topics::MAP.name(),
                topics::MAP_DELTA.name(),
                topics::ODOM.name(),
            ],
            publishes: vec![topics::GLOBAL_PATH.name()],
            waits_for: vec!["global plan requests".into()],
        }
    }

    async fn run(self, ctx: ServiceContext) -> Result<(), ServiceError> {
        let bus = &ctx.bus;
        let robot = bus.robot_id().to_string();
        let mut requests = bus.subscriber(topics::PLAN_REQUEST).await?;
        let mut maps = vantage_runtime::map_stream::MapStream::subscribe(bus).await?;
        let mut odoms = bus.subscriber(topics::ODOM).await?;
        let path_pub = bus.publisher(topics::GLOBAL_PATH).await?;
        let mut inputs = FreshInputs::default();
        let mut answered: Option<u64> = None;
        let mut planner = GlobalPlanner::new();
        loop {
            tokio::select! {
                r = requests.recv() => match r {
                    Some(r) if r.scope != PlanScope::Local && answered != Some(r.plan_seq) => inputs.request(r),
                    Some(_) => continue,
                    None => break,
                },
                m = maps.recv() => match m { Some(m) => inputs.map(m), None => break },
                o = odoms.recv() => match o { Some(o) => inputs.odom(o), None => break },
                _ = ctx.shutdown.wait() => break,
            }
            let Some((req, grid, m, o)) = inputs.take_ready_grid() else {
                continue;
            };
            let pose = grid.grid_pose_from_map(&o.map_from_robot);
            answered = Some(req.plan_seq);
            let (kind, poses) = match (req.scope, req.goal) {
                (PlanScope::Home, Some(goal)) => {
                    let poses = home_path(&grid, &pose, &goal, &self.profile).unwrap_or_default();
                    if poses.is_empty() {
                        tracing::warn!(
                            plan = req.plan_seq,
                            x_m = goal.translation.x,
                            y_m = goal.translation.y,
                            "no way back to the start through known free space"
                        );
                    } else {
                        tracing::info!(
                            plan = req.plan_seq,
                            waypoints = poses.len(),
                            "path back to the start"
                        );
                    }
                    (PathKind::Home, poses)
                }
                _ => (
                    PathKind::GlobalFrontier,
                    self.frontier_answer(&mut planner, &grid, &pose, &req),
                ),
            };
            path_pub.publish_or_count(&Path {
                header: Header::new(
                    &robot,
                    req.plan_seq,
                    Stamp::sim(m.header.stamp.time_s),
                    frames::MAP,
                ),
                plan_seq: req.plan_seq,
                kind,
                poses,
            });
        }
        Ok(())
    }
}

impl Frontier {
    /// The path to the nearest reachable frontier for `req` (empty: none left), logged.
    fn frontier_answer(
        &self,
        planner: &mut GlobalPlanner,
        grid: &OccupancyGrid,
        pose: &GridPose,
        req: &vantage_msgs::PlanRequest,
    ) -> Vec<nalgebra::Isometry2<f64>> {
        let started = std::time::Instant::now();
        let poses =
            frontier_path(planner, grid, pose, &self.params, &self.profile).unwrap_or_default();
        let plan_ms = started.elapsed().as_secs_f64() * 1e3;
        if poses.is_empty() {
            let left = frontiers_left(grid, pose, &self.params);
            if left > 0 && self.profile.inflation_m() > 0.0 {
                tracing::warn!(
                    plan = req.plan_seq,
                    frontier_cells = left,
                    radius_m = self.profile.radius_m,
                    margin_m = self.profile.safety_margin_m,
                    "frontiers remain, but every way to them is narrower than the robot's body: exploration ends out of reach"
                );
            } else {
                tracing::info!(
                    plan = req.plan_seq,
                    "no reachable frontier left: exploration complete"
                );
            }
        } else {
            tracing::info!(
                plan = req.plan_seq,
                reason = ?req.reason,
                waypoints = poses.len(),
                plan_ms = format!("{plan_ms:.1}"),
                "frontier path"
            );
        }
        poses
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point2;
    use vantage_core::Cell;

    /// A corridor three cells wide along y = 9..=11, known free up to x = 29, unknown beyond.
    fn corridor() -> OccupancyGrid {
        let mut g = OccupancyGrid::new(40, 21, 0.2, Point2::origin(), Cell::Occupied);
        for y in 9..=11 {
            for x in 1..30 {
                g.set(x, y, Cell::Free);
            }
            for x in 30..39 {
                g.set(x, y, Cell::Unknown);
            }
        }
        g
    }

    #[test]
    fn a_burger_keeps_to_the_corridor_middle_and_a_waffle_does_not_fit() {
        // 0.6 m wide at 0.2 m cells: a Burger (0.105 m + 2 cm margin) fits along the middle
        // only. A Waffle (0.22 m + 2 cm, 0.48 m wide) would fit physically, but the configuration
        // space is conservative by up to half a cell diagonal (it must hold for the centre
        // anywhere in a cell): at 0.2 m cells no cell is clear for it, so no frontier is reachable.
        let g = corridor();
        let pose = GridPose::new(Point2::new(3.0, 10.0), 0.0);
        let burger = RobotProfile::turtlebot3_burger();
        let poses = frontier_path(
            &mut GlobalPlanner::new(),
            &g,
            &pose,
            &GlobalParams::default(),
            &burger,
        )
        .expect("fits");
        for p in &poses {
            let c = g.grid_pose_from_map(p);
            assert!((c.position.y - 10.0).abs() < 1e-6, "off the middle: {c:?}");
        }
        let end = g.grid_pose_from_map(poses.last().expect("a pose"));
        // Two cells short of the unknown: the nearest cell whose disc stays in known space.
        assert!((end.position.x - 28.0).abs() < 1e-6, "{end:?}");
        let waffle = RobotProfile::turtlebot3_waffle();
        assert!(frontier_path(
            &mut GlobalPlanner::new(),
            &g,
            &pose,
            &GlobalParams::default(),
            &waffle
        )
        .is_none());
    }

    #[test]
    fn the_path_leads_through_free_space_to_the_frontier_facing_it() {
        let g = corridor();
        let pose = GridPose::new(Point2::new(3.0, 10.0), std::f64::consts::PI);
        let poses = frontier_path(
            &mut GlobalPlanner::new(),
            &g,
            &pose,
            &GlobalParams::default(),
            &RobotProfile::paper(),
        )
        .expect("a frontier");
        let last = poses.last().expect("a pose");
        let end = g.grid_pose_from_map(last);
        // It ends on the last free cells before the unknown, facing east (+x) towards it.
        assert!((end.position.x - 29.0).abs() < 1e-6, "{end:?}");
        let yaw = vantage_core::motion::shortest_yaw_diff(0.0, end.yaw_rad);
        assert!(yaw.abs() < std::f64::consts::FRAC_PI_4 + 1e-9, "{end:?}");
        for p in &poses {
            let c = g.grid_pose_from_map(p);
            assert_eq!(
                g.get(c.position.x.round() as usize, c.position.y.round() as usize),
                Cell::Free
            );
        }
    }

    #[test]
    fn the_way_home_keeps_a_burger_to_the_corridor_middle_and_ends_with_the_start_heading() {
        let g = corridor();
        let burger = RobotProfile::turtlebot3_burger();
        let here = GridPose::new(Point2::new(25.0, 10.0), 0.0);
        let start = g.map_pose_from_grid(&GridPose::new(Point2::new(3.0, 10.0), 2.0));
        let poses = home_path(&g, &here, &start, &burger).expect("reachable");
        let end = g.grid_pose_from_map(poses.last().expect("a pose"));
        assert!(
            (end.position - Point2::new(3.0, 10.0)).norm() < 1e-6,
            "{end:?}"
        );
        assert!((end.yaw_rad - 2.0).abs() < 1e-9, "{end:?}");
        for p in &poses {
            assert!((g.grid_pose_from_map(p).position.y - 10.0).abs() < 1e-6);
        }
        // A start beside the wall, in its inflation (the corridor's middle row is the only free
        // row of a Burger's configuration space): the way home still ends next to it.
        let by_wall = g.map_pose_from_grid(&GridPose::new(Point2::new(3.0, 9.0), 0.0));
        let poses = home_path(&g, &here, &by_wall, &burger).expect("a way next to the start");
        let end = g.grid_pose_from_map(poses.last().expect("a pose"));
        assert!(
            (end.position - Point2::new(3.0, 9.0)).norm() <= 1.0 + 1e-9,
            "{end:?}"
        );
        // Beyond the known corridor (in the unknown): no way there.
        let beyond = g.map_pose_from_grid(&GridPose::new(Point2::new(35.0, 10.0), 0.0));
        assert!(home_path(&g, &here, &beyond, &burger).is_none());
    }

    #[test]
    fn a_start_in_a_walls_inflation_is_reached_by_a_straight_last_hop_along_it() {
        // 0.1 m cells, a corridor of free rows 1..=9 between walls in rows 0 and 10. A Burger's
        // configuration space needs 1.25 + 0.71 cells to a wall; its body 1.05: a start in row 2
        // (1.5 cells from the wall's edge) is outside the configuration space but the body fits.
        let mut g = OccupancyGrid::new(40, 11, 0.1, Point2::origin(), Cell::Free);
        for x in 0..40 {
            g.set(x, 0, Cell::Occupied);
            g.set(x, 10, Cell::Occupied);
        }
        for y in 0..11 {
            g.set(0, y, Cell::Occupied);
            g.set(39, y, Cell::Occupied);
        }
        let burger = RobotProfile::turtlebot3_burger();
        let here = GridPose::new(Point2::new(30.0, 5.0), 0.0);
        let start = g.map_pose_from_grid(&GridPose::new(Point2::new(5.0, 2.0), 1.0));
        let poses = home_path(&g, &here, &start, &burger).expect("a way home");
        let n = poses.len();
        let end = g.grid_pose_from_map(&poses[n - 1]);
        assert!(
            (end.position - Point2::new(5.0, 2.0)).norm() < 1e-9,
            "{end:?}"
        );
        assert!((end.yaw_rad - 1.0).abs() < 1e-9);
        let before = g.grid_pose_from_map(&poses[n - 2]);
        let hop = end.position - before.position;
        assert!(hop.norm() > 0.5 && hop.norm() < 3.0, "{before:?} → {end:?}");
        let heading = vantage_core::motion::shortest_yaw_diff(hop.y.atan2(hop.x), before.yaw_rad);
        assert!(
            heading.abs() < 1e-9,
            "the hop is driven straight: {before:?}"
        );
        // Where the body does not fit (a start against the wall, row 1), no hop: the path ends at
        // the nearest cell of the configuration space.
        let against = g.map_pose_from_grid(&GridPose::new(Point2::new(5.0, 1.0), 1.0));
        let poses = home_path(&g, &here, &against, &burger).expect("a way next to it");
        let end = g.grid_pose_from_map(poses.last().expect("a pose"));
        assert!(
            end.position.y >= 2.0 && (end.position - Point2::new(5.0, 1.0)).norm() < 3.5,
            "{end:?}"
        );
    }

    #[test]
    fn no_frontier_left_is_none() {
        let mut g = corridor();
        for y in 9..=11 {
            for x in 30..39 {
                g.set(x, y, Cell::Occupied);
            }
        }
        let pose = GridPose::new(Point2::new(3.0, 10.0), 0.0);
        assert!(frontier_path(
            &mut GlobalPlanner::new(),
            &g,
            &pose,
            &GlobalParams::default(),
            &RobotProfile::paper()
        )
        .is_none());
    }
}
