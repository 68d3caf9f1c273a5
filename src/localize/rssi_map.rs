//! The paper's RSSI maps (Section "Creation of RSSI Maps and Localization Model"): per
//! anchor, the mean RSSI of every block of map pixels over the occupancy map, all anchors on
//! one colour range so the figures compare side by side. This module turns a survey (positions
//! and readings) and a loaded map into the figures, `blocks.csv` and the summary; the
//! subcommand only reads the inputs and writes what comes back.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use serde::Serialize;

use crate::formats::fingerprint::FingerprintTable;
use crate::map::{self, LoadedMap, OccupancyGrid};
use crate::plot::heatmap::{BlockMeans, HeatmapFigure, PlotError, Window, render_heatmap};

/// A survey reduced to what the maps need.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Survey {
    pub anchors: Vec<String>,
    /// (x, y) per row that has a position.
    pub positions: Vec<(f64, f64)>,
    /// `rssi[a][k]`: anchor `a` at `positions[k]`, NaN when missing.
    pub rssi: Vec<Vec<f64>>,
    /// Rows left out because x or y is missing.
    pub rows_without_position: usize,
}

impl Survey {
    /// From a table read with `Positions::SkipMissing`.
    pub fn from_table(table: FingerprintTable) -> Self {
        let mut rssi = vec![Vec::with_capacity(table.rows.len()); table.anchors.len()];
        let mut positions = Vec::with_capacity(table.rows.len());
        for row in table.rows {
            positions.push(row.position.unwrap_or((f64::NAN, f64::NAN)));
            for (a, v) in row.rssi.into_iter().enumerate() {
                rssi[a].push(v);
            }
        }
        Self {
            anchors: table.anchors,
            positions,
            rssi,
            rows_without_position: table.rows_without_position,
        }
    }
}

/// How to draw the maps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapOptions {
    /// Block side in map pixels.
    pub block: usize,
    /// Colour range in dBm; default: the block means of all anchors, to whole dB.
    pub range: Option<(f64, f64)>,
    /// The whole map instead of the surveyed part plus a metre.
    pub full_map: bool,
    /// Longest side of the map panel in screen pixels.
    pub panel_size: u32,
}

#[derive(Debug, thiserror::Error)]
pub enum RssiMapError {
    #[error(transparent)]
    Blocks(#[from] PlotError),
    #[error("cannot draw the heatmap of anchor {anchor}")]
    Draw {
        anchor: String,
        #[source]
        source: PlotError,
    },
}

#[derive(Debug, Serialize)]
pub struct MapSummary {
    pub yaml: String,
    pub image: String,
    pub image_fallback_from: Option<String>,
    pub width: usize,
    pub height: usize,
    pub resolution: f64,
    pub origin: [f64; 3],
    pub mode: map::MapMode,
    pub negate: bool,
    pub cells: map::CellCounts,
}

impl MapSummary {
    pub fn of(m: &LoadedMap) -> Self {
        Self {
            yaml: m.yaml_path.display().to_string(),
            image: m.image_path.display().to_string(),
            image_fallback_from: m
                .image_fallback_from
                .as_ref()
                .map(|p| p.display().to_string()),
            width: m.grid.width,
            height: m.grid.height,
            resolution: m.grid.resolution,
            origin: m.grid.origin,
            mode: m.meta.mode,
            negate: m.meta.negate,
            cells: m.grid.counts(),
        }
    }
}

#[derive(Debug, Serialize)]
pub struct AnchorSummary {
    pub anchor: String,
    pub png: String,
    pub samples_used: usize,
    pub samples_missing: usize,
    pub samples_outside: usize,
    pub blocks: usize,
    pub min_block_dbm: Option<f64>,
    pub max_block_dbm: Option<f64>,
    pub anchor_position: Option<(f64, f64)>,
}

#[derive(Debug, Serialize)]
pub struct HeatmapSummary {
    pub map: MapSummary,
    pub block: usize,
    pub block_metres: f64,
    pub rows: usize,
    pub rows_without_position: usize,
    /// Rows whose position lies outside the map (whatever their readings).
    pub positions_outside_map: usize,
    pub range_dbm: (f64, f64),
    pub window: Window,
    pub anchors: Vec<AnchorSummary>,
}

/// The drawn maps: one PNG per anchor (file name, bytes), `blocks.csv` and the summary.
#[derive(Debug)]
pub struct RssiMaps {
    pub pngs: Vec<(String, Vec<u8>)>,
    pub blocks_csv: Vec<u8>,
    pub summary: HeatmapSummary,
}

/// Anchor positions from a CSV with columns id, x, y (metres, map frame).
pub fn read_anchor_positions(path: &Path) -> anyhow::Result<Vec<(String, f64, f64)>> {
    let mut reader =
        csv::Reader::from_path(path).with_context(|| format!("cannot read {}", path.display()))?;
    let header: Vec<String> = reader
        .headers()
        .with_context(|| format!("{}: cannot read the header", path.display()))?
        .iter()
        .map(|h| h.trim().to_string())
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .with_context(|| format!("{}: no column '{name}' (needs id, x, y)", path.display()))
    };
    let (ii, xi, yi) = (col("id")?, col("x")?, col("y")?);
    let mut out = Vec::new();
    for (n, record) in reader.records().enumerate() {
        let line = n + 2;
        let record = record.with_context(|| format!("{}: line {line}", path.display()))?;
        let num = |i: usize| -> anyhow::Result<f64> {
            let t = record.get(i).unwrap_or("").trim();
            t.parse::<f64>().with_context(|| {
                format!(
                    "{}: line {line}, column '{}': '{t}' is not a number",
                    path.display(),
                    header[i]
                )
            })
        };
        out.push((
            record.get(ii).unwrap_or("").trim().to_string(),
            num(xi)?,
            num(yi)?,
        ));
    }
    Ok(out)
}

/// The position of an anchor column: an id equal to its name or to its last `_` part
/// (`rssi_3` ↔ `3`).
pub fn anchor_position(positions: &[(String, f64, f64)], anchor: &str) -> Option<(f64, f64)> {
    let suffix = anchor.rsplit('_').next().unwrap_or(anchor);
    positions
        .iter()
        .find(|(id, _, _)| id == anchor)
        .or_else(|| positions.iter().find(|(id, _, _)| id == suffix))
        .map(|&(_, x, y)| (x, y))
}

/// A file name for an anchor's PNG, unique among `taken`.
pub fn png_name(anchor: &str, taken: &mut BTreeSet<String>) -> String {
    let mut stem: String = anchor
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if stem.is_empty() || stem.starts_with('.') {
        stem = format!("anchor{stem}");
    }
    let mut name = format!("{stem}.png");
    let mut k = 2;
    while !taken.insert(name.clone()) {
        name = format!("{stem}-{k}.png");
        k += 1;
    }
    name
}

/// The centre of block (`col`, `row`) in the map frame (a partial last block: its own centre).
pub fn block_centre(grid: &OccupancyGrid, block: usize, col: usize, row: usize) -> (f64, f64) {
    let c0 = col * block;
    let r0 = row * block;
    let bw = block.min(grid.width - c0) as f64;
    let bh = block.min(grid.height - r0) as f64;
    let u = (c0 as f64 + bw / 2.0) * grid.resolution;
    let v = (grid.height as f64 - r0 as f64 - bh / 2.0) * grid.resolution;
    grid.grid_frame_to_world(u, v)
}

/// The shared colour range: the joint block-mean range widened to whole dB (at least 2 dB
/// wide), or −100..−30 dBm when no block has a sample.
pub fn joint_range(means: &[BlockMeans]) -> (f64, f64) {
    let joint = means.iter().filter_map(BlockMeans::range).fold(
        None,
        |acc: Option<(f64, f64)>, (lo, hi)| match acc {
            None => Some((lo, hi)),
            Some((a, b)) => Some((a.min(lo), b.max(hi))),
        },
    );
    match joint {
        Some((lo, hi)) if hi.floor() > lo.floor() => (lo.floor(), hi.ceil()),
        Some((lo, _)) => (lo.floor() - 1.0, lo.floor() + 1.0),
        None => (-100.0, -30.0),
    }
}

/// `blocks.csv`: every block with samples, per anchor, centre in the map frame.
struct BlocksCsv(csv::Writer<Vec<u8>>);

fn blocks_csv_error(e: impl std::fmt::Display) -> PlotError {
    PlotError::Encode(format!("blocks.csv: {e}"))
}

impl BlocksCsv {
    fn new() -> Result<Self, PlotError> {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record([
            "anchor",
            "block_col",
            "block_row",
            "x",
            "y",
            "samples",
            "mean_dbm",
        ])
        .map_err(blocks_csv_error)?;
        Ok(Self(w))
    }

    /// Adds one anchor's blocks; returns how many.
    fn add(
        &mut self,
        grid: &OccupancyGrid,
        anchor: &str,
        m: &BlockMeans,
    ) -> Result<usize, PlotError> {
        let blocks = m.blocks();
        for b in &blocks {
            let (x, y) = block_centre(grid, m.block, b.col, b.row);
            self.0
                .write_record([
                    anchor.to_string(),
                    b.col.to_string(),
                    b.row.to_string(),
                    x.to_string(),
                    y.to_string(),
                    b.samples.to_string(),
                    b.mean_dbm.to_string(),
                ])
                .map_err(blocks_csv_error)?;
        }
        Ok(blocks.len())
    }

    fn finish(self) -> Result<Vec<u8>, PlotError> {
        self.0.into_inner().map_err(blocks_csv_error)
    }
}

/// Draws every anchor's map; `progress()` is called after each.
pub fn rssi_maps(
    loaded: &LoadedMap,
    survey: &Survey,
    anchor_positions: &[(String, f64, f64)],
    options: &MapOptions,
    progress: &dyn Fn(),
) -> Result<RssiMaps, RssiMapError> {
    let grid = &loaded.grid;
    let pixels: Vec<map::Pixel> = survey
        .positions
        .iter()
        .map(|&(x, y)| grid.world_to_pixel(x, y))
        .collect();
    let positions_outside_map = pixels.iter().filter(|p| !grid.contains(**p)).count();
    let means: Vec<BlockMeans> = survey
        .rssi
        .iter()
        .map(|r| BlockMeans::compute(grid, options.block, &survey.positions, r))
        .collect::<Result<_, _>>()?;
    let range = options.range.unwrap_or_else(|| joint_range(&means));
    let window = if options.full_map {
        Window::full(grid)
    } else {
        // A metre (at least two blocks) around the survey shows the walls that bound it.
        let margin = ((1.0 / grid.resolution).ceil() as usize).max(2 * options.block);
        Window::of_interest(grid, &pixels, margin)
    };
    let mut taken = BTreeSet::new();
    let mut pngs = Vec::new();
    let mut anchors = Vec::new();
    let mut blocks = BlocksCsv::new()?;
    for (a, (name, m)) in survey.anchors.iter().zip(&means).enumerate() {
        let points: Vec<((f64, f64), bool)> = survey
            .positions
            .iter()
            .zip(&survey.rssi[a])
            .map(|(&p, v)| (p, v.is_finite()))
            .collect();
        let position = anchor_position(anchor_positions, name);
        let png = render_heatmap(&HeatmapFigure {
            grid,
            means: m,
            title: &format!("RSSI heatmap, anchor {name}"),
            points: &points,
            range,
            window,
            anchor_position: position,
            panel_size: options.panel_size,
        })
        .map_err(|source| RssiMapError::Draw {
            anchor: name.clone(),
            source,
        })?;
        let file = png_name(name, &mut taken);
        pngs.push((file.clone(), png));
        let r = m.range();
        anchors.push(AnchorSummary {
            anchor: name.clone(),
            png: file,
            samples_used: m.samples_used,
            samples_missing: m.samples_missing,
            samples_outside: m.samples_outside,
            blocks: blocks.add(grid, name, m)?,
            min_block_dbm: r.map(|r| r.0),
            max_block_dbm: r.map(|r| r.1),
            anchor_position: position,
        });
        progress();
    }
    let blocks_csv = blocks.finish()?;
    Ok(RssiMaps {
        pngs,
        blocks_csv,
        summary: HeatmapSummary {
            map: MapSummary::of(loaded),
            block: options.block,
            block_metres: options.block as f64 * grid.resolution,
            rows: survey.positions.len() + survey.rows_without_position,
            rows_without_position: survey.rows_without_position,
            positions_outside_map,
            range_dbm: range,
            window,
            anchors,
        },
    })
}

/// The human-readable summary.
pub fn render_table(s: &HeatmapSummary) -> String {
    let mut t = String::new();
    let m = &s.map;
    let _ = writeln!(
        t,
        "Map {} ({}x{} px, {} m/px, origin [{}, {}, {}], {:?}): {} free, {} occupied, {} unknown",
        m.image,
        m.width,
        m.height,
        m.resolution,
        m.origin[0],
        m.origin[1],
        m.origin[2],
        m.mode,
        m.cells.free,
        m.cells.occupied,
        m.cells.unknown
    );
    let _ = writeln!(
        t,
        "{} rows, {} without a position, {} outside the map; blocks of {} px ({:.2} m); colours {}..{} dBm",
        s.rows,
        s.rows_without_position,
        s.positions_outside_map,
        s.block,
        s.block_metres,
        s.range_dbm.0,
        s.range_dbm.1
    );
    let _ = writeln!(
        t,
        "  {:<20} {:>8} {:>8} {:>8} {:>7} {:>9} {:>9}  file",
        "anchor", "readings", "missing", "outside", "blocks", "min dBm", "max dBm"
    );
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1}"));
    for a in &s.anchors {
        let _ = writeln!(
            t,
            "  {:<20} {:>8} {:>8} {:>8} {:>7} {:>9} {:>9}  {}",
            a.anchor,
            a.samples_used,
            a.samples_missing,
            a.samples_outside,
            a.blocks,
            fmt(a.min_block_dbm),
            fmt(a.max_block_dbm),
            a.png
        );
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::fingerprint::Row;

    #[test]
    fn png_names_are_safe_and_unique() {
        let mut taken = BTreeSet::new();
        assert_eq!(png_name("aa:bb", &mut taken), "aa_bb.png");
        assert_eq!(png_name("aa/bb", &mut taken), "aa_bb-2.png");
        assert_eq!(png_name(".x", &mut taken), "anchor.x.png");
    }

    #[test]
    fn anchors_match_by_name_or_suffix() {
        let p = vec![
            ("3".to_string(), 1.0, 2.0),
            ("rssi_4".to_string(), 5.0, 6.0),
        ];
        assert_eq!(anchor_position(&p, "rssi_3"), Some((1.0, 2.0)));
        assert_eq!(anchor_position(&p, "rssi_4"), Some((5.0, 6.0)));
        assert_eq!(anchor_position(&p, "rssi_5"), None);
    }

    #[test]
    fn survey_is_column_major() {
        let table = FingerprintTable {
            anchors: vec!["a".into(), "b".into()],
            rows: vec![Row {
                line: 2,
                position: Some((1.0, 2.0)),
                rssi: vec![-50.0, -60.0],
                group: None,
                time: None,
            }],
            rows_without_position: 3,
            ..FingerprintTable::default()
        };
        let s = Survey::from_table(table);
        assert_eq!(s.rssi, vec![vec![-50.0], vec![-60.0]]);
        assert_eq!(s.positions, vec![(1.0, 2.0)]);
        assert_eq!(s.rows_without_position, 3);
    }

    #[test]
    fn joint_range_rounds_to_whole_db() {
        assert_eq!(joint_range(&[]), (-100.0, -30.0));
    }
}
