//! `falltool heatmap`: one RSSI heatmap per anchor over the occupancy map.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::io::{Manifest, OutputDir};
use crate::map::{self, LoadedMap, OccupancyGrid};
use crate::plot::heatmap::{BlockMeans, HeatmapFigure, Window, render_heatmap};

pub const FILES: &[FileDoc] = &[
    FileDoc {
        path: "FINGERPRINT.csv (--fingerprint)",
        what: "Fingerprint table. By default bag-to-fingerprint's layout: header \
               Timestamp,X_Pos,Y_Pos,<anchor…>, positions in metres in the map frame, RSSI in \
               dBm, NaN (or empty) when missing. Any other table works with --x-col, --y-col \
               and --rssi-cols (e.g. calib2021's calibration_df.csv: x, y, rssi_1..rssi_6, \
               empty = missing).",
    },
    FileDoc {
        path: "MAP.yaml (--map) and its image",
        what: "A nav2 map_server map: image (PGM P5/P2 or PNG; relative to the YAML, or \
               absolute), resolution, origin [x, y, yaw], negate, occupied_thresh, \
               free_thresh, mode (trinary | scale | raw). An absolute image path that does \
               not exist falls back, with a warning, to the file of that name beside the YAML.",
    },
    FileDoc {
        path: "ANCHORS.csv (--anchor-positions)",
        what: "Optional anchor positions: columns id, x, y (metres, map frame); an anchor \
               column matches an id equal to its name or to its last _-separated part \
               (rssi_3 ↔ 3).",
    },
    FileDoc {
        path: "OUT/<anchor>.png (--out)",
        what: "One heatmap per anchor: block means over the map, colour bar in dBm, \
               measurement points, legend. Characters other than letters, digits, '.', '-' \
               and '_' in the anchor name become '_'.",
    },
    FileDoc {
        path: "OUT/blocks.csv",
        what: "Every block with samples: anchor, block_col, block_row (row 0 at the top of \
               the image), x, y (block centre in the map frame), samples, mean_dbm.",
    },
    FileDoc {
        path: "OUT/summary.json",
        what: "The map as loaded (size, resolution, origin, cell counts, image file), the \
               colour range, and per anchor the samples used, missing, outside the map, and \
               the block count and range. The same document that --json prints.",
    },
    FileDoc {
        path: "OUT/manifest.json",
        what: "Tool version, every parameter, input file sizes and SHA-256, start and end \
               time, and the counts of rows without a position and points outside the map.",
    },
];

const AFTER_HELP: &str = "\
Examples:
  falltool heatmap --fingerprint fp.csv --map map.yaml --out heatmaps
  falltool heatmap --fingerprint calibration_df.csv --x-col x --y-col y --rssi-cols 'rssi_*' \\
      --map sample-data/calib2021-map/map.yaml --anchor-positions anchors.csv --out heatmaps";

/// Draw an RSSI heatmap per anchor over an occupancy map.
///
/// Each sample's position is placed on the map with nav2 map_server semantics (column
/// ⌊(x − oₓ)/res⌋, image row H − 1 − ⌊(y − o_y)/res⌋, rotated by the origin's yaw), the RSSI
/// of every block of --block × --block map pixels is averaged (arithmetic mean of dBm) and
/// drawn over the map, with the walls on top; blocks without samples stay transparent.
/// Samples whose position lies outside the map are counted and reported, not silently
/// dropped. All anchors share one colour range unless --range is given, so the figures can be
/// compared side by side.
#[derive(Debug, Clone, clap::Args, Serialize)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// Fingerprint CSV (bag-to-fingerprint's output, or any table with --x-col/--y-col/--rssi-cols).
    #[arg(long, value_name = "CSV")]
    pub fingerprint: PathBuf,

    /// nav2 map YAML (image, resolution, origin, negate, thresholds, mode).
    #[arg(long, value_name = "YAML")]
    pub map: PathBuf,

    /// Output folder for the PNGs, blocks.csv, summary.json and manifest.json.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Block side in map pixels over which RSSI is averaged.
    #[arg(long, default_value_t = 8, value_name = "PX")]
    pub block: usize,

    /// Column holding x (metres, map frame).
    #[arg(long, default_value = "X_Pos", value_name = "NAME")]
    pub x_col: String,

    /// Column holding y (metres, map frame).
    #[arg(long, default_value = "Y_Pos", value_name = "NAME")]
    pub y_col: String,

    /// Anchor columns, comma-separated; a trailing * matches a prefix (rssi_*). Default: every
    /// column but Timestamp, X_Pos and Y_Pos of a bag-to-fingerprint table.
    #[arg(long, value_name = "COLS", value_delimiter = ',')]
    pub rssi_cols: Vec<String>,

    /// Treat this RSSI value as "no reading" (e.g. -100 for a table written with --fill -100).
    #[arg(long, value_name = "DBM", allow_negative_numbers = true)]
    pub missing_value: Option<f64>,

    /// Colour range LOW:HIGH in dBm (default: the block means of all anchors, to whole dB).
    #[arg(long, value_name = "LOW:HIGH", allow_hyphen_values = true)]
    pub range: Option<String>,

    /// Anchor positions to mark (CSV with columns id, x, y).
    #[arg(long, value_name = "CSV")]
    pub anchor_positions: Option<PathBuf>,

    /// Show the whole map (default: the measurement points plus a metre, or the known cells
    /// when no point lies on the map).
    #[arg(long)]
    pub full_map: bool,

    /// Longest side of the map panel in screen pixels.
    #[arg(long, default_value_t = 900, value_name = "PX")]
    pub size: u32,

    /// Replace an existing --out folder.
    #[arg(long)]
    pub force: bool,
}

/// A fingerprint table reduced to what a heatmap needs.
#[derive(Debug, Clone)]
pub struct Fingerprints {
    pub anchors: Vec<String>,
    /// (x, y) per row that has a position.
    pub positions: Vec<(f64, f64)>,
    /// `rssi[a][k]`: anchor `a` at `positions[k]`, NaN when missing.
    pub rssi: Vec<Vec<f64>>,
    /// Rows skipped because x or y is missing.
    pub rows_without_position: usize,
}

fn is_missing(text: &str) -> bool {
    let t = text.trim();
    t.is_empty()
        || ["nan", "-nan", "na", "n/a", "null", "none"]
            .iter()
            .any(|m| t.eq_ignore_ascii_case(m))
}

fn parse_value(text: &str) -> Option<f64> {
    if is_missing(text) {
        Some(f64::NAN)
    } else {
        text.trim().parse::<f64>().ok()
    }
}

fn select_anchor_columns(header: &[String], args: &Args, path: &Path) -> Result<Vec<usize>> {
    if args.rssi_cols.is_empty() {
        let contract = header.len() >= 3
            && header[0] == "Timestamp"
            && header[1] == args.x_col
            && header[2] == args.y_col;
        if !contract {
            bail!(
                "{}: the header does not start with Timestamp,{},{} (bag-to-fingerprint's \
                 layout); name the anchor columns with --rssi-cols",
                path.display(),
                args.x_col,
                args.y_col
            );
        }
        return Ok((3..header.len()).collect());
    }
    let mut chosen = Vec::new();
    for pattern in &args.rssi_cols {
        let pattern = pattern.trim();
        let before = chosen.len();
        for (i, name) in header.iter().enumerate() {
            let hit = match pattern.strip_suffix('*') {
                Some(prefix) => name.starts_with(prefix),
                None => name == pattern,
            };
            if hit && !chosen.contains(&i) {
                chosen.push(i);
            }
        }
        if chosen.len() == before {
            bail!(
                "{}: --rssi-cols '{pattern}' matches no column (columns: {})",
                path.display(),
                header.join(", ")
            );
        }
    }
    Ok(chosen)
}

/// Reads a fingerprint table; errors name the file, line and column.
pub fn read_fingerprints(path: &Path, args: &Args) -> Result<Fingerprints> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(false)
        .from_path(path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let header: Vec<String> = reader
        .headers()
        .with_context(|| format!("{}: cannot read the header", path.display()))?
        .iter()
        .map(|h| h.trim().to_string())
        .collect();
    let find = |name: &str, flag: &str| {
        header.iter().position(|h| h == name).with_context(|| {
            format!(
                "{}: no column '{name}' ({flag}); columns: {}",
                path.display(),
                header.join(", ")
            )
        })
    };
    let xi = find(&args.x_col, "--x-col")?;
    let yi = find(&args.y_col, "--y-col")?;
    let cols = select_anchor_columns(&header, args, path)?;
    if let Some(&c) = cols.iter().find(|&&c| c == xi || c == yi) {
        bail!(
            "{}: column '{}' is both a position and an anchor column",
            path.display(),
            header[c]
        );
    }
    if cols.is_empty() {
        bail!("{}: no anchor columns", path.display());
    }
    let mut fp = Fingerprints {
        anchors: cols.iter().map(|&c| header[c].clone()).collect(),
        positions: Vec::new(),
        rssi: vec![Vec::new(); cols.len()],
        rows_without_position: 0,
    };
    for (n, record) in reader.records().enumerate() {
        let line = n + 2;
        let record = record.with_context(|| format!("{}: line {line}", path.display()))?;
        let field = |i: usize| -> Result<f64> {
            let text = record.get(i).unwrap_or("");
            parse_value(text).with_context(|| {
                format!(
                    "{}: line {line}, column '{}': '{text}' is not a number",
                    path.display(),
                    header[i]
                )
            })
        };
        let (x, y) = (field(xi)?, field(yi)?);
        if !(x.is_finite() && y.is_finite()) {
            fp.rows_without_position += 1;
            continue;
        }
        fp.positions.push((x, y));
        for (a, &c) in cols.iter().enumerate() {
            let mut v = field(c)?;
            if args.missing_value.is_some_and(|m| v == m) {
                v = f64::NAN;
            }
            fp.rssi[a].push(v);
        }
    }
    Ok(fp)
}

/// Anchor positions from a CSV with columns id, x, y.
fn read_anchor_positions(path: &Path) -> Result<Vec<(String, f64, f64)>> {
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
        let num = |i: usize| -> Result<f64> {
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

fn anchor_position(positions: &[(String, f64, f64)], anchor: &str) -> Option<(f64, f64)> {
    let suffix = anchor.rsplit('_').next().unwrap_or(anchor);
    positions
        .iter()
        .find(|(id, _, _)| id == anchor)
        .or_else(|| positions.iter().find(|(id, _, _)| id == suffix))
        .map(|&(_, x, y)| (x, y))
}

fn parse_range(text: &str) -> Result<(f64, f64)> {
    let (lo, hi) = text
        .split_once(':')
        .with_context(|| format!("--range {text}: expected LOW:HIGH, e.g. -90:-40"))?;
    let lo: f64 = lo
        .trim()
        .parse()
        .with_context(|| format!("--range {text}: '{lo}' is not a number"))?;
    let hi: f64 = hi
        .trim()
        .parse()
        .with_context(|| format!("--range {text}: '{hi}' is not a number"))?;
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        bail!("--range {text}: LOW must be below HIGH");
    }
    Ok((lo, hi))
}

/// A file name for an anchor's PNG, unique among `taken`.
fn png_name(anchor: &str, taken: &mut BTreeSet<String>) -> String {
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

fn map_summary(m: &LoadedMap) -> MapSummary {
    MapSummary {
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

fn block_centre(grid: &OccupancyGrid, block: usize, col: usize, row: usize) -> (f64, f64) {
    let c0 = col * block;
    let r0 = row * block;
    let bw = block.min(grid.width - c0) as f64;
    let bh = block.min(grid.height - r0) as f64;
    let u = (c0 as f64 + bw / 2.0) * grid.resolution;
    let v = (grid.height as f64 - r0 as f64 - bh / 2.0) * grid.resolution;
    grid.grid_frame_to_world(u, v)
}

pub fn run(args: Args, ctx: &RunContext) -> Result<Outcome> {
    if args.block == 0 {
        bail!("--block must be at least 1 pixel");
    }
    let explicit_range = args.range.as_deref().map(parse_range).transpose()?;
    let output = OutputDir::create(&args.out, args.force)?;
    let mut manifest = Manifest::start("heatmap", &args, None);

    let loaded = map::load(&args.map).context("cannot load the map")?;
    manifest.add_input(&args.map)?;
    manifest.add_input(&loaded.image_path)?;
    if let Some(from) = &loaded.image_fallback_from {
        ctx.warn(format!(
            "{}: image {} does not exist; using {} beside the YAML",
            args.map.display(),
            from.display(),
            loaded.image_path.display()
        ));
    }
    if loaded.grid.origin[2] != 0.0 {
        ctx.warn(format!(
            "{}: the origin has a yaw of {} rad; positions are rotated into the image as \
             RViz does (nav2's costmaps ignore the yaw)",
            args.map.display(),
            loaded.grid.origin[2]
        ));
    }
    let grid = &loaded.grid;

    let fp = read_fingerprints(&args.fingerprint, &args)?;
    manifest.add_input(&args.fingerprint)?;
    let anchor_positions = match &args.anchor_positions {
        Some(p) => {
            manifest.add_input(p)?;
            read_anchor_positions(p)?
        }
        None => Vec::new(),
    };

    let pixels: Vec<map::Pixel> = fp
        .positions
        .iter()
        .map(|&(x, y)| grid.world_to_pixel(x, y))
        .collect();
    let positions_outside_map = pixels.iter().filter(|p| !grid.contains(**p)).count();
    if positions_outside_map > 0 {
        ctx.warn(format!(
            "{positions_outside_map} of {} positions lie outside the map ({}x{} px from \
             origin [{}, {}]); they are left out of the blocks",
            fp.positions.len(),
            grid.width,
            grid.height,
            grid.origin[0],
            grid.origin[1]
        ));
    }
    if fp.rows_without_position > 0 {
        ctx.warn(format!(
            "{} rows have no position and were skipped",
            fp.rows_without_position
        ));
    }

    let means: Vec<BlockMeans> = fp
        .rssi
        .iter()
        .map(|r| BlockMeans::compute(grid, args.block, &fp.positions, r))
        .collect::<Result<_, _>>()?;
    let range = explicit_range.unwrap_or_else(|| {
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
    });
    let window = if args.full_map {
        Window::full(grid)
    } else {
        // A metre (at least two blocks) around the survey shows the walls that bound it.
        let margin = ((1.0 / grid.resolution).ceil() as usize).max(2 * args.block);
        Window::of_interest(grid, &pixels, margin)
    };

    let mut taken = BTreeSet::new();
    let mut anchors = Vec::new();
    let mut blocks_csv = String::from("anchor,block_col,block_row,x,y,samples,mean_dbm\n");
    let bar = crate::io::progress_bar(fp.anchors.len() as u64, "heatmaps", ctx.quiet);
    for (a, name) in fp.anchors.iter().enumerate() {
        let m = &means[a];
        let points: Vec<((f64, f64), bool)> = fp
            .positions
            .iter()
            .zip(&fp.rssi[a])
            .map(|(&p, v)| (p, v.is_finite()))
            .collect();
        let position = anchor_position(&anchor_positions, name);
        let title = format!("RSSI heatmap, anchor {name}");
        let png = render_heatmap(&HeatmapFigure {
            grid,
            means: m,
            title: &title,
            points: &points,
            range,
            window,
            anchor_position: position,
            panel_size: args.size,
        })
        .with_context(|| format!("cannot draw the heatmap of anchor {name}"))?;
        let file = png_name(name, &mut taken);
        output.write(&file, &png)?;
        manifest.add_output(file.clone());
        let blocks = m.blocks();
        for b in &blocks {
            let (x, y) = block_centre(grid, m.block, b.col, b.row);
            blocks_csv.push_str(&format!(
                "{},{},{},{x},{y},{},{}\n",
                csv_field(name),
                b.col,
                b.row,
                b.samples,
                b.mean_dbm
            ));
        }
        let r = m.range();
        anchors.push(AnchorSummary {
            anchor: name.clone(),
            png: file,
            samples_used: m.samples_used,
            samples_missing: m.samples_missing,
            samples_outside: m.samples_outside,
            blocks: blocks.len(),
            min_block_dbm: r.map(|r| r.0),
            max_block_dbm: r.map(|r| r.1),
            anchor_position: position,
        });
        bar.inc(1);
    }
    bar.finish_and_clear();

    let summary = HeatmapSummary {
        map: map_summary(&loaded),
        block: args.block,
        block_metres: args.block as f64 * grid.resolution,
        rows: fp.positions.len() + fp.rows_without_position,
        rows_without_position: fp.rows_without_position,
        positions_outside_map,
        range_dbm: range,
        window,
        anchors,
    };
    output.write("blocks.csv", blocks_csv.as_bytes())?;
    manifest.add_output("blocks.csv");
    output.write_json("summary.json", &summary)?;
    manifest.add_output("summary.json");
    manifest.detail("rows_without_position", summary.rows_without_position);
    manifest.detail("positions_outside_map", positions_outside_map);
    manifest.detail("image_fallback_from", &summary.map.image_fallback_from);
    manifest.finish();
    output.write_json("manifest.json", &manifest)?;
    let dir = output.commit()?;
    ctx.info(format!("wrote {}", dir.display()));
    ctx.print_summary(&summary, &render_table(&summary))?;
    Ok(Outcome::Success)
}

fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// The human-readable summary.
pub fn render_table(s: &HeatmapSummary) -> String {
    use std::fmt::Write;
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
