//! Rotation helpers shared by import, DOF extraction and export: Euler angles in any
//! channel order (ALGORITHM.md §1), continuity across frames, rotation means and the
//! yaw (heading) part of a rotation. f64 throughout (glam's `D*` types); the engine
//! never converts to f32: the app does, where it builds render geometry.

use glam::{DMat3, DQuat, DVec3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// One principal axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Axis {
    /// The x axis (a character's left in the demo assets).
    X,
    /// The y axis: up.
    Y,
    /// The z axis (a character's forward in the demo assets).
    Z,
}

impl Axis {
    /// 0, 1 or 2.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }

    /// The unit vector along the axis.
    pub fn unit(self) -> DVec3 {
        match self {
            Axis::X => DVec3::X,
            Axis::Y => DVec3::Y,
            Axis::Z => DVec3::Z,
        }
    }

    /// `X`, `Y` or `Z`, as BVH channel names spell it.
    pub fn letter(self) -> char {
        match self {
            Axis::X => 'X',
            Axis::Y => 'Y',
            Axis::Z => 'Z',
        }
    }

    /// The axis of a letter (either case); `None` for any other.
    pub fn from_letter(c: char) -> Option<Axis> {
        match c.to_ascii_uppercase() {
            'X' => Some(Axis::X),
            'Y' => Some(Axis::Y),
            'Z' => Some(Axis::Z),
            _ => None,
        }
    }

    /// The rotation by `angle` radians about this axis.
    pub fn rotation(self, angle: f64) -> DQuat {
        DQuat::from_axis_angle(self.unit(), angle)
    }
}

/// The order of three Euler channels, `R = R_a0(θ0) · R_a1(θ1) · R_a2(θ2)` (BVH order).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct EulerOrder(pub [Axis; 3]);

impl EulerOrder {
    /// The order glTF rotations are expressed in (ALGORITHM.md §1): Z, X, Y.
    pub const ZXY: EulerOrder = EulerOrder([Axis::Z, Axis::X, Axis::Y]);

    /// Whether the three axes are distinct (a Tait–Bryan order).
    pub fn is_valid(self) -> bool {
        let [a, b, c] = self.0;
        a != b && b != c && a != c
    }

    /// The three letters, `ZXY` for example.
    pub fn name(self) -> String {
        self.0.iter().map(|a| a.letter()).collect()
    }

    /// The rotation of three angles (radians) in this order.
    pub fn to_quat(self, angles: [f64; 3]) -> DQuat {
        self.0[0].rotation(angles[0])
            * self.0[1].rotation(angles[1])
            * self.0[2].rotation(angles[2])
    }

    /// Decomposes `q` into angles in this order; of the two solutions, the one nearest
    /// `near` (modulo 2π per angle), then unwrapped to lie within π of `near`.
    pub fn from_quat_near(self, q: DQuat, near: [f64; 3]) -> [f64; 3] {
        let (a, b) = self.decompose(q);
        let pick = if angle_distance(a, near) <= angle_distance(b, near) {
            a
        } else {
            b
        };
        [
            unwrap_near(pick[0], near[0]),
            unwrap_near(pick[1], near[1]),
            unwrap_near(pick[2], near[2]),
        ]
    }

    /// Decomposes `q` with the middle angle in [-π/2, π/2].
    pub fn from_quat(self, q: DQuat) -> [f64; 3] {
        self.decompose(q).0
    }

    /// The two Euler solutions of a rotation for a Tait–Bryan order.
    fn decompose(self, q: DQuat) -> ([f64; 3], [f64; 3]) {
        let m = DMat3::from_quat(q.normalize());
        // r(row, col)
        let r = |i: usize, j: usize| m.col(j)[i];
        let [i, j, k] = self.0.map(Axis::index);
        // +1 for cyclic orders (XYZ, YZX, ZXY).
        let eps = if (j + 3 - i) % 3 == 1 { 1.0 } else { -1.0 };
        let sb = (eps * r(i, k)).clamp(-1.0, 1.0);
        let b = sb.asin();
        let (a, c) = if sb.abs() < 1.0 - 1e-12 {
            (
                (-eps * r(j, k)).atan2(r(k, k)),
                (-eps * r(i, j)).atan2(r(i, i)),
            )
        } else {
            // Gimbal lock: only a ± c is determined; put it all on the first angle.
            ((eps * r(k, j)).atan2(r(j, j)), 0.0)
        };
        let first = [a, b, c];
        let second = [wrap_pi(a + PI), wrap_pi(PI - b), wrap_pi(c + PI)];
        (first, second)
    }

    /// The local axes of the three channels at the given angles, in the frame the
    /// rotation is applied in: axis k is `R_a0 ... R_a(k-1) · e_ak`.
    pub fn channel_axes(self, angles: [f64; 3]) -> [DVec3; 3] {
        let q0 = self.0[0].rotation(angles[0]);
        let q1 = q0 * self.0[1].rotation(angles[1]);
        [
            self.0[0].unit(),
            q0 * self.0[1].unit(),
            q1 * self.0[2].unit(),
        ]
    }
}

/// Wraps an angle into (-π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let mut w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w += 2.0 * PI;
    }
    w
}

/// The angle `a + 2πk` nearest `reference`.
pub fn unwrap_near(a: f64, reference: f64) -> f64 {
    reference + wrap_pi(a - reference)
}

fn angle_distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| wrap_pi(a[k] - b[k]).abs()).sum()
}

/// Mean rotation: sign-aligned, normalised quaternion average (a good approximation of
/// the Karcher mean for the spreads found in a clip), refined by two re-alignments.
pub fn mean_rotation(rotations: &[DQuat]) -> DQuat {
    let Some(&first) = rotations.first() else {
        return DQuat::IDENTITY;
    };
    let mut mean = first;
    for _ in 0..3 {
        let mut sum = glam::DVec4::ZERO;
        for q in rotations {
            let v = glam::DVec4::from(*q);
            let m = glam::DVec4::from(mean);
            sum += if v.dot(m) < 0.0 { -v } else { v };
        }
        if sum.length_squared() < 1e-24 {
            return mean;
        }
        mean = DQuat::from_vec4(sum.normalize());
    }
    mean
}

/// The twist angle of `q` about the +Y axis (swing–twist decomposition): the heading
/// of a rotation. Undefined for a pure 180° swing, where it returns `fallback`.
pub fn yaw_of(q: DQuat, fallback: f64) -> f64 {
    let (w, y) = (q.w, q.y);
    if w * w + y * y < 1e-10 {
        return fallback;
    }
    2.0 * y.atan2(w)
}

/// Makes consecutive quaternions sign-continuous (q and -q are the same rotation).
pub fn make_sign_continuous(quats: &mut [DQuat]) {
    for k in 1..quats.len() {
        if quats[k].dot(quats[k - 1]) < 0.0 {
            quats[k] = -quats[k];
        }
    }
}

/// Unwraps a sequence of angles so that no step exceeds π.
pub fn unwrap_sequence(angles: &mut [f64]) {
    for k in 1..angles.len() {
        angles[k] = unwrap_near(angles[k], angles[k - 1]);
    }
}

/// Centred moving average with a window of `half_width` frames each side, clamped at
/// the ends.
pub fn smooth(values: &[f64], half_width: usize) -> Vec<f64> {
    let n = values.len();
    (0..n)
        .map(|k| {
            let lo = k.saturating_sub(half_width);
            let hi = (k + half_width + 1).min(n);
            values[lo..hi].iter().sum::<f64>() / (hi - lo) as f64
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const ORDERS: [[Axis; 3]; 6] = [
        [Axis::X, Axis::Y, Axis::Z],
        [Axis::X, Axis::Z, Axis::Y],
        [Axis::Y, Axis::X, Axis::Z],
        [Axis::Y, Axis::Z, Axis::X],
        [Axis::Z, Axis::X, Axis::Y],
        [Axis::Z, Axis::Y, Axis::X],
    ];

    #[test]
    fn euler_round_trips_in_every_order() {
        let samples = [
            [0.3, -0.7, 1.2],
            [-2.5, 1.4, 0.1],
            [3.0, -0.2, -3.0],
            [0.0, 0.0, 0.0],
        ];
        for order in ORDERS.map(EulerOrder) {
            for angles in samples {
                let q = order.to_quat(angles);
                let back = order.from_quat(q);
                let q2 = order.to_quat(back);
                assert!(
                    q.dot(q2).abs() > 1.0 - 1e-12,
                    "{order:?} {angles:?} -> {back:?}"
                );
                for k in 0..3 {
                    assert!(
                        (back[k] - angles[k]).abs() < 1e-9,
                        "{order:?} {angles:?} {back:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn gimbal_lock_still_reproduces_the_rotation() {
        for order in ORDERS.map(EulerOrder) {
            let q = order.to_quat([0.4, std::f64::consts::FRAC_PI_2, -0.3]);
            let back = order.from_quat(q);
            assert!(q.dot(order.to_quat(back)).abs() > 1.0 - 1e-9);
        }
    }

    #[test]
    fn near_solution_follows_a_continuous_path() {
        let order = EulerOrder([Axis::Z, Axis::X, Axis::Y]);
        let mut prev = [0.0; 3];
        for k in 0..200 {
            let t = k as f64 * 0.05;
            let truth = [t, 0.5 * (t * 0.7).sin(), -t * 0.5];
            let got = order.from_quat_near(order.to_quat(truth), prev);
            for c in 0..3 {
                assert!(
                    (got[c] - truth[c]).abs() < 1e-8,
                    "frame {k}: {got:?} vs {truth:?}"
                );
            }
            prev = got;
        }
    }

    #[test]
    fn yaw_recovers_heading_under_a_tilt() {
        let q = DQuat::from_rotation_y(1.1) * DQuat::from_rotation_x(1.5);
        assert!((yaw_of(q, 0.0) - 1.1).abs() < 1e-12);
    }

    #[test]
    fn mean_rotation_of_symmetric_spread_is_the_centre() {
        let c = DQuat::from_rotation_z(0.8);
        let qs = [
            c * DQuat::from_rotation_x(0.2),
            c * DQuat::from_rotation_x(-0.2),
        ];
        assert!(mean_rotation(&qs).dot(c).abs() > 1.0 - 1e-12);
    }
}
