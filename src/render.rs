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
use vantage_core::planner::LocalPlan;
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
const FRONTIER: Rgb = [0, 190, 210];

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
        // A segment far off the canvas (a pose a glitch put kilometres away) is not walked.
        let far = 4.0 * (self.width + self.height) as f64;
        let off =
            |p: (f64, f64)| p.0.is_nan() || p.1.is_nan() || p.0.abs() > far || p.1.abs() > far;
        if off(a) || off(b) {
            return;
        }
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

    /// `text` in a 3 × 5 pixel font (digits, `.`, `%`, `m`, `s`, `-`; anything else a gap), each
    /// font pixel `scale` pixels, top-left at (`x`, `y`).
    fn text(&mut self, x: i64, y: i64, text: &str, scale: i64, c: Rgb) {
        for (i, ch) in text.chars().enumerate() {
            let rows = glyph(ch);
            for (r, bits) in rows.iter().enumerate() {
                for col in 0..3 {
                    if bits & (0b100 >> col) != 0 {
                        for dx in 0..scale {
                            for dy in 0..scale {
                                self.put(
                                    x + (i as i64 * 4 + col) * scale + dx,
                                    y + r as i64 * scale + dy,
                                    c,
                                );
                            }
                        }
                    }
                }
            }
        }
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

/// The 3 × 5 font: one row a number, the high bit the left pixel.
fn glyph(c: char) -> [u8; 5] {
    match c {
        '0' => [0b111, 0b101, 0b101, 0b101, 0b111],
        '1' => [0b010, 0b110, 0b010, 0b010, 0b111],
        '2' => [0b111, 0b001, 0b111, 0b100, 0b111],
        '3' => [0b111, 0b001, 0b111, 0b001, 0b111],
        '4' => [0b101, 0b101, 0b111, 0b001, 0b001],
        '5' => [0b111, 0b100, 0b111, 0b001, 0b111],
        '6' => [0b111, 0b100, 0b111, 0b101, 0b111],
        '7' => [0b111, 0b001, 0b010, 0b010, 0b010],
        '8' => [0b111, 0b101, 0b111, 0b101, 0b111],
        '9' => [0b111, 0b101, 0b111, 0b001, 0b111],
        '.' => [0b000, 0b000, 0b000, 0b000, 0b010],
        '%' => [0b101, 0b001, 0b010, 0b100, 0b101],
        'm' => [0b000, 0b000, 0b111, 0b111, 0b101],
        's' => [0b000, 0b011, 0b110, 0b011, 0b110],
        '-' => [0b000, 0b000, 0b111, 0b000, 0b000],
        _ => [0; 5],
    }
}

/// Pixels per cell for a map with `cells` cells along its longer side (about 750 px).
fn scale_for(cells: usize) -> f64 {
    (750.0 / cells.max(1) as f64).clamp(1.0, 12.0).floor()
}

/// Everything a picture of a run shows; [`render_episode`] and `vantage replay` fill it.
pub struct RunPicture<'a> {
    /// The robot's map at the end.
    pub map: &'a OccupancyGrid,
    /// The ground truth, where there is one (walls not yet seen are drawn faintly).
    pub truth: Option<&'a OccupancyGrid>,
    /// Poses reached (grid coordinates of `map`), and whether each was reached by teleport.
    pub trajectory: Vec<(GridPose, bool)>,
    /// The last local plan and the pose it was made from.
    pub last_plan: Option<(GridPose, &'a LocalPlan)>,
    /// The body's radius, metres (0 = a point).
    pub body_radius_m: f64,
    /// (time s, explored fraction 0–1), for the curve beside the map; empty = no curve.
    pub progress: &'a [(f64, f64)],
}

/// Width of the progress panel beside the map, pixels.
const PANEL_W: usize = 360;
/// Height of the progress panel, pixels.
const PANEL_H: usize = 280;

/// Renders the end of an episode.
pub fn render_episode(r: &EpisodeResult, truth: &OccupancyGrid) -> Canvas {
    let total = r.explorable_cells.max(1) as f64;
    let progress: Vec<(f64, f64)> = r
        .series
        .iter()
        .map(|p| (p.time_s, p.known_cells as f64 / total))
        .collect();
    render_run(&RunPicture {
        map: &r.final_map,
        truth: Some(truth),
        trajectory: r
            .trajectory
            .iter()
            .map(|t| (t.pose, t.teleported))
            .collect(),
        last_plan: r.last_plan.as_ref().map(|(pose, plan)| (*pose, plan)),
        body_radius_m: r.config.robot.radius_m,
        progress: &progress,
    })
}

/// Renders a run: the map (free white, occupied black, unknown grey, unseen walls darker grey,
/// frontier cells cyan), the path, the last plan's views, start and end with the body to scale,
/// a scale bar in metres, and the progress curve beside the map.
pub fn render_run(p: &RunPicture<'_>) -> Canvas {
    let map = p.map;
    let s = scale_for(map.size_x().max(map.size_y()));
    let (w, h) = (
        (map.size_x() as f64 * s) as usize,
        (map.size_y() as f64 * s) as usize,
    );
    let panel = !p.progress.is_empty();
    let (cw, ch) = if panel {
        (w + PANEL_W, h.max(PANEL_H))
    } else {
        (w, h)
    };
    let mut canvas = Canvas::new(cw, ch, if panel { FREE } else { UNKNOWN });
    let frontier: std::collections::HashSet<(usize, usize)> = p
        .trajectory
        .last()
        .map(|(end, _)| {
            vantage_core::frontier::frontier_cells(
                map,
                (end.position.x, end.position.y),
                vantage_core::frontier::ReachableFrom::Cell,
                1,
            )
        })
        .unwrap_or_default()
        .into_iter()
        .collect();
    for x in 0..map.size_x() {
        for y in 0..map.size_y() {
            let truth = p.truth.map_or(Cell::Unknown, |t| {
                t.get_checked(x as i64, y as i64).unwrap_or(Cell::Unknown)
            });
            let c = match (map.get(x, y), truth) {
                _ if frontier.contains(&(x, y)) => FRONTIER,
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
                    canvas.put(ix as i64, iy as i64, c);
                }
            }
        }
    }
    // Grid coordinate (cell centres at integers) → image pixel (row 0 at the top).
    let to_img = |q: Point2<f64>| ((q.x + 0.5) * s, h as f64 - (q.y + 0.5) * s);
    let yaw_img = |yaw: f64| -yaw;
    for pair in p.trajectory.windows(2) {
        let (a, b) = (to_img(pair[0].0.position), to_img(pair[1].0.position));
        if pair[1].1 {
            canvas.line(a, b, 1.5, TELEPORT, 6.0);
        } else {
            canvas.line(a, b, 2.0, PATH, 0.0);
        }
    }
    let arrow_len = 4.0 * s;
    if let Some((pose, plan)) = &p.last_plan {
        for c in &plan.candidates {
            let q = c.candidate.pose_from(pose);
            canvas.arrow(
                to_img(q.position),
                yaw_img(q.yaw_rad),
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
    let body_px = p.body_radius_m / map.resolution_m() * s;
    if let Some((first, _)) = p.trajectory.first() {
        draw_pose(&mut canvas, first, to_img, s, START);
        draw_body(&mut canvas, first, to_img, body_px, START);
    }
    if let Some((last, _)) = p.trajectory.last() {
        draw_pose(&mut canvas, last, to_img, s, CHOSEN);
        draw_body(&mut canvas, last, to_img, body_px, CHOSEN);
    }
    draw_scale_bar(&mut canvas, map.resolution_m() / s, w, h);
    if panel {
        draw_progress(
            &mut canvas,
            p.progress,
            w + 10,
            10,
            PANEL_W - 20,
            PANEL_H - 20,
        );
    }
    canvas
}

/// A scale bar (1, 2, 5, 10, ... m: the longest under a fifth of the map) at the bottom left,
/// labelled in metres.
fn draw_scale_bar(canvas: &mut Canvas, m_per_px: f64, map_w: usize, map_h: usize) {
    let map_w_m = map_w as f64 * m_per_px;
    let bar_m = [0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0]
        .into_iter()
        .rfind(|m| *m <= map_w_m / 5.0)
        .unwrap_or(0.1);
    let len = (bar_m / m_per_px).round().clamp(1.0, map_w.max(1) as f64);
    let (x0, y0) = (8.0, map_h as f64 - 10.0);
    // A white backing so the bar reads on any map.
    for x in 4..(len as i64 + 40) {
        for y in (y0 as i64 - 14)..(y0 as i64 + 5) {
            canvas.put(x, y, FREE);
        }
    }
    canvas.line((x0, y0), (x0 + len, y0), 3.0, OCCUPIED, 0.0);
    canvas.line((x0, y0 - 5.0), (x0, y0 + 2.0), 2.0, OCCUPIED, 0.0);
    canvas.line(
        (x0 + len, y0 - 5.0),
        (x0 + len, y0 + 2.0),
        2.0,
        OCCUPIED,
        0.0,
    );
    let label = if bar_m < 1.0 {
        format!("{bar_m:.1}m")
    } else {
        format!("{bar_m:.0}m")
    };
    canvas.text(x0 as i64 + 4, y0 as i64 - 13, &label, 2, OCCUPIED);
}

/// The explored fraction over time in the box at (`x0`, `y0`), `w` × `h` pixels: axes, the
/// 90 % line (dashed), the curve, and the end time and fraction as labels.
fn draw_progress(
    canvas: &mut Canvas,
    progress: &[(f64, f64)],
    x0: usize,
    y0: usize,
    w: usize,
    h: usize,
) {
    let (left, bottom) = (x0 as f64 + 34.0, (y0 + h) as f64 - 22.0);
    let (right, top) = ((x0 + w) as f64 - 6.0, y0 as f64 + 16.0);
    let t_end = progress
        .iter()
        .map(|p| p.0)
        .fold(0.0f64, f64::max)
        .max(1e-9);
    let to = |t: f64, f: f64| {
        (
            left + (right - left) * (t / t_end),
            bottom - (bottom - top) * f.clamp(0.0, 1.0),
        )
    };
    canvas.line((left, bottom), (right, bottom), 1.5, OCCUPIED, 0.0);
    canvas.line((left, bottom), (left, top), 1.5, OCCUPIED, 0.0);
    canvas.line(to(0.0, 0.9), to(t_end, 0.9), 1.0, UNKNOWN, 5.0);
    for pair in progress.windows(2) {
        canvas.line(
            to(pair[0].0, pair[0].1),
            to(pair[1].0, pair[1].1),
            2.0,
            PATH,
            0.0,
        );
    }
    canvas.text(x0 as i64 + 2, top as i64 - 4, "100%", 2, OCCUPIED);
    canvas.text(x0 as i64 + 14, to(0.0, 0.9).1 as i64 - 4, "90", 2, OCCUPIED);
    canvas.text(left as i64 - 8, bottom as i64 + 6, "0", 2, OCCUPIED);
    let end_label = format!("{t_end:.0}s");
    canvas.text(
        right as i64 - 8 * end_label.len() as i64,
        bottom as i64 + 6,
        &end_label,
        2,
        OCCUPIED,
    );
    let last = progress.last().map_or(0.0, |p| p.1);
    canvas.text(
        left as i64 + 6,
        y0 as i64,
        &format!("{:.1}%", 100.0 * last),
        2,
        PATH,
    );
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
        assert_eq!(
            c.width,
            750 + PANEL_W,
            "the map, and the progress curve beside it"
        );
        assert_eq!(c.height, 750);
        let count = |rgb: Rgb| c.pixels.iter().filter(|p| **p == rgb).count();
        assert!(count(FREE) > 1000, "explored space is drawn");
        assert!(count(PATH) > 50, "the path is drawn");
        assert!(count(SAMPLE) > 10, "the last samples are drawn");
        assert!(count(CHOSEN) > 10, "the chosen view is highlighted");
        // Cut short at 120 s, the maze has frontiers left: drawn in their colour.
        assert!(count(FRONTIER) > 5, "the frontier cells are drawn");
        // The scale bar (black) sits on its white backing at the bottom left.
        let bar_row = 750 - 10;
        let black_in_bar = (8..40)
            .filter(|x| c.pixels[bar_row * c.width + x] == OCCUPIED)
            .count();
        assert!(
            black_in_bar > 20,
            "the scale bar is drawn ({black_in_bar} px)"
        );
        // The curve is drawn in the panel, beside the map.
        let curve = (750..c.width)
            .flat_map(|x| (0..PANEL_H).map(move |y| (x, y)))
            .filter(|(x, y)| c.pixels[y * c.width + x] == PATH)
            .count();
        assert!(curve > 100, "the progress curve is drawn ({curve} px)");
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
