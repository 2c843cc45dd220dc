//! Built-in worlds: the authors' `demo_maze` (shipped inside the crate, BSD-3-Clause, see
//! `worlds/README.md`) and seeded generated worlds by name.

use crate::grid::GridPose;
use crate::mapfile::{grid_from_image, parse_map_image, parse_map_yaml};
use crate::world::{BuildingParams, ClutteredParams, MazeParams, World};
use crate::CoreError;
use nalgebra::Point2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

const DEMO_MAZE_YAML: &str = include_str!("../worlds/demo_maze.yaml");
const DEMO_MAZE_PGM: &[u8] = include_bytes!("../worlds/demo_maze.pgm");

/// The authors' demo start pose: cell (87, 31), yaw 3.397994350994747 rad.
pub const DEMO_MAZE_START: (f64, f64, f64) = (87.0, 31.0, 3.397994350994747);

/// The authors' demo world with its start pose (grid coordinates).
pub fn demo_maze() -> Result<(World, GridPose), CoreError> {
    let meta = parse_map_yaml(DEMO_MAZE_YAML, Path::new("<builtin>/demo_maze.yaml"))?;
    let img = parse_map_image(DEMO_MAZE_PGM, Path::new("<builtin>/demo_maze.pgm"))?;
    let world = World {
        name: "demo_maze".into(),
        truth: grid_from_image(&meta, &img),
    };
    let (x, y, yaw) = DEMO_MAZE_START;
    Ok((world, GridPose::new(Point2::new(x, y), yaw)))
}

/// A generated world by kind (`maze`, `cluttered` or `building`) and seed at the generators' size
/// (50 m; a building: 20 m at 0.05 m cells, its start with the largest margin it allows), with a
/// start pose drawn from the same seed with the experiments' 2 m margin (an error when none is
/// found: docs/original-code.md §1.5).
pub fn generated(kind: &str, seed: u64) -> Result<(World, GridPose), CoreError> {
    if kind == "building" {
        // An office floor of its own default size (20 m, 400² cells), the start with the largest
        // margin its rooms allow.
        let (world, mut rng) = generate(kind, seed, BuildingParams::default().world_size_m)?;
        let start = world.draw_start(&mut rng)?;
        return Ok((world, start));
    }
    let (world, mut rng) = generate(kind, seed, MazeParams::default().world_size_m)?;
    let start = world.sample_start(2.0, &mut rng, 1_000_000)?;
    Ok((world, start))
}

/// Largest generated world edge (m): 10 000 cells a side at 0.2 m.
pub const MAX_GENERATED_SIZE_M: f64 = 2000.0;

/// A generated world of `size_m` metres a side. Worlds smaller (or larger) than the generators' 50 m
/// keep the same density: the number of walls (or obstacles) scales with the area, wall lengths with
/// the edge. Named `KIND-SIZEm-SEED`. The start is drawn from the same seed with the largest margin
/// the world allows ([`World::draw_start`]: 2 m, else less on small worlds).
pub fn generated_sized(kind: &str, seed: u64, size_m: f64) -> Result<(World, GridPose), CoreError> {
    let (mut world, mut rng) = generate(kind, seed, size_m)?;
    world.name = format!("{kind}-{size_m}m-{seed}");
    let start = world.draw_start(&mut rng)?;
    Ok((world, start))
}

/// The world of `kind`, `seed` and `size_m`, named `KIND-SEED`, and the generator's RNG after it
/// (the start is drawn from the same stream).
fn generate(kind: &str, seed: u64, size_m: f64) -> Result<(World, ChaCha8Rng), CoreError> {
    if !(size_m.is_finite() && size_m > 0.0 && size_m <= MAX_GENERATED_SIZE_M) {
        return Err(CoreError::InvalidParameter(format!(
            "world size {size_m} m must be finite, positive and at most {MAX_GENERATED_SIZE_M} m"
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let default_size = MazeParams::default().world_size_m;
    let f = size_m / default_size;
    let mut world = match kind {
        "maze" => {
            let d = MazeParams::default();
            let p = MazeParams {
                world_size_m: size_m,
                n_walls: scale_range(d.n_walls, f * f),
                wall_length_m: scale_range(d.wall_length_m, f),
                ..d
            };
            World::maze(&p, &mut rng)?
        }
        "cluttered" => {
            let d = ClutteredParams::default();
            let p = ClutteredParams {
                world_size_m: size_m,
                n_cubes: scale_range(d.n_cubes, f * f),
                n_spheres: scale_range(d.n_spheres, f * f),
                ..d
            };
            World::cluttered(&p, &mut rng)?
        }
        "building" => {
            let p = BuildingParams {
                world_size_m: size_m,
                ..BuildingParams::default()
            };
            // The same cap in cells as the other generators (10 000 a side): 500 m at 0.05 m.
            let cap_m = MAX_GENERATED_SIZE_M * p.resolution_m / MazeParams::default().resolution_m;
            if size_m > cap_m {
                return Err(CoreError::InvalidParameter(format!(
                    "a building of {size_m} m at {} m a cell is more than 10 000 cells a side (at most {cap_m} m)",
                    p.resolution_m
                )));
            }
            World::building(&p, &mut rng)?
        }
        other => {
            return Err(CoreError::InvalidParameter(format!(
                "unknown world generator `{other}` (maze, cluttered, building)"
            )))
        }
    };
    world.name = format!("{kind}-{seed}");
    Ok((world, rng))
}

/// An inclusive count range scaled by `f` (at least 1, upper ≥ lower).
fn scale_range(r: (u32, u32), f: f64) -> (u32, u32) {
    let lo = ((r.0 as f64 * f).round() as u32).max(1);
    (lo, ((r.1 as f64 * f).round() as u32).max(lo))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_building_is_20_m_at_5_cm_and_never_larger_than_the_cell_cap() {
        let (w, start) = generated("building", 3).expect("building");
        assert_eq!(
            (w.truth.size_x(), w.truth.resolution_m(), w.name.as_str()),
            (400, 0.05, "building-3")
        );
        assert!(w.check_start(&start).is_ok());
        let e = generated_sized("building", 1, 600.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("10 000 cells"), "{e}");
        let e = generated("tower", 1).unwrap_err().to_string();
        assert!(e.contains("building"), "{e}");
    }
}
