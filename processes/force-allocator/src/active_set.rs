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
//! the minimiser over the remaining set, which is a valid starting pair of the method.

use crate::problem::ReducedProblem;
use crate::Status;

/// `|z| <= DEPENDENCE_TOLERANCE |n|`: the constraint normal is in the span of the active ones.
const DEPENDENCE_TOLERANCE: f64 = 1e-10;
/// Dual step components below this are treated as zero.
const RATIO_TOLERANCE: f64 = 1e-12;

pub(crate) struct Outcome {
    pub h: Vec<f64>,
    /// Thesis multipliers (eq. 2.40), length `nm`.
    pub lambda: Vec<f64>,
    pub active: Vec<usize>,
    pub status: Status,
    pub iterations: usize,
}

/// Thin QR of the active normals `n_j = -a_j` (columns of `q`, `r` upper triangular, stored by
/// columns).
struct Factor {
    p: usize,
    q: Vec<Vec<f64>>,
    r: Vec<Vec<f64>>,
}

impl Factor {
    fn new(p: usize) -> Self {
        Factor {
            p,
            q: Vec::new(),
            r: Vec::new(),
        }
    }

    /// `(w, z)` with `w = Q'n` and `z = n - Q w` (twice, for orthogonality).
    fn project(&self, n: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let mut z = n.to_vec();
        let mut w = vec![0.0; self.q.len()];
        for _ in 0..2 {
            for (wk, qk) in w.iter_mut().zip(&self.q) {
                let c = dot(qk, &z);
                *wk += c;
                for (zi, qi) in z.iter_mut().zip(qk) {
                    *zi -= c * qi;
                }
            }
        }
        (w, z)
    }

    /// Appends `n` given its projection `(w, z)`; `z` must be non-zero.
    fn push(&mut self, w: Vec<f64>, z: &[f64]) {
        let norm = dot(z, z).sqrt();
        let mut column = w;
        column.push(norm);
        self.q.push(z.iter().map(|v| v / norm).collect());
        self.r.push(column);
    }

    /// `R^{-1} w` (back substitution).
    fn solve_r(&self, w: &[f64]) -> Vec<f64> {
        let q = self.r.len();
        let mut x = w.to_vec();
        for i in (0..q).rev() {
            let tail: f64 = (i + 1..q).map(|j| self.r[j][i] * x[j]).sum();
            x[i] = (x[i] - tail) / self.r[i][i];
        }
        x
    }

    /// `R^{-T} c` (forward substitution).
    fn solve_rt(&self, c: &[f64]) -> Vec<f64> {
        let q = self.r.len();
        let mut y = c.to_vec();
        for i in 0..q {
            let head: f64 = self.r[i].iter().zip(&y).take(i).map(|(r, v)| r * v).sum();
            y[i] = (y[i] - head) / self.r[i][i];
        }
        y
    }

    /// Rebuilds the factor of the given normals (used after a drop); returns the indices of
    /// `normals` that were linearly dependent and left out.
    fn rebuild<'a>(&mut self, normals: impl Iterator<Item = &'a [f64]>) -> Vec<usize> {
        self.q.clear();
        self.r.clear();
        let mut dependent = Vec::new();
        for (index, n) in normals.enumerate() {
            let (w, z) = self.project(n);
            if dot(&z, &z).sqrt() > DEPENDENCE_TOLERANCE * dot(n, n).sqrt() && self.q.len() < self.p
            {
                self.push(w, &z);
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

fn normal(problem: &ReducedProblem, j: usize) -> Vec<f64> {
    problem
        .a_row(j)
        .map(|row| row.iter().map(|v| -v).collect())
        .unwrap_or_default()
}

fn violation(problem: &ReducedProblem, j: usize, x: &[f64]) -> f64 {
    problem.a_row(j).map_or(0.0, |row| dot(row, x)) + problem.b().get(j).copied().unwrap_or(0.0)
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
    while !candidates.is_empty() {
        let normals: Vec<Vec<f64>> = candidates.iter().map(|&j| normal(problem, j)).collect();
        let dependent = factor.rebuild(normals.iter().map(Vec::as_slice));
        for &d in dependent.iter().rev() {
            candidates.remove(d);
        }
        // n_j'x = c_j with c_j = b_j:  x = Q R^{-T} c,  u = R^{-1} R^{-T} c.
        let c: Vec<f64> = candidates.iter().map(|&j| b[j]).collect();
        let y = factor.solve_rt(&c);
        let multipliers = factor.solve_r(&y);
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
                for (yk, qk) in y.iter().zip(&factor.q) {
                    for (xi, qi) in x.iter_mut().zip(qk) {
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
        factor.rebuild(std::iter::empty());
    }

    let status = 'outer: loop {
        // Step 1: the most violated constraint.
        let mut worst: Option<(usize, f64)> = None;
        for j in 0..m {
            if active.contains(&j) {
                continue;
            }
            let v = violation(problem, j, &x);
            if v > feasibility_tolerance && worst.is_none_or(|(_, best)| v > best) {
                worst = Some((j, v));
            }
        }
        let Some((added, _)) = worst else {
            break Status::Optimal;
        };
        let n_p = normal(problem, added);
        let n_norm = dot(&n_p, &n_p).sqrt();
        let mut u_p = 0.0;
        // Step 2: steps until `added` is active.
        loop {
            iterations += 1;
            if iterations > iteration_limit {
                break 'outer Status::IterationLimit;
            }
            let (w, z) = factor.project(&n_p);
            let r = factor.solve_r(&w);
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
                Some(violation(problem, added, &x).max(0.0) / z_norm2)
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
                    drop_constraint(problem, &mut factor, &mut active, &mut u, k);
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
                        Some(k) => drop_constraint(problem, &mut factor, &mut active, &mut u, k),
                        None => {
                            factor.push(w, &z);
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
    }
}

fn drop_constraint(
    problem: &ReducedProblem,
    factor: &mut Factor,
    active: &mut Vec<usize>,
    u: &mut Vec<f64>,
    k: usize,
) {
    if k < active.len() {
        active.remove(k);
        u.remove(k);
    }
    let normals: Vec<Vec<f64>> = active.iter().map(|&j| normal(problem, j)).collect();
    // The remaining normals stay independent in exact arithmetic; should rounding make one
    // dependent, it leaves the active set with the factor, keeping the two consistent.
    let dependent = factor.rebuild(normals.iter().map(Vec::as_slice));
    for &d in dependent.iter().rev() {
        active.remove(d);
        u.remove(d);
    }
}
