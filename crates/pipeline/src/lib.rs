//! The main job as a library: a task, a tool design and a plan become a joint search
//! space; candidates are scored by an [`Evaluator`] (the simulator here, a worker fleet
//! through the services) and improved by CMA-ES; [`Job`] is the whole job as a state
//! machine that both drivers (`robotsmith run`, the orchestrator) answer.

pub mod evaluate;
pub mod job;
pub mod method;
pub mod optimise;
pub mod report;
pub mod search;

pub use designers::plan::{self, ToolShape, initial_plan, no_tool_plan};
pub use evaluate::{
    Candidate, Evaluation, Evaluator, Rollout, RolloutJob, RolloutResult, Simulator,
};
pub use job::{
    Answer, Artifact, Built, DesignRecord, Designer, Grid, Job, JobError, JobOptions, OptionsError,
    Record, Renders, Scored, Stage, Step, Summary,
};
pub use method::{Method, Start, start};
pub use optimise::{
    Checkpoint, Generation, OptimiseOptions, Optimised, Optimiser, PipelineError, Proposal,
    optimise, resume,
};
pub use report::Rescore;
pub use search::Search;
