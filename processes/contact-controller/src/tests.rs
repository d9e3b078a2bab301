use super::*;
use crate::control::LowPass;
use proptest::prelude::*;

fn thesis(kc_n_per_mm: f64) -> DesignRequest {
    DesignRequest::new(kc_n_per_mm * 1e3, 300.0, 1000.0, 5.0)
}

#[test]
fn table_4_1_kf_and_impact_velocity_are_reproduced() {
    // (k_c N/mm, x2* mm/s, k_f) from Table 4.1, with p2/p1 = 1/400 and the default choices.
    // The rows k_c = 1 and the misprinted k_c = 10 are in
    // `table_4_1_all_four_columns_with_the_thesis_choices`.
    for (kc, x2_star, kf) in [
        (5.0, 9.8115, 80.0),
        (20.0, 1.3727, 20.0),
        (50.0, 0.2360, 8.0),
        (100.0, 0.0596, 4.0),
        (200.0, 0.0149, 2.0),
        (500.0, 0.0024, 0.8),
    ] {
        let d = design(&thesis(kc)).expect("design");
        let x2 = d.impact_velocity_max_m_per_s * 1e3;
        assert!(
            (x2 - x2_star).abs() <= 5e-4 * x2_star.max(1.0),
            "kc {kc}: x2* {x2} vs {x2_star}"
        );
        assert!(
            (d.kf - kf).abs() / kf < 5e-3,
            "kc {kc}: kf {} vs {kf}",
            d.kf
        );
    }
}

#[test]
fn design_is_unit_consistent() {
    // The thesis units (N, mm, s, unit mass) and SI give the same design.
    let mut mm = DesignRequest::new(10.0, 0.3, 1.0, 5.0);
    mm.control_period_s = 1e-3;
    let a = design(&mm).expect("mm");
    let b = design(&thesis(10.0)).expect("si");
    assert!((a.kf - b.kf).abs() < 1e-9 * b.kf);
    assert!((a.x1d_m * 1e-3 - b.x1d_m).abs() < 1e-9 * b.x1d_m);
    assert!((a.gamma1_n - b.gamma1_n).abs() < 1e-9 * b.gamma1_n);
    assert!((a.gamma2_n - b.gamma2_n).abs() < 1e-9 * b.gamma2_n);
    assert!(
        (a.impact_velocity_max_m_per_s * 1e-3 - b.impact_velocity_max_m_per_s).abs()
            < 1e-9 * b.impact_velocity_max_m_per_s
    );
}

/// Independent checks of a design from its numbers: the eigenvalues of Q_F, the level set in
/// the right half plane and its force range, sampled on its boundary.
fn verify(d: &Design) {
    assert!(
        d.checks.iter().all(|c| c.satisfied),
        "{:?}",
        d.checks.iter().find(|c| !c.satisfied)
    );
    let r = &d.request;
    let (kc, bc, m) = (r.kc_n_per_m, r.bc_ns_per_m, r.mass_kg);
    let (a, b, c) = d.abc;
    // Q_F = -(A^T M + M A) with A the force closed loop (4.14) divided by m.
    let (al, de) = (d.kf * kc / m, d.kf * bc / m);
    let q11 = 2.0 * c * al;
    let q12 = de * c + al * b - a;
    let q22 = 2.0 * (b * de - c);
    let tr = q11 + q22;
    let det = q11 * q22 - q12 * q12;
    let lam_min = 0.5 * (tr - (tr * tr - 4.0 * det).max(0.0).sqrt());
    assert!(
        lam_min > 0.0 && det > 0.0,
        "Q_F not positive definite: {q11} {q12} {q22}"
    );
    assert!(d.kf > d.kf_interval.0 && d.kf < d.kf_interval.1);
    // Boundary of V_F = r.
    let l11 = a.sqrt();
    let l21 = c / l11;
    let l22 = (b - l21 * l21).sqrt();
    let mut f_min = f64::INFINITY;
    let mut x1_min = f64::INFINITY;
    for i in 0..2000 {
        let t = f64::from(i) * std::f64::consts::TAU / 2000.0;
        let s = (2.0 * d.level_r).sqrt();
        let z2 = s * t.sin() / l22;
        let z1 = (s * t.cos() - l21 * z2) / l11;
        let v = d.lyapunov_force(d.x1f_m + z1, z2);
        assert!((v - d.level_r).abs() <= 1e-6 * d.level_r);
        x1_min = x1_min.min(d.x1f_m + z1);
        f_min = f_min.min(kc * (d.x1f_m + z1) + bc * z2);
    }
    assert!(
        x1_min >= -1e-9 * d.x1f_m,
        "level set leaves x1 >= 0: {x1_min}"
    );
    assert!(
        x1_min <= 1e-3 * d.x1f_m,
        "level set is not the largest one: {x1_min}"
    );
    assert!((f_min - d.level_set_force_range_n.0).abs() <= 1e-4 * r.force_setpoint_n);
    assert!(d.gamma1_n > 0.0 && d.gamma1_n < f_min - r.choices.margin_m * kc.hypot(bc) + 1e-9);
    assert!(d.gamma1_n < d.gamma2_n);
    assert!(d.gamma2_n > c * bc * d.x1f_m / b);
    assert!(d.gamma2_n < kc * d.kp_n_per_m / (d.kp_n_per_m + kc) * d.x1d_m);
    assert!(d.margin_m >= r.choices.margin_m * (1.0 - 1e-9));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn designs_satisfy_every_constraint(
        kc in 1e3f64..1e6,
        bc in 10.0f64..3000.0,
        m in 0.05f64..2000.0,
        fd in 0.1f64..50.0,
        margin_share in 0.0f64..0.9,
        saturated in any::<bool>(),
    ) {
        let mut r = DesignRequest::new(kc, bc, m, fd);
        let free = design(&r).expect("default design");
        r.choices.margin_m = margin_share * free.margin_max_m;
        r.choices.saturated = saturated;
        match design(&r) {
            Ok(d) => verify(&d),
            // The saturated conditions of Theorem 4.7.1 do not hold for every environment; the
            // error must then name one of them.
            Err(DesignError::Infeasible { constraint, .. }) if saturated => prop_assert!(constraint.starts_with("(4.7")),
            Err(e) => prop_assert!(false, "{e}"),
        }
    }
}

#[test]
fn impossible_requests_name_the_constraint() {
    let free = design(&thesis(10.0)).expect("design");
    let mut r = thesis(10.0);
    r.choices.margin_m = 1.01 * free.margin_max_m;
    match design(&r) {
        Err(DesignError::Infeasible { constraint, detail }) => {
            assert_eq!(constraint, "(4.18) gamma1 with margin");
            assert!(detail.contains("exceeds"), "{detail}");
        }
        other => panic!("{other:?}"),
    }
    let mut r = thesis(10.0);
    r.choices.p2 = 0.4; // p1/p2 = 2.5 still > 2 + (b_c/k_c)^2, feasible
    assert!(design(&r).is_ok());
    r.choices.p2 = 0.6; // p1/p2 < 2: the level set reaches zero force
    assert!(matches!(
        design(&r),
        Err(DesignError::Infeasible {
            constraint: "(4.18) L_VF(r) above f = 0",
            ..
        })
    ));
    let mut r = thesis(10.0);
    r.choices.kf = Some(free.kf_interval.1 * 1.5);
    assert!(matches!(
        design(&r),
        Err(DesignError::Infeasible {
            constraint: "(4.8) Q_F > 0",
            ..
        })
    ));
    let mut r = thesis(10.0);
    r.choices.x1d_m = Some(0.5 * free.x1d_m / 2.0);
    assert!(matches!(
        design(&r),
        Err(DesignError::Infeasible {
            constraint: "(4.8) x1d",
            ..
        })
    ));
    let mut r = thesis(10.0);
    r.choices.p2 = 2.0;
    assert!(matches!(
        design(&r),
        Err(DesignError::Infeasible {
            constraint: "(4.12) p2 < p1",
            ..
        })
    ));
    let mut r = thesis(10.0);
    r.bc_ns_per_m = f64::NAN;
    assert!(matches!(
        design(&r),
        Err(DesignError::InvalidInput {
            field: "bc_ns_per_m",
            ..
        })
    ));
}

fn gains() -> Gains {
    Gains {
        kp_n_per_m: 1000.0,
        kd_ns_per_m: 2000.0,
        kf: 40.0,
        x1d_m: 1e-4,
        gamma1_n: 0.2,
        gamma2_n: 0.4,
        saturation: None,
        detection_filter_time_constant_s: 0.0,
    }
}

fn meas(position_m: f64, force_n: f64) -> FingerMeasurement {
    FingerMeasurement {
        position_m,
        velocity_m_per_s: 0.0,
        force_n,
    }
}

/// The modes of a fresh hysteresis controller (gamma1 0.2, gamma2 0.4) stepped through
/// `forces_n` with `goal`, and its switch count.
fn modes_along(goal: FingerGoal, forces_n: &[f64]) -> (Vec<Mode>, u64) {
    let mut c = FingerController::new(gains(), Switching::Hysteresis);
    let modes = forces_n
        .iter()
        .map(|&f| c.step(&meas(0.0, f), goal, 1e-3).expect("step").mode)
        .collect();
    (modes, c.switches())
}

/// On an object that gives way (the others hold it), contact is detected at the middle of
/// the band (gamma1 0.2, gamma2 0.4: 0.3); the release is still at gamma1. A force that
/// settles at 0.35, inside the band, stays in position mode with the impact detection.
#[test]
fn a_yielding_contact_is_detected_in_the_middle_of_the_band() {
    let yielding = FingerGoal::Contact {
        force_setpoint_n: 5.0,
        detection: ContactDetection::Yielding,
    };
    let (p, f) = (Mode::Position, Mode::Force);
    let (modes, _) = modes_along(yielding, &[0.0, 0.29, 0.31, 0.25, 0.21, 0.2, 0.29]);
    assert_eq!(modes, [p, p, f, f, f, p, p]);
    let mut c = FingerController::new(gains(), Switching::Hysteresis);
    for _ in 0..1000 {
        let out = c
            .step(&meas(0.0, 0.35), FingerGoal::contact(5.0), 1e-3)
            .expect("step");
        assert_eq!(out.mode, Mode::Position);
    }
    // A retract never detects contact.
    let out = c
        .step(
            &meas(0.0, 0.35),
            FingerGoal::Retract { position_m: -1e-3 },
            1e-3,
        )
        .expect("step");
    assert_eq!(out.mode, Mode::Position);
}

#[test]
fn hysteresis_switches_at_gamma2_up_and_gamma1_down() {
    let (p, f) = (Mode::Position, Mode::Force);
    let goal = FingerGoal::contact(5.0);
    let forces = [0.0, 0.3, 0.39, 0.4, 0.3, 0.21, 0.2, 0.3, 0.39];
    let (modes, switches) = modes_along(goal, &forces);
    assert_eq!(modes, [p, p, p, f, f, f, p, p, p]);
    assert_eq!(switches, 2);
    // Position controller (4.5) and force controller (4.6) outputs.
    let mut c = FingerController::new(gains(), Switching::Hysteresis);
    let out = c
        .step(
            &FingerMeasurement {
                position_m: -1e-3,
                velocity_m_per_s: 1e-3,
                force_n: 0.0,
            },
            goal,
            1e-3,
        )
        .expect("step");
    assert!((out.actuator_force_n - (-1000.0 * (-1e-3 - 1e-4) - 2000.0 * 1e-3)).abs() < 1e-12);
    let out = c.step(&meas(1e-4, 1.0), goal, 1e-3).expect("step");
    assert!((out.actuator_force_n - (1.0 + 40.0 * 4.0)).abs() < 1e-12);
    // Saturated (sec. 4.7).
    let mut g = gains();
    g.saturation = Some((0.5, 100.0, 10.0));
    let mut c = FingerController::new(g, Switching::Hysteresis);
    let out = c
        .step(
            &FingerMeasurement {
                position_m: -1e-2,
                velocity_m_per_s: 1e-3,
                force_n: 0.0,
            },
            goal,
            1e-3,
        )
        .expect("step");
    assert!((out.actuator_force_n - (0.5 - 0.1)).abs() < 1e-12);
    let out = c.step(&meas(1e-4, 1.0), goal, 1e-3).expect("step");
    assert_eq!(out.actuator_force_n, 10.0);
    assert!(c.step(&meas(f64::NAN, 1.0), goal, 1e-3).is_err());
}

#[test]
fn retract_releases_through_gamma1_and_never_re_detects() {
    let mut c = FingerController::new(gains(), Switching::Hysteresis);
    c.step(&meas(1e-4, 5.0), FingerGoal::contact(5.0), 1e-3)
        .expect("step");
    assert_eq!(c.mode(), Mode::Force);
    let retract = FingerGoal::Retract { position_m: -2e-3 };
    let out = c.step(&meas(1e-4, 3.0), retract, 1e-3).expect("step");
    assert_eq!((out.mode, out.force_setpoint_n), (Mode::Force, 0.0));
    let out = c.step(&meas(1e-5, 0.1), retract, 1e-3).expect("step");
    assert_eq!(out.mode, Mode::Position);
    assert_eq!(out.position_setpoint_m, -2e-3);
    let out = c.step(&meas(1e-5, 3.0), retract, 1e-3).expect("step");
    assert_eq!(out.mode, Mode::Position);
}

#[test]
fn position_baseline_switches_on_the_surface() {
    let mut c = FingerController::new(gains(), Switching::Position);
    let goal = FingerGoal::contact(5.0);
    let modes: Vec<Mode> = [-1e-4, 0.0, 1e-4, -1e-9]
        .iter()
        .map(|x| c.step(&meas(*x, 9.0), goal, 1e-3).expect("step").mode)
        .collect();
    assert_eq!(
        modes,
        [Mode::Position, Mode::Force, Mode::Force, Mode::Position]
    );
}

#[test]
fn low_pass_has_the_designed_noise_reduction() {
    // Deterministic pseudo-noise (an LCG mapped to +-sqrt(3), variance 1).
    let mut state = 12345u64;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * 3f64.sqrt()
    };
    let tau = 0.05;
    let dt = 1e-3;
    let mut f = LowPass::new(tau);
    let ys: Vec<f64> = (0..200_000)
        .map(|_| f.update(next(), dt))
        .skip(1000)
        .collect();
    let var = ys.iter().map(|y| y * y).sum::<f64>() / ys.len() as f64;
    let alpha = 1.0 - (-dt / tau).exp();
    let expected = alpha / (2.0 - alpha);
    assert!((var / expected - 1.0).abs() < 0.1, "{var} vs {expected}");
    // Step response: 63 % after one time constant.
    let mut f = LowPass::new(tau);
    f.update(0.0, dt);
    let mut y = 0.0;
    for _ in 0..50 {
        y = f.update(1.0, dt);
    }
    assert!((y - (1.0 - (-1.0f64).exp())).abs() < 1e-9);
}

#[test]
fn detection_filter_grows_with_the_noise() {
    let mut r = thesis(10.0);
    assert_eq!(
        design(&r).expect("design").detection_filter_time_constant_s,
        0.0
    );
    r.force_noise_sigma_n = 0.5;
    let a = design(&r).expect("design").detection_filter_time_constant_s;
    r.force_noise_sigma_n = 2.0;
    let b = design(&r).expect("design").detection_filter_time_constant_s;
    assert!(a > 0.0 && b > 10.0 * a, "{a} {b}");
}

#[test]
fn watchdog_goes_stale_at_the_limit_and_recovers() {
    let mut w = StaleInputWatchdog::new(3, 0);
    assert_eq!(w.tick(true), InputHealth::Fresh);
    assert_eq!(w.tick(false), InputHealth::Fresh);
    assert_eq!(w.tick(false), InputHealth::Fresh);
    assert_eq!(w.tick(false), InputHealth::Stale);
    assert_eq!(w.tick(false), InputHealth::Stale);
    assert_eq!(w.faults(), 1);
    assert_eq!(w.tick(true), InputHealth::Fresh);
    assert_eq!(w.missed_periods(), 0);
}

#[test]
fn watchdog_holds_from_the_limit_and_goes_stale_after_the_hold() {
    use InputHealth::*;
    let mut w = StaleInputWatchdog::new(2, 3);
    let seen: Vec<InputHealth> = (0..6).map(|_| w.tick(false)).collect();
    assert_eq!(seen, [Fresh, Holding, Holding, Holding, Stale, Stale]);
    assert_eq!(w.faults(), 1);
    assert_eq!(w.tick(true), Fresh);
    assert_eq!(w.missed_periods(), 0);
}

/// Four periods of no fresh input at a stale limit of 3: two ridden out, then the safe state.
const RIDE_OUT_THEN_SAFE: [CommandStatus; 4] = [
    CommandStatus::Ok,
    CommandStatus::Ok,
    CommandStatus::Safe,
    CommandStatus::Safe,
];

/// The statuses of four periods that each receive `plant`.
fn four_statuses(
    hand: &mut HandController,
    plant: Option<&PlantSample>,
    inputs: &SequencerInputs,
) -> Vec<CommandStatus> {
    (0..4)
        .map(|_| hand.step(plant, inputs, 1e-3).status)
        .collect()
}

fn seq_config() -> SequencerConfig {
    SequencerConfig {
        num_fingers: 3,
        default_force_n: 2.0,
        timing: TaskTiming {
            open_position_m: -5e-3,
            hold_s: 0.5,
            unload_s: 0.2,
            touch_force_n: 0.5,
            // A jump is done on the first period of contact here (the wait has its own test).
            contact_settle_s: 0.0,
            release: true,
            // Set-points follow the allocation at once here (the ramp has its own test).
            force_rate_n_per_s: 1e9,
        },
    }
}

const DT_S: f64 = 0.01;
const OPEN: FingerGoal = FingerGoal::Retract { position_m: -5e-3 };
/// Contact with the object the others hold (Hold, Regrasp): detected in the band.
const fn on_held(force_setpoint_n: f64) -> FingerGoal {
    FingerGoal::Contact {
        force_setpoint_n,
        detection: ContactDetection::Yielding,
    }
}

/// A re-contact at the touch force.
const TOUCH: FingerGoal = on_held(0.5);

/// A contact on the circle of radius 0.04 m at angle `theta`, its normal toward the centre.
fn on_circle(theta: f64) -> PlanarContact {
    let (s, c) = theta.sin_cos();
    PlanarContact {
        point_m: [0.04 * c, 0.04 * s],
        normal: [-c, -s],
    }
}

/// Three contacts and two moves: finger 0 jumps, then finger 2 slides.
fn two_move_plan() -> PlanInput {
    PlanInput {
        grasp_ready: true,
        plan_id: 7,
        contacts: vec![on_circle(0.0), on_circle(2.0), on_circle(4.0)],
        moves: vec![
            RegraspMove {
                finger: 0,
                kind: MoveKind::Jump,
                target: on_circle(1.0),
            },
            RegraspMove {
                finger: 2,
                kind: MoveKind::Slide,
                target: on_circle(4.2),
            },
        ],
        current_step: 0,
    }
}

/// The sequencer and the plant's scripted evidence.
struct Run {
    s: Sequencer,
    inputs: SequencerInputs,
    plant: PlantProgress,
    modes: [Mode; 3],
    /// The forces of the fingers the last output unloaded, as the allocator's answer to the
    /// load mask drops them (restored when they bear load again).
    unloaded_n: [Option<f64>; 3],
    /// Whether the allocator answers the load mask at all.
    allocator_answers: bool,
}

impl Run {
    fn new(plan: PlanInput) -> Self {
        Self::with_config(plan, seq_config())
    }

    fn with_config(plan: PlanInput, config: SequencerConfig) -> Self {
        Self {
            s: Sequencer::new(config),
            inputs: SequencerInputs {
                plan,
                tracked: TrackStatus::Translated,
                normal_forces_n: Some([3.0, 4.0, 5.0, 0.0]),
                allocation_for_plan: true,
            },
            plant: PlantProgress {
                approach_complete: true,
                ..PlantProgress::default()
            },
            modes: [Mode::Position; 3],
            unloaded_n: [None; 3],
            allocator_answers: true,
        }
    }

    /// One period; then the allocator answers the output's load mask (for the next period).
    fn step(&mut self) -> SequencerOutput {
        let out = self.s.update(&self.inputs, &self.plant, &self.modes, DT_S);
        if let Some(forces) = self
            .inputs
            .normal_forces_n
            .as_mut()
            .filter(|_| self.allocator_answers)
        {
            for (i, task) in out.fingers[..3].iter().enumerate() {
                match (task.bears_load, self.unloaded_n[i]) {
                    (false, None) => {
                        self.unloaded_n[i] = Some(forces[i]);
                        forces[i] = 0.0;
                    }
                    (true, Some(f)) => {
                        self.unloaded_n[i] = None;
                        if forces[i] == 0.0 {
                            forces[i] = f;
                        }
                    }
                    _ => {}
                }
            }
        }
        out
    }

    /// Steps `periods` times; returns the last output.
    fn steps(&mut self, periods: usize) -> SequencerOutput {
        let mut out = self.step();
        for _ in 1..periods {
            out = self.step();
        }
        out
    }

    /// Steps until the phase is `phase` (at most `max` periods); returns that output and the
    /// periods it took.
    fn until(&mut self, phase: TaskPhase, max: usize) -> (SequencerOutput, usize) {
        for periods in 1..=max {
            let out = self.step();
            if out.phase == phase {
                return (out, periods);
            }
        }
        panic!("not in {phase:?} after {max} periods: {:?}", self.s.phase());
    }

    /// The plant reports finger `i`'s commanded pre-shape reached.
    fn reach(&mut self, i: usize) {
        self.plant.fingers[i].preshape_id = self.s.axes()[i].preshape_id;
        self.plant.fingers[i].moving = false;
    }

    /// Approach, pre-shape and close with every piece of evidence: the first period of Hold.
    fn close_and_hold(&mut self) {
        assert_eq!(self.steps(2).phase, TaskPhase::PreShape);
        for i in 0..3 {
            self.reach(i);
            self.plant.fingers[i].in_contact = true;
        }
        assert_eq!(self.step().phase, TaskPhase::Close);
        self.modes = [Mode::Force; 3];
        assert_eq!(self.step().phase, TaskPhase::Hold);
    }
}

fn loads(o: &SequencerOutput) -> Vec<bool> {
    o.fingers[..3].iter().map(|f| f.bears_load).collect()
}

fn force_of(goal: FingerGoal) -> f64 {
    match goal {
        FingerGoal::Contact {
            force_setpoint_n, ..
        } => force_setpoint_n,
        FingerGoal::Retract { .. } => f64::NAN,
    }
}

#[test]
fn sequencer_without_plan_contacts_closes_on_the_initial_axes() {
    let mut run = Run::new(PlanInput {
        grasp_ready: true,
        ..PlanInput::default()
    });
    run.inputs.normal_forces_n = Some([3.0, 4.0, f64::NAN, 0.0]);
    run.inputs.tracked = TrackStatus::Lost;
    run.plant.approach_complete = false;
    assert_eq!(run.step().phase, TaskPhase::Approach);
    run.plant.approach_complete = true;
    let out = run.step();
    assert_eq!(out.phase, TaskPhase::Approach, "nothing tracked yet");
    assert_eq!(out.fingers[0].goal, OPEN);
    assert!(
        out.awaiting.to_string().contains("a track"),
        "{}",
        out.awaiting
    );
    run.inputs.tracked = TrackStatus::Synthesised;
    let out = run.step();
    assert_eq!(out.phase, TaskPhase::Close, "no contacts: no pre-shape");
    assert_eq!(out.fingers[0].goal, FingerGoal::contact(3.0));
    assert_eq!(
        out.fingers[2].goal,
        FingerGoal::contact(2.0),
        "NaN set-point -> default"
    );
    assert!(out.fingers[..3]
        .iter()
        .all(|f| f.axis == AxisCommand::default() && f.bears_load));
    run.modes = [Mode::Force, Mode::Position, Mode::Force];
    assert_eq!(run.step().phase, TaskPhase::Close);
    run.modes = [Mode::Force; 3];
    assert_eq!(run.step().phase, TaskPhase::Hold);
    // No moves: release after the hold, done when every finger is in position mode.
    let (_, periods) = run.until(TaskPhase::Release, 100);
    assert!((49..=51).contains(&periods), "{periods}");
    assert_eq!(run.step().fingers[1].goal, OPEN);
    run.modes = [Mode::Position; 3];
    assert_eq!(run.step().phase, TaskPhase::Done);
}

#[test]
fn pre_shape_waits_for_every_finger_to_report_its_id() {
    let mut run = Run::new(two_move_plan());
    let out = run.steps(2);
    assert_eq!(out.phase, TaskPhase::PreShape);
    let ids: Vec<u32> = out.fingers[..3]
        .iter()
        .map(|f| f.axis.preshape_id)
        .collect();
    assert!(ids.iter().all(|&id| id != 0), "{ids:?}");
    assert!(
        ids[0] != ids[1] && ids[1] != ids[2] && ids[0] != ids[2],
        "{ids:?}"
    );
    for (i, f) in out.fingers[..3].iter().enumerate() {
        assert_eq!(f.axis.motion, FingerMotion::Place);
        assert_eq!(f.axis.preshape, two_move_plan().contacts[i]);
        assert_eq!(f.goal, OPEN);
    }
    // Two of three reached, the third reached but still moving: no close.
    run.reach(0);
    run.reach(1);
    run.reach(2);
    run.plant.fingers[2].moving = true;
    let out = run.steps(500);
    assert_eq!(out.phase, TaskPhase::PreShape);
    assert_eq!(out.fingers[0].axis.motion, FingerMotion::Hold, "arrived");
    assert_eq!(
        out.fingers[2].axis.motion,
        FingerMotion::Place,
        "still moving"
    );
    assert_eq!(
        out.awaiting,
        Awaiting::PreShapes {
            pending: vec![(2, ids[2])]
        }
    );
    // An old id is no evidence either.
    run.plant.fingers[2] = FingerProgress {
        preshape_id: ids[2] - 1,
        ..FingerProgress::default()
    };
    assert_eq!(run.steps(10).phase, TaskPhase::PreShape);
    run.reach(2);
    let out = run.step();
    assert_eq!(out.phase, TaskPhase::Close);
    assert!(out.fingers[..3]
        .iter()
        .all(|f| matches!(f.goal, FingerGoal::Contact { .. }) && f.bears_load));
}

impl Run {
    /// Closes, holds, and runs to step 0's (the jump's) Move stage with finger 0 lifted
    /// (position mode, out of contact).
    fn run_to_the_jumps_move(&mut self) {
        self.close_and_hold();
        self.until(
            TaskPhase::Regrasp {
                step: 0,
                stage: MoveStage::Move,
            },
            200,
        );
        self.modes[0] = Mode::Position;
        self.plant.fingers[0].in_contact = false;
    }
}

/// To the jump's Move stage; then `periods` periods with finger 0 lifted (position mode),
/// its pre-shape reported reached or not.
fn jump_with_evidence(report_reached: bool, periods: usize) -> (TaskPhase, usize) {
    let mut run = Run::new(two_move_plan());
    run.run_to_the_jumps_move();
    run.plant.fingers[0].moving = true;
    run.steps(periods);
    if report_reached {
        run.reach(0);
    }
    let out = run.steps(periods);
    run.modes[0] = Mode::Force;
    run.plant.fingers[0].in_contact = true;
    let out = if out.phase
        == (TaskPhase::Regrasp {
            step: 0,
            stage: MoveStage::Close,
        }) {
        run.step()
    } else {
        run.steps(periods)
    };
    (out.phase, out.completed_steps)
}

/// A jump's finger counts as placed once it has been in contact in force control at its new
/// point for `contact_settle_s` without a break; until then it bears no load.
#[test]
fn a_jump_is_done_after_its_contact_has_settled() {
    let mut config = seq_config();
    config.timing.contact_settle_s = 0.045; // done 5 periods after the first in contact
    let mut run = Run::with_config(two_move_plan(), config);
    let close = TaskPhase::Regrasp {
        step: 0,
        stage: MoveStage::Close,
    };
    run.run_to_the_jumps_move();
    run.reach(0);
    assert_eq!(run.step().phase, close);
    run.modes[0] = Mode::Force;
    run.plant.fingers[0].in_contact = true;
    for _ in 0..4 {
        let out = run.step();
        assert_eq!(out.phase, close);
        assert!(!out.fingers[0].bears_load);
    }
    // A break in the contact starts the wait again.
    run.plant.fingers[0].in_contact = false;
    assert_eq!(run.step().phase, close);
    run.plant.fingers[0].in_contact = true;
    for _ in 0..5 {
        assert_eq!(run.step().phase, close);
    }
    let out = run.step();
    assert_eq!(
        (out.phase, out.completed_steps),
        (
            TaskPhase::Regrasp {
                step: 0,
                stage: MoveStage::Acknowledge
            },
            1
        )
    );
}

#[test]
fn a_jump_whose_finger_never_reports_its_pre_shape_stays_in_move() {
    let acknowledge = TaskPhase::Regrasp {
        step: 0,
        stage: MoveStage::Acknowledge,
    };
    assert_eq!(jump_with_evidence(true, 10), (acknowledge, 1));
    // The same run without the plant's report: no progress however long it waits, even with
    // the finger in contact again.
    assert_eq!(
        jump_with_evidence(false, 10_000),
        (
            TaskPhase::Regrasp {
                step: 0,
                stage: MoveStage::Move
            },
            0
        )
    );
}

#[test]
fn two_move_plan_runs_in_order_on_the_plants_evidence() {
    let mut run = Run::new(two_move_plan());
    run.close_and_hold();
    let out = run.step();
    assert_eq!(out.phase, TaskPhase::Hold);
    assert_eq!(out.fingers[0].goal, on_held(3.0));
    // Step 0, the jump of finger 0, after hold_s: unload from its allocated 3 N to the touch
    // force.
    let (out, periods) = run.until(
        TaskPhase::Regrasp {
            step: 0,
            stage: MoveStage::Unload,
        },
        100,
    );
    assert!((48..=50).contains(&periods), "{periods}");
    assert_eq!(out.completed_steps, 0);
    assert_eq!(out.active_move, Some(two_move_plan().moves[0]));
    assert_eq!(loads(&out), [false, true, true]);
    // The allocator re-allocates without finger 0 (its force drops to 0 there).
    run.inputs.normal_forces_n = Some([0.0, 4.5, 5.5, 0.0]);
    let mut ramp = vec![force_of(out.fingers[0].goal)];
    let mut out = run.step();
    while out.phase
        == (TaskPhase::Regrasp {
            step: 0,
            stage: MoveStage::Unload,
        })
    {
        ramp.push(force_of(out.fingers[0].goal));
        assert_eq!(out.fingers[1].goal, on_held(4.5));
        out = run.step();
    }
    // Linear from 3 N at the stage start, down to the touch force at unload_s (0.2 s).
    let slope_n = -(3.0 - 0.5) * DT_S / 0.2;
    assert_eq!(ramp[0], 3.0, "{ramp:?}");
    assert!(
        ramp.windows(2)
            .all(|w| (w[1] - w[0] - slope_n).abs() < 1e-9),
        "{ramp:?}"
    );
    assert!((19..=21).contains(&ramp.len()), "{ramp:?}");
    assert!(ramp[ramp.len() - 1] >= 0.5, "{ramp:?}");
    // Move: placed onto the target with a new id, retracted meanwhile.
    assert_eq!(
        out.phase,
        TaskPhase::Regrasp {
            step: 0,
            stage: MoveStage::Move
        }
    );
    let jump_id = out.fingers[0].axis.preshape_id;
    assert!(
        jump_id
            > out.fingers[1]
                .axis
                .preshape_id
                .max(out.fingers[2].axis.preshape_id)
    );
    assert_eq!(out.fingers[0].axis.motion, FingerMotion::Place);
    assert_eq!(out.fingers[0].axis.preshape, on_circle(1.0));
    assert_eq!(out.fingers[0].goal, OPEN);
    assert_eq!(
        out.awaiting,
        Awaiting::PreShape {
            finger: 0,
            id: jump_id
        }
    );
    run.plant.fingers[0] = FingerProgress {
        moving: true,
        ..run.plant.fingers[0]
    };
    run.modes[0] = Mode::Position;
    assert_eq!(
        run.steps(100).awaiting,
        Awaiting::PreShape {
            finger: 0,
            id: jump_id
        }
    );
    run.reach(0);
    run.plant.fingers[0].in_contact = false;
    let out = run.step();
    assert_eq!(
        out.phase,
        TaskPhase::Regrasp {
            step: 0,
            stage: MoveStage::Close
        }
    );
    assert_eq!(out.fingers[0].goal, TOUCH);
    assert_eq!(out.fingers[0].axis.motion, FingerMotion::Hold);
    // In force mode but the plant says no contact: not yet.
    run.modes[0] = Mode::Force;
    assert_eq!(run.steps(10).completed_steps, 0);
    run.plant.fingers[0].in_contact = true;
    let out = run.step();
    assert_eq!(
        out.phase,
        TaskPhase::Regrasp {
            step: 0,
            stage: MoveStage::Acknowledge
        }
    );
    assert_eq!(out.completed_steps, 1);
    // Finger 0 bears no load until the plan acknowledges the step.
    let out = run.steps(1000);
    assert_eq!(
        out.phase,
        TaskPhase::Regrasp {
            step: 0,
            stage: MoveStage::Acknowledge
        }
    );
    assert_eq!(loads(&out), [false, true, true]);
    assert_eq!(out.fingers[0].goal, TOUCH);
    run.inputs.plan.current_step = 1;
    run.inputs.plan.contacts[0] = on_circle(1.0);
    run.inputs.normal_forces_n = Some([3.2, 4.0, 5.0, 0.0]);
    let out = run.step();
    // Step 1, the slide of finger 2.
    assert_eq!(
        out.phase,
        TaskPhase::Regrasp {
            step: 1,
            stage: MoveStage::Unload
        }
    );
    assert_eq!(out.completed_steps, 1);
    // A slide keeps its contact loaded: the grasp stays a three-contact one.
    assert_eq!(loads(&out), [true, true, true]);
    assert_eq!(out.fingers[0].goal, on_held(3.2));
    let (out, _) = run.until(
        TaskPhase::Regrasp {
            step: 1,
            stage: MoveStage::Move,
        },
        30,
    );
    let slide_id = out.fingers[2].axis.preshape_id;
    assert!(slide_id > jump_id);
    assert_eq!(out.fingers[2].axis.motion, FingerMotion::Slide);
    assert_eq!(out.fingers[2].axis.preshape, on_circle(4.2));
    assert_eq!(
        out.fingers[2].goal,
        on_held(5.0),
        "force control with the allocated force throughout"
    );
    // Reached but the contact is lost: not complete.
    run.reach(2);
    run.plant.fingers[2].in_contact = false;
    assert_eq!(run.steps(100).completed_steps, 1);
    run.plant.fingers[2].in_contact = true;
    let out = run.step();
    assert_eq!(out.completed_steps, 2);
    assert_eq!(loads(&out), [true, true, true]);
    assert_eq!(
        run.steps(100).phase,
        TaskPhase::Regrasp {
            step: 1,
            stage: MoveStage::Acknowledge
        }
    );
    run.inputs.plan.current_step = 2;
    let out = run.step();
    assert_eq!(out.phase, TaskPhase::Release);
    assert_eq!(out.completed_steps, 2);
    assert_eq!(out.fingers[0].goal, OPEN);
    run.modes = [Mode::Position; 3];
    assert_eq!(run.step().phase, TaskPhase::Done);
}

#[test]
fn a_jump_the_other_fingers_cannot_hold_alone_is_not_made() {
    let mut run = Run::new(two_move_plan());
    run.close_and_hold();
    let (out, _) = run.until(
        TaskPhase::Regrasp {
            step: 0,
            stage: MoveStage::Unload,
        },
        100,
    );
    assert_eq!(
        loads(&out),
        [false, true, true],
        "finger 0 starts to unload"
    );
    // The allocator has no forces for fingers 1 and 2 alone.
    run.inputs.normal_forces_n = None;
    let out = run.steps(1000);
    assert!(
        matches!(out.awaiting, Awaiting::Allocation { finger: 0 }),
        "{}",
        out.awaiting
    );
    assert_eq!(loads(&out), [true, true, true], "it stays loaded");
    assert_eq!(out.completed_steps, 0);
    assert_eq!(
        out.fingers[0].axis.motion,
        FingerMotion::Hold,
        "no pre-shape commanded"
    );
    // The same jump with an allocation goes on to its pre-shape.
    let mut able = Run::new(two_move_plan());
    able.close_and_hold();
    let (out, _) = able.until(
        TaskPhase::Regrasp {
            step: 0,
            stage: MoveStage::Move,
        },
        1000,
    );
    assert_eq!(out.fingers[0].axis.motion, FingerMotion::Place);
}

/// A run without regrasp moves, held, whose set-points move at 10 N/s.
fn held_at_10_n_per_s() -> Run {
    let mut plan = two_move_plan();
    plan.moves.clear();
    let mut run = Run::new(plan);
    let mut config = seq_config();
    config.timing.force_rate_n_per_s = 10.0;
    run.s = Sequencer::new(config);
    run.close_and_hold();
    run
}

#[test]
fn a_held_fingers_set_point_follows_a_new_allocation_at_the_bounded_rate() {
    let mut run = held_at_10_n_per_s();
    let f0 = force_of(run.step().fingers[0].goal);
    assert_eq!(f0, 3.0, "the allocation");
    // The allocation jumps by 2 N: at 10 N/s the set-point moves 10 DT_S per period.
    run.inputs.normal_forces_n = Some([5.0, 4.0, 5.0, 0.0]);
    let next = force_of(run.step().fingers[0].goal);
    assert!((next - (3.0 + 10.0 * DT_S)).abs() < 1e-12, "{next}");
    assert_eq!(force_of(run.steps(25).fingers[0].goal), 5.0);
}

/// The loaded fingers follow a new allocation together: every period each has gone the same
/// share of its way (so the set-points between balance what both allocations balance), the
/// largest change at the bounded rate, and all arrive in the same period.
#[test]
fn held_fingers_move_to_a_new_allocation_together() {
    let mut run = held_at_10_n_per_s();
    let before: Vec<f64> = run.step().fingers[..3]
        .iter()
        .map(|f| force_of(f.goal))
        .collect();
    let after = [5.0, 4.5, 3.5];
    run.inputs.normal_forces_n = Some([after[0], after[1], after[2], 0.0]);
    // The largest change, finger 0's, sets the pace.
    let largest = (0..3)
        .map(|i| (after[i] - before[i]).abs())
        .fold(0.0, f64::max);
    assert!(largest > 0.5, "{before:?}");
    let periods = (largest / (10.0 * DT_S)).ceil() as usize;
    for k in 1..=periods + 2 {
        let now: Vec<f64> = run.step().fingers[..3]
            .iter()
            .map(|f| force_of(f.goal))
            .collect();
        let share = ((k as f64) * 10.0 * DT_S / largest).min(1.0);
        for i in 0..3 {
            let want = before[i] + share * (after[i] - before[i]);
            assert!(
                (now[i] - want).abs() < 1e-9,
                "period {k}, finger {i}: {now:?}, share {share}"
            );
        }
    }
}

#[test]
fn a_plan_changed_under_a_step_is_followed_safely() {
    let mut run = Run::new(two_move_plan());
    run.close_and_hold();
    run.until(
        TaskPhase::Regrasp {
            step: 0,
            stage: MoveStage::Unload,
        },
        100,
    );
    // A new plan whose current step is its second move (finger 1 slides).
    let mut other = two_move_plan();
    other.plan_id = 8;
    other.moves[1] = RegraspMove {
        finger: 1,
        kind: MoveKind::Slide,
        target: on_circle(2.2),
    };
    other.current_step = 1;
    run.inputs.plan = other;
    // (With every finger's allocation, as the allocator answers for the new plan.)
    run.inputs.normal_forces_n = Some([3.0, 4.0, 5.0, 0.0]);
    run.unloaded_n = [None; 3];
    let out = run.step();
    assert_eq!(out.phase, TaskPhase::Close, "unloading abandoned");
    assert!(out.fingers[..3].iter().all(|f| f.bears_load));
    assert_eq!(out.fingers[0].goal, FingerGoal::contact(3.0));
    assert_eq!(run.step().phase, TaskPhase::Hold);
    let (out, _) = run.until(
        TaskPhase::Regrasp {
            step: 1,
            stage: MoveStage::Unload,
        },
        100,
    );
    assert_eq!(out.active_move.map(|m| m.finger), Some(1));
    assert_eq!(out.completed_steps, 1);
    // Stale inputs: back to closing on the current axes.
    let axes: Vec<AxisCommand> = run.s.axes().to_vec();
    run.s.recover();
    assert_eq!(run.s.phase(), TaskPhase::Close);
    let out = run.step();
    assert_eq!(out.phase, TaskPhase::Hold, "every finger in force mode");
    assert!(out.fingers[..3].iter().all(|f| f.bears_load));
    assert_eq!(run.s.axes(), &axes[..]);
}

/// A two-finger hand of the thesis's design (k_c = 10 N/mm) with a stale limit of 3.
fn two_finger_config(hold_periods: u32) -> HandConfig {
    let d = design(&thesis(10.0)).expect("design");
    HandConfig {
        fingers: vec![Gains::from(&d); 2],
        switching: Switching::Hysteresis,
        stale_limit_periods: 3,
        hold_periods,
        sequencer: seq_config(),
        grip: crate::GripStiffness::default(),
        contact_stiffness_n_per_m: 1e4,
    }
}

/// A sample of two fingers at `position_m` reading `force_n`, the approach complete.
fn two_finger_sample(position_m: f64, force_n: f64) -> PlantSample {
    PlantSample {
        num_fingers: 2,
        fingers: [meas(position_m, force_n); MAX_FINGERS],
        progress: PlantProgress {
            approach_complete: true,
            ..PlantProgress::default()
        },
        fault: false,
        time_s: 0.0,
    }
}

/// Inputs with a force-closure grasp ready and a synthesised track.
fn grasp_ready_inputs() -> SequencerInputs {
    SequencerInputs {
        plan: PlanInput {
            grasp_ready: true,
            ..PlanInput::default()
        },
        tracked: TrackStatus::Synthesised,
        ..SequencerInputs::default()
    }
}

#[test]
fn hand_goes_safe_on_stale_input_and_resumes() {
    let d = design(&thesis(10.0)).expect("design");
    let mut hand = HandController::new(two_finger_config(0)).expect("hand");
    let sample = two_finger_sample(-1e-3, 0.0);
    let inputs = grasp_ready_inputs();
    for _ in 0..3 {
        assert_eq!(
            hand.step(Some(&sample), &inputs, 1e-3).status,
            CommandStatus::Ok
        );
    }
    assert_eq!(hand.phase(), TaskPhase::Close);
    // Two more periods ride out on the last sample; the third (the limit, 3) is safe.
    assert_eq!(four_statuses(&mut hand, None, &inputs), RIDE_OUT_THEN_SAFE);
    let safe = hand.step(None, &inputs, 1e-3);
    assert_eq!(safe.fingers[0].mode, CommandMode::Off);
    assert_eq!(safe.fingers[0].actuator_force_n, 0.0);
    assert_eq!(safe.fingers[1].position_setpoint_m, -5e-3);
    let mut bad = sample;
    bad.fingers[1].force_n = f64::NAN;
    assert_eq!(
        hand.step(Some(&bad), &inputs, 1e-3).status,
        CommandStatus::Safe
    );
    assert_eq!(hand.invalid_inputs(), 1);
    let back = hand.step(Some(&sample), &inputs, 1e-3);
    assert_eq!(back.status, CommandStatus::Ok);
    assert_eq!(back.fingers[0].mode, CommandMode::Position);
    // A plant that reports a fault (a bridge that lost its device, a command it rejected):
    // no fresh input. One faulted sample is ridden out on the last good one; the limit's
    // worth in a row (3 here) is the safe state; back with the first sample without it.
    let faulted = PlantSample {
        fault: true,
        ..sample
    };
    assert_eq!(
        hand.step(Some(&faulted), &inputs, 1e-3).status,
        CommandStatus::Ok
    );
    assert_eq!(
        hand.step(Some(&sample), &inputs, 1e-3).status,
        CommandStatus::Ok
    );
    assert_eq!(
        four_statuses(&mut hand, Some(&faulted), &inputs),
        RIDE_OUT_THEN_SAFE
    );
    assert_eq!(
        hand.step(Some(&sample), &inputs, 1e-3).status,
        CommandStatus::Ok
    );
    // A plant whose clock goes back is a new one (a restarted simulator or device): the
    // fingers start over in position mode and the hand closes again.
    let pressed = PlantSample {
        time_s: 5.0,
        fingers: [meas(1e-4, 3.0); MAX_FINGERS],
        ..sample
    };
    for _ in 0..50 {
        hand.step(Some(&pressed), &inputs, 1e-3);
    }
    assert_eq!(hand.fingers()[0].mode(), Mode::Force);
    assert_eq!(hand.phase(), TaskPhase::Hold);
    assert_eq!(hand.plant_restarts(), 0);
    let restarted = PlantSample {
        time_s: 0.001,
        ..sample
    };
    let out = hand.step(Some(&restarted), &inputs, 1e-3);
    assert_eq!(hand.plant_restarts(), 1);
    assert_eq!(out.status, CommandStatus::Ok);
    assert_eq!(out.fingers[0].mode, CommandMode::Position);
    assert_eq!(hand.phase(), TaskPhase::Close);
    // A touch force at or below gamma1 would let the hysteresis leave force mode.
    let mut low_touch = seq_config();
    low_touch.timing.touch_force_n = d.gamma1_n;
    assert!(matches!(
        HandController::new(HandConfig {
            sequencer: low_touch,
            ..two_finger_config(0)
        }),
        Err(ControlError::InvalidConfig {
            field: "sequencer.touch_force_n",
            ..
        })
    ));
    assert!(HandController::new(HandConfig {
        fingers: vec![],
        ..two_finger_config(0)
    })
    .is_err());
}

#[test]
fn a_short_silence_holds_the_last_command_and_the_task_goes_on_a_long_one_closes_again() {
    let mut hand = HandController::new(two_finger_config(5)).expect("hand");
    let pressed = two_finger_sample(1e-4, 3.0);
    let inputs = grasp_ready_inputs();
    let mut last = hand.step(Some(&pressed), &inputs, 1e-3);
    for _ in 0..50 {
        last = hand.step(Some(&pressed), &inputs, 1e-3);
    }
    assert_eq!(hand.phase(), TaskPhase::Hold);
    assert_eq!(last.status, CommandStatus::Ok);
    // Periods 1-2 ride out, 3-7 hold the last command (the last ride-out's), 8 is safe.
    let run: Vec<HandCommand> = (0..8).map(|_| hand.step(None, &inputs, 1e-3)).collect();
    let statuses: Vec<CommandStatus> = run.iter().map(|c| c.status).collect();
    use CommandStatus::{Hold, Ok as Fine, Safe};
    assert_eq!(statuses, [Fine, Fine, Hold, Hold, Hold, Hold, Hold, Safe]);
    for held in &run[2..7] {
        for (h, f) in held.fingers[..2].iter().zip(&run[1].fingers) {
            assert_eq!(h.actuator_force_n, f.actuator_force_n);
            assert_eq!((h.mode, h.bears_load), (f.mode, f.bears_load));
            assert_eq!(h.axis.motion, FingerMotion::Hold);
        }
    }
    // Fresh input after the safe state: the hand closes again.
    hand.step(Some(&pressed), &inputs, 1e-3);
    assert_eq!(hand.phase(), TaskPhase::Close);
    for _ in 0..50 {
        hand.step(Some(&pressed), &inputs, 1e-3);
    }
    assert_eq!(hand.phase(), TaskPhase::Hold);
    // Fresh input within the hold: the task goes on where it was, the fingers in force mode.
    for _ in 0..6 {
        hand.step(None, &inputs, 1e-3);
    }
    let back = hand.step(Some(&pressed), &inputs, 1e-3);
    assert_eq!(back.status, CommandStatus::Ok);
    assert_eq!(hand.phase(), TaskPhase::Hold);
    assert!(back.fingers[..2]
        .iter()
        .all(|f| f.mode == CommandMode::Force));
}

#[test]
fn a_jump_waits_for_the_others_to_carry_the_allocation_without_it() {
    let jump_stage = |answers: bool| {
        let mut run = Run::new(two_move_plan());
        run.allocator_answers = answers;
        run.close_and_hold();
        let mut out = run.step();
        for _ in 0..3000 {
            out = run.step();
            if matches!(
                out.phase,
                TaskPhase::Regrasp {
                    stage: MoveStage::Move,
                    ..
                }
            ) {
                break;
            }
        }
        out
    };
    // The allocator's answer for fingers 1 and 2 alone arrives: finger 0 is placed.
    let out = jump_stage(true);
    assert_eq!(
        out.fingers[0].axis.motion,
        FingerMotion::Place,
        "{}",
        out.awaiting
    );
    // It never arrives (the last allocation still loads finger 0): finger 0 stays.
    let out = jump_stage(false);
    assert!(matches!(out.awaiting, Awaiting::Settle), "{}", out.awaiting);
    assert_eq!(
        out.phase,
        TaskPhase::Regrasp {
            step: 0,
            stage: MoveStage::Unload
        }
    );
}

/// The thesis's choices behind Table 4.1: p2/p1 = 1/400, k_p = 2 N/mm per unit mass, x1^d
/// twice the lower bound of (4.8), not capped.
fn thesis_table_4_1(kc_n_per_mm: f64) -> DesignRequest {
    let mut r = thesis(kc_n_per_mm);
    r.choices.kp_n_per_m = Some(2.0 * r.mass_kg);
    r.choices.x1d_factor = 2.0;
    r.choices.x1d_capped = false;
    r
}

#[test]
fn table_4_1_all_four_columns_with_the_thesis_choices() {
    // (k_c N/mm, x1^d mm, x2* mm/s, k_f) as printed. The row printed k_c = 10 is the design at
    // 25 N/mm (Fig. 4.14's stiffness): all three columns match there.
    for (kc, x1d, x2_star, kf) in [
        (1.0, 14.55821, 16.1757, 430.0),
        (5.0, 4.1208, 9.8115, 80.0),
        (25.0, 0.2934, 0.9054, 16.0),
        (20.0, 0.4530, 1.3727, 20.0),
        (50.0, 0.0736, 0.2360, 8.0),
        (100.0, 0.0182, 0.0596, 4.0),
        (200.0, 0.0045, 0.0149, 2.0),
        (500.0, 0.0007, 0.0024, 0.8),
    ] {
        let d = design(&thesis_table_4_1(kc)).expect("design");
        assert!(d.checks.iter().all(|c| c.satisfied), "kc {kc}");
        let got_x1d = d.x1d_m * 1e3;
        let got_x2 = d.impact_velocity_max_m_per_s * 1e3;
        // Printed to 4 decimals (half a unit: 5e-5), or 1e-5 relative for the 5-decimal row.
        let tol = |v: f64| 5e-5f64.max(1e-5 * v);
        assert!(
            (got_x1d - x1d).abs() <= tol(x1d),
            "kc {kc}: x1d {got_x1d} vs {x1d}"
        );
        assert!(
            (got_x2 - x2_star).abs() <= tol(x2_star),
            "kc {kc}: x2* {got_x2} vs {x2_star}"
        );
        assert!(
            (d.kf - kf).abs() <= 0.01 * kf,
            "kc {kc}: kf {} vs {kf}",
            d.kf
        );
    }
    // At the printed 10 N/mm none of the three columns matches.
    let d = design(&thesis_table_4_1(10.0)).expect("design");
    assert!((d.kf - 16.0).abs() > 0.5 * 16.0);
    assert!((d.impact_velocity_max_m_per_s * 1e3 - 0.9054).abs() > 1.0);
    assert!((d.x1d_m * 1e3 - 0.2934).abs() > 1.0);
}

#[test]
fn x1d_cap_is_a_choice() {
    // k_c = 5 N/mm, k_p = 1 N/mm: twice the (4.8) bound lies beyond x1^P = x1^F, so the cap
    // binds; without it x1^d is exactly twice the bound.
    let capped = design(&thesis(5.0)).expect("capped");
    let mut r = thesis(5.0);
    r.choices.x1d_capped = false;
    let free = design(&r).expect("free");
    assert!(
        free.x1d_m > capped.x1d_m * 1.01,
        "{} {}",
        free.x1d_m,
        capped.x1d_m
    );
    assert!((capped.x1p_m - capped.x1f_m).abs() < 1e-12);
    let x1d_min = free.gamma2_interval_n.0 * (free.kp_n_per_m + r.kc_n_per_m)
        / (free.kp_n_per_m * r.kc_n_per_m);
    assert!((free.x1d_m - 2.0 * x1d_min).abs() < 1e-12 * free.x1d_m);
    assert!(free.checks.iter().all(|c| c.satisfied));
}

#[test]
fn detection_filter_off_is_the_bare_hysteresis() {
    let mut r = thesis(10.0);
    r.force_noise_sigma_n = 0.5;
    let filtered = design(&r).expect("filtered");
    assert!(filtered.detection_filter_time_constant_s > 0.0);
    r.choices.detection_filter = false;
    let bare = design(&r).expect("bare");
    assert_eq!(bare.detection_filter_time_constant_s, 0.0);
    // Without a filter the switch sees the raw force: one sample at gamma2 switches.
    let mut c = FingerController::new(Gains::from(&bare), Switching::Hysteresis);
    let goal = FingerGoal::contact(5.0);
    c.step(&meas(-1e-3, 0.0), goal, 1e-3).expect("step");
    let out = c.step(&meas(0.0, bare.gamma2_n), goal, 1e-3).expect("step");
    assert_eq!(out.mode, Mode::Force);
    let mut c = FingerController::new(Gains::from(&filtered), Switching::Hysteresis);
    c.step(&meas(-1e-3, 0.0), goal, 1e-3).expect("step");
    let out = c
        .step(&meas(0.0, filtered.gamma2_n), goal, 1e-3)
        .expect("step");
    assert_eq!(out.mode, Mode::Position, "the filter delays the switch");
}

#[test]
fn saturated_proof_as_printed_has_c3_identically_zero() {
    // Sec. 4.7.3 as printed: k2F k3F = k1F^2 and k4F = k1F - b_c make c3 vanish for every
    // stiffness and force gain, so w̄_F1 (divided by |c3^2 - 2 c3 c4|) is unbounded; Remarks
    // 4.7.2 / 4.7.4 (a second form of a_P, a_F) agree with the first where both are defined.
    for kc in [5.0, 10.0, 50.0] {
        let mut r = thesis_table_4_1(kc);
        r.choices.saturated = true;
        let d = design(&r).expect("design");
        let p = crate::design::saturated_proof(&d).expect("proof");
        let (k1f, k4f) = (p.k_force[0], p.k_force[3]);
        assert!(p.c34.0.abs() <= 1e-9 * k1f * k4f, "kc {kc}: c3 {}", p.c34.0);
        assert!(
            !p.w_force_bar.0.is_finite() || p.w_force_bar.0 > 1e6,
            "kc {kc}"
        );
        let named = |name: &str| {
            p.checks
                .iter()
                .find(|c| c.constraint == name)
                .expect(name)
                .satisfied
        };
        assert!(!named("(4.30) c3 != 0"));
        assert!(named("Remark 4.7.4"));
        assert!(named("(4.7.1) b_P > 0") && named("(4.7.1) c_P > 0"));
        assert_eq!(named("Remark 4.7.2"), p.radicands.0 >= 0.0, "kc {kc}");
    }
    // Without saturation levels there is nothing to evaluate.
    let d = design(&thesis(10.0)).expect("design");
    assert!(matches!(
        crate::design::saturated_proof(&d),
        Err(DesignError::InvalidInput {
            field: "design.saturated",
            ..
        })
    ));
}
