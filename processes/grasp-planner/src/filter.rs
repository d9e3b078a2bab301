//! A certified filter in front of the exact three-contact test of the grids: it decides most
//! triples of distinct samples from precomputed per-sample wrenches and gives up (the caller
//! runs the exact test) on the few it cannot certify, so the grids it helps build are bit for
//! bit those of the exact test alone.
//!
//! Why it can. The exact test ([`crate::closure::positively_spans_r3`]) looks at the plane
//! through every pair `(w_a, w_b)` of the six primitive wrenches and asks whether the four
//! others lie strictly on both sides: the sign of `d = (w_a x w_b) . w_m = det(w_a, w_b, w_m)`
//! against a tolerance. It takes torques about the triple's centroid divided by its extent
//! `L`; a determinant is unchanged (in exact arithmetic) when the torque row gains a linear
//! combination of the force rows, which is all a change of reference point does, and scales
//! with `1 / L`. So with torques taken once per sample about the boundary's centre and divided
//! by its radius `R`, `det_exact = (R / L) det_here`, with `R / L >= 1/2` (every sample is
//! within `R` of the centre, so `L <= 2 R`). A determinant computed here beyond [`Margin`]
//! therefore has the same sign in the exact test, beyond its tolerance, whatever the rounding
//! of either computation; the twenty determinants of a triple come from six per-sample
//! wrenches and the cross products of a pair, so a triple costs sixteen dot products.
//!
//! From the determinants that are clear: a plane whose four others are all clearly on one
//! side makes the exact test answer false; when every plane has others clearly on both sides
//! it answers true; anything else is left to the exact test.
//!
//! Most triples are not force closure, and for most of those one of the six planes through
//! two wrenches of the pair `(a, b)` shows it (the plane through the two wrenches of one
//! contact: the forces' moments about that contact; through one of each: about the
//! intersection of their lines, thesis Prop. 1.3.1 b). Such a plane depends on the pair
//! alone, so for a fixed pair it is tested against every third sample in one branch-free
//! sweep over the wrenches stored by column ([`Wrenches::reject_by_pair_planes`]: 81% of the
//! triples at N = 200); the triples it leaves, mostly force closure, get all sixteen
//! determinants ([`Wrenches::decide`]).

use crate::closure::SIDE_TOL;

/// The 15 planes through two of the six wrenches (slots `a0 a1 b0 b1 c0 c1` = `0..6`): for
/// each, the determinant indices of its four other wrenches with even orientation and with odd
/// orientation (as masks over the 20 sorted triples of [`DET_TRIPLES`]).
const PLANES: [(u32, u32); 15] = plane_masks::<6, 15>();

/// The same for two contacts (slots `a0 a1 b0 b1`): 6 planes, two others each, among the
/// first four determinants.
const PAIR_PLANES: [(u32, u32); 6] = plane_masks::<4, 6>();

/// The planes of [`PLANES`] through two of the pair's wrenches (slots `0..4`), each with its
/// normal's index in [`Pair::normals`] (the same dot products as [`Wrenches::decide`]): their
/// two determinants with the third sample's wrenches are even (its slots come last).
const PAIR_ONLY_PLANES: [(usize, usize); 6] = [(0, 0), (1, 2), (2, 3), (5, 4), (6, 5), (9, 1)];

/// The 20 triples `x < y < z` of slots, in the order of [`Wrenches::dets`].
const DET_TRIPLES: [[usize; 3]; 20] = [
    [0, 1, 2],
    [0, 1, 3],
    [0, 2, 3],
    [1, 2, 3],
    [0, 1, 4],
    [0, 1, 5],
    [0, 2, 4],
    [0, 2, 5],
    [0, 3, 4],
    [0, 3, 5],
    [0, 4, 5],
    [1, 2, 4],
    [1, 2, 5],
    [1, 3, 4],
    [1, 3, 5],
    [1, 4, 5],
    [2, 3, 4],
    [2, 3, 5],
    [2, 4, 5],
    [3, 4, 5],
];

const fn det_index(x: usize, y: usize, z: usize) -> usize {
    let mut i = 0;
    while i < DET_TRIPLES.len() {
        let t = DET_TRIPLES[i];
        if t[0] == x && t[1] == y && t[2] == z {
            return i;
        }
        i += 1;
    }
    usize::MAX
}

const fn plane_masks<const SLOTS: usize, const PLANES: usize>() -> [(u32, u32); PLANES] {
    let mut out = [(0u32, 0u32); PLANES];
    let mut slot = 0;
    let mut p = 0;
    while p < SLOTS {
        let mut q = p + 1;
        while q < SLOTS {
            let (mut even, mut odd) = (0u32, 0u32);
            let mut m = 0;
            while m < SLOTS {
                if m != p && m != q {
                    // det(p, q, m) against the sorted triple: (p, q, m) and (m, p, q) are
                    // even permutations of it, (p, m, q) is odd.
                    if m > q {
                        even |= 1 << det_index(p, q, m);
                    } else if m < p {
                        even |= 1 << det_index(m, p, q);
                    } else {
                        odd |= 1 << det_index(p, m, q);
                    }
                }
                m += 1;
            }
            out[slot] = (even, odd);
            slot += 1;
            q += 1;
        }
        p += 1;
    }
    out
}

/// How far from zero a determinant computed here must be for its sign, and its being beyond
/// the exact test's tolerance, to be certain there.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Margin(f64);

impl Margin {
    /// The margin for a boundary: `None` when none is useful (coincident samples, extreme
    /// coordinates), and the exact test decides every triple.
    ///
    /// Bounds, with `eps` the unit roundoff, `P` the largest coordinate (samples and centre),
    /// `R` the radius and `d` the smallest distance between two samples: a torque here is off
    /// by at most `8 eps (P / R + 1)`, one of the exact test's (about its centroid, over its
    /// extent `L >= d / 2`) by `12 eps (2 P / d + 1)`; a determinant by at most 16 times its
    /// inputs' error; the exact test's threshold `SIDE_TOL |w_a x w_b| |w_m|` is below
    /// `3 SIDE_TOL` (unit forces, torques at most 1). The margin is four times the sum.
    pub(crate) fn for_samples(pts: &[[f64; 2]], centre: [f64; 2], radius: f64) -> Option<Self> {
        let eps = f64::EPSILON;
        let largest = pts
            .iter()
            .flatten()
            .chain(&centre)
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let mut closest2 = f64::INFINITY;
        for (i, p) in pts.iter().enumerate() {
            for q in &pts[i + 1..] {
                let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
                closest2 = closest2.min(dx * dx + dy * dy);
            }
        }
        let closest = closest2.sqrt();
        if !(closest > 0.0 && radius > 0.0 && largest.is_finite()) {
            return None;
        }
        let here = 16.0 * 8.0 * eps * (largest / radius + 1.0);
        let exact = 16.0 * 12.0 * eps * (2.0 * largest / closest + 1.0);
        let margin = 4.0 * (here + 2.0 * (3.0 * SIDE_TOL + exact));
        (margin.is_finite() && margin < 1e-4).then_some(Self(margin))
    }
}

/// The primitive wrenches of every sample with torques about the boundary's centre over its
/// radius, and the cross product of each sample's pair.
pub(crate) struct Wrenches {
    w: Vec<[[f64; 3]; 2]>,
    own: Vec<[f64; 3]>,
    /// The same wrenches by column, `columns[e][axis][sample]`, for sweeps over the samples.
    columns: [[Vec<f64>; 3]; 2],
    margin: f64,
}

/// What the cross products of a fixed pair of samples `(a, b)` give every third.
pub(crate) struct Pair {
    /// `w_a0 x w_a1`, `w_b0 x w_b1`, `w_ai x w_bj` (`i, j` in `0, 1`).
    normals: [[f64; 3]; 6],
    /// `w_a0, w_a1, w_b0, w_b1`.
    wa: [[f64; 3]; 4],
    /// Sign bits of the four determinants of the pair alone (indices 0..4).
    pos: u32,
    neg: u32,
}

impl Wrenches {
    pub(crate) fn new(
        pts: &[[f64; 2]],
        dirs: &[[[f64; 2]; 2]],
        centre: [f64; 2],
        radius: f64,
        margin: Margin,
    ) -> Self {
        let w: Vec<[[f64; 3]; 2]> = pts
            .iter()
            .zip(dirs)
            .map(|(p, d)| {
                let r = [p[0] - centre[0], p[1] - centre[1]];
                d.map(|f| [f[0], f[1], (r[0] * f[1] - r[1] * f[0]) / radius])
            })
            .collect();
        let own = w.iter().map(|[u, v]| cross3(*u, *v)).collect();
        let column = |e: usize, axis: usize| w.iter().map(|s| s[e][axis]).collect();
        let columns = [0, 1].map(|e| [0, 1, 2].map(|axis| column(e, axis)));
        Self {
            w,
            own,
            columns,
            margin: margin.0,
        }
    }

    /// The pair `(a, b)`, both in range.
    pub(crate) fn pair(&self, a: usize, b: usize) -> Pair {
        let (wa, wb) = (self.w[a], self.w[b]);
        let (xa, xb) = (self.own[a], self.own[b]);
        let dets = [
            dot3(xa, wb[0]),
            dot3(xa, wb[1]),
            dot3(wa[0], xb),
            dot3(wa[1], xb),
        ];
        let (mut pos, mut neg) = (0, 0);
        for (i, d) in dets.iter().enumerate() {
            pos |= u32::from(*d > self.margin) << i;
            neg |= u32::from(*d < -self.margin) << i;
        }
        Pair {
            normals: [
                xa,
                xb,
                cross3(wa[0], wb[0]),
                cross3(wa[0], wb[1]),
                cross3(wa[1], wb[0]),
                cross3(wa[1], wb[1]),
            ],
            wa: [wa[0], wa[1], wb[0], wb[1]],
            pos,
            neg,
        }
    }

    /// Marks `rejected[c - from]` for every sample `c >= from` whose two wrenches lie clearly
    /// on the side of a plane through two of the pair's wrenches where the pair's two others
    /// lie: that plane has all four others clearly on one side, so [`Self::decide`] (and the
    /// exact test) answer false for `(a, b, c)`. One sweep per such plane over the samples by
    /// column (two dot products and two comparisons per sample, no branch), instead of the
    /// planes one triple at a time.
    pub(crate) fn reject_by_pair_planes(&self, pair: &Pair, from: usize, rejected: &mut [bool]) {
        let [x0, y0, z0] = &self.columns[0];
        let [x1, y1, z1] = &self.columns[1];
        let n = x0.len();
        let from = from.min(n);
        let len = (n - from).min(rejected.len());
        let (x0, y0, z0) = (
            &x0[from..from + len],
            &y0[from..from + len],
            &z0[from..from + len],
        );
        let (x1, y1, z1) = (
            &x1[from..from + len],
            &y1[from..from + len],
            &z1[from..from + len],
        );
        let rejected = &mut rejected[..len];
        // The normals of the planes that can reject, turned so that rejecting means both
        // determinants above the margin (negating a normal is exact: the same determinants
        // with the opposite sign).
        let mut normals = [[0.0f64; 3]; 6];
        let mut active = 0;
        for &(plane, normal) in &PAIR_ONLY_PLANES {
            let (even, odd) = PLANES[plane];
            let (pe, po) = (even & 0xF, odd & 0xF);
            let others = pe | po;
            let above = (pair.pos & pe) | (pair.neg & po);
            let below = (pair.neg & pe) | (pair.pos & po);
            let sign = if above == others {
                1.0
            } else if below == others {
                -1.0
            } else {
                continue;
            };
            let z = pair.normals[normal];
            normals[active] = [sign * z[0], sign * z[1], sign * z[2]];
            active += 1;
        }
        let m = self.margin;
        for z in &normals[..active] {
            for i in 0..len {
                let d0 = z[0] * x0[i] + z[1] * y0[i] + z[2] * z0[i];
                let d1 = z[0] * x1[i] + z[1] * y1[i] + z[2] * z1[i];
                rejected[i] |= (d0 > m) & (d1 > m);
            }
        }
    }

    /// The verdict of the exact test on the two distinct contacts `a`, `b` of `pair` (the
    /// triples `(a, a, b)` and `(a, b, b)`) when its four determinants certify it.
    pub(crate) fn decide_pair(&self, pair: &Pair) -> Option<bool> {
        verdict(&PAIR_PLANES, pair.pos, pair.neg)
    }

    /// The verdict of the exact test on `(a, b, c)` (distinct samples, `pair` built for `a`
    /// and `b`) when the determinants certify it, `None` otherwise. Called on the third
    /// samples [`Self::reject_by_pair_planes`] leaves, most of which are force closure: all
    /// sixteen determinants at once.
    #[inline]
    pub(crate) fn decide(&self, pair: &Pair, c: usize) -> Option<bool> {
        let [c0, c1] = self.w[c];
        let xc = self.own[c];
        let [xa, xb, z00, z01, z10, z11] = pair.normals;
        // In the order of DET_TRIPLES from index 4.
        let dets = [
            dot3(xa, c0),
            dot3(xa, c1),
            dot3(z00, c0),
            dot3(z00, c1),
            dot3(z01, c0),
            dot3(z01, c1),
            dot3(pair.wa[0], xc),
            dot3(z10, c0),
            dot3(z10, c1),
            dot3(z11, c0),
            dot3(z11, c1),
            dot3(pair.wa[1], xc),
            dot3(xb, c0),
            dot3(xb, c1),
            dot3(pair.wa[2], xc),
            dot3(pair.wa[3], xc),
        ];
        let (mut pos, mut neg) = (pair.pos, pair.neg);
        for (i, d) in dets.iter().enumerate() {
            pos |= u32::from(*d > self.margin) << (i + 4);
            neg |= u32::from(*d < -self.margin) << (i + 4);
        }
        let mut all_split = true;
        for &(even, odd) in &PLANES {
            if rejects(even, odd, pos, neg) {
                return Some(false);
            }
            all_split &= splits(even, odd, pos, neg);
        }
        all_split.then_some(true)
    }
}

/// The plane has all four (or two) others clearly on one side.
#[inline]
fn rejects(even: u32, odd: u32, pos: u32, neg: u32) -> bool {
    let above = (pos & even) | (neg & odd);
    let below = (neg & even) | (pos & odd);
    let all = even | odd;
    above == all || below == all
}

/// The plane has others clearly on both sides.
#[inline]
fn splits(even: u32, odd: u32, pos: u32, neg: u32) -> bool {
    let above = (pos & even) | (neg & odd);
    let below = (neg & even) | (pos & odd);
    above != 0 && below != 0
}

/// From the clear signs (`pos`, `neg`: bits over the determinants): false when a plane has
/// all its others clearly on one side, true when every plane has others clearly on both.
fn verdict(planes: &[(u32, u32)], pos: u32, neg: u32) -> Option<bool> {
    let mut all_split = true;
    for &(even, odd) in planes {
        if rejects(even, odd, pos, neg) {
            return Some(false);
        }
        all_split &= splits(even, odd, pos, neg);
    }
    all_split.then_some(true)
}

fn cross3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_plane_has_four_others_and_every_triple_is_indexed() {
        for t in DET_TRIPLES {
            assert_eq!(DET_TRIPLES[det_index(t[0], t[1], t[2])], t);
        }
        for (even, odd) in PLANES {
            assert_eq!(even & odd, 0);
            assert_eq!((even | odd).count_ones(), 4);
        }
        // The pair-only planes and the determinants `decide` computes from their normals.
        let dets_of_normal = [[4, 5], [16, 17], [6, 7], [8, 9], [11, 12], [13, 14]];
        for (plane, normal) in PAIR_ONLY_PLANES {
            let (even, odd) = PLANES[plane];
            let [d0, d1] = dets_of_normal[normal];
            assert_eq!(even & !0xF, (1 << d0) | (1 << d1), "plane {plane}");
            assert_eq!(odd & !0xF, 0, "plane {plane}");
        }
        for (even, odd) in PAIR_PLANES {
            assert_eq!(even & odd, 0);
            assert_eq!((even | odd).count_ones(), 2);
            assert!((even | odd) < 16);
        }
    }
}
