//! The camera's scripted motion: its approach toward the object (the arm's, eye in hand). The
//! object's pose is not scripted: it is the physics' ([`crate::grasp`]).

use crate::PlantError;

/// A 4x4 homogeneous rigid transform, row-major (`m[row][col]`), metres.
pub type Transform = [[f64; 4]; 4];

/// One pose of the camera path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraKeyframe {
    /// When the camera is at this pose, s.
    pub time_s: f64,
    /// Camera centre in the world, m.
    pub position_m: [f64; 3],
    /// Rotation of the camera about the world z axis, rad.
    pub yaw_rad: f64,
    /// Tilt of the optical axis away from straight down, about the world x axis, rad.
    pub tilt_rad: f64,
}

/// A piecewise path through keyframes, eased (smoothstep) between consecutive ones so the
/// camera starts and stops without a velocity jump. Before the first keyframe the camera is
/// at the first pose, after the last at the last (the pre-grasp pose).
#[derive(Debug, Clone, PartialEq)]
pub struct CameraPath {
    keyframes: Vec<CameraKeyframe>,
}

fn smoothstep(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

fn segment<T: Copy>(frames: &[T], time: impl Fn(&T) -> f64, t: f64) -> (T, T, f64) {
    // `frames` is non-empty and sorted: checked at construction.
    let first = frames[0];
    let last = frames[frames.len() - 1];
    if t <= time(&first) {
        return (first, first, 0.0);
    }
    for pair in frames.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        if t <= time(&b) {
            let span = time(&b) - time(&a);
            let s = if span > 0.0 {
                (t - time(&a)) / span
            } else {
                1.0
            };
            return (a, b, smoothstep(s));
        }
    }
    (last, last, 0.0)
}

fn check_times(times: impl Iterator<Item = f64>, field: &str) -> Result<(), PlantError> {
    let mut previous = f64::NEG_INFINITY;
    let mut count = 0usize;
    for (i, t) in times.enumerate() {
        count += 1;
        if !t.is_finite() || t < previous {
            return Err(PlantError::InvalidConfig {
                field: format!("{field}[{i}].time_s"),
                reason: "keyframe times must be finite and non-decreasing".into(),
            });
        }
        previous = t;
    }
    if count == 0 {
        return Err(PlantError::InvalidConfig {
            field: field.to_string(),
            reason: "needs at least one keyframe".into(),
        });
    }
    Ok(())
}

impl CameraPath {
    /// A path through `keyframes` (at least one, times non-decreasing, finite values).
    pub fn new(keyframes: Vec<CameraKeyframe>) -> Result<Self, PlantError> {
        check_times(keyframes.iter().map(|k| k.time_s), "camera_path")?;
        for (i, k) in keyframes.iter().enumerate() {
            if !(k.position_m.iter().all(|v| v.is_finite())
                && k.yaw_rad.is_finite()
                && k.tilt_rad.is_finite())
            {
                return Err(PlantError::InvalidConfig {
                    field: format!("camera_path[{i}]"),
                    reason: "pose values must be finite".into(),
                });
            }
        }
        Ok(Self { keyframes })
    }

    /// A straight approach from `start_m` down to `end_m` over `duration_s`, looking straight
    /// down.
    pub fn straight_approach(
        start_m: [f64; 3],
        end_m: [f64; 3],
        duration_s: f64,
    ) -> Result<Self, PlantError> {
        let frame = |time_s, position_m| CameraKeyframe {
            time_s,
            position_m,
            yaw_rad: 0.0,
            tilt_rad: 0.0,
        };
        Self::new(vec![frame(0.0, start_m), frame(duration_s, end_m)])
    }

    /// A camera that stays at `position_m` looking straight down (non-finite values become 0).
    pub fn still(position_m: [f64; 3]) -> Self {
        let position_m = position_m.map(|v| if v.is_finite() { v } else { 0.0 });
        Self {
            keyframes: vec![CameraKeyframe {
                time_s: 0.0,
                position_m,
                yaw_rad: 0.0,
                tilt_rad: 0.0,
            }],
        }
    }

    /// Time at which the camera reaches its last (pre-grasp) pose, s.
    pub fn end_time_s(&self) -> f64 {
        self.keyframes.last().map_or(0.0, |k| k.time_s)
    }

    /// The camera pose at `time_s` as `world_from_camera`. The camera frame is the usual
    /// optical one: x right, y down in the image, z along the optical axis; with zero yaw and
    /// tilt it looks along -z of the world (down onto the object plane z = 0).
    pub fn world_from_camera(&self, time_s: f64) -> Transform {
        let (a, b, s) = segment(&self.keyframes, |k| k.time_s, time_s);
        let lerp = |p: f64, q: f64| p + (q - p) * s;
        let p = [
            lerp(a.position_m[0], b.position_m[0]),
            lerp(a.position_m[1], b.position_m[1]),
            lerp(a.position_m[2], b.position_m[2]),
        ];
        let (sy, cy) = lerp(a.yaw_rad, b.yaw_rad).sin_cos();
        let (st, ct) = lerp(a.tilt_rad, b.tilt_rad).sin_cos();
        // R = Rz(yaw) * Rx(tilt) * diag(1, -1, -1).
        let rz = [[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]];
        let rx = [[1.0, 0.0, 0.0], [0.0, ct, -st], [0.0, st, ct]];
        let flip = [1.0, -1.0, -1.0];
        let mut m = [[0.0; 4]; 4];
        for (r, row) in m.iter_mut().take(3).enumerate() {
            for (c, entry) in row.iter_mut().take(3).enumerate() {
                let rzx: f64 = (0..3).map(|k| rz[r][k] * rx[k][c]).sum();
                *entry = rzx * flip[c];
            }
            row[3] = p[r];
        }
        m[3][3] = 1.0;
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_camera_approach_is_eased_and_ends_at_the_pre_grasp_pose() {
        let path =
            CameraPath::straight_approach([0.0, 0.0, 0.5], [0.0, 0.0, 0.2], 2.0).expect("path");
        let at = |t: f64| path.world_from_camera(t);
        assert_eq!(at(-1.0)[2][3], 0.5);
        assert!((at(1.0)[2][3] - 0.35).abs() < 1e-12);
        assert_eq!(at(5.0)[2][3], 0.2);
        assert_eq!(path.end_time_s(), 2.0);
        // Optical axis (third column) points down.
        assert_eq!(
            [at(0.0)[0][2], at(0.0)[1][2], at(0.0)[2][2]],
            [0.0, 0.0, -1.0]
        );
        // Eased: slow at both ends.
        let early = at(0.0)[2][3] - at(0.1)[2][3];
        let middle = at(0.95)[2][3] - at(1.05)[2][3];
        assert!(early < 0.2 * middle);
        assert!(CameraPath::new(vec![]).is_err());
    }
}
