//! Map files: ROS map_server maps (a YAML file naming a PGM, PNG or BMP image) and the authors'
//! text grids.
//!
//! map_server semantics, as nav2_map_server's `map_io.cpp` implements them (`image`, `resolution`,
//! `origin: [x, y, yaw]`, `negate`, `occupied_thresh`, `free_thresh`, `mode: trinary | scale | raw`):
//! pixel column = x index, pixel row = `height − 1 − y` index; `shade` = the mean of the pixel's
//! colour channels in `0..=1` (in trinary mode the alpha channel, where there is one, is averaged in
//! as a fourth channel); occupancy `p = 1 − shade` (`shade` when negated); `p > occupied_thresh`
//! occupied, `p < free_thresh` free, otherwise unknown. Scale mode: a pixel that is not fully opaque
//! is unknown, and the intermediate probabilities map_server would keep are unknown in our
//! three-state grid. Raw mode: the value `round(255 · shade)` is the occupancy in percent (`0..=100`,
//! negate ignored, as map_io does), read against the same thresholds; other values are unknown.
//! Maps are saved as trinary PGM only. Text grids: line i = x index i, character j = y index j, `.`
//! free, `#` occupied, `?` unknown.
//!
//! Parsing works on bytes and strings ([`parse_map_yaml`], [`parse_map_image`], [`parse_text_grid`]) so that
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

/// A decoded map image (any format [`parse_map_image`] reads), row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct MapImage {
    image: image::DynamicImage,
}

/// Largest map image decoded, bytes of decoded pixels (a 16-bit RGBA image of 134 M pixels, an
/// 8-bit greyscale one of 1 G): a header asking for more is refused before anything is allocated.
pub const MAX_MAP_IMAGE_BYTES: u64 = 1 << 30;

/// Largest side of a map image, pixels (a 0.05 m map of 3.2 km).
pub const MAX_MAP_IMAGE_SIDE: u32 = 1 << 16;

/// Most pixels a map image may have (268 M: a 0.05 m map of 16384² cells, 820 m a side), checked
/// from the header before decoding: a compressed PNG of a few MB could otherwise make the decoder,
/// and then the grid, allocate gigabytes.
pub const MAX_MAP_IMAGE_PIXELS: u64 = 1 << 28;

impl MapImage {
    /// Pixels per row.
    pub fn width(&self) -> usize {
        self.image.width() as usize
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.image.height() as usize
    }

    /// The decoded pixels, as the `image` crate holds them (greyscale, grey + alpha, RGB or RGBA,
    /// 8 or 16 bits a channel).
    pub fn image(&self) -> &image::DynamicImage {
        &self.image
    }
}

/// Decodes a map image as map_server reads it in practice: PGM/PNM (binary or ASCII, 8 or 16
/// bits), PNG (greyscale, grey + alpha, RGB, RGBA, palette) or BMP, told apart by their content
/// (the file name does not matter). The header is checked before the pixels are allocated: at most
/// [`MAX_MAP_IMAGE_SIDE`] a side, [`MAX_MAP_IMAGE_PIXELS`] pixels and [`MAX_MAP_IMAGE_BYTES`]
/// decoded, and a PNM's pixel count must fit the bytes that are there. `path` only names the source in errors.
pub fn parse_map_image(bytes: &[u8], path: &Path) -> Result<MapImage, MapFileError> {
    use image::ImageFormat;
    if bytes.is_empty() {
        return Err(err(path, "empty file"));
    }
    let format = image::guess_format(bytes)
        .ok()
        .filter(|f| matches!(f, ImageFormat::Pnm | ImageFormat::Png | ImageFormat::Bmp))
        .ok_or_else(|| {
            let magic = String::from_utf8_lossy(&bytes[..bytes.len().min(4)]).into_owned();
            err(
                path,
                format!("not an image map_server reads (PGM, PNG or BMP; the file starts with {magic:?})"),
            )
        })?;
    let reader = |bytes| {
        let mut r = image::ImageReader::with_format(std::io::Cursor::new(bytes), format);
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(MAX_MAP_IMAGE_SIDE);
        limits.max_image_height = Some(MAX_MAP_IMAGE_SIDE);
        limits.max_alloc = Some(MAX_MAP_IMAGE_BYTES);
        r.limits(limits);
        r
    };
    let decode_err = |e: image::ImageError| {
        match e {
        image::ImageError::Limits(l) => err(
            path,
            format!("{format:?} image larger than a map image may be ({MAX_MAP_IMAGE_SIDE} pixels a side, {MAX_MAP_IMAGE_BYTES} bytes decoded): {l}"),
        ),
        e => err(path, format!("{format:?} image that does not decode: {e}")),
    }
    };
    let (width, height) = reader(bytes).into_dimensions().map_err(decode_err)?;
    let pixels = u64::from(width) * u64::from(height);
    if width == 0 || height == 0 {
        return Err(err(path, format!("image of {width}×{height} pixels")));
    }
    if pixels > MAX_MAP_IMAGE_PIXELS {
        return Err(err(
            path,
            format!("{format:?} image of {width}×{height} pixels is larger than a map image may be ({MAX_MAP_IMAGE_PIXELS} pixels)"),
        ));
    }
    // A PNM stores every pixel uncompressed (a PBM 8 to a byte at best): a header that declares
    // more pixels than the file can hold is truncated, whatever the limits allow.
    if format == ImageFormat::Pnm && pixels > 8 * bytes.len() as u64 {
        return Err(err(
            path,
            format!(
                "PNM data truncated: the header declares {width}×{height} pixels, a {}-byte file holds at most {}",
                bytes.len(),
                8 * bytes.len()
            ),
        ));
    }
    let image = reader(bytes).decode().map_err(|e| match e {
        image::ImageError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => err(
            path,
            format!("{format:?} data truncated: the header declares {width}×{height} pixels, the {}-byte file ends before the last of them", bytes.len()),
        ),
        e => decode_err(e),
    })?;
    Ok(MapImage { image })
}

/// The cell of one pixel under nav2_map_server's `map_io` rules (module docs): `colour` is the mean
/// of the pixel's colour channels and `alpha` its opacity, both in `0..=1` (alpha `None` for an
/// image without one).
fn cell_of_pixel(meta: &MapYaml, colour: f64, alpha: Option<f64>) -> Cell {
    let by_thresholds = |occ: f64| {
        if occ > meta.occupied_thresh {
            Cell::Occupied
        } else if occ < meta.free_thresh {
            Cell::Free
        } else {
            Cell::Unknown
        }
    };
    let occupancy = |shade: f64| if meta.negate { shade } else { 1.0 - shade };
    match meta.mode {
        MapMode::Raw => {
            // The value itself is the occupancy in percent (negate does not apply, as in map_io).
            let v = (colour * 255.0).round();
            if (0.0..=100.0).contains(&v) {
                by_thresholds(v / 100.0)
            } else {
                Cell::Unknown
            }
        }
        // map_io averages the alpha channel in with the colour channels in trinary mode.
        MapMode::Trinary => by_thresholds(occupancy(match alpha {
            Some(a) => (3.0 * colour + a) / 4.0,
            None => colour,
        })),
        MapMode::Scale if alpha.is_some_and(|a| a < 1.0) => Cell::Unknown,
        MapMode::Scale => by_thresholds(occupancy(colour)),
    }
}

/// Fills `g` from `img`'s pixels (pixel column = x, row = `height − 1 − y`).
fn fill_from_pixels<P>(
    g: &mut OccupancyGrid,
    meta: &MapYaml,
    img: &image::ImageBuffer<P, Vec<P::Subpixel>>,
) where
    P: image::Pixel,
    P::Subpixel: num_traits::ToPrimitive,
{
    use num_traits::ToPrimitive;
    let max = <P::Subpixel as image::Primitive>::DEFAULT_MAX_VALUE
        .to_f64()
        .unwrap_or(1.0);
    let colours = usize::from(P::CHANNEL_COUNT) - usize::from(P::HAS_ALPHA);
    let height = img.height() as usize;
    for (col, row, p) in img.enumerate_pixels() {
        let ch = p.channels();
        let value = |c: &P::Subpixel| c.to_f64().unwrap_or(0.0) / max;
        let colour = ch[..colours].iter().map(value).sum::<f64>() / colours as f64;
        let alpha = P::HAS_ALPHA.then(|| value(&ch[colours]));
        g.set(
            col as usize,
            height - 1 - row as usize,
            cell_of_pixel(meta, colour, alpha),
        );
    }
}

/// Builds the occupancy grid of a map image under map_server semantics (module docs).
pub fn grid_from_image(meta: &MapYaml, img: &MapImage) -> OccupancyGrid {
    use image::DynamicImage as D;
    let mut g = OccupancyGrid::new(
        img.width(),
        img.height(),
        meta.resolution_m,
        Point2::new(meta.origin[0], meta.origin[1]),
        Cell::Unknown,
    );
    match &img.image {
        D::ImageLuma8(b) => fill_from_pixels(&mut g, meta, b),
        D::ImageLumaA8(b) => fill_from_pixels(&mut g, meta, b),
        D::ImageRgb8(b) => fill_from_pixels(&mut g, meta, b),
        D::ImageRgba8(b) => fill_from_pixels(&mut g, meta, b),
        D::ImageLuma16(b) => fill_from_pixels(&mut g, meta, b),
        D::ImageLumaA16(b) => fill_from_pixels(&mut g, meta, b),
        D::ImageRgb16(b) => fill_from_pixels(&mut g, meta, b),
        D::ImageRgba16(b) => fill_from_pixels(&mut g, meta, b),
        other => fill_from_pixels(&mut g, meta, &other.to_rgba16()),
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
    let img = parse_map_image(&bytes, &image_path)?;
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

    /// CRC-32 (IEEE, as PNG chunks carry it).
    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = !0u32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 == 1 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }

    /// Greyscale pixels of an image.
    fn grey(img: &MapImage) -> Vec<u8> {
        img.image().to_luma8().into_raw()
    }

    /// `meta` with another mode and negate.
    fn with(mode: MapMode, negate: bool) -> MapYaml {
        MapYaml {
            mode,
            negate,
            ..parse_map_yaml(YAML, Path::new("m.yaml")).unwrap()
        }
    }

    /// `img` encoded as `format` by the `image` crate.
    fn encoded(img: &image::DynamicImage, format: image::ImageFormat) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        img.write_to(&mut out, format).expect("encode");
        out.into_inner()
    }

    /// A 3 × 2 grid with each of the three states, as `pgm_bytes` writes it.
    fn three_states() -> OccupancyGrid {
        let mut g = OccupancyGrid::new(3, 2, 0.5, Point2::new(-1.0, 2.0), Cell::Free);
        g.set(2, 0, Cell::Occupied);
        g.set(0, 1, Cell::Unknown);
        g
    }

    #[test]
    fn pgm_round_trip_keeps_cells_and_orientation() {
        let g = three_states();
        let img = parse_map_image(&pgm_bytes(&g), Path::new("m.pgm")).unwrap();
        // Row 0 of the image is the top, i.e. y = 1.
        assert_eq!(grey(&img), vec![205, 254, 254, 254, 254, 0]);
        let meta = parse_map_yaml(YAML, Path::new("m.yaml")).unwrap();
        assert_eq!(grid_from_image(&meta, &img), g);
    }

    #[test]
    fn the_same_map_as_pgm_png_and_bmp_loads_to_the_same_grid() {
        let g = three_states();
        let pgm = pgm_bytes(&g);
        let luma = parse_map_image(&pgm, Path::new("m.pgm")).unwrap().image;
        let dir = std::env::temp_dir().join(format!("vantage-mapfile-fmt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let files = [
            ("m.pgm", pgm.clone()),
            ("m.png", encoded(&luma, image::ImageFormat::Png)),
            // BMP has no greyscale: an RGB image of the same shades.
            (
                "m.bmp",
                encoded(
                    &image::DynamicImage::ImageRgb8(luma.to_rgb8()),
                    image::ImageFormat::Bmp,
                ),
            ),
            // A grey + alpha PNG, fully opaque (read in scale mode: in trinary mode map_io averages
            // alpha in, which turns 205 free), and a PNG named .pgm (the content decides).
            (
                "ga.png",
                encoded(
                    &image::DynamicImage::ImageLumaA8(luma.to_luma_alpha8()),
                    image::ImageFormat::Png,
                ),
            ),
            ("png-named.pgm", encoded(&luma, image::ImageFormat::Png)),
        ];
        for (name, bytes) in files {
            std::fs::write(dir.join(name), &bytes).unwrap();
            let yaml = dir.join(format!("{name}.yaml"));
            let mode = if name == "ga.png" {
                "mode: scale\n"
            } else {
                ""
            };
            std::fs::write(&yaml, YAML.replace("m.pgm", name) + mode).unwrap();
            assert_eq!(load_map_yaml(&yaml).unwrap(), g, "{name}");
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn each_mode_and_negate_reads_pixels_as_map_io_does() {
        // Grey + alpha pixels (value, alpha), one per column of a 6 × 1 image.
        let px: [(u8, u8); 6] = [
            (0, 255),
            (254, 255),
            (205, 255),
            (254, 0),
            (0, 128),
            (100, 255),
        ];
        let img = MapImage {
            image: image::DynamicImage::ImageLumaA8(image::ImageBuffer::from_fn(6, 1, |x, _| {
                image::LumaA([px[x as usize].0, px[x as usize].1])
            })),
        };
        let cells = |meta: &MapYaml| {
            let g = grid_from_image(meta, &img);
            (0..6).map(|x| g.get(x, 0)).collect::<Vec<_>>()
        };
        use Cell::{Free as F, Occupied as O, Unknown as U};
        // Trinary: alpha is averaged in as a fourth channel (map_io's "existing behaviour"), so an
        // opaque black pixel is p 0.75, an opaque 205 (map_saver's unknown) p 0.15 → free;
        // (254, 0): shade 0.747, p 0.253 → unknown; (0, 128): shade 0.125, p 0.875 → occupied.
        assert_eq!(cells(&with(MapMode::Trinary, false)), [O, F, F, U, O, U]);
        // Scale: a pixel that is not opaque is unknown, whatever its value.
        assert_eq!(cells(&with(MapMode::Scale, false)), [O, F, U, U, U, U]);
        // Negate: white is occupied, black free.
        assert_eq!(cells(&with(MapMode::Trinary, true)), [U, O, O, O, F, U]);
        assert_eq!(cells(&with(MapMode::Scale, true)), [F, O, O, U, U, U]);
        // Raw: the value is the occupancy in percent (0 free, 100 occupied, above 100 unknown),
        // and negate does not change it.
        assert_eq!(cells(&with(MapMode::Raw, false)), [F, U, U, U, F, O]);
        assert_eq!(cells(&with(MapMode::Raw, true)), [F, U, U, U, F, O]);
        // RGB: the mean of the channels. Pure red is shade 1/3, p 0.67 → occupied.
        let red = MapImage {
            image: image::DynamicImage::ImageRgb8(image::ImageBuffer::from_pixel(
                1,
                1,
                image::Rgb([255, 0, 0]),
            )),
        };
        assert_eq!(
            grid_from_image(&with(MapMode::Trinary, false), &red).get(0, 0),
            O
        );
        // 16-bit greyscale: full precision (65535 = white = free).
        let wide =
            parse_map_image(b"P5\n2 1\n65535\n\xff\xff\x00\x00", Path::new("w.pgm")).unwrap();
        let g = grid_from_image(&with(MapMode::Trinary, false), &wide);
        assert_eq!((g.get(0, 0), g.get(1, 0)), (F, O));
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
        let e = parse_map_image(b"P5\n4 4\n255\n\x00\x00", Path::new("t.pgm")).unwrap_err();
        assert!(
            e.to_string().contains("t.pgm") && e.to_string().contains("truncated"),
            "{e}"
        );
        let e = parse_map_image(b"GIF89a\x01\x00\x01\x00", Path::new("c.pgm")).unwrap_err();
        assert!(
            e.to_string().contains("not an image map_server reads"),
            "{e}"
        );
        let e = parse_map_image(b"", Path::new("e.pgm")).unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
        // A PNG cut short names the file and the format.
        let png = encoded(
            &image::DynamicImage::ImageLuma8(image::ImageBuffer::from_pixel(
                64,
                64,
                image::Luma([9]),
            )),
            image::ImageFormat::Png,
        );
        let e = parse_map_image(&png[..png.len() / 2], Path::new("cut.png")).unwrap_err();
        assert!(
            e.to_string().contains("cut.png") && e.to_string().contains("Png"),
            "{e}"
        );
    }

    #[test]
    fn an_image_header_is_checked_before_allocating() {
        // Issue 9: this 35-byte P2 file made `Vec::with_capacity` panic (capacity overflow).
        let p2 = b"P2\n4000000000 4000000000\n255\n0 0 0\n";
        assert_eq!(p2.len(), 35);
        let e = parse_map_image(p2, Path::new("huge.pgm"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("huge.pgm") && e.contains("larger than a map image"),
            "{e}"
        );
        // Within the side limit, but more pixels than the file holds.
        let e = parse_map_image(b"P5\n1000 1000\n255\n\x00\x00", Path::new("b.pgm"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("b.pgm") && e.contains("truncated"), "{e}");
        // A PNG header asking for 65536² pixels (4 GiB) is refused by the decoded-size limit.
        let mut png = encoded(
            &image::DynamicImage::ImageLuma8(image::ImageBuffer::from_pixel(
                2,
                2,
                image::Luma([9]),
            )),
            image::ImageFormat::Png,
        );
        // IHDR: width and height at bytes 16..24, its CRC (over bytes 12..29) at 29..33.
        let resize = |png: &mut Vec<u8>, w: u32, h: u32| {
            png[16..20].copy_from_slice(&w.to_be_bytes());
            png[20..24].copy_from_slice(&h.to_be_bytes());
            let crc = crc32(&png[12..29]);
            png[29..33].copy_from_slice(&crc.to_be_bytes());
        };
        resize(&mut png, 65535, 65535);
        let e = parse_map_image(&png, Path::new("big.png"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("big.png") && e.contains("larger than a map image"),
            "{e}"
        );
        // 20000²: within the side limit, over the pixel count: refused from the header, before
        // the decoder would allocate 400 MB for a 70-byte file.
        resize(&mut png, 20000, 20000);
        let e = parse_map_image(&png, Path::new("bomb.png"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("bomb.png") && e.contains("268435456 pixels"),
            "{e}"
        );
        // A width that overflows 32 bits.
        let big = format!("P5\n{} 3\n255\n\x00", usize::MAX / 2);
        let e = parse_map_image(big.as_bytes(), Path::new("o.pgm"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("o.pgm"), "{e}");
        // 16-bit binary data: width × height × 2 bytes are needed, not width × height.
        let e = parse_map_image(b"P5\n2 1\n65535\n\x00\x01", Path::new("w.pgm")).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
        let ok = parse_map_image(b"P5\n2 1\n65535\n\xff\xff\x00\x00", Path::new("w.pgm")).unwrap();
        assert_eq!(grey(&ok), vec![255, 0]);
        // The smallest ASCII image still parses.
        assert_eq!(
            grey(&parse_map_image(b"P2 1 1 255 7", Path::new("s.pgm")).unwrap()),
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
        assert!(
            e.contains("m.pgm") && e.contains("larger than a map image"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn ascii_pgm_and_text_grids_parse() {
        let img = parse_map_image(b"P2\n# comment\n2 1\n255\n0 254\n", Path::new("a.pgm")).unwrap();
        assert_eq!(grey(&img), vec![0, 254]);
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
