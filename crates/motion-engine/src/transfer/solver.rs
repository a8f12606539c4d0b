//! Levenberg–Marquardt on the transfer objective (ALGORITHM.md §5), with the columns of
//! F kept exactly orthogonal: each step is solved in the tangent space of
//! {F : FᵀF diagonal} (a KKT system with the linearised constraints) and then
//! retracted by symmetric (Löwdin) orthogonalisation, which keeps column lengths.
//! Progress goes to a callback that sees every iterate and can cancel; the solver
//! knows nothing of threads.

use super::dense::BlockedCholesky;
use super::held::HeldDofs;
use super::objective::{block_structure, model_in, Hessian, Scratch, SymmetricSink};
use super::objective::{evaluate, ObjectiveTerms};
use super::operator::{self, OperatorModel, Preconditioner};
use super::problem::{Coordinations, LinearSolver, TransferProblem};
use super::sparse::SparseLdl;
use super::sparse::Structure;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use std::ops::ControlFlow;

/// What the callback sees after each iteration.
#[derive(Clone, Debug)]
pub struct Iterate {
    /// 1 for the first accepted step.
    pub iteration: usize,
    /// E and its terms after the step.
    pub terms: ObjectiveTerms,
    /// v and F after the step (every DOF, held ones included).
    pub solution: Coordinations,
    /// The Levenberg–Marquardt damping λ after the step.
    pub damping: f64,
    /// Whether the step used the exact Newton Hessian (else Gauss–Newton).
    pub newton: bool,
    /// Actual over predicted decrease of the accepted step.
    pub gain_ratio: f64,
}

/// Why the solve stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// An iteration lowered E by less than the relative tolerance.
    RelativeDecrease,
    /// The projected gradient fell under its tolerance.
    ProjectedGradient,
    /// No step lowers E even with the largest damping: a local minimum to precision.
    NoFurtherDecrease,
    /// The iteration cap was reached (not converged).
    IterationCap,
    /// The progress callback asked to stop.
    Cancelled,
}

/// The outcome of a solve.
#[derive(Clone, Debug)]
pub struct SolveResult {
    /// The final v and F.
    pub solution: Coordinations,
    /// E and its terms at the solution.
    pub terms: ObjectiveTerms,
    /// E and its terms at the start.
    pub initial_terms: ObjectiveTerms,
    /// Accepted Levenberg–Marquardt steps.
    pub iterations: usize,
    /// Whether a convergence test stopped the solve (not the cap or a cancel).
    pub converged: bool,
    /// What stopped the solve.
    pub stop_reason: StopReason,
    /// E at the start and after every iteration.
    pub history: Vec<f64>,
    /// ‖∇E‖ projected onto the constraints' tangent space, at the solution.
    pub projected_gradient_norm: f64,
    /// Conjugate-gradient iterations over all steps (0 for the direct solver).
    pub linear_iterations: usize,
}

/// The initial guess of ALGORITHM.md §5: v = v_B and the least-squares F of the
/// tracking term linearised at v_B (columns decouple because the rows of n are
/// orthogonal), or a small deterministic perturbation of F = 0.
pub fn initial_guess(problem: &TransferProblem) -> Coordinations {
    let d = problem.dofs();
    let l = problem.components();
    let v = problem.mean_pose_b.clone();
    let mut f = DMatrix::<f64>::zeros(d, l);
    if !problem.settings.linear_initial_guess {
        for c in 0..l {
            for r in 0..d {
                f[(r, c)] = 1e-3 * (((r * 7 + c * 13) % 11) as f64 / 11.0 - 0.5);
            }
        }
        return orthogonalized(
            Coordinations {
                mean_pose: v,
                coordinations: f,
            },
            problem.settings.orthogonal,
        );
    }
    let mut fk = super::kinematics::FrameKinematics::default();
    problem.kinematics.forward(v.as_slice(), &mut fk);
    let mut a = DMatrix::<f64>::zeros(d, d);
    let mut rhs = DMatrix::<f64>::zeros(d, l);
    for m in &problem.tracked {
        let mut cols = Vec::new();
        problem
            .kinematics
            .marker_jacobian(&fk, m.marker, |dof, j, _| cols.push((dof, j)));
        // Σ_t T(t) n_l(t): 3 × L.
        let tn = &m.target * problem.eigenmotion.transpose();
        for &(da, ja) in &cols {
            for &(db, jb) in &cols {
                a[(da, db)] += m.weight * ja.dot(jb);
            }
            for c in 0..l {
                rhs[(da, c)] +=
                    m.weight * (ja.x * tn[(0, c)] + ja.y * tn[(1, c)] + ja.z * tn[(2, c)]);
            }
        }
    }
    for c in 0..l {
        let s2: f64 = problem.eigenmotion.row(c).iter().map(|v| v * v).sum();
        let mut m = &a * s2;
        for r in 0..d {
            m[(r, r)] += problem.reg_weight(r % problem.dofs().max(1)) + 1e-9;
        }
        if let Some(ch) = m.cholesky() {
            f.set_column(c, &ch.solve(&rhs.column(c).into_owned()));
        }
    }
    orthogonalized(
        Coordinations {
            mean_pose: v,
            coordinations: f,
        },
        problem.settings.orthogonal,
    )
}

/// Symmetric orthogonalisation of F's columns, keeping their lengths (the retraction).
pub fn orthogonalized(mut x: Coordinations, orthogonal: bool) -> Coordinations {
    if !orthogonal {
        return x;
    }
    let f = &x.coordinations;
    let l = f.ncols();
    let norms: Vec<f64> = (0..l).map(|c| f.column(c).norm()).collect();
    let live: Vec<usize> = (0..l).filter(|&c| norms[c] > 1e-14).collect();
    if live.len() < 2 {
        return x;
    }
    let unit = DMatrix::from_fn(f.nrows(), live.len(), |r, k| {
        f[(r, live[k])] / norms[live[k]]
    });
    let gram = unit.transpose() * &unit;
    let eig = nalgebra::SymmetricEigen::new(gram);
    if eig.eigenvalues.iter().any(|&e| e <= 1e-12) {
        // Linearly dependent columns: fall back to Gram–Schmidt via QR. With more
        // columns than DOFs (L > d) only d can be orthogonal and non-zero: the rest
        // become zero (the pipeline caps L by d; this keeps a hand-built problem safe).
        let qr = unit.qr();
        let q = qr.q();
        for (k, &c) in live.iter().enumerate() {
            if k < q.ncols() {
                x.coordinations.set_column(c, &(q.column(k) * norms[c]));
            } else {
                x.coordinations.column_mut(c).fill(0.0);
            }
        }
        return x;
    }
    let inv_sqrt = &eig.eigenvectors
        * DMatrix::from_diagonal(&eig.eigenvalues.map(|e| 1.0 / e.sqrt()))
        * eig.eigenvectors.transpose();
    let ortho = unit * inv_sqrt;
    for (k, &c) in live.iter().enumerate() {
        x.coordinations.set_column(c, &(ortho.column(k) * norms[c]));
    }
    x
}

/// Rows of the linearised orthogonality constraints: d(f_aᵀ f_b) = 0 for a < b.
fn tangent_constraints(x: &Coordinations) -> DMatrix<f64> {
    let f = &x.coordinations;
    let (d, l) = f.shape();
    let pairs: Vec<(usize, usize)> = (0..l)
        .flat_map(|a| (a + 1..l).map(move |b| (a, b)))
        .filter(|&(a, b)| f.column(a).norm() > 1e-10 && f.column(b).norm() > 1e-10)
        .collect();
    let mut c = DMatrix::zeros(pairs.len(), d * (l + 1));
    for (row, &(a, b)) in pairs.iter().enumerate() {
        for r in 0..d {
            c[(row, d * (a + 1) + r)] = f[(r, b)];
            c[(row, d * (b + 1) + r)] = f[(r, a)];
        }
    }
    c
}

/// Projects g onto the null space of the constraint rows.
fn project(g: &DVector<f64>, c: &DMatrix<f64>) -> DVector<f64> {
    if c.nrows() == 0 {
        return g.clone();
    }
    let cct = c * c.transpose();
    match cct.cholesky() {
        Some(ch) => g - c.transpose() * ch.solve(&(c * g)),
        None => g.clone(),
    }
}

/// Adds Σ_k μ_k ∇²c_k to H, the curvature of the orthogonality constraints weighted
/// by their least-squares Lagrange multipliers μ = −(CCᵀ)⁻¹Cg, so that the step is a
/// Newton step on the Lagrangian (quadratic convergence on the manifold).
fn constraint_curvature(
    g: &DVector<f64>,
    c: &DMatrix<f64>,
    x: &Coordinations,
) -> Vec<(usize, usize, f64)> {
    if c.nrows() == 0 {
        return Vec::new();
    }
    let Some(ch) = (c * c.transpose()).cholesky() else {
        return Vec::new();
    };
    let mu = -ch.solve(&(c * g));
    let f = &x.coordinations;
    let (d, l) = f.shape();
    let pairs = (0..l)
        .flat_map(|a| (a + 1..l).map(move |b| (a, b)))
        .filter(|&(a, b)| f.column(a).norm() > 1e-10 && f.column(b).norm() > 1e-10);
    let mut out = Vec::new();
    for (k, (a, b)) in pairs.enumerate() {
        for r in 0..d {
            out.push((d * (a + 1) + r, d * (b + 1) + r, mu[k]));
        }
    }
    out
}

/// The model of one iteration: the normal matrix (dense or on the skeleton's blocks)
/// or the operator.
#[allow(clippy::large_enum_variant)] // one model an iteration; boxing would buy nothing
enum Model {
    Direct {
        terms: ObjectiveTerms,
        hessian: Hessian,
        /// A Newton model's Gauss–Newton part, for `into_gauss_newton`.
        gauss_newton: Option<Hessian>,
        gradient: DVector<f64>,
    },
    Operator(Box<OperatorModel>),
}

impl Model {
    fn new(
        problem: &TransferProblem,
        x: &Coordinations,
        newton: bool,
        (chosen, structure): (LinearSolver, Option<&Structure>),
        scratch: &mut Scratch,
    ) -> Model {
        match chosen {
            LinearSolver::Iterative => {
                Model::Operator(Box::new(operator::model(problem, x, newton)))
            }
            chosen => {
                let blocks = structure.filter(|_| chosen == LinearSolver::Direct);
                let a = model_in(problem, x, newton, blocks, scratch);
                match a.newton {
                    Some(hessian) => Model::Direct {
                        terms: a.terms,
                        hessian,
                        gauss_newton: Some(a.gauss_newton),
                        gradient: a.gradient,
                    },
                    None => Model::Direct {
                        terms: a.terms,
                        hessian: a.gauss_newton,
                        gauss_newton: None,
                        gradient: a.gradient,
                    },
                }
            }
        }
    }

    /// A Newton model's Gauss–Newton model at the same point, without assembling it
    /// again (`None` when it has to be: the operator's, or a Gauss–Newton model).
    fn into_gauss_newton(self) -> Option<Model> {
        match self {
            Model::Direct {
                terms,
                gauss_newton: Some(hessian),
                gradient,
                ..
            } => Some(Model::Direct {
                terms,
                hessian,
                gauss_newton: None,
                gradient,
            }),
            _ => None,
        }
    }

    fn terms(&self) -> ObjectiveTerms {
        match self {
            Model::Direct { terms, .. } => *terms,
            Model::Operator(op) => op.terms,
        }
    }

    fn gradient(&self) -> &DVector<f64> {
        match self {
            Model::Direct { gradient, .. } => gradient,
            Model::Operator(op) => &op.gradient,
        }
    }

    fn add_curvature(&mut self, entries: Vec<(usize, usize, f64)>) {
        match self {
            Model::Direct { hessian, .. } => {
                for (i, j, mu) in entries {
                    hessian.add_pair(i, j, mu);
                }
            }
            Model::Operator(op) => op.add_curvature(entries),
        }
    }

    /// The damped step; CG iterations are added to `linear_iterations`.
    fn step(
        &self,
        c: &DMatrix<f64>,
        lambda: f64,
        x: &Coordinations,
        linear_iterations: &std::cell::Cell<usize>,
    ) -> Option<DVector<f64>> {
        match self {
            Model::Direct {
                hessian, gradient, ..
            } => damped_step(hessian, gradient, c, lambda, x),
            Model::Operator(op) => operator_step(op, c, lambda, x, linear_iterations),
        }
    }

    /// δᵀHδ.
    fn curvature_along(&self, delta: &DVector<f64>) -> f64 {
        match self {
            Model::Direct {
                hessian: Hessian::Dense(h),
                ..
            } => delta.dot(&(h * delta)),
            Model::Direct {
                hessian: Hessian::Blocks(h),
                ..
            } => delta.dot(&h.mul(delta)),
            Model::Operator(op) => delta.dot(&op.apply(delta)),
        }
    }
}

/// CG's relative residual (M⁻¹ norm) at which a step is taken, and its iteration cap.
const CG_TOLERANCE: f64 = 1e-3;
const CG_MAX_ITERATIONS: usize = 300;

/// The operator's damped step: the same damping rule as `damped_step`, solved by
/// projected CG, then the second-order correction of the constraints in the
/// preconditioner's metric.
fn operator_step(
    op: &OperatorModel,
    c: &DMatrix<f64>,
    lambda: f64,
    x: &Coordinations,
    linear_iterations: &std::cell::Cell<usize>,
) -> Option<DVector<f64>> {
    let diag = op.diagonal();
    let max_diag = diag
        .iter()
        .map(|v| v.abs())
        .fold(0.0f64, f64::max)
        .max(1e-12);
    let damping = diag.map(|h| lambda * h.abs().max(0.1 * max_diag));
    let pre = Preconditioner::new(op, &damping, c)?;
    let (delta, outcome) = operator::solve(op, &damping, c, &pre, CG_TOLERANCE, CG_MAX_ITERATIONS)?;
    linear_iterations.set(linear_iterations.get() + outcome.iterations);
    if c.nrows() == 0 {
        return Some(delta);
    }
    let (d, l) = x.coordinations.shape();
    let moved = Coordinations::from_vector(&(x.to_vector() + &delta), d, l);
    let violation = constraint_values(x, &moved);
    Some(delta - pre.correction(&violation)?)
}

/// The sparse factor is taken when its multiply–adds are under this share of the
/// dense factor's n³/3 (the dense one runs in a faster kernel per flop).
const SPARSE_MAX_FLOP_RATIO: f64 = 0.5;

/// A factor of the damped normal matrix: dense Cholesky, or LDLᵀ on the skeleton's
/// blocks.
enum Factor {
    Dense(BlockedCholesky),
    Sparse(SparseLdl),
}

impl Factor {
    /// A⁻¹ b.
    fn solve(&self, b: &DVector<f64>) -> DVector<f64> {
        match self {
            Factor::Dense(f) => f.solve(b),
            Factor::Sparse(f) => f.solve(b),
        }
    }

    /// W = L⁻¹ B (rows in the factor's order), so that Bᵀ A⁻¹ B = Wᵀ D⁻¹ W.
    fn lower_solve_columns(&self, mut b: DMatrix<f64>) -> DMatrix<f64> {
        match self {
            Factor::Dense(f) => {
                f.solve_lower_columns(&mut b);
                b
            }
            Factor::Sparse(f) => f.lower_solve_columns(&b),
        }
    }

    /// D⁻¹ W (D = I for the Cholesky factor).
    fn diagonal_solve(&self, w: DMatrix<f64>) -> DMatrix<f64> {
        match self {
            Factor::Dense(_) => w,
            Factor::Sparse(f) => f.diagonal_solve(&w),
        }
    }

    /// L⁻ᵀ u (u in the factor's order), so that A⁻¹ B v = L⁻ᵀ (D⁻¹ W v).
    fn upper_solve(&self, mut u: DVector<f64>) -> DVector<f64> {
        match self {
            Factor::Dense(f) => {
                f.tr_solve_lower(&mut u);
                u
            }
            Factor::Sparse(f) => f.upper_solve(&u),
        }
    }

    /// A's negative eigenvalues (none for a Cholesky factor).
    fn negative_eigenvalues(&self) -> usize {
        match self {
            Factor::Dense(_) => 0,
            Factor::Sparse(f) => f.negative_eigenvalues(),
        }
    }
}

/// S⁻¹ for the constraints' Schur complement S = C A⁻¹ Cᵀ.
enum SchurInverse {
    /// A positive definite: S is too.
    Cholesky(nalgebra::linalg::Cholesky<f64, nalgebra::Dyn>),
    /// A indefinite, with as many negative eigenvalues as S: the reduced Hessian is
    /// positive definite.
    Eigen(nalgebra::linalg::SymmetricEigen<f64, nalgebra::Dyn>),
}

impl SchurInverse {
    /// S⁻¹, or `None` when S is singular or the reduced Hessian is not positive
    /// definite (S's negative eigenvalues differ from A's `negative`).
    fn new(mut s: DMatrix<f64>, negative: usize) -> Option<SchurInverse> {
        let largest = (0..s.nrows())
            .map(|i| s[(i, i)].abs())
            .fold(0.0f64, f64::max);
        if negative == 0 {
            let ridge = 1e-12 * largest.max(1e-300);
            for i in 0..s.nrows() {
                s[(i, i)] += ridge;
            }
            return s.cholesky().map(SchurInverse::Cholesky);
        }
        let eigen = s.symmetric_eigen();
        let size = eigen.eigenvalues.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let tiny = eigen.eigenvalues.iter().any(|v| v.abs() <= 1e-12 * size);
        let s_negative = eigen.eigenvalues.iter().filter(|v| **v < 0.0).count();
        (!tiny && s_negative == negative).then_some(SchurInverse::Eigen(eigen))
    }

    fn solve(&self, b: &DVector<f64>) -> DVector<f64> {
        match self {
            SchurInverse::Cholesky(ch) => ch.solve(b),
            SchurInverse::Eigen(e) => {
                let mut y = e.eigenvectors.transpose() * b;
                for (v, l) in y.iter_mut().zip(e.eigenvalues.iter()) {
                    *v /= l;
                }
                &e.eigenvectors * y
            }
        }
    }
}

/// Solves (H + λD) δ = −g subject to C δ = 0.
/// Then a second-order correction (as in SQP): the constraints are re-linearised at
/// x + δ and δ is corrected by the H-weighted least change that restores them,
/// −H⁻¹Cᵀ(CH⁻¹Cᵀ)⁻¹ c(x + δ), so the retraction that follows moves E very little.
///
/// The step needs the reduced Hessian (on the constraints' tangent space) positive
/// definite. The dense factor checks it by factoring H + σCᵀC, which is positive
/// definite when it is, and leaves the constrained step and its correction unchanged
/// (CᵀC is constant on the constraints' affine set). With a `structure` the matrix is
/// factored as LDLᵀ on its blocks instead (CᵀC is dense across DOFs), and the reduced
/// Hessian is positive definite when H has as many negative eigenvalues as C H⁻¹ Cᵀ.
fn damped_step(
    h: &Hessian,
    g: &DVector<f64>,
    c: &DMatrix<f64>,
    lambda: f64,
    x: &Coordinations,
) -> Option<DVector<f64>> {
    let diag = match h {
        Hessian::Dense(h) => h.diagonal(),
        Hessian::Blocks(h) => h.diagonal(),
    };
    let max_diag = diag
        .iter()
        .map(|v| v.abs())
        .fold(0.0f64, f64::max)
        .max(1e-12);
    // Damping floor relative to the largest curvature: directions the data barely
    // constrains (DOFs far from any tracked marker) must not take huge, highly
    // nonlinear steps (measured: 200+ iterations at 1e-6, 169 at 0.1).
    let floor = 0.1;
    let damping = |i: usize| lambda * diag[i].abs().max(floor * max_diag);
    let ch = match h {
        Hessian::Blocks(h) => {
            let mut a = h.clone();
            for i in 0..diag.len() {
                a.add_pair(i, i, damping(i));
            }
            Factor::Sparse(SparseLdl::new(a)?)
        }
        Hessian::Dense(h) => {
            let mut a = h.clone();
            for i in 0..diag.len() {
                a[(i, i)] += damping(i);
            }
            if c.nrows() > 0 {
                // σCᵀC leaves the constrained step unchanged (Cδ = 0) but makes the
                // matrix positive definite whenever the reduced Hessian is, so the
                // exact (SQP) Newton step is usable where the full Hessian is
                // indefinite.
                add_scaled_gram(&mut a, c, 10.0 * max_diag);
            }
            Factor::Dense(BlockedCholesky::new(a)?)
        }
    };
    if c.nrows() == 0 && ch.negative_eigenvalues() > 0 {
        return None;
    }
    let delta0 = -ch.solve(g);
    if c.nrows() == 0 {
        return Some(delta0);
    }
    // With H = L D Lᵀ and W = L⁻¹Cᵀ: S = C H⁻¹ Cᵀ = Wᵀ D⁻¹ W and H⁻¹Cᵀ v = L⁻ᵀ (D⁻¹ W v),
    // so one triangular solve with m right-hand sides does.
    let w = ch.lower_solve_columns(c.transpose());
    let dw = ch.diagonal_solve(w.clone());
    let s_inv = SchurInverse::new(w.transpose() * &dw, ch.negative_eigenvalues())?;
    let h_inv_ct = |v: DVector<f64>| -> DVector<f64> { ch.upper_solve(&dw * v) };
    let mu = s_inv.solve(&(c * &delta0));
    let delta = delta0 - h_inv_ct(mu);
    let (d, l) = x.coordinations.shape();
    let moved = Coordinations::from_vector(&(x.to_vector() + &delta), d, l);
    let violation = constraint_values(x, &moved);
    Some(delta - h_inv_ct(s_inv.solve(&violation)))
}

/// a += σ CᵀC with σ = `scale` / max diag(CᵀC), from C's non-zeros (a row of the
/// orthogonality constraints touches two columns of F, 2d of its d(L+1) entries).
fn add_scaled_gram(a: &mut DMatrix<f64>, c: &DMatrix<f64>, scale: f64) {
    let rows: Vec<Vec<(usize, f64)>> = c
        .row_iter()
        .map(|row| {
            row.iter()
                .enumerate()
                .filter(|(_, v)| **v != 0.0)
                .map(|(j, v)| (j, *v))
                .collect()
        })
        .collect();
    let mut diag = vec![0.0; c.ncols()];
    for row in &rows {
        for &(j, v) in row {
            diag[j] += v * v;
        }
    }
    let max = diag.iter().copied().fold(0.0f64, f64::max);
    if max <= 0.0 {
        return;
    }
    let sigma = scale / max;
    for row in &rows {
        for &(i, vi) in row {
            for &(j, vj) in row {
                a[(i, j)] += sigma * vi * vj;
            }
        }
    }
}

/// f_aᵀ f_b at `at` for the column pairs that `tangent_constraints(x)` constrains.
fn constraint_values(x: &Coordinations, at: &Coordinations) -> DVector<f64> {
    let (f, g) = (&x.coordinations, &at.coordinations);
    let l = f.ncols();
    let values: Vec<f64> = (0..l)
        .flat_map(|a| (a + 1..l).map(move |b| (a, b)))
        .filter(|&(a, b)| f.column(a).norm() > 1e-10 && f.column(b).norm() > 1e-10)
        .map(|(a, b)| g.column(a).dot(&g.column(b)))
        .collect();
    DVector::from_vec(values)
}

const MAX_DAMPING: f64 = 1e16;

/// The exact Newton model is tried for the next iteration once a step gained at least
/// this share of its prediction at damping below `NEWTON_MAX_DAMPING`; the first
/// failure falls back to Gauss–Newton. Measured (`bench --scaling`, LM iterations on
/// the README case, the Xia CMU-style walk, Xia with 108 finger DOFs, and the README
/// case with the reference settings; damping below 1e-2 then): a gain of 0.5 took 26,
/// 31, 45 and 38; 0.1 took 25, 18, 38 and 36, to the same minima. Gauss–Newton gains
/// sit at 0.2–0.3 for twenty iterations on the Xia walk: the retraction onto
/// orthogonal F is curvature that model does not see. Keeping Newton with more damping
/// where its Hessian is indefinite (up to 1e-2) took 17, 13, 58 and 63, and the finger
/// rig to a minimum 0.17 % higher.
const NEWTON_MIN_GAIN: f64 = 0.1;

/// The damping below which the exact Newton model may be tried. Measured (LM
/// iterations; the README case, Xia, Xia + 108 finger DOFs, A' ×4, the reference
/// settings | the six demo cases), with the gain ratio's fix in `predicted_decrease`:
/// below 1e-2, 23/18/38/23/36 | 14/18/65/96/23/24; below 1, 14/18/38/29/36 |
/// 14/18/65/85/22/24, to the same minima or lower ones (dog-sneaky 164.669878 against
/// 164.669888). Gauss–Newton sat at damping 0.02 with gains of 0.2–0.4 for twelve
/// iterations on the README case.
const NEWTON_MAX_DAMPING: f64 = 1.0;

/// E's decrease predicted by the quadratic model for step δ (E = Σr², g and H are
/// the half-gradient and half-Hessian): −2(gᵀδ + ½ δᵀH₀δ), H₀ being H without the
/// constraints' curvature `added` to it. The step carries the second-order correction,
/// whose gᵀδ already holds that curvature (g's part normal to the constraints times
/// the correction); counted twice, the prediction was twice the actual decrease near
/// the minimum (gain 0.43–0.50), the damping never fell and the last iterations
/// converged linearly (E − E* down ×10 an iteration instead of squared).
fn predicted_decrease(model: &Model, delta: &DVector<f64>, added: &[(usize, usize, f64)]) -> f64 {
    let constraint_curvature: f64 = added
        .iter()
        .map(|&(i, j, mu)| 2.0 * mu * delta[i] * delta[j])
        .sum();
    -2.0 * (model.gradient().dot(delta)
        + 0.5 * (model.curvature_along(delta) - constraint_curvature))
}

/// Doubles the step while E keeps falling (at most 5 doublings).
fn extrapolate(
    problem: &TransferProblem,
    x_vec: &DVector<f64>,
    delta: &DVector<f64>,
    mut best: Coordinations,
    mut best_terms: ObjectiveTerms,
    d: usize,
    l: usize,
) -> (Coordinations, ObjectiveTerms) {
    let mut alpha = 1.0;
    for _ in 0..5 {
        alpha *= 2.0;
        let c = orthogonalized(
            Coordinations::from_vector(&(x_vec + delta * alpha), d, l),
            problem.settings.orthogonal,
        );
        let t = evaluate(problem, &c);
        if !(t.total.is_finite() && t.total < best_terms.total) {
            break;
        }
        best = c;
        best_terms = t;
    }
    (best, best_terms)
}

/// Minimises E from the default initial guess.
pub fn solve(
    problem: &TransferProblem,
    progress: impl FnMut(&Iterate) -> ControlFlow<()>,
) -> SolveResult {
    solve_with(problem, None, progress)
}

/// Minimises E from `start` (a warm start after an edit).
///
/// With `TransferSettings::hold_unseen_dofs` (default) the solve runs on the DOFs the
/// objective sees and holds the others at B's mean pose (`held`). A clip longer than
/// `TransferSettings::coarse_frames` is solved coarse to fine: first on a uniform
/// subsample of its frames (v and F do not grow with the clip), then on every frame
/// from there.
pub fn solve_from(
    problem: &TransferProblem,
    start: Coordinations,
    progress: impl FnMut(&Iterate) -> ControlFlow<()>,
) -> SolveResult {
    solve_with(problem, Some(start), progress)
}

fn solve_with(
    problem: &TransferProblem,
    start: Option<Coordinations>,
    mut progress: impl FnMut(&Iterate) -> ControlFlow<()>,
) -> SolveResult {
    let held = if problem.settings.hold_unseen_dofs {
        HeldDofs::of(problem)
    } else {
        None
    };
    let Some(held) = held else {
        let start = start.unwrap_or_else(|| initial_guess(problem));
        return solve_staged(problem, start, progress);
    };
    let initial_terms = start.as_ref().map(|s| {
        evaluate(
            problem,
            &orthogonalized(s.clone(), problem.settings.orthogonal),
        )
    });
    let start = match &start {
        Some(s) => held.restrict(s),
        None => initial_guess(&held.problem),
    };
    let reduced = solve_staged(&held.problem, start, |it| {
        let mut it = it.clone();
        it.solution = held.expand(&it.solution);
        progress(&it)
    });
    let solution = held.expand(&reduced.solution);
    // E and its terms stay the reduced problem's, as every iterate and the history
    // report them: on every DOF they are the same up to rounding (the held DOFs add
    // nothing to the priors; their transforms are baked into the reduced kinematics).
    // A warm start's E is taken where the caller put it, held DOFs and all.
    let mut history = reduced.history.clone();
    if let (Some(initial), Some(first)) = (initial_terms, history.first_mut()) {
        *first = initial.total;
    }
    SolveResult {
        initial_terms: initial_terms.unwrap_or(reduced.initial_terms),
        solution,
        history,
        ..reduced
    }
}

/// The problem on a uniform subsample of its frames (with every pose-constrained
/// frame), tracking weights scaled by K / K_sub so that E keeps its balance with the
/// priors, and the targets centred again on the frames kept.
fn on_fewer_frames(problem: &TransferProblem, max_frames: usize) -> TransferProblem {
    let k = problem.frames();
    let stride = k.div_ceil(max_frames.max(1));
    let mut keep: Vec<usize> = (0..k).step_by(stride).collect();
    keep.extend(problem.constraints.iter().map(|c| c.frame));
    keep.sort_unstable();
    keep.dedup();
    let scale = k as f64 / keep.len() as f64;
    let l = problem.components();
    let mut p = TransferProblem {
        kinematics: problem.kinematics.clone(),
        eigenmotion: DMatrix::from_fn(l, keep.len(), |r, c| problem.eigenmotion[(r, keep[c])]),
        tracked: Vec::with_capacity(problem.tracked.len()),
        mean_pose_b: problem.mean_pose_b.clone(),
        constraints: problem.constraints.clone(),
        settings: problem.settings.clone(),
        reg_scale: problem.reg_scale.clone(),
    };
    for tm in &problem.tracked {
        let mut target = DMatrix::from_fn(3, keep.len(), |r, c| tm.target[(r, keep[c])]);
        for r in 0..3 {
            let mean = target.row(r).mean();
            target.row_mut(r).add_scalar_mut(-mean);
        }
        p.tracked.push(super::problem::TrackedMarker {
            marker: tm.marker,
            weight: tm.weight * scale,
            target,
            mean_target: tm.mean_target,
        });
    }
    for c in &mut p.constraints {
        c.frame = keep.binary_search(&c.frame).unwrap_or(0);
    }
    p.settings.coarse_frames = 0;
    p
}

/// Minimises E from `start`, coarse to fine on a long clip (`solve_from`).
fn solve_staged(
    problem: &TransferProblem,
    start: Coordinations,
    mut progress: impl FnMut(&Iterate) -> ControlFlow<()>,
) -> SolveResult {
    let coarse = problem.settings.coarse_frames;
    if coarse == 0 || problem.frames() <= coarse {
        return solve_on(problem, start, progress);
    }
    let initial_terms = evaluate(
        problem,
        &orthogonalized(start.clone(), problem.settings.orthogonal),
    );
    let reduced = on_fewer_frames(problem, coarse);
    let first = solve_on(&reduced, start, &mut progress);
    if first.stop_reason == StopReason::Cancelled {
        let terms = evaluate(problem, &first.solution);
        return SolveResult {
            terms,
            initial_terms,
            ..first
        };
    }
    let done = first.iterations;
    let mut fine = solve_on(problem, first.solution, |it| {
        let mut it = it.clone();
        it.iteration += done;
        progress(&it)
    });
    fine.initial_terms = initial_terms;
    fine.iterations += done;
    fine.linear_iterations += first.linear_iterations;
    let mut history = first.history;
    history.extend(fine.history.iter().skip(1));
    fine.history = history;
    fine
}

/// Minimises E from `start` on all of the problem's frames.
///
/// Levenberg–Marquardt with Nielsen's gain-ratio damping. Far from the minimum the
/// model is Gauss–Newton (always positive semi-definite); once steps are trusted
/// (gain ratio > 0.5 at small damping) it switches to the exact Newton Hessian with
/// the constraint curvature, which converges quadratically, and falls back to
/// Gauss–Newton whenever that Hessian is not positive definite or a step fails.
fn solve_on(
    problem: &TransferProblem,
    start: Coordinations,
    mut progress: impl FnMut(&Iterate) -> ControlFlow<()>,
) -> SolveResult {
    let settings = &problem.settings;
    let (d, l) = (problem.dofs(), problem.components());
    let mut x = orthogonalized(start, settings.orthogonal);
    let structure = block_structure(problem, &x, SPARSE_MAX_FLOP_RATIO);
    let linear_solver = settings
        .linear_solver
        .choose(problem.unknowns(), structure.is_some());
    let initial_terms = evaluate(problem, &x);
    let mut terms = initial_terms;
    let mut history = vec![terms.total];
    let (mut lambda, mut nu) = (1e-3, 2.0);
    let mut newton = false;
    // A Newton model that did not give a step leaves its Gauss–Newton part here.
    let mut fallback: Option<Model> = None;
    let mut scratch = Scratch::default();
    let mut iterations = 0;
    let linear_iterations = std::cell::Cell::new(0);
    let mut projected_gradient_norm;
    let stop_reason = loop {
        let mut ne = match fallback.take() {
            Some(m) => m,
            None => {
                let solver = (linear_solver, structure.as_ref());
                Model::new(problem, &x, newton, solver, &mut scratch)
            }
        };
        terms = ne.terms();
        let c = if settings.orthogonal {
            tangent_constraints(&x)
        } else {
            DMatrix::zeros(0, d * (l + 1))
        };
        projected_gradient_norm = 2.0 * project(ne.gradient(), &c).norm();
        if projected_gradient_norm < settings.gradient_tolerance * (1.0 + terms.total) {
            break StopReason::ProjectedGradient;
        }
        if iterations >= settings.max_iterations {
            break StopReason::IterationCap;
        }
        let mut curvature = Vec::new();
        if settings.orthogonal && newton && projected_gradient_norm < 0.01 * (1.0 + terms.total) {
            curvature = constraint_curvature(ne.gradient(), &c, &x);
            ne.add_curvature(curvature.clone());
        }
        let x_vec = x.to_vector();
        let mut accepted = None;
        while lambda <= MAX_DAMPING {
            let Some(delta) = ne.step(&c, lambda, &x, &linear_iterations) else {
                if newton {
                    break; // not positive definite: redo this iteration with Gauss–Newton
                }
                lambda *= nu;
                nu *= 2.0;
                continue;
            };
            let predicted = predicted_decrease(&ne, &delta, &curvature);
            let raw = Coordinations::from_vector(&(&x_vec + &delta), d, l);
            let candidate = orthogonalized(raw, settings.orthogonal);
            let t = evaluate(problem, &candidate);
            let actual = terms.total - t.total;
            if t.total.is_finite() && actual > 0.0 {
                let rho = if predicted > 0.0 {
                    actual / predicted
                } else {
                    0.0
                };
                // The model underestimates the decrease along negative curvature:
                // evaluating E is ~40× cheaper than a model, so extrapolate.
                let (candidate, t) = if rho > 1.2 {
                    extrapolate(problem, &x_vec, &delta, candidate, t, d, l)
                } else {
                    (candidate, t)
                };
                lambda = (lambda * (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3))).max(1e-12);
                nu = 2.0;
                accepted = Some((candidate, t, rho));
                break;
            }
            if newton {
                break;
            }
            lambda *= nu;
            nu *= 2.0;
        }
        let Some((candidate, new_terms, rho)) = accepted else {
            if newton {
                newton = false;
                fallback = ne.into_gauss_newton();
                continue;
            }
            break StopReason::NoFurtherDecrease;
        };
        iterations += 1;
        let used_newton = newton;
        newton = rho > NEWTON_MIN_GAIN && lambda < NEWTON_MAX_DAMPING;
        let decrease = (terms.total - new_terms.total) / terms.total.max(1e-300);
        x = candidate;
        terms = new_terms;
        history.push(terms.total);
        let it = Iterate {
            iteration: iterations,
            terms,
            solution: x.clone(),
            damping: lambda,
            newton: used_newton,
            gain_ratio: rho,
        };
        if progress(&it).is_break() {
            break StopReason::Cancelled;
        }
        if decrease < settings.relative_decrease_tolerance && rho > 0.25 {
            break StopReason::RelativeDecrease;
        }
    };
    let converged = matches!(
        stop_reason,
        StopReason::RelativeDecrease
            | StopReason::ProjectedGradient
            | StopReason::NoFurtherDecrease
    );
    SolveResult {
        solution: x,
        terms,
        initial_terms,
        iterations,
        converged,
        stop_reason,
        history,
        projected_gradient_norm,
        linear_iterations: linear_iterations.get(),
    }
}

#[cfg(test)]
mod solve_tests {
    use super::super::test_support::demo_problem;
    use super::*;

    fn problem(frames: usize, linear: LinearSolver) -> TransferProblem {
        let mut p = demo_problem(frames);
        p.settings.linear_solver = linear;
        p
    }

    /// Both solves converged, to E within `tolerance` of each other (relative).
    fn assert_same_minimum(a: &SolveResult, b: &SolveResult, tolerance: f64) {
        assert!(
            a.converged && b.converged,
            "{:?} / {:?}",
            a.stop_reason,
            b.stop_reason
        );
        let rel = (a.terms.total - b.terms.total).abs() / b.terms.total;
        assert!(rel < tolerance, "E {} vs {}", a.terms.total, b.terms.total);
    }

    #[test]
    fn a_solve_gives_the_same_numbers_on_one_thread_as_on_two() {
        // Where a solve splits its work is the problem's, never the threads': a batch
        // that gives each solve one thread writes the same B' as a lone transfer.
        for linear in [LinearSolver::Direct, LinearSolver::Iterative] {
            let p = problem(130, linear);
            let solve = |threads| {
                crate::transfer::set_solve_threads(Some(threads));
                let r = solve(&p, |_| ControlFlow::Continue(()));
                crate::transfer::set_solve_threads(None);
                r
            };
            let (one, two) = (solve(1), solve(2));
            assert_eq!(one.iterations, two.iterations, "{linear:?}");
            assert_eq!(
                one.solution.to_vector(),
                two.solution.to_vector(),
                "{linear:?}"
            );
        }
    }

    #[test]
    fn the_iterative_and_the_direct_solve_reach_the_same_minimum() {
        let direct = solve(&problem(120, LinearSolver::Direct), |_| {
            ControlFlow::Continue(())
        });
        let iterative = solve(&problem(120, LinearSolver::Iterative), |_| {
            ControlFlow::Continue(())
        });
        assert!(iterative.linear_iterations > 0 && direct.linear_iterations == 0);
        assert_same_minimum(&iterative, &direct, 1e-6);
        assert!(iterative.solution.max_abs_cos_between_columns() < 1e-6);
    }

    #[test]
    fn the_block_sparse_factor_takes_the_dense_factors_steps_to_the_same_minimum() {
        use super::super::test_support::{constrained_problem, perturbed_guess};
        let p = constrained_problem(60);
        let x = perturbed_guess(&p);
        for newton in [false, true] {
            let structure = block_structure(&p, &x, 1.0);
            let scratch = &mut Scratch::default();
            let sparse = model_in(&p, &x, newton, structure.as_ref(), scratch);
            let full = model_in(&p, &x, newton, None, scratch);
            assert_eq!(sparse.newton.is_some(), newton);
            let g = sparse.gradient;
            let blocks = sparse.newton.unwrap_or(sparse.gauss_newton);
            let dense = full.newton.unwrap_or(full.gauss_newton);
            let (Hessian::Blocks(b), Hessian::Dense(h)) = (&blocks, &dense) else {
                panic!("the demo dog's pattern is sparse enough for blocks");
            };
            let scale = h.abs().max();
            assert!((b.to_dense() - h).abs().max() < 1e-12 * scale);
            if !newton {
                let c = tangent_constraints(&x);
                let sparse_step = damped_step(&blocks, &g, &c, 1e-3, &x).expect("definite");
                let dense_step = damped_step(&dense, &g, &c, 1e-3, &x).expect("definite");
                let rel = (&sparse_step - &dense_step).norm() / dense_step.norm();
                assert!(rel < 1e-8, "steps differ by {rel}");
            }
        }
        let sparse = solve(&problem(120, LinearSolver::Direct), |_| {
            ControlFlow::Continue(())
        });
        let dense = solve(&problem(120, LinearSolver::DirectDense), |_| {
            ControlFlow::Continue(())
        });
        assert_same_minimum(&sparse, &dense, 1e-9);
    }

    #[test]
    fn holding_the_unseen_dofs_reaches_the_same_minimum() {
        let mut p = problem(120, LinearSolver::Direct);
        // Without the tracked markers of the last limbs, their DOFs are seen only by
        // the priors.
        let keep = p.tracked.len() - 6;
        p.tracked.truncate(keep);
        let seen = p.seen_dofs();
        let unseen: Vec<usize> = (0..p.dofs()).filter(|&d| !seen[d]).collect();
        assert!(!unseen.is_empty(), "the fixture must leave DOFs unseen");
        let mut streamed = Vec::new();
        let held = solve(&p, |it| {
            streamed.push(it.solution.mean_pose.len());
            ControlFlow::Continue(())
        });
        p.settings.hold_unseen_dofs = false;
        let every = solve(&p, |_| ControlFlow::Continue(()));
        assert!(held.converged && every.converged);
        let rel = (held.terms.total - every.terms.total).abs() / every.terms.total;
        assert!(
            rel < 1e-6,
            "E {} vs {}",
            held.terms.total,
            every.terms.total
        );
        assert!(streamed.iter().all(|&n| n == p.dofs()));
        for &d in &unseen {
            assert_eq!(held.solution.mean_pose[d], p.mean_pose_b[d]);
            assert!(held.solution.coordinations.row(d).iter().all(|&f| f == 0.0));
            assert!((every.solution.mean_pose[d] - p.mean_pose_b[d]).abs() < 1e-4);
        }
        assert!(held.solution.max_abs_cos_between_columns() < 1e-6);
    }

    #[test]
    fn auto_takes_the_direct_solver_where_its_blocks_pay_or_the_problem_is_small() {
        let auto = LinearSolver::Auto;
        assert_eq!(auto.choose(704, false), LinearSolver::Direct);
        assert_eq!(auto.choose(4994, true), LinearSolver::Direct);
        assert_eq!(auto.choose(4994, false), LinearSolver::Iterative);
        assert_eq!(
            LinearSolver::Direct.choose(4994, false),
            LinearSolver::Direct
        );
        assert_eq!(
            LinearSolver::Iterative.choose(10, true),
            LinearSolver::Iterative
        );
        // The demo dog's skeleton: its blocks pay.
        let p = demo_problem(40);
        assert!(block_structure(&p, &initial_guess(&p), SPARSE_MAX_FLOP_RATIO).is_some());
    }

    #[test]
    fn coarse_to_fine_reaches_the_minimum_of_every_frame() {
        let mut p = problem(160, LinearSolver::Iterative);
        p.settings.coarse_frames = 0;
        let full = solve(&p, |_| ControlFlow::Continue(()));
        p.settings.coarse_frames = 50;
        let mut seen = Vec::new();
        let staged = solve(&p, |it| {
            seen.push(it.iteration);
            ControlFlow::Continue(())
        });
        assert_same_minimum(&staged, &full, 1e-6);
        assert_eq!(seen, (1..=staged.iterations).collect::<Vec<_>>());
        assert_eq!(staged.history.len(), staged.iterations + 1);
    }
}
