//! `dexpipe-tool contours <image>`: threshold an image and follow every border (thesis ch. 3,
//! contour-extraction's library code).
//!
//! Input: an image file (PNG or JPEG; colour is converted to grey), or its bytes on stdin
//! (`-` or absent). Output: `{"threshold", "selected", "contours": [{"kind": "outer" | "hole",
//! "parent", "points": [[x, y], ...], "area", "centroid": [x, y], "mu20", "mu11", "mu02"}],
//! "width", "height"}`. Points are the border pixels in following order, integer pixel
//! coordinates (x right, y down); `parent` is the index of the enclosing border or null;
//! `selected` is the index of the object of interest (the largest outer contour of at least
//! `--min-area` px^2) or null ("no object"). Moments are those of the border polygon through
//! the pixel centres, in px^2 (area), px (centroid) and px^4.

use std::io::Read;
use std::path::PathBuf;

use contour_extraction::{
    BorderKind, ContourExtractor, ExtractorConfig, Polarity, Selection, ThresholdMode,
};
use dexpipe_tools::ToolError;
use serde_json::json;

#[derive(clap::Args)]
pub struct Args {
    /// The image file (`-` or absent: the image bytes on stdin).
    pub input: Option<PathBuf>,
    /// `otsu`, or a fixed grey level 0..=254 (low class 0..=t, high class t+1..=255).
    #[arg(long, default_value = "otsu")]
    pub threshold: String,
    /// Which side of the threshold the object is: `bright_object` or `dark_object`.
    #[arg(long, default_value = "bright_object", value_parser = dexpipe_tools::parse_setting::<Polarity>)]
    pub polarity: Polarity,
    /// Smallest area of an outer contour that can be selected, in px^2.
    #[arg(long, default_value_t = 16.0)]
    pub min_area: f64,
}

pub fn run(args: Args) -> Result<serde_json::Value, ToolError> {
    let threshold = match args.threshold.trim() {
        t if t.eq_ignore_ascii_case("otsu") => ThresholdMode::Otsu,
        t => ThresholdMode::Fixed(t.parse::<u8>().map_err(|_| {
            ToolError::Usage(format!(
                "--threshold must be `otsu` or a grey level 0..=255, got `{t}`"
            ))
        })?),
    };
    if !(args.min_area.is_finite() && args.min_area >= 0.0) {
        return Err(ToolError::Usage(format!(
            "--min-area must be finite and >= 0, got {}",
            args.min_area
        )));
    }
    let (bytes, name) = match &args.input {
        Some(path) if path.as_os_str() != "-" => (
            std::fs::read(path).map_err(|source| ToolError::Io {
                path: path.display().to_string(),
                source,
            })?,
            path.display().to_string(),
        ),
        _ => {
            let mut buf = Vec::new();
            std::io::stdin()
                .read_to_end(&mut buf)
                .map_err(|source| ToolError::Io {
                    path: "<stdin>".into(),
                    source,
                })?;
            (buf, "<stdin>".to_string())
        }
    };
    let grey = image::load_from_memory(&bytes)
        .map_err(|e| ToolError::Input {
            field: "<image>".into(),
            message: format!("cannot decode {name} as an image: {e}"),
        })?
        .to_luma8();
    let (width, height) = (grey.width() as usize, grey.height() as usize);
    let config = ExtractorConfig {
        threshold,
        polarity: args.polarity,
        selection: Selection::Largest,
        min_object_area_px2: args.min_area,
    };
    let mut extractor =
        ContourExtractor::new(config).map_err(|e| ToolError::Usage(e.to_string()))?;
    let result = extractor
        .extract(grey.as_raw(), width, height, width)
        .map_err(|e| ToolError::Input {
            field: "<image>".into(),
            message: e.to_string(),
        })?;
    let contours: Vec<serde_json::Value> = result
        .contours()
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let m = c.moments;
            json!({
                "kind": match c.kind { BorderKind::Outer => "outer", BorderKind::Hole => "hole" },
                "parent": c.parent,
                "points": result.points(k).iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
                "area": m.area_px2,
                "centroid": m.centroid_px,
                "mu20": m.mu20_px4,
                "mu11": m.mu11_px4,
                "mu02": m.mu02_px4,
            })
        })
        .collect();
    Ok(json!({
        "threshold": result.threshold(),
        "selected": result.selected(),
        "width": width,
        "height": height,
        "contours": contours,
    }))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn args(input: PathBuf) -> Args {
        Args {
            input: Some(input),
            threshold: "otsu".into(),
            polarity: Polarity::BrightObject,
            min_area: 16.0,
        }
    }

    #[test]
    fn a_ring_and_a_speck() {
        let dir =
            std::env::temp_dir().join(format!("dexpipe-tool-contours-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("ring.png");
        let mut img = image::GrayImage::from_pixel(40, 30, image::Luma([20]));
        for y in 5..25 {
            for x in 5..35 {
                let hole = (12..18).contains(&y) && (15..25).contains(&x);
                if !hole {
                    img.put_pixel(x, y, image::Luma([230]));
                }
            }
        }
        img.put_pixel(38, 2, image::Luma([230]));
        img.save(&path).unwrap();
        let out = run(args(path.clone())).unwrap();
        let c = out["contours"].as_array().unwrap();
        assert_eq!(c.len(), 3);
        // Raster order: the speck (row 2) first, then the ring (row 5) and its hole.
        assert_eq!(c[0]["points"], json!([[38, 2]]));
        assert_eq!(c[0]["area"], 0.0);
        assert_eq!(out["selected"], 1);
        assert_eq!(c[1]["kind"], "outer");
        assert_eq!(c[1]["parent"], serde_json::Value::Null);
        assert_eq!(c[1]["points"][0], json!([5, 5]));
        assert_eq!(c[1]["area"], 29.0 * 19.0);
        assert_eq!(c[1]["centroid"], json!([19.5, 14.5]));
        assert_eq!(c[1]["mu11"], 0.0);
        assert_eq!(c[2]["kind"], "hole");
        assert_eq!(c[2]["parent"], 1);
        let mut dark = args(path.clone());
        dark.polarity = Polarity::DarkObject;
        dark.threshold = "100".into();
        let out = run(dark).unwrap();
        assert_eq!(out["threshold"], 100);
        let mut bad = args(path);
        bad.threshold = "300".into();
        assert!(run(bad).is_err());
        assert!(run(args(dir.join("missing.png"))).is_err());
        std::fs::write(dir.join("bad.png"), b"nope").unwrap();
        assert!(matches!(
            run(args(dir.join("bad.png"))),
            Err(ToolError::Input { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
