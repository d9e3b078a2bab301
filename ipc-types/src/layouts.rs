//! The wire format as data: every message type's size, alignment and fields (name, offset,
//! size, type), and every service's name, payload type name and QoS, for clients written in
//! other languages (`dexpipe layouts` prints it as JSON; the Python client's test compares its
//! ctypes structures with it).
//!
//! The tables are built from the types themselves (`size_of`, `align_of`, `offset_of!`, the
//! field types' names), and each type's list of fields is checked by the compiler to be
//! complete (a pattern without `..`), so a field added, moved or retyped in `messages`
//! shows up here without an edit, and a field forgotten here does not compile.

use core::mem::{align_of, offset_of, size_of};

use crate::messages::*;
use crate::services::*;
use crate::ZeroCopySend;

/// One field of a `#[repr(C)]` message type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldLayout {
    /// Field name.
    pub name: &'static str,
    /// Byte offset from the start of the type.
    pub offset: usize,
    /// Size in bytes.
    pub size: usize,
    /// The field's type as written in Rust with module paths dropped: `u64`, `[[f64; 4]; 4]`,
    /// `MsgHeader`, `[FingerState; 4]`.
    pub type_name: String,
}

/// One `#[repr(C)]` message type (a payload or a type nested in one).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TypeLayout {
    /// The type's name, e.g. `PlantState`.
    pub name: &'static str,
    /// Size in bytes.
    pub size: usize,
    /// Alignment in bytes.
    pub align: usize,
    /// The fields in declaration (and offset) order.
    pub fields: Vec<FieldLayout>,
}

/// One service: its name and what it carries.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceLayout {
    /// Service name (`health/` is the prefix of the per-process heartbeat services).
    pub name: &'static str,
    /// The message type ([`TypeLayout::name`]); for `camera/frame` the user header's.
    pub message: &'static str,
    /// The payload type name iceoryx2 compares when the service is opened (`u8` for the
    /// frame slice).
    pub payload_type_name: &'static str,
    /// Size of one payload element, bytes.
    pub payload_size: usize,
    /// Alignment of the payload, bytes.
    pub payload_align: usize,
    /// True when the payload is a slice of `payload_type_name` (`camera/frame`).
    pub payload_is_slice: bool,
    /// The user header's type name iceoryx2 compares (`()` when there is none).
    pub user_header_type_name: &'static str,
    /// Size of the user header, bytes.
    pub user_header_size: usize,
    /// Alignment of the user header, bytes.
    pub user_header_align: usize,
    /// Quality of service.
    pub qos: Qos,
}

/// The whole wire format: the schema version, the types and the services.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WireFormat {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Every message type, nested ones included.
    pub types: Vec<TypeLayout>,
    /// Every service of [`STREAMS`] and the heartbeat template (`health/`).
    pub services: Vec<ServiceLayout>,
}

/// `F`'s size, for the field `project` returns.
fn field_size<T, F>(_project: fn(&T) -> &F) -> usize {
    size_of::<F>()
}

/// `F`'s name without module paths, for the field `project` returns.
fn field_type_name<T, F>(_project: fn(&T) -> &F) -> String {
    short_type_name(core::any::type_name::<F>())
}

/// Drops the module paths of a Rust type name: `[ipc_types::messages::plant::FingerState; 4]`
/// becomes `[FingerState; 4]`.
fn short_type_name(full: &str) -> String {
    let mut out = String::with_capacity(full.len());
    let mut word = String::new();
    for c in full.chars() {
        if c.is_alphanumeric() || c == '_' || c == ':' {
            word.push(c);
        } else {
            out.push_str(word.rsplit("::").next().unwrap_or(""));
            word.clear();
            out.push(c);
        }
    }
    out.push_str(word.rsplit("::").next().unwrap_or(""));
    out
}

macro_rules! type_layouts {
    ($($ty:ident { $($field:ident),+ $(,)? }),+ $(,)?) => {
        vec![$({
            // Every field is listed: this pattern has no `..`, so a field missing from the
            // list does not compile.
            #[allow(dead_code)]
            fn every_field_is_listed(message: &$ty) {
                let $ty { $($field: _),+ } = message;
            }
            TypeLayout {
                name: stringify!($ty),
                size: size_of::<$ty>(),
                align: align_of::<$ty>(),
                fields: vec![$(FieldLayout {
                    name: stringify!($field),
                    offset: offset_of!($ty, $field),
                    size: field_size(|m: &$ty| &m.$field),
                    type_name: field_type_name(|m: &$ty| &m.$field),
                }),+],
            }
        }),+]
    };
}

/// Every message type, nested types before the types that hold them.
pub fn type_layouts() -> Vec<TypeLayout> {
    type_layouts! {
        MsgHeader { seq, stamp_ns, origin_stamp_ns, schema_version, reserved },
        Intrinsics { fx_px, fy_px, cx_px, cy_px },
        FrameHeader {
            header, width_px, height_px, stride_bytes, format, intrinsics,
            has_world_from_camera, has_image_from_plane, world_from_camera, image_from_plane,
        },
        Contour {
            header, source_frame_seq, status, len, image_width_px, image_height_px, threshold,
            has_image_from_plane, image_from_plane, area_px2, centroid_px, central_moments_px4,
            principal_axis_rad, points_px,
        },
        PlanContact { boundary_index, finger, position_m, normal },
        RegraspStep { contacts, finger, kind, reserved, point_m, normal },
        GraspPlan {
            header, contour_seq, status, num_contacts, contacts, force_closure, num_steps,
            current_step, mu, quality, steps, start, grid_contact, num_boundary, reserved,
            boundary_m, grid_bits,
        },
        TrackedGrasp {
            header, contour_seq, method, status, num_points, failed_criteria, image_points_px,
            plane_points_m, has_plane_points, grasp_type, compute_ns,
        },
        ForceSetpoint {
            header, plan_seq, status, num_contacts, forces_n, wrench, norm_n, iterations,
            reserved, solve_ns,
        },
        FingerCommand {
            actuator_force_n, position_setpoint_m, force_setpoint_n, mode, motion, preshape_id,
            bears_load, preshape_point_m, preshape_direction,
        },
        ControlCommand {
            header, state_seq, phase, status, num_fingers, completed_steps, fingers,
        },
        FingerState {
            position_m, velocity_m_per_s, force_n, in_contact, preshape_id, moving, sliding,
            tangential_force_n,
        },
        PlantState {
            header, sim_time_ns, num_fingers, object_status, status, rejected_commands,
            approach_complete, reserved, fingers, world_from_camera, world_from_object,
            max_displacement_m, max_rotation_rad, first_slip_ns,
        },
        Health {
            header, pid, state, msgs_in, msgs_out, invalid_in, missed_in, cycle_overruns,
            last_latency_ns, last_cycle_ns, process, status_text,
        },
    }
}

/// The iceoryx2 type name of `T` (what a service opener must declare).
fn iceoryx2_type_name<T: ZeroCopySend + ?Sized>() -> &'static str {
    // SAFETY: reading the name has no effects; the trait's safety contract is about layouts,
    // which is what this module publishes.
    unsafe { <T as ZeroCopySend>::type_name() }
}

fn message_service<T: Message>(message: &'static str) -> ServiceLayout {
    ServiceLayout {
        name: T::SERVICE.name,
        message,
        payload_type_name: iceoryx2_type_name::<T>(),
        payload_size: size_of::<T>(),
        payload_align: align_of::<T>(),
        payload_is_slice: false,
        user_header_type_name: iceoryx2_type_name::<()>(),
        user_header_size: size_of::<()>(),
        user_header_align: align_of::<()>(),
        qos: T::SERVICE.qos,
    }
}

/// Every service: [`STREAMS`] in their order, then the heartbeat template `health/`.
pub fn service_layouts() -> Vec<ServiceLayout> {
    vec![
        ServiceLayout {
            name: CAMERA_FRAME.name,
            message: "FrameHeader",
            payload_type_name: iceoryx2_type_name::<u8>(),
            payload_size: size_of::<u8>(),
            payload_align: align_of::<u8>(),
            payload_is_slice: true,
            user_header_type_name: iceoryx2_type_name::<FrameHeader>(),
            user_header_size: size_of::<FrameHeader>(),
            user_header_align: align_of::<FrameHeader>(),
            qos: CAMERA_FRAME.qos,
        },
        message_service::<Contour>("Contour"),
        message_service::<GraspPlan>("GraspPlan"),
        message_service::<TrackedGrasp>("TrackedGrasp"),
        message_service::<ForceSetpoint>("ForceSetpoint"),
        message_service::<ControlCommand>("ControlCommand"),
        message_service::<PlantState>("PlantState"),
        message_service::<Health>("Health"),
    ]
}

/// The wire format of this build.
pub fn wire_format() -> WireFormat {
    WireFormat {
        schema_version: SCHEMA_VERSION,
        types: type_layouts(),
        services: service_layouts(),
    }
}

/// A JSON string literal of `text`.
fn json_string(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 2);
    out.push('"');
    for c in text.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

impl WireFormat {
    /// The wire format as JSON (one type or service per line), what `dexpipe layouts` prints:
    /// `{"schema_version": N, "types": [{"name", "size", "align", "fields": [{"name",
    /// "offset", "size", "type"}]}], "services": [{"name", "message", "payload_type_name",
    /// "payload_size", "payload_align", "payload_is_slice", "user_header_type_name",
    /// "user_header_size", "user_header_align", "qos": {"history", "subscriber_buffer",
    /// "max_publishers", "max_subscribers", "max_nodes", "safe_overflow"}}]}`.
    pub fn to_json(&self) -> String {
        let types: Vec<String> = self
            .types
            .iter()
            .map(|t| {
                let fields: Vec<String> = t
                    .fields
                    .iter()
                    .map(|f| {
                        format!(
                            "{{\"name\": {}, \"offset\": {}, \"size\": {}, \"type\": {}}}",
                            json_string(f.name),
                            f.offset,
                            f.size,
                            json_string(&f.type_name)
                        )
                    })
                    .collect();
                format!(
                    "    {{\"name\": {}, \"size\": {}, \"align\": {}, \"fields\": [{}]}}",
                    json_string(t.name),
                    t.size,
                    t.align,
                    fields.join(", ")
                )
            })
            .collect();
        let services: Vec<String> = self
            .services
            .iter()
            .map(|s| {
                let q = &s.qos;
                format!(
                    "    {{\"name\": {}, \"message\": {}, \"payload_type_name\": {}, \
                     \"payload_size\": {}, \"payload_align\": {}, \"payload_is_slice\": {}, \
                     \"user_header_type_name\": {}, \"user_header_size\": {}, \
                     \"user_header_align\": {}, \"qos\": {{\"history\": {}, \
                     \"subscriber_buffer\": {}, \"max_publishers\": {}, \
                     \"max_subscribers\": {}, \"max_nodes\": {}, \"safe_overflow\": {}}}}}",
                    json_string(s.name),
                    json_string(s.message),
                    json_string(s.payload_type_name),
                    s.payload_size,
                    s.payload_align,
                    s.payload_is_slice,
                    json_string(s.user_header_type_name),
                    s.user_header_size,
                    s.user_header_align,
                    q.history,
                    q.subscriber_buffer,
                    q.max_publishers,
                    q.max_subscribers,
                    q.max_nodes,
                    q.safe_overflow
                )
            })
            .collect();
        format!(
            "{{\n  \"schema_version\": {},\n  \"types\": [\n{}\n  ],\n  \"services\": [\n{}\n  ]\n}}\n",
            self.schema_version,
            types.join(",\n"),
            services.join(",\n")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_lose_their_paths_only() {
        assert_eq!(short_type_name("u64"), "u64");
        assert_eq!(short_type_name("[[f64; 4]; 4]"), "[[f64; 4]; 4]");
        assert_eq!(
            short_type_name("[ipc_types::messages::plant::FingerState; 4]"),
            "[FingerState; 4]"
        );
        assert_eq!(
            short_type_name("ipc_types::messages::header::MsgHeader"),
            "MsgHeader"
        );
    }

    #[test]
    fn the_fields_tile_each_type_in_offset_order() {
        for ty in type_layouts() {
            let mut end = 0;
            for field in &ty.fields {
                assert!(field.offset >= end, "{}.{} overlaps", ty.name, field.name);
                end = field.offset + field.size;
            }
            assert!(end <= ty.size, "{} ends past its size", ty.name);
            // Only the trailing padding up to the alignment is left.
            assert!(
                ty.size - end < ty.align,
                "{}: {} bytes unlisted",
                ty.name,
                ty.size - end
            );
        }
    }

    #[test]
    fn every_stream_is_described_and_the_payload_names_are_pinned() {
        let services = service_layouts();
        let names: Vec<&str> = services.iter().map(|s| s.name).collect();
        assert_eq!(&names[..STREAMS.len()], STREAMS);
        assert_eq!(names[STREAMS.len()], HEALTH_PREFIX);
        let types = type_layouts();
        for s in &services {
            let ty = types.iter().find(|t| t.name == s.message);
            assert!(ty.is_some(), "{}: no layout of {}", s.name, s.message);
            if !s.payload_is_slice {
                assert_eq!(
                    s.payload_type_name,
                    format!("ipc_types::messages::{}", s.message)
                );
            }
        }
        assert_eq!(
            services[0].user_header_type_name,
            "ipc_types::messages::FrameHeader"
        );
        assert_eq!(services[0].payload_type_name, "u8");
        assert_eq!(services[1].user_header_type_name, "()");
    }
}
