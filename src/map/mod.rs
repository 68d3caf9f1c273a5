//! Occupancy maps with nav2 map_server semantics (`map.yaml` + PGM/PNG), world↔pixel
//! conversion, and a grid planner for pipeline-run.
//!
//! # How nav2's `map_io.cpp` turns an image into an occupancy grid
//! For every pixel (column `x`, image row `y`, row 0 at the top):
//! 1. `channels` = the red, green and blue quanta (16-bit, see [`raster`]); in **trinary** mode,
//!    if the image has an alpha channel, the alpha quantum (65535 = opaque) is appended too
//!    ("to preserve existing behavior": an opaque pixel is averaged with white).
//! 2. `shade = mean(channels) / 65535` (0 black … 1 white).
//! 3. `occ = shade` if `negate`, else `1 − shade`.
//! 4. The cell value:
//!    - trinary: `100` if `occupied_thresh < occ`; else `0` if `occ < free_thresh`; else `−1`.
//!    - scale: `−1` if the pixel is not fully opaque; else `100` if `occupied_thresh < occ`;
//!      else `0` if `occ < free_thresh`; else
//!      `rint((occ − free_thresh) / (occupied_thresh − free_thresh) · 100)` (round half to even).
//!    - raw: `v = round(shade · 255)` (half away from zero) from the RGB mean; `v` if
//!      `0 ≤ v ≤ 100`, else `−1`. `negate` and the thresholds play no part.
//! 5. The value is stored at `data[width · (height − y − 1) + x]`: grid row 0 is the **bottom**
//!    image row, as in `nav_msgs/OccupancyGrid`.
//!
//! # World ↔ pixel
//! `origin = [oₓ, o_y, yaw]` is the pose of the lower-left corner of the lower-left pixel
//! (`nav_msgs/MapMetaData.origin`). A world point `(x, y)` is first expressed in the grid's
//! frame, `u = cos(yaw)(x − oₓ) + sin(yaw)(y − o_y)`, `v = −sin(yaw)(x − oₓ) + cos(yaw)(y − o_y)`,
//! then lands at grid cell `(⌊u/res⌋, ⌊v/res⌋)`, i.e. image column `⌊u/res⌋` and image row
//! `H − 1 − ⌊v/res⌋`. With `yaw = 0` this is the familiar column `⌊(x − oₓ)/res⌋`, row
//! `H − 1 − ⌊(y − o_y)/res⌋`. A pixel's centre maps back to
//! `origin + R(yaw)·((col + ½)·res, (H − 1 − row + ½)·res)`. nav2's costmaps ignore the yaw
//! (the map_server documentation warns that many parts of the system do); RViz and the
//! message definition apply it, and so does this module.

pub mod meta;
pub mod planner;
pub mod raster;

use std::path::{Path, PathBuf};

use serde::Serialize;

pub use meta::{MapMetadata, MapMode};
pub use raster::{Raster, decode_image};

/// nav2's occupancy values (`nav2_util/occ_grid_values.hpp`).
pub const OCC_GRID_FREE: i8 = 0;
pub const OCC_GRID_OCCUPIED: i8 = 100;
pub const OCC_GRID_UNKNOWN: i8 = -1;

#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("invalid YAML: {0}")]
    Yaml(String),
    #[error("the map YAML has no '{0}' key")]
    MissingKey(&'static str),
    #[error("bad '{key}' in the map YAML: {reason}")]
    BadKey { key: &'static str, reason: String },
    #[error("cannot decode the map image: {0}")]
    Decode(String),
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: its image file {} does not exist", yaml.display(), image.display())]
    ImageMissing { yaml: PathBuf, image: PathBuf },
    #[error("{}: {source}", path.display())]
    InFile {
        path: PathBuf,
        #[source]
        source: Box<MapError>,
    },
}

/// An occupancy grid in `nav_msgs/OccupancyGrid` layout.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OccupancyGrid {
    pub width: usize,
    pub height: usize,
    pub resolution: f64,
    /// `[x, y, yaw]` of the lower-left corner of grid cell (0, 0).
    pub origin: [f64; 3],
    /// Row-major, **grid row 0 at the bottom** (nav2's order); values 0..=100 or −1.
    #[serde(skip)]
    pub data: Vec<i8>,
}

/// A pixel of the map image (row 0 at the top, as in the file).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Pixel {
    pub col: i64,
    pub row: i64,
}

impl OccupancyGrid {
    /// The occupancy grid nav2 would publish for this image and metadata.
    pub fn from_raster(raster: &Raster, meta: &MapMetadata) -> Self {
        let (w, h) = (raster.width, raster.height);
        let mut data = vec![OCC_GRID_UNKNOWN; w * h];
        for y in 0..h {
            for x in 0..w {
                let cell = occupancy_value(raster.pixel(x, y), raster.has_alpha, meta);
                data[w * (h - y - 1) + x] = cell;
            }
        }
        Self {
            width: w,
            height: h,
            resolution: meta.resolution,
            origin: meta.origin,
            data,
        }
    }

    /// The value at an image pixel (row 0 at the top); `None` outside the map.
    pub fn at_pixel(&self, p: Pixel) -> Option<i8> {
        self.contains(p)
            .then(|| self.data[self.width * (self.height - 1 - p.row as usize) + p.col as usize])
    }

    /// Marks the cells along the segment `a`–`b` (world metres) occupied: a closed door or
    /// moved furniture the map does not show. Returns how many cells changed.
    pub fn add_obstacle_segment(&mut self, a: (f64, f64), b: (f64, f64)) -> usize {
        let length = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        // Half-cell steps visit every cell the segment crosses.
        let steps = ((length / (0.5 * self.resolution)).ceil() as usize).max(1);
        let mut changed = 0;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let p = self.world_to_pixel(a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            if self.contains(p) {
                let i = self.width * (self.height - 1 - p.row as usize) + p.col as usize;
                if self.data[i] != OCC_GRID_OCCUPIED {
                    self.data[i] = OCC_GRID_OCCUPIED;
                    changed += 1;
                }
            }
        }
        changed
    }

    pub fn contains(&self, p: Pixel) -> bool {
        p.col >= 0 && p.row >= 0 && (p.col as usize) < self.width && (p.row as usize) < self.height
    }

    /// The image pixel a world point falls in (may lie outside the map; see [`Self::contains`]).
    pub fn world_to_pixel(&self, x: f64, y: f64) -> Pixel {
        let (u, v) = self.world_to_grid_frame(x, y);
        let col = (u / self.resolution).floor();
        let cell_row = (v / self.resolution).floor();
        Pixel {
            col: saturate(col),
            row: saturate(self.height as f64 - 1.0 - cell_row),
        }
    }

    /// The world coordinates of a pixel's centre.
    pub fn pixel_to_world(&self, p: Pixel) -> (f64, f64) {
        let u = (p.col as f64 + 0.5) * self.resolution;
        let v = (self.height as f64 - 1.0 - p.row as f64 + 0.5) * self.resolution;
        self.grid_frame_to_world(u, v)
    }

    /// A point of the grid's own frame back in world coordinates.
    pub fn grid_frame_to_world(&self, u: f64, v: f64) -> (f64, f64) {
        let (s, c) = self.origin[2].sin_cos();
        (
            self.origin[0] + c * u - s * v,
            self.origin[1] + s * u + c * v,
        )
    }

    /// A world point in the grid's own frame (metres from the lower-left corner, along the
    /// image's columns and up its rows).
    pub fn world_to_grid_frame(&self, x: f64, y: f64) -> (f64, f64) {
        let (dx, dy) = (x - self.origin[0], y - self.origin[1]);
        let yaw = self.origin[2];
        if yaw == 0.0 {
            return (dx, dy);
        }
        let (s, c) = yaw.sin_cos();
        (c * dx + s * dy, -s * dx + c * dy)
    }

    /// Counts of free (0), occupied (100), unknown (−1) and in-between (1..99) cells.
    pub fn counts(&self) -> CellCounts {
        let mut c = CellCounts::default();
        for &v in &self.data {
            match v {
                OCC_GRID_FREE => c.free += 1,
                OCC_GRID_OCCUPIED => c.occupied += 1,
                OCC_GRID_UNKNOWN => c.unknown += 1,
                _ => c.intermediate += 1,
            }
        }
        c
    }
}

fn saturate(v: f64) -> i64 {
    if v.is_nan() {
        i64::MIN
    } else {
        v.clamp(i64::MIN as f64, i64::MAX as f64) as i64
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct CellCounts {
    pub free: usize,
    pub occupied: usize,
    pub unknown: usize,
    pub intermediate: usize,
}

/// One pixel's occupancy value by nav2's rules (module documentation, steps 1–4).
pub fn occupancy_value(px: [u16; 4], has_alpha: bool, meta: &MapMetadata) -> i8 {
    const MAX: f64 = 65535.0;
    let [r, g, b, a] = px.map(f64::from);
    let shade = if meta.mode == MapMode::Trinary && has_alpha {
        (r + g + b + a) / 4.0 / MAX
    } else {
        (r + g + b) / 3.0 / MAX
    };
    let occ = if meta.negate { shade } else { 1.0 - shade };
    match meta.mode {
        MapMode::Trinary => {
            if meta.occupied_thresh < occ {
                OCC_GRID_OCCUPIED
            } else if occ < meta.free_thresh {
                OCC_GRID_FREE
            } else {
                OCC_GRID_UNKNOWN
            }
        }
        MapMode::Scale => {
            if px[3] != u16::MAX {
                OCC_GRID_UNKNOWN
            } else if meta.occupied_thresh < occ {
                OCC_GRID_OCCUPIED
            } else if occ < meta.free_thresh {
                OCC_GRID_FREE
            } else {
                ((occ - meta.free_thresh) / (meta.occupied_thresh - meta.free_thresh) * 100.0)
                    .round_ties_even() as i8
            }
        }
        MapMode::Raw => {
            let v = (shade * 255.0).round();
            if (0.0..=100.0).contains(&v) {
                v as i8
            } else {
                OCC_GRID_UNKNOWN
            }
        }
    }
}

/// A map loaded from its YAML file.
#[derive(Debug, Clone)]
pub struct LoadedMap {
    pub meta: MapMetadata,
    pub grid: OccupancyGrid,
    pub yaml_path: PathBuf,
    /// The image file actually read.
    pub image_path: PathBuf,
    /// Set when the YAML's absolute image path did not exist and the file of the same name
    /// beside the YAML was read instead (the path as written in the YAML).
    pub image_fallback_from: Option<PathBuf>,
}

/// Where nav2 looks for the image: relative paths against the YAML's folder.
pub fn resolve_image_path(yaml_path: &Path, image: &str) -> PathBuf {
    let image_path = Path::new(image);
    if image_path.is_absolute() {
        image_path.to_path_buf()
    } else {
        match yaml_path.parent() {
            Some(dir) if !dir.as_os_str().is_empty() => dir.join(image_path),
            _ => image_path.to_path_buf(),
        }
    }
}

/// Loads a map YAML and its image.
///
/// Like nav2, except for one case: maps saved on another machine often carry an absolute image
/// path of that machine (TurtleBot3's `map_office.yaml` names
/// `/home/logbot/catkin_ws/src/maps/map_office.pgm`). nav2 fails on those; here, when an
/// absolute path does not exist but a file with the same name sits beside the YAML, that file
/// is read and [`LoadedMap::image_fallback_from`] says so (callers should warn). A missing
/// image with no such file is [`MapError::ImageMissing`].
pub fn load(yaml_path: &Path) -> Result<LoadedMap, MapError> {
    let in_yaml = |source: MapError| MapError::InFile {
        path: yaml_path.to_path_buf(),
        source: Box::new(source),
    };
    let text = std::fs::read_to_string(yaml_path).map_err(|source| MapError::Read {
        path: yaml_path.to_path_buf(),
        source,
    })?;
    let meta = MapMetadata::from_yaml_str(&text).map_err(in_yaml)?;
    let mut image_path = resolve_image_path(yaml_path, &meta.image);
    let mut image_fallback_from = None;
    if !image_path.exists() {
        let beside = Path::new(&meta.image)
            .file_name()
            .map(|name| resolve_image_path(yaml_path, &name.to_string_lossy()));
        match beside {
            Some(b) if Path::new(&meta.image).is_absolute() && b.is_file() => {
                image_fallback_from = Some(std::mem::replace(&mut image_path, b));
            }
            _ => {
                return Err(MapError::ImageMissing {
                    yaml: yaml_path.to_path_buf(),
                    image: image_path,
                });
            }
        }
    }
    let bytes = std::fs::read(&image_path).map_err(|source| MapError::Read {
        path: image_path.clone(),
        source,
    })?;
    let raster = decode_image(&bytes).map_err(|e| MapError::InFile {
        path: image_path.clone(),
        source: Box::new(e),
    })?;
    let grid = OccupancyGrid::from_raster(&raster, &meta);
    Ok(LoadedMap {
        meta,
        grid,
        yaml_path: yaml_path.to_path_buf(),
        image_path,
        image_fallback_from,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta(mode: MapMode, negate: bool) -> MapMetadata {
        MapMetadata {
            image: "x.pgm".into(),
            resolution: 0.1,
            origin: [0.0, 0.0, 0.0],
            negate,
            occupied_thresh: 0.65,
            free_thresh: 0.196,
            mode,
        }
    }

    fn grey(v: u8) -> [u16; 4] {
        let q = v as u16 * 257;
        [q, q, q, u16::MAX]
    }

    #[test]
    fn trinary_thresholds_are_strict() {
        let m = meta(MapMode::Trinary, false);
        // occ = 1 - v/255: 0 black is occupied, 254 free, 205 (occ 0.196) unknown.
        assert_eq!(occupancy_value(grey(0), false, &m), 100);
        assert_eq!(occupancy_value(grey(254), false, &m), 0);
        assert_eq!(occupancy_value(grey(205), false, &m), -1);
        // 89: occ 0.651 > 0.65 occupied; 90: occ 0.647 unknown.
        assert_eq!(occupancy_value(grey(89), false, &m), 100);
        assert_eq!(occupancy_value(grey(90), false, &m), -1);
        let n = meta(MapMode::Trinary, true);
        assert_eq!(occupancy_value(grey(0), false, &n), 0);
        assert_eq!(occupancy_value(grey(255), false, &n), 100);
    }

    #[test]
    fn trinary_averages_alpha_in_and_scale_makes_translucent_unknown() {
        let m = meta(MapMode::Trinary, false);
        // Opaque black with alpha: shade = 1/4, occ = 0.75 > 0.65.
        assert_eq!(occupancy_value(grey(0), true, &m), 100);
        // Transparent black: shade 0 → occupied. Opaque mid grey 128: shade ≈ 0.626 → unknown.
        assert_eq!(occupancy_value([0, 0, 0, 0], true, &m), 100);
        assert_eq!(occupancy_value(grey(128), true, &m), -1);
        let s = meta(MapMode::Scale, false);
        assert_eq!(occupancy_value([0, 0, 0, 65534], true, &s), -1);
        // occ = 1 - 128/255 = 0.498; (0.498-0.196)/(0.454)*100 = 66.5… → 67.
        let expected = ((1.0 - 128.0 * 257.0 / 65535.0 - 0.196) / (0.65 - 0.196) * 100.0_f64)
            .round_ties_even() as i8;
        assert_eq!(occupancy_value(grey(128), false, &s), expected);
        assert_eq!(expected, 67);
    }

    #[test]
    fn raw_keeps_grey_values_up_to_100() {
        let m = meta(MapMode::Raw, false);
        assert_eq!(occupancy_value(grey(0), false, &m), 0);
        assert_eq!(occupancy_value(grey(100), false, &m), 100);
        assert_eq!(occupancy_value(grey(101), false, &m), -1);
        // negate does not apply in raw mode.
        assert_eq!(
            occupancy_value(grey(42), false, &meta(MapMode::Raw, true)),
            42
        );
    }

    fn grid(w: usize, h: usize, origin: [f64; 3], res: f64) -> OccupancyGrid {
        OccupancyGrid {
            width: w,
            height: h,
            resolution: res,
            origin,
            data: vec![0; w * h],
        }
    }

    #[test]
    fn world_to_pixel_floors_and_flips_rows() {
        let g = grid(10, 20, [-1.0, 2.0, 0.0], 0.5);
        // Lower-left corner cell is the last image row.
        assert_eq!(g.world_to_pixel(-1.0, 2.0), Pixel { col: 0, row: 19 });
        assert_eq!(g.world_to_pixel(-0.51, 2.49), Pixel { col: 0, row: 19 });
        assert_eq!(g.world_to_pixel(-0.5, 2.5), Pixel { col: 1, row: 18 });
        // Just outside on every side.
        assert!(!g.contains(g.world_to_pixel(-1.001, 3.0)));
        assert!(!g.contains(g.world_to_pixel(4.0, 3.0)));
        assert!(!g.contains(g.world_to_pixel(0.0, 12.0)));
        assert!(!g.contains(g.world_to_pixel(0.0, 1.99)));
        assert!(g.contains(g.world_to_pixel(3.99, 11.99)));
        for p in [Pixel { col: 3, row: 7 }, Pixel { col: 9, row: 0 }] {
            let (x, y) = g.pixel_to_world(p);
            assert_eq!(g.world_to_pixel(x, y), p);
        }
    }

    #[test]
    fn yaw_rotates_about_the_origin() {
        let g = grid(10, 10, [2.0, 3.0, std::f64::consts::FRAC_PI_2], 0.1);
        // With yaw = 90°, the grid's columns run along world +y and its rows along world −x.
        assert_eq!(g.world_to_pixel(2.0 - 0.05, 3.05), Pixel { col: 0, row: 9 });
        assert_eq!(g.world_to_pixel(2.0 - 0.05, 3.95), Pixel { col: 9, row: 9 });
        assert_eq!(g.world_to_pixel(2.0 - 0.95, 3.05), Pixel { col: 0, row: 0 });
        assert!(!g.contains(g.world_to_pixel(2.05, 3.05)));
        let (x, y) = g.pixel_to_world(Pixel { col: 4, row: 2 });
        assert_eq!(g.world_to_pixel(x, y), Pixel { col: 4, row: 2 });
    }

    #[test]
    fn image_rows_are_flipped_into_grid_rows() {
        // 2x2: top row black (occupied), bottom row white (free).
        let r = Raster {
            width: 2,
            height: 2,
            pixels: vec![grey(0), grey(0), grey(255), grey(255)],
            has_alpha: false,
        };
        let g = OccupancyGrid::from_raster(&r, &meta(MapMode::Trinary, false));
        assert_eq!(g.data, vec![0, 0, 100, 100]);
        assert_eq!(g.at_pixel(Pixel { col: 1, row: 0 }), Some(100));
        assert_eq!(g.at_pixel(Pixel { col: 1, row: 2 }), None);
    }
}

/// The real maps of `../shared/data/maps` against `testdata/nav2_reference.json`, made by
/// `scripts/nav2_map_io_reference.py` (an independent numpy reimplementation of map_io), and
/// nav2's own expected grid for its test map.
#[cfg(test)]
mod reference_tests {
    use super::*;
    use sha2::{Digest, Sha256};

    fn shared_maps() -> PathBuf {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/maps");
        assert!(p.is_dir(), "{} is missing", p.display());
        p
    }

    fn reference() -> serde_json::Value {
        serde_json::from_str(include_str!("testdata/nav2_reference.json")).unwrap()
    }

    fn digest(grid: &OccupancyGrid) -> String {
        let bytes: Vec<u8> = grid.data.iter().map(|&v| v as u8).collect();
        Sha256::digest(&bytes)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    fn check_counts(grid: &OccupancyGrid, r: &serde_json::Value, what: &str) {
        let c = grid.counts();
        assert_eq!(grid.width as u64, r["width"].as_u64().unwrap(), "{what}");
        assert_eq!(grid.height as u64, r["height"].as_u64().unwrap(), "{what}");
        assert_eq!(c.free as u64, r["free"].as_u64().unwrap(), "{what} free");
        assert_eq!(c.occupied as u64, r["occupied"].as_u64().unwrap(), "{what}");
        assert_eq!(c.unknown as u64, r["unknown"].as_u64().unwrap(), "{what}");
        assert_eq!(
            c.intermediate as u64,
            r["intermediate"].as_u64().unwrap(),
            "{what}"
        );
        assert_eq!(digest(grid), r["sha256"].as_str().unwrap(), "{what} cells");
    }

    #[test]
    fn real_maps_load_as_nav2_does() {
        let root = shared_maps();
        for r in reference()["maps"].as_array().unwrap() {
            let rel = r["yaml"].as_str().unwrap();
            let m = load(&root.join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"));
            check_counts(&m.grid, r, rel);
            // map_office(_raw) name an absolute image path of another machine.
            assert_eq!(
                m.image_fallback_from.is_some(),
                rel.contains("map_office"),
                "{rel}"
            );
            for p in r["probes"].as_array().unwrap() {
                let (x, y) = (p["x"].as_f64().unwrap(), p["y"].as_f64().unwrap());
                let px = m.grid.world_to_pixel(x, y);
                assert_eq!(px.col, p["col"].as_i64().unwrap(), "{rel} ({x}, {y})");
                assert_eq!(px.row, p["row"].as_i64().unwrap(), "{rel} ({x}, {y})");
                assert_eq!(m.grid.contains(px), p["inside"].as_bool().unwrap());
                assert_eq!(
                    m.grid.at_pixel(px).map(i64::from),
                    p["value"].as_i64(),
                    "{rel} ({x}, {y})"
                );
            }
        }
    }

    #[test]
    fn other_modes_and_negate_on_real_images() {
        let root = shared_maps();
        for r in reference()["variants"].as_array().unwrap() {
            let rel = r["image"].as_str().unwrap();
            let meta = MapMetadata {
                image: rel.into(),
                resolution: 0.05,
                origin: [0.0, 0.0, 0.0],
                negate: r["negate"].as_bool().unwrap(),
                occupied_thresh: r["occupied_thresh"].as_f64().unwrap(),
                free_thresh: r["free_thresh"].as_f64().unwrap(),
                mode: MapMode::parse(r["mode"].as_str().unwrap()).unwrap(),
            };
            let raster = decode_image(&std::fs::read(root.join(rel)).unwrap()).unwrap();
            let grid = OccupancyGrid::from_raster(&raster, &meta);
            check_counts(
                &grid,
                r,
                &format!("{rel} {:?} negate {}", meta.mode, meta.negate),
            );
        }
    }

    #[test]
    fn nav2_testmap_png_and_pgm_match_nav2s_expected_grid() {
        let expected: Vec<i8> = reference()["nav2_testmap_expected"]["data"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_i64().unwrap() as i8)
            .collect();
        let root = shared_maps().join("nav2/nav2_map_server/test");
        let m = load(&root.join("testmap.yaml")).unwrap();
        assert_eq!(m.grid.data, expected, "testmap.png");
        assert_eq!(m.grid.origin, [2.0, 3.0, 1.0]);
        let raster = decode_image(&std::fs::read(root.join("testmap.pgm")).unwrap()).unwrap();
        let grid = OccupancyGrid::from_raster(&raster, &m.meta);
        assert_eq!(grid.data, expected, "testmap.pgm");
    }

    #[test]
    fn broken_map_names_the_missing_image() {
        let yaml = shared_maps().join("nav2/nav2_system_tests/maps/empty_room.yaml");
        let e = load(&yaml).unwrap_err();
        assert!(matches!(e, MapError::ImageMissing { .. }), "{e}");
        assert!(e.to_string().contains("empty.pgm"), "{e}");
        assert!(e.to_string().contains("empty_room.yaml"), "{e}");
    }
}
