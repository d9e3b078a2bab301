//! Tests: thesis Tables 2.1-2.3, every answer checked against its KKT conditions, property tests
//! comparing the two methods on random grasps.

#![allow(clippy::unwrap_used)]

use super::*;
use proptest::prelude::*;

const SQRT3: f64 = 1.732_050_807_568_877_2;

/// The exact grasp map of eq. 2.54 (0.86, 1.73, 2.59 are sqrt(3)/2, sqrt(3), 1.5 sqrt(3)).
fn thesis_grasp_map_rows() -> Vec<Vec<f64>> {
    let h = SQRT3 / 2.0;
    let t = 1.5 * SQRT3;
    vec![
        vec![-h, 0.5, 0.0, 1.0, 0.0, 0.0, -h, 0.5, 0.0],
        vec![-0.5, -h, 0.0, 0.0, 1.0, 0.0, 0.5, h, 0.0],
        vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0],
        vec![0.0, 0.0, t, 0.0, 0.0, 0.0, 0.0, 0.0, -t],
        vec![0.0, 0.0, -0.5, 0.0, 0.0, 1.0, 0.0, 0.0, -0.5],
        vec![2.0, -SQRT3, 0.0, 0.0, -1.0, 0.0, -2.0, SQRT3, 0.0],
    ]
}

/// The contacts behind eq. 2.54 (read off its columns): the third frame is left-handed.
fn thesis_contacts() -> Vec<Contact> {
    let h = SQRT3 / 2.0;
    vec![
        Contact::new(
            [0.5, 1.5 * SQRT3, 0.0],
            [-h, -0.5, 0.0],
            [0.5, -h, 0.0],
            [0.0, 0.0, 1.0],
        )
        .unwrap(),
        Contact::new(
            [-1.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        )
        .unwrap(),
        Contact::new(
            [0.5, -1.5 * SQRT3, 0.0],
            [-h, 0.5, 0.0],
            [0.5, h, 0.0],
            [0.0, 0.0, 1.0],
        )
        .unwrap(),
    ]
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Every check the issue asks of every answer: equilibrium, cones, KKT.
fn check_answer(grasp_map: &GraspMap, problem: &ReducedProblem, wrench: &[f64; 6], s: &Solution) {
    assert_eq!(s.status, Status::Optimal);
    let produced = grasp_map.wrench_of(&s.forces_n).unwrap();
    let residual: Vec<f64> = produced.iter().zip(wrench).map(|(p, w)| p + w).collect();
    assert!(
        norm(&residual) <= 1e-9 * norm(wrench).max(1e-300),
        "equilibrium residual {residual:?}"
    );
    let f_norm = s.norm_n;
    for (i, force) in s.forces_n.iter().enumerate() {
        for row in problem.cone_rows() {
            let value = row[0] * force[0] + row[1] * force[1] + row[2] * force[2];
            assert!(value <= 1e-9 * f_norm, "contact {i}: face value {value}");
        }
    }
    // h = N'(f - f^p) since N is orthonormal.
    let f: Vec<f64> = s.forces_n.iter().flatten().copied().collect();
    let fp = problem.particular_force();
    let h: Vec<f64> = (0..problem.null_dim())
        .map(|k| {
            let column = problem.null_basis_column(k).unwrap();
            column
                .iter()
                .zip(&f)
                .zip(fp)
                .map(|((n, fi), pi)| n * (fi - pi))
                .sum()
        })
        .collect();
    let kkt = problem.kkt(&h, &s.multipliers);
    let scale = f_norm.max(1e-300);
    assert!(kkt.stationarity <= 1e-8 * scale, "{kkt:?}");
    assert!(kkt.primal_violation <= 1e-9 * scale, "{kkt:?}");
    assert_eq!(kkt.dual_violation, 0.0, "{kkt:?}");
    assert!(kkt.complementarity <= 1e-8 * scale * scale, "{kkt:?}");
}

#[test]
fn grasp_map_from_contacts_is_eq_2_54() {
    let from_contacts = GraspMap::from_contacts(&thesis_contacts()).unwrap();
    let exact = GraspMap::from_rows(&thesis_grasp_map_rows()).unwrap();
    let printed = [
        [-0.86, 0.50, 0.0, 1.0, 0.0, 0.0, -0.86, 0.50, 0.0],
        [-0.50, -0.86, 0.0, 0.0, 1.0, 0.0, 0.50, 0.86, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 2.59, 0.0, 0.0, 0.0, 0.0, 0.0, -2.59],
        [0.0, 0.0, -0.50, 0.0, 0.0, 1.0, 0.0, 0.0, -0.50],
        [2.0, -1.73, 0.0, 0.0, -1.0, 0.0, -2.0, 1.73, 0.0],
    ];
    for (r, row) in printed.iter().enumerate() {
        for (c, value) in row.iter().enumerate() {
            let a = from_contacts.get(r, c).unwrap();
            assert!((a - exact.get(r, c).unwrap()).abs() < 1e-15, "({r},{c})");
            assert!((a - value).abs() < 0.01, "({r},{c}) {a} vs printed {value}");
        }
    }
    assert_eq!(from_contacts.get(6, 0), None);
}

#[test]
fn decomposition_is_orthonormal_and_balances() {
    let g = GraspMap::from_rows(&thesis_grasp_map_rows()).unwrap();
    let w = [1.0, -2.0, 5.0, -4.0, 1.0, 2.0];
    let problem = ReducedProblem::new(&g, 0.3, 12, w).unwrap();
    assert_eq!(problem.rank(), 6);
    assert_eq!(problem.null_dim(), 3);
    assert_eq!(problem.constraint_count(), 36);
    let fp = problem.particular_force();
    let fp_forces: Vec<[f64; 3]> = fp.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    let produced = g.wrench_of(&fp_forces).unwrap();
    for (p, wi) in produced.iter().zip(&w) {
        assert!((p + wi).abs() < 1e-12);
    }
    for j in 0..3 {
        let nj = problem.null_basis_column(j).unwrap();
        let forces: Vec<[f64; 3]> = nj.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
        assert!(
            norm(&g.wrench_of(&forces).unwrap()) < 1e-12,
            "N is in null(G)"
        );
        let along_fp: f64 = nj.iter().zip(fp).map(|(a, b)| a * b).sum();
        assert!(along_fp.abs() < 1e-12, "f^p is orthogonal to N");
        for k in 0..3 {
            let nk = problem.null_basis_column(k).unwrap();
            let d: f64 = nj.iter().zip(nk).map(|(a, b)| a * b).sum();
            assert!((d - if j == k { 1.0 } else { 0.0 }).abs() < 1e-12);
        }
    }
    // A = A^c N and b = A^c f^p, row by row.
    let rows = problem.cone_rows();
    for i in 0..3 {
        for (j, row) in rows.iter().enumerate() {
            let r = i * 12 + j;
            let b: f64 = (0..3).map(|c| row[c] * fp[3 * i + c]).sum();
            assert!((problem.b()[r] - b).abs() < 1e-12);
            for k in 0..3 {
                let nk = problem.null_basis_column(k).unwrap();
                let a: f64 = (0..3).map(|c| row[c] * nk[3 * i + c]).sum();
                assert!((problem.a_row(r).unwrap()[k] - a).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn cone_rows_follow_eq_2_28() {
    for m in [3, 4, 5, 8, 12, 20] {
        let mu = 0.3;
        let rows = friction_cone_rows(mu, m).unwrap();
        assert_eq!(rows.len(), m);
        let step = 2.0 * std::f64::consts::PI / m as f64;
        for (k, row) in rows.iter().enumerate() {
            // Face k passes through the (reflected) vertices -v_k and -v_{k+1}, alpha_n = 1.
            for vertex in [k + 1, k + 2] {
                let phi = step * vertex as f64;
                let value = row[0] - row[1] * mu * phi.cos() - row[2] * mu * phi.sin();
                assert!(value.abs() < 1e-12, "m={m} k={k}");
            }
            // The axis is strictly inside, a force outside the true cone is not.
            assert!(row[0] < 0.0);
        }
        for q in 0..64 {
            let angle = q as f64 * 0.1;
            let (s, c) = angle.sin_cos();
            let inscribed = mu * (std::f64::consts::PI / m as f64).cos() * 0.999;
            let inside = [1.0, inscribed * c, inscribed * s];
            assert!(rows
                .iter()
                .all(|r| r[0] * inside[0] + r[1] * inside[1] + r[2] * inside[2] <= 0.0));
            let outside = [1.0, mu * 1.001 * c, mu * 1.001 * s];
            assert!(rows
                .iter()
                .any(|r| r[0] * outside[0] + r[1] * outside[1] + r[2] * outside[2] > 0.0));
        }
    }
    assert_eq!(
        friction_cone_rows(0.0, 4),
        Err(AllocError::InvalidFriction(0.0))
    );
    assert_eq!(friction_cone_rows(0.3, 2), Err(AllocError::InvalidFaces(2)));
}

struct TableColumn {
    m: usize,
    forces: [[f64; 3]; 3],
    norm: f64,
}

fn check_table(wrench: [f64; 6], columns: &[TableColumn]) {
    let g = GraspMap::from_rows(&thesis_grasp_map_rows()).unwrap();
    for method in [Method::ActiveSet, Method::DualGradient] {
        for column in columns {
            let problem = ReducedProblem::new(&g, 0.3, column.m, wrench).unwrap();
            let mut allocator = Allocator::new(method);
            let s = allocator.solve_reduced(&problem).unwrap();
            check_answer(&g, &problem, &wrench, &s);
            println!(
                "{method:?} m={}: forces {:?} norm {:.4} iterations {}",
                column.m, s.forces_n, s.norm_n, s.iterations
            );
            assert!(
                (s.norm_n - column.norm).abs() < 1e-3,
                "{method:?} m={} norm {}",
                column.m,
                s.norm_n
            );
            for (got, want) in s.forces_n.iter().zip(&column.forces) {
                for (a, b) in got.iter().zip(want) {
                    assert!(
                        (a - b).abs() < 1e-3,
                        "{method:?} m={}: {got:?} vs {want:?}",
                        column.m
                    );
                }
            }
        }
    }
}

#[test]
fn table_2_1_weight_only() {
    let f = [
        [1.1111, 0.0, 0.3333],
        [1.9245, 0.0, 0.3333],
        [1.1111, 0.0, 0.3333],
    ];
    let columns: Vec<TableColumn> = [4, 8, 12, 20]
        .into_iter()
        .map(|m| TableColumn {
            m,
            forces: f,
            norm: 2.5507,
        })
        .collect();
    check_table([0.0, 0.0, -1.0, 0.0, 0.0, 0.0], &columns);
}

#[test]
fn table_2_2_general_wrench() {
    let columns = [
        TableColumn {
            m: 4,
            forces: [
                [5.2555, -1.0131, -0.5635],
                [10.1291, 0.2452, -2.3333],
                [7.0104, 0.0, -2.1031],
            ],
            norm: 13.8071,
        },
        TableColumn {
            m: 8,
            forces: [
                [4.8792, -1.2303, -0.5635],
                [9.9119, -0.1310, -2.3333],
                [7.0104, 0.0, -2.1031],
            ],
            norm: 13.5246,
        },
        TableColumn {
            m: 12,
            forces: [
                [4.7853, -1.2846, -0.5635],
                [9.8576, -0.2250, -2.3333],
                [7.0104, 0.0, -2.1031],
            ],
            norm: 13.4575,
        },
        TableColumn {
            m: 20,
            forces: [
                [4.2417, -1.1234, -0.5635],
                [9.2770, -1.1292, -2.3333],
                [7.3711, 0.6833, -2.1031],
            ],
            norm: 13.0988,
        },
    ];
    check_table([1.0, -2.0, 5.0, -4.0, 1.0, 2.0], &columns);
}

/// Sec. 2.4, Table 2.3: the object of eq. 2.54 turned clockwise by 2 pi about z in 100 steps
/// with its plane vertical, so the unit weight (world -y) moves in the object frame:
/// `w_ext = [sin θ, -cos θ, 0, 0, 0, 0]`, θ_k = 2 pi k / 100, k = 0..99. The first solve is
/// cold, the others warm-started from the previous one.
#[test]
fn table_2_3_rotation_with_warm_start() {
    let g = GraspMap::from_rows(&thesis_grasp_map_rows()).unwrap();
    println!("Table 2.3 (rotation, 100 samples, warm start), iterations per solve:");
    println!("| method | m | average | maximum | maximum warm |");
    println!("|---|---|---|---|---|");
    for m in [12, 20] {
        let mut norms = Vec::new();
        for method in [Method::DualGradient, Method::ActiveSet] {
            let mut allocator = Allocator::new(method);
            let mut iterations = Vec::new();
            let mut method_norms = Vec::new();
            for k in 0..100 {
                let theta = 2.0 * std::f64::consts::PI * k as f64 / 100.0;
                let wrench = [theta.sin(), -theta.cos(), 0.0, 0.0, 0.0, 0.0];
                let problem = ReducedProblem::new(&g, 0.3, m, wrench).unwrap();
                let s = allocator.solve_reduced(&problem).unwrap();
                check_answer(&g, &problem, &wrench, &s);
                iterations.push(s.iterations);
                method_norms.push(s.norm_n);
            }
            let average = iterations.iter().sum::<usize>() as f64 / iterations.len() as f64;
            let maximum = iterations.iter().max().copied().unwrap_or(0);
            let maximum_warm = iterations.iter().skip(1).max().copied().unwrap_or(0);
            println!("| {method:?} | {m} | {average:.1} | {maximum} | {maximum_warm} |");
            norms.push(method_norms);
        }
        for (a, b) in norms[0].iter().zip(&norms[1]) {
            assert!((a - b).abs() <= 1e-8 * b, "methods disagree: {a} vs {b}");
        }
    }
}

#[test]
fn warm_start_reuses_the_solution() {
    let g = GraspMap::from_rows(&thesis_grasp_map_rows()).unwrap();
    let w = [1.0, -2.0, 5.0, -4.0, 1.0, 2.0];
    for method in [Method::ActiveSet, Method::DualGradient] {
        let mut allocator = Allocator::new(method);
        let cold = allocator.solve_grasp_map(&g, 0.3, 12, w).unwrap();
        let warm = allocator.solve_grasp_map(&g, 0.3, 12, w).unwrap();
        assert!(
            warm.iterations <= 1 + cold.iterations / 10,
            "{method:?}: {} vs {}",
            warm.iterations,
            cold.iterations
        );
        assert!((warm.norm_n - cold.norm_n).abs() < 1e-9 * cold.norm_n);
        allocator.reset();
        let again = allocator.solve_grasp_map(&g, 0.3, 12, w).unwrap();
        assert_eq!(again.iterations, cold.iterations);
        // A different face count does not use the stale state.
        let other = allocator.solve_grasp_map(&g, 0.3, 8, w).unwrap();
        assert_eq!(other.status, Status::Optimal);
    }
}

#[test]
fn pulling_wrench_is_infeasible_for_both_methods() {
    // All three normals along +x: the contacts can only push the object towards +x.
    let contacts = [
        Contact::new(
            [0.0, 1.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        )
        .unwrap(),
        Contact::new(
            [0.0, -1.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        )
        .unwrap(),
        Contact::new(
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        )
        .unwrap(),
    ];
    let g = GraspMap::from_contacts(&contacts).unwrap();
    let pull = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]; // needs G f = (-1, ...)
    let push = [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let infeasible = ReducedProblem::new(&g, 0.5, 8, pull).unwrap();
    assert_eq!(infeasible.rank(), 6);
    assert!(infeasible.feasibility_margin().unwrap() > 0.0);
    for method in [Method::ActiveSet, Method::DualGradient] {
        let mut allocator = Allocator::new(method);
        let s = allocator.solve(&contacts, 0.5, 8, pull).unwrap();
        assert_eq!(s.status, Status::Infeasible, "{method:?}");
        assert!(s.forces_n.is_empty());
        let problem = ReducedProblem::new(&g, 0.5, 8, push).unwrap();
        let s = allocator.solve(&contacts, 0.5, 8, push).unwrap();
        check_answer(&g, &problem, &push, &s);
    }
}

#[test]
fn two_contacts_are_rank_deficient() {
    // Two opposite fingers on the x axis of a planar object: G has rank 5 (no torque about the
    // line through the contacts).
    let contacts = [
        Contact::planar([-1.0, 0.0], [1.0, 0.0]).unwrap(),
        Contact::planar([1.0, 0.0], [-1.0, 0.0]).unwrap(),
    ];
    let g = GraspMap::from_contacts(&contacts).unwrap();
    // Weight out of the plane, centre of mass off the line of the contacts: unbalanceable.
    let weight = [0.0, 0.0, -1.0, 0.3, 0.0, 0.0];
    // In-plane weight: balanced by friction.
    let in_plane = [0.0, -1.0, 0.0, 0.0, 0.0, 0.0];
    for method in [Method::ActiveSet, Method::DualGradient] {
        let mut allocator = Allocator::new(method);
        let s = allocator.solve(&contacts, 0.5, 8, weight).unwrap();
        assert_eq!(s.status, Status::RankDeficient, "{method:?}");
        assert_eq!(s.grasp_map_rank, 5);
        let s = allocator.solve(&contacts, 0.5, 8, in_plane).unwrap();
        let problem = ReducedProblem::new(&g, 0.5, 8, in_plane).unwrap();
        assert_eq!(problem.null_dim(), 1);
        check_answer(&g, &problem, &in_plane, &s);
        assert_eq!(s.grasp_map_rank, 5);
        // Each finger carries half the weight by friction: alpha_t = 0.5, alpha_n = 0.5/mu' with
        // the pyramid's inscribed friction along t1 for m = 8 (a vertex at 90 degrees).
        for force in &s.forces_n {
            assert!((force[0] - 1.0).abs() < 1e-9, "{force:?}");
        }
    }
}

#[test]
fn zero_wrench_needs_no_force() {
    let g = GraspMap::from_rows(&thesis_grasp_map_rows()).unwrap();
    for method in [Method::ActiveSet, Method::DualGradient] {
        let s = Allocator::new(method)
            .solve_grasp_map(&g, 0.3, 12, [0.0; 6])
            .unwrap();
        assert_eq!(s.status, Status::Optimal);
        assert!(s.norm_n < 1e-15);
    }
}

#[test]
fn invalid_inputs_are_errors() {
    let mut allocator = Allocator::new(Method::ActiveSet);
    let contacts = thesis_contacts();
    assert_eq!(
        allocator.solve(&[], 0.3, 4, [0.0; 6]),
        Err(AllocError::ContactCount(0))
    );
    assert_eq!(
        allocator
            .solve(&contacts, f64::NAN, 4, [0.0; 6])
            .map(|_| ())
            .unwrap_err()
            .to_string(),
        "friction coefficient must be finite and > 0, got NaN"
    );
    assert_eq!(
        allocator.solve(&contacts, 0.3, 4, [f64::INFINITY, 0.0, 0.0, 0.0, 0.0, 0.0]),
        Err(AllocError::InvalidWrench)
    );
    let skewed = Contact::new([0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.7, 0.7]);
    assert!(matches!(skewed, Err(AllocError::InvalidContact { .. })));
    let mut bad = contacts.clone();
    bad[1].normal = [2.0, 0.0, 0.0];
    assert!(matches!(
        allocator.solve(&bad, 0.3, 4, [0.0; 6]),
        Err(AllocError::InvalidContact { index: 1, .. })
    ));
    assert!(GraspMap::from_rows(&vec![vec![0.0; 9]; 5]).is_err());
    assert!(GraspMap::from_rows(&vec![vec![0.0; 8]; 6]).is_err());
    let mut ragged = thesis_grasp_map_rows();
    ragged[3].pop();
    assert!(GraspMap::from_rows(&ragged).is_err());
    assert!(Contact::planar([0.0, 0.0], [0.0, 0.0]).is_err());
    assert!(Allocator::with_options(
        Method::ActiveSet,
        Options {
            tolerance: 0.0,
            max_iterations: 10
        }
    )
    .is_err());
}

#[test]
fn iteration_cap_is_reported_not_hidden() {
    let g = GraspMap::from_rows(&thesis_grasp_map_rows()).unwrap();
    let options = Options {
        tolerance: 1e-12,
        max_iterations: 3,
    };
    let mut allocator = Allocator::with_options(Method::DualGradient, options).unwrap();
    let s = allocator
        .solve_grasp_map(&g, 0.3, 12, [1.0, -2.0, 5.0, -4.0, 1.0, 2.0])
        .unwrap();
    assert_eq!(s.status, Status::IterationLimit);
    assert!(s.forces_n.is_empty());
}

/// A random contact: position in a box, unit normal, random tangent frame.
fn contact_strategy() -> impl Strategy<Value = Contact> {
    (
        prop::array::uniform3(-1.0..1.0f64),
        prop::array::uniform3(-1.0..1.0f64),
        -3.2..3.2f64,
    )
        .prop_filter_map("degenerate normal", |(p, n, spin)| contact_from(p, n, spin))
}

/// A random contact whose normal points roughly at the centre (so that many grasps are
/// feasible).
fn inward_contact_strategy() -> impl Strategy<Value = Contact> {
    (
        prop::array::uniform3(-1.0..1.0f64),
        prop::array::uniform3(-0.6..0.6f64),
        -3.2..3.2f64,
    )
        .prop_filter_map("degenerate", |(p, tilt, spin)| {
            let r = norm(&p);
            if r < 0.3 {
                return None;
            }
            contact_from(
                p,
                [
                    -p[0] / r + tilt[0],
                    -p[1] / r + tilt[1],
                    -p[2] / r + tilt[2],
                ],
                spin,
            )
        })
}

fn compare_methods(
    contacts: &[Contact],
    mu: f64,
    faces: usize,
    wrench: [f64; 6],
) -> Result<(), TestCaseError> {
    let g = GraspMap::from_contacts(contacts).unwrap();
    let problem = ReducedProblem::new(&g, mu, faces, wrench).unwrap();
    prop_assume!(problem.rank() == 6);
    let margin = problem.feasibility_margin().unwrap();
    let b_inf = problem.b().iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    // Stay away from the feasibility boundary, where the answer is ill-posed and Algorithm 1
    // (whose dual blows up there) would need unbounded iterations.
    prop_assume!(margin.abs() > 1e-3 * b_inf);
    let exact = Allocator::new(Method::ActiveSet)
        .solve_reduced(&problem)
        .unwrap();
    let gradient = Allocator::new(Method::DualGradient)
        .solve_reduced(&problem)
        .unwrap();
    if std::env::var_os("ALLOC_TRACE").is_some() {
        println!(
            "n={} m={faces} margin={margin:.3e} exact {:?}/{} gradient {:?}/{}",
            contacts.len(),
            exact.status,
            exact.iterations,
            gradient.status,
            gradient.iterations
        );
    }
    if margin > 0.0 {
        prop_assert_eq!(exact.status, Status::Infeasible);
        prop_assert_eq!(gradient.status, Status::Infeasible);
    } else {
        check_answer(&g, &problem, &wrench, &exact);
        check_answer(&g, &problem, &wrench, &gradient);
        prop_assert!(
            (exact.norm_n - gradient.norm_n).abs() <= 1e-8 * exact.norm_n,
            "norms {} vs {}",
            exact.norm_n,
            gradient.norm_n
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 40,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x00a1_10c8),
        ..ProptestConfig::default()
    })]

    #[test]
    fn methods_agree_on_random_grasps(
        contacts in prop::collection::vec(contact_strategy(), 3..=4),
        mu in 0.2..1.0f64,
        faces in prop::sample::select(vec![4usize, 6, 8, 12]),
        wrench in prop::array::uniform6(-2.0..2.0f64),
    ) {
        compare_methods(&contacts, mu, faces, wrench)?;
    }

    #[test]
    fn methods_agree_on_random_inward_grasps(
        contacts in prop::collection::vec(inward_contact_strategy(), 3..=4),
        mu in 0.3..1.0f64,
        faces in prop::sample::select(vec![4usize, 8, 12, 20]),
        wrench in prop::array::uniform6(-2.0..2.0f64),
    ) {
        compare_methods(&contacts, mu, faces, wrench)?;
    }
}

/// A contact at `position` with normal along `n_raw` and its tangents turned by `spin`.
fn contact_from(position: [f64; 3], n_raw: [f64; 3], spin: f64) -> Option<Contact> {
    let length = norm(&n_raw);
    if length < 0.2 {
        return None;
    }
    let n = [n_raw[0] / length, n_raw[1] / length, n_raw[2] / length];
    let helper = if n[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let d = helper[0] * n[0] + helper[1] * n[1] + helper[2] * n[2];
    let u = [
        helper[0] - d * n[0],
        helper[1] - d * n[1],
        helper[2] - d * n[2],
    ];
    let ul = norm(&u);
    let u = [u[0] / ul, u[1] / ul, u[2] / ul];
    let v = [
        n[1] * u[2] - n[2] * u[1],
        n[2] * u[0] - n[0] * u[2],
        n[0] * u[1] - n[1] * u[0],
    ];
    let (s, c) = spin.sin_cos();
    let t1 = [
        c * u[0] + s * v[0],
        c * u[1] + s * v[1],
        c * u[2] + s * v[2],
    ];
    let t2 = [
        -s * u[0] + c * v[0],
        -s * u[1] + c * v[1],
        -s * u[2] + c * v[2],
    ];
    Contact::new(position, n, t1, t2).ok()
}

/// A fixed-seed sweep that makes sure both outcomes are exercised: at least a fifth of the
/// 48 random grasps are feasible and a fifth infeasible, and on every one the two methods agree.
#[test]
fn seeded_sweep_covers_feasible_and_infeasible() {
    let mut state: u64 = 0x00c0_ffee_1234_5678;
    let mut next = move || {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let (mut feasible, mut infeasible, mut skipped) = (0, 0, 0);
    for case in 0..48 {
        let n = 3 + case % 2;
        let contacts: Vec<Contact> = (0..n)
            .filter_map(|_| {
                let p = [next(), next(), next()];
                // Mostly inward normals, tilted at random.
                let raw = [
                    -p[0] + 0.8 * next(),
                    -p[1] + 0.8 * next(),
                    -p[2] + 0.8 * next(),
                ];
                contact_from(p, raw, 3.0 * next())
            })
            .collect();
        let wrench = std::array::from_fn(|_| 2.0 * next());
        let mu = 0.6 + 0.35 * next();
        let faces = [4, 8, 12, 20][case % 4];
        if contacts.len() != n {
            skipped += 1;
            continue;
        }
        let g = GraspMap::from_contacts(&contacts).unwrap();
        let problem = ReducedProblem::new(&g, mu, faces, wrench).unwrap();
        let margin = problem.feasibility_margin().unwrap();
        let b_inf = problem.b().iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        if problem.rank() != 6 || margin.abs() <= 1e-3 * b_inf {
            skipped += 1;
            continue;
        }
        if margin > 0.0 {
            infeasible += 1;
        } else {
            feasible += 1;
        }
        compare_methods(&contacts, mu, faces, wrench).unwrap();
    }
    println!("seeded sweep: {feasible} feasible, {infeasible} infeasible, {skipped} skipped");
    assert!(
        feasible >= 10 && infeasible >= 10,
        "{feasible} feasible, {infeasible} infeasible"
    );
}

/// `N N'` (`3n × 3n`, row-major): the orthogonal projector on the null space, the same for
/// every orthonormal basis of it.
fn null_projector(problem: &ReducedProblem) -> Vec<f64> {
    let dim = 3 * problem.contact_count();
    let mut projector = vec![0.0; dim * dim];
    for k in 0..problem.null_dim() {
        let column = problem.null_basis_column(k).unwrap();
        for (i, ci) in column.iter().enumerate() {
            for (j, cj) in column.iter().enumerate() {
                projector[i * dim + j] += ci * cj;
            }
        }
    }
    projector
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}

/// The QR path (the default for full-rank grasps) against the SVD path on one problem: the
/// same rank, `f^p`, null space (`N N'`), statuses and forces; both answers pass every check.
fn compare_decompositions(
    contacts: &[Contact],
    mu: f64,
    faces: usize,
    wrench: [f64; 6],
) -> Result<(), TestCaseError> {
    let g = GraspMap::from_contacts(contacts).unwrap();
    let svd =
        ReducedProblem::with_decomposition(&g, mu, faces, wrench, grasp::decompose_svd).unwrap();
    prop_assume!(svd.rank() == 6);
    let qr = grasp::decompose_qr(&g, &wrench);
    prop_assert!(qr.is_some(), "a full-rank random grasp left the QR path");
    let qr = ReducedProblem::with_decomposition(&g, mu, faces, wrench, |g, w| {
        grasp::decompose_qr(g, w).ok_or(AllocError::Numerical("no QR".into()))
    })
    .unwrap();
    // The default constructor takes the QR path.
    let default = ReducedProblem::new(&g, mu, faces, wrench).unwrap();
    prop_assert_eq!(default.particular_force(), qr.particular_force());
    prop_assert_eq!(default.b(), qr.b());

    prop_assert_eq!(qr.rank(), 6);
    prop_assert_eq!(qr.null_dim(), svd.null_dim());
    let fp_scale = norm(svd.particular_force()).max(1e-300);
    let fp_diff = max_abs_diff(qr.particular_force(), svd.particular_force());
    prop_assert!(fp_diff <= 1e-12 * fp_scale, "f^p differs by {fp_diff:e}");
    let n_diff = max_abs_diff(&null_projector(&qr), &null_projector(&svd));
    prop_assert!(n_diff <= 1e-12, "N N' differs by {n_diff:e}");
    prop_assert!(qr.wrench_in_range() && svd.wrench_in_range());

    let by_qr = Allocator::new(Method::ActiveSet)
        .solve_reduced(&qr)
        .unwrap();
    let by_svd = Allocator::new(Method::ActiveSet)
        .solve_reduced(&svd)
        .unwrap();
    prop_assert_eq!(by_qr.status, by_svd.status);
    prop_assert_eq!(by_qr.grasp_map_rank, by_svd.grasp_map_rank);
    if by_svd.status == Status::Optimal {
        check_answer(&g, &qr, &wrench, &by_qr);
        check_answer(&g, &svd, &wrench, &by_svd);
        let f_qr: Vec<f64> = by_qr.forces_n.iter().flatten().copied().collect();
        let f_svd: Vec<f64> = by_svd.forces_n.iter().flatten().copied().collect();
        let f_diff = max_abs_diff(&f_qr, &f_svd);
        prop_assert!(
            f_diff <= 1e-10 * by_svd.norm_n.max(1e-300),
            "forces differ by {f_diff:e} (|f| = {})",
            by_svd.norm_n
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 64,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x0d0c_0a1b),
        ..ProptestConfig::default()
    })]

    #[test]
    fn qr_and_svd_paths_agree_on_random_grasps(
        contacts in prop::collection::vec(contact_strategy(), 3..=6),
        mu in 0.2..1.0f64,
        faces in prop::sample::select(vec![4usize, 8, 12, 20]),
        wrench in prop::array::uniform6(-2.0..2.0f64),
    ) {
        compare_decompositions(&contacts, mu, faces, wrench)?;
    }

    #[test]
    fn qr_and_svd_paths_agree_on_random_inward_grasps(
        contacts in prop::collection::vec(inward_contact_strategy(), 3..=MAX_CONTACTS),
        mu in 0.3..1.0f64,
        faces in prop::sample::select(vec![4usize, 8, 12, 20]),
        wrench in prop::array::uniform6(-2.0..2.0f64),
    ) {
        compare_decompositions(&contacts, mu, faces, wrench)?;
    }
}

/// The bench's planar grasps (3 contacts on an ellipse) and the thesis's grasp take the QR path
/// and give the SVD path's forces.
#[test]
fn qr_path_matches_svd_path_on_planar_and_thesis_grasps() {
    let mut state: u64 = 0x5eed_0000;
    let mut next = move || {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    };
    for case in 0..60 {
        let contacts: Vec<Contact> = (0..3)
            .map(|k| {
                let t = 2.0 * std::f64::consts::PI * (k as f64 + 0.1 + 0.8 * next()) / 3.0;
                let (s, c) = t.sin_cos();
                Contact::planar([1.5 * c, s], [-c, -1.5 * s]).unwrap()
            })
            .collect();
        let wrench = std::array::from_fn(|_| 2.0 * next() - 1.0);
        let faces = [4, 12, 20][case % 3];
        let g = GraspMap::from_contacts(&contacts).unwrap();
        assert!(grasp::decompose_qr(&g, &wrench).is_some());
        compare_decompositions(&contacts, 0.5, faces, wrench).unwrap();
    }
    for wrench in [
        [0.0, 0.0, -1.0, 0.0, 0.0, 0.0],
        [1.0, -2.0, 5.0, -4.0, 1.0, 2.0],
    ] {
        for faces in [4, 8, 12, 20] {
            compare_decompositions(&thesis_contacts(), 0.3, faces, wrench).unwrap();
        }
    }
}

/// Rank-deficient (or nearly so) grasp maps never take the QR path: `decompose` returns exactly
/// what the SVD returns, so ranks, statuses and errors of degenerate grasps are as before.
#[test]
fn rank_deficient_grasps_take_the_svd_path() {
    let weight = [0.0, 0.0, -1.0, 0.3, 0.0, 0.0];
    let in_plane = [0.0, -1.0, 0.0, 0.0, 0.0, 0.0];
    let two_fingers = GraspMap::from_contacts(&[
        Contact::planar([-1.0, 0.0], [1.0, 0.0]).unwrap(),
        Contact::planar([1.0, 0.0], [-1.0, 0.0]).unwrap(),
    ])
    .unwrap();
    // Three fingers on a line: no torque about it.
    let collinear = GraspMap::from_contacts(&[
        Contact::planar([-1.0, 0.0], [0.0, 1.0]).unwrap(),
        Contact::planar([0.0, 0.0], [0.0, -1.0]).unwrap(),
        Contact::planar([1.0, 0.0], [0.0, 1.0]).unwrap(),
    ])
    .unwrap();
    let one_finger =
        GraspMap::from_contacts(&[Contact::planar([1.0, 0.0], [-1.0, 0.0]).unwrap()]).unwrap();
    let scaled_row = |factor: f64| {
        let mut rows = thesis_grasp_map_rows();
        for v in &mut rows[3] {
            *v *= factor;
        }
        GraspMap::from_rows(&rows).unwrap()
    };
    let diagonal = |d: f64| {
        let rows: Vec<Vec<f64>> = (0..6)
            .map(|r| {
                let mut row = vec![0.0; 9];
                row[r] = if r == 5 { d } else { 1.0 };
                row
            })
            .collect();
        GraspMap::from_rows(&rows).unwrap()
    };
    let cases = [
        ("two fingers", two_fingers, Some(5)),
        ("collinear", collinear, Some(5)),
        ("one finger", one_finger, Some(3)),
        (
            "zero map",
            GraspMap::from_rows(&vec![vec![0.0; 9]; 6]).unwrap(),
            Some(0),
        ),
        ("zero row", scaled_row(0.0), Some(5)),
        // sigma_min / sigma_max about 1e-11: below the tolerance 1e-9.
        ("row at 1e-11", scaled_row(1e-11), Some(5)),
        // G = [D 0], D = diag(1, 1, 1, 1, 1, d): singular values 1 and d exactly.
        ("sigma ratio 5e-10", diagonal(5e-10), Some(5)),
        // Above the tolerance but within the certificate's margin: the SVD decides (rank 6).
        ("sigma ratio 2e-9", diagonal(2e-9), Some(6)),
    ];
    for (name, g, rank) in cases {
        for w in [weight, in_plane] {
            assert!(grasp::decompose_qr(&g, &w).is_none(), "{name}");
            let svd = grasp::decompose_svd(&g, &w).unwrap();
            if let Some(rank) = rank {
                assert_eq!(svd.rank, rank, "{name}");
            }
            assert_eq!(grasp::decompose(&g, &w).unwrap(), svd, "{name}");
            for method in [Method::ActiveSet, Method::DualGradient] {
                let by_default = Allocator::new(method).solve_grasp_map(&g, 0.5, 8, w);
                let problem =
                    ReducedProblem::with_decomposition(&g, 0.5, 8, w, grasp::decompose_svd);
                let by_svd = problem.and_then(|p| Allocator::new(method).solve_reduced(&p));
                assert_eq!(by_default, by_svd, "{name} {method:?}");
            }
        }
    }
    // The SVD's verdicts on the two fingers, as in `two_contacts_are_rank_deficient`.
    let g = GraspMap::from_contacts(&[
        Contact::planar([-1.0, 0.0], [1.0, 0.0]).unwrap(),
        Contact::planar([1.0, 0.0], [-1.0, 0.0]).unwrap(),
    ])
    .unwrap();
    let s = Allocator::new(Method::ActiveSet)
        .solve_grasp_map(&g, 0.5, 8, weight)
        .unwrap();
    assert_eq!((s.status, s.grasp_map_rank), (Status::RankDeficient, 5));
    // Well clear of the tolerance the QR path is taken again and agrees with the SVD.
    let w = [1.0, -2.0, 5.0, -4.0, 1.0, 2.0];
    for g in [scaled_row(1e-6), diagonal(1e-6)] {
        let qr = grasp::decompose_qr(&g, &w).unwrap();
        let svd = grasp::decompose_svd(&g, &w).unwrap();
        assert_eq!((qr.rank, svd.rank), (6, 6));
        let scale = norm(&svd.particular);
        assert!(max_abs_diff(&qr.particular, &svd.particular) <= 1e-9 * scale);
    }
}

/// The rotation of sec. 2.4 (`turns` times round, 100 samples a turn): `w_ext` at sample `k`.
fn rotation_wrench(k: usize) -> [f64; 6] {
    let theta = 2.0 * std::f64::consts::PI * (k % 100) as f64 / 100.0;
    [theta.sin(), -theta.cos(), 0.0, 0.0, 0.0, 0.0]
}

fn same_problem(a: &ReducedProblem, b: &ReducedProblem) {
    assert_eq!(a.rank(), b.rank());
    assert_eq!(a.wrench_in_range(), b.wrench_in_range());
    assert_eq!(a.particular_force(), b.particular_force());
    assert_eq!(a.b(), b.b());
    for r in 0..a.constraint_count() {
        assert_eq!(a.a_row(r), b.a_row(r));
    }
    for k in 0..a.null_dim() {
        assert_eq!(a.null_basis_column(k), b.null_basis_column(k));
    }
}

#[test]
fn prepared_grasp_gives_the_problem_built_from_scratch() {
    let two = [
        Contact::planar([-1.0, 0.0], [1.0, 0.0]).unwrap(),
        Contact::planar([1.0, 0.0], [-1.0, 0.0]).unwrap(),
    ];
    let grasps = [
        ("thesis eq. 2.54", thesis_contacts()),
        ("two contacts, rank 5 (SVD)", two.to_vec()),
    ];
    for (name, contacts) in grasps {
        let g = GraspMap::from_contacts(&contacts).unwrap();
        for faces in [4, 12] {
            let mut prepared = PreparedGrasp::from_contacts(&contacts, 0.3, faces).unwrap();
            assert!(prepared.is_for(&contacts, 0.3, faces, 0.0), "{name}");
            assert!(!prepared.is_for(&contacts, 0.31, faces, 0.0), "{name}");
            assert!(!prepared.is_for(&contacts, 0.3, faces + 1, 0.0), "{name}");
            assert!(!prepared.is_for(&contacts[1..], 0.3, faces, 0.0), "{name}");
            for k in [0, 7, 31, 50, 99] {
                let mut w = rotation_wrench(k);
                w[2] = 0.1 * k as f64 - 2.0; // out of the plane: outside a rank-5 G's range
                let cold = ReducedProblem::new(&g, 0.3, faces, w).unwrap();
                same_problem(prepared.problem(w).unwrap(), &cold);
            }
            assert_eq!(
                prepared.problem([f64::NAN; 6]).err(),
                Some(AllocError::InvalidWrench)
            );
        }
    }
}

/// A least normal force: every normal force at or above it, the wrench still balanced, the
/// optimum unchanged where it already was above it, and the prepared grasp's problem that
/// built from scratch.
#[test]
fn a_least_normal_force_is_met_and_the_forces_still_balance_the_wrench() {
    let contacts = thesis_contacts();
    let g = GraspMap::from_contacts(&contacts).unwrap();
    let faces = 12;
    for k in [0, 13, 40, 77] {
        let w = rotation_wrench(k);
        let free = Allocator::new(Method::ActiveSet)
            .solve(&contacts, 0.3, faces, w)
            .unwrap();
        assert_eq!(free.status, Status::Optimal);
        let least = free
            .forces_n
            .iter()
            .map(|f| f[0])
            .fold(f64::INFINITY, f64::min);
        let most = free.forces_n.iter().map(|f| f[0]).fold(0.0, f64::max);
        for (min_normal_n, binding) in [
            (0.5 * least, false),
            (0.5 * (least + most), true),
            (2.0 * most, true),
        ] {
            let problem = ReducedProblem::new(&g, 0.3, faces, w)
                .unwrap()
                .require_min_normal_force(min_normal_n)
                .unwrap();
            assert_eq!(problem.constraint_count(), 3 * faces + 3);
            for method in [Method::ActiveSet, Method::DualGradient] {
                let got = Allocator::new(method).solve_reduced(&problem).unwrap();
                assert_eq!(got.status, Status::Optimal, "{method:?} k {k}");
                let tol = if method == Method::ActiveSet {
                    1e-9
                } else {
                    1e-4
                };
                for f in &got.forces_n {
                    assert!(
                        f[0] >= min_normal_n - tol,
                        "{method:?} k {k}: {f:?} < {min_normal_n}"
                    );
                    assert!(
                        f[1].hypot(f[2]) <= 0.3 * f[0] + tol,
                        "{method:?}: outside the cone"
                    );
                }
                let balance = g.wrench_of(&got.forces_n).unwrap();
                for (b, w) in balance.iter().zip(w) {
                    assert!(
                        (b + w).abs() <= tol,
                        "{method:?} k {k}: G f = {balance:?}, w {w:?}"
                    );
                }
                if binding {
                    assert!(got.norm_n > free.norm_n + 1e-6, "{method:?} k {k}");
                } else {
                    assert!((got.norm_n - free.norm_n).abs() <= tol, "{method:?} k {k}");
                }
            }
            let mut prepared = PreparedGrasp::from_contacts(&contacts, 0.3, faces)
                .unwrap()
                .with_min_normal_force(min_normal_n)
                .unwrap();
            assert!(prepared.is_for(&contacts, 0.3, faces, min_normal_n));
            assert!(!prepared.is_for(&contacts, 0.3, faces, 0.0));
            same_problem(prepared.problem(w).unwrap(), &problem);
        }
    }
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let err = ReducedProblem::new(&g, 0.3, faces, rotation_wrench(0))
            .unwrap()
            .require_min_normal_force(bad)
            .unwrap_err();
        assert!(matches!(err, AllocError::InvalidMinNormalForce(_)), "{bad}");
    }
}

/// The warm path across Table 2.3's rotation (three turns): every answer the cold solve's to
/// 1e-9, and bit for bit that of a warm-started allocator building each problem anew.
#[test]
fn warm_path_gives_the_cold_optimum_across_the_rotation() {
    let g = GraspMap::from_rows(&thesis_grasp_map_rows()).unwrap();
    for faces in [4, 12, 20] {
        let mut prepared = PreparedGrasp::new(&g, 0.3, faces).unwrap();
        let mut warm = Allocator::new(Method::ActiveSet);
        let mut rebuilt = Allocator::new(Method::ActiveSet);
        let mut warm_iterations = 0;
        for k in 0..300 {
            let w = rotation_wrench(k);
            let fast = warm.solve_prepared(&mut prepared, w).unwrap();
            let cold = Allocator::new(Method::ActiveSet)
                .solve_grasp_map(&g, 0.3, faces, w)
                .unwrap();
            assert_eq!(fast.status, Status::Optimal);
            assert_eq!(cold.status, Status::Optimal);
            assert!(
                (fast.norm_n - cold.norm_n).abs() <= 1e-9 * cold.norm_n,
                "m {faces} sample {k}: {} vs {}",
                fast.norm_n,
                cold.norm_n
            );
            for (a, b) in fast
                .forces_n
                .iter()
                .flatten()
                .zip(cold.forces_n.iter().flatten())
            {
                assert!((a - b).abs() <= 1e-9 * cold.norm_n, "m {faces} sample {k}");
            }
            let problem = ReducedProblem::new(&g, 0.3, faces, w).unwrap();
            check_answer(&g, &problem, &w, &fast);
            assert_eq!(
                fast,
                rebuilt.solve_reduced(&problem).unwrap(),
                "m {faces} sample {k}"
            );
            if k > 0 {
                warm_iterations = warm_iterations.max(fast.iterations);
            }
        }
        // The previous active set is the first guess: a warm solve takes a step or two.
        assert!(
            warm_iterations <= 3,
            "m {faces}: {warm_iterations} iterations"
        );
    }
}

/// An active-set allocator whose warm state claims `constraints` constraints and the active
/// set `active`: the stale or wrong first guesses a caller could leave it with.
fn allocator_with_warm_state(constraints: usize, active: Vec<usize>) -> Allocator {
    let mut allocator = Allocator::new(Method::ActiveSet);
    allocator.warm = Some(Warm {
        constraints,
        lambda: vec![0.0; constraints],
        active,
    });
    allocator
}

/// `s` is `cold`'s answer: the same status and, when optimal, every force component and the
/// norm within 1e-9 `|f|`.
fn assert_same_optimum(s: &Solution, cold: &Solution, what: &str) {
    assert_eq!(s.status, cold.status, "{what}");
    assert_eq!(s.forces_n.len(), cold.forces_n.len(), "{what}");
    let scale = cold.norm_n.max(1e-300);
    assert!((s.norm_n - cold.norm_n).abs() <= 1e-9 * scale, "{what}");
    for (a, b) in s
        .forces_n
        .iter()
        .flatten()
        .zip(cold.forces_n.iter().flatten())
    {
        assert!((a - b).abs() <= 1e-9 * scale, "{what}: {a} vs {b}");
    }
}

/// The active set an allocator keeps after solving `wrench` on `g` with `faces` faces.
fn active_set_of(g: &GraspMap, faces: usize, wrench: [f64; 6]) -> Vec<usize> {
    let mut allocator = Allocator::new(Method::ActiveSet);
    let s = allocator.solve_grasp_map(g, 0.3, faces, wrench).unwrap();
    assert_eq!(s.status, Status::Optimal);
    allocator.warm_active_set().unwrap().to_vec()
}

/// Bad first guesses (every constraint, repeats, indices out of range, another grasp's or
/// another face count's active set) give the cold optimum, accepted without a fallback; a
/// state of the wrong size is not used at all (bit for bit the cold solve).
#[test]
fn stale_warm_starts_give_the_cold_optimum() {
    let g = GraspMap::from_rows(&thesis_grasp_map_rows()).unwrap();
    let faces = 12;
    let nm = 3 * faces;
    let other_grasp = GraspMap::from_contacts(&[
        Contact::planar([-1.0, 0.0], [1.0, 0.0]).unwrap(),
        Contact::planar([1.0, 0.0], [-1.0, 0.0]).unwrap(),
        Contact::planar([0.0, 1.0], [0.0, -1.0]).unwrap(),
    ])
    .unwrap();
    let other = active_set_of(&other_grasp, faces, [0.3, -1.0, 0.0, 0.0, 0.0, 0.2]);
    let from_m20 = active_set_of(&g, 20, rotation_wrench(30));
    assert!(!other.is_empty() && from_m20.iter().any(|&j| j >= nm));
    let general = [1.0, -2.0, 5.0, -4.0, 1.0, 2.0];
    let wrenches = [
        rotation_wrench(0),
        rotation_wrench(13),
        rotation_wrench(37),
        rotation_wrench(50),
        rotation_wrench(81),
        general,
    ];
    for w in wrenches {
        let cold = Allocator::new(Method::ActiveSet)
            .solve_grasp_map(&g, 0.3, faces, w)
            .unwrap();
        assert_eq!(cold.status, Status::Optimal);
        let opposite = active_set_of(&g, faces, [-w[0], -w[1], w[2], w[3], w[4], w[5]]);
        let stale: [(&str, Vec<usize>); 7] = [
            ("every constraint", (0..nm).collect()),
            ("every constraint, reversed", (0..nm).rev().collect()),
            ("repeated indices", vec![3, 3, 3, 17, 17, 3]),
            ("in and out of range", vec![usize::MAX, 5, nm + 4, 20, nm]),
            ("another grasp's active set", other.clone()),
            ("m = 20's active set", from_m20.clone()),
            ("the opposite wrench's active set", opposite),
        ];
        for (what, active) in stale {
            let mut allocator = allocator_with_warm_state(nm, active);
            let s = allocator.solve_grasp_map(&g, 0.3, faces, w).unwrap();
            let problem = ReducedProblem::new(&g, 0.3, faces, w).unwrap();
            check_answer(&g, &problem, &w, &s);
            assert_same_optimum(&s, &cold, what);
            assert_eq!(allocator.warm_fallbacks(), 0, "{what}");
            // The next period starts from this answer's active set (not always the cold one's:
            // the optimum can be degenerate, another set of faces giving the same forces).
            let kept = allocator.warm_active_set().unwrap();
            assert!(kept.iter().all(|&j| j < nm), "{what}");
        }
        // Only out-of-range indices: nothing to start from, the cold solve bit for bit.
        let mut allocator = allocator_with_warm_state(nm, vec![nm, nm + 1, usize::MAX]);
        assert_eq!(allocator.solve_grasp_map(&g, 0.3, faces, w).unwrap(), cold);
        // A state of the wrong size (another face count's) is not used.
        let mut allocator = allocator_with_warm_state(5 * nm, from_m20.clone());
        assert_eq!(allocator.solve_grasp_map(&g, 0.3, faces, w).unwrap(), cold);
        assert_eq!(allocator.warm_fallbacks(), 0);
    }
}

/// An infeasible problem after a warm start: the warm verdict is not taken on its own, the
/// cold solve confirms it (counted as a fallback), and the allocator goes on correctly.
#[test]
fn warm_start_on_an_infeasible_problem_falls_back_to_the_cold_verdict() {
    // All three normals along +x: the contacts can only push the object towards +x.
    let contacts: Vec<Contact> = [[0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]
        .iter()
        .map(|&p| Contact::new(p, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]).unwrap())
        .collect();
    let g = GraspMap::from_contacts(&contacts).unwrap();
    let pull = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let push = [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let faces = 8;
    let cold_pull = Allocator::new(Method::ActiveSet)
        .solve_grasp_map(&g, 0.5, faces, pull)
        .unwrap();
    assert_eq!(cold_pull.status, Status::Infeasible);
    let cold_push = Allocator::new(Method::ActiveSet)
        .solve_grasp_map(&g, 0.5, faces, push)
        .unwrap();
    assert_eq!(cold_push.status, Status::Optimal);
    let mut allocator = allocator_with_warm_state(3 * faces, (0..3 * faces).collect());
    let s = allocator.solve_grasp_map(&g, 0.5, faces, pull).unwrap();
    assert_eq!(s.status, Status::Infeasible);
    assert!(s.forces_n.is_empty() && s.multipliers.is_empty());
    assert_eq!(allocator.warm_fallbacks(), 1);
    // The infeasible period leaves the warm state as it was; the next feasible one is right.
    let s = allocator.solve_grasp_map(&g, 0.5, faces, push).unwrap();
    assert_same_optimum(&s, &cold_push, "after the infeasible period");
    // From the push answer's active set (if it has one: with none the solve is cold).
    let expected = 1 + u64::from(!allocator.warm_active_set().unwrap().is_empty());
    let s = allocator.solve_grasp_map(&g, 0.5, faces, pull).unwrap();
    assert_eq!(s.status, Status::Infeasible);
    assert_eq!(allocator.warm_fallbacks(), expected);
    // A cold allocator's infeasible verdict is not a fallback.
    let mut cold = Allocator::new(Method::ActiveSet);
    cold.solve_grasp_map(&g, 0.5, faces, pull).unwrap();
    assert_eq!(cold.warm_fallbacks(), 0);
}

/// The check a warm answer must pass: it accepts the exact answer and rejects a point off the
/// optimum, wrong multipliers and a non-optimal outcome.
#[test]
fn kkt_check_rejects_what_is_not_the_optimum() {
    let g = GraspMap::from_rows(&thesis_grasp_map_rows()).unwrap();
    for (faces, w) in [
        (12, rotation_wrench(17)),
        (4, [1.0, -2.0, 5.0, -4.0, 1.0, 2.0]),
    ] {
        let problem = ReducedProblem::new(&g, 0.3, faces, w).unwrap();
        let exact = active_set::solve(&problem, &[], 1e-12);
        assert_eq!(exact.status, Status::Optimal);
        assert!(!exact.active.is_empty());
        assert!(active_set::kkt_holds(&problem, &exact));
        let tamper = |change: &dyn Fn(&mut active_set::Outcome)| {
            let mut out = active_set::solve(&problem, &[], 1e-12);
            change(&mut out);
            active_set::kkt_holds(&problem, &out)
        };
        let first = exact.active[0];
        let inactive = (0..problem.constraint_count())
            .find(|j| !exact.active.contains(j))
            .unwrap();
        assert!(!tamper(&|o| o.h[0] += 1e-6));
        assert!(!tamper(&|o| o.h.iter_mut().for_each(|v| *v *= 1.001)));
        assert!(!tamper(&|o| o.h.iter_mut().for_each(|v| *v = 0.0)));
        assert!(!tamper(&|o| o.lambda[first] *= 1.01));
        assert!(!tamper(&|o| o.lambda[first] = -o.lambda[first]));
        assert!(!tamper(&|o| o.lambda[inactive] = 0.5));
        assert!(!tamper(&|o| o.lambda[first] = f64::NAN));
        assert!(!tamper(&|o| o.h[0] = f64::NAN));
        assert!(!tamper(&|o| o.status = Status::IterationLimit));
        assert!(!tamper(&|o| {
            o.lambda.pop();
        }));
        assert!(!tamper(&|o| o.h.push(0.0)));
    }
}

/// Slowly changing random problems (planar grasps on an ellipse, a weight of random size
/// turning in the plane, three turns of 100 samples, m = 12): every warm-started answer is the
/// cold one (status, forces to 1e-9), the check never rejects it, and a warm solve takes about
/// one step (the thesis's rotation: 0.1 on average).
#[test]
fn slowly_turning_random_problems_match_the_cold_solve_in_few_steps() {
    let mut state: u64 = 0x0000_face_0ff1_ce42;
    let mut next = move || {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    };
    let faces = 12;
    let (mut warm_solves, mut warm_steps, mut optimal, mut infeasible) = (0, 0, 0, 0);
    for _ in 0..12 {
        let contacts: Vec<Contact> = (0..3)
            .map(|k| {
                let t = 2.0 * std::f64::consts::PI * (k as f64 + 0.1 + 0.8 * next()) / 3.0;
                let (s, c) = t.sin_cos();
                Contact::planar([1.5 * c, s], [-c, -1.5 * s]).unwrap()
            })
            .collect();
        let mu = 0.3 + 0.5 * next();
        let weight = 0.5 + 2.0 * next();
        let torque = 0.2 * (next() - 0.5);
        let mut prepared = PreparedGrasp::from_contacts(&contacts, mu, faces).unwrap();
        let mut allocator = Allocator::new(Method::ActiveSet);
        let mut expected_fallbacks = 0;
        for k in 0..300 {
            let theta = 2.0 * std::f64::consts::PI * k as f64 / 100.0;
            let w = [
                weight * theta.sin(),
                -weight * theta.cos(),
                0.0,
                0.0,
                0.0,
                torque,
            ];
            let had_warm_state = allocator.warm_active_set().is_some_and(|a| !a.is_empty());
            let s = allocator.solve_prepared(&mut prepared, w).unwrap();
            let cold = Allocator::new(Method::ActiveSet)
                .solve(&contacts, mu, faces, w)
                .unwrap();
            assert_same_optimum(&s, &cold, &format!("sample {k}"));
            if had_warm_state && cold.status != Status::Optimal {
                expected_fallbacks += 1;
            }
            match cold.status {
                Status::Optimal => optimal += 1,
                _ => infeasible += 1,
            }
            if k > 0 && s.status == Status::Optimal {
                warm_solves += 1;
                warm_steps += s.iterations;
            }
        }
        // Only the infeasible periods after a warm state (confirmed cold) fall back: the check
        // rejects no optimal warm answer.
        assert_eq!(allocator.warm_fallbacks(), expected_fallbacks);
    }
    let mean = warm_steps as f64 / warm_solves.max(1) as f64;
    println!("turning random grasps: {optimal} optimal, {infeasible} infeasible periods, {mean:.2} steps per warm solve");
    assert!(optimal >= 2000, "{optimal} optimal periods");
    assert!(mean <= 1.5, "{mean} steps per warm solve");
}

fn warm_against_cold(
    first: &[Contact],
    w_first: [f64; 6],
    second: &[Contact],
    w_second: [f64; 6],
    mu: f64,
    faces: usize,
) -> Result<(), TestCaseError> {
    let g = GraspMap::from_contacts(second).unwrap();
    let problem = ReducedProblem::new(&g, mu, faces, w_second).unwrap();
    prop_assume!(problem.rank() == 6);
    let margin = problem.feasibility_margin().unwrap();
    let b_inf = problem.b().iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    // Away from the feasibility boundary, where the verdict itself is ill-posed.
    prop_assume!(margin.abs() > 1e-6 * b_inf);
    let mut allocator = Allocator::new(Method::ActiveSet);
    allocator.solve(first, mu, faces, w_first).unwrap();
    let s = allocator.solve_reduced(&problem).unwrap();
    let cold_outcome = active_set::solve(&problem, &[], 1e-12);
    let cold = Allocator::new(Method::ActiveSet)
        .solve_reduced(&problem)
        .unwrap();
    prop_assert_eq!(s.status, cold.status);
    if cold.status == Status::Optimal {
        // The check does not reject the exact answer.
        prop_assert!(active_set::kkt_holds(&problem, &cold_outcome));
        check_answer(&g, &problem, &w_second, &s);
        assert_same_optimum(&s, &cold, "after an unrelated problem");
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 60,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x0057_a1e5),
        ..ProptestConfig::default()
    })]

    /// The warm state of an unrelated problem (another grasp, wrench, and, for a different
    /// contact count, size) gives the cold answer.
    #[test]
    fn warm_start_from_an_unrelated_problem_gives_the_cold_answer(
        first in prop::collection::vec(inward_contact_strategy(), 3..=4),
        second in prop::collection::vec(inward_contact_strategy(), 3..=4),
        mu in 0.3..1.0f64,
        faces in prop::sample::select(vec![4usize, 8, 12, 20]),
        w_first in prop::array::uniform6(-2.0..2.0f64),
        w_second in prop::array::uniform6(-2.0..2.0f64),
    ) {
        warm_against_cold(&first, w_first, &second, w_second, mu, faces)?;
    }
}
