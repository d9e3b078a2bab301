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

/// Number of entries of the pair table [`histogram`] counts into: one per pair of grey levels.
pub(crate) const PAIR_TABLE_LEN: usize = 1 << 16;

/// Counts the grey levels of a strided 8-bit frame. The caller has validated the layout.
///
/// `pairs` is scratch of [`PAIR_TABLE_LEN`] counters, all zero on entry and left all zero
/// (any other length is replaced by a zeroed table of that length first).
///
/// The pixels are read sixteen at a time as two `u64` words, and each pair of neighbouring
/// pixels `(a, b)` is counted once, in `pairs[a | b << 8]`: one counter update per two pixels.
/// The counting is bound by those updates (a load and a store each); counting pixel by pixel
/// into four interleaved sub-histograms took 1.5x to 1.8x as long. The counters are 16-bit,
/// so that the ones a camera frame uses stay in the L1 cache (with 32-bit counters the
/// counting took about 1.15x as long). None can wrap: after `budget` more pairs the table is
/// read for a bound on its largest counter (the OR of all of them), which gives the next
/// budget; only when that bound is too high is the table folded into the 32-bit histogram
/// and zeroed. A camera frame's counters stay far below it, so a frame folds once, at the end.
pub(crate) fn histogram(
    frame: &[u8],
    width: usize,
    height: usize,
    stride: usize,
    pairs: &mut Vec<u16>,
) -> [u32; 256] {
    if pairs.len() != PAIR_TABLE_LEN {
        pairs.clear();
        pairs.resize(PAIR_TABLE_LEN, 0);
    }
    let mut hist = [0u32; 256];
    // Every index is a 16-bit value, so the table of 2^16 counters is never overrun; the
    // fallback only keeps the indexing free of bounds checks.
    let Ok(table) = <&mut [u16; PAIR_TABLE_LEN]>::try_from(pairs.as_mut_slice()) else {
        return hist;
    };
    let pair = |word: u64, shift: u32| ((word >> shift) & 0xffff) as usize;
    let row_pairs = width / 16 * 8;
    // Pairs that may still be counted before some counter could wrap.
    let mut budget = usize::from(u16::MAX);
    for row in frame.chunks(stride).take(height) {
        if row_pairs > budget {
            budget = usize::from(u16::MAX) - largest_pair_count_bound(table);
            if row_pairs > budget {
                fold_pairs(table, &mut hist);
                budget = usize::from(u16::MAX);
            }
        }
        budget -= row_pairs;
        let row = row.get(..width).unwrap_or(row);
        let mut blocks = row.chunks_exact(16);
        for block in &mut blocks {
            let (lo, hi) = block.split_at(8);
            let lo = u64::from_le_bytes(lo.try_into().unwrap_or([0; 8]));
            let hi = u64::from_le_bytes(hi.try_into().unwrap_or([0; 8]));
            for shift in [0, 16, 32, 48] {
                let n = &mut table[pair(lo, shift)];
                *n = n.wrapping_add(1);
                let n = &mut table[pair(hi, shift)];
                *n = n.wrapping_add(1);
            }
        }
        for &p in blocks.remainder() {
            hist[usize::from(p)] += 1;
        }
    }
    fold_pairs(table, &mut hist);
    hist
}

/// An upper bound on the largest counter: all bits up to the highest set in any of them.
fn largest_pair_count_bound(table: &[u16; PAIR_TABLE_LEN]) -> usize {
    let any = table.iter().fold(0u16, |any, &n| any | n);
    usize::from(u16::MAX.checked_shr(any.leading_zeros()).unwrap_or(0))
}

/// Adds the pair counts to the grey-level counts and zeroes them: `table[a | b << 8]` is row
/// `b`, column `a`; row `b`'s sum counts `b` as the second pixel of a pair, column `a`'s sum
/// counts `a` as the first. Rows that are zero (most of them in a frame of a few grey levels)
/// are only read.
fn fold_pairs(table: &mut [u16; PAIR_TABLE_LEN], hist: &mut [u32; 256]) {
    let mut first = [0u32; 256];
    for (second, row) in table.chunks_exact_mut(256).enumerate() {
        if row.iter().fold(0, |any, &n| any | n) == 0 {
            continue;
        }
        let mut count = 0u32;
        for (f, &n) in first.iter_mut().zip(row.iter()) {
            *f += u32::from(n);
            count += u32::from(n);
        }
        hist[second] += count;
        row.fill(0);
    }
    for (h, f) in hist.iter_mut().zip(first) {
        *h += f;
    }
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
        // An empty level leaves both classes, and so the score, as at the level before: it
        // can never be strictly better, so it is not evaluated (most levels of a camera
        // frame are empty).
        if h == 0 {
            continue;
        }
        count_low += u64::from(h);
        sum_low += level as u64 * u64::from(h);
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
    fn histogram_counts_past_the_16_bit_counters() {
        // 200 000 equal pairs and a few others: the pair counter of the flat level must be
        // folded before it wraps. The same table is then reused for a small frame.
        let (width, height) = (1000usize, 400usize);
        let mut frame = vec![77u8; width * height];
        for (k, p) in frame.iter_mut().enumerate().step_by(997) {
            *p = (k % 251) as u8;
        }
        let mut expected = [0u32; 256];
        for &p in &frame {
            expected[usize::from(p)] += 1;
        }
        let mut pairs = Vec::new();
        assert_eq!(
            histogram(&frame, width, height, width, &mut pairs),
            expected
        );
        assert!(pairs.iter().all(|&n| n == 0));
        let mut small = [0u32; 256];
        small[0] = 1; // frame[0], the first of the other levels
        small[77] = 31;
        assert_eq!(histogram(&frame[..32], 32, 1, 32, &mut pairs), small);
    }

    #[test]
    fn histogram_respects_stride() {
        // 3x2 frame with stride 5: padding bytes (99) must not be counted.
        let frame = [1, 2, 3, 99, 99, 4, 5, 6, 99, 99];
        let hist = histogram(&frame, 3, 2, 5, &mut Vec::new());
        assert_eq!(hist[99], 0);
        assert_eq!(hist.iter().sum::<u32>(), 6);
        assert_eq!(hist[6], 1);
    }

    #[test]
    fn histogram_matches_a_pixel_by_pixel_count() {
        // Widths around the 16-pixel blocks, a stride with padding, pseudo-random levels.
        let mut state = 7u64;
        let mut pairs = Vec::new();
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
            // Twice with the same table: it is left zeroed.
            for _ in 0..2 {
                assert_eq!(
                    histogram(&frame, width, height, stride, &mut pairs),
                    expected,
                    "width {width}"
                );
            }
            assert!(pairs.iter().all(|&n| n == 0));
        }
    }
}
