//! The mapper: fuses scans into the occupancy grid and publishes the map after every fused scan
//! (`header.seq` = map version, `header.stamp` = sim time of the newest fused scan).
//!
//! Restart safety: every scan is appended to a journal (`<snapshot_path>.journal`) before the map that
//! contains it is published; every `snapshot_period_s` (wall) and on stop the map is written to
//! `snapshot_path` (write to a temporary file, then rename) and the journal is emptied. On start the
//! snapshot is loaded and the journal replayed, so a restart — even after `kill -9` — loses no cell
//! that any published map held. A truncated last journal record (killed mid-write) is dropped.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use nalgebra::Point2;
use serde::Deserialize;
use vantage_bus::{Service, ServiceContext, ServiceError, ServicePorts, Settings};
use vantage_core::scan::{fuse_scan, ScanAngles};
use vantage_core::{Cell, OccupancyGrid};
use vantage_msgs::{decode, encode, topics, LaserScan};

use vantage_runtime::convert::{grid_from_msg, grid_to_msg};
use vantage_runtime::settings::{positive, section};
use vantage_runtime::RuntimeError;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    resolution_m: f64,
    width_m: f64,
    height_m: f64,
    origin_x_m: f64,
    origin_y_m: f64,
    snapshot_path: String,
    snapshot_period_s: f64,
}

/// `[mapper]`, validated.
#[derive(Debug, Clone)]
pub struct MapperConfig {
    /// Cell edge, metres.
    pub resolution_m: f64,
    /// Cells along x.
    pub width: usize,
    /// Cells along y.
    pub height: usize,
    /// Map-frame corner of cell (0, 0), metres.
    pub origin_m: Point2<f64>,
    /// Snapshot file ("" = no persistence).
    pub snapshot_path: Option<PathBuf>,
    /// Wall seconds between snapshots.
    pub snapshot_period_s: f64,
}

impl MapperConfig {
    /// Reads and checks `[mapper]`.
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        let r: Raw = section(s, "mapper")?;
        let res = positive("mapper.resolution_m", r.resolution_m)?;
        let cells = |key: &str, m: f64| -> Result<usize, RuntimeError> {
            let n = (positive(key, m)? / res).round() as usize;
            if !(4..=8192).contains(&n) {
                return Err(RuntimeError::config(
                    key,
                    format!("{m} m is {n} cells, not 4..=8192"),
                ));
            }
            Ok(n)
        };
        if !(r.origin_x_m.is_finite() && r.origin_y_m.is_finite()) {
            return Err(RuntimeError::config(
                "mapper.origin_x_m",
                "origin must be finite",
            ));
        }
        Ok(Self {
            resolution_m: res,
            width: cells("mapper.width_m", r.width_m)?,
            height: cells("mapper.height_m", r.height_m)?,
            origin_m: Point2::new(r.origin_x_m, r.origin_y_m),
            snapshot_path: (!r.snapshot_path.is_empty()).then(|| PathBuf::from(r.snapshot_path)),
            snapshot_period_s: positive("mapper.snapshot_period_s", r.snapshot_period_s)?,
        })
    }

    fn empty_grid(&self) -> OccupancyGrid {
        OccupancyGrid::new(
            self.width,
            self.height,
            self.resolution_m,
            self.origin_m,
            Cell::Unknown,
        )
    }
}

/// The map with its version and stamp, and its persistence.
pub struct MapStore {
    /// The grid.
    pub grid: OccupancyGrid,
    /// Version (fused scans so far, across restarts).
    pub seq: u64,
    /// Sim time of the newest fused scan.
    pub stamp_s: f64,
    snapshot: Option<PathBuf>,
    journal: Option<std::fs::File>,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RuntimeError + '_ {
    move |source| RuntimeError::Io {
        path: path.display().to_string(),
        source,
    }
}

fn journal_path(snapshot: &Path) -> PathBuf {
    let mut s = snapshot.as_os_str().to_owned();
    s.push(".journal");
    PathBuf::from(s)
}

impl MapStore {
    /// Opens the store: loads the snapshot and replays the journal if they exist.
    pub fn open(cfg: &MapperConfig, robot_id: &str) -> Result<Self, RuntimeError> {
        let mut store = Self {
            grid: cfg.empty_grid(),
            seq: 0,
            stamp_s: 0.0,
            snapshot: cfg.snapshot_path.clone(),
            journal: None,
        };
        let Some(snap) = cfg.snapshot_path.clone() else {
            return Ok(store);
        };
        if let Some(dir) = snap.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        }
        if snap.exists() {
            let bytes = std::fs::read(&snap).map_err(io_err(&snap))?;
            match decode::<vantage_msgs::OccupancyGrid>(&bytes)
                .map_err(|e| RuntimeError::BadMessage(e.to_string()))
                .and_then(|m| grid_from_msg(&m).map(|g| (m, g)))
            {
                Ok((m, g))
                    if g.size_x() == cfg.width
                        && g.size_y() == cfg.height
                        && (g.resolution_m() - cfg.resolution_m).abs() < 1e-9 =>
                {
                    store.grid = g;
                    store.seq = m.header.seq;
                    store.stamp_s = m.header.stamp.time_s;
                    tracing::info!(path = %snap.display(), seq = store.seq, known = store.known(), "restored the map snapshot");
                }
                Ok(_) => {
                    tracing::warn!(path = %snap.display(), "snapshot has another geometry than [mapper]: starting from an empty map")
                }
                Err(e) => {
                    tracing::warn!(path = %snap.display(), error = %e, "snapshot unreadable: starting from an empty map")
                }
            }
        }
        let jpath = journal_path(&snap);
        if jpath.exists() {
            let bytes = std::fs::read(&jpath).map_err(io_err(&jpath))?;
            let (mut replayed, mut at) = (0usize, 0usize);
            while at + 4 <= bytes.len() {
                let len =
                    u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
                        as usize;
                let Some(body) = bytes.get(at + 4..at + 4 + len) else {
                    tracing::warn!(path = %jpath.display(), "journal ends in a truncated record: dropped");
                    break;
                };
                match decode::<LaserScan>(body) {
                    Ok(s) => {
                        store.apply(&s);
                        replayed += 1;
                    }
                    Err(e) => {
                        tracing::warn!(path = %jpath.display(), error = %e, "bad journal record: replay stops here");
                        break;
                    }
                }
                at += 4 + len;
            }
            tracing::info!(path = %jpath.display(), replayed, seq = store.seq, known = store.known(), "replayed the scan journal");
        }
        store.journal = Some(
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&jpath)
                .map_err(io_err(&jpath))?,
        );
        let _ = robot_id;
        Ok(store)
    }

    fn apply(&mut self, s: &LaserScan) -> usize {
        let angles = ScanAngles {
            angle_min_rad: s.angle_min_rad,
            angle_increment_rad: s.angle_increment_rad,
        };
        let n = fuse_scan(
            &mut self.grid,
            &s.map_from_sensor,
            angles,
            f64::from(s.range_max_m),
            &s.ranges_m,
        );
        self.seq += 1;
        self.stamp_s = self.stamp_s.max(s.header.stamp.time_s);
        n
    }

    /// Journals and fuses one scan; returns the newly known cells.
    pub fn fuse(&mut self, s: &LaserScan) -> Result<usize, RuntimeError> {
        if let (Some(j), Some(snap)) = (self.journal.as_mut(), self.snapshot.as_ref()) {
            let body = encode(s);
            let mut rec = (body.len() as u32).to_le_bytes().to_vec();
            rec.extend_from_slice(&body);
            j.write_all(&rec).map_err(io_err(&journal_path(snap)))?;
        }
        Ok(self.apply(s))
    }

    /// Known (not unknown) cells.
    pub fn known(&self) -> usize {
        self.grid
            .cells()
            .iter()
            .filter(|c| **c != Cell::Unknown)
            .count()
    }

    /// Writes the snapshot and empties the journal.
    pub fn snapshot(&mut self, robot_id: &str) -> Result<(), RuntimeError> {
        let Some(snap) = self.snapshot.clone() else {
            return Ok(());
        };
        let mut tmp = snap.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = PathBuf::from(tmp);
        let msg = grid_to_msg(&self.grid, robot_id, self.seq, self.stamp_s);
        std::fs::write(&tmp, encode(&msg)).map_err(io_err(&tmp))?;
        std::fs::rename(&tmp, &snap).map_err(io_err(&snap))?;
        if let Some(j) = self.journal.as_mut() {
            j.set_len(0).map_err(io_err(&journal_path(&snap)))?;
        }
        Ok(())
    }
}

/// The mapper service.
pub struct Mapper {
    cfg: MapperConfig,
}

impl Mapper {
    /// A mapper with `cfg`.
    pub fn new(cfg: MapperConfig) -> Self {
        Self { cfg }
    }

    /// From settings.
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        Ok(Self::new(MapperConfig::from_settings(s)?))
    }
}

impl Service for Mapper {
    fn name(&self) -> &str {
        "mapper"
    }

    fn ports(&self) -> ServicePorts {
        ServicePorts {
            subscribes: vec![topics::SCAN.name()],
            publishes: vec![topics::MAP.name()],
            waits_for: vec![match &self.cfg.snapshot_path {
                Some(p) => format!("scans (snapshot {})", p.display()),
                None => "scans (no snapshot: a restart starts empty)".into(),
            }],
        }
    }

    async fn run(self, ctx: ServiceContext) -> Result<(), ServiceError> {
        let bus = &ctx.bus;
        let robot = bus.robot_id().to_string();
        let mut store = MapStore::open(&self.cfg, &robot)?;
        let map_pub = bus.publisher(topics::MAP).await?;
        let mut scans = bus.subscriber(topics::SCAN).await?;
        let period = Duration::from_secs_f64(self.cfg.snapshot_period_s);
        let mut last_snapshot = Instant::now();
        let mut tick = tokio::time::interval(period);
        if store.seq > 0 {
            map_pub.publish(&grid_to_msg(&store.grid, &robot, store.seq, store.stamp_s))?;
        }
        loop {
            tokio::select! {
                s = scans.recv() => {
                    let Some(s) = s else { break };
                    if !(s.range_max_m.is_finite() && s.ranges_m.len() <= 4096) {
                        tracing::warn!(seq = s.header.seq, "scan with an infinite range_max or too many rays dropped");
                        continue;
                    }
                    store.fuse(&s)?;
                    map_pub.publish(&grid_to_msg(&store.grid, &robot, store.seq, store.stamp_s))?;
                }
                _ = tick.tick() => {
                    if last_snapshot.elapsed() >= period {
                        store.snapshot(&robot)?;
                        last_snapshot = Instant::now();
                    }
                }
                _ = ctx.shutdown.wait() => break,
            }
        }
        store.snapshot(&robot)?;
        tracing::info!(
            seq = store.seq,
            known = store.known(),
            "map snapshot written on stop"
        );
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Isometry2;
    use vantage_core::scan::laser_ranges;
    use vantage_msgs::{frames, Header, Stamp};

    /// A 12 m box with one wall across it, and a scan of it from the middle looking along +x.
    fn world() -> OccupancyGrid {
        let mut g = OccupancyGrid::new(60, 60, 0.2, Point2::origin(), Cell::Free);
        for i in 0..60 {
            for (x, y) in [(i, 0), (i, 59), (0, i), (59, i), (45, i)] {
                g.set(x, y, Cell::Occupied);
            }
        }
        g
    }

    fn scan(truth: &OccupancyGrid, yaw: f64, seq: u64) -> LaserScan {
        let pose = Isometry2::new(nalgebra::Vector2::new(6.0, 6.0), yaw);
        let angles = ScanAngles::spread(std::f64::consts::FRAC_PI_2, 59);
        LaserScan {
            header: Header::new("tb3", seq, Stamp::sim(seq as f64), frames::SENSOR),
            map_from_sensor: pose,
            angle_min_rad: angles.angle_min_rad,
            angle_max_rad: angles.angle_min_rad + angles.angle_increment_rad * 58.0,
            angle_increment_rad: angles.angle_increment_rad,
            time_increment_s: 0.0,
            scan_time_s: 0.2,
            range_min_m: 0.0,
            range_max_m: 5.0,
            ranges_m: laser_ranges(truth, &pose, angles, 59, 5.0),
        }
    }

    fn config(snapshot: Option<PathBuf>) -> MapperConfig {
        MapperConfig {
            resolution_m: 0.2,
            width: 60,
            height: 60,
            origin_m: Point2::origin(),
            snapshot_path: snapshot,
            snapshot_period_s: 5.0,
        }
    }

    #[test]
    fn a_fused_scan_marks_the_wall_it_hit_and_frees_the_way_there() {
        let truth = world();
        let mut store = MapStore::open(&config(None), "tb3").expect("open");
        let newly = store.fuse(&scan(&truth, 0.0, 1)).expect("fuse");
        assert_eq!(newly, store.known());
        assert_eq!((store.seq, store.stamp_s), (1, 1.0));
        // Straight ahead: free from the robot's cell (30) to the wall at x = 45, which is occupied.
        for x in 30..45 {
            assert_eq!(store.grid.get(x, 30), Cell::Free, "x = {x}");
        }
        assert_eq!(store.grid.get(45, 30), Cell::Occupied);
        assert_eq!(
            store.grid.get(46, 30),
            Cell::Unknown,
            "nothing behind the wall"
        );
        // Every known cell agrees with the truth.
        for i in 0..truth.cells().len() {
            let c = store.grid.at(i);
            assert!(c == Cell::Unknown || c == truth.at(i), "cell {i}");
        }
        // The same scan again reveals nothing new.
        assert_eq!(store.fuse(&scan(&truth, 0.0, 2)).expect("fuse"), 0);
    }

    #[test]
    fn the_store_survives_a_restart_through_snapshot_and_journal() {
        let dir = std::env::temp_dir().join(format!("vantage-mapstore-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let cfg = config(Some(dir.join("snap.bin")));
        let truth = world();
        let mut a = MapStore::open(&cfg, "tb3").expect("open");
        a.fuse(&scan(&truth, 0.0, 1)).expect("fuse");
        a.snapshot("tb3").expect("snapshot");
        a.fuse(&scan(&truth, 2.0, 2)).expect("fuse");
        a.fuse(&scan(&truth, 4.0, 3)).expect("fuse");
        let before = a.grid.clone();
        let known = a.known();
        drop(a); // as if killed: the last two scans are only in the journal
        let b = MapStore::open(&cfg, "tb3").expect("reopen");
        assert_eq!(b.seq, 3);
        assert_eq!(b.known(), known);
        assert_eq!(
            b.grid, before,
            "every cell known before the restart is known after it"
        );
        // A journal whose last record was cut short (killed mid-write) loses only that record.
        let journal = journal_path(&dir.join("snap.bin"));
        let mut bytes = std::fs::read(&journal).expect("journal");
        bytes.truncate(bytes.len() - 3);
        std::fs::write(&journal, bytes).expect("write");
        let c = MapStore::open(&cfg, "tb3").expect("reopen truncated");
        assert_eq!(c.seq, 2);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
