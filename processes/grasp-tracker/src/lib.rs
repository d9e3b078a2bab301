//! grasp-tracker: vision-based grasp tracking (thesis ch. 3). A grasp synthesised on the
//! object's contour in one view is translated to every later view, analysed there, and
//! synthesised anew when the analysis discards it (Algorithm 2).
//!
//! - [`geometry`]: closed-contour geometry in pixels: [`ContourMoments`] (area, centroid,
//!   second-order moments, the signed `I_min` axis from the third-order moment), normals,
//!   the nearest point, line intersections.
//! - [`Grasp`], [`GraspDescription`]: the grasp points and their descriptions of sec. 3.3.1:
//!   location, RRP and relative coordinates `(d_c, alpha_m, d_i)`, grasp type, object and
//!   gripper index.
//! - [`Synthesiser`]: two-finger antipodal grasps inside the friction cones, three-finger
//!   grasps through grasp-planner's exact force-closure test ranked by the Ferrari-Canny
//!   quality.
//! - The three translations of sec. 3.4, chosen by [`Method`]: relative coordinates in the
//!   principal frame (4 DoF); a homography from curvature-peak correspondences
//!   ([`homography`]: curvature vector on a length-normalised interval, the highest peaks,
//!   matching by eq. 3.3-3.5, DLT with Hartley normalisation beyond four correspondences);
//!   RRP coordinates on a B-spline active contour tracked from view to view ([`rrp`]). The
//!   translated points are refined onto the new contour: grasp-line intersections for two
//!   fingers (Fig. 3.11), the nearest contour point for three.
//! - [`Analyser`]: the three criteria of the grasp analysis (contact, closure, consistency),
//!   evaluated independently on every view; two or more failing on more than two consecutive
//!   views discard the grasp.
//! - [`GraspTracker`]: Algorithm 2 over all of it; [`BackAndForth`]: the errors `e_av`,
//!   `e_max` of sec. 3.5.
//!
//! The `grasp-tracker` process (`vision/contour` and `grasp/plan` in, `grasp/tracked` out) is
//! the separate crate `grasp-tracker-node`.
//!
//! Notes on the thesis. Relative distances are normalised by `sqrt(area)`, not by the area
//! (see [`RelativeCoords`]). The thesis gives relative coordinates for two-finger grasps only;
//! for three fingers the relative method uses each point's coordinates in the same
//! normalised principal frame. The sign of the `I_min` axis, which the second-order moments
//! leave open, comes from the third-order moment (or, for a shape symmetric about its minor
//! axis, from the previous view).
//!
//! Everything but the process is deterministic and free of clocks and IO; coordinates are
//! pixels, x right, y down.

pub mod analysis;
pub mod geometry;
mod grasp;
pub mod homography;
pub mod rrp;
mod synthesis;
#[cfg(test)]
mod test_shapes;
mod tracker;

pub use analysis::{Analyser, AnalysisSettings, Criterion, Verdict};
pub use geometry::{ContourMoments, Point};
pub use grasp::{Grasp, GraspDescription, GraspKind, LocationCoord, RelativeCoords, MAX_FINGERS};
pub use synthesis::{SynthesisSettings, Synthesiser};
pub use tracker::{
    BackAndForth, GraspTracker, HomographyFrom, Method, Status, TrackOutput, TrackerSettings,
};

/// Why tracking could not go on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackError {
    /// The contour cannot be used.
    #[error("unusable contour: {0}")]
    Contour(String),
    /// The grasp cannot be used.
    #[error("invalid grasp: {0}")]
    Grasp(String),
    /// No grasp satisfies the synthesis.
    #[error("no grasp: {0}")]
    NoGrasp(String),
    /// The grasp could not be translated.
    #[error("translation failed: {0}")]
    Translation(String),
    /// A setting is out of range.
    #[error("invalid settings: {0}")]
    Settings(String),
}
