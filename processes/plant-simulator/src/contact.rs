//! The normal contact of a fingertip (thesis eq. 4.4): a Kelvin-Voigt spring-damper on the
//! penetration, or its unilateral variant that cannot pull ([`ContactKind`], `[hand]`'s).

pub use dexpipe_world::ContactKind;

/// The viscoelastic normal contact of one finger.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactModel {
    /// Elastic coefficient k_c, N/m.
    pub stiffness_n_per_m: f64,
    /// Viscous coefficient b_c, N s/m.
    pub damping_ns_per_m: f64,
    /// Thesis model or unilateral.
    pub kind: ContactKind,
}

impl ContactModel {
    /// The contact force for penetration `penetration_m` (> 0 inside the surface) changing at
    /// `penetration_rate_m_per_s`, N (0 outside).
    pub fn force_n(&self, penetration_m: f64, penetration_rate_m_per_s: f64) -> f64 {
        if penetration_m < 0.0 {
            return 0.0;
        }
        let f = self.stiffness_n_per_m * penetration_m
            + self.damping_ns_per_m * penetration_rate_m_per_s;
        match self.kind {
            ContactKind::KelvinVoigt => f,
            ContactKind::Unilateral => f.max(0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unilateral_never_pulls_kelvin_voigt_does() {
        let model = |kind| ContactModel {
            stiffness_n_per_m: 1e4,
            damping_ns_per_m: 300.0,
            kind,
        };
        // 0.1 mm in, withdrawing at 0.05 m/s: 1 N - 15 N.
        let kv = model(ContactKind::KelvinVoigt).force_n(1e-4, -0.05);
        assert!((kv + 14.0).abs() < 1e-12, "{kv}");
        assert_eq!(model(ContactKind::Unilateral).force_n(1e-4, -0.05), 0.0);
        assert_eq!(model(ContactKind::KelvinVoigt).force_n(-1e-6, 1.0), 0.0);
    }
}
