//! The grasp tracker (thesis Algorithm 2): synthesis on the first contour, translation to
//! every later view by the configured method (Algorithm 3 and 4), analysis, re-synthesis.

use crate::analysis::{Analyser, AnalysisSettings, ReferenceShape, Verdict};
use crate::geometry::{
    check_contour, distance_px, line_intersections, nearest_on_contour, ContourMoments,
    ContourPosition, Point,
};
use crate::grasp::{Frame, Grasp, GraspDescription, RelativeCoords, MAX_FINGERS};
use crate::homography::{HomographyEstimator, HomographySettings};
use crate::rrp::{point_of, rrp_of, ActiveContour, RrpCoord, RrpSettings, Similarity};
use crate::synthesis::{SynthesisSettings, Synthesiser};
use crate::TrackError;

/// How a grasp is translated from the reference view to the current one (sec. 3.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Relative coordinates in the principal frame of the moments (4 DoF, sec. 3.4.2).
    Relative,
    /// A homography from curvature-peak correspondences (6 DoF, sec. 3.4.3).
    Homography,
    /// RRP coordinates on a B-spline active contour tracked frame to frame (4 DoF, sec. 3.4.1).
    Rrp,
}

impl Method {
    /// The method's name, as in the settings and on the wire.
    pub fn name(self) -> &'static str {
        match self {
            Method::Relative => "relative",
            Method::Homography => "homography",
            Method::Rrp => "rrp",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = TrackError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "relative" => Ok(Method::Relative),
            "homography" => Ok(Method::Homography),
            "rrp" => Ok(Method::Rrp),
            _ => Err(TrackError::Settings(format!(
                "method `{s}`: expected relative, homography or rrp"
            ))),
        }
    }
}

/// The view the homography method maps the grasp from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HomographyFrom {
    /// The view the grasp was synthesised on, to every later view (one estimate per view
    /// against a fixed reference: no drift, but the views drift apart).
    #[default]
    ReferenceView,
    /// The previous view, its translated and refined grasp carried on (thesis Fig. 3.14:
    /// consecutive views are close, so their curvature peaks match more easily; errors chain).
    PreviousView,
}

/// Everything the tracker is configured by.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerSettings {
    /// The translation method.
    pub method: Method,
    /// Grasp synthesis.
    pub synthesis: SynthesisSettings,
    /// Grasp analysis.
    pub analysis: AnalysisSettings,
    /// The homography method.
    pub homography: HomographySettings,
    /// The view the homography method maps from.
    pub homography_from: HomographyFrom,
    /// The RRP method.
    pub rrp: RrpSettings,
    /// The relative method takes the sign of the `I_min` axis from the third-order moment
    /// when the shape's skewness along it is at least this, else from the previous view.
    pub min_skewness: f64,
}

impl Default for TrackerSettings {
    fn default() -> Self {
        Self {
            method: Method::Relative,
            synthesis: SynthesisSettings::default(),
            analysis: AnalysisSettings::default(),
            homography: HomographySettings::default(),
            homography_from: HomographyFrom::default(),
            rrp: RrpSettings::default(),
            min_skewness: 0.05,
        }
    }
}

impl TrackerSettings {
    /// The defaults for `method` and `fingers`.
    pub fn new(method: Method, fingers: usize) -> Self {
        Self {
            method,
            synthesis: SynthesisSettings::for_fingers(fingers),
            ..Self::default()
        }
    }

    /// Checks every value.
    pub fn validate(&self) -> Result<(), TrackError> {
        self.synthesis.validate()?;
        self.analysis.validate()?;
        self.homography
            .validate()
            .map_err(|err| TrackError::Settings(format!("homography: {err}")))?;
        self.rrp
            .validate()
            .map_err(|err| TrackError::Settings(format!("rrp: {err}")))?;
        if !(self.min_skewness.is_finite() && self.min_skewness > 0.0) {
            return Err(TrackError::Settings(format!(
                "min_skewness: {} must be positive and finite",
                self.min_skewness
            )));
        }
        Ok(())
    }
}

/// What became of the grasp on a view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// A new grasp was synthesised on this view.
    Synthesised,
    /// The grasp was translated from the reference view.
    Translated,
    /// No grasp on this view: no usable contour, or none could be synthesised.
    Lost,
}

/// The tracker's answer for one view.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackOutput {
    /// What happened.
    pub status: Status,
    /// The grasp on this view (none when lost).
    pub grasp: Option<Grasp>,
    /// The analysis of the translated grasp (all zero on synthesis).
    pub verdict: Verdict,
    /// Why the grasp is lost, or why the previous one was discarded.
    pub note: Option<String>,
}

/// The view a grasp was synthesised on, and the grasp described in it.
#[derive(Debug, Clone)]
struct Reference {
    contour: Vec<Point>,
    moments: ContourMoments,
    axis_rad: f64,
    grasp: Grasp,
    relative: Option<RelativeCoords>,
    frame_points: [Point; MAX_FINGERS],
    rrp: [RrpCoord; MAX_FINGERS],
    shape: ReferenceShape,
}

/// The grasp tracker: plain data in (contours, px), grasps out; no clocks, no IO.
#[derive(Debug)]
pub struct GraspTracker {
    settings: TrackerSettings,
    synthesiser: Synthesiser,
    analyser: Analyser,
    estimator: HomographyEstimator,
    active: Option<ActiveContour>,
    reference: Option<Reference>,
    /// The last view's contour and its grasp's points ([`HomographyFrom::PreviousView`]).
    previous_view: Option<(Vec<Point>, [Point; MAX_FINGERS])>,
    previous_axis_rad: f64,
    hits: Vec<(f64, ContourPosition)>,
    raw: [Point; MAX_FINGERS],
}

impl GraspTracker {
    /// A tracker; the settings are validated.
    pub fn new(settings: TrackerSettings) -> Result<Self, TrackError> {
        settings.validate()?;
        let estimator = HomographyEstimator::new(settings.homography)
            .map_err(|err| TrackError::Settings(format!("homography: {err}")))?;
        Ok(Self {
            synthesiser: Synthesiser::new(settings.synthesis)?,
            analyser: Analyser::new(
                settings.analysis,
                settings.synthesis.mu,
                settings.synthesis.normal_window_fraction,
            )?,
            estimator,
            active: None,
            reference: None,
            previous_view: None,
            previous_axis_rad: 0.0,
            hits: Vec::new(),
            raw: [[0.0; 2]; MAX_FINGERS],
            settings,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &TrackerSettings {
        &self.settings
    }

    /// The grasp as synthesised on the reference view, if any.
    pub fn reference_grasp(&self) -> Option<&Grasp> {
        self.reference.as_ref().map(|r| &r.grasp)
    }

    /// The description of the reference grasp on its view.
    pub fn describe(&self) -> Option<GraspDescription> {
        let r = self.reference.as_ref()?;
        let mut d = GraspDescription::of(&r.grasp, &r.contour, &r.moments, &[], 0);
        if self.settings.method == Method::Rrp {
            d.rrp = r.rrp[..r.grasp.fingers()].to_vec();
        }
        Some(d)
    }

    /// Forgets the grasp: the next view synthesises a new one.
    pub fn reset(&mut self) {
        self.reference = None;
        self.previous_view = None;
        self.active = None;
        self.analyser.reset();
    }

    /// Makes `grasp` (e.g. the planner's, mapped into the image) the reference grasp on
    /// `contour`: each point moves to the nearest contour point.
    pub fn start_from(&mut self, contour: &[Point], grasp: &Grasp) -> Result<Grasp, TrackError> {
        if grasp.fingers() != self.settings.synthesis.fingers {
            return Err(TrackError::Grasp(format!(
                "a {}-finger grasp for a {}-finger tracker",
                grasp.fingers(),
                self.settings.synthesis.fingers
            )));
        }
        let moments = ContourMoments::of(contour)?;
        let mut points = [[0.0; 2]; MAX_FINGERS];
        for (slot, &p) in points.iter_mut().zip(grasp.points_px()) {
            *slot = nearest_on_contour(contour, p)
                .map(|(pos, _)| pos.point)
                .ok_or_else(|| TrackError::Contour("empty contour".into()))?;
        }
        let snapped = grasp.with_points(&points);
        self.set_reference(contour, moments, snapped)?;
        Ok(snapped)
    }

    /// One view (Algorithm 2): synthesise when there is no grasp, else translate and analyse,
    /// and synthesise anew when the analysis discards the grasp.
    pub fn track(&mut self, contour: &[Point]) -> TrackOutput {
        let moments = match ContourMoments::of(contour) {
            Ok(m) => m,
            Err(err) => return self.lost_view(err),
        };
        if self.reference.is_none() {
            return self.synthesise(contour, moments, None);
        }
        let translated = self.translate_with(contour, &moments);
        let (grasp, positions, displacement_px) = match translated {
            Ok(t) => t,
            Err(err) => {
                let verdict = self.analyser.untranslatable();
                if verdict.discard {
                    return self.synthesise(contour, moments, Some(err.to_string()));
                }
                return TrackOutput {
                    status: Status::Lost,
                    grasp: None,
                    verdict,
                    note: Some(err.to_string()),
                };
            }
        };
        let Some(reference) = self.reference.as_ref() else {
            return self.synthesise(contour, moments, None);
        };
        let verdict = self.analyser.evaluate(
            contour,
            &moments,
            &positions[..grasp.fingers()],
            grasp.kind,
            displacement_px,
            &reference.shape,
        );
        if verdict.discard {
            let why = format!(
                "discarded: {} failed on {} consecutive views",
                verdict.failed_names().join(" and "),
                verdict.failing_views
            );
            return self.synthesise(contour, moments, Some(why));
        }
        self.remember_view(contour, grasp.points_px());
        TrackOutput {
            status: Status::Translated,
            grasp: Some(grasp),
            verdict,
            note: None,
        }
    }

    /// Translates the reference grasp to `contour` without analysing it or changing the
    /// reference (the RRP method does advance its active contour).
    pub fn translate(&mut self, contour: &[Point]) -> Result<Grasp, TrackError> {
        let moments = ContourMoments::of(contour)?;
        self.translate_with(contour, &moments).map(|(g, _, _)| g)
    }

    fn lost_view(&mut self, err: TrackError) -> TrackOutput {
        let verdict = if self.reference.is_some() {
            self.analyser.untranslatable()
        } else {
            Verdict::default()
        };
        if verdict.discard {
            self.reset();
        }
        TrackOutput {
            status: Status::Lost,
            grasp: None,
            verdict,
            note: Some(err.to_string()),
        }
    }

    fn synthesise(
        &mut self,
        contour: &[Point],
        moments: ContourMoments,
        why: Option<String>,
    ) -> TrackOutput {
        self.reset();
        let result = self
            .synthesiser
            .synthesise(contour, &moments)
            .and_then(|grasp| self.set_reference(contour, moments, grasp).map(|()| grasp));
        match result {
            Ok(grasp) => TrackOutput {
                status: Status::Synthesised,
                grasp: Some(grasp),
                verdict: Verdict::default(),
                note: why,
            },
            Err(err) => TrackOutput {
                status: Status::Lost,
                grasp: None,
                verdict: Verdict::default(),
                note: Some(match why {
                    Some(why) => format!("{why}; {err}"),
                    None => err.to_string(),
                }),
            },
        }
    }

    fn set_reference(
        &mut self,
        contour: &[Point],
        moments: ContourMoments,
        grasp: Grasp,
    ) -> Result<(), TrackError> {
        check_contour(contour)?;
        let axis_rad = moments.major_axis_rad;
        let frame = Frame::new(&moments, axis_rad);
        let mut frame_points = [[0.0; 2]; MAX_FINGERS];
        for (slot, &p) in frame_points.iter_mut().zip(grasp.points_px()) {
            *slot = frame.frame_of(p);
        }
        let mut rrp = [RrpCoord::default(); MAX_FINGERS];
        self.active = None;
        if self.settings.method == Method::Rrp {
            let active = ActiveContour::new(contour, self.settings.rrp)
                .map_err(|err| TrackError::Translation(format!("rrp: {err}")))?;
            for (slot, &p) in rrp.iter_mut().zip(grasp.points_px()) {
                *slot = rrp_of(p, active.reference_points()).ok_or_else(|| {
                    TrackError::Translation("rrp: no reference segment near a grasp point".into())
                })?;
            }
            self.active = Some(active);
        }
        self.previous_axis_rad = axis_rad;
        self.remember_view(contour, grasp.points_px());
        self.reference = Some(Reference {
            contour: contour.to_vec(),
            relative: RelativeCoords::of(&grasp, &moments, axis_rad),
            shape: ReferenceShape::of(&moments, grasp.points_px()),
            moments,
            axis_rad,
            grasp,
            frame_points,
            rrp,
        });
        self.analyser.reset();
        Ok(())
    }

    /// Keeps `contour` and `points` as the view the next homography maps from, when the
    /// tracker maps from the previous view.
    fn remember_view(&mut self, contour: &[Point], points: &[Point]) {
        if self.settings.method != Method::Homography
            || self.settings.homography_from != HomographyFrom::PreviousView
        {
            return;
        }
        let mut kept = [[0.0; 2]; MAX_FINGERS];
        for (slot, &p) in kept.iter_mut().zip(points) {
            *slot = p;
        }
        match &mut self.previous_view {
            Some((c, p)) => {
                c.clear();
                c.extend_from_slice(contour);
                *p = kept;
            }
            None => self.previous_view = Some((contour.to_vec(), kept)),
        }
    }

    /// The translated and refined grasp, its points' positions on the contour and the
    /// largest refinement displacement, px.
    fn translate_with(
        &mut self,
        contour: &[Point],
        moments: &ContourMoments,
    ) -> Result<(Grasp, [ContourPosition; MAX_FINGERS], f64), TrackError> {
        let r = self
            .reference
            .as_ref()
            .ok_or_else(|| TrackError::Translation("no grasp to translate".into()))?;
        let n = r.grasp.fingers();
        match self.settings.method {
            Method::Relative => {
                let axis = moments.axis_towards(self.previous_axis_rad, self.settings.min_skewness);
                self.previous_axis_rad = axis;
                let frame = Frame::new(moments, axis);
                match &r.relative {
                    Some(rel) => self.raw[..2].copy_from_slice(&rel.apply(&frame)),
                    None => {
                        for (slot, q) in self.raw.iter_mut().zip(&r.frame_points[..n]) {
                            *slot = frame.image_of(*q);
                        }
                    }
                }
            }
            Method::Homography => {
                let (from_contour, from_points): (&[Point], &[Point]) =
                    match (&self.previous_view, self.settings.homography_from) {
                        (Some((c, p)), HomographyFrom::PreviousView) => (c, &p[..n]),
                        _ => (&r.contour, r.grasp.points_px()),
                    };
                let estimate = self
                    .estimator
                    .estimate(from_contour, contour)
                    .map_err(|err| TrackError::Translation(format!("homography: {err}")))?;
                for (slot, &p) in self.raw.iter_mut().zip(from_points) {
                    *slot = estimate.image2_from_image1.apply(p).map_err(|_| {
                        TrackError::Translation("homography: a grasp point maps to infinity".into())
                    })?;
                }
            }
            Method::Rrp => {
                let active = self
                    .active
                    .as_mut()
                    .ok_or_else(|| TrackError::Translation("rrp: no active contour".into()))?;
                let axis = moments.axis_towards(self.previous_axis_rad, self.settings.min_skewness);
                self.previous_axis_rad = axis;
                let fit = active.track(contour);
                if !matches!(&fit, Ok(f) if !f.lost) {
                    // Lost track (a large jump between views): start again from the pose the
                    // moments give, the similarity taking the reference centroid, axis and
                    // scale to this view's.
                    let rrp_err = |err| TrackError::Translation(format!("rrp: {err}"));
                    let scale = moments.scale_px() / r.moments.scale_px();
                    let rotation = axis - r.axis_rad;
                    let turned = Similarity::new(scale, rotation, [0.0, 0.0])
                        .map_err(rrp_err)?
                        .apply(r.moments.centroid_px);
                    let offset = [
                        moments.centroid_px[0] - turned[0],
                        moments.centroid_px[1] - turned[1],
                    ];
                    active.set_pose(Similarity::new(scale, rotation, offset).map_err(rrp_err)?);
                    let fit = active.track(contour).map_err(rrp_err)?;
                    if fit.lost {
                        return Err(TrackError::Translation(format!(
                            "rrp: the active contour lost the object (rms {:.1} px)",
                            fit.rms_px
                        )));
                    }
                }
                for (slot, coord) in self.raw.iter_mut().zip(&r.rrp[..n]) {
                    *slot = point_of(*coord, active.reference_points()).ok_or_else(|| {
                        TrackError::Translation("rrp: reference point out of range".into())
                    })?;
                }
            }
        }
        let raw = self.raw;
        let (positions, displacement) = refine(contour, &raw[..n], &mut self.hits)?;
        let mut points = [[0.0; 2]; MAX_FINGERS];
        for (p, pos) in points.iter_mut().zip(&positions) {
            *p = pos.point;
        }
        Ok((r.grasp.with_points(&points[..n]), positions, displacement))
    }
}

/// Moves translated points onto the contour (sec. 3.4.3, "refinement"): for two fingers the
/// intersections of the translated grasp line with the contour nearest to each translated
/// point (Fig. 3.11); for more, the nearest contour point. Returns the points' positions on
/// the contour and the largest distance one moved, px.
pub(crate) fn refine(
    contour: &[Point],
    raw: &[Point],
    hits: &mut Vec<(f64, ContourPosition)>,
) -> Result<([ContourPosition; MAX_FINGERS], f64), TrackError> {
    let mut out = [ContourPosition {
        segment: 0,
        t: 0.0,
        point: [0.0; 2],
    }; MAX_FINGERS];
    let mut moved: f64 = 0.0;
    if let [a, b] = raw {
        line_intersections(contour, *a, *b, hits);
        if hits.len() < 2 {
            return Err(TrackError::Translation(
                "the translated grasp line crosses the contour fewer than twice".into(),
            ));
        }
        // Nearest intersection to each end (s = 0 at a, s = 1 at b), never the same one.
        let nearest = |target: f64, skip: Option<usize>| {
            hits.iter()
                .enumerate()
                .filter(|(k, _)| Some(*k) != skip)
                .min_by(|x, y| (x.1 .0 - target).abs().total_cmp(&(y.1 .0 - target).abs()))
                .map(|(k, h)| (k, h.1))
        };
        let (ka, pa) =
            nearest(0.0, None).ok_or_else(|| TrackError::Translation("no intersection".into()))?;
        let (_, pb) = nearest(1.0, Some(ka))
            .ok_or_else(|| TrackError::Translation("no intersection".into()))?;
        out[0] = pa;
        out[1] = pb;
        moved = distance_px(*a, pa.point).max(distance_px(*b, pb.point));
    } else {
        for (slot, &p) in out.iter_mut().zip(raw) {
            let (pos, d) = nearest_on_contour(contour, p)
                .ok_or_else(|| TrackError::Contour("empty contour".into()))?;
            *slot = pos;
            moved = moved.max(d);
        }
    }
    Ok((out, moved))
}

/// The back-and-forth errors of sec. 3.5 for one pair of views.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BackAndForth {
    /// Mean distance between each original grasp point and its image translated there and
    /// back, px.
    pub e_av_px: f64,
    /// The largest such distance, px.
    pub e_max_px: f64,
}

impl BackAndForth {
    /// `grasp` on `contour_a` translated to `contour_b` and back with a fresh tracker for each
    /// direction (`settings`' method).
    pub fn of(
        settings: &TrackerSettings,
        contour_a: &[Point],
        grasp: &Grasp,
        contour_b: &[Point],
    ) -> Result<Self, TrackError> {
        let mut there = GraspTracker::new(settings.clone())?;
        let start = there.start_from(contour_a, grasp)?;
        let on_b = there.translate(contour_b)?;
        let mut back = GraspTracker::new(settings.clone())?;
        back.start_from(contour_b, &on_b)?;
        let on_a = back.translate(contour_a)?;
        Ok(Self::between(start.points_px(), on_a.points_px()))
    }

    /// The errors between original points and the points translated back.
    pub fn between(original: &[Point], back: &[Point]) -> Self {
        let d: Vec<f64> = original
            .iter()
            .zip(back)
            .map(|(a, b)| distance_px(*a, *b))
            .collect();
        let n = d.len().max(1) as f64;
        Self {
            e_av_px: d.iter().sum::<f64>() / n,
            e_max_px: d.iter().copied().fold(0.0, f64::max),
        }
    }
}
