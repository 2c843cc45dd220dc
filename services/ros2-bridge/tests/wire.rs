//! The bridge on the wire: a Zenoh peer in this test plays the robot's ROS 2 side (rmw_zenoh
//! keys, CDR, attachment), the bridge runs on an in-memory Vantage bus. Bad input of every kind is
//! dropped without killing the bridge, commands are clamped, and the robot gets a zero `/cmd_vel`
//! when its input goes stale and when the bridge stops.

use std::time::{Duration, Instant};

use nalgebra::Vector2;
use vantage_bus::{shutdown_channel, Bus, MemoryHub, Service, ServiceContext};
use vantage_msgs::topics;
use vantage_ros2::msg as ros;
use vantage_ros2::rmw::{Attachment, KeyMode};
use vantage_ros2::{encode, type_hash, RosMessage};
use vantage_ros2_bridge::Ros2Bridge;
use zenoh::Wait;

fn key<T: RosMessage>(topic: &str) -> String {
    KeyMode::RmwZenoh { domain_id: 0 }.data_key(
        topic,
        T::TYPE_NAME,
        &type_hash(T::TYPE_NAME).expect("hash"),
    )
}

struct Robot {
    session: zenoh::Session,
    seq: i64,
}

impl Robot {
    fn put(&mut self, key: &str, payload: Vec<u8>, attach: bool) {
        self.seq += 1;
        let put = self.session.put(key, payload);
        let put = if attach {
            put.attachment(
                Attachment {
                    sequence: self.seq,
                    source_timestamp_ns: 0,
                    gid: [9; 16],
                }
                .encode()
                .to_vec(),
            )
        } else {
            put
        };
        put.wait().expect("put");
    }

    fn odom(&mut self, t: f64, x: f64) {
        let msg = ros::Odometry {
            header: ros::Header {
                stamp: ros::Time::from_secs_f64(1000.0 + t),
                frame_id: "odom".into(),
            },
            child_frame_id: "base_footprint".into(),
            pose: ros::PoseWithCovariance {
                pose: ros::Pose::planar(x, 0.0, 0.0),
                ..Default::default()
            },
            ..Default::default()
        };
        self.put(&key::<ros::Odometry>("/odom"), encode(&msg), true);
    }

    fn scan_msg(t: f64) -> ros::LaserScan {
        ros::LaserScan {
            header: ros::Header {
                stamp: ros::Time::from_secs_f64(1000.0 + t),
                frame_id: "base_scan".into(),
            },
            angle_min: 0.0,
            angle_max: 6.2657,
            angle_increment: std::f32::consts::TAU / 360.0,
            time_increment: 0.2 / 360.0,
            scan_time: 0.2,
            range_min: 0.12,
            range_max: 3.5,
            ranges: (0..360)
                .map(|i| {
                    if i % 7 == 0 {
                        f32::NAN
                    } else if i % 5 == 0 {
                        f32::INFINITY
                    } else {
                        1.5
                    }
                })
                .collect(),
            intensities: vec![],
        }
    }

    fn scan(&mut self, t: f64) {
        self.put(
            &key::<ros::LaserScan>("/scan"),
            encode(&Self::scan_msg(t)),
            true,
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_ros_input_is_dropped_commands_are_clamped_and_stale_input_stops_the_robot() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("port")
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"peer\"").expect("cfg");
    c.insert_json5("listen/endpoints", &format!("[\"{endpoint}\"]"))
        .expect("cfg");
    c.insert_json5("scouting/multicast/enabled", "false")
        .expect("cfg");
    let session = zenoh::open(c).await.expect("robot session");
    let cmds = session
        .declare_subscriber(key::<ros::TwistStamped>("/cmd_vel"))
        .await
        .expect("sub");
    let mut robot = Robot { session, seq: 0 };

    let hub = MemoryHub::new();
    let s = vantage_runtime::settings::from_toml(&format!(
        "[robot]\nprofile = \"turtlebot3-burger\"\n[ros2_bridge]\nconnect = [\"{endpoint}\"]\n\
         input_timeout_s = 0.5\ncmd_timeout_s = 0.3\npublish_views = false\n"
    ))
    .expect("settings");
    let bridge = Ros2Bridge::from_settings(&s).expect("bridge");
    let (trigger, shutdown) = shutdown_channel();
    let bus = Bus::in_memory("tb3", "ros2-bridge", &hub).expect("bus");
    let task = tokio::spawn(bridge.run(ServiceContext { bus, shutdown }));
    let watcher = Bus::in_memory("tb3", "test", &hub).expect("bus");
    let mut scans = watcher.subscriber(topics::SCAN).await.expect("sub");
    let mut odoms = watcher.subscriber(topics::ODOM).await.expect("sub");
    let cmd_pub = watcher.publisher(topics::CMD_VEL).await.expect("pub");

    // Until the bridge is connected: good odometry and scans.
    let t0 = Instant::now();
    let mut t = 0.0;
    while odoms.try_recv().is_none() || scans.try_recv().is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the bridge never passed good input on"
        );
        robot.odom(t, 0.0);
        robot.scan(t);
        t += 0.05;
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    tokio::time::sleep(Duration::from_millis(200)).await;
    while scans.try_recv().is_some() || odoms.try_recv().is_some() {}

    // Bad input of every kind: none of it reaches Vantage.
    let good_scan = encode(&Robot::scan_msg(t));
    let scan_key = key::<ros::LaserScan>("/scan");
    let odom_key = key::<ros::Odometry>("/odom");
    robot.put(&scan_key, good_scan[..good_scan.len() / 2].to_vec(), true); // truncated
    let mut xcdr2 = good_scan.clone();
    xcdr2[1] = 0x07;
    robot.put(&scan_key, xcdr2, true); // another encapsulation
    robot.put(&scan_key, good_scan.clone(), false); // no attachment
    robot.put(
        &scan_key,
        encode(&ros::LaserScan {
            ranges: vec![],
            ..Robot::scan_msg(t)
        }),
        true,
    ); // 0 beams
    robot.put(
        &scan_key,
        encode(&ros::LaserScan {
            angle_increment: f32::NAN,
            ..Robot::scan_msg(t)
        }),
        true,
    );
    robot.put(&odom_key, vec![0, 1, 0, 0, 1, 2, 3], true); // garbage
    robot.odom(t + 0.05, 50.0); // a 50 m jump in 0.05 s
    let mut nan = ros::Odometry::default();
    nan.pose.pose.position.x = f64::NAN;
    robot.put(&odom_key, encode(&nan), true);
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert!(scans.try_recv().is_none(), "a bad scan reached Vantage");
    assert!(odoms.try_recv().is_none(), "bad odometry reached Vantage");
    assert!(!task.is_finished(), "the bridge died on bad input");

    // Still alive: good input passes, and a command beyond the limits is clamped.
    let burger = vantage_core::motion::RobotProfile::turtlebot3_burger();
    let mut last_moving = None;
    let t1 = Instant::now();
    while last_moving.is_none() {
        assert!(
            t1.elapsed() < Duration::from_secs(10),
            "no command reached the robot"
        );
        t += 0.05;
        robot.odom(t, 0.0);
        robot.scan(t);
        let mut cmd = vantage_msgs::fixtures::twist("tb3", 0);
        cmd.linear_mps = Vector2::new(3.0, 1.0);
        cmd.angular_radps = -9.0;
        cmd_pub.publish(&cmd).expect("publish");
        tokio::time::sleep(Duration::from_millis(50)).await;
        while let Ok(Some(sample)) = cmds.try_recv() {
            assert!(
                sample.attachment().is_some_and(|a| a.len() == 33),
                "a command without the attachment"
            );
            let msg: ros::TwistStamped =
                vantage_ros2::decode(&sample.payload().to_bytes()).expect("cmd");
            if msg.twist.linear.x != 0.0 {
                last_moving = Some(msg);
            }
        }
    }
    let m = last_moving.expect("moving");
    assert_eq!(
        (m.twist.linear.x, m.twist.linear.y, m.twist.angular.z),
        (burger.max_speed_mps, 0.0, -burger.max_yaw_rate_radps)
    );
    assert_eq!(m.header.frame_id, "base_link");
    assert!(
        odoms.try_recv().is_some() && scans.try_recv().is_some(),
        "good input after bad input"
    );

    // The robot's input stops; Vantage keeps commanding: the bridge sends zero and holds back.
    let stale_from = Instant::now();
    let mut zero_at = None;
    while stale_from.elapsed() < Duration::from_secs(3) {
        let mut cmd = vantage_msgs::fixtures::twist("tb3", 0);
        cmd.linear_mps = Vector2::new(0.1, 0.0);
        cmd_pub.publish(&cmd).expect("publish");
        tokio::time::sleep(Duration::from_millis(50)).await;
        while let Ok(Some(sample)) = cmds.try_recv() {
            let msg: ros::TwistStamped =
                vantage_ros2::decode(&sample.payload().to_bytes()).expect("cmd");
            let zero = msg.twist == ros::Twist::default();
            if zero && zero_at.is_none() {
                zero_at = Some(stale_from.elapsed());
            }
            assert!(
                zero || zero_at.is_none(),
                "a moving command after the stop: {msg:?}"
            );
        }
    }
    let zero_at = zero_at.expect("no zero /cmd_vel after the input went stale");
    assert!(
        zero_at < Duration::from_millis(1500),
        "zero only after {zero_at:?}"
    );

    // Shutdown: a zero command on the way out.
    while cmds.try_recv().ok().flatten().is_some() {}
    trigger.trigger();
    let ended = tokio::time::timeout(Duration::from_secs(5), task)
        .await
        .expect("the bridge stopped")
        .expect("join");
    assert!(ended.is_ok(), "{ended:?}");
    let mut zeros = 0;
    while let Ok(Some(sample)) = cmds.try_recv() {
        let msg: ros::TwistStamped =
            vantage_ros2::decode(&sample.payload().to_bytes()).expect("cmd");
        assert_eq!(msg.twist, ros::Twist::default());
        zeros += 1;
    }
    assert!(zeros >= 1, "no zero /cmd_vel at shutdown");
}
