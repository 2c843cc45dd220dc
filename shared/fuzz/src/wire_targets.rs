//! The wire targets (`wire`, `ros2`): Vantage's own codec and ROS 2's CDR. They need only
//! `vantage-msgs` and `vantage-ros2` (the `wire` feature), so their coverage-guided build
//! (`fuzz/wire/`) compiles a few light crates instead of the whole tree.

use vantage_msgs::WireMessage;

/// Decodes `bytes` as `T`; a message that decodes must encode and decode again to the same
/// encoding (the codec is a bijection on what it accepts).
fn wire_one<T: WireMessage>(bytes: &[u8]) {
    if let Ok(msg) = vantage_msgs::decode::<T>(bytes) {
        let again = vantage_msgs::encode(&msg);
        match vantage_msgs::decode::<T>(&again) {
            Ok(back) => assert_eq!(
                vantage_msgs::encode(&back),
                again,
                "{}: re-encoding is not stable",
                T::NAME
            ),
            Err(e) => panic!("{}: a decoded message does not decode again: {e}", T::NAME),
        }
    }
}

/// Every wire message type (the type id in byte 3 picks one; the others refuse at once).
pub fn wire(bytes: &[u8]) {
    use vantage_msgs::*;
    wire_one::<LaserScan>(bytes);
    wire_one::<Odometry>(bytes);
    wire_one::<PoseStamped>(bytes);
    wire_one::<Twist>(bytes);
    wire_one::<Clock>(bytes);
    wire_one::<OccupancyGrid>(bytes);
    wire_one::<OccupancyGridDelta>(bytes);
    wire_one::<LocalMap>(bytes);
    wire_one::<PoseArray>(bytes);
    wire_one::<NextBestView>(bytes);
    wire_one::<Path>(bytes);
    wire_one::<PlanRequest>(bytes);
    wire_one::<ExploreRequest>(bytes);
    wire_one::<TrackerStatus>(bytes);
    wire_one::<GainSwapRequest>(bytes);
    wire_one::<GainSwapAck>(bytes);
    wire_one::<Heartbeat>(bytes);
}

/// Decodes `bytes` as the ROS 2 message `T` (CDR); what decodes must encode to bytes that decode
/// to the same message (CDR is canonical for these types, NaN aside: compared by encoding).
fn ros2_one<T: vantage_ros2::RosMessage>(bytes: &[u8]) {
    if let Ok(msg) = vantage_ros2::decode::<T>(bytes) {
        let again = vantage_ros2::encode(&msg);
        match vantage_ros2::decode::<T>(&again) {
            Ok(back) => assert_eq!(
                vantage_ros2::encode(&back),
                again,
                "{}: re-encoding is not stable",
                T::TYPE_NAME
            ),
            Err(e) => panic!(
                "{}: a decoded message does not decode again: {e}",
                T::TYPE_NAME
            ),
        }
    }
}

/// Every ROS 2 message type the bridge reads or writes, from CDR, and the rmw_zenoh attachment.
pub fn ros2(bytes: &[u8]) {
    use vantage_ros2::msg::*;
    ros2_one::<LaserScan>(bytes);
    ros2_one::<Odometry>(bytes);
    ros2_one::<OccupancyGrid>(bytes);
    ros2_one::<TfMessage>(bytes);
    ros2_one::<Twist>(bytes);
    ros2_one::<TwistStamped>(bytes);
    ros2_one::<PoseArray>(bytes);
    ros2_one::<PoseStamped>(bytes);
    ros2_one::<Path>(bytes);
    ros2_one::<StringMsg>(bytes);
    if let Ok(a) = vantage_ros2::rmw::Attachment::decode(bytes) {
        assert_eq!(vantage_ros2::rmw::Attachment::decode(&a.encode()), Ok(a));
    }
}
