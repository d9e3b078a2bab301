//! Grey-level thresholding: the histogram, Otsu's threshold, and the object polarity.

/// Which side of the threshold is the object.
///
/// A threshold `t` splits the grey levels into a low class `0..=t` and a high class
/// `t+1..=255` (the same split as Otsu's method and OpenCV's `THRESH_BINARY`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Polarity {
    /// The object is brighter than the background: foreground is `value > t`. This is the
    /// default, and what camera-ingest's renderer produces with its default options.
    #[default]
    BrightObject,
    /// The object is darker than the background: foreground is `value <= t`.
    DarkObject,
}

/// How the threshold is chosen for each frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThresholdMode {
    /// Otsu's method on the frame's histogram (maximum between-class variance).
    #[default]
    Otsu,
    /// A fixed grey level `t` (low class `0..=t`, high class `t+1..=255`).
    Fixed(u8),
}

/// Counts the grey levels of a strided 8-bit frame. The caller has validated the layout.
///
/// The pixels are read sixteen at a time as two `u64` words and counted into four
/// interleaved sub-histograms. Four sub-histograms break the store-to-load dependency on
/// runs of equal values (flat backgrounds); the word loads keep the frame reads from
/// queueing behind the counter stores. Reading byte by byte instead was 1.1x to 7x slower,
/// depending on where the sub-histograms landed relative to the frame (a memory-ordering
/// stall on this project's AMD EPYC machine).
pub(crate) fn histogram(frame: &[u8], width: usize, height: usize, stride: usize) -> [u32; 256] {
    /// Counts the four bytes of `word` from bit `shift` on, one per sub-histogram.
    fn count_bytes(sub: &mut [[u32; 256]; 4], word: u64, shift: u32) {
        for (k, h) in sub.iter_mut().enumerate() {
            h[((word >> (shift + 8 * k as u32)) & 0xff) as usize] += 1;
        }
    }
    let mut sub = [[0u32; 256]; 4];
    for row in frame.chunks(stride).take(height) {
        let row = row.get(..width).unwrap_or(row);
        let mut blocks = row.chunks_exact(16);
        for block in &mut blocks {
            let (lo, hi) = block.split_at(8);
            let lo = u64::from_le_bytes(lo.try_into().unwrap_or([0; 8]));
            let hi = u64::from_le_bytes(hi.try_into().unwrap_or([0; 8]));
            count_bytes(&mut sub, lo, 0);
            count_bytes(&mut sub, hi, 0);
            count_bytes(&mut sub, lo, 32);
            count_bytes(&mut sub, hi, 32);
        }
        for &p in blocks.remainder() {
            sub[0][usize::from(p)] += 1;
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

    #[test]
    fn histogram_matches_a_pixel_by_pixel_count() {
        // Widths around the 16-pixel blocks, a stride with padding, pseudo-random levels.
        let mut state = 7u64;
        for width in [1usize, 7, 15, 16, 17, 31, 33, 64, 100] {
            let (height, stride) = (5, width + 3);
            let frame: Vec<u8> = (0..height * stride)
                .map(|_| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (state >> 56) as u8
                })
                .collect();
            let mut expected = [0u32; 256];
            for row in frame.chunks(stride) {
                for &p in &row[..width] {
                    expected[usize::from(p)] += 1;
                }
            }
            assert_eq!(
                histogram(&frame, width, height, stride),
                expected,
                "width {width}"
            );
        }
    }
}
