//! The object's boundary for contact queries: a simple polygon kept counter-clockwise and
//! relative to its centroid, with where a closing axis (a line) enters it.
//!
//! A finger's tip lies on its closing axis `o + lambda d` at `lambda = s`. The line crosses
//! the boundary at entries (where it goes from outside to inside, `d . n_out < 0`) and exits,
//! which alternate along the line. The tip is inside the object exactly when the last crossing
//! before `s` is an entry; that entry is the surface the finger presses, and `s - lambda_entry`
//! its penetration along the axis. This is right for concave shapes as well, as long as the
//! tip does not pierce through a part thinner than its penetration. The rest of the finger's
//! body is not tested against the object.
//!
//! On a convex polygon a line has at most one entry and one exit, so once they are known
//! ([`AxisHint`]) the next query, with the object a sub-step further, only checks that the
//! same two edges are still crossed, and scans the whole boundary only when they are not:
//! the answer is the same, bit for bit, and the cost no longer grows with the vertex count.

use super::error::GraspError;
use super::pose::{cross, dot, norm, perp, sub, Vec2};

/// Where a line crosses one edge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Crossing {
    /// The line parameter of the crossing, m.
    pub(crate) lambda_m: f64,
    /// The edge crossed (from vertex `edge` to `edge + 1`).
    pub(crate) edge: usize,
}

/// The nearest point of the boundary to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BoundaryPoint {
    /// Distance from the query point, m.
    pub(crate) distance_m: f64,
    /// The edge it lies on.
    pub(crate) edge: usize,
}

/// The edges where a line last entered and left a convex polygon.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct AxisHint {
    edges: Option<(usize, usize)>,
}

/// A simple polygon, counter-clockwise, in a frame at its centroid.
#[derive(Debug, Clone)]
pub(crate) struct Polygon {
    /// Vertices, closed: the first is repeated at the end.
    vertices: Vec<Vec2>,
    /// Unit tangent of each edge (counter-clockwise); the inward normal is `perp(tangent)`.
    tangents: Vec<Vec2>,
    /// Largest distance of a vertex from the centroid, m.
    radius_m: f64,
    /// Every turn is to the left (collinear allowed) and they add up to one revolution.
    convex: bool,
}

impl Polygon {
    /// The polygon `vertices_m` (either orientation), re-expressed relative to `centroid_m`
    /// (same axes). Repeated consecutive vertices are dropped.
    pub(crate) fn new(vertices_m: &[Vec2], centroid_m: Vec2) -> Result<Self, GraspError> {
        let mut vertices: Vec<Vec2> = Vec::with_capacity(vertices_m.len() + 1);
        for v in vertices_m {
            let v = sub(*v, centroid_m);
            if vertices.last() != Some(&v) {
                vertices.push(v);
            }
        }
        while vertices.len() > 1 && vertices.first() == vertices.last() {
            vertices.pop();
        }
        if vertices.len() < 3 {
            return Err(GraspError::InvalidPolygon {
                reason: "needs at least 3 distinct vertices",
            });
        }
        let n = vertices.len();
        let twice_area: f64 = (0..n)
            .map(|i| cross(vertices[i], vertices[(i + 1) % n]))
            .sum();
        if twice_area < 0.0 {
            vertices.reverse();
        }
        vertices.push(vertices[0]);
        let tangents: Vec<Vec2> = vertices
            .windows(2)
            .map(|w| {
                let e = sub(w[1], w[0]);
                let l = norm(e);
                [e[0] / l, e[1] / l]
            })
            .collect();
        let radius_m = vertices.iter().map(|v| norm(*v)).fold(0.0, f64::max);
        let convex = is_convex(&tangents);
        Ok(Self {
            vertices,
            tangents,
            radius_m,
            convex,
        })
    }

    /// Largest distance of a vertex from the centroid, m.
    pub(crate) fn radius_m(&self) -> f64 {
        self.radius_m
    }

    /// Unit tangent of `edge`, counter-clockwise.
    pub(crate) fn tangent(&self, edge: usize) -> Vec2 {
        self.tangents[edge]
    }

    /// Unit inward normal of `edge`.
    pub(crate) fn inward_normal(&self, edge: usize) -> Vec2 {
        perp(self.tangents[edge])
    }

    /// The entry the tip at `o + s d` presses (`d` unit), if the tip is inside the polygon.
    pub(crate) fn pressed_entry(&self, o: Vec2, d: Vec2, s: f64) -> Option<Crossing> {
        let c0 = cross(d, o);
        let mut entry = Crossing {
            lambda_m: f64::NEG_INFINITY,
            edge: 0,
        };
        let mut exit = f64::NEG_INFINITY;
        let mut side_prev = cross(d, self.vertices[0]) - c0;
        // The hot loop: a side test per vertex; crossings (two on a convex shape) are rare.
        for (k, w) in self.vertices.windows(2).enumerate() {
            let side = cross(d, w[1]) - c0;
            if (side_prev > 0.0) != (side > 0.0) {
                let lambda = crossing_lambda(w[0], w[1], o, d, side_prev, side);
                if lambda <= s {
                    if side_prev > 0.0 {
                        if lambda > entry.lambda_m {
                            entry = Crossing {
                                lambda_m: lambda,
                                edge: k,
                            };
                        }
                    } else if lambda > exit {
                        exit = lambda;
                    }
                }
            }
            side_prev = side;
        }
        (entry.lambda_m > exit).then_some(entry)
    }

    /// [`Self::pressed_entry`], with the edges found last time for this axis as a hint (used on
    /// convex polygons only); returns the hint for next time.
    pub(crate) fn pressed_entry_hinted(
        &self,
        o: Vec2,
        d: Vec2,
        s: f64,
        hint: AxisHint,
    ) -> (Option<Crossing>, AxisHint) {
        if !self.convex {
            return (self.pressed_entry(o, d, s), AxisHint::default());
        }
        let c0 = cross(d, o);
        let v = &self.vertices;
        let side = |k: usize| cross(d, v[k]) - c0;
        let still_crossed = |(entry, exit): (usize, usize)| {
            side(entry) > 0.0 && side(entry + 1) <= 0.0 && side(exit) <= 0.0 && side(exit + 1) > 0.0
        };
        let edges = match hint.edges {
            Some(edges) if still_crossed(edges) => edges,
            _ => match self.convex_crossings(c0, d) {
                Some(edges) => edges,
                None => return (None, AxisHint::default()),
            },
        };
        let (ke, kx) = edges;
        let entry = crossing_lambda(v[ke], v[ke + 1], o, d, side(ke), side(ke + 1));
        let exit = crossing_lambda(v[kx], v[kx + 1], o, d, side(kx), side(kx + 1));
        // The general rule with one entry and one exit: the last crossing up to s is an entry.
        let inside = entry <= s && !(exit <= s && exit >= entry);
        let hit = inside.then_some(Crossing {
            lambda_m: entry,
            edge: ke,
        });
        (hit, AxisHint { edges: Some(edges) })
    }

    /// The entry and exit edges of a line on a convex polygon, `c0 = cross(d, o)`.
    fn convex_crossings(&self, c0: f64, d: Vec2) -> Option<(usize, usize)> {
        let (mut entry, mut exit) = (None, None);
        let mut positive_prev = cross(d, self.vertices[0]) > c0;
        for (k, w) in self.vertices.windows(2).enumerate() {
            let positive = cross(d, w[1]) > c0;
            if positive_prev != positive {
                if positive_prev {
                    entry = Some(k);
                } else {
                    exit = Some(k);
                }
            }
            positive_prev = positive;
        }
        entry.zip(exit)
    }

    /// The entry of the line `o + lambda d` (`d` unit) nearest to `lambda_m`, if it enters.
    pub(crate) fn nearest_entry(&self, o: Vec2, d: Vec2, lambda_m: f64) -> Option<Crossing> {
        let c0 = cross(d, o);
        let v = &self.vertices;
        let mut best: Option<Crossing> = None;
        for k in 0..self.tangents.len() {
            let side_a = cross(d, v[k]) - c0;
            let side_b = cross(d, v[k + 1]) - c0;
            if side_a > 0.0 && side_b <= 0.0 {
                let lambda = crossing_lambda(v[k], v[k + 1], o, d, side_a, side_b);
                if best.is_none_or(|b| (lambda - lambda_m).abs() < (b.lambda_m - lambda_m).abs()) {
                    best = Some(Crossing {
                        lambda_m: lambda,
                        edge: k,
                    });
                }
            }
        }
        best
    }

    /// The boundary point nearest to `p`.
    pub(crate) fn closest_boundary_point(&self, p: Vec2) -> BoundaryPoint {
        let mut best = BoundaryPoint {
            distance_m: f64::INFINITY,
            edge: 0,
        };
        for (k, w) in self.vertices.windows(2).enumerate() {
            let e = sub(w[1], w[0]);
            let t = (dot(sub(p, w[0]), e) / dot(e, e)).clamp(0.0, 1.0);
            let q = [w[0][0] + t * e[0], w[0][1] + t * e[1]];
            let d = norm(sub(p, q));
            if d < best.distance_m {
                best = BoundaryPoint {
                    distance_m: d,
                    edge: k,
                };
            }
        }
        best
    }
}

/// Whether the closed polygon with these unit edge tangents turns left (or goes straight) at
/// every vertex and once around in all.
fn is_convex(tangents: &[Vec2]) -> bool {
    let n = tangents.len();
    let mut turning = 0.0;
    for k in 0..n {
        let (a, b) = (tangents[k], tangents[(k + 1) % n]);
        let turn = cross(a, b).atan2(dot(a, b));
        if turn < -1e-12 {
            return false;
        }
        turning += turn;
    }
    (turning - 2.0 * std::f64::consts::PI).abs() < 1e-6
}

/// The parameter where the line `o + lambda d` crosses the edge `a -> b`, given the signed
/// sides `cross(d, a - o)` and `cross(d, b - o)` (of opposite signs).
fn crossing_lambda(a: Vec2, b: Vec2, o: Vec2, d: Vec2, side_a: f64, side_b: f64) -> f64 {
    let mu = side_a / (side_a - side_b);
    dot(sub(a, o), d) + mu * dot(sub(b, a), d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Polygon {
        // Clockwise on purpose: the polygon reorients itself.
        Polygon::new(
            &[[-1.0, -1.0], [-1.0, 1.0], [1.0, 1.0], [1.0, -1.0]],
            [0.0, 0.0],
        )
        .expect("square")
    }

    #[test]
    fn an_axis_presses_the_surface_it_entered() {
        let p = square();
        let (o, d) = ([-5.0, 0.25], [1.0, 0.0]);
        assert_eq!(p.pressed_entry(o, d, 3.9), None, "still outside");
        let e = p.pressed_entry(o, d, 4.1).expect("inside");
        assert!((e.lambda_m - 4.0).abs() < 1e-15);
        let n = p.inward_normal(e.edge);
        assert!((n[0] - 1.0).abs() < 1e-15 && n[1].abs() < 1e-15, "{n:?}");
        assert_eq!(p.pressed_entry(o, d, 6.1), None, "pierced through");
        assert_eq!(p.pressed_entry([-5.0, 1.5], d, 4.1), None, "axis misses");
        let near = p.nearest_entry(o, d, 0.0).expect("enters");
        assert_eq!(near.edge, e.edge);
    }

    #[test]
    fn a_concave_shape_is_entered_at_the_right_surface() {
        // A "U": the axis along y = 0.5 enters the left arm, leaves it, crosses the gap,
        // enters the right arm.
        let u = Polygon::new(
            &[
                [0.0, 0.0],
                [3.0, 0.0],
                [3.0, 1.0],
                [2.0, 1.0],
                [2.0, 0.2],
                [1.0, 0.2],
                [1.0, 1.0],
                [0.0, 1.0],
            ],
            [0.0, 0.0],
        )
        .expect("u");
        let (o, d) = ([-1.0, 0.5], [1.0, 0.0]);
        assert!((u.pressed_entry(o, d, 1.5).expect("left arm").lambda_m - 1.0).abs() < 1e-12);
        assert_eq!(u.pressed_entry(o, d, 2.5), None, "in the gap");
        assert!((u.pressed_entry(o, d, 3.5).expect("right arm").lambda_m - 3.0).abs() < 1e-12);
    }

    #[test]
    fn the_hinted_query_answers_like_the_full_scan() {
        let n = 64;
        let ellipse: Vec<Vec2> = (0..n)
            .map(|k| {
                let t = 2.0 * std::f64::consts::PI * (k as f64 + 0.5) / n as f64;
                [0.02 * t.cos(), 0.06 * t.sin()]
            })
            .collect();
        let p = Polygon::new(&ellipse, [0.0, 0.0]).expect("ellipse");
        assert!(p.convex);
        let mut hint = AxisHint::default();
        let mut full_scans = 0;
        // An axis sweeping across the ellipse and its tip moving in and out.
        for i in 0..2000 {
            let x = i as f64;
            let o = [-0.05, -0.07 + 7e-5 * x];
            let d = [(1e-4 * x).cos(), (1e-4 * x).sin()];
            let s = 0.03 + 0.02 * (1e-2 * x).sin();
            let before = hint;
            let (hit, next) = p.pressed_entry_hinted(o, d, s, hint);
            assert_eq!(hit, p.pressed_entry(o, d, s), "at step {i}");
            if next != before {
                full_scans += 1;
            }
            hint = next;
        }
        assert!(full_scans < 100, "{full_scans} full scans");
        // A concave shape is always scanned in full.
        let u = Polygon::new(
            &[[0.0, 0.0], [3.0, 0.0], [3.0, 1.0], [2.0, 0.2], [1.0, 1.0]],
            [0.0, 0.0],
        )
        .expect("u");
        assert!(!u.convex);
        assert!(square().convex);
    }

    #[test]
    fn the_closest_boundary_point_is_found() {
        let p = square();
        let b = p.closest_boundary_point([0.2, 1.3]);
        assert!((b.distance_m - 0.3).abs() < 1e-15);
        let n = p.inward_normal(b.edge);
        assert!(n[1] < -0.99, "top edge, inward is down: {n:?}");
        assert!((p.radius_m() - 2f64.sqrt()).abs() < 1e-15);
        assert_eq!(p.tangents.len(), 4);
    }
}
