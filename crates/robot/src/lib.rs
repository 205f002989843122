//! Robot arms as data (modified DH rows, limits, the hand) with forward kinematics, the
//! geometric Jacobian and inverse kinematics. Synchronous, no IO beyond parsing JSON text.

pub mod description;
pub mod ik;
pub mod kinematics;

pub use description::{DescriptionError, Dh, Hand, Joint, RobotDescription};
pub use ik::{IkError, IkOptions, IkSolution, pose_from_euler_degrees};
pub use kinematics::{Frames, dh_transform, rotation_error};
