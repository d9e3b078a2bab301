//! The linearised friction cones (eqs. 2.27-2.32) and the reduced problem of eqs. 2.34-2.37:
//! `min |h|²` subject to `A h + b <= 0`, with `A = A^c N` and `b = A^c f^p`.
//!
//! Beyond the thesis, a least normal force `f_min` per contact
//! ([`ReducedProblem::require_min_normal_force`]): `n` more rows `-N_(3i) h + f_min - f^p_(3i)
//! <= 0`. A controller that cannot hold a contact below some force (its force mode ends below
//! the switching threshold) then gets forces it can apply that still balance the wrench; raising
//! one contact's force after the allocation breaks the balance, and the object moves until
//! the contacts' tangential forces make up for it, past their cones if need be.

use crate::grasp::{decompose, dot3, Contact, Decomposition, Factor, GraspMap};
use crate::AllocError;

/// The fewest and most pyramid faces accepted.
pub const MIN_FACES: usize = 3;
/// See [`MIN_FACES`].
pub const MAX_FACES: usize = 1024;

/// The `m` rows of `A_i^c` (eq. 2.29) for friction coefficient `mu`: row `k` (`k = 1..m`, with
/// `phi_k = 2 pi k / m` and vertex `m + 1` being vertex 1) is eq. 2.28,
///
/// `[-mu (sin phi_{k+1} cos phi_k - sin phi_k cos phi_{k+1}),  sin phi_k - sin phi_{k+1},
///   cos phi_{k+1} - cos phi_k]`,
///
/// applied to `[alpha_n, alpha_t1, alpha_t2]` and required `<= 0`.
///
/// Notes on the thesis: the printed matrix of eq. 2.30 has typos in its last rows (it mixes
/// sines and cosines); the rows here are derived from eq. 2.28. Eq. 2.28 as printed describes
/// the edge between the vertices `-v_k` and `-v_{k+1}`, so the pyramid is the point reflection
/// of the one with vertices `v_k` of eq. 2.27; for even `m` (all the thesis's examples) the two
/// are the same set, for odd `m` it is still an `m`-gon inscribed in the circle of radius
/// `mu alpha_n`.
pub fn friction_cone_rows(mu: f64, faces: usize) -> Result<Vec<[f64; 3]>, AllocError> {
    if !(mu.is_finite() && mu > 0.0) {
        return Err(AllocError::InvalidFriction(mu));
    }
    if !(MIN_FACES..=MAX_FACES).contains(&faces) {
        return Err(AllocError::InvalidFaces(faces));
    }
    let step = 2.0 * std::f64::consts::PI / faces as f64;
    // Each vertex angle `phi_k = step k` is evaluated once: row k reuses the sine and cosine of
    // `phi_{k+1}` from row k + 1's `phi_k`, and the last row those of `phi_1` (the same numbers
    // as evaluating both angles for every row).
    let first = step.sin_cos();
    let mut current = first;
    Ok((1..=faces)
        .map(|k| {
            let (sin_k, cos_k) = current;
            let (sin_n, cos_n) = if k == faces {
                first
            } else {
                (step * (k + 1) as f64).sin_cos()
            };
            current = (sin_n, cos_n);
            [
                -mu * (sin_n * cos_k - sin_k * cos_n),
                sin_k - sin_n,
                cos_n - cos_k,
            ]
        })
        .collect())
}

/// The reduced problem `min |h|²  s.t.  A h + b <= 0` (eqs. 2.34-2.37) for one grasp, friction
/// coefficient, number of faces and external wrench, with everything needed to map `h` back
/// to contact forces.
#[derive(Debug, Clone)]
pub struct ReducedProblem {
    contacts: usize,
    faces: usize,
    rank: usize,
    range_residual: f64,
    wrench_norm: f64,
    cone_rows: Vec<[f64; 3]>,
    /// `f^p`, length `3n`.
    particular: Vec<f64>,
    /// `N`, column-major `3n × p`.
    null_basis: Vec<f64>,
    /// `A`, row-major `nm × p`.
    a: Vec<f64>,
    /// `b`, length `nm` (plus `n` with a least normal force).
    b: Vec<f64>,
    /// The least normal force per contact, N (0: none, the thesis's problem).
    min_normal_n: f64,
}

impl ReducedProblem {
    /// Builds `f^p`, `N` (a QR of `G'`, or the SVD of `G` when it is rank-deficient), the cone
    /// rows, `A` and `b`. `wrench_ext` is `w_ext` of eq. 2.5 (`[force_n; torque_n_m]` in the
    /// object frame): the contacts must produce `G f = -w_ext`.
    pub fn new(
        grasp_map: &GraspMap,
        mu: f64,
        faces: usize,
        wrench_ext: [f64; 6],
    ) -> Result<Self, AllocError> {
        Self::with_decomposition(grasp_map, mu, faces, wrench_ext, decompose)
    }

    /// As [`ReducedProblem::new`], with `f^p` and `N` from `decompose` (the tests compare the
    /// QR and SVD paths through it).
    pub(crate) fn with_decomposition(
        grasp_map: &GraspMap,
        mu: f64,
        faces: usize,
        wrench_ext: [f64; 6],
        decompose: impl FnOnce(&GraspMap, &[f64; 6]) -> Result<Decomposition, AllocError>,
    ) -> Result<Self, AllocError> {
        if !wrench_ext.iter().all(|v| v.is_finite()) {
            return Err(AllocError::InvalidWrench);
        }
        let cone_rows = friction_cone_rows(mu, faces)?;
        let decomposition = decompose(grasp_map, &wrench_ext)?;
        let contacts = grasp_map.contact_count();
        let dim = 3 * contacts;
        let p = dim - decomposition.rank;
        let rows = contacts * faces;
        let mut a = vec![0.0; rows * p];
        let mut b = vec![0.0; rows];
        for i in 0..contacts {
            let fp = [
                decomposition.particular[3 * i],
                decomposition.particular[3 * i + 1],
                decomposition.particular[3 * i + 2],
            ];
            for (j, row) in cone_rows.iter().enumerate() {
                let r = i * faces + j;
                b[r] = dot3(row, &fp);
                for k in 0..p {
                    let column = &decomposition.null_basis[k * dim..(k + 1) * dim];
                    a[r * p + k] = row[0] * column[3 * i]
                        + row[1] * column[3 * i + 1]
                        + row[2] * column[3 * i + 2];
                }
            }
        }
        Ok(ReducedProblem {
            contacts,
            faces,
            rank: decomposition.rank,
            range_residual: decomposition.range_residual,
            wrench_norm: wrench_ext.iter().map(|v| v * v).sum::<f64>().sqrt(),
            cone_rows,
            particular: decomposition.particular,
            null_basis: decomposition.null_basis,
            a,
            b,
            min_normal_n: 0.0,
        })
    }

    /// Requires every contact's normal force to be at least `min_normal_n` (0: no such rows,
    /// the thesis's problem): `n` more constraints, after the `nm` cone rows.
    pub fn require_min_normal_force(mut self, min_normal_n: f64) -> Result<Self, AllocError> {
        self.set_min_normal_force(min_normal_n)?;
        Ok(self)
    }

    /// As [`Self::require_min_normal_force`], in place (a new value replaces the last; 0
    /// removes the rows).
    pub fn set_min_normal_force(&mut self, min_normal_n: f64) -> Result<(), AllocError> {
        if !(min_normal_n.is_finite() && min_normal_n >= 0.0) {
            return Err(AllocError::InvalidMinNormalForce(min_normal_n));
        }
        let p = self.null_dim();
        let dim = 3 * self.contacts;
        let cone_rows = self.contacts * self.faces;
        self.a.truncate(cone_rows * p);
        self.b.truncate(cone_rows);
        self.min_normal_n = min_normal_n;
        if min_normal_n > 0.0 {
            for i in 0..self.contacts {
                for k in 0..p {
                    self.a.push(-self.null_basis[k * dim + 3 * i]);
                }
                self.b.push(0.0);
            }
            self.set_min_normal_rows();
        }
        Ok(())
    }

    /// `b` of the least-normal-force rows from `f^p`.
    fn set_min_normal_rows(&mut self) {
        let cone_rows = self.contacts * self.faces;
        for i in 0..self.contacts {
            if let Some(b) = self.b.get_mut(cone_rows + i) {
                *b = self.min_normal_n - self.particular[3 * i];
            }
        }
    }

    /// The least normal force per contact (0: none).
    pub fn min_normal_force_n(&self) -> f64 {
        self.min_normal_n
    }

    /// Replaces the wrench: `f^p`, `b` and the range test anew from `factor` (that of
    /// `grasp_map`, which this problem was built from), the same operations as
    /// [`ReducedProblem::new`], so bit for bit the problem it would build.
    fn set_wrench(&mut self, grasp_map: &GraspMap, factor: &Factor, wrench_ext: [f64; 6]) {
        let decomposition_particular = factor.particular(3 * self.contacts, &wrench_ext);
        self.range_residual =
            crate::grasp::range_residual(grasp_map, &decomposition_particular, &wrench_ext);
        self.wrench_norm = wrench_ext.iter().map(|v| v * v).sum::<f64>().sqrt();
        for i in 0..self.contacts {
            let fp = [
                decomposition_particular[3 * i],
                decomposition_particular[3 * i + 1],
                decomposition_particular[3 * i + 2],
            ];
            for (j, row) in self.cone_rows.iter().enumerate() {
                self.b[i * self.faces + j] = dot3(row, &fp);
            }
        }
        self.particular = decomposition_particular;
        self.set_min_normal_rows();
    }

    /// Number of contacts `n`.
    pub fn contact_count(&self) -> usize {
        self.contacts
    }

    /// Number of pyramid faces `m` per contact.
    pub fn faces(&self) -> usize {
        self.faces
    }

    /// Numerical rank of `G` (6 for a full-rank grasp).
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// Dimension `p = 3n - rank` of `h` (the null space of `G`).
    pub fn null_dim(&self) -> usize {
        3 * self.contacts - self.rank
    }

    /// Number of constraints: `nm`, plus `n` with a least normal force.
    pub fn constraint_count(&self) -> usize {
        self.b.len()
    }

    /// Whether `G f^p = -w_ext` holds (to 1e-9 relative): false only for a rank-deficient `G`
    /// whose range does not contain the wrench.
    pub fn wrench_in_range(&self) -> bool {
        self.range_residual <= 1e-9 * self.wrench_norm.max(f64::MIN_POSITIVE)
    }

    /// `f^p = -G⁺ w_ext` (eq. 2.7), length `3n`.
    pub fn particular_force(&self) -> &[f64] {
        &self.particular
    }

    /// Column `k` of the orthonormal null-space basis `N` (eq. 2.8), length `3n`.
    pub fn null_basis_column(&self, k: usize) -> Option<&[f64]> {
        let dim = 3 * self.contacts;
        self.null_basis.get(k * dim..(k + 1) * dim)
    }

    /// The `m` rows of each `A_i^c` (eq. 2.28).
    pub fn cone_rows(&self) -> &[[f64; 3]] {
        &self.cone_rows
    }

    /// Row `r` of `A = A^c N` (eq. 2.36), then the least-normal-force rows `-N_(3i)`, length `p`.
    pub fn a_row(&self, r: usize) -> Option<&[f64]> {
        let p = self.null_dim();
        self.a.get(r * p..(r + 1) * p)
    }

    /// `b = A^c f^p` (eq. 2.37), then the least-normal-force rows' `f_min - f^p_(3i)`.
    pub fn b(&self) -> &[f64] {
        &self.b
    }

    /// `f = f^p + N h` (eqs. 2.6, 2.8), stacked, length `3n`.
    pub fn forces_from_internal(&self, h: &[f64]) -> Vec<f64> {
        let dim = 3 * self.contacts;
        let mut f = self.particular.clone();
        for (k, hk) in h.iter().enumerate().take(self.null_dim()) {
            let column = &self.null_basis[k * dim..(k + 1) * dim];
            for (fi, ni) in f.iter_mut().zip(column) {
                *fi += ni * hk;
            }
        }
        f
    }

    /// The value `t* = min_h max(max_r (A h + b)_r, -|b|_inf)` of the phase-1 linear program
    /// (simplex, see [`crate::phase_one`]): the problem is feasible iff `t* <= 0`.
    pub fn feasibility_margin(&self) -> Result<f64, AllocError> {
        crate::phase_one::min_max_violation(self)
    }

    /// KKT residuals of `(h, lambda)` for `min |h|² s.t. A h + b <= 0` with the thesis's
    /// multipliers (eqs. 2.40-2.42).
    pub fn kkt(&self, h: &[f64], lambda: &[f64]) -> Kkt {
        let p = self.null_dim();
        let mut stationarity: Vec<f64> = h.iter().map(|v| 2.0 * v).collect();
        stationarity.resize(p, 0.0);
        let mut primal: f64 = f64::NEG_INFINITY;
        let mut complementarity: f64 = 0.0;
        let mut dual: f64 = 0.0;
        for (r, &br) in self.b.iter().enumerate() {
            let row = &self.a[r * p..(r + 1) * p];
            let g = row.iter().zip(h).map(|(a, x)| a * x).sum::<f64>() + br;
            primal = primal.max(g);
            let l = lambda.get(r).copied().unwrap_or(0.0);
            dual = dual.min(l);
            complementarity = complementarity.max((l * g).abs());
            for (s, a) in stationarity.iter_mut().zip(row) {
                *s += a * l;
            }
        }
        Kkt {
            stationarity: stationarity.iter().map(|v| v * v).sum::<f64>().sqrt(),
            primal_violation: primal.max(0.0),
            dual_violation: -dual,
            complementarity,
        }
    }

    pub(crate) fn a(&self) -> &[f64] {
        &self.a
    }
}

/// A grasp, friction coefficient and face count prepared once for many wrenches: the
/// decomposition of `G` (the QR of `G'` or its SVD), `N` and `A = A^c N` are kept, and each
/// wrench costs only `f^p` and `b` (the 1 kHz loop, where only gravity in the object frame
/// turns). The problem it gives for a wrench is bit for bit [`ReducedProblem::new`]'s.
#[derive(Debug, Clone)]
pub struct PreparedGrasp {
    grasp_map: GraspMap,
    /// The contacts it was built from, when built from contacts.
    contacts: Option<Vec<Contact>>,
    mu: f64,
    factor: Factor,
    problem: ReducedProblem,
}

impl PreparedGrasp {
    /// Prepares `grasp_map` with friction `mu` and `faces` pyramid faces.
    pub fn new(grasp_map: &GraspMap, mu: f64, faces: usize) -> Result<Self, AllocError> {
        let factor = Factor::new(grasp_map)?;
        let wrench = [0.0; 6];
        let decomposition = factor.decomposition(grasp_map, &wrench);
        let problem = ReducedProblem::with_decomposition(grasp_map, mu, faces, wrench, |_, _| {
            Ok(decomposition)
        })?;
        Ok(Self {
            grasp_map: grasp_map.clone(),
            contacts: None,
            mu,
            factor,
            problem,
        })
    }

    /// Prepares the grasp of `contacts` (object frame).
    pub fn from_contacts(contacts: &[Contact], mu: f64, faces: usize) -> Result<Self, AllocError> {
        let mut prepared = Self::new(&GraspMap::from_contacts(contacts)?, mu, faces)?;
        prepared.contacts = Some(contacts.to_vec());
        Ok(prepared)
    }

    /// Requires every contact's normal force to be at least `min_normal_n` in every problem
    /// it gives ([`ReducedProblem::require_min_normal_force`]).
    pub fn with_min_normal_force(mut self, min_normal_n: f64) -> Result<Self, AllocError> {
        self.set_min_normal_force(min_normal_n)?;
        Ok(self)
    }

    /// As [`Self::with_min_normal_force`], in place.
    pub fn set_min_normal_force(&mut self, min_normal_n: f64) -> Result<(), AllocError> {
        self.problem.set_min_normal_force(min_normal_n)
    }

    /// Whether this was prepared from exactly these contacts, `mu`, `faces` and least normal
    /// force.
    pub fn is_for(&self, contacts: &[Contact], mu: f64, faces: usize, min_normal_n: f64) -> bool {
        self.contacts.as_deref() == Some(contacts)
            && self.mu.to_bits() == mu.to_bits()
            && self.problem.faces == faces
            && self.problem.min_normal_n.to_bits() == min_normal_n.to_bits()
    }

    /// The grasp map.
    pub fn grasp_map(&self) -> &GraspMap {
        &self.grasp_map
    }

    /// The reduced problem for `wrench_ext` (`[force_n; torque_n_m]`, object frame).
    pub fn problem(&mut self, wrench_ext: [f64; 6]) -> Result<&ReducedProblem, AllocError> {
        if !wrench_ext.iter().all(|v| v.is_finite()) {
            return Err(AllocError::InvalidWrench);
        }
        self.problem
            .set_wrench(&self.grasp_map, &self.factor, wrench_ext);
        Ok(&self.problem)
    }
}

/// KKT residuals (eqs. 2.40-2.42) of a candidate `(h, lambda)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kkt {
    /// `|2 h + A' lambda|`.
    pub stationarity: f64,
    /// `max(0, max_r (A h + b)_r)`.
    pub primal_violation: f64,
    /// `max(0, -min_r lambda_r)`.
    pub dual_violation: f64,
    /// `max_r |lambda_r (A h + b)_r|`.
    pub complementarity: f64,
}
