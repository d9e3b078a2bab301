//! force-allocator: minimum-norm grasp contact forces that balance an external wrench inside
//! linearised friction cones (thesis ch. 2, "Optimal Grasp Force Distribution").
//!
//! Pipeline of one solve, with the thesis's equations:
//!
//! 1. [`GraspMap`] `G ∈ R^{6×3n}` from [`Contact`]s in the object frame (eq. 2.4); the contacts
//!    must produce `G f = -w_ext` (eq. 2.5).
//! 2. A Householder QR of `G'` (the SVD of `G`, faer, when `G` is rank-deficient or nearly so):
//!    the particular solution `f^p = -G⁺ w_ext` (eq. 2.7) and an orthonormal basis `N` of the
//!    null space (eq. 2.8), so `f = f^p + N h` (eq. 2.6). A rank-deficient
//!    `G` (two contacts, collinear contacts) is handled with `N` of dimension `3n - rank`; when
//!    the wrench is outside its range the answer is [`Status::RankDeficient`].
//! 3. The pyramids of `m` faces (eqs. 2.27-2.32, [`friction_cone_rows`]) give
//!    `min |h|²  s.t.  A h + b <= 0` with `A = A^c N`, `b = A^c f^p` (eqs. 2.34-2.37,
//!    [`ReducedProblem`]). Minimising `|h|²` minimises `|f|` because `f^p ⟂ N` (prop. 2.3.1).
//! 4. Solve with a [`Method`]:
//!    - [`Method::ActiveSet`] (the default): a dual active-set method (Goldfarb-Idnani) that
//!      terminates with the KKT conditions (eqs. 2.40-2.42) satisfied or with an exact
//!      infeasibility certificate; warm-started from the previous active set, a warm answer
//!      accepted only after an independent KKT check (else solved again cold).
//!    - [`Method::DualGradient`]: Algorithm 1 exactly as the thesis gives it (projected
//!      gradient on the dual of eqs. 2.44-2.46, exact line search eq. 2.51, warm start from the
//!      previous multipliers), with infeasibility decided by a phase-1 linear program.
//!
//! Thesis typos corrected (each noted where it matters): eq. 2.30's rows (derived from eq.
//! 2.28 instead), eq. 2.46's size of `A_d` (`nm × nm`), eq. 2.51's numerator (`2 d'A_d λ`, not
//! `2 d'A_d d`), eq. 2.53 (`h* = -½ A'λ*`, not `A_d'`).
//!
//! [`Allocator`] keeps the warm-start state between calls, for the process that re-solves at
//! the control rate. Everything is deterministic and free of clocks and IO; the process's adapter
//! to IPC (which times the solves) is the separate crate `force-allocator-node`.

mod active_set;
mod dual_gradient;
mod grasp;
mod phase_one;
mod problem;

#[cfg(test)]
mod tests;

pub use grasp::{Contact, GraspMap, MAX_CONTACTS};
pub use problem::{friction_cone_rows, Kkt, PreparedGrasp, ReducedProblem, MAX_FACES, MIN_FACES};

/// Why an allocation could not be set up (invalid input or a numerical failure). A wrench that
/// cannot be balanced is not an error: it is a [`Status`] of the [`Solution`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AllocError {
    /// The number of contacts is outside `1..=MAX_CONTACTS`.
    #[error("expected 1 to {MAX_CONTACTS} contacts, got {0}")]
    ContactCount(usize),
    /// A contact has non-finite numbers or a frame that is not orthonormal.
    #[error("contact {index}: {reason}")]
    InvalidContact { index: usize, reason: String },
    /// The grasp map given as rows is malformed.
    #[error("grasp map: {0}")]
    InvalidGraspMap(String),
    /// The friction coefficient is not a finite positive number.
    #[error("friction coefficient must be finite and > 0, got {0}")]
    InvalidFriction(f64),
    /// The number of pyramid faces is outside `MIN_FACES..=MAX_FACES`.
    #[error("number of friction-cone faces must be in {MIN_FACES}..={MAX_FACES}, got {0}")]
    InvalidFaces(usize),
    /// The external wrench has a non-finite component.
    #[error("external wrench has a non-finite component")]
    InvalidWrench,
    /// The least normal force is not a finite number >= 0.
    #[error("least normal force must be finite and >= 0 N, got {0}")]
    InvalidMinNormalForce(f64),
    /// Invalid solver options.
    #[error("invalid options: {0}")]
    InvalidOptions(String),
    /// A numerical routine failed (SVD not converging, simplex pivot limit).
    #[error("numerical failure: {0}")]
    Numerical(String),
}

/// The solution method (`method = "active_set"` or `"dual_gradient"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Dual active-set method (Goldfarb-Idnani): exact, the default.
    #[default]
    ActiveSet,
    /// The thesis's Algorithm 1: projected gradient on the dual with exact line search.
    DualGradient,
}

/// The outcome of a solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Forces found; KKT conditions satisfied to the tolerance.
    Optimal,
    /// No forces inside the (linearised) friction cones balance the wrench.
    Infeasible,
    /// The grasp map is rank-deficient and the wrench is outside its range: no contact forces
    /// at all (cones aside) balance it. [`Solution::grasp_map_rank`] tells the rank.
    RankDeficient,
    /// The iteration cap was reached before convergence (Algorithm 1 only, in practice).
    IterationLimit,
}

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Relative tolerance: Algorithm 1 stops when `|d| < tolerance |b|`; the active-set method
    /// accepts constraint values up to `tolerance |b|`.
    pub tolerance: f64,
    /// Iteration cap of Algorithm 1.
    pub max_iterations: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            tolerance: 1e-12,
            max_iterations: 1_000_000,
        }
    }
}

/// Contact forces that balance the wrench, or why there are none.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Outcome; the forces are meaningful only when it is [`Status::Optimal`].
    pub status: Status,
    /// Per contact `[normal, t1, t2]` in its contact frame, N; empty unless optimal.
    pub forces_n: Vec<[f64; 3]>,
    /// `|f|`, N; zero unless optimal.
    pub norm_n: f64,
    /// Iterations of the method (Algorithm 1: gradient steps; active set: add/drop steps, a
    /// warm attempt that was not accepted included).
    pub iterations: usize,
    /// Numerical rank of `G`.
    pub grasp_map_rank: usize,
    /// Lagrange multipliers `λ` of eqs. 2.40-2.42 (thesis scaling), one per face, contact
    /// major, then one per contact's least normal force when one is required; empty unless
    /// optimal.
    pub multipliers: Vec<f64>,
}

/// Warm-start state of the previous optimal solve.
#[derive(Clone, Default)]
struct Warm {
    constraints: usize,
    lambda: Vec<f64>,
    active: Vec<usize>,
}

/// A force allocator that keeps the warm-start state between solves (the multipliers for
/// Algorithm 1, the active set for the active-set method): the caller keeps one per control
/// loop and calls [`Allocator::reset`] when the grasp changes. The state is used only when the
/// next problem has the same number of constraints `nm`.
///
/// A warm start does not change the answer (beyond rounding, within the check's tolerance
/// of `1e-9 (|b| + |h|)`): with the active-set method a
/// warm-started outcome is accepted only when it is optimal and passes an independent KKT
/// check ([`Allocator::warm_fallbacks`] counts the others); otherwise the problem is solved
/// again cold and the cold answer is returned. A stale state (from an unrelated problem of
/// the same size) costs steps, not correctness.
#[derive(Debug, Clone, Default)]
pub struct Allocator {
    method: Method,
    options: Options,
    warm: Option<Warm>,
    warm_fallbacks: u64,
}

impl std::fmt::Debug for Warm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Warm")
            .field("constraints", &self.constraints)
            .field("active", &self.active)
            .finish_non_exhaustive()
    }
}

impl Allocator {
    /// An allocator with default [`Options`].
    pub fn new(method: Method) -> Self {
        Allocator {
            method,
            options: Options::default(),
            warm: None,
            warm_fallbacks: 0,
        }
    }

    /// An allocator with explicit options (`tolerance` in `(0, 1e-3]`, `max_iterations >= 1`).
    pub fn with_options(method: Method, options: Options) -> Result<Self, AllocError> {
        if !(options.tolerance > 0.0 && options.tolerance <= 1e-3) {
            return Err(AllocError::InvalidOptions(format!(
                "tolerance must be in (0, 1e-3], got {}",
                options.tolerance
            )));
        }
        if options.max_iterations == 0 {
            return Err(AllocError::InvalidOptions(
                "max_iterations must be >= 1".into(),
            ));
        }
        Ok(Allocator {
            method,
            options,
            warm: None,
            warm_fallbacks: 0,
        })
    }

    /// The method in use.
    pub fn method(&self) -> Method {
        self.method
    }

    /// Forgets the warm-start state (the next solve starts cold).
    pub fn reset(&mut self) {
        self.warm = None;
    }

    /// The active set of the last optimal solve (constraint indices, contact major: contact
    /// `i`'s face `k` is `i m + k`), the first guess of the next solve; `None` after
    /// [`Allocator::reset`] or before any optimal solve.
    pub fn warm_active_set(&self) -> Option<&[usize]> {
        self.warm.as_ref().map(|w| w.active.as_slice())
    }

    /// How many warm-started active-set solves were not accepted (not optimal, or failing the
    /// KKT check) and were solved again cold, since the allocator was made (not cleared by
    /// [`Allocator::reset`]). Infeasible problems count here: their warm verdict is confirmed
    /// cold.
    pub fn warm_fallbacks(&self) -> u64 {
        self.warm_fallbacks
    }

    /// Solves for contacts in the object frame, friction coefficient `mu`, `faces` pyramid faces
    /// and the external wrench `wrench_ext = [force_n; torque_n_m]` in the object frame (about
    /// its origin; the forces satisfy `G f = -wrench_ext`).
    pub fn solve(
        &mut self,
        contacts: &[Contact],
        mu: f64,
        faces: usize,
        wrench_ext: [f64; 6],
    ) -> Result<Solution, AllocError> {
        let grasp_map = GraspMap::from_contacts(contacts)?;
        self.solve_grasp_map(&grasp_map, mu, faces, wrench_ext)
    }

    /// As [`Allocator::solve`], from a grasp map.
    pub fn solve_grasp_map(
        &mut self,
        grasp_map: &GraspMap,
        mu: f64,
        faces: usize,
        wrench_ext: [f64; 6],
    ) -> Result<Solution, AllocError> {
        let problem = ReducedProblem::new(grasp_map, mu, faces, wrench_ext)?;
        self.solve_reduced(&problem)
    }

    /// The warm path of a control loop: as [`Allocator::solve`] for the grasp `prepared`
    /// holds and `wrench_ext`, with the decomposition of `G` and `A` kept from the
    /// preparation (only `f^p` and `b` are computed) and, as every solve of an allocator, the
    /// previous active set (or multipliers) as the first guess. The same answer, bit for bit,
    /// as [`Allocator::solve`] on the same allocator.
    pub fn solve_prepared(
        &mut self,
        prepared: &mut PreparedGrasp,
        wrench_ext: [f64; 6],
    ) -> Result<Solution, AllocError> {
        let problem = prepared.problem(wrench_ext)?;
        self.solve_reduced(problem)
    }

    /// As [`Allocator::solve`], from an already built reduced problem.
    pub fn solve_reduced(&mut self, problem: &ReducedProblem) -> Result<Solution, AllocError> {
        let rank = problem.rank();
        let unsolved = |status, iterations| Solution {
            status,
            forces_n: Vec::new(),
            norm_n: 0.0,
            iterations,
            grasp_map_rank: rank,
            multipliers: Vec::new(),
        };
        if !problem.wrench_in_range() {
            return Ok(unsolved(Status::RankDeficient, 0));
        }
        let constraints = problem.constraint_count();
        let warm = self.warm.as_ref().filter(|w| w.constraints == constraints);
        let (h, lambda, active, status, iterations) = match self.method {
            Method::ActiveSet => {
                let warm_active = warm.map_or(&[][..], |w| w.active.as_slice());
                let mut out = active_set::solve(problem, warm_active, self.options.tolerance);
                if out.warm_started && !active_set::kkt_holds(problem, &out) {
                    // Never a warm answer that is not verified: the cold solve decides.
                    self.warm_fallbacks += 1;
                    let warm_iterations = out.iterations;
                    out = active_set::solve(problem, &[], self.options.tolerance);
                    out.iterations += warm_iterations;
                }
                (out.h, out.lambda, out.active, out.status, out.iterations)
            }
            Method::DualGradient => {
                let warm_lambda = warm.map(|w| w.lambda.as_slice());
                let out = dual_gradient::solve(
                    problem,
                    warm_lambda,
                    self.options.tolerance,
                    self.options.max_iterations,
                )?;
                let active = (0..constraints).filter(|&j| out.lambda[j] > 0.0).collect();
                (out.h, out.lambda, active, out.status, out.iterations)
            }
        };
        if status != Status::Optimal {
            return Ok(unsolved(status, iterations));
        }
        let f = problem.forces_from_internal(&h);
        let norm_n = f.iter().map(|v| v * v).sum::<f64>().sqrt();
        let forces_n = f.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        self.warm = Some(Warm {
            constraints,
            lambda: lambda.clone(),
            active,
        });
        Ok(Solution {
            status,
            forces_n,
            norm_n,
            iterations,
            grasp_map_rank: rank,
            multipliers: lambda,
        })
    }
}
