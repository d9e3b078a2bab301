//! The fast grids and search against the straightforward ones of `common::reference` (the
//! contact test on every triple; Dijkstra with a binary heap scanning every jump clique): the
//! same bits for every ordered triple and the same path for every request (and each move of
//! the kind, and the plan of the cost, the rules give), on convex, concave and polygonal
//! shapes of several sizes (with their exactly degenerate triples: samples on one edge,
//! `mu = 0`), boundaries far from the origin, coincident samples, and every ordering of the
//! move costs.

mod common;

use common::peanut;
use common::reference::{plan_path, ReferenceGrids, ReferenceSearch};
use grasp_planner::{
    Boundary, ForceClosureGrids, Friction, MoveCosts, MoveKind, PlanStatus, RegraspPlanner,
};

fn shapes() -> Vec<(String, Boundary)> {
    let star: Vec<[f64; 2]> = (0..14)
        .map(|i| {
            let a = std::f64::consts::PI * i as f64 / 7.0;
            let r = if i % 2 == 0 { 2.0 } else { 1.1 };
            [r * a.cos() + 0.3, r * a.sin() - 0.2]
        })
        .collect();
    let square = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
    // A contour in pixels, far from the origin.
    let far: Vec<[f64; 2]> = (0..64)
        .map(|i| {
            let t = 2.0 * std::f64::consts::PI * i as f64 / 64.0;
            [
                640.0 + 90.0 * t.cos(),
                480.0 + 40.0 * t.sin() + 10.0 * (3.0 * t).sin(),
            ]
        })
        .collect();
    // Two samples at one point.
    let mut doubled = Boundary::ellipse(1.0, 2.0, 30).expect("ellipse");
    let mut pts = doubled.points_m().to_vec();
    let mut normals = doubled.normals_rad().to_vec();
    pts[7] = pts[6];
    normals[7] = normals[6];
    doubled = Boundary::new(pts, normals).expect("doubled");
    vec![
        (
            "ellipse 40".into(),
            Boundary::ellipse(1.0, 3.0, 40).expect("e"),
        ),
        (
            "ellipse 97".into(),
            Boundary::ellipse(1.0, 3.0, 97).expect("e"),
        ),
        ("peanut 50".into(), peanut(50)),
        ("peanut 83".into(), peanut(83)),
        (
            "star 70".into(),
            Boundary::from_polygon(&star, 70).expect("star"),
        ),
        (
            "square 32".into(),
            Boundary::from_polygon(&square, 32).expect("sq"),
        ),
        (
            "square 64".into(),
            Boundary::from_polygon(&square, 64).expect("sq"),
        ),
        (
            "pixels".into(),
            Boundary::from_contour(&far, 60, None).expect("far"),
        ),
        ("coincident samples".into(), doubled),
    ]
}

#[test]
fn fast_grids_are_the_reference_grids() {
    for (name, b) in shapes() {
        for mu in [0.0, 0.1, 0.3, 0.6, 1.0] {
            let f = Friction::new(mu).expect("mu");
            let fast = ForceClosureGrids::compute(&b, &f).expect("grids");
            let reference = ReferenceGrids::compute(&b, &f);
            assert_eq!(
                reference.first_difference(&fast),
                None,
                "{name} mu {mu}: {} vs {} triples",
                fast.count(),
                reference.count()
            );
            assert_eq!(fast.count(), reference.count());
        }
    }
}

#[test]
fn fast_grids_are_the_reference_grids_at_n_200() {
    let b = Boundary::ellipse(1.0, 3.0, 200).expect("ellipse");
    let f = Friction::new(0.3).expect("mu");
    let fast = ForceClosureGrids::compute(&b, &f).expect("grids");
    assert_eq!(
        ReferenceGrids::compute(&b, &f).first_difference(&fast),
        None
    );
    assert!(fast.count() > 0);
}

struct Lcg(u64);

impl Lcg {
    fn below(&mut self, n: usize) -> usize {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 33) % n as u64) as usize
    }
}

#[test]
fn fast_search_finds_the_reference_plan() {
    let costs = [
        MoveCosts::default(),
        MoveCosts {
            slide: 1.0,
            jump: 20.0,
        },
        MoveCosts {
            slide: 3.0,
            jump: 1.0,
        },
        MoveCosts {
            slide: 1.0,
            jump: 1.5,
        },
        MoveCosts {
            slide: 0.7,
            jump: 0.7,
        },
    ];
    let mut rng = Lcg(0x5eed);
    let mut reached = 0;
    // The smaller boundaries: the reference search is slow in a debug build.
    for (name, b) in shapes().into_iter().filter(|(_, b)| b.len() <= 70) {
        let planner = RegraspPlanner::new(b, 0.5).expect("planner");
        let reference = ReferenceSearch::new(&planner);
        let n = planner.boundary().len();
        // Force-closure configurations to start and end at, and a few that are not.
        let mut configs = Vec::new();
        while configs.len() < 8 {
            let g = [rng.below(n), rng.below(n), rng.below(n)];
            let distinct = g[0] != g[1] && g[1] != g[2] && g[0] != g[2];
            if distinct && (planner.is_force_closure(g) || configs.len() == 7) {
                configs.push(g);
            }
        }
        for (i, &start) in configs.iter().enumerate() {
            let goal = configs[(i + 3) % configs.len()];
            for c in costs {
                let fast = planner.plan(start, goal, c).expect("plan");
                let what = format!("{name} {start:?} -> {goal:?} {c:?}");
                if !planner.is_force_closure(start) {
                    assert_eq!(fast.status, PlanStatus::StartNotForceClosure, "{what}");
                    continue;
                }
                if !planner.is_force_closure(goal) {
                    assert_eq!(fast.status, PlanStatus::GoalNotForceClosure, "{what}");
                    continue;
                }
                let path = reference.path(start, goal, c);
                assert_eq!(plan_path(&fast), path, "{what}");
                if path.is_none() {
                    assert_eq!(fast.status, PlanStatus::Unreachable, "{what}");
                }
                // Each move is of the kind the rules name, and the cost is theirs.
                let mut cost = 0.0;
                let mut from = start;
                for m in &fast.moves {
                    let kind = planner.legal_move(from, m.contacts, c);
                    assert_eq!(kind, Some(m.kind), "{what}");
                    cost += match m.kind {
                        MoveKind::Slide => c.slide,
                        MoveKind::Jump => c.jump,
                    };
                    from = m.contacts;
                }
                assert_eq!(fast.cost, cost, "{what}");
                reached += usize::from(!fast.moves.is_empty());
            }
        }
    }
    assert!(reached > 100, "only {reached} plans with moves");
}
