//! The controller design of Theorem 4.5.1 (and the saturated extension of sec. 4.7).

/// Why a design request cannot be met.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// An input is not a finite number in its range.
    #[error("invalid design input `{field}`: {reason}")]
    InvalidInput { field: &'static str, reason: String },
    /// A constraint of the theorem cannot be met with the request; `constraint` names it,
    /// e.g. `(4.18) gamma1 with margin`.
    #[error("constraint {constraint} cannot be met: {detail}")]
    Infeasible {
        constraint: &'static str,
        detail: String,
    },
}

/// The free choices of the design: also the controller's settings table
/// `[processes.contact-controller.settings.design]` (every key optional) and the `design`
/// object of `dexpipe-tool design-controller`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DesignChoices {
    /// p1 of P_o (only the ratio p2/p1 matters: the level sets scale with P).
    pub p1: f64,
    /// p2 of P_o, 0 < p2 < p1.
    pub p2: f64,
    /// Wanted margin of robustness epsilon: distance in the phase plane (x1 in m, x2 in m/s)
    /// between the level set L_VF(r) and the line l_gamma1, m.
    pub margin_m: f64,
    /// Force gain k_f; `None` = the centre of the interval where Q_F > 0.
    pub kf: Option<f64>,
    /// Position gain k_p, N/m; `None` = m * 1 s^-2 (the thesis's 1 N/mm at unit mass).
    pub kp_n_per_m: Option<f64>,
    /// Position damping k_d, N s/m; `None` = 2 sqrt(k_p m), critical damping in free space.
    pub kd_ns_per_m: Option<f64>,
    /// Position set-point x1^d, m; `None` = `x1d_factor` times the lower bound of (4.8).
    pub x1d_m: Option<f64>,
    /// Used when `x1d_m` is `None`; > 1.
    pub x1d_factor: f64,
    /// Whether the derived x1^d (`x1d_m` = `None`) is capped where the position controller
    /// alone would push f_c^d (x1^P <= x1^F). The thesis does not cap: its Table 4.1 is
    /// `x1d_factor` = 2 with k_p = 2 N/mm (per unit mass) and no cap.
    pub x1d_capped: bool,
    /// Where gamma1 lies in its interval (0, gamma1_max), in (0, 1).
    pub gamma1_fraction: f64,
    /// Where gamma2 lies in its interval (4.10), in (0, 1).
    pub gamma2_fraction: f64,
    /// Saturated controllers of sec. 4.7 wanted.
    pub saturated: bool,
    /// Saturation level u_P of the position controller, N; `None` = f_c^d.
    pub position_saturation_n: Option<f64>,
    /// Extra damping k of the saturated position controller, N s/m; `None` = u_P / x2*, so
    /// that the free-space speed under saturation is at most the admissible impact velocity.
    pub saturated_damping_ns_per_m: Option<f64>,
    /// Saturation level u_F of the force controller, N; `None` = 2 f_c^d.
    pub force_saturation_n: Option<f64>,
    /// Whether the contact detection low-passes the measured force (time constant from the
    /// force noise). `false`: the thesis's bare hysteresis on the raw measurement (sec. 4.4.3).
    pub detection_filter: bool,
}

impl Default for DesignChoices {
    /// p2/p1 = 1/400 (the ratio that reproduces the k_f and x2* columns of thesis Table
    /// 4.1), no margin beyond the level set, the gains from their rules, unsaturated.
    fn default() -> Self {
        Self {
            p1: 1.0,
            p2: 1.0 / 400.0,
            margin_m: 0.0,
            kf: None,
            kp_n_per_m: None,
            kd_ns_per_m: None,
            x1d_m: None,
            x1d_factor: 2.0,
            x1d_capped: true,
            gamma1_fraction: 0.5,
            gamma2_fraction: 0.5,
            saturated: false,
            position_saturation_n: None,
            saturated_damping_ns_per_m: None,
            force_saturation_n: None,
            detection_filter: true,
        }
    }
}

/// What the designer is given: the contact and the finger (in a pipeline, `[hand]`'s), the
/// task and the free choices. An invalid input is named as in the settings: `design.p2` for a
/// choice, the request's own field name otherwise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignRequest {
    /// Contact stiffness k_c, N/m.
    pub kc_n_per_m: f64,
    /// Contact damping b_c, N s/m.
    pub bc_ns_per_m: f64,
    /// Moving mass m, kg (the thesis uses a unit mass in N, mm, s: 1000 kg in SI).
    pub mass_kg: f64,
    /// Desired contact force f_c^d, N.
    pub force_setpoint_n: f64,
    /// Standard deviation of the force measurement the controller will see, N (0 = none);
    /// sets the contact-detection filter.
    pub force_noise_sigma_n: f64,
    /// Control period, s.
    pub control_period_s: f64,
    /// The free choices.
    pub choices: DesignChoices,
}

impl DesignRequest {
    /// A request with the default free choices, noise-free, at 1 kHz.
    pub fn new(kc_n_per_m: f64, bc_ns_per_m: f64, mass_kg: f64, force_setpoint_n: f64) -> Self {
        Self {
            kc_n_per_m,
            bc_ns_per_m,
            mass_kg,
            force_setpoint_n,
            force_noise_sigma_n: 0.0,
            control_period_s: 1e-3,
            choices: DesignChoices::default(),
        }
    }
}

/// One checked constraint: `value` must be `relation` `bound`.
#[derive(Debug, Clone, PartialEq)]
pub struct ConstraintCheck {
    /// Thesis equation, e.g. `(4.10) gamma2 upper`.
    pub constraint: &'static str,
    /// What is compared.
    pub description: &'static str,
    /// Left-hand side.
    pub value: f64,
    /// `>`, `<`, `>=`, `<=`, `!=`.
    pub relation: &'static str,
    /// Right-hand side.
    pub bound: f64,
    /// Whether it holds.
    pub satisfied: bool,
}

fn check(
    constraint: &'static str,
    description: &'static str,
    value: f64,
    relation: &'static str,
    bound: f64,
) -> ConstraintCheck {
    let satisfied = value.is_finite()
        && bound.is_finite()
        && match relation {
            ">" => value > bound,
            "<" => value < bound,
            ">=" => value >= bound,
            "<=" => value <= bound,
            _ => value != bound,
        };
    ConstraintCheck {
        constraint,
        description,
        value,
        relation,
        bound,
        satisfied,
    }
}

/// The saturation levels of sec. 4.7.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturation {
    /// u_P, N.
    pub position_saturation_n: f64,
    /// k, N s/m.
    pub damping_ns_per_m: f64,
    /// u_F, N.
    pub force_saturation_n: f64,
}

/// The designed controller: every parameter of the hybrid controller and the quantities of
/// the proof, in SI.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// The request it answers.
    pub request: DesignRequest,
    /// k_p, N/m.
    pub kp_n_per_m: f64,
    /// k_d, N s/m.
    pub kd_ns_per_m: f64,
    /// k_f (dimensionless).
    pub kf: f64,
    /// Interval of k_f where Q_F > 0.
    pub kf_interval: (f64, f64),
    /// x1^d, m.
    pub x1d_m: f64,
    /// x1^P = k_p x1^d / (k_p + k_c), rest point of the position controller in contact, m.
    pub x1p_m: f64,
    /// x1^F = f_c^d / k_c, rest point of the force controller, m.
    pub x1f_m: f64,
    /// gamma1, N.
    pub gamma1_n: f64,
    /// Admissible interval of gamma1 with the wanted margin (0, gamma1_max).
    pub gamma1_interval_n: (f64, f64),
    /// gamma2, N.
    pub gamma2_n: f64,
    /// Interval (4.10) of gamma2.
    pub gamma2_interval_n: (f64, f64),
    /// x2*: the admissible impact velocity, where L_VF(r) touches the surface x1 = 0, m/s.
    pub impact_velocity_max_m_per_s: f64,
    /// Achieved margin epsilon (phase-plane distance of l_gamma1 from L_VF(r)), m.
    pub margin_m: f64,
    /// The same margin as a force: min f_c over L_VF(r) minus gamma1, N.
    pub margin_force_n: f64,
    /// The largest margin any gamma1 > 0 allows, m.
    pub margin_max_m: f64,
    /// Range of the contact force over L_VF(r), N.
    pub level_set_force_range_n: (f64, f64),
    /// beta of (4.11), rad.
    pub beta_rad: f64,
    /// theta = beta - pi/2 of (4.11), rad.
    pub theta_rad: f64,
    /// a, b, c of P_F = (1/2) [[a, c], [c, b]].
    pub abc: (f64, f64, f64),
    /// r of (4.17): the level of L_VF(r), in the units of V_F (P scaled by p1, p2).
    pub level_r: f64,
    /// Time constant of the contact-detection force filter, s (0 = unfiltered: no noise, or
    /// `detection_filter` off).
    pub detection_filter_time_constant_s: f64,
    /// Saturation levels when the saturated controllers were asked for.
    pub saturation: Option<Saturation>,
    /// Every constraint of the theorem, evaluated.
    pub checks: Vec<ConstraintCheck>,
}

impl Design {
    /// V_F(x) with x = (x1, x2) in m and m/s.
    pub fn lyapunov_force(&self, x1_m: f64, x2_m_per_s: f64) -> f64 {
        let (a, b, c) = self.abc;
        let z1 = x1_m - self.x1f_m;
        let z2 = x2_m_per_s;
        0.5 * (a * z1 * z1 + 2.0 * c * z1 * z2 + b * z2 * z2)
    }
}

fn positive(field: &'static str, v: f64) -> Result<f64, DesignError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(DesignError::InvalidInput {
            field,
            reason: format!("must be a finite positive number, got {v}"),
        })
    }
}

fn fraction(field: &'static str, v: f64) -> Result<f64, DesignError> {
    if v.is_finite() && v > 0.0 && v < 1.0 {
        Ok(v)
    } else {
        Err(DesignError::InvalidInput {
            field,
            reason: format!("must lie strictly between 0 and 1, got {v}"),
        })
    }
}

fn infeasible(constraint: &'static str, detail: String) -> DesignError {
    DesignError::Infeasible { constraint, detail }
}

/// Designs the hybrid controller of thesis sec. 4.5 (Theorem 4.5.1), following the steps of
/// sec. 4.6, and checks every constraint.
///
/// With the mass made explicit the closed loops are (4.13) and (4.14) divided by `m`, so the
/// Q_F condition reads with k_f / m; beta and every geometric quantity depend on k_c / b_c
/// (1/s) only and are the same in mm or m.
///
/// Corrections to the printed thesis, derived here:
/// - the tangent of L_VF(r) parallel to l_gamma is at force f_c^d - sqrt(k_c^2 + b_c^2)
///   sqrt(2 r / p1) (the force gradient (k_c, b_c) is the p1 eigenvector of P_F); (4.18)
///   prints k_c instead of sqrt(k_c^2 + b_c^2), which is close only for k_c >> b_c (1/s);
/// - the margin epsilon is a Euclidean phase-plane distance as in sec. 4.7.5, so gamma1 <=
///   f_min - epsilon sqrt(k_c^2 + b_c^2);
/// - (4.12)'s relation for c prints (sin beta + cos beta) where the rotation gives
///   sin beta cos beta; a, b, c are computed from P_o rotated by theta = beta - pi/2;
/// - (4.15) is exactly the condition for some k_f to make det Q_F > 0; (4.16) always holds
///   for p2 > 0 (equality needs p2 = 0). Both are checked anyway.
pub fn design(request: &DesignRequest) -> Result<Design, DesignError> {
    let kc = positive("kc_n_per_m", request.kc_n_per_m)?;
    let bc = positive("bc_ns_per_m", request.bc_ns_per_m)?;
    let m = positive("mass_kg", request.mass_kg)?;
    let fd = positive("force_setpoint_n", request.force_setpoint_n)?;
    let p1 = positive("design.p1", request.choices.p1)?;
    let p2 = positive("design.p2", request.choices.p2)?;
    let period = positive("control_period_s", request.control_period_s)?;
    if !(request.choices.margin_m.is_finite() && request.choices.margin_m >= 0.0) {
        return Err(DesignError::InvalidInput {
            field: "design.margin_m",
            reason: format!(
                "must be finite and non-negative, got {}",
                request.choices.margin_m
            ),
        });
    }
    if !(request.force_noise_sigma_n.is_finite() && request.force_noise_sigma_n >= 0.0) {
        return Err(DesignError::InvalidInput {
            field: "force_noise_sigma_n",
            reason: format!(
                "must be finite and non-negative, got {}",
                request.force_noise_sigma_n
            ),
        });
    }
    let g1_frac = fraction("design.gamma1_fraction", request.choices.gamma1_fraction)?;
    let g2_frac = fraction("design.gamma2_fraction", request.choices.gamma2_fraction)?;
    let mut checks = Vec::new();

    // Step 1: beta, theta (4.11).
    let beta = (-kc / bc).atan();
    let theta = beta - std::f64::consts::FRAC_PI_2;
    let (sb, cb) = beta.sin_cos();
    // Step 2: x1F (4.12).
    let x1f = fd / kc;
    // Step 3: P_F from P_o, the level r (4.17), k_f from Q_F > 0.
    checks.push(check("(4.12) p2 < p1", "p2 of P_o below p1", p2, "<", p1));
    if p2 >= p1 {
        return Err(infeasible(
            "(4.12) p2 < p1",
            format!("p2 = {p2} must be below p1 = {p1}"),
        ));
    }
    let a = p1 * sb * sb + p2 * cb * cb;
    let b = p1 * cb * cb + p2 * sb * sb;
    let c = (p2 - p1) * sb * cb;
    checks.push(check("(4.12) c > 0", "off-diagonal c of P_F", c, ">", 0.0));
    checks.push(check(
        "(4.15)",
        "c / a below b_c / k_c",
        c / a,
        "<",
        bc / kc,
    ));
    if c / a >= bc / kc {
        return Err(infeasible(
            "(4.15)",
            format!("c/a = {} is not below b_c/k_c = {}", c / a, bc / kc),
        ));
    }
    checks.push(check(
        "(4.16)",
        "b_c c differs from k_c b",
        bc * c,
        "!=",
        kc * b,
    ));
    // det Q_F as a quadratic in k = k_f / m: A2 k^2 + A1 k + A0.
    let a2 = -(c * bc - b * kc).powi(2);
    let a1 = 2.0 * a * (c * bc + b * kc) - 4.0 * c * c * kc;
    let a0 = -a * a;
    let disc = a1 * a1 - 4.0 * a2 * a0;
    if !(disc > 0.0 && a2 < 0.0) {
        return Err(infeasible(
            "(4.8) Q_F > 0",
            "no force gain k_f makes Q_F positive definite".into(),
        ));
    }
    let root = disc.sqrt();
    let (k_lo, k_hi) = {
        let r1 = (-a1 + root) / (2.0 * a2);
        let r2 = (-a1 - root) / (2.0 * a2);
        (r1.min(r2) * m, r1.max(r2) * m)
    };
    let kf = match request.choices.kf {
        Some(kf) => positive("design.kf", kf)?,
        None => -a1 / (2.0 * a2) * m,
    };
    let k = kf / m;
    let q11 = 2.0 * c * kc * k;
    let q12 = (b * kc + c * bc) * k - a;
    let q22 = 2.0 * (b * bc * k - c);
    checks.push(check("(4.8) k_f > 0", "force gain", kf, ">", 0.0));
    checks.push(check("(4.8) Q_F > 0", "Q_F[0][0]", q11, ">", 0.0));
    checks.push(check(
        "(4.8) Q_F > 0",
        "det Q_F",
        q11 * q22 - q12 * q12,
        ">",
        0.0,
    ));
    if !(q11 > 0.0 && q11 * q22 - q12 * q12 > 0.0) {
        return Err(infeasible(
            "(4.8) Q_F > 0",
            format!("k_f = {kf} is outside the interval ({k_lo}, {k_hi}) where Q_F > 0"),
        ));
    }
    let r = (a * b - c * c) / (2.0 * b) * x1f * x1f;
    let norm = kc.hypot(bc);
    let half_width_n = norm * (2.0 * r / p1).sqrt();
    let f_min = fd - half_width_n;
    let f_max = fd + half_width_n;
    let margin_max = f_min / norm;
    checks.push(check(
        "(4.18) L_VF(r) above f = 0",
        "lowest force over L_VF(r)",
        f_min,
        ">",
        0.0,
    ));
    if f_min <= 0.0 {
        return Err(infeasible(
            "(4.18) L_VF(r) above f = 0",
            format!(
                "the level set reaches zero force (needs p1/p2 > 2 + (b_c/k_c)^2 = {}, got {})",
                2.0 + (bc / kc).powi(2),
                p1 / p2
            ),
        ));
    }
    // gamma1 with the wanted margin (sec. 4.5.1).
    let g1_max = f_min - request.choices.margin_m * norm;
    checks.push(check(
        "(4.18) gamma1 with margin",
        "largest gamma1 for the wanted margin",
        g1_max,
        ">",
        0.0,
    ));
    if g1_max <= 0.0 {
        return Err(infeasible(
            "(4.18) gamma1 with margin",
            format!(
                "the wanted margin {} m exceeds the largest the level set allows, {margin_max} m",
                request.choices.margin_m
            ),
        ));
    }
    let gamma1 = g1_frac * g1_max;
    checks.push(check("(4.9) gamma1 lower", "gamma1", gamma1, ">", 0.0));
    checks.push(check(
        "(4.9) gamma1 upper",
        "gamma1 below the tangent of L_VF(r)",
        gamma1,
        "<",
        f_min,
    ));

    // Step 4: position controller (4.8).
    let kp = match request.choices.kp_n_per_m {
        Some(v) => positive("design.kp_n_per_m", v)?,
        None => m,
    };
    let kd = match request.choices.kd_ns_per_m {
        Some(v) => positive("design.kd_ns_per_m", v)?,
        None => 2.0 * (kp * m).sqrt(),
    };
    checks.push(check("(4.8) k_p > 0", "position gain", kp, ">", 0.0));
    checks.push(check("(4.8) k_d > 0", "position damping", kd, ">", 0.0));
    let gamma2_lo = c * bc * x1f / b;
    let x1d_min = gamma2_lo * (kp + kc) / (kp * kc);
    let x1d = match request.choices.x1d_m {
        Some(v) => positive("design.x1d_m", v)?,
        None => {
            if !(request.choices.x1d_factor.is_finite() && request.choices.x1d_factor > 1.0) {
                return Err(DesignError::InvalidInput {
                    field: "design.x1d_factor",
                    reason: format!(
                        "must be finite and above 1, got {}",
                        request.choices.x1d_factor
                    ),
                });
            }
            let x1d = request.choices.x1d_factor * x1d_min;
            if request.choices.x1d_capped {
                // Not beyond the point where the position controller alone would push f_c^d.
                x1d.min(x1f * (kp + kc) / kp)
            } else {
                x1d
            }
        }
    };
    checks.push(check(
        "(4.8) x1d",
        "position set-point above its lower bound",
        x1d,
        ">",
        x1d_min,
    ));
    if x1d <= x1d_min {
        return Err(infeasible(
            "(4.8) x1d",
            format!("x1d = {x1d} m must exceed {x1d_min} m"),
        ));
    }
    let x1p = kp * x1d / (kp + kc);
    // Step 5: gamma2 (4.10), also below f_c^d (l_gamma2 left of min(x1P, x1F)).
    let gamma2_hi = (kc * x1p).min(fd);
    let gamma2 = gamma2_lo + g2_frac * (gamma2_hi - gamma2_lo);
    checks.push(check(
        "(4.10) gamma2 lower",
        "gamma2 above the line through L_VF(r) on x1 = 0",
        gamma2,
        ">",
        gamma2_lo,
    ));
    checks.push(check(
        "(4.10) gamma2 upper",
        "gamma2 below k_c min(x1P, x1F)",
        gamma2,
        "<",
        gamma2_hi,
    ));
    checks.push(check(
        "(4.9)-(4.10) hysteresis",
        "gamma1 below gamma2",
        gamma1,
        "<",
        gamma2,
    ));
    if !(gamma2 > gamma2_lo && gamma2 < gamma2_hi) {
        return Err(infeasible(
            "(4.10) gamma2",
            format!("the interval ({gamma2_lo}, {gamma2_hi}) N is empty"),
        ));
    }
    let impact = c * x1f / b;

    // Saturated controllers (sec. 4.7, Theorem 4.7.1), in the unit-mass form of the thesis.
    let saturation = if request.choices.saturated {
        let u_p = match request.choices.position_saturation_n {
            Some(v) => positive("design.position_saturation_n", v)?,
            None => fd,
        };
        let k_extra = match request.choices.saturated_damping_ns_per_m {
            Some(v) => positive("design.saturated_damping_ns_per_m", v)?,
            None => u_p / impact,
        };
        let u_f = match request.choices.force_saturation_n {
            Some(v) => positive("design.force_saturation_n", v)?,
            None => 2.0 * fd,
        };
        let (kpn, kdn, kn, kcn, bcn) = (kp / m, kd / m, k_extra / m, kc / m, bc / m);
        let k2p = 1.0 / kdn;
        let k3p = kpn * kpn / kdn + kcn * kdn - kpn * (kn + bcn);
        let k4p = kpn / kdn - kn - bcn;
        let sat_checks = [
            check(
                "(4.7.1) k > 0",
                "extra damping of the saturated position controller",
                k_extra,
                ">",
                0.0,
            ),
            check("(4.7.1) k_f > 1", "force gain", kf, ">", 1.0),
            check(
                "(4.7.1) k3P > 0",
                "k_p^2/k_d + k_c k_d - k_p (k + b_c), per unit mass",
                k3p,
                ">",
                0.0,
            ),
            check(
                "(4.7.1) sqrt(k2P k3P) - k4P > 0",
                "per unit mass",
                (k2p * k3p.max(0.0)).sqrt() - k4p,
                ">",
                0.0,
            ),
            check(
                "(4.7.2) u_F > f_c^d",
                "force saturation above the set-point",
                u_f,
                ">",
                fd,
            ),
            check(
                "(4.7.4) gamma2 < u_P",
                "position saturation can reach gamma2",
                gamma2,
                "<",
                u_p,
            ),
        ];
        for ch in &sat_checks {
            if !ch.satisfied {
                let detail = format!(
                    "{} = {} is not {} {}",
                    ch.description, ch.value, ch.relation, ch.bound
                );
                checks.extend(sat_checks.iter().cloned());
                return Err(infeasible(ch.constraint, detail));
            }
        }
        checks.extend(sat_checks);
        Some(Saturation {
            position_saturation_n: u_p,
            damping_ns_per_m: k_extra,
            force_saturation_n: u_f,
        })
    } else {
        None
    };

    // Contact-detection filter: a first-order low-pass whose stationary noise, six standard
    // deviations, fits in the smaller of gamma2 (free space, f = 0) and f_c^d - gamma1
    // (in contact). Var of y[k+1] = y + alpha (x - y) for white x: sigma^2 alpha / (2 - alpha).
    let gap = gamma2.min(fd - gamma1);
    let tau = if request.choices.detection_filter && request.force_noise_sigma_n > 0.0 {
        let g = (gap / (6.0 * request.force_noise_sigma_n)).powi(2);
        let alpha = 2.0 * g / (1.0 + g);
        if alpha >= 1.0 {
            0.0
        } else {
            -period / (1.0 - alpha).ln()
        }
    } else {
        0.0
    };
    let margin_force = f_min - gamma1;
    Ok(Design {
        request: *request,
        kp_n_per_m: kp,
        kd_ns_per_m: kd,
        kf,
        kf_interval: (k_lo, k_hi),
        x1d_m: x1d,
        x1p_m: x1p,
        x1f_m: x1f,
        gamma1_n: gamma1,
        gamma1_interval_n: (0.0, g1_max),
        gamma2_n: gamma2,
        gamma2_interval_n: (gamma2_lo, gamma2_hi),
        impact_velocity_max_m_per_s: impact,
        margin_m: margin_force / norm,
        margin_force_n: margin_force,
        margin_max_m: margin_max,
        level_set_force_range_n: (f_min, f_max),
        beta_rad: beta,
        theta_rad: theta,
        abc: (a, b, c),
        level_r: r,
        detection_filter_time_constant_s: tau,
        saturation,
        checks,
    })
}

/// The quantities of the proof of Theorem 4.7.1 (secs. 4.7.1-4.7.5, the saturated
/// controllers), evaluated as the thesis prints them, in its units: every force and gain
/// divided by the mass (unit mass), lengths in mm, so `k_c` reads in N/mm per unit mass and
/// the thresholds come back in N.
#[derive(Debug, Clone, PartialEq)]
pub struct SaturatedProof {
    /// theta_P in (0, 1): half its upper bound min{1, b_P / (k2P |c2^2 - 2 c1 c2|)}.
    pub theta_p: f64,
    /// theta_F in (0, 1): half its upper bound (sec. 4.7.3).
    pub theta_f: f64,
    /// k1P..k5P of (4.21).
    pub k_position: [f64; 5],
    /// k1F..k6F of (4.24).
    pub k_force: [f64; 6],
    /// a_P, b_P, c_P of V_P.
    pub abc_position: (f64, f64, f64),
    /// c1, c2 of Remark 4.7.2.
    pub c12: (f64, f64),
    /// a_F, b_F, c_F of V_F.
    pub abc_force: (f64, f64, f64),
    /// c3, c4 of Remark 4.7.4.
    pub c34: (f64, f64),
    /// The radicands under the square roots of a_P and a_F (negative: a_P or a_F undefined).
    pub radicands: (f64, f64),
    /// w̄_P1 (mm) and w̄_P2 of (4.25).
    pub w_position_bar: (f64, f64),
    /// w̄_F1 (mm) and w̄_F2 of (4.30).
    pub w_force_bar: (f64, f64),
    /// Sec. 4.7.4: k_c (x1^d - w̄_P1) <= gamma2 <= k_c x1^P, N.
    pub gamma2_interval_n: (f64, f64),
    /// (4.35): 0 <= gamma1 <= k_c (x1^d - w̄_P1 + 2 w̄_F1), N.
    pub gamma1_interval_n: (f64, f64),
    /// x2* = -(k_c / b_c)(x1^d - w̄_P1 + w̄_F1), mm/s, as printed.
    pub impact_velocity_mm_per_s: f64,
    /// epsilon_max of sec. 4.7.5 with the design's gamma1, mm.
    pub margin_max_mm: f64,
    /// Every condition of secs. 4.7.3-4.7.4, evaluated (not enforced).
    pub checks: Vec<ConstraintCheck>,
}

/// V = 1/2 w' [[a, c], [c, b]] w + ... of secs. 4.7.1-4.7.2 from the k's of (4.21) / (4.24):
/// (a, b, c, c_odd, c_even, radicand of a); NaN where the thesis's square roots have negative
/// arguments.
fn saturated_lyapunov(k1: f64, k2: f64, k3: f64, k4: f64) -> (f64, f64, f64, f64, f64, f64) {
    let s = (k2 * k3).sqrt();
    let radicand =
        k1 * k1 * k4 * k4 - k2 * k2 * k3 * k3 - 2.0 * k1 * k1 * k4 * s + 2.0 * k1 * k2 * k3 * s;
    let root = radicand.sqrt();
    let a = 2.0 * k1 * k4 * k4 - 4.0 * k1 * k4 * s
        + k1 * k2 * k3
        + 2.0 * k2 * k3 * s
        + 2.0 * (k4 - s) * root;
    let b = k2 * k2 * (2.0 * s - k4);
    let c = k2 * k2 * k3;
    let c_odd = -(k1 * k4 - k1 * s + root);
    let c_even = k2 * (s - k4);
    (a, b, c, c_odd, c_even, radicand)
}

/// Evaluates the proof of Theorem 4.7.1 for a saturated design (sec. 4.7.3-4.7.5), as printed.
/// Errors only when the design has no saturation levels.
pub fn saturated_proof(d: &Design) -> Result<SaturatedProof, DesignError> {
    let Some(sat) = d.saturation else {
        return Err(DesignError::InvalidInput {
            field: "design.saturated",
            reason: "the design has no saturation levels".into(),
        });
    };
    let m = d.request.mass_kg;
    // Per unit mass, lengths in mm (the thesis's N, mm, s at unit mass).
    let (kc, bc) = (d.request.kc_n_per_m / m, d.request.bc_ns_per_m / m);
    let (kp, kd, k) = (
        d.kp_n_per_m / m,
        d.kd_ns_per_m / m,
        sat.damping_ns_per_m / m,
    );
    let fd = d.request.force_setpoint_n / m * 1e3;
    let (u_p, u_f) = (
        sat.position_saturation_n / m * 1e3,
        sat.force_saturation_n / m * 1e3,
    );
    let (x1d, x1p) = (d.x1d_m * 1e3, d.x1p_m * 1e3);
    let to_n = |per_mass_mm: f64| per_mass_mm * m * 1e-3;
    let kf = d.kf;

    let kp_ = [
        kp / kd,
        1.0 / kd,
        kp * kp / kd + kc * kd - kp * (k + bc),
        kp / kd - k - bc,
        kc * kd * x1d,
    ];
    let (a_p, b_p, c_p, c1, c2, rad_p) = saturated_lyapunov(kp_[0], kp_[1], kp_[2], kp_[3]);
    let k2f = -1.0 / (bc * (1.0 - kf));
    let k4f = kc / bc - bc;
    let kf_ = [
        kc / bc,
        k2f,
        -(kc * kc / bc) * (1.0 - kf),
        k4f,
        kf * fd * k2f,
        -kf * fd * k4f,
    ];
    let (a_f, b_f, c_f, c3, c4, rad_f) = saturated_lyapunov(kf_[0], kf_[1], kf_[2], kf_[3]);
    // c3 is analytically 0 (k2F k3F = k1F^2, k4F = k1F - b_c); what is left is rounding, and
    // w̄_F1, divided by it, is then infinite rather than a rounding-sized quotient.
    let c3 = if c3.abs() <= 1e-9 * (kf_[0] * kf_[3]).abs() {
        0.0
    } else {
        c3
    };

    let dp1 = (c1 * c1 - 2.0 * c1 * c2).abs();
    let dp2 = (c2 * c2 - 2.0 * c1 * c2).abs();
    let theta_p_max = 1.0f64.min(b_p / (kp_[1] * dp2));
    let theta_p = 0.5 * theta_p_max;
    let w_p1 = kp_[4] * c_p / (theta_p * dp1);
    let w_p2 = kp_[4] * b_p / (theta_p * dp2);
    let df1 = (c3 * c3 - 2.0 * c3 * c4).abs();
    let df2 = (c4 * c4 - 2.0 * c3 * c4).abs();
    let nf2 = (kf_[5] * b_f + kf_[4] * c_f).abs();
    let theta_f_max = 1.0f64.min(nf2 / (kf_[1] * kf_[5].abs() * df2));
    let theta_f = 0.5 * theta_f_max;
    let w_f1 = (kf_[4] * a_f + kf_[5] * c_f).abs() / (theta_f * df1);
    let w_f2 = nf2 / (theta_f * df2);

    let gamma2_interval_n = (to_n(kc * (x1d - w_p1)), to_n(kc * x1p));
    let gamma1_interval_n = (0.0, to_n(kc * (x1d - w_p1 + 2.0 * w_f1)));
    let impact = -(kc / bc) * (x1d - w_p1 + w_f1);
    let gamma1 = d.gamma1_n / m * 1e3;
    let margin_max = (kc * (x1d - w_p1 + 2.0 * w_f1) - gamma1) / kc.hypot(bc);

    let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(f64::MIN_POSITIVE);
    let checks = vec![
        check(
            "(4.7.1) a_P real",
            "radicand under the square root of a_P",
            rad_p,
            ">=",
            0.0,
        ),
        check("(4.7.1) a_P > 0", "a_P of V_P", a_p, ">", 0.0),
        check("(4.7.1) b_P > 0", "b_P of V_P", b_p, ">", 0.0),
        check("(4.7.1) c_P > 0", "c_P of V_P", c_p, ">", 0.0),
        check(
            "Remark 4.7.2",
            "relative gap between a_P and (c1^2 + k3P c_P) / k1P",
            rel(a_p, (c1 * c1 + kp_[2] * c_p) / kp_[0]),
            "<",
            1e-9,
        ),
        check(
            "(4.7.3) a_F real",
            "radicand under the square root of a_F",
            rad_f,
            ">=",
            0.0,
        ),
        check("(4.7.3) a_F > 0", "a_F of V_F", a_f, ">", 0.0),
        // k2F k3F = k1F^2 and k4F = k1F - b_c make c3 vanish identically, so w̄_F1 divides by
        // zero: the check states it for the design at hand.
        check(
            "(4.30) c3 != 0",
            "|c3| / (k1F k4F), w̄_F1's divisor",
            (c3 / (kf_[0] * kf_[3])).abs(),
            ">",
            1e-9,
        ),
        check("(4.7.3) b_F > 0", "b_F of V_F", b_f, ">", 0.0),
        check("(4.7.3) c_F > 0", "c_F of V_F", c_f, ">", 0.0),
        check(
            "Remark 4.7.4",
            "relative gap between a_F and (c3^2 + k3F c_F) / k1F",
            rel(a_f, (c3 * c3 + kf_[2] * c_f) / kf_[0]),
            "<",
            1e-9,
        ),
        check("(4.27)", "w̄_P2 within the linear zone", w_p2, "<=", u_p),
        check("(4.28)", "w̄_P2 above k2P k5P", w_p2, ">=", kp_[1] * kp_[4]),
        check(
            "(4.30)-(4.34)",
            "w̄_F2 within the linear zone",
            w_f2,
            "<=",
            u_f,
        ),
        check(
            "(4.30)-(4.34)",
            "w̄_F2 above k2F |k6F|",
            w_f2,
            ">=",
            kf_[1] * kf_[5].abs(),
        ),
        check(
            "(4.7.4) w̄_F1 <= x1^d - w̄_P1",
            "lower end of the gamma2 interval, mm",
            x1d - w_p1,
            ">=",
            w_f1,
        ),
        check(
            "(4.7.4) x1^d - w̄_P1 <= x1^P",
            "lower end of the gamma2 interval, mm",
            x1d - w_p1,
            "<=",
            x1p,
        ),
        check(
            "(4.7.4) gamma2",
            "the design's gamma2 within k_c (x1^d - w̄_P1) .. k_c x1^P, N",
            d.gamma2_n,
            ">=",
            gamma2_interval_n.0,
        ),
        check(
            "(4.35) gamma1",
            "the design's gamma1 below k_c (x1^d - w̄_P1 + 2 w̄_F1), N",
            d.gamma1_n,
            "<=",
            gamma1_interval_n.1,
        ),
    ];
    Ok(SaturatedProof {
        theta_p,
        theta_f,
        k_position: kp_,
        k_force: kf_,
        abc_position: (a_p, b_p, c_p),
        c12: (c1, c2),
        abc_force: (a_f, b_f, c_f),
        c34: (c3, c4),
        radicands: (rad_p, rad_f),
        w_position_bar: (w_p1, w_p2),
        w_force_bar: (w_f1, w_f2),
        gamma2_interval_n,
        gamma1_interval_n,
        impact_velocity_mm_per_s: impact,
        margin_max_mm: margin_max,
        checks,
    })
}
