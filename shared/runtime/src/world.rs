//! The ground-truth world of the sim bridge, from the `[sim_bridge]` keys `world`, `seed`, `size_m`
//! and `start`: `demo_maze`, a generated `maze` / `cluttered` world of `size_m` metres, or a
//! map_server `.yaml` file.
//!
//! Generated worlds smaller than the generators' 50 m keep the same wall density: the number of walls
//! (or obstacles) scales with the area and wall lengths with the edge.

use std::path::Path;

use nalgebra::{Isometry2, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vantage_core::world::{ClutteredParams, MazeParams};
use vantage_core::{Cell, GridPose, World};

use crate::RuntimeError;

/// Where the world comes from.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldSpec {
    /// `demo_maze`, `maze`, `cluttered` or a `.yaml` path.
    pub world: String,
    /// Seed of generated worlds and drawn starts.
    pub seed: u64,
    /// Edge of generated worlds, metres.
    pub size_m: f64,
    /// Start pose `(x_m, y_m, yaw_rad)` in the map frame; `None`: the world's own, else drawn.
    pub start: Option<[f64; 3]>,
}

fn scale(r: (u32, u32), f: f64) -> (u32, u32) {
    let lo = ((r.0 as f64 * f).round() as u32).max(1);
    (lo, ((r.1 as f64 * f).round() as u32).max(lo))
}

impl WorldSpec {
    /// Builds the world and the start pose (grid coordinates).
    pub fn load(&self) -> Result<(World, GridPose), RuntimeError> {
        let key = "sim_bridge.world";
        let (world, own_start) = match self.world.as_str() {
            "demo_maze" => {
                let (w, s) = vantage_core::builtin::demo_maze()?;
                (w, Some(s))
            }
            "maze" | "cluttered" => {
                let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
                let f = self.size_m / 50.0;
                let mut w = if self.world == "maze" {
                    let d = MazeParams::default();
                    let p = MazeParams {
                        world_size_m: self.size_m,
                        n_walls: scale(d.n_walls, f * f),
                        wall_length_m: scale(d.wall_length_m, f),
                        ..d
                    };
                    World::maze(&p, &mut rng)?
                } else {
                    let d = ClutteredParams::default();
                    let p = ClutteredParams {
                        world_size_m: self.size_m,
                        n_cubes: scale(d.n_cubes, f * f),
                        n_spheres: scale(d.n_spheres, f * f),
                        ..d
                    };
                    World::cluttered(&p, &mut rng)?
                };
                w.name = format!("{}-{}m-{}", self.world, self.size_m, self.seed);
                let s = draw_start(&w, &mut rng)?;
                (w, Some(s))
            }
            file if file.ends_with(".yaml") || file.ends_with(".yml") => {
                let path = Path::new(file);
                let mut truth = vantage_core::mapfile::load_map_yaml(path)
                    .map_err(vantage_core::CoreError::from)?;
                for i in 0..truth.cells().len() {
                    if truth.at(i) == Cell::Unknown {
                        truth.set_at(i, Cell::Occupied);
                    }
                }
                let name = path
                    .file_stem()
                    .map_or_else(|| file.to_string(), |s| s.to_string_lossy().into_owned());
                (World { name, truth }, None)
            }
            other => {
                return Err(RuntimeError::config(
                    key,
                    format!("unknown world {other:?}: use demo_maze, maze, cluttered or a map_server FILE.yaml"),
                ))
            }
        };
        let start = match (self.start, own_start) {
            (Some([x, y, yaw]), _) => {
                let p = world
                    .truth
                    .grid_pose_from_map(&Isometry2::new(Vector2::new(x, y), yaw));
                world
                    .check_start(&p)
                    .map_err(|e| RuntimeError::config("sim_bridge.start", e.to_string()))?;
                p
            }
            (None, Some(s)) => s,
            (None, None) => draw_start(&world, &mut ChaCha8Rng::seed_from_u64(self.seed))?,
        };
        Ok((world, start))
    }
}

fn draw_start(world: &World, rng: &mut ChaCha8Rng) -> Result<GridPose, RuntimeError> {
    for margin in [2.0, 1.0, 0.5, 0.0] {
        if let Ok(s) = world.sample_start(margin, rng, 200_000) {
            return Ok(s);
        }
    }
    Err(RuntimeError::config(
        "sim_bridge.start",
        format!("world `{}` has no free cell to start from", world.name),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_generated_mazes_have_room_to_explore() {
        let spec = WorldSpec {
            world: "maze".into(),
            seed: 3,
            size_m: 20.0,
            start: None,
        };
        let (w, s) = spec.load().expect("world");
        assert_eq!(w.truth.size_x(), 100);
        assert!(w.explorable_area(&s) > 2000, "{}", w.explorable_area(&s));
        let bad = WorldSpec {
            world: "moon".into(),
            ..spec
        };
        assert!(bad
            .load()
            .unwrap_err()
            .to_string()
            .contains("sim_bridge.world"));
    }
}
