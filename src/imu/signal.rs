//! Resampling and smoothing of one channel, with the semantics of the reference
//! implementations the paper's preprocessing used: NumPy's linear interpolation, SciPy's
//! `resample_poly` and `savgol_filter(mode='interp')`, and pandas' `Series.ewm(...).mean()`.

use serde::Serialize;
use thiserror::Error;

#[derive(Debug, Clone, PartialEq, Error)]
pub enum SignalError {
    #[error("Savitzky-Golay window {window} must be odd and larger than the order {order}")]
    SavgolShape { window: usize, order: usize },
    #[error("Savitzky-Golay window {window} is longer than the series ({len} samples)")]
    SavgolTooLong { window: usize, len: usize },
    #[error("EWM alpha must be in (0, 1], got {0}")]
    EwmAlpha(f64),
    #[error("resampling {from} Hz to {to} Hz: rates must be positive")]
    Rate { from: f64, to: f64 },
    #[error(
        "poly resampling needs {to} Hz to be a ratio of small integers to {from} Hz (up, down <= 1000)"
    )]
    PolyRatio { from: f64, to: f64 },
    #[error(
        "int16-stamp resampling needs a whole number of milliseconds per output sample and per \
         input sample (pandas' \"50ms\"/\"5ms\" frequencies), not {to} Hz from {from} Hz"
    )]
    StampGrid { from: f64, to: f64 },
}

/// Linear interpolation of a series sampled at `from_hz` onto the grid `k / to_hz` seconds,
/// k = 0, 1, … while the grid time lies within the recording (no extrapolation).
///
/// This is what the paper authors' code does (a 50 ms grid for 20 Hz). For an integer ratio
/// it takes every k-th sample, without an anti-aliasing filter.
pub fn resample_linear(x: &[f64], from_hz: f64, to_hz: f64) -> Result<Vec<f64>, SignalError> {
    resample_linear_by(x.len(), |i| x[i], from_hz, to_hz)
}

/// [`resample_linear`] of the series `x(0), …, x(n − 1)`, reading only the samples the new grid
/// needs (for 200 → 20 Hz every 10th), so that a caller can convert raw samples on the fly.
/// A grid point that falls on a sample takes it unchanged (what the interpolation formula
/// gives, bit for bit, for finite samples other than −0.0, without reading the next one).
pub fn resample_linear_by(
    n: usize,
    x: impl Fn(usize) -> f64,
    from_hz: f64,
    to_hz: f64,
) -> Result<Vec<f64>, SignalError> {
    let valid = |r: f64| r > 0.0 && r.is_finite();
    if !valid(from_hz) || !valid(to_hz) {
        return Err(SignalError::Rate {
            from: from_hz,
            to: to_hz,
        });
    }
    let Some(last) = n.checked_sub(1) else {
        return Ok(Vec::new());
    };
    let n_out = linear_output_len(n, from_hz, to_hz);
    let mut out = Vec::with_capacity(n_out);
    for k in 0..n_out {
        // (k * from) / to keeps integer ratios exact (k * 10.0 for 200 → 20 Hz).
        let p = (k as f64 * from_hz) / to_hz;
        // p ≥ 0, so the cast is ⌊p⌋ (without a call to floor on baseline x86-64).
        let j = (p as usize).min(last);
        let frac = p - j as f64;
        if j == last || frac == 0.0 {
            out.push(x(j));
        } else {
            let xj = x(j);
            out.push((x(j + 1) - xj) * frac + xj);
        }
    }
    Ok(out)
}

/// Linear resampling as the authors' code ran it, overflow included (issue 26).
///
/// Their cleaning step gives each sample a millisecond stamp from a `date_range` at the source
/// period and casts it to `int16`, which numpy does without an overflow check: past 32.767 s
/// the stamps wrap modulo 2¹⁶. Reading the CSV back, pandas sorts the samples by stamp
/// (stably), upsamples to 1 ms by linear interpolation (dropping repeated stamps, first kept,
/// when there are any) and takes the 50 ms grid. A 100 s SisFall trial thus becomes 65.5 s of
/// interleaved pieces of itself (128 windows of 40 rows instead of 197). Trials under
/// 32.768 s come out exactly as [`resample_linear`] makes them.
///
/// Built once per trial length (the stamps are the same for every channel), applied per
/// channel with [`Int16StampResampler::apply`].
#[derive(Debug, Clone, PartialEq)]
pub struct Int16StampResampler {
    points: Vec<StampGridPoint>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum StampGridPoint {
    /// The grid time is a sample's stamp: that sample.
    Sample(usize),
    /// Between samples `a` and `b` (stamps `t_a < t < t_b`), as `np.interp` computes it on the
    /// 1 ms grid: `(y_b − y_a) / (t_b − t_a) · (t − t_a) + y_a`.
    Between {
        a: usize,
        b: usize,
        span_ms: f64,
        offset_ms: f64,
    },
}

impl Int16StampResampler {
    /// The source period and the output grid in whole milliseconds, or why the rates do not
    /// give them (pandas' `"5ms"` / `"50ms"` frequencies are whole milliseconds).
    pub fn periods_ms(from_hz: f64, to_hz: f64) -> Result<(i64, i64), SignalError> {
        let valid = |r: f64| r > 0.0 && r.is_finite();
        if !valid(from_hz) || !valid(to_hz) {
            return Err(SignalError::Rate {
                from: from_hz,
                to: to_hz,
            });
        }
        let whole_ms = |hz: f64| {
            let ms = 1000.0 / hz;
            (ms.fract() == 0.0 && ms >= 1.0).then_some(ms as i64)
        };
        match (whole_ms(from_hz), whole_ms(to_hz)) {
            (Some(period), Some(grid)) => Ok((period, grid)),
            _ => Err(SignalError::StampGrid {
                from: from_hz,
                to: to_hz,
            }),
        }
    }

    pub fn new(n: usize, from_hz: f64, to_hz: f64) -> Result<Self, SignalError> {
        let (period_ms, grid_ms) = Self::periods_ms(from_hz, to_hz)?;
        // pandas: (stamp − first) in ns, `.total_seconds()` (ns / 1e9) · 1000, then the cast,
        // which truncates toward zero and keeps the low 16 bits.
        let stamp = |i: usize| -> i64 {
            let ns = i as i64 * period_ms * 1_000_000;
            let ms = (ns as f64 / 1e9) * 1000.0;
            i64::from(ms as i64 as i16)
        };
        // Sorted by stamp, stably (pandas' mergesort), one sample per stamp (the first).
        let mut samples: Vec<(i64, usize)> = (0..n).map(|i| (stamp(i), i)).collect();
        samples.sort_by_key(|&(t, _)| t);
        samples.dedup_by_key(|&mut (t, _)| t);
        let mut points = Vec::new();
        if let (Some(&(t_min, _)), Some(&(t_max, _))) = (samples.first(), samples.last()) {
            // The 50 ms labels are multiples of 50 ms since midnight; one before the first
            // stamp is NaN in pandas and dropped with its row.
            let mut t = t_min.div_euclid(grid_ms) * grid_ms;
            if t < t_min {
                t += grid_ms;
            }
            let mut j = 0;
            while t <= t_max {
                while j + 1 < samples.len() && samples[j + 1].0 <= t {
                    j += 1;
                }
                let (t_a, a) = samples[j];
                points.push(if t_a == t {
                    StampGridPoint::Sample(a)
                } else {
                    // t_a < t ≤ t_max, so a later sample exists.
                    let (t_b, b) = samples[j + 1];
                    StampGridPoint::Between {
                        a,
                        b,
                        span_ms: (t_b - t_a) as f64,
                        offset_ms: (t - t_a) as f64,
                    }
                });
                t += grid_ms;
            }
        }
        Ok(Self { points })
    }

    /// The resampled series of the channel `x(0), …, x(n − 1)`.
    pub fn apply(&self, x: impl Fn(usize) -> f64) -> Vec<f64> {
        self.points
            .iter()
            .map(|p| match *p {
                StampGridPoint::Sample(i) => x(i),
                StampGridPoint::Between {
                    a,
                    b,
                    span_ms,
                    offset_ms,
                } => {
                    let (ya, yb) = (x(a), x(b));
                    (yb - ya) / span_ms * offset_ms + ya
                }
            })
            .collect()
    }
}

/// The samples [`resample_linear_by`] reads, as a predicate asked about rows in increasing
/// order: row `r` is read when some grid point `p = k · from / to` has `⌊p⌋ = r`, or
/// `⌊p⌋ = r − 1` with a fractional part.
#[derive(Debug, Clone)]
pub struct LinearGridReads {
    from_hz: f64,
    to_hz: f64,
    /// The current grid point and the first and last rows it reads.
    k: usize,
    first: usize,
    last: usize,
}

impl LinearGridReads {
    pub fn new(from_hz: f64, to_hz: f64) -> Self {
        let mut g = Self {
            from_hz,
            to_hz,
            k: 0,
            first: 0,
            last: 0,
        };
        g.locate();
        g
    }

    fn locate(&mut self) {
        let valid = |r: f64| r > 0.0 && r.is_finite();
        if !valid(self.from_hz) || !valid(self.to_hz) {
            // resample_linear_by refuses such rates; read everything.
            (self.first, self.last) = (0, usize::MAX);
            return;
        }
        let p = (self.k as f64 * self.from_hz) / self.to_hz;
        // p ≥ 0, so the cast is ⌊p⌋ (as in resample_linear_by).
        let j = p as usize;
        self.first = j;
        self.last = j.saturating_add(usize::from(p - j as f64 != 0.0));
    }

    /// Whether `row` is read (rows must be asked in non-decreasing order).
    #[inline]
    pub fn reads(&mut self, row: usize) -> bool {
        // The rows read by successive grid points never decrease.
        while self.last < row {
            self.k += 1;
            self.locate();
        }
        self.first <= row
    }
}

/// Number of grid points `k / to_hz` within a recording of `n` samples at `from_hz`.
pub fn linear_output_len(n: usize, from_hz: f64, to_hz: f64) -> usize {
    if n == 0 {
        return 0;
    }
    let last = (n - 1) as f64;
    let mut k = ((last * to_hz) / from_hz).floor() as usize;
    // Guard the float division at both sides of the boundary.
    while (((k + 1) as f64 * from_hz) / to_hz) <= last {
        k += 1;
    }
    while k > 0 && ((k as f64 * from_hz) / to_hz) > last {
        k -= 1;
    }
    k + 1
}

/// The reduced integer ratio up/down with `to_hz = from_hz · up / down`.
pub fn poly_ratio(from_hz: f64, to_hz: f64) -> Result<(usize, usize), SignalError> {
    let err = SignalError::PolyRatio {
        from: from_hz,
        to: to_hz,
    };
    if !(from_hz > 0.0 && to_hz > 0.0) {
        return Err(err);
    }
    for down in 1..=1000usize {
        let up = to_hz * down as f64 / from_hz;
        let r = up.round();
        if r >= 1.0 && (up - r).abs() < 1e-9 && r <= 1000.0 {
            let up = r as usize;
            let g = gcd(up, down);
            return Ok((up / g, down / g));
        }
    }
    Err(err)
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// Modified Bessel function of the first kind, order 0 (power series; exact to rounding for
/// the Kaiser β used here).
fn bessel_i0(x: f64) -> f64 {
    let q = x * x / 4.0;
    let mut term = 1.0;
    let mut sum = 1.0;
    let mut k = 1.0;
    while term > sum * 1e-17 {
        term *= q / (k * k);
        sum += term;
        k += 1.0;
    }
    sum
}

/// `scipy.signal.firwin(numtaps, cutoff, window=('kaiser', beta))`: a low-pass FIR filter,
/// cutoff relative to Nyquist, scaled to unit gain at DC.
pub fn firwin_kaiser(numtaps: usize, cutoff: f64, beta: f64) -> Vec<f64> {
    let alpha = 0.5 * (numtaps as f64 - 1.0);
    let i0_beta = bessel_i0(beta);
    let mut h: Vec<f64> = (0..numtaps)
        .map(|n| {
            let m = n as f64 - alpha;
            let arg = cutoff * m;
            let sinc = if arg == 0.0 {
                1.0
            } else {
                let a = std::f64::consts::PI * arg;
                a.sin() / a
            };
            let r = if alpha == 0.0 { 0.0 } else { m / alpha };
            let win = bessel_i0(beta * (1.0 - r * r).max(0.0).sqrt()) / i0_beta;
            cutoff * sinc * win
        })
        .collect();
    let s: f64 = h.iter().sum();
    for v in &mut h {
        *v /= s;
    }
    h
}

/// `scipy.signal.resample_poly(x, up, down)` with its defaults (Kaiser window β = 5, filter
/// half-length 10·max(up, down), `padtype='constant'`): upsample, low-pass, downsample.
pub fn resample_poly(x: &[f64], up: usize, down: usize) -> Vec<f64> {
    let g = gcd(up, down).max(1);
    let (up, down) = (up / g, down / g);
    if up == 1 && down == 1 {
        return x.to_vec();
    }
    let n_in = x.len();
    let n_out = (n_in * up).div_ceil(down);
    let max_rate = up.max(down);
    let half_len = 10 * max_rate;
    let mut h = firwin_kaiser(2 * half_len + 1, 1.0 / max_rate as f64, 5.0);
    for v in &mut h {
        *v *= up as f64;
    }
    let n_pre_pad = down - half_len % down;
    let n_pre_remove = (half_len + n_pre_pad) / down;
    let mut n_post_pad = 0;
    while upfirdn_len(h.len() + n_pre_pad + n_post_pad, n_in, up, down) < n_out + n_pre_remove {
        n_post_pad += 1;
    }
    let mut hp = vec![0.0; n_pre_pad];
    hp.extend_from_slice(&h);
    hp.resize(hp.len() + n_post_pad, 0.0);
    // y[k] = Σ_j hp[j] · xup[k·down − j], xup[m·up] = x[m], zero elsewhere.
    (n_pre_remove..n_pre_remove + n_out)
        .map(|k| {
            let pos = k * down;
            let mut acc = 0.0;
            let mut j = pos % up;
            while j < hp.len() && j <= pos {
                let m = (pos - j) / up;
                if m < n_in {
                    acc += hp[j] * x[m];
                }
                j += up;
            }
            acc
        })
        .collect()
}

fn upfirdn_len(len_h: usize, n_in: usize, up: usize, down: usize) -> usize {
    let n = n_in + (len_h + (up - len_h % up) % up) / up - 1;
    (n * up).div_ceil(down)
}

/// Parameters of pandas' exponentially weighted mean.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Ewm {
    /// Smoothing factor α; pandas' `span` s gives α = 2 / (s + 1).
    pub alpha: f64,
    /// pandas `adjust`: true divides by the decaying sum of weights, false is the recursive
    /// y_t = (1 − α)·y_{t−1} + α·x_t.
    pub adjust: bool,
}

impl Ewm {
    pub fn from_span(span: f64, adjust: bool) -> Result<Self, SignalError> {
        Self::from_alpha(2.0 / (span + 1.0), adjust)
    }
    pub fn from_alpha(alpha: f64, adjust: bool) -> Result<Self, SignalError> {
        if !(alpha > 0.0 && alpha <= 1.0) {
            return Err(SignalError::EwmAlpha(alpha));
        }
        Ok(Self { alpha, adjust })
    }
}

/// `pandas.Series.ewm(alpha=…, adjust=…).mean()` for a series without missing values, with
/// pandas' own update order (so results agree to the last bits, not just to 1e-12).
pub fn ewm_mean(x: &[f64], p: Ewm) -> Vec<f64> {
    let [y] = ewm_mean_many([x], p);
    y
}

/// [`ewm_mean`] of several series of one length at once, their recurrences interleaved so that
/// the divisions of one series overlap those of the others (each series' arithmetic is that of
/// `ewm_mean`, so the results are the same bit for bit).
pub fn ewm_mean_many<const N: usize>(xs: [&[f64]; N], p: Ewm) -> [Vec<f64>; N] {
    let n = xs.iter().map(|x| x.len()).min().unwrap_or(0);
    assert!(
        xs.iter().all(|x| x.len() == n),
        "ewm_mean_many: series of different lengths"
    );
    let mut out: [Vec<f64>; N] = std::array::from_fn(|_| Vec::with_capacity(n));
    if n == 0 {
        return out;
    }
    // pandas derives α from com = 1/α − 1 and back; do the same round trip.
    let com = 1.0 / p.alpha - 1.0;
    let alpha = 1.0 / (1.0 + com);
    let old_wt_factor = 1.0 - alpha;
    let new_wt = if p.adjust { 1.0 } else { alpha };
    let mut weighted: [f64; N] = std::array::from_fn(|c| xs[c][0]);
    let mut old_wt = 1.0;
    for (o, &w) in out.iter_mut().zip(&weighted) {
        o.push(w);
    }
    // Row i of every series per step: indexing states the interleaving plainly.
    #[allow(clippy::needless_range_loop)]
    for i in 1..n {
        old_wt *= old_wt_factor;
        for c in 0..N {
            let cur = xs[c][i];
            if weighted[c] != cur {
                weighted[c] = (old_wt * weighted[c] + new_wt * cur) / (old_wt + new_wt);
            }
            out[c].push(weighted[c]);
        }
        if p.adjust {
            old_wt += new_wt;
        } else {
            old_wt = 1.0;
        }
    }
    out
}

/// The least-squares "hat" matrix of a polynomial fit of `order` to `window` equally spaced
/// points: row s holds the weights that give the fitted value at point s.
fn savgol_hat(window: usize, order: usize) -> Vec<Vec<f64>> {
    let h = (window / 2) as f64;
    let scale = if h > 0.0 { h } else { 1.0 };
    let u: Vec<f64> = (0..window).map(|i| (i as f64 - h) / scale).collect();
    // Orthonormal basis of the polynomials of degree ≤ order on the points (Gram–Schmidt,
    // twice, on scaled abscissae: well conditioned for the window sizes used).
    let mut q: Vec<Vec<f64>> = Vec::with_capacity(order + 1);
    for d in 0..=order {
        let mut v: Vec<f64> = u.iter().map(|&t| t.powi(d as i32)).collect();
        for _ in 0..2 {
            for b in &q {
                let dot: f64 = v.iter().zip(b).map(|(a, b)| a * b).sum();
                for (vi, bi) in v.iter_mut().zip(b) {
                    *vi -= dot * bi;
                }
            }
        }
        let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        for vi in &mut v {
            *vi /= norm;
        }
        q.push(v);
    }
    (0..window)
        .map(|s| {
            (0..window)
                .map(|i| q.iter().map(|b| b[s] * b[i]).sum())
                .collect()
        })
        .collect()
}

/// `scipy.signal.savgol_filter(x, window, order)` with SciPy's default `mode='interp'`: the
/// interior is the centred least-squares polynomial; the first and last window/2 samples take
/// the values of the polynomial fitted to the first and last `window` samples.
pub fn savgol_filter(x: &[f64], window: usize, order: usize) -> Result<Vec<f64>, SignalError> {
    if window.is_multiple_of(2) || order >= window {
        return Err(SignalError::SavgolShape { window, order });
    }
    let n = x.len();
    if window > n {
        return Err(SignalError::SavgolTooLong { window, len: n });
    }
    let hat = savgol_hat(window, order);
    let half = window / 2;
    let dot = |row: &[f64], start: usize| -> f64 {
        row.iter()
            .zip(&x[start..start + window])
            .map(|(a, b)| a * b)
            .sum()
    };
    let mut y = vec![0.0; n];
    for (i, yi) in y.iter_mut().enumerate().take(n - half).skip(half) {
        *yi = dot(&hat[half], i - half);
    }
    for s in 0..half {
        y[s] = dot(&hat[s], 0);
        y[n - half + s] = dot(&hat[window - half + s], n - window);
    }
    Ok(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture() -> serde_json::Value {
        let p = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../shared/fixtures/filters.json"
        );
        serde_json::from_str(&std::fs::read_to_string(p).expect("../shared/fixtures/filters.json"))
            .unwrap()
    }

    fn vec_of(v: &serde_json::Value) -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    }

    fn assert_close(actual: &[f64], expected: &[f64], tol: f64, what: &str) {
        assert_eq!(actual.len(), expected.len(), "{what}: length");
        for (i, (a, e)) in actual.iter().zip(expected).enumerate() {
            assert!((a - e).abs() <= tol, "{what}[{i}]: {a} vs {e}");
        }
    }

    /// Interleaving the recurrences changes nothing: each series equals its own ewm_mean
    /// (computed here by the scalar recurrence, written out again).
    #[test]
    fn ewm_many_equals_one_at_a_time() {
        let a: Vec<f64> = (0..200)
            .map(|i| ((i * 37) % 23) as f64 * 0.25 - 2.0)
            .collect();
        let b: Vec<f64> = (0..200)
            .map(|i| if i % 7 == 0 { 1.0 } else { (i as f64).sin() })
            .collect();
        for (alpha, adjust) in [
            (1.0 / 3.0, false),
            (1.0 / 3.0, true),
            (0.05, true),
            (1.0, false),
        ] {
            let e = Ewm { alpha, adjust };
            let [ya, yb] = ewm_mean_many([&a, &b], e);
            for (x, y) in [(&a, ya), (&b, yb)] {
                let com = 1.0 / alpha - 1.0;
                let al = 1.0 / (1.0 + com);
                let new_wt = if adjust { 1.0 } else { al };
                let (mut w, mut old_wt) = (x[0], 1.0);
                let mut want = vec![w];
                for &cur in &x[1..] {
                    old_wt *= 1.0 - al;
                    if w != cur {
                        w = (old_wt * w + new_wt * cur) / (old_wt + new_wt);
                    }
                    old_wt = if adjust { old_wt + new_wt } else { 1.0 };
                    want.push(w);
                }
                assert_eq!(y, want, "alpha {alpha} adjust {adjust}");
            }
        }
    }

    #[test]
    fn filters_match_scipy_and_pandas_fixtures() {
        let fx = fixture();
        let span5_false = Ewm::from_span(5.0, false).unwrap();
        let span5_true = Ewm::from_span(5.0, true).unwrap();
        for case in ["toy", "sisfall_SA01_F01_R01_adxl_x_first400"] {
            let c = &fx[case];
            let x = vec_of(&c["input"]);
            let sg = savgol_filter(&x, 5, 2).unwrap();
            assert_close(&sg, &vec_of(&c["savgol_w5_p2_interp"]), 1e-9, case);
            let e0 = ewm_mean(&x, span5_false);
            assert_close(&e0, &vec_of(&c["ewm_span5_adjust_false"]), 1e-9, case);
            let e1 = ewm_mean(&x, span5_true);
            assert_close(&e1, &vec_of(&c["ewm_span5_adjust_true"]), 1e-9, case);
            let both = savgol_filter(&e0, 5, 2).unwrap();
            assert_close(&both, &vec_of(&c["ewm_then_savgol"]), 1e-9, case);
        }
        let c = &fx["sisfall_SA01_F01_R01_adxl_x_first400"];
        let x = vec_of(&c["input"]);
        for (down, key) in [
            (4, "resample_poly_up1_down4"),
            (10, "resample_poly_up1_down10"),
        ] {
            let y = resample_poly(&x, 1, down);
            assert_close(&y, &vec_of(&c[key]), 1e-9, key);
        }
    }

    #[test]
    fn linear_resampling_of_integer_ratio_takes_every_kth_sample() {
        let x: Vec<f64> = (0..25).map(|i| (i * i) as f64).collect();
        let y = resample_linear(&x, 200.0, 20.0).unwrap();
        assert_eq!(y, vec![0.0, 100.0, 400.0]);
        // 200 → 80 Hz: positions 0, 2.5, 5, … interpolate between neighbours.
        let y = resample_linear(&x, 200.0, 80.0).unwrap();
        assert_eq!(y.len(), 10); // 0, 2.5, …, 22.5 ≤ 24
        assert!((y[1] - (4.0 + 9.0) / 2.0).abs() < 1e-12);
        assert_eq!(linear_output_len(3000, 200.0, 20.0), 300);
        assert_eq!(linear_output_len(3001, 200.0, 20.0), 301);
        assert_eq!(linear_output_len(1, 200.0, 20.0), 1);
    }

    #[test]
    fn poly_keeps_a_constant_in_the_interior_and_has_ceil_length() {
        // The filter spans 10 output samples each side; beyond that a constant stays constant.
        let x = vec![1.0; 1000];
        let y = resample_poly(&x, 1, 10);
        assert_eq!(y.len(), 100);
        for v in &y[11..89] {
            assert!((v - 1.0).abs() < 1e-3, "{v}");
        }
        assert!(
            (y[0] - 1.0).abs() > 1e-3,
            "the zero padding shows at the edge"
        );
        assert_eq!(resample_poly(&x[..201], 3, 20).len(), 31);
        assert_eq!(poly_ratio(200.0, 20.0).unwrap(), (1, 10));
        assert_eq!(poly_ratio(200.0, 30.0).unwrap(), (3, 20));
        assert!(poly_ratio(200.0, std::f64::consts::PI).is_err());
    }

    #[test]
    fn savgol_reproduces_polynomials_and_rejects_bad_shapes() {
        let x: Vec<f64> = (0..12)
            .map(|i| 0.5 * (i * i) as f64 - i as f64 + 3.0)
            .collect();
        let y = savgol_filter(&x, 7, 2).unwrap();
        assert_close(&y, &x, 1e-10, "quadratic");
        assert!(savgol_filter(&x, 4, 2).is_err());
        assert!(savgol_filter(&x, 5, 5).is_err());
        assert!(savgol_filter(&x[..3], 5, 2).is_err());
        assert!(Ewm::from_alpha(0.0, true).is_err());
    }
}
