//! Controller step cost: one hybrid finger step, the position-switching baseline, a 4-finger
//! hand step (sequencer + watchdog), and the design function, over fixed seeded inputs.

use std::hint::black_box;
use std::time::Instant;

use contact_controller::{
    design, DesignRequest, FingerController, FingerGoal, FingerMeasurement, Gains, HandConfig,
    HandController, PlanInput, PlantProgress, PlantSample, SequencerConfig, SequencerInputs,
    Switching, TaskTiming, TrackStatus, MAX_FINGERS,
};

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

fn stats(name: &str, per_op_ns: &mut [f64]) {
    per_op_ns.sort_by(f64::total_cmp);
    let n = per_op_ns.len();
    let median = per_op_ns[n / 2];
    let p99 = per_op_ns[(n * 99 / 100).min(n - 1)];
    let mean = per_op_ns.iter().sum::<f64>() / n as f64;
    println!("| {name} | {median:.1} | {p99:.1} | {mean:.1} |");
}

/// Times `batch` calls per sample, `samples` samples; returns ns per call for each sample.
fn time(samples: usize, batch: usize, mut f: impl FnMut(usize)) -> Vec<f64> {
    let mut out = Vec::with_capacity(samples);
    for s in 0..samples {
        let start = Instant::now();
        for i in 0..batch {
            f(s * batch + i);
        }
        out.push(start.elapsed().as_nanos() as f64 / batch as f64);
    }
    out
}

fn main() {
    let mut request = DesignRequest::new(1e4, 300.0, 1000.0, 5.0);
    request.force_noise_sigma_n = 0.5;
    let d = design(&request).expect("design");
    let gains = Gains::from(&d);
    let mut rng = Lcg(42);
    let inputs: Vec<FingerMeasurement> = (0..4096)
        .map(|i| FingerMeasurement {
            position_m: if i % 2 == 0 { -1e-4 } else { 4e-4 } + 1e-5 * rng.next(),
            velocity_m_per_s: 1e-4 * rng.next(),
            force_n: if i % 2 == 0 { 0.0 } else { 5.0 } + rng.next(),
        })
        .collect();
    let goal = FingerGoal::contact(5.0);
    println!("| operation | median ns/op | p99 ns/op | mean ns/op |");
    println!("|---|---:|---:|---:|");
    for (name, switching) in [
        ("finger step, hysteresis", Switching::Hysteresis),
        (
            "finger step, position switching (baseline)",
            Switching::Position,
        ),
    ] {
        let mut c = FingerController::new(gains, switching);
        let mut t = time(2000, 1000, |i| {
            black_box(
                c.step(black_box(&inputs[i % inputs.len()]), goal, 1e-3)
                    .ok(),
            );
        });
        stats(name, &mut t);
    }
    let seq = SequencerConfig {
        num_fingers: MAX_FINGERS,
        default_force_n: 5.0,
        timing: TaskTiming {
            open_position_m: -5e-3,
            ..TaskTiming::default()
        },
    };
    let mut hand = HandController::new(HandConfig {
        fingers: vec![gains; MAX_FINGERS],
        switching: Switching::Hysteresis,
        stale_limit_periods: 3,
        hold_periods: 0,
        sequencer: seq,
        grip: contact_controller::GripStiffness::default(),
        contact_stiffness_n_per_m: 1e4,
    })
    .expect("hand");
    let seq_inputs = SequencerInputs {
        plan: PlanInput {
            grasp_ready: true,
            ..PlanInput::default()
        },
        tracked: TrackStatus::Translated,
        normal_forces_n: Some([5.0; MAX_FINGERS]),
        allocation_for_plan: true,
    };
    let samples: Vec<PlantSample> = inputs
        .chunks(MAX_FINGERS)
        .map(|c| {
            let mut fingers = [FingerMeasurement::default(); MAX_FINGERS];
            fingers.copy_from_slice(c);
            PlantSample {
                num_fingers: MAX_FINGERS,
                fingers,
                progress: PlantProgress {
                    approach_complete: true,
                    ..PlantProgress::default()
                },
                fault: false,
                time_s: 0.0,
            }
        })
        .collect();
    let mut t = time(2000, 500, |i| {
        black_box(hand.step(
            Some(black_box(&samples[i % samples.len()])),
            &seq_inputs,
            1e-3,
        ));
    });
    stats("hand step, 4 fingers (sequencer + watchdog)", &mut t);
    let mut t = time(200, 20, |i| {
        let mut r = request;
        r.kc_n_per_m = 5e3 + (i % 64) as f64 * 1e3;
        black_box(design(black_box(&r)).ok());
    });
    stats("design (Theorem 4.5.1)", &mut t);
}
