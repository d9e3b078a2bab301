//! `dexpipe-tool track --method relative|homography|rrp --fingers 2|3 <dir or files>`: grasp
//! tracking along an image sequence (thesis ch. 3, grasp-tracker's library code).
//!
//! Input: a directory of frames (PNG or JPEG, in name order), or two or more image files in
//! the order given. Each image is thresholded (Otsu) and its largest outer contour is the
//! object. The grasp is synthesised on the first frame and translated to every later one
//! with the grasp analysis of Algorithm 2 (so a discarded grasp is synthesised anew).
//! Output: `{"method", "fingers", "grasp": <the first frame's grasp description>, "frames":
//! [{"file", "status", "points": [[x, y], ...], "failed": [criteria], "e_av", "e_max"}],
//! "e_av", "e_max"}` in pixel coordinates (x right, y down). A frame's `e_av` and `e_max` are
//! the back-and-forth errors of sec. 3.5 between the first frame and it (the first frame's
//! grasp translated there and back); the top-level ones are their mean and maximum. A frame
//! whose image cannot be read has status `unreadable` and an `error`; one without an object
//! has status `lost`.

use std::path::{Path, PathBuf};

use camera_ingest::FileSource;
use contour_extraction::{ContourExtractor, ExtractorConfig, ObjectStatus, Polarity};
use dexpipe_tools::ToolError;
use grasp_tracker::{BackAndForth, Grasp, GraspTracker, Method, Point, Status, TrackerSettings};
use serde_json::{json, Value};

#[derive(clap::Args)]
pub struct Args {
    /// A directory of frames (in name order), or two or more image files.
    #[arg(required = true, value_name = "DIR or FILES")]
    pub inputs: Vec<PathBuf>,
    /// The translation method.
    /// The translation method: `relative`, `homography` or `rrp`.
    #[arg(long, default_value = "relative", value_parser = dexpipe_tools::parse_setting::<Method>)]
    pub method: Method,
    /// Fingers of the grasp: 2 or 3.
    #[arg(long, default_value_t = 2)]
    pub fingers: usize,
    /// Coulomb friction coefficient of the contacts.
    #[arg(long, default_value_t = 0.3)]
    pub mu: f64,
    /// Which side of the threshold the object is: `bright_object` or `dark_object`.
    #[arg(long, default_value = "bright_object", value_parser = dexpipe_tools::parse_setting::<Polarity>)]
    pub polarity: Polarity,
}

/// The frames named by the inputs, in order.
fn frames(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, ToolError> {
    let files = match inputs {
        [dir] if dir.is_dir() => FileSource::open(dir, false)
            .map_err(|e| ToolError::Usage(e.to_string()))?
            .files()
            .to_vec(),
        _ => inputs.to_vec(),
    };
    if files.len() < 2 {
        return Err(ToolError::Usage(format!(
            "{} frame(s): tracking needs at least two (a directory of frames or two or more files)",
            files.len()
        )));
    }
    Ok(files)
}

/// The object's contour in an image, or why there is none.
fn contour_of(extractor: &mut ContourExtractor, path: &Path) -> Result<Option<Vec<Point>>, String> {
    let grey = image::open(path)
        .map_err(|e| format!("cannot read {} as an image: {e}", path.display()))?
        .to_luma8();
    let (w, h) = (grey.width() as usize, grey.height() as usize);
    let result = extractor
        .extract(grey.as_raw(), w, h, w)
        .map_err(|e| e.to_string())?;
    Ok(match result.object() {
        ObjectStatus::Object(obj) => Some(
            obj.points
                .iter()
                .map(|p| [f64::from(p.x), f64::from(p.y)])
                .collect(),
        ),
        ObjectStatus::NoObject => None,
    })
}

fn status_name(status: Status) -> &'static str {
    match status {
        Status::Synthesised => "synthesised",
        Status::Translated => "translated",
        Status::Lost => "lost",
    }
}

pub fn run(args: Args) -> Result<Value, ToolError> {
    let method = args.method;
    if !(2..=3).contains(&args.fingers) {
        return Err(ToolError::Usage(format!(
            "--fingers must be 2 or 3, got {}",
            args.fingers
        )));
    }
    let mut settings = TrackerSettings::new(method, args.fingers);
    settings.synthesis.mu = args.mu;
    let mut tracker =
        GraspTracker::new(settings.clone()).map_err(|e| ToolError::Usage(e.to_string()))?;
    let files = frames(&args.inputs)?;
    let mut extractor = ContourExtractor::new(ExtractorConfig {
        polarity: args.polarity,
        ..ExtractorConfig::default()
    })
    .map_err(|e| ToolError::Usage(e.to_string()))?;

    let mut first: Option<(Vec<Point>, Grasp)> = None;
    let mut description = Value::Null;
    let mut out = Vec::with_capacity(files.len());
    let (mut e_sum, mut e_count, mut e_max) = (0.0, 0usize, 0.0f64);
    for file in &files {
        let name = file.display().to_string();
        let contour = match contour_of(&mut extractor, file) {
            Ok(Some(c)) => c,
            Ok(None) => {
                let r = tracker.track(&[]);
                out.push(json!({"file": name, "status": "lost", "points": [], "note": r.note}));
                continue;
            }
            Err(error) => {
                eprintln!("dexpipe-tool track: {error}; frame skipped");
                out.push(
                    json!({"file": name, "status": "unreadable", "points": [], "error": error}),
                );
                continue;
            }
        };
        let r = tracker.track(&contour);
        let points: Vec<Point> = r.grasp.map(|g| g.points_px().to_vec()).unwrap_or_default();
        let mut frame = json!({
            "file": name,
            "status": status_name(r.status),
            "points": points,
            "failed": r.verdict.failed_names(),
        });
        if let Some(note) = &r.note {
            frame["note"] = json!(note);
        }
        match &first {
            None => {
                if let (Status::Synthesised, Some(g)) = (r.status, r.grasp) {
                    description = serde_json::to_value(tracker.describe())
                        .map_err(|e| ToolError::Failed(e.to_string()))?;
                    first = Some((contour, g));
                }
            }
            Some((contour_0, grasp_0)) => {
                match BackAndForth::of(&settings, contour_0, grasp_0, &contour) {
                    Ok(e) => {
                        frame["e_av"] = json!(e.e_av_px);
                        frame["e_max"] = json!(e.e_max_px);
                        e_sum += e.e_av_px;
                        e_count += 1;
                        e_max = e_max.max(e.e_max_px);
                    }
                    Err(err) => frame["e_error"] = json!(err.to_string()),
                }
            }
        }
        out.push(frame);
    }
    if first.is_none() {
        return Err(ToolError::Failed(
            "no grasp could be synthesised on any frame".into(),
        ));
    }
    Ok(json!({
        "method": method.name(),
        "fingers": args.fingers,
        "grasp": description,
        "frames": out,
        "e_av": if e_count > 0 { json!(e_sum / e_count as f64) } else { Value::Null },
        "e_max": if e_count > 0 { json!(e_max) } else { Value::Null },
    }))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use camera_ingest::{look_at, Intrinsics, ObjectShape, RenderOptions, Renderer, Scene};

    /// Renders the L bracket from a camera rolling and descending, one PNG per view.
    fn frames(dir: &Path, n: usize) -> Vec<PathBuf> {
        let k = Intrinsics::from_horizontal_fov(640, 480, 60f64.to_radians()).unwrap();
        let mut r = Renderer::new(k, RenderOptions::default()).unwrap();
        let scene = Scene {
            shape: ObjectShape::concave_example(),
            ..Scene::default()
        };
        (0..n)
            .map(|i| {
                let s = i as f64 / n as f64;
                let pose = look_at(
                    [0.01 * s, 0.0, 0.4 - 0.05 * s],
                    [0.01 * s, 0.0, 0.0],
                    0.3 * s,
                )
                .unwrap();
                let mut px = vec![0u8; 640 * 480];
                r.render_into(&scene, &pose, 0, &mut px, r.packed_layout())
                    .unwrap();
                let path = dir.join(format!("frame_{i:02}.png"));
                image::GrayImage::from_raw(640, 480, px)
                    .unwrap()
                    .save(&path)
                    .unwrap();
                path
            })
            .collect()
    }

    fn args(inputs: Vec<PathBuf>, method: Method, fingers: usize) -> Args {
        Args {
            inputs,
            method,
            fingers,
            mu: 0.3,
            polarity: Polarity::BrightObject,
        }
    }

    #[test]
    fn a_directory_is_tracked_in_name_order_with_back_and_forth_errors() {
        let dir = std::env::temp_dir().join(format!("dexpipe_track_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let files = frames(&dir, 4);
        std::fs::write(dir.join("frame_02b.png"), b"not a png").unwrap();
        for (method, fingers) in [
            (Method::Relative, 2),
            (Method::Homography, 3),
            (Method::Rrp, 2),
        ] {
            let out = run(args(vec![dir.clone()], method, fingers)).unwrap();
            let frames = out["frames"].as_array().unwrap();
            assert_eq!(frames.len(), 5);
            assert_eq!(frames[0]["status"], "synthesised");
            assert_eq!(frames[0]["file"], files[0].display().to_string());
            assert_eq!(frames[3]["status"], "unreadable", "{}", frames[3]);
            for f in [&frames[1], &frames[2], &frames[4]] {
                assert_eq!(f["status"], "translated", "{f}");
                assert_eq!(f["points"].as_array().unwrap().len(), fingers);
                assert!(f["e_av"].as_f64().unwrap() <= f["e_max"].as_f64().unwrap());
            }
            assert!(out["e_max"].as_f64().unwrap() < 3.0, "{out}");
            assert!(out["grasp"]["location"].as_array().unwrap().len() == fingers);
        }
        // A pair of files in the order given.
        let pair = run(args(
            vec![files[3].clone(), files[0].clone()],
            Method::Relative,
            2,
        ))
        .unwrap();
        assert_eq!(pair["frames"][0]["file"], files[3].display().to_string());
        // Usage errors.
        assert!(matches!(
            run(args(vec![files[0].clone()], Method::Relative, 2)),
            Err(ToolError::Usage(_))
        ));
        assert!(matches!(
            run(args(files.clone(), Method::Relative, 5)),
            Err(ToolError::Usage(_))
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
