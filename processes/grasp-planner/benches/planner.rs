//! Benchmark: all force-closure grids `I_k` for N = 40 and N = 200 (the ellipse of thesis
//! Example 1), the regrasp search, and grasp synthesis. The peer is the textbook formulation of
//! the same exact test, run on the same triples: the origin strictly inside the convex hull of
//! the six primitive wrenches, by enumerating the hull's facets (20 candidate planes per triple).
//! The grids and the search are also timed by their straightforward implementations (every
//! triple by the public contact test; every jump clique scanned sample by sample with a binary
//! heap), the peers of `tests/common/reference.rs`, in the same run, and their answers
//! compared. Single-threaded; fixed inputs; prints a markdown table.

#[path = "../tests/common/reference.rs"]
mod reference;

use std::hint::black_box;
use std::time::{Duration, Instant};

use grasp_planner::{Boundary, ForceClosureGrids, Friction, MoveCosts, RegraspPlanner};
use reference::{plan_path, ReferenceGrids, ReferenceSearch};

fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> Vec<Duration> {
    let mut out = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t = Instant::now();
        black_box(f());
        out.push(t.elapsed());
    }
    out.sort();
    out
}

fn row(name: &str, samples: &[Duration]) {
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let median = samples[samples.len() / 2];
    let p99 = samples[((samples.len() as f64 * 0.99).ceil() as usize).clamp(1, samples.len()) - 1];
    let mean = samples.iter().map(|d| ms(*d)).sum::<f64>() / samples.len() as f64;
    println!(
        "| {name} | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
        samples.len(),
        ms(samples[0]),
        ms(median),
        ms(p99),
        mean
    );
}

/// The peer: origin strictly inside the hull of the primitive wrenches, by facet enumeration.
fn hull_test(b: &Boundary, phi: f64, idx: [usize; 3]) -> bool {
    let mut w = [[0.0f64; 3]; 6];
    let len = b.radius_m();
    for (s, &i) in idx.iter().enumerate() {
        let p = b.points_m()[i];
        let t = b.normals_rad()[i];
        for (e, a) in [t - phi, t + phi].into_iter().enumerate() {
            let f = [a.cos(), a.sin()];
            w[2 * s + e] = [f[0], f[1], (p[0] * f[1] - p[1] * f[0]) / len];
        }
    }
    let mut inside = false;
    for i in 0..6 {
        for j in (i + 1)..6 {
            for k in (j + 1)..6 {
                let u = [w[j][0] - w[i][0], w[j][1] - w[i][1], w[j][2] - w[i][2]];
                let v = [w[k][0] - w[i][0], w[k][1] - w[i][1], w[k][2] - w[i][2]];
                let n = [
                    u[1] * v[2] - u[2] * v[1],
                    u[2] * v[0] - u[0] * v[2],
                    u[0] * v[1] - u[1] * v[0],
                ];
                let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                if l < 1e-9 {
                    continue;
                }
                let off = (n[0] * w[i][0] + n[1] * w[i][1] + n[2] * w[i][2]) / l;
                let (mut lo, mut hi) = (false, false);
                for p in &w {
                    let s = (n[0] * p[0] + n[1] * p[1] + n[2] * p[2]) / l - off;
                    lo |= s < -1e-9;
                    hi |= s > 1e-9;
                }
                match (lo, hi) {
                    (false, false) => return false,
                    (true, false) if off <= 1e-9 => return false,
                    (false, true) if off >= -1e-9 => return false,
                    (true, false) | (false, true) => inside = true,
                    (true, true) => {}
                }
            }
        }
    }
    inside
}

fn peer_all_triples(b: &Boundary, phi: f64) -> usize {
    let n = b.len();
    let mut count = 0;
    for a in 0..n {
        for c in a..n {
            for d in c..n {
                count += usize::from(hull_test(b, phi, [a, c, d]));
            }
        }
    }
    count
}

fn main() {
    let mu = 0.3;
    let friction = Friction::new(mu).expect("mu");
    let phi = friction.half_angle_rad();
    let e40 = Boundary::ellipse(1.0, 3.0, 40).expect("ellipse");
    let e200 = Boundary::ellipse(1.0, 3.0, 200).expect("ellipse");
    let p40 = RegraspPlanner::new(e40.clone(), mu).expect("planner");
    let p200 = RegraspPlanner::new(e200.clone(), mu).expect("planner");
    // Example 1 (0-based) and the same configuration on the 5x finer boundary.
    let (s40, g40) = ([3, 0, 19], [17, 3, 21]);
    let (s200, g200) = ([15, 0, 95], [85, 15, 105]);
    let m40 = p40.plan(s40, g40, MoveCosts::default()).expect("plan");
    let m200 = p200.plan(s200, g200, MoveCosts::default()).expect("plan");
    let slide_heavy = MoveCosts {
        slide: 1.0,
        jump: 20.0,
    };
    let m200s = p200.plan(s200, g200, slide_heavy).expect("plan");
    // The reference numbers the configurations once, as the planner does when it is built.
    let r200 = ReferenceSearch::new(&p200);

    println!("grasp-planner benchmark (ellipse x = cos t, y = 3 sin t, mu = 0.3, one thread)\n");
    // The fastest run is the one least disturbed by other work on a shared machine.
    println!("| operation | runs | min ms | median ms | p99 ms | mean ms |");
    println!("|---|---:|---:|---:|---:|---:|");
    row(
        "all grids I_k, N = 40",
        &time(300, || ForceClosureGrids::compute(&e40, &friction)),
    );
    row(
        "reference (contact test on every triple): all grids I_k, N = 40",
        &time(100, || ReferenceGrids::compute(&e40, &friction)),
    );
    row(
        "peer: hull facets, same triples, N = 40",
        &time(30, || peer_all_triples(&e40, phi)),
    );
    row(
        "all grids I_k, N = 200",
        &time(21, || ForceClosureGrids::compute(&e200, &friction)),
    );
    row(
        "reference (contact test on every triple): all grids I_k, N = 200",
        &time(5, || ReferenceGrids::compute(&e200, &friction)),
    );
    row(
        "peer: hull facets, same triples, N = 200",
        &time(3, || peer_all_triples(&e200, phi)),
    );
    row(
        "planner setup (grids + pairs), N = 40",
        &time(200, || RegraspPlanner::new(e40.clone(), mu)),
    );
    row(
        &format!(
            "regrasp search, Example 1, N = 40 ({} moves)",
            m40.moves.len()
        ),
        &time(300, || p40.plan(s40, g40, MoveCosts::default())),
    );
    row(
        &format!("regrasp search, N = 200 ({} moves)", m200.moves.len()),
        &time(41, || p200.plan(s200, g200, MoveCosts::default())),
    );
    row(
        "reference (clique scans, binary heap): regrasp search, N = 200",
        &time(7, || r200.path(s200, g200, MoveCosts::default())),
    );
    row(
        &format!(
            "regrasp search, N = 200, jump cost 20 ({} moves)",
            m200s.moves.len()
        ),
        &time(21, || p200.plan(s200, g200, slide_heavy)),
    );
    row(
        "reference (clique scans, binary heap): regrasp search, N = 200, jump cost 20",
        &time(5, || r200.path(s200, g200, slide_heavy)),
    );
    row(
        "grasp synthesis (best epsilon), N = 40",
        &time(30, || p40.synthesize_grasp()),
    );

    // The two formulations agree on every triple.
    let grids = ForceClosureGrids::compute(&e40, &friction).expect("grids");
    let mut disagree = 0;
    for a in 0..40 {
        for b in a..40 {
            for c in b..40 {
                disagree +=
                    usize::from(grids.is_force_closure(a, b, c) != hull_test(&e40, phi, [a, b, c]));
            }
        }
    }
    println!("\nN = 40: {} ordered force-closure triples; peer disagrees on {disagree} unordered triples.", grids.count());
    let reference_grids = ReferenceGrids::compute(&e200, &friction);
    let same_grids = reference_grids
        .first_difference(&ForceClosureGrids::compute(&e200, &friction).expect("grids"))
        .is_none();
    let same_plans = plan_path(&m200) == r200.path(s200, g200, MoveCosts::default())
        && plan_path(&m200s) == r200.path(s200, g200, slide_heavy);
    println!(
        "N = 200: {} ordered force-closure triples; grids identical to the reference: {same_grids}; plans identical to the reference: {same_plans}.",
        reference_grids.count()
    );
}
