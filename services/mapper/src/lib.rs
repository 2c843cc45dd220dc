//! The mapper: fuses scans into the occupancy grid and publishes the map after every fused scan
//! (`header.seq` = map version, `header.stamp` = sim time of the newest fused scan).
//!
//! Restart safety: every scan is appended to a journal (`<snapshot_path>.journal`) before the map that
//! contains it is published; every `snapshot_period_s` (wall) and on stop the map is written to
//! `snapshot_path` (write to a temporary file, then rename) and a new journal is started (the same
//! way). On start the snapshot is loaded and the journal replayed, so a restart within a run — even
//! after `kill -9` — loses no cell that any published map held, as long as the journal could be
//! written (a failed append is logged and cut back, the scan is then safe only from the next
//! snapshot on). A truncated last journal record (killed mid-write) is dropped.
//!
//! Both files begin with the run id ([`vantage_runtime::run`]) and are restored only into that run:
//! another run's state (or a file too large or not a Vantage file) is set aside as
//! `<file>.previous` and the mapper starts with an empty map. Under `vantage up --resume` the mapper
//! refuses to start unless its state is that run's.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use nalgebra::Point2;
use serde::Deserialize;
use vantage_bus::{Service, ServiceContext, ServiceError, ServicePorts, Settings};
use vantage_core::scan::{FusionRule, LogOddsModel, RangeLimits, RangeScan, ScanAngles, ScanFuser};
use vantage_core::{Cell, OccupancyGrid};
use vantage_msgs::{decode, encode, topics, LaserScan};

use vantage_runtime::convert::{grid_from_msg, grid_to_msg};
use vantage_runtime::map_stream::{scan_box, DeltaSender};
use vantage_runtime::run::{frame_header, framed, unframe, FrameError};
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
    fusion: String,
    hit_log_odds: f32,
    miss_log_odds: f32,
    min_log_odds: f32,
    max_log_odds: f32,
    /// Not set: up to each scan's `range_max` (TOML has no infinity the settings layers keep).
    #[serde(default)]
    no_return_clear_m: Option<f64>,
    zero_is_no_return: bool,
    full_map_every: u32,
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
    /// How scans become cells (`fusion = "exact" | "log_odds"` and the `*_log_odds` evidence).
    pub fusion: FusionRule,
    /// Whether a `0` range means "no return" (clears) rather than "invalid" (marks nothing).
    pub zero_is_no_return: bool,
    /// Radius of the robot's body (m, `[robot] profile`; the margin is a planning margin, not
    /// evidence): the unknown cells within it — or within the scan's `range_min`, if more — are free
    /// at every scan (the robot stands there; the lidar cannot see them). 0 for a point robot.
    pub footprint_radius_m: f64,
    /// A whole map (`map`, a keyframe) every this many fused scans, and after the others only the
    /// cells they changed (`map_delta`); 1 = a whole map after every scan
    /// ([`vantage_runtime::map_stream`]).
    pub full_map_every: u32,
}

/// `mapper.fusion` and its evidence keys: `"log_odds"` (a real lidar, the default) or `"exact"`
/// (the paper's rule, for the simulator's ranges that end on cell boundaries).
fn fusion_rule(r: &Raw) -> Result<FusionRule, RuntimeError> {
    match r.fusion.as_str() {
        "exact" => Ok(FusionRule::Exact),
        "log_odds" => {
            let model = LogOddsModel {
                hit: r.hit_log_odds,
                miss: r.miss_log_odds,
                min: r.min_log_odds,
                max: r.max_log_odds,
                no_return_clear_m: r.no_return_clear_m.unwrap_or(f64::INFINITY),
            };
            model.check().map_err(|(field, why)| {
                let key = match field {
                    "no_return_clear_m" => "mapper.no_return_clear_m".to_string(),
                    f => format!("mapper.{f}_log_odds"),
                };
                RuntimeError::config(&key, why)
            })?;
            Ok(FusionRule::LogOdds(model))
        }
        other => Err(RuntimeError::config(
            "mapper.fusion",
            format!("`{other}` is not a fusion rule (log_odds for a real lidar, exact for the simulator's ranges)"),
        )),
    }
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
        let (width, height) = (
            cells("mapper.width_m", r.width_m)?,
            cells("mapper.height_m", r.height_m)?,
        );
        if width * height > vantage_msgs::MAX_GRID_CELLS {
            return Err(RuntimeError::config(
                "mapper.width_m",
                format!(
                    "{width}×{height} cells is more than the {} a map may have (vantage_msgs::MAX_GRID_CELLS: every map must fit the codec and the snapshot); use a coarser resolution_m or a smaller area",
                    vantage_msgs::MAX_GRID_CELLS
                ),
            ));
        }
        let fusion = fusion_rule(&r)?;
        Ok(Self {
            fusion,
            zero_is_no_return: r.zero_is_no_return,
            footprint_radius_m: vantage_runtime::settings::robot_profile(s)?.radius_m,
            resolution_m: res,
            width,
            height,
            origin_m: Point2::new(r.origin_x_m, r.origin_y_m),
            snapshot_path: (!r.snapshot_path.is_empty()).then(|| PathBuf::from(r.snapshot_path)),
            snapshot_period_s: positive("mapper.snapshot_period_s", r.snapshot_period_s)?,
            full_map_every: match r.full_map_every {
                0 => {
                    return Err(RuntimeError::config(
                        "mapper.full_map_every",
                        "must be at least 1 (scans between whole maps; 1 = a whole map after every scan)",
                    ))
                }
                n => n,
            },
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

/// How far around the sensor the mapper marks unknown cells free at every scan: nothing for a
/// point robot; for a body, its radius (`body_m`) or the lidar's blind `range_min_m`,
/// whichever is more. The disc is centred on the sensor, which stands for the robot's centre (a
/// TurtleBot3's `base_scan` is 3–6 cm behind `base_link`, so the cleared disc sits that far back;
/// it never clears a known cell, so a wall it overlaps stays).
fn footprint_clearing_m(body_m: f64, range_min_m: f32) -> f64 {
    if body_m > 0.0 {
        body_m.max(f64::from(range_min_m))
    } else {
        0.0
    }
}

/// The map with its version and stamp, its fusion evidence, and its persistence.
pub struct MapStore {
    /// The grid.
    pub grid: OccupancyGrid,
    /// The fusion rule and its per-cell evidence (rebuilt from the grid on restore: each known
    /// cell then starts at its clamp, see [`ScanFuser::new`]).
    fuser: ScanFuser,
    zero_is_no_return: bool,
    footprint_radius_m: f64,
    /// Version (fused scans so far, across restarts).
    pub seq: u64,
    /// Sim time of the newest fused scan.
    pub stamp_s: f64,
    snapshot: Option<PathBuf>,
    journal: Option<Journal>,
    run_id: String,
}

/// The open scan journal: the run header, then `u32` little-endian length + codec bytes per scan.
struct Journal {
    file: std::fs::File,
    path: PathBuf,
    /// Bytes of whole records (header included): a failed append is cut back to this.
    len: u64,
}

impl Journal {
    /// A journal holding only run `run_id`'s header, replacing whatever was at `path` (written to a
    /// temporary file and renamed, so a failure leaves the old journal whole).
    fn start(path: &Path, run_id: &str) -> Result<Self, RuntimeError> {
        let header = frame_header(run_id);
        let tmp = with_suffix(path, ".tmp");
        std::fs::write(&tmp, &header).map_err(io_err(&tmp))?;
        std::fs::rename(&tmp, path).map_err(io_err(path))?;
        Self::reopen(path, header.len() as u64)
    }

    /// The journal at `path`, of which the first `len` bytes are whole records (a torn tail is cut).
    fn reopen(path: &Path, len: u64) -> Result<Self, RuntimeError> {
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(io_err(path))?;
        file.set_len(len).map_err(io_err(path))?;
        Ok(Self {
            file,
            path: path.to_path_buf(),
            len,
        })
    }

    /// Appends one record; on failure cuts the file back to its whole records, so a later record
    /// never follows half of one.
    fn append(&mut self, body: &[u8]) -> Result<(), RuntimeError> {
        let mut rec = (body.len() as u32).to_le_bytes().to_vec();
        rec.extend_from_slice(body);
        match self.file.write_all(&rec) {
            Ok(()) => {
                self.len += rec.len() as u64;
                Ok(())
            }
            Err(e) => {
                let _ = self.file.set_len(self.len);
                Err(io_err(&self.path)(e))
            }
        }
    }
}

/// Largest snapshot read back: the encoded largest grid ([`vantage_msgs::MAX_GRID_CELLS`] cells) fits.
const MAX_SNAPSHOT_BYTES: u64 = vantage_msgs::codec::MAX_BODY_BYTES as u64;

/// Largest scan journal replayed (journals are emptied at every snapshot; at 5 Hz of 4096-ray scans
/// this is hours of scans).
const MAX_JOURNAL_BYTES: u64 = 1 << 30;

/// `path` with `suffix` appended to its file name.
fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RuntimeError + '_ {
    move |source| RuntimeError::Io {
        path: path.display().to_string(),
        source,
    }
}

fn journal_path(snapshot: &Path) -> PathBuf {
    with_suffix(snapshot, ".journal")
}

/// The log-odds evidence saved with a snapshot: `<snapshot_path>.evidence`.
fn evidence_path(snapshot: &Path) -> PathBuf {
    with_suffix(snapshot, ".evidence")
}

/// The evidence file's body: the map version it belongs to (`u64` LE), then one `f32` LE a cell.
fn evidence_bytes(seq: u64, evidence: &[f32]) -> Vec<u8> {
    let mut out = Vec::with_capacity(8 + 4 * evidence.len());
    out.extend_from_slice(&seq.to_le_bytes());
    for l in evidence {
        out.extend_from_slice(&l.to_le_bytes());
    }
    out
}

/// Parses [`evidence_bytes`]: `(seq, evidence)`, or why not.
fn parse_evidence(body: &[u8]) -> Result<(u64, Vec<f32>), String> {
    let (seq, values) = body
        .split_first_chunk::<8>()
        .ok_or_else(|| format!("{} bytes, shorter than its header", body.len()))?;
    if values.len() % 4 != 0 {
        return Err(format!("{} value bytes, not whole f32s", values.len()));
    }
    let evidence = values
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Ok((u64::from_le_bytes(*seq), evidence))
}

/// Moves a state file that is not this run's to `<path>.previous` (replacing an older one), so a
/// new run never destroys what a crashed run left: `--resume` of that run can be done by moving it
/// back. Failing that, the file is left in place (it is overwritten later).
fn set_aside(path: &Path, why: &str) {
    let aside = with_suffix(path, ".previous");
    match std::fs::rename(path, &aside) {
        Ok(()) => {
            tracing::warn!(path = %path.display(), kept_as = %aside.display(), "{why}: starting from an empty map")
        }
        Err(e) => {
            tracing::warn!(path = %path.display(), error = %e, "{why}: starting from an empty map (the file could not be set aside)")
        }
    }
}

/// Reads `path` whole if it is at most `limit` bytes (`None` if larger: it is not ours, and reading
/// it could exhaust memory).
fn read_bounded(path: &Path, limit: u64) -> Result<Option<Vec<u8>>, RuntimeError> {
    let len = std::fs::metadata(path).map_err(io_err(path))?.len();
    if len > limit {
        return Ok(None);
    }
    std::fs::read(path).map(Some).map_err(io_err(path))
}

/// For `vantage up --resume`: the snapshot or the journal at `snapshot` must be run `run_id`'s,
/// else the run cannot continue (a clear refusal instead of a resumed run with an empty map).
pub fn check_resumable(snapshot: &Path, run_id: &str) -> Result<(), RuntimeError> {
    let journal = journal_path(snapshot);
    let found: Vec<String> = [snapshot, journal.as_path()]
        .iter()
        .filter_map(|p| vantage_runtime::run::run_of_file(p))
        .collect();
    if found.iter().any(|r| r == run_id) {
        return Ok(());
    }
    Err(RuntimeError::config(
        "mapper.snapshot_path",
        format!(
            "--resume: neither {} nor {} belongs to run {run_id} ({}); nothing to resume (start a new run without --resume)",
            snapshot.display(),
            journal.display(),
            if found.is_empty() {
                "no Vantage state there".to_string()
            } else {
                format!("found run {}", found.join(", "))
            }
        ),
    ))
}

impl MapStore {
    /// Opens the store of run `run_id` ([`vantage_runtime::run`]): loads the snapshot and replays
    /// the journal if they exist and belong to this run. State of another run, too large, or that
    /// does not decode is reported, set aside (`<file>.previous`) and left out — a fresh map, never
    /// an error; only I/O failures on the snapshot folder are errors.
    pub fn open(cfg: &MapperConfig, run_id: &str) -> Result<Self, RuntimeError> {
        let grid = cfg.empty_grid();
        let mut store = Self {
            fuser: ScanFuser::new(cfg.fusion, &grid),
            zero_is_no_return: cfg.zero_is_no_return,
            footprint_radius_m: cfg.footprint_radius_m,
            grid,
            seq: 0,
            stamp_s: 0.0,
            snapshot: cfg.snapshot_path.clone(),
            journal: None,
            run_id: run_id.to_string(),
        };
        let Some(snap) = cfg.snapshot_path.clone() else {
            return Ok(store);
        };
        if let Some(dir) = snap.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        }
        if snap.exists() {
            store.restore_snapshot(cfg, &snap)?;
        }
        let jpath = journal_path(&snap);
        let good = match jpath.exists() {
            true => store.replay_journal(&jpath)?,
            false => None,
        };
        store.journal = Some(match good {
            Some(len) => Journal::reopen(&jpath, len)?,
            None => Journal::start(&jpath, run_id)?,
        });
        Ok(store)
    }

    /// The fuser for a restored grid `g` of version `seq`: the evidence saved with the snapshot
    /// when it is this run's, of the same version and fits the grid; else each known cell at its
    /// clamp ([`ScanFuser::new`]), with a note why.
    fn restore_evidence(&self, snap: &Path, g: &OccupancyGrid, seq: u64) -> ScanFuser {
        let rule = self.fuser.rule();
        if matches!(rule, FusionRule::Exact) {
            return ScanFuser::new(rule, g);
        }
        let epath = evidence_path(snap);
        let limit = 4096 + 8 + 4 * g.cells().len() as u64;
        let resumed = match read_bounded(&epath, limit) {
            Err(e) => Err(e.to_string()),
            Ok(None) => Err("larger than the map's evidence can be".into()),
            Ok(Some(bytes)) => unframe(&bytes, &self.run_id)
                .map_err(|e| e.to_string())
                .and_then(parse_evidence)
                .and_then(|(at, ev)| match at == seq {
                    true => ScanFuser::resume(rule, g, ev),
                    false => Err(format!("of map version {at}, the snapshot is {seq}")),
                }),
        };
        match resumed {
            Ok(f) => {
                tracing::info!(path = %epath.display(), "resumed the fusion evidence of this run");
                f
            }
            Err(why) => {
                tracing::warn!(path = %epath.display(), why, "fusion evidence not resumed: each known cell starts at its clamp");
                ScanFuser::new(rule, g)
            }
        }
    }

    /// Loads the snapshot at `snap` if it is this run's and has `[mapper]`'s geometry.
    fn restore_snapshot(&mut self, cfg: &MapperConfig, snap: &Path) -> Result<(), RuntimeError> {
        let Some(bytes) = read_bounded(snap, MAX_SNAPSHOT_BYTES)? else {
            set_aside(snap, "snapshot larger than any map the codec carries");
            return Ok(());
        };
        let body = match unframe(&bytes, &self.run_id) {
            Ok(body) => body,
            Err(FrameError::OtherRun { found, .. }) => {
                set_aside(
                    snap,
                    &format!("the snapshot belongs to another run ({found}; vantage up --resume continues that run)"),
                );
                return Ok(());
            }
            Err(e) => {
                set_aside(snap, &format!("snapshot unreadable ({e})"));
                return Ok(());
            }
        };
        match decode::<vantage_msgs::OccupancyGrid>(body)
            .map_err(|e| RuntimeError::BadMessage(e.to_string()))
            .and_then(|m| grid_from_msg(&m).map(|g| (m, g)))
        {
            Ok((m, g))
                if g.size_x() == cfg.width
                    && g.size_y() == cfg.height
                    && (g.resolution_m() - cfg.resolution_m).abs() < 1e-9 =>
            {
                self.fuser = self.restore_evidence(snap, &g, m.header.seq);
                self.grid = g;
                self.seq = m.header.seq;
                self.stamp_s = m.header.stamp.time_s;
                tracing::info!(path = %snap.display(), seq = self.seq, known = self.known(), "restored the map snapshot of this run");
            }
            Ok(_) => set_aside(snap, "snapshot has another geometry than [mapper]"),
            Err(e) => set_aside(snap, &format!("snapshot unreadable ({e})")),
        }
        Ok(())
    }

    /// Replays this run's scan journal at `jpath`; returns the length of its whole records (header
    /// included), or `None` if the journal is not this run's (it is then set aside and a new one
    /// started). A record that does not decode is skipped; a torn last record ends the replay.
    fn replay_journal(&mut self, jpath: &Path) -> Result<Option<u64>, RuntimeError> {
        let Some(bytes) = read_bounded(jpath, MAX_JOURNAL_BYTES)? else {
            set_aside(jpath, "scan journal larger than 1 GiB");
            return Ok(None);
        };
        let records = match unframe(&bytes, &self.run_id) {
            Ok(r) => r,
            Err(e) => {
                if !bytes.is_empty() {
                    set_aside(jpath, &format!("scan journal not replayed ({e})"));
                }
                return Ok(None);
            }
        };
        let header_len = bytes.len() - records.len();
        let (mut replayed, mut skipped, mut at) = (0usize, 0usize, 0usize);
        while let Some(len) = records.get(at..at + 4) {
            let len = u32::from_le_bytes([len[0], len[1], len[2], len[3]]) as usize;
            let Some(body) = records.get(at + 4..).and_then(|r| r.get(..len)) else {
                tracing::warn!(path = %jpath.display(), "journal ends in a truncated record: dropped");
                break;
            };
            match decode::<LaserScan>(body) {
                Ok(s) => {
                    self.apply(&s);
                    replayed += 1;
                }
                Err(e) => {
                    skipped += 1;
                    tracing::warn!(path = %jpath.display(), error = %e, "journal record that does not decode: skipped");
                }
            }
            at += 4 + len;
        }
        tracing::info!(path = %jpath.display(), replayed, skipped, seq = self.seq, known = self.known(), "replayed the scan journal of this run");
        Ok(Some((header_len + at) as u64))
    }

    fn apply(&mut self, s: &LaserScan) -> usize {
        let scan = RangeScan {
            map_from_sensor: s.map_from_sensor,
            angles: ScanAngles {
                angle_min_rad: s.angle_min_rad,
                angle_increment_rad: s.angle_increment_rad,
            },
            limits: RangeLimits {
                range_min_m: f64::from(s.range_min_m),
                range_max_m: f64::from(s.range_max_m),
                zero_is_no_return: self.zero_is_no_return,
            },
            ranges_m: &s.ranges_m,
        };
        let n = self.fuser.fuse(&mut self.grid, &scan).newly_known
            + self.fuser.clear_footprint(
                &mut self.grid,
                Point2::from(s.map_from_sensor.translation.vector),
                footprint_clearing_m(self.footprint_radius_m, s.range_min_m),
            );
        self.seq += 1;
        let t = s.header.stamp.time_s;
        if t + 1.0 < self.stamp_s {
            // A resumed run's bridge starts its clock again: stamps follow the new timeline.
            tracing::info!(
                from_s = self.stamp_s,
                to_s = t,
                "scan time went back: map stamps follow the new clock"
            );
            self.stamp_s = t;
        } else {
            self.stamp_s = self.stamp_s.max(t);
        }
        n
    }

    /// How far from its sensor scan `s` can change cells (m): its beams end within `range_max`,
    /// and the footprint's clearing is a disc around the sensor.
    pub fn reach_m(&self, s: &LaserScan) -> f64 {
        f64::from(s.range_max_m).max(footprint_clearing_m(self.footprint_radius_m, s.range_min_m))
    }

    /// Journals and fuses one scan; returns the newly known cells. The scan is fused even when
    /// the journal cannot be written (the error says so: that scan is safe only from the next
    /// snapshot on, which also starts a new journal).
    pub fn fuse(&mut self, s: &LaserScan) -> Result<usize, RuntimeError> {
        let journaled = match self.journal.as_mut() {
            Some(j) => j.append(&encode(s)),
            None => Ok(()),
        };
        let n = self.apply(s);
        journaled.map(|()| n)
    }

    /// Known (not unknown) cells.
    pub fn known(&self) -> usize {
        self.grid
            .cells()
            .iter()
            .filter(|c| **c != Cell::Unknown)
            .count()
    }

    /// Writes the snapshot (a temporary file renamed into place), then starts a new journal (the
    /// same way); if either fails, the old snapshot and the old journal stay whole.
    pub fn snapshot(&mut self, robot_id: &str) -> Result<(), RuntimeError> {
        let Some(snap) = self.snapshot.clone() else {
            return Ok(());
        };
        if !self.fuser.evidence().is_empty() {
            // Before the map: a crash between the two renames leaves evidence of a newer map
            // than the snapshot, which the restore refuses (its seq differs).
            let epath = evidence_path(&snap);
            let tmp = with_suffix(&epath, ".tmp");
            let bytes = framed(
                &self.run_id,
                &evidence_bytes(self.seq, self.fuser.evidence()),
            );
            std::fs::write(&tmp, bytes).map_err(io_err(&tmp))?;
            std::fs::rename(&tmp, &epath).map_err(io_err(&epath))?;
        }
        let tmp = with_suffix(&snap, ".tmp");
        let msg = grid_to_msg(&self.grid, robot_id, self.seq, self.stamp_s);
        std::fs::write(&tmp, framed(&self.run_id, &encode(&msg))).map_err(io_err(&tmp))?;
        std::fs::rename(&tmp, &snap).map_err(io_err(&snap))?;
        if self.journal.is_some() {
            self.journal = Some(Journal::start(&journal_path(&snap), &self.run_id)?);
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
    /// Under `vantage up --resume`, also checks that the persisted state is the resumed run's.
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        let cfg = MapperConfig::from_settings(s)?;
        if let (true, Some(snap)) = (vantage_runtime::run::resuming(), &cfg.snapshot_path) {
            check_resumable(snap, &vantage_runtime::run::current_run_id())?;
        }
        Ok(Self::new(cfg))
    }
}

/// How long after a follower of `map` joins ([`vantage_bus::Bus::declare_follower`]) the mapper
/// sends it the whole map: one keyframe for a burst of joins (every service of a host starting,
/// a laptop coming back after a partition), instead of one each.
pub const JOIN_KEYFRAME_DELAY: Duration = Duration::from_millis(100);

/// The least time between two keyframes sent for joins: however often followers come and go (a
/// flapping link, a peer declaring tokens in a loop), joins add at most one whole map a second to
/// the link.
pub const JOIN_KEYFRAME_MIN_GAP: Duration = Duration::from_secs(1);

/// When the keyframe for a follower that joined at `now` goes out: [`JOIN_KEYFRAME_DELAY`] later,
/// and no sooner than [`JOIN_KEYFRAME_MIN_GAP`] after the last one sent for a join.
fn join_keyframe_time(
    now: tokio::time::Instant,
    last: Option<tokio::time::Instant>,
) -> tokio::time::Instant {
    let soonest = now + JOIN_KEYFRAME_DELAY;
    last.map_or(soonest, |l| soonest.max(l + JOIN_KEYFRAME_MIN_GAP))
}

/// Waits until `at`, or forever when it is `None` (a `select!` branch that is off).
async fn sleep_until_some(at: Option<tokio::time::Instant>) {
    match at {
        Some(at) => tokio::time::sleep_until(at).await,
        None => std::future::pending().await,
    }
}

/// The next change of `watch`'s followers; never, without a watch.
async fn next_follower_change(
    watch: &mut Option<vantage_bus::AliveWatch>,
) -> Option<vantage_bus::AliveChange> {
    match watch {
        Some(w) => w.recv().await,
        None => std::future::pending().await,
    }
}

/// Publishes what scan `s` changed in `store`'s map: its delta, and the whole map when one is due
/// ([`DeltaSender::after_scan`] holds the rule). Returns whether the whole map went out.
fn publish_scan_update(
    sender: &mut DeltaSender,
    store: &MapStore,
    s: &LaserScan,
    full_map_every: u32,
    map_pub: &vantage_bus::Publisher<vantage_msgs::OccupancyGrid>,
    delta_pub: &vantage_bus::Publisher<vantage_msgs::OccupancyGridDelta>,
) -> bool {
    let changed = scan_box(
        &store.grid,
        Point2::from(s.map_from_sensor.translation.vector),
        store.reach_m(s),
    );
    let missed_before = sender.missed_cells();
    let out = sender.after_scan(
        &store.grid,
        changed,
        store.seq,
        store.stamp_s,
        full_map_every,
    );
    if let Some(d) = &out.delta {
        delta_pub.publish_or_count(d);
    }
    if out.keyframe {
        map_pub.publish_or_count(sender.keyframe());
    }
    if sender.missed_cells() > missed_before {
        tracing::error!(
            missed = sender.missed_cells() - missed_before,
            seq = store.seq,
            "cells changed outside the scan's box (a bug): followers had them wrong until this keyframe"
        );
    }
    out.keyframe
}

impl Service for Mapper {
    fn name(&self) -> &str {
        "mapper"
    }

    fn ports(&self) -> ServicePorts {
        ServicePorts {
            subscribes: vec![topics::SCAN.name()],
            publishes: vec![topics::MAP.name(), topics::MAP_DELTA.name()],
            waits_for: vec![match &self.cfg.snapshot_path {
                Some(p) => format!("scans (snapshot {})", p.display()),
                None => "scans (no snapshot: a restart starts empty)".into(),
            }],
        }
    }

    async fn run(self, ctx: ServiceContext) -> Result<(), ServiceError> {
        let bus = &ctx.bus;
        let robot = bus.robot_id().to_string();
        let run_id = vantage_runtime::run::current_run_id();
        let mut store = MapStore::open(&self.cfg, &run_id)?;
        let map_pub = bus.publisher(topics::MAP).await?;
        let delta_pub = bus.publisher(topics::MAP_DELTA).await?;
        let mut sender = DeltaSender::new(&store.grid, &robot, store.seq, store.stamp_s);
        let mut scans = bus.subscriber(topics::SCAN).await?;
        let (mut followers, mut watching_followers) = match bus.watch_followers(topics::MAP).await {
            Ok(w) => (Some(w), true),
            Err(error) => {
                tracing::warn!(%error, "not watching map followers: one that joins waits for the next periodic keyframe");
                (None, false)
            }
        };
        // When a follower that joined gets the whole map (`JOIN_KEYFRAME_DELAY` after the first
        // of a burst of joins).
        let mut join_keyframe_at: Option<tokio::time::Instant> = None;
        let mut last_join_keyframe: Option<tokio::time::Instant> = None;
        let period = Duration::from_secs_f64(self.cfg.snapshot_period_s);
        let mut last_snapshot = Instant::now();
        let mut tick = tokio::time::interval(period);
        let mut journal_errors: u64 = 0;
        if store.seq > 0 {
            // A restored map goes out at once: subscribers need not wait for a scan. The first
            // scan sends the whole map again, stamped later: a follower that holds a newer map of
            // the old process (this snapshot missed its last scans) takes that one at once.
            map_pub.publish_or_count(sender.keyframe());
        }
        loop {
            tokio::select! {
                s = scans.recv() => {
                    let Some(s) = s else { break };
                    if !(s.range_max_m.is_finite() && s.ranges_m.len() <= 4096) {
                        tracing::warn!(seq = s.header.seq, "scan with an infinite range_max or too many rays dropped");
                        continue;
                    }
                    if let Err(e) = store.fuse(&s) {
                        journal_errors += 1;
                        if journal_errors.is_power_of_two() {
                            tracing::error!(error = %e, failed = journal_errors, "scan fused but not journaled: a crash before the next snapshot would lose it");
                        }
                    }
                    if publish_scan_update(&mut sender, &store, &s, self.cfg.full_map_every, &map_pub, &delta_pub) {
                        // Whoever joined before this keyframe has the whole map now.
                        join_keyframe_at = None;
                    }
                }
                c = next_follower_change(&mut followers), if watching_followers => match c {
                    Some(c) if c.alive => {
                        join_keyframe_at.get_or_insert_with(|| join_keyframe_time(tokio::time::Instant::now(), last_join_keyframe));
                    }
                    Some(_) => {}
                    None => watching_followers = false,
                },
                _ = sleep_until_some(join_keyframe_at) => {
                    join_keyframe_at = None;
                    // Nothing to send before the first version (no scan, no snapshot): the first
                    // scan's keyframe goes to everyone.
                    if store.seq > 0 {
                        map_pub.publish_or_count(sender.keyframe());
                        last_join_keyframe = Some(tokio::time::Instant::now());
                        tracing::debug!(seq = store.seq, "whole map sent to a follower that joined");
                    }
                }
                _ = tick.tick() => {
                    if last_snapshot.elapsed() >= period {
                        if let Err(e) = store.snapshot(&robot) {
                            tracing::error!(error = %e, "map snapshot not written: the journal keeps every scan since the last one");
                        }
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

    #[test]
    fn keyframes_for_joins_wait_a_burst_out_and_come_at_most_once_a_second() {
        let t0 = tokio::time::Instant::from_std(std::time::Instant::now());
        assert_eq!(join_keyframe_time(t0, None), t0 + JOIN_KEYFRAME_DELAY);
        // Long after the last one: the usual delay.
        let now = t0 + Duration::from_secs(10);
        assert_eq!(join_keyframe_time(now, Some(t0)), now + JOIN_KEYFRAME_DELAY);
        // Just after one: not before a second has passed since it.
        let now = t0 + Duration::from_millis(300);
        assert_eq!(
            join_keyframe_time(now, Some(t0)),
            t0 + JOIN_KEYFRAME_MIN_GAP
        );
    }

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
            fusion: FusionRule::Exact,
            zero_is_no_return: false,
            footprint_radius_m: 0.0,
            full_map_every: 10,
        }
    }

    /// A 360° scan of `truth` from `pose` with a 2 m range, with noise on every range and NaN,
    /// +inf and 0 beams among them.
    fn noisy_scan(truth: &OccupancyGrid, pose: Isometry2<f64>, seq: u64) -> LaserScan {
        let n = 180;
        let angles = ScanAngles::spread(std::f64::consts::TAU, n);
        let mut ranges = laser_ranges(truth, &pose, angles, n, 2.0);
        for (i, r) in ranges.iter_mut().enumerate() {
            *r = match i % 11 {
                0 => f32::NAN,
                1 => f32::INFINITY,
                2 => 0.0,
                _ => *r + ((i as u64 * 7919 + seq * 104_729) % 61) as f32 / 1000.0 - 0.03,
            };
        }
        LaserScan {
            header: Header::new("tb3", seq, Stamp::sim(seq as f64 * 0.2), frames::SENSOR),
            map_from_sensor: pose,
            angle_min_rad: angles.angle_min_rad,
            angle_max_rad: angles.angle_min_rad + angles.angle_increment_rad * (n - 1) as f64,
            angle_increment_rad: angles.angle_increment_rad,
            time_increment_s: 0.0,
            scan_time_s: 0.2,
            range_min_m: 0.12,
            range_max_m: 2.0,
            ranges_m: ranges,
        }
    }

    #[test]
    fn the_deltas_the_mapper_sends_rebuild_each_map_it_fused() {
        let truth = world();
        for (fusion, radius) in [
            (FusionRule::Exact, 0.0),
            (FusionRule::LogOdds(LogOddsModel::default()), 0.3),
        ] {
            let cfg = MapperConfig {
                fusion,
                footprint_radius_m: radius,
                ..config(None)
            };
            let mut store = MapStore::open(&cfg, "tb3").expect("open");
            let mut sender = DeltaSender::new(&store.grid, "tb3", 0, 0.0);
            let mut follower = vantage_runtime::map_stream::MapFollower::default();
            assert!(follower.keyframe(sender.keyframe().clone()));
            let mut sent_cells = 0;
            for k in 1..=60u64 {
                let pose = Isometry2::new(
                    nalgebra::Vector2::new(
                        1.5 + (k * 37 % 65) as f64 * 0.1,
                        1.5 + (k * 53 % 85) as f64 * 0.1,
                    ),
                    k as f64 * 0.7,
                );
                let s = noisy_scan(&truth, pose, k);
                store.fuse(&s).expect("fuse");
                let changed = scan_box(
                    &store.grid,
                    Point2::from(pose.translation.vector),
                    store.reach_m(&s),
                );
                // The box is the scan's reach, not the map: 2 m = 10 cells, + 2, each way (27 at most).
                assert!(changed.w <= 27 && changed.h <= 27, "{changed:?}");
                let d = sender
                    .delta(&store.grid, changed, store.seq, store.stamp_s)
                    .expect("same grid");
                sent_cells += d.cells.len();
                assert!(follower.delta(d), "scan {k}");
                let m = follower.map().expect("map");
                assert_eq!(m.header.seq, store.seq);
                assert_eq!(
                    m.data,
                    store.grid.occupancy_row_major(),
                    "{fusion:?}: the map rebuilt from deltas differs from the mapper's after scan {k}"
                );
            }
            // Deltas carry a scan's changes, a small part of the 3600 cells a whole map is.
            assert!(
                sent_cells > 300 && sent_cells < 60 * 3600 / 4,
                "{fusion:?}: {sent_cells} cells sent"
            );
        }
    }

    #[test]
    fn the_cells_under_a_robot_with_a_body_are_free_even_behind_its_sensor() {
        let truth = world();
        for (radius, behind) in [(0.0, Cell::Unknown), (0.5, Cell::Free)] {
            let mut store = MapStore::open(
                &MapperConfig {
                    footprint_radius_m: radius,
                    ..config(None)
                },
                "tb3",
            )
            .expect("open");
            store.fuse(&scan(&truth, 0.0, 1)).expect("fuse");
            // The 90° scan looks along +x from the corner (29.5, 29.5): a cell 0.2 m behind it and
            // one 0.4 m to its right, both under a 0.5 m disc, both out of the scan's sight.
            assert_eq!(store.grid.get(28, 30), behind, "radius {radius}");
            assert_eq!(store.grid.get(29, 27), behind, "radius {radius}");
            assert_eq!(store.grid.get(26, 30), Cell::Unknown, "outside the disc");
        }
        assert_eq!(footprint_clearing_m(0.125, 0.12), 0.125);
        assert!((footprint_clearing_m(0.1, 0.12) - 0.12).abs() < 1e-6);
        assert_eq!(footprint_clearing_m(0.0, 0.12), 0.0);
    }

    #[test]
    fn a_fused_scan_marks_the_wall_it_hit_and_frees_the_way_there() {
        let truth = world();
        for fusion in [
            FusionRule::Exact,
            FusionRule::LogOdds(LogOddsModel::default()),
        ] {
            let mut store = MapStore::open(
                &MapperConfig {
                    fusion,
                    ..config(None)
                },
                "tb3",
            )
            .expect("open");
            let newly = store.fuse(&scan(&truth, 0.0, 1)).expect("fuse");
            assert_eq!(newly, store.known(), "{fusion:?}");
            assert_eq!((store.seq, store.stamp_s), (1, 1.0));
            // Straight ahead: free from the robot's cell (30) to the wall at x = 45, which is occupied.
            for x in 30..45 {
                assert_eq!(store.grid.get(x, 30), Cell::Free, "x = {x}, {fusion:?}");
            }
            assert_eq!(store.grid.get(45, 30), Cell::Occupied, "{fusion:?}");
            assert_eq!(
                store.grid.get(46, 30),
                Cell::Unknown,
                "nothing behind the wall ({fusion:?})"
            );
            // Every known cell agrees with the truth.
            for i in 0..truth.cells().len() {
                let c = store.grid.at(i);
                assert!(
                    c == Cell::Unknown || c == truth.at(i),
                    "cell {i}, {fusion:?}"
                );
            }
            // The same scan again reveals nothing new.
            assert_eq!(store.fuse(&scan(&truth, 0.0, 2)).expect("fuse"), 0);
        }
    }

    #[test]
    fn a_scan_with_nan_zero_and_infinite_ranges_is_fused_not_dropped() {
        let truth = world();
        let mut store = MapStore::open(
            &MapperConfig {
                fusion: FusionRule::LogOdds(LogOddsModel::default()),
                ..config(None)
            },
            "tb3",
        )
        .expect("open");
        let mut s = scan(&truth, 0.0, 1);
        s.range_min_m = 0.12;
        // The middle ray (straight ahead, the wall 3 m away) keeps its return; the others read
        // what a real lidar sends when it sees nothing usable.
        for (i, r) in s.ranges_m.iter_mut().enumerate() {
            if i != 29 {
                *r = [f32::NAN, 0.0, f32::INFINITY, 0.05][i % 4];
            }
        }
        store.fuse(&s).expect("fuse");
        assert_eq!(store.grid.get(45, 30), Cell::Occupied);
        assert_eq!(store.grid.get(30, 30), Cell::Free, "the robot's own cell");
        let occupied = store
            .grid
            .cells()
            .iter()
            .filter(|c| **c == Cell::Occupied)
            .count();
        assert_eq!(occupied, 1, "only the one return marks a wall");
    }

    #[test]
    fn the_store_survives_a_restart_through_snapshot_and_journal() {
        for (name, fusion) in [
            ("exact", FusionRule::Exact),
            ("log-odds", FusionRule::LogOdds(LogOddsModel::default())),
        ] {
            survives_a_restart(name, fusion);
        }
    }

    fn survives_a_restart(name: &str, fusion: FusionRule) {
        let dir =
            std::env::temp_dir().join(format!("vantage-mapstore-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let cfg = MapperConfig {
            fusion,
            ..config(Some(dir.join("snap.bin")))
        };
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
        let mut c = MapStore::open(&cfg, "tb3").expect("reopen truncated");
        assert_eq!(c.seq, 2);
        // The torn record was cut off: a scan journaled after it replays too.
        c.fuse(&scan(&truth, 1.0, 4)).expect("fuse");
        drop(c);
        let d = MapStore::open(&cfg, "tb3").expect("reopen after the torn record");
        assert_eq!(d.seq, 3, "the scan after a torn record was lost");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_restart_resumes_the_evidence_so_a_cell_changed_after_the_snapshot_stays_changed() {
        let dir = std::env::temp_dir().join(format!("vantage-mapstore-ev-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let cfg = MapperConfig {
            fusion: FusionRule::LogOdds(LogOddsModel::default()),
            ..config(Some(dir.join("snap.bin")))
        };
        let truth = world();
        let mut a = MapStore::open(&cfg, "tb3").expect("open");
        a.fuse(&scan(&truth, 0.0, 1)).expect("fuse");
        // Cell (35, 30) lies on the middle ray's way to the wall: seen free once (−0.4).
        assert_eq!(a.grid.get(35, 30), Cell::Free);
        a.snapshot("tb3").expect("snapshot");
        // After the snapshot a return 1.05 m ahead (an obstacle that appeared) flips it: +0.45.
        let mut s = scan(&truth, 0.0, 2);
        s.ranges_m[29] = 1.05;
        a.fuse(&s).expect("fuse");
        assert_eq!(a.grid.get(35, 30), Cell::Occupied);
        let before = a.grid.clone();
        drop(a); // killed: the flip is only in the journal
        let b = MapStore::open(&cfg, "tb3").expect("reopen");
        assert_eq!(
            b.grid, before,
            "the restart changed cells (the evidence was not resumed)"
        );
        // Without its evidence file the restart starts each cell at its clamp: the replayed hit
        // no longer flips the cell (−2.0 + 0.85), which is what the evidence file is for.
        drop(b);
        std::fs::remove_file(evidence_path(&dir.join("snap.bin"))).expect("evidence file");
        let c = MapStore::open(&cfg, "tb3").expect("reopen without evidence");
        assert_eq!(c.grid.get(35, 30), Cell::Free);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_default_settings_fuse_by_log_odds_clearing_up_to_range_max() {
        let s = vantage_runtime::settings::from_toml("").expect("defaults");
        let cfg = MapperConfig::from_settings(&s).expect("default [mapper]");
        assert_eq!(cfg.fusion, FusionRule::LogOdds(LogOddsModel::default()));
        assert!(!cfg.zero_is_no_return);
        let FusionRule::LogOdds(m) = cfg.fusion else {
            unreachable!()
        };
        assert_eq!(m.no_return_clear_m, f64::INFINITY);
        // zero_is_no_return reaches the fusion: a 0 range clears the way (5 m here) instead of
        // marking nothing.
        let truth = world();
        for zero_clears in [false, true] {
            let mut store = MapStore::open(
                &MapperConfig {
                    zero_is_no_return: zero_clears,
                    snapshot_path: None,
                    ..cfg.clone()
                },
                "tb3",
            )
            .expect("open");
            let mut s = scan(&truth, 0.0, 1);
            s.ranges_m.iter_mut().for_each(|r| *r = 0.0);
            store.fuse(&s).expect("fuse");
            assert_eq!(
                store.known() > 100,
                zero_clears,
                "zero_is_no_return = {zero_clears}: {} known",
                store.known()
            );
        }
    }

    #[test]
    fn another_run_never_inherits_the_map_and_its_own_restart_does() {
        let dir = std::env::temp_dir().join(format!("vantage-mapstore-run-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let cfg = config(Some(dir.join("snap.bin")));
        let truth = world();
        let mut a = MapStore::open(&cfg, "run-1").expect("open");
        a.fuse(&scan(&truth, 0.0, 1)).expect("fuse");
        a.snapshot("tb3").expect("snapshot");
        a.fuse(&scan(&truth, 3.0, 2)).expect("fuse");
        let known = a.known();
        drop(a);
        // A new run: neither the snapshot nor the journal of run-1 is restored.
        let mut b = MapStore::open(&cfg, "run-2").expect("open run 2");
        assert_eq!((b.seq, b.known()), (0, 0));
        // Run 2 journals its own scans (the foreign journal was set aside, not appended to).
        b.fuse(&scan(&truth, 1.0, 1)).expect("fuse");
        drop(b);
        let b2 = MapStore::open(&cfg, "run-2").expect("restart run 2");
        assert_eq!(b2.seq, 1, "run 2's own journal was not replayed");
        drop(b2);
        // Run 2 set run 1's files aside instead of destroying them: put back, they resume run 1.
        let snap = dir.join("snap.bin");
        assert_eq!(
            vantage_runtime::run::run_of_file(&with_suffix(&snap, ".previous")).as_deref(),
            Some("run-1")
        );
        check_resumable(&snap, "run-2").expect("run 2's journal is there");
        let e = check_resumable(&snap, "run-1").unwrap_err().to_string();
        assert!(
            e.contains("mapper.snapshot_path") && e.contains("--resume") && e.contains("run-2"),
            "{e}"
        );
        std::fs::rename(with_suffix(&snap, ".previous"), &snap).expect("put back");
        std::fs::rename(
            with_suffix(&journal_path(&snap), ".previous"),
            journal_path(&snap),
        )
        .expect("put back");
        check_resumable(&snap, "run-1").expect("run 1's state is back");
        let c = MapStore::open(&cfg, "run-1").expect("resume run 1");
        assert_eq!(c.seq, 2, "run 1's snapshot and journal, not run 2's scan");
        assert_eq!(c.known(), known);
        drop(c);
        // Garbage in place of the snapshot and the journal: a fresh map, not an error.
        std::fs::write(dir.join("snap.bin"), b"not a snapshot").expect("write");
        std::fs::write(journal_path(&dir.join("snap.bin")), [0xff; 64]).expect("write");
        let g = MapStore::open(&cfg, "run-3").expect("garbage is not an error");
        assert_eq!((g.seq, g.known()), (0, 0));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
