//! An optional external wrench on the object, scripted by time keyframes and interpolated
//! linearly between them (held at the first value before the first keyframe and at the last
//! after the last one). The force acts at the object's centroid; both are in the world frame.

use super::error::{invalid, GraspError};

/// One keyframe of the external wrench; also an entry of the plant's settings list
/// `[[external_wrench]]`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WrenchKeyframe {
    /// Simulated time, s.
    pub time_s: f64,
    /// `[fx N, fy N, tz N m]` in the world frame (like every wrench of this module), the
    /// force at the centroid.
    pub wrench: [f64; 3],
}

/// A piecewise-linear external wrench; empty means none.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WrenchSchedule {
    keyframes: Vec<WrenchKeyframe>,
}

impl WrenchSchedule {
    /// No external wrench.
    pub fn none() -> Self {
        Self::default()
    }

    /// A constant wrench.
    pub fn constant(world_wrench: [f64; 3]) -> Result<Self, GraspError> {
        Self::new(vec![WrenchKeyframe {
            time_s: 0.0,
            wrench: world_wrench,
        }])
    }

    /// The schedule through `keyframes`, whose times must be finite and strictly increasing
    /// and whose wrenches must be finite.
    pub fn new(keyframes: Vec<WrenchKeyframe>) -> Result<Self, GraspError> {
        for (i, k) in keyframes.iter().enumerate() {
            if !k.time_s.is_finite() {
                return Err(invalid(
                    format!("external_wrench[{i}].time_s"),
                    "must be finite",
                ));
            }
            if !k.wrench.iter().all(|w| w.is_finite()) {
                return Err(invalid(
                    format!("external_wrench[{i}].wrench"),
                    "must be finite",
                ));
            }
            if i > 0 && k.time_s <= keyframes[i - 1].time_s {
                return Err(invalid(
                    format!("external_wrench[{i}].time_s"),
                    "keyframe times must increase strictly",
                ));
            }
        }
        Ok(Self { keyframes })
    }

    /// The keyframes.
    pub fn keyframes(&self) -> &[WrenchKeyframe] {
        &self.keyframes
    }

    /// The wrench at `time_s`: `[fx N, fy N, tz N m]`, world frame.
    pub fn at(&self, time_s: f64) -> [f64; 3] {
        let k = &self.keyframes;
        match k.len() {
            0 => [0.0; 3],
            _ if time_s <= k[0].time_s => k[0].wrench,
            n if time_s >= k[n - 1].time_s => k[n - 1].wrench,
            _ => {
                // k[i - 1].time_s < time_s < k[i].time_s
                let i = k.partition_point(|f| f.time_s <= time_s);
                let (a, b) = (k[i - 1], k[i]);
                let w = (time_s - a.time_s) / (b.time_s - a.time_s);
                std::array::from_fn(|j| a.wrench[j] + w * (b.wrench[j] - a.wrench[j]))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrench_is_interpolated_and_held_at_the_ends() {
        let s = WrenchSchedule::new(vec![
            WrenchKeyframe {
                time_s: 1.0,
                wrench: [0.0, 2.0, -1.0],
            },
            WrenchKeyframe {
                time_s: 3.0,
                wrench: [4.0, 2.0, 1.0],
            },
        ])
        .expect("schedule");
        assert_eq!(s.at(0.0), [0.0, 2.0, -1.0]);
        assert_eq!(s.at(2.0), [2.0, 2.0, 0.0]);
        assert_eq!(s.at(2.5), [3.0, 2.0, 0.5]);
        assert_eq!(s.at(9.0), [4.0, 2.0, 1.0]);
        assert_eq!(WrenchSchedule::none().at(1.0), [0.0; 3]);
    }

    #[test]
    fn unordered_or_non_finite_keyframes_are_refused() {
        let k = |t: f64, w: f64| WrenchKeyframe {
            time_s: t,
            wrench: [w, 0.0, 0.0],
        };
        assert!(WrenchSchedule::new(vec![k(1.0, 0.0), k(1.0, 1.0)]).is_err());
        assert!(WrenchSchedule::new(vec![k(0.0, f64::NAN)]).is_err());
        assert!(WrenchSchedule::new(vec![k(f64::INFINITY, 0.0)]).is_err());
    }
}
