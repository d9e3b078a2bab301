//! The extractor against a plain textbook Suzuki-Abe written here and against imageproc 0.27's
//! `find_contours`, on synthetic images: holes, nesting, shapes touching the border, several
//! objects, noise; and exact moments.

#![allow(clippy::unwrap_used)]

use contour_extraction::{
    otsu_threshold, polygon_moments, BorderKind, ContourExtractor, ExtractorConfig, ObjectStatus,
    Point, Polarity, Selection, ThresholdMode,
};
use image::GrayImage;
use imageproc::contours::{find_contours_with_threshold, BorderType};
use proptest::prelude::*;

type RefContour = (BorderKind, Option<usize>, Vec<(u32, u32)>);

/// Suzuki & Abe 1985, Appendix I, algorithm 1, literally: f is the padded image (frame = 0),
/// i = row, j = column, NBD/LNBD as signed integers.
fn reference_suzuki_abe(binary: &[u8], width: usize, height: usize) -> Vec<RefContour> {
    let (w, h) = (width as i64 + 2, height as i64 + 2);
    let mut f = vec![0i64; (w * h) as usize];
    for r in 0..height {
        for c in 0..width {
            f[((r as i64 + 1) * w + c as i64 + 1) as usize] = i64::from(binary[r * width + c] != 0);
        }
    }
    let at = |i: i64, j: i64| (i * w + j) as usize;
    // Neighbours of (i, j) clockwise (on screen, rows down) starting west.
    let nb: [(i64, i64); 8] = [
        (0, -1),
        (-1, -1),
        (-1, 0),
        (-1, 1),
        (0, 1),
        (1, 1),
        (1, 0),
        (1, -1),
    ];
    let dir_of = |di: i64, dj: i64| nb.iter().position(|&d| d == (di, dj)).unwrap();
    let mut out: Vec<RefContour> = Vec::new();
    let mut nbd: i64 = 1;
    for i in 1..h - 1 {
        let mut lnbd: i64 = 1;
        for j in 1..w - 1 {
            // The scan visits only pixels with f != 0 (the paper's "for each pixel such that
            // f_ij != 0").
            let fij = f[at(i, j)];
            if fij == 0 {
                continue;
            }
            let start = if fij == 1 && f[at(i, j - 1)] == 0 {
                Some((BorderKind::Outer, (i, j - 1)))
            } else if fij >= 1 && f[at(i, j + 1)] == 0 {
                if fij > 1 {
                    lnbd = fij;
                }
                Some((BorderKind::Hole, (i, j + 1)))
            } else {
                None
            };
            if let Some((kind, (i2, j2))) = start {
                nbd += 1;
                let parent = if lnbd >= 2 {
                    let l = (lnbd - 2) as usize;
                    if out[l].0 != kind {
                        Some(l)
                    } else {
                        out[l].1
                    }
                } else {
                    None
                };
                let mut pts = Vec::new();
                // (3.1)
                let d0 = dir_of(i2 - i, j2 - j);
                let first = (0..8).map(|k| (d0 + k) % 8).find(|&d| {
                    let (di, dj) = nb[d];
                    f[at(i + di, j + dj)] != 0
                });
                match first {
                    None => {
                        f[at(i, j)] = -nbd;
                        pts.push(((j - 1) as u32, (i - 1) as u32));
                    }
                    Some(d1) => {
                        let (i1, j1) = (i + nb[d1].0, j + nb[d1].1);
                        let (mut i2, mut j2) = (i1, j1);
                        let (mut i3, mut j3) = (i, j);
                        loop {
                            pts.push(((j3 - 1) as u32, (i3 - 1) as u32));
                            let db = dir_of(i2 - i3, j2 - j3);
                            let mut examined_east_zero = false;
                            let mut p4 = (i2, j2);
                            for k in 1..=8 {
                                let d = (db + 8 - k) % 8;
                                let (ni, nj) = (i3 + nb[d].0, j3 + nb[d].1);
                                if f[at(ni, nj)] != 0 {
                                    p4 = (ni, nj);
                                    break;
                                }
                                if (ni, nj) == (i3, j3 + 1) {
                                    examined_east_zero = true;
                                }
                            }
                            if examined_east_zero {
                                f[at(i3, j3)] = -nbd;
                            } else if f[at(i3, j3)] == 1 {
                                f[at(i3, j3)] = nbd;
                            }
                            if p4 == (i, j) && (i3, j3) == (i1, j1) {
                                break;
                            }
                            (i2, j2) = (i3, j3);
                            (i3, j3) = p4;
                        }
                    }
                }
                out.push((kind, parent, pts));
            }
            if f[at(i, j)] != 1 {
                lnbd = f[at(i, j)].abs();
            }
        }
    }
    out
}

fn ours(binary: &[u8], width: usize, height: usize) -> Vec<RefContour> {
    let config = ExtractorConfig {
        threshold: ThresholdMode::Fixed(0),
        ..ExtractorConfig::default()
    };
    let mut ex = ContourExtractor::new(config).unwrap();
    let r = ex.extract(binary, width, height, width).unwrap();
    r.contours()
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let pts = r.points(k).iter().map(|p| (p.x, p.y)).collect();
            (c.kind, c.parent, pts)
        })
        .collect()
}

fn imageproc_contours(binary: &[u8], width: usize, height: usize) -> Vec<RefContour> {
    let img = GrayImage::from_raw(width as u32, height as u32, binary.to_vec()).unwrap();
    find_contours_with_threshold::<u32>(&img, 0)
        .into_iter()
        .map(|c| {
            let kind = match c.border_type {
                BorderType::Outer => BorderKind::Outer,
                BorderType::Hole => BorderKind::Hole,
            };
            (
                kind,
                c.parent,
                c.points.iter().map(|p| (p.x, p.y)).collect(),
            )
        })
        .collect()
}

/// A binary canvas with drawing helpers.
struct Canvas {
    w: usize,
    h: usize,
    px: Vec<u8>,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Self {
        Canvas {
            w,
            h,
            px: vec![0; w * h],
        }
    }
    fn rect(&mut self, x0: usize, y0: usize, x1: usize, y1: usize, v: u8) {
        for y in y0..=y1.min(self.h - 1) {
            for x in x0..=x1.min(self.w - 1) {
                self.px[y * self.w + x] = v;
            }
        }
    }
    fn disc(&mut self, cx: f64, cy: f64, r: f64, v: u8) {
        for y in 0..self.h {
            for x in 0..self.w {
                if (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2) <= r * r {
                    self.px[y * self.w + x] = v;
                }
            }
        }
    }
}

/// The first difference between two contour lists, for a readable failure message.
fn first_difference(a: &[RefContour], b: &[RefContour]) -> Option<String> {
    if let Some(k) = (0..a.len().min(b.len())).find(|&k| a[k] != b[k]) {
        return Some(format!("contour {k}: {:?}\n   vs {:?}", a[k], b[k]));
    }
    (a.len() != b.len()).then(|| format!("{} contours vs {}", a.len(), b.len()))
}

fn check_all_three(c: &Canvas, left_column_empty: bool) {
    let ours = ours(&c.px, c.w, c.h);
    let reference = reference_suzuki_abe(&c.px, c.w, c.h);
    if let Some(d) = first_difference(&ours, &reference) {
        panic!("ours vs textbook reference: {d}");
    }
    if left_column_empty {
        if let Some(d) = first_difference(&ours, &imageproc_contours(&c.px, c.w, c.h)) {
            panic!("ours vs imageproc: {d}");
        }
    }
}

#[test]
fn nested_shapes_with_holes_match_reference_and_imageproc() {
    let mut c = Canvas::new(120, 90);
    c.rect(10, 10, 100, 80, 255); // outer 0
    c.rect(20, 20, 90, 70, 0); // hole 1
    c.rect(30, 30, 60, 60, 255); // outer 2 inside hole 1
    c.rect(40, 40, 50, 50, 0); // hole 3
    c.disc(75.0, 45.0, 8.0, 255); // outer inside hole 1
    c.rect(45, 45, 45, 45, 255); // single pixel inside hole 3
    check_all_three(&c, true);
    let found = ours(&c.px, c.w, c.h);
    let kinds: Vec<_> = found.iter().map(|(k, p, _)| (*k, *p)).collect();
    assert_eq!(
        kinds,
        vec![
            (BorderKind::Outer, None),
            (BorderKind::Hole, Some(0)),
            (BorderKind::Outer, Some(1)),
            (BorderKind::Outer, Some(1)), // the disc: its top row comes before hole 3's
            (BorderKind::Hole, Some(2)),
            (BorderKind::Outer, Some(4)),
        ]
    );
    assert_eq!(found[5].2, vec![(45, 45)]);
}

#[test]
fn several_objects_thin_lines_and_diagonals_match() {
    let mut c = Canvas::new(64, 48);
    c.rect(5, 5, 15, 9, 255);
    c.rect(20, 3, 20, 30, 255); // one-pixel vertical line
    c.rect(25, 12, 50, 12, 255); // one-pixel horizontal line
    for k in 0..12 {
        c.rect(30 + k, 20 + k, 30 + k, 20 + k, 255); // 8-connected diagonal
    }
    c.disc(12.0, 35.0, 7.5, 255);
    c.rect(9, 33, 14, 36, 0); // a hole in the disc
    check_all_three(&c, true);
    assert_eq!(ours(&c.px, c.w, c.h).len(), 6);
}

#[test]
fn shapes_touching_every_image_border_match_the_reference() {
    let mut c = Canvas::new(50, 40);
    c.rect(0, 0, 12, 8, 255); // top-left corner
    c.rect(40, 30, 49, 39, 255); // bottom-right corner
    c.rect(20, 0, 30, 39, 255); // top to bottom
    c.rect(24, 10, 26, 20, 0); // hole in it
    c.rect(0, 20, 5, 25, 255); // left edge
    c.rect(44, 5, 49, 12, 255); // right edge
    check_all_three(&c, false);
    let found = ours(&c.px, c.w, c.h);
    // Every shape has an outer border at the top level, the hole is the vertical bar's child.
    let outers = found
        .iter()
        .filter(|(k, p, _)| *k == BorderKind::Outer && p.is_none());
    assert_eq!(outers.count(), 5);
    assert!(found
        .iter()
        .any(|(k, p, _)| *k == BorderKind::Hole && p.is_some()));
    // The top-left rectangle's border starts at (0, 0) and goes down the left column first
    // (counter-clockwise on screen).
    assert_eq!(&found[0].2[..3], &[(0, 0), (0, 1), (0, 2)]);

    // Shifted one pixel right (left column empty), imageproc agrees too.
    let mut shifted = Canvas::new(51, 40);
    for y in 0..40 {
        for x in 0..50 {
            shifted.px[y * 51 + x + 1] = c.px[y * 50 + x];
        }
    }
    check_all_three(&shifted, true);
}

#[test]
fn imageproc_quirk_on_the_left_column() {
    // imageproc 0.27 never starts an outer border at x = 0: a shape touching the left edge is
    // reported as a top-level "hole" found from its right side. Ours follows the paper.
    let mut c = Canvas::new(10, 6);
    c.rect(0, 1, 4, 3, 255);
    let theirs = imageproc_contours(&c.px, c.w, c.h);
    let ours = ours(&c.px, c.w, c.h);
    assert_eq!(ours.len(), 1);
    assert_eq!(ours[0].0, BorderKind::Outer);
    assert_eq!(theirs.len(), 1);
    assert_eq!(theirs[0].0, BorderKind::Hole);
    let mut a = ours[0].2.clone();
    let mut b = theirs[0].2.clone();
    a.sort_unstable();
    b.sort_unstable();
    assert_eq!(a, b, "same border pixels, different start and label");
}

#[test]
fn salt_and_pepper_noise_over_objects_matches() {
    // Deterministic noise: a 64-bit LCG.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as u32
    };
    let mut c = Canvas::new(160, 120);
    c.disc(50.0, 60.0, 30.0, 255);
    c.rect(100, 20, 150, 100, 255);
    c.rect(115, 40, 135, 80, 0);
    for p in c.px.iter_mut() {
        if rnd() % 100 < 6 {
            *p = 255 - *p;
        }
    }
    for y in 0..c.h {
        c.px[y * c.w] = 0;
    }
    check_all_three(&c, true);
    assert!(ours(&c.px, c.w, c.h).len() > 100);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn random_binary_images_match_reference_and_imageproc(
        w in 1usize..40,
        h in 1usize..30,
        density in 0u32..100,
        seed in any::<u64>(),
    ) {
        let mut state = seed | 1;
        let mut px = vec![0u8; w * h];
        for p in px.iter_mut() {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            *p = if (state % 100) < u64::from(density) { 255 } else { 0 };
        }
        let found = ours(&px, w, h);
        let d = first_difference(&found, &reference_suzuki_abe(&px, w, h));
        prop_assert!(d.is_none(), "ours vs reference: {:?}", d);
        for y in 0..h {
            px[y * w] = 0;
        }
        let d = first_difference(&ours(&px, w, h), &imageproc_contours(&px, w, h));
        prop_assert!(d.is_none(), "ours vs imageproc: {:?}", d);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    /// The threshold (and so the binary image) is Otsu's on a pixel-by-pixel histogram, for
    /// frames of any width and padding, one extractor reused across frames of changing sizes.
    #[test]
    fn otsu_threshold_equals_a_pixel_by_pixel_histogram(
        frames in proptest::collection::vec(
            (1usize..70, 1usize..20, 0usize..9, 1u8..255, any::<u64>()),
            1..4,
        ),
    ) {
        let mut ex = ContourExtractor::new(ExtractorConfig::default()).unwrap();
        for (w, h, pad, spread, seed) in frames {
            let stride = w + pad;
            let mut state = seed | 1;
            let frame: Vec<u8> = (0..h * stride)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    // Two modes of the given spread, as in a camera frame.
                    let base = if state & 1 == 0 { 40u8 } else { 170 };
                    base.wrapping_add(((state >> 8) % u64::from(spread)) as u8)
                })
                .collect();
            let mut hist = [0u32; 256];
            for row in frame.chunks(stride) {
                for &p in &row[..w] {
                    hist[usize::from(p)] += 1;
                }
            }
            let r = ex.extract(&frame, w, h, stride).unwrap();
            match otsu_threshold(&hist) {
                Some(t) => prop_assert_eq!(r.threshold(), t),
                None => prop_assert_eq!(r.threshold(), frame[0]),
            }
        }
    }
}

/// Exact moments of a closed integer polygon by a fan of triangles about its first vertex,
/// in rationals (numerator, denominator) with i128: an independent formula.
fn fan_moments(points: &[(u32, u32)]) -> Option<(f64, [f64; 2], [f64; 3])> {
    let p: Vec<(i128, i128)> = points
        .iter()
        .map(|&(x, y)| (x as i128, y as i128))
        .collect();
    let (ox, oy) = p[0];
    // Sums times 6 (area), 6*... : for a triangle (o, a, b) with d = cross(a - o, b - o):
    // m00 = d/2, m10 = d/6 (ox+ax+bx), m20 = d/12 (sum of squares + pairwise products).
    let (mut a2, mut mx6, mut my6, mut mxx12, mut mxy24, mut myy12) = (0, 0, 0, 0, 0, 0);
    for k in 1..p.len().saturating_sub(1) {
        let (ax, ay) = p[k];
        let (bx, by) = p[k + 1];
        let d = (ax - ox) * (by - oy) - (bx - ox) * (ay - oy);
        a2 += d;
        mx6 += d * (ox + ax + bx);
        my6 += d * (oy + ay + by);
        mxx12 += d * (ox * ox + ax * ax + bx * bx + ox * ax + ax * bx + bx * ox);
        myy12 += d * (oy * oy + ay * ay + by * by + oy * ay + ay * by + by * oy);
        mxy24 += d
            * (2 * ox * oy
                + 2 * ax * ay
                + 2 * bx * by
                + ox * ay
                + ay * bx
                + ax * oy
                + ax * by
                + bx * oy
                + ox * by);
    }
    if a2 == 0 {
        return None;
    }
    let s = a2.signum();
    let (a2, mx6, my6, mxx12, mxy24, myy12) =
        (a2 * s, mx6 * s, my6 * s, mxx12 * s, mxy24 * s, myy12 * s);
    // mu20 = m20 - m10^2/m00 = mxx12/12 - (mx6/6)^2 / (a2/2) = (3 a2 mxx12 - 2 mx6^2) / (36 a2)
    let mu20 = (3 * a2 * mxx12 - 2 * mx6 * mx6) as f64 / (36 * a2) as f64;
    let mu02 = (3 * a2 * myy12 - 2 * my6 * my6) as f64 / (36 * a2) as f64;
    let mu11 = (3 * a2 * mxy24 - 4 * mx6 * my6) as f64 / (72 * a2) as f64;
    Some((
        a2 as f64 / 2.0,
        [mx6 as f64 / (3 * a2) as f64, my6 as f64 / (3 * a2) as f64],
        [mu20, mu11, mu02],
    ))
}

#[test]
fn moments_equal_an_independent_exact_computation() {
    let mut c = Canvas::new(200, 150);
    c.disc(60.0, 70.0, 40.3, 255);
    c.rect(120, 10, 190, 60, 255);
    c.rect(130, 20, 150, 40, 0);
    for k in 0..50 {
        c.rect(110 + k, 140 - k, 112 + k, 140 - k, 255);
    }
    let mut ex = ContourExtractor::new(ExtractorConfig::default()).unwrap();
    let r = ex.extract(&c.px, c.w, c.h, c.w).unwrap();
    assert!(r.contours().len() >= 4);
    for (k, info) in r.contours().iter().enumerate() {
        let pts: Vec<(u32, u32)> = r.points(k).iter().map(|p| (p.x, p.y)).collect();
        let m = info.moments;
        match fan_moments(&pts) {
            None => assert_eq!(m.area_px2, 0.0),
            Some((area, centroid, [mu20, mu11, mu02])) => {
                // Both are exact rationals rounded once per division: equal to ~1 ulp.
                let close = |a: f64, b: f64| (a - b).abs() <= 4.0 * f64::EPSILON * b.abs().max(1.0);
                assert_eq!(m.area_px2, area);
                assert!(
                    close(m.centroid_px[0], centroid[0]) && close(m.centroid_px[1], centroid[1])
                );
                assert!(close(m.mu20_px4, mu20), "{} vs {}", m.mu20_px4, mu20);
                assert!(close(m.mu11_px4, mu11), "{} vs {}", m.mu11_px4, mu11);
                assert!(close(m.mu02_px4, mu02), "{} vs {}", m.mu02_px4, mu02);
            }
        }
        // The library's polygon_moments is the same computation on the same points.
        assert_eq!(polygon_moments(r.points(k)), m);
    }
}

#[test]
fn rectangle_blob_moments_are_exact_and_pick_holds() {
    // Pixels x 10..=39, y 5..=24: the border polygon is the rectangle [10,39] x [5,24].
    let mut c = Canvas::new(60, 40);
    c.rect(10, 5, 39, 24, 200);
    let mut ex = ContourExtractor::new(ExtractorConfig::default()).unwrap();
    let r = ex.extract(&c.px, c.w, c.h, c.w).unwrap();
    assert_eq!(r.contours().len(), 1);
    let m = r.contours()[0].moments;
    let (w, h) = (29.0, 19.0);
    assert_eq!(m.area_px2, w * h);
    assert_eq!(m.centroid_px, [24.5, 14.5]);
    assert_eq!(m.mu20_px4, w * h * w * w / 12.0);
    assert_eq!(m.mu02_px4, w * h * h * h / 12.0);
    assert_eq!(m.mu11_px4, 0.0);
    // Pick: pixels = area + border points / 2 + 1.
    let n = r.points(0).len() as f64;
    assert_eq!(30.0 * 20.0, m.area_px2 + n / 2.0 + 1.0);

    // A disc (convex, simple border): Pick's theorem against the pixel count.
    let mut d = Canvas::new(100, 100);
    d.disc(49.3, 50.6, 31.7, 255);
    let count = d.px.iter().filter(|&&p| p != 0).count() as f64;
    let r = ex.extract(&d.px, d.w, d.h, d.w).unwrap();
    let m = r.contours()[0].moments;
    assert_eq!(count, m.area_px2 + r.points(0).len() as f64 / 2.0 + 1.0);
    assert!((m.centroid_px[0] - 49.3).abs() < 0.5 && (m.centroid_px[1] - 50.6).abs() < 0.5);
}

#[test]
fn grey_frames_with_stride_polarity_and_otsu() {
    // A grey frame (stride > width) with a dark object on a bright, noisy background.
    let (w, h, stride) = (80usize, 60usize, 96usize);
    let mut state = 7u64;
    let mut frame = vec![0xAAu8; h * stride];
    for y in 0..h {
        for x in 0..w {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
            let noise = ((state >> 60) as i32) - 8; // -8..7
            let inside =
                (x as f64 - 40.0).powi(2) / 400.0 + (y as f64 - 30.0).powi(2) / 100.0 <= 1.0;
            let base = if inside { 50 } else { 190 };
            frame[y * stride + x] = (base + noise) as u8;
        }
    }
    let config = ExtractorConfig {
        polarity: Polarity::DarkObject,
        ..ExtractorConfig::default()
    };
    let mut ex = ContourExtractor::new(config).unwrap();
    let r = ex.extract(&frame, w, h, stride).unwrap();
    assert!((50..190).contains(&r.threshold()));
    // Equals imageproc on the inverted, unstrided image with imageproc's threshold rule.
    let mut inverted = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            inverted[y * w + x] = u8::from(frame[y * stride + x] <= r.threshold()) * 255;
        }
    }
    let ours_seq: Vec<RefContour> = r
        .contours()
        .iter()
        .enumerate()
        .map(|(k, c)| {
            (
                c.kind,
                c.parent,
                r.points(k).iter().map(|p| (p.x, p.y)).collect(),
            )
        })
        .collect();
    assert_eq!(ours_seq, imageproc_contours(&inverted, w, h));
    match r.object() {
        ObjectStatus::Object(obj) => {
            assert_eq!(obj.index, 0);
            assert!((obj.moments.centroid_px[0] - 40.0).abs() < 0.5);
            assert!((obj.moments.centroid_px[1] - 30.0).abs() < 0.5);
            // Major axis along x.
            assert!(obj.principal_axis_rad.abs() < 0.01);
            assert!(obj.moments.mu20_px4 > 3.0 * obj.moments.mu02_px4);
        }
        ObjectStatus::NoObject => panic!("expected an object"),
    }
    // Otsu equals imageproc's otsu_level on this frame.
    let img = GrayImage::from_raw(
        w as u32,
        h as u32,
        (0..h)
            .flat_map(|y| frame[y * stride..y * stride + w].to_vec())
            .collect(),
    )
    .unwrap();
    assert_eq!(imageproc::contrast::otsu_level(&img), r.threshold());
}

#[test]
fn uniform_frame_is_no_object_and_specks_are_ignored() {
    let mut ex = ContourExtractor::new(ExtractorConfig::default()).unwrap();
    let frame = vec![90u8; 32 * 24];
    let r = ex.extract(&frame, 32, 24, 32).unwrap();
    assert_eq!(r.threshold(), 90);
    assert!(r.contours().is_empty());
    assert_eq!(r.object(), ObjectStatus::NoObject);

    let mut c = Canvas::new(32, 24);
    c.rect(3, 3, 4, 4, 255); // area 1 < 16
    let r = ex.extract(&c.px, c.w, c.h, c.w).unwrap();
    assert_eq!(r.contours().len(), 1);
    assert_eq!(r.object(), ObjectStatus::NoObject);
}

#[test]
fn selection_largest_and_nearest_to_last() {
    let frame_with = |big_at: usize, small_at: usize| {
        let mut c = Canvas::new(100, 50);
        c.rect(big_at, 10, big_at + 20, 30, 255);
        c.rect(small_at, 15, small_at + 8, 25, 255);
        c
    };
    let mut largest = ContourExtractor::new(ExtractorConfig::default()).unwrap();
    let mut nearest = ContourExtractor::new(ExtractorConfig {
        selection: Selection::NearestToLast,
        ..ExtractorConfig::default()
    })
    .unwrap();
    let c = frame_with(10, 70);
    for ex in [&mut largest, &mut nearest] {
        let r = ex.extract(&c.px, c.w, c.h, c.w).unwrap();
        assert_eq!(r.selected(), Some(0));
    }
    // The big one jumps far right, the small one appears where the big one was: "largest"
    // follows size, "nearest" follows position.
    let c = frame_with(75, 14);
    let r = largest.extract(&c.px, c.w, c.h, c.w).unwrap();
    let ObjectStatus::Object(obj) = r.object() else {
        panic!()
    };
    assert!(obj.moments.centroid_px[0] > 70.0);
    let r = nearest.extract(&c.px, c.w, c.h, c.w).unwrap();
    let ObjectStatus::Object(obj) = r.object() else {
        panic!()
    };
    assert!(obj.moments.centroid_px[0] < 30.0);
    nearest.reset();
    let r = nearest.extract(&c.px, c.w, c.h, c.w).unwrap();
    let ObjectStatus::Object(obj) = r.object() else {
        panic!()
    };
    assert!(obj.moments.centroid_px[0] > 70.0);
}

#[test]
fn invalid_layouts_are_errors_not_panics() {
    let mut ex = ContourExtractor::new(ExtractorConfig::default()).unwrap();
    let buf = vec![0u8; 100];
    assert!(ex.extract(&buf, 0, 10, 10).is_err());
    assert!(ex.extract(&buf, 10, 10, 9).is_err());
    assert!(ex.extract(&buf, 10, 11, 10).is_err());
    assert!(ex.extract(&buf, 9, 11, 9).is_ok()); // 10 * 9 + 9 = 99 bytes needed
    assert!(ContourExtractor::new(ExtractorConfig {
        min_object_area_px2: f64::NAN,
        ..ExtractorConfig::default()
    })
    .is_err());
}

#[test]
fn buffers_are_reused_across_frames() {
    let mut c = Canvas::new(64, 48);
    c.disc(30.0, 20.0, 12.0, 255);
    let mut ex = ContourExtractor::with_capacity(ExtractorConfig::default(), 64, 48, 1024).unwrap();
    let first: Vec<Point> = ex.extract(&c.px, 64, 48, 64).unwrap().points(0).to_vec();
    let ptr_before = ex.extract(&c.px, 64, 48, 64).unwrap().points(0).as_ptr();
    for _ in 0..3 {
        let r = ex.extract(&c.px, 64, 48, 64).unwrap();
        assert_eq!(r.points(0), &first[..]);
        assert_eq!(
            r.points(0).as_ptr(),
            ptr_before,
            "the point buffer was reallocated"
        );
    }
}
