//! The transfer problem of paper §2.2 / ALGORITHM.md §5: unknown mean pose v and
//! coordinations F over B's body DOFs, `q_B'(t) = v + F n(t)` with n the DOF-space
//! eigenmotion of Q_A', and the objective's data.

use super::kinematics::BodyKinematics;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Weights and solver settings (ALGORITHM.md §5 defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TransferSettings {
    /// Weight of the pose-constraint term (ALGORITHM.md §5).
    pub w_pose: f64,
    /// Weight of the prior that keeps v near B's mean pose v_B.
    pub w_mean: f64,
    /// Weight of the regulariser ‖F‖² on the coordinations.
    pub w_reg: f64,
    /// Weight of the mean-shift analogy term, 0 for the reference formulation: B''s
    /// mean marker positions should move from B's as A''s move from A's,
    /// x̄_B',i ≈ x̄_B,i + sρ(x̄_A',j − x̄_A,j). The reference centres every marker, so
    /// a hunched old walk left the mean pose at B's (measured on the Bandai ground
    /// truth, four styles: mean marker error 0.050 h with 0, 0.027 h with 0.1, 0.028 h
    /// with 1; larger weights fight pose constraints in the dog demos).
    pub w_mean_shift: f64,
    /// Keep the columns of F mutually orthogonal (paper §2.2).
    pub orthogonal: bool,
    /// Safety net only; a run that reaches it reports `converged: false`.
    pub max_iterations: usize,
    /// Stop when an iteration lowers E by less than this share of E (ALGORITHM.md: 1e-8).
    pub relative_decrease_tolerance: f64,
    /// Stop when the projected gradient's norm is under this times 1 + E.
    pub gradient_tolerance: f64,
    /// Start from the linearised least-squares solution (default) or from F ≈ 0.
    pub linear_initial_guess: bool,
    /// How each Levenberg–Marquardt step is solved.
    #[serde(default)]
    pub linear_solver: LinearSolver,
    /// The iterative solver estimates the Hessian on a uniform subsample of the
    /// frames, weighted to stand for all: every `hessian_stride`-th frame (on clips of
    /// 100 frames or more), and at most `hessian_frames` frames (0: no cap). The direct
    /// solver uses every frame up to 1 200 and at most `hessian_frames` beyond
    /// (`objective::CHUNK_FRAMES`). E and its gradient always use every frame, so the
    /// minimum is the same.
    #[serde(default = "default_hessian_frames")]
    pub hessian_frames: usize,
    #[serde(default = "default_hessian_stride")]
    /// See `hessian_frames`.
    pub hessian_stride: usize,
    /// A clip longer than this is solved first on a uniform subsample of this many
    /// frames, then on every frame from that solution (0: always on every frame).
    #[serde(default = "default_coarse_frames")]
    pub coarse_frames: usize,
    /// Solve only for the DOFs that move a tracked marker or that a pose constraint
    /// fixes, holding the others at B's mean pose (`held`): the same minimum with
    /// fewer unknowns. Off: every DOF is an unknown, as in ALGORITHM.md §5.
    #[serde(default = "default_true")]
    pub hold_unseen_dofs: bool,
    /// F's regulariser per DOF from B's own motion: a DOF that moves less in B than
    /// the median DOF weighs up to this many times w_reg (1 or less: w_reg on every
    /// DOF, as ALGORITHM.md §5).
    #[serde(default)]
    pub reg_from_target: f64,
}

fn default_true() -> bool {
    true
}

fn default_coarse_frames() -> usize {
    TransferSettings::default().coarse_frames
}

fn default_hessian_frames() -> usize {
    TransferSettings::default().hessian_frames
}

fn default_hessian_stride() -> usize {
    TransferSettings::default().hessian_stride
}

/// The linear algebra of a step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LinearSolver {
    /// Direct where the normal matrix's blocks factor sparsely or the problem is
    /// small, iterative otherwise (`LinearSolver::choose`).
    #[default]
    Auto,
    /// Form the d(L+1)² normal matrix and factor it (Cholesky): exact steps, memory
    /// d²K. The factor works on the skeleton's block structure (`sparse`) where that
    /// saves flops, else dense.
    Direct,
    /// `Direct` with the dense factor always (cubic in the unknowns), as before the
    /// block-sparse factor.
    DirectDense,
    /// Matrix-free projected conjugate gradients preconditioned by the diagonal blocks
    /// (`operator`): memory bounded, linear in frames.
    Iterative,
}

impl LinearSolver {
    /// `Auto` takes the direct solver with a dense factor up to this many unknowns.
    /// Measured (bench, idle machine): on the demo cases (165–456 unknowns, stiff pose
    /// constraints) the iterative solver took 2–12× longer (dog-sneaky 2.1 → 26 s: a
    /// pose constraint couples every column of F, which block-diagonal preconditioning
    /// does not see).
    pub const AUTO_UNKNOWNS: usize = 1500;

    /// The solver a problem gets: `blocks_pay` says whether its normal matrix factors
    /// on the skeleton's blocks in a fraction of the dense flops (`sparse`). `Auto`
    /// takes the direct solver then, at any size and length: measured (`bench
    /// --scaling`, idle), 3 080 unknowns in 10.8 s against 94 s iterative, A' ×16
    /// (4 560 frames) in 7.8 s against 27.9 s. Otherwise the direct solver up to
    /// `AUTO_UNKNOWNS` and the iterative one beyond, whose memory stays linear.
    pub fn choose(self, unknowns: usize, blocks_pay: bool) -> LinearSolver {
        match self {
            LinearSolver::Auto if blocks_pay || unknowns <= Self::AUTO_UNKNOWNS => {
                LinearSolver::Direct
            }
            LinearSolver::Auto => LinearSolver::Iterative,
            chosen => chosen,
        }
    }
}

impl Default for TransferSettings {
    fn default() -> Self {
        TransferSettings {
            // ALGORITHM.md's reference is 100; with the mean-shift term a crouch at
            // frame 0 then held only to 0.17 rad (dog-sneaky) and a reared pose to
            // 0.13 rad (dog-march-pose); at 3000 they hold to 0.021 and 0.006 rad.
            w_pose: 3000.0,
            w_mean: 10.0,
            // ALGORITHM.md's reference is 1e-3. So weak a pull lets the orthogonality
            // of F be bought with large entries in DOFs no tracked marker sees, a flat
            // valley the solver crawls along: at 1e-3 two of nine evaluation solves hit
            // the 200-iteration cap (one needs 779) and human→dog takes 95–200
            // iterations; at 0.1 all converge in 10–55 (ground-truth error 0.0315 →
            // 0.0332 h).
            w_reg: 0.1,
            w_mean_shift: 0.1,
            orthogonal: true,
            max_iterations: 200,
            relative_decrease_tolerance: 1e-8,
            gradient_tolerance: 1e-8,
            linear_initial_guess: true,
            linear_solver: LinearSolver::default(),
            // Measured on the README case (285 frames): every 2nd frame 23 iterations
            // and 1.05 s, every frame 23 and 1.74 s, every 3rd 50 iterations. With A'
            // repeated 16 times, a cap of 150 frames (every 31st) did not converge in
            // 200 iterations: the sample must cover the motion's phases.
            hessian_frames: 1200,
            hessian_stride: 2,
            coarse_frames: 2400,
            hold_unseen_dofs: true,
            reg_from_target: 0.0,
        }
    }
}

/// One tracked marker: B's marker `marker` should move by `target` (3 × K, centred).
#[derive(Clone, Debug)]
pub struct TrackedMarker {
    /// B's marker (index into the body's markers).
    pub marker: usize,
    /// Weight of this marker's tracking residuals.
    pub weight: f64,
    /// Per frame, the centred displacement the marker should follow (3 × K, h).
    pub target: DMatrix<f64>,
    /// Desired mean position of the marker (travel frame / h) for the mean-shift term.
    pub mean_target: Option<[f64; 3]>,
}

/// A pose constraint in body-DOF terms.
#[derive(Clone, Debug, PartialEq)]
pub struct DofConstraint {
    /// The frame of n(t) it holds.
    pub frame: usize,
    /// Multiplies w_pose for this constraint.
    pub weight: f64,
    /// (body DOF index, value).
    pub values: Vec<(usize, f64)>,
}

/// Everything the solve needs: B's body, Q_A''s eigenmotion, the tracked markers'
/// targets, B's mean pose, pose constraints and settings.
#[derive(Clone, Debug)]
pub struct TransferProblem {
    /// B's body: DOFs, joints and markers, with the Jacobians the solver needs.
    pub kinematics: BodyKinematics,
    /// n(t): L × K eigenmotion of Q_A'.
    pub eigenmotion: DMatrix<f64>,
    /// The markers of B that follow their matched markers of A'.
    pub tracked: Vec<TrackedMarker>,
    /// B's mean pose v_B.
    pub mean_pose_b: DVector<f64>,
    /// Pose constraints, in body DOFs.
    pub constraints: Vec<DofConstraint>,
    /// Weights and solver settings.
    pub settings: TransferSettings,
    /// Per body DOF, the multiple of w_reg on its row of F (empty: 1 on every DOF).
    pub reg_scale: Vec<f64>,
}

impl TransferProblem {
    /// F's regulariser weight on DOF r's row.
    pub fn reg_weight(&self, r: usize) -> f64 {
        self.settings.w_reg * self.reg_scale.get(r).copied().unwrap_or(1.0)
    }
}

/// The unknowns: v (d) and F (d × L).
#[derive(Clone, Debug, PartialEq)]
pub struct Coordinations {
    /// v: the mean pose of B' (d body DOFs).
    pub mean_pose: DVector<f64>,
    /// F: d × L, column l is how B' moves along the l-th eigenmotion of A'.
    pub coordinations: DMatrix<f64>,
}

impl Coordinations {
    /// The body DOFs at frame t: `v + F n(t)` (paper eq. 1).
    pub fn pose(&self, eigenmotion: &DMatrix<f64>, t: usize) -> DVector<f64> {
        &self.mean_pose + &self.coordinations * eigenmotion.column(t)
    }

    /// All frames, d × K.
    pub fn motion(&self, eigenmotion: &DMatrix<f64>) -> DMatrix<f64> {
        let mut q = &self.coordinations * eigenmotion;
        for mut c in q.column_iter_mut() {
            c += &self.mean_pose;
        }
        q
    }

    /// Packs into one parameter vector: `[v; F[:,0]; …; F[:,L-1]]`.
    pub fn to_vector(&self) -> DVector<f64> {
        let d = self.mean_pose.len();
        let l = self.coordinations.ncols();
        let mut x = DVector::zeros(d * (l + 1));
        x.rows_mut(0, d).copy_from(&self.mean_pose);
        for c in 0..l {
            x.rows_mut(d * (c + 1), d)
                .copy_from(&self.coordinations.column(c));
        }
        x
    }

    /// Unpacks `to_vector`'s layout for d DOFs and L components.
    pub fn from_vector(x: &DVector<f64>, d: usize, l: usize) -> Coordinations {
        Coordinations {
            mean_pose: x.rows(0, d).into_owned(),
            coordinations: DMatrix::from_fn(d, l, |r, c| x[d * (c + 1) + r]),
        }
    }

    /// Largest |cos| between two columns of F (0 when fewer than two are non-zero).
    pub fn max_abs_cos_between_columns(&self) -> f64 {
        let f = &self.coordinations;
        let mut worst: f64 = 0.0;
        for a in 0..f.ncols() {
            for b in a + 1..f.ncols() {
                let (na, nb) = (f.column(a).norm(), f.column(b).norm());
                if na > 1e-12 && nb > 1e-12 {
                    worst = worst.max((f.column(a).dot(&f.column(b)) / (na * nb)).abs());
                }
            }
        }
        worst
    }
}

impl TransferProblem {
    /// d, the number of body DOFs.
    pub fn dofs(&self) -> usize {
        self.mean_pose_b.len()
    }

    /// L, the number of eigenmotion components.
    pub fn components(&self) -> usize {
        self.eigenmotion.nrows()
    }

    /// K, the number of frames of Q_A'.
    pub fn frames(&self) -> usize {
        self.eigenmotion.ncols()
    }

    /// d(L+1): the entries of v and F.
    pub fn unknowns(&self) -> usize {
        self.dofs() * (self.components() + 1)
    }

    /// The body DOFs the objective sees beyond its priors: those that move a tracked
    /// marker, and those a pose constraint fixes. Any other DOF d enters E only through
    /// w_mean (v_d − v_B,d)² + w_reg ‖F[d, :]‖², minimised by v_d = v_B,d and F[d, :] = 0,
    /// and rows of zeros leave FᵀF (the orthogonality of F) as it is.
    pub fn seen_dofs(&self) -> Vec<bool> {
        let mut seen = self
            .kinematics
            .dofs_moving(self.tracked.iter().map(|m| m.marker));
        for c in &self.constraints {
            for &(d, _) in &c.values {
                seen[d] = true;
            }
        }
        seen
    }

    /// The number of scalar residuals of E (tracking, pose constraints and priors).
    pub fn residual_count(&self) -> usize {
        3 * self.tracked.len() * self.frames()
            + self
                .constraints
                .iter()
                .map(|c| c.values.len())
                .sum::<usize>()
            + self.unknowns()
    }
}
