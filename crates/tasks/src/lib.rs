//! The nine benchmark tasks of the paper, each a goal, an initial scene and a metric that
//! scores an outcome in [0, 1], and their procedural assets, made by our own code from
//! small dimension structs so that the repository holds no third-party models.

pub mod assets;
pub mod metric;
pub mod task;

pub use metric::{MetricSpec, Outcome, Score};
pub use task::{Affordance, COARSE, TaskError, TaskSpec, ToolSlot, check_coarse};
