//! Where the camera is: from the plant (eye-in-hand) or along a scripted standalone path.

use nalgebra::Isometry3;

use crate::camera::look_at;
use crate::CameraError;

/// One key pose of a scripted path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    pub time_s: f64,
    /// Camera centre, world frame, in m.
    pub eye_m: [f64; 3],
    /// The point looked at, world frame, in m.
    pub target_m: [f64; 3],
    /// Roll about the optical axis, in rad (see [`look_at`]).
    pub roll_rad: f64,
}

/// A standalone camera path: eye, target and roll interpolated linearly between waypoints,
/// held at the first before it starts and at the last after it ends.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptedPath {
    waypoints: Vec<Waypoint>,
}

impl ScriptedPath {
    /// Waypoints with finite, strictly increasing times, each a valid [`look_at`] pose.
    pub fn new(waypoints: Vec<Waypoint>) -> Result<Self, CameraError> {
        if waypoints.is_empty() {
            return Err(CameraError::Pose(
                "a scripted path needs >= 1 waypoint".into(),
            ));
        }
        for (i, wp) in waypoints.iter().enumerate() {
            if !wp.time_s.is_finite() {
                return Err(CameraError::Pose(format!(
                    "waypoint {i}: time is not finite"
                )));
            }
            if i > 0 && wp.time_s <= waypoints[i - 1].time_s {
                return Err(CameraError::Pose(format!(
                    "waypoint {i}: times must increase strictly"
                )));
            }
            look_at(wp.eye_m, wp.target_m, wp.roll_rad)
                .map_err(|e| CameraError::Pose(format!("waypoint {i}: {e}")))?;
        }
        Ok(ScriptedPath { waypoints })
    }

    /// The default approach: over 6 s from 0.60 m to 0.25 m above the object origin, starting
    /// 0.10 m off to the side (so the view is oblique) and rolling by 0.5 rad.
    pub fn default_approach() -> Self {
        ScriptedPath {
            waypoints: vec![
                Waypoint {
                    time_s: 0.0,
                    eye_m: [0.10, -0.05, 0.60],
                    target_m: [0.0, 0.0, 0.0],
                    roll_rad: 0.0,
                },
                Waypoint {
                    time_s: 6.0,
                    eye_m: [0.0, 0.0, 0.25],
                    target_m: [0.0, 0.0, 0.0],
                    roll_rad: 0.5,
                },
            ],
        }
    }

    pub fn waypoints(&self) -> &[Waypoint] {
        &self.waypoints
    }

    /// The camera pose at time `t_s` (a non-finite time gives the first waypoint's pose).
    pub fn world_from_camera_at(&self, t_s: f64) -> Result<Isometry3<f64>, CameraError> {
        let first = self.waypoints.first();
        let seg = self.waypoints.windows(2).find(|w| t_s < w[1].time_s);
        let wp = match (seg, first) {
            _ if !t_s.is_finite() => first.copied(),
            (Some([a, b]), _) if t_s > a.time_s => {
                let s = (t_s - a.time_s) / (b.time_s - a.time_s);
                let lerp3 = |p: [f64; 3], q: [f64; 3]| [0, 1, 2].map(|k| p[k] + s * (q[k] - p[k]));
                Some(Waypoint {
                    time_s: t_s,
                    eye_m: lerp3(a.eye_m, b.eye_m),
                    target_m: lerp3(a.target_m, b.target_m),
                    roll_rad: a.roll_rad + s * (b.roll_rad - a.roll_rad),
                })
            }
            (Some([a, _]), _) => Some(*a),
            _ => self.waypoints.last().copied(),
        };
        let wp = wp.ok_or_else(|| CameraError::Pose("empty path".into()))?;
        look_at(wp.eye_m, wp.target_m, wp.roll_rad)
    }
}

/// Where each frame's camera pose comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum CameraPoseSource {
    /// Eye-in-hand: the camera pose of the latest `plant/state`.
    Plant,
    /// A standalone scripted path, evaluated at the frame time.
    Scripted(ScriptedPath),
}

impl CameraPoseSource {
    /// The pose for a frame at `t_s`; `plant_world_from_camera` is the latest plant pose, if
    /// any. `Ok(None)`: no pose yet (eye-in-hand before the first plant state): skip the frame.
    pub fn world_from_camera(
        &self,
        t_s: f64,
        plant_world_from_camera: Option<&Isometry3<f64>>,
    ) -> Result<Option<Isometry3<f64>>, CameraError> {
        match self {
            CameraPoseSource::Plant => Ok(plant_world_from_camera.copied()),
            CameraPoseSource::Scripted(path) => path.world_from_camera_at(t_s).map(Some),
        }
    }
}
