//! The straightforward grids and search, the peers of the library's fast ones: written here,
//! on the public API only, for the tests (`tests/fast_paths.rs`) and the benchmark
//! (`benches/planner.rs` includes this file).
//!
//! - [`ReferenceGrids`]: every unordered triple by the public contact test
//!   [`grasp_planner::force_closure`] on its distinct samples, written to all six orderings.
//! - [`ReferenceSearch`]: Dijkstra's algorithm with a binary heap on `(cost, node)` (node
//!   `(i N + j) N + k`), every slide tried, every jump clique scanned sample by sample the
//!   first time one of its members is settled, stopping when the goal is settled.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use grasp_planner::{
    force_closure, Boundary, ForceClosureGrids, Friction, MoveCosts, PlanStatus, RegraspPlan,
    RegraspPlanner,
};

/// One flag per ordered triple `(i, j, k)` at `(i N + j) N + k`.
pub struct ReferenceGrids {
    n: usize,
    closure: Vec<bool>,
}

impl ReferenceGrids {
    /// Decides every unordered triple of `boundary` by the contact test.
    pub fn compute(boundary: &Boundary, friction: &Friction) -> Self {
        let n = boundary.len();
        let mut closure = vec![false; n * n * n];
        for a in 0..n {
            for b in a..n {
                for c in b..n {
                    if !triple_is_force_closure(boundary, friction, [a, b, c]) {
                        continue;
                    }
                    for (i, j, k) in [
                        (a, b, c),
                        (a, c, b),
                        (b, a, c),
                        (b, c, a),
                        (c, a, b),
                        (c, b, a),
                    ] {
                        closure[(i * n + j) * n + k] = true;
                    }
                }
            }
        }
        Self { n, closure }
    }

    /// How many ordered triples are force closure.
    pub fn count(&self) -> usize {
        self.closure.iter().filter(|c| **c).count()
    }

    /// The first ordered triple on which `grids` differs from these, if any.
    pub fn first_difference(&self, grids: &ForceClosureGrids) -> Option<[usize; 3]> {
        let n = self.n;
        if grids.len() != n {
            return Some([n, n, n]);
        }
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    if grids.is_force_closure(i, j, k) != self.closure[(i * n + j) * n + k] {
                        return Some([i, j, k]);
                    }
                }
            }
        }
        None
    }
}

/// The contact test on the distinct samples of `idx` (two fingers on one sample act as one
/// contact), in the order they first appear.
fn triple_is_force_closure(boundary: &Boundary, friction: &Friction, idx: [usize; 3]) -> bool {
    let mut distinct = [0usize; 3];
    let mut m = 0;
    for i in idx {
        if !distinct[..m].contains(&i) {
            distinct[m] = i;
            m += 1;
        }
    }
    let contacts = distinct.map(|i| boundary.contact(i).expect("sample in range"));
    force_closure(&contacts[..m], friction)
}

/// The search over one planner's configurations, numbered once (as the planner numbers its
/// own when it is built).
pub struct ReferenceSearch<'a> {
    planner: &'a RegraspPlanner,
    n: usize,
    /// The number of each force-closure configuration (`u32::MAX` for the others), by node.
    number: Vec<u32>,
    configs: Vec<[usize; 3]>,
}

impl<'a> ReferenceSearch<'a> {
    /// Numbers the planner's force-closure configurations.
    pub fn new(planner: &'a RegraspPlanner) -> Self {
        let n = planner.boundary().len();
        let mut number = vec![u32::MAX; n * n * n];
        let mut configs = Vec::new();
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    if planner.is_force_closure([i, j, k]) {
                        number[(i * n + j) * n + k] = configs.len() as u32;
                        configs.push([i, j, k]);
                    }
                }
            }
        }
        Self {
            planner,
            n,
            number,
            configs,
        }
    }

    fn node(&self, g: [usize; 3]) -> usize {
        (g[0] * self.n + g[1]) * self.n + g[2]
    }

    /// The cheapest path of configurations from `start` to `goal` (both force closure), or
    /// `None` when the goal cannot be reached.
    pub fn path(
        &self,
        start: [usize; 3],
        goal: [usize; 3],
        costs: MoveCosts,
    ) -> Option<Vec<[usize; 3]>> {
        let (planner, n) = (self.planner, self.n);
        let total = self.configs.len();
        let mut dist = vec![f64::INFINITY; total];
        let mut pred = vec![u32::MAX; total];
        let mut settled = vec![false; total];
        // Jump cliques already relaxed: (finger, first other sample, second other sample).
        let mut clique_done = vec![false; 3 * n * n];
        let mut heap = BinaryHeap::new();
        let start_id = self.number[self.node(start)] as usize;
        let goal_id = self.number[self.node(goal)] as usize;
        dist[start_id] = 0.0;
        heap.push(Entry {
            cost: 0.0,
            node: self.node(start),
        });
        while let Some(Entry { cost, node }) = heap.pop() {
            let id = self.number[node] as usize;
            if settled[id] {
                continue;
            }
            settled[id] = true;
            if id == goal_id {
                break;
            }
            let cfg = self.configs[id];
            let mut relax = |to: [usize; 3], step: f64, heap: &mut BinaryHeap<Entry>| {
                if !planner.is_force_closure(to) {
                    return;
                }
                let v = self.node(to);
                let rv = self.number[v] as usize;
                let d = cost + step;
                if d < dist[rv] {
                    dist[rv] = d;
                    pred[rv] = id as u32;
                    heap.push(Entry { cost: d, node: v });
                }
            };
            for f in 0..3 {
                for to in [(cfg[f] + 1) % n, (cfg[f] + n - 1) % n] {
                    let mut next = cfg;
                    next[f] = to;
                    relax(next, costs.slide, &mut heap);
                }
                let [a, b] = others(cfg, f);
                if planner.pair_is_force_closure(a, b) {
                    let key = (f * n + a) * n + b;
                    if !clique_done[key] {
                        clique_done[key] = true;
                        for to in 0..n {
                            if to != cfg[f] {
                                let mut next = cfg;
                                next[f] = to;
                                relax(next, costs.jump, &mut heap);
                            }
                        }
                    }
                }
            }
        }
        if !settled[goal_id] {
            return None;
        }
        let mut path = vec![goal];
        let mut id = goal_id;
        while id != start_id {
            id = pred[id] as usize;
            path.push(self.configs[id]);
        }
        path.reverse();
        Some(path)
    }
}

/// The configurations of a plan that reached its goal (the start, then after each move), or
/// `None` for one that did not.
pub fn plan_path(plan: &RegraspPlan) -> Option<Vec<[usize; 3]>> {
    (plan.status == PlanStatus::Reached).then(|| {
        std::iter::once(plan.start)
            .chain(plan.moves.iter().map(|m| m.contacts))
            .collect()
    })
}

/// The samples of the two fingers other than `f`, in finger order.
fn others(cfg: [usize; 3], f: usize) -> [usize; 2] {
    match f {
        0 => [cfg[1], cfg[2]],
        1 => [cfg[0], cfg[2]],
        _ => [cfg[0], cfg[1]],
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    cost: f64,
    node: usize,
}

impl Eq for Entry {}

impl Ord for Entry {
    // A min-heap on cost, then on node.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .cost
            .total_cmp(&self.cost)
            .then_with(|| other.node.cmp(&self.node))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
