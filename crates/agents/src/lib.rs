//! The model-backed agents that design a tool for a task and plan its use, and their
//! clients (IO: HTTP, configuration from the environment, transcripts on disk); only the
//! drivers use this crate. The designers without IO live in `designers`, re-exported here.
//!
//! - [`model`]: the paper's agents backed by language models: a proposer and a critic that
//!   looks at renders, looping to DONE, and a tool user that writes the plan; they talk
//!   through [`chat`], a client for any OpenAI-compatible server, configured by [`config`],
//!   and keep a [`transcript`] within a budget.
//! - [`meshy`]: text-to-3D meshes for `mesh` parts from Meshy's API (the offline stand-in
//!   is [`shapes`]).

pub mod chat;
pub mod config;
pub mod meshy;
pub mod model;
mod prompts;
pub mod transcript;

pub use designers::{offline, retrieval, shapes};

pub use chat::{ChatClient, ChatConfig, ChatError};
pub use config::{AgentsConfig, ConfigError};
pub use designers::{Design, DesignError, DesignResult, GraspHint, design, design_for, grasp_hint};
pub use model::{AgentError, Designed, ModelAgents, NamedPng, PlacedTool, Verdict, Views};
pub use transcript::{Budget, Transcript};
