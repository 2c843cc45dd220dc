//! A planar range scan: the rays of a laser on the ground truth (what a robot's scanner reports) and
//! the inverse model that fuses a scan back into an occupancy grid (what a mapper does).
//!
//! Both walk every cell a ray passes through with the exact traversal ([`traverse_cells`], the
//! `default` preset's sensor model). A ray's range is the distance along it to where it *enters* the
//! first occupied cell (a laser's range), or `+inf` for no return within range.
//!
//! Every range is first classified ([`classify_range`], REP 117's conventions): a hit within
//! `[range_min, range_max]`, no return (`+inf` or beyond `range_max`: clears free space, marks
//! nothing), or invalid (NaN, `-inf`, too close, and `0` unless the scanner is said to mean "no
//! return" by it: ignored). Two rules then fuse it ([`FusionRule`]):
//!
//! - **exact** ([`fuse_scan`]) — the paper's simulator rule: the cells before the return become free
//!   and the cell *entered* at the return occupied. Only ranges that end on a cell boundary (the
//!   simulator's) mark anything occupied, so a fused simulated scan reproduces what
//!   [`crate::sensor::Sensor::measure`] copies from the truth.
//! - **log-odds** ([`ScanFuser`] with [`LogOddsModel`]) — what robot mappers do with real ranges that
//!   end anywhere in a cell: the cell holding the end point is a hit, the cells before it misses,
//!   each cell updated at most once per scan (a hit wins over a miss), log-odds evidence summed and
//!   clamped, so one noisy return does not flip a cell that many scans agreed on.
//!
//! Poses here are metric (`map_from_sensor`, metres and radians in the map frame); ranges are metres.

use crate::grid::{Cell, OccupancyGrid};
use crate::sensor::traverse_cells;
use nalgebra::{Isometry2, Point2};

/// Slack (voxels) when matching a transmitted `f32` range to a cell boundary.
const RANGE_EPS_VOX: f64 = 1e-3;

/// The angles of a scan's rays: ray `i` points at `angle_min_rad + i · angle_increment_rad` in the
/// sensor frame (radians, counter-clockwise from the sensor's x axis).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScanAngles {
    /// Angle of ray 0 (rad, sensor frame).
    pub angle_min_rad: f64,
    /// Angle between consecutive rays (rad).
    pub angle_increment_rad: f64,
}

impl ScanAngles {
    /// `n ≥ 2` rays spread evenly over `fov_rad` around the sensor's x axis, ray 0 at `−fov/2`; a full
    /// 360° ring does not repeat its first ray (ray 0 at −π).
    pub fn spread(fov_rad: f64, n: usize) -> Self {
        let n = n.max(2);
        if fov_rad >= std::f64::consts::TAU - 1e-9 {
            Self {
                angle_min_rad: -std::f64::consts::PI,
                angle_increment_rad: std::f64::consts::TAU / n as f64,
            }
        } else {
            Self {
                angle_min_rad: -fov_rad / 2.0,
                angle_increment_rad: fov_rad / (n - 1) as f64,
            }
        }
    }
}

/// Distance (voxels) along the ray from `(ox, oy)` in direction `(dx, dy)` at which it enters cell
/// `(cx, cy)` (0 for the cell holding the origin).
fn entry_t(cx: usize, cy: usize, ox: f64, oy: f64, dx: f64, dy: f64) -> f64 {
    let axis = |c: f64, o: f64, d: f64| {
        if d == 0.0 {
            if o >= c - 0.5 && o < c + 0.5 {
                f64::NEG_INFINITY
            } else {
                f64::INFINITY
            }
        } else {
            ((c - 0.5 - o) / d).min((c + 0.5 - o) / d)
        }
    };
    axis(cx as f64, ox, dx)
        .max(axis(cy as f64, oy, dy))
        .max(0.0)
}

/// The rays of a scan on one grid: origin (grid coordinates), heading and angles.
struct Rays {
    ox: f64,
    oy: f64,
    yaw: f64,
    angles: ScanAngles,
}

impl Rays {
    fn new(grid: &OccupancyGrid, map_from_sensor: &Isometry2<f64>, angles: ScanAngles) -> Self {
        let t = map_from_sensor.translation.vector;
        let o = grid.grid_from_map(Point2::new(t.x, t.y));
        Self {
            ox: o.x,
            oy: o.y,
            yaw: map_from_sensor.rotation.angle(),
            angles,
        }
    }

    /// Unit direction (map axes) of ray `i`.
    fn dir(&self, i: usize) -> (f64, f64) {
        let phi = self.yaw + self.angles.angle_min_rad + i as f64 * self.angles.angle_increment_rad;
        let (s, c) = phi.sin_cos();
        (c, s)
    }
}

/// Ranges (metres; `+inf` = no return) of `n` rays at `angles` from `map_from_sensor`, cast on
/// `truth` up to `range_m`.
pub fn laser_ranges(
    truth: &OccupancyGrid,
    map_from_sensor: &Isometry2<f64>,
    angles: ScanAngles,
    n: usize,
    range_m: f64,
) -> Vec<f32> {
    let rays = Rays::new(truth, map_from_sensor, angles);
    let res = truth.resolution_m();
    let range_vox = range_m / res;
    (0..n)
        .map(|i| {
            let (dx, dy) = rays.dir(i);
            let mut hit = None;
            traverse_cells(truth, rays.ox, rays.oy, dx, dy, range_vox, |x, y| {
                if truth.get(x, y) == Cell::Occupied {
                    hit = Some((x, y));
                    false
                } else {
                    true
                }
            });
            match hit {
                Some((x, y)) => (entry_t(x, y, rays.ox, rays.oy, dx, dy) * res) as f32,
                None => f32::INFINITY,
            }
        })
        .collect()
}

/// What one range of a scan says, after [`classify_range`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Beam {
    /// A return at this distance (metres, within `[range_min, range_max]`).
    Hit(f64),
    /// No return within range (`+inf`, a finite range beyond `range_max`; `0` only where the
    /// scanner is said to mean that by it): free space up to the clearing distance, nothing
    /// occupied.
    NoReturn,
    /// Nothing usable (NaN = an erroneous reading, `-inf` or `0 < r < range_min` = too close to
    /// measure, and `0` by default): the beam marks nothing.
    Invalid,
}

/// The valid interval of a scanner's ranges, metres (`sensor_msgs/LaserScan` `range_min`/`range_max`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeLimits {
    /// Shortest range the scanner measures, metres (`≥ 0`).
    pub range_min_m: f64,
    /// Longest range the scanner measures, metres (`> 0`).
    pub range_max_m: f64,
    /// Whether a `0` reading means "no return" (clears free space) instead of "invalid" (marks
    /// nothing). The LDS-01/LDS-02 driver sends 0 both for a beam that saw nothing and for one
    /// that failed (an object closer than `range_min`, a dark or shiny surface), so clearing on
    /// 0 can erase a wall the robot stands next to: off by default, as gmapping, slam_toolbox and
    /// Cartographer treat it.
    pub zero_is_no_return: bool,
}

/// Classifies one range (metres) under REP 117's conventions: `+inf` and finite ranges beyond
/// `range_max` are no return; NaN, `-inf` and ranges below `range_min` are invalid; `0` is invalid
/// unless [`RangeLimits::zero_is_no_return`].
///
/// The limits are compared in `f32`, the precision ranges and `LaserScan` limits travel in, so a
/// range equal to `range_min` as sent is a hit whether the limit was given as `f32` or `f64`.
pub fn classify_range(r: f32, limits: RangeLimits) -> Beam {
    if r.is_nan() || r < 0.0 {
        // -inf too.
        Beam::Invalid
    } else if r == f32::INFINITY || r > limits.range_max_m as f32 {
        Beam::NoReturn
    } else if r == 0.0 {
        if limits.zero_is_no_return {
            Beam::NoReturn
        } else {
            Beam::Invalid
        }
    } else if r < limits.range_min_m as f32 {
        Beam::Invalid
    } else {
        Beam::Hit(f64::from(r))
    }
}

/// Fuses the ranges of one scan taken from `map_from_sensor` into `map` by the paper's exact rule
/// (module docs): the cells a ray passes before its return become free, the cell it enters there
/// occupied; a no-return beam clears up to `range_max`, an invalid one marks nothing. Returns the
/// cells that were unknown before and are known now.
pub fn fuse_scan(
    map: &mut OccupancyGrid,
    map_from_sensor: &Isometry2<f64>,
    angles: ScanAngles,
    limits: RangeLimits,
    ranges_m: &[f32],
) -> usize {
    let res = map.resolution_m();
    let rays = Rays::new(map, map_from_sensor, angles);
    let max_vox = limits.range_max_m / res;
    let mut newly = 0;
    let mut cells = Vec::new();
    for (i, r) in ranges_m.iter().enumerate() {
        let hit_vox = match classify_range(*r, limits) {
            Beam::Hit(m) => Some(m / res),
            Beam::NoReturn => None,
            Beam::Invalid => continue,
        };
        let (dx, dy) = rays.dir(i);
        let length = hit_vox.map_or(max_vox, |h| h + RANGE_EPS_VOX);
        cells.clear();
        traverse_cells(map, rays.ox, rays.oy, dx, dy, length, |x, y| {
            // Never the cell the sensor is in (a return closer than 1e-3 voxel).
            let occupied = !cells.is_empty()
                && hit_vox
                    .is_some_and(|h| entry_t(x, y, rays.ox, rays.oy, dx, dy) >= h - RANGE_EPS_VOX);
            cells.push((x, y, occupied));
            !occupied
        });
        for &(x, y, occupied) in &cells {
            if map.get(x, y) == Cell::Unknown {
                newly += 1;
            }
            map.set(x, y, if occupied { Cell::Occupied } else { Cell::Free });
        }
    }
    newly
}

/// The evidence model of log-odds fusion: what one hit and one miss add to a cell's log-odds
/// `ln(p / (1 − p))`, its clamping, and how far a no-return beam clears.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LogOddsModel {
    /// Log-odds added by a hit (`> 0`; 0.85 ≈ p 0.7, OctoMap's default).
    pub hit: f32,
    /// Log-odds added by a miss (`< 0`; −0.4 ≈ p 0.4, OctoMap's default).
    pub miss: f32,
    /// Lower clamp (`< 0`; −2.0 ≈ p 0.12): how certain "free" may become.
    pub min: f32,
    /// Upper clamp (`> 0`; 3.5 ≈ p 0.97): how certain "occupied" may become.
    pub max: f32,
    /// Metres a no-return beam clears, capped by the scan's `range_max` (`+inf`, the default:
    /// up to `range_max`, as the exact rule does; 0 = clears nothing).
    pub no_return_clear_m: f64,
}

impl Default for LogOddsModel {
    /// OctoMap's hit/miss/clamp values; no-return beams clear up to the scan's `range_max`.
    fn default() -> Self {
        Self {
            hit: 0.85,
            miss: -0.4,
            min: -2.0,
            max: 3.5,
            no_return_clear_m: f64::INFINITY,
        }
    }
}

impl LogOddsModel {
    /// Checks the signs and order of the values; the error names the field at fault.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        let bad = |field: &'static str, why: &str, v: f64| Err((field, format!("{v} {why}")));
        if !(self.hit.is_finite() && self.hit > 0.0) {
            return bad("hit", "must be a positive number", self.hit.into());
        }
        if !(self.miss.is_finite() && self.miss < 0.0) {
            return bad("miss", "must be a negative number", self.miss.into());
        }
        if !(self.min.is_finite() && self.min < 0.0) {
            return bad("min", "must be a negative number", self.min.into());
        }
        if !(self.max.is_finite() && self.max > 0.0) {
            return bad("max", "must be a positive number", self.max.into());
        }
        if self.no_return_clear_m.is_nan() || self.no_return_clear_m < 0.0 {
            return bad(
                "no_return_clear_m",
                "must be a distance ≥ 0 (metres; inf = up to range_max)",
                self.no_return_clear_m,
            );
        }
        Ok(())
    }
}

/// How a mapper turns ranges into cells (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FusionRule {
    /// The paper's simulator rule ([`fuse_scan`]): for ranges that end on cell boundaries.
    Exact,
    /// Hit/miss evidence for real ranges that end anywhere in a cell.
    LogOdds(LogOddsModel),
}

/// What fusing one scan did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FuseReport {
    /// Cells that were unknown before and are known now.
    pub newly_known: usize,
    /// Beams with a return.
    pub hits: usize,
    /// Beams with no return (cleared free space only).
    pub no_return: usize,
    /// Beams that marked nothing (NaN, `-inf`, too close, `0` unless it means no return).
    pub invalid: usize,
}

/// One scan as a mapper receives it: where it was taken, its ray angles, its valid range interval
/// and its ranges (metres, one per ray).
#[derive(Clone, Copy, Debug)]
pub struct RangeScan<'a> {
    /// Sensor pose in the map frame when the scan was taken (metres, radians).
    pub map_from_sensor: Isometry2<f64>,
    /// The rays' angles in the sensor frame.
    pub angles: ScanAngles,
    /// The scanner's valid range interval.
    pub limits: RangeLimits,
    /// Range per ray, metres.
    pub ranges_m: &'a [f32],
}

/// A mapper's fusion: the rule, and for log-odds the evidence of every cell (one `f32` a cell, 0 =
/// no evidence) with the per-scan scratch: the hit and passed cells, and a mark a cell (one byte)
/// saying whether this scan has already hit or passed it, so each cell is collected once without
/// sorting. Owned beside the grid it updates.
#[derive(Clone, Debug)]
pub struct ScanFuser {
    rule: FusionRule,
    evidence: Vec<f32>,
    hits: Vec<usize>,
    misses: Vec<usize>,
    walk: Vec<(usize, usize)>,
    /// Per cell: `2·scan` (passed by scan number `scan`) or `2·scan + 1` (hit), 0 = neither.
    marks: Vec<u8>,
    /// This scan's number, 1..=[`MAX_MARK_SCAN`].
    scan: u8,
}

/// Scans numbered before the marks are cleared and the count starts over.
const MAX_MARK_SCAN: u8 = 127;

impl ScanFuser {
    /// A fuser for `map`, whose known cells start as certain as the clamps allow (an occupied
    /// cell at `max`, a free one at `min`): for a map whose evidence was not kept (a snapshot
    /// without its evidence file), no later scan flips a cell that was settled, at the price that
    /// a cell seen only once before takes a few disagreeing scans (3 hits or 9 misses with the
    /// defaults) to change. [`ScanFuser::resume`] restores saved evidence instead.
    pub fn new(rule: FusionRule, map: &OccupancyGrid) -> Self {
        let evidence = match rule {
            FusionRule::Exact => Vec::new(),
            FusionRule::LogOdds(m) => map
                .cells()
                .iter()
                .map(|c| match c {
                    Cell::Occupied => m.max,
                    Cell::Free => m.min,
                    Cell::Unknown => 0.0,
                })
                .collect(),
        };
        Self {
            rule,
            evidence,
            hits: Vec::new(),
            misses: Vec::new(),
            walk: Vec::new(),
            marks: Vec::new(),
            scan: 0,
        }
    }

    /// The rule this fuser applies.
    pub fn rule(&self) -> FusionRule {
        self.rule
    }

    /// The log-odds evidence of flat cell `index` (0 under the exact rule or with no evidence).
    pub fn log_odds(&self, index: usize) -> f32 {
        self.evidence.get(index).copied().unwrap_or(0.0)
    }

    /// Every cell's log-odds evidence, x-major like the grid (empty under the exact rule): what a
    /// mapper persists beside its map so that a restart resumes the same evidence.
    pub fn evidence(&self) -> &[f32] {
        &self.evidence
    }

    /// A log-odds fuser for `map` that resumes saved `evidence` (one value a cell, x-major).
    /// Refused — the caller falls back to [`ScanFuser::new`] — when the rule is not log-odds, the
    /// length is not the grid's, a value is not finite, or a value disagrees with its cell (a
    /// known cell without evidence of its state, an unknown cell with evidence). Values are
    /// clamped to the model's bounds.
    pub fn resume(
        rule: FusionRule,
        map: &OccupancyGrid,
        evidence: Vec<f32>,
    ) -> Result<Self, String> {
        let FusionRule::LogOdds(m) = rule else {
            return Err("the exact rule keeps no evidence".into());
        };
        if evidence.len() != map.cells().len() {
            return Err(format!(
                "{} values for {} cells",
                evidence.len(),
                map.cells().len()
            ));
        }
        let mut evidence = evidence;
        for (i, l) in evidence.iter_mut().enumerate() {
            let agrees = match map.at(i) {
                Cell::Occupied => *l >= 0.0,
                Cell::Free => *l <= 0.0,
                Cell::Unknown => *l == 0.0,
            };
            if !l.is_finite() || !agrees {
                return Err(format!(
                    "cell {i}: evidence {l} does not fit a {:?} cell",
                    map.at(i)
                ));
            }
            *l = l.clamp(m.min, m.max);
        }
        Ok(Self {
            rule,
            evidence,
            hits: Vec::new(),
            misses: Vec::new(),
            walk: Vec::new(),
            marks: Vec::new(),
            scan: 0,
        })
    }

    /// Marks free the unknown cells under a robot body of `radius_m` centred at `centre_m` (map
    /// frame): the robot stands there, and a lidar never sees the cells nearer than its
    /// `range_min` (the LDS-01's 0.12 m is more than a Burger's 0.105 m radius). A cell already
    /// known keeps its state and evidence (a wall seen there stays: a pose error must not erase
    /// it); under log-odds a cleared cell gets one miss of evidence, so a few hits restore a wall.
    /// Returns the cells that were unknown. Radius 0 or a non-finite centre marks nothing.
    pub fn clear_footprint(
        &mut self,
        map: &mut OccupancyGrid,
        centre_m: Point2<f64>,
        radius_m: f64,
    ) -> usize {
        if !(radius_m.is_finite() && radius_m > 0.0) {
            return 0;
        }
        if let FusionRule::LogOdds(_) = self.rule {
            if self.evidence.len() != map.cells().len() {
                *self = Self::new(self.rule, map);
            }
        }
        let centre = map.grid_from_map(centre_m);
        let radius_vox = radius_m / map.resolution_m();
        let mut newly = 0;
        for (x, y) in crate::footprint::cells_under_disc(map, centre, radius_vox) {
            let i = map.index(x, y);
            if map.at(i) != Cell::Unknown {
                continue;
            }
            newly += 1;
            map.set(x, y, Cell::Free);
            if let FusionRule::LogOdds(m) = self.rule {
                self.evidence[i] = m.miss.clamp(m.min, m.max);
            }
        }
        newly
    }

    /// Fuses one scan into `map` (the grid this fuser was made for: same size).
    pub fn fuse(&mut self, map: &mut OccupancyGrid, scan: &RangeScan<'_>) -> FuseReport {
        let mut report = FuseReport::default();
        for r in scan.ranges_m {
            match classify_range(*r, scan.limits) {
                Beam::Hit(_) => report.hits += 1,
                Beam::NoReturn => report.no_return += 1,
                Beam::Invalid => report.invalid += 1,
            }
        }
        report.newly_known = match self.rule {
            FusionRule::Exact => fuse_scan(
                map,
                &scan.map_from_sensor,
                scan.angles,
                scan.limits,
                scan.ranges_m,
            ),
            FusionRule::LogOdds(model) => self.fuse_log_odds(map, &model, scan),
        };
        report
    }

    /// Collects each cell a beam hits or passes once, then updates each once (module docs).
    fn fuse_log_odds(
        &mut self,
        map: &mut OccupancyGrid,
        model: &LogOddsModel,
        scan: &RangeScan<'_>,
    ) -> usize {
        if self.evidence.len() != map.cells().len() {
            // A fuser always belongs to one grid; a resized grid starts its evidence afresh.
            *self = Self::new(self.rule, map);
        }
        let res = map.resolution_m();
        let rays = Rays::new(map, &scan.map_from_sensor, scan.angles);
        let clear_vox = model.no_return_clear_m.min(scan.limits.range_max_m) / res;
        self.hits.clear();
        self.misses.clear();
        if self.marks.len() != map.cells().len() || self.scan >= MAX_MARK_SCAN {
            self.marks.clear();
            self.marks.resize(map.cells().len(), 0);
            self.scan = 0;
        }
        self.scan += 1;
        let (passed_mark, hit_mark) = (2 * self.scan, 2 * self.scan + 1);
        for (i, r) in scan.ranges_m.iter().enumerate() {
            let (dx, dy) = rays.dir(i);
            let (length, end) = match classify_range(*r, scan.limits) {
                Beam::Invalid => continue,
                Beam::NoReturn => (clear_vox, None),
                Beam::Hit(m) => {
                    // Nudged along the ray so that a range ending exactly where the ray enters a
                    // cell (the simulator's) counts that cell as the hit.
                    let h = m / res + RANGE_EPS_VOX;
                    let cell = (
                        (rays.ox + h * dx + 0.5).floor(),
                        (rays.oy + h * dy + 0.5).floor(),
                    );
                    (h, Some(cell))
                }
            };
            if length <= 0.0 && end.is_none() {
                continue;
            }
            self.walk.clear();
            let walk = &mut self.walk;
            traverse_cells(map, rays.ox, rays.oy, dx, dy, length, |x, y| {
                walk.push((x, y));
                true
            });
            // The end point's cell is the hit if the walk reached it inside the grid; never the
            // cell the sensor is in (a return closer than the cell's edge: the robot stands
            // there, so that cell stays a pass).
            let hit = end.and_then(|(ex, ey)| {
                let last = *self.walk.last()?;
                (self.walk.len() > 1 && last.0 as f64 == ex && last.1 as f64 == ey).then_some(last)
            });
            let passed = if hit.is_some() {
                &self.walk[..self.walk.len() - 1]
            } else {
                &self.walk[..]
            };
            for &(x, y) in passed {
                let i = map.index(x, y);
                let m = &mut self.marks[i];
                if *m != passed_mark && *m != hit_mark {
                    *m = passed_mark;
                    self.misses.push(i);
                }
            }
            if let Some((x, y)) = hit {
                let i = map.index(x, y);
                if self.marks[i] != hit_mark {
                    self.marks[i] = hit_mark;
                    self.hits.push(i);
                }
            }
        }
        // Each cell once: a hit wins over a pass of any beam of the scan.
        let mut newly = 0;
        let (hits, misses) = (
            std::mem::take(&mut self.hits),
            std::mem::take(&mut self.misses),
        );
        for &i in &hits {
            newly += self.update(map, model, i, model.hit);
        }
        for &i in &misses {
            if self.marks[i] == passed_mark {
                newly += self.update(map, model, i, model.miss);
            }
        }
        (self.hits, self.misses) = (hits, misses);
        newly
    }

    /// Adds `delta` to cell `i`'s clamped log-odds and sets its state by the sign (a cell whose
    /// evidence sums to exactly 0 keeps its state); returns 1 if it was unknown and is known now.
    fn update(
        &mut self,
        map: &mut OccupancyGrid,
        model: &LogOddsModel,
        i: usize,
        delta: f32,
    ) -> usize {
        let l = (self.evidence[i] + delta).clamp(model.min, model.max);
        self.evidence[i] = l;
        let before = map.at(i);
        let after = if l > 0.0 {
            Cell::Occupied
        } else if l < 0.0 {
            Cell::Free
        } else {
            before
        };
        map.set_at(i, after);
        usize::from(before == Cell::Unknown && after != Cell::Unknown)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridPose;
    use crate::sensor::{Sensor, SensorModel};
    use nalgebra::Vector2;
    use rand::{Rng, SeedableRng};

    /// A simulated scanner: no minimum, 5 m.
    const LIMITS: RangeLimits = RangeLimits {
        range_min_m: 0.0,
        range_max_m: 5.0,
        zero_is_no_return: false,
    };

    /// The LDS-01's interval (TurtleBot3).
    const LDS01: RangeLimits = RangeLimits {
        range_min_m: 0.12,
        range_max_m: 3.5,
        zero_is_no_return: false,
    };

    /// A `size`-cell square room of `res`-metre cells with a wall two cells thick round it and one
    /// across it at x = `size` · 3/4: its ground truth.
    fn room(size: usize, res: f64) -> OccupancyGrid {
        let mut g = OccupancyGrid::new(size, size, res, Point2::origin(), Cell::Free);
        let wall = size * 3 / 4;
        for i in 0..size {
            for t in 0..2 {
                for (x, y) in [
                    (i, t),
                    (i, size - 1 - t),
                    (t, i),
                    (size - 1 - t, i),
                    (wall + t, i),
                ] {
                    g.set(x, y, Cell::Occupied);
                }
            }
        }
        g
    }

    /// Known cells of `map` that disagree with `truth`, and known cells.
    fn disagreement(map: &OccupancyGrid, truth: &OccupancyGrid) -> (usize, usize) {
        let known = (0..map.cells().len())
            .filter(|&i| map.at(i) != Cell::Unknown)
            .count();
        let wrong = (0..map.cells().len())
            .filter(|&i| map.at(i) != Cell::Unknown && map.at(i) != truth.at(i))
            .count();
        (wrong, known)
    }

    fn log_odds() -> FusionRule {
        FusionRule::LogOdds(LogOddsModel::default())
    }

    #[test]
    fn the_per_scan_marks_count_each_cell_once_across_their_wrap() {
        // The same 300 noisy scans into two maps: one fuser keeps its marks (they wrap after
        // MAX_MARK_SCAN scans), the other starts every scan with fresh marks. They must agree
        // cell for cell, evidence and all, after every scan.
        let truth = room(40, 0.1);
        let angles = ScanAngles::spread(std::f64::consts::TAU, 90);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut ma, mut mb) = (truth.like(Cell::Unknown), truth.like(Cell::Unknown));
        let mut a = ScanFuser::new(log_odds(), &ma);
        let mut b = a.clone();
        for k in 0..300 {
            let pose = Isometry2::new(
                Vector2::new(rng.gen_range(0.4..2.6), rng.gen_range(0.4..3.5)),
                rng.gen_range(-3.1..3.1),
            );
            let mut ranges = laser_ranges(&truth, &pose, angles, 90, 3.5);
            for r in ranges.iter_mut() {
                *r += rng.gen_range(-0.03..0.03);
                if rng.gen_bool(0.05) {
                    *r = [0.0, f32::INFINITY, f32::NAN][rng.gen_range(0..3)];
                }
            }
            let scan = RangeScan {
                map_from_sensor: pose,
                angles,
                limits: LDS01,
                ranges_m: &ranges,
            };
            b.marks.clear();
            b.scan = 0;
            let (ra, rb) = (a.fuse(&mut ma, &scan), b.fuse(&mut mb, &scan));
            assert_eq!(ra, rb, "scan {k}");
            assert_eq!(a.evidence, b.evidence, "scan {k}");
            assert_eq!(ma.cells(), mb.cells(), "scan {k}");
        }
        // 300 scans: numbers 1..=127, 1..=127, 1..=46.
        assert_eq!(a.scan, 46, "the marks wrapped twice");
    }

    #[test]
    fn ranges_are_classified_as_rep_117_and_the_lds01_say() {
        let c = |r: f32| classify_range(r, LDS01);
        assert_eq!(c(1.0), Beam::Hit(1.0));
        assert_eq!(c(0.12), Beam::Hit(f64::from(0.12f32)));
        assert_eq!(c(3.5), Beam::Hit(3.5));
        assert_eq!(c(0.0), Beam::Invalid, "0 marks nothing unless told");
        let zero_clears = RangeLimits {
            zero_is_no_return: true,
            ..LDS01
        };
        assert_eq!(classify_range(0.0, zero_clears), Beam::NoReturn);
        assert_eq!(c(f32::INFINITY), Beam::NoReturn);
        let unbounded = RangeLimits {
            range_max_m: f64::INFINITY,
            ..LDS01
        };
        assert_eq!(
            classify_range(f32::INFINITY, unbounded),
            Beam::NoReturn,
            "never a hit at inf"
        );
        assert_eq!(c(8.0), Beam::NoReturn, "beyond range_max");
        assert_eq!(c(0.05), Beam::Invalid, "too close to measure");
        assert_eq!(c(f32::NAN), Beam::Invalid);
        assert_eq!(c(f32::NEG_INFINITY), Beam::Invalid);
        assert_eq!(c(-1.0), Beam::Invalid);
    }

    #[test]
    fn log_odds_on_simulated_ranges_builds_the_same_map_as_the_exact_rule() {
        let (world, _) = crate::builtin::demo_maze().expect("demo maze");
        let truth = &world.truth;
        // A 360° lidar at 3.5 m, and the paper's camera (90°, 5 m, 59 rays) with the default
        // clearing distance (up to range_max, so no-return beams clear as far as the exact rule's).
        for (fov, n, range) in [
            (std::f64::consts::TAU, 360, 3.5),
            (std::f64::consts::FRAC_PI_2, 59, 5.0),
        ] {
            let angles = ScanAngles::spread(fov, n);
            let limits = RangeLimits {
                range_min_m: 0.0,
                range_max_m: range,
                zero_is_no_return: false,
            };
            let mut exact = truth.like(Cell::Unknown);
            let mut lo = truth.like(Cell::Unknown);
            let mut fuser = ScanFuser::new(log_odds(), &lo);
            let mut scans = 0;
            for (x, y, yaw) in [
                (87.3f64, 31.1f64, 0.3),
                (120.0, 120.0, 2.0),
                (40.5, 200.25, -1.0),
                (200.0, 60.0, 3.5),
            ] {
                if truth.get(x.round() as usize, y.round() as usize) != Cell::Free {
                    continue;
                }
                scans += 1;
                let iso = truth.map_pose_from_grid(&GridPose::new(Point2::new(x, y), yaw));
                let ranges = laser_ranges(truth, &iso, angles, n, range);
                assert!(
                    ranges.iter().any(|r| r.is_infinite()),
                    "no beam without a return"
                );
                fuse_scan(&mut exact, &iso, angles, limits, &ranges);
                let scan = RangeScan {
                    map_from_sensor: iso,
                    angles,
                    limits,
                    ranges_m: &ranges,
                };
                fuser.fuse(&mut lo, &scan);
            }
            assert!(scans >= 3, "only {scans} poses were on free cells");
            let differ = (0..lo.cells().len())
                .filter(|&i| lo.at(i) != exact.at(i))
                .count();
            let (wrong, known) = disagreement(&lo, truth);
            let (_, known_exact) = disagreement(&exact, truth);
            assert!(known > 300, "{n} rays: only {known} cells fused");
            assert!(
                known.abs_diff(known_exact) <= known / 200,
                "{n} rays: {known} known vs {known_exact} by the exact rule"
            );
            assert!(
                differ <= known / 200,
                "{n} rays: {differ} of {known} cells differ"
            );
            assert!(
                wrong <= known / 200,
                "{n} rays: {wrong} of {known} cells disagree with the truth"
            );
        }
    }

    #[test]
    fn ranges_that_end_anywhere_in_a_cell_with_noise_build_the_right_map() {
        // 0.05 m cells, a real lidar's 360 beams: each range ends somewhere inside the wall cell
        // it hit (20–80 % into it along the ray), with ±0.5 cm noise (so 10–90 % in all) — never on the boundary the simulator
        // reports.
        let truth = room(120, 0.05);
        let angles = ScanAngles::spread(std::f64::consts::TAU, 360);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut lo = truth.like(Cell::Unknown);
        let mut exact = truth.like(Cell::Unknown);
        let mut fuser = ScanFuser::new(log_odds(), &lo);
        for k in 0..12 {
            let (x, y) = (1.0 + 0.3 * (k % 4) as f64, 1.5 + 0.5 * (k / 4) as f64);
            let iso = Isometry2::new(Vector2::new(x, y), 0.1 * k as f64);
            let ranges: Vec<f32> = laser_ranges(&truth, &iso, angles, 360, 3.5)
                .into_iter()
                .map(|r| {
                    if r.is_finite() {
                        r + (0.05 * rng.gen_range(0.2..0.8) + rng.gen_range(-0.005..0.005)) as f32
                    } else {
                        r
                    }
                })
                .collect();
            let scan = RangeScan {
                map_from_sensor: iso,
                angles,
                limits: LDS01,
                ranges_m: &ranges,
            };
            fuser.fuse(&mut lo, &scan);
            fuse_scan(&mut exact, &iso, angles, LDS01, &ranges);
        }
        let occupied =
            |g: &OccupancyGrid| g.cells().iter().filter(|c| **c == Cell::Occupied).count();
        let (wrong, known) = disagreement(&lo, &truth);
        assert!(known > 5000, "only {known} cells fused");
        assert!(
            wrong <= known / 100,
            "{wrong} of {known} known cells disagree with the truth"
        );
        assert!(
            occupied(&lo) > 300,
            "only {} wall cells found",
            occupied(&lo)
        );
        // The paper's rule finds walls only on cell boundaries: on these ranges it sees almost none.
        assert!(
            occupied(&exact) * 10 < occupied(&lo),
            "exact rule: {} occupied, log-odds {}",
            occupied(&exact),
            occupied(&lo)
        );
    }

    #[test]
    fn one_noisy_return_does_not_flip_a_cell_that_scans_agreed_on() {
        let truth = room(120, 0.05);
        let angles = ScanAngles::spread(std::f64::consts::TAU, 360);
        let iso = Isometry2::new(Vector2::new(1.0, 3.01), 0.0);
        let clean = laser_ranges(&truth, &iso, angles, 360, 3.5);
        let mut map = truth.like(Cell::Unknown);
        let mut fuser = ScanFuser::new(log_odds(), &map);
        let scan = |ranges: &'static [f32]| RangeScan {
            map_from_sensor: iso,
            angles,
            limits: LDS01,
            ranges_m: ranges,
        };
        let clean: &'static [f32] = clean.leak();
        for _ in 0..5 {
            fuser.fuse(&mut map, &scan(clean));
        }
        // Ray 180 points along +x (angle 0): 1.025 m ahead of the robot (grid x 40.0) is open floor.
        let (cx, cy) = (40, (3.01f64 / 0.05).floor() as usize);
        assert_eq!(map.get(cx, cy), Cell::Free);
        let mut noisy = clean.to_vec();
        noisy[180] = 1.025;
        let noisy: &'static [f32] = noisy.leak();
        fuser.fuse(&mut map, &scan(noisy));
        assert_eq!(
            map.get(cx, cy),
            Cell::Free,
            "one return flipped a free cell"
        );
        assert!(fuser.log_odds(map.index(cx, cy)) < 0.0);
        // A map restored from its cells alone (a snapshot) starts each known cell at its clamp:
        // one replayed stray return does not flip it either.
        let mut restored_map = map.clone();
        let mut restored = ScanFuser::new(log_odds(), &restored_map);
        assert_eq!(
            restored.log_odds(map.index(cx, cy)),
            LogOddsModel::default().min
        );
        restored.fuse(&mut restored_map, &scan(noisy));
        assert_eq!(
            restored_map.get(cx, cy),
            Cell::Free,
            "a restored free cell flipped"
        );
        // An obstacle that really appears there is occupied once a few scans agree on it.
        for _ in 0..4 {
            fuser.fuse(&mut map, &scan(noisy));
        }
        assert_eq!(
            map.get(cx, cy),
            Cell::Occupied,
            "an obstacle never appeared"
        );
    }

    #[test]
    fn zero_inf_nan_and_out_of_range_beams_mark_nothing_occupied() {
        let truth = room(120, 0.05);
        let iso = Isometry2::new(Vector2::new(1.0, 3.01), 0.0);
        let one = ScanAngles {
            angle_min_rad: 0.0,
            angle_increment_rad: 0.01,
        };
        let model = LogOddsModel {
            no_return_clear_m: 1.0,
            ..LogOddsModel::default()
        };
        let fuse_with = |r: f32, limits: RangeLimits| {
            let mut map = truth.like(Cell::Unknown);
            let mut fuser = ScanFuser::new(FusionRule::LogOdds(model), &map);
            let ranges = [r];
            let report = fuser.fuse(
                &mut map,
                &RangeScan {
                    map_from_sensor: iso,
                    angles: one,
                    limits,
                    ranges_m: &ranges,
                },
            );
            let occ = map.cells().iter().filter(|c| **c == Cell::Occupied).count();
            let free = map.cells().iter().filter(|c| **c == Cell::Free).count();
            (occ, free, report)
        };
        let fuse = |r: f32| fuse_with(r, LDS01);
        // A scanner said to send 0 for no return: 0 clears like +inf.
        let zero_clears = RangeLimits {
            zero_is_no_return: true,
            ..LDS01
        };
        let (occ, free, _) = fuse_with(0.0, zero_clears);
        assert_eq!(occ, 0);
        assert!(
            (20..=22).contains(&free),
            "0 as no return cleared {free} cells"
        );
        // +inf and beyond range_max: free up to the clearing distance (1 m = 20 cells, plus the
        // cell the robot is in), never the robot's own cell occupied.
        for r in [f32::INFINITY, 8.0] {
            let (occ, free, report) = fuse(r);
            assert_eq!(occ, 0, "range {r} marked a cell occupied");
            assert!((20..=22).contains(&free), "range {r} cleared {free} cells");
            assert_eq!(report.no_return, 1);
        }
        // NaN, -inf, too close, and 0 (the LDS-01's "nothing usable"): nothing at all.
        for r in [f32::NAN, f32::NEG_INFINITY, 0.05, 0.0] {
            let (occ, free, report) = fuse(r);
            assert_eq!((occ, free), (0, 0), "range {r} marked cells");
            assert_eq!(report.invalid, 1);
        }
        // A valid return 2 m ahead: one hit at its end, free before it.
        let (occ, free, report) = fuse(2.0 + 0.031);
        assert_eq!((occ, report.hits), (1, 1));
        assert!(
            (40..=42).contains(&free),
            "{free} free cells before a 2 m return"
        );
        // A return just past range_min at 0.05 m ends a few cells ahead: a hit.
        let (occ, _, report) = fuse(0.13);
        assert_eq!((occ, report.hits), (1, 1), "0.13 m ends in a cell ahead");
        // A return inside the sensor's own cell (0.13 m from a sensor 0.02 m past the edge of a
        // 0.2 m cell: grid x 4.6 → 5.25) never marks the cell the robot stands in.
        let coarse = room(30, 0.2);
        let mut map = coarse.like(Cell::Unknown);
        let mut fuser = ScanFuser::new(log_odds(), &map);
        let ranges = [0.13f32];
        fuser.fuse(
            &mut map,
            &RangeScan {
                map_from_sensor: Isometry2::new(Vector2::new(1.02, 3.1), 0.0),
                angles: one,
                limits: LDS01,
                ranges_m: &ranges,
            },
        );
        let own = map.index(5, 15);
        assert_eq!(
            (
                map.at(own),
                map.cells().iter().filter(|c| **c == Cell::Occupied).count()
            ),
            (Cell::Free, 0)
        );
        // Neither does the exact rule: a return 1e-5 m away (range_min 0) ends in the sensor's cell.
        let mut map = truth.like(Cell::Unknown);
        fuse_scan(&mut map, &iso, one, LIMITS, &[1e-5]);
        assert_eq!(
            map.cells().iter().filter(|c| **c == Cell::Occupied).count(),
            0,
            "the exact rule marked the sensor's own cell"
        );
        // The exact rule clears no farther than range_max for a finite range beyond it.
        let mut map = truth.like(Cell::Unknown);
        fuse_scan(&mut map, &iso, one, LDS01, &[8.0]);
        let free = map.cells().iter().filter(|c| **c == Cell::Free).count();
        assert!(
            free <= 72,
            "an 8 m reading on a 3.5 m scanner cleared {free} cells"
        );
    }

    #[test]
    fn a_fused_scan_matches_the_camera_measurement() {
        let (world, _) = crate::builtin::demo_maze().expect("demo maze");
        let truth = &world.truth;
        let mut compared = 0;
        for (x, y, yaw) in [
            (87.3, 31.1, 3.39),
            (120.0, 120.0, 0.7),
            (40.5, 200.25, -2.0),
        ] {
            let p = GridPose::new(
                Point2::new(x, y),
                f64::rem_euclid(yaw, std::f64::consts::TAU),
            );
            if truth.get(x.round() as usize, y.round() as usize) != Cell::Free {
                continue;
            }
            compared += 1;
            let sensor = Sensor::new(90.0, 5.0, 0.2, SensorModel::ExactTraversal);
            let mut lab = truth.like(Cell::Unknown);
            sensor.measure(truth, &mut lab, &p);
            let iso = truth.map_pose_from_grid(&p);
            let angles = ScanAngles::spread(sensor.fov_rad, sensor.n_rays);
            let ranges = laser_ranges(truth, &iso, angles, sensor.n_rays, 5.0);
            let mut fused = truth.like(Cell::Unknown);
            let newly = fuse_scan(&mut fused, &iso, angles, LIMITS, &ranges);
            assert!(newly > 50, "pose ({x}, {y}): only {newly} cells fused");
            let differ = (0..lab.cells().len())
                .filter(|&i| lab.at(i) != fused.at(i))
                .count();
            assert!(differ <= 2, "pose ({x}, {y}): {differ} cells differ");
        }
        assert!(compared >= 2, "only {compared} poses were on free cells");
    }

    #[test]
    fn rays_stop_at_walls_and_report_metres() {
        let mut g = OccupancyGrid::new(20, 20, 0.2, Point2::origin(), Cell::Free);
        for y in 0..20 {
            g.set(10, y, Cell::Occupied);
        }
        let pose = g.map_pose_from_grid(&GridPose::new(Point2::new(5.0, 5.0), 0.0));
        let narrow = ScanAngles::spread(0.1, 2);
        let r = laser_ranges(&g, &pose, narrow, 2, 5.0);
        // Cell 10 spans grid x 9.5..10.5: 4.5 voxels from x = 5.
        assert!((r[0] as f64 - 4.5 * 0.2).abs() < 0.01, "{r:?}");
        let far = Isometry2::new(Vector2::new(0.3, 0.3), std::f64::consts::PI);
        assert!(laser_ranges(&g, &far, narrow, 2, 5.0)[0].is_infinite());
    }

    #[test]
    fn a_ring_does_not_repeat_its_first_ray() {
        let a = ScanAngles::spread(std::f64::consts::TAU, 360);
        assert!((a.angle_min_rad + std::f64::consts::PI).abs() < 1e-12);
        assert!((a.angle_increment_rad * 360.0 - std::f64::consts::TAU).abs() < 1e-9);
        let cam = ScanAngles::spread(std::f64::consts::FRAC_PI_2, 3);
        assert!((cam.angle_min_rad + std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert!((cam.angle_increment_rad - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
    }

    #[test]
    fn the_unknown_cells_under_the_robot_become_free_under_both_rules() {
        for rule in [
            FusionRule::Exact,
            FusionRule::LogOdds(LogOddsModel::default()),
        ] {
            let mut map = OccupancyGrid::new(20, 20, 0.05, Point2::origin(), Cell::Unknown);
            map.set(10, 10, Cell::Occupied);
            let mut fuser = ScanFuser::new(rule, &map);
            // A Burger (0.105 m = 2.1 cells) standing on cell (10, 10): 21 cells under it.
            let centre = map.map_from_grid(Point2::new(10.0, 10.0));
            let newly = fuser.clear_footprint(&mut map, centre, 0.105);
            assert_eq!(newly, 20, "{rule:?}: the occupied cell was known already");
            assert_eq!(map.counts().free, 20);
            assert_eq!(
                map.get(10, 10),
                Cell::Occupied,
                "a known wall is not erased"
            );
            assert_eq!(map.get(11, 10), Cell::Free);
            assert_eq!(map.get(12, 12), Cell::Unknown, "outside the disc");
            if let FusionRule::LogOdds(m) = rule {
                assert_eq!(fuser.log_odds(map.index(11, 10)), m.miss);
                assert_eq!(fuser.log_odds(map.index(12, 12)), 0.0);
            }
            // Cleared once, a cell is known: clearing again changes nothing.
            assert_eq!(fuser.clear_footprint(&mut map, centre, 0.105), 0);
            assert_eq!(fuser.clear_footprint(&mut map, centre, 0.0), 0);
            assert_eq!(
                fuser.clear_footprint(&mut map, Point2::new(f64::NAN, 0.0), 0.1),
                0
            );
        }
    }
}
