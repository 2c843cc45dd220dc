//! The full map over a link that cannot carry it after every scan: the mapper sends the whole map
//! (`map`, a *keyframe*) every few scans and, after every other scan, only the cells that scan
//! changed (`map_delta`); every subscriber rebuilds each map version from the two.
//!
//! A building at 0.05 m is a million cells or more: one full map per 5 Hz scan is ≈ 5 MB/s over
//! the robot's Wi-Fi, where the cells one scan changes are a few kilobytes
//! (docs/performance.md, "Map deltas on the robot→laptop link").
//!
//! The rules, held here once:
//! * The sender ([`DeltaSender`]) keeps the map as last sent and compares only the cells a scan can
//!   have touched (a box around the sensor, [`scan_box`]); a delta names the version it applies
//!   to (`base_seq` and its stamp `base_stamp`: a version is a `seq` and a stamp, since a restarted
//!   mapper can make another version under a `seq` already used) and the version it makes
//!   (`header`). Every scan gets a delta, keyframe scans too, so the deltas alone are a chain with
//!   no gap; on a keyframe scan the delta compares the whole grid, so it makes exactly the
//!   keyframe's map and a cell a box ever missed is mended there, whichever of the two a follower
//!   takes ([`DeltaSender::after_scan`]; the missed cells are counted).
//! * The receiver ([`MapFollower`]) applies a delta only to the version it names (seq and stamp),
//!   on the same grid geometry. The two topics are delivered independently (and a service's `select!` takes ready
//!   messages in any order), so a delta that arrives ahead of its base waits in a short buffer; one
//!   whose base never comes (lost, or dropped from a full queue) leaves the follower on its last
//!   whole version until the next keyframe. A follower never shows a map with a gap in it.
//! * A version is *newer* than another when it is later in `seq` or in stamp ([`newer`]): one
//!   mapper's versions go up in both; a restarted mapper's are later in stamp whatever `seq` it
//!   counts from (1 again without its snapshot, on from an older snapshot's), and a resumed run's
//!   mapper is later in `seq` while its clock starts again. A keyframe replaces the follower's map
//!   when it is newer or on another grid; one earlier in both (overtaken by a delta already
//!   applied, or the old mapper's, late) is ignored. A delta earlier in both is dropped; a
//!   restarted mapper's early deltas are newer, and wait for its first keyframe, which goes out
//!   with its first scan ([`DeltaSender::after_scan`]: a sender's first scan is always a keyframe
//!   scan), so followers holding the old mapper's map are on the new one's within a scan. With its
//!   journal whole, a restarted mapper remakes the very versions it had sent, and followers go on
//!   from its deltas at once. Limits, both bounded: a keyframe of the dead mapper delivered after
//!   the restarted one's first (higher `seq`, earlier stamp) is taken, and the restarted mapper's
//!   next keyframe takes over again (≤ `full_map_every` scans); a resumed run's mapper restored
//!   from a snapshot older than a follower's map (earlier in both) is ignored by that follower until
//!   its `seq` passes the follower's (the scans its journal lost).
//!
//! [`MapStream`] is the follower on the bus: what services subscribe to instead of `map` alone.

use vantage_bus::{Bus, BusError, Subscriber};
use vantage_core::grid::CellRect;
use vantage_core::OccupancyGrid as CoreGrid;
use vantage_msgs::{topics, CellChange, Header, OccupancyGrid, OccupancyGridDelta, Stamp};

/// Deltas a follower keeps while it waits for the version they apply to.
pub const AHEAD_MAX: usize = 32;

/// Changed cells, all waiting deltas together, a follower keeps (≈ 32 MiB; a scan's delta is a
/// few dozen cells, a keyframe scan's at most a map's).
pub const AHEAD_MAX_CELLS: usize = 1 << 22;

/// Messages [`MapStream`] takes from its queues in one call before it hands out a version.
const DRAIN_MAX: usize = 4 * AHEAD_MAX;

/// The cells a scan taken at `sensor_m` (map frame, metres) can change: every beam ends within
/// `reach_m` of the sensor (a hit at most at `range_max`, a no-return beam clears at most that far,
/// the footprint's clearing is a smaller disc), so the box of that disc grown by two cells holds
/// them all. A non-finite position or reach gives the whole grid.
pub fn scan_box(grid: &CoreGrid, sensor_m: nalgebra::Point2<f64>, reach_m: f64) -> CellRect {
    let whole = CellRect::whole(grid.size_x(), grid.size_y());
    let c = grid.grid_from_map(sensor_m);
    let r = reach_m / grid.resolution_m() + 2.0;
    if !(c.x.is_finite() && c.y.is_finite() && r.is_finite()) {
        return whole;
    }
    let span = |centre: f64, n: usize| {
        let lo = (centre - r).floor().clamp(0.0, n as f64) as usize;
        let hi = ((centre + r).ceil() + 1.0).clamp(0.0, n as f64) as usize;
        (lo, hi.saturating_sub(lo))
    };
    let (x0, w) = span(c.x, grid.size_x());
    let (y0, h) = span(c.y, grid.size_y());
    CellRect { x0, y0, w, h }
}

/// The mapper's side: the map as subscribers last had it, and the deltas that bring them up to the
/// mapper's grid.
#[derive(Debug, Clone)]
pub struct DeltaSender {
    sent: OccupancyGrid,
    keyframe_sent: bool,
    missed: u64,
}

/// What the mapper publishes after a scan ([`DeltaSender::after_scan`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Outgoing {
    /// The scan's delta (`map_delta`); `None` when the grid changed its geometry.
    pub delta: Option<OccupancyGridDelta>,
    /// Whether the whole map ([`DeltaSender::keyframe`]) is due too (`map`).
    pub keyframe: bool,
}

impl DeltaSender {
    /// Starts from `grid` as a keyframe of version `seq` stamped `stamp_s` (sim seconds): send
    /// [`DeltaSender::keyframe`] first.
    pub fn new(grid: &CoreGrid, robot_id: &str, seq: u64, stamp_s: f64) -> Self {
        Self {
            sent: crate::convert::grid_to_msg(grid, robot_id, seq, stamp_s),
            keyframe_sent: false,
            missed: 0,
        }
    }

    /// The whole map as last sent (a keyframe to publish).
    pub fn keyframe(&self) -> &OccupancyGrid {
        &self.sent
    }

    /// Cells a scan changed outside the box it was given, found when a keyframe was rebuilt from
    /// the grid (0 unless a caller's box was too small; each one was a follower's wrong cell
    /// until that keyframe).
    pub fn missed_cells(&self) -> u64 {
        self.missed
    }

    /// The rule for what goes out after scan `seq` (stamped `stamp_s`, sim seconds) changed
    /// `grid` inside `changed`: always the delta; the whole map too on the first scan, every
    /// `full_map_every` scans (`seq` a multiple of it; 0 counts as 1) and when the grid's geometry
    /// changed. A keyframe scan's delta compares the whole grid, so delta and keyframe make the
    /// same map, right even where `changed` missed a cell ([`DeltaSender::missed_cells`]).
    pub fn after_scan(
        &mut self,
        grid: &CoreGrid,
        changed: CellRect,
        seq: u64,
        stamp_s: f64,
        full_map_every: u32,
    ) -> Outgoing {
        let keyframe = !self.keyframe_sent || seq.is_multiple_of(u64::from(full_map_every.max(1)));
        let whole = CellRect::whole(grid.size_x(), grid.size_y());
        let delta = self.delta(grid, if keyframe { whole } else { changed }, seq, stamp_s);
        if let (true, Some(d)) = (keyframe, &delta) {
            // Delta indices are row-major (`y · width + x`).
            let w = grid.size_x();
            let outside = |i: usize| !changed.holds(i % w, i / w);
            self.missed += d.cells.iter().filter(|c| outside(c.index as usize)).count() as u64;
        }
        let keyframe = keyframe || delta.is_none();
        self.keyframe_sent |= keyframe;
        Outgoing { delta, keyframe }
    }

    /// Version `seq` (stamped `stamp_s`) of `grid`, whose cells changed only inside `changed`
    /// since the last version: the delta from the last version (cells in row-major order), with
    /// the sent map brought up to it. `grid` must have the geometry of the first one; one that
    /// does not (a resized map) is a new keyframe: `None`, and [`DeltaSender::keyframe`] is it.
    pub fn delta(
        &mut self,
        grid: &CoreGrid,
        changed: CellRect,
        seq: u64,
        stamp_s: f64,
    ) -> Option<OccupancyGridDelta> {
        let (w, h) = (grid.size_x(), grid.size_y());
        let robot = self.sent.header.robot_id.clone();
        if self.sent.info != crate::convert::map_info(grid) {
            self.sent = crate::convert::grid_to_msg(grid, &robot, seq, stamp_s);
            return None;
        }
        let (base_seq, base_stamp) = (self.sent.header.seq, self.sent.header.stamp);
        let mut cells = Vec::new();
        let (x1, y1) = (
            (changed.x0 + changed.w).min(w),
            (changed.y0 + changed.h).min(h),
        );
        for y in changed.y0.min(h)..y1 {
            for x in changed.x0.min(w)..x1 {
                let v = grid.get(x, y).occupancy();
                let i = y * w + x;
                if self.sent.data[i] != v {
                    self.sent.data[i] = v;
                    cells.push(CellChange {
                        index: i as u32,
                        value: v,
                    });
                }
            }
        }
        self.sent.header =
            Header::new(&robot, seq, Stamp::sim(stamp_s), &self.sent.header.frame_id);
        Some(OccupancyGridDelta {
            header: self.sent.header.clone(),
            base_seq,
            base_stamp,
            info: self.sent.info.clone(),
            cells,
        })
    }
}

/// What a follower has done so far (for logs and tests).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FollowerStats {
    /// Keyframes that replaced the map.
    pub keyframes: u64,
    /// Deltas applied.
    pub deltas: u64,
    /// Keyframes and deltas not newer than the map held (ignored): on a follower that keeps up
    /// by deltas, every keyframe scan's keyframe counts here (it is the version the scan's delta
    /// already made).
    pub stale: u64,
    /// Deltas dropped while they waited, for the buffer's bounds or because a keyframe passed
    /// them before the version they apply to came (their base was lost, or they were a copy of
    /// one applied): the first kind left the follower waiting for a keyframe.
    pub gaps: u64,
    /// Times a [`MapStream`] asked the mapper again for the whole map (deltas had waited
    /// [`ASK_AGAIN_AFTER`] for a version it lacked); 0 on a bare [`MapFollower`].
    pub asked_again: u64,
}

/// How long a [`MapStream`] holds deltas it cannot apply (the version they apply to never came: a
/// delta or keyframe before them was lost) before it asks the mapper again for the whole map, by
/// declaring its follower token anew; the mapper answers at most one join a second. A stream that
/// stays stuck asks again after twice as long each time, up to [`ASK_AGAIN_MAX`] (a congested
/// link is not given a whole map a second), and from [`ASK_AGAIN_AFTER`] again once its map moves.
pub const ASK_AGAIN_AFTER: std::time::Duration = std::time::Duration::from_millis(500);

/// The longest a stuck [`MapStream`] waits between two asks ([`ASK_AGAIN_AFTER`]).
pub const ASK_AGAIN_MAX: std::time::Duration = std::time::Duration::from_secs(4);

/// Rebuilds every map version from keyframes and deltas (module docs).
#[derive(Debug, Default)]
pub struct MapFollower {
    map: Option<OccupancyGrid>,
    ahead: Vec<OccupancyGridDelta>,
    stats: FollowerStats,
}

impl MapFollower {
    /// The newest whole map, if any has arrived.
    pub fn map(&self) -> Option<&OccupancyGrid> {
        self.map.as_ref()
    }

    /// Counters.
    pub fn stats(&self) -> FollowerStats {
        self.stats
    }

    /// Whether deltas wait for a version this follower lacks (one before them was lost, or is
    /// still on its way).
    pub fn waiting(&self) -> bool {
        !self.ahead.is_empty()
    }

    /// Takes a keyframe; `true` if the map changed.
    pub fn keyframe(&mut self, m: OccupancyGrid) -> bool {
        let take = match &self.map {
            None => true,
            Some(cur) => cur.info != m.info || newer(&m.header, &cur.header),
        };
        if !take {
            self.stats.stale += 1;
            return false;
        }
        self.map = Some(m);
        self.stats.keyframes += 1;
        self.drain_ahead();
        true
    }

    /// Takes a delta; `true` if the map changed (the delta, and any waiting ones it unblocked,
    /// applied).
    pub fn delta(&mut self, d: OccupancyGridDelta) -> bool {
        if d.header.seq <= d.base_seq {
            // Not a step forward (no mapper makes one): it could only undo a version.
            self.stats.stale += 1;
            return false;
        }
        let Some(cur) = &self.map else {
            self.wait(d);
            return false;
        };
        if follows(&d, cur) {
            self.apply(d);
            self.drain_ahead();
            return true;
        }
        if passed(&d, cur) {
            self.stats.stale += 1;
            return false;
        }
        self.wait(d);
        false
    }

    /// Keeps `d` until its version comes, dropping the oldest waiting ones past the bounds.
    fn wait(&mut self, d: OccupancyGridDelta) {
        if d.cells.len() > AHEAD_MAX_CELLS {
            self.stats.gaps += 1;
            return;
        }
        let mut cells: usize = self.ahead.iter().map(|w| w.cells.len()).sum();
        while self.ahead.len() >= AHEAD_MAX || cells + d.cells.len() > AHEAD_MAX_CELLS {
            cells -= self.ahead.remove(0).cells.len();
            self.stats.gaps += 1;
        }
        self.ahead.push(d);
    }

    /// Applies every waiting delta that now follows the map; forgets those it has passed.
    fn drain_ahead(&mut self) {
        loop {
            let Some(cur) = &self.map else { return };
            let before = self.ahead.len();
            self.ahead.retain(|d| !passed(d, cur));
            self.stats.gaps += (before - self.ahead.len()) as u64;
            let Some(next) = self.ahead.iter().position(|d| follows(d, cur)) else {
                return;
            };
            let d = self.ahead.remove(next);
            self.apply(d);
        }
    }

    fn apply(&mut self, d: OccupancyGridDelta) {
        let Some(cur) = self.map.as_mut() else { return };
        for c in &d.cells {
            // Indices were checked against `info` (equal to the map's) when the delta decoded.
            if let Some(v) = cur.data.get_mut(c.index as usize) {
                *v = c.value;
            }
        }
        cur.header = d.header;
        self.stats.deltas += 1;
    }
}

/// Whether version `a` is newer than version `b`: later in `seq` or in stamp (module docs: a
/// restarted mapper is later in stamp, a resumed run's later in `seq`). Not an order across two
/// mappers' versions (each can be later in one count), so it is only ever asked of a version
/// against the one held. A stamp that is not a number is never later.
pub fn newer(a: &Header, b: &Header) -> bool {
    a.seq > b.seq || a.stamp.time_s > b.stamp.time_s
}

/// Whether `map` is at or past the version `d` makes (the same grid, `d` not [`newer`]: no later
/// in `seq` or stamp): an old delta, or one whose version came another way. A delta of a
/// restarted mapper is newer than the old mapper's map and waits for its keyframe.
fn passed(d: &OccupancyGridDelta, map: &OccupancyGrid) -> bool {
    d.info == map.info && !newer(&d.header, &map.header)
}

/// Whether `d` applies to `map`: the same grid, and the very version it was made from.
fn follows(d: &OccupancyGridDelta, map: &OccupancyGrid) -> bool {
    d.info == map.info && d.base_seq == map.header.seq && d.base_stamp == map.header.stamp
}

/// A [`MapFollower`] on the bus: subscribes to `map` and `map_delta` and yields each new whole map.
pub struct MapStream {
    keyframes: Subscriber<OccupancyGrid>,
    deltas: Subscriber<OccupancyGridDelta>,
    follower: MapFollower,
    bus: Bus,
    /// The follower token on `map` (the mapper answers it with the whole map at once).
    following: Option<vantage_bus::AliveToken>,
    /// The node cannot declare the token (its name is not a key chunk).
    tokenless: bool,
    /// When the token was last declared (the stream last asked for the whole map).
    asked_at: std::time::Instant,
    /// Since when deltas wait for a version this stream lacks, with no new version made since.
    waiting_since: Option<std::time::Instant>,
    /// How long after the last ask the next may come (doubles while stuck).
    ask_gap: std::time::Duration,
    asked_again: u64,
}

impl MapStream {
    /// Subscribes to both topics of `bus`, then declares the node a follower of `map` (one stream
    /// per node: two of one node share the token's key, and one's ask would not be a join)
    /// ([`Bus::declare_follower`]): the mapper sends it the whole map within
    /// the mapper's `JOIN_KEYFRAME_DELAY` (0.1 s) instead of at its next periodic keyframe (up to
    /// `mapper.full_map_every` scans). While deltas wait for a version it lacks, it declares the
    /// token anew every [`ASK_AGAIN_AFTER`] ([`MapStream::recv`]): a lost delta costs a whole map
    /// within about a second, not up to `full_map_every` scans. A node whose name is not a key
    /// chunk goes without the token (warned): it waits for the periodic keyframe.
    pub async fn subscribe(bus: &Bus) -> Result<Self, BusError> {
        let keyframes = bus.subscriber(topics::MAP).await?;
        let deltas = bus.subscriber(topics::MAP_DELTA).await?;
        let following = match bus.declare_follower(topics::MAP).await {
            Ok(token) => Some(token),
            Err(error) => {
                tracing::warn!(%error, "no follower token: the whole map comes with the mapper's next periodic keyframe");
                None
            }
        };
        Ok(Self {
            keyframes,
            deltas,
            follower: MapFollower::default(),
            bus: bus.clone(),
            tokenless: following.is_none(),
            following,
            asked_at: std::time::Instant::now(),
            waiting_since: None,
            ask_gap: ASK_AGAIN_AFTER,
            asked_again: 0,
        })
    }

    /// The map made a new version: whatever waited before is not a gap of this version, and the
    /// next gap is asked for after [`ASK_AGAIN_AFTER`] again. (A delta that can never apply —
    /// one of another mapper, of an old grid — stays in the bounded buffer without making the
    /// stream ask while its map moves on.)
    fn moved_on(&mut self) {
        self.waiting_since = None;
        self.ask_gap = ASK_AGAIN_AFTER;
    }

    /// Asks the mapper again for the whole map (the follower token withdrawn, then declared anew:
    /// a join) when deltas have waited [`ASK_AGAIN_AFTER`] for a version this stream lacks with no
    /// new version made meanwhile, and the gap since the last ask has passed (it doubles while
    /// stuck, up to [`ASK_AGAIN_MAX`]); declares the token again, too, where a cancelled call left
    /// it withdrawn.
    async fn ask_again_if_stuck(&mut self) {
        let now = std::time::Instant::now();
        self.waiting_since = match (self.follower.waiting(), self.waiting_since) {
            (false, _) => None,
            (true, since) => Some(since.unwrap_or(now)),
        };
        let stuck = self
            .waiting_since
            .is_some_and(|t| now.duration_since(t) >= ASK_AGAIN_AFTER)
            && now.duration_since(self.asked_at) >= self.ask_gap;
        if self.tokenless || !(stuck || self.following.is_none()) {
            return;
        }
        // Withdrawn first, so that the new one is a join wherever it is heard.
        drop(self.following.take());
        match self.bus.declare_follower(topics::MAP).await {
            Ok(token) => self.following = Some(token),
            Err(error) => {
                tracing::warn!(%error, "follower token not declared again: the whole map comes with the mapper's next periodic keyframe");
                self.tokenless = true;
            }
        }
        self.asked_at = std::time::Instant::now();
        if stuck {
            self.asked_again += 1;
            self.ask_gap = (self.ask_gap * 2).min(ASK_AGAIN_MAX);
            tracing::debug!(
                asked = self.asked_again,
                "deltas wait for a version this follower lacks: asked the mapper for the whole map"
            );
        }
    }

    /// The next map version (a copy: the stream keeps its own to apply deltas to); `None` once the
    /// transport went away. It is the newest version the queued messages make (a subscriber that
    /// fell behind skips to it rather than copying each one). Cancel-safe: a version that changed
    /// is kept and returned, by this call or the next, and no message is lost when the call is
    /// dropped. Deltas that wait too long for their version make it ask for the whole map again
    /// (checked as each message arrives).
    pub async fn recv(&mut self) -> Option<OccupancyGrid> {
        loop {
            self.ask_again_if_stuck().await;
            let changed = tokio::select! {
                k = self.keyframes.recv() => self.follower.keyframe(k?),
                d = self.deltas.recv() => self.follower.delta(d?),
            };
            if changed {
                self.moved_on();
                self.drain_queued();
                return self.follower.map().cloned();
            }
        }
    }

    /// The newest map version among the messages already queued, without waiting; `None` if
    /// they brought no new version.
    pub fn try_recv(&mut self) -> Option<OccupancyGrid> {
        if self.drain_queued() {
            self.follower.map().cloned()
        } else {
            None
        }
    }

    /// Feeds the follower the messages already queued on both topics (at most [`DRAIN_MAX`], so
    /// a flood cannot hold the caller); `true` if the map changed.
    fn drain_queued(&mut self) -> bool {
        let mut changed = false;
        for _ in 0..DRAIN_MAX {
            if let Some(k) = self.keyframes.try_recv() {
                changed |= self.follower.keyframe(k);
            } else if let Some(d) = self.deltas.try_recv() {
                changed |= self.follower.delta(d);
            } else {
                break;
            }
        }
        if changed {
            self.moved_on();
        }
        changed
    }

    /// The follower's counters.
    pub fn stats(&self) -> FollowerStats {
        FollowerStats {
            asked_again: self.asked_again,
            ..self.follower.stats()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point2;
    use rand::{Rng, SeedableRng};
    use vantage_core::Cell;

    fn grid() -> CoreGrid {
        CoreGrid::new(40, 30, 0.05, Point2::new(-1.0, 0.5), Cell::Unknown)
    }

    /// Marks a random disc of cells at random states, like a scan around a random sensor, and
    /// returns the box it could have touched.
    fn scribble(g: &mut CoreGrid, rng: &mut rand_chacha::ChaCha8Rng) -> CellRect {
        let sensor = Point2::new(rng.gen_range(-1.2..1.2), rng.gen_range(0.3..2.2));
        let reach = rng.gen_range(0.0..0.4);
        let c = g.grid_from_map(sensor);
        for x in 0..g.size_x() {
            for y in 0..g.size_y() {
                let d = ((x as f64 - c.x).powi(2) + (y as f64 - c.y).powi(2)).sqrt();
                if d * g.resolution_m() <= reach && rng.gen_bool(0.3) {
                    g.set(
                        x,
                        y,
                        [Cell::Free, Cell::Occupied, Cell::Unknown][rng.gen_range(0..3)],
                    );
                }
            }
        }
        scan_box(g, sensor, reach)
    }

    /// A mapper's grid and sender after versions 1..=`last` (stamped `stamp(seq)`, sim seconds),
    /// and a follower that took every one of them.
    fn followed_mapper(
        rng: &mut rand_chacha::ChaCha8Rng,
        last: u64,
        stamp: impl Fn(u64) -> f64,
    ) -> (CoreGrid, DeltaSender, MapFollower) {
        let mut g = grid();
        let mut sender = DeltaSender::new(&g, "tb3", 0, 0.0);
        let mut f = MapFollower::default();
        assert!(f.keyframe(sender.keyframe().clone()));
        for seq in 1..=last {
            let rect = scribble(&mut g, rng);
            assert!(f.delta(sender.delta(&g, rect, seq, stamp(seq)).expect("delta")));
        }
        (g, sender, f)
    }

    #[test]
    fn deltas_rebuild_every_version_the_mapper_made() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut g = grid();
        let mut sender = DeltaSender::new(&g, "tb3", 0, 0.0);
        let mut follower = MapFollower::default();
        assert!(follower.keyframe(sender.keyframe().clone()));
        let mut changed_cells = 0;
        for seq in 1..=200 {
            let rect = scribble(&mut g, &mut rng);
            let d = sender
                .delta(&g, rect, seq, seq as f64 * 0.2)
                .expect("same grid");
            assert_eq!(d.base_seq, seq - 1);
            changed_cells += d.cells.len();
            assert!(follower.delta(d));
            let m = follower.map().expect("map");
            assert_eq!(m.header.seq, seq);
            assert_eq!(
                m.data,
                g.occupancy_row_major(),
                "version {seq} differs from the mapper's"
            );
        }
        assert!(
            changed_cells > 1000,
            "the scribbles changed {changed_cells} cells"
        );
        assert_eq!(follower.stats().deltas, 200);
        assert_eq!(follower.stats().gaps, 0);
    }

    #[test]
    fn deltas_out_of_order_wait_for_their_base_and_a_lost_one_waits_for_a_keyframe() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut g = grid();
        let mut sender = DeltaSender::new(&g, "tb3", 0, 0.0);
        let key0 = sender.keyframe().clone();
        let mut deltas = Vec::new();
        let mut truth = vec![g.occupancy_row_major()];
        for seq in 1..=6 {
            let rect = scribble(&mut g, &mut rng);
            deltas.push(sender.delta(&g, rect, seq, seq as f64).expect("delta"));
            truth.push(g.occupancy_row_major());
        }
        let key6 = sender.keyframe().clone();

        // Deltas before the first keyframe, and out of order: nothing shows until the base comes.
        let mut f = MapFollower::default();
        assert!(!f.delta(deltas[1].clone()));
        assert!(f.map().is_none());
        assert!(!f.delta(deltas[2].clone()));
        assert!(f.keyframe(key0.clone()));
        assert_eq!(f.map().expect("map").header.seq, 0, "1 has not come yet");
        assert!(f.delta(deltas[0].clone()));
        let m = f.map().expect("map");
        assert_eq!(
            (m.header.seq, &m.data),
            (3, &truth[3]),
            "1, then the waiting 2 and 3"
        );

        // A delta lost: the follower stays on its last whole version, then the keyframe mends it.
        assert!(!f.delta(deltas[4].clone()));
        assert!(!f.delta(deltas[5].clone()));
        assert_eq!(f.map().expect("map").data, truth[3]);
        assert!(f.keyframe(key6.clone()));
        let m = f.map().expect("map");
        assert_eq!((m.header.seq, &m.data), (6, &truth[6]));
        assert_eq!(
            f.stats().gaps,
            2,
            "the two waiting deltas the keyframe passed"
        );

        // Old news is ignored: a keyframe and a delta older than the map.
        assert!(!f.keyframe(key0.clone()));
        assert!(!f.delta(deltas[0].clone()));
        assert_eq!(f.map().expect("map").data, truth[6]);
        assert_eq!(f.stats().stale, 2);

        // A mapper restarted without its snapshot counts from 1 again, stamped later: taken.
        let mut restarted = key0.clone();
        restarted.header.seq = 1;
        restarted.header.stamp = Stamp::sim(100.0);
        assert!(f.keyframe(restarted));
        assert_eq!(f.map().expect("map").header.seq, 1);

        // A delta on another grid never applies; that grid's keyframe replaces the map.
        let mut other = deltas[0].clone();
        other.info.width = 41;
        other.base_seq = 1;
        other.header.seq = 2;
        assert!(!f.delta(other));
        assert_eq!(f.map().expect("map").data, truth[0]);
        let wider = CoreGrid::new(41, 30, 0.05, Point2::new(-1.0, 0.5), Cell::Free);
        let mut wide_sender = DeltaSender::new(&wider, "tb3", 1, 101.0);
        assert!(
            f.keyframe(wide_sender.keyframe().clone()),
            "another grid replaces the map"
        );
        let m = f.map().expect("map");
        assert_eq!(
            (m.info.width, &m.data),
            (41, &wider.occupancy_row_major()),
            "the waiting delta names seq 1 on this grid, but another version of it: not applied"
        );
        // A delta going backward on the new grid (seq 0 after 1) changes nothing.
        let all = CellRect {
            x0: 0,
            y0: 0,
            w: 41,
            h: 30,
        };
        let mut back = wide_sender.delta(&wider, all, 2, 102.0).expect("delta");
        back.header.seq = 0;
        assert!(!f.delta(back));
        assert_eq!(f.map().expect("map").header.seq, 1);
    }

    #[test]
    fn every_scan_sends_a_delta_and_every_nth_the_whole_map_rebuilt_from_the_grid() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut g = grid();
        let mut sender = DeltaSender::new(&g, "tb3", 0, 0.0);
        let (mut keyframes, mut deltas) = (Vec::new(), Vec::new());
        let mut truth = vec![g.occupancy_row_major()];
        let mut at_keyframe_8 = None;
        for seq in 1..=9u64 {
            let rect = scribble(&mut g, &mut rng);
            truth.push(g.occupancy_row_major());
            let out = sender.after_scan(&g, rect, seq, seq as f64, 4);
            let d = out.delta.expect("same grid: a delta every scan");
            assert_eq!((d.base_seq, d.header.seq), (seq - 1, seq));
            deltas.push(d);
            if out.keyframe {
                keyframes.push(seq);
                assert_eq!(sender.keyframe().data, truth[seq as usize]);
                if seq == 8 {
                    at_keyframe_8 = Some(sender.keyframe().clone());
                }
            }
        }
        assert_eq!(keyframes, [1, 4, 8], "the first scan, then every 4th");
        assert_eq!(sender.missed_cells(), 0);

        // A follower that lost every keyframe but the first follows on the deltas alone...
        let mut on_deltas = MapFollower::default();
        assert!(on_deltas.keyframe(DeltaSender::new(&grid(), "tb3", 0, 0.0).keyframe().clone()));
        for d in &deltas {
            assert!(on_deltas.delta(d.clone()));
        }
        assert_eq!(on_deltas.map().expect("map").data, truth[9]);
        // ... and one that joins at keyframe 8 needs only delta 9 (the older ones are stale).
        let mut late = MapFollower::default();
        assert!(late.keyframe(at_keyframe_8.expect("keyframe 8")));
        for d in &deltas {
            late.delta(d.clone());
        }
        assert_eq!(late.map().expect("map").data, truth[9]);
        assert_eq!(late.stats().stale, 8);

        // A box that missed a changed cell: the next keyframe carries it, and counts it.
        let flip = |c: Cell| {
            if c == Cell::Occupied {
                Cell::Free
            } else {
                Cell::Occupied
            }
        };
        g.set(0, 0, flip(g.get(0, 0)));
        g.set(39, 29, flip(g.get(39, 29)));
        let nowhere = CellRect {
            x0: 0,
            y0: 0,
            w: 0,
            h: 0,
        };
        let out = sender.after_scan(&g, nowhere, 10, 10.0, 5);
        assert!(out.keyframe);
        assert_eq!(sender.keyframe().data, g.occupancy_row_major());
        assert_eq!(sender.missed_cells(), 2);
        // The keyframe scan's delta carries them too: a follower on deltas is mended as well.
        assert!(on_deltas.delta(out.delta.expect("delta")));
        assert!(
            !on_deltas.keyframe(sender.keyframe().clone()),
            "the same version"
        );
        assert_eq!(on_deltas.map().expect("map").data, g.occupancy_row_major());
    }

    #[test]
    fn a_restarted_mappers_versions_never_take_the_old_mappers_waiting_deltas() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut g, mut old, mut f) = followed_mapper(&mut rng, 4, |seq| seq as f64);
        // The old mapper's deltas 6 and 7 wait for a 5 that never comes (it crashed).
        scribble(&mut g, &mut rng);
        for seq in 6..=7 {
            let rect = scribble(&mut g, &mut rng);
            let mut d = old.delta(&g, rect, seq, seq as f64).expect("delta");
            d.base_seq = seq - 1;
            d.base_stamp = Stamp::sim((seq - 1) as f64);
            assert!(!f.delta(d));
        }
        // A new mapper, no snapshot, counts from 1 again, later; its 5→6 must not pull in the old 6→7.
        let mut fresh_grid = grid();
        let mut new = DeltaSender::new(&fresh_grid, "tb3", 1, 100.0);
        assert!(f.keyframe(new.keyframe().clone()));
        for seq in 2..=6 {
            let rect = scribble(&mut fresh_grid, &mut rng);
            assert!(f.delta(
                new.delta(&fresh_grid, rect, seq, 100.0 + seq as f64)
                    .expect("delta")
            ));
        }
        let m = f.map().expect("map");
        assert_eq!(
            (m.header.seq, &m.data),
            (6, &fresh_grid.occupancy_row_major()),
            "the old mapper's 6→7 waits on a version 6 this mapper never made"
        );
        assert_eq!(
            f.stats().gaps,
            1,
            "the old 5→6, passed by the new 6; the old 6→7 (later in seq) still waits, on a 6 this mapper never made"
        );
    }

    #[test]
    fn a_mapper_restored_from_an_older_snapshot_never_mixes_its_versions_with_the_old_ones() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let (mut g, mut old, mut f) = followed_mapper(&mut rng, 3, |seq| seq as f64);
        let mut restored = g.clone();
        for seq in 4..=6 {
            let rect = scribble(&mut g, &mut rng);
            assert!(f.delta(old.delta(&g, rect, seq, seq as f64).expect("delta")));
        }
        let old_map = f.map().expect("map").data.clone();
        // Restored at version 3 (its journal lost 4..=6), it fuses new scans, stamped later, as
        // versions 4, 5, 6, ...: its restored map, sent at start, is older than the follower's 6.
        let mut new = DeltaSender::new(&restored, "tb3", 3, 3.0);
        assert!(!f.keyframe(new.keyframe().clone()), "an older version");
        // Its first scan is a keyframe scan: the delta (from its own 3) waits, the keyframe (4,
        // stamped later than the old 6) replaces the map and passes that delta.
        let rect = scribble(&mut restored, &mut rng);
        let out = new.after_scan(&restored, rect, 4, 54.0, 10);
        assert!(out.keyframe, "a sender's first scan sends the whole map");
        assert!(
            !f.delta(out.delta.expect("delta")),
            "its base is the restored 3"
        );
        assert_eq!(f.map().expect("map").data, old_map, "not mixed");
        assert!(
            f.keyframe(new.keyframe().clone()),
            "the restarted mapper's 4"
        );
        for seq in 5..=9u64 {
            let rect = scribble(&mut restored, &mut rng);
            let out = new.after_scan(&restored, rect, seq, 50.0 + seq as f64, 10);
            assert!(!out.keyframe);
            assert!(f.delta(out.delta.expect("delta")), "version {seq}");
        }
        let m = f.map().expect("map");
        assert_eq!(
            (m.header.seq, &m.data),
            (9, &restored.occupancy_row_major())
        );
        assert_eq!(
            f.stats().gaps,
            1,
            "version 4's delta, passed by its keyframe"
        );
        // The old mapper's last keyframe (6), late, is earlier in both than version 9: ignored.
        assert!(!f.keyframe(old.keyframe().clone()));
        assert_eq!(f.map().expect("map").header.seq, 9);
    }

    /// A resumed run starts the sim clock again: the restored mapper's versions are later in
    /// `seq` and earlier in stamp than the map a follower held; they are taken, and a keyframe of
    /// the dead mapper that comes after them is taken only until the next keyframe.
    #[test]
    fn a_resumed_runs_mapper_whose_clock_started_again_is_followed() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let (mut g, old, mut f) = followed_mapper(&mut rng, 5, |seq| 100.0 * seq as f64);
        let dead_keyframe = old.keyframe().clone();
        // Restored at 5 (stamped 500 s), its scans stamped from 0.2 s on.
        let mut resumed = DeltaSender::new(&g, "tb3", 5, 500.0);
        assert!(!f.keyframe(resumed.keyframe().clone()), "the version held");
        let rect = scribble(&mut g, &mut rng);
        let out = resumed.after_scan(&g, rect, 6, 0.2, 10);
        assert!(out.keyframe);
        let delta_6 = out.delta.expect("delta");
        assert!(f.keyframe(resumed.keyframe().clone()), "6: later in seq");
        assert!(!f.delta(delta_6), "already made by its keyframe");
        for seq in 7..=9u64 {
            let rect = scribble(&mut g, &mut rng);
            let out = resumed.after_scan(&g, rect, seq, 0.2 * (seq - 5) as f64, 10);
            assert!(f.delta(out.delta.expect("delta")), "version {seq}");
        }
        assert_eq!(f.map().expect("map").data, g.occupancy_row_major());
        // A late keyframe of the dead process, earlier in seq but later in stamp, is taken...
        assert!(f.keyframe(dead_keyframe));
        assert_eq!(f.map().expect("map").header.seq, 5);
        // ... until the resumed mapper's next keyframe, later in seq.
        let rect = scribble(&mut g, &mut rng);
        let out = resumed.after_scan(&g, rect, 10, 1.0, 10);
        assert!(out.keyframe);
        assert!(f.keyframe(resumed.keyframe().clone()));
        let m = f.map().expect("map");
        assert_eq!((m.header.seq, &m.data), (10, &g.occupancy_row_major()));
    }

    /// A mapper restarted without its map counts from 1 again, stamped later than the old one's
    /// map: its deltas, taken before its first keyframe (the two topics arrive in any order),
    /// wait for it instead of being dropped as old.
    #[test]
    fn a_restarted_mappers_early_deltas_wait_for_its_first_keyframe() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let (_, _, mut f) = followed_mapper(&mut rng, 5, |seq| seq as f64);
        let mut fresh = grid();
        let mut new = DeltaSender::new(&fresh, "tb3", 0, 0.0);
        let rect = scribble(&mut fresh, &mut rng);
        let first = new.after_scan(&fresh, rect, 1, 101.0, 25);
        assert!(first.keyframe);
        let keyframe_1 = new.keyframe().clone();
        let rect = scribble(&mut fresh, &mut rng);
        let second = new.after_scan(&fresh, rect, 2, 102.0, 25);
        assert!(!second.keyframe);
        assert!(!f.delta(second.delta.expect("delta")), "1→2 waits for 1");
        assert!(
            !f.delta(first.delta.expect("delta")),
            "0→1 waits: its 0 is not the old 0"
        );
        assert_eq!(
            f.map().expect("map").header.seq,
            5,
            "still the old mapper's"
        );
        assert!(f.keyframe(keyframe_1), "stamped later than the old 5");
        let m = f.map().expect("map");
        assert_eq!(
            (m.header.seq, &m.data),
            (2, &fresh.occupancy_row_major()),
            "the waiting 1→2 applied"
        );
        assert_eq!(
            f.stats().stale,
            0,
            "no delta of the new mapper dropped as old"
        );
        assert_eq!(f.stats().gaps, 1, "0→1, passed by keyframe 1");
    }

    #[test]
    fn a_delta_that_does_not_step_forward_is_refused() {
        let g = grid();
        let mut sender = DeltaSender::new(&g, "tb3", 0, 0.0);
        let mut f = MapFollower::default();
        assert!(f.keyframe(sender.keyframe().clone()));
        let all = CellRect {
            x0: 0,
            y0: 0,
            w: 40,
            h: 30,
        };
        let mut d = sender.delta(&g, all, 1, 0.2).expect("delta");
        d.header.seq = 0;
        assert!(!f.delta(d));
        assert_eq!(f.map().expect("map").header.seq, 0);
        assert_eq!(f.stats().stale, 1);
    }

    #[tokio::test(flavor = "current_thread")]
    async fn a_map_stream_on_the_bus_hands_out_the_newest_whole_map() {
        let hub = vantage_bus::MemoryHub::new();
        let bus = Bus::in_memory("tb3", "test", &hub).expect("bus");
        let mut stream = MapStream::subscribe(&bus).await.expect("subscribe");
        let keys = bus.publisher(topics::MAP).await.expect("publisher");
        let deltas = bus.publisher(topics::MAP_DELTA).await.expect("publisher");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let mut g = grid();
        let mut sender = DeltaSender::new(&g, "tb3", 0, 0.0);
        keys.publish(sender.keyframe()).expect("publish");
        for seq in 1..=3 {
            let rect = scribble(&mut g, &mut rng);
            deltas
                .publish(&sender.delta(&g, rect, seq, seq as f64).expect("delta"))
                .expect("publish");
        }
        // One call: the keyframe, then the three queued deltas, handed out as version 3.
        let m = tokio::time::timeout(std::time::Duration::from_secs(5), stream.recv())
            .await
            .expect("a map within 5 s")
            .expect("bus open");
        assert_eq!((m.header.seq, &m.data), (3, &g.occupancy_row_major()));
        assert!(stream.try_recv().is_none(), "nothing newer queued");
        assert_eq!(stream.stats().deltas, 3);
    }

    /// The mapper's side of a memory bus (its watch of followers, its keyframe and delta
    /// publishers) and a stream of node `frontier` that joined it.
    async fn mapper_side_and_stream() -> (
        vantage_bus::AliveWatch,
        vantage_bus::Publisher<OccupancyGrid>,
        vantage_bus::Publisher<OccupancyGridDelta>,
        MapStream,
    ) {
        let hub = vantage_bus::MemoryHub::new();
        let mapper = Bus::in_memory("tb3", "mapper", &hub).expect("bus");
        let joins = mapper.watch_followers(topics::MAP).await.expect("watch");
        let keys = mapper.publisher(topics::MAP).await.expect("publisher");
        let deltas = mapper
            .publisher(topics::MAP_DELTA)
            .await
            .expect("publisher");
        let bus = Bus::in_memory("tb3", "frontier", &hub).expect("bus");
        let stream = MapStream::subscribe(&bus).await.expect("subscribe");
        (joins, keys, deltas, stream)
    }

    /// A stream that lost a delta holds the ones after it and, once they have waited
    /// `ASK_AGAIN_AFTER`, declares its follower token anew: the mapper's side (here the test, as
    /// the mapper does) sees a join and sends the whole map, and the stream is back on the newest
    /// version without waiting for the periodic keyframe.
    #[tokio::test(flavor = "current_thread")]
    async fn a_stream_that_lost_a_delta_asks_again_for_the_whole_map() {
        use std::time::{Duration, Instant};
        let (mut joins, keys, deltas, mut stream) = mapper_side_and_stream().await;
        let came = joins.try_recv().expect("the stream's join");
        assert_eq!((came.name.as_str(), came.alive), ("frontier", true));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut g = grid();
        let mut sender = DeltaSender::new(&g, "tb3", 0, 0.0);
        keys.publish(sender.keyframe()).expect("publish");
        let mut next_delta = |seq: u64| {
            let rect = scribble(&mut g, &mut rng);
            sender.delta(&g, rect, seq, seq as f64).expect("delta")
        };
        deltas.publish(&next_delta(1)).expect("publish");
        let m = stream.recv().await.expect("bus open");
        assert_eq!(m.header.seq, 1);
        // Long after the join: the wait is counted from the first delta that cannot apply.
        tokio::time::sleep(ASK_AGAIN_AFTER + Duration::from_millis(100)).await;
        let _lost = next_delta(2);
        // Deltas every 100 ms, none of which applies, until the stream asks again.
        let started = Instant::now();
        let mut seq = 3;
        let asked_after = loop {
            deltas.publish(&next_delta(seq)).expect("publish");
            seq += 1;
            let got = tokio::time::timeout(Duration::from_millis(100), stream.recv()).await;
            assert!(got.is_err(), "a version without its base: {got:?}");
            if let Some(c) = joins.try_recv() {
                assert_eq!(
                    (c.name.as_str(), c.alive),
                    ("frontier", false),
                    "withdrawn first"
                );
                let c = joins.try_recv().expect("declared again");
                assert_eq!((c.name.as_str(), c.alive), ("frontier", true));
                break started.elapsed();
            }
            assert!(
                started.elapsed() < Duration::from_secs(5),
                "the stream never asked again"
            );
        };
        assert!(
            asked_after >= ASK_AGAIN_AFTER,
            "asked after {asked_after:?}"
        );
        assert_eq!(stream.stats().asked_again, 1);
        // The mapper answers with the whole map: the stream has the newest version.
        keys.publish(sender.keyframe()).expect("publish");
        let m = tokio::time::timeout(Duration::from_secs(2), stream.recv())
            .await
            .expect("the whole map")
            .expect("bus open");
        assert_eq!((m.header.seq, &m.data), (seq - 1, &g.occupancy_row_major()));
    }

    /// A delta that can never apply (here one of another grid) waits in the buffer, but while the
    /// map moves on by the mapper's deltas the stream does not ask for the whole map: it asks only
    /// when no version comes. And a stream that stays stuck asks less and less often.
    #[tokio::test(flavor = "current_thread")]
    async fn a_stray_delta_does_not_make_a_moving_stream_ask_and_a_stuck_one_backs_off() {
        use std::time::{Duration, Instant};
        let (mut joins, keys, deltas, mut stream) = mapper_side_and_stream().await;
        while joins.try_recv().is_some() {}
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        let mut g = grid();
        let mut sender = DeltaSender::new(&g, "tb3", 0, 0.0);
        keys.publish(sender.keyframe()).expect("publish");
        // A delta of another grid, far ahead: it never follows this map and is never passed.
        let other = CoreGrid::new(8, 8, 0.2, Point2::origin(), Cell::Unknown);
        let mut stray = DeltaSender::new(&other, "tb3", 0, 0.0)
            .delta(&other, CellRect::whole(8, 8), 1_000_000, 1e6)
            .expect("delta");
        stray.base_seq = 999_999;
        deltas.publish(&stray).expect("publish");
        let mut seq = 1;
        let started = Instant::now();
        while started.elapsed() < Duration::from_millis(1500) {
            let rect = scribble(&mut g, &mut rng);
            deltas
                .publish(&sender.delta(&g, rect, seq, seq as f64).expect("delta"))
                .expect("publish");
            seq += 1;
            let m = tokio::time::timeout(Duration::from_secs(2), stream.recv())
                .await
                .expect("a version")
                .expect("bus open");
            assert_eq!(m.header.seq, seq - 1);
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        assert!(stream.follower.waiting(), "the stray delta waits");
        assert_eq!(
            stream.stats().asked_again,
            0,
            "asked while the map moved on"
        );
        assert!(joins.try_recv().is_none(), "a join while the map moved on");
        // Now a lost delta and no keyframe: asks at ≥ 0.5 s, then ≥ 1 s after it.
        let rect = scribble(&mut g, &mut rng);
        let _lost = sender.delta(&g, rect, seq, seq as f64).expect("delta");
        seq += 1;
        let mut asks = Vec::new();
        let stuck = Instant::now();
        while asks.len() < 2 {
            let rect = scribble(&mut g, &mut rng);
            deltas
                .publish(&sender.delta(&g, rect, seq, seq as f64).expect("delta"))
                .expect("publish");
            seq += 1;
            let got = tokio::time::timeout(Duration::from_millis(100), stream.recv()).await;
            assert!(got.is_err(), "a version without its base");
            while let Some(c) = joins.try_recv() {
                if c.alive {
                    asks.push(stuck.elapsed());
                }
            }
            assert!(stuck.elapsed() < Duration::from_secs(10), "asks: {asks:?}");
        }
        assert!(asks[0] >= ASK_AGAIN_AFTER, "{asks:?}");
        assert!(
            asks[1] - asks[0] >= 2 * ASK_AGAIN_AFTER,
            "no back-off: {asks:?}"
        );
        assert_eq!(stream.stats().asked_again, 2);
    }

    #[test]
    fn the_waiting_deltas_are_bounded() {
        let g = grid();
        let mut sender = DeltaSender::new(&g, "tb3", 0, 0.0);
        let mut f = MapFollower::default();
        for seq in 2..(AHEAD_MAX as u64 + 12) {
            let full = CellRect {
                x0: 0,
                y0: 0,
                w: 40,
                h: 30,
            };
            let mut d = sender.delta(&g, full, seq, 0.0).expect("delta");
            d.base_seq = seq - 1;
            f.delta(d);
        }
        assert!(f.map().is_none());
        assert_eq!(f.stats().gaps, 10);

        // And by cells: two big deltas fit, a third drops the oldest; one too big is not kept.
        let mut f = MapFollower::default();
        let mut big = |seq: u64| {
            let mut d = sender
                .delta(
                    &g,
                    CellRect {
                        x0: 0,
                        y0: 0,
                        w: 0,
                        h: 0,
                    },
                    seq,
                    0.0,
                )
                .expect("delta");
            d.cells = vec![CellChange { index: 0, value: 0 }; AHEAD_MAX_CELLS / 2];
            d
        };
        let (mut s1, mut s2, mut s3) = (big(100), big(101), big(102));
        s1.base_seq = 90;
        s2.base_seq = 91;
        s3.base_seq = 92;
        f.delta(s1);
        f.delta(s2);
        assert_eq!(f.stats().gaps, 0);
        f.delta(s3);
        assert_eq!(f.stats().gaps, 1);
        let mut huge = big(103);
        huge.cells
            .resize(AHEAD_MAX_CELLS + 1, CellChange { index: 0, value: 0 });
        f.delta(huge);
        assert_eq!(f.stats().gaps, 2);
        assert_eq!(f.ahead.len(), 2);
    }

    #[test]
    fn a_scan_box_holds_the_scans_reach_and_clips_to_the_grid() {
        let g = grid();
        // Sensor at the cell (20, 10) centre; 0.3 m = 6 cells, + 2 of margin.
        let c = g.map_pose_from_grid(&vantage_core::GridPose::new(Point2::new(20.0, 10.0), 0.0));
        let b = scan_box(&g, Point2::from(c.translation.vector), 0.3);
        // Cells 12..=28 and 2..=18 at least (a cell more where rounding puts the centre a hair off).
        assert!(b.x0 <= 12 && b.x0 + b.w >= 29 && b.w <= 18, "{b:?}");
        assert!(b.y0 <= 2 && b.y0 + b.h >= 19 && b.h <= 18, "{b:?}");
        let corner = scan_box(&g, Point2::new(-1.0, 0.5), 10.0);
        assert_eq!((corner.x0, corner.y0, corner.w, corner.h), (0, 0, 40, 30));
        let nan = scan_box(&g, Point2::new(f64::NAN, 0.5), 0.3);
        assert_eq!((nan.w, nan.h), (40, 30));
        let far = scan_box(&g, Point2::new(100.0, 100.0), 0.3);
        assert_eq!((far.w, far.h), (0, 0), "off the grid: nothing to compare");
    }

    #[test]
    fn a_resized_grid_is_a_keyframe_not_a_delta() {
        let g = grid();
        let mut sender = DeltaSender::new(&g, "tb3", 0, 0.0);
        let bigger = CoreGrid::new(50, 30, 0.05, Point2::new(-1.0, 0.5), Cell::Free);
        let all = CellRect {
            x0: 0,
            y0: 0,
            w: 50,
            h: 30,
        };
        assert!(sender.delta(&bigger, all, 1, 0.2).is_none());
        assert_eq!(sender.keyframe().info.width, 50);
        assert_eq!(sender.keyframe().data, bigger.occupancy_row_major());
        assert_eq!(sender.keyframe().header.seq, 1);
    }
}
