//! Each finger's phase portrait (velocity against position, thesis ch. 4's figures) as the tap
//! draws it: a trail of the last [`TRAIL_S`] of plant states, one point every
//! [`DECIMATION`] states, logged as one line strip per finger every [`DECIMATION`] states.

use std::collections::VecDeque;

use ipc_types::{PlantState, MAX_FINGERS};

/// How many plant states one trail point stands for (and how often the trails are logged).
pub const DECIMATION: u64 = 20;
/// Points kept per finger.
pub const TRAIL_POINTS: usize = 100;
/// The trail's length in seconds at the default 1 kHz plant rate.
pub const TRAIL_S: f64 = (TRAIL_POINTS as u64 * DECIMATION) as f64 / 1000.0;

/// The trails of every finger.
#[derive(Debug, Default)]
pub struct PhasePortraits {
    states: u64,
    trails: [VecDeque<[f32; 2]>; MAX_FINGERS],
}

impl PhasePortraits {
    /// Takes one plant state; every [`DECIMATION`]th one adds a point (position mm, velocity
    /// mm/s) to each finger's trail and returns the trails to log, one per finger of the state.
    /// Non-finite values (a bad message that passed validation would not have them) are skipped.
    pub fn push(&mut self, state: &PlantState) -> Option<Vec<Vec<[f32; 2]>>> {
        self.states += 1;
        if self.states % DECIMATION != 1 {
            return None;
        }
        let fingers = (state.num_fingers as usize).min(MAX_FINGERS);
        for (finger, trail) in state.fingers[..fingers].iter().zip(&mut self.trails) {
            let point = [
                (finger.position_m * 1e3) as f32,
                (finger.velocity_m_per_s * 1e3) as f32,
            ];
            if !point.iter().all(|v| v.is_finite()) {
                continue;
            }
            if trail.len() == TRAIL_POINTS {
                trail.pop_front();
            }
            trail.push_back(point);
        }
        Some(
            self.trails[..fingers]
                .iter()
                .map(|t| t.iter().copied().collect())
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::Message;

    fn state(position_m: f64, velocity_m_per_s: f64) -> PlantState {
        let mut state = PlantState::zeroed();
        state.num_fingers = 2;
        for finger in &mut state.fingers[..2] {
            finger.position_m = position_m;
            finger.velocity_m_per_s = velocity_m_per_s;
        }
        state
    }

    #[test]
    fn every_twentieth_state_adds_a_point_and_the_trail_keeps_the_last_ones() {
        let mut portraits = PhasePortraits::default();
        let mut logged = Vec::new();
        for i in 0..(DECIMATION * (TRAIL_POINTS as u64 + 5)) {
            if let Some(strips) = portraits.push(&state(i as f64 * 1e-3, 2e-3)) {
                logged.push(strips);
            }
        }
        assert_eq!(logged.len(), TRAIL_POINTS + 5);
        let last = logged.last().expect("logged");
        assert_eq!(last.len(), 2, "one strip per finger of the state");
        assert_eq!(last[0].len(), TRAIL_POINTS);
        // mm and mm/s; the oldest points have left the trail.
        let newest = last[0][TRAIL_POINTS - 1];
        assert_eq!(
            newest,
            [(DECIMATION * (TRAIL_POINTS as u64 + 4)) as f32, 2.0]
        );
        assert_eq!(last[0][0][0], (DECIMATION * 5) as f32);
    }

    #[test]
    fn a_non_finite_point_is_left_out() {
        let mut portraits = PhasePortraits::default();
        let strips = portraits
            .push(&state(f64::NAN, 0.0))
            .expect("the first state logs");
        assert!(strips.iter().all(Vec::is_empty));
    }
}
