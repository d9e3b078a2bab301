//! The node without sockets or IPC: settings, the mappings, the deadline's Fault.

use super::*;
use ipc_types::{CommandStatus, ControlMode, FingerMotion, ObjectStatus, PlantStatus, TaskPhase};

#[test]
fn defaults_validate_and_bad_keys_are_named() {
    let s: BridgeSettings = toml::from_str("").expect("empty");
    assert_eq!(s, BridgeSettings::default());
    s.validate(&Model::default()).expect("valid");
    assert_eq!(s.deadline(&Model::default()), Duration::from_millis(3));
    assert!(toml::from_str::<BridgeSettings>("deadline = 3").is_err());
    let key = |text: &str| {
        toml::from_str::<BridgeSettings>(text)
            .expect("parse")
            .validate(&Model::default())
            .expect_err("invalid")
            .key
    };
    assert_eq!(key("device_address = \"hand:1\""), "device_address");
    assert_eq!(key("local_address = \"127.0.0.1\""), "local_address");
    assert_eq!(
        key("receive_deadline_periods = 0"),
        "receive_deadline_periods"
    );
}

fn command() -> ControlCommand {
    let mut c = ControlCommand {
        phase: TaskPhase::Hold.to_wire(),
        status: CommandStatus::Ok.to_wire(),
        num_fingers: 3,
        ..ControlCommand::default()
    };
    for (i, f) in c.fingers[..3].iter_mut().enumerate() {
        f.actuator_force_n = 1.0 + i as f64;
        f.position_setpoint_m = 2e-3;
        f.force_setpoint_n = 5.0;
        f.mode = ControlMode::Force.to_wire();
        f.motion = FingerMotion::Slide.to_wire();
        f.preshape_id = 4;
        f.bears_load = 1;
        f.preshape_point_m = [0.01, 0.02];
        f.preshape_direction = [0.0, -1.0];
    }
    c
}

#[test]
fn a_command_crosses_the_wire_unchanged() {
    let mut bridge = BridgeNode::new(7, Duration::from_millis(3));
    let c = command();
    let frame = bridge.on_command(5, &c);
    assert_eq!((frame.header.seq, frame.header.session), (1, 7));
    let Ok(plant_bridge::Frame::Command(back)) = plant_bridge::decode(&frame.encode()) else {
        panic!("decodes");
    };
    let mut again = control_command(&back);
    assert_eq!(again.header.seq, 1);
    again.header = c.header;
    assert_eq!(again, c);
    assert_eq!(bridge.on_command(6, &c).header.seq, 2);
}

fn plant_state() -> PlantState {
    let mut m = PlantState {
        num_fingers: 3,
        object_status: ObjectStatus::Held.to_wire(),
        status: PlantStatus::Ok.to_wire(),
        rejected_commands: 1,
        approach_complete: 1,
        sim_time_ns: 77,
        max_displacement_m: 1e-4,
        max_rotation_rad: 2e-3,
        first_slip_ns: 0,
        ..PlantState::default()
    };
    for (i, f) in m.fingers[..3].iter_mut().enumerate() {
        f.position_m = 1e-4 * i as f64;
        f.velocity_m_per_s = 0.001;
        f.force_n = 5.0;
        f.in_contact = 1;
        f.preshape_id = 2;
        f.sliding = u32::from(i == 2);
        f.tangential_force_n = 0.3;
    }
    m.world_from_camera[0][3] = 0.1;
    m.world_from_object[1][3] = 0.01;
    m
}

#[test]
fn a_simulated_state_crosses_the_wire_unchanged_and_a_device_sends_no_truths() {
    let m = plant_state();
    let mut frame = state_frame(&m);
    frame.header = Header {
        session: 3,
        seq: 1,
        stamp_ns: m.sim_time_ns,
    };
    let mut bridge = BridgeNode::new(7, Duration::from_millis(3));
    let got = bridge
        .on_datagram(10, &frame.encode(), true)
        .expect("accepted");
    let mut back = PlantState::default();
    fill_state(&got, &mut back);
    assert_eq!(back, m);
    // A real device: no simulation extension, so no verdict, no slip, no object pose.
    frame.simulation = None;
    frame.header.seq = 2;
    let got = bridge
        .on_datagram(11, &frame.encode(), true)
        .expect("accepted");
    fill_state(&got, &mut back);
    assert_eq!(back.object_status, ObjectStatus::Free.to_wire());
    assert_eq!(back.fingers[2].sliding, 0);
    assert_eq!(back.fingers[0].force_n, 5.0);
}

#[test]
fn a_silent_device_is_a_fault_until_it_answers() {
    let ms = 1_000_000;
    let mut bridge = BridgeNode::new(7, Duration::from_millis(3));
    assert_eq!(
        bridge.on_time(100 * ms),
        None,
        "nothing before the first state"
    );
    assert_eq!(bridge.health().0, ProcessState::Degraded);
    let mut frame = state_frame(&plant_state());
    frame.header = Header {
        session: 3,
        seq: 1,
        stamp_ns: 0,
    };
    bridge
        .on_datagram(0, &frame.encode(), true)
        .expect("accepted");
    assert_eq!(bridge.until_deadline(ms), Some(Duration::from_millis(2)));
    assert_eq!(bridge.on_time(3 * ms), None);
    let fault = bridge.on_time(3 * ms + 1).expect("the deadline passed");
    assert_eq!(fault.status, 2);
    assert_eq!(bridge.health().0, ProcessState::Fault);
    frame.header.seq = 2;
    bridge
        .on_datagram(5 * ms, &frame.encode(), true)
        .expect("accepted");
    assert!(!bridge.faulted());
    assert_eq!(bridge.health().0, ProcessState::Running);
    assert_eq!(bridge.counters().deadline_misses, 1);
    assert!(bridge.health().1.contains("miss=1"));
}
