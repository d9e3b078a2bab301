//! Grasp analysis (thesis sec. 3.2, Algorithm 2): three criteria evaluated on every translated
//! grasp, each independently of the others; a grasp is discarded when two or more of them
//! fail for more than two consecutive images.

use grasp_planner::{force_closure_3, Contact, Friction};

use crate::geometry::{
    angle_between_rad, distance_px, inward_normal_rad, perimeter_px, ContourMoments,
    ContourPosition, Point,
};
use crate::grasp::GraspKind;
use crate::TrackError;

/// The criteria; bit `i` of [`Verdict::failed`] is criterion `i`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Criterion {
    /// The translated points lie on the new contour: refinement moved none of them farther
    /// than the contact tolerance.
    Contact = 0,
    /// The grasp is still force closure with the new contour's normals (two fingers: the grasp
    /// line inside both friction cones, the fingers pushing towards each other or, for an
    /// expansion grasp, away from each other; three: grasp-planner's exact test).
    Closure = 1,
    /// The view is consistent with the reference view: the object's elongation and the
    /// grasp's width relative to `sqrt(area)` changed by less than their tolerances (an object
    /// swapped or occluded changes both).
    Consistency = 2,
}

impl Criterion {
    /// All criteria, in bit order.
    pub const ALL: [Criterion; 3] = [
        Criterion::Contact,
        Criterion::Closure,
        Criterion::Consistency,
    ];

    /// Its bit in [`Verdict::failed`].
    pub fn bit(self) -> u32 {
        1 << (self as u32)
    }

    /// Its name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Criterion::Contact => "contact",
            Criterion::Closure => "closure",
            Criterion::Consistency => "consistency",
        }
    }
}

/// Tolerances of the analysis.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnalysisSettings {
    /// Contact criterion: largest refinement displacement, px ...
    pub contact_tolerance_px: f64,
    /// ... or this fraction of `sqrt(area)`, whichever is larger.
    pub contact_tolerance_fraction: f64,
    /// Consistency criterion: largest change of the elongation `λ_min / λ_max`.
    pub elongation_tolerance: f64,
    /// Consistency criterion: largest relative change of the grasp width over `sqrt(area)`.
    pub width_tolerance: f64,
    /// A grasp is discarded when two or more criteria failed on more than this many
    /// consecutive views (the thesis: two).
    pub max_failing_views: u32,
}

impl Default for AnalysisSettings {
    fn default() -> Self {
        Self {
            contact_tolerance_px: 3.0,
            contact_tolerance_fraction: 0.04,
            elongation_tolerance: 0.2,
            width_tolerance: 0.25,
            max_failing_views: 2,
        }
    }
}

impl AnalysisSettings {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), TrackError> {
        for (key, v) in [
            ("contact_tolerance_px", self.contact_tolerance_px),
            (
                "contact_tolerance_fraction",
                self.contact_tolerance_fraction,
            ),
            ("elongation_tolerance", self.elongation_tolerance),
            ("width_tolerance", self.width_tolerance),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(TrackError::Settings(format!(
                    "analysis.{key}: {v} must be positive and finite"
                )));
            }
        }
        Ok(())
    }
}

/// What the analysis of one view found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Verdict {
    /// Bit `i` set when criterion `i` failed on this view.
    pub failed: u32,
    /// Consecutive views, this one included, on which two or more criteria failed.
    pub failing_views: u32,
    /// The grasp is to be discarded (and a new one synthesised).
    pub discard: bool,
}

impl Verdict {
    /// The names of the failed criteria.
    pub fn failed_names(&self) -> Vec<&'static str> {
        Criterion::ALL
            .iter()
            .filter(|c| self.failed & c.bit() != 0)
            .map(|c| c.name())
            .collect()
    }
}

/// The view a grasp was synthesised on, as the analysis compares against it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ReferenceShape {
    pub elongation: f64,
    pub width_over_scale: f64,
}

impl ReferenceShape {
    pub fn of(moments: &ContourMoments, points: &[Point]) -> Self {
        Self {
            elongation: moments.elongation,
            width_over_scale: max_width_px(points) / moments.scale_px(),
        }
    }
}

fn max_width_px(points: &[Point]) -> f64 {
    let mut w: f64 = 0.0;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            w = w.max(distance_px(*a, *b));
        }
    }
    w
}

/// The analyser: the criteria and the count of consecutive failing views.
#[derive(Debug, Clone)]
pub struct Analyser {
    settings: AnalysisSettings,
    friction: Friction,
    normal_window_fraction: f64,
    failing_views: u32,
}

impl Analyser {
    /// An analyser for contacts with friction `mu`, normals estimated over
    /// `normal_window_fraction` of the perimeter (as in synthesis).
    pub fn new(
        settings: AnalysisSettings,
        mu: f64,
        normal_window_fraction: f64,
    ) -> Result<Self, TrackError> {
        settings.validate()?;
        let friction = Friction::new(mu).map_err(|err| TrackError::Settings(err.to_string()))?;
        Ok(Self {
            settings,
            friction,
            normal_window_fraction,
            failing_views: 0,
        })
    }

    /// Forgets the failing views (after a new grasp was synthesised).
    pub fn reset(&mut self) {
        self.failing_views = 0;
    }

    /// A view on which the grasp could not be translated at all: every criterion failed.
    pub fn untranslatable(&mut self) -> Verdict {
        self.count(Criterion::ALL.iter().map(|c| c.bit()).sum())
    }

    /// Evaluates the translated grasp of `kind` at `positions` on `contour` (refined onto
    /// it), refinement having moved the points at most `displacement_px`.
    pub(crate) fn evaluate(
        &mut self,
        contour: &[Point],
        moments: &ContourMoments,
        positions: &[ContourPosition],
        kind: GraspKind,
        displacement_px: f64,
        reference: &ReferenceShape,
    ) -> Verdict {
        let mut failed = 0;
        let tolerance = self
            .settings
            .contact_tolerance_px
            .max(self.settings.contact_tolerance_fraction * moments.scale_px());
        if displacement_px.is_nan() || displacement_px > tolerance {
            failed |= Criterion::Contact.bit();
        }
        if !self.closure(contour, moments, positions, kind) {
            failed |= Criterion::Closure.bit();
        }
        let mut points = [[0.0; 2]; crate::grasp::MAX_FINGERS];
        for (p, pos) in points.iter_mut().zip(positions) {
            *p = pos.point;
        }
        let now = ReferenceShape::of(moments, &points[..positions.len()]);
        let width_change =
            (now.width_over_scale - reference.width_over_scale).abs() / reference.width_over_scale;
        if !((now.elongation - reference.elongation).abs() <= self.settings.elongation_tolerance
            && width_change <= self.settings.width_tolerance)
        {
            failed |= Criterion::Consistency.bit();
        }
        self.count(failed)
    }

    fn count(&mut self, failed: u32) -> Verdict {
        if failed.count_ones() >= 2 {
            self.failing_views += 1;
        } else {
            self.failing_views = 0;
        }
        Verdict {
            failed,
            failing_views: self.failing_views,
            discard: self.failing_views > self.settings.max_failing_views,
        }
    }

    fn closure(
        &self,
        contour: &[Point],
        moments: &ContourMoments,
        positions: &[ContourPosition],
        kind: GraspKind,
    ) -> bool {
        let half_window_px = self.normal_window_fraction * perimeter_px(contour);
        let mut contacts = [Contact {
            position_m: [0.0; 2],
            normal_rad: 0.0,
        }; crate::grasp::MAX_FINGERS];
        for (slot, pos) in contacts.iter_mut().zip(positions) {
            *slot = Contact {
                position_m: pos.point,
                normal_rad: inward_normal_rad(contour, *pos, half_window_px, moments.orientation),
            };
        }
        match positions.len() {
            2 => pair_inside_cones(
                &contacts[0],
                &contacts[1],
                kind,
                self.friction.half_angle_rad(),
            ),
            3 => force_closure_3(&[contacts[0], contacts[1], contacts[2]], &self.friction),
            _ => grasp_planner::force_closure(&contacts[..positions.len()], &self.friction),
        }
    }
}

/// The angles between each contact's inward normal and the line its finger pushes along: towards
/// the other finger for a squeezing grasp, away from it for an expansion grasp (the fingers
/// open inside a slot). `None` for coincident contacts.
pub(crate) fn push_angles_rad(a: &Contact, b: &Contact, kind: GraspKind) -> Option<[f64; 2]> {
    let d = [
        b.position_m[0] - a.position_m[0],
        b.position_m[1] - a.position_m[1],
    ];
    if d == [0.0, 0.0] {
        return None;
    }
    let towards = d[1].atan2(d[0]);
    let away = towards + std::f64::consts::PI;
    let (push_a, push_b) = match kind {
        GraspKind::Squeezing => (towards, away),
        GraspKind::Expansion => (away, towards),
    };
    Some([
        angle_between_rad(a.normal_rad, push_a),
        angle_between_rad(b.normal_rad, push_b),
    ])
}

/// The two-finger test: the line between the contacts inside both friction cones, each finger
/// pushing towards the other (squeezing) or away from it (expansion).
pub(crate) fn pair_inside_cones(
    a: &Contact,
    b: &Contact,
    kind: GraspKind,
    half_angle_rad: f64,
) -> bool {
    push_angles_rad(a, b, kind).is_some_and(|angles| angles.iter().all(|&x| x < half_angle_rad))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::geometry::nearest_on_contour;
    use crate::test_shapes::{densify, notched_triangle, place, NOTCH_WALLS_UNITS};

    const SQUEEZING: GraspKind = GraspKind::Squeezing;

    fn at(contour: &[Point], points: &[Point]) -> Vec<ContourPosition> {
        points
            .iter()
            .map(|&p| nearest_on_contour(contour, p).unwrap().0)
            .collect()
    }

    fn rect() -> Vec<Point> {
        let mut v = Vec::new();
        for x in 0..100 {
            v.push([f64::from(x), 0.0]);
        }
        for y in 0..40 {
            v.push([100.0, f64::from(y)]);
        }
        for x in (1..=100).rev() {
            v.push([f64::from(x), 40.0]);
        }
        for y in (1..=40).rev() {
            v.push([0.0, f64::from(y)]);
        }
        v
    }

    #[test]
    fn a_good_grasp_passes_and_two_failures_three_times_discard() {
        let c = rect();
        let m = ContourMoments::of(&c).unwrap();
        let grasp = [[50.0, 0.0], [50.0, 40.0]];
        let reference = ReferenceShape::of(&m, &grasp);
        let mut a = Analyser::new(AnalysisSettings::default(), 0.3, 0.01).unwrap();
        let v = a.evaluate(&c, &m, &at(&c, &grasp), SQUEEZING, 0.5, &reference);
        assert_eq!(v.failed, 0, "{:?}", v.failed_names());
        // Off the contour and not antipodal: two criteria fail.
        let bad = [[50.0, 0.0], [95.0, 40.0]];
        for k in 1..=3 {
            let v = a.evaluate(&c, &m, &at(&c, &bad), SQUEEZING, 10.0, &reference);
            assert!(v.failed & Criterion::Contact.bit() != 0);
            assert!(
                v.failed & Criterion::Closure.bit() != 0,
                "{:?}",
                v.failed_names()
            );
            assert_eq!(v.failing_views, k);
            assert_eq!(v.discard, k == 3);
        }
        // One failure alone never counts towards discarding.
        a.reset();
        let v = a.evaluate(&c, &m, &at(&c, &grasp), SQUEEZING, 10.0, &reference);
        assert_eq!(v.failed, Criterion::Contact.bit());
        assert_eq!(v.failing_views, 0);
        assert!(!a.untranslatable().discard);
    }

    #[test]
    fn a_different_width_or_shape_is_inconsistent() {
        let c = rect();
        let m = ContourMoments::of(&c).unwrap();
        let reference = ReferenceShape {
            elongation: m.elongation,
            width_over_scale: 2.0 * 40.0 / m.scale_px(),
        };
        let mut a = Analyser::new(AnalysisSettings::default(), 0.3, 0.01).unwrap();
        let v = a.evaluate(
            &c,
            &m,
            &at(&c, &[[50.0, 0.0], [50.0, 40.0]]),
            SQUEEZING,
            0.0,
            &reference,
        );
        assert_eq!(v.failed, Criterion::Consistency.bit());
    }

    /// An expansion grasp across a notch passes the closure criterion; the same two points
    /// taken as a squeezing grasp (fingers closing on the notch's walls from inside) fail it.
    #[test]
    fn an_expansion_grasp_across_a_notch_is_closure_and_not_as_squeezing() {
        let c = densify(&notched_triangle(20.0, 0.3, [200.0, 150.0]), 1.0);
        let m = ContourMoments::of(&c).unwrap();
        let grasp = place(&NOTCH_WALLS_UNITS, 20.0, 0.3, [200.0, 150.0]);
        let reference = ReferenceShape::of(&m, &grasp);
        let mut a = Analyser::new(AnalysisSettings::default(), 0.2, 0.01).unwrap();
        let positions = at(&c, &grasp);
        let v = a.evaluate(&c, &m, &positions, GraspKind::Expansion, 0.0, &reference);
        assert_eq!(v.failed, 0, "{:?}", v.failed_names());
        let v = a.evaluate(&c, &m, &positions, SQUEEZING, 0.0, &reference);
        assert_eq!(v.failed, Criterion::Closure.bit(), "{:?}", v.failed_names());
    }
}
