//! `falltool heatmap`: one RSSI heatmap per anchor over the occupancy map.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::formats::fingerprint::{self, ColumnDefaults, FingerprintColumns, Positions, ReadSpec};
use crate::io::RunOutput;
use crate::localize::rssi_map::{self, MapOptions, Survey};
use crate::map;

pub const FILES: &[FileDoc] = &[
    FileDoc {
        path: "FINGERPRINT.csv (--fingerprint)",
        what: "Fingerprint table. By default bag-to-fingerprint's layout: header \
               Timestamp,X_Pos,Y_Pos,<anchor…>, positions in metres in the map frame, RSSI in \
               dBm; an empty cell, NaN, -nan, NA, n/a, null or none (any case) is missing, and \
               so is --missing-value. Any other table works with --x-col, --y-col and \
               --rssi-cols (e.g. calib2021's calibration_df.csv: x, y, rssi_1..rssi_6).",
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

    #[command(flatten)]
    #[serde(flatten, serialize_with = "FingerprintColumns::serialize_resolved")]
    pub columns: FingerprintColumns,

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

fn parse_range(text: &str) -> Result<(f64, f64)> {
    let (lo, hi) = text
        .split_once(':')
        .with_context(|| format!("--range {text}: expected LOW:HIGH, e.g. -90:-40"))?;
    let number = |part: &str| {
        part.trim()
            .parse::<f64>()
            .with_context(|| format!("--range {text}: '{part}' is not a number"))
    };
    let (lo, hi) = (number(lo)?, number(hi)?);
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        bail!("--range {text}: LOW must be below HIGH");
    }
    if lo < -MAX_DBM || hi > MAX_DBM {
        bail!("--range {text}: an RSSI range lies within ±{MAX_DBM} dBm");
    }
    Ok((lo, hi))
}

/// No received power is anywhere near ±1000 dBm (a kilowatt is +60 dBm).
const MAX_DBM: f64 = 1000.0;

fn map_options(args: &Args) -> Result<MapOptions> {
    if args.block == 0 {
        bail!("--block must be at least 1 pixel");
    }
    Ok(MapOptions {
        block: args.block,
        range: args.range.as_deref().map(parse_range).transpose()?,
        full_map: args.full_map,
        panel_size: args.size,
    })
}

pub fn run(args: Args, ctx: &RunContext) -> Result<Outcome> {
    let options = map_options(&args)?;
    let mut run = RunOutput::create(&args.out, args.force, "heatmap", &args, None)?;
    let loaded = map::load(&args.map).context("cannot load the map")?;
    run.manifest().add_input(&args.map)?;
    run.manifest().add_input(&loaded.image_path)?;
    if let Some(from) = &loaded.image_fallback_from {
        ctx.warn(format!(
            "{}: image {} does not exist; using {} beside the YAML",
            args.map.display(),
            from.display(),
            loaded.image_path.display()
        ));
    }
    let side = loaded.grid.width.max(loaded.grid.height);
    if args.block > side {
        ctx.warn(format!(
            "--block {} px is larger than the map ({}x{} px): one block covers all of it",
            args.block, loaded.grid.width, loaded.grid.height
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
    let spec = ReadSpec {
        positions: Positions::SkipMissing,
        ..ReadSpec::new(&args.columns, ColumnDefaults::BAG_LAYOUT)
    };
    let survey = Survey::from_table(fingerprint::read_path(&args.fingerprint, &spec)?);
    if survey.positions.is_empty() {
        bail!(
            "{}: no row has a position ({} rows without one): nothing to draw",
            args.fingerprint.display(),
            survey.rows_without_position
        );
    }
    run.manifest().add_input(&args.fingerprint)?;
    let anchor_positions = match &args.anchor_positions {
        Some(p) => {
            run.manifest().add_input(p)?;
            rssi_map::read_anchor_positions(p)?
        }
        None => Vec::new(),
    };
    let bar = crate::io::progress_bar(survey.anchors.len() as u64, "heatmaps", ctx.quiet);
    let maps = rssi_map::rssi_maps(&loaded, &survey, &anchor_positions, &options, &|| {
        bar.inc(1)
    })?;
    bar.finish_and_clear();
    let summary = &maps.summary;
    if summary.positions_outside_map > 0 {
        let grid = &loaded.grid;
        ctx.warn(format!(
            "{} of {} positions lie outside the map ({}x{} px from origin [{}, {}]); they are \
             left out of the blocks",
            summary.positions_outside_map,
            survey.positions.len(),
            grid.width,
            grid.height,
            grid.origin[0],
            grid.origin[1]
        ));
    }
    if survey.rows_without_position > 0 {
        ctx.warn(format!(
            "{} rows have no position and were skipped",
            survey.rows_without_position
        ));
    }
    for (file, png) in &maps.pngs {
        run.write(file, png)?;
    }
    run.write("blocks.csv", &maps.blocks_csv)?;
    run.write_json("summary.json", summary)?;
    run.detail("rows_without_position", summary.rows_without_position);
    run.detail("positions_outside_map", summary.positions_outside_map);
    run.detail("image_fallback_from", &summary.map.image_fallback_from);
    let dir = run.commit()?;
    ctx.info(format!("wrote {}", dir.display()));
    ctx.print_summary(summary, &rssi_map::render_table(summary))?;
    Ok(Outcome::Success)
}
