//! The paper's vision figures as PNG: mAP50 against inference time and model size
//! (Figs. `fig:map_vs_inference_time`, `fig:map_vs_model_size`), sorted mAP50 bars
//! (Fig. `fig:map50_rank`), PR curves and confusion matrices (Fig. `fig:classifiers_results`).

use plotters::prelude::*;

use crate::plot::{FONT_FAMILY, ensure_fonts, viridis};

#[derive(Debug, thiserror::Error)]
#[error("plot: {0}")]
pub struct PlotError(String);

fn perr(e: impl std::fmt::Display) -> PlotError {
    PlotError(e.to_string())
}

/// A labelled point.
#[derive(Debug, Clone)]
pub struct Point {
    pub label: String,
    pub x: f64,
    pub y: f64,
}

/// A labelled curve.
#[derive(Debug, Clone)]
pub struct Curve {
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

const W: u32 = 900;
const H: u32 = 600;

fn encode(buf: Vec<u8>, w: u32, h: u32) -> Result<Vec<u8>, PlotError> {
    let img = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| perr("bad buffer"))?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .map_err(perr)?;
    Ok(out.into_inner())
}

fn colour(i: usize, n: usize) -> RGBColor {
    let t = if n <= 1 {
        0.0
    } else {
        i as f64 / (n - 1) as f64 * 0.85
    };
    let (r, g, b) = viridis(t);
    RGBColor(r, g, b)
}

fn padded_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.15).max(hi.abs() * 0.1).max(1e-3);
    ((lo - pad).max(0.0), hi + pad)
}

/// A labelled scatter plot (one point per model).
pub fn scatter(
    title: &str,
    x_label: &str,
    y_label: &str,
    pts: &[Point],
) -> Result<Vec<u8>, PlotError> {
    ensure_fonts();
    let mut buf = vec![255u8; (W * H * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(perr)?;
        let (x0, x1) = padded_range(pts.iter().map(|p| p.x));
        let (y0, y1) = padded_range(pts.iter().map(|p| p.y));
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT_FAMILY, 26))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1.min(1.05).max(y0 + 1e-3))
            .map_err(perr)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style((FONT_FAMILY, 16))
            .draw()
            .map_err(perr)?;
        for (i, p) in pts.iter().enumerate() {
            let c = colour(i, pts.len());
            chart
                .draw_series(std::iter::once(Circle::new((p.x, p.y), 8, c.filled())))
                .map_err(perr)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    p.label.clone(),
                    (p.x, p.y),
                    (FONT_FAMILY, 16).into_font().color(&BLACK),
                )))
                .map_err(perr)?;
        }
        root.present().map_err(perr)?;
    }
    encode(buf, W, H)
}

/// Bars in the given order (the caller sorts them).
pub fn bars(title: &str, y_label: &str, bars: &[(String, f64)]) -> Result<Vec<u8>, PlotError> {
    ensure_fonts();
    let mut buf = vec![255u8; (W * H * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(perr)?;
        let n = bars.len().max(1);
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT_FAMILY, 26))
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(70)
            .build_cartesian_2d(0f64..n as f64, 0f64..1.05)
            .map_err(perr)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .x_desc("model")
            .y_desc(y_label)
            .label_style((FONT_FAMILY, 16))
            .draw()
            .map_err(perr)?;
        for (i, (label, v)) in bars.iter().enumerate() {
            let c = colour(i, bars.len());
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(i as f64 + 0.15, 0.0), (i as f64 + 0.85, *v)],
                    c.filled(),
                )))
                .map_err(perr)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{v:.3}"),
                    (i as f64 + 0.3, v + 0.02),
                    (FONT_FAMILY, 16).into_font(),
                )))
                .map_err(perr)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    label.clone(),
                    (i as f64 + 0.15, v + 0.06),
                    (FONT_FAMILY, 15).into_font(),
                )))
                .map_err(perr)?;
        }
        root.present().map_err(perr)?;
    }
    encode(buf, W, H)
}

/// Line plot of curves in [0, 1]², with a legend (PR and ROC curves).
pub fn line_plot(
    title: &str,
    x_label: &str,
    y_label: &str,
    curves: &[Curve],
) -> Result<Vec<u8>, PlotError> {
    ensure_fonts();
    let mut buf = vec![255u8; (W * H * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(perr)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT_FAMILY, 24))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..1.0, 0f64..1.05)
            .map_err(perr)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style((FONT_FAMILY, 16))
            .draw()
            .map_err(perr)?;
        for (i, c) in curves.iter().enumerate() {
            let col = colour(i, curves.len());
            chart
                .draw_series(LineSeries::new(
                    c.x.iter().copied().zip(c.y.iter().copied()),
                    col.stroke_width(3),
                ))
                .map_err(perr)?
                .label(c.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .label_font((FONT_FAMILY, 16))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerLeft)
            .draw()
            .map_err(perr)?;
        root.present().map_err(perr)?;
    }
    encode(buf, W, H)
}

/// A confusion matrix as a viridis heat map with counts; rows predicted, columns true.
pub fn confusion_matrix(
    title: &str,
    labels: &[String],
    m: &[Vec<usize>],
) -> Result<Vec<u8>, PlotError> {
    confusion_matrix_axes(title, labels, m, "true", "predicted")
}

/// A confusion matrix with explicit axis names (`m[row][col]`).
pub fn confusion_matrix_axes(
    title: &str,
    labels: &[String],
    m: &[Vec<usize>],
    col_name: &str,
    row_name: &str,
) -> Result<Vec<u8>, PlotError> {
    ensure_fonts();
    let (w, h) = (700u32, 640u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(perr)?;
        let n = labels.len().max(1);
        let max = m.iter().flatten().copied().max().unwrap_or(0).max(1) as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT_FAMILY, 22))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(110)
            .build_cartesian_2d(0f64..n as f64, 0f64..n as f64)
            .map_err(perr)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(0)
            .y_labels(0)
            .x_desc(col_name)
            .y_desc(row_name)
            .label_style((FONT_FAMILY, 16))
            .draw()
            .map_err(perr)?;
        for (r, row) in m.iter().enumerate() {
            for (c, &v) in row.iter().enumerate() {
                let t = v as f64 / max;
                let (cr, cg, cb) = viridis(t);
                let y = (n - 1 - r) as f64;
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(c as f64, y), (c as f64 + 1.0, y + 1.0)],
                        RGBColor(cr, cg, cb).filled(),
                    )))
                    .map_err(perr)?;
                let text_col = if t > 0.6 { BLACK } else { WHITE };
                chart
                    .draw_series(std::iter::once(Text::new(
                        v.to_string(),
                        (c as f64 + 0.42, y + 0.55),
                        (FONT_FAMILY, 22).into_font().color(&text_col),
                    )))
                    .map_err(perr)?;
            }
        }
        // Class names go in the label areas, outside the plotting area (which clips).
        let font: TextStyle = (FONT_FAMILY, 15).into_font().into();
        for (i, l) in labels.iter().enumerate() {
            let (px, py) = chart.backend_coord(&(i as f64 + 0.5, 0.0));
            let (tw, _) = root.estimate_text_size(l, &font).map_err(perr)?;
            root.draw(&Text::new(
                l.clone(),
                (px - tw as i32 / 2, py + 6),
                font.clone(),
            ))
            .map_err(perr)?;
            let (px, py) = chart.backend_coord(&(0.0, (n - 1 - i) as f64 + 0.5));
            root.draw(&Text::new(
                l.clone(),
                (px - tw as i32 - 6, py - 8),
                font.clone(),
            ))
            .map_err(perr)?;
        }
        root.present().map_err(perr)?;
    }
    encode(buf, w, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plots_are_pngs_of_the_right_size() {
        let png = scatter(
            "t",
            "x",
            "y",
            &[Point {
                label: "a".into(),
                x: 1.0,
                y: 0.5,
            }],
        )
        .unwrap();
        let img = image::load_from_memory(&png).unwrap();
        assert_eq!((img.width(), img.height()), (W, H));
        let png =
            confusion_matrix("cm", &["a".into(), "b".into()], &[vec![3, 1], vec![0, 2]]).unwrap();
        let img = image::load_from_memory(&png).unwrap().to_rgb8();
        // Not blank: the heat map paints non-white pixels.
        assert!(img.pixels().filter(|p| p.0 != [255, 255, 255]).count() > 1000);
    }
}
