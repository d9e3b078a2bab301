//! Every message validator on arbitrary bytes (issue 14, item 6): what a subscriber maps from
//! shared memory is any bit pattern (a peer of another schema, a crashed writer, a bug), and
//! `validate` must answer Ok or name a field, never panic. A message it accepts is safe to
//! use: every count is within its array, every text decodes.
//!
//! Arbitrary bytes alone would nearly always stop at the schema version, so the bytes are
//! 8-byte words drawn from small integers, small floats, NaN and random bits, and half the
//! cases carry a valid header: the checks behind it are reached too. `PROPTEST_CASES` sets
//! the cases per message type (default 256).

use ipc_types::*;
use proptest::prelude::*;

/// One 8-byte word of a message: small integers (counts, enums, flags, in either half), small
/// floats, NaN and infinities, or any bits.
fn word() -> impl Strategy<Value = u64> {
    prop_oneof![
        any::<u64>(),
        0u64..6,
        (0u64..6, 0u64..6).prop_map(|(lo, hi)| lo | hi << 32),
        (-10.0f64..10.0).prop_map(f64::to_bits),
        (-10.0f32..10.0, -10.0f32..10.0)
            .prop_map(|(a, b)| u64::from(a.to_bits()) | u64::from(b.to_bits()) << 32),
        prop::sample::select(vec![f64::NAN, f64::INFINITY, -0.0, f64::MAX]).prop_map(f64::to_bits),
    ]
}

/// A message's bytes: `words` at its start, repeated to its end; with `valid_header` its header
/// is one a publisher of this schema writes.
fn message<T: Message>(words: &[u64], valid_header: bool) -> T {
    let mut m = overwritten(T::zeroed(), words);
    if valid_header {
        *m.header_mut() = valid(m.header());
    }
    m
}

/// `header` as a publisher of this schema writes it (its seq and stamp kept where they can be).
fn valid(header: &MsgHeader) -> MsgHeader {
    MsgHeader {
        seq: header.seq.max(1),
        stamp_ns: header.stamp_ns,
        origin_stamp_ns: header.stamp_ns / 2,
        schema_version: SCHEMA_VERSION,
        reserved: 0,
    }
}

/// `m` with `words` written over it from its start, repeated to its end.
fn overwritten<T: Copy>(mut m: T, words: &[u64]) -> T {
    let size = core::mem::size_of::<T>();
    if !words.is_empty() {
        let bytes: Vec<u8> = words
            .iter()
            .cycle()
            .flat_map(|w| w.to_le_bytes())
            .take(size)
            .collect();
        // SAFETY: every wire type (the messages, the frame header) is repr(C) of integers, floats and arrays of them
        // (`Message`'s contract), so every bit pattern of its size is a valid value.
        unsafe {
            core::ptr::copy_nonoverlapping(bytes.as_ptr(), (&raw mut m).cast::<u8>(), size);
        }
    }
    m
}

/// `validate` on `m`: an error names a field and says why; an accepted message passes `usable`.
fn checked<T: Message>(m: &T, usable: impl Fn(&T) -> bool) -> Result<bool, TestCaseError> {
    match m.validate() {
        Ok(()) => {
            prop_assert!(usable(m), "accepted but not usable: {m:?}");
            Ok(true)
        }
        Err(err) => {
            prop_assert!(!err.field.is_empty() && !err.reason.is_empty(), "{err:?}");
            Ok(false)
        }
    }
}

fn counts_within(counts: &[(u32, usize)]) -> bool {
    counts.iter().all(|&(n, cap)| n as usize <= cap)
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|c| c.parse().ok())
            .unwrap_or(256),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn frame_headers(words in prop::collection::vec(word(), 0..64), valid_header in any::<bool>(), payload in any::<usize>()) {
        let mut m = overwritten(FrameHeader::default(), &words);
        if valid_header {
            m.header = valid(&m.header);
        }
        if let Ok(()) = m.validate(payload) {
            prop_assert!(m.payload_len() <= payload && m.stride_bytes >= m.width_px);
        }
        // A frame of the size the pixels say is checked as far as its other fields.
        let _ = m.validate(m.payload_len());
    }

    #[test]
    fn contours(words in prop::collection::vec(word(), 0..64), valid in any::<bool>()) {
        let m: Contour = message(&words, valid);
        checked(&m, |m| m.len as usize <= MAX_CONTOUR_POINTS && m.points().len() == m.len as usize)?;
    }

    #[test]
    fn grasp_plans(words in prop::collection::vec(word(), 0..96), valid in any::<bool>()) {
        let m: GraspPlan = message(&words, valid);
        checked(&m, |m| {
            let nb = m.num_boundary as usize;
            counts_within(&[
                (m.num_contacts, MAX_CONTACTS),
                (m.num_steps, MAX_REGRASP_STEPS),
                (m.num_boundary, MAX_BOUNDARY_POINTS),
            ]) && m.current_step <= m.num_steps
                && (0..nb).all(|i| {
                    m.grid_bit(i, nb.saturating_sub(1));
                    true
                })
        })?;
    }

    #[test]
    fn tracked_grasps(words in prop::collection::vec(word(), 0..48), valid in any::<bool>()) {
        let m: TrackedGrasp = message(&words, valid);
        checked(&m, |m| counts_within(&[(m.num_points, MAX_CONTACTS)]))?;
    }

    #[test]
    fn force_setpoints(words in prop::collection::vec(word(), 0..48), valid in any::<bool>()) {
        let m: ForceSetpoint = message(&words, valid);
        checked(&m, |m| counts_within(&[(m.num_contacts, MAX_CONTACTS)]))?;
    }

    #[test]
    fn control_commands(words in prop::collection::vec(word(), 0..64), valid in any::<bool>()) {
        let m: ControlCommand = message(&words, valid);
        checked(&m, |m| counts_within(&[(m.num_fingers, MAX_FINGERS)]))?;
    }

    #[test]
    fn plant_states(words in prop::collection::vec(word(), 0..96), valid in any::<bool>()) {
        let m: PlantState = message(&words, valid);
        checked(&m, |m| counts_within(&[(m.num_fingers, MAX_FINGERS)]))?;
    }

    #[test]
    fn heartbeats(words in prop::collection::vec(word(), 0..48), valid in any::<bool>()) {
        let m: Health = message(&words, valid);
        checked(&m, |m| m.process_name().len() <= PROCESS_NAME_LEN && m.status().len() <= STATUS_TEXT_LEN)?;
    }
}

/// The generator reaches past the header: some cases of every type are accepted, so the
/// checks behind the header run (a generator stuck at the schema version would pass the
/// properties above without testing them).
#[test]
fn the_cases_reach_accepted_messages() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let mut runner = TestRunner::deterministic();
    let words = prop::collection::vec(word(), 0..64);
    let mut accepted = [0usize; 3];
    for _ in 0..2000 {
        let w = words.new_tree(&mut runner).expect("a case").current();
        accepted[0] += usize::from(message::<TrackedGrasp>(&w, true).validate().is_ok());
        accepted[1] += usize::from(message::<ForceSetpoint>(&w, true).validate().is_ok());
        accepted[2] += usize::from(message::<Health>(&w, true).validate().is_ok());
    }
    assert!(
        accepted.iter().all(|&n| n > 0),
        "accepted per type: {accepted:?}"
    );
}
