//! Threshold + contours per frame: ours (Otsu, Suzuki-Abe, moments, selection) against
//! imageproc 0.27 (`otsu_level` + `find_contours_with_threshold`), same frames, same run.
//! `cargo bench -p contour-extraction`

use std::time::{Duration, Instant};

use contour_extraction::{ContourExtractor, ExtractorConfig, ThresholdMode};
use image::GrayImage;
use imageproc::contours::find_contours_with_threshold;
use imageproc::contrast::otsu_level;

/// A grey frame like the renderer's: a bright ellipse with a hole and a small second object
/// on a dark background, an illumination gradient and noise (fixed seed).
fn frame(w: usize, h: usize, seed: u64) -> Vec<u8> {
    let mut state = seed;
    let mut px = vec![0u8; w * h];
    let (cx, cy) = (w as f64 * 0.5, h as f64 * 0.5);
    let (a, b) = (w as f64 * 0.15, h as f64 * 0.35);
    for y in 0..h {
        for x in 0..w {
            let (dx, dy) = ((x as f64 - cx) / a, (y as f64 - cy) / b);
            let r2 = dx * dx + dy * dy;
            let small = (x as f64 - w as f64 * 0.85).powi(2) + (y as f64 - h as f64 * 0.2).powi(2)
                < (h as f64 * 0.05).powi(2);
            let object = (r2 <= 1.0 && r2 > 0.15) || small;
            let base = if object { 200.0 } else { 40.0 };
            let gain = 0.9 + 0.2 * x as f64 / w as f64;
            // Sum of four uniforms: roughly Gaussian, sigma about 6 grey levels.
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let n: f64 = (0..4)
                .map(|k| ((state >> (16 * k)) & 0xffff) as f64 / 65535.0)
                .sum::<f64>()
                - 2.0;
            px[y * w + x] = (base * gain + n * 10.4).round().clamp(0.0, 255.0) as u8;
        }
    }
    px
}

fn time<F: FnMut()>(mut f: F, budget: Duration, max_iters: usize) -> Vec<f64> {
    f(); // warm-up
    let mut samples = Vec::new();
    let start = Instant::now();
    while samples.len() < max_iters && (start.elapsed() < budget || samples.len() < 10) {
        let t = Instant::now();
        f();
        samples.push(t.elapsed().as_secs_f64() * 1e3);
    }
    samples.sort_by(f64::total_cmp);
    samples
}

fn stats(s: &[f64]) -> (f64, f64) {
    let q = |p: f64| s[((s.len() as f64 - 1.0) * p).round() as usize];
    (q(0.5), q(0.99))
}

fn main() {
    println!("| frame | implementation | contours | median ms | p99 ms | speed-up (median) |");
    println!("|---|---|---|---|---|---|");
    for (w, h) in [(640usize, 480usize), (1920, 1080)] {
        let px = frame(w, h, 42);
        let img = GrayImage::from_raw(w as u32, h as u32, px.clone()).expect("frame size");

        let mut ex = ContourExtractor::with_capacity(ExtractorConfig::default(), w, h, 1 << 16)
            .expect("extractor");
        let ours_count = ex.extract(&px, w, h, w).expect("frame").contours().len();
        let ours = time(
            || {
                let r = ex.extract(&px, w, h, w).expect("frame");
                std::hint::black_box(r.selected());
            },
            Duration::from_millis(1500),
            2000,
        );

        // The same work without the histogram: what thresholding costs, and what is left.
        let fixed = ExtractorConfig {
            threshold: ThresholdMode::Fixed(ex.extract(&px, w, h, w).expect("frame").threshold()),
            ..ExtractorConfig::default()
        };
        let mut ex_fixed =
            ContourExtractor::with_capacity(fixed, w, h, 1 << 16).expect("extractor");
        let ours_fixed = time(
            || {
                let r = ex_fixed.extract(&px, w, h, w).expect("frame");
                std::hint::black_box(r.selected());
            },
            Duration::from_millis(1500),
            2000,
        );

        let t = otsu_level(&img);
        let theirs_count = find_contours_with_threshold::<u32>(&img, t).len();
        let theirs = time(
            || {
                let t = otsu_level(&img);
                std::hint::black_box(find_contours_with_threshold::<u32>(&img, t));
            },
            Duration::from_millis(3000),
            500,
        );
        let (om, op) = stats(&ours);
        let (fm, fp) = stats(&ours_fixed);
        let (tm, tp) = stats(&theirs);
        println!("| {w}x{h} | ours: Otsu + Suzuki-Abe + moments + selection | {ours_count} | {om:.3} | {op:.3} | {:.1}x |", tm / om);
        println!("| {w}x{h} | ours, fixed threshold (no histogram) | {ours_count} | {fm:.3} | {fp:.3} | {:.1}x |", tm / fm);
        println!("| {w}x{h} | imageproc 0.27: otsu_level + find_contours_with_threshold | {theirs_count} | {tm:.3} | {tp:.3} | 1.0x |");
    }
}
