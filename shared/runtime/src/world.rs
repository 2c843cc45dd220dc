//! The ground-truth world of a simulated run, from the `[sim_bridge]` keys `world`, `seed`, `size_m`
//! and `start`: `demo_maze`, a generated `maze` / `cluttered` world of `size_m` metres, or a
//! map_server `.yaml` file. The sim bridge explores it; the supervisor reads it too, to know the
//! explorable area it reports against. Loading is the core's ([`vantage_core::builtin`],
//! [`World::from_map_file`], [`World::draw_start`]); this module only reads the keys.

use std::path::Path;

use nalgebra::{Isometry2, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use vantage_bus::Settings;
use vantage_core::{GridPose, World};

use crate::settings::{positive, section};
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

/// The world keys of `[sim_bridge]` (the others belong to the sim bridge).
#[derive(Debug, Clone, Deserialize)]
struct WorldKeys {
    world: String,
    seed: u64,
    size_m: f64,
    start: Vec<f64>,
}

impl WorldSpec {
    /// Checks the world keys (`start` must be `[]` or three finite numbers; `size_m` > 0).
    pub fn new(world: String, seed: u64, size_m: f64, start: &[f64]) -> Result<Self, RuntimeError> {
        let start = match start {
            [] => None,
            [x, y, yaw] if x.is_finite() && y.is_finite() && yaw.is_finite() => {
                Some([*x, *y, *yaw])
            }
            other => {
                return Err(RuntimeError::config(
                    "sim_bridge.start",
                    format!("{other:?} is not [] or [x_m, y_m, yaw_rad]"),
                ))
            }
        };
        Ok(Self {
            world,
            seed,
            size_m: positive("sim_bridge.size_m", size_m)?,
            start,
        })
    }

    /// Reads the world keys of `[sim_bridge]`.
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        let k: WorldKeys = section(s, "sim_bridge")?;
        Self::new(k.world, k.seed, k.size_m, &k.start)
    }

    /// Builds the world and the start pose (grid coordinates).
    pub fn load(&self) -> Result<(World, GridPose), RuntimeError> {
        let (world, own_start) = match self.world.as_str() {
            "demo_maze" => {
                let (w, s) = vantage_core::builtin::demo_maze()?;
                (w, Some(s))
            }
            kind @ ("maze" | "cluttered") => {
                let (w, s) = vantage_core::builtin::generated_sized(kind, self.seed, self.size_m)
                    .map_err(|e| RuntimeError::config("sim_bridge.world", e.to_string()))?;
                (w, Some(s))
            }
            file if file.ends_with(".yaml") || file.ends_with(".yml") => {
                let w = World::from_map_file(Path::new(file))
                    .map_err(|e| RuntimeError::config("sim_bridge.world", e.to_string()))?;
                (w, None)
            }
            other => {
                return Err(RuntimeError::config(
                    "sim_bridge.world",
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
            (None, None) => world
                .draw_start(&mut ChaCha8Rng::seed_from_u64(self.seed))
                .map_err(|e| RuntimeError::config("sim_bridge.start", e.to_string()))?,
        };
        Ok((world, start))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_generated_mazes_have_room_to_explore() {
        let spec = WorldSpec::new("maze".into(), 3, 20.0, &[]).expect("spec");
        let (w, s) = spec.load().expect("world");
        assert_eq!(w.truth.size_x(), 100);
        assert_eq!(w.name, "maze-20m-3");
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

    #[test]
    fn world_keys_are_checked_naming_the_key() {
        let e = WorldSpec::new("maze".into(), 0, 20.0, &[1.0, 2.0])
            .unwrap_err()
            .to_string();
        assert!(e.contains("sim_bridge.start"), "{e}");
        let e = WorldSpec::new("maze".into(), 0, -1.0, &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("sim_bridge.size_m"), "{e}");
        let s = crate::settings::from_toml(
            "[sim_bridge]\nworld = \"demo_maze\"\nstart = [17.5, 6.3, 1.0]\n",
        )
        .expect("settings");
        let spec = WorldSpec::from_settings(&s).expect("spec");
        assert_eq!(spec.start, Some([17.5, 6.3, 1.0]));
        let (_, start) = spec.load().expect("load");
        assert!((start.position.x - 87.0).abs() < 1e-9);
    }
}
