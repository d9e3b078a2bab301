use super::*;
use crate::control::LowPass;
use proptest::prelude::*;

fn thesis(kc_n_per_mm: f64) -> DesignRequest {
    DesignRequest::new(kc_n_per_mm * 1e3, 300.0, 1000.0, 5.0)
}

#[test]
fn table_4_1_kf_and_impact_velocity_are_reproduced() {
    // (k_c N/mm, x2* mm/s, k_f) from Table 4.1, with p2/p1 = 1/400. The row k_c = 10 N/mm
    // (x2* = 0.9054, k_f = 16) is not consistent with the others: with k_f = 16 the same
    // construction gives x2* = 2.08 mm/s (p2/p1 = 1/160), so it is left out; the row k_c = 1
    // matches with p2/p1 = 1/430 (its k_f = 430 is the printed value).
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

#[test]
fn hysteresis_switches_at_gamma2_up_and_gamma1_down() {
    let mut c = FingerController::new(gains(), Switching::Hysteresis);
    let goal = FingerGoal::Contact {
        force_setpoint_n: 5.0,
    };
    let forces = [0.0, 0.3, 0.39, 0.4, 0.3, 0.21, 0.2, 0.3, 0.39];
    let expect = [
        Mode::Position,
        Mode::Position,
        Mode::Position,
        Mode::Force,
        Mode::Force,
        Mode::Force,
        Mode::Position,
        Mode::Position,
        Mode::Position,
    ];
    for (f, q) in forces.iter().zip(expect) {
        let out = c.step(&meas(0.0, *f), goal, 1e-3).expect("step");
        assert_eq!(out.mode, q, "force {f}");
    }
    assert_eq!(c.switches(), 2);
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
    c.step(
        &meas(1e-4, 5.0),
        FingerGoal::Contact {
            force_setpoint_n: 5.0,
        },
        1e-3,
    )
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
    let goal = FingerGoal::Contact {
        force_setpoint_n: 5.0,
    };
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
    let mut w = StaleInputWatchdog::new(3);
    assert_eq!(w.tick(true), InputHealth::Fresh);
    assert_eq!(w.tick(false), InputHealth::Fresh);
    assert_eq!(w.tick(false), InputHealth::Fresh);
    assert_eq!(w.tick(false), InputHealth::Stale);
    assert_eq!(w.tick(false), InputHealth::Stale);
    assert_eq!(w.faults(), 1);
    assert_eq!(w.tick(true), InputHealth::Fresh);
    assert_eq!(w.missed_periods(), 0);
}

fn seq_config() -> SequencerConfig {
    SequencerConfig {
        num_fingers: 3,
        default_force_n: 2.0,
        timing: TaskTiming {
            open_position_m: -5e-3,
            hold_s: 0.5,
            slide_s: 0.2,
            jump_off_s: 0.3,
            release: true,
        },
    }
}

#[test]
fn sequencer_runs_the_task_phases() {
    let mut s = Sequencer::new(seq_config());
    let dt = 0.01;
    let mut inputs = SequencerInputs {
        plan: PlanInput {
            grasp_ready: true,
            moves: vec![
                RegraspMove {
                    finger: 1,
                    kind: MoveKind::Slide,
                },
                RegraspMove {
                    finger: 2,
                    kind: MoveKind::Jump,
                },
            ],
        },
        normal_forces_n: Some([3.0, 4.0, f64::NAN, 0.0]),
        ..SequencerInputs::default()
    };
    let pos = [Mode::Position; 3];
    let force = [Mode::Force; 3];
    assert_eq!(
        s.update(&inputs, inputs.approach_complete, &pos, dt).phase,
        TaskPhase::Approach
    );
    inputs.approach_complete = true;
    assert_eq!(
        s.update(&inputs, inputs.approach_complete, &pos, dt).phase,
        TaskPhase::Approach,
        "nothing tracked yet"
    );
    inputs.tracked = TrackStatus::Translated;
    let out = s.update(&inputs, inputs.approach_complete, &pos, dt);
    assert_eq!(out.phase, TaskPhase::Close);
    assert_eq!(
        out.goals[0],
        FingerGoal::Contact {
            force_setpoint_n: 3.0
        }
    );
    assert_eq!(
        out.goals[2],
        FingerGoal::Contact {
            force_setpoint_n: 2.0
        },
        "NaN set-point -> default"
    );
    assert_eq!(
        s.update(
            &inputs,
            inputs.approach_complete,
            &[Mode::Force, Mode::Position, Mode::Force],
            dt
        )
        .phase,
        TaskPhase::Close
    );
    assert_eq!(
        s.update(&inputs, inputs.approach_complete, &force, dt)
            .phase,
        TaskPhase::Hold
    );
    let mut phase = TaskPhase::Hold;
    for _ in 0..60 {
        phase = s
            .update(&inputs, inputs.approach_complete, &force, dt)
            .phase;
    }
    assert_eq!(phase, TaskPhase::Regrasp { step: 0 });
    for _ in 0..25 {
        phase = s
            .update(&inputs, inputs.approach_complete, &force, dt)
            .phase;
    }
    assert_eq!(phase, TaskPhase::Regrasp { step: 1 });
    // The jumping finger is told to open; once it is in position mode and has been off for
    // jump_off_s it is told to re-contact; the step ends when it is in force mode again.
    let out = s.update(&inputs, inputs.approach_complete, &force, dt);
    assert_eq!(out.goals[2], FingerGoal::Retract { position_m: -5e-3 });
    assert!(matches!(out.goals[0], FingerGoal::Contact { .. }));
    let lifted = [Mode::Force, Mode::Force, Mode::Position];
    for _ in 0..40 {
        s.update(&inputs, inputs.approach_complete, &lifted, dt);
    }
    let out = s.update(&inputs, inputs.approach_complete, &lifted, dt);
    assert!(matches!(out.goals[2], FingerGoal::Contact { .. }));
    assert_eq!(out.phase, TaskPhase::Regrasp { step: 1 });
    assert_eq!(
        s.update(&inputs, inputs.approach_complete, &force, dt)
            .phase,
        TaskPhase::Release
    );
    assert_eq!(
        s.update(&inputs, inputs.approach_complete, &force, dt)
            .goals[0],
        FingerGoal::Retract { position_m: -5e-3 }
    );
    assert_eq!(
        s.update(&inputs, inputs.approach_complete, &pos, dt).phase,
        TaskPhase::Done
    );
}

#[test]
fn hand_goes_safe_on_stale_input_and_resumes() {
    let d = design(&thesis(10.0)).expect("design");
    let mut hand = HandController::new(HandConfig {
        fingers: vec![Gains::from(&d); 2],
        switching: Switching::Hysteresis,
        stale_limit_periods: 3,
        sequencer: seq_config(),
    })
    .expect("hand");
    let sample = PlantSample {
        approach_complete: true,
        num_fingers: 2,
        fingers: [meas(-1e-3, 0.0); MAX_FINGERS],
    };
    let inputs = SequencerInputs {
        plan: PlanInput {
            grasp_ready: true,
            moves: vec![],
        },
        tracked: TrackStatus::Synthesised,
        ..SequencerInputs::default()
    };
    for _ in 0..3 {
        assert_eq!(
            hand.step(Some(&sample), &inputs, 1e-3).status,
            CommandStatus::Ok
        );
    }
    assert_eq!(hand.phase(), TaskPhase::Close);
    let statuses: Vec<CommandStatus> = (0..4)
        .map(|_| hand.step(None, &inputs, 1e-3).status)
        .collect();
    assert_eq!(
        statuses,
        [
            CommandStatus::Ok,
            CommandStatus::Ok,
            CommandStatus::Safe,
            CommandStatus::Safe
        ]
    );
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
    assert!(HandController::new(HandConfig {
        fingers: vec![],
        switching: Switching::Hysteresis,
        stale_limit_periods: 3,
        sequencer: seq_config(),
    })
    .is_err());
}
