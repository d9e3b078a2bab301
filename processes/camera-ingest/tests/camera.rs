//! The synthetic camera, the renderer and the file source.

#![allow(clippy::unwrap_used)]

use camera_ingest::{
    image_from_plane, look_at, project, CameraError, CameraPoseSource, FileSource, FrameLayout,
    Intrinsics, Mask, ObjectShape, PlanarPose, Polygon, RenderOptions, Renderer, Scene,
    ScriptedPath, Waypoint,
};
use contour_extraction::{ContourExtractor, ExtractorConfig, ObjectStatus};
use nalgebra::{Isometry3, Point3, Vector3};
use proptest::prelude::*;

fn intrinsics(w: u32, h: u32) -> Intrinsics {
    Intrinsics::from_horizontal_fov(w, h, 60f64.to_radians()).unwrap()
}

fn no_aa() -> RenderOptions {
    RenderOptions {
        antialias_samples: 1,
        ..RenderOptions::default()
    }
}

/// Even-odd point-in-polygon with the same half-open rule as the scanline fill.
fn inside(poly: &[[f64; 2]], x: f64, y: f64) -> bool {
    let mut c = false;
    for i in 0..poly.len() {
        let [x0, y0] = poly[i];
        let [x1, y1] = poly[(i + 1) % poly.len()];
        let (top, bot) = if y0 < y1 { (y0, y1) } else { (y1, y0) };
        if y0 != y1 && top <= y && y < bot {
            let xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0);
            if x >= xc {
                c = !c;
            }
        }
    }
    c
}

#[test]
fn frame_sizes_are_validated() {
    assert!(Intrinsics::from_horizontal_fov(320, 240, 1.0).is_ok());
    assert!(Intrinsics::from_horizontal_fov(1920, 1080, 1.0).is_ok());
    assert!(Intrinsics::from_horizontal_fov(319, 240, 1.0).is_err());
    assert!(Intrinsics::from_horizontal_fov(1921, 1080, 1.0).is_err());
    assert!(Intrinsics::new(-1.0, 500.0, 100.0, 100.0, 640, 480).is_err());
    assert!(Intrinsics::new(500.0, 500.0, f64::NAN, 100.0, 640, 480).is_err());
}

#[test]
fn look_at_straight_down_sees_x_right_and_y_up() {
    let k = intrinsics(640, 480);
    let pose = look_at([0.0, 0.0, 0.5], [0.0, 0.0, 0.0], 0.0).unwrap();
    let c = project(&k, &pose, &Point3::origin()).unwrap();
    assert!((c[0] - k.cx_px).abs() < 1e-9 && (c[1] - k.cy_px).abs() < 1e-9);
    let px = project(&k, &pose, &Point3::new(0.1, 0.0, 0.0)).unwrap();
    let py = project(&k, &pose, &Point3::new(0.0, 0.1, 0.0)).unwrap();
    assert!(px[0] > c[0] && (px[1] - c[1]).abs() < 1e-9);
    assert!(py[1] < c[1] && (py[0] - c[0]).abs() < 1e-9);
    // f * 0.1 / 0.5 pixels away.
    assert!((px[0] - c[0] - k.fx_px * 0.2).abs() < 1e-9);
    // Behind the camera: nothing.
    assert!(project(&k, &pose, &Point3::new(0.0, 0.0, 1.0)).is_none());
    assert!(look_at([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.0).is_err());
    assert!(look_at([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.0).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn homography_equals_projection_and_depth(
        ex in -0.3f64..0.3, ey in -0.3f64..0.3, ez in 0.1f64..1.0,
        tx in -0.1f64..0.1, ty in -0.1f64..0.1, roll in -3.0f64..3.0,
        x in -0.2f64..0.2, y in -0.2f64..0.2,
    ) {
        let k = intrinsics(640, 480);
        let pose = look_at([ex, ey, ez], [tx, ty, 0.0], roll).unwrap();
        let h = image_from_plane(&k, &pose);
        let q = h.apply_homogeneous([x, y, 1.0]);
        let depth = pose.inverse_transform_point(&Point3::new(x, y, 0.0)).z;
        prop_assert!((q[2] - depth).abs() < 1e-12);
        if let Some([u, v]) = project(&k, &pose, &Point3::new(x, y, 0.0)) {
            prop_assert!((q[0] / q[2] - u).abs() < 1e-6 && (q[1] / q[2] - v).abs() < 1e-6);
        }
    }
}

#[test]
fn non_antialiased_fill_is_exactly_the_pixels_whose_centre_is_inside() {
    let k = intrinsics(320, 240);
    let pose = look_at([0.03, -0.02, 0.3], [0.0, 0.01, 0.0], 0.4).unwrap();
    let scene = Scene {
        shape: ObjectShape::concave_example(),
        plane_from_object: PlanarPose {
            x_m: 0.01,
            y_m: 0.0,
            yaw_rad: 0.7,
        },
    };
    let mut r = Renderer::new(k, no_aa()).unwrap();
    let layout = r.packed_layout();
    let mut frame = vec![0u8; 320 * 240];
    let geometry = r.render_into(&scene, &pose, 0, &mut frame, layout).unwrap();
    let ObjectShape::Polygon(poly) = &scene.shape else {
        unreachable!()
    };
    let h = geometry
        .image_from_plane
        .compose(&scene.plane_from_object.homography());
    let projected: Vec<[f64; 2]> = poly
        .vertices_m()
        .iter()
        .map(|v| {
            let q = h.apply_homogeneous([v[0], v[1], 1.0]);
            [q[0] / q[2], q[1] / q[2]]
        })
        .collect();
    let mut object_pixels = 0;
    for v in 0..240 {
        for u in 0..320 {
            let expected = if inside(&projected, u as f64, v as f64) {
                200
            } else {
                40
            };
            assert_eq!(frame[v * 320 + u], expected, "pixel ({u}, {v})");
            object_pixels += usize::from(expected == 200);
        }
    }
    assert!(
        object_pixels > 2000,
        "the object is visible: {object_pixels} px"
    );
}

#[test]
fn antialiased_coverage_sums_to_the_projected_area() {
    let k = intrinsics(640, 480);
    let pose = look_at([0.0, 0.0, 0.4], [0.0, 0.0, 0.0], 0.3).unwrap();
    let scene = Scene::default(); // thesis ellipse, s = 0.02 m
    let mut r = Renderer::new(k, RenderOptions::default()).unwrap();
    let mut frame = vec![0u8; 640 * 480];
    r.render_into(&scene, &pose, 0, &mut frame, r.packed_layout())
        .unwrap();
    let coverage: f64 = frame.iter().map(|&g| (f64::from(g) - 40.0) / 160.0).sum();
    // Straight down at 0.4 m: the ellipse's semi-axes 0.02 and 0.06 m scale by f / 0.4.
    let scale = k.fx_px / 0.4;
    let expected = std::f64::consts::PI * 0.02 * 0.06 * scale * scale;
    assert!(
        (coverage - expected).abs() < 2e-3 * expected,
        "{coverage} vs {expected}"
    );
    // Edge pixels are grey, not just 40 or 200.
    assert!(frame.iter().any(|&g| g > 60 && g < 180));
}

#[test]
fn rendered_ellipse_through_the_extractor() {
    for (w, h) in [(640u32, 480u32), (1920, 1080)] {
        let k = intrinsics(w, h);
        let pose = look_at([0.0, 0.0, 0.35], [0.0, 0.0, 0.0], 0.0).unwrap();
        let options = RenderOptions {
            noise_sigma_grey: 6.0,
            gradient: [0.2, -0.1],
            ..RenderOptions::default()
        };
        let mut r = Renderer::new(k, options).unwrap();
        let mut frame = vec![0u8; (w * h) as usize];
        r.render_into(&Scene::default(), &pose, 7, &mut frame, r.packed_layout())
            .unwrap();
        let mut ex = ContourExtractor::new(ExtractorConfig::default()).unwrap();
        let res = ex
            .extract(&frame, w as usize, h as usize, w as usize)
            .unwrap();
        let ObjectStatus::Object(obj) = res.object() else {
            panic!("no object at {w}x{h}")
        };
        let scale = k.fx_px / 0.35;
        let (a, b) = (0.02 * scale, 0.06 * scale);
        let area = std::f64::consts::PI * a * b;
        // The border polygon runs through pixel centres: about half a pixel inside.
        let inner = std::f64::consts::PI * (a - 0.5) * (b - 0.5);
        assert!(
            obj.moments.area_px2 > inner * 0.98 && obj.moments.area_px2 < area,
            "{} not in ({inner}, {area})",
            obj.moments.area_px2
        );
        let [cx, cy] = obj.moments.centroid_px;
        assert!((cx - k.cx_px).abs() < 0.3 && (cy - k.cy_px).abs() < 0.3);
        // The long axis (world y) is vertical in the image: +-pi/2.
        assert!((obj.principal_axis_rad.abs() - std::f64::consts::FRAC_PI_2).abs() < 0.01);
        // mu02 / mu20 = (b / a)^2 = 9 for an ellipse.
        let ratio = obj.moments.mu02_px4 / obj.moments.mu20_px4;
        assert!((ratio - 9.0).abs() < 0.3, "ratio {ratio}");
    }
}

#[test]
fn renders_in_place_into_a_strided_buffer_and_checks_the_layout() {
    let k = intrinsics(320, 240);
    let pose = look_at([0.0, 0.0, 0.3], [0.0, 0.0, 0.0], 0.0).unwrap();
    let mut r = Renderer::new(k, RenderOptions::default()).unwrap();
    let stride = 352;
    let mut buf = vec![0xEEu8; 239 * stride + 320];
    let before = buf.as_ptr();
    let layout = FrameLayout {
        width: 320,
        height: 240,
        stride,
    };
    r.render_into(&Scene::default(), &pose, 0, &mut buf, layout)
        .unwrap();
    assert_eq!(buf.as_ptr(), before);
    for v in 0..239 {
        assert!(buf[v * stride + 320..(v + 1) * stride]
            .iter()
            .all(|&b| b == 0xEE));
        assert!(buf[v * stride..v * stride + 320]
            .iter()
            .all(|&b| b == 40 || b != 0xEE));
    }
    let short = FrameLayout {
        width: 320,
        height: 240,
        stride: 319,
    };
    assert!(matches!(
        r.render_into(&Scene::default(), &pose, 0, &mut buf, short),
        Err(CameraError::Layout(_))
    ));
    let mut small = vec![0u8; 100];
    assert!(r
        .render_into(&Scene::default(), &pose, 0, &mut small, r.packed_layout())
        .is_err());
    let wrong = FrameLayout {
        width: 640,
        height: 480,
        stride: 640,
    };
    assert!(r
        .render_into(&Scene::default(), &pose, 0, &mut buf, wrong)
        .is_err());
}

#[test]
fn noise_is_deterministic_per_frame() {
    let k = intrinsics(320, 240);
    let pose = look_at([0.0, 0.0, 0.3], [0.0, 0.0, 0.0], 0.0).unwrap();
    let options = RenderOptions {
        noise_sigma_grey: 5.0,
        ..RenderOptions::default()
    };
    let mut r = Renderer::new(k, options).unwrap();
    let mut a = vec![0u8; 320 * 240];
    let mut b = vec![0u8; 320 * 240];
    let mut c = vec![0u8; 320 * 240];
    let l = r.packed_layout();
    r.render_into(&Scene::default(), &pose, 3, &mut a, l)
        .unwrap();
    r.render_into(&Scene::default(), &pose, 4, &mut c, l)
        .unwrap();
    r.render_into(&Scene::default(), &pose, 3, &mut b, l)
        .unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    let mut fresh = Renderer::new(k, options).unwrap();
    fresh
        .render_into(&Scene::default(), &pose, 3, &mut c, l)
        .unwrap();
    assert_eq!(a, c);
}

#[test]
fn camera_behind_or_too_close_to_the_plane_is_clipped_not_a_panic() {
    let k = intrinsics(320, 240);
    let mut r = Renderer::new(k, RenderOptions::default()).unwrap();
    let mut frame = vec![0u8; 320 * 240];
    let l = r.packed_layout();
    // Looking up, away from the plane: background only.
    let up = look_at([0.0, 0.0, 0.3], [0.0, 0.01, 1.0], 0.0).unwrap();
    r.render_into(&Scene::default(), &up, 0, &mut frame, l)
        .unwrap();
    assert!(frame.iter().all(|&g| g == 40));
    // Grazing, with the object crossing the near depth: renders something, no panic.
    let graze = look_at([0.0, -0.05, 0.005], [0.0, 1.0, 0.0], 0.0).unwrap();
    r.render_into(&Scene::default(), &graze, 0, &mut frame, l)
        .unwrap();
    assert!(frame.iter().any(|&g| g > 100));
    let nan = Isometry3::translation(f64::NAN, 0.0, 0.0);
    assert!(r
        .render_into(&Scene::default(), &nan, 0, &mut frame, l)
        .is_err());
}

#[test]
fn a_mask_renders_like_the_same_polygon() {
    // A 40 x 20 px mask at 1 mm per pixel: a 4 cm x 2 cm rectangle with a 1 cm square hole.
    let (mw, mh) = (40u32, 20u32);
    let mut grey = vec![255u8; (mw * mh) as usize];
    for r in 5..15 {
        for c in 15..25 {
            grey[(r * mw + c) as usize] = 0;
        }
    }
    let mask = Mask::from_grey(mw, mh, &grey, 0.001).unwrap();
    let k = intrinsics(640, 480);
    let pose = look_at([0.0, 0.0, 0.2], [0.0, 0.0, 0.0], 0.0).unwrap();
    let mut r = Renderer::new(k, RenderOptions::default()).unwrap();
    let l = r.packed_layout();
    let mut frame = vec![0u8; 640 * 480];
    let scene = Scene {
        shape: ObjectShape::Mask(mask),
        plane_from_object: PlanarPose::default(),
    };
    r.render_into(&scene, &pose, 0, &mut frame, l).unwrap();
    let coverage: f64 = frame.iter().map(|&g| (f64::from(g) - 40.0) / 160.0).sum();
    let scale = k.fx_px / 0.2;
    let expected = (0.04 * 0.02 - 0.01 * 0.01) * scale * scale;
    assert!(
        (coverage - expected).abs() < 0.01 * expected,
        "{coverage} vs {expected}"
    );
    // The hole is at the image centre: background there.
    assert_eq!(frame[240 * 640 + 320], 40);
    // Through the extractor: one outer border and one hole.
    let mut ex = ContourExtractor::new(ExtractorConfig::default()).unwrap();
    let res = ex.extract(&frame, 640, 480, 640).unwrap();
    assert_eq!(res.contours().len(), 2);

    // From a PNG file.
    let dir = std::env::temp_dir().join(format!("camera-ingest-mask-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("mask.png");
    image::GrayImage::from_raw(mw, mh, grey)
        .unwrap()
        .save(&path)
        .unwrap();
    let from_file = Mask::from_file(&path, 0.001).unwrap();
    assert!(from_file.contains(0.0, 0.008) && !from_file.contains(0.0, 0.0));
    assert!(Mask::from_file(&dir.join("missing.png"), 0.001).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn shapes_are_validated() {
    assert!(ObjectShape::thesis_ellipse(0.0, 40).is_err());
    assert!(ObjectShape::thesis_ellipse(0.02, 2).is_err());
    let ObjectShape::Polygon(p) = ObjectShape::thesis_ellipse(0.02, 4096).unwrap() else {
        panic!()
    };
    assert!((p.area_m2() - std::f64::consts::PI * 0.02 * 0.06).abs() < 1e-8);
    assert!(Polygon::new(vec![[0.0, 0.0], [1.0, 1.0]]).is_err());
    assert!(Polygon::new(vec![[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]).is_err());
    assert!(Polygon::new(vec![[0.0, 0.0], [1.0, f64::INFINITY], [2.0, 0.0]]).is_err());
    let ObjectShape::Polygon(l) = ObjectShape::concave_example() else {
        panic!()
    };
    assert!((l.area_m2() - (0.08 * 0.02 + 0.02 * 0.04)).abs() < 1e-12);
    assert!(Mask::from_grey(2, 2, &[0, 0, 0], 0.001).is_err());
    assert!(Mask::from_grey(2, 2, &[0, 0, 0, 0], 0.0).is_err());
    assert!(Renderer::new(
        intrinsics(320, 240),
        RenderOptions {
            antialias_samples: 0,
            ..RenderOptions::default()
        }
    )
    .is_err());
}

#[test]
fn scripted_path_interpolates_and_eye_in_hand_passes_the_plant_pose() {
    let path = ScriptedPath::default_approach();
    let k = intrinsics(640, 480);
    for t in [-1.0, 0.0, 1.5, 3.0, 6.0, 10.0] {
        let pose = path.world_from_camera_at(t).unwrap();
        let c = project(&k, &pose, &Point3::origin()).unwrap();
        assert!((c[0] - k.cx_px).abs() < 1e-6 && (c[1] - k.cy_px).abs() < 1e-6);
    }
    let [a, b] = [path.waypoints()[0], path.waypoints()[1]];
    let mid = path.world_from_camera_at(3.0).unwrap().translation.vector;
    for i in 0..3 {
        assert!((mid[i] - (a.eye_m[i] + b.eye_m[i]) / 2.0).abs() < 1e-12);
    }
    let end = path.world_from_camera_at(100.0).unwrap().translation.vector;
    assert!((end - Vector3::from(b.eye_m)).norm() < 1e-12);
    let bad = Waypoint { time_s: 0.0, ..a };
    assert!(ScriptedPath::new(vec![a, bad]).is_err());
    assert!(ScriptedPath::new(vec![]).is_err());

    let plant = look_at([0.1, 0.0, 0.3], [0.0, 0.0, 0.0], 0.0).unwrap();
    assert_eq!(
        CameraPoseSource::Plant
            .world_from_camera(0.0, Some(&plant))
            .unwrap(),
        Some(plant)
    );
    assert_eq!(
        CameraPoseSource::Plant
            .world_from_camera(0.0, None)
            .unwrap(),
        None
    );
    let scripted = CameraPoseSource::Scripted(path.clone());
    assert_eq!(
        scripted.world_from_camera(1.0, Some(&plant)).unwrap(),
        Some(path.world_from_camera_at(1.0).unwrap())
    );
}

#[test]
fn file_source_skips_a_corrupt_file_and_yields_the_others() {
    let dir = std::env::temp_dir().join(format!("camera-ingest-files-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for (name, value) in [("f000.png", 10u8), ("f002.PNG", 30), ("f003.jpg", 200)] {
        let img = image::GrayImage::from_pixel(8, 6, image::Luma([value]));
        let format = if name.ends_with(".jpg") {
            image::ImageFormat::Jpeg
        } else {
            image::ImageFormat::Png
        };
        img.save_with_format(dir.join(name), format).unwrap();
    }
    // An RGB frame: converted to grey.
    image::RgbImage::from_pixel(4, 4, image::Rgb([255, 255, 255]))
        .save(dir.join("f004.png"))
        .unwrap();
    std::fs::write(dir.join("f001.png"), b"\x89PNG\r\n\x1a\n not really").unwrap();
    std::fs::write(dir.join("notes.txt"), b"ignored").unwrap();

    let src = FileSource::open(&dir, false).unwrap();
    assert_eq!(src.files().len(), 5);
    let results: Vec<_> = src.collect();
    assert_eq!(results.len(), 5);
    let names: Vec<String> = results
        .iter()
        .map(|r| match r {
            Ok((n, _)) => n.clone(),
            Err(CameraError::Source { name, .. }) => format!("ERR {name}"),
            Err(e) => panic!("{e}"),
        })
        .collect();
    assert_eq!(
        names,
        [
            "f000.png",
            "ERR f001.png",
            "f002.PNG",
            "f003.jpg",
            "f004.png"
        ]
    );
    let Ok((_, img)) = &results[2] else { panic!() };
    assert_eq!(
        (img.width(), img.height(), img.get_pixel(3, 3).0[0]),
        (8, 6, 30)
    );
    let Ok((_, img)) = &results[4] else { panic!() };
    assert_eq!(img.get_pixel(0, 0).0[0], 255);
    assert!(results[1]
        .as_ref()
        .unwrap_err()
        .to_string()
        .contains("f001.png"));

    // Looping: goes round again, errors included.
    let looped: Vec<bool> = FileSource::open(&dir, true)
        .unwrap()
        .take(12)
        .map(|r| r.is_ok())
        .collect();
    assert_eq!(
        looped,
        [true, false, true, true, true, true, false, true, true, true, true, false]
    );

    // A looping directory of only broken files ends after one pass.
    let broken = dir.join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(broken.join("a.png"), b"x").unwrap();
    std::fs::write(broken.join("b.jpg"), b"y").unwrap();
    assert_eq!(FileSource::open(&broken, true).unwrap().count(), 2);
    assert!(FileSource::open(&dir.join("nope"), false).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}
