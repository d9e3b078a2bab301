//! Matching of two curvature vectors (steps 4 to 6 of the pipeline in the
//! module doc): the cyclic offset between the contours' start points (the
//! extension of eq. 3.3), the matching error `d` of eq. 3.4 minimised per
//! peak (eq. 3.5, thesis section 3.4.3), and the sub-sample fits that refine
//! a match.

/// Cyclic read of `v` at `index` (0 for an empty vector).
pub(super) fn cyclic(v: &[f64], index: isize) -> f64 {
    let n = v.len() as isize;
    if n == 0 {
        return 0.0;
    }
    v.get(index.rem_euclid(n) as usize).copied().unwrap_or(0.0)
}

/// Sum of absolute differences of two equally long slices, with four
/// independent accumulators so the loop vectorises.
fn sum_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| (x - y).abs())
        .sum();
    for (x4, y4) in ca.zip(cb) {
        for ((s, x), y) in acc.iter_mut().zip(x4).zip(y4) {
            *s += (x - y).abs();
        }
    }
    acc.iter().sum::<f64>() + tail
}

/// Single-precision [`sum_abs_diff`] with eight accumulators (coarse offset
/// pass only: curvatures are at most pi, 1e-7 relative error is irrelevant
/// for ranking shifts that the double-precision pass then refines).
fn sum_abs_diff_f32(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| (x - y).abs())
        .sum();
    for (x8, y8) in ca.zip(cb) {
        for ((s, x), y) in acc.iter_mut().zip(x8).zip(y8) {
            *s += (x - y).abs();
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// Shift `s` minimising `sum_i |v1(i) - v2(i + s)|`; `v2_doubled` holds v2
/// twice. First minimum wins.
///
/// Coarse pass: every shift, every `stride`-th sample of v1 (contiguous
/// thanks to the phase split of v2). Fine pass: all samples, shifts within
/// `stride - 1` of the coarse optimum.
pub(super) fn best_cyclic_offset(
    v1: &[f64],
    v2_doubled: &[f64],
    stride: usize,
    decimated1: &mut Vec<f32>,
    phases2: &mut Vec<f32>,
) -> usize {
    let n = v1.len();
    let stride = stride.max(1);
    decimated1.clear();
    decimated1.extend(v1.iter().step_by(stride).map(|&x| x as f32));
    let phase_len = (2 * n).div_ceil(stride);
    phases2.clear();
    for r in 0..stride {
        let start = phases2.len();
        phases2.extend(v2_doubled.iter().skip(r).step_by(stride).map(|&x| x as f32));
        phases2.resize(start + phase_len, 0.0);
    }
    let m = decimated1.len();

    let mut coarse = (f32::INFINITY, 0usize);
    for s in 0..n {
        // v2(stride * i + s) = phase[s % stride][i + s / stride].
        let start = (s % stride) * phase_len + s / stride;
        let Some(window) = phases2.get(start..start + m) else {
            break;
        };
        let cost = sum_abs_diff_f32(decimated1, window);
        if cost < coarse.0 {
            coarse = (cost, s);
        }
    }

    let mut best = (f64::INFINITY, coarse.1);
    let reach = stride - 1;
    for d in 0..=2 * reach {
        let s = (coarse.1 + n + d - reach) % n.max(1);
        let Some(window) = v2_doubled.get(s..s + n) else {
            continue;
        };
        let cost = sum_abs_diff(v1, window);
        if cost < best.0 {
            best = (cost, s);
        }
    }
    best.1
}

/// Matching error `d` of eq. 3.4 between neighbourhoods of `i` on v1 and `j`
/// on v2 (half-width `half`, cyclic).
///
/// `v1_doubled` and `v2_doubled` hold their `n`-sample vectors twice, so both
/// neighbourhoods are contiguous slices (`2 * half + 1 <= n`, validated).
pub(super) fn match_cost(
    v1_doubled: &[f64],
    v2_doubled: &[f64],
    n: usize,
    i: isize,
    j: isize,
    half: isize,
) -> f64 {
    let n_i = n as isize;
    if n_i == 0 {
        return f64::INFINITY;
    }
    let width = (2 * half + 1) as usize;
    let a = (i - half).rem_euclid(n_i) as usize;
    let b = (j - half).rem_euclid(n_i) as usize;
    match (v1_doubled.get(a..a + width), v2_doubled.get(b..b + width)) {
        (Some(x), Some(y)) => sum_abs_diff(x, y),
        _ => f64::INFINITY,
    }
}

/// Sub-sample offset of the minimum of a V-shaped function sampled at -1, 0,
/// +1 (`d0` the smallest), in [-0.5, 0.5].
pub(super) fn v_fit_min(dm: f64, d0: f64, dp: f64) -> f64 {
    let denom = 2.0 * (dm.max(dp) - d0);
    if denom > 0.0 && denom.is_finite() {
        ((dm - dp) / denom).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}

/// Sub-sample offset of the maximum of a tent-shaped function sampled at -1,
/// 0, +1 (`f0` the largest), in [-0.5, 0.5].
pub(super) fn tent_fit_max(fm: f64, f0: f64, fp: f64) -> f64 {
    let denom = 2.0 * (f0 - fm.min(fp));
    if denom > 0.0 && denom.is_finite() {
        ((fp - fm) / denom).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}

/// Strongest local maximum of `sign * v` within `reach` samples of `centre`
/// (cyclic index, not reduced).
pub(super) fn strongest_local_max(
    v: &[f64],
    centre: isize,
    reach: isize,
    sign: f64,
) -> Option<isize> {
    let mut best: Option<(isize, f64)> = None;
    for j in centre - reach..=centre + reach {
        let x = sign * cyclic(v, j);
        if x > sign * cyclic(v, j - 1)
            && x >= sign * cyclic(v, j + 1)
            && best.is_none_or(|(_, b)| x > b)
        {
            best = Some((j, x));
        }
    }
    best.map(|(j, _)| j)
}
