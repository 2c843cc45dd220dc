//! CDR bytes of every message type against the bytes an independent ROS 2 library makes for the
//! same values: `tests/fixtures/cdr_golden.json`, written by `scripts/ros2_cdr_fixtures.py` with
//! rosbags (Jazzy type store). The values below and in the script must stay the same. The
//! fixture also holds rosbags' RIHS01 hashes, compared to the ones computed here.

use std::collections::BTreeMap;

use serde::Deserialize;
use vantage_ros2::msg::*;
use vantage_ros2::{decode, encode, type_hash, RosMessage};

#[derive(Deserialize)]
struct Golden {
    cdr: BTreeMap<String, String>,
    rihs01: BTreeMap<String, String>,
}

fn golden() -> Golden {
    serde_json::from_str(include_str!("fixtures/cdr_golden.json")).expect("fixture parses")
}

/// Python writes float32 fields from a float64 value: round the same way.
fn f32_of(v: f64) -> f32 {
    v as f32
}

fn header(sec: i32, frame: &str) -> Header {
    Header {
        stamp: Time {
            sec,
            nanosec: 123_456_789,
        },
        frame_id: frame.into(),
    }
}

fn cov() -> Covariance {
    let mut c = [0.0; 36];
    for (i, v) in c.iter_mut().enumerate() {
        *v = i as f64 * 0.5;
    }
    Covariance(c)
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn check<T: RosMessage + PartialEq + std::fmt::Debug>(g: &Golden, msg: T) {
    let want = g
        .cdr
        .get(T::TYPE_NAME)
        .unwrap_or_else(|| panic!("no fixture for {}", T::TYPE_NAME));
    let bytes = encode(&msg);
    assert_eq!(
        &hex(&bytes),
        want,
        "{}: CDR differs from rosbags'",
        T::TYPE_NAME
    );
    let back: T = decode(&bytes).expect("decodes");
    assert_eq!(back, msg, "{} round trip", T::TYPE_NAME);
    let want_hash = &g.rihs01[T::TYPE_NAME];
    assert_eq!(
        &type_hash(T::TYPE_NAME).expect("hash").to_string(),
        want_hash,
        "{}",
        T::TYPE_NAME
    );
}

#[test]
fn cdr_of_every_message_type_matches_rosbags_byte_for_byte() {
    let g = golden();
    check(
        &g,
        LaserScan {
            header: header(7, "base_scan"),
            angle_min: 0.0,
            angle_max: f32_of(6.2657318),
            angle_increment: f32_of(0.017453292),
            time_increment: f32_of(0.0005592),
            scan_time: f32_of(0.2),
            range_min: f32_of(0.12),
            range_max: f32_of(3.5),
            ranges: vec![0.5, 1.25, f32::INFINITY, 0.0, f32_of(3.4)],
            intensities: vec![],
        },
    );
    check(
        &g,
        Odometry {
            header: header(8, "odom"),
            child_frame_id: "base_footprint".into(),
            pose: PoseWithCovariance {
                pose: Pose::planar(1.5, -2.25, 0.75),
                covariance: cov(),
            },
            twist: TwistWithCovariance {
                twist: Twist::planar(0.2, -0.5),
                covariance: cov(),
            },
        },
    );
    check(&g, Twist::planar(0.22, 2.84));
    check(
        &g,
        TwistStamped {
            header: header(9, "base_link"),
            twist: Twist::planar(-0.1, 0.3),
        },
    );
    check(
        &g,
        OccupancyGrid {
            header: header(10, "map"),
            info: MapMetaData {
                map_load_time: Time { sec: 1, nanosec: 2 },
                resolution: f32_of(0.05),
                width: 3,
                height: 2,
                origin: Pose::planar(-10.0, -10.0, 0.0),
            },
            data: vec![-1, 0, 100, 0, -1, 50],
        },
    );
    check(
        &g,
        Path {
            header: header(11, "map"),
            poses: vec![
                PoseStamped {
                    header: header(11, "map"),
                    pose: Pose::planar(0.5, 0.5, 0.0),
                },
                PoseStamped {
                    header: header(12, "map"),
                    pose: Pose::planar(1.0, 2.0, 1.0),
                },
            ],
        },
    );
    check(
        &g,
        PoseArray {
            header: header(13, "map"),
            poses: vec![Pose::planar(1.0, 1.0, 0.5), Pose::planar(-3.0, 4.0, -2.0)],
        },
    );
    check(
        &g,
        PoseStamped {
            header: header(14, "map"),
            pose: Pose::planar(2.0, 3.0, 3.0),
        },
    );
    check(
        &g,
        TfMessage {
            transforms: vec![TransformStamped {
                header: header(15, "map"),
                child_frame_id: "odom".into(),
                transform: Transform {
                    translation: Vector3 {
                        x: 0.1,
                        y: -0.2,
                        z: 0.0,
                    },
                    rotation: Quaternion::from_yaw(0.1),
                },
            }],
        },
    );
    check(
        &g,
        StringMsg {
            data: "exploring 42.5 m2".into(),
        },
    );
    assert_eq!(g.cdr.len(), 10, "a fixture without a check here");
}

#[test]
fn truncated_wrong_header_and_oversized_lengths_are_errors_not_panics() {
    let g = golden();
    let scan = (0..g.cdr["sensor_msgs/msg/LaserScan"].len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&g.cdr["sensor_msgs/msg/LaserScan"][i..i + 2], 16).unwrap())
        .collect::<Vec<u8>>();
    assert!(decode::<LaserScan>(&scan).is_ok());
    for cut in 0..scan.len() {
        assert!(
            decode::<LaserScan>(&scan[..cut]).is_err(),
            "cut at {cut} decoded"
        );
    }
    let mut xcdr2 = scan.clone();
    xcdr2[1] = 0x07;
    assert!(matches!(
        decode::<LaserScan>(&xcdr2),
        Err(vantage_ros2::CdrError::Encapsulation(0, 7))
    ));
    // The frame id's length claims 4 GB: refused without allocating it.
    let mut huge = scan.clone();
    huge[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(decode::<LaserScan>(&huge).is_err());
    // The ranges' count claims 2^30 beams on a 40-byte tail.
    let mut many = encode(&LaserScan::default());
    let at = many.len() - 8;
    many[at..at + 4].copy_from_slice(&(1u32 << 30).to_le_bytes());
    assert!(decode::<LaserScan>(&many).is_err());
    // A message followed by garbage is not the message.
    let mut tail = scan.clone();
    tail.extend_from_slice(&[0; 8]);
    assert!(matches!(
        decode::<LaserScan>(&tail),
        Err(vantage_ros2::CdrError::Trailing { extra: 8, .. })
    ));
    // Another type's bytes do not pass as a scan.
    assert!(decode::<LaserScan>(&encode(&Twist::planar(1.0, 2.0))).is_err());
}
