//! The agents that design a tool for a task and plan its use.
//!
//! - [`model`]: the paper's agents backed by language models: a proposer and a critic that
//!   looks at renders, looping to DONE, and a tool user that writes the plan; they talk
//!   through [`chat`], a client for any OpenAI-compatible server, configured by [`config`],
//!   and keep a [`transcript`] within a budget.
//! - [`meshy`]: text-to-3D meshes for `mesh` parts from Meshy's API, and [`shapes`], the
//!   offline stand-in that builds a mesh from the prompt's nouns with our own geometry.
//! - [`retrieval`]: the retrieval baseline's library of everyday tools, ranked by BM25.
//! - [`offline`]: the deterministic designer used when no model is configured: rules from a
//!   task's affordance and scene dimensions, the reference the model designs are compared to.

pub mod chat;
pub mod config;
pub mod meshy;
pub mod model;
pub mod offline;
mod prompts;
pub mod retrieval;
pub mod shapes;
pub mod transcript;

pub use chat::{ChatClient, ChatConfig, ChatError};
pub use config::{AgentsConfig, ConfigError};
pub use model::{AgentError, Designed, ModelAgents, NamedPng, PlacedTool, Verdict, Views};
pub use offline::{Design, DesignError, DesignResult, GraspHint, design, design_for, grasp_hint};
pub use transcript::{Budget, Transcript};
