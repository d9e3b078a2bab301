//! `simulate-contact`: one finger in closed loop, the contact controller (thesis ch. 4) on the
//! simulated plant, stepped at a fixed period -> metrics and the trajectory; `--plot` draws the
//! phase portrait like thesis Fig. 4.10.

use std::path::{Path, PathBuf};

use contact_controller::control::{
    FingerController, FingerGoal, FingerMeasurement, Gains, Mode, Switching,
};
use contact_controller::design::{Design, DesignChoices, DesignRequest};
use plant_simulator::{ContactKind, ContactModel, GaussianNoise, ReducedFinger};
use serde::Deserialize;
use serde_json::{json, Value};

use super::design_controller::{design_json, run_design};
use crate::{read_problem, ToolError};

/// Command-line arguments.
#[derive(clap::Args)]
pub struct Args {
    /// JSON problem file (`-` or absent: stdin).
    pub input: Option<PathBuf>,
    /// Draw the phase portrait (trajectory, l_gamma1, l_gamma2, the level set of V_F) to this
    /// PNG file.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
}

fn default_duration() -> f64 {
    10.0
}
fn default_dt() -> f64 {
    1e-3
}
fn default_substeps() -> u32 {
    10
}
fn default_seed() -> u64 {
    1
}
fn default_switching() -> Switching {
    Switching::Hysteresis
}
fn default_points() -> usize {
    2000
}

/// The JSON problem.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Problem {
    /// k_c, N/m.
    pub kc_n_per_m: f64,
    /// b_c, N s/m.
    pub bc_ns_per_m: f64,
    /// Finger mass, kg.
    pub mass_kg: f64,
    /// f_c^d, N.
    pub force_setpoint_n: f64,
    /// Initial position (surface at 0), m.
    pub x0_m: f64,
    /// Initial velocity, m/s.
    #[serde(default)]
    pub v0_m_per_s: f64,
    /// Force measurement noise, N.
    #[serde(default)]
    pub force_noise_sigma_n: f64,
    /// Position measurement noise, m.
    #[serde(default)]
    pub position_noise_sigma_m: f64,
    /// Simulated time, s.
    #[serde(default = "default_duration")]
    pub duration_s: f64,
    /// Control period, s.
    #[serde(default = "default_dt")]
    pub dt_s: f64,
    /// Integrator sub-steps per period.
    #[serde(default = "default_substeps")]
    pub substeps: u32,
    /// Noise seed.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// `hysteresis` (the default) or `position`.
    #[serde(default = "default_switching")]
    pub switching: Switching,
    /// `kelvin_voigt` (the thesis, the default) or `unilateral`.
    #[serde(default)]
    pub contact: ContactKind,
    /// The design's free choices (`saturated` for sec. 4.7), as `design-controller` and the
    /// controller's settings take them.
    #[serde(default)]
    pub design: DesignChoices,
    /// Most trajectory samples returned.
    #[serde(default = "default_points")]
    pub trajectory_points: usize,
}

/// One recorded sample (true state).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t_s: f64,
    /// x1, m.
    pub x1_m: f64,
    /// x2, m/s.
    pub x2_m_per_s: f64,
    /// True contact force, N.
    pub force_n: f64,
    /// q after this period's decision.
    pub mode: Mode,
}

/// The result of a run.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The design used.
    pub design: Design,
    /// Every period's true state.
    pub samples: Vec<Sample>,
    /// q changes.
    pub mode_switches: u64,
    /// Times the true state left the surface after the first contact.
    pub contact_losses: u64,
    /// Largest penetration, m.
    pub max_penetration_m: f64,
    /// True force at the end, N.
    pub final_force_n: f64,
    /// Last time the true force was outside +-1 % of f_c^d (None: never inside at the end).
    pub settling_time_s: Option<f64>,
    /// Velocity at the first contact, m/s.
    pub impact_velocity_m_per_s: Option<f64>,
}

/// Runs the closed loop.
pub fn simulate(p: &Problem) -> Result<Outcome, ToolError> {
    for (field, v) in [("x0_m", p.x0_m), ("v0_m_per_s", p.v0_m_per_s)] {
        if !v.is_finite() {
            return Err(ToolError::input(field, "must be finite"));
        }
    }
    if !(p.duration_s.is_finite() && p.duration_s > 0.0 && p.duration_s <= 3600.0) {
        return Err(ToolError::input("duration_s", "must be in (0, 3600] s"));
    }
    if !(p.dt_s.is_finite() && p.dt_s > 0.0 && p.dt_s <= 0.1) {
        return Err(ToolError::input("dt_s", "must be in (0, 0.1] s"));
    }
    let steps = (p.duration_s / p.dt_s).round() as u64;
    if steps > 10_000_000 {
        return Err(ToolError::input("duration_s", "more than 1e7 periods"));
    }
    let r = DesignRequest {
        kc_n_per_m: p.kc_n_per_m,
        bc_ns_per_m: p.bc_ns_per_m,
        mass_kg: p.mass_kg,
        force_setpoint_n: p.force_setpoint_n,
        force_noise_sigma_n: p.force_noise_sigma_n,
        control_period_s: p.dt_s,
        choices: p.design,
    };
    let design = run_design(&r, "")?;
    if p.substeps == 0 || p.substeps > 10_000 {
        return Err(ToolError::input("substeps", "must be in 1..=10000"));
    }
    for (field, v) in [
        ("force_noise_sigma_n", p.force_noise_sigma_n),
        ("position_noise_sigma_m", p.position_noise_sigma_m),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(ToolError::input(field, "must be finite and non-negative"));
        }
    }
    let contact = ContactModel {
        stiffness_n_per_m: p.kc_n_per_m,
        damping_ns_per_m: p.bc_ns_per_m,
        kind: p.contact,
    };
    let mut finger = ReducedFinger::new(p.mass_kg, contact, p.x0_m, p.v0_m_per_s)
        .map_err(|e| ToolError::input("<root>", e.to_string()))?;
    let mut noise = GaussianNoise::new(p.seed);
    let mut controller = FingerController::new(Gains::from(&design), p.switching);
    let goal = FingerGoal::contact(p.force_setpoint_n);
    let mut samples = Vec::with_capacity(steps as usize + 1);
    let (mut touched, mut was_in, mut losses) = (false, false, 0u64);
    let mut impact = None;
    for k in 0..=steps {
        let truth = finger.truth();
        let out = controller
            .step(
                &FingerMeasurement {
                    // Drawn in the plant's order: position, velocity (exact), force.
                    position_m: truth.position_m + noise.normal(p.position_noise_sigma_m),
                    velocity_m_per_s: truth.velocity_m_per_s + noise.normal(0.0),
                    force_n: truth.force_n + noise.normal(p.force_noise_sigma_n),
                },
                goal,
                p.dt_s,
            )
            .map_err(|e| ToolError::Failed(format!("controller: {e}")))?;
        if truth.in_contact && !touched {
            touched = true;
            impact = Some(truth.velocity_m_per_s);
        }
        if touched && was_in && !truth.in_contact {
            losses += 1;
        }
        was_in = truth.in_contact;
        samples.push(Sample {
            t_s: k as f64 * p.dt_s,
            x1_m: truth.position_m,
            x2_m_per_s: truth.velocity_m_per_s,
            force_n: truth.force_n,
            mode: out.mode,
        });
        finger.step(out.actuator_force_n, p.dt_s, p.substeps);
    }
    let fd = p.force_setpoint_n;
    let final_force_n = samples.last().map_or(0.0, |s| s.force_n);
    let settling_time_s = if (final_force_n - fd).abs() <= 0.01 * fd {
        Some(
            samples
                .iter()
                .rev()
                .find(|s| (s.force_n - fd).abs() > 0.01 * fd)
                .map_or(0.0, |s| s.t_s),
        )
    } else {
        None
    };
    Ok(Outcome {
        max_penetration_m: samples
            .iter()
            .map(|s| s.x1_m)
            .fold(f64::NEG_INFINITY, f64::max),
        mode_switches: controller.switches(),
        contact_losses: losses,
        final_force_n,
        settling_time_s,
        impact_velocity_m_per_s: impact,
        design,
        samples,
    })
}

fn outcome_json(o: &Outcome, points: usize) -> Value {
    let stride = o.samples.len().div_ceil(points.max(1)).max(1);
    let trajectory: Vec<Value> = o
        .samples
        .iter()
        .step_by(stride)
        .map(|s| {
            json!([
                s.t_s,
                s.x1_m,
                s.x2_m_per_s,
                s.force_n,
                if s.mode == Mode::Force { 1 } else { 0 }
            ])
        })
        .collect();
    json!({
        "mode_switches": o.mode_switches,
        "contact_losses": o.contact_losses,
        "max_penetration_m": o.max_penetration_m,
        "final_force_n": o.final_force_n,
        "settling_time_s": o.settling_time_s,
        "impact_velocity_m_per_s": o.impact_velocity_m_per_s,
        "parameters": design_json(&o.design),
        "trajectory_columns": ["t_s", "x1_m", "x2_m_per_s", "force_n", "q"],
        "trajectory": trajectory,
    })
}

/// Draws the phase portrait: the trajectory (blue under position control, red under force
/// control), l_gamma1 (orange) and l_gamma2 (green), the level set L_VF(r) (black), the
/// axes (grey).
pub fn plot(o: &Outcome, path: &Path) -> Result<(), ToolError> {
    use image::{Rgb, RgbImage};
    use imageproc::drawing::draw_line_segment_mut;
    let (w, h) = (900u32, 700u32);
    let d = &o.design;
    let (a, b, c) = d.abc;
    // The level set boundary: z = sqrt(2 r) L^-T u over the unit circle, L L^T = [[a, c], [c, b]].
    let l11 = a.sqrt();
    let l21 = c / l11;
    let l22 = (b - l21 * l21).max(0.0).sqrt();
    let ellipse: Vec<(f64, f64)> = (0..=360)
        .map(|i| {
            let t = f64::from(i).to_radians();
            let (u1, u2) = (
                t.cos() * (2.0 * d.level_r).sqrt(),
                t.sin() * (2.0 * d.level_r).sqrt(),
            );
            // Solve L^T z = u.
            let z2 = if l22 > 0.0 { u2 / l22 } else { 0.0 };
            let z1 = (u1 - l21 * z2) / l11;
            (d.x1f_m + z1, z2)
        })
        .collect();
    let pts = o
        .samples
        .iter()
        .map(|s| (s.x1_m, s.x2_m_per_s))
        .chain(ellipse.iter().copied());
    let (mut x_lo, mut x_hi, mut y_lo, mut y_hi) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (x, y) in pts {
        if x.is_finite() && y.is_finite() {
            x_lo = x_lo.min(x);
            x_hi = x_hi.max(x);
            y_lo = y_lo.min(y);
            y_hi = y_hi.max(y);
        }
    }
    let pad = |lo: f64, hi: f64| {
        let span = (hi - lo).max(1e-12);
        (lo - 0.05 * span, hi + 0.05 * span)
    };
    let (x_lo, x_hi) = pad(x_lo, x_hi);
    let (y_lo, y_hi) = pad(y_lo, y_hi);
    let px = |x: f64, y: f64| {
        (
            ((x - x_lo) / (x_hi - x_lo) * f64::from(w - 1)) as f32,
            ((y_hi - y) / (y_hi - y_lo) * f64::from(h - 1)) as f32,
        )
    };
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    let grey = Rgb([170, 170, 170]);
    draw_line_segment_mut(&mut img, px(x_lo, 0.0), px(x_hi, 0.0), grey);
    draw_line_segment_mut(&mut img, px(0.0, y_lo), px(0.0, y_hi), grey);
    let kc = d.request.kc_n_per_m;
    let bc = d.request.bc_ns_per_m;
    for (gamma, colour) in [
        (d.gamma1_n, Rgb([230, 140, 0])),
        (d.gamma2_n, Rgb([0, 150, 0])),
    ] {
        // f = k_c x1 + b_c x2 = gamma, drawn over the x1 range.
        let y_at = |x: f64| (gamma - kc * x) / bc;
        draw_line_segment_mut(&mut img, px(x_lo, y_at(x_lo)), px(x_hi, y_at(x_hi)), colour);
    }
    for pair in ellipse.windows(2) {
        draw_line_segment_mut(
            &mut img,
            px(pair[0].0, pair[0].1),
            px(pair[1].0, pair[1].1),
            Rgb([0, 0, 0]),
        );
    }
    for pair in o.samples.windows(2) {
        let colour = if pair[1].mode == Mode::Force {
            Rgb([210, 30, 30])
        } else {
            Rgb([30, 60, 220])
        };
        draw_line_segment_mut(
            &mut img,
            px(pair[0].x1_m, pair[0].x2_m_per_s),
            px(pair[1].x1_m, pair[1].x2_m_per_s),
            colour,
        );
    }
    img.save(path)
        .map_err(|e| ToolError::Failed(format!("cannot write {}: {e}", path.display())))
}

/// Runs the command.
pub fn run(args: Args) -> Result<Value, ToolError> {
    let p: Problem = read_problem(args.input.as_ref())?;
    let outcome = simulate(&p)?;
    if let Some(path) = &args.plot {
        plot(&outcome, path)?;
    }
    Ok(outcome_json(&outcome, p.trajectory_points))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The thesis's units (N, mm, s, unit mass) in SI.
    fn problem(kc_n_per_mm: f64, x0_mm: f64, v0_mm_per_s: f64) -> Problem {
        crate::parse_json(&format!(
            r#"{{"kc_n_per_m": {}, "bc_ns_per_m": 300, "mass_kg": 1000, "force_setpoint_n": 5,
                "x0_m": {}, "v0_m_per_s": {}}}"#,
            kc_n_per_mm * 1e3,
            x0_mm * 1e-3,
            v0_mm_per_s * 1e-3
        ))
        .expect("problem")
    }

    fn assert_thesis_behaviour(o: &Outcome, what: &str) {
        let fd = 5.0;
        assert_eq!(o.mode_switches, 1, "{what}: one switch 0 -> 1");
        assert_eq!(
            o.samples.last().map(|s| s.mode),
            Some(Mode::Force),
            "{what}"
        );
        assert_eq!(o.contact_losses, 0, "{what}: no loss of contact");
        let x1f = fd / o.design.request.kc_n_per_m;
        let last = o.samples.last().expect("samples");
        assert!(
            (last.x1_m - x1f).abs() < 1e-3 * x1f,
            "{what}: x1 {} vs x1F {x1f}",
            last.x1_m
        );
        let settle = o.settling_time_s.expect("settled");
        assert!(
            settle < 0.8 * o.samples.len() as f64 * 1e-3,
            "{what}: settles at {settle} s"
        );
        assert!(
            o.samples
                .iter()
                .filter(|s| s.t_s > settle + 1e-9)
                .all(|s| (s.force_n - fd).abs() <= 0.01 * fd),
            "{what}"
        );
        assert!(
            o.impact_velocity_m_per_s.expect("contact") <= o.design.impact_velocity_max_m_per_s,
            "{what}: impact above x2*"
        );
    }

    #[test]
    fn section_4_6_and_change_of_material() {
        for kc in [10.0, 5.0, 25.0, 50.0] {
            let mut p = problem(kc, -1.0, 0.0);
            p.duration_s = 15.0;
            let o = simulate(&p).expect("simulate");
            assert_thesis_behaviour(&o, &format!("k_c = {kc} N/mm"));
        }
    }

    #[test]
    fn section_4_8_saturated() {
        let mut p = problem(10.0, -8.0, 6.0);
        p.design.saturated = true;
        p.duration_s = 20.0;
        let o = simulate(&p).expect("simulate");
        assert!(o.design.saturation.is_some());
        assert_thesis_behaviour(&o, "saturated");
        // Sec. 4.8 starts faster than the admissible impact velocity.
        assert!(6e-3 > o.design.impact_velocity_max_m_per_s);
    }

    #[test]
    fn noise_levels_hysteresis_against_the_position_baseline() {
        let mut table = Vec::new();
        for sigma in [0.01, 0.5, 1.0, 2.0] {
            let run = |switching| {
                let mut p = problem(10.0, -1.0, 0.0);
                p.force_noise_sigma_n = sigma;
                p.position_noise_sigma_m = sigma * 1e-3;
                p.seed = 7;
                p.switching = switching;
                simulate(&p).expect("simulate")
            };
            let h = run(Switching::Hysteresis);
            let b = run(Switching::Position);
            table.push((
                sigma,
                h.mode_switches,
                h.contact_losses,
                b.mode_switches,
                b.contact_losses,
            ));
            assert_eq!(h.contact_losses, 0, "sigma {sigma}");
            assert_eq!(h.mode_switches, 1, "sigma {sigma}: spurious switch");
            assert!(
                b.mode_switches + b.contact_losses > 1,
                "sigma {sigma}: the baseline neither bounced nor chattered"
            );
        }
        println!("| sigma (N, mm) | hysteresis switches | hysteresis contact losses | position switches | position contact losses |");
        for (s, hs, hl, bs, bl) in &table {
            println!("| {s} | {hs} | {hl} | {bs} | {bl} |");
        }
        // The baseline chatters more the noisier the position.
        assert!(table[3].3 > table[0].3);
    }

    #[test]
    fn json_answer_and_plot() {
        let mut p = problem(10.0, -1.0, 0.0);
        p.duration_s = 3.0;
        p.trajectory_points = 100;
        let o = simulate(&p).expect("simulate");
        let v = outcome_json(&o, p.trajectory_points);
        for key in [
            "mode_switches",
            "contact_losses",
            "max_penetration_m",
            "final_force_n",
            "settling_time_s",
            "parameters",
            "trajectory",
        ] {
            assert!(v.get(key).is_some(), "{key}");
        }
        assert!(v["trajectory"].as_array().expect("trajectory").len() <= 100);
        let path = std::env::temp_dir().join(format!("dexpipe-phase-{}.png", std::process::id()));
        plot(&o, &path).expect("plot");
        let img = image::open(&path).expect("png").to_rgb8();
        let _ = std::fs::remove_file(&path);
        let red = img.pixels().filter(|p| p.0 == [210, 30, 30]).count();
        let blue = img.pixels().filter(|p| p.0 == [30, 60, 220]).count();
        let black = img.pixels().filter(|p| p.0 == [0, 0, 0]).count();
        assert!(red > 50 && blue > 50 && black > 50, "{red} {blue} {black}");
        let bad: Result<Problem, _> = crate::parse_json(
            r#"{"kc_n_per_m": 1e4, "bc_ns_per_m": 300, "mass_kg": 1000, "force_setpoint_n": 5, "x0_m": 0, "switching": "chaos"}"#,
        );
        assert!(matches!(bad, Err(ToolError::Input { field, .. }) if field == "switching"));
        let mut p = problem(10.0, -1.0, 0.0);
        p.dt_s = 0.0;
        assert!(matches!(simulate(&p), Err(ToolError::Input { field, .. }) if field == "dt_s"));
    }
}
