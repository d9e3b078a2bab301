//! `reproduce`: every table of the thesis this project reproduces, row by row: the thesis's
//! value, ours (computed now by the library code the pipeline runs), the difference and the
//! tolerance. The answer is Markdown (the text of `REPRODUCTION.md`), not JSON; the command
//! exits 1 when a row is outside its tolerance. A row whose thesis number is unusable (a typo,
//! an object given only as a picture, a time on another machine) says so instead of being left
//! out.
//!
//! The thesis's numbers live in the tables below (one table per thesis table); each group
//! function computes ours for its table once and pairs them with the thesis's.

use std::fmt::Write as _;

use contact_controller::control::Switching;
use contact_controller::design::{
    saturated_proof, Design, DesignChoices, DesignRequest, SaturatedProof,
};
use force_allocator::{Allocator, GraspMap, Method, ReducedProblem, Status};
use grasp_planner::{Boundary, MoveCosts, MoveKind, PlanStatus, RegraspPlanner};

use super::design_controller::run_design;
use super::simulate_contact::{simulate, Outcome, Problem as ContactProblem};
use crate::ToolError;

/// Command-line arguments (none: the command takes no input).
#[derive(clap::Args)]
pub struct Args {}

/// What the thesis prints for a row.
#[derive(Debug, Clone, PartialEq)]
pub enum Thesis {
    /// A number.
    Value(f64),
    /// Something that is not a number (a path, a claim).
    Text(String),
    /// The thesis's number cannot be compared, and why.
    Unusable(String),
}

/// What we compute for a row.
#[derive(Debug, Clone, PartialEq)]
pub enum Ours {
    /// A number.
    Value(f64),
    /// Something that is not a number.
    Text(String),
}

/// How close ours must be to the thesis's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tolerance {
    /// |ours - thesis| <= the value.
    Abs(f64),
    /// |ours - thesis| <= the value times |thesis|.
    Rel(f64),
    /// ours <= thesis (a count the thesis's method needed; ours must be no worse).
    AtMost,
    /// thesis / the value <= ours <= thesis * the value (counts of an iteration whose step
    /// rule and stopping test the thesis does not state).
    Factor(f64),
    /// ours == thesis exactly (counts, paths).
    Equal,
    /// Shown beside the thesis's, not compared (the thesis states no number to compare with).
    Reported,
}

/// One row of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The thesis table or section, e.g. `Table 4.1`.
    pub table: &'static str,
    /// What the row compares.
    pub quantity: String,
    /// The thesis's value.
    pub thesis: Thesis,
    /// Ours, or why it could not be computed.
    pub ours: Result<Ours, String>,
    /// The tolerance.
    pub tolerance: Tolerance,
}

/// The verdict on a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Within its tolerance.
    Within,
    /// Outside its tolerance (or ours could not be computed).
    Outside,
    /// The thesis's number is unusable.
    Unusable,
    /// Not compared.
    Reported,
}

impl Row {
    fn new(
        table: &'static str,
        quantity: impl Into<String>,
        thesis: Thesis,
        ours: Result<Ours, String>,
        tolerance: Tolerance,
    ) -> Self {
        Self {
            table,
            quantity: quantity.into(),
            thesis,
            ours,
            tolerance,
        }
    }

    /// ours - thesis, where both are numbers.
    pub fn difference(&self) -> Option<f64> {
        match (&self.thesis, &self.ours) {
            (Thesis::Value(t), Ok(Ours::Value(o))) => Some(o - t),
            _ => None,
        }
    }

    /// Whether the row is within its tolerance.
    pub fn verdict(&self) -> Verdict {
        let ours = match &self.ours {
            Ok(o) => o,
            Err(_) => return Verdict::Outside,
        };
        match (&self.thesis, self.tolerance) {
            (Thesis::Unusable(_), _) => Verdict::Unusable,
            (_, Tolerance::Reported) => Verdict::Reported,
            (Thesis::Value(t), tol) => {
                let Ours::Value(o) = ours else {
                    return Verdict::Outside;
                };
                let ok = o.is_finite()
                    && match tol {
                        Tolerance::Abs(e) => (o - t).abs() <= e,
                        Tolerance::Rel(e) => (o - t).abs() <= e * t.abs(),
                        Tolerance::AtMost => o <= t,
                        Tolerance::Factor(k) => o * k >= *t && *o <= t * k,
                        Tolerance::Equal => o == t,
                        Tolerance::Reported => true,
                    };
                if ok {
                    Verdict::Within
                } else {
                    Verdict::Outside
                }
            }
            (Thesis::Text(t), Tolerance::Equal) => match ours {
                Ours::Text(o) if o == t => Verdict::Within,
                _ => Verdict::Outside,
            },
            (Thesis::Text(_), _) => Verdict::Outside,
        }
    }
}

/// The whole report.
#[derive(Debug, Clone)]
pub struct Report {
    /// Every row, in thesis order.
    pub rows: Vec<Row>,
    /// The choices and findings behind the rows, one sentence each.
    pub notes: Vec<String>,
}

impl Report {
    /// Whether no row is outside its tolerance.
    pub fn all_within(&self) -> bool {
        self.rows.iter().all(|r| r.verdict() != Verdict::Outside)
    }

    /// The number of rows with each verdict: (within, outside, unusable, reported).
    pub fn counts(&self) -> (usize, usize, usize, usize) {
        let n = |v| self.rows.iter().filter(|r| r.verdict() == v).count();
        (
            n(Verdict::Within),
            n(Verdict::Outside),
            n(Verdict::Unusable),
            n(Verdict::Reported),
        )
    }

    /// The Markdown text (what `REPRODUCTION.md` holds).
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let (within, outside, unusable, reported) = self.counts();
        s.push_str("# The thesis, reproduced\n\n");
        s.push_str(
            "Generated by `dexpipe-tool reproduce` (do not edit: `cargo test -p dexpipe-tools \
             --test reproduce` checks that this file is its current output). Each row pairs a \
             number the thesis prints with ours, computed by the library code the pipeline \
             runs. Units are the thesis's (N, mm, s, unit mass in chapter 4).\n\n",
        );
        let _ = writeln!(
            s,
            "Summary: {} rows: {within} within tolerance, {outside} outside, {unusable} with an \
             unusable thesis number, {reported} reported beside the thesis without a \
             comparison.\n",
            self.rows.len()
        );
        s.push_str("| table | quantity | thesis | ours | difference | tolerance | verdict |\n");
        s.push_str("|---|---|---|---|---|---|---|\n");
        for r in &self.rows {
            let thesis = match &r.thesis {
                Thesis::Value(v) => num(*v),
                Thesis::Text(t) => t.clone(),
                Thesis::Unusable(why) => format!("unusable: {why}"),
            };
            let ours = match &r.ours {
                Ok(Ours::Value(v)) => num(*v),
                Ok(Ours::Text(t)) => t.clone(),
                Err(e) => format!("error: {e}"),
            };
            let difference = r.difference().map_or_else(|| "-".to_string(), num);
            let tolerance = match r.tolerance {
                Tolerance::Abs(e) => format!("± {}", num(e)),
                Tolerance::Rel(e) => format!("± {} %", num(100.0 * e)),
                Tolerance::AtMost => "≤ thesis".to_string(),
                Tolerance::Factor(k) => format!("within a factor {}", num(k)),
                Tolerance::Equal => "equal".to_string(),
                Tolerance::Reported => "not compared".to_string(),
            };
            let verdict = match r.verdict() {
                Verdict::Within => "ok",
                Verdict::Outside => "**OUTSIDE**",
                Verdict::Unusable => "thesis unusable",
                Verdict::Reported => "reported",
            };
            let _ = writeln!(
                s,
                "| {} | {} | {thesis} | {ours} | {difference} | {tolerance} | {verdict} |",
                r.table,
                cell(&r.quantity)
            );
        }
        s.push_str("\n## Notes\n\n");
        for n in &self.notes {
            let _ = writeln!(s, "- {n}");
        }
        s
    }
}

fn cell(text: &str) -> String {
    text.replace('|', "\\|")
}

/// A number with seven significant digits, trailing zeros dropped.
fn num(v: f64) -> String {
    if !v.is_finite() {
        return v.to_string();
    }
    if v == 0.0 {
        return "0".to_string();
    }
    let magnitude = v.abs().log10().floor() as i32;
    let decimals = (6 - magnitude).clamp(0, 12) as usize;
    let text = format!("{v:.decimals$}");
    let text = if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    };
    if text == "-0" {
        "0".to_string()
    } else {
        text
    }
}

/// Half a unit in the last digit of a number printed with `decimals` decimals.
fn printed(decimals: i32) -> f64 {
    0.5 * 10f64.powi(-decimals)
}

// ---------------------------------------------------------------------------------------------
// Chapter 1: Table 1.1 (Example 1, the ellipse) and Table 1.2.

/// Table 1.1, 1-based as printed: the configuration before each step and the moving finger.
const TABLE_1_1: [([usize; 3], usize, MoveKind); 9] = [
    ([4, 1, 20], 0, MoveKind::Jump),
    ([14, 1, 20], 1, MoveKind::Slide),
    ([14, 2, 20], 1, MoveKind::Slide),
    ([14, 3, 20], 1, MoveKind::Slide),
    ([14, 4, 20], 0, MoveKind::Slide),
    ([15, 4, 20], 0, MoveKind::Slide),
    ([16, 4, 20], 0, MoveKind::Slide),
    ([17, 4, 20], 0, MoveKind::Slide),
    ([18, 4, 20], 2, MoveKind::Jump),
];
const TABLE_1_1_GOAL: [usize; 3] = [18, 4, 22];

fn path_text(start: [usize; 3], steps: impl Iterator<Item = [usize; 3]>) -> String {
    let one = |g: [usize; 3]| format!("[{} {} {}]", g[0], g[1], g[2]);
    std::iter::once(one(start))
        .chain(steps.map(one))
        .collect::<Vec<_>>()
        .join(" → ")
}

fn table_1(rows: &mut Vec<Row>, notes: &mut Vec<String>) {
    const T: &str = "Table 1.1";
    let zero = |g: [usize; 3]| g.map(|i| i - 1);
    let one = |g: [usize; 3]| g.map(|i| i + 1);
    let planner = Boundary::ellipse(1.0, 3.0, 40)
        .and_then(|b| RegraspPlanner::new(b, 0.3))
        .map_err(|e| e.to_string());
    let start = TABLE_1_1[0].0;
    let thesis_path = path_text(
        start,
        TABLE_1_1
            .iter()
            .skip(1)
            .map(|s| s.0)
            .chain(std::iter::once(TABLE_1_1_GOAL)),
    );
    let thesis_jumps = TABLE_1_1.iter().filter(|s| s.2 == MoveKind::Jump).count();
    let plan = planner.clone().and_then(|p| {
        p.plan(zero(start), zero(TABLE_1_1_GOAL), MoveCosts::default())
            .map_err(|e| e.to_string())
            .and_then(|plan| {
                if plan.status == PlanStatus::Reached {
                    Ok(plan)
                } else {
                    Err(plan.status.message().to_string())
                }
            })
    });
    rows.push(Row::new(
        T,
        "moves, unit costs (Fig. 1.7: every force-closure arc weighs 1)",
        Thesis::Value(TABLE_1_1.len() as f64),
        plan.clone().map(|p| Ours::Value(p.moves.len() as f64)),
        Tolerance::AtMost,
    ));
    rows.push(Row::new(
        T,
        "jumps among the moves",
        Thesis::Value(thesis_jumps as f64),
        plan.clone().map(|p| {
            Ours::Value(p.moves.iter().filter(|m| m.kind == MoveKind::Jump).count() as f64)
        }),
        Tolerance::Reported,
    ));
    rows.push(Row::new(
        T,
        "path (1-based, finger i j k)",
        Thesis::Text(thesis_path),
        plan.clone()
            .map(|p| Ours::Text(path_text(start, p.moves.iter().map(|m| one(m.contacts))))),
        Tolerance::Reported,
    ));
    // The thesis's own sequence, move by move, under the planner's rules.
    let legal = planner.map(|p| {
        let mut legal = 0usize;
        for (k, step) in TABLE_1_1.iter().enumerate() {
            let to = TABLE_1_1.get(k + 1).map_or(TABLE_1_1_GOAL, |s| s.0);
            if p.legal_move(zero(step.0), zero(to), MoveCosts::default()) == Some(step.2) {
                legal += 1;
            }
        }
        Ours::Value(legal as f64)
    });
    rows.push(Row::new(
        T,
        "the thesis's moves that are legal (same kind) under the planner's rules",
        Thesis::Value(TABLE_1_1.len() as f64),
        legal,
        Tolerance::Equal,
    ));
    rows.push(Row::new(
        "Table 1.2",
        "regrasp sequence of Example 2 (concave object, N = 50)",
        Thesis::Unusable(
            "the object of Fig. 1.9 is given only as a picture; its 50 points are not listed"
                .into(),
        ),
        Ok(Ours::Text("-".into())),
        Tolerance::Reported,
    ));
    notes.push(
        "Table 1.1: the ellipse of Example 1 is `Boundary::ellipse(1, 3, 40)` (semi-axes 1 and \
         3, 40 samples; the thesis's points match it), mu = 0.3, unit move costs as in Fig. 1.7. \
         The planner's path is optimal under its rules (a slide to an adjacent sample, or a jump \
         anywhere while the two fingers that stay are a two-finger force-closure grasp); the \
         thesis's sequence is legal under them but longer."
            .into(),
    );
}

// ---------------------------------------------------------------------------------------------
// Chapter 2: Tables 2.1-2.3 (the grasp of eq. 2.54).

const SQRT3: f64 = 1.732_050_807_568_877_2;

/// The grasp map of eq. 2.54 (0.86, 1.73, 2.59 are sqrt(3)/2, sqrt(3), 1.5 sqrt(3)).
fn grasp_map_2_54() -> Result<GraspMap, String> {
    let h = SQRT3 / 2.0;
    let t = 1.5 * SQRT3;
    GraspMap::from_rows(&[
        vec![-h, 0.5, 0.0, 1.0, 0.0, 0.0, -h, 0.5, 0.0],
        vec![-0.5, -h, 0.0, 0.0, 1.0, 0.0, 0.5, h, 0.0],
        vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0],
        vec![0.0, 0.0, t, 0.0, 0.0, 0.0, 0.0, 0.0, -t],
        vec![0.0, 0.0, -0.5, 0.0, 0.0, 1.0, 0.0, 0.0, -0.5],
        vec![2.0, -SQRT3, 0.0, 0.0, -1.0, 0.0, -2.0, SQRT3, 0.0],
    ])
    .map_err(|e| e.to_string())
}

/// One column of Tables 2.1 / 2.2: faces m, the three contact forces, |f^c|, iterations.
struct ForceColumn {
    m: usize,
    forces: [[f64; 3]; 3],
    norm: f64,
    iterations: f64,
}

const WEIGHT_FORCES: [[f64; 3]; 3] = [
    [1.1111, 0.0, 0.3333],
    [1.9245, 0.0, 0.3333],
    [1.1111, 0.0, 0.3333],
];

const TABLE_2_1: [ForceColumn; 4] = [
    ForceColumn {
        m: 4,
        forces: WEIGHT_FORCES,
        norm: 2.5507,
        iterations: 143.0,
    },
    ForceColumn {
        m: 8,
        forces: WEIGHT_FORCES,
        norm: 2.5507,
        iterations: 32.0,
    },
    ForceColumn {
        m: 12,
        forces: WEIGHT_FORCES,
        norm: 2.5507,
        iterations: 55.0,
    },
    ForceColumn {
        m: 20,
        forces: WEIGHT_FORCES,
        norm: 2.5507,
        iterations: 72.0,
    },
];

const TABLE_2_2: [ForceColumn; 4] = [
    ForceColumn {
        m: 4,
        forces: [
            [5.2555, -1.0131, -0.5635],
            [10.1291, 0.2452, -2.3333],
            [7.0104, 0.0, -2.1031],
        ],
        norm: 13.8071,
        iterations: 276.0,
    },
    ForceColumn {
        m: 8,
        forces: [
            [4.8792, -1.2303, -0.5635],
            [9.9119, -0.1310, -2.3333],
            [7.0104, 0.0, -2.1031],
        ],
        norm: 13.5246,
        iterations: 148.0,
    },
    ForceColumn {
        m: 12,
        forces: [
            [4.7853, -1.2846, -0.5635],
            [9.8576, -0.2250, -2.3333],
            [7.0104, 0.0, -2.1031],
        ],
        norm: 13.4575,
        iterations: 243.0,
    },
    ForceColumn {
        m: 20,
        forces: [
            [4.2417, -1.1234, -0.5635],
            [9.2770, -1.1292, -2.3333],
            [7.3711, 0.6833, -2.1031],
        ],
        norm: 13.0988,
        iterations: 162.0,
    },
];

/// Table 2.3: (m, maximum iterations, average iterations, maximum time s, average time s).
const TABLE_2_3: [(usize, f64, f64, f64, f64); 2] = [
    (12, 4374.0, 104.0, 0.8512, 0.0219),
    (20, 4022.0, 135.0, 0.8013, 0.0317),
];

const MU_2: f64 = 0.3;

fn force_table(
    rows: &mut Vec<Row>,
    table: &'static str,
    wrench: [f64; 6],
    columns: &[ForceColumn],
    g: &Result<GraspMap, String>,
) {
    for col in columns {
        // The thesis's forces balance the wrench only to their own residual |G f + w|; ours
        // (KKT-exact) can differ from them by that much beyond the rounding.
        let thesis_residual = g
            .as_ref()
            .ok()
            .and_then(|g| g.wrench_of(&col.forces))
            .map_or(f64::NAN, |produced| {
                produced
                    .iter()
                    .zip(&wrench)
                    .map(|(p, w)| (p + w).abs())
                    .fold(0.0, f64::max)
            });
        let tolerance = Tolerance::Abs(printed(4) + thesis_residual);
        rows.push(Row::new(
            table,
            format!(
                "m = {}: the thesis's own equilibrium residual, largest |G f_thesis + w_ext|",
                col.m
            ),
            Thesis::Value(thesis_residual),
            Ok(Ours::Text("-".into())),
            Tolerance::Reported,
        ));
        let solved = g.clone().and_then(|g| {
            let problem =
                ReducedProblem::new(&g, MU_2, col.m, wrench).map_err(|e| e.to_string())?;
            let s = Allocator::new(Method::DualGradient)
                .solve_reduced(&problem)
                .map_err(|e| e.to_string())?;
            if s.status == Status::Optimal {
                Ok(s)
            } else {
                Err(format!("{:?}", s.status))
            }
        });
        rows.push(Row::new(
            table,
            format!("m = {}: |f^c|", col.m),
            Thesis::Value(col.norm),
            solved.clone().map(|s| Ours::Value(s.norm_n)),
            tolerance,
        ));
        rows.push(Row::new(
            table,
            format!(
                "m = {}: largest |f - f_thesis| over the 9 force components",
                col.m
            ),
            Thesis::Value(0.0),
            solved.clone().map(|s| {
                let worst = s
                    .forces_n
                    .iter()
                    .zip(&col.forces)
                    .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
                    .fold(0.0, f64::max);
                Ours::Value(worst)
            }),
            tolerance,
        ));
        rows.push(Row::new(
            table,
            format!("m = {}: iterations of Algorithm 1 (cold start)", col.m),
            Thesis::Value(col.iterations),
            solved.map(|s| Ours::Value(s.iterations as f64)),
            Tolerance::Reported,
        ));
    }
}

fn table_2(rows: &mut Vec<Row>, notes: &mut Vec<String>) {
    let g = grasp_map_2_54();
    force_table(
        rows,
        "Table 2.1",
        [0.0, 0.0, -1.0, 0.0, 0.0, 0.0],
        &TABLE_2_1,
        &g,
    );
    force_table(
        rows,
        "Table 2.2",
        [1.0, -2.0, 5.0, -4.0, 1.0, 2.0],
        &TABLE_2_2,
        &g,
    );
    const T: &str = "Table 2.3";
    for (m, max_it, avg_it, max_t, avg_t) in TABLE_2_3 {
        let runs = g.clone().and_then(|g| {
            let mut allocator = Allocator::new(Method::DualGradient);
            let mut iterations = Vec::with_capacity(100);
            for k in 0..100 {
                let theta = 2.0 * std::f64::consts::PI * f64::from(k) / 100.0;
                let wrench = [theta.sin(), -theta.cos(), 0.0, 0.0, 0.0, 0.0];
                let problem =
                    ReducedProblem::new(&g, MU_2, m, wrench).map_err(|e| e.to_string())?;
                let s = allocator
                    .solve_reduced(&problem)
                    .map_err(|e| e.to_string())?;
                if s.status != Status::Optimal {
                    return Err(format!("sample {k}: {:?}", s.status));
                }
                iterations.push(s.iterations);
            }
            Ok(iterations)
        });
        rows.push(Row::new(
            T,
            format!("m = {m}: maximum iterations"),
            Thesis::Value(max_it),
            runs.clone()
                .map(|it| Ours::Value(it.iter().copied().max().unwrap_or(0) as f64)),
            Tolerance::Factor(2.0),
        ));
        rows.push(Row::new(
            T,
            format!("m = {m}: average iterations"),
            Thesis::Value(avg_it),
            runs.map(|it| Ours::Value(it.iter().sum::<usize>() as f64 / it.len().max(1) as f64)),
            Tolerance::Factor(2.0),
        ));
        for (what, t) in [("maximum", max_t), ("average", avg_t)] {
            rows.push(Row::new(
                T,
                format!("m = {m}: {what} time per solve, s"),
                Thesis::Unusable(format!(
                    "{} s in Matlab 6.5 on a 1.6 GHz Pentium Centrino; times here depend on \
                     the machine (see `cargo bench -p force-allocator`)",
                    num(t)
                )),
                Ok(Ours::Text("-".into())),
                Tolerance::Reported,
            ));
        }
    }
    notes.push(format!(
        "Tables 2.1-2.3: the grasp of eq. 2.54, mu = {MU_2}, Algorithm 1 (the dual gradient \
         method) at its default tolerance; Table 2.3 turns the unit weight about z in 100 \
         samples (w_ext = [sin θ, -cos θ, 0, 0, 0, 0]), each solve warm-started from the \
         previous one as the thesis does. The thesis's step rule and stopping tolerance are not \
         stated, so the iteration counts of Tables 2.1 and 2.2 are reported, not compared, and \
         Table 2.3's are held to the same order (a factor 2). The thesis's forces are printed to \
         4 decimals and balance w_ext only to their own residual (its row), so ours (KKT-exact) \
         are held to half a unit of the 4th decimal plus that residual; the rounded grasp map \
         of eq. 2.54 as printed (0.86, 1.73, 2.59) moves the answers far beyond the printed digits, so the exact one \
         (sqrt(3)/2, sqrt(3), 1.5 sqrt(3)) is used."
    ));
}

// ---------------------------------------------------------------------------------------------
// Chapter 3: Table 3.7.

/// The L bracket's contour seen by a 640x480 camera, 60 deg wide, at `eye_m` looking straight
/// down with `roll_rad`: rendered by camera-ingest and extracted by contour-extraction, as the
/// pipeline does.
fn bracket_view(eye_m: [f64; 3], roll_rad: f64) -> Result<Vec<grasp_tracker::Point>, String> {
    use camera_ingest::{look_at, Intrinsics, ObjectShape, RenderOptions, Renderer, Scene};
    use contour_extraction::{ContourExtractor, ExtractorConfig, ObjectStatus};
    const W: u32 = 640;
    const H: u32 = 480;
    let k = Intrinsics::from_horizontal_fov(W, H, 60f64.to_radians()).map_err(|e| e.to_string())?;
    let mut renderer = Renderer::new(k, RenderOptions::default()).map_err(|e| e.to_string())?;
    let scene = Scene {
        shape: ObjectShape::concave_example(),
        ..Scene::default()
    };
    let pose = look_at(eye_m, [eye_m[0], eye_m[1], 0.0], roll_rad).map_err(|e| e.to_string())?;
    let mut frame = vec![0u8; (W * H) as usize];
    renderer
        .render_into(&scene, &pose, 0, &mut frame, renderer.packed_layout())
        .map_err(|e| e.to_string())?;
    let mut extractor =
        ContourExtractor::new(ExtractorConfig::default()).map_err(|e| e.to_string())?;
    let result = extractor
        .extract(&frame, W as usize, H as usize, W as usize)
        .map_err(|e| e.to_string())?;
    match result.object() {
        ObjectStatus::Object(obj) => Ok(obj
            .points
            .iter()
            .map(|p| [f64::from(p.x), f64::from(p.y)])
            .collect()),
        ObjectStatus::NoObject => Err("no object in the rendered view".into()),
    }
}

/// Table 3.7: the back-and-forth errors of sec. 3.5 (a grasp translated to another view and
/// back) of each translation method. The thesis's table lost its numbers (only its header is
/// printed) and its images are not available, so ours are reported beside it.
fn table_3_7(rows: &mut Vec<Row>, notes: &mut Vec<String>) {
    use grasp_tracker::{
        BackAndForth, GraspTracker, Method as TrackMethod, Status, TrackerSettings,
    };
    const T: &str = "Table 3.7";
    let unusable = || {
        Thesis::Unusable(
            "the table's numbers are not in the text (only its header survived), and its images \
             are not available"
                .into(),
        )
    };
    let views = bracket_view([0.0, 0.0, 0.40], 0.0)
        .and_then(|a| bracket_view([0.03, -0.02, 0.30], 40f64.to_radians()).map(|b| (a, b)));
    for fingers in [2, 3] {
        for method in [
            TrackMethod::Rrp,
            TrackMethod::Relative,
            TrackMethod::Homography,
        ] {
            let settings = TrackerSettings::new(method, fingers);
            let errors = views.clone().and_then(|(a, b)| {
                let mut tracker = GraspTracker::new(settings.clone()).map_err(|e| e.to_string())?;
                let first = tracker.track(&a);
                let grasp = match (first.status, first.grasp) {
                    (Status::Synthesised, Some(g)) => g,
                    _ => return Err(format!("no grasp synthesised: {:?}", first.note)),
                };
                BackAndForth::of(&settings, &a, &grasp, &b).map_err(|e| e.to_string())
            });
            for (what, value) in [
                ("e_av", errors.as_ref().map(|e| e.e_av_px)),
                ("e_max", errors.as_ref().map(|e| e.e_max_px)),
            ] {
                rows.push(Row::new(
                    T,
                    format!("{fingers} fingers, {}: {what}, px", method.name()),
                    unusable(),
                    value.map(Ours::Value).map_err(Clone::clone),
                    Tolerance::Reported,
                ));
            }
        }
    }
    notes.push(
        "Table 3.7: the L bracket (camera-ingest's concave example, 80 x 60 mm) rendered at \
         640x480 from 0.40 m straight above, and from 0.30 m, 36 mm aside and rolled 40 deg (the \
         first and last views of grasp-tracker's 4 DoF test sequence); the grasp synthesised on \
         the first view, translated to the second and back with each method (sec. 3.5's e_av and \
         e_max). They are small by design: for two fingers the relative method's are zero by \
         construction (both translations are the same similarity), so the errors against the true \
         grasp points, which the same test prints along its sequences (README, Grasp tracker), \
         are the measure of accuracy."
            .into(),
    );
}

// Chapter 4: Table 4.1, the runs of secs. 4.6 and 4.6.1.

/// Table 4.1 as printed: (k_c N/mm, x1^d mm, x2* mm/s, k_f), and the decimals x1^d and x2*
/// are printed with.
const TABLE_4_1: [(f64, f64, f64, f64, i32, i32); 8] = [
    (1.0, 14.55821, 16.1757, 430.0, 5, 4),
    (5.0, 4.1208, 9.8115, 80.0, 4, 4),
    (10.0, 0.2934, 0.9054, 16.0, 4, 4),
    (20.0, 0.4530, 1.3727, 20.0, 4, 4),
    (50.0, 0.0736, 0.2360, 8.0, 4, 4),
    (100.0, 0.0182, 0.0596, 4.0, 4, 4),
    (200.0, 0.0045, 0.0149, 2.0, 4, 4),
    (500.0, 0.0007, 0.0024, 0.8, 4, 4),
];

/// The printed k_c of Table 4.1 that is a typo, and the stiffness its other columns belong to
/// (Fig. 4.14's 25 N/mm).
const TABLE_4_1_TYPO: (f64, f64) = (10.0, 25.0);

/// Sec. 4.6: b_c = 0.3 N s/mm, f_c^d = 5 N, unit mass, in SI.
const BC_NS_PER_M: f64 = 300.0;
const MASS_KG: f64 = 1000.0;
const FORCE_SETPOINT_N: f64 = 5.0;

/// The thesis's free choices behind Table 4.1: p2/p1 = 1/400, k_p = 2 N/mm (per unit mass),
/// x1^d twice the lower bound of (4.8), not capped.
fn thesis_choices() -> DesignChoices {
    DesignChoices {
        p1: 1.0,
        p2: 1.0 / 400.0,
        kp_n_per_m: Some(2.0 * MASS_KG),
        x1d_factor: 2.0,
        x1d_capped: false,
        ..DesignChoices::default()
    }
}

fn thesis_design(kc_n_per_mm: f64) -> Result<Design, String> {
    let mut r = DesignRequest::new(kc_n_per_mm * 1e3, BC_NS_PER_M, MASS_KG, FORCE_SETPOINT_N);
    r.choices = thesis_choices();
    run_design(&r, "").map_err(|e| e.to_string())
}

fn table_4_1(rows: &mut Vec<Row>, notes: &mut Vec<String>) {
    const T: &str = "Table 4.1";
    for (kc, x1d, x2, kf, x1d_decimals, x2_decimals) in TABLE_4_1 {
        let typo = kc == TABLE_4_1_TYPO.0;
        let kc_used = if typo { TABLE_4_1_TYPO.1 } else { kc };
        let d = thesis_design(kc_used);
        let label = if typo {
            format!("k_c = {} (printed {})", num(kc_used), num(kc))
        } else {
            format!("k_c = {}", num(kc))
        };
        if typo {
            let at_printed = thesis_design(kc).map(|p| {
                format!(
                    "at {} N/mm the design gives x1^d = {} mm, x2* = {} mm/s, k_f = {}; at {} \
                     N/mm all three printed columns agree",
                    num(kc),
                    num(p.x1d_m * 1e3),
                    num(p.impact_velocity_max_m_per_s * 1e3),
                    num(p.kf),
                    num(kc_used)
                )
            });
            rows.push(Row::new(
                T,
                format!("{label}: k_c, N/mm"),
                Thesis::Unusable(match at_printed {
                    Ok(why) => format!("{} is a typo for {}: {why}", num(kc), num(kc_used)),
                    Err(e) => format!("{} is a typo for {}: {e}", num(kc), num(kc_used)),
                }),
                Ok(Ours::Value(kc_used)),
                Tolerance::Reported,
            ));
        } else {
            rows.push(Row::new(
                T,
                format!("{label}: k_c, N/mm (the design's input)"),
                Thesis::Value(kc),
                d.clone().map(|d| Ours::Value(d.request.kc_n_per_m * 1e-3)),
                Tolerance::Equal,
            ));
        }
        // x1^d and x2* are printed to 4 or 5 decimals; the thesis rounded its own arithmetic
        // to about 1e-5 relative (k_c = 1: 14.55821 against 14.558108).
        let printed_or_rel = |decimals: i32, v: f64| printed(decimals).max(1e-5 * v.abs());
        rows.push(Row::new(
            T,
            format!("{label}: x1^d, mm"),
            Thesis::Value(x1d),
            d.clone().map(|d| Ours::Value(d.x1d_m * 1e3)),
            Tolerance::Abs(printed_or_rel(x1d_decimals, x1d)),
        ));
        rows.push(Row::new(
            T,
            format!("{label}: x2*, mm/s"),
            Thesis::Value(x2),
            d.clone()
                .map(|d| Ours::Value(d.impact_velocity_max_m_per_s * 1e3)),
            Tolerance::Abs(printed_or_rel(x2_decimals, x2)),
        ));
        // k_f is any value inside its interval; the thesis prints the centre to two
        // significant figures.
        rows.push(Row::new(
            T,
            format!("{label}: k_f"),
            Thesis::Value(kf),
            d.map(|d| Ours::Value(d.kf)),
            Tolerance::Rel(0.01),
        ));
    }
    notes.push(format!(
        "Table 4.1: b_c = 0.3 N s/mm, f_c^d = 5 N, unit mass; the thesis's choices are p2/p1 = \
         1/400, k_p = 2 N/mm, x1^d = 2 times the lower bound of (4.8), not capped at x1^P <= \
         x1^F (`design.x1d_capped = false`), k_f the centre of its interval. The row printed \
         k_c = {} is the design at k_c = {} N/mm (the stiffness of Fig. 4.14): its k_f, x2* and \
         x1^d all match there and none matches at {}.",
        num(TABLE_4_1_TYPO.0),
        num(TABLE_4_1_TYPO.1),
        num(TABLE_4_1_TYPO.0)
    ));
}

/// A sec. 4.6 run in thesis units: k_c N/mm, start x1^0 mm, the force noise sigma N and the
/// position noise sigma mm, the detection filter on or off.
fn contact_run(
    kc_n_per_mm: f64,
    x0_mm: f64,
    sigma: f64,
    filter: bool,
    duration_s: f64,
) -> Result<Outcome, String> {
    let mut design = thesis_choices();
    design.detection_filter = filter;
    let p = ContactProblem {
        kc_n_per_m: kc_n_per_mm * 1e3,
        bc_ns_per_m: BC_NS_PER_M,
        mass_kg: MASS_KG,
        force_setpoint_n: FORCE_SETPOINT_N,
        x0_m: x0_mm * 1e-3,
        v0_m_per_s: 0.0,
        force_noise_sigma_n: sigma,
        position_noise_sigma_m: sigma * 1e-3,
        duration_s,
        dt_s: 1e-3,
        substeps: 10,
        seed: 7,
        switching: Switching::Hysteresis,
        contact: Default::default(),
        design,
        trajectory_points: 1,
    };
    simulate(&p).map_err(|e| e.to_string())
}

/// Fig. 4.10 (k_c = 10) and Fig. 4.14 (5, 25, 50 N/mm): from x1^0 = -1 mm at rest.
const FIGURE_RUNS: [(&str, f64, f64); 6] = [
    ("Fig. 4.10", 10.0, -1.0),
    ("Fig. 4.14", 5.0, -1.0),
    ("Fig. 4.14", 25.0, -1.0),
    ("Fig. 4.14", 50.0, -1.0),
    ("Sec. 4.6", 10.0, -15.0),
    ("Sec. 4.6", 10.0, -100.0),
];

/// Sec. 4.6.1's noise levels (force N and position mm alike).
const NOISE_SIGMAS: [f64; 4] = [0.01, 0.5, 1.0, 2.0];

fn contact_runs(rows: &mut Vec<Row>, notes: &mut Vec<String>) {
    for (table, kc, x0) in FIGURE_RUNS {
        let o = contact_run(kc, x0, 0.0, true, 15.0);
        let label = format!("k_c = {} N/mm from x1^0 = {} mm", num(kc), num(x0));
        rows.push(Row::new(
            table,
            format!("{label}: mode switches (q goes to 1 once and stays)"),
            Thesis::Value(1.0),
            o.clone().map(|o| Ours::Value(o.mode_switches as f64)),
            Tolerance::Equal,
        ));
        rows.push(Row::new(
            table,
            format!("{label}: bounces (contact lost after the first touch)"),
            Thesis::Value(0.0),
            o.clone().map(|o| Ours::Value(o.contact_losses as f64)),
            Tolerance::Equal,
        ));
        rows.push(Row::new(
            table,
            format!("{label}: impact velocity, mm/s (below x2*)"),
            match &o {
                Ok(o) => Thesis::Value(o.design.impact_velocity_max_m_per_s * 1e3),
                Err(e) => Thesis::Unusable(e.clone()),
            },
            o.clone().and_then(|o| {
                o.impact_velocity_m_per_s
                    .map(|v| Ours::Value(v * 1e3))
                    .ok_or_else(|| "no contact".to_string())
            }),
            Tolerance::AtMost,
        ));
        rows.push(Row::new(
            table,
            format!("{label}: final x1, mm (the rest point x1^F = f_c^d / k_c)"),
            Thesis::Value(FORCE_SETPOINT_N / kc),
            o.map(|o| Ours::Value(o.samples.last().map_or(f64::NAN, |s| s.x1_m) * 1e3)),
            Tolerance::Rel(1e-3),
        ));
    }
    // The set K of Theorem 4.5.1 along the starts at rest: under the critically damped
    // position controller the free-space speed on reaching the surface tends to
    // sqrt(k_p / m) x1^d from far away and stays below it, so when that is below x2* every start
    // at rest is in K.
    let k_at_rest = thesis_design(10.0).map(|d| {
        let limit = (d.kp_n_per_m / d.request.mass_kg).sqrt() * d.x1d_m * 1e3;
        let x2_star = d.impact_velocity_max_m_per_s * 1e3;
        (limit, x2_star)
    });
    rows.push(Row::new(
        "Sec. 4.6",
        "k_c = 10 N/mm: lowest start at rest in the set K, mm",
        Thesis::Unusable(match &k_at_rest {
            Ok((limit, x2_star)) => format!(
                "-15 depends on k_d, which the thesis does not state; with k_d = 2 sqrt(k_p m) \
                 the impact speed from any start at rest stays below sqrt(k_p / m) x1^d = {} \
                 mm/s {} x2* = {} mm/s",
                num(*limit),
                if limit < x2_star { "<" } else { ">=" },
                num(*x2_star)
            ),
            Err(e) => e.clone(),
        }),
        k_at_rest.map(|(limit, x2_star)| {
            Ours::Text(if limit < x2_star {
                "unbounded (every start at rest)".into()
            } else {
                "bounded".into()
            })
        }),
        Tolerance::Reported,
    ));
    for sigma in NOISE_SIGMAS {
        for filter in [true, false] {
            let o = contact_run(10.0, -1.0, sigma, filter, 10.0);
            let label = format!(
                "σ = {}, {}",
                num(sigma),
                if filter {
                    "filtered detection"
                } else {
                    "bare hysteresis"
                }
            );
            // The thesis shows only the trajectories: it states convergence without bouncing,
            // not a switch count.
            rows.push(Row::new(
                "Sec. 4.6.1",
                format!("{label}: mode switches"),
                Thesis::Text("not stated".into()),
                o.clone().map(|o| Ours::Value(o.mode_switches as f64)),
                Tolerance::Reported,
            ));
            rows.push(Row::new(
                "Sec. 4.6.1",
                format!("{label}: bounces (contact lost after the first touch)"),
                Thesis::Value(0.0),
                o.map(|o| Ours::Value(o.contact_losses as f64)),
                if filter {
                    Tolerance::Equal
                } else {
                    Tolerance::Reported
                },
            ));
        }
    }
    notes.push(
        "Figs. 4.10, 4.14 and sec. 4.6.1: the reduced finger (unit mass, Kelvin-Voigt contact, \
         b_c = 0.3 N s/mm) under the hybrid controller of Table 4.1's choices, 1 kHz control, 10 \
         integrator sub-steps, 15 s (10 s with noise). The thesis does not state the units of \
         its noise levels; they are taken as N on the force and mm on the position, seed 7. The \
         filtered detection low-passes the force for the switching decision only (time constant \
         from the noise, `design.detection_filter`); the bare hysteresis is the thesis's \
         controller on the raw force: its rows are reported beside the thesis's claim, not \
         compared."
            .into(),
    );
}

/// Sec. 4.7: the proof of Theorem 4.7.1 evaluated for the saturated design at k_c = 10 N/mm.
fn section_4_7(rows: &mut Vec<Row>, notes: &mut Vec<String>) {
    const T: &str = "Sec. 4.7";
    let proof = {
        let mut r = DesignRequest::new(10.0 * 1e3, BC_NS_PER_M, MASS_KG, FORCE_SETPOINT_N);
        r.choices = thesis_choices();
        r.choices.saturated = true;
        run_design(&r, "")
            .map_err(|e| e.to_string())
            .and_then(|d| saturated_proof(&d).map_err(|e| e.to_string()))
    };
    let quantity = |name: &str, f: &dyn Fn(&SaturatedProof) -> f64| {
        Row::new(
            T,
            format!("k_c = 10 N/mm, saturated: {name}"),
            Thesis::Text("not printed".into()),
            proof.clone().map(|p| Ours::Value(f(&p))),
            Tolerance::Reported,
        )
    };
    rows.push(quantity("theta_P", &|p| p.theta_p));
    rows.push(quantity("theta_F", &|p| p.theta_f));
    rows.push(quantity("radicand of a_P", &|p| p.radicands.0));
    rows.push(quantity("a_P", &|p| p.abc_position.0));
    rows.push(quantity("b_P", &|p| p.abc_position.1));
    rows.push(quantity("c_P", &|p| p.abc_position.2));
    // c3 vanishes identically (the note): its rounding residue, and w̄_F1 divided by it, are
    // not numbers worth printing.
    let c3_zero = proof
        .as_ref()
        .map(|p| p.c34.0.abs() <= 1e-9 * (p.k_force[0] * p.k_force[3]).abs())
        .unwrap_or(false);
    let text_or = |name: &str, text: &str, f: &dyn Fn(&SaturatedProof) -> f64| {
        if c3_zero {
            Row::new(
                T,
                format!("k_c = 10 N/mm, saturated: {name}"),
                Thesis::Text("not printed".into()),
                Ok(Ours::Text(text.into())),
                Tolerance::Reported,
            )
        } else {
            quantity(name, f)
        }
    };
    rows.push(text_or("c3", "0 (to rounding)", &|p| p.c34.0));
    rows.push(quantity("a_F", &|p| p.abc_force.0));
    rows.push(quantity("b_F", &|p| p.abc_force.1));
    rows.push(quantity("c_F", &|p| p.abc_force.2));
    rows.push(quantity("w̄_P1, mm", &|p| p.w_position_bar.0));
    rows.push(quantity("w̄_P2", &|p| p.w_position_bar.1));
    rows.push(text_or(
        "w̄_F1, mm",
        "unbounded (divided by c3 = 0)",
        &|p| p.w_force_bar.0,
    ));
    rows.push(quantity("w̄_F2", &|p| p.w_force_bar.1));
    rows.push(quantity(
        "gamma2 lower bound k_c (x1^d - w̄_P1), N",
        &|p| p.gamma2_interval_n.0,
    ));
    rows.push(quantity("gamma2 upper bound k_c x1^P, N", &|p| {
        p.gamma2_interval_n.1
    }));
    rows.push(text_or(
        "(4.35) gamma1 upper bound, N",
        "unbounded (w̄_F1 is)",
        &|p| p.gamma1_interval_n.1,
    ));
    rows.push(quantity("x2*, mm/s", &|p| p.impact_velocity_mm_per_s));
    rows.push(quantity("epsilon_max, mm", &|p| p.margin_max_mm));
    if let Ok(p) = &proof {
        for c in &p.checks {
            rows.push(Row::new(
                T,
                format!(
                    "k_c = 10 N/mm, saturated: {} {}",
                    c.constraint, c.description
                ),
                Thesis::Text("holds".into()),
                Ok(Ours::Text(format!(
                    "{}: {} {} {}",
                    if c.satisfied { "holds" } else { "fails" },
                    num(c.value),
                    c.relation,
                    num(c.bound)
                ))),
                Tolerance::Reported,
            ));
        }
    }
    notes.push(
        "Sec. 4.7: the proof of Theorem 4.7.1 evaluated as printed (`saturated_proof`), in the \
         thesis's units per unit mass, for Table 4.1's choices at k_c = 10 N/mm with the \
         default saturation levels (u_P = f_c^d, k = u_P / x2*, u_F = 2 f_c^d) and theta_P, \
         theta_F at half their upper bounds. The thesis prints no number for these, so they are \
         reported; a condition that fails says which of the thesis's inequalities the printed \
         construction does not meet here. Two do not hold for any design: c3 of Remark 4.7.4 \
         is identically 0 (k2F k3F = (k_c / b_c)^2 = k1F^2 and k4F = k1F - b_c make the \
         radicand of a_F equal k1F^2 b_c^2 and c3 = -k1F (k4F - k1F + b_c) = 0), so w̄_F1 \
         divides by zero and the interval (4.35) is unbounded; and here the radicand of a_P is \
         negative, so a_P, w̄_P1 and everything built on them (the gamma2 interval, x2*, \
         epsilon) are undefined (NaN). The saturated closed loop therefore still uses the \
         unsaturated design's thresholds."
            .into(),
    );
}

/// Every row and note.
pub fn report() -> Report {
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    table_1(&mut rows, &mut notes);
    table_2(&mut rows, &mut notes);
    table_3_7(&mut rows, &mut notes);
    table_4_1(&mut rows, &mut notes);
    contact_runs(&mut rows, &mut notes);
    section_4_7(&mut rows, &mut notes);
    Report { rows, notes }
}

/// Runs the command: the Markdown report and whether every row is within its tolerance.
pub fn run(_args: Args) -> Result<(String, bool), ToolError> {
    let r = report();
    Ok((r.markdown(), r.all_within()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verdicts() {
        let row = |thesis, ours, tolerance| Row::new("T", "q", thesis, ours, tolerance);
        let v = |x| Ok(Ours::Value(x));
        assert_eq!(
            row(Thesis::Value(1.0), v(1.04), Tolerance::Abs(0.05)).verdict(),
            Verdict::Within
        );
        assert_eq!(
            row(Thesis::Value(1.0), v(1.06), Tolerance::Abs(0.05)).verdict(),
            Verdict::Outside
        );
        assert_eq!(
            row(Thesis::Value(100.0), v(101.0), Tolerance::Rel(0.01)).verdict(),
            Verdict::Within
        );
        assert_eq!(
            row(Thesis::Value(9.0), v(10.0), Tolerance::AtMost).verdict(),
            Verdict::Outside
        );
        assert_eq!(
            row(Thesis::Value(9.0), v(f64::NAN), Tolerance::Abs(1.0)).verdict(),
            Verdict::Outside
        );
        assert_eq!(
            row(
                Thesis::Value(9.0),
                Err("failed".into()),
                Tolerance::Reported
            )
            .verdict(),
            Verdict::Outside
        );
        assert_eq!(
            row(Thesis::Unusable("typo".into()), v(3.0), Tolerance::Equal).verdict(),
            Verdict::Unusable
        );
        assert_eq!(
            row(
                Thesis::Text("a".into()),
                Ok(Ours::Text("b".into())),
                Tolerance::Equal
            )
            .verdict(),
            Verdict::Outside
        );
        let r = Report {
            rows: vec![row(Thesis::Value(1.0), v(2.0), Tolerance::Equal)],
            notes: vec![],
        };
        assert!(!r.all_within());
        assert!(r.markdown().contains("**OUTSIDE**"));
    }

    #[test]
    fn numbers_print_with_seven_significant_digits() {
        assert_eq!(num(14.558108108), "14.55811");
        assert_eq!(num(0.000720969), "0.000720969");
        assert_eq!(num(4374.0), "4374");
        assert_eq!(num(-0.0), "0");
        assert_eq!(num(0.5), "0.5");
    }
}
