//! What the sampler and the gain evaluator rebuild from the wire to call the core planners: the full
//! map, L_t, the robot pose, and the sensor and motion models of the profile at the map's resolution.

use vantage_core::encoding::LocalMap as CoreLocal;
use vantage_core::motion::{MotionModel, RobotProfile};
use vantage_core::planner::PlanContext;
use vantage_core::sensor::{Sensor, SensorModel};
use vantage_core::sim::SegmentCheck;
use vantage_core::{GridPose, OccupancyGrid};
use vantage_msgs::LocalMap;

use crate::convert::local_from_msg;
use crate::RuntimeError;

/// A planning situation in core types, on a borrowed full map.
pub struct Situation<'a> {
    /// The robot's full map.
    pub full: &'a OccupancyGrid,
    /// L_t.
    pub local: CoreLocal,
    /// Robot pose, grid coordinates.
    pub pose: GridPose,
    /// The camera (exact traversal).
    pub sensor: Sensor,
    /// The ramps.
    pub motion: MotionModel,
}

impl<'a> Situation<'a> {
    /// Rebuilds the situation of `local` on the full map `full`.
    pub fn new(
        full: &'a OccupancyGrid,
        local: &LocalMap,
        profile: &RobotProfile,
    ) -> Result<Self, RuntimeError> {
        let core_local = local_from_msg(local, full)?;
        let res = full.resolution_m();
        let pose = full.grid_pose_from_map(&local.map_from_robot);
        if !(pose.position.x.is_finite() && pose.position.y.is_finite()) {
            return Err(RuntimeError::BadMessage(
                "local map: robot pose not finite".into(),
            ));
        }
        Ok(Self {
            sensor: Sensor::new(
                profile.fov_deg,
                profile.range_m,
                res,
                SensorModel::ExactTraversal,
            ),
            motion: MotionModel::for_resolution(profile, res),
            full,
            local: core_local,
            pose,
        })
    }

    /// The core's view of it.
    pub fn ctx(&self) -> PlanContext<'_> {
        PlanContext {
            observed: self.full,
            local: &self.local,
            pose: self.pose,
            sensor: &self.sensor,
            motion: &self.motion,
            segment_check: SegmentCheck::ExactTraversal,
            half_extent_vox: (self.local.size() / 2) as i64,
        }
    }
}
