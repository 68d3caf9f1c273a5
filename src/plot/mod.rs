//! PNG plots shared by heatmap, train-localizer, eval-vision and pipeline-run.
//!
//! Text needs a font, and a fresh machine may have none: the DejaVu Sans font (Bitstream Vera
//! licence, see `assets/fonts/`) is compiled in and registered with plotters once.

pub mod heatmap;
pub mod trip;

use std::sync::Once;

use plotters::style::{FontStyle, register_font};

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// The font family name to use in plotters text styles.
pub const FONT_FAMILY: &str = "sans-serif";

/// Makes [`FONT_FAMILY`] available to plotters; call before drawing any text.
pub fn ensure_fonts() {
    REGISTER.call_once(|| {
        // The embedded font is known to parse; a failure would only lose labels.
        let _ = register_font(FONT_FAMILY, FontStyle::Normal, FONT);
        let _ = register_font(FONT_FAMILY, FontStyle::Bold, FONT);
    });
}

/// Viridis colour map (perceptually uniform, readable in grey and by colour-blind readers),
/// `t` in [0, 1]; 9 control points from matplotlib's table, linearly interpolated.
pub fn viridis(t: f64) -> (u8, u8, u8) {
    const STOPS: [(f64, f64, f64); 9] = [
        (0.267004, 0.004874, 0.329415),
        (0.282623, 0.140926, 0.457517),
        (0.253935, 0.265254, 0.529983),
        (0.206756, 0.371758, 0.553117),
        (0.163625, 0.471133, 0.558148),
        (0.127568, 0.566949, 0.550556),
        (0.134692, 0.658636, 0.517649),
        (0.266941, 0.748751, 0.440573),
        (0.993248, 0.906157, 0.143936),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let lerp = |p: f64, q: f64| ((p + (q - p) * f) * 255.0).round() as u8;
    (lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends() {
        assert_eq!(viridis(0.0), (68, 1, 84));
        assert_eq!(viridis(1.0), (253, 231, 37));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
    }
}
