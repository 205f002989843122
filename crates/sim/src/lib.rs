//! Rigid-body simulation with rapier: a scene built from data (ground, fixed and free
//! objects) and the robot arm as a fixed-base multibody whose joints are position motors
//! with the robot's gains and torque limits, and force-limited prismatic fingers that hold
//! by friction. Synchronous and deterministic: the same scene and commands give the same
//! numbers on the same build.

pub mod actions;
pub mod profile;
pub mod rollout;
pub mod scene;
pub mod sweep;
pub mod world;

pub use actions::{ActionError, ActionOptions, Actor, Held};
pub use rollout::{
    Action, ActionStatus, ContactEvent, Frame, PoseRecord, RolloutResult, rollout,
    rollout_with_meshes,
};
pub use scene::{MaterialSolver, ObjectSpec, RobotSpec, SceneError, SceneSpec, ShapeSpec};
pub use world::{Arm, MeshProvider, SceneMesh, World};
