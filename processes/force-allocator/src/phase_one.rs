//! Phase 1: is `{h : A h + b <= 0}` empty?
//!
//! Solves the linear program `t* = min_{h, t} t  s.t.  A h + b <= t 1,  t >= -s` (with
//! `s = |b|_inf`, the bound keeps it finite for strictly feasible grasps) through its dual,
//!
//! `max  b'y - s y0   s.t.  A'y = 0,  1'y + y0 = 1,  y >= 0,  y0 >= 0`,
//!
//! by a dense-tableau primal simplex with Bland's rule (no cycling). The dual starts feasible
//! at `y = 0, y0 = 1`; the rows `A'y = 0` start with zero-valued artificial variables that may
//! only leave the basis. The problem is feasible iff `t* <= 0`; when `t* > 0` the optimal `y`
//! is a Farkas certificate (`y >= 0`, `A'y = 0`, `b'y > 0`).

use crate::problem::ReducedProblem;
use crate::AllocError;

const PIVOT_TOLERANCE: f64 = 1e-11;
const MAX_PIVOTS: usize = 100_000;

/// `t*` of the module docs.
pub(crate) fn min_max_violation(problem: &ReducedProblem) -> Result<f64, AllocError> {
    let b = problem.b();
    let a = problem.a();
    let p = problem.null_dim();
    let m = b.len();
    let s = b.iter().fold(0.0_f64, |acc, v| acc.max(v.abs()));
    if s == 0.0 {
        return Ok(0.0);
    }
    let vars = m + 1; // y_0..y_{m-1}, then y0 at index m
    let rows = p + 1;
    let mut tableau = vec![0.0; rows * vars];
    let mut rhs = vec![0.0; rows];
    for i in 0..m {
        for k in 0..p {
            tableau[k * vars + i] = a[i * p + k];
        }
        tableau[p * vars + i] = 1.0;
    }
    tableau[p * vars + m] = 1.0;
    rhs[p] = 1.0;
    let cost = |j: usize| if j < m { b[j] } else { -s };
    // None: a zero-valued artificial variable.
    let mut basis: Vec<Option<usize>> = vec![None; rows];
    basis[p] = Some(m);
    let reduced_tolerance = 1e-13 * s;

    for _ in 0..MAX_PIVOTS {
        // Bland: the entering variable is the lowest index with a positive reduced cost.
        let mut entering = None;
        for j in 0..vars {
            if basis.contains(&Some(j)) {
                continue;
            }
            let reduced = cost(j)
                - (0..rows)
                    .map(|r| basis[r].map_or(0.0, cost) * tableau[r * vars + j])
                    .sum::<f64>();
            if reduced > reduced_tolerance {
                entering = Some(j);
                break;
            }
        }
        let Some(j) = entering else {
            return Ok((0..rows).map(|r| basis[r].map_or(0.0, cost) * rhs[r]).sum());
        };
        // Ratio test; artificial rows block at ratio 0 for an entry of either sign.
        let mut leaving: Option<(usize, f64, i64)> = None;
        for r in 0..rows {
            let entry = tableau[r * vars + j];
            let (ratio, index) = match basis[r] {
                None if entry.abs() > PIVOT_TOLERANCE => (0.0, -1),
                Some(var) if entry > PIVOT_TOLERANCE => (rhs[r] / entry, var as i64),
                _ => continue,
            };
            let better = match leaving {
                None => true,
                Some((_, best, best_index)) => {
                    ratio < best || (ratio == best && index < best_index)
                }
            };
            if better {
                leaving = Some((r, ratio, index));
            }
        }
        let Some((r, _, _)) = leaving else {
            return Err(AllocError::Numerical(
                "phase-1 simplex: unbounded ray in a bounded program".into(),
            ));
        };
        let pivot = tableau[r * vars + j];
        for c in 0..vars {
            tableau[r * vars + c] /= pivot;
        }
        rhs[r] /= pivot;
        for other in 0..rows {
            if other == r {
                continue;
            }
            let factor = tableau[other * vars + j];
            if factor != 0.0 {
                for c in 0..vars {
                    tableau[other * vars + c] -= factor * tableau[r * vars + c];
                }
                rhs[other] -= factor * rhs[r];
            }
        }
        basis[r] = Some(j);
    }
    Err(AllocError::Numerical(
        "phase-1 simplex exceeded its pivot limit".into(),
    ))
}
