#![allow(clippy::unwrap_used)]
//! The transport in one process: publish, wake, receive, validate, frames, heartbeats,
//! cleanup. Each test runs under its own prefix.

use std::time::Duration;

use dexpipe_runtime::*;
use ipc_types::*;

fn prefix(test: &str) -> String {
    format!("dxit_{test}_{}_", std::process::id())
}

/// iceoryx2 keeps one node-counter segment per prefix that no node owns; everything else goes
/// with the last node. `remove_stale_resources` (which the supervisor runs at exit) removes it.
fn assert_clean_after_cleanup(prefix: &str) {
    let left = admin::resource_files(prefix);
    assert!(
        left.iter()
            .all(|p| p.to_string_lossy().ends_with(".global_mgmt")),
        "left after the last node: {left:?}"
    );
    admin::remove_stale_resources(prefix).unwrap();
    assert!(admin::resource_files(prefix).is_empty());
}

#[test]
fn messages_are_stamped_delivered_in_order_and_wake_the_waiter() {
    let prefix = prefix("roundtrip");
    {
        let transport = Transport::open("roundtrip", &prefix).unwrap();
        let sub = transport.subscriber::<PlantState>().unwrap();
        let mut publisher = transport.publisher::<PlantState>().unwrap();
        let waiter = Waiter::new().unwrap();
        let on_state = waiter.attach(&sub).unwrap();
        let mut woken = Woken::default();
        // A subscriber counts as fired on the first wait after attaching (for what reached it
        // before); nothing is waiting yet.
        waiter
            .wait(Duration::from_secs(5), &mut woken)
            .unwrap()
            .unwrap();
        assert!(woken.fired(&on_state));
        assert!(sub.receive().is_none());
        for i in 1..=3u64 {
            let seq = publisher
                .publish(Some(1), |s| {
                    s.sim_time_ns = i;
                    s.status = PlantStatus::Ok.to_wire();
                    s.num_fingers = 1;
                    s.world_from_camera = IDENTITY_TRANSFORM;
                    s.world_from_object = IDENTITY_TRANSFORM;
                })
                .unwrap();
            assert_eq!(seq, i);
        }
        waiter
            .wait(Duration::from_secs(5), &mut woken)
            .unwrap()
            .unwrap();
        assert!(woken.fired(&on_state));
        // Copy out: a subscriber may borrow only a couple of samples at a time.
        let got: Vec<PlantState> = std::iter::from_fn(|| sub.receive().map(|m| *m)).collect();
        assert_eq!(got.len(), 3);
        for (i, m) in got.iter().enumerate() {
            assert_eq!(m.header.seq, i as u64 + 1);
            assert_eq!(m.sim_time_ns, i as u64 + 1);
            assert_eq!(m.header.schema_version, SCHEMA_VERSION);
            assert_eq!(m.header.origin_stamp_ns, 1);
            assert!(m.header.stamp_ns > 1);
        }
        assert_eq!(sub.missed_count(), 0);
        let snapshot = transport.counters().snapshot();
        assert_eq!((snapshot.msgs_in, snapshot.msgs_out), (3, 3));
        // Nothing waiting: the wait times out with nothing fired.
        waiter
            .wait(Duration::from_millis(20), &mut woken)
            .unwrap()
            .unwrap();
        assert!(!woken.fired(&on_state));
    }
    assert_clean_after_cleanup(&prefix);
}

#[test]
fn invalid_messages_are_counted_and_dropped() {
    let prefix = prefix("invalid");
    {
        let transport = Transport::open("invalid", &prefix).unwrap();
        let sub = transport.subscriber::<ControlCommand>().unwrap();
        let mut publisher = transport.publisher::<ControlCommand>().unwrap();
        let valid = |c: &mut ControlCommand| {
            c.phase = TaskPhase::Hold.to_wire();
            c.status = CommandStatus::Ok.to_wire();
            c.num_fingers = 2;
            c.fingers[0].mode = ControlMode::Force.to_wire();
        };
        publisher.publish(None, valid).unwrap();
        publisher
            .publish(None, |c| {
                valid(c);
                c.fingers[1].actuator_force_n = f64::NAN;
            })
            .unwrap();
        publisher
            .publish(None, |c| {
                valid(c);
                c.num_fingers = MAX_FINGERS as u32 + 1;
            })
            .unwrap();
        publisher
            .publish(None, |c| {
                valid(c);
                c.phase = 77;
            })
            .unwrap();
        publisher.publish(None, valid).unwrap();
        let got: Vec<u64> = std::iter::from_fn(|| sub.receive())
            .map(|m| m.header.seq)
            .collect();
        assert_eq!(got, [1, 5]);
        assert_eq!(sub.invalid_count(), 3);
        assert_eq!(
            sub.missed_count(),
            0,
            "a dropped message is not a missed one"
        );
        assert_eq!(transport.counters().snapshot().invalid_in, 3);
    }
    assert_clean_after_cleanup(&prefix);
}

#[test]
fn frames_travel_as_slices_with_their_header_and_oversize_is_refused() {
    let prefix = prefix("frames");
    {
        let transport = Transport::open("frames", &prefix).unwrap();
        let sub = transport.frame_subscriber().unwrap();
        let (w, h, stride) = (64u32, 48u32, 80u32);
        let mut publisher = transport.frame_publisher((stride * h) as usize).unwrap();
        let header = FrameHeader {
            width_px: w,
            height_px: h,
            stride_bytes: stride,
            format: PixelFormat::Mono8.to_wire(),
            intrinsics: Intrinsics {
                fx_px: 50.0,
                fy_px: 50.0,
                cx_px: 32.0,
                cy_px: 24.0,
            },
            ..Default::default()
        };
        let mut written_at = 0usize;
        publisher
            .publish(header, None, |pixels| {
                written_at = pixels.as_ptr() as usize;
                for (i, p) in pixels.iter_mut().enumerate() {
                    *p = (i % 256) as u8;
                }
            })
            .unwrap();
        let frame = sub.receive().expect("a frame");
        assert_eq!(frame.header().width_px, w);
        assert_eq!(frame.header().header.seq, 1);
        assert_eq!(frame.pixels().len(), (stride * h) as usize);
        assert!(frame
            .pixels()
            .iter()
            .enumerate()
            .all(|(i, &p)| p == (i % 256) as u8));
        assert_ne!(written_at, 0);
        drop(frame);
        let too_big = FrameHeader {
            height_px: h + 1,
            ..header
        };
        assert!(matches!(
            publisher.publish(too_big, None, |_| {}),
            Err(TransportError::FrameTooLarge { .. })
        ));
        // A header that lies about its stride is dropped by the subscriber.
        let bad = FrameHeader {
            stride_bytes: w - 1,
            height_px: h,
            ..header
        };
        publisher.publish(bad, None, |_| {}).unwrap();
        assert!(sub.receive().is_none());
        assert_eq!(sub.invalid_count(), 1);
        // A frame whose render fails is not sent and uses no seq: the next one is seq 3.
        let failed = publisher
            .try_publish(header, None, |_| Err("the renderer failed"))
            .unwrap();
        assert_eq!(failed, Err("the renderer failed"));
        assert!(sub.receive().is_none(), "nothing was sent");
        let next = publisher
            .try_publish(header, None, |_| Ok::<(), &str>(()))
            .unwrap();
        assert_eq!(next, Ok(3));
        assert_eq!(
            sub.receive().expect("the next frame").header().header.seq,
            3
        );
    }
    assert_clean_after_cleanup(&prefix);
}

#[test]
fn a_sampling_frame_subscriber_counts_skipped_frames_but_not_as_missed_input() {
    let prefix = prefix("frame_sampling");
    {
        let camera = Transport::open("camera", &prefix).unwrap();
        let consumer = Transport::open("consumer", &prefix).unwrap();
        let recorder = Transport::open("recorder", &prefix).unwrap();
        let every = consumer.frame_subscriber().unwrap();
        let sampled = recorder.frame_subscriber().unwrap().sampling();
        let (w, h) = (16u32, 8u32);
        let mut publisher = camera.frame_publisher((w * h) as usize).unwrap();
        let header = FrameHeader {
            width_px: w,
            height_px: h,
            stride_bytes: w,
            format: PixelFormat::Mono8.to_wire(),
            intrinsics: Intrinsics {
                fx_px: 10.0,
                fy_px: 10.0,
                cx_px: 8.0,
                cy_px: 4.0,
            },
            ..Default::default()
        };
        let mut publish = || publisher.publish(header, None, |_| {}).unwrap();
        publish();
        assert_eq!(every.receive().expect("frame 1").header().header.seq, 1);
        assert_eq!(sampled.receive().expect("frame 1").header().header.seq, 1);
        // Frames are latest-wins (a buffer of two): of 2..=5 only 4 and 5 are still there.
        for _ in 2..=5 {
            publish();
        }
        for sub in [&every, &sampled] {
            assert_eq!(sub.latest().expect("frame 5").header().header.seq, 5);
            assert_eq!(sub.missed_count(), 2, "frames 2 and 3 never received");
        }
        assert_eq!(consumer.counters().snapshot().missed_in, 2);
        assert_eq!(recorder.counters().snapshot().missed_in, 0);
    }
    assert_clean_after_cleanup(&prefix);
}

#[test]
fn heartbeats_carry_the_counters_and_the_state() {
    let prefix = prefix("heartbeat");
    {
        let transport = Transport::open("beating", &prefix).unwrap();
        let health = transport.health_subscriber("beating").unwrap();
        let mut heartbeat = transport.heartbeat().unwrap();
        heartbeat.set_state(ProcessState::Degraded, "inputs stale");
        transport.counters().cycle_overrun();
        heartbeat.beat().unwrap();
        let h = health.receive().expect("a heartbeat");
        assert_eq!(h.process_name(), "beating");
        assert_eq!(h.status(), "inputs stale");
        assert_eq!(h.state, ProcessState::Degraded.to_wire());
        assert_eq!(h.pid, std::process::id());
        assert_eq!(h.cycle_overruns, 1);
    }
    assert_clean_after_cleanup(&prefix);
}

#[test]
fn a_paced_heartbeat_reports_readiness_at_once_then_on_its_beat() {
    let prefix = prefix("paced");
    {
        let transport = Transport::open("paced", &prefix).unwrap();
        let health = transport.health_subscriber("paced").unwrap();
        let waiter = Waiter::new().unwrap();
        let ready = (ProcessState::Running, "ready".to_string());
        let mut heartbeat = transport
            .heartbeat()
            .unwrap()
            .start(&waiter, ready)
            .unwrap();
        let h = health.receive().expect("the readiness beat");
        assert_eq!(
            (h.state, h.status()),
            (ProcessState::Running.to_wire(), "ready")
        );
        drop(h);
        // Off the beat nothing is reported, and the node's health is not even asked.
        let mut woken = Woken::default();
        let off_beat = heartbeat
            .report_if_due(&woken, || panic!("asked off the beat"))
            .unwrap();
        assert!(!off_beat);
        let deadline = std::time::Instant::now() + Duration::from_secs(5);
        while !heartbeat.due(&woken) {
            assert!(std::time::Instant::now() < deadline, "no beat in 5 s");
            waiter
                .wait(Duration::from_secs(1), &mut woken)
                .unwrap()
                .unwrap();
        }
        let late = || (ProcessState::Degraded, "late".to_string());
        assert!(heartbeat.report_if_due(&woken, late).unwrap());
        let h = health.latest().expect("a beat");
        assert_eq!(
            (h.state, h.status()),
            (ProcessState::Degraded.to_wire(), "late")
        );
        drop(h);
        heartbeat.last_beat("done");
        let h = health.latest().expect("the last beat");
        assert_eq!(
            (h.state, h.status()),
            (ProcessState::Stopping.to_wire(), "done")
        );
    }
    assert_clean_after_cleanup(&prefix);
}

#[test]
fn services_are_listed_and_resources_removed_with_the_last_node() {
    let prefix = prefix("admin");
    {
        let transport = Transport::open("lister", &prefix).unwrap();
        let _sub = transport.subscriber::<GraspPlan>().unwrap();
        let services = admin::list_services(&prefix).unwrap();
        assert!(services
            .iter()
            .any(|s| s.name == "grasp/plan" && s.pattern == "publish-subscribe"));
        assert!(services
            .iter()
            .any(|s| s.name == "grasp/plan" && s.pattern == "event"));
        let nodes = admin::list_nodes(&prefix).unwrap();
        assert!(nodes.iter().any(|n| n.name == "lister" && n.alive));
        assert!(!admin::resource_files(&prefix).is_empty());
        // A live node blocks the stale-resource cleanup.
        assert!(admin::remove_stale_resources(&prefix).is_err());
    }
    assert!(admin::list_nodes(&prefix).unwrap().is_empty());
    assert_clean_after_cleanup(&prefix);
}

#[test]
fn intervals_fire_on_their_own_period_and_stop_when_dropped() {
    let waiter = Waiter::new().unwrap();
    let fast = waiter.every(Duration::from_millis(5)).unwrap();
    let slow = waiter.every(Duration::from_millis(13)).unwrap();
    let mut woken = Woken::default();
    let started = std::time::Instant::now();
    let (mut fast_count, mut slow_count, mut wakes) = (0u32, 0u32, 0u32);
    while fast_count < 20 {
        waiter
            .wait(Duration::from_secs(5), &mut woken)
            .unwrap()
            .unwrap();
        wakes += 1;
        assert!(!woken.is_empty(), "a 5 ms interval let a 5 s wait time out");
        fast_count += u32::from(woken.fired(&fast));
        slow_count += u32::from(woken.fired(&slow));
    }
    // A fired timer is drained: it does not fire again before its next period. (A bound
    // from below on the elapsed time, so a loaded machine cannot fail it.)
    assert!(
        started.elapsed() >= Duration::from_millis(95),
        "20 periods of 5 ms in {:?}",
        started.elapsed()
    );
    assert!(slow_count >= 1 && slow_count <= fast_count, "{slow_count}");
    assert!(wakes <= fast_count + slow_count, "{wakes} wakes");

    drop(fast);
    drop(slow);
    // (A wait set with nothing attached refuses to wait.)
    let _idle = waiter.every(Duration::from_secs(60)).unwrap();
    waiter
        .wait(Duration::from_millis(30), &mut woken)
        .unwrap()
        .unwrap();
    assert!(woken.is_empty(), "a dropped interval still fired");
}
