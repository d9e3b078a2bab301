//! Uniform grid over the segments of a closed contour: the exact closest point on the
//! contour (with its arc length) that the active contour's matching step asks for every
//! reference point.

use dexpipe_world::geometry::point::{dot, norm_squared, sub};

use super::Point;

#[derive(Debug, Clone, Copy, Default)]
struct Segment {
    start_px: Point,
    dir_px: Point,
    inv_len2: f64,
    len_px: f64,
    arc0_px: f64,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Hit {
    pub(super) point_px: Point,
    pub(super) dist2_px2: f64,
    pub(super) arc_px: f64,
}

/// Uniform grid hash of the segments of a closed polyline; rebuilt once per frame into
/// reused buffers. Each segment is binned by its midpoint (one cell per segment); a query
/// widens the search by half the longest segment to stay exact.
#[derive(Debug, Clone, Default)]
pub(super) struct SegmentGrid {
    min_px: Point,
    cell_px: f64,
    inv_cell: f64,
    nx: usize,
    ny: usize,
    pub(super) perimeter_px: f64,
    /// Half the longest segment: a segment's points lie this close to its midpoint.
    slack_px: f64,
    /// Segments in contour order.
    segments: Vec<Segment>,
    /// Cell of each segment's midpoint.
    cell_of: Vec<usize>,
    /// `cell_start[c] .. cell_start[c + 1]` indexes `binned` for cell `c`.
    cell_start: Vec<usize>,
    /// Segments sorted by cell.
    binned: Vec<Segment>,
}

impl SegmentGrid {
    /// Cell size relative to `sqrt(bounding-box area / segment count)`.
    const CELL_FACTOR: f64 = 1.5;

    /// Builds the grid. `contour` must have been validated (>= 3 finite, in-range points).
    pub(super) fn build(&mut self, contour: &[Point]) {
        let n = contour.len();
        self.segments.clear();
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        let mut arc = 0.0;
        let mut max_len: f64 = 0.0;
        let next = contour.iter().cycle().skip(1);
        for (a, b) in contour.iter().zip(next) {
            let d = sub(*b, *a);
            let l2 = norm_squared(d);
            let len = l2.sqrt();
            self.segments.push(Segment {
                start_px: *a,
                dir_px: d,
                inv_len2: if l2 > 0.0 { 1.0 / l2 } else { 0.0 },
                len_px: len,
                arc0_px: arc,
            });
            arc += len;
            max_len = max_len.max(len);
            lo = [lo[0].min(a[0]), lo[1].min(a[1])];
            hi = [hi[0].max(a[0]), hi[1].max(a[1])];
        }
        self.perimeter_px = arc;
        self.slack_px = 0.5 * max_len;
        self.min_px = lo;
        let w = (hi[0] - lo[0]).max(1.0);
        let h = (hi[1] - lo[1]).max(1.0);
        // About one segment per cell, not below the longest segment nor 1 px; at most
        // 4n + 64 cells.
        let mut cell = (Self::CELL_FACTOR * (w * h / n.max(1) as f64).sqrt())
            .max(max_len)
            .max(1.0);
        let cap = 4 * n + 64;
        loop {
            self.nx = ((w / cell) as usize).saturating_add(1);
            self.ny = ((h / cell) as usize).saturating_add(1);
            if self.nx.saturating_mul(self.ny) <= cap {
                break;
            }
            cell *= 2.0;
        }
        self.cell_px = cell;
        self.inv_cell = 1.0 / cell;
        let ncells = self.nx * self.ny;
        self.cell_start.clear();
        self.cell_start.resize(ncells + 1, 0);
        self.cell_of.clear();
        for seg in &self.segments {
            let mx = seg.start_px[0] + 0.5 * seg.dir_px[0];
            let my = seg.start_px[1] + 0.5 * seg.dir_px[1];
            let c = self.cell_coord(my, self.min_px[1], self.ny) * self.nx
                + self.cell_coord(mx, self.min_px[0], self.nx);
            self.cell_of.push(c);
            if let Some(count) = self.cell_start.get_mut(c + 1) {
                *count += 1;
            }
        }
        let mut acc = 0usize;
        for c in self.cell_start.iter_mut() {
            acc += *c;
            *c = acc;
        }
        // cell_start[c] is now the start of cell c; use cell_start[c + 1] as a write cursor
        // that ends at the start of cell c + 1... by filling from the back.
        self.binned.clear();
        self.binned.resize(acc, Segment::default());
        for (seg, &c) in self.segments.iter().zip(&self.cell_of).rev() {
            if let Some(end) = self.cell_start.get_mut(c + 1) {
                *end -= 1;
                if let Some(slot) = self.binned.get_mut(*end) {
                    *slot = *seg;
                }
            }
        }
        // Each cell_start[c + 1] went down by the count of cell c, i.e. to the start of c;
        // shift back by one cell.
        self.cell_start.rotate_left(1);
        if let Some(last) = self.cell_start.last_mut() {
            *last = acc;
        }
    }

    #[inline]
    fn cell_coord(&self, v: f64, origin: f64, n: usize) -> usize {
        // For `f > 0` the cast truncates, which is the floor; no libm call.
        let f = (v - origin) * self.inv_cell;
        if f >= (n - 1) as f64 {
            n - 1
        } else if f > 0.0 {
            f as usize
        } else {
            0
        }
    }

    /// Visits cell `(ix, iy)` unless no segment binned there can beat `best`.
    #[inline]
    fn visit(&self, ix: usize, iy: usize, q: Point, best: &mut Hit) {
        let cell = iy * self.nx + ix;
        let (Some(&lo), Some(&hi)) = (self.cell_start.get(cell), self.cell_start.get(cell + 1))
        else {
            return;
        };
        if lo == hi {
            return;
        }
        // Midpoints binned in a cell lie in its rectangle; their segments lie within
        // `slack_px` of it.
        let x_lo = self.min_px[0] + ix as f64 * self.cell_px;
        let y_lo = self.min_px[1] + iy as f64 * self.cell_px;
        let dx = (x_lo - q[0]).max(q[0] - (x_lo + self.cell_px)).max(0.0);
        let dy = (y_lo - q[1]).max(q[1] - (y_lo + self.cell_px)).max(0.0);
        let reach = best.dist2_px2.sqrt() + self.slack_px;
        if dx * dx + dy * dy > reach * reach {
            return;
        }
        for seg in self.binned.get(lo..hi).unwrap_or(&[]) {
            let w = sub(q, seg.start_px);
            let t = (dot(w, seg.dir_px) * seg.inv_len2).clamp(0.0, 1.0);
            let p = [
                seg.start_px[0] + t * seg.dir_px[0],
                seg.start_px[1] + t * seg.dir_px[1],
            ];
            let d2 = norm_squared(sub(q, p));
            if d2 < best.dist2_px2 {
                *best = Hit {
                    point_px: p,
                    dist2_px2: d2,
                    arc_px: seg.arc0_px + t * seg.len_px,
                };
            }
        }
    }

    /// Closest point of the polyline to `q` (exact; ring search around the query cell).
    #[cfg(test)]
    fn closest(&self, q: Point) -> Hit {
        self.closest_from(
            q,
            Hit {
                point_px: q,
                dist2_px2: f64::INFINITY,
                arc_px: 0.0,
            },
        )
    }

    /// Like `closest`, starting from a candidate `best` (a point of the polyline with its
    /// squared distance to `q`, or an infinite distance); the result is still exact.
    pub(super) fn closest_from(&self, q: Point, mut best: Hit) -> Hit {
        if self.nx == 0 || self.ny == 0 {
            return best;
        }
        let cx = self.cell_coord(q[0], self.min_px[0], self.nx);
        let cy = self.cell_coord(q[1], self.min_px[1], self.ny);
        let rmax = self.nx.max(self.ny);
        for r in 0..=rmax {
            let x0 = cx.saturating_sub(r);
            let x1 = (cx + r).min(self.nx - 1);
            let y0 = cy.saturating_sub(r);
            let y1 = (cy + r).min(self.ny - 1);
            for iy in y0..=y1 {
                if iy + r == cy || iy == cy + r {
                    for ix in x0..=x1 {
                        self.visit(ix, iy, q, &mut best);
                    }
                } else {
                    if cx >= r {
                        self.visit(cx - r, iy, q, &mut best);
                    }
                    if r > 0 && cx + r < self.nx {
                        self.visit(cx + r, iy, q, &mut best);
                    }
                }
            }
            // Unvisited midpoints lie outside the block [x0, x1] x [y0, y1], at least
            // `bound` from q (a border at the grid edge has nothing beyond it); their
            // segments are at least `bound - slack` away.
            let mut bound = f64::INFINITY;
            if x0 > 0 {
                bound = bound.min(q[0] - (self.min_px[0] + x0 as f64 * self.cell_px));
            }
            if x1 + 1 < self.nx {
                bound = bound.min(self.min_px[0] + (x1 + 1) as f64 * self.cell_px - q[0]);
            }
            if y0 > 0 {
                bound = bound.min(q[1] - (self.min_px[1] + y0 as f64 * self.cell_px));
            }
            if y1 + 1 < self.ny {
                bound = bound.min(self.min_px[1] + (y1 + 1) as f64 * self.cell_px - q[1]);
            }
            if bound == f64::INFINITY {
                break;
            }
            let reach = bound - self.slack_px;
            if reach > 0.0 && best.dist2_px2 <= reach * reach {
                break;
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rrp::test_support::{ellipse, l_shape, raster};
    use crate::rrp::Similarity;
    use dexpipe_world::geometry::point::lerp;

    /// Grid closest point equals brute force (pixel contour, coarse polygon with long
    /// segments, random zigzag), also for queries outside the grid.
    #[test]
    fn grid_matches_brute_force() {
        let zigzag: Vec<Point> = (0..97)
            .map(|i| [(i * 37 % 101) as f64 * 5.0, (i * i % 89) as f64 * 4.0])
            .collect();
        // Short steps mixed with long chords (segments reaching beyond their cell).
        let chords: Vec<Point> = raster(&ellipse(150.0, 120.0), &Similarity::IDENTITY)
            .into_iter()
            .enumerate()
            .filter(|(i, _)| i % 60 == 0 || i % 60 > 40)
            .map(|(_, p)| p)
            .collect();
        let mut state = 12345u64;
        for c in [
            raster(&ellipse(90.0, 30.0), &Similarity::IDENTITY),
            l_shape(),
            zigzag,
            chords,
        ] {
            let mut g = SegmentGrid::default();
            g.build(&c);
            for _ in 0..2000 {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let q = [
                    (state >> 33) as f64 % 800.0 - 80.0,
                    (state >> 13) as f64 % 640.0 - 80.0,
                ];
                let hit = g.closest(q);
                let n = c.len();
                let brute = (0..n)
                    .map(|i| {
                        let (a, b) = (c[i], c[(i + 1) % n]);
                        let d = sub(b, a);
                        let t = (dot(sub(q, a), d) / norm_squared(d)).clamp(0.0, 1.0);
                        norm_squared(sub(q, lerp(a, b, t)))
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!((hit.dist2_px2 - brute).abs() < 1e-9, "{q:?}");
                assert!((norm_squared(sub(q, hit.point_px)) - brute).abs() < 1e-9);
            }
        }
    }
}
