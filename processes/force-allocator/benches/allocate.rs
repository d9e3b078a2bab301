//! Solve time of the force allocator for 3 contacts, m = 4, 12, 20, over a fixed set of random
//! planar grasps, side by side with the Clarabel interior-point solver on the same problems
//! (`min |f|²  s.t.  G f = -w_ext,  A^c f <= 0`), optimum compared.
//!
//! Then the control loop's case, the rotation of thesis sec. 2.4 (the grasp of eq. 2.54, the
//! unit weight turning in the object frame, 100 samples a turn, m = 4, 12, 20): the cold
//! solve, the cold solve on the prepared grasp, the warm start with the problem rebuilt each
//! period, the warm path (`PreparedGrasp`, the previous active set first) and Clarabel, in the
//! same run.
//!
//! Run: `cargo bench -p force-allocator --bench allocate` (`-- rotation` for the rotation
//! alone).

#![allow(clippy::unwrap_used)]

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};
use force_allocator::{
    friction_cone_rows, Allocator, Contact, GraspMap, Method, PreparedGrasp, ReducedProblem, Status,
};

const GRASPS: usize = 200;
const REPEATS: usize = 5;
const MU: f64 = 0.5;

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        // xorshift64*
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// Three contacts on the ellipse x = 1.5 cos t, y = sin t with inward normals, one in each third
/// of the boundary, and a random wrench; only grasps that can hold it are kept.
fn grasps(faces: usize) -> Vec<(Vec<Contact>, [f64; 6])> {
    let mut rng = Rng(0x5eed_0000 + faces as u64);
    let mut out = Vec::new();
    while out.len() < GRASPS {
        let contacts: Vec<Contact> = (0..3)
            .map(|k| {
                let t = 2.0 * std::f64::consts::PI * (k as f64 + rng.uniform(0.1, 0.9)) / 3.0;
                let (s, c) = t.sin_cos();
                Contact::planar([1.5 * c, s], [-c, -1.5 * s]).unwrap()
            })
            .collect();
        let wrench = std::array::from_fn(|_| rng.uniform(-1.0, 1.0));
        let s = Allocator::new(Method::ActiveSet)
            .solve(&contacts, MU, faces, wrench)
            .unwrap();
        if s.status == Status::Optimal {
            out.push((contacts, wrench));
        }
    }
    out
}

fn stats(samples: &mut [f64]) -> (f64, f64) {
    samples.sort_by(f64::total_cmp);
    let at = |q: f64| samples[((samples.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.99))
}

/// Clarabel's problem in the contact forces: P = 2I, A = [G; A^c], cones zero(6), R+^(nm).
fn clarabel_problem(
    contacts: &[Contact],
    faces: usize,
    wrench: &[f64; 6],
) -> (CscMatrix<f64>, CscMatrix<f64>, Vec<f64>, usize) {
    let g = GraspMap::from_contacts(contacts).unwrap();
    clarabel_problem_of(&g, MU, faces, wrench)
}

fn clarabel_problem_of(
    g: &GraspMap,
    mu: f64,
    faces: usize,
    wrench: &[f64; 6],
) -> (CscMatrix<f64>, CscMatrix<f64>, Vec<f64>, usize) {
    let rows = friction_cone_rows(mu, faces).unwrap();
    let contact_count = g.contact_count();
    let n = 3 * contact_count;
    let m_rows = 6 + contact_count * faces;
    let mut dense = vec![vec![0.0; n]; m_rows];
    for (r, row) in dense.iter_mut().enumerate().take(6) {
        for (c, value) in row.iter_mut().enumerate() {
            *value = g.get(r, c).unwrap();
        }
    }
    for i in 0..contact_count {
        for (j, face) in rows.iter().enumerate() {
            for c in 0..3 {
                dense[6 + i * faces + j][3 * i + c] = face[c];
            }
        }
    }
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for c in 0..n {
        for (r, row) in dense.iter().enumerate() {
            if row[c] != 0.0 {
                rowval.push(r);
                nzval.push(row[c]);
            }
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(m_rows, n, colptr, rowval, nzval);
    let p = CscMatrix::new(n, n, (0..=n).collect(), (0..n).collect(), vec![2.0; n]);
    let mut b = vec![0.0; m_rows];
    for (bi, wi) in b.iter_mut().zip(wrench) {
        *bi = -wi;
    }
    (p, a, b, m_rows - 6)
}

/// Clarabel (default settings) on one problem: the time of setup + solve, us, and `f`.
fn clarabel_solve(problem: &(CscMatrix<f64>, CscMatrix<f64>, Vec<f64>, usize)) -> (f64, Vec<f64>) {
    let (p, a, b, cone_rows) = problem;
    let q = vec![0.0; p.n];
    let mut builder = DefaultSettingsBuilder::default();
    builder.verbose(false);
    let settings = builder.build().unwrap();
    let cones = [ZeroConeT(6), NonnegativeConeT(*cone_rows)];
    let start = Instant::now();
    let mut solver = DefaultSolver::new(p, &q, a, b, &cones, settings).unwrap();
    solver.solve();
    let elapsed = start.elapsed().as_secs_f64() * 1e6;
    assert!(matches!(
        solver.solution.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ));
    (elapsed, solver.solution.x.clone())
}

/// The grasp map of eq. 2.54 (0.86, 1.73, 2.59 are sqrt(3)/2, sqrt(3), 1.5 sqrt(3)).
fn thesis_grasp_map() -> GraspMap {
    let r3 = 3.0f64.sqrt();
    let h = r3 / 2.0;
    let t = 1.5 * r3;
    GraspMap::from_rows(&[
        vec![-h, 0.5, 0.0, 1.0, 0.0, 0.0, -h, 0.5, 0.0],
        vec![-0.5, -h, 0.0, 0.0, 1.0, 0.0, 0.5, h, 0.0],
        vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0],
        vec![0.0, 0.0, t, 0.0, 0.0, 0.0, 0.0, 0.0, -t],
        vec![0.0, 0.0, -0.5, 0.0, 0.0, 1.0, 0.0, 0.0, -0.5],
        vec![2.0, -r3, 0.0, 0.0, -1.0, 0.0, -2.0, r3, 0.0],
    ])
    .unwrap()
}

/// One row of the rotation table: per-period times (us), the largest difference of a force
/// component from the cold solve's relative to `|f_cold|`, the solver steps (when known) and
/// the warm answers not accepted (solved again cold).
struct RotationRow {
    label: &'static str,
    times_us: Vec<f64>,
    worst: Option<f64>,
    steps: Option<usize>,
    fallbacks: Option<u64>,
}

/// `max_i |f_i - g_i| / |g|`.
fn force_difference(f: &[f64], cold: &[f64]) -> f64 {
    let scale = cold.iter().map(|v| v * v).sum::<f64>().sqrt();
    f.iter()
        .zip(cold)
        .fold(0.0f64, |acc, (a, b)| acc.max((a - b).abs()))
        / scale
}

/// The rotation of sec. 2.4, `TURNS` turns of 100 samples: per method the median and p99 of
/// one period's solve, the mean solver steps, the warm answers not accepted and the largest
/// difference of a force component from the cold solve's (relative to `|f|`). The rows of
/// one `m` are measured back to back in the same run.
fn rotation() {
    const TURNS: usize = 20;
    const ROTATION_MU: f64 = 0.3;
    println!();
    println!("Rotation of thesis sec. 2.4 (grasp of eq. 2.54, mu = {ROTATION_MU}), {TURNS} turns x 100 samples; times per period");
    println!();
    println!("| m | method | median (us) | p99 (us) | median vs cold | mean steps | warm answers re-solved cold | max force diff vs cold (rel. to |f|) |");
    println!("|---|---|---|---|---|---|---|---|");
    let g = thesis_grasp_map();
    let wrench = |k: usize| {
        let theta = 2.0 * std::f64::consts::PI * (k % 100) as f64 / 100.0;
        [theta.sin(), -theta.cos(), 0.0, 0.0, 0.0, 0.0]
    };
    let flat = |s: &force_allocator::Solution| -> Vec<f64> {
        s.forces_n.iter().flatten().copied().collect()
    };
    let samples = 100 * TURNS;
    for faces in [4, 12, 20] {
        let mut cold_forces = Vec::with_capacity(samples);
        let mut rows: Vec<RotationRow> = Vec::new();
        let (mut times, mut steps) = (Vec::with_capacity(samples), 0);
        for k in 0..samples {
            let start = Instant::now();
            let s = Allocator::new(Method::ActiveSet)
                .solve_grasp_map(&g, ROTATION_MU, faces, wrench(k))
                .unwrap();
            times.push(start.elapsed().as_secs_f64() * 1e6);
            assert_eq!(s.status, Status::Optimal);
            steps += s.iterations;
            cold_forces.push(flat(&s));
        }
        rows.push(RotationRow {
            label: "cold solve (grasp map to forces)",
            times_us: times,
            worst: Some(0.0),
            steps: Some(steps),
            fallbacks: None,
        });

        // The cold active set on the prepared grasp: the warm path without its first guess.
        let mut allocator = Allocator::new(Method::ActiveSet);
        let mut prepared = PreparedGrasp::new(&g, ROTATION_MU, faces).unwrap();
        let (mut times, mut worst, mut steps) = (Vec::with_capacity(samples), 0.0f64, 0);
        for (k, cold) in cold_forces.iter().enumerate() {
            let start = Instant::now();
            allocator.reset();
            let s = allocator.solve_prepared(&mut prepared, wrench(k)).unwrap();
            times.push(start.elapsed().as_secs_f64() * 1e6);
            steps += s.iterations;
            worst = worst.max(force_difference(&flat(&s), cold));
        }
        rows.push(RotationRow {
            label: "cold solve on the prepared grasp (reset each period)",
            times_us: times,
            worst: Some(worst),
            steps: Some(steps),
            fallbacks: Some(allocator.warm_fallbacks()),
        });

        let mut allocator = Allocator::new(Method::ActiveSet);
        let (mut times, mut worst, mut steps) = (Vec::with_capacity(samples), 0.0f64, 0);
        for (k, cold) in cold_forces.iter().enumerate() {
            let start = Instant::now();
            let s = allocator
                .solve_grasp_map(&g, ROTATION_MU, faces, wrench(k))
                .unwrap();
            times.push(start.elapsed().as_secs_f64() * 1e6);
            steps += s.iterations;
            worst = worst.max(force_difference(&flat(&s), cold));
        }
        rows.push(RotationRow {
            label: "warm start, problem rebuilt each period",
            times_us: times,
            worst: Some(worst),
            steps: Some(steps),
            fallbacks: Some(allocator.warm_fallbacks()),
        });

        let mut allocator = Allocator::new(Method::ActiveSet);
        let mut prepared = PreparedGrasp::new(&g, ROTATION_MU, faces).unwrap();
        let (mut times, mut worst, mut steps) = (Vec::with_capacity(samples), 0.0f64, 0);
        for (k, cold) in cold_forces.iter().enumerate() {
            let start = Instant::now();
            let s = allocator.solve_prepared(&mut prepared, wrench(k)).unwrap();
            times.push(start.elapsed().as_secs_f64() * 1e6);
            steps += s.iterations;
            worst = worst.max(force_difference(&flat(&s), cold));
        }
        rows.push(RotationRow {
            label: "warm path (PreparedGrasp + previous active set)",
            times_us: times,
            worst: Some(worst),
            steps: Some(steps),
            fallbacks: Some(allocator.warm_fallbacks()),
        });

        // What of the warm path is not the solve: f^p and b for the period's wrench.
        let mut prepared = PreparedGrasp::new(&g, ROTATION_MU, faces).unwrap();
        let mut times = Vec::with_capacity(samples);
        let mut checksum = 0.0;
        for k in 0..samples {
            let start = Instant::now();
            let problem = prepared.problem(wrench(k)).unwrap();
            checksum += problem.b()[0];
            times.push(start.elapsed().as_secs_f64() * 1e6);
        }
        assert!(checksum.is_finite());
        rows.push(RotationRow {
            label: "of the warm path: f^p and b alone (PreparedGrasp::problem, no solve)",
            times_us: times,
            worst: None,
            steps: None,
            fallbacks: None,
        });

        // Clarabel on every sample of one turn (it has no warm start across problems).
        let (mut times, mut worst) = (Vec::new(), 0.0f64);
        for (k, cold) in cold_forces.iter().enumerate().take(100) {
            let (elapsed, x) =
                clarabel_solve(&clarabel_problem_of(&g, ROTATION_MU, faces, &wrench(k)));
            times.push(elapsed);
            worst = worst.max(force_difference(&x, cold));
        }
        rows.push(RotationRow {
            label: "Clarabel 0.11 (default settings, one turn)",
            times_us: times,
            worst: Some(worst),
            steps: None,
            fallbacks: None,
        });
        let mut cold_median = None;
        for mut row in rows {
            let n = row.times_us.len();
            let (median, p99) = stats(&mut row.times_us);
            let cold = *cold_median.get_or_insert(median);
            let steps = row
                .steps
                .map_or("-".to_string(), |s| format!("{:.2}", s as f64 / n as f64));
            let fallbacks = row.fallbacks.map_or("-".to_string(), |f| f.to_string());
            let worst = row.worst.map_or("-".to_string(), |w| format!("{w:.1e}"));
            println!(
                "| {faces} | {} | {median:.2} | {p99:.2} | {:.2}x | {steps} | {fallbacks} | {worst} |",
                row.label,
                cold / median,
            );
        }
    }
}

fn main() {
    // `cargo bench -p force-allocator --bench allocate -- rotation`: the rotation table alone.
    if std::env::args().any(|a| a == "rotation") {
        rotation();
        return;
    }
    println!("3 contacts, mu = {MU}, {GRASPS} random planar grasps x {REPEATS} repeats; times per problem, cold start");
    println!();
    println!("| m | method | median (us) | p99 (us) | max rel. diff of norm vs default |");
    println!("|---|---|---|---|---|");
    for faces in [4, 12, 20] {
        let set = grasps(faces);
        let mut reference = Vec::new();
        // Default method, end to end (grasp map, QR of G' or SVD, A, b, solve).
        let mut times = Vec::new();
        for _ in 0..REPEATS {
            reference.clear();
            for (contacts, wrench) in &set {
                let start = Instant::now();
                let s = Allocator::new(Method::ActiveSet)
                    .solve(contacts, MU, faces, *wrench)
                    .unwrap();
                times.push(start.elapsed().as_secs_f64() * 1e6);
                reference.push(s.norm_n);
            }
        }
        let (median, p99) = stats(&mut times);
        println!(
            "| {faces} | default (active set), contacts to forces | {median:.2} | {p99:.2} | 0 |"
        );

        // Default method, solve only (reduced problem prebuilt).
        let problems: Vec<ReducedProblem> = set
            .iter()
            .map(|(c, w)| {
                ReducedProblem::new(&GraspMap::from_contacts(c).unwrap(), MU, faces, *w).unwrap()
            })
            .collect();
        let mut times = Vec::new();
        let mut worst: f64 = 0.0;
        for _ in 0..REPEATS {
            for (problem, norm) in problems.iter().zip(&reference) {
                let start = Instant::now();
                let s = Allocator::new(Method::ActiveSet)
                    .solve_reduced(problem)
                    .unwrap();
                times.push(start.elapsed().as_secs_f64() * 1e6);
                worst = worst.max((s.norm_n - norm).abs() / norm);
            }
        }
        let (median, p99) = stats(&mut times);
        println!("| {faces} | default (active set), reduced problem only | {median:.2} | {p99:.2} | {worst:.1e} |");

        // Algorithm 1 (thesis), end to end, cold; cases that hit the iteration cap are counted.
        let mut times = Vec::new();
        let mut worst: f64 = 0.0;
        let (mut iterations, mut converged, mut capped) = (0usize, 0usize, 0usize);
        for ((contacts, wrench), norm) in set.iter().zip(&reference) {
            let start = Instant::now();
            let s = Allocator::new(Method::DualGradient)
                .solve(contacts, MU, faces, *wrench)
                .unwrap();
            let elapsed = start.elapsed().as_secs_f64() * 1e6;
            match s.status {
                Status::Optimal => {
                    times.push(elapsed);
                    converged += 1;
                    iterations += s.iterations;
                    worst = worst.max((s.norm_n - norm).abs() / norm);
                }
                _ => capped += 1,
            }
        }
        let (median, p99) = stats(&mut times);
        println!(
            "| {faces} | Algorithm 1 (dual gradient), contacts to forces: {converged} converged (mean {:.0} iterations), {capped} at the 10^6 cap | {median:.2} | {p99:.2} | {worst:.1e} |",
            iterations as f64 / converged.max(1) as f64
        );

        // Clarabel, default settings and tightened tolerances.
        for (label, tight) in [
            ("Clarabel 0.11 (default settings)", false),
            ("Clarabel 0.11 (tolerances 1e-10)", true),
        ] {
            let data: Vec<_> = set
                .iter()
                .map(|(c, w)| clarabel_problem(c, faces, w))
                .collect();
            let mut times = Vec::new();
            let mut worst: f64 = 0.0;
            for repeat in 0..REPEATS {
                for ((p, a, b, cone_rows), norm) in data.iter().zip(&reference) {
                    let q = vec![0.0; p.n];
                    let mut builder = DefaultSettingsBuilder::default();
                    builder.verbose(false);
                    if tight {
                        builder
                            .tol_gap_abs(1e-10)
                            .tol_gap_rel(1e-10)
                            .tol_feas(1e-10);
                    }
                    let settings = builder.build().unwrap();
                    let cones = [ZeroConeT(6), NonnegativeConeT(*cone_rows)];
                    let start = Instant::now();
                    let mut solver = DefaultSolver::new(p, &q, a, b, &cones, settings).unwrap();
                    solver.solve();
                    times.push(start.elapsed().as_secs_f64() * 1e6);
                    if repeat == 0 {
                        assert!(matches!(
                            solver.solution.status,
                            SolverStatus::Solved | SolverStatus::AlmostSolved
                        ));
                        let x_norm = solver.solution.x.iter().map(|v| v * v).sum::<f64>().sqrt();
                        worst = worst.max((x_norm - norm).abs() / norm);
                    }
                }
            }
            let (median, p99) = stats(&mut times);
            println!("| {faces} | {label} | {median:.2} | {p99:.2} | {worst:.1e} |");
        }
    }
    rotation();
}
