//! The synthetic source's renderer: the planar object seen by the pinhole camera, drawn by
//! scanline polygon fill straight into a caller-provided frame buffer.

use dexpipe_world::geometry::Homography;
use nalgebra::Isometry3;

use crate::camera::{image_from_plane, Intrinsics};
use crate::shape::{Mask, ObjectShape};
use crate::CameraError;

/// Where the object lies on the world plane z = 0 (`plane_from_object`): its origin at
/// (x_m, y_m) and its x axis turned by `yaw_rad` about world +z.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanarPose {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

impl PlanarPose {
    /// The map from object-plane to world-plane coordinates (a rigid motion of the plane),
    /// as a homography.
    pub fn homography(&self) -> Homography {
        let (s, c) = self.yaw_rad.sin_cos();
        Homography::from_rows([[c, -s, self.x_m], [s, c, self.y_m], [0.0, 0.0, 1.0]])
    }
}

/// What is on the plane.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene {
    pub shape: ObjectShape,
    pub plane_from_object: PlanarPose,
}

/// How frames look. The default is a bright object (grey 200) on a dark background (grey 40),
/// 4x4 anti-aliasing, no gradient, no noise: contour-extraction's default polarity
/// (`BrightObject`) matches it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderOptions {
    /// Grey level of the object.
    pub object_grey: u8,
    /// Grey level of the background.
    pub background_grey: u8,
    /// Anti-aliasing: sub-scanlines per pixel row (with exact horizontal coverage) for
    /// polygons, samples per axis for masks; 1 = off (a pixel is object when its centre is
    /// inside). 1..=16.
    pub antialias_samples: u32,
    /// Illumination gradient: the brightness gain changes by `gradient[0]` from the left to
    /// the right edge and by `gradient[1]` from the top to the bottom edge (gain 1 at the
    /// centre), e.g. [0.3, 0.0] is 15 % darker on the left and 15 % brighter on the right.
    pub gradient: [f64; 2],
    /// Standard deviation of the additive Gaussian noise, in grey levels (0 = none).
    pub noise_sigma_grey: f64,
    /// Noise seed; frame `seq`'s noise depends only on (seed, seq).
    pub seed: u64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            object_grey: 200,
            background_grey: 40,
            antialias_samples: 4,
            gradient: [0.0, 0.0],
            noise_sigma_grey: 0.0,
            seed: 0x5eed,
        }
    }
}

/// The caller's frame buffer layout: row `y` is `buf[y * stride..y * stride + width]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameLayout {
    pub width: usize,
    pub height: usize,
    pub stride: usize,
}

/// What `FrameHeader` carries about a rendered frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameGeometry {
    pub intrinsics: Intrinsics,
    pub world_from_camera: Isometry3<f64>,
    /// Object plane (world z = 0) to image, see [`image_from_plane`].
    pub image_from_plane: Homography,
}

/// Nearest depth rendered, in m: polygon parts closer than this are clipped.
const NEAR_M: f64 = 1e-3;

#[derive(Debug, Clone, Copy)]
struct Edge {
    y_top: f64,
    y_bot: f64,
    x_top: f64,
    dx_dy: f64,
}

/// Renders frames; owns its scratch (edge lists, one row of coverage), reused across frames,
/// so rendering allocates nothing after the first frame of a scene.
#[derive(Debug)]
pub struct Renderer {
    intrinsics: Intrinsics,
    options: RenderOptions,
    clipped: Vec<[f64; 3]>,
    edges: Vec<Edge>,
    active: Vec<usize>,
    crossings: Vec<f64>,
    full_delta: Vec<f32>,
    partial: Vec<f32>,
    coverage: Vec<f32>,
}

impl Renderer {
    pub fn new(intrinsics: Intrinsics, options: RenderOptions) -> Result<Self, CameraError> {
        if !(1..=16).contains(&options.antialias_samples) {
            return Err(CameraError::Render(format!(
                "antialias_samples must be 1..=16, got {}",
                options.antialias_samples
            )));
        }
        if !(options.noise_sigma_grey.is_finite() && options.noise_sigma_grey >= 0.0) {
            return Err(CameraError::Render(format!(
                "noise_sigma_grey must be finite and >= 0, got {}",
                options.noise_sigma_grey
            )));
        }
        if !options
            .gradient
            .iter()
            .all(|g| g.is_finite() && g.abs() <= 2.0)
        {
            return Err(CameraError::Render(format!(
                "gradient entries must be finite and within [-2, 2], got {:?}",
                options.gradient
            )));
        }
        let w = intrinsics.width_px as usize;
        Ok(Renderer {
            intrinsics,
            options,
            clipped: Vec::new(),
            edges: Vec::new(),
            active: Vec::new(),
            crossings: Vec::new(),
            full_delta: vec![0.0; w + 1],
            partial: vec![0.0; w + 1],
            coverage: vec![0.0; w],
        })
    }

    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    pub fn options(&self) -> &RenderOptions {
        &self.options
    }

    /// The layout of a tightly packed frame for these intrinsics.
    pub fn packed_layout(&self) -> FrameLayout {
        let w = self.intrinsics.width_px as usize;
        FrameLayout {
            width: w,
            height: self.intrinsics.height_px as usize,
            stride: w,
        }
    }

    /// Renders frame `frame_seq` of `scene` seen from `world_from_camera` into `out` (e.g. the
    /// loaned shared-memory sample), writing every pixel of every row exactly once and nothing
    /// else (bytes between `width` and `stride` are left as they are).
    pub fn render_into(
        &mut self,
        scene: &Scene,
        world_from_camera: &Isometry3<f64>,
        frame_seq: u64,
        out: &mut [u8],
        layout: FrameLayout,
    ) -> Result<FrameGeometry, CameraError> {
        let (w, h) = (
            self.intrinsics.width_px as usize,
            self.intrinsics.height_px as usize,
        );
        if layout.width != w || layout.height != h || layout.stride < w {
            return Err(CameraError::Layout(format!(
                "frame layout {}x{} stride {} does not fit the camera's {w}x{h}",
                layout.width, layout.height, layout.stride
            )));
        }
        let needed = (h - 1) * layout.stride + w;
        if out.len() < needed {
            return Err(CameraError::Layout(format!(
                "frame buffer of {} B is smaller than the {needed} B the layout needs",
                out.len()
            )));
        }
        let pose_finite = world_from_camera
            .translation
            .vector
            .iter()
            .all(|v| v.is_finite())
            && world_from_camera
                .rotation
                .coords
                .iter()
                .all(|v| v.is_finite());
        let obj = scene.plane_from_object;
        if !(pose_finite && obj.x_m.is_finite() && obj.y_m.is_finite() && obj.yaw_rad.is_finite()) {
            return Err(CameraError::Pose(
                "camera or object pose is not finite".into(),
            ));
        }
        let h_plane = image_from_plane(&self.intrinsics, world_from_camera);
        let h_object = h_plane.compose(&obj.homography());
        let mut noise = Noise::new(self.options.seed, frame_seq, self.options.noise_sigma_grey);
        match &scene.shape {
            ObjectShape::Polygon(poly) => {
                self.prepare_polygon(poly.vertices_m(), &h_object);
                self.fill_polygon(out, layout, &mut noise);
            }
            ObjectShape::Mask(mask) => match h_object.inverse() {
                Ok(object_from_image) => {
                    self.fill_mask(mask, &object_from_image, out, layout, &mut noise);
                }
                // A degenerate view (the camera in the plane): the plane is seen edge-on.
                Err(_) => {
                    self.edges.clear();
                    self.fill_polygon(out, layout, &mut noise);
                }
            },
        }
        Ok(FrameGeometry {
            intrinsics: self.intrinsics,
            world_from_camera: *world_from_camera,
            image_from_plane: h_plane,
        })
    }

    /// Projects, clips at the near depth (in homogeneous coordinates, before the division) and
    /// builds the edge list sorted by top.
    fn prepare_polygon(&mut self, vertices_m: &[[f64; 2]], h: &Homography) {
        self.clipped.clear();
        self.edges.clear();
        let n = vertices_m.len();
        let proj = |v: &[f64; 2]| h.apply_homogeneous([v[0], v[1], 1.0]);
        for i in 0..n {
            let (Some(a), Some(b)) = (vertices_m.get(i), vertices_m.get((i + 1) % n)) else {
                continue;
            };
            let (a, b) = (proj(a), proj(b));
            let (ina, inb) = (a[2] >= NEAR_M, b[2] >= NEAR_M);
            if ina {
                self.clipped.push(a);
            }
            if ina != inb {
                let s = (NEAR_M - a[2]) / (b[2] - a[2]);
                self.clipped
                    .push([a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]), NEAR_M]);
            }
        }
        let m = self.clipped.len();
        for i in 0..m {
            let (Some(a), Some(b)) = (self.clipped.get(i), self.clipped.get((i + 1) % m)) else {
                continue;
            };
            let (x0, y0, x1, y1) = (a[0] / a[2], a[1] / a[2], b[0] / b[2], b[1] / b[2]);
            if y0 == y1 || !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite()) {
                continue;
            }
            let dx_dy = (x1 - x0) / (y1 - y0);
            let (y_top, x_top, y_bot) = if y0 < y1 { (y0, x0, y1) } else { (y1, x1, y0) };
            self.edges.push(Edge {
                y_top,
                y_bot,
                x_top,
                dx_dy,
            });
        }
        self.edges
            .sort_unstable_by(|a, b| a.y_top.total_cmp(&b.y_top));
    }

    fn fill_polygon(&mut self, out: &mut [u8], layout: FrameLayout, noise: &mut Noise) {
        let (w, h) = (layout.width, layout.height);
        let samples = self.options.antialias_samples as usize;
        let weight = 1.0 / samples as f32;
        let shade = Shade::new(&self.options, w, h);
        self.active.clear();
        let mut next_edge = 0;
        for v in 0..h {
            let row_has_spans = self
                .edges
                .get(next_edge)
                .is_some_and(|e| e.y_top < v as f64 + 0.5)
                || !self.active.is_empty();
            if row_has_spans {
                for s in 0..samples {
                    let y = if samples == 1 {
                        v as f64
                    } else {
                        v as f64 - 0.5 + (s as f64 + 0.5) / samples as f64
                    };
                    while let Some(e) = self.edges.get(next_edge) {
                        if e.y_top > y {
                            break;
                        }
                        self.active.push(next_edge);
                        next_edge += 1;
                    }
                    let edges = &self.edges;
                    self.active
                        .retain(|&i| edges.get(i).is_some_and(|e| e.y_bot > y));
                    self.crossings.clear();
                    for &i in &self.active {
                        if let Some(e) = edges.get(i) {
                            self.crossings.push(e.x_top + (y - e.y_top) * e.dx_dy);
                        }
                    }
                    self.crossings.sort_unstable_by(f64::total_cmp);
                    for pair in self.crossings.chunks_exact(2) {
                        if let [xa, xb] = *pair {
                            if samples == 1 {
                                add_span_centres(&mut self.full_delta, xa, xb, w);
                            } else {
                                add_span_coverage(
                                    &mut self.full_delta,
                                    &mut self.partial,
                                    xa,
                                    xb,
                                    w,
                                    weight,
                                );
                            }
                        }
                    }
                }
            }
            let start = v * layout.stride;
            let Some(row) = out.get_mut(start..start + w) else {
                continue;
            };
            if row_has_spans {
                let mut full = 0.0f32;
                for (u, cov) in self.coverage.iter_mut().enumerate().take(w) {
                    full += self.full_delta[u];
                    *cov = (full + self.partial[u]).clamp(0.0, 1.0);
                }
                self.full_delta.fill(0.0);
                self.partial.fill(0.0);
            } else {
                self.coverage.fill(0.0);
            }
            shade.row(&self.coverage, v, row, noise);
        }
    }

    fn fill_mask(
        &mut self,
        mask: &Mask,
        object_from_image: &Homography,
        out: &mut [u8],
        layout: FrameLayout,
        noise: &mut Noise,
    ) {
        let (w, h) = (layout.width, layout.height);
        let n = self.options.antialias_samples as usize;
        let shade = Shade::new(&self.options, w, h);
        let offsets = |k: usize| {
            if n == 1 {
                0.0
            } else {
                (k as f64 + 0.5) / n as f64 - 0.5
            }
        };
        let rows = object_from_image.rows();
        let col_u = [rows[0][0], rows[1][0], rows[2][0]];
        let inv_samples = 1.0 / (n * n) as f32;
        for v in 0..h {
            let start = v * layout.stride;
            let Some(row) = out.get_mut(start..start + w) else {
                continue;
            };
            for (u, cov) in self.coverage.iter_mut().enumerate().take(w) {
                let mut hits = 0u32;
                for sy in 0..n {
                    let base = object_from_image.apply_homogeneous([
                        u as f64 + offsets(0),
                        v as f64 + offsets(sy),
                        1.0,
                    ]);
                    for sx in 0..n {
                        let d = offsets(sx) - offsets(0);
                        let q: [f64; 3] = std::array::from_fn(|i| base[i] + col_u[i] * d);
                        if q[2] > 0.0 && mask.contains(q[0] / q[2], q[1] / q[2]) {
                            hits += 1;
                        }
                    }
                }
                *cov = hits as f32 * inv_samples;
            }
            shade.row(&self.coverage, v, row, noise);
        }
    }
}

/// Adds a span sampled at pixel centres: pixels u with xa <= u < xb.
fn add_span_centres(delta: &mut [f32], xa: f64, xb: f64, w: usize) {
    let ua = xa.ceil().clamp(0.0, w as f64) as usize;
    let ub = xb.ceil().clamp(0.0, w as f64) as usize;
    if ua < ub {
        if let Some(d) = delta.get_mut(ua) {
            *d += 1.0;
        }
        if let Some(d) = delta.get_mut(ub) {
            *d -= 1.0;
        }
    }
}

/// Adds the exact horizontal coverage of [xa, xb) on one sub-scanline of weight `weight`;
/// pixel u covers [u - 0.5, u + 0.5).
fn add_span_coverage(
    delta: &mut [f32],
    partial: &mut [f32],
    xa: f64,
    xb: f64,
    w: usize,
    weight: f32,
) {
    let lo = -0.5;
    let hi = w as f64 - 0.5;
    let (xa, xb) = (xa.clamp(lo, hi), xb.clamp(lo, hi));
    if xb <= xa {
        return;
    }
    let ua = ((xa + 0.5).floor() as usize).min(w - 1);
    let ub = (xb + 0.5).floor() as usize; // may be w
    if ua == ub {
        if let Some(p) = partial.get_mut(ua) {
            *p += (xb - xa) as f32 * weight;
        }
        return;
    }
    if let Some(p) = partial.get_mut(ua) {
        *p += (ua as f64 + 0.5 - xa) as f32 * weight;
    }
    if ua + 1 < ub {
        if let Some(d) = delta.get_mut(ua + 1) {
            *d += weight;
        }
        if let Some(d) = delta.get_mut(ub) {
            *d -= weight;
        }
    }
    if ub < w {
        if let Some(p) = partial.get_mut(ub) {
            *p += (xb - (ub as f64 - 0.5)) as f32 * weight;
        }
    }
}

/// Grey level from coverage, gradient and noise.
struct Shade {
    object: f32,
    background: f32,
    gain_x_per_px: f32,
    gain_origin: f32,
    gain_y_per_px: f32,
}

impl Shade {
    fn new(o: &RenderOptions, w: usize, h: usize) -> Self {
        let gx = o.gradient[0] as f32 / (w.max(2) - 1) as f32;
        let gy = o.gradient[1] as f32 / (h.max(2) - 1) as f32;
        Shade {
            object: f32::from(o.object_grey),
            background: f32::from(o.background_grey),
            gain_x_per_px: gx,
            gain_y_per_px: gy,
            gain_origin: 1.0 - 0.5 * (o.gradient[0] + o.gradient[1]) as f32,
        }
    }

    /// Writes one row: grey = (background + (object - background) coverage) gain + noise,
    /// rounded half up and saturated to 0..=255.
    fn row(&self, coverage: &[f32], v: usize, out: &mut [u8], noise: &mut Noise) {
        let gain0 = self.gain_origin + self.gain_y_per_px * v as f32;
        let (bg, span, gx) = (
            self.background,
            self.object - self.background,
            self.gain_x_per_px,
        );
        let px = out.iter_mut().zip(coverage).enumerate();
        if noise.sigma == 0.0 {
            for (u, (o, &c)) in px {
                let g = (bg + span * c) * (gain0 + gx * u as f32);
                *o = (g + 0.5).max(0.0) as u8; // `as` saturates at 255
            }
        } else {
            for (u, (o, &c)) in px {
                let g = (bg + span * c) * (gain0 + gx * u as f32) + noise.sample();
                *o = (g + 0.5).max(0.0) as u8;
            }
        }
    }
}

/// Seeded Gaussian noise, deterministic per (seed, frame): a xoshiro256** stream through a
/// 4096-entry table of the standard normal quantile function, linearly interpolated (the
/// quantiles at (i + 0.5) / 4096, so tails are cut at 3.7 sigma; the table is rescaled to unit
/// variance). About ten times cheaper than Box-Muller, which matters at 1920x1080 and 30 Hz.
struct Noise {
    sigma: f32,
    state: [u64; 4],
    spare: u32,
    has_spare: bool,
}

const NOISE_TABLE_BITS: u32 = 12;
const NOISE_TABLE_LEN: usize = 1 << NOISE_TABLE_BITS;

fn noise_table() -> &'static [f32; NOISE_TABLE_LEN + 1] {
    static TABLE: std::sync::OnceLock<[f32; NOISE_TABLE_LEN + 1]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut q = [0.0f64; NOISE_TABLE_LEN + 1];
        for (i, v) in q.iter_mut().enumerate().take(NOISE_TABLE_LEN) {
            *v = normal_quantile((i as f64 + 0.5) / NOISE_TABLE_LEN as f64);
        }
        q[NOISE_TABLE_LEN] = q[NOISE_TABLE_LEN - 1];
        // Variance of the interpolated distribution: each cell [q_i, q_i+1] uniform in the
        // parameter, so E[z^2] = mean over cells of (a^2 + ab + b^2) / 3.
        let var = q
            .windows(2)
            .map(|w| (w[0] * w[0] + w[0] * w[1] + w[1] * w[1]) / 3.0)
            .sum::<f64>()
            / NOISE_TABLE_LEN as f64;
        let scale = 1.0 / var.sqrt();
        q.map(|v| (v * scale) as f32)
    })
}

/// The standard normal quantile (P. J. Acklam's rational approximation, relative error
/// < 1.2e-9), for p in (0, 1).
fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e+01,
        2.209460984245205e+02,
        -2.759285104469687e+02,
        1.38357751867269e+02,
        -3.066479806614716e+01,
        2.506628277459239e+00,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e+01,
        1.615858368580409e+02,
        -1.556989798598866e+02,
        6.680131188771972e+01,
        -1.328068155288572e+01,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-03,
        -3.223964580411365e-01,
        -2.400758277161838e+00,
        -2.549732539343734e+00,
        4.374664141464968e+00,
        2.938163982698783e+00,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-03,
        3.224671290700398e-01,
        2.445134137142996e+00,
        3.754408661907416e+00,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl Noise {
    fn new(seed: u64, frame_seq: u64, sigma: f64) -> Self {
        let mut s = seed ^ frame_seq.wrapping_mul(0xd134_2543_de82_ef95);
        let state = [
            splitmix64(&mut s),
            splitmix64(&mut s),
            splitmix64(&mut s),
            splitmix64(&mut s),
        ];
        Noise {
            sigma: sigma as f32,
            state,
            spare: 0,
            has_spare: false,
        }
    }

    #[inline]
    fn next_u64(&mut self) -> u64 {
        let s = &mut self.state;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    #[inline]
    fn sample(&mut self) -> f32 {
        let bits = if self.has_spare {
            self.has_spare = false;
            self.spare
        } else {
            let r = self.next_u64();
            self.spare = r as u32;
            self.has_spare = true;
            (r >> 32) as u32
        };
        let table = noise_table();
        let index = (bits >> (32 - NOISE_TABLE_BITS)) as usize;
        let frac = (bits & ((1 << (32 - NOISE_TABLE_BITS)) - 1)) as f32
            * (1.0 / (1u32 << (32 - NOISE_TABLE_BITS)) as f32);
        let (a, b) = (table[index], table[index + 1]);
        self.sigma * (a + (b - a) * frac)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_gaussian_and_seeded() {
        let mut n = Noise::new(1, 2, 3.0);
        let samples: Vec<f32> = (0..200_000).map(|_| n.sample()).collect();
        let mean = samples.iter().map(|&x| f64::from(x)).sum::<f64>() / samples.len() as f64;
        let var = samples
            .iter()
            .map(|&x| (f64::from(x) - mean).powi(2))
            .sum::<f64>()
            / samples.len() as f64;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var.sqrt() - 3.0).abs() < 0.03, "sigma {}", var.sqrt());
        let beyond_2 = samples.iter().filter(|x| x.abs() > 6.0).count() as f64;
        // P(|z| > 2) = 4.55 %, P(|z| > 1) = 31.7 %.
        assert!((beyond_2 / samples.len() as f64 - 0.0455).abs() < 0.003);
        let beyond_1 = samples.iter().filter(|x| x.abs() > 3.0).count() as f64;
        assert!((beyond_1 / samples.len() as f64 - 0.3173).abs() < 0.004);
        assert!((normal_quantile(0.975) - 1.959964).abs() < 1e-6);
        assert!((normal_quantile(0.001) + 3.090232).abs() < 1e-6);
        let mut again = Noise::new(1, 2, 3.0);
        assert_eq!(again.sample(), samples[0]);
        let mut other = Noise::new(1, 3, 3.0);
        assert_ne!(other.sample(), samples[0]);
    }

    #[test]
    fn span_coverage_is_exact() {
        let w = 6;
        let (mut d, mut p) = (vec![0.0; w + 1], vec![0.0; w + 1]);
        add_span_coverage(&mut d, &mut p, 0.25, 3.75, w, 1.0);
        let mut full = 0.0;
        let cov: Vec<f32> = (0..w)
            .map(|u| {
                full += d[u];
                full + p[u]
            })
            .collect();
        // Pixel u covers [u - 0.5, u + 0.5): 0 -> 0.25, 1..3 -> 1, 4 -> 0.25 (3.5..3.75).
        assert_eq!(cov, vec![0.25, 1.0, 1.0, 1.0, 0.25, 0.0]);
        let (mut d, mut p) = (vec![0.0; w + 1], vec![0.0; w + 1]);
        add_span_coverage(&mut d, &mut p, 2.6, 3.1, w, 0.5);
        assert_eq!((p[3], d.iter().sum::<f32>()), (0.25, 0.0));
        // Clipped at the right edge.
        let (mut d, mut p) = (vec![0.0; w + 1], vec![0.0; w + 1]);
        add_span_coverage(&mut d, &mut p, 4.0, 100.0, w, 1.0);
        assert_eq!((p[4], d[5], d[6], p[5]), (0.5, 1.0, -1.0, 0.0));
    }
}
