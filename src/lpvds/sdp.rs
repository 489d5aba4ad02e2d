//! Conic programs for the LPV-DS fits: a small builder over Clarabel's interior-point
//! solver with zero, non-negative, second-order and PSD-triangle cones.
//!
//! Constraints are written as affine expressions of the variables that must lie in a
//! cone; the builder turns them into Clarabel's `A x + s = b, s in K` form. The PSD
//! cone's vectorisation is the one easy to get silently wrong, so it lives in exactly
//! one place ([`svec_index`], [`ConicProgram::add_psd`]) and is pinned by a 4x4 test
//! with a known answer: Clarabel's `PSDTriangleConeT(n)` takes the **upper** triangle
//! **column by column** (`(0,0), (0,1), (1,1), (0,2), ...`) with off-diagonal entries
//! scaled by `sqrt(2)` (so the vector inner product equals the trace inner product).

use std::ops::Range;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
// Links the system OpenBLAS that clarabel's `sdp` feature calls (see Cargo.toml).
use openblas_src as _;

/// `constant + sum coeff * x[index]`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Affine {
    pub constant: f64,
    pub terms: Vec<(usize, f64)>,
}

impl Affine {
    /// A constant expression.
    pub fn constant(value: f64) -> Self {
        Affine {
            constant: value,
            terms: Vec::new(),
        }
    }

    /// `coeff * x[index]`.
    pub fn var(index: usize, coeff: f64) -> Self {
        Affine {
            constant: 0.0,
            terms: vec![(index, coeff)],
        }
    }

    /// Adds `coeff * x[index]`.
    pub fn add_term(&mut self, index: usize, coeff: f64) {
        if coeff != 0.0 {
            self.terms.push((index, coeff));
        }
    }

    /// Adds `scale * other`.
    pub fn add_scaled(&mut self, other: &Affine, scale: f64) {
        if scale == 0.0 {
            return;
        }
        self.constant += scale * other.constant;
        self.terms
            .extend(other.terms.iter().map(|&(i, c)| (i, scale * c)));
    }

    /// `scale * self`.
    pub fn scaled(&self, scale: f64) -> Affine {
        let mut out = Affine::default();
        out.add_scaled(self, scale);
        out
    }

    /// Value at `x`.
    pub fn eval(&self, x: &[f64]) -> f64 {
        self.constant + self.terms.iter().map(|&(i, c)| c * x[i]).sum::<f64>()
    }
}

/// Length of the vectorised upper triangle of an `n x n` symmetric matrix.
pub fn svec_len(n: usize) -> usize {
    n * (n + 1) / 2
}

/// Position of entry `(i, j)` (either order) in Clarabel's PSD-triangle vector: upper
/// triangle, column by column.
pub fn svec_index(i: usize, j: usize) -> usize {
    let (row, col) = if i <= j { (i, j) } else { (j, i) };
    col * (col + 1) / 2 + row
}

/// What [`ConicProgram::solve`] returns on success.
#[derive(Debug, Clone)]
pub struct ConicSolution {
    /// Optimal variables.
    pub x: Vec<f64>,
    /// Optimal objective value.
    pub objective: f64,
    /// Interior-point iterations.
    pub iterations: u32,
    /// `true` when Clarabel reported only reduced accuracy (`AlmostSolved`).
    pub reduced_accuracy: bool,
}

/// Why [`ConicProgram::solve`] failed: Clarabel's status or setup error, as text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConicFailure(pub String);

/// A linear objective over affine cone constraints: minimise `c^T x` subject to every
/// added expression lying in its cone.
#[derive(Debug, Clone, Default)]
pub struct ConicProgram {
    objective: Vec<f64>,
    rows: Vec<Affine>,
    cones: Vec<SupportedConeT<f64>>,
}

impl ConicProgram {
    /// An empty program.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of variables.
    pub fn n_variables(&self) -> usize {
        self.objective.len()
    }

    /// Adds one variable; returns its index.
    pub fn add_variable(&mut self) -> usize {
        self.objective.push(0.0);
        self.objective.len() - 1
    }

    /// Adds `n` variables; returns their index range.
    pub fn add_variables(&mut self, n: usize) -> Range<usize> {
        let start = self.objective.len();
        self.objective.resize(start + n, 0.0);
        start..start + n
    }

    /// Adds `coeff * x[index]` to the objective (minimised).
    pub fn minimise(&mut self, index: usize, coeff: f64) {
        self.objective[index] += coeff;
    }

    /// Every expression `== 0`.
    pub fn add_equalities(&mut self, exprs: Vec<Affine>) {
        self.push_block(exprs, SupportedConeT::ZeroConeT);
    }

    /// Every expression `>= 0`.
    pub fn add_nonnegatives(&mut self, exprs: Vec<Affine>) {
        self.push_block(exprs, SupportedConeT::NonnegativeConeT);
    }

    /// `head >= ||tail||_2`.
    pub fn add_second_order_cone(&mut self, head: Affine, tail: Vec<Affine>) {
        let mut exprs = Vec::with_capacity(tail.len() + 1);
        exprs.push(head);
        exprs.extend(tail);
        self.push_block(exprs, SupportedConeT::SecondOrderConeT);
    }

    /// The `n x n` matrix of expressions `matrix` (row-major) is positive semidefinite.
    /// The matrix is symmetrised as `(M + M^T) / 2` first, so callers may pass
    /// `A^T P + P A`-style expressions whose two triangles are equal only in value.
    pub fn add_psd(&mut self, n: usize, matrix: &[Affine]) {
        debug_assert_eq!(matrix.len(), n * n);
        let mut exprs = vec![Affine::default(); svec_len(n)];
        for col in 0..n {
            for row in 0..=col {
                let mut e = Affine::default();
                if row == col {
                    e.add_scaled(&matrix[row * n + col], 1.0);
                } else {
                    // sqrt(2) * (M_rc + M_cr) / 2
                    let s = std::f64::consts::FRAC_1_SQRT_2;
                    e.add_scaled(&matrix[row * n + col], s);
                    e.add_scaled(&matrix[col * n + row], s);
                }
                exprs[svec_index(row, col)] = e;
            }
        }
        self.rows.extend(exprs);
        self.cones.push(SupportedConeT::PSDTriangleConeT(n));
    }

    fn push_block(&mut self, exprs: Vec<Affine>, cone: fn(usize) -> SupportedConeT<f64>) {
        if exprs.is_empty() {
            return;
        }
        self.cones.push(cone(exprs.len()));
        self.rows.extend(exprs);
    }

    /// Solves with Clarabel's default settings (quiet). Accepts `Solved` and
    /// `AlmostSolved`; anything else is a [`ConicFailure`].
    pub fn solve(&self) -> Result<ConicSolution, ConicFailure> {
        let n = self.n_variables();
        let m = self.rows.len();
        let (mut ri, mut ci, mut vals) = (Vec::new(), Vec::new(), Vec::new());
        let mut b = Vec::with_capacity(m);
        for (r, row) in self.rows.iter().enumerate() {
            // Clarabel's slack is s = b - A x, and s is the expression: b = constant, A = -coeffs.
            b.push(row.constant);
            for &(v, c) in &row.terms {
                ri.push(r);
                ci.push(v);
                vals.push(-c);
            }
        }
        let a = CscMatrix::new_from_triplets(m, n, ri, ci, vals);
        let p = CscMatrix::zeros((n, n));
        let settings = DefaultSettings::<f64> {
            verbose: false,
            ..DefaultSettings::default()
        };
        let mut solver = DefaultSolver::new(&p, &self.objective, &a, &b, &self.cones, settings)
            .map_err(|e| ConicFailure(e.to_string()))?;
        solver.solve();
        let sol = &solver.solution;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(ConicSolution {
                x: sol.x.clone(),
                objective: sol.obj_val,
                iterations: sol.iterations,
                reduced_accuracy: sol.status == SolverStatus::AlmostSolved,
            }),
            status => Err(ConicFailure(format!("{status:?}"))),
        }
    }
}
