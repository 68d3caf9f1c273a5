//! The error-CDF figure comparing models: for each panel (a feature set), the empirical
//! cumulative distribution of the Euclidean distance error of every model.

use plotters::prelude::*;

use crate::plot::{FONT_FAMILY, ensure_fonts, viridis};

/// One curve: a label and its distance errors (metres, any order).
#[derive(Debug, Clone)]
pub struct Curve {
    pub label: String,
    pub errors: Vec<f64>,
}

/// One panel of the figure.
#[derive(Debug, Clone)]
pub struct Panel {
    pub title: String,
    pub curves: Vec<Curve>,
}

#[derive(Debug, thiserror::Error)]
#[error("cannot draw the error CDF: {0}")]
pub struct PlotError(String);

fn err(e: impl std::fmt::Display) -> PlotError {
    PlotError(e.to_string())
}

/// Renders the panels side by side and returns the PNG bytes. The x axis ends at the largest
/// 99th percentile of the curves, so one model's outliers do not squash the others.
pub fn error_cdf_png(title: &str, panels: &[Panel]) -> Result<Vec<u8>, PlotError> {
    ensure_fonts();
    let panel_w = 640u32;
    let (w, h) = (panel_w * panels.len().max(1) as u32, 520u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let x_max = panels
        .iter()
        .flat_map(|p| &p.curves)
        .map(|c| super::percentile(&c.errors, 99.0))
        .filter(|v| v.is_finite())
        .fold(0.5f64, f64::max)
        .ceil();
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root
            .titled(title, (FONT_FAMILY, 22).into_font())
            .map_err(err)?;
        let areas = root.split_evenly((1, panels.len().max(1)));
        for (area, panel) in areas.iter().zip(panels) {
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, (FONT_FAMILY, 18).into_font())
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(0.0..x_max, 0.0..1.0)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("distance error [m]")
                .y_desc("fraction of test points")
                .label_style((FONT_FAMILY, 13).into_font())
                .draw()
                .map_err(err)?;
            let n = panel.curves.len().max(2);
            for (i, curve) in panel.curves.iter().enumerate() {
                let (r, g, b) = viridis(i as f64 / (n - 1) as f64 * 0.9);
                let color = RGBColor(r, g, b);
                let mut e = curve.errors.clone();
                e.sort_by(f64::total_cmp);
                let m = e.len().max(1) as f64;
                let mut points = vec![(0.0, 0.0)];
                for (j, v) in e.iter().enumerate() {
                    let v = v.min(x_max);
                    points.push((v, j as f64 / m));
                    points.push((v, (j + 1) as f64 / m));
                }
                chart
                    .draw_series(LineSeries::new(points, color.stroke_width(2)))
                    .map_err(err)?
                    .label(curve.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                    });
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FONT_FAMILY, 13).into_font())
                .draw()
                .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(&buf, w, h, image::ExtendedColorType::Rgb8)
        .map_err(err)?;
    Ok(png)
}

use image::ImageEncoder;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_a_png_of_the_right_size() {
        let panel = Panel {
            title: "raw".into(),
            curves: vec![
                Curve {
                    label: "a".into(),
                    errors: vec![0.1, 0.5, 1.0],
                },
                Curve {
                    label: "b".into(),
                    errors: vec![0.2, 2.0],
                },
            ],
        };
        let png = error_cdf_png("t", &[panel.clone(), panel]).unwrap();
        let img = image::load_from_memory(&png).unwrap();
        assert_eq!((img.width(), img.height()), (1280, 520));
    }
}
