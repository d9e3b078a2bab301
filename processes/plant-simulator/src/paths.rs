//! Scripted motions: the camera's approach toward the object and the object's orientation.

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
                reason: "keyframe times must be finite and non-decreasing",
            });
        }
        previous = t;
    }
    if count == 0 {
        return Err(PlantError::InvalidConfig {
            field: field.to_string(),
            reason: "needs at least one keyframe",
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
                    reason: "pose values must be finite",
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

/// One orientation of the object path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectKeyframe {
    /// When the object has this orientation, s.
    pub time_s: f64,
    /// Rotation about the path's axis, rad.
    pub angle_rad: f64,
}

/// The object's scripted orientation: a rotation about a fixed world axis through the
/// object's position, eased between keyframes. Turning the held object moves gravity in the
/// object frame, which is what the force allocator must follow (DESIGN.md, Hold).
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectPath {
    position_m: [f64; 3],
    yaw_rad: f64,
    axis: [f64; 3],
    keyframes: Vec<ObjectKeyframe>,
}

impl ObjectPath {
    /// A path about `axis` (any non-zero vector, normalised here, in the frame of the object
    /// turned by `yaw_rad` about the world's z axis) through `position_m`.
    pub fn new(
        position_m: [f64; 3],
        yaw_rad: f64,
        axis: [f64; 3],
        keyframes: Vec<ObjectKeyframe>,
    ) -> Result<Self, PlantError> {
        check_times(keyframes.iter().map(|k| k.time_s), "object_path")?;
        let norm = axis.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm.is_finite() && norm > 0.0) {
            return Err(PlantError::InvalidConfig {
                field: "object_path.axis".into(),
                reason: "must be a finite non-zero vector",
            });
        }
        if !(position_m.iter().all(|v| v.is_finite())
            && yaw_rad.is_finite()
            && keyframes.iter().all(|k| k.angle_rad.is_finite()))
        {
            return Err(PlantError::InvalidConfig {
                field: "object_path".into(),
                reason: "position and angles must be finite",
            });
        }
        Ok(Self {
            position_m,
            yaw_rad,
            axis: [axis[0] / norm, axis[1] / norm, axis[2] / norm],
            keyframes,
        })
    }

    /// An object that never turns, at the world origin.
    pub fn fixed() -> Self {
        Self {
            position_m: [0.0; 3],
            yaw_rad: 0.0,
            axis: [1.0, 0.0, 0.0],
            keyframes: vec![ObjectKeyframe {
                time_s: 0.0,
                angle_rad: 0.0,
            }],
        }
    }

    /// The rotation angle at `time_s`, rad.
    pub fn angle_rad(&self, time_s: f64) -> f64 {
        let (a, b, s) = segment(&self.keyframes, |k| k.time_s, time_s);
        a.angle_rad + (b.angle_rad - a.angle_rad) * s
    }

    /// `world_from_object` at `time_s`: the yaw about the world's z axis, then Rodrigues'
    /// rotation about the axis.
    pub fn world_from_object(&self, time_s: f64) -> Transform {
        let (s, c) = self.angle_rad(time_s).sin_cos();
        let [x, y, z] = self.axis;
        let t = 1.0 - c;
        let r = [
            [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
        ];
        let (sy, cy) = self.yaw_rad.sin_cos();
        let yaw = [[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]];
        let mut m = [[0.0; 4]; 4];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = (0..3).map(|k| yaw[i][k] * r[k][j]).sum();
            }
            m[i][3] = self.position_m[i];
        }
        m[3][3] = 1.0;
        m
    }
}
