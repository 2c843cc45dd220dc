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
use vantage_msgs::{frames, topics, Header, Odometry, PlanRequest, PlanScope, Stamp};

use vantage_runtime::convert::{grid_from_msg, local_to_msg};
use vantage_runtime::settings::{robot_profile, section};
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

impl Service for Cropper {
    fn name(&self) -> &str {
        "cropper"
    }

    fn ports(&self) -> ServicePorts {
        ServicePorts {
            subscribes: vec![
                topics::PLAN_REQUEST.name(),
                topics::MAP.name(),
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
        let mut maps = bus.subscriber(topics::MAP).await?;
        let mut odoms = bus.subscriber(topics::ODOM).await?;
        let local_pub = bus.publisher(topics::LOCAL_MAP).await?;
        let req_pub = bus.publisher(topics::PLAN_REQUEST).await?;
        let mut map: Option<vantage_msgs::OccupancyGrid> = None;
        let mut odom: Option<Odometry> = None;
        let mut pending: Option<PlanRequest> = None;
        loop {
            tokio::select! {
                r = requests.recv() => match r {
                    Some(r) if r.scope == PlanScope::Local => pending = Some(r),
                    Some(_) => continue,
                    None => break,
                },
                m = maps.recv() => match m { Some(m) => map = Some(m), None => break },
                o = odoms.recv() => match o { Some(o) => odom = Some(o), None => break },
                _ = ctx.shutdown.wait() => break,
            }
            let (Some(req), Some(m), Some(o)) = (&pending, &map, &odom) else {
                continue;
            };
            let t = req.header.stamp.time_s;
            if m.header.stamp.time_s < t || o.header.stamp.time_s < t {
                continue;
            }
            let req = pending.take().expect("checked above");
            let grid = match grid_from_msg(m) {
                Ok(g) => g,
                Err(e) => {
                    tracing::warn!(error = %e, "map dropped");
                    map = None;
                    continue;
                }
            };
            let cells = if self.local_map_cells == 0 {
                local_map_cells(&self.profile, grid.resolution_m()).min(100)
            } else {
                self.local_map_cells
            };
            let pose = grid.grid_pose_from_map(&o.map_from_robot);
            let local = CoreLocal::crop(&grid, &pose, cells);
            let minimum =
                is_local_minimum(&local.grid, ReachableFrom::Cell, self.min_frontier_cells);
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
            local_pub.publish(&msg)?;
            tracing::debug!(plan = req.plan_seq, minimum, "local map published");
            if minimum {
                req_pub.publish(&PlanRequest {
                    header,
                    plan_seq: req.plan_seq,
                    reason: req.reason,
                    scope: PlanScope::Global,
                })?;
            }
        }
        Ok(())
    }
}
