//! The agents that design a tool for a task and plan its use. So far only the offline
//! designer ([`offline`]): deterministic rules from a task's affordance and scene
//! dimensions, no model. Model-backed designer, critic and planner agents come later.

pub mod offline;

pub use offline::{Design, DesignError, DesignResult, GraspHint, design, design_for, grasp_hint};
