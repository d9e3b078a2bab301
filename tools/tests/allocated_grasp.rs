//! The allocator's forces (thesis ch. 2) applied in the physical plant (plant-simulator's
//! `grasp`), in one process without IPC: the Example 1 start grasp on the thesis ellipse holds
//! with the allocator's forces under the default force noise, and an allocation for an
//! external wrench holds while the same forces scaled by 0.7 do not.

use force_allocator::{Allocator, Contact, Method};
use grasp_planner::Boundary;
use plant_simulator::grasp::{
    force_control_command, grasp_plant, ContactSpec, GraspScenario, ObjectSpec, Pose2, Twist2,
    Verdict, WrenchSchedule,
};
use plant_simulator::GaussianNoise;

const G: f64 = 9.81;
const MASS_KG: f64 = 0.1;
const MU: f64 = 0.3;
/// The planner's default `friction_safety_factor`: the plan (and so the allocator) takes mu / 2.
const SAFETY_FACTOR: f64 = 2.0;

/// The thesis ellipse (s = 0.02 m: semi-axes 0.02 m and 0.06 m) as the plant's polygon.
fn ellipse_object() -> ObjectSpec {
    let n = 256;
    ObjectSpec {
        vertices_m: (0..n)
            .map(|i| {
                let t = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
                [0.02 * t.cos(), 0.06 * t.sin()]
            })
            .collect(),
        mass_kg: MASS_KG,
        world_from_object: Pose2::new(0.0, 0.0, 0.0),
        twist: Twist2::default(),
    }
}

/// Example 1's start grasp (1-based [4, 1, 20] on the 40-point boundary).
fn example_1_start() -> Vec<([f64; 2], [f64; 2])> {
    let boundary = Boundary::ellipse(0.02, 0.06, 40).expect("ellipse");
    [3usize, 0, 19]
        .iter()
        .map(|&i| {
            let theta = boundary.normals_rad()[i];
            (boundary.points_m()[i], [theta.cos(), theta.sin()])
        })
        .collect()
}

/// The allocator's normal forces for `contacts` balancing gravity (object frame = world at
/// rest) plus `external` (force N, torque N m, planar: fx, fy, tz), planned with the friction
/// coefficient `mu_plan`.
fn allocated_normals(
    contacts: &[([f64; 2], [f64; 2])],
    mu_plan: f64,
    external: [f64; 3],
) -> Vec<f64> {
    let contacts: Vec<Contact> = contacts
        .iter()
        .map(|(p, n)| Contact::planar(*p, *n).expect("contact"))
        .collect();
    let wrench = [
        external[0],
        -MASS_KG * G + external[1],
        0.0,
        0.0,
        0.0,
        external[2],
    ];
    let solution = Allocator::new(Method::ActiveSet)
        .solve(&contacts, mu_plan, 8, wrench)
        .expect("solve");
    assert_eq!(
        solution.status,
        force_allocator::Status::Optimal,
        "{solution:?}"
    );
    solution.forces_n.iter().map(|f| f[0]).collect()
}

/// Runs the force-controlled grasp for `duration_s` with Gaussian force-sensor noise of
/// `sigma_n` (seeded); returns (verdict, largest displacement m, first slip s).
fn hold(
    contacts: &[([f64; 2], [f64; 2])],
    normals_n: &[f64],
    external: [f64; 3],
    duration_s: f64,
    sigma_n: f64,
) -> (Verdict, f64, Option<f64>) {
    let mut scenario = GraspScenario::new(
        ellipse_object(),
        contacts
            .iter()
            .zip(normals_n)
            .map(|((p, n), &f)| ContactSpec {
                point_m: *p,
                inward_normal: *n,
                normal_force_n: f,
            })
            .collect(),
    );
    scenario.friction_coefficient = MU;
    scenario.duration_s = duration_s;
    scenario.external_wrench = WrenchSchedule::constant(external).expect("wrench");
    let mut plant = grasp_plant(&scenario).expect("plant");
    let mut noise = GaussianNoise::new(7);
    let mut u = vec![0.0; contacts.len()];
    let periods = (duration_s / plant.period_s()).round() as u64;
    for _ in 0..periods {
        for (i, (u, &f_d)) in u.iter_mut().zip(normals_n).enumerate() {
            let measured =
                plant.contact(i).map_or(0.0, |t| t.axial_force_n) + noise.normal(sigma_n);
            *u = force_control_command(measured, f_d, scenario.force_gain);
        }
        plant.step(&u).expect("step");
    }
    for i in 0..contacts.len() {
        if let Some(t) = plant.contact(i) {
            eprintln!(
                "  contact {i}: f_n {:.3} N, f_t {:.3} N (ratio {:.3}), sliding {}",
                t.normal_force_n,
                t.tangential_force_n,
                t.tangential_force_n / t.normal_force_n,
                t.sliding
            );
        }
    }
    let m = plant.monitor();
    (m.verdict(), m.max_displacement_m(), m.first_slip_s())
}

#[test]
fn the_example_1_start_grasp_holds_for_5_s_with_the_allocators_forces_and_noise() {
    let contacts = example_1_start();
    let normals = allocated_normals(&contacts, MU / SAFETY_FACTOR, [0.0; 3]);
    let (verdict, moved_m, slip) = hold(&contacts, &normals, [0.0; 3], 5.0, 0.01);
    eprintln!("Example 1 start grasp, forces {normals:.3?} N: {verdict:?}, moved {moved_m:.2e} m");
    assert_eq!(verdict, Verdict::Held, "first slip {slip:?}");
    assert!(moved_m < 1e-3);
}

#[test]
fn an_allocation_for_an_external_wrench_holds_and_70_percent_of_it_does_not() {
    let contacts = example_1_start();
    let external = [0.3, 0.0, 0.002];
    let normals = allocated_normals(&contacts, MU / SAFETY_FACTOR, external);
    let (verdict, moved_m, _) = hold(&contacts, &normals, external, 2.0, 0.0);
    eprintln!("forces {normals:.3?} N for {external:?}: {verdict:?}, moved {moved_m:.2e} m");
    assert_eq!(verdict, Verdict::Held);
    let weak: Vec<f64> = normals.iter().map(|f| 0.7 * f).collect();
    let (verdict, moved_m, slip) = hold(&contacts, &weak, external, 2.0, 0.0);
    eprintln!("scaled by 0.7: {verdict:?}, moved {moved_m:.2e} m, first slip {slip:?}");
    assert_ne!(verdict, Verdict::Held);
    assert!(slip.is_some());
}
