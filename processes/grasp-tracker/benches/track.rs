//! Benchmark: translation plus analysis per frame, per method, on contours of about 300
//! points (the L bracket rendered at 640x480 from 0.5 m, two views 4-DoF apart, tracked
//! alternately so every call translates a real motion). The peer, measured in the same run on
//! the same contours, is what tracking saves: synthesising a new grasp on every frame.
//! Single-threaded; fixed inputs; prints a markdown table.

use std::hint::black_box;
use std::time::{Duration, Instant};

use camera_ingest::{look_at, Intrinsics, ObjectShape, RenderOptions, Renderer, Scene};
use contour_extraction::{ContourExtractor, ExtractorConfig, ObjectStatus};
use grasp_tracker::{
    ContourMoments, GraspTracker, Method, Point, Status, Synthesiser, TrackerSettings,
};

fn contours() -> Vec<Vec<Point>> {
    let k = Intrinsics::from_horizontal_fov(640, 480, 60f64.to_radians()).expect("intrinsics");
    let mut renderer = Renderer::new(k, RenderOptions::default()).expect("renderer");
    let mut extractor = ContourExtractor::new(ExtractorConfig::default()).expect("extractor");
    let scene = Scene {
        shape: ObjectShape::concave_example(),
        ..Scene::default()
    };
    let mut frame = vec![0u8; 640 * 480];
    [
        ([0.0, 0.0, 0.50], 0.0),
        ([0.004, -0.003, 0.49], 3f64.to_radians()),
    ]
    .iter()
    .map(|&(eye, roll)| {
        let pose = look_at(eye, [eye[0], eye[1], 0.0], roll).expect("pose");
        renderer
            .render_into(&scene, &pose, 0, &mut frame, renderer.packed_layout())
            .expect("render");
        let res = extractor.extract(&frame, 640, 480, 640).expect("extract");
        match res.object() {
            ObjectStatus::Object(obj) => obj
                .points
                .iter()
                .map(|p| [f64::from(p.x), f64::from(p.y)])
                .collect(),
            ObjectStatus::NoObject => panic!("no object rendered"),
        }
    })
    .collect()
}

fn time(reps: usize, mut f: impl FnMut()) -> Vec<Duration> {
    let mut out = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t = Instant::now();
        f();
        out.push(t.elapsed());
    }
    out.sort();
    out
}

fn row(name: &str, samples: &[Duration]) {
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    let median = samples[samples.len() / 2];
    let p99 = samples[((samples.len() as f64 * 0.99).ceil() as usize).clamp(1, samples.len()) - 1];
    println!(
        "| {name} | {} | {:.1} | {:.1} |",
        samples.len(),
        us(median),
        us(p99)
    );
}

fn main() {
    let views = contours();
    println!(
        "Contours of {} and {} points (640x480, L bracket from 0.5 m).\n",
        views[0].len(),
        views[1].len()
    );
    println!("| per frame | frames | median us | p99 us |");
    println!("|---|---|---|---|");
    for fingers in [2, 3] {
        for method in [Method::Relative, Method::Homography, Method::Rrp] {
            let mut tracker =
                GraspTracker::new(TrackerSettings::new(method, fingers)).expect("tracker");
            assert_eq!(tracker.track(&views[0]).status, Status::Synthesised);
            let mut k = 0;
            let samples = time(4000, || {
                k += 1;
                let out = tracker.track(&views[k % 2]);
                black_box(out);
            });
            row(
                &format!(
                    "{} fingers, {}: translation + analysis",
                    fingers,
                    method.name()
                ),
                &samples,
            );
        }
        // The peer: a new grasp on every frame.
        let settings = TrackerSettings::new(Method::Relative, fingers);
        let mut synthesiser = Synthesiser::new(settings.synthesis).expect("synthesiser");
        let reps = if fingers == 2 { 400 } else { 40 };
        let mut k = 0;
        let samples = time(reps, || {
            k += 1;
            let c = &views[k % 2];
            let m = ContourMoments::of(c).expect("moments");
            black_box(synthesiser.synthesise(c, &m).ok());
        });
        row(
            &format!("{fingers} fingers, peer: synthesis on every frame"),
            &samples,
        );
    }
}
