//! Grasp tracking on synthetic sequences: frames rendered by camera-ingest's renderer with
//! known camera poses, contours from contour-extraction, so the true image position of every
//! grasp point is known (the plane point of the first view, through each view's
//! `image_from_plane`). The object is the concave L-shaped bracket.

#![allow(clippy::unwrap_used)]

use camera_ingest::{look_at, Intrinsics, ObjectShape, RenderOptions, Renderer, Scene};
use contour_extraction::{ContourExtractor, ExtractorConfig, ObjectStatus};
use dexpipe_world::geometry::Homography;
use grasp_tracker::{
    BackAndForth, GraspKind, GraspTracker, HomographyFrom, Method, Point, Status, TrackerSettings,
};
use nalgebra::Isometry3;

const W: u32 = 640;
const H: u32 = 480;

/// One rendered view: the object's contour and the plane-to-image homography.
struct View {
    contour: Vec<Point>,
    image_from_plane: Homography,
}

/// Renders `poses`, the object replaced by `swap` from view `swap_at` on, and a dark bar over
/// the left `occlude` fraction of the object's image from view `occlude_at` on.
fn render(
    poses: &[Isometry3<f64>],
    swap: Option<(usize, ObjectShape)>,
    occlude: Option<(usize, f64)>,
) -> Vec<View> {
    render_object(ObjectShape::concave_example(), poses, swap, occlude)
}

/// [`render`] with `shape` for the bracket.
fn render_object(
    shape: ObjectShape,
    poses: &[Isometry3<f64>],
    swap: Option<(usize, ObjectShape)>,
    occlude: Option<(usize, f64)>,
) -> Vec<View> {
    let k = Intrinsics::from_horizontal_fov(W, H, 60f64.to_radians()).unwrap();
    let mut renderer = Renderer::new(k, RenderOptions::default()).unwrap();
    let mut extractor = ContourExtractor::new(ExtractorConfig::default()).unwrap();
    let mut frame = vec![0u8; (W * H) as usize];
    let mut scene = Scene {
        shape,
        ..Scene::default()
    };
    poses
        .iter()
        .enumerate()
        .map(|(i, pose)| {
            if let Some((at, shape)) = &swap {
                if i == *at {
                    scene.shape = shape.clone();
                }
            }
            let geometry = renderer
                .render_into(&scene, pose, i as u64, &mut frame, renderer.packed_layout())
                .unwrap();
            if let Some((at, fraction)) = occlude {
                if i >= at {
                    let visible = extractor_points(&mut extractor, &frame);
                    occlude_left(&mut frame, &visible, fraction);
                }
            }
            View {
                contour: extractor_points(&mut extractor, &frame),
                image_from_plane: geometry.image_from_plane,
            }
        })
        .collect()
}

fn extractor_points(extractor: &mut ContourExtractor, frame: &[u8]) -> Vec<Point> {
    let res = extractor
        .extract(frame, W as usize, H as usize, W as usize)
        .unwrap();
    match res.object() {
        ObjectStatus::Object(obj) => obj
            .points
            .iter()
            .map(|p| [f64::from(p.x), f64::from(p.y)])
            .collect(),
        ObjectStatus::NoObject => Vec::new(),
    }
}

/// Paints the background over the columns of the left `fraction` of the object's extent: an
/// occluder between the camera and the object.
fn occlude_left(frame: &mut [u8], contour: &[Point], fraction: f64) {
    let (lo, hi) = contour.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
        (lo.min(p[0]), hi.max(p[0]))
    });
    let x_end = (lo + fraction * (hi - lo)) as usize;
    for row in frame.chunks_mut(W as usize) {
        for px in &mut row[..x_end.min(W as usize)] {
            *px = 40;
        }
    }
}

/// The true positions of the first view's grasp points in view `k`.
fn truth(views: &[View], points: &[Point], k: usize) -> Vec<Point> {
    let plane_from_image = views[0].image_from_plane.inverse().unwrap();
    points
        .iter()
        .map(|&p| {
            let plane = plane_from_image.apply(p).unwrap();
            views[k].image_from_plane.apply(plane).unwrap()
        })
        .collect()
}

/// Image-plane translation, rotation about the optical axis and scale: the camera looks
/// straight down and moves, rolls and descends.
fn four_dof(n: usize) -> Vec<Isometry3<f64>> {
    (0..n)
        .map(|i| {
            let s = i as f64 / (n - 1) as f64;
            let (x, y, z) = (0.03 * s, -0.02 * s, 0.40 - 0.10 * s);
            look_at([x, y, z], [x, y, 0.0], 40f64.to_radians() * s).unwrap()
        })
        .collect()
}

/// Tilts up to 30 degrees about a changing direction, with a little roll and descent.
fn six_dof(n: usize) -> Vec<Isometry3<f64>> {
    (0..n)
        .map(|i| {
            let s = i as f64 / (n - 1) as f64;
            let tilt = 30f64.to_radians() * s;
            let azimuth = 20f64.to_radians() + 60f64.to_radians() * s;
            let d = 0.40 - 0.05 * s;
            let eye = [
                d * tilt.sin() * azimuth.cos(),
                d * tilt.sin() * azimuth.sin(),
                d * tilt.cos(),
            ];
            look_at(eye, [0.0, 0.0, 0.0], 15f64.to_radians() * s).unwrap()
        })
        .collect()
}

/// Mean and max of the per-point errors against the truth over views 1.., and the statuses.
struct Run {
    mean_px: f64,
    max_px: f64,
    /// The largest point error of each translated view, px.
    per_view_max_px: Vec<f64>,
    /// The kind of the grasp synthesised on the first view.
    kind: GraspKind,
    statuses: Vec<Status>,
}

fn run(method: Method, fingers: usize, views: &[View]) -> Run {
    run_with(TrackerSettings::new(method, fingers), views)
}

fn run_with(settings: TrackerSettings, views: &[View]) -> Run {
    let mut tracker = GraspTracker::new(settings).unwrap();
    let first = tracker.track(&views[0].contour);
    assert_eq!(first.status, Status::Synthesised, "{:?}", first.note);
    let grasp = first.grasp.unwrap();
    let (mut sum, mut count, mut max) = (0.0, 0usize, 0.0f64);
    let mut statuses = vec![first.status];
    let mut per_view_max_px = Vec::new();
    for (k, view) in views.iter().enumerate().skip(1) {
        let out = tracker.track(&view.contour);
        statuses.push(out.status);
        if out.status != Status::Translated {
            continue;
        }
        per_view_max_px.push(0.0f64);
        let points = out.grasp.unwrap();
        for (p, t) in points
            .points_px()
            .iter()
            .zip(truth(views, grasp.points_px(), k))
        {
            let e = (p[0] - t[0]).hypot(p[1] - t[1]);
            sum += e;
            count += 1;
            max = max.max(e);
            if let Some(m) = per_view_max_px.last_mut() {
                *m = m.max(e);
            }
        }
    }
    Run {
        mean_px: sum / count.max(1) as f64,
        max_px: max,
        per_view_max_px,
        kind: grasp.kind,
        statuses,
    }
}

fn resynthesised(statuses: &[Status]) -> Vec<usize> {
    statuses
        .iter()
        .enumerate()
        .skip(1)
        .filter(|(_, s)| **s != Status::Translated)
        .map(|(i, _)| i)
        .collect()
}

/// No view resynthesised, and the mean error within the bracket's bounds: 1.5 px for the
/// relative and RRP methods, 2 px for the homography.
fn assert_tracked(r: &Run, method: Method, what: &str) {
    assert!(
        resynthesised(&r.statuses).is_empty(),
        "{what} {method:?}: {:?}",
        r.statuses
    );
    let bound = if method == Method::Homography {
        2.0
    } else {
        1.5
    };
    assert!(
        r.mean_px < bound,
        "{what} {method:?}: mean {} px",
        r.mean_px
    );
}

#[test]
fn four_dof_motions_relative_and_rrp_within_1_5_px_of_the_truth() {
    let views = render(&four_dof(16), None, None);
    for fingers in [2, 3] {
        for method in [Method::Relative, Method::Rrp, Method::Homography] {
            let r = run(method, fingers, &views);
            println!(
                "4 DoF, {fingers} fingers, {:>10}: mean {:.2} px, max {:.2} px",
                method.name(),
                r.mean_px,
                r.max_px
            );
            assert_tracked(&r, method, &format!("4 DoF, {fingers} fingers"));
        }
    }
}

/// An object nothing can squeeze (a lopsided triangle at mu = 0.2: no two sides face each other)
/// with a slot cut into its base, 80 mm wide like the bracket: the synthesiser opens the two fingers
/// inside the slot (an expansion grasp), and every method tracks it through the 4 DoF motions
/// within the bracket's bounds, the analysis (closure with the fingers pushing apart) never
/// discarding it.
#[test]
fn an_expansion_grasp_in_a_slot_is_synthesised_and_tracked() {
    let shape = ObjectShape::Polygon(dexpipe_world::Polygon::notched_triangle());
    let views = render_object(shape, &four_dof(16), None, None);
    for method in [Method::Relative, Method::Rrp, Method::Homography] {
        let mut settings = TrackerSettings::new(method, 2);
        settings.synthesis.mu = 0.2;
        let r = run_with(settings, &views);
        println!(
            "notched triangle, 4 DoF, {:>10}: {:?} grasp, mean {:.2} px, max {:.2} px",
            method.name(),
            r.kind,
            r.mean_px,
            r.max_px
        );
        assert_eq!(r.kind, GraspKind::Expansion);
        assert_tracked(&r, method, "notched triangle");
    }
}

/// Silhouettes of real objects, drawn for these tests as polygons (mm, x right, y up): an
/// open-end spanner (a handle, a jaw with a slot: concave corners at the neck and in the jaw)
/// and a rabbit from the side (ears, legs, tail: many concavities and curvature peaks).
fn silhouettes() -> Vec<(&'static str, ObjectShape)> {
    let spanner: &[[f64; 2]] = &[
        [-4.0, 0.0],
        [-3.0, -3.0],
        [0.0, -5.0],
        [56.0, -5.0],
        [62.0, -13.0],
        [78.0, -14.0],
        [88.0, -7.0],
        [88.0, -4.5],
        [74.0, -4.5],
        [74.0, 4.5],
        [88.0, 4.5],
        [88.0, 7.0],
        [78.0, 14.0],
        [62.0, 13.0],
        [56.0, 5.0],
        [0.0, 5.0],
        [-3.0, 3.0],
    ];
    let rabbit: &[[f64; 2]] = &[
        [0.0, 12.0],
        [3.0, 18.0],
        [8.0, 24.0],
        [20.0, 30.0],
        [35.0, 32.0],
        [48.0, 30.0],
        [52.0, 34.0],
        [50.0, 44.0],
        [48.0, 58.0],
        [50.0, 62.0],
        [54.0, 58.0],
        [55.0, 45.0],
        [57.0, 46.0],
        [60.0, 60.0],
        [63.0, 61.0],
        [63.0, 56.0],
        [60.0, 44.0],
        [64.0, 40.0],
        [70.0, 34.0],
        [69.0, 30.0],
        [62.0, 27.0],
        [58.0, 24.0],
        [60.0, 16.0],
        [62.0, 4.0],
        [62.0, 0.0],
        [55.0, 0.0],
        [55.0, 8.0],
        [45.0, 10.0],
        [38.0, 6.0],
        [40.0, 0.0],
        [22.0, 0.0],
        [14.0, 4.0],
        [6.0, 6.0],
        [2.0, 8.0],
    ];
    [
        ("spanner", spanner, [42.0, 0.0]),
        ("rabbit", rabbit, [35.0, 20.0]),
    ]
    .into_iter()
    .map(|(name, mm, centre)| {
        let vertices_m = mm
            .iter()
            .map(|[x, y]| [(x - centre[0]) * 1e-3, (y - centre[1]) * 1e-3])
            .collect();
        let polygon = dexpipe_world::Polygon::new(vertices_m).unwrap();
        (name, ObjectShape::Polygon(polygon))
    })
    .collect()
}

/// Tracking real objects' silhouettes, not only the bracket's: under the 4 DoF motions (a few
/// degrees, a few per cent of scale and some pixels per view) no method loses the grasp, and
/// the mean errors stay within the bracket's bounds (1.5 px for relative and RRP, 2 px for the
/// homography); under the tilting (perspective) sequence the homography does the same. (With
/// the thesis's four curvature peaks the homography lost both: `HomographySettings::num_peaks`.)
#[test]
fn real_silhouettes_are_tracked_within_the_brackets_bounds() {
    for (name, shape) in silhouettes() {
        let four = render_object(shape.clone(), &four_dof(16), None, None);
        let six = render_object(shape, &six_dof(16), None, None);
        for fingers in [2, 3] {
            for (motion, views, method) in [
                ("4 DoF", &four, Method::Relative),
                ("4 DoF", &four, Method::Rrp),
                ("4 DoF", &four, Method::Homography),
                ("6 DoF", &six, Method::Homography),
            ] {
                let r = run(method, fingers, views);
                println!(
                    "{name}, {motion}, {fingers} fingers, {:>10}: mean {:.2} px, max {:.2} px, \
                     views not translated {:?}",
                    method.name(),
                    r.mean_px,
                    r.max_px,
                    resynthesised(&r.statuses)
                );
                assert_tracked(&r, method, &format!("{name}, {motion}, {fingers} fingers"));
            }
        }
    }
}

#[test]
fn six_dof_tilts_homography_within_2_px_of_the_truth() {
    let views = render(&six_dof(16), None, None);
    for fingers in [2, 3] {
        for method in [Method::Homography, Method::Relative, Method::Rrp] {
            let r = run(method, fingers, &views);
            println!(
                "6 DoF, {fingers} fingers, {:>10}: mean {:.2} px, max {:.2} px, views not translated {:?}",
                method.name(),
                r.mean_px,
                r.max_px,
                resynthesised(&r.statuses)
            );
            // Only the homography is invariant under tilts; the others are shown for contrast.
            if method == Method::Homography {
                assert!(resynthesised(&r.statuses).is_empty(), "{:?}", r.statuses);
                assert!(r.mean_px < 2.0, "mean {} px", r.mean_px);
            }
        }
    }
}

/// The homography from the previous view (thesis Fig. 3.14) beside the one from the synthesis
/// view, on the tilting sequence and the 4 DoF one. Both keep the grasp on every view; the
/// reference-view one stays within the homography's 2 px. The chained one drifts: each view's
/// error is carried into the next (the refinement pulls a point back onto the contour, not back
/// along it), so its error grows along the sequence (printed per view), which is why the
/// reference view is the default.
#[test]
fn the_consecutive_view_homography_keeps_the_grasp_and_its_errors_are_reported() {
    for (name, views) in [
        ("6 DoF", render(&six_dof(16), None, None)),
        ("4 DoF", render(&four_dof(16), None, None)),
    ] {
        for fingers in [2, 3] {
            let mut runs = Vec::new();
            for from in [HomographyFrom::ReferenceView, HomographyFrom::PreviousView] {
                let mut settings = TrackerSettings::new(Method::Homography, fingers);
                settings.homography_from = from;
                let r = run_with(settings, &views);
                println!(
                    "{name}, {fingers} fingers, from the {from:?}: mean {:.2} px, max {:.2} px, \
                     per view {:.1?}",
                    r.mean_px, r.max_px, r.per_view_max_px
                );
                assert!(
                    resynthesised(&r.statuses).is_empty(),
                    "{name} {from:?}: {:?}",
                    r.statuses
                );
                runs.push(r);
            }
            assert!(runs[0].mean_px < 2.0, "{name}: {}", runs[0].mean_px);
        }
    }
}

#[test]
fn back_and_forth_errors_of_every_method_like_table_3_7() {
    let four = render(&four_dof(6), None, None);
    let six = render(&six_dof(6), None, None);
    println!("Back-and-forth errors e_av / e_max, px (thesis Table 3.7), first view to view k");
    println!(
        "{:<18} {:>16} {:>16} {:>16}",
        "pair", "rrp", "relative", "homography"
    );
    for (name, views) in [("4 DoF", &four), ("6 DoF", &six)] {
        for k in [2, 5] {
            let mut row = format!("{:<18}", format!("{name}, 0 -> {k}"));
            for method in [Method::Rrp, Method::Relative, Method::Homography] {
                let settings = TrackerSettings::new(method, 2);
                let mut t = GraspTracker::new(settings.clone()).unwrap();
                let grasp = t.track(&views[0].contour).grasp.unwrap();
                let e = BackAndForth::of(&settings, &views[0].contour, &grasp, &views[k].contour)
                    .unwrap();
                assert!(e.e_av_px <= e.e_max_px && e.e_max_px.is_finite());
                if name == "4 DoF" || method == Method::Homography {
                    assert!(e.e_av_px < 3.0, "{name} {method:?}: {e:?}");
                }
                row += &format!(" {:>7.2} / {:>6.2}", e.e_av_px, e.e_max_px);
            }
            println!("{row}");
        }
    }
}

#[test]
fn a_swapped_or_occluded_object_triggers_resynthesis_and_a_clean_sequence_never_does() {
    let poses = four_dof(16);
    let clean = render(&poses, None, None);
    let swapped = render(
        &poses,
        Some((8, ObjectShape::thesis_ellipse(0.02, 256).unwrap())),
        None,
    );
    let occluded = render(&poses, None, Some((8, 0.45)));
    for method in [Method::Relative, Method::Rrp, Method::Homography] {
        let r = run(method, 2, &clean);
        assert!(
            resynthesised(&r.statuses).is_empty(),
            "clean, {method:?}: {:?}",
            r.statuses
        );
        for (name, views) in [("swapped", &swapped), ("occluded", &occluded)] {
            let statuses = run(method, 2, views).statuses;
            // Discarded on the third consecutive view with two failed criteria, and a new
            // grasp synthesised on the view that discards it.
            let again = statuses
                .iter()
                .skip(1)
                .position(|s| *s == Status::Synthesised);
            assert!(
                again.is_some_and(|i| (8..=11).contains(&(i + 1))),
                "{name}, {method:?}: {statuses:?}"
            );
            assert!(
                statuses[..8]
                    .iter()
                    .skip(1)
                    .all(|s| *s == Status::Translated),
                "{name}, {method:?}: {statuses:?}"
            );
        }
    }
}
