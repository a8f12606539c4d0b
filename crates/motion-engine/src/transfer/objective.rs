//! The objective E of ALGORITHM.md §5 and its Gauss–Newton normal equations.
//!
//! Structure exploited: ∂q(t)/∂x = [I, n_0(t) I, …, n_{L-1}(t) I], so the tracking
//! Hessian is Σ_t (ñ(t) ñ(t)ᵀ) ⊗ H_t with H_t = Σ_i w_i J_i(t)ᵀ J_i(t) (one d×d matrix
//! per frame, sparse along the skeleton), assembled with one matrix product, minus the
//! rank-3M correction for the per-marker means the residuals are centred on. The
//! unknowns never grow with clip length; frames are split across threads.

use super::kinematics::FrameKinematics;
use super::problem::{Coordinations, TransferProblem};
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
    let q = x.pose(&problem.eigenmotion, t);
    problem.kinematics.forward(q.as_slice(), fk);
    let positions = problem
        .tracked
        .iter()
        .map(|m| fk.markers[m.marker])
        .collect();
    let (mut columns, mut starts) = (Vec::new(), Vec::new());
    if with_jacobian {
        columns.reserve(16 * problem.tracked.len());
        starts.reserve(problem.tracked.len() + 1);
        for m in &problem.tracked {
            starts.push(columns.len());
            problem
                .kinematics
                .marker_jacobian(fk, m.marker, |d, v, w| columns.push((d, v, w)));
        }
        starts.push(columns.len());
    }
    FrameData {
        positions,
        columns,
        starts,
    }
}

/// Frame data for all frames, computed on up to two threads.
fn all_frames(problem: &TransferProblem, x: &Coordinations, with_jacobian: bool) -> Vec<FrameData> {
    let k = problem.frames();
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, 2);
    if workers == 1 || k < 64 {
        let mut fk = FrameKinematics::default();
        return (0..k)
            .map(|t| frame_data(problem, x, t, with_jacobian, &mut fk))
            .collect();
    }
    let mid = k / 2;
    std::thread::scope(|s| {
        let second = s.spawn(|| {
            let mut fk = FrameKinematics::default();
            (mid..k)
                .map(|t| frame_data(problem, x, t, with_jacobian, &mut fk))
                .collect::<Vec<_>>()
        });
        let mut fk = FrameKinematics::default();
        let mut out: Vec<FrameData> = (0..mid)
            .map(|t| frame_data(problem, x, t, with_jacobian, &mut fk))
            .collect();
        out.extend(second.join().expect("frame worker panicked"));
        out
    })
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
    let reg = s.w_reg * x.coordinations.norm_squared();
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

/// Per frame of `range`: H_t into `h_out` (one compact column of `pattern` a frame),
/// and b_t = Σ_i w_i J_iᵀ r_i followed by the stacked marker Jacobians into `lin_out`
/// (d + `jacobian_rows` numbers a frame). Their sums over frames weighted by ñ(t)
/// are products taken afterwards.
fn accumulate_frames(
    problem: &TransferProblem,
    frames: &[FrameData],
    range: std::ops::Range<usize>,
    (mu, pattern): (&[DVec3], &HessianPattern),
    newton: bool,
    (h_out, lin_out): (&mut [f64], &mut [f64]),
) {
    let nnz = pattern.pairs.len();
    let d = problem.dofs();
    let lin = d + pattern.jacobian_rows();
    let start = range.start;
    for t in range {
        let f = &frames[t];
        let h_t = &mut h_out[(t - start) * nnz..(t - start + 1) * nnz];
        let (b_t, jac_t) = lin_out[(t - start) * lin..(t - start + 1) * lin].split_at_mut(d);
        for (i, m) in problem.tracked.iter().enumerate() {
            let r = f.positions[i] - mu[i] - target(problem, i, t);
            let cols = f.jacobian(i);
            // The mean-shift term's residual enters every frame's second derivative.
            let r_second = match m.mean_target {
                Some(target) if newton => {
                    r + (mu[i] - DVec3::from(target)) * problem.settings.w_mean_shift
                }
                _ => r,
            };
            let slots = &pattern.marker_slots[i];
            accumulate_frame_hessian(h_t, b_t, slots, cols, (r, r_second), m.weight, newton);
            let jac = &mut jac_t[pattern.marker_offsets[i]..pattern.marker_offsets[i + 1]];
            for (e, &(_, j, _)) in jac.chunks_exact_mut(3).zip(cols) {
                e.copy_from_slice(&[j.x, j.y, j.z]);
            }
        }
    }
}

/// Adds one marker's contribution to H_t and b_t: w JᵀJ, plus with `newton` the
/// second-order term w Σ_c r_c ∇²x_c (so that the Hessian is exact; the centring
/// correction has no second-order part because centred residuals sum to zero).
fn accumulate_frame_hessian(
    h_t: &mut [f64],
    b_t: &mut [f64],
    slots: &[u32],
    cols: &[Column],
    (r, r_second): (DVec3, DVec3),
    w: f64,
    newton: bool,
) {
    let mut slot = slots.iter();
    for (a, &(da, ja, axis)) in cols.iter().enumerate() {
        b_t[da] += w * ja.dot(r);
        let r_cross = axis.filter(|_| newton).map(|om| r_second.cross(om));
        let wja = w * ja;
        match r_cross {
            // r · (ω_a × J_b) = J_b · (r × ω_a).
            Some(rc) => {
                let v = wja + w * rc;
                for (&(_, jb, _), &s) in cols[a..].iter().zip(slot.by_ref()) {
                    h_t[s as usize] += v.dot(jb);
                }
            }
            None => {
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
    let l1 = problem.components() + 1;
    let k = problem.frames();
    let frames = all_frames(problem, x, true);
    let terms = terms_from(problem, x, &frames);
    let mu = means(problem, &frames);
    // Per-frame H_t (as compact columns of an nnz × K matrix), split over two threads.
    let pattern = match frames.first() {
        Some(f) => HessianPattern::of(problem, f),
        None => HessianPattern::new(
            Vec::new(),
            vec![Vec::new(); problem.tracked.len()],
            vec![Vec::new(); problem.tracked.len()],
        ),
    };
    let nnz = pattern.pairs.len();
    let d = problem.dofs();
    let lin = d + pattern.jacobian_rows();
    let mut h_frames = DMatrix::<f64>::zeros(nnz, k);
    let mut lin_frames = DMatrix::<f64>::zeros(lin, k);
    let mid = if k >= 64 { k / 2 } else { k };
    let (h_first, h_second) = h_frames.as_mut_slice().split_at_mut(mid * nnz);
    let (lin_first, lin_second) = lin_frames.as_mut_slice().split_at_mut(mid * lin);
    let shared = (mu.as_slice(), &pattern);
    std::thread::scope(|s| {
        let later = s.spawn(|| {
            accumulate_frames(
                problem,
                &frames,
                mid..k,
                shared,
                newton,
                (h_second, lin_second),
            )
        });
        accumulate_frames(
            problem,
            &frames,
            0..mid,
            shared,
            newton,
            (h_first, lin_first),
        );
        later.join().expect("accumulation worker panicked");
    });
    let coeff = kronecker_coefficients(problem, l1);
    // Σ_t ñ(t)ᵀ ⊗ [b_t; J(t)]: the columns (0, a) of the coefficients are ñ_a(t).
    let lin_sums = &lin_frames * coeff.columns(0, l1);
    let mut gradient = DVector::<f64>::zeros(d * l1);
    for a in 0..l1 {
        gradient
            .rows_mut(a * d, d)
            .copy_from(&lin_sums.view((0, a), (d, 1)));
    }
    let mut hessian = kronecker_sum(problem, &h_frames, &coeff, &pattern, l1);
    mean_corrections(
        problem,
        (&lin_sums, &pattern),
        &mu,
        &mut hessian,
        &mut gradient,
    );
    add_regularizers(problem, x, &mut hessian, &mut gradient);
    NormalEquations {
        terms,
        hessian,
        gradient,
    }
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

/// Σ_t (ñ ñᵀ) ⊗ H_t via one product of (nnz × K) by (K × blocks), upper blocks only.
fn kronecker_sum(
    problem: &TransferProblem,
    h_frames: &DMatrix<f64>,
    coeff: &DMatrix<f64>,
    pattern: &HessianPattern,
    l1: usize,
) -> DMatrix<f64> {
    let d = problem.dofs();
    let pairs = block_pairs(l1);
    let blocks = parallel_product(h_frames, coeff);
    let mut hessian = DMatrix::<f64>::zeros(d * l1, d * l1);
    for (c, &(a, b)) in pairs.iter().enumerate() {
        let col = blocks.column(c);
        // Each block Σ_t ñ_a ñ_b H_t is symmetric, as H_t is.
        for (&v, &(r, s)) in col.iter().zip(&pattern.pairs) {
            hessian[(a * d + r, b * d + s)] = v;
            hessian[(a * d + s, b * d + r)] = v;
            hessian[(b * d + s, a * d + r)] = v;
            hessian[(b * d + r, a * d + s)] = v;
        }
    }
    hessian
}

/// `a · b`, with the columns of b split over two threads when it pays.
fn parallel_product(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let cols = b.ncols();
    if cols < 8 || std::thread::available_parallelism().map_or(1, |n| n.get()) < 2 {
        return a * b;
    }
    let mid = cols / 2;
    let (left, right) = (
        b.columns(0, mid).into_owned(),
        b.columns(mid, cols - mid).into_owned(),
    );
    let (pl, pr) = std::thread::scope(|s| {
        let h = s.spawn(|| a * &right);
        (a * &left, h.join().expect("product worker panicked"))
    });
    let mut out = DMatrix::zeros(a.nrows(), cols);
    out.columns_mut(0, mid).copy_from(&pl);
    out.columns_mut(mid, cols - mid).copy_from(&pr);
    out
}

/// The centring correction −K Σ w ḡᵀḡ and the mean-shift term's w_ms K Σ w ḡᵀḡ, with
/// ḡ_i = Σ_t ñ(t) ⊗ J_i(t) / K from its compact columns (the DOFs of marker i's chain
/// in every column block of [v, F]): the dense product of the stacked ḡ took more
/// flops than the Kronecker sum.
fn mean_corrections(
    problem: &TransferProblem,
    (lin_sums, pattern): (&DMatrix<f64>, &HessianPattern),
    mu: &[DVec3],
    h: &mut DMatrix<f64>,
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
        for (n, (&ga, ea)) in global.iter().zip(gbar.chunks_exact(3)).enumerate() {
            let diagonal = weight * (ea[0] * ea[0] + ea[1] * ea[1] + ea[2] * ea[2]);
            h[(ga, ga)] += diagonal;
            let later = global[n + 1..]
                .iter()
                .zip(gbar[3 * (n + 1)..].chunks_exact(3));
            for (&gb, eb) in later {
                let v = weight * (ea[0] * eb[0] + ea[1] * eb[1] + ea[2] * eb[2]);
                h[(ga, gb)] += v;
                h[(gb, ga)] += v;
            }
        }
    }
}

fn add_regularizers(
    problem: &TransferProblem,
    x: &Coordinations,
    h: &mut DMatrix<f64>,
    g: &mut DVector<f64>,
) {
    let s = &problem.settings;
    let d = problem.dofs();
    let l1 = problem.components() + 1;
    for r in 0..d {
        h[(r, r)] += s.w_mean;
        g[r] += s.w_mean * (x.mean_pose[r] - problem.mean_pose_b[r]);
    }
    for c in 0..l1 - 1 {
        for r in 0..d {
            let i = d * (c + 1) + r;
            h[(i, i)] += s.w_reg;
            g[i] += s.w_reg * x.coordinations[(r, c)];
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
                for (b, &nb) in n.iter().enumerate() {
                    h[(a * d + dof, b * d + dof)] += w * na * nb;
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
