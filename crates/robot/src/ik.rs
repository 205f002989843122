//! Inverse kinematics for a 6-D TCP pose: damped least squares within the joint limits,
//! from several seeds, with a null-space pull towards the rest configuration.

use glam::{DAffine3, DVec3};
use nalgebra::allocator::Allocator;
use nalgebra::{Const, DefaultAllocator, Dim, Dyn, Matrix6, OMatrix, OVector, U1, U6, Vector6};

use crate::description::RobotDescription;
use crate::kinematics::{Frames, jacobian_into, rotation_error};

/// How hard and how long to look for a solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOptions {
    /// A solution is within this distance of the target, metres.
    pub position_tolerance: f64,
    /// And within this angle, radians.
    pub rotation_tolerance: f64,
    pub max_iterations: usize,
    /// Starting configurations tried: the caller's, the rest pose, then random ones.
    pub seeds: usize,
    /// Damping of the least-squares step (metres-radians); larger is slower but steadier
    /// near singularities.
    pub damping: f64,
    /// Gain of the pull towards the rest pose in the Jacobian's null space.
    pub rest_gain: f64,
    /// Seed of the random starting configurations, so results repeat.
    pub seed: u64,
}

/// Radians: a descent whose steps could not add up to this stops where it is.
const STUCK: f64 = 1e-7;

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            position_tolerance: 1e-4,
            rotation_tolerance: 1e-3,
            max_iterations: 300,
            seeds: 64,
            damping: 0.02,
            rest_gain: 0.05,
            seed: 0,
        }
    }
}

/// A configuration that reaches the target.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    pub q: Vec<f64>,
    pub position_error: f64,
    pub rotation_error: f64,
}

/// Why no configuration reaches the target.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// The closest configuration found, and how far from the target it stays.
    #[error(
        "unreachable: the closest configuration stays {position_error:.4} m and {rotation_error:.4} rad from the target"
    )]
    Unreachable { closest: Vec<f64>, position_error: f64, rotation_error: f64 },
    #[error("{0}")]
    BadInput(String),
}

/// A tiny deterministic generator (SplitMix64) for seed configurations and samples.
pub(crate) struct SplitMix(u64);

impl SplitMix {
    pub(crate) fn new(seed: u64) -> SplitMix {
        SplitMix(seed)
    }

    /// Uniform in [0, 1).
    pub(crate) fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

impl RobotDescription {
    /// Random configurations within the limits, the same for the same seed.
    pub fn random_configurations(&self, count: usize, seed: u64) -> Vec<Vec<f64>> {
        let mut rng = SplitMix(seed ^ 0x5EED_0FC0_FFEE);
        (0..count)
            .map(|_| {
                self.joints.iter().map(|j| j.q_min + (j.q_max - j.q_min) * rng.next_f64()).collect()
            })
            .collect()
    }

    /// Solve for a TCP pose, starting from `initial` (or the rest pose when `None`).
    pub fn inverse_kinematics(
        &self,
        target: DAffine3,
        initial: Option<&[f64]>,
        options: &IkOptions,
    ) -> Result<IkSolution, IkError> {
        if !target.is_finite() {
            return Err(IkError::BadInput("the target pose is not finite".into()));
        }
        if let Some(q) = initial
            && q.len() != self.dof()
        {
            return Err(IkError::BadInput(format!(
                "initial configuration has {} values for {} joints",
                q.len(),
                self.dof()
            )));
        }
        let mut seeds: Vec<Vec<f64>> = initial.map(|q| vec![self.clamped(q)]).unwrap_or_default();
        seeds.push(self.rest.clone());
        seeds.extend(
            self.random_configurations(options.seeds.saturating_sub(seeds.len()), options.seed),
        );
        let mut best: Option<(f64, IkSolution)> = None;
        for seed in seeds {
            let s = self.descend(target, seed, options);
            if s.position_error <= options.position_tolerance
                && s.rotation_error <= options.rotation_tolerance
            {
                return Ok(s);
            }
            // Rank misses by a metre-radian blend, as a person would judge "closest".
            let score = s.position_error + 0.1 * s.rotation_error;
            if best.as_ref().is_none_or(|(b, _)| score < *b) {
                best = Some((score, s));
            }
        }
        let (_, s) = best.ok_or_else(|| IkError::BadInput("no starting configuration".into()))?;
        Err(IkError::Unreachable {
            closest: s.q,
            position_error: s.position_error,
            rotation_error: s.rotation_error,
        })
    }

    fn clamped(&self, q: &[f64]) -> Vec<f64> {
        q.iter().zip(&self.joints).map(|(&v, j)| v.clamp(j.q_min, j.q_max)).collect()
    }

    /// Damped least-squares descent from one seed; it stops when the steps are so small
    /// that all the iterations left together could not move a joint by [`STUCK`]. A
    /// 7-joint arm (the Panda) descends in fixed-size matrices on the stack, any other in
    /// dynamic ones: the same steps, none of the allocations a descent of 300 iterations
    /// from 64 seeds would make.
    fn descend(&self, target: DAffine3, q: Vec<f64>, o: &IkOptions) -> IkSolution {
        match self.dof() {
            7 => self.descend_in(target, q, o, Const::<7>),
            n => self.descend_in(target, q, o, Dyn(n)),
        }
    }

    fn descend_in<N: Dim>(
        &self,
        target: DAffine3,
        mut q: Vec<f64>,
        o: &IkOptions,
        n: N,
    ) -> IkSolution
    where
        DefaultAllocator: Allocator<U6, N> + Allocator<N, U6> + Allocator<N>,
    {
        let error = |tcp: DAffine3| {
            (target.translation - tcp.translation, rotation_error(tcp.matrix3, target.matrix3))
        };
        let chain = self.chain();
        let mut frames = Frames::default();
        let mut j = OMatrix::<f64, U6, N>::zeros_generic(U6, n);
        for _ in 0..o.max_iterations {
            // One forward pass gives both the error and the Jacobian.
            chain.frames_into(&q, &mut frames);
            let (ep, er) = error(frames.tcp);
            if ep.length() <= o.position_tolerance && er.length() <= o.rotation_tolerance {
                break;
            }
            // Keep each step within the range where the linearisation holds.
            let ep = ep.clamp_length_max(0.1);
            let er = er.clamp_length_max(0.5);
            let e = Vector6::new(ep.x, ep.y, ep.z, er.x, er.y, er.z);
            jacobian_into(&frames, &mut j);
            // Damping fades as the target nears, so the last steps are Gauss-Newton fast;
            // far away (and so near singular directions) it keeps steps steady.
            let size = e.norm();
            let lambda = o.damping * size / (size + 0.01);
            let jjt: Matrix6<f64> =
                &j * j.transpose() + Matrix6::identity() * (lambda * lambda + 1e-12);
            // The damped step J+ e plus the pull towards the rest pose r projected onto the
            // Jacobian's null space, (I - J+ J) r, is r + J^T w with (J J^T) w = e - J r: one
            // solve of the symmetric positive 6 x 6 system instead of forming its inverse.
            let rest = OVector::<f64, N>::from_iterator_generic(
                n,
                U1,
                q.iter().zip(&self.rest).map(|(a, r)| o.rest_gain * (r - a)),
            );
            let Some(cholesky) = jjt.cholesky() else { break };
            let w = cholesky.solve(&(e - &j * &rest));
            let mut dq: OVector<f64, N> = rest + j.transpose() * w;
            let largest = dq.amax();
            if largest > 0.5 {
                dq *= 0.5 / largest;
            }
            let mut moved = 0.0f64;
            for (i, v) in q.iter_mut().enumerate() {
                let limit = &self.joints[i];
                let next = (*v + dq[i]).clamp(limit.q_min, limit.q_max);
                moved = moved.max((next - *v).abs());
                *v = next;
            }
            // Stuck (against the joint limits, or at a minimum short of the target): the
            // iterations left could move no joint by more than this in all.
            if moved * (o.max_iterations as f64) < STUCK {
                break;
            }
        }
        chain.frames_into(&q, &mut frames);
        let (ep, er) = error(frames.tcp);
        IkSolution { q, position_error: ep.length(), rotation_error: er.length() }
    }
}

/// A TCP pose from a position and a gripper orientation given as extrinsic XYZ Euler angles
/// in degrees (the planner's `move(pos, euler)`).
pub fn pose_from_euler_degrees(pos: DVec3, euler: [f64; 3]) -> DAffine3 {
    let [x, y, z] = euler.map(f64::to_radians);
    DAffine3::from_rotation_translation(glam::DQuat::from_euler(glam::EulerRot::ZYX, z, y, x), pos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_reachable_poses_are_reached() {
        let panda = RobotDescription::panda();
        let options = IkOptions::default();
        let mut worst = (0.0f64, 0.0f64);
        for (k, q) in panda.random_configurations(100, 7).into_iter().enumerate() {
            let target = panda.fk(&q);
            let s = panda
                .inverse_kinematics(target, None, &IkOptions { seed: k as u64, ..options })
                .unwrap_or_else(|e| panic!("pose {k} from {q:?}: {e}"));
            let reached = panda.fk(&s.q);
            let dp = (reached.translation - target.translation).length();
            let dr = rotation_error(reached.matrix3, target.matrix3).length();
            assert!(dp < 1e-3 && dr < 0.01, "pose {k}: {dp} m, {dr} rad");
            for (v, j) in s.q.iter().zip(&panda.joints) {
                assert!((j.q_min..=j.q_max).contains(v), "pose {k}: {v} outside the limits");
            }
            worst = (worst.0.max(dp), worst.1.max(dr));
        }
        println!("worst residual: {:.2e} m, {:.2e} rad", worst.0, worst.1);
    }

    #[test]
    fn a_pose_beyond_the_reach_is_unreachable_with_its_residual() {
        let panda = RobotDescription::panda();
        let target = pose_from_euler_degrees(DVec3::new(1.2, 0.0, 0.333), [180.0, 0.0, 0.0]);
        match panda.inverse_kinematics(target, None, &IkOptions::default()) {
            Err(IkError::Unreachable { position_error, .. }) => {
                // The shoulder is at 0.333 m; the arm reaches about 0.855 m beyond it.
                assert!(position_error > 0.2, "{position_error}");
            }
            other => panic!("expected unreachable, got {other:?}"),
        }
    }

    #[test]
    fn the_same_target_and_seed_give_the_same_solution() {
        let panda = RobotDescription::panda();
        let target = pose_from_euler_degrees(DVec3::new(0.4, 0.2, 0.3), [180.0, 0.0, 30.0]);
        let a = panda.inverse_kinematics(target, None, &IkOptions::default()).unwrap();
        let b = panda.inverse_kinematics(target, None, &IkOptions::default()).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn a_wrong_length_start_is_a_clear_error() {
        let panda = RobotDescription::panda();
        let e = panda
            .inverse_kinematics(DAffine3::IDENTITY, Some(&[0.0; 3]), &IkOptions::default())
            .unwrap_err();
        assert!(e.to_string().contains("3 values for 7 joints"), "{e}");
    }
}
