//! The objective E of ALGORITHM.md §5 and its Gauss–Newton normal equations.
//!
//! Structure exploited: ∂q(t)/∂x = [I, n_0(t) I, …, n_{L-1}(t) I], so the tracking
//! Hessian is Σ_t (ñ(t) ñ(t)ᵀ) ⊗ H_t with H_t = Σ_i w_i J_i(t)ᵀ J_i(t) (one d×d matrix
//! per frame, sparse along the skeleton), assembled with one matrix product, minus the
//! rank-3M correction for the per-marker means the residuals are centred on. The
//! unknowns never grow with clip length; frames are split across threads.

use super::kinematics::FrameKinematics;
use super::problem::{Coordinations, TransferProblem};
use super::sparse::{BlockSymmetric, Structure};
use glam::DVec3;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// The terms of E (each already weighted).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ObjectiveTerms {
    /// E, the sum of the terms below.
    pub total: f64,
    /// The marker-tracking term (centred residuals against the targets).
    pub track: f64,
    /// The pose-constraint term, w_pose Σ (q_d(t) − value)².
    pub pose: f64,
    /// The mean-pose prior, w_mean ‖v − v_B‖².
    pub mean: f64,
    /// The regulariser on F, w_reg ‖F‖².
    pub regularization: f64,
    /// The mean-shift analogy term (0 in the reference formulation).
    pub mean_shift: f64,
}

/// One Jacobian column: DOF, ∂x/∂q, and the rotation axis of a rotational DOF.
type Column = (usize, DVec3, Option<DVec3>);

/// Per-frame kinematics of the tracked markers.
#[derive(Default)]
struct FrameData {
    positions: Vec<DVec3>,
    /// The non-zero Jacobian columns (dof, ∂x/∂q_dof, axis) of every tracked marker,
    /// outermost first, one marker after the other (one allocation per frame).
    columns: Vec<Column>,
    /// Where each tracked marker's columns start in `columns`; one more entry at the
    /// end.
    starts: Vec<usize>,
}

impl FrameData {
    /// Tracked marker i's Jacobian columns.
    fn jacobian(&self, i: usize) -> &[Column] {
        &self.columns[self.starts[i]..self.starts[i + 1]]
    }
}

fn frame_data(
    problem: &TransferProblem,
    x: &Coordinations,
    t: usize,
    with_jacobian: bool,
    fk: &mut FrameKinematics,
) -> FrameData {
    let mut out = FrameData::default();
    fill_frame(problem, x, t, with_jacobian, fk, &mut out);
    out
}

/// Frame t's data into `out`, reusing its buffers.
fn fill_frame(
    problem: &TransferProblem,
    x: &Coordinations,
    t: usize,
    with_jacobian: bool,
    fk: &mut FrameKinematics,
    out: &mut FrameData,
) {
    let q = x.pose(&problem.eigenmotion, t);
    problem.kinematics.forward(q.as_slice(), fk);
    out.positions.clear();
    out.positions
        .extend(problem.tracked.iter().map(|m| fk.markers[m.marker]));
    out.columns.clear();
    out.starts.clear();
    if with_jacobian {
        let columns = &mut out.columns;
        for m in &problem.tracked {
            out.starts.push(columns.len());
            problem
                .kinematics
                .marker_jacobian(fk, m.marker, |d, v, w| columns.push((d, v, w)));
        }
        out.starts.push(columns.len());
    }
}

/// Frame data for all frames, computed on up to two threads.
fn all_frames(problem: &TransferProblem, x: &Coordinations, with_jacobian: bool) -> Vec<FrameData> {
    let mut out = Vec::new();
    frames_in(problem, x, 0..problem.frames(), with_jacobian, &mut out);
    out
}

/// Frame data for the frames of `range` into `out` (one entry a frame), computed on up
/// to two threads. The entries already in `out` lend their buffers: a model's
/// Jacobian columns are MBs a frame on a big rig, and allocating them afresh each
/// iteration cost more in page faults than computing them.
fn frames_in(
    problem: &TransferProblem,
    x: &Coordinations,
    range: std::ops::Range<usize>,
    with_jacobian: bool,
    out: &mut Vec<FrameData>,
) {
    out.resize_with(range.len(), FrameData::default);
    let fill = |frames: &mut [FrameData], first: usize| {
        let mut fk = FrameKinematics::default();
        for (i, f) in frames.iter_mut().enumerate() {
            fill_frame(problem, x, first + i, with_jacobian, &mut fk, f);
        }
    };
    if range.len() < 64 {
        fill(out, range.start);
        return;
    }
    let half = range.len() / 2;
    let (first, second) = out.split_at_mut(half);
    super::join(
        || fill(first, range.start),
        || fill(second, range.start + half),
    );
}

fn means(problem: &TransferProblem, frames: &[FrameData]) -> Vec<DVec3> {
    let k = frames.len().max(1) as f64;
    (0..problem.tracked.len())
        .map(|i| frames.iter().map(|f| f.positions[i]).sum::<DVec3>() / k)
        .collect()
}

fn target(problem: &TransferProblem, i: usize, t: usize) -> DVec3 {
    let m = &problem.tracked[i].target;
    DVec3::new(m[(0, t)], m[(1, t)], m[(2, t)])
}

fn regularization_terms(problem: &TransferProblem, x: &Coordinations) -> (f64, f64, f64) {
    let s = &problem.settings;
    let mean = s.w_mean * (&x.mean_pose - &problem.mean_pose_b).norm_squared();
    let reg: f64 = x
        .coordinations
        .row_iter()
        .enumerate()
        .map(|(r, row)| problem.reg_weight(r) * row.norm_squared())
        .sum();
    let mut pose = 0.0;
    for c in &problem.constraints {
        let q = x.pose(&problem.eigenmotion, c.frame);
        pose += s.w_pose
            * c.weight
            * c.values
                .iter()
                .map(|&(d, v)| (q[d] - v).powi(2))
                .sum::<f64>();
    }
    (pose, mean, reg)
}

fn mean_shift_term(problem: &TransferProblem, mu: &[DVec3]) -> f64 {
    let k = problem.frames() as f64;
    problem
        .tracked
        .iter()
        .zip(mu)
        .filter_map(|(m, x)| {
            m.mean_target
                .map(|t| m.weight * k * (*x - DVec3::from(t)).length_squared())
        })
        .sum::<f64>()
        * problem.settings.w_mean_shift
}

fn terms_from(
    problem: &TransferProblem,
    x: &Coordinations,
    frames: &[FrameData],
) -> ObjectiveTerms {
    let mu = means(problem, frames);
    let mut track = 0.0;
    for (t, f) in frames.iter().enumerate() {
        for (i, m) in problem.tracked.iter().enumerate() {
            track += m.weight * (f.positions[i] - mu[i] - target(problem, i, t)).length_squared();
        }
    }
    let (pose, mean, regularization) = regularization_terms(problem, x);
    let mean_shift = mean_shift_term(problem, &mu);
    ObjectiveTerms {
        total: track + pose + mean + regularization + mean_shift,
        track,
        pose,
        mean,
        regularization,
        mean_shift,
    }
}

/// E at `x` and the per-marker means over frames its residuals are centred on.
pub(super) fn terms_and_means(
    problem: &TransferProblem,
    x: &Coordinations,
) -> (ObjectiveTerms, Vec<DVec3>) {
    let frames = all_frames(problem, x, false);
    (terms_from(problem, x, &frames), means(problem, &frames))
}

/// E at `x`.
pub fn evaluate(problem: &TransferProblem, x: &Coordinations) -> ObjectiveTerms {
    let frames = all_frames(problem, x, false);
    terms_from(problem, x, &frames)
}

/// Gauss–Newton model at a point: E, H ≈ JᵀJ and g = Jᵀr (E = Σ r², so ∇E = 2g).
pub struct NormalEquations {
    /// E and its terms at the point.
    pub terms: ObjectiveTerms,
    /// The half-Hessian H (∇²E ≈ 2H), dense d(L+1) × d(L+1).
    pub hessian: DMatrix<f64>,
    /// The half-gradient g = Jᵀr (∇E = 2g).
    pub gradient: DVector<f64>,
}

/// ñ(t) = [1, n_0(t), …, n_{L-1}(t)].
pub(super) fn extended(problem: &TransferProblem, t: usize) -> Vec<f64> {
    std::iter::once(1.0)
        .chain(problem.eigenmotion.column(t).iter().copied())
        .collect()
}

/// The entries of H_t that can be non-zero: DOF pairs (a ≤ b) on one tracked marker's
/// chain. The pattern is the skeleton's, the same at every frame and iteration (a
/// marker's Jacobian columns come in the same order at every pose); on a branching
/// body it is a fraction of d² (the legs never meet the arms), so H_t is stored and
/// summed over frames in this compact form.
struct HessianPattern {
    /// (a, b) with a ≤ b, per compact slot.
    pairs: Vec<(usize, usize)>,
    /// Per tracked marker, the compact slot of each pair (k ≤ l) of its Jacobian
    /// columns, in the order `accumulate_frame_hessian` visits them.
    marker_slots: Vec<Vec<u32>>,
    /// Per tracked marker, the DOF of each of its Jacobian columns.
    marker_dofs: Vec<Vec<usize>>,
    /// Per tracked marker, where its Jacobian (3 numbers a column) starts in a frame's
    /// stacked Jacobians; one more entry at the end, their total length.
    marker_offsets: Vec<usize>,
}

impl HessianPattern {
    fn of(problem: &TransferProblem, frame: &FrameData) -> HessianPattern {
        let d = problem.dofs();
        let mut slot = vec![u32::MAX; d * d];
        let mut pairs = Vec::new();
        let mut marker_slots = Vec::with_capacity(problem.tracked.len());
        let mut marker_dofs = Vec::with_capacity(problem.tracked.len());
        for i in 0..problem.tracked.len() {
            let cols = frame.jacobian(i);
            let mut slots = Vec::with_capacity(cols.len() * (cols.len() + 1) / 2);
            for (k, &(a, _, _)) in cols.iter().enumerate() {
                for &(b, _, _) in &cols[k..] {
                    let (a, b) = (a.min(b), a.max(b));
                    if slot[a * d + b] == u32::MAX {
                        slot[a * d + b] = pairs.len() as u32;
                        pairs.push((a, b));
                    }
                    slots.push(slot[a * d + b]);
                }
            }
            marker_slots.push(slots);
            marker_dofs.push(cols.iter().map(|c| c.0).collect());
        }
        HessianPattern::new(pairs, marker_slots, marker_dofs)
    }

    fn new(
        pairs: Vec<(usize, usize)>,
        marker_slots: Vec<Vec<u32>>,
        marker_dofs: Vec<Vec<usize>>,
    ) -> HessianPattern {
        let mut marker_offsets = vec![0];
        for dofs in &marker_dofs {
            marker_offsets.push(marker_offsets.last().unwrap_or(&0) + 3 * dofs.len());
        }
        HessianPattern {
            pairs,
            marker_slots,
            marker_dofs,
            marker_offsets,
        }
    }

    /// The length of a frame's stacked marker Jacobians.
    fn jacobian_rows(&self) -> usize {
        self.marker_offsets.last().copied().unwrap_or(0)
    }
}

/// Per frame t of `range` (`frames` holds frames `first..`): b_t = Σ_i w_i J_iᵀ r_i
/// followed by the stacked marker Jacobians into `lin_out` (d + `jacobian_rows`
/// numbers a frame), and, on every `stride`-th frame, H_t into `h_out` (one compact
/// column of `pattern` a sampled frame; with `newton`, followed by the second-order
/// part in another). Their sums over frames weighted by ñ(t) are
/// products taken afterwards.
fn accumulate_frames(
    problem: &TransferProblem,
    (frames, first): (&[FrameData], usize),
    (range, stride): (std::ops::Range<usize>, usize),
    (mu, pattern): (&[DVec3], &HessianPattern),
    newton: bool,
    (h_out, lin_out): (&mut [f64], &mut [f64]),
) {
    let nnz = pattern.pairs.len();
    let rows = if newton { 2 * nnz } else { nnz };
    let d = problem.dofs();
    let lin = d + pattern.jacobian_rows();
    let start = range.start;
    let first_sample = start.div_ceil(stride);
    for t in range {
        let f = &frames[t - first];
        let mut h_t = (t % stride == 0).then(|| {
            let s = t / stride - first_sample;
            &mut h_out[s * rows..(s + 1) * rows]
        });
        let (b_t, jac_t) = lin_out[(t - start) * lin..(t - start + 1) * lin].split_at_mut(d);
        for (i, m) in problem.tracked.iter().enumerate() {
            let r = f.positions[i] - mu[i] - target(problem, i, t);
            let cols = f.jacobian(i);
            match h_t.as_deref_mut() {
                Some(h_t) => {
                    let (gauss_newton, second) = h_t.split_at_mut(nnz);
                    let h_t = (gauss_newton, newton.then_some(second));
                    // The mean-shift term's residual enters every frame's second
                    // derivative.
                    let r_second = match m.mean_target {
                        Some(target) if newton => {
                            r + (mu[i] - DVec3::from(target)) * problem.settings.w_mean_shift
                        }
                        _ => r,
                    };
                    let slots = &pattern.marker_slots[i];
                    let rs = (r, r_second);
                    accumulate_frame_hessian(h_t, b_t, slots, cols, rs, m.weight);
                }
                None => {
                    for &(da, ja, _) in cols {
                        b_t[da] += m.weight * ja.dot(r);
                    }
                }
            }
            let jac = &mut jac_t[pattern.marker_offsets[i]..pattern.marker_offsets[i + 1]];
            for (e, &(_, j, _)) in jac.chunks_exact_mut(3).zip(cols) {
                e.copy_from_slice(&[j.x, j.y, j.z]);
            }
        }
    }
}

/// Adds one marker's contribution to H_t and b_t: w JᵀJ, and with `second` the
/// second-order term w Σ_c r_c ∇²x_c into it (so that H_t + second is exact; the
/// centring correction has no second-order part because centred residuals sum to
/// zero). The two are kept apart so that a Newton model that is not positive definite
/// falls back to its Gauss–Newton part without being assembled again.
fn accumulate_frame_hessian(
    (h_t, mut second): (&mut [f64], Option<&mut [f64]>),
    b_t: &mut [f64],
    slots: &[u32],
    cols: &[Column],
    (r, r_second): (DVec3, DVec3),
    w: f64,
) {
    let mut slot = slots.iter();
    for (a, &(da, ja, axis)) in cols.iter().enumerate() {
        b_t[da] += w * ja.dot(r);
        let wja = w * ja;
        match (axis, second.as_deref_mut()) {
            // r · (ω_a × J_b) = J_b · (r × ω_a).
            (Some(om), Some(h2)) => {
                let wrc = w * r_second.cross(om);
                for (&(_, jb, _), &s) in cols[a..].iter().zip(slot.by_ref()) {
                    h_t[s as usize] += wja.dot(jb);
                    h2[s as usize] += wrc.dot(jb);
                }
            }
            _ => {
                for (&(_, jb, _), &s) in cols[a..].iter().zip(slot.by_ref()) {
                    h_t[s as usize] += wja.dot(jb);
                }
            }
        }
    }
}

/// The Gauss–Newton model: H = JᵀJ (positive semi-definite).
pub fn normal_equations(problem: &TransferProblem, x: &Coordinations) -> NormalEquations {
    model(problem, x, false)
}

/// The Gauss–Newton model (`newton` false) or the exact Newton model (`newton` true,
/// H = JᵀJ + Σ r ∇²r, possibly indefinite).
pub fn model(problem: &TransferProblem, x: &Coordinations, newton: bool) -> NormalEquations {
    let d = problem.dofs() * (problem.components() + 1);
    let a = assemble(problem, x, newton, &mut Scratch::default(), |_| {
        DMatrix::zeros(d, d)
    });
    NormalEquations {
        terms: a.terms,
        hessian: a.newton.unwrap_or(a.gauss_newton),
        gradient: a.gradient,
    }
}

/// Where a normal matrix is summed: `add_pair(i, j, v)` adds v to H[i, j] and H[j, i]
/// (once when i = j).
pub(super) trait SymmetricSink {
    /// H[i, j] += v and H[j, i] += v, once on the diagonal.
    fn add_pair(&mut self, i: usize, j: usize, v: f64);

    /// For DOFs r ≤ s and each block pair (a ≤ b) of `block_pairs`, the value v of
    /// `values` at H[a·d + r, b·d + s] and H[a·d + s, b·d + r] (one pair when a = b
    /// or r = s): one DOF pair's share of a Kronecker sum.
    fn add_kronecker(
        &mut self,
        d: usize,
        (r, s): (usize, usize),
        block_pairs: &[(usize, usize)],
        values: &[f64],
    ) {
        for (&(a, b), &v) in block_pairs.iter().zip(values) {
            self.add_pair(a * d + r, b * d + s, v);
            if a != b && r != s {
                self.add_pair(a * d + s, b * d + r, v);
            }
        }
    }

    /// H += w ḡᵀḡ for one marker: ḡ is 3 × (L+1)·|dofs|, its column (a, m) (at
    /// `3·(a·|dofs| + m)` in `gbar`) belonging to unknown a·d + dofs[m].
    fn add_marker_gram(&mut self, d: usize, dofs: &[usize], gbar: &[f64], w: f64) {
        let nd = dofs.len();
        let unknown = |c: usize| (c / nd) * d + dofs[c % nd];
        let columns = gbar.len() / 3;
        for n in 0..columns {
            let ea = &gbar[3 * n..3 * n + 3];
            let ga = unknown(n);
            self.add_pair(ga, ga, w * (ea[0] * ea[0] + ea[1] * ea[1] + ea[2] * ea[2]));
            for m in n + 1..columns {
                let eb = &gbar[3 * m..3 * m + 3];
                self.add_pair(
                    ga,
                    unknown(m),
                    w * (ea[0] * eb[0] + ea[1] * eb[1] + ea[2] * eb[2]),
                );
            }
        }
    }
}

impl SymmetricSink for DMatrix<f64> {
    fn add_pair(&mut self, i: usize, j: usize, v: f64) {
        self[(i, j)] += v;
        if i != j {
            self[(j, i)] += v;
        }
    }
}

impl SymmetricSink for BlockSymmetric {
    fn add_pair(&mut self, i: usize, j: usize, v: f64) {
        BlockSymmetric::add_pair(self, i, j, v);
    }

    fn add_kronecker(
        &mut self,
        _d: usize,
        dofs: (usize, usize),
        block_pairs: &[(usize, usize)],
        values: &[f64],
    ) {
        // Whichever DOF the block's rows belong to, entry (a, b) and (b, a) get v.
        let mut block = self.dof_block(dofs.0, dofs.1);
        for (&(a, b), &v) in block_pairs.iter().zip(values) {
            block[(a, b)] += v;
            if a != b {
                block[(b, a)] += v;
            }
        }
    }

    fn add_marker_gram(&mut self, _d: usize, dofs: &[usize], gbar: &[f64], w: f64) {
        let nd = dofs.len();
        let s = gbar.len() / (3 * nd.max(1));
        // G_m's columns (3 × (L+1), DOF dofs[m]'s columns of ḡ), once per marker.
        let columns: Vec<DVec3> = (0..nd)
            .flat_map(|m| {
                (0..s).map(move |a| {
                    let at = 3 * (a * nd + m);
                    DVec3::new(gbar[at], gbar[at + 1], gbar[at + 2])
                })
            })
            .collect();
        for m in 0..nd {
            for n in m..nd {
                // The block's rows belong to one of the two DOFs: G_rowsᵀ G_columns.
                let (r, c) = if m == n || self.rows_of(dofs[m], dofs[n]) == dofs[m] {
                    (m, n)
                } else {
                    (n, m)
                };
                // One DOF twice in a chain: both orders land in its diagonal block.
                let twice = m != n && dofs[m] == dofs[n];
                let mut block = self.dof_block(dofs[m], dofs[n]);
                let (gr, gc) = (&columns[r * s..(r + 1) * s], &columns[c * s..(c + 1) * s]);
                for (b, gcb) in gc.iter().enumerate() {
                    for (a, gra) in gr.iter().enumerate() {
                        let v = w * gra.dot(*gcb);
                        block[(a, b)] += v;
                        if twice {
                            block[(b, a)] += v;
                        }
                    }
                }
            }
        }
    }
}

/// The normal matrix in the storage the direct solver factors it in.
#[derive(Clone)]
pub(super) enum Hessian {
    /// d(L+1) × d(L+1).
    Dense(DMatrix<f64>),
    /// On the skeleton's blocks (`sparse`).
    Blocks(BlockSymmetric),
}

impl SymmetricSink for Hessian {
    fn add_pair(&mut self, i: usize, j: usize, v: f64) {
        match self {
            Hessian::Dense(m) => m.add_pair(i, j, v),
            Hessian::Blocks(m) => m.add_pair(i, j, v),
        }
    }

    fn add_kronecker(
        &mut self,
        d: usize,
        dofs: (usize, usize),
        block_pairs: &[(usize, usize)],
        values: &[f64],
    ) {
        match self {
            Hessian::Dense(m) => m.add_kronecker(d, dofs, block_pairs, values),
            Hessian::Blocks(m) => m.add_kronecker(d, dofs, block_pairs, values),
        }
    }

    fn add_marker_gram(&mut self, d: usize, dofs: &[usize], gbar: &[f64], w: f64) {
        match self {
            Hessian::Dense(m) => m.add_marker_gram(d, dofs, gbar, w),
            Hessian::Blocks(m) => m.add_marker_gram(d, dofs, gbar, w),
        }
    }
}

/// `model` with H on `structure`'s blocks (`block_structure`), or dense without one.
pub(super) fn model_in(
    problem: &TransferProblem,
    x: &Coordinations,
    newton: bool,
    structure: Option<&Structure>,
    scratch: &mut Scratch,
) -> Assembled<Hessian> {
    let n = problem.dofs() * (problem.components() + 1);
    assemble(problem, x, newton, scratch, |_| match structure {
        Some(s) => Hessian::Blocks(BlockSymmetric::zeros(s.clone())),
        None => Hessian::Dense(DMatrix::zeros(n, n)),
    })
}

/// The per-frame buffers of `assemble`, kept from one model to the next: on a big rig
/// they are tens of MB, and allocating them afresh each iteration cost more in page
/// faults than zeroing them (the 196-DOF finger rig: 2 × 22 MB a model, and 60 MB of
/// Jacobian columns).
#[derive(Default)]
pub(super) struct Scratch {
    h: Vec<f64>,
    lin: Vec<f64>,
    frames: Vec<FrameData>,
}

impl Scratch {
    fn zeroed(mut buffer: Vec<f64>, rows: usize, cols: usize) -> DMatrix<f64> {
        buffer.clear();
        buffer.resize(rows * cols, 0.0);
        DMatrix::from_vec(rows, cols, buffer)
    }

    /// A zero rows × cols matrix for the frames' compact H_t.
    fn zeroed_h(&mut self, rows: usize, cols: usize) -> DMatrix<f64> {
        Scratch::zeroed(std::mem::take(&mut self.h), rows, cols)
    }

    /// A zero rows × cols matrix for the frames' b_t and Jacobians.
    fn zeroed_lin(&mut self, rows: usize, cols: usize) -> DMatrix<f64> {
        Scratch::zeroed(std::mem::take(&mut self.lin), rows, cols)
    }

    /// Takes the buffers back for the next model.
    fn keep(&mut self, h: DMatrix<f64>, lin: DMatrix<f64>, frames: Vec<FrameData>) {
        self.h = h.data.into();
        self.lin = lin.data.into();
        self.frames = frames;
    }
}

/// Frames whose Jacobians a model holds at once: a longer clip is assembled chunk by
/// chunk, so that memory does not grow with it (30 000 frames of the README case
/// would hold 0.9 GB of Jacobian columns), and its H on a subsample (`assemble`).
const CHUNK_FRAMES: usize = 1200;

/// The skeleton's block structure of the normal matrix, when its factor takes under
/// `max_flop_ratio` of the dense factor's flops (the pattern is the skeleton's, the
/// same at every x and iteration, so a solve finds it once).
pub(super) fn block_structure(
    problem: &TransferProblem,
    x: &Coordinations,
    max_flop_ratio: f64,
) -> Option<Structure> {
    if problem.frames() == 0 {
        return None;
    }
    let f = frame_data(problem, x, 0, true, &mut FrameKinematics::default());
    let pattern = HessianPattern::of(problem, &f);
    Some(Structure::new(
        problem.dofs(),
        problem.components() + 1,
        &pattern.pairs,
    ))
    .filter(|s| s.flop_ratio() < max_flop_ratio)
}

/// E, H (summed into the storage `storage` makes for the problem's pattern) and g.
///
/// E and g use every frame. H uses every frame up to `CHUNK_FRAMES`; on a longer clip
/// it is estimated on a uniform subsample of at most `TransferSettings::hessian_frames`
/// frames, weighted to stand for all, as the iterative solver's is.
fn assemble<H: SymmetricSink + Clone>(
    problem: &TransferProblem,
    x: &Coordinations,
    newton: bool,
    scratch: &mut Scratch,
    storage: impl FnOnce(&HessianPattern) -> H,
) -> Assembled<H> {
    let l1 = problem.components() + 1;
    let k = problem.frames();
    let d = problem.dofs();
    let chunked = k > CHUNK_FRAMES;
    // One chunk: the frames' Jacobians come with their positions. Chunks: E and the
    // means need every frame's positions first.
    let (terms, mu, mut whole) = if chunked {
        let (terms, mu) = terms_and_means(problem, x);
        (terms, mu, None)
    } else {
        let mut frames = std::mem::take(&mut scratch.frames);
        frames_in(problem, x, 0..k, true, &mut frames);
        let (terms, mu) = (terms_from(problem, x, &frames), means(problem, &frames));
        (terms, mu, Some(frames))
    };
    let pattern = match whole.as_ref().and_then(|f| f.first()) {
        Some(f) => HessianPattern::of(problem, f),
        None if k > 0 => {
            let f = frame_data(problem, x, 0, true, &mut FrameKinematics::default());
            HessianPattern::of(problem, &f)
        }
        None => HessianPattern::new(
            Vec::new(),
            vec![Vec::new(); problem.tracked.len()],
            vec![Vec::new(); problem.tracked.len()],
        ),
    };
    let cap = problem.settings.hessian_frames;
    let stride = if chunked && cap > 0 {
        k.div_ceil(cap)
    } else {
        1
    };
    let samples = k.div_ceil(stride);
    let nnz = pattern.pairs.len();
    let lin = d + pattern.jacobian_rows();
    let pairs = block_pairs(l1);
    let h_scale = k as f64 / samples.max(1) as f64;
    let coeff = kronecker_coefficients(problem, l1);
    let h_coeff = if stride == 1 {
        coeff.clone()
    } else {
        DMatrix::from_fn(samples, pairs.len(), |s, c| {
            coeff[(s * stride, c)] * h_scale
        })
    };
    let mut lin_sums = DMatrix::<f64>::zeros(lin, l1);
    // With `newton`, rows nnz.. hold the second-order part.
    let rows = if newton { 2 * nnz } else { nnz };
    let mut h_blocks = DMatrix::<f64>::zeros(rows, pairs.len());
    let shared = (mu.as_slice(), &pattern);
    for c0 in (0..k).step_by(CHUNK_FRAMES) {
        let c1 = (c0 + CHUNK_FRAMES).min(k);
        let frames = match whole.take() {
            Some(f) => f,
            None => {
                let mut f = std::mem::take(&mut scratch.frames);
                frames_in(problem, x, c0..c1, true, &mut f);
                f
            }
        };
        let (s0, s1) = (c0.div_ceil(stride), c1.div_ceil(stride));
        // Per-frame H_t (as compact columns of an nnz × samples matrix) and b_t, J_t,
        // split over two threads.
        let mut h_frames = scratch.zeroed_h(rows, s1 - s0);
        let mut lin_frames = scratch.zeroed_lin(lin, c1 - c0);
        let mid = if c1 - c0 >= 64 {
            c0 + (c1 - c0) / 2
        } else {
            c1
        };
        let sm = mid.div_ceil(stride);
        let (h_first, h_second) = h_frames.as_mut_slice().split_at_mut((sm - s0) * rows);
        let (lin_first, lin_second) = lin_frames.as_mut_slice().split_at_mut((mid - c0) * lin);
        let chunk = (frames.as_slice(), c0);
        super::join(
            || {
                let range = (c0..mid, stride);
                accumulate_frames(problem, chunk, range, shared, newton, (h_first, lin_first))
            },
            || {
                let range = (mid..c1, stride);
                accumulate_frames(
                    problem,
                    chunk,
                    range,
                    shared,
                    newton,
                    (h_second, lin_second),
                )
            },
        );
        // Σ_t ñ(t)ᵀ ⊗ [b_t; J(t)]: the columns (0, a) of the coefficients are ñ_a(t).
        lin_sums.gemm(1.0, &lin_frames, &coeff.view((c0, 0), (c1 - c0, l1)), 1.0);
        parallel_product_add(&mut h_blocks, &h_frames, &h_coeff.rows(s0, s1 - s0));
        scratch.keep(h_frames, lin_frames, frames);
    }
    let mut gradient = DVector::<f64>::zeros(d * l1);
    for a in 0..l1 {
        gradient
            .rows_mut(a * d, d)
            .copy_from(&lin_sums.view((0, a), (d, 1)));
    }
    let mut hessian = storage(&pattern);
    kronecker_sum(problem, (&h_blocks, 0), &pattern, l1, &mut hessian);
    mean_corrections(
        problem,
        (&lin_sums, &pattern),
        &mu,
        &mut hessian,
        &mut gradient,
    );
    add_regularizers(problem, x, &mut hessian, &mut gradient);
    let newton_hessian = newton.then(|| {
        let mut h = hessian.clone();
        kronecker_sum(problem, (&h_blocks, nnz), &pattern, l1, &mut h);
        h
    });
    Assembled {
        terms,
        gauss_newton: hessian,
        newton: newton_hessian,
        gradient,
    }
}

/// E, the half-gradient g and the half-Hessian of a model: its Gauss–Newton part and,
/// for a Newton model, the exact one (the Gauss–Newton part plus Σ r ∇²r).
pub(super) struct Assembled<H> {
    pub terms: ObjectiveTerms,
    pub gauss_newton: H,
    pub newton: Option<H>,
    pub gradient: DVector<f64>,
}

/// The pairs (a ≤ b) of the blocks of [v, F], in the order of `kronecker_coefficients`.
fn block_pairs(l1: usize) -> Vec<(usize, usize)> {
    (0..l1).flat_map(|a| (a..l1).map(move |b| (a, b))).collect()
}

/// K × pairs: ñ_a(t) ñ_b(t) for each block pair; its first L+1 columns are ñ(t)ᵀ.
fn kronecker_coefficients(problem: &TransferProblem, l1: usize) -> DMatrix<f64> {
    let pairs = block_pairs(l1);
    let n = |a: usize, t: usize| {
        if a == 0 {
            1.0
        } else {
            problem.eigenmotion[(a - 1, t)]
        }
    };
    DMatrix::from_fn(problem.frames(), pairs.len(), |t, c| {
        let (a, b) = pairs[c];
        n(a, t) * n(b, t)
    })
}

/// Σ_t (ñ ñᵀ) ⊗ H_t into `hessian`, from its blocks: column c of `blocks`, from row
/// `first_row` on, is the compact Σ_t ñ_a ñ_b H_t of the c-th block pair (a, b).
fn kronecker_sum(
    problem: &TransferProblem,
    (blocks, first_row): (&DMatrix<f64>, usize),
    pattern: &HessianPattern,
    l1: usize,
    hessian: &mut impl SymmetricSink,
) {
    let d = problem.dofs();
    let pairs = block_pairs(l1);
    let mut values = vec![0.0; pairs.len()];
    // Each block Σ_t ñ_a ñ_b H_t is symmetric, as H_t is.
    for (p, &dofs) in pattern.pairs.iter().enumerate() {
        for (c, v) in values.iter_mut().enumerate() {
            *v = blocks[(first_row + p, c)];
        }
        hessian.add_kronecker(d, dofs, &pairs, &values);
    }
}

/// out += a · b, with the columns of b split over two threads when it pays.
fn parallel_product_add(
    out: &mut DMatrix<f64>,
    a: &DMatrix<f64>,
    b: &nalgebra::DMatrixView<'_, f64>,
) {
    let cols = b.ncols();
    if cols < 8 || super::solve_threads() < 2 {
        out.gemm(1.0, a, b, 1.0);
        return;
    }
    let mid = cols / 2;
    let (mut left, mut right) = out.columns_range_pair_mut(0..mid, mid..);
    super::join(
        || left.gemm(1.0, a, &b.columns(0, mid), 1.0),
        || right.gemm(1.0, a, &b.columns(mid, cols - mid), 1.0),
    );
}

/// The centring correction −K Σ w ḡᵀḡ and the mean-shift term's w_ms K Σ w ḡᵀḡ, with
/// ḡ_i = Σ_t ñ(t) ⊗ J_i(t) / K from its compact columns (the DOFs of marker i's chain
/// in every column block of [v, F]): the dense product of the stacked ḡ took more
/// flops than the Kronecker sum.
fn mean_corrections(
    problem: &TransferProblem,
    (lin_sums, pattern): (&DMatrix<f64>, &HessianPattern),
    mu: &[DVec3],
    h: &mut impl SymmetricSink,
    g: &mut DVector<f64>,
) {
    let k = problem.frames() as f64;
    let d = problem.dofs();
    let l1 = problem.components() + 1;
    let w_ms = problem.settings.w_mean_shift;
    let mut global = Vec::new();
    let mut gbar = Vec::new();
    for (i, m) in problem.tracked.iter().enumerate() {
        let dofs = &pattern.marker_dofs[i];
        let rows = d + pattern.marker_offsets[i]..d + pattern.marker_offsets[i + 1];
        global.clear();
        gbar.clear();
        for a in 0..l1 {
            global.extend(dofs.iter().map(|&r| a * d + r));
            gbar.extend(rows.clone().map(|row| lin_sums[(row, a)] / k));
        }
        let shifted = m.mean_target.filter(|_| w_ms > 0.0);
        if let Some(t) = shifted {
            let r = (mu[i] - DVec3::from(t)) * (w_ms * m.weight * k);
            for (&gi, e) in global.iter().zip(gbar.chunks_exact(3)) {
                g[gi] += e[0] * r.x + e[1] * r.y + e[2] * r.z;
            }
        }
        let weight = m.weight * k * if shifted.is_some() { w_ms - 1.0 } else { -1.0 };
        h.add_marker_gram(d, dofs, &gbar, weight);
    }
}

fn add_regularizers(
    problem: &TransferProblem,
    x: &Coordinations,
    h: &mut impl SymmetricSink,
    g: &mut DVector<f64>,
) {
    let s = &problem.settings;
    let d = problem.dofs();
    let l1 = problem.components() + 1;
    for r in 0..d {
        h.add_pair(r, r, s.w_mean);
        g[r] += s.w_mean * (x.mean_pose[r] - problem.mean_pose_b[r]);
    }
    for c in 0..l1 - 1 {
        for r in 0..d {
            let i = d * (c + 1) + r;
            h.add_pair(i, i, problem.reg_weight(r));
            g[i] += problem.reg_weight(r) * x.coordinations[(r, c)];
        }
    }
    for con in &problem.constraints {
        let n = extended(problem, con.frame);
        let q = x.pose(&problem.eigenmotion, con.frame);
        let w = s.w_pose * con.weight;
        for &(dof, value) in &con.values {
            let r = q[dof] - value;
            for (a, &na) in n.iter().enumerate() {
                g[a * d + dof] += w * na * r;
                for (b, &nb) in n.iter().enumerate().skip(a) {
                    h.add_pair(a * d + dof, b * d + dof, w * na * nb);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{constrained_problem, perturbed_guess};
    use super::*;

    fn demo_problem() -> TransferProblem {
        let mut p = constrained_problem(40);
        p.settings.w_mean_shift = 0.5;
        p
    }

    #[test]
    fn gradient_and_newton_hessian_match_finite_differences() {
        let p = demo_problem();
        let x = perturbed_guess(&p);
        let (d, l) = (p.dofs(), p.components());
        let ne = model(&p, &x, true);
        let base = x.to_vector();
        let e = |v: &DVector<f64>| evaluate(&p, &Coordinations::from_vector(v, d, l)).total;
        let grad_at =
            |v: &DVector<f64>| model(&p, &Coordinations::from_vector(v, d, l), true).gradient;
        let h = 1e-6;
        for i in (0..base.len()).step_by(base.len() / 23 + 1) {
            let mut vp = base.clone();
            vp[i] += h;
            let mut vm = base.clone();
            vm[i] -= h;
            let numeric = (e(&vp) - e(&vm)) / (2.0 * h);
            let analytic = 2.0 * ne.gradient[i];
            assert!(
                (numeric - analytic).abs() < 1e-5 * (1.0 + analytic.abs()),
                "∂E/∂x[{i}]: {numeric} vs {analytic}"
            );
        }
        for i in (0..base.len()).step_by(base.len() / 5 + 1) {
            let mut vp = base.clone();
            vp[i] += h;
            let mut vm = base.clone();
            vm[i] -= h;
            let column = (grad_at(&vp) - grad_at(&vm)) / (2.0 * h);
            let err = (&column - ne.hessian.column(i)).abs().max();
            assert!(
                err < 1e-4 * (1.0 + column.abs().max()),
                "Hessian column {i}: error {err}"
            );
        }
    }
}
