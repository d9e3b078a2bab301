//! Friction primitives (thesis eq. 1.1, 1.2), the exact planar force-closure tests for two and
//! three contacts, and the Ferrari-Canny grasp quality.
//!
//! A set of frictional point contacts is force closure when its primitive wrenches positively
//! span the planar wrench space `(f_x, f_y, tau_z)` (thesis sec. 1.3.1: the origin lies strictly
//! inside their convex hull). The test used here works on the dual cone: the primitive wrenches
//! `v_1..v_m` fail to positively span R^3 exactly when some plane through the origin leaves all of
//! them on one closed side. When they span R^3 such a plane, if it exists, can be turned until it
//! contains two independent primitive wrenches (an extreme ray of the dual cone is the normal of
//! a facet of the cone they generate), so it suffices to check the planes spanned by every pair
//! `v_a x v_b`: the set is force closure iff at least one such plane exists and every one of them
//! has primitive wrenches strictly on both sides. For six vectors that is 15 planes; nothing is
//! approximated except the tolerance that decides "strictly".
//!
//! Degenerate inputs fall out of the same test: with `mu = 0` the two primitives of a contact
//! coincide (three distinct vectors cannot positively span R^3); coincident contacts and
//! collinear contacts with parallel normals leave all wrenches in one plane or on one side of
//! one; all of them are reported as not force closure. Boundary cases (a plane with wrenches on
//! it but none strictly on one side, e.g. two contacts exactly on the edge of each other's
//! friction cones) are not force closure: force closure is an open condition.

use crate::PlannerError;

/// Relative tolerance below which a dot product with a unit plane normal counts as zero.
pub(crate) const SIDE_TOL: f64 = 1e-10;
/// Relative tolerance below which two primitive wrenches count as parallel (no plane).
const PARALLEL_TOL: f64 = 1e-12;
/// Tolerance on angles in the closed-form two-contact test, rad.
const ANGLE_TOL_RAD: f64 = 1e-10;

/// A frictional point contact in the object plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Contact point in the object frame, m.
    pub position_m: [f64; 2],
    /// Direction of the inward normal `n = [cos theta, sin theta]`, rad (thesis sec. 1.2.2).
    pub normal_rad: f64,
}

impl Contact {
    fn is_finite(&self) -> bool {
        self.position_m.iter().all(|v| v.is_finite()) && self.normal_rad.is_finite()
    }
}

/// The Coulomb friction model of the contacts: coefficient `mu` and cone half-angle
/// `phi = atan(mu)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction {
    mu: f64,
    half_angle_rad: f64,
}

impl Friction {
    /// A friction model with coefficient `mu` (finite, `>= 0`).
    pub fn new(mu: f64) -> Result<Self, PlannerError> {
        if !mu.is_finite() || mu < 0.0 {
            return Err(PlannerError::InvalidFriction(mu));
        }
        Ok(Self {
            mu,
            half_angle_rad: mu.atan(),
        })
    }

    /// The friction coefficient.
    pub fn mu(&self) -> f64 {
        self.mu
    }

    /// The half-angle of the friction cone, `phi = atan(mu)`, rad.
    pub fn half_angle_rad(&self) -> f64 {
        self.half_angle_rad
    }

    /// The unit primitive force directions `[r, l]` bounding the friction cone at a contact whose
    /// inward normal has direction `normal_rad`: `r = [cos(theta - phi), sin(theta - phi)]`
    /// (eq. 1.1) and `l = [cos(theta + phi), sin(theta + phi)]` (eq. 1.2).
    pub fn primitive_directions(&self, normal_rad: f64) -> [[f64; 2]; 2] {
        let (sr, cr) = (normal_rad - self.half_angle_rad).sin_cos();
        let (sl, cl) = (normal_rad + self.half_angle_rad).sin_cos();
        [[cr, sr], [cl, sl]]
    }
}

/// Exact force-closure test for three frictional point contacts in the plane: do the six
/// primitive wrenches positively span the wrench space? Contacts that are not finite are not
/// force closure. The answer does not depend on the order of the contacts or on the frame.
pub fn force_closure_3(contacts: &[Contact; 3], friction: &Friction) -> bool {
    force_closure(contacts, friction)
}

/// Exact force-closure test for any number of frictional point contacts in the plane (the
/// primitive wrenches positively span the wrench space). Fewer than two contacts, or contacts
/// that are not finite, are never force closure.
pub fn force_closure(contacts: &[Contact], friction: &Friction) -> bool {
    if contacts.len() < 2 || !contacts.iter().all(Contact::is_finite) {
        return false;
    }
    let wrenches = normalised_primitive_wrenches(contacts, friction, None);
    positively_spans_r3(&wrenches)
}

/// The closed-form two-contact test (Nguyen): two frictional contacts are force closure iff they
/// are distinct and the line joining them lies strictly inside both friction cones, the fingers
/// either squeezing (each pushes towards the other) or expanding (each pushes away from the
/// other, as two fingers inside a slot of a concave object). It agrees with [`force_closure`] on
/// two contacts.
pub fn force_closure_2(contacts: &[Contact; 2], friction: &Friction) -> bool {
    let [a, b] = contacts;
    if !a.is_finite() || !b.is_finite() {
        return false;
    }
    let d = [
        b.position_m[0] - a.position_m[0],
        b.position_m[1] - a.position_m[1],
    ];
    let scale = 1.0 + norm2(a.position_m).max(norm2(b.position_m));
    if norm2(d) <= 1e-12 * scale {
        return false;
    }
    let limit = friction.half_angle_rad() - ANGLE_TOL_RAD;
    let back = [-d[0], -d[1]];
    // Squeezing: each finger pushes towards the other.
    let squeeze =
        angle_between(d, a.normal_rad) < limit && angle_between(back, b.normal_rad) < limit;
    // Expanding: each pushes away from the other (two fingers inside a slot of a concave object).
    let expand =
        angle_between(back, a.normal_rad) < limit && angle_between(d, b.normal_rad) < limit;
    squeeze || expand
}

/// The Ferrari-Canny grasp quality (epsilon, L1 variant): the radius of the largest ball about the
/// origin of the wrench space inside the convex hull of the primitive wrenches, each scaled to a
/// unit normal force. Torques are taken about `reference_m` (the object's centre) and divided by
/// `length_m` (a characteristic object length, e.g. its radius) so that forces and torques are
/// commensurate. Zero when the grasp is not force closure.
pub fn epsilon_quality(
    contacts: &[Contact],
    friction: &Friction,
    reference_m: [f64; 2],
    length_m: f64,
) -> f64 {
    if contacts.len() < 2
        || !contacts.iter().all(Contact::is_finite)
        || !length_m.is_finite()
        || length_m <= 0.0
        || !reference_m.iter().all(|v| v.is_finite())
    {
        return 0.0;
    }
    let unit_normal_force = 1.0 / friction.half_angle_rad().cos();
    let wrenches = normalised_primitive_wrenches(contacts, friction, Some((reference_m, length_m)));
    if !positively_spans_r3(&wrenches) {
        return 0.0;
    }
    let scaled: Vec<[f64; 3]> = wrenches
        .iter()
        .map(|w| {
            [
                w[0] * unit_normal_force,
                w[1] * unit_normal_force,
                w[2] * unit_normal_force,
            ]
        })
        .collect();
    hull_inradius_about_origin(&scaled).max(0.0)
}

/// The primitive wrenches `(f, (p - c) x f / L)` of `contacts`. Without an explicit reference the
/// centroid of the contacts and their largest distance from it are used, which makes the
/// tolerances of the test independent of the object's size and position.
pub(crate) fn normalised_primitive_wrenches(
    contacts: &[Contact],
    friction: &Friction,
    reference: Option<([f64; 2], f64)>,
) -> Vec<[f64; 3]> {
    let (centre, length) = reference.unwrap_or_else(|| centre_and_extent(contacts));
    // The same operations, in the same order, as the grids' inner loop, so that both decide
    // every triple identically.
    let inv_len = 1.0 / length;
    let mut out = Vec::with_capacity(2 * contacts.len());
    for c in contacts {
        let r = [c.position_m[0] - centre[0], c.position_m[1] - centre[1]];
        for f in friction.primitive_directions(c.normal_rad) {
            out.push([f[0], f[1], (r[0] * f[1] - r[1] * f[0]) * inv_len]);
        }
    }
    out
}

fn centre_and_extent(contacts: &[Contact]) -> ([f64; 2], f64) {
    let (mut cx, mut cy) = (0.0, 0.0);
    for p in contacts {
        cx += p.position_m[0];
        cy += p.position_m[1];
    }
    let m = contacts.len().max(1) as f64;
    cx /= m;
    cy /= m;
    let extent = contacts
        .iter()
        .map(|p| (p.position_m[0] - cx).hypot(p.position_m[1] - cy))
        .fold(0.0, f64::max);
    // Coincident contacts: all torques are zero whatever the length; 1 keeps them finite.
    ([cx, cy], if extent > 0.0 { extent } else { 1.0 })
}

/// Do the vectors positively span R^3? See the module documentation.
pub(crate) fn positively_spans_r3(v: &[[f64; 3]]) -> bool {
    let mut any_plane = false;
    for a in 0..v.len() {
        for b in (a + 1)..v.len() {
            let c = cross3(v[a], v[b]);
            let c2 = dot3(c, c);
            if c2 <= PARALLEL_TOL * PARALLEL_TOL * dot3(v[a], v[a]) * dot3(v[b], v[b]) {
                continue;
            }
            any_plane = true;
            let (mut below, mut above) = (false, false);
            for (m, w) in v.iter().enumerate() {
                if m == a || m == b {
                    continue;
                }
                let d = dot3(c, *w);
                // |d| > tol * |c| * |w| without square roots.
                if d * d > SIDE_TOL * SIDE_TOL * c2 * dot3(*w, *w) {
                    if d < 0.0 {
                        below = true;
                    } else {
                        above = true;
                    }
                    if below && above {
                        break;
                    }
                }
            }
            if !(below && above) {
                return false;
            }
        }
    }
    any_plane
}

/// The smallest distance from the origin to a facet plane of the convex hull of `points`
/// (negative when the origin is outside); 0 when the hull is flat.
fn hull_inradius_about_origin(points: &[[f64; 3]]) -> f64 {
    let mut best = f64::INFINITY;
    let n = points.len();
    for a in 0..n {
        for b in (a + 1)..n {
            for c in (b + 1)..n {
                let ab = sub3(points[b], points[a]);
                let ac = sub3(points[c], points[a]);
                let normal = cross3(ab, ac);
                let len = dot3(normal, normal).sqrt();
                if len <= 1e-12 {
                    continue;
                }
                let normal = [normal[0] / len, normal[1] / len, normal[2] / len];
                let offset = dot3(normal, points[a]);
                let (mut below, mut above) = (false, false);
                for (m, p) in points.iter().enumerate() {
                    if m == a || m == b || m == c {
                        continue;
                    }
                    let s = dot3(normal, *p) - offset;
                    if s > 1e-12 {
                        above = true;
                    } else if s < -1e-12 {
                        below = true;
                    }
                }
                // A facet leaves every point on one side; the origin's distance to it, counted
                // positive when the origin is on the inner side.
                if !above {
                    best = best.min(offset);
                } else if !below {
                    best = best.min(-offset);
                }
            }
        }
    }
    if best.is_finite() {
        best
    } else {
        0.0
    }
}

/// The unsigned angle between the direction of `d` and the direction `theta_rad`, in [0, pi].
fn angle_between(d: [f64; 2], theta_rad: f64) -> f64 {
    let (s, c) = theta_rad.sin_cos();
    let cross = c * d[1] - s * d[0];
    let dot = c * d[0] + s * d[1];
    cross.atan2(dot).abs()
}

fn norm2(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

fn cross3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn fr(mu: f64) -> Friction {
        Friction::new(mu).expect("valid mu")
    }

    fn c(x: f64, y: f64, theta: f64) -> Contact {
        Contact {
            position_m: [x, y],
            normal_rad: theta,
        }
    }

    #[test]
    fn primitives_follow_eq_1_1_and_1_2() {
        let f = fr(0.3);
        let phi = 0.3f64.atan();
        let [r, l] = f.primitive_directions(0.7);
        assert!(
            (r[0] - (0.7 - phi).cos()).abs() < 1e-15 && (r[1] - (0.7 - phi).sin()).abs() < 1e-15
        );
        assert!(
            (l[0] - (0.7 + phi).cos()).abs() < 1e-15 && (l[1] - (0.7 + phi).sin()).abs() < 1e-15
        );
        // Both edges make the angle phi with the normal and satisfy mu |f_n| = |f_t|.
        let n = [0.7f64.cos(), 0.7f64.sin()];
        let t = [-n[1], n[0]];
        for e in [r, l] {
            let fn_ = e[0] * n[0] + e[1] * n[1];
            let ft = e[0] * t[0] + e[1] * t[1];
            assert!((0.3 * fn_.abs() - ft.abs()).abs() < 1e-15);
        }
        assert!(Friction::new(-0.1).is_err());
        assert!(Friction::new(f64::NAN).is_err());
    }

    #[test]
    fn equilateral_grasp_with_friction_is_force_closure_and_not_without() {
        let mut contacts = [c(0.0, 0.0, 0.0); 3];
        for (i, contact) in contacts.iter_mut().enumerate() {
            let a = 2.0 * PI * i as f64 / 3.0;
            *contact = c(a.cos(), a.sin(), a + PI);
        }
        assert!(force_closure_3(&contacts, &fr(0.3)));
        // Normals through one point: no torque about it without friction.
        assert!(!force_closure_3(&contacts, &fr(0.0)));
    }

    #[test]
    fn degenerate_cases_are_not_force_closure() {
        let f = fr(0.5);
        // Coincident points.
        assert!(!force_closure_3(&[c(1.0, 0.0, PI); 3], &f));
        // Collinear contacts on one side with parallel normals.
        assert!(!force_closure_3(
            &[
                c(0.0, 0.0, PI / 2.0),
                c(1.0, 0.0, PI / 2.0),
                c(2.0, 0.0, PI / 2.0)
            ],
            &f
        ));
        // Not finite.
        assert!(!force_closure_3(
            &[
                c(f64::NAN, 0.0, 0.0),
                c(1.0, 0.0, PI),
                c(0.0, 1.0, -PI / 2.0)
            ],
            &f
        ));
        // Two contacts exactly on the edges of each other's cones (boundary): not closure.
        let phi = f.half_angle_rad();
        let a = c(0.0, 0.0, phi);
        let b = c(1.0, 0.0, PI - phi);
        assert!(!force_closure_2(&[a, b], &f));
        assert!(!force_closure(&[a, b], &f));
    }

    #[test]
    fn two_contact_closed_form_agrees_with_wrench_test() {
        let f = fr(0.3);
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut agree = 0;
        for _ in 0..2000 {
            let a = c(rnd() * 2.0 - 1.0, rnd() * 2.0 - 1.0, rnd() * 2.0 * PI);
            let b = c(rnd() * 2.0 - 1.0, rnd() * 2.0 - 1.0, rnd() * 2.0 * PI);
            assert_eq!(
                force_closure_2(&[a, b], &f),
                force_closure(&[a, b], &f),
                "{a:?} {b:?}"
            );
            agree += usize::from(force_closure_2(&[a, b], &f));
        }
        assert!(agree > 0);
        // An antipodal pair is closure for any mu > 0.
        let pair = [c(-1.0, 0.0, 0.0), c(1.0, 0.0, PI)];
        assert!(force_closure_2(&pair, &fr(0.01)));
        assert!(!force_closure_2(&pair, &fr(0.0)));
    }

    #[test]
    fn quality_is_positive_exactly_for_force_closure() {
        let f = fr(0.3);
        let good = [c(1.0, 0.0, PI), c(-0.5, 0.8, -1.0), c(-0.5, -0.8, 1.0)];
        let bad = [c(1.0, 0.0, PI), c(0.9, 0.1, PI), c(0.8, -0.1, PI)];
        assert!(force_closure_3(&good, &f));
        assert!(epsilon_quality(&good, &f, [0.0, 0.0], 1.0) > 0.01);
        assert_eq!(epsilon_quality(&bad, &f, [0.0, 0.0], 1.0), 0.0);
        // More friction never lowers the quality of the same grasp.
        assert!(
            epsilon_quality(&good, &fr(0.6), [0.0, 0.0], 1.0)
                >= epsilon_quality(&good, &f, [0.0, 0.0], 1.0)
        );
    }
}
