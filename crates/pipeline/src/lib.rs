//! The main job as a library: a task, a tool design and a plan become a joint search
//! space; candidates are scored by an [`Evaluator`] (the simulator here, a worker fleet
//! later) and improved by CMA-ES, one generation of rollouts in parallel.

pub mod evaluate;
pub mod optimise;
pub mod plan;
pub mod search;

pub use evaluate::{Candidate, Evaluation, Evaluator, Simulator};
pub use optimise::{Generation, OptimiseOptions, Optimised, PipelineError, optimise};
pub use plan::{ToolShape, initial_plan};
pub use search::Search;
