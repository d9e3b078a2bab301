//! Cost of one physical-plant step: one 1 ms control period of `grasp::GraspPlant` (the
//! object and three contacts, all sub-steps) on the thesis ellipse held by three fingers
//! under the eq. 4.6 force controller, and one period of the `HandPlant` built from the
//! default model (the same ellipse as a 512-vertex polygon, three fingers placed on it and
//! pressing, the support released), `step` and `state` (noise included). The ellipse is
//! timed at 64 and 256 vertices: on a convex polygon the axis/boundary intersection re-checks
//! the two edges it found last time, so the cost should not depend on the vertex count; the
//! same ellipse with one vertex dented in (no longer convex) is scanned in full at every
//! evaluation, linear in the vertices. Target: under 20 us per period.

use std::f64::consts::PI;
use std::hint::black_box;
use std::time::Instant;

use plant_simulator::grasp::{
    force_control_command, grasp_plant, ContactSpec, GraspScenario, ObjectSpec, Pose2, Twist2,
};
use plant_simulator::grasp::{PreShape, Verdict};
use plant_simulator::{
    FingerCommand, FingerMode, FingerMotion, HandPhase, HandPlant, HandPlantConfig,
};

fn stats(name: &str, per_op_ns: &mut [f64]) {
    per_op_ns.sort_by(f64::total_cmp);
    let n = per_op_ns.len();
    let median = per_op_ns[n / 2];
    let p99 = per_op_ns[(n * 99 / 100).min(n - 1)];
    let mean = per_op_ns.iter().sum::<f64>() / n as f64;
    println!("| {name} | {median:.1} | {p99:.1} | {mean:.1} |");
}

/// Times `batch` calls per sample, `samples` samples; returns ns per call for each sample.
fn time(samples: usize, batch: usize, mut f: impl FnMut()) -> Vec<f64> {
    let mut out = Vec::with_capacity(samples);
    for _ in 0..samples {
        let start = Instant::now();
        for _ in 0..batch {
            f();
        }
        out.push(start.elapsed().as_nanos() as f64 / batch as f64);
    }
    out
}

/// The held thesis ellipse of the unit tests: s = 2 cm, 0.1 kg, mu = 0.5, side fingers at
/// 0.75 m g, the bottom one at 0.5 m g.
fn ellipse_scenario(vertices: usize, dented: bool) -> GraspScenario {
    let (s, m) = (0.02, 0.1);
    let w = m * 9.81;
    let mut boundary: Vec<[f64; 2]> = (0..vertices)
        .map(|k| {
            let t = 2.0 * PI * (k as f64 + 0.5) / vertices as f64;
            [s * t.cos(), 3.0 * s * t.sin()]
        })
        .collect();
    if dented {
        // The vertex nearest the top, 5 mm in: far from every contact.
        boundary[vertices / 4][1] -= 5e-3;
    }
    let c = |point_m, inward_normal, normal_force_n| ContactSpec {
        point_m,
        inward_normal,
        normal_force_n,
    };
    let mut g = GraspScenario::new(
        ObjectSpec {
            vertices_m: boundary,
            mass_kg: m,
            world_from_object: Pose2::identity(),
            twist: Twist2::default(),
        },
        vec![
            c([s, 0.0], [-1.0, 0.0], 0.75 * w),
            c([-s, 0.0], [1.0, 0.0], 0.75 * w),
            c([0.0, -3.0 * s], [0.0, 1.0], 0.5 * w),
        ],
    );
    g.friction_coefficient = 0.5;
    g
}

fn main() {
    println!("| operation | median ns/op | p99 ns/op | mean ns/op |");
    println!("|---|---:|---:|---:|");
    for (vertices, dented) in [(64, false), (256, false), (64, true), (256, true)] {
        let scenario = ellipse_scenario(vertices, dented);
        let mut plant = grasp_plant(&scenario).expect("plant");
        let substeps = plant.substeps();
        let mut u = [0.0; 3];
        let mut step = || {
            for (i, (c, u)) in scenario.contacts.iter().zip(u.iter_mut()).enumerate() {
                let f = plant.contact(i).map_or(0.0, |t| t.axial_force_n);
                *u = force_control_command(f, c.normal_force_n, scenario.force_gain);
            }
            plant.step(black_box(&u)).expect("step");
        };
        for _ in 0..500 {
            step();
        }
        let mut t = time(2000, 10, &mut step);
        stats(
            &format!(
                "grasp plant period, {} {vertices} vertices, 3 contacts, {substeps} sub-steps",
                if dented { "dented ellipse" } else { "ellipse" }
            ),
            &mut t,
        );
        assert_eq!(
            plant.verdict(),
            plant_simulator::grasp::Verdict::Held,
            "the benchmarked grasp must stay held"
        );
    }
    hand_plant_period();
}

/// The held thesis ellipse of the `HandPlant` tests: fingers placed on the waist (1.5 m g
/// each) and under it (0.5 m g), closed, the support released; then `step` + `state`.
fn hand_plant_period() {
    let mut model = dexpipe_world::Model::default();
    model.hand.finger_mass_kg = 1.0;
    model.hand.force_noise_sigma_n = 0.01;
    let mut plant =
        HandPlant::new(HandPlantConfig::from_model(&model).expect("config")).expect("plant");
    let w = 0.1 * 9.81;
    let placed = |point_m, inward_direction, actuator_force_n| FingerCommand {
        actuator_force_n,
        mode: FingerMode::Force,
        motion: FingerMotion::Place,
        preshape_id: 1,
        preshape: PreShape {
            point_m,
            inward_direction,
        },
        ..FingerCommand::default()
    };
    let commands = [
        placed([0.02, 0.0], [-1.0, 0.0], 1.5 * w),
        placed([-0.02, 0.0], [1.0, 0.0], 1.5 * w),
        placed([0.0, -0.06], [0.0, 1.0], 0.5 * w),
    ];
    plant
        .apply_command(&commands, HandPhase::NotHolding, false)
        .expect("command");
    for _ in 0..1000 {
        plant.step().expect("step");
    }
    plant
        .apply_command(&commands, HandPhase::Holding, false)
        .expect("command");
    for _ in 0..500 {
        plant.step().expect("step");
    }
    let substeps = plant.grasp().substeps();
    let mut t = time(2000, 10, || {
        plant.step().expect("step");
        black_box(plant.state());
    });
    stats(
        &format!("hand plant period (step + state), ellipse 512 vertices, 3 contacts, {substeps} sub-steps"),
        &mut t,
    );
    let state = plant.state();
    assert!(state.fingers[..3].iter().all(|f| f.in_contact));
    assert_eq!(
        state.verdict,
        Verdict::Held,
        "the benchmarked grasp must stay held"
    );
}
