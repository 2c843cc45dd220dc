//! Fixed-capacity `#[repr(C)]` twins of the two large same-host messages — the scan and the local
//! map — for iceoryx2 zero-copy, with lossless conversion to and from the wire types of
//! `vantage-msgs`. They live here, beside the iceoryx2 transport, so that the message types stay
//! free of any transport.
//!
//! Every field is a plain number or array: no `bool`s or Rust enums, because shared memory may hold
//! any bit pattern and reading an invalid `bool` is undefined behaviour; flags and tags are `u8`s
//! checked on conversion. [`FixedShape::from_fixed`] checks lengths against capacities and then
//! runs the message's normal validation, so a corrupt sample is a [`DecodeError`], never a panic.

// `#[derive(ZeroCopySend)]` expands to an `unsafe impl` (the trait promises the type is
// self-contained: no pointers, `#[repr(C)]`). That promise holds for these plain-number structs,
// and deriving it is the only way to hand them to iceoryx2, so unsafe is allowed in this module only.
#![allow(unsafe_code)]

use iceoryx2::prelude::ZeroCopySend;
use nalgebra::{Complex, Isometry2, Point2, Translation2, UnitComplex};

use vantage_msgs::{
    DecodeError, Header, InvalidField, LaserScan, LocalMap, Stamp, TimeSource, WireMessage,
    MAX_NAME_LEN, WIRE_VERSION,
};

/// Most rays a [`FixedLaserScan`] holds.
pub const SCAN_MAX_RAYS: usize = 1024;
/// Most cells a [`FixedLocalMap`] holds (100 × 100; the paper's L_t is 50 × 50).
pub const LOCAL_MAP_MAX_CELLS: usize = 100 * 100;

/// A message that has a fixed-shape twin for iceoryx2.
///
/// The twin is written *in place* into a sample loaned from shared memory
/// ([`FixedShape::write_fixed`]) and read *in place* from a received sample
/// ([`FixedShape::from_fixed`] copies just the used cells into the message it returns, then the
/// sample is released) — no twin is built on the stack and copied.
///
/// # Safety
///
/// `Fixed` must be `#[repr(C)]` and made only of plain numbers (`u8` … `u64`, `f32`, `f64`) and
/// arrays or structs of them, so that **every bit pattern is a valid value**: the publisher zeroes a
/// fresh loan before writing into it, and a subscriber reads whatever another process left in
/// shared memory. No `bool`, enum, reference, `NonZero*` or pointer.
pub unsafe trait FixedShape: WireMessage {
    /// The `#[repr(C)]` twin.
    type Fixed: ZeroCopySend + Copy + std::fmt::Debug + Send + Sync + 'static;
    /// The all-zero twin (as a fresh loan holds it).
    fn zeroed_fixed() -> Self::Fixed;
    /// Writes the message into `out`; fails, writing nothing, if a field exceeds the twin's
    /// capacity. Array entries past the used length are left as they are (the publisher has zeroed
    /// them).
    fn write_fixed(&self, out: &mut Self::Fixed) -> Result<(), ToFixedError>;
    /// Rebuilds the message from a twin read out of shared memory; checks everything.
    fn from_fixed(fixed: &Self::Fixed) -> Result<Self, DecodeError>;
    /// The message as a twin of its own (tests, benches).
    fn to_fixed(&self) -> Result<Self::Fixed, ToFixedError> {
        let mut f = Self::zeroed_fixed();
        self.write_fixed(&mut f)?;
        Ok(f)
    }
}

/// A message does not fit its fixed-shape twin.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}.{field}: {len} exceeds the fixed capacity {capacity}")]
pub struct ToFixedError {
    /// Message type.
    pub message: &'static str,
    /// The field too large.
    pub field: &'static str,
    /// Its length.
    pub len: usize,
    /// The capacity.
    pub capacity: usize,
}

/// A name of at most [`MAX_NAME_LEN`] bytes.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
pub struct FixedName {
    /// Used bytes.
    pub len: u8,
    /// UTF-8 bytes, `len` used.
    pub bytes: [u8; MAX_NAME_LEN],
}

impl FixedName {
    fn new(message: &'static str, field: &'static str, s: &str) -> Result<Self, ToFixedError> {
        if s.len() > MAX_NAME_LEN {
            return Err(ToFixedError {
                message,
                field,
                len: s.len(),
                capacity: MAX_NAME_LEN,
            });
        }
        let mut bytes = [0u8; MAX_NAME_LEN];
        bytes[..s.len()].copy_from_slice(s.as_bytes());
        Ok(Self {
            len: s.len() as u8,
            bytes,
        })
    }

    fn get(&self, field: &str) -> Result<String, InvalidField> {
        let used = self.bytes.get(..self.len as usize).ok_or_else(|| {
            InvalidField::new(field, format!("length {} exceeds {MAX_NAME_LEN}", self.len))
        })?;
        String::from_utf8(used.to_vec())
            .map_err(|e| InvalidField::new(field, format!("not UTF-8: {e}")))
    }
}

/// A [`Header`] in fixed shape.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
pub struct FixedHeader {
    /// [`Header::seq`].
    pub seq: u64,
    /// [`Stamp::time_s`], seconds.
    pub stamp_time_s: f64,
    /// [`Stamp::source`]: 0 sim, 1 wall.
    pub stamp_source: u8,
    /// [`Header::robot_id`].
    pub robot_id: FixedName,
    /// [`Header::frame_id`].
    pub frame_id: FixedName,
}

impl FixedHeader {
    /// All zeros (empty names; a placeholder until written).
    const ZERO: Self = Self {
        seq: 0,
        stamp_time_s: 0.0,
        stamp_source: 0,
        robot_id: FixedName {
            len: 0,
            bytes: [0; MAX_NAME_LEN],
        },
        frame_id: FixedName {
            len: 0,
            bytes: [0; MAX_NAME_LEN],
        },
    };

    fn new(message: &'static str, h: &Header) -> Result<Self, ToFixedError> {
        Ok(Self {
            seq: h.seq,
            stamp_time_s: h.stamp.time_s,
            stamp_source: match h.stamp.source {
                TimeSource::Sim => 0,
                TimeSource::Wall => 1,
            },
            robot_id: FixedName::new(message, "header.robot_id", &h.robot_id)?,
            frame_id: FixedName::new(message, "header.frame_id", &h.frame_id)?,
        })
    }

    fn get(&self) -> Result<Header, InvalidField> {
        let source = match self.stamp_source {
            0 => TimeSource::Sim,
            1 => TimeSource::Wall,
            other => {
                return Err(InvalidField::new(
                    "header.stamp.source",
                    format!("tag {other} is neither 0 (sim) nor 1 (wall)"),
                ))
            }
        };
        Ok(Header {
            robot_id: self.robot_id.get("header.robot_id")?,
            seq: self.seq,
            stamp: Stamp {
                time_s: self.stamp_time_s,
                source,
            },
            frame_id: self.frame_id.get("header.frame_id")?,
        })
    }
}

/// An `Isometry2<f64>` in fixed shape: translation and the rotation's unit complex, bit-exact.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
pub struct FixedPose {
    /// Translation x, metres.
    pub x_m: f64,
    /// Translation y, metres.
    pub y_m: f64,
    /// cos(yaw): real part of the rotation.
    pub cos_yaw: f64,
    /// sin(yaw): imaginary part of the rotation.
    pub sin_yaw: f64,
}

impl FixedPose {
    /// All zeros (not a valid rotation: a placeholder until written).
    const ZERO: Self = Self {
        x_m: 0.0,
        y_m: 0.0,
        cos_yaw: 0.0,
        sin_yaw: 0.0,
    };
}

impl From<&Isometry2<f64>> for FixedPose {
    fn from(p: &Isometry2<f64>) -> Self {
        let c = p.rotation.complex();
        Self {
            x_m: p.translation.x,
            y_m: p.translation.y,
            cos_yaw: c.re,
            sin_yaw: c.im,
        }
    }
}

impl From<&FixedPose> for Isometry2<f64> {
    fn from(p: &FixedPose) -> Self {
        // Unchecked on purpose, for a bit-exact round trip; `validate` checks the norm afterwards.
        Isometry2::from_parts(
            Translation2::new(p.x_m, p.y_m),
            UnitComplex::new_unchecked(Complex::new(p.cos_yaw, p.sin_yaw)),
        )
    }
}

fn check_version(expected: &'static str, v: u32) -> Result<(), DecodeError> {
    if v == u32::from(WIRE_VERSION) {
        Ok(())
    } else {
        Err(DecodeError::WrongVersion {
            found: v.min(255) as u8,
            expected,
        })
    }
}

fn finish<T: WireMessage>(msg: Result<T, InvalidField>) -> Result<T, DecodeError> {
    let msg = msg.map_err(|source| DecodeError::Invalid {
        expected: T::NAME,
        source,
    })?;
    msg.validate().map_err(|source| DecodeError::Invalid {
        expected: T::NAME,
        source,
    })?;
    Ok(msg)
}

/// [`LaserScan`] with at most [`SCAN_MAX_RAYS`] rays.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
pub struct FixedLaserScan {
    /// [`WIRE_VERSION`] of the writer.
    pub wire_version: u32,
    /// Rays used in `ranges_m`.
    pub ranges_len: u32,
    /// Header.
    pub header: FixedHeader,
    /// [`LaserScan::map_from_sensor`].
    pub map_from_sensor: FixedPose,
    /// [`LaserScan::angle_min_rad`].
    pub angle_min_rad: f64,
    /// [`LaserScan::angle_max_rad`].
    pub angle_max_rad: f64,
    /// [`LaserScan::angle_increment_rad`].
    pub angle_increment_rad: f64,
    /// [`LaserScan::time_increment_s`].
    pub time_increment_s: f64,
    /// [`LaserScan::scan_time_s`].
    pub scan_time_s: f64,
    /// [`LaserScan::range_min_m`].
    pub range_min_m: f32,
    /// [`LaserScan::range_max_m`].
    pub range_max_m: f32,
    /// [`LaserScan::ranges_m`], `ranges_len` used, metres.
    pub ranges_m: [f32; SCAN_MAX_RAYS],
}

// SAFETY: `FixedLaserScan` is `#[repr(C)]` numbers and arrays of numbers only.
unsafe impl FixedShape for LaserScan {
    type Fixed = FixedLaserScan;

    fn zeroed_fixed() -> FixedLaserScan {
        FixedLaserScan {
            wire_version: 0,
            ranges_len: 0,
            header: FixedHeader::ZERO,
            map_from_sensor: FixedPose::ZERO,
            angle_min_rad: 0.0,
            angle_max_rad: 0.0,
            angle_increment_rad: 0.0,
            time_increment_s: 0.0,
            scan_time_s: 0.0,
            range_min_m: 0.0,
            range_max_m: 0.0,
            ranges_m: [0.0; SCAN_MAX_RAYS],
        }
    }

    fn write_fixed(&self, f: &mut FixedLaserScan) -> Result<(), ToFixedError> {
        let n = self.ranges_m.len();
        if n > SCAN_MAX_RAYS {
            return Err(ToFixedError {
                message: Self::NAME,
                field: "ranges_m",
                len: n,
                capacity: SCAN_MAX_RAYS,
            });
        }
        f.header = FixedHeader::new(Self::NAME, &self.header)?;
        f.wire_version = WIRE_VERSION.into();
        f.ranges_len = n as u32;
        f.map_from_sensor = (&self.map_from_sensor).into();
        f.angle_min_rad = self.angle_min_rad;
        f.angle_max_rad = self.angle_max_rad;
        f.angle_increment_rad = self.angle_increment_rad;
        f.time_increment_s = self.time_increment_s;
        f.scan_time_s = self.scan_time_s;
        f.range_min_m = self.range_min_m;
        f.range_max_m = self.range_max_m;
        f.ranges_m[..n].copy_from_slice(&self.ranges_m);
        Ok(())
    }

    fn from_fixed(f: &FixedLaserScan) -> Result<Self, DecodeError> {
        check_version(Self::NAME, f.wire_version)?;
        finish((|| {
            let ranges = f.ranges_m.get(..f.ranges_len as usize).ok_or_else(|| {
                InvalidField::new(
                    "ranges_m",
                    format!("length {} exceeds capacity {SCAN_MAX_RAYS}", f.ranges_len),
                )
            })?;
            Ok(LaserScan {
                header: f.header.get()?,
                map_from_sensor: (&f.map_from_sensor).into(),
                angle_min_rad: f.angle_min_rad,
                angle_max_rad: f.angle_max_rad,
                angle_increment_rad: f.angle_increment_rad,
                time_increment_s: f.time_increment_s,
                scan_time_s: f.scan_time_s,
                range_min_m: f.range_min_m,
                range_max_m: f.range_max_m,
                ranges_m: ranges.to_vec(),
            })
        })())
    }
}

/// [`LocalMap`] with at most [`LOCAL_MAP_MAX_CELLS`] cells (about 10 KB).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
pub struct FixedLocalMap {
    /// [`WIRE_VERSION`] of the writer.
    pub wire_version: u32,
    /// [`LocalMap::width`], cells.
    pub width: u32,
    /// [`LocalMap::height`], cells.
    pub height: u32,
    /// [`LocalMap::has_reachable_unknown`]: 0 false, 1 true.
    pub has_reachable_unknown: u8,
    /// Header.
    pub header: FixedHeader,
    /// [`LocalMap::source_map_seq`].
    pub source_map_seq: u64,
    /// [`LocalMap::origin_m`] x, metres, map frame.
    pub origin_x_m: f64,
    /// [`LocalMap::origin_m`] y, metres, map frame.
    pub origin_y_m: f64,
    /// [`LocalMap::resolution_m`].
    pub resolution_m: f64,
    /// [`LocalMap::map_from_robot`].
    pub map_from_robot: FixedPose,
    /// [`LocalMap::cells`], `width * height` used.
    pub cells: [u8; LOCAL_MAP_MAX_CELLS],
}

// SAFETY: `FixedLocalMap` is `#[repr(C)]` numbers and arrays of numbers only.
unsafe impl FixedShape for LocalMap {
    type Fixed = FixedLocalMap;

    fn zeroed_fixed() -> FixedLocalMap {
        FixedLocalMap {
            wire_version: 0,
            width: 0,
            height: 0,
            has_reachable_unknown: 0,
            header: FixedHeader::ZERO,
            source_map_seq: 0,
            origin_x_m: 0.0,
            origin_y_m: 0.0,
            resolution_m: 0.0,
            map_from_robot: FixedPose::ZERO,
            cells: [0; LOCAL_MAP_MAX_CELLS],
        }
    }

    fn write_fixed(&self, f: &mut FixedLocalMap) -> Result<(), ToFixedError> {
        let n = self.cells.len();
        if n > LOCAL_MAP_MAX_CELLS {
            return Err(ToFixedError {
                message: Self::NAME,
                field: "cells",
                len: n,
                capacity: LOCAL_MAP_MAX_CELLS,
            });
        }
        f.header = FixedHeader::new(Self::NAME, &self.header)?;
        f.wire_version = WIRE_VERSION.into();
        f.width = self.width;
        f.height = self.height;
        f.has_reachable_unknown = self.has_reachable_unknown.into();
        f.source_map_seq = self.source_map_seq;
        f.origin_x_m = self.origin_m.x;
        f.origin_y_m = self.origin_m.y;
        f.resolution_m = self.resolution_m;
        f.map_from_robot = (&self.map_from_robot).into();
        f.cells[..n].copy_from_slice(&self.cells);
        Ok(())
    }

    fn from_fixed(f: &FixedLocalMap) -> Result<Self, DecodeError> {
        check_version(Self::NAME, f.wire_version)?;
        finish((|| {
            let n = (f.width as usize).saturating_mul(f.height as usize);
            let cells = f.cells.get(..n).ok_or_else(|| {
                InvalidField::new(
                    "width",
                    format!(
                        "{}×{} exceeds capacity {LOCAL_MAP_MAX_CELLS}",
                        f.width, f.height
                    ),
                )
            })?;
            let has_reachable_unknown = match f.has_reachable_unknown {
                0 => false,
                1 => true,
                other => {
                    return Err(InvalidField::new(
                        "has_reachable_unknown",
                        format!("flag {other} is neither 0 nor 1"),
                    ))
                }
            };
            Ok(LocalMap {
                header: f.header.get()?,
                source_map_seq: f.source_map_seq,
                origin_m: Point2::new(f.origin_x_m, f.origin_y_m),
                resolution_m: f.resolution_m,
                width: f.width,
                height: f.height,
                cells: cells.to_vec(),
                map_from_robot: (&f.map_from_robot).into(),
                has_reachable_unknown,
            })
        })())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use vantage_msgs::fixtures as fx;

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
        let size = std::mem::size_of::<FixedLocalMap>();
        assert!((10_000..10_400).contains(&size), "{size}");
    }

    #[test]
    fn a_twin_written_over_an_older_one_reads_back_as_the_new_message() {
        // A reused shared-memory sample holds the previous message; only the used part is written.
        let mut f = fx::local_map("r", 0, 100, 100).to_fixed().expect("fits");
        let small = fx::local_map("robot-2", 9, 7, 13);
        small.write_fixed(&mut f).expect("fits");
        assert_eq!(LocalMap::from_fixed(&f), Ok(small));
        let mut s = fx::laser_scan("r", 0, SCAN_MAX_RAYS)
            .to_fixed()
            .expect("fits");
        let few = fx::laser_scan("r", 1, 3);
        few.write_fixed(&mut s).expect("fits");
        assert_eq!(LaserScan::from_fixed(&s), Ok(few));
        // Too large: an error, and the twin still holds the older message.
        let before = s;
        assert!(fx::laser_scan("r", 2, SCAN_MAX_RAYS + 1)
            .write_fixed(&mut s)
            .is_err());
        assert_eq!(s, before);
    }
}
