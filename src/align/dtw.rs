//! Dynamic time warping with dtaidistance's definitions (`dtw.distance`,
//! `dtw.warping_paths` + `best_path`), in O(n·w) memory.
//!
//! Cost of a cell: squared difference; accumulated cost D(i, j) = d(i, j) + min(D(i−1, j−1),
//! D(i−1, j), D(i, j−1)); the distance is √D(n, m). dtaidistance's Sakoe–Chiba `window` w lets
//! row i use columns j ∈ [i − max(0, n−m) − w + 1, i + max(0, m−n) + w), so the band is widened
//! by the length difference; `None` means the full matrix. The path is traced back from (n, m)
//! choosing, like `best_path`, the smallest of diagonal, up, left, preferring them in that order
//! on ties. Instead of the (n+1)×(m+1) matrix that dtaidistance keeps, only two rows of costs
//! and one byte per band cell (which predecessor won) are stored.

/// Result of [`warping_path`].
#[derive(Debug, Clone, PartialEq)]
pub struct DtwResult {
    pub distance: f64,
    /// (index in `a`, index in `b`), from (0, 0) to (n−1, m−1).
    pub path: Vec<(usize, usize)>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DtwError {
    #[error("DTW needs two non-empty series (got lengths {0} and {1})")]
    Empty(usize, usize),
    #[error("the DTW window must be at least 1")]
    ZeroWindow,
    #[error(
        "DTW of {n}×{m} samples with window {window} needs {cells} band cells, more than the \
         limit of {limit} (--dtw-max-cells); use a smaller --dtw-window, a larger \
         --dtw-max-cells, or --align nearest|interp"
    )]
    TooLarge {
        n: usize,
        m: usize,
        window: usize,
        cells: u64,
        limit: u64,
    },
}

fn band(i: usize, n: usize, m: usize, w: usize) -> (usize, usize) {
    let lo = (i + 1).saturating_sub(n.saturating_sub(m) + w);
    let hi = (i + m.saturating_sub(n) + w).min(m);
    (lo, hi)
}

/// Two rows of accumulated costs, D(i−1, ·) and D(i, ·), indexed by j + 1. Cells outside a
/// row's band stay infinite: each buffer remembers which range it last wrote and resets only
/// that, so a banded run costs O(n·w) time, not O(n·m).
struct Rows {
    bufs: [Vec<f64>; 2],
    written: [(usize, usize); 2],
    cur: usize,
}

impl Rows {
    fn new(m: usize) -> Self {
        let mut first = vec![f64::INFINITY; m + 1];
        first[0] = 0.0; // D(0, 0): the empty prefix.
        Self {
            bufs: [first, vec![f64::INFINITY; m + 1]],
            written: [(0, 1), (0, 0)],
            cur: 0,
        }
    }

    /// Makes the current row the previous one and returns (previous, fresh current) for a row
    /// whose band is columns lo..hi.
    fn start(&mut self, lo: usize, hi: usize) -> (&[f64], &mut [f64]) {
        self.cur = 1 - self.cur;
        let (w0, w1) = self.written[self.cur];
        let [b0, b1] = &mut self.bufs;
        let (prev, cur) = if self.cur == 0 {
            (&*b1, b0)
        } else {
            (&*b0, b1)
        };
        for v in &mut cur[w0..w1] {
            *v = f64::INFINITY;
        }
        self.written[self.cur] = (lo + 1, hi + 1);
        (prev, cur)
    }

    fn last(&self) -> &[f64] {
        &self.bufs[self.cur]
    }
}

/// Number of band cells (the path memory in bytes).
pub fn band_cells(n: usize, m: usize, window: Option<usize>) -> u64 {
    let w = window.unwrap_or(n.max(m)).max(1);
    (0..n)
        .map(|i| {
            let (lo, hi) = band(i, n, m, w);
            (hi.saturating_sub(lo)) as u64
        })
        .sum()
}

/// `dtaidistance.dtw.distance(a, b, window=window)`, in O(m) memory.
pub fn distance(a: &[f64], b: &[f64], window: Option<usize>) -> Result<f64, DtwError> {
    let (n, m) = (a.len(), b.len());
    if n == 0 || m == 0 {
        return Err(DtwError::Empty(n, m));
    }
    let w = window.unwrap_or(n.max(m));
    if w == 0 {
        return Err(DtwError::ZeroWindow);
    }
    let mut rows = Rows::new(m);
    for (i, &ai) in a.iter().enumerate() {
        let (lo, hi) = band(i, n, m, w);
        let (prev, cur) = rows.start(lo, hi);
        for j in lo..hi {
            let d = (ai - b[j]) * (ai - b[j]);
            let best = prev[j].min(prev[j + 1]).min(cur[j]);
            cur[j + 1] = d + best;
        }
    }
    Ok(rows.last()[m].sqrt())
}

/// `dtaidistance.dtw.warping_path(a, b, include_distance=True, window=window)`.
///
/// `max_cells` caps the band size (one byte each) so that a huge input fails cleanly.
pub fn warping_path(
    a: &[f64],
    b: &[f64],
    window: Option<usize>,
    max_cells: u64,
) -> Result<DtwResult, DtwError> {
    let (n, m) = (a.len(), b.len());
    if n == 0 || m == 0 {
        return Err(DtwError::Empty(n, m));
    }
    let w = window.unwrap_or(n.max(m));
    if w == 0 {
        return Err(DtwError::ZeroWindow);
    }
    let cells = band_cells(n, m, Some(w));
    if cells > max_cells {
        return Err(DtwError::TooLarge {
            n,
            m,
            window: w,
            cells,
            limit: max_cells,
        });
    }
    // Direction codes: 0 diagonal, 1 up (i−1, j), 2 left (i, j−1).
    let mut dirs: Vec<u8> = Vec::with_capacity(cells as usize);
    let mut row_start: Vec<(usize, usize)> = Vec::with_capacity(n); // (offset in dirs, lo)
    let mut rows = Rows::new(m);
    for (i, &ai) in a.iter().enumerate() {
        let (lo, hi) = band(i, n, m, w);
        let (prev, cur) = rows.start(lo, hi);
        row_start.push((dirs.len(), lo));
        for j in lo..hi {
            let d = (ai - b[j]) * (ai - b[j]);
            let (diag, up, left) = (prev[j], prev[j + 1], cur[j]);
            // best_path's argmin: first of (diag, up, left) holding the minimum.
            let (best, dir) = if diag <= up && diag <= left {
                (diag, 0u8)
            } else if up <= left {
                (up, 1)
            } else {
                (left, 2)
            };
            cur[j + 1] = d + best;
            dirs.push(dir);
        }
    }
    let distance = rows.last()[m].sqrt();
    // Trace back from (n−1, m−1) in 0-based sample indices.
    let mut path = Vec::with_capacity(n + m);
    let (mut i, mut j) = (n - 1, m - 1);
    loop {
        path.push((i, j));
        if i == 0 && j == 0 {
            break;
        }
        let (off, lo) = row_start[i];
        // (i, j) is always inside the band: the trace only moves to cells that were filled.
        let dir = if j >= lo { dirs[off + j - lo] } else { 1 };
        match (i, j, dir) {
            (0, _, _) => j -= 1,
            (_, 0, _) => i -= 1,
            (_, _, 0) => {
                i -= 1;
                j -= 1;
            }
            (_, _, 1) => i -= 1,
            _ => j -= 1,
        }
    }
    path.reverse();
    Ok(DtwResult { distance, path })
}

/// For each sample of the series indexed by `side` (0: `a`, 1: `b`), its counterpart on the
/// other side: among the path pairs that contain it, the one whose value is closest (the
/// paper: "each sample in the set with fewer entries is matched to its closest counterpart").
pub fn counterparts(res: &DtwResult, a: &[f64], b: &[f64], side: usize) -> Vec<usize> {
    let len = if side == 0 { a.len() } else { b.len() };
    let mut best: Vec<Option<(f64, usize)>> = vec![None; len];
    for &(i, j) in &res.path {
        let (k, other) = if side == 0 { (i, j) } else { (j, i) };
        let gap = (a[i] - b[j]).abs();
        match best[k] {
            Some((g, _)) if g <= gap => {}
            _ => best[k] = Some((gap, other)),
        }
    }
    best.into_iter().map(|x| x.map_or(0, |(_, o)| o)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_and_banded_agree_with_brute_force() {
        let a = [0.0, 1.0, 2.0, 1.0, 0.0, -1.0];
        let b = [0.0, 2.0, 1.0, -1.0];
        let full = warping_path(&a, &b, None, u64::MAX).unwrap();
        assert!((full.distance - distance(&a, &b, None).unwrap()).abs() < 1e-12);
        assert_eq!(full.path.first(), Some(&(0, 0)));
        assert_eq!(full.path.last(), Some(&(5, 3)));
        let cost: f64 = full
            .path
            .iter()
            .map(|&(i, j)| (a[i] - b[j]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!((cost - full.distance).abs() < 1e-12);
        let banded = warping_path(&a, &b, Some(1), u64::MAX).unwrap();
        assert!(banded.distance >= full.distance);
        assert!((banded.distance - distance(&a, &b, Some(1)).unwrap()).abs() < 1e-12);
        assert!(matches!(
            warping_path(&a, &b, None, 3),
            Err(DtwError::TooLarge { .. })
        ));
        assert_eq!(distance(&[], &b, None), Err(DtwError::Empty(0, 4)));
    }

    /// `../shared/fixtures/dtw.json`: dtaidistance 2.5 distances and warping paths, with and
    /// without a window.
    #[test]
    fn matches_dtaidistance_fixture() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/fixtures/dtw.json");
        let text = std::fs::read_to_string(path).expect("shared/fixtures/dtw.json beside the repo");
        let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
        let cases = doc["cases"].as_array().unwrap();
        assert_eq!(cases.len(), 5);
        for (k, c) in cases.iter().enumerate() {
            let series = |key: &str| -> Vec<f64> {
                c[key]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect()
            };
            let (a, b) = (series("a"), series("b"));
            let window = c["window"].as_u64().map(|w| w as usize);
            let expected = c["distance"].as_f64().unwrap();
            let path: Vec<(usize, usize)> = c["path"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| {
                    (
                        p[0].as_u64().unwrap() as usize,
                        p[1].as_u64().unwrap() as usize,
                    )
                })
                .collect();
            let d = distance(&a, &b, window).unwrap();
            assert!(
                (d - expected).abs() <= 1e-9 * expected,
                "case {k}: {d} vs {expected}"
            );
            let r = warping_path(&a, &b, window, u64::MAX).unwrap();
            assert!((r.distance - expected).abs() <= 1e-9 * expected, "case {k}");
            assert_eq!(r.path, path, "case {k}: path");
            if let Some(w) = window {
                // The band memory is O(n·w), not O(n·m).
                let cells = band_cells(a.len(), b.len(), Some(w));
                let bound = a.len() as u64 * (2 * w as u64 + a.len().abs_diff(b.len()) as u64);
                assert!(cells <= bound && cells < (a.len() * b.len()) as u64);
            }
        }
    }

    #[test]
    fn counterparts_pick_the_closest_partner() {
        let a = [0.0, 1.0, 2.0, 3.0];
        let b = [0.1, 2.9];
        let r = warping_path(&a, &b, None, u64::MAX).unwrap();
        assert_eq!(counterparts(&r, &a, &b, 1), [0, 3]);
    }
}
