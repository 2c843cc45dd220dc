//! Codec tests for every wire type: round trip, truncation, foreign prefixes, random bytes, bit
//! flips, invalid fields.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::codec::{decode, encode, DecodeError, WireMessage, PREFIX_LEN, WIRE_VERSION};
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
    check_codec(fx::plan_request_home(r, 17));
    check_codec(fx::explore_request(r, 18));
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
        crate::ExploreRequest::WIRE_ID,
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
    s.ranges_m[3] = -0.5;
    assert_eq!(
        field_of(decode::<LaserScan>(&encode(&s)).expect_err("negative")),
        "ranges_m[3]"
    );
    // What REP 117 lets a scanner send (NaN, ±inf, 0) is carried: the mapper classifies it.
    let mut s = fx::laser_scan("r", 0, 8);
    s.ranges_m[..4].copy_from_slice(&[f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.0]);
    let back = decode::<LaserScan>(&encode(&s)).expect("REP 117 ranges");
    assert!(back.ranges_m[0].is_nan());
    assert_eq!(back.ranges_m[1..4], s.ranges_m[1..4]);
    let mut g = fx::occupancy_grid("r", 0);
    g.data[10] = 101;
    assert_eq!(
        field_of(decode::<crate::OccupancyGrid>(&encode(&g)).expect_err("101")),
        "data[10]"
    );
    // A delta: more changes than its grid has cells, a grid larger than a map may be, an index off it.
    let mut d = fx::occupancy_grid_delta("r", 3);
    let n = (d.info.width * d.info.height) as usize;
    d.cells = vec![d.cells[0]; n + 1];
    assert_eq!(
        field_of(decode::<crate::OccupancyGridDelta>(&encode(&d)).expect_err("too many")),
        "cells"
    );
    let mut d = fx::occupancy_grid_delta("r", 3);
    d.info.width = 1 << 15;
    d.info.height = 1 << 15;
    assert_eq!(
        field_of(decode::<crate::OccupancyGridDelta>(&encode(&d)).expect_err("huge grid")),
        "info"
    );
    let mut d = fx::occupancy_grid_delta("r", 3);
    d.cells[1].index = n as u32;
    assert_eq!(
        field_of(decode::<crate::OccupancyGridDelta>(&encode(&d)).expect_err("off the grid")),
        "cells[1].index"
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
fn the_largest_grid_a_map_may_have_fits_the_codec_and_one_row_more_is_refused() {
    use crate::map::{OccupancyGrid, MAX_GRID_CELLS};
    let mut g: OccupancyGrid = fx::occupancy_grid("tb3", 1);
    g.info.width = 8192;
    g.info.height = (MAX_GRID_CELLS / 8192) as u32;
    g.data = vec![-1; MAX_GRID_CELLS];
    let bytes = encode(&g);
    assert!(
        bytes.len() <= crate::codec::MAX_BODY_BYTES,
        "{}",
        bytes.len()
    );
    assert_eq!(
        decode::<OccupancyGrid>(&bytes).map(|m| m.data.len()),
        Ok(MAX_GRID_CELLS)
    );
    g.info.height += 1;
    g.data.resize(MAX_GRID_CELLS + 8192, -1);
    let e = decode::<OccupancyGrid>(&encode(&g))
        .unwrap_err()
        .to_string();
    assert!(e.contains("info.width") && e.contains("cells"), "{e}");
}
