//! `dexpipe-tool regrasp`: the shortest regrasp sequence of slides and jumps (thesis sec. 1.4),
//! and the pictures of the grasp planner (all drawing code lives here).
//!
//! Input: the boundary as for `force-closure` (`points` + `normals`, or `polygon` [+ `samples`]),
//! `"mu"`, `"start"` and `"goal"` (`[i, j, k]`, 0-based, finger f on sample `[f]`), and optional
//! `"slide_cost"` and `"jump_cost"` (default 1). Output: `{"status", "message", "moves":
//! [{"contacts": [i, j, k], "finger", "move": "slide" | "jump", "from", "to"}], "cost", "start",
//! "goal"}`; `contacts` is the configuration after the move, so the last one is the goal. Status
//! is `ok`, `start_not_force_closure`, `goal_not_force_closure` or `unreachable`.
//! `--plot FILE.png` draws the object and the path; `--grid-plot FILE.png` the grid `I_K` for the
//! fixed contact `K = --grid-contact` (default: the start's third finger) with the path's cells
//! in that grid.

use std::path::{Path, PathBuf};

use crate::{read_problem, ToolError};
use grasp_planner::{
    Boundary, ForceClosureGrids, MoveCosts, MoveKind, RegraspPlan, RegraspPlanner,
};
use image::{Rgb, RgbImage};
use imageproc::drawing::{
    draw_filled_circle_mut, draw_filled_rect_mut, draw_hollow_circle_mut, draw_line_segment_mut,
};
use imageproc::rect::Rect;
use serde::Deserialize;
use serde_json::json;

use super::force_closure::{boundary_from_input, boundary_json};

#[derive(clap::Args)]
pub struct Args {
    /// The JSON problem file (`-` or absent: stdin).
    pub input: Option<PathBuf>,
    /// Draw the object with the regrasp path as PNG.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    /// Draw the force-closure grid I_K for the fixed contact K (--grid-contact) as PNG.
    #[arg(long, value_name = "FILE.png")]
    pub grid_plot: Option<PathBuf>,
    /// The fixed contact K (0-based) of --grid-plot; default: the start's third finger.
    #[arg(long, value_name = "K")]
    pub grid_contact: Option<usize>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Problem {
    points: Option<Vec<[f64; 2]>>,
    normals: Option<Vec<f64>>,
    polygon: Option<Vec<[f64; 2]>>,
    samples: Option<usize>,
    mu: f64,
    start: [usize; 3],
    goal: [usize; 3],
    #[serde(default = "unit")]
    slide_cost: f64,
    #[serde(default = "unit")]
    jump_cost: f64,
}

fn unit() -> f64 {
    1.0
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
    super::force_closure::friction_from_input(problem.mu)?;
    let n = boundary.len();
    for (name, grasp) in [("start", problem.start), ("goal", problem.goal)] {
        for (m, &i) in grasp.iter().enumerate() {
            if i >= n {
                return Err(ToolError::input(
                    format!("{name}[{m}]"),
                    format!("index {i} out of range 0..{n}"),
                ));
            }
        }
        if grasp[0] == grasp[1] || grasp[1] == grasp[2] || grasp[0] == grasp[2] {
            return Err(ToolError::input(
                name,
                "the three fingers must be on distinct samples",
            ));
        }
    }
    for (name, v) in [
        ("slide_cost", problem.slide_cost),
        ("jump_cost", problem.jump_cost),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(ToolError::input(name, "must be positive and finite"));
        }
    }
    let planner =
        RegraspPlanner::new(boundary, problem.mu).map_err(|e| ToolError::Failed(e.to_string()))?;
    let costs = MoveCosts {
        slide: problem.slide_cost,
        jump: problem.jump_cost,
    };
    let plan = planner
        .plan(problem.start, problem.goal, costs)
        .map_err(|e| ToolError::Failed(e.to_string()))?;
    if let Some(file) = &args.plot {
        draw_path_png(planner.boundary(), &plan, file)?;
    }
    if let Some(file) = &args.grid_plot {
        let k = args.grid_contact.unwrap_or(problem.start[2]);
        if k >= n {
            return Err(ToolError::Usage(format!(
                "--grid-contact {k} out of range 0..{n}"
            )));
        }
        // The path's configurations whose third finger is on k, as cells (i, j) of I_k.
        let cells: Vec<(usize, usize)> = std::iter::once(plan.start)
            .chain(plan.moves.iter().map(|m| m.contacts))
            .filter(|c| c[2] == k)
            .map(|c| (c[0], c[1]))
            .collect();
        draw_grid_png(planner.grids(), k, &cells, file)?;
    }
    let moves: Vec<serde_json::Value> = plan
        .moves
        .iter()
        .map(|m| {
            json!({
                "contacts": m.contacts,
                "finger": m.finger,
                "move": m.kind.as_str(),
                "from": m.from,
                "to": m.to,
            })
        })
        .collect();
    let mut out = json!({
        "status": plan.status.as_str(),
        "message": plan.status.message(),
        "start": plan.start,
        "goal": plan.goal,
        "moves": moves,
        "cost": plan.cost,
    });
    if from_polygon {
        out["boundary"] = boundary_json(planner.boundary());
    }
    Ok(out)
}

const WHITE: Rgb<u8> = Rgb([255, 255, 255]);
const BLACK: Rgb<u8> = Rgb([20, 20, 20]);
const GREY: Rgb<u8> = Rgb([150, 150, 150]);
const LIGHT: Rgb<u8> = Rgb([210, 210, 210]);
/// One colour per finger (0, 1, 2).
const FINGER: [Rgb<u8>; 3] = [Rgb([220, 40, 40]), Rgb([30, 150, 30]), Rgb([40, 80, 220])];

fn save(img: &RgbImage, file: &Path) -> Result<(), ToolError> {
    img.save(file)
        .map_err(|e| ToolError::Failed(format!("cannot write {}: {e}", file.display())))
}

/// Draws the grid `I_k` (thesis Fig. 1.4b): cell `(i, j)` (row `i` top to bottom, column `j`
/// left to right) white when `(p_i, p_j, p_k)` is force closure, dark otherwise; row and column
/// `k` are tinted, and `path` cells are marked in red.
pub fn draw_grid_png(
    grids: &ForceClosureGrids,
    k: usize,
    path: &[(usize, usize)],
    file: &Path,
) -> Result<(), ToolError> {
    let n = grids.len();
    let grid = grids
        .grid(k)
        .ok_or_else(|| ToolError::Usage(format!("fixed contact {k} out of range 0..{n}")))?;
    let cell = (640 / n.max(1)).clamp(2, 40) as u32;
    let side = cell * n as u32;
    let mut img = RgbImage::from_pixel(side + 1, side + 1, GREY);
    for i in 0..n {
        for j in 0..n {
            let fc = grid.get(i * n + j).copied().unwrap_or(false);
            let mut colour = if fc { WHITE } else { BLACK };
            if i == k || j == k {
                colour = if fc {
                    Rgb([255, 235, 190])
                } else {
                    Rgb([70, 50, 20])
                };
            }
            let inset = u32::from(cell >= 6);
            let rect = Rect::at(
                (j as u32 * cell + inset) as i32,
                (i as u32 * cell + inset) as i32,
            )
            .of_size(cell - inset, cell - inset);
            draw_filled_rect_mut(&mut img, rect, colour);
        }
    }
    for &(i, j) in path {
        if i < n && j < n {
            let c = (
                (j as u32 * cell + cell / 2) as i32,
                (i as u32 * cell + cell / 2) as i32,
            );
            draw_filled_circle_mut(&mut img, c, (cell as i32 / 3).max(1), FINGER[0]);
        }
    }
    save(&img, file)
}

/// Draws the object (boundary, samples, short inward normals), the start grasp (filled discs)
/// and the goal (rings) in the fingers' colours, and every move as a segment from the sample the
/// finger leaves to the one it reaches: solid for a slide, dashed for a jump.
pub fn draw_path_png(
    boundary: &Boundary,
    plan: &RegraspPlan,
    file: &Path,
) -> Result<(), ToolError> {
    const SIZE: u32 = 800;
    const MARGIN: f64 = 60.0;
    let pts = boundary.points_m();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in pts {
        for a in 0..2 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-12);
    let scale = (SIZE as f64 - 2.0 * MARGIN) / span;
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    // Object frame (y up) to image (y down).
    let to_px = |p: [f64; 2]| -> (f32, f32) {
        (
            (SIZE as f64 / 2.0 + (p[0] - centre[0]) * scale) as f32,
            (SIZE as f64 / 2.0 - (p[1] - centre[1]) * scale) as f32,
        )
    };
    let disc = |q: (f32, f32)| (q.0.round() as i32, q.1.round() as i32);
    let mut img = RgbImage::from_pixel(SIZE, SIZE, WHITE);
    let n = pts.len();
    for i in 0..n {
        draw_line_segment_mut(&mut img, to_px(pts[i]), to_px(pts[(i + 1) % n]), GREY);
        let t = boundary.normals_rad()[i];
        let tip = [
            pts[i][0] + 0.04 * span * t.cos(),
            pts[i][1] + 0.04 * span * t.sin(),
        ];
        draw_line_segment_mut(&mut img, to_px(pts[i]), to_px(tip), LIGHT);
        draw_filled_circle_mut(&mut img, disc(to_px(pts[i])), 2, GREY);
    }
    let at = |i: usize| pts.get(i).copied().unwrap_or([0.0, 0.0]);
    for m in &plan.moves {
        let colour = FINGER[m.finger.min(2)];
        let (a, b) = (to_px(at(m.from)), to_px(at(m.to)));
        match m.kind {
            MoveKind::Slide => {
                // Slides follow the boundary: thicken the short segment.
                for d in [-1.0f32, 0.0, 1.0] {
                    draw_line_segment_mut(&mut img, (a.0 + d, a.1), (b.0 + d, b.1), colour);
                    draw_line_segment_mut(&mut img, (a.0, a.1 + d), (b.0, b.1 + d), colour);
                }
            }
            MoveKind::Jump => {
                let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
                let dashes = (len / 12.0).ceil().max(1.0) as usize;
                for s in (0..dashes).step_by(2) {
                    let u0 = s as f32 / dashes as f32;
                    let u1 = ((s + 1) as f32 / dashes as f32).min(1.0);
                    let p0 = (a.0 + u0 * (b.0 - a.0), a.1 + u0 * (b.1 - a.1));
                    let p1 = (a.0 + u1 * (b.0 - a.0), a.1 + u1 * (b.1 - a.1));
                    draw_line_segment_mut(&mut img, p0, p1, colour);
                }
            }
        }
        draw_filled_circle_mut(&mut img, disc(b), 4, colour);
    }
    for (f, &colour) in FINGER.iter().enumerate() {
        draw_filled_circle_mut(&mut img, disc(to_px(at(plan.start[f]))), 9, colour);
        for r in [13, 14] {
            draw_hollow_circle_mut(&mut img, disc(to_px(at(plan.goal[f]))), r, colour);
        }
    }
    save(&img, file)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse_json;

    fn ellipse_problem(start: [usize; 3], goal: [usize; 3]) -> Problem {
        let b = Boundary::ellipse(1.0, 3.0, 40).expect("ellipse");
        Problem {
            points: Some(b.points_m().to_vec()),
            normals: Some(b.normals_rad().to_vec()),
            polygon: None,
            samples: None,
            mu: 0.3,
            start,
            goal,
            slide_cost: 1.0,
            jump_cost: 1.0,
        }
    }

    fn run_json(
        text: &str,
        plot: Option<PathBuf>,
        grid: Option<PathBuf>,
    ) -> Result<serde_json::Value, ToolError> {
        let dir = std::env::temp_dir().join(format!("dexpipe-regrasp-{}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| ToolError::Failed(e.to_string()))?;
        let file = dir.join(format!("p{}.json", text.len()));
        std::fs::write(&file, text).map_err(|e| ToolError::Failed(e.to_string()))?;
        run(Args {
            input: Some(file),
            plot,
            grid_plot: grid,
            grid_contact: None,
        })
    }

    fn to_text(p: &Problem) -> String {
        json!({
            "points": p.points, "normals": p.normals, "mu": p.mu,
            "start": p.start, "goal": p.goal, "slide_cost": p.slide_cost, "jump_cost": p.jump_cost,
        })
        .to_string()
    }

    #[test]
    fn example_1_answer_ends_at_the_goal_and_draws() {
        let text = to_text(&ellipse_problem([3, 0, 19], [17, 3, 21]));
        let dir = std::env::temp_dir();
        let plot = dir.join(format!("dexpipe-regrasp-path-{}.png", std::process::id()));
        let grid = dir.join(format!("dexpipe-regrasp-grid-{}.png", std::process::id()));
        let out = run_json(&text, Some(plot.clone()), Some(grid.clone())).expect("answer");
        assert_eq!(out["status"], "ok");
        let moves = out["moves"].as_array().expect("moves");
        assert!(!moves.is_empty() && moves.len() <= 9);
        assert_eq!(moves.last().expect("last")["contacts"], json!([17, 3, 21]));
        for m in moves {
            assert!(m["move"] == "slide" || m["move"] == "jump");
        }
        for f in [&plot, &grid] {
            let img = image::open(f).expect("a PNG was written").to_rgb8();
            assert!(img.width() > 100);
            let _ = std::fs::remove_file(f);
        }
    }

    #[test]
    fn not_force_closure_and_bad_input_are_reported() {
        let out = run_json(
            &to_text(&ellipse_problem([0, 1, 2], [17, 3, 21])),
            None,
            None,
        )
        .expect("answer");
        assert_eq!(out["status"], "start_not_force_closure");
        assert_eq!(out["moves"], json!([]));
        let err = run_json(
            &to_text(&ellipse_problem([0, 1, 40], [17, 3, 21])),
            None,
            None,
        )
        .expect_err("an error");
        assert!(
            matches!(&err, ToolError::Input { field, .. } if field == "start[2]"),
            "{err}"
        );
        let err = run_json(
            &to_text(&ellipse_problem([0, 0, 4], [17, 3, 21])),
            None,
            None,
        )
        .expect_err("an error");
        assert!(
            matches!(&err, ToolError::Input { field, .. } if field == "start"),
            "{err}"
        );
        let err = parse_json::<Problem>(
            r#"{"polygon": [[0,0],[1,0],[0,1]], "mu": 0.3, "start": [0,1], "goal": [0,1,2]}"#,
        )
        .expect_err("an error");
        assert!(
            matches!(&err, ToolError::Input { field, .. } if field == "start"),
            "{err}"
        );
        let err = parse_json::<Problem>(r#"{"polygon": [[0,0],[1,0],[0,1]], "mu": 0.3, "start": [0,1,2], "goal": [0,1,2], "extra": 1}"#)
            .expect_err("an error");
        assert!(err.to_string().contains("extra"), "{err}");
    }

    #[test]
    fn polygon_input_returns_its_boundary() {
        let text = r#"{"polygon": [[0,0],[2,0],[2,1],[0,1]], "samples": 24, "mu": 0.5,
                       "start": [2, 9, 16], "goal": [3, 9, 16]}"#;
        let out = run_json(text, None, None).expect("answer");
        assert_eq!(out["boundary"]["points"].as_array().map(Vec::len), Some(24));
        assert!(out["status"].is_string());
    }
}
