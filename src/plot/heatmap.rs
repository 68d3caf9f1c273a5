//! RSSI heatmaps over an occupancy map (the paper's radio-map figures): the mean RSSI of the
//! samples in each block of `B × B` map pixels, drawn over the map with a colour bar in dBm,
//! the measurement points and a legend. Blocks without samples stay transparent.
//!
//! Blocks are aligned with the image's top-left pixel: block `(i, j)` covers image columns
//! `i·B .. i·B + B − 1` and rows `j·B .. j·B + B − 1` (the last blocks may be partial). A
//! sample belongs to the block of the pixel its position falls in ([`OccupancyGrid::world_to_pixel`]).
//! The mean is the arithmetic mean of the dBm values, as a fingerprint table averages them.

use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;

use super::{FONT_FAMILY, ensure_fonts, viridis};
use crate::map::{OCC_GRID_OCCUPIED, OCC_GRID_UNKNOWN, OccupancyGrid, Pixel};

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("drawing failed: {0}")]
    Draw(String),
    #[error("PNG encoding failed: {0}")]
    Encode(String),
    #[error("block size must be at least 1 pixel")]
    BlockSize,
    #[error(
        "the map panel would be {width}×{height} pixels; at most {MAX_PANEL_SIDE} a side (a smaller --size, or a map window that is not empty)"
    )]
    PanelSize { width: u64, height: u64 },
}

/// The largest map panel side drawn, in pixels (a 16384² RGB panel is 768 MiB).
pub const MAX_PANEL_SIDE: u64 = 16384;

fn draw_err<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError::Draw(format!("{e:?}"))
}

/// Sums and counts of one anchor's RSSI per block of map pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockMeans {
    /// Block side in pixels.
    pub block: usize,
    /// Blocks across and down the image.
    pub cols: usize,
    pub rows: usize,
    sum: Vec<f64>,
    count: Vec<usize>,
    /// Samples with a reading that fell on the map.
    pub samples_used: usize,
    /// Positions where this anchor has no reading (NaN).
    pub samples_missing: usize,
    /// Samples with a reading whose position lies outside the map.
    pub samples_outside: usize,
}

/// One block with samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Block {
    /// Block column and row (row 0 at the top of the image).
    pub col: usize,
    pub row: usize,
    pub samples: usize,
    pub mean_dbm: f64,
}

impl BlockMeans {
    /// Averages `rssi[k]` (dBm; NaN = no reading) at `positions[k]` (world metres) per block.
    pub fn compute(
        grid: &OccupancyGrid,
        block: usize,
        positions: &[(f64, f64)],
        rssi: &[f64],
    ) -> Result<Self, PlotError> {
        if block == 0 {
            return Err(PlotError::BlockSize);
        }
        let cols = grid.width.div_ceil(block);
        let rows = grid.height.div_ceil(block);
        let mut m = Self {
            block,
            cols,
            rows,
            sum: vec![0.0; cols * rows],
            count: vec![0; cols * rows],
            samples_used: 0,
            samples_missing: 0,
            samples_outside: 0,
        };
        for (&(x, y), &v) in positions.iter().zip(rssi) {
            if !v.is_finite() {
                m.samples_missing += 1;
                continue;
            }
            let p = grid.world_to_pixel(x, y);
            if !grid.contains(p) {
                m.samples_outside += 1;
                continue;
            }
            let k = (p.row as usize / block) * cols + p.col as usize / block;
            m.sum[k] += v;
            m.count[k] += 1;
            m.samples_used += 1;
        }
        Ok(m)
    }

    pub fn mean(&self, col: usize, row: usize) -> Option<f64> {
        let k = row * self.cols + col;
        (self.count[k] > 0).then(|| self.sum[k] / self.count[k] as f64)
    }

    /// The blocks that have samples, row by row from the top.
    pub fn blocks(&self) -> Vec<Block> {
        (0..self.rows)
            .flat_map(|row| (0..self.cols).map(move |col| (col, row)))
            .filter_map(|(col, row)| {
                let k = row * self.cols + col;
                (self.count[k] > 0).then(|| Block {
                    col,
                    row,
                    samples: self.count[k],
                    mean_dbm: self.sum[k] / self.count[k] as f64,
                })
            })
            .collect()
    }

    /// Smallest and largest block mean, if any block has samples.
    pub fn range(&self) -> Option<(f64, f64)> {
        self.blocks().iter().fold(None, |acc, b| match acc {
            None => Some((b.mean_dbm, b.mean_dbm)),
            Some((lo, hi)) => Some((lo.min(b.mean_dbm), hi.max(b.mean_dbm))),
        })
    }
}

/// A window of image pixels: columns `col0 .. col0 + width`, rows `row0 .. row0 + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Window {
    pub col0: usize,
    pub row0: usize,
    pub width: usize,
    pub height: usize,
}

impl Window {
    pub fn full(grid: &OccupancyGrid) -> Self {
        Self {
            col0: 0,
            row0: 0,
            width: grid.width,
            height: grid.height,
        }
    }

    /// The part of the map worth showing: the on-map measurement points plus `margin`
    /// pixels, or, without any, the known (free or occupied) cells plus `margin`; clipped to
    /// the map. Large SLAM maps are mostly unknown space (and stray laser returns) around a
    /// small surveyed area.
    pub fn of_interest(grid: &OccupancyGrid, points: &[Pixel], margin: usize) -> Self {
        let mut cells: Vec<(usize, usize)> = points
            .iter()
            .filter(|p| grid.contains(**p))
            .map(|p| (p.col as usize, p.row as usize))
            .collect();
        if cells.is_empty() {
            for gr in 0..grid.height {
                let row = grid.height - 1 - gr;
                let line = &grid.data[gr * grid.width..(gr + 1) * grid.width];
                cells.extend(
                    line.iter()
                        .enumerate()
                        .filter(|(_, v)| **v != OCC_GRID_UNKNOWN)
                        .map(|(c, _)| (c, row)),
                );
            }
        }
        if cells.is_empty() {
            return Self::full(grid);
        }
        let c0 = cells.iter().map(|c| c.0).min().unwrap_or(0);
        let c1 = cells.iter().map(|c| c.0).max().unwrap_or(0);
        let r0 = cells.iter().map(|c| c.1).min().unwrap_or(0);
        let r1 = cells.iter().map(|c| c.1).max().unwrap_or(0);
        let c0 = c0.saturating_sub(margin);
        let r0 = r0.saturating_sub(margin);
        let c1 = (c1 + margin).min(grid.width - 1);
        let r1 = (r1 + margin).min(grid.height - 1);
        Self {
            col0: c0,
            row0: r0,
            width: c1 - c0 + 1,
            height: r1 - r0 + 1,
        }
    }
}

/// Everything one heatmap figure shows.
#[derive(Debug, Clone)]
pub struct HeatmapFigure<'a> {
    pub grid: &'a OccupancyGrid,
    pub means: &'a BlockMeans,
    pub title: &'a str,
    /// All measurement positions (world metres) and whether this anchor has a reading there.
    pub points: &'a [((f64, f64), bool)],
    /// Colour-bar range in dBm (low, high).
    pub range: (f64, f64),
    pub window: Window,
    /// Where the anchor itself is, when known.
    pub anchor_position: Option<(f64, f64)>,
    /// Longest side of the map panel in screen pixels.
    pub panel_size: u32,
}

const BLOCK_ALPHA: f64 = 0.8;
const FREE_RGB: (u8, u8, u8) = (255, 255, 255);
const UNKNOWN_RGB: (u8, u8, u8) = (214, 214, 214);
const WALL_RGB: (u8, u8, u8) = (25, 25, 25);

fn blend(a: (u8, u8, u8), b: (u8, u8, u8), alpha: f64) -> (u8, u8, u8) {
    let mix = |p: u8, q: u8| (p as f64 * (1.0 - alpha) + q as f64 * alpha).round() as u8;
    (mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The colour of a value on the bar (viridis from `low` to `high`).
pub fn colour_of(value: f64, range: (f64, f64)) -> (u8, u8, u8) {
    let span = range.1 - range.0;
    let t = if span > 0.0 {
        (value - range.0) / span
    } else {
        0.5
    };
    viridis(t)
}

fn map_colour(v: i8) -> (u8, u8, u8) {
    match v {
        OCC_GRID_UNKNOWN => UNKNOWN_RGB,
        OCC_GRID_OCCUPIED => WALL_RGB,
        0 => FREE_RGB,
        v => {
            // scale-mode values in between: lighter for freer cells.
            let g = (255.0 - v.clamp(0, 100) as f64 * 2.3).round() as u8;
            (g, g, g)
        }
    }
}

/// The smallest 1, 2 or 5 × 10ᵏ step (k ≥ 0) that puts at most 8 ticks on `span`: any span
/// gives a handful of ticks (a fixed list of steps gave billions for a span of 10¹²).
fn tick_step(span: f64) -> f64 {
    let mut decade = 1.0_f64;
    loop {
        for s in [1.0, 2.0, 5.0] {
            let step = s * decade;
            if span / step <= 8.0 || !step.is_finite() {
                return step;
            }
        }
        decade *= 10.0;
    }
}

/// The figure as PNG bytes (deterministic: same input, same bytes).
pub fn render_heatmap(fig: &HeatmapFigure) -> Result<Vec<u8>, PlotError> {
    ensure_fonts();
    let g = fig.grid;
    let win = fig.window;
    let longest = win.width.max(win.height).max(1) as f64;
    let mut scale = fig.panel_size.max(64) as f64 / longest;
    if scale >= 1.0 {
        // Whole screen pixels per map pixel keep the walls crisp.
        scale = scale.round();
    }
    let side = |pixels: usize| ((pixels as f64 * scale).round() as u64).max(1);
    let (width, height) = (side(win.width), side(win.height));
    if width > MAX_PANEL_SIDE || height > MAX_PANEL_SIDE || g.width == 0 || g.height == 0 {
        return Err(PlotError::PanelSize { width, height });
    }
    let (pw, ph) = (width as u32, height as u32);

    // The map panel, composed pixel by pixel: map, translucent blocks, walls on top.
    let mut panel = vec![0u8; (pw * ph * 3) as usize];
    for j in 0..ph {
        let row = (win.row0 + ((j as f64 + 0.5) / scale) as usize).min(g.height - 1);
        for i in 0..pw {
            let col = (win.col0 + ((i as f64 + 0.5) / scale) as usize).min(g.width - 1);
            let at = |c: usize, r: usize| {
                g.at_pixel(Pixel {
                    col: c as i64,
                    row: r as i64,
                })
                .unwrap_or(OCC_GRID_UNKNOWN)
            };
            let mut occ = at(col, row);
            if scale < 1.0 {
                // Shrinking: a screen pixel covers several map pixels, and a one-pixel wall
                // must not vanish between them.
                let span = |k: u32, lo: usize, hi: usize| {
                    let a = lo + (k as f64 / scale) as usize;
                    let b = (lo + ((k + 1) as f64 / scale) as usize).clamp(a + 1, hi);
                    a.min(hi - 1)..b
                };
                let rows = span(j, win.row0, win.row0 + win.height);
                let cols = span(i, win.col0, win.col0 + win.width);
                if rows
                    .flat_map(|r| cols.clone().map(move |c| (c, r)))
                    .any(|(c, r)| at(c, r) == OCC_GRID_OCCUPIED)
                {
                    occ = OCC_GRID_OCCUPIED;
                }
            }
            let mut rgb = map_colour(occ);
            if occ != OCC_GRID_OCCUPIED
                && let Some(mean) = fig.means.mean(col / fig.means.block, row / fig.means.block)
            {
                rgb = blend(rgb, colour_of(mean, fig.range), BLOCK_ALPHA);
            }
            let k = ((j * pw + i) * 3) as usize;
            panel[k..k + 3].copy_from_slice(&[rgb.0, rgb.1, rgb.2]);
        }
    }

    const TITLE_H: u32 = 44;
    const Y_LABEL: u32 = 76;
    const X_LABEL: u32 = 48;
    const GAP: u32 = 12;
    const SIDE_W: u32 = 250;
    let side_h = 470;
    const LEFT: u32 = 8;
    let width = LEFT + Y_LABEL + pw + GAP + SIDE_W;
    let height = TITLE_H + GAP + ph.max(side_h) + X_LABEL;
    let mut buf = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        root.draw(&Text::new(
            fig.title.to_string(),
            ((LEFT + Y_LABEL) as i32, 12),
            (FONT_FAMILY, 20).into_font().style(FontStyle::Bold),
        ))
        .map_err(draw_err)?;

        // Chart coordinates: metres along the image's columns and up its rows, offset by the
        // origin, i.e. world coordinates when the origin has no yaw.
        let res = g.resolution;
        let (ox, oy) = (g.origin[0], g.origin[1]);
        let x0 = ox + win.col0 as f64 * res;
        let x1 = ox + (win.col0 + win.width) as f64 * res;
        let y0 = oy + (g.height - (win.row0 + win.height)) as f64 * res;
        let y1 = oy + (g.height - win.row0) as f64 * res;
        let chart_area = root.clone().shrink(
            (LEFT, TITLE_H + GAP - 8),
            (Y_LABEL + pw + 10, ph + X_LABEL + 8),
        );
        let mut chart = ChartBuilder::on(&chart_area)
            .margin_top(8)
            .margin_right(10)
            .x_label_area_size(X_LABEL)
            .y_label_area_size(Y_LABEL)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(draw_err)?;
        let yaw = g.origin[2];
        let (xdesc, ydesc) = if yaw == 0.0 {
            ("x (m)".to_string(), "y (m)".to_string())
        } else {
            (
                format!("along image columns (m), map yaw {yaw:.3} rad"),
                "up image rows (m)".to_string(),
            )
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(xdesc)
            .y_desc(ydesc)
            .x_labels(8)
            .y_labels(8)
            .label_style((FONT_FAMILY, 13))
            .axis_desc_style((FONT_FAMILY, 14))
            .x_label_formatter(&|v| format!("{v:.1}"))
            .y_label_formatter(&|v| format!("{v:.1}"))
            .draw()
            .map_err(draw_err)?;
        let image = BitMapElement::<_, plotters::backend::RGBPixel>::with_owned_buffer(
            (x0, y1),
            (pw, ph),
            panel,
        )
        .ok_or_else(|| PlotError::Draw("panel buffer size".into()))?;
        chart
            .draw_series(std::iter::once(image))
            .map_err(draw_err)?;

        let to_chart = |x: f64, y: f64| {
            let (u, v) = g.world_to_grid_frame(x, y);
            (ox + u, oy + v)
        };
        let inside = |(cx, cy): (f64, f64)| cx >= x0 && cx <= x1 && cy >= y0 && cy <= y1;
        let missing: Vec<(f64, f64)> = fig
            .points
            .iter()
            .filter(|(_, has)| !has)
            .map(|((x, y), _)| to_chart(*x, *y))
            .filter(|p| inside(*p))
            .collect();
        let present: Vec<(f64, f64)> = fig
            .points
            .iter()
            .filter(|(_, has)| *has)
            .map(|((x, y), _)| to_chart(*x, *y))
            .filter(|p| inside(*p))
            .collect();
        // Dense surveys have thousands of points: small translucent dots keep the blocks'
        // colours readable.
        let r = if present.len() + missing.len() > 500 {
            1
        } else {
            3
        };
        chart
            .draw_series(
                missing
                    .iter()
                    .map(|&p| Circle::new(p, r + 1, RGBColor(200, 40, 40).stroke_width(1))),
            )
            .map_err(draw_err)?;
        chart
            .draw_series(
                present
                    .iter()
                    .map(|&p| Circle::new(p, r, RGBColor(20, 20, 20).mix(0.6).filled())),
            )
            .map_err(draw_err)?;
        if let Some((ax, ay)) = fig.anchor_position {
            let p = to_chart(ax, ay);
            if inside(p) {
                chart
                    .draw_series([
                        TriangleMarker::new(p, 12, WHITE.filled()),
                        TriangleMarker::new(p, 8, RGBColor(230, 30, 30).filled()),
                    ])
                    .map_err(draw_err)?;
            }
        }

        let side = root.clone().shrink(
            (LEFT + Y_LABEL + pw + GAP + 10, TITLE_H + GAP),
            (SIDE_W - 10, side_h),
        );
        draw_side_panel(&side, fig, scale)?;
        root.present().map_err(draw_err)?;
    }
    encode_png(&buf, width, height)
}

fn draw_side_panel(
    area: &DrawingArea<BitMapBackend, Shift>,
    fig: &HeatmapFigure,
    scale: f64,
) -> Result<(), PlotError> {
    let font = |size: u32| (FONT_FAMILY, size).into_font();
    let (lo, hi) = fig.range;
    // Colour bar.
    let (bx, by, bw, bh) = (4i32, 24i32, 22i32, 230i32);
    area.draw(&Text::new("RSSI (dBm)", (0, 0), font(15)))
        .map_err(draw_err)?;
    for k in 0..bh {
        let t = 1.0 - (k as f64 + 0.5) / bh as f64;
        let (r, g, b) = viridis(t);
        area.draw(&Rectangle::new(
            [(bx, by + k), (bx + bw, by + k + 1)],
            RGBColor(r, g, b).filled(),
        ))
        .map_err(draw_err)?;
    }
    area.draw(&Rectangle::new(
        [(bx, by), (bx + bw, by + bh)],
        BLACK.stroke_width(1),
    ))
    .map_err(draw_err)?;
    let span = hi - lo;
    if span > 0.0 {
        let step = tick_step(span);
        let mut v = (lo / step).ceil() * step;
        while v <= hi + 1e-9 {
            let y = by + ((hi - v) / span * bh as f64).round() as i32;
            area.draw(&PathElement::new(
                [(bx + bw, y), (bx + bw + 5, y)],
                BLACK.stroke_width(1),
            ))
            .map_err(draw_err)?;
            area.draw(&Text::new(
                format!("{v:.0}"),
                (bx + bw + 8, y - 7),
                font(13),
            ))
            .map_err(draw_err)?;
            v += step;
        }
    }

    // Legend.
    let block_m = fig.means.block as f64 * fig.grid.resolution;
    let mut y = by + bh + 22;
    let lx = 30;
    let line = |y: i32, text: String| Text::new(text, (lx, y - 8), font(13));
    let swatch = |y: i32, c: (u8, u8, u8)| {
        Rectangle::new([(4, y - 7), (20, y + 7)], RGBColor(c.0, c.1, c.2).filled())
    };
    area.draw(&swatch(y, colour_of((lo + hi) / 2.0, fig.range)))
        .map_err(draw_err)?;
    area.draw(&line(
        y,
        format!(
            "mean of a {b}x{b} px block ({block_m:.2} m)",
            b = fig.means.block
        ),
    ))
    .map_err(draw_err)?;
    y += 22;
    area.draw(&Circle::new(
        (12, y),
        3,
        RGBColor(20, 20, 20).mix(0.6).filled(),
    ))
    .map_err(draw_err)?;
    area.draw(&line(y, format!("reading ({})", fig.means.samples_used)))
        .map_err(draw_err)?;
    y += 22;
    area.draw(&Circle::new(
        (12, y),
        4,
        RGBColor(200, 40, 40).stroke_width(1),
    ))
    .map_err(draw_err)?;
    area.draw(&line(
        y,
        format!("no reading ({})", fig.means.samples_missing),
    ))
    .map_err(draw_err)?;
    if fig.anchor_position.is_some() {
        y += 22;
        area.draw(&TriangleMarker::new(
            (12, y),
            8,
            RGBColor(230, 30, 30).filled(),
        ))
        .map_err(draw_err)?;
        area.draw(&line(y, "anchor".into())).map_err(draw_err)?;
    }
    for (c, text) in [
        (WALL_RGB, "occupied"),
        (FREE_RGB, "free"),
        (UNKNOWN_RGB, "unknown"),
    ] {
        y += 22;
        area.draw(&swatch(y, c)).map_err(draw_err)?;
        area.draw(&Rectangle::new(
            [(4, y - 7), (20, y + 7)],
            BLACK.stroke_width(1),
        ))
        .map_err(draw_err)?;
        area.draw(&line(y, text.into())).map_err(draw_err)?;
    }
    y += 26;
    area.draw(&Text::new(
        format!("outside the map: {}", fig.means.samples_outside),
        (4, y - 8),
        font(13),
    ))
    .map_err(draw_err)?;
    y += 20;
    area.draw(&Text::new(
        format!(
            "{:.3} m/px, {} px/map px",
            fig.grid.resolution,
            fmt_scale(scale)
        ),
        (4, y - 8),
        font(12),
    ))
    .map_err(draw_err)?;
    Ok(())
}

fn fmt_scale(s: f64) -> String {
    if s >= 1.0 {
        format!("{s:.0}")
    } else {
        format!("{s:.2}")
    }
}

fn encode_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, PlotError> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(rgb, width, height, image::ExtendedColorType::Rgb8)
        .map_err(|e| PlotError::Encode(e.to_string()))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(w: usize, h: usize) -> OccupancyGrid {
        OccupancyGrid {
            width: w,
            height: h,
            resolution: 0.1,
            origin: [0.0, 0.0, 0.0],
            data: vec![0; w * h],
        }
    }

    #[test]
    fn tick_steps_give_a_handful_of_ticks_for_any_span() {
        assert_eq!(tick_step(15.0), 2.0);
        assert_eq!(tick_step(70.0), 10.0);
        assert_eq!(tick_step(1e12), 2e11);
        assert!(tick_step(f64::MAX).is_finite());
    }

    #[test]
    fn block_means_average_per_block_and_count_outside() {
        let g = grid(16, 16);
        // Pixels (col 0, row 15) and (col 7, row 8) share block (0, 1); (col 8, row 15) is block (1, 1).
        let pos = [
            (0.05, 0.05),
            (0.75, 0.75),
            (0.85, 0.05),
            (5.0, 5.0),
            (0.1, 0.1),
        ];
        let rssi = [-50.0, -60.0, -70.0, -40.0, f64::NAN];
        let m = BlockMeans::compute(&g, 8, &pos, &rssi).unwrap();
        assert_eq!((m.cols, m.rows), (2, 2));
        assert_eq!(m.mean(0, 1), Some(-55.0));
        assert_eq!(m.mean(1, 1), Some(-70.0));
        assert_eq!(m.mean(0, 0), None);
        assert_eq!(
            (m.samples_used, m.samples_outside, m.samples_missing),
            (3, 1, 1)
        );
        assert_eq!(m.range(), Some((-70.0, -55.0)));
        assert_eq!(m.blocks().len(), 2);
        assert!(BlockMeans::compute(&g, 0, &pos, &rssi).is_err());
    }

    #[test]
    fn partial_blocks_at_the_edges() {
        let g = grid(10, 9);
        let m = BlockMeans::compute(&g, 4, &[(0.95, 0.05)], &[-1.0]).unwrap();
        assert_eq!((m.cols, m.rows), (3, 3));
        // Column 9, row 8 → block (2, 2).
        assert_eq!(m.mean(2, 2), Some(-1.0));
    }

    #[test]
    fn window_covers_known_cells_and_points() {
        let mut g = grid(20, 20);
        g.data.iter_mut().for_each(|v| *v = OCC_GRID_UNKNOWN);
        // Known cell at grid row 2 (image row 17), column 5.
        g.data[2 * 20 + 5] = 0;
        // Without points: the known cells plus the margin.
        let w = Window::of_interest(&g, &[], 1);
        assert_eq!(
            w,
            Window {
                col0: 4,
                row0: 16,
                width: 3,
                height: 3
            }
        );
        // With points: the points plus the margin (stray known cells do not widen it).
        let w = Window::of_interest(
            &g,
            &[Pixel { col: 9, row: 10 }, Pixel { col: 12, row: 11 }],
            2,
        );
        assert_eq!(
            w,
            Window {
                col0: 7,
                row0: 8,
                width: 8,
                height: 6
            }
        );
    }

    #[test]
    fn render_is_a_png_and_deterministic() {
        let g = grid(40, 30);
        let pos = [(0.5, 0.5), (2.0, 1.0)];
        let m = BlockMeans::compute(&g, 8, &pos, &[-50.0, -70.0]).unwrap();
        let pts = [(pos[0], true), (pos[1], true), ((1.0, 1.0), false)];
        let fig = HeatmapFigure {
            grid: &g,
            means: &m,
            title: "anchor A",
            points: &pts,
            range: (-70.0, -50.0),
            window: Window::full(&g),
            anchor_position: Some((1.0, 2.0)),
            panel_size: 400,
        };
        let a = render_heatmap(&fig).unwrap();
        assert!(a.starts_with(b"\x89PNG"));
        assert_eq!(a, render_heatmap(&fig).unwrap());
        let img = image::load_from_memory(&a).unwrap().to_rgb8();
        // Scale 10: map pixel (col 2, row 27) holds block (0, 3) with mean −50 → blended yellow.
        let expected = blend(FREE_RGB, colour_of(-50.0, fig.range), BLOCK_ALPHA);
        let found = img.pixels().any(|p| (p.0[0], p.0[1], p.0[2]) == expected);
        assert!(found, "no pixel has the block colour {expected:?}");
    }

    #[test]
    fn ticks() {
        assert_eq!(tick_step(6.0), 1.0);
        assert_eq!(tick_step(40.0), 5.0);
        assert_eq!(tick_step(70.0), 10.0);
    }
}
