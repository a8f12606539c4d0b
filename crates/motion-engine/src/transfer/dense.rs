//! Dense linear algebra for the direct solver's damped steps: a right-looking blocked
//! Cholesky factor of the normal matrix and the triangular solves with it, written as
//! matrix products (nalgebra's own factorisation and its triangular solves with many
//! right-hand sides run column by column, which was a quarter of the solve at 704
//! unknowns). Used by `solver` only; no threads of its own (the products may use them).

use nalgebra::{DMatrix, DVector};

/// Rows and columns of one diagonal block. Best of 40 factorisations of a 638² matrix
/// (timed once with each size, on a loaded machine): 2.8–3.3 ms at 32 and 48, 3.3–4.0
/// at 64, 4.1–4.3 at 96, 5.0–9.6 at 128; nalgebra's own factorisation 13.5 ms.
const BLOCK: usize = 48;

/// A = L Lᵀ, with the inverses of L's diagonal blocks kept for blocked solves.
pub(super) struct BlockedCholesky {
    /// L: the lower triangle, zeros above it.
    l: DMatrix<f64>,
    /// (first row, L_kk⁻¹) of each diagonal block.
    inverse_blocks: Vec<(usize, DMatrix<f64>)>,
}

impl BlockedCholesky {
    /// Factors a symmetric matrix (only its lower triangle is read); `None` when it is
    /// not positive definite.
    pub(super) fn new(mut a: DMatrix<f64>) -> Option<BlockedCholesky> {
        let n = a.nrows();
        let mut inverse_blocks = Vec::with_capacity(n.div_ceil(BLOCK));
        let mut k = 0;
        while k < n {
            let kb = BLOCK.min(n - k);
            let l11 = a.view((k, k), (kb, kb)).clone_owned().cholesky()?.unpack();
            let mut l11_inv = DMatrix::<f64>::identity(kb, kb);
            if !l11.solve_lower_triangular_mut(&mut l11_inv) {
                return None;
            }
            a.view_mut((k, k), (kb, kb)).copy_from(&l11);
            let rest = n - k - kb;
            if rest > 0 {
                // The panel A21 L11⁻ᵀ, then the trailing A22 − P Pᵀ on and below the
                // diagonal only, one block column at a time (half the products of
                // updating the whole square).
                let panel = a.view((k + kb, k), (rest, kb)) * l11_inv.transpose();
                let panel_t = panel.transpose();
                a.view_mut((k + kb, k), (rest, kb)).copy_from(&panel);
                let mut j = 0;
                while j < rest {
                    let jb = BLOCK.min(rest - j);
                    let rows = rest - j;
                    a.view_mut((k + kb + j, k + kb + j), (rows, jb)).gemm(
                        -1.0,
                        &panel.rows(j, rows),
                        &panel_t.columns(j, jb),
                        1.0,
                    );
                    j += jb;
                }
            }
            inverse_blocks.push((k, l11_inv));
            k += kb;
        }
        for j in 1..n {
            for i in 0..j {
                a[(i, j)] = 0.0;
            }
        }
        Some(BlockedCholesky {
            l: a,
            inverse_blocks,
        })
    }

    /// L.
    #[cfg(test)]
    pub(super) fn l(&self) -> &DMatrix<f64> {
        &self.l
    }

    /// A⁻¹ b.
    pub(super) fn solve(&self, b: &DVector<f64>) -> DVector<f64> {
        let mut x = b.clone();
        // Both are triangular and non-singular, so neither solve can fail.
        self.l.solve_lower_triangular_mut(&mut x);
        self.l.tr_solve_lower_triangular_mut(&mut x);
        x
    }

    /// L⁻¹ B in place, block row by block row: B_k ← L_kk⁻¹ (B_k − L_k,<k B_<k).
    pub(super) fn solve_lower_columns(&self, b: &mut DMatrix<f64>) {
        for (k, inverse) in &self.inverse_blocks {
            let (k, kb) = (*k, inverse.nrows());
            if k > 0 {
                let known = b.rows(0, k).clone_owned();
                b.rows_mut(k, kb)
                    .gemm(-1.0, &self.l.view((k, 0), (kb, k)), &known, 1.0);
            }
            let solved = inverse * b.rows(k, kb);
            b.rows_mut(k, kb).copy_from(&solved);
        }
    }

    /// L⁻ᵀ v in place.
    pub(super) fn tr_solve_lower(&self, v: &mut DVector<f64>) {
        self.l.tr_solve_lower_triangular_mut(v);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd(n: usize) -> DMatrix<f64> {
        let b = DMatrix::from_fn(n, n, |i, j| (((i * 31 + j * 17) % 23) as f64 - 11.0) / 7.0);
        let mut spd = &b * b.transpose();
        for i in 0..n {
            spd[(i, i)] += 1.0;
        }
        spd
    }

    #[test]
    fn matches_the_unblocked_factor_and_refuses_indefinite() {
        let n = 301;
        let mut a = spd(n);
        let blocked = BlockedCholesky::new(a.clone()).unwrap();
        let reference = a.clone().cholesky().unwrap();
        assert!((blocked.l() - reference.l()).abs().max() < 1e-8);
        let rhs = DVector::from_fn(n, |i, _| i as f64);
        assert!((blocked.solve(&rhs) - reference.solve(&rhs)).abs().max() < 1e-8);
        a[(200, 200)] = -1e6;
        assert!(BlockedCholesky::new(a).is_none());
    }

    #[test]
    fn blocked_triangular_solve_matches_the_column_by_column_one() {
        let n = 250;
        let blocked = BlockedCholesky::new(spd(n)).unwrap();
        let rhs = DMatrix::from_fn(n, 7, |i, j| ((i * 7 + j * 13) % 11) as f64 - 5.0);
        let mut ours = rhs.clone();
        blocked.solve_lower_columns(&mut ours);
        let mut reference = rhs;
        assert!(blocked.l().solve_lower_triangular_mut(&mut reference));
        assert!((ours - reference).abs().max() < 1e-9);
    }
}
