//! Threshold + contours per frame: ours (Otsu, Suzuki-Abe, moments, selection) against
//! imageproc 0.27 (`otsu_level` + `find_contours_with_threshold`) and, where Python's `cv2`
//! imports, OpenCV (`benches/opencv_contours.py`: Otsu `threshold` + `findContours` with
//! RETR_CCOMP and CHAIN_APPROX_NONE + `moments` of the largest outer contour, one thread,
//! timed inside the script), same frames, same run.
//! `cargo bench -p contour-extraction`

use std::path::{Path, PathBuf};
use std::process::Command;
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
    samples
}

/// Median, p99 and minimum of sorted samples. The minimum is the least disturbed by other
/// load on the machine.
fn stats(s: &[f64]) -> (f64, f64, f64) {
    let q = |p: f64| s[((s.len() as f64 - 1.0) * p).round() as usize];
    (q(0.5), q(0.99), q(0.0))
}

/// OpenCV's result on one frame: its Otsu threshold, contour count and time samples in ms.
struct OpenCv {
    threshold: u8,
    contours: usize,
    samples_ms: Vec<f64>,
}

/// Whether `python3 -c "import cv2"` works.
fn opencv_available() -> bool {
    Command::new("python3")
        .args(["-c", "import cv2"])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Times OpenCV on the PGM frame at `path` with the script next to this file.
fn time_opencv(path: &Path, budget: Duration, max_iters: usize) -> Result<OpenCv, String> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/opencv_contours.py");
    let out = Command::new("python3")
        .arg(&script)
        .arg(path)
        .arg(budget.as_millis().to_string())
        .arg(max_iters.to_string())
        .output()
        .map_err(|e| format!("running {}: {e}", script.display()))?;
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let bad = || format!("unexpected output from {}", script.display());
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().ok_or_else(bad)?.split_whitespace().collect();
    let samples_ms = lines
        .map(|l| l.trim().parse::<f64>().map_err(|_| bad()))
        .collect::<Result<Vec<f64>, String>>()?;
    Ok(OpenCv {
        threshold: head.first().and_then(|v| v.parse().ok()).ok_or_else(bad)?,
        contours: head.get(1).and_then(|v| v.parse().ok()).ok_or_else(bad)?,
        samples_ms,
    })
}

/// The frame as a binary PGM in `dir`, for the OpenCV script.
fn write_pgm(px: &[u8], w: usize, h: usize, dir: &Path) -> Result<PathBuf, String> {
    let path = dir.join(format!("contours-{}-{w}x{h}.pgm", std::process::id()));
    let mut pgm = format!("P5\n{w} {h}\n255\n").into_bytes();
    pgm.extend_from_slice(px);
    std::fs::write(&path, pgm).map_err(|e| format!("writing {}: {e}", path.display()))?;
    Ok(path)
}

/// Each implementation runs this many times per frame size, in turn, so that all of them
/// see the same machine load; their samples are pooled.
const ROUNDS: usize = 5;

fn main() {
    let mut opencv = opencv_available();
    if !opencv {
        println!("(OpenCV not measured: `python3 -c \"import cv2\"` fails; `python3 -m pip install opencv-python-headless` adds it)\n");
    }
    let dir = std::env::temp_dir();
    println!("| frame | implementation | threshold | contours | median ms | p99 ms | min ms | speed-up vs OpenCV (median) | speed-up vs imageproc (median) |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for (w, h) in [(640usize, 480usize), (1920, 1080)] {
        let px = frame(w, h, 42);
        let img = GrayImage::from_raw(w as u32, h as u32, px.clone()).expect("frame size");

        let mut ex = ContourExtractor::with_capacity(ExtractorConfig::default(), w, h, 1 << 16)
            .expect("extractor");
        let (ours_t, ours_count) = {
            let r = ex.extract(&px, w, h, w).expect("frame");
            (r.threshold(), r.contours().len())
        };
        // The same work without the histogram: what thresholding costs, and what is left.
        let fixed = ExtractorConfig {
            threshold: ThresholdMode::Fixed(ours_t),
            ..ExtractorConfig::default()
        };
        let mut ex_fixed =
            ContourExtractor::with_capacity(fixed, w, h, 1 << 16).expect("extractor");
        let t = otsu_level(&img);
        let theirs_count = find_contours_with_threshold::<u32>(&img, t).len();
        let pgm = if opencv {
            match write_pgm(&px, w, h, &dir) {
                Ok(p) => Some(p),
                Err(e) => {
                    println!("(OpenCV not measured: {e})");
                    opencv = false;
                    None
                }
            }
        } else {
            None
        };

        let (mut ours, mut ours_fixed, mut theirs, mut cv) = (vec![], vec![], vec![], None);
        let round = Duration::from_millis(300);
        for _ in 0..ROUNDS {
            ours.extend(time(
                || {
                    let r = ex.extract(&px, w, h, w).expect("frame");
                    std::hint::black_box(r.selected());
                },
                round,
                400,
            ));
            ours_fixed.extend(time(
                || {
                    let r = ex_fixed.extract(&px, w, h, w).expect("frame");
                    std::hint::black_box(r.selected());
                },
                round,
                400,
            ));
            theirs.extend(time(
                || {
                    let t = otsu_level(&img);
                    std::hint::black_box(find_contours_with_threshold::<u32>(&img, t));
                },
                2 * round,
                100,
            ));
            if let Some(path) = &pgm {
                match time_opencv(path, round, 400) {
                    Ok(r) => {
                        let all: &mut OpenCv = cv.get_or_insert(OpenCv {
                            samples_ms: Vec::new(),
                            ..r
                        });
                        all.samples_ms.extend(r.samples_ms);
                    }
                    Err(e) => println!("(OpenCV at {w}x{h} failed: {e})"),
                }
            }
        }
        if let Some(path) = &pgm {
            let _ = std::fs::remove_file(path);
        }
        for s in [&mut ours, &mut ours_fixed, &mut theirs] {
            s.sort_by(f64::total_cmp);
        }
        let cv_stats = cv.as_mut().map(|cv| {
            cv.samples_ms.sort_by(f64::total_cmp);
            stats(&cv.samples_ms)
        });
        let (om, op, o0) = stats(&ours);
        let (fm, fp, f0) = stats(&ours_fixed);
        let (tm, tp, t0) = stats(&theirs);
        let vs_cv =
            |m: f64| cv_stats.map_or("-".to_string(), |(cm, _, _)| format!("{:.1}x", cm / m));
        println!("| {w}x{h} | ours: Otsu + Suzuki-Abe + moments + selection | {ours_t} | {ours_count} | {om:.3} | {op:.3} | {o0:.3} | {} | {:.1}x |", vs_cv(om), tm / om);
        println!("| {w}x{h} | ours, fixed threshold (no histogram) | {ours_t} | {ours_count} | {fm:.3} | {fp:.3} | {f0:.3} | {} | {:.1}x |", vs_cv(fm), tm / fm);
        println!("| {w}x{h} | imageproc 0.27: otsu_level + find_contours_with_threshold | {t} | {theirs_count} | {tm:.3} | {tp:.3} | {t0:.3} | {} | 1.0x |", vs_cv(tm));
        if let (Some(cv), Some((cm, cp, c0))) = (&cv, cv_stats) {
            println!("| {w}x{h} | OpenCV {}: threshold (Otsu) + findContours + moments | {} | {} | {cm:.3} | {cp:.3} | {c0:.3} | 1.0x | {:.1}x |", cv_version(), cv.threshold, cv.contours, tm / cm);
        }
    }
}

/// OpenCV's version string, or "?".
fn cv_version() -> String {
    Command::new("python3")
        .args(["-c", "import cv2; print(cv2.__version__)"])
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .filter(|v| !v.is_empty())
        .unwrap_or_else(|| "?".to_string())
}
