//! Grasp synthesis on a contour (Algorithm 2's "search for a new grasp"): two-finger
//! antipodal grasps inside the friction cones, squeezing where one exists and expansion (the
//! fingers opening inside a slot) where none does, three-finger grasps by grasp-planner's
//! exact force-closure test, ranked by the Ferrari-Canny quality.

use grasp_planner::{epsilon_quality, force_closure_3, Contact, Friction};

use crate::analysis::push_angles_rad;
use crate::geometry::{
    distance_px, inside, inward_normal_rad, line_intersections, perimeter_px, resample_uniform,
    sub, turning_rad, ContourMoments, ContourPosition, Point,
};
use crate::grasp::{Grasp, GraspKind};
use crate::TrackError;

/// How grasps are synthesised.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SynthesisSettings {
    /// Fingers of the gripper: 2 or 3.
    pub fingers: usize,
    /// Coulomb friction coefficient of the contacts.
    pub mu: f64,
    /// Candidate contacts, spaced uniformly along the contour (two fingers: all pairs; three:
    /// all triples, so keep this small).
    pub candidates: usize,
    /// Half the arc over which a contact's normal is estimated, as a fraction of the perimeter.
    pub normal_window_fraction: f64,
    /// Contacts only where the contour turns less than this across the normal's window,
    /// degrees: no fingers on corners, whose normal is undefined.
    pub max_turn_deg: f64,
    /// Smallest distance between two fingers, as a fraction of `sqrt(area)`.
    pub min_width_fraction: f64,
}

impl Default for SynthesisSettings {
    fn default() -> Self {
        Self {
            fingers: 2,
            mu: 0.3,
            candidates: 120,
            normal_window_fraction: 0.01,
            max_turn_deg: 25.0,
            min_width_fraction: 0.2,
        }
    }
}

impl SynthesisSettings {
    /// Settings for `fingers` fingers with the default candidate count for that number.
    pub fn for_fingers(fingers: usize) -> Self {
        Self {
            fingers,
            candidates: if fingers == 3 { 36 } else { 120 },
            ..Self::default()
        }
    }

    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), TrackError> {
        let bad = |key: &str, why: String| Err(TrackError::Settings(format!("{key}: {why}")));
        if !(2..=3).contains(&self.fingers) {
            return bad("fingers", format!("{} must be 2 or 3", self.fingers));
        }
        if Friction::new(self.mu).is_err() || self.mu <= 0.0 {
            return bad("mu", format!("{} must be positive and finite", self.mu));
        }
        let most = if self.fingers == 3 { 80 } else { 400 };
        if !(8..=most).contains(&self.candidates) {
            return bad(
                "candidates",
                format!("{} must be 8 to {most}", self.candidates),
            );
        }
        for (key, v, hi) in [
            ("normal_window_fraction", self.normal_window_fraction, 0.1),
            ("max_turn_deg", self.max_turn_deg, 90.0),
            ("min_width_fraction", self.min_width_fraction, 2.0),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= hi) {
                return bad(key, format!("{v} must be in (0, {hi}]"));
            }
        }
        Ok(())
    }
}

/// A candidate contact: where, and its inward normal.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    point: Point,
    normal_rad: f64,
}

/// The synthesiser, with its scratch buffers.
#[derive(Debug, Clone)]
pub struct Synthesiser {
    settings: SynthesisSettings,
    samples: Vec<ContourPosition>,
    candidates: Vec<Candidate>,
    ranked: Vec<(f64, usize, usize)>,
    hits: Vec<(f64, ContourPosition)>,
}

impl Synthesiser {
    /// A synthesiser; the settings are validated.
    pub fn new(settings: SynthesisSettings) -> Result<Self, TrackError> {
        settings.validate()?;
        Ok(Self {
            settings,
            samples: Vec::new(),
            candidates: Vec::new(),
            ranked: Vec::new(),
            hits: Vec::new(),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &SynthesisSettings {
        &self.settings
    }

    /// The best grasp on `contour`, or why there is none.
    pub fn synthesise(
        &mut self,
        contour: &[Point],
        moments: &ContourMoments,
    ) -> Result<Grasp, TrackError> {
        self.collect_candidates(contour, moments);
        match self.settings.fingers {
            2 => self.two_fingers(contour, moments),
            _ => self.three_fingers(moments),
        }
    }

    fn collect_candidates(&mut self, contour: &[Point], moments: &ContourMoments) {
        let half_window_px = self.settings.normal_window_fraction * perimeter_px(contour);
        resample_uniform(contour, self.settings.candidates, &mut self.samples);
        let max_turn = self.settings.max_turn_deg.to_radians();
        self.candidates.clear();
        for &pos in &self.samples {
            if turning_rad(contour, pos, half_window_px) > max_turn {
                continue;
            }
            self.candidates.push(Candidate {
                point: pos.point,
                normal_rad: inward_normal_rad(contour, pos, half_window_px, moments.orientation),
            });
        }
    }

    /// Squeezing grasps first: all antipodal pairs strictly inside both friction cones, the
    /// fingers pushing towards each other, at least `min_width_fraction sqrt(area)` apart,
    /// ranked by how far the grasp line is from the cones' edges and from the centroid; the
    /// first whose line stays inside the object between the fingers wins. Where there is
    /// none, expansion grasps (thesis sec. 3.3.1: executed by opening the fingers), ranked the
    /// same way: the fingers pushing away from each other, the line between them outside the
    /// object (across a slot or a notch).
    fn two_fingers(&mut self, contour: &[Point], m: &ContourMoments) -> Result<Grasp, TrackError> {
        for kind in [GraspKind::Squeezing, GraspKind::Expansion] {
            self.rank_pairs(kind, m);
            for &(_, i, j) in &self.ranked {
                let (a, b) = (self.candidates[i].point, self.candidates[j].point);
                let fits = match kind {
                    GraspKind::Squeezing => segment_inside(contour, a, b, &mut self.hits),
                    GraspKind::Expansion => segment_outside(contour, a, b, &mut self.hits),
                };
                if fits {
                    return Grasp::new(&[a, b], kind);
                }
            }
        }
        Err(TrackError::NoGrasp(format!(
            "no antipodal two-finger grasp, squeezing or expansion, with mu = {} among {} \
             contacts off the corners",
            self.settings.mu,
            self.candidates.len()
        )))
    }

    /// Ranks every pair of candidates whose grasp of `kind` is strictly inside both friction
    /// cones (best first) into `self.ranked`.
    fn rank_pairs(&mut self, kind: GraspKind, m: &ContourMoments) {
        let half_angle = self.settings.mu.atan();
        let min_width = self.settings.min_width_fraction * m.scale_px();
        self.ranked.clear();
        let c = &self.candidates;
        let contact = |k: usize| Contact {
            position_m: c[k].point,
            normal_rad: c[k].normal_rad,
        };
        for i in 0..c.len() {
            for j in i + 1..c.len() {
                let d = sub(c[j].point, c[i].point);
                let width = d[0].hypot(d[1]);
                if width < min_width {
                    continue;
                }
                let Some([a_i, a_j]) = push_angles_rad(&contact(i), &contact(j), kind) else {
                    continue;
                };
                let worst = a_i.max(a_j);
                if worst >= half_angle {
                    continue;
                }
                let off_centre = crate::geometry::cross(d, sub(m.centroid_px, c[i].point)).abs()
                    / width
                    / m.scale_px();
                self.ranked
                    .push((worst / half_angle + 0.5 * off_centre, i, j));
            }
        }
        self.ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
    }

    /// The force-closure triple of highest Ferrari-Canny quality.
    fn three_fingers(&mut self, m: &ContourMoments) -> Result<Grasp, TrackError> {
        let friction =
            Friction::new(self.settings.mu).map_err(|err| TrackError::Settings(err.to_string()))?;
        let c = &self.candidates;
        let contact = |k: usize| Contact {
            position_m: c[k].point,
            normal_rad: c[k].normal_rad,
        };
        let mut best: Option<(f64, [usize; 3])> = None;
        for i in 0..c.len() {
            for j in i + 1..c.len() {
                for k in j + 1..c.len() {
                    let contacts = [contact(i), contact(j), contact(k)];
                    if !force_closure_3(&contacts, &friction) {
                        continue;
                    }
                    let q = epsilon_quality(&contacts, &friction, m.centroid_px, m.scale_px());
                    if best.is_none_or(|(b, _)| q > b) {
                        best = Some((q, [i, j, k]));
                    }
                }
            }
        }
        match best {
            Some((_, [i, j, k])) => Grasp::new(&[c[i].point, c[j].point, c[k].point], GraspKind::Squeezing),
            None => Err(TrackError::NoGrasp(format!(
                "no force-closure three-finger grasp with mu = {} among {} contacts off the corners",
                self.settings.mu,
                c.len()
            ))),
        }
    }
}

/// Whether the segment between two contour points runs inside the object: its midpoint is
/// inside and it crosses the contour nowhere between its ends.
pub(crate) fn segment_inside(
    contour: &[Point],
    a: Point,
    b: Point,
    hits: &mut Vec<(f64, ContourPosition)>,
) -> bool {
    inside(contour, midpoint(a, b)) && crosses_nowhere_between(contour, a, b, hits)
}

/// Whether the segment between two contour points runs outside the object (across a slot):
/// its midpoint is outside and it crosses the contour nowhere between its ends.
pub(crate) fn segment_outside(
    contour: &[Point],
    a: Point,
    b: Point,
    hits: &mut Vec<(f64, ContourPosition)>,
) -> bool {
    !inside(contour, midpoint(a, b)) && crosses_nowhere_between(contour, a, b, hits)
}

fn midpoint(a: Point, b: Point) -> Point {
    [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0]
}

/// The segment meets the contour only within 1.5 px of its ends.
fn crosses_nowhere_between(
    contour: &[Point],
    a: Point,
    b: Point,
    hits: &mut Vec<(f64, ContourPosition)>,
) -> bool {
    line_intersections(contour, a, b, hits);
    let margin = 1.5 / distance_px(a, b).max(1e-9);
    !hits.iter().any(|(s, _)| *s > margin && *s < 1.0 - margin)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::test_shapes::{
        densify, l_shape as l, notched_triangle, notched_triangle_units, place,
    };
    use grasp_planner::force_closure_2;

    fn l_shape() -> Vec<Point> {
        l(20.0, 0.0, [100.0, 100.0])
    }

    #[test]
    fn two_finger_grasps_on_the_l_are_antipodal_and_inside() {
        let contour = densify(&l_shape(), 1.0);
        let m = ContourMoments::of(&contour).unwrap();
        let mut s = Synthesiser::new(SynthesisSettings::for_fingers(2)).unwrap();
        let g = s.synthesise(&contour, &m).unwrap();
        let [a, b] = [g.points_px()[0], g.points_px()[1]];
        // On the contour, an arm's width apart, and force closure by the planner's test.
        assert!(distance_px(a, b) > 0.2 * m.scale_px());
        let half = 0.01 * perimeter_px(&contour);
        let normal = |p: Point| {
            let (pos, d) = crate::geometry::nearest_on_contour(&contour, p).unwrap();
            assert!(d < 1e-9);
            inward_normal_rad(&contour, pos, half, m.orientation)
        };
        let contacts = [
            Contact {
                position_m: a,
                normal_rad: normal(a),
            },
            Contact {
                position_m: b,
                normal_rad: normal(b),
            },
        ];
        assert!(force_closure_2(&contacts, &Friction::new(0.3).unwrap()));
        assert!(segment_inside(&contour, a, b, &mut Vec::new()));
        assert_eq!(g.kind, GraspKind::Squeezing);
    }

    /// Where no squeezing grasp exists (a triangle at mu = 0.2) but a slot does, the fingers
    /// open inside the slot: an expansion grasp on the notch's two walls, across it. The same
    /// triangle without the notch has no two-finger grasp at all.
    #[test]
    fn a_notch_where_nothing_can_be_squeezed_gets_an_expansion_grasp() {
        let settings = SynthesisSettings {
            mu: 0.2,
            ..SynthesisSettings::for_fingers(2)
        };
        let mut s = Synthesiser::new(settings).unwrap();
        let (unit_px, angle_rad, offset) = (20.0, 0.3, [200.0, 150.0]);
        let contour = densify(&notched_triangle(unit_px, angle_rad, offset), 1.0);
        let m = ContourMoments::of(&contour).unwrap();
        let g = s.synthesise(&contour, &m).unwrap();
        assert_eq!(g.kind, GraspKind::Expansion, "{g:?}");
        // Each point on one of the notch's walls (x = -1 and x = 2 units, -3 < y < 0), one on
        // each.
        let back = |p: Point| {
            let (sn, c) = (-angle_rad).sin_cos();
            let (x, y) = (p[0] - offset[0], p[1] - offset[1]);
            [(c * x - sn * y) / unit_px, (sn * x + c * y) / unit_px]
        };
        let mut walls: Vec<f64> = g
            .points_px()
            .iter()
            .map(|&p| {
                let [x, y] = back(p);
                assert!(y > -3.0 && y < 0.0, "{p:?} -> {x}, {y}");
                x
            })
            .collect();
        walls.sort_by(f64::total_cmp);
        assert!(
            (walls[0] + 1.0).abs() < 0.05 && (walls[1] - 2.0).abs() < 0.05,
            "{walls:?}"
        );
        let [a, b] = [g.points_px()[0], g.points_px()[1]];
        assert!(segment_outside(&contour, a, b, &mut Vec::new()));
        let mut plain = notched_triangle_units();
        plain.drain(1..5);
        let contour = densify(&place(&plain, unit_px, angle_rad, offset), 1.0);
        let m = ContourMoments::of(&contour).unwrap();
        assert!(matches!(
            s.synthesise(&contour, &m),
            Err(TrackError::NoGrasp(_))
        ));
    }

    #[test]
    fn three_finger_grasps_are_force_closure() {
        let contour = densify(&l_shape(), 1.0);
        let m = ContourMoments::of(&contour).unwrap();
        let mut s = Synthesiser::new(SynthesisSettings::for_fingers(3)).unwrap();
        let g = s.synthesise(&contour, &m).unwrap();
        assert_eq!(g.fingers(), 3);
        let half = 0.01 * perimeter_px(&contour);
        let contacts: Vec<Contact> = g
            .points_px()
            .iter()
            .map(|&p| {
                let (pos, _) = crate::geometry::nearest_on_contour(&contour, p).unwrap();
                Contact {
                    position_m: p,
                    normal_rad: inward_normal_rad(&contour, pos, half, m.orientation),
                }
            })
            .collect();
        assert!(grasp_planner::force_closure(
            &contacts,
            &Friction::new(0.3).unwrap()
        ));
    }

    #[test]
    fn frictionless_impossible_and_bad_settings_are_errors() {
        let mut settings = SynthesisSettings::for_fingers(2);
        settings.mu = 0.0;
        assert!(Synthesiser::new(settings).is_err());
        settings.mu = 0.3;
        settings.fingers = 5;
        assert!(Synthesiser::new(settings).is_err());
        // A disc sampled coarsely at a tiny friction: no pair is antipodal enough.
        let disc: Vec<Point> = (0..7)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / 7.0;
                [100.0 + 50.0 * t.cos(), 100.0 + 50.0 * t.sin()]
            })
            .collect();
        let m = ContourMoments::of(&disc).unwrap();
        let mut s = Synthesiser::new(SynthesisSettings {
            mu: 0.01,
            ..SynthesisSettings::for_fingers(2)
        })
        .unwrap();
        assert!(matches!(
            s.synthesise(&disc, &m),
            Err(TrackError::NoGrasp(_))
        ));
    }
}
