//! World specifications as users write them: `demo_maze`, `maze`, `maze:SEED`, `cluttered:SEED`,
//! `building:SEED` (an office floor at 0.05 m), or a
//! ROS map_server YAML file; with an optional start pose in metres.

use anyhow::{bail, Context, Result};
use nalgebra::{Isometry2, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use vantage_core::builtin::{demo_maze, generated};
use vantage_core::{GridPose, World};

/// Resolves a world spec. Generators without `:SEED` use `default_seed`. A map-file world is
/// planned at `resolution_m` (metres a cell) if given: a whole multiple of the map's own, each
/// coarse cell occupied if any of its cells is ([`vantage_core::OccupancyGrid::coarsened`]). The
/// start is `start_m` (map frame, metres and radians) if given, else the world's own (demo_maze,
/// generators), else drawn with a 2 m free margin from `default_seed`.
pub fn resolve(
    spec: &str,
    default_seed: u64,
    start_m: Option<[f64; 3]>,
    resolution_m: Option<f64>,
) -> Result<(World, GridPose)> {
    let (mut world, own_start) = load(spec, default_seed)?;
    if let Some(r) = resolution_m {
        let factor = coarsening_factor(r, world.truth.resolution_m())
            .with_context(|| format!("--resolution for world `{}`", world.name))?;
        if factor > 1 && own_start.is_some() {
            bail!(
                "--resolution {r}: only a map-file world can be planned at another resolution (world `{}` is {} m a cell)",
                world.name,
                world.truth.resolution_m()
            );
        }
        world.truth = world.truth.coarsened(factor);
        // A world's truth has no unknown cells: the coarse cells past the map's edge are walls.
        for i in 0..world.truth.cells().len() {
            if world.truth.at(i) == vantage_core::Cell::Unknown {
                world.truth.set_at(i, vantage_core::Cell::Occupied);
            }
        }
        if world.truth.counts().free == 0 {
            bail!(
                "--resolution {r}: no free cell is left in world `{}` at {r} m a cell",
                world.name
            );
        }
    }
    let start = match start_m {
        Some([x, y, yaw]) => {
            if !(x.is_finite() && y.is_finite() && yaw.is_finite()) {
                bail!(
                    "--start must be three finite numbers X,Y,YAW (m, m, rad), got {x},{y},{yaw}"
                );
            }
            let p = world
                .truth
                .grid_pose_from_map(&Isometry2::new(Vector2::new(x, y), yaw));
            world
                .check_start(&p)
                .with_context(|| format!("start ({x}, {y}, {yaw}) in world `{}`", world.name))?;
            p
        }
        None => match own_start {
            Some(s) => s,
            None => sample_start(&world, default_seed)?,
        },
    };
    Ok((world, start))
}

fn load(spec: &str, default_seed: u64) -> Result<(World, Option<GridPose>)> {
    if spec == "demo_maze" {
        let (w, s) = demo_maze()?;
        return Ok((w, Some(s)));
    }
    let (kind, seed) = match spec.split_once(':') {
        Some((k, s)) => (k, Some(s)),
        None => (spec, None),
    };
    if kind == "maze" || kind == "cluttered" || kind == "building" {
        let seed = match seed {
            Some(s) => s.parse::<u64>().with_context(|| {
                format!("world `{spec}`: seed `{s}` is not a non-negative integer")
            })?,
            None => default_seed,
        };
        let (w, s) = generated(kind, seed)?;
        return Ok((w, Some(s)));
    }
    let path = Path::new(spec);
    if path.extension().and_then(|e| e.to_str()) != Some("yaml")
        && path.extension().and_then(|e| e.to_str()) != Some("yml")
    {
        bail!("unknown world `{spec}`: use demo_maze, maze[:SEED], cluttered[:SEED], building[:SEED] or a map_server FILE.yaml");
    }
    Ok((World::from_map_file(path)?, None))
}

/// How many map cells make one planning cell on each axis: `planning_m / map_m`, a whole number ≥ 1.
fn coarsening_factor(planning_m: f64, map_m: f64) -> Result<usize> {
    if !(planning_m.is_finite() && planning_m > 0.0) {
        bail!("{planning_m} is not a resolution (metres a cell, > 0)");
    }
    let ratio = planning_m / map_m;
    let factor = ratio.round();
    if factor < 1.0 || (ratio - factor).abs() > 1e-6 * ratio.max(1.0) {
        bail!(
            "{planning_m} m is not a whole multiple of the map's {map_m} m cells (try {} m)",
            map_m * factor.max(1.0)
        );
    }
    if factor > 64.0 {
        bail!("{planning_m} m is {factor} map cells a side; at most 64");
    }
    Ok(factor as usize)
}

fn sample_start(world: &World, seed: u64) -> Result<GridPose> {
    world
        .draw_start(&mut ChaCha8Rng::seed_from_u64(seed))
        .with_context(|| format!("world `{}`: give a start with --start X,Y,YAW", world.name))
}

/// Parses `X,Y,YAW`.
pub fn parse_start(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!(
            "expected X,Y,YAW (metres, metres, radians), got `{s}`"
        ));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p
            .parse::<f64>()
            .map_err(|_| format!("`{p}` in `{s}` is not a number"))?;
        if !o.is_finite() {
            return Err(format!("`{p}` in `{s}` is not finite"));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_planning_resolution_is_a_whole_multiple_of_the_map_s() {
        assert_eq!(coarsening_factor(0.2, 0.05).unwrap(), 4);
        assert_eq!(coarsening_factor(0.05, 0.05).unwrap(), 1);
        assert_eq!(coarsening_factor(0.15, 0.05).unwrap(), 3);
        for (r, why) in [
            (0.13, "whole multiple"),
            (0.01, "whole multiple"),
            (f64::NAN, "not a resolution"),
            (-0.2, "not a resolution"),
            (10.0, "at most 64"),
        ] {
            let e = coarsening_factor(r, 0.05).unwrap_err().to_string();
            assert!(e.contains(why), "{r}: {e}");
        }
        // The demo maze has its own start pose: it is not coarsened, but its own resolution is fine.
        let e = resolve("demo_maze", 0, None, Some(0.4))
            .unwrap_err()
            .to_string();
        assert!(e.contains("only a map-file world"), "{e}");
        assert!(resolve("demo_maze", 0, None, Some(0.2)).is_ok());
    }

    #[test]
    fn planning_cells_past_the_map_s_edge_are_walls() {
        let dir = std::env::temp_dir().join(format!("vantage-worlds-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let yaml = |name: &str, w: usize, h: usize| {
            let mut pgm = format!("P5\n{w} {h}\n255\n").into_bytes();
            pgm.extend(std::iter::repeat_n(254u8, w * h));
            std::fs::write(dir.join(format!("{name}.pgm")), pgm).unwrap();
            let path = dir.join(format!("{name}.yaml"));
            std::fs::write(
                &path,
                format!("image: {name}.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\n"),
            )
            .unwrap();
            path.to_string_lossy().into_owned()
        };
        // 5 × 3 free cells of 0.1 m at 0.2 m: 3 × 2 planning cells, only the two whole ones free.
        let (w, _) = resolve(&yaml("odd", 5, 3), 0, Some([0.1, 0.1, 0.0]), Some(0.2)).unwrap();
        let t = &w.truth;
        assert_eq!((t.size_x(), t.size_y(), t.resolution_m()), (3, 2, 0.2));
        use vantage_core::Cell::{Free as F, Occupied as O};
        assert_eq!(
            [
                t.get(0, 0),
                t.get(1, 0),
                t.get(2, 0),
                t.get(0, 1),
                t.get(1, 1)
            ],
            [F, F, O, O, O]
        );
        // A map smaller than one planning cell has no free cell left: said so.
        let e = resolve(&yaml("tiny", 1, 1), 0, Some([0.05, 0.05, 0.0]), Some(0.2))
            .unwrap_err()
            .to_string();
        assert!(e.contains("no free cell"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn specs_resolve_and_bad_ones_say_why() {
        let (w, s) = resolve("demo_maze", 0, None, None).unwrap();
        assert_eq!(w.name, "demo_maze");
        assert_eq!((s.position.x, s.position.y), (87.0, 31.0));
        let (w, _) = resolve("maze:4", 0, None, None).unwrap();
        assert_eq!(w.name, "maze-4");
        let e = resolve("maze:x", 0, None, None).unwrap_err().to_string();
        assert!(e.contains("seed `x`"), "{e}");
        let e = resolve("atlantis", 0, None, None).unwrap_err().to_string();
        assert!(e.contains("unknown world"), "{e}");
        let e = format!(
            "{:#}",
            resolve("demo_maze", 0, Some([0.1, 0.1, 0.0]), None).unwrap_err()
        );
        assert!(e.contains("not free"), "{e}");
        // (87, 31) cell centre in metres.
        let (_, s) = resolve("demo_maze", 0, Some([17.5, 6.3, 1.0]), None).unwrap();
        assert!((s.position.x - 87.0).abs() < 1e-9 && (s.position.y - 31.0).abs() < 1e-9);
    }

    #[test]
    fn start_strings_parse() {
        assert_eq!(parse_start("1,2.5,-3").unwrap(), [1.0, 2.5, -3.0]);
        assert!(parse_start("1,2").is_err());
        assert!(parse_start("1,nan,2").is_err());
    }
}
