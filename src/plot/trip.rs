//! pipeline-run's figures: a camera frame with its detections drawn (red for a fallen person),
//! and the map with the robot's trip (start, planned path, estimated and true positions).

use plotters::prelude::*;

use super::{FONT_FAMILY, ensure_fonts};
use crate::map::{OCC_GRID_OCCUPIED, OCC_GRID_UNKNOWN, OccupancyGrid, Pixel};
use crate::vision::Detection;

#[derive(Debug, thiserror::Error)]
pub enum TripPlotError {
    #[error("drawing failed: {0}")]
    Draw(String),
    #[error("PNG encoding failed: {0}")]
    Png(#[from] image::ImageError),
}

fn draw_err<E: std::fmt::Debug>(e: E) -> TripPlotError {
    TripPlotError::Draw(format!("{e:?}"))
}

const FALLEN: RGBColor = RGBColor(220, 30, 30);
const OTHER: RGBColor = RGBColor(30, 170, 60);

fn png(img: &image::RgbImage) -> Result<Vec<u8>, TripPlotError> {
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)?;
    Ok(out.into_inner())
}

/// The frame with a box per detection (red when `is_fallen`, green otherwise), its class and
/// score, and `caption` on a bar across the top; as PNG bytes.
pub fn annotate_frame(
    frame: &image::RgbImage,
    detections: &[Detection],
    is_fallen: &dyn Fn(&Detection) -> bool,
    caption: &str,
) -> Result<Vec<u8>, TripPlotError> {
    ensure_fonts();
    let mut img = frame.clone();
    let (w, h) = img.dimensions();
    {
        let root = BitMapBackend::with_buffer(&mut img, (w, h)).into_drawing_area();
        for d in detections {
            let colour = if is_fallen(d) { FALLEN } else { OTHER };
            let [x1, y1, x2, y2] = d.xyxy.map(|v| v.round() as i32);
            for k in 0..3 {
                root.draw(&Rectangle::new(
                    [(x1 + k, y1 + k), (x2 - k, y2 - k)],
                    colour.stroke_width(1),
                ))
                .map_err(draw_err)?;
            }
            let label = format!("{} {:.2}", d.class_name, d.score);
            let ty = (y1 - 20).max(0);
            root.draw(&Rectangle::new(
                [(x1, ty), (x1 + 9 * label.len() as i32 + 6, ty + 20)],
                colour.filled(),
            ))
            .map_err(draw_err)?;
            root.draw(&Text::new(
                label,
                (x1 + 3, ty + 2),
                (FONT_FAMILY, 15).into_font().color(&WHITE),
            ))
            .map_err(draw_err)?;
        }
        root.draw(&Rectangle::new(
            [(0, 0), (w as i32, 24)],
            RGBColor(0, 0, 0).mix(0.6).filled(),
        ))
        .map_err(draw_err)?;
        root.draw(&Text::new(
            caption.to_string(),
            (6, 4),
            (FONT_FAMILY, 15).into_font().color(&WHITE),
        ))
        .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    png(&img)
}

/// What the trip map shows (world metres, map frame).
#[derive(Debug, Clone)]
pub struct TripFigure<'a> {
    pub grid: &'a OccupancyGrid,
    pub title: &'a str,
    pub start: (f64, f64),
    pub estimate: Option<(f64, f64)>,
    pub truth: Option<(f64, f64)>,
    pub path: &'a [(f64, f64)],
}

/// The map around the trip, with the path (blue), the robot's start (blue square), the
/// estimated position (orange cross) and the true one (green circle); as PNG bytes.
pub fn render_trip(fig: &TripFigure) -> Result<Vec<u8>, TripPlotError> {
    ensure_fonts();
    let g = fig.grid;
    // Fractional image pixel of a world point.
    let to_px = |(x, y): (f64, f64)| {
        let (u, v) = g.world_to_grid_frame(x, y);
        (u / g.resolution, g.height as f64 - v / g.resolution)
    };
    let mut points: Vec<(f64, f64)> = vec![to_px(fig.start)];
    points.extend(fig.estimate.map(to_px));
    points.extend(fig.truth.map(to_px));
    points.extend(fig.path.iter().map(|&p| to_px(p)));
    // Show the known part of the map, widened to every point of the trip.
    let known = crate::plot::heatmap::Window::of_interest(g, &[], 10);
    let (mut c0, mut r0) = (known.col0 as f64, known.row0 as f64);
    let (mut c1, mut r1) = (
        (known.col0 + known.width) as f64,
        (known.row0 + known.height) as f64,
    );
    for (c, r) in &points {
        c0 = c0.min(c - 10.0);
        r0 = r0.min(r - 10.0);
        c1 = c1.max(c + 10.0);
        r1 = r1.max(r + 10.0);
    }
    let longest = (c1 - c0).max(r1 - r0).max(1.0);
    let scale = (640.0 / longest).clamp(0.25, 8.0);
    let pw = ((c1 - c0) * scale).ceil() as u32;
    let ph = ((r1 - r0) * scale).ceil() as u32;
    const TOP: u32 = 36;
    const BOTTOM: u32 = 28;
    let (width, height) = (pw.max(420), ph + TOP + BOTTOM);
    let mut img = image::RgbImage::from_pixel(width, height, image::Rgb([255, 255, 255]));
    for j in 0..ph {
        for i in 0..pw {
            let col = (c0 + (i as f64 + 0.5) / scale).floor() as i64;
            let row = (r0 + (j as f64 + 0.5) / scale).floor() as i64;
            let v = g.at_pixel(Pixel { col, row }).unwrap_or(OCC_GRID_UNKNOWN);
            let rgb = match v {
                OCC_GRID_UNKNOWN => [214, 214, 214],
                OCC_GRID_OCCUPIED => [25, 25, 25],
                0 => [255, 255, 255],
                v => {
                    let k = (255.0 - v.clamp(0, 100) as f64 * 2.3).round() as u8;
                    [k, k, k]
                }
            };
            img.put_pixel(i, j + TOP, image::Rgb(rgb));
        }
    }
    let screen = |p: (f64, f64)| {
        let (c, r) = to_px(p);
        (
            ((c - c0) * scale).round() as i32,
            ((r - r0) * scale).round() as i32 + TOP as i32,
        )
    };
    {
        let root = BitMapBackend::with_buffer(&mut img, (width, height)).into_drawing_area();
        let blue = RGBColor(30, 90, 220);
        let orange = RGBColor(240, 140, 0);
        let green = RGBColor(0, 150, 70);
        if fig.path.len() > 1 {
            root.draw(&PathElement::new(
                fig.path.iter().map(|&p| screen(p)).collect::<Vec<_>>(),
                blue.stroke_width(3),
            ))
            .map_err(draw_err)?;
        }
        let (sx, sy) = screen(fig.start);
        root.draw(&Rectangle::new(
            [(sx - 6, sy - 6), (sx + 6, sy + 6)],
            blue.filled(),
        ))
        .map_err(draw_err)?;
        if let Some(t) = fig.truth {
            root.draw(&Circle::new(screen(t), 8, green.stroke_width(3)))
                .map_err(draw_err)?;
        }
        if let Some(e) = fig.estimate {
            let (ex, ey) = screen(e);
            for (a, b) in [((-7, -7), (7, 7)), ((-7, 7), (7, -7))] {
                root.draw(&PathElement::new(
                    vec![(ex + a.0, ey + a.1), (ex + b.0, ey + b.1)],
                    orange.stroke_width(3),
                ))
                .map_err(draw_err)?;
            }
        }
        root.draw(&Text::new(
            fig.title.to_string(),
            (8, 8),
            (FONT_FAMILY, 18).into_font().style(FontStyle::Bold),
        ))
        .map_err(draw_err)?;
        let y = (height - BOTTOM + 6) as i32;
        let legend = [
            (blue, "robot start / planned path"),
            (orange, "estimated position"),
            (green, "true position"),
        ];
        let mut x = 8;
        for (colour, text) in legend {
            root.draw(&Rectangle::new(
                [(x, y + 2), (x + 12, y + 14)],
                colour.filled(),
            ))
            .map_err(draw_err)?;
            root.draw(&Text::new(text, (x + 16, y), (FONT_FAMILY, 14)))
                .map_err(draw_err)?;
            x += 20 + 8 * text.len() as i32;
        }
        root.present().map_err(draw_err)?;
    }
    png(&img)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn detection(class: &str) -> Detection {
        Detection {
            xyxy: [10.0, 30.0, 60.0, 90.0],
            score: 0.9,
            class_id: 0,
            class_name: class.into(),
        }
    }

    #[test]
    fn fallen_boxes_are_red_and_others_green() {
        let frame = image::RgbImage::from_pixel(100, 100, image::Rgb([128, 128, 128]));
        let fallen = |d: &Detection| d.class_name == "Fall";
        let decode = |bytes: Vec<u8>| image::load_from_memory(&bytes).unwrap().to_rgb8();
        let red = decode(annotate_frame(&frame, &[detection("Fall")], &fallen, "t").unwrap());
        let green = decode(annotate_frame(&frame, &[detection("Normal")], &fallen, "t").unwrap());
        // The box's left edge, below the label.
        assert_eq!(red.get_pixel(11, 70).0, [220, 30, 30]);
        assert_eq!(green.get_pixel(11, 70).0, [30, 170, 60]);
        // Inside the box the frame is untouched.
        assert_eq!(red.get_pixel(35, 70).0, [128, 128, 128]);
    }
}
