//! `dexpipe-tool allocate`: minimum-norm contact forces (force-allocator, thesis ch. 2).
//!
//! Input: `{ grasp_map: 6 rows of 3n | contacts: [{position_m, normal, tangent1?, tangent2?}],
//! mu, faces, wrench, method?: "active_set" | "dual_gradient", tolerance?, max_iterations? }`
//! (`method` spelt as the allocator's settings spell it).
//! `wrench` is `w_ext` of eq. 2.5 (the forces satisfy `G f = -w_ext`). A contact given with 2D
//! `position_m` and `normal` is a planar contact (`tangent1` in the plane, `tangent2 = +z`);
//! with 3D vectors it needs both tangents.
//!
//! Output: `{ status, forces: n rows of [normal, t1, t2] | null, norm | null, iterations,
//! solve_ns, grasp_map_rank, method }`; `solve_ns` is the wall time of the library call.

use std::path::PathBuf;
use std::time::Instant;

use dexpipe_tools::{read_problem, ToolError};
use force_allocator::{Allocator, Contact, GraspMap, Method, Options, Status};
use serde::Deserialize;
use serde_json::json;

/// Minimum-norm contact forces balancing a wrench inside linearised friction cones.
#[derive(clap::Args)]
pub struct Args {
    /// JSON problem file (`-` or absent: stdin).
    pub input: Option<PathBuf>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Problem {
    #[serde(default)]
    grasp_map: Option<Vec<Vec<f64>>>,
    #[serde(default)]
    contacts: Option<Vec<ContactInput>>,
    mu: f64,
    faces: usize,
    wrench: [f64; 6],
    #[serde(default)]
    method: Method,
    #[serde(default)]
    tolerance: Option<f64>,
    #[serde(default)]
    max_iterations: Option<usize>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ContactInput {
    position_m: Vec<f64>,
    normal: Vec<f64>,
    #[serde(default)]
    tangent1: Option<Vec<f64>>,
    #[serde(default)]
    tangent2: Option<Vec<f64>>,
}

fn vec3(values: &[f64], field: &str) -> Result<[f64; 3], ToolError> {
    match values {
        [x, y, z] => Ok([*x, *y, *z]),
        _ => Err(ToolError::input(field, "expected 3 numbers")),
    }
}

fn contact(index: usize, c: &ContactInput) -> Result<Contact, ToolError> {
    let field = |name: &str| format!("contacts[{index}].{name}");
    let invalid = |e: force_allocator::AllocError| {
        ToolError::input(format!("contacts[{index}]"), e.to_string())
    };
    match (
        c.position_m.as_slice(),
        c.normal.as_slice(),
        &c.tangent1,
        &c.tangent2,
    ) {
        ([x, y], [nx, ny], None, None) => Contact::planar([*x, *y], [*nx, *ny]).map_err(invalid),
        (_, _, Some(t1), Some(t2)) => Contact::new(
            vec3(&c.position_m, &field("position_m"))?,
            vec3(&c.normal, &field("normal"))?,
            vec3(t1, &field("tangent1"))?,
            vec3(t2, &field("tangent2"))?,
        )
        .map_err(invalid),
        ([_, _], [_, _], _, _) => Err(ToolError::input(
            field("tangent1"),
            "a planar contact (2D position and normal) takes no tangents",
        )),
        _ => Err(ToolError::input(
            field("tangent1"),
            "a 3D contact needs position_m, normal, tangent1 and tangent2 (3 numbers each)",
        )),
    }
}

pub fn run(args: Args) -> Result<serde_json::Value, ToolError> {
    let problem: Problem = read_problem(args.input.as_ref())?;
    let grasp_map = match (&problem.grasp_map, &problem.contacts) {
        (Some(rows), None) => {
            GraspMap::from_rows(rows).map_err(|e| ToolError::input("grasp_map", e.to_string()))?
        }
        (None, Some(contacts)) => {
            let contacts = contacts
                .iter()
                .enumerate()
                .map(|(i, c)| contact(i, c))
                .collect::<Result<Vec<_>, _>>()?;
            GraspMap::from_contacts(&contacts)
                .map_err(|e| ToolError::input("contacts", e.to_string()))?
        }
        _ => {
            return Err(ToolError::input(
                "<root>",
                "give exactly one of `grasp_map` and `contacts`",
            ))
        }
    };
    if !(problem.mu.is_finite() && problem.mu > 0.0) {
        return Err(ToolError::input("mu", "a finite friction coefficient > 0"));
    }
    if !(force_allocator::MIN_FACES..=force_allocator::MAX_FACES).contains(&problem.faces) {
        return Err(ToolError::input(
            "faces",
            format!(
                "a number of faces in {}..={}",
                force_allocator::MIN_FACES,
                force_allocator::MAX_FACES
            ),
        ));
    }
    if !problem.wrench.iter().all(|v| v.is_finite()) {
        return Err(ToolError::input("wrench", "six finite numbers"));
    }
    let method = problem.method;
    let defaults = Options::default();
    let options = Options {
        tolerance: problem.tolerance.unwrap_or(defaults.tolerance),
        max_iterations: problem.max_iterations.unwrap_or(defaults.max_iterations),
    };
    let mut allocator = Allocator::with_options(method, options).map_err(|e| {
        let field = if problem.max_iterations == Some(0) {
            "max_iterations"
        } else {
            "tolerance"
        };
        ToolError::input(field, e.to_string())
    })?;

    let start = Instant::now();
    let result = allocator.solve_grasp_map(&grasp_map, problem.mu, problem.faces, problem.wrench);
    let solve_ns = start.elapsed().as_nanos() as u64;
    let solution = result.map_err(|e| ToolError::Failed(e.to_string()))?;

    let status = match solution.status {
        Status::Optimal => "optimal",
        Status::Infeasible => "infeasible",
        Status::RankDeficient => "rank-deficient",
        Status::IterationLimit => "iteration-limit",
    };
    let optimal = solution.status == Status::Optimal;
    Ok(json!({
        "status": status,
        "forces": if optimal { json!(solution.forces_n) } else { serde_json::Value::Null },
        "norm": if optimal { json!(solution.norm_n) } else { serde_json::Value::Null },
        "iterations": solution.iterations,
        "solve_ns": solve_ns,
        "grasp_map_rank": solution.grasp_map_rank,
        "method": method,
    }))
}
