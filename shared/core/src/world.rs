//! Ground-truth worlds: the *Maze* and *Cluttered* generators of docs/original-code.md §1 (seeded), start poses
//! with the safety margin (§1.5), and the explorable area.

use crate::frontier::{component_4, dilate_cross};
use crate::grid::{Cell, GridPose, OccupancyGrid};
use crate::CoreError;
use nalgebra::Point2;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// A ground-truth world: a grid of free and occupied cells (no unknown) and a name.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct World {
    /// Human-readable name (`maze-seed-3`, `demo_maze`, a file name).
    pub name: String,
    /// Ground truth; unknown cells of a loaded map are stored as occupied (never traversable).
    pub truth: OccupancyGrid,
}

/// Parameters of the *Maze* generator (docs/original-code.md §1.3; the experiments use these defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MazeParams {
    /// World edge length (m); the grid has `floor(size/res)` cells per side.
    pub world_size_m: f64,
    /// Cell size (m).
    pub resolution_m: f64,
    /// Inclusive range of the number of walls.
    pub n_walls: (u32, u32),
    /// Wall thickness (m).
    pub wall_thickness_m: f64,
    /// Inclusive range of wall lengths (whole metres).
    pub wall_length_m: (u32, u32),
    /// Lattice spacing of wall seeds (m).
    pub wall_spacing_m: f64,
}

impl Default for MazeParams {
    fn default() -> Self {
        Self {
            world_size_m: 50.0,
            resolution_m: 0.2,
            n_walls: (100, 200),
            wall_thickness_m: 0.5,
            wall_length_m: (30, 45),
            wall_spacing_m: 5.0,
        }
    }
}

/// Parameters of the *Cluttered* (cubes and spheres) generator; defaults are the experiment's overrides
/// (`explore_worlds.py`: 10–30 cubes and spheres, sides 1–8 m, radii 1–4 m).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClutteredParams {
    /// World edge length (m).
    pub world_size_m: f64,
    /// Cell size (m).
    pub resolution_m: f64,
    /// Inclusive range of the number of cubes.
    pub n_cubes: (u32, u32),
    /// Inclusive range of the number of spheres (discs).
    pub n_spheres: (u32, u32),
    /// Range of cube side lengths (m).
    pub cube_side_m: (f64, f64),
    /// Range of sphere radii (m).
    pub sphere_radius_m: (f64, f64),
}

impl Default for ClutteredParams {
    fn default() -> Self {
        Self {
            world_size_m: 50.0,
            resolution_m: 0.2,
            n_cubes: (10, 30),
            n_spheres: (10, 30),
            cube_side_m: (1.0, 8.0),
            sphere_radius_m: (1.0, 4.0),
        }
    }
}

/// Parameters of the *Building* generator: an office floor as a SLAM map shows one — a corridor
/// across the middle, rooms of random widths on both sides, a door from each room to the corridor
/// and some between neighbouring rooms, thin walls, 0.05 m cells. Not the paper's: a test bed for a
/// real robot's body (doors and corridors a disc must fit through).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BuildingParams {
    /// World edge length (m).
    pub world_size_m: f64,
    /// Cell size (m).
    pub resolution_m: f64,
    /// Corridor width (m).
    pub corridor_width_m: f64,
    /// Range of room widths along the corridor (m).
    pub room_width_m: (f64, f64),
    /// Wall thickness (m).
    pub wall_thickness_m: f64,
    /// Door width (m).
    pub door_width_m: f64,
    /// Probability of a door between two neighbouring rooms.
    pub neighbour_door_probability: f64,
}

impl Default for BuildingParams {
    fn default() -> Self {
        Self {
            world_size_m: 20.0,
            resolution_m: 0.05,
            corridor_width_m: 1.6,
            room_width_m: (3.0, 5.0),
            wall_thickness_m: 0.1,
            door_width_m: 0.9,
            neighbour_door_probability: 0.3,
        }
    }
}

/// An empty square world with an occupied border (the authors' `create_random_world`).
fn bordered_grid(world_size_m: f64, resolution_m: f64) -> Result<OccupancyGrid, CoreError> {
    if !(resolution_m.is_finite() && resolution_m > 0.0 && world_size_m.is_finite()) {
        return Err(CoreError::InvalidParameter(format!(
            "world size {world_size_m} m / resolution {resolution_m} m must be finite and positive"
        )));
    }
    let n = (world_size_m / resolution_m).floor() as usize;
    if n < 8 {
        return Err(CoreError::InvalidParameter(format!(
            "world of {world_size_m} m at {resolution_m} m/cell has only {n} cells per side (need ≥ 8)"
        )));
    }
    let mut g = OccupancyGrid::new(n, n, resolution_m, Point2::origin(), Cell::Free);
    for i in 0..n {
        g.set(i, 0, Cell::Occupied);
        g.set(i, n - 1, Cell::Occupied);
        g.set(0, i, Cell::Occupied);
        g.set(n - 1, i, Cell::Occupied);
    }
    Ok(g)
}

/// Sets the cells of the inclusive rectangle `[x0, x1] × [y0, y1]` occupied (clipped to the grid).
fn fill(g: &mut OccupancyGrid, x0: i64, y0: i64, x1: i64, y1: i64) {
    set_rect(g, x0, y0, x1, y1, Cell::Occupied);
}

/// Sets the cells of the inclusive rectangle free (a door), clipped to the grid.
fn fill_free(g: &mut OccupancyGrid, x0: i64, y0: i64, x1: i64, y1: i64) {
    set_rect(g, x0, y0, x1, y1, Cell::Free);
}

fn set_rect(g: &mut OccupancyGrid, x0: i64, y0: i64, x1: i64, y1: i64, c: Cell) {
    for x in x0.max(0)..=x1.min(g.size_x() as i64 - 1) {
        for y in y0.max(0)..=y1.min(g.size_y() as i64 - 1) {
            g.set(x as usize, y as usize, c);
        }
    }
}

/// Rooms along `[start, end)` (cells): inclusive `(x0, x1)` spans of widths drawn in
/// `[min_w, max_w]`, separated by walls of `wall` cells; a last room narrower than `min_w` is merged
/// into the one before.
fn room_bounds<R: Rng + ?Sized>(
    rng: &mut R,
    start: i64,
    end: i64,
    min_w: i64,
    max_w: i64,
    wall: i64,
) -> Vec<(i64, i64)> {
    let mut out: Vec<(i64, i64)> = Vec::new();
    let mut x = start;
    while x < end {
        let w = rng.gen_range(min_w..=max_w.max(min_w));
        let x1 = (x + w - 1).min(end - 1);
        if x1 - x + 1 < min_w {
            if let Some(last) = out.last_mut() {
                last.1 = end - 1;
                break;
            }
        }
        out.push((x, x1));
        x = x1 + 1 + wall;
    }
    out
}

fn check_range<T: PartialOrd + std::fmt::Debug>(name: &str, r: (T, T)) -> Result<(), CoreError> {
    if r.0 > r.1 {
        return Err(CoreError::InvalidParameter(format!(
            "{name}: lower bound {:?} exceeds upper bound {:?}",
            r.0, r.1
        )));
    }
    Ok(())
}

impl World {
    /// A seeded *Maze* world (docs/original-code.md §1.3): 2-voxel walls grown from a 25-voxel lattice until they
    /// hit an obstacle or reach their length.
    pub fn maze<R: Rng + ?Sized>(params: &MazeParams, rng: &mut R) -> Result<Self, CoreError> {
        check_range("n_walls", params.n_walls)?;
        check_range("wall_length_m", params.wall_length_m)?;
        let mut g = bordered_grid(params.world_size_m, params.resolution_m)?;
        let n = g.size_x();
        let max = n - 1;
        let thickness = (params.wall_thickness_m / params.resolution_m).floor() as usize;
        let spacing = ((params.wall_spacing_m / params.resolution_m).floor() as usize).max(1);
        let n_walls = rng.gen_range(params.n_walls.0..=params.n_walls.1);
        for _ in 0..n_walls {
            let x = rng.gen_range(0..=max) / spacing * spacing;
            let y = rng.gen_range(0..=max) / spacing * spacing;
            let direction = rng.gen_range(0..=3u8);
            let j_max = rng.gen_range(params.wall_length_m.0..=params.wall_length_m.1) as f64
                / params.resolution_m;
            let mut j = 0usize;
            loop {
                let (cx, cy) = match direction {
                    0 => (x as i64 + j as i64, y as i64),
                    1 => (x as i64 - j as i64, y as i64),
                    2 => (x as i64, y as i64 + j as i64),
                    _ => (x as i64, y as i64 - j as i64),
                };
                if (j as f64) >= j_max || g.get_checked(cx, cy) != Some(Cell::Free) {
                    break;
                }
                let (cx, cy) = (cx as usize, cy as usize);
                if direction < 2 {
                    for yy in cy..(cy + thickness).min(max) {
                        g.set(cx, yy, Cell::Occupied);
                    }
                } else {
                    for xx in cx..(cx + thickness).min(max) {
                        g.set(xx, cy, Cell::Occupied);
                    }
                }
                j += 1;
            }
        }
        Ok(Self {
            name: "maze".into(),
            truth: g,
        })
    }

    /// A seeded *Cluttered* world (docs/original-code.md §1.4): discs first, then axis-aligned boxes.
    pub fn cluttered<R: Rng + ?Sized>(
        params: &ClutteredParams,
        rng: &mut R,
    ) -> Result<Self, CoreError> {
        check_range("n_cubes", params.n_cubes)?;
        check_range("n_spheres", params.n_spheres)?;
        check_range("cube_side_m", params.cube_side_m)?;
        check_range("sphere_radius_m", params.sphere_radius_m)?;
        let mut g = bordered_grid(params.world_size_m, params.resolution_m)?;
        let n = g.size_x();
        let max = n - 1;
        let n_spheres = rng.gen_range(params.n_spheres.0..=params.n_spheres.1);
        let n_cubes = rng.gen_range(params.n_cubes.0..=params.n_cubes.1);
        for _ in 0..n_spheres {
            let cx = rng.gen_range(0..=max) as f64;
            let cy = rng.gen_range(0..=max) as f64;
            let (lo, hi) = params.sphere_radius_m;
            let r = if hi > lo { rng.gen_range(lo..hi) } else { lo } / params.resolution_m;
            let (x0, x1) = (
                (cx - r).floor().max(0.0) as usize,
                ((cx + r).ceil() as usize).min(max),
            );
            let (y0, y1) = (
                (cy - r).floor().max(0.0) as usize,
                ((cy + r).ceil() as usize).min(max),
            );
            for i in x0..=x1 {
                for j in y0..=y1 {
                    let (di, dj) = (i as f64 - cx, j as f64 - cy);
                    if di * di + dj * dj < r * r {
                        g.set(i, j, Cell::Occupied);
                    }
                }
            }
        }
        let side_lo = (params.cube_side_m.0 / params.resolution_m).floor() as usize;
        let side_hi = (params.cube_side_m.1 / params.resolution_m).floor() as usize;
        for _ in 0..n_cubes {
            let x = rng.gen_range(0..=max);
            let y = rng.gen_range(0..=max);
            let x_len = rng.gen_range(side_lo..=side_hi);
            let y_len = rng.gen_range(side_lo..=side_hi);
            for i in x..(x + x_len).min(max) {
                for j in y..(y + y_len).min(max) {
                    g.set(i, j, Cell::Occupied);
                }
            }
        }
        Ok(Self {
            name: "cluttered".into(),
            truth: g,
        })
    }

    /// A seeded *Building* world ([`BuildingParams`]): border walls of the wall thickness, a
    /// corridor along x through the middle, and on each side rooms whose widths are drawn from
    /// `room_width_m` (the last one takes what is left, merged into its neighbour when narrower than
    /// the range's lower end), each with a door of `door_width_m` onto the corridor at a random place
    /// and, with `neighbour_door_probability`, one into the next room.
    pub fn building<R: Rng + ?Sized>(
        params: &BuildingParams,
        rng: &mut R,
    ) -> Result<Self, CoreError> {
        check_range("room_width_m", params.room_width_m)?;
        let p = params;
        let lengths = [
            ("corridor_width_m", p.corridor_width_m),
            ("wall_thickness_m", p.wall_thickness_m),
            ("door_width_m", p.door_width_m),
            ("room_width_m", p.room_width_m.0),
            ("room_width_m", p.room_width_m.1),
        ];
        for (key, v) in lengths {
            if !(v.is_finite() && v > 0.0 && v <= p.world_size_m) {
                return Err(CoreError::InvalidParameter(format!(
                    "building `{key}` must be finite, > 0 and at most the world's {} m, got {v}",
                    p.world_size_m
                )));
            }
        }
        if !(0.0..=1.0).contains(&p.neighbour_door_probability) {
            return Err(CoreError::InvalidParameter(format!(
                "building `neighbour_door_probability` must be in [0, 1], got {}",
                p.neighbour_door_probability
            )));
        }
        if p.door_width_m + 2.0 * p.wall_thickness_m >= p.room_width_m.0 {
            return Err(CoreError::InvalidParameter(format!(
                "building doors of {} m do not fit rooms of {} m",
                p.door_width_m, p.room_width_m.0
            )));
        }
        let mut g = bordered_grid(p.world_size_m, p.resolution_m)?;
        let n = g.size_x() as i64;
        let cells = |m: f64| (m / p.resolution_m).round().max(1.0) as i64;
        let t = cells(p.wall_thickness_m);
        // Thicken the border to the wall thickness.
        fill(&mut g, 0, 0, n - 1, t - 1);
        fill(&mut g, 0, n - t, n - 1, n - 1);
        fill(&mut g, 0, 0, t - 1, n - 1);
        fill(&mut g, n - t, 0, n - 1, n - 1);
        let half = cells(p.corridor_width_m) / 2;
        let (c_lo, c_hi) = (n / 2 - half, n / 2 + half);
        if c_lo - t <= t + cells(p.door_width_m) || c_hi + t >= n - t - cells(p.door_width_m) {
            return Err(CoreError::InvalidParameter(format!(
                "a {} m building has no room beside a {} m corridor",
                p.world_size_m, p.corridor_width_m
            )));
        }
        let door = cells(p.door_width_m);
        // Each side: the wall along the corridor, then the rooms' walls across.
        for (wall_y, room_y) in [
            (c_lo - t, (t, c_lo - t - 1)),
            (c_hi + 1, (c_hi + 1 + t, n - t - 1)),
        ] {
            fill(&mut g, t, wall_y, n - t - 1, wall_y + t - 1);
            let bounds = room_bounds(
                rng,
                t,
                n - t,
                cells(p.room_width_m.0),
                cells(p.room_width_m.1),
                t,
            );
            for (k, &(x0, x1)) in bounds.iter().enumerate() {
                // The door onto the corridor, anywhere along the room (clear of its walls).
                let dx = rng.gen_range(x0 + 1..=(x1 - door).max(x0 + 1));
                fill_free(&mut g, dx, wall_y, dx + door - 1, wall_y + t - 1);
                if let Some(&(next_x0, _)) = bounds.get(k + 1) {
                    // The wall to the next room, and maybe a door in it.
                    fill(&mut g, x1 + 1, room_y.0, next_x0 - 1, room_y.1);
                    if rng.gen_bool(p.neighbour_door_probability) {
                        let span = (room_y.1 - room_y.0 - door).max(1);
                        let dy = room_y.0 + 1 + rng.gen_range(0..span);
                        fill_free(
                            &mut g,
                            x1 + 1,
                            dy,
                            next_x0 - 1,
                            (dy + door - 1).min(room_y.1),
                        );
                    }
                }
            }
        }
        Ok(Self {
            name: "building".into(),
            truth: g,
        })
    }

    /// Draws a start pose (docs/original-code.md §1.5): a cell whose `2·offset`-wide square (rows
    /// `x − offset … x + offset − 1`) is free, `offset = int(margin / res)`, and a uniform yaw. Fails after
    /// `max_tries` draws with a clear error (a world with no free start).
    pub fn sample_start<R: Rng + ?Sized>(
        &self,
        safety_margin_m: f64,
        rng: &mut R,
        max_tries: usize,
    ) -> Result<GridPose, CoreError> {
        let g = &self.truth;
        let offset = (safety_margin_m / g.resolution_m()) as i64;
        for _ in 0..max_tries {
            let px = rng.gen_range(0..g.size_x()) as i64;
            let py = rng.gen_range(0..g.size_y()) as i64;
            if self.start_is_clear(px, py, offset) {
                let yaw = rng.gen_range(0.0..std::f64::consts::TAU);
                return Ok(GridPose::new(Point2::new(px as f64, py as f64), yaw));
            }
        }
        Err(CoreError::NoFreeStart {
            world: self.name.clone(),
            margin_m: safety_margin_m,
            tries: max_tries,
        })
    }

    fn start_is_clear(&self, px: i64, py: i64, offset: i64) -> bool {
        let g = &self.truth;
        if offset <= 0 {
            return g.get_checked(px, py) == Some(Cell::Free);
        }
        if px - offset < 0
            || py - offset < 0
            || px + offset > g.size_x() as i64 - 1
            || py + offset > g.size_y() as i64 - 1
        {
            return false;
        }
        (px - offset..px + offset).all(|x| {
            (py - offset..py + offset).all(|y| g.get(x as usize, y as usize) == Cell::Free)
        })
    }

    /// Start margins (m) tried in turn by [`World::draw_start`]: the experiments' 2 m first, then
    /// less for small maps.
    pub const START_MARGINS_M: [f64; 4] = [2.0, 1.0, 0.5, 0.0];

    /// Draws a start pose with the largest free margin of [`World::START_MARGINS_M`] that the world
    /// allows (200 000 draws each); an error when not even one free cell is found.
    pub fn draw_start<R: Rng + ?Sized>(&self, rng: &mut R) -> Result<GridPose, CoreError> {
        let mut last = None;
        for margin in Self::START_MARGINS_M {
            match self.sample_start(margin, rng, 200_000) {
                Ok(s) => return Ok(s),
                Err(e) => last = Some(e),
            }
        }
        Err(last.unwrap_or_else(|| CoreError::InvalidStart(format!("world `{}`", self.name))))
    }

    /// A ground truth from a ROS map_server map (`FILE.yaml` + image): unknown cells become walls
    /// (never traversable); named after the file stem. An error names the file when it is unreadable
    /// or has no free cell.
    pub fn from_map_file(path: &std::path::Path) -> Result<Self, CoreError> {
        let mut truth = crate::mapfile::load_map_yaml(path)?;
        for i in 0..truth.cells().len() {
            if truth.at(i) == Cell::Unknown {
                truth.set_at(i, Cell::Occupied);
            }
        }
        if truth.counts().free == 0 {
            return Err(CoreError::InvalidParameter(format!(
                "map {}: no free cell, nothing to explore",
                path.display()
            )));
        }
        let name = path.file_stem().map_or_else(
            || path.display().to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        Ok(Self { name, truth })
    }

    /// Checks that a start pose is on a free cell of the ground truth.
    pub fn check_start(&self, pose: &GridPose) -> Result<(), CoreError> {
        let (x, y) = (
            pose.position.x.round() as i64,
            pose.position.y.round() as i64,
        );
        match self.truth.get_checked(x, y) {
            Some(Cell::Free) if pose.position.x.is_finite() && pose.position.y.is_finite() => {
                Ok(())
            }
            Some(_) => Err(CoreError::InvalidStart(format!(
                "start cell ({x}, {y}) of world `{}` is not free",
                self.name
            ))),
            None => Err(CoreError::InvalidStart(format!(
                "start ({:.2}, {:.2}) voxels lies outside world `{}` ({} × {} cells)",
                pose.position.x,
                pose.position.y,
                self.name,
                self.truth.size_x(),
                self.truth.size_y()
            ))),
        }
    }

    /// Explorable area (cells): the 4-connected free component containing the start (floored, as the
    /// authors do), dilated once with the 4-neighbour cross so that bounding walls count.
    pub fn explorable_area(&self, start: &GridPose) -> usize {
        self.explorable_mask(start).iter().filter(|b| **b).count()
    }

    /// The cells of [`World::explorable_area`], x-major like the grid (all false when the start is
    /// not on a free cell).
    pub fn explorable_mask(&self, start: &GridPose) -> Vec<bool> {
        let g = &self.truth;
        let (sx, sy) = (start.position.x as i64, start.position.y as i64);
        if g.get_checked(sx, sy) != Some(Cell::Free) {
            return vec![false; g.cells().len()];
        }
        let free: Vec<bool> = g.cells().iter().map(|c| *c == Cell::Free).collect();
        let comp = component_4(&free, g.size_x(), g.size_y(), (sx as usize, sy as usize));
        dilate_cross(&comp, g.size_x(), g.size_y())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn maze_is_deterministic_per_seed_and_has_lattice_walls() {
        let p = MazeParams::default();
        let a = World::maze(&p, &mut ChaCha8Rng::seed_from_u64(3)).unwrap();
        let b = World::maze(&p, &mut ChaCha8Rng::seed_from_u64(3)).unwrap();
        let c = World::maze(&p, &mut ChaCha8Rng::seed_from_u64(4)).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.truth, c.truth);
        assert_eq!(a.truth.size_x(), 250);
        let counts = a.truth.counts();
        assert_eq!(counts.unknown, 0);
        // Border plus walls: thousands of occupied cells, most of the map free.
        assert!(
            counts.occupied > 996 + 1000 && counts.free > 40_000,
            "{counts:?}"
        );
    }

    #[test]
    fn cluttered_worlds_are_seeded_and_bordered() {
        let p = ClutteredParams::default();
        let a = World::cluttered(&p, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        let b = World::cluttered(&p, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.truth.get(0, 100), Cell::Occupied);
        assert_eq!(a.truth.get(249, 17), Cell::Occupied);
    }

    #[test]
    fn start_pose_respects_the_margin() {
        let w = World::maze(&MazeParams::default(), &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..20 {
            let s = w.sample_start(2.0, &mut rng, 100_000).unwrap();
            let (x, y) = (s.position.x as usize, s.position.y as usize);
            for i in x - 10..x + 10 {
                for j in y - 10..y + 10 {
                    assert_eq!(w.truth.get(i, j), Cell::Free);
                }
            }
        }
    }

    #[test]
    fn a_world_without_free_start_is_a_clear_error() {
        let mut w = World::maze(&MazeParams::default(), &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        w.truth = w.truth.like(Cell::Occupied);
        let e = w
            .sample_start(2.0, &mut ChaCha8Rng::seed_from_u64(1), 1000)
            .unwrap_err();
        assert!(matches!(e, CoreError::NoFreeStart { .. }));
        assert!(e.to_string().contains("no free start"), "{e}");
    }

    #[test]
    fn bad_generator_parameters_are_errors() {
        let p = MazeParams {
            n_walls: (5, 1),
            ..MazeParams::default()
        };
        assert!(World::maze(&p, &mut ChaCha8Rng::seed_from_u64(1)).is_err());
        let p = MazeParams {
            resolution_m: 0.0,
            ..MazeParams::default()
        };
        assert!(World::maze(&p, &mut ChaCha8Rng::seed_from_u64(1)).is_err());
    }

    #[test]
    fn a_building_is_an_office_floor_whose_rooms_all_connect() {
        let p = BuildingParams::default();
        for seed in 0..6 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let w = World::building(&p, &mut rng).expect("building");
            let g = &w.truth;
            assert_eq!((g.size_x(), g.resolution_m()), (400, 0.05));
            // The corridor along the middle is free, 1.6 m wide.
            assert!(
                (0..32).all(|dy| g.get(200, 184 + dy) == Cell::Free),
                "seed {seed}"
            );
            // Walls are 2 cells thick: the border, and the corridor's side walls (mostly wall,
            // with a door per room).
            assert_eq!((g.get(1, 200), g.get(2, 200)), (Cell::Occupied, Cell::Free));
            for y in [183usize, 217] {
                let wall = (0..400).filter(|&x| g.get(x, y) == Cell::Occupied).count();
                assert!(
                    wall > 300 && wall < 396,
                    "seed {seed}: corridor wall row {y}: {wall}"
                );
            }
            // Every free cell is reachable from the corridor: each room has its door.
            let free: Vec<bool> = g.cells().iter().map(|c| *c == Cell::Free).collect();
            let reach = crate::frontier::component_4(&free, 400, 400, (200, 200));
            let (n_free, n_reach) = (
                free.iter().filter(|f| **f).count(),
                reach.iter().filter(|f| **f).count(),
            );
            assert_eq!(n_free, n_reach, "seed {seed}: a room without a door");
            // There are rooms: across the lower and the upper row, the way from the left border
            // meets a wall at least twice (a room wall, or a door in it, and the far border).
            for y in [60usize, 340] {
                let walls = (1..400)
                    .filter(|&x| g.get(x - 1, y) == Cell::Free && g.get(x, y) == Cell::Occupied)
                    .count();
                assert!(walls >= 2, "seed {seed}, row {y}: {walls} walls");
            }
            let mut again = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            assert_eq!(
                World::building(&p, &mut again).expect("again").truth,
                w.truth
            );
        }
        let bad = BuildingParams {
            door_width_m: 4.0,
            ..p
        };
        let e = World::building(&bad, &mut rand_chacha::ChaCha8Rng::seed_from_u64(1));
        assert!(e.unwrap_err().to_string().contains("doors"));
    }
}
