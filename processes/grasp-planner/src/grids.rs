//! The force-closure grids `I_k` (thesis sec. 1.4.1): for every fixed contact `p_k`, which pairs
//! `(p_i, p_j)` complete it to a three-contact force-closure grasp.
//!
//! The thesis builds each grid with the region method of sec. 1.3.2 (PPO and PNA points, odd and
//! even combinations), which costs `O(N^2)` per grid and `O(N^3)` for all of them. Here every
//! unordered triple is decided once, with the answer of the exact test of
//! [`crate::force_closure_3`], and written to all six orderings: the same `O(N^3)` order, no
//! approximation by the discretisation of the region ends, and one bit per ordered triple. The
//! answer comes from the certified filter of [`crate::filter`] (for each pair, a sweep of the
//! third samples against the pair's own planes, then sixteen dot products of precomputed
//! wrenches per triple it leaves) where it is certain, from the exact test otherwise.

use crate::boundary::Boundary;
use crate::closure::{positively_spans_r3, Friction};
use crate::filter::{Margin, Wrenches};
use crate::PlannerError;

/// The primitive force directions `[r, l]` of one sample.
type Directions = [[f64; 2]; 2];

/// The largest boundary for which the grids are built (`N^3` bits: 16 MiB at 512).
pub const MAX_GRID_POINTS: usize = 512;

/// All grids `I_k`, `k = 0..N`, as one bit per ordered triple `(i, j, k)`. Symmetric in the
/// three indices. A triple with repeated indices is decided on its distinct contacts (two fingers
/// on one point act as one contact), which is what the thesis's grids show on their diagonal.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceClosureGrids {
    n: usize,
    bits: Vec<u64>,
}

impl ForceClosureGrids {
    /// Decides every triple of `boundary` under `friction`: the certified filter of
    /// [`crate::filter`] on the triples of distinct samples, the exact test on those it leaves
    /// and on repeated samples: the same bits as the exact test on every triple (the peer of
    /// `tests/fast_paths.rs` and the benchmark), several times faster.
    pub fn compute(boundary: &Boundary, friction: &Friction) -> Result<Self, PlannerError> {
        let mut grids = Self::empty(boundary)?;
        let (pts, dirs) = (boundary.points_m(), directions(boundary, friction));
        let n = grids.n;
        let margin = Margin::for_samples(pts, boundary.centre_m(), boundary.radius_m());
        let Some(margin) = margin else {
            grids.fill_exact(pts, &dirs);
            return Ok(grids);
        };
        let wrenches = Wrenches::new(pts, &dirs, boundary.centre_m(), boundary.radius_m(), margin);
        // The third samples a plane through the pair's wrenches rejects, by offset from `b + 1`.
        let mut rejected = vec![false; n];
        for a in 0..n {
            // One sample three times: never force closure, by the exact test.
            if triple_is_force_closure(pts, &dirs, [a, a, a]) {
                grids.set_all_orders(a, a, a);
            }
            for b in (a + 1)..n {
                let pair = wrenches.pair(a, b);
                // (a, a, b) and (a, b, b): the same two distinct contacts decide both.
                let closure = match wrenches.decide_pair(&pair) {
                    Some(v) => v,
                    None => triple_is_force_closure(pts, &dirs, [a, a, b]),
                };
                if closure {
                    grids.set_all_orders(a, a, b);
                    grids.set_all_orders(a, b, b);
                }
                let row = &mut rejected[..n - b - 1];
                row.fill(false);
                wrenches.reject_by_pair_planes(&pair, b + 1, row);
                for (c, _) in ((b + 1)..n).zip(row.iter()).filter(|(_, r)| !**r) {
                    let closure = match wrenches.decide(&pair, c) {
                        Some(v) => v,
                        None => triple_is_force_closure(pts, &dirs, [a, b, c]),
                    };
                    if closure {
                        grids.set_all_orders(a, b, c);
                    }
                }
            }
        }
        Ok(grids)
    }

    /// No bit set yet.
    fn empty(boundary: &Boundary) -> Result<Self, PlannerError> {
        let n = boundary.len();
        if n > MAX_GRID_POINTS {
            return Err(PlannerError::TooManyPoints {
                points: n,
                max: MAX_GRID_POINTS,
            });
        }
        Ok(Self {
            n,
            bits: vec![0u64; (n * n * n).div_ceil(64)],
        })
    }

    /// Every unordered triple by the exact test (no certified margin for this boundary).
    fn fill_exact(&mut self, pts: &[[f64; 2]], dirs: &[[[f64; 2]; 2]]) {
        let n = self.n;
        for a in 0..n {
            for b in a..n {
                for c in b..n {
                    if triple_is_force_closure(pts, dirs, [a, b, c]) {
                        self.set_all_orders(a, b, c);
                    }
                }
            }
        }
    }

    /// The number of boundary points `N`.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True for an empty boundary (never, for a valid one).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Is `(p_i, p_j, p_k)` a force-closure grasp? False for indices out of range.
    pub fn is_force_closure(&self, i: usize, j: usize, k: usize) -> bool {
        if i >= self.n || j >= self.n || k >= self.n {
            return false;
        }
        self.bit(self.index(i, j, k))
    }

    /// The grid `I_k` row-major (`cell (i, j)` at `i * N + j`), or `None` when `k` is out of
    /// range.
    pub fn grid(&self, k: usize) -> Option<Vec<bool>> {
        if k >= self.n {
            return None;
        }
        let mut out = Vec::with_capacity(self.n * self.n);
        for i in 0..self.n {
            for j in 0..self.n {
                out.push(self.bit(self.index(i, j, k)));
            }
        }
        Some(out)
    }

    /// How many ordered triples are force closure.
    pub fn count(&self) -> usize {
        self.bits.iter().map(|w| w.count_ones() as usize).sum()
    }

    pub(crate) fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (i * self.n + j) * self.n + k
    }

    pub(crate) fn bit(&self, idx: usize) -> bool {
        self.bits
            .get(idx / 64)
            .is_some_and(|w| (w >> (idx % 64)) & 1 == 1)
    }

    pub(crate) fn words(&self) -> &[u64] {
        &self.bits
    }

    fn set(&mut self, idx: usize) {
        if let Some(w) = self.bits.get_mut(idx / 64) {
            *w |= 1u64 << (idx % 64);
        }
    }

    fn set_all_orders(&mut self, a: usize, b: usize, c: usize) {
        for (i, j, k) in [
            (a, b, c),
            (a, c, b),
            (b, a, c),
            (b, c, a),
            (c, a, b),
            (c, b, a),
        ] {
            let idx = self.index(i, j, k);
            self.set(idx);
        }
    }
}

/// The primitive directions of every sample.
fn directions(boundary: &Boundary, friction: &Friction) -> Vec<Directions> {
    boundary
        .normals_rad()
        .iter()
        .map(|t| friction.primitive_directions(*t))
        .collect()
}

/// The exact three-contact test on boundary samples, with the primitive directions precomputed.
/// Repeated indices count once (the distinct contacts decide).
fn triple_is_force_closure(pts: &[[f64; 2]], dirs: &[[[f64; 2]; 2]], idx: [usize; 3]) -> bool {
    let mut distinct = [0usize; 3];
    let mut m = 0;
    for &i in &idx {
        if !distinct[..m].contains(&i) {
            distinct[m] = i;
            m += 1;
        }
    }
    let used = &distinct[..m];
    if m < 2 {
        return false;
    }
    let (mut cx, mut cy) = (0.0, 0.0);
    for &i in used {
        cx += pts[i][0];
        cy += pts[i][1];
    }
    cx /= m as f64;
    cy /= m as f64;
    let extent = used
        .iter()
        .map(|&i| (pts[i][0] - cx).hypot(pts[i][1] - cy))
        .fold(0.0, f64::max);
    let inv_len = if extent > 0.0 { 1.0 / extent } else { 1.0 };
    let mut w = [[0.0; 3]; 6];
    for (slot, &i) in used.iter().enumerate() {
        let r = [pts[i][0] - cx, pts[i][1] - cy];
        for (e, f) in dirs[i].iter().enumerate() {
            w[2 * slot + e] = [f[0], f[1], (r[0] * f[1] - r[1] * f[0]) * inv_len];
        }
    }
    positively_spans_r3(&w[..2 * m])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closure::force_closure;

    #[test]
    fn grids_agree_with_the_contact_test_and_are_symmetric() {
        let b = Boundary::ellipse(1.0, 3.0, 16).expect("ellipse");
        let f = Friction::new(0.3).expect("mu");
        let g = ForceClosureGrids::compute(&b, &f).expect("grids");
        let n = b.len();
        let mut any = false;
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let mut cs = vec![];
                    for idx in [i, j, k] {
                        let c = b.contact(idx).expect("in range");
                        if !cs.contains(&c) {
                            cs.push(c);
                        }
                    }
                    let expected = force_closure(&cs, &f);
                    assert_eq!(g.is_force_closure(i, j, k), expected, "{i} {j} {k}");
                    assert_eq!(g.is_force_closure(i, j, k), g.is_force_closure(j, i, k));
                    any |= expected;
                }
            }
        }
        assert!(any);
        assert!(!g.is_force_closure(n, 0, 1));
        let grid = g.grid(3).expect("grid");
        assert_eq!(grid.len(), n * n);
        assert!(g.grid(n).is_none());
        assert!(g.count() > 0 && g.count() < n * n * n);
    }
}
