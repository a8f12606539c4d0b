//! Measures the evaluation uses (time alignment by dynamic time warping, marker
//! error) and the contact height of ALGORITHM.md §7; the gait measures (foot skate,
//! speed, cadence) are in `locomotion::gait`.

use nalgebra::DMatrix;

/// Contact height: a foot below this many h above the ground is planted.
pub const CONTACT_HEIGHT_H: f64 = 0.03;

/// Dynamic time warping between the columns of two matrices (Euclidean cost); returns
/// the aligned index pairs.
pub fn dtw_path(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Vec<(usize, usize)> {
    let (n, m) = (a.ncols(), b.ncols());
    if n == 0 || m == 0 {
        return Vec::new();
    }
    let cost = |i: usize, j: usize| (a.column(i) - b.column(j)).norm();
    let mut acc = vec![f64::INFINITY; n * m];
    for i in 0..n {
        for j in 0..m {
            let c = cost(i, j);
            let best = if i == 0 && j == 0 {
                0.0
            } else {
                let mut v = f64::INFINITY;
                if i > 0 {
                    v = v.min(acc[(i - 1) * m + j]);
                }
                if j > 0 {
                    v = v.min(acc[i * m + j - 1]);
                }
                if i > 0 && j > 0 {
                    v = v.min(acc[(i - 1) * m + j - 1]);
                }
                v
            };
            acc[i * m + j] = c + best;
        }
    }
    let (mut i, mut j) = (n - 1, m - 1);
    let mut path = vec![(i, j)];
    while i > 0 || j > 0 {
        let candidates = [
            (i > 0 && j > 0).then(|| (i - 1, j - 1)),
            (i > 0).then(|| (i - 1, j)),
            (j > 0).then(|| (i, j - 1)),
        ];
        let (bi, bj) = candidates
            .into_iter()
            .flatten()
            .min_by(|x, y| acc[x.0 * m + x.1].total_cmp(&acc[y.0 * m + y.1]))
            .unwrap();
        i = bi;
        j = bj;
        path.push((i, j));
    }
    path.reverse();
    path
}

/// Mean per-marker distance between two marker matrices (3m × K) along a DTW path.
pub fn mean_marker_error(a: &DMatrix<f64>, b: &DMatrix<f64>, path: &[(usize, usize)]) -> f64 {
    let m = a.nrows() / 3;
    if path.is_empty() || m == 0 {
        return 0.0;
    }
    let mut sum = 0.0;
    for &(i, j) in path {
        for p in 0..m {
            sum += (a.view((3 * p, i), (3, 1)) - b.view((3 * p, j), (3, 1))).norm();
        }
    }
    sum / (path.len() * m) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dtw_aligns_a_time_stretched_copy() {
        let a = DMatrix::from_fn(3, 40, |r, c| ((c as f64) * 0.2 + r as f64).sin());
        let b = DMatrix::from_fn(3, 80, |r, c| ((c as f64) * 0.1 + r as f64).sin());
        let path = dtw_path(&a, &b);
        assert!(mean_marker_error(&a, &b, &path) < 0.1);
        let unaligned: Vec<(usize, usize)> = (0..40).map(|i| (i, i)).collect();
        assert!(mean_marker_error(&a, &b, &unaligned) > 0.3);
        assert_eq!(path.first(), Some(&(0, 0)));
        assert_eq!(path.last(), Some(&(39, 79)));
    }
}
