//! Built-in worlds: the authors' `demo_maze` (shipped inside the crate, BSD-3-Clause, see
//! `worlds/README.md`) and seeded generated worlds by name.

use crate::grid::GridPose;
use crate::mapfile::{grid_from_image, parse_map_yaml, parse_pgm};
use crate::world::{ClutteredParams, MazeParams, World};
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
    let img = parse_pgm(DEMO_MAZE_PGM, Path::new("<builtin>/demo_maze.pgm"))?;
    let world = World {
        name: "demo_maze".into(),
        truth: grid_from_image(&meta, &img),
    };
    let (x, y, yaw) = DEMO_MAZE_START;
    Ok((world, GridPose::new(Point2::new(x, y), yaw)))
}

/// A generated world by kind (`maze` or `cluttered`) and seed, with a start pose drawn with the
/// experiments' 2 m margin from the same seed.
pub fn generated(kind: &str, seed: u64) -> Result<(World, GridPose), CoreError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut world = match kind {
        "maze" => World::maze(&MazeParams::default(), &mut rng)?,
        "cluttered" => World::cluttered(&ClutteredParams::default(), &mut rng)?,
        other => {
            return Err(CoreError::InvalidParameter(format!(
                "unknown world generator `{other}` (maze, cluttered)"
            )))
        }
    };
    world.name = format!("{kind}-{seed}");
    let start = world.sample_start(2.0, &mut rng, 1_000_000)?;
    Ok((world, start))
}
