//! The Gauss–Newton / Newton model of E as an operator, for the iterative linear solver.
//!
//! The dense model (`objective::model`) forms the d(L+1) × d(L+1) normal matrix and the
//! solver factors it: O(K d² L²) to assemble and O(d³ L³) to factor, which is what made
//! finger-rich rigs take minutes. Here the Hessian is never formed. With
//! ∂q(t)/∂x = ñ(t)ᵀ ⊗ I, a product H·v is, per frame, u = V ñ(t) (V the d × (L+1)
//! reshaping of v), the markers' Jacobians applied to u and transposed back, and the
//! result spread over the blocks by ñ(t): O(K (m c + d L)) for m tracked markers on
//! chains of c DOFs. The centring of the residuals is a low-rank correction
//! (3m rows), the regularisers are diagonal, the pose constraints rank one per DOF.
//!
//! The linear system is solved by projected preconditioned conjugate gradients in the
//! tangent space of the orthogonality constraints (Gould, Hribar & Nocedal 2001),
//! preconditioned by the exact diagonal blocks of H, one d × d block per column of
//! [v, F]: the rows of n(t) are centred and mutually orthogonal, so if the per-frame
//! Hessian H_t were constant the off-diagonal blocks Σ_t ñ_a ñ_b H_t would vanish; they
//! only carry H_t's variation with the pose.
//!
//! The gradient is exact, over every frame. The Hessian may be estimated on a uniform
//! subsample of the frames (`hessian_frames`), weighted to stand for all of them: E and
//! its gradient still decide every step, so the minimum is the same, only the steps
//! are a little less Newton-like. That bounds memory and time per iteration on long
//! clips, since neither v nor F grows with the clip.

use super::kinematics::FrameKinematics;
use super::objective::{self, extended, ObjectiveTerms};
use super::problem::{Coordinations, TransferProblem};
use glam::DVec3;
use nalgebra::{DMatrix, DVector};

/// One Jacobian column of one marker at one Hessian frame.
#[derive(Clone, Copy, Debug)]
struct Col {
    dof: usize,
    j: DVec3,
    /// World axis of a rotational DOF (the Newton term needs it).
    axis: Option<DVec3>,
}

/// The marker Jacobians of one uniform subsample of the frames, flattened and packed
/// (the products stream through them: 16 bytes a column, axes only for Newton).
#[derive(Clone, Debug, Default)]
struct HessianFrames {
    /// ñ(t) per stored frame, (L+1) values each.
    ext: Vec<f64>,
    /// Per stored frame and tracked marker: the end of its columns.
    spans: Vec<u32>,
    dofs: Vec<u32>,
    jacobian: Vec<[f64; 3]>,
    /// World axis per column (zero for a translation), for the Newton term only.
    axes: Vec<[f64; 3]>,
    /// Per stored frame and tracked marker: the residual the Newton term weighs.
    r_second: Vec<DVec3>,
    count: usize,
}

/// H (Gauss–Newton or exact Newton) at a point, as an operator, with E and g.
pub struct OperatorModel {
    /// E and its terms at the point.
    pub terms: ObjectiveTerms,
    /// Half-gradient g = Jᵀr (∇E = 2g), exact over every frame.
    pub gradient: DVector<f64>,
    d: usize,
    l1: usize,
    newton: bool,
    /// Weight of a stored frame: K / stored frames.
    frame_weight: f64,
    frames: HessianFrames,
    weights: Vec<f64>,
    /// The centring correction's rows (subtracted) and the mean-shift rows (added).
    centring: DMatrix<f64>,
    shift: DMatrix<f64>,
    /// Diagonal regularisers (w_mean on v, w_reg on F).
    regular: DVector<f64>,
    /// Pose constraints: ñ at the frame and (dof, weight).
    pose: Vec<PoseRows>,
    /// Orthogonality curvature: (unknown i, unknown j, μ), added symmetrically.
    curvature: Vec<(usize, usize, f64)>,
    /// The diagonal blocks of H (on the preconditioner's frames), one d × d per
    /// column of [v, F].
    pub blocks: Vec<DMatrix<f64>>,
    /// H's diagonal, on the Hessian's frames (the damping scales by it).
    diagonal: DVector<f64>,
}

/// Frames the preconditioner's blocks are estimated on (a uniform subsample of the
/// Hessian's frames): a preconditioner need not be exact, and the blocks are the most
/// expensive part of a model (measured on the README case: 40 % of the solve when
/// taken over all 285 frames).
pub const PRECONDITIONER_FRAMES: usize = 64;

/// Builds the operator model, the Hessian on the frames the settings say
/// (`TransferSettings::hessian_stride`, `hessian_frames`).
pub fn model(problem: &TransferProblem, x: &Coordinations, newton: bool) -> OperatorModel {
    let s = &problem.settings;
    let k = problem.frames();
    let mut stride = if k >= 100 { s.hessian_stride.max(1) } else { 1 };
    if s.hessian_frames > 0 {
        stride = stride.max(k.div_ceil(s.hessian_frames));
    }
    model_with(problem, x, newton, stride, PRECONDITIONER_FRAMES)
}

/// `model` with the Hessian on every `stride`-th frame and the preconditioner's frame
/// cap given (0: every Hessian frame, so the blocks are exactly H's diagonal blocks).
pub fn model_with(
    problem: &TransferProblem,
    x: &Coordinations,
    newton: bool,
    stride: usize,
    preconditioner_frames: usize,
) -> OperatorModel {
    let d = problem.dofs();
    let l1 = problem.components() + 1;
    let p = d * l1;
    let k = problem.frames();
    let m = problem.tracked.len();
    let (terms, mu) = objective::terms_and_means(problem, x);
    let stride = stride.max(1);
    let stored = k.div_ceil(stride);
    let frame_weight = k as f64 / stored.max(1) as f64;
    let pre_stride = if preconditioner_frames == 0 || stored <= preconditioner_frames {
        stride
    } else {
        stride * stored.div_ceil(preconditioner_frames)
    };
    let sampling = Sampling {
        stride,
        frame_weight,
        pre_stride,
        pre_weight: k as f64 / k.div_ceil(pre_stride).max(1) as f64,
    };
    let parts: Vec<Partial> = if k >= 64 {
        let mid = k.div_ceil(2);
        let mu = &mu;
        let (a, b) = super::join(
            || accumulate(problem, x, 0..mid, sampling, mu, newton),
            || accumulate(problem, x, mid..k, sampling, mu, newton),
        );
        vec![a, b]
    } else {
        vec![accumulate(problem, x, 0..k, sampling, &mu, newton)]
    };
    let mut gradient = DVector::<f64>::zeros(p);
    let mut frames = HessianFrames::default();
    let mut blocks = vec![DMatrix::<f64>::zeros(d, d); l1];
    let mut mean_jac = vec![DMatrix::<f64>::zeros(3, p); m];
    let mut mean_jac_pre = vec![DMatrix::<f64>::zeros(3, p); m];
    let mut diagonal = DVector::<f64>::zeros(p);
    for part in parts {
        diagonal += part.diagonal;
        gradient += part.gradient;
        let offset = frames.dofs.len() as u32;
        frames
            .spans
            .extend(part.frames.spans.iter().map(|e| e + offset));
        frames.dofs.extend(part.frames.dofs);
        frames.jacobian.extend(part.frames.jacobian);
        frames.axes.extend(part.frames.axes);
        frames.ext.extend(part.frames.ext);
        frames.r_second.extend(part.frames.r_second);
        frames.count += part.frames.count;
        for (b, pb) in blocks.iter_mut().zip(part.blocks) {
            *b += pb;
        }
        for (a, pa) in mean_jac.iter_mut().zip(part.mean_jac) {
            *a += pa;
        }
        for (a, pa) in mean_jac_pre.iter_mut().zip(part.mean_jac_pre) {
            *a += pa;
        }
    }
    // Blocks were filled on their upper triangle only.
    for b in &mut blocks {
        for r in 0..d {
            for c in 0..r {
                b[(r, c)] = b[(c, r)];
            }
        }
    }
    let k_eff = frame_weight * frames.count as f64;
    let w_ms = problem.settings.w_mean_shift;
    let mut centring = DMatrix::<f64>::zeros(3 * m, p);
    let mut centring_pre = DMatrix::<f64>::zeros(3 * m, p);
    let mut shift = DMatrix::<f64>::zeros(if w_ms > 0.0 { 3 * m } else { 0 }, p);
    let mut shift_pre = shift.clone();
    let k_pre = sampling.pre_weight * k.div_ceil(pre_stride) as f64;
    for (i, tm) in problem.tracked.iter().enumerate() {
        let gbar = &mean_jac[i] / k_eff.max(1e-300);
        let gbar_pre = &mean_jac_pre[i] / k_pre.max(1e-300);
        centring
            .rows_mut(3 * i, 3)
            .copy_from(&(&gbar * (tm.weight * k_eff).sqrt()));
        centring_pre
            .rows_mut(3 * i, 3)
            .copy_from(&(&gbar_pre * (tm.weight * k_pre).sqrt()));
        if let (Some(_), true) = (tm.mean_target, w_ms > 0.0) {
            let scale = (w_ms * tm.weight * k as f64).sqrt();
            shift.rows_mut(3 * i, 3).copy_from(&(&gbar * scale));
            shift_pre.rows_mut(3 * i, 3).copy_from(&(&gbar_pre * scale));
        }
    }
    // The blocks are centred on their own frames' means, so that each stays a sum of
    // squares (positive semi-definite) however few frames it is estimated on.
    // (Owned copies: nalgebra multiplies views column by column, owned matrices with
    // a blocked kernel, 10× faster here.)
    for (a, block) in blocks.iter_mut().enumerate() {
        let rows = centring_pre.columns(a * d, d).clone_owned();
        block.gemm(-1.0, &rows.transpose(), &rows, 1.0);
        if shift_pre.nrows() > 0 {
            let rows = shift_pre.columns(a * d, d).clone_owned();
            block.gemm(1.0, &rows.transpose(), &rows, 1.0);
        }
    }
    for i in 0..p {
        diagonal[i] -= centring.column(i).norm_squared();
        if shift.nrows() > 0 {
            diagonal[i] += shift.column(i).norm_squared();
        }
    }
    let s = &problem.settings;
    let mut regular = DVector::<f64>::zeros(p);
    for r in 0..d {
        regular[r] = s.w_mean;
        gradient[r] += s.w_mean * (x.mean_pose[r] - problem.mean_pose_b[r]);
    }
    for c in 0..l1 - 1 {
        for r in 0..d {
            regular[d * (c + 1) + r] = problem.reg_weight(r);
            gradient[d * (c + 1) + r] += problem.reg_weight(r) * x.coordinations[(r, c)];
        }
    }
    for (a, block) in blocks.iter_mut().enumerate() {
        for r in 0..d {
            block[(r, r)] += regular[a * d + r];
        }
    }
    diagonal += &regular;
    let mut pose = Vec::new();
    for con in &problem.constraints {
        let n = extended(problem, con.frame);
        let q = x.pose(&problem.eigenmotion, con.frame);
        let w = s.w_pose * con.weight;
        let mut dofs = Vec::new();
        for &(dof, value) in &con.values {
            let r = q[dof] - value;
            for (a, &na) in n.iter().enumerate() {
                gradient[a * d + dof] += w * na * r;
                blocks[a][(dof, dof)] += w * na * na;
                diagonal[a * d + dof] += w * na * na;
            }
            dofs.push((dof, w));
        }
        pose.push((n, dofs));
    }
    OperatorModel {
        terms,
        gradient,
        d,
        l1,
        newton,
        frame_weight,
        frames,
        weights: problem.tracked.iter().map(|t| t.weight).collect(),
        centring,
        shift,
        regular,
        pose,
        curvature: Vec::new(),
        blocks,
        diagonal,
    }
}

/// One pose constraint's rows: ñ at its frame and (DOF, weight) per constrained DOF.
type PoseRows = (Vec<f64>, Vec<(usize, f64)>);

/// Which frames each part of the model is estimated on, and what each stands for.
#[derive(Clone, Copy, Debug)]
struct Sampling {
    /// Every `stride`-th frame is stored for the Hessian, standing for `frame_weight`.
    stride: usize,
    frame_weight: f64,
    /// Every `pre_stride`-th frame goes into the preconditioner's blocks.
    pre_stride: usize,
    pre_weight: f64,
}

/// What one thread accumulates over its frames.
struct Partial {
    gradient: DVector<f64>,
    frames: HessianFrames,
    blocks: Vec<DMatrix<f64>>,
    /// Σ over the stored frames and over the preconditioner's frames (weighted) of
    /// ñ(t) ⊗ J_i(t).
    mean_jac: Vec<DMatrix<f64>>,
    mean_jac_pre: Vec<DMatrix<f64>>,
    diagonal: DVector<f64>,
}

fn accumulate(
    problem: &TransferProblem,
    x: &Coordinations,
    range: std::ops::Range<usize>,
    sampling: Sampling,
    mu: &[DVec3],
    newton: bool,
) -> Partial {
    let Sampling {
        stride,
        frame_weight,
        pre_stride,
        pre_weight,
    } = sampling;
    let d = problem.dofs();
    let l1 = problem.components() + 1;
    let p = d * l1;
    let mut gradient = DVector::<f64>::zeros(p);
    let mut frames = HessianFrames::default();
    let mut blocks = vec![DMatrix::<f64>::zeros(d, d); l1];
    let mut mean_jac = vec![DMatrix::<f64>::zeros(3, p); problem.tracked.len()];
    let mut mean_jac_pre = mean_jac.clone();
    let mut diagonal = DVector::<f64>::zeros(p);
    let mut fk = FrameKinematics::default();
    let mut b_t = vec![0.0; d];
    let mut cols: Vec<Col> = Vec::with_capacity(64);
    let w_ms = problem.settings.w_mean_shift;
    for t in range {
        let q = x.pose(&problem.eigenmotion, t);
        problem.kinematics.forward(q.as_slice(), &mut fk);
        let n = extended(problem, t);
        let store = t % stride == 0;
        let pre = t % pre_stride == 0;
        b_t.iter_mut().for_each(|v| *v = 0.0);
        for (i, tm) in problem.tracked.iter().enumerate() {
            let target = DVec3::new(tm.target[(0, t)], tm.target[(1, t)], tm.target[(2, t)]);
            let r = fk.markers[tm.marker] - mu[i] - target;
            cols.clear();
            problem
                .kinematics
                .marker_jacobian(&fk, tm.marker, |dof, j, axis| {
                    cols.push(Col { dof, j, axis })
                });
            // The mean-shift term's gradient, Σ_t ñ(t) ⊗ J_i(t)ᵀ w w_ms (μ_i − x̄_i*), rides
            // on the same per-frame sum, exact over every frame.
            let r_grad = match tm.mean_target {
                Some(target) if w_ms > 0.0 => r + (mu[i] - DVec3::from(target)) * w_ms,
                _ => r,
            };
            for c in &cols {
                b_t[c.dof] += tm.weight * c.j.dot(r_grad);
            }
            if !store {
                continue;
            }
            let r_second = match tm.mean_target {
                Some(target) if newton => r + (mu[i] - DVec3::from(target)) * w_ms,
                _ => r,
            };
            let s = frame_weight * tm.weight;
            for ca in &cols {
                let second = ca
                    .axis
                    .filter(|_| newton)
                    .map_or(0.0, |om| ca.j.dot(r_second.cross(om)));
                let v = s * (ca.j.length_squared() + second);
                for (b, &nb) in n.iter().enumerate() {
                    diagonal[b * d + ca.dof] += nb * nb * v;
                }
            }
            if pre {
                let n2: Vec<f64> = n.iter().map(|v| v * v * pre_weight * tm.weight).collect();
                for (a, ca) in cols.iter().enumerate() {
                    let r_cross = ca.axis.filter(|_| newton).map(|om| r_second.cross(om));
                    for cb in &cols[a..] {
                        let second = r_cross.map_or(0.0, |rc| cb.j.dot(rc));
                        let v = ca.j.dot(cb.j) + second;
                        let (lo, hi) = (ca.dof.min(cb.dof), ca.dof.max(cb.dof));
                        for (block, &w) in blocks.iter_mut().zip(&n2) {
                            block[(lo, hi)] += w * v;
                        }
                    }
                }
                add_mean_jacobian(&mut mean_jac_pre[i], &n, &cols, d, pre_weight);
            }
            add_mean_jacobian(&mut mean_jac[i], &n, &cols, d, frame_weight);
            for c in &cols {
                frames.dofs.push(c.dof as u32);
                frames.jacobian.push(c.j.to_array());
                if newton {
                    frames.axes.push(c.axis.unwrap_or(DVec3::ZERO).to_array());
                }
            }
            frames.spans.push(frames.dofs.len() as u32);
            frames.r_second.push(r_second);
        }
        for (a, &na) in n.iter().enumerate() {
            for dof in 0..d {
                gradient[a * d + dof] += na * b_t[dof];
            }
        }
        if store {
            frames.ext.extend_from_slice(&n);
            frames.count += 1;
        }
    }
    Partial {
        gradient,
        frames,
        blocks,
        mean_jac,
        mean_jac_pre,
        diagonal,
    }
}

/// Adds weight · ñ ⊗ J (one marker's columns) to a 3 × d(L+1) mean Jacobian.
fn add_mean_jacobian(mj: &mut DMatrix<f64>, n: &[f64], cols: &[Col], d: usize, weight: f64) {
    for (a, &na) in n.iter().enumerate() {
        for c in cols {
            let v = c.j * (na * weight);
            let col = a * d + c.dof;
            mj[(0, col)] += v.x;
            mj[(1, col)] += v.y;
            mj[(2, col)] += v.z;
        }
    }
}

impl OperatorModel {
    /// d(L+1), the length of a step.
    pub fn unknowns(&self) -> usize {
        self.d * self.l1
    }

    /// Adds Σ_k μ_k ∇²c_k, the orthogonality constraints' curvature (see the solver).
    pub fn add_curvature(&mut self, entries: Vec<(usize, usize, f64)>) {
        self.curvature = entries;
    }

    /// Unknowns, stored frames, tracked markers and Jacobian columns (for traces).
    pub fn shape(&self) -> String {
        format!(
            "{} unknowns, {} frames, {} markers, {} columns",
            self.unknowns(),
            self.frames.count,
            self.weights.len(),
            self.frames.dofs.len()
        )
    }

    /// The diagonal of H.
    pub fn diagonal(&self) -> &DVector<f64> {
        &self.diagonal
    }

    /// H · v.
    pub fn apply(&self, v: &DVector<f64>) -> DVector<f64> {
        let (d, l1) = (self.d, self.l1);
        let m = self.weights.len();
        let count = self.frames.count;
        let vs = v.as_slice();
        let work = |range: std::ops::Range<usize>| {
            let mut out = vec![0.0; d * l1];
            let mut u = vec![0.0; d];
            let mut z = vec![0.0; d];
            let mut suffix: Vec<DVec3> = Vec::with_capacity(64);
            for f in range {
                let n = &self.frames.ext[f * l1..(f + 1) * l1];
                // u = V ñ(t), block by block over contiguous slices.
                u.copy_from_slice(&vs[..d]);
                for (a, &na) in n.iter().enumerate().skip(1) {
                    for (ur, vr) in u.iter_mut().zip(&vs[a * d..(a + 1) * d]) {
                        *ur += na * vr;
                    }
                }
                z.iter_mut().for_each(|x| *x = 0.0);
                let mut start = if f == 0 {
                    0
                } else {
                    self.frames.spans[f * m - 1] as usize
                };
                for i in 0..m {
                    let span = f * m + i;
                    let end = self.frames.spans[span] as usize;
                    let dofs = &self.frames.dofs[start..end];
                    let jac = &self.frames.jacobian[start..end];
                    let w = self.weights[i] * self.frame_weight;
                    let mut y = [0.0; 3];
                    for (&dof, j) in dofs.iter().zip(jac) {
                        let ud = u[dof as usize];
                        y[0] += j[0] * ud;
                        y[1] += j[1] * ud;
                        y[2] += j[2] * ud;
                    }
                    if self.newton {
                        // (S u)_a = (r × ω_a)·Σ_{b≥a} J_b u_b + J_a·Σ_{b<a} (r × ω_b) u_b.
                        let axes = &self.frames.axes[start..end];
                        let r = self.frames.r_second[span];
                        suffix.clear();
                        suffix.resize(dofs.len() + 1, DVec3::ZERO);
                        for a in (0..dofs.len()).rev() {
                            suffix[a] = suffix[a + 1] + DVec3::from(jac[a]) * u[dofs[a] as usize];
                        }
                        let y = DVec3::from(y);
                        let mut prefix = DVec3::ZERO;
                        for a in 0..dofs.len() {
                            let j = DVec3::from(jac[a]);
                            let rc = r.cross(DVec3::from(axes[a]));
                            let dof = dofs[a] as usize;
                            z[dof] += w * (j.dot(y) + rc.dot(suffix[a]) + j.dot(prefix));
                            prefix += rc * u[dof];
                        }
                    } else {
                        let y = [w * y[0], w * y[1], w * y[2]];
                        for (&dof, j) in dofs.iter().zip(jac) {
                            z[dof as usize] += j[0] * y[0] + j[1] * y[1] + j[2] * y[2];
                        }
                    }
                    start = end;
                }
                for a in 0..l1 {
                    let na = n[a];
                    let o = &mut out[a * d..(a + 1) * d];
                    for (oi, zi) in o.iter_mut().zip(&z) {
                        *oi += na * zi;
                    }
                }
            }
            out
        };
        let mut out = if count >= 64 && d * l1 * count > 200_000 {
            let mid = count / 2;
            let (a, b) = super::join(|| work(0..mid), || work(mid..count));
            DVector::from_iterator(d * l1, a.iter().zip(&b).map(|(x, y)| x + y))
        } else {
            DVector::from_vec(work(0..count))
        };
        if self.centring.nrows() > 0 {
            out -= self.centring.tr_mul(&(&self.centring * v));
        }
        if self.shift.nrows() > 0 {
            out += self.shift.tr_mul(&(&self.shift * v));
        }
        out += self.regular.component_mul(v);
        for (n, dofs) in &self.pose {
            for &(dof, w) in dofs {
                let q: f64 = (0..l1).map(|a| n[a] * v[a * d + dof]).sum();
                for a in 0..l1 {
                    out[a * d + dof] += w * n[a] * q;
                }
            }
        }
        for &(i, j, mu) in &self.curvature {
            out[i] += mu * v[j];
            out[j] += mu * v[i];
        }
        out
    }
}

/// One damped block of the preconditioner: a Cholesky factor, or (where the block
/// is not positive definite, as the exact Newton blocks may be) its damped diagonal.
enum Block {
    Factor(nalgebra::Cholesky<f64, nalgebra::Dyn>),
    Diagonal(DVector<f64>),
}

/// The block-diagonal preconditioner M of (H + λD), with the projection onto the
/// tangent space of the constraints C in the M metric.
pub struct Preconditioner {
    d: usize,
    blocks: Vec<Block>,
    /// W = M⁻¹Cᵀ and the factor of S = C M⁻¹ Cᵀ.
    w: DMatrix<f64>,
    s: Option<nalgebra::Cholesky<f64, nalgebra::Dyn>>,
}

impl Preconditioner {
    /// The block-diagonal preconditioner of `model` damped by `damping`, with the
    /// constraint rows `c` eliminated; `None` when a block is not positive definite.
    pub fn new(
        model: &OperatorModel,
        damping: &DVector<f64>,
        c: &DMatrix<f64>,
    ) -> Option<Preconditioner> {
        let d = model.d;
        let blocks = model
            .blocks
            .iter()
            .enumerate()
            .map(|(a, b)| {
                let mut m = b.clone();
                for r in 0..d {
                    m[(r, r)] += damping[a * d + r];
                }
                let diag = DVector::from_fn(d, |r, _| m[(r, r)].abs().max(1e-12));
                match m.cholesky() {
                    Some(f) => Block::Factor(f),
                    None => Block::Diagonal(diag),
                }
            })
            .collect();
        let mut pre = Preconditioner {
            d,
            blocks,
            w: DMatrix::zeros(0, 0),
            s: None,
        };
        if c.nrows() > 0 {
            let mut w = DMatrix::zeros(c.ncols(), c.nrows());
            for k in 0..c.nrows() {
                let col = pre.solve(&c.row(k).transpose());
                w.set_column(k, &col);
            }
            let mut s = c * &w;
            let ridge = 1e-12 * (0..s.nrows()).map(|i| s[(i, i)]).fold(0.0f64, f64::max);
            for i in 0..s.nrows() {
                s[(i, i)] += ridge.max(1e-300);
            }
            pre.s = Some(s.cholesky()?);
            pre.w = w;
        }
        Some(pre)
    }

    /// M⁻¹ r, block by block.
    fn solve(&self, r: &DVector<f64>) -> DVector<f64> {
        let d = self.d;
        let mut out = DVector::zeros(r.len());
        for (a, b) in self.blocks.iter().enumerate() {
            let part = r.rows(a * d, d).into_owned();
            let solved = match b {
                Block::Factor(f) => f.solve(&part),
                Block::Diagonal(diag) => part.component_div(diag),
            };
            out.rows_mut(a * d, d).copy_from(&solved);
        }
        out
    }

    /// The projected preconditioner P r = M⁻¹(r − Cᵀμ), μ = S⁻¹ C M⁻¹ r, which lies in
    /// null(C). `r` is replaced by r − Cᵀμ: the same projection, but the residual stays
    /// small as it converges to Cᵀλ, so that P r is not the difference of two large
    /// nearly equal vectors (Gould, Hribar & Nocedal's residual update; without it the
    /// iterates drift out of null(C)).
    fn project(&self, r: &mut DVector<f64>, c: &DMatrix<f64>) -> DVector<f64> {
        let y = self.solve(r);
        match &self.s {
            Some(s) => {
                let mu = s.solve(&(c * &y));
                *r -= c.tr_mul(&mu);
                &y - &self.w * mu
            }
            None => y,
        }
    }

    /// The M-metric least change W S⁻¹ v that moves C δ by v (the second-order
    /// correction of the constraints).
    pub fn correction(&self, v: &DVector<f64>) -> Option<DVector<f64>> {
        self.s.as_ref().map(|s| &self.w * s.solve(v))
    }
}

/// Why the conjugate gradients stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CgOutcome {
    /// CG iterations taken.
    pub iterations: usize,
    /// The final residual relative to the right-hand side (M⁻¹ norm).
    pub relative_residual: f64,
}

/// Solves (H + λD) δ = −g with δ in null(C) by projected preconditioned CG. `None`
/// when the operator shows non-positive curvature in the tangent space (the Newton
/// model is indefinite there: the caller falls back to Gauss–Newton).
pub fn solve(
    model: &OperatorModel,
    damping: &DVector<f64>,
    c: &DMatrix<f64>,
    pre: &Preconditioner,
    tolerance: f64,
    max_iterations: usize,
) -> Option<(DVector<f64>, CgOutcome)> {
    let apply = |v: &DVector<f64>| model.apply(v) + damping.component_mul(v);
    let mut x = DVector::zeros(model.unknowns());
    let mut r = model.gradient.clone();
    let mut z = pre.project(&mut r, c);
    let mut p = -&z;
    let mut rz = r.dot(&z);
    let rz0 = rz.abs().max(1e-300);
    let mut iterations = 0;
    while iterations < max_iterations && rz > tolerance * tolerance * rz0 {
        let q = apply(&p);
        let pq = p.dot(&q);
        if pq.is_nan() || pq <= 0.0 {
            return None;
        }
        let alpha = rz / pq;
        x.axpy(alpha, &p, 1.0);
        r.axpy(alpha, &q, 1.0);
        z = pre.project(&mut r, c);
        let rz_new = r.dot(&z);
        let beta = rz_new / rz;
        p = &p * beta - &z;
        rz = rz_new;
        iterations += 1;
    }
    // Rounding leaves x a little outside null(C): remove it in the M metric.
    if let Some(fix) = pre.correction(&(c * &x)) {
        x -= fix;
    }
    Some((
        x,
        CgOutcome {
            iterations,
            relative_residual: (rz.max(0.0) / rz0).sqrt(),
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{constrained_problem, perturbed_guess};
    use super::*;

    fn demo_problem() -> TransferProblem {
        constrained_problem(80)
    }

    #[test]
    fn the_operator_is_the_dense_hessian_and_its_blocks_are_its_diagonal_blocks() {
        let p = demo_problem();
        let x = perturbed_guess(&p);
        for newton in [false, true] {
            let dense = objective::model(&p, &x, newton);
            let op = model_with(&p, &x, newton, 1, 0);
            let scale = dense.hessian.abs().max();
            assert!((&dense.gradient - &op.gradient).abs().max() < 1e-9 * (1.0 + scale));
            let n = op.unknowns();
            for i in (0..n).step_by(n / 37 + 1) {
                let e = DVector::from_fn(n, |r, _| if r == i { 1.0 } else { 0.0 });
                let err = (op.apply(&e) - dense.hessian.column(i)).abs().max();
                assert!(
                    err < 1e-9 * scale,
                    "newton {newton}, column {i}: error {err}"
                );
            }
            let d = p.dofs();
            for (a, b) in op.blocks.iter().enumerate() {
                let want = dense.hessian.view((a * d, a * d), (d, d));
                assert!((b - want).abs().max() < 1e-9 * scale, "block {a}");
            }
            let diag_err = (op.diagonal() - dense.hessian.diagonal()).abs().max();
            assert!(diag_err < 1e-9 * scale, "diagonal: {diag_err}");
        }
    }

    #[test]
    fn a_subsample_of_frames_estimates_the_hessian_and_keeps_the_gradient_exact() {
        let p = demo_problem();
        let x = perturbed_guess(&p);
        let all = model_with(&p, &x, false, 1, 0);
        let some = model_with(&p, &x, false, 4, PRECONDITIONER_FRAMES);
        assert!(
            (&all.gradient - &some.gradient).abs().max() < 1e-9 * (1.0 + all.gradient.abs().max())
        );
        let n = all.unknowns();
        let v = DVector::from_fn(n, |i, _| ((i * 13 % 7) as f64 - 3.0) / 3.0);
        let (ha, hs) = (all.apply(&v), some.apply(&v));
        let rel = (&ha - &hs).norm() / ha.norm();
        assert!(rel < 0.2, "relative difference of H·v: {rel}");
    }

    #[test]
    fn projected_cg_solves_the_constrained_step_as_the_direct_kkt_solve_does() {
        let p = demo_problem();
        let x = perturbed_guess(&p);
        let op = model_with(&p, &x, false, 1, 0);
        let c = DMatrix::from_fn(3, op.unknowns(), |r, i| {
            if i % 11 == r {
                1.0 + 0.1 * r as f64
            } else {
                0.0
            }
        });
        let damping = DVector::from_element(op.unknowns(), 1e-3);
        let pre = Preconditioner::new(&op, &damping, &c).unwrap();
        let mut probe = DVector::from_fn(op.unknowns(), |i, _| ((i * 7 % 5) as f64) - 2.0);
        let z = pre.project(&mut probe, &c);
        assert!(
            (&c * &z).abs().max() < 1e-9 * z.abs().max(),
            "C P r = {}",
            (&c * &z).abs().max()
        );
        let (delta, outcome) = solve(&op, &damping, &c, &pre, 1e-10, 2000).unwrap();
        let viol = (&c * &delta).abs().max();
        assert!(
            viol < 1e-9 * delta.abs().max(),
            "C δ = {viol}, |δ| {}, {outcome:?}",
            delta.abs().max()
        );
        // KKT: [A Cᵀ; C 0] [δ; μ] = [−g; 0].
        let n = op.unknowns();
        let mut a = objective::model(&p, &x, false).hessian;
        for i in 0..n {
            a[(i, i)] += damping[i];
        }
        let mut kkt = DMatrix::zeros(n + 3, n + 3);
        kkt.view_mut((0, 0), (n, n)).copy_from(&a);
        kkt.view_mut((n, 0), (3, n)).copy_from(&c);
        kkt.view_mut((0, n), (n, 3)).copy_from(&c.transpose());
        let mut rhs = DVector::zeros(n + 3);
        rhs.rows_mut(0, n).copy_from(&-&op.gradient);
        let exact = kkt.lu().solve(&rhs).unwrap();
        let err = (&delta - exact.rows(0, n)).norm() / exact.rows(0, n).norm();
        assert!(
            err < 1e-6,
            "relative error {err} after {} iterations",
            outcome.iterations
        );
    }
}
