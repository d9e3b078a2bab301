//! `design-controller`: Theorem 4.5.1 (thesis ch. 4) as a JSON command: contact stiffness and
//! damping, mass, force set-point and the free choices -> every controller parameter with the
//! theorem's constraints checked.

use std::path::PathBuf;

use contact_controller::design::{design, ConstraintCheck, Design, DesignError, DesignRequest};
use serde::Deserialize;
use serde_json::{json, Value};

use crate::{read_problem, ToolError};

/// Command-line arguments.
#[derive(clap::Args)]
pub struct Args {
    /// JSON problem file (`-` or absent: stdin).
    pub input: Option<PathBuf>,
}

/// The free choices of the design; every field is optional.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerOptions {
    /// p1 of P_o.
    pub p1: Option<f64>,
    /// p2 of P_o (0 < p2 < p1).
    pub p2: Option<f64>,
    /// Wanted margin of robustness, m (phase-plane distance).
    pub margin_m: Option<f64>,
    /// Force gain k_f.
    pub kf: Option<f64>,
    /// Position gain, N/m.
    pub kp_n_per_m: Option<f64>,
    /// Position damping, N s/m.
    pub kd_ns_per_m: Option<f64>,
    /// Position set-point, m.
    pub x1d_m: Option<f64>,
    /// x1d as a multiple of its lower bound (when x1d_m is absent).
    pub x1d_factor: Option<f64>,
    /// Position of gamma1 in its interval, (0, 1).
    pub gamma1_fraction: Option<f64>,
    /// Position of gamma2 in its interval, (0, 1).
    pub gamma2_fraction: Option<f64>,
    /// Saturation level u_P, N.
    pub position_saturation_n: Option<f64>,
    /// Extra damping k of the saturated position controller, N s/m.
    pub saturated_damping_ns_per_m: Option<f64>,
    /// Saturation level u_F, N.
    pub force_saturation_n: Option<f64>,
    /// Control period, s.
    pub control_period_s: Option<f64>,
}

/// The JSON problem.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Problem {
    kc_n_per_m: f64,
    bc_ns_per_m: f64,
    mass_kg: f64,
    force_setpoint_n: f64,
    #[serde(default)]
    saturated: bool,
    #[serde(default)]
    force_noise_sigma_n: f64,
    p1: Option<f64>,
    p2: Option<f64>,
    margin_m: Option<f64>,
    kf: Option<f64>,
    kp_n_per_m: Option<f64>,
    kd_ns_per_m: Option<f64>,
    x1d_m: Option<f64>,
    x1d_factor: Option<f64>,
    gamma1_fraction: Option<f64>,
    gamma2_fraction: Option<f64>,
    position_saturation_n: Option<f64>,
    saturated_damping_ns_per_m: Option<f64>,
    force_saturation_n: Option<f64>,
    control_period_s: Option<f64>,
}

/// Builds the library request from the required quantities and the options.
pub fn request(
    kc_n_per_m: f64,
    bc_ns_per_m: f64,
    mass_kg: f64,
    force_setpoint_n: f64,
    saturated: bool,
    force_noise_sigma_n: f64,
    o: &ControllerOptions,
) -> DesignRequest {
    let mut r = DesignRequest::new(kc_n_per_m, bc_ns_per_m, mass_kg, force_setpoint_n);
    r.saturated = saturated;
    r.force_noise_sigma_n = force_noise_sigma_n;
    r.p1 = o.p1.unwrap_or(r.p1);
    r.p2 = o.p2.unwrap_or(r.p2);
    r.margin_m = o.margin_m.unwrap_or(r.margin_m);
    r.kf = o.kf;
    r.kp_n_per_m = o.kp_n_per_m;
    r.kd_ns_per_m = o.kd_ns_per_m;
    r.x1d_m = o.x1d_m;
    r.x1d_factor = o.x1d_factor.unwrap_or(r.x1d_factor);
    r.gamma1_fraction = o.gamma1_fraction.unwrap_or(r.gamma1_fraction);
    r.gamma2_fraction = o.gamma2_fraction.unwrap_or(r.gamma2_fraction);
    r.position_saturation_n = o.position_saturation_n;
    r.saturated_damping_ns_per_m = o.saturated_damping_ns_per_m;
    r.force_saturation_n = o.force_saturation_n;
    r.control_period_s = o.control_period_s.unwrap_or(r.control_period_s);
    r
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
        "p1": d.request.p1,
        "p2": d.request.p2,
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
    })
}

/// Runs the command.
pub fn run(args: Args) -> Result<Value, ToolError> {
    let p: Problem = read_problem(args.input.as_ref())?;
    let options = ControllerOptions {
        p1: p.p1,
        p2: p.p2,
        margin_m: p.margin_m,
        kf: p.kf,
        kp_n_per_m: p.kp_n_per_m,
        kd_ns_per_m: p.kd_ns_per_m,
        x1d_m: p.x1d_m,
        x1d_factor: p.x1d_factor,
        gamma1_fraction: p.gamma1_fraction,
        gamma2_fraction: p.gamma2_fraction,
        position_saturation_n: p.position_saturation_n,
        saturated_damping_ns_per_m: p.saturated_damping_ns_per_m,
        force_saturation_n: p.force_saturation_n,
        control_period_s: p.control_period_s,
    };
    let r = request(
        p.kc_n_per_m,
        p.bc_ns_per_m,
        p.mass_kg,
        p.force_setpoint_n,
        p.saturated,
        p.force_noise_sigma_n,
        &options,
    );
    Ok(design_json(&run_design(&r, "")?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse_json;

    fn answer(text: &str) -> Result<Value, ToolError> {
        let p: Problem = parse_json(text)?;
        let o = ControllerOptions {
            margin_m: p.margin_m,
            ..ControllerOptions::default()
        };
        let r = request(
            p.kc_n_per_m,
            p.bc_ns_per_m,
            p.mass_kg,
            p.force_setpoint_n,
            p.saturated,
            p.force_noise_sigma_n,
            &o,
        );
        Ok(design_json(&run_design(&r, "")?))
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
    }

    #[test]
    fn impossible_margin_and_bad_field() {
        let err = answer(r#"{"kc_n_per_m": 1e4, "bc_ns_per_m": 300, "mass_kg": 1000, "force_setpoint_n": 5, "margin_m": 0.01}"#)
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
