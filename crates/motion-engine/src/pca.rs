//! Eigen analysis of a motion matrix (ALGORITHM.md §3): mean, basis, variances and
//! eigenmotion, with the rule for how many components to keep.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// How many components to keep (ALGORITHM.md §3).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ComponentRule {
    /// Keep the fewest leading components that hold this share of the variance...
    pub variance_fraction: f64,
    /// ...but at least this many...
    pub min: usize,
    /// ...and at most this many (and never more than there are).
    pub max: usize,
}

impl Default for ComponentRule {
    fn default() -> Self {
        ComponentRule {
            variance_fraction: 0.95,
            min: 4,
            max: 10,
        }
    }
}

impl ComponentRule {
    /// Components L for `pca` by this rule.
    pub fn count(&self, pca: &Pca) -> usize {
        let total: f64 = pca.variances.iter().sum();
        let mut acc = 0.0;
        let mut l = pca.variances.len();
        for (i, v) in pca.variances.iter().enumerate() {
            acc += v;
            if total <= 0.0 || acc >= self.variance_fraction * total {
                l = i + 1;
                break;
            }
        }
        l.clamp(self.min, self.max).min(pca.variances.len())
    }
}

/// `X = mean·1ᵀ + basis · eigenmotion`, components sorted by decreasing variance.
#[derive(Clone, Debug)]
pub struct Pca {
    /// The mean column.
    pub mean: DVector<f64>,
    /// Orthonormal columns (one per component).
    pub basis: DMatrix<f64>,
    /// σ_l², the squared singular values (sum of squares along each component).
    pub variances: Vec<f64>,
    /// N = Σ Vᵀ: one row per component, one column per frame.
    pub eigenmotion: DMatrix<f64>,
}

impl Pca {
    /// Full eigen analysis of the columns of `x` (rows are coordinates). Uses the
    /// smaller of the two Gram matrices.
    ///
    /// ```
    /// use motion_engine::pca::Pca;
    /// use nalgebra::DMatrix;
    ///
    /// // Points on a line through (1, 2) along (3, 4)/5: one component holds it all.
    /// let x = DMatrix::from_fn(2, 5, |r, c| [1.0, 2.0][r] + [3.0, 4.0][r] * (c as f64 - 2.0));
    /// let pca = Pca::new(&x);
    /// assert!((pca.mean[0] - 1.0).abs() < 1e-12 && (pca.mean[1] - 2.0).abs() < 1e-12);
    /// assert!(pca.variances[0] > 1e6 * pca.variances.get(1).copied().unwrap_or(0.0).max(1e-300));
    /// let axis = pca.basis.column(0);
    /// assert!((axis[0].abs() - 0.6).abs() < 1e-9 && (axis[1].abs() - 0.8).abs() < 1e-9);
    /// // X = mean·1ᵀ + basis · eigenmotion.
    /// let back = &pca.basis * &pca.eigenmotion;
    /// assert!((back[(1, 4)] + 2.0 - x[(1, 4)]).abs() < 1e-9);
    /// ```
    pub fn new(x: &DMatrix<f64>) -> Pca {
        let (rows, cols) = x.shape();
        let mean = if cols == 0 {
            DVector::zeros(rows)
        } else {
            x.column_mean()
        };
        let mut centred = x.clone();
        for mut c in centred.column_iter_mut() {
            c -= &mean;
        }
        let rank = rows.min(cols);
        let (basis, variances) = if rows <= cols {
            let cov = &centred * centred.transpose();
            let eig = nalgebra::SymmetricEigen::new(cov);
            let order = sorted_desc(&eig.eigenvalues);
            let basis = DMatrix::from_fn(rows, rank, |r, c| eig.eigenvectors[(r, order[c])]);
            let vars = order.iter().map(|&i| eig.eigenvalues[i].max(0.0)).collect();
            (basis, vars)
        } else {
            // Frames fewer than coordinates: eigenvectors of XᵀX, mapped back.
            let gram = centred.transpose() * &centred;
            let eig = nalgebra::SymmetricEigen::new(gram);
            let order = sorted_desc(&eig.eigenvalues);
            let mut basis = DMatrix::zeros(rows, rank);
            let mut vars = Vec::with_capacity(rank);
            for (c, &i) in order.iter().enumerate() {
                let lambda = eig.eigenvalues[i].max(0.0);
                vars.push(lambda);
                if lambda > 1e-18 {
                    let u = &centred * eig.eigenvectors.column(i) / lambda.sqrt();
                    basis.set_column(c, &u);
                }
            }
            (basis, vars)
        };
        let eigenmotion = basis.transpose() * &centred;
        Pca {
            mean,
            basis,
            variances,
            eigenmotion,
        }
    }

    /// Sum of `variances`.
    pub fn total_variance(&self) -> f64 {
        self.variances.iter().sum()
    }

    /// Share of the variance each component explains.
    pub fn explained(&self) -> Vec<f64> {
        let total = self.total_variance().max(1e-300);
        self.variances.iter().map(|v| v / total).collect()
    }

    /// The first `l` components only.
    pub fn truncated(&self, l: usize) -> Pca {
        let l = l.min(self.variances.len());
        Pca {
            mean: self.mean.clone(),
            basis: self.basis.columns(0, l).into_owned(),
            variances: self.variances[..l].to_vec(),
            eigenmotion: self.eigenmotion.rows(0, l).into_owned(),
        }
    }

    /// `mean + basis · eigenmotion`.
    pub fn reconstruct(&self) -> DMatrix<f64> {
        let mut x = &self.basis * &self.eigenmotion;
        for mut c in x.column_iter_mut() {
            c += &self.mean;
        }
        x
    }
}

fn sorted_desc(values: &DVector<f64>) -> Vec<usize> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[b].total_cmp(&values[a]));
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reconstructs_and_orders_components() {
        let x = DMatrix::from_fn(6, 40, |r, c| {
            let t = c as f64 * 0.3;
            (r as f64 + 1.0) * t.sin() + 0.1 * (r as f64) * (2.0 * t).cos() + r as f64
        });
        for pca in [Pca::new(&x), Pca::new(&x.transpose())] {
            let back = pca.reconstruct();
            let orig = if back.nrows() == 6 {
                x.clone()
            } else {
                x.transpose()
            };
            assert!((back - orig).abs().max() < 1e-8);
            assert!(pca.variances.windows(2).all(|w| w[0] >= w[1]));
        }
        let pca = Pca::new(&x);
        // Eigenmotion rows are orthogonal with norms σ².
        let g = &pca.eigenmotion * pca.eigenmotion.transpose();
        assert!((g[(0, 0)] - pca.variances[0]).abs() < 1e-8 * pca.variances[0]);
        assert!(g[(0, 1)].abs() < 1e-8 * pca.variances[0]);
        assert_eq!(ComponentRule::default().count(&pca), 4);
    }
}
