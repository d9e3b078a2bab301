//! Grey-level thresholding: the histogram, Otsu's threshold, and the object polarity.

/// Which side of the threshold is the object.
///
/// A threshold `t` splits the grey levels into a low class `0..=t` and a high class
/// `t+1..=255` (the same split as Otsu's method and OpenCV's `THRESH_BINARY`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Polarity {
    /// The object is brighter than the background: foreground is `value > t`. This is the
    /// default, and what camera-ingest's renderer produces with its default options.
    #[default]
    BrightObject,
    /// The object is darker than the background: foreground is `value <= t`.
    DarkObject,
}

/// How the threshold is chosen for each frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ThresholdMode {
    /// Otsu's method on the frame's histogram (maximum between-class variance).
    #[default]
    Otsu,
    /// A fixed grey level `t` (low class `0..=t`, high class `t+1..=255`).
    Fixed(u8),
}

/// Counts the grey levels of a strided 8-bit frame. The caller has validated the layout.
pub(crate) fn histogram(frame: &[u8], width: usize, height: usize, stride: usize) -> [u32; 256] {
    // Four interleaved sub-histograms break the store-to-load dependency on runs of equal
    // values (flat backgrounds), which otherwise serialise the increments.
    let mut sub = [[0u32; 256]; 4];
    for row in frame.chunks(stride).take(height) {
        let row = row.get(..width).unwrap_or(row);
        let mut quads = row.chunks_exact(4);
        for q in &mut quads {
            if let [a, b, c, d] = *q {
                sub[0][a as usize] += 1;
                sub[1][b as usize] += 1;
                sub[2][c as usize] += 1;
                sub[3][d as usize] += 1;
            }
        }
        for &p in quads.remainder() {
            sub[0][p as usize] += 1;
        }
    }
    let mut hist = [0u32; 256];
    for (level, h) in hist.iter_mut().enumerate() {
        *h = sub[0][level] + sub[1][level] + sub[2][level] + sub[3][level];
    }
    hist
}

/// Otsu's threshold of a histogram: the level `t` maximising the between-class variance of
/// the classes `0..=t` and `t+1..=255` (the first such level on ties).
///
/// Returns `None` when the histogram holds fewer than two distinct levels: then no threshold
/// separates anything and the frame has no object.
pub fn otsu_threshold(hist: &[u32; 256]) -> Option<u8> {
    let total: u64 = hist.iter().map(|&h| u64::from(h)).sum();
    let sum_all: u64 = hist
        .iter()
        .enumerate()
        .map(|(level, &h)| level as u64 * u64::from(h))
        .sum();
    let lowest = hist.iter().position(|&h| h > 0)?;
    let highest = hist.iter().rposition(|&h| h > 0)?;
    if lowest == highest {
        return None;
    }
    // Between-class variance times total^2, in exact integers:
    // (total * sum_low - sum_all * count_low)^2 / (count_low * count_high).
    let mut best_level = lowest;
    let mut best = -1.0f64;
    let mut count_low = 0u64;
    let mut sum_low = 0u64;
    for (level, &h) in hist.iter().enumerate().take(highest) {
        count_low += u64::from(h);
        sum_low += level as u64 * u64::from(h);
        if count_low == 0 {
            continue;
        }
        let count_high = total - count_low;
        let diff = total as f64 * sum_low as f64 - sum_all as f64 * count_low as f64;
        let score = diff * diff / (count_low as f64 * count_high as f64);
        if score > best {
            best = score;
            best_level = level;
        }
    }
    u8::try_from(best_level).ok()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn two_levels_split_between_them() {
        let mut hist = [0u32; 256];
        hist[40] = 700;
        hist[200] = 300;
        // Every t in 40..200 separates the classes equally well; the first wins.
        assert_eq!(otsu_threshold(&hist), Some(40));
    }

    #[test]
    fn single_level_has_no_threshold() {
        let mut hist = [0u32; 256];
        hist[17] = 10;
        assert_eq!(otsu_threshold(&hist), None);
        assert_eq!(otsu_threshold(&[0; 256]), None);
    }

    #[test]
    fn otsu_maximises_between_class_variance_brute_force() {
        // A three-mode histogram: compare against a direct float evaluation of every t.
        let mut hist = [0u32; 256];
        for (level, h) in hist.iter_mut().enumerate() {
            let l = level as f64;
            let g = |m: f64, s: f64, a: f64| a * (-(l - m) * (l - m) / (2.0 * s * s)).exp();
            *h = (g(30.0, 8.0, 900.0) + g(120.0, 15.0, 300.0) + g(210.0, 6.0, 500.0)) as u32;
        }
        let t = otsu_threshold(&hist).expect("a threshold");
        let var_between = |t: usize| {
            let (mut w0, mut s0, mut w1, mut s1) = (0.0, 0.0, 0.0, 0.0);
            for (level, &h) in hist.iter().enumerate() {
                if level <= t {
                    w0 += h as f64;
                    s0 += (level as f64) * h as f64;
                } else {
                    w1 += h as f64;
                    s1 += (level as f64) * h as f64;
                }
            }
            if w0 == 0.0 || w1 == 0.0 {
                return 0.0;
            }
            w0 * w1 * (s0 / w0 - s1 / w1).powi(2)
        };
        let best = (0..255).map(var_between).fold(0.0, f64::max);
        assert!((var_between(t as usize) - best).abs() <= 1e-9 * best);
    }

    #[test]
    fn histogram_respects_stride() {
        // 3x2 frame with stride 5: padding bytes (99) must not be counted.
        let frame = [1, 2, 3, 99, 99, 4, 5, 6, 99, 99];
        let hist = histogram(&frame, 3, 2, 5);
        assert_eq!(hist[99], 0);
        assert_eq!(hist.iter().sum::<u32>(), 6);
        assert_eq!(hist[6], 1);
    }
}
