//! Map messages: the global occupancy grid (`nav_msgs/OccupancyGrid`), its deltas, and the
//! world-aligned local map L_t that the planner works on.

use nalgebra::{Isometry2, Point2};
use serde::{Deserialize, Serialize};

use crate::header::{Header, Stamp};
use crate::sensor::wire_message;
use crate::validate::{check_point, check_pose, check_positive, InvalidField};

/// Occupancy value of an unknown cell (as in `nav_msgs/OccupancyGrid`).
pub const OCC_UNKNOWN: i8 = -1;
/// Occupancy value of a free cell.
pub const OCC_FREE: i8 = 0;
/// Occupancy value of an occupied cell.
pub const OCC_OCCUPIED: i8 = 100;

/// Most cells an [`OccupancyGrid`] may have (2²⁵ ≈ 33.5 M, e.g. 5792² cells: a 290 m square at
/// 0.05 m). Chosen so that the encoded grid stays well inside the codec's
/// [`crate::codec::MAX_BODY_BYTES`] (one byte a cell): whatever the mapper accepts, every subscriber
/// and the mapper's snapshot can decode.
pub const MAX_GRID_CELLS: usize = 1 << 25;

/// Local-map cell value: free.
pub const LOCAL_FREE: u8 = 0;
/// Local-map cell value: occupied.
pub const LOCAL_OCCUPIED: u8 = 1;
/// Local-map cell value: unknown.
pub const LOCAL_UNKNOWN: u8 = 2;

/// Serialises `Vec<i8>` as one byte string (bincode writes a plain `Vec<u8>`/`Vec<i8>` element by
/// element through serde, ~10× slower for a 10 KB grid).
mod i8_bytes {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[i8], s: S) -> Result<S::Ok, S::Error> {
        let bytes: Vec<u8> = v.iter().map(|x| x.to_ne_bytes()[0]).collect();
        s.serialize_bytes(&bytes)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<i8>, D::Error> {
        let bytes = serde_bytes::ByteBuf::deserialize(d)?;
        Ok(bytes.iter().map(|b| i8::from_ne_bytes([*b])).collect())
    }
}

/// Grid geometry (`nav_msgs/MapMetaData`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapMetaData {
    /// Cell edge length, metres.
    pub resolution_m: f64,
    /// Cells along the grid's x axis.
    pub width: u32,
    /// Cells along the grid's y axis.
    pub height: u32,
    /// Pose of the grid's cell (0, 0) outer corner in the map frame (`map_from_grid`).
    pub map_from_grid: Isometry2<f64>,
}

impl MapMetaData {
    fn check(&self, field: &str) -> Result<usize, InvalidField> {
        check_positive(&format!("{field}.resolution_m"), self.resolution_m)?;
        check_pose(&format!("{field}.map_from_grid"), &self.map_from_grid)?;
        (self.width as usize)
            .checked_mul(self.height as usize)
            .ok_or_else(|| InvalidField::new(format!("{field}.width"), "width × height overflows"))
    }
}

/// The global occupancy map (`nav_msgs/OccupancyGrid`): row-major from cell (0, 0), x fastest;
/// values [`OCC_UNKNOWN`] (-1), [`OCC_FREE`] (0) ..= [`OCC_OCCUPIED`] (100). Frame `map`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OccupancyGrid {
    /// Frame = `map`; `seq` is the map version that deltas refer to.
    pub header: Header,
    /// Geometry.
    pub info: MapMetaData,
    /// `width * height` occupancy values.
    #[serde(with = "i8_bytes")]
    pub data: Vec<i8>,
}

fn check_occupancy(field: &str, v: i8) -> Result<(), InvalidField> {
    if (-1..=100).contains(&v) {
        Ok(())
    } else {
        Err(InvalidField::new(
            field,
            format!("occupancy {v} not in -1..=100"),
        ))
    }
}

impl OccupancyGrid {
    fn check(&self) -> Result<(), InvalidField> {
        let n = self.info.check("info")?;
        if n > MAX_GRID_CELLS {
            return Err(InvalidField::new(
                "info.width",
                format!(
                    "{}×{} = {n} cells, more than the {MAX_GRID_CELLS} a map may have",
                    self.info.width, self.info.height
                ),
            ));
        }
        if self.data.len() != n {
            return Err(InvalidField::new(
                "data",
                format!(
                    "{} values for {}×{} cells",
                    self.data.len(),
                    self.info.width,
                    self.info.height
                ),
            ));
        }
        match self.data.iter().position(|v| !(-1..=100).contains(v)) {
            None => Ok(()),
            Some(i) => check_occupancy(&format!("data[{i}]"), self.data[i]),
        }
    }
}
wire_message!(OccupancyGrid, 10);

/// One changed cell of an [`OccupancyGridDelta`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct CellChange {
    /// Index into `OccupancyGrid::data` (row-major, x fastest).
    pub index: u32,
    /// New occupancy value, -1..=100.
    pub value: i8,
}

/// The cells that changed since map version `base_seq` (stamped `base_stamp`). A receiver that does
/// not hold that version with the same `info` must wait for (or request) a full [`OccupancyGrid`].
/// A version is its `seq` *and* its stamp: a restarted mapper may make another version with a
/// `seq` already used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OccupancyGridDelta {
    /// Frame = `map`; `seq` is the map version after applying the delta.
    pub header: Header,
    /// The map version (`OccupancyGrid::header.seq`) this delta applies to.
    pub base_seq: u64,
    /// That version's stamp (`OccupancyGrid::header.stamp`).
    pub base_stamp: Stamp,
    /// Geometry of the grid the indices refer to.
    pub info: MapMetaData,
    /// Changed cells.
    pub cells: Vec<CellChange>,
}

impl OccupancyGridDelta {
    fn check(&self) -> Result<(), InvalidField> {
        let n = self.info.check("info")?;
        if n > MAX_GRID_CELLS {
            return Err(InvalidField::new(
                "info",
                format!("{n} cells, more than the {MAX_GRID_CELLS} a map may have"),
            ));
        }
        if self.cells.len() > n {
            return Err(InvalidField::new(
                "cells",
                format!("{} changes on a grid of {n} cells", self.cells.len()),
            ));
        }
        for (i, c) in self.cells.iter().enumerate() {
            if c.index as usize >= n {
                return Err(InvalidField::new(
                    format!("cells[{i}].index"),
                    format!("{} outside a grid of {n} cells", c.index),
                ));
            }
            check_occupancy(&format!("cells[{i}].value"), c.value)?;
        }
        Ok(())
    }
}
wire_message!(OccupancyGridDelta, 11);

/// The world-aligned local map L_t around the robot (50×50 cells in the paper): row-major from
/// the cell at `origin_m`, x fastest; values [`LOCAL_FREE`], [`LOCAL_OCCUPIED`], [`LOCAL_UNKNOWN`].
/// The crop is axis-aligned with the map frame (no rotation), so only an origin is needed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalMap {
    /// Stamp = stamp of the map it was cut from; frame = `map`.
    pub header: Header,
    /// `header.seq` of the occupancy grid it was cut from.
    pub source_map_seq: u64,
    /// Map-frame position of the outer corner of cell (0, 0) (lowest x, lowest y), metres.
    pub origin_m: Point2<f64>,
    /// Cell edge length, metres.
    pub resolution_m: f64,
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// `width * height` cells, each 0 free / 1 occupied / 2 unknown.
    #[serde(with = "serde_bytes")]
    pub cells: Vec<u8>,
    /// Robot pose in the map frame at the time of the crop.
    pub map_from_robot: Isometry2<f64>,
    /// Whether unknown space in L_t is reachable from the robot through free space; `false` is a
    /// local minimum and hands over to the global frontier planner.
    pub has_reachable_unknown: bool,
}

impl LocalMap {
    fn check(&self) -> Result<(), InvalidField> {
        check_point("origin_m", &self.origin_m)?;
        check_positive("resolution_m", self.resolution_m)?;
        check_pose("map_from_robot", &self.map_from_robot)?;
        let n = (self.width as usize)
            .checked_mul(self.height as usize)
            .ok_or_else(|| InvalidField::new("width", "width × height overflows"))?;
        if self.cells.len() != n {
            return Err(InvalidField::new(
                "cells",
                format!(
                    "{} cells for {}×{}",
                    self.cells.len(),
                    self.width,
                    self.height
                ),
            ));
        }
        match self.cells.iter().position(|c| *c > LOCAL_UNKNOWN) {
            None => Ok(()),
            Some(i) => Err(InvalidField::new(
                format!("cells[{i}]"),
                format!("{} is not 0 free / 1 occupied / 2 unknown", self.cells[i]),
            )),
        }
    }
}
wire_message!(LocalMap, 12);
