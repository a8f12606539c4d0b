//! Measures every run reports (ALGORITHM.md §7) and the evaluation uses: foot skate,
//! time alignment by dynamic time warping, marker error.

use crate::core::character::body_scale;
use crate::core::clip::Clip;
use nalgebra::DMatrix;
use serde::Serialize;
use std::collections::BTreeMap;

/// Contact height: a foot below this many h above the ground is planted.
pub const CONTACT_HEIGHT_H: f64 = 0.03;

#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct FootSkate {
    /// Mean horizontal speed while in contact, h per second, per end site.
    pub per_end_site: BTreeMap<String, f64>,
    pub mean: f64,
}

/// Foot skate of a clip: for every end site that touches the ground, its mean
/// horizontal speed while below `CONTACT_HEIGHT_H` (ALGORITHM.md §7). `body_root` and
/// `h` come from the character; the ground is the clip's own (2nd percentile).
pub fn foot_skate(clip: &Clip, body_root: usize) -> FootSkate {
    let worlds: Vec<_> = clip
        .poses
        .iter()
        .map(|p| clip.skeleton.world_transforms(p))
        .collect();
    if worlds.len() < 2 {
        return FootSkate::default();
    }
    let (h, ground) = body_scale(&worlds, body_root);
    if h <= 0.0 {
        return FootSkate::default();
    }
    let mut per_end_site = BTreeMap::new();
    for (j, joint) in clip.skeleton.joints.iter().enumerate() {
        if !joint.end_site || !clip.skeleton.is_descendant(j, body_root) {
            continue;
        }
        let (mut distance, mut time) = (0.0, 0.0);
        for t in 1..worlds.len() {
            let (a, b) = (worlds[t - 1][j].position, worlds[t][j].position);
            if (a.y - ground) / h < CONTACT_HEIGHT_H && (b.y - ground) / h < CONTACT_HEIGHT_H {
                distance += ((b.x - a.x).powi(2) + (b.z - a.z).powi(2)).sqrt() / h;
                time += 1.0 / clip.fps;
            }
        }
        if time > 0.0 {
            per_end_site.insert(joint.name.clone(), distance / time);
        }
    }
    let mean = if per_end_site.is_empty() {
        0.0
    } else {
        per_end_site.values().sum::<f64>() / per_end_site.len() as f64
    };
    FootSkate { per_end_site, mean }
}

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
