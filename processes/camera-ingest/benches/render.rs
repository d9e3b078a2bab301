//! Render time per frame of the synthetic source, into a preallocated buffer (as into the
//! loaned sample). `cargo bench -p camera-ingest`

use std::time::{Duration, Instant};

use camera_ingest::{look_at, Intrinsics, ObjectShape, RenderOptions, Renderer, Scene};

fn main() {
    println!("| frame | object | anti-aliasing | noise | median ms | p99 ms |");
    println!("|---|---|---|---|---|---|");
    let pose = look_at([0.03, -0.02, 0.3], [0.0, 0.0, 0.0], 0.4).expect("pose");
    for (w, h) in [(640u32, 480u32), (1920, 1080)] {
        let k = Intrinsics::from_horizontal_fov(w, h, 60f64.to_radians()).expect("intrinsics");
        for (name, shape) in [
            ("thesis ellipse (512-gon)", ObjectShape::default()),
            ("concave L", ObjectShape::concave_example()),
        ] {
            for (aa, sigma) in [(1u32, 0.0), (4, 0.0), (4, 4.0)] {
                let options = RenderOptions {
                    antialias_samples: aa,
                    noise_sigma_grey: sigma,
                    gradient: [0.2, 0.0],
                    ..RenderOptions::default()
                };
                let mut r = Renderer::new(k, options).expect("renderer");
                let layout = r.packed_layout();
                let mut buf = vec![0u8; layout.stride * layout.height];
                let scene = Scene {
                    shape: shape.clone(),
                    ..Scene::default()
                };
                let mut seq = 0u64;
                let mut samples = Vec::new();
                let start = Instant::now();
                while samples.len() < 400
                    && (start.elapsed() < Duration::from_millis(700) || samples.len() < 10)
                {
                    let t = Instant::now();
                    r.render_into(&scene, &pose, seq, &mut buf, layout)
                        .expect("render");
                    samples.push(t.elapsed().as_secs_f64() * 1e3);
                    seq += 1;
                }
                std::hint::black_box(&buf);
                samples.sort_by(f64::total_cmp);
                let q = |p: f64| samples[((samples.len() as f64 - 1.0) * p).round() as usize];
                let aa_text = if aa == 1 {
                    "off".to_string()
                } else {
                    format!("{aa} sub-scanlines")
                };
                println!(
                    "| {w}x{h} | {name} | {aa_text} | sigma {sigma} | {:.3} | {:.3} |",
                    q(0.5),
                    q(0.99)
                );
            }
        }
    }
}
