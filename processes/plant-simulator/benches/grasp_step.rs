//! Cost of one physical-plant step: one 1 ms control period of `grasp::GraspPlant` (the
//! object and three contacts, all sub-steps) on the thesis ellipse held by three fingers
//! under the eq. 4.6 force controller, beside the peer in the same run: one period of the
//! 1-D `Plant` (three fingers pressing a surface at x = 0, RK4, 10 sub-steps). The ellipse is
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
use plant_simulator::{
    ContactKind, ContactModel, FingerCommand, FingerConfig, FingerMode, Plant, PlantConfig,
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
    let finger = FingerConfig {
        mass_kg: 1000.0,
        contact: ContactModel {
            stiffness_n_per_m: 1e4,
            damping_ns_per_m: 300.0,
            kind: ContactKind::Unilateral,
        },
        initial_position_m: 5e-4,
        initial_velocity_m_per_s: 0.0,
    };
    let mut config = PlantConfig::single_finger(finger);
    config.fingers = vec![finger; 3];
    let mut plant = Plant::new(config).expect("plant");
    let command = [FingerCommand {
        actuator_force_n: 5.0,
        position_setpoint_m: 0.0,
        mode: FingerMode::Force,
    }; 3];
    plant.apply_command(&command, false).expect("command");
    let mut t = time(2000, 10, || {
        plant.step(black_box(1e-3)).expect("step");
    });
    stats(
        "peer: 1-D plant period, 3 fingers at x = 0, RK4 x 10",
        &mut t,
    );
}
