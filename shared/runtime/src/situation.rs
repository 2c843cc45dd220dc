//! What the sampler and the gain evaluator rebuild from the wire to call the core planners: the full
//! map, L_t, the robot pose, the robot's free space (the configuration space of its body), and the
//! sensor and motion models of the profile at the map's resolution.

use std::borrow::Cow;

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
    /// Where the robot's centre may go: `full` itself for a point robot, else the configuration
    /// space of the profile's radius plus margin.
    pub free_space: Cow<'a, OccupancyGrid>,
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
            free_space: vantage_core::footprint::free_space(
                full,
                vantage_core::footprint::planning_radius_vox(profile, res),
                Some(pose.position),
            ),
            full,
            local: core_local,
            pose,
        })
    }

    /// The core's view of it.
    pub fn ctx(&self) -> PlanContext<'_> {
        PlanContext {
            observed: self.full,
            free_space: &self.free_space,
            local: &self.local,
            pose: self.pose,
            sensor: &self.sensor,
            motion: &self.motion,
            segment_check: SegmentCheck::ExactTraversal,
            half_extent_vox: (self.local.size() / 2) as i64,
        }
    }
}

/// A plan request waiting for a map and an odometry at least as new as itself: the cropper and
/// the frontier planner answer a request only then, so the robot's pose and map are never older
/// than the decision that asked for the plan. Holds the newest of each; a newer request replaces
/// a waiting one.
#[derive(Debug, Default)]
pub struct FreshInputs {
    pending: Option<vantage_msgs::PlanRequest>,
    map: Option<vantage_msgs::OccupancyGrid>,
    odom: Option<vantage_msgs::Odometry>,
}

impl FreshInputs {
    /// A request to answer (replaces the one waiting, if any).
    pub fn request(&mut self, r: vantage_msgs::PlanRequest) {
        self.pending = Some(r);
    }

    /// The newest map.
    pub fn map(&mut self, m: vantage_msgs::OccupancyGrid) {
        self.map = Some(m);
    }

    /// The newest odometry.
    pub fn odom(&mut self, o: vantage_msgs::Odometry) {
        self.odom = Some(o);
    }

    /// Forgets the map (it could not be used); the request waits for the next one.
    pub fn drop_map(&mut self) {
        self.map = None;
    }

    /// The waiting request, taken, with the map and odometry to answer it — once both are stamped
    /// at or after the request.
    pub fn take_ready(
        &mut self,
    ) -> Option<(
        vantage_msgs::PlanRequest,
        &vantage_msgs::OccupancyGrid,
        &vantage_msgs::Odometry,
    )> {
        self.peek_ready()?;
        let req = self.pending.take()?;
        Some((req, self.map.as_ref()?, self.odom.as_ref()?))
    }

    /// [`FreshInputs::take_ready`] with the map converted to a core grid. A map that does not
    /// convert is dropped with a warning, and the request waits for the next map.
    pub fn take_ready_grid(
        &mut self,
    ) -> Option<(
        vantage_msgs::PlanRequest,
        OccupancyGrid,
        &vantage_msgs::OccupancyGrid,
        &vantage_msgs::Odometry,
    )> {
        let converted = {
            let (_, m, _) = self.peek_ready()?;
            crate::convert::grid_from_msg(m)
        };
        match converted {
            Ok(grid) => {
                let (req, m, o) = self.take_ready()?;
                Some((req, grid, m, o))
            }
            Err(e) => {
                tracing::warn!(error = %e, "map dropped: the request waits for the next one");
                self.drop_map();
                None
            }
        }
    }

    /// Whether a request is ready (without taking it).
    fn peek_ready(
        &self,
    ) -> Option<(
        &vantage_msgs::PlanRequest,
        &vantage_msgs::OccupancyGrid,
        &vantage_msgs::Odometry,
    )> {
        let req = self.pending.as_ref()?;
        let t = req.header.stamp.time_s;
        let (m, o) = (self.map.as_ref()?, self.odom.as_ref()?);
        (m.header.stamp.time_s >= t && o.header.stamp.time_s >= t).then_some((req, m, o))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_msgs::fixtures;

    fn at(t: f64) -> vantage_msgs::Stamp {
        vantage_msgs::Stamp::sim(t)
    }

    #[test]
    fn a_request_is_answered_only_with_inputs_at_least_as_new_and_only_once() {
        let mut f = FreshInputs::default();
        let mut req = fixtures::plan_request("tb3", 4);
        req.header.stamp = at(2.0);
        let mut map = fixtures::occupancy_grid("tb3", 1);
        map.header.stamp = at(1.5);
        let mut odom = fixtures::odometry("tb3", 1);
        odom.header.stamp = at(2.5);
        assert!(f.take_ready().is_none(), "nothing yet");
        f.request(req.clone());
        f.odom(odom);
        f.map(map.clone());
        assert!(
            f.take_ready().is_none(),
            "the map is older than the request"
        );
        map.header.stamp = at(2.0);
        f.map(map);
        let (r, m, _) = f.take_ready().expect("ready");
        assert_eq!((r.plan_seq, m.header.stamp.time_s), (req.plan_seq, 2.0));
        assert!(f.take_ready().is_none(), "answered once");
        f.request(req);
        f.drop_map();
        assert!(f.take_ready().is_none(), "waits for the next map");
        // A map that does not convert is dropped; the request stays for the next map.
        let mut bad = fixtures::occupancy_grid("tb3", 2);
        bad.header.stamp = at(3.0);
        bad.info.width = 0;
        f.map(bad);
        assert!(f.take_ready_grid().is_none());
        let mut good = fixtures::occupancy_grid("tb3", 3);
        good.header.stamp = at(3.0);
        f.map(good);
        let (r, grid, _, _) = f.take_ready_grid().expect("converted");
        assert_eq!(r.plan_seq, 4);
        assert!(grid.size_x() > 0);
    }
}
