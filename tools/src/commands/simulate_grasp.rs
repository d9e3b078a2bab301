//! `simulate-grasp`: a force-controlled planar grasp on the physical plant model
//! (plant-simulator's `grasp` module): does the object stay in the hand?
//!
//! Input: `{"shape": {"kind": "ellipse", "a_m", "b_m"} | {"kind": "polygon", "points_m": [[x, y],
//! ..]} (as `[world.object] shape` takes it), "mass_kg", "mu", "gravity_m_per_s2": [gx, gy],
//! "contacts": [{"point_m": [x, y], "normal": [nx, ny]}, ..], "normal_forces_n": [..],
//! "external_wrench"?: [fx, fy, tz], "duration_s"}`, in the object frame at t = 0 (origin at the
//! shape's own origin; normals inward and unit). The fingers start in contact and are regulated
//! to the given normal forces by the default hand's force controller (thesis eq. 4.6 with the
//! k_f that `design-controller` designs for the default `[hand]`); each finger is the default
//! hand's (mass, contact stiffness and damping), and a fingertip cannot pull on the object.
//!
//! Output: `{"verdict": "held" | "slipping" | "dropped", "max_displacement_m",
//! "max_rotation_rad", "first_slip_s": number | null}`, from the object's motion in the hand.
//! A point more than 1 mm off the boundary, a normal that is not unit or not inward, a
//! negative force, a non-positive mass or mu, or no contact: exit 2 with the field named.

use std::path::PathBuf;

use contact_controller::design::{design, DesignRequest};
use dexpipe_world::{ContactKind, Hand, Shape};
use plant_simulator::grasp::{
    simulate_grasp, ContactSpec, FingerParams, GraspError, GraspScenario, ObjectSpec, Pose2,
    Twist2, Verdict, WrenchSchedule,
};
use plant_simulator::ContactModel;
use serde::Deserialize;
use serde_json::{json, Value};

use crate::{read_problem, ToolError};

/// Command-line arguments.
#[derive(clap::Args)]
pub struct Args {
    /// JSON problem file (`-` or absent: stdin).
    pub input: Option<PathBuf>,
}

/// The force set-point the default controller is designed for, N (the thesis's 5 N); the
/// force gain does not depend on it.
const DESIGN_FORCE_N: f64 = 5.0;

/// Longest simulated time, s.
const MAX_DURATION_S: f64 = 60.0;

/// One finger's contact at t = 0.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ContactInput {
    point_m: [f64; 2],
    normal: [f64; 2],
}

/// The JSON problem.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Problem {
    shape: Shape,
    mass_kg: f64,
    mu: f64,
    gravity_m_per_s2: [f64; 2],
    contacts: Vec<ContactInput>,
    normal_forces_n: Vec<f64>,
    #[serde(default)]
    external_wrench: Option<[f64; 3]>,
    duration_s: f64,
}

/// The scenario of `p`, every input checked.
fn scenario(p: &Problem) -> Result<GraspScenario, ToolError> {
    let polygon = match p.shape.polygon() {
        Some(Ok(polygon)) => polygon,
        Some(Err(e)) => return Err(ToolError::input("shape", e.to_string())),
        None => {
            return Err(ToolError::input(
                "shape",
                "a mask has no polygon here: give an ellipse or a polygon",
            ))
        }
    };
    if p.contacts.is_empty() {
        return Err(ToolError::input("contacts", "at least one contact"));
    }
    if p.normal_forces_n.len() != p.contacts.len() {
        return Err(ToolError::input(
            "normal_forces_n",
            format!(
                "one force per contact: {} for {} contacts",
                p.normal_forces_n.len(),
                p.contacts.len()
            ),
        ));
    }
    if !(p.duration_s.is_finite() && p.duration_s > 0.0 && p.duration_s <= MAX_DURATION_S) {
        return Err(ToolError::input(
            "duration_s",
            format!("must be in (0, {MAX_DURATION_S}] s, got {}", p.duration_s),
        ));
    }
    let hand = Hand::default();
    let request = DesignRequest::new(
        hand.contact_stiffness_n_per_m,
        hand.contact_damping_ns_per_m,
        hand.finger_mass_kg,
        DESIGN_FORCE_N,
    );
    let force_gain = design(&request)
        .map_err(|e| ToolError::Failed(format!("the default hand's controller: {e}")))?
        .kf;
    let mut finger = FingerParams::thesis_default();
    finger.mass_kg = hand.finger_mass_kg;
    finger.contact = ContactModel {
        stiffness_n_per_m: hand.contact_stiffness_n_per_m,
        damping_ns_per_m: hand.contact_damping_ns_per_m,
        kind: ContactKind::Unilateral,
    };
    let object = ObjectSpec {
        vertices_m: polygon.vertices_m().to_vec(),
        mass_kg: p.mass_kg,
        world_from_object: Pose2::identity(),
        twist: Twist2::default(),
    };
    let contacts = p
        .contacts
        .iter()
        .zip(&p.normal_forces_n)
        .map(|(c, &f)| ContactSpec {
            point_m: c.point_m,
            inward_normal: c.normal,
            normal_force_n: f,
        })
        .collect();
    let mut scenario = GraspScenario::new(object, contacts);
    scenario.friction_coefficient = p.mu;
    scenario.gravity_m_per_s2 = p.gravity_m_per_s2;
    scenario.finger = finger;
    scenario.force_gain = force_gain;
    scenario.duration_s = p.duration_s;
    scenario.period_s = hand.control_period_s;
    if let Some(w) = p.external_wrench {
        scenario.external_wrench = WrenchSchedule::constant(w)
            .map_err(|e| ToolError::input("external_wrench", e.to_string()))?;
    }
    Ok(scenario)
}

/// The JSON field a library error is about.
fn field_of(e: &GraspError) -> String {
    match e {
        GraspError::InvalidPolygon { .. } => "shape".into(),
        GraspError::PointOffBoundary { contact, .. }
        | GraspError::NormalNotUnit { contact, .. }
        | GraspError::NormalNotInward { contact, .. } => format!("contacts[{contact}]"),
        GraspError::NegativeForce { contact, .. } => format!("normal_forces_n[{contact}]"),
        GraspError::NoContacts => "contacts".into(),
        GraspError::TooManyFingers { .. } => "contacts".into(),
        GraspError::InvalidParameter { field, .. } => match field.as_str() {
            "friction_coefficient" => "mu".into(),
            f if f.contains("mass_kg") && !f.contains("finger") => "mass_kg".into(),
            f if f.contains("gravity") => "gravity_m_per_s2".into(),
            other => other.to_string(),
        },
        _ => "<root>".into(),
    }
}

/// Runs the command.
pub fn run(args: Args) -> Result<Value, ToolError> {
    let p: Problem = read_problem(args.input.as_ref())?;
    solve(&p)
}

fn solve(p: &Problem) -> Result<Value, ToolError> {
    let scenario = scenario(p)?;
    let outcome = simulate_grasp(&scenario).map_err(|e| match e {
        GraspError::Diverged { .. } => ToolError::Failed(e.to_string()),
        other => ToolError::input(field_of(&other), other.to_string()),
    })?;
    Ok(json!({
        "verdict": match outcome.verdict {
            Verdict::Free => "free",
            Verdict::Held => "held",
            Verdict::Slipping => "slipping",
            Verdict::Dropped => "dropped",
        },
        "max_displacement_m": outcome.max_displacement_m,
        "max_rotation_rad": outcome.max_rotation_rad,
        "first_slip_s": outcome.first_slip_s,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse_json;

    /// Two antipodal fingers on the sides of a 4 x 2 cm box, gravity along the sides, 0.1 kg,
    /// mu = 0.5: the slip threshold is m g / (2 mu) = 0.981 N per finger.
    fn box_problem(force_n: f64) -> String {
        format!(
            r#"{{"shape": {{"kind": "polygon", "points_m": [[-0.02, -0.01], [0.02, -0.01], [0.02, 0.01], [-0.02, 0.01]]}},
               "mass_kg": 0.1, "mu": 0.5, "gravity_m_per_s2": [0.0, -9.81],
               "contacts": [{{"point_m": [-0.02, 0.0], "normal": [1.0, 0.0]}}, {{"point_m": [0.02, 0.0], "normal": [-1.0, 0.0]}}],
               "normal_forces_n": [{force_n}, {force_n}], "duration_s": 1.0}}"#
        )
    }

    fn answer(text: &str) -> Result<Value, ToolError> {
        solve(&parse_json::<Problem>(text)?)
    }

    #[test]
    fn enough_force_holds_and_too_little_drops_the_box() {
        let held = answer(&box_problem(1.5)).expect("held");
        assert_eq!(held["verdict"], "held", "{held}");
        assert_eq!(held["first_slip_s"], Value::Null);
        assert!(held["max_displacement_m"].as_f64().expect("number") < 1e-3);
        let weak = answer(&box_problem(0.5)).expect("weak");
        assert_ne!(weak["verdict"], "held", "{weak}");
        assert!(weak["first_slip_s"].as_f64().is_some(), "{weak}");
    }

    #[test]
    fn an_external_wrench_beyond_the_friction_is_not_held() {
        let text = box_problem(1.5).replace(
            r#""duration_s": 1.0"#,
            r#""duration_s": 1.0, "external_wrench": [0.0, -2.0, 0.0]"#,
        );
        assert_ne!(answer(&text).expect("answer")["verdict"], "held");
    }

    #[test]
    fn bad_inputs_name_their_field() {
        let field = |text: String| match answer(&text) {
            Err(ToolError::Input { field, .. }) => field,
            other => panic!("expected an input error, got {other:?}"),
        };
        let good = box_problem(1.5);
        assert_eq!(
            field(good.replace("[-0.02, 0.0]", "[-0.03, 0.0]")),
            "contacts[0]"
        );
        assert_eq!(
            field(good.replace("[1.0, 0.0]", "[0.5, 0.0]")),
            "contacts[0]"
        );
        assert_eq!(
            field(good.replace("[1.0, 0.0]", "[-1.0, 0.0]")),
            "contacts[0]"
        );
        assert_eq!(
            field(good.replace("[1.5, 1.5]", "[1.5, -1.0]")),
            "normal_forces_n[1]"
        );
        assert_eq!(
            field(good.replace("\"mass_kg\": 0.1", "\"mass_kg\": 0.0")),
            "mass_kg"
        );
        assert_eq!(field(good.replace("\"mu\": 0.5", "\"mu\": 0.0")), "mu");
        let none = good
            .replace(
                r#"[{"point_m": [-0.02, 0.0], "normal": [1.0, 0.0]}, {"point_m": [0.02, 0.0], "normal": [-1.0, 0.0]}]"#,
                "[]",
            )
            .replace("[1.5, 1.5]", "[]");
        assert_eq!(field(none), "contacts");
        assert!(matches!(
            answer(&good.replace("\"mu\"", "\"friction\"")),
            Err(ToolError::Input { .. })
        ));
    }
}
