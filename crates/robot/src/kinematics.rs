//! Forward kinematics and the geometric Jacobian of a serial arm (modified DH).

use glam::{DAffine3, DMat3, DVec3};
use nalgebra::{DMatrix, Dim, Matrix, StorageMut};

use crate::description::{Dh, RobotDescription};

/// The modified-DH transform of one row with joint angle `q`.
pub fn dh_transform(dh: Dh, q: f64) -> DAffine3 {
    DAffine3::from_rotation_x(dh.alpha)
        * DAffine3::from_translation(DVec3::new(dh.a, 0.0, 0.0))
        * DAffine3::from_rotation_z(q)
        * DAffine3::from_translation(DVec3::new(0.0, 0.0, dh.d))
}

/// Every frame of the arm for one configuration.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Frames {
    /// Base-to-link transforms of links 1..=n (after each joint's turn).
    pub links: Vec<DAffine3>,
    /// Each joint's axis (the link frame's Z) and a point on it, in the base frame.
    pub axes: Vec<(DVec3, DVec3)>,
    pub flange: DAffine3,
    /// The tool centre point between the fingertips, Z pointing out of the hand.
    pub tcp: DAffine3,
}

impl RobotDescription {
    /// Frames for configuration `q` (one angle per joint, radians).
    pub fn frames(&self, q: &[f64]) -> Frames {
        let mut t = DAffine3::IDENTITY;
        let mut links = Vec::with_capacity(self.joints.len());
        let mut axes = Vec::with_capacity(self.joints.len());
        for (joint, &angle) in self.joints.iter().zip(q) {
            let dh = joint.dh();
            let before = t
                * DAffine3::from_rotation_x(dh.alpha)
                * DAffine3::from_translation(DVec3::new(dh.a, 0.0, 0.0));
            axes.push((before.matrix3.z_axis, before.translation));
            t = before
                * DAffine3::from_rotation_z(angle)
                * DAffine3::from_translation(DVec3::new(0.0, 0.0, dh.d));
            links.push(t);
        }
        let flange = t * dh_transform(self.flange, 0.0);
        let tcp = flange
            * DAffine3::from_rotation_z(self.hand.yaw_deg.to_radians())
            * DAffine3::from_translation(DVec3::new(0.0, 0.0, self.hand.tcp_offset));
        Frames { links, axes, flange, tcp }
    }

    /// The arm's fixed transforms, for working out many configurations' frames.
    pub(crate) fn chain(&self) -> Chain {
        Chain {
            joints: self
                .joints
                .iter()
                .map(|joint| {
                    let (sin, cos) = joint.alpha.sin_cos();
                    (cos, sin, joint.a, joint.d)
                })
                .collect(),
            flange: dh_transform(self.flange, 0.0),
            hand: DAffine3::from_rotation_z(self.hand.yaw_deg.to_radians()),
            tcp: DAffine3::from_translation(DVec3::new(0.0, 0.0, self.hand.tcp_offset)),
        }
    }

    /// The tool centre point's pose.
    pub fn fk(&self, q: &[f64]) -> DAffine3 {
        self.frames(q).tcp
    }

    /// The 6 x n geometric Jacobian of the TCP: rows are linear then angular velocity in the
    /// base frame, per unit joint velocity.
    pub fn jacobian(&self, q: &[f64]) -> DMatrix<f64> {
        self.jacobian_at(&self.frames(q))
    }

    /// [`RobotDescription::jacobian`] from frames already computed for the configuration.
    pub fn jacobian_at(&self, f: &Frames) -> DMatrix<f64> {
        let mut j = DMatrix::zeros(6, self.joints.len());
        jacobian_into(f, &mut j);
        j
    }
}

/// An arm's fixed parts, for working out many configurations' frames fast: per joint the
/// cosine and sine of its DH twist and its two offsets, then the flange and the hand. Each
/// DH factor is applied for what it is (a turn about one axis, a shift along one) instead
/// of as a full 3 x 4 product, a fifth of the arithmetic; the frames agree with
/// [`RobotDescription::frames`] to rounding, not to the bit, so only the IK's descent uses
/// them (its answer is judged against a tolerance ten orders above that).
pub(crate) struct Chain {
    joints: Vec<(f64, f64, f64, f64)>,
    flange: DAffine3,
    hand: DAffine3,
    tcp: DAffine3,
}

impl Chain {
    /// The frames for configuration `q` into `out`, reusing its buffers.
    pub(crate) fn frames_into(&self, q: &[f64], out: &mut Frames) {
        out.links.clear();
        out.axes.clear();
        let (mut x, mut y, mut z, mut o) = (DVec3::X, DVec3::Y, DVec3::Z, DVec3::ZERO);
        for (&(cos_twist, sin_twist, a, d), &angle) in self.joints.iter().zip(q) {
            // Turn about X by the twist, then shift along the new X by a.
            (y, z) = (y * cos_twist + z * sin_twist, z * cos_twist - y * sin_twist);
            o += x * a;
            out.axes.push((z, o));
            // Turn about Z by the joint's angle, then shift along Z by d.
            let (sin, cos) = angle.sin_cos();
            (x, y) = (x * cos + y * sin, y * cos - x * sin);
            o += z * d;
            out.links.push(DAffine3::from_cols(x, y, z, o));
        }
        let t = *out.links.last().unwrap_or(&DAffine3::IDENTITY);
        out.flange = t * self.flange;
        out.tcp = out.flange * self.hand * self.tcp;
    }
}

/// The geometric Jacobian of `f`'s TCP into `j` (6 rows, a column per joint), for any
/// matrix storage: the IK's fixed-size one for a 7-joint arm, a dynamic one otherwise.
pub(crate) fn jacobian_into<R: Dim, C: Dim, S: StorageMut<f64, R, C>>(
    f: &Frames,
    j: &mut Matrix<f64, R, C, S>,
) {
    let p = f.tcp.translation;
    for (i, &(z, o)) in f.axes.iter().enumerate() {
        let v = z.cross(p - o);
        for r in 0..3 {
            j[(r, i)] = v[r];
            j[(r + 3, i)] = z[r];
        }
    }
}

/// The rotation taking `from` to `to` as an axis-angle vector (axis times angle), in the
/// frame of `to`'s parent.
pub fn rotation_error(from: DMat3, to: DMat3) -> DVec3 {
    let r = glam::DQuat::from_mat3(&(to * from.transpose())).normalize();
    // Take the short way round.
    let r = if r.w < 0.0 { -r } else { r };
    let (axis, angle) = r.to_axis_angle();
    if angle.is_finite() { axis * angle } else { DVec3::ZERO }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ik_chain_frames_are_the_dh_products_to_rounding() {
        let panda = RobotDescription::panda();
        let chain = panda.chain();
        let mut fast = Frames::default();
        for q in panda.random_configurations(200, 11) {
            let exact = panda.frames(&q);
            chain.frames_into(&q, &mut fast);
            let close = |a: DAffine3, b: DAffine3| {
                a.to_cols_array().iter().zip(b.to_cols_array()).all(|(x, y)| (x - y).abs() < 1e-12)
            };
            assert!(close(fast.tcp, exact.tcp), "{q:?}: {} vs {}", fast.tcp, exact.tcp);
            assert!(close(fast.flange, exact.flange));
            for (a, b) in fast.links.iter().zip(&exact.links) {
                assert!(close(*a, *b), "{q:?}: {a} vs {b}");
            }
            for ((za, oa), (zb, ob)) in fast.axes.iter().zip(&exact.axes) {
                assert!((*za - *zb).length() < 1e-12 && (*oa - *ob).length() < 1e-12);
            }
        }
        // A twist of a quarter turn the wrong way round moves the TCP by centimetres.
        let mut wrong = panda.clone();
        wrong.joints[3].alpha = -wrong.joints[3].alpha;
        wrong.chain().frames_into(&panda.rest, &mut fast);
        assert!((fast.tcp.translation - panda.fk(&panda.rest).translation).length() > 0.01);
    }

    #[test]
    fn the_zero_configuration_flange_is_where_the_dh_table_puts_it() {
        let panda = RobotDescription::panda();
        let f = panda.frames(&[0.0; 7]);
        // x: a4 + a5 + a7 = 0.0825 - 0.0825 + 0.088; z: d1 + d3 + d5 - d_flange.
        let expected = DVec3::new(0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107);
        assert!((f.flange.translation - expected).length() < 1e-6, "{}", f.flange.translation);
        // The flange points straight down at zero.
        assert!((f.flange.matrix3.z_axis - DVec3::NEG_Z).length() < 1e-9);
        let tcp = f.tcp.translation;
        assert!((tcp - (expected - DVec3::Z * 0.1034)).length() < 1e-6, "{tcp}");
    }

    #[test]
    fn the_jacobian_matches_finite_differences() {
        let panda = RobotDescription::panda();
        let q = [0.3, -0.5, 0.2, -2.0, 0.4, 1.8, -0.3];
        let j = panda.jacobian(&q);
        let h = 1e-6;
        let base = panda.fk(&q);
        for i in 0..7 {
            let mut dq = q;
            dq[i] += h;
            let moved = panda.fk(&dq);
            let v = (moved.translation - base.translation) / h;
            let w = rotation_error(base.matrix3, moved.matrix3) / h;
            for r in 0..3 {
                assert!(
                    (j[(r, i)] - v[r]).abs() < 1e-5,
                    "linear {r},{i}: {} vs {}",
                    j[(r, i)],
                    v[r]
                );
                assert!((j[(r + 3, i)] - w[r]).abs() < 1e-5, "angular {r},{i}");
            }
        }
    }
}
