//! Codec tests for every wire type: round trip, truncation, foreign prefixes, random bytes, bit
//! flips, invalid fields; and the fixed-shape twins' lossless round trip and corruption handling.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::codec::{decode, encode, DecodeError, WireMessage, PREFIX_LEN, WIRE_VERSION};
use crate::fixed::{FixedShape, LOCAL_MAP_MAX_CELLS, SCAN_MAX_RAYS};
use crate::fixtures as fx;
use crate::map::LocalMap;
use crate::sensor::LaserScan;

/// Runs every codec property on one valid message.
fn check_codec<T: WireMessage + PartialEq>(msg: T) {
    let name = T::NAME;
    msg.validate()
        .unwrap_or_else(|e| panic!("{name} fixture invalid: {e}"));
    let bytes = encode(&msg);
    assert_eq!(decode::<T>(&bytes).as_ref(), Ok(&msg), "{name} round trip");

    // Every strict prefix fails with a typed error.
    for cut in 0..bytes.len() {
        let err = decode::<T>(&bytes[..cut]).expect_err(name);
        if cut < PREFIX_LEN {
            assert!(
                matches!(err, DecodeError::Truncated { .. }),
                "{name} cut {cut}: {err}"
            );
        } else {
            assert!(
                matches!(err, DecodeError::Malformed { .. }),
                "{name} cut {cut}: {err}"
            );
        }
    }

    let mut wrong = bytes.clone();
    wrong[2] = WIRE_VERSION + 1;
    assert_eq!(
        decode::<T>(&wrong),
        Err(DecodeError::WrongVersion {
            found: WIRE_VERSION + 1,
            expected: name
        })
    );
    let mut wrong = bytes.clone();
    wrong[3] = T::WIRE_ID.wrapping_add(100);
    assert!(
        matches!(decode::<T>(&wrong), Err(DecodeError::WrongType { .. })),
        "{name} wrong type"
    );
    let mut wrong = bytes.clone();
    wrong[0] = b'X';
    assert!(
        matches!(decode::<T>(&wrong), Err(DecodeError::BadMagic { .. })),
        "{name} bad magic"
    );
    let mut longer = bytes.clone();
    longer.push(0);
    assert_eq!(
        decode::<T>(&longer),
        Err(DecodeError::TrailingBytes {
            expected: name,
            count: 1
        })
    );

    // Random bytes, random bodies behind a valid prefix, and single-bit flips: never a panic, and
    // anything that does decode is valid and re-encodes to itself.
    let mut rng = ChaCha8Rng::seed_from_u64(u64::from(T::WIRE_ID));
    let mut accepted = 0usize;
    for round in 0..600 {
        let mut buf: Vec<u8> = (0..rng.gen_range(0..300)).map(|_| rng.gen()).collect();
        if round % 2 == 1 {
            buf.splice(
                0..buf.len().min(PREFIX_LEN),
                bytes[..PREFIX_LEN].iter().copied(),
            );
        } else if buf.len() >= 2 && buf[..2] == *b"VT" {
            buf[0] = 0;
        }
        match decode::<T>(&buf) {
            Err(_) => {}
            Ok(m) => {
                assert_eq!(
                    round % 2,
                    1,
                    "{name}: random bytes without the magic decoded"
                );
                accepted += 1;
                assert!(m.validate().is_ok());
                assert_eq!(decode::<T>(&encode(&m)).as_ref(), Ok(&m));
            }
        }
    }
    assert!(
        accepted < 600,
        "{name}: nearly all random bodies accepted: validation is missing"
    );
    for bit in (PREFIX_LEN * 8..bytes.len() * 8).step_by(3) {
        let mut flipped = bytes.clone();
        flipped[bit / 8] ^= 1 << (bit % 8);
        if let Ok(m) = decode::<T>(&flipped) {
            assert!(
                m.validate().is_ok(),
                "{name}: bit {bit} flip decoded to an invalid message"
            );
        }
    }
}

#[test]
fn every_wire_type_round_trips_and_rejects_bad_bytes() {
    let r = "tb3";
    check_codec(fx::laser_scan(r, 1, 32));
    check_codec(fx::odometry(r, 2));
    check_codec(fx::pose_stamped(r, 3));
    check_codec(fx::twist(r, 4));
    check_codec(fx::clock(r, 5));
    check_codec(fx::occupancy_grid(r, 6));
    check_codec(fx::occupancy_grid_delta(r, 7));
    check_codec(fx::local_map(r, 8, 12, 9));
    check_codec(fx::pose_array(r, 9));
    check_codec(fx::next_best_view(r, 10));
    check_codec(fx::path(r, 11));
    check_codec(fx::plan_request(r, 12));
    check_codec(fx::gain_swap_request(r, 13));
    check_codec(fx::gain_swap_ack(r, 14));
    check_codec(fx::tracker_status(r, 15));
    check_codec(fx::heartbeat(r, 16));
}

#[test]
fn wire_ids_are_unique() {
    let mut ids = vec![
        LaserScan::WIRE_ID,
        crate::Odometry::WIRE_ID,
        crate::PoseStamped::WIRE_ID,
        crate::Twist::WIRE_ID,
        crate::Clock::WIRE_ID,
        crate::OccupancyGrid::WIRE_ID,
        crate::OccupancyGridDelta::WIRE_ID,
        LocalMap::WIRE_ID,
        crate::PoseArray::WIRE_ID,
        crate::NextBestView::WIRE_ID,
        crate::Path::WIRE_ID,
        crate::PlanRequest::WIRE_ID,
        crate::GainSwapRequest::WIRE_ID,
        crate::GainSwapAck::WIRE_ID,
        crate::TrackerStatus::WIRE_ID,
        crate::Heartbeat::WIRE_ID,
    ];
    let n = ids.len();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), n);
}

#[test]
fn a_scan_decoded_as_a_map_names_both_types() {
    let err = decode::<LocalMap>(&encode(&fx::laser_scan("r", 0, 8))).expect_err("wrong type");
    assert_eq!(
        err,
        DecodeError::WrongType {
            found: LaserScan::WIRE_ID,
            expected_id: LocalMap::WIRE_ID,
            expected: "LocalMap"
        }
    );
    assert!(err.to_string().contains("LocalMap"), "{err}");
}

#[test]
fn invalid_fields_are_named() {
    let field_of = |e: DecodeError| match e {
        DecodeError::Invalid { source, .. } => source.field,
        other => panic!("expected Invalid, got {other}"),
    };
    let mut m = fx::local_map("r", 0, 4, 4);
    m.cells[5] = 7;
    assert_eq!(
        field_of(decode::<LocalMap>(&encode(&m)).expect_err("cell 7")),
        "cells[5]"
    );
    let mut m = fx::local_map("r", 0, 4, 4);
    m.cells.pop();
    assert_eq!(
        field_of(decode::<LocalMap>(&encode(&m)).expect_err("short")),
        "cells"
    );
    let mut s = fx::laser_scan("r", 0, 8);
    s.map_from_sensor.rotation =
        nalgebra::UnitComplex::new_unchecked(nalgebra::Complex::new(2.0, 0.0));
    assert_eq!(
        field_of(decode::<LaserScan>(&encode(&s)).expect_err("non-unit")),
        "map_from_sensor.rotation"
    );
    let mut s = fx::laser_scan("r", 0, 8);
    s.ranges_m[3] = f32::NAN;
    assert_eq!(
        field_of(decode::<LaserScan>(&encode(&s)).expect_err("nan")),
        "ranges_m[3]"
    );
    let mut g = fx::occupancy_grid("r", 0);
    g.data[10] = 101;
    assert_eq!(
        field_of(decode::<crate::OccupancyGrid>(&encode(&g)).expect_err("101")),
        "data[10]"
    );
    let mut o = fx::odometry("r", 0);
    o.header.robot_id = "a/b".into();
    assert_eq!(
        field_of(decode::<crate::Odometry>(&encode(&o)).expect_err("slash")),
        "header.robot_id"
    );
}

#[test]
fn a_huge_length_prefix_is_refused_without_allocating_it() {
    // Valid prefix, then a header whose robot_id claims 2^60 bytes (varint 0xFF tag = u64).
    let mut bytes = encode(&fx::twist("r", 0))[..PREFIX_LEN].to_vec();
    bytes.push(0xFF);
    bytes.extend_from_slice(&(1u64 << 60).to_le_bytes());
    assert!(matches!(
        decode::<crate::Twist>(&bytes),
        Err(DecodeError::Malformed { .. })
    ));
}

#[test]
fn fixed_twins_round_trip_bit_exactly() {
    for rays in [2, 90, SCAN_MAX_RAYS] {
        let scan = fx::laser_scan("robot-1", 3, rays);
        let fixed = scan.to_fixed().expect("fits");
        assert_eq!(LaserScan::from_fixed(&fixed), Ok(scan));
    }
    for (w, h) in [(1, 1), (50, 50), (100, 100), (7, 13)] {
        let map = fx::local_map("robot-1", 4, w, h);
        let fixed = map.to_fixed().expect("fits");
        assert_eq!(LocalMap::from_fixed(&fixed), Ok(map));
    }
    let mut unreachable = fx::local_map("r", 1, 50, 50);
    unreachable.has_reachable_unknown = false;
    assert_eq!(
        LocalMap::from_fixed(&unreachable.to_fixed().expect("fits")),
        Ok(unreachable)
    );
}

#[test]
fn oversized_messages_do_not_fit_their_twins() {
    let err = fx::laser_scan("r", 0, SCAN_MAX_RAYS + 1)
        .to_fixed()
        .expect_err("too many rays");
    assert_eq!(
        (err.field, err.len, err.capacity),
        ("ranges_m", SCAN_MAX_RAYS + 1, SCAN_MAX_RAYS)
    );
    let err = fx::local_map("r", 0, 101, 100)
        .to_fixed()
        .expect_err("too many cells");
    assert_eq!((err.field, err.capacity), ("cells", LOCAL_MAP_MAX_CELLS));
}

#[test]
fn corrupt_fixed_twins_are_typed_errors() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let good = fx::local_map("r", 0, 50, 50).to_fixed().expect("fits");
    let mut rejected = 0;
    for _ in 0..300 {
        let mut f = good;
        match rng.gen_range(0..6) {
            0 => f.width = rng.gen(),
            1 => f.height = rng.gen(),
            2 => f.has_reachable_unknown = rng.gen(),
            3 => f.header.robot_id.len = rng.gen(),
            4 => f.cells[rng.gen_range(0..2500)] = rng.gen(),
            _ => f.map_from_robot.cos_yaw = rng.gen(),
        }
        match LocalMap::from_fixed(&f) {
            Ok(m) => assert!(m.validate().is_ok()),
            Err(e) => {
                rejected += 1;
                assert!(matches!(e, DecodeError::Invalid { .. }), "{e}");
            }
        }
    }
    assert!(
        rejected > 150,
        "only {rejected} of 300 corruptions rejected"
    );
    let mut f = good;
    f.wire_version = 9;
    assert!(matches!(
        LocalMap::from_fixed(&f),
        Err(DecodeError::WrongVersion { found: 9, .. })
    ));
    let mut s = fx::laser_scan("r", 0, 10).to_fixed().expect("fits");
    s.ranges_len = SCAN_MAX_RAYS as u32 + 1;
    assert!(matches!(
        LaserScan::from_fixed(&s),
        Err(DecodeError::Invalid { .. })
    ));
    s.ranges_len = 10;
    s.header.stamp_source = 5;
    let err = LaserScan::from_fixed(&s).expect_err("bad tag");
    assert!(err.to_string().contains("header.stamp.source"), "{err}");
}

#[test]
fn the_local_map_twin_is_about_ten_kilobytes() {
    let size = std::mem::size_of::<crate::FixedLocalMap>();
    assert!((10_000..10_400).contains(&size), "{size}");
}
