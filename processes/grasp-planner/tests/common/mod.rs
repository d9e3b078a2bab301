//! Independent checks shared by the integration tests: the grasp-level rules re-derived from the
//! public contact tests, without the planner's grids or search, and ([`reference`]) the
//! straightforward grids and search the fast ones are compared with.
#![allow(dead_code)]

pub mod reference;

use grasp_planner::{force_closure, Boundary, Friction, MoveKind, RegraspPlan};

/// Three-finger force closure of a configuration on distinct samples, from the contact test.
pub fn fc3(b: &Boundary, f: &Friction, g: [usize; 3]) -> bool {
    if g[0] == g[1] || g[1] == g[2] || g[0] == g[2] {
        return false;
    }
    let cs: Vec<_> = g
        .iter()
        .map(|&i| b.contact(i).expect("index in range"))
        .collect();
    force_closure(&cs, f)
}

/// Two-finger force closure from the generic wrench test (not the closed form).
pub fn fc2(b: &Boundary, f: &Friction, i: usize, j: usize) -> bool {
    i != j
        && force_closure(
            &[
                b.contact(i).expect("in range"),
                b.contact(j).expect("in range"),
            ],
            f,
        )
}

/// Checks every configuration of `plan` and every move against the rules of DESIGN.md's notes:
/// one finger per move; a slide goes to an adjacent sample; a jump leaves the two other fingers
/// in two-finger force closure; every configuration is three-finger force closure; the last is
/// the goal.
pub fn verify_plan(b: &Boundary, f: &Friction, plan: &RegraspPlan) {
    let n = b.len();
    let mut cur = plan.start;
    assert!(fc3(b, f, cur), "start {cur:?} not force closure");
    for (s, m) in plan.moves.iter().enumerate() {
        let next = m.contacts;
        let changed: Vec<usize> = (0..3).filter(|&i| cur[i] != next[i]).collect();
        assert_eq!(
            changed,
            vec![m.finger],
            "step {s}: exactly the named finger moves"
        );
        assert_eq!((m.from, m.to), (cur[m.finger], next[m.finger]), "step {s}");
        assert!(fc3(b, f, next), "step {s}: {next:?} not force closure");
        match m.kind {
            MoveKind::Slide => assert!(
                (m.from + 1) % n == m.to || (m.to + 1) % n == m.from,
                "step {s}: slide to a non-adjacent sample"
            ),
            MoveKind::Jump => {
                let others: Vec<usize> =
                    (0..3).filter(|&i| i != m.finger).map(|i| cur[i]).collect();
                assert!(
                    fc2(b, f, others[0], others[1]),
                    "step {s}: jump without a two-finger grasp"
                );
            }
        }
        cur = next;
    }
    assert_eq!(cur, plan.goal, "the sequence ends at the goal");
}

/// The length of the shortest legal sequence (unit costs) by breadth-first search over tables
/// computed here from the contact tests; `None` when the goal cannot be reached.
pub fn bfs_moves(b: &Boundary, f: &Friction, start: [usize; 3], goal: [usize; 3]) -> Option<usize> {
    let n = b.len();
    let mut tri = vec![false; n * n * n];
    for i in 0..n {
        for j in (i + 1)..n {
            for k in (j + 1)..n {
                let v = fc3(b, f, [i, j, k]);
                for (x, y, z) in [
                    (i, j, k),
                    (i, k, j),
                    (j, i, k),
                    (j, k, i),
                    (k, i, j),
                    (k, j, i),
                ] {
                    tri[(x * n + y) * n + z] = v;
                }
            }
        }
    }
    let mut pair = vec![false; n * n];
    for i in 0..n {
        for j in 0..n {
            pair[i * n + j] = fc2(b, f, i, j);
        }
    }
    let id = |g: [usize; 3]| (g[0] * n + g[1]) * n + g[2];
    let mut dist = vec![usize::MAX; n * n * n];
    let mut queue = std::collections::VecDeque::new();
    dist[id(start)] = 0;
    queue.push_back(start);
    while let Some(g) = queue.pop_front() {
        if g == goal {
            return Some(dist[id(g)]);
        }
        for finger in 0..3 {
            let o: Vec<usize> = (0..3).filter(|&i| i != finger).map(|i| g[i]).collect();
            let can_jump = pair[o[0] * n + o[1]];
            for to in 0..n {
                let adjacent = (g[finger] + 1) % n == to || (to + 1) % n == g[finger];
                if to == g[finger] || !(adjacent || can_jump) {
                    continue;
                }
                let mut h = g;
                h[finger] = to;
                if h[0] == h[1] || h[1] == h[2] || h[0] == h[2] || !tri[id(h)] {
                    continue;
                }
                if dist[id(h)] == usize::MAX {
                    dist[id(h)] = dist[id(g)] + 1;
                    queue.push_back(h);
                }
            }
        }
    }
    None
}

/// The peanut-shaped concave test object (N samples, about 11 x 4.3 units).
pub fn peanut(n: usize) -> Boundary {
    Boundary::from_parametric(n, |t| {
        let r = 3.0 * (1.0 + 0.4 * (2.0 * t).cos());
        [1.3 * r * t.cos(), r * t.sin()]
    })
    .expect("peanut")
}
