//! Robot arms as data (modified DH rows, limits, the hand, a capsule collision model) with
//! forward kinematics, the geometric Jacobian, inverse kinematics, collision checks against
//! a static scene and joint-space motion planning. Synchronous, no IO beyond parsing JSON.

pub mod collision;
pub mod description;
pub mod ik;
pub mod kinematics;
pub mod planning;

pub use collision::{Attached, CollisionScene, Obstacle, pose as parry_pose};
pub use description::{
    Capsule, CollisionModel, DescriptionError, Dh, Hand, Joint, RobotDescription,
};
pub use ik::{IkError, IkOptions, IkSolution, pose_from_euler_degrees};
pub use kinematics::{Frames, dh_transform, rotation_error};
pub use planning::{PlanError, PlanOptions, Trajectory};
