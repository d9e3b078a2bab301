//! contour-extraction: grey frame to object contour (thesis ch. 3, the feature-extraction
//! block of Fig. 3.1 and the object selection of sec. 3.5).
//!
//! Per frame, [`ContourExtractor::extract`] reads a borrowed 8-bit single-channel frame in
//! place (width, height, row stride; e.g. the shared-memory sample of `camera/frame`) and:
//!
//! 1. thresholds it: Otsu's method (maximum between-class variance) or a fixed level, with a
//!    configurable [`Polarity`] (default: the object is bright on a dark background);
//! 2. follows every border with Suzuki and Abe's algorithm (Topological Structural Analysis of
//!    Digitized Binary Images by Border Following, CVGIP 30, 1985; 8-connected foreground,
//!    4-connected background), giving outer borders and hole borders with their parents;
//! 3. computes each contour's area, centroid and second-order central moments exactly (Green's
//!    theorem over the polygon through the border pixel centres, integer sums), and the
//!    principal-axis angle (the I_min axis of thesis sec. 3.3.1, Fig. 3.5);
//! 4. selects the object of interest among the outer contours: the largest (thesis Fig. 3.12)
//!    or the one nearest to the last selected one (a simple object tracking), or reports
//!    [`ObjectStatus::NoObject`].
//!
//! Conventions: pixel coordinates are integers, x right, y down, (0, 0) the top-left pixel
//! centre. Contour points are the border pixels in following order (counter-clockwise on
//! screen for outer borders, starting at the border's top-left pixel, as in imageproc and
//! OpenCV), without repeating the start point; one-pixel-wide parts are traversed twice. The
//! point sequences are identical to imageproc 0.27's `find_contours`, except that imageproc
//! mislabels borders of shapes touching the image's left column (it never starts an outer
//! border at x = 0); here the image is surrounded by background, as in the paper.
//!
//! The extractor owns its scratch buffers (a padded label image, the point and contour
//! lists, the histogram's pair counters) and reuses them across frames: after the first
//! frame of a given size nothing is allocated unless a frame has more border points than any
//! before it.
//!
//! Moments describe the region enclosed by the outer border polygon; holes are not
//! subtracted (the thesis considers the external contour only, sec. 3.1). A border polygon
//! runs through pixel centres, so a filled convex blob of N pixels with a simple border of B
//! points has area N - B/2 - 1 (Pick's theorem), not N.

use dexpipe_world::InvalidSetting;

mod moments;
mod threshold;

pub use moments::{polygon_moments, Moments};
pub use threshold::{otsu_threshold, Polarity, ThresholdMode};

use moments::MomentSums;

/// Largest accepted frame width or height, in px.
pub const MAX_FRAME_DIM_PX: usize = 8192;

/// A border pixel, in px (x right, y down).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Point {
    pub x: u32,
    pub y: u32,
}

/// Whether a border separates a foreground region from the background around it or from a
/// hole inside it. The points of both kinds are foreground pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BorderKind {
    Outer,
    Hole,
}

/// How the object of interest is chosen among the outer contours (`selection = "largest"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Selection {
    /// The outer contour of largest area (thesis sec. 3.5, Fig. 3.12).
    #[default]
    Largest,
    /// The outer contour whose centroid is nearest to the last selected centroid; the largest
    /// when nothing was selected before (or after [`ContourExtractor::reset`]).
    #[serde(rename = "nearest")]
    NearestToLast,
}

/// The extractor's configuration: also the process's settings,
/// `[processes.contour-extraction.settings]` (every key optional).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExtractorConfig {
    /// `"otsu"` (per frame) or `{ fixed = t }` (low class `0..=t`, `t` in 0..=254).
    pub threshold: ThresholdMode,
    /// `"bright_object"` or `"dark_object"`.
    pub polarity: Polarity,
    /// `"largest"` or `"nearest"`.
    pub selection: Selection,
    /// Outer contours enclosing less than this are never selected (noise specks), in px^2.
    pub min_object_area_px2: f64,
}

impl ExtractorConfig {
    /// Checks every key.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        InvalidSetting::non_negative("min_object_area_px2", self.min_object_area_px2)?;
        if self.threshold == ThresholdMode::Fixed(255) {
            return Err(InvalidSetting::new(
                "threshold.fixed",
                "255 leaves nothing in the high class; use 0..=254",
            ));
        }
        Ok(())
    }
}

impl Default for ExtractorConfig {
    fn default() -> Self {
        ExtractorConfig {
            threshold: ThresholdMode::Otsu,
            polarity: Polarity::BrightObject,
            selection: Selection::Largest,
            min_object_area_px2: 16.0,
        }
    }
}

/// Why a frame or a configuration was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExtractError {
    #[error("frame size {width}x{height} px is outside 1..={max} per side", max = MAX_FRAME_DIM_PX)]
    FrameSize { width: usize, height: usize },
    #[error("row stride {stride} B is smaller than the width {width} px")]
    Stride { stride: usize, width: usize },
    #[error("frame buffer holds {len} B but {width}x{height} px with stride {stride} B needs {needed} B")]
    BufferTooShort {
        len: usize,
        needed: usize,
        width: usize,
        height: usize,
        stride: usize,
    },
    #[error("invalid configuration: {0}")]
    Config(#[from] InvalidSetting),
}

/// One border found in a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContourInfo {
    pub kind: BorderKind,
    /// Index of the parent border in [`Extraction::contours`] (for a hole: the outer border
    /// it is inside; for an outer border: the hole it lies in), `None` at the top level.
    pub parent: Option<usize>,
    pub moments: Moments,
    start: usize,
    len: usize,
}

/// The selected object of interest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelectedObject<'a> {
    /// Its index in [`Extraction::contours`].
    pub index: usize,
    /// Its outer border points, in following order.
    pub points: &'a [Point],
    pub moments: Moments,
    /// [`Moments::principal_axis_rad`].
    pub principal_axis_rad: f64,
}

/// Whether a frame shows an object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ObjectStatus<'a> {
    Object(SelectedObject<'a>),
    /// No outer contour of at least the minimum area (publish "no object", not nothing).
    NoObject,
}

/// The result of one frame, borrowing the extractor's buffers until the next frame.
#[derive(Debug, Clone, Copy)]
pub struct Extraction<'a> {
    threshold: u8,
    contours: &'a [ContourInfo],
    points: &'a [Point],
    selected: Option<usize>,
}

impl<'a> Extraction<'a> {
    /// The threshold used (low class `0..=t`, high class `t+1..=255`). For a frame with a
    /// single grey level under Otsu, that level (and nothing is foreground).
    pub fn threshold(&self) -> u8 {
        self.threshold
    }

    /// All borders, in raster order of their first pixel (the order of Suzuki-Abe's scan).
    pub fn contours(&self) -> &'a [ContourInfo] {
        self.contours
    }

    /// The points of contour `index` (empty for an index out of range).
    pub fn points(&self, index: usize) -> &'a [Point] {
        self.contours
            .get(index)
            .and_then(|c| self.points.get(c.start..c.start + c.len))
            .unwrap_or(&[])
    }

    /// Index of the selected object's outer contour.
    pub fn selected(&self) -> Option<usize> {
        self.selected
    }

    /// The selected object, or no object.
    pub fn object(&self) -> ObjectStatus<'a> {
        match self
            .selected
            .and_then(|i| self.contours.get(i).map(|c| (i, c)))
        {
            Some((index, c)) => ObjectStatus::Object(SelectedObject {
                index,
                points: self.points(index),
                moments: c.moments,
                principal_axis_rad: c.moments.principal_axis_rad(),
            }),
            None => ObjectStatus::NoObject,
        }
    }
}

/// Label values in the padded binary image.
const BG: u8 = 0;
const FG: u8 = 1;
/// Visited border pixel whose right neighbour was not examined as background (NBD).
const MARK_POS: u8 = 2;
/// Visited border pixel whose right neighbour was examined as background (-NBD).
const MARK_NEG: u8 = 3;

/// Neighbour steps, clockwise on screen starting west: w, nw, n, ne, e, se, s, sw.
const DX: [i64; 8] = [-1, -1, 0, 1, 1, 1, 0, -1];
const DY: [i64; 8] = [0, -1, -1, -1, 0, 1, 1, 1];
const EAST: usize = 4;

/// Thresholds frames and follows borders, reusing its buffers across frames.
#[derive(Debug)]
pub struct ContourExtractor {
    config: ExtractorConfig,
    /// Padded label image, (width + 2) x (height + 2); the one-pixel frame is always
    /// background.
    labels: Vec<u8>,
    /// Border number (contour index + 2) of each marked pixel; only read where `labels` says
    /// the pixel is marked, so it is never cleared.
    border_of: Vec<u32>,
    padded_width: usize,
    padded_height: usize,
    points: Vec<Point>,
    contours: Vec<ContourInfo>,
    last_centroid_px: Option<[f64; 2]>,
    /// The histogram's pair counters (Otsu only), all zero between frames.
    pair_counts: Vec<u16>,
}

impl ContourExtractor {
    /// An extractor with the given settings; buffers are sized by the first frame.
    pub fn new(config: ExtractorConfig) -> Result<Self, ExtractError> {
        config.validate()?;
        Ok(ContourExtractor {
            config,
            labels: Vec::new(),
            border_of: Vec::new(),
            padded_width: 0,
            padded_height: 0,
            points: Vec::new(),
            contours: Vec::new(),
            last_centroid_px: None,
            pair_counts: Vec::new(),
        })
    }

    /// An extractor preallocated for frames of `width` x `height` px and up to `points`
    /// border points per frame, so that even the first frame allocates nothing.
    pub fn with_capacity(
        config: ExtractorConfig,
        width: usize,
        height: usize,
        points: usize,
    ) -> Result<Self, ExtractError> {
        let mut ex = Self::new(config)?;
        check_size(width, height)?;
        ex.ensure_size(width, height);
        ex.points.reserve(points);
        ex.contours.reserve(points / 4 + 16);
        if ex.config.threshold == ThresholdMode::Otsu {
            ex.pair_counts.resize(threshold::PAIR_TABLE_LEN, 0);
        }
        Ok(ex)
    }

    pub fn config(&self) -> &ExtractorConfig {
        &self.config
    }

    /// Forgets the last selected object (for [`Selection::NearestToLast`]).
    pub fn reset(&mut self) {
        self.last_centroid_px = None;
    }

    /// Thresholds and follows the borders of one frame read in place: row `y` is
    /// `frame[y * stride..y * stride + width]`.
    pub fn extract(
        &mut self,
        frame: &[u8],
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<Extraction<'_>, ExtractError> {
        check_layout(frame.len(), width, height, stride)?;
        let (threshold, any_foreground) = match self.config.threshold {
            ThresholdMode::Fixed(t) => (t, true),
            ThresholdMode::Otsu => {
                let hist =
                    threshold::histogram(frame, width, height, stride, &mut self.pair_counts);
                match otsu_threshold(&hist) {
                    Some(t) => (t, true),
                    // A single grey level: report it, with nothing in the foreground.
                    None => (frame.first().copied().unwrap_or(0), false),
                }
            }
        };
        self.ensure_size(width, height);
        self.binarize(frame, width, height, stride, threshold, any_foreground);
        self.points.clear();
        self.contours.clear();
        self.follow_all(width, height);
        let selected = self.select();
        self.last_centroid_px = selected
            .and_then(|i| self.contours.get(i))
            .map(|c| c.moments.centroid_px)
            .or(self.last_centroid_px);
        Ok(Extraction {
            threshold,
            contours: &self.contours,
            points: &self.points,
            selected,
        })
    }

    fn ensure_size(&mut self, width: usize, height: usize) {
        let (pw, ph) = (width + 2, height + 2);
        if pw != self.padded_width || ph != self.padded_height {
            self.padded_width = pw;
            self.padded_height = ph;
            self.labels.clear();
            self.labels.resize(pw * ph, BG);
            self.border_of.clear();
            self.border_of.resize(pw * ph, 0);
        }
    }

    /// Writes 0/1 into the interior of the padded label image (the frame stays 0).
    fn binarize(
        &mut self,
        frame: &[u8],
        width: usize,
        height: usize,
        stride: usize,
        t: u8,
        any_foreground: bool,
    ) {
        let pw = self.padded_width;
        let rows = frame.chunks(stride).take(height);
        let dst_rows = self.labels.chunks_mut(pw).skip(1).take(height);
        for (src, dst) in rows.zip(dst_rows) {
            let (Some(src), Some(dst)) = (src.get(..width), dst.get_mut(1..=width)) else {
                continue;
            };
            match (any_foreground, self.config.polarity) {
                (false, _) => dst.fill(BG),
                (true, Polarity::BrightObject) => {
                    for (d, &s) in dst.iter_mut().zip(src) {
                        *d = u8::from(s > t);
                    }
                }
                (true, Polarity::DarkObject) => {
                    for (d, &s) in dst.iter_mut().zip(src) {
                        *d = u8::from(s <= t);
                    }
                }
            }
        }
    }

    /// The raster scan of Suzuki-Abe (their Appendix I, algorithm 1).
    fn follow_all(&mut self, width: usize, height: usize) {
        let pw = self.padded_width;
        for y in 1..=height {
            let row = y * pw;
            let end = row + width + 1; // index of the right padding pixel
                                       // LNBD: the border number of the last border met on this row; 1 is the frame.
            let mut lnbd: u32 = 1;
            let mut i = row + 1;
            while i < end {
                let v = self.labels[i];
                if v == BG {
                    // Nothing starts on a background run.
                    i = first_differing(&self.labels, i + 1, end, BG);
                    continue;
                }
                let left = self.labels[i - 1];
                let right = self.labels[i + 1];
                if v == FG && left == BG {
                    self.follow(i, 0, BorderKind::Outer, lnbd, pw);
                } else if (v == FG || v == MARK_POS) && right == BG {
                    if v == MARK_POS {
                        lnbd = self.border_of[i];
                    }
                    self.follow(i, EAST, BorderKind::Hole, lnbd, pw);
                } else if v == FG {
                    // Inside a run of unvisited foreground nothing starts and LNBD stays: go
                    // to the run's first pixel that is not, or to its last pixel when the run
                    // ends on background (a hole may start there).
                    let next = first_differing(&self.labels, i + 1, end + 1, FG);
                    i = if self.labels[next] == BG {
                        (next - 1).max(i + 1)
                    } else {
                        next
                    };
                    continue;
                }
                if self.labels[i] != FG {
                    lnbd = self.border_of[i];
                }
                i += 1;
            }
        }
    }

    /// Follows one border starting at padded index `start`, whose background neighbour is in
    /// direction `from_dir`.
    fn follow(&mut self, start: usize, from_dir: usize, kind: BorderKind, lnbd: u32, pw: usize) {
        let nbd = self.contours.len() as u32 + 2;
        // Parent from the type of border LNBD (Suzuki-Abe Table 1; the frame is a hole).
        let parent = if lnbd >= 2 {
            let li = (lnbd - 2) as usize;
            self.contours
                .get(li)
                .and_then(|l| if l.kind != kind { Some(li) } else { l.parent })
        } else {
            None
        };
        let offsets: [isize; 8] = {
            let w = pw as isize;
            [-1, -w - 1, -w, -w + 1, 1, w + 1, w, w - 1]
        };
        let step = |i: usize, d: usize| i.wrapping_add_signed(offsets[d]);
        let first = self.points.len();
        let mut sums = MomentSums::default();
        let mut x = (start % pw) as i64 - 1;
        let mut y = (start / pw) as i64 - 1;

        // (3.1) clockwise from the background neighbour, the first foreground neighbour.
        // Every index touched is a neighbour of a foreground pixel, inside the padding.
        let found = (0..8)
            .map(|k| (from_dir + k) & 7)
            .find(|&d| self.labels[step(start, d)] != BG);
        match found {
            None => {
                self.labels[start] = MARK_NEG;
                self.border_of[start] = nbd;
                self.points.push(Point {
                    x: x as u32,
                    y: y as u32,
                });
                sums.push(x as u32, y as u32);
            }
            Some(d1) => {
                let pos1 = step(start, d1);
                let mut pos3 = start;
                let mut back = d1; // direction from pos3 to pos2
                loop {
                    self.points.push(Point {
                        x: x as u32,
                        y: y as u32,
                    });
                    sums.push(x as u32, y as u32);
                    // (3.3) counter-clockwise from the element after pos2.
                    let mut east_background = false;
                    let mut d4 = back;
                    for k in 1..=8 {
                        let d = (back + 8 - k) & 7;
                        if self.labels[step(pos3, d)] != BG {
                            d4 = d;
                            break;
                        }
                        if d == EAST {
                            east_background = true;
                        }
                    }
                    // (3.4)
                    if east_background {
                        self.labels[pos3] = MARK_NEG;
                        self.border_of[pos3] = nbd;
                    } else if self.labels[pos3] == FG {
                        self.labels[pos3] = MARK_POS;
                        self.border_of[pos3] = nbd;
                    }
                    let pos4 = step(pos3, d4);
                    // (3.5)
                    if pos4 == start && pos3 == pos1 {
                        break;
                    }
                    x += DX[d4];
                    y += DY[d4];
                    back = (d4 + 4) & 7;
                    pos3 = pos4;
                }
            }
        }
        self.contours.push(ContourInfo {
            kind,
            parent,
            moments: sums.finish(),
            start: first,
            len: self.points.len() - first,
        });
    }

    fn select(&self) -> Option<usize> {
        let candidates = self.contours.iter().enumerate().filter(|(_, c)| {
            c.kind == BorderKind::Outer && c.moments.area_px2 >= self.config.min_object_area_px2
        });
        let largest = |cands: &mut dyn Iterator<Item = (usize, &ContourInfo)>| {
            cands
                .fold(None::<(usize, f64)>, |best, (i, c)| match best {
                    Some((_, a)) if a >= c.moments.area_px2 => best,
                    _ => Some((i, c.moments.area_px2)),
                })
                .map(|(i, _)| i)
        };
        match (self.config.selection, self.last_centroid_px) {
            (Selection::NearestToLast, Some([lx, ly])) => candidates
                .fold(None::<(usize, f64)>, |best, (i, c)| {
                    let [cx, cy] = c.moments.centroid_px;
                    let d2 = (cx - lx).powi(2) + (cy - ly).powi(2);
                    match best {
                        Some((_, b)) if b <= d2 => best,
                        _ => Some((i, d2)),
                    }
                })
                .map(|(i, _)| i),
            _ => largest(&mut { candidates }),
        }
    }
}

/// The first index in `from..end` whose label is not `value`, or `end`: 32 labels at a time
/// (four words), then the word, then the byte.
#[inline]
fn first_differing(labels: &[u8], from: usize, end: usize, value: u8) -> usize {
    let Some(run) = labels.get(from..end) else {
        return end;
    };
    let pattern = u64::from_le_bytes([value; 8]);
    let diff = |word: &[u8]| u64::from_le_bytes(word.try_into().unwrap_or([value; 8])) ^ pattern;
    let mut blocks = run.chunks_exact(32);
    let mut at = from;
    for block in &mut blocks {
        let (a, b) = block.split_at(16);
        let ((w0, w1), (w2, w3)) = (a.split_at(8), b.split_at(8));
        if diff(w0) | diff(w1) | diff(w2) | diff(w3) != 0 {
            break;
        }
        at += 32;
    }
    let rest = run.get(at - from..).unwrap_or(&[]);
    let mut words = rest.chunks_exact(8);
    for word in &mut words {
        let d = diff(word);
        if d != 0 {
            return at + (d.trailing_zeros() / 8) as usize;
        }
        at += 8;
    }
    words
        .remainder()
        .iter()
        .position(|&l| l != value)
        .map_or(end, |k| at + k)
}

fn check_size(width: usize, height: usize) -> Result<(), ExtractError> {
    if width == 0 || height == 0 || width > MAX_FRAME_DIM_PX || height > MAX_FRAME_DIM_PX {
        return Err(ExtractError::FrameSize { width, height });
    }
    Ok(())
}

fn check_layout(
    len: usize,
    width: usize,
    height: usize,
    stride: usize,
) -> Result<(), ExtractError> {
    check_size(width, height)?;
    if stride < width {
        return Err(ExtractError::Stride { stride, width });
    }
    let needed = (height - 1) * stride + width;
    if len < needed {
        return Err(ExtractError::BufferTooShort {
            len,
            needed,
            width,
            height,
            stride,
        });
    }
    Ok(())
}

/// At most `max_points` of `points`, evenly spaced along the sequence and in order, starting
/// with the first (for a fixed-capacity message); all of them when they fit.
pub fn decimate(points: &[Point], max_points: usize) -> impl Iterator<Item = Point> + '_ {
    let n = points.len();
    let m = n.min(max_points);
    (0..m).filter_map(move |k| points.get(k * n / m.max(1)).copied())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_differing_finds_the_exact_end_of_every_run() {
        // Runs of every length from every start, ending at every position of the 32-label
        // blocks and the words, or not ending before `end`.
        for value in [BG, FG] {
            for len in 0..100 {
                for from in 0..9 {
                    let mut labels = vec![value; 120];
                    let stop = from + len;
                    if let Some(l) = labels.get_mut(stop) {
                        *l = MARK_POS;
                    }
                    for end in [stop.min(120), 120] {
                        let expected = if stop < end { stop } else { end };
                        assert_eq!(
                            first_differing(&labels, from, end, value),
                            expected,
                            "value {value}, from {from}, run {len}, end {end}"
                        );
                    }
                }
            }
        }
        assert_eq!(first_differing(&[0; 4], 3, 2, BG), 2, "an empty range");
    }
}
