//! The codec: round trips, each corruption class, and the receiver's accounting.

use super::*;
use crate::link::{Dropped, ReceiveLink};

fn command() -> CommandFrame {
    let mut c = CommandFrame {
        header: Header {
            session: 0xA5A5_0001,
            seq: 42,
            stamp_ns: 123_456_789,
        },
        state_seq: 41,
        phase: 3,
        status: 1,
        num_fingers: 3,
        ..CommandFrame::default()
    };
    for (i, f) in c.fingers.iter_mut().take(3).enumerate() {
        *f = FingerCommand {
            actuator_force_n: 1.5 + i as f64,
            position_setpoint_m: -1e-3,
            force_setpoint_n: 5.0,
            mode: 2,
            motion: 1,
            preshape_id: 7 + i as u32,
            bears_load: 1,
            preshape_point_m: [0.02, -0.01 * i as f64],
            preshape_direction: [-1.0, 0.0],
        };
    }
    c
}

fn state(seq: u64, simulation: bool) -> StateFrame {
    let mut s = StateFrame {
        header: Header {
            session: 9,
            seq,
            stamp_ns: seq * 1_000_000,
        },
        command_seq: seq.saturating_sub(1),
        num_fingers: 3,
        status: 1,
        rejected_commands: 2,
        approach_complete: 1,
        ..StateFrame::default()
    };
    for (i, f) in s.fingers.iter_mut().take(3).enumerate() {
        *f = FingerState {
            position_m: 1e-4 * i as f64,
            velocity_m_per_s: -0.01,
            force_n: 4.9,
            in_contact: 1,
            preshape_id: 3,
            moving: 0,
        };
    }
    s.world_from_camera = [
        [1.0, 0.0, 0.0, 0.1],
        [0.0, 1.0, 0.0, 0.2],
        [0.0, 0.0, 1.0, 0.3],
        [0.0, 0.0, 0.0, 1.0],
    ];
    if simulation {
        let mut sim = SimulationExtension {
            object_status: 1,
            world_from_object: s.world_from_camera,
            max_displacement_m: 2e-4,
            max_rotation_rad: 1e-3,
            first_slip_ns: 0,
            ..SimulationExtension::default()
        };
        sim.fingers[1] = FingerTruth {
            sliding: 1,
            tangential_force_n: 0.7,
        };
        s.simulation = Some(sim);
    }
    s
}

#[test]
fn frames_round_trip_at_their_documented_offsets() {
    let c = command();
    let bytes = c.encode();
    assert_eq!(bytes.len(), COMMAND_LEN);
    assert_eq!(&bytes[0..4], b"DEXP");
    assert_eq!(u16::from_le_bytes([bytes[4], bytes[5]]), VERSION);
    assert_eq!(bytes[6], 1, "kind");
    assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().expect("4")), 348);
    assert_eq!(u64::from_le_bytes(bytes[16..24].try_into().expect("8")), 42);
    // Finger 1's actuator force at 56 + 72.
    assert_eq!(
        f64::from_le_bytes(bytes[128..136].try_into().expect("8")),
        2.5
    );
    assert_eq!(
        u32::from_le_bytes(bytes[344..348].try_into().expect("4")),
        crc32(&bytes[..344])
    );
    assert_eq!(decode(&bytes), Ok(Frame::Command(c)));
    for simulation in [false, true] {
        let s = state(5, simulation);
        let bytes = s.encode();
        assert_eq!(bytes.len(), STATE_LEN);
        assert_eq!(bytes[6], 2);
        assert_eq!(bytes[7], u8::from(simulation));
        // Command applied at 32, finger 0's force at 56 + 16, the camera's x at 216 + 24.
        assert_eq!(u64::from_le_bytes(bytes[32..40].try_into().expect("8")), 4);
        assert_eq!(
            f64::from_le_bytes(bytes[72..80].try_into().expect("8")),
            4.9
        );
        assert_eq!(
            f64::from_le_bytes(bytes[240..248].try_into().expect("8")),
            0.1
        );
        if simulation {
            assert_eq!(
                u32::from_le_bytes(bytes[344..348].try_into().expect("4")),
                1
            );
            // Finger 1's tangential force at 352 + 16 + 8.
            assert_eq!(
                f64::from_le_bytes(bytes[376..384].try_into().expect("8")),
                0.7
            );
        } else {
            assert!(bytes[344..568].iter().all(|&b| b == 0), "zeros");
        }
        assert_eq!(decode(&bytes), Ok(Frame::State(s)));
    }
}

#[test]
fn every_corruption_class_is_detected() {
    let good = state(5, true).encode();
    // Every single flipped bit is caught (by the magic, version, kind, length or the CRC).
    for bit in 0..good.len() * 8 {
        let mut b = good;
        b[bit / 8] ^= 1 << (bit % 8);
        assert!(decode(&b).is_err(), "bit {bit} flipped went through");
    }
    let mut b = good;
    b[100] ^= 0x10;
    assert!(matches!(decode(&b), Err(FrameError::Crc { .. })));
    for len in [0, 3, 35, 36, 347, 571, 573] {
        let mut v = good.to_vec();
        v.resize(len, 0);
        assert!(
            matches!(decode(&v), Err(FrameError::Length { .. })),
            "length {len}"
        );
    }
    let mut b = good;
    b[0] = b'X';
    assert!(matches!(decode(&b), Err(FrameError::Magic(_))));
    let mut b = good;
    b[4..6].copy_from_slice(&2u16.to_le_bytes());
    let crc = crc32(&b[..568]);
    b[568..].copy_from_slice(&crc.to_le_bytes());
    assert_eq!(
        decode(&b),
        Err(FrameError::Version(2)),
        "a valid CRC, another version"
    );
    let mut v = state(5, false);
    v.num_fingers = 5;
    assert_eq!(decode(&v.encode()), Err(FrameError::Field("num_fingers")));
    v.num_fingers = 3;
    v.fingers[0].force_n = f64::NAN;
    assert_eq!(
        decode(&v.encode()),
        Err(FrameError::Field("fingers.force_n"))
    );
    let mut z = state(5, false);
    z.header.session = 0;
    assert_eq!(decode(&z.encode()), Err(FrameError::Field("session")));
    // Random bytes of both lengths.
    let mut x = 0x1234_5678_9abc_def0u64;
    for len in [COMMAND_LEN, STATE_LEN, 64] {
        for _ in 0..100 {
            let noise: Vec<u8> = (0..len)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    x as u8
                })
                .collect();
            assert!(decode(&noise).is_err());
        }
    }
}

#[test]
fn the_receiver_counts_gaps_duplicates_reordering_and_late_frames() {
    let mut link = ReceiveLink::new(Kind::State, 3_000_000);
    let mut accepted = Vec::new();
    let mut feed = |link: &mut ReceiveLink, seq: u64| {
        if let Ok(Frame::State(s)) =
            link.on_datagram(seq * 1_000_000, &state(seq, false).encode(), true)
        {
            accepted.push(s.header.seq);
        }
    };
    for seq in [1, 2, 4, 5, 5, 3, 8, 7, 7, 9, 200, 10, 201] {
        feed(&mut link, seq);
    }
    assert_eq!(accepted, [1, 2, 4, 5, 8, 9, 200, 201]);
    let c = link.counters();
    // 3 skipped then reordered in; 6 never came; 7 reordered; 10..199 skipped, then 10 late.
    assert_eq!(
        (c.accepted, c.lost, c.duplicated, c.reordered, c.late),
        (8, 1 + 190, 2, 2, 1)
    );
    assert_eq!(c.dropped(), 5);
}

#[test]
fn the_deadline_a_new_session_and_foreign_or_wrong_datagrams() {
    let period = 1_000_000;
    let mut link = ReceiveLink::new(Kind::State, 3 * period);
    assert!(
        !link.check_deadline(10 * period),
        "no deadline before the first frame"
    );
    assert!(link.on_datagram(0, &state(1, false).encode(), true).is_ok());
    assert!(
        !link.check_deadline(3 * period),
        "exactly on the deadline is in time"
    );
    assert!(link.check_deadline(3 * period + 1));
    assert!(link.expired());
    assert!(!link.check_deadline(4 * period), "one miss per silence");
    // The device restarted: a new session starting at 1 again is accepted.
    let mut again = state(1, false);
    again.header.session = 10;
    assert!(link.on_datagram(5 * period, &again.encode(), true).is_ok());
    assert!(!link.expired());
    assert_eq!(link.deadline_at(), Some(8 * period));
    assert_eq!(
        link.on_datagram(6 * period, &state(2, false).encode(), false),
        Err(Dropped::Foreign)
    );
    assert_eq!(
        link.on_datagram(6 * period, &command().encode(), true),
        Err(Dropped::WrongKind)
    );
    let c = link.counters();
    assert_eq!(
        (
            c.deadline_misses,
            c.resyncs,
            c.foreign,
            c.bad_field,
            c.accepted
        ),
        (1, 1, 1, 1, 2)
    );
}
