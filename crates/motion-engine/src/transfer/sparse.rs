//! A block-sparse LDLᵀ factor of the direct solver's damped normal matrix, on the
//! skeleton's structure.
//!
//! The unknown `a·d + r` is DOF r's coefficient in block a of [v, F]. H couples two
//! DOFs only when one tracked marker's chain holds both (`HessianPattern`), and then in
//! every block pair; the priors, pose constraints and the constraints' curvature stay
//! within one DOF. So H is sparse in blocks of s = L + 1 unknowns, one block per DOF,
//! with the pattern of the skeleton: a DOF meets only its ancestors and descendants.
//! Eliminating descendants before ancestors (DOFs are numbered parents first, so in
//! reverse) creates no fill on such a pattern: the ancestors a DOF still meets are on
//! one chain and already meet each other. A 454-DOF hand rig factors in a fraction of
//! the dense flops; the symbolic step computes the fill in general, so any pattern
//! factors correctly, at the cost its structure implies.
//!
//! Rows are permuted: the factor works on the order (position j, block a) ↔ unknown
//! `a·d + order[j]`; `solve` maps in and out, `lower_solve_columns` returns its result
//! in the factor's order and `upper_solve` takes that order back.

use nalgebra::{DMatrix, DVector};

/// Which blocks of L can be non-zero.
#[derive(Clone, Debug)]
pub(super) struct Structure {
    /// DOFs.
    d: usize,
    /// Unknowns per DOF, L + 1.
    s: usize,
    /// The DOF eliminated at each position.
    order: Vec<usize>,
    /// Per position j, the later positions i > j whose block L_ij can be non-zero,
    /// ascending.
    rows: Vec<Vec<usize>>,
    /// Multiply–adds of one factorisation.
    flops: f64,
    /// Which positions the factor's two workers take (`Split`), found once with the
    /// structure: a solve factors on it every iteration.
    split: Split,
}

impl Structure {
    /// The structure of a d·s × d·s matrix whose DOF pairs `pairs` (and every DOF with
    /// itself) may be non-zero in any block pair.
    ///
    /// DOFs are eliminated in reverse (a skeleton numbered parents first then has no
    /// fill). Where that fills in (a file that numbers children before parents), the
    /// order of a maximum cardinality search is tried as well, which has no fill on any
    /// chordal pattern, as the skeleton's is; the cheaper of the two is kept.
    pub(super) fn new(d: usize, s: usize, pairs: &[(usize, usize)]) -> Structure {
        let reverse = Structure::with_order(d, s, pairs, (0..d).rev().collect());
        let distinct = {
            let mut p: Vec<(usize, usize)> = pairs
                .iter()
                .filter(|(a, b)| a != b)
                .map(|&(a, b)| (a.min(b), a.max(b)))
                .collect();
            p.sort_unstable();
            p.dedup();
            p.len()
        };
        if reverse.rows.iter().map(Vec::len).sum::<usize>() <= distinct {
            return reverse;
        }
        let searched = Structure::with_order(d, s, pairs, cardinality_order(d, pairs));
        if searched.flops < reverse.flops {
            searched
        } else {
            reverse
        }
    }

    /// The structure when DOF `order[j]` is eliminated j-th.
    fn with_order(d: usize, s: usize, pairs: &[(usize, usize)], order: Vec<usize>) -> Structure {
        let mut position = vec![0; d];
        for (j, &r) in order.iter().enumerate() {
            position[r] = j;
        }
        let mut later: Vec<Vec<usize>> = vec![Vec::new(); d];
        for &(a, b) in pairs {
            let (pa, pb) = (position[a], position[b]);
            if pa != pb {
                later[pa.min(pb)].push(pa.max(pb));
            }
        }
        // Column j of L: A's later rows in column j and the rows its children in the
        // elimination tree pass on (their own, less j).
        let mut mark = vec![usize::MAX; d];
        let mut rows = Vec::with_capacity(d);
        for j in 0..d {
            let mut column = Vec::new();
            for i in std::mem::take(&mut later[j]) {
                if mark[i] != j {
                    mark[i] = j;
                    column.push(i);
                }
            }
            column.sort_unstable();
            if let Some(&parent) = column.first() {
                later[parent].extend_from_slice(&column[1..]);
            }
            rows.push(column);
        }
        let s_f = s as f64;
        let flops = rows
            .iter()
            .map(|r| {
                let m = r.len() as f64 * s_f;
                s_f.powi(3) / 3.0 + m * s_f * s_f + 0.5 * m * m * s_f
            })
            .sum();
        let split = Split::of(d, &rows);
        Structure {
            d,
            s,
            order,
            rows,
            flops,
            split,
        }
    }

    /// Multiply–adds of one sparse factorisation against the dense one's n³/3.
    pub(super) fn flop_ratio(&self) -> f64 {
        let n = (self.d * self.s) as f64;
        self.flops / (n.powi(3) / 3.0).max(1.0)
    }

    /// Non-zero blocks below the diagonal.
    #[cfg(test)]
    fn fill(&self) -> usize {
        self.rows.iter().map(Vec::len).sum()
    }
}

/// An elimination order by maximum cardinality search (Tarjan and Yannakakis): DOFs
/// are numbered from the last to be eliminated down, each time the one with the most
/// neighbours already numbered (the lowest index on ties). On a chordal pattern the
/// order eliminates with no fill.
fn cardinality_order(d: usize, pairs: &[(usize, usize)]) -> Vec<usize> {
    let mut neighbours = vec![Vec::new(); d];
    for &(a, b) in pairs {
        if a != b {
            neighbours[a].push(b);
            neighbours[b].push(a);
        }
    }
    let mut weight = vec![0usize; d];
    let mut numbered = vec![false; d];
    let mut order = vec![0; d];
    for slot in (0..d).rev() {
        let v = (0..d)
            .filter(|&v| !numbered[v])
            .max_by(|&a, &b| weight[a].cmp(&weight[b]).then(b.cmp(&a)))
            .unwrap_or(0);
        numbered[v] = true;
        order[slot] = v;
        for &u in &neighbours[v] {
            if !numbered[u] {
                weight[u] += 1;
            }
        }
    }
    order
}

/// A symmetric d·s × d·s matrix stored on `Structure`'s blocks: per position j, the
/// diagonal block (both triangles) and the blocks below it in column j. The direct
/// solver's normal matrix is assembled in this form, so that neither its storage nor
/// its factor is d²s².
#[derive(Clone, Debug)]
pub(super) struct BlockSymmetric {
    structure: Structure,
    /// Per position j, [A_jj; A_ij for i in rows[j]] stacked, s(1 + |rows[j]|) × s:
    /// entry (k·s + a, b) of block k is A[(a·d + row DOF, b·d + column DOF)].
    panels: Vec<DMatrix<f64>>,
    /// Position of each DOF.
    position: Vec<usize>,
    /// Block of (row position i, column position j ≤ i) in panel j, at `j·d + i`;
    /// `u32::MAX` where the structure holds none.
    block_index: Vec<u32>,
}

impl BlockSymmetric {
    /// Zeros on `structure`.
    pub(super) fn zeros(structure: Structure) -> BlockSymmetric {
        let (d, s) = (structure.d, structure.s);
        let mut position = vec![0; d];
        for (j, &r) in structure.order.iter().enumerate() {
            position[r] = j;
        }
        let mut block_index = vec![u32::MAX; d * d];
        let mut panels = Vec::with_capacity(d);
        for (j, rows) in structure.rows.iter().enumerate() {
            block_index[j * d + j] = 0;
            for (k, &i) in rows.iter().enumerate() {
                block_index[j * d + i] = k as u32 + 1;
            }
            panels.push(DMatrix::zeros(s * (1 + rows.len()), s));
        }
        BlockSymmetric {
            structure,
            panels,
            position,
            block_index,
        }
    }

    /// A[i, j] += v and A[j, i] += v (once when i = j). Both unknowns' DOFs must be a
    /// pair of the structure (or one DOF).
    pub(super) fn add_pair(&mut self, i: usize, j: usize, v: f64) {
        let d = self.structure.d;
        let (ri, ai) = (i % d, i / d);
        let (rj, aj) = (j % d, j / d);
        let rows_i = self.rows_of(ri, rj) == ri;
        let mut block = self.dof_block(ri, rj);
        if ri == rj {
            block[(ai, aj)] += v;
            if i != j {
                block[(aj, ai)] += v;
            }
        } else if rows_i {
            block[(ai, aj)] += v;
        } else {
            block[(aj, ai)] += v;
        }
    }

    /// The stored s × s block of DOFs r and c: entry (a, b) is A[a·d + row DOF,
    /// b·d + column DOF], the row DOF being `rows_of(r, c)`. Both must be a pair of
    /// the structure, or one DOF.
    pub(super) fn dof_block(&mut self, r: usize, c: usize) -> nalgebra::DMatrixViewMut<'_, f64> {
        let (d, s) = (self.structure.d, self.structure.s);
        let (pr, pc) = (self.position[r], self.position[c]);
        let (row, col) = (pr.max(pc), pr.min(pc));
        let block = self.block_index[col * d + row];
        assert!(
            block != u32::MAX,
            "DOFs {r} and {c} are not a pair of the structure"
        );
        self.panels[col].view_mut((block as usize * s, 0), (s, s))
    }

    /// Which of DOFs r and c the rows of their stored block belong to.
    pub(super) fn rows_of(&self, r: usize, c: usize) -> usize {
        if self.position[r] >= self.position[c] {
            r
        } else {
            c
        }
    }

    /// diag(A), in the unknowns' order.
    pub(super) fn diagonal(&self) -> DVector<f64> {
        let (d, s) = (self.structure.d, self.structure.s);
        let mut out = DVector::zeros(d * s);
        for (j, panel) in self.panels.iter().enumerate() {
            let dof = self.structure.order[j];
            for a in 0..s {
                out[a * d + dof] = panel[(a, a)];
            }
        }
        out
    }

    /// A x, in the unknowns' order.
    pub(super) fn mul(&self, x: &DVector<f64>) -> DVector<f64> {
        let (d, s) = (self.structure.d, self.structure.s);
        let order = &self.structure.order;
        let xp = DMatrix::from_fn(d * s, 1, |p, _| x[(p % s) * d + order[p / s]]);
        let mut yp = DMatrix::<f64>::zeros(d * s, 1);
        for (j, rows) in self.structure.rows.iter().enumerate() {
            let panel = &self.panels[j];
            let xj = xp.rows(j * s, s);
            let mut yj = panel.rows(0, s) * xj;
            for (k, &i) in rows.iter().enumerate() {
                let block = panel.rows((k + 1) * s, s);
                let mut yi = yp.rows_mut(i * s, s);
                yi.gemm(1.0, &block, &xj, 1.0);
                yj.gemm_tr(1.0, &block, &xp.rows(i * s, s), 1.0);
            }
            let mut target = yp.rows_mut(j * s, s);
            target += yj;
        }
        let mut out = DVector::zeros(d * s);
        for p in 0..d * s {
            out[(p % s) * d + order[p / s]] = yp[(p, 0)];
        }
        out
    }

    /// The dense matrix.
    #[cfg(test)]
    pub(super) fn to_dense(&self) -> DMatrix<f64> {
        let (d, s) = (self.structure.d, self.structure.s);
        let order = &self.structure.order;
        let mut out = DMatrix::zeros(d * s, d * s);
        for (j, rows) in self.structure.rows.iter().enumerate() {
            let cj = order[j];
            let panel = &self.panels[j];
            for a in 0..s {
                for b in 0..s {
                    out[(a * d + cj, b * d + cj)] = panel[(a, b)];
                }
            }
            for (k, &i) in rows.iter().enumerate() {
                let ri = order[i];
                for a in 0..s {
                    for b in 0..s {
                        let v = panel[((k + 1) * s + a, b)];
                        out[(a * d + ri, b * d + cj)] = v;
                        out[(b * d + cj, a * d + ri)] = v;
                    }
                }
            }
        }
        out
    }

    /// The matrix on `structure` with the entries of `a` (both triangles read).
    #[cfg(test)]
    pub(super) fn from_dense(structure: Structure, a: &DMatrix<f64>) -> BlockSymmetric {
        let mut m = BlockSymmetric::zeros(structure);
        let (d, s) = (m.structure.d, m.structure.s);
        for j in 0..d {
            let cj = m.structure.order[j];
            let rows = m.structure.rows[j].clone();
            for (k, dof) in std::iter::once(cj)
                .chain(rows.iter().map(|&i| m.structure.order[i]))
                .enumerate()
            {
                for a_ in 0..s {
                    for b in 0..s {
                        m.panels[j][(k * s + a_, b)] = a[(a_ * d + dof, b * d + cj)];
                    }
                }
            }
        }
        m
    }
}

/// A = P L D Lᵀ Pᵀ: L unit block lower triangular on `Structure`, D block diagonal
/// (one symmetric s × s block per DOF, possibly indefinite).
///
/// An LDLᵀ rather than a Cholesky factor, because the exact Newton Hessian can be
/// indefinite off the orthogonality constraints' tangent space while the constrained
/// step is still a minimiser: that needs the reduced Hessian positive definite, which
/// holds when A's negative eigenvalues are as many as those of C A⁻¹ Cᵀ (the KKT
/// matrix's inertia; `negative_eigenvalues`). The dense factor gets the same answer by
/// factoring A + σCᵀC, whose CᵀC is dense across DOFs. Without pivoting between blocks,
/// so a pivot block that is numerically singular refuses the matrix.
pub(super) struct SparseLdl {
    structure: Structure,
    /// Per position j, [D_j; L_ij for i in rows[j]] stacked, s(1 + |rows[j]|) × s.
    panels: Vec<DMatrix<f64>>,
    /// D_j⁻¹ per position.
    inverse_diagonal: Vec<DMatrix<f64>>,
    /// Negative eigenvalues of D (Sylvester: of A).
    negative: usize,
}

/// A pivot block whose smallest eigenvalue (in size) is under this share of the
/// matrix's largest diagonal entry refuses the matrix.
const SINGULAR_PIVOT: f64 = 1e-12;

/// D⁻¹ and its negative eigenvalues, for a symmetric block (lower triangle read).
fn inverse_block(block: DMatrix<f64>, scale: f64) -> Option<(DMatrix<f64>, usize)> {
    let s = block.nrows();
    if let Some(ch) = block.clone().cholesky() {
        let l = ch.unpack();
        let smallest = l.diagonal().iter().fold(f64::INFINITY, |m, v| m.min(v * v));
        if smallest <= SINGULAR_PIVOT * scale {
            return None;
        }
        let mut l_inv = DMatrix::<f64>::identity(s, s);
        if !l.solve_lower_triangular_mut(&mut l_inv) {
            return None;
        }
        return Some((l_inv.transpose() * l_inv, 0));
    }
    let symmetric = DMatrix::from_fn(s, s, |i, j| block[(i.max(j), i.min(j))]);
    let eigen = symmetric.symmetric_eigen();
    if eigen
        .eigenvalues
        .iter()
        .any(|v| v.abs() <= SINGULAR_PIVOT * scale || !v.is_finite())
    {
        return None;
    }
    let negative = eigen.eigenvalues.iter().filter(|v| **v < 0.0).count();
    let q = &eigen.eigenvectors;
    let scaled = DMatrix::from_fn(s, s, |i, j| q[(i, j)] / eigen.eigenvalues[j]);
    Some((scaled * q.transpose(), negative))
}

/// Which positions two workers eliminate apart, and which are left for after.
///
/// The elimination tree (each position's parent is the first later position its column
/// meets) splits into subtrees that share no position and update nothing of each other,
/// only their common ancestors. The split is a function of the structure alone, never
/// of the machine's cores, so the factor is the same number for number on any machine.
#[derive(Clone, Debug)]
struct Split {
    /// Per position: 0 or 1 for a worker's subtree, 2 for the positions after them.
    owner: Vec<u8>,
}

/// Share of the work below which a factor stays on one thread (threads cost tens of
/// µs; the demo's factor takes about a millisecond).
const PARALLEL_MIN_FLOPS: f64 = 1e5;

impl Split {
    fn of(d: usize, rows: &[Vec<usize>]) -> Split {
        let cost: Vec<f64> = rows.iter().map(|r| (1 + r.len()).pow(2) as f64).collect();
        let parent: Vec<Option<usize>> = rows.iter().map(|r| r.first().copied()).collect();
        let mut children = vec![Vec::new(); d];
        let mut subtree = cost.clone();
        for j in 0..d {
            if let Some(p) = parent[j] {
                children[p].push(j);
                subtree[p] += subtree[j];
            }
        }
        // Expand the heaviest subtree into its children while that shortens the longest
        // path: the larger bin (longest-processing-time first) plus the positions left
        // for after. A bounded number of tries: the best comes within a few levels.
        let mut candidates: Vec<usize> = (0..d).filter(|&j| parent[j].is_none()).collect();
        let mut after = Vec::new();
        let mut after_cost = 0.0;
        let mut best: Option<(f64, Vec<[usize; 2]>, Vec<usize>)> = None;
        for _ in 0..64 {
            candidates.sort_by(|&a, &b| subtree[b].total_cmp(&subtree[a]).then(a.cmp(&b)));
            let mut bins = [0.0f64; 2];
            let mut assigned = Vec::with_capacity(candidates.len());
            for &c in &candidates {
                let w = usize::from(bins[1] < bins[0]);
                bins[w] += subtree[c];
                assigned.push([c, w]);
            }
            let span = bins[0].max(bins[1]) + after_cost;
            if best.as_ref().is_none_or(|b| span < b.0) {
                best = Some((span, assigned, after.clone()));
            }
            let Some(&heaviest) = candidates.first() else {
                break;
            };
            candidates.remove(0);
            after.push(heaviest);
            after_cost += cost[heaviest];
            candidates.extend(children[heaviest].iter().copied());
        }
        let mut owner = vec![2u8; d];
        if let Some((_, assigned, _)) = best {
            // Every position of a candidate's subtree goes to its worker; the subtree
            // of position c is c and the positions below it whose parent chain reaches c.
            let mut root_owner = vec![None; d];
            for [c, w] in assigned {
                root_owner[c] = Some(w as u8);
            }
            for j in (0..d).rev() {
                let from_parent = parent[j].and_then(|p| (owner[p] < 2).then_some(owner[p]));
                if let Some(w) = root_owner[j].or(from_parent) {
                    owner[j] = w;
                }
            }
        }
        Split { owner }
    }
}

/// Eliminates position j: its pivot block's inverse D_j⁻¹ (with its negative
/// eigenvalues), L_ij = A_ij D_j⁻¹ into its panel, and A_ik −= L_ij A_kjᵀ into the
/// panels of the later positions k it meets. `panels` holds every panel j touches.
fn eliminate(
    structure: &Structure,
    panels: &mut [DMatrix<f64>],
    j: usize,
    scale: f64,
    update: &mut DMatrix<f64>,
) -> Option<(DMatrix<f64>, usize)> {
    let s = structure.s;
    let m = panels[j].nrows() - s;
    let (inverse, neg) = inverse_block(panels[j].view((0, 0), (s, s)).clone_owned(), scale)?;
    let below = panels[j].rows(s, m).clone_owned();
    let l_below = &below * &inverse;
    panels[j].rows_mut(s, m).copy_from(&l_below);
    let rows = &structure.rows[j];
    // A_ik −= L_ij D_j L_kjᵀ = L_ij A_kjᵀ for i ≥ k in rows[j], one block column k at a
    // time into panel k (whose rows hold every later row of j's).
    for (kk, &k) in rows.iter().enumerate() {
        let tail = m - kk * s;
        update.resize_mut(tail, s, 0.0);
        update.gemm(
            1.0,
            &l_below.rows(kk * s, tail),
            &below.rows(kk * s, s).transpose(),
            0.0,
        );
        let target = &mut panels[k];
        let k_rows = &structure.rows[k];
        let mut p = 0;
        for (ii, &i) in rows[kk..].iter().enumerate() {
            let block = if ii == 0 {
                0
            } else {
                while k_rows[p] != i {
                    p += 1;
                }
                p + 1
            };
            let mut t = target.view_mut((block * s, 0), (s, s));
            t -= update.rows(ii * s, s);
        }
    }
    Some((inverse, neg))
}

/// One worker's share of a factor: its subtrees' panels, and for each later position
/// its subtrees update, a zero panel that gathers the updates.
struct Share {
    panels: Vec<DMatrix<f64>>,
    positions: Vec<usize>,
    gathered: Vec<usize>,
}

impl Share {
    /// Eliminates the share's positions in order; their inverse pivot blocks and the
    /// negative eigenvalue count, `None` on a singular pivot.
    fn eliminate(
        &mut self,
        structure: &Structure,
        scale: f64,
    ) -> Option<(Vec<DMatrix<f64>>, usize)> {
        let mut update = DMatrix::<f64>::zeros(0, 0);
        let mut inverses = Vec::with_capacity(self.positions.len());
        let mut negative = 0;
        for &j in &self.positions {
            let (inverse, neg) = eliminate(structure, &mut self.panels, j, scale, &mut update)?;
            inverses.push(inverse);
            negative += neg;
        }
        Some((inverses, negative))
    }
}

impl SparseLdl {
    /// Factors `a`; `None` when a pivot block is singular.
    ///
    /// Two subtrees of the elimination tree (`Split`) are factored on two threads where
    /// the factor is big enough, their updates of the positions after them gathered
    /// apart and added once both are done; those positions are then eliminated in
    /// order. The numbers do not depend on whether the two ran side by side.
    pub(super) fn new(a: BlockSymmetric) -> Option<SparseLdl> {
        let structure = a.structure;
        let mut panels = a.panels;
        let (d, s) = (structure.d, structure.s);
        let scale = panels
            .iter()
            .flat_map(|p| (0..s).map(move |i| p[(i, i)].abs()))
            .fold(0.0f64, f64::max)
            .max(f64::MIN_POSITIVE);
        let split = &structure.split;
        let mut shares: Vec<Share> = (0..2u8)
            .map(|w| {
                let positions: Vec<usize> = (0..d).filter(|&j| split.owner[j] == w).collect();
                let mut gathered: Vec<usize> = positions
                    .iter()
                    .flat_map(|&j| structure.rows[j].iter().copied())
                    .filter(|&k| split.owner[k] == 2)
                    .collect();
                gathered.sort_unstable();
                gathered.dedup();
                let mut own: Vec<DMatrix<f64>> = vec![DMatrix::zeros(0, 0); d];
                for &j in &positions {
                    own[j] = std::mem::replace(&mut panels[j], DMatrix::zeros(0, 0));
                }
                for &k in &gathered {
                    own[k] = DMatrix::zeros(panels[k].nrows(), s);
                }
                Share {
                    panels: own,
                    positions,
                    gathered,
                }
            })
            .collect();
        let parallel = structure.flops >= PARALLEL_MIN_FLOPS
            && shares.iter().all(|sh| !sh.positions.is_empty());
        let results = {
            let (first, second) = shares.split_at_mut(1);
            let structure = &structure;
            if parallel {
                let (a, b) = super::join(
                    || first[0].eliminate(structure, scale),
                    || second[0].eliminate(structure, scale),
                );
                [a, b]
            } else {
                [
                    first[0].eliminate(structure, scale),
                    second[0].eliminate(structure, scale),
                ]
            }
        };
        let mut inverse_diagonal: Vec<DMatrix<f64>> = vec![DMatrix::zeros(0, 0); d];
        let mut negative = 0;
        for (share, result) in shares.iter_mut().zip(results) {
            let (inverses, neg) = result?;
            negative += neg;
            for (&j, inverse) in share.positions.iter().zip(inverses) {
                inverse_diagonal[j] = inverse;
                panels[j] = std::mem::replace(&mut share.panels[j], DMatrix::zeros(0, 0));
            }
        }
        // Both shares' updates, in a fixed order.
        for share in &shares {
            for &k in &share.gathered {
                panels[k] += &share.panels[k];
            }
        }
        let mut update = DMatrix::<f64>::zeros(0, 0);
        for j in (0..d).filter(|&j| split.owner[j] == 2) {
            let (inverse, neg) = eliminate(&structure, &mut panels, j, scale, &mut update)?;
            inverse_diagonal[j] = inverse;
            negative += neg;
        }
        Some(SparseLdl {
            structure,
            panels,
            inverse_diagonal,
            negative,
        })
    }

    /// A's negative eigenvalues.
    pub(super) fn negative_eigenvalues(&self) -> usize {
        self.negative
    }

    /// The unknown of row `p` in the factor's order.
    fn unknown(&self, p: usize) -> usize {
        let s = self.structure.s;
        (p % s) * self.structure.d + self.structure.order[p / s]
    }

    /// W = L⁻¹ Pᵀ B: `b`'s rows in the unknowns' order, W's in the factor's.
    pub(super) fn lower_solve_columns(&self, b: &DMatrix<f64>) -> DMatrix<f64> {
        let mut y = DMatrix::from_fn(b.nrows(), b.ncols(), |p, c| b[(self.unknown(p), c)]);
        self.forward(&mut y);
        y
    }

    /// D⁻¹ W, in the factor's order.
    pub(super) fn diagonal_solve(&self, w: &DMatrix<f64>) -> DMatrix<f64> {
        let s = self.structure.s;
        let mut out = w.clone();
        for (j, inverse) in self.inverse_diagonal.iter().enumerate() {
            out.rows_mut(j * s, s)
                .copy_from(&(inverse * w.rows(j * s, s)));
        }
        out
    }

    /// P L⁻ᵀ u: `u` in the factor's order, the result in the unknowns'.
    pub(super) fn upper_solve(&self, u: &DVector<f64>) -> DVector<f64> {
        let mut x = DMatrix::from_column_slice(u.len(), 1, u.as_slice());
        self.backward(&mut x);
        let mut out = DVector::zeros(u.len());
        for p in 0..u.len() {
            out[self.unknown(p)] = x[(p, 0)];
        }
        out
    }

    /// A⁻¹ b.
    pub(super) fn solve(&self, b: &DVector<f64>) -> DVector<f64> {
        let y = self.lower_solve_columns(&DMatrix::from_column_slice(b.len(), 1, b.as_slice()));
        self.upper_solve(&self.diagonal_solve(&y).column(0).into_owned())
    }

    /// Y ← L⁻¹ Y in the factor's order (L has unit diagonal blocks).
    fn forward(&self, y: &mut DMatrix<f64>) {
        let s = self.structure.s;
        let cols = y.ncols();
        for (j, rows) in self.structure.rows.iter().enumerate() {
            if rows.is_empty() {
                continue;
            }
            let m = rows.len() * s;
            let change = self.panels[j].rows(s, m) * y.rows(j * s, s);
            for (ii, &i) in rows.iter().enumerate() {
                let mut target = y.view_mut((i * s, 0), (s, cols));
                target -= change.rows(ii * s, s);
            }
        }
    }

    /// X ← L⁻ᵀ X in the factor's order.
    fn backward(&self, x: &mut DMatrix<f64>) {
        let s = self.structure.s;
        let cols = x.ncols();
        for (j, rows) in self.structure.rows.iter().enumerate().rev() {
            if rows.is_empty() {
                continue;
            }
            let m = rows.len() * s;
            let mut known = DMatrix::<f64>::zeros(m, cols);
            for (ii, &i) in rows.iter().enumerate() {
                known
                    .rows_mut(ii * s, s)
                    .copy_from(&x.view((i * s, 0), (s, cols)));
            }
            let change = self.panels[j].rows(s, m).transpose() * known;
            let mut target = x.rows_mut(j * s, s);
            target -= change;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain 0 → 1 → 2 with a branch 1 → 3, and a DOF 4 on its own: the pairs of
    /// root-to-tip chains, and a dense SPD matrix with that block pattern.
    fn tree_matrix(s: usize) -> (Vec<(usize, usize)>, DMatrix<f64>) {
        let pairs = vec![(0, 1), (0, 2), (1, 2), (0, 3), (1, 3)];
        let d = 5;
        let n = d * s;
        let coupled = |a: usize, b: usize| a == b || pairs.contains(&(a.min(b), a.max(b)));
        let f = |i: usize, j: usize| ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.5;
        // Symmetric, entries within ±1, and diagonally dominant: positive definite.
        let m = DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                n as f64 + 1.0
            } else if coupled(i % d, j % d) {
                f(i, j) + f(j, i)
            } else {
                0.0
            }
        });
        (pairs, m)
    }

    #[test]
    fn a_tree_pattern_factors_without_fill_and_solves_as_the_dense_factor() {
        let s = 3;
        let (pairs, a) = tree_matrix(s);
        let structure = Structure::new(5, s, &pairs);
        assert_eq!(structure.fill(), pairs.len(), "no fill on a tree");
        let factor = SparseLdl::new(BlockSymmetric::from_dense(structure.clone(), &a))
            .expect("positive definite");
        let b = DVector::from_fn(a.nrows(), |i, _| (i as f64 * 0.37).sin());
        let x = factor.solve(&b);
        let expected = a.clone().cholesky().unwrap().solve(&b);
        assert!((&x - &expected).norm() < 1e-10 * expected.norm());
        // WᵀW = B A⁻¹ Bᵀ from the lower solve, and the upper solve maps back.
        let c = DMatrix::from_fn(a.nrows(), 2, |i, j| ((i + 3 * j) % 5) as f64 - 2.0);
        let w = factor.lower_solve_columns(&c);
        let s_mat = w.transpose() * factor.diagonal_solve(&w);
        let exact = c.transpose() * a.clone().cholesky().unwrap().solve(&c);
        assert!((s_mat - &exact).norm() < 1e-10 * exact.norm());
        let v = DVector::from_vec(vec![0.3, -1.2]);
        let u = factor.upper_solve(&(factor.diagonal_solve(&w) * &v));
        let exact_u = a.clone().cholesky().unwrap().solve(&(&c * &v));
        assert!((u - exact_u).norm() < 1e-10);
    }

    #[test]
    fn a_body_with_two_arms_is_factored_in_two_shares_that_solve_as_the_dense_factor() {
        // DOFs 0–1 a spine (parents first), 2–7 one arm on DOF 1, 8–13 the other, as a
        // skeleton numbers them; a marker's chain couples every DOF with its ancestors.
        let d = 14;
        let parent = |i: usize| match i {
            0 => None,
            2 | 8 => Some(1),
            i => Some(i - 1),
        };
        let mut pairs = Vec::new();
        for i in 0..d {
            let mut a = parent(i);
            while let Some(p) = a {
                pairs.push((p, i));
                a = parent(p);
            }
        }
        let s = 2;
        let n = d * s;
        let coupled = |a: usize, b: usize| a == b || pairs.contains(&(a.min(b), a.max(b)));
        let f = |i: usize, j: usize| ((i * 5 + j * 3) % 7) as f64 / 7.0 - 0.5;
        let a = DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                n as f64
            } else if coupled(i % d, j % d) {
                f(i, j) + f(j, i)
            } else {
                0.0
            }
        });
        let structure = Structure::new(d, s, &pairs);
        let split = &structure.split;
        let positions = |w: u8| (0..d).filter(|&j| split.owner[j] == w).count();
        assert_eq!((positions(0), positions(1)), (6, 6), "one arm a share");
        // A share holds whole subtrees: a position's parent is in its share or after.
        for j in 0..d {
            if let Some(&p) = structure.rows[j].first() {
                assert!(split.owner[p] == split.owner[j] || split.owner[p] == 2);
            }
        }
        let factor =
            SparseLdl::new(BlockSymmetric::from_dense(structure, &a)).expect("positive definite");
        let b = DVector::from_fn(n, |i, _| (i as f64 * 0.61).cos());
        let expected = a.clone().cholesky().unwrap().solve(&b);
        assert!((factor.solve(&b) - &expected).norm() < 1e-10 * expected.norm());
    }

    #[test]
    fn the_block_matrix_holds_what_is_added_and_multiplies_as_the_dense_one() {
        let s = 3;
        let (pairs, a) = tree_matrix(s);
        let structure = Structure::new(5, s, &pairs);
        let blocks = BlockSymmetric::from_dense(structure.clone(), &a);
        assert_eq!(blocks.to_dense(), a);
        let x = DVector::from_fn(a.nrows(), |i, _| (i as f64 * 1.3).sin());
        assert!((blocks.mul(&x) - &a * &x).norm() < 1e-12);
        assert_eq!(blocks.diagonal(), a.diagonal());
        // add_pair: both triangles, once on the diagonal, across and within DOFs.
        let mut added = BlockSymmetric::zeros(structure);
        let mut dense = DMatrix::<f64>::zeros(a.nrows(), a.nrows());
        for (i, j, v) in [
            (0, 0, 1.0),
            (0, 5, 2.0),
            (5, 0, 0.5),
            (1, 3, -1.0),
            (6, 12, 3.0),
        ] {
            added.add_pair(i, j, v);
            dense[(i, j)] += v;
            if i != j {
                dense[(j, i)] += v;
            }
        }
        assert_eq!(added.to_dense(), dense);
    }

    #[test]
    fn a_skeleton_numbered_children_first_still_factors_without_fill() {
        // The chain pattern of `tree_matrix` with its DOFs renumbered backwards and
        // shuffled: 0 → 1 → 2 and 1 → 3 become 4 → 2 → 0 and 2 → 1, DOF 3 alone.
        let rename = [4, 2, 0, 1, 3];
        let tree = [(0, 1), (0, 2), (1, 2), (0, 3), (1, 3)];
        let pairs: Vec<(usize, usize)> = tree
            .iter()
            .map(|&(a, b)| (rename[a].min(rename[b]), rename[a].max(rename[b])))
            .collect();
        let structure = Structure::new(5, 2, &pairs);
        assert_eq!(
            structure.fill(),
            pairs.len(),
            "no fill: {:?}",
            structure.rows
        );
        let n = 10;
        let coupled = |a: usize, b: usize| a == b || pairs.contains(&(a.min(b), a.max(b)));
        let a = DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                6.0
            } else if coupled(i % 5, j % 5) {
                0.5
            } else {
                0.0
            }
        });
        let factor = SparseLdl::new(BlockSymmetric::from_dense(structure, &a)).unwrap();
        let b = DVector::from_fn(n, |i, _| i as f64 - 4.0);
        let expected = a.clone().cholesky().unwrap().solve(&b);
        assert!((factor.solve(&b) - expected).norm() < 1e-12);
    }

    #[test]
    fn a_pattern_that_is_not_a_tree_gets_its_fill() {
        // 0–1, 1–2, 2–3, 3–0: a cycle, which eliminating 3 first fills with 0–2.
        let pairs = vec![(0, 1), (1, 2), (2, 3), (0, 3)];
        let structure = Structure::new(4, 2, &pairs);
        assert_eq!(structure.fill(), 5);
        let n = 8;
        let coupled = |a: usize, b: usize| a == b || pairs.contains(&(a.min(b), a.max(b)));
        let a = DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                4.0
            } else if coupled(i % 4, j % 4) {
                0.5
            } else {
                0.0
            }
        });
        let factor = SparseLdl::new(BlockSymmetric::from_dense(structure.clone(), &a))
            .expect("diagonally dominant");
        let b = DVector::from_fn(n, |i, _| i as f64 - 3.0);
        let expected = a.clone().cholesky().unwrap().solve(&b);
        assert!((factor.solve(&b) - expected).norm() < 1e-12);
    }

    #[test]
    fn an_indefinite_matrix_factors_with_its_negative_eigenvalues_counted() {
        let (pairs, mut a) = tree_matrix(2);
        a[(7, 7)] = -100.0;
        a[(2, 2)] = -50.0;
        let structure = Structure::new(5, 2, &pairs);
        let factor = SparseLdl::new(BlockSymmetric::from_dense(structure.clone(), &a))
            .expect("non-singular");
        let eigen = a.clone().symmetric_eigen();
        let negative = eigen.eigenvalues.iter().filter(|v| **v < 0.0).count();
        assert_eq!(negative, 2);
        assert_eq!(factor.negative_eigenvalues(), negative);
        let b = DVector::from_fn(a.nrows(), |i, _| (i as f64).cos());
        let expected = a.clone().lu().solve(&b).unwrap();
        assert!((factor.solve(&b) - expected).norm() < 1e-10);
        // A singular pivot block is refused.
        let mut singular = DMatrix::<f64>::zeros(10, 10);
        singular[(0, 0)] = 1.0;
        assert!(SparseLdl::new(BlockSymmetric::from_dense(structure, &singular)).is_none());
    }
}
