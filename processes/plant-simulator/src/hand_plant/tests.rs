//! Tests of the hand plant on the default model (the thesis ellipse, three fingers), with
//! 1 kg fingers where a test needs them to settle fast (k = 1e4 N/m, b = 300 N s/m: 100 rad/s,
//! overdamped).

use super::*;
use crate::grasp::PreShape;
use dexpipe_world::Model;

fn config(finger_mass_kg: f64) -> HandPlantConfig {
    let mut model = Model::default();
    model.hand.finger_mass_kg = finger_mass_kg;
    HandPlantConfig::from_model(&model).expect("the default model")
}

fn push(force_n: f64) -> FingerCommand {
    FingerCommand {
        actuator_force_n: force_n,
        mode: FingerMode::Force,
        ..FingerCommand::default()
    }
}

#[test]
fn the_fingers_start_around_the_object_outside_it_on_axes_toward_the_centroid() {
    let mut plant = HandPlant::new(config(1.0)).expect("plant");
    let state = plant.state();
    assert_eq!(state.num_fingers, 3);
    assert_eq!(state.verdict, Verdict::Free);
    let top = state.truth.contacts[0].expect("finger 0").axis;
    // Finger 0 above the 4 x 12 cm ellipse, closing downward.
    assert!((top.origin_world_m[0]).abs() < 1e-12 && (top.origin_world_m[1] - 0.06).abs() < 1e-5);
    assert!((top.direction_world[1] + 1.0).abs() < 1e-12);
    for (i, f) in state.fingers[..3].iter().enumerate() {
        assert_eq!(f.position_m, -1e-3, "finger {i}");
        assert!(!f.in_contact && !f.moving && f.preshape_id == 0);
    }
    assert_eq!(state.world_from_object[0][0], 1.0);
    assert_eq!(state.world_from_object[3][3], 1.0);
}

#[test]
fn a_finger_closing_under_a_constant_force_touches_and_reads_the_force() {
    let mut plant = HandPlant::new(config(1.0)).expect("plant");
    let commands = [push(5.0), push(0.0), push(0.0)];
    plant
        .apply_command(&commands, HandPhase::NotHolding, false)
        .expect("valid");
    for _ in 0..500 {
        plant.step().expect("step");
    }
    let state = plant.state();
    let f = state.fingers[0];
    assert!(f.in_contact, "{f:?}");
    assert!((f.force_n - 5.0).abs() < 1e-3, "{f:?}");
    // The supported object did not move under the push.
    assert_eq!(state.verdict, Verdict::Free);
    assert_eq!(state.world_from_object[1][3], 0.0);
    assert!(!state.fingers[1].in_contact);
}

#[test]
fn bad_commands_are_rejected_counted_and_the_last_valid_one_kept() {
    let mut plant = HandPlant::new(config(1.0)).expect("plant");
    let good = [push(2.0); 3];
    plant
        .apply_command(&good, HandPhase::NotHolding, false)
        .expect("valid");
    let mut nan = good;
    nan[1].actuator_force_n = f64::NAN;
    assert!(matches!(
        plant.apply_command(&nan, HandPhase::NotHolding, false),
        Err(PlantError::RejectedCommand {
            field: "fingers.actuator_force_n",
            ..
        })
    ));
    assert!(plant
        .apply_command(&good[..2], HandPhase::NotHolding, false)
        .is_err());
    let mut off_boundary = good;
    off_boundary[2].motion = FingerMotion::Place;
    off_boundary[2].preshape_id = 1;
    off_boundary[2].preshape = PreShape {
        point_m: [0.025, 0.0],
        inward_direction: [-1.0, 0.0],
    };
    assert!(matches!(
        plant.apply_command(&off_boundary, HandPhase::Holding, false),
        Err(PlantError::RejectedPreShape { finger: 2, .. })
    ));
    let mut outward = off_boundary;
    outward[2].preshape = PreShape {
        point_m: [0.02, 0.0],
        inward_direction: [1.0, 0.0],
    };
    assert!(plant
        .apply_command(&outward, HandPhase::Holding, false)
        .is_err());
    assert_eq!(plant.rejected_commands(), 4);
    let (applied, safe) = plant.applied_command();
    assert!(!safe && applied.iter().all(|c| *c == push(2.0)));
    assert!(
        plant.grasp().is_supported(),
        "a rejected Hold releases nothing"
    );
    let state = plant.state();
    assert_eq!(state.status, PlantStatus::Fault);
    assert_eq!(state.rejected_commands, 4);
    plant
        .apply_command(&good, HandPhase::NotHolding, false)
        .expect("valid");
    assert_eq!(plant.state().status, PlantStatus::Ok);
}

#[test]
fn a_safe_command_retracts_every_finger_with_the_plants_own_servo() {
    let mut plant = HandPlant::new(config(1.0)).expect("plant");
    // Press in first, then go safe with a set-point 10 mm outside.
    plant
        .apply_command(&[push(5.0); 3], HandPhase::NotHolding, false)
        .expect("valid");
    for _ in 0..2000 {
        plant.step().expect("step");
    }
    assert!(plant.state().fingers[0].in_contact);
    let retract = FingerCommand {
        actuator_force_n: 100.0,
        position_setpoint_m: -0.01,
        ..push(100.0)
    };
    plant
        .apply_command(&[retract; 3], HandPhase::Holding, true)
        .expect("valid");
    assert!(
        plant.grasp().is_supported(),
        "a safe command releases nothing"
    );
    for _ in 0..5000 {
        plant.step().expect("step");
    }
    for f in &plant.state().fingers[..3] {
        assert!((f.position_m + 0.01).abs() < 1e-4, "{f:?}");
        assert!(!f.in_contact);
    }
}

#[test]
fn measurement_noise_has_the_configured_sigma_and_is_seeded() {
    let make = |seed| {
        let mut c = config(1.0);
        c.noise = NoiseConfig {
            force_sigma_n: 2.0,
            position_sigma_m: 1e-3,
            velocity_sigma_m_per_s: 0.0,
            seed,
        };
        HandPlant::new(c).expect("plant")
    };
    let sample = |plant: &mut HandPlant| {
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
fn a_place_motion_is_reported_moving_then_reached() {
    let mut plant = HandPlant::new(config(1.0)).expect("plant");
    let mut commands = [FingerCommand::default(); 3];
    // Finger 0 to the ellipse's right side, 2 cm away and a quarter turn (0.79 s at 2 rad/s).
    commands[0].motion = FingerMotion::Place;
    commands[0].preshape_id = 7;
    commands[0].preshape = PreShape {
        point_m: [0.02, 0.0],
        inward_direction: [-1.0, 0.0],
    };
    // Finger 1 keeps its axis under a new id: reached at once.
    commands[1].preshape_id = 3;
    plant
        .apply_command(&commands, HandPhase::NotHolding, false)
        .expect("valid");
    let state = plant.state();
    assert!(state.fingers[0].moving && state.fingers[0].preshape_id == 0);
    assert_eq!(state.fingers[1].preshape_id, 3);
    let mut reached_s = None;
    for _ in 0..1000 {
        plant.step().expect("step");
        let f = plant.state().fingers[0];
        if f.preshape_id == 7 {
            assert!(!f.moving);
            reached_s = Some(plant.time_s());
            break;
        }
        assert!(f.moving);
    }
    let reached_s = reached_s.expect("reached");
    assert!(
        (reached_s - std::f64::consts::FRAC_PI_4).abs() < 2e-3,
        "{reached_s}"
    );
    // The same id again starts nothing.
    plant
        .apply_command(&commands, HandPhase::NotHolding, false)
        .expect("valid");
    assert!(!plant.state().fingers[0].moving);
}

#[test]
fn the_support_is_released_at_the_first_hold_and_the_verdict_follows_the_object() {
    // The fingers are placed on the thesis ellipse's waist (the sides, 1.5 m g each) and under
    // it (0.5 m g), close, then the task reports Hold: side friction 2 mu 1.5 m g = 0.9 m g
    // at mu = 0.3 plus the bottom push carry the weight with margin. (The initial axes are no
    // grasp: on the tall ellipse the lower two are outside the friction cone.)
    let weight_n = 0.1 * 9.81;
    let placed = |id, point_m, inward_direction, force_n| FingerCommand {
        motion: FingerMotion::Place,
        preshape_id: id,
        preshape: PreShape {
            point_m,
            inward_direction,
        },
        ..push(force_n)
    };
    let forces = [
        placed(1, [0.02, 0.0], [-1.0, 0.0], 1.5 * weight_n),
        placed(1, [-0.02, 0.0], [1.0, 0.0], 1.5 * weight_n),
        placed(1, [0.0, -0.06], [0.0, 1.0], 0.5 * weight_n),
    ];
    let mut plant = HandPlant::new(config(1.0)).expect("plant");
    plant
        .apply_command(&forces, HandPhase::NotHolding, false)
        .expect("valid");
    for _ in 0..1000 {
        plant.step().expect("step");
    }
    let state = plant.state();
    assert_eq!(state.verdict, Verdict::Free);
    assert!(state.fingers[..3]
        .iter()
        .all(|f| f.in_contact && f.preshape_id == 1));
    plant
        .apply_command(&forces, HandPhase::Holding, false)
        .expect("valid");
    for _ in 0..500 {
        plant.step().expect("step");
    }
    let state = plant.state();
    eprintln!("held: {:?}", state.truth);
    assert_eq!(state.verdict, Verdict::Held);
    assert_eq!(state.first_slip_ns, None);
    assert!(state.max_displacement_m < 1e-3);
    // Without a finger on it the released object falls out of the hand.
    let mut empty = HandPlant::new(config(1.0)).expect("plant");
    empty
        .apply_command(&[push(0.0); 3], HandPhase::Holding, false)
        .expect("valid");
    empty.step().expect("step");
    let state = empty.state();
    assert_eq!(state.verdict, Verdict::Dropped);
    assert_eq!(state.first_slip_ns, Some(1_000_000));
}
