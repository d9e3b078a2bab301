//! Contacts, the grasp map `G` (eq. 2.4) and its decomposition into the particular solution
//! `f^p = -G⁺ w_ext` (eq. 2.7) and an orthonormal basis `N` of the null space (eq. 2.8).

use crate::AllocError;

/// The largest number of contacts accepted (the pipeline uses 2 to 4).
pub const MAX_CONTACTS: usize = 16;

/// How far from unit length / orthogonal a contact frame may be (it is validated, never
/// silently re-orthonormalised).
const FRAME_TOLERANCE: f64 = 1e-6;

/// Singular values below `RANK_TOLERANCE * sigma_max` count as zero.
const RANK_TOLERANCE: f64 = 1e-9;

/// A point contact with friction, in the object frame `O` (origin at the centre of mass).
///
/// The contact frame `C_i` is `[normal, tangent1, tangent2]` (eq. 2.1): `normal` is the unit
/// inward normal `n̂_i`, the tangents span the tangent plane. Forces are expressed in this
/// frame as `[alpha_n, alpha_t1, alpha_t2]`. The frame must be orthonormal; its handedness is
/// free (the thesis's third contact of eq. 2.54 uses a left-handed one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Contact point `c_i` in the object frame, m.
    pub position_m: [f64; 3],
    /// Unit inward normal `n̂_i` in the object frame.
    pub normal: [f64; 3],
    /// First unit tangent `t̂_1,i` in the object frame.
    pub tangent1: [f64; 3],
    /// Second unit tangent `t̂_2,i` in the object frame.
    pub tangent2: [f64; 3],
}

impl Contact {
    /// A contact with an explicit frame; checks that every number is finite and that the frame
    /// is orthonormal to 1e-6.
    pub fn new(
        position_m: [f64; 3],
        normal: [f64; 3],
        tangent1: [f64; 3],
        tangent2: [f64; 3],
    ) -> Result<Self, AllocError> {
        let contact = Contact {
            position_m,
            normal,
            tangent1,
            tangent2,
        };
        contact.validate(0)?;
        Ok(contact)
    }

    /// A contact of a planar grasp: the object lies in the `z = 0` plane of its frame, the
    /// contact is at `position_m` with inward normal `inward_normal` (any non-zero length, it is
    /// normalised); `tangent1` is the normal turned by +90° about `z` (in the plane) and
    /// `tangent2` is the plane normal `+z`.
    pub fn planar(position_m: [f64; 2], inward_normal: [f64; 2]) -> Result<Self, AllocError> {
        let length =
            (inward_normal[0] * inward_normal[0] + inward_normal[1] * inward_normal[1]).sqrt();
        if !(length.is_finite() && length > 0.0 && position_m.iter().all(|v| v.is_finite())) {
            return Err(AllocError::InvalidContact {
                index: 0,
                reason: "planar contact needs a finite position and a finite non-zero normal"
                    .into(),
            });
        }
        let (nx, ny) = (inward_normal[0] / length, inward_normal[1] / length);
        Contact::new(
            [position_m[0], position_m[1], 0.0],
            [nx, ny, 0.0],
            [-ny, nx, 0.0],
            [0.0, 0.0, 1.0],
        )
    }

    /// Checks finiteness and orthonormality; `index` names the contact in the error.
    pub(crate) fn validate(&self, index: usize) -> Result<(), AllocError> {
        let all = [self.position_m, self.normal, self.tangent1, self.tangent2];
        if !all.iter().flatten().all(|v| v.is_finite()) {
            return Err(AllocError::InvalidContact {
                index,
                reason: "non-finite number".into(),
            });
        }
        let axes = [
            ("normal", self.normal),
            ("tangent1", self.tangent1),
            ("tangent2", self.tangent2),
        ];
        for (name, axis) in axes {
            if (dot3(&axis, &axis).sqrt() - 1.0).abs() > FRAME_TOLERANCE {
                return Err(AllocError::InvalidContact {
                    index,
                    reason: format!("{name} is not a unit vector"),
                });
            }
        }
        let pairs = [
            ("normal", self.normal, "tangent1", self.tangent1),
            ("normal", self.normal, "tangent2", self.tangent2),
            ("tangent1", self.tangent1, "tangent2", self.tangent2),
        ];
        for (na, a, nb, b) in pairs {
            if dot3(&a, &b).abs() > FRAME_TOLERANCE {
                return Err(AllocError::InvalidContact {
                    index,
                    reason: format!("{na} and {nb} are not orthogonal"),
                });
            }
        }
        Ok(())
    }
}

/// The grasp map `G ∈ R^{6×3n}` (eq. 2.4): `w = G f^c`, with `f^c` the stacked contact forces,
/// each in its contact frame `[normal, t1, t2]`, and `w = [force; torque]` about the origin of the
/// object frame.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspMap {
    /// One 6-vector per column, `3n` columns.
    columns: Vec<[f64; 6]>,
}

impl GraspMap {
    /// Builds `G` from contacts: the column of axis `e` of contact `i` is `[e; p_i × e]`.
    pub fn from_contacts(contacts: &[Contact]) -> Result<Self, AllocError> {
        check_contact_count(contacts.len())?;
        let mut columns = Vec::with_capacity(3 * contacts.len());
        for (index, contact) in contacts.iter().enumerate() {
            contact.validate(index)?;
            for axis in [contact.normal, contact.tangent1, contact.tangent2] {
                let torque = cross3(&contact.position_m, &axis);
                columns.push([axis[0], axis[1], axis[2], torque[0], torque[1], torque[2]]);
            }
        }
        Ok(GraspMap { columns })
    }

    /// Takes `G` as 6 rows of `3n` finite numbers (e.g. the printed eq. 2.54).
    pub fn from_rows(rows: &[Vec<f64>]) -> Result<Self, AllocError> {
        if rows.len() != 6 {
            return Err(AllocError::InvalidGraspMap(format!(
                "expected 6 rows, got {}",
                rows.len()
            )));
        }
        let width = rows.first().map_or(0, Vec::len);
        if width == 0 || !width.is_multiple_of(3) {
            return Err(AllocError::InvalidGraspMap(format!(
                "expected 3n columns (n >= 1), got {width}"
            )));
        }
        check_contact_count(width / 3)?;
        let mut columns = vec![[0.0; 6]; width];
        for (r, row) in rows.iter().enumerate() {
            if row.len() != width {
                return Err(AllocError::InvalidGraspMap(format!(
                    "row {r} has {} columns, row 0 has {width}",
                    row.len()
                )));
            }
            for (c, &value) in row.iter().enumerate() {
                if !value.is_finite() {
                    return Err(AllocError::InvalidGraspMap(format!(
                        "entry ({r}, {c}) is not finite"
                    )));
                }
                if let Some(column) = columns.get_mut(c) {
                    column[r] = value;
                }
            }
        }
        Ok(GraspMap { columns })
    }

    /// The number of contacts `n`.
    pub fn contact_count(&self) -> usize {
        self.columns.len() / 3
    }

    /// Entry `(row, col)`, or `None` outside the 6 x 3n matrix.
    pub fn get(&self, row: usize, col: usize) -> Option<f64> {
        self.columns.get(col).and_then(|c| c.get(row)).copied()
    }

    /// The wrench `G f` produced by the contact forces `forces_n` (one `[normal, t1, t2]` per
    /// contact); `None` when the number of contacts differs.
    pub fn wrench_of(&self, forces_n: &[[f64; 3]]) -> Option<[f64; 6]> {
        if forces_n.len() != self.contact_count() {
            return None;
        }
        let mut wrench = [0.0; 6];
        for (column, value) in self.columns.iter().zip(forces_n.iter().flatten()) {
            for (w, g) in wrench.iter_mut().zip(column) {
                *w += g * value;
            }
        }
        Some(wrench)
    }
}

fn check_contact_count(n: usize) -> Result<(), AllocError> {
    if n == 0 || n > MAX_CONTACTS {
        return Err(AllocError::ContactCount(n));
    }
    Ok(())
}

/// `f^p` and `N` of eqs. 2.6-2.8.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Decomposition {
    /// Numerical rank of `G`.
    pub rank: usize,
    /// `f^p = -G⁺ w_ext`, length `3n`.
    pub particular: Vec<f64>,
    /// Orthonormal basis of `null(G)`, column-major, `3n × (3n - rank)`.
    pub null_basis: Vec<f64>,
    /// `|G f^p + w_ext|`: non-zero when `w_ext` is outside the range of a rank-deficient `G`.
    pub range_residual: f64,
}

/// The most columns `3n` of `G`.
const MAX_COLUMNS: usize = 3 * MAX_CONTACTS;

/// Safety factor of the QR path's full-rank certificate (rounding in `R` and `R⁻¹`, far below
/// a factor 2 at any condition number the certificate accepts).
const CERTIFICATE_MARGIN: f64 = 2.0;

/// `f^p` and `N`: from a Householder QR of `G'` when `G` certifiably has full row rank 6 (the
/// pipeline's grasps of 3 or more contacts), otherwise from the SVD of `G`. Both give the same
/// rank, the same `f^p` and the same null space (the bases may differ by an orthogonal
/// transform of `h`, which leaves the minimiser `f` unchanged); the QR is several times cheaper.
pub(crate) fn decompose(g: &GraspMap, wrench_ext: &[f64; 6]) -> Result<Decomposition, AllocError> {
    Ok(Factor::new(g)?.decomposition(g, wrench_ext))
}

/// The part of the decomposition that depends on `G` alone: `N`, and what gives `f^p` for any
/// wrench. `Factor::new(g)?.decomposition(g, w)` is [`decompose`]`(g, w)`, the same operations
/// in the same order, so a factor kept across wrenches gives bit for bit the same `f^p`.
#[derive(Debug, Clone)]
pub(crate) struct Factor {
    rank: usize,
    null_basis: Vec<f64>,
    kind: FactorKind,
}

#[derive(Debug, Clone)]
enum FactorKind {
    /// The Householder vectors and `R` of `G'` (see [`QrFactor`]).
    Qr(Box<QrFactor>),
    /// `u_k` (6 entries each), `sigma_k` and `v_k` (`3n` each) of the SVD, `k < rank`.
    Svd {
        u: Vec<[f64; 6]>,
        sigma: Vec<f64>,
        v: Vec<Vec<f64>>,
    },
}

/// The Householder QR of `G' = Q [R; 0]`: `a[j]` holds the Householder vectors `v_k` (rows
/// `k..n` of column `k`, `v_k[k] = 1`) below and on the diagonal and `R`'s strict upper
/// triangle above (`R[i][j] = a[j][i]`, `i < j`), `diag` the diagonal of `R`.
#[derive(Debug, Clone)]
struct QrFactor {
    n: usize,
    a: [[f64; MAX_COLUMNS]; 6],
    tau: [f64; 6],
    diag: [f64; 6],
}

impl QrFactor {
    fn r(&self, i: usize, j: usize) -> f64 {
        if i == j {
            self.diag[i]
        } else {
            self.a[j][i]
        }
    }

    /// Applies `Q = H_0 H_1 ... H_5` to `x` in place.
    fn apply_q(&self, x: &mut [f64]) {
        let n = self.n;
        for k in (0..6).rev() {
            let v = &self.a[k][k..n];
            let y = &mut x[k..n];
            let s = self.tau[k] * dot(v, y);
            for (yi, vi) in y.iter_mut().zip(v) {
                *yi -= s * vi;
            }
        }
    }
}

impl Factor {
    /// The QR of `G'` when it certifies full rank, else the SVD.
    pub(crate) fn new(g: &GraspMap) -> Result<Self, AllocError> {
        match factor_qr(g) {
            Some(factor) => Ok(factor),
            None => factor_svd(g),
        }
    }

    /// `f^p` and `|G f^p + w_ext|` for `wrench_ext`, with `N`.
    pub(crate) fn decomposition(&self, g: &GraspMap, wrench_ext: &[f64; 6]) -> Decomposition {
        let particular = self.particular(g.columns.len(), wrench_ext);
        let range_residual = range_residual(g, &particular, wrench_ext);
        Decomposition {
            rank: self.rank,
            particular,
            null_basis: self.null_basis.clone(),
            range_residual,
        }
    }

    /// `f^p = -G⁺ w_ext`, length `cols` (`3n`).
    pub(crate) fn particular(&self, cols: usize, wrench_ext: &[f64; 6]) -> Vec<f64> {
        let mut particular = vec![0.0; cols];
        match &self.kind {
            FactorKind::Qr(qr) => {
                // f^p = -Q [R'⁻¹ w; 0]: forward substitution with R', then Q.
                for i in 0..6 {
                    let s: f64 = (0..i).map(|l| qr.r(l, i) * particular[l]).sum();
                    particular[i] = (wrench_ext[i] - s) / qr.diag[i];
                }
                qr.apply_q(&mut particular);
                for value in &mut particular {
                    *value = -*value;
                }
            }
            FactorKind::Svd { u, sigma, v } => {
                // f^p = -sum_k v_k (u_k' w) / sigma_k over the range.
                for ((uk, sk), vk) in u.iter().zip(sigma).zip(v) {
                    let coefficient = (0..6).map(|r| uk[r] * wrench_ext[r]).sum::<f64>() / sk;
                    for (value, vi) in particular.iter_mut().zip(vk) {
                        *value -= vi * coefficient;
                    }
                }
            }
        }
        particular
    }
}

/// [`decompose`] by the QR of `G'` alone: `None` where it does not certify full rank.
#[cfg(test)]
pub(crate) fn decompose_qr(g: &GraspMap, wrench_ext: &[f64; 6]) -> Option<Decomposition> {
    factor_qr(g).map(|f| f.decomposition(g, wrench_ext))
}

/// [`decompose`] by the SVD of `G` alone (any rank).
#[cfg(test)]
pub(crate) fn decompose_svd(
    g: &GraspMap,
    wrench_ext: &[f64; 6],
) -> Result<Decomposition, AllocError> {
    Ok(factor_svd(g)?.decomposition(g, wrench_ext))
}

/// The QR factor of `G'` (`3n × 6`, `R` upper triangular `6 × 6`): with `Q = [Q1 Q2]`,
/// `G = R' Q1'`, so `N = Q2` and `f^p = -G⁺ w_ext = -Q1 R'⁻¹ w_ext` (the minimum-norm solution).
///
/// `None` (use the SVD) unless `G` has full row rank by the SVD's own test
/// `sigma_min > RANK_TOLERANCE sigma_max`, certified without the singular values (those of `G`
/// are those of `R`) by `sigma_min >= 1 / |R⁻¹|_F` and `sigma_max <= |R|_F`:
/// `|R|_F |R⁻¹|_F < 1 / (CERTIFICATE_MARGIN RANK_TOLERANCE)`. The bound is pessimistic by at
/// most a factor `6 CERTIFICATE_MARGIN`, so grasps within a factor 12 of the tolerance (and
/// any non-finite intermediate) go to the SVD, which decides exactly as before.
fn factor_qr(g: &GraspMap) -> Option<Factor> {
    let n = g.columns.len();
    if !(6..=MAX_COLUMNS).contains(&n) {
        return None;
    }
    let mut a = [[0.0; MAX_COLUMNS]; 6];
    for (i, column) in g.columns.iter().enumerate() {
        for (row, &value) in a.iter_mut().zip(column) {
            row[i] = value;
        }
    }
    let mut tau = [0.0; 6];
    let mut diag = [0.0; 6];
    for k in 0..6 {
        let (head, tail) = a.split_at_mut(k + 1);
        let x = &mut head[k][k..n];
        let alpha = x[0];
        let sigma: f64 = x[1..].iter().map(|v| v * v).sum();
        x[0] = 1.0;
        if sigma == 0.0 {
            // Already triangular in this column: H_k = I.
            diag[k] = alpha;
            continue;
        }
        let norm = (alpha * alpha + sigma).sqrt();
        let beta = if alpha >= 0.0 { -norm } else { norm };
        tau[k] = (beta - alpha) / beta;
        diag[k] = beta;
        let scale = 1.0 / (alpha - beta);
        for v in &mut x[1..] {
            *v *= scale;
        }
        let v = &*x;
        for column in tail.iter_mut() {
            let y = &mut column[k..n];
            let s = tau[k] * dot(v, y);
            for (yi, vi) in y.iter_mut().zip(v) {
                *yi -= s * vi;
            }
        }
    }
    let qr = QrFactor { n, a, tau, diag };

    // Full-rank certificate, written so that NaN fails it: first the cheap necessary test on
    // the diagonal (`sigma_min / sigma_max <= min |R_kk| / max |R_kk|`), then the bound.
    let largest = diag.iter().fold(0.0_f64, |m, d| m.max(d.abs()));
    let smallest = diag.iter().fold(f64::INFINITY, |m, d| m.min(d.abs()));
    let threshold = CERTIFICATE_MARGIN * RANK_TOLERANCE;
    let diagonal_passes = smallest > threshold * largest;
    if !diagonal_passes {
        return None;
    }
    let mut r_frobenius2 = 0.0;
    let mut inverse_frobenius2 = 0.0;
    for j in 0..6 {
        // Column j of R⁻¹ by back substitution.
        let mut x = [0.0; 6];
        x[j] = 1.0 / diag[j];
        for i in (0..j).rev() {
            let s: f64 = (i + 1..=j).map(|l| qr.r(i, l) * x[l]).sum();
            x[i] = -s / diag[i];
        }
        inverse_frobenius2 += x.iter().map(|v| v * v).sum::<f64>();
        r_frobenius2 += (0..=j).map(|i| qr.r(i, j) * qr.r(i, j)).sum::<f64>();
    }
    let certified = (r_frobenius2 * inverse_frobenius2).sqrt() * threshold < 1.0;
    if !certified {
        return None;
    }
    // N = Q2 = Q [0; I].
    let mut null_basis = vec![0.0; n * (n - 6)];
    for (j, column) in null_basis.chunks_exact_mut(n).enumerate() {
        column[6 + j] = 1.0;
        qr.apply_q(column);
    }
    Some(Factor {
        rank: 6,
        null_basis,
        kind: FactorKind::Qr(Box::new(qr)),
    })
}

/// The SVD factor of `G` (faer): any rank.
fn factor_svd(g: &GraspMap) -> Result<Factor, AllocError> {
    let cols = g.columns.len();
    let matrix = faer::Mat::<f64>::from_fn(6, cols, |r, c| {
        g.columns
            .get(c)
            .and_then(|col| col.get(r))
            .copied()
            .unwrap_or(0.0)
    });
    let svd = matrix
        .svd()
        .map_err(|_| AllocError::Numerical("SVD of the grasp map did not converge".into()))?;
    let u = svd.U();
    let v = svd.V();
    let s = svd.S().column_vector();
    let size = s.nrows();
    let sigma_max = if size > 0 { s[0] } else { 0.0 };
    let rank = (0..size)
        .filter(|&k| s[k] > RANK_TOLERANCE * sigma_max && s[k] > 0.0)
        .count();
    let u_range = (0..rank)
        .map(|k| std::array::from_fn(|r| u[(r, k)]))
        .collect();
    let sigma = (0..rank).map(|k| s[k]).collect();
    let v_range = (0..rank)
        .map(|k| (0..cols).map(|i| v[(i, k)]).collect())
        .collect();
    let mut null_basis = Vec::with_capacity(cols * (cols - rank));
    for k in rank..cols {
        for i in 0..cols {
            null_basis.push(v[(i, k)]);
        }
    }
    Ok(Factor {
        rank,
        null_basis,
        kind: FactorKind::Svd {
            u: u_range,
            sigma,
            v: v_range,
        },
    })
}

/// `|G f^p + w_ext|`.
pub(crate) fn range_residual(g: &GraspMap, particular: &[f64], wrench_ext: &[f64; 6]) -> f64 {
    let mut produced = [0.0; 6];
    for (column, value) in g.columns.iter().zip(particular) {
        for (w, gv) in produced.iter_mut().zip(column) {
            *w += gv * value;
        }
    }
    produced
        .iter()
        .zip(wrench_ext)
        .map(|(p, w)| (p + w) * (p + w))
        .sum::<f64>()
        .sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub(crate) fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross3(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
