//! Scenario tests of the physical grasp: each compares the simulation with a number known
//! without it (a Coulomb threshold, a friction-cone angle, free fall, a force balance).

use super::*;
use std::f64::consts::PI;

const G: f64 = 9.81;

/// An axis-aligned rectangle of half sizes `hx`, `hy` around the origin.
fn rectangle(hx: f64, hy: f64) -> Vec<Vec2> {
    vec![[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]
}

/// The thesis ellipse x = s cos t, y = 3 s sin t with `n` vertices at half steps, so that the
/// extreme points (t = 0, pi/2, ...) fall mid-edge on straight edges.
fn ellipse(s: f64, n: usize) -> Vec<Vec2> {
    (0..n)
        .map(|k| {
            let t = 2.0 * PI * (k as f64 + 0.5) / n as f64;
            [s * t.cos(), 3.0 * s * t.sin()]
        })
        .collect()
}

fn object(vertices_m: Vec<Vec2>, mass_kg: f64) -> ObjectSpec {
    ObjectSpec {
        vertices_m,
        mass_kg,
        world_from_object: Pose2::identity(),
        twist: Twist2::default(),
    }
}

fn contact(point_m: Vec2, inward_normal: Vec2, normal_force_n: f64) -> ContactSpec {
    ContactSpec {
        point_m,
        inward_normal,
        normal_force_n,
    }
}

/// A 4 cm, 0.1 kg box squeezed by two antipodal fingers with gravity along the contact
/// tangent.
fn two_finger_box(force_n: f64, mu: f64) -> GraspScenario {
    let mut s = GraspScenario::new(
        object(rectangle(0.02, 0.02), 0.1),
        vec![
            contact([-0.02, 0.0], [1.0, 0.0], force_n),
            contact([0.02, 0.0], [-1.0, 0.0], force_n),
        ],
    );
    s.friction_coefficient = mu;
    s.duration_s = 0.5;
    s
}

#[test]
fn slip_threshold_of_two_antipodal_fingers_is_m_g_over_2_mu() {
    let mu = 0.5;
    let analytic_n = 0.1 * G / (2.0 * mu);
    let slips = |f: f64| {
        let o = simulate_grasp(&two_finger_box(f, mu)).expect("valid scenario");
        o.first_slip_s.is_some()
    };
    let (mut lo, mut hi) = (0.5 * analytic_n, 1.5 * analytic_n);
    assert!(slips(lo), "half the threshold must slip");
    assert!(!slips(hi), "1.5 times the threshold must hold");
    for _ in 0..14 {
        let mid = 0.5 * (lo + hi);
        if slips(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let threshold_n = 0.5 * (lo + hi);
    let ratio = threshold_n / analytic_n;
    eprintln!(
        "slip threshold {threshold_n:.5} N, m g / (2 mu) = {analytic_n:.5} N, ratio {ratio:.5}"
    );
    assert!((ratio - 1.0).abs() < 0.02, "ratio {ratio}");
    // Below the threshold the object does not only slip: it falls out.
    let o = simulate_grasp(&two_finger_box(0.9 * analytic_n, mu)).expect("valid");
    assert_ne!(o.verdict, Verdict::Held);
    assert!(o.max_displacement_m > 1e-3, "{o:?}");
}

/// What an inclined push did to its contact.
#[derive(Debug)]
struct PushRecord {
    slip_m: f64,
    ever_sliding: bool,
    max_tangential_over_normal: f64,
    final_tangential_over_normal: f64,
    max_rotation_rad: f64,
    travel_m: f64,
}

/// A single light finger pushes a free plate (no gravity) with a constant 1 N along an axis
/// through its centroid, inclined from the face normal by `atan(tan_ratio mu)`. Sticking, the
/// plate and finger move together along the axis, so the contact force is along the axis and
/// `f_t / f_n = tan(alpha)`: it sticks iff `tan(alpha) <= mu`.
fn inclined_push(tan_ratio: f64) -> PushRecord {
    let mu = 0.3;
    let alpha = (tan_ratio * mu).atan();
    let half_thickness = 0.005;
    let d = [alpha.sin(), alpha.cos()];
    let point = [-half_thickness * alpha.tan(), -half_thickness];
    let mut params = FingerParams::thesis_default();
    params.mass_kg = 0.5;
    let finger = FingerSpec {
        params,
        axis: ClosingAxis {
            origin_world_m: point,
            direction_world: d,
        },
        position_m: 0.0,
        velocity_m_per_s: 0.0,
    };
    let mut config =
        GraspPlantConfig::new(object(rectangle(0.1, half_thickness), 0.1), vec![finger]);
    config.gravity_m_per_s2 = [0.0, 0.0];
    config.friction_coefficient = mu;
    let mut plant = GraspPlant::new(config).expect("plant");
    let mut r = PushRecord {
        slip_m: 0.0,
        ever_sliding: false,
        max_tangential_over_normal: 0.0,
        final_tangential_over_normal: 0.0,
        max_rotation_rad: 0.0,
        travel_m: 0.0,
    };
    for _ in 0..200 {
        plant.step(&[1.0]).expect("step");
        let c = plant.contact(0).expect("one finger");
        assert!(c.in_contact, "the finger keeps pushing");
        let ratio = c.tangential_force_n.abs() / c.normal_force_n;
        r.max_tangential_over_normal = r.max_tangential_over_normal.max(ratio);
        r.final_tangential_over_normal = ratio;
        r.ever_sliding |= c.sliding;
        r.slip_m = c.slip_m;
        r.max_rotation_rad = r
            .max_rotation_rad
            .max(plant.world_from_object().theta_rad.abs());
        r.travel_m = c.finger_position_m;
    }
    r
}

#[test]
fn a_single_push_sticks_inside_the_friction_cone_and_slides_outside() {
    let inside = inclined_push(0.9);
    let outside = inclined_push(1.1);
    eprintln!("inside atan(mu):  {inside:?}");
    eprintln!("outside atan(mu): {outside:?}");
    // Both pushes carried the plate ~ 3 cm: the contact lasted.
    assert!(inside.travel_m > 0.02 && outside.travel_m > 0.02);
    assert!(!inside.ever_sliding, "tan(alpha) = 0.9 mu must stick");
    assert_eq!(inside.slip_m, 0.0);
    assert!((inside.final_tangential_over_normal - 0.9 * 0.3).abs() < 0.01);
    assert!(outside.ever_sliding, "tan(alpha) = 1.1 mu must slide");
    assert!(outside.slip_m > 2e-4, "slid {} m", outside.slip_m);
    assert!(
        (outside.final_tangential_over_normal - 0.3).abs() < 1e-9,
        "at the cap"
    );
    assert!(inside.max_rotation_rad < 1e-3 && outside.max_rotation_rad < 0.05);
}

#[test]
fn without_contact_the_object_falls_at_g_exactly() {
    let c0 = [0.1, 0.2];
    let v0 = [0.05, 0.3];
    let (theta0, omega0) = (0.3, 0.5);
    let mut spec = object(rectangle(0.02, 0.02), 0.1);
    spec.world_from_object = Pose2::new(c0[0], c0[1], theta0);
    spec.twist = Twist2 {
        vx_m_per_s: v0[0],
        vy_m_per_s: v0[1],
        omega_rad_per_s: omega0,
    };
    // A finger in the hand, retracted, never touching.
    let finger = FingerSpec {
        params: FingerParams::thesis_default(),
        axis: ClosingAxis {
            origin_world_m: [-0.05, 0.2],
            direction_world: [1.0, 0.0],
        },
        position_m: -0.01,
        velocity_m_per_s: 0.0,
    };
    let mut plant = GraspPlant::new(GraspPlantConfig::new(spec, vec![finger])).expect("plant");
    let mut worst_m: f64 = 0.0;
    for _ in 0..200 {
        plant.step(&[0.0]).expect("step");
        let t = plant.time_s();
        let truth = plant.truth();
        let expected = [c0[0] + v0[0] * t, c0[1] + v0[1] * t - 0.5 * G * t * t];
        let c = truth.centroid_world_m;
        worst_m = worst_m.max((c[0] - expected[0]).hypot(c[1] - expected[1]));
        assert!((truth.world_from_object.theta_rad - (theta0 + omega0 * t)).abs() < 1e-12);
        assert!(!truth.contacts[0].expect("finger").in_contact);
        assert_eq!(truth.verdict, Verdict::Free);
    }
    eprintln!("free fall: worst position error over 0.2 s {worst_m:e} m");
    assert!(worst_m < 1e-6, "{worst_m}");
    assert!((plant.time_s() - 0.2).abs() < 1e-12);
}

#[test]
fn three_contacts_on_one_side_drop_the_object() {
    let mut s = GraspScenario::new(
        object(rectangle(0.02, 0.02), 0.1),
        vec![
            contact([0.02, -0.01], [-1.0, 0.0], 1.0),
            contact([0.02, 0.0], [-1.0, 0.0], 1.0),
            contact([0.02, 0.01], [-1.0, 0.0], 1.0),
        ],
    );
    s.friction_coefficient = 0.5;
    s.duration_s = 0.5;
    let o = simulate_grasp(&s).expect("valid scenario");
    eprintln!("one-sided triple: {o:?}");
    assert_eq!(o.verdict, Verdict::Dropped);
    assert!(o.max_displacement_m > 0.02);
    assert!(o.first_slip_s.is_some_and(|t| t < 0.05));
}

/// Three fingers on the thesis ellipse (s = 2 cm, long axis vertical): two on the sides at
/// the waist squeezing with `f_s`, one underneath pushing up with `f_b`. The bottom force
/// passes through the centroid, the side normals cancel, and the side friction carries the
/// rest of the weight: held iff `2 mu f_s + f_b >= m g`. With f_b = 0.5 m g and
/// f_s = 0.75 m g at mu = 0.5 the margin is (0.75 + 0.5) m g / m g = 1.25 < 1 / 0.7.
fn ellipse_grasp(scale: f64) -> GraspScenario {
    let (s, m, mu) = (0.02, 0.1, 0.5);
    let weight_n = m * G;
    let (side_n, bottom_n) = (0.75 * weight_n * scale, 0.5 * weight_n * scale);
    let mut g = GraspScenario::new(
        object(ellipse(s, 64), m),
        vec![
            contact([s, 0.0], [-1.0, 0.0], side_n),
            contact([-s, 0.0], [1.0, 0.0], side_n),
            contact([0.0, -3.0 * s], [0.0, 1.0], bottom_n),
        ],
    );
    g.friction_coefficient = mu;
    g.duration_s = 3.0;
    g
}

#[test]
fn three_fingers_on_the_thesis_ellipse_hold_with_margin_and_not_at_0_7() {
    let held = simulate_grasp(&ellipse_grasp(1.0)).expect("valid scenario");
    eprintln!("ellipse, margin 1.25: {held:?}");
    assert_eq!(held.verdict, Verdict::Held);
    assert_eq!(held.first_slip_s, None);
    assert!(held.max_displacement_m < 1e-3 && held.max_rotation_rad < 1f64.to_radians());
    let weak = simulate_grasp(&ellipse_grasp(0.7)).expect("valid scenario");
    eprintln!("ellipse, margin 0.875: {weak:?}");
    assert_ne!(weak.verdict, Verdict::Held);
    assert!(weak.first_slip_s.is_some());
}

#[test]
fn an_external_force_ramp_slips_when_it_reaches_the_friction_capacity() {
    // No gravity; 1 N per finger at mu = 0.5 can carry 1 N along the tangent; the external
    // force grows at 1 N/s, so the first slip should come at 1 s.
    let mut s = two_finger_box(1.0, 0.5);
    s.gravity_m_per_s2 = [0.0, 0.0];
    s.duration_s = 1.5;
    s.external_wrench = WrenchSchedule::new(vec![
        WrenchKeyframe {
            time_s: 0.0,
            wrench: [0.0, 0.0, 0.0],
        },
        WrenchKeyframe {
            time_s: 2.0,
            wrench: [0.0, 2.0, 0.0],
        },
    ])
    .expect("schedule");
    let o = simulate_grasp(&s).expect("valid scenario");
    eprintln!("force ramp: {o:?}");
    let t = o.first_slip_s.expect("it slips");
    assert!((t - 1.0).abs() < 0.02, "first slip at {t} s");
}

#[test]
fn a_finger_reaches_its_preshape_then_closes_onto_the_planned_point() {
    let mut config = GraspPlantConfig::new(
        object(rectangle(0.02, 0.02), 0.1),
        vec![FingerSpec {
            params: FingerParams::thesis_default(),
            axis: ClosingAxis {
                origin_world_m: [-0.05, 0.03],
                direction_world: [0.0, -1.0],
            },
            position_m: 0.0,
            velocity_m_per_s: 0.0,
        }],
    );
    config.gravity_m_per_s2 = [0.0, 0.0];
    let motion = config.preshape_motion;
    let mut plant = GraspPlant::new(config).expect("plant");
    let target = PreShape {
        point_m: [-0.02, 0.005],
        inward_direction: [1.0, 0.0],
    };
    plant.preshape(0, &target).expect("valid pre-shape");
    // Travel 0.0391 m at 0.1 m/s (0.39 s) beats the quarter turn at 2 rad/s (0.79 s).
    let expected_s = (PI / 2.0) / motion.angular_speed_rad_per_s;
    let mut arrived_s = None;
    let mut touched_s = None;
    for _ in 0..2000 {
        plant.step(&[100.0]).expect("step");
        let c = plant.contact(0).expect("finger");
        if arrived_s.is_none() && !c.moving {
            arrived_s = Some(plant.time_s());
            // Arrived within this period, then closed for the rest of it.
            assert!((c.finger_position_m + motion.standoff_m).abs() < 1e-7);
            assert_eq!(c.axis.direction_world, [1.0, 0.0]);
        }
        if c.in_contact {
            touched_s = Some(plant.time_s());
            // On the axis, on the box's left face where the box is now (the stroke at
            // 0.02 m/s has already pushed the free box a little within this period).
            let pose = plant.world_from_object();
            let on_object = pose.inverse_transform_point(c.point_world_m);
            assert!((on_object[0] + 0.02).abs() < 1e-12, "{on_object:?}");
            assert!(pose.x_m > 0.0 && pose.x_m < 0.02 * 1e-3, "{pose:?}");
            assert!(
                (c.point_world_m[1] - 0.005).abs() < 1e-12,
                "{:?}",
                c.point_world_m
            );
            break;
        }
    }
    let arrived_s = arrived_s.expect("arrives");
    assert!(
        (arrived_s - expected_s).abs() <= 1e-3,
        "arrived at {arrived_s} s"
    );
    // From rest, 2 mm at 100 N / 1000 kg = 0.1 m/s^2 takes sqrt(0.04) = 0.2 s.
    let closing_s = touched_s.expect("touches") - arrived_s;
    assert!((closing_s - 0.2).abs() < 2e-3, "closed in {closing_s} s");
    // A pre-shape far from the boundary is refused.
    let off = PreShape {
        point_m: [-0.03, 0.0],
        inward_direction: [1.0, 0.0],
    };
    assert!(matches!(
        plant.preshape(0, &off),
        Err(GraspError::PointOffBoundary { .. })
    ));
    // One 3 mm off (a contact planned on a vision-made contour) is taken: the finger closes
    // along its axis until it touches.
    let near = PreShape {
        point_m: [-0.023, 0.0],
        inward_direction: [1.0, 0.0],
    };
    assert!(plant.check_preshape(0, &near).is_ok());
}

#[test]
fn the_same_scenario_gives_the_same_bits() {
    let mut s = ellipse_grasp(0.7);
    s.duration_s = 0.3;
    let mut a = Vec::new();
    let mut b = Vec::new();
    let oa = simulate_grasp_observed(&s, |t| a.push(*t)).expect("a");
    let ob = simulate_grasp_observed(&s, |t| b.push(*t)).expect("b");
    assert_eq!(oa, ob);
    assert_eq!(a.len(), 300);
    assert!(a == b, "trajectories differ");
}

#[test]
fn invalid_scenarios_are_refused_with_a_typed_error() {
    let ok = two_finger_box(1.0, 0.5);
    assert!(simulate_grasp(&ok).is_ok());
    let with = |f: &dyn Fn(&mut GraspScenario)| {
        let mut s = ok.clone();
        s.duration_s = 0.01;
        f(&mut s);
        simulate_grasp(&s)
    };
    assert!(matches!(
        with(&|s| s.contacts[1].point_m = [0.0225, 0.0]),
        Err(GraspError::PointOffBoundary { contact: 1, .. })
    ));
    assert!(
        with(&|s| s.contacts[1].point_m = [0.0205, 0.0]).is_ok(),
        "0.5 mm off is near"
    );
    assert!(matches!(
        with(&|s| s.contacts[0].inward_normal = [1.1, 0.0]),
        Err(GraspError::NormalNotUnit { contact: 0, .. })
    ));
    assert!(matches!(
        with(&|s| s.contacts[0].inward_normal = [-1.0, 0.0]),
        Err(GraspError::NormalNotInward { contact: 0 })
    ));
    assert!(matches!(
        with(&|s| s.contacts[0].normal_force_n = -0.1),
        Err(GraspError::NegativeForce { contact: 0, .. })
    ));
    assert!(matches!(
        with(&|s| s.object.mass_kg = 0.0),
        Err(GraspError::InvalidParameter { .. })
    ));
    assert!(matches!(
        with(&|s| s.finger.mass_kg = -1.0),
        Err(GraspError::InvalidParameter { .. })
    ));
    assert!(matches!(
        with(&|s| s.friction_coefficient = 0.0),
        Err(GraspError::InvalidParameter { .. })
    ));
    assert!(matches!(
        with(&|s| s.contacts.clear()),
        Err(GraspError::NoContacts)
    ));
    assert!(matches!(
        with(&|s| s.contacts = vec![s.contacts[0]; 5]),
        Err(GraspError::TooManyFingers { count: 5, .. })
    ));
    assert!(matches!(
        with(&|s| s.object.vertices_m.truncate(2)),
        Err(GraspError::InvalidPolygon { .. })
    ));
}

#[test]
fn the_substep_count_follows_the_stability_bound() {
    // Box in two fingers: per contact 300 N s/m (1/0.1 + R^2/I + 1/1000) = 12000 /s with
    // R^2/I = 30 /kg, so the bound asks for h <= 1/24000 s: 25 sub-steps.
    let box_plant = grasp_plant(&two_finger_box(1.0, 0.5)).expect("plant");
    assert_eq!(box_plant.substeps(), 25);
    // Thesis ellipse in three: 300 (10 + 36) x 3 = 41400 /s: 42 sub-steps.
    let ellipse_plant = grasp_plant(&ellipse_grasp(1.0)).expect("plant");
    assert_eq!(ellipse_plant.substeps(), 42);
    // The floor applies when the contacts are soft.
    let mut soft = two_finger_box(1.0, 0.5);
    soft.finger.contact.damping_ns_per_m = 1.0;
    soft.finger.tangential.damping_ns_per_m = 1.0;
    assert_eq!(grasp_plant(&soft).expect("plant").substeps(), 10);
}

/// The 4 cm box on its support with `fingers`, under gravity.
fn supported_box(fingers: Vec<FingerSpec>) -> GraspPlant {
    let mut config = GraspPlantConfig::new(object(rectangle(0.02, 0.02), 0.1), fingers);
    config.supported = true;
    GraspPlant::new(config).expect("plant")
}

#[test]
fn a_supported_object_stays_put_under_pressing_fingers_and_is_free() {
    // Two antipodal fingers pressed 0.1 mm in and pushing 1 N: two loaded contacts, which
    // would establish the grasp on a free object.
    let finger = |x: f64, d: f64| FingerSpec {
        params: FingerParams::thesis_default(),
        axis: ClosingAxis {
            origin_world_m: [x, 0.0],
            direction_world: [d, 0.0],
        },
        position_m: 1e-4,
        velocity_m_per_s: 0.0,
    };
    let mut plant = supported_box(vec![finger(-0.02, 1.0), finger(0.02, -1.0)]);
    let c0 = plant.truth().centroid_world_m;
    for _ in 0..300 {
        plant.step(&[1.0, 1.0]).expect("step");
        let truth = plant.truth();
        assert_eq!(truth.centroid_world_m, c0, "the support holds it");
        assert_eq!(truth.verdict, Verdict::Free);
        assert!(truth.contacts[0].expect("finger").normal_force_n > 0.0);
    }
    assert!(plant.monitor().established_s().is_none());
    // The fingers react to the contact: force-balanced at 1 N each, 0.1 mm in.
    let c = plant.contact(0).expect("finger");
    assert!((c.axial_force_n - 1.0).abs() < 0.1, "{c:?}");
}

#[test]
fn released_without_contact_the_object_falls_at_g_and_is_dropped() {
    let retracted = FingerSpec {
        params: FingerParams::thesis_default(),
        axis: ClosingAxis {
            origin_world_m: [-0.05, 0.0],
            direction_world: [1.0, 0.0],
        },
        position_m: -0.01,
        velocity_m_per_s: 0.0,
    };
    let mut plant = supported_box(vec![retracted]);
    for _ in 0..100 {
        plant.step(&[0.0]).expect("step");
    }
    let c0 = plant.truth().centroid_world_m;
    assert_eq!(c0, [0.0, 0.0]);
    assert_eq!(plant.verdict(), Verdict::Free);
    let t0 = plant.time_s();
    plant.release_support();
    assert!(!plant.is_supported());
    assert_eq!(plant.monitor().established_s(), Some(t0));
    for _ in 0..100 {
        plant.step(&[0.0]).expect("step");
        let t = plant.time_s() - t0;
        let c = plant.truth().centroid_world_m;
        assert!((c[1] + 0.5 * G * t * t).abs() < 1e-9, "{c:?} at {t} s");
        assert_eq!(c[0], 0.0);
    }
    assert_eq!(plant.verdict(), Verdict::Dropped);
}

/// The two-finger box of [`two_finger_box`] (mu = 0.5, slip threshold m g / (2 mu) = 0.98 N)
/// at `force_n` per finger; finger 0 slides 5 mm up its face under the eq. 4.6 force
/// controller. Returns the plant after 0.3 s and whether finger 0 slid at the cap and stayed
/// in contact throughout.
fn slide_on_the_box(force_n: f64) -> (GraspPlant, bool, bool) {
    let scenario = two_finger_box(force_n, 0.5);
    let mut plant = grasp_plant(&scenario).expect("plant");
    let target = PreShape {
        point_m: [-0.02, 0.005],
        inward_direction: [1.0, 0.0],
    };
    plant.slide(0, &target).expect("a reachable pre-shape");
    assert!(plant.is_moving(0) && plant.contact(0).expect("finger").moving);
    let (mut slid, mut kept_contact) = (false, true);
    let mut u = [0.0; 2];
    for _ in 0..300 {
        for (i, u) in u.iter_mut().enumerate() {
            let measured = plant.contact(i).map_or(0.0, |t| t.axial_force_n);
            *u = force_control_command(measured, force_n, scenario.force_gain);
        }
        plant.step(&u).expect("step");
        let c = plant.contact(0).expect("finger");
        slid |= c.moving && c.sliding;
        kept_contact &= c.in_contact;
    }
    (plant, slid, kept_contact)
}

/// The slide is a rolling fingertip: its contact point moves 5 mm up the face without
/// slipping on it, so it keeps transmitting its share of the weight and drags nothing; the
/// object stays held within the 1 mm / 1 deg tolerance.
#[test]
fn a_finger_slides_5_mm_along_its_face_keeping_contact_and_the_object_in_the_hand() {
    let (plant, slid, kept_contact) = slide_on_the_box(3.0);
    let c = plant.contact(0).expect("finger");
    let truth = plant.truth();
    eprintln!("slide at 3 N: {truth:?}");
    assert!(!slid, "a rolling contact is never at the friction cap");
    assert!(kept_contact, "it never lifted");
    assert!(!c.moving, "the slide is over (5 mm at 0.1 m/s: 50 ms)");
    assert_eq!(
        c.axis.origin_world_m,
        [-0.02, 0.005],
        "the axis reached the pre-shape"
    );
    // Force control kept the normal force through the slide.
    assert!((c.normal_force_n - 3.0).abs() < 0.1, "{c:?}");
    assert_eq!(truth.verdict, Verdict::Held);
    assert!(truth.max_displacement_m < 1e-3, "{truth:?}");
    assert!(truth.max_rotation_rad < 1f64.to_radians(), "{truth:?}");
}

#[test]
fn the_same_slide_with_too_little_normal_force_drops_the_object() {
    let (plant, _, _) = slide_on_the_box(0.3);
    eprintln!("slide at 0.3 N: {:?}", plant.truth());
    assert_eq!(plant.verdict(), Verdict::Dropped);
}

/// The 4 cm box (mu 0.5) held by three fingers: 0 and 2 on its left face, 1 cm above and below
/// the centroid, at 2 N each, and 1 on its right face at 4 N; their friction springs share
/// the weight. Finger 2 is then unloaded to 0.3 N over 0.3 s while finger 0 takes over its
/// normal force: once its cap falls below its share of the weight, finger 2's contact slides
/// (its spring hands the load to the others) until the ramp ends, some 60 ms, while the object
/// stays where the others hold it. Returns the truth after 0.6 s, with finger 2 let go of
/// (`let_go`) or not, and whether its contact slid.
fn box_with_a_finger_unloaded(let_go: bool) -> (GraspTruth, bool) {
    let stiffness_n_per_m = FingerParams::thesis_default().contact.stiffness_n_per_m;
    let finger = |origin_world_m: Vec2, inward: f64, force_n: f64| FingerSpec {
        params: FingerParams::thesis_default(),
        axis: ClosingAxis {
            origin_world_m,
            direction_world: [inward, 0.0],
        },
        position_m: force_n / stiffness_n_per_m,
        velocity_m_per_s: 0.0,
    };
    let mut config = GraspPlantConfig::new(
        object(rectangle(0.02, 0.02), 0.1),
        vec![
            finger([-0.02, 0.01], 1.0, 2.0),
            finger([0.02, 0.0], -1.0, 4.0),
            finger([-0.02, -0.01], 1.0, 2.0),
        ],
    );
    config.friction_coefficient = 0.5;
    let mut plant = GraspPlant::new(config).expect("plant");
    plant.let_go(2, let_go);
    let gain = 40.0;
    let mut slid = false;
    for period in 0..600 {
        let share = ((period as f64 - 100.0) / 300.0).clamp(0.0, 1.0);
        let unloaded_n = 2.0 - 1.7 * share;
        let set_points_n = [4.0 - unloaded_n, 4.0, unloaded_n];
        let mut u = [0.0; 3];
        for (i, u) in u.iter_mut().enumerate() {
            let measured = plant.contact(i).map_or(0.0, |t| t.axial_force_n);
            *u = force_control_command(measured, set_points_n[i], gain);
        }
        plant.step(&u).expect("step");
        slid |= plant.contact(2).is_some_and(|c| c.sliding);
    }
    (plant.truth(), slid)
}

/// A contact that slides for longer than the persistence while the others hold the object
/// makes it slipping, though it stays in the hand; the same contact let go of (its finger
/// unloading to leave) is the finger leaving, not a slip.
#[test]
fn a_contact_let_go_of_may_slide_without_the_object_slipping() {
    let (counted, counted_slid) = box_with_a_finger_unloaded(false);
    let (let_go, let_go_slid) = box_with_a_finger_unloaded(true);
    for (truth, slid) in [(&counted, counted_slid), (&let_go, let_go_slid)] {
        eprintln!("{:?} {:?} {slid}", truth.verdict, truth.first_slip_s);
        assert!(slid, "{truth:?}");
        assert!(truth.max_displacement_m < 1e-3, "{truth:?}");
        assert!(truth.max_rotation_rad < 1f64.to_radians(), "{truth:?}");
    }
    assert!(counted.first_slip_s.is_some(), "{counted:?}");
    assert_eq!(let_go.verdict, Verdict::Held);
    assert_eq!(let_go.first_slip_s, None, "{let_go:?}");
}
