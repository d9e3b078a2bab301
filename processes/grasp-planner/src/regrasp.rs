//! The regrasp graph and the shortest regrasp sequence (thesis sec. 1.4), initial grasp
//! synthesis by quality, and the executor that follows a plan as the controller reports.
//!
//! A node is an ordered configuration `[c_0, c_1, c_2]` (finger `f` on boundary sample `c_f`) on
//! three distinct samples that is a three-finger force-closure grasp. One finger moves per step:
//! - a **slide** moves it to an adjacent sample (`c_f +- 1 mod N`, the boundary is closed); both
//!   configurations are force closure, the finger keeps contact (the thesis's adjacent cells of
//!   one grid `I_k`, or the same cell in the adjacent grid);
//! - a **jump** lifts it and places it on any other free sample; allowed only while the two
//!   fingers that stay form a two-finger force-closure grasp on their own (thesis sec. 1.4.2).
//!
//! The thesis's graph `A` is `N^3 x N^3`; here it is never built: Dijkstra's algorithm generates
//! the neighbours of a node from the grids on demand. All configurations reachable by one jump
//! of finger `f` with the other two fixed form a clique of equal-cost edges, so the first time
//! one member is settled the whole clique is relaxed and it is never scanned again; the search
//! costs `O(V log V + N^3)` for `V` settled nodes. Node distances are stored only for
//! force-closure configurations (rank of the node's bit in the grids).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::boundary::Boundary;
use crate::closure::{epsilon_quality, force_closure_2, Friction};
use crate::grids::ForceClosureGrids;
use crate::PlannerError;

/// Which pairs of samples are two-finger force-closure grasps (`a * n + b`).
fn pair_table(boundary: &Boundary, friction: &Friction) -> Vec<bool> {
    let n = boundary.len();
    let mut pair_closure = vec![false; n * n];
    for a in 0..n {
        for b in 0..n {
            if let (Some(ca), Some(cb)) = (boundary.contact(a), boundary.contact(b)) {
                pair_closure[a * n + b] = a != b && force_closure_2(&[ca, cb], friction);
            }
        }
    }
    pair_closure
}

/// The costs of the two kinds of move (unit costs by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MoveCosts {
    /// Cost of one slide to an adjacent sample.
    pub slide: f64,
    /// Cost of one jump.
    pub jump: f64,
}

impl Default for MoveCosts {
    fn default() -> Self {
        Self {
            slide: 1.0,
            jump: 1.0,
        }
    }
}

/// How a finger moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MoveKind {
    /// To an adjacent sample, keeping contact.
    Slide,
    /// Lifted and placed anywhere, while the other two fingers hold the object alone.
    Jump,
}

impl MoveKind {
    /// `"slide"` or `"jump"`.
    pub fn as_str(self) -> &'static str {
        match self {
            MoveKind::Slide => "slide",
            MoveKind::Jump => "jump",
        }
    }
}

/// One step of a regrasp sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Move {
    /// The finger that moves (0, 1 or 2: the position in the configuration).
    pub finger: usize,
    /// The sample it leaves.
    pub from: usize,
    /// The sample it moves to.
    pub to: usize,
    /// Slide or jump.
    pub kind: MoveKind,
    /// The configuration after the move.
    pub contacts: [usize; 3],
}

/// The outcome of a search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanStatus {
    /// A sequence from the start to the goal was found (empty when they are equal).
    Reached,
    /// The start configuration is not a force-closure grasp.
    StartNotForceClosure,
    /// The goal configuration is not a force-closure grasp.
    GoalNotForceClosure,
    /// No sequence of legal moves joins the start to the goal.
    Unreachable,
}

impl PlanStatus {
    /// A stable snake-case name: `ok`, `start_not_force_closure`, `goal_not_force_closure`,
    /// `unreachable`.
    pub fn as_str(self) -> &'static str {
        match self {
            PlanStatus::Reached => "ok",
            PlanStatus::StartNotForceClosure => "start_not_force_closure",
            PlanStatus::GoalNotForceClosure => "goal_not_force_closure",
            PlanStatus::Unreachable => "unreachable",
        }
    }

    /// A sentence for a person.
    pub fn message(self) -> &'static str {
        match self {
            PlanStatus::Reached => "the goal is reached",
            PlanStatus::StartNotForceClosure => "the start configuration is not force closure",
            PlanStatus::GoalNotForceClosure => "the goal configuration is not force closure",
            PlanStatus::Unreachable => {
                "no sequence of force-closure slides and jumps reaches the goal from the start"
            }
        }
    }
}

/// A regrasp sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct RegraspPlan {
    /// Whether the goal was reached, and if not, why.
    pub status: PlanStatus,
    /// The start configuration.
    pub start: [usize; 3],
    /// The goal configuration.
    pub goal: [usize; 3],
    /// The moves, in order; the last one ends at the goal. Empty unless `status` is `Reached`.
    pub moves: Vec<Move>,
    /// The total cost of the moves.
    pub cost: f64,
}

/// A synthesised grasp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspChoice {
    /// The three samples, in increasing order.
    pub contacts: [usize; 3],
    /// Its Ferrari-Canny epsilon quality ([`epsilon_quality`], torques about the object's centre
    /// divided by its radius).
    pub quality: f64,
}

/// The planner for one boundary and friction coefficient: the grids `I_k`, the two-finger
/// force-closure table and the search.
#[derive(Debug, Clone)]
pub struct RegraspPlanner {
    boundary: Boundary,
    friction: Friction,
    grids: ForceClosureGrids,
    pair_closure: Vec<bool>,
    rank_prefix: Vec<u32>,
}

impl RegraspPlanner {
    /// Builds the grids (`O(N^3)`) and the two-finger table for `boundary` with friction `mu`.
    pub fn new(boundary: Boundary, mu: f64) -> Result<Self, PlannerError> {
        let friction = Friction::new(mu)?;
        let grids = ForceClosureGrids::compute(&boundary, &friction)?;
        let pair_closure = pair_table(&boundary, &friction);
        let mut rank_prefix = Vec::with_capacity(grids.words().len() + 1);
        let mut acc = 0u32;
        for w in grids.words() {
            rank_prefix.push(acc);
            acc += w.count_ones();
        }
        rank_prefix.push(acc);
        Ok(Self {
            boundary,
            friction,
            grids,
            pair_closure,
            rank_prefix,
        })
    }

    /// The boundary.
    pub fn boundary(&self) -> &Boundary {
        &self.boundary
    }

    /// The friction model.
    pub fn friction(&self) -> &Friction {
        &self.friction
    }

    /// The force-closure grids `I_k`.
    pub fn grids(&self) -> &ForceClosureGrids {
        &self.grids
    }

    /// Is `grasp` a valid node: three distinct samples in range forming a force-closure grasp?
    pub fn is_force_closure(&self, grasp: [usize; 3]) -> bool {
        let [a, b, c] = grasp;
        a != b && b != c && a != c && self.grids.is_force_closure(a, b, c)
    }

    /// The same planner with jumps judged for the friction coefficient `mu` (the two fingers
    /// that stay must be a two-finger force-closure grasp for it), grasps and slides still for
    /// the planner's: a `mu` below the planner's keeps jumps to pairs deep inside each other's
    /// friction cones, which two fingers hold with moderate forces (a pair at a cone's edge
    /// needs unbounded squeezing).
    pub fn with_jump_friction(mut self, mu: f64) -> Result<Self, PlannerError> {
        self.pair_closure = pair_table(&self.boundary, &Friction::new(mu)?);
        Ok(self)
    }

    /// Do the two samples form a two-finger force-closure grasp on their own?
    pub fn pair_is_force_closure(&self, a: usize, b: usize) -> bool {
        let n = self.boundary.len();
        a < n && b < n && self.pair_closure[a * n + b]
    }

    /// The kind of the single-finger move from `from` to `to` if it is legal, `None` otherwise.
    /// Where both apply (an adjacent sample while the other two hold alone) the cheaper under
    /// `costs` is named, a slide on a tie.
    pub fn legal_move(
        &self,
        from: [usize; 3],
        to: [usize; 3],
        costs: MoveCosts,
    ) -> Option<MoveKind> {
        if !self.is_force_closure(from) || !self.is_force_closure(to) {
            return None;
        }
        let moved: Vec<usize> = (0..3).filter(|&f| from[f] != to[f]).collect();
        let &[f] = moved.as_slice() else {
            return None;
        };
        let n = self.boundary.len();
        let adjacent = (from[f] + 1) % n == to[f] || (to[f] + 1) % n == from[f];
        let [a, b] = others(from, f);
        let jump_ok = self.pair_is_force_closure(a, b);
        match (adjacent, jump_ok) {
            (true, true) if costs.jump < costs.slide => Some(MoveKind::Jump),
            (true, _) => Some(MoveKind::Slide),
            (false, true) => Some(MoveKind::Jump),
            (false, false) => None,
        }
    }

    /// The grasp of highest Ferrari-Canny quality over all triples of distinct samples (the
    /// first in lexicographic order on a tie), or `None` when no triple is force closure.
    pub fn synthesize_grasp(&self) -> Option<GraspChoice> {
        self.synthesize_grasp_judged(&self.friction)
    }

    /// As [`synthesize_grasp`](Self::synthesize_grasp), among the triples force closure for
    /// this planner's friction, but ranked (and its quality given) with `judge`: a planner
    /// with a margin on friction picks the grasp that is best for the true friction and still
    /// force closure with the margin (the margin's own best crowds the contacts together).
    pub fn synthesize_grasp_judged(&self, judge: &Friction) -> Option<GraspChoice> {
        let n = self.boundary.len();
        let mut best: Option<GraspChoice> = None;
        for a in 0..n {
            for b in (a + 1)..n {
                for c in (b + 1)..n {
                    if !self.grids.is_force_closure(a, b, c) {
                        continue;
                    }
                    let q = self.quality_with([a, b, c], judge);
                    if best.is_none_or(|g| q > g.quality) {
                        best = Some(GraspChoice {
                            contacts: [a, b, c],
                            quality: q,
                        });
                    }
                }
            }
        }
        best
    }

    /// The Ferrari-Canny quality of a configuration (0 when it is not force closure or out of
    /// range).
    pub fn quality(&self, grasp: [usize; 3]) -> f64 {
        self.quality_with(grasp, &self.friction)
    }

    fn quality_with(&self, grasp: [usize; 3], friction: &Friction) -> f64 {
        let contacts: Option<Vec<_>> = grasp.iter().map(|&i| self.boundary.contact(i)).collect();
        match contacts {
            Some(cs) => epsilon_quality(
                &cs,
                friction,
                self.boundary.centre_m(),
                self.boundary.radius_m(),
            ),
            None => 0.0,
        }
    }

    /// The cheapest sequence of slides and jumps from `start` to `goal` (Dijkstra on the implicit
    /// regrasp graph; ties broken deterministically). Start or goal that is not force closure, or
    /// a goal that cannot be reached, is an answer (see [`PlanStatus`]), not an error; indices out
    /// of range, fingers sharing a sample and costs that are not positive and finite are errors.
    pub fn plan(
        &self,
        start: [usize; 3],
        goal: [usize; 3],
        costs: MoveCosts,
    ) -> Result<RegraspPlan, PlannerError> {
        let n = self.boundary.len();
        for (name, grasp) in [("start", start), ("goal", goal)] {
            if let Some(&i) = grasp.iter().find(|&&i| i >= n) {
                return Err(PlannerError::IndexOutOfRange {
                    what: name,
                    index: i,
                    len: n,
                });
            }
            if grasp[0] == grasp[1] || grasp[1] == grasp[2] || grasp[0] == grasp[2] {
                return Err(PlannerError::SharedSample { what: name, grasp });
            }
        }
        for (name, v) in [("slide", costs.slide), ("jump", costs.jump)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(PlannerError::InvalidCost {
                    what: name,
                    value: v,
                });
            }
        }
        let answer = |status| RegraspPlan {
            status,
            start,
            goal,
            moves: Vec::new(),
            cost: 0.0,
        };
        if !self.is_force_closure(start) {
            return Ok(answer(PlanStatus::StartNotForceClosure));
        }
        if !self.is_force_closure(goal) {
            return Ok(answer(PlanStatus::GoalNotForceClosure));
        }
        match self.search(start, goal, costs) {
            None => Ok(answer(PlanStatus::Unreachable)),
            Some(path) => {
                let mut moves = Vec::with_capacity(path.len().saturating_sub(1));
                let mut cost = 0.0;
                for pair in path.windows(2) {
                    let (from, to) = (pair[0], pair[1]);
                    let kind = self
                        .legal_move(from, to, costs)
                        .ok_or(PlannerError::Internal("search produced an illegal move"))?;
                    let finger = (0..3)
                        .find(|&f| from[f] != to[f])
                        .ok_or(PlannerError::Internal("search produced a null move"))?;
                    cost += match kind {
                        MoveKind::Slide => costs.slide,
                        MoveKind::Jump => costs.jump,
                    };
                    moves.push(Move {
                        finger,
                        from: from[finger],
                        to: to[finger],
                        kind,
                        contacts: to,
                    });
                }
                Ok(RegraspPlan {
                    status: PlanStatus::Reached,
                    start,
                    goal,
                    moves,
                    cost,
                })
            }
        }
    }

    fn node(&self, g: [usize; 3]) -> usize {
        self.grids.index(g[0], g[1], g[2])
    }

    fn config(&self, node: usize) -> [usize; 3] {
        let n = self.boundary.len();
        [node / (n * n), (node / n) % n, node % n]
    }

    /// Position of a force-closure node among the set bits of the grids.
    fn rank(&self, node: usize) -> usize {
        let (w, b) = (node / 64, node % 64);
        let below = self.grids.words().get(w).map_or(0, |word| {
            let mask = if b == 0 { 0 } else { u64::MAX >> (64 - b) };
            (word & mask).count_ones()
        });
        self.rank_prefix.get(w).map_or(0, |&p| (p + below) as usize)
    }

    /// Dijkstra's search as the textbook one does it (a binary heap on `(cost, node)`, every
    /// jump clique scanned sample by sample the first time one of its members is settled,
    /// stopping when the goal is settled: the peer of `tests/fast_paths.rs` and the
    /// benchmark), with the same settling order (cost, then node) and the same predecessors,
    /// so the same path, with less work per node:
    /// - Dijkstra's tentative distances never exceed the cost being settled plus the dearer
    ///   move, so the dearer kind of move (both, when they cost the same) can only improve a
    ///   configuration not reached yet. Those are kept as bits, in three copies of the grids
    ///   laid out so that each finger's clique with the two others fixed is one row of `N`
    ///   bits (the grids are symmetric, so each copy starts as the grids themselves): a jump
    ///   clique visits its unreached members word by word instead of all `N` samples.
    /// - The queue is a bucket per distinct cost, each popped in node order (a bitset scan
    ///   when it is dense, a sort otherwise), instead of a binary heap.
    fn search(
        &self,
        start: [usize; 3],
        goal: [usize; 3],
        costs: MoveCosts,
    ) -> Option<Vec<[usize; 3]>> {
        let n = self.boundary.len();
        let total = self.rank_prefix.last().map_or(0, |&t| t as usize);
        let jumps_reach_only_new = costs.jump >= costs.slide;
        let slides_reach_only_new = costs.slide >= costs.jump;
        // Distances are read only by the moves that can improve a reached configuration.
        let need_dist = !(jumps_reach_only_new && slides_reach_only_new);
        let mut dist = if need_dist {
            vec![f64::INFINITY; total]
        } else {
            Vec::new()
        };
        let mut pred = vec![u32::MAX; total];
        // Reached and not settled yet, by node (the grids' layout): a pop of a node not open
        // is of one settled already, and a reached neighbour a slide may still improve is one
        // still open.
        let mut open = vec![0u64; (n * n * n).div_ceil(64)];
        let mut clique_done = vec![false; 3 * n * n];
        let mut unreached = Unreached::new(&self.grids, n);
        let mut queue = BucketQueue::new(n * n * n);
        let split = Split::new(n);
        let start_node = self.node(start);
        let goal_node = self.node(goal);
        if let Some(d) = dist.get_mut(self.rank(start_node)) {
            *d = 0.0;
        }
        unreached.reach(start);
        set_bit(&mut open, start_node);
        queue.push(0.0, start_node as u32);
        // The goal's distance so far: once no move from what is still to settle can improve
        // it, its predecessor is final (and those before it settled), so the search stops
        // there rather than when the goal is settled; with equal costs, when it is reached.
        let cheapest_move = costs.slide.min(costs.jump);
        let mut goal_dist = if goal_node == start_node {
            0.0
        } else {
            f64::INFINITY
        };
        while let Some((cost, node32)) = queue.pop() {
            if cost + cheapest_move >= goal_dist {
                break;
            }
            let node = node32 as usize;
            if !bit(&open, node) {
                continue;
            }
            clear_bit(&mut open, node);
            if node == goal_node {
                break;
            }
            let cfg = split.config(node);
            // `unreached_target`: the target is known not reached yet (its distance is
            // infinite), so the comparison, a cache miss, is skipped.
            let mut relax = |to: [usize; 3],
                             step: f64,
                             unreached_target: bool,
                             queue: &mut BucketQueue,
                             unreached: &mut Unreached,
                             open: &mut [u64]| {
                let v = self.node(to);
                let rv = self.rank(v);
                let d = cost + step;
                if unreached_target || dist.get(rv).is_some_and(|&old| d < old) {
                    if let Some(old) = dist.get_mut(rv) {
                        *old = d;
                    }
                    if let Some(p) = pred.get_mut(rv) {
                        *p = node32;
                    }
                    if v == goal_node {
                        goal_dist = d;
                    }
                    unreached.reach(to);
                    set_bit(open, v);
                    queue.push(d, v as u32);
                }
            };
            for f in 0..3 {
                let up = if cfg[f] + 1 == n { 0 } else { cfg[f] + 1 };
                let down = if cfg[f] == 0 { n - 1 } else { cfg[f] - 1 };
                for to in [up, down] {
                    let mut next = cfg;
                    next[f] = to;
                    if unreached.contains(next) {
                        relax(
                            next,
                            costs.slide,
                            true,
                            &mut queue,
                            &mut unreached,
                            &mut open,
                        );
                    } else if !slides_reach_only_new && bit(&open, self.node(next)) {
                        // Reached, not settled: a slide may still improve it.
                        relax(
                            next,
                            costs.slide,
                            false,
                            &mut queue,
                            &mut unreached,
                            &mut open,
                        );
                    }
                }
                let [a, b] = others(cfg, f);
                if !self.pair_is_force_closure(a, b) {
                    continue;
                }
                let key = (f * n + a) * n + b;
                if clique_done[key] {
                    continue;
                }
                clique_done[key] = true;
                if jumps_reach_only_new {
                    let row = (a * n + b) * n;
                    let words = row / 64..=(row + n - 1) / 64;
                    for w in words {
                        let lo = (w * 64).max(row);
                        let hi = (w * 64 + 64).min(row + n);
                        let mut bits = unreached.word(f, w) & range_mask(lo - w * 64, hi - w * 64);
                        while bits != 0 {
                            let to = w * 64 + bits.trailing_zeros() as usize - row;
                            bits &= bits - 1;
                            let mut next = cfg;
                            next[f] = to;
                            relax(
                                next,
                                costs.jump,
                                true,
                                &mut queue,
                                &mut unreached,
                                &mut open,
                            );
                        }
                    }
                } else {
                    for to in 0..n {
                        let mut next = cfg;
                        next[f] = to;
                        if to != cfg[f] && self.is_force_closure(next) {
                            relax(
                                next,
                                costs.jump,
                                false,
                                &mut queue,
                                &mut unreached,
                                &mut open,
                            );
                        }
                    }
                }
            }
        }
        self.path(start, goal, &pred)
    }

    /// The path to `goal` along `pred` (`None` when the goal was not reached).
    fn path(&self, start: [usize; 3], goal: [usize; 3], pred: &[u32]) -> Option<Vec<[usize; 3]>> {
        let start_node = self.node(start);
        let goal_node = self.node(goal);
        let mut path = vec![goal];
        let mut node = goal_node;
        while node != start_node {
            let p = *pred.get(self.rank(node))?;
            // Unreached, or (never expected) a chain longer than the nodes.
            if p == u32::MAX || path.len() > pred.len() {
                return None;
            }
            node = p as usize;
            path.push(self.config(node));
        }
        path.reverse();
        Some(path)
    }
}

/// A node's configuration without dividing: `x / n` as `(x m) >> 40` with
/// `m = floor(2^40 / n) + 1`, exact for `x < 2^27` and `n <= 512` (the error, below
/// `x / 2^40 <= 2^-13`, never reaches the next multiple: that needs `1 / n`).
struct Split {
    n: usize,
    m: u128,
}

impl Split {
    fn new(n: usize) -> Self {
        Self {
            n,
            m: (1u128 << 40) / n.max(1) as u128 + 1,
        }
    }

    fn div(&self, x: usize) -> usize {
        ((x as u128 * self.m) >> 40) as usize
    }

    fn config(&self, node: usize) -> [usize; 3] {
        let ij = self.div(node);
        let i = self.div(ij);
        [i, ij - i * self.n, node - ij * self.n]
    }
}

/// Bit `i` of a bitset.
fn bit(bits: &[u64], i: usize) -> bool {
    bits.get(i / 64).is_some_and(|w| (w >> (i % 64)) & 1 == 1)
}

fn set_bit(bits: &mut [u64], i: usize) {
    if let Some(w) = bits.get_mut(i / 64) {
        *w |= 1u64 << (i % 64);
    }
}

fn clear_bit(bits: &mut [u64], i: usize) {
    if let Some(w) = bits.get_mut(i / 64) {
        *w &= !(1u64 << (i % 64));
    }
}

/// Bits `lo..hi` of a word (`lo < hi <= 64`).
fn range_mask(lo: usize, hi: usize) -> u64 {
    let upto = if hi >= 64 { u64::MAX } else { (1u64 << hi) - 1 };
    upto & !((1u64 << lo) - 1)
}

/// The force-closure configurations not reached yet, three times: copy `f` holds
/// configuration `c` at `((o_0 N + o_1) N + c_f)`, with `o` the samples of the two other
/// fingers in finger order, so that finger `f`'s clique is one row.
struct Unreached {
    n: usize,
    copies: [Vec<u64>; 3],
}

impl Unreached {
    fn new(grids: &ForceClosureGrids, n: usize) -> Self {
        // The grids are symmetric: each copy starts as them, less the repeated samples.
        let mut bits = grids.words().to_vec();
        let mut clear = |i: usize, j: usize, k: usize| {
            let idx = (i * n + j) * n + k;
            if let Some(w) = bits.get_mut(idx / 64) {
                *w &= !(1u64 << (idx % 64));
            }
        };
        for i in 0..n {
            for j in 0..n {
                clear(i, i, j);
                clear(i, j, i);
                clear(j, i, i);
            }
        }
        Self {
            n,
            copies: [bits.clone(), bits.clone(), bits],
        }
    }

    fn index(&self, c: [usize; 3], f: usize) -> usize {
        let [a, b] = others(c, f);
        (a * self.n + b) * self.n + c[f]
    }

    /// Whether `c` is unreached (any copy would tell; the last is laid out as the nodes, so
    /// the neighbours of consecutive nodes are read in a few sequential streams).
    fn contains(&self, c: [usize; 3]) -> bool {
        let idx = self.index(c, 2);
        self.copies[2]
            .get(idx / 64)
            .is_some_and(|w| (w >> (idx % 64)) & 1 == 1)
    }

    fn word(&self, f: usize, w: usize) -> u64 {
        self.copies[f].get(w).copied().unwrap_or(0)
    }

    fn reach(&mut self, c: [usize; 3]) {
        for f in 0..3 {
            let idx = self.index(c, f);
            if let Some(w) = self.copies[f].get_mut(idx / 64) {
                *w &= !(1u64 << (idx % 64));
            }
        }
    }
}

/// Dijkstra's queue as buckets of equal cost, popped in (cost, node) order like a binary heap
/// of `(cost, node)`: the cheapest bucket is taken whole and popped in node order, the nodes
/// pushed at its own cost meanwhile (a step too small to change the cost's float) from a heap
/// beside it.
struct BucketQueue {
    /// The buckets after the current one, by cost bits (non-negative floats order as their
    /// bits), unordered: there are few at a time (the costs within one move of the current).
    later: Vec<(u64, Vec<u32>)>,
    /// The bucket `push` used last.
    last: usize,
    /// The current bucket, in decreasing node order (popped from the end).
    current: Vec<u32>,
    current_cost: Option<f64>,
    late: BinaryHeap<Reverse<u32>>,
    /// Scratch bits over all nodes, for ordering a dense bucket; all zero between uses.
    scratch: Vec<u64>,
}

impl BucketQueue {
    fn new(nodes: usize) -> Self {
        Self {
            later: Vec::new(),
            last: 0,
            current: Vec::new(),
            current_cost: None,
            late: BinaryHeap::new(),
            scratch: vec![0; nodes.div_ceil(64)],
        }
    }

    /// `cost` is finite and not below the cost last popped.
    fn push(&mut self, cost: f64, node: u32) {
        if self.current_cost == Some(cost) {
            self.late.push(Reverse(node));
            return;
        }
        let key = cost.to_bits();
        if self.later.get(self.last).is_none_or(|b| b.0 != key) {
            match self.later.iter().position(|b| b.0 == key) {
                Some(i) => self.last = i,
                None => {
                    self.later.push((key, Vec::new()));
                    self.last = self.later.len() - 1;
                }
            }
        }
        if let Some(bucket) = self.later.get_mut(self.last) {
            bucket.1.push(node);
        }
    }

    fn pop(&mut self) -> Option<(f64, u32)> {
        loop {
            if let Some(cost) = self.current_cost {
                let from_list = self.current.last().copied();
                let from_late = self.late.peek().map(|r| r.0);
                let node = match (from_list, from_late) {
                    (Some(a), Some(b)) if b < a => self.late.pop().map(|r| r.0),
                    (Some(_), _) => self.current.pop(),
                    (None, Some(_)) => self.late.pop().map(|r| r.0),
                    (None, None) => None,
                };
                if let Some(node) = node {
                    return Some((cost, node));
                }
            }
            let cheapest = (0..self.later.len()).min_by_key(|&i| self.later[i].0)?;
            let (key, mut nodes) = self.later.swap_remove(cheapest);
            self.last = 0;
            self.order_decreasing(&mut nodes);
            self.current = nodes;
            self.current_cost = Some(f64::from_bits(key));
        }
    }

    /// Sorts `nodes` into decreasing order (duplicates kept or not: a settled node is skipped).
    fn order_decreasing(&mut self, nodes: &mut Vec<u32>) {
        if nodes.len() < self.scratch.len() / 4 {
            nodes.sort_unstable_by(|a, b| b.cmp(a));
            return;
        }
        for &v in nodes.iter() {
            if let Some(w) = self.scratch.get_mut(v as usize / 64) {
                *w |= 1u64 << (v % 64);
            }
        }
        nodes.clear();
        for (i, w) in self.scratch.iter_mut().enumerate().rev() {
            let mut bits = std::mem::take(w);
            while bits != 0 {
                let top = 63 - bits.leading_zeros() as usize;
                bits &= !(1u64 << top);
                nodes.push((i * 64 + top) as u32);
            }
        }
    }
}

/// The samples of the two fingers other than `f`, in finger order.
fn others(cfg: [usize; 3], f: usize) -> [usize; 2] {
    match f {
        0 => [cfg[1], cfg[2]],
        1 => [cfg[0], cfg[2]],
        _ => [cfg[0], cfg[1]],
    }
}

/// What the controller reports about the move it is executing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgressReport {
    /// Move `step` (0-based index into the plan's moves) is complete: the finger is at its new
    /// sample and the grasp holds.
    Completed {
        /// The move's index.
        step: usize,
    },
    /// Move `step` failed (contact lost, finger blocked); the execution stops.
    Failed {
        /// The move's index.
        step: usize,
    },
}

/// Where an execution stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExecutionState {
    /// Waiting for move `step` to complete.
    Executing {
        /// The index of the move being executed.
        step: usize,
    },
    /// Every move is complete: the hand holds the goal.
    Finished,
    /// Move `step` failed.
    Failed {
        /// The index of the move that failed.
        step: usize,
    },
}

/// Holds a plan and its current step, and advances on the controller's progress reports.
/// Duplicate reports for moves already completed are ignored; reports for moves not yet started
/// are errors (they would skip a configuration).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanExecutor {
    start: [usize; 3],
    moves: Vec<Move>,
    state: ExecutionState,
}

impl PlanExecutor {
    /// An executor at the first move of `plan`, which must have reached its goal.
    pub fn new(plan: &RegraspPlan) -> Result<Self, PlannerError> {
        if plan.status != PlanStatus::Reached {
            return Err(PlannerError::NotExecutable(plan.status));
        }
        let state = if plan.moves.is_empty() {
            ExecutionState::Finished
        } else {
            ExecutionState::Executing { step: 0 }
        };
        Ok(Self {
            start: plan.start,
            moves: plan.moves.clone(),
            state,
        })
    }

    /// The current state.
    pub fn state(&self) -> ExecutionState {
        self.state
    }

    /// The number of moves completed so far.
    pub fn completed(&self) -> usize {
        match self.state {
            ExecutionState::Executing { step } | ExecutionState::Failed { step } => step,
            ExecutionState::Finished => self.moves.len(),
        }
    }

    /// The move being executed, if any.
    pub fn current_move(&self) -> Option<&Move> {
        match self.state {
            ExecutionState::Executing { step } => self.moves.get(step),
            _ => None,
        }
    }

    /// The configuration the hand holds now (after the completed moves).
    pub fn contacts(&self) -> [usize; 3] {
        match self.completed().checked_sub(1) {
            None => self.start,
            Some(i) => self.moves.get(i).map_or(self.start, |m| m.contacts),
        }
    }

    /// The plan's moves.
    pub fn moves(&self) -> &[Move] {
        &self.moves
    }

    /// Applies a progress report and returns the new state.
    pub fn report(&mut self, report: ProgressReport) -> Result<ExecutionState, PlannerError> {
        let ExecutionState::Executing { step: current } = self.state else {
            // Finished or failed: late reports change nothing.
            return Ok(self.state);
        };
        let step = match report {
            ProgressReport::Completed { step } | ProgressReport::Failed { step } => step,
        };
        if step < current {
            return Ok(self.state);
        }
        if step > current {
            return Err(PlannerError::OutOfOrderReport {
                reported: step,
                current,
            });
        }
        self.state = match report {
            ProgressReport::Completed { .. } if current + 1 >= self.moves.len() => {
                ExecutionState::Finished
            }
            ProgressReport::Completed { .. } => ExecutionState::Executing { step: current + 1 },
            ProgressReport::Failed { .. } => ExecutionState::Failed { step: current },
        };
        Ok(self.state)
    }
}
