//! Map files: ROS map_server maps (a YAML file naming a PGM image) and the authors' text grids.
//!
//! map_server semantics (`image`, `resolution`, `origin: [x, y, yaw]`, `negate`, `occupied_thresh`,
//! `free_thresh`, `mode: trinary | scale | raw`): pixel column = x index, pixel row = `height − 1 − y`
//! index; `p = (255 − v) / 255` (or `v / 255` when negated); `p > occupied_thresh` occupied,
//! `p < free_thresh` free, otherwise unknown. Text grids: line i = x index i, character j = y index j,
//! `.` free, `#` occupied, `?` unknown.
//!
//! Parsing works on bytes and strings ([`parse_map_yaml`], [`parse_pgm`], [`parse_text_grid`]) so that
//! maps can be embedded; the `load_*`/`save_*` functions add the file handling and name the file in
//! every error.

use crate::grid::{Cell, OccupancyGrid};
use nalgebra::Point2;
use std::path::{Path, PathBuf};

/// A map file that could not be read or is inconsistent.
#[derive(Debug, thiserror::Error)]
#[error("map file {}: {problem}", path.display())]
pub struct MapFileError {
    /// The file at fault.
    pub path: PathBuf,
    /// What is wrong with it.
    pub problem: String,
}

fn err(path: &Path, problem: impl Into<String>) -> MapFileError {
    MapFileError {
        path: path.to_path_buf(),
        problem: problem.into(),
    }
}

/// How pixel values map to occupancy (map_server `mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapMode {
    /// Free / occupied / unknown by the two thresholds.
    Trinary,
    /// Like trinary for our three-state grid (intermediate probabilities are not kept).
    Scale,
    /// Pixel value is the occupancy in percent (0…100); other values are unknown.
    Raw,
}

/// The metadata of a map_server YAML file.
#[derive(Clone, Debug, PartialEq)]
pub struct MapYaml {
    /// Image file name, relative to the YAML file's folder.
    pub image: String,
    /// Metres per pixel.
    pub resolution_m: f64,
    /// Map-frame pose of the lower-left pixel's corner: x (m), y (m), yaw (rad; must be 0 here).
    pub origin: [f64; 3],
    /// Whether white means occupied.
    pub negate: bool,
    /// Occupancy probability above which a pixel is occupied.
    pub occupied_thresh: f64,
    /// Occupancy probability below which a pixel is free.
    pub free_thresh: f64,
    /// Interpretation of pixel values.
    pub mode: MapMode,
}

/// The keys of a map_server YAML as written (map_server ignores other keys, and so do we). Numbers
/// stay YAML values until checked, so `nan` or `"0.05"` get an error that names the key.
#[derive(serde::Deserialize)]
struct RawMapYaml {
    image: Option<String>,
    resolution: Option<serde_yaml_ng::Value>,
    origin: Option<Vec<serde_yaml_ng::Value>>,
    negate: Option<serde_yaml_ng::Value>,
    occupied_thresh: Option<serde_yaml_ng::Value>,
    free_thresh: Option<serde_yaml_ng::Value>,
    mode: Option<String>,
}

/// Parses a map_server YAML file's text (with a YAML parser: comments, quoting and flow or block
/// lists as YAML has them). `path` only names the source in errors.
pub fn parse_map_yaml(text: &str, path: &Path) -> Result<MapYaml, MapFileError> {
    let raw: RawMapYaml =
        serde_yaml_ng::from_str(text).map_err(|e| err(path, format!("not a map YAML: {e}")))?;
    let number = |key: &str, v: &serde_yaml_ng::Value| -> Result<f64, MapFileError> {
        let x = match v {
            serde_yaml_ng::Value::Number(n) => n.as_f64(),
            serde_yaml_ng::Value::String(s) => s.trim().parse::<f64>().ok(),
            _ => None,
        };
        x.filter(|x| x.is_finite())
            .ok_or_else(|| err(path, format!("`{key}` must be a finite number, got {v:?}")))
    };
    let image = raw.image;
    let resolution = raw
        .resolution
        .as_ref()
        .map(|r| number("resolution", r))
        .transpose()?;
    let origin = match raw.origin.as_deref() {
        None => None,
        Some([x, y, yaw]) => Some([
            number("origin", x)?,
            number("origin", y)?,
            number("origin", yaw)?,
        ]),
        Some(other) => {
            return Err(err(
                path,
                format!("`origin` must be [x, y, yaw], got {other:?}"),
            ))
        }
    };
    let negate = match raw.negate {
        None => false,
        Some(serde_yaml_ng::Value::Bool(b)) => b,
        Some(serde_yaml_ng::Value::Number(n)) if n.as_u64() == Some(0) => false,
        Some(serde_yaml_ng::Value::Number(n)) if n.as_u64() == Some(1) => true,
        Some(other) => return Err(err(path, format!("`negate` must be 0 or 1, got {other:?}"))),
    };
    let occupied_thresh = match &raw.occupied_thresh {
        Some(v) => number("occupied_thresh", v)?,
        None => 0.65,
    };
    let free_thresh = match &raw.free_thresh {
        Some(v) => number("free_thresh", v)?,
        None => 0.196,
    };
    let mode = match raw.mode.as_deref() {
        None | Some("trinary") => MapMode::Trinary,
        Some("scale") => MapMode::Scale,
        Some("raw") => MapMode::Raw,
        Some(other) => {
            return Err(err(
                path,
                format!("unknown mode `{other}` (trinary, scale, raw)"),
            ))
        }
    };
    let image = image.ok_or_else(|| err(path, "missing key `image`"))?;
    let resolution_m = resolution.ok_or_else(|| err(path, "missing key `resolution`"))?;
    let origin = origin.ok_or_else(|| err(path, "missing key `origin`"))?;
    if resolution_m <= 0.0 {
        return Err(err(
            path,
            format!("`resolution` must be > 0, got {resolution_m}"),
        ));
    }
    if origin[2].abs() > 1e-9 {
        return Err(err(
            path,
            format!(
                "rotated maps are not supported: origin yaw is {}",
                origin[2]
            ),
        ));
    }
    if !(0.0..=1.0).contains(&free_thresh)
        || !(0.0..=1.0).contains(&occupied_thresh)
        || free_thresh > occupied_thresh
    {
        return Err(err(
            path,
            format!("thresholds must satisfy 0 ≤ free_thresh ({free_thresh}) ≤ occupied_thresh ({occupied_thresh}) ≤ 1"),
        ));
    }
    Ok(MapYaml {
        image,
        resolution_m,
        origin,
        negate,
        occupied_thresh,
        free_thresh,
        mode,
    })
}

/// A greyscale image: width × height 8-bit values, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Pgm {
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Row-major pixels, scaled to 0…255.
    pub pixels: Vec<u8>,
}

/// Parses a binary (P5) or ASCII (P2) PGM with maxval ≤ 65535 (scaled to 8 bits).
pub fn parse_pgm(bytes: &[u8], path: &Path) -> Result<Pgm, MapFileError> {
    let mut pos = 0;
    let mut token = |bytes: &[u8]| -> Option<String> {
        loop {
            while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
                pos += 1;
            }
            if pos < bytes.len() && bytes[pos] == b'#' {
                while pos < bytes.len() && bytes[pos] != b'\n' {
                    pos += 1;
                }
                continue;
            }
            break;
        }
        let start = pos;
        while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        (pos > start).then(|| String::from_utf8_lossy(&bytes[start..pos]).into_owned())
    };
    let magic = token(bytes).ok_or_else(|| err(path, "empty file"))?;
    if magic != "P5" && magic != "P2" {
        return Err(err(
            path,
            format!("not a PGM image (magic `{magic}`, expected P5 or P2)"),
        ));
    }
    let mut header_number = |what: &str| -> Result<usize, MapFileError> {
        token(bytes)
            .and_then(|t| t.parse::<usize>().ok())
            .ok_or_else(|| err(path, format!("PGM header: missing or bad {what}")))
    };
    let width = header_number("width")?;
    let height = header_number("height")?;
    let maxval = header_number("maxval")?;
    if width == 0 || height == 0 || maxval == 0 || maxval > 65535 {
        return Err(err(
            path,
            format!("PGM header: bad size {width}×{height} or maxval {maxval}"),
        ));
    }
    // The header is outside data: the pixel count is checked against the bytes that are actually
    // there before anything is allocated for it (a 35-byte file must not ask for 16 EB).
    let n = width.checked_mul(height).ok_or_else(|| {
        err(
            path,
            format!("PGM header: {width}×{height} pixels overflow the address space"),
        )
    })?;
    let scale = |v: usize| ((v.min(maxval) * 255 + maxval / 2) / maxval) as u8;
    let pixels = if magic == "P5" {
        let data = &bytes[(pos + 1).min(bytes.len())..];
        let bpp = if maxval > 255 { 2 } else { 1 };
        if n.checked_mul(bpp).is_none_or(|need| data.len() < need) {
            return Err(err(
                path,
                format!(
                    "PGM data truncated: {} bytes for {width}×{height} pixels of {bpp} byte(s)",
                    data.len()
                ),
            ));
        }
        (0..n)
            .map(|i| {
                let v = if bpp == 2 {
                    (data[2 * i] as usize) << 8 | data[2 * i + 1] as usize
                } else {
                    data[i] as usize
                };
                scale(v)
            })
            .collect()
    } else {
        // Every ASCII pixel takes at least one digit and a separator: a header that declares more
        // pixels than the file could hold is refused before allocating.
        let most = bytes.len().div_ceil(2);
        if n > most {
            return Err(err(
                path,
                format!(
                    "PGM data truncated: the header declares {width}×{height} pixels, a {}-byte file holds at most {most}",
                    bytes.len()
                ),
            ));
        }
        let mut px = Vec::with_capacity(n);
        for i in 0..n {
            let v = token(bytes)
                .and_then(|t| t.parse::<usize>().ok())
                .ok_or_else(|| err(path, format!("PGM data: pixel {i} missing or not a number")))?;
            px.push(scale(v));
        }
        px
    };
    Ok(Pgm {
        width,
        height,
        pixels,
    })
}

/// Builds the occupancy grid of an image under map_server semantics.
pub fn grid_from_image(meta: &MapYaml, img: &Pgm) -> OccupancyGrid {
    let mut g = OccupancyGrid::new(
        img.width,
        img.height,
        meta.resolution_m,
        Point2::new(meta.origin[0], meta.origin[1]),
        Cell::Unknown,
    );
    for row in 0..img.height {
        for col in 0..img.width {
            let v = img.pixels[row * img.width + col];
            let cell = match meta.mode {
                MapMode::Raw => match v {
                    0..=100 if f64::from(v) / 100.0 > meta.occupied_thresh => Cell::Occupied,
                    0..=100 if f64::from(v) / 100.0 < meta.free_thresh => Cell::Free,
                    _ => Cell::Unknown,
                },
                MapMode::Trinary | MapMode::Scale => {
                    let p = if meta.negate {
                        f64::from(v) / 255.0
                    } else {
                        (255.0 - f64::from(v)) / 255.0
                    };
                    if p > meta.occupied_thresh {
                        Cell::Occupied
                    } else if p < meta.free_thresh {
                        Cell::Free
                    } else {
                        Cell::Unknown
                    }
                }
            };
            g.set(col, img.height - 1 - row, cell);
        }
    }
    g
}

/// Loads a map_server map (YAML + the image it names).
pub fn load_map_yaml(yaml_path: &Path) -> Result<OccupancyGrid, MapFileError> {
    let text = std::fs::read_to_string(yaml_path)
        .map_err(|e| err(yaml_path, format!("cannot read: {e}")))?;
    let meta = parse_map_yaml(&text, yaml_path)?;
    let image_path = yaml_path
        .parent()
        .unwrap_or(Path::new("."))
        .join(&meta.image);
    let bytes = std::fs::read(&image_path).map_err(|e| {
        err(
            &image_path,
            format!("cannot read image named by {}: {e}", yaml_path.display()),
        )
    })?;
    let img = parse_pgm(&bytes, &image_path)?;
    Ok(grid_from_image(&meta, &img))
}

/// The PGM (P5) image of a grid in map_server's trinary convention (254 free, 0 occupied, 205 unknown).
pub fn pgm_bytes(grid: &OccupancyGrid) -> Vec<u8> {
    let (w, h) = (grid.size_x(), grid.size_y());
    let mut out = format!("P5\n{w} {h}\n255\n").into_bytes();
    for row in 0..h {
        for col in 0..w {
            out.push(match grid.get(col, h - 1 - row) {
                Cell::Free => 254,
                Cell::Occupied => 0,
                Cell::Unknown => 205,
            });
        }
    }
    out
}

/// Writes `grid` as `<yaml_path>` + a PGM beside it with the same stem.
pub fn save_map_yaml(grid: &OccupancyGrid, yaml_path: &Path) -> Result<(), MapFileError> {
    let image = yaml_path.with_extension("pgm");
    let image_name = image
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| err(yaml_path, "path has no file name"))?;
    std::fs::write(&image, pgm_bytes(grid))
        .map_err(|e| err(&image, format!("cannot write: {e}")))?;
    let o = grid.origin_m();
    let yaml = format!(
        "image: {image_name}\nmode: trinary\nresolution: {}\norigin: [{}, {}, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
        grid.resolution_m(),
        o.x,
        o.y
    );
    std::fs::write(yaml_path, yaml).map_err(|e| err(yaml_path, format!("cannot write: {e}")))
}

/// Parses a text grid (line i = x index, character j = y index; `.` free, `#` occupied, `?` unknown).
pub fn parse_text_grid(
    text: &str,
    resolution_m: f64,
    path: &Path,
) -> Result<OccupancyGrid, MapFileError> {
    let lines: Vec<&str> = text
        .lines()
        .map(|l| l.trim_end_matches('\r'))
        .filter(|l| !l.is_empty())
        .collect();
    let Some(first) = lines.first() else {
        return Err(err(path, "empty text grid"));
    };
    let ny = first.chars().count();
    let mut g = OccupancyGrid::new(
        lines.len(),
        ny,
        resolution_m,
        Point2::origin(),
        Cell::Unknown,
    );
    for (x, line) in lines.iter().enumerate() {
        if line.chars().count() != ny {
            return Err(err(
                path,
                format!(
                    "line {} has {} cells, line 1 has {ny}",
                    x + 1,
                    line.chars().count()
                ),
            ));
        }
        for (y, ch) in line.chars().enumerate() {
            let c = match ch {
                '.' => Cell::Free,
                '#' => Cell::Occupied,
                '?' => Cell::Unknown,
                other => {
                    return Err(err(
                        path,
                        format!(
                            "line {}, column {}: unexpected character `{other}`",
                            x + 1,
                            y + 1
                        ),
                    ))
                }
            };
            g.set(x, y, c);
        }
    }
    Ok(g)
}

/// The text grid of `grid` (see [`parse_text_grid`]).
pub fn text_grid(grid: &OccupancyGrid) -> String {
    let mut s = String::with_capacity(grid.size_x() * (grid.size_y() + 1));
    for x in 0..grid.size_x() {
        for y in 0..grid.size_y() {
            s.push(match grid.get(x, y) {
                Cell::Free => '.',
                Cell::Occupied => '#',
                Cell::Unknown => '?',
            });
        }
        s.push('\n');
    }
    s
}

/// Loads a text grid file.
pub fn load_text_grid(path: &Path, resolution_m: f64) -> Result<OccupancyGrid, MapFileError> {
    let text = std::fs::read_to_string(path).map_err(|e| err(path, format!("cannot read: {e}")))?;
    parse_text_grid(&text, resolution_m, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    const YAML: &str = "image: m.pgm\nresolution: 0.5\norigin: [-1.0, 2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";

    #[test]
    fn pgm_round_trip_keeps_cells_and_orientation() {
        let mut g = OccupancyGrid::new(3, 2, 0.5, Point2::new(-1.0, 2.0), Cell::Free);
        g.set(2, 0, Cell::Occupied);
        g.set(0, 1, Cell::Unknown);
        let img = parse_pgm(&pgm_bytes(&g), Path::new("m.pgm")).unwrap();
        // Row 0 of the image is the top, i.e. y = 1.
        assert_eq!(img.pixels, vec![205, 254, 254, 254, 254, 0]);
        let meta = parse_map_yaml(YAML, Path::new("m.yaml")).unwrap();
        assert_eq!(grid_from_image(&meta, &img), g);
    }

    #[test]
    fn map_server_yaml_is_read_as_yaml() {
        let p = Path::new("m.yaml");
        // As map_saver writes it, with a comment and a '#' inside a quoted file name.
        let m = parse_map_yaml(
            "image: \"floor#2.pgm\"  # the image\nresolution: 0.050000\norigin: [-10.000000, -10.000000, 0.000000]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\nmode: scale\nextra_key: ignored\n",
            p,
        )
        .expect("parses");
        assert_eq!(m.image, "floor#2.pgm");
        assert_eq!((m.resolution_m, m.origin), (0.05, [-10.0, -10.0, 0.0]));
        assert_eq!(
            (m.negate, m.free_thresh, m.mode),
            (false, 0.25, MapMode::Scale)
        );
        // Block lists and booleans are YAML too.
        let m = parse_map_yaml(
            "image: a.png\nresolution: 0.1\norigin:\n  - 1.5\n  - 2\n  - 0\nnegate: true\n",
            p,
        )
        .expect("parses");
        assert_eq!(
            (m.origin, m.negate, m.occupied_thresh),
            ([1.5, 2.0, 0.0], true, 0.65)
        );
        let e = parse_map_yaml(
            "image: a.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 2\n",
            p,
        )
        .unwrap_err();
        assert!(e.to_string().contains("negate"), "{e}");
        let e = parse_map_yaml("image: [unclosed\n", p).unwrap_err();
        assert!(e.to_string().contains("m.yaml"), "{e}");
    }

    #[test]
    fn bad_yaml_and_pgm_name_the_problem() {
        let p = Path::new("bad.yaml");
        let e = parse_map_yaml("image: a.pgm\norigin: [0, 0, 0]\n", p).unwrap_err();
        assert!(
            e.to_string().contains("bad.yaml") && e.to_string().contains("resolution"),
            "{e}"
        );
        let e = parse_map_yaml("image: a.pgm\nresolution: -1\norigin: [0,0,0]\n", p).unwrap_err();
        assert!(e.to_string().contains("> 0"), "{e}");
        let e = parse_map_yaml("image: a.pgm\nresolution: 0.1\norigin: [0,0]\n", p).unwrap_err();
        assert!(e.to_string().contains("origin"), "{e}");
        let e = parse_map_yaml("image: a.pgm\nresolution: nan\norigin: [0,0,0]\n", p).unwrap_err();
        assert!(e.to_string().contains("finite"), "{e}");
        let e = parse_pgm(b"P5\n4 4\n255\n\x00\x00", Path::new("t.pgm")).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
        let e = parse_pgm(b"P6\n1 1\n255\n\x00\x00\x00", Path::new("c.pgm")).unwrap_err();
        assert!(e.to_string().contains("not a PGM"), "{e}");
    }

    #[test]
    fn a_pgm_header_is_checked_against_the_bytes_before_allocating() {
        // Issue 9: this 35-byte P2 file made `Vec::with_capacity` panic (capacity overflow).
        let p2 = b"P2\n4000000000 4000000000\n255\n0 0 0\n";
        assert_eq!(p2.len(), 35);
        let e = parse_pgm(p2, Path::new("huge.pgm"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("huge.pgm") && e.contains("truncated"), "{e}");
        assert!(e.contains("4000000000×4000000000"), "{e}");
        // The same header in binary form, and one whose pixel count overflows usize.
        let e = parse_pgm(
            b"P5\n4000000000 4000000000\n65535\n\x00\x00",
            Path::new("b.pgm"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("b.pgm") && e.contains("truncated"), "{e}");
        let big = format!("P5\n{} 3\n255\n\x00", usize::MAX / 2);
        let e = parse_pgm(big.as_bytes(), Path::new("o.pgm"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("overflow"), "{e}");
        // 16-bit binary data: width × height × 2 bytes are needed, not width × height.
        let e = parse_pgm(b"P5\n2 1\n65535\n\x00\x01", Path::new("w.pgm")).unwrap_err();
        assert!(e.to_string().contains("2 byte"), "{e}");
        let ok = parse_pgm(b"P5\n2 1\n65535\n\xff\xff\x00\x00", Path::new("w.pgm")).unwrap();
        assert_eq!(ok.pixels, vec![255, 0]);
        // The smallest ASCII image still parses.
        assert_eq!(
            parse_pgm(b"P2 1 1 255 7", Path::new("s.pgm"))
                .unwrap()
                .pixels,
            vec![7]
        );
    }

    #[test]
    fn a_map_whose_image_is_bad_names_the_image_file() {
        let dir = std::env::temp_dir().join(format!("vantage-mapfile-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("m.pgm"),
            b"P2\n4000000000 4000000000\n255\n0 0 0\n",
        )
        .unwrap();
        std::fs::write(dir.join("m.yaml"), YAML).unwrap();
        let e = load_map_yaml(&dir.join("m.yaml")).unwrap_err().to_string();
        assert!(e.contains("m.pgm") && e.contains("truncated"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn ascii_pgm_and_text_grids_parse() {
        let img = parse_pgm(b"P2\n# comment\n2 1\n255\n0 254\n", Path::new("a.pgm")).unwrap();
        assert_eq!(img.pixels, vec![0, 254]);
        let g = parse_text_grid("#.?\n...\n", 0.2, Path::new("g.txt")).unwrap();
        assert_eq!(g.get(0, 2), Cell::Unknown);
        assert_eq!(text_grid(&g), "#.?\n...\n");
        let e = parse_text_grid("#.\n...\n", 0.2, Path::new("g.txt")).unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
        let e = parse_text_grid("#x\n", 0.2, Path::new("g.txt")).unwrap_err();
        assert!(e.to_string().contains("`x`"), "{e}");
    }

    #[test]
    fn files_round_trip_through_disk() {
        let dir = std::env::temp_dir().join(format!("vantage-mapfile-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut g = OccupancyGrid::new(5, 4, 0.25, Point2::new(1.0, -2.0), Cell::Free);
        g.set(4, 3, Cell::Occupied);
        let yaml = dir.join("w.yaml");
        save_map_yaml(&g, &yaml).unwrap();
        assert_eq!(load_map_yaml(&yaml).unwrap(), g);
        let e = load_map_yaml(&dir.join("missing.yaml")).unwrap_err();
        assert!(e.to_string().contains("missing.yaml"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
