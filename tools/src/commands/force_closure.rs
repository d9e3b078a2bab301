//! `dexpipe-tool force-closure`: the exact three-contact force-closure test (thesis sec. 1.3) on
//! triples of boundary samples.
//!
//! Input: `{"points": [[x, y], ...], "normals": [theta, ...]}` (inward normal directions, rad) or
//! `{"polygon": [[x, y], ...], "samples": N}` (resampled to N points, default 40), plus `"mu"`
//! and `"triples": [[i, j, k], ...]` (0-based sample indices). Output:
//! `{"force_closure": [bool, ...]}` (one per triple) and, for a polygon, the resampled boundary.
//! `--grid-plot FILE.png --grid-contact K` also draws the grid `I_K` (thesis Fig. 1.4b).

use std::path::PathBuf;

use crate::{read_problem, ToolError};
use grasp_planner::{force_closure, Boundary, ForceClosureGrids, Friction};
use serde::Deserialize;
use serde_json::json;

#[derive(clap::Args)]
pub struct Args {
    /// The JSON problem file (`-` or absent: stdin).
    pub input: Option<PathBuf>,
    /// Draw the force-closure grid I_K for the fixed contact K (--grid-contact) as PNG.
    #[arg(long, value_name = "FILE.png")]
    pub grid_plot: Option<PathBuf>,
    /// The fixed contact K (0-based) of --grid-plot.
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub grid_contact: usize,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Problem {
    points: Option<Vec<[f64; 2]>>,
    normals: Option<Vec<f64>>,
    polygon: Option<Vec<[f64; 2]>>,
    samples: Option<usize>,
    mu: f64,
    triples: Vec<[usize; 3]>,
}

/// The boundary samples used when a polygon is given without `samples`.
pub const DEFAULT_SAMPLES: usize = 40;

/// Builds the boundary from `points` + `normals` or from `polygon` (+ `samples`).
pub fn boundary_from_input(
    points: Option<Vec<[f64; 2]>>,
    normals: Option<Vec<f64>>,
    polygon: Option<Vec<[f64; 2]>>,
    samples: Option<usize>,
) -> Result<Boundary, ToolError> {
    match (points, normals, polygon) {
        (Some(points), Some(normals), None) => {
            if samples.is_some() {
                return Err(ToolError::input("samples", "only used with `polygon`"));
            }
            if points.len() != normals.len() {
                return Err(ToolError::input(
                    "normals",
                    format!("{} normals for {} points", normals.len(), points.len()),
                ));
            }
            Boundary::new(points, normals).map_err(|e| ToolError::input("points", e.to_string()))
        }
        (None, None, Some(polygon)) => {
            Boundary::from_polygon(&polygon, samples.unwrap_or(DEFAULT_SAMPLES))
                .map_err(|e| ToolError::input("polygon", e.to_string()))
        }
        (Some(_), None, _) => Err(ToolError::input("normals", "required with `points`")),
        (None, Some(_), _) => Err(ToolError::input("points", "required with `normals`")),
        (None, None, None) => Err(ToolError::input(
            "<root>",
            "give the boundary as `points` and `normals`, or as `polygon`",
        )),
        (Some(_), Some(_), Some(_)) => Err(ToolError::input(
            "polygon",
            "give either `points` and `normals` or `polygon`, not both",
        )),
    }
}

/// The friction model, or an input error naming `mu`.
pub fn friction_from_input(mu: f64) -> Result<Friction, ToolError> {
    Friction::new(mu).map_err(|e| ToolError::input("mu", e.to_string()))
}

/// The boundary as JSON (`points`, `normals`).
pub fn boundary_json(b: &Boundary) -> serde_json::Value {
    json!({ "points": b.points_m(), "normals": b.normals_rad() })
}

pub fn run(args: Args) -> Result<serde_json::Value, ToolError> {
    let problem: Problem = read_problem(args.input.as_ref())?;
    let from_polygon = problem.polygon.is_some();
    let boundary = boundary_from_input(
        problem.points,
        problem.normals,
        problem.polygon,
        problem.samples,
    )?;
    let friction = friction_from_input(problem.mu)?;
    let n = boundary.len();
    let mut answers = Vec::with_capacity(problem.triples.len());
    for (t, triple) in problem.triples.iter().enumerate() {
        let mut contacts = Vec::with_capacity(3);
        for (m, &i) in triple.iter().enumerate() {
            let c = boundary.contact(i).ok_or_else(|| {
                ToolError::input(
                    format!("triples[{t}][{m}]"),
                    format!("index {i} out of range 0..{n}"),
                )
            })?;
            // Two fingers on one sample act as one contact.
            if !contacts.contains(&c) {
                contacts.push(c);
            }
        }
        answers.push(force_closure(&contacts, &friction));
    }
    if let Some(file) = &args.grid_plot {
        if args.grid_contact >= n {
            return Err(ToolError::Usage(format!(
                "--grid-contact {} out of range 0..{n}",
                args.grid_contact
            )));
        }
        let grids = ForceClosureGrids::compute(&boundary, &friction)
            .map_err(|e| ToolError::Failed(e.to_string()))?;
        super::regrasp::draw_grid_png(&grids, args.grid_contact, &[], file)?;
    }
    let mut out = json!({ "force_closure": answers });
    if from_polygon {
        out["boundary"] = boundary_json(&boundary);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_planner::force_closure_3;

    fn run_text(text: &str) -> Result<serde_json::Value, ToolError> {
        let file = std::env::temp_dir().join(format!(
            "dexpipe-force-closure-{}-{}.json",
            std::process::id(),
            text.len()
        ));
        std::fs::write(&file, text).map_err(|e| ToolError::Failed(e.to_string()))?;
        let out = run(Args {
            input: Some(file.clone()),
            grid_plot: None,
            grid_contact: 0,
        });
        let _ = std::fs::remove_file(file);
        out
    }

    #[test]
    fn one_answer_per_triple_as_the_library_decides() {
        let b = Boundary::ellipse(1.0, 3.0, 40).expect("ellipse");
        let f = Friction::new(0.3).expect("mu");
        let triples = [[3, 0, 19], [0, 1, 2], [17, 3, 21], [10, 20, 30]];
        let text = json!({
            "points": b.points_m(), "normals": b.normals_rad(), "mu": 0.3, "triples": triples,
        })
        .to_string();
        let out = run_text(&text).expect("answer");
        let expected: Vec<bool> = triples
            .iter()
            .map(|t| force_closure_3(&t.map(|i| b.contact(i).expect("in range")), &f))
            .collect();
        assert_eq!(out["force_closure"], json!(expected));
        assert_eq!(
            out["force_closure"],
            json!([true, false, true, expected[3]])
        );
        let err = run_text(&text.replace("[10,20,30]", "[10,20,40]")).expect_err("an error");
        assert!(
            matches!(&err, ToolError::Input { field, .. } if field == "triples[3][2]"),
            "{err}"
        );
        let err = run_text(r#"{"polygon": [[0,0],[1,0],[0,1]], "mu": -1, "triples": []}"#)
            .expect_err("an error");
        assert!(
            matches!(&err, ToolError::Input { field, .. } if field == "mu"),
            "{err}"
        );
    }
}
