//! Image pre-processing: Ultralytics' `LetterBox` (and its inverse, `scale_boxes`), FastestDet's
//! plain resize, and the planar float tensors the networks take.
//!
//! Geometry follows Ultralytics exactly, including Python's round-half-to-even and the `∓0.1`
//! that splits odd padding: `r = min(H/h, W/w)`, `new = round(w·r), round(h·r)`, padding
//! `(W − new_w)/2` (modulo the stride when stride-aligned), `top = round(dh − 0.1)`,
//! `bottom = round(dh + 0.1)`, colour 114. Pixels are resized with OpenCV's `INTER_LINEAR`
//! sampling grid (half-pixel centres) in floating point; OpenCV's 11-bit fixed-point rounding is
//! not reproduced, so a resized pixel may differ from cv2's by one grey level. Images whose
//! size already fits (for example 640×480 into a 640 model) are only padded, bit-exactly.

use image::RgbImage;

/// Ultralytics' padding colour.
pub const PAD_VALUE: u8 = 114;

/// How an image is brought to a target size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ResizeMode {
    /// Keep the aspect ratio and pad to exactly the target size (Ultralytics' letterbox).
    Letterbox,
    /// Keep the aspect ratio, scale the longer side to the target, no padding.
    Fit,
    /// Scale each axis independently to the target size.
    Stretch,
}

/// Where the original image lands in the output: `x_out = x·scale_x + pad_left`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResizePlan {
    pub src_w: u32,
    pub src_h: u32,
    /// Size of the resized content.
    pub new_w: u32,
    pub new_h: u32,
    /// Size of the whole output canvas.
    pub out_w: u32,
    pub out_h: u32,
    pub scale_x: f64,
    pub scale_y: f64,
    pub pad_left: f64,
    pub pad_top: f64,
}

/// Python's `round()` (half to even), which Ultralytics' arithmetic relies on.
fn py_round(x: f64) -> f64 {
    x.round_ties_even()
}

/// Plans the resize of a `w × h` image to `target` (width, height); `None` keeps the size.
pub fn plan_resize(w: u32, h: u32, target: Option<(u32, u32)>, mode: ResizeMode) -> ResizePlan {
    let identity = ResizePlan {
        src_w: w,
        src_h: h,
        new_w: w,
        new_h: h,
        out_w: w,
        out_h: h,
        scale_x: 1.0,
        scale_y: 1.0,
        pad_left: 0.0,
        pad_top: 0.0,
    };
    let Some((tw, th)) = target else {
        return identity;
    };
    match mode {
        ResizeMode::Letterbox => letterbox_plan(w, h, tw, th, None),
        ResizeMode::Fit => {
            let r = (f64::from(tw) / f64::from(w)).min(f64::from(th) / f64::from(h));
            let nw = (py_round(f64::from(w) * r) as u32).max(1);
            let nh = (py_round(f64::from(h) * r) as u32).max(1);
            ResizePlan {
                new_w: nw,
                new_h: nh,
                out_w: nw,
                out_h: nh,
                scale_x: f64::from(nw) / f64::from(w),
                scale_y: f64::from(nh) / f64::from(h),
                ..identity
            }
        }
        ResizeMode::Stretch => ResizePlan {
            new_w: tw,
            new_h: th,
            out_w: tw,
            out_h: th,
            scale_x: f64::from(tw) / f64::from(w),
            scale_y: f64::from(th) / f64::from(h),
            ..identity
        },
    }
}

/// Ultralytics `LetterBox(new_shape=(th, tw), auto=stride.is_some(), scaleup=True,
/// center=True)`; with a stride the canvas shrinks to the smallest stride multiple.
pub fn letterbox_plan(w: u32, h: u32, tw: u32, th: u32, stride: Option<u32>) -> ResizePlan {
    let r = (f64::from(th) / f64::from(h)).min(f64::from(tw) / f64::from(w));
    let nw = (py_round(f64::from(w) * r) as u32).max(1);
    let nh = (py_round(f64::from(h) * r) as u32).max(1);
    let mut dw = f64::from(tw) - f64::from(nw);
    let mut dh = f64::from(th) - f64::from(nh);
    if let Some(s) = stride {
        dw %= f64::from(s);
        dh %= f64::from(s);
    }
    dw /= 2.0;
    dh /= 2.0;
    let top = py_round(dh - 0.1);
    let bottom = py_round(dh + 0.1);
    let left = py_round(dw - 0.1);
    let right = py_round(dw + 0.1);
    ResizePlan {
        src_w: w,
        src_h: h,
        new_w: nw,
        new_h: nh,
        out_w: nw + (left + right) as u32,
        out_h: nh + (top + bottom) as u32,
        // Ultralytics maps boxes with the single gain r, not new/old per axis.
        scale_x: r,
        scale_y: r,
        pad_left: left,
        pad_top: top,
    }
}

/// Ultralytics `scale_boxes` (with `ratio_pad=None`): maps an `x1 y1 x2 y2` box from the
/// network input (`in_w × in_h`) back to the original `w × h` image and clips it.
pub fn unletterbox_box(b: [f32; 4], in_w: u32, in_h: u32, w: u32, h: u32) -> [f32; 4] {
    let gain = (f64::from(in_h) / f64::from(h)).min(f64::from(in_w) / f64::from(w));
    let pad_x = py_round((f64::from(in_w) - f64::from(w) * gain) / 2.0 - 0.1);
    let pad_y = py_round((f64::from(in_h) - f64::from(h) * gain) / 2.0 - 0.1);
    let f = |v: f32, pad: f64, max: u32| -> f32 {
        (((f64::from(v) - pad) / gain) as f32).clamp(0.0, max as f32)
    };
    [
        f(b[0], pad_x, w),
        f(b[1], pad_y, h),
        f(b[2], pad_x, w),
        f(b[3], pad_y, h),
    ]
}

/// Applies a plan: resizes the content (bilinear, OpenCV's sampling grid) and pads with 114.
pub fn apply_plan(img: &RgbImage, plan: &ResizePlan) -> RgbImage {
    let content = if (plan.new_w, plan.new_h) == img.dimensions() {
        img.clone()
    } else {
        resize_bilinear(img, plan.new_w, plan.new_h)
    };
    if (plan.out_w, plan.out_h) == (plan.new_w, plan.new_h) {
        return content;
    }
    let mut out = RgbImage::from_pixel(plan.out_w, plan.out_h, image::Rgb([PAD_VALUE; 3]));
    image::imageops::replace(
        &mut out,
        &content,
        plan.pad_left as i64,
        plan.pad_top as i64,
    );
    out
}

/// Source index pairs and weights along one axis for OpenCV's `INTER_LINEAR`.
fn linear_taps(src: u32, dst: u32) -> Vec<(usize, usize, f32)> {
    let scale = f64::from(src) / f64::from(dst);
    (0..dst)
        .map(|d| {
            let f = ((f64::from(d) + 0.5) * scale - 0.5) as f32;
            let mut s = f.floor() as i64;
            let mut frac = f - s as f32;
            if s < 0 {
                s = 0;
                frac = 0.0;
            }
            if s >= i64::from(src) - 1 {
                s = i64::from(src) - 1;
                frac = 0.0;
            }
            let s = s as usize;
            (s, (s + 1).min(src as usize - 1), frac)
        })
        .collect()
}

/// Bilinear resize on OpenCV's `INTER_LINEAR` grid (half-pixel centres, edge replication).
pub fn resize_bilinear(img: &RgbImage, w: u32, h: u32) -> RgbImage {
    let (sw, sh) = img.dimensions();
    let xs = linear_taps(sw, w);
    let ys = linear_taps(sh, h);
    let src = img.as_raw();
    let row = sw as usize * 3;
    let mut out = vec![0u8; w as usize * h as usize * 3];
    for (oy, &(y0, y1, fy)) in ys.iter().enumerate() {
        for (ox, &(x0, x1, fx)) in xs.iter().enumerate() {
            for c in 0..3 {
                let p = |y: usize, x: usize| f32::from(src[y * row + x * 3 + c]);
                let top = p(y0, x0) * (1.0 - fx) + p(y0, x1) * fx;
                let bottom = p(y1, x0) * (1.0 - fx) + p(y1, x1) * fx;
                let v = top * (1.0 - fy) + bottom * fy;
                out[(oy * w as usize + ox) * 3 + c] = v.round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    RgbImage::from_raw(w, h, out).unwrap_or_else(|| RgbImage::new(w, h))
}

/// Area weights along one axis for OpenCV's `INTER_AREA` (downscaling): each output pixel
/// averages the source interval `[d·s, (d+1)·s)` with fractional edge weights.
fn area_taps(src: u32, dst: u32) -> Vec<Vec<(usize, f32)>> {
    let scale = f64::from(src) / f64::from(dst);
    (0..dst)
        .map(|d| {
            let a = f64::from(d) * scale;
            let b = (a + scale).min(f64::from(src));
            let mut taps = Vec::new();
            let mut x = a.floor() as usize;
            while (x as f64) < b && x < src as usize {
                let lo = a.max(x as f64);
                let hi = b.min(x as f64 + 1.0);
                if hi > lo {
                    taps.push((x, ((hi - lo) / (b - a)) as f32));
                }
                x += 1;
            }
            taps
        })
        .collect()
}

/// Resize as OpenCV's `INTER_AREA` for downscaling (FastestDet's pre-processing); upscaling
/// falls back to bilinear, as OpenCV does.
pub fn resize_area(img: &RgbImage, w: u32, h: u32) -> RgbImage {
    let (sw, sh) = img.dimensions();
    if (sw, sh) == (w, h) {
        return img.clone();
    }
    if w > sw || h > sh {
        return resize_bilinear(img, w, h);
    }
    let xs = area_taps(sw, w);
    let ys = area_taps(sh, h);
    let src = img.as_raw();
    // Horizontal pass in float, then vertical.
    let mut tmp = vec![0f32; w as usize * sh as usize * 3];
    for y in 0..sh as usize {
        for (ox, taps) in xs.iter().enumerate() {
            for c in 0..3 {
                let mut acc = 0f32;
                for &(x, wt) in taps {
                    acc += f32::from(src[(y * sw as usize + x) * 3 + c]) * wt;
                }
                tmp[(y * w as usize + ox) * 3 + c] = acc;
            }
        }
    }
    let mut out = vec![0u8; w as usize * h as usize * 3];
    for (oy, taps) in ys.iter().enumerate() {
        for ox in 0..w as usize {
            for c in 0..3 {
                let mut acc = 0f32;
                for &(y, wt) in taps {
                    acc += tmp[(y * w as usize + ox) * 3 + c] * wt;
                }
                out[(oy * w as usize + ox) * 3 + c] = acc.round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    RgbImage::from_raw(w, h, out).unwrap_or_else(|| RgbImage::new(w, h))
}

/// Channel order of the network input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelOrder {
    Rgb,
    Bgr,
}

/// A `1 × 3 × H × W` float tensor with values in [0, 1] (pixel / 255), planar.
pub fn to_chw_tensor(img: &RgbImage, order: ChannelOrder) -> Vec<f32> {
    let (w, h) = img.dimensions();
    let plane = w as usize * h as usize;
    let mut out = vec![0f32; plane * 3];
    for (i, p) in img.pixels().enumerate() {
        for c in 0..3 {
            let src_c = match order {
                ChannelOrder::Rgb => c,
                ChannelOrder::Bgr => 2 - c,
            };
            out[c * plane + i] = f32::from(p.0[src_c]) / 255.0;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn letterbox_geometry_matches_ultralytics() {
        // 640x480 into 640x640: r = 1, pad 80 top and bottom.
        let p = letterbox_plan(640, 480, 640, 640, None);
        assert_eq!((p.new_w, p.new_h, p.out_w, p.out_h), (640, 480, 640, 640));
        assert_eq!((p.pad_left, p.pad_top), (0.0, 80.0));
        // Stride-aligned (auto=True): 480 + 160 % 32 = 480 + 0.
        let p = letterbox_plan(640, 480, 640, 640, Some(32));
        assert_eq!((p.out_w, p.out_h), (640, 480));
        // An odd padding: 1000x563 into 640: r = 0.64, new 640x360 (360.32 rounds), pad 140.
        let p = letterbox_plan(1000, 563, 640, 640, None);
        assert_eq!(
            (p.new_w, p.new_h, p.pad_top, p.out_h),
            (640, 360, 140.0, 640)
        );
        // 101 px of padding: top round(50.4) = 50, bottom round(50.6) = 51.
        let p = letterbox_plan(100, 539, 640, 640, None);
        assert_eq!(p.new_h, 640);
        assert_eq!(p.new_w, 119);
        assert_eq!((p.pad_left, p.out_w), (260.0, 640));
    }

    #[test]
    fn unletterbox_inverts_the_plan() {
        let p = letterbox_plan(1000, 563, 640, 640, None);
        let b = [100.0f32, 200.0, 300.0, 400.0];
        let x1 = (f64::from(b[0]) * p.scale_x + p.pad_left) as f32;
        let y1 = (f64::from(b[1]) * p.scale_y + p.pad_top) as f32;
        let x2 = (f64::from(b[2]) * p.scale_x + p.pad_left) as f32;
        let y2 = (f64::from(b[3]) * p.scale_y + p.pad_top) as f32;
        let back = unletterbox_box([x1, y1, x2, y2], 640, 640, 1000, 563);
        for (a, e) in back.iter().zip(b) {
            assert!((a - e).abs() < 1e-3, "{back:?}");
        }
        // Clipped to the image.
        let back = unletterbox_box([-10.0, 100.0, 700.0, 639.0], 640, 640, 1000, 563);
        assert_eq!(back[0], 0.0);
        assert_eq!(back[2], 1000.0);
        assert_eq!(back[3], 563.0);
    }

    #[test]
    fn padding_is_114_and_content_is_copied() {
        let img = RgbImage::from_pixel(4, 2, image::Rgb([10, 20, 30]));
        let p = letterbox_plan(4, 2, 4, 4, None);
        let out = apply_plan(&img, &p);
        assert_eq!(out.dimensions(), (4, 4));
        assert_eq!(out.get_pixel(0, 0).0, [114; 3]);
        assert_eq!(out.get_pixel(0, 1).0, [10, 20, 30]);
        assert_eq!(out.get_pixel(3, 3).0, [114; 3]);
        let t = to_chw_tensor(&out, ChannelOrder::Bgr);
        assert_eq!(t[4], 30.0 / 255.0);
    }

    #[test]
    fn resizers_keep_constant_images_constant_and_average_blocks() {
        let img = RgbImage::from_pixel(7, 5, image::Rgb([200, 100, 0]));
        assert_eq!(resize_bilinear(&img, 3, 9).get_pixel(1, 4).0, [200, 100, 0]);
        assert_eq!(resize_area(&img, 3, 2).get_pixel(2, 1).0, [200, 100, 0]);
        // 2x1 area: average of 0 and 255 rounds to 128.
        let mut img = RgbImage::new(2, 1);
        img.put_pixel(1, 0, image::Rgb([255, 255, 255]));
        assert_eq!(resize_area(&img, 1, 1).get_pixel(0, 0).0, [128; 3]);
        // Bilinear 2 -> 4: cv2 gives 0, 64, 191, 255.
        let out = resize_bilinear(&img, 4, 1);
        let row: Vec<u8> = (0..4).map(|x| out.get_pixel(x, 0).0[0]).collect();
        assert_eq!(row, vec![0, 64, 191, 255]);
    }
}
