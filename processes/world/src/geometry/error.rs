//! Why a point could not be mapped or a map inverted.

use super::Point2;

/// A failure of the geometry vocabulary, carrying the values that explain it.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// The point, or what the map made of it, holds a NaN or an infinity.
    #[error("point ({}, {}) does not map to a finite point", .point[0], .point[1])]
    NotFinite {
        /// The point given.
        point: Point2,
    },
    /// The point lies on the homography's vanishing line: its homogeneous coordinate `w` is
    /// (about) zero, so its image is at infinity.
    #[error("point ({}, {}) maps to infinity (w = {w:e})", .point[0], .point[1])]
    AtInfinity {
        /// The point given.
        point: Point2,
        /// Its homogeneous coordinate.
        w: f64,
    },
    /// The homography holds a NaN or an infinity.
    #[error("the homography is not finite")]
    NonFiniteHomography,
    /// The homography has no inverse: its determinant is negligible beside the cube of its
    /// largest entry.
    #[error("the homography is singular (determinant {det:e}, largest entry {scale:e})")]
    Singular {
        /// The determinant.
        det: f64,
        /// The largest absolute entry.
        scale: f64,
    },
}
