//! The eigenvector modes of ALGORITHM.md §4: `paper` compares component l of A with
//! component l of B as ranked; `aligned` first rotates A's components onto B's over
//! one phase-aligned gait period.

use super::{
    gain, marker_energy, moving_markers, Correspondence, CorrespondenceSettings, Match, MotionSide,
};
use crate::pca::Pca;
use nalgebra::DMatrix;

/// Phase samples of one gait period in aligned mode.
pub const PHASE_SAMPLES: usize = 64;

/// Per-component directions compared marker by marker.
struct Directions {
    /// 3m × L basis of A (possibly rotated onto B's components).
    basis_a: DMatrix<f64>,
    basis_b: DMatrix<f64>,
    /// Weight of each component (mean explained variance of A and B).
    weights: Vec<f64>,
}

fn slice_norm(basis: &DMatrix<f64>, marker: usize, l: usize) -> f64 {
    basis.view((3 * marker, l), (3, 1)).norm()
}

/// Scores every (B marker, A marker) pair and keeps each B marker's best A marker.
fn match_by_directions(
    a: &MotionSide,
    b: &MotionSide,
    settings: &CorrespondenceSettings,
    d: &Directions,
) -> Correspondence {
    let (ca, cb) = (a.centred(), b.centred());
    let (ea, eb) = (marker_energy(&ca), marker_energy(&cb));
    let (ma, mb) = (
        moving_markers(&ea, settings.min_energy_fraction),
        moving_markers(&eb, settings.min_energy_fraction),
    );
    let l_count = d.weights.len();
    let mut matches = Vec::new();
    for i in (0..eb.len()).filter(|&i| mb[i]) {
        let mut best: Option<(f64, f64, usize)> = None;
        for j in (0..ea.len()).filter(|&j| ma[j]) {
            let (mut num, mut signed, mut den) = (0.0, 0.0, 0.0);
            for l in 0..l_count {
                let (na, nb) = (slice_norm(&d.basis_a, j, l), slice_norm(&d.basis_b, i, l));
                if na < 1e-12 || nb < 1e-12 {
                    continue;
                }
                let dot = d
                    .basis_a
                    .view((3 * j, l), (3, 1))
                    .dot(&d.basis_b.view((3 * i, l), (3, 1)));
                let cos = dot / (na * nb);
                let w = d.weights[l] * na.min(nb);
                num += w * cos.abs();
                signed += w * cos;
                den += w;
            }
            if den <= 0.0 {
                continue;
            }
            let score = num / den;
            if best.is_none_or(|(s, _, _)| score > s) {
                best = Some((score, signed, j));
            }
        }
        if let Some((score, signed, j)) = best {
            matches.push(Match {
                target_marker: i,
                source_marker: j,
                score,
                sign: if signed < 0.0 { -1.0 } else { 1.0 },
                gain: gain(eb[i], ea[j]),
                manual: false,
            });
        }
    }
    Correspondence { matches }
}

fn component_count(pa: &Pca, pb: &Pca, settings: &CorrespondenceSettings) -> usize {
    settings
        .components
        .count(pa)
        .min(settings.components.count(pb))
        .max(1)
}

fn weights(pa: &Pca, pb: &Pca, l: usize) -> Vec<f64> {
    let (xa, xb) = (pa.explained(), pb.explained());
    (0..l).map(|k| 0.5 * (xa[k] + xb[k])).collect()
}

/// Paper mode: component l against component l.
pub fn paper(a: &MotionSide, b: &MotionSide, settings: &CorrespondenceSettings) -> Correspondence {
    let (pa, pb) = (Pca::new(a.markers), Pca::new(b.markers));
    let l = component_count(&pa, &pb, settings);
    let d = Directions {
        basis_a: pa.basis.columns(0, l).into_owned(),
        basis_b: pb.basis.columns(0, l).into_owned(),
        weights: weights(&pa, &pb, l),
    };
    match_by_directions(a, b, settings, &d)
}

/// Dominant period (frames) of a signal by autocorrelation, if it is periodic.
pub fn dominant_period(signal: &[f64], fps: f64) -> Option<usize> {
    let n = signal.len();
    let mean = signal.iter().sum::<f64>() / n.max(1) as f64;
    let x: Vec<f64> = signal.iter().map(|v| v - mean).collect();
    let var: f64 = x.iter().map(|v| v * v).sum();
    if var <= 0.0 {
        return None;
    }
    let min_lag = ((0.25 * fps).round() as usize).max(2);
    let max_lag = n / 2;
    let r = |lag: usize| -> f64 {
        let s: f64 = (0..n - lag).map(|t| x[t] * x[t + lag]).sum();
        s / var * n as f64 / (n - lag) as f64
    };
    // The first local maximum after the correlation has gone negative.
    let mut seen_negative = false;
    let mut best: Option<(usize, f64)> = None;
    for lag in min_lag..max_lag {
        let v = r(lag);
        if v < 0.0 {
            seen_negative = true;
        }
        if seen_negative && v > 0.3 && best.is_none_or(|(_, b)| v > b) {
            best = Some((lag, v));
        } else if best.is_some() && v < best.unwrap().1 - 0.2 {
            break;
        }
    }
    best.map(|(lag, _)| lag)
}

/// One period of the rows of `n`, resampled to `PHASE_SAMPLES` and scaled to unit rms.
fn phase_samples(n: &DMatrix<f64>, period: usize) -> DMatrix<f64> {
    let rows = n.nrows();
    let mut out = DMatrix::from_fn(rows, PHASE_SAMPLES, |r, s| {
        let t = s as f64 * period as f64 / PHASE_SAMPLES as f64;
        let i = (t.floor() as usize).min(n.ncols() - 1);
        let j = (i + 1).min(n.ncols() - 1);
        let a = t - i as f64;
        n[(r, i)] * (1.0 - a) + n[(r, j)] * a
    });
    for r in 0..rows {
        let rms = (out.row(r).iter().map(|v| v * v).sum::<f64>() / PHASE_SAMPLES as f64).sqrt();
        if rms > 1e-12 {
            out.row_mut(r).scale_mut(1.0 / rms);
        }
    }
    out
}

/// Aligned mode: orthogonal Procrustes over circular phase shifts; falls back to paper
/// mode when either clip is not periodic.
pub fn aligned(
    a: &MotionSide,
    b: &MotionSide,
    settings: &CorrespondenceSettings,
) -> Correspondence {
    let Some(al) = alignment(a, b, settings) else {
        return paper(a, b, settings);
    };
    let l = al.components;
    let d = Directions {
        basis_a: al.pca_a.basis.columns(0, l) * al.rotation.transpose(),
        basis_b: al.pca_b.basis.columns(0, l).into_owned(),
        weights: al.pca_b.explained()[..l].to_vec(),
    };
    match_by_directions(a, b, settings, &d)
}

/// The aligned mode's fit of A's leading eigenmotions to B's over one gait cycle.
pub struct Alignment {
    /// The eigen analysis of A's markers.
    pub pca_a: Pca,
    /// The eigen analysis of B's markers.
    pub pca_b: Pca,
    /// Components compared.
    pub components: usize,
    /// R with N_B ≈ R N_A (phase-shifted): B's components in terms of A's.
    pub rotation: DMatrix<f64>,
}

impl Alignment {
    /// B's leading eigenmotions turned into A's components (Rᵀ N_B), for display.
    pub fn b_in_a_components(&self) -> DMatrix<f64> {
        self.rotation.transpose() * self.pca_b.eigenmotion.rows(0, self.components)
    }
}

/// Fits A's leading eigenmotions to B's: a phase shift and a rotation (orthogonal
/// Procrustes) over one dominant period each. `None` when either has no period.
pub fn alignment(
    a: &MotionSide,
    b: &MotionSide,
    settings: &CorrespondenceSettings,
) -> Option<Alignment> {
    let (pa, pb) = (Pca::new(a.markers), Pca::new(b.markers));
    let l = component_count(&pa, &pb, settings);
    let lead = |p: &Pca| p.eigenmotion.row(0).iter().copied().collect::<Vec<_>>();
    let per_a = dominant_period(&lead(&pa), a.fps)?;
    let per_b = dominant_period(&lead(&pb), b.fps)?;
    let na = phase_samples(&pa.eigenmotion.rows(0, l).into_owned(), per_a);
    let nb = phase_samples(&pb.eigenmotion.rows(0, l).into_owned(), per_b);
    let mut best: Option<(f64, DMatrix<f64>)> = None;
    for shift in 0..PHASE_SAMPLES {
        let shifted = DMatrix::from_fn(l, PHASE_SAMPLES, |r, s| {
            na[(r, (s + shift) % PHASE_SAMPLES)]
        });
        let m = &nb * shifted.transpose();
        let svd = m.svd(true, true);
        let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
            continue;
        };
        let rot = u * vt;
        let residual = (&nb - &rot * &shifted).norm_squared();
        if best.as_ref().is_none_or(|(r, _)| residual < *r) {
            best = Some((residual, rot));
        }
    }
    let (_, rotation) = best?;
    Some(Alignment {
        pca_a: pa,
        pca_b: pb,
        components: l,
        rotation,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_period_of_a_sine() {
        let s: Vec<f64> = (0..300)
            .map(|t| (t as f64 * 2.0 * std::f64::consts::PI / 33.0).sin())
            .collect();
        assert_eq!(dominant_period(&s, 30.0), Some(33));
        assert_eq!(dominant_period(&[1.0; 100], 30.0), None);
    }
}
