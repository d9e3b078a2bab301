//! `[hand]`: the fingers, their contact and the control period.

use crate::InvalidSetting;

/// Most fingers of one hand (the capacity of the streams that carry them).
pub const MAX_FINGERS: usize = 4;

/// The normal contact model of a fingertip (thesis sec. 4.2.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactKind {
    /// Eq. 4.4 as the thesis writes it: `f = k x1 + b x2` while `x1 >= 0` (the damper may
    /// pull while the tip withdraws).
    #[default]
    KelvinVoigt,
    /// The same, but the surface cannot pull: `f = max(0, k x1 + b x2)`.
    Unilateral,
}

/// The hand of a run (`[hand]`): every finger alike.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Hand {
    /// Number of fingers, `1..=MAX_FINGERS`.
    pub fingers: usize,
    /// Each finger's moving mass, kg.
    pub finger_mass_kg: f64,
    /// Contact stiffness `k_c`, N/m.
    pub contact_stiffness_n_per_m: f64,
    /// Contact damping `b_c`, N s/m.
    pub contact_damping_ns_per_m: f64,
    /// The contact model.
    pub contact: ContactKind,
    /// Standard deviation of the fingertip force sensor's noise, N.
    pub force_noise_sigma_n: f64,
    /// The control period: the plant's state and the controller's command rate, s.
    pub control_period_s: f64,
}

impl Default for Hand {
    /// Three fingers of the thesis's sec. 4.6 example in SI: `k_c` = 10 N/mm, `b_c` =
    /// 0.3 N s/mm, unit mass in (N, mm, s) = 1000 kg; an exact sensor; 1 kHz.
    fn default() -> Self {
        Hand {
            fingers: 3,
            finger_mass_kg: 1000.0,
            contact_stiffness_n_per_m: 1e4,
            contact_damping_ns_per_m: 300.0,
            contact: ContactKind::KelvinVoigt,
            force_noise_sigma_n: 0.0,
            control_period_s: 1e-3,
        }
    }
}

impl Hand {
    /// Checks every key (named from the top: `hand.fingers`).
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        if !(1..=MAX_FINGERS).contains(&self.fingers) {
            return Err(InvalidSetting::new(
                "hand.fingers",
                format!("must be in 1..={MAX_FINGERS}, got {}", self.fingers),
            ));
        }
        InvalidSetting::within("hand.finger_mass_kg", self.finger_mass_kg, 1e-6, 1e6)?;
        InvalidSetting::within(
            "hand.contact_stiffness_n_per_m",
            self.contact_stiffness_n_per_m,
            1e-3,
            1e9,
        )?;
        InvalidSetting::within(
            "hand.contact_damping_ns_per_m",
            self.contact_damping_ns_per_m,
            0.0,
            1e9,
        )?;
        InvalidSetting::within(
            "hand.force_noise_sigma_n",
            self.force_noise_sigma_n,
            0.0,
            1e3,
        )?;
        InvalidSetting::within("hand.control_period_s", self.control_period_s, 1e-5, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_hand_is_valid_and_checks_name_their_key() {
        Hand::default().validate().unwrap();
        let h = Hand {
            fingers: 5,
            ..Hand::default()
        };
        assert_eq!(h.validate().unwrap_err().key, "hand.fingers");
        let h = Hand {
            control_period_s: 0.0,
            ..Hand::default()
        };
        assert_eq!(h.validate().unwrap_err().key, "hand.control_period_s");
    }

    #[test]
    fn contact_kinds_are_snake_case() {
        let h: Hand = toml::from_str("contact = \"unilateral\"").unwrap();
        assert_eq!(h.contact, ContactKind::Unilateral);
        assert!(toml::from_str::<Hand>("contact = \"kelvin-voigt\"").is_err());
    }
}
