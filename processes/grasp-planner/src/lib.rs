//! grasp-planner: force-closure regions of a discretised planar boundary and shortest regrasp
//! sequences for a three-finger hand (thesis ch. 1, "Grasp and Regrasp Planning of Planar
//! Objects").
//!
//! - [`Boundary`]: the discretised boundary `B_d` with inward normals `theta` (sec. 1.2.1), from
//!   samples, a parametric curve, a polygon or a contour (pixel or object-plane coordinates,
//!   [`plane_from_image`] maps pixels through a frame's `image_from_plane` homography).
//! - [`Friction`], [`force_closure_3`], [`force_closure_2`], [`force_closure`]: the friction
//!   primitives of eq. 1.1, 1.2 and the exact planar force-closure test (the primitive wrenches
//!   positively span the wrench space, sec. 1.3.1), robust to the degenerate cases.
//! - [`ForceClosureGrids`]: the grids `I_k` for every fixed contact `k` (sec. 1.4.1).
//! - [`RegraspPlanner`]: the implicit regrasp graph and the shortest sequence of slides and jumps
//!   (sec. 1.4, Proposition 1.4.1), initial grasp synthesis by the Ferrari-Canny quality
//!   ([`epsilon_quality`]); [`PlanExecutor`] follows a plan as the controller reports progress.
//!
//! The process's IPC adapter (`PlannerNode`, testable without IPC, and the `run` loop of the
//! `grasp-planner` binary) is the separate crate `grasp-planner-node`: this library knows
//! nothing of IPC.
//!
//! Indices are 0-based: the thesis's point `i` is index `i - 1`.
//!
//! Notes on the thesis. Its region method (sec. 1.3.2) is replaced by the exact per-triple test
//! (same `O(N^3)` for all grids), behind a certified filter that decides almost every triple
//! from per-sample wrenches and leaves the rest to it, so the grids are bit for bit the exact
//! test's (`tests/fast_paths.rs` compares them with the test alone on every triple). The
//! thesis's graph only joins adjacent cells, yet its Table 1.1 contains jumps to distant
//! samples (4 -> 14, 20 -> 22); the move rules used here are those of sec. 1.4.2 made precise:
//! a slide goes to an adjacent sample with both configurations force closure, a jump goes
//! anywhere while the two fingers that stay are a two-finger force-closure grasp. Two fingers never share a sample (the grids, like the thesis's, still decide such
//! triples on their distinct contacts).
//!
//! The algorithms are deterministic and free of clocks, IO and global state; units are SI. Only
//! the process crate (`grasp-planner-node`) touches the transport and the clock.

mod boundary;
mod closure;
mod filter;
mod grids;
mod regrasp;

pub use boundary::{canonical_contour, plane_from_image, Boundary, MAX_BOUNDARY_POINTS};
pub use closure::{
    epsilon_quality, force_closure, force_closure_2, force_closure_3, Contact, Friction,
};
pub use grids::{ForceClosureGrids, MAX_GRID_POINTS};
pub use regrasp::{
    ExecutionState, GraspChoice, Move, MoveCosts, MoveKind, PlanExecutor, PlanStatus,
    ProgressReport, RegraspPlan, RegraspPlanner,
};

/// Why the planner could not do what was asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlannerError {
    /// The friction coefficient is negative or not finite.
    #[error("friction coefficient {0} must be finite and >= 0")]
    InvalidFriction(f64),
    /// The boundary samples or the curve they come from are unusable.
    #[error("invalid boundary: {0}")]
    InvalidBoundary(String),
    /// The homography cannot map image points to the plane (it has no inverse, or a point
    /// maps to infinity).
    #[error("invalid image_from_plane homography: {0}")]
    InvalidHomography(#[from] dexpipe_world::geometry::GeometryError),
    /// The boundary is too large for the grids.
    #[error("{points} boundary points; the grids allow at most {max}")]
    TooManyPoints {
        /// The boundary's size.
        points: usize,
        /// The limit.
        max: usize,
    },
    /// A configuration names a sample that does not exist.
    #[error("{what}: sample {index} out of range (the boundary has {len})")]
    IndexOutOfRange {
        /// Which configuration.
        what: &'static str,
        /// The bad index.
        index: usize,
        /// The boundary's size.
        len: usize,
    },
    /// Two fingers of a configuration are on the same sample.
    #[error("{what}: fingers must be on distinct samples, got {grasp:?}")]
    SharedSample {
        /// Which configuration.
        what: &'static str,
        /// The configuration.
        grasp: [usize; 3],
    },
    /// A move cost is not positive and finite.
    #[error("{what} cost {value} must be positive and finite")]
    InvalidCost {
        /// Which cost.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// A plan that did not reach its goal cannot be executed.
    #[error("the plan cannot be executed: {}", .0.message())]
    NotExecutable(PlanStatus),
    /// A progress report for a move that has not started yet.
    #[error("progress reported for move {reported} while move {current} is executing")]
    OutOfOrderReport {
        /// The reported move.
        reported: usize,
        /// The move executing.
        current: usize,
    },
    /// A broken invariant (a bug): never expected.
    #[error("internal error: {0}")]
    Internal(&'static str),
}
