//! The cropper: on a local `plan_request` it waits for a map and an odometry at least as new as the
//! request, cuts the world-aligned L_t around the robot (`local_map_cells`, default 2 × range /
//! resolution: 50 × 50 in the paper) and publishes it on `local_map` with `header.seq` = the plan's
//! seq. If L_t has no reachable frontier (the local-minimum test) it also hands the plan over to the
//! frontier planner with a global `plan_request` of the same seq.

use serde::Deserialize;
use vantage_bus::{Service, ServiceContext, ServiceError, ServicePorts, Settings};
use vantage_core::encoding::LocalMap as CoreLocal;
use vantage_core::episode::local_map_cells;
use vantage_core::frontier::{is_local_minimum, ReachableFrom};
use vantage_core::motion::RobotProfile;
use vantage_msgs::{frames, topics, Header, PlanRequest, PlanScope, Stamp};

use vantage_runtime::convert::local_to_msg;
use vantage_runtime::settings::{robot_profile, section};
use vantage_runtime::situation::FreshInputs;
use vantage_runtime::RuntimeError;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    local_map_cells: usize,
    min_frontier_cells: usize,
}

/// The cropper service.
pub struct Cropper {
    /// L_t edge in cells (0: from the profile's range).
    pub local_map_cells: usize,
    /// Smallest frontier cluster that counts.
    pub min_frontier_cells: usize,
    /// Robot profile (its range sets the default L_t size).
    pub profile: RobotProfile,
}

impl Cropper {
    /// From settings.
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        let r: Raw = section(s, "cropper")?;
        if r.local_map_cells != 0 && !(4..=100).contains(&r.local_map_cells) {
            return Err(RuntimeError::config(
                "cropper.local_map_cells",
                format!("{} not 0 (auto) or 4..=100", r.local_map_cells),
            ));
        }
        if r.min_frontier_cells == 0 {
            return Err(RuntimeError::config(
                "cropper.min_frontier_cells",
                "must be ≥ 1",
            ));
        }
        Ok(Self {
            local_map_cells: r.local_map_cells,
            min_frontier_cells: r.min_frontier_cells,
            profile: robot_profile(s)?,
        })
    }
}

impl Cropper {
    /// L_t around the robot at `map_from_robot` on `grid` (edge `local_map_cells`, or 2 × range /
    /// resolution capped at 100 cells), and whether it is a local minimum (no reachable frontier
    /// cluster of `min_frontier_cells`: the plan then goes to the frontier planner).
    pub fn cut(
        &self,
        grid: &vantage_core::OccupancyGrid,
        map_from_robot: &nalgebra::Isometry2<f64>,
    ) -> (CoreLocal, bool) {
        let cells = if self.local_map_cells == 0 {
            local_map_cells(&self.profile, grid.resolution_m()).min(100)
        } else {
            self.local_map_cells
        };
        let pose = grid.grid_pose_from_map(map_from_robot);
        let local = CoreLocal::crop(grid, &pose, cells);
        let minimum = is_local_minimum(&local.grid, ReachableFrom::Cell, self.min_frontier_cells);
        (local, minimum)
    }
}

impl Service for Cropper {
    fn name(&self) -> &str {
        "cropper"
    }

    fn ports(&self) -> ServicePorts {
        ServicePorts {
            subscribes: vec![
                topics::PLAN_REQUEST.name(),
                topics::MAP.name(),
                topics::MAP_DELTA.name(),
                topics::ODOM.name(),
            ],
            publishes: vec![topics::LOCAL_MAP.name(), topics::PLAN_REQUEST.name()],
            waits_for: vec!["a map and odometry at least as new as each local plan request".into()],
        }
    }

    async fn run(self, ctx: ServiceContext) -> Result<(), ServiceError> {
        let bus = &ctx.bus;
        let robot = bus.robot_id().to_string();
        let mut requests = bus.subscriber(topics::PLAN_REQUEST).await?;
        let mut maps = vantage_runtime::map_stream::MapStream::subscribe(bus).await?;
        let mut odoms = bus.subscriber(topics::ODOM).await?;
        let local_pub = bus.publisher(topics::LOCAL_MAP).await?;
        let req_pub = bus.publisher(topics::PLAN_REQUEST).await?;
        let mut inputs = FreshInputs::default();
        loop {
            tokio::select! {
                r = requests.recv() => match r {
                    Some(r) if r.scope == PlanScope::Local => inputs.request(r),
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
            let (local, minimum) = self.cut(&grid, &o.map_from_robot);
            let header = Header::new(
                &robot,
                req.plan_seq,
                Stamp::sim(m.header.stamp.time_s),
                frames::MAP,
            );
            let msg = local_to_msg(
                &local,
                header.clone(),
                m.header.seq,
                o.map_from_robot,
                !minimum,
            );
            local_pub.publish_or_count(&msg);
            tracing::debug!(plan = req.plan_seq, minimum, "local map published");
            if minimum {
                req_pub.publish_or_count(&PlanRequest {
                    header,
                    plan_seq: req.plan_seq,
                    reason: req.reason,
                    scope: PlanScope::Global,
                    goal: None,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_core::{Cell, OccupancyGrid};

    fn cropper() -> Cropper {
        Cropper {
            local_map_cells: 0,
            min_frontier_cells: 3,
            profile: RobotProfile::paper(),
        }
    }

    #[test]
    fn l_t_is_cut_around_the_robot_at_the_profiles_size() {
        let mut g = OccupancyGrid::new(100, 100, 0.2, nalgebra::Point2::origin(), Cell::Unknown);
        for x in 40..60 {
            for y in 40..60 {
                g.set(x, y, Cell::Free);
            }
        }
        let robot = g.map_pose_from_grid(&vantage_core::GridPose::new(
            nalgebra::Point2::new(50.0, 50.0),
            0.0,
        ));
        let (local, minimum) = cropper().cut(&g, &robot);
        // 2 × 5 m / 0.2 m: the paper's 50 × 50, with unknown space reachable around the square.
        assert_eq!((local.grid.size_x(), local.grid.size_y()), (50, 50));
        assert!(!minimum);
        assert_eq!(local.grid.counts().free, 400);
    }

    #[test]
    fn a_closed_room_is_a_local_minimum() {
        // Known free room with known walls all around and nothing unknown inside L_t.
        let mut g = OccupancyGrid::new(100, 100, 0.2, nalgebra::Point2::origin(), Cell::Unknown);
        for x in 20..80 {
            for y in 20..80 {
                let wall = x == 20 || x == 79 || y == 20 || y == 79;
                g.set(x, y, if wall { Cell::Occupied } else { Cell::Free });
            }
        }
        let robot = g.map_pose_from_grid(&vantage_core::GridPose::new(
            nalgebra::Point2::new(50.0, 50.0),
            0.0,
        ));
        let (_, minimum) = cropper().cut(&g, &robot);
        assert!(minimum);
        let wide = Cropper {
            local_map_cells: 80,
            ..cropper()
        };
        assert!(
            wide.cut(&g, &robot).1,
            "the whole room, walls and all, is still closed"
        );
        // A gap in the wall within reach opens it.
        for y in 45..55 {
            g.set(79, y, Cell::Free);
        }
        let (_, minimum) = Cropper {
            local_map_cells: 80,
            ..cropper()
        }
        .cut(&g, &robot);
        assert!(!minimum);
    }
}
