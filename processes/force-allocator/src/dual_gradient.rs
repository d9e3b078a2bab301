//! Algorithm 1 of the thesis (sec. 2.3.5): projected-gradient ascent on the dual
//!
//! `max Z_d(λ) = λ'A_d λ + λ'b  s.t.  λ >= 0`,  `A_d = -¼ A A'` (eqs. 2.44-2.46),
//!
//! - direction (eq. 2.48): `d = ∇Z_d = 2 A_d λ + b`, with `d_i = max(0, d_i)` where `λ_i = 0`;
//! - step (eqs. 2.49-2.51): the exact maximiser along `d`,
//!   `δ = -(2 d'A_d λ + d'b) / (2 d'A_d d)`, cut to the largest step keeping `λ >= 0` (the
//!   component that blocks is set to exactly zero);
//! - update `λ ← λ + δ d` (eq. 2.52) and stop when `|d| < ε` (Step 5);
//! - `h* = -½ A'λ*` (eq. 2.40).
//!
//! Thesis typos corrected here: eq. 2.51 prints `2 d'A_d d` in the numerator where the
//! derivative of `Z_d(λ + δ d)` gives `2 d'A_d λ`; eq. 2.53 prints `A_d'` where eq. 2.40 gives
//! `A'`; eq. 2.46 gives `A_d` the size `N × Nm` where it is `nm × nm`. `A_d` is applied in its
//! factored form `A_d v = -¼ A (A'v)`, the same numbers at `O(nm p)` instead of `O((nm)²)`.
//!
//! Infeasibility is decided before iterating by the phase-1 linear program
//! ([`crate::phase_one`]): an infeasible primal means an unbounded dual, on which the ascent
//! would never stop. Should the iteration meet an exact ascent ray (`A'd = 0`, `d'b > 0`, no
//! component blocking), that is a Farkas certificate and is reported as infeasible too. An
//! iteration cap is reported as such, never as a solution.

use crate::problem::ReducedProblem;
use crate::Status;

/// Phase-1 margins `t* > FEASIBILITY_TOLERANCE |b|_inf` are infeasible.
pub(crate) const FEASIBILITY_TOLERANCE: f64 = 1e-9;

pub(crate) struct Outcome {
    pub h: Vec<f64>,
    pub lambda: Vec<f64>,
    pub status: Status,
    pub iterations: usize,
}

/// Runs Algorithm 1 from `warm` (previous multipliers of a problem with as many constraints;
/// otherwise from `λ = 0`, Step 1). `tolerance` is relative: `ε = tolerance |b|`.
pub(crate) fn solve(
    problem: &ReducedProblem,
    warm: Option<&[f64]>,
    tolerance: f64,
    max_iterations: usize,
) -> Result<Outcome, crate::AllocError> {
    let p = problem.null_dim();
    let m = problem.constraint_count();
    let a = problem.a();
    let b = problem.b();
    let b_norm = norm(b);
    let mut lambda = match warm {
        Some(w) if w.len() == m && w.iter().all(|v| v.is_finite() && *v >= 0.0) => w.to_vec(),
        _ => vec![0.0; m],
    };
    if b_norm == 0.0 {
        // w_ext = 0: h = 0 is feasible and minimal.
        return Ok(Outcome {
            h: vec![0.0; p],
            lambda: vec![0.0; m],
            status: Status::Optimal,
            iterations: 0,
        });
    }
    let b_inf = b.iter().fold(0.0_f64, |acc, v| acc.max(v.abs()));
    if crate::phase_one::min_max_violation(problem)? > FEASIBILITY_TOLERANCE * b_inf {
        return Ok(Outcome {
            h: vec![0.0; p],
            lambda,
            status: Status::Infeasible,
            iterations: 0,
        });
    }
    let epsilon = tolerance * b_norm;
    let mut at_lambda = vec![0.0; p]; // A'λ
    let mut at_d = vec![0.0; p]; // A'd
    let mut d = vec![0.0; m];
    let mut k = 0;
    let status = loop {
        if k >= max_iterations {
            break Status::IterationLimit;
        }
        k += 1;
        // Step 3: direction d = 2 A_d λ + b = -½ A (A'λ) + b, projected where λ_i = 0.
        transpose_times(a, p, &lambda, &mut at_lambda);
        for (i, di) in d.iter_mut().enumerate() {
            let row = &a[i * p..(i + 1) * p];
            let gradient = -0.5 * dot(row, &at_lambda) + b[i];
            *di = if lambda[i] == 0.0 {
                gradient.max(0.0)
            } else {
                gradient
            };
        }
        let d_norm = norm(&d);
        // Step size, eq. 2.51 (corrected): δ = -(2 d'A_d λ + d'b) / (2 d'A_d d).
        transpose_times(a, p, &d, &mut at_d);
        let d_ad_d = -0.25 * dot(&at_d, &at_d);
        let numerator = -0.5 * dot(&at_d, &at_lambda) + dot(&d, b);
        let exact = if d_ad_d < 0.0 {
            -numerator / (2.0 * d_ad_d)
        } else if numerator > 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
        // Step 2(b): the largest step with λ + δ d >= 0.
        let mut blocking: Option<(usize, f64)> = None;
        for (i, (&di, &li)) in d.iter().zip(&lambda).enumerate() {
            if di < 0.0 {
                let limit = li / -di;
                if blocking.is_none_or(|(_, best)| limit < best) {
                    blocking = Some((i, limit));
                }
            }
        }
        let (delta, block) = match blocking {
            Some((i, limit)) if limit < exact => (limit, Some(i)),
            _ => (exact, None),
        };
        if !delta.is_finite() {
            // An exact ascent ray: d >= 0, A'd = 0, d'b > 0 certifies infeasibility.
            break Status::Infeasible;
        }
        // Step 4.
        for (li, di) in lambda.iter_mut().zip(&d) {
            *li = (*li + delta * di).max(0.0);
        }
        if let Some(i) = block {
            lambda[i] = 0.0;
        }
        // Step 5.
        if d_norm < epsilon {
            break Status::Optimal;
        }
    };
    transpose_times(a, p, &lambda, &mut at_lambda);
    let h = at_lambda.iter().map(|v| -0.5 * v).collect();
    Ok(Outcome {
        h,
        lambda,
        status,
        iterations: k,
    })
}

/// `out = A' v` for row-major `A` with `p` columns.
fn transpose_times(a: &[f64], p: usize, v: &[f64], out: &mut [f64]) {
    out.iter_mut().for_each(|o| *o = 0.0);
    for (row, vi) in a.chunks_exact(p.max(1)).zip(v) {
        if *vi != 0.0 {
            for (o, aij) in out.iter_mut().zip(row) {
                *o += aij * vi;
            }
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(v: &[f64]) -> f64 {
    dot(v, v).sqrt()
}
