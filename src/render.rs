//! Pictures of an episode (like the paper's Fig. 1): the final observed map, the ground-truth walls not
//! yet seen in faint grey, the driven path (blue; teleports dashed magenta), the last step's candidate
//! views as arrows (orange) with the chosen one highlighted (red), start (green) and end (red) poses,
//! and — for a robot with a body — its disc to scale (an outline at the start and at the end, in the
//! poses' colours).
//!
//! A tiny RGB canvas written with the `png` crate; x (the first grid index) points right and y up, as
//! in map_server images.

use anyhow::{Context, Result};
use nalgebra::Point2;
use std::io::BufWriter;
use std::path::Path;
use vantage_core::{Cell, EpisodeResult, GridPose, OccupancyGrid};

/// An RGB image.
pub struct Canvas {
    width: usize,
    height: usize,
    pixels: Vec<[u8; 3]>,
}

type Rgb = [u8; 3];

const FREE: Rgb = [255, 255, 255];
const OCCUPIED: Rgb = [20, 20, 20];
const UNKNOWN: Rgb = [150, 150, 150];
const HIDDEN_WALL: Rgb = [118, 118, 118];
const PATH: Rgb = [30, 90, 220];
const TELEPORT: Rgb = [200, 40, 200];
const SAMPLE: Rgb = [245, 150, 20];
const CHOSEN: Rgb = [220, 20, 30];
const START: Rgb = [20, 170, 60];

impl Canvas {
    fn new(width: usize, height: usize, fill: Rgb) -> Self {
        Self {
            width,
            height,
            pixels: vec![fill; width * height],
        }
    }

    fn put(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            self.pixels[y as usize * self.width + x as usize] = c;
        }
    }

    fn disc(&mut self, cx: f64, cy: f64, r: f64, c: Rgb) {
        let ri = r.ceil() as i64;
        for dx in -ri..=ri {
            for dy in -ri..=ri {
                if (dx * dx + dy * dy) as f64 <= r * r {
                    self.put(cx.round() as i64 + dx, cy.round() as i64 + dy, c);
                }
            }
        }
    }

    /// The outline (`width` pixels thick, inward) of a circle of radius `r` pixels.
    fn ring(&mut self, cx: f64, cy: f64, r: f64, width: f64, c: Rgb) {
        let ri = r.ceil() as i64 + 1;
        let inner = (r - width).max(0.0);
        for dx in -ri..=ri {
            for dy in -ri..=ri {
                let d = ((dx * dx + dy * dy) as f64).sqrt();
                if d <= r && d >= inner {
                    self.put(cx.round() as i64 + dx, cy.round() as i64 + dy, c);
                }
            }
        }
    }

    /// A line of `width` pixels; `dash` > 0 draws `dash` on, `dash` off.
    fn line(&mut self, a: (f64, f64), b: (f64, f64), width: f64, c: Rgb, dash: f64) {
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let steps = (len * 2.0).ceil().max(1.0) as usize;
        for i in 0..=steps {
            let f = i as f64 / steps as f64;
            if dash > 0.0 && ((f * len / dash) as usize) % 2 == 1 {
                continue;
            }
            self.disc(a.0 + (b.0 - a.0) * f, a.1 + (b.1 - a.1) * f, width / 2.0, c);
        }
    }

    fn arrow(&mut self, from: (f64, f64), yaw_img: f64, len: f64, width: f64, c: Rgb) {
        let tip = (from.0 + len * yaw_img.cos(), from.1 + len * yaw_img.sin());
        self.line(from, tip, width, c, 0.0);
        for side in [2.5f64, -2.5] {
            let a = yaw_img + side;
            self.line(
                tip,
                (tip.0 + 0.35 * len * a.cos(), tip.1 + 0.35 * len * a.sin()),
                width,
                c,
                0.0,
            );
        }
        self.disc(from.0, from.1, width, c);
    }

    /// Writes the canvas as an 8-bit RGB PNG.
    pub fn save(&self, path: &Path) -> Result<()> {
        let file = std::fs::File::create(path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        let mut enc =
            png::Encoder::new(BufWriter::new(file), self.width as u32, self.height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header()?;
        let data: Vec<u8> = self.pixels.iter().flatten().copied().collect();
        w.write_image_data(&data)?;
        Ok(())
    }
}

/// Pixels per cell for a map with `cells` cells along its longer side (about 750 px).
fn scale_for(cells: usize) -> f64 {
    (750.0 / cells.max(1) as f64).clamp(1.0, 12.0).floor()
}

/// Renders the end of an episode.
pub fn render_episode(r: &EpisodeResult, truth: &OccupancyGrid) -> Canvas {
    let map = &r.final_map;
    let s = scale_for(map.size_x().max(map.size_y()));
    let (w, h) = (
        (map.size_x() as f64 * s) as usize,
        (map.size_y() as f64 * s) as usize,
    );
    let mut canvas = Canvas::new(w, h, UNKNOWN);
    for x in 0..map.size_x() {
        for y in 0..map.size_y() {
            let c = match (map.get(x, y), truth.get(x, y)) {
                (Cell::Free, _) => FREE,
                (Cell::Occupied, _) => OCCUPIED,
                (Cell::Unknown, Cell::Occupied) => HIDDEN_WALL,
                (Cell::Unknown, _) => UNKNOWN,
            };
            for px in 0..s as usize {
                for py in 0..s as usize {
                    let (ix, iy) = (
                        (x as f64 * s) as usize + px,
                        h - 1 - ((y as f64 * s) as usize + py),
                    );
                    canvas.pixels[iy * w + ix] = c;
                }
            }
        }
    }
    // Grid coordinate (cell centres at integers) → image pixel (row 0 at the top).
    let to_img = |p: Point2<f64>| ((p.x + 0.5) * s, h as f64 - (p.y + 0.5) * s);
    let yaw_img = |yaw: f64| -yaw;
    for pair in r.trajectory.windows(2) {
        let (a, b) = (to_img(pair[0].pose.position), to_img(pair[1].pose.position));
        if pair[1].teleported {
            canvas.line(a, b, 1.5, TELEPORT, 6.0);
        } else {
            canvas.line(a, b, 2.0, PATH, 0.0);
        }
    }
    let arrow_len = 4.0 * s;
    if let Some((pose, plan)) = &r.last_plan {
        for c in &plan.candidates {
            let p = c.candidate.pose_from(pose);
            canvas.arrow(
                to_img(p.position),
                yaw_img(p.yaw_rad),
                arrow_len,
                1.5,
                SAMPLE,
            );
        }
        let chosen = plan.chosen.candidate.pose_from(pose);
        canvas.arrow(
            to_img(chosen.position),
            yaw_img(chosen.yaw_rad),
            arrow_len * 1.4,
            3.0,
            CHOSEN,
        );
    }
    // The body to scale, in pixels (0 for a point robot).
    let body_px = r.config.robot.radius_m / map.resolution_m() * s;
    if let Some(first) = r.trajectory.first() {
        draw_pose(&mut canvas, &first.pose, to_img, s, START);
        draw_body(&mut canvas, &first.pose, to_img, body_px, START);
    }
    if let Some(last) = r.trajectory.last() {
        draw_pose(&mut canvas, &last.pose, to_img, s, CHOSEN);
        draw_body(&mut canvas, &last.pose, to_img, body_px, CHOSEN);
    }
    canvas
}

/// The robot's disc at `pose`, radius `body_px` pixels, as a 2-pixel outline; nothing for a point.
fn draw_body(
    canvas: &mut Canvas,
    pose: &GridPose,
    to_img: impl Fn(Point2<f64>) -> (f64, f64),
    body_px: f64,
    c: Rgb,
) {
    if body_px > 0.0 && body_px.is_finite() {
        let p = to_img(pose.position);
        canvas.ring(p.0, p.1, body_px, 2.0, c);
    }
}

fn draw_pose(
    canvas: &mut Canvas,
    pose: &GridPose,
    to_img: impl Fn(Point2<f64>) -> (f64, f64),
    s: f64,
    c: Rgb,
) {
    let p = to_img(pose.position);
    canvas.disc(p.0, p.1, 1.5 * s, c);
    canvas.arrow(p, -pose.yaw_rad, 5.0 * s, 2.0, c);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use vantage_core::planner::SamplingPlanner;
    use vantage_core::{run_episode, EpisodeConfig, Preset};

    #[test]
    fn picture_shows_map_path_and_samples() {
        let (world, start) = vantage_core::builtin::generated("maze", 5).unwrap();
        let mut cfg = EpisodeConfig::preset(Preset::Default, 0.2);
        cfg.time_limit_s = 120.0;
        let r = run_episode(
            &world,
            start,
            &mut SamplingPlanner::uniform(10),
            &cfg,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(1),
            &mut |_| {},
        )
        .unwrap();
        let c = render_episode(&r, &world.truth);
        assert_eq!(c.width, 750);
        let count = |rgb: Rgb| c.pixels.iter().filter(|p| **p == rgb).count();
        assert!(count(FREE) > 1000, "explored space is drawn");
        assert!(count(PATH) > 50, "the path is drawn");
        assert!(count(SAMPLE) > 10, "the last samples are drawn");
        assert!(count(CHOSEN) > 10, "the chosen view is highlighted");
        let dir = std::env::temp_dir().join(format!("vantage-render-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        c.save(&dir.join("m.png")).unwrap();
        let bytes = std::fs::read(dir.join("m.png")).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_robot_with_a_body_is_drawn_to_scale() {
        // A 0.05 m room, 8 × 8 m: 4 pixels a cell; a Burger's 0.105 m is 2.1 cells, 8.4 pixels.
        let mut g = OccupancyGrid::new(160, 160, 0.05, Point2::origin(), Cell::Free);
        for i in 0..160 {
            for (x, y) in [(i, 0), (i, 159), (0, i), (159, i)] {
                g.set(x, y, Cell::Occupied);
            }
        }
        let world = vantage_core::World {
            name: "room".into(),
            truth: g,
        };
        let start = GridPose::new(Point2::new(80.0, 80.0), 0.0);
        let picture_with = |profile: vantage_core::motion::RobotProfile| {
            let mut cfg = EpisodeConfig::preset(Preset::Default, 0.05).with_robot(profile, 0.05);
            cfg.time_limit_s = 30.0;
            let r = run_episode(
                &world,
                start,
                &mut SamplingPlanner::uniform(5),
                &cfg,
                &mut rand_chacha::ChaCha8Rng::seed_from_u64(2),
                &mut |_| {},
            )
            .unwrap();
            render_episode(&r, &world.truth)
        };
        let burger = picture_with(vantage_core::motion::RobotProfile::turtlebot3_burger());
        let green = burger.pixels.iter().filter(|p| **p == START).count();
        let point = picture_with(vantage_core::motion::RobotProfile {
            radius_m: 0.0,
            safety_margin_m: 0.0,
            ..vantage_core::motion::RobotProfile::turtlebot3_burger()
        });
        let green_point = point.pixels.iter().filter(|p| **p == START).count();
        // The outline adds about 2π · 8.4 · 2 ≈ 100 pixels (less where it overlaps the marker).
        assert!(
            green > green_point + 40,
            "the start disc is drawn: {green} vs {green_point} green pixels"
        );
        // Its top lies 8 pixels above the start's centre pixel, at scale (the pose's arrow points
        // right, along the row; straight up there is only the marker, 6 pixels, and the outline).
        let (cx, cy) = ((80.5 * 4.0) as usize, 640 - (80.5 * 4.0) as usize);
        let top = (cy - 12..=cy)
            .find(|&y| burger.pixels[y * burger.width + cx] == START)
            .map(|y| cy - y);
        assert!(
            top.is_some_and(|d| (7..=9).contains(&d)),
            "{top:?} above {cy}"
        );
    }
}
