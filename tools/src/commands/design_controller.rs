//! `design-controller`: Theorem 4.5.1 (thesis ch. 4) as a JSON command: contact stiffness and
//! damping, mass, force set-point and the free choices (`design`, the controller's settings
//! table of the same name) -> every controller parameter with the theorem's constraints
//! checked.

use std::path::PathBuf;

use contact_controller::design::{
    design, saturated_proof, ConstraintCheck, Design, DesignChoices, DesignError, DesignRequest,
};
use serde::Deserialize;
use serde_json::{json, Value};

use crate::{read_problem, ToolError};

/// Command-line arguments.
#[derive(clap::Args)]
pub struct Args {
    /// JSON problem file (`-` or absent: stdin).
    pub input: Option<PathBuf>,
}

/// The JSON problem: the contact, the finger, the task, and the free choices as the
/// controller's settings table `design` takes them (every key optional).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Problem {
    /// Contact stiffness k_c, N/m.
    pub kc_n_per_m: f64,
    /// Contact damping b_c, N s/m.
    pub bc_ns_per_m: f64,
    /// Finger mass, kg.
    pub mass_kg: f64,
    /// Force set-point f_c^d, N.
    pub force_setpoint_n: f64,
    /// Force measurement noise, N.
    #[serde(default)]
    pub force_noise_sigma_n: f64,
    /// Control period, s.
    #[serde(default = "default_period")]
    pub control_period_s: f64,
    /// The free choices.
    #[serde(default)]
    pub design: DesignChoices,
}

fn default_period() -> f64 {
    1e-3
}

impl Problem {
    /// The library's request.
    pub fn request(&self) -> DesignRequest {
        DesignRequest {
            kc_n_per_m: self.kc_n_per_m,
            bc_ns_per_m: self.bc_ns_per_m,
            mass_kg: self.mass_kg,
            force_setpoint_n: self.force_setpoint_n,
            force_noise_sigma_n: self.force_noise_sigma_n,
            control_period_s: self.control_period_s,
            choices: self.design,
        }
    }
}

/// Runs the design, mapping its errors: a bad input names its field (exit 2), an infeasible
/// constraint is a failed computation naming the constraint (exit 1).
pub fn run_design(request: &DesignRequest, field_prefix: &str) -> Result<Design, ToolError> {
    design(request).map_err(|e| match e {
        DesignError::InvalidInput { field, reason } => {
            ToolError::input(format!("{field_prefix}{field}"), reason)
        }
        other @ DesignError::Infeasible { .. } => ToolError::Failed(other.to_string()),
    })
}

fn check_json(c: &ConstraintCheck) -> Value {
    json!({
        "constraint": c.constraint,
        "description": c.description,
        "value": c.value,
        "relation": c.relation,
        "bound": c.bound,
        "satisfied": c.satisfied,
    })
}

/// Sec. 4.7's proof as printed, in the thesis's units per unit mass (lengths in mm, thresholds
/// in N; null where undefined), or null for an unsaturated design.
fn saturated_proof_json(d: &Design) -> Value {
    let Ok(p) = saturated_proof(d) else {
        return Value::Null;
    };
    json!({
        "theta_p": p.theta_p,
        "theta_f": p.theta_f,
        "a_p": p.abc_position.0,
        "b_p": p.abc_position.1,
        "c_p": p.abc_position.2,
        "a_f": p.abc_force.0,
        "b_f": p.abc_force.1,
        "c_f": p.abc_force.2,
        "c3": p.c34.0,
        "w_p1_bar_mm": p.w_position_bar.0,
        "w_p2_bar": p.w_position_bar.1,
        "w_f1_bar_mm": p.w_force_bar.0,
        "w_f2_bar": p.w_force_bar.1,
        "gamma2_interval_n": [p.gamma2_interval_n.0, p.gamma2_interval_n.1],
        "gamma1_interval_n": [p.gamma1_interval_n.0, p.gamma1_interval_n.1],
        "impact_velocity_mm_per_s": p.impact_velocity_mm_per_s,
        "margin_max_mm": p.margin_max_mm,
        "constraints": p.checks.iter().map(check_json).collect::<Vec<_>>(),
    })
}

/// The JSON form of a design.
pub fn design_json(d: &Design) -> Value {
    let (a, b, c) = d.abc;
    json!({
        "kp_n_per_m": d.kp_n_per_m,
        "kd_ns_per_m": d.kd_ns_per_m,
        "kf": d.kf,
        "kf_interval": [d.kf_interval.0, d.kf_interval.1],
        "x1d_m": d.x1d_m,
        "x1p_m": d.x1p_m,
        "x1f_m": d.x1f_m,
        "gamma1_n": d.gamma1_n,
        "gamma1_interval_n": [d.gamma1_interval_n.0, d.gamma1_interval_n.1],
        "gamma2_n": d.gamma2_n,
        "gamma2_interval_n": [d.gamma2_interval_n.0, d.gamma2_interval_n.1],
        "impact_velocity_max_m_per_s": d.impact_velocity_max_m_per_s,
        "margin_m": d.margin_m,
        "margin_force_n": d.margin_force_n,
        "margin_max_m": d.margin_max_m,
        "level_set_force_range_n": [d.level_set_force_range_n.0, d.level_set_force_range_n.1],
        "beta_rad": d.beta_rad,
        "theta_rad": d.theta_rad,
        "p1": d.request.choices.p1,
        "p2": d.request.choices.p2,
        "a": a,
        "b": b,
        "c": c,
        "level_r": d.level_r,
        "detection_filter_time_constant_s": d.detection_filter_time_constant_s,
        "saturation": d.saturation.map(|s| json!({
            "position_saturation_n": s.position_saturation_n,
            "damping_ns_per_m": s.damping_ns_per_m,
            "force_saturation_n": s.force_saturation_n,
        })),
        "constraints": d.checks.iter().map(check_json).collect::<Vec<_>>(),
        "all_satisfied": d.checks.iter().all(|c| c.satisfied),
        "saturated_proof": saturated_proof_json(d),
    })
}

/// Runs the command.
pub fn run(args: Args) -> Result<Value, ToolError> {
    let p: Problem = read_problem(args.input.as_ref())?;
    Ok(design_json(&run_design(&p.request(), "")?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse_json;

    fn answer(text: &str) -> Result<Value, ToolError> {
        let p: Problem = parse_json(text)?;
        Ok(design_json(&run_design(&p.request(), "")?))
    }

    #[test]
    fn thesis_example_in_si() {
        let v = answer(
            r#"{"kc_n_per_m": 1e4, "bc_ns_per_m": 300, "mass_kg": 1000, "force_setpoint_n": 5}"#,
        )
        .expect("design");
        assert_eq!(v["all_satisfied"], true);
        assert!((v["x1f_m"].as_f64().expect("x1f") - 5e-4).abs() < 1e-15);
        assert!(v["constraints"].as_array().expect("checks").len() >= 12);
        assert!(v["saturated_proof"].is_null());
        let v = answer(
            r#"{"kc_n_per_m": 1e4, "bc_ns_per_m": 300, "mass_kg": 1000, "force_setpoint_n": 5,
                "design": {"saturated": true}}"#,
        )
        .expect("saturated design");
        let proof = &v["saturated_proof"];
        assert!(proof["b_p"].as_f64().expect("b_P") > 0.0, "{proof}");
        assert!(proof["constraints"].as_array().expect("checks").len() >= 15);
    }

    #[test]
    fn impossible_margin_and_bad_field() {
        let err = answer(r#"{"kc_n_per_m": 1e4, "bc_ns_per_m": 300, "mass_kg": 1000, "force_setpoint_n": 5, "design": {"margin_m": 0.01}}"#)
            .expect_err("margin too large");
        assert_eq!(err.exit_code(), 1);
        assert!(
            err.to_string().contains("(4.18) gamma1 with margin"),
            "{err}"
        );
        let err = answer(
            r#"{"kc_n_per_m": -1, "bc_ns_per_m": 300, "mass_kg": 1000, "force_setpoint_n": 5}"#,
        )
        .expect_err("negative");
        assert!(
            matches!(&err, ToolError::Input { field, .. } if field == "kc_n_per_m"),
            "{err}"
        );
        let err = answer(r#"{"kc_n_per_m": 1e4, "bc_ns_per_m": 300, "mass_kg": 1000, "force_setpoint_n": 5, "typo": 1}"#).expect_err("unknown");
        assert_eq!(err.exit_code(), 2);
    }
}
