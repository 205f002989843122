//! A robot arm as data: modified Denavit-Hartenberg rows, limits, the hand; read from JSON.

use serde::{Deserialize, Serialize};

/// One modified-DH (Craig) transform: rotate `alpha` about X, move `a` along X, then turn
/// the joint about Z and move `d` along Z.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dh {
    pub a: f64,
    pub d: f64,
    pub alpha: f64,
}

/// A revolute joint with its DH row and limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Joint {
    pub a: f64,
    pub d: f64,
    pub alpha: f64,
    pub q_min: f64,
    pub q_max: f64,
    /// Velocity limit, rad/s.
    pub velocity: f64,
    /// Torque limit, N m.
    pub torque: f64,
}

impl Joint {
    pub fn dh(&self) -> Dh {
        Dh { a: self.a, d: self.d, alpha: self.alpha }
    }
}

/// The parallel gripper on the flange.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hand {
    /// Turn of the hand about the flange's Z axis, degrees.
    pub yaw_deg: f64,
    /// Tool centre point (between the fingertips) past the flange, metres.
    pub tcp_offset: f64,
    /// Finger joints past the flange, metres.
    pub finger_origin: f64,
    /// Travel of each finger, metres (the opening is twice this).
    pub finger_travel: f64,
    /// Force each finger squeezes with when grasping, N (the Panda's hand allows up to 70).
    pub finger_force: f64,
}

/// A capsule fixed to a frame: the segment `a`..`b` swept by a ball of `radius`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Capsule {
    pub a: [f64; 3],
    pub b: [f64; 3],
    pub radius: f64,
}

/// The arm's collision model for planning.
///
/// Link `k` (0 the base, `n` the last link) is a capsule from its frame's origin to the
/// next frame's origin, which modified DH puts at a fixed point of link `k`'s frame
/// whatever the joint angles, so the skeleton follows from the DH table and only radii
/// are data. The hand adds capsules in its own frame (the flange turned by the hand's yaw).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionModel {
    /// One radius per link, base first: n + 1 values.
    pub link_radii: Vec<f64>,
    /// The base capsule starts this high, so that it does not touch the floor it stands on.
    #[serde(default)]
    pub base_from: f64,
    /// The hand's body (palm), in the hand frame.
    pub hand: Vec<Capsule>,
    /// The fingers, wide open, in the hand frame: for planning only (a simulator has the
    /// real finger bodies, and nothing may sit between the fingers where objects go).
    #[serde(default)]
    pub fingers: Vec<Capsule>,
}

/// What the simulator needs beyond kinematics: masses and the joint controllers' gains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dynamics {
    /// Mass of links 1..=n, kg (the last includes the hand).
    pub link_masses: Vec<f64>,
    pub finger_mass: f64,
    /// Position gains, N m / rad, one per joint.
    pub kp: Vec<f64>,
    /// Velocity gains, N m s / rad.
    pub kv: Vec<f64>,
    pub finger_kp: f64,
    pub finger_kv: f64,
}

/// A serial arm with a parallel gripper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotDescription {
    pub name: String,
    #[serde(default)]
    pub source: String,
    pub joints: Vec<Joint>,
    pub flange: Dh,
    pub hand: Hand,
    /// A comfortable configuration the IK is pulled towards.
    pub rest: Vec<f64>,
    pub collision: CollisionModel,
    pub dynamics: Dynamics,
}

/// A robot file that cannot be used, with the field and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {rule}")]
pub struct DescriptionError {
    pub path: String,
    pub rule: String,
}

impl RobotDescription {
    /// The Franka Panda of `assets/robots/panda.json`.
    pub fn panda() -> RobotDescription {
        // The asset is part of the build and checked by a test; it cannot fail to parse.
        RobotDescription::from_json(include_str!("../../../assets/robots/panda.json"))
            .unwrap_or_else(|e| unreachable!("assets/robots/panda.json: {e}"))
    }

    pub fn from_json(text: &str) -> Result<RobotDescription, DescriptionError> {
        let mut de = serde_json::Deserializer::from_str(text);
        let robot: RobotDescription = Deserialize::deserialize(&mut de)
            .map_err(|e| DescriptionError { path: String::new(), rule: e.to_string() })?;
        robot.validate()?;
        Ok(robot)
    }

    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    pub fn validate(&self) -> Result<(), DescriptionError> {
        let err = |path: String, rule: &str| Err(DescriptionError { path, rule: rule.to_string() });
        if self.joints.is_empty() || self.joints.len() > 12 {
            return err("joints".into(), "an arm has 1 to 12 joints");
        }
        for (i, j) in self.joints.iter().enumerate() {
            let values = [j.a, j.d, j.alpha, j.q_min, j.q_max, j.velocity, j.torque];
            if values.iter().any(|v| !v.is_finite()) {
                return err(format!("joints[{i}]"), "every number must be finite");
            }
            if j.q_min >= j.q_max {
                return err(format!("joints[{i}].q_max"), "q_max must be greater than q_min");
            }
            if j.velocity <= 0.0 || j.torque <= 0.0 {
                return err(format!("joints[{i}]"), "velocity and torque limits must be positive");
            }
        }
        if self.rest.len() != self.joints.len() {
            return err("rest".into(), "rest needs one value per joint");
        }
        for (i, (q, j)) in self.rest.iter().zip(&self.joints).enumerate() {
            if !(j.q_min..=j.q_max).contains(q) {
                return err(format!("rest[{i}]"), "rest must lie within the joint limits");
            }
        }
        let c = &self.collision;
        if c.link_radii.len() != self.joints.len() + 1 {
            return err("collision.link_radii".into(), "one radius per link and one for the base");
        }
        if c.link_radii
            .iter()
            .chain(c.hand.iter().map(|h| &h.radius))
            .any(|r| !(r.is_finite() && *r > 0.0))
        {
            return err("collision".into(), "radii must be positive and finite");
        }
        let dy = &self.dynamics;
        let n = self.joints.len();
        if dy.link_masses.len() != n || dy.kp.len() != n || dy.kv.len() != n {
            return err("dynamics".into(), "link_masses, kp and kv need one value per joint");
        }
        let positive = dy.link_masses.iter().chain(&dy.kp).chain(&dy.kv).chain([
            &dy.finger_mass,
            &dy.finger_kp,
            &dy.finger_kv,
        ]);
        if positive.into_iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return err("dynamics".into(), "masses and gains must be positive and finite");
        }
        let h = &self.hand;
        if ![h.yaw_deg, h.tcp_offset, h.finger_origin, h.finger_travel, h.finger_force]
            .iter()
            .all(|v| v.is_finite())
            || h.finger_travel <= 0.0
            || h.finger_force <= 0.0
        {
            return err("hand".into(), "hand numbers must be finite, travel and force positive");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panda_json() -> serde_json::Value {
        serde_json::from_str(include_str!("../../../assets/robots/panda.json")).unwrap()
    }

    #[test]
    fn the_panda_file_is_valid() {
        let p = RobotDescription::panda();
        assert_eq!(p.dof(), 7);
        assert_eq!(p.hand.finger_travel * 2.0, 0.08);
    }

    #[test]
    fn bad_robot_files_name_the_field() {
        type Mutation = Box<dyn Fn(&mut serde_json::Value)>;
        let cases: Vec<(Mutation, &str)> = vec![
            (Box::new(|v| v["joints"][3]["q_max"] = serde_json::json!(-4.0)), "joints[3].q_max"),
            (Box::new(|v| v["rest"][6] = serde_json::json!(9.0)), "rest[6]"),
            (Box::new(|v| v["rest"] = serde_json::json!([0.0])), "rest"),
            (Box::new(|v| v["joints"] = serde_json::json!([])), "joints"),
            (Box::new(|v| v["hand"]["finger_force"] = serde_json::json!(0.0)), "hand"),
            (Box::new(|v| v["joints"][0]["mass"] = serde_json::json!(1.0)), "unknown field `mass`"),
        ];
        for (mutate, needle) in cases {
            let mut v = panda_json();
            mutate(&mut v);
            let e = RobotDescription::from_json(&v.to_string()).unwrap_err().to_string();
            assert!(e.contains(needle), "{needle}: {e}");
        }
    }
}
