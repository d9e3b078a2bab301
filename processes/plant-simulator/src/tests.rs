use super::*;

fn finger(kind: ContactKind, x0: f64, v0: f64) -> FingerConfig {
    FingerConfig {
        mass_kg: 1000.0,
        contact: ContactModel {
            stiffness_n_per_m: 1e4,
            damping_ns_per_m: 300.0,
            kind,
        },
        initial_position_m: x0,
        initial_velocity_m_per_s: v0,
    }
}

fn push(plant: &mut Plant, u: f64) {
    let n = plant.num_fingers();
    let cmd = vec![
        FingerCommand {
            actuator_force_n: u,
            position_setpoint_m: 0.0,
            mode: FingerMode::Force,
        };
        n
    ];
    plant.apply_command(&cmd, false).expect("valid command");
}

#[test]
fn free_flight_is_exact_for_a_constant_force() {
    let mut plant = Plant::new(PlantConfig::single_finger(finger(
        ContactKind::KelvinVoigt,
        -1.0,
        0.0,
    )))
    .expect("plant");
    push(&mut plant, 10.0); // a = 0.01 m/s^2
    for _ in 0..1000 {
        plant.step(1e-3).expect("step");
    }
    let t = plant.state().truth[0];
    assert!(
        (t.position_m - (-1.0 + 0.5 * 0.01)).abs() < 1e-12,
        "{}",
        t.position_m
    );
    assert!((t.velocity_m_per_s - 0.01).abs() < 1e-12);
    assert!((plant.time_s() - 1.0).abs() < 1e-9);
}

#[test]
fn contact_settles_at_force_balance_and_substeps_converge() {
    let run = |substeps: u32| {
        let mut cfg = PlantConfig::single_finger(finger(ContactKind::KelvinVoigt, 0.0, 0.0));
        cfg.substeps = substeps;
        let mut plant = Plant::new(cfg).expect("plant");
        push(&mut plant, 5.0);
        let mut trace = Vec::new();
        for _ in 0..60_000 {
            plant.step(1e-3).expect("step");
            trace.push(plant.state().truth[0].position_m);
        }
        trace
    };
    let coarse = run(1);
    let fine = run(50);
    // Static balance k_c x = u.
    let last = *fine.last().expect("trace");
    assert!((last - 5e-4).abs() < 1e-7, "{last}");
    let worst = coarse
        .iter()
        .zip(&fine)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-9,
        "RK4 at 1 kHz vs 50 sub-steps differ by {worst}"
    );
}

#[test]
fn unilateral_surface_never_pulls_kelvin_voigt_does() {
    // Start pressed in and moving out fast: the viscous term dominates.
    let min_force = |kind| {
        let mut plant =
            Plant::new(PlantConfig::single_finger(finger(kind, 1e-4, -0.05))).expect("plant");
        push(&mut plant, 0.0);
        let mut lowest = f64::INFINITY;
        for _ in 0..200 {
            plant.step(1e-3).expect("step");
            lowest = lowest.min(plant.state().truth[0].force_n);
        }
        lowest
    };
    assert!(min_force(ContactKind::KelvinVoigt) < -1.0);
    assert!(min_force(ContactKind::Unilateral) >= 0.0);
}

#[test]
fn nan_command_is_rejected_counted_and_the_last_valid_one_kept() {
    let mut plant = Plant::new(PlantConfig::single_finger(finger(
        ContactKind::Unilateral,
        -1.0,
        0.0,
    )))
    .expect("plant");
    push(&mut plant, 10.0);
    let bad = [FingerCommand {
        actuator_force_n: f64::NAN,
        position_setpoint_m: 0.0,
        mode: FingerMode::Force,
    }];
    let err = plant
        .apply_command(&bad, false)
        .expect_err("NaN must be rejected");
    assert!(matches!(
        err,
        PlantError::RejectedCommand {
            field: "fingers.actuator_force_n",
            ..
        }
    ));
    assert!(plant.apply_command(&[], false).is_err());
    assert_eq!(plant.rejected_commands(), 2);
    assert_eq!(plant.applied_command().0[0].actuator_force_n, 10.0);
    let state = plant.state();
    assert_eq!(state.status, PlantStatus::Fault);
    assert_eq!(state.rejected_commands, 2);
    for _ in 0..1000 {
        plant.step(1e-3).expect("step");
    }
    assert!((plant.state().truth[0].velocity_m_per_s - 0.01).abs() < 1e-12);
    push(&mut plant, 0.0);
    assert_eq!(plant.state().status, PlantStatus::Ok);
}

#[test]
fn safe_command_retracts_the_finger() {
    let mut plant = Plant::new(PlantConfig::single_finger(finger(
        ContactKind::Unilateral,
        1e-3,
        0.0,
    )))
    .expect("plant");
    let cmd = [FingerCommand {
        actuator_force_n: 100.0,
        position_setpoint_m: -0.01,
        mode: FingerMode::Force,
    }];
    plant.apply_command(&cmd, true).expect("valid");
    for _ in 0..5000 {
        plant.step(1e-3).expect("step");
    }
    let t = plant.state().truth[0];
    assert!((t.position_m + 0.01).abs() < 1e-4, "{}", t.position_m);
    assert!(!t.in_contact);
}

#[test]
fn invalid_step_and_config_are_errors() {
    let mut plant = Plant::new(PlantConfig::single_finger(finger(
        ContactKind::Unilateral,
        0.0,
        0.0,
    )))
    .expect("plant");
    for dt in [0.0, -1e-3, f64::NAN, 2.0] {
        assert!(matches!(
            plant.step(dt),
            Err(PlantError::InvalidStep { .. })
        ));
    }
    let mut cfg = PlantConfig::single_finger(finger(ContactKind::Unilateral, 0.0, 0.0));
    cfg.fingers[0].mass_kg = 0.0;
    let err = Plant::new(cfg).expect_err("zero mass");
    assert!(err.to_string().contains("fingers[0].mass_kg"), "{err}");
    let mut cfg = PlantConfig::single_finger(finger(ContactKind::Unilateral, 0.0, 0.0));
    cfg.fingers = vec![cfg.fingers[0]; 5];
    assert!(Plant::new(cfg).is_err());
}

#[test]
fn measurement_noise_has_the_configured_sigma_and_is_seeded() {
    let make = |seed| {
        let mut cfg = PlantConfig::single_finger(finger(ContactKind::Unilateral, -1.0, 0.0));
        cfg.noise = NoiseConfig {
            force_sigma_n: 2.0,
            position_sigma_m: 1e-3,
            velocity_sigma_m_per_s: 0.0,
            seed,
        };
        Plant::new(cfg).expect("plant")
    };
    let sample = |plant: &mut Plant| {
        (0..20_000)
            .map(|_| plant.state().fingers[0])
            .collect::<Vec<_>>()
    };
    let a = sample(&mut make(3));
    let b = sample(&mut make(3));
    let c = sample(&mut make(4));
    assert_eq!(a, b);
    assert_ne!(a, c);
    let sd = |xs: Vec<f64>| {
        let m = xs.iter().sum::<f64>() / xs.len() as f64;
        (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / xs.len() as f64).sqrt()
    };
    let force_sd = sd(a.iter().map(|f| f.force_n).collect());
    let pos_sd = sd(a.iter().map(|f| f.position_m).collect());
    assert!((force_sd - 2.0).abs() < 0.05, "{force_sd}");
    assert!((pos_sd - 1e-3).abs() < 3e-5, "{pos_sd}");
    assert!(a.iter().all(|f| f.velocity_m_per_s == 0.0));
}

#[test]
fn held_slipping_free() {
    let grip = GripConfig::default(); // weight 0.981 N, mu 0.3: needs 3.27 N of normal force.
    let touch = |force_n| FingerTruth {
        position_m: 1e-4,
        velocity_m_per_s: 0.0,
        force_n,
        in_contact: true,
    };
    let away = FingerTruth {
        position_m: -1e-3,
        velocity_m_per_s: 0.0,
        force_n: 0.0,
        in_contact: false,
    };
    assert_eq!(grip_status(&grip, &[away, away]), ObjectStatus::Free);
    assert_eq!(
        grip_status(&grip, &[touch(2.0), touch(2.0)]),
        ObjectStatus::Held
    );
    assert_eq!(
        grip_status(&grip, &[touch(1.0), touch(1.0)]),
        ObjectStatus::Slipping
    );
    assert_eq!(
        grip_status(&grip, &[touch(10.0), away]),
        ObjectStatus::Slipping
    );
}

#[test]
fn camera_approach_and_object_turn() {
    let path = CameraPath::straight_approach([0.0, 0.0, 0.5], [0.0, 0.0, 0.2], 2.0).expect("path");
    let at = |t: f64| path.world_from_camera(t);
    assert_eq!(at(-1.0)[2][3], 0.5);
    assert!((at(1.0)[2][3] - 0.35).abs() < 1e-12);
    assert_eq!(at(5.0)[2][3], 0.2);
    // Optical axis (third column) points down.
    assert_eq!(
        [at(0.0)[0][2], at(0.0)[1][2], at(0.0)[2][2]],
        [0.0, 0.0, -1.0]
    );
    // Eased: slow at both ends.
    let early = at(0.0)[2][3] - at(0.1)[2][3];
    let middle = at(0.95)[2][3] - at(1.05)[2][3];
    assert!(early < 0.2 * middle);
    assert!(CameraPath::new(vec![]).is_err());

    let object = ObjectPath::new(
        [0.0; 3],
        0.0,
        [1.0, 0.0, 0.0],
        vec![
            ObjectKeyframe {
                time_s: 1.0,
                angle_rad: 0.0,
            },
            ObjectKeyframe {
                time_s: 3.0,
                angle_rad: std::f64::consts::FRAC_PI_2,
            },
        ],
    )
    .expect("path");
    let r = object.world_from_object(3.0);
    // y axis of the object turns onto world z.
    assert!((r[2][1] - 1.0).abs() < 1e-12 && r[1][1].abs() < 1e-12);
    assert_eq!(object.angle_rad(0.5), 0.0);
    // The world's yaw turns the object in its plane: its x axis onto the world's y.
    let yawed = ObjectPath::new(
        [0.1, 0.0, 0.0],
        std::f64::consts::FRAC_PI_2,
        [1.0, 0.0, 0.0],
        vec![ObjectKeyframe {
            time_s: 0.0,
            angle_rad: 0.0,
        }],
    )
    .expect("path");
    let m = yawed.world_from_object(0.0);
    assert!((m[1][0] - 1.0).abs() < 1e-12 && m[0][0].abs() < 1e-12);
    assert_eq!(m[0][3], 0.1);

    let mut cfg = PlantConfig::single_finger(finger(ContactKind::Unilateral, -1.0, 0.0));
    cfg.camera_path = path;
    let mut plant = Plant::new(cfg).expect("plant");
    assert!(!plant.state().approach_complete);
    for _ in 0..2000 {
        plant.step(1e-3).expect("step");
    }
    assert!(plant.state().approach_complete);
}
