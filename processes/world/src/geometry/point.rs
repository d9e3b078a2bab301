//! 2-D point helpers: a point is `[x, y]` in whatever unit its name says (px, m); these
//! functions are unit-free.
//!
//! The length is `sqrt(dot)`, not `hypot`: `hypot`'s overflow care costs several times a
//! square root, and pixel or metre coordinates are far from overflowing.

/// A point (or a vector) of the plane, `[x, y]`.
pub type Point2 = [f64; 2];

/// `a - b`.
#[inline]
pub fn sub(a: Point2, b: Point2) -> Point2 {
    [a[0] - b[0], a[1] - b[1]]
}

/// `a + t d`.
#[inline]
pub fn add_scaled(a: Point2, d: Point2, t: f64) -> Point2 {
    [a[0] + t * d[0], a[1] + t * d[1]]
}

/// The point at fraction `t` from `a` to `b`, `a + t (b - a)`.
#[inline]
pub fn lerp(a: Point2, b: Point2, t: f64) -> Point2 {
    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
}

/// The dot product.
#[inline]
pub fn dot(a: Point2, b: Point2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// The z component of the cross product, `a.x b.y - a.y b.x` (positive when `b` turns
/// counter-clockwise from `a` in a y-up frame).
#[inline]
pub fn cross(a: Point2, b: Point2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// The squared length.
#[inline]
pub fn norm_squared(a: Point2) -> f64 {
    dot(a, a)
}

/// The length.
#[inline]
pub fn norm(a: Point2) -> f64 {
    dot(a, a).sqrt()
}

/// The distance between two points.
#[inline]
pub fn distance(a: Point2, b: Point2) -> f64 {
    norm(sub(a, b))
}

/// Whether both coordinates are finite.
#[inline]
pub fn is_finite(p: Point2) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_lengths_and_interpolation() {
        let (a, b) = ([1.0, 2.0], [4.0, 6.0]);
        assert_eq!(sub(b, a), [3.0, 4.0]);
        assert_eq!(add_scaled(a, [3.0, 4.0], 0.5), [2.5, 4.0]);
        assert_eq!(lerp(a, b, 0.0), a);
        assert_eq!(lerp(a, b, 1.0), b);
        assert_eq!(lerp(a, b, 0.5), [2.5, 4.0]);
        assert_eq!(dot([1.0, 0.0], [0.0, 1.0]), 0.0);
        assert_eq!(cross([1.0, 0.0], [0.0, 1.0]), 1.0);
        assert_eq!(cross([0.0, 1.0], [1.0, 0.0]), -1.0);
        assert_eq!(norm_squared([3.0, 4.0]), 25.0);
        assert_eq!(norm([3.0, 4.0]), 5.0);
        assert_eq!(distance(a, b), 5.0);
        assert!(is_finite(a));
        assert!(!is_finite([f64::NAN, 0.0]));
        assert!(!is_finite([0.0, f64::INFINITY]));
    }
}
