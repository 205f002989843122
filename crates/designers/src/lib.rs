//! The designers that need no model and do no IO, so the core (`pipeline`) may use them:
//!
//! - [`offline`]: the deterministic designer used when no model is configured: rules from a
//!   task's affordance and scene dimensions, the reference the model designs are compared to.
//! - [`plan`]: the offline planner, the starting plan for a tool (or for the gripper alone)
//!   from the scene's geometry, the task's assets and the tool's shape.
//! - [`shapes`]: the offline stand-in for text-to-3D, a mesh from the prompt's nouns built
//!   with our own geometry.
//! - [`retrieval`]: the retrieval baseline's library of everyday tools, ranked by BM25.
//!
//! The model-backed agents and their clients live in `agents`, which only the drivers use.

pub mod offline;
pub mod plan;
pub mod retrieval;
pub mod shapes;

pub use offline::{Design, DesignError, DesignResult, GraspHint, design, design_for, grasp_hint};
pub use plan::{ToolShape, initial_plan, no_tool_plan};
