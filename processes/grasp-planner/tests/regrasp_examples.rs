//! The thesis's examples (sec. 1.5) and the planner's answers, checked against rules re-derived
//! in `common` from the public contact tests.

mod common;

use common::{bfs_moves, fc2, fc3, peanut, verify_plan};
use grasp_planner::{
    Boundary, ExecutionState, Friction, MoveCosts, MoveKind, PlanExecutor, PlanStatus,
    PlannerError, ProgressReport, RegraspPlanner,
};

fn zero_based(g: [usize; 3]) -> [usize; 3] {
    g.map(|i| i - 1)
}

fn example_1() -> RegraspPlanner {
    RegraspPlanner::new(Boundary::ellipse(1.0, 3.0, 40).expect("ellipse"), 0.3).expect("planner")
}

#[test]
fn example_1_ellipse_sequence_is_short_and_legal() {
    let p = example_1();
    let f = *p.friction();
    let start = zero_based([4, 1, 20]);
    let goal = zero_based([18, 4, 22]);
    let plan = p.plan(start, goal, MoveCosts::default()).expect("plan");
    assert_eq!(plan.status, PlanStatus::Reached);
    assert!(
        plan.moves.len() <= 9,
        "{} moves, the thesis needs 9",
        plan.moves.len()
    );
    assert!(!plan.moves.is_empty());
    verify_plan(p.boundary(), &f, &plan);
    assert_eq!(plan.cost, plan.moves.len() as f64);
    // Optimal: no shorter legal sequence exists.
    assert_eq!(
        bfs_moves(p.boundary(), &f, start, goal),
        Some(plan.moves.len())
    );
}

#[test]
fn example_1_thesis_table_1_1_is_legal_under_these_rules() {
    let p = example_1();
    let table = [
        ([4, 1, 20], 0, MoveKind::Jump),
        ([14, 1, 20], 1, MoveKind::Slide),
        ([14, 2, 20], 1, MoveKind::Slide),
        ([14, 3, 20], 1, MoveKind::Slide),
        ([14, 4, 20], 0, MoveKind::Slide),
        ([15, 4, 20], 0, MoveKind::Slide),
        ([16, 4, 20], 0, MoveKind::Slide),
        ([17, 4, 20], 0, MoveKind::Slide),
        ([18, 4, 20], 2, MoveKind::Jump),
        ([18, 4, 22], 0, MoveKind::Slide),
    ];
    for w in table.windows(2) {
        let (from, finger, kind) = w[0];
        let to = w[1].0;
        assert_ne!(from[finger], to[finger]);
        assert_eq!(
            p.legal_move(zero_based(from), zero_based(to), MoveCosts::default()),
            Some(kind),
            "{from:?} -> {to:?}"
        );
    }
}

#[test]
fn expensive_jumps_trade_for_slides() {
    let p = example_1();
    let f = *p.friction();
    let start = zero_based([4, 1, 20]);
    let goal = zero_based([18, 4, 22]);
    let unit = p.plan(start, goal, MoveCosts::default()).expect("plan");
    let costs = MoveCosts {
        slide: 1.0,
        jump: 50.0,
    };
    let plan = p.plan(start, goal, costs).expect("plan");
    assert_eq!(plan.status, PlanStatus::Reached);
    verify_plan(p.boundary(), &f, &plan);
    let jumps = |pl: &grasp_planner::RegraspPlan| {
        pl.moves.iter().filter(|m| m.kind == MoveKind::Jump).count()
    };
    assert!(jumps(&plan) <= jumps(&unit));
    assert!(plan.moves.len() >= unit.moves.len());
    let expected: f64 = plan
        .moves
        .iter()
        .map(|m| if m.kind == MoveKind::Slide { 1.0 } else { 50.0 })
        .sum();
    assert_eq!(plan.cost, expected);
    // The thesis's own sequence (7 slides, 2 jumps) costs 107: the plan is no worse.
    assert!(plan.cost <= 107.0);
}

#[test]
fn concave_object_sequence_found_and_verified() {
    let b = peanut(50);
    // Concave: the sample polygon turns both ways.
    let pts = b.points_m();
    let n = pts.len();
    let turns: Vec<f64> = (0..n)
        .map(|i| {
            let (a, c, d) = (pts[i], pts[(i + 1) % n], pts[(i + 2) % n]);
            (c[0] - a[0]) * (d[1] - c[1]) - (c[1] - a[1]) * (d[0] - c[0])
        })
        .collect();
    assert!(turns.iter().any(|&t| t > 0.0) && turns.iter().any(|&t| t < 0.0));
    let p = RegraspPlanner::new(b, 0.3).expect("planner");
    let f = *p.friction();
    // Like Example 2: from a grasp across the waist to one on the lobes.
    let start = zero_based([20, 47, 30]);
    let goal = zero_based([17, 42, 35]);
    assert!(fc3(p.boundary(), &f, start) && fc3(p.boundary(), &f, goal));
    let plan = p.plan(start, goal, MoveCosts::default()).expect("plan");
    assert_eq!(plan.status, PlanStatus::Reached);
    verify_plan(p.boundary(), &f, &plan);
    assert_eq!(
        bfs_moves(p.boundary(), &f, start, goal),
        Some(plan.moves.len())
    );
    // And with slides strongly preferred, as in the thesis's Table 1.2.
    let slides = p
        .plan(
            start,
            goal,
            MoveCosts {
                slide: 1.0,
                jump: 100.0,
            },
        )
        .expect("plan");
    assert_eq!(slides.status, PlanStatus::Reached);
    verify_plan(p.boundary(), &f, &slides);
}

#[test]
fn start_or_goal_not_force_closure_is_said_so() {
    let p = example_1();
    let good = zero_based([4, 1, 20]);
    let bad = [0, 1, 2];
    assert!(!p.is_force_closure(bad));
    let plan = p.plan(bad, good, MoveCosts::default()).expect("plan");
    assert_eq!(plan.status, PlanStatus::StartNotForceClosure);
    assert!(plan.moves.is_empty());
    let plan = p.plan(good, bad, MoveCosts::default()).expect("plan");
    assert_eq!(plan.status, PlanStatus::GoalNotForceClosure);
    let same = p.plan(good, good, MoveCosts::default()).expect("plan");
    assert_eq!(same.status, PlanStatus::Reached);
    assert!(same.moves.is_empty());
}

#[test]
fn unreachable_goal_is_said_so() {
    // A triangle with little friction: no two samples hold alone (edge normals are 120 degrees
    // apart), so no finger can ever jump, the fingers keep their cyclic order, and a grasp with
    // two fingers swapped cannot be reached.
    let tri = [[0.0, 0.0], [1.0, 0.0], [0.5, 0.75f64.sqrt()]];
    let b = Boundary::from_polygon(&tri, 30).expect("triangle");
    let f = Friction::new(0.25).expect("mu");
    for i in 0..30 {
        for j in 0..30 {
            assert!(!fc2(&b, &f, i, j));
        }
    }
    let p = RegraspPlanner::new(b.clone(), 0.25).expect("planner");
    // One finger on each edge near the feet of the incentre's perpendiculars.
    let start = [5, 15, 25];
    assert!(fc3(&b, &f, start), "the incentre grasp is force closure");
    let swapped = [15, 5, 25];
    let plan = p.plan(start, swapped, MoveCosts::default()).expect("plan");
    assert_eq!(plan.status, PlanStatus::Unreachable);
    assert_eq!(bfs_moves(&b, &f, start, swapped), None);
    // A force-closure configuration two slides away is reachable, by slides alone.
    let near = (0..3)
        .flat_map(|f| [(f, 2usize), (f, 28)])
        .map(|(f, d)| {
            let mut g = start;
            g[f] = (g[f] + d) % 30;
            g
        })
        .find(|&g| fc3(&b, &f, g) && bfs_moves(&b, &f, start, g).is_some())
        .expect("a reachable neighbour");
    let plan = p.plan(start, near, MoveCosts::default()).expect("plan");
    assert_eq!(plan.status, PlanStatus::Reached);
    verify_plan(&b, &f, &plan);
    assert!(plan.moves.iter().all(|m| m.kind == MoveKind::Slide));
}

#[test]
fn invalid_requests_are_errors() {
    let p = example_1();
    let good = zero_based([4, 1, 20]);
    assert!(matches!(
        p.plan([0, 1, 40], good, MoveCosts::default()),
        Err(PlannerError::IndexOutOfRange { .. })
    ));
    assert!(matches!(
        p.plan(good, [3, 3, 19], MoveCosts::default()),
        Err(PlannerError::SharedSample { .. })
    ));
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            p.plan(
                good,
                good,
                MoveCosts {
                    slide: bad,
                    jump: 1.0
                }
            ),
            Err(PlannerError::InvalidCost { .. })
        ));
    }
    assert!(RegraspPlanner::new(Boundary::ellipse(1.0, 3.0, 40).expect("e"), -0.3).is_err());
}

#[test]
fn synthesised_grasp_is_the_best_force_closure_grasp() {
    let p = RegraspPlanner::new(Boundary::ellipse(1.0, 3.0, 24).expect("e"), 0.3).expect("p");
    let best = p.synthesize_grasp().expect("a grasp exists");
    assert!(p.is_force_closure(best.contacts));
    assert!(best.quality > 0.0);
    for a in 0..24 {
        for b in (a + 1)..24 {
            for c in (b + 1)..24 {
                assert!(p.quality([a, b, c]) <= best.quality);
                assert_eq!(p.quality([a, b, c]) > 0.0, p.is_force_closure([a, b, c]));
            }
        }
    }
    // No friction, no grasp.
    let none = RegraspPlanner::new(Boundary::ellipse(1.0, 3.0, 24).expect("e"), 0.0).expect("p");
    assert!(none.synthesize_grasp().is_none());
}

#[test]
fn executor_advances_on_reports() {
    let p = example_1();
    let start = zero_based([4, 1, 20]);
    let plan = p
        .plan(start, zero_based([18, 4, 22]), MoveCosts::default())
        .expect("plan");
    let mut ex = PlanExecutor::new(&plan).expect("executable");
    assert_eq!(ex.state(), ExecutionState::Executing { step: 0 });
    assert_eq!(ex.contacts(), start);
    assert_eq!(ex.current_move(), plan.moves.first());
    // A report for a later move is refused; one for the current move advances.
    assert!(ex.report(ProgressReport::Completed { step: 1 }).is_err());
    assert_eq!(
        ex.report(ProgressReport::Completed { step: 0 })
            .expect("ok"),
        ExecutionState::Executing { step: 1 }
    );
    assert_eq!(ex.contacts(), plan.moves[0].contacts);
    // A duplicate of an old report changes nothing.
    assert_eq!(
        ex.report(ProgressReport::Completed { step: 0 })
            .expect("ok"),
        ExecutionState::Executing { step: 1 }
    );
    for s in 1..plan.moves.len() {
        ex.report(ProgressReport::Completed { step: s })
            .expect("ok");
    }
    assert_eq!(ex.state(), ExecutionState::Finished);
    assert_eq!(ex.contacts(), plan.goal);
    assert!(ex.current_move().is_none());
    // Failure stops the execution where it is.
    let mut ex = PlanExecutor::new(&plan).expect("executable");
    ex.report(ProgressReport::Completed { step: 0 })
        .expect("ok");
    assert_eq!(
        ex.report(ProgressReport::Failed { step: 1 }).expect("ok"),
        ExecutionState::Failed { step: 1 }
    );
    assert_eq!(ex.contacts(), plan.moves[0].contacts);
    assert_eq!(
        ex.report(ProgressReport::Completed { step: 1 })
            .expect("ok"),
        ExecutionState::Failed { step: 1 }
    );
    // A plan that did not reach its goal is not executable.
    let bad = p
        .plan([0, 1, 2], start, MoveCosts::default())
        .expect("plan");
    assert!(PlanExecutor::new(&bad).is_err());
}

#[test]
fn contour_boundary_from_pixels_through_a_homography_plans() {
    // An ellipse seen by a camera: 1 m = 400 px, principal point (320, 240), y down.
    let h = [[400.0, 0.0, 320.0], [0.0, -400.0, 240.0], [0.0, 0.0, 1.0]];
    let mut pixels = Vec::new();
    for i in 0..1500 {
        let t = 2.0 * std::f64::consts::PI * i as f64 / 1500.0;
        let (x, y) = (0.1 * t.cos(), 0.3 * t.sin());
        let px = [
            (h[0][0] * x + h[0][2]).round(),
            (h[1][1] * y + h[1][2]).round(),
        ];
        if pixels.last() != Some(&px) {
            pixels.push(px);
        }
    }
    let image_from_plane = dexpipe_world::geometry::Homography::from_rows(h);
    let plane = grasp_planner::plane_from_image(&image_from_plane, &pixels).expect("map");
    let b = Boundary::from_contour(&plane, 40, None).expect("boundary");
    assert!((b.radius_m() - 0.3).abs() < 0.01);
    let p = RegraspPlanner::new(b, 0.3).expect("planner");
    let g = p.synthesize_grasp().expect("grasp");
    assert!(p.is_force_closure(g.contacts));
}

#[test]
fn a_margin_planner_picks_the_grasp_best_for_the_true_friction_among_its_own() {
    let boundary = Boundary::ellipse(1.0, 3.0, 40).expect("ellipse");
    let margin = RegraspPlanner::new(boundary.clone(), 0.15).expect("planner");
    let truth = RegraspPlanner::new(boundary, 0.3).expect("planner");
    let own = margin.synthesize_grasp().expect("a grasp");
    let judged = margin
        .synthesize_grasp_judged(truth.friction())
        .expect("a grasp");
    // Force closure with the margin, and at least as good for the true friction.
    assert!(margin.is_force_closure(judged.contacts));
    assert!(judged.quality >= truth.quality(own.contacts));
    assert_eq!(judged.quality, truth.quality(judged.contacts));
    // Judged with its own friction it is the plain synthesis.
    assert_eq!(margin.synthesize_grasp_judged(margin.friction()), Some(own));
}

#[test]
fn jumps_judged_for_a_lower_friction_need_pairs_deeper_in_their_cones() {
    let p = example_1();
    let start = zero_based([4, 1, 20]);
    let goal = zero_based([18, 4, 22]);
    let thesis = p.plan(start, goal, MoveCosts::default()).expect("plan");
    let strict = example_1().with_jump_friction(0.15).expect("mu");
    let plan = strict
        .plan(start, goal, MoveCosts::default())
        .expect("plan");
    assert_eq!(plan.status, PlanStatus::Reached);
    // Grasps and slides are still judged for mu 0.3: the same nodes, and every jump's
    // remaining pair is force closure at 0.15 (not only at 0.3).
    let half = Friction::new(0.15).expect("mu");
    let mut grasp = start;
    for mv in &plan.moves {
        assert!(p.is_force_closure(mv.contacts), "{:?}", mv.contacts);
        if mv.kind == MoveKind::Jump {
            let pair: Vec<usize> = (0..3)
                .filter(|&f| f != mv.finger)
                .map(|f| grasp[f])
                .collect();
            assert!(fc2(strict.boundary(), &half, pair[0], pair[1]), "{pair:?}");
        }
        grasp = mv.contacts;
    }
    // Table 1.1's first jump leaves [1, 20], a pair only at the edge of its 0.3 cones.
    assert!(p.pair_is_force_closure(0, 19));
    assert!(!strict.pair_is_force_closure(0, 19));
    assert!(plan.moves.len() >= thesis.moves.len());
    assert!(example_1().with_jump_friction(-1.0).is_err());
}
