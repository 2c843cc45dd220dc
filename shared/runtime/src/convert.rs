//! Wire ⇄ core conversions: occupancy grids (row-major `i8` on the wire, x-major cells in the core),
//! the local map L_t, and poses (metres on the wire, voxels in the core).

use nalgebra::{Isometry2, Point2, Vector2};
use vantage_core::encoding::LocalMap as CoreLocal;
use vantage_core::{Cell, GridPose, OccupancyGrid as CoreGrid};
use vantage_msgs::{
    frames, Header, LocalMap, MapMetaData, OccupancyGrid, Stamp, LOCAL_FREE, LOCAL_OCCUPIED,
    LOCAL_UNKNOWN,
};

use crate::RuntimeError;

pub use vantage_core::grid::OCCUPIED_FROM;

/// The wire form of a core grid; `seq` is the map version, `stamp_s` the sim time of its newest scan.
pub fn grid_to_msg(grid: &CoreGrid, robot_id: &str, seq: u64, stamp_s: f64) -> OccupancyGrid {
    OccupancyGrid {
        header: Header::new(robot_id, seq, Stamp::sim(stamp_s), frames::MAP),
        info: map_info(grid),
        data: grid.occupancy_row_major(),
    }
}

/// The wire geometry of a core grid (size, resolution, origin; never rotated).
pub fn map_info(grid: &CoreGrid) -> MapMetaData {
    let o = grid.origin_m();
    MapMetaData {
        resolution_m: grid.resolution_m(),
        width: grid.size_x() as u32,
        height: grid.size_y() as u32,
        map_from_grid: Isometry2::new(Vector2::new(o.x, o.y), 0.0),
    }
}

/// The core grid of a wire map. Refuses rotated grids (the core's grids are axis-aligned).
pub fn grid_from_msg(msg: &OccupancyGrid) -> Result<CoreGrid, RuntimeError> {
    let info = &msg.info;
    if info.map_from_grid.rotation.angle().abs() > 1e-9 {
        return Err(RuntimeError::BadMessage(format!(
            "map seq {}: grid rotated by {} rad; only axis-aligned grids are supported",
            msg.header.seq,
            info.map_from_grid.rotation.angle()
        )));
    }
    let (w, h) = (info.width as usize, info.height as usize);
    if w == 0 || h == 0 {
        return Err(RuntimeError::BadMessage(format!(
            "map seq {}: empty grid {w}×{h}",
            msg.header.seq
        )));
    }
    let t = info.map_from_grid.translation.vector;
    CoreGrid::from_occupancy_row_major(w, h, info.resolution_m, Point2::new(t.x, t.y), &msg.data)
        .ok_or_else(|| {
            RuntimeError::BadMessage(format!(
                "map seq {}: {} cells of data for a {w}×{h} grid",
                msg.header.seq,
                msg.data.len()
            ))
        })
}

/// Number of known (not unknown) cells of a wire map.
pub fn known_cells(msg: &OccupancyGrid) -> usize {
    msg.data.iter().filter(|v| **v >= 0).count()
}

/// The core grid of the newest map a service has converted, kept until a new version arrives: the
/// sampler and the gain evaluator each plan on the same map version several times (and the map of
/// a plan is often the one of the plan before), so each version is converted once, not per plan.
#[derive(Debug, Default)]
pub struct GridCache {
    key: Option<MapVersion>,
    grid: Option<CoreGrid>,
}

/// What identifies a map version: who sent it, its seq and stamp, and its geometry. A mapper
/// restarted without its snapshot counts from seq 0 again, but at a later stamp (or with another
/// geometry, if its settings changed).
#[derive(Debug, Clone, PartialEq, Eq)]
struct MapVersion {
    robot_id: String,
    seq: u64,
    stamp_bits: u64,
    width: u32,
    height: u32,
    resolution_bits: u64,
    origin_bits: [u64; 3],
    cells: usize,
}

impl MapVersion {
    fn of(msg: &OccupancyGrid) -> Self {
        let t = msg.info.map_from_grid.translation.vector;
        Self {
            robot_id: msg.header.robot_id.clone(),
            seq: msg.header.seq,
            stamp_bits: msg.header.stamp.time_s.to_bits(),
            width: msg.info.width,
            height: msg.info.height,
            resolution_bits: msg.info.resolution_m.to_bits(),
            origin_bits: [
                t.x.to_bits(),
                t.y.to_bits(),
                msg.info.map_from_grid.rotation.angle().to_bits(),
            ],
            cells: msg.data.len(),
        }
    }
}

impl GridCache {
    /// The core grid of `msg`, converted only when `msg` is another version than the cached one.
    pub fn grid(&mut self, msg: &OccupancyGrid) -> Result<&CoreGrid, RuntimeError> {
        let hit = self.grid.is_some() && self.key.as_ref() == Some(&MapVersion::of(msg));
        if !hit {
            self.key = None;
            self.grid = Some(grid_from_msg(msg)?);
            self.key = Some(MapVersion::of(msg));
        }
        self.grid
            .as_ref()
            .ok_or_else(|| RuntimeError::BadMessage("map cache empty".into()))
    }
}

/// The wire form of L_t, cut from map version `source_map_seq`; `header.seq` is the plan's seq.
pub fn local_to_msg(
    local: &CoreLocal,
    header: Header,
    source_map_seq: u64,
    map_from_robot: Isometry2<f64>,
    has_reachable_unknown: bool,
) -> LocalMap {
    let g = &local.grid;
    let (w, h) = (g.size_x(), g.size_y());
    let mut cells = vec![LOCAL_UNKNOWN; w * h];
    for x in 0..w {
        for y in 0..h {
            cells[y * w + x] = match g.get(x, y) {
                Cell::Free => LOCAL_FREE,
                Cell::Occupied => LOCAL_OCCUPIED,
                Cell::Unknown => LOCAL_UNKNOWN,
            };
        }
    }
    LocalMap {
        header,
        source_map_seq,
        origin_m: g.origin_m(),
        resolution_m: g.resolution_m(),
        width: w as u32,
        height: h as u32,
        cells,
        map_from_robot,
        has_reachable_unknown,
    }
}

/// The core L_t of a wire local map, placed on `full` (whose origin gives the window's start cell).
pub fn local_from_msg(msg: &LocalMap, full: &CoreGrid) -> Result<CoreLocal, RuntimeError> {
    let (w, h) = (msg.width as usize, msg.height as usize);
    if w != h || w < 4 {
        return Err(RuntimeError::BadMessage(format!(
            "local map seq {}: {w}×{h} cells; expected a square of at least 4",
            msg.header.seq
        )));
    }
    if (msg.resolution_m - full.resolution_m()).abs() > 1e-9 {
        return Err(RuntimeError::BadMessage(format!(
            "local map seq {}: resolution {} m differs from the map's {} m",
            msg.header.seq,
            msg.resolution_m,
            full.resolution_m()
        )));
    }
    let mut grid = CoreGrid::new(w, h, msg.resolution_m, msg.origin_m, Cell::Unknown);
    for y in 0..h {
        for x in 0..w {
            let c = match msg.cells[y * w + x] {
                LOCAL_FREE => Cell::Free,
                LOCAL_OCCUPIED => Cell::Occupied,
                _ => Cell::Unknown,
            };
            grid.set(x, y, c);
        }
    }
    let d = (msg.origin_m - full.origin_m()) / full.resolution_m();
    Ok(CoreLocal {
        start: (d.x.round() as i64, d.y.round() as i64),
        grid,
    })
}

/// Grid pose of a map-frame pose on `grid`.
pub fn grid_pose(grid: &CoreGrid, map_from_robot: &Isometry2<f64>) -> GridPose {
    grid.grid_pose_from_map(map_from_robot)
}

/// Map-frame pose of a grid pose on `grid`.
pub fn map_pose(grid: &CoreGrid, pose: &GridPose) -> Isometry2<f64> {
    grid.map_pose_from_grid(pose)
}

/// `(x_m, y_m, yaw_rad)` of a pose.
pub fn xy_yaw(p: &Isometry2<f64>) -> (f64, f64, f64) {
    (p.translation.x, p.translation.y, p.rotation.angle())
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_msgs::{OCC_FREE, OCC_OCCUPIED, OCC_UNKNOWN};

    #[test]
    fn the_cores_occupancy_values_are_the_wires() {
        assert_eq!(Cell::Free.occupancy(), OCC_FREE);
        assert_eq!(Cell::Occupied.occupancy(), OCC_OCCUPIED);
        assert_eq!(Cell::Unknown.occupancy(), OCC_UNKNOWN);
        for v in [OCC_FREE, OCC_OCCUPIED, OCC_UNKNOWN] {
            assert_eq!(Cell::from_occupancy(v).occupancy(), v);
        }
        assert_eq!(Cell::from_occupancy(OCCUPIED_FROM - 1), Cell::Free);
        assert_eq!(Cell::from_occupancy(OCCUPIED_FROM), Cell::Occupied);
    }

    #[test]
    fn the_grid_cache_converts_each_map_version_once() {
        let mut g = CoreGrid::new(6, 4, 0.2, Point2::origin(), Cell::Unknown);
        g.set(1, 2, Cell::Occupied);
        let v1 = grid_to_msg(&g, "tb3", 1, 0.5);
        let mut cache = GridCache::default();
        assert_eq!(cache.grid(&v1).expect("converts"), &g);
        // Same version: the cached grid, even if the bytes were (wrongly) changed in between.
        let mut tampered = v1.clone();
        tampered.data[0] = 100;
        assert_eq!(cache.grid(&tampered).expect("cached"), &g);
        // A new seq, or the same seq at another stamp (a restarted mapper): converted again.
        g.set(0, 0, Cell::Free);
        let v2 = grid_to_msg(&g, "tb3", 2, 0.7);
        assert_eq!(cache.grid(&v2).expect("converts"), &g);
        let restarted = grid_to_msg(&g.like(Cell::Unknown), "tb3", 2, 9.0);
        assert_eq!(
            cache.grid(&restarted).expect("converts").counts().unknown,
            24
        );
    }

    #[test]
    fn grids_round_trip_through_the_wire() {
        let mut g = CoreGrid::new(5, 3, 0.2, Point2::new(1.0, -2.0), Cell::Unknown);
        g.set(4, 0, Cell::Occupied);
        g.set(1, 2, Cell::Free);
        let m = grid_to_msg(&g, "r", 7, 1.5);
        assert_eq!(m.data[4], OCC_OCCUPIED);
        assert_eq!(m.data[2 * 5 + 1], OCC_FREE);
        assert_eq!(known_cells(&m), 2);
        assert_eq!(grid_from_msg(&m).expect("grid"), g);
        let p = GridPose::new(Point2::new(2.0, 1.0), 0.5);
        let back = grid_pose(&g, &map_pose(&g, &p));
        assert!((back.position - p.position).norm() < 1e-9);
    }

    #[test]
    fn local_maps_round_trip_and_find_their_start() {
        let mut full = CoreGrid::new(20, 20, 0.2, Point2::origin(), Cell::Unknown);
        full.set(10, 10, Cell::Free);
        full.set(11, 10, Cell::Occupied);
        let local = CoreLocal::crop(&full, &GridPose::new(Point2::new(10.0, 10.0), 0.0), 8);
        let h = Header::new("r", 3, Stamp::sim(0.0), frames::MAP);
        let msg = local_to_msg(&local, h, 1, Isometry2::identity(), true);
        let back = local_from_msg(&msg, &full).expect("local");
        assert_eq!(back, local);
    }
}
