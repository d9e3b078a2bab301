//! The default method: the dual active-set method of Goldfarb and Idnani (1983) applied to
//! `min ½|h|²  s.t.  A h + b <= 0` (the same minimiser as eq. 2.34; its multipliers are half
//! the thesis's, which are reported).
//!
//! The Hessian is the identity, so the unconstrained minimum is `h = 0` and no factorisation of
//! the Hessian is needed; a thin QR of the active constraint normals gives the primal step
//! (the projection of the violated constraint's normal on their orthogonal complement) and the
//! dual step. Every full step adds a violated constraint and strictly increases the objective;
//! a partial step drops a constraint whose multiplier reaches zero. It terminates in a finite
//! number of steps with the KKT conditions satisfied, or with an exact infeasibility
//! certificate: a violated constraint whose normal lies in the span of the active normals with
//! no multiplier that can decrease (then `y = (r, 1)` gives `y >= 0, A'y = 0, b'y > 0`).
//!
//! Warm start: the previous active set is re-imposed as equalities; constraints with a
//! negative equality multiplier (or linearly dependent ones) are dropped until the point is
//! the minimiser over the remaining set, which is a valid starting pair of the method. Any
//! set of indices is accepted (out-of-range and repeated ones are ignored), so a stale or
//! unrelated set costs steps, not correctness; [`kkt_holds`] is the independent check the
//! allocator applies to a warm-started answer before it accepts it.

use crate::problem::ReducedProblem;
use crate::Status;

/// `|z| <= DEPENDENCE_TOLERANCE |n|`: the constraint normal is in the span of the active ones.
const DEPENDENCE_TOLERANCE: f64 = 1e-10;
/// Dual step components below this are treated as zero.
const RATIO_TOLERANCE: f64 = 1e-12;
/// [`kkt_holds`]: residuals up to this times `|b| + |h|` are accepted (rounding is ~1e-15).
const CHECK_TOLERANCE: f64 = 1e-9;

pub(crate) struct Outcome {
    pub h: Vec<f64>,
    /// Thesis multipliers (eq. 2.40), length `nm`.
    pub lambda: Vec<f64>,
    pub active: Vec<usize>,
    pub status: Status,
    pub iterations: usize,
    /// Whether any index of the warm start was a constraint of this problem (else the solve
    /// was cold).
    pub warm_started: bool,
}

/// Thin QR of the active normals `n_j = -a_j`, flat and allocated once per solve: `q` holds the
/// orthonormal columns (column `k` at `k p..(k + 1) p`), `r` the columns of the upper
/// triangular factor packed (column `k`, of `k + 1` entries, at `k (k + 1) / 2`).
struct Factor {
    p: usize,
    len: usize,
    q: Vec<f64>,
    r: Vec<f64>,
}

/// Buffers of [`Factor::rebuild`], reused across the rebuilds of one solve.
#[derive(Default)]
struct Scratch {
    normal: Vec<f64>,
    w: Vec<f64>,
    z: Vec<f64>,
}

impl Factor {
    fn new(p: usize) -> Self {
        Factor {
            p,
            len: 0,
            q: Vec::with_capacity(p * p),
            r: Vec::with_capacity(p * (p + 1) / 2),
        }
    }

    /// Column `k` of `Q`.
    fn q_column(&self, k: usize) -> &[f64] {
        &self.q[k * self.p..(k + 1) * self.p]
    }

    /// `R[i][j]`, `i <= j`.
    fn r_at(&self, i: usize, j: usize) -> f64 {
        self.r[j * (j + 1) / 2 + i]
    }

    /// `(w, z)` with `w = Q'n` and `z = n - Q w` (twice, for orthogonality), into the buffers.
    fn project(&self, n: &[f64], w: &mut Vec<f64>, z: &mut Vec<f64>) {
        z.clear();
        z.extend_from_slice(n);
        w.clear();
        w.resize(self.len, 0.0);
        for _ in 0..2 {
            for (k, wk) in w.iter_mut().enumerate() {
                let qk = self.q_column(k);
                let c = dot(qk, z);
                *wk += c;
                for (zi, qi) in z.iter_mut().zip(qk) {
                    *zi -= c * qi;
                }
            }
        }
    }

    /// Appends `n` given its projection `(w, z)`; `z` must be non-zero.
    fn push(&mut self, w: &[f64], z: &[f64]) {
        let norm = dot(z, z).sqrt();
        self.r.extend_from_slice(w);
        self.r.push(norm);
        self.q.extend(z.iter().map(|v| v / norm));
        self.len += 1;
    }

    /// `x = R^{-1} w` (back substitution).
    fn solve_r(&self, w: &[f64], x: &mut Vec<f64>) {
        let q = self.len;
        x.clear();
        x.extend_from_slice(w);
        for i in (0..q).rev() {
            let tail: f64 = (i + 1..q).map(|j| self.r_at(i, j) * x[j]).sum();
            x[i] = (x[i] - tail) / self.r_at(i, i);
        }
    }

    /// `R^{-T} c` (forward substitution).
    fn solve_rt(&self, c: &[f64]) -> Vec<f64> {
        let q = self.len;
        let mut y = c.to_vec();
        for i in 0..q {
            let head: f64 = (0..i).map(|l| self.r_at(l, i) * y[l]).sum();
            y[i] = (y[i] - head) / self.r_at(i, i);
        }
        y
    }

    /// Rebuilds the factor of the normals of the given constraints (used after a drop); returns
    /// the positions in `constraints` of those that were linearly dependent and left out.
    fn rebuild(
        &mut self,
        problem: &ReducedProblem,
        constraints: &[usize],
        scratch: &mut Scratch,
    ) -> Vec<usize> {
        self.len = 0;
        self.q.clear();
        self.r.clear();
        let mut dependent = Vec::new();
        for (index, &j) in constraints.iter().enumerate() {
            normal(problem, j, &mut scratch.normal);
            let n = &scratch.normal;
            self.project(n, &mut scratch.w, &mut scratch.z);
            let z = &scratch.z;
            if dot(z, z).sqrt() > DEPENDENCE_TOLERANCE * dot(n, n).sqrt() && self.len < self.p {
                self.push(&scratch.w, z);
            } else {
                dependent.push(index);
            }
        }
        dependent
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `n_j = -a_j` into `out`.
fn normal(problem: &ReducedProblem, j: usize, out: &mut Vec<f64>) {
    out.clear();
    if let Some(row) = problem.a_row(j) {
        out.extend(row.iter().map(|v| -v));
    }
}

/// `a_j'x + b_j`; `j` must be a constraint index. The common `p = 3` (three contacts) is
/// spelled out: the same sum in the same order as [`dot`].
fn violation(a: &[f64], b: &[f64], p: usize, j: usize, x: &[f64]) -> f64 {
    let row = &a[j * p..(j + 1) * p];
    match (row, x) {
        ([a0, a1, a2], [x0, x1, x2]) => a0 * x0 + a1 * x1 + a2 * x2 + b[j],
        _ => dot(row, x) + b[j],
    }
}

/// Solves the problem, warm-started from `warm_active` (constraint indices of a previous
/// solution of a problem of the same size; others are ignored). `tolerance` is relative to
/// `|b|`.
pub(crate) fn solve(problem: &ReducedProblem, warm_active: &[usize], tolerance: f64) -> Outcome {
    let p = problem.null_dim();
    let m = problem.constraint_count();
    let b = problem.b();
    let scale = dot(b, b).sqrt();
    let feasibility_tolerance = tolerance * scale;
    let iteration_limit = 50 * (m + p) + 100;
    let mut iterations = 0;

    let mut factor = Factor::new(p);
    let mut scratch = Scratch::default();
    let mut active: Vec<usize> = Vec::new();
    let mut u: Vec<f64> = Vec::new();
    let mut x = vec![0.0; p];

    // Warm start: the minimiser over the previous active set, as equalities, with u >= 0.
    let mut candidates: Vec<usize> = Vec::new();
    for &j in warm_active {
        if j < m && !candidates.contains(&j) {
            candidates.push(j);
        }
    }
    let warm_started = !candidates.is_empty();
    while !candidates.is_empty() {
        let dependent = factor.rebuild(problem, &candidates, &mut scratch);
        for &d in dependent.iter().rev() {
            candidates.remove(d);
        }
        // n_j'x = c_j with c_j = b_j:  x = Q R^{-T} c,  u = R^{-1} R^{-T} c.
        let c: Vec<f64> = candidates.iter().map(|&j| b[j]).collect();
        let y = factor.solve_rt(&c);
        let mut multipliers = Vec::new();
        factor.solve_r(&y, &mut multipliers);
        let most_negative = multipliers
            .iter()
            .enumerate()
            .filter(|(_, v)| **v < 0.0)
            .min_by(|a, b| a.1.total_cmp(b.1))
            .map(|(k, _)| k);
        match most_negative {
            Some(k) => {
                candidates.remove(k);
                iterations += 1;
            }
            None => {
                x = vec![0.0; p];
                for (k, yk) in y.iter().enumerate().take(factor.len) {
                    for (xi, qi) in x.iter_mut().zip(factor.q_column(k)) {
                        *xi += yk * qi;
                    }
                }
                active = candidates;
                u = multipliers;
                break;
            }
        }
    }
    if active.is_empty() {
        factor.rebuild(problem, &[], &mut scratch);
    }

    let a = problem.a();
    // Buffers of the steps: the added normal, its projection and the dual step direction.
    let mut n_p = Vec::with_capacity(p);
    let mut w = Vec::with_capacity(p);
    let mut z = Vec::with_capacity(p);
    let mut r = Vec::with_capacity(p);
    let mut is_active = vec![false; m];

    let status = 'outer: loop {
        // Step 1: the most violated constraint.
        let mut worst: Option<(usize, f64)> = None;
        is_active.fill(false);
        for &j in &active {
            is_active[j] = true;
        }
        for (j, &skip) in is_active.iter().enumerate() {
            if skip {
                continue;
            }
            let v = violation(a, b, p, j, &x);
            if v > feasibility_tolerance && worst.is_none_or(|(_, best)| v > best) {
                worst = Some((j, v));
            }
        }
        let Some((added, _)) = worst else {
            break Status::Optimal;
        };
        normal(problem, added, &mut n_p);
        let n_norm = dot(&n_p, &n_p).sqrt();
        let mut u_p = 0.0;
        // Step 2: steps until `added` is active.
        loop {
            iterations += 1;
            if iterations > iteration_limit {
                break 'outer Status::IterationLimit;
            }
            factor.project(&n_p, &mut w, &mut z);
            factor.solve_r(&w, &mut r);
            let z_norm2 = dot(&z, &z);
            // Partial (dual) step length: a multiplier reaching zero.
            let mut partial: Option<(usize, f64)> = None;
            for (k, (&rk, &uk)) in r.iter().zip(&u).enumerate() {
                if rk > RATIO_TOLERANCE {
                    let t = uk / rk;
                    if partial.is_none_or(|(_, best)| t < best) {
                        partial = Some((k, t));
                    }
                }
            }
            let full = if z_norm2.sqrt() > DEPENDENCE_TOLERANCE * n_norm {
                Some(violation(a, b, p, added, &x).max(0.0) / z_norm2)
            } else {
                None
            };
            match (partial, full) {
                (None, None) => break 'outer Status::Infeasible,
                (Some((k, t)), None) => {
                    for (uk, rk) in u.iter_mut().zip(&r) {
                        *uk -= t * rk;
                    }
                    u_p += t;
                    drop_constraint(problem, &mut factor, &mut scratch, &mut active, &mut u, k);
                }
                (partial, Some(t_full)) => {
                    let (t, drop) = match partial {
                        Some((k, t)) if t < t_full => (t, Some(k)),
                        _ => (t_full, None),
                    };
                    for (xi, zi) in x.iter_mut().zip(&z) {
                        *xi += t * zi;
                    }
                    for (uk, rk) in u.iter_mut().zip(&r) {
                        *uk -= t * rk;
                    }
                    u_p += t;
                    match drop {
                        Some(k) => drop_constraint(
                            problem,
                            &mut factor,
                            &mut scratch,
                            &mut active,
                            &mut u,
                            k,
                        ),
                        None => {
                            factor.push(&w, &z);
                            active.push(added);
                            u.push(u_p);
                            continue 'outer;
                        }
                    }
                }
            }
        }
    };

    let mut lambda = vec![0.0; m];
    for (&j, &uj) in active.iter().zip(&u) {
        lambda[j] = 2.0 * uj.max(0.0);
    }
    Outcome {
        h: x,
        lambda,
        active,
        status,
        iterations,
        warm_started,
    }
}

/// Whether an outcome is optimal and satisfies the KKT conditions of eqs. 2.40-2.42 (with the
/// method's scaling `u = λ/2`): primal feasibility of every constraint, `λ >= 0`, stationarity
/// `h + ½ A'λ = 0` and complementarity on the constraints with `λ > 0` (each within
/// [`CHECK_TOLERANCE`] `(|b| + |h|)`). Independent of how the outcome was reached; `O(nm p)`
/// without allocation.
pub(crate) fn kkt_holds(problem: &ReducedProblem, outcome: &Outcome) -> bool {
    let p = problem.null_dim();
    let a = problem.a();
    let b = problem.b();
    let h = &outcome.h;
    let lambda = &outcome.lambda;
    if outcome.status != Status::Optimal || h.len() != p || lambda.len() != b.len() {
        return false;
    }
    let allowed = CHECK_TOLERANCE * (dot(b, b).sqrt() + dot(h, h).sqrt());
    // Stationarity accumulated in a fixed-size buffer for the common small `p`.
    let mut small = [0.0; 16];
    let mut large = Vec::new();
    let stationarity: &mut [f64] = if p <= small.len() {
        &mut small[..p]
    } else {
        large.resize(p, 0.0);
        &mut large
    };
    stationarity.copy_from_slice(h);
    for (j, &lj) in lambda.iter().enumerate() {
        if !(lj >= 0.0 && lj.is_finite()) {
            return false;
        }
        let g = violation(a, b, p, j, h);
        if g.is_nan() || g > allowed {
            return false;
        }
        if lj > 0.0 {
            if g.abs() * lj > allowed * lj.max(1.0) {
                return false;
            }
            let half = 0.5 * lj;
            for (s, ak) in stationarity.iter_mut().zip(&a[j * p..(j + 1) * p]) {
                *s += half * ak;
            }
        }
    }
    dot(stationarity, stationarity).sqrt() <= allowed
}

fn drop_constraint(
    problem: &ReducedProblem,
    factor: &mut Factor,
    scratch: &mut Scratch,
    active: &mut Vec<usize>,
    u: &mut Vec<f64>,
    k: usize,
) {
    if k < active.len() {
        active.remove(k);
        u.remove(k);
    }
    // The remaining normals stay independent in exact arithmetic; should rounding make one
    // dependent, it leaves the active set with the factor, keeping the two consistent.
    let dependent = factor.rebuild(problem, active, scratch);
    for &d in dependent.iter().rev() {
        active.remove(d);
        u.remove(d);
    }
}
