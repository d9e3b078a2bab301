//! Area, centroid and second-order central moments of a closed contour polygon (Green's
//! theorem), accumulated exactly in integers while the border is followed.

/// Moments of the region enclosed by a contour, taken as the closed polygon through its border
/// pixel centres (the same convention as OpenCV's `moments(contour)`). Pixel units: x right,
/// y down, pixel centres at integer coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moments {
    /// Enclosed area (m00), in px^2. Zero for a contour that encloses nothing (a single pixel
    /// or a one-pixel-wide line).
    pub area_px2: f64,
    /// Centroid (m10/m00, m01/m00), in px. For a zero-area contour: the mean of its points.
    pub centroid_px: [f64; 2],
    /// Second-order central moment mu20 = ∫(x - cx)^2 dA, in px^4.
    pub mu20_px4: f64,
    /// Second-order central moment mu11 = ∫(x - cx)(y - cy) dA, in px^4.
    pub mu11_px4: f64,
    /// Second-order central moment mu02 = ∫(y - cy)^2 dA, in px^4.
    pub mu02_px4: f64,
}

impl Moments {
    /// Angle of the principal axis of minimum inertia (the major axis), in rad in
    /// (-pi/2, pi/2], measured from the image x axis towards the image y axis (so, with y down,
    /// clockwise on screen): `0.5 atan2(2 mu11, mu20 - mu02)`. Zero for an isotropic region.
    pub fn principal_axis_rad(&self) -> f64 {
        0.5 * (2.0 * self.mu11_px4).atan2(self.mu20_px4 - self.mu02_px4)
    }
}

/// Exact integer sums of Green's theorem over the polygon edges. With cross_i = x_i y_j - x_j y_i
/// (j = i + 1, cyclic): s00 = Σ cross = 2 m00, s10 = Σ (x_i + x_j) cross = 6 m10, s20 =
/// Σ (x_i² + x_i x_j + x_j²) cross = 12 m20, s11 = Σ (x_i y_j + 2 x_i y_i + 2 x_j y_j + x_j y_i)
/// cross = 24 m11.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct MomentSums {
    first: [i64; 2],
    last: [i64; 2],
    count: u64,
    sum_x: i128,
    sum_y: i128,
    s00: i128,
    s10: i128,
    s01: i128,
    s20: i128,
    s11: i128,
    s02: i128,
}

impl MomentSums {
    #[inline]
    fn edge(&mut self, [xi, yi]: [i64; 2], [xj, yj]: [i64; 2]) {
        // |coordinates| < 2^14 (the extractor's size limit), so every product fits in i64.
        let cross = xi * yj - xj * yi;
        self.s00 += i128::from(cross);
        self.s10 += i128::from((xi + xj) * cross);
        self.s01 += i128::from((yi + yj) * cross);
        self.s20 += i128::from((xi * xi + xi * xj + xj * xj) * cross);
        self.s02 += i128::from((yi * yi + yi * yj + yj * yj) * cross);
        self.s11 += i128::from((xi * yj + 2 * xi * yi + 2 * xj * yj + xj * yi) * cross);
    }

    /// Adds the next contour point.
    #[inline]
    pub(crate) fn push(&mut self, x: u32, y: u32) {
        let p = [i64::from(x), i64::from(y)];
        if self.count == 0 {
            self.first = p;
        } else {
            self.edge(self.last, p);
        }
        self.last = p;
        self.count += 1;
        self.sum_x += i128::from(x);
        self.sum_y += i128::from(y);
    }

    /// Closes the polygon and converts to moments.
    pub(crate) fn finish(mut self) -> Moments {
        if self.count > 1 {
            self.edge(self.last, self.first);
        }
        let n = self.count.max(1) as f64;
        let mean = [self.sum_x as f64 / n, self.sum_y as f64 / n];
        let s00 = self.s00;
        if s00 == 0 {
            return Moments {
                area_px2: 0.0,
                centroid_px: mean,
                mu20_px4: 0.0,
                mu11_px4: 0.0,
                mu02_px4: 0.0,
            };
        }
        // Orient counter-clockwise (positive area): all sums change sign together.
        let sign = s00.signum();
        let (s00, s10, s01) = (s00 * sign, self.s10 * sign, self.s01 * sign);
        let (s20, s11, s02) = (self.s20 * sign, self.s11 * sign, self.s02 * sign);
        // mu20 = m20 - m10^2/m00 = (3 s00 s20 - 2 s10^2) / (36 s00), and likewise; the
        // numerators are exact integers, so only the final division rounds.
        let mu20 = (3 * s00 * s20 - 2 * s10 * s10) as f64 / (36 * s00) as f64;
        let mu02 = (3 * s00 * s02 - 2 * s01 * s01) as f64 / (36 * s00) as f64;
        let mu11 = (3 * s00 * s11 - 4 * s10 * s01) as f64 / (72 * s00) as f64;
        Moments {
            area_px2: s00 as f64 / 2.0,
            centroid_px: [s10 as f64 / (3 * s00) as f64, s01 as f64 / (3 * s00) as f64],
            mu20_px4: mu20,
            mu11_px4: mu11,
            mu02_px4: mu02,
        }
    }
}

/// Moments of an arbitrary closed polygon of integer points (the same computation the
/// extractor does while following a border).
pub fn polygon_moments(points: &[crate::Point]) -> Moments {
    let mut sums = MomentSums::default();
    for p in points {
        sums.push(p.x, p.y);
    }
    sums.finish()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::Point;

    fn pts(list: &[(u32, u32)]) -> Vec<Point> {
        list.iter().map(|&(x, y)| Point { x, y }).collect()
    }

    #[test]
    fn rectangle_moments_are_exact_in_either_orientation() {
        // Rectangle [2, 8] x [3, 7]: w = 6, h = 4.
        let ccw = pts(&[(2, 3), (2, 7), (8, 7), (8, 3)]);
        let mut cw = ccw.clone();
        cw.reverse();
        for poly in [ccw, cw] {
            let m = polygon_moments(&poly);
            assert_eq!(m.area_px2, 24.0);
            assert_eq!(m.centroid_px, [5.0, 5.0]);
            assert_eq!(m.mu20_px4, 24.0 * 36.0 / 12.0);
            assert_eq!(m.mu02_px4, 24.0 * 16.0 / 12.0);
            assert_eq!(m.mu11_px4, 0.0);
            assert_eq!(m.principal_axis_rad(), 0.0);
        }
    }

    #[test]
    fn right_triangle_moments_are_exact() {
        // Triangle (0,0), (6,0), (0,6): area 18, centroid (2,2), mu20 = mu02 = 18*(36)/18 = 36
        // (for a right triangle with legs a: mu20 = a^4/36), mu11 = -a^4/72 = -18.
        let m = polygon_moments(&pts(&[(0, 0), (6, 0), (0, 6)]));
        assert_eq!(m.area_px2, 18.0);
        assert_eq!(m.centroid_px, [2.0, 2.0]);
        assert_eq!(m.mu20_px4, 36.0);
        assert_eq!(m.mu02_px4, 36.0);
        assert_eq!(m.mu11_px4, -18.0);
        // Major axis along the anti-diagonal direction (x, -y): -45 degrees.
        assert!((m.principal_axis_rad() + std::f64::consts::FRAC_PI_4).abs() < 1e-15);
    }

    #[test]
    fn degenerate_contours_have_zero_area_and_mean_centroid() {
        let m = polygon_moments(&pts(&[(4, 4)]));
        assert_eq!((m.area_px2, m.centroid_px), (0.0, [4.0, 4.0]));
        let m = polygon_moments(&pts(&[(1, 1), (2, 1), (3, 1), (2, 1)]));
        assert_eq!(
            (m.area_px2, m.centroid_px, m.mu20_px4),
            (0.0, [2.0, 1.0], 0.0)
        );
    }
}
