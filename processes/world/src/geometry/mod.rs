//! The one geometry vocabulary of the pipeline: how a map between two frames is written,
//! built and applied, whichever process holds it.
//!
//! - [`Homography`]: a planar projective map, 3 x 3 row-major (the wire's `[[f64; 3]; 3]`,
//!   e.g. a frame's `image_from_plane`): apply with the division by `w` and a clear error for
//!   a point at infinity, inverse, composition.
//! - [`Transform`]: a rigid transform of space, 4 x 4 row-major homogeneous (the wire's
//!   `[[f64; 4]; 4]`, e.g. `plant/state`'s `world_from_camera`): apply, inverse,
//!   composition, and the homography of its source frame's plane z = 0.
//! - [`point`]: the 2-D point helpers ([`Point2`], difference, dot and cross products,
//!   length, interpolation) the contour algorithms share.
//! - [`GeometryError`]: why a point could not be mapped or a map inverted.
//!
//! Maps are named for the frames they connect, target first: `image_from_plane` takes
//! object-plane coordinates to pixels, `world_from_camera` takes camera coordinates into the
//! world, and `a_from_b.compose(&b_from_c)` is `a_from_c`. Crates that do real linear algebra
//! (the camera's pinhole model, the tracker's DLT solve) keep nalgebra inside and convert at
//! their boundary; what crosses a crate or the wire is one of these types or its rows.

mod error;
mod homography;
pub mod point;
mod transform;

pub use error::GeometryError;
pub use homography::Homography;
pub use point::Point2;
pub use transform::Transform;
