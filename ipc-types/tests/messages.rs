#![allow(clippy::unwrap_used)]
//! The contract without a transport: validation names the offending field, text fields are
//! cut at character boundaries, payload type names do not follow the files.

use ipc_types::*;

#[test]
fn validation_names_the_field() {
    let mut state = PlantState {
        num_fingers: 1,
        status: PlantStatus::Ok.to_wire(),
        ..Default::default()
    };
    state.header = MsgHeader {
        seq: 1,
        stamp_ns: 10,
        origin_stamp_ns: 10,
        schema_version: SCHEMA_VERSION,
        reserved: 0,
    };
    state.world_from_camera = IDENTITY_TRANSFORM;
    state.world_from_object = IDENTITY_TRANSFORM;
    assert_eq!(state.validate(), Ok(()));
    state.fingers[0].velocity_m_per_s = f64::INFINITY;
    assert_eq!(state.validate().unwrap_err().field, "fingers");
    state.fingers[0].velocity_m_per_s = 0.0;
    state.fingers[0].in_contact = 2;
    assert_eq!(state.validate().unwrap_err().field, "fingers.in_contact");
    state.fingers[0].in_contact = 1;
    state.header.schema_version = SCHEMA_VERSION + 1;
    assert_eq!(state.validate().unwrap_err().field, "header.schema_version");
    // A NaN beyond the valid length is not looked at.
    state.header.schema_version = SCHEMA_VERSION;
    state.fingers[3].force_n = f64::NAN;
    assert_eq!(state.validate(), Ok(()));
}

#[test]
fn text_fields_cut_at_character_boundaries() {
    let mut buffer = [0u8; 5];
    write_text(&mut buffer, "héllo");
    assert_eq!(&buffer, b"h\xc3\xa9ll");
    write_text(&mut buffer, "ab");
    assert_eq!(&buffer, b"ab\0\0\0");
}

/// iceoryx2 refuses to open a service whose payload type name differs from the creator's: the
/// payload types keep the name they had before the messages were split per stream family.
#[test]
fn payload_type_names_are_their_path_in_the_messages_module() {
    fn name<T: ZeroCopySend>() -> &'static str {
        // SAFETY: reads the name only; nothing is sent.
        unsafe { <T as ZeroCopySend>::type_name() }
    }
    assert_eq!(name::<FrameHeader>(), "ipc_types::messages::FrameHeader");
    assert_eq!(name::<Contour>(), "ipc_types::messages::Contour");
    assert_eq!(name::<GraspPlan>(), "ipc_types::messages::GraspPlan");
    assert_eq!(name::<TrackedGrasp>(), "ipc_types::messages::TrackedGrasp");
    assert_eq!(
        name::<ForceSetpoint>(),
        "ipc_types::messages::ForceSetpoint"
    );
    assert_eq!(
        name::<ControlCommand>(),
        "ipc_types::messages::ControlCommand"
    );
    assert_eq!(name::<PlantState>(), "ipc_types::messages::PlantState");
    assert_eq!(name::<Health>(), "ipc_types::messages::Health");
}
