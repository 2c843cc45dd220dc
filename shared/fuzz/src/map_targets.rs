//! The map-file targets: they need only `vantage-core`, so they also build without the `full`
//! feature (the light cargo-fuzz workspace `fuzz/core/`, instrumented in minutes instead of the
//! hour the full dependency tree takes on 2 cores).

use std::path::Path;

/// A map_server YAML file.
pub fn map_yaml(bytes: &[u8]) {
    if let Ok(text) = std::str::from_utf8(bytes) {
        let _ = vantage_core::mapfile::parse_map_yaml(text, Path::new("fuzz.yaml"));
    }
}

/// A map image (PGM, PNG or BMP), and the grid built from it under each mode.
pub fn map_image(bytes: &[u8]) {
    use vantage_core::mapfile::{grid_from_image, parse_map_image, MapMode, MapYaml};
    if let Ok(img) = parse_map_image(bytes, Path::new("fuzz.img")) {
        for (mode, negate) in [
            (MapMode::Trinary, false),
            (MapMode::Scale, true),
            (MapMode::Raw, false),
        ] {
            let meta = MapYaml {
                image: "fuzz.img".into(),
                resolution_m: 0.05,
                origin: [0.0, 0.0, 0.0],
                negate,
                occupied_thresh: 0.65,
                free_thresh: 0.196,
                mode,
            };
            let g = grid_from_image(&meta, &img);
            assert_eq!((g.size_x(), g.size_y()), (img.width(), img.height()));
        }
    }
}

/// The authors' text grids.
pub fn text_grid(bytes: &[u8]) {
    if let Ok(text) = std::str::from_utf8(bytes) {
        if let Ok(g) = vantage_core::mapfile::parse_text_grid(text, 0.2, Path::new("fuzz.txt")) {
            assert_eq!(
                vantage_core::mapfile::parse_text_grid(
                    &vantage_core::mapfile::text_grid(&g),
                    0.2,
                    Path::new("again.txt")
                )
                .ok(),
                Some(g),
                "a parsed text grid does not round-trip"
            );
        }
    }
}
