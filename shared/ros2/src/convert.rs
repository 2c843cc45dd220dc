//! Vantage's wire messages as ROS 2 messages, for whoever shows or keeps them: the ROS 2 bridge's
//! view topics (rviz2) and the recorder (MCAP, Foxglove). Pure; one rule each.
//!
//! Frames: a Vantage message in frame `map` becomes a ROS message in the frame its caller names
//! (`odom` in the bridge's odometry mode, `map` otherwise); metres and radians throughout (REP 103).

use nalgebra::{Isometry2, Vector2};

use crate::msg as ros;

/// The planar pose of a ROS pose (x, y, yaw), if every number is finite and the quaternion is
/// not degenerate.
pub fn planar_pose(p: &ros::Pose) -> Option<Isometry2<f64>> {
    let q = &p.orientation;
    let finite = [p.position.x, p.position.y, q.x, q.y, q.z, q.w]
        .iter()
        .all(|v| v.is_finite());
    let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    (finite && norm > 1e-6)
        .then(|| Isometry2::new(Vector2::new(p.position.x, p.position.y), q.yaw()))
}

/// A ROS pose of a planar pose.
pub fn ros_pose(p: &Isometry2<f64>) -> ros::Pose {
    ros::Pose::planar(p.translation.x, p.translation.y, p.rotation.angle())
}

/// A ROS header: `stamp_s` seconds of the run's clock (simulated time in the lab, the robot's
/// clock at run time) and `frame`.
pub fn header(stamp_s: f64, frame: &str) -> ros::Header {
    ros::Header {
        stamp: ros::Time::from_secs_f64(stamp_s.max(0.0)),
        frame_id: frame.to_string(),
    }
}

/// rviz2's OccupancyGrid of Vantage's map, in `header`'s frame.
pub fn ros_map(m: &vantage_msgs::OccupancyGrid, header: ros::Header) -> ros::OccupancyGrid {
    ros::OccupancyGrid {
        header,
        info: ros::MapMetaData {
            map_load_time: ros::Time::default(),
            resolution: m.info.resolution_m as f32,
            width: m.info.width,
            height: m.info.height,
            origin: ros_pose(&m.info.map_from_grid),
        },
        data: m.data.clone(),
    }
}

/// Vantage's map of a ROS map, values as they are (−1 unknown, 0–100 occupancy percent), if its
/// size, resolution and origin are sane and its data holds width × height cells.
pub fn wire_map(
    m: &ros::OccupancyGrid,
    stamp_s: f64,
) -> Result<vantage_msgs::OccupancyGrid, String> {
    let (w, h) = (m.info.width as usize, m.info.height as usize);
    if w.checked_mul(h) != Some(m.data.len()) || w == 0 || h == 0 {
        return Err(format!(
            "a {}×{} map with {} cells of data",
            m.info.width,
            m.info.height,
            m.data.len()
        ));
    }
    let res = f64::from(m.info.resolution);
    if !(res.is_finite() && res > 0.0) {
        return Err(format!("resolution {res} m"));
    }
    let origin = planar_pose(&m.info.origin).ok_or("an origin that is not a finite pose")?;
    Ok(vantage_msgs::OccupancyGrid {
        header: vantage_msgs::Header::new(
            "replay",
            0,
            vantage_msgs::Stamp::sim(stamp_s),
            vantage_msgs::frames::MAP,
        ),
        info: vantage_msgs::MapMetaData {
            resolution_m: res,
            width: m.info.width,
            height: m.info.height,
            map_from_grid: origin,
        },
        data: m.data.clone(),
    })
}

/// rviz2's PoseArray of Vantage's candidates.
pub fn ros_pose_array(c: &vantage_msgs::PoseArray, header: ros::Header) -> ros::PoseArray {
    ros::PoseArray {
        header,
        poses: c.poses.iter().map(ros_pose).collect(),
    }
}

/// rviz2's Path of Vantage's path (every pose stamped with the path's header).
pub fn ros_path(p: &vantage_msgs::Path, header: ros::Header) -> ros::Path {
    ros_path_of_poses(&p.poses, header)
}

/// A Path through `poses` (map frame), every pose stamped with the path's header.
pub fn ros_path_of_poses(poses: &[Isometry2<f64>], header: ros::Header) -> ros::Path {
    let poses = poses
        .iter()
        .map(|q| ros::PoseStamped {
            header: header.clone(),
            pose: ros_pose(q),
        })
        .collect();
    ros::Path { header, poses }
}

/// The Odometry of Vantage's odometry: pose in `header`'s frame, twist in the body frame
/// (`child_frame_id`); covariances zero (unknown).
pub fn ros_odometry(o: &vantage_msgs::Odometry, header: ros::Header) -> ros::Odometry {
    ros::Odometry {
        header,
        child_frame_id: o.child_frame_id.clone(),
        pose: ros::PoseWithCovariance {
            pose: ros_pose(&o.map_from_robot),
            covariance: ros::Covariance::default(),
        },
        twist: ros::TwistWithCovariance {
            twist: ros::Twist::planar(o.linear_mps.x, o.angular_radps),
            covariance: ros::Covariance::default(),
        },
    }
}

/// The `/tf` message of one planar transform `parent → child` (`parent_from_child`).
pub fn ros_tf(
    parent_from_child: &Isometry2<f64>,
    header: ros::Header,
    child: &str,
) -> ros::TfMessage {
    let p = ros_pose(parent_from_child);
    ros::TfMessage {
        transforms: vec![ros::TransformStamped {
            header,
            child_frame_id: child.to_string(),
            transform: ros::Transform {
                translation: ros::Vector3 {
                    x: p.position.x,
                    y: p.position.y,
                    z: 0.0,
                },
                rotation: p.orientation,
            },
        }],
    }
}

/// The LaserScan of Vantage's scan (its frame is the sensor's; no intensities).
pub fn ros_scan(s: &vantage_msgs::LaserScan, header: ros::Header) -> ros::LaserScan {
    ros::LaserScan {
        header,
        angle_min: s.angle_min_rad as f32,
        angle_max: s.angle_max_rad as f32,
        angle_increment: s.angle_increment_rad as f32,
        time_increment: s.time_increment_s as f32,
        scan_time: s.scan_time_s as f32,
        range_min: s.range_min_m,
        range_max: s.range_max_m,
        ranges: s.ranges_m.clone(),
        intensities: Vec::new(),
    }
}

/// The stamped command of Vantage's `cmd_vel` (body frame).
pub fn ros_twist(t: &vantage_msgs::Twist, header: ros::Header) -> ros::TwistStamped {
    ros::TwistStamped {
        header,
        twist: ros::Twist::planar(t.linear_mps.x, t.angular_radps),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_msgs::fixtures;

    #[test]
    fn a_pose_survives_the_round_trip_and_a_degenerate_quaternion_is_refused() {
        let p = Isometry2::new(Vector2::new(1.5, -2.0), 2.5);
        let back = planar_pose(&ros_pose(&p)).expect("finite");
        assert!((back.translation.vector - p.translation.vector).norm() < 1e-12);
        assert!((back.rotation.angle() - 2.5).abs() < 1e-12);
        let mut bad = ros_pose(&p);
        bad.orientation = ros::Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        assert!(planar_pose(&bad).is_none());
        bad.orientation.w = f64::NAN;
        assert!(planar_pose(&bad).is_none());
    }

    #[test]
    fn views_keep_sizes_poses_and_stamps() {
        let m = fixtures::occupancy_grid("tb3", 1);
        let r = ros_map(&m, header(12.25, "map"));
        assert_eq!((r.info.width, r.info.height), (m.info.width, m.info.height));
        assert_eq!(r.data, m.data);
        assert_eq!(r.header.stamp.sec, 12);
        assert_eq!(r.header.stamp.nanosec, 250_000_000);
        let o = fixtures::odometry("tb3", 1);
        let ro = ros_odometry(&o, header(1.0, "map"));
        assert!((ro.pose.pose.position.x - o.map_from_robot.translation.x).abs() < 1e-12);
        assert!((ro.pose.pose.orientation.yaw() - o.map_from_robot.rotation.angle()).abs() < 1e-9);
        let tf = ros_tf(&o.map_from_robot, header(1.0, "map"), "base_link");
        assert_eq!(tf.transforms[0].child_frame_id, "base_link");
        assert!(
            (tf.transforms[0].transform.translation.y - o.map_from_robot.translation.y).abs()
                < 1e-12
        );
        let s = fixtures::laser_scan("tb3", 1, 36);
        let rs = ros_scan(&s, header(1.0, "base_scan"));
        assert_eq!(rs.ranges, s.ranges_m);
        assert!((rs.angle_increment as f64 - s.angle_increment_rad).abs() < 1e-6);
        let a = ros_pose_array(&fixtures::pose_array("tb3", 1), header(0.0, "map"));
        assert_eq!(a.poses.len(), fixtures::pose_array("tb3", 1).poses.len());
        assert_eq!(header(-3.0, "map").stamp, ros::Time::default());
        let back = wire_map(&r, 12.25).expect("a sane map");
        assert_eq!((back.data, back.info.width), (m.data.clone(), m.info.width));
        let mut short = r.clone();
        short.data.pop();
        assert!(wire_map(&short, 0.0)
            .expect_err("short")
            .contains("cells of data"));
        let mut flat = r;
        flat.info.resolution = 0.0;
        assert!(wire_map(&flat, 0.0).is_err());
    }
}
